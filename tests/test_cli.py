"""The command line: exit codes, one-line errors, no partial output, the result schema."""

import json
import os
import stat
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
import xarray as xr

EXAMPLES = Path(__file__).parents[1] / "examples"


class _Result(NamedTuple):
    returncode: int
    stdout: str
    stderr: str


def _cli(*args):
    """``coaxflow ARGS`` in this process, as the installed command runs it: ``app()`` with
    ``sys.argv`` set (the result's ``history`` quotes it), stdout and stderr captured apart, the
    exit status from ``SystemExit``.  A subprocess per call paid the start-up every time; the few
    checks that need a real process (signals, ``python -m``) use :func:`_subprocess_cli`."""
    from typer.testing import CliRunner

    from coaxflow.cli import app

    argv = ["coaxflow", *map(str, args)]
    saved = sys.argv
    with CliRunner().isolation() as (out, err, _):
        sys.argv = argv
        try:
            app(argv[1:])
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        finally:
            sys.argv = saved
            sys.stdout.flush()
            sys.stderr.flush()
        return _Result(code, out.getvalue().decode(), err.getvalue().decode())


def _subprocess_cli(*args):
    return subprocess.run([sys.executable, "-m", "coaxflow.cli", *map(str, args)], capture_output=True, text=True)


def _write(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


GOOD = """
[model]
kind = "poc-coaxial"
spacing = 1.0
[solver]
method = "convolution"
dt = 0.05
t_end = 2.0
"""

INVALID = {
    "negative spacing": ("spacing = 1.0", "spacing = -1.0", "model.spacing"),
    "zero dt": ("dt = 0.05", "dt = 0.0", "solver.dt"),
    "unknown key": ("spacing = 1.0", "spacing = 1.0\ncolour = 3", "model.colour"),
    "flapping without parameters": ("spacing = 1.0", "spacing = 1.0\nflapping = true", "model.flapping"),
    "bad terminal": ("dt = 0.05", "dt = 0.05\nterminal = \"free\"", "solver.terminal"),
}


def _assert_rejected(tmp_path, text, field):
    """``coaxflow run`` on ``text``: exit 2, one line naming ``field``, nothing written."""
    cfg = _write(tmp_path, text)
    out = tmp_path / "r.nc"
    res = _cli("run", cfg, "--out", out)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], res.stderr
    assert "Traceback" not in res.stderr
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [cfg]  # no temporary left behind either


@pytest.mark.parametrize("case", sorted(INVALID))
def test_invalid_input_exits_2_with_one_line_and_no_output(tmp_path, case):
    old, new, field = INVALID[case]
    _assert_rejected(tmp_path, GOOD.replace(old, new), field)


def test_missing_config_and_bad_out_dir(tmp_path):
    res = _cli("run", tmp_path / "nope.toml", "--out", tmp_path / "r.nc")
    assert res.returncode == 2 and "cannot read" in res.stderr
    cfg = _write(tmp_path, GOOD)
    res = _cli("run", cfg, "--out", tmp_path / "no" / "r.nc")
    assert res.returncode == 2 and "--out" in res.stderr


def test_run_writes_the_result_schema(tmp_path):
    cfg = _write(tmp_path, GOOD)
    out = tmp_path / "r.nc"
    res = _cli("run", cfg, "--out", out)
    assert res.returncode == 0, res.stderr
    ds = xr.load_dataset(out, engine="h5netcdf")
    for name in ("alpha_U", "alpha_L", "delta_U"):
        assert ds[name].dims == ("t", "state")
    for name in ("V_U", "V_L", "V_UU", "V_UL", "V_LU", "V_LL"):
        assert ds[name].dims == ("t",)
    for key in ("theta_U", "theta_L", "method", "coaxflow_version", "model.spacing", "solver.dt", "trim.mode"):
        assert key in ds.attrs
    assert ds.attrs["method"] == "convolution"
    assert ds.t[-1] == 2.0
    assert ds.attrs["date_created"].endswith("Z") and f"coaxflow run {cfg} --out {out}:" in ds.attrs["history"]  # CF/ACDD


def test_trim_json(tmp_path):
    cfg = _write(tmp_path, GOOD)
    res = _cli("trim", cfg, "--json")
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert round(data["theta_U"], 2) == 1.06 and round(data["theta_L"], 2) == 1.94
    assert data["steady"]["alpha_U"] == pytest.approx([0.5])
    text = _cli("trim", cfg)
    assert "theta_U = 1.061572" in text.stdout


def test_plot(tmp_path):
    cfg = _write(tmp_path, GOOD.replace('kind = "poc-coaxial"', 'kind = "poc-coaxial"\nflapping = true\nlock_number = 5.0\np_squared = 1.08'))
    res = _cli("run", cfg, "--out", tmp_path / "r.nc")
    assert res.returncode == 0, res.stderr
    res = _cli("plot", tmp_path / "r.nc", "--out", tmp_path / "f.png")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"
    res = _cli("plot", tmp_path / "missing.nc", "--out", tmp_path / "g.png")
    assert res.returncode == 2 and not (tmp_path / "g.png").exists()
    res = _cli("plot", tmp_path / "r.nc", "--out", tmp_path / "g.txt")
    assert res.returncode == 2 and "--out" in res.stderr


def test_reproduce_rejects_unknown_chapter(tmp_path):
    res = _cli("reproduce", "chapter99", "--out", tmp_path / "figs")
    assert res.returncode == 2 and "chapter3" in res.stderr


def test_examples_run(tmp_path):
    for path in sorted(EXAMPLES.glob("*.toml")):
        if path.name.startswith("sweep_"):
            continue  # sweep files (a run config plus [sweep]) are run by tests/test_sweep.py
        res = _cli("run", path, "--out", tmp_path / f"{path.stem}.nc")
        assert res.returncode == 0, (path, res.stderr)


@pytest.mark.slow
def test_slow_examples_run(tmp_path):
    """examples/slow/: configurations that take tens of seconds (forward flight: the skewed-wake shapes)."""
    paths = sorted((EXAMPLES / "slow").glob("*.toml"))
    assert paths
    for path in paths:
        res = _cli("run", path, "--out", tmp_path / f"{path.stem}.nc")
        assert res.returncode == 0, (path, res.stderr)


def test_version():
    res = _subprocess_cli("--version")  # a real process: the exit status and the output of the installed command
    assert res.returncode == 0 and res.stdout.startswith("coaxflow ")


INF = """
[model]
kind = "infinite-blade"
states = 4
spacing = 0.2
[trim]
C_T = 0.01
[solver]
method = "convolution"
dt = 0.05
t_end = 3.0
[output]
r = [0.5, 0.8]
psi_deg = [0.0, 90.0]
"""

INF_INVALID = {
    "zero states": ("states = 4", "states = 0", "model.states"),
    "too many states": ("states = 4", "states = 64", "model.states"),
    "fractional states": ("states = 4", "states = 2.5", "model.states"),
    "negative freestream": ("spacing = 0.2", "spacing = 0.2\nfreestream = -0.1", "model.freestream"),
    "missing C_T": ("C_T = 0.01", "", "trim.C_T"),
    "total_lift for multi-state": ("C_T = 0.01", "C_T = 0.01\ntotal_lift = 1.0", "trim.total_lift"),
    "C_T too large": ("C_T = 0.01", "C_T = 0.5", "trim.C_T"),
    "POC key k": ("states = 4", "states = 4\nk = 1.0", "model.k"),
}


@pytest.mark.parametrize("case", sorted(INF_INVALID))
def test_infinite_blade_invalid_input(tmp_path, case):
    old, new, field = INF_INVALID[case]
    _assert_rejected(tmp_path, INF.replace(old, new), field)


def test_infinite_blade_run_and_trim_json(tmp_path):
    cfg = _write(tmp_path, INF)
    res = _cli("run", cfg, "--out", tmp_path / "r.nc")
    assert res.returncode == 0, res.stderr
    ds = xr.load_dataset(tmp_path / "r.nc", engine="h5netcdf")
    assert ds.V_L.dims == ("t", "r", "psi") and ds.V_L.shape[1:] == (2, 2)
    assert ds.alpha_U.dims == ("t", "state") and list(ds.state.values) == ["c0_1", "c0_2", "c0_3", "c0_4"]
    # axisymmetric (m = 0): both azimuths see the same velocity
    assert np.allclose(ds.V_L.isel(psi=0), ds.V_L.isel(psi=1), atol=1e-15)
    res = _cli("trim", cfg, "--json")
    data = json.loads(res.stdout)
    assert {"theta_U", "theta_L", "steady"} <= set(data)  # the keys it always had, and more (units, delay, ...)
    st = data["steady"]
    for key in ("r", "alpha_U", "alpha_L", "delta_U", "V_UU", "V_UL", "V_LU", "V_LL", "V_U", "V_L"):
        assert key in st
    assert st["r"] == [0.5, 0.8]
    assert st["alpha_U"][0] == pytest.approx(np.sqrt(3) / 4 * 0.01 / 0.1, rel=1e-10)
    res = _cli("plot", tmp_path / "r.nc", "--out", tmp_path / "f.png")
    assert res.returncode == 0, res.stderr


def test_fast_step_rules_name_solver_dt_and_a_step_that_works(tmp_path):
    # any dt ≤ d̄/4 works (here d̄ = 1: dt = 0.3 does not)
    cfg = _write(tmp_path, GOOD.replace('method = "convolution"', 'method = "fast"').replace("dt = 0.05", "dt = 0.3").replace("t_end = 2.0", "t_end = 2.4"))
    _assert_rejected(tmp_path, cfg.read_text(), "solver.dt")
    # periodic coefficients: a dt that does not divide the period is moved, not refused
    # (tests/test_edges_steps.py)


def test_default_method_is_fast(tmp_path):
    cfg = _write(tmp_path, GOOD.replace('method = "convolution"\n', ""))
    res = _cli("run", cfg, "--out", tmp_path / "r.nc")
    assert res.returncode == 0, res.stderr
    assert xr.load_dataset(tmp_path / "r.nc", engine="h5netcdf").attrs["method"] == "fast"


def test_bench_quick_prints_ratios(tmp_path):
    # two cases keep this a smoke test of the command (the whole quick set takes minutes under load)
    res = _cli("bench", "--quick", "--case", "poc-coaxial", "--case", "infinite-blade N=2 ", "--json", tmp_path / "b.json")
    assert res.returncode == 0, res.stderr
    assert {r["case"] for r in json.loads((tmp_path / "b.json").read_text())} == {
        "poc-coaxial flapping d=1", "infinite-blade N=2 flapping d=1"}
    bad = _cli("bench", "--case", "no such case")
    assert bad.returncode == 2 and "--case" in bad.stderr and "window scan N=10" in bad.stderr, bad.stderr
    assert "µs/step" in res.stdout and "× march" in res.stdout
    records = json.loads((tmp_path / "b.json").read_text())
    fast = [r for r in records if r["method"] == "fast" and "speedup" in r]
    # each case measures its own methods (the finite-blade cases have no march): every ratio is positive
    assert fast and all(v > 0 for r in fast for v in r["speedup"].values())
    assert any("march" in r["speedup"] for r in fast)


def test_unwritable_out_is_bad_input_and_checked_before_running(tmp_path):
    cfg = _write(tmp_path, GOOD)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        res = _cli("run", cfg, "--out", locked / "r.nc")
        if os.geteuid() != 0:  # root may write anyway
            assert res.returncode == 2 and "--out" in res.stderr, res.stderr
    finally:
        locked.chmod(0o700)
    res = _cli("run", cfg, "--out", "/proc/r.nc")
    assert res.returncode == 2 and "--out" in res.stderr, res.stderr
    res = _cli("run", cfg, "--out", tmp_path / "r.txt")
    assert res.returncode == 2 and ".nc" in res.stderr


def test_output_files_get_ordinary_permissions(tmp_path):
    cfg = _write(tmp_path, GOOD)
    out = tmp_path / "r.nc"
    assert _cli("run", cfg, "--out", out).returncode == 0
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~umask


@pytest.mark.parametrize("text, field", [
    ("states = 4", "model.states"),
    ("spacing = 0.2", "model.spacing"),
])
def test_wrong_types_are_not_coerced(tmp_path, text, field):
    bad = {"states = 4": "states = true", "spacing = 0.2": 'spacing = "0.2"'}[text]
    _assert_rejected(tmp_path, INF.replace(text, bad), field)


def test_plot_rejects_a_foreign_netcdf(tmp_path):
    xr.Dataset({"x": ("t", np.arange(3.0))}).to_netcdf(tmp_path / "other.nc", engine="h5netcdf")
    res = _cli("plot", tmp_path / "other.nc", "--out", tmp_path / "f.png")
    assert res.returncode == 2 and "not a coaxflow result" in res.stderr
    assert not (tmp_path / "f.png").exists()


def test_warnings_are_one_line(tmp_path):
    cfg = _write(tmp_path, INF.replace("states = 4", "states = 20").replace('method = "convolution"', 'method = "fast"'))
    res = _cli("run", cfg, "--out", tmp_path / "r.nc")
    assert res.returncode == 0, res.stderr
    warn = [ln for ln in res.stderr.splitlines() if "warning" in ln]
    assert warn and all(ln.startswith("coaxflow: warning: IllConditionedBasisWarning") for ln in warn)
    assert "models/infinite.py" not in res.stderr


# ---------------------------------------------------------------------------------------------
# Issue 13: a user's first hour.  One test (or more) per class; in-process through Typer's runner
# where a subprocess is not needed (each subprocess pays the ~2 s import).
# ---------------------------------------------------------------------------------------------

import signal  # noqa: E402
import textwrap  # noqa: E402
import time  # noqa: E402

from typer.testing import CliRunner  # noqa: E402

import coaxflow  # noqa: E402
from coaxflow import _io  # noqa: E402
from coaxflow.cli import app  # noqa: E402

UNSTABLE = """
[model]
kind = "poc-coaxial"
k = 0.0
h = 100.0
[solver]
t_end = 20.0
"""


def _run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _one_error_line(res, code, *needles):
    assert res.exit_code == code, (res.exit_code, res.stdout, res.stderr)
    errors = [ln for ln in res.stderr.splitlines() if not ln.startswith("coaxflow: warning:")]
    assert len(errors) == 1 and "Traceback" not in res.stderr, res.stderr
    for needle in needles:
        assert needle in errors[0], errors[0]
    return errors[0]


def test_unstable_system_warns_with_the_growth_rate_and_stops_before_overflow(tmp_path):
    """Item 1: k = 0, h = 100 grows ×e every 0.0386 (root 25.88); t_end = 20 gave V_L ≈ 1e225 and
    exit 0, t_end = 40 an internal error.  Now: a warning before running, then exit 3."""
    cfg = _write(tmp_path, UNSTABLE)
    out = tmp_path / "r.nc"
    for t_end in ("20.0", "40.0"):
        cfg.write_text(UNSTABLE.replace("20.0", t_end))
        res = _run("run", cfg, "--out", out)
        line = _one_error_line(res, 3, "diverged", "unstable", "nothing was written")
        assert "t = " in line and "Traceback" not in res.stderr
        warn = [ln for ln in res.stderr.splitlines() if ln.startswith("coaxflow: warning: UnstableSystemWarning")]
        assert len(warn) == 1 and "s = 25.88" in warn[0], res.stderr
        assert not out.exists()
    res = _run("trim", cfg)
    assert res.exit_code == 0
    assert "never reached" in res.stderr and "UnstableSystemWarning" in res.stderr
    cfg.write_text(UNSTABLE)
    with pytest.warns(coaxflow.simulation.UnstableSystemWarning, match="grows"), pytest.raises(coaxflow.simulation.DivergenceError, match=r"t = 1\.05"):
        coaxflow.run(cfg)  # ±1e12 is first passed at t = 1.05 (e^(25.88 t) from order one)


def test_absurd_trims_are_refused_naming_the_input_and_doubtful_ones_warned(tmp_path):
    """Item 2: freestream = 1e-4 gave θ_U = 92 rad, θ_L = 209 rad with exit 0."""
    base = INF.replace('method = "convolution"', 'method = "fast"').replace("dt = 0.05", "dt = 0.5").replace("t_end = 3.0", "t_end = 1.0")
    cfg = _write(tmp_path, base.replace("spacing = 0.2", "spacing = 0.2\nfreestream = 0.0001"))
    for cmd in (("trim", cfg), ("run", cfg, "--out", tmp_path / "r.nc")):
        line = _one_error_line(_run(*cmd), 2, "model.freestream", "rad (", "linear blade-element theory", "trim.C_T")
        assert line.startswith("coaxflow: error: model.freestream:")
    cfg.write_text(INF.replace("spacing = 0.2", "spacing = 0.2\nfreestream = 0.03"))  # θ = 0.52, 0.70 rad
    res = _run("trim", cfg)
    assert res.exit_code == 0 and "PitchRangeWarning" in res.stderr and "0.5 rad" in res.stderr
    pitch = _write(tmp_path, INF.replace("C_T = 0.01", 'mode = "pitch"\ntheta_U = 1.5\ntheta_L = 0.2'))
    _one_error_line(_run("trim", pitch), 2, "trim.theta_U")
    poc = _write(tmp_path, GOOD.replace("spacing = 1.0", "spacing = 1.0\n[trim]\nmode = \"pitch\"\ntheta_U = 50.0\ntheta_L = 50.0"))
    assert _run("trim", poc).exit_code == 0  # the proof of concept's pitch is in model units: no radian bound


def test_every_interrupt_is_one_line_128_plus_signal_and_keeps_the_old_file(tmp_path, monkeypatch):
    """Item 3: SIGINT, SIGTERM and SIGHUP during the netCDF write; Ctrl-C during the run."""
    cfg = _write(tmp_path, GOOD)
    out = tmp_path / "r.nc"
    out.write_bytes(b"old result")
    real = _io.netcdf_bytes
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        def serialize(ds, sig=sig):
            data = real(ds)
            os.kill(os.getpid(), sig)  # arrives while HDF5 is writing
            return data

        monkeypatch.setattr(_io, "netcdf_bytes", serialize)
        res = _run("run", cfg, "--out", out)
        _one_error_line(res, 128 + sig, "interrupted by " + signal.Signals(sig).name)
        assert out.read_bytes() == b"old result"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml", "r.nc"]  # no temporary
    monkeypatch.setattr(_io, "netcdf_bytes", real)

    def ctrl_c(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr("coaxflow.simulation.solve", ctrl_c)
    _one_error_line(_run("run", cfg, "--out", out), 130, "interrupted by SIGINT (Ctrl-C)")
    assert out.read_bytes() == b"old result"


def test_a_full_disk_is_exit_2_with_one_line_and_the_old_file_kept(tmp_path, monkeypatch):
    cfg = _write(tmp_path, GOOD)
    out = tmp_path / "r.nc"
    out.write_bytes(b"old result")

    def full(fd, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_io.os, "write", full)
    _one_error_line(_run("run", cfg, "--out", out), 2, "No space left on device", "nothing was written")
    assert out.read_bytes() == b"old result" and sorted(p.name for p in tmp_path.iterdir()) == ["c.toml", "r.nc"]


def test_ctrl_c_while_the_command_line_is_still_loading_exits_130_with_one_line():
    """Item 3: the SIGINT arrives while `coaxflow` imports its modules (before: a traceback)."""
    # Deterministic (a thread that waited for the handler raced the imports on a loaded machine):
    # the signal comes right after the package's first lines set the start-up handler, while the
    # rest of the start-up (the sleep stands for the remaining imports) has not run.
    code = textwrap.dedent("""
        import os, signal, sys, time
        sys.argv = ["coaxflow", "--version"]
        import coaxflow
        assert signal.getsignal(signal.SIGINT) is not signal.default_int_handler
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(30)
        from coaxflow.cli import app
        app()
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 130, (res.returncode, res.stdout, res.stderr)
    assert res.stderr.strip() == "coaxflow: interrupted while starting; nothing was written"


def test_the_memory_guard_refuses_huge_results_naming_the_keys(tmp_path):
    """Item 4: states = 20, t_end = 2000 at dt = 0.01 peaked at 465 MB; 5e6 steps would be ~12 GB."""
    cfg = _write(tmp_path, INF.replace("states = 4", "states = 20").replace('method = "convolution"', 'method = "fast"')
                 .replace("t_end = 3.0", "t_end = 250000.0"))
    line = _one_error_line(_run("run", cfg, "--out", tmp_path / "r.nc"), 2, "solver.t_end", "GB", "limit of 1.07 GB",
                           "solver.dt", "output.r", "model.states")
    assert "5,000,001 steps" in line
    size = coaxflow.simulation.estimate_result(coaxflow.load_config(cfg).replace(solver={"t_end": 2000.0, "dt": 0.01}))
    assert size.steps == 200_001 and size.bytes == 8 * 200_001 * size.per_step  # the 465 MB case: allowed
    assert not list(tmp_path.glob("*.nc"))
    many = _write(tmp_path, INF.replace("r = [0.5, 0.8]", f"r = [{', '.join(['0.5'] * 1001)}]"))
    _one_error_line(_run("run", many, "--out", tmp_path / "r.nc"), 2, "output.r", "at most 1000")


BAD_FILES = {
    "binary": bytes(range(256)) * 4,
    "latin-1": 'kind = "poc-coaxial" # café\n'.encode("latin-1"),
    "UTF-16": '[model]\nkind = "poc-coaxial"\n'.encode("utf-16"),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_non_utf8_configs_are_input_errors(tmp_path, name):
    """Item 5: binary, latin-1 and UTF-16 configs were "internal error" (exit 1)."""
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(BAD_FILES[name])
    _one_error_line(_run("run", cfg, "--out", tmp_path / "r.nc"), 2, "c.toml", "UTF-8")


@pytest.mark.parametrize("cmd", [("trim",), ("sweep", "--out", "s.nc"), ("stability",), ("response",)])
def test_every_command_that_reads_a_toml_file_refuses_non_utf8(tmp_path, cmd):
    """The class of item 5: one reader for every TOML file (the sweep file read its own before)."""
    cfg = tmp_path / "c.toml"
    cfg.write_bytes(BAD_FILES["latin-1"])
    args = [a if a != "s.nc" else tmp_path / a for a in cmd[1:]]
    _one_error_line(_run(cmd[0], cfg, *args), 2, "c.toml", "UTF-8")


def test_input_errors_that_were_internal_errors_are_exit_2(tmp_path):
    """Item 5: a 401-digit integer, a 300-character --out name, an unknown kind, reproduce into a
    directory it cannot write (refused before any work), plot of a result whose config_json is broken."""
    _one_error_line(_run("run", _write(tmp_path, GOOD.replace("spacing = 1.0", "k = " + "9" * 401)), "--out", tmp_path / "r.nc"),
                    2, "model.k", "401 digits", "64-bit")
    cfg = _write(tmp_path, GOOD)
    _one_error_line(_run("run", cfg, "--out", tmp_path / ("a" * 300 + ".nc")), 2, "--out", "too long")
    _one_error_line(_run("run", _write(tmp_path, GOOD.replace("poc-coaxial", "rotor")), "--out", tmp_path / "r.nc"),
                    2, "model.kind", "(got 'rotor')")
    t0 = time.perf_counter()
    _one_error_line(_run("reproduce", "chapter3", "--out", "/proc/figs"), 2, "--out", "cannot write")
    assert time.perf_counter() - t0 < 2.0  # before: 2.6 s of figures first
    ds = coaxflow.run(coaxflow.load_config(_write(tmp_path, GOOD)))
    ds.attrs["config_json"] = '{"model": {"kind": "poc-coaxial", "spacing": -1'
    _io.write_netcdf(ds, tmp_path / "broken.nc")
    _one_error_line(_run("plot", tmp_path / "broken.nc", "--out", tmp_path / "f.png"), 2, "config_json")
    assert not (tmp_path / "f.png").exists()


def test_usage_errors_are_one_line_and_help_works_with_h(capsys):
    """Items 5 and 11: Typer's framed 7-line box becomes one line (exit 2); -h is --help."""
    for args, needle in ((["run"], "Missing argument"), (["run", "x.toml"], "Missing option '--out'"), (["nosuch"], "No such command")):
        with pytest.raises(SystemExit) as ex:
            app(args)
        err = capsys.readouterr().err
        assert ex.value.code == 2 and err.count("\n") == 1 and needle in err and "╭" not in err, err
    with pytest.raises(SystemExit) as ex:
        app(["reproduce", "-h"])
    out = capsys.readouterr().out
    assert ex.value.code == 0 and "chapter3" in out and "chapter4" in out  # the choices in --help


def test_python_m_coaxflow_runs_the_command_line():
    res = subprocess.run([sys.executable, "-m", "coaxflow", "--version"], capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.startswith("coaxflow "), res.stderr


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A proof-of-concept and a multi-state result file (written in-process)."""
    d = tmp_path_factory.mktemp("results")
    poc = coaxflow.run({"model": {"kind": "poc-coaxial", "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
                        "solver": {"dt": 0.05, "t_end": 2.0}})
    multi = coaxflow.run({"model": {"kind": "infinite-blade", "states": 3, "spacing": 0.2}, "trim": {"C_T": 0.01},
                          "solver": {"dt": 0.05, "t_end": 2.0}, "output": {"r": [0.6, 0.8], "psi_deg": [0.0, 90.0]}})
    _io.write_netcdf(poc, d / "poc.nc")
    _io.write_netcdf(multi, d / "multi.nc")
    return d


def test_plot_any_variable_with_selection_format_and_dpi(results, tmp_path, monkeypatch):
    """Item 8: coaxflow plot RESULT --var NAME [--sel r=0.8 --sel psi=0] [--out] [--format] [--dpi]."""
    monkeypatch.chdir(tmp_path)
    multi = results / "multi.nc"
    res = _run("plot", multi, "--var", "V_L", "--sel", "r=0.8", "--sel", "psi=0")
    assert res.exit_code == 0, res.stderr
    assert (tmp_path / "multi_V_L.png").read_bytes()[:4] == b"\x89PNG"  # default name, here
    assert _run("plot", multi, "--var", "alpha_U", "--format", "pdf", "--dpi", "50").exit_code == 0
    assert (tmp_path / "multi_alpha_U.pdf").read_bytes()[:4] == b"%PDF"
    assert _run("plot", results / "poc.nc", "--var", "b_U", "--out", tmp_path / "b.svg").exit_code == 0
    assert "<svg" in (tmp_path / "b.svg").read_text()
    _one_error_line(_run("plot", multi, "--var", "V_L", "--sel", "r=0.75"), 2, "--sel r=0.75", "0.6, 0.8")
    _one_error_line(_run("plot", multi, "--var", "V_L", "--sel", "blade=1"), 2, "--sel blade", "t, r, psi")
    _one_error_line(_run("plot", multi, "--var", "nope"), 2, "--var", "V_L")
    _one_error_line(_run("plot", multi, "--var", "V_L", "--out", tmp_path / "x.png", "--format", "svg"), 2, "--format")
    _one_error_line(_run("plot", multi, "--var", "V_L", "--dpi", "0"), 2, "--dpi")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.svg", "multi_V_L.png", "multi_alpha_U.pdf"]


def test_export_writes_a_tidy_table_as_csv_or_parquet(results, tmp_path):
    """Item 9: one row per value, columns variable, the dimensions, value, units."""
    import pandas as pd
    import pyarrow.parquet as pq

    multi = results / "multi.nc"
    ds = xr.load_dataset(multi, engine="h5netcdf")
    res = _run("export", multi, "--format", "csv", "--out", tmp_path / "m.csv")
    assert res.exit_code == 0, res.stderr
    df = pd.read_csv(tmp_path / "m.csv")
    assert list(df.columns) == ["variable", "t", "state", "rotor", "r", "psi", "value", "units"]
    assert len(df) == sum(ds[v].size for v in ds.data_vars)
    v = df[(df.variable == "V_L") & (df.r == 0.8) & (df.psi == 90.0)].sort_values("t")
    np.testing.assert_array_equal(v.value.values, ds.V_L.sel(r=0.8, psi=90.0).values)
    assert set(df[df.variable == "pitch"].units) == {"rad"}
    assert _run("export", multi, "--out", tmp_path / "m.parquet", "--var", "V_L", "--var", "b_U").exit_code == 2
    assert _run("export", multi, "--out", tmp_path / "m.parquet", "--var", "V_L").exit_code == 0
    table = pq.read_table(tmp_path / "m.parquet")
    assert table.num_rows == ds.V_L.size
    meta = json.loads(table.schema.metadata[b"coaxflow"])
    assert meta["variables"]["V_L"]["units"] == "1" and meta["attrs"]["Conventions"].startswith("CF-")
    _one_error_line(_run("export", multi, "--out", tmp_path / "m.xlsx"), 2, "--format")


def test_init_prints_a_commented_template_that_runs_for_every_kind_and_schema_is_json(tmp_path):
    """Item 10: coaxflow init KIND (poc-single, poc-coaxial, infinite-blade, finite-blade), coaxflow schema."""
    import tomllib

    for kind in ("poc-single", "poc-coaxial", "infinite-blade", "finite-blade"):
        res = _run("init", kind)
        assert res.exit_code == 0, res.stderr
        assert res.stdout.count("# ") > 10  # commented
        cfg = coaxflow.parse_config(tomllib.loads(res.stdout))
        assert cfg.model.kind == kind
        ds = coaxflow.run(cfg)  # as printed
        assert float(ds.t[-1]) == pytest.approx(cfg.solver.t_end)
    _one_error_line(_run("init", "rotor"), 2, "KIND", "finite-blade")
    res = _run("schema")
    schema = json.loads(res.stdout)
    assert {"model", "trim", "solver", "output"} <= set(schema["properties"])


def test_trim_prints_units_and_a_one_screen_summary(tmp_path):
    """Item 11: more than `theta_U = 0.196454`; --json keeps its keys and adds units and the model's summary."""
    res = _run("trim", _write(tmp_path, INF))
    assert res.exit_code == 0, res.stderr
    text = res.stdout
    assert len(text.splitlines()) <= 24
    for needle in ("theta_U = ", " rad (", "°)", "per ΩR", "r/R", "V_L", "C_T_U = 0.01", "d̄ = 2 (Ωt)", "alpha_U"):
        assert needle in text, text
    wt = _write(tmp_path, "[model]\nkind = \"finite-blade\"\nblades = 3\nharmonics = 3\nclimb = 0.1\n[trim]\nmode = \"wind-turbine\"\n"
                "[solver]\ndt = 0.04986655006\nt_end = 1.047197551\n")
    data = json.loads(_run("trim", wt, "--json").stdout)
    assert {"theta_U", "theta_L", "steady", "C_T", "nu", "units", "delay"} <= set(data)
    assert data["nu"] == pytest.approx(-0.1 / 3) and data["units"]["theta_U"] == "rad" and data["periodic"] is True
    assert "revolution means" in _run("trim", wt).stdout


def _fake_study(out, progress=False):
    from coaxflow.plots import save, time_histories

    t = np.linspace(0.0, 1.0, 5)
    written = [save(time_histories({"a": (t, t)}, title=f"Fig. 9-{k}: case {k}", ylabel="V_L"), out / f"fig9_{k:02d}_case.png")
               for k in (2, 10, 3)]
    (out / "summary.json").write_text("{}")
    return written + [out / "summary.json"]


def test_reproduce_takes_format_and_dpi_writes_an_index_and_reports_each_figure(tmp_path, monkeypatch):
    """Items 8 and 12: figure files in the chosen format, index.md/index.json with numbers and
    captions, a plain progress line per figure when stderr is not a terminal."""
    from coaxflow.studies import STUDIES

    monkeypatch.setitem(STUDIES, "chapter9", _fake_study)
    out = tmp_path / "figs"
    res = _run("reproduce", "chapter9", "--out", out, "--format", "svg", "--dpi", "60")
    assert res.exit_code == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["fig9_02_case.svg", "fig9_03_case.svg", "fig9_10_case.svg", "index.json",
                                                     "index.md", "summary.json"]
    index = json.loads((out / "index.json").read_text())
    assert [f["figure"] for f in index["files"]] == ["9-2", "9-3", "9-10", None]  # in figure order
    assert index["files"][0] == {"file": "fig9_02_case.svg", "figure": "9-2", "caption": "case 2"}
    assert "- **Fig. 9-10.** [fig9_10_case.svg](fig9_10_case.svg): case 10" in (out / "index.md").read_text()
    assert "Fig." not in (out / "fig9_02_case.svg").read_text().split("case 2")[0][-200:]  # not in the drawn title
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("chapter9: figure")]
    assert len(lines) == 3 and lines[0].startswith("chapter9: figure 1 fig9_02_case.svg (")
    again = _run("reproduce", "chapter9", "--out", out)  # the count (and timings) of the last run give the time left
    assert "figure 1/3 fig9_02_case.png" in again.stderr and "s left)" in again.stderr


def test_trim_summary_prints_exact_zeros_without_a_sign():
    """The finite-blade example's sine states are exact zeros in axial flow (some −0.0): printed as 0."""
    import re

    res = _run("trim", EXAMPLES / "finite_blade.toml")
    assert res.exit_code == 0, res.output
    states = [line for line in res.output.splitlines() if line.startswith(("alpha_U", "alpha_L", "delta_U"))]
    assert len(states) == 3 and all("s1_2 = 0 " in line for line in states), states
    assert not re.search(r"= -0(\s|$)", res.output), res.output


def test_reproduce_passes_the_lift_slope_to_chapter6_only(tmp_path, monkeypatch):
    from coaxflow.studies import STUDIES

    seen = {}

    def fake6(out, *, progress=False, quick=False, lift_slope=5.73):
        seen["lift_slope"] = lift_slope
        out.mkdir(parents=True, exist_ok=True)
        return []

    monkeypatch.setitem(STUDIES, "chapter6", fake6)
    res = _run("reproduce", "chapter6", "--out", tmp_path / "a", "--lift-slope", "6.0")
    assert res.exit_code == 0, res.stderr
    assert seen == {"lift_slope": 6.0}
    _one_error_line(_run("reproduce", "chapter6", "--out", tmp_path / "b", "--lift-slope", "0"), 2, "--lift-slope", "(0, 10]")
    _one_error_line(_run("reproduce", "chapter6", "--out", tmp_path / "c", "--lift-slope", "nan"), 2, "--lift-slope")
    _one_error_line(_run("reproduce", "chapter3", "--out", tmp_path / "d", "--lift-slope", "6"), 2, "--lift-slope", "chapter6")
    assert not (tmp_path / "b").exists() and not (tmp_path / "d").exists()  # refused before any output
