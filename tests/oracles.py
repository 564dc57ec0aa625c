"""Hand-derived references for model assembly (issue 15): one inflow state, closed forms.

Nothing here calls the code under test.  The single pressure state (m, n) = (0, 1) has
P̄₁⁰(ν) = √3 ν, and the off-disk factor is elementary: Q₁(iη) = η arccot η − 1 on the branch
used for the exterior of the disk, so Q̄₁⁰(iη) = Q₁(iη)/Q₁(i0) = 1 − η arccot η.  The ellipsoidal
(oblate spheroidal) coordinates of a point at radius r̄ and axial distance z from a disk follow
from r̄² = (1 − ν²)(1 + η²), z = νη.  With these, the integrals of eqs. 4.43-4.45, 4.60-4.61,
5.33-5.35 for one state are

    A = ∫√(1−ν²) √3ν dν = 1/√3,   A₂ = ∫√3ν dν = √3/2,   A₃ = ∫√3ν/√(1−ν²) dν = √3,
    B = ∫3ν² dν = 1,              B̃ = ∫ν√(1−ν²) √3ν dν = √3π/16,

and C(d), C̃(d) are one-dimensional integrals of the elementary off-disk shape (done here by
adaptive quadrature, errata 4.61: the moment arm ν√(1−ν²) of the receiving disk).  The
inflow eigenvalue of the state is λ = D₁₁/M₁₁ = (π/2)/(3/4) = 2π/3 (C.5 with K₁⁰ = 2/π, C.12
with H₁⁰ = 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad

__all__ = [
    "LAM1", "A1", "A2_1", "A3_1", "B1", "BT1", "pbar1", "qbar1", "spheroidal", "off_shape1", "C1", "CT1",
    "LAM21", "A21", "B21", "BT21", "pbar21", "qbar21", "off_shape21", "C21", "CT21",
    "OneState", "poc_matrices", "poc_trim",
]

LAM1 = 2.0 * math.pi / 3.0
A1 = 1.0 / math.sqrt(3.0)
A2_1 = math.sqrt(3.0) / 2.0
A3_1 = math.sqrt(3.0)
B1 = 1.0
BT1 = math.sqrt(3.0) * math.pi / 16.0


def pbar1(nu: float) -> float:
    return math.sqrt(3.0) * nu


def qbar1(eta: float) -> float:
    """Q̄₁⁰(iη) = 1 − η arccot η."""
    return 1.0 - eta * (0.5 * math.pi - math.atan(eta))


def spheroidal(r: float, z: float) -> tuple[float, float]:
    """(ν, η) of the point at radius r̄ and distance z ≥ 0 from a unit disk (η ≥ 0)."""
    a = r * r + z * z - 1.0
    eta2 = 0.5 * (a + math.sqrt(a * a + 4.0 * z * z))
    eta = math.sqrt(max(eta2, 0.0))
    nu = z / eta if eta > 0.0 else math.sqrt(max(0.0, 1.0 - r * r))
    return nu, eta


def off_shape1(r: float, d: float) -> float:
    """Velocity shape of the state at radius r̄ a distance d from its disk: P̄₁(ν_off) Q̄₁(iη_off)."""
    nu, eta = spheroidal(r, d)
    return pbar1(nu) * qbar1(eta)


# ---- the first harmonic's pressure state (m, n) = (1, 2) -----------------------------------------
# P₂¹(ν) = 3ν√(1−ν²), normalized by √((n+m)!/((2n+1)(n−m)!)) = √(6/5): P̄₂¹ = √(15/2) ν√(1−ν²).
# Q₂¹(z) ∝ √(z²−1) dQ₂/dz with Q₂ = P₂Q₀ − 3z/2, Q₀(iη) = −i arccot η; normalized to 1 on the disk:
# Q̄₂¹(iη) = √(1+η²)[3/4 + (3η²+1)/(4(1+η²)) − (3/2)η arccot η].
# Integrals: A = √(15/2)∫ν(1−ν²)dν = √(15/2)/4, B = (15/2)∫ν²(1−ν²)dν = 1, B̃ = √(15/2)·2/15;
# λ = D/M = (1/K₂¹)/Γ₂₂¹¹ = (3π/4)/(5/8) = 6π/5 (K₂¹ = (2/π)H₂¹, H₂¹ = 2/3; C.12).
LAM21 = 6.0 * math.pi / 5.0
A21 = math.sqrt(7.5) / 4.0
B21 = 1.0
BT21 = 2.0 * math.sqrt(7.5) / 15.0


def pbar21(nu: float) -> float:
    return math.sqrt(7.5) * nu * math.sqrt(max(0.0, 1.0 - nu * nu))


def qbar21(eta: float) -> float:
    ac = 0.5 * math.pi - math.atan(eta)
    return math.sqrt(1.0 + eta * eta) * (0.75 + (3.0 * eta * eta + 1.0) / (4.0 * (1.0 + eta * eta)) - 1.5 * eta * ac)


def off_shape21(r: float, d: float) -> float:
    nu, eta = spheroidal(r, d)
    return pbar21(nu) * qbar21(eta)


def _disk_integral(f) -> float:
    # ν_on = sin θ, r̄ = cos θ: smooth integrands, dν = cos θ dθ
    val, _ = quad(lambda th: f(math.sin(th), math.cos(th)) * math.cos(th), 0.0, 0.5 * math.pi, epsabs=1e-14, epsrel=1e-13, limit=400)
    return val


def C1(d: float) -> float:
    """Eq. 4.45 for one state: ∫ P̄₁(ν_on) P̄₁(ν_off) Q̄₁(iη_off) dν_on."""
    return _disk_integral(lambda nu, r: pbar1(nu) * off_shape1(r, d))


def CT1(d: float) -> float:
    """Eq. 4.61 for one state with the receiving disk's moment arm: ∫ ν_on √(1−ν_on²) P̄₁Q̄₁(off) dν_on."""
    return _disk_integral(lambda nu, r: nu * r * off_shape1(r, d))


@dataclass(frozen=True)
class OneState:
    """The one-state infinite-blade (and finite-blade, M = 0) rotor pair in closed form.

    Steady state (every derivative zero, delayed signals equal to current ones) of
    α* + vλα = λτ gives α = τ/v; the co-state −δ* + vλδ = λτ_U gives δ = τ_U/v, and with the
    steady terminal value the window returns c = δ_T = τ_U/v (with δ_T = 0 instead:
    c = (1 − e^{−vλd̄})τ_U/v = (1 − e^{−λd})τ_U/v, since d̄ = d/v).  Eqs. 4.46-4.47 with the
    climb term of 5.31 (−η A₂; its μ-terms average out over Q ≥ 3 blades except μ²/2·A₃θ):

        τ_U = κ[A_θ θ_U − A₂η − B α_U − C α_L]
        τ_L = κ[A_θ θ_L − A₂η − B α_L − B α_U − B c + C δ_T]

    with A_θ = A + μ²A₃/2.  Load sharing τ_U = τ_L = τ* = (√3/4)C_T (D.24) then gives
    θ_U, θ_L in closed form, and 4.56-4.57 (with −η/3 of 5.47) the steady flapping.
    """

    sigma: float
    lift_slope: float
    freestream: float
    spacing: float
    C_T: float
    climb: float = 0.0
    advance_ratio: float = 0.0

    @property
    def kappa(self) -> float:
        return self.sigma * self.lift_slope / 8.0

    @property
    def tau(self) -> float:
        return math.sqrt(3.0) / 4.0 * self.C_T

    @property
    def A_theta(self) -> float:
        return A1 + 0.5 * self.advance_ratio**2 * A3_1

    def pitch(self, terminal: str = "steady") -> tuple[float, float]:
        k, t, v, C = self.kappa, self.tau, self.freestream, C1(self.spacing)
        eta = self.climb
        a = t / v  # α_U = α_L = τ*/v
        if terminal == "steady":
            c, dT = a, a
        else:
            c, dT = (1.0 - math.exp(-LAM1 * self.spacing)) * a, 0.0
        th_U = (t / k + A2_1 * eta + B1 * a + C * a) / self.A_theta
        th_L = (t / k + A2_1 * eta + B1 * a + B1 * a + B1 * c - C * dT) / self.A_theta
        return th_U, th_L

    def steady_flapping(self, lock_number: float, p_squared: float, terminal: str = "steady") -> tuple[float, float]:
        """b = (γ/2p²)(θ/4 − η/3 − B̃ᵀα_own − C̃ᵀα_off) in steady state (4.56-4.57, 5.47)."""
        th_U, th_L = self.pitch(terminal)
        a = self.tau / self.freestream
        c, dT = (a, a) if terminal == "steady" else ((1.0 - math.exp(-LAM1 * self.spacing)) * a, 0.0)
        Ct = CT1(self.spacing)
        g = lock_number / (2.0 * p_squared)
        b_U = g * (th_U / 4.0 - self.climb / 3.0 - BT1 * a - Ct * a)
        b_L = g * (th_L / 4.0 - self.climb / 3.0 - BT1 * a - BT1 * a - BT1 * c + Ct * dT)
        return b_U, b_L


def poc_matrices(*, k, h, d, lam, flapping=None):
    """The proof-of-concept coaxial system written out from eqs. 3.17-3.32 (errata applied).

    States (α_U, α_L[, b_U, ḃ_U, b_L, ḃ_L]), inputs (θ_U, θ_L), one co-state; q = h e^{−λd}:
        F_U = θ_U − kα_U − qα_L − ḃ_U,  F_L = θ_L − kα_L − h[α_U(t−d) + c − e^{−λd}δ_T] − ḃ_L,
        α* = λ(F − α),  b** = (γ/8)F − p²b,  −δ* + λδ = λF_U.
    Returns a dict of the blocks of ẋ = A x + A_d x(t−d) + E c + E_T δ_T + B u and the window.
    """
    e = math.exp(-lam * d)
    q = h * e
    n = 6 if flapping else 2
    A, Ad, E, ET, B = (np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, 1)), np.zeros((n, 1)), np.zeros((n, 2)))
    FU = {"x": np.zeros(n), "u": np.array([1.0, 0.0])}  # F_U = FU.x · x + FU.u · u
    FU["x"][0], FU["x"][1] = -k, -q
    FL = {"x": np.zeros(n), "xd": np.zeros(n), "c": -h, "T": h * e, "u": np.array([0.0, 1.0])}
    FL["x"][1], FL["xd"][0] = -k, -h
    if flapping:
        FU["x"][3] = -1.0
        FL["x"][5] = -1.0
    # α rows: λ(F − α)
    A[0] = lam * FU["x"]
    A[0, 0] -= lam
    B[0] = lam * FU["u"]
    A[1] = lam * FL["x"]
    A[1, 1] -= lam
    Ad[1] = lam * FL["xd"]
    E[1, 0], ET[1, 0] = lam * FL["c"], lam * FL["T"]
    B[1] = lam * FL["u"]
    if flapping:
        g8, p2 = flapping.lock_number / 8.0, flapping.p_squared
        A[2, 3] = 1.0
        A[3] = g8 * FU["x"]
        A[3, 2] -= p2
        B[3] = g8 * FU["u"]
        A[4, 5] = 1.0
        A[5] = g8 * FL["x"]
        A[5, 4] -= p2
        Ad[5] = g8 * FL["xd"]
        E[5, 0], ET[5, 0] = g8 * FL["c"], g8 * FL["T"]
        B[5] = g8 * FL["u"]
    return {
        "A": A, "A_delay": Ad, "E_costate": E, "E_terminal": ET, "B": B,
        "generator": np.array([[lam]]), "forcing": np.array([[lam]]),
        "state_map": FU["x"][None, :], "input_map": FU["u"][None, :], "delay": d,
    }  # fmt: skip


def poc_trim(*, k, h, d, lam, total=1.0):
    """Load sharing F_U = F_L = F/2 in closed form (App. D.13-D.17 for general h, corrected sign).

    In steady state α = F (α* = 0 in α* = λ(F − α)), the co-state δ = F_U (steady terminal value),
    and the window returns c = δ_T, so with F_U = F_L = F/2 = α_U = α_L = δ:
    θ_U = F/2 (1 + k + q) (3.19) and θ_L = F/2 (1 + k + h + h − q) (3.26).
    """
    q = h * math.exp(-lam * d)
    half = 0.5 * total
    return half * (1.0 + k + q), half * (1.0 + k + 2.0 * h - q)


def C21(d: float) -> float:
    """Eq. 5.38 for the (1, 2) shape with itself: ∫ P̄₂¹(ν_on) P̄₂¹(ν_off) Q̄₂¹(iη_off) dν_on."""
    return _disk_integral(lambda nu, r: pbar21(nu) * off_shape21(r, d))


def CT21(d: float) -> float:
    """Eq. 5.43 for the (1, 2) shape, receiving disk's moment arm."""
    return _disk_integral(lambda nu, r: nu * r * off_shape21(r, d))
