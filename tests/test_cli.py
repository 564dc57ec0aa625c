"""The command line: exit codes, one-line errors, no partial output, the result schema."""

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

EXAMPLES = Path(__file__).parents[1] / "examples"


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "coaxflow.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd)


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
    "t_end not multiple": ("t_end = 2.0", "t_end = 2.01", "solver.t_end"),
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


def test_version():
    res = _cli("--version")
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
    assert set(data) == {"theta_U", "theta_L", "steady"}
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
    # periodic coefficients (3 blades: T = 2π/3): dt must divide T, and the message names one that does
    fb = """
[model]
kind = "finite-blade"
blades = 3
harmonics = 3
[trim]
mode = "pitch"
theta_U = 0.16
theta_L = 0.16
[solver]
dt = 0.05
t_end = 1.0
"""
    res = _cli("run", _write(tmp_path, fb), "--out", tmp_path / "r.nc")
    assert res.returncode == 2 and "solver.dt" in res.stderr and "dt = 0.04986655006" in res.stderr, res.stderr
    assert "t_end = 1.047197551 (21 steps)" in res.stderr  # the suggestion reaches t_end in whole steps
    assert not (tmp_path / "r.nc").exists()
    fixed = fb.replace("dt = 0.05", "dt = 0.04986655006").replace("t_end = 1.0", "t_end = 1.047197551")
    assert _cli("run", _write(tmp_path, fixed), "--out", tmp_path / "r.nc").returncode == 0


def test_default_method_is_fast(tmp_path):
    cfg = _write(tmp_path, GOOD.replace('method = "convolution"\n', ""))
    res = _cli("run", cfg, "--out", tmp_path / "r.nc")
    assert res.returncode == 0, res.stderr
    assert xr.load_dataset(tmp_path / "r.nc", engine="h5netcdf").attrs["method"] == "fast"


def test_bench_quick_prints_ratios(tmp_path):
    res = _cli("bench", "--quick", "--json", tmp_path / "b.json")
    assert res.returncode == 0, res.stderr
    assert "µs/step" in res.stdout and "× march" in res.stdout
    records = json.loads((tmp_path / "b.json").read_text())
    fast = [r for r in records if r["method"] == "fast" and "speedup" in r]
    assert fast and all(r["speedup"]["march"] > 0 for r in fast)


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
