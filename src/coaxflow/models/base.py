"""The model interface: what solvers, trim, results, CLI and studies need from a model kind.

A model kind is one class (one module per fidelity level) with a ``[model]`` configuration table
beside it, listed in :data:`coaxflow.models.MODELS`.  Everything outside ``models/`` talks to a
model through this protocol only, so adding a kind touches its own module and the registry.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, Mapping, Protocol, runtime_checkable

if TYPE_CHECKING:
    from coaxflow.models.infinite import Stations
    from coaxflow.system import DelaySystem

__all__ = ["RotorModel", "ROLE_NAMES"]

#: What the role letters of a model's rotors stand for, in figure and CLI text.
ROLE_NAMES = {"U": "upper rotor", "L": "lower rotor", "F": "front turbine", "T": "trailing turbine"}


@runtime_checkable
class RotorModel(Protocol):
    """A fidelity level of the rotor pair, assembled into a :class:`~coaxflow.system.DelaySystem`.

    Class attributes
    ----------------
    kind : str
        The ``[model] kind`` it implements.
    config_table : type
        Its validated ``[model]`` table (a :class:`coaxflow._schema.ModelTable`).
    roles : tuple of str
        One letter per rotor, upstream first (``("U", "L")``, ``("F", "T")``, ``("U",)``): the
        suffixes of its result variables (``V_U``, ``b_L``, ``alpha_F``, …).
    inputs : tuple of str
        The control inputs (collective pitch per rotor, rad), ``("theta_U", "theta_L")``.

    Members
    -------
    delay : float
        The co-state window d̄ (Ωt).
    stations : Stations or None
        Where velocity outputs are evaluated (None: the model's outputs are scalars).
    """

    kind: ClassVar[str]
    config_table: ClassVar[type]
    roles: tuple[str, ...]
    inputs: tuple[str, ...]

    @classmethod
    def from_config(cls, config) -> "RotorModel":
        """The model of a validated :class:`~coaxflow.config.Config`."""
        ...

    @property
    def delay(self) -> float: ...

    @property
    def stations(self) -> "Stations | None": ...

    def system(self) -> "DelaySystem":
        """The delay system (never integrated here)."""
        ...

    def state_groups(self) -> Mapping[str, list[int]]:
        """Rows of the state vector by result variable: ``alpha_U`` (over ``state``), ``b_U``, …"""
        ...

    def load_targets(self, trim) -> dict[str, tuple[int, float]]:
        """Load-sharing targets: output name → (row, value), one per control input (App. D)."""
        ...
