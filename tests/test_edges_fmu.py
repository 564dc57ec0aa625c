"""The FMU on a new user's path (issue 28, item 2): fmpy's default ``simulate_fmu`` on every model
kind with ``validate_fmu`` clean, a ``DefaultExperiment`` and a unit on every real variable, any
communication step (fmpy shortens the last one to land on the stop time), and failed calls that
leave the process sound (a failing then a passing simulation in one process, in a subprocess)."""

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pythonfmu")
fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

import coaxflow  # noqa: E402
from coaxflow.fmu import build_fmu  # noqa: E402

SRC = str(Path(__file__).resolve().parents[1] / "src")
FLAP = {"flapping": True, "lock_number": 5.0, "p_squared": 1.08}
T3 = 2 * math.pi / 3
KINDS = {
    "poc-single": {"model": {"kind": "poc-single"}, "solver": {"dt": 0.05, "t_end": 2.0}},
    "poc-coaxial": {"model": {"kind": "poc-coaxial", "spacing": 1.0, **FLAP}, "solver": {"dt": 0.05, "t_end": 2.0}},
    "infinite-blade": {"model": {"kind": "infinite-blade", "states": 2, "spacing": 0.5}, "trim": {"C_T": 0.005},
                       "solver": {"dt": 0.05, "t_end": 2.0}},
    # dt = 0.05 does not divide T = 2π/3 and t_end = 2 is no whole number of steps: the config moves
    # both (StepAdjustedWarning); the FMU's DefaultExperiment has the moved values
    "finite-blade": {"model": {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 2, "climb": 0.1,
                               "spacing": 0.5, **FLAP},
                     "trim": {"mode": "pitch", "theta_U": 0.16, "theta_L": 0.16}, "solver": {"dt": 0.05, "t_end": 2.0}},
    "wind-turbines": {"model": {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 2, "climb": 1 / 6,
                                "spacing": 0.5, **FLAP},
                      "trim": {"mode": "wind-turbine"}, "solver": {"dt": T3 / 40, "t_end": T3, "terminal": "zero"}},
}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("edges_fmu")
    out = {}
    for name, data in KINDS.items():
        try:
            cfg = coaxflow.parse_config(data)
        except coaxflow.ConfigError as err:  # a key this branch's model tables do not know
            pytest.fail(f"{name}: {err}")
        out[name] = (cfg, build_fmu(cfg, folder / f"{name.replace('-', '_')}.fmu"))
    return out


@pytest.mark.filterwarnings("ignore::coaxflow.config.StepAdjustedWarning")
def test_default_simulate_fmu_on_every_model_kind(fmus):
    for name, (cfg, path) in fmus.items():
        assert validate_fmu(str(path)) == [], name
        md = fmpy.read_model_description(str(path))
        ex = md.defaultExperiment
        assert float(ex.startTime) == 0.0 and float(ex.stopTime) == pytest.approx(cfg.solver.t_end, rel=1e-12)
        assert float(ex.stepSize) == pytest.approx(cfg.solver.dt, rel=1e-12), name
        units = {u.name for u in md.unitDefinitions}
        for v in md.modelVariables:
            if v.type == "Real":
                assert v.unit in units, (name, v.name, v.unit)
        by = {v.name: v for v in md.modelVariables}
        assert by[next(n for n, v in by.items() if v.causality == "input")].unit == "rad"
        res = fmpy.simulate_fmu(str(path))  # fmpy's defaults: the DefaultExperiment
        assert res["time"][-1] == pytest.approx(cfg.solver.t_end, rel=1e-12), name
        ds = coaxflow.run(cfg)
        out = next(n for n in res.dtype.names if n.startswith("V_"))
        var, row = (out.split("[")[0], int(out.split("[")[1][:-1]) - 1) if "[" in out else (out, 0)
        ref = np.interp(res["time"], ds.t.values, ds[var].values.reshape(ds.sizes["t"], -1)[:, row])
        assert np.max(np.abs(res[out] - ref)) <= 1e-9 * max(1e-12, np.max(np.abs(ref))), name  # measured ≤ 1e-14


@pytest.mark.filterwarnings("ignore::coaxflow.config.StepAdjustedWarning")
def test_stop_time_off_the_grid_ends_with_a_partial_sub_step(fmus):
    cfg, path = fmus["finite-blade"]
    res = fmpy.simulate_fmu(str(path), stop_time=1.0)  # the case: fmpy shortens the last step
    assert res["time"][-1] == pytest.approx(1.0)
    ds = coaxflow.run(cfg)
    for X in "UL":
        name = f"V_{X}[1]" if f"V_{X}[1]" in res.dtype.names else f"V_{X}"
        ref = np.interp(res["time"], ds.t.values, ds[f"V_{X}"].values.reshape(ds.sizes["t"], -1)[:, 0])
        assert np.max(np.abs(res[name] - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_failed_calls_then_a_passing_simulation_in_one_process(fmus):
    """pythonfmu 0.7 releases the slave twice when a method raises and the instance is then freed
    (coaxflow.fmu's docstring); before the fix this script ended with SIGSEGV or 'corrupted
    double-linked list' (SIGABRT) in 3 of 6 runs.  Now no exception reaches pythonfmu: each
    failure is fmi2Discard with the message in the log, and the process exits 0."""
    path = str(fmus["poc-coaxial"][1])
    code = textwrap.dedent(f"""
        import fmpy
        from fmpy.fmi2 import FMU2Slave
        path = {path!r}
        md = fmpy.read_model_description(path)
        vr = {{v.name: v.valueReference for v in md.modelVariables}}
        statuses = []
        for case in ("rollback", "bad-parameter", "nan-step", "rollback"):
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(path),
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName=case)
            fmu.instantiate(loggingOn=True)
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            if case == "bad-parameter":
                fmu.setReal([vr["model.spacing"]], [-1.0])
            fmu.exitInitializationMode()
            if case != "bad-parameter":
                fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
            try:
                t, H = {{"rollback": (5.0, 0.1), "nan-step": (0.1, float("nan"))}}.get(case, (0.0, 0.1))
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=H)
                statuses.append("accepted")
            except Exception as exc:
                statuses.append(str(exc))
            fmu.freeInstance()
        try:
            fmpy.simulate_fmu(path, stop_time=0.5, start_values={{"model.spacing": -1.0}})
        except Exception as exc:
            statuses.append("simulate raised: " + str(exc))
        res = fmpy.simulate_fmu(path, stop_time=1.0, output_interval=0.1)
        assert abs(res["time"][-1] - 1.0) < 1e-12
        print("|".join(statuses))
    """)
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    for _ in range(2):  # the corruption showed in about half of the runs
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
        assert res.returncode == 0, f"exit {res.returncode}\n{res.stderr[-3000:]}"
        statuses = res.stdout.strip().splitlines()[-1].split("|")
        assert len(statuses) == 4 and all("status 2 (discard)" in s for s in statuses), statuses
