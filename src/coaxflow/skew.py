"""Skewed (forward-flight) flow of one rotor disk: geometry, mass flow and the skewed field shapes.

Frame (the *flow frame*, issue 22): x aft (towards ψ = 0), y towards ψ = 90°, z **up**, the disk
the unit circle in z = 0, lengths in rotor radii R, ψ = atan2(y, x).  The code's App. A frame
(:mod:`coaxflow.geometry`) has x_code = −x and z_code = −z with the same ψ, ν and η (ν > 0 above
the disk).  The freestream (and the wake) moves along

    f(χ) = (sin χ, 0, −cos χ)                                               (Eq. 2.8)

(Eq. 2.8's ξ = −sin χ i_code + cos χ k_code written in the flow frame): down through the disk and
aft.  The upstream line of a point P is P − s f, s ≥ 0.

Field shapes.  With the pressure modes Φₙᵐ = P̄ₙᵐ(ν) Q̄ₙᵐ(iη) {cos, sin}(mψ) of
:mod:`coaxflow.special`, the steady linearised momentum equation V ∂v/∂ξ = −∇p (Eq. 2.10) gives
the normal velocity (positive down) of the pressure p = −Σ τ Φ at a point P on or above the
disk plane as w(P) = Σ (τ/V) gₙ(P) with

    gₙ(P) = − ∫₀^∞ ∂Φₙ/∂z (P − s f) ds                         (z up; the ξ-integral of Eq. C.2)

At χ = 0 the line is vertical and gₙ = Φₙ, the prime potential itself (the code's
:func:`coaxflow.coupling.off_disk_shapes` and, on the disk, :func:`~coaxflow.coupling.on_disk_shapes`);
:func:`field_shapes` returns exactly those at χ = 0.  L̃(χ) of Eq. C.2 is the projection of gₙ on
the test functions Φⱼ over the plane z = 0 (docs/forward-flight.md).

Quadrature (χ ≠ 0).  ∂Φ/∂z is evaluated from Eqs. B.18 and B.20 with
∂ν/∂z = η(1−ν²)/(η²+ν²), ∂η/∂z = ν(1+η²)/(η²+ν²) (z = νη at fixed ρ); its only singularity is the
disk rim (ν = η = 0), where it grows like 1/√(distance).  The line is split at s = 0 and where its
horizontal trace crosses (or passes closest to) the rim circle; every piece is split in two halves
graded toward their ends by s = δ (eᵗ − 1)² (δ the distance of that end from the rim), which maps a
1/√s end singularity to a smooth integrand; 16-point Gauss–Legendre panels of width ≤ 0.7 in t; the tail
[S, ∞) by s = S/τ (about 110 nodes per point).  Measured (tests/test_skew.py, 400 points, basis
M = 3, N = 3, a quarter of them within 1e-6..0.1 of the rim): against a rule with about 2.5× the
nodes, ≤ 1.3e-11 absolute (``|g| ≤ 3.5``) for ``|χ| ≤ 60°`` and ≤ 4.3e-12 at 80°, the near-rim points
included (≤ 2.6e-12 there); against the independent scipy/mpmath oracle of tests/test_flowfield.py
≤ 2.4e-12 at 60° (30 points farther than 0.02 from the rim); at χ = 0 the same rule reproduces
Φ to ≤ 4e-13 on every point.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Sequence

import numpy as np

from coaxflow.basis import InflowBasis, State
from coaxflow.coupling import off_disk_shapes, on_disk_shapes
from coaxflow.geometry import to_ellipsoidal
from coaxflow.special import K, inv_K_table, pbar_table

__all__ = [
    "wake_direction",
    "skew_angle",
    "mass_flow_parameters",
    "mass_flow",
    "trace_point",
    "adjoint_points",
    "wake_share",
    "distance_to_rim",
    "distance_to_wake_boundary",
    "field_shapes",
    "field_dz",
]

_GL_ORDER = 16  # Gauss–Legendre nodes per panel
_PANEL_T = 0.7  # largest panel width in the graded variable t
_TAIL_ORDER = 16  # nodes of the tail [S, ∞)
_NEAR = 10.0  # a rim crossing farther than this from the rim is not a breakpoint
_MIN_PANELS = 1  # panels of every graded half at least
_CHUNK = 200_000  # quadrature nodes evaluated at once


# --------------------------------------------------------------------------------------
# Geometry and operating point
# --------------------------------------------------------------------------------------
def _check_chi(chi: float) -> float:
    chi = float(chi)
    if not (math.isfinite(chi) and abs(chi) < math.pi / 2):
        raise ValueError(f"skew angle chi must be finite with |chi| < pi/2 rad (90 deg), got {chi!r}")
    return chi


def wake_direction(chi: float) -> np.ndarray:
    """Unit vector f = (sin χ, 0, −cos χ) along which the freestream and the wake move (Eq. 2.8).

    Flow frame (x aft, z up); χ in rad, ``|χ| < π/2``.  Dimensionless.
    """
    chi = _check_chi(chi)
    return np.array([math.sin(chi), 0.0, -math.cos(chi)])


def skew_angle(advance_ratio: float, normal_flow: float) -> float:
    """Wake skew angle χ = atan(μ/λ) (rad) of the operating point (issue 22, item 1).

    ``advance_ratio`` μ is the in-plane flow and ``normal_flow`` λ > 0 the flow through the disk
    (λ = η + λ_m: climb plus mean induced flow), both per ΩR.
    """
    mu, lam = float(advance_ratio), float(normal_flow)
    if not (math.isfinite(mu) and math.isfinite(lam)):
        raise ValueError(f"advance_ratio and normal_flow must be finite, got {mu!r}, {lam!r}")
    if not lam > 0.0:
        raise ValueError(f"normal_flow (the flow through the disk, per ΩR) must be > 0, got {lam!r}")
    return math.atan(mu / lam)


def mass_flow_parameters(advance_ratio: float, normal_flow: float, mean_induced: float = 0.0) -> tuple[float, float]:
    """The Peters–He mass-flow parameters (V_T, V), per ΩR.

    V_T = √(μ² + λ²) is the total flow at the disk, V = (μ² + λ(λ + λ_m))/V_T the mass-flow
    parameter of every state but (m, n) = (0, 1) (Peters & He 1995, "Finite state induced flow
    models. Part II: three-dimensional rotor disk", J. Aircraft 32(2):323–333).  λ = η + λ_m is the
    normal flow (> 0) and λ_m the mean induced flow; with λ_m = 0 (a prescribed flow parameter v
    read as λ) V = V_T.
    """
    mu, lam, lam_m = float(advance_ratio), float(normal_flow), float(mean_induced)
    if not all(math.isfinite(v) for v in (mu, lam, lam_m)):
        raise ValueError(f"advance_ratio, normal_flow and mean_induced must be finite, got {mu!r}, {lam!r}, {lam_m!r}")
    if not lam > 0.0:
        raise ValueError(f"normal_flow must be > 0 (per ΩR), got {lam!r}")
    vt = math.hypot(mu, lam)
    v = (mu * mu + lam * (lam + lam_m)) / vt
    if not v > 0.0:
        raise ValueError(f"mass-flow parameter V = {v!r} must be > 0: mean_induced {lam_m!r} is below -normal_flow")
    return vt, v


def mass_flow(basis: InflowBasis, total_flow: float, flow: float) -> np.ndarray:
    """Diagonal of the Peters–He mass-flow matrix over the states of ``basis``.

    ``total_flow`` (V_T) on the (m, n) = (0, 1) cosine state, ``flow`` (V) on every other state
    (Peters & He 1995, see :func:`mass_flow_parameters`).  Per ΩR; both > 0.
    """
    vt, v = float(total_flow), float(flow)
    if not (math.isfinite(vt) and vt > 0.0 and math.isfinite(v) and v > 0.0):
        raise ValueError(f"total_flow and flow must be finite and > 0 (per ΩR), got {vt!r}, {v!r}")
    out = np.full(basis.size, v)
    out[(basis.m == 0) & (basis.n == 1) & basis.is_cos] = vt
    return out


def _points(points) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3) (x, y, z in rotor radii), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("points must be finite")
    return p


def trace_point(points, chi: float, plane: float = 0.0) -> np.ndarray:
    """Trace b of each point's upstream line on the disk plane z = ``plane`` (Eq. 2.44, Fig. 2-2).

    For a point a below the plane, b = (x_a − (plane − z_a) tan χ, y_a, plane): the line a − s f
    meets the plane at s = (plane − z_a)/cos χ.  ``points`` (..., 3) in rotor radii (flow frame);
    points above the plane trace downstream (the same formula).  Returns (..., 3).
    """
    p = _points(points)
    chi = _check_chi(chi)
    h = plane - p[..., 2]
    b = p.copy()
    b[..., 0] = p[..., 0] - h * math.tan(chi)
    b[..., 2] = plane
    return b


def adjoint_points(points, chi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points b, c, d of the adjoint theorem (Eq. 2.44, Fig. 2-2) of points a below the disk.

    b = the trace of a's upstream line on z = 0 (:func:`trace_point`), c = −b (centro-symmetric to b,
    in the plane), d = −a (centro-symmetric to a, above the disk).  Flow frame, rotor radii.
    """
    p = _points(points)
    if np.any(p[..., 2] > 0.0):
        raise ValueError("adjoint_points: every point must be on or below the disk plane (z <= 0)")
    b = trace_point(p, chi)
    return b, -b + 0.0, -p + 0.0  # + 0.0: no −0.0 in the plane


def wake_share(spacing, chi: float) -> np.ndarray:
    """Share of a coaxial lower disk (a distance ``spacing`` d below) inside the upper rotor's wake.

    The wake's section at the lower disk is the unit disk shifted aft by e = d tan χ, so the share
    is the lens area of two unit disks e apart over π: (2 acos(e/2) − (e/2)√(4 − e²))/π for e < 2,
    else 0.  ``spacing`` in rotor radii (≥ 0), χ in rad.  Dimensionless, in [0, 1].
    """
    chi = _check_chi(chi)
    d = np.asarray(spacing, dtype=float)
    if np.any(~np.isfinite(d) | (d < 0)):
        raise ValueError("spacing must be finite and >= 0 (rotor radii)")
    e = np.minimum(d * abs(math.tan(chi)), 2.0)
    return (2.0 * np.arccos(0.5 * e) - 0.5 * e * np.sqrt(np.maximum(4.0 - e * e, 0.0))) / math.pi


def distance_to_rim(points) -> np.ndarray:
    """Euclidean distance of each point from the disk rim (the unit circle in z = 0), rotor radii."""
    p = _points(points)
    return np.hypot(np.hypot(p[..., 0], p[..., 1]) - 1.0, p[..., 2])


def distance_to_wake_boundary(points, chi: float, *, samples: int = 2048) -> np.ndarray:
    """Distance of points on or below the disk plane from the wake boundary, rotor radii.

    The boundary is the skewed cylinder of lines q + t f (t ≥ 0) through the rim points q.  The
    distance is minimised over ``samples`` rim points (error ≤ (π/samples)² ≈ 2.4e-6 at the
    default); points above the disk plane are rejected.
    """
    p = _points(points)
    if np.any(p[..., 2] > 0.0):
        raise ValueError("distance_to_wake_boundary: every point must be on or below the disk plane (z <= 0)")
    f = wake_direction(chi)
    phi = np.linspace(0.0, 2.0 * math.pi, int(samples), endpoint=False)
    q = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=-1)
    flat = p.reshape(-1, 3)
    out = np.empty(flat.shape[0])
    step = max(1, 2_000_000 // phi.size)
    for i in range(0, flat.shape[0], step):
        r = flat[i : i + step, None, :] - q[None, :, :]  # (n, samples, 3)
        t = np.maximum(r @ f, 0.0)
        perp = r - t[..., None] * f
        out[i : i + step] = np.sqrt(np.min(np.sum(perp * perp, axis=-1), axis=1))
    return out.reshape(p.shape[:-1])


# --------------------------------------------------------------------------------------
# Q̄ₙᵐ(iη) rows for the quadrature nodes
# --------------------------------------------------------------------------------------
def _qbar_rows(m: int, ntop: int, eta: np.ndarray) -> np.ndarray:
    """Q̄ₙᵐ(iη) for n = m..ntop at 1-D, ascending ``eta`` ≥ 0; shape (ntop − m + 1, eta.size).

    The same functions as :func:`coaxflow.special.qbar_table`, organised for many nodes and few rows:
    forward recurrence B.13 from Hsieh's Q̄ₘ₋₁ᵐ = (1+η²)^(−m/2) (Eq. 2.37) and Q̄ₘᵐ (by the diagonal
    step B.13 + B.14 from Q̄₀⁰ = (2/π) arccot η) where the estimated loss
    (0.9 m + 2·rows)·asinh η ≤ 7 nats; above, the backward ratio recurrence of B.13 (Miller),
    anchored at Q̄ₘ₋₁ᵐ, in bands of η (an octave each) that start just high enough for their lowest
    η.  Agrees with qbar_table to ≤ 1.3e-12 relative for m ≤ 16, rows ≤ 22 (tests/test_skew.py).
    """
    rows = ntop - m + 1
    out = np.empty((rows, eta.size))
    hsieh = (1.0 + eta * eta) ** (-0.5 * m)  # Eq. (2.37)
    kfac = (2.0 * np.arange(m, ntop + 1) + 1.0) / inv_K_table(m, ntop)  # (2n+1) Kₙᵐ
    eta_f = min(1.0, math.sinh(7.0 / (0.9 * m + 2.0 * (rows + 1))))
    nf = int(np.searchsorted(eta, eta_f, side="right"))
    if nf:
        e = eta[:nf]
        w = 1.0 + e * e
        q = (2.0 / math.pi) * np.arctan2(1.0, e)  # Q̄₀⁰
        for k in range(m):  # Q̄ₖ₊₁ᵏ⁺¹ from Q̄ₖᵏ: B.13 at (n, m) = (k, k), then B.14 at (k+1, k)
            q1 = w ** (-0.5 * k) - (2 * k + 1) * K(k, k) * e * q
            q = (q - K(k + 1, k) * e * q1) / np.sqrt(w)
        prev, cur = hsieh[:nf], q
        out[0, :nf] = cur
        for i in range(1, rows):
            prev, cur = cur, prev - kfac[i - 1] * e * cur  # Eq. (B.13)
            out[i, :nf] = cur
    lo = nf
    while lo < eta.size:
        e0 = float(eta[lo])
        hi = int(np.searchsorted(eta, 2.0 * e0, side="left")) if e0 < 16.0 else eta.size
        hi = max(hi, lo + 1)
        e = eta[lo:hi]
        top = ntop + int(math.ceil(39.2 / (2.0 * math.asinh(e0)))) + 10  # (ρ²)^extra < 1e-17
        kf_all = (2.0 * np.arange(m, top + 1) + 1.0) / inv_K_table(m, top)
        rho = 1.0 / (e + np.sqrt(1.0 + e * e))
        ratios = np.empty((rows, e.size))
        for n in range(top, m - 1, -1):
            rho = 1.0 / (kf_all[n - m] * e + rho)  # Eq. (B.13) over Q̄ₙ
            if n <= ntop:
                ratios[n - m] = rho
        out[:, lo:hi] = hsieh[lo:hi] * np.cumprod(ratios, axis=0)
        lo = hi
    return out


# --------------------------------------------------------------------------------------
# ∂Φ/∂z of the pressure modes
# --------------------------------------------------------------------------------------
def _azimuth(x: np.ndarray, y: np.ndarray, mmax: int) -> np.ndarray:
    """e^{imψ} for m = 0..mmax at ψ = atan2(y, x) (ψ = 0 on the axis); shape (mmax+1, n)."""
    rho = np.hypot(x, y)
    on_axis = rho == 0.0
    e1 = np.where(on_axis, 1.0 + 0j, (x + 1j * y) / np.where(on_axis, 1.0, rho))
    out = np.empty((mmax + 1, x.size), dtype=complex)
    out[0] = 1.0
    for m in range(1, mmax + 1):
        out[m] = out[m - 1] * e1
    return out


def field_dz(states: Sequence[State], x, y, z) -> np.ndarray:
    """∂Φₙᵐ/∂z (z up, flow frame) of each state's prime potential at points (x, y, z), z ≥ 0.

    Φ = P̄ₙᵐ(ν) Q̄ₙᵐ(iη) {cos, sin}(mψ); ∂Φ/∂z = [η (1−ν²)P̄' Q̄ + ν P̄ (1+η²)Q̄'] / (η² + ν²)
    with (1−ν²)P̄' from Eq. (B.18) and (1+η²)Q̄' from Eq. (B.20).  Singular (1/√distance) at the
    rim only.  ``x, y, z`` are 1-D arrays of equal length in rotor radii; returns (len(x), len(states)).
    Units: per rotor radius.
    """
    x, y, z = (np.asarray(a, dtype=float).ravel() for a in (x, y, z))
    nu, eta, _ = to_ellipsoidal(-x, y, -z)  # code frame: x_code = −x, z_code = −z
    order = np.argsort(eta, kind="stable")  # ascending η for the Q̄ bands
    x, y, nu, eta = x[order], y[order], nu[order], eta[order]
    states = tuple(states)
    mmax = max(s.m for s in states)
    azi = _azimuth(x, y, mmax)
    den = eta * eta + nu * nu
    out = np.empty((x.size, len(states)))
    for m in sorted({s.m for s in states}):
        idx = [i for i, s in enumerate(states) if s.m == m]
        ntop = max(states[i].n for i in idx)
        P = pbar_table(ntop, m, nu)  # rows n = m..ntop
        Q = _qbar_rows(m, ntop + 1, eta)  # rows n = m..ntop+1
        invk = inv_K_table(m, ntop)
        radial = {}
        for i in idx:
            n = states[i].n
            if n not in radial:
                c = math.sqrt((2 * n + 1) * (n * n - m * m) / (2 * n - 1)) if n > m else 0.0
                dP = (c * P[n - m - 1] if n > m else 0.0) - n * nu * P[n - m]  # Eq. (B.18)
                dQ = -(invk[n - m] * Q[n - m + 1] + (n + 1) * eta * Q[n - m])  # Eq. (B.20)
                radial[n] = (eta * dP * Q[n - m] + nu * P[n - m] * dQ) / den
            fac = azi[m].real if states[i].part == "c" else azi[m].imag
            out[order, i] = radial[n] * fac
    return out


# --------------------------------------------------------------------------------------
# The graded line rule
# --------------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _gauss(order: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(order)
    return 0.5 * (x + 1.0), 0.5 * w  # on [0, 1]


def _breakpoints(p: np.ndarray, chi: float) -> tuple[np.ndarray, np.ndarray]:
    """Per point: the line parameters where its horizontal trace crosses (or passes nearest to) the
    rim circle, and their distances from the rim; NaN where there is none.  Shape (n, 2) each."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    sx, cz = math.sin(chi), math.cos(chi)
    half = np.sqrt(np.maximum(1.0 - y * y, 0.0))
    inside = np.abs(y) < 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.stack([(x - half) / sx, (x + half) / sx], axis=1)
        s[~inside] = np.stack([x / sx, np.full_like(x, np.nan)], axis=1)[~inside]
    s = np.where(np.isfinite(s) & (s > 0.0), s, np.nan)
    xs = x[:, None] - s * sx
    dist = np.hypot(np.hypot(xs, y[:, None]) - 1.0, z[:, None] + s * cz)
    keep = dist < _NEAR
    return np.where(keep, s, np.nan), np.where(keep, dist, np.nan)


def _graded_halves(a, b, da, db):
    """Split [a, b] (per point) at its middle into two halves graded toward a (scale da) and toward
    b (scale db): returns (start, direction, length, scale) of each half, all 1-D."""
    mid = 0.5 * (a + b)
    start = np.concatenate([a, b])
    sign = np.concatenate([np.ones_like(a), -np.ones_like(b)])
    length = np.concatenate([mid - a, b - mid])
    scale = np.concatenate([da, db])
    return start, sign, length, scale


def _line_rule(p: np.ndarray, chi: float):
    """Nodes (owner point, s) and weights of the graded rule for ∫₀^∞ … ds along each line p − s f."""
    n = p.shape[0]
    d0 = np.maximum(distance_to_rim(p), 1e-15)
    bs, bd = _breakpoints(p, chi)
    order = np.argsort(np.where(np.isnan(bs), np.inf, bs), axis=1)
    bs = np.take_along_axis(bs, order, axis=1)
    bd = np.take_along_axis(bd, order, axis=1)
    far = 2.0 * (np.linalg.norm(p, axis=1) + 1.0)
    far = np.maximum(far, 2.0 * np.nan_to_num(np.nanmax(np.where(np.isnan(bs), 0.0, bs), axis=1)))
    # pieces [0, b1], [b1, b2], [b2, S]; a missing breakpoint repeats the previous one (empty piece)
    b1 = np.where(np.isnan(bs[:, 0]), 0.0, bs[:, 0])
    s1 = np.where(np.isnan(bs[:, 0]), d0, np.maximum(bd[:, 0], 1e-15))
    b2 = np.where(np.isnan(bs[:, 1]), b1, bs[:, 1])
    s2 = np.where(np.isnan(bs[:, 1]), s1, np.maximum(bd[:, 1], 1e-15))
    owner = np.tile(np.arange(n), 3)
    start, sign, length, scale = _graded_halves(
        np.concatenate([np.zeros(n), b1, b2]), np.concatenate([b1, b2, far]),
        np.concatenate([d0, s1, s2]), np.concatenate([s1, s2, far]),
    )
    owner = np.concatenate([owner, owner])
    live = length > 0.0
    start, sign, length, scale, owner = start[live], sign[live], length[live], scale[live], owner[live]
    T = np.log1p(np.sqrt(length / scale))
    npan = np.maximum(_MIN_PANELS, np.ceil(T / _PANEL_T)).astype(int)
    # panels of each half, then the Gauss nodes of each panel
    ph = np.repeat(np.arange(start.size), npan)
    k = np.arange(ph.size) - np.repeat(np.cumsum(npan) - npan, npan)
    width = T[ph] / npan[ph]
    xg, wg = _gauss(_GL_ORDER)
    t = (k[:, None] + xg[None, :]) * width[:, None]
    wt = wg[None, :] * width[:, None]
    em1 = np.expm1(t)
    sc = scale[ph][:, None]
    s = start[ph][:, None] + sign[ph][:, None] * sc * em1 * em1
    ws = 2.0 * sc * em1 * (em1 + 1.0) * wt  # ds/dt
    own = np.repeat(owner[ph], _GL_ORDER)
    # tail [S, ∞): s = S/τ
    xt, wtl = _gauss(_TAIL_ORDER)
    st = far[:, None] / xt[None, :]
    wst = far[:, None] / xt[None, :] ** 2 * wtl[None, :]
    own = np.concatenate([own, np.repeat(np.arange(n), _TAIL_ORDER)])
    return own, np.concatenate([s.ravel(), st.ravel()]), np.concatenate([ws.ravel(), wst.ravel()])


def _skewed_shapes(states: tuple[State, ...], chi: float, p: np.ndarray) -> np.ndarray:
    """gₙ(P) = −∫₀^∞ ∂Φₙ/∂z(P − s f) ds by the graded rule; (npts, len(states)).

    Points are taken in blocks of _CHUNK // 128 (a point has about 110 nodes, near the rim up to 300), so
    that the node arrays stay near _CHUNK entries whatever the number of points."""
    u = -wake_direction(chi)  # upstream
    out = np.zeros((p.shape[0], len(states)))
    block = max(1, _CHUNK // 128)
    for first in range(0, p.shape[0], block):
        q = p[first : first + block]
        own, s, w = _line_rule(q, chi)
        order = np.argsort(own, kind="stable")
        own, s, w = own[order], s[order], w[order]
        starts = np.searchsorted(own, np.arange(q.shape[0]))  # every point has its tail nodes
        vals = field_dz(states, q[own, 0] + s * u[0], q[own, 1], q[own, 2] + s * u[2]) * w[:, None]
        out[first : first + q.shape[0]] = -np.add.reduceat(vals, starts, axis=0)
    return out


# --------------------------------------------------------------------------------------
# Public entry: the skewed field shapes of a basis
# --------------------------------------------------------------------------------------
def _axial_shapes(basis: InflowBasis, p: np.ndarray) -> np.ndarray:
    """χ = 0: gₙ = Φₙ, through coupling's own helpers (bit-identical to them), grouped by height."""
    r = np.hypot(p[:, 0], p[:, 1])
    psi = np.arctan2(p[:, 1], p[:, 0])
    out = np.empty((p.shape[0], basis.size))
    disk = (p[:, 2] == 0.0) & (r <= 1.0)
    if np.any(disk):
        out[disk] = on_disk_shapes(basis, r[disk], psi[disk])  # Eqs. (4.12), (5.27)
    rest = ~disk
    for h in np.unique(p[rest, 2]):
        sel = rest & (p[:, 2] == h)
        out[sel] = off_disk_shapes(basis, r[sel], psi[sel], float(h))  # Eqs. (4.14), (5.29)
    return out


@lru_cache(maxsize=64)
def _cached(basis: InflowBasis, chi: float, key: bytes, npts: int, cols: tuple[int, ...]) -> np.ndarray:
    p = np.frombuffer(key, dtype=float).reshape(npts, 3)
    if chi == 0.0:
        out = _axial_shapes(basis, p)
        out = out if cols == tuple(range(basis.size)) else out[:, list(cols)]
    else:
        states = tuple(basis.states[i] for i in cols)
        out = _skewed_shapes(states, chi, p)
    out = np.ascontiguousarray(out)  # C order: products with it round like those of the coupling helpers
    out.setflags(write=False)
    return out


def field_shapes(basis: InflowBasis, chi: float, points, *, states: Sequence[int] | None = None) -> np.ndarray:
    """Skewed field shapes gₙ(P) of the states of ``basis`` at points P on or above the disk plane.

    gₙ(P) = −∫₀^∞ ∂Φₙ/∂z(P − s f) ds (module docstring), so that the steady normal velocity
    (positive down) of derived-potential coefficients â is w = field_shapes(...) @ â; at χ = 0
    gₙ = Φₙ exactly (on the disk :func:`~coaxflow.coupling.on_disk_shapes`, elsewhere
    :func:`~coaxflow.coupling.off_disk_shapes`, bit-identical).  ``points`` (..., 3): flow-frame
    (x aft, y, z up) in rotor radii with z ≥ 0 (the plane outside the disk included); χ in rad,
    ``|χ| < π/2``.  ``states``: optional indices into the basis (default: all).  Returns
    points.shape[:-1] + (number of states,), dimensionless and read-only; results are cached per
    (basis, χ, points, states).  Accuracy and method: module docstring.  Cost (measured): 3000
    points, M = 6, N = 2 (26 states) at χ = 30° or 60°, 0.5–0.7 s of CPU time (1.2–1.9 s wall on the shared
    2-core machine at load 7–8).
    """
    chi = _check_chi(chi)
    p = _points(points)
    if np.any(p[..., 2] < 0.0):
        raise ValueError("field_shapes: points must be on or above the disk plane (z >= 0); "
                         "below it use the adjoint theorem (coaxflow.flowfield)")
    cols = tuple(range(basis.size)) if states is None else tuple(int(i) for i in states)
    if any(not 0 <= i < basis.size for i in cols):
        raise ValueError(f"states must be indices in 0..{basis.size - 1}, got {cols}")
    flat = np.ascontiguousarray(p.reshape(-1, 3)) + 0.0  # + 0.0: −0.0 and 0.0 share a key
    out = _cached(basis, chi, flat.tobytes(), flat.shape[0], cols)
    return out.reshape(p.shape[:-1] + (len(cols),))
