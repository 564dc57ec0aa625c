"""Chapter 3 proof of concept: closed forms, Table 3-1, the adjoint theorem, solver agreement."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coaxflow.inputs import Step
from coaxflow.models.poc import LAMBDA_SINGLE_STATE, PocCoaxialRotor, PocSingleRotor
from coaxflow.solution import costate_profile
from coaxflow.solvers import solve
from coaxflow.system import steady_state
from coaxflow.trim import pitch_for_loads, poc_load_sharing_pitch
from tests.conftest import FLAP, run_poc_coaxial

TABLE_3_1 = {0.2: (1.33, 1.67), 1.0: (1.06, 1.94), 2.0: (1.01, 1.99), 4.0: (1.00, 2.00)}


def _single(method, dt, k=1.0, theta=1.0, depth=2.0, terminal="zero", t_end=8.0):
    m = PocSingleRotor(k=k, depth=depth)
    s = m.system()
    dT = steady_state(s, [theta]).terminal if terminal == "steady" else np.zeros(1)
    return m, s, solve(s, inputs=Step((theta,)), terminal=dT, method=method, dt=dt, t_end=t_end)


def _windowed_closed_form(m, t, theta, delta_T):
    """δ(t − d | t) from eq. 3.34: same ODE, so it differs from 3.34 by the homogeneous e^{−λs} term."""
    now, past = m.closed_form(t, theta), m.closed_form(t - m.depth, theta)
    return past["delta"] + math.exp(-m.lam * m.depth) * (delta_T - now["delta"])


def test_lambda_is_d_over_m_of_the_single_state():
    assert LAMBDA_SINGLE_STATE == pytest.approx(2.094, abs=5e-4)  # §3.3


@pytest.mark.parametrize("k", [0.0, 1.0, 2.5])
def test_closed_form_limits(k):
    m = PocSingleRotor(k=k)
    cf = m.closed_form(np.array([0.0, 60.0]), 1.0)
    assert cf["delta"][0] == pytest.approx(2.0 / (k + 2.0), rel=1e-14)  # Eq. (3.45)
    assert cf["alpha"][1] == pytest.approx(1.0 / (k + 1.0), rel=1e-12)  # Eq. (3.43)
    assert cf["delta"][1] == pytest.approx(1.0 / (k + 1.0), rel=1e-12)


@pytest.mark.parametrize("k", [0.0, 1.0])
def test_closed_form_satisfies_its_differential_equations(k):
    # Eqs. (3.13)-(3.14): α' = λ(θ − kα − α), δ' = λ(δ − θ + kα), checked by central differences
    m = PocSingleRotor(k=k)
    t = np.linspace(0.3, 5.0, 50)
    h = 1e-5
    cf, cp, cm = m.closed_form(t, 1.0), m.closed_form(t + h, 1.0), m.closed_form(t - h, 1.0)
    da = (cp["alpha"] - cm["alpha"]) / (2 * h)
    dd = (cp["delta"] - cm["delta"]) / (2 * h)
    F = 1.0 - k * cf["alpha"]
    assert np.allclose(da, m.lam * (F - cf["alpha"]), atol=1e-8)
    assert np.allclose(dd, m.lam * (cf["delta"] - F), atol=1e-8)


@pytest.mark.parametrize("method, order", [("march", 4.0), ("convolution", 2.0)])
def test_single_rotor_solvers_converge_to_the_closed_form(method, order):
    errs = {}
    for dt in (0.1, 0.05, 0.025):
        m, s, tr = _single(method, dt)
        cf = m.closed_form(tr.t, 1.0)
        e_alpha = np.max(np.abs(tr.x[:, 0] - cf["alpha"]))
        e_delta = np.max(np.abs(tr.costate[:, 0] - _windowed_closed_form(m, tr.t, 1.0, 0.0)))
        errs[dt] = max(e_alpha, e_delta)
    e = np.array(list(errs.values()))
    measured = np.log2(e[:-1] / e[1:])
    assert np.all(measured > order - 0.3), measured
    assert errs[0.025] < (3e-7 if method == "march" else 1e-3)  # measured 2.0e-7 and 4.6e-4


def test_single_rotor_costate_profile_reaches_two_theta_over_k_plus_two_at_the_start():
    # With the steady terminal value and a long run, δ(0 | t) → δ(0) = 2θ/(k+2) (eq. 3.45)
    m, s, tr = _single("march", 0.05, terminal="steady", t_end=8.0)
    lag, prof = costate_profile(s, tr, Step((1.0,)), 8.0, span=8.0)
    assert lag[-1] == pytest.approx(8.0)
    assert prof[-1, 0] == pytest.approx(2.0 / 3.0, abs=1e-5)  # RK4 at dt = 0.05: measured 2.3e-6
    assert prof[0, 0] == pytest.approx(0.5, abs=1e-12)  # the terminal value θ/(k+1)


def test_single_rotor_wake_velocity_is_terminal_independent_and_matches_closed_form():
    # V_B(d, t) = α(t−d) + δ(t−d|t) − e^{−λd} δ(t|t): the closed form gives the same for any δ_T
    out = {}
    for terminal in ("zero", "steady"):
        m, s, tr = _single("convolution", 0.05, terminal=terminal)
        out[terminal] = tr.output(s, "V_below")[:, 0]
    assert np.max(np.abs(out["zero"] - out["steady"])) < 1e-13
    m = PocSingleRotor(k=1.0, depth=2.0)
    cf_now, cf_past = m.closed_form(tr.t, 1.0), m.closed_form(tr.t - 2.0, 1.0)
    v_cf = cf_past["alpha"] + cf_past["delta"] - math.exp(-2.0 * m.lam) * cf_now["delta"]
    assert np.max(np.abs(out["zero"] - v_cf)) < 2e-3  # trapezoid at dt = 0.05


@pytest.mark.parametrize("d", sorted(TABLE_3_1))
def test_table_3_1_load_sharing_pitch(d):
    m = PocCoaxialRotor(k=1.0, h=1.0, spacing=d)
    trim = pitch_for_loads(m.system(), {"F_U": (0, 0.5), "F_L": (0, 0.5)})
    assert np.round(trim.pitch, 2).tolist() == list(TABLE_3_1[d])
    # the generic numerical trim equals the corrected closed form D.16-D.17 (−q)
    assert trim.pitch == pytest.approx(poc_load_sharing_pitch(k=1.0, h=1.0, q=m.q), rel=1e-13)
    assert trim.pitch.sum() == pytest.approx(3.0, abs=0.005)  # Table 3-1: θ_U + θ_L = 3.00
    assert trim.steady.x == pytest.approx([0.5, 0.5], abs=1e-13)
    assert trim.steady.terminal == pytest.approx([0.5], abs=1e-13)


def test_printed_d17_sign_does_not_reproduce_table_3_1():
    q = PocCoaxialRotor(spacing=0.2).q
    assert 0.5 * (1 + 3 + q) == pytest.approx(2.33, abs=0.005)  # printed "+q": not Table 3-1's 1.67
    assert 0.5 * (1 + 3 - q) == pytest.approx(1.67, abs=0.005)


@pytest.mark.parametrize("flapping", [None, FLAP], ids=["rigid", "flapping"])
@pytest.mark.parametrize("d", sorted(TABLE_3_1))
def test_every_state_settles_to_one_half(d, flapping):
    t_end = 60.0 if flapping else 12.0
    s, tr, _ = run_poc_coaxial(d, flapping=flapping, method="march", dt=0.05, t_end=t_end)
    assert tr.x[-1, :2] == pytest.approx([0.5, 0.5], abs=2e-3 if flapping else 1e-6)
    assert tr.costate[-1, 0] == pytest.approx(0.5, abs=2e-3 if flapping else 1e-6)
    if flapping:  # steady flapping b = (γ/8) F / p²
        assert tr.x[-1, 2] == pytest.approx(5.0 / 8.0 * 0.5 / 1.08, abs=2e-3)


@pytest.mark.parametrize("flapping", [None, FLAP], ids=["rigid", "flapping"])
@pytest.mark.parametrize("d", sorted(TABLE_3_1))
def test_adjoint_theorem_lower_velocity_independent_of_terminal(d, flapping):
    runs = {term: run_poc_coaxial(d, flapping=flapping, terminal=term, method="convolution") for term in ("zero", "steady")}
    vz = runs["zero"][1].output(runs["zero"][0], "V_L")
    vs = runs["steady"][1].output(runs["steady"][0], "V_L")
    # exact window (convolution uses e^{−λd̄} exactly): round-off only
    assert np.max(np.abs(vz - vs)) < 1e-12
    # ... while the co-state the lower rotor feels does depend on it, by exactly e^{−λd̄}·Δδ_T
    diff = runs["steady"][1].costate - runs["zero"][1].costate
    assert np.allclose(diff, math.exp(-LAMBDA_SINGLE_STATE * d) * 0.5, rtol=1e-10, atol=0)


def test_adjoint_theorem_with_the_march_holds_to_its_discretization_error():
    runs = {term: run_poc_coaxial(1.0, terminal=term, method="march", dt=0.05, t_end=4.0) for term in ("zero", "steady")}
    diff = np.abs(runs["zero"][1].output(runs["zero"][0], "V_L") - runs["steady"][1].output(runs["steady"][0], "V_L"))
    assert diff.max() < 1e-6


@settings(max_examples=15, deadline=None)
@given(
    k=st.floats(0.0, 3.0), h=st.floats(0.0, 3.0), d=st.sampled_from([0.2, 0.5, 1.0, 1.5]),
    delta_T=st.floats(-5.0, 5.0), flap=st.booleans(),
)
def test_adjoint_theorem_for_any_terminal_value(k, h, d, delta_T, flap):
    """Property: V_U and V_L do not depend on the terminal value δ_T at all (proof of concept, v = 1)."""
    s = PocCoaxialRotor(k=k, h=h, spacing=d, flapping=FLAP if flap else None).system()
    u = Step((1.0, 1.5))
    a = solve(s, inputs=u, terminal=[0.0], method="convolution", dt=0.1, t_end=3.0)
    b = solve(s, inputs=u, terminal=[delta_T], method="convolution", dt=0.1, t_end=3.0)
    for name in ("V_U", "V_L"):
        assert np.max(np.abs(a.output(s, name) - b.output(s, name))) < 1e-11 * (1 + abs(delta_T))


@pytest.mark.parametrize("flapping", [None, FLAP], ids=["rigid", "flapping"])
def test_march_and_convolution_agree_on_the_coaxial_rotor(flapping):
    s, m, _ = run_poc_coaxial(1.0, flapping=flapping, method="march", dt=0.025, t_end=6.0)
    s, c, _ = run_poc_coaxial(1.0, flapping=flapping, method="convolution", dt=0.025, t_end=6.0)
    s, c2, _ = run_poc_coaxial(1.0, flapping=flapping, method="convolution", dt=0.0125, t_end=6.0)
    e1 = np.max(np.abs(m.output(s, "V_L") - c.output(s, "V_L")))
    e2 = np.max(np.abs(m.output(s, "V_L")[::1] - c2.output(s, "V_L")[::2]))
    assert e1 < 1e-3  # the trapezoid's O(dt²) error (measured 3.6e-4 rigid, 4.4e-4 flapping)
    assert e2 < e1 / 3.0  # and it shrinks at second order toward the march


def test_large_spacing_decouples_the_upper_rotor():
    # d → ∞: q → 0, the upper rotor is a single rotor (V_UL → 0) and θ_U → ½F(1+k)
    m = PocCoaxialRotor(spacing=20.0)
    trim = pitch_for_loads(m.system(), {"F_U": (0, 0.5), "F_L": (0, 0.5)})
    assert trim.pitch == pytest.approx([1.0, 2.0], abs=1e-12)
    assert trim.steady.output(m.system(), "V_UL")[0] == pytest.approx(0.0, abs=1e-12)
    # far downstream the lower disk sees twice the upper disk's own velocity plus its own
    assert trim.steady.output(m.system(), "V_LU")[0] == pytest.approx(2 * 0.5, abs=1e-12)
