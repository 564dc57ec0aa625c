"""Where the cases run: this process, local worker processes, or a Dask distributed cluster.

Every backend takes batches of ``(index, Config)`` tasks and returns futures of their records
(:func:`run_batch` on the worker).  Its ``slots`` is how many batches it runs at once, and
``parent_writes`` says who saves the checkpoint: a local worker saves each case the moment it
finishes; a cluster's workers may not see this machine's files, so the calling process saves the
cases when their batch comes back.
"""

from __future__ import annotations

import contextlib
import os
import time
import warnings
from concurrent.futures import Future
from pathlib import Path

from threadpoolctl import threadpool_limits

from coaxflow.config import Config, ConfigError
from coaxflow.sweep.case import one_blas_thread, one_line, run_case
from coaxflow.sweep.checkpoint import write_case

__all__ = ["run_batch", "InProcess", "Processes", "Dask", "default_workers", "check_workers", "make_backend", "WorkersCappedWarning"]


class WorkersCappedWarning(UserWarning):
    """More local worker processes were asked for than the process has cores; the cores are used."""


def run_batch(tasks: list[tuple[int, Config]], reduce, checkpoint: str | None, fingerprint: str) -> list[dict]:
    """Worker entry point: run each case; save each finished case at once when ``checkpoint`` is set."""
    out = []
    for k, config in tasks:
        rec = run_case(k, config, reduce)
        if checkpoint is not None and rec["status"] == "ok":
            write_case(Path(checkpoint), rec, fingerprint)
        out.append(rec)
    return out


def _worker_init(parent: int) -> None:
    """Local worker start-up: one BLAS thread per process (the workers already fill the cores), no
    KeyboardInterrupt (the parent stops the workers), and exit when the parent ``parent`` is gone.

    tqdm's bars (disabled in a worker) would otherwise create a process-shared lock, a POSIX
    semaphore that a worker stopped by an interrupted sweep never releases: the resource tracker
    then reported "leaked semaphore objects" at exit.  A thread lock serves a worker's bars."""
    import signal
    import threading

    from tqdm import tqdm

    tqdm.set_lock(threading.RLock())
    signal.signal(signal.SIGINT, signal.SIG_IGN)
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


class InProcess:
    """``workers = 1``: run the batches here, one after the other (no start-up cost)."""

    slots = 1
    parent_writes = False

    def describe(self) -> str:
        return "in this process"

    def submit(self, tasks, reduce, checkpoint, fingerprint) -> Future:
        fut: Future = Future()
        try:
            with one_blas_thread():
                fut.set_result(run_batch(tasks, reduce, checkpoint, fingerprint))
        except Exception as err:  # noqa: BLE001
            fut.set_exception(err)
        return fut

    def wait(self, futures):
        return set(futures)

    def recover(self):
        pass

    def close(self, abort=False):
        pass


class Processes:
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

    def describe(self) -> str:
        return f"on {self.slots} local worker processes"

    def submit(self, tasks, reduce, checkpoint, fingerprint) -> Future:
        return self._pool.submit(run_batch, tasks, reduce, checkpoint, fingerprint)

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
            # the executor offers no public way to stop its workers at once; its private process
            # table may be gone (None after shutdown, or renamed in another Python): then the
            # workers end by themselves (_watch_parent) once this process does
            # A worker ended while it was writing its result leaves a partial message in the result
            # pipe; the executor's manager thread then waits in recv() for bytes that never come,
            # and the interpreter's exit waits for that thread (one clean-clone CI run hung so 300 s
            # after its interrupt line: py-spy showed the manager in recv(), both workers gone).
            # This process holds the pipe's write end too, so the pipe never reaches end-of-file:
            # closing it, once the workers are gone, turns the wait into EOFError, which the
            # manager treats as a broken pool and cleans up.
            procs = list((getattr(self._pool, "_processes", None) or {}).values())
            for p in procs:
                with contextlib.suppress(Exception):
                    p.terminate()
            writer = getattr(getattr(self._pool, "_result_queue", None), "_writer", None)  # gone after shutdown
            for p in procs:
                with contextlib.suppress(Exception):
                    p.join(5)
            if writer is not None:
                with contextlib.suppress(Exception):
                    writer.close()
            self._pool.shutdown(wait=False, cancel_futures=True)
        else:
            self._pool.shutdown(wait=True)
        self._pool = None


class Dask:
    """A Dask distributed cluster: ``scheduler`` is an address (``tcp://host:port``) or a Client."""

    parent_writes = True  # the workers may not see this machine's files

    def __init__(self, scheduler, timeout: float = 10.0):
        try:
            import distributed
        except ImportError:
            raise ConfigError("scheduler: running on a cluster needs dask[distributed] (pip install 'coaxflow[cluster]')") from None
        if isinstance(scheduler, distributed.Client):
            self.client, self._own = scheduler, False
        else:
            if not isinstance(scheduler, str) or "://" not in scheduler:
                raise ConfigError(f"scheduler: expected an address such as tcp://host:8786 (got {scheduler!r})")
            try:
                self.client = distributed.Client(scheduler, timeout=timeout, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as err:
                raise ConfigError(f"scheduler: cannot connect to {scheduler} ({one_line(err)})") from None
            self._own = True
        try:
            self.client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            self.close()
            raise ConfigError(f"scheduler: no workers joined {self.client.scheduler.address} within {timeout:g} s") from None
        self.slots = max(1, sum(self.client.nthreads().values()))
        self._done = distributed.as_completed(loop=self.client.loop)

    def describe(self) -> str:
        return f"on the Dask cluster at {self.client.scheduler.address} ({len(self.client.nthreads())} workers, {self.slots} threads)"

    def submit(self, tasks, reduce, checkpoint, fingerprint):
        fut = self.client.submit(run_batch, tasks, reduce, None, fingerprint, pure=False)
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


def check_workers(workers, scheduler) -> None:
    """Refuse a worker count that is not a whole number >= 1, or one given with a scheduler."""
    if scheduler is not None and workers is not None:
        raise ConfigError("workers: not used with a scheduler (the cluster's workers run the cases)")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"workers: must be a whole number >= 1 (got {workers!r})")


def make_backend(workers: int | None, scheduler, n_batches: int):
    """The backend for a sweep of ``n_batches`` batches: the cluster when ``scheduler`` is given,
    else ``workers`` local processes (default: the cores), never more than there are batches;
    one process runs in this one."""
    if scheduler is not None:
        return Dask(scheduler)
    cores = default_workers()
    if workers is not None and workers > cores:
        warnings.warn(f"workers: {workers} requested, this machine gives the process {cores} core(s); running {cores} "
                      "worker process(es) (more would only share the cores and multiply the memory)", WorkersCappedWarning, stacklevel=2)
        workers = cores
    n = min(cores if workers is None else workers, max(1, n_batches))
    return InProcess() if n == 1 else Processes(n)
