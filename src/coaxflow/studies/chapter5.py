"""Chapter 5 figure families (Figs. 5-1 to 5-54) and their key numbers, regenerated.

Parameters of §5.3: θ_U = θ_L = 0.1605 (pitch mode), σ = 0.1, a = 5.73, climb η = 0.1 (θ =
6C_T/(σa) + 1.5η with C_T = 0.001), v = 0.1 (so d̄ = d/v as in Chapters 4-5), blade flapping with
γ = 5, p² = 1.08 in every run (§5.3 lists them among the fixed parameters), axial flow (μ = 0),
zero terminal values (§5.1), N = 2 states per harmonic, velocities at r̄ = 0.8, ψ = 0 unless a
figure varies them.  Runs start from rest (§3.2.4) and are integrated by ``fast`` with 40 steps
per blade period (2π/Q, or 4π/Q for an even Q with flapping: 64 steps there).

Markers on the time histories: t̄ = d̄ (black), the passages of a blade of the rotor over ψ = 0
(red, dotted; at t = 2πk/Q for both rotors) and, on the lower disk, the arrival of the sheets the
upper rotor's blades shed when passing ψ = 0 (purple, dashed; at 2πk/Q + d̄).

Every number in ``chapter5_summary.json`` is measured from these runs; docs/chapter5.md sets it
beside the statements of §5.3.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from coaxflow.inputs import Step, WithFixed
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.infinite import Stations
from coaxflow.models.poc import Flapping
from coaxflow.paths import owned_directory, write_text_atomic
from coaxflow.plots import save, time_histories
from coaxflow.solvers import solve

__all__ = ["reproduce_chapter5", "PARAMETERS", "case"]

THETA, SIGMA, ETA, FREESTREAM, LIFT_SLOPE, STATES = 0.1605, 0.1, 0.1, 0.1, 5.73, 2
FLAPPING = Flapping(lock_number=5.0, p_squared=1.08)
PARAMETERS = {"theta": THETA, "sigma": SIGMA, "climb": ETA, "freestream": FREESTREAM, "lift_slope": LIFT_SLOPE,
              "states_per_harmonic": STATES, "lock_number": 5.0, "p_squared": 1.08, "terminal": "zero"}  # fmt: skip
PSI_STATIONS = (0.0, 40.0, 80.0, 120.0, 160.0, 200.0, 240.0, 280.0, 320.0)
T_END = 40.0  # Ωt: a little over six revolutions, past 2d̄ for d ≤ 1.9 is not needed; d̄ ≤ 20


@dataclass
class _Run:
    model: FiniteBladeCoaxial
    system: object
    traj: object

    def out(self, name, psi=0.0):
        j = PSI_STATIONS.index(psi)
        return self.traj.output(self.system, name)[:, j]


_CACHE: dict = {}


def case(Q: int, M: int, d: float, *, t_end: float = T_END) -> _Run:
    """One run of §5.3's rotor (cached): Q blades, M harmonics, spacing d."""
    key = (Q, M, round(d, 6), t_end)
    if key not in _CACHE:
        model = FiniteBladeCoaxial(blades=Q, harmonics=M, states=STATES, sigma=SIGMA, lift_slope=LIFT_SLOPE,
                                   freestream=FREESTREAM, climb=ETA, spacing=d, flapping=FLAPPING,
                                   stations=Stations((0.8,), PSI_STATIONS))  # fmt: skip
        system = model.system()
        T = system.dynamics_period
        P = 64 if (Q % 2 == 0) else 40
        dt = T / P
        n = math.ceil(t_end / dt)
        traj = solve(system, inputs=WithFixed(Step((THETA, THETA)), (ETA,)), terminal=np.zeros(system.n_costates),
                     method="fast", dt=dt, t_end=n * dt)  # fmt: skip
        _CACHE[key] = _Run(model, system, traj)
    return _CACHE[key]


def _markers(fig, run: _Run, *, lower: bool):
    ax = fig.axes[0]
    d_bar = run.system.delay
    t_end = run.traj.t[-1]
    Q = run.model.blades
    ax.axvline(d_bar, color="black", lw=1.0)
    for k in range(int(t_end / (2 * math.pi / Q)) + 1):
        tp = 2 * math.pi * k / Q
        ax.axvline(tp, color="red", lw=0.5, ls=":")
        if lower and tp + d_bar <= t_end:
            ax.axvline(tp + d_bar, color="purple", lw=0.5, ls="--")
    return fig


def _family(runs: dict, name: str, title: str, ylabel: str, *, lower: bool, psi=0.0):
    curves = {label: (r.traj.t, r.out(name, psi)) for label, r in runs.items()}
    fig = time_histories(curves, title=title, ylabel=ylabel)
    ax = fig.axes[0]
    for r in runs.values():  # t̄ = d̄ of each case
        ax.axvline(r.system.delay, color="black", lw=0.6, alpha=0.6)
    return fig


def _last_rev(run: _Run, name: str, psi=0.0) -> np.ndarray:
    t = run.traj.t
    return run.out(name, psi)[t >= t[-1] - 2 * math.pi]


def _peaks_per_rev(y: np.ndarray) -> int:
    return int(np.sum((y[1:-1] > y[:-2]) & (y[1:-1] > y[2:])))


def reproduce_chapter5(out: Path, *, progress: bool = False, quick: bool = False) -> list[Path]:
    """Write Figs. 5-1 to 5-54 and ``chapter5_summary.json`` into ``out``.

    ``quick`` (smoke tests) runs Q = 3 with M = 3 at two spacings, one harmonic family and one
    contour only.
    """
    from coaxflow.config import parse_config
    from coaxflow.contours import disk_contour, disk_field
    from coaxflow.solution import to_dataset

    out = owned_directory(out, "study folder")
    written: list[Path] = []
    summary: dict = {"parameters": PARAMETERS, "figures": {}}
    sp_U = (0.1, 0.3) if quick else (0.1, 0.2, 0.3, 0.4, 0.5)
    sp_L1 = (0.1, 0.5) if quick else (0.1, 0.3, 0.5, 0.7, 0.9)
    sp_L2 = () if quick else (1.1, 1.3, 1.5, 1.7, 1.9)
    fams_U = ((3, 3),) if quick else ((3, 3), (3, 6), (4, 4), (4, 8))
    fams_L = ((3, 3),) if quick else ((3, 3), (4, 4))
    harm = {3: (3, 6) if quick else (3, 6, 9, 12), 4: () if quick else (4, 8, 12, 16)}
    harm_d = (0.1,) if quick else (0.1, 0.5, 1.0, 2.0)
    total = (len(fams_U) * len(sp_U) + len(fams_L) * (len(sp_L1) + len(sp_L2))
             + sum(len(v) for v in harm.values()) * len(harm_d))  # fmt: skip
    bar = tqdm(total=total, disable=not progress, desc="chapter5 runs", unit="run")

    def get(Q, M, d):
        r = case(Q, M, d)
        bar.update(1)
        return r

    def write(fig, fname, caption):
        written.append(save(fig, out / fname))
        summary["figures"][fname] = caption

    # ---- Figs. 5-1 to 5-4: V_U vs spacing ------------------------------------------------------
    fig_no = 1
    vu_changes = {}
    for Q, M in fams_U:
        runs = {f"d = {d:g}": get(Q, M, d) for d in sp_U}
        write(_family(runs, "V_U", f"Fig. 5-{fig_no}: V_U, Q = {Q}, M = {M}, d = {sp_U[0]:g}–{sp_U[-1]:g}", "V_U / ΩR", lower=False),
              f"fig5_{fig_no:02d}_V_U_Q{Q}_M{M}.png", f"V_U at r = 0.8, ψ = 0, Q = {Q}, M = {M}, varied spacing")  # fmt: skip
        last = {d: _last_rev(runs[f"d = {d:g}"], "V_U") for d in sp_U}
        vu_changes[f"Q{Q}M{M}"] = {f"{a:g}->{b:g}": float(np.abs(last[b] - last[a]).max() / np.abs(last[a]).max())
                                   for a, b in zip(sp_U[:-1], sp_U[1:])}  # fmt: skip
        fig_no += 1
    summary["V_U_change_between_spacings_last_rev"] = vu_changes
    fig_no = 5
    # ---- Figs. 5-5 to 5-8: V_L vs spacing (two ranges) -------------------------------------------
    for Q, M in fams_L:
        for rng in (sp_L1, sp_L2):
            if not rng:
                fig_no += 1
                continue
            runs = {f"d = {d:g}": get(Q, M, d) for d in rng}
            fig = _family(runs, "V_L", f"Fig. 5-{fig_no}: V_L, Q = {Q}, M = {M}, d = {rng[0]:g}–{rng[-1]:g}", "V_L / ΩR", lower=True)
            write(fig, f"fig5_{fig_no:02d}_V_L_Q{Q}_M{M}_d{rng[0]:g}-{rng[-1]:g}.png", f"V_L at r = 0.8, ψ = 0, Q = {Q}, M = {M}, spacing {rng[0]:g}–{rng[-1]:g}")
            fig_no += 1
    # ---- Figs. 5-9 to 5-12: components at d = 0.1 and 0.5 ---------------------------------------
    fig_no = 9
    comps = {}
    for Q, M in fams_L:
        for d in (0.1, 0.5):
            r = get(Q, M, d)
            curves = {n: (r.traj.t, r.out(n)) for n in ("V_UU", "V_UL", "V_LL", "V_LU")}
            fig = _markers(time_histories(curves, title=f"Fig. 5-{fig_no}: velocity components, Q = {Q}, M = {M}, d = {d:g}", ylabel="V / ΩR"), r, lower=True)
            write(fig, f"fig5_{fig_no:02d}_components_Q{Q}_M{M}_d{d:g}.png", f"V_UU, V_UL, V_LL, V_LU at r = 0.8, ψ = 0; Q = {Q}, M = {M}, d = {d:g}")
            comps[f"Q{Q}M{M}_d{d:g}"] = {n: float(np.mean(_last_rev(r, n))) for n in ("V_UU", "V_UL", "V_LL", "V_LU")}
            fig_no += 1
    summary["components_mean_last_rev"] = comps
    # ---- Figs. 5-13 to 5-20: V_LL and V_LU vs spacing -------------------------------------------
    fig_no = 13
    for name in ("V_LL", "V_LU"):
        for Q, M in fams_L:
            for rng in (sp_L1, sp_L2):
                if rng:
                    runs = {f"d = {d:g}": get(Q, M, d) for d in rng}
                    fig = _family(runs, name, f"Fig. 5-{fig_no}: {name}, Q = {Q}, M = {M}, d = {rng[0]:g}–{rng[-1]:g}", f"{name} / ΩR", lower=True)
                    write(fig, f"fig5_{fig_no:02d}_{name}_Q{Q}_M{M}_d{rng[0]:g}-{rng[-1]:g}.png", f"{name} at r = 0.8, ψ = 0, Q = {Q}, M = {M}")
                fig_no += 1
    # ---- Figs. 5-21 to 5-40: harmonics -------------------------------------------------------------
    harmonic_figs = [  # (fig, quantity, Q, d)
        (21, "V_U", 3, 0.1), (22, "V_U", 3, 2.0), (23, "V_U", 4, 0.1), (24, "V_U", 4, 2.0),
        (25, "V_L", 3, 0.1), (26, "V_L", 3, 0.5), (27, "V_L", 3, 1.0), (28, "V_L", 3, 2.0),
        (29, "V_L", 4, 0.1), (30, "V_L", 4, 0.5), (31, "V_L", 4, 1.0), (32, "V_L", 4, 2.0),
        (33, "V_LL", 3, 0.1), (34, "V_LL", 3, 1.0), (35, "V_LL", 4, 0.1), (36, "V_LL", 4, 1.0),
        (37, "V_LU", 3, 0.1), (38, "V_LU", 3, 1.0), (39, "V_LU", 4, 0.1), (40, "V_LU", 4, 1.0),
    ]  # fmt: skip
    conv_M = {}
    for fig_id, name, Q, d in harmonic_figs:
        if not harm[Q] or d not in harm_d:
            continue
        runs = {f"M = {M}": get(Q, M, d) for M in harm[Q]}
        fig = _markers(_family(runs, name, f"Fig. 5-{fig_id}: {name}, Q = {Q}, d = {d:g}, varied harmonics", f"{name} / ΩR",
                               lower=name != "V_U"), next(iter(runs.values())), lower=name != "V_U")  # fmt: skip
        write(fig, f"fig5_{fig_id:02d}_{name}_Q{Q}_d{d:g}_harmonics.png", f"{name} at r = 0.8, ψ = 0, Q = {Q}, d = {d:g}, M = {harm[Q]}")
        ref = _last_rev(runs[f"M = {harm[Q][-1]}"], name)
        conv_M[f"fig5_{fig_id}"] = {lab: float(np.abs(_last_rev(r, name) - ref).max() / np.abs(ref).max()) for lab, r in runs.items()}
    summary["harmonics_difference_to_highest_M_last_rev"] = conv_M
    # ---- Figs. 5-41 to 5-48: flapping --------------------------------------------------------------
    flap_d = (0.1, 0.5) if quick else (0.1, 0.5, 1.0, 1.5, 1.9)
    flap = {}
    for fig_id, name, Q, M in ((41, "b_U", 3, 3), (42, "b_U", 4, 4), (43, "b_L", 3, 3), (44, "b_L", 4, 4)):
        if (Q, M) not in fams_L:
            continue
        runs = {f"d = {d:g}": get(Q, M, d) for d in flap_d if (d in sp_L1 + sp_L2 or d in sp_U)}
        curves = {lab: (r.traj.t, r.traj.output(r.system, name)[:, 0]) for lab, r in runs.items()}
        fig = time_histories(curves, title=f"Fig. 5-{fig_id}: {name} (blade 1), Q = {Q}, M = {M}, varied spacing", ylabel=f"{name} (rad)")
        write(fig, f"fig5_{fig_id:02d}_{name}_Q{Q}_M{M}.png", f"{name} of blade 1, Q = {Q}, M = {M}, varied spacing")
        r01 = runs.get("d = 0.1")
        if r01 is not None:  # the 2Q-per-rev ripple at d = 0.1
            y = r01.traj.output(r01.system, name)[:, 0]
            y = y[r01.traj.t >= r01.traj.t[-1] - 4 * math.pi]
            spec = np.abs(np.fft.rfft(y - y.mean()))
            freq = np.fft.rfftfreq(y.size, d=r01.traj.t[1] - r01.traj.t[0]) * 2 * math.pi  # per rev
            flap[f"{name}_Q{Q}M{M}_d0.1_dominant_per_rev"] = float(freq[np.argmax(spec[1:]) + 1])
    for fig_id, name, d in ((45, "b_U", 0.1), (46, "b_L", 0.1), (47, "b_L", 1.0), (48, "b_L", 2.0)):
        if d not in harm_d or not harm[3]:
            continue
        runs = {f"M = {M}": get(3, M, d) for M in harm[3]}
        curves = {lab: (r.traj.t, r.traj.output(r.system, name)[:, 0]) for lab, r in runs.items()}
        fig = time_histories(curves, title=f"Fig. 5-{fig_id}: {name} (blade 1), Q = 3, d = {d:g}, varied harmonics", ylabel=f"{name} (rad)")
        write(fig, f"fig5_{fig_id:02d}_{name}_Q3_d{d:g}_harmonics.png", f"{name} of blade 1, Q = 3, d = {d:g}, M = {harm[3]}")
        ref = runs[f"M = {harm[3][-1]}"].traj.output(runs[f"M = {harm[3][-1]}"].system, name)[:, 0]
        flap[f"fig5_{fig_id}_{name}_d{d:g}_max_diff_to_M{harm[3][-1]}"] = {
            lab: float(np.abs(r.traj.output(r.system, name)[:, 0] - ref).max() / np.abs(ref).max()) for lab, r in runs.items()}
    summary["flapping"] = flap
    # ---- Figs. 5-49 to 5-51: azimuth -----------------------------------------------------------------
    for fig_id, Q, M, d in ((49, 3, 3, 0.5), (50, 4, 4, 0.9), (51, 4, 4, 2.0)):
        if (Q, M) not in fams_L or d not in (sp_L1 + sp_L2 + sp_U + harm_d):
            continue
        r = get(Q, M, d)
        curves = {f"ψ = {p:g}°": (r.traj.t, r.out("V_L", p)) for p in PSI_STATIONS[:5]}
        fig = time_histories(curves, title=f"Fig. 5-{fig_id}: V_L at several azimuths, d = {d:g}, Q = {Q}, M = {M}", ylabel="V_L / ΩR")
        fig.axes[0].axvline(r.system.delay, color="black", lw=1.0)
        write(fig, f"fig5_{fig_id:02d}_V_L_azimuths_Q{Q}_M{M}_d{d:g}.png", f"V_L at r = 0.8 and ψ = {PSI_STATIONS[:5]}°, Q = {Q}, M = {M}, d = {d:g}")
    # ---- Figs. 5-52 to 5-54: contours over the disks ---------------------------------------------------
    import matplotlib.pyplot as plt

    c_d = (0.1,) if quick else (0.1, 0.5, 1.0)
    c_M = (3,) if quick else (3, 6, 9, 12)

    def dataset(r: _Run):
        cfg = parse_config({"model": {"kind": "finite-blade", "blades": r.model.blades, "harmonics": r.model.harmonics,
                                      "states": STATES, "sigma": SIGMA, "lift_slope": LIFT_SLOPE, "freestream": FREESTREAM,
                                      "climb": ETA, "spacing": r.model.spacing, "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
                            "trim": {"mode": "pitch", "theta_U": THETA, "theta_L": THETA},
                            "solver": {"dt": float(r.traj.t[1]), "t_end": float(r.traj.t[-1]), "terminal": "zero"},
                            "output": {"r": [0.8], "psi_deg": list(PSI_STATIONS)}})  # fmt: skip
        return to_dataset(model=r.model, system=r.system, traj=r.traj, pitch=np.array([THETA, THETA]), config=cfg)

    for fig_id, name, t_c in ((52, "V_U", 9 * math.pi), (53, "V_L", 9 * math.pi)):
        fig, axes = plt.subplots(len(c_d), len(c_M), subplot_kw={"projection": "polar"},
                                 figsize=(3.2 * len(c_M), 3.2 * len(c_d)), constrained_layout=True, squeeze=False)  # fmt: skip
        for i, d in enumerate(c_d):
            for j, M in enumerate(c_M):
                fld = disk_field(dataset(case(3, M, d)), t_c)
                disk_contour(fld, name, ax=axes[i, j], title=f"d = {d:g}, M = {M}, Ωt = {fld.attrs['t'] / math.pi:.3g}π")
        fig.suptitle(f"Fig. 5-{fig_id}: {name} over the {'upper' if name == 'V_U' else 'lower'} disk, Q = 3 (red: blades"
                     + (", black dashed: arriving vortex sheets)" if name == "V_L" else ")"))  # fmt: skip
        write(fig, f"fig5_{fig_id}_contours_{name}.png", f"{name} over the disk at Ωt ≈ 9π, Q = 3, d = {c_d}, M = {c_M}")
    times54 = (10 * math.pi,) if quick else (10 * math.pi, 10.22 * math.pi, 10.44 * math.pi)
    d54 = (0.1,) if quick else (0.1, 0.5)
    M54 = 3 if quick else 12
    fig, axes = plt.subplots(len(d54), len(times54), subplot_kw={"projection": "polar"},
                             figsize=(3.2 * len(times54), 3.2 * len(d54)), constrained_layout=True, squeeze=False)  # fmt: skip
    for i, d in enumerate(d54):
        for j, t_c in enumerate(times54):
            fld = disk_field(dataset(case(3, M54, d)), t_c)
            disk_contour(fld, "V_L", ax=axes[i, j], title=f"d = {d:g}, Ωt = {fld.attrs['t'] / math.pi:.4g}π")
    fig.suptitle(f"Fig. 5-54: V_L over the lower disk, Q = 3, M = {M54}, at several times")
    write(fig, "fig5_54_contours_V_L_times.png", f"V_L over the lower disk, Q = 3, M = {M54}, d = {d54}, Ωt ≈ {[round(t / math.pi, 2) for t in times54]}π")
    bar.close()
    # ---- key numbers of §5.3 -----------------------------------------------------------------------------
    key = {}
    r33 = case(3, 3, 0.1)
    t = r33.traj.t
    vu = _last_rev(r33, "V_U")
    key["Q3M3_d0.1_V_U_peaks_per_rev"] = _peaks_per_rev(vu)
    if not quick:
        r44 = case(4, 4, 0.1)
        vu4 = _last_rev(r44, "V_U")
        key["Q4M4_d0.1_V_U_peaks_per_rev"] = _peaks_per_rev(vu4)
        key["V_U_mean_last_rev"] = {"Q3M3": float(vu.mean()), "Q4M4": float(vu4.mean())}
        key["V_U_peak_to_peak_last_rev"] = {"Q3M3": float(np.ptp(vu)), "Q4M4": float(np.ptp(vu4))}
    # where a blade passage (t = 2πk/Q) sits between the neighbouring minimum and maximum of V_U, M = Q
    y = r33.out("V_U")
    late = t >= t[-1] - 2 * math.pi
    tp = [2 * math.pi * k / 3 for k in range(int(t[-1] / (2 * math.pi / 3)) + 1) if 2 * math.pi * k / 3 >= t[late][0] + 0.3]
    fracs = []
    for tk in tp[:3]:
        i = int(np.argmin(np.abs(t - tk)))
        w = slice(max(i - 25, 0), min(i + 25, t.size))
        i_min, i_max = int(np.argmin(y[w])) + w.start, int(np.argmax(y[w])) + w.start
        if i_max != i_min:
            fracs.append(float((t[i] - t[i_min]) / (t[i_max] - t[i_min])))
    key["Q3M3_d0.1_blade_passage_between_min_and_max"] = fracs
    key["delay_d_bar"] = {f"d={d:g}": case(3, 3, d).system.delay for d in sp_L1}
    summary["key_numbers"] = key
    path = out / "chapter5_summary.json"
    write_text_atomic(path, json.dumps(summary, indent=2, default=float))
    written.append(path)
    return written
