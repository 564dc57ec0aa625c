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
from coaxflow.dimensional import RotorScale, add_dimensional
from coaxflow.performance import PERFORMANCE_VARIABLES, has_blade_elements, trajectory_performance
from coaxflow.solvers._history import History
from coaxflow.solvers.march import BackwardMarch
from coaxflow.solvers.trajectory import Trajectory
from coaxflow.system import DelaySystem

__all__ = ["to_dataset", "costate_profile", "velocity_profile", "result_config", "stamp", "to_table", "table_rows", "REFERENCE",
           "CONVENTIONS"]

#: The dissertation behind the model (the ``references`` attribute of every result).
REFERENCE = (
    "C. Seidel, Coupled Inflow and Structural Dynamics of Rotors with Time Delays and Adjoint Variables, "
    "PhD dissertation, Washington University in St. Louis, 2020"
)
#: Conventions the result follows (CF for variables and units, ACDD for the global attributes).
CONVENTIONS = "CF-1.10, ACDD-1.3"


def _describe(name: str, roles, pitch_units: str = "rad") -> tuple[str, str]:
    """(long_name, units) of a result variable named with the model's role letters.

    Units are UDUNITS strings (CF): ``"1"`` for the nondimensional quantities — velocities are per
    ΩR, loads per ρΩ²R², time Ωt is the rotor azimuth in rad — ``"rad"`` for angles.
    """
    from coaxflow.models.base import ROLE_NAMES

    up = roles[0]
    low = roles[1] if len(roles) > 1 else None
    rn = lambda r: ROLE_NAMES.get(r, r)  # noqa: E731
    base, _, suffix = name.partition("_")
    if name == f"alpha_{up}_delayed":
        return f"{rn(up)} inflow states delayed by the convection time, α(t − d̄)", "1"
    if name == f"delta_{up}":
        return f"{rn(up)} co-states δ(t − d̄ | t) felt by the {rn(low) if low else 'flow below'}", "1"
    if name == f"delta_{up}_terminal":
        return f"{rn(up)} co-state terminal value δ(t | t)", "1"
    if base == "alpha":
        return f"{rn(suffix)} inflow states α", "1"
    if base == "V" and len(suffix) == 1:
        return f"induced velocity on the {rn(suffix)} disk, V/ΩR", "1"
    if base == "V" and len(suffix) == 2:
        return f"velocity on the {rn(suffix[0])} disk due to the {rn(suffix[1])}, V/ΩR", "1"
    if name == "V_below":
        return "velocity at depth d below the rotor by the adjoint theorem, V/ΩR", "1"
    if base == "tau":
        return f"{rn(suffix)} pressure coefficients (loads) τ, per ρΩ²R²", "1"
    if name.startswith("C_T_"):
        return f"{rn(name[4:])} thrust coefficient C_T", "1"
    if name in PERFORMANCE_VARIABLES:  # the system's totals
        return PERFORMANCE_VARIABLES[name], "1"
    stem, _, role = name.rpartition("_")
    if f"{stem}_{{}}" in PERFORMANCE_VARIABLES and role in roles:  # C_Q_X, C_Qi_X, C_Q0_X, FM_X
        return PERFORMANCE_VARIABLES[f"{stem}_{{}}"].format(rn(role)), "1"
    if base == "F":
        return f"{rn(suffix)} lift F (scaled model units)", "1"
    if base == "b" and suffix[:3] in ("1c_", "1s_"):
        return f"{rn(suffix[3:])} first-harmonic flapping b_{suffix[:2]} (fixed-frame multiblade coordinate)", "rad"
    if base == "b":
        return f"{rn(suffix)} blade flapping angle b", "rad"
    if base == "bdot":
        return f"{rn(suffix)} blade flapping rate db/d(Ωt)", "1"
    if base == "flap":
        return f"{rn(suffix)} flapping angles in multiblade coordinates", "rad"
    if base == "flaprate":
        return f"{rn(suffix)} flapping rates in multiblade coordinates, d/d(Ωt)", "1"
    if name == "pitch":
        if pitch_units == "rad":
            return "collective pitch input θ(t) of each rotor", "rad"
        return "collective pitch input θ(t) of each rotor (scaled model units)", "1"
    if name in ("pitch_1c", "pitch_1s"):
        return f"cyclic pitch input θ_{name[-2:]} of each rotor (its own azimuth)", "rad"
    if name == "delta_profile":
        return f"co-state profile δ_{up}(t − lag | t) at each profile time", "1"
    return name, "1"


#: long_name and units of the coordinates (label coordinates are strings and carry no units).
_COORDS = {
    "t": ("time Ωt (rotor azimuth)", "rad"),
    "r": ("radial station r/R", "1"),
    "psi": ("azimuth of the station in the fixed frame", "degree"),
    "state": ("inflow-state label: c{m}_{n} cosine, s{m}_{n} sine (multi-state); n1_m0 (proof of concept)", None),
    "rotor": ("rotor: upstream first", None),
    "blade": ("blade label", None),
    "mode": ("multiblade coordinate: 0 collective, kc/ks cyclic, d differential", None),
    "profile_time": ("time Ωt at which the co-state profile is taken", "rad"),
    "lag": ("reverse time s = t − t' behind the profile time, Ω·s", "rad"),
}


def _attr(v):
    """A config value as a netCDF attribute: booleans as CF integer flags (int8 1/0, netCDF has no
    boolean type; :func:`_flag_attrs` names them with ``flag_values``/``flag_meanings``), lists as arrays;
    None has no attribute at all (see ``config_json``)."""
    if isinstance(v, bool):
        return np.int8(v)
    if isinstance(v, (list, tuple)):
        if all(isinstance(x, bool) for x in v):
            return np.asarray(v, dtype=np.int8)
        return np.asarray(v, dtype=float)
    return v


def _flag_attrs(keys: list[str]) -> dict:
    """The CF flag description of the boolean attributes ``keys`` (0 false, 1 true): ``flag_attributes``
    names them, ``flag_values`` and ``flag_meanings`` say what their values mean."""
    if not keys:
        return {}
    return {"flag_attributes": " ".join(keys), "flag_values": np.array([0, 1], dtype=np.int8), "flag_meanings": "false true"}


def result_config(ds: xr.Dataset):
    """The validated :class:`~coaxflow.config.Config` a result was run with (from ``config_json``).

    Raises :class:`~coaxflow.config.ConfigError` (one line) when the attribute is missing, is not
    JSON, or is not a valid configuration.
    """
    from coaxflow.config import ConfigError, parse_config

    raw = ds.attrs.get("config_json")
    if raw is None:
        raise ConfigError("config_json: the result has no config_json attribute (not written by coaxflow run?)")
    try:
        data = json.loads(raw)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"config_json: the result's config_json is not valid JSON ({err})") from None
    try:
        return parse_config(data)
    except ConfigError as err:
        raise ConfigError(f"config_json: the result's configuration is not valid: {err}") from None


def _global_attrs(config, model, method: str, t_end: float) -> dict:
    """The CF/ACDD global attributes of a result that depend on the run only (no clock: the same
    config gives an identical Dataset; :func:`stamp` adds the creation time when it is written)."""
    kind = model.kind
    what = model.description or kind
    return {
        "Conventions": CONVENTIONS,
        "title": f"coaxflow run: {what}, spacing d = {config.model.spacing:g}, {config.trim.mode} trim",
        "summary": (
            "Coupled finite-state inflow (and blade flapping) of two rotors on one axis, the flow below the upper "
            "rotor from its adjoint co-states over the convection delay; nondimensional (lengths per R, velocities "
            "per ΩR, time Ωt)."
        ),
        "keywords": "rotor inflow, coaxial rotor, finite-state inflow, adjoint theorem, time delay, blade flapping",
        "history": f"coaxflow {__version__}: run of kind {kind}, method {method}, t = 0 to {t_end:g}",
        "source": f"coaxflow {__version__}",
        "references": REFERENCE,
        "product_version": __version__,
    }


def stamp(ds: xr.Dataset, command: str | None = None) -> xr.Dataset:
    """Add the creation time to a result about to be written (in place; returns ``ds``).

    Sets ``date_created`` (ISO 8601, UTC) and prefixes ``history`` with the time and ``command``
    (CF: a time-stamped line per process).  ``coaxflow run`` does this when it writes its file;
    :func:`coaxflow.run` itself leaves the clock out, so one config always gives an identical Dataset.
    """
    import datetime

    now = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")
    base = ds.attrs.get("history", "")
    ds.attrs["date_created"] = now
    ds.attrs["history"] = f"{now} {command}: {base}" if command else f"{now} {base}"
    return ds


def state_derivatives(system: DelaySystem, traj: Trajectory, chunk: int = 2048) -> np.ndarray:
    """ẋ at the nodes (right limits) from the state equation: A x + A_d x(t−d̄) + E c + E_T δ_T + B u."""
    if traj.xdot is not None:
        return traj.xdot
    out = np.empty_like(traj.x)
    for a in range(0, traj.t.size, chunk):
        sl = slice(a, a + chunk)
        t = traj.t[sl]
        mv = lambda name, v: np.einsum("tij,tj->ti", system.block(name, t), v) if system.periodic.get(name) else v @ system.block_mean(name).T  # noqa: E731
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
    group_coords = model.state_group_coords()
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
    if has_blade_elements(model):  # torque, power and figure of merit: quadratic, so computed here
        for name, y in trajectory_performance(model, system, traj).items():
            data[name] = (("t",), y)
    if stations is not None:
        coords["r"] = ("r", np.asarray(stations.r, dtype=float))
        coords["psi"] = ("psi", np.asarray(stations.psi_deg, dtype=float))
    ds = xr.Dataset(data, coords=coords)
    if profiles:
        times = sorted(profiles)
        s = profiles[times[0]][0]
        prof = np.stack([profiles[tp][1] for tp in times])
        ds["delta_profile"] = (("profile_time", "lag", "state"), prof)
        ds = ds.assign_coords(profile_time=("profile_time", np.asarray(times)), lag=("lag", s))
    for label, val in zip(model.inputs, pitch):
        ds.attrs[label] = float(val)
        if roles != ("U", "L")[: len(roles)]:  # e.g. wind turbines: theta_F, theta_T as well
            ds.attrs[f"theta_{roles[model.inputs.index(label)]}"] = float(val)
    n_c = min(len(model.inputs), len(roles))  # the collective of each rotor
    ds["pitch"] = (("t", "rotor"), traj.u[:, :n_c])
    ds = ds.assign_coords(rotor=("rotor", list(roles[:n_c])))
    for part in ("1c", "1s"):  # cyclic pitch inputs, when the system has them
        cols = [system.input_labels.index(f"theta_{part}_{X}") for X in ("U", "L") if f"theta_{part}_{X}" in system.input_labels]
        if len(cols) == n_c:
            ds[f"pitch_{part}"] = (("t", "rotor"), traj.u[:, cols])
    pitch_units = model.pitch_units
    for name in ds.data_vars:
        long_name, units = _describe(name, roles, pitch_units)
        ds[name].attrs.update(long_name=long_name, units=units)
    for name in ds.coords:
        long_name, units = _COORDS.get(name, (name, None))
        ds[name].attrs.update(long_name=long_name)
        if units is not None:
            ds[name].attrs["units"] = units
    ds.attrs.update(_global_attrs(config, model, traj.method, float(t[-1])))
    ds.attrs["delay"] = float(system.delay)
    flow = getattr(model, "freestream", None)
    if hasattr(flow, "report"):  # freestream = "momentum": the solved mass flow of each rotor (per ΩR)
        ds.attrs["mass_flow"] = json.dumps(flow.report(roles))
    ds.attrs["method"] = traj.method
    ds.attrs["terminal"] = config.solver.terminal
    ds.attrs["kind"] = config.model.kind
    ds.attrs["roles"] = "".join(roles)
    ds.attrs["coaxflow_version"] = __version__
    flags = []
    for key, val in config.as_flat_dict().items():
        if val is not None:  # netCDF attributes cannot hold None: absent means "not set" (config_json has null)
            ds.attrs[key] = _attr(val)
            if isinstance(val, bool) or (isinstance(val, (list, tuple)) and val and all(isinstance(x, bool) for x in val)):
                flags.append(key)
    ds.attrs.update(_flag_attrs(flags))
    ds.attrs["config_json"] = json.dumps(config.model_dump(by_alias=True, mode="json"))
    ds.attrs.update(step_attrs(config.solver))
    scale = RotorScale.from_config(config.rotor)
    return ds if scale is None else add_dimensional(ds, scale)


def step_attrs(solver) -> dict:
    """The attributes that say how the run's grid met the file's ``[solver]`` table: ``step_rule``
    always; ``dt_requested`` and ``t_end_requested`` (the file's ``solver.dt``, ``solver.t_end``) when either was moved
    (:class:`~coaxflow.config.StepAdjustedWarning`)."""
    requested = solver.requested
    if requested is None:
        return {"step_rule": "solver.dt and solver.t_end as given (t_end a whole number of steps)"}
    dt0, t0 = requested
    rule = []
    if solver.dt != dt0:
        rule.append("dt: the nearest step that divides the period of the periodic coefficients")
    if solver.t_end != t0:
        rule.append("t_end: the grid node nearest to the requested t_end (within half a step)")
    return {"step_rule": "; ".join(rule), "dt_requested": float(dt0), "t_end_requested": float(t0)}


def velocity_profile(ds: xr.Dataset, r, psi_deg: float = 0.0) -> xr.Dataset:
    """Velocity components over arbitrary radii ``r`` from a multi-state result (eqs. 4.12-4.17, 5.27-5.30).

    Rebuilds the model from the result's ``config_json`` and applies its velocity maps
    (:meth:`~coaxflow.models.base.RotorModel.velocity_maps`) to the stored states, delayed states
    and co-states.  Returns a Dataset over (``t``, ``r``) with ``V_UU, V_UL, V_LU, V_LL, V_U, V_L``
    (the model's role letters) at azimuth ``psi_deg`` (deg).
    """
    from coaxflow.models import build_model

    model = build_model(result_config(ds))
    r = np.atleast_1d(np.asarray(r, dtype=float))
    maps = model.velocity_maps(r, float(psi_deg))
    out = maps.evaluate({name: ds[name].values for name in maps.signals})
    res = xr.Dataset({k: (("t", "r"), v) for k, v in out.items()}, coords={"t": ds.t.values, "r": r})
    res.attrs["psi_deg"] = float(psi_deg)
    return res


#: Column order of :func:`to_table` for the dimensions it knows (others follow, then ``value``).
TABLE_DIMS = ("t", "profile_time", "lag", "state", "rotor", "blade", "mode", "r", "psi")


def _table_vars(ds: xr.Dataset, variables=None) -> list[str]:
    names = list(ds.data_vars) if not variables else list(variables)
    missing = [n for n in names if n not in ds.data_vars]
    if missing:
        raise KeyError(f"no variable {', '.join(missing)} in the result; it has {', '.join(ds.data_vars)}")
    return names


def table_rows(ds: xr.Dataset, variables=None) -> int:
    """Rows :func:`to_table` would give (one per value)."""
    return int(sum(ds[n].size for n in _table_vars(ds, variables)))


def to_table(ds: xr.Dataset, variables=None):
    """A tidy (long) :class:`pandas.DataFrame` of a result: one row per value.

    Columns: ``variable``, one column per dimension of the result (``t``, ``state``, ``r``,
    ``psi``, …, and a sweep's own dimensions; empty where a variable does not have that dimension),
    ``value``, ``text`` (only when there are string variables, e.g. a sweep's ``status``: their
    value is empty) and ``units``.
    ``variables`` picks some variables (default: all).  ``df.attrs`` holds the result's attributes.
    """
    import pandas as pd

    names = _table_vars(ds, variables)
    dims = [d for d in TABLE_DIMS if any(d in ds[n].dims for n in names)]
    dims += sorted({d for n in names for d in ds[n].dims} - set(dims))
    frames = []
    for name in names:
        da = ds[name]
        grids = np.meshgrid(*[ds[d].values for d in da.dims], indexing="ij") if da.ndim else []
        frame = pd.DataFrame({d: g.reshape(-1) for d, g in zip(da.dims, grids)}, index=range(int(da.size)))
        values = np.asarray(da.values).reshape(-1)
        if values.dtype.kind in "OUS":  # labels (a sweep's status and message): in the text column
            frame["value"] = np.nan
            frame["text"] = values.astype(str)
        else:
            frame["value"] = values.astype(float)
        frame.insert(0, "variable", name)
        frame["units"] = da.attrs.get("units", "")
        frames.append(frame)
    df = pd.concat(frames, ignore_index=True, sort=False)
    for d in dims:
        if d not in df:
            df[d] = np.nan
    text = ["text"] if "text" in df else []
    df = df[["variable", *dims, "value", *text, "units"]]
    df["variable"] = df["variable"].astype("category")
    df["units"] = df["units"].astype("category")
    for d in dims:
        if pd.api.types.is_string_dtype(df[d].dtype):  # label columns: object (pandas 2) or str (pandas 3)
            df[d] = df[d].astype("category")
    df.attrs = {k: (v.tolist() if isinstance(v, np.ndarray) else v.item() if isinstance(v, np.generic) else v) for k, v in ds.attrs.items()}
    return df
