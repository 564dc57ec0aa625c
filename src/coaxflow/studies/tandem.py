"""Tandem and side-by-side rotors (issue 24): two rotors whose hubs are offset horizontally.

Cases: the §5.3 rotor (Q = 3, σ = 0.1, a = 5.73, γ = 5, p² = 1.08, v = 0.1, no climb), both
rotors at C_T = 0.005 each, in hover and at μ = 0.1, 0.2:

* a tandem pair, the second rotor 1.7 R aft and 0.1 R below the first (the disks overlap);
* a side-by-side pair, the second rotor 2.2 R to the side (ψ = 90°) in the first rotor's plane,
  counter-rotating.

The periodic steady state comes from harmonic balance (load sharing: equal thrust); the disk fields
from the model's own velocity maps; the thrust and induced torque from the blade elements
(:func:`coaxflow.performance.steady_performance`).  The isolated rotor is the same rotor alone
(``rotors = 1``) at the same C_T and μ.

Figures: the velocity over both disks at Ωt = 0 for each case and μ with the overlap (the other
disk's rim) and the first rotor's wake footprint on the second disk (its rim traced along the wake)
marked; the second (rear / right) rotor's thrust share at equal collective and its induced-power
penalty at equal thrust against the offset; the interference against the isolated-rotor limit at
large offsets (log–log, with the ℓ⁻³ of the potential field).
"""

from __future__ import annotations

import json
import math
from collections import namedtuple
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from coaxflow.models.base import Stations
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.poc import Flapping
from coaxflow.paths import owned_directory, write_text_atomic
from coaxflow.performance import steady_performance
from coaxflow.plots import save
from coaxflow.tandem_coupling import wake_share
from coaxflow.trim import periodic_steady_state, pitch_for_loads

__all__ = ["reproduce_tandem", "CASES", "ADVANCE_RATIOS", "pair_point"]

ADVANCE_RATIOS = (0.0, 0.1, 0.2)
#: name → (offset, spacing): the issue's two pairs.
CASES = {"tandem": ((1.7, 0.0), 0.1), "side-by-side": ((0.0, 2.2), 0.0)}
FLOW = 0.1
C_T = 0.005
FLAPPING = Flapping(lock_number=5.0, p_squared=1.08)
_Trim = namedtuple("_Trim", "C_T")


def _model(offset, spacing, mu, *, harmonics, states, rotors=2) -> FiniteBladeCoaxial:
    return FiniteBladeCoaxial(blades=3, harmonics=harmonics, states=states, sigma=0.1, lift_slope=5.73, freestream=FLOW,
                              advance_ratio=mu, spacing=spacing if rotors == 2 else 1.0, flapping=FLAPPING,
                              stations=Stations((0.7,), (0.0, 90.0, 180.0, 270.0)),
                              roles=("U", "L")[:rotors], offset=offset if rotors == 2 else (0.0, 0.0))  # fmt: skip


def _steady(system, pitch):
    return periodic_steady_state(system, system.full_input(tuple(pitch))) if system.is_periodic else None


def isolated_point(mu, *, harmonics, states) -> dict:
    """The isolated rotor at C_T: its collective and induced torque (blade elements)."""
    model = _model((0.0, 0.0), 1.0, mu, harmonics=harmonics, states=states, rotors=1)
    system = model.system()
    tr = pitch_for_loads(system, model.load_targets(_Trim(C_T)))
    perf = steady_performance(model, system, tr.steady)
    return {"theta": float(tr.pitch[0]), "C_T": perf.rotors[0].C_T, "C_Qi": perf.rotors[0].C_Qi}


def pair_point(offset, spacing, mu, *, harmonics, states, theta_iso: float, iso_Qi: float, fields: bool = False) -> dict:
    """One pair: equal thrust (load sharing) and equal collective (the isolated rotor's θ).

    Returns the collectives and each rotor's induced-power penalty at equal thrust (C_Qi/C_Qi,isolated − 1
    and C_Qi − C_Qi,isolated), the second rotor's thrust share C_T,L/(C_T,U + C_T,L) and each rotor's
    C_T/C_T,isolated at equal collective, and the second disk's share inside the first wake; with
    ``fields`` also the disk velocities at Ωt = 0 on a polar grid of each disk.
    """
    model = _model(offset, spacing, mu, harmonics=harmonics, states=states)
    system = model.system()
    tr = pitch_for_loads(system, model.load_targets(_Trim(C_T)))
    perf = steady_performance(model, system, tr.steady)
    U, L = perf.rotors
    same = _steady(system, (theta_iso, theta_iso))
    if same is None:
        from coaxflow.system import steady_state

        same = steady_state(system, system.full_input((theta_iso, theta_iso)))
    perf_same = steady_performance(model, system, same)
    su, sl = perf_same.rotors
    row = {"offset": list(map(float, offset)), "spacing": float(spacing), "mu": float(mu), "chi_deg": math.degrees(model.chi),
           "theta_U": float(tr.pitch[0]), "theta_L": float(tr.pitch[1]),
           "C_T_U": U.C_T, "C_T_L": L.C_T, "C_Qi_U": U.C_Qi, "C_Qi_L": L.C_Qi,
           "induced_penalty_U": U.C_Qi / iso_Qi - 1.0, "induced_penalty_L": L.C_Qi / iso_Qi - 1.0,
           "delta_C_Qi_U": U.C_Qi - iso_Qi, "delta_C_Qi_L": L.C_Qi - iso_Qi,
           "thrust_share_L_equal_pitch": sl.C_T / (su.C_T + sl.C_T),
           "thrust_ratio_U_equal_pitch": su.C_T / C_T, "thrust_ratio_L_equal_pitch": sl.C_T / C_T,
           "wake_share_L": wake_share(offset, spacing, model.chi)}  # fmt: skip
    if fields:
        row["_fields"] = _disk_fields(model, system, tr.steady)
    return row


def _disk_fields(model, system, ss, n_r: int = 21, n_psi: int = 73):
    r = np.linspace(0.0, 1.0, n_r)
    psi = np.linspace(0.0, 360.0, n_psi)
    rr, pp = np.meshgrid(r, psi, indexing="ij")
    g = model.state_groups()
    x = ss.x_at(np.array([0.0]))[0]
    sig = {"alpha_U": x[g["alpha_U"]], "alpha_L": x[g["alpha_L"]]}
    if model.spacing > 0:
        xd = ss.x_at(np.array([-system.delay]))[0]
        sig |= {"alpha_U_delayed": xd[g["alpha_U"]], "delta_U": ss.costate_at(np.array([0.0]))[0], "delta_U_terminal": ss.terminal}
    maps = model.velocity_maps(rr.ravel(), pp.ravel())
    vel = maps.evaluate({k: v for k, v in sig.items() if k in maps.signals})
    return rr, np.deg2rad(pp), vel["V_U"].reshape(rr.shape), vel["V_L"].reshape(rr.shape)


def _contours(ax, row, vmin, vmax):
    rr, pp, VU, VL = row.pop("_fields")
    (x0, y0), d = row["offset"], row["spacing"]
    e = d * math.tan(math.radians(row["chi_deg"]))
    phi = np.linspace(0.0, 2.0 * math.pi, 241)
    # plot frame: forward up (x aft down the page), y (ψ = 90°) to the right
    for (cx, cy), V in (((0.0, 0.0), VU), ((x0, y0), VL)):
        X, Y = cx + rr * np.cos(pp), cy + rr * np.sin(pp)
        cs = ax.contourf(Y, -X, V, levels=np.linspace(vmin, vmax, 21), cmap="viridis", extend="both")
        ax.plot(cy + np.sin(phi), -(cx + np.cos(phi)), "k-", lw=0.8)
    ax.plot(np.sin(phi), -(e + np.cos(phi)), color="white", ls=":", lw=1.4)  # the wake footprint at the second plane
    ax.set_aspect("equal")
    ax.set_title(f"μ = {row['mu']:g}, χ = {row['chi_deg']:.0f}°", fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    return cs


def reproduce_tandem(out: Path, *, progress: bool = False, quick: bool = False) -> list[Path]:
    """Write the tandem figures and ``tandem_summary.json``; ``quick``: M = 1, N = 2, fewer offsets."""
    import matplotlib.pyplot as plt

    out = owned_directory(out, "study folder")
    harmonics, states = (1, 2) if quick else (2, 2)
    sweeps = {"tandem": ((0.5, 1.0, 1.7, 2.5, 5.0, 8.0) if quick else (0.5, 1.0, 1.5, 1.7, 2.0, 2.5, 3.0, 4.0, 5.0, 8.0)),
              "side-by-side": ((2.0, 2.2, 3.0, 5.0) if quick else (2.0, 2.2, 2.5, 3.0, 4.0, 5.0, 8.0))}  # fmt: skip
    sweep_mus = (0.0,) if quick else (0.0, 0.1)
    steps = len(ADVANCE_RATIOS) * (1 + len(CASES)) + sum(len(v) for v in sweeps.values()) * len(sweep_mus) + 3
    bar = tqdm(total=steps, disable=not progress, desc="tandem", unit="step")
    summary: dict = {"case": {"blades": 3, "harmonics": harmonics, "states": states, "freestream": FLOW, "C_T": C_T,
                              "lock_number": FLAPPING.lock_number, "p_squared": FLAPPING.p_squared,
                              "pairs": {k: {"offset": list(v[0]), "spacing": v[1]} for k, v in CASES.items()}},
                     "isolated": {}, "pairs": [], "sweeps": []}  # fmt: skip
    iso = {}
    for mu in ADVANCE_RATIOS:
        iso[mu] = isolated_point(mu, harmonics=harmonics, states=states)
        summary["isolated"][f"{mu:g}"] = iso[mu]
        bar.update()
    rows = {}
    for name, (offset, d) in CASES.items():
        for mu in ADVANCE_RATIOS:
            rows[name, mu] = pair_point(offset, d, mu, harmonics=harmonics, states=states, theta_iso=iso[mu]["theta"],
                                        iso_Qi=iso[mu]["C_Qi"], fields=True)  # fmt: skip
            bar.update()
    written: list[Path] = []
    fig, axes = plt.subplots(len(CASES), len(ADVANCE_RATIOS), figsize=(3.6 * len(ADVANCE_RATIOS), 7.0), constrained_layout=True)
    for i, name in enumerate(CASES):
        vals = np.concatenate([np.concatenate([f.ravel() for f in rows[name, mu]["_fields"][2:]]) for mu in ADVANCE_RATIOS])
        vmin, vmax = float(np.percentile(vals, 1)), float(np.percentile(vals, 99))
        for j, mu in enumerate(ADVANCE_RATIOS):
            cs = _contours(axes[i, j], rows[name, mu], vmin, vmax)
        fig.colorbar(cs, ax=axes[i, :], shrink=0.8, label=f"{name}: V/ΩR")
    fig.suptitle("Disk velocity at Ωt = 0 (forward up; the second rotor aft / to the right); first rotor's wake "
                 "footprint on the second plane dotted", fontsize=9)  # fmt: skip
    written.append(save(fig, out / "tandem_01_contours.png"))
    bar.update()
    summary["pairs"] = [rows[k] for k in rows]

    for name, positions in sweeps.items():
        (x0, y0), d = CASES[name]
        for mu in sweep_mus:
            for s in positions:
                offset = (s, 0.0) if name == "tandem" else (0.0, s)
                row = pair_point(offset, d, mu, harmonics=harmonics, states=states, theta_iso=iso[mu]["theta"],
                                 iso_Qi=iso[mu]["C_Qi"])  # fmt: skip
                summary["sweeps"].append({"pair": name, "distance": s} | row)
                bar.update()
    _sweep_figures(plt, summary, sweeps, sweep_mus, out, written)
    bar.update(2)
    path = out / "tandem_summary.json"
    write_text_atomic(path, json.dumps(summary, indent=2))
    written.append(path)
    bar.close()
    return written


def _sweep_figures(plt, summary, sweeps, sweep_mus, out, written) -> None:
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
    for name in sweeps:
        for mu in sweep_mus:
            rs = [r for r in summary["sweeps"] if r["pair"] == name and r["mu"] == mu]
            s = [r["distance"] for r in rs]
            a1.plot(s, [r["thrust_share_L_equal_pitch"] for r in rs], "o-", label=f"{name}, μ = {mu:g}")
            a2.plot(s, [100.0 * r["induced_penalty_L"] for r in rs], "o-", label=f"{name}, μ = {mu:g}")
    a1.axhline(0.5, color="k", lw=0.6, ls=":")
    a1.set(xlabel="hub distance (R): aft (tandem, d = 0.1) or lateral (side by side, d = 0)",
           ylabel="second rotor's thrust share", title="Thrust share at equal collective")  # fmt: skip
    a2.axhline(0.0, color="k", lw=0.6, ls=":")
    a2.set(xlabel="hub distance (R)", ylabel="C_Qi,L / C_Qi,isolated − 1 (%)", title="Induced-power penalty at equal thrust")
    a1.legend(fontsize=7)
    written.append(save(fig, out / "tandem_02_share_and_penalty.png"))
    fig, ax = plt.subplots(figsize=(5.6, 3.8), constrained_layout=True)
    for name in sweeps:
        for mu in sweep_mus:
            rs = [r for r in summary["sweeps"] if r["pair"] == name and r["mu"] == mu and r["distance"] >= 2.5]
            s = np.array([r["distance"] for r in rs])
            pen = np.abs([r["induced_penalty_L"] for r in rs])
            if len(s) < 2 or not np.all(pen > 1e-12):  # side by side in one plane in hover: no interference
                summary.setdefault("far_field_slope", {})[f"{name}, mu={mu:g}"] = None
                continue
            slope = float(np.polyfit(np.log(s), np.log(pen), 1)[0])
            summary.setdefault("far_field_slope", {})[f"{name}, mu={mu:g}"] = slope
            ax.loglog(s, pen, "o-", label=f"{name}, μ = {mu:g} (slope {slope:.2f})")
            ax.loglog(s, pen[0] * (s / s[0]) ** -3.0, "k:", lw=0.8)
    ax.set(xlabel="hub distance ℓ (R)", ylabel="|C_Qi,L / C_Qi,isolated − 1|", title="Towards the isolated rotor (dotted: ℓ⁻³)")
    ax.legend(fontsize=7)
    written.append(save(fig, out / "tandem_03_isolated_limit.png"))
