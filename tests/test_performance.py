"""Issue 23: blade geometry, isolated rotor, momentum-consistent flow, torque and power, torque-balance trim.

Oracles are independent of the code under test: adaptive quadrature of the blade-element integrands
written in r̄, blade-element-momentum closed forms, momentum theory, and the model's own thrust output.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from typer.testing import CliRunner

import coaxflow
import coaxflow.simulation  # coaxflow.simulation.trimmed below (the package imports it lazily)
from coaxflow.basis import InflowBasis
from coaxflow.cli import app
from coaxflow.config import ConfigError, load_config, parse_config
from coaxflow.coupling import BladeGeometry, blade_rule, coupling, on_disk_integrals, theta_rule
from coaxflow.geometry import off_disk_coordinates
from coaxflow.inputs import Step, WithFixed
from coaxflow.models import build_model
from coaxflow.models.base import RotorBlades
from coaxflow.models.massflow import MassFlow, MassFlowError
from coaxflow.performance import (
    blade_element_coefficients, disk_mean_flow, operating_point, polar, steady_performance, torque_balance,
    trajectory_performance,
)
from coaxflow.solvers import solve
from coaxflow.special import pbar, qbar

EXAMPLES = Path(__file__).parents[1] / "examples"
GEOM = BladeGeometry(taper=2.5, twist=-0.15, root_cutout=0.15, tip_loss=0.95, drag=(0.011, -0.02, 0.4))


# ---- the weighted coupling integrals (generalised 4.43–4.45, 4.60–4.61, 5.33–5.44) -------------------------


def _quad_r(f, a, b):
    """∫_a^b f(r̄) dr̄ with r̄ = 1 − u² near the rim (the 1/ν weights become smooth)."""
    ua, ub = math.sqrt(1.0 - b), math.sqrt(1.0 - a)
    return quad(lambda u: 2 * u * f(1 - u * u), ua, ub, epsabs=1e-14, epsrel=1e-13, limit=400)[0]


def _phi(mn, r):
    m, n = mn
    nu = math.sqrt(1 - r * r)
    return float(pbar(n, m, nu)) / nu


def _von(mn, r):
    m, n = mn
    return float(pbar(n, m, math.sqrt(1 - r * r)))


def _voff(mn, r, d):
    m, n = mn
    nu, eta = off_disk_coordinates(r, d)
    return float(pbar(n, m, nu) * qbar(n, m, eta))


def test_weighted_coupling_integrals_are_the_blade_element_projections_with_chord_cutout_and_tip_loss():
    """Every integrand of coupling.py's table times the chord s(r̄), over r̄₀ ≤ r̄ ≤ B only (lift
    beyond the tip loss B is zero), against adaptive quadrature in r̄ of ∫ s L φᵢ dr̄ and ∫ s L r̄ dr̄."""
    basis, d = InflowBasis(max_harmonic=2, states_per_harmonic=3), 0.3
    c = coupling(basis, d, geometry=GEOM)
    s = lambda r: float(GEOM.chord(r))  # noqa: E731
    a, b = GEOM.root_cutout, GEOM.tip_loss
    sh = basis.shapes
    for i, k in [(0, 0), (0, 1), (2, 5), (7, 3), (4, 8)]:
        si, sk = sh[i], sh[k]
        assert c.A[i] == pytest.approx(_quad_r(lambda r: s(r) * r * r * _phi(si, r), a, b), abs=1e-12)
        assert c.A2[i] == pytest.approx(_quad_r(lambda r: s(r) * r * _phi(si, r), a, b), abs=1e-12)
        assert c.A3[i] == pytest.approx(_quad_r(lambda r: s(r) * _phi(si, r), a, b), abs=1e-12)
        assert c.A4[i] == pytest.approx(_quad_r(lambda r: s(r) * r**3 * _phi(si, r), a, b), abs=1e-12)  # twist
        assert c.B[i, k] == pytest.approx(_quad_r(lambda r: s(r) * r * _von(sk, r) * _phi(si, r), a, b), abs=1e-12)
        assert c.B2[i, k] == pytest.approx(_quad_r(lambda r: s(r) * _von(sk, r) * _phi(si, r), a, b), abs=1e-12)
        assert c.C[i, k] == pytest.approx(_quad_r(lambda r: s(r) * r * _voff(sk, r, d) * _phi(si, r), a, b), abs=1e-12)
        assert c.C2[i, k] == pytest.approx(_quad_r(lambda r: s(r) * _voff(sk, r, d) * _phi(si, r), a, b), abs=1e-12)
        assert c.Bt[k] == pytest.approx(_quad_r(lambda r: s(r) * r * r * _von(sk, r), a, b), abs=1e-12)
        assert c.Bt2[k] == pytest.approx(_quad_r(lambda r: s(r) * r * _von(sk, r), a, b), abs=1e-12)
        assert c.Ct[k] == pytest.approx(_quad_r(lambda r: s(r) * r * r * _voff(sk, r, d), a, b), abs=1e-12)
        assert c.Ct2[k] == pytest.approx(_quad_r(lambda r: s(r) * r * _voff(sk, r, d), a, b), abs=1e-12)
    for kpow, mom in zip((1, 2, 3, 4), c.moments):  # the flapping moments S_k = ∫ s r̄^k dr̄
        assert mom == pytest.approx(quad(lambda r: s(r) * r**kpow, a, b, epsabs=1e-15)[0], rel=1e-13)
    # σ stays the thrust-weighted solidity: 3∫ s r̄² dr̄ = 1 over the blade r̄₀…1
    assert 3 * quad(lambda r: s(r) * r * r, a, 1.0, epsabs=1e-15)[0] == pytest.approx(1.0, rel=1e-13)
    assert float(GEOM.chord(a)) / float(GEOM.chord(1.0)) == pytest.approx(GEOM.taper, rel=1e-14)


@pytest.mark.parametrize("d", [0.01, 0.3, 2.0])
def test_weighted_integrals_are_converged_to_round_off(d):
    basis = InflowBasis(max_harmonic=2, states_per_harmonic=4)
    mid, hi = (coupling(basis, d, order=o, geometry=GEOM) for o in (24, 40))
    for name in ("A", "A2", "A3", "A4", "B", "B2", "C", "C2", "Bt", "Bt2", "Ct", "Ct2"):
        assert np.max(np.abs(getattr(mid, name) - getattr(hi, name))) < 1e-12, name


def test_theta_rule_with_limits_integrates_over_the_lifting_annulus():
    lo, hi = BladeGeometry(root_cutout=0.2, tip_loss=0.9).theta_limits
    nu, r, w = theta_rule(0.05, lower=lo, upper=hi, n_max=6)
    f = lambda v: v**3 / np.sqrt(1 - v * v) + np.cos(7 * v)  # noqa: E731
    exact = quad(f, math.sqrt(1 - 0.9**2), math.sqrt(1 - 0.2**2), epsabs=1e-15)[0]
    assert np.sum(w * f(nu)) == pytest.approx(exact, rel=1e-13)
    assert r.min() >= 0.2 and r.max() <= 0.9
    rr, wl, wd = blade_rule(BladeGeometry(root_cutout=0.2, tip_loss=0.9), 0.05)
    assert np.sum(wd * rr**3) == pytest.approx((1 - 0.2**4) / 4, rel=1e-13)  # drag over the whole blade
    assert np.sum(wl * rr**3) == pytest.approx((0.9**4 - 0.2**4) / 4, rel=1e-13)  # lift up to B


def test_the_default_geometry_takes_the_unweighted_code_path():
    """Bit for bit: the cached unweighted arrays themselves, the exact moments 1/2, 1/3, 1/4, 1/5; the
    weighted code at the neutral parameters agrees with it to round-off."""
    basis = InflowBasis(max_harmonic=1, states_per_harmonic=3)
    plain, default = coupling(basis, 0.4), coupling(basis, 0.4, geometry=BladeGeometry(twist=0.2, drag=(0.02, 0.0, 0.1)))
    for name in ("A", "A2", "A3", "B", "B2", "C", "C2", "Bt", "Bt2", "Ct", "Ct2"):
        assert getattr(default, name) is getattr(plain, name), name
    assert default.moments == (0.5, 1.0 / 3.0, 0.25, 0.2) and default.neutral
    forced = on_disk_integrals(basis, 24, (1.0, 0.0, 1.0))  # the weighted path, neutral parameters
    for name in ("A", "A2", "A3", "B", "B2", "Bt", "Bt2"):
        np.testing.assert_allclose(getattr(forced, name), getattr(plain, name), rtol=0, atol=1e-14, err_msg=name)


@pytest.mark.parametrize("path", sorted(p.name for p in EXAMPLES.glob("*.toml") if "sweep" not in p.name))
def test_examples_systems_are_unchanged_by_the_default_blade_keys(path):
    """The examples with every new [model] key at its default give identical matrices (and no new input)."""
    cfg = load_config(EXAMPLES / path)
    if cfg.model.kind.startswith("poc") or cfg.model.freestream == "momentum":
        pytest.skip("no blade geometry (proof of concept), or a model built with its operating point")
    keys = {"taper": 1.0, "twist": 0.0, "root_cutout": 0.0, "tip_loss": 1.0, "rotors": 2, "drag": [0.01, 0.0, 0.0]}
    a, b = build_model(cfg).system(), build_model(cfg.replace(model=keys)).system()
    assert a.input_labels == b.input_labels and "twist" not in a.input_labels
    for name in ("A", "A_delay", "B", "E_costate", "E_terminal"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in ("generator", "forcing", "state_map", "input_map"):
        assert np.array_equal(getattr(a.window, name), getattr(b.window, name)), name
    assert set(a.periodic) == set(b.periodic) and all(np.array_equal(a.periodic[k].cos, b.periodic[k].cos) for k in a.periodic)


# ---- blade-element closed forms (uniform inflow) ------------------------------------------------------------


def _blade(geometry, sigma=0.08, a=5.7):
    return RotorBlades(role="U", direction=1, blades=0, sigma=sigma, lift_slope=a, geometry=geometry)


@pytest.mark.parametrize("B", [1.0, 0.97, 0.9])
def test_uniform_inflow_matches_the_blade_element_momentum_closed_forms(B):
    """Untwisted constant chord, uniform inflow λ: C_T = (σa/2)(θB³/3 − λB²/2) (σa/2(θ/3 − λ/2) for
    B = 1), C_Qi = λ C_T, C_Q0 = σ d0/8; with momentum on the full disk λ = √(C_T/2) the induced power is
    C_T^{3/2}/√2 (κ = 1: the model's tip loss removes lift, not disk area), and with Prandtl's effective
    disk B²πR², λ = √(C_T/2)/B, it is κ C_T^{3/2}/√2 with κ = 1/B."""
    g = BladeGeometry(tip_loss=B, drag=(0.012, 0.0, 0.0))
    blade, theta = _blade(g), 0.12
    r, wl, wd = blade_rule(g, 1.0, n_max=4)
    k = 0.5 * blade.sigma * blade.lift_slope
    for lam in (0.02, 0.05):
        UT, UP = r[None, None, :], np.full((1, 1, r.size), lam)
        C_T, C_Qi, C_Q0 = (float(x[0]) for x in blade_element_coefficients(blade, r, wl, wd, theta, UT, UP))
        assert C_T == pytest.approx(k * (theta * B**3 / 3 - lam * B**2 / 2), rel=1e-13)
        assert C_Qi == pytest.approx(lam * C_T, rel=1e-13)
        assert C_Q0 == pytest.approx(blade.sigma * 0.012 / 8, rel=1e-13)
    # momentum closures: solve C_T(λ) = 2λ² (full disk) and 2B²λ² (effective disk), compare κ
    for area, kappa in ((1.0, 1.0), (B * B, 1.0 / B)):
        lam = (-k * B * B / 2 + math.sqrt((k * B * B / 2) ** 2 + 8 * area * k * theta * B**3 / 3)) / (4 * area)
        UP = np.full((1, 1, r.size), lam)
        C_T, C_Qi, _ = (float(x[0]) for x in blade_element_coefficients(blade, r, wl, wd, theta, r[None, None, :], UP))
        assert C_T == pytest.approx(2 * area * lam * lam, rel=1e-12)
        assert C_Qi / (C_T**1.5 / math.sqrt(2)) == pytest.approx(kappa, rel=1e-12)


def test_linear_twist_about_three_quarter_radius_keeps_the_closed_form():
    """θ(r̄) = θ + t(r̄ − ¾): with uniform inflow ∫(θ(r̄) r̄² − λ r̄) dr̄ = θ/3 − λ/2 for any t (θ is θ₇₅)."""
    for t in (-0.3, 0.2):
        g = BladeGeometry(twist=t)
        blade = _blade(g)
        r, wl, wd = blade_rule(g, 1.0)
        C_T = float(blade_element_coefficients(blade, r, wl, wd, 0.1, r[None, None, :], np.full((1, 1, r.size), 0.03))[0][0])
        assert C_T == pytest.approx(0.5 * blade.sigma * blade.lift_slope * (0.1 / 3 - 0.03 / 2), rel=1e-12)


# ---- the model: thrust from the blade elements, isolated rotor, momentum flow, torque balance ---------------

_COAX_INF = {"kind": "infinite-blade", "states": 4, "spacing": 0.3, "taper": 2.0, "twist": -0.2, "root_cutout": 0.1,
             "tip_loss": 0.96, "flapping": True, "lock_number": 5.0, "p_squared": 1.1}  # fmt: skip
_FIN = {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 2, "spacing": 0.3, "taper": 2.0, "twist": -0.2,
        "root_cutout": 0.1, "tip_loss": 0.96, "flapping": True, "lock_number": 5.0, "p_squared": 1.1, "advance_ratio": 0.1,
        "climb": 0.02, "skew": "off"}  # fmt: skip
_FIN_SKEW = {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 1, "spacing": 0.3, "twist": -0.2, "flapping": True,
             "lock_number": 5.0, "p_squared": 1.1, "advance_ratio": 0.1, "climb": 0.02}  # fmt: skip
_FIN_SOLVER = {"dt": 2 * math.pi / 3 / 40, "t_end": 2 * math.pi / 3 * 6}


@pytest.mark.parametrize("table", [_COAX_INF, _COAX_INF | {"rotors": 1}, _FIN, _FIN | {"rotors": 1}, _FIN_SKEW, _FIN_SKEW | {"rotors": 1}],
                         ids=["infinite", "infinite-isolated", "finite-mu", "finite-isolated", "finite-skewed", "finite-skewed-isolated"])
def test_blade_element_thrust_is_the_models_thrust_in_steady_state_and_over_a_run(table):
    """The performance integrals rebuild U_P from the velocity maps, the flapping, the climb, μ and the
    counter-rotation; their thrust equals the model's own C_T output (eq. D.24) to round-off."""
    import warnings

    rot = table.get("rotors", 2)
    trim = {"mode": "pitch", "theta_U": 0.15} | ({"theta_L": 0.17} if rot == 2 else {})
    cfg = parse_config({"model": table, "trim": trim} | ({"solver": _FIN_SOLVER} if table["kind"] == "finite-blade" else {}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the skewed-wake warning of μ > 0
        op = operating_point(cfg)
        perf = steady_performance(op.model, op.system, op.trim.steady)
        s = op.system
        tr = solve(s, inputs=WithFixed(Step(tuple(op.trim.pitch)), tuple(s.fixed_values)), terminal=op.trim.steady.terminal,
                   method="fast", dt=0.05 if table["kind"] == "infinite-blade" else _FIN_SOLVER["dt"],
                   t_end=3.0 if table["kind"] == "infinite-blade" else _FIN_SOLVER["t_end"])
        run = trajectory_performance(op.model, s, tr)
    # coaxial rotors in skewed flow: the model's loads see the other rotor's field as a Fourier series in
    # the blade azimuth cut at M + Q harmonics (coaxflow.skew_coupling), the blade elements the field
    # resolved to 16 harmonics (models.finite.SKEWED_VELOCITY_HARMONICS); at M = 2, μ = 0.1, d = 0.3 they
    # differ by 4e-9 (upper) and 1.7e-4 (lower) in steady state and by 1.1e-3 of the peak over the run,
    # measured (1.2e-2 and 1.4e-2 when the blade elements interpolated the field from its first M
    # harmonics and the coupling was cut at M)
    skewed_pair = table.get("skew", "auto") == "auto" and rot == 2
    rel, rel_run = (5e-4, 3e-3) if skewed_pair else (1e-11, 1e-12)
    for r in perf.rotors:
        model_ct = float(np.ravel(op.trim.steady.output(s, f"C_T_{r.role}"))[0])
        assert r.C_T == pytest.approx(model_ct, rel=rel)
        assert r.C_Qi > 0 and r.C_Q0 > 0
    for block in (1, 3 * 240, 10**9):  # the blade-element blocks do not change a bit
        other = trajectory_performance(op.model, s, tr, block=block)
        assert all(np.array_equal(other[k], run[k], equal_nan=True) for k in run)
    blade_ct = sum(tr.output(s, f"C_T_{X}")[:, 0] for X in op.model.roles)
    np.testing.assert_allclose(run["C_T"], blade_ct, rtol=0, atol=rel_run * np.abs(blade_ct).max())
    assert set(run) == {f"{q}_{X}" for q in ("C_Q", "C_Qi", "C_Q0", "FM") for X in op.model.roles} | {"C_T", "C_Q", "FM"}


@pytest.mark.parametrize("table", [{"kind": "infinite-blade", "states": 1}, {"kind": "infinite-blade", "states": 6, "tip_loss": 0.97},
                                   {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 2}],
                         ids=["one-state", "six-states", "finite"])  # fmt: skip
def test_momentum_flow_in_hover_gives_lambda_root_CT_over_2(table):
    """freestream = "momentum", one rotor in hover: the mean inflow of the (0,1) state satisfies
    λ = √(C_T/2) (α₁ = τ₁/V_T with V_T = λ: momentum theory)."""
    C_T = 0.004
    extra = {"solver": _FIN_SOLVER} if table["kind"] == "finite-blade" else {}
    cfg = parse_config({"model": table | {"rotors": 1, "freestream": "momentum"}, "trim": {"mode": "torque-balance", "C_T": C_T}} | extra)
    op = operating_point(cfg)
    lam, own = op.flow.flow[0], op.flow.own[0]
    assert lam == pytest.approx(math.sqrt(C_T / 2), rel=1e-10) and own == pytest.approx(lam, rel=1e-10)
    mean_total, mean_own = disk_mean_flow(op.model, op.system, op.trim.steady)["U"]
    assert mean_own == pytest.approx(math.sqrt(C_T / 2), rel=1e-10)
    assert float(np.ravel(op.trim.steady.output(op.system, "C_T_U"))[0]) == pytest.approx(C_T, rel=1e-12)
    assert op.system.delay == pytest.approx(cfg.model.spacing / lam, rel=1e-12)  # d̄ = d/λ_U


def test_mass_flow_parameters_and_their_limits():
    f = MassFlow(flow=(0.05, 0.06), own=(0.03, 0.02), advance_ratio=0.1)
    assert f.V_T(0) == pytest.approx(math.hypot(0.1, 0.05)) and f.V(1) == pytest.approx((0.01 + 0.06 * 0.08) / math.hypot(0.1, 0.06))
    diag = f.diagonal(InflowBasis(1, 2), 0)
    assert diag[0] == f.V_T(0) and np.all(diag[1:] == f.V(0))
    with pytest.raises(MassFlowError, match="model.freestream: .*reverses"):
        MassFlow(flow=(0.02,), own=(-0.03,))  # V = λ(λ + λ_m)/V_T < 0: the turbulent-wake state


@pytest.mark.parametrize("freestream", [0.06, "momentum"])
def test_torque_balance_gives_equal_torques_and_the_total_thrust(freestream):
    table = _COAX_INF | {"freestream": freestream, "drag": [0.011, -0.02, 0.4]}
    cfg = parse_config({"model": table, "trim": {"mode": "torque-balance", "C_T": 0.008}})
    op = operating_point(cfg)
    perf = op.performance
    qU, qL = (r.C_Q for r in perf.rotors)
    assert abs(qU - qL) <= 1e-10 * qU
    assert perf.C_T == pytest.approx(0.008, rel=1e-11)
    assert op.report["torque_mismatch"] <= 1e-10
    assert perf.rotors[0].C_T > perf.rotors[1].C_T  # the upper rotor carries more for the same torque
    tr, rep = torque_balance(op.model, op.system, 0.008)  # the standalone trim agrees
    np.testing.assert_allclose(tr.pitch, op.trim.pitch, rtol=1e-10)


def test_torque_balance_on_finite_blades():
    table = {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 2, "spacing": 0.4, "tip_loss": 0.97}
    cfg = parse_config({"model": table, "trim": {"mode": "torque-balance", "C_T": 0.006}, "solver": _FIN_SOLVER})
    op = coaxflow.simulation.trimmed(cfg, check_stability=False)
    qU, qL = (r.C_Q for r in op.performance.rotors)
    assert abs(qU - qL) <= 1e-10 * qU and op.performance.C_T == pytest.approx(0.006, rel=1e-10)


# ---- Chapter 6 turbines and the coaxial interference against momentum theory --------------------------------


def _turbine_power(d, freestream, states=10):
    from coaxflow.studies.chapter6 import config as ch6config

    table = ch6config(3, 0, d, states=states)
    table["model"]["drag"] = [0.0, 0.0, 0.0]
    if freestream is not None:
        table["model"]["freestream"] = freestream
    op = operating_point(parse_config(table))
    eta = table["model"]["climb"]
    return sum(-2.0 * r.C_Q / eta**3 for r in op.performance.rotors)  # power taken from the wind, per ½ρAV∞³


@pytest.mark.parametrize("d", [0.5, 2.0])
def test_tandem_turbines_with_the_momentum_flow_stay_below_the_two_disc_limit(d):
    """Two actuator discs in series take at most C_P = 0.64 of ½ρAV∞³ (one disc's area; Newman 1986,
    J. Wind Eng. Ind. Aerodyn. 24:215). Axisymmetric Chapter 6 turbines (Q = 3, M = 0, 10 states,
    the eq. 6.3 pitch): with one flow parameter for both discs the pair exceeds it (measured 0.669 at
    d = 0.5, 0.658 at d = 2); with each rotor's momentum mass flow it does not (0.527, 0.616)."""
    assert _turbine_power(d, None) > 0.64
    assert _turbine_power(d, "momentum") < 0.64


def test_coaxial_interference_grows_with_spacing_from_the_coplanar_value():
    """Induced power of the pair / two isolated rotors at the same total C_T (equal thrusts): near √2
    when coplanar, rising with spacing toward the uncontracted-wake momentum value 1 + 1/√2 (the model
    has no wake contraction, so it cannot approach the contracted-wake 1.281)."""
    from coaxflow.studies.harrington import interference_ratio

    rows = interference_ratio((0.05, 0.5, 2.0))
    ratios = [r["ratio"] for r in rows]
    assert ratios == sorted(ratios)
    assert abs(ratios[0] / math.sqrt(2) - 1) < 0.05
    assert 1.6 < ratios[-1] < 1.0 + 1.0 / math.sqrt(2) + 0.01


# ---- configuration, command line, results --------------------------------------------------------------------


@pytest.mark.parametrize("model, trim, field", [
    ({"kind": "infinite-blade", "drag": [0.01, 0.5, 0.1]}, {"C_T": 0.01}, "model.drag"),
    ({"kind": "infinite-blade", "root_cutout": 0.5, "tip_loss": 0.4}, {"C_T": 0.01}, "model.root_cutout"),
    ({"kind": "infinite-blade", "freestream": "fast"}, {"C_T": 0.01}, "model.freestream"),
    ({"kind": "infinite-blade", "freestream": 20.0}, {"C_T": 0.01}, "model.freestream"),
    ({"kind": "infinite-blade", "rotors": 3}, {"C_T": 0.01}, "model.rotors"),
    ({"kind": "infinite-blade"}, {"mode": "torque-balance"}, "trim.C_T"),
    ({"kind": "poc-coaxial"}, {"mode": "torque-balance", "C_T": 0.01}, "trim.mode"),
    ({"kind": "infinite-blade", "rotors": 1}, {"mode": "pitch", "theta_U": 0.1, "theta_L": 0.1}, "trim.theta_L"),
])  # fmt: skip
def test_bad_keys_are_refused_naming_the_field(model, trim, field):
    with pytest.raises(ConfigError) as err:
        parse_config({"model": model, "trim": trim})
    assert str(err.value).startswith(field), str(err.value)


def test_a_momentum_model_is_built_with_its_operating_point_only():
    cfg = parse_config({"model": {"kind": "infinite-blade", "states": 2, "freestream": "momentum"}, "trim": {"C_T": 0.005}})
    assert cfg.delay is None
    with pytest.raises(ConfigError, match="^model.freestream: \"momentum\" is solved together with the trim"):
        build_model(cfg)
    ds = coaxflow.run(cfg.replace(solver={"t_end": 2.0}))  # run solves it with the trim
    flow = json.loads(ds.attrs["mass_flow"])  # the solved mass flow is recorded; the delay is d/λ_U
    assert ds.attrs["delay"] == pytest.approx(cfg.model.spacing / flow["lambda_U"], rel=1e-12)
    assert flow["lambda_L"] > flow["lambda_U"] > flow["lambda_m_U"] > 0  # the lower disk also carries the upper wake
    assert {"C_Q_U", "C_Qi_L", "C_Q0_U", "FM_L", "C_T", "C_Q", "FM"} <= set(ds.data_vars)
    assert "one disk area" in ds["C_Q"].attrs["long_name"] and ds["C_Q"].attrs["units"] == "1"


_PERF_TOML = """
[model]
kind = "infinite-blade"
states = 4
sigma = 0.05
tip_loss = 0.97
spacing = 0.2
drag = [0.011, -0.0216, 0.4]
"""


def test_performance_command_prints_the_polar_as_text_and_json(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(_PERF_TOML)
    res = CliRunner().invoke(app, ["performance", str(cfg), "--thrust", "0.002", "0.004", "--json"])
    assert res.exit_code == 0, res.stderr
    recs = json.loads(res.stdout)
    assert [set(r) for r in recs] == [{"C_T", "C_Q", "FM", "theta_U", "theta_L", "C_T_U", "C_T_L", "C_Q_U", "C_Q_L"}] * 2
    for r, ct in zip(recs, (0.002, 0.004)):
        assert r["C_T"] == pytest.approx(ct, rel=1e-10) and r["C_Q_U"] == pytest.approx(r["C_Q_L"], rel=1e-10)
        assert r["FM"] == pytest.approx(ct**1.5 / (math.sqrt(2) * r["C_Q"]), rel=1e-12)
    table = {"kind": "infinite-blade", "states": 4, "sigma": 0.05, "tip_loss": 0.97, "spacing": 0.2, "drag": [0.011, -0.0216, 0.4]}
    direct = polar(parse_config({"model": table, "trim": {"C_T": 0.01}}), [0.002])[0]  # any trim: the polar replaces it
    assert direct == pytest.approx(recs[0], rel=1e-12)
    data = tmp_path / "m.csv"
    data.write_text("# measured\nC_T,C_Q\n0.002,0.00013\n0.004,0.00029\n")
    res = CliRunner().invoke(app, ["performance", str(cfg), "--thrust", "0.003", "--plot", str(tmp_path / "p.png"), "--data", str(data)])
    assert res.exit_code == 0, res.stderr
    assert "C_Q_L" in res.stdout and (tmp_path / "p.png").stat().st_size > 1000
    res = CliRunner().invoke(app, ["performance", str(cfg), "--thrust", "0.003", "--data", str(data)])
    assert res.exit_code == 2 and "--data" in res.stderr
    res = CliRunner().invoke(app, ["performance", str(cfg), "--thrust", "0.3"])
    assert res.exit_code == 2 and "--thrust" in res.stderr


def test_trim_json_reports_torque_fm_and_the_mass_flow(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(_PERF_TOML + 'freestream = "momentum"\n[trim]\nmode = "torque-balance"\nC_T = 0.004\n')
    res = CliRunner().invoke(app, ["trim", str(cfg), "--json", "--no-stability"])
    assert res.exit_code == 0, res.stderr
    body = json.loads(res.stdout)
    perf = body["performance"]
    assert perf["C_Q_U"] == pytest.approx(perf["C_Q_L"], rel=1e-10) and perf["C_T"] == pytest.approx(0.004, rel=1e-10)
    assert body["mass_flow"]["V_T_U"] == pytest.approx(body["mass_flow"]["lambda_U"])
    assert body["delay"] == pytest.approx(0.2 / body["mass_flow"]["lambda_U"], rel=1e-12)
    assert "one disk area" in body["units"]["C_Q"]
    text = CliRunner().invoke(app, ["trim", str(cfg), "--no-stability"])
    assert text.exit_code == 0 and "FM_U" in text.stdout and "one disk area" in text.stdout


def test_harrington_study_quick_writes_its_figures_table_and_summary(tmp_path):
    from coaxflow.studies import STUDIES

    written = STUDIES["harrington"](tmp_path, quick=True)
    names = {Path(p).name for p in written}
    assert {"figV_1_harrington_coaxial_polar.png", "figV_2_harrington_single_polar.png", "figV_3_interference_vs_spacing.png",
            "harrington_errors.md", "harrington_summary.json"} <= names  # fmt: skip
    summary = json.loads((tmp_path / "harrington_summary.json").read_text())
    assert summary["drag_polar"]["d0"] == pytest.approx(0.012310, abs=2e-6)  # 7.77e-5 / (0.027 ∫ s r̄³ dr̄)
    for conf in ("coaxial", "single"):
        errs = summary["configurations"][conf]["infinite-blade"]["errors_500"]
        assert len(errs) == 2 and all(abs(e["rel_error"]) < 0.12 for e in errs)


def test_the_embedded_measurements_are_the_shared_csv():
    from coaxflow.studies.harrington import MEASURED

    path = Path(__file__).parents[2] / "shared" / "validation" / "harrington_rotor1.csv"
    if not path.is_file():
        path = Path("/work/shared/validation/harrington_rotor1.csv")
    if not path.is_file():
        pytest.skip("the shared validation data is not here")
    rows = [ln.split(",") for ln in path.read_text().splitlines() if ln and not ln.startswith("#")][1:]
    assert [(c, int(v), float(q), float(t)) for c, v, q, t in rows] == list(MEASURED)


@pytest.mark.slow
def test_harrington_rotor_1_against_the_measurement(tmp_path):
    """The full study (both kinds; minutes): the findings of docs/validation.md, not tuned to the points."""
    from coaxflow.studies import STUDIES

    STUDIES["harrington"](tmp_path)
    s = json.loads((tmp_path / "harrington_summary.json").read_text())["configurations"]
    inf, fin = "infinite-blade", "finite-blade Q=2"
    assert s["coaxial"][inf]["max_abs_rel_error_C_T_ge_0.002"] < 0.08
    assert s["coaxial"][fin]["max_abs_rel_error_C_T_ge_0.002"] < 0.08
    assert s["single"][fin]["max_abs_rel_error_C_T_ge_0.002"] < 0.08
    # the miss: infinite blades, single rotor, at the highest (near-stall) point only
    single = [e for e in s["single"][inf]["errors_500"] if e["C_T"] >= 0.002]
    assert all(abs(e["rel_error"]) < 0.08 for e in single[:-1]) and 0.08 < -single[-1]["rel_error"] < 0.12
    # the figure of merit keeps rising where the measured one levels off (no stall, no drag rise)
    for conf in ("coaxial", "single"):
        assert 0.02 < s[conf][fin]["FM_max_difference"] < 0.05
        assert 0.04 < s[conf][inf]["FM_max_difference"] < 0.08
