"""Model assembly: each fidelity level turns its parameters into a :class:`~coaxflow.system.DelaySystem`.

A model never integrates.  :data:`MODELS` maps the config's ``[model] kind`` to the model class
(:class:`~coaxflow.models.base.RotorModel`); each class carries its ``[model]`` table
(``config_table``), ``from_config(config)``, ``system()``, ``load_targets(trim)``,
``state_groups()``, ``output_dims()``, ``velocity_maps(r, psi_deg)`` and the rest of the interface.
:func:`register_model` adds a kind (the configuration then accepts it).
"""

from coaxflow.models.base import ROLE_NAMES, DiskFieldUnavailable, ModelBase, RotorModel, Stations
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping, PocCoaxialRotor, PocSingleRotor

#: The model kinds, by ``[model] kind``.
MODELS: dict[str, type[RotorModel]] = {
    cls.kind: cls for cls in (PocSingleRotor, PocCoaxialRotor, InfiniteBladeCoaxial, FiniteBladeCoaxial)
}

__all__ = [
    "MODELS", "RotorModel", "ROLE_NAMES", "Flapping", "PocSingleRotor", "PocCoaxialRotor", "InfiniteBladeCoaxial",
    "FiniteBladeCoaxial", "Stations", "build_model", "register_model", "ModelBase", "DiskFieldUnavailable",
]

_LISTENERS: list = []


def register_model(cls: type[RotorModel]) -> type[RotorModel]:
    """Add a model kind to :data:`MODELS` (usable as a class decorator); the configuration's
    ``[model]`` table then accepts ``kind = cls.kind`` with ``cls.config_table``'s keys.

    Raises ValueError when the kind is already registered to another class or when the class lacks
    a member of :class:`~coaxflow.models.base.RotorModel`.
    """
    missing = [name for name in ("kind", "config_table", "description", "pitch_units", "disk_field", "roles", "inputs",
                                 "from_config", "system", "state_groups", "state_group_coords", "output_dims",
                                 "load_targets", "trim_summary", "velocity_maps") if not hasattr(cls, name)]  # fmt: skip
    if missing:
        raise ValueError(f"model class {cls.__name__} lacks {', '.join(missing)} (see coaxflow.models.base.RotorModel)")
    other = MODELS.get(cls.kind)
    if other is not None and other is not cls:
        raise ValueError(f"kind {cls.kind!r} is already registered to {other.__name__}")
    MODELS[cls.kind] = cls
    for listener in _LISTENERS:
        listener()
    return cls


def on_register(listener) -> None:
    """Call ``listener()`` after every :func:`register_model` (the configuration rebuilds its union)."""
    _LISTENERS.append(listener)


def build_model(config) -> RotorModel:
    """The model object for a validated :class:`~coaxflow.config.Config`.

    Parameters
    ----------
    config : Config
        A validated configuration; ``config.model.kind`` picks the class from :data:`MODELS`.

    Returns
    -------
    RotorModel
        The model; ``model.system()`` assembles its :class:`~coaxflow.system.DelaySystem`.

    Examples
    --------
    >>> from coaxflow import parse_config
    >>> from coaxflow.models import build_model
    >>> model = build_model(parse_config({"model": {"kind": "poc-coaxial", "k": 1.0, "spacing": 0.5}}))
    >>> type(model).__name__, model.system().delay
    ('PocCoaxialRotor', 0.5)
    """
    return MODELS[config.model.kind].from_config(config)
