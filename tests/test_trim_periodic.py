"""Periodic steady states (trim.py, harmonic balance) against independent references (issue 15).

* The window transfer W(iω) = ∫₀^d̄ e^{−Λ(d̄−s)} e^{−iωs} ds, in both of its forms (modal, and the
  block exponential used when Λ has no good eigenvector basis), against Gauss-Legendre quadrature
  of the defining integral.
* Revolution means of outputs with periodic maps (per-blade flapping b_q = Σ T_j(ψ_q) z_j)
  against the average of the same output over a fine uniform grid; the series are periodic and
  their means are the stored mean harmonics.
* Linearity of the periodic steady state in the constant inputs (the trim's premise).
"""

import math
import warnings

import numpy as np
import pytest
import scipy.linalg

from coaxflow.models.finite import FiniteBladeCoaxial, SkewedWakeWarning
from coaxflow.models.poc import Flapping
from coaxflow.trim import _modal, _window_transfer, _window_transfers, periodic_steady_state

FLAP = Flapping(lock_number=6.2, p_squared=1.15)


_KERNELS = {}


def _quadrature(Lam, d, w, n=60):
    """Gauss-Legendre on n nodes (the integrand is smooth: converged to round-off at n = 60 here)."""
    x, wq = np.polynomial.legendre.leggauss(n)
    s = 0.5 * d * (x + 1)
    key = (Lam.tobytes(), d)
    if key not in _KERNELS:
        _KERNELS[key] = np.stack([scipy.linalg.expm(-Lam * (d - si)) for si in s])
    return np.einsum("q,qij->ij", 0.5 * d * wq * np.exp(-1j * w * s), _KERNELS[key])


@pytest.mark.parametrize("w", [0.0, 1.7, -4.2, 11.0])
def test_window_transfer_is_its_defining_integral(w):
    Lam = np.array([[2.0, 0.7, 0.0], [0.3, 1.1, -0.4], [0.0, 0.5, 3.3]])
    d = 1.3
    ref = _quadrature(Lam, d, w)
    np.testing.assert_allclose(_window_transfer(Lam, d, w), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    ws = np.array([-w, 0.0, w])  # harmonics −1, 0, 1 at ±w
    modal = _window_transfers(Lam, d, ws)
    assert _modal(Lam) is not None  # real eigenvalues, well-conditioned eigenvectors: the modal form
    np.testing.assert_allclose(modal[1], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(modal[-1], _quadrature(Lam, d, -w), rtol=0, atol=1e-12 * np.abs(ref).max())


def test_window_transfer_without_an_eigenvector_basis_uses_the_block_exponential():
    Lam = np.array([[2.0, 1.0], [0.0, 2.0]])  # a Jordan block: no eigenvector basis
    assert _modal(Lam) is None
    Lc = np.array([[1.0, -2.0], [2.0, 1.0]])  # complex eigenvalues: not the modal form either
    assert _modal(Lc) is None
    for L in (Lam, Lc):
        ws = np.array([-0.9, 0.0, 0.9])
        out = _window_transfers(L, 0.8, ws)
        assert sorted(out) == [-1, 0, 1]
        for k, w in zip((-1, 0, 1), ws):
            ref = _quadrature(L, 0.8, w)
            np.testing.assert_allclose(out[k], ref, rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.fixture(scope="module")
def periodic():
    # edgewise flow (μ = 0.1): every blade's flapping varies over the revolution
    m = FiniteBladeCoaxial(blades=3, harmonics=2, states=1, spacing=0.4, freestream=0.13, climb=0.03, advance_ratio=0.1, flapping=FLAP)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkewedWakeWarning)
        s = m.system()
    assert s.is_periodic
    return m, s, periodic_steady_state(s, s.full_input((0.2, 0.25)))


def test_revolution_means_of_periodic_outputs_are_grid_averages(periodic):
    m, s, ps = periodic
    t = 2 * math.pi * np.arange(600) / 600  # one revolution (the declared period), far finer than any harmonic
    for name in ("b_U", "b_L", "bdot_L", "V_L", "tau_U", "C_T_L"):
        avg = ps.output_at(s, name, t).mean(axis=0)
        np.testing.assert_allclose(ps.output(s, name), avg, rtol=1e-12, atol=1e-15, err_msg=name)
    assert np.abs(ps.output_at(s, "b_U", t).std(axis=0)).max() > 1e-6  # b_q does vary over a revolution
    # the stored means are the means of the series, and the series repeat every dynamics period
    np.testing.assert_allclose(ps.x_at(t).mean(axis=0), ps.x, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ps.costate_at(t).mean(axis=0), ps.costate, rtol=1e-12, atol=1e-15)
    T = s.dynamics_period
    np.testing.assert_allclose(ps.x_at(t[:50] + T), ps.x_at(t[:50]), rtol=0, atol=1e-14)
    assert ps.period == pytest.approx(T, rel=1e-14)
    np.testing.assert_allclose(ps.x_at(0.37), ps.x_at(np.array([0.37])))  # scalar times work too


def test_periodic_steady_state_is_linear_in_the_inputs(periodic):
    m, s, _ = periodic
    a = periodic_steady_state(s, s.full_input((0.2, 0.25)))
    b = periodic_steady_state(s, s.full_input((0.05, -0.1)))
    c = periodic_steady_state(s, s.full_input((0.25, 0.15)))  # a + b in the controls; η counts once in each
    z = periodic_steady_state(s, s.full_input((0.0, 0.0)))  # η alone
    t = np.linspace(0.0, 2.0, 7)
    np.testing.assert_allclose(c.x_at(t), a.x_at(t) + b.x_at(t) - z.x_at(t), rtol=0, atol=1e-13)
