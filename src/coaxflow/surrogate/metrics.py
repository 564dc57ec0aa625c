"""Error measures of a surrogate on its test rows.

``l2_norm`` is the dissertation's "L2 norm error" (§7.3.4, Table 7-1): the Euclidean norm of the
residual over all test rows, √Σ(pred − true)², so it grows with the number of test rows; ``rmse`` =
l2_norm/√n_test does not. ``rel_l2`` = l2_norm/√Σtrue².
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["l2_norm", "rmse", "max_abs", "rel_l2", "metrics"]


def _residual(pred, true) -> np.ndarray:
    pred, true = np.asarray(pred, dtype=float).ravel(), np.asarray(true, dtype=float).ravel()
    if pred.shape != true.shape:
        raise ValueError(f"pred and true differ in length ({pred.size} vs {true.size})")
    return pred - true


def l2_norm(pred, true) -> float:
    """√Σ(pred − true)² over the rows."""
    return float(np.sqrt(np.sum(_residual(pred, true) ** 2)))


def rmse(pred, true) -> float:
    """√(Σ(pred − true)²/n): the root-mean-square error over the rows (units of the target, per ΩR).

    Examples
    --------
    >>> rmse([1.0, 2.0], [1.0, 4.0]), l2_norm([1.0, 2.0], [1.0, 4.0])
    (1.4142135623730951, 2.0)
    """
    e = _residual(pred, true)
    return float(np.sqrt(np.mean(e**2))) if e.size else math.nan


def max_abs(pred, true) -> float:
    """max |pred − true|."""
    e = _residual(pred, true)
    return float(np.max(np.abs(e))) if e.size else math.nan


def rel_l2(pred, true) -> float:
    """√Σ(pred − true)² / √Σtrue²."""
    t = np.asarray(true, dtype=float).ravel()
    return l2_norm(pred, t) / float(np.sqrt(np.sum(t**2)))


def metrics(pred, true, *, n_train: int | None = None) -> dict:
    """All measures in one dict (``n_test`` = number of rows; ``n_train`` when given)."""
    out = {"l2_norm": l2_norm(pred, true), "rmse": rmse(pred, true), "max_abs": max_abs(pred, true),
           "rel_l2": rel_l2(pred, true), "n_test": int(np.asarray(true).size)}
    if n_train is not None:
        out["n_train"] = int(n_train)
    return out
