"""The induced velocity of one rotor anywhere: its finite-state field in skewed flow (issue 22).

:func:`induced_velocity` is the door an oracle walks through: the normal induced velocity w
(positive **down**, per ΩR) of one isolated rotor carrying a steady pressure load, at arbitrary points,
represented the way the model represents it:

* **on the disk** (z = 0, r ≤ 1): the Galerkin velocity of the steady inflow states,
  w = Σ aₙᵐ P̄ₙᵐ(ν) {cos, sin}(mψ) (Eqs. 4.12, 5.27) with a = M⁻¹ L̃ â (Eq. 2.40) and the
  derived-potential coefficients â = τ/V, the steady solution of Eq. 2.42;
* **above it** (and in the plane outside it): the derived-potential field w = Σ âₙ gₙ(P) with the
  skewed field shapes of :func:`coaxflow.skew.field_shapes` (exact for a load in the basis);
* **below it**: the adjoint theorem (Eq. 2.44) at the points b (trace of the upstream line on the
  disk plane), c = −b and d = −a: w(a) = W_b + W*_c − W*_d with the derived-potential fields of the
  states at b, W_b = Σ â g(b), and of the steady co-states (δ̂ = S τ/V, S = diag((−1)ⁿ⁺¹), Eq. 2.45)
  at c and d, W*_c = Σ δ̂ g(c), W*_d = Σ δ̂ g(d) — the way the coaxial model evaluates the upper
  rotor's field on the lower disk (:mod:`coaxflow.skew_coupling`): continuous across the boundary
  of the wake (whether b falls on the disk or beside it).  The derivation (docs/forward-flight.md)
  reflects the segment a → b of the upstream line through the centre of the disk:
  ∂Φₙ/∂z(−x) = (−1)ⁿ⁺¹ ∂Φₙ/∂z(x).  ``method="galerkin-below"`` takes the Galerkin velocities of the
  states and co-states at b and c when they lie on the disk instead (the literal reading of Eq. 2.44
  with the on-disk velocities; discontinuous at the wake boundary in skewed flow).

Frame (the flow frame): x aft (towards ψ = 0), y towards ψ = 90°, z up, the disk the unit circle in
z = 0, lengths in rotor radii; the wake moves along (sin χ, 0, −cos χ) (Eq. 2.8).  The load is
Σ τₙᵐ P̄ₙᵐ(ν) cos mψ (+ sine terms) in the model's own normalisation: in axial flow the steady
inflow state is τ/V and on the disk w = Σ (τ/V) P̄ cos mψ.

``method="exact"`` replaces the Galerkin velocities at the disk by the exact field Σ â g, which makes
the result the exact linearised steady solution (up to the quadrature of :mod:`coaxflow.skew`).
"""

from __future__ import annotations

import math
from typing import Literal, Mapping

import numpy as np

from coaxflow.basis import InflowBasis
from coaxflow.coupling import on_disk_shapes
from coaxflow.matrices import galerkin
from coaxflow.skew import adjoint_points, field_shapes

__all__ = ["induced_velocity", "load_vector"]

Method = Literal["states", "exact", "galerkin-below"]


def load_vector(load: Mapping, basis: InflowBasis) -> np.ndarray:
    """The pressure coefficients τ over the states of ``basis`` from a ``load`` mapping.

    Keys (m, n) name cosine loads τₙᵐ P̄ₙᵐ(ν) cos mψ; (m, n, "c") and (m, n, "s") name the cosine or
    sine part.  Only pressure modes (m + n odd) carry load, with 0 ≤ m ≤ ``basis.max_harmonic`` and
    m+1 ≤ n ≤ m+N; values are finite numbers (dimensionless, per (ΩR)² like τ).
    """
    if not isinstance(load, Mapping) or len(load) == 0:
        raise ValueError("load must be a non-empty mapping {(m, n): tau} of pressure modes (m + n odd)")
    M, N = basis.max_harmonic, basis.states_per_harmonic
    tau = np.zeros(basis.size)
    for key, value in load.items():
        k = tuple(key) if isinstance(key, (tuple, list)) else (key,)
        if len(k) not in (2, 3) or not all(isinstance(v, (int, np.integer)) for v in k[:2]):
            raise ValueError(f"load key {key!r}: must be (m, n) or (m, n, 'c'|'s') with integers m, n")
        m, n = int(k[0]), int(k[1])
        part = k[2] if len(k) == 3 else "c"
        if part not in ("c", "s"):
            raise ValueError(f"load key {key!r}: the part must be 'c' (cosine) or 's' (sine)")
        if (m + n) % 2 == 0:
            raise ValueError(f"load key {key!r}: m + n = {m + n} is even, a mass-source mode that carries no "
                             "load; loads are pressure modes with m + n odd")
        if not 0 <= m <= M:
            raise ValueError(f"load key {key!r}: harmonic m = {m} must be in 0..harmonics = {M}")
        if part == "s" and m == 0:
            raise ValueError(f"load key {key!r}: there is no sine load at m = 0")
        if not m + 1 <= n <= m + N:
            raise ValueError(f"load key {key!r}: n = {n} must be in m+1..m+states = {m + 1}..{m + N}")
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"load[{key!r}] must be finite, got {value!r}")
        tau[basis.index(m, n, part)] += v
    return tau


def _check(skew, harmonics, states, flow, method) -> tuple[float, InflowBasis, float]:
    chi = float(skew)
    if not (math.isfinite(chi) and abs(chi) < math.pi / 2):
        raise ValueError(f"skew must be a finite wake skew angle with |skew| < pi/2 rad (90 deg), got {skew!r}")
    if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or harmonics < 0:
        raise ValueError(f"harmonics must be an integer >= 0, got {harmonics!r}")
    if isinstance(states, bool) or not isinstance(states, (int, np.integer)) or states < 1:
        raise ValueError(f"states must be an integer >= 1 (states per harmonic), got {states!r}")
    V = float(flow)
    if not (math.isfinite(V) and V > 0.0):
        raise ValueError(f"flow must be finite and > 0 (the freestream V, per ΩR), got {flow!r}")
    if method not in ("states", "exact", "galerkin-below"):
        raise ValueError(f"method must be 'states', 'exact' or 'galerkin-below', got {method!r}")
    return chi, InflowBasis(int(harmonics), int(states)), V


def induced_velocity(x, y, z, load: Mapping, *, skew: float = 0.0, harmonics: int, states: int,
                     flow: float = 1.0, method: Method = "states") -> np.ndarray:
    """Normal induced velocity w (positive down, per ΩR) of one rotor at points (x, y, z).

    Parameters
    ----------
    x, y, z : array_like
        Flow-frame coordinates in rotor radii (arrays that broadcast; x aft, z up, disk in z = 0).
    load : mapping
        Steady pressure load {(m, n): τ} (see :func:`load_vector`).
    skew : float, default 0.0
        Wake skew angle χ in rad, ``|χ| < π/2`` (eq. 2.8).
    harmonics, states : int
        The inflow basis: harmonics M and states per harmonic N (n = m+1..m+N for m = 0..M).
    flow : float, default 1.0
        The freestream V (per ΩR, > 0).
    method : {"states", "exact", "galerkin-below"}
        "states" (the model's representation, module docstring), "exact" (the exact linearised
        field) or "galerkin-below" (Galerkin velocities at the adjoint points below the disk).

    Returns
    -------
    numpy.ndarray
        w at the points, of the broadcast shape.

    References
    ----------
    C. Seidel, dissertation (2020): eqs. 2.40, 2.42, 2.44, 2.45, 4.12, 5.27.

    Examples
    --------
    In axial flow the disk velocity of the load τ on (m, n) = (0, 1) is τ/V times its shape:

    >>> import numpy as np
    >>> from coaxflow.flowfield import induced_velocity
    >>> w = induced_velocity(np.array([0.0, 0.5]), 0.0, 0.0, {(0, 1): 0.2}, harmonics=0, states=1)
    >>> w.shape, bool(np.all(w > 0))
    ((2,), True)
    """
    chi, basis, V = _check(skew, harmonics, states, flow, method)
    tau = load_vector(load, basis)
    x, y, z = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, z)))
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(z))):
        raise ValueError("points x, y, z must be finite")
    shape = x.shape
    p = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=-1)
    ahat = tau / V  # steady solution of Eq. (2.42): D L̃⁻¹ M a V = D τ
    dhat = basis.adjoint_diagonal * ahat  # steady co-states of Eq. (2.45)
    loaded = np.flatnonzero(tau)
    if method != "exact":
        gal = galerkin(basis, chi)
        # a = M⁻¹ L̃ â (Eq. 2.40); at χ = 0 L̃ = M exactly
        a = ahat if chi == 0.0 else np.linalg.solve(gal.M, gal.L @ ahat)
        delta = dhat if chi == 0.0 else np.linalg.solve(gal.M, gal.L @ dhat)

    def field(q, coef):  # Σ coef g(q) (q on or above the plane): all states at χ = 0 (closed forms,
        if q.shape[0] == 0:  # today's sums bit for bit), the loaded ones by quadrature otherwise
            return np.zeros(q.shape[0])
        if chi == 0.0:
            return field_shapes(basis, chi, q) @ coef
        return field_shapes(basis, chi, q, states=loaded) @ coef[loaded]

    def plane(q, coef, galerkin_coef):  # velocity at points q of the plane z = 0
        out = np.empty(q.shape[0])
        r = np.hypot(q[:, 0], q[:, 1])
        disk = r <= 1.0
        if galerkin_coef is not None and np.any(disk):
            psi = np.arctan2(q[disk, 1], q[disk, 0])
            out[disk] = on_disk_shapes(basis, r[disk], psi) @ galerkin_coef  # Eqs. (4.12), (5.27)
        rest = ~disk if galerkin_coef is not None else np.ones(q.shape[0], dtype=bool)
        out[rest] = field(q[rest], coef)
        return out

    w = np.empty(p.shape[0])
    on = p[:, 2] == 0.0
    up = p[:, 2] > 0.0
    down = p[:, 2] < 0.0
    w[on] = plane(p[on], ahat, None if method == "exact" else a)
    w[up] = field(p[up], ahat)
    if np.any(down):
        b, c, d = adjoint_points(p[down], chi)  # Eq. (2.44), Fig. 2-2
        below_galerkin = method == "galerkin-below"
        w_b = plane(b, ahat, a if below_galerkin else None)
        w_c = plane(c, dhat, delta if below_galerkin else None)
        w[down] = w_b + w_c - field(d, dhat)  # Eq. (2.44)
    return w.reshape(shape)
