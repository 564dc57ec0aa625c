"""Configuration validation: each bad input names its field and the allowed range."""

import pytest

from coaxflow.config import ConfigError, load_config, parse_config

BASE = {"model": {"kind": "poc-coaxial"}}


def _with(table, **kv):
    cfg = {k: dict(v) for k, v in BASE.items()}
    cfg.setdefault(table, {}).update(kv)
    return cfg


BAD = [
    (_with("model", spacing=-1.0), "model.spacing", "greater than 0"),
    (_with("model", spacing=0.0), "model.spacing", "greater than 0"),
    (_with("model", k=-2.0), "model.k", "greater than or equal to 0"),
    (_with("model", foo=1), "model.foo", "unknown key"),
    ({"model": {"kind": "poc-coaxial"}, "extra": {}}, "extra", "unknown key"),
    (_with("model", flapping=True), "model.flapping", "lock_number and p_squared"),
    (_with("model", flapping=True, lock_number=5.0), "model.flapping", "p_squared"),
    (_with("model", lock_number=5.0), "model.flapping", "flapping = false"),
    (_with("model", flapping=True, lock_number=-5.0, p_squared=1.0), "model.lock_number", "greater than 0"),
    ({"model": {"kind": "rotor"}}, "model", "kind must be one of"),
    ({"model": {}}, "model.kind", "missing kind"),
    ({}, "model", "Field required"),
    (_with("solver", dt=0.0), "solver.dt", "greater than 0"),
    (_with("solver", dt=-0.1), "solver.dt", "greater than 0"),
    (_with("solver", dt=0.01, t_end=1e6), "solver.t_end", "exceeds the limit of 5e6"),
    (_with("solver", method="euler"), "solver.method", "'march'"),
    (_with("solver", terminal="exact"), "solver.terminal", "'zero' or 'steady'"),
    (_with("trim", mode="pitch", theta_U=1.0), "trim.theta_L", "needs theta_L"),
    (_with("trim", mode="pitch"), "trim.theta_U", "needs theta_U"),
    (_with("trim", mode="load-sharing", theta_U=1.0), "trim.theta_U", "only used with mode = 'pitch'"),
    (_with("trim", total_lift=-1.0), "trim.total_lift", "greater than 0"),
    (_with("output", r=[0.5, 1.5]), "output.r", "[0, 1]"),
    (_with("solver", method="closed-form"), "solver.method", "closed-form"),
    (_with("model", spacing=float("nan")), "model.spacing", "nan"),
]


@pytest.mark.parametrize("data, field, text", BAD, ids=[b[1] + ":" + b[2][:20] for b in BAD])
def test_invalid_input_names_the_field(data, field, text):
    with pytest.raises(ConfigError) as err:
        parse_config(data)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(field), msg
    assert text in msg, msg


def test_defaults_and_lambda_alias():
    cfg = parse_config({"model": {"kind": "poc-single", "lambda": 3.0}})
    assert cfg.model.lambda_ == 3.0
    assert cfg.solver.terminal == "steady" and cfg.trim.mode == "load-sharing"
    assert cfg.as_flat_dict()["model.lambda"] == 3.0


def test_examples_load(tmp_path):
    from pathlib import Path

    from coaxflow.sweep import load_sweep, plan_sweep

    for path in sorted(Path(__file__).parents[1].joinpath("examples").glob("*.toml")):
        if path.name.startswith("sweep_"):
            base, axes = load_sweep(path)
            assert len(plan_sweep(base, axes)) > 1  # every case validates
        else:
            load_config(path)


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[model\nkind=")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(bad)


@pytest.mark.parametrize("table, field", [
    ({"shape": "ramp"}, "input.ramp_time"),
    ({"shape": "ramp", "ramp_time": -1.0}, "input.ramp_time"),
    ({"shape": "sinusoid", "frequency": 1.0}, "input.amplitude"),
    ({"shape": "sinusoid", "amplitude": [0.1], "frequency": 1.0}, "input.amplitude"),
    ({"shape": "sinusoid", "amplitude": [0.1, 0.1]}, "input.frequency"),
    ({"shape": "step", "ramp_time": 1.0}, "input.ramp_time"),
    ({"shape": "chirp"}, "input.shape"),
])
def test_invalid_input_table(table, field):
    with pytest.raises(ConfigError) as err:
        parse_config({"model": {"kind": "poc-coaxial"}, "input": table})
    assert str(err.value).startswith(field), str(err.value)


# ---------------------------------------------------------------------------------------------
# Issue 13: files that are not UTF-8 TOML, integers beyond TOML's range, configs in Python, and
# the Python API's input checks (the bad-input suite grows).
# ---------------------------------------------------------------------------------------------

import numpy as np  # noqa: E402

import coaxflow  # noqa: E402
from coaxflow.config import as_config  # noqa: E402


@pytest.mark.parametrize("raw, text", [
    (bytes(range(256)), "binary file"),
    ('[model]\nkind = "poc-coaxial" # déjà\n'.encode("latin-1"), "not UTF-8 (byte 0xe9 at offset 32)"),
    ('[model]\nkind = "poc-coaxial"\n'.encode("utf-16"), "UTF-16 text"),
    (b"[model]\x00\nkind = 1", "binary file"),
])
def test_files_that_are_not_utf8_toml_are_one_line_config_errors(tmp_path, raw, text):
    path = tmp_path / "c.toml"
    path.write_bytes(raw)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(path)) and "must be UTF-8 TOML" in msg and text in msg, msg


def test_a_utf8_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "c.toml"
    path.write_bytes(b"\xef\xbb\xbf[model]\nkind = \"poc-coaxial\"\n")
    assert load_config(path).model.kind == "poc-coaxial"


@pytest.mark.parametrize("data, field", [
    (_with("model", k=10**400), "model.k"),
    (_with("output", r=[0.5, -(10**30)]), "output.r[1]"),
    (_with("solver", dt=2**63), "solver.dt"),
])
def test_integers_beyond_tomls_64_bit_range_name_their_field(data, field):
    with pytest.raises(ConfigError) as err:
        parse_config(data)
    assert str(err.value).startswith(f"{field}: ") and "64-bit" in str(err.value), str(err.value)
    assert len(str(err.value)) < 200  # the number is not repeated in full


def test_an_unknown_kind_names_model_kind_and_the_value():
    with pytest.raises(ConfigError) as err:
        parse_config({"model": {"kind": "rotor"}})
    assert str(err.value) == ("model.kind: kind must be one of 'poc-single', 'poc-coaxial', 'infinite-blade', "
                              "'finite-blade' (got 'rotor')")


def test_output_lists_have_a_length_limit():
    with pytest.raises(ConfigError, match=r"^output\.psi_deg: .*at most 1000 entries, got 1001"):
        parse_config(_with("output", psi_deg=[0.0] * 1001))


def test_replace_returns_a_new_validated_config():
    cfg = parse_config({"model": {"kind": "poc-coaxial", "k": 2.0}, "solver": {"dt": 0.05, "t_end": 2.0}})
    new = cfg.replace(model={"spacing": 2.0}, solver={"t_end": 4.0})
    assert (new.model.spacing, new.model.k, new.solver.t_end, new.solver.dt) == (2.0, 2.0, 4.0, 0.05)
    assert cfg.model.spacing == 1.0  # unchanged
    with pytest.raises(ConfigError, match=r"^model\.spacing: Input should be greater than 0 \(got -1\)"):
        cfg.replace(model={"spacing": -1})
    with pytest.raises(ConfigError, match=r"^model\.spacing"):  # pydantic's model_copy(update=...) skipped this
        cfg.model_copy(update={"model": cfg.model.model_copy(update={"spacing": -1.0})})
    other = cfg.replace(model={"kind": "infinite-blade", "states": 4}, trim={"total_lift": None, "C_T": 0.01})
    assert other.model.kind == "infinite-blade" and other.model.states == 4  # a new kind: a new table
    with pytest.raises(ConfigError, match="^colour: unknown table"):
        cfg.replace(colour={"x": 1})
    assert cfg.model_copy() == cfg


def test_run_and_trim_take_a_config_a_mapping_or_a_path(tmp_path):
    data = {"model": {"kind": "poc-coaxial"}, "solver": {"dt": 0.05, "t_end": 1.0}}
    path = tmp_path / "c.toml"
    path.write_text('[model]\nkind = "poc-coaxial"\n[solver]\ndt = 0.05\nt_end = 1.0\n')
    runs = [coaxflow.run(x) for x in (parse_config(data), data, path, str(path))]
    for ds in runs[1:]:
        np.testing.assert_array_equal(ds.V_L.values, runs[0].V_L.values)
    assert coaxflow.trim(data).pitch.shape == (2,)
    for bad in (None, 3, ["model"]):
        with pytest.raises(TypeError, match=r"config must be a coaxflow\.Config, a mapping .* or the path of a TOML file"):
            coaxflow.run(bad)
    assert as_config(path).solver.t_end == 1.0


def test_stepper_refuses_strings_booleans_huge_pitch_and_nan_snapshots():
    """Item 6 (fixed in the stepper; checked here): what Stepper.step and restore accept."""
    from coaxflow.stepper import Stepper

    st = Stepper.from_config(parse_config({"model": {"kind": "poc-coaxial"}, "solver": {"dt": 0.05, "t_end": 1.0}}))
    for bad in (("0.2", 0.3), (True, 0.3), (np.bool_(False), 0.3)):
        with pytest.raises(TypeError, match="must be numbers"):
            st.step(*bad)
    for bad in ((1e306, 0.3), (float("nan"), 0.3), (0.2,)):
        with pytest.raises(ValueError):
            st.step(*bad)
    with pytest.raises(ValueError):
        st.run(np.full((3, 2), 1e306))
    out = st.step(0.2, 0.3)
    assert np.all(np.isfinite(out)) and st.n == 1
    snap = st.snapshot()
    snap.state[:] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        st.restore(snap)
    assert st.n == 1  # refused snapshots leave the stepper as it was
