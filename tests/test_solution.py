"""The result Dataset: schema, co-state profiles, velocity profiles on demand."""

import numpy as np
import pytest

import coaxflow
from coaxflow.solution import velocity_profile


def _cfg(**solver):
    return coaxflow.parse_config({
        "model": {"kind": "infinite-blade", "states": 4, "spacing": 0.2, "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
        "trim": {"C_T": 0.01},
        "solver": {"method": "convolution", "dt": 0.05, "t_end": 4.0, **solver},
        "output": {"r": [0.3, 0.6, 0.9], "profile_times": [1.0, 3.0]},
    })


def test_velocity_profile_reproduces_the_station_outputs():
    ds = coaxflow.run(_cfg())
    prof = velocity_profile(ds, ds.r.values)
    for name in ("V_UU", "V_UL", "V_LU", "V_LL", "V_U", "V_L"):
        assert np.max(np.abs(prof[name].values - ds[name].isel(psi=0).values)) < 1e-14
    fine = velocity_profile(ds, np.linspace(0, 1, 11))
    assert fine.V_U.dims == ("t", "r") and fine.sizes["r"] == 11
    with pytest.raises(ValueError, match="r:"):
        velocity_profile(ds, [1.5])


def test_profiles_and_schema():
    ds = coaxflow.run(_cfg(method="march"))
    assert ds.delta_profile.dims == ("profile_time", "lag", "state")
    assert list(ds.profile_time.values) == [1.0, 3.0]
    # the profile starts at the terminal value and, at lag d̄, equals the delayed co-state used at that time
    d = ds.attrs["delay"]
    p3 = ds.delta_profile.sel(profile_time=3.0)
    assert np.allclose(p3.isel(lag=0), ds.delta_U_terminal, atol=1e-15)
    at_delay = p3.sel(lag=d, method="nearest")
    assert float(at_delay.lag) == pytest.approx(d, abs=1e-12)
    used = ds.delta_U.sel(t=3.0)
    # the profile re-marches the window by RK4 as the march did at that step (full Hermite
    # history now, instead of the step's last-interval quadratic)
    assert np.max(np.abs(at_delay.values - used.values)) < 1e-6 * np.max(np.abs(used.values))
    for key in ("theta_U", "theta_L", "model.states", "trim.C_T", "coaxflow_version"):
        assert key in ds.attrs
    assert set(ds.b_U.dims) == {"t"}


def test_rk4_step_beyond_stability_is_refused_not_returned_as_garbage():
    # N = 20 at dt = 0.05 used to return |V_L| ≈ 1e208 with a clean exit (review finding)
    for method, dt in (("convolution", 0.05), ("march", 0.05), ("convolution", 0.5)):
        cfg = coaxflow.parse_config({
            "model": {"kind": "infinite-blade", "states": 20, "spacing": 1.0},
            "trim": {"C_T": 0.01},
            "solver": {"method": method, "dt": dt, "t_end": 20.0},
        })
        with pytest.warns(UserWarning), pytest.raises(coaxflow.ConfigError, match=r"^solver\.dt: .*RK4 is unstable"):
            coaxflow.run(cfg, check_stability=False)  # (the stability check costs ~8 s at N = 20; tested elsewhere)


def test_fast_handles_the_same_stiff_case():
    cfg = coaxflow.parse_config({
        "model": {"kind": "infinite-blade", "states": 20, "spacing": 1.0},
        "trim": {"C_T": 0.01},
        "solver": {"method": "fast", "dt": 0.05, "t_end": 20.0},
    })
    with pytest.warns(UserWarning):
        ds = coaxflow.run(cfg, check_stability=False)
    assert float(np.abs(ds.V_L).max()) < 0.5


def test_closed_form_profiles_match_the_march():
    base = {"model": {"kind": "poc-single", "spacing": 2.0}, "trim": {"mode": "pitch", "theta_U": 1.0},
            "output": {"profile_times": [4.0, 8.0]}}
    cf = coaxflow.run(coaxflow.parse_config({**base, "solver": {"method": "closed-form", "dt": 0.05, "t_end": 8.0}}))
    mr = coaxflow.run(coaxflow.parse_config({**base, "solver": {"method": "march", "dt": 0.05, "t_end": 8.0}}))
    assert np.max(np.abs(cf.delta_profile.values - mr.delta_profile.values)) < 1e-5  # RK4 at dt = 0.05: 2.4e-6
    assert float(cf.delta_profile.sel(profile_time=8.0).isel(lag=-1, state=0)) == pytest.approx(2.0 / 3.0, abs=1e-12)


# ---------------------------------------------------------------------------------------------
# Issue 13, item 7: CF/ACDD metadata; booleans and None stored unambiguously
# ---------------------------------------------------------------------------------------------


def test_cf_acdd_metadata_on_every_variable_and_coordinate_survives_the_file(tmp_path):
    import datetime

    import xarray as xr

    from coaxflow._io import write_netcdf
    from coaxflow.solution import REFERENCE, result_config, stamp

    ds = coaxflow.run(_cfg(t_end=3.0))
    again = coaxflow.run(_cfg(t_end=3.0))
    xr.testing.assert_identical(ds, again)  # no clock in run(): one config, one Dataset
    assert "date_created" not in ds.attrs
    stamp(ds, "coaxflow run c.toml --out r.nc")
    assert ds.attrs["history"].endswith("Z coaxflow run c.toml --out r.nc: " + again.attrs["history"])
    write_netcdf(ds, tmp_path / "r.nc")
    back = xr.load_dataset(tmp_path / "r.nc", engine="h5netcdf")
    for res in (ds, back):
        assert res.attrs["Conventions"] == "CF-1.10, ACDD-1.3"
        assert res.attrs["references"] == REFERENCE and "Seidel" in REFERENCE and "2020" in REFERENCE
        for key in ("title", "summary", "history", "source", "date_created", "product_version", "keywords"):
            assert isinstance(res.attrs[key], str) and res.attrs[key], key
        created = datetime.datetime.fromisoformat(res.attrs["date_created"].replace("Z", "+00:00"))
        assert abs((datetime.datetime.now(datetime.timezone.utc) - created).total_seconds()) < 3600
        for name in res.variables:
            attrs = res[name].attrs
            assert attrs.get("long_name"), name
            if res[name].dtype.kind in "fiu":  # numbers carry UDUNITS units; label coordinates are strings
                assert attrs.get("units") in ("1", "rad", "degree"), (name, attrs)
        assert res.V_L.attrs["units"] == "1" and "ΩR" in res.V_L.attrs["long_name"]
        assert res.b_U.attrs["units"] == "rad" and res.t.attrs["units"] == "rad"
        # booleans as CF integer flags (netCDF has no boolean), None as no attribute
        assert res.attrs["model.flapping"] == 1 and "model.flapping" in res.attrs["flag_attributes"].split()
        assert list(res.attrs["flag_values"]) == [0, 1] and res.attrs["flag_meanings"] == "false true"
        assert "model.lambda" not in res.attrs and "input.ramp_time" not in res.attrs and "trim.theta_U" not in res.attrs
        assert not any(isinstance(v, str) and v == "none" for v in res.attrs.values())
        assert result_config(res).input.ramp_time is None  # config_json keeps the null
    poc = coaxflow.run({"model": {"kind": "poc-coaxial"}, "solver": {"dt": 0.05, "t_end": 1.0}})
    assert poc.attrs["model.flapping"] == 0 and "model.lock_number" not in poc.attrs
    assert poc.pitch.attrs["units"] == "1" and "model units" in poc.pitch.attrs["long_name"]  # not rad


def test_result_config_reports_a_broken_config_json_as_one_line():
    ds = coaxflow.run({"model": {"kind": "poc-coaxial"}, "solver": {"dt": 0.05, "t_end": 1.0}})
    from coaxflow.solution import result_config

    for broken, text in (('{"model": ', "not valid JSON"), ('{"model": {"kind": "poc-coaxial", "k": -3}}', "model.k")):
        ds.attrs["config_json"] = broken
        with pytest.raises(coaxflow.ConfigError, match=text):
            result_config(ds)
    del ds.attrs["config_json"]
    with pytest.raises(coaxflow.ConfigError, match=r"^config_json: the result has no config_json attribute \(not written by coaxflow run\?\)$"):
        result_config(ds)


def test_to_table_is_tidy_one_row_per_value():
    from coaxflow.solution import to_table

    ds = coaxflow.run(_cfg(t_end=3.0, method="fast"))
    df = to_table(ds)
    assert list(df.columns[:2]) == ["variable", "t"] and list(df.columns[-2:]) == ["value", "units"]
    assert len(df) == sum(ds[v].size for v in ds.data_vars)
    row = df[(df.variable == "alpha_L") & (df.state == "c0_2")].sort_values("t")
    np.testing.assert_array_equal(row.value.values, ds.alpha_L.sel(state="c0_2").values)
    prof = df[df.variable == "delta_profile"]
    assert prof.t.isna().all() and prof.lag.notna().all()  # a variable without t: empty t
    only = to_table(ds, ["b_U"])
    assert set(only.variable) == {"b_U"} and len(only) == ds.sizes["t"]
    with pytest.raises(KeyError, match="no variable nope"):
        to_table(ds, ["nope"])
    swept = ds[["b_U"]].expand_dims(k=[0.5, 1.0]).assign(status=("k", ["ok", "failed"]))  # a sweep's kind of result
    table = to_table(swept)
    assert list(table.columns) == ["variable", "t", "k", "value", "text", "units"]
    assert table[table.variable == "status"].text.tolist() == ["ok", "failed"]


# ---------------------------------------------------------------------------------------------
# Issue 15: the tidy table and the time stamp against docs/results.md, on a result written by hand
# ---------------------------------------------------------------------------------------------


def _tiny_result():
    """A result as it comes back from a file (numpy attributes), with a scalar and a string variable."""
    import xarray as xr

    return xr.Dataset(
        {"alpha_U": (("t", "state"), [[1.0, 2.0], [3.0, 4.0]], {"units": "1"}),
         "b_U": (("t",), [0.1, 0.2], {"units": "rad"}),
         "delay": ((), 2.5, {"units": "rad"}),
         "status": (("k",), ["ok", "failed"])},  # a sweep's status: text, no units
        coords={"t": [0.0, 0.5], "state": ["c0_1", "c0_2"], "k": [7, 8]},
        attrs={"model.states": np.int64(2), "solver.dt": np.float64(0.5), "output.r": np.array([0.3, 0.6]), "kind": "x"},
    )  # fmt: skip


def test_to_table_gives_one_row_per_value_with_its_units_and_plain_attributes():
    import json

    import pandas as pd

    from coaxflow.solution import table_rows, to_table

    ds = _tiny_result()
    df = to_table(ds)
    # one row per value, the scalar included: 4 + 2 + 1 + 2, on a fresh 0..n-1 index
    assert len(df) == table_rows(ds) == 9
    pd.testing.assert_index_equal(df.index, pd.RangeIndex(9))
    assert list(df.columns) == ["variable", "t", "state", "k", "value", "text", "units"]
    want = {"alpha_U": "1", "b_U": "rad", "delay": "rad", "status": ""}  # the variables' own units; none: empty
    assert {v: set(g.units.astype(str)) for v, g in df.groupby("variable", observed=True)} == {v: {u} for v, u in want.items()}
    assert df.value.dtype == np.float64 and df.t.dtype == np.float64 and df.k.dtype.kind in "if"
    np.testing.assert_array_equal(df.value.values, [1, 2, 3, 4, 0.1, 0.2, 2.5, np.nan, np.nan])
    assert df[df.variable == "delay"][["t", "state", "k"]].isna().all(axis=None)
    # attributes as plain Python values (JSON-ready), equal to the result's
    assert df.attrs == {"model.states": 2, "solver.dt": 0.5, "output.r": [0.3, 0.6], "kind": "x"}
    assert type(df.attrs["model.states"]) is int and type(df.attrs["output.r"]) is list
    json.dumps(df.attrs)
    # text variables alone: value is empty, not missing
    text = to_table(ds, ["status"])
    assert list(text.columns) == ["variable", "k", "value", "text", "units"] and text.value.isna().all()
    assert table_rows(ds, ["status", "delay"]) == 3 and len(to_table(ds, ["b_U"])) == 2
    for f in (to_table, table_rows):
        with pytest.raises(KeyError, match=r"^'no variable nope, nada in the result; it has alpha_U, b_U, delay, status'$"):
            f(ds, ["b_U", "nope", "nada"])


def test_to_table_label_columns_are_categorical():
    """The label dimensions too, like variable and units: pandas 2 made them object, pandas 3 makes
    them str (issue 15: under pandas 3 only object columns were converted, so none was)."""
    import pandas as pd

    from coaxflow.solution import to_table

    df = to_table(_tiny_result())
    for col in ("variable", "state", "units"):
        assert isinstance(df[col].dtype, pd.CategoricalDtype), col
    assert sorted(df.state.cat.categories) == ["c0_1", "c0_2"] and df.state.isna().sum() == 5


def test_stamp_prefixes_the_history_with_the_time_to_the_second_and_the_command():
    import datetime
    import re

    from coaxflow.solution import stamp

    ds = _tiny_result()
    assert stamp(ds) is ds
    now = ds.attrs["date_created"]
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", now), now  # ISO 8601, UTC, whole seconds
    created = datetime.datetime.fromisoformat(now.replace("Z", "+00:00"))
    assert abs((datetime.datetime.now(datetime.timezone.utc) - created).total_seconds()) < 60
    assert ds.attrs["history"] == f"{now} "  # no history before, no command: the time alone
    ds.attrs["history"] = "coaxflow 1.0: run"
    stamp(ds, "coaxflow run c.toml")
    assert ds.attrs["history"] == f"{ds.attrs['date_created']} coaxflow run c.toml: coaxflow 1.0: run"
    del ds.attrs["history"]
    stamp(ds, "cmd")
    assert ds.attrs["history"] == f"{ds.attrs['date_created']} cmd: "
