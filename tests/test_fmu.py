"""The FMI 2.0 co-simulation FMU (coaxflow.fmu): fmpy's validation, agreement with `coaxflow run`
and with the stepper for a pitch step, sub-stepping, and bad parameters failing initialization."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pythonfmu")
fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

import coaxflow  # noqa: E402
from coaxflow.fmu import build_fmu, substeps  # noqa: E402
from coaxflow.models import build_model  # noqa: E402
from coaxflow.stepper import Stepper  # noqa: E402
from coaxflow.system import steady_state  # noqa: E402

FLAP = {"flapping": True, "lock_number": 5.0, "p_squared": 1.08}
POC = {"model": {"kind": "poc-coaxial", "spacing": 2.0, **FLAP}, "solver": {"dt": 0.02, "t_end": 3.0, "terminal": "zero"}}
MULTI = {
    "model": {"kind": "infinite-blade", "states": 4, "spacing": 0.5, **FLAP},
    "trim": {"C_T": 0.01},
    "solver": {"dt": 0.05, "t_end": 8.0, "terminal": "steady"},
    "output": {"r": [0.6, 0.8]},
}


@pytest.fixture(scope="module")
def poc_fmu(tmp_path_factory):
    cfg = coaxflow.parse_config(POC)
    return cfg, build_fmu(cfg, tmp_path_factory.mktemp("fmu") / "rotor.fmu")


@pytest.fixture(scope="module")
def multi_fmu(tmp_path_factory):
    cfg = coaxflow.parse_config(MULTI)
    return cfg, build_fmu(cfg, tmp_path_factory.mktemp("fmu") / "multi.fmu")


def test_fmu_passes_fmpy_validation_and_lists_its_variables(poc_fmu, multi_fmu):
    for _, path in (poc_fmu, multi_fmu):
        assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(multi_fmu[1]))
    by = {v.name: v for v in md.modelVariables}
    assert [n for n, v in by.items() if v.causality == "input"] == ["theta_U", "theta_L"]
    assert [n for n, v in by.items() if v.causality == "output"] == ["V_U[1]", "V_U[2]", "V_L[1]", "V_L[2]", "b_U", "b_L"]
    assert "r=0.8" in by["V_L[2]"].description
    params = {n for n, v in by.items() if v.causality == "parameter"}
    assert {"model.spacing", "model.states", "model.freestream", "model.lock_number", "trim.C_T", "solver.dt", "solver.terminal"} <= params
    assert by["model.states"].type == "Integer" and by["solver.terminal"].type == "String"
    tr = coaxflow.trim(multi_fmu[0])
    assert float(by["theta_U"].start) == pytest.approx(tr.pitch[0], rel=1e-15)


def _compare_with_run(cfg, path, step, names):
    """simulate_fmu with the inputs held at their start values (the trim), against `coaxflow run`."""
    res = fmpy.simulate_fmu(str(path), stop_time=cfg.solver.t_end, output_interval=step)
    ds = coaxflow.run(cfg)  # same pitch from t = 0: a step from rest
    idx = np.round(res["time"] / cfg.solver.dt).astype(int)
    worst = 0.0
    for fmu_name, var, row in names:
        ref = ds[var].values.reshape(ds.sizes["t"], -1)[idx, row]
        worst = max(worst, np.max(np.abs(res[fmu_name] - ref)) / np.max(np.abs(ref)))
    return worst


def test_constant_pitch_reproduces_run_poc(poc_fmu):
    cfg, path = poc_fmu
    worst = _compare_with_run(cfg, path, 0.1, [(n, n, 0) for n in ("V_U", "V_L", "b_U", "b_L")])
    assert worst <= 1e-9  # measured 6e-15 … 9e-15 (5 sub-steps of 0.02 per communication step)


def test_constant_pitch_reproduces_run_multistate(multi_fmu):
    cfg, path = multi_fmu
    names = [("V_U[1]", "V_U", 0), ("V_U[2]", "V_U", 1), ("V_L[1]", "V_L", 0), ("V_L[2]", "V_L", 1), ("b_U", "b_U", 0), ("b_L", "b_L", 0)]
    worst = _compare_with_run(cfg, path, 0.25, names)
    assert worst <= 1e-9  # measured 4e-15 … 6e-15, incl. t = 0 (steady terminal value: V_L(0) ≠ 0)


def _slave(path, log=None):
    """An instantiated, initialised FMU2Slave of ``path`` (log messages appended to ``log``)."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    md = fmpy.read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="host")
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: (log if log is not None else []).append(msg.decode()))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    fmu._keep_callbacks = cb
    fmu.instantiate(callbacks=cb, loggingOn=True)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def _drive(fmu, vr, u, H, outs):
    """Hold the pitch u[k] over communication step k of length H; the outputs after each step."""
    got = []
    for k in range(len(u)):
        fmu.setReal([vr["theta_U"], vr["theta_L"]], list(u[k]))
        fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        got.append(fmu.getReal([vr[n] for n in outs]))
    fmu.terminate()
    fmu.freeInstance()
    return got


def test_pitch_step_reproduces_the_stepper(multi_fmu):
    cfg, path = multi_fmu
    fmu, vr = _slave(path)
    outs = ["V_U[1]", "V_U[2]", "V_L[1]", "V_L[2]", "b_U", "b_L"]
    pitch = np.array(fmu.getReal([vr["theta_U_trim"], vr["theta_L_trim"]]))
    H, steps = 0.2, 40
    u = np.tile(pitch, (steps, 1))
    u[10:, 1] += 0.05  # the lower pitch steps at t = 2 (held over each communication step)
    u[25:, 0] -= 0.03
    got = _drive(fmu, vr, u, H, outs)
    system = build_model(cfg).system()
    st = Stepper(system, dt=H / 4, terminal=steady_state(system, pitch).terminal)  # 4 sub-steps of 0.05
    st.reset(u0=u[0])
    ref = st.run(np.repeat(u, 4, axis=0))[3::4]
    assert st.labels == ("V_U[r=0.6,psi=0]", "V_U[r=0.8,psi=0]", "V_L[r=0.6,psi=0]", "V_L[r=0.8,psi=0]", "b_U", "b_L")
    err = np.max(np.abs(np.array(got) - ref)) / np.max(np.abs(ref))
    assert err <= 1e-9  # measured 0 (bitwise the same steps)
    assert np.max(np.abs(ref[12] - ref[9])) > 1e-3  # the step did something


def _failure(path, output_interval=0.1, **kw):
    """simulate_fmu of a failing instance: the run ends at the start (fmi2Discard with fmi2Terminated
    at the first step; no exception reaches pythonfmu, coaxflow.fmu) with the error in the log."""
    log = []
    res = fmpy.simulate_fmu(str(path), stop_time=0.4, output_interval=output_interval,
                            logger=lambda *a: log.append(a[-1]), debug_logging=True, **kw)
    return res["time"], " ".join(m.decode() if isinstance(m, bytes) else str(m) for m in log)


@pytest.mark.parametrize(
    "values, field",
    [
        ({"model.spacing": -1.0}, "model.spacing"),
        ({"model.lock_number": 0.0}, "model.lock_number"),
        ({"trim.C_T": 0.5}, "trim.C_T"),
        ({"solver.terminal": "free"}, "solver.terminal"),
        ({"model.states": 0}, "model.states"),
        ({"model.freestream": 10.0}, "solver.dt"),  # d̄ = 0.5/10 is less than 4 steps of dt = 0.05
    ],
)
def test_bad_parameter_fails_initialization_naming_it(multi_fmu, values, field):
    times, log = _failure(multi_fmu[1], start_values=values)
    assert times[-1] == 0.0  # no step was taken
    assert f"parameter {field}:" in log, log


def test_substeps_follow_the_steppers_rule():
    from coaxflow.fmu import _allowed_step

    assert substeps(0.3, 0.02, 2.0) == 15  # 15 sub-steps of 0.02 (d̄ = 2 is 100 of them)
    assert _allowed_step(2.0, 2.0 / 4.5) and not _allowed_step(2.0, 2.0 / 3.9)  # any dt ≤ d̄/4
    assert substeps(2**0.5, 0.02, 2.0) == math.ceil(2**0.5 / 0.02)  # d̄/h need not be whole
    assert substeps(3.0, 1.0, 2.0) == 6  # 3 sub-steps of 1.0 > d̄/4: 6 of 0.5
    # a sub-step so short that the delay holds more than 100,000 of them is refused, naming a step
    with pytest.raises(ValueError, match=r"^communication step 1e-06: no split into m ≥ 1 equal sub-steps \(each ≤ "
                       r"solver.dt = 0.02\) gives a sub-step the stepper accepts \(at most d̄/4 = 0.5 for the delay "
                       r"d̄ = 2, and at most 100,000 sub-steps per delay\); use e.g. a communication step of 0.02$"):
        substeps(1e-6, 0.02, 2.0)
    assert substeps(0.02, 0.02, 2.0) == 1  # the suggestion works


def test_communication_steps_off_the_sub_step_grid_interpolate(poc_fmu):
    """Any communication step: the grid (5 sub-steps of 0.02 from the first step) stays; a point
    between two nodes is the linear interpolation of the node before and the node after it."""
    cfg, path = poc_fmu
    fmu, vr = _slave(path)
    got = []
    t = 0.0
    for H in (0.1, 0.2, 0.15, 0.013, 0.237):  # the last three end between grid nodes
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        t += H
        got.append((t, fmu.getReal([vr["V_U"], vr["V_L"]])))
    fmu.terminate()
    fmu.freeInstance()
    ds = coaxflow.run(cfg)
    worst = 0.0
    for t, (vu, vl) in got:
        for var, val in (("V_U", vu), ("V_L", vl)):
            ref = np.interp(t, ds.t.values, ds[var].values.reshape(ds.sizes["t"], -1)[:, 0])
            worst = max(worst, abs(val - ref) / np.max(np.abs(ds[var].values)))
    assert worst <= 1e-9  # measured 7e-15: the same nodes as `coaxflow run`, interpolated as np.interp


def test_cli_fmu_writes_a_valid_fmu(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[model]\nkind = "poc-coaxial"\n[solver]\ndt = 0.05\n')
    out = tmp_path / "rotor.fmu"
    res = subprocess.run([sys.executable, "-m", "coaxflow.cli", "fmu", str(cfg), "--out", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert validate_fmu(str(out)) == []
    bad = subprocess.run([sys.executable, "-m", "coaxflow.cli", "fmu", str(cfg), "--out", str(tmp_path / "rotor.zip")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--out" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "rotor.zip").exists()


# ---------------------------------------------------------------------------------------------
# finite blades: periodic coefficients, the fixed climb input, per-blade flapping outputs
# ---------------------------------------------------------------------------------------------

T3 = 2 * math.pi / 3  # the dynamics period of three blades
DT3 = T3 / 40  # the internal step divides it (fast's rule for periodic coefficients)
FINITE = {
    "model": {"kind": "finite-blade", "blades": 3, "harmonics": 3, "states": 2, "climb": 0.1, "spacing": 0.5, **FLAP},
    "trim": {"mode": "pitch", "theta_U": 0.1605, "theta_L": 0.1605},
    "solver": {"dt": DT3, "t_end": 100 * DT3, "terminal": "steady"},
    "output": {"r": [0.7], "psi_deg": [0.0, 90.0]},
}
FINITE_OUTPUTS = ["V_U[1]", "V_U[2]", "V_L[1]", "V_L[2]"] + [f"b_{X}[{q}]" for X in "UL" for q in (1, 2, 3)]


@pytest.fixture(scope="module")
def finite_fmu(tmp_path_factory):
    cfg = coaxflow.parse_config(FINITE)
    return cfg, build_fmu(cfg, tmp_path_factory.mktemp("fmu") / "finite.fmu")


def _finite_names():
    return [(f"V_{X}[{i + 1}]", f"V_{X}", i) for X in "UL" for i in range(2)] + [
        (f"b_{X}[{q}]", f"b_{X}", q - 1) for X in "UL" for q in (1, 2, 3)]


def test_finite_blade_fmu_reproduces_run(finite_fmu):
    cfg, path = finite_fmu
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    by = {v.name: v for v in md.modelVariables}
    assert [n for n, v in by.items() if v.causality == "input"] == ["theta_U", "theta_L"]  # the climb η is not a control
    assert [n for n, v in by.items() if v.causality == "output"] == FINITE_OUTPUTS
    assert "blade 2" in by["b_L[2]"].description and "psi_deg=90" in by["V_L[2]"].description
    assert {"model.harmonics", "model.climb", "model.advance_ratio", "solver.dt"} <= {n for n, v in by.items() if v.causality == "parameter"}
    # 5 sub-steps of T/40 per communication step; the steady terminal value makes V_L(0) ≠ 0
    worst = _compare_with_run(cfg, path, 5 * DT3, _finite_names())
    assert worst <= 1e-9  # measured 1.6e-15, incl. t = 0


def test_finite_blade_fmu_parameters_reach_the_model(finite_fmu):
    cfg, path = finite_fmu
    values = {"model.climb": 0.05, "model.lock_number": 6.0}
    res = fmpy.simulate_fmu(str(path), stop_time=40 * DT3, output_interval=4 * DT3, start_values=values)
    data = json.loads(json.dumps(FINITE))
    data["model"].update(climb=0.05, lock_number=6.0)
    data["solver"]["t_end"] = 40 * DT3
    ds = coaxflow.run(coaxflow.parse_config(data))
    idx = np.round(res["time"] / DT3).astype(int)
    for fmu_name, var, row in _finite_names():
        ref = ds[var].values.reshape(ds.sizes["t"], -1)[idx, row]
        assert np.max(np.abs(res[fmu_name] - ref)) <= 1e-9 * np.max(np.abs(ref))  # measured ≤ 2e-15


def test_finite_blade_pitch_steps_reproduce_the_stepper(finite_fmu):
    cfg, path = finite_fmu
    fmu, vr = _slave(path)
    pitch = np.array(fmu.getReal([vr["theta_U_trim"], vr["theta_L_trim"]]))
    H, steps = 4 * DT3, 30
    u = np.tile(pitch, (steps, 1))
    u[8:, 0] += 0.02  # the upper pitch steps at t = 8H, the lower at 18H
    u[18:, 1] -= 0.03
    got = _drive(fmu, vr, u, H, FINITE_OUTPUTS)
    system = build_model(cfg).system()
    from coaxflow.trim import operating_point

    st = Stepper(system, dt=DT3, terminal=operating_point(system, system.full_input(pitch)).terminal)
    st.reset(u0=u[0])
    ref = st.run(np.repeat(u, 4, axis=0))[3::4]
    assert st.labels[-6:] == ("b_U[1]", "b_U[2]", "b_U[3]", "b_L[1]", "b_L[2]", "b_L[3]")
    assert np.max(np.abs(np.array(got) - ref)) <= 1e-9 * np.max(np.abs(ref))  # measured 0
    assert np.max(np.abs(ref[10] - ref[7])) > 1e-4  # the step did something


def test_finite_blade_any_communication_step(finite_fmu):
    """A communication step with no split that divides the period (0.2 for T = 2π/3): the grid is
    the largest sub-step ≤ solver.dt that divides T (here solver.dt = T/40 itself)."""
    from coaxflow.fmu import grid_step

    cfg, path = finite_fmu
    assert grid_step(0.2, DT3, 5.0, period=T3) == pytest.approx(DT3, rel=1e-15)
    res = fmpy.simulate_fmu(str(path), stop_time=4.0, output_interval=0.2)
    assert res["time"][-1] == pytest.approx(4.0)
    ds = coaxflow.run(cfg)
    for fmu_name, var, row in _finite_names():
        ref = np.interp(res["time"], ds.t.values, ds[var].values.reshape(ds.sizes["t"], -1)[:, row])
        assert np.max(np.abs(res[fmu_name] - ref)) <= 1e-9 * np.max(np.abs(ref))  # measured ≤ 4e-15
    assert substeps(5 * DT3, DT3, 5.0, period=T3) == 5
    assert substeps(2 * T3, 0.1, 5.0, period=T3) == 42  # 2T/42 = T/21 ≤ 0.1 divides T
