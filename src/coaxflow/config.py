"""Validated run configuration (TOML): tables ``[model]``, ``[trim]``, ``[solver]``, ``[output]``.

``load_config(path)`` parses and validates a file; invalid input raises :class:`ConfigError`
whose message is one line naming the offending field and what is allowed.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, BeforeValidator, StrictBool, ConfigDict, Field, ValidationError, field_validator, model_validator

from coaxflow.models.poc import LAMBDA_SINGLE_STATE

__all__ = ["Config", "ConfigError", "load_config", "parse_config"]


class ConfigError(ValueError):
    """Invalid configuration; ``str(err)`` is a single line naming the field and the allowed values."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


def _real(v):
    """Numbers only: TOML booleans and strings are not silently coerced; NaN/inf are refused."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError("must be a number")
    if not math.isfinite(v):
        raise ValueError("must be a finite number")
    return v


def _count(v):
    """Whole numbers only (no booleans, strings or fractions)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (isinstance(v, float) and not v.is_integer()):
        raise ValueError("must be a whole number")
    return int(v)


#: A finite real number from TOML (int or float, not bool or str).
Real = Annotated[float, BeforeValidator(_real)]
#: A whole number from TOML.
Count = Annotated[int, BeforeValidator(_count)]


class _FlappingKeys(_Strict):
    flapping: StrictBool = Field(False, description="Include blade flapping (eqs. 3.27-3.32).")
    lock_number: Real | None = Field(None, gt=0, le=50, description="Lock number γ, in (0, 50].")
    p_squared: Real | None = Field(None, gt=0, le=10, description="Flapping frequency squared p² (per rev²), in (0, 10].")

    @model_validator(mode="after")
    def _flapping_needs_parameters(self):
        if self.flapping:
            missing = [k for k in ("lock_number", "p_squared") if getattr(self, k) is None]
            if missing:
                raise ValueError(f"flapping: flapping = true needs {' and '.join(missing)} (both > 0)")
        else:
            extra = [k for k in ("lock_number", "p_squared") if getattr(self, k) is not None]
            if extra:
                raise ValueError(f"flapping: {' and '.join(extra)} given but flapping = false; set flapping = true or remove them")
        return self


class _PocModel(_FlappingKeys):
    """Keys shared by the proof-of-concept kinds (§3.1): feedback k, λ, spacing; v = 1 so d̄ = d."""

    k: Real = Field(1.0, ge=0, le=100, description="Inflow feedback k, in [0, 100].")
    lambda_: Real = Field(LAMBDA_SINGLE_STATE, alias="lambda", gt=0, le=100, description="λ = D/M, in (0, 100].")
    spacing: Real = Field(1.0, gt=0, le=100, description="Rotor spacing d, or the single rotor's depth for V_below (rotor radii), in (0, 100].")

    @property
    def delay(self) -> float:
        """Co-state window length d̄ = d (v = 1 in the proof of concept)."""
        return self.spacing


class PocSingleModel(_PocModel):
    """``kind = "poc-single"``: one rotor, one inflow state (§3.1.1)."""

    kind: Literal["poc-single"]


class PocCoaxialModel(_PocModel):
    """``kind = "poc-coaxial"``: two rotors, one inflow state each (§3.1.2-3.1.3)."""

    kind: Literal["poc-coaxial"]
    h: Real = Field(1.0, ge=0, le=100, description="Cross-feedback h, in [0, 100].")


class InfiniteBladeModel(_FlappingKeys):
    """``kind = "infinite-blade"``: N axisymmetric inflow states per rotor, infinite blades (Ch. 4)."""

    kind: Literal["infinite-blade"]
    states: Count = Field(10, ge=1, le=20, description="Inflow states per rotor N (n = 1..N), in [1, 20] (cond(M) ≈ 3e11 at 20, docs/matrices.md).")
    sigma: Real = Field(0.1, gt=0, le=1, description="Solidity σ, in (0, 1].")
    lift_slope: Real = Field(5.73, gt=0, le=10, description="Lift-curve slope a (per rad), in (0, 10].")
    freestream: Real = Field(0.1, gt=0, le=10, description="Flow parameter v (per ΩR), in (0, 10]; delay d̄ = d/v.")
    spacing: Real = Field(1.0, gt=0, le=100, description="Rotor spacing d (rotor radii), in (0, 100].")

    @property
    def delay(self) -> float:
        """d̄ = d / v."""
        return self.spacing / self.freestream


ModelConfig = Annotated[Union[PocSingleModel, PocCoaxialModel, InfiniteBladeModel], Field(discriminator="kind")]
KINDS = ("poc-single", "poc-coaxial", "infinite-blade")

#: Longest co-state window, in steps, that a run may hold (memory and cost grow with it).
MAX_WINDOW_STEPS = 100_000


class TrimConfig(_Strict):
    """``[trim]``: ``mode = "load-sharing"`` (equal steady lift, App. D) or ``"pitch"`` (given)."""

    mode: Literal["load-sharing", "pitch"] = "load-sharing"
    total_lift: Real | None = Field(None, gt=0, le=1e3, description="Total lift F_total (proof of concept), in (0, 1e3].")
    C_T: Real | None = Field(None, gt=0, le=0.1, description="Thrust coefficient of each rotor (multi-state models), in (0, 0.1].")
    theta_U: Real | None = Field(None, ge=-100, le=100, description="Upper-rotor pitch θ_U.")
    theta_L: Real | None = Field(None, ge=-100, le=100, description="Lower-rotor pitch θ_L.")

    @model_validator(mode="after")
    def _mode_keys(self):
        if self.mode == "pitch":
            if self.theta_U is None:
                raise ValueError("theta_U: mode = 'pitch' needs theta_U (and theta_L for two rotors)")
            for key in ("total_lift", "C_T"):
                if getattr(self, key) is not None:
                    raise ValueError(f"{key}: {key} is only used with mode = 'load-sharing'")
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

    method: str = Field("fast", description="A registered solver (coaxflow.solvers.SOLVERS) or 'closed-form'.")
    dt: Real = Field(0.05, gt=0, le=1.0, description="Time step (Ωt), in (0, 1].")
    t_end: Real = Field(10.0, gt=0, le=1e6, description="Final time (Ωt), in (0, 1e6].")
    terminal: Literal["zero", "steady"] = "steady"

    @field_validator("method")
    @classmethod
    def _method(cls, v):
        from coaxflow.solvers import SOLVERS

        allowed = sorted(SOLVERS) + ["closed-form"]
        if v not in allowed:
            raise ValueError(f"method must be one of {', '.join(repr(a) for a in allowed)}")
        return v

    @model_validator(mode="after")
    def _grid(self):
        n = round(self.t_end / self.dt)
        if n < 1 or not math.isclose(n * self.dt, self.t_end, rel_tol=1e-9, abs_tol=1e-12):
            raise ValueError(f"t_end: t_end = {self.t_end} must be an integer multiple of dt = {self.dt}")
        if n > 5_000_000:
            raise ValueError(f"t_end: t_end/dt = {n} steps exceeds the limit of 5e6")
        return self


class OutputConfig(_Strict):
    """``[output]``: radial stations ``r`` (in [0, 1]), azimuths ``psi_deg``, co-state profile times."""

    r: tuple[Real, ...] = (0.6, 0.7, 0.8)
    psi_deg: tuple[Real, ...] = (0.0,)
    profile_times: tuple[Real, ...] = Field((), description="Times (Ωt) at which to store the full co-state profile.")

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


class Config(_Strict):
    """A whole run: model, trim, solver and output settings."""

    model: ModelConfig
    trim: TrimConfig = TrimConfig()
    input: InputConfig = InputConfig()
    solver: SolverConfig = SolverConfig()
    output: OutputConfig = OutputConfig()

    @model_validator(mode="after")
    def _cross(self):
        coaxial = self.model.kind != "poc-single"
        poc = self.model.kind.startswith("poc")
        if self.trim.mode == "load-sharing":
            if poc and self.trim.C_T is not None:
                raise ValueError("trim.C_T: the proof of concept takes total_lift, not C_T")
            if not poc and self.trim.total_lift is not None:
                raise ValueError(f"trim.total_lift: kind = '{self.model.kind}' takes C_T, not total_lift")
            if not poc and self.trim.C_T is None:
                raise ValueError(f"trim.C_T: kind = '{self.model.kind}' with mode = 'load-sharing' needs C_T")
        if self.trim.mode == "pitch" and coaxial and self.trim.theta_L is None:
            raise ValueError("trim.theta_L: a coaxial rotor in mode = 'pitch' needs theta_L")
        if self.trim.mode == "pitch" and not coaxial and self.trim.theta_L is not None:
            raise ValueError("trim.theta_L: a single rotor has no theta_L")
        if self.solver.method == "closed-form" and (self.model.kind != "poc-single" or self.model.flapping):
            raise ValueError("solver.method: 'closed-form' exists only for kind = 'poc-single' without flapping")
        n_rotors = 2 if coaxial else 1
        if self.input.amplitude is not None and len(self.input.amplitude) != n_rotors:
            raise ValueError(f"input.amplitude: give {n_rotors} amplitude(s), one per rotor")
        if self.input.shape != "step" and self.solver.method == "closed-form":
            raise ValueError("solver.method: 'closed-form' needs input shape = 'step'")
        window = self.model.delay / self.solver.dt
        if window > MAX_WINDOW_STEPS:
            raise ValueError(
                f"solver.dt: the delay d̄ = {self.model.delay:.4g} spans {window:.3g} steps of dt = {self.solver.dt:g} "
                f"(at most {MAX_WINDOW_STEPS:,}); increase dt, or the spacing/flow parameter that sets d̄"
            )
        if self.solver.method == "fast":
            from coaxflow.solvers.fast import window_steps

            try:
                window_steps(self.model.delay, self.solver.dt)
            except ValueError as err:
                raise ValueError(f"solver.dt: {err}") from None
        if self.output.profile_times and max(self.output.profile_times) > self.solver.t_end:
            raise ValueError("output.profile_times: every time must be <= solver.t_end")
        return self

    def as_flat_dict(self) -> dict[str, Any]:
        """Every input parameter as ``"table.key" -> value`` (for result attributes)."""
        out = {}
        for table, sub in self.model_dump(by_alias=True).items():
            for key, val in sub.items():
                out[f"{table}.{key}"] = val
        return out


def _format(err: ValidationError) -> str:
    e = err.errors(include_url=False)[0]
    loc = ".".join(str(p) for p in e["loc"] if not (isinstance(p, str) and p in KINDS))
    loc = loc.replace("lambda_", "lambda")
    msg = e["msg"]
    if e["type"] == "extra_forbidden":
        msg = "unknown key"
    elif e["type"] == "union_tag_invalid":
        msg = "kind must be one of " + ", ".join(repr(k) for k in KINDS)
        loc = loc or "model.kind"
    elif e["type"] == "union_tag_not_found":
        msg = "missing kind; one of " + ", ".join(repr(k) for k in KINDS)
        loc = "model.kind"
    msg = msg.removeprefix("Value error, ")
    m = re.match(r"^([A-Za-z_][A-Za-z_.]*): (.*)$", msg)
    if m:
        loc = f"{loc}.{m.group(1)}" if loc else m.group(1)
        msg = m.group(2)
    got = e.get("input")
    tail = f" (got {got!r})" if e["type"] not in ("missing", "extra_forbidden") and not isinstance(got, dict) else ""
    return f"{loc or 'config'}: {msg}{tail}"


def parse_config(data: dict) -> Config:
    """Validate a configuration mapping (as read from TOML)."""
    try:
        return Config.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_format(err)) from None


def load_config(path: str | Path) -> Config:
    """Read and validate a TOML configuration file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{path}: cannot read configuration ({err.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: invalid TOML ({err})") from None
    return parse_config(data)
