"""``coaxflow sweep`` (many runs of one configuration, on local processes or a Dask cluster) and
``coaxflow dataset`` (tables of sampled runs built on it)."""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Annotated

import typer

from coaxflow._io import atomic_path
from coaxflow.cli._app import InputError, guard, output_path, app
from coaxflow._errors import ConfigError
from coaxflow.paths import remove_directory

#: Failed cases listed by name in the summary; the rest are counted.
_LISTED = 10


def parts_dir(out: Path) -> Path:
    """The checkpoint directory of a sweep writing ``out``: ``RESULT.nc.parts`` beside it."""
    return out.with_name(out.name + ".parts")


def _option(err: ConfigError) -> InputError:
    """Name the command-line option behind an engine error (``scheduler:`` → ``--scheduler:``)."""
    msg = str(err)
    for field, option in (("scheduler: ", "--scheduler: "), ("workers: ", "--workers: "), ("checkpoint: ", "--resume: ")):
        if msg.startswith(field):
            return InputError(option + msg.removeprefix(field))
    return InputError(msg)


def _interrupted(err: KeyboardInterrupt, parts: Path) -> typer.Exit:
    """One line and the exit status of the signal (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP; README)."""
    signum = getattr(err, "signum", int(signal.SIGINT))
    typer.echo(f"coaxflow: interrupted by {signal.Signals(signum).name}; finished cases are kept in {parts}; "
               "run again with --resume to finish", err=True)
    return typer.Exit(128 + signum)


def cap_workers(workers: int | None) -> int | None:
    """``--workers`` at most the cores this process may use (saying so on stderr when it caps)."""
    if workers is None:
        return None
    if workers < 1:
        raise InputError(f"--workers: must be at least 1 (got {workers})")
    from coaxflow.sweep.backends import default_workers

    cores = default_workers()
    if workers > cores:
        typer.echo(f"coaxflow: note: --workers {workers} is more than the {cores} cores here; using {cores}", err=True)
        return cores
    return workers


@app.command()
@guard
def sweep(
    sweep_file: Annotated[Path, typer.Argument(metavar="SWEEP.toml", help="Run configuration plus a \\[sweep] table of dotted keys and lists.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Result file (netCDF, .nc); finished cases are kept in RESULT.nc.parts/ until it is written.")],
    workers: Annotated[int | None, typer.Option("--workers", "-w", help="Local worker processes (default: the cores; 1 runs in this process).")] = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="Run on a Dask distributed cluster, e.g. tcp://host:8786.")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Finish an interrupted sweep from RESULT.nc.parts/.")] = False,
):
    """Run every case of a parameter sweep and write one stacked Dataset.

    The cases are the product of the \\[sweep] lists.  Exit status 1, naming the failed cases, if any case failed; the result then records each case's status and message.
    """
    from coaxflow.sweep import load_sweep, plan_sweep
    from coaxflow.sweep import sweep as run_sweep

    base, axes = load_sweep(sweep_file)
    plan = plan_sweep(base, axes)
    out = output_path(out, suffixes=(".nc",))
    if workers is not None and scheduler is not None:
        raise InputError("--workers: not used with --scheduler (the cluster's workers run the cases)")
    workers = cap_workers(workers)
    parts = parts_dir(out)
    try:
        ds = run_sweep(plan, workers=workers, scheduler=scheduler, checkpoint=parts, resume=resume, progress=True)
    except ConfigError as err:  # CheckpointError included
        raise _option(err) from None
    except KeyboardInterrupt as err:
        raise _interrupted(err, parts) from None
    with atomic_path(out) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf")
    n_failed = int(ds.attrs["n_failed"])
    if not n_failed:
        remove_directory(parts)
        typer.echo(f"wrote {out} ({len(plan)} cases, all ok)")
        return
    status = ds.status.values.reshape(-1)
    message = ds.message.values.reshape(-1)
    failed = [k for k in range(len(plan)) if status[k] != "ok"]
    typer.echo(f"coaxflow: {n_failed} of {len(plan)} cases failed:", err=True)
    for k in failed[:_LISTED]:
        typer.echo(f"  {plan.label(k)}: {message[k]}", err=True)
    if n_failed > _LISTED:
        typer.echo(f"  ... and {n_failed - _LISTED} more (see the status and message variables)", err=True)
    typer.echo(
        f"wrote {out} ({len(plan)} cases, {len(plan) - n_failed} ok, {n_failed} failed); "
        f"{parts} keeps the finished cases: --resume runs only the failed ones again",
        err=True,
    )
    raise typer.Exit(1)


def _fidelity(recipe, harmonics: int | None, fraction: float | None, seed: int | None):
    """``--harmonics``, ``--fraction``, ``--seed`` as a :class:`~coaxflow.dataset.Fidelity` (checked)."""
    from coaxflow.dataset import Fidelity

    if harmonics is not None and not 0 <= harmonics <= 40:
        raise InputError(f"--harmonics: must be a whole number in [0, 40] (the model's range), got {harmonics}")
    if fraction is not None and not (0.0 < fraction <= 1.0):  # False for NaN
        raise InputError(f"--fraction: must be in (0, 1], got {fraction:g}")
    if seed is not None and fraction is None:
        raise InputError("--seed: only used with --fraction (it seeds the draw of the cases)")
    if seed is not None and seed < 0:
        raise InputError(f"--seed: must be a whole number >= 0, got {seed}")
    M = int(recipe.base["model"].get("harmonics", 3)) if harmonics is None else harmonics
    return Fidelity(harmonics=M, fraction=1.0 if fraction is None else float(fraction), seed=0 if seed is None else seed)


@app.command()
@guard
def dataset(
    name: Annotated[str, typer.Argument(help="Which dataset: chapter7.")],
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Table file (.parquet); finished cases are kept in DATA.parquet.parts/ until it is written.")] = None,
    print_config: Annotated[bool, typer.Option("--print-config", help="Print the base run configuration (TOML) of every row's run and exit.")] = False,
    quick: Annotated[bool, typer.Option("--quick", help="A 4-case, 2-revolution version, to try the pipeline.")] = False,
    workers: Annotated[int | None, typer.Option("--workers", "-w", help="Local worker processes (default: the cores; 1 runs in this process).")] = None,
    scheduler: Annotated[str | None, typer.Option("--scheduler", help="Run on a Dask distributed cluster, e.g. tcp://host:8786.")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Finish an interrupted build from DATA.parquet.parts/.")] = False,
    harmonics: Annotated[int | None, typer.Option("--harmonics", help="Highest inflow harmonic M of every case, in [0, 40] (default: the recipe's, 3).")] = None,
    fraction: Annotated[float | None, typer.Option("--fraction", help="Build only a random fraction F in (0, 1] of the grid's cases (drawn with --seed).")] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="Seed of --fraction's draw (integer >= 0; default 0).")] = None,
):
    """Build a dataset of sampled runs (one row per case and radial station) on the sweep engine."""
    from coaxflow.dataset import RECIPES, at_fidelity, build, config_toml, provenance, recipe_plan, write_parquet

    if name not in RECIPES:
        raise InputError(f"NAME: unknown dataset {name!r}; choose one of {', '.join(sorted(RECIPES))}")
    recipe = RECIPES[name](quick=quick)
    if harmonics is not None or fraction is not None or seed is not None:
        recipe = at_fidelity(recipe, _fidelity(recipe, harmonics, fraction, seed))
    if print_config:
        typer.echo(config_toml(recipe.base), nl=False)
        return
    if out is None:
        raise InputError("--out: give the table file to write (DATA.parquet), or --print-config")
    try:
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError:
        raise InputError("--out: writing parquet needs pandas and pyarrow (pip install 'coaxflow[data]')") from None
    out = output_path(out, suffixes=(".parquet",))
    if workers is not None and scheduler is not None:
        raise InputError("--workers: not used with --scheduler (the cluster's workers run the cases)")
    workers = cap_workers(workers)
    plan = recipe_plan(recipe)  # every case valid before any work
    parts = parts_dir(out)
    try:
        rows, result = build(recipe, workers=workers, scheduler=scheduler, checkpoint=parts, resume=resume, progress=True)
    except ConfigError as err:  # CheckpointError included
        raise _option(err) from None
    except KeyboardInterrupt as err:
        raise _interrupted(err, parts) from None
    n_failed = int(result.attrs["n_failed"])
    if n_failed:
        status = result.status.values.reshape(-1)
        message = result.message.values.reshape(-1)
        failed = [k for k in range(status.size) if status[k] != "ok"]
        typer.echo(f"coaxflow: {n_failed} of {status.size} cases failed; {out} not written:", err=True)
        for k in failed[:_LISTED]:
            typer.echo(f"  {plan.label(k)}: {message[k]}", err=True)
        if n_failed > _LISTED:
            typer.echo(f"  ... and {n_failed - _LISTED} more", err=True)
        typer.echo(f"{parts} keeps the finished cases: --resume runs only the failed ones again", err=True)
        raise typer.Exit(1)
    write_parquet(rows, out, provenance(recipe, result))
    remove_directory(parts)
    typer.echo(f"wrote {out} ({len(rows)} rows from {int(result.attrs['n_cases'])} runs)")
