"""The coupling of two coaxial disks in skewed flow, projected on the blade-element loads (issue 22).

In axial flow the velocity one rotor's states induce at the other disk is separable, radial shape ×
cos mψ, so the blade-element load integrals are the closed matrices of :mod:`coaxflow.coupling`
(C, C2, C̃, C̃2 off the disk; B, B2, B̃, B̃2 for the upper rotor's delayed states and co-states on
the lower disk) with the azimuth factors applied by the model.  In skewed flow (wake skew χ) the
field is not separable: a mode (m, n) of one rotor induces every harmonic at the other disk.  This
module computes, once per (basis, spacing, χ), the radial projections of those fields as Fourier
series in the fixed-frame azimuth ψ of the receiving blade, so that the finite-blade model can apply
them at any blade azimuth (:meth:`SkewedCoupling.matrices`).

The fields (docs/forward-flight.md; derived potentials â = L̃⁻¹M a, eq. 2.40, and the skewed field
shapes g of :func:`coaxflow.skew.field_shapes`):

* on the upper disk, from the lower rotor's states a_L (the point (x, y) a distance d above the
  lower disk, eqs. 4.14, 5.29 in skewed flow):  V_UL = g_L(x, y, d) L̃_L⁻¹M a_L;
* on the lower disk at a = (x, y, −d), from the upper rotor by the adjoint theorem (eq. 2.44), with
  b the trace of a's upstream line on the upper plane, c = −b, d = −a:
  V_LU = g_U(b) L̃_U⁻¹M a_U(t − d̄) + g_U(c) L̃_U⁻¹M δ(t − d̄ | t) − g_U(d) L̃_U⁻¹M δ(t | t).

g is the derived-potential field, continuous across the upper disk's rim (points whose trace falls
outside the upper disk lie outside its wake and get the potential field there); at χ = 0 it is the
prime potential itself, and these are the axial couplings (5.27–5.30).

Projections, as in :mod:`coaxflow.coupling` but over the receiving blade at azimuth ψ (ν = ν_on of
the receiving disk, weights of the receiving disk; eqs. 5.36–5.44 generalised):

=========  ===================================  ============================
kind       integrand over ν (× the field)       axial counterpart
=========  ===================================  ============================
load       P̄ᵢ(ν)                                B, C        (5.36, 5.38)
load_mu    P̄ᵢ(ν)/√(1−ν²)                        B2, C2      (5.37, 5.39)
flap       ν√(1−ν²)                             B̃, C̃        (5.41, 5.43)
flap_mu    ν                                    B̃2, C̃2      (5.42, 5.44)
=========  ===================================  ============================

Truncation: the projected fields are smooth in ψ except where the receiving blade crosses the
boundary of the upper wake (the exact field has a square-root cusp there, integrated over the
radius: harmonics decay like k⁻², measured).  The series is cut at ``harmonics`` K (default the
basis' M).  The finite-blade model asks for K = M + Q: a field harmonic k loads, through the blade
sum over Q blades, the states of harmonic m with k ≡ ±m (mod Q), so K = M + Q keeps for every
loaded m ≤ M its first blade-passage alias Q + m.  Measured at M = 2, Q = 3, μ = 0.1, d = 0.3 against
the blade elements on the field resolved to 16 harmonics: the thrust over a transient run differs by
1.4 % with K = M, 0.11 % with K = M + Q and 0.10 % with K = 8.  The largest neglected harmonic,
relative to the largest kept, is :attr:`SkewedCoupling.tail`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType
from typing import Mapping

import numpy as np

from coaxflow.basis import InflowBasis
from coaxflow.coupling import shape_values_on, coaxial_velocity_maps, on_disk_shapes, theta_rule
from coaxflow.matrices import galerkin
from coaxflow.skew import adjoint_points, field_shapes
from coaxflow.velocity import VelocityMaps

__all__ = ["SkewedCoupling", "skewed_coupling", "project_fields", "skewed_velocity_maps", "skewed_wake_velocity_maps", "KINDS", "SIGNALS"]

#: The projections (see the module table).
KINDS = ("load", "load_mu", "flap", "flap_mu")
#: The signals of the other rotor each receiving rotor sees: the upper sees the lower's states; the
#: lower sees the upper's delayed states, delayed co-states and terminal co-states.
SIGNALS = {"upper": ("alpha_other",), "lower": ("alpha_delayed", "costate", "terminal")}
#: Azimuths of the sampling grid: more than twice the largest harmonic kept.
_N_PSI = 128
#: Gauss–Legendre points per panel of the radial rule of :func:`coaxflow.coupling.theta_rule` (the
#: fields are smooth in r̄ but at the wake boundary; measured against order 24 in
#: tests/test_skew_coupling.py).
_ORDER = 6


@dataclass(frozen=True, eq=False)
class SkewedCoupling:
    """Projected off-rotor fields as Fourier series in the receiving blade's fixed-frame azimuth ψ.

    ``cos[(side, kind, signal)]`` and ``sin[...]`` have shape (K + 1, rows, basis.size) with rows
    the receiving load shapes (``load``, ``load_mu``) or 1 (``flap``, ``flap_mu``); the field is
    ``Σ_k cos[k] cos(kψ) + sin[k] sin(kψ)`` applied to the signal's state vector.
    """

    basis: InflowBasis
    spacing: float
    chi_upper: float
    chi_lower: float
    harmonics: int
    tail: float
    cos: Mapping[tuple[str, str, str], np.ndarray]
    sin: Mapping[tuple[str, str, str], np.ndarray]

    def matrices(self, side: str, kind: str, signal: str, psi) -> np.ndarray:
        """The projected field at blade azimuths ``psi`` (rad, fixed frame): shape psi.shape + (rows, size)."""
        key = (side, kind, signal)
        c, s = self.cos[key], self.sin[key]
        psi = np.asarray(psi, dtype=float)
        k = np.arange(self.harmonics + 1)
        kp = psi[..., None] * k
        return np.einsum("...k,kij->...ij", np.cos(kp), c) + np.einsum("...k,kij->...ij", np.sin(kp), s)


def _projections(basis: InflowBasis, shapes: np.ndarray, nu, r, w, n_r: int, n_psi: int) -> dict[str, np.ndarray]:
    """Radial projections (module table) of fields given on the (n_r × n_psi) grid: (n_psi, rows, size)."""
    G = shapes.reshape(n_r, n_psi, -1)
    P = shape_values_on(basis, nu)  # (n_shapes, n_r)
    weights = {
        "load": P * w,  # Eqs. (5.36), (5.38)
        "load_mu": P * (w / r),  # Eqs. (5.37), (5.39)
        "flap": (w * nu * r)[None, :],  # Eqs. (5.41), (5.43)
        "flap_mu": (w * nu)[None, :],  # Eqs. (5.42), (5.44)
    }
    return {kind: np.einsum("ik,kps->pis", W, G) for kind, W in weights.items()}


def _fourier(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real Fourier coefficients (cos, sin) over k = 0..n/2−1 of samples at ψ_j = 2πj/n (axis 0)."""
    n = samples.shape[0]
    F = np.fft.rfft(samples, axis=0) / n
    cos = 2.0 * F.real
    sin = -2.0 * F.imag
    cos[0] *= 0.5
    sin[0] = 0.0
    return cos[: n // 2], sin[: n // 2]


@lru_cache(maxsize=16)
def skewed_coupling(basis: InflowBasis, spacing: float, chi_upper: float, chi_lower: float | None = None, *,
                    harmonics: int | None = None) -> SkewedCoupling:
    """The projected couplings of a coaxial pair at spacing d (rotor radii) in skewed flow.

    ``chi_upper`` is the wake skew of the upper rotor (it carries the flow below it, eq. 2.44) and
    ``chi_lower`` that of the lower rotor (its field at the upper disk; default: the same), rad,
    ``|χ| < π/2``.  ``harmonics``: the azimuth harmonics kept (default the basis' M; module docstring).
    Cached per arguments.
    """
    chi_lower = chi_upper if chi_lower is None else chi_lower
    d = float(spacing)
    if not (d > 0.0 and math.isfinite(d)):
        raise ValueError(f"spacing must be positive and finite (rotor radii), got {spacing}")
    K = basis.max_harmonic if harmonics is None else int(harmonics)
    if K < 0:
        raise ValueError(f"harmonics must be >= 0, got {harmonics}")
    nu, r, w = theta_rule(d, _ORDER, basis.n_max)
    n_psi = max(_N_PSI, 4 * K + 32)
    n_psi += n_psi % 2  # even: ψ + π is on the grid
    psi = 2.0 * math.pi * np.arange(n_psi) / n_psi
    R, PSI = np.meshgrid(r, psi, indexing="ij")
    x, y = (R * np.cos(PSI)).ravel(), (R * np.sin(PSI)).ravel()
    below = np.stack([x, y, np.full(x.size, -d)], axis=-1)  # points a of the lower disk (upper hub at 0)
    above = np.stack([x, y, np.full(x.size, d)], axis=-1)  # the upper disk seen from the lower hub
    b, c, dd = adjoint_points(below, chi_upper)  # Eq. (2.44), Fig. 2-2
    to_hat = {}
    for name, chi in (("upper", chi_upper), ("lower", chi_lower)):
        g = galerkin(basis, chi, warn=False)
        to_hat[name] = np.linalg.solve(g.L, g.M)  # â = L̃⁻¹M a (Eq. 2.40)
    g_above = field_shapes(basis, chi_lower, above)
    if chi_lower == chi_upper:  # d = −a is the point of the upper disk's grid at ψ + π
        g_d = np.roll(g_above.reshape(r.size, n_psi, -1), -(n_psi // 2), axis=1).reshape(g_above.shape)
    else:
        g_d = field_shapes(basis, chi_upper, dd)
    fields = {
        ("upper", "alpha_other"): g_above @ to_hat["lower"],  # V_UL (5.29, skewed)
        ("lower", "alpha_delayed"): field_shapes(basis, chi_upper, b) @ to_hat["upper"],  # V_LU: b (2.44, 5.30)
        ("lower", "costate"): field_shapes(basis, chi_upper, c) @ to_hat["upper"],  # c
        ("lower", "terminal"): -(g_d @ to_hat["upper"]),  # −d
    }
    cos, sin, tail = project_fields(basis, fields, nu, r, w, n_psi, K)
    return SkewedCoupling(basis=basis, spacing=d, chi_upper=float(chi_upper), chi_lower=float(chi_lower), harmonics=K,
                          tail=tail, cos=MappingProxyType(cos), sin=MappingProxyType(sin))  # fmt: skip


def project_fields(basis: InflowBasis, fields: Mapping[tuple[str, str], np.ndarray], nu, r, w, n_psi: int,
                   harmonics: int) -> tuple[dict, dict, float]:
    """Fourier series in ψ of the radial projections (module table) of fields sampled on a polar grid.

    ``fields[(side, signal)]`` has shape (n_r · n_psi, basis.size): the field of each state at the
    grid points (r̄ from the rule ``nu, r, w`` of :func:`coaxflow.coupling.theta_rule`, outer index;
    ψ_j = 2πj/n_psi, inner index).  Returns read-only ``cos``, ``sin`` mappings keyed
    (side, kind, signal) with shape (harmonics + 1, rows, basis.size), and the tail: the largest
    neglected harmonic relative to the largest kept (:attr:`SkewedCoupling.tail`).
    """
    K = int(harmonics)
    cos, sin = {}, {}
    for (side, signal), G in fields.items():
        for kind, samples in _projections(basis, G, nu, r, w, r.size, n_psi).items():
            cos[(side, kind, signal)], sin[(side, kind, signal)] = _fourier(samples)
    amp = np.max([np.maximum(np.abs(cos[k]), np.abs(sin[k])).reshape(n_psi // 2, -1).max(axis=1) for k in cos], axis=0)
    tail = float(amp[K + 1 :].max() / max(amp[: K + 1].max(), 1e-300)) if K + 1 < amp.size else 0.0
    freeze = lambda a: np.ascontiguousarray(a[: K + 1])  # noqa: E731
    cos = {k: freeze(v) for k, v in cos.items()}
    sin = {k: freeze(v) for k, v in sin.items()}
    for v in (*cos.values(), *sin.values()):
        v.setflags(write=False)
    return cos, sin, tail


def skewed_velocity_maps(basis: InflowBasis, spacing: float, chi_upper: float, r, psi_deg, roles=("U", "L"),
                         chi_lower: float | None = None) -> VelocityMaps:
    """The four disk-velocity components of a coaxial pair in skewed flow at points (r̄, ψ).

    As :func:`coaxflow.coupling.coaxial_velocity_maps` (each rotor's own disk: the Galerkin velocity
    of its states, eqs. 5.27–5.28), with the off-rotor components in skewed flow (module docstring):
    V_XY = g_Y(x, y, d) L̃⁻¹M α_Y (5.29) and V_YX by the adjoint theorem through b, c, d (2.44, 5.30).
    At χ = 0 it is that function exactly.
    """
    chi_lower = chi_upper if chi_lower is None else chi_lower
    if chi_upper == 0.0 and chi_lower == 0.0:
        return coaxial_velocity_maps(basis, spacing, r, psi_deg, roles)
    r, psi_deg = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(psi_deg, dtype=float))
    r, psi_deg = r.ravel(), psi_deg.ravel()
    if np.any((r < 0) | (r > 1)):
        raise ValueError("r: radial stations must be in [0, 1]")
    psi = np.deg2rad(psi_deg)
    d = float(spacing)
    x, y = r * np.cos(psi), r * np.sin(psi)
    below = np.stack([x, y, np.full(r.size, -d)], axis=-1)
    above = np.stack([x, y, np.full(r.size, d)], axis=-1)
    b, c, dd = adjoint_points(below, chi_upper)  # Eq. (2.44)
    hat = {}
    for name, chi in (("upper", chi_upper), ("lower", chi_lower)):
        g = galerkin(basis, chi, warn=False)
        hat[name] = np.linalg.solve(g.L, g.M)  # â = L̃⁻¹M a (Eq. 2.40)
    on = on_disk_shapes(basis, r, psi)
    X, Y = roles
    comps = {
        f"V_{X}{X}": {f"alpha_{X}": on},  # Eq. (5.27)
        f"V_{X}{Y}": {f"alpha_{Y}": field_shapes(basis, chi_lower, above) @ hat["lower"]},  # Eq. (5.29), skewed
        f"V_{Y}{X}": {f"alpha_{X}_delayed": field_shapes(basis, chi_upper, b) @ hat["upper"],  # Eq. (2.44), (5.30)
                      f"delta_{X}": field_shapes(basis, chi_upper, c) @ hat["upper"],
                      f"delta_{X}_terminal": -(field_shapes(basis, chi_upper, dd) @ hat["upper"])},
        f"V_{Y}{Y}": {f"alpha_{Y}": on},  # Eq. (5.28)
    }
    totals = {f"V_{X}": (f"V_{X}{X}", f"V_{X}{Y}"), f"V_{Y}": (f"V_{Y}{Y}", f"V_{Y}{X}")}  # Eqs. (5.15)-(5.16)
    return VelocityMaps(r=r, psi_deg=psi_deg, components=comps, totals=totals)


def skewed_wake_velocity_maps(basis: InflowBasis, spacing: float, chi: float, r, psi_deg, role: str = "U") -> VelocityMaps:
    """``V_below`` of an isolated rotor in skewed flow: its field at depth d = ``spacing`` below the
    disk by the adjoint theorem through the points b, c, d of eq. (2.44), as the lower-disk component
    of :func:`skewed_velocity_maps` (at χ = 0: :func:`coaxflow.coupling.wake_velocity_maps`' reading
    with the continuous derived-potential fields)."""
    r, psi_deg = np.broadcast_arrays(np.asarray(r, dtype=float), np.asarray(psi_deg, dtype=float))
    r, psi_deg = r.ravel(), psi_deg.ravel()
    if np.any((r < 0) | (r > 1)):
        raise ValueError("r: radial stations must be in [0, 1]")
    psi = np.deg2rad(psi_deg)
    below = np.stack([r * np.cos(psi), r * np.sin(psi), np.full(r.size, -float(spacing))], axis=-1)
    b, c, dd = adjoint_points(below, chi)  # Eq. (2.44)
    g = galerkin(basis, chi, warn=False)
    hat = np.linalg.solve(g.L, g.M)  # â = L̃⁻¹M a (Eq. 2.40)
    comps = {"V_below": {f"alpha_{role}_delayed": field_shapes(basis, chi, b) @ hat, f"delta_{role}": field_shapes(basis, chi, c) @ hat,
                         f"delta_{role}_terminal": -(field_shapes(basis, chi, dd) @ hat)}}  # fmt: skip
    return VelocityMaps(r=r, psi_deg=psi_deg, components=comps)

