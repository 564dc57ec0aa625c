"""Validated run configuration (TOML): tables ``[model]``, ``[trim]``, ``[solver]``, ``[output]``.

``load_config(path)`` parses and validates a file; invalid input raises :class:`ConfigError`
whose message is one line naming the offending field and what is allowed.  A file must be UTF-8
TOML; integers must fit TOML's 64-bit range.  ``Config.replace(model={...})`` returns a new,
validated configuration with some keys changed.
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import warnings

from pydantic import Field, PrivateAttr, ValidationError, ValidationInfo, field_validator, model_validator

from coaxflow._schema import ConfigError, Real, Strict as _Strict
from coaxflow.models import MODELS, on_register

__all__ = ["Config", "ConfigError", "as_config", "load_config", "parse_config", "read_toml", "MAX_STATIONS", "check_delay",
           "StepAdjustedWarning", "nearest_divisor_step"]


class StepAdjustedWarning(UserWarning):
    """The configuration's step or final time was moved onto the solver's grid (one line; the
    result's attributes ``dt_requested``, ``t_end_requested`` and ``step_rule``
    say the same)."""


def nearest_divisor_step(dt: float, period: float) -> float:
    """The step nearest to ``dt`` that divides ``period`` a whole number of times: ``T/P`` with
    ``P = max(1, round(T/dt))`` (the rule for periodic coefficients, e.g. ``T = 2π/Q``)."""
    return period / max(1, round(period / dt))


ModelConfig = Annotated[Union[tuple(cls.config_table for cls in MODELS.values())], Field(discriminator="kind")]
KINDS = tuple(MODELS)

#: Longest co-state window, in steps, that a run may hold (memory and cost grow with it).
MAX_WINDOW_STEPS = 100_000
#: Most entries in each of ``[output] r``, ``psi_deg`` and ``profile_times``.
MAX_STATIONS = 1000
#: Most output stations ``len(r) × len(psi_deg)`` of a run (each adds rows to every output map
#: before any step is taken: 1000 × 1000 stations passed 3 GiB while the system was built).
MAX_GRID_STATIONS = 40_000
#: TOML integers are 64-bit (TOML 1.0: "If an integer cannot be represented losslessly, an error
#: must be thrown"); Python's tomllib reads any length, so the range is checked here.
_INT64 = (-(2**63), 2**63 - 1)
#: Largest configuration file read (a TOML configuration is a few hundred bytes).
MAX_TOML_BYTES = 16 * 2**20


class TrimConfig(_Strict):
    """``[trim]``: ``mode = "load-sharing"`` (equal steady lift, App. D), ``"pitch"`` (given),
    ``"wind-turbine"`` (both turbines at the optimum induced flow, eqs. 6.1-6.3) or
    ``"torque-balance"`` (the rotors' thrusts add to ``C_T`` and their torques are equal: no yaw
    moment; one rotor: the collective for ``C_T``; coaxflow.performance)."""

    mode: Literal["load-sharing", "pitch", "wind-turbine", "torque-balance"] = "load-sharing"
    total_lift: Real | None = Field(None, gt=0, le=1e3, description="Total lift F_total (proof of concept), in (0, 1e3].")
    C_T: Real | None = Field(None, gt=0, le=0.1, description="Thrust coefficient (multi-state models, one disk area), in (0, 0.1]: of each rotor with mode = 'load-sharing', the rotors' total with mode = 'torque-balance'.")
    theta_U: Real | None = Field(None, ge=-100, le=100, description="Upper-rotor pitch θ_U (at r/R = 0.75 with twist).")
    theta_L: Real | None = Field(None, ge=-100, le=100, description="Lower-rotor pitch θ_L (at r/R = 0.75 with twist).")
    theta_1c_U: Real = Field(0.0, ge=-1, le=1, description="Upper-rotor cyclic pitch θ_1c (rad, multiplies cos ψ' in the rotor's own azimuth), in [-1, 1]; finite blades.")
    theta_1s_U: Real = Field(0.0, ge=-1, le=1, description="Upper-rotor cyclic pitch θ_1s (rad, multiplies sin ψ'), in [-1, 1]; finite blades.")
    theta_1c_L: Real = Field(0.0, ge=-1, le=1, description="Lower-rotor cyclic pitch θ_1c (rad), in [-1, 1]; finite blades.")
    theta_1s_L: Real = Field(0.0, ge=-1, le=1, description="Lower-rotor cyclic pitch θ_1s (rad), in [-1, 1]; finite blades.")
    cyclic: Literal["given", "zero-flapping"] = Field("given", description='Cyclic pitch: "given" (the theta_1c/theta_1s keys) or "zero-flapping" (trimmed so that each rotor\'s first-harmonic flapping vanishes; load-sharing trim, finite blades with flapping).')

    @model_validator(mode="after")
    def _mode_keys(self):
        if self.mode == "torque-balance":
            if self.total_lift is not None:
                raise ValueError("total_lift: mode = 'torque-balance' takes C_T (the rotors' total), not total_lift")
            if self.C_T is None:
                raise ValueError("C_T: mode = 'torque-balance' needs C_T, the rotors' total thrust coefficient")
        elif self.mode != "load-sharing":
            for key in ("total_lift", "C_T"):
                if getattr(self, key) is not None:
                    raise ValueError(f"{key}: {key} is only used with mode = 'load-sharing' or 'torque-balance'")
        if self.mode == "pitch":
            if self.theta_U is None:
                raise ValueError("theta_U: mode = 'pitch' needs theta_U (and theta_L for two rotors)")
        else:
            if self.theta_U is not None or self.theta_L is not None:
                raise ValueError("theta_U: theta_U/theta_L are only used with mode = 'pitch'")
        return self


class InputConfig(_Strict):
    """``[input]``: the time history of the pitch about the trimmed values (zero before t = 0).

    ``shape = "step"`` (default): the trimmed pitch from t = 0 on (eq. 3.8's step input);
    ``"ramp"``: a linear ramp to it over ``ramp_time``; ``"sinusoid"``: the trimmed pitch plus
    ``amplitude·sin(frequency·t + phase)``, one amplitude per rotor.
    """

    shape: Literal["step", "ramp", "sinusoid"] = "step"
    ramp_time: Real | None = Field(None, gt=0, le=1e4, description="Ramp duration (Ωt), in (0, 1e4].")
    amplitude: tuple[Real, ...] | None = Field(None, description="Sinusoid amplitude per rotor (pitch units).")
    frequency: Real | None = Field(None, gt=0, le=100, description="Sinusoid frequency (per unit Ωt), in (0, 100].")
    phase_deg: Real = Field(0.0, ge=-360, le=360, description="Sinusoid phase (deg), in [-360, 360].")

    @model_validator(mode="after")
    def _keys(self):
        need = {"step": (), "ramp": ("ramp_time",), "sinusoid": ("amplitude", "frequency")}[self.shape]
        for key in need:
            if getattr(self, key) is None:
                raise ValueError(f"{key}: shape = '{self.shape}' needs {key}")
        for key in ("ramp_time", "amplitude", "frequency"):
            if key not in need and getattr(self, key) is not None:
                raise ValueError(f"{key}: {key} is not used with shape = '{self.shape}'")
        if self.amplitude is not None and any(not math.isfinite(a) or abs(a) > 100 for a in self.amplitude):
            raise ValueError("amplitude: amplitudes must be finite and at most 100 in magnitude")
        return self


class SolverConfig(_Strict):
    """``[solver]``: method, step ``dt`` and final time ``t_end`` (Ωt), co-state terminal condition."""

    method: str = Field("fast", description="A registered solver (coaxflow.solvers.SOLVERS).")
    dt: Real = Field(0.05, gt=0, le=1.0, description="Time step (Ωt), in (0, 1].")
    t_end: Real = Field(10.0, gt=0, le=1e6, description="Final time (Ωt), in (0, 1e6].")
    terminal: Literal["zero", "steady"] = "steady"

    @field_validator("method")
    @classmethod
    def _method(cls, v):
        from coaxflow.solvers import SOLVERS

        allowed = sorted(SOLVERS)
        if v not in allowed:
            raise ValueError(f"method must be one of {', '.join(repr(a) for a in allowed)}")
        return v

    _requested: tuple[float, float] | None = PrivateAttr(None)

    @model_validator(mode="after")
    def _grid(self):
        n = max(1, round(self.t_end / self.dt))
        if n > 5_000_000:
            raise ValueError(f"t_end: t_end/dt = {n} steps exceeds the limit of 5e6")
        return self

    @property
    def requested(self) -> tuple[float, float] | None:
        """``(dt, t_end)`` as written in the file when they were moved onto the grid (else None)."""
        return self._requested

    @property
    def n_steps(self) -> int:
        """Steps of ``dt`` to ``t_end`` (``t_end`` is a whole number of steps after validation)."""
        return max(1, round(self.t_end / self.dt))


def _snap_grid(solver: SolverConfig, period: float | None) -> tuple[SolverConfig, str | None]:
    """The solver table on its grid, and the one-line note when anything moved.

    A step the solver refuses for periodic coefficients (``fast``: ``dt`` must divide the period
    ``T``) becomes the nearest divisor ``T/P`` (:func:`nearest_divisor_step`); ``t_end`` then
    becomes the nearest whole number of steps (at least one): the run ends at the grid node
    nearest to the requested ``t_end``, within half a step."""
    from coaxflow.solvers import SOLVERS, StepSizeError

    dt = solver.dt
    if period is not None:
        try:
            SOLVERS[solver.method].check_step(dt=dt, delay=100.0 * dt, period=period)  # the period rule only
        except StepSizeError:
            dt = nearest_divisor_step(dt, period)
    n = max(1, round(solver.t_end / dt))
    t_end = n * dt
    moved_dt = dt != solver.dt
    moved_t = not math.isclose(t_end, solver.t_end, rel_tol=1e-9, abs_tol=1e-12)
    if not (moved_dt or moved_t):
        return solver, None
    parts = []
    if moved_dt:
        parts.append(f"solver.dt = {solver.dt:g} does not divide the period T = {period:.6g} of the periodic coefficients; "
                     f"using dt = T/{round(period / dt)} = {dt:.10g}, the nearest divisor")
    if moved_t:
        parts.append(f"solver.t_end = {solver.t_end:g} is not a whole number of steps; the run ends at the nearest "
                     f"step, t = {n} dt = {t_end:.10g}")
    new = solver.model_copy(update={"dt": dt, "t_end": t_end})
    new._requested = (solver.dt, solver.t_end)
    return new, "; ".join(parts)


class OutputConfig(_Strict):
    """``[output]``: radial stations ``r`` (in [0, 1]), azimuths ``psi_deg``, co-state profile times."""

    r: tuple[Real, ...] = (0.6, 0.7, 0.8)
    psi_deg: tuple[Real, ...] = (0.0,)
    profile_times: tuple[Real, ...] = Field((), description="Times (Ωt) at which to store the full co-state profile.")

    @field_validator("r", "psi_deg", "profile_times", mode="before")
    @classmethod
    def _length(cls, v):
        if isinstance(v, (list, tuple)) and len(v) > MAX_STATIONS:
            raise ValueError(f"at most {MAX_STATIONS} entries, got {len(v)}")
        return v

    @field_validator("r")
    @classmethod
    def _r(cls, v):
        if not v or any(not (0.0 <= x <= 1.0) for x in v):
            raise ValueError("radial stations must be in [0, 1]")
        return v

    @field_validator("psi_deg")
    @classmethod
    def _psi(cls, v):
        if not v or any(not (-360.0 <= x <= 360.0) for x in v):
            raise ValueError("azimuths must be in [-360, 360] degrees")
        return v

    @field_validator("profile_times")
    @classmethod
    def _pt(cls, v):
        if any(not (math.isfinite(x) and x >= 0) for x in v):
            raise ValueError("profile times must be finite and >= 0")
        return v


class RotorConfig(_Strict):
    """``[rotor]``: optional dimensions of the rotors (both alike); with them a result also carries
    dimensional variables (time in s, velocities in m/s, thrust in N, torque in N·m, power in W,
    coaxflow.dimensional) beside the nondimensional ones.  Give ``radius`` and one of
    ``tip_speed``/``omega``; ``density`` defaults to the ISA sea-level 1.225 kg/m³."""

    radius: Real | None = Field(None, gt=0, le=100, description="Rotor radius R (m), in (0, 100]; with tip_speed or omega the results are also dimensional.")
    tip_speed: Real | None = Field(None, gt=0, le=400, description="Tip speed ΩR (m/s), in (0, 400]; give this or omega.")
    omega: Real | None = Field(None, gt=0, le=2000, description="Rotor speed Ω (rad/s), in (0, 2000]; give this or tip_speed.")
    density: Real | None = Field(None, gt=0, le=20, description="Air (or water) density ρ (kg/m³), in (0, 20]; default 1.225 (ISA sea level) when radius is given.")

    @model_validator(mode="after")
    def _complete(self):
        speeds = [k for k in ("tip_speed", "omega") if getattr(self, k) is not None]
        if self.radius is None:
            given = speeds + (["density"] if self.density is not None else [])
            if given:
                raise ValueError(f"radius: rotor.{given[0]} needs the radius R (m) as well")
            return self
        if len(speeds) != 1:
            raise ValueError("tip_speed: give exactly one of tip_speed (m/s) and omega (rad/s) with the radius"
                             + (", not both" if speeds else ""))
        return self

    @property
    def dimensional(self) -> bool:
        """True when the rotor's size and speed are given."""
        return self.radius is not None


class Config(_Strict):
    """A whole run: model, trim, solver and output settings (one table each, as in the TOML file).

    Built by :func:`parse_config` (a mapping) or :func:`load_config` (a TOML file); every key, its
    type, range and default is in the JSON schema (``coaxflow schema``, or
    ``Config.model_json_schema(by_alias=True)``) and in the user guide's configuration page.

    Parameters
    ----------
    model : ModelConfig
        The ``[model]`` table; ``kind`` selects the model (``"poc-single"``, ``"poc-coaxial"``,
        ``"infinite-blade"``, ``"finite-blade"``) and with it the other keys.
    trim : TrimConfig
        The ``[trim]`` table: how the pitch inputs are found (``mode``) and their targets.
    input : InputConfig
        The ``[input]`` table: the pitch signal about the trim (``shape = "step"`` by default).
    solver : SolverConfig
        The ``[solver]`` table: ``method``, step ``dt`` and final time ``t_end`` (both in Ωt,
        nondimensional time), co-state ``terminal`` condition.
    output : OutputConfig
        The ``[output]`` table: radial stations ``r`` (r/R), azimuths ``psi_deg`` (degrees).

    See Also
    --------
    parse_config, load_config, coaxflow.simulation.run

    Examples
    --------
    >>> from coaxflow import parse_config
    >>> cfg = parse_config({"model": {"kind": "poc-single", "k": 1.0, "spacing": 2.0},
    ...                     "trim": {"mode": "pitch", "theta_U": 1.0}})
    >>> cfg.model.kind, cfg.solver.method, cfg.solver.dt
    ('poc-single', 'fast', 0.05)
    """

    model: ModelConfig
    trim: TrimConfig = TrimConfig()
    input: InputConfig = InputConfig()
    solver: SolverConfig = SolverConfig()
    output: OutputConfig = OutputConfig()
    rotor: RotorConfig = RotorConfig()

    @property
    def delay(self) -> float | None:
        """The co-state window d̄ (Ωt) of this configuration; None for ``freestream = "momentum"``
        (d/λ_U, known once the operating point is solved: :func:`check_delay` checks it then)."""
        return self.model.delay_for(self.trim.mode)

    @model_validator(mode="after")
    def _cross(self, info: ValidationInfo):
        m, kind = self.model, self.model.kind
        time_steps = (info.context or {}).get("time_steps", True)
        if self.trim.mode not in m.trim_modes:
            raise ValueError(f"trim.mode: kind = '{kind}' takes mode = {' | '.join(repr(x) for x in m.trim_modes)}, not '{self.trim.mode}'")
        if self.trim.mode == "load-sharing":
            need = m.load_sharing_key
            other = "total_lift" if need == "C_T" else "C_T"
            if getattr(self.trim, other) is not None:
                raise ValueError(f"trim.{other}: kind = '{kind}' takes {need}, not {other}")
            if need == "C_T" and self.trim.C_T is None:
                raise ValueError(f"trim.C_T: kind = '{kind}' with mode = 'load-sharing' needs C_T")
        cyclic = [k for k in ("theta_1c_U", "theta_1s_U", "theta_1c_L", "theta_1s_L") if getattr(self.trim, k) != 0.0]
        if (cyclic or self.trim.cyclic != "given") and not m.cyclic_pitch:
            key = cyclic[0] if cyclic else "cyclic"
            raise ValueError(f"trim.{key}: kind = '{kind}' has no cyclic pitch (only the finite-blade model has)")
        if self.trim.mode == "pitch" and m.rotors == 2 and self.trim.theta_L is None:
            raise ValueError("trim.theta_L: a coaxial rotor in mode = 'pitch' needs theta_L")
        if self.trim.mode == "pitch" and m.rotors == 1 and self.trim.theta_L is not None:
            raise ValueError("trim.theta_L: a single rotor has no theta_L")
        from coaxflow.solvers import SOLVERS

        solver = SOLVERS[self.solver.method]
        if solver.needs_closed_form and not m.closed_form:
            raise ValueError(f"solver.method: '{self.solver.method}' exists only for kind = 'poc-single' without flapping")
        if solver.needs_closed_form and self.input.shape != "step":
            raise ValueError(f"solver.method: '{self.solver.method}' needs input shape = 'step'")
        if self.input.amplitude is not None and len(self.input.amplitude) != m.rotors:
            raise ValueError(f"input.amplitude: give {m.rotors} amplitude(s), one per rotor")
        m.check(self)
        if self.rotor.dimensional and not MODELS[kind].disk_field:
            raise ValueError(f"rotor.radius: kind = '{kind}' is in scaled model units (the proof of concept); "
                             "dimensional results need a multi-state kind")
        n_st = len(self.output.r) * len(self.output.psi_deg)
        if n_st > MAX_GRID_STATIONS:
            raise ValueError(f"output.psi_deg: {len(self.output.r)} radii × {len(self.output.psi_deg)} azimuths = "
                             f"{n_st:,} stations, more than the {MAX_GRID_STATIONS:,} a run may hold; give fewer")
        if not time_steps:  # trim, stability, response, performance: the solver's step plays no part
            return self
        snapped, note = _snap_grid(self.solver, m.period)
        if note is not None:
            object.__setattr__(self, "solver", snapped)  # frozen: the validated table on its grid
            warnings.warn(note, StepAdjustedWarning, stacklevel=2)
        if self.delay is not None:
            _check_window(self, self.delay)
        if self.output.profile_times and max(self.output.profile_times) > self.solver.t_end:
            raise ValueError("output.profile_times: every time must be <= solver.t_end")
        return self

    def replace(self, **tables: dict[str, Any]) -> "Config":
        """A new, validated configuration with some keys of some tables changed.

        ``cfg.replace(model={"spacing": 2.0}, solver={"t_end": 20.0})`` merges each mapping into
        its table (keys not given keep their values); a ``model`` mapping with a different
        ``kind`` replaces the whole ``[model]`` table.  Raises :class:`ConfigError` (one line
        naming the field) if the result is invalid; ``self`` is never changed.
        """
        data = self.model_dump(by_alias=True, mode="json", exclude_unset=True)
        for table, keys in tables.items():
            if table not in type(self).model_fields:
                raise ConfigError(f"{table}: unknown table; one of {', '.join(type(self).model_fields)}")
            if not isinstance(keys, dict):
                raise ConfigError(f"{table}: give a mapping of keys to new values, got {type(keys).__name__}")
            keys = {("lambda" if k == "lambda_" else k): v for k, v in keys.items()}
            if table == "model" and "kind" in keys and keys["kind"] != self.model.kind:
                data[table] = dict(keys)
            else:
                data[table] = {**data.get(table, {}), **keys}
        return parse_config(data)

    def model_copy(self, *, update: dict[str, Any] | None = None, deep: bool = False) -> "Config":
        """A copy; with ``update``, the given tables are replaced and the result validated.

        Pydantic's ``model_copy(update=...)`` skips validation, which would let an invalid
        configuration (e.g. ``spacing = -1``) through; here the update is validated like
        :func:`parse_config` (raising :class:`ConfigError`).  Prefer :meth:`replace`, which
        merges keys into the tables.
        """
        if not update:
            return super().model_copy(deep=deep)
        data = self.model_dump(by_alias=True, mode="json", exclude_unset=True)
        for table, val in update.items():
            data[table] = val.model_dump(by_alias=True, mode="json", exclude_unset=True) if isinstance(val, _Strict) else val
        return parse_config(data)

    def as_flat_dict(self) -> dict[str, Any]:
        """Every input parameter as ``"table.key" -> value`` (for result attributes)."""
        out = {}
        for table, sub in self.model_dump(by_alias=True).items():
            for key, val in sub.items():
                out[f"{table}.{key}"] = val
        return out




def _check_window(config: "Config", delay: float) -> None:
    """The co-state window d̄ against the solver's step (``ValueError("solver.dt: …")``)."""
    from coaxflow.solvers import SOLVERS, StepSizeError

    s = config.solver
    window = delay / s.dt
    if window > MAX_WINDOW_STEPS:
        raise ValueError(
            f"solver.dt: the delay d̄ = {delay:.4g} spans {window:.3g} steps of dt = {s.dt:g} "
            f"(at most {MAX_WINDOW_STEPS:,}); increase dt, or the spacing/flow parameter that sets d̄"
        )
    try:
        SOLVERS[s.method].check_step(dt=s.dt, delay=delay, period=config.model.period)
    except StepSizeError as err:
        hint = ""
        if err.suggested:  # the grid must still reach t_end in whole steps
            steps = math.ceil(s.t_end / err.suggested - 1e-9)
            hint = f"; with it, t_end = {steps * err.suggested:.10g} ({steps} steps)"
        raise ValueError(f"solver.dt: {err}{hint}") from None


def check_delay(config: "Config", delay: float) -> None:
    """Check the solver's step against a delay known only after the operating point (``freestream =
    "momentum"``: d̄ = d/λ_U); raises :class:`ConfigError` naming ``solver.dt``."""
    try:
        _check_window(config, delay)
    except ValueError as err:
        raise ConfigError(str(err)) from None


def _rebuild_model_union() -> None:
    """Rebuild ``[model]``'s discriminated union after a kind was registered (models.register_model)."""
    global ModelConfig, KINDS
    from pydantic.fields import FieldInfo

    ModelConfig = Annotated[Union[tuple(cls.config_table for cls in MODELS.values())], Field(discriminator="kind")]
    KINDS = tuple(MODELS)
    Config.__annotations__["model"] = ModelConfig
    Config.model_fields["model"] = FieldInfo.from_annotation(ModelConfig)
    Config.model_rebuild(force=True)


on_register(_rebuild_model_union)
def _format(err: ValidationError) -> str:
    e = err.errors(include_url=False)[0]
    loc = ".".join(str(p) for p in e["loc"] if not (isinstance(p, str) and p in KINDS))
    loc = loc.replace("lambda_", "lambda")
    msg = e["msg"]
    if e["type"] == "extra_forbidden":
        msg = "unknown key" + _did_you_mean(e["loc"])
    elif e["type"] == "union_tag_invalid":
        msg = "kind must be one of " + ", ".join(repr(k) for k in KINDS)
        loc = f"{loc}.kind" if loc else "model.kind"
        return f"{loc}: {msg} (got {_short(e.get('ctx', {}).get('tag'))})"
    elif e["type"] == "union_tag_not_found":
        msg = "missing kind; one of " + ", ".join(repr(k) for k in KINDS)
        loc = "model.kind"
    msg = msg.removeprefix("Value error, ")
    m = re.match(r"^([A-Za-z_][A-Za-z_.]*): (.*)$", msg)
    if m:
        loc = f"{loc}.{m.group(1)}" if loc else m.group(1)
        msg = m.group(2)
    got = e.get("input")
    tail = f" (got {_short(got)})" if e["type"] not in ("missing", "extra_forbidden") and not isinstance(got, dict) else ""
    return f"{loc or 'config'}: {msg}{tail}"


def _did_you_mean(loc: tuple) -> str:
    """``"; did you mean 'x'?"`` for a misspelt key at ``loc`` (the closest key of its table), or ``""``."""
    import difflib

    cls: type = Config
    for part in loc[:-1]:
        if isinstance(part, str) and part in MODELS:  # the [model] table of this kind
            cls = MODELS[part].config_table
            continue
        field = cls.model_fields.get(part) if isinstance(part, str) else None
        if field is None:
            return ""
        ann = field.annotation
        if isinstance(ann, type) and issubclass(ann, _Strict):
            cls = ann
        elif part != "model":  # [model] is a union over the kinds: its kind comes next in loc
            return ""
    keys = [f.alias or name for name, f in cls.model_fields.items()]
    close = difflib.get_close_matches(str(loc[-1]), keys, n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else ""


def _short(value, width: int = 60) -> str:
    """``repr(value)``, cut to ``width`` characters (a 401-digit number is not repeated in full)."""
    text = repr(value)
    if isinstance(value, int) and not isinstance(value, bool) and len(text) > width:
        return f"an integer of {len(text.lstrip('-'))} digits"
    return text if len(text) <= width else text[: width - 1] + "…"


def _check_integers(data, where: str = "") -> None:
    """Refuse integers outside TOML's 64-bit range (they would overflow float conversion)."""
    if isinstance(data, dict):
        for key, val in data.items():
            _check_integers(val, f"{where}.{key}" if where else str(key))
    elif isinstance(data, (list, tuple)):
        for i, val in enumerate(data):
            _check_integers(val, f"{where}[{i}]")
    elif isinstance(data, int) and not isinstance(data, bool) and not (_INT64[0] <= data <= _INT64[1]):
        raise ConfigError(f"{where or 'config'}: {_short(data)} is beyond TOML's 64-bit integer range")


def parse_config(data: dict, *, time_steps: bool = True) -> Config:
    """Validate a configuration mapping (as read from TOML).

    Parameters
    ----------
    data : dict
        Tables ``model``, ``trim``, ``input``, ``solver``, ``output`` (only ``model`` is required),
        as :func:`tomllib.loads` returns them.
    time_steps : bool, default True
        ``False`` is for the commands that take no time step (trim, stability, response,
        performance): ``solver.dt`` and ``solver.t_end`` are then only range-checked, never held
        against the delay, the period or each other (and never moved onto a grid).

    Returns
    -------
    Config
        The validated, immutable configuration.

    Raises
    ------
    ConfigError
        One line naming the first invalid field and its allowed values.

    Examples
    --------
    >>> from coaxflow import ConfigError, parse_config
    >>> parse_config({"model": {"kind": "poc-single", "k": 1.0}}).model.k
    1.0
    >>> try:
    ...     parse_config({"model": {"kind": "poc-single", "k": -1.0}})
    ... except ConfigError as err:
    ...     print(str(err).split(":")[0])
    model.k
    """
    if not isinstance(data, dict):
        raise ConfigError(f"config: expected a mapping of tables ([model], [solver], ...), got {type(data).__name__}")
    _check_integers(data)
    try:
        return Config.model_validate(data, context={"time_steps": bool(time_steps)})
    except ValidationError as err:
        raise ConfigError(_format(err)) from None


def read_toml(path: str | Path, what: str = "configuration") -> dict:
    """Read a UTF-8 TOML file; every failure is a one-line :class:`ConfigError` naming the file."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:  # at most MAX_TOML_BYTES: /dev/zero or a huge file is refused, not read
            raw = fh.read(MAX_TOML_BYTES + 1)
    except OSError as err:
        raise ConfigError(f"{path}: cannot read {what} ({err.strerror or err})") from None
    if len(raw) > MAX_TOML_BYTES:
        raise ConfigError(f"{path}: too large for a {what} (more than {MAX_TOML_BYTES // 2**20} MiB)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
            kind = "UTF-16 text"
        elif b"\x00" in raw[:1024]:
            kind = "a binary file"
        else:
            kind = f"not UTF-8 (byte 0x{raw[err.start]:02x} at offset {err.start})"
        raise ConfigError(f"{path}: {what} must be UTF-8 TOML; this is {kind}") from None
    if "\x00" in text:
        raise ConfigError(f"{path}: {what} must be UTF-8 TOML; this is a binary file")
    try:
        return tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: invalid TOML ({err})") from None


def load_config(path: str | Path, *, time_steps: bool = True) -> Config:
    """Read and validate a TOML configuration file (UTF-8); ``time_steps`` as in :func:`parse_config`.

    Parameters
    ----------
    path : str or Path
        A UTF-8 TOML file (at most a few MiB), e.g. one of the repository's ``examples/*.toml``.
    time_steps : bool, default True
        As in :func:`parse_config`.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        The file cannot be read, is not UTF-8 TOML, or a field is invalid (one line naming it).
    """
    return parse_config(read_toml(path), time_steps=time_steps)


def as_config(config) -> Config:
    """A validated :class:`Config` from a ``Config``, a mapping of tables (as read from TOML) or the
    path of a TOML file; anything else raises :class:`TypeError` naming the accepted types."""
    if isinstance(config, Config):
        return config
    if isinstance(config, Mapping):
        return parse_config(dict(config))
    if isinstance(config, (str, os.PathLike)):
        return load_config(config)
    raise TypeError(
        "config must be a coaxflow.Config, a mapping of tables (as read from TOML: {'model': {...}, ...}) "
        f"or the path of a TOML file (str or pathlib.Path), got {type(config).__name__}"
    )
