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
    (_with("solver", dt=0.03, t_end=1.0), "solver.t_end", "integer multiple"),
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
