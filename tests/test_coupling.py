"""Coupling integrals (4.43–4.45, 4.60–4.61, 5.33–5.44): oracles in r̄, convergence, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from coaxflow.basis import InflowBasis
from coaxflow.coupling import (
    coupling,
    off_disk_shapes,
    on_disk_integrals,
    on_disk_shapes,
)
from coaxflow.geometry import off_disk_coordinates
from coaxflow.special import pbar, qbar
from tests.oracles import A1, A21, B1, B21, BT1, BT21

BASIS = InflowBasis(max_harmonic=2, states_per_harmonic=4)


def _quad_r(f):
    """∫₀¹ f(r̄) dr̄ with r̄ = 1 − u² (the 1/ν = 1/√(1−r̄²) endpoint at the rim becomes smooth)."""
    val, _ = quad(lambda u: 2 * u * f(1 - u * u), 0, 1, epsabs=1e-14, epsrel=1e-13, limit=400)
    return val


def _phi(mn, r):
    """Radial load shape φ = P̄(ν)/ν of Eq. (4.36), ν = √(1−r̄²)."""
    m, n = mn
    nu = math.sqrt(max(1 - r * r, 0.0))
    return float(pbar(n, m, nu)) / nu


def _v_on(mn, r):
    m, n = mn
    return float(pbar(n, m, math.sqrt(max(1 - r * r, 0.0))))


def _v_off(mn, r, d):
    m, n = mn
    nu, eta = off_disk_coordinates(r, d)
    return float(pbar(n, m, nu) * qbar(n, m, eta))


@pytest.mark.parametrize("d", [0.05, 0.6])
def test_every_integral_against_load_derivation_in_r(d):
    """Independent oracle: the blade-element integrals written in r̄ (Eqs. 4.32, 4.51, 5.19),
    ∫₀¹ L φᵢ dr̄ and ∫₀¹ L r̄ dr̄, by adaptive quadrature.  Confirms the index order
    (row = receiving load i, column = state k) and that every weight is the receiving
    disk's (errata 4.61/5.43, 5.37, 5.39)."""
    c = coupling(BASIS, d)
    sh = BASIS.shapes
    for i, k in [(0, 0), (0, 1), (1, 0), (2, 5), (7, 3), (9, 10)]:
        si, sk = sh[i], sh[k]
        assert c.A[i] == pytest.approx(_quad_r(lambda r: r * r * _phi(si, r)), abs=1e-11)  # θ r̄²
        assert c.A2[i] == pytest.approx(_quad_r(lambda r: r * _phi(si, r)), abs=1e-11)  # 2μ sinψ θ r̄
        assert c.A3[i] == pytest.approx(_quad_r(lambda r: _phi(si, r)), abs=1e-10)  # μ² sin²ψ θ
        assert c.B[i, k] == pytest.approx(_quad_r(lambda r: r * _v_on(sk, r) * _phi(si, r)), abs=1e-11)
        assert c.B2[i, k] == pytest.approx(_quad_r(lambda r: _v_on(sk, r) * _phi(si, r)), abs=1e-10)
        assert c.C[i, k] == pytest.approx(_quad_r(lambda r: r * _v_off(sk, r, d) * _phi(si, r)), abs=1e-11)
        assert c.C2[i, k] == pytest.approx(_quad_r(lambda r: _v_off(sk, r, d) * _phi(si, r)), abs=1e-10)
        assert c.Bt[k] == pytest.approx(_quad_r(lambda r: r * r * _v_on(sk, r)), abs=1e-11)  # moment
        assert c.Bt2[k] == pytest.approx(_quad_r(lambda r: r * _v_on(sk, r)), abs=1e-11)
        assert c.Ct[k] == pytest.approx(_quad_r(lambda r: r * r * _v_off(sk, r, d)), abs=1e-11)
        assert c.Ct2[k] == pytest.approx(_quad_r(lambda r: r * _v_off(sk, r, d)), abs=1e-11)


def test_index_convention_tau_equals_matrix_times_alpha():
    b = InflowBasis(0, 6)
    d = 0.3
    c = coupling(b, d)
    alpha = np.random.default_rng(5).normal(size=b.size)
    # load projections of the velocity fields of a state vector, computed from the
    # velocity helpers used by the solution layer
    nu, w = np.polynomial.legendre.leggauss(80)
    th = (nu + 1) * np.pi / 4
    w = w * np.pi / 4 * np.cos(th)
    nu = np.sin(th)
    r = np.cos(th)
    V_on = on_disk_shapes(b, r, 0.0) @ alpha
    V_off = off_disk_shapes(b, r, 0.0, d) @ alpha
    P = np.array([pbar(n, m, nu) for (m, n) in b.shapes])
    np.testing.assert_allclose(c.B @ alpha, P @ (w * V_on), atol=1e-12)
    np.testing.assert_allclose(c.C @ alpha, P @ (w * V_off), atol=1e-9)
    assert not np.allclose(c.C, c.C.T)  # C is not symmetric: the orientation matters
    np.testing.assert_allclose(c.Ct @ alpha, np.sum(w * nu * r * V_off), atol=1e-9)


@pytest.mark.parametrize("d", [1e-4, 1e-2, 0.1, 1.0, 10.0])
def test_quadrature_converged(d):
    lo, mid, hi = (coupling(BASIS, d, order=o) for o in (12, 24, 40))
    for name in ("A", "A2", "A3", "B", "B2", "C", "C2", "Bt", "Bt2", "Ct", "Ct2"):
        a, b, cc = getattr(lo, name), getattr(mid, name), getattr(hi, name)
        assert np.max(np.abs(b - cc)) < 1e-12, name  # default order: converged to rounding
        assert np.max(np.abs(a - cc)) < 1e-10, name  # even half the order is within 1e-10


def test_d_zero_equals_on_disk():
    c = coupling(BASIS, 0.0)
    np.testing.assert_allclose(c.C, c.B, atol=1e-14)
    np.testing.assert_allclose(c.C2, c.B2, atol=1e-13)
    np.testing.assert_allclose(c.Ct, c.Bt, atol=1e-14)
    np.testing.assert_allclose(c.Ct2, c.Bt2, atol=1e-14)


def test_C_tends_to_B_as_d_to_0():
    ds = [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6]
    err = [np.max(np.abs(coupling(BASIS, d).C - coupling(BASIS, d).B)) for d in ds]
    assert all(e2 < e1 for e1, e2 in zip(err, err[1:]))
    assert err[-1] < 1e-3  # ~ √d: the field of a close disk varies on a scale √d near the rim


def test_C_tends_to_0_as_d_to_infinity():
    b = InflowBasis(0, 4)
    c1, c2 = coupling(b, 500.0), coupling(b, 1000.0)
    assert np.max(np.abs(c2.C)) < 1e-5 and np.max(np.abs(c2.Ct)) < 1e-5
    # far field of the n = 1 state: Q̄₁⁰ ~ 1/(3η²)
    assert c2.C[0, 0] / c1.C[0, 0] == pytest.approx(0.25, rel=1e-4)


def test_errata_weights_printed_versions_differ():
    """Printed 4.61/5.43 (ν_off√(1−ν_off²)), 5.37 (P̄(ν_on²)) and 5.39 (1/√(1−ν_off²)) give
    other numbers than the load derivation, which the r̄-oracle above confirms."""
    d = 0.2
    c = coupling(InflowBasis(0, 4), d)
    sh = c.basis.shapes
    ct_printed = []
    for m, n in sh:
        def f(nu):
            no, eo = off_disk_coordinates(math.sqrt(1 - nu * nu), d)
            return float(no * math.sqrt(1 - no * no) * pbar(n, m, no) * qbar(n, m, eo))
        ct_printed.append(quad(f, 0, 1, epsabs=1e-13)[0])
    assert np.max(np.abs(np.array(ct_printed) - c.Ct)) > 1e-2
    b2_printed = quad(lambda nu: float(pbar(1, 0, nu * nu) ** 2) / math.sqrt(1 - nu * nu), 0, 1)[0]
    assert abs(b2_printed - c.B2[0, 0]) > 0.1


def test_closed_forms_single_state():
    c = coupling(InflowBasis(0, 1), 0.0)
    # P̄₁⁰ = √3 ν: A = √3/3, A2 = √3/2, A3 = √3, B = 1, B2 = 3·π/4... (∫3ν²/√(1−ν²) = 3π/4)
    assert c.A[0] == pytest.approx(math.sqrt(3) / 3, rel=1e-14)
    assert c.A2[0] == pytest.approx(math.sqrt(3) / 2, rel=1e-14)
    assert c.A3[0] == pytest.approx(math.sqrt(3), rel=1e-14)
    assert c.B[0, 0] == pytest.approx(1.0, rel=1e-14)
    assert c.B2[0, 0] == pytest.approx(3 * math.pi / 4, rel=1e-14)
    assert c.Bt[0] == pytest.approx(math.sqrt(3) * math.pi / 16, rel=1e-14)  # ∫√3ν²√(1−ν²)
    assert c.Bt2[0] == pytest.approx(math.sqrt(3) / 3, rel=1e-14)


def test_shapes_helpers():
    b = InflowBasis(3, 2)
    r = np.linspace(0, 1, 5)
    psi = np.linspace(0, 2 * np.pi, 7)[:, None]
    S = on_disk_shapes(b, r, psi)
    assert S.shape == (7, 5, b.size)
    Sa = on_disk_shapes(b, r, psi, adjoint=True)
    np.testing.assert_allclose(Sa, S * (-1.0) ** b.m, atol=1e-13)  # ψ* = ψ + π
    k = b.index(2, 4, "s")
    np.testing.assert_allclose(S[..., k], pbar(4, 2, np.sqrt(1 - r**2)) * np.sin(2 * psi), atol=1e-14)
    F = off_disk_shapes(b, r, psi, 0.0)
    np.testing.assert_allclose(F, S, atol=1e-13)
    # potential flow on the axis above a disk: V(z)/V(0) = Q̄₁⁰(i z) = 1 − z arccot z (ERRATA checks)
    for z in (0.1, 0.5, 2.0):
        ratio = off_disk_shapes(b, 0.0, 0.0, z)[b.index(0, 1)] / on_disk_shapes(b, 0.0, 0.0)[b.index(0, 1)]
        assert ratio == pytest.approx(1 - z * math.atan2(1, z), rel=1e-13)


def test_on_disk_parts_cached_across_spacings():
    b = InflowBasis(1, 3)
    on_disk_integrals.cache_clear()
    c1, c2 = coupling(b, 0.1), coupling(b, 0.7)
    assert c1.B is c2.B and c1.A is c2.A
    info = on_disk_integrals.cache_info()
    assert info.misses == 1 and info.hits == 1
    e = c1.expand("B")
    assert e.shape == (b.size, b.size)
    i, k = b.index(1, 2, "s"), b.index(1, 3, "c")
    assert e[i, k] == c1.B[b.shape_index[i], b.shape_index[k]]


@pytest.mark.parametrize("d", [-0.1, math.inf, math.nan])
def test_invalid_spacing(d):
    with pytest.raises(ValueError, match="^spacing must be finite and >= 0$"):
        coupling(BASIS, d)


def test_coupling_keeps_its_spacing_and_passes_the_quadrature_order_on():
    """A coarse rule (order 3) differs from the default one, and coupling() uses the order it is given."""
    cm = coupling(BASIS, 0.3, order=3)
    assert cm.spacing == 0.3
    coarse = on_disk_integrals(BASIS, 3)
    assert np.array_equal(cm.B, coarse.B) and np.array_equal(cm.A3, coarse.A3)
    assert not np.allclose(coarse.B, on_disk_integrals(BASIS).B, rtol=1e-10, atol=0.0)


def test_expand_vectors_and_matrices_by_state_in_closed_form():
    """One state per harmonic, M = 1: states c0_1, c1_2, s1_2; the cosine and sine states of (1, 2)
    share the integrals of P̄₂¹ = √(15/2) ν√(1−ν²) (tests/oracles.py), so A expands to
    (1/√3, √(15/2)/4, √(15/2)/4) and the diagonal of B to (1, 1, 1), B̃ to (√3π/16, 2√(15/2)/15 twice)."""
    b = InflowBasis(1, 1)
    assert b.labels == ("c0_1", "c1_2", "s1_2")
    c = coupling(b, 0.4)
    np.testing.assert_allclose(c.expand("A"), [A1, A21, A21], rtol=1e-13)
    np.testing.assert_allclose(c.expand("Bt"), [BT1, BT21, BT21], rtol=1e-13)
    B = c.expand("B")
    assert B.shape == (3, 3)
    np.testing.assert_allclose(np.diag(B), [B1, B21, B21], rtol=1e-13)
    assert B[1, 2] == B[2, 1] == B[1, 1]  # cosine and sine states of one (m, n) share every integral
