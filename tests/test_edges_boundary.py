"""Memory safety at the compiled boundary (issue 28, item 11): every call into compiled code
(``Stepper.step``, ``step_into``, ``run``, ``restore`` then a step, the FMU's doStep) checks shape,
dtype, contiguity and writability first and refuses with a ValueError or TypeError.

Each test runs its cases in a fresh interpreter, so a write past a buffer (SIGSEGV, heap
corruption at exit) fails the test instead of killing the test run.
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")

PRELUDE = """
import json, sys
import numpy as np
from coaxflow.models.poc import Flapping, PocCoaxialRotor
from coaxflow.stepper import Stepper

system = PocCoaxialRotor(spacing=1.0, flapping=Flapping(5.0, 1.08)).system()
st = Stepper(system, dt=0.05)
ny = st.plan.ny
got = {}

def attempt(name, fn):
    try:
        fn()
        got[name] = "accepted"
    except (TypeError, ValueError) as exc:
        got[name] = type(exc).__name__ + ": " + str(exc)
"""


def _run(body: str) -> dict:
    """Run PRELUDE + body in a fresh interpreter; body fills ``got``; return it (the process must exit 0)."""
    code = PRELUDE + textwrap.dedent(body) + "\nprint(json.dumps(got))\n"
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, f"exit {res.returncode} (a negative code is a signal: a crash)\n{res.stderr[-3000:]}"
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_step_into_refuses_every_bad_output_buffer():
    got = _run("""
        u = np.array([1.0, 1.5])
        ro = np.zeros(ny); ro.flags.writeable = False
        cases = {
            "short": np.zeros(1), "empty": np.zeros(0), "long": np.zeros(ny + 3), "2d": np.zeros((ny, 1)),
            "int64": np.zeros(ny, dtype=np.int64), "float32": np.zeros(ny, dtype=np.float32),
            "big-endian": np.zeros(ny, dtype=">f8"), "strided": np.zeros(2 * ny)[::2], "read-only": ro,
            "list": [0.0] * ny, "none": None,
        }
        for name, out in cases.items():
            attempt(name, lambda out=out: st.step_into(u, out))
        got["n_after_refusals"] = st.n
        good = np.zeros(ny)
        attempt("good", lambda: st.step_into(u, good))
        got["n_after_good"] = st.n
        got["good_finite"] = bool(np.all(np.isfinite(good)) and np.any(good != 0.0))
    """)
    for name in ("short", "empty", "long", "2d", "strided", "read-only"):
        assert got[name].startswith("ValueError: out "), (name, got[name])
    for name in ("int64", "float32", "big-endian", "list", "none"):
        assert got[name].startswith("TypeError: out "), (name, got[name])
    assert "shape (4,)" in got["short"] and "float64" in got["int64"]
    assert got["n_after_refusals"] == 0  # a refused buffer takes no step
    assert got["good"] == "accepted" and got["n_after_good"] == 1 and got["good_finite"]


def test_step_and_run_refuse_bad_inputs_before_the_kernel():
    got = _run("""
        cases = {
            "step-short": lambda: st.step(np.array([1.0])),
            "step-long": lambda: st.step(np.arange(5.0)),
            "step-2d": lambda: st.step(np.ones((2, 2))),
            "step-object": lambda: st.step(np.array([1.0, None], dtype=object)),
            "step-complex": lambda: st.step(np.array([1.0, 1.0j])),
            "run-1d": lambda: st.run(np.ones(7)),
            "run-wide": lambda: st.run(np.ones((7, 3))),
            "run-3d": lambda: st.run(np.ones((7, 2, 1))),
            "run-bool": lambda: st.run(np.ones((7, 2), dtype=bool)),
            "run-str": lambda: st.run(np.full((7, 2), "1")),
            "run-nan": lambda: st.run(np.full((7, 2), np.nan)),
        }
        for name, fn in cases.items():
            attempt(name, fn)
        got["n"] = st.n
        # accepted layouts are converted, never passed on as they are
        Y1 = st.run(np.asfortranarray(np.tile([1.0, 1.5], (9, 2)))[:, :2].copy(order="F"))
        Y2 = Stepper(system, dt=0.05).run(np.tile(np.array([1, 1.5], dtype=np.float32), (9, 1))[::-1])
        got["run_views"] = bool(np.allclose(Y1, Y2, rtol=1e-6))
        ro = np.tile([1.0, 1.5], (3, 1)); ro.flags.writeable = False
        attempt("run-read-only-input", lambda: st.run(ro))
        attempt("run-int", lambda: st.run(np.ones((3, 2), dtype=np.int64)))
    """)
    for name in ("step-short", "step-long", "step-2d", "run-1d", "run-wide", "run-3d", "run-nan"):
        assert got[name].startswith("ValueError:"), (name, got[name])
    for name in ("step-object", "step-complex", "run-bool", "run-str"):
        assert got[name].startswith("TypeError:"), (name, got[name])
    assert got["n"] == 0 and got["run_views"]
    assert got["run-read-only-input"] == "accepted" and got["run-int"] == "accepted"  # inputs are only read


def test_restore_refuses_a_snapshot_that_does_not_fit():
    got = _run("""
        from dataclasses import replace
        st.reset(u0=(1.0, 1.5))
        snap = st.snapshot()
        cases = {
            "u0-long": replace(snap, u0=np.arange(50.0)),
            "u0-short": replace(snap, u0=np.zeros(1)),
            "u0-nan": replace(snap, u0=np.array([np.nan, 1.0])),
            "inputs-shape": replace(snap, inputs=np.zeros((2, 2))),
            "state-shape": replace(snap, state=np.zeros(3)),
            "index": replace(snap, step_index=-4),
        }
        for name, bad in cases.items():
            def go(bad=bad):
                st.restore(bad)
                st.step(1.0, 1.5)
            attempt(name, go)
        st.restore(snap)
        attempt("good", lambda: st.step(1.0, 1.5))
    """)
    for name in ("u0-long", "u0-short", "u0-nan", "inputs-shape", "state-shape", "index"):
        assert got[name].startswith("ValueError: snapshot"), (name, got[name])
    assert got["good"] == "accepted"


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_fmu_do_step_refuses_bad_steps_and_survives_them(tmp_path):
    pytest.importorskip("pythonfmu")
    pytest.importorskip("fmpy")
    import coaxflow
    from coaxflow.fmu import build_fmu

    cfg = coaxflow.parse_config({"model": {"kind": "poc-coaxial", "spacing": 1.0}, "solver": {"dt": 0.05, "t_end": 1.0}})
    path = build_fmu(cfg, tmp_path / "rotor.fmu")
    body = f"""
        import fmpy
        from fmpy.fmi2 import FMU2Slave
        path = {str(path)!r}
        md = fmpy.read_model_description(path)
        vr = {{v.name: v.valueReference for v in md.modelVariables}}

        def instance(log):
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(path),
                            modelIdentifier=md.coSimulation.modelIdentifier, instanceName="host")
            fmu.instantiate(loggingOn=True)
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            return fmu

        def logged(fmu):
            return " ".join(str(m) for m in getattr(fmu, "_log", []))

        for name, H in (("nan", float("nan")), ("negative", -0.1), ("zero", 0.0), ("inf", float("inf")),
                        ("huge", 1e300), ("nan-input", None)):
            fmu = instance([])
            try:
                if H is None:
                    fmu.setReal([vr["theta_U"]], [float("nan")])
                    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
                else:
                    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=H)
                got[name] = "accepted"
            except Exception as exc:
                got[name] = "refused: " + str(exc)
            fmu.freeInstance()
        fmu = instance([])
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.1)
        got["V_U"] = fmu.getReal([vr["V_U"]])[0]
        fmu.terminate()
        fmu.freeInstance()
    """
    got = _run(body)
    for name in ("nan", "negative", "zero", "inf", "huge", "nan-input"):
        assert got[name].startswith("refused: fmi2DoStep failed with status 2 (discard)"), (name, got[name])
    assert got["V_U"] != 0.0  # a fresh instance in the same process still steps


def test_fmu_refusals_name_the_communication_step():
    from coaxflow import fmu as F

    with pytest.raises(ValueError, match=r"^communication step nan: must be positive and finite$"):
        F.grid_step(float("nan"), 0.05, 1.0)
    with pytest.raises(ValueError, match=r"^communication step -0.1: must be positive and finite$"):
        F.grid_step(-0.1, 0.05, 1.0)
    assert F.grid_step(1e300, 0.05, 1.0) <= 0.05 * (1 + 1e-12)  # the grid of a huge first step is still ≤ dt
    assert F.MAX_SUBSTEPS == 10_000_000
