"""Atomic file output: nothing half-written is ever left at the target path."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_path", "check_writable"]


def check_writable(path: Path, option: str, *, suffixes: tuple[str, ...] | None = None) -> Path:
    """Validate an output path before any work is done; raise ``ValueError`` naming ``option``.

    The directory must exist and accept a new file (probed by creating and removing one), the
    path must not be a directory, and its suffix must be one of ``suffixes`` when given.
    """
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise ValueError(f"{option}: file name must end in {' or '.join(suffixes)}, got {path.name!r}")
    if not parent.is_dir():
        raise ValueError(f"{option}: directory {str(parent)!r} does not exist")
    if path.is_dir():
        raise ValueError(f"{option}: {str(path)!r} is a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise ValueError(f"{option}: cannot write in {str(parent)!r} ({err.strerror or err})") from None
    return path


@contextlib.contextmanager
def atomic_path(path: Path):
    """Yield a temporary path beside ``path``; move it into place only if the block succeeds.

    The final file gets the usual permissions for a new file (0666 less the umask), not the
    0600 of the temporary.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent or ".")
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
