"""Reference solver ``march``: the dissertation's method (§3.2.2, §3.2.4).

States are marched forward with classical RK4.  At every stage the upper rotor's co-states are
marched *backward* over the delay window, from the terminal value ``δ_T`` at the current time to
``t − d̄``, again with RK4 on the same step, reading the load history ``f = G x + H u`` from the
dense (Hermite) state history.  Cost per step grows with ``d̄ / dt``; this is the slow, obviously
faithful baseline against which ``convolution`` and ``fast`` are checked.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from coaxflow.solvers._history import History
from coaxflow.solvers._window import WindowStrategy
from coaxflow.system import DelaySystem

__all__ = ["BackwardMarch", "rk4_linear_step"]


def rk4_linear_step(Z: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Matrices of one classical RK4 step of ``y' = Z y + g(s)``.

    Returns ``(P, W0, Wm, W1)`` with ``y⁺ = P y + W0 g(s) + Wm g(s + h/2) + W1 g(s + h)``,
    obtained by expanding the four stages (exact algebra of the RK4 tableau, not an approximation):
    ``P = I + hZ + (hZ)²/2 + (hZ)³/6 + (hZ)⁴/24``, ``W0 = h/6 (I + hZ + (hZ)²/2 + (hZ)³/4)``,
    ``Wm = h/6 (4I + 2hZ + (hZ)²/2)``, ``W1 = h/6 I``.
    """
    n = Z.shape[0]
    I = np.eye(n)
    hZ = h * Z
    hZ2 = hZ @ hZ
    hZ3 = hZ2 @ hZ
    P = I + hZ + hZ2 / 2 + hZ3 / 6 + hZ3 @ hZ / 24
    W0 = h / 6 * (I + hZ + hZ2 / 2 + hZ3 / 4)
    Wm = h / 6 * (4 * I + 2 * hZ + hZ2 / 2)
    W1 = h / 6 * I
    return P, W0, Wm, W1


class BackwardMarch(WindowStrategy):
    """Window strategy: co-states marched backward from ``δ_T`` over ``[t − d̄, t]`` by RK4.

    In reverse time ``s = t − t'`` the co-state equation ``−δ* + Λ_v δ = K f`` reads
    ``dδ/ds = −Λ_v δ + K f(t − s)``, ``δ(s = 0) = δ_T`` (eqs. 3.7, 3.14, 3.20, 4.50).  The window is
    split at ``t' = 0`` (the load jumps when the pitch steps on); before it the load is zero.
    """

    def __init__(self, system: DelaySystem, delta_T: np.ndarray, inputs, dt: float):
        super().__init__(system, delta_T, inputs, dt)
        self._Z = -np.asarray(system.window.generator)
        self._steps = lru_cache(maxsize=64)(lambda h: rk4_linear_step(self._Z, h))

    def _nsub(self, span: float) -> int:
        return max(1, math.ceil(span / self.dt - 1e-9))

    def profile(self, t: float, history: History, span: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Co-state profile ``δ(t − s | t)`` on the march nodes ``s ∈ [0, span]`` (default ``d̄``)."""
        span = self.delay if span is None else float(span)
        s_nodes = [np.zeros(1)]
        values = [self.delta_T[None, :]]
        delta = self.delta_T.copy()
        loaded = min(span, max(t, 0.0))
        if loaded > 0.0:
            n = self._nsub(loaded)
            h = loaded / n
            s = 0.5 * h * np.arange(2 * n + 1)
            tq = np.maximum(t - s, 0.0)  # loaded part: t' >= 0 (the pitch is on), guard round-off
            g = self.loads(history, tq) @ self.w.forcing.T
            P, W0, Wm, W1 = self._steps(round(h, 15))
            out = np.empty((n, delta.size))
            for k in range(n):
                delta = P @ delta + W0 @ g[2 * k] + Wm @ g[2 * k + 1] + W1 @ g[2 * k + 2]
                out[k] = delta
            s_nodes.append(s[2::2])
            values.append(out)
        rest = span - loaded
        if rest > 1e-14:
            n = self._nsub(rest)
            h = rest / n
            P = self._steps(round(h, 15))[0]
            out = np.empty((n, delta.size))
            for k in range(n):
                delta = P @ delta
                out[k] = delta
            s_nodes.append(loaded + h * np.arange(1, n + 1))
            values.append(out)
        return np.concatenate(s_nodes), np.vstack(values)

    def __call__(self, t: float, history: History) -> np.ndarray:
        return self.profile(t, history)[1][-1]
