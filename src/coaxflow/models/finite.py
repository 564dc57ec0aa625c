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

import numpy as np
from pydantic import Field, model_validator

from coaxflow._schema import MOMENTUM, BladeKeys, ConfigError, Count, Flow, ModelTable, Real, check_flow
from coaxflow.basis import InflowBasis
from coaxflow.coupling import TWIST_REFERENCE, BladeGeometry, coaxial_velocity_maps, coupling, single_velocity_maps, wake_velocity_maps
from coaxflow.matrices import galerkin
from coaxflow.models.base import ModelBase, RotorBlades, Stations
from coaxflow.models.massflow import MassFlow, mass_flow_operator
from coaxflow.models.poc import Flapping
from coaxflow.skew import mass_flow as mass_flow_vector
from coaxflow.skew import skew_angle
from coaxflow.skew_coupling import skewed_coupling, skewed_velocity_maps, skewed_wake_velocity_maps
from coaxflow.system import DelaySystem, LinearForm, SampledForm, SignalSpace
from coaxflow.velocity import VelocityMaps

__all__ = ["FiniteBladeCoaxial", "FiniteBladeModel", "SkewedWakeWarning", "mbc_modes", "DEFAULT_FREESTREAM", "MAX_COND_M", "CYCLIC_KEYS"]

#: The cyclic pitch inputs, rad: θ_q = θ + θ_1c cos ψ'_q + θ_1s sin ψ'_q in each rotor's own azimuth ψ'.
CYCLIC_KEYS = ("theta_1c_U", "theta_1s_U", "theta_1c_L", "theta_1s_L")
#: Azimuthal harmonics to which the disk velocities of a coaxial pair in skewed flow are resolved when
#: sampled on the blades (coaxflow.performance): the tail beyond falls like k⁻² (skew_coupling).
SKEWED_VELOCITY_HARMONICS = 16
#: Flow through the disks v (per ΩR) when ``freestream`` is not given (helicopter runs, §5.3).
DEFAULT_FREESTREAM = 0.1
#: Largest cond₂(M) of the Galerkin mass matrix a configuration may ask for (docs/matrices.md).
MAX_COND_M = 1e11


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
    spacing: Real = Field(1.0, gt=0, le=100, description="Rotor spacing d, or the isolated rotor's depth for V_below (rotor radii), in (0, 100].")

    skew: Literal["auto", "off"] = Field("auto", description='Wake skew in edgewise flow: "auto" (the skewed inflow L̃(χ), mass flow and coupling, χ = atan(μ/v), when μ > 0) or "off" (the printed μ terms only, axial inflow matrices).')

    trim_modes: ClassVar[tuple[str, ...]] = ("load-sharing", "pitch", "wind-turbine", "torque-balance")
    cyclic_pitch: ClassVar[bool] = True

    @model_validator(mode="after")
    def _flow(self):
        check_flow(self.freestream)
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
        if self.skew == "auto" and self.advance_ratio > 0:
            if self.freestream == MOMENTUM:
                raise ValueError('model.freestream: "momentum" in skewed flow (advance_ratio > 0) is not implemented; '
                                 "give a number, or set model.skew = 'off'")
            if not self.blade_geometry().neutral_loads:
                raise ValueError("model.taper: the skewed-flow coupling is written for the default blade (taper = 1, "
                                 "root_cutout = 0, tip_loss = 1); give those, or set model.skew = 'off'")

#: Relative size above which a harmonic that blade symmetry forbids is treated as a bug.
_SYMMETRY_CHECK = 1e-11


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


def _mbc(modes, blades: int, q: int, psi: np.ndarray, direction: int):
    """Rows T(ψ_q), Ṫ, T̈ of b_q = Σ_j T_j z_j and the weights W_j with z_j = Σ_q W_j b_q.

    ``psi`` holds blade q's azimuth at each sample time (shape (L,)); the results have shape
    (L, modes).  ``direction`` = ±1 is dψ/dt (the lower rotor counter-rotates).  The
    differential mode uses (−1)^(q−1), constant in time.
    """
    L = psi.shape[0]
    T, Td, Tdd, W = (np.zeros((L, len(modes))) for _ in range(4))
    for j, mode in enumerate(modes):
        if mode == "0":
            T[:, j], W[:, j] = 1.0, 1.0 / blades
        elif mode == "d":
            T[:, j] = (-1.0) ** (q - 1)
            W[:, j] = T[:, j] / blades
        else:
            k = int(mode[:-1])
            c, s = np.cos(k * psi), np.sin(k * psi)
            if mode.endswith("c"):
                T[:, j], Td[:, j], Tdd[:, j], W[:, j] = c, -k * direction * s, -k * k * c, 2.0 * c / blades
            else:
                T[:, j], Td[:, j], Tdd[:, j], W[:, j] = s, k * direction * c, -k * k * s, 2.0 * s / blades
    return T, Td, Tdd, W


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
                   cyclic_trim=tr.cyclic)  # fmt: skip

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
        for name in ("sigma", "lift_slope", "spacing"):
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
        if isinstance(self.freestream, MassFlow):
            return self.spacing / self.freestream.convection
        return self.spacing / self.freestream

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
        if self.chi == 0.0:
            return coaxial_velocity_maps(self.basis, self.spacing, r, psi_deg, self.roles)
        return skewed_velocity_maps(self.basis, self.spacing, self.chi, r, psi_deg, self.roles)  # Eqs. (2.44), (5.29)

    def rotor_blades(self) -> tuple[RotorBlades, ...]:
        """Each rotor's Q blades (the lower rotor counter-rotates, eqs. 5.10-5.11), with its per-blade flapping outputs."""
        return tuple(RotorBlades(role=X, direction=1 if j == 0 else -1, blades=int(self.blades), sigma=self.sigma,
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
        return M if (self.chi == 0.0 or len(self.roles) == 1) else max(M, SKEWED_VELOCITY_HARMONICS)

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
def _blade_forms(model: FiniteBladeCoaxial) -> "_Assembly":
    asm = _Assembly(model)
    asm.build_forms()
    return asm


class _Assembly:
    """The finite-blade delay system of one :class:`FiniteBladeCoaxial`, built in stages.

    Signals (:class:`~coaxflow.system.SignalSpace`): x = (α_X per rotor, [z_X, ż_X per rotor]) with
    the multiblade flapping coordinates z; u = (θ_X per rotor, [θ_1c_U, θ_1s_U, θ_1c_L, θ_1s_L], η,
    [twist]).  The blade loads and flapping are written at sample times (:meth:`blade_terms`) and
    their harmonics recovered exactly (:meth:`build_forms`); :meth:`system` adds the flow-dependent
    inflow damping, the delay and the outputs.
    """

    def __init__(self, model: FiniteBladeCoaxial):
        self.model = m = model
        self.basis = basis = m.basis
        self.S = S = basis.size
        self.Q = int(m.blades)
        self.modes = m.modes
        self.nz = nz = len(self.modes)
        self.flap = m.flapping
        self.roles = roles = tuple(m.roles)
        R = len(roles)
        self.geom = geom = m.geometry
        n = R * S + (2 * R * nz if self.flap else 0)
        self.inputs = labels = m.input_labels
        self.sp = sp = SignalSpace(n=n, p=len(labels), nc=S)
        self.gal = galerkin(basis)
        self.Lam = self.gal.inflow_operator()  # M⁻¹D: Λ in axial flow (L̃ = M)
        self.chi = m.chi
        # the other rotor's field cut at M + Q harmonics of the blade azimuth (the model's own M and, for each
        # loaded harmonic m ≤ M, its first blade-passage alias Q + m; docs/forward-flight.md)
        self.skewed = skewed_coupling(basis, float(m.spacing), self.chi, harmonics=int(m.harmonics) + self.Q) \
            if (self.chi != 0.0 and R == 2) else None  # fmt: skip
        self.cp = coupling(basis, m.spacing, geometry=geom)
        self.alpha = {X: sp.x(slice(j * S, (j + 1) * S)) for j, X in enumerate(roles)}
        self.aUd = sp.xd(slice(0, S))
        self.c, self.T = sp.c(), sp.T()
        o = R * S
        self.z = {X: sp.x(slice(o + 2 * j * nz, o + (2 * j + 1) * nz)) for j, X in enumerate(roles)} if self.flap else {}
        self.zd = {X: sp.x(slice(o + (2 * j + 1) * nz, o + (2 * j + 2) * nz)) for j, X in enumerate(roles)} if self.flap else {}
        self.theta = {X: sp.u(j) for j, X in enumerate(roles)}
        self.cyclic = None
        if m.cyclic is not None:
            i = labels.index(CYCLIC_KEYS[0])
            U, L = roles
            self.cyclic = {U: (sp.u(i), sp.u(i + 1)), L: (sp.u(i + 2), sp.u(i + 3))}
        self.eta = sp.u(labels.index("eta"))
        self.twist = sp.u(labels.index("twist")) if "twist" in labels else None
        self.tw_scale = 1.0 / (1.0 - geom.root_cutout)
        msign = np.where(basis.m % 2 == 0, 1.0, -1.0)  # cos/sin(m(ψ + π)) = (−1)^m cos/sin(mψ)
        self.adj = np.diag(msign)
        P = basis.pressure_mask.astype(float)
        kappa = np.where(basis.m == 0, m.sigma * m.lift_slope / 8.0, m.sigma * m.lift_slope / 4.0)
        self.rowscale = np.diag(P * kappa / self.Q)  # κ_m/Q on pressure rows only (5.7-5.9, 5.31)

    def azimuth(self, psi: np.ndarray) -> np.ndarray:
        """(L, n_shapes, S): each state's azimuthal factor at blade azimuth ψ, in its shape's row."""
        basis = self.basis
        mpsi = psi[:, None] * basis.m[None, :]
        fac = np.where(basis.is_cos[None, :], np.cos(mpsi), np.sin(mpsi))
        Az = np.zeros((psi.size, len(basis.shapes), self.S))
        Az[:, basis.shape_index, np.arange(self.S)] = fac
        return Az

    def coupling_terms(self, X: str, psi, s, Az):
        """The velocity sources of rotor X's blade load and flapping moment at blade azimuths ψ.

        Axial flow: the separable couplings (own-disk shapes for the upper rotor's delayed states and
        co-states on the lower disk, off-disk shapes otherwise; 5.27–5.30, 5.36–5.44).  Skewed flow:
        the projected fields of :mod:`coaxflow.skew_coupling` at ψ.  Returns the own-disk form
        w_own (its loads use B, B2, B̃, B̃2) and the other rotor's load and flap forms (None for an
        isolated rotor), without the sign (they are subtracted).
        """
        cp, mu, flap, col = self.cp, self.model.advance_ratio, self.flap, _col
        U = self.roles[0]
        if len(self.roles) == 1:  # an isolated rotor: its own states only (Eq. 5.27)
            return Az @ self.alpha[U], None, None
        L = self.roles[1]
        if self.skewed is None:
            own = {U: self.alpha[U], L: self.alpha[L] + self.aUd + self.adj @ self.c}[X]  # Eqs. (5.27), (5.28) + (5.30) delayed
            off = {U: self.alpha[L], L: -(self.adj @ self.T)}[X]  # Eqs. (5.29), (5.30) current co-states (ψ*)
            w_off = Az @ off
            load = (cp.C + col(mu * s) * cp.C2) @ w_off
            flap_term = (cp.Ct[None, :] + col(mu * s) * cp.Ct2[None, :]) @ w_off if flap else None
            return Az @ own, load, flap_term
        sc = self.skewed
        side, signals = ("upper", {"alpha_other": self.alpha[L]}) if X == U else \
            ("lower", {"alpha_delayed": self.aUd, "costate": self.c, "terminal": self.T})  # fmt: skip
        load = flap_term = None
        for name, form in signals.items():
            term = (sc.matrices(side, "load", name, psi) + col(mu * s) * sc.matrices(side, "load_mu", name, psi)) @ form
            load = term if load is None else load + term
            if flap:
                ft = (sc.matrices(side, "flap", name, psi) + col(mu * s) * sc.matrices(side, "flap_mu", name, psi)) @ form
                flap_term = ft if flap_term is None else flap_term + ft
        return Az @ self.alpha[X], load, flap_term

    def pitch(self, X: str, s, co):
        """Blade pitch θ_q = θ + θ_1c cos ψ'_q + θ_1s sin ψ'_q (ψ' the rotor's own azimuth: cos ψ' = cos ψ,
        sin ψ' = s, the same mirror as the in-plane flow of eq. 5.13)."""
        if self.cyclic is None:
            return self.theta[X]
        c1, s1 = self.cyclic[X]
        return self.theta[X] + co * c1 + s * s1

    def blade_terms(self, t: np.ndarray):
        """Loads (5.31-5.32), MBC flapping accelerations (5.47-5.48) and per-blade outputs at the
        sample times ``t`` (all at once)."""
        m, sp, cp, Q, S, nz, flap = self.model, self.sp, self.cp, self.Q, self.S, self.nz, self.flap
        mu, eta_in, col = m.advance_ratio, self.eta, _col
        A, A2, A3, A4 = cp.A[:, None], cp.A2[:, None], cp.A3[:, None], cp.A4[:, None]
        Bt, Bt2 = cp.Bt[None, :], cp.Bt2[None, :]
        direction = {X: (1 if j == 0 else -1) for j, X in enumerate(self.roles)}  # Eqs. (5.10), (5.11)
        ref = TWIST_REFERENCE
        loads, flaps, b_out, bd_out = {}, {}, {}, {}
        for X in self.roles:
            tau = sp.zero(S)
            zdd = sp.zero(nz) if flap else None
            bq_rows, bdq_rows = [], []
            for q in range(1, Q + 1):
                psi = direction[X] * (t + 2.0 * math.pi * (q - 1) / Q)
                # U_T = r̄ + μ s: the lower rotor turns the other way, so its blades meet the
                # in-plane flow as the mirror image, s = −sin ψ_{q,L} (Eq. (5.13), errata)
                s, co = direction[X] * np.sin(psi), np.cos(psi)
                Az = self.azimuth(psi)
                w_own, other_load, other_flap = self.coupling_terms(X, psi, s, Az)
                theta = self.pitch(X, s, co)
                if flap:
                    Tq, Tdq, Tddq, Wq = _mbc(self.modes, Q, q, psi, direction[X])
                    bq = Tq[:, None, :] @ self.z[X]
                    bdq = Tq[:, None, :] @ self.zd[X] + Tdq[:, None, :] @ self.z[X]
                    bq_rows.append(bq)
                    bdq_rows.append(bdq)
                else:
                    bq = bdq = sp.zero(1)
                bracket = (A + col(2 * mu * s) * A2 + col(mu * mu * s * s) * A3) @ theta  # Eqs. (5.31), (5.32)
                if self.twist is not None:  # θ(r̄) − θ = t(r̄ − ¾)/(1 − r̄₀) through the same U_T² weights
                    tw = (A4 - ref * A) + col(2 * mu * s) * (A - ref * A2) + col(mu * mu * s * s) * (A2 - ref * A3)
                    bracket = bracket + (self.tw_scale * tw) @ self.twist
                bracket = bracket - (A2 + col(mu * s) * A3) @ eta_in - (cp.B + col(mu * s) * cp.B2) @ w_own
                if other_load is not None:
                    bracket = bracket - other_load
                bracket = bracket - (A + col(mu * s) * A2) @ bdq - (col(mu * co) * A2 + col(mu * mu * co * s) * A3) @ bq
                tau = tau + self.rowscale @ (Az.transpose(0, 2, 1) @ bracket)
                if flap:
                    g2, p2 = flap.lock_number / 2.0, flap.p_squared
                    k_th, k_eta, k_bd, k_b = _flap_coefficients(cp, mu, s, co)
                    rhs = k_th * theta  # Eqs. (5.47), (5.48) with ψ_{q,L} and b (errata)
                    if self.twist is not None:
                        rhs = rhs + _twist_moment(cp, mu, s, self.tw_scale) * self.twist
                    rhs = rhs - k_eta * eta_in - (Bt + col(mu * s) * Bt2) @ w_own
                    if other_flap is not None:
                        rhs = rhs - other_flap
                    rhs = rhs - k_bd * bdq - k_b * bq
                    bdd = -p2 * bq + g2 * rhs  # Eq. (5.40) in the form (5.47)
                    # MBC: z̈_j = Σ_q W_j b̈_q − 2(Σ_q W_j Ṫ) ż − (Σ_q W_j T̈) z
                    zd = self.zd[X]
                    zdd = (zdd + Wq[:, :, None] @ bdd - (2.0 * np.einsum("li,lj->lij", Wq, Tdq)) @ zd
                           - np.einsum("li,lj->lij", Wq, Tddq) @ self.z[X])  # fmt: skip
            loads[X] = tau
            if flap:
                flaps[X] = zdd
                b_out[X] = SampledForm.stack(bq_rows)
                bd_out[X] = SampledForm.stack(bdq_rows)
        return loads, flaps, b_out, bd_out

    def harmonic_bound(self) -> int:
        """An upper bound on the harmonic degree of any coefficient (for exact sampling)."""
        extra = self.skewed.harmonics if self.skewed is not None else 0
        return self.model.harmonic_bound() + extra

    def build_forms(self) -> None:
        """The flow-independent forms: loads τ_X, Λτ_X, the flapping rows and per-blade outputs."""
        K = self.harmonic_bound()
        L_s = 2 * K + 3
        sample = self.blade_terms(2.0 * math.pi * np.arange(L_s) / L_s)
        period_harmonic = self.model.dynamics_harmonic

        def periodic(pick, *, blade_sum: bool) -> LinearForm:
            form = LinearForm.sampled(SampledForm.lift(pick(sample), L_s))
            return form.keep_multiples(period_harmonic, check=_SYMMETRY_CHECK * _scale(form)) if blade_sum else form

        roles = self.roles
        self.tau = {X: periodic(lambda smp, X=X: smp[0][X], blade_sum=True) for X in roles}
        self.lam_tau = {X: self.Lam @ self.tau[X] for X in roles}
        self.flap_rows, self.flap_outputs = {}, {}
        if self.flap:
            for X in roles:
                self.flap_rows[X] = (self.zd[X], periodic(lambda smp, X=X: smp[1][X], blade_sum=True))
                self.flap_outputs[X] = (periodic(lambda smp, X=X: smp[2][X], blade_sum=False),
                                        periodic(lambda smp, X=X: smp[3][X], blade_sum=False))  # fmt: skip

    def damping(self, model: FiniteBladeCoaxial) -> dict:
        """Each rotor's inflow operator (the α* + Λ_X α rows and the co-state generator)."""
        v, roles, Lam = model.freestream, self.roles, self.Lam
        if isinstance(v, MassFlow):  # Λ_X = M⁻¹ D V_mf,X (Peters & He 1995; models/massflow.py)
            gal = self.gal
            return {X: mass_flow_operator(gal.M, gal.D, v.diagonal(self.basis, j)) for j, X in enumerate(roles)}
        if self.chi == 0.0:
            return {X: v * Lam for X in roles}  # Eqs. (5.1)-(5.6): vΛ
        # Eq. (2.42) with the Peters–He mass flow, V_T = V = √(μ² + v²): Λ_v = M⁻¹D V L̃⁻¹M
        V = model.mass_flow
        G = galerkin(self.basis, self.chi).inflow_operator(mass_flow_vector(self.basis, V, V))
        return {X: G for X in roles}

    def outputs(self, model: FiniteBladeCoaxial) -> tuple[dict, dict]:
        """Velocities at the stations, loads, C_T, flapping per blade (and its first harmonic when cyclic)."""
        basis, S, Q, flap, roles = self.basis, self.S, self.Q, self.flap, self.roles
        U = roles[0]
        outputs = {}
        if flap:
            for X in roles:
                outputs[f"b_{X}"], outputs[f"bdot_{X}"] = self.flap_outputs[X]
        r, psi_deg = model.stations.grid()
        sel = {f"alpha_{X}": self.alpha[X] for X in roles} | {f"alpha_{U}_delayed": self.aUd, f"delta_{U}": self.c,
                                                              f"delta_{U}_terminal": self.T}  # fmt: skip
        vel = model.velocity_maps(r, psi_deg).forms(sel)
        if len(roles) == 1:
            below = wake_velocity_maps if self.chi == 0.0 else \
                (lambda b, d, r, p, X: skewed_wake_velocity_maps(b, d, self.chi, r, p, X))  # fmt: skip
            vel |= below(basis, model.spacing, r, psi_deg, U).forms(sel)
        i1 = model.first_pressure_state
        CT = 4.0 / math.sqrt(3.0)  # τ₁⁰ = (√3/4) C_T (D.24)
        outputs |= vel
        outputs |= {f"tau_{X}": self.tau[X] for X in roles}
        outputs |= {f"C_T_{X}": CT * (np.eye(S)[i1 : i1 + 1] @ self.tau[X]) for X in roles}
        pts = tuple(f"r={ri:g},psi={np.rad2deg(pi):g}" for ri, pi in zip(*model.stations.points()))
        coords = {name: pts for name in vel}
        coords |= {f"tau_{X}": basis.labels for X in roles} | {f"C_T_{X}": (f"C_T_{X}",) for X in roles}
        blades = tuple(str(q) for q in range(1, Q + 1))
        if flap:
            coords |= {f"{b}_{X}": blades for X in roles for b in ("b", "bdot")}
        if model.cyclic is not None and flap and Q >= 3:  # the first-harmonic (tip-path-plane) flapping, fixed frame
            for X in roles:
                for mode in ("1c", "1s"):
                    name = f"b_{mode}_{X}"
                    outputs[name] = self.sp.x(self._mode_row(X, mode))
                    coords[name] = (name,)
        return outputs, coords

    def _mode_row(self, X: str, mode: str) -> int:
        j = self.roles.index(X)
        return len(self.roles) * self.S + 2 * j * self.nz + self.modes.index(mode)

    def system(self, model: FiniteBladeCoaxial) -> DelaySystem:
        """The delay system of ``model`` (this assembly's, or one that differs only in the flow)."""
        basis, flap, roles = self.basis, self.flap, self.roles
        U = roles[0]
        damp = self.damping(model)
        rows = [-(damp[X] @ self.alpha[X]) + self.lam_tau[X] for X in roles]  # Eqs. (5.1)-(5.2), (5.4)-(5.5), (2.42)
        if flap:
            for X in roles:
                rows += list(self.flap_rows[X])
        outputs, coords = self.outputs(model)
        labels = [f"alpha_{X}[{s}]" for X in roles for s in basis.labels]
        if flap:
            for X in roles:
                labels += [f"z_{X}[{mode}]" for mode in self.modes] + [f"zdot_{X}[{mode}]" for mode in self.modes]
        fixed = {}
        if model.cyclic is not None and model.cyclic_trim == "given":
            fixed = dict(zip(CYCLIC_KEYS, (float(v) for v in model.cyclic)))
        fixed |= {"eta": float(model.climb)} | ({"twist": float(model.geometry.twist)} if self.twist is not None else {})
        return DelaySystem.from_forms(
            derivatives=LinearForm.stack(rows),
            load=self.tau[U],
            generator=damp[U],  # Eqs. (5.3), (5.6), (2.45): −δ* + Λ_v δ = M⁻¹D S τ_U
            forcing=self.Lam @ np.diag(basis.adjoint_diagonal),
            delay=model.delay,
            state_labels=labels,
            input_labels=self.inputs,
            costate_labels=tuple(f"delta_{U}[{s}]" for s in basis.labels),
            outputs=outputs,
            output_coords=coords,
            period=2.0 * math.pi,
            fixed_inputs=fixed,
        )


def _col(v):
    """One coefficient per sample time, as (L, 1, 1) for matrix sums."""
    return v[:, None, None]


def _flap_coefficients(cp, mu: float, s: np.ndarray, co: np.ndarray):
    """Coefficients of θ, η, ḃ_q, b_q in the flapping moment (5.47-5.48): ∫ s(r̄) U_T(…) r̄ dr̄ over the
    lifting blade, from the moments Sₖ = ∫ s r̄ᵏ dr̄; the default blade keeps the printed constants."""
    if cp.neutral:
        return (0.25 + 2.0 / 3.0 * mu * s + 0.5 * mu * mu * s * s, 1.0 / 3.0 + 0.5 * mu * s, 0.25 + mu * s / 3.0,
                mu * co / 3.0 + 0.5 * mu * mu * co * s)  # fmt: skip
    S1, S2, S3, _ = cp.moments
    return (S3 + 2.0 * S2 * mu * s + S1 * mu * mu * s * s, S2 + S1 * mu * s, S3 + S2 * mu * s,
            S2 * mu * co + S1 * mu * mu * co * s)  # fmt: skip


def _twist_moment(cp, mu: float, s: np.ndarray, scale: float) -> np.ndarray:
    """The flapping moment of a unit twist: ∫ s(r̄) U_T² (r̄ − ¾)/(1 − r̄₀) r̄ dr̄ (Eq. 5.40 with θ(r̄))."""
    S1, S2, S3, S4 = cp.moments
    ref = TWIST_REFERENCE
    return scale * ((S4 - ref * S3) + 2.0 * mu * s * (S3 - ref * S2) + mu * mu * s * s * (S2 - ref * S1))


def _scale(form: LinearForm) -> float:
    return max(1.0, max(float(np.abs(form.parts[k].coef).max(initial=0.0)) for k in form.parts))
