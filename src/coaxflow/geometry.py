"""Ellipsoidal (oblate spheroidal) coordinates of a rotor disk (Appendix A).

All lengths are nondimensional (divided by the rotor radius R).  The disk is the unit
circle in the plane z = 0, with **z pointing down the rotor axis** (the direction of the
mean flow through a lifting rotor), so points *above* the disk have z < 0 and ν > 0.

Forward map (Eqs. A.1–A.3), ν ∈ [−1, 1], η ∈ [0, ∞), ψ ∈ [0, 2π)::

    x = −√(1−ν²) √(1+η²) cos ψ,   y = √(1−ν²) √(1+η²) sin ψ,   z = −ν η.

ψ is measured from the negative x axis (Appendix A).  On the disk η = 0 and
ν = ±√(1 − r̄²) (+ on the upper face); on the plane outside the disk ν = 0 and
η = √(r̄² − 1).

Inverse map (Eqs. A.8–A.11) with S = x² + y² + z²::

    ν² = ½[1 − S + √((S−1)² + 4z²)],   η² = ½[S − 1 + √((S−1)² + 4z²)],
    ν = −sign(z) |ν|,   ψ = atan2(y, −x)  (Eq. A.10: tan ψ = −y/x).

The smaller of ν², η² is computed as z²/(the larger), which avoids the cancellation of
the printed formulas.  On z = 0 the sign of ν is ambiguous inside the disk; it is taken
from ``disk_side`` (+1: upper face, the one the dissertation's on-disk quantities use).

Coupling geometry (§4.1.1): a point of the *receiving* disk at radius r̄ is at
ν_on = √(1 − r̄²) of that disk.  The field of the *other* disk at the same point is
evaluated at the point a distance d ABOVE the source disk (z = −d, ν > 0): for the upper
rotor feeling the lower rotor this is literally where it is (Eq. 4.14); for the lower
rotor it is the centro-symmetric adjoint point of Eq. 4.17.  Hence
(ν_off, η_off) = ellipsoidal coordinates of (r̄, z = −d) about the source disk.
"""

from __future__ import annotations

import numpy as np

__all__ = ["to_cartesian", "to_ellipsoidal", "nu_on_disk", "r_from_nu", "off_disk_coordinates"]


def to_cartesian(nu, eta, psi):
    """(x, y, z) of ellipsoidal (ν, η, ψ), Eqs. (A.1)–(A.3).  Broadcasts."""
    nu, eta, psi = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (nu, eta, psi)))
    rho = np.sqrt(np.clip((1.0 - nu) * (1.0 + nu), 0.0, None)) * np.sqrt(1.0 + eta * eta)
    x = -rho * np.cos(psi)  # Eq. (A.1)
    y = rho * np.sin(psi)  # Eq. (A.2)
    z = -nu * eta  # Eq. (A.3)
    return x, y, z


def to_ellipsoidal(x, y, z, *, disk_side: int = 1):
    """(ν, η, ψ) of Cartesian (x, y, z), Eqs. (A.8)–(A.11), evaluated without cancellation.

    ``disk_side`` (+1 or −1) picks the sign of ν for points exactly on the disk (z = 0,
    r̄ < 1).  ψ ∈ [0, 2π); on the axis (x = y = 0) ψ = 0.
    """
    if disk_side not in (1, -1):
        raise ValueError("disk_side must be +1 or -1")
    x, y, z = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, z)))
    rho2 = x * x + y * y
    S = rho2 + z * z  # Eq. (A.11)
    A = S - 1.0
    root = np.sqrt(A * A + 4.0 * z * z)
    big_eta = A >= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        # Eq. (A.9) where it does not cancel, then ν² η² = z²
        eta2_a = 0.5 * (A + root)
        nu2_a = np.where(eta2_a > 0.0, z * z / np.where(eta2_a > 0.0, eta2_a, 1.0), 0.0)
        # Eq. (A.8) where it does not cancel, then η² = z²/ν²
        nu2_b = 0.5 * (-A + root)
        eta2_b = np.where(nu2_b > 0.0, z * z / np.where(nu2_b > 0.0, nu2_b, 1.0), 0.0)
    nu2 = np.where(big_eta, nu2_a, nu2_b)
    eta2 = np.where(big_eta, eta2_a, eta2_b)
    sgn = np.where(z < 0.0, 1.0, np.where(z > 0.0, -1.0, float(disk_side)))  # −sign(z)
    nu = sgn * np.sqrt(np.clip(nu2, 0.0, 1.0))  # Eq. (A.8)
    eta = np.sqrt(np.clip(eta2, 0.0, None))  # Eq. (A.9)
    psi = np.mod(np.arctan2(y, -x), 2.0 * np.pi)  # Eq. (A.10)
    return nu, eta, psi


def nu_on_disk(r):
    """ν_on = √(1 − r̄²) of a point of a disk's upper face at radius r̄ ∈ [0, 1] (Eq. 4.34)."""
    r = np.asarray(r, dtype=float)
    if np.any((r < 0) | (r > 1)):
        raise ValueError("on-disk radius must be in [0, 1]")
    return np.sqrt((1.0 - r) * (1.0 + r))


def r_from_nu(nu):
    """r̄ = √(1 − ν²) on the disk (inverse of Eq. 4.34)."""
    nu = np.asarray(nu, dtype=float)
    return np.sqrt(np.clip((1.0 - nu) * (1.0 + nu), 0.0, None))


def off_disk_coordinates(r, spacing):
    """(ν_off, η_off) of the point at radius r̄, distance ``spacing`` = d above a disk.

    This is where the *other* rotor's field is evaluated for a point of the receiving
    disk at radius r̄ (see module docstring): the Cartesian point (r̄, z = −d), so
    ν_off > 0 for d > 0.  At d = 0 it reduces to (ν_on, 0).  Broadcasts over r̄ and d.
    """
    r = np.asarray(r, dtype=float)
    d = np.asarray(spacing, dtype=float)
    if np.any(d < 0):
        raise ValueError("spacing must be >= 0")
    nu, eta, _ = to_ellipsoidal(r, np.zeros_like(r), -d * np.ones_like(r), disk_side=1)
    return nu, eta
