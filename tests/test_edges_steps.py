"""Step rules for periodic systems (issue 28, item 1): any dt (the nearest divisor of the period),
any t_end (the nearest grid node), said once on stderr and in the result; the commands that take
no time step ignore the solver table's step."""

import math
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import xarray as xr

import coaxflow
from coaxflow.config import StepAdjustedWarning, nearest_divisor_step

SRC = str(Path(__file__).resolve().parents[1] / "src")
T3 = 2 * math.pi / 3
FINITE = {
    "model": {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 2, "climb": 0.1, "spacing": 0.5},
    "trim": {"mode": "pitch", "theta_U": 0.16, "theta_L": 0.16},
    "solver": {"dt": 0.01, "t_end": 20.0},
}


def _with(table, **keys):
    data = {k: dict(v) for k, v in FINITE.items()}
    data.setdefault(table, {}).update(keys)
    return data


def _parse(data, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cfg = coaxflow.parse_config(data, **kw)
    return cfg, [str(w.message) for w in caught if issubclass(w.category, StepAdjustedWarning)]


def test_any_dt_becomes_the_nearest_divisor_of_the_period_and_t_end_the_nearest_node():
    cfg, notes = _parse(FINITE)
    assert round(T3 / 0.01) == 209 and cfg.solver.dt == pytest.approx(T3 / 209, rel=1e-15)
    assert cfg.solver.n_steps == round(20.0 / (T3 / 209)) == 1996
    assert cfg.solver.t_end == pytest.approx(1996 * T3 / 209, rel=1e-15)
    assert abs(cfg.solver.t_end - 20.0) <= cfg.solver.dt / 2
    assert cfg.solver.requested == (0.01, 20.0)
    assert len(notes) == 1 and "\n" not in notes[0]
    assert "using dt = T/209 = 0.0100210292, the nearest divisor" in notes[0] and "t = 1996 dt" in notes[0]
    for dt in (0.05, 0.3, 0.009):  # each in (0, 1]: T/P with P = round(T/dt) ≥ 1
        assert nearest_divisor_step(dt, T3) == pytest.approx(T3 / max(1, round(T3 / dt)), rel=1e-15)
    # a dt that divides the period and a t_end on the grid stay as written, silently
    exact, notes = _parse(_with("solver", dt=T3 / 40, t_end=T3))
    assert exact.solver.dt == T3 / 40 and exact.solver.requested is None and notes == []
    # re-parsing the moved table is idempotent (a result's config_json reads back the same grid)
    again, notes = _parse(cfg.model_dump(by_alias=True, mode="json"))
    assert again.solver.dt == cfg.solver.dt and again.solver.t_end == cfg.solver.t_end and notes == []


def test_only_the_solvers_that_need_it_move_dt_and_t_end_moves_for_every_model():
    march, notes = _parse(_with("solver", method="march"))  # march takes any dt with periodic coefficients
    assert march.solver.dt == 0.01 and march.solver.t_end == 20.0 and notes == []
    poc, notes = _parse({"model": {"kind": "poc-coaxial"}, "solver": {"dt": 0.03, "t_end": 1.0}})
    assert poc.solver.dt == 0.03 and poc.solver.t_end == pytest.approx(0.99) and poc.solver.requested == (0.03, 1.0)
    assert len(notes) == 1 and "t = 33 dt = 0.99" in notes[0]


def test_the_result_says_how_its_grid_met_the_file(tmp_path):
    cfg, _ = _parse(_with("solver", t_end=2.0))
    ds = coaxflow.run(cfg)
    assert float(ds.t[-1]) == pytest.approx(200 * T3 / 209, rel=1e-12)
    assert ds.attrs["dt_requested"] == 0.01 and ds.attrs["t_end_requested"] == 2.0
    assert ds.attrs["solver.dt"] == pytest.approx(T3 / 209) and "nearest step that divides the period" in ds.attrs["step_rule"]
    assert "grid node nearest to the requested t_end" in ds.attrs["step_rule"]
    exact = coaxflow.run(_parse(_with("solver", dt=T3 / 40, t_end=T3))[0])
    assert "as given" in exact.attrs["step_rule"] and "dt_requested" not in exact.attrs


def test_commands_without_a_time_step_ignore_the_solver_table():
    # d̄ = spacing/freestream = 0.5, so dt = 1 is more than d̄/4, and t_end = 1.5 is no whole number
    # of it: a time-stepping run refuses it naming solver.dt; a trim takes no step
    data = _with("model", spacing=0.5, freestream=1.0)
    data["solver"] = {"dt": 1.0, "t_end": 1.5}
    with pytest.raises(coaxflow.ConfigError, match=r"^solver\.dt:"):
        _parse(data)
    cfg, notes = _parse(data, time_steps=False)
    assert notes == [] and cfg.solver.dt == 1.0 and cfg.solver.t_end == 1.5
    tr = coaxflow.trim(cfg)
    assert tr.pitch[0] == pytest.approx(0.16)


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "coaxflow.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=900)


def test_cli_run_says_it_once_and_trim_stability_take_any_step(tmp_path):
    toml = """[model]
kind = "finite-blade"
blades = 3
harmonics = 2
states = 2
climb = 0.1
spacing = 0.5
freestream = 1.0
[trim]
mode = "pitch"
theta_U = 0.16
theta_L = 0.16
[solver]
dt = {dt}
t_end = {t_end}
"""
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml.format(dt=0.05, t_end=1.0))
    res = _cli("run", cfg, "--out", tmp_path / "r.nc")
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("coaxflow: warning: StepAdjustedWarning: solver.dt = 0.05"), lines
    ds = xr.load_dataset(tmp_path / "r.nc", engine="h5netcdf")
    assert ds.attrs["dt_requested"] == 0.05 and ds.attrs["solver.dt"] == pytest.approx(T3 / 42)
    bad = tmp_path / "bad.toml"
    bad.write_text(toml.format(dt=1.0, t_end=1.5))  # refused by a run (d̄ = 0.5 < 4 dt), not by trim
    assert _cli("run", bad, "--out", tmp_path / "x.nc").returncode == 2
    for command in ("trim", "stability"):
        res = _cli(command, bad)
        assert res.returncode == 0 and res.stderr == "", (command, res.stderr)


def test_a_station_grid_too_large_is_refused_before_any_model_is_built():
    data = _with("output", r=[i / 999 for i in range(1000)], psi_deg=[i * 0.36 for i in range(1000)])
    for kw in ({}, {"time_steps": False}):
        with pytest.raises(coaxflow.ConfigError, match=r"^output\.psi_deg: 1000 radii × 1000 azimuths = 1,000,000 "
                           r"stations, more than the 40,000 a run may hold; give fewer$"):
            coaxflow.parse_config(data, **kw)
    cfg, _ = _parse(_with("output", r=[i / 199 for i in range(200)], psi_deg=[i * 1.8 for i in range(200)]))
    assert len(cfg.output.r) * len(cfg.output.psi_deg) == 40_000  # the limit itself is accepted
