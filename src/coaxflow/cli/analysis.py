"""Analysis commands: ``stability``, ``response`` (linear analysis, docs/analysis.md) and ``fmu``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from coaxflow._io import atomic_path
from coaxflow.cli._app import InputError, guard, output_path, app
from coaxflow.config import load_config

_FIG = (".png", ".pdf", ".svg")


def _analysis_error(err) -> Exception:
    """Bad input (unknown input/output/station, periodic model) → exit 2; numerical trouble → exit 1."""
    from coaxflow.analysis import AnalysisInputError

    if isinstance(err, AnalysisInputError):
        return InputError(str(err))
    return err


@app.command()
@guard
def stability(
    config: Annotated[Path, typer.Argument(help="TOML configuration file.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of text.")] = False,
    n: Annotated[int, typer.Option("--roots", "-n", help="How many rightmost roots to list (pairs once).")] = 6,
):
    """Stability of the delay system: the rightmost characteristic roots (finite blades: the dominant
    Floquet multipliers) and what dominates them."""
    from coaxflow import analysis as an

    cfg = load_config(config, time_steps=False)  # characteristic roots / Floquet multipliers: no time step
    if n < 1 or n > 50:
        raise InputError(f"--roots: give 1 to 50 roots, got {n}")
    try:
        st = an.stability(cfg, n=n, verify=True)
    except an.AnalysisError as err:
        raise _analysis_error(err) from None
    spec = st.spectrum
    if as_json:
        typer.echo(json.dumps({"config": str(config), "kind": cfg.model.kind, **st.as_dict()}))
        return
    if isinstance(spec, an.FloquetSpectrum):
        _print_floquet(cfg, st, spec)
        return
    typer.echo(f"{cfg.model.kind}, delay d̄ = {spec.delay:g} (Ωt); roots s = σ ± iω per unit Ωt, pairs listed once")
    typer.echo(st.message())
    ver = spec.verification or "none"
    if spec.sigma_check is not None and ver == "argument principle":
        ver += f" ({spec.count_check} roots right of Re s = {spec.sigma_check:.4g}, conjugates twice)"
    typer.echo(f"right half-plane: {st.unstable_count} root(s) by the argument principle; list complete by: {ver}")
    typer.echo(f"{'#':>3}  {'growth σ':>12}  {'frequency ω':>12}  {'damping ζ':>9}  {'time 1/|σ|':>10}  dominant states (participation)")
    for i, r in enumerate(spec.roots, start=1):
        dom = ", ".join(f"{lab} ({p:.2f})" for lab, p in r.participation if lab in r.dominant())
        tau = 1.0 / abs(r.growth_rate) if r.growth_rate != 0 else math.inf
        typer.echo(f"{i:>3}  {r.growth_rate:>12.6g}  {r.frequency:>12.6g}  {r.damping_ratio:>9.4f}  {tau:>10.4g}  {dom}")
    _print_state_legend(spec.roots)


def _print_floquet(cfg, st, spec) -> None:
    """The text report of a periodic system: Floquet multipliers, exponents, dominant states."""
    T = spec.period
    typer.echo(f"{cfg.model.kind}, delay d̄ = {spec.delay:g}, period T = {T:.6g} (Ωt); Floquet multipliers μ = e^(sT), "
               "exponents s = σ ± iω per unit Ωt (ω at the harmonic that carries the mode), pairs listed once")
    typer.echo(st.message())
    typer.echo(f"outside the unit circle: {st.unstable_count} multiplier(s); verified by: {spec.verification} "
               f"(degrees {', '.join(map(str, spec.levels))} per piece, largest change {spec.level_change:.2g}; "
               f"Hill truncation |k| ≤ {spec.harmonics})")
    typer.echo(f"{'#':>3}  {'|μ|':>10}  {'arg μ (deg)':>11}  {'growth σ':>11}  {'frequency ω':>11}  {'×/rev':>8}  dominant states (participation)")
    for i, r in enumerate(spec.roots, start=1):
        dom = ", ".join(f"{lab} ({p:.2f})" for lab, p in r.participation if lab in r.dominant())
        arg = math.degrees(math.atan2(r.multiplier.imag, r.multiplier.real))
        mult = f" (×{r.multiplicity})" if r.multiplicity > 1 else ""
        typer.echo(f"{i:>3}  {r.modulus:>10.6g}  {arg:>11.3f}  {r.growth_rate:>11.6g}  {r.frequency:>11.6g}  "
                   f"{r.per_revolution:>8.4g}  {dom}{mult}")
    _print_state_legend(spec.roots)


#: What each state-label pattern of the models means (the legend under the stability tables).
_STATE_NAMES = (
    ("alpha_", "alpha_X[c{m}_{n}] / alpha_X[s{m}_{n}]: rotor X's cosine / sine inflow state of harmonic m, radial index n "
               "(alpha_X alone: the single inflow state of the proof of concept)"),
    ("z_", "z_X[mode], zdot_X[mode]: rotor X's flapping in multiblade coordinates and its rate "
           "(mode 0 collective, kc / ks k-th cyclic, d differential)"),
    ("b_", "b_X, bdot_X: rotor X's flapping angle and rate (infinite blades: one coning angle)"),
)


def _print_state_legend(roots) -> None:
    """One line per label pattern that appears among the dominant states (issue 28, item 10)."""
    labels = {lab for r in roots for lab, _ in r.participation if lab in r.dominant()}
    for prefix, text in _STATE_NAMES:
        if any(lab.startswith(prefix) or lab.startswith(prefix.replace("_", "dot_")) for lab in labels):
            typer.echo(f"  {text}")


def _frequencies(ctx: typer.Context, freq: list[str] | None) -> list[float]:
    tokens = list(freq or []) + list(ctx.args)
    vals: list[float] = []
    for tok in tokens:
        for part in str(tok).replace(",", " ").split():
            try:
                v = float(part)
            except ValueError:
                raise InputError(f"--freq: {part!r} is not a number") from None
            if not math.isfinite(v) or v < 0:
                raise InputError(f"--freq: frequencies must be finite and ≥ 0 (rad per unit Ωt), got {part}")
            vals.append(v)
    if not vals:
        raise InputError("--freq: give at least one angular frequency (rad per unit Ωt), e.g. --freq 0.1 1 10")
    return vals


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})  # "-5" reaches the range check
@guard
def response(
    ctx: typer.Context,
    config: Annotated[Path, typer.Argument(help="TOML configuration file.")],
    input: Annotated[str, typer.Option("--input", help="Pitch input: theta_U or theta_L.")] = "",
    output: Annotated[str, typer.Option("--output", help="Output NAME or NAME@r=..,psi=.. (e.g. V_L@r=0.7,psi=0; b_U).")] = "",
    freq: Annotated[list[str] | None, typer.Option("--freq", help="Angular frequencies ω (rad per unit Ωt): --freq F1 F2 ...")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of text.")] = False,
    plot: Annotated[Path | None, typer.Option("--plot", help="Also write a Bode plot (.png, .pdf, .svg).")] = None,
):
    """Gain and phase of the exact transfer function from a pitch input to an output."""
    from coaxflow import analysis as an

    cfg = load_config(config, time_steps=False)  # the exact transfer function: no time step
    if not input:
        raise InputError("--input: give the pitch input, theta_U or theta_L")
    if not output:
        raise InputError("--output: give an output, e.g. V_L or V_L@r=0.7,psi=0")
    w = _frequencies(ctx, freq)
    if plot is not None:
        plot = output_path(plot, "--plot", suffixes=_FIG)
    try:
        an.parse_output_spec(output)
    except ValueError as err:
        raise InputError(f"--output: {err}") from None
    try:
        fr = an.frequency_response(cfg, input=input, output=output, freq=w)
    except an.AnalysisError as err:
        raise _analysis_error(err) from None
    if plot is not None:
        fig = _bode(fr)
        with atomic_path(plot) as tmp:
            fig.savefig(tmp, dpi=120)
    if as_json:
        typer.echo(json.dumps({"config": str(config), **fr.as_dict()}))
    else:
        for i, coord in enumerate(fr.coords):
            where = "" if coord == fr.output else f" at {coord}"
            typer.echo(f"{fr.input} → {fr.output}{where}  (ω in rad per unit Ωt; phase of the output relative to the input)")
            typer.echo(f"{'ω':>12}  {'gain':>14}  {'phase (deg)':>12}")
            for k, wk in enumerate(fr.freq):
                typer.echo(f"{wk:>12.6g}  {fr.gain[k, i]:>14.8g}  {fr.phase_deg[k, i]:>12.6f}")
    if plot is not None:
        typer.echo(f"wrote {plot}", err=as_json)


def _bode(fr):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    order = np.argsort(fr.freq)
    w = fr.freq[order]
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6))
    logx = bool(np.all(w > 0))
    ph = np.degrees(np.unwrap(np.angle(fr.response[order]), axis=0))
    for i, coord in enumerate(fr.coords):
        lab = coord if coord != fr.output else fr.output
        (ax1.loglog if logx else ax1.semilogy)(w, fr.gain[order, i], marker=".", label=lab)
        (ax2.semilogx if logx else ax2.plot)(w, ph[:, i], marker=".")
    ax1.set_ylabel("gain")
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("ω (rad per unit Ωt)")
    ax1.set_title(f"{fr.input} → {fr.output}")
    if len(fr.coords) > 1:
        ax1.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


@app.command()
@guard
def fmu(
    config: Annotated[Path, typer.Argument(help="TOML configuration file.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="FMU file to write (.fmu).")],
):
    """Build an FMI 2.0 co-simulation FMU (pythonfmu) around the real-time stepper."""
    cfg = load_config(config)
    out = output_path(out, suffixes=(".fmu",))
    try:
        from coaxflow.fmu import build_fmu
    except ImportError as err:
        raise InputError(f"fmu: needs the 'fmu' extra (pythonfmu): {err}") from None
    try:
        path = build_fmu(cfg, out)
    except ValueError as err:
        raise InputError(str(err)) from None
    typer.echo(f"wrote {path} (FMI 2.0 co-simulation; the host needs Python with coaxflow installed)")
