"""Parameter sweeps: many runs of one configuration, stacked into one :class:`xarray.Dataset`.

A sweep is a base run configuration plus *axes*, dotted keys mapped to lists of values
(``{"model.spacing": [0.5, 1.0, 2.0], "model.sigma": [0.08, 0.12]}``).  The cases are the
product of the lists, in C order (the last axis varies fastest); each case is the base
configuration with that case's values put in, validated with :func:`coaxflow.config.parse_config`,
and run by :func:`coaxflow.simulation.run`.

The result holds every run variable stacked along one dimension per axis, named after the key's
last part (``model.spacing`` → ``spacing``), then the run's own dimensions (``t``, ``r``, ...);
the trimmed pitch ``theta_U``/``theta_L`` and the delay ``delay`` of each case; ``status``
(``"ok"`` or ``"failed"``) and ``message`` per case.  Failed cases hold NaN.

Execution (see ``docs/sweeps.md``): local worker processes by default; a Dask distributed
scheduler when ``scheduler`` is given (dask is imported only then).  Cases go to the workers in
batches; a worker process lives for the whole sweep, so imports, compiled kernels and matrix
caches are paid once per worker.  With ``checkpoint`` (a directory), every finished case is saved
at once as one small file, written atomically, and ``resume=True`` picks up where a killed sweep
stopped.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import itertools
import json
import math
import os
import re
import sys
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from coaxflow._io import atomic_path
from coaxflow._version import __version__
from coaxflow.config import Config, ConfigError, parse_config, read_toml

__all__ = ["sweep", "load_sweep", "plan_sweep", "SweepPlan", "Axis", "CheckpointError", "CHECKPOINT_FORMAT"]

#: Version of the checkpoint layout (part of every sweep's fingerprint).
CHECKPOINT_FORMAT = 1

_ROLES = ("U", "L", "F", "T")

#: Names a swept dimension does not take (the runs' dimensions and variables, the per-case
#: variables): an axis whose last part is one of them, or the name of a variable or coordinate
#: of its runs, is named after its whole key instead (``trim.theta_U`` → ``trim_theta_U``).
RESERVED_NAMES = frozenset(
    {"t", "state", "r", "psi", "rotor", "profile_time", "lag", "blade", "mode", "case",
     "status", "message", "delay", "pitch", "delta_profile", "V_below"}
    | {f"{v}_{role}" for role in _ROLES
       for v in ("theta", "alpha", "beta", "delta", "epsilon", "V", "b", "bdot", "flap", "flaprate", "tau", "F", "C_T")}
    | {f"{v}_{role}{end}" for role in _ROLES for v in ("alpha", "beta", "delta", "epsilon") for end in ("_terminal", "_delayed")}
    | {f"V_{a}{b}" for a in _ROLES for b in _ROLES}
)  # fmt: skip


def _case_scalar(name: str) -> bool:
    """Per-case numbers taken from each run's attributes: the trimmed pitch ``theta_*`` and ``delay``."""
    return name == "delay" or re.fullmatch(r"theta_[A-Z]", name) is not None


_CASE_FILE = re.compile(r"^case-(\d+)\.npz$")


class CheckpointError(ConfigError):
    """A checkpoint directory that cannot be used for this sweep (one line, names the directory)."""


# --------------------------------------------------------------------------------------------
# The plan: axes, validated case configurations, fingerprint
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Axis:
    """One swept key: its dotted ``key``, dimension name ``dim``, TOML ``values``, coordinate ``labels``."""

    key: str
    dim: str
    values: tuple
    labels: np.ndarray = field(compare=False, repr=False)


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: the base mapping, the axes and one validated :class:`Config` per case."""

    base: dict
    axes: tuple[Axis, ...]
    configs: tuple[Config, ...]
    fingerprint: str
    reduce_name: str | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a.values) for a in self.axes)

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(a.dim for a in self.axes)

    def __len__(self) -> int:
        return len(self.configs)

    def overrides(self, k: int) -> dict[str, Any]:
        """The values that case ``k`` puts into the base configuration, by dotted key."""
        idx = np.unravel_index(k, self.shape)
        return {a.key: a.values[i] for a, i in zip(self.axes, idx)}

    def label(self, k: int) -> str:
        """Case ``k`` as ``key=value, ...`` (for messages)."""
        return ", ".join(f"{key}={_short(v)}" for key, v in self.overrides(k).items())


def _short(v) -> str:
    return json.dumps(v, ensure_ascii=False) if isinstance(v, (list, dict, str)) else repr(v)


def _flatten_axes(table: Mapping, prefix: str = "") -> dict[str, Any]:
    """``[sweep]`` keys as dotted keys: TOML's unquoted ``model.spacing = [...]`` is a nested table."""
    out = {}
    for key, val in table.items():
        name = f"{prefix}{key}"
        if isinstance(val, Mapping):
            if not val:
                raise ConfigError(f"sweep.{name}: empty table; give a list of values")
            out.update(_flatten_axes(val, f"{name}."))
        else:
            out[name] = val
    return out


def load_sweep(path: str | Path) -> tuple[dict, dict[str, list]]:
    """Read a sweep file: an ordinary run configuration plus a ``[sweep]`` table.

    Returns ``(base, axes)``: the configuration mapping without ``[sweep]``, and the dotted keys
    with their lists.  Only the file is read here; :func:`plan_sweep` validates the cases.
    """
    path = Path(path)
    data = read_toml(path, "sweep file")  # one reader for every TOML file: encoding, size, syntax
    if "sweep" not in data:
        raise ConfigError(f"sweep: {path} has no [sweep] table of dotted keys and lists, e.g. \"model.spacing\" = [0.5, 1.0]")
    table = data.pop("sweep")
    if not isinstance(table, Mapping):
        raise ConfigError("sweep: must be a table of dotted keys and lists")
    return data, _flatten_axes(table)


def _base_mapping(config) -> dict:
    if isinstance(config, Config):
        base = config.model_dump(by_alias=True, mode="json", exclude_unset=True)
        try:
            same = parse_config(base) == config
        except ConfigError:
            same = False
        return base if same else config.model_dump(by_alias=True, mode="json")
    if isinstance(config, Mapping):
        return copy.deepcopy(dict(config))
    raise TypeError(f"config must be a Config or a mapping, not {type(config).__name__}")


def _with_overrides(base: Mapping, overrides: Mapping[str, Any]) -> dict:
    """A deep copy of ``base`` with each dotted key of ``overrides`` set (tables created as needed)."""
    data = copy.deepcopy(dict(base))
    for key, val in overrides.items():
        parts = key.split(".")
        node = data
        for i, part in enumerate(parts[:-1]):
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"sweep.{key}: {'.'.join(parts[: i + 1])} is not a table")
            node = nxt
        node[parts[-1]] = copy.deepcopy(val)
    return data


def _labels(key: str, values: list) -> np.ndarray:
    """Coordinate labels for an axis: the values themselves when scalar, else their JSON text."""
    if all(isinstance(v, bool) for v in values):
        return np.array(values, dtype=bool)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.int64)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=float)
    if all(isinstance(v, str) for v in values):
        return np.array(values, dtype=str)
    return np.array([json.dumps(v, sort_keys=True, ensure_ascii=False, default=str) for v in values], dtype=str)


def _axes(raw: Mapping[str, Any]) -> tuple[Axis, ...]:
    if not isinstance(raw, Mapping):
        raise ConfigError("sweep: axes must map dotted keys to lists of values")
    if not raw:
        raise ConfigError("sweep: the [sweep] table is empty; give at least one dotted key and a list, e.g. \"model.spacing\" = [0.5, 1.0]")
    axes = []
    for key, values in raw.items():
        if not isinstance(key, str) or len(key.split(".")) < 2 or not all(key.split(".")):
            raise ConfigError(f"sweep.{key}: a swept key names a table and a key, e.g. 'model.spacing'")
        if key.split(".")[0] == "sweep":
            raise ConfigError(f"sweep.{key}: the [sweep] table cannot be swept")
        if isinstance(values, tuple):
            values = list(values)
        if not isinstance(values, list):
            raise ConfigError(f"sweep.{key}: must be a list of values (got {values!r})")
        if not values:
            raise ConfigError(f"sweep.{key}: the list of values is empty")
        labels = _labels(key, values)
        uniq, counts = np.unique(labels, return_counts=True)
        if uniq.size != labels.size:
            raise ConfigError(f"sweep.{key}: repeated value {_short(uniq[counts > 1][0].item())}")
        axes.append((key, tuple(values), labels))
    last = [key.split(".")[-1] for key, _, _ in axes]
    out = []
    for (key, values, labels), name in zip(axes, last):
        dim = name if (last.count(name) == 1 and name not in RESERVED_NAMES) else key.replace(".", "_")
        out.append(Axis(key, dim, values, labels))
    dims = [a.dim for a in out]
    for a in out:
        if dims.count(a.dim) > 1 or a.dim in RESERVED_NAMES:
            raise ConfigError(f"sweep.{a.key}: its dimension name {a.dim!r} clashes with another axis or a result variable")
    return tuple(out)


def _attribute(err: ConfigError, overrides: Mapping[str, Any], label: str) -> ConfigError:
    """Name the swept key behind a case's validation error, or else the whole case."""
    msg = str(err)
    loc, _, rest = msg.partition(": ")
    for key, val in overrides.items():
        if loc == key or key.startswith(loc + ".") or loc.startswith(key + "."):
            if rest == "unknown key":
                return ConfigError(f"sweep.{key}: unknown key")
            return ConfigError(f"sweep.{key} = {_short(val)}: {rest}")
    return ConfigError(f"sweep: case {label}: {msg}")


def _reduce_name(reduce) -> str | None:
    if reduce is None:
        return None
    if not callable(reduce):
        raise TypeError("reduce must be a callable taking and returning an xarray.Dataset")
    return f"{getattr(reduce, '__module__', '?')}.{getattr(reduce, '__qualname__', repr(reduce))}"


def plan_sweep(config, axes: Mapping[str, Any], *, reduce: Callable | None = None) -> SweepPlan:
    """Validate a sweep before any work: every axis and every case configuration.

    ``config`` is a :class:`Config` or a configuration mapping (as read from TOML); ``axes`` maps
    dotted keys to lists.  Raises :class:`ConfigError` naming the key (``sweep.model.spacing =
    -1.0: ...``) for an unknown key, a value any case rejects, an empty list or a non-list.
    """
    base = _base_mapping(config)
    ax = _axes(axes)
    configs = []
    for k, combo in enumerate(itertools.product(*(a.values for a in ax))):
        overrides = {a.key: v for a, v in zip(ax, combo)}
        data = _with_overrides(base, overrides)
        try:
            configs.append(parse_config(data))
        except ConfigError as err:
            label = ", ".join(f"{key}={_short(v)}" for key, v in overrides.items())
            raise _attribute(err, overrides, label) from None
    rname = _reduce_name(reduce)
    ident = {
        "format": CHECKPOINT_FORMAT,
        "version": __version__,
        "axes": [[a.key, a.dim, list(a.values)] for a in ax],
        "cases": [c.model_dump(by_alias=True, mode="json") for c in configs],
        "reduce": rname,
    }
    digest = hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()
    return SweepPlan(base=base, axes=ax, configs=tuple(configs), fingerprint=digest, reduce_name=rname)


# --------------------------------------------------------------------------------------------
# One case, and its compact encoding (for the trip back from a worker and the checkpoint file)
# --------------------------------------------------------------------------------------------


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


def _encode(ds: xr.Dataset) -> tuple[str, dict[str, np.ndarray]]:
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


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def _run_case(k: int, config: Config, reduce: Callable | None) -> dict:
    """Run case ``k``; a failure becomes a record with ``status = "failed"`` and a one-line message."""
    from coaxflow.simulation import run

    t0 = time.perf_counter()
    try:
        # a reduction that knows a cheaper way to its numbers (e.g. the periodic steady state for
        # the Chapter 7 dataset) provides ``case(config)``; otherwise the case is a plain run
        direct = getattr(reduce, "case", None)
        ds = direct(config) if direct is not None else run(config)
        scalars = {n: float(v) for n, v in ds.attrs.items() if _case_scalar(n) and isinstance(v, (int, float, np.number))}
        if reduce is not None and direct is None:
            ds = reduce(ds)
            if not isinstance(ds, xr.Dataset):
                raise TypeError(f"reduce returned {type(ds).__name__}, not an xarray.Dataset")
        meta, arrays = _encode(ds)
    except Exception as err:  # noqa: BLE001 - a failing case is recorded and the sweep goes on
        return {"index": k, "status": "failed", "message": _one_line(err), "seconds": time.perf_counter() - t0}
    return {"index": k, "status": "ok", "message": "", "scalars": scalars, "meta": meta, "arrays": arrays, "seconds": time.perf_counter() - t0}


def _run_batch(tasks: list[tuple[int, Config]], reduce, checkpoint: str | None, fingerprint: str) -> list[dict]:
    """Worker entry point: run each case; save each finished case at once when ``checkpoint`` is set."""
    out = []
    for k, config in tasks:
        rec = _run_case(k, config, reduce)
        if checkpoint is not None and rec["status"] == "ok":
            _write_case(Path(checkpoint), rec, fingerprint)
        out.append(rec)
    return out


def _worker_init(parent: int) -> None:
    """Local worker start-up: one BLAS thread per process (the workers already fill the cores), no
    KeyboardInterrupt (the parent stops the workers), and exit when the parent ``parent`` is gone."""
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(ImportError):
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    threading.Thread(target=_watch_parent, args=(parent,), name="coaxflow-sweep-watch", daemon=True).start()


def _watch_parent(parent: int, interval: float = 0.5) -> None:
    """End this worker once the sweep's process has died (e.g. SIGKILL): a pool worker would
    otherwise wait for work forever, and keep the forkserver alive with it."""
    while True:
        time.sleep(interval)
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            os._exit(0)
        except PermissionError:  # the number now belongs to another user's process
            os._exit(0)


# --------------------------------------------------------------------------------------------
# Checkpoint directory: sweep.json (what the sweep is) and case-NNNNNN.npz (one finished case each)
# --------------------------------------------------------------------------------------------


def _case_path(checkpoint: Path, k: int) -> Path:
    return checkpoint / f"case-{k:06d}.npz"


def _write_case(checkpoint: Path, rec: dict, fingerprint: str) -> None:
    head = json.dumps({"fingerprint": fingerprint, "index": rec["index"], "scalars": rec["scalars"], "seconds": rec["seconds"]})
    with atomic_path(_case_path(checkpoint, rec["index"])) as tmp:
        np.savez(tmp, __head__=np.array(head), __meta__=np.array(rec["meta"]), **rec["arrays"])


def _read_case(path: Path, fingerprint: str, k: int) -> dict | None:
    """A checkpointed case, or ``None`` if the file is unreadable or belongs to another sweep."""
    try:
        with np.load(path, allow_pickle=False) as f:
            head = json.loads(str(f["__head__"]))
            if head.get("fingerprint") != fingerprint or head.get("index") != k:
                return None
            meta = str(f["__meta__"])
            arrays = {n: f[n] for n in f.files if n not in ("__head__", "__meta__")}
    except Exception:  # noqa: BLE001 - a damaged file is simply run again
        return None
    return {"index": k, "status": "ok", "message": "", "scalars": head["scalars"], "meta": meta, "arrays": arrays, "seconds": head.get("seconds", 0.0)}


def _manifest(plan: SweepPlan) -> dict:
    return {
        "format": CHECKPOINT_FORMAT,
        "coaxflow_version": __version__,
        "fingerprint": plan.fingerprint,
        "n_cases": len(plan),
        "axes": {a.key: list(a.values) for a in plan.axes},
        "base": plan.base,
        "reduce": plan.reduce_name,
    }


def _flat(d, prefix=""):
    out = {}
    for k, v in (d or {}).items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _mismatch(old: dict, new: dict) -> str:
    """What differs between a checkpoint's sweep and this one, in a few words."""
    if old.get("coaxflow_version") != new["coaxflow_version"] or old.get("format") != new["format"]:
        return f"it was written by coaxflow {old.get('coaxflow_version')} (checkpoint format {old.get('format')}), this is {new['coaxflow_version']}"
    if old.get("axes") != new["axes"]:
        oa, na = old.get("axes") or {}, new["axes"]
        keys = [k for k in dict.fromkeys([*oa, *na]) if oa.get(k) != na.get(k)]
        key = keys[0] if keys else "?"
        return f"the [sweep] table differs at {key} (was {_short(oa.get(key))}, now {_short(na.get(key))})"
    ob, nb = _flat(old.get("base")), _flat(new["base"])
    keys = [k for k in dict.fromkeys([*ob, *nb]) if ob.get(k) != nb.get(k)]
    if keys:
        key = keys[0]
        return f"the base configuration differs at {key} (was {_short(ob.get(key))}, now {_short(nb.get(key))})"
    if old.get("reduce") != new["reduce"]:
        return f"the per-case reduction differs (was {old.get('reduce')}, now {new['reduce']})"
    return "its cases differ from this sweep's"


def _load_checkpoint(checkpoint: Path, plan: SweepPlan, resume: bool) -> dict[int, dict]:
    """Check the checkpoint directory against this sweep (nothing is written); return its finished cases."""
    checkpoint = Path(checkpoint)
    manifest_path = checkpoint / "sweep.json"
    if checkpoint.exists() and not checkpoint.is_dir():
        raise CheckpointError(f"checkpoint: {str(checkpoint)!r} exists and is not a directory")
    existing = checkpoint.is_dir() and (manifest_path.exists() or any(_CASE_FILE.match(p.name) for p in checkpoint.iterdir()))
    if not existing:
        return {}
    if not resume:
        raise CheckpointError(f"checkpoint: {str(checkpoint)!r} holds finished cases of an earlier run; resume that sweep (resume=True, or --resume) or remove the directory")
    try:
        old = json.loads(manifest_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise CheckpointError(f"checkpoint: {str(manifest_path)!r} is missing or unreadable; remove {str(checkpoint)!r} to start again") from None
    if old.get("fingerprint") != plan.fingerprint:
        raise CheckpointError(
            f"checkpoint: cannot resume, {str(checkpoint)!r} belongs to a different sweep: {_mismatch(old, _manifest(plan))}; "
            "remove the directory or choose another output"
        )
    done = {}
    for p in checkpoint.iterdir():
        m = _CASE_FILE.match(p.name)
        if m and int(m.group(1)) < len(plan):
            rec = _read_case(p, plan.fingerprint, int(m.group(1)))
            if rec is not None:
                done[rec["index"]] = rec
    return done


def _prepare_checkpoint(checkpoint: Path, plan: SweepPlan) -> None:
    """Create the directory and its ``sweep.json``; drop temporaries of writes cut short by a kill."""
    checkpoint = Path(checkpoint)
    checkpoint.mkdir(parents=True, exist_ok=True)
    for p in checkpoint.iterdir():
        if p.name.startswith((".case-", ".sweep.json.")):
            with contextlib.suppress(OSError):
                p.unlink()
    manifest_path = checkpoint / "sweep.json"
    if not manifest_path.exists():
        with atomic_path(manifest_path) as tmp:
            tmp.write_text(json.dumps(_manifest(plan), indent=1, default=str), encoding="utf-8")


# --------------------------------------------------------------------------------------------
# Backends: the calling process, local worker processes, a Dask distributed cluster
# --------------------------------------------------------------------------------------------


class _InProcess:
    """``workers = 1``: run the batches here, one after the other (no start-up cost)."""

    slots = 1
    parent_writes = False

    def describe(self, n_todo):
        return "in this process"

    def submit(self, tasks, reduce, checkpoint, fingerprint):
        from concurrent.futures import Future

        fut: Future = Future()
        try:
            with _limited_threads():
                fut.set_result(_run_batch(tasks, reduce, checkpoint, fingerprint))
        except Exception as err:  # noqa: BLE001
            fut.set_exception(err)
        return fut

    def wait(self, futures):
        return set(futures)

    def recover(self):
        pass

    def close(self, abort=False):
        pass


@contextlib.contextmanager
def _limited_threads():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(1):
        yield


class _Processes:
    """Local worker processes (a :class:`concurrent.futures.ProcessPoolExecutor`).

    Workers start with ``forkserver`` where available (else ``spawn``): never ``fork``, which is
    unsafe in a process that may run threads.  They live for the whole sweep.
    """

    parent_writes = False

    def __init__(self, workers: int):
        import multiprocessing as mp

        self.slots = workers
        methods = mp.get_all_start_methods()
        if "forkserver" in methods:
            self._ctx = mp.get_context("forkserver")
            self._ctx.set_forkserver_preload(["coaxflow.simulation", "coaxflow.sweep"])
        else:
            self._ctx = mp.get_context("spawn")
        self._pool = None
        self._start()

    def _start(self):
        from concurrent.futures import ProcessPoolExecutor

        self._pool = ProcessPoolExecutor(max_workers=self.slots, mp_context=self._ctx, initializer=_worker_init, initargs=(os.getpid(),))

    def describe(self, n_todo):
        return f"on {self.slots} local worker processes"

    def submit(self, tasks, reduce, checkpoint, fingerprint):
        return self._pool.submit(_run_batch, tasks, reduce, checkpoint, fingerprint)

    def wait(self, futures):
        from concurrent.futures import FIRST_COMPLETED, wait

        return wait(futures, return_when=FIRST_COMPLETED).done

    def recover(self):
        """After a worker died (the pool is broken): a fresh pool for the remaining batches."""
        self.close(abort=True)
        self._start()

    def close(self, abort=False):
        if self._pool is None:
            return
        if abort:
            procs = list((getattr(self._pool, "_processes", None) or {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                with contextlib.suppress(Exception):
                    p.terminate()
            for p in procs:
                with contextlib.suppress(Exception):
                    p.join(5)
        else:
            self._pool.shutdown(wait=True)
        self._pool = None


class _Dask:
    """A Dask distributed cluster: ``scheduler`` is an address (``tcp://host:port``) or a Client."""

    parent_writes = True  # the workers may not see this machine's files

    def __init__(self, scheduler, timeout: float = 10.0):
        try:
            import distributed
        except ImportError:
            raise ConfigError("scheduler: running on a cluster needs dask[distributed] (pip install 'coaxflow[cluster]')") from None
        self._distributed = distributed
        if isinstance(scheduler, distributed.Client):
            self.client, self._own = scheduler, False
        else:
            if not isinstance(scheduler, str) or "://" not in scheduler:
                raise ConfigError(f"scheduler: expected an address such as tcp://host:8786 (got {scheduler!r})")
            try:
                self.client = distributed.Client(scheduler, timeout=timeout, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as err:
                raise ConfigError(f"scheduler: cannot connect to {scheduler} ({_one_line(err)})") from None
            self._own = True
        try:
            self.client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            self.close()
            raise ConfigError(f"scheduler: no workers joined {self.client.scheduler.address} within {timeout:g} s") from None
        self.slots = max(1, sum(self.client.nthreads().values()))
        self._done = distributed.as_completed(loop=self.client.loop)

    def describe(self, n_todo):
        return f"on the Dask cluster at {self.client.scheduler.address} ({len(self.client.nthreads())} workers, {self.slots} threads)"

    def submit(self, tasks, reduce, checkpoint, fingerprint):
        fut = self.client.submit(_run_batch, tasks, reduce, None, fingerprint, pure=False)
        self._done.add(fut)
        return fut

    def wait(self, futures):
        first = next(self._done)  # blocks until one of the futures in flight is done
        return {first, *self._done.next_batch(block=False)}

    def recover(self):
        pass

    def close(self, abort=False):
        if abort and self.client is not None:
            with contextlib.suppress(Exception):
                self.client.cancel(list(self._done.futures))
        if self._own and self.client is not None:
            with contextlib.suppress(Exception):
                self.client.close()
            self.client = None


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _check_workers(workers, scheduler) -> None:
    if scheduler is not None and workers is not None:
        raise ConfigError("workers: not used with a scheduler (the cluster's workers run the cases)")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"workers: must be a whole number >= 1 (got {workers!r})")


def _backend(workers, scheduler, n_batches):
    if scheduler is not None:
        return _Dask(scheduler)
    n = min(default_workers() if workers is None else workers, max(1, n_batches))
    return _InProcess() if n == 1 else _Processes(n)


# --------------------------------------------------------------------------------------------
# Progress: a tqdm bar on a terminal, plain lines otherwise
# --------------------------------------------------------------------------------------------


class _Progress:
    def __init__(self, mode, total: int, initial: int, intro: str | None = None):
        self.total, self.done, self.failed = total, initial, 0
        self._initial, self._t0 = initial, time.monotonic()
        self._bar = self._call = None
        self._lines = False
        self._last_line, self._last_decile = self._t0, initial * 10 // max(total, 1)
        stream = sys.stderr
        tty = bool(getattr(stream, "isatty", lambda: False)())
        if callable(mode) and not isinstance(mode, bool):
            self._call = mode
        elif mode in (None, True) and tty:
            self._bar = True  # created below, after the intro line
        elif mode is True:
            self._lines = True
        if mode is True and intro:
            self._line(intro + (f"; {initial} already done" if initial else ""))
        if self._bar is not None:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=initial, unit="case", desc="sweep", file=stream, dynamic_ncols=True, smoothing=0.1)

    def _line(self, text):
        print(f"sweep: {text}", file=sys.stderr, flush=True)

    def update(self, n: int = 1, failed: int = 0):
        self.done += n
        self.failed += failed
        if self._bar is not None:
            self._bar.update(n)
            if self.failed:
                self._bar.set_postfix(failed=self.failed, refresh=False)
        elif self._call is not None:
            self._call(self.done, self.total, self.failed)
        elif self._lines:
            now = time.monotonic()
            decile = self.done * 10 // max(self.total, 1)
            if self.done == self.total or decile > self._last_decile or now - self._last_line >= 10.0:
                self._last_decile, self._last_line = decile, now
                elapsed = now - self._t0
                rate = (self.done - self._initial) / elapsed if elapsed > 0 else float("nan")
                left = (self.total - self.done) / rate if rate > 0 else float("nan")
                fail = f", {self.failed} failed" if self.failed else ""
                eta = f", about {_duration(left)} left" if self.done < self.total and math.isfinite(left) else ""
                self._line(f"{self.done}/{self.total} cases ({100 * self.done / max(self.total, 1):.0f} %){fail}, {rate:.3g} cases/s{eta}")

    def close(self):
        if self._bar is not None:
            self._bar.close()


def _duration(s: float) -> str:
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


# --------------------------------------------------------------------------------------------
# Stacking the cases into one Dataset
# --------------------------------------------------------------------------------------------


def _equal(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b)
    return type(a) is type(b) and a == b


@dataclass
class _Case:
    """One finished case as plain arrays: ``{name: (dims, array, attrs)}`` for coords and data."""

    coords: dict
    data: dict
    attrs: dict


def _unpack(rec: dict) -> _Case:
    m = json.loads(rec["meta"])
    coords, data = {}, {}
    for v in m["variables"]:
        item = (tuple(v["dims"]), rec["arrays"][v["key"]], {k: _unjson_attr(x) for k, x in v["attrs"].items()})
        (coords if v["coord"] else data)[v["name"]] = item
    return _Case(coords, data, {k: _unjson_attr(x) for k, x in m["attrs"].items()})


def _same_coords(cases: list[_Case]) -> bool:
    first = cases[0].coords
    for c in cases[1:]:
        if c.coords.keys() != first.keys():
            return False
        for name, (dims, arr, _) in c.coords.items():
            d0, a0, _ = first[name]
            if dims != d0 or arr.shape != a0.shape or arr.dtype != a0.dtype or not np.array_equal(arr, a0):
                return False
    return True


def _aligned(cases: dict[int, _Case]) -> dict[int, _Case]:
    """Cases on different grids (e.g. a sweep of ``solver.dt``): put all on the union of the
    coordinates (an outer join; NaN where a case has no value)."""
    def ds(c):
        return xr.Dataset(
            {n: xr.Variable(d, a, attrs=at) for n, (d, a, at) in c.data.items()},
            coords={n: xr.Variable(d, a, attrs=at) for n, (d, a, at) in c.coords.items()},
        )

    out = {}
    for k, al in zip(cases, xr.align(*(ds(c) for c in cases.values()), join="outer")):
        c = cases[k]
        out[k] = _Case(
            {n: (v.dims, v.values, dict(v.attrs)) for n, v in al.coords.items()},
            {n: (v.dims, v.values, dict(v.attrs)) for n, v in al.data_vars.items()},
            c.attrs,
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


def _stack(plan: SweepPlan, records: Mapping[int, dict]) -> xr.Dataset:
    """Stack the cases: swept dimensions first, then each run's own dimensions."""
    shape = plan.shape
    n = len(plan)
    ok = [k for k in range(n) if records.get(k, {}).get("status") == "ok"]
    cases = {k: _unpack(records[k]) for k in ok}
    if len(cases) > 1 and not _same_coords(list(cases.values())):
        cases = _aligned(cases)
    names: dict[str, None] = {}
    taken: set[str] = set()
    for c in cases.values():
        names.update(dict.fromkeys(c.data))
        taken.update(c.data, c.coords, *(d for d, _, _ in c.data.values()))
    dims = _final_dims(plan, taken)
    data = {}
    coords = {d: xr.Variable((d,), a.labels, attrs={"sweep_key": a.key}) for d, a in zip(dims, plan.axes)}
    if cases:
        for name, (d, arr, at) in next(iter(cases.values())).coords.items():
            coords[name] = xr.Variable(d, arr, attrs=at)
    for name in names:
        holders = [k for k in ok if name in cases[k].data]
        vdims, tmpl, vattrs = cases[holders[0]].data[name]
        kind = tmpl.dtype.kind
        if kind in "fc":
            arr = np.full(shape + tmpl.shape, np.nan, dtype=tmpl.dtype)
        elif kind in "US":
            arr = np.full(shape + tmpl.shape, "", dtype=tmpl.dtype)
        elif len(holders) == n:
            arr = np.empty(shape + tmpl.shape, dtype=tmpl.dtype)
        else:  # integers or booleans with holes: NaN needs floats
            arr = np.full(shape + tmpl.shape, np.nan)
        for k in holders:
            d, a, _ = cases[k].data[name]
            if d != vdims:
                a = np.transpose(a, [d.index(x) for x in vdims])
            arr[np.unravel_index(k, shape)] = a
        data[name] = xr.Variable(dims + vdims, arr, attrs=dict(vattrs))
    scal = dict.fromkeys(s for k in ok for s in records[k]["scalars"])
    for s in scal:
        arr = np.full(shape, np.nan)
        for k in ok:
            arr[np.unravel_index(k, shape)] = records[k]["scalars"].get(s, np.nan)
        data[s] = xr.Variable(dims, arr)
    if "theta_U" in data:
        data["theta_U"].attrs["description"] = "trimmed pitch of the upper rotor in each case"
    if "theta_L" in data:
        data["theta_L"].attrs["description"] = "trimmed pitch of the lower rotor in each case"
    if "delay" in data:
        data["delay"].attrs["description"] = "co-state delay d̄ of each case (Ωt)"
    status = np.array([records.get(k, {}).get("status", "missing") for k in range(n)], dtype=str).reshape(shape)
    message = np.array([records.get(k, {}).get("message", "not run") for k in range(n)], dtype=object).reshape(shape).astype(str)
    data["status"] = xr.Variable(dims, status, attrs={"description": "'ok' or 'failed' (then the case's variables are NaN)"})
    data["message"] = xr.Variable(dims, message, attrs={"description": "why a case failed ('' if it did not)"})
    attrs = {}
    if cases:
        firsts = [cases[k].attrs for k in ok]
        drop = {"config_json", *(a.key for a in plan.axes)}
        for key, val in firsts[0].items():
            if key not in drop and not _case_scalar(key) and all(key in a and _equal(a[key], val) for a in firsts[1:]):
                attrs[key] = val
    attrs.update(
        {
            "coaxflow_version": __version__,
            "sweep_keys": json.dumps([a.key for a in plan.axes]),
            "sweep_json": json.dumps({a.key: list(a.values) for a in plan.axes}, default=str),
            "base_config_json": json.dumps(plan.base, default=str),
            "sweep_fingerprint": plan.fingerprint,
            "n_cases": n,
            "n_failed": int(np.sum(status != "ok")),
        }
    )
    if plan.reduce_name:
        attrs["reduce"] = plan.reduce_name
    return xr.Dataset(data, coords=coords, attrs=attrs)


# --------------------------------------------------------------------------------------------
# The entry point
# --------------------------------------------------------------------------------------------


def _batches(todo: list[int], size: int) -> list[list[int]]:
    return [todo[i : i + size] for i in range(0, len(todo), size)]


def auto_batch_size(n_todo: int, slots: int, *, cap: int = 16) -> int:
    """Cases per batch: about four batches per worker slot (to balance the load), at most ``cap``
    (so a killed cluster sweep loses little and the progress bar moves)."""
    return max(1, min(cap, n_todo // (4 * max(slots, 1))))


def sweep(
    config,
    axes: Mapping[str, Iterable] | None = None,
    *,
    workers: int | None = None,
    scheduler=None,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    progress=None,
    reduce: Callable[[xr.Dataset], xr.Dataset] | None = None,
    batch_size: int | None = None,
) -> xr.Dataset:
    """Run every case of a sweep and return one stacked Dataset (see the module docstring).

    Parameters
    ----------
    config
        The base run configuration: a :class:`Config`, a configuration mapping, or the path of a
        sweep file (TOML with a ``[sweep]`` table; then ``axes`` defaults to that table); or a
        :class:`SweepPlan` from :func:`plan_sweep` (then ``axes`` must be left out).
    axes
        Dotted keys → lists of values; the cases are the product of the lists.
    workers
        Local worker processes (default: the cores).  ``1`` runs the cases in this process.
    scheduler
        A Dask distributed scheduler address (``tcp://host:8786``) or a ``distributed.Client``;
        the cases then run on that cluster's workers (``workers`` must be left out).
    checkpoint, resume
        A directory for one file per finished case.  It must not hold another sweep's cases;
        with ``resume=True`` the cases already there are loaded, not run again.
    progress
        ``None``: a tqdm bar when stderr is a terminal, else nothing; ``True``: the bar on a
        terminal, plain lines otherwise; ``False``: nothing; a callable ``f(done, total, failed)``.
    reduce
        Optional ``f(ds) -> Dataset`` applied to each case's result on the worker, before it is
        saved and sent back (e.g. to keep one time instant).  Must be importable by the workers
        (a module-level function).  ``theta_*`` and ``delay`` are taken before it.
    batch_size
        Cases per task sent to a worker (default: :func:`auto_batch_size`).

    Raises :class:`ConfigError` (naming the key) for an invalid sweep and :class:`CheckpointError`
    for an unusable checkpoint before any case runs.  A case that fails does not raise: its
    ``status`` is ``"failed"`` and ``message`` says why.
    """
    if isinstance(config, SweepPlan):
        if axes is not None:
            raise ConfigError("sweep: a SweepPlan already holds its axes")
        if _reduce_name(reduce) != config.reduce_name:
            raise ValueError(f"reduce {_reduce_name(reduce)} differs from the plan's {config.reduce_name}")
        plan = config
    else:
        if isinstance(config, (str, Path)):
            base, file_axes = load_sweep(config)
            config, axes = base, (file_axes if axes is None else axes)
        if axes is None:
            raise ConfigError("sweep: no axes given (dotted keys and lists of values)")
        plan = plan_sweep(config, axes, reduce=reduce)
    if batch_size is not None and (isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1):
        raise ConfigError(f"batch_size: must be a whole number >= 1 (got {batch_size!r})")
    _check_workers(workers, scheduler)
    done = _load_checkpoint(Path(checkpoint), plan, resume) if checkpoint is not None else {}
    todo = [k for k in range(len(plan)) if k not in done]
    guess = default_workers() if workers is None else workers
    n_batches = len(_batches(todo, batch_size or auto_batch_size(len(todo), guess)))
    backend = _backend(workers, scheduler, n_batches) if todo else _InProcess()
    records: dict[int, dict] = dict(done)
    try:
        if checkpoint is not None:
            _prepare_checkpoint(Path(checkpoint), plan)
        size = batch_size or auto_batch_size(len(todo), backend.slots)
        ckpt = None if (checkpoint is None or backend.parent_writes) else str(Path(checkpoint).resolve())
        sizes = " × ".join(f"{a.key} ({len(a.values)})" for a in plan.axes)
        bar = _Progress(progress, len(plan), len(done), intro=f"{len(plan)} cases over {sizes}, {backend.describe(len(todo))}")
        try:
            _drive(plan, todo, size, backend, reduce, ckpt, checkpoint, records, bar)
        finally:
            bar.close()
    except BaseException:
        backend.close(abort=True)
        raise
    backend.close()
    return _stack(plan, records)


def _drive(plan, todo, size, backend, reduce, ckpt, checkpoint, records, bar):
    """Keep about two batches per worker slot in flight; record every case as its batch returns.

    If a local worker process dies (a crash, or the kernel's out-of-memory killer), every batch in
    flight is lost with the pool.  Cases already saved are kept; the others are run again one at
    a time on a fresh pool, so that only the case that kills a worker is recorded as failed.
    """
    from concurrent.futures.process import BrokenProcessPool

    pending = deque(_batches(todo, size))
    suspects: deque[int] = deque()
    inflight: dict = {}
    limit = 2 * backend.slots

    def saved(k):
        return _read_case(_case_path(Path(checkpoint), k), plan.fingerprint, k) if ckpt else None

    def finish(recs):
        for rec in recs:
            if checkpoint is not None and backend.parent_writes and rec["status"] == "ok":
                _write_case(Path(checkpoint), rec, plan.fingerprint)
            records[rec["index"]] = rec
        bar.update(len(recs), failed=sum(r["status"] != "ok" for r in recs))

    def submit(batch, alone=False):
        fut = backend.submit([(k, plan.configs[k]) for k in batch], reduce, ckpt, plan.fingerprint)
        inflight[fut] = (batch, alone)

    while pending or inflight or suspects:
        if suspects:
            if not inflight:
                submit([suspects.popleft()], alone=True)
        else:
            while pending and len(inflight) < limit:
                submit(pending.popleft())
        for fut in backend.wait(list(inflight)):
            if fut not in inflight:
                continue
            batch, alone = inflight.pop(fut)
            try:
                recs = fut.result()
            except BrokenProcessPool as err:
                if alone:
                    backend.recover()
                    finish([saved(batch[0]) or _failed(batch[0], f"the worker process died running this case ({_one_line(err)})")])
                    continue
                lost = batch + [k for b, _ in inflight.values() for k in b]
                inflight.clear()
                backend.recover()
                kept = [rec for rec in map(saved, lost) if rec is not None]
                suspects.extend(k for k in lost if k not in {r["index"] for r in kept})
                finish(kept)
                break
            except Exception as err:  # noqa: BLE001 - the batch was lost (e.g. a cluster error)
                recs = [saved(k) or _failed(k, f"lost with its batch ({_one_line(err)})") for k in batch]
            finish(recs)


def _failed(k: int, message: str) -> dict:
    return {"index": k, "status": "failed", "message": message}
