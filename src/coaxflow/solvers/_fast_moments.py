"""Exact moment integrals of the ``fast`` scheme (§3.2): transitions, holds and window moments.

* :func:`chain_moments`: ``e^Z`` and ``∫₀¹ e^{Z(1−s)} s^k ds`` from one Van Loan block exponential
  (the state step over constant coefficients);
* :func:`decay_moments`: ``∫₀¹ e^{−Zu} u^q du`` (the window's kernel ``e^{−Λu}K`` against the
  load interpolants);
* :func:`step_moments_constant`, :func:`step_moments_periodic`: the transition over a step
  against a held signal (a polynomial in time times a block), for constant coefficients in
  closed form, for periodic ones by the variational equations (DOP853 at 1e-13);
* the interpolation bases: :data:`STENCILS` (the load's Lagrange stencils, in the kernel's
  ``stencil_type`` order), :func:`lagrange`, :data:`HERMITE`.

Dimensionless: every integral is over a step or part of it, in units of the step ``h``
(arguments say where).  Used by :mod:`coaxflow.solvers._fast_plan` and
:mod:`coaxflow.solvers._fast_window`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.integrate
import scipy.linalg

__all__ = ["STENCILS", "HERMITE", "lagrange", "chain_moments", "decay_moments", "step_moments_constant",
           "TrigMatrix", "step_moments_periodic"]

#: The load stencils ``(offset, degree)``: nodes ``j+offset … j+offset+degree`` for interval
#: ``[t_j, t_{j+1}]``, indexed as the kernel's ``stencil_type(offset, degree)``.
STENCILS = [(0, 1), (-1, 2), (0, 2), (-2, 3), (-1, 3), (0, 3)]
#: The cubic Hermite basis h00, h10, h01, h11 in powers σ⁰..σ³ (the h factors of h10, h11 applied apart).
HERMITE = np.array([
    [1.0, 0.0, -3.0, 2.0],
    [0.0, 1.0, -2.0, 1.0],
    [0.0, 0.0, 3.0, -2.0],
    [0.0, 0.0, -1.0, 1.0],
])


def lagrange(offset: int, deg: int) -> np.ndarray:
    """Monomial coefficients ``c[k, q]`` of the Lagrange basis ``ℓ_k(σ) = Σ_q c[k,q] σ^q`` on the
    nodes ``σ = offset … offset+deg`` (shape (deg+1, 4))."""
    nodes = np.arange(offset, offset + deg + 1, dtype=float)
    out = np.zeros((deg + 1, 4))
    for k in range(deg + 1):
        poly = np.array([1.0])
        for i in range(deg + 1):
            if i != k:
                poly = np.convolve(poly, np.array([-nodes[i], 1.0])) / (nodes[k] - nodes[i])
        out[k, : poly.size] = poly
    return out


def chain_moments(Z: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """``e^Z`` and ``M_k = ∫₀¹ e^{Z(1−s)} s^k ds`` (k = 0..3) from one Van Loan block exponential.

    The exponential of the block matrix with ``Z`` in the corner and identities on the
    superdiagonal holds ``∫₀¹ e^{Z(1−s)} s^{k}/k! ds`` in block (0, k+1).
    """
    n = Z.shape[0]
    blk = np.zeros((5 * n, 5 * n))
    blk[:n, :n] = Z
    for k in range(4):
        blk[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n] = np.eye(n)
    ex = scipy.linalg.expm(blk)
    moments = [math.factorial(k) * ex[:n, (k + 1) * n : (k + 2) * n] for k in range(4)]
    return ex[:n, :n], moments


def decay_moments(Z: np.ndarray) -> list[np.ndarray]:
    """``∫₀¹ e^{−Zu} u^q du`` for q = 0..3 (σ = 1 − s in the chain moments of −Z)."""
    _, m = chain_moments(-Z)
    return [sum(math.comb(q, k) * (-1) ** k * m[k] for k in range(q + 1)) for q in range(4)]


def step_moments_constant(A, cols_list, L: float, h: float, polys) -> list[np.ndarray]:
    """``∫₀ᴸ e^{A(L−τ)} F ℓ(τ) dτ`` for constant ``F`` (each of ``cols_list``) and polynomials ℓ.

    ``polys[i]`` holds the coefficients of ℓ_i in powers of ``τ/h`` (degree ≤ 3).  Returns the
    list of ``Σ_q polys[i][q] (L/h)^q · L M_q(AL) @ F_i``.
    """
    _, M = chain_moments(A * L)
    r = L / h
    out = []
    for F, poly in zip(cols_list, polys):
        Jm = sum(poly[q] * r**q * L * M[q] for q in range(4) if poly[q] != 0.0)
        out.append(Jm @ F if not np.isscalar(Jm) else np.zeros((A.shape[0], F.shape[1])))
    return out


class TrigMatrix:
    """A matrix trigonometric polynomial ``M̄ + Σ_k [C_k cos(kωt) + S_k sin(kωt)]`` evaluated fast."""

    def __init__(self, mean, harmonics, omega):
        self.mean = np.ascontiguousarray(mean, dtype=float)
        self.ks = np.asarray(harmonics.ks, dtype=float)
        self.cs = np.concatenate([harmonics.cos, harmonics.sin]) if harmonics.ks else None
        self.omega = omega

    def __call__(self, t):
        if self.cs is None:
            return self.mean
        arg = self.omega * t * self.ks
        w = np.concatenate([np.cos(arg), np.sin(arg)])
        return self.mean + np.tensordot(w, self.cs, axes=1)


def step_moments_periodic(n: int, t0: float, L: float, h: float, blocks, cache) -> tuple[np.ndarray, list[np.ndarray]]:
    """Transition ``Φ(t0+L, t0)`` and ``∫_{t0}^{t0+L} Φ(t0+L, τ) F_i(τ) ℓ_i((τ−t0)/h) dτ``.

    ``n``: the number of states; ``cache["A"]``: the state matrix ``A(τ)``.  ``blocks`` lists ``(F, poly)``: a key of ``cache`` (a :class:`TrigMatrix` of a block at the
    needed columns) and a polynomial ℓ in powers of ``(τ − t0)/h``.  The variational equations
    ``Ẇ = A(τ)W + [0, F(τ)ℓ(τ)]``, ``W(t0) = [I, 0]`` are integrated with DOP853 (rtol 1e-13): the
    moments are exact to ~1e-13.
    """
    A = cache["A"]
    Fs = [cache[key] for key, _ in blocks]
    widths = [F.mean.shape[1] for F in Fs]
    ncol = n + sum(widths)
    polys = [np.asarray(pl, dtype=float) for _, pl in blocks]
    # group the blocks by their trig matrix, so each matrix is evaluated once per call
    groups: dict[str, list[tuple[int, int, np.ndarray]]] = {}
    o = n
    for (key, _), wd, pl in zip(blocks, widths, polys):
        groups.setdefault(key, []).append((o, wd, pl))
        o += wd

    def rhs(tau, w):
        W = w.reshape(n, ncol)
        out = A(tau) @ W
        s = (tau - t0) / h
        pw = np.array([1.0, s, s * s, s * s * s])
        for key, items in groups.items():
            Fm = cache[key](tau)
            for o_, wd, pl in items:
                lv = float(pl @ pw)
                if lv != 0.0:
                    out[:, o_ : o_ + wd] += lv * Fm
        return out.ravel()

    w0 = np.zeros((n, ncol))
    w0[:, :n] = np.eye(n)
    sol = scipy.integrate.solve_ivp(rhs, (t0, t0 + L), w0.ravel(), method="DOP853", rtol=1e-13, atol=1e-15)
    if not sol.success:
        raise ArithmeticError(f"fast: step matrices could not be integrated ({sol.message})")
    W = sol.y[:, -1].reshape(n, ncol)
    out, o = [], n
    for wd in widths:
        out.append(W[:, o : o + wd].copy())
        o += wd
    return W[:, :n].copy(), out
