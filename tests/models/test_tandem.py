"""Tandem and side-by-side rotors: hubs offset horizontally (issue 24, docs/tandem.md).

* the ``[model] offset`` and ``rotation`` keys and their errors; [0, 0] is the coaxial model;
* the offset coupling against the independent potential-flow oracle of tests/test_flowfield.py
  (above, beside and below the other disk, offsets up to 2 R, axial and skewed flow), its
  fall-off at large offsets, the wake footprint;
* mirror symmetry of a side-by-side pair; ``fast`` against ``march``; the periodic steady state
  against a long run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import coaxflow
from coaxflow.basis import InflowBasis
from coaxflow.config import parse_config
from coaxflow.coupling import coupling, on_disk_shapes
from coaxflow.flowfield import load_vector
from coaxflow.inputs import Step, WithFixed
from coaxflow.matrices import galerkin
from coaxflow.models import FiniteBladeCoaxial, Flapping
from coaxflow.skew import trace_point
from coaxflow.skew_coupling import skewed_coupling
from coaxflow.solvers import solve
from coaxflow.system import steady_state
from coaxflow.tandem_coupling import in_wake, offset_coupling, offset_fields, second_disk_points, wake_share
from coaxflow.trim import periodic_steady_state
from tests.reference import assert_stepper_matches_run, last_period_distance
from tests.test_flowfield import oracle_w

FLAP = Flapping(5.0, 1.08)
T3 = 2.0 * math.pi / 3.0
LOAD = {(0, 1): 1.0, (1, 2, "c"): 0.3, (1, 2, "s"): -0.2, (2, 3, "s"): 0.2}


def _cfg(**model):
    base = {"kind": "finite-blade", "blades": 3, "harmonics": 1, "states": 1, "spacing": 0.25, "flapping": True,
            "lock_number": 5.0, "p_squared": 1.08}  # fmt: skip
    return {"model": base | model, "trim": {"mode": "pitch", "theta_U": 0.1, "theta_L": 0.12},
            "solver": {"dt": T3 / 40, "t_end": 2 * T3}}  # fmt: skip


def _model(**kw):
    base = dict(blades=3, harmonics=1, states=1, spacing=0.1, freestream=0.1, flapping=FLAP, offset=(1.7, 0.0))
    return FiniteBladeCoaxial(**(base | kw))


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


# ------------------------------------------------------------------ configuration
def test_offset_and_rotation_keys_parse_with_coaxial_defaults():
    m = parse_config(_cfg()).model
    assert tuple(m.offset) == (0.0, 0.0) and m.rotation == "counter"
    m = parse_config(_cfg(offset=[1.7, -0.5], rotation="same", spacing=0.1)).model
    assert tuple(m.offset) == (1.7, -0.5) and m.rotation == "same"
    model = FiniteBladeCoaxial.from_config(parse_config(_cfg(offset=[1.7, -0.5], rotation="same", spacing=0.1)))
    assert model.offset == (1.7, -0.5) and model.directions == (1, 1) and model.offset_pair


@pytest.mark.parametrize("model, match", [
    ({"offset": [101.0, 0.0]}, r"offset.*\[-100, 100\]"),
    ({"offset": [1.0]}, "offset"),
    ({"offset": [0.0, 1.5], "spacing": 0.0}, "spacing: 0 is allowed only when the disks do not overlap"),
    ({"spacing": 0.0}, "spacing: 0 is allowed only"),
    ({"offset": [3.0, 0.0], "rotors": 1}, "offset: an offset .* needs two rotors"),
    ({"rotation": "same", "rotors": 1}, "needs two rotors"),
    ({"rotation": "both"}, "rotation"),
    ({"offset": [3.0, 0.0], "freestream": "momentum"}, "momentum"),
    ({"offset": [3.0, 0.0], "taper": 0.5}, "taper"),
])  # fmt: skip
def test_bad_offset_and_rotation_are_refused_by_name(model, match):
    with pytest.raises(Exception, match=match):
        parse_config(_cfg(**model))


def test_offset_zero_is_the_coaxial_run_bit_for_bit():
    """[0, 0] given explicitly takes the coaxial path: every variable of a run is identical, in
    axial and skewed flow."""
    for extra in ({}, {"advance_ratio": 0.1}):
        a = coaxflow.run(parse_config(_cfg(**extra)), check_stability=False)
        b = coaxflow.run(parse_config(_cfg(offset=[0.0, 0.0], rotation="counter", **extra)), check_stability=False)
        assert set(a.data_vars) == set(b.data_vars)
        for name in a.data_vars:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_the_offset_coupling_at_zero_offset_is_the_coaxial_coupling():
    """The general path at offset (0, 0): axial flow, the separable matrices C (5.38) and B (5.36) to
    1e-15 (measured 7.8e-16, 1.2e-15); skewed flow, skew_coupling's series with its radial rule
    (order 6) to 1e-12."""
    basis = InflowBasis(2, 2)
    psi = np.linspace(0.0, 2.0 * np.pi, 7)
    mpsi = psi[:, None] * basis.m[None, :]
    Az = np.zeros((psi.size, len(basis.shapes), basis.size))
    Az[:, basis.shape_index, np.arange(basis.size)] = np.where(basis.is_cos[None, :], np.cos(mpsi), np.sin(mpsi))
    oc = offset_coupling(basis, 0.25, (0.0, 0.0), 0.0, harmonics=5)
    cp = coupling(basis, 0.25)
    np.testing.assert_allclose(oc.matrices("upper", "load", "alpha_other", psi), cp.C @ Az, rtol=0, atol=1e-14)
    np.testing.assert_allclose(oc.matrices("lower", "load", "alpha_delayed", psi), cp.B @ Az, rtol=0, atol=1e-14)
    chi = math.radians(30.0)
    oc = offset_coupling(basis, 0.25, (0.0, 0.0), chi, harmonics=5, order=6)
    sc = skewed_coupling(basis, 0.25, chi, harmonics=5)
    for key in sc.cos:
        np.testing.assert_allclose(oc.cos[key], sc.cos[key], rtol=0, atol=1e-12, err_msg=str(key))
        np.testing.assert_allclose(oc.sin[key], sc.sin[key], rtol=0, atol=1e-12, err_msg=str(key))


def test_a_small_offset_is_close_to_the_coaxial_model():
    """Continuity at [0, 0]: an offset of 1e-6 R moves the periodic steady state by O(1e-6)."""
    coax = _model(offset=(0.0, 0.0), harmonics=2)  # M = 2 with Q = 3: periodic coefficients
    near = _model(offset=(1e-6, 0.0), harmonics=2)
    ps = [periodic_steady_state(s, s.full_input((0.1, 0.12))) for s in (coax.system(), near.system())]
    diff = np.abs(ps[0].x - ps[1].x).max() / np.abs(ps[0].x).max()
    assert diff < 1e-5, diff


# ------------------------------------------------------------------ the coupling against the oracle
def _steady(basis, chi):
    tau = load_vector(LOAD, basis)
    g = galerkin(basis, chi, warn=False)
    a = tau if chi == 0.0 else np.linalg.solve(g.M, g.L @ tau)  # a = M⁻¹L̃â, â = τ/V (V = 1)
    dh = basis.adjoint_diagonal * tau
    delta = dh if chi == 0.0 else np.linalg.solve(g.M, g.L @ dh)
    return a, delta


@pytest.mark.parametrize("chi_deg", [0.0, 30.0])
def test_offset_fields_are_the_potential_flow_oracle(chi_deg):
    """The field of one rotor's steady states at points of the other disk, above (the first disk seen
    from the second rotor), below (the second disk: the adjoint theorem with b, c, d off the axis) and
    beside (spacing 0), against the line integral of the pressure field evaluated directly
    (tests/test_flowfield.py), for offsets up to 2 R: within 3 % of the disk-centre value (measured:
    ≤ 6.3e-13 at every point)."""
    chi = math.radians(chi_deg)
    basis = InflowBasis(2, 2)
    a, delta = _steady(basis, chi)
    w00 = abs(oracle_w((0.0, 0.0, 0.0), LOAD, chi))
    xs, ys = np.array([0.0, 0.5, -0.6, 0.3, 0.9]), np.array([0.0, 0.2, 0.4, -0.7, 0.1])
    worst = 0.0
    for off, d in (((1.7, 0.0), 0.1), ((0.0, 2.0), 0.5), ((-1.5, 1.0), 0.3), ((1.0, -1.0), 0.1), ((0.0, 2.0), 0.0),
                   ((-2.0, 0.0), 0.0)):  # fmt: skip
        F = offset_fields(basis, d, off, chi, xs, ys)
        above = F[("upper", "alpha_other")] @ a  # the field of the states a of a rotor at (x - x0, y - y0, d)
        ref = [oracle_w((x - off[0], y - off[1], d), LOAD, chi) for x, y in zip(xs, ys)]
        worst = max(worst, np.abs(above - ref).max() / w00)
        if d == 0.0:
            below = F[("lower", "alpha_other")] @ a
        else:
            below = F[("lower", "alpha_delayed")] @ a + F[("lower", "costate")] @ delta + F[("lower", "terminal")] @ delta
        ref = [oracle_w(tuple(p), LOAD, chi) for p in second_disk_points(xs, ys, off, d)]
        worst = max(worst, np.abs(below - ref).max() / w00)
    assert worst < 1e-10, worst  # the must-show asks for 3 %


def test_interference_falls_off_like_the_potential_field():
    """Side by side in hover (spacing d = 0.1, 0.5): the mean thrust-row load of the other rotor's (0, 1)
    state falls like ℓ⁻³ at hub distance ℓ (the far field of the thrust's pressure dipole, w ∝ d/ℓ³):
    local log–log slopes (measured) −3.45, −3.24, −3.15, −3.09, −3.05 between ℓ = 3, 4, 5, 6, 8, 10
    at d = 0.1; the field below is minus the field above (p is odd in z outside the wake)."""
    basis = InflowBasis(2, 2)
    i = basis.index(0, 1, "c")
    for d in (0.1, 0.5):
        ells = np.array([3.0, 4.0, 5.0, 6.0, 8.0, 10.0])
        up, lo = [], []
        for ell in ells:
            oc = offset_coupling(basis, d, (0.0, float(ell)), 0.0, harmonics=2)
            up.append(oc.cos[("upper", "load", "alpha_other")][0][0, i])
            lo.append(sum(oc.cos[("lower", "load", s)][0][0, i] for s in ("alpha_delayed", "costate", "terminal")))
        up, lo = np.array(up), np.array(lo)
        np.testing.assert_allclose(lo, -up, rtol=1e-10)
        slopes = np.diff(np.log(np.abs(up))) / np.diff(np.log(ells))
        assert np.all(np.diff(slopes) > 0) and -3.1 < slopes[-1] < -3.0 and slopes[0] < -3.1, slopes


def test_the_wake_term_is_the_on_disk_field_inside_the_wake_only():
    """Tandem in hover: where the trace of a point of the second disk falls on the first disk the
    delayed-state field is the first rotor's on-disk shapes at the trace (its wake); beside it the
    in-plane potential field.  The share inside the wake is the lens area (checked by counting)."""
    basis = InflowBasis(2, 2)
    off, d = (1.2, 0.3), 0.2
    x, y = np.meshgrid(np.linspace(-0.95, 0.95, 9), np.linspace(-0.95, 0.95, 9))
    keep = np.hypot(x, y) <= 0.95
    x, y = x[keep], y[keep]
    inside = in_wake(x, y, off, d, 0.0)
    assert 0 < inside.sum() < inside.size
    F = offset_fields(basis, d, off, 0.0, x, y)[("lower", "alpha_delayed")]
    b = trace_point(second_disk_points(x, y, off, d), 0.0)
    rb, pb = np.hypot(b[:, 0], b[:, 1]), np.arctan2(b[:, 1], b[:, 0])
    np.testing.assert_allclose(F[inside], on_disk_shapes(basis, rb[inside], pb[inside]), rtol=0, atol=1e-14)
    # the skewed wake moves aft by d tan χ; the share against a count of grid points
    chi = math.radians(40.0)
    g = np.linspace(-1.0, 1.0, 801)
    X, Y = np.meshgrid(g, g)
    disk = np.hypot(X, Y) <= 1.0
    for off in ((1.7, 0.0), (-0.5, 0.8), (0.0, 2.2)):
        count = in_wake(X[disk], Y[disk], off, 0.3, chi).mean()
        assert wake_share(off, 0.3, chi) == pytest.approx(count, abs=3e-3)


# ------------------------------------------------------------------ symmetry and solvers
@pytest.mark.parametrize("mu, M, N", [(0.0, 2, 2), (0.1, 1, 1)])
def test_side_by_side_counter_rotating_pair_is_a_mirror_image(mu, M, N):
    """Side by side in one plane (offset [0, 2.2], spacing 0), counter-rotating, equal pitch: the mirror
    in the plane between the hubs maps each rotor onto the other, so V_L(r, ψ) = V_U(r, −ψ) and the
    blades flap alike, in hover and in forward flight (the mirror keeps the wake direction).  In forward
    flight co-rotating rotors are not mirror images.  (In hover the pressure modes' field vanishes in the plane beside a
    disk, so the hover case takes N = 2: the mass-source states (m + n even) carry the interference.)"""
    t = {}
    for rotation in ("counter", "same"):
        m = _model(offset=(0.0, 2.2), spacing=0.0, advance_ratio=mu, rotation=rotation, harmonics=M, states=N)
        s = m.system()
        ps = periodic_steady_state(s, s.full_input((0.1, 0.1)))
        r = np.array([0.3, 0.7, 0.95, 0.5])
        psi = np.array([0.0, 40.0, 135.0, 250.0])
        maps = [m.velocity_maps(r, p) for p in (psi, -psi)]
        tt = np.linspace(0.0, T3, 7)
        x = ps.x_at(tt)
        S = m.basis.size
        sig = {"alpha_U": x[:, :S], "alpha_L": x[:, S : 2 * S]}
        VU = maps[0].evaluate(sig)["V_U"]
        VL = maps[1].evaluate(sig)["V_L"]
        t[rotation] = _rel(VL, VU)
        if rotation == "counter":
            assert np.abs(VU).max() > 1e-3
            bU = ps.output_at(s, "b_U", tt)
            np.testing.assert_allclose(ps.output_at(s, "b_L", tt), bU, rtol=0, atol=1e-12 * np.abs(bU).max())
    assert t["counter"] < 1e-12, t
    if mu > 0:  # in hover the sense of rotation does not enter the inflow (no in-plane flow, no swirl)
        assert t["same"] > 1e-4, t


def test_fast_matches_march_on_a_tandem_run():
    """Tandem (1.7 R aft, 0.1 R below, overlap) at μ = 0.1, Q = 3, M = 1, N = 1 with flapping, 80 steps per
    blade period over two periods: ``fast`` against ``march`` measured 3.0e-8 (V_U) and 7.9e-8 (V_L)
    relative, bound 1e-6; ``convolution`` (second order) 1.2e-7 and 3.9e-7, bound 2e-6."""
    s = _model(advance_ratio=0.1).system()
    u = WithFixed(Step((0.1, 0.12)), tuple(s.fixed_values))
    zero = np.zeros(s.n_costates)
    runs = {m: solve(s, inputs=u, terminal=zero, method=m, dt=T3 / 80, t_end=2 * T3) for m in ("fast", "march", "convolution")}
    for X in ("U", "L"):
        assert _rel(runs["fast"].output(s, f"V_{X}"), runs["march"].output(s, f"V_{X}")) <= 1e-6
        assert _rel(runs["convolution"].output(s, f"V_{X}"), runs["march"].output(s, f"V_{X}")) <= 2e-6


def test_the_stepper_and_a_run_of_a_side_by_side_pair_agree():
    """The compiled stepper takes a side-by-side pair in one plane (spacing 0: the placeholder delay, no
    delayed block) and steps it as ``run`` does (hover: the coupling is built in 0.1 s)."""
    cfg = parse_config(_cfg(offset=[0.0, 2.2], spacing=0.0, states=2))
    assert cfg.delay == pytest.approx(T3)
    assert_stepper_matches_run(cfg, (0.1, 0.12))


def test_periodic_steady_state_is_the_long_run_of_a_tandem_pair():
    """Tandem in hover: a run from the harmonic balance's terminal co-state settles on its periodic state.
    Over the 30th, 60th, 90th blade period (80 steps per period) the difference falls 2.8e-5, 3.9e-9,
    8.9e-10 in x and 4.5e-6, 1.5e-8, 1.5e-8 in the co-state (relative; measured; at μ = 0.1 8.9e-10
    and 9.0e-9 at the 60th): the transient, then fast's discretisation.  Bounds 1e-8 and 1e-7."""
    err_x, err_c, ps, tt = last_period_distance(_model().system(), (0.1, 0.12), periods=90)
    assert err_x < 1e-8 and err_c < 1e-7, (err_x, err_c)
    coax = _model(offset=(0.0, 0.0)).system()  # the check sees the offset: the coaxial pair (constant
    x0 = steady_state(coax, coax.full_input((0.1, 0.12))).x  # coefficients at M = 1, Q = 3) settles elsewhere
    assert np.abs(x0 - ps.x_at(tt)).min(axis=0).max() > 100 * max(err_x, 1e-8) * np.abs(ps.x).max()


# ------------------------------------------------------------------ the study
def test_the_tandem_study_is_registered_and_refuses_a_linked_folder_before_any_work(tmp_path):
    from coaxflow.paths import UnsafePathError
    from coaxflow.studies import STUDIES

    target = tmp_path / "elsewhere"
    target.mkdir()
    figs = tmp_path / "figs"
    figs.symlink_to(target, target_is_directory=True)
    with pytest.raises(UnsafePathError, match="is a symbolic link"):
        STUDIES["tandem"](figs, quick=True)
    assert list(target.iterdir()) == []


@pytest.mark.slow
def test_the_tandem_study_quick_writes_its_figures_and_summary(tmp_path):
    """``coaxflow reproduce tandem --quick`` (about 100 s): the figures, the summary, and the physics
    it shows — the rear rotor pays for its thrust in the front rotor's skewed wake, a side-by-side pair
    shares alike, the interference fades towards the isolated rotor."""
    import json

    from coaxflow.studies import STUDIES

    written = STUDIES["tandem"](tmp_path, quick=True)
    names = {p.name for p in written}
    assert {"tandem_01_contours.png", "tandem_02_share_and_penalty.png", "tandem_03_isolated_limit.png",
            "tandem_summary.json"} <= names  # fmt: skip
    s = json.loads((tmp_path / "tandem_summary.json").read_text())
    pairs = {(tuple(r["offset"]), r["mu"]): r for r in s["pairs"]}
    assert pairs[(1.7, 0.0), 0.1]["induced_penalty_L"] > 0.3 > pairs[(1.7, 0.0), 0.1]["induced_penalty_U"]
    assert pairs[(0.0, 2.2), 0.1]["thrust_share_L_equal_pitch"] == pytest.approx(0.5, abs=1e-12)
    far = [r for r in s["sweeps"] if r["pair"] == "tandem" and r["distance"] >= 5.0]
    assert all(abs(r["induced_penalty_L"]) < 1e-3 for r in far)
