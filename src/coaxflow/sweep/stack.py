"""Stacking the finished cases of a sweep into one Dataset: swept dimensions first, then each run's own.

Cases on different grids (a sweep of ``solver.dt``, ``output.r``, ...) are first put on the
union of their coordinates.  A case that failed, or did not run, holds NaN (``""`` in text
variables); ``status`` and ``message`` say why.
"""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np
import xarray as xr

from coaxflow._version import __version__
from coaxflow.sweep.case import CaseArrays, decode
from coaxflow.sweep.plan import SweepPlan, is_case_scalar

__all__ = ["stack"]

_DESCRIPTIONS = {
    "theta_U": "trimmed pitch of the upper rotor in each case",
    "theta_L": "trimmed pitch of the lower rotor in each case",
    "delay": "co-state delay d̄ of each case (Ωt)",
}


def _equal(a, b) -> bool:
    """Attribute values equal in type and value (arrays: in shape and every element)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b)
    return type(a) is type(b) and a == b


def _same_coords(cases: list[CaseArrays]) -> bool:
    """Whether every case has the first one's coordinates (names, dims, dtypes and values)."""
    first = cases[0].coords
    for c in cases[1:]:
        if c.coords.keys() != first.keys():
            return False
        for name, (dims, arr, _) in c.coords.items():
            d0, a0, _ = first[name]
            if dims != d0 or arr.shape != a0.shape or arr.dtype != a0.dtype or not np.array_equal(arr, a0):
                return False
    return True


def _as_dataset(c: CaseArrays) -> xr.Dataset:
    return xr.Dataset(
        {n: xr.Variable(d, a, attrs=at) for n, (d, a, at) in c.data.items()},
        coords={n: xr.Variable(d, a, attrs=at) for n, (d, a, at) in c.coords.items()},
    )


def _aligned(cases: dict[int, CaseArrays]) -> dict[int, CaseArrays]:
    """Cases on different grids (e.g. a sweep of ``solver.dt``): put all on the union of the
    coordinates (an outer join; NaN where a case has no value)."""
    out = {}
    for k, al in zip(cases, xr.align(*(_as_dataset(c) for c in cases.values()), join="outer")):
        out[k] = CaseArrays(
            {n: (v.dims, v.values, dict(v.attrs)) for n, v in al.coords.items()},
            {n: (v.dims, v.values, dict(v.attrs)) for n, v in al.data_vars.items()},
            cases[k].attrs,
        )
    return out


def _final_dims(plan: SweepPlan, taken: set[str]) -> tuple[str, ...]:
    """The axes' dimension names, avoiding names the runs themselves use (whole key instead)."""
    dims = []
    for a in plan.axes:
        name = a.dim
        if name in taken:
            name = a.key.replace(".", "_")
        while name in taken or name in dims:
            name += "_sweep"
        dims.append(name)
    return tuple(dims)


def _stacked(name: str, cases: dict[int, CaseArrays], shape: tuple[int, ...], n: int, dims: tuple[str, ...]) -> xr.Variable:
    """One run variable over the swept dimensions, in the dims of its first holder."""
    holders = [k for k in cases if name in cases[k].data]
    vdims, tmpl, vattrs = cases[holders[0]].data[name]
    kind = tmpl.dtype.kind
    if kind in "fc":
        arr = np.full(shape + tmpl.shape, np.nan, dtype=tmpl.dtype)
    elif kind in "US":  # as wide as the longest text of any case
        arr = np.full(shape + tmpl.shape, "", dtype=np.result_type(*(cases[k].data[name][1].dtype for k in holders)))
    elif len(holders) == n:
        arr = np.empty(shape + tmpl.shape, dtype=tmpl.dtype)
    else:  # integers or booleans with holes: NaN needs floats
        arr = np.full(shape + tmpl.shape, np.nan)
    for k in holders:
        d, a, _ = cases[k].data[name]
        if d != vdims:
            a = np.transpose(a, [d.index(x) for x in vdims])
        arr[np.unravel_index(k, shape)] = a
    return xr.Variable(dims + vdims, arr, attrs=dict(vattrs))


def _case_scalars(records: Mapping[int, dict], ok: list[int], shape: tuple[int, ...], dims: tuple[str, ...]) -> dict[str, xr.Variable]:
    """``theta_*`` and ``delay`` over the swept dimensions (NaN where a case has none)."""
    out = {}
    for s in dict.fromkeys(s for k in ok for s in records[k]["scalars"]):
        arr = np.full(shape, np.nan)
        for k in ok:
            arr[np.unravel_index(k, shape)] = records[k]["scalars"].get(s, np.nan)
        attrs = {"description": _DESCRIPTIONS[s]} if s in _DESCRIPTIONS else {}
        out[s] = xr.Variable(dims, arr, attrs=attrs)
    return out


def _status(records: Mapping[int, dict], n: int, shape: tuple[int, ...], dims: tuple[str, ...]) -> dict[str, xr.Variable]:
    status = np.array([records.get(k, {}).get("status", "missing") for k in range(n)], dtype=str).reshape(shape)
    message = np.array([records.get(k, {}).get("message", "not run") for k in range(n)], dtype=object).reshape(shape).astype(str)
    return {
        "status": xr.Variable(dims, status, attrs={"description": "'ok' or 'failed' (then the case's variables are NaN)"}),
        "message": xr.Variable(dims, message, attrs={"description": "why a case failed ('' if it did not)"}),
    }


def _attrs(plan: SweepPlan, cases: dict[int, CaseArrays], n_failed: int) -> dict:
    """The attributes every finished case shares (less its configuration, the swept keys and the
    per-case scalars), then the sweep's own."""
    attrs = {}
    if cases:
        firsts = [c.attrs for c in cases.values()]
        drop = {"config_json", *(a.key for a in plan.axes)}
        for key, val in firsts[0].items():
            if key not in drop and not is_case_scalar(key) and all(key in a and _equal(a[key], val) for a in firsts[1:]):
                attrs[key] = val
    attrs.update(
        {
            "coaxflow_version": __version__,
            "sweep_keys": json.dumps([a.key for a in plan.axes]),
            "sweep_json": json.dumps({a.key: list(a.values) for a in plan.axes}, default=str),
            "base_config_json": json.dumps(plan.base, default=str),
            "sweep_fingerprint": plan.fingerprint,
            "n_cases": len(plan),
            "n_failed": n_failed,
        }
    )
    if plan.reduce_name:
        attrs["reduce"] = plan.reduce_name
    return attrs


def stack(plan: SweepPlan, records: Mapping[int, dict]) -> xr.Dataset:
    """Stack the cases' records (by case index; missing ones count as not run) into one Dataset."""
    shape, n = plan.shape, len(plan)
    ok = [k for k in range(n) if records.get(k, {}).get("status") == "ok"]
    cases = {k: decode(records[k]) for k in ok}
    if len(cases) > 1 and not _same_coords(list(cases.values())):
        cases = _aligned(cases)
    names: dict[str, None] = {}
    taken: set[str] = set()
    for c in cases.values():
        names.update(dict.fromkeys(c.data))
        taken.update(c.data, c.coords, *(d for d, _, _ in c.data.values()))
    dims = _final_dims(plan, taken)
    coords = {d: xr.Variable((d,), a.labels, attrs={"sweep_key": a.key}) for d, a in zip(dims, plan.axes)}
    if cases:
        for name, (d, arr, at) in next(iter(cases.values())).coords.items():
            coords[name] = xr.Variable(d, arr, attrs=at)
    data = {name: _stacked(name, cases, shape, n, dims) for name in names}
    data.update(_case_scalars(records, ok, shape, dims))
    data.update(_status(records, n, shape, dims))
    n_failed = int(np.sum(data["status"].values != "ok"))
    return xr.Dataset(data, coords=coords, attrs=_attrs(plan, cases, n_failed))
