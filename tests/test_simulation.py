"""run()/trim() entry points: input shapes, linearity, consistency of the trim with the run."""

import numpy as np
import pytest

import coaxflow


def _run(input_table=None, **model):
    data = {"model": {"kind": "poc-coaxial", "spacing": 1.0, **model}, "solver": {"method": "convolution", "dt": 0.05, "t_end": 15.0}}
    if input_table:
        data["input"] = input_table
    return coaxflow.run(coaxflow.parse_config(data))


def test_ramp_and_step_settle_to_the_same_trimmed_state():
    step, ramp = _run(), _run({"shape": "ramp", "ramp_time": 3.0})
    assert float(ramp.pitch.isel(t=0, rotor=0)) == 0.0
    assert np.allclose(ramp.pitch.sel(t=3.0), [step.attrs["theta_U"], step.attrs["theta_L"]])
    assert float(abs(ramp.V_L[-1] - step.V_L[-1])) < 1e-5
    assert float(abs(ramp.V_L[20] - step.V_L[20])) > 1e-2  # but not on the way there


def test_response_is_linear_in_the_sinusoidal_pitch_amplitude():
    step = _run()
    one = _run({"shape": "sinusoid", "amplitude": [0.05, -0.02], "frequency": 0.7})
    two = _run({"shape": "sinusoid", "amplitude": [0.10, -0.04], "frequency": 0.7})
    d1, d2 = one.V_L.values - step.V_L.values, two.V_L.values - step.V_L.values
    assert np.max(np.abs(d2 - 2 * d1)) < 1e-12
    assert np.max(np.abs(d1)) > 1e-3


def test_trim_matches_the_long_run():
    cfg = coaxflow.parse_config({"model": {"kind": "poc-coaxial", "spacing": 0.2}, "solver": {"method": "march", "dt": 0.05, "t_end": 15.0}})
    tr = coaxflow.trim(cfg)
    ds = coaxflow.run(cfg)
    assert np.allclose([ds.attrs["theta_U"], ds.attrs["theta_L"]], tr.pitch)
    assert float(ds.F_U[-1]) == pytest.approx(0.5, abs=1e-6)
    assert float(ds.F_L[-1]) == pytest.approx(0.5, abs=1e-6)


def test_pitch_mode_uses_the_given_angles():
    cfg = coaxflow.parse_config({"model": {"kind": "poc-coaxial"}, "trim": {"mode": "pitch", "theta_U": 1.2, "theta_L": 1.7},
                                 "solver": {"dt": 0.1, "t_end": 1.0}})
    ds = coaxflow.run(cfg)
    assert (ds.attrs["theta_U"], ds.attrs["theta_L"]) == (1.2, 1.7)
    assert np.allclose(ds.pitch.isel(t=-1), [1.2, 1.7])
