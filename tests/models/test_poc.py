"""Chapter 3 proof of concept: closed forms, Table 3-1, the adjoint theorem, solver agreement.

Everywhere a value is checked the feedback parameters differ (k ≠ h, neither 1, θ ≠ 1; conftest's
K_POC, H_POC), except for Table 3-1 itself (k = h = 1 in §3.3): a term using k where h belongs,
or dropping a factor 1, changes a checked number.  The system matrices are compared with the
equations written out by hand (tests/oracles.py) over random k, h, d, λ, γ, p².
"""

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
from coaxflow.models.poc import Flapping
from tests.conftest import FLAP, H_POC, K_POC, run_poc_coaxial
from tests.oracles import poc_matrices, poc_trim

TABLE_3_1 = {0.2: (1.33, 1.67), 1.0: (1.06, 1.94), 2.0: (1.01, 1.99), 4.0: (1.00, 2.00)}


K1, THETA1 = 1.7, 1.3  # single rotor: k ≠ 1, θ ≠ 1


def _single(method, dt, k=K1, theta=THETA1, depth=2.0, terminal="zero", t_end=8.0):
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


@pytest.mark.parametrize("k", [0.0, 1.7, 2.5])
def test_closed_form_limits(k):
    m = PocSingleRotor(k=k)
    cf = m.closed_form(np.array([0.0, 60.0]), THETA1)
    assert cf["delta"][0] == pytest.approx(2.0 * THETA1 / (k + 2.0), rel=1e-14)  # Eq. (3.45)
    assert cf["alpha"][1] == pytest.approx(THETA1 / (k + 1.0), rel=1e-12)  # Eq. (3.43)
    assert cf["delta"][1] == pytest.approx(THETA1 / (k + 1.0), rel=1e-12)


@pytest.mark.parametrize("k", [0.0, 1.7])
def test_closed_form_satisfies_its_differential_equations(k):
    # Eqs. (3.13)-(3.14): α' = λ(θ − kα − α), δ' = λ(δ − θ + kα), checked by central differences
    m = PocSingleRotor(k=k, lam=2.3)
    t = np.linspace(0.3, 5.0, 50)
    h = 1e-5
    th = THETA1
    cf, cp, cm = m.closed_form(t, th), m.closed_form(t + h, th), m.closed_form(t - h, th)
    da = (cp["alpha"] - cm["alpha"]) / (2 * h)
    dd = (cp["delta"] - cm["delta"]) / (2 * h)
    F = th - k * cf["alpha"]
    assert np.allclose(da, m.lam * (F - cf["alpha"]), atol=1e-8)
    assert np.allclose(dd, m.lam * (cf["delta"] - F), atol=1e-8)


@pytest.mark.parametrize("method, order", [("march", 4.0), ("convolution", 2.0)])
def test_single_rotor_solvers_converge_to_the_closed_form(method, order):
    errs = {}
    for dt in (0.1, 0.05, 0.025):
        m, s, tr = _single(method, dt)
        cf = m.closed_form(tr.t, THETA1)
        e_alpha = np.max(np.abs(tr.x[:, 0] - cf["alpha"]))
        e_delta = np.max(np.abs(tr.costate[:, 0] - _windowed_closed_form(m, tr.t, THETA1, 0.0)))
        errs[dt] = max(e_alpha, e_delta)
    e = np.array(list(errs.values()))
    measured = np.log2(e[:-1] / e[1:])
    assert np.all(measured > order - 0.3), measured
    assert errs[0.025] < (1e-6 if method == "march" else 1.2e-3)  # measured 6.6e-7 and 8.0e-4 (k = 1.7, θ = 1.3)


def test_single_rotor_costate_profile_reaches_two_theta_over_k_plus_two_at_the_start():
    # With the steady terminal value and a long run, δ(0 | t) → δ(0) = 2θ/(k+2) (eq. 3.45)
    m, s, tr = _single("march", 0.025, terminal="steady", t_end=8.0)
    lag, prof = costate_profile(s, tr, Step((THETA1,)), 8.0, span=8.0)
    assert lag[-1] == pytest.approx(8.0)
    assert prof[-1, 0] == pytest.approx(2.0 * THETA1 / (K1 + 2.0), abs=1e-6)  # RK4 at dt = 0.025: measured 5.8e-7
    assert prof[0, 0] == pytest.approx(THETA1 / (K1 + 1.0), abs=1e-12)  # the terminal value θ/(k+1)


def test_single_rotor_wake_velocity_is_terminal_independent_and_matches_closed_form():
    # V_B(d, t) = α(t−d) + δ(t−d|t) − e^{−λd} δ(t|t): the closed form gives the same for any δ_T
    out = {}
    for terminal in ("zero", "steady"):
        m, s, tr = _single("convolution", 0.05, terminal=terminal)
        out[terminal] = tr.output(s, "V_below")[:, 0]
    assert np.max(np.abs(out["zero"] - out["steady"])) < 1e-13
    m = PocSingleRotor(k=K1, depth=2.0)
    cf_now, cf_past = m.closed_form(tr.t, THETA1), m.closed_form(tr.t - 2.0, THETA1)
    v_cf = cf_past["alpha"] + cf_past["delta"] - math.exp(-2.0 * m.lam) * cf_now["delta"]
    assert np.max(np.abs(out["zero"] - v_cf)) < 5e-3  # trapezoid at dt = 0.05: measured 3.2e-3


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
    # (Δδ_T = the steady co-state F_U = 1/2 whatever k and h)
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
    assert e1 < 5e-4  # the trapezoid's O(dt²) error (measured 2.6e-4 rigid, 3.3e-4 flapping; k = 0.8, h = 1.3)
    assert 3.5 < e1 / e2 < 4.5  # and it shrinks at second order toward the march (measured 4.03, 4.02)


def test_large_spacing_decouples_the_upper_rotor():
    # d → ∞: q → 0, the upper rotor is a single rotor and θ_U → ½F(1+k), θ_L → ½F(1+k+2h)
    k, h = 1.4, 0.6
    m = PocCoaxialRotor(k=k, h=h, spacing=20.0)
    trim = pitch_for_loads(m.system(), {"F_U": (0, 0.5), "F_L": (0, 0.5)})
    assert trim.pitch == pytest.approx([0.5 * (1 + k), 0.5 * (1 + k + 2 * h)], abs=1e-12)
    # V_UL = e^{−λd}α_L = 0.5 e^{−20λ} ≈ 4e-19
    assert trim.steady.output(m.system(), "V_UL")[0] == pytest.approx(0.5 * math.exp(-20 * LAMBDA_SINGLE_STATE), rel=1e-12)
    # far downstream the lower disk sees twice the upper disk's own velocity: V_LU = α_U + δ_U − e^{−λd}δ_U
    assert trim.steady.output(m.system(), "V_LU")[0] == pytest.approx(1.0 - 0.5 * math.exp(-20 * LAMBDA_SINGLE_STATE), abs=1e-15)


# ---- hand-derived oracles, k ≠ h ----------------------------------------------------------------
def test_the_issue_example_lower_pitch_uses_h():
    """k = 1, h = 2, d = 1: θ_L = ½(1 + k + 2h − q) = 2.877 (using k for h would give 1.938)."""
    trim = pitch_for_loads(PocCoaxialRotor(k=1.0, h=2.0, spacing=1.0).system(), {"F_U": (0, 0.5), "F_L": (0, 0.5)})
    assert trim.pitch[1] == pytest.approx(3.0 - math.exp(-LAMBDA_SINGLE_STATE), rel=1e-13)
    assert round(trim.pitch[1], 3) == 2.877
    assert trim.pitch[0] == pytest.approx(1.0 + math.exp(-LAMBDA_SINGLE_STATE), rel=1e-13)


@settings(max_examples=40, deadline=None)
@given(k=st.floats(0.0, 4.0), h=st.floats(0.0, 4.0), d=st.floats(0.05, 6.0), lam=st.floats(0.5, 4.0), total=st.floats(0.2, 3.0))
def test_load_sharing_closed_form_for_any_k_h_d(k, h, d, lam, total):
    """θ_U = ½F(1 + k + q), θ_L = ½F(1 + k + 2h − q), and every steady state F/2 (D.13-D.17)."""
    s = PocCoaxialRotor(k=k, h=h, spacing=d, lam=lam).system()
    trim = pitch_for_loads(s, {"F_U": (0, 0.5 * total), "F_L": (0, 0.5 * total)})
    expect = poc_trim(k=k, h=h, d=d, lam=lam, total=total)
    np.testing.assert_allclose(trim.pitch, expect, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(poc_load_sharing_pitch(k=k, h=h, q=h * math.exp(-lam * d), total=total), expect, rtol=1e-14)
    np.testing.assert_allclose(trim.steady.x, [0.5 * total] * 2, rtol=1e-11)
    np.testing.assert_allclose(trim.steady.terminal, [0.5 * total], rtol=1e-11)
    np.testing.assert_allclose(trim.steady.costate, [0.5 * total], rtol=1e-11)


@settings(max_examples=40, deadline=None)
@given(
    k=st.floats(0.0, 4.0), h=st.floats(0.0, 4.0), d=st.floats(0.05, 6.0), lam=st.floats(0.5, 4.0),
    gamma=st.floats(1.0, 12.0), p2=st.floats(0.8, 1.6), flap=st.booleans(),
)
def test_coaxial_system_is_the_hand_derived_one(k, h, d, lam, gamma, p2, flap):
    fl = Flapping(gamma, p2) if flap else None
    s = PocCoaxialRotor(k=k, h=h, spacing=d, lam=lam, flapping=fl).system()
    ref = poc_matrices(k=k, h=h, d=d, lam=lam, flapping=fl)
    for name in ("A", "A_delay", "E_costate", "E_terminal", "B"):
        np.testing.assert_allclose(getattr(s, name), ref[name], rtol=1e-13, atol=1e-300, err_msg=name)
    for name in ("generator", "forcing", "state_map", "input_map"):
        np.testing.assert_allclose(getattr(s.window, name), ref[name], rtol=1e-13, atol=1e-300, err_msg=name)
    assert s.delay == d
    assert s.state_labels == (("alpha_U", "alpha_L") + (("b_U", "bdot_U", "b_L", "bdot_L") if flap else ()))


@settings(max_examples=30, deadline=None)
@given(k=st.floats(0.0, 4.0), h=st.floats(0.0, 4.0), d=st.floats(0.05, 6.0), flap=st.booleans(),
       sig=st.lists(st.floats(-2.0, 2.0), min_size=20, max_size=20))  # fmt: skip
def test_coaxial_outputs_are_eqs_3_10_to_3_26(k, h, d, flap, sig):
    """V_UU = α_U, V_UL = e^{−λd}α_L, V_LL = α_L, V_LU = α_U(t−d) + c − e^{−λd}δ_T, F_U, F_L (3.19, 3.26, 3.29-3.30)."""
    lam = LAMBDA_SINGLE_STATE
    s = PocCoaxialRotor(k=k, h=h, spacing=d, flapping=FLAP if flap else None).system()
    n = s.n_states
    x, xd, c, T, u = np.array(sig[:n]), np.array(sig[6 : 6 + n]), np.array(sig[12:13]), np.array(sig[13:14]), np.array(sig[14:16])
    e = math.exp(-lam * d)
    V_LU = xd[0] + c[0] - e * T[0]
    bd_U, bd_L = (x[3], x[5]) if flap else (0.0, 0.0)
    expect = {"V_UU": x[0], "V_UL": e * x[1], "V_LL": x[1], "V_LU": V_LU, "V_U": x[0] + e * x[1], "V_L": x[1] + V_LU,
              "F_U": u[0] - k * x[0] - h * e * x[1] - bd_U, "F_L": u[1] - k * x[1] - h * V_LU - bd_L}  # fmt: skip
    for name, val in expect.items():
        assert s.evaluate_output(name, x, xd, c, T, u)[0, 0] == pytest.approx(val, rel=1e-12, abs=1e-12), name


@settings(max_examples=25, deadline=None)
@given(k=st.floats(0.0, 4.0), depth=st.floats(0.05, 6.0), lam=st.floats(0.5, 4.0), gamma=st.floats(1.0, 12.0),
       p2=st.floats(0.8, 1.6), flap=st.booleans())  # fmt: skip
def test_single_rotor_system_is_eqs_3_11_to_3_15(k, depth, lam, gamma, p2, flap):
    """α* = λ(F − α), F = θ − kα (− ḃ), b** = (γ/8)F − p²b, −δ* + λδ = λF, V_B = α(t−d) + c − e^{−λd}δ_T."""
    s = PocSingleRotor(k=k, lam=lam, depth=depth, flapping=Flapping(gamma, p2) if flap else None).system()
    n = 3 if flap else 1
    G = np.zeros(n)
    G[0] = -k
    if flap:
        G[2] = -1.0
    A = np.zeros((n, n))
    A[0] = lam * G
    A[0, 0] -= lam
    B = np.zeros((n, 1))
    B[0, 0] = lam
    if flap:
        A[1, 2] = 1.0
        A[2] = gamma / 8 * G
        A[2, 1] -= p2
        B[2, 0] = gamma / 8
    np.testing.assert_allclose(s.A, A, rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(s.B, B, rtol=1e-13, atol=1e-300)
    assert not np.any(s.A_delay) and not np.any(s.E_costate) and not np.any(s.E_terminal)
    np.testing.assert_allclose(s.window.state_map, [G], rtol=1e-13, atol=1e-300)
    np.testing.assert_allclose(s.window.input_map, [[1.0]])
    assert s.window.generator[0, 0] == lam and s.window.forcing[0, 0] == lam and s.delay == depth
    x, xd, c, T, u = np.arange(1.0, n + 1) * 0.3, np.arange(1.0, n + 1) * -0.7, np.array([0.45]), np.array([-0.25]), np.array([1.3])
    assert s.evaluate_output("V_below", x, xd, c, T, u)[0, 0] == pytest.approx(xd[0] + c[0] - math.exp(-lam * depth) * T[0], rel=1e-13)
    assert s.evaluate_output("F_U", x, xd, c, T, u)[0, 0] == pytest.approx(u[0] + G @ x, rel=1e-13)
    assert s.evaluate_output("V_U", x, xd, c, T, u)[0, 0] == x[0]


def test_single_rotor_steady_state_with_flapping():
    """α = θ/(k+1), δ = θ/(k+1) (3.43), b = (γ/8)F/p² with F = θ/(k+1)."""
    k, th, g, p2 = K1, THETA1, 6.5, 1.21
    s = PocSingleRotor(k=k, depth=0.7, flapping=Flapping(g, p2)).system()
    ss = steady_state(s, [th])
    F = th / (k + 1)
    np.testing.assert_allclose(ss.x, [F, g / 8 * F / p2, 0.0], rtol=1e-13, atol=1e-16)
    assert ss.terminal[0] == pytest.approx(F, rel=1e-13) and ss.costate[0] == pytest.approx(F, rel=1e-13)
    zero = steady_state(s, [th], terminal="zero")  # c = (1 − e^{−λd})F with δ_T = 0; α does not feel it
    assert zero.costate[0] == pytest.approx((1 - math.exp(-s.window.generator[0, 0] * 0.7)) * F, rel=1e-13)
    assert zero.x[0] == pytest.approx(F, rel=1e-13)


def _delta_334(t, k, th, lam):
    """Eq. 3.34 written out: 2θ/(k+2) e^{λt} before the step, θ/(k+1) + θk/((k+1)(k+2)) e^{−(k+1)λt} after."""
    t = np.asarray(t, dtype=float)
    return np.where(t < 0, 2 * th / (k + 2) * np.exp(lam * np.minimum(t, 0)),
                    th / (k + 1) + th * k / ((k + 1) * (k + 2)) * np.exp(-(k + 1) * lam * np.maximum(t, 0)))  # fmt: skip


def _alpha_333(t, k, th, lam):
    t = np.asarray(t, dtype=float)
    return np.where(t > 0, th / (k + 1) * (1 - np.exp(-(k + 1) * lam * np.maximum(t, 0))), 0.0)


def test_closed_form_solver_returns_the_signals_of_eqs_3_33_and_3_34():
    k, th, lam, d, dT = K1, THETA1, 2.3, 0.9, 0.37
    m = PocSingleRotor(k=k, lam=lam, depth=d)
    s = m.system()
    tr = solve(s, inputs=Step((th,)), terminal=[dT], method="closed-form", dt=0.05, t_end=3.0, model=m)
    t = 0.05 * np.arange(61)
    np.testing.assert_allclose(tr.t, t, rtol=1e-15)
    np.testing.assert_allclose(tr.x[:, 0], _alpha_333(t, k, th, lam), rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(tr.x_delay[:, 0], _alpha_333(t - d, k, th, lam), rtol=1e-13, atol=1e-16)
    c = _delta_334(t - d, k, th, lam) + math.exp(-lam * d) * (dT - _delta_334(t, k, th, lam))
    np.testing.assert_allclose(tr.costate[:, 0], c, rtol=1e-13)
    np.testing.assert_array_equal(tr.u[:, 0], np.full(61, th))  # the pitch is on from t = 0
    np.testing.assert_array_equal(tr.terminal, [dT])
    assert tr.method == "closed-form"
    # and the time-marching reference agrees (RK4 at dt = 0.05: measured 1.77e-5 in x, 1.63e-5 in c)
    mr = solve(s, inputs=Step((th,)), terminal=[dT], method="march", dt=0.05, t_end=3.0)
    assert np.abs(mr.x - tr.x).max() < 2.7e-5 and np.abs(mr.costate - tr.costate).max() < 2.5e-5
    # the windowed profile at any lag: δ(t − s | t) = δ(t − s) + e^{−λs}(δ_T − δ(t))
    lags = np.array([0.0, 0.3, 0.9, 2.5])
    prof = m.closed_form_profile(2.0, th, dT, lags)
    np.testing.assert_allclose(prof, _delta_334(2.0 - lags, k, th, lam) + np.exp(-lam * lags) * (dT - _delta_334(2.0, k, th, lam)), rtol=1e-13)
    assert prof[0] == pytest.approx(dT, rel=1e-14)


def test_closed_form_is_refused_with_flapping_or_without_a_model():
    with pytest.raises(ValueError, match="flapping"):
        PocSingleRotor(flapping=FLAP).closed_form(np.array([1.0]), 1.0)
    s = PocSingleRotor().system()
    with pytest.raises(ValueError, match="closed-form"):
        solve(s, inputs=Step((1.0,)), terminal=[0.0], method="closed-form", dt=0.1, t_end=1.0)


# ---- mutation-check kills (docs/testing.md) -----------------------------------------------------
def test_single_rotor_velocity_outputs_are_its_own_state():
    """V_U = V_UU = α (eq. 3.10 at the disk, Φ(0) = 1): the single rotor names both, as the coaxial one does."""
    s = PocSingleRotor(k=K1, depth=0.7).system()
    x, xd, c, T, u = np.array([0.37]), np.array([-0.6]), np.array([0.45]), np.array([-0.25]), np.array([1.3])
    for name in ("V_U", "V_UU"):
        assert s.evaluate_output(name, x, xd, c, T, u)[0, 0] == 0.37, name
    assert set(s.outputs) == {"V_U", "V_UU", "V_below", "F_U"}


def test_closed_form_refusal_names_the_equations():
    with pytest.raises(ValueError, match=r"^the closed form \(eqs\. 3\.33-3\.34\) has no flapping$"):
        PocSingleRotor(flapping=FLAP).closed_form(np.array([1.0]), 1.0)


def test_closed_form_far_from_the_step_has_no_overflow():
    """|t| = 1000: e^{λt} before the step would overflow if evaluated at t > 0; eqs. 3.33-3.34's limits."""
    k, th = K1, THETA1
    m = PocSingleRotor(k=k)
    with np.errstate(all="raise"):  # an overflow anywhere (np.where evaluates both branches) fails
        with np.errstate(under="ignore"):
            cf = m.closed_form(np.array([-1000.0, 1000.0]), th)
    assert cf["delta"][0] == 0.0 and cf["alpha"][0] == 0.0
    assert cf["alpha"][1] == pytest.approx(th / (k + 1), rel=1e-15) and cf["delta"][1] == pytest.approx(th / (k + 1), rel=1e-15)


def test_closed_form_trajectory_before_the_step_and_with_a_scalar_terminal():
    """Before t = 0 the pitch is off (u = 0, α = 0) and δ = 2θ/(k+2) e^{λt} (eq. 3.34); integer times
    give a float grid, and a scalar δ_T is accepted as the one co-state's terminal value."""
    k, th, lam, d, dT = K1, THETA1, 2.3, 0.9, 0.37
    m = PocSingleRotor(k=k, lam=lam, depth=d)
    t = [-3, -2, -1, 0, 1, 2]
    tr = m.closed_form_trajectory(t, th, dT)
    assert tr.t.dtype == np.float64
    tt = np.array(t, dtype=float)
    np.testing.assert_array_equal(tr.u[:, 0], [0.0, 0.0, 0.0, th, th, th])
    np.testing.assert_allclose(tr.x[:, 0], _alpha_333(tt, k, th, lam), rtol=1e-13, atol=1e-16)
    c = _delta_334(tt - d, k, th, lam) + math.exp(-lam * d) * (dT - _delta_334(tt, k, th, lam))
    np.testing.assert_allclose(tr.costate[:, 0], c, rtol=1e-13)
    np.testing.assert_array_equal(tr.terminal, [dT])


@pytest.mark.parametrize("flap", [False, True])
def test_poc_systems_label_their_signals(flap):
    """The one co-state is the upper rotor's δ_U (eq. 3.14/3.20); inputs are the rotors' pitches."""
    fl = FLAP if flap else None
    single = PocSingleRotor(k=K1, flapping=fl).system()
    coax = PocCoaxialRotor(k=K_POC, h=H_POC, flapping=fl).system()
    assert single.costate_labels == coax.costate_labels == ("delta_U",)
    assert single.input_labels == ("theta_U",) and coax.input_labels == ("theta_U", "theta_L")
    assert single.state_labels == ("alpha_U",) + (("b_U", "bdot_U") if flap else ())
