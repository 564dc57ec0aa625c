"""Forward flight (issue 22): the coaxial rotor in skewed flow, with the adjoint theorem below the disk.

Case: the §5.3 rotor (Q = 3, σ = 0.1, a = 5.73, γ = 5, p² = 1.08, v = 0.1, no climb) at spacing
d = 0.25, both rotors at C_T = 0.005 (load sharing) with the cyclic pitch that zeroes each rotor's
first-harmonic flapping, at μ = 0, 0.05, 0.1, 0.2, 0.3 (χ = atan(μ/v)).  The periodic steady state
comes from harmonic balance; the disk fields from the model's own velocity maps (docs/forward-flight.md).

Figures: the lower-disk velocity with the upper wake's footprint (the upper rim traced along the
wake, shifted aft by d tan χ) and the blades; V_L over a revolution at ψ = 0°, 90°, 180°, 270°; the
fore–aft gradient of an isolated rotor's inflow against μ beside Pitt–Peters; the share of the lower
disk inside the upper wake against μ and d; the pitch of load sharing against μ.
"""

from __future__ import annotations

import json
import math
from collections import namedtuple
from pathlib import Path

import numpy as np
import xarray as xr
from tqdm.auto import tqdm

from coaxflow.contours import disk_contour
from coaxflow.flowfield import induced_velocity
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.poc import Flapping
from coaxflow.models.base import Stations
from coaxflow.paths import owned_directory, write_text_atomic
from coaxflow.plots import save
from coaxflow.skew import skew_angle, wake_share
from coaxflow.skew_coupling import skewed_coupling
from coaxflow.trim import pitch_for_loads

__all__ = ["reproduce_forward_flight", "ADVANCE_RATIOS", "fore_aft_gradient"]

ADVANCE_RATIOS = (0.0, 0.05, 0.1, 0.2, 0.3)
SPACING = 0.25
FLOW = 0.1
C_T = 0.005
FLAPPING = Flapping(lock_number=5.0, p_squared=1.08)
_Trim = namedtuple("_Trim", "C_T")


def _model(mu: float, *, harmonics: int, states: int, stations=None) -> FiniteBladeCoaxial:
    return FiniteBladeCoaxial(blades=3, harmonics=harmonics, states=states, sigma=0.1, lift_slope=5.73, freestream=FLOW,
                              climb=0.0, advance_ratio=mu, spacing=SPACING, flapping=FLAPPING,
                              stations=stations or Stations((0.7,), (0.0, 90.0, 180.0, 270.0)),
                              cyclic=(0.0, 0.0, 0.0, 0.0), cyclic_trim="zero-flapping")  # fmt: skip


def _signals(model, system, ss, t: float) -> dict[str, np.ndarray]:
    """The stored signals of the periodic steady state at time t (the velocity maps' inputs)."""
    g = model.state_groups()
    U, L = model.roles
    x, xd, c = ss.x_at(np.array([t]))[0], ss.x_at(np.array([t - system.delay]))[0], ss.costate_at(np.array([t]))[0]
    return {f"alpha_{U}": x[g[f"alpha_{U}"]], f"alpha_{L}": x[g[f"alpha_{L}"]], f"alpha_{U}_delayed": xd[g[f"alpha_{U}"]],
            f"delta_{U}": c, f"delta_{U}_terminal": ss.terminal}  # fmt: skip


def _disk(model, system, ss, t: float, n_r: int, n_psi: int) -> xr.Dataset:
    r = np.linspace(0.0, 1.0, n_r)
    psi = np.linspace(0.0, 360.0, n_psi)
    rr, pp = np.meshgrid(r, psi, indexing="ij")
    vel = model.velocity_maps(rr.ravel(), pp.ravel()).evaluate(_signals(model, system, ss, t))
    field = xr.Dataset({n: (("r", "psi"), v.reshape(rr.shape)) for n, v in vel.items()}, coords={"r": r, "psi": psi})
    field.attrs.update(t=float(t), delay=float(system.delay), roles="".join(model.roles), blades=int(model.blades))
    return field


def fore_aft_gradient(mu: float, *, flow: float = FLOW, harmonics: int = 4, states: int = 4) -> dict[str, float]:
    """Fore–aft inflow gradient λ_c/λ₀ of an isolated rotor with the (0, 1) loading at χ = atan(μ/v).

    The model's own on-disk inflow (the Galerkin velocity of its steady states, ``method="states"``)
    and the exact linear field's trace (``"exact"``) fitted over the disk (area-weighted least squares
    on 1, r̄ cos ψ, r̄ sin ψ); Pitt–Peters' (15π/32) tan(χ/2) is the value for uniform loading, the exact
    field of the elliptic (0, 1) loading gives (3π/4) tan(χ/2) (docs/forward-flight.md §2).
    """
    chi = skew_angle(mu, flow) if mu > 0 else 0.0
    x, w = np.polynomial.legendre.leggauss(24)
    r = 0.5 * (x + 1.0) * 0.98  # inside the rim
    wr = 0.5 * w * 0.98 * r
    psi = 2.0 * math.pi * np.arange(48) / 48
    R, P = np.meshgrid(r, psi, indexing="ij")
    W = np.broadcast_to(wr[:, None], R.shape).ravel()
    basis_fn = np.stack([np.ones(R.size), (R * np.cos(P)).ravel(), (R * np.sin(P)).ravel()], axis=1)
    out = {"chi_deg": math.degrees(chi)}
    for method in ("states", "exact"):
        wv = induced_velocity(R * np.cos(P), R * np.sin(P), np.zeros_like(R), load={(0, 1): 1.0}, skew=chi,
                              harmonics=harmonics, states=states, flow=1.0, method=method).ravel()  # fmt: skip
        coef, *_ = np.linalg.lstsq(basis_fn * np.sqrt(W)[:, None], wv * np.sqrt(W), rcond=None)
        out[f"gradient_{method}"] = float(coef[1] / coef[0])
    X = math.tan(chi / 2.0)
    out["pitt_peters_uniform"] = 15.0 * math.pi / 32.0 * X
    out["exact_elliptic"] = 3.0 * math.pi / 4.0 * X
    return out


def reproduce_forward_flight(out: Path, *, progress: bool = False, quick: bool = False) -> list[Path]:
    """Write the forward-flight figures, ``forward_flight_summary.json``; ``quick``: M = 2, N = 1, three μ."""
    import matplotlib.pyplot as plt

    out = owned_directory(out, "study folder")
    harmonics, states = (2, 1) if quick else (4, 2)
    mus = (0.0, 0.1, 0.3) if quick else ADVANCE_RATIOS
    written: list[Path] = []
    bar = tqdm(total=len(mus) + 4, disable=not progress, desc="forward-flight", unit="step")
    summary: dict = {"case": {"blades": 3, "harmonics": harmonics, "states": states, "spacing": SPACING, "freestream": FLOW,
                              "C_T": C_T, "lock_number": FLAPPING.lock_number, "p_squared": FLAPPING.p_squared,
                              "cyclic": "zero-flapping"}, "advance_ratio": []}  # fmt: skip
    fields, histories = {}, {}
    for mu in mus:
        model = _model(mu, harmonics=harmonics, states=states)
        system = model.system()
        tr = pitch_for_loads(system, model.load_targets(_Trim(C_T)))
        ss = tr.steady
        t_rev = np.linspace(0.0, 2.0 * math.pi, 181)
        histories[mu] = (t_rev, ss.output_at(system, "V_L", t_rev))
        fields[mu] = _disk(model, system, ss, 0.0, 21 if quick else 31, 73 if quick else 121)
        row = {"mu": mu, "chi_deg": math.degrees(model.chi), "theta_U": float(tr.pitch[0]), "theta_L": float(tr.pitch[1]),
               "theta_L_minus_theta_U": float(tr.pitch[1] - tr.pitch[0]),
               "cyclic": dict(zip(("theta_1c_U", "theta_1s_U", "theta_1c_L", "theta_1s_L"), map(float, tr.pitch[2:]))),
               "wake_share": float(wake_share(SPACING, model.chi)),
               "V_L_mean_r0.7": [float(v) for v in histories[mu][1].mean(axis=0)],
               "coupling_tail": float(skewed_coupling(model.basis, SPACING, model.chi).tail) if model.chi else 0.0}  # fmt: skip
        summary["advance_ratio"].append(row)
        bar.update()

    # the lower-disk velocity with the upper wake's footprint
    fig, axes = plt.subplots(1, len(mus), subplot_kw={"projection": "polar"}, figsize=(3.4 * len(mus), 3.8), constrained_layout=True)
    vmin = min(float(f.V_L.min()) for f in fields.values())
    vmax = max(float(f.V_L.max()) for f in fields.values())
    for ax, mu in zip(np.atleast_1d(axes), mus):
        disk_contour(fields[mu], "V_L", ax=ax, title=f"μ = {mu:g}, χ = {math.degrees(math.atan2(mu, FLOW)):.0f}°", vmin=vmin, vmax=vmax)
        e = SPACING * mu / FLOW  # d tan χ: the upper rim traced along the wake to the lower disk
        phi = np.linspace(0.0, 2.0 * math.pi, 361)
        xs, ys = e + np.cos(phi), np.sin(phi)
        ax.plot(np.arctan2(ys, xs), np.hypot(xs, ys), color="white", lw=1.4, ls=":")
        ax.set_ylim(0, 1)
    fig.suptitle(f"Lower-disk velocity V_L/ΩR at Ωt = 0, d = {SPACING:g}: upper wake footprint dotted (aft = ψ = 0)", fontsize=9)
    written.append(save(fig, out / "ff_01_contours_V_L.png"))
    bar.update()

    # V_L over a revolution at four azimuths
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.4), sharey=True, constrained_layout=True)
    for k, (ax, psi) in enumerate(zip(axes, (0, 90, 180, 270))):
        for mu in mus:
            t, v = histories[mu]
            ax.plot(t, v[:, k], label=f"μ = {mu:g}")
        ax.set(title=f"ψ = {psi}°, r/R = 0.7", xlabel=r"$\Omega t$")
    axes[0].set_ylabel(r"$V_L/\Omega R$")
    axes[-1].legend(fontsize=7)
    written.append(save(fig, out / "ff_02_V_L_time.png"))
    bar.update()

    # fore-aft gradient of an isolated rotor
    grid = np.linspace(0.0, 0.3, 7 if quick else 13)
    grads = [fore_aft_gradient(mu, harmonics=3 if quick else 6, states=2 if quick else 6) for mu in grid]
    fig, ax = plt.subplots(figsize=(5.6, 3.8), constrained_layout=True)
    ax.plot(grid, [g["gradient_states"] for g in grads], "o-", label="model (Galerkin states on the disk)")
    ax.plot(grid, [g["gradient_exact"] for g in grads], "s--", label="exact linear field, (0,1) loading")
    ax.plot(grid, [g["exact_elliptic"] for g in grads], "k:", label="(3π/4) tan(χ/2)")
    ax.plot(grid, [g["pitt_peters_uniform"] for g in grads], "k-.", label="Pitt–Peters (15π/32) tan(χ/2), uniform")
    ax.set(xlabel="advance ratio μ (v = 0.1)", ylabel=r"$\lambda_c/\lambda_0$", title="Fore–aft inflow gradient of an isolated rotor")
    ax.legend(fontsize=7)
    written.append(save(fig, out / "ff_03_fore_aft_gradient.png"))
    summary["fore_aft_gradient"] = [{"mu": float(mu), **g} for mu, g in zip(grid, grads)]
    bar.update()

    # share of the lower disk inside the upper wake, and the pitch of load sharing
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
    mu_fine = np.linspace(0.0, 0.4, 81)
    for d in (0.1, 0.25, 0.5, 1.0):
        a1.plot(mu_fine, [wake_share(d, math.atan2(m, FLOW)) for m in mu_fine], label=f"d = {d:g}")
    a1.set(xlabel="advance ratio μ (v = 0.1)", ylabel="share of the lower disk in the upper wake", title="Lower disk inside the upper wake")
    a1.legend(fontsize=8)
    rows = summary["advance_ratio"]
    a2.plot([r["mu"] for r in rows], [r["theta_L_minus_theta_U"] for r in rows], "o-", label=r"$\theta_L-\theta_U$")
    a2.plot([r["mu"] for r in rows], [r["theta_U"] for r in rows], "s--", label=r"$\theta_U$")
    a2.plot([r["mu"] for r in rows], [r["theta_L"] for r in rows], "^--", label=r"$\theta_L$")
    a2.set(xlabel="advance ratio μ", ylabel="collective pitch [rad]", title=f"Load sharing, C_T = {C_T:g} each, d = {SPACING:g}")
    a2.legend(fontsize=8)
    written.append(save(fig, out / "ff_04_wake_share_and_pitch.png"))
    bar.update()

    path = out / "forward_flight_summary.json"
    write_text_atomic(path, json.dumps(summary, indent=2))
    written.append(path)
    bar.close()
    return written
