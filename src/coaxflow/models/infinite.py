"""Chapter 4: coaxial rotor with many axisymmetric inflow states and an infinite number of blades.

Each rotor carries the N pressure/mass-source inflow states ``α_n^0`` of the Peters–Morillo
basis (``InflowBasis(max_harmonic=0, states_per_harmonic=N)``: n = 1..N); the upper rotor carries
N co-states ``δ_n^0``.  With Λ = M⁻¹D (App. C) and κ = σa/8:

    τ_U = κ P (A θ_U − B α_U − C α_L − A ḃ_U)                                          (4.46, 4.62)
    τ_L = κ P (A θ_L − B α_L − B α_U(t−d̄) − B δ_U(t−d̄|t) + C δ_U(t|t) − A ḃ_L)          (4.47, 4.63)
    α_U* + vΛ α_U = Λ τ_U,   α_L* + vΛ α_L = Λ τ_L                                    (4.48-4.49, 4.62-4.63)
    −δ_U* + vΛ δ_U = Λ S τ_U,   S = diag((−1)^{n+1})                                   (2.45, 4.50, 4.64)
    b_U** + p² b_U = (γ/2)(θ_U/4 − B̃ᵀα_U − C̃ᵀα_L − ḃ_U/4)                              (4.56)
    b_L** + p² b_L = (γ/2)(θ_L/4 − B̃ᵀα_L − B̃ᵀα_U(t−d̄) − B̃ᵀδ_U(t−d̄|t) + C̃ᵀδ_U(t|t) − ḃ_L/4)  (4.57)

P is the projection onto the pressure (m + n odd) states: a lifting rotor has a pressure jump and
no mass injection (eqs. 2.22-2.23), so the mass-source states carry no load (ERRATA decision 2).
The delay is the convection time over the spacing, d̄ = d/v (ERRATA decision 3; docs/errata.md).
Velocities (eqs. 4.12-4.17, 4.67-4.68) are outputs at the configured stations (r̄, ψ).

Blade geometry (taper, twist, root cutout, tip loss; :class:`~coaxflow.coupling.BladeGeometry`):
A, B, C, B̃, C̃ carry the chord and run over the lifting part of the blade (coupling.py), the
flapping moments 1/4 become S₃ = ∫ s r̄³ dr̄, and a twist t adds the fixed input ``twist`` with
κP t/(1 − r̄₀) (A4 − ¾A) in τ and (γ/2) t/(1 − r̄₀) (S₄ − ¾S₃) in the flapping equation (θ is the pitch
at r̄ = 0.75).  ``rotors = 1``: the upper rotor alone (no second disk); it keeps its co-states,
and ``V_below`` is the flow a distance ``spacing`` below it by the adjoint theorem (as the proof of
concept's).  ``freestream = "momentum"``: each rotor's damping is Λ_X = M⁻¹D V_mf,X
(:mod:`coaxflow.models.massflow`) in place of vΛ, and the delay d̄ = d/λ_U.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from coaxflow._schema import MOMENTUM, BladeKeys, ConfigError, Count, Flow, ModelTable, Real, check_flow
from coaxflow.basis import InflowBasis
from coaxflow.coupling import (TWIST_REFERENCE, BladeGeometry, coaxial_velocity_maps, coupling, single_velocity_maps,
                               wake_velocity_maps)
from coaxflow.matrices import galerkin
from coaxflow.models.base import ModelBase, RotorBlades, Stations
from coaxflow.models.massflow import MassFlow, mass_flow_operator
from coaxflow.models.poc import Flapping
from coaxflow.system import DelaySystem, LinearForm, SignalSpace
from coaxflow.velocity import VelocityMaps

__all__ = ["Stations", "InfiniteBladeCoaxial", "InfiniteBladeModel"]


class InfiniteBladeModel(BladeKeys, ModelTable):
    """``kind = "infinite-blade"``: N axisymmetric inflow states per rotor, infinite blades (Ch. 4)."""

    kind: Literal["infinite-blade"]
    states: Count = Field(10, ge=1, le=20, description="Inflow states per rotor N (n = 1..N), in [1, 20] (cond(M) ≈ 3e11 at 20, docs/matrices.md).")
    sigma: Real = Field(0.1, gt=0, le=1, description="Solidity σ (thrust-weighted, one rotor), in (0, 1].")
    lift_slope: Real = Field(5.73, gt=0, le=10, description="Lift-curve slope a (per rad), in (0, 10].")
    freestream: Flow = Field(0.1, description='Flow parameter v (per ΩR), in (0, 10], delay d̄ = d/v; or "momentum": each rotor\'s Peters–He mass flow from its own mean induced flow (solved with the trim).')
    spacing: Real = Field(1.0, gt=0, le=100, description="Rotor spacing d, or the isolated rotor's depth for V_below (rotor radii), in (0, 100].")

    trim_modes: ClassVar[tuple[str, ...]] = ("load-sharing", "pitch", "torque-balance")

    @model_validator(mode="after")
    def _flow(self):
        check_flow(self.freestream)
        return self

    @property
    def delay(self) -> float | None:
        """d̄ = d / v (None for ``freestream = "momentum"``: d/λ_U, known once the operating point is solved)."""
        if self.freestream == MOMENTUM:
            return None
        return self.spacing / self.freestream


@dataclass(frozen=True)
class InfiniteBladeCoaxial(ModelBase):
    """Coaxial rotor, N axisymmetric inflow states per rotor, infinite blades (Chapter 4).

    Attributes
    ----------
    states : int
        Inflow states per rotor N (n = 1..N, m = 0).
    sigma : float
        Rotor solidity σ = Qc/(πR) (dimensionless), eq. 4.31.
    lift_slope : float
        Lift-curve slope a (per rad); 5.73 (§6.1) by default.
    freestream : float
        Nondimensional flow through the disks v (per ΩR); sets the delay d̄ = d/v.
    spacing : float
        Rotor spacing d (rotor radii).
    flapping : Flapping or None
        Lock number γ and p² of both rotors (eqs. 4.56-4.59).
    stations : Stations
        Where the velocity outputs are evaluated.
    """

    states: int = 10
    sigma: float = 0.1
    lift_slope: float = 5.73
    freestream: float | MassFlow = 0.1
    spacing: float = 1.0
    flapping: Flapping | None = None
    stations: Stations = field(default_factory=Stations)
    geometry: BladeGeometry = field(default_factory=BladeGeometry)
    rotors: int = 2

    kind: ClassVar[str] = "infinite-blade"
    config_table: ClassVar[type] = InfiniteBladeModel
    description: ClassVar[str] = "coaxial rotor, axisymmetric inflow states, infinite blades"

    def __post_init__(self):
        if int(self.states) != self.states or self.states < 1:
            raise ValueError(f"states must be a positive integer, got {self.states}")
        if self.rotors not in (1, 2):
            raise ValueError(f"rotors must be 1 or 2, got {self.rotors}")
        for name in ("sigma", "lift_slope", "spacing"):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"{name} must be positive and finite, got {getattr(self, name)}")
        _check_flow(self.freestream, self.rotors)

    @classmethod
    def from_config(cls, config, *, flow: MassFlow | None = None) -> "InfiniteBladeCoaxial":
        """The model of a validated configuration; with ``freestream = "momentum"`` give the solved
        ``flow`` (:func:`coaxflow.performance.operating_point` does)."""
        m = config.model
        return cls(states=m.states, sigma=m.sigma, lift_slope=m.lift_slope, freestream=_flow_of(m, flow),
                   spacing=m.spacing, flapping=Flapping.from_config(m), stations=Stations.from_config(config.output),
                   geometry=m.blade_geometry(), rotors=m.rotors)  # fmt: skip

    @property
    def roles(self) -> tuple[str, ...]:
        return ("U", "L")[: self.rotors]

    @property
    def inputs(self) -> tuple[str, ...]:
        return tuple(f"theta_{X}" for X in self.roles)

    @property
    def load_outputs(self) -> tuple[str, ...]:
        return tuple(f"C_T_{X}" for X in self.roles)

    @property
    def basis(self) -> InflowBasis:
        return InflowBasis(max_harmonic=0, states_per_harmonic=int(self.states))

    @property
    def state_labels(self) -> tuple[str, ...]:
        return self.basis.labels

    @property
    def delay(self) -> float:
        """d̄ = d / v (d/λ_U with the momentum flow): the time the upper rotor's wake takes to convect over the spacing."""
        if isinstance(self.freestream, MassFlow):
            return self.spacing / self.freestream.convection
        return self.spacing / self.freestream

    @property
    def first_pressure_state(self) -> int:
        return self.basis.index(0, 1, "c")

    def load_targets(self, trim) -> dict[str, tuple[int, float]]:
        """Equal thrust: τ₁⁰ = (√3/4) C_T on both rotors (eqs. D.24, D.35); an isolated rotor: its C_T."""
        i = self.first_pressure_state
        goal = math.sqrt(3.0) / 4.0 * trim.C_T
        return {f"tau_{X}": (i, goal) for X in self.roles}

    def output_dims(self) -> dict[str, tuple[str, ...]]:
        """Velocities over the stations (r, ψ); loads over the states; C_T scalars."""
        if self.rotors == 1:
            return {name: ("r", "psi") for name in ("V_UU", "V_U", "V_below")} | {"tau_U": ("state",)}
        return {name: ("r", "psi") for name in ("V_UU", "V_UL", "V_LU", "V_LL", "V_U", "V_L")} | {"tau_U": ("state",), "tau_L": ("state",)}

    def velocity_maps(self, r, psi_deg) -> VelocityMaps:
        """Disk velocities at (r̄, ψ in deg), eqs. 4.12-4.17 and 4.67-4.68 (see :func:`coaxflow.coupling.coaxial_velocity_maps`)."""
        if self.rotors == 1:
            return single_velocity_maps(self.basis, r, psi_deg)
        return coaxial_velocity_maps(self.basis, self.spacing, r, psi_deg)

    def rotor_blades(self) -> tuple[RotorBlades, ...]:
        """Both rotors' blade elements (infinitely many blades; the flapping states of each rotor)."""
        return tuple(RotorBlades(role=X, direction=1 if X == "U" else -1, blades=0, sigma=self.sigma,
                                 lift_slope=self.lift_slope, geometry=self.geometry, pitch_input=j,
                                 flap=(f"b_{X}", f"bdot_{X}") if self.flapping else None, harmonics=0,
                                 radial_degree=self.basis.n_max, spacing=self.spacing)
                     for j, X in enumerate(self.roles))  # fmt: skip

    def state_groups(self):
        N, R = int(self.states), self.rotors
        g = {f"alpha_{X}": list(range(j * N, (j + 1) * N)) for j, X in enumerate(self.roles)}
        if self.flapping:
            for j, X in enumerate(self.roles):
                g |= {f"b_{X}": [R * N + 2 * j], f"bdot_{X}": [R * N + 2 * j + 1]}
        return g

    def _parts(self):
        """(basis, N, Galerkin matrices, Λ = M⁻¹D, coupling, P, S, κ = σa/8) of the assembly."""
        basis = self.basis
        gal = galerkin(basis)
        Lam = gal.inflow_operator()  # Λ = M⁻¹D (axial flow, L̃ = M)
        cp = coupling(basis, self.spacing, geometry=self.geometry)
        P = np.diag(basis.pressure_mask.astype(float))
        S = np.diag(basis.adjoint_diagonal)
        return basis, basis.size, gal, Lam, cp, P, S, self.sigma * self.lift_slope / 8.0

    def system(self) -> DelaySystem:
        if self.rotors == 1:
            return self._single_system()
        basis, N, gal, Lam, cp, P, S, kappa = self._parts()
        v = self.freestream
        flap = self.flapping
        twist = self.geometry.twist != 0.0
        n = 2 * N + (4 if flap else 0)
        sp = SignalSpace(n=n, p=3 if twist else 2, nc=N)
        aU, aL = sp.x(slice(0, N)), sp.x(slice(N, 2 * N))
        aU_d = sp.xd(slice(0, N))
        c, T = sp.c(), sp.T()
        A = cp.A[:, None]
        zero = sp.zero(N)
        bdU = A @ sp.x(2 * N + 1) if flap else zero
        bdL = A @ sp.x(2 * N + 3) if flap else zero
        pitch_U, pitch_L = A @ sp.u(0), A @ sp.u(1)
        if twist:  # the fixed input 'twist' (u[2]): θ(r̄) = θ + t(r̄ − ¾)/(1 − r̄₀)
            tw = _twist_load(cp, self.geometry) @ sp.u(2)
            pitch_U, pitch_L = pitch_U + tw, pitch_L + tw
        tau_U = kappa * (P @ (pitch_U - cp.B @ aU - cp.C @ aL - bdU))  # Eq. (4.62), −[B]α_U (errata 4.48)
        tau_L = kappa * (P @ (pitch_L - cp.B @ aL - cp.B @ aU_d - cp.B @ c + cp.C @ T - bdL))  # Eq. (4.63)
        if isinstance(v, MassFlow):  # Λ_X = M⁻¹ D V_mf,X (Peters & He 1995; models/massflow.py)
            LamU, LamL = (mass_flow_operator(gal.M, gal.D, v.diagonal(basis, j)) for j in (0, 1))
            rows = [-(LamU @ aU) + Lam @ tau_U, -(LamL @ aL) + Lam @ tau_L]
            generator = LamU
        else:
            rows = [
                -v * (Lam @ aU) + Lam @ tau_U,  # Eq. (4.62): α* + vΛα = Λτ
                -v * (Lam @ aL) + Lam @ tau_L,  # Eq. (4.63), with M⁻¹D (errata 4.49)
            ]
            generator = v * Lam
        if flap:
            g2, p2 = flap.lock_number / 2.0, flap.p_squared
            Bt, Ct = cp.Bt[None, :], cp.Ct[None, :]
            S3 = cp.moments[2]  # ∫ s r̄³ dr̄: 1/4 for the default blade
            bU, dU, bL, dL = (sp.x(2 * N + k) for k in range(4))
            fU, fL = S3 * sp.u(0), S3 * sp.u(1)
            if twist:
                ftw = _twist_moment(cp, self.geometry) * sp.u(2)
                fU, fL = fU + ftw, fL + ftw
            rows += [
                dU,
                -p2 * bU + g2 * (fU - Bt @ aU - Ct @ aL - S3 * dU),  # Eq. (4.56)
                dL,
                -p2 * bL + g2 * (fL - Bt @ aL - Bt @ aU_d - Bt @ c + Ct @ T - S3 * dL),  # Eq. (4.57)
            ]
        r, psi_deg = self.stations.grid()
        maps = self.velocity_maps(r, psi_deg)
        outputs = maps.forms({"alpha_U": aU, "alpha_L": aL, "alpha_U_delayed": aU_d, "delta_U": c, "delta_U_terminal": T})
        i1 = self.first_pressure_state
        CT = 4.0 / math.sqrt(3.0)  # τ₁⁰ = (√3/4) C_T (D.24)
        outputs |= {"tau_U": tau_U, "tau_L": tau_L,
                    "C_T_U": CT * (np.eye(N)[i1 : i1 + 1] @ tau_U), "C_T_L": CT * (np.eye(N)[i1 : i1 + 1] @ tau_L)}  # fmt: skip
        pts = tuple(f"r={ri:g},psi={np.rad2deg(pi):g}" for ri, pi in zip(*self.stations.points()))
        coords = {name: pts for name in maps.names}
        coords |= {"tau_U": basis.labels, "tau_L": basis.labels, "C_T_U": ("C_T_U",), "C_T_L": ("C_T_L",)}
        labels = [f"alpha_U[{s}]" for s in basis.labels] + [f"alpha_L[{s}]" for s in basis.labels]
        if flap:
            labels += ["b_U", "bdot_U", "b_L", "bdot_L"]
        return DelaySystem.from_forms(
            derivatives=LinearForm.stack(rows),
            load=tau_U,
            generator=generator,  # Eq. (4.64): −δ* + vΛδ = ΛSτ_U
            forcing=Lam @ S,
            delay=self.delay,
            state_labels=labels,
            input_labels=self.inputs + (("twist",) if twist else ()),
            costate_labels=tuple(f"delta_U[{s}]" for s in basis.labels),
            outputs=outputs,
            output_coords=coords,
            fixed_inputs={"twist": self.geometry.twist} if twist else None,
        )

    def _single_system(self) -> DelaySystem:
        """One rotor (eqs. 4.46, 4.48, 4.50, 4.56 without the lower rotor), its co-states, and
        V_below at depth d = ``spacing`` by the adjoint theorem."""
        basis, N, gal, Lam, cp, P, S, kappa = self._parts()
        v = self.freestream
        flap = self.flapping
        twist = self.geometry.twist != 0.0
        sp = SignalSpace(n=N + (2 if flap else 0), p=2 if twist else 1, nc=N)
        aU, aU_d, c, T = sp.x(slice(0, N)), sp.xd(slice(0, N)), sp.c(), sp.T()
        A = cp.A[:, None]
        pitch = A @ sp.u(0) + (_twist_load(cp, self.geometry) @ sp.u(1) if twist else sp.zero(N))
        bd = A @ sp.x(N + 1) if flap else sp.zero(N)
        tau_U = kappa * (P @ (pitch - cp.B @ aU - bd))  # Eq. (4.46) without the lower rotor
        LamU = mass_flow_operator(gal.M, gal.D, v.diagonal(basis, 0)) if isinstance(v, MassFlow) else v * Lam
        rows = [-(LamU @ aU) + Lam @ tau_U]  # Eq. (4.48)
        if flap:
            g2, p2, S3 = flap.lock_number / 2.0, flap.p_squared, cp.moments[2]
            f = S3 * sp.u(0) + (_twist_moment(cp, self.geometry) * sp.u(1) if twist else sp.zero(1))
            b, d = sp.x(N), sp.x(N + 1)
            rows += [d, -p2 * b + g2 * (f - cp.Bt[None, :] @ aU - S3 * d)]  # Eq. (4.56)
        r, psi_deg = self.stations.grid()
        sel = {"alpha_U": aU, "alpha_U_delayed": aU_d, "delta_U": c, "delta_U_terminal": T}
        maps = self.velocity_maps(r, psi_deg)
        outputs = maps.forms(sel) | wake_velocity_maps(basis, self.spacing, r, psi_deg).forms(sel)
        i1 = self.first_pressure_state
        outputs |= {"tau_U": tau_U, "C_T_U": 4.0 / math.sqrt(3.0) * (np.eye(N)[i1 : i1 + 1] @ tau_U)}  # D.24
        pts = tuple(f"r={ri:g},psi={np.rad2deg(pi):g}" for ri, pi in zip(*self.stations.points()))
        coords = {name: pts for name in ("V_UU", "V_U", "V_below")} | {"tau_U": basis.labels, "C_T_U": ("C_T_U",)}
        labels = [f"alpha_U[{s}]" for s in basis.labels] + (["b_U", "bdot_U"] if flap else [])
        return DelaySystem.from_forms(
            derivatives=LinearForm.stack(rows), load=tau_U, generator=LamU, forcing=Lam @ S, delay=self.delay,
            state_labels=labels, input_labels=self.inputs + (("twist",) if twist else ()),
            costate_labels=tuple(f"delta_U[{s}]" for s in basis.labels), outputs=outputs, output_coords=coords,
            fixed_inputs={"twist": self.geometry.twist} if twist else None,
        )


def _twist_load(cp, geometry: BladeGeometry) -> np.ndarray:
    """The load of a unit twist: (A4 − ¾A)/(1 − r̄₀) (θ(r̄) − θ = t(r̄ − ¾)/(1 − r̄₀) in eq. 4.43), a column."""
    return ((cp.A4 - TWIST_REFERENCE * cp.A) / (1.0 - geometry.root_cutout))[:, None]


def _twist_moment(cp, geometry: BladeGeometry) -> float:
    """The flapping moment of a unit twist: (S₄ − ¾S₃)/(1 − r̄₀) (eq. 4.51 with θ(r̄))."""
    return (cp.moments[3] - TWIST_REFERENCE * cp.moments[2]) / (1.0 - geometry.root_cutout)


def _check_flow(flow, rotors: int) -> None:
    if isinstance(flow, MassFlow):
        if flow.rotors != rotors:
            raise ValueError(f"freestream: a mass flow for {flow.rotors} rotor(s) given to a model of {rotors}")
    elif not (flow > 0 and math.isfinite(flow)):
        raise ValueError(f"freestream must be positive and finite, got {flow}")


def _flow_of(m, flow: MassFlow | None):
    """The model's flow parameter from its table: the number, or the solved momentum flow."""
    if m.freestream == MOMENTUM:
        if flow is None:
            raise ConfigError(
                'model.freestream: "momentum" is solved together with the trim; build the model with '
                "coaxflow.performance.operating_point(config) (coaxflow trim, run and performance do)"
            )
        return flow
    if flow is not None:
        raise ValueError("flow: a momentum flow was given but model.freestream is a number")
    return m.freestream
