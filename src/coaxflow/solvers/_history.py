"""Dense history of the forward states on a uniform grid (cubic Hermite interpolation).

The reference solvers need the states at arbitrary past instants: the delayed states
``x(t − d̄)`` and the load history over the co-state window.  Nodes ``t_i = i·h`` hold ``x_i``
and, once known, ``ẋ_i``; between nodes the cubic Hermite interpolant is fourth-order accurate.
Before ``t = 0`` the rotors are at rest (all states zero, §3.2.4).
"""

from __future__ import annotations

import numpy as np

__all__ = ["History"]


class History:
    """States ``x_i`` and derivatives ``ẋ_i`` at ``t_i = i·h``, evaluated anywhere by Hermite.

    ``known`` nodes have ``x``; ``derivs`` of them have ``ẋ`` too (the last node's derivative is
    not known until its first Runge–Kutta stage has been evaluated).  Queries:

    * ``t ≤ 0``: zero (rest before the start);
    * inside an interval whose two derivatives are known: cubic Hermite;
    * in the last interval while its end derivative is unknown: the quadratic through
      ``x_i, ẋ_i, x_{i+1}``;
    * beyond the last node: the last interval's Hermite cubic extrapolated (linear from the only
      node during the first step).
    """

    def __init__(self, n_states: int, h: float, n_nodes: int):
        self.h = float(h)
        self.x = np.zeros((n_nodes, n_states))
        self.xdot = np.zeros((n_nodes, n_states))
        self.known = 1  # x_0 = 0 is known
        self.derivs = 0

    def push(self, x_next: np.ndarray) -> None:
        self.x[self.known] = x_next
        self.known += 1

    def set_derivative(self, i: int, xdot: np.ndarray) -> None:
        if i != self.derivs:
            raise RuntimeError("derivatives must be set in order")
        self.xdot[i] = xdot
        self.derivs = i + 1

    def __call__(self, tq) -> np.ndarray:
        tq = np.atleast_1d(np.asarray(tq, dtype=float))
        out = np.zeros((tq.size, self.x.shape[1]))
        last = self.known - 1
        pos = tq > 0.0
        if not np.any(pos):
            return out
        s = tq[pos] / self.h
        if last == 0:
            if self.derivs < 1:
                raise RuntimeError("history queried after t = 0 before the first derivative is known")
            out[pos] = self.x[0] + (tq[pos, None]) * self.xdot[0]
            return out
        i = np.minimum(np.floor(s).astype(np.int64), last - 1)
        th = (s - i)[:, None]
        x0, x1 = self.x[i], self.x[i + 1]
        d0 = self.h * self.xdot[i]
        full = (i + 1) < self.derivs
        if self.derivs < last:
            raise RuntimeError("history has more than one node without a derivative")
        res = np.empty_like(x0)
        if np.any(full):
            t = th[full]
            d1 = self.h * self.xdot[i[full] + 1]
            res[full] = (
                (2 * t**3 - 3 * t**2 + 1) * x0[full]
                + (t**3 - 2 * t**2 + t) * d0[full]
                + (-2 * t**3 + 3 * t**2) * x1[full]
                + (t**3 - t**2) * d1
            )
        part = ~full
        if np.any(part):
            t = th[part]
            res[part] = x0[part] + t * d0[part] + t**2 * (x1[part] - x0[part] - d0[part])
        out[pos] = res
        return out
