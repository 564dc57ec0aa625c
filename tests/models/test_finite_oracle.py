"""Chapter 5 assembly in closed form where it exists (issue 15): M = 0 and M = 1, one state each.

harmonics = 0: the trim and every blade's steady flapping equal the one-state Chapter 4 closed
form (tests/oracles.py), with the climb term −ηA₂ of 5.31 and −η/3 of 5.47, and with the μ²/2·A₃
pitch term that survives the blade average of an edgewise rotor.

harmonics = 1, Q = 3 blades, hover: over three equally spaced blades Σcos ψ_q = Σsin ψ_q =
Σcos ψ_q sin ψ_q = 0 and Σcos² = Σsin² = 3/2, so every blade sum of eqs. 5.31-5.32, 5.47-5.48
is a constant: the system is time-invariant and every matrix is written out here by hand from
the printed equations (with the adjoint azimuth ψ* = ψ + π of 5.30 for the co-state terms, the
factors σa/8Q for m = 0 and σa/4Q for m ≥ 1 of 5.7-5.8, and the multiblade coordinates
b_q = z₀ + z_c cos ψ_q + z_s sin ψ_q differentiated along ψ_q = ±t + 2π(q−1)/Q).  The first
harmonic's shape P̄₂¹, Q̄₂¹ and its integrals are elementary (tests/oracles.py).
"""

import math
import warnings

import numpy as np
import pytest

from coaxflow.models.finite import FiniteBladeCoaxial, SkewedWakeWarning
from coaxflow.models.infinite import Stations
from coaxflow.models.poc import Flapping
from coaxflow.trim import operating_point, pitch_for_loads
from tests.oracles import (
    A1, A2_1, A21, B1, B21, BT1, BT21, C1, C21, CT1, CT21, LAM1, LAM21, OneState, off_shape1, off_shape21, pbar1, pbar21,
)

SIGMA, A_SLOPE, V, D, ETA = 0.09, 5.9, 0.13, 0.35, 0.04
FLAP = Flapping(lock_number=6.2, p_squared=1.15)


class _Trim:
    def __init__(self, C_T):
        self.C_T = C_T


def _quiet(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkewedWakeWarning)
        m = FiniteBladeCoaxial(**({"skew": "off"} | kw))  # the printed μ terms (the oracles' model)
        return m, m.system()


# ---- harmonics = 0 -----------------------------------------------------------------------------
@pytest.mark.parametrize("blades", [3, 4])
@pytest.mark.parametrize("climb", [0.0, 0.06])
def test_no_harmonics_trim_and_blade_flapping_in_closed_form(blades, climb):
    sigma, a, v, d, C_T = 0.085, 6.05, 0.12, 0.45, 0.008
    m, s = _quiet(blades=blades, harmonics=0, states=1, sigma=sigma, lift_slope=a, freestream=v, spacing=d,
                  climb=climb, flapping=FLAP)  # fmt: skip
    tr = pitch_for_loads(s, m.load_targets(_Trim(C_T)))
    ref = OneState(sigma=sigma, lift_slope=a, freestream=v, spacing=d, C_T=C_T, climb=climb)
    np.testing.assert_allclose(tr.pitch, ref.pitch(), rtol=1e-11)
    b_U, b_L = ref.steady_flapping(FLAP.lock_number, FLAP.p_squared)
    u = s.full_input(tr.pitch)
    ss = operating_point(s, u)
    for X, b in (("U", b_U), ("L", b_L)):
        t = np.array([0.0, 0.7, 2.1])
        tile = lambda v: np.tile(v, (t.size, 1))  # noqa: E731
        blade = s.evaluate_output(f"b_{X}", tile(ss.x), tile(ss.x), tile(ss.costate), ss.terminal, tile(ss.u), t=t)
        np.testing.assert_allclose(blade, np.full((t.size, blades), b), rtol=1e-10)  # every blade alike, at any time
        z = ss.x[[i for i, lab in enumerate(s.state_labels) if lab.startswith(f"z_{X}[")]]
        assert z[0] == pytest.approx(b, rel=1e-10)  # collective
        assert np.abs(z[1:]).max() < 1e-14  # cyclic (and differential) flapping: none in axial flow
    assert tr.steady.output(s, "C_T_U")[0] == pytest.approx(C_T, rel=1e-12)
    assert tr.steady.output(s, "C_T_L")[0] == pytest.approx(C_T, rel=1e-12)


@pytest.mark.parametrize("mu", [0.15, 0.3])
def test_edgewise_rigid_rotor_trim_keeps_the_mean_pitch_term(mu):
    """Q = 3, M = 0, rigid: the blade sums of 5.31 leave (A + μ²A₃/2)θ − A₂η − Bα − Cα_other
    (Σ sin ψ_q = 0, Σ sin² ψ_q = 3/2), a constant system whose trim is the closed form."""
    sigma, a, v, d, C_T, climb = 0.1, 5.73, 0.1, 0.3, 0.01, 0.05
    m, s = _quiet(blades=3, harmonics=0, states=1, sigma=sigma, lift_slope=a, freestream=v, spacing=d, climb=climb,
                  advance_ratio=mu)  # fmt: skip
    assert not s.is_periodic
    tr = pitch_for_loads(s, m.load_targets(_Trim(C_T)))
    ref = OneState(sigma=sigma, lift_slope=a, freestream=v, spacing=d, C_T=C_T, climb=climb, advance_ratio=mu)
    np.testing.assert_allclose(tr.pitch, ref.pitch(), rtol=1e-11)


# ---- harmonics = 1, three blades, hover ---------------------------------------------------------
class _Rows:
    """Rows of a linear map of (x, x(t−d̄), c, δ_T, u) written entry by entry."""

    def __init__(self, n, nc, p, rows):
        self.b = {k: np.zeros((rows, w)) for k, w in (("x", n), ("xd", n), ("c", nc), ("T", nc), ("u", p))}


def _m1_blocks(*, sigma, a, v, d, flap):
    """The M = 1, N = 1, Q = 3 hover system by hand (see the module docstring).

    States per rotor: α = (α₁⁰, α₂¹ᶜ, β₂¹); flapping (z₀, z_c, z_s) and rates; co-states
    (δ₁⁰, δ₂¹ᶜ, ε₂¹); inputs (θ_U, θ_L, η).  σ_X = dψ/dt = +1 (upper), −1 (lower).
    Loads (κ₀ = σa/8; κ₁/Q·Σcos² = σa/4·1/2 = σa/8 as well):
      τ⁰ = κ₀[A⁰θ − A₂⁰η − B⁰ own⁰ − C⁰ off⁰ − A⁰ż₀]
      τᶜ = κ₀[−B¹ ownᶜ − C¹ offᶜ − A¹(ż_c + σ z_s)],   τˢ = κ₀[−B¹ ownˢ − C¹ offˢ − A¹(ż_s − σ z_c)]
    own_U = α_U, off_U = α_L;  own_L = α_L + α_U(t−d̄) + (−1)^m c,  off_L = −(−1)^m δ_T  (ψ*, 4.17).
    Flapping (b̈_q + p²b_q = (γ/2)[θ/4 − η/3 − B̃·own(ψ_q) − C̃·off(ψ_q) − ḃ_q/4] projected on 1, cos, sin):
      z̈₀ = −p²z₀ + (γ/2)[θ/4 − η/3 − B̃⁰own⁰ − C̃⁰off⁰ − ż₀/4]
      z̈_c = −(p²−1)z_c − 2σż_s + (γ/2)[−B̃¹ownᶜ − C̃¹offᶜ − (ż_c + σz_s)/4]
      z̈_s = −(p²−1)z_s + 2σż_c + (γ/2)[−B̃¹ownˢ − C̃¹offˢ − (ż_s − σz_c)/4]
    Inflow α* = −vΛα + Λτ, Λ = diag(2π/3, 6π/5, 6π/5); co-states −δ* + vΛδ = ΛSτ_U, S = diag(1, −1, −1).
    """
    n = 6 + (12 if flap else 0)
    k0 = sigma * a / 8.0
    C0, C_1, Ct0, Ct1 = C1(d), C21(d), CT1(d), CT21(d)
    lam = np.array([LAM1, LAM21, LAM21])
    adj = np.array([1.0, -1.0, -1.0])  # (−1)^m
    idx = {"U": {"a": [0, 1, 2], "z": [6, 7, 8], "zd": [9, 10, 11], "th": 0, "sig": 1.0},
           "L": {"a": [3, 4, 5], "z": [12, 13, 14], "zd": [15, 16, 17], "th": 1, "sig": -1.0}}  # fmt: skip

    rows = _Rows(n, 3, 3, n)
    tau = {X: _Rows(n, 3, 3, 3) for X in ("U", "L")}
    acc = {X: _Rows(n, 3, 3, 3) for X in ("U", "L")}  # z̈ rows
    Bon, Coff = [B1, B21, B21], [C0, C_1, C_1]
    Bt, Ct = [BT1, BT21, BT21], [Ct0, Ct1, Ct1]
    g2 = flap.lock_number / 2.0 if flap else 0.0
    for X in ("U", "L"):
        ix, sg = idx[X], idx[X]["sig"]
        t, f = tau[X].b, acc[X].b
        for j in range(3):  # own and off velocity sources of component j, in load j and flapping j
            for blk, w_own, w_off in ((t, -k0 * Bon[j], -k0 * Coff[j]), (f, -g2 * Bt[j], -g2 * Ct[j])):
                if X == "U":
                    blk["x"][j, idx["U"]["a"][j]] += w_own
                    blk["x"][j, idx["L"]["a"][j]] += w_off
                else:
                    blk["x"][j, idx["L"]["a"][j]] += w_own
                    blk["xd"][j, idx["U"]["a"][j]] += w_own
                    blk["c"][j, j] += w_own * adj[j]
                    blk["T"][j, j] += -w_off * adj[j]
        t["u"][0, ix["th"]] += k0 * A1
        t["u"][0, 2] += -k0 * A2_1
        if flap:
            z0, zc, zs = ix["z"]
            d0, dc, ds = ix["zd"]
            t["x"][0, d0] += -k0 * A1
            t["x"][1, dc] += -k0 * A21
            t["x"][1, zs] += -k0 * A21 * sg
            t["x"][2, ds] += -k0 * A21
            t["x"][2, zc] += k0 * A21 * sg
            p2 = flap.p_squared
            f["u"][0, ix["th"]] += g2 / 4.0
            f["u"][0, 2] += -g2 / 3.0
            f["x"][0, z0] += -p2
            f["x"][0, d0] += -g2 / 4.0
            f["x"][1, zc] += -(p2 - 1.0)
            f["x"][1, ds] += -2.0 * sg
            f["x"][1, dc] += -g2 / 4.0
            f["x"][1, zs] += -g2 / 4.0 * sg
            f["x"][2, zs] += -(p2 - 1.0)
            f["x"][2, dc] += 2.0 * sg
            f["x"][2, ds] += -g2 / 4.0
            f["x"][2, zc] += g2 / 4.0 * sg
        for j in range(3):
            r = ix["a"][j]
            for part in ("x", "xd", "c", "T", "u"):
                rows.b[part][r] += lam[j] * t[part][j]
            rows.b["x"][r, r] += -v * lam[j]
            if flap:
                rows.b["x"][ix["z"][j], ix["zd"][j]] = 1.0
                for part in ("x", "xd", "c", "T", "u"):
                    rows.b[part][ix["zd"][j]] += f[part][j]
    out = {"A": rows.b["x"], "A_delay": rows.b["xd"], "E_costate": rows.b["c"], "E_terminal": rows.b["T"], "B": rows.b["u"],
           "state_map": tau["U"].b["x"], "input_map": tau["U"].b["u"], "generator": np.diag(v * lam),
           "forcing": np.diag(lam * np.array([1.0, -1.0, -1.0]))}  # fmt: skip
    return out, tau


@pytest.mark.parametrize("flapping", [None, FLAP], ids=["rigid", "flapping"])
def test_one_harmonic_three_blades_in_hover_is_the_hand_derived_system(flapping):
    m, s = _quiet(blades=3, harmonics=1, states=1, sigma=SIGMA, lift_slope=A_SLOPE, freestream=V, spacing=D, climb=ETA,
                  flapping=flapping)  # fmt: skip
    assert not s.is_periodic  # the blade sums leave constants only (see the module docstring)
    ref, tau = _m1_blocks(sigma=SIGMA, a=A_SLOPE, v=V, d=D, flap=flapping)
    for name in ("A", "A_delay", "E_costate", "E_terminal", "B"):
        np.testing.assert_allclose(getattr(s, name), ref[name], rtol=1e-10, atol=1e-13, err_msg=name)
    for name in ("state_map", "input_map", "generator", "forcing"):
        np.testing.assert_allclose(getattr(s.window, name), ref[name], rtol=1e-10, atol=1e-13, err_msg=name)
    assert s.delay == pytest.approx(D / V, rel=1e-15)
    assert s.fixed_inputs == {"eta": ETA} and s.controls == ("theta_U", "theta_L")
    # the loads as outputs (τ_L with the lower rotor's own signals)
    rng = np.random.default_rng(4)
    sig = [rng.normal(size=k) for k in (s.n_states, s.n_states, 3, 3, 3)]
    for X in ("U", "L"):
        b = tau[X].b
        expect = b["x"] @ sig[0] + b["xd"] @ sig[1] + b["c"] @ sig[2] + b["T"] @ sig[3] + b["u"] @ sig[4]
        np.testing.assert_allclose(s.evaluate_output(f"tau_{X}", *sig, t=np.array([0.3]))[0], expect, rtol=1e-10, atol=1e-13)


def test_one_harmonic_velocities_at_fixed_stations():
    """Eqs. 5.27-5.30: cos ψ, sin ψ factors of the first harmonic, ψ* = ψ + π in the co-state terms."""
    r, psi = (0.3, 0.75), (0.0, 50.0, 200.0)
    m, s = _quiet(blades=3, harmonics=1, states=1, spacing=D, freestream=V, stations=Stations(r, psi))
    rng = np.random.default_rng(9)
    x, xd, c, T = rng.normal(size=6), rng.normal(size=6), rng.normal(size=3), rng.normal(size=3)
    u = np.array([0.1, 0.12, 0.0])

    def on(rr, p, sign=1.0):
        nu = math.sqrt(1 - rr * rr)
        return np.array([pbar1(nu), sign * pbar21(nu) * math.cos(p), sign * pbar21(nu) * math.sin(p)])

    def off(rr, p, sign=1.0):
        return np.array([off_shape1(rr, D), sign * off_shape21(rr, D) * math.cos(p), sign * off_shape21(rr, D) * math.sin(p)])

    pts = [(rr, math.radians(p)) for rr in r for p in psi]
    expect = {
        "V_UU": [on(rr, p) @ x[:3] for rr, p in pts],
        "V_LL": [on(rr, p) @ x[3:] for rr, p in pts],
        "V_UL": [off(rr, p) @ x[3:] for rr, p in pts],
        "V_LU": [on(rr, p) @ xd[:3] + on(rr, p, -1.0) @ c - off(rr, p, -1.0) @ T for rr, p in pts],  # (−1)^m from ψ*
    }
    for name, val in expect.items():
        np.testing.assert_allclose(s.evaluate_output(name, x, xd, c, T, u, t=np.array([0.0]))[0], val, rtol=1e-12, atol=1e-14, err_msg=name)


@pytest.mark.parametrize("terminal", ["steady", "zero"])
def test_one_harmonic_trim_equals_the_one_state_closed_form(terminal):
    """In steady hover the first harmonic carries no load (Σcos ψ_q = 0), so the trim and the
    collective flapping are those of one state, and every first-harmonic state and cyclic angle is zero."""
    C_T = 0.007
    m, s = _quiet(blades=3, harmonics=1, states=1, sigma=SIGMA, lift_slope=A_SLOPE, freestream=V, spacing=D, climb=ETA,
                  flapping=FLAP)  # fmt: skip
    tr = pitch_for_loads(s, m.load_targets(_Trim(C_T)), terminal=terminal)
    ref = OneState(sigma=SIGMA, lift_slope=A_SLOPE, freestream=V, spacing=D, C_T=C_T, climb=ETA)
    np.testing.assert_allclose(tr.pitch, ref.pitch(terminal), rtol=1e-11)
    b_U, b_L = ref.steady_flapping(FLAP.lock_number, FLAP.p_squared, terminal)
    x = tr.steady.x
    assert x[6] == pytest.approx(b_U, rel=1e-10) and x[12] == pytest.approx(b_L, rel=1e-10)
    first = [1, 2, 4, 5, 7, 8, 10, 11, 13, 14, 16, 17]
    assert np.abs(x[first]).max() < 1e-14


def _shapes(model, r, psi_deg):
    """(on, on_adj, off, off_adj) read off the model's velocity maps (eqs. 5.27-5.30)."""
    c = model.velocity_maps(r, psi_deg).components
    return c["V_UU"]["alpha_U"], c["V_LU"]["delta_U"], c["V_UL"]["alpha_L"], -c["V_LU"]["delta_U_terminal"]


def test_one_harmonic_velocity_shapes_anywhere_in_closed_form():
    """velocity_maps(r, ψ) = the hand-written shapes of 5.27-5.30 at any station (cos 0 = 1,
    sin 0 = 0 at ψ = 0), and the adjoint pair at ψ* = ψ + π (first harmonic × −1)."""
    m = FiniteBladeCoaxial(blades=3, harmonics=1, states=1, spacing=D, freestream=V)
    r = np.array([0.2, 0.55, 0.9])

    def shapes(rr, p, sign):
        nu = math.sqrt(1 - rr * rr)
        return (np.array([pbar1(nu), sign * pbar21(nu) * math.cos(p), sign * pbar21(nu) * math.sin(p)]),
                np.array([off_shape1(rr, D), sign * off_shape21(rr, D) * math.cos(p), sign * off_shape21(rr, D) * math.sin(p)]))  # fmt: skip

    for got, p in ((_shapes(m, r, 0.0), 0.0), (_shapes(m, r, 65.0), math.radians(65.0))):
        on, on_adj, off, off_adj = got
        for i, rr in enumerate(r):
            (e_on, e_off), (e_on_adj, e_off_adj) = shapes(rr, p, 1.0), shapes(rr, p, -1.0)
            np.testing.assert_allclose(on[i], e_on, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(on_adj[i], e_on_adj, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(off[i], e_off, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(off_adj[i], e_off_adj, rtol=1e-12, atol=1e-14)
