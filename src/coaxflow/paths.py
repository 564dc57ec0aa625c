"""Every path coaxflow writes, and how it is written (docs/security.md).

What the program writes: results and tables (``--out FILE``, written whole through a temporary
beside the target and renamed into place), checkpoint directories beside them
(``FILE.parts/``), study and figure folders (``coaxflow reproduce --out DIR``), FMU archives, the
specialised-kernel cache and temporaries.  The rules, in one place:

* a directory the program creates or reuses (:func:`owned_directory`) is looked at with
  ``lstat``: a symbolic link, or something that is not a directory, is refused with
  :class:`UnsafePathError` (one line naming the path; the command line exits 2).  The parents of
  a path the user gave are the user's and are followed as given;
* a file is never opened for writing at its final name: a temporary with an unpredictable name is
  created beside it with ``O_EXCL`` (:func:`sibling_temporary`) and renamed over the target, so a
  symbolic link found at the target is replaced, not written through.  A new file gets 0666 less
  the umask; a regular file that is replaced keeps its mode (:func:`final_mode`);
* names derived from input (sweep keys and values, study and model names, recipe names) become a
  path component only through :func:`safe_name`: no separator, no ``..``, no leading dot, at most
  :data:`NAME_LIMIT` bytes;
* other temporaries go to a private directory (:func:`private_directory`, ``mkdtemp``, 0700);
* the compiled-kernel cache (:func:`cache_directory`) is created 0700; an entry in it is used only
  when it is a regular file owned by this user (:func:`trusted_entry`), and is rebuilt otherwise.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import stat
import tempfile
from pathlib import Path

__all__ = [
    "OutputError", "UnsafePathError", "NAME_LIMIT", "safe_name", "owned_directory", "existing_directory",
    "remove_directory", "sibling_temporary", "final_mode", "atomic_path", "write_text_atomic", "private_directory",
    "cache_directory", "trusted_entry", "regular_file", "check_writable", "check_directory",
]

#: Most bytes of a path component made from input (:func:`safe_name`).
NAME_LIMIT = 80

_UNSAFE_CHARS = re.compile(r"[^A-Za-z0-9._+=-]+")


class OutputError(ValueError):
    """An output file could not be written (disk full, file too large, name too long, ...)."""


class UnsafePathError(OutputError):
    """A path coaxflow would write through is a symbolic link or not what it should be (one line)."""


def _describe_os_error(err: OSError) -> str:
    return err.strerror or str(err) or type(err).__name__


def _short_name(name: str, width: int = 60) -> str:
    return name if len(name) <= width else name[: width - 1] + "…"


# ---------------------------------------------------------------------------------------------
# names from input
# ---------------------------------------------------------------------------------------------


def safe_name(text, what: str, *, limit: int = NAME_LIMIT) -> str:
    """``text`` as one path component: ``[A-Za-z0-9._+=-]`` only (any other run of characters,
    separators included, becomes ``_``), no leading ``.`` or ``-`` (so never ``..``), at most
    ``limit`` bytes (a longer name is cut and ends in 8 hex digits of its hash, so distinct names
    stay distinct).  :class:`UnsafePathError` naming ``what`` if nothing usable is left."""
    raw = str(text)
    name = _UNSAFE_CHARS.sub("_", raw).lstrip(".-")
    if not name.strip("_"):
        raise UnsafePathError(f"{what}: {_short_name(raw)!r} gives no usable file name (letters, digits, '.', '_', '+', '=', '-')")
    if len(name) > limit:
        name = name[: limit - 9] + "-" + hashlib.sha256(raw.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    return name


# ---------------------------------------------------------------------------------------------
# directories the program owns
# ---------------------------------------------------------------------------------------------


def _refuse_link(path: Path, what: str) -> UnsafePathError:
    return UnsafePathError(f"{what}: {str(path)!r} is a symbolic link; coaxflow does not write through one "
                           "(remove it, or give the real directory)")


def existing_directory(path, what: str) -> bool:
    """Whether the directory ``path`` exists, looked at with ``lstat`` (nothing is created).

    :class:`UnsafePathError` naming ``what`` if ``path`` is a symbolic link (to anything) or exists
    and is not a directory."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return False
    except OSError as err:
        raise UnsafePathError(f"{what}: cannot use {str(path)!r} ({_describe_os_error(err)})") from None
    if stat.S_ISLNK(st.st_mode):
        raise _refuse_link(path, what)
    if not stat.S_ISDIR(st.st_mode):
        raise UnsafePathError(f"{what}: {str(path)!r} exists and is not a directory")
    return True


def owned_directory(path, what: str, *, mode: int = 0o777) -> Path:
    """The directory ``path``, created if missing (missing parents too, with ``mode`` less the
    umask), and refused (:class:`UnsafePathError` naming ``what``) if it is a symbolic link or not
    a directory.  ``mkdir`` never follows a link, and the result is looked at again with ``lstat``
    after creating it."""
    path = Path(path)
    if existing_directory(path, what):
        return path
    parent = path.parent
    try:
        if str(parent) and not parent.is_dir():
            parent.mkdir(mode=mode, parents=True, exist_ok=True)
        os.mkdir(path, mode)
    except FileExistsError:
        pass  # created meanwhile: looked at below
    except OSError as err:
        raise UnsafePathError(f"{what}: cannot write in {str(path)!r} ({_describe_os_error(err)})") from None
    if not existing_directory(path, what):  # pragma: no cover - removed again at once
        raise UnsafePathError(f"{what}: {str(path)!r} disappeared while it was being created")
    return path


def remove_directory(path) -> None:
    """Remove the directory ``path`` and its contents if it is a real directory; a symbolic link
    (or anything else) at ``path`` is left alone.  Errors are ignored."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except OSError:
        return
    if stat.S_ISDIR(st.st_mode):
        shutil.rmtree(path, ignore_errors=True)


@contextlib.contextmanager
def private_directory(prefix: str = "coaxflow-"):
    """A fresh temporary directory only this user can enter (``mkdtemp``: mode 0700, a random
    name), removed with its contents when the block ends."""
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        yield Path(tmp)


# ---------------------------------------------------------------------------------------------
# files: a temporary beside the target, renamed into place
# ---------------------------------------------------------------------------------------------


def sibling_temporary(path) -> tuple[int, str]:
    """``(fd, name)`` of a new file beside ``path`` (``.NAME.XXXXXXXX`` + suffix: created with
    ``O_EXCL``, mode 0600, an unpredictable name), to be renamed over ``path``."""
    path = Path(path)
    return tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent if str(path.parent) else ".")


def _umask_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def final_mode(path) -> int:
    """The mode a file written to ``path`` gets: that of the regular file it replaces, else
    0666 less the umask (a symbolic link at ``path`` lends nothing)."""
    try:
        st = os.lstat(path)
    except OSError:
        return _umask_mode()
    return stat.S_IMODE(st.st_mode) if stat.S_ISREG(st.st_mode) else _umask_mode()


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; move it into place only if the block succeeds.

    The final file gets :func:`final_mode` (not the 0600 of the temporary).  On any exception
    (interrupts included) the temporary is removed and an existing file at ``path`` is left as it
    was.  A symbolic link at ``path`` is replaced by the file, never written through.
    """
    path = Path(path)
    fd, tmp = sibling_temporary(path)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, final_mode(path))
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_path`; returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------
# the compiled-kernel cache
# ---------------------------------------------------------------------------------------------


def regular_file(path) -> bool:
    """Whether ``path`` is a regular file, looked at with ``lstat`` (a symbolic link is not)."""
    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False


def trusted_entry(path) -> bool:
    """Whether ``path`` may be loaded from a cache: a regular file (not a symbolic link) owned by
    this user.  A missing file is not trusted either."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return stat.S_ISREG(st.st_mode) and st.st_uid == os.geteuid()


def _private_enough(path: Path) -> bool:
    """A real directory owned by this user that not everybody may write into (a group-writable
    one is allowed: with a umask of 002 that is every directory the user creates)."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return stat.S_ISDIR(st.st_mode) and st.st_uid == os.geteuid() and not st.st_mode & 0o002


def _clear_foreign(path: Path) -> bool:
    """Remove ``path`` unless it is missing or :func:`_private_enough`; ``False`` if that failed."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return True
    except OSError:
        return False
    if _private_enough(path):
        return True
    try:
        if stat.S_ISDIR(st.st_mode):
            shutil.rmtree(path)
        else:
            os.unlink(path)
    except OSError:
        return False
    return True


def _probe(path: Path) -> bool:
    try:
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError:
        return False
    return True


def cache_directory(path, what: str, *, bytecode: str = "__pycache__") -> Path:
    """The cache directory ``path`` (created 0700 with its missing parents), ready for entries.

    :class:`UnsafePathError` naming ``what`` if it is a symbolic link or not a directory.  The
    compilers' ``bytecode`` sub-directory (Python's and numba's caches), when present, must be a
    real directory of this user's that is not world-writable, else it is removed (entries there
    are loaded without a further look).  If the
    directory cannot be written or cleared, a per-user directory in the system's temporary
    directory is used (``coaxflow-kernels-UID``, 0700, this user's), else a fresh private one.
    """
    path = owned_directory(path, what, mode=0o700)
    if _probe(path) and _clear_foreign(path / bytecode):
        return path
    fallback = Path(tempfile.gettempdir()) / f"coaxflow-kernels-{os.geteuid()}"
    with contextlib.suppress(OSError):
        os.mkdir(fallback, 0o700)
    if _private_enough(fallback) and _clear_foreign(fallback / bytecode):
        return fallback
    return Path(tempfile.mkdtemp(prefix="coaxflow-kernels-"))


# ---------------------------------------------------------------------------------------------
# checks before any work
# ---------------------------------------------------------------------------------------------


def check_writable(path, option: str, *, suffixes: tuple[str, ...] | None = None) -> Path:
    """Validate an output path before any work is done; raise ``ValueError`` naming ``option``.

    The directory must exist and accept a new file (probed by creating and removing one), the
    path must not be a directory, its name must be short enough for the file system (with room for
    the temporary's prefix and suffix), and its suffix must be one of ``suffixes`` when given.
    """
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise ValueError(f"{option}: file name must end in {' or '.join(suffixes)}, got {_short_name(path.name)!r}")
    try:
        limit = os.pathconf(parent, "PC_NAME_MAX") if parent.is_dir() else 255
    except (OSError, ValueError):
        limit = 255
    if len(os.fsencode(path.name)) + 10 + len(path.suffix) > limit:  # the temporary is ".NAME.XXXXXXXX" + suffix
        raise ValueError(f"{option}: file name {_short_name(path.name)!r} is too long ({len(os.fsencode(path.name))} bytes; "
                         f"at most {limit - 10 - len(path.suffix)} here)")
    try:
        if not parent.is_dir():
            raise ValueError(f"{option}: directory {str(parent)!r} does not exist")
        if path.is_dir():
            raise ValueError(f"{option}: {str(path)!r} is a directory")
        fd, probe = sibling_temporary(path)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise ValueError(f"{option}: cannot write in {str(parent)!r} ({_describe_os_error(err)})") from None
    return path


def check_directory(path, option: str) -> Path:
    """An output directory: created if missing (with its parents), refused if it is a symbolic
    link or not a directory, and probed for writing (``ValueError`` naming ``option``)."""
    path = owned_directory(path, option)
    try:
        fd, probe = tempfile.mkstemp(prefix=".coaxflow-probe.", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise ValueError(f"{option}: cannot write in {str(path)!r} ({_describe_os_error(err)})") from None
    return path
