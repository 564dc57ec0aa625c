"""``coaxflow performance``: the hover polar of a rotor configuration (torque-balance trims with the
momentum-consistent flow), with measured points overlaid on the figure."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Annotated

import typer

from coaxflow.cli._app import InputError, app, guard, output_path, parse_config, read_toml

#: The columns of the text table, in order (``theta_L``, ``C_T_L``, ``C_Q_L`` only for two rotors).
COLUMNS = ("C_T", "C_Q", "FM", "theta_U", "theta_L", "C_T_U", "C_T_L", "C_Q_U", "C_Q_L")
#: The dimensional columns printed when the configuration has ``[rotor] radius`` (coaxflow.dimensional).
SI_COLUMNS = ("thrust", "torque", "power", "thrust_U", "thrust_L", "torque_U", "torque_L", "power_U", "power_L")


def _thrusts(first: list[float], extra: list[str]) -> list[float]:
    """``--thrust A B C`` (the values after the first come as extra arguments) or ``--thrust A --thrust B``."""
    values = list(first)
    for item in extra:
        try:
            values.append(float(item))
        except ValueError:
            raise InputError(f"--thrust: {item!r} is not a number (give the total C_T values after --thrust)") from None
    bad = [v for v in values if not (0.0 < v <= 0.1)]
    if bad:
        raise InputError(f"--thrust: each total C_T must be in (0, 0.1] (one disk area), got {bad[0]:g}")
    return values


def read_polar_csv(path: Path) -> tuple[list[float], list[float]]:
    """Measured ``C_T``, ``C_Q`` from a CSV with those columns ('#' lines are comments)."""
    if not path.is_file():
        raise InputError(f"--data: {path}: no such file")
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        rows = list(csv.DictReader(lines))
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise InputError(f"--data: cannot read {path} as CSV ({err})") from None
    if not rows or not {"C_T", "C_Q"} <= set(rows[0]):
        raise InputError(f"--data: {path} needs the columns C_T and C_Q (got {', '.join(rows[0]) if rows else 'no rows'})")
    try:
        ct = [float(r["C_T"]) for r in rows]
        cq = [float(r["C_Q"]) for r in rows]
    except (TypeError, ValueError):
        raise InputError(f"--data: {path}: C_T and C_Q must be numbers in every row") from None
    return ct, cq


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})  # "-5" reaches the range check
@guard
def performance(
    ctx: typer.Context,
    config: Annotated[Path, typer.Argument(help="TOML configuration file (its trim table is replaced).")],
    thrust: Annotated[list[float], typer.Option("--thrust", help="Total C_T of the rotors (one disk area), e.g. --thrust 0.001 0.002 0.004.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list of the records instead of a table.")] = False,
    plot: Annotated[Path | None, typer.Option("--plot", help="Draw C_T against C_Q and FM against C_T into this figure (.png, .pdf, .svg).")] = None,
    data: Annotated[Path | None, typer.Option("--data", help="Measured points to overlay on --plot: a CSV with columns C_T and C_Q.")] = None,
):
    """The hover polar: at each total C_T a torque-balance trim (the collective for one rotor) with
    the momentum-consistent flow parameter (freestream = "momentum", whatever the file says).

    Prints per point C_T, C_Q, FM, theta_U, theta_L (two rotors), C_T_U, C_T_L, C_Q_U, C_Q_L;
    C_T and C_Q are per ONE disk area (Harrington's convention: the rotors' sums over πR²), C_P = C_Q,
    FM = C_T^1.5/(√2 C_Q), pitch in rad (at r/R = 0.75 with twist).
    """
    from coaxflow.performance import polar

    thrusts = _thrusts(thrust, list(ctx.args))
    if data is not None and plot is None:
        raise InputError("--data: the measured points are drawn on the figure; give --plot too")
    measured = read_polar_csv(data) if data is not None else None
    if plot is not None:
        plot = output_path(plot, "--plot", suffixes=(".png", ".pdf", ".svg"))
    data_ = read_toml(config)
    if not isinstance(data_.get("model"), dict):
        raise InputError(f"CONFIG: {config} has no [model] table")
    # the polar sets the trim and the flow: validate the file with them (its own [trim] may not fit)
    data_["trim"] = {"mode": "torque-balance", "C_T": thrusts[0]}
    data_["model"] = {**data_["model"], "freestream": "momentum"}
    cfg = parse_config(data_, time_steps=False)  # trims only: no time step
    records = polar(cfg, thrusts)
    from coaxflow.dimensional import RotorScale, dimensional_record

    scale = RotorScale.from_config(cfg.rotor)
    roles = ("U", "L")[: cfg.model.rotors]
    if scale is not None:  # [rotor] radius, speed, density: the same points in N, N·m and W
        records = [{**rec, **dimensional_record(rec, scale, roles)} for rec in records]
    if as_json:
        typer.echo(json.dumps([{k: (None if v != v else v) for k, v in rec.items()} for rec in records]))
    else:
        cols = [c for c in COLUMNS if c in records[0]]
        typer.echo(f"{cfg.model.kind}, {cfg.model.rotors} rotor(s): torque-balance trim, momentum flow; "
                   "C_T, C_Q per one disk area (C_P = C_Q), pitch in rad")
        typer.echo("".join(f"{c:>12}" for c in cols))
        for rec in records:
            typer.echo("".join(f"{rec[c]:>12.5g}" if not math.isnan(rec[c]) else f"{'nan':>12}" for c in cols))
        if scale is not None:
            si = [c for c in SI_COLUMNS if c in records[0]]
            typer.echo(f"dimensional, R = {scale.radius:g} m, ΩR = {scale.tip_speed:g} m/s (Ω = {scale.omega:.5g} rad/s), "
                       f"ρ = {scale.density:g} kg/m³: thrust in N, torque in N·m, power in W")
            typer.echo("".join(f"{c:>12}" for c in si))
            for rec in records:
                typer.echo("".join(f"{rec[c]:>12.5g}" if not math.isnan(rec[c]) else f"{'nan':>12}" for c in si))
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        from coaxflow import plots

        label = f"{cfg.model.kind}, {cfg.model.rotors} rotor(s)"
        curves = {label: ([r["C_T"] for r in records], [r["C_Q"] for r in records])}
        fig = plots.polar_figure(curves, {f"measured ({data.name})": measured} if measured else None,
                                 title="hover polar (torque balance, momentum flow)")
        path = plots.save(fig, plot)
        typer.echo(f"wrote {path}", err=as_json)
