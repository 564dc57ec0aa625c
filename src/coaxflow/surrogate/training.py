"""Train a registered model on a split of the table, and evaluate a trained one."""

from __future__ import annotations

import inspect

from coaxflow.surrogate.data import TARGET, SurrogateError, check_frame
from coaxflow.surrogate.metrics import metrics
from coaxflow.surrogate.registry import create
from coaxflow.surrogate.splits import parse_split

__all__ = ["train", "evaluate"]


def train(frame, model: str = "xgboost", split="random:0.2", *, seed: int = 0, features=None, low=None, **hyperparameters):
    """Fit ``model`` on the training rows of ``split`` and measure it on the test rows.

    ``low``: the low-fidelity table of a model that needs one (``multi-fidelity``; then ``frame``
    is the high-fidelity table, the one split); every one of its rows is used for training.

    Returns ``(trained model, metrics)``; the metrics (``l2_norm``, ``rmse``, ``max_abs``, ``rel_l2``,
    ``n_train``, ``n_test``) are also stored in the model's metadata with the split and seed.
    The seed drives the random split and the model's own randomness.
    """
    sp = parse_split(split)
    est = create(model, features=features, seed=seed, **hyperparameters)  # checks names before any work
    check_frame(frame, (*est.features, TARGET), what="data")
    train_mask, test_mask = sp.masks(frame, seed)
    needs_low = "low" in inspect.signature(est.fit).parameters
    if low is not None and not needs_low:
        raise SurrogateError(f"--high: model {est.name!r} trains on one table (only multi-fidelity takes a low and a high one)")
    if needs_low:
        est.fit(frame[train_mask], low=low)
    else:
        est.fit(frame[train_mask])
    test = frame[test_mask]
    m = metrics(est.predict(test), test[TARGET].to_numpy(dtype=float), n_train=int(train_mask.sum()))
    source = frame.attrs.get("source")  # a DataFrame (check_frame) always has attrs
    est.info.update(split=str(sp), n_rows=int(len(frame)), n_test=m["n_test"], metrics=m,
                    **({"data_source": str(source)} if source else {}))
    return est, m


def evaluate(model, frame, *, held_out: bool = False) -> dict:
    """Metrics of a trained model on ``frame``: every row, or (``held_out``) only the rows its
    training split held out (meaningful on the table it was trained on)."""
    check_frame(frame, (*model.features, TARGET), what="data")
    rows = frame
    if held_out:
        split = model.info.get("split")
        if not split:
            raise SurrogateError("--held-out: the model records no training split")
        _, test_mask = parse_split(split).masks(frame, model.seed)
        rows = frame[test_mask]
    out = metrics(model.predict(rows), rows[TARGET].to_numpy(dtype=float))
    if "n_train" in model.info:
        out["n_train"] = int(model.info["n_train"])
    return out


