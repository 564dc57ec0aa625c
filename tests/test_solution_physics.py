"""The result layer's physics and bookkeeping (solution.py), against independent references (issue 15).

* ``state_derivatives`` (used for results of ``fast``, which stores no ẋ) against the march's own
  stage derivatives at the nodes, constant and periodic systems, in several chunks;
* co-state profiles of a ``fast`` run against the window value the run used;
* ``velocity_profile`` at radii and azimuths off the output grid against the shape functions
  written out by hand for one state per harmonic (tests/oracles.py);
* ``to_dataset``: every signal in its place (stations r × ψ, states, modes, blades, rotors), the
  pitch attributes per role, and labels that name the rotors they concern.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

import coaxflow
from coaxflow.inputs import Step, WithFixed
from coaxflow.models import ROLE_NAMES, build_model
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.infinite import InfiniteBladeCoaxial, Stations
from coaxflow.models.poc import Flapping, PocCoaxialRotor
from coaxflow.solution import costate_profile, state_derivatives, to_dataset, velocity_profile
from coaxflow.solvers import solve
from tests.oracles import off_shape1, off_shape21, pbar1, pbar21

FLAP = Flapping(lock_number=6.2, p_squared=1.15)


def _inputs(system, pitch):
    return WithFixed(Step(tuple(pitch)), tuple(system.fixed_values)) if system.fixed_inputs else Step(tuple(pitch))


@pytest.mark.parametrize(
    "model, pitch, dt",
    [(PocCoaxialRotor(k=0.8, h=1.3, spacing=0.5, flapping=FLAP), (1.0, 1.4), 0.05),
     (InfiniteBladeCoaxial(states=3, spacing=0.4, freestream=0.13, flapping=FLAP), (0.2, 0.25), 0.05),
     (FiniteBladeCoaxial(blades=3, harmonics=2, states=1, spacing=0.4, freestream=0.13, climb=0.03, flapping=FLAP), (0.2, 0.25), 0.05)],
    ids=["poc", "infinite", "finite-periodic"],
)  # fmt: skip
def test_state_derivatives_are_the_state_equation_at_the_nodes(model, pitch, dt):
    s = model.system()
    tr = solve(s, inputs=_inputs(s, pitch), terminal=np.full(s.n_costates, 0.01), method="march", dt=dt, t_end=4.0)
    bare = dataclasses.replace(tr, xdot=None)  # what a fast result looks like
    for chunk in (7, 2048):
        sd = state_derivatives(s, bare, chunk=chunk)
        np.testing.assert_allclose(sd, tr.xdot, rtol=0, atol=1e-12 * np.abs(tr.xdot).max())
    assert state_derivatives(s, tr) is tr.xdot  # given derivatives are used as they are


def test_costate_profile_of_a_fast_run_ends_at_the_window_value_it_used():
    m = InfiniteBladeCoaxial(states=3, spacing=0.4, freestream=0.13, flapping=FLAP)
    s = m.system()
    dT = np.array([0.02, -0.01, 0.005])
    inputs = Step((0.2, 0.25))
    fast = solve(s, inputs=inputs, terminal=dT, method="fast", dt=0.05, t_end=6.0)
    assert fast.xdot is None
    lag, prof = costate_profile(s, fast, inputs, 6.0, span=s.delay)
    assert lag[0] == 0.0 and lag[-1] == pytest.approx(s.delay, rel=1e-12)
    np.testing.assert_allclose(prof[0], dT, rtol=1e-14)  # the terminal value at lag 0
    # at lag d̄ the re-marched profile is the co-state the run used (RK4 at dt = 0.05: measured 1.3e-8 relative)
    np.testing.assert_allclose(prof[-1], fast.costate[-1], rtol=0, atol=2e-8 * np.abs(fast.costate[-1]).max())
    march = solve(s, inputs=inputs, terminal=dT, method="march", dt=0.05, t_end=6.0)
    lag_m, prof_m = costate_profile(s, march, inputs, 6.0, span=s.delay)
    np.testing.assert_array_equal(lag, lag_m)
    np.testing.assert_allclose(prof, prof_m, rtol=0, atol=6.2e-8 * np.abs(prof_m).max())  # measured 4.1e-8
    # the default span is the whole history (at least d̄), and the march nodes are the run's step
    lag_all, _ = costate_profile(s, fast, inputs, 6.0)
    assert lag_all[-1] == pytest.approx(6.0) and np.diff(lag_all).max() <= 0.05 + 1e-12


# ---- velocity profiles off the output grid ----------------------------------------------------------
def _dataset(model, pitch, *, method="march", dt=0.05, t_end=3.0, config=None, profiles=None):
    s = model.system()
    tr = solve(s, inputs=_inputs(s, pitch), terminal=np.full(s.n_costates, 0.01), method=method, dt=dt, t_end=t_end)
    return s, tr, to_dataset(model=model, system=s, traj=tr, pitch=np.asarray(pitch), config=config, profiles=profiles)


def _config(model_table, **extra):
    return coaxflow.parse_config({"model": model_table, "trim": {"mode": "pitch", "theta_U": 0.2, "theta_L": 0.25}, **extra})


def test_velocity_profile_of_one_state_is_eqs_4_12_to_4_17():
    cfg = _config({"kind": "infinite-blade", "states": 1, "spacing": 0.4, "freestream": 0.13}, output={"r": [0.6]})
    model = build_model(cfg)
    _, _, ds = _dataset(model, (0.2, 0.25), config=cfg)
    r = np.array([0.0, 0.35, 0.97])
    prof = velocity_profile(ds, r)
    on = np.array([pbar1(math.sqrt(1 - x * x)) for x in r])
    off = np.array([off_shape1(x, 0.4) for x in r])
    aU, aL, aUd = (ds[n].values[:, 0] for n in ("alpha_U", "alpha_L", "alpha_U_delayed"))
    c, T = ds.delta_U.values[:, 0], ds.delta_U_terminal.values[0]
    expect = {"V_UU": np.outer(aU, on), "V_LL": np.outer(aL, on), "V_UL": np.outer(aL, off),
              "V_LU": np.outer(aUd, on) + np.outer(c, on) - T * off[None, :]}  # fmt: skip
    expect["V_U"], expect["V_L"] = expect["V_UU"] + expect["V_UL"], expect["V_LL"] + expect["V_LU"]
    for name, val in expect.items():
        np.testing.assert_allclose(prof[name].values, val, rtol=1e-12, atol=1e-16, err_msg=name)
    assert prof.V_U.dims == ("t", "r")
    np.testing.assert_array_equal(prof.t.values, ds.t.values)
    np.testing.assert_array_equal(prof.r.values, r)
    ends = velocity_profile(ds, [0, 1])  # integer radii: the same float stations as 0.0 and 1.0
    assert ends.r.dtype == np.float64 and list(ends.r.values) == [0.0, 1.0]
    for bad in ([-0.1], [1.01]):
        with pytest.raises(ValueError, match=r"^r: radial stations must be in \[0, 1\]$"):
            velocity_profile(ds, bad)


def test_velocity_profile_of_the_first_harmonic_carries_cos_sin_and_the_adjoint_azimuth():
    cfg = _config({"kind": "finite-blade", "blades": 3, "harmonics": 1, "states": 1, "spacing": 0.4, "freestream": 0.13,
                   "climb": 0.03}, output={"r": [0.6], "psi_deg": [0.0]}, solver={"dt": 2 * math.pi / 3 / 40, "t_end": 2 * math.pi / 3})  # fmt: skip
    model = build_model(cfg)
    _, _, ds = _dataset(model, (0.2, 0.25), config=cfg, dt=2 * math.pi / 3 / 40, t_end=2 * math.pi / 3)
    r, psi = np.array([0.25, 0.8]), 50.0
    p = math.radians(psi)

    def shapes(x, sign=1.0, p=p):
        nu = math.sqrt(1 - x * x)
        on = np.array([pbar1(nu), sign * pbar21(nu) * math.cos(p), sign * pbar21(nu) * math.sin(p)])
        off = np.array([off_shape1(x, 0.4), sign * off_shape21(x, 0.4) * math.cos(p), sign * off_shape21(x, 0.4) * math.sin(p)])
        return on, off

    prof = velocity_profile(ds, r, psi_deg=psi)
    aU, aL, aUd, c = (ds[n].values for n in ("alpha_U", "alpha_L", "alpha_U_delayed", "delta_U"))
    T = ds.delta_U_terminal.values
    for j, x in enumerate(r):
        on, off = shapes(x)
        on_a, off_a = shapes(x, -1.0)  # ψ* = ψ + π: (−1)^m
        np.testing.assert_allclose(prof.V_UU.values[:, j], aU @ on, rtol=1e-12, atol=1e-16)
        np.testing.assert_allclose(prof.V_UL.values[:, j], aL @ off, rtol=1e-12, atol=1e-16)
        np.testing.assert_allclose(prof.V_LU.values[:, j], aUd @ on + c @ on_a - off_a @ T, rtol=1e-12, atol=1e-16)
    assert prof.attrs["psi_deg"] == psi
    at_zero = velocity_profile(ds, r)  # the default azimuth is ψ = 0: cos = 1, sin = 0
    assert at_zero.attrs["psi_deg"] == 0.0
    for j, x in enumerate(r):
        np.testing.assert_allclose(at_zero.V_UU.values[:, j], aU @ shapes(x, p=0.0)[0], rtol=1e-12, atol=1e-16)


def test_velocity_profile_needs_a_multi_state_result():
    cfg = coaxflow.parse_config({"model": {"kind": "poc-coaxial"}})
    _, _, ds = _dataset(build_model(cfg), (1.0, 1.4), config=cfg)
    with pytest.raises(ValueError, match=r"^velocity fields over \(r, psi\) need a multi-state model, not kind = 'poc-coaxial'$"):
        velocity_profile(ds, [0.5])


# ---- to_dataset: every signal in its place ------------------------------------------------------------
def test_dataset_places_every_signal_of_a_finite_blade_run():
    T = math.pi  # Q = 4 with flapping: 4π/Q
    stations = {"r": [0.3, 0.85], "psi_deg": [20.0, 130.0, 250.0]}
    cfg = _config({"kind": "finite-blade", "blades": 4, "harmonics": 1, "states": 1, "spacing": 0.4, "freestream": 0.13,
                   "climb": 0.03, "flapping": True, "lock_number": 6.2, "p_squared": 1.15},
                  output=stations, solver={"dt": T / 40, "t_end": T})  # fmt: skip
    model = build_model(cfg)
    lag = np.linspace(0.0, 1.0, 5)
    profiles = {2.0: (lag, np.full((5, 3), 0.1)), 1.0: (lag, np.full((5, 3), 0.2))}
    s, tr, ds = _dataset(model, (0.2, 0.25), config=cfg, dt=T / 40, t_end=T, profiles=profiles)
    groups = model.state_groups()
    np.testing.assert_array_equal(ds.alpha_U.values, tr.x[:, groups["alpha_U"]])
    np.testing.assert_array_equal(ds.alpha_L.values, tr.x[:, groups["alpha_L"]])
    np.testing.assert_array_equal(ds.alpha_U_delayed.values, tr.x_delay[:, groups["alpha_U"]])
    np.testing.assert_array_equal(ds.flap_L.values, tr.x[:, groups["flap_L"]])
    np.testing.assert_array_equal(ds.flaprate_U.values, tr.x[:, groups["flaprate_U"]])
    assert ds.flap_U.dims == ("t", "mode") and list(ds.mode.values) == ["0", "1c", "1s", "d"]
    np.testing.assert_array_equal(ds.delta_U.values, tr.costate)
    np.testing.assert_array_equal(ds.delta_U_terminal.values, tr.terminal)
    assert ds.delta_U_terminal.dims == ("state",) and list(ds.state.values) == ["c0_1", "c1_2", "s1_2"]
    rows = {lab: i for i, lab in enumerate(s.output_coords["V_L"])}
    V_L = tr.output(s, "V_L")
    for r in stations["r"]:
        for p in stations["psi_deg"]:
            np.testing.assert_array_equal(ds.V_L.sel(r=r, psi=p).values, V_L[:, rows[f"r={r:g},psi={p:g}"]])
    assert ds.V_LU.dims == ("t", "r", "psi") and list(ds.psi.values) == stations["psi_deg"]
    np.testing.assert_array_equal(ds.b_L.values, tr.output(s, "b_L"))
    assert ds.b_L.dims == ("t", "blade") and list(ds.blade.values) == ["1", "2", "3", "4"]
    np.testing.assert_array_equal(ds.tau_U.values, tr.output(s, "tau_U"))
    assert ds.tau_U.dims == ("t", "state")
    np.testing.assert_array_equal(ds.pitch.values, tr.u[:, :2])
    assert list(ds.rotor.values) == ["U", "L"] and ds.pitch.dims == ("t", "rotor")
    assert (ds.attrs["theta_U"], ds.attrs["theta_L"]) == (0.2, 0.25) and "theta_F" not in ds.attrs
    assert ds.attrs["delay"] == s.delay and ds.attrs["method"] == "march" and ds.attrs["roles"] == "UL"
    assert ds.attrs["kind"] == "finite-blade" and ds.attrs["terminal"] == cfg.solver.terminal
    assert ds.attrs["model.blades"] == 4 and ds.attrs["model.spacing"] == 0.4
    # profiles sorted by time, on the lag coordinate
    assert list(ds.profile_time.values) == [1.0, 2.0] and ds.delta_profile.dims == ("profile_time", "lag", "state")
    np.testing.assert_array_equal(ds.delta_profile.values[0], np.full((5, 3), 0.2))
    np.testing.assert_array_equal(ds.lag.values, lag)


def test_dataset_stations_given_as_integers_are_float_coordinates():
    cfg = _config({"kind": "infinite-blade", "states": 1, "spacing": 0.4})
    model = dataclasses.replace(build_model(cfg), stations=Stations(r=(0, 1), psi_deg=(0, 90)))  # a model built in Python
    _, _, ds = _dataset(model, (0.2, 0.25), config=cfg, t_end=0.5)
    for name, values in (("r", [0.0, 1.0]), ("psi", [0.0, 90.0])):
        assert ds[name].dtype == np.float64 and list(ds[name].values) == values, name


def test_wind_turbine_results_name_the_turbines():
    T = 2 * math.pi / 3
    cfg = coaxflow.parse_config({"model": {"kind": "finite-blade", "harmonics": 1, "states": 1, "climb": 0.12, "spacing": 2.0},
                                 "trim": {"mode": "wind-turbine"}, "solver": {"dt": T / 40, "t_end": T}})  # fmt: skip
    model = build_model(cfg)
    th = model.wind_turbine_pitch()
    s, tr, ds = _dataset(model, th, config=cfg, dt=T / 40, t_end=T)
    assert {"alpha_F", "alpha_T", "delta_F", "alpha_F_delayed", "V_TF", "V_FT", "tau_T"} <= set(ds.data_vars)
    assert (ds.attrs["theta_F"], ds.attrs["theta_T"]) == th == (ds.attrs["theta_U"], ds.attrs["theta_L"])
    assert list(ds.rotor.values) == ["F", "T"] and ds.attrs["roles"] == "FT"


def test_labels_name_the_rotors_they_concern():
    cfg = _config({"kind": "infinite-blade", "states": 2, "spacing": 0.4, "flapping": True, "lock_number": 6.2, "p_squared": 1.15})
    _, _, ds = _dataset(build_model(cfg), (0.2, 0.25), config=cfg)
    up, low = ROLE_NAMES["U"], ROLE_NAMES["L"]
    for name in ("alpha_U", "alpha_U_delayed", "V_U", "V_UU", "tau_U", "b_U", "bdot_U"):
        assert up in ds[name].attrs["long_name"] and low not in ds[name].attrs["long_name"], name
    for name in ("alpha_L", "V_L", "V_LL", "tau_L", "b_L"):
        assert low in ds[name].attrs["long_name"] and up not in ds[name].attrs["long_name"], name
    for name in ("V_UL", "V_LU", "delta_U"):  # one disk, the other rotor's field (or the rotor that feels it)
        assert up in ds[name].attrs["long_name"] and low in ds[name].attrs["long_name"], name
    names = [ds[v].attrs["long_name"] for v in ds.data_vars]
    assert len(set(names)) == len(names)  # no two variables share a description
    for name in ("b_U", "b_L"):
        assert ds[name].attrs["units"] == "rad"
    for name in ("alpha_U", "tau_L", "delta_U"):
        assert ds[name].attrs["units"] == "1"


# ---- the metadata schema of docs/results.md, written out from the docs --------------------------------
_ROLES = {"U": "upper rotor", "L": "lower rotor", "F": "front turbine", "T": "trailing turbine"}
_KINDS = {"poc-single": "single rotor, one inflow state (proof of concept)",
          "poc-coaxial": "coaxial rotor, one inflow state per rotor (proof of concept)",
          "infinite-blade": "coaxial rotor, axisymmetric inflow states, infinite blades",
          "finite-blade": "coaxial rotor or tandem turbines with finite blades"}  # fmt: skip
_SUMMARY = ("Coupled finite-state inflow (and blade flapping) of two rotors on one axis, the flow below the upper rotor "
            "from its adjoint co-states over the convection delay; nondimensional (lengths per R, velocities per ΩR, "
            "time Ωt).")  # fmt: skip
_KEYWORDS = "rotor inflow, coaxial rotor, finite-state inflow, adjoint theorem, time delay, blade flapping"
_COORD_SCHEMA = {"t": "rad", "profile_time": "rad", "lag": "rad", "r": "1", "psi": "degree",
                 "state": None, "rotor": None, "blade": None, "mode": None}  # fmt: skip


def _schema_long_names(roles, poc):
    """The long_name table of docs/results.md for a model with these role letters."""
    R = {r: _ROLES[r] for r in roles}
    up, low = roles[0], (roles[1] if len(roles) > 1 else None)
    names = {f"alpha_{up}_delayed": f"{R[up]} inflow states delayed by the convection time, α(t − d̄)",
             f"delta_{up}": f"{R[up]} co-states δ(t − d̄ | t) felt by the {R[low] if low else 'flow below'}",
             f"delta_{up}_terminal": f"{R[up]} co-state terminal value δ(t | t)",
             "delta_profile": f"co-state profile δ_{up}(t − lag | t) at each profile time",
             "V_below": "velocity at depth d below the rotor by the adjoint theorem, V/ΩR",
             "pitch": "collective pitch input θ(t) of each rotor" + (" (scaled model units)" if poc else "")}  # fmt: skip
    if not poc:  # torque, power and figure of merit of the rotors (issue 23)
        names |= {"C_T": "total thrust coefficient of the rotors ΣC_T, per one disk area",
                  "C_Q": "total torque coefficient of the rotors ΣC_Q = C_P, per one disk area",
                  "FM": "figure of merit of the rotors ΣC_T^1.5/(√2 ΣC_Q), one disk area (NaN where undefined)"}  # fmt: skip
    per_rotor = {"alpha": "{} inflow states α", "tau": "{} pressure coefficients (loads) τ, per ρΩ²R²",
                 "C_T": "{} thrust coefficient C_T", "F": "{} lift F (scaled model units)", "b": "{} blade flapping angle b",
                 "bdot": "{} blade flapping rate db/d(Ωt)", "flap": "{} flapping angles in multiblade coordinates",
                 "flaprate": "{} flapping rates in multiblade coordinates, d/d(Ωt)",
                 "C_Q": "{} torque coefficient C_Q = C_P (induced + profile), per one disk area",
                 "C_Qi": "{} induced torque coefficient C_Qi (lift × inflow angle), per one disk area",
                 "C_Q0": "{} profile torque coefficient C_Q0 (section drag), per one disk area",
                 "FM": "{} figure of merit C_T^1.5/(√2 C_Q) (NaN where C_T ≤ 0 or C_Q ≤ 0)"}  # fmt: skip
    for r in roles:
        names[f"V_{r}"] = f"induced velocity on the {R[r]} disk, V/ΩR"
        names.update({f"V_{r}{s}": f"velocity on the {R[r]} disk due to the {R[s]}, V/ΩR" for s in roles})
        names.update({f"{q}_{r}": text.format(R[r]) for q, text in per_rotor.items()})
    return names


def _schema_units(name, poc):
    """The units table of docs/results.md: angles in rad (flapping, multi-state pitch), the rest nondimensional."""
    if name == "pitch":
        return "1" if poc else "rad"
    return "rad" if name.split("_")[0] in ("b", "flap") else "1"


def _schema_cases():
    T = math.pi  # finite blades, Q = 4 with flapping: one dynamics period 4π/Q
    flap = {"flapping": True, "lock_number": 6.2, "p_squared": 1.15}
    lag = np.linspace(0.0, 0.5, 3)
    yield {"model": {"kind": "poc-single", "spacing": 2.0}, "trim": {"mode": "pitch", "theta_U": 1.0},
           "solver": {"method": "march", "dt": 0.25, "t_end": 1.0}}, (1.0,), {1.0: (lag, np.zeros((3, 1)))}  # fmt: skip
    yield {"model": {"kind": "poc-coaxial", "spacing": 0.7, **flap}, "trim": {"mode": "pitch", "theta_U": 1.0, "theta_L": 1.2},
           "solver": {"method": "march", "dt": 0.25, "t_end": 1.0}}, (1.0, 1.2), None  # fmt: skip
    yield {"model": {"kind": "infinite-blade", "states": 2, "spacing": 0.4, **flap}, "trim": {"mode": "pitch", "theta_U": 0.2,
           "theta_L": 0.25}, "solver": {"method": "march", "dt": 0.25, "t_end": 1.0}, "output": {"r": [0.3, 0.9]}}, (0.2, 0.25), {0.5: (lag, np.zeros((3, 2)))}  # fmt: skip
    yield {"model": {"kind": "finite-blade", "blades": 4, "harmonics": 1, "states": 1, "spacing": 0.45, "climb": 0.03, **flap},
           "trim": {"mode": "pitch", "theta_U": 0.2, "theta_L": 0.25}, "solver": {"method": "march", "dt": T / 8, "t_end": T},
           "output": {"r": [0.5], "psi_deg": [0.0, 90.0]}}, (0.2, 0.25), None  # fmt: skip
    yield {"model": {"kind": "finite-blade", "harmonics": 1, "states": 1, "climb": 0.12, "spacing": 2.0}, "trim": {"mode": "wind-turbine"},
           "solver": {"method": "march", "dt": 2 * T / 3 / 8, "t_end": 2 * T / 3}}, None, None  # fmt: skip
    yield {"model": {"kind": "infinite-blade", "states": 2, "spacing": 0.4, "rotors": 1, "taper": 2.0, "tip_loss": 0.97},
           "trim": {"mode": "pitch", "theta_U": 0.2}, "solver": {"method": "march", "dt": 0.25, "t_end": 1.0}}, (0.2,), None  # fmt: skip


def _schema_dims(name, multi_state, finite):
    """The dims column of docs/results.md."""
    base = name.split("_")[0]
    if name == "delta_profile":
        return ("profile_time", "lag", "state")
    if name.endswith("_terminal"):
        return ("state",)
    if base in ("alpha", "delta", "tau"):
        return ("t", "state")
    if name == "pitch":
        return ("t", "rotor")
    if base in ("flap", "flaprate"):
        return ("t", "mode")
    if base == "V":  # V_below too: over the stations for an isolated multi-state rotor
        return ("t", "r", "psi") if multi_state else ("t",)
    if base in ("b", "bdot"):
        return ("t", "blade") if finite else ("t",)
    return ("t",)  # F_*, C_T_*, C_Q*, FM*


def test_every_variable_coordinate_and_global_attribute_follows_the_documented_schema():
    from coaxflow._version import __version__
    from coaxflow.solution import REFERENCE, result_config

    seen = set()
    for table, pitch, profiles in _schema_cases():
        cfg = coaxflow.parse_config(table)
        model = build_model(cfg)
        pitch = model.wind_turbine_pitch() if pitch is None else pitch
        kind, poc = cfg.model.kind, cfg.model.kind.startswith("poc")
        _, tr, ds = _dataset(model, pitch, config=cfg, dt=cfg.solver.dt, t_end=cfg.solver.t_end, profiles=profiles)
        roles = ds.attrs["roles"]
        long_names, where = _schema_long_names(roles, poc), f"{kind} ({roles})"
        seen |= set(ds.data_vars)
        assert (f"alpha_{roles[0]}_delayed" in ds) == (len(roles) > 1), where  # coaxial only
        for name in ds.data_vars:
            assert ds[name].attrs == {"long_name": long_names[name], "units": _schema_units(name, poc)}, (where, name)
            assert ds[name].dims == _schema_dims(name, not poc, kind == "finite-blade"), (where, name)
        for name in ds.coords:
            assert ds[name].attrs.get("long_name"), (where, name)
            assert ds[name].attrs.get("units") == _COORD_SCHEMA[name], (where, name)
        np.testing.assert_array_equal(ds.t.values, tr.t)
        assert list(ds.state.values) == list(model.state_labels) and list(ds.rotor.values) == list(roles)
        if not poc:
            assert list(ds.r.values) == list(cfg.output.r) and list(ds.psi.values) == list(cfg.output.psi_deg)
        assert result_config(ds) == cfg  # config_json reads back as the validated config
        # ... and names every input as its table.key attribute does (the TOML names: λ is "lambda"); None: no attribute
        stored = json.loads(ds.attrs["config_json"])
        assert {f"{tab}.{key}" for tab, keys in stored.items() for key, v in keys.items() if v is not None} == {
            k for k in ds.attrs if "." in k}, where
        for name in ds.coords:  # each coordinate on its own dimension
            assert ds[name].dims == (name,), (where, name)
        assert ds.attrs["kind"] == kind and ds.attrs["roles"] == roles and ds.attrs["delay"] == model.system().delay
        d = cfg.model.spacing
        assert ds.attrs["title"] == f"coaxflow run: {_KINDS[kind]}, spacing d = {d:g}, {cfg.trim.mode} trim", where
        assert ds.attrs["history"] == f"coaxflow {__version__}: run of kind {kind}, method march, t = 0 to {tr.t[-1]:g}"
        assert (ds.attrs["summary"], ds.attrs["keywords"], ds.attrs["references"]) == (_SUMMARY, _KEYWORDS, REFERENCE)
        assert ds.attrs["Conventions"] == "CF-1.10, ACDD-1.3"
        assert ds.attrs["source"] == f"coaxflow {__version__}" and ds.attrs["product_version"] == __version__
        np.testing.assert_array_equal(ds.attrs["output.r"], cfg.output.r)  # lists as float arrays
        assert ds.attrs["output.r"].dtype == np.float64
    # every row of the long_name table was met (with both role pairs)
    assert {"V_below", "delta_profile", "F_L", "bdot_L", "flap_U", "flaprate_L", "C_T_L", "tau_T", "V_TF", "delta_F",
            "C_Q_L", "C_Qi_T", "C_Q0_U", "FM_F", "C_T", "C_Q", "FM"} <= seen
