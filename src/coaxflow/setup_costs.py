"""Where the time of one ``coaxflow run`` goes, stage by stage (``coaxflow bench --setup``).

Each configuration is measured in a fresh interpreter (``python -m coaxflow.setup_costs CONFIG``,
one JSON line on stdout), so that the imports are paid as a user pays them.  The stages follow
:func:`coaxflow.simulation.run` with the public functions it uses:

* ``import``: the modules a run needs (``coaxflow.simulation``, the fast solver, xarray, the netCDF writer);
* ``config``: :func:`coaxflow.config.load_config`;
* ``model``: the model and its :class:`~coaxflow.system.DelaySystem` (with ``freestream = "momentum"``
  the operating point, which solves the mass flow with the trim: then ``trim`` is 0);
* ``trim``: :func:`coaxflow.simulation.trim` without its stability check;
* ``stability``: the pre-run check, :func:`coaxflow.analysis.stability_warning`;
* ``plan``: :func:`coaxflow.solvers.fast.build_plan` (the step operators);
* ``first step``: the compiled loop on one step (numba's cache loaded, or compiled);
* ``steps``: the compiled loop over the whole run (``per_step_us`` = its time per step);
* ``result``: :func:`coaxflow.solution.to_dataset` and the netCDF file (in a private temporary folder).

Wall seconds, one run each (the machine's load shows in them; compare rows of one table).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["STAGES", "setup_costs", "measure", "format_setup"]

#: The stages, in the order a run goes through them.
STAGES = ("import", "config", "model", "trim", "stability", "plan", "first step", "steps", "result")


def measure(path: str | Path) -> dict:
    """The stage times (s) of one run of ``path`` in this interpreter (see the module docstring);
    meaningful for ``import`` only in a fresh one."""
    t = {}
    t0 = time.perf_counter()
    import numpy as np

    from coaxflow import analysis, simulation
    from coaxflow._io import write_netcdf
    from coaxflow.config import load_config
    from coaxflow.models import build_model
    from coaxflow.paths import private_directory
    from coaxflow.performance import needs_operating_point, operating_point
    from coaxflow.solution import to_dataset
    from coaxflow.solvers.fast import build_plan, fast_trajectory

    t1 = time.perf_counter()
    t["import"] = t1 - t0
    config = load_config(path)
    if config.solver.method != "fast":
        raise ValueError(f"{path}: solver.method = {config.solver.method!r}; the set-up table times the fast solver")
    t2 = time.perf_counter()
    t["config"] = t2 - t1
    if needs_operating_point(config):
        op = operating_point(config)
        model, system, tr = op.model, op.system, op.trim
        t3 = t4 = time.perf_counter()
    else:
        model = build_model(config)
        system = model.system()
        t3 = time.perf_counter()
        tr = simulation.trim(config, model=model, system=system, check_stability=False)
        t4 = time.perf_counter()
    t["model"], t["trim"] = t3 - t2, t4 - t3
    analysis.stability_warning(system)
    t5 = time.perf_counter()
    t["stability"] = t5 - t4
    s = config.solver
    delta_T = tr.steady.terminal if s.terminal == "steady" else np.zeros(system.n_costates)
    plan = build_plan(system, s.dt, delta_T)
    t6 = time.perf_counter()
    t["plan"] = t6 - t5
    n = max(1, round(s.t_end / plan.dt))
    u = np.asarray(simulation.pitch_signal(config, tr.pitch, system.fixed_values)(plan.dt * np.arange(n + 1)), dtype=float)
    fast_trajectory(plan, u[:2])
    t7 = time.perf_counter()
    t["first step"] = t7 - t6
    traj = fast_trajectory(plan, u)
    t8 = time.perf_counter()
    t["steps"] = t8 - t7
    ds = to_dataset(model=model, system=system, traj=traj, pitch=tr.pitch, config=config)
    with private_directory() as folder:
        write_netcdf(ds, Path(folder) / "result.nc")
    t["result"] = time.perf_counter() - t8
    return {"config": str(path), "kind": config.model.kind, "steps_count": n, "per_step_us": 1e6 * t["steps"] / n,
            "seconds": t, "total": sum(t.values())}  # fmt: skip


def setup_costs(paths, *, log=None) -> list[dict]:
    """:func:`measure` for each configuration path, each in a fresh interpreter."""
    out = []
    for path in paths:
        res = subprocess.run([sys.executable, "-m", "coaxflow.setup_costs", str(path)], capture_output=True, text=True)
        if res.returncode != 0:
            tail = (res.stderr.strip().splitlines() or ["no message"])[-1]
            raise RuntimeError(f"set-up costs of {path}: {tail}")
        rec = json.loads(res.stdout.strip().splitlines()[-1])
        out.append(rec)
        if log is not None:
            log(f"{Path(path).name}: {rec['total']:.2f} s")
    return out


def format_setup(records: list[dict]) -> str:
    """The table: one row per configuration, one column per stage (s), the total, µs per step."""
    head = f"{'config':28s}" + "".join(f"{s:>11s}" for s in STAGES) + f"{'total':>9s}{'µs/step':>10s}"
    lines = [head, "-" * len(head)]
    for r in records:
        lines.append(f"{Path(r['config']).name:28s}" + "".join(f"{r['seconds'][s]:11.3f}" for s in STAGES)
                     + f"{r['total']:9.2f}{r['per_step_us']:10.2f}")  # fmt: skip
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - run by setup_costs in a fresh interpreter
    import warnings

    warnings.simplefilter("ignore")
    print(json.dumps(measure(sys.argv[1]), default=float))
