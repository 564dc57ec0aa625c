"""Analysis commands: ``stability``, ``response`` (linear analysis, docs/analysis.md) and ``fmu``."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Annotated

import typer

from coaxflow._io import atomic_path
from coaxflow.cli._app import InputError, app, guard, load_config, output_path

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


def _frequencies(ctx: typer.Context, freq: list[str] | None, freq_range: tuple[str, str] | None, points: int) -> list[float]:
    """``--freq F1 F2 ...`` or ``--freq-range FMIN FMAX --points N`` (log-spaced), checked."""
    tokens = list(freq or []) + list(ctx.args)
    if freq_range is not None:
        if tokens:
            raise InputError("--freq-range: give either --freq F1 F2 ... or --freq-range FMIN FMAX, not both")
        lo_hi = []
        for part in freq_range:
            try:
                lo_hi.append(float(part))
            except ValueError:
                raise InputError(f"--freq-range: {part!r} is not a number") from None
        lo, hi = lo_hi
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise InputError(f"--freq-range: FMIN and FMAX must be finite with 0 < FMIN < FMAX (rad per unit Ωt), got {lo:g} {hi:g}")
        if not 2 <= points <= 10000:
            raise InputError(f"--points: from 2 to 10000 frequencies, got {points}")
        import numpy as np

        return [float(v) for v in np.geomspace(lo, hi, points)]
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
        raise InputError("--freq: give at least one angular frequency (rad per unit Ωt), e.g. --freq 0.1 1 10, or --freq-range 0.01 10")
    return vals


def _gain_units(output: str) -> str:
    """Units of a gain from a pitch input (rad) to ``output`` (the result variables' units, solution.py)."""
    base = output.split("@")[0].split("_")[0]
    return {"V": "(V/ΩR) per rad", "b": "rad per rad", "flap": "rad per rad"}.get(base, "per rad")


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})  # "-5" reaches the range check
@guard
def response(
    ctx: typer.Context,
    config: Annotated[Path, typer.Argument(help="TOML configuration file.")],
    input: Annotated[str, typer.Option("--input", help="Pitch input: theta_U or theta_L.")] = "",
    output: Annotated[str, typer.Option("--output", help="Output NAME or NAME@r=..,psi=.. (e.g. V_L@r=0.7,psi=0; b_U).")] = "",
    freq: Annotated[list[str] | None, typer.Option("--freq", help="Angular frequencies ω (rad per unit Ωt): --freq F1 F2 ...")] = None,
    freq_range: Annotated[
        tuple[str, str] | None, typer.Option("--freq-range", help="FMIN FMAX: log-spaced frequencies (rad per unit Ωt), with --points.")
    ] = None,
    points: Annotated[int, typer.Option("--points", help="Number of frequencies of --freq-range (2 to 10000).")] = 50,
    sidebands: Annotated[
        int, typer.Option("--sidebands", help="Periodic systems: report the output harmonics ω + mΩ for |m| ≤ this (0 to 16).")
    ] = 1,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of text.")] = False,
    plot: Annotated[Path | None, typer.Option("--plot", help="Also write a Bode plot (.png, .pdf, .svg).")] = None,
):
    """Gain and phase from a pitch input to an output: the exact transfer function, or for periodic
    systems (finite blades) the harmonic transfer function at ω and its sidebands ω + mΩ."""
    from coaxflow import analysis as an

    cfg = load_config(config, time_steps=False)  # the exact transfer function: no time step
    if not input:
        raise InputError("--input: give the pitch input, theta_U or theta_L")
    if not output:
        raise InputError("--output: give an output, e.g. V_L or V_L@r=0.7,psi=0")
    w = _frequencies(ctx, freq, freq_range, points)
    if not 0 <= sidebands <= 16:
        raise InputError(f"--sidebands: from 0 to 16, got {sidebands}")
    if plot is not None:
        plot = output_path(plot, "--plot", suffixes=_FIG)
    try:
        an.parse_output_spec(output)
    except ValueError as err:
        raise InputError(f"--output: {err}") from None
    from coaxflow.models import build_model

    try:
        system = build_model(cfg).system()
        if system.is_periodic or an.has_periodic_map(system, an.parse_output_spec(output)[0]):
            fr = an.harmonic_response(cfg, input=input, output=output, freq=w, sidebands=sidebands)
        else:
            fr = an.frequency_response(cfg, input=input, output=output, freq=w)
    except an.AnalysisError as err:
        raise _analysis_error(err) from None
    periodic = isinstance(fr, an.HarmonicResponse)
    if plot is not None:
        fig = _bode_harmonic(fr, output) if periodic else _bode(fr, output)
        with atomic_path(plot) as tmp:
            fig.savefig(tmp, dpi=120)
    if as_json:
        typer.echo(json.dumps({"config": str(config), **fr.as_dict(), "gain_units": _gain_units(output)}))
    elif periodic:
        _print_harmonic(fr, output)
    else:
        for i, coord in enumerate(fr.coords):
            where = "" if coord == fr.output else f" at {coord}"
            typer.echo(f"{fr.input} → {fr.output}{where}  (ω in rad per unit Ωt; gain in {_gain_units(output)}; phase of the output relative to the input)")
            typer.echo(f"{'ω':>12}  {'gain':>14}  {'phase (deg)':>12}")
            for k, wk in enumerate(fr.freq):
                typer.echo(f"{wk:>12.6g}  {fr.gain[k, i]:>14.8g}  {fr.phase_deg[k, i]:>12.6f}")
    if plot is not None:
        typer.echo(f"wrote {plot}", err=as_json)


def _print_harmonic(fr, output: str) -> None:
    typer.echo(
        f"harmonic transfer function (periodic coefficients, Ω = {fr.base:.6g} rad per unit Ωt; truncation |k| ≤ {fr.truncation}, "
        f"last change {fr.truncation_change:.1e}): a sin(ωt) in gives Σ_m a|T_m| sin((ω + mΩ)t + arg T_m) out"
    )
    for i, coord in enumerate(fr.coords):
        where = "" if coord == fr.output else f" at {coord}"
        typer.echo(f"{fr.input} → {fr.output}{where}  (gain in {_gain_units(output)})")
        typer.echo(f"{'ω':>12}  {'m':>3}  {'ω + mΩ':>12}  {'gain':>14}  {'phase (deg)':>12}")
        for k, wk in enumerate(fr.freq):
            for j, m in enumerate(fr.sidebands):
                typer.echo(f"{wk:>12.6g}  {m:>3d}  {wk + m * fr.base:>12.6g}  {fr.gain[k, j, i]:>14.8g}  {fr.phase_deg[k, j, i]:>12.6f}")


def _bode_axes(w, title: str, output: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6))
    logx = bool(np.all(w > 0))
    ax1.set_ylabel(f"gain [{_gain_units(output)}]")
    ax2.set_ylabel("phase (deg, unwrapped)")
    ax2.set_xlabel("input ω (rad per unit Ωt)")
    ax1.set_title(title)
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    return fig, ax1, ax2, logx


def _bode(fr, output: str):
    import numpy as np

    order = np.argsort(fr.freq)
    w = fr.freq[order]
    fig, ax1, ax2, logx = _bode_axes(w, f"{fr.input} → {fr.output}", output)
    ph = np.degrees(np.unwrap(np.angle(fr.response[order]), axis=0))
    for i, coord in enumerate(fr.coords):
        lab = coord if coord != fr.output else fr.output
        (ax1.loglog if logx else ax1.semilogy)(w, fr.gain[order, i], marker=".", label=lab)
        (ax2.semilogx if logx else ax2.plot)(w, ph[:, i], marker=".")
    if len(fr.coords) > 1:
        ax1.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _bode_harmonic(fr, output: str):
    """Gain and unwrapped phase of each sideband ``T_m`` against the input frequency (first row)."""
    import numpy as np

    order = np.argsort(fr.freq)
    w = fr.freq[order]
    where = "" if fr.coords[0] == fr.output else f" at {fr.coords[0]}"
    fig, ax1, ax2, logx = _bode_axes(w, f"{fr.input} → {fr.output}{where} (harmonic transfer function)", output)
    for j, m in enumerate(fr.sidebands):
        resp = fr.response[order, j, 0]
        if not np.any(np.abs(resp) > 0):
            continue  # a sideband the system does not produce (exactly zero)
        lab = "m = 0 (ω)" if m == 0 else f"m = {m:+d} (ω {'+' if m > 0 else '−'} {abs(m) * fr.base:.3g})"
        (ax1.loglog if logx else ax1.semilogy)(w, np.abs(resp), marker=".", label=lab)
        (ax2.semilogx if logx else ax2.plot)(w, np.degrees(np.unwrap(np.angle(resp))), marker=".")
    ax1.legend(fontsize=8)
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
