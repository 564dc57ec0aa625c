"""One entry point per task: ``run(config) -> xarray.Dataset`` and ``trim(config)``."""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from coaxflow.config import Config, ConfigError
from coaxflow.inputs import Ramp, Sinusoid, Step
from coaxflow.models import build_model
from coaxflow.solution import costate_profile, to_dataset
from coaxflow.solvers import StepSizeError, solve
from coaxflow.system import steady_state
from coaxflow.trim import Trim, pitch_for_loads

__all__ = ["run", "trim", "pitch_signal"]


def trim(config: Config) -> Trim:
    """Pitch angles and steady state for the config's ``[trim]`` table.

    ``mode = "load-sharing"`` solves App. D's steady equations (with steady-state co-states, D.23)
    for equal lift; ``mode = "pitch"`` takes ``theta_U`` (and ``theta_L``) as given.
    """
    model = build_model(config)
    system = model.system()
    if config.trim.mode == "load-sharing":
        return pitch_for_loads(system, model.load_targets(config.trim), terminal="steady")
    pitch = np.array([config.trim.theta_U] + ([config.trim.theta_L] if len(model.inputs) == 2 else []), dtype=float)
    return Trim(pitch=pitch, steady=steady_state(system, pitch, terminal="steady"))


def pitch_signal(config: Config, pitch):
    """The pitch input ``u(t)`` of ``[input]`` about the trimmed ``pitch`` (zero before t = 0)."""
    inp = config.input
    values = tuple(float(p) for p in pitch)
    if inp.shape == "ramp":
        return Ramp(values, inp.ramp_time)
    if inp.shape == "sinusoid":
        return Sinusoid(values, tuple(inp.amplitude), inp.frequency, math.radians(inp.phase_deg))
    return Step(values)


def run(config: Config, *, progress: bool = False) -> xr.Dataset:
    """Run one simulation from rest with a pitch step at ``t = 0``; return the result Dataset."""
    model = build_model(config)
    system = model.system()
    tr = trim(config)
    pitch = tr.pitch
    inputs = pitch_signal(config, pitch)
    if config.solver.terminal == "steady":
        delta_T = steady_state(system, pitch, terminal="steady").terminal
    else:
        delta_T = np.zeros(system.n_costates)
    s = config.solver
    if s.method == "closed-form":
        n = round(s.t_end / s.dt)
        traj = model.closed_form_trajectory(s.dt * np.arange(n + 1), float(pitch[0]), delta_T)
        profiles = None
        if config.output.profile_times:
            span = max(max(config.output.profile_times), system.delay)
            lag = s.dt * np.arange(round(span / s.dt) + 1)
            profiles = {
                tp: (lag, model.closed_form_profile(tp, float(pitch[0]), float(delta_T[0]), lag)[:, None])
                for tp in config.output.profile_times
            }
    else:
        try:
            traj = solve(system, inputs=inputs, terminal=delta_T, method=s.method, dt=s.dt, t_end=s.t_end, progress=progress)
        except StepSizeError as err:
            raise ConfigError(f"solver.dt: {err}") from None
        profiles = None
        if config.output.profile_times:
            span = max(max(config.output.profile_times), system.delay)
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
    return to_dataset(
        model=model, system=system, traj=traj, pitch=pitch, config=config, state_labels=model.state_labels, profiles=profiles
    )
