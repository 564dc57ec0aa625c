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
rotors start from rest).  The delay is d̄ = d/v (docs/errata.md, decision 3).  μ > 0 runs with
the printed terms but without the wake skew L̃(χ) (a warning says so).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from coaxflow._schema import Count, ModelTable, Real
from coaxflow.basis import InflowBasis
from coaxflow.coupling import coaxial_velocity_maps, coupling
from coaxflow.matrices import galerkin
from coaxflow.models.base import ModelBase, Stations
from coaxflow.models.poc import Flapping
from coaxflow.skew import mass_flow as mass_flow_vector
from coaxflow.skew import skew_angle
from coaxflow.skew_coupling import skewed_coupling, skewed_velocity_maps
from coaxflow.system import DelaySystem, LinearForm, SampledForm, SignalSpace
from coaxflow.velocity import VelocityMaps

__all__ = ["FiniteBladeCoaxial", "FiniteBladeModel", "SkewedWakeWarning", "mbc_modes", "DEFAULT_FREESTREAM", "MAX_COND_M", "CYCLIC_KEYS"]

#: The cyclic pitch inputs, rad: θ_q = θ + θ_1c cos ψ'_q + θ_1s sin ψ'_q in each rotor's own azimuth ψ'.
CYCLIC_KEYS = ("theta_1c_U", "theta_1s_U", "theta_1c_L", "theta_1s_L")
#: Flow through the disks v (per ΩR) when ``freestream`` is not given (helicopter runs, §5.3).
DEFAULT_FREESTREAM = 0.1
#: Largest cond₂(M) of the Galerkin mass matrix a configuration may ask for (docs/matrices.md).
MAX_COND_M = 1e11


def wind_turbine_flow(climb: float) -> float:
    """v = η + ν with the optimum induced flow ν = −η/3 (eq. 6.1): the flow through a turbine."""
    return climb - climb / 3.0


class FiniteBladeModel(ModelTable):
    """``kind = "finite-blade"``: Q blades per rotor, M harmonics, N states per harmonic (Ch. 5)."""

    kind: Literal["finite-blade"]
    blades: Count = Field(3, ge=1, le=16, description="Blades per rotor Q, in [1, 16].")
    harmonics: Count = Field(3, ge=0, le=40, description="Highest inflow harmonic M, in [0, 40].")
    states: Count = Field(2, ge=1, le=20, description="Inflow states per harmonic N (n = m+1..m+N), in [1, 20]; limited by the conditioning of M.")
    sigma: Real = Field(0.1, gt=0, le=1, description="Solidity σ, in (0, 1].")
    lift_slope: Real = Field(5.73, gt=0, le=10, description="Lift-curve slope a (per rad), in (0, 10].")
    freestream: Real | None = Field(None, gt=0, le=10, description="Flow through the disks v (per ΩR), in (0, 10]; default 0.1, or η + ν for a wind-turbine trim; delay d̄ = d/v.")
    climb: Real = Field(0.0, ge=-1, le=1, description="Climb (or wind) speed η through the disks (per ΩR), in [-1, 1].")
    advance_ratio: Real = Field(0.0, ge=0, le=1, description="Advance ratio μ (per ΩR), in [0, 1].")
    spacing: Real = Field(1.0, gt=0, le=100, description="Rotor spacing d (rotor radii), in (0, 100].")
    skew: Literal["auto", "off"] = Field("auto", description='Wake skew in edgewise flow: "auto" (the skewed inflow L̃(χ), mass flow and coupling, χ = atan(μ/v), when μ > 0) or "off" (the printed μ terms only, axial inflow matrices).')

    trim_modes: ClassVar[tuple[str, ...]] = ("load-sharing", "pitch", "wind-turbine")
    cyclic_pitch: ClassVar[bool] = True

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

    def flow(self, trim_mode: str) -> float:
        """v: ``freestream`` if given, else η + ν (eq. 6.1) for a wind-turbine trim, else 0.1."""
        if self.freestream is not None:
            return self.freestream
        return wind_turbine_flow(self.climb) if trim_mode == "wind-turbine" else DEFAULT_FREESTREAM

    @property
    def period(self) -> float:
        """Period of the dynamics' coefficients (Ωt): 2π/Q, or 4π/Q for even Q with flapping."""
        Q = self.blades
        return 2.0 * math.pi / (Q // 2 if (self.flapping and Q % 2 == 0) else Q)

    def delay_for(self, trim_mode: str) -> float:
        return self.spacing / self.flow(trim_mode)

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
    freestream : float
        Flow through the disks v (per ΩR); sets the delay d̄ = d/v and the inflow damping vΛ.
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
    roles : (str, str)
        Letters naming the rotors in outputs: ("U", "L") for a coaxial helicopter rotor,
        ("F", "T") for front and trailing wind turbines (Chapter 6).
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
    roles: tuple[str, str] = ("U", "L")
    skew: Literal["auto", "off"] = "auto"
    cyclic: tuple[float, float, float, float] | None = None
    cyclic_trim: Literal["given", "zero-flapping"] = "given"

    kind: ClassVar[str] = "finite-blade"
    config_table: ClassVar[type] = FiniteBladeModel
    description: ClassVar[str] = "coaxial rotor or tandem turbines with finite blades"

    @property
    def load_outputs(self) -> tuple[str, str]:
        """The thrust coefficient of each rotor, ``C_T_U``, ``C_T_L`` (``C_T_F``, ``C_T_T`` for turbines)."""
        return tuple(f"C_T_{X}" for X in self.roles)

    @classmethod
    def from_config(cls, config) -> "FiniteBladeCoaxial":
        m, tr = config.model, config.trim
        mode = tr.mode
        given = tuple(float(getattr(tr, k)) for k in CYCLIC_KEYS)
        cyclic = given if (tr.cyclic == "zero-flapping" or any(given)) else None
        return cls(blades=m.blades, harmonics=m.harmonics, states=m.states, sigma=m.sigma, lift_slope=m.lift_slope,
                   freestream=m.flow(mode), climb=m.climb, advance_ratio=m.advance_ratio, spacing=m.spacing,
                   flapping=Flapping.from_config(m), stations=Stations.from_config(config.output),
                   roles=("F", "T") if mode == "wind-turbine" else ("U", "L"), skew=m.skew, cyclic=cyclic,
                   cyclic_trim=tr.cyclic)  # fmt: skip

    @property
    def inputs(self) -> tuple[str, ...]:
        """The control inputs: the collective pitch of each rotor, and the cyclic pitch when it is trimmed (rad)."""
        return ("theta_U", "theta_L") + (CYCLIC_KEYS if self.cyclic_trim == "zero-flapping" else ())

    @property
    def chi(self) -> float:
        """The wake skew angle χ = atan(μ/v) (rad; the flow v through the disks read as the normal flow λ,
        docs/forward-flight.md), 0 in axial flow or with ``skew = "off"``."""
        if self.skew == "off" or self.advance_ratio == 0.0:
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
        for name in ("sigma", "lift_slope", "freestream", "spacing"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be positive and finite, got {v}")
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

    # ---- structure ------------------------------------------------------------------------
    @property
    def basis(self) -> InflowBasis:
        return InflowBasis(max_harmonic=int(self.harmonics), states_per_harmonic=int(self.states))

    @property
    def delay(self) -> float:
        """d̄ = d / v: the time the upper rotor's wake takes to convect over the spacing."""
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

    def wind_turbine_pitch(self) -> tuple[float, float]:
        """θ of the front and trailing turbines, eq. 6.3 (the same for both)."""
        th = self.wind_turbine_operating_point()["theta"]
        return th, th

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
        U, L = self.roles
        targets = {f"tau_{U}": (i, goal), f"tau_{L}": (i, goal)}
        if self.cyclic_trim == "zero-flapping":
            targets |= {f"b_{mode}_{X}": (0, 0.0) for X in (U, L) for mode in ("1c", "1s")}
        return targets

    def state_groups(self):
        S = self.basis.size
        U, L = self.roles
        g = {f"alpha_{U}": list(range(S)), f"alpha_{L}": list(range(S, 2 * S))}
        if self.flapping:
            Q = int(self.blades)
            o = 2 * S
            g |= {f"flap_{U}": list(range(o, o + Q)), f"flaprate_{U}": list(range(o + Q, o + 2 * Q)),
                  f"flap_{L}": list(range(o + 2 * Q, o + 3 * Q)), f"flaprate_{L}": list(range(o + 3 * Q, o + 4 * Q))}  # fmt: skip
        return g

    def output_dims(self) -> dict[str, tuple[str, ...]]:
        """Velocities over the stations (r, ψ), loads over the states, flapping over the blades."""
        U, L = self.roles
        vel = (f"V_{U}{U}", f"V_{U}{L}", f"V_{L}{U}", f"V_{L}{L}", f"V_{U}", f"V_{L}")
        out = {name: ("r", "psi") for name in vel} | {f"tau_{U}": ("state",), f"tau_{L}": ("state",)}
        if self.flapping:
            out |= {f"{b}_{X}": ("blade",) for b in ("b", "bdot") for X in (U, L)}
        return out

    def state_group_coords(self) -> dict[str, tuple[str, tuple[str, ...]]]:
        """The multiblade flapping coordinates are over ``mode`` (0, 1c, 1s, …, d)."""
        U, L = self.roles
        if not self.flapping:
            return {}
        return {f"{g}_{X}": ("mode", self.modes) for g in ("flap", "flaprate") for X in (U, L)}

    def velocity_maps(self, r, psi_deg) -> VelocityMaps:
        """Disk velocities at fixed-frame points (r̄, ψ in deg), eqs. 5.15-5.16 and 5.27-5.30."""
        if self.chi == 0.0:
            return coaxial_velocity_maps(self.basis, self.spacing, r, psi_deg, self.roles)
        return skewed_velocity_maps(self.basis, self.spacing, self.chi, r, psi_deg, self.roles)  # Eqs. (2.44), (5.29)

    def harmonic_bound(self) -> int:
        """An upper bound on the harmonic degree of any coefficient (for exact sampling)."""
        return 2 * int(self.harmonics) + int(self.blades) + 4

    @property
    def input_labels(self) -> tuple[str, ...]:
        """Inputs of the system: collectives, the cyclic pitch when present, the climb η (fixed, last)."""
        return ("theta_U", "theta_L") + (CYCLIC_KEYS if self.cyclic is not None else ()) + ("eta",)

    # ---- assembly -------------------------------------------------------------------------
    def system(self) -> DelaySystem:
        """The periodic delay system of Chapter 5 (eqs. 5.1–5.48), with the wake skew of forward flight."""
        if self.advance_ratio > 0 and self.chi == 0.0:
            warnings.warn(
                f"advance_ratio = {self.advance_ratio:g}: edgewise flow runs with the printed μ terms of eqs. 5.31-5.32 "
                "and 5.47-5.48 but without the wake skew L̃(χ) (axial-flow inflow matrices; model.skew = 'off')",
                SkewedWakeWarning,
                stacklevel=2,
            )
        return _Assembly(self).system()


class _Assembly:
    """The finite-blade delay system of one :class:`FiniteBladeCoaxial`, built in stages.

    Signals (:class:`~coaxflow.system.SignalSpace`): x = (α_U, α_L, [z_U, ż_U, z_L, ż_L]) with the
    multiblade flapping coordinates z; u = (θ_U, θ_L, [θ_1c_U, θ_1s_U, θ_1c_L, θ_1s_L], η).  The blade
    loads and flapping are written at sample times (:meth:`blade_terms`) and their harmonics recovered
    exactly (:meth:`periodic`).
    """

    def __init__(self, model: FiniteBladeCoaxial):
        self.model = m = model
        self.basis = basis = m.basis
        self.S = S = basis.size
        self.Q = int(m.blades)
        self.modes = m.modes
        self.nz = nz = len(self.modes)
        self.flap = m.flapping
        n = 2 * S + (4 * nz if self.flap else 0)
        self.inputs = m.input_labels
        self.sp = sp = SignalSpace(n=n, p=len(self.inputs), nc=S)
        self.Lam = galerkin(basis).inflow_operator()  # M⁻¹D: Λ in axial flow (L̃ = M)
        self.chi = m.chi
        if self.chi == 0.0:
            self.generator = m.freestream * self.Lam  # Eqs. (5.3), (5.6): −δ* + vΛδ = ΛSτ_U
            self.skewed = None
        else:  # Eq. (2.42) with the Peters–He mass flow, V_T = V = √(μ² + v²): Λ_v = M⁻¹D V L̃⁻¹M
            V = m.mass_flow
            self.generator = galerkin(basis, self.chi).inflow_operator(mass_flow_vector(basis, V, V))
            self.skewed = skewed_coupling(basis, float(m.spacing), self.chi)
        self.cp = coupling(basis, m.spacing)
        U, L = self.roles = m.roles
        self.aU, self.aL, self.aUd = sp.x(slice(0, S)), sp.x(slice(S, 2 * S)), sp.xd(slice(0, S))
        self.c, self.T = sp.c(), sp.T()
        o = 2 * S
        self.z = {U: sp.x(slice(o, o + nz)), L: sp.x(slice(o + 2 * nz, o + 3 * nz))} if self.flap else {}
        self.zd = {U: sp.x(slice(o + nz, o + 2 * nz)), L: sp.x(slice(o + 3 * nz, o + 4 * nz))} if self.flap else {}
        self.theta = {U: sp.u(0), L: sp.u(1)}
        self.cyclic = {U: (sp.u(2), sp.u(3)), L: (sp.u(4), sp.u(5))} if m.cyclic is not None else None
        self.eta = sp.u(len(self.inputs) - 1)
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
        """The other rotor's velocity in rotor X's blade load and flapping moment at blade azimuths ψ.

        Axial flow: the separable couplings (own-disk shapes for the upper rotor's delayed states and
        co-states on the lower disk, off-disk shapes otherwise; 5.27–5.30, 5.36–5.44).  Skewed flow:
        the projected fields of :mod:`coaxflow.skew_coupling` at ψ.  Returns (load, flap) forms
        without the sign (they are subtracted) and the own-disk form whose loads use B, B2, B̃, B̃2.
        """
        U, L = self.roles
        cp, mu = self.cp, self.model.advance_ratio
        col = _col
        if self.skewed is None:
            own = {U: self.aU, L: self.aL + self.aUd + self.adj @ self.c}[X]  # Eqs. (5.27), (5.28) + (5.30) delayed
            off = {U: self.aL, L: -(self.adj @ self.T)}[X]  # Eqs. (5.29), (5.30) current co-states (ψ*)
            w_off = Az @ off
            load = (cp.C + col(mu * s) * cp.C2) @ w_off
            flap = (cp.Ct[None, :] + col(mu * s) * cp.Ct2[None, :]) @ w_off if self.flap else None
            return Az @ own, load, flap
        sc = self.skewed
        side, signals = ("upper", {"alpha_other": self.aL}) if X == U else \
            ("lower", {"alpha_delayed": self.aUd, "costate": self.c, "terminal": self.T})  # fmt: skip
        load = flap = None
        for name, form in signals.items():
            term = (sc.matrices(side, "load", name, psi) + col(mu * s) * sc.matrices(side, "load_mu", name, psi)) @ form
            load = term if load is None else load + term
            if self.flap:
                ft = (sc.matrices(side, "flap", name, psi) + col(mu * s) * sc.matrices(side, "flap_mu", name, psi)) @ form
                flap = ft if flap is None else flap + ft
        own = self.aU if X == U else self.aL
        return Az @ own, load, flap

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
        A, A2, A3 = cp.A[:, None], cp.A2[:, None], cp.A3[:, None]
        Bt, Bt2 = cp.Bt[None, :], cp.Bt2[None, :]
        U, L = self.roles
        direction = {U: 1, L: -1}  # Eqs. (5.10), (5.11)
        loads, flaps, b_out, bd_out = {}, {}, {}, {}
        for X in (U, L):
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
                bracket = (  # Eqs. (5.31), (5.32)
                    (A + col(2 * mu * s) * A2 + col(mu * mu * s * s) * A3) @ theta
                    - (A2 + col(mu * s) * A3) @ eta_in
                    - (cp.B + col(mu * s) * cp.B2) @ w_own
                    - other_load
                    - (A + col(mu * s) * A2) @ bdq
                    - (col(mu * co) * A2 + col(mu * mu * co * s) * A3) @ bq
                )
                tau = tau + self.rowscale @ (Az.transpose(0, 2, 1) @ bracket)
                if flap:
                    g2, p2 = flap.lock_number / 2.0, flap.p_squared
                    rhs = (  # Eqs. (5.47), (5.48) with ψ_{q,L} and b (errata)
                        (0.25 + 2.0 / 3.0 * mu * s + 0.5 * mu * mu * s * s) * theta
                        - (1.0 / 3.0 + 0.5 * mu * s) * eta_in
                        - (Bt + col(mu * s) * Bt2) @ w_own
                        - other_flap
                        - (0.25 + mu * s / 3.0) * bdq
                        - (mu * co / 3.0 + 0.5 * mu * mu * co * s) * bq
                    )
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

    def outputs(self, tau, periodic) -> tuple[dict, dict]:
        """Velocities at the stations, loads, C_T, flapping per blade (and its first harmonic when trimmed)."""
        m, basis, S, Q, flap = self.model, self.basis, self.S, self.Q, self.flap
        U, L = self.roles
        outputs = {}
        if flap:
            for X in (U, L):
                outputs[f"b_{X}"] = periodic(lambda smp, X=X: smp[2][X], blade_sum=False)
                outputs[f"bdot_{X}"] = periodic(lambda smp, X=X: smp[3][X], blade_sum=False)
        r, psi_deg = m.stations.grid()
        maps = m.velocity_maps(r, psi_deg)
        vel = maps.forms({f"alpha_{U}": self.aU, f"alpha_{L}": self.aL, f"alpha_{U}_delayed": self.aUd,
                          f"delta_{U}": self.c, f"delta_{U}_terminal": self.T})  # fmt: skip
        i1 = m.first_pressure_state
        CT = 4.0 / math.sqrt(3.0)  # τ₁⁰ = (√3/4) C_T (D.24)
        outputs |= vel
        outputs |= {f"tau_{U}": tau[U], f"tau_{L}": tau[L],
                    f"C_T_{U}": CT * (np.eye(S)[i1 : i1 + 1] @ tau[U]), f"C_T_{L}": CT * (np.eye(S)[i1 : i1 + 1] @ tau[L])}  # fmt: skip
        pts = tuple(f"r={ri:g},psi={np.rad2deg(pi):g}" for ri, pi in zip(*m.stations.points()))
        coords = {name: pts for name in vel}
        coords |= {f"tau_{U}": basis.labels, f"tau_{L}": basis.labels, f"C_T_{U}": (f"C_T_{U}",), f"C_T_{L}": (f"C_T_{L}",)}
        blades = tuple(str(q) for q in range(1, Q + 1))
        if flap:
            coords |= {f"b_{U}": blades, f"b_{L}": blades, f"bdot_{U}": blades, f"bdot_{L}": blades}
        if m.cyclic is not None and flap and Q >= 3:  # the first-harmonic (tip-path-plane) flapping, fixed frame
            for X in (U, L):
                for mode in ("1c", "1s"):
                    name = f"b_{mode}_{X}"
                    outputs[name] = self.sp.x(self._mode_row(X, mode))
                    coords[name] = (name,)
        return outputs, coords

    def _mode_row(self, X: str, mode: str) -> int:
        U, L = self.roles
        o = 2 * self.S + (0 if X == U else 2 * self.nz)
        return o + self.modes.index(mode)

    def system(self) -> DelaySystem:
        m, basis, S, Lam, flap = self.model, self.basis, self.S, self.Lam, self.flap
        U, L = self.roles
        K = self.harmonic_bound()
        L_s = 2 * K + 3
        sample = self.blade_terms(2.0 * math.pi * np.arange(L_s) / L_s)
        period_harmonic = m.dynamics_harmonic

        def periodic(pick, *, blade_sum: bool) -> LinearForm:
            form = LinearForm.sampled(SampledForm.lift(pick(sample), L_s))
            return form.keep_multiples(period_harmonic, check=_SYMMETRY_CHECK * _scale(form)) if blade_sum else form

        tau = {X: periodic(lambda smp, X=X: smp[0][X], blade_sum=True) for X in (U, L)}
        if self.skewed is None:
            v = m.freestream
            rows = [-v * (Lam @ self.aU) + Lam @ tau[U], -v * (Lam @ self.aL) + Lam @ tau[L]]  # Eqs. (5.1)-(5.2), (5.4)-(5.5)
        else:  # Eq. (2.42): α* + Λ_v α = M⁻¹D τ
            G = self.generator
            rows = [-(G @ self.aU) + Lam @ tau[U], -(G @ self.aL) + Lam @ tau[L]]
        if flap:
            for X in (U, L):
                rows += [self.zd[X], periodic(lambda smp, X=X: smp[1][X], blade_sum=True)]
        outputs, coords = self.outputs(tau, periodic)
        labels = [f"alpha_{U}[{s}]" for s in basis.labels] + [f"alpha_{L}[{s}]" for s in basis.labels]
        if flap:
            for X in (U, L):
                labels += [f"z_{X}[{mode}]" for mode in self.modes] + [f"zdot_{X}[{mode}]" for mode in self.modes]
        fixed = {"eta": float(m.climb)}
        if m.cyclic is not None and m.cyclic_trim == "given":
            fixed = dict(zip(CYCLIC_KEYS, (float(v) for v in m.cyclic))) | fixed
        return DelaySystem.from_forms(
            derivatives=LinearForm.stack(rows),
            load=tau[U],
            generator=self.generator,  # Eqs. (5.3), (5.6), (2.45): −δ* + Λ_v δ = M⁻¹D S τ_U
            forcing=Lam @ np.diag(basis.adjoint_diagonal),
            delay=m.delay,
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


def _scale(form: LinearForm) -> float:
    return max(1.0, max(float(np.abs(form.parts[k].coef).max(initial=0.0)) for k in form.parts))
