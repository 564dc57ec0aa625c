"""The checkpoint directory: ``sweep.json`` (what the sweep is) and one ``case-NNNNNN.npz`` per finished case.

Layout (format :data:`~coaxflow.sweep.plan.CHECKPOINT_FORMAT`, part of every fingerprint):

* ``sweep.json``: ``format``, ``coaxflow_version``, ``fingerprint``, ``n_cases``, ``axes`` (dotted
  key → values), ``base`` (the base configuration mapping) and ``reduce`` (the reduction's name).
* ``case-NNNNNN.npz`` (``NNNNNN`` the case index, six digits at least): ``__head__`` (JSON text:
  ``fingerprint``, ``index``, ``scalars``, ``seconds``), ``__meta__`` (the record's JSON metadata)
  and the record's arrays ``v0``, ``v1``, ... (:mod:`coaxflow.sweep.case`).

Every file is written to a temporary name beside it (``.case-...``, ``.sweep.json...``) and
renamed, so a file there is always whole; a case file that cannot be read, is not a regular
file (a symbolic link, say), or belongs to another sweep, is run again.  The directory itself is
refused (:class:`~coaxflow.paths.UnsafePathError`) when it is a symbolic link (:mod:`coaxflow.paths`).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
from pathlib import Path

import numpy as np

from coaxflow._version import __version__
from coaxflow.config import ConfigError
from coaxflow.paths import atomic_path, existing_directory, owned_directory, regular_file
from coaxflow.sweep.plan import CHECKPOINT_FORMAT, SweepPlan, short_repr

__all__ = ["CheckpointError", "case_path", "write_case", "read_case", "manifest", "load_checkpoint", "prepare_checkpoint"]

_CASE_FILE = re.compile(r"^case-(\d+)\.npz$")
_MANIFEST = "sweep.json"
_WHAT = "checkpoint directory"


class CheckpointError(ConfigError):
    """A checkpoint directory that cannot be used for this sweep (one line, names the directory)."""


def case_path(checkpoint: Path, k: int) -> Path:
    """The file of case ``k`` in the directory ``checkpoint``."""
    return checkpoint / f"case-{k:06d}.npz"


def write_case(checkpoint: Path, rec: dict, fingerprint: str) -> None:
    """Save an ``ok`` record of the sweep ``fingerprint`` atomically (refused if ``checkpoint`` has
    become a symbolic link)."""
    existing_directory(checkpoint, _WHAT)
    head = json.dumps({"fingerprint": fingerprint, "index": rec["index"], "scalars": rec["scalars"], "seconds": rec["seconds"]})
    with atomic_path(case_path(checkpoint, rec["index"])) as tmp:
        np.savez(tmp, __head__=np.array(head), __meta__=np.array(rec["meta"]), **rec["arrays"])


def read_case(path: Path, fingerprint: str, k: int) -> dict | None:
    """A checkpointed case, or ``None`` if the file is unreadable, not a regular file (a symbolic
    link is not followed) or belongs to another sweep."""
    if not regular_file(path):
        return None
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


def manifest(plan: SweepPlan) -> dict:
    """The content of ``sweep.json`` for ``plan``."""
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


def _first_difference(old: dict, new: dict) -> str | None:
    keys = [k for k in dict.fromkeys([*old, *new]) if old.get(k) != new.get(k)]
    return keys[0] if keys else None


def _mismatch(old: dict, new: dict) -> str:
    """What differs between a checkpoint's sweep and this one, in a few words."""
    if old.get("coaxflow_version") != new["coaxflow_version"] or old.get("format") != new["format"]:
        return f"it was written by coaxflow {old.get('coaxflow_version')} (checkpoint format {old.get('format')}), this is {new['coaxflow_version']}"
    if old.get("axes") != new["axes"]:
        oa, na = old.get("axes") or {}, new["axes"]
        key = _first_difference(oa, na) or "?"
        return f"the [sweep] table differs at {key} (was {short_repr(oa.get(key))}, now {short_repr(na.get(key))})"
    ob, nb = _flat(old.get("base")), _flat(new["base"])
    key = _first_difference(ob, nb)
    if key is not None:
        return f"the base configuration differs at {key} (was {short_repr(ob.get(key))}, now {short_repr(nb.get(key))})"
    if old.get("reduce") != new["reduce"]:
        return f"the per-case reduction differs (was {old.get('reduce')}, now {new['reduce']})"
    return "its cases differ from this sweep's"


def load_checkpoint(checkpoint: Path, plan: SweepPlan, resume: bool) -> dict[int, dict]:
    """Check the checkpoint directory against this sweep (nothing is written); return its finished cases.

    An absent or empty directory gives no cases.  One that holds a sweep is refused without
    ``resume`` and when it belongs to another sweep (:class:`CheckpointError` saying what differs);
    a symbolic link or a file at ``checkpoint`` is refused (:class:`~coaxflow.paths.UnsafePathError`).
    """
    checkpoint = Path(checkpoint)
    manifest_path = checkpoint / _MANIFEST
    if os.path.lexists(checkpoint) and not checkpoint.is_symlink() and not checkpoint.is_dir():
        raise CheckpointError(f"checkpoint: {str(checkpoint)!r} exists and is not a directory")
    existing = existing_directory(checkpoint, _WHAT) and (os.path.lexists(manifest_path) or any(_CASE_FILE.match(p.name) for p in checkpoint.iterdir()))
    if not existing:
        return {}
    if not resume:
        raise CheckpointError(f"checkpoint: {str(checkpoint)!r} holds finished cases of an earlier run; resume that sweep (resume=True, or --resume) or remove the directory")
    try:
        if not regular_file(manifest_path):
            raise OSError(f"{manifest_path} is not a regular file")
        old = json.loads(manifest_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise CheckpointError(f"checkpoint: {str(manifest_path)!r} is missing or unreadable; remove {str(checkpoint)!r} to start again") from None
    if old.get("fingerprint") != plan.fingerprint:
        raise CheckpointError(
            f"checkpoint: cannot resume, {str(checkpoint)!r} belongs to a different sweep: {_mismatch(old, manifest(plan))}; "
            "remove the directory or choose another output"
        )
    done = {}
    for p in checkpoint.iterdir():
        m = _CASE_FILE.match(p.name)
        if m and int(m.group(1)) < len(plan):
            rec = read_case(p, plan.fingerprint, int(m.group(1)))
            if rec is not None:
                done[rec["index"]] = rec
    return done


def prepare_checkpoint(checkpoint: Path, plan: SweepPlan) -> None:
    """Create the directory (never through a symbolic link) and its ``sweep.json``; drop
    temporaries of writes cut short by a kill."""
    checkpoint = owned_directory(checkpoint, _WHAT)
    for p in checkpoint.iterdir():
        if p.name.startswith((".case-", f".{_MANIFEST}.")):
            with contextlib.suppress(OSError):
                p.unlink()
    manifest_path = checkpoint / _MANIFEST
    if not regular_file(manifest_path):
        with atomic_path(manifest_path) as tmp:
            tmp.write_text(json.dumps(manifest(plan), indent=1, default=str), encoding="utf-8")
