"""One case of a sweep: how it is evaluated, and its compact record.

:func:`evaluate_case` is the one place a case becomes a Dataset: the sweep's workers
(:func:`run_case`) and :func:`coaxflow.dataset.sample_cases` both call it.  A case is a plain
:func:`coaxflow.simulation.run` of its configuration, reduced by the sweep's ``reduce`` if one is
given; a reduction that knows a cheaper way to its numbers derives from :class:`CaseReduction`
and is asked for them directly (e.g. the periodic steady state of the Chapter 7 dataset, with no
transient marched).

A finished case travels back from a worker, and is checkpointed, as a *record*: a dict with
``index``, ``status`` (``"ok"`` or ``"failed"``), ``message`` and ``seconds``, and for an ``ok``
case ``scalars`` (``theta_*`` and ``delay``), ``meta`` (JSON text of the variables' names, dims
and attributes) and ``arrays`` (``{"v0": ndarray, ...}``; no pickles, loads with
``allow_pickle=False``).  :func:`decode` turns a record back into plain arrays for stacking.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import xarray as xr

from coaxflow.blas import one_blas_thread  # as in the sweep's workers: the same numbers to the last bit
from coaxflow.config import Config
from coaxflow.simulation import run
from coaxflow.sweep.plan import is_case_scalar

__all__ = ["CaseReduction", "CaseArrays", "evaluate_case", "run_case", "one_blas_thread", "failed_record", "encode", "decode", "one_line"]


class CaseReduction:
    """A per-case reduction that evaluates its case itself instead of reducing a run.

    Subclasses implement :meth:`case`; the sweep then never runs the case's configuration, it asks
    the reduction for the case's Dataset.  :meth:`__call__` reduces a run's Dataset to the same
    variables, so the reduction can still be applied to a run.  The per-case ``theta_*`` and
    ``delay`` are read from the attributes of what :meth:`case` returns.
    """

    def case(self, config: Config) -> xr.Dataset:
        """The case's reduced Dataset, computed from its validated configuration."""
        raise NotImplementedError

    def __call__(self, ds: xr.Dataset) -> xr.Dataset:
        """The same reduction of a run's Dataset."""
        raise NotImplementedError


def _scalars(ds: xr.Dataset) -> dict[str, float]:
    return {n: float(v) for n, v in ds.attrs.items() if is_case_scalar(n) and isinstance(v, (int, float, np.number))}


def evaluate_case(config: Config, reduce: Callable[[xr.Dataset], xr.Dataset] | None = None) -> tuple[xr.Dataset, dict[str, float]]:
    """The Dataset of one case and its per-case scalars (``theta_*``, ``delay``).

    ``reduce``: ``None`` (the run itself), a function of a run's Dataset (applied after the
    scalars are taken), or a :class:`CaseReduction` (asked for the case directly).  Raises what
    the run raises, and :class:`TypeError` if ``reduce`` does not return a Dataset.
    """
    if isinstance(reduce, CaseReduction):
        ds = reduce.case(config)
        return ds, _scalars(ds)
    ds = run(config)
    scalars = _scalars(ds)
    if reduce is not None:
        ds = reduce(ds)
        if not isinstance(ds, xr.Dataset):
            raise TypeError(f"reduce returned {type(ds).__name__}, not an xarray.Dataset")
    return ds, scalars


def one_line(err: BaseException) -> str:
    """An exception as one line: its type and its message with the white space folded."""
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def failed_record(k: int, message: str, seconds: float | None = None) -> dict:
    """The record of case ``k`` that did not finish (``message`` says why)."""
    rec = {"index": k, "status": "failed", "message": message}
    if seconds is not None:
        rec["seconds"] = seconds
    return rec


def run_case(k: int, config: Config, reduce: Callable | None) -> dict:
    """Run case ``k``; a failure becomes a record with ``status = "failed"`` and a one-line message."""
    t0 = time.perf_counter()
    try:
        ds, scalars = evaluate_case(config, reduce)
        meta, arrays = encode(ds)
    except Exception as err:  # noqa: BLE001 - a failing case is recorded and the sweep goes on
        return failed_record(k, one_line(err), time.perf_counter() - t0)
    return {"index": k, "status": "ok", "message": "", "scalars": scalars, "meta": meta, "arrays": arrays, "seconds": time.perf_counter() - t0}


def _json_attr(v):
    if isinstance(v, np.ndarray):
        return {"__ndarray__": v.tolist(), "dtype": v.dtype.str}
    if isinstance(v, np.generic):
        return v.item()
    return v


def _unjson_attr(v):
    if isinstance(v, dict) and "__ndarray__" in v:
        return np.array(v["__ndarray__"], dtype=np.dtype(v["dtype"]))
    return v


def encode(ds: xr.Dataset) -> tuple[str, dict[str, np.ndarray]]:
    """A Dataset as JSON metadata plus plain arrays (no pickles; loads with ``allow_pickle=False``)."""
    arrays, variables = {}, []
    for i, (name, var) in enumerate(ds.variables.items()):
        a = np.asarray(var.values)
        if a.dtype == object:
            a = a.astype(str)
        key = f"v{i}"
        arrays[key] = a
        variables.append(
            {"name": name, "dims": list(var.dims), "coord": name in ds.coords, "key": key, "attrs": {k: _json_attr(x) for k, x in var.attrs.items()}}
        )
    meta = {"variables": variables, "attrs": {k: _json_attr(x) for k, x in ds.attrs.items()}}
    return json.dumps(meta), arrays


@dataclass
class CaseArrays:
    """One finished case as plain arrays: ``{name: (dims, array, attrs)}`` for coords and data."""

    coords: dict
    data: dict
    attrs: dict


def decode(rec: dict) -> CaseArrays:
    """The arrays of an ``ok`` record (what :func:`encode` made of the case's Dataset)."""
    m = json.loads(rec["meta"])
    coords, data = {}, {}
    for v in m["variables"]:
        item = (tuple(v["dims"]), rec["arrays"][v["key"]], {k: _unjson_attr(x) for k, x in v["attrs"].items()})
        (coords if v["coord"] else data)[v["name"]] = item
    return CaseArrays(coords, data, {k: _unjson_attr(x) for k, x in m["attrs"].items()})
