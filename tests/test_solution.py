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
    ds = coaxflow.run(_cfg())
    assert ds.delta_profile.dims == ("profile_time", "lag", "state")
    assert list(ds.profile_time.values) == [1.0, 3.0]
    # the profile starts at the terminal value and, at lag d̄, equals the delayed co-state used at that time
    d = ds.attrs["delay"]
    p3 = ds.delta_profile.sel(profile_time=3.0)
    assert np.allclose(p3.isel(lag=0), ds.delta_U_terminal, atol=1e-15)
    at_delay = p3.interp(lag=d)
    used = ds.delta_U.sel(t=3.0)
    assert np.max(np.abs(at_delay.values - used.values)) < 2e-3 * np.max(np.abs(used.values))
    for key in ("theta_U", "theta_L", "model.states", "trim.C_T", "coaxflow_version"):
        assert key in ds.attrs
    assert set(ds.b_U.dims) == {"t"}


def test_run_reports_instability_instead_of_nan():
    cfg = coaxflow.parse_config({
        "model": {"kind": "infinite-blade", "states": 20, "spacing": 1.0},
        "trim": {"C_T": 0.01},
        "solver": {"method": "convolution", "dt": 0.5, "t_end": 200.0},
    })
    with pytest.warns(UserWarning), pytest.raises(FloatingPointError, match="non-finite"):
        coaxflow.run(cfg)
