"""Two wind turbines in tandem (Chapter 6): trim, sign conventions, physical checks, CLI, study.

Sign conventions (docs/chapter6.md): z and every velocity point down the axis, from the front
turbine to the trailing one.  The wind η = ``climb`` > 0 flows along +z; a turbine's induced flow is
negative (it slows the wind), its thrust coefficient is negative (the rotor pushes the air against
the wind), and C_P > 0 is power taken from the wind.
"""

import json
import math
import subprocess
import sys
import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coaxflow.config import parse_config
from coaxflow.models import FiniteBladeCoaxial, Stations, build_model
from coaxflow.models.poc import Flapping
from coaxflow.studies import STUDIES
from coaxflow.studies.chapter6 import (
    BETZ,
    disk_mean_velocities,
    physical_check,
    steady,
    turbine_model,
    turbine_performance,
)
from coaxflow.trim import operating_point

EXAMPLES = Path(__file__).parents[1] / "examples"
ETA = 1.0 / 6.0


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "coaxflow.cli", *map(str, args)], capture_output=True, text=True)


def _wind_config(**model):
    base = {"kind": "finite-blade", "blades": 3, "harmonics": 0, "states": 1, "climb": ETA}
    return parse_config({"model": base | model, "trim": {"mode": "wind-turbine"}, "solver": {"dt": 2 * math.pi / 3 / 40, "t_end": 2 * math.pi / 3}})


# --- trim: eqs. 6.1-6.3 -------------------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(eta=st.floats(1e-3, 1.0), sigma=st.floats(1e-3, 1.0), a=st.floats(0.1, 10.0))
def test_trim_is_eqs_6_1_to_6_3_to_round_off(eta, sigma, a):
    from coaxflow.simulation import trim

    cfg = _wind_config(climb=eta, sigma=sigma, lift_slope=a)
    model = build_model(cfg)
    # exact rational arithmetic on the float inputs
    E, S, A = Fraction(eta), Fraction(sigma), Fraction(a)
    nu = -E / 3  # Eq. (6.1)
    C_T = 2 * nu * (E + nu)  # Eq. (6.2)
    t1, t2 = 6 * C_T / (S * A), Fraction(3, 2) * (E + nu)  # Eq. (6.3): theta = t1 + t2
    scale = 8 * 2.0**-52 * (abs(float(t1)) + abs(float(t2)))  # a few ulps of the terms that cancel
    op = model.wind_turbine_operating_point()
    assert op["nu"] == pytest.approx(float(nu), rel=4e-16)
    assert op["C_T"] == pytest.approx(float(C_T), rel=1e-15)
    assert abs(op["theta"] - float(t1 + t2)) <= scale
    assert model.wind_turbine_pitch() == (op["theta"], op["theta"])
    assert model.trim_summary(cfg) == {"C_T": op["C_T"], "nu": op["nu"]}
    # freestream defaults to η + ν; the trim of a run uses eq. 6.3 for both turbines
    assert model.freestream == pytest.approx(float(E + nu), rel=4e-16)
    assert cfg.delay == pytest.approx(cfg.model.spacing / float(E + nu), rel=1e-15)
    if abs(op["theta"]) <= 0.5:  # the run's trim refuses pitch beyond linear blade-element theory
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pitch = trim(cfg, model=model).pitch
        assert abs(pitch[0] - float(t1 + t2)) <= scale and pitch[0] == pitch[1]


def test_dissertation_values_of_section_6_1():
    model = build_model(_wind_config(sigma=0.1, lift_slope=5.73))
    op = model.wind_turbine_operating_point()
    assert op["nu"] == pytest.approx(-1 / 18, rel=1e-15) and op["C_T"] == pytest.approx(-1 / 81, rel=1e-15)
    assert op["theta"] == pytest.approx(0.0373925, abs=5e-8)  # eq. 6.3 with a = 5.73 (printed: 0.0432)
    assert build_model(_wind_config(sigma=0.1, lift_slope=6.0)).wind_turbine_pitch()[0] == pytest.approx(0.0432, abs=5e-5)
    assert model.roles == ("F", "T")


def test_explicit_freestream_is_kept():
    assert build_model(_wind_config(freestream=0.2)).freestream == 0.2


# --- sign conventions ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tandem():
    """Q = M = 3, d = 0.5 with flapping (the study's case), at its periodic steady state."""
    m = turbine_model(3, 3, 0.5)
    system, pitch, ss = steady(m)
    return m, system, pitch, ss


def test_a_turbine_slows_the_wind_and_the_trailing_one_sees_more_slowing(tandem):
    m, system, pitch, ss = tandem
    mean = disk_mean_velocities(m, system, ss)
    assert mean["V_FF"] < 0 and mean["V_TT"] < 0  # each turbine's own induced flow opposes the wind
    assert mean["V_F"] < 0 and mean["V_T"] < mean["V_F"]  # the trailing turbine sits in the front one's wake
    assert mean["V_TF"] < mean["V_FF"] < 0  # the wake below the front turbine is slower than at its disk
    assert 0 < ETA + mean["V_T"] < ETA + mean["V_F"] < ETA  # the wind is slowed, not reversed, on average
    # at the station of §6.2 (r = 0.8, ψ = 0), revolution means
    V_F, V_T = (float(ss.output(system, n)[0]) for n in ("V_F", "V_T"))
    assert V_T < V_F < 0
    # thrust against the wind, power taken from it
    perf = turbine_performance(m, system, ss, pitch)
    for X in "FT":
        assert perf[X]["C_T_model"] < 0 and perf[X]["C_P"] > 0
    assert perf["T"]["C_P"] < perf["F"]["C_P"]
    # the blades cone downwind (b < 0: b > 0 flaps against the wind, toward −z)
    assert float(ss.output(system, "b_F")[0]) < 0 and float(ss.output(system, "b_T")[0]) < 0


@pytest.mark.parametrize("d", [0.1, 2.0])
def test_the_trailing_turbine_sees_more_slowing_at_any_spacing(d):
    m = turbine_model(3, 3, d)
    system, _, ss = steady(m)
    mean = disk_mean_velocities(m, system, ss)
    assert mean["V_T"] < mean["V_F"] < 0


# --- physical checks: momentum theory and Betz -------------------------------------------------------

def _isolated(states):
    """An isolated axisymmetric turbine: harmonics = 0, no flapping, the trailing one 100 radii away."""
    return turbine_model(3, 0, 100.0, flapping=False, states=states)


def test_isolated_turbine_meets_momentum_theory():
    chk = physical_check(_isolated(2))
    front = chk["front"]
    # the disk- and revolution-mean of V_FF is the momentum-theory ν it was trimmed for (measured 4.2e-6,
    # the trailing turbine's blockage 100 radii upstream), and so is the thrust
    assert front["mean_V_FF_over_nu"] == pytest.approx(1.0, abs=2e-5)
    assert front["C_T_over_momentum"] == pytest.approx(1.0, abs=2e-5)
    assert front["momentum_identity_rel_error"] < 1e-12  # mean V_FF = C_T,F / (2v) for any case
    assert chk["quadrature_C_T_rel_error"] < 1e-12  # the blade-element quadrature is the model's own load
    # the momentum-theory thrust of Betz's optimum: C_T = 8/9 of ½ρAV∞²
    assert chk["performance"]["F"]["C_T_wind"] == pytest.approx(8 / 9, rel=2e-5)


def test_isolated_turbine_power_approaches_betz_with_more_radial_states():
    # N = 2: the single pressure state's induced flow ∝ √(1 − r²) is not uniform, and a fixed inflow
    # shape does not balance momentum annulus by annulus: C_P = 1.023 × Betz (measured).  More radial
    # states per harmonic let the inflow follow the loading: 1.012, 1.005, 1.001 × Betz for N = 4, 6, 10.
    ratios = [physical_check(_isolated(N))["performance"]["F"]["C_P_wind_over_betz"] for N in (2, 4, 6, 10)]
    assert ratios[0] == pytest.approx(1.0234, abs=5e-4)
    assert all(b < a for a, b in zip(ratios, ratios[1:]))
    assert 1.0 < ratios[-1] < 1.003


def test_tandem_turbines_power_and_momentum(tandem):
    m, system, pitch, ss = tandem
    chk = physical_check(m)
    assert chk["front"]["momentum_identity_rel_error"] < 1e-12
    assert chk["quadrature_C_T_rel_error"] < 1e-12
    # the trailing turbine's blockage and the blades' own 3/rev inflow lower the front's thrust by 11 %
    assert chk["front"]["C_T_over_momentum"] == pytest.approx(0.887, abs=2e-3)
    # ... but the total slowing at the front disk (V_FF + V_FT) is 8 % more than ν
    assert chk["front"]["mean_V_F_over_nu"] == pytest.approx(1.083, abs=2e-3)
    perf = chk["performance"]
    assert perf["F"]["C_P_wind"] == pytest.approx(0.489, abs=2e-3) and perf["F"]["C_P_wind"] < BETZ
    assert perf["T"]["C_P_wind"] == pytest.approx(0.211, abs=2e-3)
    # the flap work vanishes in a periodic steady state: ḃ r̄ in U_P does not change the mean power
    for X in "FT":
        assert perf[X]["C_P"] == pytest.approx(perf[X]["C_P_without_flap_rate"], rel=1e-9)


def test_disk_mean_uses_the_first_pressure_state_only(tandem):
    # (1/π)∫∫ P̄₁⁰ r dr dψ = 2/√3, and every other shape averages to zero over the disk
    m, system, pitch, ss = tandem
    mean = disk_mean_velocities(m, system, ss)
    i = m.first_pressure_state
    assert mean["V_FF"] == pytest.approx(2 / math.sqrt(3) * ss.x[i], rel=1e-12)


@pytest.mark.parametrize("M", [0, 3])
def test_finite_blades_see_more_slowing_than_the_disk_mean(M):
    """Why an isolated finite-blade turbine misses eq. 6.2's thrust though its disk mean obeys momentum.

    Eq. 6.3 is blade-element theory with a uniform inflow ν; the model's thrust is the blade-element
    load with the inflow each blade sees.  With M = 0 that is the disk mean, and eq. 6.3 with the
    measured disk mean gives the model's C_T to round-off.  With harmonics the blades see their own
    concentrated load, more slowing than the disk mean (as Prandtl's tip-loss factor has it: the
    blade sees a, the annulus average aF): measured for Q = M = 3, 100 radii ahead of the trailing
    turbine, 1.059ν at the blades against 0.962ν over the disk, C_T = 0.962 of eq. 6.2, C_P = 0.946 × Betz.
    """
    m = turbine_model(3, M, 100.0, flapping=M > 0)
    chk = physical_check(m)
    sa, theta, eta, nu = m.sigma * m.lift_slope, chk["pitch"][0], m.climb, chk["nu_momentum"]
    front = chk["performance"]["F"]
    mean_V_F = chk["disk_mean"]["V_F"]
    C_T_disk_mean = sa / 2 * (theta / 3 - (eta + mean_V_F) / 2)  # eq. 6.3 solved for C_T, inflow = disk mean
    w_blades = 2 * (theta / 3 - 2 * front["C_T_model"] / sa) - eta  # 2∫w r dr seen by the blades, from their C_T
    assert chk["front"]["momentum_identity_rel_error"] < 1e-12  # mean V_FF = C_T/(2v) in either case
    if M == 0:
        assert front["C_T_model"] == pytest.approx(C_T_disk_mean, rel=1e-12)
        assert w_blades == pytest.approx(mean_V_F, rel=1e-12)
    else:
        assert front["C_T_model"] / C_T_disk_mean == pytest.approx(0.9390, abs=1e-3)
        assert w_blades / nu == pytest.approx(1.0590, abs=1e-3) and mean_V_F / nu == pytest.approx(0.9620, abs=1e-3)
        assert chk["front"]["C_T_over_momentum"] == pytest.approx(0.9620, abs=1e-3)
        assert front["C_P_wind_over_betz"] == pytest.approx(0.9462, abs=1e-3)


def test_trailing_turbine_far_behind_takes_more_than_momentum_theory_allows():
    """The limit of the check: one flow parameter v = η + ν serves both disks (decision 3).

    100 radii behind, the trailing turbine meets the front's fully developed wake, η + 2ν = η/3, but its
    induced flow is C_T,T/(2v) with the front's v = 1/9, not with its own through-flow (0.044): the
    model does not see that its thrust exceeds the largest a windmill can hold in that wind
    (V_w²/2, at a = 1/2), and its power is 6.6 × Betz for that wind with N = 2 (2.7 × with N = 10).
    """
    over_betz = {}
    for N in (2, 10):
        chk = physical_check(_isolated(N))
        mean, T = chk["disk_mean"], chk["performance"]["T"]
        v = 1 / 9
        assert mean["V_TT"] == pytest.approx(T["C_T_model"] / (2 * v), rel=1e-12)
        wake = ETA + mean["V_TF"]
        assert wake / ETA == pytest.approx(1 / 3, rel=2e-4)  # the far wake of momentum theory
        assert ETA + mean["V_T"] == pytest.approx(0.04355, abs=5e-5)
        assert -T["C_T_model"] / (wake**2 / 2) == pytest.approx(1.729, abs=5e-3)  # beyond the windmill state
        over_betz[N] = T["C_P_wind"] / (BETZ * (wake / ETA) ** 3)
    assert over_betz[2] == pytest.approx(6.62, abs=0.02) and over_betz[10] == pytest.approx(2.69, abs=0.02)


# --- the helicopter runs of Chapter 5 are unchanged ----------------------------------------------------

def test_roles_only_rename_the_variables():
    kw = dict(blades=3, harmonics=3, states=2, climb=ETA, freestream=1 / 9, spacing=0.5,
              flapping=Flapping(5.0, 1.08), stations=Stations(r=(0.8,)))
    heli, wind = FiniteBladeCoaxial(**kw), FiniteBladeCoaxial(**kw, roles=("F", "T"))
    sh, sw = heli.system(), wind.system()
    u = sh.full_input(np.array(wind.wind_turbine_pitch()))
    a, b = operating_point(sh, u), operating_point(sw, u)
    for h_name, w_name in (("V_U", "V_F"), ("V_L", "V_T"), ("V_LU", "V_TF"), ("b_L", "b_T"), ("C_T_U", "C_T_F")):
        np.testing.assert_array_equal(a.output(sh, h_name), b.output(sw, w_name))


def test_chapter_5_configuration_keeps_its_names_and_numbers():
    from coaxflow.config import load_config

    cfg = load_config(EXAMPLES / "finite_blade.toml")  # §5.3: θ = 0.1605, η = v = 0.1, Q = M = 3, d = 0.5
    m = build_model(cfg)
    assert m.roles == ("U", "L") and m.freestream == 0.1 and m.trim_summary(cfg) == {}
    s = m.system()
    assert {"V_U", "V_L", "V_UU", "V_UL", "V_LU", "V_LL", "b_U", "b_L"} <= set(s.outputs)
    assert not any(n.endswith(("_F", "_T")) for n in s.outputs)
    ss = operating_point(s, s.full_input(np.array([0.1605, 0.1605])), terminal="steady")
    measured = {"V_U": 0.0021969811665721747, "V_L": 0.003726597196845267,  # revolution means at r̄ = 0.8, ψ = 0
                "C_T_U": 0.00040936565575514525, "C_T_L": 0.00018442702845606793}  # fmt: skip
    for name, value in measured.items():
        assert float(ss.output(s, name)[0]) == pytest.approx(value, rel=1e-9), name


# --- command line -------------------------------------------------------------------------------------

def test_example_runs_and_trim_json_reports_pitch_C_T_and_nu(tmp_path):
    import xarray as xr

    res = _cli("trim", EXAMPLES / "wind_turbines.toml", "--json")
    assert res.returncode == 0, res.stderr
    body = json.loads(res.stdout)
    for key in ("theta_U", "theta_L", "C_T", "nu"):
        assert key in body, key
    assert body["theta_U"] == body["theta_L"] == pytest.approx(0.0373925, abs=5e-8)
    assert body["C_T"] == pytest.approx(-1 / 81, rel=1e-12) and body["nu"] == pytest.approx(-1 / 18, rel=1e-12)
    res = _cli("run", EXAMPLES / "wind_turbines.toml", "--out", tmp_path / "wt.nc")
    assert res.returncode == 0, res.stderr
    ds = xr.load_dataset(tmp_path / "wt.nc", engine="h5netcdf")
    for name in ("V_F", "V_T", "V_FF", "V_FT", "V_TF", "V_TT", "b_F", "b_T"):
        assert name in ds, name
    assert "V_U" not in ds and ds.attrs["theta_F"] == ds.attrs["theta_T"] == pytest.approx(0.0373925, abs=5e-8)
    assert ds.attrs["delay"] == pytest.approx(4.5, rel=1e-12)  # d̄ = d/(η + ν) = 0.5 · 9


_BAD = {
    "infinite-blade": ('[model]\nkind = "infinite-blade"\nstates = 2\n[trim]\nmode = "wind-turbine"\n', "trim.mode"),
    "poc-coaxial": ('[model]\nkind = "poc-coaxial"\n[trim]\nmode = "wind-turbine"\n', "trim.mode"),
    "no wind": ('[model]\nkind = "finite-blade"\nclimb = 0.0\n[trim]\nmode = "wind-turbine"\n', "model.climb"),
    "reversed wind": ('[model]\nkind = "finite-blade"\nclimb = -0.1\n[trim]\nmode = "wind-turbine"\n', "model.climb"),
}


@pytest.mark.parametrize("case", sorted(_BAD))
def test_bad_wind_turbine_input_exits_2_naming_the_field(tmp_path, case):
    text, field = _BAD[case]
    cfg = tmp_path / "c.toml"
    cfg.write_text(text + "[solver]\ndt = 0.05235987755982988\nt_end = 1.0471975511965976\n")
    res = _cli("run", cfg, "--out", tmp_path / "r.nc")
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert res.stderr.count("\n") <= 1 and field in res.stderr and "Traceback" not in res.stderr, res.stderr
    assert not (tmp_path / "r.nc").exists()


@pytest.mark.parametrize("case", ["infinite-blade", "no wind"])
def test_trim_refuses_bad_wind_turbine_input_with_exit_2(tmp_path, case):
    text, field = _BAD[case]
    cfg = tmp_path / "c.toml"
    cfg.write_text(text + "[solver]\ndt = 0.05235987755982988\nt_end = 1.0471975511965976\n")
    res = _cli("trim", cfg, "--json")
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert res.stdout == "" and field in res.stderr and "Traceback" not in res.stderr, res.stderr


# --- the study ------------------------------------------------------------------------------------------

def test_chapter6_quick_writes_its_files_and_measured_checks(tmp_path):
    written = STUDIES["chapter6"](tmp_path, quick=True)
    assert written and all(p.exists() and p.stat().st_size > 0 for p in written)
    names = {p.name for p in written}
    for expected in ("chapter6_summary.json", "fig6_01_V_F_Q3_M3_d0.1-0.5.png", "fig6_05_V_T_Q3_M3_d0.1-0.5.png",
                     "fig6_09_components_Q3_M3_d0.1.png", "fig6_14_V_TT_Q3_M3_d1.1-1.1.png",
                     "fig6_25_V_T_Q3_d0.1_harmonics.png", "fig6_41_b_T_Q3_M3_d0.1-0.5.png"):  # fmt: skip
        assert expected in names, expected
    s = json.loads((tmp_path / "chapter6_summary.json").read_text())
    assert s["trim"]["theta"] == pytest.approx(0.0373925, abs=5e-8) and s["trim"]["lift_slope_reproducing_printed_theta"] == pytest.approx(6.0, abs=0.01)
    phys = s["physical_checks"]
    iso = phys["isolated_axisymmetric"][0]
    assert iso["front"]["mean_V_FF_over_nu"] == pytest.approx(1.0, abs=2e-5)
    assert iso["performance"]["F"]["C_P_wind_over_betz"] == pytest.approx(1.0234, abs=5e-4)
    tandem = next(c for c in phys["cases"] if c["spacing"] == 0.5)
    assert tandem["disk_mean"]["V_T"] < tandem["disk_mean"]["V_F"] < 0
    assert tandem["quadrature_C_T_rel_error"] < 1e-12
    # the model-consistent pitch meets eq. 6.2 exactly, and momentum theory with it
    mc = phys["model_consistent_pitch_Q3M3_d0.5"]
    assert mc["check"]["front"]["C_T_over_momentum"] == pytest.approx(1.0, abs=1e-9)
    assert mc["check"]["front"]["mean_V_FF_over_nu"] == pytest.approx(1.0, abs=1e-9)
    # a = 6.0 (θ = 0.0432) changes the periodic steady state by ~1 %, the printed θ at a = 5.73 by ~3 %
    sens = phys["lift_slope_sensitivity_periodic_steady_state"]["0.5"]
    assert sens["a=6.0"]["V_F_rel_difference"] < 0.015 < sens["a=5.73,theta=0.0432"]["V_F_rel_difference"]
    # V_F: the smallest spacing has the deepest minimum (§6.2.1), measured in the last revolution
    rows = s["spacing_families"]["fig6_01"]["last_rev_by_spacing"]
    assert rows["0.1"]["min"] < rows["0.5"]["min"]
