"""``xgboost``: gradient-boosted regression trees over (r̄, d, σ, γ), the model of Chapter 7.

The dissertation tunes three hyperparameters (§7.3): the number of trees NT (``trees``), their
maximum depth MD (``max_depth``) and the learning rate LR (``learning_rate``); L2 regularization had
"little to no effect" (§7.3.4) and stays at xgboost's default.  The four sets of Table 7-1 are
:data:`TABLE_7_1`.  The defaults are set 4, the best one at a 20 % test size.

Training is deterministic for a fixed seed: ``n_jobs = 1`` by default, and the default ``hist``
method bins each feature at its distinct values (the Chapter 7 grid has at most 101 per feature,
below xgboost's 256 bins), so no sampling is involved.
"""

from __future__ import annotations

import numpy as np

from coaxflow.surrogate._base import Param, Surrogate

__all__ = ["XGBoostSurrogate", "TABLE_7_1"]

#: Table 7-1: set number → (MD, LR, NT) and the printed L2 norm at test sizes 20, 50, 80 %.
TABLE_7_1 = {
    1: {"max_depth": 2, "learning_rate": 0.15, "trees": 1000, "l2_printed": (8.28, 8.04, 8.95)},
    2: {"max_depth": 5, "learning_rate": 0.05, "trees": 1000, "l2_printed": (0.86, 1.27, 1.05)},
    3: {"max_depth": 10, "learning_rate": 0.01, "trees": 1000, "l2_printed": (0.45, 0.44, 0.48)},
    4: {"max_depth": 10, "learning_rate": 0.05, "trees": 200, "l2_printed": (0.33, 0.46, 0.49)},
}


class XGBoostSurrogate(Surrogate):
    name = "xgboost"
    PARAMS = {
        "max_depth": Param(int, 10, "maximum depth of each tree (MD)", low=1, high=64),
        "learning_rate": Param(float, 0.05, "learning rate / shrinkage (LR)", low=1e-6, high=1.0),
        "trees": Param(int, 200, "number of trees (NT)", low=1, high=100000),
        "reg_lambda": Param(float, 1.0, "L2 regularization of the leaf weights", low=0.0),
        "tree_method": Param(str, "hist", "xgboost tree construction", choices=("hist", "exact", "approx")),
        "n_jobs": Param(int, 1, "threads used by xgboost", low=1, high=256),
    }

    def _regressor(self):
        import xgboost as xgb

        h = self.hyperparameters
        return xgb.XGBRegressor(
            max_depth=h["max_depth"], learning_rate=h["learning_rate"], n_estimators=h["trees"],
            reg_lambda=h["reg_lambda"], tree_method=h["tree_method"], n_jobs=h["n_jobs"],
            random_state=self.seed, objective="reg:squarederror",
        )

    def _fit(self, X, y):
        self._model = self._regressor().fit(X, y)

    def _predict(self, X, trees: int | None = None):
        if trees is None:
            return self._model.predict(X)
        return self._model.predict(X, iteration_range=(0, int(trees)))

    def predict(self, frame, *, trees: int | None = None) -> np.ndarray:
        """Predicted ``V_L``; ``trees`` uses only the first that many trees (the NT axis of Figs. 7-4 to 7-10)."""
        if trees is None:
            return super().predict(frame)
        if not (1 <= int(trees) <= self.hyperparameters["trees"]):
            raise ValueError(f"trees must be in [1, {self.hyperparameters['trees']}], got {trees}")
        from coaxflow.surrogate.data import check_frame

        check_frame(frame, self.features, what="prediction frame")
        return np.asarray(self._predict(frame[list(self.features)].to_numpy(dtype=float), trees), dtype=float)

    def _arrays(self):
        raw = self._model.get_booster().save_raw(raw_format="ubj")
        return {"booster": np.frombuffer(bytes(raw), dtype=np.uint8)}

    def _restore(self, arrays, meta):
        self._model = self._regressor()
        self._model.load_model(bytearray(arrays["booster"].tobytes()))
