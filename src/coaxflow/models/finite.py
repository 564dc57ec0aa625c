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
from coaxflow.system import DelaySystem, LinearForm, SampledForm, SignalSpace
from coaxflow.velocity import VelocityMaps

__all__ = ["FiniteBladeCoaxial", "FiniteBladeModel", "SkewedWakeWarning", "mbc_modes", "DEFAULT_FREESTREAM", "MAX_COND_M"]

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

    trim_modes: ClassVar[tuple[str, ...]] = ("load-sharing", "pitch", "wind-turbine", "torque-balance")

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
        # then the default flow v = η + ν = 2η/3 (eq. 6.1) is positive too: nothing more to check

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

    kind: ClassVar[str] = "finite-blade"
    config_table: ClassVar[type] = FiniteBladeModel
    description: ClassVar[str] = "coaxial rotor or tandem turbines with finite blades"

    @property
    def load_outputs(self) -> tuple[str, ...]:
        """The thrust coefficient of each rotor, ``C_T_U``, ``C_T_L`` (``C_T_F``, ``C_T_T`` for turbines)."""
        return tuple(f"C_T_{X}" for X in self.roles)

    @property
    def inputs(self) -> tuple[str, ...]:
        """The collective pitch of each rotor, ``theta_U`` (, ``theta_L``)."""
        return ("theta_U", "theta_L")[: len(self.roles)]

    @property
    def rotors(self) -> int:
        return len(self.roles)

    @classmethod
    def from_config(cls, config, *, flow: MassFlow | None = None) -> "FiniteBladeCoaxial":
        """The model of a validated configuration; with ``freestream = "momentum"`` give the solved
        ``flow`` (:func:`coaxflow.performance.operating_point` does)."""
        m = config.model
        mode = config.trim.mode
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
        return cls(blades=m.blades, harmonics=m.harmonics, states=m.states, sigma=m.sigma, lift_slope=m.lift_slope,
                   freestream=v, climb=m.climb, advance_ratio=m.advance_ratio, spacing=m.spacing,
                   flapping=Flapping.from_config(m), stations=Stations.from_config(config.output),
                   roles=roles[: m.rotors], geometry=m.blade_geometry())  # fmt: skip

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
        elif not (self.freestream > 0 and math.isfinite(self.freestream)):
            raise ValueError(f"freestream must be positive and finite, got {self.freestream}")
        for name in ("climb", "advance_ratio"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")
        if self.advance_ratio < 0:
            raise ValueError("advance_ratio must be >= 0")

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
        """Equal revolution-averaged thrust: mean τ₁⁰ = (√3/4) C_T on both rotors (D.24, D.35)."""
        i = self.first_pressure_state
        goal = math.sqrt(3.0) / 4.0 * trim.C_T
        return {f"tau_{X}": (i, goal) for X in self.roles}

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
        return coaxial_velocity_maps(self.basis, self.spacing, r, psi_deg, self.roles)

    def rotor_blades(self) -> tuple[RotorBlades, ...]:
        """Each rotor's Q blades (the lower rotor counter-rotates, eqs. 5.10-5.11), with its per-blade flapping outputs."""
        return tuple(RotorBlades(role=X, direction=1 if j == 0 else -1, blades=int(self.blades), sigma=self.sigma,
                                 lift_slope=self.lift_slope, geometry=self.geometry, climb=float(self.climb),
                                 advance_ratio=float(self.advance_ratio), pitch_input=j,
                                 flap=(f"b_{X}", f"bdot_{X}") if self.flapping else None, harmonics=int(self.harmonics),
                                 radial_degree=self.basis.n_max, spacing=self.spacing)
                     for j, X in enumerate(self.roles))  # fmt: skip

    def harmonic_bound(self) -> int:
        """An upper bound on the harmonic degree of any coefficient (for exact sampling)."""
        return 2 * int(self.harmonics) + int(self.blades) + 4

    # ---- assembly -------------------------------------------------------------------------
    def system(self) -> DelaySystem:
        if self.advance_ratio > 0:
            warnings.warn(
                f"advance_ratio = {self.advance_ratio:g}: edgewise flow runs with the printed μ terms of eqs. 5.31-5.32 "
                "and 5.47-5.48 but without the wake skew L̃(χ) (axial-flow inflow matrices)",
                SkewedWakeWarning,
                stacklevel=2,
            )
        # the blade loads and flapping do not depend on the flow parameter: built once per geometry
        # (a momentum-flow iteration rebuilds only the damping), see _blade_parts
        bp = _blade_parts(self if self.freestream == _PARTS_FLOW else replace(self, freestream=_PARTS_FLOW))
        basis, gal, Lam, roles, alpha, lam_tau = bp.basis, bp.gal, bp.Lam, bp.roles, bp.alpha, bp.lam_tau
        v, U = self.freestream, roles[0]
        if isinstance(v, MassFlow):  # Λ_X = M⁻¹ D V_mf,X (Peters & He 1995; models/massflow.py)
            damp = {X: mass_flow_operator(gal.M, gal.D, v.diagonal(basis, j)) for j, X in enumerate(roles)}
            rows = [-(damp[X] @ alpha[X]) + lam_tau[X] for X in roles]
            generator = damp[U]
        else:
            rows = [-v * (Lam @ alpha[X]) + lam_tau[X] for X in roles]  # Eqs. (5.1)-(5.2), (5.4)-(5.5)
            generator = v * Lam  # Eqs. (5.3), (5.6): −δ* + vΛδ = ΛSτ_U
        outputs = {}
        if self.flapping:
            for X in roles:
                rows += list(bp.flap_rows[X])
                outputs[f"b_{X}"], outputs[f"bdot_{X}"] = bp.flap_outputs[X]
        return self._assemble(bp, rows, outputs, generator)

    def _assemble(self, bp, rows, outputs, generator) -> DelaySystem:
        """The outputs, labels and the DelaySystem from the state rows."""
        basis, Lam, roles, alpha, tau = bp.basis, bp.Lam, bp.roles, bp.alpha, bp.tau
        U, S, Q, flap, modes = roles[0], basis.size, int(self.blades), self.flapping, self.modes
        aUd, c, T = bp.aUd, bp.c, bp.T
        R = len(roles)
        geom = self.geometry
        twist = geom.twist != 0.0
        r, psi_deg = self.stations.grid()
        maps = self.velocity_maps(r, psi_deg)
        sel = {f"alpha_{X}": alpha[X] for X in roles} | {f"alpha_{U}_delayed": aUd, f"delta_{U}": c, f"delta_{U}_terminal": T}
        vel = maps.forms(sel)
        if R == 1:
            vel |= wake_velocity_maps(basis, self.spacing, r, psi_deg, U).forms(sel)
        i1 = self.first_pressure_state
        CT = 4.0 / math.sqrt(3.0)  # τ₁⁰ = (√3/4) C_T (D.24)
        outputs |= vel
        outputs |= {f"tau_{X}": tau[X] for X in roles}
        outputs |= {f"C_T_{X}": CT * (np.eye(S)[i1 : i1 + 1] @ tau[X]) for X in roles}
        pts = tuple(f"r={ri:g},psi={np.rad2deg(pi):g}" for ri, pi in zip(*self.stations.points()))
        coords = {name: pts for name in vel}
        coords |= {f"tau_{X}": basis.labels for X in roles} | {f"C_T_{X}": (f"C_T_{X}",) for X in roles}
        blades = tuple(str(q) for q in range(1, Q + 1))
        if flap:
            coords |= {f"{b}_{X}": blades for X in roles for b in ("b", "bdot")}
        labels = [f"alpha_{X}[{s}]" for X in roles for s in basis.labels]
        if flap:
            for X in roles:
                labels += [f"z_{X}[{m}]" for m in modes] + [f"zdot_{X}[{m}]" for m in modes]
        fixed = {"eta": float(self.climb)} | ({"twist": float(geom.twist)} if twist else {})
        return DelaySystem.from_forms(
            derivatives=LinearForm.stack(rows),
            load=tau[U],
            generator=generator,
            forcing=Lam @ np.diag(basis.adjoint_diagonal),
            delay=self.delay,
            state_labels=labels,
            input_labels=self.inputs + tuple(fixed),
            costate_labels=tuple(f"delta_{U}[{s}]" for s in basis.labels),
            outputs=outputs,
            output_coords=coords,
            period=2.0 * math.pi,
            fixed_inputs=fixed,
        )

    def blade_parts(self) -> "_BladeParts":
        """The flow-independent blocks of :meth:`system`: loads (5.31-5.32), Λτ, the multiblade flapping
        rows (5.47-5.48) and the per-blade flapping outputs (uncached; :meth:`system` caches them)."""
        basis = self.basis
        S = basis.size
        Q = int(self.blades)
        modes = self.modes
        nz = len(modes)
        flap = self.flapping
        roles = tuple(self.roles)
        R = len(roles)
        geom = self.geometry
        twist = geom.twist != 0.0
        n = R * S + (2 * R * nz if flap else 0)
        sp = SignalSpace(n=n, p=R + (2 if twist else 1), nc=S)
        gal = galerkin(basis)
        Lam = gal.inflow_operator()  # Λ = M⁻¹D (axial flow, L̃ = M)
        cp = coupling(basis, self.spacing, geometry=geom)
        mu, eta_in = self.advance_ratio, sp.u(R)
        twist_in = sp.u(R + 1) if twist else None
        si = basis.shape_index  # state -> radial shape
        n_sh = len(basis.shapes)
        msign = np.where(basis.m % 2 == 0, 1.0, -1.0)  # cos/sin(m(ψ + π)) = (−1)^m cos/sin(mψ)
        adj = np.diag(msign)
        P = basis.pressure_mask.astype(float)
        kappa = np.where(basis.m == 0, self.sigma * self.lift_slope / 8.0, self.sigma * self.lift_slope / 4.0)
        rowscale = np.diag(P * kappa / Q)  # κ_m/Q on pressure rows only (5.7-5.9, 5.31)

        alpha = {X: sp.x(slice(j * S, (j + 1) * S)) for j, X in enumerate(roles)}
        aUd = sp.xd(slice(0, S))
        c, T = sp.c(), sp.T()
        U = roles[0]
        o = R * S
        z = {X: sp.x(slice(o + 2 * j * nz, o + (2 * j + 1) * nz)) for j, X in enumerate(roles)} if flap else {}
        zd = {X: sp.x(slice(o + (2 * j + 1) * nz, o + (2 * j + 2) * nz)) for j, X in enumerate(roles)} if flap else {}
        # sources of the velocity each rotor's blades see: on-disk (own) and off-disk (other) states
        if R == 2:
            L = roles[1]
            own = {U: alpha[U], L: alpha[L] + aUd + adj @ c}  # Eqs. (5.27), (5.28) + (5.30) delayed terms
            off = {U: alpha[L], L: -(adj @ T)}  # Eqs. (5.29), (5.30) current co-states (ψ*)
        else:  # an isolated rotor: its own states only (Eq. 5.27)
            own, off = {U: alpha[U]}, {}
        theta = {X: sp.u(j) for j, X in enumerate(roles)}
        direction = {X: (1 if j == 0 else -1) for j, X in enumerate(roles)}  # Eqs. (5.10), (5.11)
        A, A2, A3 = cp.A[:, None], cp.A2[:, None], cp.A3[:, None]
        Bt, Bt2, Ct, Ct2 = cp.Bt[None, :], cp.Bt2[None, :], cp.Ct[None, :], cp.Ct2[None, :]
        A4 = cp.A4[:, None]
        tw_scale = 1.0 / (1.0 - geom.root_cutout)

        def azimuth(psi: np.ndarray) -> np.ndarray:
            """(L, n_shapes, S): each state's azimuthal factor at blade azimuth ψ, in its shape's row."""
            mpsi = psi[:, None] * basis.m[None, :]
            fac = np.where(basis.is_cos[None, :], np.cos(mpsi), np.sin(mpsi))
            Az = np.zeros((psi.size, n_sh, S))
            Az[:, si, np.arange(S)] = fac
            return Az

        def col(v):  # one coefficient per sample time, as (L, 1, 1) for matrix sums
            return v[:, None, None]

        def at(t: np.ndarray):
            """Loads (5.31-5.32), MBC flapping accelerations (5.47-5.48) and per-blade outputs at
            the sample times ``t`` (all at once)."""
            loads, flaps, b_out, bd_out = {}, {}, {}, {}
            for X in roles:
                tau = sp.zero(S)
                zdd = sp.zero(nz) if flap else None
                bq_rows, bdq_rows = [], []
                for q in range(1, Q + 1):
                    psi = direction[X] * (t + 2.0 * math.pi * (q - 1) / Q)
                    # U_T = r̄ + μ s: the lower rotor turns the other way, so its blades meet the
                    # in-plane flow as the mirror image, s = −sin ψ_{q,L} (Eq. (5.13), errata)
                    s, co = direction[X] * np.sin(psi), np.cos(psi)
                    Az = azimuth(psi)
                    w_own = Az @ own[X]
                    w_off = Az @ off[X] if X in off else None
                    if flap:
                        Tq, Tdq, Tddq, Wq = _mbc(modes, Q, q, psi, direction[X])
                        bq = Tq[:, None, :] @ z[X]
                        bdq = Tq[:, None, :] @ zd[X] + Tdq[:, None, :] @ z[X]
                        bq_rows.append(bq)
                        bdq_rows.append(bdq)
                    else:
                        bq = bdq = sp.zero(1)
                    bracket = (A + col(2 * mu * s) * A2 + col(mu * mu * s * s) * A3) @ theta[X]  # Eqs. (5.31), (5.32)
                    if twist:  # θ(r̄) − θ = t(r̄ − ¾)/(1 − r̄₀) through the same U_T² weights
                        tw = (A4 - TWIST_REFERENCE * A) + col(2 * mu * s) * (A - TWIST_REFERENCE * A2) + col(mu * mu * s * s) * (A2 - TWIST_REFERENCE * A3)
                        bracket = bracket + (tw_scale * tw) @ twist_in
                    bracket = bracket - (A2 + col(mu * s) * A3) @ eta_in - (cp.B + col(mu * s) * cp.B2) @ w_own
                    if w_off is not None:
                        bracket = bracket - (cp.C + col(mu * s) * cp.C2) @ w_off
                    bracket = bracket - (A + col(mu * s) * A2) @ bdq - (col(mu * co) * A2 + col(mu * mu * co * s) * A3) @ bq
                    tau = tau + rowscale @ (Az.transpose(0, 2, 1) @ bracket)
                    if flap:
                        g2, p2 = flap.lock_number / 2.0, flap.p_squared
                        k_th, k_eta, k_bd, k_b = _flap_coefficients(cp, mu, s, co)
                        rhs = k_th * theta[X]  # Eqs. (5.47), (5.48) with ψ_{q,L} and b (errata)
                        if twist:
                            rhs = rhs + _twist_moment(cp, mu, s, tw_scale) * twist_in
                        rhs = rhs - k_eta * eta_in - (Bt + col(mu * s) * Bt2) @ w_own
                        if w_off is not None:
                            rhs = rhs - (Ct + col(mu * s) * Ct2) @ w_off
                        rhs = rhs - k_bd * bdq - k_b * bq
                        bdd = -p2 * bq + g2 * rhs  # Eq. (5.40) in the form (5.47)
                        # MBC: z̈_j = Σ_q W_j b̈_q − 2(Σ_q W_j Ṫ) ż − (Σ_q W_j T̈) z
                        zdd = (zdd + Wq[:, :, None] @ bdd - (2.0 * np.einsum("li,lj->lij", Wq, Tdq)) @ zd[X]
                               - np.einsum("li,lj->lij", Wq, Tddq) @ z[X])  # fmt: skip
                loads[X] = tau
                if flap:
                    flaps[X] = zdd
                    b_out[X] = SampledForm.stack(bq_rows)
                    bd_out[X] = SampledForm.stack(bdq_rows)
            return loads, flaps, b_out, bd_out

        K = self.harmonic_bound()
        L_s = 2 * K + 3
        sample = at(2.0 * math.pi * np.arange(L_s) / L_s)
        period_harmonic = self.dynamics_harmonic

        def periodic(pick, *, blade_sum: bool) -> LinearForm:
            form = LinearForm.sampled(SampledForm.lift(pick(sample), L_s))
            return form.keep_multiples(period_harmonic, check=_SYMMETRY_CHECK * _scale(form)) if blade_sum else form

        tau = {X: periodic(lambda smp, X=X: smp[0][X], blade_sum=True) for X in roles}
        flap_rows, flap_outputs = {}, {}
        if flap:
            for X in roles:
                flap_rows[X] = (zd[X], periodic(lambda smp, X=X: smp[1][X], blade_sum=True))
                flap_outputs[X] = (periodic(lambda smp, X=X: smp[2][X], blade_sum=False),
                                   periodic(lambda smp, X=X: smp[3][X], blade_sum=False))  # fmt: skip
        return _BladeParts(sp=sp, basis=basis, gal=gal, Lam=Lam, roles=roles, alpha=alpha, aUd=aUd, c=c, T=T, tau=tau,
                           lam_tau={X: Lam @ tau[X] for X in roles}, flap_rows=flap_rows, flap_outputs=flap_outputs)


#: The placeholder flow of the cached flow-independent blocks (any positive number serves).
_PARTS_FLOW = 1.0


@dataclass(frozen=True, eq=False)
class _BladeParts:
    """The flow-independent blocks of a finite-blade system (see FiniteBladeCoaxial.blade_parts)."""

    sp: SignalSpace
    basis: InflowBasis
    gal: object
    Lam: np.ndarray
    roles: tuple
    alpha: dict
    aUd: LinearForm
    c: LinearForm
    T: LinearForm
    tau: dict
    lam_tau: dict
    flap_rows: dict
    flap_outputs: dict


@lru_cache(maxsize=4)
def _blade_parts(model: "FiniteBladeCoaxial") -> _BladeParts:
    return model.blade_parts()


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
