"""The solver layer's contract: registry, step rules and their suggestions, RK4's stability bound,
the closed-form method's plumbing (issue 15: found by mutation testing)."""

import math
import sys

import numpy as np
import pytest

from coaxflow.inputs import Step
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.poc import PocCoaxialRotor, PocSingleRotor
from coaxflow.solvers import SOLVERS, StepSizeError, rk4_stable_step, solve
from coaxflow.system import DelaySystem

#: The real stability interval of classical RK4: |1 + z + z²/2 + z³/6 + z⁴/24| ≤ 1 for z ∈ [−2.7853, 0];
#: on the imaginary axis up to |z| = 2√2.
RK4_REAL = 2.785293563405282
RK4_IMAG = 2.0 * math.sqrt(2.0)


def test_every_solver_describes_itself_the_same_way():
    for name, solver in SOLVERS.items():
        assert solver.name == name
        assert repr(solver) == f"<solver {name!r}: order {solver.order}, periodic {solver.periodic}>"
    assert (SOLVERS["march"].order, SOLVERS["convolution"].order, SOLVERS["fast"].order, SOLVERS["closed-form"].order) == (4, 2, 4, None)


def test_every_solver_derives_from_the_base_and_shares_its_error():
    from coaxflow.solvers import Solver, base
    from coaxflow.solvers.fast import FastSolver, step_grid

    assert SOLVERS is base.SOLVERS and Solver is base.Solver and StepSizeError is base.StepSizeError
    assert all(isinstance(solver, Solver) for solver in SOLVERS.values())
    assert isinstance(SOLVERS["fast"], FastSolver)
    with pytest.raises(StepSizeError) as err:  # the fast grid's own rule raises the one error class
        step_grid(1.0, 0.5)
    assert type(err.value) is StepSizeError and err.value.suggested == 0.25
    assert issubclass(StepSizeError, ValueError)


def test_the_registry_refuses_a_name_taken_twice():
    from coaxflow.solvers import Solver, base

    class Twin(Solver):
        name = "fast"

    with pytest.raises(ValueError, match="^a solver named 'fast' is already registered$"):
        base.register(Twin())
    assert type(SOLVERS["fast"]).__name__ == "FastSolver"  # the registered one stays

    class Fresh(Solver):
        name = "test-only"

    fresh = Fresh()
    try:
        assert base.register(fresh) is fresh and SOLVERS["test-only"] is fresh
    finally:
        del SOLVERS["test-only"]


def test_no_solver_module_imports_from_the_package_that_registers_it():
    # the package imports every solver to register it; a solver importing a name back from the
    # package (even inside a function, as ``fast`` once did for StepSizeError) is an import cycle
    import ast
    from pathlib import Path

    import coaxflow.solvers as pkg

    folder = Path(pkg.__file__).parent
    modules = {p.stem for p in folder.glob("*.py")}
    found = []
    for path in sorted(folder.glob("*.py")):
        if path.name == "__init__.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module == "coaxflow.solvers":
                found += [f"{path.name}: {a.name}" for a in node.names if a.name not in modules]
    assert found == []


def test_rk4_stability_bound_is_the_edge_of_the_stability_region():
    assert rk4_stable_step(np.array([-2.0])) == pytest.approx(RK4_REAL / 2.0, rel=1e-9)
    assert rk4_stable_step(np.array([-0.5, -8.0])) == pytest.approx(RK4_REAL / 8.0, rel=1e-9)  # the fastest mode decides
    # a lightly damped pair near the imaginary axis: close to 2√2/ω
    assert rk4_stable_step(np.array([-1e-6 + 3j, -1e-6 - 3j])) == pytest.approx(RK4_IMAG / 3.0, rel=1e-3)
    assert rk4_stable_step(np.array([0.5, 2j])) == math.inf  # growing and undamped modes are the system's own
    h = rk4_stable_step(np.array([-400.0]))
    z = -400.0 * h
    assert abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) <= 1 + 1e-11  # at the edge, to round-off
    z = -400.0 * h * 1.001
    assert abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) > 1


@pytest.mark.parametrize("method", ["march", "convolution"])
def test_rk4_solvers_refuse_an_unstable_step_naming_the_bound(method):
    s = PocCoaxialRotor(k=40.0, h=1.3, spacing=1.0).system()  # −λ(1 + k) ≈ −86: stable for dt ≤ 0.0324
    bound = RK4_REAL / np.abs(np.linalg.eigvals(s.A)).max()
    with pytest.raises(StepSizeError, match=rf"^{method}: RK4 is unstable at dt = 0\.05 .*dt ≤ {bound:.4g}\); reduce dt or use method = 'fast'$"):
        solve(s, inputs=Step((1.0, 1.5)), terminal=[0.0], method=method, dt=0.05, t_end=1.0)
    solve(s, inputs=Step((1.0, 1.5)), terminal=[0.0], method=method, dt=0.025, t_end=0.5)  # below the bound: runs


def test_march_also_checks_the_backward_costate_march():
    # the co-state march runs with −Λ: a generator larger than the states' rates sets the bound
    s = PocSingleRotor(k=0.0, lam=60.0, depth=1.0).system()  # states: −60(1 + k); co-states −60
    with pytest.raises(StepSizeError, match="RK4 is unstable"):
        solve(s, inputs=Step((1.0,)), terminal=[0.0], method="march", dt=0.05, t_end=1.0)
    # slow states (−1), fast co-states (Λ = 100): only the march's bound, RK4_REAL/100 = 0.0279, refuses dt = 0.05
    fast_window = DelaySystem.build(
        A=[[-1.0]], A_delay=[[0.0]], B=[[1.0]], E_costate=[[0.1]], delay=1.0, generator=[[100.0]], forcing=[[100.0]],
        state_map=[[1.0]], input_map=[[0.0]], state_labels=("x",), input_labels=("u",), costate_labels=("d",))
    with pytest.raises(StepSizeError, match=rf"^march: RK4 is unstable at dt = 0\.05 .*dt ≤ {RK4_REAL / 100:.4g}\)"):
        solve(fast_window, inputs=Step((1.0,)), terminal=[0.0], method="march", dt=0.05, t_end=1.0)
    solve(fast_window, inputs=Step((1.0,)), terminal=[0.0], method="convolution", dt=0.05, t_end=1.0)  # exact kernel: no bound


def test_fast_suggests_a_step_that_divides_the_period():
    s = FiniteBladeCoaxial(blades=3, harmonics=2, states=1).system()
    T = s.dynamics_period
    assert T == pytest.approx(2 * math.pi / 3, rel=1e-15)
    with pytest.raises(StepSizeError) as err:
        SOLVERS["fast"].check_step(dt=0.05, delay=s.delay, period=T)
    assert err.value.suggested == pytest.approx(T / 42, rel=1e-14)  # ceil(T/0.05) = 42 steps per period
    assert "dt = 0.04986655006" in str(err.value)
    with pytest.raises(StepSizeError) as err:
        SOLVERS["fast"].check_step(dt=0.5, delay=1.0, period=None)  # fewer than 4 steps per delay
    assert err.value.suggested == pytest.approx(0.25, rel=1e-14)
    SOLVERS["fast"].check_step(dt=T / 42, delay=s.delay, period=T)  # the suggestion works


def test_reference_solvers_take_any_step_on_periodic_systems_and_fast_does_not():
    s = FiniteBladeCoaxial(blades=3, harmonics=2, states=1).system()
    u = lambda t: np.column_stack([np.where(t >= 0, 0.1, 0.0)] * 2 + [np.zeros_like(t)])  # noqa: E731
    for method in ("march", "convolution"):  # any dt: they evaluate the coefficients at the stage times
        tr = solve(s, inputs=u, terminal=np.zeros(s.n_costates), method=method, dt=0.05, t_end=0.5)
        assert tr.t.size == 11
    with pytest.raises(StepSizeError, match="divide the period"):
        solve(s, inputs=u, terminal=np.zeros(s.n_costates), method="fast", dt=0.05, t_end=0.5)
    with pytest.raises(StepSizeError, match="does not integrate periodic systems"):
        SOLVERS["closed-form"].check_system(s)


def test_closed_form_needs_its_model_and_returns_the_whole_grid():
    m = PocSingleRotor(k=0.8, depth=0.5)
    s = m.system()
    with pytest.raises(ValueError, match="^method 'closed-form' needs a model with a closed-form solution$"):
        solve(s, inputs=Step((1.0,)), terminal=[0.0], method="closed-form", dt=0.1, t_end=1.0)
    with pytest.raises(ValueError, match="closed-form"):
        solve(s, inputs=Step((1.0,)), terminal=[0.0], method="closed-form", dt=0.1, t_end=1.0, model=PocCoaxialRotor())
    tr = solve(s, inputs=Step((1.3,)), terminal=[0.0], method="closed-form", dt=0.1, t_end=1.0, model=m)
    np.testing.assert_allclose(tr.t, 0.1 * np.arange(11), rtol=1e-15)
    assert tr.x.shape == (11, 1) and tr.u[-1, 0] == 1.3  # the step's final value


def test_fast_refuses_input_samples_of_the_wrong_shape_and_is_silent_by_default(capsys, monkeypatch):
    """fast_trajectory takes (n_steps + 1, p) samples with at least two rows; the solver names the
    shape its inputs(t) must return; neither prints a progress bar unless asked."""
    from coaxflow.solvers.fast import build_plan, fast_trajectory

    system = PocCoaxialRotor(spacing=1.0).system()  # p = 2
    plan = build_plan(system, 0.1, np.zeros(system.n_costates))
    for bad in (np.zeros((5, 3)), np.zeros((1, 2)), np.zeros((5, 2, 1)), np.zeros(5)):
        with pytest.raises(ValueError, match=r"^inputs must have shape \(n_steps \+ 1, 2\), got "):
            fast_trajectory(plan, bad)
    assert fast_trajectory(plan, np.full((2, 2), 0.1)).x.shape == (2, system.n_states)  # two rows: one step
    with pytest.raises(ValueError, match=r"^inputs\(t\) must return shape \(11, 2\), got \(11, 1\)$"):
        SOLVERS["fast"](system, lambda t: np.zeros((len(t), 1)), np.zeros(system.n_costates), dt=0.1, n_steps=10)
    u = np.full((11, 2), 0.1)
    u[3:, 1] = np.nan  # the first non-finite sample is node 3
    with pytest.raises(ValueError, match=r"^inputs are non-finite at t = 0\.3$"):
        fast_trajectory(plan, u)
    capsys.readouterr()
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)  # even on a terminal
    SOLVERS["fast"](system, lambda t: np.full((len(t), 2), 0.1), np.zeros(system.n_costates), dt=0.1, n_steps=300)
    fast_trajectory(plan, np.full((301, 2), 0.1))
    assert capsys.readouterr().err == ""


def test_fast_progress_bar_counts_the_nodes_when_asked(capsys, monkeypatch):
    """progress=True: a 'fast' bar over the n_steps + 1 nodes, in steps, cleared when done."""
    from coaxflow.solvers.fast import build_plan, fast_trajectory

    system = PocCoaxialRotor(spacing=1.0).system()
    plan = build_plan(system, 0.1, np.zeros(system.n_costates))
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    capsys.readouterr()
    fast_trajectory(plan, np.full((301, 2), 0.1), progress=True)
    err = capsys.readouterr().err
    assert err.startswith("\rfast: ") and "/301 [" in err and "step/s]" in err, repr(err)
    assert err.endswith("\r") and not err.endswith("\n"), repr(err[-40:])  # leave=False: erased when done


def test_fast_reports_every_node_to_its_bar_once(monkeypatch):
    """The chunked loop hands each of the n_steps + 1 nodes to the progress bar exactly once."""
    from coaxflow.solvers import fast
    from coaxflow.solvers.fast import build_plan, fast_trajectory

    seen = {}

    class Bar:
        def __init__(self, total=None, **kw):
            seen.update(total=total, updates=[], **kw)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def update(self, n):
            seen["updates"].append(n)

    monkeypatch.setattr(fast, "tqdm", Bar)
    system = PocCoaxialRotor(spacing=1.0).system()
    plan = build_plan(system, 0.1, np.zeros(system.n_costates))
    assert fast_trajectory(plan, np.full((1001, 2), 0.1), progress=True).method == "fast"
    assert seen["total"] == 1001 and sum(seen["updates"]) == 1001 and seen["updates"][0] == 256, seen["updates"]


@pytest.mark.parametrize("method", ["fast", "march", "convolution"])
def test_every_solver_is_silent_unless_asked_and_then_names_itself(method, capsys, monkeypatch):
    """On a terminal too: no bar by default; with progress=True a bar named after the method over
    the n_steps + 1 nodes, in steps, erased when done (leave=False)."""
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    system = PocCoaxialRotor(spacing=1.0).system()
    kw = dict(inputs=Step((1.0, 1.5)), terminal=np.zeros(system.n_costates), method=method, dt=0.1, t_end=3.0)
    capsys.readouterr()
    solve(system, **kw)
    assert capsys.readouterr().err == ""
    solve(system, progress=True, **kw)
    err = capsys.readouterr().err
    assert err.startswith(f"\r{method}: ") and "/31 [" in err and "step/s]" in err and err.endswith("\r"), repr(err)


def test_rk4_stability_bound_samples_a_periodic_a_at_eight_phases():
    """For a(t) = a0 + a1 cos ωt the bound's eigenvalues are a(kT/8), k = 0..7."""
    from reference import ScalarDelayProblem

    from coaxflow.solvers import _rk4_eigenvalues

    p = ScalarDelayProblem(a0=-2.0, a1=0.5, omega=3.0)
    eig = np.sort(_rk4_eigenvalues(p.system()).real)
    assert np.allclose(eig, np.sort(-2.0 + 0.5 * np.cos(2 * np.pi * np.arange(8) / 8)), rtol=0, atol=1e-14)


def test_base_checks_name_the_bad_step_and_the_solvers_that_take_periodic_systems():
    from reference import ScalarDelayProblem

    for dt in (0.0, -0.1, math.inf, math.nan):
        with pytest.raises(StepSizeError, match=rf"^dt must be positive, got {dt}$"):
            SOLVERS["march"].check_step(dt=dt, delay=1.0, period=None)
    with pytest.raises(StepSizeError, match="^method 'closed-form' does not integrate periodic systems; "
                                            "use one of convolution, fast, march$"):
        SOLVERS["closed-form"].check_system(ScalarDelayProblem(a1=0.5).system())


def test_grid_steps_takes_one_step_and_long_runs_within_round_off():
    from coaxflow.solvers import grid_steps

    assert grid_steps(0.1, 0.1) == 1  # a single step is a grid
    assert grid_steps(0.07, 21000.0) == 300000  # 300000 · 0.07 = 21000.000000000004: relative round-off
    for dt, t_end in ((0.1, 0.25), (0.1, 0.0), (0.1, 0.04)):
        with pytest.raises(ValueError, match=rf"^t_end = {t_end} must be a positive integer multiple of dt = {dt}$"):
            grid_steps(dt, t_end)


def test_solve_checks_the_step_first_defaults_to_fast_and_takes_the_terminal_value_as_nc_numbers():
    from coaxflow.models.infinite import InfiniteBladeCoaxial

    s = InfiniteBladeCoaxial(states=2, spacing=0.4).system()  # two co-states
    u = Step((0.2, 0.25))
    for method in ("march", "convolution", "fast"):  # one message whatever the solver's own check would say
        for dt in (0.0, -0.1, math.inf, math.nan):
            with pytest.raises(ValueError, match=rf"^dt must be positive, got {dt}$"):
                solve(s, inputs=u, terminal=[0.0, 0.0], method=method, dt=dt, t_end=1.0)
        flat = solve(s, inputs=u, terminal=[0.01, 0.02], method=method, dt=0.05, t_end=0.5)
        row = solve(s, inputs=u, terminal=[[0.01, 0.02]], method=method, dt=0.05, t_end=0.5)  # any shape of nc numbers
        np.testing.assert_array_equal(row.x, flat.x)
        assert row.terminal.shape == (2,)
        with pytest.raises(ValueError):
            solve(s, inputs=u, terminal=[0.01], method=method, dt=0.05, t_end=0.5)  # one number for two co-states
    assert solve(s, inputs=u, terminal=[0.0, 0.0], dt=0.05, t_end=0.5).method == "fast"  # the default method
