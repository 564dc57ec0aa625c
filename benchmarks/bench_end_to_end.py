"""End-to-end fixed costs of ``coaxflow.run`` (issue 25): ``fast`` against ``march``, and the
pre-run stability check's share of a run for the bench cases.

    python benchmarks/bench_end_to_end.py e2e [--repeat 5]     # the 1,200-step case, fast and march
    python benchmarks/bench_end_to_end.py check [--repeat 3]   # check / run for the bench cases

CPU seconds of this process (``time.process_time``), best of ``--repeat``; every run after a
first one (numba's caches loaded), the verdict cache cleared before each run, fast and march
interleaved.  One JSON line per figure on stdout, so two code versions can be run one after the
other (``PYTHONPATH=... python benchmarks/bench_end_to_end.py e2e``) and compared.
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings

#: Infinite-blade N = 4 with flapping, d = 1, dt = 0.05, 1,200 steps (t_end = 60).
E2E_CASE = {
    "model": {"kind": "infinite-blade", "states": 4, "spacing": 1.0, "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
    "trim": {"C_T": 0.01},
    "solver": {"dt": 0.05, "t_end": 60.0},
}


def bench_cases(t_end: float) -> dict[str, dict]:
    """The configurations of ``coaxflow bench``'s solver cases (poc-coaxial and infinite-blade N = 2,
    10, 20 with flapping, d = 1, their pitch and step) over ``t_end``."""
    flap = {"flapping": True, "lock_number": 5.0, "p_squared": 1.08}
    cases = {"poc-coaxial flapping d=1": {
        "model": {"kind": "poc-coaxial", "spacing": 1.0, **flap}, "trim": {"mode": "pitch", "theta_U": 1.0, "theta_L": 1.5},
        "solver": {"dt": 0.02, "t_end": t_end}}}  # fmt: skip
    for N in (2, 10, 20):
        cases[f"infinite-blade N={N} flapping d=1"] = {
            "model": {"kind": "infinite-blade", "states": N, "sigma": 0.1, "lift_slope": 5.73, "freestream": 0.1, "spacing": 1.0, **flap},
            "trim": {"mode": "pitch", "theta_U": 0.05, "theta_L": 0.05},
            "solver": {"dt": 0.025 if N == 20 else 0.05, "t_end": t_end},
        }
    return cases


def _clear_verdicts() -> None:
    from coaxflow.analysis import stability_summary

    stability_summary._VERDICTS.clear()


def _cpu(fn) -> float:
    _clear_verdicts()
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def e2e(repeat: int) -> None:
    import coaxflow

    cfgs = {m: coaxflow.parse_config({**E2E_CASE, "solver": {**E2E_CASE["solver"], "method": m}}) for m in ("fast", "march")}
    best = {m: float("inf") for m in cfgs}
    for m, cfg in cfgs.items():  # the first run in the process: caches, imports
        first = _cpu(lambda: coaxflow.run(cfg))
        print(json.dumps({"figure": "first run", "method": m, "cpu": first}), flush=True)
    for _ in range(repeat):
        for m, cfg in cfgs.items():
            best[m] = min(best[m], _cpu(lambda: coaxflow.run(cfg)))
    print(json.dumps({"figure": "e2e", "fast": best["fast"], "march": best["march"], "ratio": best["march"] / best["fast"],
                      "load": os.getloadavg()[0]}), flush=True)  # fmt: skip


def check(repeat: int, t_end: float, only: str = "") -> None:
    import coaxflow
    from coaxflow.analysis import stability_warning
    from coaxflow.models import build_model

    try:
        from coaxflow.blas import one_blas_thread
    except ImportError:  # the code before issue 25
        from threadpoolctl import threadpool_limits

        def one_blas_thread():
            return threadpool_limits(1)

    cases = {"1,200-step case (N=4, t_end = 60)": {**E2E_CASE, "solver": {**E2E_CASE["solver"], "method": "fast"}}}
    for name, table in (cases | bench_cases(t_end)).items():
        if only not in name:
            continue
        cfg = coaxflow.parse_config(table)
        system = build_model(cfg).system()
        coaxflow.run(cfg)  # warm
        run = min(_cpu(lambda: coaxflow.run(cfg, check_stability=False)) for _ in range(repeat))
        with one_blas_thread():  # as in a run
            chk = min(_cpu(lambda: stability_warning(system)) for _ in range(repeat))
        print(json.dumps({"figure": "check", "case": name, "t_end": cfg.solver.t_end, "check": chk, "run_without_check": run,
                          "share": chk / (run + chk), "load": os.getloadavg()[0]}), flush=True)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("e2e", "check"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--t-end", type=float, default=4000.0, help="span of the bench cases' runs (check; Ωt)")
    ap.add_argument("--only", default="", help="only the bench cases whose name contains this (check)")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    if args.what == "e2e":
        e2e(args.repeat)
    else:
        check(args.repeat, args.t_end, args.only)


if __name__ == "__main__":
    main()
