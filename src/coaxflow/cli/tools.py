"""Helper commands: ``init`` (a commented configuration template), ``schema`` (the JSON schema of a
configuration) and ``export`` (a result as a tidy CSV or parquet table)."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Annotated

import typer

from coaxflow._io import check_free_space, write_bytes_atomic
from coaxflow.cli._app import InputError, guard, output_path, app

#: Example values of the optional keys that have no default (shown commented out).
_EXAMPLES = {"lock_number": 5.0, "p_squared": 1.08, "freestream": 0.1, "theta_U": 0.2, "theta_L": 0.3, "ramp_time": 2.0,
             "amplitude": [0.01, 0.01], "frequency": 1.0, "total_lift": 1.0, "C_T": 0.01}
#: Most rows ``export`` writes (use --var to export fewer variables).
MAX_EXPORT_ROWS = 20_000_000


def _toml(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return str(v)


def _line(key: str, value, description: str | None, *, commented: bool = False) -> str:
    text = f"{'# ' if commented else ''}{key} = {_toml(value)}"
    return f"{text:<34}# {description}" if description else text


def _fields(table_cls, skip=()):
    for name, info in table_cls.model_fields.items():
        if name in skip:
            continue
        yield (info.alias or name), info


#: ``coaxflow init finite-blade --case 5.3``: the dissertation's §5.3 coaxial rotor (examples/finite_blade.toml).
CASES = {
    "5.3": {"kind": "finite-blade",
            "model": {"blades": 3, "harmonics": 3, "states": 2, "sigma": 0.1, "lift_slope": 5.73, "freestream": 0.1,
                      "climb": 0.1, "spacing": 0.5, "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
            "trim": "pitch", "pitch": (0.1605, 0.1605), "terminal": "zero", "revolutions": 5,
            "output": {"r": [0.8], "psi_deg": [0.0, 40.0, 80.0]},
            "note": "§5.3: Q = 3, M = 3, eta = 0.1, C_T = 0.001, theta = 6 C_T/(sigma a) + 1.5 eta = 0.1605"},
}
#: Model keys a trim mode needs in the template (the wind turbines: wind through the disks, §6.1).
_MODE_MODEL = {"wind-turbine": {"climb": 1.0 / 6.0}}


def template(kind: str, trim: str = "load-sharing", case: str | None = None) -> str:
    """A commented TOML configuration for ``kind`` that runs as it is (every key at its default),
    with the ``[trim]`` table of mode ``trim``, or the dissertation's case ``case`` (:data:`CASES`)."""
    from coaxflow.config import InputConfig, OutputConfig, RotorConfig, SolverConfig, TrimConfig
    from coaxflow.models import MODELS

    spec = CASES[case] if case is not None else {}
    trim = spec.get("trim", trim)
    model_values = {**_MODE_MODEL.get(trim, {}), **spec.get("model", {})}
    cls = MODELS[kind]
    table = cls.config_table
    doc = (table.__doc__ or kind).strip().splitlines()[0].replace("``", "")
    doc = doc.split(":", 1)[1].strip() if doc.startswith("kind =") and ":" in doc else doc
    out = [f"# coaxflow configuration, kind = \"{kind}\": {doc}",
           f"# Written by `coaxflow init {kind}`; every key is shown at its default, optional ones commented out.",
           "# Run:  coaxflow run THIS.toml --out result.nc     (keys: `coaxflow schema`)"]
    if spec:
        out.append(f"# Case {case}: {spec['note']}")
    out += ["", "[model]", _line("kind", kind, None)]
    flap = ("flapping", "lock_number", "p_squared")
    for key, info in _fields(table, skip=("kind", *flap)):
        if key in model_values:
            out.append(_line(key, model_values[key], info.description))
        elif info.default is None:
            out.append(_line(key, _EXAMPLES.get(key, 0.0), info.description, commented=True))
        else:
            out.append(_line(key, info.default, info.description))
    for key, info in _fields(table, skip=tuple(k for k in table.model_fields if k not in flap)):
        if key in model_values:
            out.append(_line(key, model_values[key], info.description))
        elif key == "flapping":
            out.append(_line(key, False, info.description + " With true, give lock_number and p_squared:"))
        else:
            out.append(_line(key, _EXAMPLES[key], info.description, commented=True))

    sample = table.model_validate({"kind": kind})
    out += ["", "[trim]"]
    tdesc = {k: i.description for k, i in TrimConfig.model_fields.items()}
    need = table.load_sharing_key
    modes = " | ".join(repr(m) for m in table.trim_modes).replace("'", '"')
    out.append(_line("mode", trim, modes))
    pitch_doc = "pitch " + ("(rad)" if cls.pitch_units == "rad" else "(model units)")
    pitch = spec.get("pitch", (_EXAMPLES["theta_U"], _EXAMPLES["theta_L"]))
    if trim == "load-sharing":
        out.append(_line(need, _EXAMPLES[need], tdesc[need]))
        out.append(f"# or mode = \"pitch\" with the pitch of each rotor (and no {need}):")
    elif trim == "torque-balance":
        out.append(_line("C_T", _EXAMPLES["C_T"], tdesc["C_T"]))
    elif trim == "wind-turbine":
        out.append("# theta_F = theta_T from eqs. 6.1-6.3 (both turbines at the optimum induced flow); no other key")
    if trim in ("load-sharing", "pitch"):
        out.append(_line("theta_U", pitch[0], pitch_doc, commented=trim != "pitch"))
        if table.rotors == 2:
            out.append(_line("theta_L", pitch[1], None, commented=trim != "pitch"))

    out += ["", "[input]"]
    idesc = {k: i.description for k, i in InputConfig.model_fields.items()}
    out.append(_line("shape", "step", '"step" | "ramp" (ramp_time) | "sinusoid" (amplitude, frequency, phase_deg)'))
    out.append(_line("ramp_time", _EXAMPLES["ramp_time"], idesc["ramp_time"], commented=True))

    sdesc = {k: i.description for k, i in SolverConfig.model_fields.items()}
    dt, t_end = 0.05, 10.0
    period = sample.period
    if period is not None:  # fast: dt must divide the period of the coefficients
        steps = math.ceil(period / 0.05 - 1e-9)
        dt = period / steps
        t_end = dt * steps * max(1, round(10.0 / period))
        if spec.get("revolutions"):  # a revolution 2π is Q blade periods
            t_end = 2.0 * math.pi * spec["revolutions"]
    out += ["", "[solver]",
            _line("method", "fast", "| ".join(f'"{m}" ' for m in ("fast", "march", "convolution")).strip() + (' | "closed-form"' if sample.closed_form else "")),
            _line("dt", dt, sdesc["dt"] + (" It divides the blade period here." if period else "")),
            _line("t_end", t_end, sdesc["t_end"]),
            _line("terminal", spec.get("terminal", "steady"), 'co-state terminal condition: "zero" | "steady"')]
    odesc = {k: i.description for k, i in OutputConfig.model_fields.items()}
    out += ["", "[output]"]
    if cls.disk_field:
        stations = spec.get("output", {})
        out.append(_line("r", stations.get("r", list(OutputConfig.model_fields["r"].default)), "radial stations r/R of the velocities, in [0, 1]"))
        out.append(_line("psi_deg", stations.get("psi_deg", list(OutputConfig.model_fields["psi_deg"].default)), "azimuths of the stations (deg)"))
    out.append(_line("profile_times", [1.0], odesc["profile_times"], commented=True))
    if cls.disk_field:  # the multi-state kinds: optional dimensions (coaxflow.dimensional)
        rdesc = {k: i.description for k, i in RotorConfig.model_fields.items()}
        out += ["", "# [rotor]                         # optional: results also in s, m/s, N, N·m, W (docs/results.md)",
                _line("radius", 5.0, rdesc["radius"], commented=True),
                _line("tip_speed", 200.0, rdesc["tip_speed"], commented=True),
                _line("density", 1.225, rdesc["density"], commented=True)]  # fmt: skip
    return "\n".join(out) + "\n"


@app.command()
@guard
def init(
    kind: Annotated[str, typer.Argument(help="Model kind: poc-single, poc-coaxial, infinite-blade or finite-blade.")],
    trim: Annotated[str, typer.Option("--trim", help="Trim mode of the [trim] table: load-sharing, pitch, wind-turbine or torque-balance (as the kind allows).")] = "load-sharing",
    case: Annotated[str | None, typer.Option("--case", help="A case of the dissertation: 5.3 (finite-blade, with flapping: the README's main job).")] = None,
):
    """Print a commented configuration template for a model kind (it runs as it is).

    Save it and run it:  coaxflow init infinite-blade > my.toml && coaxflow run my.toml --out r.nc
    """
    from coaxflow.models import MODELS

    if kind not in MODELS:
        raise InputError(f"KIND: unknown model kind {kind!r}; choose one of {', '.join(MODELS)}")
    modes = MODELS[kind].config_table.trim_modes
    if trim not in modes:
        raise InputError(f"--trim: kind = '{kind}' takes {', '.join(modes)}, not {trim!r}")
    if case is not None:
        if case not in CASES:
            raise InputError(f"--case: unknown case {case!r}; choose one of {', '.join(CASES)}")
        if CASES[case]["kind"] != kind:
            raise InputError(f"--case: case {case} is of kind '{CASES[case]['kind']}', not '{kind}'")
        if trim != "load-sharing":
            raise InputError(f"--trim: case {case} sets its own trim ({CASES[case]['trim']}); give one of them")
    typer.echo(template(kind, trim, case), nl=False)


@app.command()
@guard
def schema():
    """Print the JSON schema of a configuration (every table, key, type, range and default)."""
    from coaxflow.config import Config

    typer.echo(json.dumps(Config.model_json_schema(by_alias=True), indent=2, ensure_ascii=False))


@app.command()
@guard
def export(
    result: Annotated[Path, typer.Argument(help="Result file written by `coaxflow run` (.nc).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Table file (.csv or .parquet).")],
    format: Annotated[str | None, typer.Option("--format", "-f", help="csv or parquet (default: from --out).")] = None,
    var: Annotated[list[str] | None, typer.Option("--var", "-v", help="Export only this variable (repeat for several).")] = None,
):
    """Write a result as a tidy table: one row per value, with columns variable, t, state, r, psi, …, value, units.

    Parquet files also carry the result's attributes (config, units, long names) as JSON in their
    metadata under the key "coaxflow".
    """
    from coaxflow.cli.core import load_result

    fmt = format or out.suffix.lower().lstrip(".")
    if fmt not in ("csv", "parquet"):
        raise InputError(f"--format: choose csv or parquet, got {format or out.suffix or 'no suffix on --out'!r}")
    out = output_path(out, suffixes=(f".{fmt}",))
    try:
        import pandas  # noqa: F401

        if fmt == "parquet":
            import pyarrow  # noqa: F401
    except ImportError:
        raise InputError(f"--format: writing {fmt} needs pandas{' and pyarrow' if fmt == 'parquet' else ''} (pip install 'coaxflow[data]')") from None
    ds = load_result(result)
    from coaxflow.solution import table_rows, to_table

    try:
        rows = table_rows(ds, var)
    except KeyError as err:
        raise InputError(f"--var: {err.args[0]}") from None
    if rows > MAX_EXPORT_ROWS:
        raise InputError(f"--var: the table would have {rows:,} rows (at most {MAX_EXPORT_ROWS:,}); export fewer variables with --var")
    try:
        check_free_space(out, rows * 40.0, "--out")
    except ValueError as err:
        raise InputError(str(err)) from None
    df = to_table(ds, var)
    data = _parquet_bytes(df, ds) if fmt == "parquet" else df.to_csv(index=False).encode()
    write_bytes_atomic(out, data)
    typer.echo(f"wrote {out} ({len(df):,} rows × {df.shape[1]} columns: {', '.join(df.columns)})")


def _json_attr(v):
    import numpy as np

    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _parquet_bytes(df, ds) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = {"attrs": {k: _json_attr(v) for k, v in ds.attrs.items()},
            "variables": {n: {k: _json_attr(v) for k, v in ds[n].attrs.items()} for n in ds.variables}}
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), b"coaxflow": json.dumps(meta, ensure_ascii=False).encode()})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()
