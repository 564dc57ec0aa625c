"""Surrogates of the lower-disk velocity V_L(r̄; d, σ, γ) (Chapter 7), and ones that interpolate.

Python API::

    from coaxflow import surrogate
    model, scores = surrogate.train(frame, "shape-rbf", "intermediate:0.05", seed=0)
    surrogate.save(model, "vl.npz")
    surrogate.load("vl.npz").predict(frame)   # frame: DataFrame with r, spacing, sigma, lock_number

Models (:data:`MODELS`): ``xgboost`` (the dissertation's gradient-boosted trees), ``shape-rbf`` and
``shape-gp`` (the velocity as a finite sum of the inflow shape functions in r̄, interpolated across
cases).  Splits: ``random:F`` and ``intermediate:DR`` (:mod:`coaxflow.surrogate.splits`).  Metrics:
:mod:`coaxflow.surrogate.metrics`.  Heavy libraries (xgboost, scikit-learn) load only when a model
that needs them is created or loaded.  See docs/surrogates.md.
"""

from coaxflow.surrogate.data import FEATURES, TARGET, SurrogateError, check_frame, read_table
from coaxflow.surrogate.metrics import l2_norm, max_abs, metrics, rel_l2, rmse
from coaxflow.surrogate.persist import load, save
from coaxflow.surrogate.registry import MODELS, create, model_class
from coaxflow.surrogate.splits import Split, parse_split
from coaxflow.surrogate.training import evaluate, train

__all__ = [
    "FEATURES", "TARGET", "SurrogateError", "check_frame", "read_table",
    "l2_norm", "rmse", "max_abs", "rel_l2", "metrics",
    "load", "save", "MODELS", "create", "model_class", "Split", "parse_split", "train", "evaluate",
]
