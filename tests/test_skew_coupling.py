"""The coupling of two disks in skewed flow (skew_coupling.py) against independent evaluations.

* at χ = 0 the projected fields are the axial coupling matrices of coupling.py (B, B2, C, C2, B̃, C̃ …)
  with the azimuth factors, the adjoint azimuth ψ + π and the minus sign of the terminal term;
* in skewed flow, the projections at a blade azimuth equal a direct radial quadrature (scipy.quad) of
  the velocity maps' field at that azimuth, and the velocity maps below the upper disk equal the
  flow field of coaxflow.flowfield (method="exact"), itself checked against the exact potential
  solution in tests/test_flowfield.py;
* the harmonic truncation: more harmonics kept, smaller neglected tail.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from coaxflow.basis import InflowBasis
from coaxflow.coupling import coaxial_velocity_maps, coupling
from coaxflow.flowfield import induced_velocity
from coaxflow.matrices import galerkin
from coaxflow.skew_coupling import skewed_coupling, skewed_velocity_maps
from coaxflow.special import pbar_table

BASIS = InflowBasis(2, 2)
D = 0.4


def _axial_factors(basis, psi):
    """(L, n_shapes, S) azimuth factors as the finite-blade model applies them."""
    mpsi = psi[:, None] * basis.m[None, :]
    fac = np.where(basis.is_cos[None, :], np.cos(mpsi), np.sin(mpsi))
    Az = np.zeros((psi.size, len(basis.shapes), basis.size))
    Az[:, basis.shape_index, np.arange(basis.size)] = fac
    return Az


def test_axial_limit_is_the_separable_coupling():
    sc = skewed_coupling(BASIS, D, 0.0)
    cp = coupling(BASIS, D)
    psi = np.array([0.0, 0.3, 1.7, 4.0])
    Az = _axial_factors(BASIS, psi)
    adj = np.diag(np.where(BASIS.m % 2 == 0, 1.0, -1.0))  # ψ* = ψ + π
    ref = {
        ("lower", "load", "alpha_delayed"): cp.B @ Az, ("lower", "load", "costate"): cp.B @ Az @ adj,
        ("lower", "load", "terminal"): -(cp.C @ Az @ adj), ("lower", "load_mu", "alpha_delayed"): cp.B2 @ Az,
        ("lower", "load_mu", "terminal"): -(cp.C2 @ Az @ adj), ("lower", "flap", "costate"): cp.Bt[None, :] @ Az @ adj,
        ("lower", "flap_mu", "terminal"): -(cp.Ct2[None, :] @ Az @ adj),
        ("upper", "load", "alpha_other"): cp.C @ Az, ("upper", "load_mu", "alpha_other"): cp.C2 @ Az,
        ("upper", "flap", "alpha_other"): cp.Ct[None, :] @ Az, ("upper", "flap_mu", "alpha_other"): cp.Ct2[None, :] @ Az,
    }  # fmt: skip
    for key, want in ref.items():
        np.testing.assert_allclose(sc.matrices(*key, psi), want, atol=2e-9 * np.abs(want).max(), err_msg=str(key))
    assert sc.harmonics == BASIS.max_harmonic and sc.tail < 1e-12  # the axial field has harmonics ≤ M only


def test_axial_velocity_maps_are_bitwise_the_coaxial_ones():
    r, psi = np.array([0.2, 0.7, 0.95]), np.array([0.0, 130.0, 250.0])
    a = skewed_velocity_maps(BASIS, D, 0.0, r, psi)
    b = coaxial_velocity_maps(BASIS, D, r, psi)
    for name in b.components:
        for sig, mat in b.components[name].items():
            np.testing.assert_array_equal(a.components[name][sig], mat)


@pytest.mark.parametrize("chi_deg", [25.0, 50.0])
def test_velocity_maps_below_the_upper_disk_are_the_flow_field(chi_deg):
    """V_LU of steady states equals the single-rotor flow field at depth d (adjoint theorem, eq. 2.44)."""
    chi = math.radians(chi_deg)
    basis = InflowBasis(2, 2)
    V = 0.13
    load = {(0, 1): 0.8, (1, 2): 0.3, (2, 3, "s"): -0.2}
    tau = np.zeros(basis.size)
    tau[basis.index(0, 1, "c")], tau[basis.index(1, 2, "c")], tau[basis.index(2, 3, "s")] = 0.8, 0.3, -0.2
    g = galerkin(basis, chi)
    S = basis.adjoint_diagonal
    alpha = np.linalg.solve(g.M, g.L @ tau) / V  # steady states: a = M⁻¹L̃τ/V (Eq. 2.42)
    delta = np.linalg.solve(g.M, g.L @ (S * tau)) / V  # steady co-states (Eq. 2.45); c = δ_T
    r, psi = np.array([0.15, 0.5, 0.8, 0.8]), np.array([10.0, 100.0, 200.0, 330.0])
    maps = skewed_velocity_maps(basis, 0.3, chi, r, psi)
    got = maps.evaluate({"alpha_U": alpha, "alpha_L": np.zeros(basis.size), "alpha_U_delayed": alpha,
                         "delta_U": delta, "delta_U_terminal": delta})["V_LU"]  # fmt: skip
    x, y = r * np.cos(np.deg2rad(psi)), r * np.sin(np.deg2rad(psi))
    want = induced_velocity(x, y, np.full(r.size, -0.3), load=load, skew=chi, harmonics=2, states=2, flow=V, method="exact")
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_projection_at_a_blade_azimuth_is_the_radial_integral_of_the_field():
    """sc.matrices(side, 'load', signal, ψ)[i] = ∫₀¹ P̄ᵢ(ν) V_signal(r̄(ν), ψ) dν, the field taken from the
    velocity maps and integrated by a single 160-point Gauss–Legendre rule in θ (ν = sin θ), not the
    graded rule of the code; the harmonics kept are the model's M, so the comparison is against the same
    truncation, done by FFT of the quadrature over ψ."""
    basis, chi, d = InflowBasis(1, 1), math.radians(40.0), 0.5
    sc = skewed_coupling(basis, d, chi)
    state = np.random.default_rng(2).normal(size=basis.size)
    n_psi = 16
    psis = 2 * math.pi * np.arange(n_psi) / n_psi
    x, w = np.polynomial.legendre.leggauss(160)
    th = (x + 1) * math.pi / 4
    nu, wt = np.sin(th), w * math.pi / 4 * np.cos(th)  # ∫₀¹ f dν = ∫ f cos θ dθ
    r = np.cos(th)
    R, P = np.meshgrid(r, np.rad2deg(psis), indexing="ij")
    maps = skewed_velocity_maps(basis, d, chi, R.ravel(), P.ravel())
    zero = np.zeros(basis.size)
    field = maps.evaluate({"alpha_U": zero, "alpha_L": state, "alpha_U_delayed": zero, "delta_U": zero,
                           "delta_U_terminal": zero})["V_UL"].reshape(R.shape)  # fmt: skip
    shape01 = pbar_table(1, 0, nu)[1]  # P̄₁⁰(ν), the (0, 1) load shape
    vals = (wt * shape01) @ field  # over ψ
    F = np.fft.rfft(vals) / n_psi
    K = sc.harmonics
    trunc = F.real[0] + sum(2 * (F[k].real * np.cos(k * psis) - F[k].imag * np.sin(k * psis)) for k in range(1, K + 1))
    got = sc.matrices("upper", "load", "alpha_other", psis)[:, 0, :] @ state
    np.testing.assert_allclose(got, trunc, atol=2e-7 * np.abs(vals).max())


def test_more_harmonics_leave_a_smaller_tail():
    chi = math.radians(45.0)
    tails = [skewed_coupling(InflowBasis(1, 1), 0.25, chi, harmonics=k).tail for k in (1, 4, 12)]
    assert tails[0] > tails[1] > tails[2] > 0.0
    with pytest.raises(ValueError, match="harmonics must be >= 0"):
        skewed_coupling(InflowBasis(1, 1), 0.25, chi, harmonics=-1)
    with pytest.raises(ValueError, match="spacing must be positive"):
        skewed_coupling(InflowBasis(1, 1), 0.0, chi)
