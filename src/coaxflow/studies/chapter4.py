"""Chapter 4 figure families (Figs. 4-2 to 4-74) and their key numbers, regenerated.

Parameters of §4.2: σ = 0.1, C_T = 0.01 on each rotor (load sharing, App. D.2), a = 5.73,
v = 0.1 (so d̄ = d/v = 2 at d = 0.2 and 10 at d = 1, as §4.2.1 states; the "v = 0.01" printed at
the top of §4.2 contradicts those delays), steady-state terminal conditions (4.65-4.66); with
flapping (§4.3) γ = 5, p² = 1.08.

* Steady profiles across the disks (Figs. 4-26 to 4-37) come from the trim's steady state
  (:func:`coaxflow.trim.pitch_for_loads`), no time marching.
* Time histories (Figs. 4-2 to 4-19, 4-38 to 4-74) come from :func:`coaxflow.solvers.solve`
  started from rest with a pitch step (§3.2.4), with ``"fast"`` when it is registered, else
  ``"convolution"`` with an RK4-stable step per N.
* Full co-state profiles δ_U(t' | t_end) (Figs. 4-20 to 4-25, 4-65 to 4-70) are re-marched
  backward from the terminal value over the whole history and beyond t' = 0, where they decay.

Everything written to ``chapter4_summary.json`` is measured from these runs; docs/chapter4.md
sets it beside the dissertation's statements.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from coaxflow.inputs import Step
from coaxflow.matrices import IllConditionedBasisWarning
from coaxflow.models.infinite import InfiniteBladeCoaxial, Stations
from coaxflow.models.poc import Flapping
from coaxflow.paths import owned_directory, write_text_atomic
from coaxflow.plots import save, time_histories
from coaxflow.solution import costate_profile
from coaxflow.solvers import SOLVERS, solve
from coaxflow.system import steady_state
from coaxflow.trim import pitch_for_loads

__all__ = ["reproduce_chapter4", "PARAMETERS", "FLAPPING", "ratio_sweep"]

SIGMA, C_T, LIFT_SLOPE, FREESTREAM = 0.1, 0.01, 5.73, 0.1
PARAMETERS = {"sigma": SIGMA, "C_T": C_T, "lift_slope": LIFT_SLOPE, "freestream": FREESTREAM}
FLAPPING = Flapping(lock_number=5.0, p_squared=1.08)
ALPHA1 = math.sqrt(3.0) / 4.0 * C_T / FREESTREAM  # §4.1.4, D.35: (√3/4) C_T / v
R_HISTORY = 0.8  # §4.2: "all graphs of velocity vs. nondimensional time occur at r̄ = 0.8"
R_RATIO = (0.6, 0.7, 0.8)  # Fig. 4-35
R_PROFILE = tuple(np.round(np.linspace(0.0, 1.0, 101), 12))  # Figs. 4-26 to 4-37


@dataclass(frozen=True)
class _Plan:
    """Which cases each figure family uses (full study or ``quick`` smoke run)."""

    hist_states: tuple[int, ...]  # Figs. 4-2 to 4-25 (and 4-47 to 4-70)
    hist_spacings: tuple[float, ...]
    profile_states: tuple[int, ...]  # Figs. 4-26 to 4-29, 4-38, 4-39, 4-44, 4-45, 4-71, 4-72
    convergence_states: tuple[int, ...]  # summary only: convergence in N of the steady profiles
    spacings: tuple[float, ...]  # Figs. 4-30 to 4-34, 4-36, 4-37, 4-40 to 4-43, 4-73, 4-74
    ratio_spacings: tuple[float, ...]  # Fig. 4-35
    flap_b_states_spacing: float  # Fig. 4-46
    t_min: float  # shortest run; runs last max(t_min, delays × d̄)
    delays: float
    t_cap: float


FULL = _Plan(
    hist_states=(2, 4, 6), hist_spacings=(0.2, 1.0), profile_states=(2, 4, 6, 10, 20),
    convergence_states=(2, 4, 6, 10, 16, 20), spacings=(0.01, 0.2, 1.0, 2.0, 10.0),
    ratio_spacings=tuple(sorted(set(np.round(np.geomspace(0.01, 10.0, 31), 6)) | {0.2, 0.5, 1.0, 2.0, 5.0, 10.0})),
    flap_b_states_spacing=2.0, t_min=80.0, delays=3.0, t_cap=300.0,
)
QUICK = _Plan(
    hist_states=(2,), hist_spacings=(0.2, 1.0), profile_states=(2, 4, 10),
    convergence_states=(2, 4, 10), spacings=(0.01, 1.0, 10.0), ratio_spacings=(0.2, 1.0, 2.0, 5.0, 10.0),
    flap_b_states_spacing=2.0, t_min=20.0, delays=2.0, t_cap=25.0,
)


class _Trimmed:
    C_T = C_T


def _method() -> str:
    return "fast" if "fast" in SOLVERS else "convolution"


def _grid(system, N: int, t_end: float, method: str) -> tuple[float, float]:
    """(dt, t_end) with d̄ a whole number (≥ 4) of steps and t_end a whole number of steps.

    ``fast`` is exact for the linear part, so only the smoothness of the forcing matters
    (dt = 0.05, halved for N > 10); the RK4 reference solvers need dt·λ_max ≲ 2.5 with
    λ_max ~ N² (≈ 73 at N = 20), so they take dt ≤ 2/λ_max.
    """
    target = 0.05 if N <= 10 else 0.025
    if method != "fast":
        lam = max(np.abs(np.linalg.eigvals(system.A)).max(), np.abs(np.linalg.eigvals(system.window.generator)).max())
        target = min(target, 2.0 / lam)
    n_delay = max(4, math.ceil(system.delay / target - 1e-9))
    dt = system.delay / n_delay
    return dt, dt * math.ceil(t_end / dt - 1e-9)


class _Study:
    def __init__(self, plan: _Plan, method: str):
        self.plan, self.method = plan, method
        self._trims: dict = {}
        self._runs: dict = {}
        self.grids: dict[str, dict] = {}

    # --- cases -------------------------------------------------------------------------------
    def case(self, N: int, d: float, flap: bool, stations: tuple[float, ...] = (R_HISTORY,)):
        key = (N, d, flap, stations)
        if key not in self._trims:
            m = InfiniteBladeCoaxial(states=N, sigma=SIGMA, lift_slope=LIFT_SLOPE, freestream=FREESTREAM, spacing=d,
                                     flapping=FLAPPING if flap else None, stations=Stations(r=stations))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", IllConditionedBasisWarning)  # N = 20: cond(M) ≈ 3e11
                s = m.system()
            self._trims[key] = (m, s, pitch_for_loads(s, m.load_targets(_Trimmed)))
        return self._trims[key]

    def t_end(self, d: float) -> float:
        p = self.plan
        return min(p.t_cap, max(p.t_min, p.delays * d / FREESTREAM))

    def run(self, N: int, d: float, flap: bool, terminal: str = "steady"):
        key = (N, d, flap, terminal)
        if key not in self._runs:
            m, s, tr = self.case(N, d, flap)
            dt, t_end = _grid(s, N, self.t_end(d), self.method)
            dT = tr.steady.terminal if terminal == "steady" else np.zeros(s.n_costates)
            inputs = Step(tuple(tr.pitch))
            traj = solve(s, inputs=inputs, terminal=dT, method=self.method, dt=dt, t_end=t_end)
            self._runs[key] = (m, s, tr, inputs, traj)
            self.grids[f"N={N},d={d:g},flapping={flap},terminal={terminal}"] = {"dt": dt, "t_end": t_end}
        return self._runs[key]


# --- plotting helpers -----------------------------------------------------------------------------

def _state_curves(t, X, labels):
    curves, styles = {}, {}
    for j, lab in enumerate(labels):
        n = int(lab.rsplit("_", 1)[1])
        name = f"n = {n} ({'pressure' if n % 2 else 'mass source'})"
        curves[name] = (t, X[:, j])
        styles[name] = {"ls": "-" if n % 2 else "--", "lw": 1.2}
    return curves, styles


def _mark(fig, delay=None, level=None, delay_label="t̄ = d̄"):
    ax = fig.axes[0]
    if delay is not None:
        ax.axvline(delay, color="0.4", lw=0.8, ls=":", label=delay_label)
    if level is not None:
        ax.axhline(level, color="0.6", lw=0.8, ls="-.", label="(√3/4)C_T/v")
    ax.legend(fontsize=7)
    return fig


def _profile_fig(curves, title, ylabel):
    fig = time_histories(curves, title=title, ylabel=ylabel)
    fig.axes[0].set_xlabel("r̄ = r/R")
    fig.axes[0].legend(fontsize=7)
    return fig


def _settle_time(t, y, goal, tol=0.01):
    """Last time |y − goal| exceeds tol·|goal| (None if never inside by t_end)."""
    out = np.abs(y - goal) > tol * abs(goal)
    if out[-1]:
        return None
    idx = np.nonzero(out)[0]
    return float(t[idx[-1] + 1]) if idx.size else 0.0


def _slopes_at(t, y, t0, m=2):
    """One-sided slopes of y just before and after t0 (a grid node)."""
    dt = t[1] - t[0]
    k = int(round(t0 / dt))
    if k - m < 0 or k + m >= t.size:
        return None
    return {"before": float((y[k] - y[k - m]) / (m * dt)), "after": float((y[k + m] - y[k]) / (m * dt))}


def _excess_variation(y):
    """Total variation beyond the net change, ∑|Δy| − |y_end − y_0|: zero for a monotone history."""
    return float(np.sum(np.abs(np.diff(y))) - abs(y[-1] - y[0]))


def _around(t, y, t0, width):
    """y at t0 and at t0 + width (None where outside the run)."""
    at = lambda tt: float(np.interp(tt, t, y)) if tt <= t[-1] + 1e-12 else None  # noqa: E731
    return {"at": at(t0), "after": at(t0 + width), "width": width}


def _rms(y, r):
    """Disk-area RMS over r̄: (∫ y² 2r dr̄)^½."""
    return float(np.sqrt(2 * np.trapezoid(y * y * r, r)))


def ratio_sweep(spacings, r=R_RATIO, states=10):
    """Fig. 4-35: steady V_LU/V_UU at radii ``r`` for each spacing (10 states, load sharing)."""
    out = []
    for d in spacings:
        m = InfiniteBladeCoaxial(states=states, sigma=SIGMA, lift_slope=LIFT_SLOPE, freestream=FREESTREAM,
                                 spacing=float(d), stations=Stations(r=tuple(r)))
        s = m.system()
        tr = pitch_for_loads(s, m.load_targets(_Trimmed))
        out.append(tr.steady.output(s, "V_LU") / tr.steady.output(s, "V_UU"))
    return np.array(out)


# --- the study ------------------------------------------------------------------------------------

def reproduce_chapter4(out: Path, *, progress: bool = False, quick: bool = False, method: str | None = None) -> list[Path]:
    """Write the Chapter 4 figure families and ``chapter4_summary.json`` into ``out``.

    ``quick`` runs a reduced set (fewer state counts and spacings, short runs, no full co-state
    sweep) for smoke tests; ``method`` overrides the solver (default ``"fast"`` if available).
    Returns the paths written.
    """
    out = owned_directory(out, "study folder")
    plan = QUICK if quick else FULL
    st = _Study(plan, method or _method())
    written: list[Path] = []
    summary: dict = {"parameters": PARAMETERS | {"lock_number": FLAPPING.lock_number, "p_squared": FLAPPING.p_squared,
                                                  "method": st.method, "quick": quick, "alpha1_expected": ALPHA1}}
    groups = [
        ("steady states and trim", _group_steady),
        ("state and co-state histories", _group_histories),
        ("velocity profiles vs N", _group_profiles_N),
        ("components vs spacing, Fig. 4-35", _group_spacing),
        ("velocity histories", _group_velocity_histories),
        ("flapping histories", _group_flapping_b),
        ("flapping states and co-states", _group_flapping_states),
        ("flapping velocity histories", _group_flapping_velocity),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedBasisWarning)
        for _name, fn in tqdm(groups, disable=not progress, desc="chapter4", unit="group"):
            fn(st, out, written, summary)
    summary["grids"] = st.grids
    path = out / "chapter4_summary.json"
    write_text_atomic(path, json.dumps(summary, indent=2))
    written.append(path)
    return written


def _group_steady(st: _Study, out, written, summary):
    """Trim per N and d (D.24-D.39), α₁ = (√3/4)C_T/v, even states, adjoint-theorem dependence."""
    p = st.plan
    spacings = sorted(set(p.spacings) | set(p.hist_spacings) | {2.0, 5.0})
    rows, alpha = [], []
    for flap in (False, True):
        for N in p.convergence_states:
            for d in spacings:
                m, s, tr = st.case(N, d, flap)
                rows.append({"N": N, "d": d, "flapping": flap, "theta_U": float(tr.pitch[0]), "theta_L": float(tr.pitch[1])})
                if not flap:
                    i, x = m.first_pressure_state, tr.steady.x
                    even = ~m.basis.pressure_mask
                    alpha.append({"N": N, "d": d, "alpha1_U": float(x[i]), "alpha1_L": float(x[N + i]),
                                  "delta1_U": float(tr.steady.terminal[i]),
                                  "max_abs_even": float(max(np.abs(x[:N][even]).max(initial=0), np.abs(x[N:2 * N][even]).max(initial=0),
                                                            np.abs(tr.steady.terminal[even]).max(initial=0)))})
    summary["pitch"] = [r for r in rows if not r["flapping"]]
    noflap = {(r["N"], r["d"]): r for r in rows if not r["flapping"]}
    summary["pitch_flapping_max_abs_difference"] = max(
        max(abs(r["theta_U"] - noflap[r["N"], r["d"]]["theta_U"]), abs(r["theta_L"] - noflap[r["N"], r["d"]]["theta_L"]))
        for r in rows if r["flapping"])
    summary["alpha1"] = {"expected": ALPHA1, "cases": alpha,
                         "max_rel_error": max(abs(a[k] / ALPHA1 - 1) for a in alpha for k in ("alpha1_U", "alpha1_L", "delta1_U")),
                         "max_abs_even": max(a["max_abs_even"] for a in alpha)}
    # Adjoint theorem (§4.1.4): steady V_L with zero vs steady-state terminal conditions, same pitch.
    r = tuple(np.round(np.linspace(0.0, 0.95, 20), 12))
    dep = {}
    for d in p.hist_spacings:
        dep[f"{d:g}"] = {}
        for N in p.profile_states:
            m, s, tr = st.case(N, d, False, r)
            a = steady_state(s, tr.pitch, terminal="steady").output(s, "V_L")
            b = steady_state(s, tr.pitch, terminal="zero").output(s, "V_L")
            dep[f"{d:g}"][str(N)] = float(np.max(np.abs(a - b)) / np.max(np.abs(a)))
    slow = {}
    for d in p.hist_spacings:
        slow[f"{d:g}"] = {str(N): float(np.linalg.eigvals(st.case(N, d, False)[1].A).real.max()) for N in p.profile_states}
    summary["slowest_instantaneous_mode"] = {"definition": "max Re eig(A), the undelayed part of the state matrix", "by_spacing_then_N": slow}
    summary["terminal_dependence_steady"] = {"definition": "max_r |V_L(steady δ_T) − V_L(zero δ_T)| / max_r |V_L|, r̄ ∈ [0, 0.95]",
                                             "by_spacing_then_N": dep}


def _group_histories(st: _Study, out, written, summary, flap: bool = False):
    """Figs. 4-2 to 4-25 (no flapping) or 4-47 to 4-70 (flapping): α_U, α_L, δ_U(t − d̄), full δ_U."""
    p = st.plan
    cases = [(N, d) for d in p.hist_spacings for N in p.hist_states]
    first = {"alpha_U": 47, "alpha_L": 53, "delta_delayed": 59, "delta_full": 65} if flap else \
            {"alpha_U": 2, "alpha_L": 8, "delta_delayed": 14, "delta_full": 20}
    tag = "_flapping" if flap else ""
    extra = " (γ = 5, p² = 1.08)" if flap else ""
    stats = []
    full_index = {(N, d): j for j, (N, d) in enumerate(cases)}
    for (N, d), j in full_index.items():
        m, s, tr, inputs, traj = st.run(N, d, flap)
        t, dbar, labels = traj.t, s.delay, m.state_labels
        i = m.first_pressure_state
        X = {"alpha_U": traj.x[:, :N], "alpha_L": traj.x[:, N:2 * N], "delta_delayed": traj.costate}
        names = {"alpha_U": "{α_n⁰}_U", "alpha_L": "{α_n⁰}_L", "delta_delayed": "{δ_n⁰(t̄ − d̄)}_U"}
        for key in ("alpha_U", "alpha_L", "delta_delayed"):
            curves, styles = _state_curves(t, X[key], labels)
            fig = time_histories(curves, title=f"Fig. 4-{first[key] + j}: {names[key]}, {N} states, d = {d:g}{extra}",
                                 ylabel=names[key], styles=styles)
            _mark(fig, None if key == "alpha_U" else dbar, ALPHA1)
            written.append(save(fig, out / f"fig4_{first[key] + j:02d}_{key}_N{N}_d{d:g}{tag}.png"))
        # Full co-state profile δ_U(t' | t_end), back past t' = 0 where the loads vanish.
        t_end = float(t[-1])
        back = 20.0 if st.plan is QUICK else 40.0
        sl, prof = costate_profile(s, traj, inputs, t_end, span=t_end + back)
        curves, styles = _state_curves(t_end - sl, prof, labels)
        fig = time_histories(curves, title=f"Fig. 4-{first['delta_full'] + j}: {{δ_n⁰}}_U(t' | t̄ = {t_end:g}), {N} states, d = {d:g}{extra}",
                             ylabel="{δ_n⁰}_U", styles=styles)
        fig.axes[0].set_xlabel("t' (Ωt)")
        _mark(fig, t_end - dbar, ALPHA1, delay_label="t' = t̄ − d̄")
        written.append(save(fig, out / f"fig4_{first['delta_full'] + j:02d}_delta_full_N{N}_d{d:g}{tag}.png"))
        vL = traj.output(s, "V_L")[:, 0]
        row = {"N": N, "d": d, "dbar": dbar, "t_end": t_end,
               "peak_alpha1_U": float(traj.x[:, i].max()), "peak_alpha1_L": float(traj.x[:, N + i].max()),
               "peak_abs_alpha_U_any_n": float(np.abs(traj.x[:, :N]).max()), "peak_abs_alpha_L_any_n": float(np.abs(traj.x[:, N:2 * N]).max()),
               "peak_abs_delta_delayed_any_n": float(np.abs(traj.costate).max()),
               "settle_alpha1_U_1pct": _settle_time(t, traj.x[:, i], ALPHA1),
               "settle_alpha1_L_1pct": _settle_time(t, traj.x[:, N + i], ALPHA1),
               "final_rel_error_x": float(np.max(np.abs(traj.x[-1] - tr.steady.x)) / np.max(np.abs(tr.steady.x))),
               "alpha1_L_slope_at_dbar": _slopes_at(t, traj.x[:, N + i], dbar),
               "V_L_slope_at_dbar": _slopes_at(t, vL, dbar),
               "full_profile_abs_at_t'=-10": float(max(abs(np.interp(-10.0, (t_end - sl)[::-1], prof[::-1, k])) for k in range(N))),
               "full_profile_abs_at_t'=-" + f"{back:g}": float(np.max(np.abs(prof[-1])))}
        stats.append(row)
    summary["histories_flapping" if flap else "histories"] = stats
    if not flap:
        # Adjoint theorem in the transient: V_L with zero vs steady-state δ_T, same pitch, r̄ = 0.8.
        dep = {}
        for d in p.hist_spacings:
            dep[f"{d:g}"] = {}
            for N in p.profile_states:
                a = st.run(N, d, False, "steady")
                b = st.run(N, d, False, "zero")
                va, vb = a[4].output(a[1], "V_L")[:, 0], b[4].output(b[1], "V_L")[:, 0]
                dep[f"{d:g}"][str(N)] = {"max_over_run": float(np.max(np.abs(va - vb)) / np.max(np.abs(va))),
                                         "at_t_end": float(abs(va[-1] - vb[-1]) / abs(va[-1]))}
        summary["terminal_dependence_transient"] = {"definition": "|V_L(steady δ_T) − V_L(zero δ_T)| / max_t |V_L| at r̄ = 0.8",
                                                    "by_spacing_then_N": dep}


def _group_profiles_N(st: _Study, out, written, summary):
    """Figs. 4-26 to 4-29: steady V_U, V_L over r̄ for several N at d = 0.2, 1.0."""
    p = st.plan
    r = np.asarray(R_PROFILE)
    conv = {}
    for (name, first) in (("V_U", 26), ("V_L", 28)):
        for j, d in enumerate(p.hist_spacings):
            curves = {}
            for N in p.profile_states:
                m, s, tr = st.case(N, d, False, R_PROFILE)
                curves[f"{N} states"] = (r, tr.steady.output(s, name))
            written.append(save(_profile_fig(curves, f"Fig. 4-{first + j}: steady {name} over the disk, d = {d:g}", name),
                                out / f"fig4_{first + j:02d}_{name}_profile_vs_N_d{d:g}.png"))
    # Convergence in N (summary only), against the largest N, over r̄ ∈ [0, 0.95].
    inner = r <= 0.95 + 1e-12
    i08 = int(np.argmin(np.abs(r - R_HISTORY)))
    for d in p.hist_spacings:
        ref_N = max(p.convergence_states)
        prof = {N: {k: st.case(N, d, False, R_PROFILE)[2].steady.output(st.case(N, d, False, R_PROFILE)[1], k)
                    for k in ("V_U", "V_L")} for N in p.convergence_states}
        conv[f"{d:g}"] = {
            str(N): {
                "max_diff_V_U_vs_N%d" % ref_N: float(np.max(np.abs(prof[N]["V_U"] - prof[ref_N]["V_U"])[inner])),
                "max_diff_V_L_vs_N%d" % ref_N: float(np.max(np.abs(prof[N]["V_L"] - prof[ref_N]["V_L"])[inner])),
                "mean_V_U": float(2 * np.trapezoid(prof[N]["V_U"] * r, r)),  # ∫ V 2r dr̄
                "mean_V_L": float(2 * np.trapezoid(prof[N]["V_L"] * r, r)),
                "V_U_at_0.8": float(prof[N]["V_U"][i08]), "V_L_at_0.8": float(prof[N]["V_L"][i08]),
                "V_U_at_tip": float(prof[N]["V_U"][-1]), "V_L_at_tip": float(prof[N]["V_L"][-1]),
                "rms_diff_V_U_vs_N%d_over_rms" % ref_N: _rms(prof[N]["V_U"] - prof[ref_N]["V_U"], r) / _rms(prof[ref_N]["V_U"], r),
                "rms_diff_V_L_vs_N%d_over_rms" % ref_N: _rms(prof[N]["V_L"] - prof[ref_N]["V_L"], r) / _rms(prof[ref_N]["V_L"], r),
                "max_diff_V_L_vs_N%d_r<=0.8" % ref_N: float(np.max(np.abs(prof[N]["V_L"] - prof[ref_N]["V_L"])[r <= 0.8 + 1e-12])),
            } for N in p.convergence_states}
    summary["profiles_vs_N"] = conv


def _group_spacing(st: _Study, out, written, summary):
    """Figs. 4-30 to 4-37: components at d = 0.01 … 10 (10 states), V_LU/V_UU vs d, V_U and V_L vs d."""
    p = st.plan
    r = np.asarray(R_PROFILE)
    inner = r <= 0.95 + 1e-12
    comps = ("V_UU", "V_UL", "V_LU", "V_LL")
    per_d = {}
    for j, d in enumerate(p.spacings):
        m, s, tr = st.case(10, d, False, R_PROFILE)
        y = {k: tr.steady.output(s, k) for k in comps + ("V_U", "V_L")}
        styles = {"V_UL": {"ls": "--"}, "V_LL": {"ls": "--"}}
        fig = _profile_fig({k: (r, y[k]) for k in comps}, f"Fig. 4-{30 + j}: velocity components, 10 states, d = {d:g}", "velocity / ΩR")
        for line in fig.axes[0].lines:
            line.set_linestyle(styles.get(line.get_label(), {}).get("ls", "-"))
        fig.axes[0].legend(fontsize=7)
        written.append(save(fig, out / f"fig4_{30 + j:02d}_components_d{d:g}.png"))
        vu = y["V_U"][inner]
        mid = r <= R_HISTORY + 1e-12
        gap = np.abs(y["V_U"] - y["V_L"])
        per_d[f"{d:g}"] = {
            "max_abs_V_U_minus_V_L_r<=0.8": float(gap[mid].max()),
            "rel_max_abs_V_U_minus_V_L_r<=0.8": float(gap[mid].max() / np.max(np.abs(y["V_U"][mid]))),
            "r_of_max_gap_r<=0.95": float(r[inner][np.argmax(gap[inner])]),
            "rms_V_U_minus_V_L_over_rms_V_U": _rms(y["V_U"] - y["V_L"], r) / _rms(y["V_U"], r),
            "tip": {k: float(y[k][-1]) for k in comps + ("V_U", "V_L")},
            "max_abs_V_U_minus_V_L": float(np.max(np.abs(y["V_U"] - y["V_L"])[inner])),
            "rel_max_abs_V_U_minus_V_L": float(np.max(np.abs(y["V_U"] - y["V_L"])[inner]) / np.max(np.abs(vu))),
            "rel_max_abs_V_UU_minus_V_LU": float(np.max(np.abs(y["V_UU"] - y["V_LU"])[inner]) / np.max(np.abs(y["V_UU"][inner]))),
            "rel_max_abs_V_UL_minus_V_LL": float(np.max(np.abs(y["V_UL"] - y["V_LL"])[inner]) / np.max(np.abs(y["V_LL"][inner]))),
            "mean_V_U": float(2 * np.trapezoid(y["V_U"] * r, r)), "mean_V_L": float(2 * np.trapezoid(y["V_L"] * r, r)),
            "theta_U": float(tr.pitch[0]), "theta_L": float(tr.pitch[1]),
        }
    summary["components_vs_spacing"] = {"states": 10, "r_range": [0.0, 0.95], "by_spacing": per_d}
    # Fig. 4-35.
    ds = np.asarray(p.ratio_spacings, dtype=float)
    ratio = ratio_sweep(ds)
    fig = time_histories({f"r̄ = {ri:g}": (ds, ratio[:, k]) for k, ri in enumerate(R_RATIO)},
                         title="Fig. 4-35: V_LU / V_UU against spacing d (10 states, steady)", ylabel="V_LU / V_UU")
    ax = fig.axes[0]
    ax.set_xscale("log")
    ax.set_xlabel("rotor spacing d (rotor radii)")
    ax.axhline(2.0, color="0.5", lw=0.8, ls=":", label="momentum theory: 2")
    ax.plot([2.0, 5.0, 10.0], [1.92, 1.99, 2.0], "kx", label="dissertation (§4.2.3)")
    ax.legend(fontsize=8)
    written.append(save(fig, out / "fig4_35_ratio_V_LU_V_UU.png"))
    summary["fig4_35"] = {"r": list(R_RATIO), "d": ds.tolist(), "ratio": ratio.tolist(),
                          "at": {f"{d:g}": ratio[int(np.argmin(np.abs(ds - d)))].tolist() for d in (2.0, 5.0, 10.0) if np.min(np.abs(ds - d)) < 1e-9}}
    # Figs. 4-36, 4-37.
    for name, num in (("V_U", 36), ("V_L", 37)):
        curves = {f"d = {d:g}": (r, st.case(10, d, False, R_PROFILE)[2].steady.output(st.case(10, d, False, R_PROFILE)[1], name))
                  for d in p.spacings}
        written.append(save(_profile_fig(curves, f"Fig. 4-{num}: steady {name}, 10 states, varied spacing", name),
                            out / f"fig4_{num}_{name}_profile_vs_d.png"))


def _velocity_histories(st: _Study, out, written, summary, flap: bool):
    p = st.plan
    nums = (71, 72, 73, 74) if flap else (38, 39, 40, 41)
    tag = "_flapping" if flap else ""
    extra = " (γ = 5, p² = 1.08)" if flap else ""
    stats = {"vs_N_d0.2": {}, "vs_d_N10": {}}
    for name, num in (("V_U", nums[0]), ("V_L", nums[1])):
        curves = {}
        for N in p.profile_states:
            m, s, tr, inputs, traj = st.run(N, 0.2, flap)
            y = traj.output(s, name)[:, 0]
            curves[f"{N} states"] = (traj.t, y)
            ss = float(tr.steady.output(s, name)[0])
            stats["vs_N_d0.2"].setdefault(str(N), {})[name] = {
                "steady": ss, "final": float(y[-1]), "max": float(y.max()), "min_after_peak": float(y[int(np.argmax(y)):].min()),
                "overshoot_rel": float((y.max() - ss) / ss), "excess_variation_rel": _excess_variation(y) / ss,
                "t_end": float(traj.t[-1])}
        fig = _mark(time_histories(curves, title=f"Fig. 4-{num}: {name} at r̄ = 0.8, varied N, d = 0.2{extra}", ylabel=name), 0.2 / FREESTREAM)
        written.append(save(fig, out / f"fig4_{num}_{name}_history_vs_N_d0.2{tag}.png"))
    for name, num in (("V_U", nums[2]), ("V_L", nums[3])):
        curves = {}
        for d in p.spacings:
            m, s, tr, inputs, traj = st.run(10, d, flap)
            y = traj.output(s, name)[:, 0]
            curves[f"d = {d:g}"] = (traj.t, y)
            ss = float(tr.steady.output(s, name)[0])
            stats["vs_d_N10"].setdefault(f"{d:g}", {})[name] = {
                "steady": ss, "final": float(y[-1]), "max": float(y.max()), "dbar": s.delay,
                "settle_1pct": _settle_time(traj.t, y, ss), "slope_at_dbar": _slopes_at(traj.t, y, s.delay),
                "rel_to_steady_at_dbar_and_after": {k: (v / ss if isinstance(v, float) and k != "width" else v)
                                                     for k, v in _around(traj.t, y, s.delay, min(5.0, s.delay)).items()},
                "rel_to_steady_around_dbar": {f"{off:+g}": float(np.interp(s.delay + off, traj.t, y) / ss)
                                              for off in (-20.0, -10.0, -5.0, -2.0, 0.0, 2.0, 5.0, 10.0)
                                              if 0.0 <= s.delay + off <= traj.t[-1]},
                "excess_variation_rel": _excess_variation(y) / ss, "t_end": float(traj.t[-1])}
        fig = time_histories(curves, title=f"Fig. 4-{num}: {name} at r̄ = 0.8, 10 states, varied spacing{extra}", ylabel=name)
        fig.axes[0].set_xscale("symlog", linthresh=10.0)
        for d in p.spacings:
            fig.axes[0].axvline(d / FREESTREAM, color="0.7", lw=0.6, ls=":")
        written.append(save(fig, out / f"fig4_{num}_{name}_history_vs_d{tag}.png"))
    summary["velocity_histories_flapping" if flap else "velocity_histories"] = stats


def _group_velocity_histories(st, out, written, summary):
    """Figs. 4-38 to 4-41: V_U, V_L at r̄ = 0.8 over time, varied N (d = 0.2) and varied d (N = 10)."""
    _velocity_histories(st, out, written, summary, flap=False)


def _group_flapping_b(st: _Study, out, written, summary):
    """Figs. 4-42 to 4-46: flapping angles b_U, b_L (γ = 5, p² = 1.08)."""
    p = st.plan
    stats = {}
    for name, num in (("b_U", 42), ("b_L", 43)):
        curves = {}
        for d in p.spacings:
            m, s, tr, inputs, traj = st.run(10, d, True)
            y = traj.x[:, m.state_groups()[name][0]]
            curves[f"d = {d:g}"] = (traj.t, y)
            stats.setdefault("vs_d_N10", {}).setdefault(f"{d:g}", {})[name] = {
                "peak": float(y.max()), "t_peak": float(traj.t[np.argmax(y)]), "final": float(y[-1]), "dbar": s.delay,
                "rel_change_after_dbar": _around(traj.t, y, s.delay, min(5.0, s.delay))}
        fig = time_histories(curves, title=f"Fig. 4-{num}: {name}, 10 states, varied spacing", ylabel=name)
        fig.axes[0].set_xscale("symlog", linthresh=10.0)
        written.append(save(fig, out / f"fig4_{num}_{name}_vs_d.png"))
    for name, num, d in (("b_U", 44, 0.2), ("b_L", 45, 0.2), ("b_L", 46, p.flap_b_states_spacing)):
        curves = {}
        for N in p.profile_states:
            m, s, tr, inputs, traj = st.run(N, d, True)
            y = traj.x[:, m.state_groups()[name][0]]
            curves[f"{N} states"] = (traj.t, y)
            stats.setdefault(f"vs_N_d{d:g}", {}).setdefault(str(N), {})[name] = {"peak": float(y.max()), "final": float(y[-1])}
        fig = _mark(time_histories(curves, title=f"Fig. 4-{num}: {name}, varied N, d = {d:g}", ylabel=name), d / FREESTREAM)
        written.append(save(fig, out / f"fig4_{num}_{name}_vs_N_d{d:g}.png"))
    # Steady flapping angle: b = (γ/2p²)(θ/4 − B̃ᵀα − …), the same trim as without flapping.
    summary["flapping_angles"] = stats


def _group_flapping_states(st, out, written, summary):
    """Figs. 4-47 to 4-70: the state and co-state families with flapping."""
    _group_histories(st, out, written, summary, flap=True)


def _group_flapping_velocity(st, out, written, summary):
    """Figs. 4-71 to 4-74: velocity histories at r̄ = 0.8 with flapping."""
    _velocity_histories(st, out, written, summary, flap=True)

