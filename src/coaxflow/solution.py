"""Solution → labelled :class:`xarray.Dataset` (the result schema of docs/results.md).

The dataset has coordinate ``t`` (nondimensional time Ωt) and, by model, ``alpha_U``,
``alpha_L``, ``delta_U`` over (``t``, ``state``); velocities ``V_U``, ``V_L``, ``V_UU``,
``V_UL``, ``V_LU``, ``V_LL`` (proof of concept: over ``t``); loads ``F_U``, ``F_L``; flapping
``b_U``, ``b_L`` and rates ``bdot_U``, ``bdot_L``; optional co-state profiles ``delta_profile``
over (``profile_time``, ``lag``).  Attributes carry the pitch angles, every input and the version.
"""

from __future__ import annotations

import json

import numpy as np
import xarray as xr

from coaxflow._version import __version__
from coaxflow.solvers._history import History
from coaxflow.solvers.march import BackwardMarch
from coaxflow.solvers.trajectory import Trajectory
from coaxflow.system import DelaySystem

__all__ = ["to_dataset", "costate_profile", "velocity_profile"]

_DESCRIPTIONS = {
    "alpha_U": "upper-rotor inflow states α_U",
    "alpha_L": "lower-rotor inflow states α_L",
    "delta_U": "time-delayed upper-rotor co-states δ_U(t − d̄ | t) felt by the lower rotor",
    "delta_U_terminal": "co-state terminal value δ_U(t | t) (zero or steady)",
    "V_U": "total induced velocity on the upper disk, V_UU + V_UL (per ΩR)",
    "V_L": "total induced velocity on the lower disk, V_LL + V_LU (per ΩR)",
    "V_UU": "velocity on the upper disk due to the upper rotor (per ΩR)",
    "V_UL": "velocity on the upper disk due to the lower rotor (per ΩR)",
    "V_LU": "velocity on the lower disk due to the upper rotor, by the adjoint theorem (per ΩR)",
    "V_LL": "velocity on the lower disk due to the lower rotor (per ΩR)",
    "V_below": "velocity at depth d below the single rotor, by the adjoint theorem (per ΩR)",
    "alpha_U_delayed": "upper-rotor inflow states delayed, α_U(t − d̄)",
    "tau_U": "upper-rotor pressure coefficients τ_U (loads)",
    "tau_L": "lower-rotor pressure coefficients τ_L (loads)",
    "F_U": "upper-rotor lift F_U (model units)",
    "F_L": "lower-rotor lift F_L (model units)",
    "b_U": "upper-rotor flapping state b_U",
    "b_L": "lower-rotor flapping state b_L",
    "bdot_U": "upper-rotor flapping rate db_U/dΩt",
    "bdot_L": "lower-rotor flapping rate db_L/dΩt",
}


def _history_from(traj: Trajectory) -> History:
    if traj.xdot is None:
        raise ValueError("co-state profiles need a trajectory with state derivatives (march or convolution)")
    h = History(traj.x.shape[1], traj.t[1] - traj.t[0], traj.t.size)
    h.x[:] = traj.x
    h.xdot[:] = traj.xdot
    h.known = h.derivs = traj.t.size
    return h


def costate_profile(system: DelaySystem, traj: Trajectory, inputs, t: float, span: float | None = None):
    """Co-state profile ``δ_U(t − s | t)`` over lags ``s ∈ [0, span]`` at time ``t`` (Figs. 3-2 to 3-6).

    The co-states are re-marched backward from the terminal value with RK4 on the trajectory's
    step, as the reference solver does (default span: the whole history, ``span = t``, but at
    least the delay ``d̄``).  Returns ``(s, δ)`` with ``δ`` of shape (ns, nc).
    """
    dt = traj.t[1] - traj.t[0]
    span = max(t, system.delay) if span is None else span
    bm = BackwardMarch(system.window, system.delay, traj.terminal, inputs, dt)
    return bm.profile(t, _history_from(traj), span)


def _attr(v):
    if v is None:
        return "none"
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, (list, tuple)):
        return np.asarray(v, dtype=float)
    return v


def to_dataset(
    *,
    model,
    system: DelaySystem,
    traj: Trajectory,
    pitch: np.ndarray,
    config,
    state_labels: tuple[str, ...],
    profiles: dict[float, tuple[np.ndarray, np.ndarray]] | None = None,
) -> xr.Dataset:
    """Label a trajectory as the result Dataset."""
    t = traj.t
    data = {}
    groups = model.state_groups()
    for name, rows in groups.items():
        if name.startswith("alpha"):
            data[name] = (("t", "state"), traj.x[:, rows])
        else:
            data[name] = (("t",), traj.x[:, rows[0]])
    data["delta_U"] = (("t", "state"), traj.costate)
    data["delta_U_terminal"] = (("state",), traj.terminal)
    if "alpha_L" in groups:
        data["alpha_U_delayed"] = (("t", "state"), traj.x_delay[:, groups["alpha_U"]])
    coords = {"t": ("t", t), "state": ("state", list(state_labels))}
    stations = getattr(model, "stations", None)
    for name in system.outputs:
        y = traj.output(system, name)
        if y.shape[1] == 1 and stations is None:
            data[name] = (("t",), y[:, 0])
        elif system.output_coords[name] == tuple(state_labels):
            data[name] = (("t", "state"), y)
        else:
            data[name] = (("t", "r", "psi"), y.reshape((t.size,) + stations.shape))
    if stations is not None:
        coords["r"] = ("r", np.asarray(stations.r, dtype=float))
        coords["psi"] = ("psi", np.asarray(stations.psi_deg, dtype=float))
    ds = xr.Dataset(data, coords=coords)
    if stations is not None:
        ds["r"].attrs.update(description="radial station r/R", units="1")
        ds["psi"].attrs.update(description="azimuth of the station in its rotor's frame", units="deg")
    if profiles:
        times = sorted(profiles)
        s = profiles[times[0]][0]
        prof = np.stack([profiles[tp][1] for tp in times])
        ds["delta_profile"] = (("profile_time", "lag", "state"), prof)
        ds = ds.assign_coords(profile_time=("profile_time", np.asarray(times)), lag=("lag", s))
        ds["delta_profile"].attrs["description"] = "co-state profile δ_U(t − lag | t) at each profile time"
        ds["lag"].attrs["description"] = "reverse time s = t − t' behind the profile time (Ωt)"
    for name, desc in _DESCRIPTIONS.items():
        if name in ds:
            ds[name].attrs["description"] = desc
    ds["t"].attrs.update(description="nondimensional time Ωt", units="1")
    for label, val in zip(model.inputs, pitch):
        ds.attrs[label] = float(val)
    ds["pitch"] = (("t", "rotor"), traj.u)
    ds = ds.assign_coords(rotor=("rotor", [lab.removeprefix("theta_") for lab in model.inputs]))
    ds["pitch"].attrs["description"] = "pitch input θ(t) of each rotor (rad; POC: model units)"
    ds.attrs["delay"] = float(system.delay)
    ds.attrs["method"] = traj.method
    ds.attrs["terminal"] = config.solver.terminal
    ds.attrs["kind"] = config.model.kind
    ds.attrs["coaxflow_version"] = __version__
    for key, val in config.as_flat_dict().items():
        ds.attrs[key] = _attr(val)
    ds.attrs["config_json"] = json.dumps(config.model_dump(by_alias=True, mode="json"))
    return ds


def velocity_profile(ds: xr.Dataset, r, psi_deg: float = 0.0) -> xr.Dataset:
    """Velocity components over arbitrary radii ``r`` from a multi-state result (eqs. 4.12-4.17).

    Rebuilds the model from the result's ``config_json`` and applies its shape functions to the
    stored states: ``V_UU = Σ α_U P̄(ν_on)``, ``V_UL = Σ α_L P̄Q̄(off)``, ``V_LL = Σ α_L P̄(ν_on)``,
    ``V_LU = Σ α_U(t−d̄) P̄(ν_on) + Σ δ_U(t−d̄|t) P̄(ν_on*) − Σ δ_U(t|t) P̄Q̄(off*)``.
    Returns a Dataset over (``t``, ``r``) with ``V_UU, V_UL, V_LU, V_LL, V_U, V_L``.
    """
    from coaxflow.config import parse_config
    from coaxflow.models import build_model

    model = build_model(parse_config(json.loads(ds.attrs["config_json"])))
    if not hasattr(model, "velocity_shapes"):
        raise ValueError(f"velocity profiles need a multi-state model, not kind = {ds.attrs.get('kind')!r}")
    r = np.atleast_1d(np.asarray(r, dtype=float))
    if np.any((r < 0) | (r > 1)):
        raise ValueError("r: radial stations must be in [0, 1]")
    on, on_adj, off, off_adj = model.velocity_shapes(r, psi_deg)
    aU, aL = ds.alpha_U.values, ds.alpha_L.values
    out = {
        "V_UU": aU @ on.T,
        "V_UL": aL @ off.T,
        "V_LL": aL @ on.T,
        "V_LU": ds.alpha_U_delayed.values @ on.T + ds.delta_U.values @ on_adj.T - (off_adj @ ds.delta_U_terminal.values)[None, :],
    }
    out["V_U"] = out["V_UU"] + out["V_UL"]
    out["V_L"] = out["V_LL"] + out["V_LU"]
    res = xr.Dataset({k: (("t", "r"), v) for k, v in out.items()}, coords={"t": ds.t.values, "r": r})
    res.attrs["psi_deg"] = float(psi_deg)
    return res
