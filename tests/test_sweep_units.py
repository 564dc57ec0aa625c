"""The sweep package's parts on their own, without runs: the plan, the case runner's protocol,
the checkpoint format, the stacking of records (tests/test_sweep.py runs whole sweeps)."""

import json

import numpy as np
import pytest
import xarray as xr

from coaxflow.config import ConfigError
from coaxflow.sweep import CHECKPOINT_FORMAT, CaseReduction, CheckpointError, plan_sweep, sweep, with_overrides
from coaxflow.sweep.case import decode, encode, evaluate_case, failed_record, one_line
from coaxflow.sweep.checkpoint import case_path, load_checkpoint, manifest, read_case, write_case
from coaxflow.sweep.plan import _axes, _labels, is_case_scalar, reduce_name, short_repr
from coaxflow.sweep.stack import stack

POC = {"model": {"kind": "poc-single"}, "solver": {"dt": 0.05, "t_end": 0.5}}


# ---------------------------------------------------------------------------------------------
# The plan
# ---------------------------------------------------------------------------------------------


def test_with_overrides_sets_dotted_keys_in_a_deep_copy():
    base = {"model": {"kind": "poc-single", "k": 1.0}, "output": {"r": [0.5]}}
    got = with_overrides(base, {"model.k": 2.0, "trim.C_T": 0.01, "output.r": [0.1, 0.2]})
    assert got == {"model": {"kind": "poc-single", "k": 2.0}, "output": {"r": [0.1, 0.2]}, "trim": {"C_T": 0.01}}
    assert base == {"model": {"kind": "poc-single", "k": 1.0}, "output": {"r": [0.5]}}  # untouched
    value = [[1.0]]
    deep = with_overrides({}, {"a.b.c": value})
    assert deep == {"a": {"b": {"c": [[1.0]]}}} and deep["a"]["b"]["c"] is not value and deep["a"]["b"]["c"][0] is not value[0]
    with pytest.raises(ConfigError, match=r"^sweep.model.k.x: model.k is not a table$"):
        with_overrides(base, {"model.k.x": 1.0})


def test_cases_are_the_product_in_c_order_and_name_their_values():
    plan = plan_sweep(POC, {"model.k": [0.5, 1.0, 2.0], "solver.t_end": [0.5, 1.0]})
    assert plan.shape == (3, 2) and len(plan) == 6 and plan.dims == ("k", "t_end")
    assert [(c.model.k, c.solver.t_end) for c in plan.configs] == [(0.5, 0.5), (0.5, 1.0), (1.0, 0.5), (1.0, 1.0), (2.0, 0.5), (2.0, 1.0)]
    assert plan.overrides(3) == {"model.k": 1.0, "solver.t_end": 1.0}
    assert plan.label(5) == "model.k=2.0, solver.t_end=1.0"
    assert plan.reduce_name is None and len(plan.fingerprint) == 64


def test_axis_labels_keep_the_type_of_their_values():
    def labels(values):
        return plan_sweep(POC, {"model.k": values}).axes[0].labels

    assert labels([1, 2]).dtype == np.int64
    assert labels([1, 2.5]).dtype == float and labels([1, 2.5]).tolist() == [1.0, 2.5]
    lists = plan_sweep(POC, {"output.profile_times": [[0.5], [0.25, 0.5]]}).axes[0]
    assert lists.labels.tolist() == ["[0.5]", "[0.25, 0.5]"] and lists.values == ([0.5], [0.25, 0.5])
    assert _labels([False, True]).dtype == bool and _labels([True, 1]).tolist() == ["true", "1"]  # not all of one kind
    assert _labels([False, True]).tolist() == [False, True] and _labels([3, 1]).tolist() == [3, 1]
    assert _labels([1, "a"]).tolist() == ["1", '"a"'] and _labels([{"b": 1, "a": 2}]).tolist() == ['{"a": 2, "b": 1}']
    assert _labels([["σ"], [1.0]]).tolist() == ['["σ"]', "[1.0]"]  # not ASCII-escaped
    import datetime

    assert _labels([[datetime.date(2020, 1, 2)]]).tolist() == ['["2020-01-02"]']  # TOML dates as text
    words = plan_sweep({"model": {"kind": "poc-single"}}, {"solver.method": ["fast", "convolution"]}).axes[0]
    assert words.labels.dtype.kind == "U" and words.labels.tolist() == ["fast", "convolution"]


@pytest.mark.parametrize("axes, message", [
    ({"model.k": []}, r"^sweep.model.k: the list of values is empty$"),
    ({"model.k": 1.0}, r"^sweep.model.k: must be a list of values \(got 1.0\)$"),
    ({"model.k": [2.0, 1.0, 2.0]}, r"^sweep.model.k: repeated value 2.0$"),
    ({"k": [1.0]}, r"^sweep.k: a swept key names a table and a key"),
    ({"model.": [1.0]}, r"^sweep.model.: a swept key names a table and a key"),
    ({"sweep.x": [1.0]}, r"^sweep.sweep.x: the \[sweep\] table cannot be swept$"),
    ({}, r"^sweep: the \[sweep\] table is empty"),
    ({"model.colour": [1.0]}, r"^sweep.model.colour: unknown key$"),
    ({"model.k": [1.0, -1.0]}, r"^sweep.model.k = -1.0: "),
])  # fmt: skip
def test_invalid_axes_name_their_key(axes, message):
    with pytest.raises(ConfigError, match=message):
        plan_sweep(POC, axes)


def test_sweep_files_name_what_is_wrong(tmp_path):
    from coaxflow.sweep import load_sweep
    from coaxflow.sweep.plan import _flatten_axes

    with pytest.raises(ConfigError, match=r"cannot read sweep file"):
        load_sweep(tmp_path / "missing.toml")
    f = tmp_path / "s.toml"
    f.write_text('[model]\nkind = "poc-single"\n[sweep]\n', encoding="utf-8")
    assert load_sweep(f) == ({"model": {"kind": "poc-single"}}, {})
    f.write_text('sweep = 3\n[model]\nkind = "poc-single"\n', encoding="utf-8")
    with pytest.raises(ConfigError, match=r"^sweep: must be a table of dotted keys and lists$"):
        load_sweep(f)
    with pytest.raises(ConfigError, match=r"^sweep.model: empty table; give a list of values$"):
        _flatten_axes({"model": {}})


def test_errors_of_a_swept_key_name_that_key():
    fast = {"model": {"kind": "poc-coaxial", "spacing": 0.5}, "solver": {"method": "fast", "dt": 0.05, "t_end": 3.0}}
    # the message has more ": " after the key's own: the key is the part before the first
    with pytest.raises(ConfigError, match=r"^sweep.solver.dt = 0.3: method 'fast' needs at least 4 steps per delay: d̄/dt = 1.66667"):
        plan_sweep(fast, {"solver.dt": [0.05, 0.3]})
    # an error inside a swept list names the swept key
    with pytest.raises(ConfigError, match=r"""^sweep.output.r = \["a"\]: must be a number \(got 'a'\)$"""):
        plan_sweep(POC, {"output.r": [[0.5], ["a"]]})


def test_the_base_configuration_is_kept_as_it_was_given():
    from coaxflow.config import Config, parse_config

    given = {"model": {"kind": "poc-single"}, "solver": {"dt": 0.05, "t_end": 0.5}, "output": {"r": (0.5,)}}
    cfg = parse_config(given)
    assert plan_sweep(cfg, {"model.k": [1.0]}).base == {"model": {"kind": "poc-single"}, "solver": {"dt": 0.05, "t_end": 0.5}, "output": {"r": [0.5]}}
    full = cfg.model_dump(by_alias=True, mode="json")
    # a Config whose set fields do not describe it (they parse to another one, or to none) is taken in full
    some = Config.model_construct(_fields_set={"model"}, **dict(cfg))
    none = Config.model_construct(_fields_set=set(), **dict(cfg))
    for odd in (some, none):
        base = plan_sweep(odd, {"model.k": [1.0]}).base
        assert base == full and base["output"]["r"] == [0.5] and base["solver"]["dt"] == 0.05
    mapping = {"model": {"kind": "poc-single"}, "solver": {"dt": 0.05, "t_end": 0.5}}
    plan = plan_sweep(mapping, {"model.k": [1.0]})
    mapping["solver"]["dt"] = 0.1  # the plan holds its own copy
    assert plan.base["solver"]["dt"] == 0.05
    with pytest.raises(TypeError, match="^config must be a Config or a mapping, not list$"):
        plan_sweep([("model", {})], {"model.k": [1.0]})


def test_the_fingerprint_formula_is_pinned():
    """Resuming needs the same fingerprint from the same sweep in every later coaxflow of the same
    version: a change to what it hashes, or how, would refuse every existing checkpoint."""
    import hashlib

    from coaxflow._version import __version__

    plan = plan_sweep(POC, {"model.k": [0.5, 1.0]}, reduce=_keep_alpha)
    ident = {"format": 1, "version": __version__, "axes": [["model.k", "k", [0.5, 1.0]]],
             "cases": [c.model_dump(by_alias=True, mode="json") for c in plan.configs], "reduce": f"{__name__}._keep_alpha"}
    text = json.dumps(ident, sort_keys=True, default=str)
    assert text.index('"axes"') < text.index('"cases"') < text.index('"format"')  # sorted keys
    assert plan.fingerprint == hashlib.sha256(text.encode()).hexdigest()


def test_a_tuple_of_values_is_a_list_and_axes_must_be_a_mapping():
    assert plan_sweep(POC, {"model.k": (0.5, 1.0)}).axes[0].values == (0.5, 1.0)
    with pytest.raises(ConfigError, match="^sweep: axes must map dotted keys to lists of values$"):
        plan_sweep(POC, [("model.k", [1.0])])


def test_dimension_names_avoid_result_names_and_each_other():
    base = {"model": {"kind": "poc-coaxial"}, "trim": {"mode": "pitch", "theta_U": 1.0, "theta_L": 1.0}, "solver": {"dt": 0.05, "t_end": 1.0}}
    plan = plan_sweep(base, {"trim.theta_U": [1.0, 1.5], "model.k": [1.0], "solver.t_end": [1.0]})
    assert plan.dims == ("trim_theta_U", "k", "t_end")
    # two keys with one last part: both take their whole key; a whole key may clash too
    assert [a.dim for a in _axes({"a.x": [1], "b.x": [2], "c.y": [3]})] == ["a_x", "b_x", "y"]
    with pytest.raises(ConfigError, match=r"^sweep.a.b.c: its dimension name 'a_b_c' clashes with another axis or a result variable$"):
        _axes({"a.b.c": [1], "x.c": [2], "a.b_c": [3], "y.b_c": [4]})


def test_a_case_rule_that_no_single_key_owns_names_the_case():
    base = {"model": {"kind": "poc-single"}, "solver": {"dt": 0.05, "t_end": 1.0}}
    with pytest.raises(ConfigError, match=r"^sweep: case model.k=1.0, solver.t_end=1.0: output.profile_times: every time must be <= solver.t_end$"):
        plan_sweep({**base, "output": {"profile_times": [2.0]}}, {"model.k": [1.0], "solver.t_end": [1.0]})


def test_case_scalars_and_short_values():
    assert is_case_scalar("delay") and is_case_scalar("theta_U") and is_case_scalar("theta_F")
    assert not is_case_scalar("theta_UL") and not is_case_scalar("theta") and not is_case_scalar("xtheta_U")
    assert not is_case_scalar("theta_u") and not is_case_scalar("delay_s")
    assert short_repr([1.0, "a"]) == '[1.0, "a"]' and short_repr("σ") == '"σ"' and short_repr(0.5) == "0.5"
    assert short_repr({"a": 1}) == '{"a": 1}' and short_repr(None) == "None"


class _Direct(CaseReduction):
    """A reduction that evaluates its case itself (no run): k and a per-case delay of 2k."""

    def case(self, config):
        return xr.Dataset({"k": ((), config.model.k)}, attrs={"delay": 2.0 * config.model.k, "note": "direct"})

    def __call__(self, ds):
        return ds


def _keep_alpha(ds):
    return ds[["alpha_U"]]


def test_a_reduction_is_named_by_its_function_or_its_class():
    assert reduce_name(None) is None
    assert reduce_name(_keep_alpha) == f"{__name__}._keep_alpha"
    assert reduce_name(_Direct()) == reduce_name(_Direct) == f"{__name__}._Direct"
    # so a plan's fingerprint is the same for every instance, in every process (resumable)
    a, b = (plan_sweep(POC, {"model.k": [1.0]}, reduce=_Direct()) for _ in range(2))
    assert a.fingerprint == b.fingerprint and a.fingerprint != plan_sweep(POC, {"model.k": [1.0]}).fingerprint
    with pytest.raises(TypeError, match="^reduce must be a callable taking and returning an xarray.Dataset$"):
        reduce_name(3)


def test_the_periodic_sample_of_a_dataset_has_one_name_in_every_process():
    from coaxflow.dataset import PERIODIC_SAMPLE, PeriodicSample, chapter7_recipe

    assert reduce_name(PERIODIC_SAMPLE) == "coaxflow.dataset.PeriodicSample"
    recipe = chapter7_recipe()
    axes = {"model.spacing": [0.1]}
    assert plan_sweep(recipe.base, axes, reduce=PeriodicSample()).fingerprint == plan_sweep(recipe.base, axes, reduce=PERIODIC_SAMPLE).fingerprint


# ---------------------------------------------------------------------------------------------
# The case runner
# ---------------------------------------------------------------------------------------------


def test_a_case_reduction_evaluates_the_case_itself():
    config = plan_sweep(POC, {"model.k": [3.0]}).configs[0]
    ds, scalars = evaluate_case(config, _Direct())
    assert float(ds.k) == 3.0 and scalars == {"delay": 6.0}
    res = sweep(POC, {"model.k": [1.0, 3.0]}, workers=1, reduce=_Direct())
    assert res.k.values.tolist() == [1.0, 3.0] and res.delay.values.tolist() == [2.0, 6.0]
    assert res.attrs["note"] == "direct" and res.attrs["reduce"] == f"{__name__}._Direct"


def test_a_function_reduces_the_run_after_its_scalars_are_taken():
    config = plan_sweep(POC, {"model.k": [2.0]}).configs[0]
    full, full_scalars = evaluate_case(config)
    ds, scalars = evaluate_case(config, _keep_alpha)
    assert list(ds.data_vars) == ["alpha_U"] and scalars == full_scalars and "delay" in scalars
    np.testing.assert_array_equal(ds.alpha_U.values, full.alpha_U.values)

    def with_case(ds):  # a `case` attribute is no protocol: only a CaseReduction is asked for its case
        return ds[["alpha_U"]]

    with_case.case = lambda config: pytest.fail("a function's `case` attribute was called")
    assert list(evaluate_case(config, with_case)[0].data_vars) == ["alpha_U"]
    with pytest.raises(TypeError, match="reduce returned DataArray, not an xarray.Dataset"):
        evaluate_case(config, lambda ds: ds.alpha_U)


def test_one_line_messages_and_failed_records():
    assert one_line(ValueError("a\n  b\tc ")) == "ValueError: a b c"
    assert one_line(KeyError()) == "KeyError"
    assert failed_record(3, "why") == {"index": 3, "status": "failed", "message": "why"}
    assert failed_record(3, "why", 0.5) == {"index": 3, "status": "failed", "message": "why", "seconds": 0.5}


def test_encoding_a_case_keeps_names_dims_values_and_attributes():
    ds = xr.Dataset(
        {"v": (("t", "r"), np.arange(6.0).reshape(3, 2), {"units": "1", "w": np.array([1, 2])}),
         "s": ((), np.float32(2.5)), "o": (("r",), np.array(["a", "bc"], dtype=object))},
        coords={"t": ("t", [0.0, 0.1, 0.2], {"units": "rad"}), "r": [0.5, 0.8]},
        attrs={"kind": "poc", "n": np.int64(3), "a": np.array([0.5, 1.5])},
    )  # fmt: skip
    meta, arrays = encode(ds)
    assert set(arrays) == {f"v{i}" for i in range(5)} and all(isinstance(a, np.ndarray) for a in arrays.values())
    assert all(a.dtype != object for a in arrays.values())
    c = decode({"meta": meta, "arrays": arrays})
    assert set(c.coords) == {"t", "r"} and set(c.data) == {"v", "s", "o"}
    dims, arr, attrs = c.data["v"]
    assert dims == ("t", "r") and np.array_equal(arr, ds.v.values) and attrs["units"] == "1"
    assert attrs["w"].dtype == np.array([1, 2]).dtype and attrs["w"].tolist() == [1, 2]
    assert c.data["o"][1].tolist() == ["a", "bc"] and c.data["s"][1].dtype == np.float32
    assert c.coords["t"][2] == {"units": "rad"}
    assert c.attrs["kind"] == "poc" and c.attrs["n"] == 3 and type(c.attrs["n"]) is int
    assert c.attrs["a"].tolist() == [0.5, 1.5]


# ---------------------------------------------------------------------------------------------
# The checkpoint format (an existing checkpoint must stay resumable)
# ---------------------------------------------------------------------------------------------


def test_the_checkpoint_files_keep_their_format(tmp_path):
    ck = tmp_path / "ck"
    res = sweep(POC, {"model.k": [0.5, 1.0]}, workers=1, checkpoint=ck)
    plan = plan_sweep(POC, {"model.k": [0.5, 1.0]})
    assert CHECKPOINT_FORMAT == 1
    assert sorted(p.name for p in ck.iterdir()) == ["case-000000.npz", "case-000001.npz", "sweep.json"]
    man = json.loads((ck / "sweep.json").read_text(encoding="utf-8"))
    assert man == manifest(plan)
    assert set(man) == {"format", "coaxflow_version", "fingerprint", "n_cases", "axes", "base", "reduce"}
    assert man["format"] == 1 and man["n_cases"] == 2 and man["axes"] == {"model.k": [0.5, 1.0]} and man["base"] == POC
    assert man["fingerprint"] == res.attrs["sweep_fingerprint"] == plan.fingerprint and man["reduce"] is None
    with np.load(ck / "case-000001.npz", allow_pickle=False) as f:
        head = json.loads(str(f["__head__"]))
        members = set(f.files)
        meta = json.loads(str(f["__meta__"]))
    assert set(head) == {"fingerprint", "index", "scalars", "seconds"} and head["index"] == 1
    assert head["fingerprint"] == plan.fingerprint and set(head["scalars"]) == {"delay", "theta_U"}
    assert members == {"__head__", "__meta__", *(v["key"] for v in meta["variables"])}
    assert set(meta) == {"variables", "attrs"} and set(meta["variables"][0]) == {"name", "dims", "coord", "key", "attrs"}


def test_a_case_file_written_in_the_documented_format_is_resumed(tmp_path):
    """A case file made by hand from the layout in coaxflow.sweep.checkpoint (as an older coaxflow
    of the same version wrote it) is loaded, not run again."""
    ck = tmp_path / "ck"
    axes = {"model.k": [0.5, 1.0]}
    plan = plan_sweep(POC, axes)
    ref = sweep(POC, axes, workers=1)
    ck.mkdir()
    (ck / "sweep.json").write_text(json.dumps(manifest(plan)), encoding="utf-8")
    one = xr.Dataset({"marker": ((), 7.0)}, attrs={"delay": 9.0})
    meta, arrays = encode(one)
    head = json.dumps({"fingerprint": plan.fingerprint, "index": 0, "scalars": {"delay": 9.0}, "seconds": 0.1})
    np.savez(ck / "case-000000.npz", __head__=np.array(head), __meta__=np.array(meta), **arrays)
    seen = []
    res = sweep(POC, axes, workers=1, checkpoint=ck, resume=True, progress=lambda d, t, f: seen.append(d))
    assert seen == [2]  # only case 1 ran
    assert float(res.marker.sel(k=0.5)) == 7.0 and np.isnan(res.marker.sel(k=1.0))
    assert float(res.delay.sel(k=0.5)) == 9.0 and float(res.delay.sel(k=1.0)) == float(ref.delay.sel(k=1.0))
    np.testing.assert_array_equal(res.alpha_U.sel(k=1.0).values, ref.alpha_U.sel(k=1.0).values)


def test_read_case_refuses_other_sweeps_and_other_indices(tmp_path):
    rec = {"index": 4, "scalars": {"delay": 1.0}, "seconds": 0.2, **dict(zip(("meta", "arrays"), encode(xr.Dataset({"x": ((), 1.0)}))))}
    write_case(tmp_path, rec, "abc")
    path = case_path(tmp_path, 4)
    assert path.name == "case-000004.npz" and case_path(tmp_path, 1234567).name == "case-1234567.npz"
    back = read_case(path, "abc", 4)
    assert back["status"] == "ok" and back["message"] == "" and back["scalars"] == {"delay": 1.0} and back["seconds"] == 0.2
    assert decode(back).data["x"][1] == 1.0
    assert read_case(path, "other", 4) is None and read_case(path, "abc", 5) is None
    assert read_case(tmp_path / "missing.npz", "abc", 4) is None


def test_load_checkpoint_refuses_what_it_cannot_resume(tmp_path):
    plan = plan_sweep(POC, {"model.k": [0.5]})
    assert load_checkpoint(tmp_path / "new", plan, resume=False) == {}
    assert load_checkpoint(tmp_path, plan, resume=False) == {}  # an empty directory
    (tmp_path / "file").write_text("x")
    with pytest.raises(CheckpointError, match="exists and is not a directory"):
        load_checkpoint(tmp_path / "file", plan, resume=True)
    ck = tmp_path / "ck"
    ck.mkdir()
    (ck / "case-000000.npz").write_bytes(b"x")
    with pytest.raises(CheckpointError, match="holds finished cases of an earlier run"):
        load_checkpoint(ck, plan, resume=False)
    with pytest.raises(CheckpointError, match="sweep.json' is missing or unreadable"):
        load_checkpoint(ck, plan, resume=True)
    old = manifest(plan) | {"fingerprint": "x", "coaxflow_version": "0.0.1"}
    (ck / "sweep.json").write_text(json.dumps(old), encoding="utf-8")
    with pytest.raises(CheckpointError, match=r"written by coaxflow 0.0.1 \(checkpoint format 1\), this is"):
        load_checkpoint(ck, plan, resume=True)
    (ck / "sweep.json").write_text(json.dumps(manifest(plan) | {"fingerprint": "x", "reduce": "m.f"}), encoding="utf-8")
    with pytest.raises(CheckpointError, match=r"the per-case reduction differs \(was m.f, now None\)"):
        load_checkpoint(ck, plan, resume=True)
    (ck / "sweep.json").write_text(json.dumps(manifest(plan) | {"fingerprint": "x"}), encoding="utf-8")
    with pytest.raises(CheckpointError, match="its cases differ from this sweep's"):
        load_checkpoint(ck, plan, resume=True)
    (ck / "sweep.json").write_text(json.dumps(manifest(plan)), encoding="utf-8")
    assert load_checkpoint(ck, plan, resume=True) == {}  # the damaged case file is run again


# ---------------------------------------------------------------------------------------------
# Stacking records
# ---------------------------------------------------------------------------------------------


def _rec(k, ds, scalars=None):
    meta, arrays = encode(ds)
    return {"index": k, "status": "ok", "message": "", "scalars": scalars or {}, "meta": meta, "arrays": arrays, "seconds": 0.0}


def _case(k_value, n_t=3, **extra_attrs):
    t = np.arange(n_t) * 0.1
    return xr.Dataset(
        {"a": (("t", "r"), np.outer(t + k_value, [1.0, 2.0]), {"units": "1"}),
         "n": (("t",), np.arange(n_t, dtype=np.int64)), "w": ((), "x" * int(k_value)), "f": ((), True)},
        coords={"t": t, "r": ("r", [0.5, 0.8], {"long_name": "radius"})},
        attrs={"kind": "poc", "model.k": k_value, "config_json": "{}", "theta_U": 0.1, **extra_attrs},
    )  # fmt: skip


def test_stacking_puts_the_swept_dimensions_first_and_fills_holes():
    plan = plan_sweep(POC, {"model.k": [1.0, 2.0, 3.0]})
    records = {0: _rec(0, _case(1.0), {"theta_U": 0.5, "delay": 1.0}), 2: _rec(2, _case(3.0), {"delay": 3.0}),
               1: failed_record(1, "RuntimeError: no")}  # fmt: skip
    res = stack(plan, records)
    assert res.a.dims == ("k", "t", "r") and res.a.attrs == {"units": "1"}
    np.testing.assert_array_equal(res.a.sel(k=3.0).values, _case(3.0).a.values)
    assert np.isnan(res.a.sel(k=2.0).values).all()
    assert res.n.dtype == float and np.isnan(res.n.sel(k=2.0)).all() and res.n.sel(k=3.0).values.tolist() == [0, 1, 2]
    assert res.w.values.tolist() == ["x", "", "xxx"] and res.f.dtype == float  # booleans with a hole: NaN needs floats
    assert res.k.values.tolist() == [1.0, 2.0, 3.0] and res.k.attrs == {"sweep_key": "model.k"}
    assert res.r.attrs == {"long_name": "radius"}
    assert res.status.values.tolist() == ["ok", "failed", "ok"] and res.message.values.tolist() == ["", "RuntimeError: no", ""]
    assert np.array_equal(res.theta_U.values, [0.5, np.nan, np.nan], equal_nan=True)
    assert res.delay.values.tolist()[::2] == [1.0, 3.0] and res.delay.attrs["description"].startswith("co-state delay")
    assert res.theta_U.attrs["description"] == "trimmed pitch of the upper rotor in each case"
    assert list(res.data_vars)[-4:] == ["theta_U", "delay", "status", "message"]
    assert res.attrs["kind"] == "poc" and "config_json" not in res.attrs and "model.k" not in res.attrs
    assert "theta_U" not in res.attrs and res.attrs["n_cases"] == 3 and res.attrs["n_failed"] == 1
    assert json.loads(res.attrs["sweep_keys"]) == ["model.k"] and json.loads(res.attrs["sweep_json"]) == {"model.k": [1.0, 2.0, 3.0]}
    assert json.loads(res.attrs["base_config_json"]) == POC and res.attrs["sweep_fingerprint"] == plan.fingerprint
    assert "reduce" not in res.attrs


def test_stacking_without_holes_keeps_integers_and_booleans():
    plan = plan_sweep(POC, {"model.k": [1.0, 2.0]})
    res = stack(plan, {0: _rec(0, _case(1.0)), 1: _rec(1, _case(2.0))})
    assert res.n.dtype == np.int64 and res.f.dtype == bool and res.f.values.tolist() == [True, True]
    assert res.attrs["n_failed"] == 0 and "theta_U" not in res and "delay" not in res


def test_stacking_keeps_only_the_attributes_every_case_shares():
    plan = plan_sweep(POC, {"model.k": [1.0, 2.0, 3.0]})
    cases = [_case(1.0, same=np.array([1, 2]), mixed=1), _case(2.0, same=np.array([1, 2]), mixed=1.0),
             _case(3.0, same=np.array([1, 2]), mixed=1)]  # fmt: skip
    res = stack(plan, {k: _rec(k, c) for k, c in enumerate(cases)})
    assert res.attrs["same"].tolist() == [1, 2] and "mixed" not in res.attrs  # 1 and 1.0 differ in type
    other = _case(3.0, same=np.array([1, 3]))
    assert "same" not in stack(plan, {0: _rec(0, cases[0]), 2: _rec(2, other)}).attrs
    longer = _case(3.0, same=np.array([1, 2, 3]))
    assert "same" not in stack(plan, {0: _rec(0, cases[0]), 2: _rec(2, longer)}).attrs
    assert "same" not in stack(plan, {0: _rec(0, cases[0]), 2: _rec(2, _case(3.0))}).attrs  # missing in one


def test_stacking_nothing_that_ran():
    plan = plan_sweep(POC, {"model.k": [1.0, 2.0]}, reduce=_keep_alpha)
    res = stack(plan, {1: failed_record(1, "lost")})
    assert list(res.data_vars) == ["status", "message"] and res.status.values.tolist() == ["missing", "failed"]
    assert res.message.values.tolist() == ["not run", "lost"] and res.attrs["n_failed"] == 2
    assert res.attrs["reduce"] == f"{__name__}._keep_alpha" and "kind" not in res.attrs


def test_stacking_cases_on_different_grids_joins_their_coordinates():
    plan = plan_sweep(POC, {"model.k": [1.0, 2.0]})
    res = stack(plan, {0: _rec(0, _case(1.0, n_t=2)), 1: _rec(1, _case(2.0, n_t=4))})
    assert res.sizes["t"] == 4 and res.a.dims == ("k", "t", "r")
    assert np.isnan(res.a.sel(k=1.0).values[2:]).all() and np.isfinite(res.a.sel(k=1.0).values[:2]).all()
    np.testing.assert_array_equal(res.a.sel(k=2.0).values, _case(2.0, n_t=4).a.values)
    assert res.r.attrs == {"long_name": "radius"} and res.a.attrs == {"units": "1"}


def test_stacking_a_variable_in_other_dim_orders_and_a_taken_dimension_name():
    plan = plan_sweep(POC, {"model.k": [1.0, 2.0]})
    first = _case(1.0)
    second = _case(2.0).transpose("r", "t")
    res = stack(plan, {0: _rec(0, first), 1: _rec(1, second)})
    assert res.a.dims == ("k", "t", "r")
    np.testing.assert_array_equal(res.a.sel(k=2.0).values, _case(2.0).a.values)
    # a run with a variable or dimension named like an axis: the axis takes its whole key ...
    taken = stack(plan, {0: _rec(0, first.assign(k=((), 1.0))), 1: _rec(1, _case(2.0).assign(k=((), 2.0)))})
    assert taken.a.dims == ("model_k", "t", "r") and taken.model_k.attrs["sweep_key"] == "model.k"
    assert taken.k.dims == ("model_k",) and taken.k.values.tolist() == [1.0, 2.0]
    # ... and, if that is taken too, a suffix
    both = {k: _rec(k, c.assign(k=((), 1.0), model_k=((), 1.0))) for k, c in enumerate([first, _case(2.0)])}
    assert stack(plan, both).a.dims == ("model_k_sweep", "t", "r")


def test_same_coords_compares_names_dims_shapes_dtypes_and_values():
    from coaxflow.sweep.case import CaseArrays
    from coaxflow.sweep.stack import _same_coords

    def case(**coords):
        return CaseArrays({n: (d, np.asarray(a), {}) for n, (d, a) in coords.items()}, {}, {})

    t = ("t",), [0.0, 0.1]
    assert _same_coords([case(t=t), case(t=t), case(t=t)])
    assert not _same_coords([case(t=t), case(t=t, r=(("r",), [0.5]))])  # another coordinate
    assert not _same_coords([case(t=t), case(t=(("s",), [0.0, 0.1]))])  # other dims
    assert not _same_coords([case(t=t), case(t=(("t",), [0.0, 0.1, 0.2]))])  # other shape
    assert not _same_coords([case(t=t), case(t=(("t",), np.array([0.0, 0.1], dtype=np.float32)))])  # other dtype
    assert not _same_coords([case(t=t), case(t=t), case(t=(("t",), [0.0, 0.2]))])  # other values, in the third


def test_stacking_cases_on_grids_of_one_size_but_other_values():
    plan = plan_sweep(POC, {"model.k": [1.0, 2.0]})
    other = _case(2.0).assign_coords(t=[0.0, 0.15, 0.3])
    res = stack(plan, {0: _rec(0, _case(1.0)), 1: _rec(1, other)})
    assert res.t.values.tolist() == [0.0, 0.1, 0.15, 0.2, 0.3]
    assert np.isnan(res.a.sel(k=1.0, t=0.15)).all() and np.isnan(res.a.sel(k=2.0, t=0.1)).all()
    np.testing.assert_array_equal(res.a.sel(k=2.0, t=[0.0, 0.15, 0.3]).values, other.a.values)


def test_stacking_keeps_float_widths_and_transposes_any_dim_order():
    plan = plan_sweep(POC, {"model.k": [1.0, 2.0, 3.0]})
    cube = np.arange(24.0).reshape(2, 3, 4)

    def case(order):
        ds = xr.Dataset({"c": (("x", "y", "z"), cube), "h": ((), np.float32(1.5)), "z2": ((), np.complex128(1 + 2j))})
        return ds.transpose(*order)

    res = stack(plan, {0: _rec(0, case(("x", "y", "z"))), 2: _rec(2, case(("y", "x", "z")))})
    assert res.c.dims == ("k", "x", "y", "z")
    np.testing.assert_array_equal(res.c.sel(k=3.0).values, cube)
    assert res.h.dtype == np.float32 and np.isnan(res.h.sel(k=2.0)) and float(res.h.sel(k=3.0)) == 1.5
    assert res.z2.dtype == np.complex128 and complex(res.z2.sel(k=3.0)) == 1 + 2j and np.isnan(complex(res.z2.sel(k=2.0)).real)


def test_stacked_per_case_variables_describe_themselves():
    from coaxflow._version import __version__

    plan = plan_sweep(POC, {"model.k": [1.0]})
    res = stack(plan, {0: _rec(0, _case(1.0), {"theta_U": 0.1, "theta_L": 0.2, "theta_F": 0.3, "delay": 1.0})})
    assert res.theta_L.attrs == {"description": "trimmed pitch of the lower rotor in each case"}
    assert res.delay.attrs == {"description": "co-state delay d̄ of each case (Ωt)"}
    assert res.theta_F.attrs == {} and float(res.theta_F[0]) == 0.3
    assert res.status.attrs == {"description": "'ok' or 'failed' (then the case's variables are NaN)"}
    assert res.message.attrs == {"description": "why a case failed ('' if it did not)"}
    assert res.status.dtype.kind == "U" and res.message.dtype.kind == "U"
    assert res.attrs["coaxflow_version"] == __version__


def test_a_swept_dimension_avoids_the_runs_coordinates_and_dimensions():
    plan = plan_sweep(POC, {"model.k": [1.0, 2.0]})
    # a coordinate (not a dimension) of the runs named k
    labelled = {j: _rec(j, _case(v).assign_coords(k=("t", [7.0, 8.0, 9.0]))) for j, v in enumerate([1.0, 2.0])}
    res = stack(plan, labelled)
    assert res.a.dims == ("model_k", "t", "r") and res.k.dims == ("t",)
    # a dimension of the runs named k, without a coordinate
    dimmed = {j: _rec(j, _case(v).assign(g=(("k",), [1.0, 2.0, 3.0]))) for j, v in enumerate([1.0, 2.0])}
    res = stack(plan, dimmed)
    assert res.g.dims == ("model_k", "k") and res.model_k.values.tolist() == [1.0, 2.0]
