"""The sweep entry point: plan, checkpoint, backend and stacking put together (see :mod:`coaxflow.sweep`)."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import xarray as xr

from coaxflow.config import ConfigError
from coaxflow.sweep.backends import InProcess, check_workers, default_workers, make_backend
from coaxflow.sweep.case import failed_record, one_line
from coaxflow.sweep.checkpoint import case_path, load_checkpoint, prepare_checkpoint, read_case, write_case
from coaxflow.sweep.plan import SweepPlan, check_sweep_size, load_sweep, plan_sweep, reduce_name
from coaxflow.sweep.progress import Progress
from coaxflow.sweep.stack import stack

__all__ = ["sweep", "auto_batch_size"]


def _batches(todo: list[int], size: int) -> list[list[int]]:
    return [todo[i : i + size] for i in range(0, len(todo), size)]


def auto_batch_size(n_todo: int, slots: int, *, cap: int = 16) -> int:
    """Cases per batch: about four batches per worker slot (to balance the load), at most ``cap``
    (so a killed cluster sweep loses little and the progress bar moves)."""
    return max(1, min(cap, n_todo // (4 * max(slots, 1))))


def _plan(config, axes, reduce) -> SweepPlan:
    """The sweep's plan: the one given, or one made of a configuration (or sweep file) and axes."""
    if isinstance(config, SweepPlan):
        if axes is not None:
            raise ConfigError("sweep: a SweepPlan already holds its axes")
        if reduce_name(reduce) != config.reduce_name:
            raise ValueError(f"reduce {reduce_name(reduce)} differs from the plan's {config.reduce_name}")
        return config
    if isinstance(config, (str, Path)):
        base, file_axes = load_sweep(config)
        config, axes = base, (file_axes if axes is None else axes)
    if axes is None:
        raise ConfigError("sweep: no axes given (dotted keys and lists of values)")
    return plan_sweep(config, axes, reduce=reduce)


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
    """Run every case of a sweep and return one stacked Dataset (see :mod:`coaxflow.sweep`).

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
        (a module-level function, or an instance of a module-level class).  ``theta_*`` and
        ``delay`` are taken before it.  A :class:`~coaxflow.sweep.CaseReduction` evaluates its
        cases itself (its ``case(config)``) instead of reducing a run.
    batch_size
        Cases per task sent to a worker (default: :func:`auto_batch_size`).

    Raises :class:`ConfigError` (naming the key) for an invalid sweep, for more than
    :data:`~coaxflow.sweep.plan.MAX_SWEEP_CASES` cases and, without ``reduce``, for a stacked
    result estimated above :data:`~coaxflow.sweep.plan.MAX_SWEEP_BYTES`; :class:`CheckpointError`
    for an unusable checkpoint before any case runs.  A case that fails does not raise: its
    ``status`` is ``"failed"`` and ``message`` says why.

    Returns
    -------
    xarray.Dataset
        The cases' results stacked along one dimension per swept key (named by the key's last
        part, or by the whole key with ``_`` for ``.`` when that name is taken, e.g.
        ``trim_C_T``), with ``theta_*``, ``delay``, ``status`` and ``message`` per case.

    Examples
    --------
    Two values of the inflow feedback k of the single-state rotor, in this process; the steady
    inflow is θ/(k + 1) (eq. 3.33):

    >>> from coaxflow import sweep
    >>> base = {"model": {"kind": "poc-single", "k": 1.0, "spacing": 2.0},
    ...         "trim": {"mode": "pitch", "theta_U": 1.0},
    ...         "solver": {"method": "closed-form", "dt": 0.05, "t_end": 4.0}}
    >>> ds = sweep(base, {"model.k": [0.5, 1.0]}, workers=1, progress=False)
    >>> ds.V_U.isel(t=-1).values.round(4).tolist(), ds.status.values.tolist()
    ([0.6667, 0.5], ['ok', 'ok'])
    """
    plan = _plan(config, axes, reduce)
    if reduce is None:  # the cases' whole results are stacked in memory
        check_sweep_size(plan.configs)
    if batch_size is not None and (isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1):
        raise ConfigError(f"batch_size: must be a whole number >= 1 (got {batch_size!r})")
    check_workers(workers, scheduler)
    ckpt = None if checkpoint is None else Path(checkpoint)
    done = load_checkpoint(ckpt, plan, resume) if ckpt is not None else {}
    todo = [k for k in range(len(plan)) if k not in done]
    guess = default_workers() if workers is None else workers
    n_batches = len(_batches(todo, batch_size or auto_batch_size(len(todo), guess)))
    backend = make_backend(workers, scheduler, n_batches) if todo else InProcess()
    records: dict[int, dict] = dict(done)
    try:
        if ckpt is not None:
            prepare_checkpoint(ckpt, plan)
        size = batch_size or auto_batch_size(len(todo), backend.slots)
        sizes = " × ".join(f"{a.key} ({len(a.values)})" for a in plan.axes)
        bar = Progress(progress, len(plan), len(done), intro=f"{len(plan)} cases over {sizes}, {backend.describe()}")
        try:
            _Driver(plan, backend, reduce, ckpt, records, bar).run(todo, size)
        finally:
            bar.close()
    except BaseException:
        backend.close(abort=True)
        raise
    backend.close()
    return stack(plan, records)


class _Driver:
    """Keep about two batches per worker slot in flight; record every case as its batch returns.

    If a local worker process dies (a crash, or the kernel's out-of-memory killer), every batch in
    flight is lost with the pool.  Cases already saved are kept; the others are run again one at
    a time on a fresh pool, so that only the case that kills a worker is recorded as failed.
    """

    def __init__(self, plan: SweepPlan, backend, reduce, checkpoint: Path | None, records: dict[int, dict], bar: Progress):
        self.plan, self.backend, self.reduce, self.records, self.bar = plan, backend, reduce, records, bar
        self.checkpoint = checkpoint
        #: where the workers save their cases (None: they do not, this process does or nobody)
        self.worker_checkpoint = None if (checkpoint is None or backend.parent_writes) else str(checkpoint.resolve())
        self.inflight: dict = {}  # future -> (batch, run alone)
        self.suspects: deque[int] = deque()  # cases lost with a broken pool, to run one at a time

    def _saved(self, k: int) -> dict | None:
        """Case ``k`` as a worker saved it before its batch was lost, if it did."""
        return read_case(case_path(self.checkpoint, k), self.plan.fingerprint, k) if self.worker_checkpoint else None

    def _finish(self, recs: list[dict]) -> None:
        for rec in recs:
            if self.checkpoint is not None and self.backend.parent_writes and rec["status"] == "ok":
                write_case(self.checkpoint, rec, self.plan.fingerprint)
            self.records[rec["index"]] = rec
        self.bar.update(len(recs), failed=sum(r["status"] != "ok" for r in recs))

    def _submit(self, batch: list[int], alone: bool = False) -> None:
        tasks = [(k, self.plan.configs[k]) for k in batch]
        fut = self.backend.submit(tasks, self.reduce, self.worker_checkpoint, self.plan.fingerprint)
        self.inflight[fut] = (batch, alone)

    def run(self, todo: list[int], size: int) -> None:
        pending = deque(_batches(todo, size))
        limit = 2 * self.backend.slots
        while pending or self.inflight or self.suspects:
            if self.suspects:
                if not self.inflight:
                    self._submit([self.suspects.popleft()], alone=True)
            else:
                while pending and len(self.inflight) < limit:
                    self._submit(pending.popleft())
            for fut in self.backend.wait(list(self.inflight)):
                if fut in self.inflight and not self._collect(fut):
                    break  # the pool broke: every other future in flight is lost with it

    def _collect(self, fut) -> bool:
        """Record the batch of a finished future; ``False`` if the pool broke with it."""
        batch, alone = self.inflight.pop(fut)
        try:
            recs = fut.result()
        except BrokenProcessPool as err:
            if alone:
                self.backend.recover()
                self._finish([self._saved(batch[0]) or failed_record(batch[0], f"the worker process died running this case ({one_line(err)})")])
                return True
            lost = batch + [k for b, _ in self.inflight.values() for k in b]
            self.inflight.clear()
            self.backend.recover()
            kept = [rec for rec in map(self._saved, lost) if rec is not None]
            self.suspects.extend(k for k in lost if k not in {r["index"] for r in kept})
            self._finish(kept)
            return False
        except Exception as err:  # noqa: BLE001 - the batch was lost (e.g. a cluster error)
            recs = [self._saved(k) or failed_record(k, f"lost with its batch ({one_line(err)})") for k in batch]
        self._finish(recs)
        return True
