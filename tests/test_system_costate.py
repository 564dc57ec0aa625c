"""The co-state window (coaxflow.costate): its modal rule, e^{−Λs}, the window transform W(s) and
its derivative, the harmonic blocks and the steady gain, against independent references.

* W(s) = ∫₀^d̄ e^{−Λ(d̄−τ)} e^{−sτ} dτ and W'(s) against adaptive quadrature (scipy.integrate) of
  the defining integral with scipy's expm in the integrand — for the skewed-wake inflow operator
  (complex-conjugate eigenvalues, the complex modal form), an axisymmetric one (real modes) and an
  ill-conditioned one (the block-exponential fallback);
* the rule at its boundary (cond₂ of the unit-column eigenvectors just below and above 1e8), with
  every site that uses it (window, Characteristic, Hill, Propagator, the fast plan) agreeing;
* e^{−Λs} against expm, real for a complex spectrum.
"""

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from coaxflow.analysis import Characteristic
from coaxflow.analysis.hill import Hill
from coaxflow.basis import InflowBasis
from coaxflow.costate import MODAL_CONDITION_MAX, CostateModes, CostateWindow
from coaxflow.matrices import galerkin
from coaxflow.solvers._fast_plan import modal_transform
from coaxflow.solvers._kernel import Propagator
from coaxflow.system import DelaySystem

SKEWED = galerkin(InflowBasis(2, 2), chi=0.8).inflow_operator()  # 10 states, conjugate pairs
AXISYM = galerkin(InflowBasis(0, 6)).inflow_operator()  # real spectrum
_Q = np.linalg.qr(np.random.default_rng(5).standard_normal((3, 3)))[0]
# nearly a Jordan block, rotated (scipy's expm takes a special path for triangular matrices, which
# loses 1e-8 on this one: the rotation keeps the reference and the fallback on the general path)
DEFECTIVE = _Q @ np.array([[1.0, 1.0, 0.0], [0.0, 1.0 + 1e-9, 1.0], [0.0, 0.0, 1.0 + 2e-9]]) @ _Q.T


def _window(Lam, seed=0):
    nc = Lam.shape[0]
    rng = np.random.default_rng(seed)
    return CostateWindow(generator=np.asarray(Lam, dtype=float), forcing=rng.standard_normal((nc, nc)),
                         state_map=rng.standard_normal((nc, 2)), input_map=rng.standard_normal((nc, 1)))


def _system(Lam, delay=1.3):
    nc = Lam.shape[0]
    rng = np.random.default_rng(1)
    return DelaySystem.build(
        A=-np.eye(2), A_delay=0.1 * np.ones((2, 2)), B=np.ones((2, 1)), E_costate=0.1 * rng.standard_normal((2, nc)),
        delay=delay, generator=Lam, forcing=np.eye(nc), state_map=rng.standard_normal((nc, 2)),
        input_map=np.zeros((nc, 1)), state_labels=("x0", "x1"), input_labels=("u",),
        costate_labels=tuple(f"c{i}" for i in range(nc)),
    )


def _quad(Lam, d, s, weight=lambda tau: 1.0):
    """∫₀^d weight(τ) e^{−Λ(d−τ)} e^{−sτ} dτ by adaptive Gauss–Kronrod (scipy.integrate.quad_vec)."""
    nc = Lam.shape[0]

    def f(tau):
        M = scipy.linalg.expm(-Lam * (d - tau)) * (np.exp(-s * tau) * weight(tau))
        return np.concatenate([M.real.ravel(), M.imag.ravel()])

    val, err = scipy.integrate.quad_vec(f, 0.0, d, epsabs=1e-15, epsrel=1e-13)
    assert err <= 1e-12 * np.abs(val).max()
    return (val[: nc * nc] + 1j * val[nc * nc :]).reshape(nc, nc)


def _points(Lam):
    mu = np.linalg.eigvals(Lam)
    top = mu[np.argmax(mu.imag)]
    return [0.3 + 0.2j, -0.5 + 4.0j, 2.5j, -1.1 + 0.0j, complex(top), complex(top) + 1e-7j]  # incl. s at an eigenvalue


@pytest.mark.parametrize("name, Lam", [("skewed", SKEWED), ("axisymmetric", AXISYM), ("defective", DEFECTIVE)])
def test_window_transform_and_derivative_are_their_defining_integrals(name, Lam):
    win = _window(Lam)
    modes = win.modes
    assert (modes is None) == (name == "defective")
    if name == "skewed":
        assert not modes.is_real and np.abs(modes.values.imag).max() > 1.0  # the complex modal form
    if name == "axisymmetric":
        assert modes.is_real
    d = 1.7
    for s in _points(Lam):
        ref = _quad(Lam, d, s)
        dref = _quad(Lam, d, s, weight=lambda tau: -tau)  # dW/ds = −∫ τ e^{−Λ(d−τ)} e^{−sτ} dτ
        W, dW = win.transform_and_derivative(s, d)
        assert np.abs(W - ref).max() <= 1e-12 * np.abs(ref).max(), s
        assert np.abs(dW - dref).max() <= 1e-12 * np.abs(dref).max(), s
        np.testing.assert_array_equal(win.transform(s, d), W)
        Wb, dWb = win.block_transform(s, d)  # the fallback form, always available
        assert np.abs(Wb - ref).max() <= 1e-12 * np.abs(ref).max(), s
        assert np.abs(dWb - dref).max() <= 1e-12 * np.abs(dref).max(), s


@pytest.mark.parametrize("Lam", [SKEWED, DEFECTIVE])
def test_harmonic_blocks_are_the_transform_at_the_harmonics(Lam):
    win = _window(Lam)
    d, Om = 2.1, 3.0
    blocks = win.harmonic_transforms(d, Om, range(-3, 4))
    assert sorted(blocks) == list(range(-3, 4))
    for k, Wk in blocks.items():
        ref = _quad(Lam, d, 1j * k * Om)
        assert np.abs(Wk - ref).max() <= 1e-12 * np.abs(ref).max(), k
        np.testing.assert_allclose(Wk, np.conj(blocks[-k]), rtol=0, atol=1e-14 * np.abs(Wk).max())  # a real Λ


@pytest.mark.parametrize("Lam", [SKEWED, AXISYM, DEFECTIVE])
def test_decay_and_propagate_are_the_matrix_exponential_and_real(Lam):
    win = _window(Lam)
    s = np.array([0.0, 0.4, 3.0])
    dec, prop = win.decay(s), win.propagate(s)
    for out in (dec, prop):
        assert out.dtype == float and out.shape == (3,) + Lam.shape
    for si, P, Q in zip(s, dec, prop):
        ref = scipy.linalg.expm(-Lam * si)
        np.testing.assert_array_equal(P, ref)  # decay is scipy's expm itself
        assert np.abs(Q - ref).max() <= 1e-12 * np.abs(ref).max()
    np.testing.assert_array_equal(win.decay(0.4), dec[1])
    np.testing.assert_array_equal(Propagator(Lam)(s), prop)  # the solvers' propagator is the window's
    if win.modes is not None:  # the modal form: V diag(e^{−μs}) V⁻¹
        m = win.modes
        np.testing.assert_allclose(prop[2], ((m.vectors * np.exp(-3.0 * m.values)) @ m.inverse).real, rtol=0, atol=1e-15)
    else:
        np.testing.assert_array_equal(prop, dec)


def test_steady_gain_and_window_gain():
    win = _window(AXISYM)
    np.testing.assert_allclose(AXISYM @ win.steady_gain, win.forcing, rtol=0, atol=1e-13 * np.abs(win.forcing).max())
    # ∫₀ˢ e^{−Λu} du K = Λ⁻¹(I − e^{−Λs}) K, and it tends to the steady gain for long spans
    s = 2.0
    ref = np.linalg.solve(AXISYM, (np.eye(AXISYM.shape[0]) - scipy.linalg.expm(-AXISYM * s)) @ win.forcing)
    np.testing.assert_allclose(win.window_gain(s), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(win.window_gain(400.0), win.steady_gain, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_spectral_radius():
    assert _window(SKEWED).spectral_radius == pytest.approx(np.abs(np.linalg.eigvals(SKEWED)).max(), rel=1e-14)
    assert _window(np.array([[1.0, -2.0], [2.0, 1.0]])).spectral_radius == pytest.approx(math.sqrt(5.0), rel=1e-15)  # |1 ± 2i|
    empty = CostateWindow(generator=np.zeros((0, 0)), forcing=np.zeros((0, 0)), state_map=np.zeros((0, 1)),
                          input_map=np.zeros((0, 1)))
    assert empty.spectral_radius == 0.0 and empty.modes is None and empty.transform(1j, 1.0).shape == (0, 0)


def test_modes_are_cached_and_read_only():
    win = _window(SKEWED)
    assert win.modes is win.modes and win.steady_gain is win.steady_gain
    for a in (win.modes.values, win.modes.vectors, win.modes.inverse, win.steady_gain):
        with pytest.raises(ValueError):
            a.flat[0] = 1.0
    V = win.modes.vectors
    np.testing.assert_allclose(np.linalg.norm(V, axis=0), 1.0, rtol=0, atol=1e-15)  # unit columns
    np.testing.assert_allclose(V @ np.diag(win.modes.values) @ win.modes.inverse, SKEWED, rtol=0, atol=1e-12 * np.abs(SKEWED).max())


def _triangular(cond):
    """Λ = [[1, t], [0, 2]]: eigenvectors e₁ and (t, 1)/√(1+t²), so cond₂(V) = t + √(1 + t²) exactly."""
    t = (cond * cond - 1.0) / (2.0 * cond)
    return np.array([[1.0, t], [0.0, 2.0]])


def test_the_modal_rule_at_its_boundary_holds_at_every_site():
    below, above = _triangular(0.999 * MODAL_CONDITION_MAX), _triangular(1.001 * MODAL_CONDITION_MAX)
    m = CostateModes.of(below)
    assert m is not None and m.is_real and math.isclose(m.condition, 0.999 * MODAL_CONDITION_MAX, rel_tol=1e-6)
    assert CostateModes.of(above) is None
    for Lam, modal in ((below, True), (above, False)):
        system = _system(Lam)
        assert (system.window.modes is not None) == modal
        assert Characteristic(system).use_eigen == modal
        assert Hill(system, 2.0, 2).modal == modal
        assert (Propagator(Lam).modes is not None) == modal
        assert (modal_transform(system) is not None) == modal
    assert CostateModes.of(np.zeros((0, 0))) is None


def test_complex_modes_serve_everything_but_the_fast_plan():
    system = _system(SKEWED)
    assert system.window.modes is not None and not system.window.modes.is_real
    assert modal_transform(system) is None  # the fast kernel needs real diagonal modes
    assert Characteristic(system).use_eigen


def test_a_nearly_real_pair_is_refused_rather_than_given_a_singular_real_basis():
    # eigenvalues 2 ± iε: for ε = 1e-13 the spectrum is real by the tolerance, but the real parts of
    # the complex eigenvectors are parallel, so the rule refuses (matrix exponentials instead);
    # larger ε gives the complex modal form, which reproduces Λ
    for eps in (1e-13, 1e-6, 0.3):
        Lam = np.array([[2.0, eps], [-eps, 2.0]])
        m = CostateModes.of(Lam)
        if eps < 1e-12:
            assert m is None
            continue
        assert not m.is_real
        np.testing.assert_allclose(m.vectors @ np.diag(m.values) @ m.inverse, Lam, rtol=0, atol=1e-14)
    # a real spectrum computed as real takes real modes
    m = CostateModes.of(np.array([[2.0, 1.0], [0.0, 3.0]]))
    assert m.is_real and m.values.dtype == float and m.vectors.dtype == float


def test_scalar_window_is_the_closed_form():
    # nc = 1: W(s) = (e^{−sd̄} − e^{−λd̄})/(λ − s), W'(s) = (W − d̄e^{−sd̄})/(λ − s), e^{−λs}, K/λ
    lam, d = 1.7, 0.9
    win = _window(np.array([[lam]]))
    for s in (0.3 + 2.0j, -4.0 + 0.5j, 5.0j):
        W = (np.exp(-s * d) - np.exp(-lam * d)) / (lam - s)
        dW = (W - d * np.exp(-s * d)) / (lam - s)
        got, dgot = win.transform_and_derivative(s, d)
        assert got.shape == (1, 1) and abs(got[0, 0] - W) <= 1e-15 * abs(W) and abs(dgot[0, 0] - dW) <= 1e-14 * abs(dW)
        assert abs(win.transform(s, d)[0, 0] - W) <= 1e-15 * abs(W)
    assert win.harmonic_transforms(d, 2.0, [1])[1][0, 0] == pytest.approx((np.exp(-2j * d) - np.exp(-lam * d)) / (lam - 2j), rel=1e-15)
    assert win.decay(0.5)[0, 0] == pytest.approx(math.exp(-lam * 0.5), rel=1e-15)
    assert win.steady_gain[0, 0] == pytest.approx(win.forcing[0, 0] / lam, rel=1e-15)


def test_empty_window_transforms_are_empty_complex_matrices():
    empty = CostateWindow(generator=np.zeros((0, 0)), forcing=np.zeros((0, 0)), state_map=np.zeros((0, 1)),
                          input_map=np.zeros((0, 1)))
    W = empty.transform(0.5j, 1.0)
    W2, dW = empty.transform_and_derivative(0.5j, 1.0)
    for M in (W, W2, dW):
        assert M.shape == (0, 0) and M.dtype == complex


def test_transform_at_an_eigenvalue_is_finite_and_silent():
    # s = μ exactly: the closed form divides 0 by 0; the φ₁ series takes over, without a warning
    import warnings

    for Lam in (SKEWED, AXISYM):
        win = _window(Lam)
        mu = win.modes.values[int(np.argmax(np.abs(win.modes.values.imag)))]
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            W, dW = win.transform_and_derivative(complex(mu), 1.1)
            blocks = win.harmonic_transforms(1.1, 1.0, [0])
        assert np.all(np.isfinite(W)) and np.all(np.isfinite(dW)) and np.all(np.isfinite(blocks[0]))
        ref = _quad(Lam, 1.1, complex(mu))
        assert np.abs(W - ref).max() <= 1e-12 * np.abs(ref).max()


def test_modal_windows_do_not_use_the_block_exponential(monkeypatch):
    def refuse(self, s, delay):
        raise AssertionError("block exponential used for a window with modes")

    monkeypatch.setattr(CostateWindow, "block_transform", refuse)
    for Lam in (SKEWED, AXISYM):
        win = _window(Lam)
        win.transform(0.2 + 1j, 1.0), win.transform_and_derivative(0.2 + 1j, 1.0), win.harmonic_transforms(1.0, 2.0, [-1, 0, 1])


def test_real_spectrum_tolerance_is_relative_to_the_largest_eigenvalue():
    # 100 ± 1e-11 i: |Im μ| = 1e-13 |μ| is real by the rule (and then refused: the real parts of the two
    # eigenvectors are parallel); 0.5 ± 1.5e-12 i: |Im μ| > 1e-12 · max(1, |μ|), complex modes
    assert CostateModes.of(np.array([[100.0, 1e-11], [-1e-11, 100.0]])) is None
    m = CostateModes.of(np.array([[0.5, 1.5e-12], [-1.5e-12, 0.5]]))
    assert m is not None and not m.is_real


def test_phi1_series_is_the_function_and_complex():
    from coaxflow.costate import _phi1

    z = np.array([0.0, 0.5, -0.9, 0.3 + 0.6j, -0.7j])
    p, dp = _phi1(z)
    assert p.dtype == complex and dp.dtype == complex and p.shape == z.shape
    nz = z != 0
    np.testing.assert_allclose(p[nz], np.expm1(z[nz]) / z[nz], rtol=1e-15)
    np.testing.assert_allclose(dp[nz], (np.exp(z[nz]) * z[nz] - np.expm1(z[nz])) / z[nz] ** 2, rtol=1e-13)
    assert p[0] == 1.0 and dp[0] == 0.5
    p_real, _ = _phi1(np.array([0.25]))  # a real argument still gives complex values
    assert p_real.dtype == complex
