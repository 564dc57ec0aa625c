"""Chapter 3 figure set (Figs. 3-2 to 3-22) and Table 3-1, regenerated.

Cases: Table 3-1 (k = h = 1, d = 0.2, 1, 2, 4; pitch by load sharing, total lift 1), with and
without flapping (γ = 5, p² = 1.08); single rotor with θ = 1, k = 0 and 1.  Solver: ``march``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from coaxflow.inputs import Step
from coaxflow.models.poc import Flapping, PocCoaxialRotor, PocSingleRotor
from coaxflow.paths import owned_directory, write_text_atomic
from coaxflow.plots import costate_profiles, save, time_histories
from coaxflow.solution import costate_profile
from coaxflow.solvers import solve
from coaxflow.system import steady_state
from coaxflow.trim import pitch_for_loads

__all__ = ["reproduce_chapter3", "TABLE_3_1_SPACINGS", "coaxial_case"]

TABLE_3_1_SPACINGS = (0.2, 1.0, 2.0, 4.0)
FLAPPING = Flapping(lock_number=5.0, p_squared=1.08)


def coaxial_case(d: float, *, flapping: Flapping | None, terminal: str, dt: float, t_end: float, method="march"):
    """Load-shared Table 3-1 case at spacing ``d``; returns (model, system, pitch, inputs, trajectory)."""
    model = PocCoaxialRotor(k=1.0, h=1.0, spacing=d, flapping=flapping)
    system = model.system()
    pitch = pitch_for_loads(system, {"F_U": (0, 0.5), "F_L": (0, 0.5)}).pitch
    delta_T = steady_state(system, pitch, terminal="steady").terminal if terminal == "steady" else np.zeros(1)
    inputs = Step(tuple(pitch))
    traj = solve(system, inputs=inputs, terminal=delta_T, method=method, dt=dt, t_end=t_end)
    return model, system, pitch, inputs, traj


def reproduce_chapter3(out: Path, *, progress: bool = False, dt: float = 0.02, quick: bool = False) -> list[Path]:
    """Write Figs. 3-2 to 3-22 and ``chapter3_summary.json``; ``quick`` (smoke tests) uses
    dt = 0.05 and shorter flapping runs (t = 10 instead of 40)."""
    out = owned_directory(out, "study folder")
    if quick:
        dt = max(dt, 0.05)
    written: list[Path] = []
    bar = tqdm(total=8, disable=not progress, desc="chapter3", unit="group")

    # Figs. 3-2 to 3-6: co-state profile development, d = 1, h = k = 1, load sharing.
    times = (0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 8.0)
    prof = {}
    for terminal in ("zero", "steady"):
        model, system, pitch, inputs, traj = coaxial_case(1.0, flapping=None, terminal=terminal, dt=dt, t_end=max(times))
        prof[terminal] = {tp: costate_profile(system, traj, inputs, tp, span=tp) for tp in times}
    written.append(save(costate_profiles({4.0: prof["zero"][4.0]}, title="Fig. 3-2: δ_U profile, zero terminal condition (t = 4)"), out / "fig3_02_costate_zero_terminal.png"))
    written.append(save(costate_profiles({4.0: prof["steady"][4.0]}, title="Fig. 3-3: δ_U profile, steady-state terminal condition (t = 4)"), out / "fig3_03_costate_steady_terminal.png"))
    written.append(save(costate_profiles(prof["zero"], title="Fig. 3-4: development of δ_U, zero terminal condition"), out / "fig3_04_costate_development_zero.png"))
    written.append(save(costate_profiles(prof["steady"], title="Fig. 3-5: development of δ_U, steady-state terminal condition"), out / "fig3_05_costate_development_steady.png"))
    both = {8.0: prof["zero"][8.0]}
    fig = costate_profiles(both, title="Fig. 3-6: δ_U profiles at t = 8, zero (solid) vs steady (dashed) terminal")
    s, d8 = prof["steady"][8.0]
    fig.axes[0].plot(8.0 - s, d8, "--", label="steady terminal")
    fig.axes[0].legend(fontsize=8)
    written.append(save(fig, out / "fig3_06_costate_terminal_comparison.png"))
    bar.update()

    # Figs. 3-7, 3-8: velocity below the single rotor, closed form vs time marching (k = θ = 1).
    single = PocSingleRotor(k=1.0, depth=1.0)
    system = single.system()
    inputs = Step((1.0,))
    delta_T = steady_state(system, [1.0], terminal="steady").terminal
    traj = solve(system, inputs=inputs, terminal=delta_T, method="march", dt=0.05, t_end=8.0)
    for tp, num in ((4.0, "07"), (8.0, "08")):
        s, dprof = costate_profile(system, traj, inputs, tp, span=tp)
        hist_alpha = np.interp(tp - s, traj.t, traj.x[:, 0], left=0.0)
        v_march = hist_alpha + dprof[:, 0] - np.exp(-single.lam * s) * delta_T[0]
        cf_now, cf_past = single.closed_form(tp, 1.0), single.closed_form(tp - s, 1.0)
        v_cf = cf_past["alpha"] + cf_past["delta"] - np.exp(-single.lam * s) * cf_now["delta"]
        fig = time_histories({"closed form": (s, v_cf), "time marching": (s, v_march)}, title=f"Fig. 3-{int(num)}: velocity below the single rotor at t = {tp:g} (k = θ = 1)", ylabel="V_B(z, t)", styles={"time marching": {"ls": "--"}})
        fig.axes[0].set_xlabel("distance below the disk z (rotor radii)")
        fig.axes[0].axvline(tp, color="tab:blue", lw=0.8)
        written.append(save(fig, out / f"fig3_{num}_single_rotor_wake_velocity_t{tp:g}.png"))
    bar.update()

    # Figs. 3-9, 3-10: α₁ and δ₁ for k = 0 and k = 1 (closed form, θ = 1).
    t = np.linspace(-2.0, 6.0, 801)
    for k, num in ((0.0, "09"), (1.0, "10")):
        cf = PocSingleRotor(k=k).closed_form(t, 1.0)
        fig = time_histories({"α₁": (t, cf["alpha"]), "δ₁": (t, cf["delta"])}, title=f"Fig. 3-{int(num)}: α₁ and δ₁, single rotor, k = {k:g}, θ = 1", ylabel="state")
        written.append(save(fig, out / f"fig3_{num}_single_rotor_k{k:g}.png"))
    bar.update()

    # Figs. 3-11 to 3-22: Table 3-1 cases without and with flapping.
    summary = {"table_3_1": [], "flapping": []}
    for flap, tag, first in ((None, "", 11), (FLAPPING, "_flapping", 16)):
        runs = {}
        for d in TABLE_3_1_SPACINGS:
            model, system, pitch, inputs, traj = coaxial_case(d, flapping=flap, terminal="steady", dt=dt, t_end=40.0 if flap and not quick else 10.0)
            runs[d] = (system, traj)
            row = {"d": d, "theta_U": float(pitch[0]), "theta_L": float(pitch[1])}
            row |= {name: float(traj.output(system, name)[-1, 0]) for name in ("V_U", "V_L", "F_U", "F_L")}
            summary["flapping" if flap else "table_3_1"].append(row)
        bar.update()
        panels = [("alpha_U", "α_U", lambda s, tr: tr.x[:, 0]), ("alpha_L", "α_L", lambda s, tr: tr.x[:, 1]), ("delta_U", "δ_U(t − d̄ | t)", lambda s, tr: tr.costate[:, 0]), ("V_U", "V_U", lambda s, tr: tr.output(s, "V_U")[:, 0]), ("V_L", "V_L", lambda s, tr: tr.output(s, "V_L")[:, 0])]
        if flap:
            panels += [("b_U", "b_U", lambda s, tr: tr.x[:, 2]), ("b_L", "b_L", lambda s, tr: tr.x[:, 4])]
        for i, (name, label, getter) in enumerate(panels):
            curves = {f"case {j + 1}: d = {d:g}": (tr.t, getter(s, tr)) for j, (d, (s, tr)) in enumerate(runs.items())}
            extra = " (γ = 5, p² = 1.08)" if flap else ""
            fig = time_histories(curves, title=f"Fig. 3-{first + i}: {label} for the four cases{extra}", ylabel=label)
            written.append(save(fig, out / f"fig3_{first + i:02d}_{name}{tag}.png"))
        bar.update()
    path = out / "chapter3_summary.json"
    write_text_atomic(path, json.dumps(summary, indent=2))
    written.append(path)
    bar.update(bar.total - bar.n)
    bar.close()
    return written
