"""The registered surrogate models: name → module, class and one-line description.

Modules are imported only when a model is used, so listing the models (and ``import coaxflow``)
needs neither xgboost nor scikit-learn.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from coaxflow.surrogate.data import SurrogateError

__all__ = ["ModelInfo", "MODELS", "model_class", "create"]


@dataclass(frozen=True)
class ModelInfo:
    name: str
    module: str
    cls: str
    description: str
    #: tables the model trains on: 1, or 2 (a low- and a high-fidelity one: ``fit(high, low=low)``)
    levels: int = 1


MODELS: dict[str, ModelInfo] = {
    info.name: info
    for info in (
        ModelInfo("xgboost", "coaxflow.surrogate.boosted", "XGBoostSurrogate",
                  "gradient-boosted trees over (r, d, sigma, gamma), xgboost library: the Chapter 7 model"),
        ModelInfo("shape-rbf", "coaxflow.surrogate.shape_rbf", "ShapeRBFSurrogate",
                  "inflow shape functions in r fitted per case, interpolated over (d, sigma, gamma) by an RBF spline (scipy)"),
        ModelInfo("shape-gp", "coaxflow.surrogate.shape_gp", "ShapeGPSurrogate",
                  "inflow shape functions in r fitted per case, interpolated over (d, sigma, gamma) by a Gaussian process (scikit-learn)"),
        ModelInfo("multi-fidelity", "coaxflow.surrogate.multifidelity", "MultiFidelitySurrogate",
                  "high = rho(x) * low + delta(x) (Kennedy-O'Hagan): a shape model of a dense low-harmonic table plus one "
                  "of the discrepancy on a sparse high-harmonic table (train with --high)", levels=2),
    )
}


def model_class(name: str):
    """The class registered as ``name``; :class:`SurrogateError` for an unknown name."""
    info = MODELS.get(str(name))
    if info is None:
        raise SurrogateError(f"--model: unknown model {name!r}; choose one of {', '.join(MODELS)}")
    try:
        module = importlib.import_module(info.module)
    except ImportError as err:  # an optional dependency is missing
        raise SurrogateError(f"--model: {name!r} needs {err.name or err} "
                             f"(pip install -e \".[surrogate]\")") from None
    return getattr(module, info.cls)


def create(name: str, *, features=None, seed: int = 0, **hyperparameters):
    """A new, untrained model ``name`` with the given hyperparameters."""
    from coaxflow.surrogate.data import FEATURES

    return model_class(name)(features=FEATURES if features is None else features, seed=seed, **hyperparameters)
