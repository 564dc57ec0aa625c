"""The model interface: what solvers, trim, results, CLI and studies need from a model kind.

A model kind is one class (one module per fidelity level) with a ``[model]`` configuration table
beside it, listed in :data:`coaxflow.models.MODELS` (:func:`coaxflow.models.register_model`).
Everything outside ``models/`` talks to a model through :class:`RotorModel` only, so adding a kind
touches its own module, the registry, its study and its docs.  :class:`ModelBase` gives the
members a kind may leave at their defaults.

The disk velocities of every multi-state kind come from one method,
:meth:`RotorModel.velocity_maps`: linear maps from the stored signals (the result variables
``alpha_U``, ``alpha_L``, ``alpha_U_delayed``, ``delta_U``, ``delta_U_terminal``, named with the
model's role letters) to the velocity components at arbitrary points (r̄, ψ).  The model's own
velocity outputs, :func:`coaxflow.solution.velocity_profile` and
:func:`coaxflow.contours.disk_field` all evaluate these maps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar, Mapping, Protocol, runtime_checkable

import numpy as np

from coaxflow.velocity import VelocityMaps

if TYPE_CHECKING:
    from coaxflow.coupling import BladeGeometry
    from coaxflow.system import DelaySystem

__all__ = ["RotorModel", "ModelBase", "Stations", "VelocityMaps", "DiskFieldUnavailable", "ROLE_NAMES", "RotorBlades",
           "BladeElementsUnavailable"]

#: What the role letters of a model's rotors stand for, in figure and CLI text.
ROLE_NAMES = {"U": "upper rotor", "L": "lower rotor", "F": "front turbine", "T": "trailing turbine"}


class DiskFieldUnavailable(ValueError):
    """The model has no velocity field over (r̄, ψ) (the proof of concept's outputs are scalars)."""


class BladeElementsUnavailable(ValueError):
    """The model has no blade elements (the proof of concept's loads are in scaled model units)."""


@dataclass(frozen=True)
class RotorBlades:
    """What the blade-element performance integrals need of one rotor (:mod:`coaxflow.performance`).

    Attributes
    ----------
    role : str
        The rotor's role letter (``U``, ``L``, ``F``, ``T``).
    direction : int
        +1 or −1: dψ_q/dt of its blades in the fixed frame of the inflow (eqs. 5.10–5.11).
    blades : int
        Q; 0 for infinitely many blades (an axisymmetric rotor, Chapter 4).
    sigma, lift_slope : float
        Thrust-weighted solidity σ and lift-curve slope a (per rad).
    geometry : BladeGeometry
        Chord, twist, cutout, tip loss and section drag.
    climb, advance_ratio : float
        η and μ (per ΩR).
    pitch_input : int
        Index of the rotor's collective θ (at r̄ = 0.75) in the input vector u.
    flap : (str, str) or None
        Names of the per-blade flapping angle and rate signals (state groups or outputs of the
        system, one column per blade), or None without flapping.
    harmonics : int
        The highest azimuthal harmonic of the model's disk velocities (M; 0 for axisymmetric inflow).
    radial_degree : int
        The highest radial degree n of the inflow shapes (resolution of the radial rule).
    spacing : float
        The rotor spacing d (the radial rule is graded toward the rim on the scale √d).
    """

    role: str
    direction: int
    blades: int
    sigma: float
    lift_slope: float
    geometry: "BladeGeometry"
    climb: float = 0.0
    advance_ratio: float = 0.0
    pitch_input: int = 0
    flap: tuple[str, str] | None = None
    harmonics: int = 0
    radial_degree: int = 1
    spacing: float = 1.0


@dataclass(frozen=True)
class Stations:
    """Output stations on each disk: radii ``r`` (fraction of R, in [0, 1]) × azimuths ``psi_deg`` (deg)."""

    r: tuple[float, ...] = (0.6, 0.7, 0.8)
    psi_deg: tuple[float, ...] = (0.0,)

    @classmethod
    def from_config(cls, output) -> "Stations":
        """The stations of a validated ``[output]`` table."""
        return cls(tuple(output.r), tuple(output.psi_deg))

    def grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Flattened (r, ψ in deg) of the station grid, r varying slowest."""
        rr, pp = np.meshgrid(np.asarray(self.r, float), np.asarray(self.psi_deg, float), indexing="ij")
        return rr.ravel(), pp.ravel()

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """Flattened (r, ψ in rad) of the station grid, r varying slowest."""
        r, psi_deg = self.grid()
        return r, np.deg2rad(psi_deg)

    @property
    def shape(self) -> tuple[int, int]:
        return (len(self.r), len(self.psi_deg))


@runtime_checkable
class RotorModel(Protocol):
    """A fidelity level of the rotor pair, assembled into a :class:`~coaxflow.system.DelaySystem`.

    Class attributes
    ----------------
    kind : str
        The ``[model] kind`` it implements.
    config_table : type
        Its validated ``[model]`` table (a :class:`coaxflow._schema.ModelTable`).
    description : str
        One line saying what the kind models (result titles, ``coaxflow init``).
    pitch_units : str
        Units of the control inputs: ``"rad"`` (pitch angles) or ``"1"`` (the proof of concept's
        scaled model units).
    disk_field : bool
        Whether velocities are fields over (r̄, ψ) (:meth:`velocity_maps` works; ``[output]`` stations
        apply) or scalars.
    roles : tuple of str
        One letter per rotor, upstream first (``("U", "L")``, ``("F", "T")``, ``("U",)``): the
        suffixes of its result variables (``V_U``, ``b_L``, ``alpha_F``, …).
    inputs : tuple of str
        The control inputs (collective pitch per rotor), ``("theta_U", "theta_L")``.

    Members
    -------
    delay : float
        The co-state window d̄ (Ωt).
    stations : Stations or None
        Where velocity outputs are evaluated (None: the model's outputs are scalars).
    state_labels : tuple of str
        Labels of the inflow states (the ``state`` coordinate of ``alpha_*`` and ``delta_*``).
    load_outputs : tuple of str
        The thrust output of each rotor, upstream first: ``C_T_U``, ``C_T_L`` (thrust coefficient)
        or ``F_U``, ``F_L`` (the proof of concept's lift, model units).
    blades : int
        Blades per rotor (0 for the infinite-blade and single-state models).
    """

    kind: ClassVar[str]
    config_table: ClassVar[type]
    description: ClassVar[str]
    pitch_units: ClassVar[str]
    disk_field: ClassVar[bool]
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

    @property
    def state_labels(self) -> tuple[str, ...]: ...

    @property
    def load_outputs(self) -> tuple[str, ...]: ...

    @property
    def blades(self) -> int: ...

    def system(self) -> "DelaySystem":
        """The delay system (never integrated here)."""
        ...

    def state_groups(self) -> Mapping[str, list[int]]:
        """Rows of the state vector by result variable: ``alpha_U`` (over ``state``), ``b_U``, …"""
        ...

    def state_group_coords(self) -> Mapping[str, tuple[str, tuple[str, ...]]]:
        """Groups over a dimension other than ``state``: name → (dimension, labels)."""
        ...

    def output_dims(self) -> Mapping[str, tuple[str, ...]]:
        """Dimensions of each output besides ``t``: ``("r", "psi")``, ``("state",)``, ``("blade",)``; () scalar."""
        ...

    def load_targets(self, trim) -> dict[str, tuple[int, float]]:
        """Load-sharing targets: output name → (row, value), one per control input (App. D)."""
        ...

    def trim_summary(self, config) -> Mapping[str, float]:
        """Numbers ``coaxflow trim`` reports beside the pitch (e.g. ν and C_T of a wind-turbine trim)."""
        ...

    def velocity_maps(self, r, psi_deg) -> VelocityMaps:
        """The disk velocities at points (r̄, ψ in deg; arrays that broadcast) as maps of the stored signals."""
        ...

    def rotor_blades(self) -> tuple[RotorBlades, ...]:
        """Each rotor's blade elements, upstream first (torque, power and figure of merit)."""
        ...


class ModelBase:
    """Defaults of the :class:`RotorModel` members a kind may leave out."""

    description: ClassVar[str] = ""
    pitch_units: ClassVar[str] = "rad"
    disk_field: ClassVar[bool] = True

    @property
    def blades(self) -> int:
        return 0

    def state_group_coords(self) -> Mapping[str, tuple[str, tuple[str, ...]]]:
        return {}

    def trim_summary(self, config) -> Mapping[str, float]:
        return {}

    def velocity_maps(self, r, psi_deg) -> VelocityMaps:
        raise DiskFieldUnavailable(f"velocity fields over (r, psi) need a multi-state model, not kind = {self.kind!r}")

    def rotor_blades(self) -> tuple[RotorBlades, ...]:
        raise BladeElementsUnavailable(f"torque and power need blade elements (a multi-state model), not kind = {self.kind!r}")
