"""The arithmetic floor of a ``fast`` step (issue 25): its multiply-add count from the plan, the
loop that does exactly those products, and the bench records that report the step against it.

No timing is asserted here: the bench prints the ratios (docs/performance.md).
"""

import warnings

import numpy as np
import pytest

from coaxflow.bench import BenchCase, format_benchmarks, run_benchmarks
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping, PocCoaxialRotor
from coaxflow.solvers.fast import build_plan
from coaxflow.solvers.floor import ELEMENTWISE, MATVEC, Floor, Product, StepCost, step_cost

FLAP = Flapping(5.0, 1.08)


def _infinite_plan(N):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # conditioning warnings of large bases
        s = InfiniteBladeCoaxial(states=N, sigma=0.1, lift_slope=5.73, freestream=0.1, spacing=1.0, flapping=FLAP).system()
    return build_plan(s, 0.05, np.zeros(s.n_costates), ("V_U", "V_L"))


@pytest.mark.parametrize("N, figure", [(10, 3.7), (20, 12.8)])
def test_mac_count_matches_the_cost_model_hand_figures(N, figure):
    # docs/performance.md, "Cost model": 3.7k multiply-adds at N = 10, 12.8k at N = 20 (dt = 0.05, d = 1, flapping)
    plan = _infinite_plan(N)
    cost = step_cost(plan)
    n, nc, nd, p = plan.n, plan.nc, plan.nd, plan.p
    assert (n, nc, nd, p) == ((24, 10, 10, 2) if N == 10 else (44, 20, 20, 2))
    parts = dict((name, macs) for name, macs, _ in cost.table())
    w = n - 2  # the ẋ rows' columns up to the last nonzero one (22 at N = 10, 42 at N = 20; docs/performance.md)
    assert parts["state and co-state holds"] == n * (n + 4 * nd + 4 * nc)
    assert parts["input hold"] == 4 * n * p
    assert parts["newest load (I − GZ)⁻¹[G | H]"] + parts["x_m = q + Z f_m"] == nc * (n + p) + n * nc
    assert parts["κ = K f of the newest load"] == nc * nc
    assert parts["ẋ history rows [A | A_d | E]"] + parts["ẋ history rows B"] == nd * (w + p)
    # sliding window, modal: k_lo = 4 and n_hi = 3 end nodes and five block-sum products of n_c each
    assert parts["window"] == (4 + 3 + 5) * nc
    assert round(cost.macs(outputs=False) / 100) / 10 == figure
    assert cost.macs() - cost.macs(outputs=False) == plan.ny * (n + nd + nc + p)  # the stepper's outputs
    assert all(ph == 1 for _, _, ph in cost.table())  # constant coefficients: one copy of every matrix
    assert cost.streamed() == 8 * cost.macs() and cost.resident() == cost.streamed()


def test_periodic_plan_streams_one_copy_per_phase():
    s = FiniteBladeCoaxial(blades=3, harmonics=3, states=2, spacing=1.0, climb=0.1, flapping=FLAP).system()
    dt = (2 * np.pi / 3) / 20
    plan = build_plan(s, dt, np.zeros(s.n_costates), ("V_U",))
    cost = step_cost(plan)
    phases = dict((name, ph) for name, _, ph in cost.table())
    assert phases["state and co-state holds"] == 20 and phases["x_m = q + Z f_m"] == 20
    assert phases["κ = K f of the newest load"] == 1
    assert cost.resident(outputs=False) == 8 * sum(q.macs * q.phases for q in cost.products if not q.stepper_only)
    assert cost.resident() > 10 * cost.streamed()


def test_original_coordinates_count_full_matrices():
    s = PocCoaxialRotor(spacing=1.0, flapping=FLAP).system()
    modal = step_cost(build_plan(s, 0.02, np.zeros(s.n_costates), modal=True))
    full = step_cost(build_plan(s, 0.02, np.zeros(s.n_costates), modal=False, window="direct"))
    names = {name for name, _, _ in full.table()}
    assert "ċ twice (K, Φ_d K)" in names and "newest load's weight" in names
    window = dict((name, macs) for name, macs, _ in full.table())["window"]
    assert window == 50 * full.nc * full.nc  # direct, d̄/dt = 50 nodes of full n_c × n_c weights
    assert full.macs() >= modal.macs()


def _floor():
    prods = (Product("a", MATVEC, 7, 13, 3), Product("b", MATVEC, 4, 4), Product("c", ELEMENTWISE, 1, 9, 2),
             Product("out", MATVEC, 2, 5, 4, stepper_only=True))  # fmt: skip
    return Floor(StepCost(prods, 0, 0, 0, 0, 0))


def test_floor_loop_equals_numpy_and_uses_every_product():
    fl = _floor()
    assert fl.macs == 7 * 13 + 16 + 9 + 10
    X, Y = fl.run(11)
    Xr, Yr = fl.reference(11)
    np.testing.assert_allclose(X, Xr, rtol=1e-13, atol=0)
    np.testing.assert_allclose(Y, Yr, rtol=1e-13, atol=0)
    assert np.all(np.abs(Y) > 0)  # every result is computed
    for kind, rows, cols, ph, d0, xo, yo in fl.spec:  # and fed back into its operand
        fed = min(rows if kind == MATVEC else cols, cols)
        assert np.all(X[xo : xo + fed] != 1.0) and np.all(X[xo + fed : xo + cols] == 1.0)
    # every phase of every product enters: perturbing one entry of any stored matrix changes the result
    for kind, rows, cols, ph, d0, xo, yo in fl.spec:
        for q in range(ph):
            g = _floor()
            g.D = g.D.copy()
            g.D[d0 + q * rows * cols + rows * cols - 1] += 0.5
            Xg, Yg = g.run(11)
            assert not (np.array_equal(Xg, X) and np.array_equal(Yg, Y)), (rows, cols, q)
    Xs, Ys = _floor().run(11)  # unperturbed, the same loop gives the same numbers
    assert np.array_equal(Xs, X) and np.array_equal(Ys, Y)
    # continuing from step k equals running through
    X5, _ = fl.run(5)
    X11, Y11 = fl.run(6, start=5, X=X5)
    np.testing.assert_allclose(X11, X, rtol=1e-14, atol=0)
    assert Floor(StepCost(_floor().products, 0, 0, 0, 0, 0), outputs=False).macs == fl.macs - 10
    assert fl.seconds_per_step(50, 2) > 0


def test_bench_stepper_records_carry_the_floor_ratio():
    case = BenchCase("poc stepper", lambda: PocCoaxialRotor(spacing=1.0, flapping=FLAP).system(), dt=0.05, t_fast=20.0,
                     t_reference=0.0, pitch=(1.0, 1.5), methods=("fast",), stepper_dt=0.05, stepper_kernels=("generic",))  # fmt: skip
    recs = run_benchmarks([case], repeat=2)
    (st,) = [r for r in recs if r["method"] == "stepper"]
    system = case.build()
    from coaxflow.stepper import Stepper

    cost = step_cost(Stepper(system, dt=0.05, terminal="steady", steady_input=(1.0, 1.5), kernel="generic").plan)
    assert st["floor_macs"] == cost.macs() and st["floor_kb"] == pytest.approx(cost.streamed() / 1e3, rel=1e-12)
    assert st["floor_resident_mb"] == pytest.approx(cost.resident() / 1e6, rel=1e-12)
    assert st["floor_us_per_step"] > 0
    assert st["floor_ratio"] == pytest.approx(st["cpu_us_per_step"] / st["floor_us_per_step"], rel=1e-12)
    assert st["steps"] == 400 and st["us_per_step"] == pytest.approx(1e6 * st["seconds"] / st["steps"], rel=1e-12)
    assert all("floor_ratio" not in r for r in recs if r["method"] != "stepper")
    text = format_benchmarks(recs)
    assert f"{st['floor_ratio']:.2f}× floor" in text and "coaxflow.solvers.floor" in text
