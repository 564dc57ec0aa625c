"""Saving and loading trained surrogates.

A model file is a NumPy ``.npz`` archive (a zip) holding the trained state as numeric arrays and
one JSON metadata record: format and version, model name, feature names, target, hyperparameters,
seed, training split, row counts, the test metrics measured at training, and the package and library
versions.  Nothing is pickled, so loading never runs code from the file.  No time stamp is stored:
the same data, split, seed and hyperparameters give a byte-identical file.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np

from coaxflow.surrogate.data import FEATURES, SurrogateError

__all__ = ["save", "load", "FORMAT", "FORMAT_VERSION"]

FORMAT = "coaxflow-surrogate"
FORMAT_VERSION = 1
_META = "__metadata__"


def _library_versions(name: str) -> dict:
    import importlib.metadata as md

    out = {}
    for lib in {"xgboost": ("xgboost",), "shape-gp": ("scikit-learn", "scipy"), "shape-rbf": ("scipy",),
                     "multi-fidelity": ("scikit-learn", "scipy")}.get(name, ()):
        try:
            out[lib] = md.version(lib)
        except md.PackageNotFoundError:
            pass
    return out


def to_bytes(model) -> bytes:
    """The model file's content (what :func:`save` writes)."""
    from coaxflow._version import __version__

    meta = {"format": FORMAT, "format_version": FORMAT_VERSION, **model.metadata(),
            "coaxflow_version": __version__, "libraries": _library_versions(model.name)}
    arrays = {k: np.ascontiguousarray(v) for k, v in model.state_arrays().items()}
    if _META in arrays:
        raise ValueError(f"array name {_META!r} is reserved")
    buf = io.BytesIO()
    # fixed member order and time stamps (np.savez writes zip entries without varying content)
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, arr in [(_META, np.array(json.dumps(meta, sort_keys=True)))] + sorted(arrays.items()):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            member = io.BytesIO()
            np.lib.format.write_array(member, arr, allow_pickle=False)
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


def save(model, path) -> Path:
    """Write ``model`` to ``path`` atomically (nothing is left at ``path`` if writing fails)."""
    from coaxflow._io import atomic_path

    path = Path(path)
    data = to_bytes(model)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path


def read_metadata(path) -> tuple[dict, dict]:
    """(metadata, arrays) of a model file; :class:`SurrogateError` if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise SurrogateError(f"{path}: no such model file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except Exception:  # noqa: BLE001 - anything unreadable is "not a model file"
        raise SurrogateError(f"{path}: not a coaxflow surrogate model file (unreadable)") from None
    try:
        meta = json.loads(str(arrays.pop(_META)))
    except (KeyError, ValueError, RecursionError):  # RecursionError: JSON nested too deeply
        raise SurrogateError(f"{path}: not a coaxflow surrogate model file (no metadata)") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise SurrogateError(f"{path}: not a coaxflow surrogate model file")
    if meta.get("format_version") != FORMAT_VERSION:
        raise SurrogateError(f"{path}: model file format version {meta.get('format_version')!r} is not "
                             f"supported (this coaxflow reads version {FORMAT_VERSION})")
    return meta, arrays


def load(path, *, features=FEATURES):
    """Load a trained model.

    ``features``: the feature names the caller will predict with (default :data:`FEATURES`); a model
    trained on other features is refused with a message naming both lists.  Pass ``features=None``
    to accept any.
    """
    meta, arrays = read_metadata(path)
    try:
        return _build(path, meta, arrays, features)
    except SurrogateError as err:
        msg = str(err)
        raise SurrogateError(msg if msg.startswith(f"{path}:") else f"{path}: {msg}") from None
    except (KeyError, ValueError, TypeError, IndexError, AttributeError, RecursionError) as err:
        raise SurrogateError(f"{path}: damaged {str(meta.get('model'))[:40]!r} model file "
                             f"({type(err).__name__}: {str(err)[:200]})") from None


def _build(path, meta: dict, arrays: dict, features):
    """The model of a file's metadata and arrays, checked by one prediction (any failure is a
    damaged file: :func:`load` names it)."""
    import pandas as pd

    from coaxflow.surrogate.registry import model_class

    got = meta.get("features", [])
    if not (isinstance(got, list) and got and all(isinstance(f, str) for f in got)):
        raise SurrogateError(f"features: expected a list of column names, got {str(got)[:80]}")
    if features is not None and got != list(features):
        raise SurrogateError(f"model was trained on features {got}, expected {list(features)} "
                             f"(retrain it on these columns, or load with features=None)")
    seed = meta.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise SurrogateError(f"seed: expected an integer >= 0, got {str(seed)[:40]!r}")
    hp = meta.get("hyperparameters", {})
    if not isinstance(hp, dict):
        raise SurrogateError(f"hyperparameters: expected a table of values, got {type(hp).__name__}")
    cls = model_class(meta.get("model"))
    model = cls(features=got, seed=seed, **hp)
    reserved = {"format", "format_version", "model", "features", "target", "seed", "hyperparameters"}
    model.info = {k: v for k, v in meta.items() if k not in reserved}
    model.restore(arrays, meta)
    try:  # the arrays must fit the features: one prediction at a mid point
        model.predict(pd.DataFrame({f: [0.5] for f in got}))
    except SurrogateError:
        pass  # a domain check of the inputs, not damage
    return model
