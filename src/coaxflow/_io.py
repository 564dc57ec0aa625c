"""Atomic file output and interrupts: nothing half-written is ever left at the target path.

* :func:`check_writable`, :func:`atomic_path` (a temporary beside the target, moved into place only
  if the block succeeds) and :class:`OutputError` live in :mod:`coaxflow.paths`, which owns every
  path the program writes, and are re-exported here;
* :func:`write_bytes_atomic` and :func:`write_netcdf` write a whole file that way, with SIGINT,
  SIGTERM and SIGHUP *deferred* while the file is serialized, so that an interrupt never lands
  inside h5py/HDF5 (where it was swallowed, or left HDF5 half-closed); the interrupt is raised as
  :class:`Interrupted` right after, before anything is moved into place.  A failing write (disk
  full, file too large) raises :class:`OutputError` with one line, and removes the temporary;
* :func:`signals_as_interrupts` turns SIGTERM and SIGHUP into :class:`Interrupted` (SIGINT already
  raises :class:`KeyboardInterrupt`), so that clean-up code runs for every interrupt;
* :func:`quiet_startup_interrupts` makes Ctrl-C while the command line is still importing exit
  with one line and status 130 instead of a traceback.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
import sys
import threading
from pathlib import Path

from coaxflow.paths import OutputError, atomic_path, check_directory, check_writable, final_mode, sibling_temporary

__all__ = [
    "atomic_path", "check_writable", "check_directory", "check_free_space", "write_bytes_atomic", "write_netcdf", "netcdf_bytes",
    "Interrupted", "OutputError", "signals_as_interrupts", "deferred_signals", "quiet_startup_interrupts",
    "restore_startup_interrupts", "is_command_process", "SIGNALS",
]

#: The signals that interrupt a command (each gives exit status 128 + its number).
SIGNALS = tuple(s for s in (getattr(signal, "SIGINT", None), getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s is not None)
#: Bytes per write(2) call when writing a file (an interrupt is looked at between chunks).
CHUNK_BYTES = 8 * 2**20


class Interrupted(KeyboardInterrupt):
    """A command was interrupted by ``signum`` (SIGINT, SIGTERM or SIGHUP); exit status 128 + signum.

    A subclass of :class:`KeyboardInterrupt`, so code that cleans up after Ctrl-C also cleans up
    after SIGTERM and SIGHUP.
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def _describe_os_error(err: OSError) -> str:
    return err.strerror or str(err) or type(err).__name__


def check_free_space(path: Path, nbytes: float, option: str) -> None:
    """Refuse (``ValueError`` naming ``option``) when the file system of ``path`` has less than
    ``nbytes`` plus 1 % free.  Quotas are not seen here; a write that fails anyway raises
    :class:`OutputError`."""
    parent = Path(path).parent if str(Path(path).parent) else Path(".")
    try:
        free = shutil.disk_usage(parent).free
    except OSError:
        return
    if nbytes * 1.01 > free:
        raise ValueError(f"{option}: not enough free space in {str(parent)!r}: the file needs about {_size(nbytes)}, "
                         f"{_size(free)} free")


def _size(n: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} bytes"



# ---------------------------------------------------------------------------------------------
# interrupts
# ---------------------------------------------------------------------------------------------


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_interrupted(signum, frame):
    raise Interrupted(signum)


@contextlib.contextmanager
def signals_as_interrupts():
    """Inside the block, SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` (exit 128 + signum).

    Outside the main thread (where handlers cannot be set) the block runs unchanged.  The previous
    handlers are restored afterwards.
    """
    if not _main_thread():
        yield
        return
    old = {}
    try:
        for s in SIGNALS:
            old[s] = signal.signal(s, _raise_interrupted)
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


class _Deferred:
    def __init__(self):
        self.signum: int | None = None

    def __call__(self, signum, frame):
        if self.signum is None:
            self.signum = signum

    def check(self) -> None:
        """Raise the first deferred signal, if any, as :class:`Interrupted`."""
        if self.signum is not None:
            s, self.signum = self.signum, None
            raise Interrupted(s)


@contextlib.contextmanager
def deferred_signals():
    """Inside the block, SIGINT, SIGTERM and SIGHUP are recorded, not acted on; the first one is
    raised as :class:`Interrupted` when the block ends (or at ``flag.check()``).

    Yields the recorder; call its ``check()`` between safe points of a long block.
    """
    flag = _Deferred()
    if not _main_thread():
        yield flag
        return
    old = {}
    try:
        for s in SIGNALS:
            old[s] = signal.signal(s, flag)
        yield flag
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
    flag.check()


_STARTUP = {"old": None}


def _startup_handler(signum, frame):
    os.write(2, b"coaxflow: interrupted while starting; nothing was written\n")
    os._exit(128 + signum)


def quiet_startup_interrupts() -> None:
    """Ctrl-C (or SIGTERM/SIGHUP) before a command has started: one line, exit 128 + signum.

    Called first thing when this process is the ``coaxflow`` command (``coaxflow ...`` or
    ``python -m coaxflow``), so that an interrupt while the modules are still loading prints no
    traceback.  Nothing has been written then, so there is nothing to clean up.
    :func:`restore_startup_interrupts` (called when a command starts) puts the previous handlers
    back.
    """
    if not _main_thread() or _STARTUP["old"] is not None:
        return
    _STARTUP["old"] = {s: signal.signal(s, _startup_handler) for s in SIGNALS}


def restore_startup_interrupts() -> None:
    old = _STARTUP["old"]
    if old is None or not _main_thread():
        return
    for s, h in old.items():
        signal.signal(s, h if h is not None else signal.SIG_DFL)
    _STARTUP["old"] = None


def is_command_process() -> bool:
    """True when this interpreter runs the ``coaxflow`` command line (not a library import)."""
    argv = list(getattr(sys, "orig_argv", None) or sys.argv)
    if sys.argv and Path(sys.argv[0]).name in ("coaxflow", "coaxflow.exe"):
        return True
    for i, a in enumerate(argv[:-1]):
        if a == "-m" and argv[i + 1] in ("coaxflow", "coaxflow.cli"):
            return True
    return False


# ---------------------------------------------------------------------------------------------
# whole-file writes
# ---------------------------------------------------------------------------------------------


def write_bytes_atomic(path: Path, data, *, flag: _Deferred | None = None) -> Path:
    """Write ``data`` (bytes-like) to ``path`` atomically: a temporary beside it, written in chunks
    of :data:`CHUNK_BYTES` (an interrupt deferred by ``flag`` is raised between chunks), flushed
    to disk, then moved into place.  A failed write raises :class:`OutputError`; the temporary is
    always removed on failure and an existing file at ``path`` is kept.
    """
    path = Path(path)
    view = memoryview(data).cast("B")
    tmp = None
    try:
        fd, tmp = sibling_temporary(path)
        try:
            for a in range(0, len(view), CHUNK_BYTES):
                chunk = view[a : a + CHUNK_BYTES]
                while chunk:
                    n = os.write(fd, chunk)
                    chunk = chunk[n:]
                if flag is not None:
                    flag.check()
            os.fsync(fd)
        finally:
            os.close(fd)
        if flag is not None:
            flag.check()
        os.chmod(tmp, final_mode(path))
        os.replace(tmp, path)
        tmp = None
    except OSError as err:
        why = _describe_os_error(err)
        if err.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
            why += f"; the file needs {_size(len(view))}"
        raise OutputError(f"cannot write {str(path)!r} ({why}); nothing was written there") from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return path


def netcdf_bytes(ds) -> memoryview:
    """``ds`` serialized as netCDF-4 (h5netcdf) in memory."""
    return ds.to_netcdf(engine="h5netcdf")


def write_netcdf(ds, path: Path) -> Path:
    """Write an :class:`xarray.Dataset` to ``path`` as netCDF-4 (h5netcdf), atomically.

    The file is serialized in memory with interrupts deferred (HDF5 never sees a failing write or
    a signal), then written by :func:`write_bytes_atomic`.  Memory: the file's size once more,
    which the run's memory guard allows for.
    """
    with deferred_signals() as flag:
        data = netcdf_bytes(ds)
        flag.check()
        write_bytes_atomic(path, data, flag=flag)
    return path
