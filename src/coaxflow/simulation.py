"""One entry point per task: ``run(config) -> xarray.Dataset`` and ``trim(config)``."""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from coaxflow.config import Config, ConfigError
from coaxflow.inputs import Ramp, Sinusoid, Step, WithFixed
from coaxflow.models import build_model
from coaxflow.solution import costate_profile, to_dataset
from coaxflow.solvers import SOLVERS, StepSizeError, solve
from coaxflow.trim import Trim, operating_point, pitch_for_loads

__all__ = ["run", "trim", "pitch_signal"]


def trim(config: Config, *, model=None, system=None) -> Trim:
    """Pitch angles and steady state for the config's ``[trim]`` table.

    ``mode = "load-sharing"`` solves App. D's steady equations (with steady-state co-states, D.23;
    for periodic systems on the revolution-averaged loads of the periodic steady state) for
    equal lift; ``mode = "pitch"`` takes ``theta_U`` (and ``theta_L``) as given; ``mode =
    "wind-turbine"`` is the model's own rule (eqs. 6.1-6.3).  The steady state takes steady
    co-state terminal values (D.23), whatever the run's terminal condition.
    """
    model = build_model(config) if model is None else model
    system = model.system() if system is None else system
    terminal = "steady"
    if config.trim.mode == "load-sharing":
        return pitch_for_loads(system, model.load_targets(config.trim), terminal=terminal)
    if config.trim.mode == "wind-turbine":
        pitch = np.asarray(model.wind_turbine_pitch(), dtype=float)
    else:
        pitch = np.array([config.trim.theta_U] + ([config.trim.theta_L] if len(model.inputs) == 2 else []), dtype=float)
    return Trim(pitch=pitch, steady=operating_point(system, system.full_input(pitch), terminal=terminal))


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


def run(config: Config, *, progress: bool = False) -> xr.Dataset:
    """Run one simulation from rest with the pitch of ``[input]`` about the trim; return the result Dataset."""
    model = build_model(config)
    system = model.system()
    tr = trim(config, model=model, system=system)
    pitch = tr.pitch
    inputs = pitch_signal(config, pitch, system.fixed_values)
    delta_T = tr.steady.terminal if config.solver.terminal == "steady" else np.zeros(system.n_costates)
    s = config.solver
    try:
        traj = solve(system, inputs=inputs, terminal=delta_T, method=s.method, dt=s.dt, t_end=s.t_end,
                     progress=progress, model=model)  # fmt: skip
    except StepSizeError as err:
        raise ConfigError(f"solver.dt: {err}") from None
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
    for name in ("x", "costate"):
        arr = getattr(traj, name)
        if not np.all(np.isfinite(arr)):
            raise FloatingPointError(f"solution has non-finite {name}; the run is numerically unstable")
    return to_dataset(model=model, system=system, traj=traj, pitch=pitch, config=config, profiles=profiles)
