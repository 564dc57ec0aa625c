"""The coupling of two rotors whose hubs are offset horizontally: tandem and side by side (issue 24).

Geometry (docs/tandem.md).  Flow frame of the first rotor (:mod:`coaxflow.skew`): x aft (towards
ψ = 0), y towards ψ = 90°, z up, lengths in rotor radii R.  The first rotor ("upper", role U) is the
unit disk in z = 0 centred on the origin; the second ("lower", role L) is the unit disk in z = −d
(d = ``spacing`` ≥ 0) centred on (x₀, y₀) = ``offset``.  Both rotors' inflow expansions use
fixed-frame azimuths ψ measured in parallel frames about their own hubs; [0, 0] is the coaxial
pair of :mod:`coaxflow.coupling` / :mod:`coaxflow.skew_coupling`.

The fields are those of the coaxial pair with the points moved (App. A: the ellipsoidal
coordinates of a point of one disk are taken in the other rotor's frame, now off its axis):

* the first disk at (x, y, 0), from the second rotor's states a_L: the point lies at
  (x − x₀, y − y₀, +d) in the second rotor's frame, above its disk (or in its plane, beside it):
  V_UL = g_L(x − x₀, y − y₀, d) L̃⁻¹M a_L                          (Eq. 5.29 off the axis);
* the second disk at a = (x + x₀, y + y₀, −d) in the first rotor's frame, by the adjoint theorem
  (Eq. 2.44) with b the trace of a's upstream line on the first plane (along the wake direction
  f(χ), Eq. 2.8), c = −b, d = −a:
  V_LU = g_U(b) L̃⁻¹M a_U(t − d̄) + g_U(c) L̃⁻¹M δ(t − d̄ | t) − g_U(d) L̃⁻¹M δ(t | t)   (Eq. 5.30).

g is the derived-potential field (:func:`coaxflow.skew.field_shapes`; at χ = 0 the prime potential
Φ: the closed forms on the disk and off it).  It is continuous across the first disk's rim: where
the trace b falls on the first disk the point is inside its wake and g(b) is the wake's velocity
(the on-disk shapes in axial flow); where b falls beside the disk the same formula is the potential
field only, with no switch.  The delay is the axial model's d̄ = d/v: the distance along the wake
d/cos χ over the convection speed v/cos χ, the same for every point of the second disk.

Spacing 0 (the disks side by side in one plane, only when they do not overlap): a = b lies in the
plane beside the first disk, c = d = −a, and the co-state terms cancel exactly at zero delay:
V_LU = g_U(a) L̃⁻¹M a_U(t), the instantaneous potential field (signal ``alpha_other``).

:func:`offset_coupling` projects the fields on the receiving blade's load integrals as Fourier
series in the blade azimuth (the :class:`~coaxflow.skew_coupling.SkewedCoupling` container and
kinds); :func:`offset_velocity_maps` gives the disk velocities at any points.
"""

from __future__ import annotations

import math
from functools import lru_cache
from types import MappingProxyType

import numpy as np

from coaxflow.basis import InflowBasis
from coaxflow.coupling import on_disk_shapes, theta_rule
from coaxflow.matrices import galerkin
from coaxflow.skew import adjoint_points, field_shapes, trace_point
from coaxflow.skew_coupling import SkewedCoupling, project_fields
from coaxflow.velocity import VelocityMaps

__all__ = [
    "check_offset",
    "disks_overlap",
    "second_disk_points",
    "offset_fields",
    "offset_coupling",
    "offset_velocity_maps",
    "in_wake",
    "wake_share",
    "OFFSET_LIMIT",
]

#: Largest ``|x₀|``, ``|y₀|`` of an offset (rotor radii).
OFFSET_LIMIT = 100.0
#: Gauss–Legendre points per panel of the radial rule: the other disk's rim and wake boundary cross
#: the receiving blade inside the disk, where the field has a square-root cusp (docs/tandem.md §4).
_ORDER = 12
#: Azimuths of the sampling grid (more than twice the largest harmonic kept).
_N_PSI = 128


def check_offset(offset, spacing: float) -> tuple[float, float]:
    """The offset (x₀, y₀) as floats, checked: finite, ``|x₀|``, ``|y₀|`` ≤ 100 R, and spacing 0 only when the
    disks do not overlap (hub distance ≥ 2 R).  ``spacing`` d ≥ 0 in rotor radii."""
    try:
        x0, y0 = (float(v) for v in offset)
    except (TypeError, ValueError):
        raise ValueError(f"offset: give two numbers [x, y] (rotor radii), got {offset!r}") from None
    if not (math.isfinite(x0) and math.isfinite(y0) and abs(x0) <= OFFSET_LIMIT and abs(y0) <= OFFSET_LIMIT):
        raise ValueError(f"offset: each of x, y must be finite and in [-{OFFSET_LIMIT:g}, {OFFSET_LIMIT:g}] rotor radii, "
                         f"got [{x0:g}, {y0:g}]")  # fmt: skip
    d = float(spacing)
    if not (math.isfinite(d) and d >= 0.0):
        raise ValueError(f"spacing must be finite and >= 0 (rotor radii), got {spacing!r}")
    if d == 0.0 and disks_overlap((x0, y0)):
        raise ValueError(f"spacing: 0 is allowed only when the disks do not overlap (hub distance >= 2 R); "
                         f"offset [{x0:g}, {y0:g}] is {math.hypot(x0, y0):.4g} R apart")  # fmt: skip
    return x0 + 0.0, y0 + 0.0


def disks_overlap(offset) -> bool:
    """True when the two unit disks, seen from above, overlap (hub distance < 2 R)."""
    return math.hypot(float(offset[0]), float(offset[1])) < 2.0


def second_disk_points(x, y, offset, spacing: float) -> np.ndarray:
    """Points (x, y) of the second disk (its own hub frame, rotor radii) in the first rotor's flow
    frame: (x + x₀, y + y₀, −d); shape broadcast(x, y).shape + (3,)."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    x0, y0 = (float(v) for v in offset)
    return np.stack([x + x0, y + y0, np.full(x.shape, -float(spacing))], axis=-1)


def in_wake(x, y, offset, spacing: float, chi: float) -> np.ndarray:
    """True at points (x, y) of the second disk (its own frame) whose trace along the wake direction
    on the first disk's plane falls on the first disk: the part of the second disk inside the first
    rotor's wake (Eq. 2.44's point b on the disk).  Boolean, broadcast shape of x, y."""
    a = second_disk_points(x, y, offset, spacing)
    b = trace_point(a, chi)
    return np.hypot(b[..., 0], b[..., 1]) <= 1.0


def wake_share(offset, spacing: float, chi: float) -> float:
    """Share of the second disk inside the first rotor's wake: the wake's section at the second plane
    is the unit disk centred on (d tan χ, 0), so the share is the lens area of two unit disks
    e = ``|(x₀ − d tan χ, y₀)|`` apart over π: (2 acos(e/2) − (e/2)√(4 − e²))/π for e < 2, else 0."""
    x0, y0 = (float(v) for v in offset)
    e = min(math.hypot(x0 - float(spacing) * math.tan(chi), y0), 2.0)
    return (2.0 * math.acos(0.5 * e) - 0.5 * e * math.sqrt(max(4.0 - e * e, 0.0))) / math.pi


def _to_hat(basis: InflowBasis, chi: float) -> np.ndarray:
    """â = L̃⁻¹M a (Eq. 2.40); the identity at χ = 0 (L̃ = M)."""
    if chi == 0.0:
        return np.eye(basis.size)
    g = galerkin(basis, chi, warn=False)
    return np.linalg.solve(g.L, g.M)


def offset_fields(basis: InflowBasis, spacing: float, offset, chi: float, x, y) -> dict[tuple[str, str], np.ndarray]:
    """The velocity fields of each rotor's signals at points (x, y) of the other disk (module docstring).

    ``x, y``: 1-D arrays of points in the receiving disk's own hub frame (rotor radii).  Returns
    ``{(side, signal): matrix}`` with matrix (npts, basis.size) applied to the signal's state vector;
    side ``upper`` (the first disk, from the second rotor: signal ``alpha_other``) and ``lower`` (the
    second disk, from the first rotor: ``alpha_delayed``, ``costate``, ``terminal``; at spacing 0
    ``alpha_other`` only).  Both rotors have the wake skew χ (rad).
    """
    x0, y0 = check_offset(offset, spacing)
    d = float(spacing)
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    hat = _to_hat(basis, chi)
    above = np.stack([x - x0, y - y0, np.full(x.size, d)], axis=-1)  # the first disk in the second rotor's frame
    fields = {("upper", "alpha_other"): field_shapes(basis, chi, above) @ hat}  # Eq. (5.29) off the axis
    a = second_disk_points(x, y, (x0, y0), d)
    if d == 0.0:  # in the plane beside the first disk: c = d = −a, the co-state terms cancel (no delay)
        fields[("lower", "alpha_other")] = field_shapes(basis, chi, a) @ hat
        return fields
    b, c, dd = adjoint_points(a, chi)  # Eq. (2.44), Fig. 2-2
    fields[("lower", "alpha_delayed")] = field_shapes(basis, chi, b) @ hat  # Eq. (5.30): b
    fields[("lower", "costate")] = field_shapes(basis, chi, c) @ hat  # c = −b
    fields[("lower", "terminal")] = -(field_shapes(basis, chi, dd) @ hat)  # −d, d = −a
    return fields


@lru_cache(maxsize=16)
def offset_coupling(basis: InflowBasis, spacing: float, offset: tuple[float, float], chi: float, *,
                    harmonics: int | None = None, order: int = _ORDER) -> SkewedCoupling:
    """The projected couplings of an offset pair (rotor radii; wake skew χ in rad, both rotors).

    The fields of :func:`offset_fields` on the receiving blade at azimuth ψ, projected on the load
    and flapping integrals (the kinds of :mod:`coaxflow.skew_coupling`) and stored as Fourier series in
    ψ cut at ``harmonics`` (default the basis' M; the finite-blade model asks for M + Q).  ``order``:
    Gauss–Legendre points per panel of the radial rule (:func:`coaxflow.coupling.theta_rule`).  Cached.
    """
    x0, y0 = check_offset(offset, spacing)
    K = basis.max_harmonic if harmonics is None else int(harmonics)
    if K < 0:
        raise ValueError(f"harmonics must be >= 0, got {harmonics}")
    d = float(spacing)
    nu, r, w = theta_rule(d if d > 0.0 else None, int(order), basis.n_max)
    n_psi = max(_N_PSI, 4 * K + 32)
    n_psi += n_psi % 2
    psi = 2.0 * math.pi * np.arange(n_psi) / n_psi
    R, PSI = np.meshgrid(r, psi, indexing="ij")
    fields = offset_fields(basis, d, (x0, y0), chi, (R * np.cos(PSI)).ravel(), (R * np.sin(PSI)).ravel())
    cos, sin, tail = project_fields(basis, fields, nu, r, w, n_psi, K)
    return SkewedCoupling(basis=basis, spacing=d, chi_upper=float(chi), chi_lower=float(chi), harmonics=K, tail=tail,
                          cos=MappingProxyType(cos), sin=MappingProxyType(sin))  # fmt: skip


def offset_velocity_maps(basis: InflowBasis, spacing: float, offset, chi: float, r, psi_deg,
                         roles=("U", "L")) -> VelocityMaps:
    """The four disk-velocity components of an offset pair at points (r̄, ψ) of each disk (its own hub frame).

    Each rotor's own disk: the Galerkin velocity of its states (Eqs. 5.27–5.28); the other rotor's
    field by :func:`offset_fields` (Eqs. 5.29–5.30 off the axis).  Totals V_X = V_XX + V_XY.
    """
    r, psi_deg = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(psi_deg, dtype=float))
    r, psi_deg = r.ravel(), psi_deg.ravel()
    if np.any((r < 0) | (r > 1)):
        raise ValueError("r: radial stations must be in [0, 1]")
    psi = np.deg2rad(psi_deg)
    fields = offset_fields(basis, spacing, offset, chi, r * np.cos(psi), r * np.sin(psi))
    on = on_disk_shapes(basis, r, psi)
    X, Y = roles
    names = {"alpha_other": f"alpha_{X}", "alpha_delayed": f"alpha_{X}_delayed", "costate": f"delta_{X}",
             "terminal": f"delta_{X}_terminal"}  # fmt: skip
    comps = {
        f"V_{X}{X}": {f"alpha_{X}": on},  # Eq. (5.27)
        f"V_{X}{Y}": {f"alpha_{Y}": fields[("upper", "alpha_other")]},  # Eq. (5.29) off the axis
        f"V_{Y}{X}": {names[sig]: mat for (side, sig), mat in fields.items() if side == "lower"},  # Eqs. (2.44), (5.30)
        f"V_{Y}{Y}": {f"alpha_{Y}": on},  # Eq. (5.28)
    }
    totals = {f"V_{X}": (f"V_{X}{X}", f"V_{X}{Y}"), f"V_{Y}": (f"V_{Y}{Y}", f"V_{Y}{X}")}  # Eqs. (5.15)-(5.16)
    return VelocityMaps(r=r, psi_deg=psi_deg, components=comps, totals=totals)
