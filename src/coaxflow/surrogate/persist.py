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
    for lib in {"xgboost": ("xgboost",), "shape-gp": ("scikit-learn", "scipy"), "shape-rbf": ("scipy",)}.get(name, ()):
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
    except (KeyError, ValueError):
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
    from coaxflow.surrogate.registry import model_class

    meta, arrays = read_metadata(path)
    got = list(meta.get("features", []))
    if features is not None and got != list(features):
        raise SurrogateError(f"{path}: model was trained on features {got}, expected {list(features)} "
                             f"(retrain it on these columns, or load with features=None)")
    cls = model_class(meta.get("model"))
    hp = dict(meta.get("hyperparameters", {}))
    model = cls(features=got, seed=int(meta.get("seed", 0)), **hp)
    reserved = {"format", "format_version", "model", "features", "target", "seed", "hyperparameters"}
    model.info = {k: v for k, v in meta.items() if k not in reserved}
    try:
        model.restore(arrays, meta)
    except (KeyError, ValueError) as err:
        raise SurrogateError(f"{path}: damaged {meta.get('model')!r} model file ({err})") from None
    return model
