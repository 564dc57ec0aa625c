"""``coaxflow surrogate train | evaluate | models``: surrogates of the lower-disk velocity (Chapter 7)."""

from __future__ import annotations

import inspect
import json
import math
from pathlib import Path
from typing import Annotated, Optional

import typer

from coaxflow.cli._app import InputError, guard, output_path, app

surrogate_app = typer.Typer(help="Surrogate models of the lower-disk velocity V_L(r, d, sigma, gamma) (Chapter 7).",
                            no_args_is_help=True)
app.add_typer(surrogate_app, name="surrogate")


def _clean(v):
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    return v


def _params(pairs: list[str] | None) -> dict:
    out = {}
    for item in pairs or []:
        key, sep, value = item.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or not key:
            raise InputError(f"--param: expected NAME=VALUE, got {item!r}")
        if key in out:
            raise InputError(f"--param: {key} given twice")
        out[key] = value.strip()
    return out


@surrogate_app.command("train")
@guard
def train(
    data: Annotated[Path, typer.Argument(help="Dataset (parquet; .csv also read) with r, spacing, sigma, lock_number, V_L.")],
    model: Annotated[str, typer.Option("--model", "-m", help="Model name (see `coaxflow surrogate models`).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Where to write the trained model.")],
    split: Annotated[str, typer.Option("--split", help="random:F (hold out a fraction F) or intermediate:DR (train on r multiples of DR).")] = "random:0.2",
    seed: Annotated[int, typer.Option("--seed", help="Seed of the random split and the model (integer >= 0).")] = 0,
    max_depth: Annotated[Optional[int], typer.Option("--max-depth", help="xgboost: maximum tree depth (MD).")] = None,
    learning_rate: Annotated[Optional[float], typer.Option("--learning-rate", help="xgboost: learning rate (LR).")] = None,
    trees: Annotated[Optional[int], typer.Option("--trees", help="xgboost: number of trees (NT).")] = None,
    param: Annotated[Optional[list[str]], typer.Option("--param", "-p", help="Any hyperparameter as NAME=VALUE (repeatable).")] = None,
    features: Annotated[Optional[str], typer.Option("--features", help="Comma-separated feature columns (default r,spacing,sigma,lock_number).")] = None,
    high: Annotated[Optional[Path], typer.Option("--high", help="multi-fidelity: the high-fidelity dataset (e.g. `coaxflow dataset chapter7 --harmonics 12 --fraction 0.1`); DATA is then the low-fidelity one, and --split applies to HIGH.")] = None,
):
    """Train a model on one split of a dataset; print its test metrics as one line of JSON."""
    from coaxflow import surrogate as sg

    hyper = _params(param)
    for flag, key, value in (("--max-depth", "max_depth", max_depth), ("--learning-rate", "learning_rate", learning_rate),
                             ("--trees", "trees", trees)):
        if value is None:
            continue
        if key in hyper:
            raise InputError(f"{flag}: also given as --param {key}")
        hyper[key] = value
    feats = None if features is None else [f.strip() for f in features.split(",") if f.strip()]
    try:
        sp = sg.parse_split(split)
        cls = sg.model_class(model)
        for key in hyper:  # name the CLI flag when a flag does not apply to the model
            if key not in cls.PARAMS:
                flag = {"max_depth": "--max-depth", "learning_rate": "--learning-rate", "trees": "--trees"}.get(key, f"--param {key}")
                raise InputError(f"{flag}: model {model!r} has no hyperparameter {key} "
                                  f"(it has {', '.join(cls.PARAMS)})")
        needs_low = "low" in inspect.signature(cls.fit).parameters
        if high is None and needs_low:
            raise InputError(f"--high: model {model!r} needs the high-fidelity dataset as well (DATA is the low-fidelity one)")
        if high is not None and not needs_low:
            raise InputError(f"--high: model {model!r} trains on one dataset (only multi-fidelity takes --high)")
        out = output_path(out)
        for given in (data, high):
            if given is not None and out.exists() and given.exists() and out.resolve() == given.resolve():
                raise InputError("--out: must not be a dataset itself")
        low = None
        if high is not None:
            low, frame = sg.read_table(data), sg.read_table(high)
        else:
            frame = sg.read_table(data)
        est, scores = sg.train(frame, model, sp, seed=seed, features=feats, low=low, **hyper)
        sg.save(est, out)
    except sg.SurrogateError as err:
        raise InputError(str(err)) from None
    typer.echo(json.dumps(_clean({"model": model, "split": str(sp), "seed": seed, **scores, "out": str(out)})))


@surrogate_app.command("evaluate")
@guard
def evaluate(
    model_file: Annotated[Path, typer.Argument(metavar="MODEL", help="A model written by `coaxflow surrogate train`.")],
    data: Annotated[Path, typer.Argument(help="Dataset with the model's feature columns and V_L.")],
    held_out: Annotated[bool, typer.Option("--held-out", help="Only the rows the model's training split held out.")] = False,
):
    """Measure a trained model on a dataset; print the metrics as one line of JSON."""
    from coaxflow import surrogate as sg

    try:
        est = sg.load(model_file, features=None)
        frame = sg.read_table(data)
        scores = sg.evaluate(est, frame, held_out=held_out)
    except sg.SurrogateError as err:
        raise InputError(str(err)) from None
    info = {"model": est.name, "split": est.info.get("split") if held_out else "all", "seed": est.seed}
    typer.echo(json.dumps(_clean({**info, **scores})))


@surrogate_app.command("models")
@guard
def models():
    """List the models: one per line, its name then its one-line description."""
    from coaxflow.surrogate.registry import MODELS

    width = max(len(n) for n in MODELS)
    for name, info in MODELS.items():
        typer.echo(f"{name:<{width}}  {info.description}")
