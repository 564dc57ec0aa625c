"""Resources a sweep would use, refused before any work (issue 28 item 12): the number of cases,
the stacked result's memory, and local worker processes beyond the cores (the Python API)."""

from __future__ import annotations

import time
import warnings

import pytest

from coaxflow.config import ConfigError
from coaxflow.simulation import estimate_result
from coaxflow.sweep import plan_sweep, sweep
from coaxflow.sweep.backends import InProcess, Processes, WorkersCappedWarning, default_workers, make_backend
from coaxflow.sweep.plan import MAX_SWEEP_BYTES, MAX_SWEEP_CASES, check_sweep_size

POC = {"model": {"kind": "poc-coaxial"}, "solver": {"dt": 0.05, "t_end": 2.0}}


def test_ten_million_cases_are_refused_at_once():
    axes = {f"model.{k}": [0.1 * (i + 1) for i in range(10)] for k in ("k", "h", "spacing")}
    axes |= {"solver.t_end": [1.0 + i for i in range(10)], "trim.total_lift": [1.0 + i for i in range(10)],
             "solver.dt": [0.01 + 0.001 * i for i in range(100)]}  # fmt: skip
    t0 = time.process_time()
    with pytest.raises(ConfigError, match=r"^sweep: 10 × 10 × 10 × 10 × 10 × 100 = 10,000,000 cases, more than the 50,000"):
        plan_sweep(POC, axes)
    assert time.process_time() - t0 < 1.0  # no case was built (10⁷ configurations took a minute and 1.1 GiB)
    ok = {"model.k": [0.1 * (i + 1) for i in range(50)], "model.h": [0.5, 1.0]}
    assert len(plan_sweep(POC, ok)) == 100 <= MAX_SWEEP_CASES


def test_stacked_result_too_large_is_refused_naming_the_keys():
    base = {"model": {"kind": "infinite-blade", "states": 6}, "trim": {"C_T": 0.01}, "solver": {"dt": 0.01, "t_end": 400.0},
            "output": {"r": [0.1 * i for i in range(1, 10)], "psi_deg": [0.0, 90.0, 180.0, 270.0]}}  # fmt: skip
    axes = {"model.spacing": [0.5 * (i + 1) for i in range(10)], "trim.C_T": [0.005 + 0.001 * i for i in range(6)]}
    with pytest.raises(ConfigError, match=r"^sweep: 60 cases would stack to about .* GB \(limit 4\.29 GB; the first case alone "
                       r".* MB\); give fewer cases, a shorter solver\.t_end, a larger solver\.dt or fewer \[output\] stations$"):
        sweep(base, axes, workers=1, progress=False)  # before any case runs
    # the estimate is the run's own, scaled by the cases
    plan = plan_sweep(base, {"model.spacing": [0.5]})
    one = estimate_result(plan.configs[0]).bytes
    check_sweep_size(plan.configs * int(MAX_SWEEP_BYTES // one))  # at the limit: accepted
    with pytest.raises(ConfigError):
        check_sweep_size(plan.configs * (int(MAX_SWEEP_BYTES // one) + 1))
    # a per-case reduction stores a few numbers per case: no stacked-result limit (the plan is fine)
    assert len(plan_sweep(base, axes)) == 60


def test_api_caps_local_workers_at_the_cores():
    cores = default_workers()
    with pytest.warns(WorkersCappedWarning, match=rf"^workers: 10000 requested, this machine gives the process {cores} core"):
        backend = make_backend(10_000, None, n_batches=50)
    try:
        assert backend.slots == cores
        assert isinstance(backend, Processes if cores > 1 else InProcess)
    finally:
        backend.close()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = make_backend(1, None, n_batches=50)
        assert isinstance(b, InProcess)


def test_the_size_check_takes_a_momentum_flow_sweep():
    """``freestream = "momentum"`` is solved with the trim: the estimate must not build the model
    from the config alone (it refused to before the estimate used a stand-in flow value)."""
    from pathlib import Path

    from coaxflow.config import load_config

    cfg = load_config(Path(__file__).resolve().parents[1] / "examples" / "harrington_rotor1.toml")
    assert cfg.model.freestream == "momentum"
    check_sweep_size([cfg] * 3)
    plain = cfg.replace(model={"freestream": 0.1})
    with pytest.raises(ConfigError, match="would stack to about"):
        check_sweep_size([cfg] * (int(MAX_SWEEP_BYTES // estimate_result(plain).bytes) + 1))


def test_the_case_limit_is_exact():
    from coaxflow.sweep.plan import _axes, _check_case_count

    _check_case_count(_axes({"model.k": list(range(MAX_SWEEP_CASES)), "model.h": [1.0]}))
    with pytest.raises(ConfigError, match=rf"^sweep: {MAX_SWEEP_CASES + 1} × 1 = {MAX_SWEEP_CASES + 1:,} cases"):
        _check_case_count(_axes({"model.k": list(range(MAX_SWEEP_CASES + 1)), "model.h": [1.0]}))


def test_the_stacked_estimate_is_the_sum_of_each_case_s_own_estimate():
    """Cases that differ in stations, steps and co-state profiles: the scaled first-case estimate
    against estimate_result of every case, built one by one (the limit set at that sum)."""
    from coaxflow.config import parse_config

    base = {"model": {"kind": "infinite-blade", "states": 4, "spacing": 0.5}, "trim": {"C_T": 0.01},
            "solver": {"dt": 0.05, "t_end": 10.0}, "output": {"r": [0.5, 0.7], "psi_deg": [0.0], "profile_times": [2.0]}}  # fmt: skip
    wide = {**base, "output": {"r": [0.1 * i for i in range(1, 10)], "psi_deg": [0.0, 90.0, 180.0], "profile_times": [2.0]},
            "solver": {"dt": 0.05, "t_end": 30.0}}  # fmt: skip
    configs = [parse_config(base)] + [parse_config(wide)] * 3
    total = sum(estimate_result(c).bytes for c in configs)
    check_sweep_size(configs, limit=total * (1 + 1e-12))
    with pytest.raises(ConfigError, match="would stack to about"):
        check_sweep_size(configs, limit=total * (1 - 1e-9))
