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

from coaxflow.inputs import Step, WithFixed
from coaxflow.models.finite import FiniteBladeCoaxial, SkewedWakeWarning
from coaxflow.models.poc import Flapping
from coaxflow.solvers import solve
from coaxflow.costate import CostateModes, CostateWindow
from coaxflow.trim import periodic_steady_state, pitch_for_loads

FLAP = Flapping(lock_number=6.2, p_squared=1.15)


_KERNELS = {}


def _window(Lam):
    nc = Lam.shape[0]
    return CostateWindow(generator=Lam, forcing=np.eye(nc), state_map=np.zeros((nc, 1)), input_map=np.zeros((nc, 1)))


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
    win = _window(Lam)
    np.testing.assert_allclose(win.block_transform(1j * w, d)[0], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    modal = win.harmonic_transforms(d, w, [-1, 0, 1])  # harmonics −1, 0, 1 at ±w
    assert win.modes is not None and win.modes.is_real  # real eigenvalues, well-conditioned eigenvectors: the modal form
    np.testing.assert_allclose(modal[1], ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(modal[-1], _quadrature(Lam, d, -w), rtol=0, atol=1e-12 * np.abs(ref).max())


def test_window_transfer_without_an_eigenvector_basis_uses_the_block_exponential():
    Lam = np.array([[2.0, 1.0], [0.0, 2.0]])  # a Jordan block: no eigenvector basis
    assert CostateModes.of(Lam) is None
    Lc = np.array([[1.0, -2.0], [2.0, 1.0]])  # complex eigenvalues: the complex modal form
    assert CostateModes.of(Lc) is not None and not CostateModes.of(Lc).is_real
    for L in (Lam, Lc):
        ws = np.array([-0.9, 0.0, 0.9])
        out = _window(L).harmonic_transforms(0.8, 0.9, [-1, 0, 1])
        assert sorted(out) == [-1, 0, 1]
        for k, w in zip((-1, 0, 1), ws):
            ref = _quadrature(L, 0.8, w)
            np.testing.assert_allclose(out[k], ref, rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.fixture(scope="module")
def periodic():
    # edgewise flow (μ = 0.1): every blade's flapping varies over the revolution
    m = FiniteBladeCoaxial(blades=3, harmonics=2, states=1, spacing=0.4, freestream=0.13, climb=0.03, advance_ratio=0.1, flapping=FLAP, skew="off")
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


@pytest.mark.parametrize("blades", [1, 2])
def test_revolution_means_when_the_dynamics_period_is_one_revolution(blades):
    """Q = 1 and Q = 2 with flapping (hover, M = 1): the dynamics period is the revolution itself, so
    the thrust's map has harmonics that beat with the state's (Q = 1: harmonic 1, the mean of the
    product is not the product of the means) or is constant with a direct pitch term (Q = 2: C_T's
    D ≠ 0). Both against the grid average of the same output."""
    m = FiniteBladeCoaxial(blades=blades, harmonics=1, states=1, spacing=0.4, freestream=0.13, climb=0.03, flapping=FLAP)
    s = m.system()
    assert s.is_periodic and s.dynamics_period == pytest.approx(2 * math.pi, rel=1e-14)
    ps = periodic_steady_state(s, s.full_input((0.2, 0.25)))
    t = 2 * math.pi * np.arange(600) / 600
    for name in ("C_T_U", "C_T_L", "tau_U", "tau_L", "b_L"):
        avg = ps.output_at(s, name, t).mean(axis=0)
        np.testing.assert_allclose(ps.output(s, name), avg, rtol=1e-12, atol=1e-15, err_msg=name)
    o = s.outputs["C_T_U"]
    assert np.abs(o.D).max() > 0.1  # the pitch term is there


@pytest.fixture(scope="module")
def slow_series():
    # one blade at μ = 1: the harmonics decay slowly enough that the first truncation (K = 18) is
    # not converged (measured top/max 5.8e-9) and the harmonic balance must double K
    m = FiniteBladeCoaxial(blades=1, harmonics=1, states=1, spacing=0.1, freestream=0.03, advance_ratio=1.0, flapping=Flapping(12.0, 1.0), skew="off")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkewedWakeWarning)
        s = m.system()
    return m, s


def test_harmonic_balance_doubles_the_truncation_until_its_tolerance(slow_series):
    m, s = slow_series
    u = s.full_input((0.2, 0.25))
    full = periodic_steady_state(s, u)  # default tol = 1e-11 (relative size of the highest harmonics kept)
    assert full.truncation <= 1e-11 and full.ks[-1] > 18
    loose = periodic_steady_state(s, u, tol=1e-3)
    assert 1e-11 < loose.truncation <= 1e-3 and loose.ks[-1] < full.ks[-1]
    fixed = periodic_steady_state(s, u, harmonics=5)  # a fixed truncation is not iterated
    np.testing.assert_array_equal(fixed.ks, np.arange(-5, 6))
    assert fixed.truncation > 1e-4
    tiny = periodic_steady_state(s, 1e-6 * u)  # the criterion is relative: the same truncation at any scale
    assert tiny.ks[-1] == full.ks[-1]
    np.testing.assert_allclose(tiny.x, 1e-6 * full.x, rtol=1e-9, atol=1e-18)
    column = periodic_steady_state(s, np.reshape(u, (-1, 1)))  # any shape with p values
    np.testing.assert_allclose(column.x, full.x, rtol=1e-13, atol=1e-16)


def test_periodic_trim_meets_its_targets_to_round_off(slow_series):
    """A trim whose periodic state needs the doubled truncation: the revolution-mean loads at the
    trimmed pitch equal the targets (measured 1.5e-14 relative)."""
    m, s = slow_series

    class _Trim:
        C_T, total_lift = 0.008, None

    targets = m.load_targets(_Trim)
    tr = pitch_for_loads(s, targets)
    for name, (row, goal) in targets.items():
        assert tr.steady.output(s, name)[row] == pytest.approx(goal, rel=1e-12), name


def test_periodic_steady_state_refusals_say_why(periodic):
    m, s, _ = periodic
    with pytest.raises(ValueError, match=r"^terminal must be 'steady' or 'zero', got 'bogus'$"):
        periodic_steady_state(s, s.full_input((0.2, 0.25)), terminal="bogus")
    steady = FiniteBladeCoaxial(blades=3, harmonics=1, states=1).system()  # axial flow, Q = 3: constant coefficients
    assert not steady.is_periodic
    with pytest.raises(ValueError, match=r"^periodic_steady_state needs a periodic system; use coaxflow\.system\.steady_state$"):
        periodic_steady_state(steady, steady.full_input((0.2, 0.25)))


def test_steady_terminal_periodic_state_is_the_long_run_from_that_terminal_value():
    """terminal = "steady": δ_T = Λ⁻¹K F̄_U (the constant-load co-state of the mean upper load,
    eqs. 4.65-4.66), and the periodic state is where a run started with that δ_T settles — states
    and the co-state the lower rotor feels (e^{−Λd̄}δ_T plus the window).  Two states per harmonic,
    so Λ is not diagonal and its eigenvectors enter e^{−Λd̄}.  The run's error after 40 blade
    periods (transient and fast's O(dt²)): measured 6.5e-7 in x and 1.4e-7 in c, relative; bounds
    2e-6 and 5e-7.  The zero-terminal periodic state differs by 1.5e-2 in x."""
    m = FiniteBladeCoaxial(blades=3, harmonics=1, states=2, spacing=0.4, freestream=0.13, climb=0.03, advance_ratio=0.1, flapping=FLAP, skew="off")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkewedWakeWarning)
        s = m.system()
    assert np.abs(s.window.generator - np.diag(np.diag(s.window.generator))).max() > 0.1
    ps = periodic_steady_state(s, s.full_input((0.2, 0.25)))
    mean_load = ps.output(s, "tau_U")
    expect_T = np.linalg.solve(s.window.generator, s.window.forcing @ mean_load)
    np.testing.assert_allclose(ps.terminal, expect_T, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ps.load, mean_load, rtol=1e-12, atol=1e-16)  # the window's load is τ_U
    T = s.dynamics_period
    run = solve(s, inputs=WithFixed(Step((0.2, 0.25)), (0.03,)), terminal=expect_T, method="fast", dt=T / 80, t_end=40 * T)
    last = slice(-80, None)
    t = run.t[last]
    assert np.abs(run.x[last] - ps.x_at(t)).max() < 2e-6 * np.abs(ps.x).max()
    assert np.abs(run.costate[last] - ps.costate_at(t)).max() < 5e-7 * np.abs(ps.costate).max()
    zero = periodic_steady_state(s, s.full_input((0.2, 0.25)), terminal="zero")
    assert np.abs(zero.terminal).max() == 0.0
    assert np.abs(zero.x - ps.x).max() > 1e-2 * np.abs(ps.x).max()  # the check above can tell the two apart


def test_periodic_steady_state_of_a_nan_input_is_refused():
    m = FiniteBladeCoaxial(blades=1, harmonics=1, states=1, spacing=0.4, freestream=0.13, climb=0.03, flapping=FLAP)
    s = m.system()
    with pytest.raises(np.linalg.LinAlgError, match=r"^periodic steady state: non-finite solution$"):
        periodic_steady_state(s, [math.nan, 0.25, 0.03])


def test_harmonic_balance_reports_truncation_that_never_converges_and_a_singular_system(periodic, monkeypatch):
    """Numerical trouble is raised with its cause, never returned: a tolerance no truncation meets
    stops at K = 512 (after 16, 32, …, 512 harmonics), and a singular factorization is named."""
    import scipy.sparse.linalg as spla

    _, s, _ = periodic
    u = s.full_input((0.2, 0.25))
    with pytest.raises(ArithmeticError, match=r"did not converge in harmonics \(top/max = .* at K = 512\)"):
        periodic_steady_state(s, u, tol=-1.0)  # below any |X| (0 can be met: the top harmonics underflow)

    def singular(_):
        raise RuntimeError("Factor is exactly singular")

    monkeypatch.setattr(spla, "splu", singular)
    with pytest.raises(np.linalg.LinAlgError, match=r"the harmonic-balance system is singular \(Factor is exactly singular\)"):
        periodic_steady_state(s, u)
