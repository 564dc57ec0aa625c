"""The momentum-consistent flow parameter: each rotor's Peters–He mass-flow matrix (axial flow).

With ``[model] freestream = "momentum"`` the flow parameter is not one number v for both rotors but
each rotor's own mass-flow matrix (Peters & He, "Finite state induced flow models Part II:
three-dimensional rotor disk", J. Aircraft 32(2), 1995, 323–333):

    V_mf = diag(V_T on the (m, n) = (0, 1) state, V on every other state),
    V_T = √(μ² + λ²),   V = (μ² + λ(λ + λ_m)) / V_T,

with λ = η + (the revolution- and disk-mean induced flow through the rotor's disk) the total
normal flow and λ_m the rotor's own mean induced flow (that of its own inflow states).  V_T is
the mass flow of the momentum balance of the (0, 1) state; V is the linearised mass flow
d(2V_T λ_m)/dλ_m /2 that the higher states see.  For the lower rotor of a coaxial pair λ
includes the upper rotor's flow arriving at it (the mean of V_LU over the lower disk), for the
upper rotor the lower rotor's flow at the upper disk (V_UL); λ_m is the rotor's own part (V_LL,
V_UU), whose momentum balance then reads C_T = 2 V_T λ_m.  (Peters & He write λ = λ_f + λ_m for
an isolated rotor; for a coaxial one the linearisation is about the rotor's own λ_m while λ is
all the flow through its disk, which is what this module takes.)

The inflow equation of rotor X becomes (eq. 2.42, 5.1 with the mass-flow matrix)

    M α* + D V_mf L̃⁻¹ M α = D τ,   i.e. α* + Λ_X α = M⁻¹D τ,   Λ_X = M⁻¹ D V_mf   (axial, L̃ = M),

and the upper rotor's co-states −δ* + Λ_U δ = M⁻¹D S τ_U.  The delay is the convection time of
the upper rotor's wake over the spacing at its normal flow, d̄ = d/λ_U.  In a steady state
α = V_mf⁻¹ τ, so with the (0, 1) state alone the mean induced flow is λ_m = C_T/(2V_T) and in
hover λ_m = √(C_T/2).  The values (λ, λ_m of each rotor) are a fixed point of the steady state,
solved by :func:`coaxflow.performance.operating_point`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coaxflow._schema import ConfigError
from coaxflow.basis import InflowBasis

__all__ = ["MassFlow", "mass_flow_operator", "MassFlowError"]


class MassFlowError(ConfigError):
    """A mass-flow parameter is not positive (the flow through a disk reverses: vortex-ring or
    turbulent-wake state, where momentum theory does not hold)."""


@dataclass(frozen=True)
class MassFlow:
    """The mass-flow parameters of each rotor (upstream first), per ΩR.

    Attributes
    ----------
    flow : tuple of float
        λ_X = η + mean induced flow through disk X (all rotors' contributions), per ΩR.
    own : tuple of float
        λ_m,X: the mean induced flow of rotor X's own inflow states, per ΩR.
    advance_ratio : float
        μ (per ΩR).
    """

    flow: tuple[float, ...]
    own: tuple[float, ...]
    advance_ratio: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "flow", tuple(float(v) for v in self.flow))
        object.__setattr__(self, "own", tuple(float(v) for v in self.own))
        if len(self.flow) != len(self.own) or not self.flow:
            raise ValueError("MassFlow: give flow and own for every rotor")
        vals = self.flow + self.own + (self.advance_ratio,)
        if not all(math.isfinite(v) for v in vals):
            raise MassFlowError(f"model.freestream: non-finite momentum flow {self.flow}, {self.own}")
        for i in range(len(self.flow)):
            if not (self.V_T(i) > 0.0 and self.V(i) > 0.0):
                raise MassFlowError(
                    f"model.freestream: the momentum mass flow of rotor {i + 1} is not positive "
                    f"(λ = {self.flow[i]:.4g}, λ_m = {self.own[i]:.4g}: V_T = {self.V_T(i):.4g}, V = {self.V(i):.4g}); "
                    "the flow through the disk reverses (vortex-ring or turbulent-wake state), where momentum theory fails"
                )

    @property
    def rotors(self) -> int:
        return len(self.flow)

    def V_T(self, i: int) -> float:
        """V_T = √(μ² + λ²) of rotor i."""
        return math.hypot(self.advance_ratio, self.flow[i])

    def V(self, i: int) -> float:
        """V = (μ² + λ(λ + λ_m))/V_T of rotor i."""
        lam = self.flow[i]
        return (self.advance_ratio**2 + lam * (lam + self.own[i])) / self.V_T(i)

    def diagonal(self, basis: InflowBasis, i: int) -> np.ndarray:
        """diag(V_mf) of rotor i over ``basis``' states: V_T on (0, 1) cosine, V elsewhere."""
        out = np.full(basis.size, self.V(i))
        out[basis.index(0, 1, "c")] = self.V_T(i)
        return out

    def report(self, roles) -> dict[str, float]:
        """``lambda_X``, ``lambda_m_X``, ``V_T_X``, ``V_mf_X`` of each rotor (role letters ``roles``), per ΩR."""
        out = {}
        for i, X in enumerate(roles):
            out |= {f"lambda_{X}": self.flow[i], f"lambda_m_{X}": self.own[i], f"V_T_{X}": self.V_T(i), f"V_mf_{X}": self.V(i)}
        return out

    @property
    def convection(self) -> float:
        """λ_U: the normal flow that carries the upper rotor's wake (the delay is d̄ = d/λ_U)."""
        return self.flow[0]


def mass_flow_operator(M: np.ndarray, D: np.ndarray, diagonal: np.ndarray) -> np.ndarray:
    """Λ = M⁻¹ D V_mf in axial flow (L̃ = M; Peters & He 1995 with eq. 2.42), ``diagonal`` = diag(V_mf)."""
    return np.linalg.solve(M, D * np.asarray(diagonal, dtype=float)[None, :])
