"""Chapter 4 assembly against references derived by hand from the printed equations (issue 15).

One state: every matrix of the delay system, the load-sharing trim and the steady flapping in
closed form (eqs. 4.12-4.17, 4.46-4.64, D.20-D.39 with the errata of docs/errata.md), with the
coupling integrals of that state computed here from elementary functions (tests/oracles.py).
N states: the steady equations D.25-D.29 (v-corrected, the pressure projection, the co-state
S) solved directly for τ and the pitch (D.34-D.39), from the verified Appendix B-C matrices.

Parameters are chosen so that no two of them coincide (σ ≠ a/…, γ/2 ≠ p², v ≠ 1, d ≠ d̄,
θ_U ≠ θ_L, stations off the axis and the rim): a swapped or dropped term changes a number.
"""

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from coaxflow.basis import InflowBasis
from coaxflow.coupling import coupling
from coaxflow.matrices import galerkin
from coaxflow.models.infinite import InfiniteBladeCoaxial, Stations
from coaxflow.models.poc import Flapping
from coaxflow.system import steady_state
from coaxflow.trim import pitch_for_loads
from tests.oracles import A1, B1, BT1, C1, CT1, LAM1, OneState, off_shape1, pbar1

SIGMA, A_SLOPE, V, D = 0.09, 5.9, 0.13, 0.35
FLAP = Flapping(lock_number=6.2, p_squared=1.15)
R = (0.0, 0.45, 0.85)


class _Trim:
    def __init__(self, C_T):
        self.C_T = C_T


def _one_state_blocks(*, sigma, a, v, d, flap):
    """ẋ = A x + A_d x(t−d̄) + E c + E_T δ_T + B u for x = (α_U, α_L, b_U, ḃ_U, b_L, ḃ_L), by hand.

    τ_U = κ(Aθ_U − Bα_U − Cα_L − Aḃ_U)                         (4.46, 4.62)
    τ_L = κ(Aθ_L − Bα_L − Bα_U(t−d̄) − Bc + Cδ_T − Aḃ_L)          (4.47, 4.63)
    α* = −vλα + λτ                                               (4.48-4.49 with M⁻¹D, errata)
    ḃ* = −p²b + (γ/2)(θ/4 − B̃α_own − C̃α_other − ḃ/4)            (4.56)
    ḃ_L* = −p²b_L + (γ/2)(θ_L/4 − B̃α_L − B̃α_U(t−d̄) − B̃c + C̃δ_T − ḃ_L/4)   (4.57)
    −δ* + vλδ = λτ_U  (S = 1 for n = 1)                          (4.64)
    """
    k, lam, C, Ct = sigma * a / 8.0, LAM1, C1(d), CT1(d)
    n = 6 if flap else 2
    A, Ad, E, ET, B = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, 1)), np.zeros((n, 1)), np.zeros((n, 2))
    A[0, 0], A[0, 1], B[0, 0] = -v * lam - lam * k * B1, -lam * k * C, lam * k * A1
    A[1, 1], Ad[1, 0], E[1, 0], ET[1, 0], B[1, 1] = -v * lam - lam * k * B1, -lam * k * B1, -lam * k * B1, lam * k * C, lam * k * A1
    G = np.zeros((1, n))
    G[0, 0], G[0, 1] = -k * B1, -k * C
    if flap:
        g2, p2 = flap.lock_number / 2.0, flap.p_squared
        A[0, 3] = A[1, 5] = -lam * k * A1
        G[0, 3] = -k * A1
        A[2, 3] = 1.0
        A[3, 0], A[3, 1], A[3, 2], A[3, 3], B[3, 0] = -g2 * BT1, -g2 * Ct, -p2, -g2 / 4.0, g2 / 4.0
        A[4, 5] = 1.0
        A[5, 1], A[5, 4], A[5, 5], B[5, 1] = -g2 * BT1, -p2, -g2 / 4.0, g2 / 4.0
        Ad[5, 0], E[5, 0], ET[5, 0] = -g2 * BT1, -g2 * BT1, g2 * Ct
    return {"A": A, "A_delay": Ad, "E_costate": E, "E_terminal": ET, "B": B, "state_map": G,
            "input_map": np.array([[k * A1, 0.0]]), "generator": np.array([[v * lam]]), "forcing": np.array([[lam]])}  # fmt: skip


@pytest.mark.parametrize("flapping", [None, FLAP], ids=["rigid", "flapping"])
def test_one_state_system_is_the_hand_derived_one(flapping):
    s = InfiniteBladeCoaxial(states=1, sigma=SIGMA, lift_slope=A_SLOPE, freestream=V, spacing=D, flapping=flapping,
                             stations=Stations(r=R)).system()  # fmt: skip
    ref = _one_state_blocks(sigma=SIGMA, a=A_SLOPE, v=V, d=D, flap=flapping)
    for name in ("A", "A_delay", "E_costate", "E_terminal", "B"):
        np.testing.assert_allclose(getattr(s, name), ref[name], rtol=1e-12, atol=1e-14, err_msg=name)
    for name in ("state_map", "input_map", "generator", "forcing"):
        np.testing.assert_allclose(getattr(s.window, name), ref[name], rtol=1e-12, atol=1e-14, err_msg=name)
    assert s.delay == pytest.approx(D / V, rel=1e-15)  # d̄ = d/v (decision 3)
    assert s.state_labels[:2] == ("alpha_U[c0_1]", "alpha_L[c0_1]")
    assert s.input_labels == ("theta_U", "theta_L") and s.costate_labels == ("delta_U[c0_1]",)
    if flapping:
        assert s.state_labels[2:] == ("b_U", "bdot_U", "b_L", "bdot_L")


def test_one_state_velocities_are_the_shape_functions():
    """Eqs. 4.12-4.17 (4.17 with δ_U and the minus sign): V at each station from arbitrary signals."""
    s = InfiniteBladeCoaxial(states=1, sigma=SIGMA, lift_slope=A_SLOPE, freestream=V, spacing=D, stations=Stations(r=R)).system()
    x, xd, c, T, u = np.array([0.7, -0.3]), np.array([0.25, 0.9]), np.array([0.4]), np.array([-0.6]), np.array([0.11, 0.07])
    on = np.array([pbar1(math.sqrt(1 - r * r)) for r in R])
    off = np.array([off_shape1(r, D) for r in R])
    expect = {
        "V_UU": on * x[0], "V_LL": on * x[1], "V_UL": off * x[1],
        "V_LU": on * xd[0] + on * c[0] - off * T[0],
    }  # fmt: skip
    expect["V_U"] = expect["V_UU"] + expect["V_UL"]
    expect["V_L"] = expect["V_LL"] + expect["V_LU"]
    for name, val in expect.items():
        got = s.evaluate_output(name, x, xd, c, T, u)[0]
        np.testing.assert_allclose(got, val, rtol=1e-12, atol=1e-15, err_msg=name)
    k = SIGMA * A_SLOPE / 8
    tau_U = k * (A1 * u[0] - B1 * x[0] - C1(D) * x[1])
    tau_L = k * (A1 * u[1] - B1 * x[1] - B1 * xd[0] - B1 * c[0] + C1(D) * T[0])
    assert s.evaluate_output("tau_U", x, xd, c, T, u)[0, 0] == pytest.approx(tau_U, rel=1e-12)
    assert s.evaluate_output("tau_L", x, xd, c, T, u)[0, 0] == pytest.approx(tau_L, rel=1e-12)


@pytest.mark.parametrize("terminal", ["steady", "zero"])
@pytest.mark.parametrize(
    "sigma, a, v, d, C_T",
    [(0.1, 5.73, 0.1, 0.2, 0.01), (0.07, 6.3, 0.21, 0.8, 0.006), (0.12, 5.1, 0.05, 2.5, 0.013)],
)
def test_one_state_trim_and_steady_flapping_in_closed_form(sigma, a, v, d, C_T, terminal):
    """With α = τ*/v:  θ_U = (τ*/κ + Bα + Cα)/A,  θ_L = (τ*/κ + 2Bα + Bc − Cδ_T)/A,  b from 4.56-4.57.

    (c = δ_T = α with steady terminal values; c = (1 − e^{−λd})α, δ_T = 0 with zero ones.)  With
    steady terminal values θ_U + θ_L does not depend on C, like Table 3-1's θ_U + θ_L = 3.00.
    """
    m = InfiniteBladeCoaxial(states=1, sigma=sigma, lift_slope=a, freestream=v, spacing=d, flapping=FLAP)
    s = m.system()
    tr = pitch_for_loads(s, m.load_targets(_Trim(C_T)), terminal=terminal)
    ref = OneState(sigma=sigma, lift_slope=a, freestream=v, spacing=d, C_T=C_T)
    np.testing.assert_allclose(tr.pitch, ref.pitch(terminal), rtol=1e-11)
    b_U, b_L = ref.steady_flapping(FLAP.lock_number, FLAP.p_squared, terminal)
    x = tr.steady.x
    assert x[2] == pytest.approx(b_U, rel=1e-11) and x[4] == pytest.approx(b_L, rel=1e-11)
    assert np.abs(x[[3, 5]]).max() < 1e-14  # ḃ = 0
    tau = math.sqrt(3) / 4 * C_T
    assert x[0] == pytest.approx(tau / v, rel=1e-12) and x[1] == pytest.approx(tau / v, rel=1e-12)
    dT = tau / v if terminal == "steady" else 0.0
    assert tr.steady.terminal[0] == pytest.approx(dT, rel=1e-12, abs=1e-15)


def test_printed_d30_without_v_would_give_other_pitch():
    """D.30-D.32 as printed (no 1/v in the load feedback) vs the v-corrected 4.66: they agree only at v = 1."""
    ref = OneState(sigma=0.1, lift_slope=5.73, freestream=0.1, spacing=0.2, C_T=0.01)
    k, t, C = ref.kappa, ref.tau, C1(0.2)
    printed = (t / k + (B1 + C) * t) / A1  # α = τ (v = 1) in D.27
    m = InfiniteBladeCoaxial(states=1, spacing=0.2)
    tr = pitch_for_loads(m.system(), m.load_targets(_Trim(0.01)))
    assert abs(tr.pitch[0] - printed) > 0.1 * tr.pitch[0]
    assert tr.pitch[0] == pytest.approx(ref.pitch()[0], rel=1e-12)


# ---- N states: the steady equations of App. D.2 solved directly --------------------------------
def _steady_reference(N, d, v, sigma, a, theta, terminal):
    """τ_U, τ_L, α, c, δ_T from D.25-D.29 with α = τ/v (4.48 with α* = 0), δ = Sτ_U/v (4.64),
    c = e^{−Λd}δ_T + (I − e^{−Λd})Sτ_U/v (the window of a constant load, d̄ = d/v)."""
    b = InflowBasis(0, N)
    cp, Lam = coupling(b, d), galerkin(b).inflow_operator()
    P = np.diag(b.pressure_mask.astype(float))
    S = np.diag(b.adjoint_diagonal)
    k = sigma * a / 8
    I = np.eye(N)
    Phi = scipy.linalg.expm(-Lam * d)
    T_of = (S / v) if terminal == "steady" else np.zeros((N, N))  # δ_T = T_of τ_U
    c_of = Phi @ T_of + (I - Phi) @ S / v  # c = c_of τ_U
    # unknowns τ_U, τ_L:  τ_U = kP(Aθ_U − Bτ_U/v − Cτ_L/v),  τ_L = kP(Aθ_L − Bτ_L/v − Bτ_U/v − B c + C δ_T)
    F = np.block([[I + k * P @ cp.B / v, k * P @ cp.C / v],
                  [k * P @ (cp.B / v + cp.B @ c_of - cp.C @ T_of), I + k * P @ cp.B / v]])  # fmt: skip
    G = np.block([[k * (P @ cp.A)[:, None], np.zeros((N, 1))], [np.zeros((N, 1)), k * (P @ cp.A)[:, None]]])
    tau = np.linalg.solve(F, G @ np.asarray(theta, dtype=float))
    tU, tL = tau[:N], tau[N:]
    return {"F": F, "G": G, "tau_U": tU, "tau_L": tL, "c": c_of @ tU, "T": T_of @ tU, "cp": cp}


@pytest.mark.parametrize("terminal", ["steady", "zero"])
@pytest.mark.parametrize("N, d", [(2, 0.2), (4, 0.6), (6, 1.3)])
def test_n_state_steady_state_and_trim_follow_appendix_d(N, d, terminal):
    v, sigma, a, C_T = 0.12, 0.085, 6.05, 0.009
    fl = Flapping(lock_number=6.2, p_squared=1.15)
    m = InfiniteBladeCoaxial(states=N, sigma=sigma, lift_slope=a, freestream=v, spacing=d, flapping=fl)
    s = m.system()
    theta = (0.21, 0.26)
    ref = _steady_reference(N, d, v, sigma, a, theta, terminal)
    ss = steady_state(s, theta, terminal=terminal)
    np.testing.assert_allclose(ss.x[:N], ref["tau_U"] / v, rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(ss.x[N : 2 * N], ref["tau_L"] / v, rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(ss.costate, ref["c"], rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(ss.terminal, ref["T"], rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(ss.output(s, "tau_U"), ref["tau_U"], rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(ss.output(s, "tau_L"), ref["tau_L"], rtol=1e-9, atol=1e-13)
    # steady flapping, 4.56-4.57: b = (γ/2p²)(θ/4 − B̃ᵀα_own − C̃ᵀα_other …)
    cp, g = ref["cp"], fl.lock_number / (2 * fl.p_squared)
    aU, aL = ref["tau_U"] / v, ref["tau_L"] / v
    b_U = g * (theta[0] / 4 - cp.Bt @ aU - cp.Ct @ aL)
    b_L = g * (theta[1] / 4 - cp.Bt @ aL - cp.Bt @ aU - cp.Bt @ ref["c"] + cp.Ct @ ref["T"])
    assert ss.x[2 * N] == pytest.approx(b_U, rel=1e-9) and ss.x[2 * N + 2] == pytest.approx(b_L, rel=1e-9)
    # the load-sharing trim of D.36-D.39: θ = H⁻¹ (τ*, τ*), H the τ₁ rows of F⁻¹G
    H = np.linalg.solve(ref["F"], ref["G"])[[0, N]]
    goal = math.sqrt(3) / 4 * C_T
    tr = pitch_for_loads(s, m.load_targets(_Trim(C_T)), terminal=terminal)
    np.testing.assert_allclose(tr.pitch, np.linalg.solve(H, [goal, goal]), rtol=1e-9)


@settings(max_examples=12, deadline=None)
@given(
    d=st.floats(0.05, 3.0), v=st.floats(0.03, 1.5), sigma=st.floats(0.03, 0.2), a=st.floats(4.0, 7.0),
    C_T=st.floats(0.002, 0.015), gamma=st.floats(2.0, 12.0), p2=st.floats(1.0, 1.3),
)
def test_one_state_trim_property(d, v, sigma, a, C_T, gamma, p2):
    """The closed form over the parameter space (distinct values of every parameter)."""
    m = InfiniteBladeCoaxial(states=1, sigma=sigma, lift_slope=a, freestream=v, spacing=d, flapping=Flapping(gamma, p2))
    tr = pitch_for_loads(m.system(), m.load_targets(_Trim(C_T)))
    ref = OneState(sigma=sigma, lift_slope=a, freestream=v, spacing=d, C_T=C_T)
    np.testing.assert_allclose(tr.pitch, ref.pitch(), rtol=1e-10)
    b_U, b_L = ref.steady_flapping(gamma, p2)
    np.testing.assert_allclose(tr.steady.x[[2, 4]], [b_U, b_L], rtol=1e-9, atol=1e-13)
