r"""Matplotlib figures: time histories, co-state profiles, any result variable (Chapters 3-4).

Importing this module changes nothing in matplotlib: no backend is chosen (the command line
selects Agg for itself; Jupyter keeps its inline backend) and no rcParams are set globally.
Every figure is drawn and saved inside :func:`style`, a style sheet applied as a context.

Axis labels are mathtext with units: ``$V_L/\Omega R$``, ``$b_U$ [rad]``, ``$\Omega t$``
(:func:`axis_label`).  Figure numbers belong in file names and captions, not in every plot title:
:func:`save` moves a leading ``"Fig. 3-2: "`` out of the drawn title into the figure's caption,
which :func:`recording` collects (``coaxflow reproduce`` writes them to ``index.md``).
"""

from __future__ import annotations

import contextlib
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "overview", "time_histories", "costate_profiles", "save", "style", "STYLE", "axis_label", "plot_variable",
    "output_options", "recording", "SavedFigure", "FORMATS", "polar_figure",
]

#: The style sheet of every coaxflow figure (applied with ``matplotlib.style.context``).
STYLE = {
    "figure.figsize": (7.0, 4.2),
    "font.size": 10.0,
    "axes.titlesize": 10.5,
    "axes.labelsize": 10.0,
    "legend.fontsize": 8.0,
    "legend.frameon": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "lines.linewidth": 1.4,
    "savefig.dpi": 110,
    "mathtext.fontset": "dejavusans",
}
#: Figure file formats :func:`save` writes.
FORMATS = ("png", "pdf", "svg")


def _plt():
    import matplotlib.pyplot as plt

    return plt


@contextlib.contextmanager
def style():
    """Apply :data:`STYLE` for the figures made (and saved) inside the block only."""
    import matplotlib.style

    with matplotlib.style.context(STYLE):
        yield


# ---------------------------------------------------------------------------------------------
# labels
# ---------------------------------------------------------------------------------------------

_GREEK = {"alpha": r"\alpha", "delta": r"\delta", "tau": r"\tau", "theta": r"\theta", "psi": r"\psi"}


def _symbol(name: str) -> str | None:
    """Mathtext (without $) of a result variable or coordinate, or None when not known."""
    if name == "t":
        return r"\Omega t"
    if name == "r":
        return "r/R"
    if name == "psi":
        return r"\psi"
    if name in ("lag",):
        return r"\Omega s"
    if name == "profile_time":
        return r"\Omega t"
    if name == "pitch":
        return r"\theta"
    if name == "V_below":
        return r"V_{\mathrm{below}}/\Omega R"
    if name == "delta_profile":
        return r"\delta(t - s\,|\,t)"
    m = re.fullmatch(r"(alpha|delta|tau)_([A-Z])(_delayed|_terminal)?", name)
    if m:
        kind, role, extra = m.groups()
        sym = f"{_GREEK[kind]}_{role}"
        if kind == "delta":
            return sym + (r"(t\,|\,t)" if extra == "_terminal" else r"(t - \bar d\,|\,t)")
        return sym + (r"(t - \bar d)" if extra == "_delayed" else "")
    m = re.fullmatch(r"V_([A-Z]{1,2})", name)
    if m:
        return f"V_{{{m.group(1)}}}/\\Omega R"
    m = re.fullmatch(r"C_T_([A-Z])", name)
    if m:
        return f"C_{{T,{m.group(1)}}}"
    m = re.fullmatch(r"(b|bdot|flap|flaprate|F)_([A-Z])", name)
    if m:
        base = {"b": "b", "bdot": r"\dot b", "flap": "b", "flaprate": r"\dot b", "F": "F"}[m.group(1)]
        return f"{base}_{{{m.group(2)}}}"
    return None


#: Axis labels of the label (string) coordinates.
_LABEL_COORDS = {"state": "inflow state", "rotor": "rotor", "blade": "blade", "mode": "multiblade coordinate"}
#: Units of a variable (by its base name) when no attributes are given.
_DEFAULT_UNITS = {"b": "rad", "flap": "rad", "psi": "degree"}


def axis_label(name: str, attrs: dict | None = None) -> str:
    r"""Mathtext axis label of a variable or coordinate with its units, e.g. ``$V_L/\Omega R$``,
    ``$b_U$ [rad]``, ``$\psi$ [deg]``.  Dimensionless quantities (units ``"1"``) show no unit:
    velocities carry their scale ΩR in the symbol; time Ωt is the rotor azimuth in rad."""
    attrs = attrs or {}
    if name in _LABEL_COORDS:
        return _LABEL_COORDS[name]
    units = attrs.get("units", _DEFAULT_UNITS.get(re.sub(r"_[A-Z]+$", "", name)))
    sym = _symbol(name)
    if sym is None:
        text = attrs.get("long_name", name)
        return text if units in (None, "1") else f"{text} [{units}]"
    unit = {"degree": "deg"}.get(units, units)
    if name in ("t", "lag", "profile_time"):
        unit = None  # Ωt is read as a time; its unit (rad of azimuth) is implied by the symbol
    return f"${sym}$" + (f" [{unit}]" if unit not in (None, "1") else "")


def _known_label(text: str) -> str:
    """A plain ylabel that is exactly a variable name (``"V_L"``) becomes its mathtext label."""
    return axis_label(text) if _symbol(text) is not None and re.fullmatch(r"[A-Za-z_]+", text or "") else text


# ---------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------


def _scalar(ds, name):
    da = ds[name]
    return da.isel(state=0) if "state" in da.dims else da


def overview(ds):
    """A 2×2 (or 2×3 with flapping) overview of a result Dataset."""
    with style():
        return _overview(ds)


def _overview(ds):
    plt = _plt()
    flap = "b_U" in ds
    fig, axes = plt.subplots(2, 3 if flap else 2, figsize=(13 if flap else 9, 6.5), constrained_layout=True)
    axes = axes.ravel()
    t = ds.t.values
    tl = axis_label("t", ds.t.attrs)
    ax = axes[0]
    for name in ("alpha_U", "alpha_L"):
        if name in ds:
            ax.plot(t, _scalar(ds, name), label=axis_label(name))
    ax.set(title="inflow states (first)", xlabel=tl)
    ax.legend()
    ax = axes[1]
    ax.plot(t, _scalar(ds, "delta_U"), label=axis_label("delta_U"))
    ax.set(title=f"co-state felt by the lower rotor (terminal: {ds.attrs.get('terminal')})", xlabel=tl)
    ax.legend()
    ax = axes[2]
    for name in ("V_U", "V_L", "V_below"):
        if name not in ds:
            continue
        if ds[name].ndim == 1:
            ax.plot(t, ds[name], label=axis_label(name))
        else:  # multi-state: one curve per radial station, first azimuth
            for rv in ds.r.values:
                ax.plot(t, ds[name].sel(r=rv).isel(psi=0), label=f"{axis_label(name)}, $r/R$ = {rv:g}", ls="-" if name == "V_U" else "--")
    ax.set(title="disk velocities", xlabel=tl, ylabel=r"$V/\Omega R$")
    ax.legend(fontsize=7)
    ax = axes[3]
    for name in ("F_U", "F_L"):
        if name in ds:
            ax.plot(t, ds[name], label=axis_label(name))
    for name in [v for v in ds.data_vars if v.startswith("C_T_")]:  # the models' thrust outputs
        ax.plot(t, ds[name], label=axis_label(name))
    ax.set(title="lift (model units)" if "F_U" in ds else "thrust coefficient", xlabel=tl)
    ax.legend()
    if flap:
        ax = axes[4]
        for name in ("b_U", "b_L"):
            if name not in ds:
                continue
            if "blade" in ds[name].dims:  # finite blades: one curve per blade, numbered
                for q in ds[name].blade.values:
                    ax.plot(t, ds[name].sel(blade=q), label=f"{axis_label(name)}, blade {_fmt(q)}")
            else:
                ax.plot(t, ds[name], label=axis_label(name))
        ax.set(title="flapping", xlabel=tl, ylabel="$b$ [rad]")
        ax.legend()
        axes[5].axis("off")
    if "r" in ds.dims:  # a profile across the disks at the final time replaces an empty panel
        from coaxflow.solution import velocity_profile

        ax = axes[5] if flap else axes[3]
        ax.clear()
        ax.axis("on")
        prof = velocity_profile(ds, np.linspace(0.0, 1.0, 101)).isel(t=-1)
        for name in ("V_U", "V_L", "V_UU", "V_LU"):
            ax.plot(prof.r, prof[name], label=axis_label(name))
        ax.set(title=f"velocity across the disks at Ωt = {float(ds.t[-1]):g}", xlabel="$r/R$", ylabel=r"$V/\Omega R$")
        ax.legend(fontsize=7)
    pitch = ", ".join(f"{k} = {ds.attrs[k]:.4g}" for k in ("theta_U", "theta_L") if k in ds.attrs)
    fig.suptitle(f"coaxflow {ds.attrs.get('kind', '')}: {pitch}; method {ds.attrs.get('method', '')}")
    return fig


#: Most curves :func:`plot_variable` draws in one axes.
MAX_CURVES = 24


def plot_variable(da, *, title: str | None = None):
    """One variable of a result (an :class:`xarray.DataArray`, already selected as wanted).

    The x-axis is ``t`` when the variable has it (else its first dimension); every combination of
    the other dimensions is one curve (at most :data:`MAX_CURVES`; select with ``.sel`` first).
    Labels are mathtext with units.  Raises ``ValueError`` for a scalar or too many curves.
    """
    if da.ndim == 0:
        raise ValueError(f"{da.name} is a single value ({float(da.values):.6g}) after the selection; nothing to plot")
    xdim = "t" if "t" in da.dims else da.dims[0]
    others = [d for d in da.dims if d != xdim]
    stacked = da.transpose(xdim, *others)
    n = int(np.prod([da.sizes[d] for d in others])) if others else 1
    if n > MAX_CURVES:
        sizes = ", ".join(f"{d} ({da.sizes[d]})" for d in others)
        raise ValueError(f"{da.name} has {n} curves over {sizes}; select fewer with --sel, e.g. --sel {others[0]}=...")
    with style():
        plt = _plt()
        fig, ax = plt.subplots(constrained_layout=True)
        x = da[xdim].values
        if others:
            flat = stacked.values.reshape(x.size, n)
            index = np.stack(np.meshgrid(*[np.arange(da.sizes[d]) for d in others], indexing="ij"), -1).reshape(n, len(others))
            for k in range(n):
                label = ", ".join(f"{_coord_text(d)} = {_fmt(da[d].values[i])}" for d, i in zip(others, index[k]))
                ax.plot(x, flat[:, k], label=label, marker="o" if x.dtype.kind in "OUS" else None)
            ax.legend(fontsize=7 if n > 8 else 8)
        else:
            ax.plot(x, stacked.values, marker="o" if x.dtype.kind in "OUS" else None)
        ax.set(xlabel=axis_label(xdim, da[xdim].attrs), ylabel=axis_label(str(da.name), da.attrs))
        fixed = [f"{_coord_text(c)} = {_fmt(da[c].values)}" for c in da.coords if c not in da.dims and da[c].ndim == 0]
        ax.set_title(title or (da.attrs.get("long_name", str(da.name)) + (f" ({', '.join(fixed)})" if fixed else "")))
    return fig


def _coord_text(dim: str) -> str:
    sym = _symbol(dim)
    return f"${sym}$" if sym is not None else dim


def _fmt(v) -> str:
    v = np.asarray(v).item() if np.ndim(v) == 0 else v
    return f"{v:g}" if isinstance(v, (int, float, np.floating, np.integer)) else str(v)


def time_histories(curves: dict[str, tuple[np.ndarray, np.ndarray]], *, title: str, ylabel: str, styles=None):
    """One axes of labelled curves ``label -> (t, y)``."""
    with style():
        plt = _plt()
        fig, ax = plt.subplots(constrained_layout=True)
        for label, (x, y) in curves.items():
            ax.plot(x, y, label=label, **((styles or {}).get(label, {})))
        ax.set(title=title, xlabel=axis_label("t"), ylabel=_known_label(ylabel))
        ax.legend()
    return fig


def costate_profiles(profiles: dict[float, tuple[np.ndarray, np.ndarray]], *, title: str):
    """Co-state profiles ``δ(t' | t)`` against absolute time ``t' = t − s`` for several ``t``."""
    with style():
        plt = _plt()
        fig, ax = plt.subplots(constrained_layout=True)
        for tp, (s, d) in sorted(profiles.items()):
            keep = s <= tp + 1e-12
            ax.plot(tp - s[keep], d[keep], label=f"t = {tp:g}")
        ax.set(title=title, xlabel=r"$\Omega t'$", ylabel=r"$\delta_U(t'\,|\,t)$")
        ax.legend(fontsize=8)
    return fig


def polar_figure(curves: dict, measured: dict | None = None, *, title: str):
    """Rotor polars: C_T against C_Q (left) and the figure of merit against C_T (right).

    ``curves`` and ``measured`` map a label to ``(C_T, C_Q)`` arrays (lines for the curves, markers
    for the measurements); FM = C_T^{3/2}/(√2 C_Q).  C_T and C_Q are per one disk area (the axis
    labels say so).
    """
    with style():
        plt = _plt()
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10.0, 4.2), constrained_layout=True)
        for label, (ct, cq) in curves.items():
            ct, cq = np.asarray(ct, dtype=float), np.asarray(cq, dtype=float)
            line = a1.plot(cq, ct, label=label)[0]
            a2.plot(ct, ct**1.5 / (np.sqrt(2.0) * cq), color=line.get_color(), label=label)
        for label, (ct, cq) in (measured or {}).items():
            ct, cq = np.asarray(ct, dtype=float), np.asarray(cq, dtype=float)
            pts = a1.plot(cq, ct, ls="none", marker="o", ms=4, mfc="none", label=label)[0]
            ok = (ct > 0) & (cq > 0)
            a2.plot(ct[ok], ct[ok] ** 1.5 / (np.sqrt(2.0) * cq[ok]), ls="none", marker="o", ms=4, mfc="none",
                    color=pts.get_color(), label=label)  # fmt: skip
        fig.suptitle(title)
        a1.set(xlabel=r"$C_Q$ (one disk area)", ylabel=r"$C_T$ (one disk area)")
        a2.set(xlabel=r"$C_T$ (one disk area)", ylabel=r"figure of merit $C_T^{3/2}/(\sqrt{2}\,C_Q)$")
        a1.ticklabel_format(axis="both", style="sci", scilimits=(-3, 3))
        a2.ticklabel_format(axis="x", style="sci", scilimits=(-3, 3))
        a1.legend(fontsize=7)
        a2.legend(fontsize=7)
    return fig


# ---------------------------------------------------------------------------------------------
# saving, captions, the figure index
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SavedFigure:
    """A figure file written by :func:`save`: its path, its figure number (``"3-2"``, or None) and
    its caption (the title it had, with the number: ``"Fig. 3-2: δ_U profile, …"``)."""

    path: Path
    number: str | None
    caption: str


_OPTIONS = {"format": None, "dpi": None}
_RECORDERS: list = []
_FIG_NUMBER = re.compile(r"^\s*Fig(?:ure)?\.?\s*(\d+[-–.]\d+[a-z]?)\s*[:.]\s*")


@contextlib.contextmanager
def output_options(*, format: str | None = None, dpi: int | None = None):
    """Inside the block, :func:`save` writes ``format`` (png, pdf, svg; replacing the suffix it is
    given) at ``dpi`` (default: the style sheet's)."""
    if format is not None and format not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {format!r}")
    old = dict(_OPTIONS)
    _OPTIONS.update(format=format or old["format"], dpi=dpi or old["dpi"])
    try:
        yield
    finally:
        _OPTIONS.update(old)


@contextlib.contextmanager
def recording(callback=None):
    """Collect every :class:`SavedFigure` written inside the block (the yielded list); call
    ``callback(saved)`` after each one (progress reports)."""
    seen: list[SavedFigure] = []

    def rec(saved):
        seen.append(saved)
        if callback is not None:
            callback(saved)

    _RECORDERS.append(rec)
    try:
        yield seen
    finally:
        _RECORDERS.remove(rec)


def _take_number(fig) -> tuple[str | None, str]:
    """Strip a leading "Fig. N-M: " from the suptitle or the axes titles; return (number, caption)."""
    texts = []
    sup = getattr(fig, "_suptitle", None)
    if sup is not None and sup.get_text():
        texts.append(sup)
    for ax in fig.axes:
        t = ax.title
        if t.get_text():
            texts.append(t)
    number, caption = None, ""
    for t in texts:
        m = _FIG_NUMBER.match(t.get_text())
        if m:
            number = number or m.group(1).replace("–", "-")
            if not caption:
                caption = t.get_text().strip()
            t.set_text(t.get_text()[m.end():])
    if not caption and texts:
        caption = texts[0].get_text().strip()
    return number, caption


def save(fig, path, *, dpi: int | None = None, format: str | None = None) -> Path:
    """Write ``fig`` to ``path`` atomically and close it; returns the path written.

    ``format`` (png, pdf, svg; default: :func:`output_options`, else the suffix of ``path``)
    replaces the suffix; ``dpi`` defaults to :func:`output_options`, else the style sheet's.  A
    leading figure number in the titles goes to the caption (:func:`recording`).
    """
    from coaxflow._io import atomic_path

    path = Path(path)
    fmt = format or _OPTIONS["format"] or path.suffix.lstrip(".").lower() or "png"
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    path = path.with_suffix("." + fmt)
    number, caption = _take_number(fig)
    with style():
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=fmt, dpi=dpi or _OPTIONS["dpi"] or STYLE["savefig.dpi"])
    _plt().close(fig)
    saved = SavedFigure(path=path, number=number, caption=caption)
    for rec in list(_RECORDERS):
        rec(saved)
    return path
