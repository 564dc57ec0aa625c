"""One entry point per task: ``run(config) -> xarray.Dataset`` and ``trim(config)``.

Both accept a :class:`~coaxflow.config.Config`, a mapping of tables (as read from TOML) or the
path of a TOML file, and guard against results that mean nothing:

* **stability** — before running, the characteristic roots of the delay system (Floquet
  multipliers for periodic, finite-blade systems) decide whether it is stable
  (:func:`coaxflow.analysis.stability_warning`); an unstable one is reported by one
  :class:`UnstableSystemWarning` line with the growth rate (``trim``: its steady state is never
  reached).  ``check_stability=False`` skips this (it costs, CPU time measured on this 2-core
  machine, 0.006 s for the proof of concept, 0.015 s / 0.08 s / 1.1 s for 4 / 10 / 20 inflow states
  per rotor with flapping (docs/performance.md), 0.5 s for the three-bladed finite-blade examples).
* **divergence** — a run whose states leave ``±``:data:`DIVERGENCE_LIMIT` (or turn non-finite)
  is stopped with :class:`DivergenceError` (a :class:`FloatingPointError`) naming the time and
  what to change; nothing is returned.
* **pitch range** — a trimmed pitch (rad) beyond :data:`PITCH_WARN_RAD` gives a
  :class:`PitchRangeWarning`, beyond :data:`PITCH_MAX_RAD` a :class:`~coaxflow.config.ConfigError`
  naming the inputs that set it.  The proof of concept's pitch is in scaled model units and is
  not checked.
* **memory** — the result's size is estimated before running (:func:`estimate_result`) and a run
  beyond ``max_bytes`` (default :data:`MAX_RESULT_BYTES`) is refused naming the keys to change.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np
import xarray as xr

from coaxflow.blas import one_blas_thread
from coaxflow.config import Config, ConfigError, as_config, check_delay
from coaxflow.inputs import Ramp, Sinusoid, Step, WithFixed
from coaxflow.model_cache import kept
from coaxflow.models import build_model
from coaxflow.performance import (PERFORMANCE_VARIABLES, OperatingPoint, has_blade_elements, needs_operating_point,
                                  operating_point, trim_model)
from coaxflow.solution import costate_profile, to_dataset
from coaxflow.solvers import SOLVERS, StepSizeError, solve
from coaxflow.trim import Trim

__all__ = [
    "run", "trim", "trimmed", "pitch_signal", "estimate_result", "ResultSize", "DivergenceError", "UnstableSystemWarning",
    "PitchRangeWarning", "DIVERGENCE_LIMIT", "PITCH_WARN_RAD", "PITCH_MAX_RAD", "MAX_RESULT_BYTES", "pitch_in_radians",
]

#: Largest ``|state|`` or ``|co-state|`` a run may reach.  The variables are nondimensional and of order
#: one (velocities per ΩR, pitch in rad); at 1e12 a double keeps about 4 significant digits of
#: an order-one part, so a run beyond it has lost the physics to the growing mode (and is still
#: far from overflow at 1.8e308).
DIVERGENCE_LIMIT = 1e12
#: A trimmed pitch beyond this (rad, ≈ 28.6°) is warned about: linear blade-element theory takes
#: small angles (sin θ ≈ θ within 4 % here) and attached flow (no stall).
PITCH_WARN_RAD = 0.5
#: A trimmed pitch beyond this (rad, ≈ 57.3°; sin θ ≈ θ off by 16 %, the blade far past stall)
#: is refused: the linear theory means nothing there.
PITCH_MAX_RAD = 1.0
#: Largest estimated result (bytes of the Dataset) a run may produce.  The peak memory of
#: ``coaxflow run`` is about 2.7 times the result above the interpreter's own (the solver's
#: trajectory, the Dataset and the netCDF image in memory): measured 835 MB peak RSS for the
#: 226 MB result of 20 states, dt = 0.01, t_end = 2000 (235 MB of it the loaded libraries).
MAX_RESULT_BYTES = 2**30


class UnstableSystemWarning(UserWarning):
    """The delay system has a characteristic root with positive real part: the run grows without bound."""


class PitchRangeWarning(UserWarning):
    """The trimmed pitch is beyond the small-angle, stall-free range of linear blade-element theory."""


class DivergenceError(FloatingPointError):
    """The run's values left ``±DIVERGENCE_LIMIT`` (or became non-finite); no result was produced."""


# ---------------------------------------------------------------------------------------------
# guards
# ---------------------------------------------------------------------------------------------


def pitch_in_radians(model) -> bool:
    """Whether the model's control inputs are pitch angles in rad (``model.pitch_units == "rad"``),
    not the proof of concept's scaled model units."""
    return model.pitch_units == "rad"


def _pitch_keys(config: Config, labels, too_big) -> list[str]:
    """The inputs that set the trimmed pitch, with their values, most influential first."""
    m, mode = config.model, config.trim.mode
    fields = type(m).model_fields

    def now(key):
        val = getattr(m, key)
        if key == "freestream" and val is None:
            return f"model.freestream (now {m.flow(mode):g}, the default)" if hasattr(m, "flow") else "model.freestream"
        return f"model.{key} (now {val:g})" if not isinstance(val, str) else f"model.{key} (now {val!r})"

    if mode == "pitch":
        return [f"trim.{lab} (now {getattr(config.trim, lab):g})" for lab, big in zip(labels, too_big) if big]
    if mode == "wind-turbine":
        keys = [now("climb")] if "climb" in fields else []
        keys += [now(k) for k in ("freestream", "sigma", "lift_slope") if k in fields and (k != "freestream" or m.freestream is not None)]
        return keys
    need = m.load_sharing_key
    keys = [now("freestream")] if "freestream" in fields else []
    keys.append(f"trim.{need} (now {getattr(config.trim, need):g})")
    keys += [now(k) for k in ("sigma", "lift_slope") if k in fields]
    return keys


def _check_pitch(config: Config, model, pitch) -> None:
    """Refuse (ConfigError) or warn about a trimmed pitch beyond linear blade-element theory."""
    if not pitch_in_radians(model):
        return
    pitch = np.asarray(pitch, dtype=float)
    labels = list(model.inputs)
    big = np.abs(pitch)
    if not np.all(np.isfinite(pitch)):
        raise ConfigError(f"trim: the trim gives a non-finite pitch {pitch.tolist()}; the load-sharing equations are singular here")
    if big.max(initial=0.0) <= PITCH_WARN_RAD:
        return
    desc = ", ".join(f"{lab} = {v:.4g} rad ({math.degrees(v):.4g}°)" for lab, v in zip(labels, pitch))
    keys = _pitch_keys(config, labels, big > PITCH_WARN_RAD)
    if config.trim.mode == "load-sharing" and keys and keys[0].startswith("model.freestream"):
        change = f"raise {keys[0]} or lower {keys[1]}" + (f"; {' and '.join(keys[2:])} also set it" if keys[2:] else "")
    else:
        change = "change " + " or ".join(keys)
    if big.max() > PITCH_MAX_RAD:
        field = keys[0].split(" ")[0] if keys else "trim"
        raise ConfigError(
            f"{field}: the trimmed pitch {desc} is beyond linear blade-element theory "
            f"(|θ| ≤ {PITCH_MAX_RAD:g} rad; small angles, no stall); {change}"
        )
    warnings.warn(
        f"the trimmed pitch {desc} is beyond the small-angle, stall-free range of linear blade-element theory "
        f"(|θ| ≤ {PITCH_WARN_RAD:g} rad = {math.degrees(PITCH_WARN_RAD):.3g}°); {change}",
        PitchRangeWarning,
        stacklevel=3,
    )


def _stability(system) -> str | None:
    """The one-line stability warning of the system (None: stable, or not decided here)."""
    from coaxflow.analysis import stability_warning

    return stability_warning(system)


# ---------------------------------------------------------------------------------------------
# result size
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ResultSize:
    """Estimated size of a run's result: ``steps`` time nodes × ``per_step`` numbers, plus
    ``profile_values`` for the co-state profiles; ``bytes`` of the Dataset (8 bytes a number)."""

    steps: int
    per_step: int
    profile_values: int
    stations: tuple[int, int] | None

    @property
    def bytes(self) -> int:
        return 8 * (self.steps * self.per_step + self.profile_values)


def estimate_result(config, model=None, system=None) -> ResultSize:
    """The size of ``run(config)``'s Dataset, from the model's dimensions, before running.

    Per time step: the states (inflow, flapping), the delayed co-state and the delayed upper-rotor
    states, every output (velocities at each of the ``output.r`` × ``output.psi_deg`` stations,
    loads, per-blade flapping), the pitch and the time.  Co-state profiles add ``profile_times`` ×
    (span / dt) × co-states.
    """
    config = as_config(config)
    model = build_model(config) if model is None else model
    system = model.system() if system is None else system
    s = config.solver
    steps = round(s.t_end / s.dt) + 1
    groups = model.state_groups()
    up = model.roles[0]
    delayed = len(groups.get(f"alpha_{up}", [])) if len(model.roles) > 1 else 0
    outputs = sum(int(out.C.shape[0]) for out in system.outputs.values())
    perf = 0
    if has_blade_elements(model):  # torque, power, FM of each rotor and the system
        per_rotor = sum(1 for k in PERFORMANCE_VARIABLES if "{}" in k)
        perf = per_rotor * len(model.roles) + len(PERFORMANCE_VARIABLES) - per_rotor
    dimensional = 0
    if config.rotor.dimensional:  # coaxflow.dimensional: every velocity in m/s, the time in s, thrust/torque/power
        dimensional = sum(int(out.C.shape[0]) for name, out in system.outputs.items() if name.startswith("V_")) + 1
        dimensional += 3 * (len(model.roles) + (len(model.roles) > 1))
    per_step = system.n_states + system.n_costates + delayed + outputs + system.n_inputs + 1 + perf + dimensional
    profile = 0
    if config.output.profile_times:
        span = max(max(config.output.profile_times), system.delay)
        profile = len(config.output.profile_times) * (round(span / s.dt) + 1) * system.n_costates
    stations = model.stations.shape if model.stations is not None else None
    return ResultSize(steps=steps, per_step=per_step, profile_values=profile, stations=stations)


def _size(n: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} bytes"


def _check_size(config: Config, size: ResultSize, limit: float) -> None:
    if size.bytes <= limit:
        return
    s = config.solver
    fewer = []
    if size.stations is not None:
        fewer.append(f"fewer output.r × output.psi_deg stations (now {size.stations[0]} × {size.stations[1]})")
    if "states" in type(config.model).model_fields:
        fewer.append(f"fewer model.states (now {config.model.states})")
    if size.profile_values * 8 > 0.5 * limit:
        fewer.insert(0, f"fewer output.profile_times (now {len(config.output.profile_times)})")
    what = f"{size.steps:,} steps × {size.per_step} values × 8 bytes" + (f" + {size.profile_values:,} profile values" if size.profile_values else "")
    raise ConfigError(
        f"solver.t_end: the result would take about {_size(size.bytes)} ({what}), more than the limit of "
        f"{_size(limit)}; shorten solver.t_end (now {s.t_end:g}), raise solver.dt (now {s.dt:g})"
        + (f", or store {' or '.join(fewer)}" if fewer else "")
    )


# ---------------------------------------------------------------------------------------------
# entry points
# ---------------------------------------------------------------------------------------------


def _one_blas_thread(fn):
    """Run ``fn`` with BLAS on one thread: a run multiplies and factors small matrices, for which
    threads only cost (issue 25: the finite-blade Q = 3, M = 6 run took 11.3 s of CPU with
    OpenBLAS's two threads on a loaded 2-core machine, 1.4 s on one), and a case then gives the
    same numbers to the last bit as in a sweep's workers (:func:`coaxflow.sweep.one_blas_thread`)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with one_blas_thread():
            return fn(*args, **kwargs)

    return wrapper


@_one_blas_thread
def trimmed(config, *, check_stability: bool = True) -> OperatingPoint:
    """The checked operating point of a configuration (:func:`coaxflow.performance.operating_point`):
    model, system (with the solved mass flow for ``freestream = "momentum"``), trim and performance,
    with :func:`trim`'s pitch-range and stability checks."""
    config = as_config(config)
    op = operating_point(config)
    _check_pitch(config, op.model, op.trim.pitch)
    if check_stability:
        _warn_unstable(op.system)
    return op


def _warn_unstable(system) -> None:
    msg = _stability(system)
    if msg:
        msg = msg.removesuffix("; the run will diverge")
        warnings.warn(f"{msg}; the trimmed steady state is never reached (any disturbance of it grows)",
                      UnstableSystemWarning, stacklevel=3)


@_one_blas_thread
def trim(config, *, model=None, system=None, check_stability: bool = True) -> Trim:
    """Pitch angles and steady state for the config's ``[trim]`` table.

    ``config``: a :class:`Config`, a mapping of tables or the path of a TOML file.
    ``mode = "load-sharing"`` solves App. D's steady equations (with steady-state co-states, D.23;
    for periodic systems on the revolution-averaged loads of the periodic steady state) for
    equal lift; ``mode = "pitch"`` takes ``theta_U`` (and ``theta_L``) as given; ``mode =
    "wind-turbine"`` is the model's own rule (eqs. 6.1-6.3); ``mode = "torque-balance"`` the
    nonlinear trim on equal torques (:func:`coaxflow.performance.torque_balance`).  With
    ``freestream = "momentum"`` (and no ``model`` given) the mass flow is solved with the trim
    (:func:`coaxflow.performance.operating_point`).  The steady state takes steady co-state terminal
    values (D.23), whatever the run's terminal condition.

    A pitch (rad) beyond :data:`PITCH_MAX_RAD` raises :class:`ConfigError`, beyond
    :data:`PITCH_WARN_RAD` warns (:class:`PitchRangeWarning`); with ``check_stability`` an
    unstable system warns (:class:`UnstableSystemWarning`) that the steady state is never reached.

    Parameters
    ----------
    config : Config, mapping or path
        The configuration; only ``[model]`` and ``[trim]`` matter here.
    model, system : optional
        An already built model (:func:`coaxflow.models.build_model`) and its delay system, to
        skip building them again.
    check_stability : bool, default True
        Warn when the system has a characteristic root with positive real part.

    Returns
    -------
    Trim
        ``pitch``: the control inputs (θ_U, θ_L; rad, or the model's scaled units for the
        proof-of-concept kinds, whose pitch is the nondimensional θ of eq. 3.13); ``steady``: the
        steady (or periodic steady) state with its co-states and terminal values.

    References
    ----------
    C. Seidel, dissertation (2020): App. D (steady equations, load-sharing trim), eqs. 6.1-6.3
    (wind turbines).

    Examples
    --------
    Proof-of-concept load sharing, Table 3-1 at d = 1 (θ_U = 1.06, θ_L = 1.94 printed):

    >>> from coaxflow import trim
    >>> tr = trim({"model": {"kind": "poc-coaxial", "k": 1.0, "h": 1.0, "spacing": 1.0},
    ...            "trim": {"mode": "load-sharing", "total_lift": 1.0}})
    >>> [round(float(p), 4) for p in tr.pitch]
    [1.0616, 1.9384]
    """
    config = as_config(config)
    if model is None and needs_operating_point(config):
        op = operating_point(config)
        model, system, tr = op.model, op.system, op.trim
    else:
        model = build_model(config) if model is None else model
        system = kept("system", model, model.system) if system is None else system
        tr, _ = trim_model(config, model, system)
    _check_pitch(config, model, tr.pitch)
    if check_stability:
        _warn_unstable(system)
    return tr


def pitch_signal(config: Config, pitch, fixed=()):
    """The input ``u(t)`` of ``[input]`` about the trimmed ``pitch`` (zero before t = 0).

    ``fixed`` are the values of the system's fixed inputs (e.g. the climb η), which step on at
    t = 0 with the pitch and stay constant.
    """
    inp = config.input
    values = tuple(float(p) for p in pitch)
    if inp.shape == "ramp":
        sig = Ramp(values, inp.ramp_time)
    elif inp.shape == "sinusoid":
        sig = Sinusoid(values, tuple(inp.amplitude), inp.frequency, math.radians(inp.phase_deg))
    else:
        sig = Step(values)
    return WithFixed(sig, tuple(float(v) for v in fixed)) if len(fixed) else sig


def _first_beyond(arrays, t) -> float | None:
    """The first time at which any of ``arrays`` (rows over ``t``) is non-finite or beyond the limit."""
    first = None
    for arr in arrays:
        if arr.size == 0:
            continue
        hi, lo = arr.max(), arr.min()  # no temporaries in the common case (NaN propagates)
        if math.isfinite(hi) and math.isfinite(lo) and max(hi, -lo) <= DIVERGENCE_LIMIT:
            continue
        big = ~np.isfinite(arr) | (np.abs(arr) > DIVERGENCE_LIMIT)
        rows = np.nonzero(big.reshape(arr.shape[0], -1).any(axis=1))[0]
        if rows.size:
            first = rows[0] if first is None else min(first, rows[0])
    return None if first is None else float(t[first])


def _diverged(config: Config, when: float | None, reason: str, unstable: bool, what: str | None = None) -> DivergenceError:
    s = config.solver
    at = f"at t = {when:.6g} (of t_end = {s.t_end:g})" if when is not None else f"before t_end = {s.t_end:g}"
    if unstable and when is not None and what is None:
        fix = f"shorten solver.t_end to below {when:.4g} or change the model parameters"
    else:
        fix = "change the model parameters" + (" or shorten solver.t_end" if unstable else "")
    return DivergenceError(f"the solution {what or f'leaves ±{DIVERGENCE_LIMIT:.0e}'} {at}: {reason}; nothing was written — {fix}")


def _divergence_reason(config: Config, system, checked: bool, unstable: str | None) -> str:
    if unstable:
        return "the system is unstable (see the warning; `coaxflow stability CONFIG` lists its roots)"
    if not checked:
        return "the system may be unstable (not decided before this run; see `coaxflow stability CONFIG`)"
    s = config.solver
    what = "Floquet multipliers" if system.is_periodic else "characteristic roots"
    if s.method == "fast":
        return f"the system is stable by its {what}, so the step fails numerically; try a smaller solver.dt (now {s.dt:g})"
    return f"the system is stable, so method '{s.method}' is unstable at dt = {s.dt:g}; use a smaller solver.dt or method = 'fast'"


def _solver_time(msg: str) -> float | None:
    import re

    m = re.search(r"t = ([-+0-9.eE]+)", msg)
    try:
        return float(m.group(1)) if m else None
    except ValueError:
        return None


@_one_blas_thread
def run(config, *, progress: bool = False, check_stability: bool = True, max_bytes: float = MAX_RESULT_BYTES,
        preflight=None) -> xr.Dataset:
    """Run one simulation from rest with the pitch of ``[input]`` about the trim; return the result Dataset.

    ``config``: a :class:`Config`, a mapping of tables or the path of a TOML file (anything else:
    :class:`TypeError`).  Before running: the trim's pitch range, the result's size against
    ``max_bytes`` (:class:`ConfigError` beyond it) and, with ``check_stability``, the stability
    of the system (:class:`UnstableSystemWarning`).  A run whose values leave
    ±:data:`DIVERGENCE_LIMIT` raises :class:`DivergenceError`.  ``preflight(size)``, if given, is
    called with the :class:`ResultSize` before any work (the command line checks the disk there).

    Parameters
    ----------
    config : Config, mapping or path
        The configuration (every table; see :class:`~coaxflow.config.Config`).
    progress : bool, default False
        A progress bar on stderr while the solver runs.
    check_stability : bool, default True
        Warn (:class:`UnstableSystemWarning`) when the delay system is unstable.
    max_bytes : float
        Largest result (bytes) the run may produce; :class:`ConfigError` beyond it.
    preflight : callable, optional
        ``preflight(size)`` with the :class:`ResultSize`, before any work.

    Returns
    -------
    xarray.Dataset
        Time ``t`` (Ωt, nondimensional) as the leading dimension; states ``alpha_X`` and co-states
        ``delta_X`` per rotor X (U upper, L lower), velocities ``V_*`` (per ΩR, positive down),
        loads ``F_*``, the pitch, and the configuration and provenance as attributes (the schema is
        in docs/results.md).

    Raises
    ------
    ConfigError
        Invalid configuration, pitch beyond :data:`PITCH_MAX_RAD` or a result larger than
        ``max_bytes``.
    DivergenceError
        A value left ±:data:`DIVERGENCE_LIMIT` (reported with the time it happened).

    References
    ----------
    C. Seidel, dissertation (2020): the model equations of Chapters 3-6 (see docs/models.md).

    Examples
    --------
    The single-state rotor of §3.1.1 in closed form (eqs. 3.33-3.34): the inflow state rises to
    θ/(k + 1).

    >>> from coaxflow import run
    >>> ds = run({"model": {"kind": "poc-single", "k": 1.0, "spacing": 2.0},
    ...           "trim": {"mode": "pitch", "theta_U": 1.0},
    ...           "solver": {"method": "closed-form", "dt": 0.05, "t_end": 8.0}})
    >>> ds.sizes["t"], round(float(ds.V_U[-1]), 4)
    (161, 0.5)
    """
    config = as_config(config)
    op = operating_point(config) if needs_operating_point(config) else None  # the momentum flow: with the trim
    if op is not None:
        model, system = op.model, op.system
        check_delay(config, system.delay)
    else:
        model = build_model(config)
        system = kept("system", model, model.system)  # the same system as the last run of this model
    size = estimate_result(config, model, system)
    _check_size(config, size, max_bytes)
    if preflight is not None:
        preflight(size)
    if op is not None:
        tr = op.trim
        _check_pitch(config, model, tr.pitch)
    else:
        tr = trim(config, model=model, system=system, check_stability=False)
    unstable = _stability(system) if check_stability else None
    if unstable:
        warnings.warn(unstable, UnstableSystemWarning, stacklevel=2)
    pitch = tr.pitch
    inputs = pitch_signal(config, pitch, system.fixed_values)
    delta_T = tr.steady.terminal if config.solver.terminal == "steady" else np.zeros(system.n_costates)
    s = config.solver
    try:
        traj = solve(system, inputs=inputs, terminal=delta_T, method=s.method, dt=s.dt, t_end=s.t_end,
                     progress=progress, model=model)  # fmt: skip
    except StepSizeError as err:
        raise ConfigError(f"solver.dt: {err}") from None
    except FloatingPointError as err:  # the solver met a non-finite value
        reason = _divergence_reason(config, system, check_stability, unstable)
        raise _diverged(config, _solver_time(str(err)), reason, bool(unstable), "becomes non-finite") from None
    when = _first_beyond((traj.x, traj.costate), traj.t)
    if when is not None:
        raise _diverged(config, when, _divergence_reason(config, system, check_stability, unstable), bool(unstable))
    profiles = None
    if config.output.profile_times:
        span = max(max(config.output.profile_times), system.delay)
        if SOLVERS[s.method].needs_closed_form:
            lag = s.dt * np.arange(round(span / s.dt) + 1)
            profiles = {
                tp: (lag, model.closed_form_profile(tp, float(pitch[0]), float(delta_T[0]), lag)[:, None])
                for tp in config.output.profile_times
            }
        else:
            profiles = {tp: costate_profile(system, traj, inputs, tp, span) for tp in config.output.profile_times}
            lengths = {p[0].size for p in profiles.values()}
            if len(lengths) != 1:  # re-sample onto a common lag grid
                lag = np.linspace(0.0, span, max(lengths))
                profiles = {
                    tp: (lag, np.column_stack([np.interp(lag, p[0], p[1][:, j]) for j in range(p[1].shape[1])]))
                    for tp, p in profiles.items()
                }
    return to_dataset(model=model, system=system, traj=traj, pitch=pitch, config=config, profiles=profiles)
