"""Model assembly: each fidelity level turns its parameters into a :class:`~coaxflow.system.DelaySystem`.

A model never integrates.  :data:`MODELS` maps the config's ``[model] kind`` to the model class
(:class:`~coaxflow.models.base.RotorModel`); each class carries its ``[model]`` table
(``config_table``), ``from_config(config)``, ``system()``, ``load_targets(trim)`` and
``state_groups()``.
"""

from coaxflow.models.base import ROLE_NAMES, RotorModel
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.infinite import InfiniteBladeCoaxial, Stations
from coaxflow.models.poc import Flapping, PocCoaxialRotor, PocSingleRotor

#: The model kinds, by ``[model] kind``.
MODELS: dict[str, type[RotorModel]] = {
    cls.kind: cls for cls in (PocSingleRotor, PocCoaxialRotor, InfiniteBladeCoaxial, FiniteBladeCoaxial)
}

__all__ = [
    "MODELS", "RotorModel", "ROLE_NAMES", "Flapping", "PocSingleRotor", "PocCoaxialRotor", "InfiniteBladeCoaxial",
    "FiniteBladeCoaxial", "Stations", "build_model",
]


def build_model(config) -> RotorModel:
    """The model object for a validated :class:`~coaxflow.config.Config`."""
    return MODELS[config.model.kind].from_config(config)
