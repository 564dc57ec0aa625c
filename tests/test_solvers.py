"""Reference solvers on delay problems with closed-form solutions (no rotor physics)."""

import math
import warnings

import numpy as np
import pytest

from coaxflow.inputs import Step
from coaxflow.solvers import SOLVERS, grid_steps, solve
from coaxflow.system import DelaySystem

REFERENCE = ("march", "convolution")


def _system(*, a=0.0, ad=0.0, e=0.0, lam=1.0, delay=1.0, G=0.0, H=1.0):
    return DelaySystem.build(
        A=[[a]], A_delay=[[ad]], B=[[1.0]], E_costate=[[e]], delay=delay,
        generator=[[lam]], forcing=[[lam]], state_map=[[G]], input_map=[[H]],
        state_labels=("x",), input_labels=("u",), costate_labels=("d",),
    )


def _method_of_steps(t, tau):
    """x' = x(t − τ) + 1 from rest: x = Σ_k (t − kτ)^{k+1}/(k+1)! over kτ ≤ t."""
    out = np.zeros_like(t)
    for k in range(int(t.max() / tau) + 1):
        s = np.clip(t - k * tau, 0.0, None)
        out += s ** (k + 1) / math.factorial(k + 1)
    return out


@pytest.mark.parametrize("method", REFERENCE)
def test_pure_delay_equation_matches_the_method_of_steps(method):
    tau = 0.75  # a multiple of dt: the solution's kinks at kτ fall on grid nodes
    traj = solve(_system(ad=1.0, delay=tau), inputs=Step((1.0,)), terminal=[0.0], method=method, dt=0.025, t_end=3.0)
    exact = _method_of_steps(traj.t, tau)
    assert np.max(np.abs(traj.x[:, 0] - exact)) < 1e-8


def _costate_driven(method, dt, delta_T=0.4, lam=1.7, tau=1.3):
    # x' = c, f = u = 1: c(t) = e^{−λτ}δ_T + e^{−λτ}(e^{λ min(t, τ)} − 1)
    traj = solve(_system(e=1.0, lam=lam, delay=tau), inputs=Step((1.0,)), terminal=[delta_T], method=method, dt=dt, t_end=2.6)
    m = np.minimum(traj.t, tau)
    c = math.exp(-lam * tau) * (delta_T + np.exp(lam * m) - 1.0)
    x = np.cumsum(np.r_[0.0, 0.5 * dt * (c[1:] + c[:-1])])
    return traj, c, x


@pytest.mark.parametrize("method, tol", [("march", 1e-9), ("convolution", 3e-5)])
def test_costate_window_of_a_constant_load(method, tol):
    # trapezoid error for this kernel: h²/12·λ²·|c| ≈ 2e-5 at h = 0.01; RK4 march: O(h⁴)
    traj, c, _ = _costate_driven(method, 0.01)
    assert np.max(np.abs(traj.costate[:, 0] - c)) < tol


@pytest.mark.parametrize("method, order", [("march", 4.0), ("convolution", 2.0)])
def test_convergence_order_on_a_coupled_delay_problem(method, order):
    # ẋ = −x + 0.5 x(t−τ) + 0.8 c + u with f = x: every coupling path active; reference at dt/8.
    sys_ = _system(a=-1.0, ad=0.5, e=0.8, lam=2.0, delay=0.6, G=1.0, H=0.3)

    def run(dt):
        return solve(sys_, inputs=Step((1.0,)), terminal=[0.2], method=method, dt=dt, t_end=3.0)

    ref = solve(sys_, inputs=Step((1.0,)), terminal=[0.2], method="march", dt=0.0125 / 4, t_end=3.0)
    errs = []
    for dt in (0.05, 0.025, 0.0125):
        tr = run(dt)
        stride = round(dt / (0.0125 / 4))
        errs.append(np.max(np.abs(tr.x[:, 0] - ref.x[::stride, 0])))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > order - 0.4), (errs, orders)
    assert np.all(orders < order + 0.8), (errs, orders)


def test_solve_rejects_bad_arguments():
    s = _system()
    with pytest.raises(ValueError, match="unknown method"):
        solve(s, inputs=Step((1.0,)), terminal=[0.0], method="euler", dt=0.1, t_end=1.0)
    with pytest.raises(ValueError, match="dt"):
        solve(s, inputs=Step((1.0,)), terminal=[0.0], method="march", dt=-0.1, t_end=1.0)
    with pytest.raises(ValueError, match="multiple"):
        grid_steps(0.3, 1.0)


def test_unstable_system_is_reported_not_returned_as_nan():
    s = _system(a=400.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the overflow is caught and reported, not warned about on the way
        # RK4 multiplies x by R(200) = 1 + 200 + 200²/2 + 200³/6 + 200⁴/24 = 6.8e7 per step of 0.5 and
        # the first step from rest gives x_1 ≈ 0.5·(1 + 100 + 200²/6 + 200³/24) = 1.7e5, so x_39 ≈ 1e303
        # and x_40 ≈ 5e310 > 1.8e308: the first non-finite state is at t = 40 · 0.5 = 20
        for method in ("convolution", "march"):
            with pytest.raises(FloatingPointError, match=rf"^{method}: non-finite state at t = 20 \(the system is unstable"):
                solve(s, inputs=Step((1.0,)), terminal=[0.0], method=method, dt=0.5, t_end=500.0)
    # fast names the node: x grows like e^{400 t} and overflows at t = 1.79 (measured)
    with pytest.raises(FloatingPointError, match=r"^fast: non-finite state or co-state at t = ([0-9.]+); the system is unstable$") as err:
        solve(s, inputs=Step((1.0,)), terminal=[0.0], method="fast", dt=0.01, t_end=20.0)
    t = float(err.value.args[0].split("t = ")[1].split(";")[0])
    assert 1.5 < t < 2.5 and abs(t / 0.01 - round(t / 0.01)) < 1e-6, t


def test_registry_lists_the_reference_methods():
    assert set(REFERENCE) <= set(SOLVERS)


# ---- every registered solver on analytic delay problems, constant and periodic -----------------
from reference import ScalarDelayProblem  # noqa: E402

_PROBLEMS = {
    "constant": ScalarDelayProblem(),
    "periodic": ScalarDelayProblem(a1=0.6, g1=0.4),  # a(t), g(t) with harmonics of ω = 3
}


def _step_for(solver, pb, P):
    """A step of the solver's grid: dividing the period (fast, periodic) or the delay."""
    if pb.periodic and solver.name == "fast":
        return pb.period / (2 * P)
    return pb.tau / (2 * P)


@pytest.mark.parametrize("problem", sorted(_PROBLEMS))
@pytest.mark.parametrize("name", sorted(k for k, v in SOLVERS.items() if not v.needs_closed_form))
def test_every_solver_converges_at_its_declared_order(name, problem):
    """Against the method of steps (tests/reference.py) in x and c, to 4 delays.

    Measured: fast 3.7-4.1 (constant and periodic, the periodic steps leave a fractional delay),
    march 4.0, convolution 2.0.
    """
    solver, pb = SOLVERS[name], _PROBLEMS[problem]
    if pb.periodic and not solver.periodic:
        pytest.skip(f"{name} does not integrate periodic systems")
    s = pb.system()
    T_end = 4.0 * pb.tau
    ref = pb.solve(T_end)
    errs = []
    for P in (16, 32, 64):
        dt = _step_for(solver, pb, P)
        n = int(math.floor(T_end / dt))
        tr = solve(s, inputs=Step((pb.u,)), terminal=[pb.dT], method=name, dt=dt, t_end=n * dt)
        r = ref(tr.t)
        errs.append(max(np.abs(tr.x[:, 0] - r[:, 0]).max(), np.abs(tr.costate[:, 0] - r[:, 1]).max()) / np.abs(r[:, 0]).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > solver.order - 0.45), (errs, orders)
    assert np.all(orders < solver.order + 0.8), (errs, orders)


def test_the_reference_solves_its_own_equations():
    # the method-of-steps reference: x(t − τ) it returns is its own x shifted, and c matches the
    # window integral of its own load by quadrature (independent of the ODE form it integrates)
    pb = _PROBLEMS["periodic"]
    ref = pb.solve(3.0)
    t = np.linspace(0.0, 3.0, 301)
    r = ref(t)
    np.testing.assert_allclose(r[90:, 2], ref(t[90:] - pb.tau)[:, 0], atol=1e-12)
    s = np.linspace(0.0, pb.tau, 4001)
    for t0 in (0.5, 1.7, 2.9):
        f = np.where(t0 - s > 0, (1 + pb.g1 * np.sin(pb.omega * (t0 - s))) * ref(t0 - s)[:, 0], 0.0)
        integrand = np.exp(-pb.lam * (pb.tau - s)) * pb.k * f
        c = np.exp(-pb.lam * pb.tau) * pb.dT + np.trapezoid(integrand, s)
        assert c == pytest.approx(ref(t0)[0, 1], abs=2e-7)  # trapezoid error at 4000 panels


def test_solvers_declare_what_they_support():
    assert SOLVERS["fast"].order == 4 and SOLVERS["fast"].periodic
    assert SOLVERS["march"].order == 4 and SOLVERS["march"].periodic
    assert SOLVERS["convolution"].order == 2
    assert SOLVERS["closed-form"].needs_closed_form and not SOLVERS["closed-form"].periodic


# ------------------------------------------------- the reference solvers' building blocks, alone
def test_propagator_falls_back_to_expm_for_a_defective_generator():
    """A Jordan block has no eigenbasis: e^{−Λs} = e^{−s}[[1, −s], [0, 1]] through scipy's expm."""
    from coaxflow.solvers._kernel import Propagator

    s = np.array([0.0, 0.5, 2.0])
    jordan = Propagator(np.array([[1.0, 1.0], [0.0, 1.0]]))
    exact = np.exp(-s)[:, None, None] * np.stack([[[1.0, -x], [0.0, 1.0]] for x in s])
    assert np.allclose(jordan(s), exact, rtol=1e-13, atol=1e-15)
    diag = Propagator(np.array([[2.0, 0.0], [0.0, 0.5]]))  # the eigen branch, same contract
    assert np.allclose(diag(s), np.stack([np.diag(np.exp(-np.array([2.0, 0.5]) * x)) for x in s]), rtol=1e-14)
    spiral = Propagator(np.array([[1.0, 2.0], [-2.0, 1.0]]))  # eigenvalues 1 ± 2i: complex eigen branch, real result
    rot = np.stack([[[math.cos(2 * x), -math.sin(2 * x)], [math.sin(2 * x), math.cos(2 * x)]] for x in s])
    out = spiral(s)
    assert out.dtype == float and np.allclose(out, np.exp(-s)[:, None, None] * rot, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("t_over_dt, panels", [(0.3, 1), (2.0, 2), (2.5, 3), (9.0, 8)])
def test_convolution_window_is_the_trapezoid_rule_on_ceil_of_loaded_over_dt_panels(t_over_dt, panels):
    """Eq. 3.37 (corrected): c(t) = e^{−Λd̄}δ_T + trapezoid of e^{−Λ(d̄−s)}K f(t−s) over the loaded
    part min(t, d̄), on ⌈loaded/dt⌉ equal panels; the kernel from scipy's expm, loads given."""
    import scipy.integrate
    import scipy.linalg

    from coaxflow.models.infinite import InfiniteBladeCoaxial
    from coaxflow.solvers.convolution import TrapezoidConvolution

    system = InfiniteBladeCoaxial(states=2, sigma=0.1, lift_slope=5.73, freestream=0.1, spacing=0.08).system()
    dt = system.delay / 8  # d̄ = 0.8: 8 steps
    delta_T = np.array([0.3, -0.2])
    conv = TrapezoidConvolution(system, delta_T, Step((0.1, 0.1)), dt)
    conv.loads = lambda history, tq: np.column_stack([np.cos(3.0 * tq), tq**2])  # f(t') for the history
    t = t_over_dt * dt
    s = np.linspace(0.0, min(t, system.delay), panels + 1)
    G, Kf = system.window.generator, system.window.forcing
    integrand = np.stack([scipy.linalg.expm(-G * (system.delay - x)) @ Kf @ [np.cos(3.0 * (t - x)), (t - x) ** 2]
                          for x in s])
    expected = scipy.linalg.expm(-G * system.delay) @ delta_T + scipy.integrate.trapezoid(integrand, s, axis=0)
    assert np.allclose(conv(t, None), expected, rtol=1e-13, atol=1e-15)
    assert np.allclose(conv(0.0, None), scipy.linalg.expm(-G * system.delay) @ delta_T, rtol=1e-13)  # nothing loaded


@pytest.mark.parametrize("t_over_dt", [0.0, 0.3, 2.5])
def test_march_window_takes_ceil_of_span_over_dt_equal_rk4_steps_on_each_segment(t_over_dt):
    """The backward march splits [0, d̄] at the loaded part min(t, d̄) (the load jumps at t' = 0) and
    takes ⌈span/dt⌉ equal RK4 steps on each segment; with a constant load the profile is
    δ(s) = e^{−Λs}δ_T + Λ⁻¹(I − e^{−Λs})K f on the loaded part (eq. 3.7), to RK4 accuracy."""
    import scipy.linalg

    from coaxflow.models.infinite import InfiniteBladeCoaxial
    from coaxflow.solvers.march import BackwardMarch

    system = InfiniteBladeCoaxial(states=2, sigma=0.1, lift_slope=5.73, freestream=0.1, spacing=0.08).system()
    dt = system.delay / 8
    delta_T = np.array([0.3, -0.2])
    march = BackwardMarch(system, delta_T, Step((0.1, 0.1)), dt)
    f = np.array([0.05, 0.02])
    march.loads = lambda history, tq: np.tile(f, (len(tq), 1))
    t = t_over_dt * dt
    s, values = march.profile(t, None)
    loaded = min(t, system.delay)
    n1 = math.ceil(loaded / dt - 1e-9) if loaded > 0 else 0
    n2 = math.ceil((system.delay - loaded) / dt - 1e-9)
    expected_s = np.concatenate([[0.0], np.linspace(0.0, loaded, n1 + 1)[1:],
                                 loaded + (system.delay - loaded) / n2 * np.arange(1, n2 + 1)])
    assert np.allclose(s, expected_s, rtol=0, atol=1e-15)
    G, K = system.window.generator, system.window.forcing
    E = [scipy.linalg.expm(-G * x) for x in s]
    forced = [e @ delta_T + np.linalg.solve(G, (np.eye(2) - e) @ K @ f) for e in E]
    on = s <= loaded + 1e-15
    exact = np.array([forced[i] if on[i] else E[i] @ np.linalg.solve(E[n1], forced[n1]) for i in range(len(s))])
    # measured: RK4 at h = dt = d̄/8 is within 8.5e-9 of the largest entry; 1e-7 leaves a 12× margin
    assert np.abs(values - exact).max() < 1e-7 * np.abs(exact).max(), np.abs(values - exact).max()


def test_window_loads_follow_a_periodic_input_map_alone():
    """f = G x + H(t) u with only H periodic (h0 + h1 cos ωt): the loads see H's harmonic."""
    from coaxflow.periodic import Harmonics
    from coaxflow.solvers.convolution import TrapezoidConvolution

    omega, h0, h1, g0 = 3.0, 0.5, 0.3, 1.5
    system = DelaySystem.build(
        A=[[-2.0]], A_delay=[[-0.5]], B=[[1.0]], E_costate=[[0.3]], delay=0.9,
        generator=[[2.0]], forcing=[[2.0]], state_map=[[g0]], input_map=[[h0]],
        state_labels=("x",), input_labels=("u",), costate_labels=("c",),
        period=2 * np.pi / omega, periodic={"input_map": Harmonics.from_lists([1], [[[h1]]], [[[0.0]]], (1, 1))},
    )  # fmt: skip
    strategy = TrapezoidConvolution(system, np.zeros(1), Step((2.0,)), 0.05)
    tq = np.array([0.1, 0.4, 1.3])
    f = strategy.loads(lambda t: np.sin(t)[:, None], tq)
    assert np.allclose(f[:, 0], g0 * np.sin(tq) + (h0 + h1 * np.cos(omega * tq)) * 2.0, rtol=1e-14)


def test_history_refuses_out_of_order_derivatives_and_an_early_query():
    from coaxflow.solvers._history import History

    hist = History(2, 0.1, 4)
    with pytest.raises(RuntimeError, match="^derivatives must be set in order$"):
        hist.set_derivative(1, np.ones(2))
    with pytest.raises(RuntimeError, match="^history queried after t = 0 before the first derivative is known$"):
        hist(0.05)
    assert np.array_equal(hist(np.array([-0.1, 0.0])), np.zeros((2, 2)))  # at rest up to t = 0


def test_history_is_the_cubic_hermite_interpolant_wherever_both_derivatives_are_known():
    """x(t) = t³ − t² (x(0) = 0, from rest) at nodes t_i = i h with its derivatives: Hermite is exact
    for cubics in every interval, the last one included; a node beyond the last derivative is refused."""
    from coaxflow.solvers._history import History

    h = 0.1
    x = lambda t: t**3 - t**2  # noqa: E731
    dx = lambda t: 3 * t**2 - 2 * t  # noqa: E731
    hist = History(1, h, 8)
    hist.set_derivative(0, np.array([dx(0.0)]))
    for i in range(1, 5):
        hist.push(np.array([x(i * h)]))
        hist.set_derivative(i, np.array([dx(i * h)]))
    tq = np.array([0.05, 0.17, 0.26, 0.33, 0.35, 0.399])  # the last interval is [0.3, 0.4]
    assert np.allclose(hist(tq)[:, 0], x(tq), rtol=0, atol=1e-15)
    hist.push(np.array([x(0.5)]))
    hist.push(np.array([x(0.6)]))  # two nodes without a derivative
    with pytest.raises(RuntimeError, match="^history has more than one node without a derivative$"):
        hist(0.45)
