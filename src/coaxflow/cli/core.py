"""Core commands: ``run``, ``trim``, ``plot``, ``reproduce``, ``bench``."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from coaxflow._io import atomic_path
from coaxflow._version import __version__
from coaxflow.cli._app import _InputError, _guard, _out, app
from coaxflow.config import load_config


def _version(value: bool):
    if value:
        typer.echo(f"coaxflow {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")] = False,
):
    """coaxflow command line."""


@app.command()
@_guard
def run(
    config: Annotated[Path, typer.Argument(help="TOML configuration file.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Result file (netCDF, .nc).")],
    progress: Annotated[bool, typer.Option("--progress/--no-progress", help="Show a progress bar.")] = True,
):
    """Run one simulation and write the result Dataset as netCDF."""
    from coaxflow.simulation import run as run_sim

    cfg = load_config(config)
    out = _out(out, suffixes=(".nc",))
    ds = run_sim(cfg, progress=progress and sys.stderr.isatty())
    with atomic_path(out) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf")
    typer.echo(f"wrote {out} (t = 0 … {float(ds.t[-1]):g}, {ds.sizes['t']} steps, method {ds.attrs['method']})")


@app.command()
@_guard
def trim(
    config: Annotated[Path, typer.Argument(help="TOML configuration file.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of text.")] = False,
):
    """Print the trimmed pitch angles (and the steady state)."""
    from coaxflow.simulation import trim as trim_sim
    from coaxflow.models import build_model

    cfg = load_config(config)
    tr = trim_sim(cfg)
    model = build_model(cfg)
    system = model.system()
    names = list(model.inputs)
    steady = {}
    stations = getattr(model, "stations", None)
    if stations is not None:
        steady["r"] = list(stations.r)
        steady["psi_deg"] = list(stations.psi_deg)
    for name in ("V_UU", "V_UL", "V_LU", "V_LL", "V_U", "V_L", "V_below"):
        if name in system.outputs:
            val = tr.steady.output(system, name)
            if stations is not None:  # over r (and psi when several azimuths are asked for)
                val = val.reshape(stations.shape)
                val = val[:, 0] if stations.shape[1] == 1 else val
            steady[name] = val.tolist()
    for name, rows in model.state_groups().items():
        if name.startswith("alpha"):
            steady[name] = tr.steady.x[rows].tolist()
    steady["delta_U"] = tr.steady.terminal.tolist()
    if as_json:
        typer.echo(json.dumps({**{n: float(v) for n, v in zip(names, tr.pitch)}, "steady": steady}))
    else:
        for n, v in zip(names, tr.pitch):
            typer.echo(f"{n} = {v:.6f}")


@app.command()
@_guard
def plot(
    result: Annotated[Path, typer.Argument(help="Result file written by `coaxflow run`.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Figure file (.png, .pdf, .svg).")],
):
    """Plot the usual views of a result: states, co-states, velocities, flapping."""
    import xarray as xr

    from coaxflow.plots import overview

    if not result.is_file():
        raise _InputError(f"RESULT: file {str(result)!r} does not exist")
    out = _out(out, suffixes=(".png", ".pdf", ".svg"))
    try:
        ds = xr.load_dataset(result, engine="h5netcdf")
    except Exception as err:  # noqa: BLE001
        raise _InputError(f"RESULT: cannot read {str(result)!r} as a coaxflow netCDF result ({err})") from None
    missing = [v for v in ("delta_U", "alpha_U") if v not in ds] + [a for a in ("coaxflow_version", "kind") if a not in ds.attrs]
    if missing:
        raise _InputError(f"RESULT: {str(result)!r} is not a coaxflow result (missing {', '.join(missing)})")
    fig = overview(ds)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=120)
    typer.echo(f"wrote {out}")


@app.command()
@_guard
def reproduce(
    chapter: Annotated[str, typer.Argument(help="Which figure set: chapter3 or chapter4.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Directory for the figures (created).")],
    progress: Annotated[bool, typer.Option("--progress/--no-progress")] = True,
):
    """Regenerate a chapter's figure set of the dissertation."""
    from coaxflow.studies import STUDIES

    if chapter not in STUDIES:
        raise _InputError(f"CHAPTER: unknown figure set {chapter!r}; choose one of {', '.join(sorted(STUDIES))}")
    if out.exists() and not out.is_dir():
        raise _InputError(f"--out: {str(out)!r} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)
    written = STUDIES[chapter](out, progress=progress and sys.stderr.isatty())
    typer.echo(f"wrote {len(written)} files to {out}")


@app.command()
@_guard
def bench(
    quick: Annotated[bool, typer.Option("--quick", help="Short smoke run (fewer steps; figures less stable).")] = False,
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the records as JSON to this file.")] = None,
):
    """Benchmark the solvers: µs per step, real-time factor (Ω = 40 rad/s), speed-up of fast."""
    from coaxflow.bench import format_benchmarks, run_benchmarks

    if json_out is not None:
        json_out = _out(json_out, "--json")
    records = run_benchmarks(quick=quick, log=typer.echo)
    typer.echo("")
    typer.echo(format_benchmarks(records))
    if json_out is not None:
        with atomic_path(json_out) as tmp:
            tmp.write_text(json.dumps(records, indent=2, default=float))
        typer.echo(f"wrote {json_out}")


