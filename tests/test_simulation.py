"""run()/trim() entry points: input shapes, linearity, the trim against its closed form and the run.

k ≠ h throughout (issue 15).
"""

import math

import numpy as np
import pytest

import coaxflow
from tests.conftest import H_POC, K_POC
from tests.oracles import LAM1, poc_trim


def _run(input_table=None, **model):
    data = {"model": {"kind": "poc-coaxial", "spacing": 1.0, "k": K_POC, "h": H_POC, **model},
            "solver": {"method": "convolution", "dt": 0.05, "t_end": 15.0}}  # fmt: skip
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


def test_trim_is_the_closed_form_and_the_run_meets_its_load_targets():
    """trim() against D.16-D.17 (not against what run() reports), and the marched loads at t = 15
    against the targets F_U = F_L = ½ (measured 2.3e-9 and 3.3e-9 away; bound 1e-8)."""
    cfg = coaxflow.parse_config({"model": {"kind": "poc-coaxial", "spacing": 0.2, "k": K_POC, "h": H_POC},
                                 "solver": {"method": "march", "dt": 0.05, "t_end": 15.0}})  # fmt: skip
    expect = poc_trim(k=K_POC, h=H_POC, d=0.2, lam=LAM1)
    tr = coaxflow.trim(cfg)
    np.testing.assert_allclose(tr.pitch, expect, rtol=1e-12)
    np.testing.assert_allclose(tr.steady.x, [0.5, 0.5], rtol=1e-12)
    ds = coaxflow.run(cfg)
    np.testing.assert_allclose([ds.attrs["theta_U"], ds.attrs["theta_L"]], expect, rtol=1e-12)
    np.testing.assert_allclose(ds.pitch.isel(t=-1), expect, rtol=1e-12)  # the run holds the trimmed pitch
    assert float(ds.F_U[-1]) == pytest.approx(0.5, abs=1e-8)
    assert float(ds.F_L[-1]) == pytest.approx(0.5, abs=1e-8)
    assert float(ds.V_U[-1]) == pytest.approx(0.5 * (1 + math.exp(-0.2 * LAM1)), abs=1e-8)


def test_pitch_mode_uses_the_given_angles():
    cfg = coaxflow.parse_config({"model": {"kind": "poc-coaxial"}, "trim": {"mode": "pitch", "theta_U": 1.2, "theta_L": 1.7},
                                 "solver": {"dt": 0.1, "t_end": 1.0}})
    ds = coaxflow.run(cfg)
    assert (ds.attrs["theta_U"], ds.attrs["theta_L"]) == (1.2, 1.7)
    assert np.allclose(ds.pitch.isel(t=-1), [1.2, 1.7])
