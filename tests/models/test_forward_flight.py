"""The finite-blade model in forward flight (issue 22): skewed inflow, coupling, delay, cyclic trim.

The physics core (L̃(χ), the field shapes, the flow field) is checked in tests/test_skew.py,
tests/test_flowfield.py and tests/test_skew_coupling.py; here the model that assembles it:

* χ → 0 reproduces the axial model (the skewed path at a tiny skew against the axial path);
* the skewed inflow operator, mass flow and delay are the ones docs/forward-flight.md states;
* the coupling terms in the blade loads are the projected fields (a mis-signed or unskewed
  coupling changes the steady loads);
* the zero-flapping cyclic trim zeroes each rotor's first-harmonic flapping at equal thrust.
"""

from __future__ import annotations

import math
import warnings
from collections import namedtuple

import numpy as np
import pytest

import coaxflow
from coaxflow.config import ConfigError
from coaxflow.matrices import galerkin
from coaxflow.models.finite import SkewedWakeWarning
from coaxflow.models import FiniteBladeCoaxial, Flapping, Stations
from coaxflow.skew import mass_flow
from coaxflow.trim import pitch_for_loads

FLAP = Flapping(5.0, 1.08)
_T = namedtuple("_T", "C_T")


def _model(**kw):
    base = dict(blades=3, harmonics=1, states=1, sigma=0.1, lift_slope=5.73, freestream=0.1, climb=0.02, spacing=0.3,
                stations=Stations((0.4, 0.8), (0.0, 90.0, 180.0, 270.0)))  # fmt: skip
    return FiniteBladeCoaxial(**(base | kw))


def test_skew_angle_mass_flow_and_delay():
    m = _model(advance_ratio=0.1)
    assert m.chi == pytest.approx(math.atan(0.1 / 0.1), rel=1e-15)  # χ = atan(μ/v)
    assert m.mass_flow == pytest.approx(math.hypot(0.1, 0.1), rel=1e-15)  # V_T = V = √(μ² + v²)
    # the delay: the distance along the wake d/cos χ over the convection speed V_T = v/cos χ
    assert m.delay == pytest.approx(0.3 / 0.1, rel=1e-15)
    assert m.system().delay == pytest.approx(0.3 / 0.1, rel=1e-15)
    assert _model(advance_ratio=0.1, skew="off").chi == 0.0 and _model(advance_ratio=0.0).chi == 0.0


def test_the_skewed_generator_is_eq_2_42_with_the_mass_flow():
    m = _model(advance_ratio=0.15)
    s = m.system()
    g = galerkin(m.basis, m.chi)
    V = m.mass_flow
    want = np.linalg.solve(g.M, g.D @ np.diag(mass_flow(m.basis, V, V)) @ np.linalg.solve(g.L, g.M))
    np.testing.assert_allclose(s.window.generator, want, rtol=1e-13, atol=1e-15)
    # the state rows carry the same operator and M⁻¹D on the loads; the co-states the adjoint sign S
    np.testing.assert_allclose(s.window.forcing, np.linalg.solve(g.M, g.D) @ np.diag(m.basis.adjoint_diagonal), rtol=1e-13)
    assert np.abs(np.linalg.eigvals(want).imag).max() > 1e-3  # skew couples the harmonics: complex modes


def test_a_vanishing_skew_tends_to_the_axial_model():
    """χ → 0 on the skewed path (quadrature of the field shapes, projections, Fourier series) against
    the axial path (closed forms): the difference is the skew itself, O(χ), not a quadrature floor —
    it falls tenfold when χ does."""
    def steady(mu, skew):
        m = _model(advance_ratio=mu, flapping=FLAP, skew=skew)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SkewedWakeWarning)
            s = m.system()
        tr = pitch_for_loads(s, m.load_targets(_T(0.006)))
        return m.chi, tr.pitch, np.concatenate([tr.steady.output(s, n) for n in ("V_U", "V_L", "V_LU", "V_UL")])

    diffs = []
    for mu in (1e-6, 1e-7):
        chi, p_s, v_s = steady(mu, "auto")
        _, p_a, v_a = steady(mu, "off")
        assert chi == pytest.approx(mu / 0.1, rel=1e-6)
        diffs.append((np.abs(p_s - p_a).max(), np.abs(v_s - v_a).max(), chi))
    for dp, dv, chi in diffs:
        assert dp < chi and dv < chi  # O(χ) with a coefficient below 1
    assert diffs[1][1] == pytest.approx(diffs[0][1] / 10, rel=0.2)  # linear in χ: no floor


def test_forward_flight_changes_the_lower_rotor_by_the_skewed_coupling():
    """At μ = 0.1 the skewed model differs from the printed-terms model (skew = "off") in the lower
    rotor's inflow, and its lower-disk velocity is fore-aft asymmetric (the wake moves aft)."""
    fwd, off = _model(advance_ratio=0.1), _model(advance_ratio=0.1, skew="off")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkewedWakeWarning)
        so = off.system()
    sf = fwd.system()
    tf = pitch_for_loads(sf, fwd.load_targets(_T(0.006)))
    to = pitch_for_loads(so, off.load_targets(_T(0.006)))
    assert abs(tf.pitch[1] - to.pitch[1]) > 1e-3
    v = tf.steady.output(sf, "V_LU").reshape(2, 4)  # r = 0.4, 0.8 × ψ = 0, 90, 180, 270
    assert abs(v[1, 0] - v[1, 2]) > 1e-3  # aft (ψ = 0) against fore (ψ = 180°)


def test_zero_flapping_cyclic_trim():
    m = _model(harmonics=1, states=1, advance_ratio=0.12, flapping=FLAP, cyclic=(0.0, 0.0, 0.0, 0.0), cyclic_trim="zero-flapping")
    assert m.inputs == ("theta_U", "theta_L", "theta_1c_U", "theta_1s_U", "theta_1c_L", "theta_1s_L")
    s = m.system()
    assert s.controls == m.inputs and s.input_labels[-1] == "eta"
    tr = pitch_for_loads(s, m.load_targets(_T(0.006)))
    for X in ("U", "L"):
        assert tr.steady.output(s, f"C_T_{X}")[0] == pytest.approx(0.006, rel=1e-10)
        for mode in ("1c", "1s"):
            assert abs(tr.steady.output(s, f"b_{mode}_{X}")[0]) < 1e-12
    assert np.abs(tr.pitch[2:]).max() > 1e-3  # the cyclic that does it is not zero in forward flight
    # with the cyclic given as zero the disks tilt
    given = _model(harmonics=1, states=1, advance_ratio=0.12, flapping=FLAP, cyclic=(0.0, 0.0, 0.0, 0.0))
    sg = given.system()
    tg = pitch_for_loads(sg, given.load_targets(_T(0.006)))
    assert max(abs(tg.steady.output(sg, f"b_1c_{X}")[0]) for X in ("U", "L")) > 1e-3


def test_cyclic_pitch_enters_as_in_each_rotors_own_azimuth():
    """θ_q = θ + θ_1c cos ψ' + θ_1s sin ψ': a given lateral cyclic on the lower rotor alone changes its
    steady flapping tilt and leaves the upper rotor's pitch-only response to first order."""
    base = dict(harmonics=1, states=1, advance_ratio=0.0, flapping=FLAP)
    zero = _model(**base, cyclic=(0.0, 0.0, 0.0, 0.0))
    lat = _model(**base, cyclic=(0.0, 0.0, 0.0, 0.02))
    sz, sl = zero.system(), lat.system()
    assert sz.fixed_inputs == {"theta_1c_U": 0.0, "theta_1s_U": 0.0, "theta_1c_L": 0.0, "theta_1s_L": 0.0, "eta": 0.02}
    u = np.array([0.1, 0.1])
    from coaxflow.trim import operating_point

    ops = {n: operating_point(s, s.full_input(u)) for n, s in (("zero", sz), ("lat", sl))}
    assert abs(ops["zero"].output(sz, "b_1s_L")[0]) < 1e-12  # hover: no tilt without cyclic
    assert abs(ops["lat"].output(sl, "b_1s_L")[0] - ops["zero"].output(sz, "b_1s_L")[0]) > 1e-4


def test_config_keys_for_forward_flight():
    base = {"model": {"kind": "finite-blade", "advance_ratio": 0.1, "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
            "trim": {"C_T": 0.005}, "solver": {"dt": 2 * math.pi / 3 / 40, "t_end": 2 * math.pi}}  # fmt: skip
    cfg = coaxflow.parse_config(base)
    assert cfg.model.skew == "auto" and cfg.trim.cyclic == "given"
    m = coaxflow.models.build_model(cfg)
    assert m.chi > 0 and m.cyclic is None
    cfg = coaxflow.parse_config(base | {"trim": {"C_T": 0.005, "cyclic": "zero-flapping"}})
    assert coaxflow.models.build_model(cfg).inputs[2:] == ("theta_1c_U", "theta_1s_U", "theta_1c_L", "theta_1s_L")
    bad = [({"trim": {"mode": "pitch", "theta_U": 0.1, "theta_L": 0.1, "cyclic": "zero-flapping"}}, "trim.cyclic"),
           ({"trim": {"C_T": 0.005, "theta_1c_U": 2.0}}, "trim.theta_1c_U"),
           ({"model": {"kind": "infinite-blade"}, "trim": {"C_T": 0.005, "theta_1s_L": 0.01}}, "trim.theta_1s_L"),
           ({"model": {"kind": "finite-blade", "skew": "on"}}, "model.skew")]  # fmt: skip
    for patch, field in bad:
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            coaxflow.parse_config(base | patch)


def test_cyclic_pitch_in_hover_tilts_each_rotor_by_the_classical_closed_form():
    """p² = 1 in hover: a cyclic pitch tilts the tip-path plane by exactly the cyclic, 90° later in the
    rotor's own rotation (θ − ḃ cancels: no load, no inflow change), β_1c' = −θ_1s, β_1s' = θ_1c in
    each rotor's own azimuth ψ'.  The fixed-frame coordinates of the lower rotor (ψ' = −ψ) are then
    b_1c,L = −θ_1s,L and b_1s,L = −θ_1c,L; the upper rotor's are its own."""
    from coaxflow.system import steady_state

    th = {"theta_1c_U": 0.013, "theta_1s_U": 0.021, "theta_1c_L": -0.017, "theta_1s_L": 0.011}
    m = _model(harmonics=1, states=1, advance_ratio=0.0, flapping=Flapping(5.0, 1.0), cyclic=tuple(th.values()))
    s = m.system()
    ss = steady_state(s, s.full_input((0.1, 0.12)))
    b = {k: float(np.ravel(ss.output(s, k))[0]) for k in ("b_1c_U", "b_1s_U", "b_1c_L", "b_1s_L")}
    expect = {"b_1c_U": -th["theta_1s_U"], "b_1s_U": th["theta_1c_U"], "b_1c_L": -th["theta_1s_L"], "b_1s_L": -th["theta_1c_L"]}
    for k, v in expect.items():
        assert b[k] == pytest.approx(v, abs=1e-13), (k, b)
