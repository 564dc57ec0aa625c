"""Dimensional results (``[rotor]``, coaxflow.dimensional; issue 28 item 9)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from coaxflow.config import ConfigError, parse_config
from coaxflow.dimensional import ISA_DENSITY, RotorScale

ROOT = Path(__file__).resolve().parent.parent
HARRINGTON = ROOT / "examples" / "harrington_rotor1.toml"
INF = {"model": {"kind": "infinite-blade", "states": 2}, "trim": {"C_T": 0.01}}


def test_scale_factors_by_hand():
    # Harrington's rotor: R = 12.5 ft, ΩR = 500 ft/s, sea level
    sc = RotorScale(radius=3.81, omega=152.4 / 3.81, density=1.225)
    area = math.pi * 3.81**2
    assert sc.tip_speed == pytest.approx(152.4, rel=1e-15)
    assert sc.force == pytest.approx(1.225 * area * 152.4**2, rel=1e-14)  # N per unit C_T
    assert sc.moment == pytest.approx(1.225 * area * 152.4**2 * 3.81, rel=1e-14)  # N m per unit C_Q
    assert sc.power == pytest.approx(sc.moment * sc.omega, rel=1e-14)  # P = ΩQ
    assert 0.002 * sc.force == pytest.approx(2595.0, abs=0.1)


@pytest.mark.parametrize(
    "rotor, where",
    [
        ({"radius": 3.0}, "rotor.tip_speed"),
        ({"density": 1.2}, "rotor.radius"),
        ({"omega": 30.0}, "rotor.radius"),
        ({"radius": 3.0, "omega": 30.0, "tip_speed": 90.0}, "rotor.tip_speed"),
        ({"radius": -1.0, "omega": 3.0}, "rotor.radius"),
        ({"radius": 3.0, "tip_speed": 500.0}, "rotor.tip_speed"),
        ({"radius": 3.0, "omega": 30.0, "density": 0.0}, "rotor.density"),
        ({"radius": 3.0, "omega": 30.0, "radus": 1.0}, "rotor.radus"),
    ],
)
def test_rotor_table_refuses_incomplete_or_out_of_range(rotor, where):
    with pytest.raises(ConfigError, match=rf"^{re.escape(where)}: "):
        parse_config({**INF, "rotor": rotor})


def test_the_proof_of_concept_has_no_dimensions():
    with pytest.raises(ConfigError, match=r"^rotor\.radius: kind = 'poc-coaxial' is in scaled model units"):
        parse_config({"model": {"kind": "poc-coaxial"}, "rotor": {"radius": 3.0, "omega": 30.0}})


def test_density_defaults_to_isa_and_omega_or_tip_speed_agree():
    a = parse_config({**INF, "rotor": {"radius": 2.0, "omega": 30.0}})
    b = parse_config({**INF, "rotor": {"radius": 2.0, "tip_speed": 60.0}})
    sa, sb = RotorScale.from_config(a.rotor), RotorScale.from_config(b.rotor)
    assert sa == sb and sa.density == ISA_DENSITY == 1.225
    assert RotorScale.from_config(parse_config(INF).rotor) is None


@pytest.fixture(scope="module")
def results():
    import coaxflow

    cfg = coaxflow.load_config(HARRINGTON)
    ds = coaxflow.run(cfg)
    plain = coaxflow.run(cfg.replace(rotor={"radius": None, "tip_speed": None}))
    return cfg, ds, plain


def test_result_carries_si_variables_beside_the_nondimensional_ones(results):
    _, ds, plain = results
    sc = RotorScale(radius=3.81, omega=40.0, density=1.225)
    np.testing.assert_allclose(ds["time"].values, ds["t"].values / 40.0, rtol=1e-15)
    assert ds["time"].attrs["units"] == "s"
    for name in ("V_U", "V_L", "V_UL", "V_LU"):
        np.testing.assert_allclose(ds[f"{name}_si"].values, ds[name].values * 152.4, rtol=1e-15)
        assert ds[f"{name}_si"].attrs["units"] == "m s-1"
    for X in ("U", "L"):
        np.testing.assert_allclose(ds[f"thrust_{X}"].values, ds[f"C_T_{X}"].values * sc.force, rtol=1e-14)
        np.testing.assert_allclose(ds[f"torque_{X}"].values, ds[f"C_Q_{X}"].values * sc.moment, rtol=1e-14)
        np.testing.assert_allclose(ds[f"power_{X}"].values, 40.0 * ds[f"torque_{X}"].values, rtol=1e-14)
        assert (ds[f"thrust_{X}"].attrs["units"], ds[f"torque_{X}"].attrs["units"], ds[f"power_{X}"].attrs["units"]) == ("N", "N m", "W")
    np.testing.assert_allclose(ds["thrust"].values, ds["thrust_U"].values + ds["thrust_L"].values, rtol=1e-14)
    np.testing.assert_allclose(ds["thrust"].values, ds["C_T"].values * sc.force, rtol=1e-13)
    # torque balance: equal and opposite rotor torques, so (nearly) equal powers once the run has
    # settled on the trimmed operating point (t = 200: 1.5e-4 apart; 8 % at t = 20)
    assert ds["power_U"].values[-1] == pytest.approx(ds["power_L"].values[-1], rel=1e-3)
    # the nondimensional result is unchanged, and without [rotor] there is nothing dimensional
    for name in plain.data_vars:
        np.testing.assert_array_equal(ds[name].values, plain[name].values)
    assert not [v for v in plain.data_vars if v.endswith("_si") or v.startswith(("thrust", "torque", "power"))]
    assert "time" not in plain and ds.attrs["scale_omega_rad_per_s"] == 40.0


def test_performance_prints_and_returns_both(tmp_path):
    from typer.testing import CliRunner

    from coaxflow.cli import app

    res = CliRunner().invoke(app, ["performance", str(HARRINGTON), "--thrust", "0.002", "--json"])
    assert res.exit_code == 0, res.output
    (rec,) = json.loads(res.stdout)
    sc = RotorScale(radius=3.81, omega=40.0)
    assert rec["thrust"] == pytest.approx(0.002 * sc.force, rel=1e-12)
    assert rec["torque"] == pytest.approx(rec["C_Q"] * sc.moment, rel=1e-12)
    assert rec["power"] == pytest.approx(40.0 * rec["torque"], rel=1e-12)
    assert rec["torque_U"] == pytest.approx(rec["torque_L"], rel=1e-9)
    text = CliRunner().invoke(app, ["performance", str(HARRINGTON), "--thrust", "0.002"])
    assert text.exit_code == 0 and "thrust in N, torque in N·m, power in W" in text.stdout
    assert f"{rec['thrust']:.5g}" in text.stdout


def test_a_sweep_over_the_rotor_speed_keeps_each_case_s_time(tmp_path):
    """The dimensional time differs between cases of different Ω: it is stacked per case."""
    import coaxflow

    base = {"model": {"kind": "infinite-blade", "states": 2, "spacing": 0.5}, "trim": {"C_T": 0.01},
            "solver": {"dt": 0.05, "t_end": 2.0}, "rotor": {"radius": 5.0, "tip_speed": 200.0}}  # fmt: skip
    ds = coaxflow.sweep(base, {"rotor.tip_speed": [150.0, 200.0]}, workers=1, progress=False)
    assert ds["time"].dims == ("tip_speed", "t")
    np.testing.assert_allclose(ds["time"].sel(tip_speed=150.0).values, ds["t"].values / 30.0, rtol=1e-15)
    np.testing.assert_allclose(ds["time"].sel(tip_speed=200.0).values, ds["t"].values / 40.0, rtol=1e-15)
    np.testing.assert_allclose(ds["V_L_si"].sel(tip_speed=150.0).values, 150.0 * ds["V_L"].sel(tip_speed=150.0).values, rtol=1e-15)
