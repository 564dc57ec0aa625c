"""The ``fast`` solver: agreement with ``march``, convergence order, exactness checks, long runs."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coaxflow.inputs import Sinusoid, Step
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping, PocCoaxialRotor
from coaxflow.solvers import SOLVERS, solve
from coaxflow.solvers import _fast_kernel as K
from coaxflow.solvers import _fast_layout as L
from coaxflow.solvers.fast import build_plan, fast_trajectory, step_grid, window_steps
from coaxflow.system import DelaySystem, steady_state
from coaxflow.trim import pitch_for_loads

FLAP = Flapping(lock_number=5.0, p_squared=1.08)


def _poc(d=1.0, flapping=None):
    s = PocCoaxialRotor(k=1.0, h=1.0, spacing=d, flapping=flapping).system()
    pitch = pitch_for_loads(s, {"F_U": (0, 0.5), "F_L": (0, 0.5)}).pitch
    return s, pitch


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def test_registered():
    assert "fast" in SOLVERS


@pytest.mark.parametrize("flapping", [None, FLAP], ids=["rigid", "flapping"])
@pytest.mark.parametrize("d", [1.0, 0.2])
def test_fast_agrees_with_march_poc(d, flapping):
    # Errors against a fine fast reference, d = 1, dt = 0.025: march 2.3e-7, fast 1.4e-7.  For
    # d = 0.2 fast's largest error is at t = dt (the first step weighs most in a short window;
    # flapping): 1.1e-6 at dt = 0.025, 4.5e-7 at 0.02, 6.9e-8 at 0.0125 (march 4.4e-8).
    s, pitch = _poc(d, flapping)
    dT = steady_state(s, pitch).terminal
    kw = dict(inputs=Step(tuple(pitch)), terminal=dT, dt=0.025 if d == 1.0 else 0.0125, t_end=6.0)
    fast = solve(s, method="fast", **kw)
    march = solve(s, method="march", **kw)
    assert _rel(fast.output(s, "V_L"), march.output(s, "V_L")) <= 1e-6
    assert _rel(fast.output(s, "V_U"), march.output(s, "V_U")) <= 1e-6
    assert _rel(fast.x, march.x) <= 1e-6


def test_fast_agrees_with_march_infinite_blade():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = InfiniteBladeCoaxial(states=2, sigma=0.1, lift_slope=5.73, freestream=0.1, spacing=1.0, flapping=FLAP)
        s = m.system()
    pitch = np.array([0.05, 0.05])
    dT = steady_state(s, pitch).terminal
    kw = dict(inputs=Step(tuple(pitch)), terminal=dT, dt=0.025, t_end=11.0)  # crosses d̄ = 10
    fast = solve(s, method="fast", **kw)
    march = solve(s, method="march", **kw)
    assert _rel(fast.output(s, "V_L"), march.output(s, "V_L")) <= 1e-6


def test_convergence_order_is_four():
    # measured orders (error vs a dt = 1/640 run, max over the grid, V_L): 3.46, 3.03, 3.62, 3.83
    # for dt = 1/10 → 1/160 (a negative h⁵ term makes the approach to 4 from below)
    s, pitch = _poc(1.0, FLAP)
    dT = steady_state(s, pitch).terminal
    run = lambda dt: solve(s, inputs=Step(tuple(pitch)), terminal=dT, method="fast", dt=dt, t_end=6.0).output(s, "V_L")  # noqa: E731
    ref = run(1 / 640)
    errs = []
    for n in (40, 80, 160):
        errs.append(_rel(run(1 / n), ref[:: 640 // n]))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.3)
    assert orders[-1] >= 3.5  # claimed order 4, margin 0.5
    assert errs[0] < 3e-7  # dt = 1/40


def test_convergence_with_sinusoidal_pitch():
    # smooth inputs are held by cubics: still fourth order (measured 3.6 for 1/40 → 1/80)
    s, _ = _poc(1.0, None)
    inp = Sinusoid((1.0, 1.5), (0.3, 0.2), 1.3, 0.4)
    run = lambda dt: solve(s, inputs=inp, terminal=np.zeros(1), method="fast", dt=dt, t_end=4.0).output(s, "V_L")  # noqa: E731
    ref = run(1 / 640)
    e1, e2 = _rel(run(1 / 40), ref[::16]), _rel(run(1 / 80), ref[::8])
    assert math.log2(e1 / e2) > 3.3


def test_terminal_condition_does_not_reach_the_velocities():
    # Adjoint theorem, exact in the POC (v = 1, §3.2.4): the terminal term e^{−Λd̄}δ_T of the
    # window cancels −Φ(d)δ_T in V_LU; with fast the two runs differ at round-off (measured 4.4e-16).
    s, pitch = _poc(1.0, FLAP)
    kw = dict(inputs=Step(tuple(pitch)), method="fast", dt=0.02, t_end=8.0)
    zero = solve(s, terminal=np.zeros(1), **kw)
    steady = solve(s, terminal=steady_state(s, pitch).terminal, **kw)
    for name in ("V_L", "V_U", "F_L"):
        assert np.max(np.abs(zero.output(s, name) - steady.output(s, name))) < 1e-14
    assert np.max(np.abs(zero.costate - steady.costate)) > 1e-3  # the co-states themselves differ


def test_million_steps_bounded_and_identical_to_a_short_run():
    s, pitch = _poc(1.0, None)
    dT = steady_state(s, pitch).terminal
    plan = build_plan(s, 0.01, dT)
    n = 1_000_000
    u = np.tile(pitch, (n + 1, 1))
    long = fast_trajectory(plan, u)
    short = fast_trajectory(plan, u[:2001])
    # no drift: the same operations, bit for bit (the last few nodes of the short run use a
    # one-sided input hold, which changes round-off only)
    np.testing.assert_array_equal(long.x[:1997], short.x[:1997])
    np.testing.assert_allclose(long.x[:2001], short.x, rtol=1e-14, atol=1e-15)
    ss = steady_state(s, pitch)
    assert np.all(np.isfinite(long.x))
    assert np.max(np.abs(long.x)) < 2.0 * np.max(np.abs(ss.x))  # measured overshoot 1.66×
    np.testing.assert_allclose(long.x[-1], ss.x, rtol=1e-12)  # settled at t = 10⁴ without drift
    np.testing.assert_allclose(long.costate[-1], ss.costate, rtol=1e-12)


def test_window_weights_integrate_constants_exactly():
    s, _ = _poc(1.0, FLAP)
    plan = build_plan(s, 0.05, np.zeros(1))
    np.testing.assert_allclose(plan.quadrature.weights.sum(axis=0), s.window.window_gain(s.delay), rtol=1e-13)


def test_kernel_costate_is_the_direct_quadrature_of_its_load_history():
    # the ring buffer + corrections + implicit newest node reproduce the per-interval sum
    s, _ = _poc(1.0, FLAP)
    dT = np.array([0.3])
    plan = build_plan(s, 0.1, dT)  # N = 10
    N = plan.N
    u = Sinusoid((1.0, 1.5), (0.3, 0.2), 1.3)(0.1 * np.arange(4 * N))
    tr = fast_trajectory(plan, u)
    f = tr.x @ s.window.state_map.T + tr.u @ s.window.input_map.T
    for m in range(2, 4 * N):
        if m == N + 1:
            continue  # segment-start upgrade also uses f'
        W = plan.quadrature.window_weights(m)
        nodes = np.arange(m - N - 2, m + 1)
        fv = np.where((nodes >= 0)[:, None], f[np.clip(nodes, 0, None)], 0.0)
        c = plan.quadrature.phi_d @ dT + np.einsum("kij,kj->i", W, fv)
        np.testing.assert_allclose(tr.costate[m], c, rtol=1e-12, atol=1e-14)


def test_stencils_never_cross_breakpoints():
    N = 8
    for m in range(1, 4 * N):
        for j in range(m - N, m):
            start, deg = K.load_stencil(j, m, N)
            if j < 0:
                assert deg == -1
                continue
            assert start <= j and j + 1 <= start + deg
            assert start >= max(0, m - N - 2) and start + deg <= m
            assert (start + deg <= N) if j < N else (start >= N)
            assert deg == 3 or (m - N <= N + 1 and m <= 2 * N) or m <= N + 3


@settings(max_examples=20, deadline=None)
@given(
    a=st.floats(-2, 2),
    b=st.floats(-2, 2),
    u1=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    u2=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
)
def test_outputs_are_linear_in_the_pitch(a, b, u1, u2):
    s, _ = _poc(1.0, FLAP)
    run = lambda u: solve(s, inputs=Step(u), terminal=np.zeros(1), method="fast", dt=0.05, t_end=3.0).output(s, "V_L")  # noqa: E731
    combo = tuple(a * x + b * y for x, y in zip(u1, u2))
    lhs = run(combo)
    rhs = a * run(u1) + b * run(u2)
    assert np.max(np.abs(lhs - rhs)) <= 1e-12 * (1 + np.max(np.abs(rhs)))


def test_any_step_up_to_a_quarter_delay_works():
    # d̄/dt need not be whole (the fraction φ is handled); fewer than 4 steps per delay is refused
    s, pitch = _poc(1.0, None)
    tr = solve(s, inputs=Step(tuple(pitch)), terminal=np.zeros(1), method="fast", dt=0.03, t_end=3.0)
    assert np.all(np.isfinite(tr.x))
    with pytest.raises(ValueError, match="at least 4 steps"):
        solve(s, inputs=Step(tuple(pitch)), terminal=np.zeros(1), method="fast", dt=0.5, t_end=3.0)
    assert window_steps(1.0, 0.025) == 40
    assert window_steps(10.0, 0.05) == 200
    g = step_grid(1.0, 0.03)
    assert g.N == 33 and g.phi == pytest.approx(1.0 / 0.03 - 33, abs=1e-12)


def test_non_finite_results_raise_with_the_time():
    unstable = DelaySystem.build(
        A=[[60.0]], B=[[1.0]], delay=1.0, generator=[[1.0]], forcing=[[1.0]], state_map=[[1.0]], input_map=[[0.0]],
        E_costate=[[1.0]], state_labels=("x",), input_labels=("u",), costate_labels=("d",),
    )  # fmt: skip
    with pytest.raises(FloatingPointError, match=r"t = \d"):
        solve(unstable, inputs=Step((1.0,)), terminal=np.zeros(1), method="fast", dt=0.25, t_end=40.0)


def test_ramp_corner_costs_second_order_as_documented():
    """A ramp's corner is a kink in the input that both holds cross: second order near it.

    Measured (flapping POC, d = 1, ramp_time = 2, vs march at dt = 1/400, relative in V_L; the test
    compares with march at dt = 1/200, itself within 1.0e-7 of dt = 1/400, at a quarter of the cost):
    fast 1.6e-4, 4.4e-5, 1.1e-5 and march 8.5e-6, 2.1e-6, 5.1e-7 for dt = 0.04, 0.02, 0.01.
    """
    from coaxflow.inputs import Ramp

    s, pitch = _poc(1.0, FLAP)
    dT = steady_state(s, pitch).terminal
    u = Ramp(tuple(pitch), 2.0)
    ref = solve(s, inputs=u, terminal=dT, method="march", dt=1 / 200, t_end=6.0).output(s, "V_L")[:, 0]  # 1.0e-7 from dt = 1/400
    errs = []
    for dt in (0.04, 0.02, 0.01):
        f = solve(s, inputs=u, terminal=dT, method="fast", dt=dt, t_end=6.0).output(s, "V_L")[:, 0]
        errs.append(np.max(np.abs(f - ref[:: round(dt * 200)])) / np.max(np.abs(ref)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 1.7) & (orders < 2.5)), orders
    assert errs[-1] < 2e-5


def test_fast_agrees_with_march_on_the_ten_state_flapping_model():
    # issue 5's acceptance: ≤ 1e-6 relative in V_L; measured 1.1e-7 (N = 10, d = 0.2, dt = 0.0125)
    class _Trim:
        C_T = 0.01

    m = InfiniteBladeCoaxial(states=10, spacing=0.2, flapping=FLAP)
    s = m.system()
    tr = pitch_for_loads(s, m.load_targets(_Trim))
    kw = dict(inputs=Step(tuple(tr.pitch)), terminal=tr.steady.terminal, dt=0.0125, t_end=4.0)  # crosses d̄ = 2
    fast, march = solve(s, method="fast", **kw), solve(s, method="march", **kw)
    assert _rel(fast.output(s, "V_L"), march.output(s, "V_L")) <= 1e-6
    assert _rel(fast.output(s, "V_U"), march.output(s, "V_U")) <= 1e-6


def _ten_states(n_states=10, spacing=1.0):
    class _Trim:
        C_T = 0.01

    m = InfiniteBladeCoaxial(states=n_states, spacing=spacing, flapping=FLAP)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = m.system()
    return s, pitch_for_loads(s, m.load_targets(_Trim))


@pytest.mark.parametrize("case", ["poc", "N=10", "N=20", "N=10, fractional delay"])
def test_sliding_window_agrees_with_the_direct_dot_product(case):
    """The block sums (cost independent of d̄/dt) against the one dot product over the ring, 10⁵ steps.

    The two differ in the order of summation only.  Measured: ≤ 3e-14 relative for the proof of
    concept and N = 10; 2.7e-10 for N = 20, where the window weights themselves reach 3.5e4 and
    cancel to a co-state of order one (cond(M) = 3.4e11: round-off ε·Σ|W_k f_k| ≈ 1e-10 in any
    order of summation), so that case is held to 1e-9.
    """
    if case == "poc":
        s, pitch = _poc(1.0, FLAP)
        dT, dt = steady_state(s, pitch).terminal, 0.01
    else:
        s, tr = _ten_states(20 if case == "N=20" else 10)
        pitch, dT = tr.pitch, tr.steady.terminal
        dt = 0.05 if "fractional" not in case else 0.0493
    u = np.tile(pitch, (100_001, 1))
    direct = fast_trajectory(build_plan(s, dt, dT, window="direct"), u)
    plan = build_plan(s, dt, dT, window="sliding")
    sliding = fast_trajectory(plan, u)
    assert plan.window == "sliding"
    assert (plan.grid.phi > 0) == ("fractional" in case)
    tol = 1e-9 if case == "N=20" else 1e-12
    for a, b in ((sliding.x, direct.x), (sliding.costate, direct.costate)):
        assert np.max(np.abs(a - b)) <= tol * np.max(np.abs(b))


def test_fractional_delay_keeps_fourth_order():
    # d̄/dt = 80/3, 160/3, …: the breakpoints at d̄ and 2d̄ fall inside steps and are corrected
    # exactly (kinks of x(t − d̄) and c, jumps of ẍ and f''); measured orders 3.98, 3.71, 3.85
    s, pitch = _poc(1.0, FLAP)
    dT = steady_state(s, pitch).terminal
    run = lambda dt: solve(s, inputs=Step(tuple(pitch)), terminal=dT, method="fast", dt=dt, t_end=6.0).output(s, "V_L")[:, 0]  # noqa: E731
    ref = run(1 / 1280)
    errs = []
    for dt in (3 / 80, 3 / 160, 3 / 320):
        assert build_plan(s, dt, dT).grid.phi > 0.1
        errs.append(_rel(run(dt), ref[:: round(dt * 1280)]))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.5), (errs, orders)


@pytest.mark.parametrize("case", ["poc", "poc, fractional delay", "N=10", "N=10, fractional delay", "periodic"])
def test_kappa_window_agrees_with_the_full_matrices_of_the_original_coordinates(case):
    """κ mode (modal co-states: every window weight is diag(w_k) K, read against κ_j = K f_j)
    against the plan in the original co-state coordinates (full n_c × n_c weights on the loads).

    The two share no window arithmetic.  Measured over 2·10⁴ steps (2·10³ for the periodic
    system): ≤ 1e-15 relative for the proof of concept and the finite-blade system, 7.8e-14 (x)
    and 1.4e-12 (c) for N = 10, where the original coordinates are the less well conditioned.
    """
    if case.startswith("poc"):
        s, pitch = _poc(1.0, FLAP)
        dT, dt, n = steady_state(s, pitch).terminal, (0.0123 if "fractional" in case else 0.01), 20_000
        tol = 1e-13
    elif case == "periodic":
        m = FiniteBladeCoaxial(blades=3, harmonics=3, states=2, sigma=0.09, lift_slope=5.9, freestream=0.13, climb=0.05,
                               spacing=0.3, flapping=FLAP)  # fmt: skip
        s = m.system()
        pitch, dT, dt, n, tol = np.array([0.16, 0.18, 0.05]), np.zeros(s.n_costates), s.dynamics_period / 40, 2_000, 1e-13
    else:
        s, tr = _ten_states(10)
        pitch, dT, dt, n, tol = tr.pitch, tr.steady.terminal, (0.0493 if "fractional" in case else 0.05), 20_000, 1e-11
    kappa, full = build_plan(s, dt, dT), build_plan(s, dt, dT, modal=False)
    assert (kappa.I[L.I_KAPPA], full.I[L.I_KAPPA]) == (1, 0)
    assert (kappa.grid.phi > 0) == (case != "poc" and case != "N=10")
    u = np.tile(pitch, (n + 1, 1))
    a, b = fast_trajectory(kappa, u), fast_trajectory(full, u)
    assert _rel(a.x, b.x) <= tol
    assert _rel(a.costate, b.costate) <= tol


def test_state_rows_skip_only_trailing_zero_columns():
    # the ẋ rows of the delayed (upper-rotor) states do not depend on A_d or the co-states
    s, tr = _ten_states(10)
    plan = build_plan(s, 0.05, tr.steady.terminal)
    n, nd, nc = plan.n, plan.nd, plan.nc
    width = n + nd + nc
    rows = plan.F[plan.I[L.O_AS] : plan.I[L.O_AS] + nd * width].reshape(nd, width)
    used = int(plan.I[L.I_ASW])
    assert used < n  # the A_d and E columns of these rows are zero for this model
    assert np.any(rows[:, used - 1] != 0.0) and not np.any(rows[:, used:])


def test_kernel_entry_points_refuse_arrays_that_are_not_contiguous():
    s, pitch = _poc(1.0)
    plan = build_plan(s, 0.05, np.zeros(s.n_costates))
    u = np.tile(pitch, (11, 2))[:, ::2]  # a strided view
    X, XDL, C = np.empty((11, plan.n)), np.empty((11, plan.nd)), np.empty((11, plan.nc))
    with pytest.raises(Exception, match="C-contiguous"):
        K.solve_loop(plan.F, plan.I, np.zeros(plan.state_len), u, 0, 11, X, XDL, C)
