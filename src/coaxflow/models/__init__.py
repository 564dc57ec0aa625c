"""Model assembly: each fidelity level turns its parameters into a :class:`~coaxflow.system.DelaySystem`.

A model never integrates.  :data:`MODELS` maps the config's ``[model] kind`` to the model class;
each class has ``from_config(model_table)``, ``system()``, ``load_targets(trim_table)`` and
``state_groups()`` (which state rows form ``alpha_U``, ``b_U``, ...).
"""

from coaxflow.models.infinite import InfiniteBladeCoaxial, Stations
from coaxflow.models.poc import Flapping, PocCoaxialRotor, PocSingleRotor

MODELS = {
    "poc-single": PocSingleRotor,
    "poc-coaxial": PocCoaxialRotor,
    "infinite-blade": InfiniteBladeCoaxial,
}

__all__ = ["MODELS", "Flapping", "PocSingleRotor", "PocCoaxialRotor", "InfiniteBladeCoaxial", "Stations", "build_model"]


def build_model(config):
    """The model object for a validated :class:`~coaxflow.config.Config` (its ``[model]`` and ``[output]``)."""
    cls = MODELS[config.model.kind]
    if cls is InfiniteBladeCoaxial:
        return cls.from_config(config.model, config.output)
    return cls.from_config(config.model)
