"""The finite-blade coaxial rotor (Chapter 5): assembly against independent oracles, limits, symmetry.

The central oracle rebuilds the loads and the blade flapping moments from blade-element theory
(eqs. 5.12-5.20, 5.40) with the velocity the blades see taken from the shape functions
(eqs. 5.27-5.30, tested against mpmath and quadrature in tests/test_coupling.py) and integrated
over the span by quadrature: it shares neither the coupling matrices A…C̃₂ nor the model's
azimuthal bookkeeping, multiblade coordinates or scaling factors.
"""

import math
import os
import warnings

import numpy as np
import pytest

from coaxflow.config import ConfigError, parse_config
from coaxflow.coupling import off_disk_shapes, on_disk_shapes
from coaxflow.inputs import Step, WithFixed
from coaxflow.models.finite import FiniteBladeCoaxial, SkewedWakeWarning
from coaxflow.models.infinite import InfiniteBladeCoaxial, Stations
from coaxflow.models.poc import Flapping
from coaxflow.solvers import solve
from coaxflow.special import pbar_table
from coaxflow.trim import operating_point, pitch_for_loads

FLAP = Flapping(lock_number=5.0, p_squared=1.08)


class _CT:
    C_T = 0.001


def _model(**kw):
    # the printed μ terms only (skew = "off"): the oracles here are the blade-element sums of 5.31–5.48
    base = dict(blades=3, harmonics=3, states=2, sigma=0.1, lift_slope=5.73, freestream=0.1, climb=0.1, spacing=0.5, flapping=FLAP,
                skew="off")
    base.update(kw)
    return FiniteBladeCoaxial(**base)


# ------------------------------------------------------------------------------------------------
# blade-element oracle
# ------------------------------------------------------------------------------------------------
_TH, _WT = np.polynomial.legendre.leggauss(80)
_TH = 0.25 * np.pi * (_TH + 1.0)  # θ ∈ [0, π/2], r̄ = sin θ, ν = cos θ
_WT = 0.25 * np.pi * _WT
_R = np.sin(_TH)


def _blade_velocity(model, X, psi, sig):
    """Velocity (per ΩR) along the blade at azimuth ψ of rotor X from the signal vectors."""
    b = model.basis
    S = b.size
    x, xd, c, T = sig["x"], sig["xd"], sig["c"], sig["T"]
    aU, aL, aUd = x[:S], x[S : 2 * S], xd[:S]
    p = np.full_like(_R, psi)
    on = on_disk_shapes(b, _R, p)
    off = off_disk_shapes(b, _R, p, model.spacing)
    if X == "U":
        return on @ aU + off @ aL  # Eqs. (5.15), (5.27), (5.29)
    on_adj = on_disk_shapes(b, _R, p, adjoint=True)
    off_adj = off_disk_shapes(b, _R, p, model.spacing, adjoint=True)
    return on @ aL + on @ aUd + on_adj @ c - off_adj @ T  # Eqs. (5.16), (5.28), (5.30)


def _mbc_rows(model, X, q, t):
    """ψ_q and the rows T, Ṫ, T̈ of b_q = Σ_j T_j(ψ_q) z_j (the definition of the coordinates)."""
    Q = model.blades
    sgn = 1 if X == "U" else -1
    psi = sgn * (t + 2 * math.pi * (q - 1) / Q)
    T, Td, Tdd = (np.zeros(len(model.modes)) for _ in range(3))
    for j, mode in enumerate(model.modes):
        if mode == "0":
            T[j] = 1.0
        elif mode == "d":
            T[j] = (-1.0) ** (q - 1)
        else:
            k = int(mode[:-1])
            a = k * psi
            if mode.endswith("c"):
                T[j], Td[j], Tdd[j] = math.cos(a), -k * sgn * math.sin(a), -k * k * math.cos(a)
            else:
                T[j], Td[j], Tdd[j] = math.sin(a), k * sgn * math.cos(a), -k * k * math.sin(a)
    return psi, T, Td, Tdd


def _flap_of_blade(model, X, q, t, x):
    """ψ_q, b_q and ḃ_q of rotor X from the multiblade coordinates in x."""
    S = model.basis.size
    nz = len(model.modes)
    o = 2 * S + (0 if X == "U" else 2 * nz)
    z, zd = x[o : o + nz], x[o + nz : o + 2 * nz]
    psi, T, Td, _ = _mbc_rows(model, X, q, t)
    return psi, T @ z, T @ zd + Td @ z


def _blade_element(model, X, t, sig):
    """Loads τ (5.7-5.9) and flapping moments (γ/2)∫L r̄ dr̄ (5.40, 5.45-5.46) of rotor X by quadrature."""
    b = model.basis
    Q, mu = model.blades, model.advance_ratio
    eta = sig["u"][2]
    theta = sig["u"][0 if X == "U" else 1]
    tau = np.zeros(b.size)
    moments = []
    nu_r = np.cos(_TH)
    P = {m: pbar_table(m + b.states_per_harmonic, m, nu_r)[1:] for m in range(b.max_harmonic + 1)}
    for q in range(1, Q + 1):
        if model.flapping:
            psi, bq, bdq = _flap_of_blade(model, X, q, t, sig["x"])
        else:
            psi, bq, bdq = (1 if X == "U" else -1) * (t + 2 * math.pi * (q - 1) / Q), 0.0, 0.0
        w = _blade_velocity(model, X, psi, sig)
        UT = _R + mu * (1 if X == "U" else -1) * np.sin(psi)  # Eq. (5.13), mirrored for the lower rotor (errata)
        UP = eta + w + bdq * _R + bq * mu * np.cos(psi)  # Eqs. (5.14), (5.17)-(5.18)
        lift = 0.5 * (math.pi * model.sigma * model.lift_slope / Q) * (UT**2 * theta - UP * UT)  # Eq. (5.12), ac/R = πσa/Q
        for i, s in enumerate(b.states):
            if not s.is_pressure:
                continue
            Pj = P[s.m][s.n - s.m - 1]
            integral = np.sum(_WT * lift * Pj)  # ∫ L φ_j dr̄, φ_j = P̄_j/ν, dr̄ = ν dθ
            az = 1.0 if s.m == 0 else (math.cos(s.m * psi) if s.part == "c" else math.sin(s.m * psi))
            tau[i] += integral * az / (4 * math.pi if s.m == 0 else 2 * math.pi)  # Eqs. (5.7)-(5.9)
        moment = np.sum(_WT * np.cos(_TH) * _R * (UT**2 * theta - UP * UT))  # ∫₀¹ (…) r̄ dr̄
        moments.append((bq, bdq, moment))
    return tau, moments


def _random_signals(model, rng, t):
    s = model.system()
    sig = {
        "x": rng.normal(size=s.n_states) * 0.01,
        "xd": rng.normal(size=s.n_states) * 0.01,
        "c": rng.normal(size=s.n_costates) * 0.01,
        "T": rng.normal(size=s.n_costates) * 0.01,
        "u": np.array([0.17, 0.21, 0.08]),
    }
    return s, sig


def _output(s, name, t, sig):
    return s.evaluate_output(name, sig["x"], sig["xd"], sig["c"], sig["T"], sig["u"], t=np.array([t]))[0]


@pytest.mark.parametrize(
    "kw",
    [dict(), dict(blades=4, harmonics=4), dict(blades=2, harmonics=2, advance_ratio=0.2), dict(blades=3, harmonics=4, flapping=None)],
    ids=["Q3M3", "Q4M4", "Q2M2-mu0.2", "Q3M4-rigid"],
)
def test_loads_are_the_blade_element_projection_of_the_velocities(kw):
    """τ_U and τ_L (eqs. 5.31-5.32) equal the projection of the blade lift computed from the
    velocities of eqs. 5.27-5.30, for arbitrary signals, at arbitrary times (to quadrature)."""
    rng = np.random.default_rng(7)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkewedWakeWarning)
        m = _model(**kw)
        for t in (0.0, 0.37, 2.9):
            s, sig = _random_signals(m, rng, t)
            for X in ("U", "L"):
                oracle, _ = _blade_element(m, X, t, sig)
                model_tau = _output(s, f"tau_{X}", t, sig)
                np.testing.assert_allclose(model_tau, oracle, rtol=0, atol=1e-11 * (1 + np.abs(oracle).max()))


@pytest.mark.parametrize("kw", [dict(), dict(blades=4, harmonics=5), dict(blades=2, harmonics=2, advance_ratio=0.2), dict(blades=5, harmonics=2)],
                         ids=["Q3M3", "Q4M5", "Q2M2-mu0.2", "Q5M2"])  # Q = 5: cyclic modes with k = 2 (T̈ = −k²T)
def test_flapping_is_the_blade_element_moment_in_multiblade_coordinates(kw):
    """Every blade's b̈_q (rebuilt from the multiblade rows of the state equation) equals
    −p² b_q + (γ/2)∫ (U_T²θ − U_P U_T) r̄ dr̄ by quadrature (eqs. 5.40, 5.45-5.48)."""
    rng = np.random.default_rng(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkewedWakeWarning)
        m = _model(**kw)
        S, Q, nz = m.basis.size, m.blades, len(m.modes)
        for t in (0.0, 1.1):
            s, sig = _random_signals(m, rng, t)
            xdot = (s.block("A", t) @ sig["x"] + s.block("A_delay", t) @ sig["xd"] + s.block("E_costate", t) @ sig["c"]
                    + s.block("E_terminal", t) @ sig["T"] + s.block("B", t) @ sig["u"])  # fmt: skip
            for X in ("U", "L"):
                _, moments = _blade_element(m, X, t, sig)
                o = 2 * S + (0 if X == "U" else 2 * nz)
                z, zd, zdd = sig["x"][o : o + nz], sig["x"][o + nz : o + 2 * nz], xdot[o + nz : o + 2 * nz]
                for q, (bq, bdq, moment) in enumerate(moments, start=1):
                    _, T, Td, Tdd = _mbc_rows(m, X, q, t)
                    bdd = T @ zdd + 2 * Td @ zd + Tdd @ z  # b̈_q from the multiblade rows of the state equation
                    expect = -m.flapping.p_squared * bq + 0.5 * m.flapping.lock_number * moment  # Eqs. (5.40), (5.47)
                    assert bdd == pytest.approx(expect, rel=1e-10, abs=1e-12)


def test_no_harmonics_is_the_infinite_blade_model():
    """harmonics = 0 reproduces Chapter 4: same matrices (states, flapping), trim and histories."""
    fl = FiniteBladeCoaxial(blades=3, harmonics=0, states=4, spacing=0.5, flapping=FLAP, climb=0.0)
    inf = InfiniteBladeCoaxial(states=4, spacing=0.5, flapping=FLAP)
    sf, si = fl.system(), inf.system()
    assert not sf.is_periodic
    cols = list(range(8)) + [8, 11, 14, 17]  # α_U, α_L, z_U[0], ż_U[0], z_L[0], ż_L[0]
    np.testing.assert_allclose(sf.A[np.ix_(cols, cols)], si.A, atol=1e-14)
    np.testing.assert_allclose(sf.A_delay[np.ix_(cols, cols)], si.A_delay, atol=1e-14)
    np.testing.assert_allclose(sf.E_costate[cols], si.E_costate, atol=1e-14)
    np.testing.assert_allclose(sf.B[cols][:, :2], si.B, atol=1e-14)

    class _T:
        C_T = 0.01

    tf, ti = pitch_for_loads(sf, fl.load_targets(_T)), pitch_for_loads(si, inf.load_targets(_T))
    np.testing.assert_allclose(tf.pitch, ti.pitch, rtol=1e-12)
    kw = dict(terminal=ti.steady.terminal, method="fast", dt=0.05, t_end=8.0)
    rf = solve(sf, inputs=WithFixed(Step(tuple(tf.pitch)), (0.0,)), **kw)
    ri = solve(si, inputs=Step(tuple(ti.pitch)), **kw)
    np.testing.assert_allclose(rf.output(sf, "V_L"), ri.output(si, "V_L"), rtol=0, atol=1e-13)
    bl = rf.output(sf, "b_U")  # every blade flaps like the infinite-blade rotor's blade
    for q in range(3):
        np.testing.assert_allclose(bl[:, q], ri.x[:, 8], atol=1e-13)


def test_axial_flow_keeps_the_rotor_q_fold_symmetric():
    """Identical blades, collective pitch, μ = 0: harmonics that are not multiples of Q stay zero,
    V(ψ) = V(ψ + 2π/Q) and every blade flaps alike (a run crossing d̄)."""
    m = _model(blades=3, harmonics=4, spacing=0.3, stations=Stations((0.8,), (10.0, 130.0, 250.0)))
    s = m.system()
    T = s.dynamics_period
    tr = solve(s, inputs=WithFixed(Step((0.16, 0.17)), (0.1,)), terminal=np.zeros(s.n_costates), method="fast", dt=T / 40, t_end=T * 12)
    b = m.basis
    off = (b.m % 3) != 0
    S = b.size
    assert np.abs(tr.x[:, :S][:, off]).max() < 1e-14 and np.abs(tr.x[:, S : 2 * S][:, off]).max() < 1e-14
    assert np.abs(tr.x[:, :S][:, ~off]).max() > 1e-3
    for name in ("V_U", "V_L"):
        v = tr.output(s, name)
        np.testing.assert_allclose(v[:, 1], v[:, 0], atol=1e-14)
        np.testing.assert_allclose(v[:, 2], v[:, 0], atol=1e-14)
    bU = tr.output(s, "b_U")
    np.testing.assert_allclose(bU[:, 1], bU[:, 0], atol=1e-14)
    np.testing.assert_allclose(bU[:, 2], bU[:, 0], atol=1e-14)


def test_periodic_steady_state_equals_a_long_run():
    """Harmonic balance (trim) against fast marched for 40 blade periods (zero terminal values)."""
    m = _model(spacing=0.3)
    s = m.system()
    tr = pitch_for_loads(s, m.load_targets(_CT), terminal="zero")
    T = s.dynamics_period
    run = solve(s, inputs=WithFixed(Step(tuple(tr.pitch)), (0.1,)), terminal=np.zeros(s.n_costates), method="fast", dt=T / 80, t_end=40 * T)
    last = slice(-80, None)
    ref = tr.steady.output_at(s, "V_L", run.t[last])
    v = run.output(s, "V_L")[last]
    assert np.abs(v - ref).max() < 2e-6 * np.abs(ref).max()  # measured 2.6e-7 (decay of the transient + fast's error)
    # the trim meets its targets on the revolution means
    assert tr.steady.output(s, "tau_U")[m.first_pressure_state] == pytest.approx(math.sqrt(3) / 4 * _CT.C_T, rel=1e-12)
    assert tr.steady.output(s, "tau_L")[m.first_pressure_state] == pytest.approx(math.sqrt(3) / 4 * _CT.C_T, rel=1e-12)
    assert tr.steady.truncation < 1e-10


def test_fast_agrees_with_march_on_the_finite_blade_model():
    """≤ 1e-6 relative in V_L over a run that crosses d̄ (d = 0.2, d̄ = 2, fractional in steps)."""
    m = _model(spacing=0.2)
    s = m.system()
    T = s.dynamics_period
    kw = dict(inputs=WithFixed(Step((0.1605, 0.1605)), (0.1,)), terminal=np.zeros(s.n_costates), dt=T / 80, t_end=2.5 * T)
    fast, march = solve(s, method="fast", **kw), solve(s, method="march", **kw)
    vf, vm = fast.output(s, "V_L"), march.output(s, "V_L")
    assert np.abs(vf - vm).max() <= 1e-6 * np.abs(vm).max()


def test_terminal_dependence_falls_with_the_number_of_states():
    """The adjoint theorem: V_L of the periodic steady state with zero and with steady terminal
    values differ less with more states per harmonic.  Measured (Q = M = 3, d = 0.3, relative):
    3.6e-3, 4.0e-3, 4.8e-3, 1.8e-3 for N = 2, 4, 6, 10 — not monotone, as in Chapter 4
    (docs/chapter4.md), but falling overall; with M = 0: 1.3e-2, 3.7e-3, 5.8e-3, 2.6e-3."""
    diffs = []
    for N in (2, 10):
        m = _model(states=N, spacing=0.3, stations=Stations((0.6, 0.7, 0.8), (0.0,)))
        s = m.system()
        u = s.full_input((0.1605, 0.1605))
        zero, steady = operating_point(s, u, terminal="zero"), operating_point(s, u, terminal="steady")
        t = np.linspace(0, s.dynamics_period, 9)
        vz, vs = zero.output_at(s, "V_L", t), steady.output_at(s, "V_L", t)
        diffs.append(np.abs(vz - vs).max() / np.abs(vs).max())
    assert diffs[1] < diffs[0] / 1.5, diffs


def test_velocities_rebuilt_anywhere_match_the_stored_stations():
    import coaxflow
    from coaxflow.solution import velocity_profile

    cfg = parse_config({
        "model": {"kind": "finite-blade", "blades": 3, "harmonics": 3, "climb": 0.1, "spacing": 0.5},
        "trim": {"mode": "pitch", "theta_U": 0.16, "theta_L": 0.16},
        "solver": {"dt": 2 * math.pi / 3 / 20, "t_end": 2 * math.pi / 3 * 4},
        "output": {"r": [0.3, 0.8], "psi_deg": [0.0, 75.0]},
    })  # fmt: skip
    ds = coaxflow.run(cfg)
    for j, psi in enumerate((0.0, 75.0)):
        prof = velocity_profile(ds, [0.3, 0.8], psi_deg=psi)
        for name in ("V_U", "V_L", "V_LU", "V_UL"):
            np.testing.assert_allclose(prof[name].values, ds[name].values[:, :, j], atol=1e-14)


@pytest.mark.parametrize(
    "key, value, field",
    [("blades", 0, "model.blades"), ("harmonics", -1, "model.harmonics"), ("states", 20, "model.states"), ("advance_ratio", -0.1, "model.advance_ratio")],
)
def test_bad_finite_blade_input_names_the_field(key, value, field):
    cfg = {"model": {"kind": "finite-blade", key: value}, "trim": {"mode": "pitch", "theta_U": 0.1, "theta_L": 0.1}}
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        parse_config(cfg)


def test_a_dt_that_does_not_divide_the_blade_period_names_one_that_does():
    cfg = {"model": {"kind": "finite-blade"}, "trim": {"mode": "pitch", "theta_U": 0.1, "theta_L": 0.1},
           "solver": {"dt": 0.05, "t_end": 1.0}}  # fmt: skip
    # issue 28: the dt is moved to the nearest divisor of the period, saying which (no longer refused)
    from coaxflow.config import StepAdjustedWarning

    with pytest.warns(StepAdjustedWarning, match=r"using dt = T/42 = 0\.04986655006"):
        moved = parse_config(cfg)
    assert moved.solver.dt == pytest.approx(2 * np.pi / 3 / 42, rel=1e-15)


def test_edgewise_flow_warns_that_the_wake_skew_is_left_out():
    with pytest.warns(SkewedWakeWarning, match="wake skew"):
        _model(advance_ratio=0.1, harmonics=2).system()


def test_flow_below_the_upper_rotor_is_potential_flow_in_a_steady_state():
    """Steady loads of any harmonic: the adjoint-theorem velocity on the lower disk (eq. 5.30 with
    the adjoint azimuth ψ* = ψ + π and S = diag((−1)^(n+1))) equals the potential flow below a
    frozen pressure field, 2 V_UU(disk) − V_UU(image point at height d) (the velocity along a
    streamline through the disk; Φ below = −Φ at the mirror point above for pressure states)."""
    m = _model(blades=3, harmonics=4, states=4, spacing=0.7, stations=Stations((0.2, 0.55, 0.9), (0.0, 40.0, 200.0)))
    s = m.system()
    b = m.basis
    rng = np.random.default_rng(11)
    aU = np.where(b.pressure_mask, rng.normal(size=b.size), 0.0)  # steady α: pressure states only
    S = b.adjoint_diagonal
    x = np.zeros(s.n_states)
    x[: b.size] = aU
    delta = S * aU  # the steady co-state of a constant load (α = τ/v, δ = Sτ/v), and c = δ_T then
    V_LU = s.evaluate_output("V_LU", x, x, delta, delta, np.zeros(3), t=np.array([0.0]))[0]
    r, psi = m.stations.points()
    expect = 2.0 * on_disk_shapes(b, r, psi) @ aU - off_disk_shapes(b, r, psi, m.spacing) @ aU
    np.testing.assert_allclose(V_LU, expect, atol=1e-13)


def test_edgewise_flow_warning_names_the_left_out_term_and_points_at_the_caller():
    with pytest.warns(SkewedWakeWarning) as rec:
        _model(advance_ratio=0.1, harmonics=2).system()
    assert str(rec[0].message) == (
        "advance_ratio = 0.1: edgewise flow runs with the printed μ terms of eqs. 5.31-5.32 "
        "and 5.47-5.48 but without the wake skew L̃(χ) (axial-flow inflow matrices; model.skew = 'off')"
    )
    # stacklevel: the warning points at the caller, not at the model's own line (under mutmut the
    # caller is its trampoline, so the check is only that it is not finite.py itself)
    assert os.path.basename(rec[0].filename) != "finite.py"


def test_negative_advance_ratio_is_refused_by_name():
    with pytest.raises(ValueError, match=r"^advance_ratio must be >= 0$"):
        FiniteBladeCoaxial(advance_ratio=-0.01)


@pytest.mark.parametrize("kw", [dict(), dict(blades=4, harmonics=2, advance_ratio=0.15)], ids=["Q3M3", "Q4M2-mu0.15"])
def test_per_blade_flapping_outputs_follow_the_blade_azimuths(kw):
    """b_q, ḃ_q (outputs, one per blade) equal Σ_j T_j(ψ_q) z_j with the blade azimuths of eqs.
    5.10-5.11, ψ_{q,U} = t + 2π(q−1)/Q and ψ_{q,L} = −ψ_{q,U}: blade 1 at ψ = 0 at t = 0, the
    others in order (a relabelling of the blades leaves every blade sum unchanged, not these)."""
    rng = np.random.default_rng(11)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkewedWakeWarning)
        m = _model(**kw)
        for t in (0.0, 0.83):
            s, sig = _random_signals(m, rng, t)
            for X in ("U", "L"):
                expect = [_flap_of_blade(m, X, q, t, sig["x"]) for q in range(1, m.blades + 1)]
                np.testing.assert_allclose(_output(s, f"b_{X}", t, sig), [e[1] for e in expect], rtol=1e-12, atol=1e-15)
                np.testing.assert_allclose(_output(s, f"bdot_{X}", t, sig), [e[2] for e in expect], rtol=1e-12, atol=1e-15)


def test_the_assembled_coefficients_repeat_every_blade_passage():
    """Identical, equally spaced blades: every coefficient of the dynamics (and the loads) repeats
    after 2π/Q, so only harmonics that are multiples of Q survive the blade sums (eqs. 5.31-5.32,
    5.47-5.48), also in edgewise flow; per-blade outputs keep the once-per-revolution harmonics."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkewedWakeWarning)
        m = _model(advance_ratio=0.1)
        s = m.system()
    assert s.dynamics_period == pytest.approx(2 * math.pi / m.blades, rel=1e-14)
    for name in ("A", "A_delay", "E_costate", "E_terminal", "B", "tau_U.C", "tau_L.D"):
        ks = s.harmonics(name).ks
        assert len(ks) and all(k % m.blades == 0 for k in ks), name
    assert 1 in s.harmonics("b_U.C").ks
