"""Core commands: ``run``, ``trim``, ``plot``, ``reproduce``, ``bench``."""

from __future__ import annotations

import json
import math
import re
import shlex
import sys
import time
from pathlib import Path
from typing import Annotated

import typer

from coaxflow._io import atomic_path, check_directory, check_free_space, write_bytes_atomic, write_netcdf
from coaxflow._version import __version__
from coaxflow._errors import ConfigError
from coaxflow.cli._app import InputError, app, guard, load_config, output_path
from coaxflow.paths import safe_name

_FIGS = (".png", ".pdf", ".svg")


def _version(value: bool):
    if value:
        typer.echo(f"coaxflow {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    ctx: typer.Context,
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")] = False,
):
    """coaxflow command line."""
    if ctx.invoked_subcommand == "reproduce":  # list the figure sets in its help (imported only here)
        _describe_studies(ctx)


_STABILITY_HELP = ("Decide the system's stability from its characteristic roots first, and warn if unstable "
                   "(measured here: 0.1 s for 4 inflow states per rotor, 0.7 s for 10, 7.6 s for 20).")


def _command_line() -> str:
    return "coaxflow " + " ".join(shlex.quote(a) for a in sys.argv[1:])


# ---------------------------------------------------------------------------------------------
# run
# ---------------------------------------------------------------------------------------------


@app.command()
@guard
def run(
    config: Annotated[Path, typer.Argument(help="TOML configuration file.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Result file (netCDF, .nc).")],
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show a progress bar (on a terminal).")] = True,
    stability: Annotated[bool, typer.Option("--stability/--no-stability", help=_STABILITY_HELP)] = True,
):
    """Run one simulation and write the result Dataset as netCDF.

    Before running: the trimmed pitch, the result's size (at most 1 GiB) and the free disk space
    are checked, and an unstable system is reported in one warning line.  A run that diverges
    stops with exit status 3.
    """
    from coaxflow.simulation import run as run_sim

    cfg = load_config(config)
    out = output_path(out, suffixes=(".nc",))

    def preflight(size):
        try:
            check_free_space(out, size.bytes * 1.05 + 2**16, "--out")
        except ValueError as err:
            raise InputError(str(err)) from None

    ds = run_sim(cfg, progress=progress and sys.stderr.isatty(), preflight=preflight, check_stability=stability)
    from coaxflow.solution import stamp

    write_netcdf(stamp(ds, _command_line()), out)
    typer.echo(f"wrote {out} (t = 0 … {float(ds.t[-1]):g}, {ds.sizes['t']} steps, method {ds.attrs['method']})")


# ---------------------------------------------------------------------------------------------
# trim
# ---------------------------------------------------------------------------------------------


def _steady_report(cfg, model, system, tr) -> dict:
    """The steady state of a trim as JSON-ready lists (the ``steady`` member of ``trim --json``)."""
    steady = {}
    stations = model.stations
    if stations is not None:
        steady["r"] = list(stations.r)
        steady["psi_deg"] = list(stations.psi_deg)
    roles = model.roles
    names = [f"V_{a}{b}" for a in roles for b in roles] + [f"V_{a}" for a in roles] + ["V_below"]
    for name in names:
        if name in system.outputs:
            val = tr.steady.output(system, name)
            if stations is not None:  # over r (and psi when several azimuths are asked for)
                val = val.reshape(stations.shape)
                val = val[:, 0] if stations.shape[1] == 1 else val
            steady[name] = val.tolist()
    for name, rows in model.state_groups().items():
        if name.startswith("alpha"):
            steady[name] = tr.steady.x[rows].tolist()
    steady[f"delta_{roles[0]}"] = tr.steady.terminal.tolist()
    for name in model.load_outputs:  # C_T of each rotor (or the proof of concept's lift F)
        steady[name] = float(tr.steady.output(system, name)[0])
    return steady


def _json_float(v: float):
    """A float for JSON: NaN (an undefined figure of merit) as null."""
    return None if v != v else float(v)


def _flow_report(op) -> dict[str, float]:
    """The solved momentum mass flow of each rotor (λ, λ_m, V_T, V), empty for a numeric freestream."""
    return {} if op.flow is None else op.flow.report(op.model.roles)


def _fmt_row(values, width=11) -> str:
    return "".join(f"{v:>{width}.5g}" for v in values)


def _pick(n: int, most: int = 8) -> list[int]:
    if n <= most:
        return list(range(n))
    return sorted({round(k * (n - 1) / (most - 1)) for k in range(most)})


@app.command()
@guard
def trim(
    config: Annotated[Path, typer.Argument(help="TOML configuration file.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of text.")] = False,
    stability: Annotated[bool, typer.Option("--stability/--no-stability", help=_STABILITY_HELP)] = True,
):
    """Print the trimmed pitch angles and a one-screen summary of the steady state, with units.

    For finite blades the steady state is periodic and the summary shows its revolution means.
    With blade elements (the multi-state kinds) it also gives each rotor's torque and figure of
    merit (C_T, C_Q per one disk area); with freestream = "momentum" the solved mass flows.
    """
    from coaxflow.simulation import pitch_in_radians, trimmed

    cfg = load_config(config, time_steps=False)  # harmonic balance / the steady state: no time step
    op = trimmed(cfg, check_stability=stability)
    model, system, tr = op.model, op.system, op.trim
    names = list(model.inputs)
    steady = _steady_report(cfg, model, system, tr)
    extra = dict(model.trim_summary(cfg))
    perf = op.performance
    flow = _flow_report(op)
    rad = pitch_in_radians(model)
    pitch_unit = "rad" if rad else "1 (scaled model units)"
    periodic = system.is_periodic
    if as_json:
        from coaxflow.performance import NORMALISATION

        units = {n: pitch_unit for n in names} | {"delay": "1 (Ωt, rad of rotor azimuth)", "r": "1 (r/R)", "psi_deg": "degree",
                                                   "V": "1 (per ΩR)", "alpha": "1", "delta": "1", "C_T": "1", "F": "1 (model units)"}
        body = {**{n: float(v) for n, v in zip(names, tr.pitch)}, "steady": steady, "kind": cfg.model.kind,
                "mode": cfg.trim.mode, "delay": float(system.delay), "periodic": periodic, "units": units}
        if perf is not None:
            body["performance"] = {k: _json_float(v) for k, v in perf.as_dict().items()}
            units |= {"C_Q": f"1 ({NORMALISATION}; C_P = C_Q)", "C_T": f"1 ({NORMALISATION})", "FM": "1", "lambda": "1 (per ΩR)"}
        if flow:
            body["mass_flow"] = flow
        if op.report:
            body["convergence"] = {k: float(v) for k, v in op.report.items()}
        body.update({k: float(v) for k, v in extra.items() if k not in body})
        typer.echo(json.dumps(body))
        return
    mode = cfg.trim.mode
    target = ""
    if mode in ("load-sharing", "torque-balance"):
        key = cfg.model.load_sharing_key
        val = getattr(cfg.trim, key)
        target = f" ({key} = {val if val is not None else 1.0:g}" + (" per rotor)" if key == "C_T" and mode == "load-sharing" else " in total)")
    typer.echo(f"{cfg.model.kind}, {mode} trim{target}; steady state with steady co-state terminal values"
               + ("; finite blades: revolution means of the periodic steady state" if periodic else ""))
    unit = "rad" if rad else "(model units)"
    typer.echo("pitch    " + "   ".join(
        f"{n} = {v:.6f} {unit}" + (f" ({math.degrees(v):.2f}°)" if rad else "") for n, v in zip(names, tr.pitch)))
    typer.echo(f"delay    d̄ = {system.delay:g} (Ωt)")
    for k, v in extra.items():
        typer.echo(f"         {k} = {float(v):.6g}")
    if flow:
        typer.echo("flow     " + "   ".join(f"{k} = {v:.6g}" for k, v in flow.items()) + " (momentum mass flow, per ΩR)")
    loads = [k for k in steady if k.startswith(("C_T_", "F_"))]
    if loads:
        typer.echo("loads    " + "   ".join(f"{k} = {steady[k]:.6g}" for k in loads) + ("" if loads[0].startswith("C_T") else " (model units)"))
    if perf is not None:
        d = perf.as_dict()
        shown = [f"C_Q_{r.role}" for r in perf.rotors] + [f"FM_{r.role}" for r in perf.rotors] + ["C_T", "C_Q", "FM"]
        typer.echo("torque   " + "   ".join(f"{k} = {d[k]:.6g}" for k in shown) + " (C_T, C_Q per one disk area; C_P = C_Q)")
    vel = [k for k in steady if k.startswith("V_")]
    if "r" in steady:
        idx = _pick(len(steady["r"]))
        psi = steady["psi_deg"]
        note = f" (first of {len(psi)} azimuths)" if len(psi) > 1 else ""
        shown = f", {len(idx)} of {len(steady['r'])} stations" if len(idx) < len(steady["r"]) else ""
        typer.echo(f"velocity per ΩR at ψ = {psi[0]:g}°{note}{shown}")
        typer.echo(f"  {'r/R':<6}" + _fmt_row([steady["r"][i] for i in idx]))
        for k in vel:
            row = steady[k] if len(psi) == 1 else [v[0] for v in steady[k]]
            typer.echo(f"  {k:<6}" + _fmt_row([row[i] for i in idx]))
    elif vel:
        typer.echo("velocity " + "   ".join(f"{k} = {steady[k][0]:.6g}" for k in vel) + " (per ΩR)")
    labels = list(model.state_labels)
    for k in [k for k in steady if k.startswith(("alpha", "delta"))]:
        vals = steady[k]
        idx = _pick(len(vals), 6)
        lab = [labels[i] if i < len(labels) else str(i) for i in idx]
        more = f"  ({len(vals)} states, {len(idx)} shown)" if len(idx) < len(vals) else ""
        typer.echo(f"{k:<9}" + "  ".join(f"{a} = {vals[i] + 0.0:.5g}" for a, i in zip(lab, idx)) + more)  # + 0.0: no "-0"


# ---------------------------------------------------------------------------------------------
# plot
# ---------------------------------------------------------------------------------------------


def load_result(result: Path):
    import xarray as xr

    if not result.is_file():
        raise InputError(f"RESULT: file {str(result)!r} does not exist")
    try:
        ds = xr.load_dataset(result, engine="h5netcdf")
    except Exception as err:  # noqa: BLE001 - any reader failure means the file is not a result
        raise InputError(f"RESULT: cannot read {str(result)!r} as a coaxflow netCDF result ({' '.join(str(err).split())[:200]})") from None
    missing = [a for a in ("coaxflow_version", "kind") if a not in ds.attrs]
    if missing:
        raise InputError(f"RESULT: {str(result)!r} is not a coaxflow result (missing {', '.join(missing)})")
    return ds


def _check_config_json(ds, result: Path) -> None:
    from coaxflow.solution import result_config

    try:
        result_config(ds)
    except ConfigError as err:
        raise InputError(f"RESULT: {str(result)!r}: {err}") from None


def _figure_path(out: Path | None, default_stem: str, fmt: str | None) -> tuple[Path, str]:
    from coaxflow.plots import FORMATS

    if fmt is not None and fmt not in FORMATS:
        raise InputError(f"--format: choose one of {', '.join(FORMATS)}, got {fmt!r}")
    if out is None:
        out = Path(f"{default_stem}.{fmt or 'png'}")
    elif out.suffix == "" and fmt is not None:
        out = out.with_name(out.name + "." + fmt)
    out = output_path(out, suffixes=_FIGS)
    suffix = out.suffix.lower().lstrip(".")
    if fmt is not None and fmt != suffix:
        raise InputError(f"--format: {fmt} does not match --out {str(out)!r}; give one of them, or the same")
    return out, suffix


def _dpi(dpi: int | None) -> int | None:
    if dpi is not None and not (10 <= dpi <= 2400):
        raise InputError(f"--dpi: give 10 to 2400 dots per inch, got {dpi}")
    return dpi


def _parse_sel(items: list[str] | None, da, ds) -> dict:
    """``--sel NAME=VALUE`` items → an exact selection on ``da``'s dimensions (numeric: nearest
    value within a relative 1e-9, time: within half a step; labels: exact)."""
    import numpy as np

    sel = {}
    for item in items or []:
        key, eq, raw = item.partition("=")
        key, raw = key.strip(), raw.strip()
        if not eq or not key or not raw:
            raise InputError(f"--sel: give NAME=VALUE, e.g. --sel r=0.8, got {item!r}")
        if key not in da.dims:
            where = f"its dimensions are {', '.join(da.dims)}" if da.dims else "it has no dimensions"
            raise InputError(f"--sel {key}: {da.name} has no dimension {key!r}; {where}")
        coord = ds[key].values
        if coord.dtype.kind in "fiu":
            try:
                v = float(raw)
            except ValueError:
                raise InputError(f"--sel {key}: {raw!r} is not a number") from None
            k = int(np.argmin(np.abs(coord - v)))
            tol = 0.5 * float(coord[1] - coord[0]) if key == "t" and coord.size > 1 else 1e-9 * max(1.0, abs(v))
            if not abs(coord[k] - v) <= tol:
                have = ", ".join(f"{c:g}" for c in coord[:12]) + (", …" if coord.size > 12 else "")
                raise InputError(f"--sel {key}={raw}: no such {key} in the result; it has {key} = {have}")
            sel[key] = coord[k]
        else:
            labels = [str(c) for c in coord]
            if raw not in labels:
                raise InputError(f"--sel {key}={raw}: no such {key}; choose one of {', '.join(labels[:20])}")
            sel[key] = coord[labels.index(raw)]
    return sel


@app.command()
@guard
def plot(
    result: Annotated[Path, typer.Argument(help="Result file written by `coaxflow run`.")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Figure file (.png, .pdf, .svg); default: RESULT_VAR.FORMAT here.")] = None,
    var: Annotated[str | None, typer.Option("--var", "-v", help="One variable to plot (e.g. V_L); default: an overview.")] = None,
    sel: Annotated[list[str] | None, typer.Option("--sel", "-s", help="Select along a dimension, NAME=VALUE (repeat): --sel r=0.8 --sel psi=0.")] = None,
    format: Annotated[str | None, typer.Option("--format", "-f", help="png, pdf or svg (default: from --out, else png).")] = None,
    dpi: Annotated[int | None, typer.Option("--dpi", help="Resolution of raster output (dots per inch).")] = None,
):
    """Plot a result: one variable against Ωt (--var, with --sel), or the usual overview.

    Axis labels carry the symbols and units (velocities per ΩR, flapping in rad).
    """
    ds = load_result(result)
    dpi = _dpi(dpi)
    if var is None:
        if sel:
            raise InputError("--sel: needs --var (the overview shows every station)")
        for v in ("delta_U", "alpha_U"):
            if v not in ds:
                raise InputError(f"RESULT: {str(result)!r} is not a coaxflow result (missing {v})")
        _check_config_json(ds, result)
    elif var not in ds.data_vars:
        raise InputError(f"--var: no variable {var!r} in the result; choose one of {', '.join(ds.data_vars)}")
    out, fmt = _figure_path(out, f"{result.stem}_{safe_name(var, '--var') if var else 'overview'}", format)  # var: from the file
    import matplotlib

    matplotlib.use("Agg")  # this process only writes files
    from coaxflow import plots

    if var is None:
        try:
            fig = plots.overview(ds)
        except KeyError as err:  # a variable the overview (or its velocity profile) reads is missing
            m = re.search(r"No variable named '([^']+)'", str(err))
            name = m.group(1) if m else (err.args[0] if err.args else "?")
            raise InputError(f"RESULT: {str(result)!r} lacks the variable {name!r} that the overview needs "
                              "(plot one variable with --var)") from None
    else:
        da = ds[var]
        picked = _parse_sel(sel, da, ds)
        da = da.sel(picked) if picked else da
        try:
            fig = plots.plot_variable(da)
        except ValueError as err:
            raise InputError(f"--var {var}: {err}") from None
    path = plots.save(fig, out, dpi=dpi, format=fmt)
    typer.echo(f"wrote {path}")


# ---------------------------------------------------------------------------------------------
# reproduce
# ---------------------------------------------------------------------------------------------

#: Figures each study writes (measured), for the time-left estimate of a first run; later runs
#: take the count from the index.json they wrote.
_EXPECTED_FIGURES = {"chapter3": 21, "chapter4": 73}


def _study_names() -> list[str]:
    from coaxflow.studies import STUDIES

    return sorted(STUDIES)


def _describe_studies(ctx: typer.Context) -> None:
    cmd = ctx.command.get_command(ctx, "reproduce") if hasattr(ctx.command, "get_command") else None
    if cmd is None:
        return
    names = ", ".join(_study_names())
    for p in cmd.params:
        if p.name == "chapter":
            p.help = f"Which figure set: {names}."


class _Progress:
    """Per-figure progress: an updating line on a terminal, plain lines otherwise, with time left.

    Time left comes from the previous run's timings in ``index.json`` when there are some (the
    figures of a study come in bursts after long computations), else from the mean time per
    figure and the expected count.
    """

    #: Seconds without a figure after which a plain "computing" line is printed (the studies compute
    #: their runs before their first figures: chapter6 for minutes).
    HEARTBEAT = 30.0

    def __init__(self, label: str, expected: int | None, tty: bool, profile: list[float] | None = None,
                 heartbeat: float | None = None):
        import threading

        self.label, self.expected, self.tty, self.profile = label, expected, tty, profile or []
        self.t0 = time.perf_counter()
        self.n = 0
        self.elapsed: list[float] = []
        self._last = self.t0
        self._stop = threading.Event()
        self._beat = self.HEARTBEAT if heartbeat is None else float(heartbeat)
        self._thread = threading.Thread(target=self._heartbeat, name="coaxflow-progress", daemon=True)
        self._thread.start()

    def _heartbeat(self) -> None:
        """Every ``HEARTBEAT`` s with no figure: one line saying the study is still computing."""
        while not self._stop.wait(self._beat / 4):
            now = time.perf_counter()
            if now - self._last >= self._beat:
                self._last = now
                line = f"{self.label}: computing before figure {self.n + 1} ({now - self.t0:.0f} s so far)"
                typer.echo(("\r\033[K" + line) if self.tty else line, nl=not self.tty, err=True)

    def _left(self, spent: float) -> float | None:
        n, prof = self.n, self.profile
        if len(prof) > n and prof[n - 1] > 0:
            return (prof[-1] - prof[n - 1]) * spent / prof[n - 1]
        if self.expected and n < self.expected:
            return spent / n * (self.expected - n)
        return None

    def __call__(self, saved) -> None:
        self.n += 1
        self._last = time.perf_counter()
        spent = self._last - self.t0
        self.elapsed.append(round(spent, 2))
        total = f"/{self.expected}" if self.expected and self.n <= self.expected else ""
        left = self._left(spent)
        tail = f", about {left:.0f} s left" if left is not None and self.n < (self.expected or 0) else ""
        line = f"{self.label}: figure {self.n}{total} {saved.path.name} ({spent:.1f} s{tail})"
        if self.tty:
            typer.echo("\r\033[K" + line, nl=False, err=True)
        else:
            typer.echo(line, err=True)

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        if self.tty and self.n:
            typer.echo("", err=True)


def _write_index(out: Path, chapter: str, figures, written, elapsed=None) -> list[Path]:
    """``index.md`` and ``index.json``: every file written, figures with their number and caption."""
    figs = {Path(f.path).name: f for f in figures}
    records = []
    for p in written:
        name = Path(p).name
        f = figs.get(name)
        if f is not None:
            text = f.caption
            if f.number and text.startswith("Fig"):
                text = text.split(":", 1)[-1].strip() if ":" in text else text
            records.append({"file": name, "figure": f.number, "caption": text})
        else:
            records.append({"file": name, "figure": None, "caption": "summary of the study's numbers (JSON)" if name.endswith(".json") else ""})
    def order(r):  # figures by number, then the other files
        if not r["figure"]:
            return (1, (), r["file"])
        return (0, tuple(int(x) if x.isdigit() else x for x in re.split(r"[-.]", r["figure"])), r["file"])

    records.sort(key=order)
    lines = [f"# coaxflow reproduce {chapter}", "", f"Written by coaxflow {__version__}; {len(figs)} figures.", ""]
    for r in records:
        num = f"**Fig. {r['figure']}.** " if r["figure"] else ""
        lines.append(f"- {num}[{r['file']}]({r['file']}){': ' + r['caption'] if r['caption'] else ''}")
    md, js = out / "index.md", out / "index.json"
    write_bytes_atomic(md, ("\n".join(lines) + "\n").encode())
    body = {"chapter": chapter, "coaxflow_version": __version__, "files": records}
    if elapsed:
        body["elapsed_seconds"] = list(elapsed)  # at each figure: the next run's time-left estimate
    write_bytes_atomic(js, json.dumps(body, indent=1, ensure_ascii=False).encode())
    return [md, js]


def _expected(out: Path, chapter: str) -> tuple[int | None, list[float]]:
    """(figure count, elapsed seconds at each figure) of the previous run into ``out``, if any."""
    try:
        old = json.loads((out / "index.json").read_text())
        if old.get("chapter") == chapter:
            count = sum(1 for r in old["files"] if r.get("figure") is not None or r["file"].endswith(_FIGS))
            prof = [float(x) for x in old.get("elapsed_seconds", [])]
            return count, prof if len(prof) == count else []
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass
    return _EXPECTED_FIGURES.get(chapter), []


def _files_under(folder: Path) -> set[Path]:
    """Every file and folder under ``folder`` now (none if it does not exist)."""
    return set(folder.rglob("*")) if folder.is_dir() else set()


def _remove_new_files(folder: Path, before: set[Path]) -> None:
    """Remove what appeared under ``folder`` since ``before`` (files first, then emptied folders)."""
    new = sorted(_files_under(folder) - before, key=lambda p: len(p.parts), reverse=True)
    for path in new:
        try:
            if path.is_dir():
                path.rmdir()
            else:
                path.unlink()
        except OSError:
            pass


@app.command()
@guard
def reproduce(
    chapter: Annotated[str, typer.Argument(help="Which figure set (e.g. chapter3, chapter4).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Directory for the figures (created).")],
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Report each figure (a line per figure when not on a terminal).")] = True,
    format: Annotated[str, typer.Option("--format", "-f", help="Figure format: png, pdf or svg.")] = "png",
    dpi: Annotated[int | None, typer.Option("--dpi", help="Resolution of raster figures (dots per inch).")] = None,
    data: Annotated[Path | None, typer.Option("--data", help="chapter7 only: the dataset (parquet from `coaxflow dataset chapter7`); default: built into --out on first use.")] = None,
    lift_slope: Annotated[float | None, typer.Option("--lift-slope", help="chapter6 only: blade lift slope a per rad, in (0, 10] (default 5.73; 6.0 reproduces the printed θ = 0.0432).")] = None,
    quick: Annotated[bool, typer.Option("--quick", help="A reduced run of the study (fewer cases and states; a smoke test of every figure).")] = False,
):
    """Regenerate a chapter's figure set of the dissertation, with index.md listing each file and caption."""
    import inspect

    from coaxflow import plots
    from coaxflow.studies import STUDIES

    if chapter not in STUDIES:
        raise InputError(f"CHAPTER: unknown figure set {chapter!r}; choose one of {', '.join(sorted(STUDIES))}")
    options = {}
    if data is not None:
        if "data" not in inspect.signature(STUDIES[chapter]).parameters:
            raise InputError(f"--data: {chapter} does not read a dataset (only chapter7 does)")
        if not data.is_file():
            raise InputError(f"--data: {data}: no such file")
        options["data"] = data
    if lift_slope is not None:
        if "lift_slope" not in inspect.signature(STUDIES[chapter]).parameters:
            raise InputError(f"--lift-slope: {chapter} has no lift-slope choice (only chapter6 does)")
        if not (0.0 < lift_slope <= 10.0):  # the models' range; False for NaN
            raise InputError(f"--lift-slope: must be in (0, 10] per rad, got {lift_slope:g}")
        options["lift_slope"] = lift_slope
    if quick:
        if "quick" not in inspect.signature(STUDIES[chapter]).parameters:
            raise InputError(f"--quick: {chapter} has no reduced run")
        options["quick"] = True
    if format not in plots.FORMATS:
        raise InputError(f"--format: choose one of {', '.join(plots.FORMATS)}, got {format!r}")
    dpi = _dpi(dpi)
    try:
        check_directory(out, "--out")
    except ValueError as err:
        raise InputError(str(err)) from None
    import matplotlib

    matplotlib.use("Agg")
    count, profile = _expected(out, chapter)
    report = _Progress(chapter, count, sys.stderr.isatty(), profile) if progress else None
    before = _files_under(out)
    try:
        with plots.output_options(format=format, dpi=dpi), plots.recording(report) as figures:
            written = STUDIES[chapter](out, progress=False, **options)
    except KeyboardInterrupt:  # SIGINT, SIGTERM, SIGHUP: remove what this run wrote ("no partial output")
        _remove_new_files(out, before)
        raise
    finally:
        if report is not None:
            report.close()
    index = _write_index(out, chapter, figures, written, report.elapsed if report is not None else None)
    typer.echo(f"wrote {len(written)} files to {out} ({len(figures)} figures; captions in {index[0].name})")


# ---------------------------------------------------------------------------------------------
# bench
# ---------------------------------------------------------------------------------------------


#: The configurations ``bench --setup`` times by default: one per kind of run.
SETUP_EXAMPLES = ("poc_coaxial.toml", "infinite_blade.toml", "finite_blade.toml", "harrington_rotor1.toml", "slow/forward_flight.toml")


def _bench_setup(config: list[Path] | None) -> list[dict]:
    from coaxflow.setup_costs import format_setup, setup_costs

    if config:
        paths = list(config)
        for p in paths:
            if not p.is_file():
                raise InputError(f"--config: {p}: no such file")
    else:
        here = Path(__file__).resolve().parents[3] / "examples"
        paths = [here / name for name in SETUP_EXAMPLES if (here / name).is_file()]
        if not paths:
            raise InputError("--setup: the examples folder is not beside this installation; give --config FILE")
    typer.echo("set-up costs of one `coaxflow run` (wall s; each config in a fresh interpreter, the fast solver)")
    try:
        records = setup_costs(paths, log=typer.echo)
    except (RuntimeError, ValueError) as err:
        raise InputError(f"--setup: {err}") from None
    typer.echo("")
    typer.echo(format_setup(records))
    return records


@app.command()
@guard
def bench(
    quick: Annotated[bool, typer.Option("--quick", help="Short smoke run (fewer steps; figures less stable).")] = False,
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the records as JSON to this file.")] = None,
    case: Annotated[list[str] | None, typer.Option("--case", help="Only the cases whose name contains this text (repeatable).")] = None,
    setup: Annotated[bool, typer.Option("--setup", help="Instead: where the time of one `coaxflow run` goes, stage by stage (import, config, model, trim, stability, plan, first step, steps, result), each config in a fresh interpreter.")] = False,
    config: Annotated[list[Path] | None, typer.Option("--config", help="With --setup: the configurations to time (repeatable; default: the examples of each kind).")] = None,
):
    """Benchmark the solvers: µs per step, real-time factor (Ω = 40 rad/s), speed-up of fast."""
    if json_out is not None:
        json_out = output_path(json_out, "--json")
    if config and not setup:
        raise InputError("--config: only with --setup (the solver benchmark has its own cases, --case)")
    if setup:
        records = _bench_setup(config)
        if json_out is not None:
            with atomic_path(json_out) as tmp:
                tmp.write_text(json.dumps(records, indent=2, default=float))
            typer.echo(f"wrote {json_out}")
        return
    from coaxflow.bench import default_cases, format_benchmarks, run_benchmarks

    cases, notes = default_cases(quick=quick)
    if case:
        chosen = [c for c in cases if any(text in c.name for text in case)]
        if not chosen:
            raise InputError(f"--case: no case name contains {' or '.join(map(repr, case))}; the cases are: "
                              + "; ".join(c.name for c in cases))
        cases = chosen
    for note in notes:
        typer.echo(note)
    records = run_benchmarks(cases, quick=quick, log=typer.echo)
    typer.echo("")
    typer.echo(format_benchmarks(records))
    if json_out is not None:
        with atomic_path(json_out) as tmp:
            tmp.write_text(json.dumps(records, indent=2, default=float))
        typer.echo(f"wrote {json_out}")
