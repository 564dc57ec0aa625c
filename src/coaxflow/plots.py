"""Matplotlib figures: time histories, co-state profiles, comparisons (figures of Chapters 3-4)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # figures are written to files; no display needed

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["overview", "time_histories", "costate_profiles", "save"]


def _scalar(ds, name):
    da = ds[name]
    return da.isel(state=0) if "state" in da.dims else da


def overview(ds):
    """A 2×2 (or 2×3 with flapping) overview of a result Dataset."""
    flap = "b_U" in ds
    fig, axes = plt.subplots(2, 3 if flap else 2, figsize=(13 if flap else 9, 6.5), constrained_layout=True)
    axes = axes.ravel()
    t = ds.t.values
    ax = axes[0]
    for name in ("alpha_U", "alpha_L"):
        if name in ds:
            ax.plot(t, _scalar(ds, name), label=name.replace("alpha", "α"))
    ax.set(title="inflow states", xlabel="Ωt")
    ax.legend()
    ax = axes[1]
    ax.plot(t, _scalar(ds, "delta_U"), label="δ_U(t − d̄ | t)")
    ax.set(title=f"co-state felt by the lower rotor (terminal: {ds.attrs.get('terminal')})", xlabel="Ωt")
    ax.legend()
    ax = axes[2]
    for name in ("V_U", "V_L", "V_below"):
        if name not in ds:
            continue
        if ds[name].ndim == 1:
            ax.plot(t, ds[name], label=name)
        else:  # multi-state: one curve per radial station, first azimuth
            for rv in ds.r.values:
                ax.plot(t, ds[name].sel(r=rv).isel(psi=0), label=f"{name}, r = {rv:g}", ls="-" if name == "V_U" else "--")
    ax.set(title="disk velocities (per ΩR)", xlabel="Ωt")
    ax.legend(fontsize=7)
    ax = axes[3]
    for name in ("F_U", "F_L"):
        if name in ds:
            ax.plot(t, ds[name], label=name)
    for name, label in (("tau_U", "C_T,U"), ("tau_L", "C_T,L")):
        if name in ds:  # thrust from the first pressure state, τ₁⁰ = (√3/4) C_T (eq. D.24)
            ax.plot(t, 4.0 / np.sqrt(3.0) * ds[name].isel(state=0), label=label)
    ax.set(title="lift" if "F_U" in ds else "thrust coefficient", xlabel="Ωt")
    ax.legend()
    if flap:
        ax = axes[4]
        for name in ("b_U", "b_L"):
            if name in ds:
                ax.plot(t, ds[name], label=name)
        ax.set(title="flapping", xlabel="Ωt")
        ax.legend()
        axes[5].axis("off")
    if "r" in ds.dims:  # a profile across the disks at the final time replaces an empty panel
        from coaxflow.solution import velocity_profile

        ax = axes[5] if flap else axes[3]
        ax.clear()
        ax.axis("on")
        prof = velocity_profile(ds, np.linspace(0.0, 1.0, 101)).isel(t=-1)
        for name in ("V_U", "V_L", "V_UU", "V_LU"):
            ax.plot(prof.r, prof[name], label=name)
        ax.set(title=f"velocity across the disks at Ωt = {float(ds.t[-1]):g}", xlabel="r/R")
        ax.legend(fontsize=7)
    pitch = ", ".join(f"{k} = {ds.attrs[k]:.4g}" for k in ("theta_U", "theta_L") if k in ds.attrs)
    fig.suptitle(f"coaxflow {ds.attrs.get('kind', '')}: {pitch}; method {ds.attrs.get('method', '')}")
    return fig


def time_histories(curves: dict[str, tuple[np.ndarray, np.ndarray]], *, title: str, ylabel: str, styles=None):
    """One axes of labelled curves ``label -> (t, y)``."""
    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    for label, (x, y) in curves.items():
        ax.plot(x, y, label=label, **((styles or {}).get(label, {})))
    ax.set(title=title, xlabel="Ωt", ylabel=ylabel)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def costate_profiles(profiles: dict[float, tuple[np.ndarray, np.ndarray]], *, title: str):
    """Co-state profiles ``δ(t' | t)`` against absolute time ``t' = t − s`` for several ``t``."""
    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    for tp, (s, d) in sorted(profiles.items()):
        keep = s <= tp + 1e-12
        ax.plot(tp - s[keep], d[keep], label=f"t = {tp:g}")
    ax.set(title=title, xlabel="t' (Ωt)", ylabel="δ_U(t' | t)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def save(fig, path):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
