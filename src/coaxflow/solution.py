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

def _describe(name: str, roles) -> tuple[str, str]:
    """(long_name, units) of a result variable named with the model's role letters."""
    from coaxflow.models.base import ROLE_NAMES

    up = roles[0]
    low = roles[1] if len(roles) > 1 else None
    rn = lambda r: ROLE_NAMES.get(r, r)  # noqa: E731
    base, _, suffix = name.partition("_")
    if name == f"alpha_{up}_delayed":
        return f"{rn(up)} inflow states delayed, alpha(t - d)", "1"
    if name == f"delta_{up}":
        return f"{rn(up)} co-states delta(t - d | t) felt by the {rn(low) if low else 'flow below'}", "1"
    if name == f"delta_{up}_terminal":
        return f"{rn(up)} co-state terminal value delta(t | t)", "1"
    if base == "alpha":
        return f"{rn(suffix)} inflow states", "1"
    if base == "V" and len(suffix) == 1:
        return f"induced velocity on the {rn(suffix)} disk", "1 (per OmegaR)"
    if base == "V" and len(suffix) == 2:
        return f"velocity on the {rn(suffix[0])} disk due to the {rn(suffix[1])}", "1 (per OmegaR)"
    if name == "V_below":
        return "velocity at depth d below the rotor, by the adjoint theorem", "1 (per OmegaR)"
    if base == "tau":
        return f"{rn(suffix)} pressure coefficients (loads)", "1"
    if name.startswith("C_T_"):
        return f"{rn(name[4:])} thrust coefficient", "1"
    if base == "F":
        return f"{rn(suffix)} lift (model units)", "1"
    if base == "b":
        return f"{rn(suffix)} blade flapping angle", "rad"
    if base == "bdot":
        return f"{rn(suffix)} blade flapping rate db/dOmegat", "rad"
    if base == "flap":
        return f"{rn(suffix)} flapping in multiblade coordinates", "rad"
    if base == "flaprate":
        return f"{rn(suffix)} flapping rate in multiblade coordinates", "rad"
    return name, "1"


def state_derivatives(system: DelaySystem, traj: Trajectory, chunk: int = 2048) -> np.ndarray:
    """ẋ at the nodes (right limits) from the state equation: A x + A_d x(t−d̄) + E c + E_T δ_T + B u."""
    if traj.xdot is not None:
        return traj.xdot
    out = np.empty_like(traj.x)
    for a in range(0, traj.t.size, chunk):
        sl = slice(a, a + chunk)
        t = traj.t[sl]
        mv = lambda name, v: np.einsum("tij,tj->ti", system.block(name, t), v) if system.periodic.get(name) else v @ system._block_mean(name).T  # noqa: E731
        out[sl] = (mv("A", traj.x[sl]) + mv("A_delay", traj.x_delay[sl]) + mv("E_costate", traj.costate[sl])
                   + mv("E_terminal", np.broadcast_to(traj.terminal, (t.size, traj.terminal.size))) + mv("B", traj.u[sl]))  # fmt: skip
    return out


def _history_from(system: DelaySystem, traj: Trajectory) -> History:
    h = History(traj.x.shape[1], traj.t[1] - traj.t[0], traj.t.size)
    h.x[:] = traj.x
    h.xdot[:] = state_derivatives(system, traj)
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
    bm = BackwardMarch(system, traj.terminal, inputs, dt)
    return bm.profile(t, _history_from(system, traj), span)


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
    profiles: dict[float, tuple[np.ndarray, np.ndarray]] | None = None,
) -> xr.Dataset:
    """Label a trajectory as the result Dataset (schema in docs/results.md).

    Every per-kind choice comes from the model: its role letters name the variables, its
    ``state_groups()`` and ``output_dims()`` say which dimensions each one has.
    """
    t = traj.t
    roles = tuple(model.roles)
    up = roles[0]
    state_labels = tuple(model.state_labels)
    data = {}
    group_coords = getattr(model, "state_group_coords", dict)()
    groups = model.state_groups()
    for name, rows in groups.items():
        if name.startswith("alpha"):
            data[name] = (("t", "state"), traj.x[:, rows])
        elif name in group_coords:
            data[name] = (("t", group_coords[name][0]), traj.x[:, rows])
        else:
            data[name] = (("t",), traj.x[:, rows[0]])
    data[f"delta_{up}"] = (("t", "state"), traj.costate)
    data[f"delta_{up}_terminal"] = (("state",), traj.terminal)
    if len(roles) > 1:
        data[f"alpha_{up}_delayed"] = (("t", "state"), traj.x_delay[:, groups[f"alpha_{up}"]])
    coords = {"t": ("t", t), "state": ("state", list(state_labels))}
    for dim, labels in group_coords.values():
        coords[dim] = (dim, list(labels))
    stations = model.stations
    dims = model.output_dims()
    for name in system.outputs:
        y = traj.output(system, name)
        od = dims.get(name, ())
        if od == ("r", "psi"):
            data[name] = (("t", "r", "psi"), y.reshape((t.size,) + stations.shape))
        elif od:
            data[name] = (("t",) + od, y)
            for dim, labels in zip(od, (system.output_coords[name],)):
                if dim != "state" and dim not in coords:
                    coords[dim] = (dim, list(labels))
        else:
            data[name] = (("t",), y[:, 0])
    if stations is not None:
        coords["r"] = ("r", np.asarray(stations.r, dtype=float))
        coords["psi"] = ("psi", np.asarray(stations.psi_deg, dtype=float))
    ds = xr.Dataset(data, coords=coords)
    if stations is not None:
        ds["r"].attrs.update(long_name="radial station r/R", units="1")
        ds["psi"].attrs.update(long_name="azimuth of the station in the fixed frame", units="degree")
    if profiles:
        times = sorted(profiles)
        s = profiles[times[0]][0]
        prof = np.stack([profiles[tp][1] for tp in times])
        ds["delta_profile"] = (("profile_time", "lag", "state"), prof)
        ds = ds.assign_coords(profile_time=("profile_time", np.asarray(times)), lag=("lag", s))
        ds["delta_profile"].attrs.update(long_name=f"co-state profile delta_{up}(t - lag | t) at each profile time", units="1")
        ds["lag"].attrs.update(long_name="reverse time s = t - t' behind the profile time", units="1 (Omegat)")
    for name in ds.data_vars:
        long_name, units = _describe(name, roles)
        ds[name].attrs.update(long_name=long_name, units=units)
    ds["t"].attrs.update(long_name="nondimensional time Omega t", units="1 (rad of rotor azimuth)")
    for label, val in zip(model.inputs, pitch):
        ds.attrs[label] = float(val)
        if roles != ("U", "L")[: len(roles)]:  # e.g. wind turbines: theta_F, theta_T as well
            ds.attrs[f"theta_{roles[model.inputs.index(label)]}"] = float(val)
    n_c = len(model.inputs)
    ds["pitch"] = (("t", "rotor"), traj.u[:, :n_c])
    ds = ds.assign_coords(rotor=("rotor", list(roles[:n_c])))
    ds["pitch"].attrs.update(long_name="collective pitch input theta(t) of each rotor", units="rad")
    ds.attrs["delay"] = float(system.delay)
    ds.attrs["method"] = traj.method
    ds.attrs["terminal"] = config.solver.terminal
    ds.attrs["kind"] = config.model.kind
    ds.attrs["roles"] = "".join(roles)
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
    U, L = model.roles
    on, on_adj, off, off_adj = model.velocity_shapes(r, psi_deg)
    aU, aL = ds[f"alpha_{U}"].values, ds[f"alpha_{L}"].values
    out = {  # Eqs. (4.12)-(4.17), (5.27)-(5.30)
        f"V_{U}{U}": aU @ on.T,
        f"V_{U}{L}": aL @ off.T,
        f"V_{L}{L}": aL @ on.T,
        f"V_{L}{U}": ds[f"alpha_{U}_delayed"].values @ on.T + ds[f"delta_{U}"].values @ on_adj.T
        - (off_adj @ ds[f"delta_{U}_terminal"].values)[None, :],
    }
    out[f"V_{U}"] = out[f"V_{U}{U}"] + out[f"V_{U}{L}"]
    out[f"V_{L}"] = out[f"V_{L}{L}"] + out[f"V_{L}{U}"]
    res = xr.Dataset({k: (("t", "r"), v) for k, v in out.items()}, coords={"t": ds.t.values, "r": r})
    res.attrs["psi_deg"] = float(psi_deg)
    return res
