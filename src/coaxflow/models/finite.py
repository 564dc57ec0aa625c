r"""Chapter 5: coaxial rotor with a finite number of blades, harmonics, climb and advance ratio.

Each rotor carries the cosine and sine inflow states ``α_n^m``, ``β_n^m`` of the Peters–Morillo
basis for harmonics m = 0..M with N states each (n = m+1..m+N; ``InflowBasis(M, N)``); the upper
rotor carries the co-states ``δ_n^m``, ``ε_n^m`` (eqs. 5.1–5.6).  The blades sit at the azimuths

    ψ_{q,U} = t + 2π(q−1)/Q,   ψ_{q,L} = −t − 2π(q−1)/Q                         (5.10, 5.11)

in one fixed (non-rotating) frame shared by both rotors' inflow expansions; the lower rotor
counter-rotates.  Blade-element lift with U_T = r̄ + μ sψ and U_P = η + w + ḃ_q r̄ + μ b_q cψ
(5.12–5.20), cψ = cos ψ_q, sψ = sin ψ_{q,U} on the upper rotor and −sin ψ_{q,L} on the lower one
(its blades meet the in-plane flow as the mirror image; eq. 5.13 prints sin ψ for both, see
docs/errata.md), projected on the radial shapes φ_j = P̄_j/ν, gives the loads (5.31–5.32):

    τ_j^{mc} = (κ_m/Q) Σ_q cos(mψ_q) [ (A + 2μ sψ A₂ + μ² s²ψ A₃) θ − η(A₂ + μ sψ A₃)
               − (B + μ sψ B₂) w_own(ψ_q) − (C + μ sψ C₂) w_off(ψ_q)
               − (A + μ sψ A₂) ḃ_q − (μ cψ A₂ + μ² cψ sψ A₃) b_q ]_j

(sine loads with sin(mψ_q)), κ₀ = σa/8 and κ_m = σa/4 for m ≥ 1 (the 1/(4π) of eq. 5.7 against
the 1/(2π) of eq. 5.8), ``w_own``, ``w_off`` the state combinations whose on-disk and off-disk
velocities the blade sees: for the upper rotor its own states and the lower rotor's (5.27, 5.29);
for the lower rotor its own states, the upper rotor's delayed states and delayed co-states, and
(off-disk) minus the co-states at the current time (5.28, 5.30).  Co-state terms carry the adjoint
azimuth ψ* = ψ + π, i.e. a factor (−1)^m (docs/errata.md: 5.31–5.32 print ψ).  Only pressure
states (m + n odd) are loaded.  Inflow: α* + vΛα = Λτ, co-states −δ* + vΛδ = ΛSτ_U (5.1–5.6),
Λ = M⁻¹D (axial flow, L̃ = M).

Flapping (5.40, 5.45–5.48), per blade,

    b_q** + p² b_q = (γ/2) [ (1/4 + 2μ sψ/3 + μ² s²ψ/2) θ − η(1/3 + μ sψ/2)
                     − (B̃ + μ sψ B̃₂)ᵀ w_own − (C̃ + μ sψ C̃₂)ᵀ w_off
                     − (1/4 + μ sψ/3) ḃ_q − (μ cψ/3 + μ² cψ sψ/2) b_q ],

is written in multiblade coordinates (b_0, b_kc, b_ks, b_d; an exact change of variables,
b_q = Σ_j T_j(ψ_q) z_j), so that the whole system is periodic with the blade-passage period 2π/Q;
the per-blade angles are outputs.  The coefficients are written at one instant with numeric blade
azimuths, exactly as printed, and their harmonics are recovered by sampling
(:meth:`~coaxflow.system.LinearForm.sampled`); blade sums keep only harmonics that are multiples
of Q (checked, then made exact).

The climb/wind speed η is a fixed input ``eta`` that switches on with the pitch at t = 0 (the
rotors start from rest).  The delay is d̄ = d/v (docs/errata.md, decision 3).

Forward flight (μ > 0, ``skew = "auto"``, docs/forward-flight.md): the inflow of each rotor is the
skewed-wake operator Λ_v = M⁻¹D V L̃(χ)⁻¹M with χ = atan(μ/v) and the mass flow V = √(μ² + v²)
(eqs. 2.40–2.42, C.7–C.15), and the other rotor's velocity on each blade is the skewed field of its
states (the derived potentials above the lower disk, the adjoint theorem below the upper one, eq.
2.44) projected on the blade loads as a Fourier series in the blade azimuth
(:mod:`coaxflow.skew_coupling`).  ``skew = "off"`` keeps the printed μ terms with the axial-flow
matrices (a warning says so).  Cyclic pitch θ_q = θ + θ_1c cos ψ'_q + θ_1s sin ψ'_q enters every
U_T² term of θ; ``cyclic_trim = "zero-flapping"`` makes the four cyclics trim inputs.

Blade geometry (:class:`~coaxflow.coupling.BladeGeometry`): every coupling integral carries the
chord and runs over the lifting part of the blade (coupling.py); the flapping constants become the
moments Sₖ = ∫ s r̄ᵏ dr̄ (1/4 → S₃, 1/3 → S₂, 1/2 → S₁); a twist t is the fixed input ``twist``
(after ``eta``) with the load t/(1 − r̄₀)[(A4 − ¾A) + 2μsψ(A − ¾A2) + μ²s²ψ(A2 − ¾A3)] and the
flapping moment t/(1 − r̄₀)[(S₄ − ¾S₃) + 2μsψ(S₃ − ¾S₂) + μ²s²ψ(S₂ − ¾S₁)] (θ is the pitch at
r̄ = 0.75).  ``rotors = 1``: one rotor, no second disk (its co-states kept, ``V_below`` the flow at
depth ``spacing``).  ``freestream = "momentum"``: Λ_X = M⁻¹D V_mf,X per rotor
(:mod:`coaxflow.models.massflow`), d̄ = d/λ_U.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import ClassVar, Literal

from pydantic import Field, model_validator

from coaxflow._schema import MOMENTUM, BladeKeys, ConfigError, Count, Flow, ModelTable, Real, check_flow
from coaxflow.basis import InflowBasis
from coaxflow.coupling import BladeGeometry, coaxial_velocity_maps, single_velocity_maps
from coaxflow.matrices import galerkin
from coaxflow.models.base import ModelBase, RotorBlades, Stations
from coaxflow.models.blade_loads import CYCLIC_KEYS, BladeAssembly
from coaxflow.models.massflow import MassFlow
from coaxflow.models.poc import Flapping
from coaxflow.skew import skew_angle
from coaxflow.skew_coupling import skewed_velocity_maps
from coaxflow.system import DelaySystem
from coaxflow.tandem_coupling import check_offset, offset_velocity_maps
from coaxflow.velocity import VelocityMaps

__all__ = ["FiniteBladeCoaxial", "FiniteBladeModel", "SkewedWakeWarning", "mbc_modes", "DEFAULT_FREESTREAM", "MAX_COND_M", "CYCLIC_KEYS"]

#: Azimuthal harmonics to which the disk velocities of a coaxial pair in skewed flow are resolved when
#: sampled on the blades (coaxflow.performance): the tail beyond falls like k⁻² (skew_coupling).
SKEWED_VELOCITY_HARMONICS = 16
#: Flow through the disks v (per ΩR) when ``freestream`` is not given (helicopter runs, §5.3).
DEFAULT_FREESTREAM = 0.1
#: Largest cond₂(M) of the Galerkin mass matrix a configuration may ask for (docs/matrices.md).
MAX_COND_M = 1e11


def in_plane_delay(blades: int) -> float:
    """The delay d̄ of a pair side by side in one plane (spacing 0): no block reads the delayed signals
    (the co-state terms cancel, :mod:`coaxflow.tandem_coupling`), so the window length is a placeholder,
    the blade period 2π/Q (Ωt)."""
    return 2.0 * math.pi / int(blades)


def wind_turbine_flow(climb: float) -> float:
    """v = η + ν with the optimum induced flow ν = −η/3 (eq. 6.1): the flow through a turbine."""
    return climb - climb / 3.0


class FiniteBladeModel(BladeKeys, ModelTable):
    """``kind = "finite-blade"``: Q blades per rotor, M harmonics, N states per harmonic (Ch. 5)."""

    kind: Literal["finite-blade"]
    blades: Count = Field(3, ge=1, le=16, description="Blades per rotor Q, in [1, 16].")
    harmonics: Count = Field(3, ge=0, le=40, description="Highest inflow harmonic M, in [0, 40].")
    states: Count = Field(2, ge=1, le=20, description="Inflow states per harmonic N (n = m+1..m+N), in [1, 20]; limited by the conditioning of M.")
    sigma: Real = Field(0.1, gt=0, le=1, description="Solidity σ (thrust-weighted, one rotor), in (0, 1].")
    lift_slope: Real = Field(5.73, gt=0, le=10, description="Lift-curve slope a (per rad), in (0, 10].")
    freestream: Flow | None = Field(None, description='Flow through the disks v (per ΩR), in (0, 10]; default 0.1, or η + ν for a wind-turbine trim; delay d̄ = d/v. Or "momentum": each rotor\'s Peters–He mass flow from its own mean induced flow (solved with the trim).')
    climb: Real = Field(0.0, ge=-1, le=1, description="Climb (or wind) speed η through the disks (per ΩR), in [-1, 1].")
    advance_ratio: Real = Field(0.0, ge=0, le=1, description="Advance ratio μ (per ΩR), in [0, 1].")
    spacing: Real = Field(1.0, ge=0, le=100, description="Rotor spacing d, or the isolated rotor's depth for V_below (rotor radii), in (0, 100]; 0 only for two rotors whose disks do not overlap (offset).")
    offset: tuple[Real, Real] = Field((0.0, 0.0), description="Horizontal position [x, y] of the second rotor's hub relative to the first's (rotor radii, the first rotor's frame: x aft, y towards psi = 90 deg), each in [-100, 100]; [0, 0]: coaxial. Tandem and side-by-side rotors, docs/tandem.md.")
    rotation: Literal["counter", "same"] = Field("counter", description='Sense of rotation of the second rotor: "counter" (opposite to the first, eqs. 5.10-5.11) or "same".')

    skew: Literal["auto", "off"] = Field("auto", description='Wake skew in edgewise flow: "auto" (the skewed inflow L̃(χ), mass flow and coupling, χ = atan(μ/v), when μ > 0) or "off" (the printed μ terms only, axial inflow matrices).')

    trim_modes: ClassVar[tuple[str, ...]] = ("load-sharing", "pitch", "wind-turbine", "torque-balance")
    cyclic_pitch: ClassVar[bool] = True

    @model_validator(mode="after")
    def _flow(self):
        check_flow(self.freestream)
        return self

    @model_validator(mode="after")
    def _offset(self):
        offset = tuple(float(v) for v in self.offset)
        if self.rotors == 1 and (offset != (0.0, 0.0) or self.rotation != "counter"):
            raise ValueError("offset: an offset or a rotation sense needs two rotors (rotors = 2)")
        if self.spacing == 0.0 and self.rotors == 1:
            raise ValueError("spacing: an isolated rotor's depth for V_below must be in (0, 100]")
        check_offset(offset, self.spacing)  # finite, in range; spacing 0 only for disks that do not overlap
        return self

    @model_validator(mode="after")
    def _conditioning(self):
        from coaxflow.matrices import galerkin as _galerkin

        cond = _galerkin(InflowBasis(self.harmonics, self.states), warn=False).cond_M
        if not cond <= MAX_COND_M:
            raise ValueError(
                f"states: {self.states} states per harmonic with {self.harmonics} harmonics give cond(M) = {cond:.2g} "
                f"> {MAX_COND_M:.0e}; use fewer states per harmonic"
            )
        return self

    def flow(self, trim_mode: str) -> float | str:
        """v: ``freestream`` if given (a number or ``"momentum"``), else η + ν (eq. 6.1) for a
        wind-turbine trim, else 0.1."""
        if self.freestream is not None:
            return self.freestream
        return wind_turbine_flow(self.climb) if trim_mode == "wind-turbine" else DEFAULT_FREESTREAM

    @property
    def period(self) -> float:
        """Period of the dynamics' coefficients (Ωt): 2π/Q, or 4π/Q for even Q with flapping."""
        Q = self.blades
        return 2.0 * math.pi / (Q // 2 if (self.flapping and Q % 2 == 0) else Q)

    def delay_for(self, trim_mode: str) -> float | None:
        """d̄ = d/v (None for ``"momentum"``: d/λ_U, known once the operating point is solved)."""
        v = self.flow(trim_mode)
        if self.spacing == 0.0:
            return in_plane_delay(self.blades)
        return None if v == MOMENTUM else self.spacing / v

    def check(self, config) -> None:
        if config.trim.mode == "wind-turbine" and not self.climb > 0:
            raise ValueError(f"model.climb: a wind-turbine trim needs the wind η = climb > 0 (got {self.climb:g})")
        # then the default flow v = η + ν = 2η/3 (eq. 6.1) is positive too
        if config.trim.cyclic == "zero-flapping":
            if config.trim.mode != "load-sharing":
                raise ValueError(f"trim.cyclic: 'zero-flapping' trims the cyclic pitch with mode = 'load-sharing', not '{config.trim.mode}'")
            if not self.flapping or self.blades < 3:
                raise ValueError("trim.cyclic: 'zero-flapping' needs flapping = true and blades >= 3 (the first-harmonic "
                                 f"multiblade coordinates; got flapping = {str(self.flapping).lower()}, blades = {self.blades})")
            if any(getattr(config.trim, k) != 0.0 for k in CYCLIC_KEYS):
                raise ValueError("trim.theta_1c_U: with cyclic = 'zero-flapping' the cyclic pitch is trimmed; give no theta_1c/theta_1s")
        cyclic = config.trim.cyclic == "zero-flapping" or any(getattr(config.trim, k) != 0.0 for k in CYCLIC_KEYS)
        if cyclic and (self.rotors != 2 or config.trim.mode == "torque-balance"):
            raise ValueError("trim.cyclic: cyclic pitch is implemented for two rotors and the load-sharing, pitch and wind-turbine "
                             f"trims (got rotors = {self.rotors}, mode = '{config.trim.mode}')")
        if tuple(self.offset) != (0.0, 0.0):
            if self.freestream == MOMENTUM:
                raise ValueError('model.freestream: "momentum" with an offset (tandem or side-by-side rotors) is not '
                                 "implemented; give a number")
            if not self.blade_geometry().neutral_loads:
                raise ValueError("model.taper: the offset coupling is written for the default blade (taper = 1, "
                                 "root_cutout = 0, tip_loss = 1)")
        if self.skew == "auto" and self.advance_ratio > 0:
            if self.freestream == MOMENTUM:
                raise ValueError('model.freestream: "momentum" in skewed flow (advance_ratio > 0) is not implemented; '
                                 "give a number, or set model.skew = 'off'")
            if not self.blade_geometry().neutral_loads:
                raise ValueError("model.taper: the skewed-flow coupling is written for the default blade (taper = 1, "
                                 "root_cutout = 0, tip_loss = 1); give those, or set model.skew = 'off'")



class SkewedWakeWarning(UserWarning):
    """Edgewise flow (μ > 0) is run with the printed μ terms but without the wake skew L̃(χ)."""


def mbc_modes(blades: int) -> tuple[str, ...]:
    """Multiblade coordinates of a Q-bladed rotor: ``0``, ``1c``, ``1s``, …, and ``d`` for even Q."""
    out = ["0"]
    for k in range(1, (blades - 1) // 2 + 1):
        out += [f"{k}c", f"{k}s"]
    if blades % 2 == 0 and blades > 1:
        out.append("d")
    return tuple(out)


@dataclass(frozen=True)
class FiniteBladeCoaxial(ModelBase):
    """Coaxial rotor with Q blades per rotor and M inflow harmonics (Chapter 5).

    Attributes
    ----------
    blades : int
        Blades per rotor Q ≥ 1 (both rotors alike).
    harmonics : int
        Highest inflow harmonic M ≥ 0 (M = 0 is the axisymmetric model of Chapter 4).
    states : int
        Inflow states per harmonic N (n = m+1..m+N, cosine and sine parts).
    sigma : float
        Solidity σ = Qc/(πR) (dimensionless), eq. 4.31.
    lift_slope : float
        Lift-curve slope a (per rad).
    freestream : float or MassFlow
        Flow through the disks v (per ΩR); sets the delay d̄ = d/v and the inflow damping vΛ.  A
        :class:`~coaxflow.models.massflow.MassFlow`: each rotor's Peters–He mass-flow matrix.
    climb : float
        Climb (or wind) speed η = ϑ/ΩR through the disks, positive down the axis (eq. 5.14).
    advance_ratio : float
        In-plane flow μ = U/ΩR (eq. 5.13).
    spacing : float
        Rotor spacing d (rotor radii).
    flapping : Flapping or None
        Lock number γ and p² of every blade (eqs. 5.45–5.48).
    stations : Stations
        Fixed-frame points (r̄, ψ) on each disk where velocities are reported.
    roles : tuple of str
        Letters naming the rotors in outputs: ("U", "L") for a coaxial helicopter rotor,
        ("F", "T") for front and trailing wind turbines (Chapter 6); one letter for an isolated rotor.
    geometry : BladeGeometry
        Chord, twist, root cutout, tip loss and section drag of every blade.
    skew : {"auto", "off"}
        "auto": the skewed wake in edgewise flow (μ > 0); "off": the axial-flow matrices with the
        printed μ terms (eqs. 5.31–5.32, 5.47–5.48 as printed).
    cyclic : (float, float, float, float) or None
        Cyclic pitch θ_1c_U, θ_1s_U, θ_1c_L, θ_1s_L (rad) in each rotor's own azimuth; None: none.
    cyclic_trim : {"given", "zero-flapping"}
        "given": the cyclics are fixed inputs; "zero-flapping": they are trim inputs (zero mean
        first-harmonic flapping of each rotor).
    offset : (float, float)
        Horizontal position (x₀, y₀) of the second rotor's hub relative to the first's (rotor radii, x
        aft, y towards ψ = 90°); (0, 0): coaxial.  Tandem and side by side: docs/tandem.md.
    rotation : {"counter", "same"}
        The second rotor's sense of rotation relative to the first's.
    """

    blades: int = 3
    harmonics: int = 3
    states: int = 2
    sigma: float = 0.1
    lift_slope: float = 5.73
    freestream: float = 0.1
    climb: float = 0.0
    advance_ratio: float = 0.0
    spacing: float = 1.0
    flapping: Flapping | None = None
    stations: Stations = field(default_factory=Stations)
    roles: tuple[str, ...] = ("U", "L")
    geometry: BladeGeometry = field(default_factory=BladeGeometry)
    skew: Literal["auto", "off"] = "auto"
    cyclic: tuple[float, float, float, float] | None = None
    cyclic_trim: Literal["given", "zero-flapping"] = "given"
    offset: tuple[float, float] = (0.0, 0.0)
    rotation: Literal["counter", "same"] = "counter"

    kind: ClassVar[str] = "finite-blade"
    config_table: ClassVar[type] = FiniteBladeModel
    description: ClassVar[str] = "coaxial rotor or tandem turbines with finite blades"

    @property
    def load_outputs(self) -> tuple[str, ...]:
        """The thrust coefficient of each rotor, ``C_T_U``, ``C_T_L`` (``C_T_F``, ``C_T_T`` for turbines)."""
        return tuple(f"C_T_{X}" for X in self.roles)

    @classmethod
    def from_config(cls, config, *, flow: MassFlow | None = None) -> "FiniteBladeCoaxial":
        """The model of a validated configuration; with ``freestream = "momentum"`` give the solved
        ``flow`` (:func:`coaxflow.performance.operating_point` does)."""
        m, tr = config.model, config.trim
        mode = tr.mode
        v = m.flow(mode)
        if v == MOMENTUM:
            if flow is None:
                raise ConfigError(
                    'model.freestream: "momentum" is solved together with the trim; build the model with '
                    "coaxflow.performance.operating_point(config) (coaxflow trim, run and performance do)"
                )
            v = flow
        elif flow is not None:
            raise ValueError("flow: a momentum flow was given but model.freestream is a number")
        roles = ("F", "T") if mode == "wind-turbine" else ("U", "L")
        given = tuple(float(getattr(tr, k)) for k in CYCLIC_KEYS)
        cyclic = given if (tr.cyclic == "zero-flapping" or any(given)) else None
        return cls(blades=m.blades, harmonics=m.harmonics, states=m.states, sigma=m.sigma, lift_slope=m.lift_slope,
                   freestream=v, climb=m.climb, advance_ratio=m.advance_ratio, spacing=m.spacing,
                   flapping=Flapping.from_config(m), stations=Stations.from_config(config.output),
                   roles=roles[: m.rotors], geometry=m.blade_geometry(), skew=m.skew, cyclic=cyclic,
                   cyclic_trim=tr.cyclic, offset=tuple(float(v) for v in m.offset), rotation=m.rotation)  # fmt: skip

    @property
    def inputs(self) -> tuple[str, ...]:
        """The control inputs: the collective pitch of each rotor, and the cyclic pitch when it is trimmed (rad)."""
        return ("theta_U", "theta_L")[: len(self.roles)] + (CYCLIC_KEYS if self.cyclic_trim == "zero-flapping" else ())

    @property
    def rotors(self) -> int:
        return len(self.roles)

    @property
    def chi(self) -> float:
        """The wake skew angle χ = atan(μ/v) (rad; the flow v through the disks read as the normal flow λ,
        docs/forward-flight.md), 0 in axial flow or with ``skew = "off"``."""
        if self.skew == "off" or self.advance_ratio == 0.0 or isinstance(self.freestream, MassFlow):
            return 0.0
        return skew_angle(self.advance_ratio, self.freestream)

    @property
    def mass_flow(self) -> float:
        """The mass-flow parameter of both rotors (per ΩR): V_T = V = √(μ² + v²) in skewed flow (Peters–He
        with a prescribed normal flow v and no separate mean induced flow), v otherwise."""
        return math.hypot(self.advance_ratio, self.freestream) if self.chi != 0.0 else self.freestream

    def __post_init__(self):
        for name, lo in (("blades", 1), ("harmonics", 0), ("states", 1)):
            v = getattr(self, name)
            if int(v) != v or v < lo:
                raise ValueError(f"{name} must be an integer >= {lo}, got {v}")
        object.__setattr__(self, "offset", check_offset(self.offset, self.spacing))
        if self.rotation not in ("counter", "same"):
            raise ValueError(f"rotation must be 'counter' or 'same', got {self.rotation!r}")
        if len(self.roles) == 1 and (self.offset != (0.0, 0.0) or self.rotation != "counter"):
            raise ValueError("offset: an offset or a rotation sense needs two rotors")
        if self.offset != (0.0, 0.0) and (isinstance(self.freestream, MassFlow) or not self.geometry.neutral_loads):
            raise ValueError("offset: the offset coupling is written for a prescribed flow and the default blade")
        for name in ("sigma", "lift_slope") + (("spacing",) if self.spacing != 0.0 else ()):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be positive and finite, got {v}")
        if len(self.roles) not in (1, 2):
            raise ValueError(f"roles: one or two rotors, got {self.roles}")
        if isinstance(self.freestream, MassFlow):
            if self.freestream.rotors != len(self.roles):
                raise ValueError(f"freestream: a mass flow for {self.freestream.rotors} rotor(s) given to a model of {len(self.roles)}")
            if self.skew == "auto" and self.advance_ratio > 0:
                raise ValueError("freestream: a momentum mass flow in skewed flow is not implemented; use skew = 'off'")
        elif not (self.freestream > 0 and math.isfinite(self.freestream)):
            raise ValueError(f"freestream must be positive and finite, got {self.freestream}")
        for name in ("climb", "advance_ratio"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")
        if self.advance_ratio < 0:
            raise ValueError("advance_ratio must be >= 0")
        if self.skew not in ("auto", "off"):
            raise ValueError(f"skew must be 'auto' or 'off', got {self.skew!r}")
        if self.cyclic_trim not in ("given", "zero-flapping"):
            raise ValueError(f"cyclic_trim must be 'given' or 'zero-flapping', got {self.cyclic_trim!r}")
        if self.cyclic is not None and (len(self.cyclic) != 4 or not all(math.isfinite(v) for v in self.cyclic)):
            raise ValueError("cyclic must be four finite angles (theta_1c_U, theta_1s_U, theta_1c_L, theta_1s_L), rad")
        if self.cyclic_trim == "zero-flapping" and (self.cyclic is None or not self.flapping or self.blades < 3):
            raise ValueError("cyclic_trim = 'zero-flapping' needs cyclic inputs, flapping and blades >= 3")
        if self.cyclic is not None and len(self.roles) != 2:
            raise ValueError("cyclic: cyclic pitch is implemented for two rotors")
        if self.chi != 0.0 and not self.geometry.neutral_loads:
            raise ValueError("geometry: the skewed-flow coupling is written for the default blade (taper 1, no root cutout, "
                             "no tip loss); use skew = 'off'")

    # ---- structure ------------------------------------------------------------------------
    @property
    def basis(self) -> InflowBasis:
        return InflowBasis(max_harmonic=int(self.harmonics), states_per_harmonic=int(self.states))

    @property
    def delay(self) -> float:
        """d̄ = d / v (d/λ_U with the momentum flow): the time the upper rotor's wake takes to convect over the spacing."""
        if self.spacing == 0.0:  # side by side in one plane: no delayed block (tandem_coupling)
            return in_plane_delay(self.blades)
        if isinstance(self.freestream, MassFlow):
            return self.spacing / self.freestream.convection
        return self.spacing / self.freestream

    @property
    def offset_pair(self) -> bool:
        """True for hubs offset horizontally (tandem, side by side): the couplings of tandem_coupling."""
        return self.offset != (0.0, 0.0)

    @property
    def directions(self) -> tuple[int, ...]:
        """dψ_q/dt of each rotor's blades in the fixed frame: +1 for the first (eq. 5.10), −1 for a
        counter-rotating second rotor (eq. 5.11), +1 for ``rotation = "same"``."""
        return (1, -1 if self.rotation == "counter" else 1)[: len(self.roles)]

    @property
    def blade_period(self) -> float:
        """Blade-passage period 2π/Q (Ωt): the period of the dynamics."""
        return 2.0 * math.pi / self.blades

    @property
    def dynamics_harmonic(self) -> int:
        """The harmonics of the dynamics' coefficients are multiples of this number (per rev).

        Blade sums over Q equally spaced identical blades keep multiples of Q.  With flapping and an
        even number of blades, the differential coordinate b_d = Σ_q (−1)^(q−1) b_q / Q is not a
        function of ψ_q alone ((−1)^(q−1) = cos(Q(ψ_q − t)/2)), so its couplings carry harmonics
        ≡ Q/2 mod Q: the dynamics are then periodic over 4π/Q.
        """
        Q = int(self.blades)
        return Q // 2 if (self.flapping and Q % 2 == 0) else Q

    @property
    def modes(self) -> tuple[str, ...]:
        return mbc_modes(int(self.blades))

    @property
    def state_labels(self) -> tuple[str, ...]:
        return self.basis.labels

    @property
    def first_pressure_state(self) -> int:
        return self.basis.index(0, 1, "c")

    def wind_turbine_operating_point(self) -> dict[str, float]:
        """Both turbines at the optimum induced flow (eqs. 6.1-6.3), with η = ``climb`` the wind:

            ν = −η/3,   C_T = 2ν(η + ν),   θ = 6 C_T/(σa) + (3/2)(η + ν).

        C_T < 0: the thrust of a turbine opposes the wind (the helicopter sign convention of
        Chapters 4-5, where C_T > 0 lifts).  Returns ``nu``, ``C_T`` and ``theta`` (rad).
        """
        eta = self.climb
        nu = -eta / 3.0  # Eq. (6.1)
        C_T = 2.0 * nu * (eta + nu)  # Eq. (6.2)
        theta = 6.0 * C_T / (self.sigma * self.lift_slope) + 1.5 * (eta + nu)  # Eq. (6.3)
        return {"nu": nu, "C_T": C_T, "theta": theta}

    def wind_turbine_pitch(self) -> tuple[float, ...]:
        """θ of the front and trailing turbines, eq. 6.3 (the same for both; one for a single turbine)."""
        th = self.wind_turbine_operating_point()["theta"]
        return (th,) * len(self.roles)

    def trim_summary(self, config) -> dict[str, float]:
        """What ``coaxflow trim`` reports beside the pitch: ν and C_T for a wind-turbine trim."""
        if config.trim.mode == "wind-turbine":
            op = self.wind_turbine_operating_point()
            return {"C_T": op["C_T"], "nu": op["nu"]}
        return {}

    def load_targets(self, trim) -> dict[str, tuple[int, float]]:
        """Equal revolution-averaged thrust: mean τ₁⁰ = (√3/4) C_T on both rotors (D.24, D.35); with
        ``cyclic_trim = "zero-flapping"`` also zero revolution-mean first-harmonic flapping b_1c, b_1s of
        each rotor (the multiblade coordinates of the fixed frame: no tip-path-plane tilt)."""
        i = self.first_pressure_state
        goal = math.sqrt(3.0) / 4.0 * trim.C_T
        targets = {f"tau_{X}": (i, goal) for X in self.roles}
        if self.cyclic_trim == "zero-flapping":
            targets |= {f"b_{mode}_{X}": (0, 0.0) for X in self.roles for mode in ("1c", "1s")}
        return targets

    def state_groups(self):
        S = self.basis.size
        R = len(self.roles)
        g = {f"alpha_{X}": list(range(j * S, (j + 1) * S)) for j, X in enumerate(self.roles)}
        if self.flapping:
            nz = len(self.modes)
            o = R * S
            for j, X in enumerate(self.roles):
                a = o + 2 * j * nz
                g |= {f"flap_{X}": list(range(a, a + nz)), f"flaprate_{X}": list(range(a + nz, a + 2 * nz))}
        return g

    def output_dims(self) -> dict[str, tuple[str, ...]]:
        """Velocities over the stations (r, ψ), loads over the states, flapping over the blades."""
        roles = self.roles
        if len(roles) == 1:
            U = roles[0]
            vel = (f"V_{U}{U}", f"V_{U}", "V_below")
        else:
            U, L = roles
            vel = (f"V_{U}{U}", f"V_{U}{L}", f"V_{L}{U}", f"V_{L}{L}", f"V_{U}", f"V_{L}")
        out = {name: ("r", "psi") for name in vel} | {f"tau_{X}": ("state",) for X in roles}
        if self.flapping:
            out |= {f"{b}_{X}": ("blade",) for b in ("b", "bdot") for X in roles}
        return out

    def state_group_coords(self) -> dict[str, tuple[str, tuple[str, ...]]]:
        """The multiblade flapping coordinates are over ``mode`` (0, 1c, 1s, …, d)."""
        if not self.flapping:
            return {}
        return {f"{g}_{X}": ("mode", self.modes) for g in ("flap", "flaprate") for X in self.roles}

    def velocity_maps(self, r, psi_deg) -> VelocityMaps:
        """Disk velocities at fixed-frame points (r̄, ψ in deg), eqs. 5.15-5.16 and 5.27-5.30."""
        if len(self.roles) == 1:
            return single_velocity_maps(self.basis, r, psi_deg, self.roles[0])
        if self.offset_pair:  # tandem, side by side: the fields off the other rotor's axis
            return offset_velocity_maps(self.basis, self.spacing, self.offset, self.chi, r, psi_deg, self.roles)
        if self.chi == 0.0:
            return coaxial_velocity_maps(self.basis, self.spacing, r, psi_deg, self.roles)
        return skewed_velocity_maps(self.basis, self.spacing, self.chi, r, psi_deg, self.roles)  # Eqs. (2.44), (5.29)

    def rotor_blades(self) -> tuple[RotorBlades, ...]:
        """Each rotor's Q blades (the lower rotor counter-rotates, eqs. 5.10-5.11), with its per-blade flapping outputs."""
        return tuple(RotorBlades(role=X, direction=self.directions[j], blades=int(self.blades), sigma=self.sigma,
                                 lift_slope=self.lift_slope, geometry=self.geometry, climb=float(self.climb),
                                 advance_ratio=float(self.advance_ratio), pitch_input=j,
                                 flap=(f"b_{X}", f"bdot_{X}") if self.flapping else None, harmonics=self.velocity_harmonics,
                                 radial_degree=self.basis.n_max, spacing=self.spacing)
                     for j, X in enumerate(self.roles))  # fmt: skip

    @property
    def velocity_harmonics(self) -> int:
        """The azimuthal harmonics of the disk velocities: M in axial flow; in skewed flow the other rotor's
        field has every harmonic (a k⁻² tail from the wake boundary), resolved to :data:`SKEWED_VELOCITY_HARMONICS`."""
        M = int(self.harmonics)
        separable = (self.chi == 0.0 and not self.offset_pair) or len(self.roles) == 1
        return M if separable else max(M, SKEWED_VELOCITY_HARMONICS)

    def harmonic_bound(self) -> int:
        """An upper bound on the harmonic degree of any coefficient (for exact sampling)."""
        return 2 * int(self.harmonics) + int(self.blades) + 4

    @property
    def input_labels(self) -> tuple[str, ...]:
        """Inputs of the system: collectives, the cyclic pitch when present, the climb η and the twist (fixed)."""
        twist = ("twist",) if self.geometry.twist != 0.0 else ()
        return ("theta_U", "theta_L")[: len(self.roles)] + (CYCLIC_KEYS if self.cyclic is not None else ()) + ("eta",) + twist

    # ---- assembly -------------------------------------------------------------------------
    def system(self) -> DelaySystem:
        """The periodic delay system of Chapter 5 (eqs. 5.1–5.48), with the wake skew of forward flight."""
        if self.advance_ratio > 0 and self.chi == 0.0 and not isinstance(self.freestream, MassFlow):
            warnings.warn(
                f"advance_ratio = {self.advance_ratio:g}: edgewise flow runs with the printed μ terms of eqs. 5.31-5.32 "
                "and 5.47-5.48 but without the wake skew L̃(χ) (axial-flow inflow matrices; model.skew = 'off')",
                SkewedWakeWarning,
                stacklevel=2,
            )
        # Without skew the blade loads and flapping do not depend on the flow parameter: they are
        # built once per geometry (a momentum-flow iteration rebuilds only the damping).
        key = self if self.chi != 0.0 else replace(self, freestream=_PARTS_FLOW, skew="off")
        return _blade_forms(key).system(self)


#: The placeholder flow of the cached flow-independent blocks (any positive number serves).
_PARTS_FLOW = 1.0


@lru_cache(maxsize=4)
def _blade_forms(model: FiniteBladeCoaxial) -> "BladeAssembly":
    asm = BladeAssembly(model)
    asm.build_forms()
    return asm
