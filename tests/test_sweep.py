"""Sweeps: each case equals its single run (locally and on a Dask cluster), kill and resume,
failing cases, invalid sweep files, checkpoints, progress."""

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from coaxflow.config import ConfigError, parse_config
from coaxflow.simulation import run
from coaxflow.sweep import CheckpointError, load_sweep, plan_sweep, sweep

EXAMPLES = Path(__file__).parents[1] / "examples"

POC = {
    "model": {"kind": "poc-coaxial", "spacing": 1.0, "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
    "solver": {"method": "fast", "dt": 0.05, "t_end": 4.0},
}
#: With co-state profiles (extra dimensions profile_time, lag), from a reference solver.
POC_PROFILES = {**POC, "solver": {"method": "convolution", "dt": 0.05, "t_end": 4.0}, "output": {"profile_times": [2.0]}}
POC_AXES = {"model.spacing": [0.5, 1.0], "model.k": [0.5, 1.0, 2.0]}

INF = {
    "model": {"kind": "infinite-blade", "states": 4, "freestream": 0.1, "spacing": 1.0},
    "trim": {"mode": "load-sharing", "C_T": 0.01},
    "solver": {"method": "fast", "dt": 0.05, "t_end": 4.0},
    "output": {"r": [0.5, 0.8], "psi_deg": [0.0, 90.0]},
}
INF_AXES = {"model.spacing": [0.5, 1.0], "model.sigma": [0.08, 0.12]}

SWEEP_TOML = """
[model]
kind = "poc-coaxial"
spacing = 1.0
[solver]
method = "convolution"
dt = 0.05
t_end = 2.0
[sweep]
"model.spacing" = [0.5, 1.0]
"model.k" = [1.0, 50.0]
"""


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "coaxflow.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def _single(base, overrides):
    data = json.loads(json.dumps(base))
    for key, val in overrides.items():
        table, name = key.split(".")
        data.setdefault(table, {})[name] = val
    return run(parse_config(data))


def _assert_all_ok(res):
    bad = res.status.values != "ok"
    assert not bad.any(), sorted(set(res.message.values[bad].tolist()))


def _assert_cases_equal_single_runs(res, base, axes):
    """Every case of ``res`` against ``coaxflow.run`` of the same config in this process."""
    keys = list(axes)
    dims = [k.split(".")[-1] for k in keys]
    for combo in np.ndindex(*(len(axes[k]) for k in keys)):
        overrides = {k: axes[k][i] for k, i in zip(keys, combo)}
        one = _single(base, overrides)
        case = res.isel(dict(zip(dims, combo)))
        assert str(case.status.values) == "ok", case.message.values
        for d, k in zip(dims, keys):
            assert case[d].item() == overrides[k]
        assert set(one.data_vars) <= set(res.data_vars)
        for name, var in one.data_vars.items():
            got = case[name].transpose(*var.dims).values
            np.testing.assert_allclose(got, var.values, rtol=1e-12, atol=1e-14, err_msg=f"{name} at {overrides}")
        for name in ("theta_U", "theta_L", "delay"):
            assert float(case[name]) == pytest.approx(one.attrs[name], rel=1e-13, abs=1e-15)


# ---------------------------------------------------------------------------------------------
# Each case equals the single run of the same config
# ---------------------------------------------------------------------------------------------


def test_local_processes_match_single_runs():
    res = sweep(INF, INF_AXES, workers=2)
    _assert_all_ok(res)
    assert res.sizes["spacing"] == 2 and res.sizes["sigma"] == 2
    assert res.V_L.dims == ("spacing", "sigma", "t", "r", "psi")
    assert res.theta_U.dims == res.status.dims == ("spacing", "sigma")
    _assert_cases_equal_single_runs(res, INF, INF_AXES)


def test_in_process_poc_with_profiles_and_flapping_matches_single_runs():
    res = sweep(POC_PROFILES, POC_AXES, workers=1, batch_size=4)
    _assert_all_ok(res)
    assert res.delta_profile.dims == ("spacing", "k", "profile_time", "lag", "state")
    assert res.b_L.dims == ("spacing", "k", "t")
    _assert_cases_equal_single_runs(res, POC_PROFILES, POC_AXES)
    # the per-case attributes left are the ones every case shares
    assert "model.spacing" not in res.attrs and "theta_U" not in res.attrs
    assert res.attrs["model.flapping"] == 1 and res.attrs["n_failed"] == 0


def test_dask_cluster_matches_single_runs(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        res = sweep(POC, POC_AXES, scheduler=cluster.scheduler_address, checkpoint=tmp_path / "ck", batch_size=2)
    _assert_cases_equal_single_runs(res, POC, POC_AXES)
    # the client wrote the checkpoint (one file per case) as batches came back
    assert len(list((tmp_path / "ck").glob("case-*.npz"))) == 6


def test_the_local_path_does_not_need_dask():
    code = (
        "import sys; sys.modules['dask'] = sys.modules['distributed'] = None\n"  # any import of them fails
        "import coaxflow\n"
        "res = coaxflow.sweep({'model': {'kind': 'poc-single'}}, {'model.k': [1.0, 2.0]}, workers=2)\n"
        "print(res.status.values.tolist())"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["['ok',", "'ok']"]


# ---------------------------------------------------------------------------------------------
# Killed and resumed
# ---------------------------------------------------------------------------------------------

SLOW_SWEEP = """
[model]
kind = "poc-coaxial"
spacing = 1.0
[solver]
method = "convolution"
dt = 0.05
t_end = 8.0
[sweep]
"model.k" = [0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0]
"""


def _live_in_group(pgid):
    """Processes of group ``pgid`` that are still running (not zombies), from /proc."""
    live = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                live.append(int(d))
    return live


def _start_and_kill(sweep_file, out, parts, at_least=2):
    """Start ``coaxflow sweep`` and SIGKILL it once ``at_least`` cases are saved; its worker
    processes must then end by themselves.  Returns the number of saved cases."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "coaxflow.cli", "sweep", str(sweep_file), "--out", str(out), "--workers", "2"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if parts.is_dir() and len(list(parts.glob("case-*.npz"))) >= at_least:
                break
            time.sleep(0.005)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        proc.kill()  # SIGKILL, the sweep's own process only
        proc.wait()
        if os.path.isdir("/proc"):
            end = time.monotonic() + 10
            while _live_in_group(proc.pid) and time.monotonic() < end:
                time.sleep(0.05)
            assert not _live_in_group(proc.pid), "worker processes outlived the killed sweep"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
    time.sleep(0.2)
    return len(list(parts.glob("case-*.npz")))


def test_killed_sweep_resumes_to_the_uninterrupted_result(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SLOW_SWEEP)
    out, parts = tmp_path / "r.nc", tmp_path / "r.nc.parts"
    xr.Dataset({"earlier": ("x", [1.0, 2.0])}).to_netcdf(out, engine="h5netcdf")  # an earlier result at --out
    before = out.read_bytes()
    n_done = _start_and_kill(f, out, parts)
    assert out.read_bytes() == before  # --out untouched: never a half-written file there
    assert 2 <= n_done < 16
    again = _cli("sweep", f, "--out", out)  # refused without --resume, and nothing touched
    assert again.returncode == 2 and "--resume" in again.stderr and out.read_bytes() == before
    res = _cli("sweep", f, "--out", out, "--resume", "--workers", "1")  # finish in-process (no pool start-up)
    assert res.returncode == 0, res.stderr
    assert f"{n_done} already done" in res.stderr
    assert not parts.exists()  # removed once the result is complete
    got = xr.load_dataset(out, engine="h5netcdf")
    base, axes = load_sweep(f)
    ref = sweep(base, axes, workers=1)
    ref.to_netcdf(tmp_path / "ref.nc", engine="h5netcdf")
    xr.testing.assert_identical(got, xr.load_dataset(tmp_path / "ref.nc", engine="h5netcdf"))


def test_resume_refuses_a_different_sweep(tmp_path):
    ck = tmp_path / "ck"
    sweep(POC, {"model.k": [0.5, 1.0]}, workers=1, checkpoint=ck)
    with pytest.raises(CheckpointError, match="resume=True"):
        sweep(POC, {"model.k": [0.5, 1.0]}, workers=1, checkpoint=ck)
    with pytest.raises(CheckpointError, match=r"different sweep: the \[sweep\] table differs at model.k"):
        sweep(POC, {"model.k": [0.5, 2.0]}, workers=1, checkpoint=ck, resume=True)
    other = json.loads(json.dumps(POC))
    other["solver"]["t_end"] = 2.0
    with pytest.raises(CheckpointError, match="base configuration differs at solver.t_end"):
        sweep(other, {"model.k": [0.5, 1.0]}, workers=1, checkpoint=ck, resume=True)
    # the same sweep resumes with nothing left to run
    calls = []
    res = sweep(POC, {"model.k": [0.5, 1.0]}, workers=1, checkpoint=ck, resume=True, progress=lambda *a: calls.append(a))
    assert calls == [] and list(res.status.values) == ["ok", "ok"]


def test_resume_reruns_damaged_or_missing_case_files(tmp_path):
    ck = tmp_path / "ck"
    axes = {"model.k": [0.5, 1.0, 2.0]}
    ref = sweep(POC, axes, workers=1, checkpoint=ck)
    (ck / "case-000001.npz").write_bytes(b"not a checkpoint")  # e.g. a disk that lost the write
    (ck / "case-000002.npz").unlink()
    (ck / ".case-000002.npz.abc.npz").write_bytes(b"half")  # a temporary cut short by a kill
    sweep(POC, {"model.k": [0.7, 0.8]}, workers=1, checkpoint=tmp_path / "other")
    (tmp_path / "other" / "case-000000.npz").replace(ck / "case-000000.npz")  # another sweep's case
    seen = []
    res = sweep(POC, axes, workers=1, checkpoint=ck, resume=True, progress=lambda d, t, f: seen.append(d))
    assert seen == [1, 2, 3]  # all three ran again: none of the files was this sweep's good case
    xr.testing.assert_identical(res, ref)
    assert not list(ck.glob(".case-*"))


# ---------------------------------------------------------------------------------------------
# Failing cases
# ---------------------------------------------------------------------------------------------


def test_a_case_failing_at_run_time_is_recorded_and_the_cli_exits_1(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP_TOML)
    out = tmp_path / "r.nc"
    res = _cli("sweep", f, "--out", out, "--workers", "2")
    assert res.returncode == 1, res.stderr
    assert "2 of 4 cases failed" in res.stderr
    assert "model.spacing=0.5, model.k=50.0: ConfigError: solver.dt: convolution: RK4 is unstable" in res.stderr
    assert "model.spacing=1.0, model.k=50.0" in res.stderr
    assert "Traceback" not in res.stderr
    ds = xr.load_dataset(out, engine="h5netcdf")  # the result is complete and readable
    assert ds.status.sel(k=50.0).values.tolist() == ["failed", "failed"]
    assert ds.status.sel(k=1.0).values.tolist() == ["ok", "ok"]
    assert "RK4 is unstable" in str(ds.message.sel(spacing=0.5, k=50.0).values)
    assert np.isnan(ds.V_L.sel(k=50.0)).all() and np.isnan(ds.theta_U.sel(k=50.0)).all()
    assert np.isfinite(ds.V_L.sel(k=1.0)).all()
    assert (tmp_path / "r.nc.parts").is_dir()  # kept, so --resume re-runs only the failed ones
    again = _cli("sweep", f, "--out", out, "--resume", "--workers", "1")
    assert again.returncode == 1 and "2 already done" in again.stderr


def _fail_for_k2(ds):
    if ds.attrs["model.k"] == 2.0:
        raise RuntimeError("no good\nat k = 2")
    return ds


def _die_for_k2(ds):
    if ds.attrs["model.k"] == 2.0:
        os._exit(3)  # a hard crash of the worker process (no exception to catch)
    return ds


def test_a_raising_case_is_recorded_and_the_others_go_on():
    res = sweep(POC, {"model.k": [0.5, 1.0, 2.0, 3.0]}, workers=1, reduce=_fail_for_k2)
    assert res.status.values.tolist() == ["ok", "ok", "failed", "ok"]
    assert res.message.sel(k=2.0).item() == "RuntimeError: no good at k = 2"
    assert res.attrs["n_failed"] == 1 and np.isnan(res.V_L.sel(k=2.0)).all()


@pytest.mark.slow  # two pool start-ups; run with `pytest -m slow`
def test_a_case_that_kills_its_worker_fails_alone(tmp_path):
    axes = {"model.k": [0.5, 1.0, 2.0, 3.0, 4.0, 5.0]}
    res = sweep(POC, axes, workers=2, batch_size=2, reduce=_die_for_k2, checkpoint=tmp_path / "ck")
    assert res.status.values.tolist() == ["ok", "ok", "failed", "ok", "ok", "ok"]
    assert "worker process died" in res.message.sel(k=2.0).item()
    ref = sweep(POC, {"model.k": [0.5, 1.0, 3.0]}, workers=1)
    np.testing.assert_array_equal(res.V_L.sel(k=[0.5, 1.0, 3.0]).values, ref.V_L.values)


# ---------------------------------------------------------------------------------------------
# Invalid sweeps: exit 2 naming the key, before any work
# ---------------------------------------------------------------------------------------------

INVALID = {
    "unknown key": ('"model.k" = [1.0, 50.0]', '"model.colour" = [1, 2]', "sweep.model.colour: unknown key"),
    "unknown table": ('"model.k" = [1.0, 50.0]', '"modle.k" = [1, 2]', "sweep.modle.k: unknown key"),
    "bad value in one case": ('[0.5, 1.0]', "[0.5, -1.0]", "sweep.model.spacing = -1.0: Input should be greater than 0"),
    "empty list": ('"model.k" = [1.0, 50.0]', '"model.k" = []', "sweep.model.k: the list of values is empty"),
    "not a list": ('"model.k" = [1.0, 50.0]', '"model.k" = 2.0', "sweep.model.k: must be a list"),
    "wrong type": ('"model.k" = [1.0, 50.0]', '"model.k" = [1.0, "big"]', "sweep.model.k = \"big\": must be a number"),
    "repeated value": ('"model.k" = [1.0, 50.0]', '"model.k" = [1.0, 1.0]', "sweep.model.k: repeated value 1.0"),
    "no table and key": ('"model.k" = [1.0, 50.0]', '"spacing" = [1.0, 2.0]', "sweep.spacing: a swept key names a table and a key"),
    "into a value": ('"model.k" = [1.0, 50.0]', '"model.spacing.x" = [1.0]', "sweep.model.spacing.x: model.spacing is not a table"),
    # fast needs d̄ ≥ 4 dt (0.5/0.3 = 1.7 steps): a rule of the whole case, which is named
    "case-level rule": ('"model.k" = [1.0, 50.0]', '"solver.method" = ["fast"]', "sweep: case model.spacing=0.5, solver.method=\"fast\": solver.dt"),
    "empty sweep table": ('"model.spacing" = [0.5, 1.0]\n"model.k" = [1.0, 50.0]', "", "sweep: the [sweep] table is empty"),
}


@pytest.mark.parametrize("case", sorted(INVALID))
def test_invalid_sweeps_name_the_key(tmp_path, case):
    old, new, expected = INVALID[case]
    text = SWEEP_TOML.replace(old, new)
    if case == "case-level rule":
        text = text.replace("dt = 0.05", "dt = 0.3").replace("t_end = 2.0", "t_end = 3.0")
    f = tmp_path / "s.toml"
    f.write_text(text)
    base, axes = load_sweep(f)
    with pytest.raises(ConfigError) as err:
        plan_sweep(base, axes)
    assert str(err.value).startswith(expected), str(err.value)


def test_a_sweep_file_needs_a_sweep_table(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP_TOML.split("[sweep]")[0])
    with pytest.raises(ConfigError, match=r"^sweep: .* has no \[sweep\] table"):
        load_sweep(f)


@pytest.mark.parametrize(
    "old, new, field",
    [
        ('"model.k" = [1.0, 50.0]', '"model.colour" = [1, 2]', "sweep.model.colour"),
        ("[0.5, 1.0]", "[0.5, -1.0]", "sweep.model.spacing"),
        ('"model.k" = [1.0, 50.0]', '"model.k" = []', "sweep.model.k"),
    ],
)
def test_cli_invalid_sweep_exits_2_with_one_line_and_writes_nothing(tmp_path, old, new, field):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP_TOML.replace(old, new))
    res = _cli("sweep", f, "--out", tmp_path / "r.nc")
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in res.stderr, res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_bad_options_are_refused_before_work(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP_TOML)
    res = _cli("sweep", f, "--out", tmp_path / "r.nc", "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786")
    assert res.returncode == 2 and "--workers" in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
    with pytest.raises(ConfigError, match="^workers: must be a whole number >= 1"):
        sweep(POC, {"model.k": [1.0]}, workers=0)
    with pytest.raises(ConfigError, match="^scheduler: expected an address such as tcp://host:8786"):
        pytest.importorskip("distributed")
        sweep(POC, {"model.k": [1.0]}, scheduler="127.0.0.1:8786")


# ---------------------------------------------------------------------------------------------
# Axes, stacking, progress
# ---------------------------------------------------------------------------------------------


def test_axis_names_nested_keys_and_non_scalar_values():
    base = {"model": {"kind": "poc-coaxial"}, "trim": {"mode": "pitch", "theta_U": 1.0, "theta_L": 1.0}, "solver": {"dt": 0.05, "t_end": 1.0}}
    plan = plan_sweep(base, {"trim.theta_U": [1.0, 1.5], "output.profile_times": [[0.5], [0.5, 1.0]]})
    assert plan.dims == ("trim_theta_U", "profile_times")  # theta_U is a result variable
    assert plan.axes[1].labels.tolist() == ["[0.5]", "[0.5, 1.0]"]
    # TOML's unquoted dotted keys give nested tables; both spellings mean the same axis
    from coaxflow.sweep.plan import _flatten_axes

    assert _flatten_axes({"model": {"spacing": [1.0]}, "trim.C_T": [0.01]}) == {"model.spacing": [1.0], "trim.C_T": [0.01]}


def test_cases_on_different_time_grids_are_joined():
    res = sweep({"model": {"kind": "poc-single"}, "solver": {"dt": 0.05}}, {"solver.t_end": [1.0, 2.0]}, workers=1)
    assert res.sizes["t"] == 41 and res.alpha_U.dims == ("t_end", "t", "state")
    short = res.alpha_U.sel(t_end=1.0).values[:, 0]
    assert np.isfinite(short[:21]).all() and np.isnan(short[21:]).all()


def test_progress_lines_when_not_a_terminal(capsys):
    sweep(POC, {"model.k": [0.5, 1.0, 2.0]}, workers=1, batch_size=1, progress=True)
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("sweep: 3 cases over model.k (3), in this process")
    assert err[-1].startswith("sweep: 3/3 cases (100 %)") and "cases/s" in err[-1]


def test_progress_bar_on_a_terminal(monkeypatch):
    class Tty(io.StringIO):
        def isatty(self):
            return True

    fake = Tty()
    monkeypatch.setattr(sys, "stderr", fake)
    sweep(POC, {"model.k": [0.5, 1.0]}, workers=1, batch_size=1, progress=True)
    text = fake.getvalue()
    assert "2/2" in text and "case/s" in text and "100%" in text


def test_example_sweep_file_plans():
    base, axes = load_sweep(EXAMPLES / "sweep_spacing.toml")
    plan = plan_sweep(base, axes)
    assert len(plan) >= 4 and all(c.model.kind for c in plan.configs)


# ---------------------------------------------------------------------------------------------
# Datasets on the sweep engine (coaxflow dataset)
# ---------------------------------------------------------------------------------------------


def test_chapter7_recipe_has_the_dissertations_grid():
    from coaxflow.dataset import chapter7_recipe

    recipe = chapter7_recipe()
    plan = plan_sweep(recipe.base, recipe.axes)  # every one of the 1540 configurations is valid
    assert plan.shape == (20, 11, 7)
    assert len(plan) * len(recipe.base["output"]["r"]) == 155_540
    assert recipe.axes["model.spacing"][0] == 0.1 and recipe.axes["model.spacing"][-1] == 2.0
    assert recipe.axes["model.sigma"][:2] == [0.05, 0.06] and recipe.axes["model.lock_number"][-1] == 8.0
    assert recipe.base["output"]["r"][:3] == [0.0, 0.01, 0.02] and recipe.base["output"]["r"][-1] == 1.0
    assert recipe.columns == ("spacing", "sigma", "lock_number")


def test_dataset_rows_reproduce_with_coaxflow_run(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    import tomllib

    from coaxflow.dataset import config_toml, read_metadata

    out = tmp_path / "d.parquet"
    res = _cli("dataset", "chapter7", "--quick", "--out", out, "--workers", "1")
    assert res.returncode == 0, res.stderr
    rows = pd.read_parquet(out)
    assert list(rows.columns[:4]) == ["r", "spacing", "sigma", "lock_number"] and "V_L" in rows and "V_U_mean" in rows
    assert len(rows) == 4 * 101 and rows.notna().all().all()
    meta = read_metadata(out)
    assert meta["recipe"] == "chapter7-quick" and meta["coaxflow_version"] and meta["created_utc"]
    assert not (tmp_path / "d.parquet.parts").exists()

    printed = _cli("dataset", "chapter7", "--quick", "--print-config")
    assert printed.returncode == 0 and printed.stdout == meta["base_config_toml"]
    row = rows[(rows.spacing == 0.2) & (rows.lock_number == 6.0) & (rows.r == 0.8)].iloc[0]
    cfg = tomllib.loads(printed.stdout)
    cfg["model"].update(spacing=float(row.spacing), sigma=float(row.sigma), lock_number=float(row.lock_number))
    (tmp_path / "row.toml").write_text(config_toml(cfg))
    ran = _cli("run", tmp_path / "row.toml", "--out", tmp_path / "row.nc")
    assert ran.returncode == 0, ran.stderr
    one = xr.load_dataset(tmp_path / "row.nc", engine="h5netcdf")
    assert float(one.t[-1]) == pytest.approx(float(meta["t_sample"]), abs=1e-12)
    assert float(one.V_L.isel(t=-1).sel(psi=0.0, r=0.8)) == pytest.approx(row.V_L, rel=1e-12, abs=1e-15)


def test_dataset_bad_input_exits_2(tmp_path):
    for args, field in [(["chapter9", "--out", tmp_path / "d.parquet"], "NAME"), (["chapter7", "--out", tmp_path / "d.csv"], "--out")]:
        res = _cli("dataset", *args)
        assert res.returncode == 2 and field in res.stderr and len(res.stderr.strip().splitlines()) == 1, (args, res.stderr)
    assert list(tmp_path.iterdir()) == []


def test_periodic_sample_is_the_limit_of_a_run():
    """A full-recipe row (harmonic balance at t = 24π) against `coaxflow run` of the recipe's config.

    Measured: 3.3e-6 relative at dt = 2π/240 (fast's error; the transient has decayed by then).
    """
    import math

    import coaxflow
    from coaxflow.config import parse_config
    from coaxflow.dataset import PeriodicSample, chapter7_recipe
    from coaxflow.sweep import with_overrides

    base = chapter7_recipe().base
    cfg = parse_config(with_overrides(base, {"model.spacing": 0.1, "model.sigma": 0.1, "model.lock_number": 6.0,
                                              "output.r": [0.3, 0.6, 0.8, 0.88, 0.95]}))  # fmt: skip
    row = PeriodicSample().case(cfg)
    assert row.attrs["t_sample"] == pytest.approx(24 * math.pi)
    run = coaxflow.run(cfg)
    v = run.V_L.isel(t=-1, psi=0).values
    assert np.abs(v - row.V_L.values).max() <= 1e-5 * np.abs(row.V_L.values).max()
