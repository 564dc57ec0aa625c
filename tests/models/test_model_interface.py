"""The model interface of every kind (models/base.py): configuration → model, load targets, state
groups, output dimensions, velocity shapes, validation — with a distinct value for every key, so a
key read into the wrong attribute shows (issue 15)."""

import math
import warnings

import numpy as np
import pytest

import coaxflow
from coaxflow.models import MODELS, build_model
from coaxflow.models.finite import FiniteBladeCoaxial, SkewedWakeWarning, mbc_modes, wind_turbine_flow
from coaxflow.models.infinite import InfiniteBladeCoaxial, Stations
from coaxflow.models.poc import Flapping, PocCoaxialRotor, PocSingleRotor

FLAP = {"flapping": True, "lock_number": 7.5, "p_squared": 1.2}
OUT = {"r": [0.3, 0.9], "psi_deg": [10.0, 100.0]}


class _Trim:
    def __init__(self, C_T=None, total_lift=None):
        self.C_T, self.total_lift = C_T, total_lift


def test_registry_has_every_kind():
    assert MODELS == {"poc-single": PocSingleRotor, "poc-coaxial": PocCoaxialRotor,
                      "infinite-blade": InfiniteBladeCoaxial, "finite-blade": FiniteBladeCoaxial}  # fmt: skip


# ---- from_config: every key lands in its own attribute ---------------------------------------------
def test_poc_models_from_config():
    c = coaxflow.parse_config({"model": {"kind": "poc-coaxial", "k": 0.8, "h": 1.3, "lambda": 2.5, "spacing": 0.7, **FLAP}})
    assert build_model(c) == PocCoaxialRotor(k=0.8, h=1.3, spacing=0.7, lam=2.5, flapping=Flapping(7.5, 1.2))
    c = coaxflow.parse_config({"model": {"kind": "poc-single", "k": 0.8, "lambda": 2.5, "spacing": 0.7}})
    assert build_model(c) == PocSingleRotor(k=0.8, lam=2.5, depth=0.7, flapping=None)
    c = coaxflow.parse_config({"model": {"kind": "poc-single", "k": 0.8, "spacing": 0.7, **FLAP}})
    assert build_model(c).flapping == Flapping(lock_number=7.5, p_squared=1.2)


def test_infinite_blade_from_config():
    c = coaxflow.parse_config({"model": {"kind": "infinite-blade", "states": 3, "sigma": 0.07, "lift_slope": 6.1,
                                         "freestream": 0.17, "spacing": 0.45, **FLAP}, "trim": {"C_T": 0.008}, "output": OUT})  # fmt: skip
    assert build_model(c) == InfiniteBladeCoaxial(states=3, sigma=0.07, lift_slope=6.1, freestream=0.17, spacing=0.45,
                                                  flapping=Flapping(7.5, 1.2), stations=Stations((0.3, 0.9), (10.0, 100.0)))  # fmt: skip


def test_finite_blade_from_config_and_wind_turbine_roles():
    T = math.pi  # Q = 4 with flapping: period 4π/Q
    c = coaxflow.parse_config({"model": {"kind": "finite-blade", "blades": 4, "harmonics": 2, "states": 3, "sigma": 0.07,
                                         "lift_slope": 6.1, "freestream": 0.17, "climb": 0.03, "advance_ratio": 0.05,
                                         "spacing": 0.45, **FLAP},
                               "trim": {"C_T": 0.008}, "output": OUT, "solver": {"dt": T / 40, "t_end": T}})  # fmt: skip
    assert build_model(c) == FiniteBladeCoaxial(blades=4, harmonics=2, states=3, sigma=0.07, lift_slope=6.1, freestream=0.17,
                                                climb=0.03, advance_ratio=0.05, spacing=0.45, flapping=Flapping(7.5, 1.2),
                                                stations=Stations((0.3, 0.9), (10.0, 100.0)), roles=("U", "L"))  # fmt: skip
    T = 2 * math.pi / 3
    w = coaxflow.parse_config({"model": {"kind": "finite-blade", "climb": 0.12}, "trim": {"mode": "wind-turbine"},
                               "solver": {"dt": T / 40, "t_end": T}})  # fmt: skip
    m = build_model(w)
    assert m.roles == ("F", "T")
    assert m.freestream == pytest.approx(0.12 - 0.04, rel=1e-14)  # v = η + ν, ν = −η/3 (eq. 6.1)


# ---- load targets --------------------------------------------------------------------------------
def test_load_targets_of_every_kind():
    assert PocSingleRotor().load_targets(_Trim()) == {"F_U": (0, 1.0)}  # default total lift 1 (§3.3)
    assert PocSingleRotor().load_targets(_Trim(total_lift=1.7)) == {"F_U": (0, 1.7)}
    assert PocCoaxialRotor().load_targets(_Trim()) == {"F_U": (0, 0.5), "F_L": (0, 0.5)}  # D.13-D.14
    assert PocCoaxialRotor().load_targets(_Trim(total_lift=1.7)) == {"F_U": (0, 0.85), "F_L": (0, 0.85)}
    goal = math.sqrt(3) / 4 * 0.008  # D.24
    assert InfiniteBladeCoaxial(states=3).load_targets(_Trim(C_T=0.008)) == {"tau_U": (0, pytest.approx(goal)), "tau_L": (0, pytest.approx(goal))}
    fb = FiniteBladeCoaxial(harmonics=2, states=2)
    i = fb.basis.labels.index("c0_1")
    assert fb.first_pressure_state == i == 0
    assert fb.load_targets(_Trim(C_T=0.008)) == {"tau_U": (i, pytest.approx(goal)), "tau_L": (i, pytest.approx(goal))}
    wt = FiniteBladeCoaxial(roles=("F", "T"))
    assert set(wt.load_targets(_Trim(C_T=0.008))) == {"tau_F", "tau_T"}


# ---- state groups, output dimensions: consistent with the assembled system --------------------------
def _labels_of(system, rows):
    return [system.state_labels[i] for i in rows]


@pytest.mark.parametrize(
    "model",
    [PocSingleRotor(flapping=Flapping(5.0, 1.08)), PocSingleRotor(), PocCoaxialRotor(flapping=Flapping(5.0, 1.08)), PocCoaxialRotor(),
     InfiniteBladeCoaxial(states=3, flapping=Flapping(5.0, 1.08)), InfiniteBladeCoaxial(states=2),
     FiniteBladeCoaxial(blades=4, harmonics=1, states=2, flapping=Flapping(5.0, 1.08)), FiniteBladeCoaxial(blades=3, harmonics=2, states=1),
     FiniteBladeCoaxial(blades=3, harmonics=1, states=1, flapping=Flapping(5.0, 1.08), roles=("F", "T"))],
    ids=["single-flap", "single", "coax-flap", "coax", "inf-flap", "inf", "fin-flap", "fin", "fin-wt"],
)
def test_state_groups_and_output_dims_match_the_system(model):
    s = model.system()
    groups = model.state_groups()
    rows = sorted(i for g in groups.values() for i in g)
    assert rows == list(range(s.n_states))  # every state in exactly one group
    for name, idx in groups.items():
        labs = _labels_of(s, idx)
        if isinstance(model, (PocSingleRotor, PocCoaxialRotor)):
            assert labs == [name]
        elif name.startswith("alpha"):
            assert labs == [f"{name}[{lab}]" for lab in model.state_labels]
        elif name.startswith(("flap_", "flaprate_")):
            prefix = "z_" if name.startswith("flap_") else "zdot_"
            assert labs == [f"{prefix}{name.split('_')[1]}[{m}]" for m in model.modes]
        else:
            assert labs == [name]
    dims = model.output_dims()
    stations = model.stations
    for name, dim in dims.items():
        assert name in s.outputs
        n_rows = len(s.output_coords[name])
        if dim == ("r", "psi"):
            assert n_rows == len(stations.r) * len(stations.psi_deg)
        elif dim == ("state",):
            assert s.output_coords[name] == model.state_labels
        elif dim == ("blade",):
            assert n_rows == model.blades
        else:
            pytest.fail(f"{name}: unknown dimensions {dim}")  # a misspelt dimension would pass the checks above
    if isinstance(model, (PocSingleRotor, PocCoaxialRotor)):
        assert dims == {} and stations is None and all(len(c) == 1 for c in s.output_coords.values())
    else:
        U, L = model.roles
        assert {f"V_{U}", f"V_{L}", f"V_{U}{L}", f"V_{L}{U}", f"V_{U}{U}", f"V_{L}{L}", f"tau_{U}", f"tau_{L}"} <= set(dims)
    if isinstance(model, FiniteBladeCoaxial):
        coords = model.state_group_coords()
        if model.flapping:
            U, L = model.roles
            assert coords == {f"{g}_{X}": ("mode", model.modes) for g in ("flap", "flaprate") for X in (U, L)}
            assert {f"b_{U}", f"bdot_{L}"} <= set(dims) and dims[f"b_{U}"] == ("blade",)
        else:
            assert coords == {}


def test_multiblade_modes():
    assert mbc_modes(1) == ("0",)
    assert mbc_modes(2) == ("0", "d")
    assert mbc_modes(3) == ("0", "1c", "1s")
    assert mbc_modes(4) == ("0", "1c", "1s", "d")
    assert mbc_modes(5) == ("0", "1c", "1s", "2c", "2s")
    assert mbc_modes(6) == ("0", "1c", "1s", "2c", "2s", "d")
    for Q in range(1, 9):
        assert len(mbc_modes(Q)) == Q  # an exact change of variables: as many coordinates as blades


def test_finite_blade_dynamics_period():
    assert FiniteBladeCoaxial(blades=3).dynamics_harmonic == 3
    assert FiniteBladeCoaxial(blades=4).dynamics_harmonic == 4
    assert FiniteBladeCoaxial(blades=4, flapping=Flapping(5.0, 1.08)).dynamics_harmonic == 2  # the differential mode
    assert FiniteBladeCoaxial(blades=3, flapping=Flapping(5.0, 1.08)).dynamics_harmonic == 3
    assert FiniteBladeCoaxial(blades=5).blade_period == pytest.approx(2 * math.pi / 5)


# ---- velocity shapes at arbitrary stations = the outputs at the configured ones ---------------------
@pytest.mark.parametrize("model", [InfiniteBladeCoaxial(states=3, spacing=0.45, stations=Stations((0.25, 0.65, 0.95), (0.0,))),
                                   FiniteBladeCoaxial(blades=3, harmonics=2, states=2, spacing=0.45, stations=Stations((0.25, 0.65, 0.95), (35.0,)))],
                         ids=["infinite", "finite"])  # fmt: skip
def test_velocity_maps_reproduce_the_station_outputs(model):
    s = model.system()
    S = model.basis.size
    psi = model.stations.psi_deg[0]
    maps = model.velocity_maps(np.array(model.stations.r), psi)
    c = maps.components
    U, L = model.roles
    on, on_adj, off, off_adj = c[f"V_{U}{U}"][f"alpha_{U}"], c[f"V_{L}{U}"][f"delta_{U}"], c[f"V_{U}{L}"][f"alpha_{L}"], -c[f"V_{L}{U}"][f"delta_{U}_terminal"]
    assert on.shape == (3, S)
    assert maps.names == (f"V_{U}{U}", f"V_{U}{L}", f"V_{L}{U}", f"V_{L}{L}", f"V_{U}", f"V_{L}")
    o = s.outputs
    np.testing.assert_allclose(o[f"V_{U}{U}"].C[:, :S], on, atol=1e-15)
    np.testing.assert_allclose(o[f"V_{L}{L}"].C[:, S : 2 * S], on, atol=1e-15)
    np.testing.assert_allclose(o[f"V_{U}{L}"].C[:, S : 2 * S], off, atol=1e-15)
    np.testing.assert_allclose(o[f"V_{L}{U}"].C_delay[:, :S], on, atol=1e-15)
    np.testing.assert_allclose(o[f"V_{L}{U}"].E_costate, on_adj, atol=1e-15)
    np.testing.assert_allclose(o[f"V_{L}{U}"].E_terminal, -off_adj, atol=1e-15)
    if model.basis.max_harmonic > 0:  # ψ matters: a different azimuth gives other shapes
        other = model.velocity_maps(np.array(model.stations.r), psi + 40.0).components[f"V_{U}{U}"][f"alpha_{U}"]
        assert np.abs(other - on).max() > 1e-2


def test_stations_grid_runs_r_slowest():
    r, psi = Stations((0.2, 0.5), (0.0, 90.0, 180.0)).points()
    np.testing.assert_allclose(r, [0.2, 0.2, 0.2, 0.5, 0.5, 0.5])
    np.testing.assert_allclose(psi, np.deg2rad([0.0, 90.0, 180.0] * 2))
    assert Stations((0.2, 0.5), (0.0, 90.0, 180.0)).shape == (2, 3)
    s = InfiniteBladeCoaxial(states=1, stations=Stations((0.2, 0.5), (0.0, 90.0, 180.0))).system()
    assert s.output_coords["V_U"] == tuple(f"r={ri:g},psi={p:g}" for ri in (0.2, 0.5) for p in (0.0, 90.0, 180.0))


# ---- validation ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kw, field",
    [({"states": 0}, "states"), ({"states": 2.5}, "states"), ({"sigma": 0.0}, "sigma"), ({"lift_slope": -1.0}, "lift_slope"),
     ({"freestream": 0.0}, "freestream"), ({"spacing": 0.0}, "spacing"), ({"spacing": math.inf}, "spacing"), ({"sigma": math.nan}, "sigma")],
)  # fmt: skip
def test_infinite_blade_rejects_bad_parameters(kw, field):
    with pytest.raises(ValueError, match=field):
        InfiniteBladeCoaxial(**kw)


def test_infinite_blade_accepts_small_positive_parameters():
    InfiniteBladeCoaxial(states=1, sigma=1e-9, lift_slope=1e-9, freestream=1e-9, spacing=1e-9)


@pytest.mark.parametrize(
    "kw, field",
    [({"blades": 0}, "blades"), ({"blades": 2.5}, "blades"), ({"harmonics": -1}, "harmonics"), ({"states": 0}, "states"),
     ({"sigma": 0.0}, "sigma"), ({"lift_slope": 0.0}, "lift_slope"), ({"freestream": -0.1}, "freestream"), ({"spacing": 0.0}, "spacing"),
     ({"climb": math.nan}, "climb"), ({"advance_ratio": math.inf}, "advance_ratio"), ({"advance_ratio": -0.01}, "advance_ratio")],
)  # fmt: skip
def test_finite_blade_rejects_bad_parameters(kw, field):
    with pytest.raises(ValueError, match=field):
        FiniteBladeCoaxial(**kw)


def test_finite_blade_accepts_its_smallest_parameters():
    FiniteBladeCoaxial(blades=1, harmonics=0, states=1, sigma=1e-9, lift_slope=1e-9, freestream=1e-9, spacing=1e-9, climb=-0.5)


# ---- wind turbines (eqs. 6.1-6.3) ------------------------------------------------------------------
def test_wind_turbine_operating_point_is_eqs_6_1_to_6_3():
    eta, sigma, a = 0.12, 0.08, 6.2
    m = FiniteBladeCoaxial(climb=eta, sigma=sigma, lift_slope=a)
    nu = -eta / 3
    C_T = 2 * nu * (eta + nu)
    op = m.wind_turbine_operating_point()
    assert op["nu"] == pytest.approx(-0.04, rel=1e-14)
    assert op["C_T"] == pytest.approx(2 * (-0.04) * 0.08, rel=1e-14) == pytest.approx(C_T)
    assert op["theta"] == pytest.approx(6 * C_T / (sigma * a) + 1.5 * (eta + nu), rel=1e-14)
    assert m.wind_turbine_pitch() == (op["theta"], op["theta"])
    assert wind_turbine_flow(eta) == pytest.approx(eta + nu, rel=1e-14)


def test_edgewise_flow_warns_only_without_the_wake_skew():
    with pytest.warns(SkewedWakeWarning, match=r"advance_ratio = 0\.2"):
        FiniteBladeCoaxial(harmonics=0, states=1, advance_ratio=0.2, skew="off").system()
    with warnings.catch_warnings():
        warnings.simplefilter("error", SkewedWakeWarning)
        FiniteBladeCoaxial(harmonics=0, states=1, advance_ratio=0.0).system()
        FiniteBladeCoaxial(harmonics=0, states=1, advance_ratio=0.2).system()  # skew = "auto": the skewed wake


def test_finite_blade_flow_and_wind_turbine_checks():
    T = 2 * math.pi / 3
    solver = {"dt": T / 40, "t_end": T}
    base = {"kind": "finite-blade", "climb": 0.12}
    wt = coaxflow.parse_config({"model": base, "trim": {"mode": "wind-turbine"}, "solver": solver})
    assert wt.model.flow("wind-turbine") == pytest.approx(0.08, rel=1e-14)
    assert wt.model.flow("load-sharing") == 0.1  # the helicopter default
    assert wt.model.delay_for("wind-turbine") == pytest.approx(1.0 / 0.08, rel=1e-14)
    given = coaxflow.parse_config({"model": {**base, "freestream": 0.2}, "trim": {"mode": "wind-turbine"}, "solver": solver})
    assert given.model.flow("wind-turbine") == 0.2 and given.model.flow("pitch") == 0.2
    m = build_model(wt)
    op = m.wind_turbine_operating_point()
    assert m.trim_summary(wt) == {"C_T": op["C_T"], "nu": op["nu"]}
    hel = coaxflow.parse_config({"model": base, "trim": {"C_T": 0.005}, "solver": solver})
    assert build_model(hel).trim_summary(hel) == {}
    for climb in (0.0, -0.1):
        with pytest.raises(coaxflow.ConfigError, match=r"model\.climb"):
            coaxflow.parse_config({"model": {**base, "climb": climb}, "trim": {"mode": "wind-turbine"}, "solver": solver})
