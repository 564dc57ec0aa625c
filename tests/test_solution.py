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
            coaxflow.run(cfg)


def test_fast_handles_the_same_stiff_case():
    cfg = coaxflow.parse_config({
        "model": {"kind": "infinite-blade", "states": 20, "spacing": 1.0},
        "trim": {"C_T": 0.01},
        "solver": {"method": "fast", "dt": 0.05, "t_end": 20.0},
    })
    with pytest.warns(UserWarning):
        ds = coaxflow.run(cfg)
    assert float(np.abs(ds.V_L).max()) < 0.5


def test_closed_form_profiles_match_the_march():
    base = {"model": {"kind": "poc-single", "spacing": 2.0}, "trim": {"mode": "pitch", "theta_U": 1.0},
            "output": {"profile_times": [4.0, 8.0]}}
    cf = coaxflow.run(coaxflow.parse_config({**base, "solver": {"method": "closed-form", "dt": 0.05, "t_end": 8.0}}))
    mr = coaxflow.run(coaxflow.parse_config({**base, "solver": {"method": "march", "dt": 0.05, "t_end": 8.0}}))
    assert np.max(np.abs(cf.delta_profile.values - mr.delta_profile.values)) < 1e-5  # RK4 at dt = 0.05: 2.4e-6
    assert float(cf.delta_profile.sel(profile_time=8.0).isel(lag=-1, state=0)) == pytest.approx(2.0 / 3.0, abs=1e-12)
