"""Pitch, on-disk, off-disk and flapping coupling integrals (Eqs. 4.43–4.45, 4.60–4.61, 5.33–5.44).

Conventions the model layer relies on
-------------------------------------
* On a disk, r̄² = 1 − ν² (Eq. 4.34), ν = ν_on ∈ [0, 1] (upper face), dr̄ r̄ = −ν dν.
* Velocity of rotor X's inflow states α at a point (r̄, ψ) of **its own** disk
  (Eqs. 4.12, 5.27): V = Σ αₙᵐ P̄ₙᵐ(ν_on) cos(mψ) (+ Σ βₙᵐ P̄ₙᵐ(ν_on) sin(mψ)).
* At the point of the **other** disk at radius r̄, i.e. the point a distance d ABOVE
  rotor X's disk (the upper disk seeing the lower rotor, Eq. 4.14, or the adjoint point
  of the lower disk, Eq. 4.16): V = Σ αₙᵐ P̄ₙᵐ(ν_off) Q̄ₙᵐ(iη_off) cos(mψ), with
  (ν_off, η_off) = :func:`coaxflow.geometry.off_disk_coordinates` (r̄, d).
* Loads: τ = (σa/8)(A θ − B α − C α_other − …) (Eqs. 4.46–4.47).  Every matrix here is
  indexed **[receiving shape i, state shape k]**: row i is the load/test function
  P̄ᵢ(ν_on) of the receiving disk, column k the state whose velocity is projected, so
  ``tau = B @ alpha`` and ``tau = C @ alpha_other`` (vectors ``A``, ``Bt``, … are indexed by
  shape).  Shapes are :attr:`coaxflow.basis.InflowBasis.shapes`, the distinct (m, n)
  pairs; for an axisymmetric basis (M = 0) shapes and states coincide.  For a basis with
  harmonics, the azimuthal factors cos(mψ_q), sin(mψ_q) of Eq. 5.31 are applied by the
  model; ``basis.shape_index`` maps states to shapes.

Integrals as implemented (all over the receiving disk, ν = ν_on ∈ [0, 1]):

=========  =================================================================  ==========
name       integrand (× dν)                                                    equation
=========  =================================================================  ==========
A[i]       √(1−ν²) P̄ᵢ(ν)                                                       4.43, 5.33
A2[i]      P̄ᵢ(ν)                                                               5.34
A3[i]      P̄ᵢ(ν)/√(1−ν²)                                                       5.35
B[i,k]     P̄ᵢ(ν) P̄ₖ(ν)                                                        4.44, 5.36
B2[i,k]    P̄ᵢ(ν) P̄ₖ(ν)/√(1−ν²)       (printed P̄(ν_on²): erratum)              5.37
C[i,k]     P̄ᵢ(ν) P̄ₖ(ν_off) Q̄ₖ(iη_off)                                         4.45, 5.38
C2[i,k]    P̄ᵢ(ν) P̄ₖ(ν_off) Q̄ₖ(iη_off)/√(1−ν²)  (printed 1/√(1−ν_off²))          5.39
Bt[k]      ν √(1−ν²) P̄ₖ(ν)                                                     4.60, 5.41
Bt2[k]     ν P̄ₖ(ν)                                                             5.42
Ct[k]      ν √(1−ν²) P̄ₖ(ν_off) Q̄ₖ(iη_off)   (printed ν_off√(1−ν_off²))          4.61, 5.43
Ct2[k]     ν P̄ₖ(ν_off) Q̄ₖ(iη_off)                                              5.44
=========  =================================================================  ==========

With a blade geometry (:class:`BladeGeometry`: chord shape s(r̄) = σ(r̄)/σ, root cutout r̄₀,
tip loss B) every integrand above is multiplied by the receiving blade's chord s(r̄) and taken
over the lifting part of the blade only, r̄ ∈ [r̄₀, B], i.e. ν ∈ [√(1−B²), √(1−r̄₀²)]: the lift
per span of eqs. 4.23, 5.12 is ½ρac(r̄)[…] with c(r̄) = πRσ s(r̄)/Q, and no lift outside [r̄₀, B]
(the generalisation of 4.43–4.45, 4.60–4.61, 5.33–5.44).  A linear twist adds one vector,

=========  =================================================================  ==========
A4[i]      s √(1−ν²)² P̄ᵢ(ν) = s r̄² P̄ᵢ(ν)   (the θ r̄³ term of the twist)          4.43 with θ(r̄)
=========  =================================================================  ==========

so that the pitch θ(r̄) = θ + t (r̄ − ¾)/(1 − r̄₀) (θ the pitch at r̄ = 0.75, t = tip minus root)
enters τ through A θ + t/(1 − r̄₀) (A4 − ¾A) (μ = 0; with μ, 2μ sψ (A − ¾A2) and μ² s²ψ (A2 − ¾A3)
follow the same way), and the flapping moments 1/4, 1/3, 1/2 of eqs. 4.56, 5.47 become
Sₖ = ∫_{r̄₀}^{B} s(r̄) r̄ᵏ dr̄ (:attr:`CouplingMatrices.moments`).  The default geometry (s ≡ 1,
r̄₀ = 0, B = 1) takes the unweighted code path, so its matrices are bit for bit those above.

Why the weights belong to the receiving disk: the load integral ∫₀¹ L φᵢ dr̄ with
φᵢ = P̄ᵢ(ν)/ν (Eq. 4.36) and r̄ dr̄ = −ν dν gives the weights r̄ → √(1−ν²) (pitch),
1 (inflow), 1/r̄ (the μ sin ψ terms); the flapping moment ∫ L r̄ dr̄ gives r̄²dr̄ =
ν√(1−ν²)dν (Eq. 4.51).  All of r̄, ν here are those of the receiving disk, so C2, C̃
take 1/√(1−ν_on²) and ν_on√(1−ν_on²) (ERRATA 4.61/5.43; 5.39 is the same slip).

Quadrature: ν = sin θ, θ ∈ [0, π/2], which turns every integrand (including the
1/√(1−ν²) weights and the (1−ν²)^(m/2) factors of P̄) into a smooth function of θ; then
composite Gauss–Legendre on panels graded geometrically toward θ = 0 (the disk rim, where
the off-disk field of a close disk varies on the scale √d).  A blade geometry restricts the
rule to θ ∈ [arccos B, arccos r̄₀] (the panels are clipped there; the limits become panel edges,
so the jump of the lift at r̄ = B and r̄₀ sits on an edge).  Converged to ≤ 1e-12 with the
default order (tests/test_coupling.py compares orders and scipy.quad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from coaxflow.basis import InflowBasis
from coaxflow.geometry import nu_on_disk, off_disk_coordinates
from coaxflow.special import pbar_table, qbar_table
from coaxflow.velocity import VelocityMaps


__all__ = [
    "BladeGeometry",
    "OnDiskIntegrals",
    "CouplingMatrices",
    "on_disk_integrals",
    "coupling",
    "on_disk_shapes",
    "off_disk_shapes",
    "shape_values_on",
    "theta_rule",
    "coaxial_velocity_maps",
    "single_velocity_maps",
    "blade_rule",
    "TWIST_REFERENCE",
]

DEFAULT_ORDER = 24  # Gauss–Legendre points per panel


#: The radius r̄ at which the collective θ is the blade pitch (θ(r̄) = θ + twist·(r̄ − ¾)/(1 − r̄₀)).
TWIST_REFERENCE = 0.75


@dataclass(frozen=True)
class BladeGeometry:
    """Planform, twist, root cutout, tip loss and section drag of the blades of one rotor.

    Attributes
    ----------
    taper : float
        Root/tip chord ratio c(r̄₀)/c(1) of a linear taper (1: constant chord).  The chord
        shape s(r̄) = σ(r̄)/σ is normalised so that σ stays the thrust-weighted solidity
        σ = 3∫_{r̄₀}^1 σ(r̄) r̄² dr̄.
    twist : float
        Linear twist, tip minus root (rad): θ(r̄) = θ + twist·(r̄ − 0.75)/(1 − r̄₀), the collective
        θ being the pitch at r̄ = 0.75 (:data:`TWIST_REFERENCE`).
    root_cutout : float
        r̄₀: the blade (lift and drag) starts there.
    tip_loss : float
        B: lift only for r̄ < B; the outer 1 − B of the radius has drag but no lift.
    drag : (d0, d1, d2)
        Section drag c_d = d0 + d1 α + d2 α², α the section angle of attack (rad), over r̄₀…1.
    """

    taper: float = 1.0
    twist: float = 0.0
    root_cutout: float = 0.0
    tip_loss: float = 1.0
    drag: tuple[float, float, float] = (0.01, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "drag", tuple(float(d) for d in self.drag))
        if len(self.drag) != 3:
            raise ValueError(f"drag: give three numbers [d0, d1, d2], got {len(self.drag)}")
        vals = (self.taper, self.twist, self.root_cutout, self.tip_loss) + self.drag
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("blade geometry: every value must be finite")
        if not self.taper > 0:
            raise ValueError(f"taper: the root/tip chord ratio must be > 0, got {self.taper}")
        if not (0.0 <= self.root_cutout < self.tip_loss <= 1.0):
            raise ValueError(f"root_cutout, tip_loss: need 0 <= root_cutout < tip_loss <= 1, got {self.root_cutout}, {self.tip_loss}")

    @property
    def neutral_loads(self) -> bool:
        """True for the Chapter 4–5 blade (constant chord, no cutout, no tip loss): the lift integrals
        take the unweighted code path.  Twist and drag do not enter the coupling matrices."""
        return self.taper == 1.0 and self.root_cutout == 0.0 and self.tip_loss == 1.0

    @property
    def lift_key(self) -> tuple[float, float, float]:
        """What the lift-weighted integrals depend on (their cache key)."""
        return (float(self.taper), float(self.root_cutout), float(self.tip_loss))

    def _linear(self, r):
        """The unnormalised chord, 1 at the tip and ``taper`` at the root r̄₀."""
        r0 = self.root_cutout
        return 1.0 + (self.taper - 1.0) * (1.0 - np.asarray(r, dtype=float)) / (1.0 - r0)

    @property
    def chord_scale(self) -> float:
        """1 / (3∫_{r̄₀}^1 g r̄² dr̄) for the linear chord g: s = g · chord_scale."""
        r0 = self.root_cutout
        # g = a + b r̄ with g(1) = 1, g(r̄₀) = taper
        b = (1.0 - self.taper) / (1.0 - r0)
        a = 1.0 - b
        return 1.0 / (a * (1.0 - r0**3) + 0.75 * b * (1.0 - r0**4))

    def chord(self, r) -> np.ndarray:
        """s(r̄) = σ(r̄)/σ at radii ``r`` (σ the thrust-weighted solidity); zero outside [r̄₀, 1]."""
        r = np.asarray(r, dtype=float)
        s = self._linear(r) * self.chord_scale
        return np.where((r >= self.root_cutout) & (r <= 1.0), s, 0.0)

    def pitch_offset(self, r) -> np.ndarray:
        """θ(r̄) − θ: the twist about the reference radius 0.75 (rad)."""
        return self.twist * (np.asarray(r, dtype=float) - TWIST_REFERENCE) / (1.0 - self.root_cutout)

    def section_drag(self, alpha) -> np.ndarray:
        """c_d(α) = d0 + d1 α + d2 α²."""
        d0, d1, d2 = self.drag
        alpha = np.asarray(alpha, dtype=float)
        return d0 + alpha * (d1 + alpha * d2)

    def moment(self, k: int, lower: float | None = None, upper: float | None = None) -> float:
        """∫ s(r̄) r̄ᵏ dr̄ over [lower, upper] (default: the lifting part [r̄₀, B]); exact (Gauss–Legendre)."""
        a = self.root_cutout if lower is None else lower
        b = self.tip_loss if upper is None else upper
        x, w = np.polynomial.legendre.leggauss(k // 2 + 2)
        r = 0.5 * (b - a) * (x + 1.0) + a
        return float(0.5 * (b - a) * np.sum(w * self._linear(r) * self.chord_scale * r**k))

    @property
    def theta_limits(self) -> tuple[float, float]:
        """The lifting part of the blade in θ (ν = sin θ, r̄ = cos θ): [arccos B, arccos r̄₀]."""
        return math.acos(self.tip_loss), math.acos(self.root_cutout)


def theta_rule(spacing: float | None = None, order: int = DEFAULT_ORDER, n_max: int = 1, *,
               lower: float = 0.0, upper: float = math.pi / 2):
    """Nodes ν = sin θ and weights (for ∫ f(ν) dν over ν = sin θ, θ ∈ [lower, upper]) of the graded composite rule.

    Panels: [θ_k, θ_{k+1}] with θ_0 = 0, θ_1 = h, θ_{k+1} = 2θ_k up to π/2, where
    h = min(π/8, √spacing/4) (or π/8 on disk only); additional uniform splitting keeps
    at most π/16 per panel so high-degree P̄ (n_max) are resolved.  ``lower``/``upper`` (a blade's
    tip loss and root cutout, :attr:`BladeGeometry.theta_limits`) clip the panels and become edges;
    the default is the whole disk, ν ∈ [0, 1].
    Returns (nu, r, w) with r = √(1−ν²) = cos θ (computed from θ, accurate near ν = 1)
    and Σ w f(nu) ≈ ∫ f(ν) dν.
    """
    half = math.pi / 2
    h = math.pi / 8 if spacing is None or spacing <= 0 else min(math.pi / 8, math.sqrt(spacing) / 4)
    edges = [0.0, h]
    while edges[-1] * 2 < half:
        edges.append(edges[-1] * 2)
    edges.append(half)
    maxw = min(math.pi / 16, 3.0 * math.pi / max(n_max, 1))
    fine = [edges[0]]
    for a, b in zip(edges[:-1], edges[1:]):
        k = max(1, int(math.ceil((b - a) / maxw)))
        fine.extend(a + (b - a) * (i + 1) / k for i in range(k))
    if lower != 0.0 or upper != half:
        if not (0.0 <= lower < upper <= half):
            raise ValueError(f"theta_rule: need 0 <= lower < upper <= pi/2, got {lower}, {upper}")
        fine = [lower] + [e for e in fine if lower < e < upper] + [upper]
    x, w = np.polynomial.legendre.leggauss(order)
    a = np.array(fine[:-1])[:, None]
    b = np.array(fine[1:])[:, None]
    th = (0.5 * (b - a) * (x + 1) + a).ravel()
    wt = (0.5 * (b - a) * w).ravel()
    return np.sin(th), np.cos(th), wt * np.cos(th)  # dν = cos θ dθ


def shape_values_on(basis: InflowBasis, nu) -> np.ndarray:
    """P̄ₙᵐ(ν) for every shape of ``basis``: shape (n_shapes,) + shape(nu)."""
    nu = np.asarray(nu, dtype=float)
    N = basis.states_per_harmonic
    out = np.empty((len(basis.shapes),) + nu.shape)
    for m in range(basis.max_harmonic + 1):
        out[m * N : (m + 1) * N] = pbar_table(m + N, m, nu)[1:]  # n = m+1..m+N
    return out


def _shape_values_off(basis: InflowBasis, nu_off, eta_off) -> np.ndarray:
    """P̄ₙᵐ(ν_off) Q̄ₙᵐ(iη_off) for every shape of ``basis``."""
    nu_off = np.asarray(nu_off, dtype=float)
    N = basis.states_per_harmonic
    out = np.empty((len(basis.shapes),) + nu_off.shape)
    for m in range(basis.max_harmonic + 1):
        out[m * N : (m + 1) * N] = pbar_table(m + N, m, nu_off)[1:] * qbar_table(m + N, m, eta_off)[1:]
    return out


@dataclass(frozen=True, eq=False)
class OnDiskIntegrals:
    """Spacing-independent integrals A, A2, A3, B, B2, Bt, Bt2 and the twist vector A4 (see module table)."""

    basis: InflowBasis
    A: np.ndarray
    A2: np.ndarray
    A3: np.ndarray
    B: np.ndarray
    B2: np.ndarray
    Bt: np.ndarray
    Bt2: np.ndarray
    A4: np.ndarray


def _on_disk_arrays(P: np.ndarray, nu: np.ndarray, s: np.ndarray, w: np.ndarray) -> dict:
    """The on-disk integrals from shape values P at nodes ν (r̄ = s) with weights w (chord included)."""
    Pw = P * w
    arrs = dict(
        A=Pw @ s,  # Eq. (5.33) / (4.43)
        A2=Pw.sum(axis=1),  # Eq. (5.34)
        A3=Pw @ (1.0 / s),  # Eq. (5.35); ν = sin θ < 1 at every node
        B=Pw @ P.T,  # Eq. (5.36) / (4.44)
        B2=(Pw / s) @ P.T,  # Eq. (5.37) with P̄(ν_on) (erratum: printed P̄(ν_on²))
        Bt=Pw @ (nu * s),  # Eq. (5.41) / (4.60)
        Bt2=Pw @ nu,  # Eq. (5.42)
        A4=Pw @ (s * s),  # twist: the θ r̄³ term of eq. 4.43 with θ(r̄) linear
    )
    for v in arrs.values():
        v.setflags(write=False)
    return arrs


@lru_cache(maxsize=32)
def on_disk_integrals(basis: InflowBasis, order: int = DEFAULT_ORDER, lift: tuple | None = None) -> OnDiskIntegrals:
    """On-disk coupling integrals (cached per basis: a spacing sweep computes them once).

    ``lift`` = :attr:`BladeGeometry.lift_key` of a non-default blade: the integrands carry its
    chord s(r̄) and run over its lifting part [r̄₀, B] (module docstring); None: the whole disk.
    """
    if lift is None:
        nu, s, w = theta_rule(None, order, basis.n_max)  # s = √(1−ν²) = r̄
        return OnDiskIntegrals(basis=basis, **_on_disk_arrays(shape_values_on(basis, nu), nu, s, w))
    geom = _lift_geometry(lift)
    lo, hi = geom.theta_limits
    nu, s, w = theta_rule(None, order, basis.n_max, lower=lo, upper=hi)
    return OnDiskIntegrals(basis=basis, **_on_disk_arrays(shape_values_on(basis, nu), nu, s, w * geom.chord(s)))


def _lift_geometry(lift: tuple) -> BladeGeometry:
    taper, cutout, tip = lift
    return BladeGeometry(taper=taper, root_cutout=cutout, tip_loss=tip)


#: ∫₀¹ r̄ᵏ dr̄ for k = 1..4: the flapping moments of the default blade (eqs. 4.56, 5.47).
NEUTRAL_MOMENTS = (0.5, 1.0 / 3.0, 0.25, 0.2)


@dataclass(frozen=True, eq=False)
class CouplingMatrices:
    """All coupling integrals of a basis at rotor spacing d (in rotor radii).

    Index convention: ``X[i, k]`` with i the receiving load shape and k the state shape;
    ``tau = B @ alpha``.  See the module docstring for every integrand.
    """

    basis: InflowBasis
    spacing: float
    A: np.ndarray
    A2: np.ndarray
    A3: np.ndarray
    B: np.ndarray
    B2: np.ndarray
    C: np.ndarray
    C2: np.ndarray
    Bt: np.ndarray
    Bt2: np.ndarray
    Ct: np.ndarray
    Ct2: np.ndarray
    A4: np.ndarray | None = None
    moments: tuple[float, float, float, float] = NEUTRAL_MOMENTS
    geometry: BladeGeometry | None = None

    @property
    def neutral(self) -> bool:
        """True when the integrals are those of the default blade (the unweighted code path)."""
        return self.geometry is None or self.geometry.neutral_loads

    def expand(self, name: str) -> np.ndarray:
        """A matrix/vector re-indexed from shapes to the full state vector of ``basis``
        (cosine and sine states of the same (m, n) share a row/column); azimuthal
        factors are *not* applied."""
        arr = getattr(self, name)
        si = self.basis.shape_index
        return arr[np.ix_(si, si)] if arr.ndim == 2 else arr[si]


@lru_cache(maxsize=256)
def _off_disk(basis: InflowBasis, spacing: float, order: int, lift: tuple | None = None):
    if lift is None:
        nu, r, w = theta_rule(spacing, order, basis.n_max)  # r = √(1−ν_on²)
    else:  # the receiving blade's chord over its lifting part (module docstring)
        geom = _lift_geometry(lift)
        lo, hi = geom.theta_limits
        nu, r, w = theta_rule(spacing, order, basis.n_max, lower=lo, upper=hi)
        w = w * geom.chord(r)
    nu_off, eta_off = off_disk_coordinates(r, spacing)
    P = shape_values_on(basis, nu)
    F = _shape_values_off(basis, nu_off, eta_off)
    Pw = P * w
    Fw = F * w
    C = Pw @ F.T  # Eq. (5.38) / (4.45): [receiving i, state k]
    C2 = (Pw / r) @ F.T  # Eq. (5.39) with the receiving disk's 1/√(1−ν_on²)
    Ct = Fw @ (nu * r)  # Eq. (5.43) / (4.61) with ν_on√(1−ν_on²) (erratum)
    Ct2 = Fw @ nu  # Eq. (5.44)
    for v in (C, C2, Ct, Ct2):
        v.setflags(write=False)
    return C, C2, Ct, Ct2


def coupling(basis: InflowBasis, spacing: float, *, order: int = DEFAULT_ORDER,
             geometry: BladeGeometry | None = None) -> CouplingMatrices:
    """Coupling integrals of ``basis`` for rotor spacing d = ``spacing`` ≥ 0 (rotor radii).

    At d = 0 the off-disk integrals equal the on-disk ones (C = B, C2 = B2, Ct = Bt,
    Ct2 = Bt2); as d → ∞ they vanish like d^−(n+1).  ``geometry``: the receiving blades'
    chord, root cutout and tip loss weight every integrand (module docstring); the default
    geometry (or None) takes the unweighted code path, and ``moments`` are then exactly
    (1/2, 1/3, 1/4, 1/5).
    """
    d = float(spacing)
    if not (d >= 0.0 and math.isfinite(d)):
        raise ValueError("spacing must be finite and >= 0")
    lift = None if geometry is None or geometry.neutral_loads else geometry.lift_key
    if lift is None:
        on = on_disk_integrals(basis, order)
        C, C2, Ct, Ct2 = _off_disk(basis, d, order)
        moments = NEUTRAL_MOMENTS
    else:
        on = on_disk_integrals(basis, order, lift)
        C, C2, Ct, Ct2 = _off_disk(basis, d, order, lift)
        moments = tuple(geometry.moment(k) for k in (1, 2, 3, 4))
    return CouplingMatrices(
        basis=basis, spacing=d, A=on.A, A2=on.A2, A3=on.A3, B=on.B, B2=on.B2,
        C=C, C2=C2, Bt=on.Bt, Bt2=on.Bt2, Ct=Ct, Ct2=Ct2, A4=on.A4, moments=moments, geometry=geometry,
    )


# --------------------------------------------------------------------------------------
# Velocity shape functions for the solution layer (Eqs. 4.12-4.17, 5.27-5.30)
# --------------------------------------------------------------------------------------
def _azimuth_factors(basis: InflowBasis, psi: np.ndarray) -> np.ndarray:
    mpsi = psi[..., None] * basis.m
    return np.where(basis.is_cos, np.cos(mpsi), np.sin(mpsi))


def on_disk_shapes(basis: InflowBasis, r, psi, *, adjoint: bool = False) -> np.ndarray:
    """Shape functions on a rotor's own disk: ``V = on_disk_shapes(...) @ alpha``.

    Returns P̄ₙᵐ(ν_on(r̄)) cos(mψ) (cosine states) / sin(mψ) (sine states), shape
    broadcast(r, psi).shape + (basis.size,) (Eqs. 4.12, 5.27).  ψ is the azimuth in the
    frame of the rotor owning the states (rad); ``adjoint=True`` evaluates at the
    centro-symmetric azimuth ψ* = ψ + π (ERRATA decision 5; Eqs. 4.16–4.17).
    """
    r, psi = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(psi, dtype=float))
    if adjoint:
        psi = psi + math.pi
    P = shape_values_on(basis, nu_on_disk(r))  # (n_shapes, ...)
    P = np.moveaxis(P, 0, -1)[..., basis.shape_index]
    return P * _azimuth_factors(basis, psi)


def off_disk_shapes(basis: InflowBasis, r, psi, spacing, *, adjoint: bool = False) -> np.ndarray:
    """Shape functions of a rotor's field at the other disk: ``V = off_disk_shapes(...) @ alpha``.

    Returns P̄ₙᵐ(ν_off) Q̄ₙᵐ(iη_off) cos(mψ) / sin(mψ) at the point of radius r̄ a
    distance ``spacing`` above the source disk (Eqs. 4.14, 4.16, 5.29), shape
    broadcast(r, psi).shape + (basis.size,).  ``adjoint=True``: ψ* = ψ + π.
    """
    r, psi = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(psi, dtype=float))
    if adjoint:
        psi = psi + math.pi
    nu_off, eta_off = off_disk_coordinates(r, float(spacing))
    F = _shape_values_off(basis, nu_off, eta_off)
    F = np.moveaxis(F, 0, -1)[..., basis.shape_index]
    return F * _azimuth_factors(basis, psi)


def coaxial_velocity_maps(basis: InflowBasis, spacing: float, r, psi_deg, roles=("U", "L")) -> VelocityMaps:
    """The four disk-velocity components of a coaxial pair at points (r̄, ψ) as maps of the stored signals.

    With X, Y the upper and lower role letters (``U``, ``L`` or ``F``, ``T``):

    * ``V_XX = Σ α_X P̄(ν_on) cos mψ`` (Eqs. 4.12, 5.27), ``V_YY = Σ α_Y P̄(ν_on) cos mψ`` (4.13, 5.28);
    * ``V_XY = Σ α_Y P̄Q̄(off) cos mψ``: the lower rotor's field a distance d above it (4.14, 5.29);
    * ``V_YX = Σ α_X(t−d̄) P̄(ν_on) + Σ δ_X(t−d̄|t) P̄(ν_on*) − Σ δ_X(t|t) P̄Q̄(off*)``: the flow below
      the upper rotor by the adjoint theorem (2.44, 4.15–4.17, 5.30; co-states of the upper rotor
      and the minus sign per docs/errata.md; * = the adjoint azimuth ψ + π).

    ``r`` (in [0, 1]) and ``psi_deg`` (deg, fixed frame) broadcast; the maps are over the
    flattened points.  Totals ``V_X = V_XX + V_XY``, ``V_Y = V_YY + V_YX`` (4.67–4.68, 5.15–5.16).
    """
    r, psi_deg = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(psi_deg, dtype=float))
    r, psi_deg = r.ravel(), psi_deg.ravel()
    if np.any((r < 0) | (r > 1)):
        raise ValueError("r: radial stations must be in [0, 1]")
    psi = np.deg2rad(psi_deg)
    on = on_disk_shapes(basis, r, psi)
    on_adj = on_disk_shapes(basis, r, psi, adjoint=True)
    off = off_disk_shapes(basis, r, psi, spacing)
    off_adj = off_disk_shapes(basis, r, psi, spacing, adjoint=True)
    X, Y = roles
    comps = {
        f"V_{X}{X}": {f"alpha_{X}": on},  # Eq. (4.12), (5.27)
        f"V_{X}{Y}": {f"alpha_{Y}": off},  # Eq. (4.14), (5.29)
        f"V_{Y}{X}": {f"alpha_{X}_delayed": on, f"delta_{X}": on_adj, f"delta_{X}_terminal": -off_adj},  # Eq. (4.17), (5.30)
        f"V_{Y}{Y}": {f"alpha_{Y}": on},  # Eq. (4.13), (5.28)
    }
    totals = {f"V_{X}": (f"V_{X}{X}", f"V_{X}{Y}"), f"V_{Y}": (f"V_{Y}{Y}", f"V_{Y}{X}")}  # Eqs. (4.67)-(4.68)
    return VelocityMaps(r=r, psi_deg=psi_deg, components=comps, totals=totals)


def single_velocity_maps(basis: InflowBasis, r, psi_deg, role: str = "U") -> VelocityMaps:
    """The disk velocity of an isolated rotor at points (r̄, ψ): ``V_XX = Σ α_X P̄(ν_on) cos mψ``
    (Eqs. 4.12, 5.27) and its total ``V_X = V_XX``."""
    r, psi_deg = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(psi_deg, dtype=float))
    r, psi_deg = r.ravel(), psi_deg.ravel()
    if np.any((r < 0) | (r > 1)):
        raise ValueError("r: radial stations must be in [0, 1]")
    on = on_disk_shapes(basis, r, np.deg2rad(psi_deg))
    return VelocityMaps(r=r, psi_deg=psi_deg, components={f"V_{role}{role}": {f"alpha_{role}": on}},
                        totals={f"V_{role}": (f"V_{role}{role}",)})


def wake_velocity_maps(basis: InflowBasis, spacing: float, r, psi_deg, role: str = "U") -> VelocityMaps:
    """``V_below``: the flow a distance d = ``spacing`` below an isolated rotor by the adjoint theorem,
    ``Σ α(t−d̄) P̄(ν_on) + Σ δ(t−d̄|t) P̄(ν_on*) − Σ δ(t|t) P̄Q̄(off*)`` (Eqs. 2.44, 4.17, 5.30: the
    velocity a lower disk would feel; the proof of concept's V_B of eq. 3.11)."""
    r, psi_deg = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(psi_deg, dtype=float))
    r, psi_deg = r.ravel(), psi_deg.ravel()
    psi = np.deg2rad(psi_deg)
    on = on_disk_shapes(basis, r, psi)
    on_adj = on_disk_shapes(basis, r, psi, adjoint=True)
    off_adj = off_disk_shapes(basis, r, psi, spacing, adjoint=True)
    comps = {"V_below": {f"alpha_{role}_delayed": on, f"delta_{role}": on_adj, f"delta_{role}_terminal": -off_adj}}
    return VelocityMaps(r=r, psi_deg=psi_deg, components=comps)


def blade_rule(geometry: BladeGeometry, spacing: float | None = None, order: int = DEFAULT_ORDER, n_max: int = 1):
    """Radial nodes and weights for the blade-element integrals of a blade (performance).

    Returns ``(r, w_lift, w_drag)``: nodes r̄ in [r̄₀, 1] and weights with Σ w f(r̄) ≈ ∫ f dr̄
    over the lifting part [r̄₀, B] (``w_lift``, zero beyond B) and over the whole blade [r̄₀, 1]
    (``w_drag``).  The rule is :func:`theta_rule`'s (r̄ = cos θ, dr̄ = sin θ dθ; graded toward the
    rim for a close disk, edges at B and r̄₀), so the velocities of the inflow shapes, smooth in θ,
    are integrated to the same accuracy as the coupling integrals.
    """
    lo, hi = geometry.theta_limits
    nu, r, w = theta_rule(spacing, order, n_max, lower=lo, upper=hi)
    parts = [(r, w * nu / r, True)]
    if lo > 0.0:  # the tip beyond B: drag, no lift
        nu2, r2, w2 = theta_rule(spacing, order, n_max, lower=0.0, upper=lo)
        parts.append((r2, w2 * nu2 / r2, False))
    rr = np.concatenate([p[0] for p in parts])
    wd = np.concatenate([p[1] for p in parts])
    wl = np.concatenate([p[1] if p[2] else np.zeros_like(p[1]) for p in parts])
    return rr, wl, wd
