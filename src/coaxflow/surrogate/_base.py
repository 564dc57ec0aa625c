"""What every surrogate shares: typed hyperparameters, input checks, metadata for saving.

A surrogate is trained on a table with the feature columns (default :data:`FEATURES`) and the
target ``V_L``, and predicts ``V_L`` for any frame with the feature columns.  Its public interface:
:meth:`~Surrogate.fit`, :meth:`~Surrogate.predict`, and for saving and loading
(:mod:`coaxflow.surrogate.persist`) :meth:`~Surrogate.metadata`, :meth:`~Surrogate.state_arrays`
and :meth:`~Surrogate.restore`.  Subclasses implement the hooks behind them: ``_fit(X, y)``,
``_predict(X)``, ``_arrays()`` and ``_restore(arrays, meta)``; ``X`` holds the feature columns in
the order of :attr:`Surrogate.features`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from coaxflow.surrogate.data import FEATURES, TARGET, SurrogateError, check_frame

__all__ = ["Param", "Surrogate"]


@dataclass(frozen=True)
class Param:
    """One hyperparameter: its type, default, allowed range or choices, and a one-line help."""

    kind: type
    default: Any
    help: str
    low: float | None = None
    high: float | None = None
    choices: tuple | None = None
    auto: bool = False  # the string "auto" is also accepted

    def coerce(self, name: str, value) -> Any:
        """Convert (a CLI string, say) and check; raise :class:`SurrogateError` naming ``name``."""
        if self.auto and value == "auto":
            return "auto"
        try:
            if self.kind is int:
                if isinstance(value, bool) or (isinstance(value, float) and not float(value).is_integer()):
                    raise ValueError
                v = int(value) if not isinstance(value, str) else int(value.strip())
            elif self.kind is float:
                if isinstance(value, bool):
                    raise ValueError
                v = float(value)
            else:
                v = str(value)
        except (TypeError, ValueError):
            extra = " or 'auto'" if self.auto else ""
            raise SurrogateError(f"{name}: expected {'an integer' if self.kind is int else 'a number' if self.kind is float else 'text'}"
                                 f"{extra}, got {value!r}") from None
        if self.kind is float and not math.isfinite(v):
            raise SurrogateError(f"{name}: must be finite, got {value!r}")
        if self.choices is not None and v not in self.choices:
            raise SurrogateError(f"{name}: expected one of {', '.join(map(str, self.choices))}, got {value!r}")
        if self.low is not None and v < self.low:
            raise SurrogateError(f"{name}: must be >= {self.low:g}, got {value!r}")
        if self.high is not None and v > self.high:
            raise SurrogateError(f"{name}: must be <= {self.high:g}, got {value!r}")
        return v


class Surrogate:
    """Base class of the registered models (see :mod:`coaxflow.surrogate.registry`)."""

    name: ClassVar[str] = ""
    PARAMS: ClassVar[dict[str, Param]] = {}
    #: features a model cannot do without (the structured models need r̄ and d).
    REQUIRED_FEATURES: ClassVar[tuple[str, ...]] = ()

    def __init__(self, *, features=FEATURES, seed: int = 0, **hyperparameters):
        features = tuple(str(f) for f in features)
        if not features or len(set(features)) != len(features):
            raise SurrogateError(f"features: expected distinct column names, got {list(features)}")
        if TARGET in features:
            raise SurrogateError(f"features: the target {TARGET!r} cannot be a feature")
        missing = [f for f in self.REQUIRED_FEATURES if f not in features]
        if missing:
            raise SurrogateError(f"features: model {self.name!r} needs {', '.join(map(repr, missing))}")
        self.features = features
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise SurrogateError(f"seed: expected an integer >= 0, got {seed!r}")
        self.seed = int(seed)
        unknown = sorted(set(hyperparameters) - set(self.PARAMS))
        if unknown:
            raise SurrogateError(f"{unknown[0]}: model {self.name!r} has no such hyperparameter "
                                 f"(it has {', '.join(self.PARAMS) or 'none'})")
        self.hyperparameters = {k: p.coerce(k, hyperparameters.get(k, p.default)) for k, p in self.PARAMS.items()}
        #: provenance written on save: split, n_train, test metrics, data source ...
        self.info: dict[str, Any] = {}
        self._fitted = False

    # ------------------------------------------------------------------ public API
    def fit(self, frame) -> "Surrogate":
        """Train on every row of ``frame`` (columns: the features and ``V_L``)."""
        check_frame(frame, (*self.features, TARGET), what="training data")
        X = frame[list(self.features)].to_numpy(dtype=float)
        y = frame[TARGET].to_numpy(dtype=float)
        try:
            self._fit(X, y)
        except SurrogateError:
            raise
        except (ValueError, TypeError, np.linalg.LinAlgError) as err:  # e.g. scipy on a table too small to fit
            raise SurrogateError(f"training data: model {self.name!r} cannot be fitted to these {len(y)} rows "
                                 f"({type(err).__name__}: {' '.join(str(err).split())[:200]})") from None
        self._fitted = True
        self.info["n_train"] = int(len(y))
        return self

    def predict(self, frame) -> np.ndarray:
        """Predicted ``V_L`` for each row of ``frame`` (a DataFrame with the feature columns)."""
        if not self._fitted:
            raise SurrogateError(f"model {self.name!r} is not trained")
        check_frame(frame, self.features, what="prediction frame")
        return np.asarray(self._predict(frame[list(self.features)].to_numpy(dtype=float)), dtype=float)

    def metadata(self) -> dict:
        """Everything :func:`coaxflow.surrogate.save` stores besides the arrays."""
        return {"model": self.name, "features": list(self.features), "target": TARGET, "seed": self.seed,
                "hyperparameters": dict(self.hyperparameters), **self.info}

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The trained state as named numeric arrays (no pickles): what :func:`coaxflow.surrogate.save`
        stores beside :meth:`metadata`."""
        if not self._fitted:
            raise SurrogateError(f"model {self.name!r} is not trained; there is nothing to save")
        return self._arrays()

    def restore(self, arrays: dict[str, np.ndarray], meta: dict) -> "Surrogate":
        """Take back a trained state: ``arrays`` from :meth:`state_arrays` and ``meta`` from
        :meth:`metadata` of a model of this class built with the same features, seed and
        hyperparameters (what :func:`coaxflow.surrogate.load` reads).  ``KeyError`` or
        ``ValueError`` if they do not hold such a state."""
        self._restore(arrays, meta)
        self._fitted = True
        return self

    def __repr__(self) -> str:
        hp = ", ".join(f"{k}={v!r}" for k, v in self.hyperparameters.items())
        return f"{type(self).__name__}({hp}, seed={self.seed})"

    # ------------------------------------------------------------------ for subclasses
    def _fit(self, X: np.ndarray, y: np.ndarray) -> None:
        raise NotImplementedError

    def _predict(self, X: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _arrays(self) -> dict[str, np.ndarray]:
        """The trained state as named numeric arrays (no pickles); see :meth:`state_arrays`."""
        raise NotImplementedError

    def _restore(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        """Set the trained state from what :meth:`_arrays` and :meth:`metadata` gave; see :meth:`restore`."""
        raise NotImplementedError

    def column(self, name: str) -> int:
        return self.features.index(name)
