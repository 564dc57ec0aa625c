"""Chebyshev collocation on the delay interval: nodes, interpolation and the infinitesimal
generator of the delay equation (docs/analysis.md §2.1), shared by the roots and the Floquet
analysis."""

from __future__ import annotations

import math

import numpy as np

from coaxflow.system import DelaySystem

__all__ = ["cheb", "lagrange_at", "history_columns", "generator_matrix", "default_points"]


def cheb(M: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev extreme points ``t_j = cos(jπ/M)`` on [−1, 1] and the differentiation matrix."""
    j = np.arange(M + 1)
    t = np.cos(np.pi * j / M)
    c = np.where((j == 0) | (j == M), 2.0, 1.0) * (-1.0) ** j
    T = t[:, None] - t[None, :]
    Dm = np.outer(c, 1.0 / c) / (T + np.eye(M + 1))
    Dm -= np.diag(Dm.sum(axis=1))
    return t, Dm


def lagrange_at(t_nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Lagrange basis of the Chebyshev extreme points at ``x`` (barycentric form), shape (len(x), M+1)."""
    M = t_nodes.size - 1
    wts = (-1.0) ** np.arange(M + 1)
    wts[0] *= 0.5
    wts[-1] *= 0.5
    diff = x[:, None] - t_nodes[None, :]
    exact = np.isclose(diff, 0.0, atol=1e-15)
    diff[exact] = 1.0
    L = wts[None, :] / diff
    L /= L.sum(axis=1, keepdims=True)
    rows = np.any(exact, axis=1)
    if np.any(rows):
        L[rows] = exact[rows].astype(float)
    return L


def history_columns(system: DelaySystem) -> np.ndarray:
    """States whose past enters the dynamics: columns of ``A_d`` and of ``E·K G`` (the window load),
    their harmonics included for periodic systems."""

    def parts(name):
        h = system.harmonics(name)
        return [np.asarray(system.block_mean(name))] + list(h.cos) + list(h.sin)

    used = np.zeros(system.n_states, dtype=bool)
    for X in parts("A_delay"):
        used |= np.any(X != 0.0, axis=0)
    if system.n_costates and any(np.any(X != 0.0) for X in parts("E_costate")):
        for G in parts("state_map"):
            used |= np.any((system.window.forcing @ G) != 0.0, axis=0)
    return np.flatnonzero(used)


def generator_matrix(system: DelaySystem, points: int) -> np.ndarray:
    r"""Chebyshev collocation of the infinitesimal generator (docs/analysis.md §2.1, eq. 2.2).

    The state of the delay equation is the history ``x(t + θ)``, ``θ ∈ [−d̄, 0]``; only the states
    whose past enters (``A_d`` and the window) are kept at the ``points`` nodes ``θ_j < 0``.  The
    first block row is the right-hand side at ``θ = 0`` with the window integral
    ``∫₀^d̄ E e^{−Λ(d̄−τ)} K G x(t−τ) dτ`` by composite Gauss-Legendre quadrature of the
    interpolating polynomial; the other rows differentiate the interpolant.
    """
    M = int(points)
    if M < 2:
        raise ValueError(f"points must be ≥ 2, got {points}")
    n = system.n_states
    d = float(system.delay)
    cols = history_columns(system)
    m = cols.size
    t, Dm = cheb(M)
    Dm = Dm * (2.0 / d)  # θ = d̄ (t − 1)/2: d/dθ = (2/d̄) d/dt
    size = n + m * M
    L = np.zeros((size, size))
    L[:n, :n] = system.A
    # x(t_j) for j ≥ 1 are the history unknowns; y_0 = x(0)[cols]
    def col_block(j):  # columns of the unknowns for node j (restricted to the history states)
        if j == 0:
            return cols
        return n + (j - 1) * m + np.arange(m)

    if m:
        Adc = system.A_delay[:, cols]
        L[:n][:, col_block(M)] += Adc  # x(t − d̄) is the node θ_M = −d̄
        E = system.E_costate
        if system.n_costates and np.any(E != 0.0):
            KG = (system.window.forcing @ system.window.state_map)[:, cols]
            panels = max(2, int(math.ceil(system.window.spectral_radius * d / 8.0)))
            k = int(math.ceil((M + 1) / 2)) + 12
            gx, gw = np.polynomial.legendre.leggauss(k)
            edges = np.linspace(0.0, d, panels + 1)
            u = ((edges[:-1, None] + edges[1:, None]) / 2 + (edges[1:, None] - edges[:-1, None]) / 2 * gx[None, :]).ravel()
            wq = ((edges[1:, None] - edges[:-1, None]) / 2 * gw[None, :]).ravel()
            # τ = u is the lag: θ = −u ↔ t = 1 − 2u/d̄
            Lg = lagrange_at(t, 1.0 - 2.0 * u / d)  # (nq, M+1)
            # kernel E e^{−Λ(d̄−u)} K G at each lag u
            kern = E[None] @ system.window.decay(d - u) @ KG[None]  # (nq, n, m)
            Q = np.einsum("q,qj,qab->jab", wq, Lg, kern)  # (M+1, n, m)
            for j in range(M + 1):
                L[:n][:, col_block(j)] += Q[j]
        # derivative rows: y'(θ_j) = Σ_k Dm[j, k] y_k, j = 1..M
        for j in range(1, M + 1):
            r = n + (j - 1) * m + np.arange(m)
            for kk in range(M + 1):
                L[np.ix_(r, col_block(kk))] += Dm[j, kk] * np.eye(m)
    return L


def default_points(system: DelaySystem) -> int:
    """A first resolution: enough nodes for ``e^{sθ}`` with ``|s| d̄`` of a few tens."""
    d = float(system.delay)
    return int(min(48, max(16, math.ceil(12 + 2.0 * d))))

