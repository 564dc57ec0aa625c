"""Model assembly: each fidelity level turns its parameters into a :class:`~coaxflow.system.DelaySystem`.

A model never integrates.  :data:`MODELS` maps the config's ``[model] kind`` to the model class;
each class has ``from_config(model_table)``, ``system()``, ``load_targets(trim_table)`` and
``state_groups()`` (which state rows form ``alpha_U``, ``b_U``, ...).
"""

from coaxflow.models.poc import Flapping, PocCoaxialRotor, PocSingleRotor

MODELS = {
    "poc-single": PocSingleRotor,
    "poc-coaxial": PocCoaxialRotor,
}

__all__ = ["MODELS", "Flapping", "PocSingleRotor", "PocCoaxialRotor", "build_model"]


def build_model(model_config):
    """The model object for a validated ``[model]`` table."""
    return MODELS[model_config.kind].from_config(model_config)
