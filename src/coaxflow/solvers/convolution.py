"""Reference solver ``convolution`` (§3.2.3): co-states from the convolution integral.

States are marched with the same RK4 as ``march``; the delayed co-state is the convolution of
the stored load history with the impulse response of the co-state equation (eqs. 3.35-3.36 in
matrix form),

    c(t) = e^{−Λ_v d̄} δ_T + ∫₀^{d̄} e^{−Λ_v (d̄ − s)} K f(t − s) ds,

evaluated by the composite trapezoid rule (eq. 3.37, corrected: see docs/errata.md) on nodes of
spacing ≤ dt.  The trapezoid rule makes the co-state second-order accurate in ``dt``.
"""

from __future__ import annotations

import math

import numpy as np

from coaxflow.solvers._history import History
from coaxflow.solvers._kernel import Propagator
from coaxflow.solvers._window import WindowStrategy
from coaxflow.system import DelaySystem

__all__ = ["TrapezoidConvolution"]


class TrapezoidConvolution(WindowStrategy):
    """Window strategy: composite-trapezoid quadrature of the exact co-state kernel."""

    def __init__(self, system: DelaySystem, delta_T: np.ndarray, inputs, dt: float):
        super().__init__(system, delta_T, inputs, dt)
        self.prop = Propagator(system.window.generator)
        self.homogeneous = self.prop(self.delay)[0] @ self.delta_T
        self._full = None

    def _kernel(self, s: np.ndarray) -> np.ndarray:
        """``e^{−Λ_v (d̄ − s)} K`` at the nodes ``s``, shape (ns, nc, nc)."""
        return self.prop(self.delay - s) @ self.w.forcing

    def __call__(self, t: float, history: History) -> np.ndarray:
        loaded = min(self.delay, max(t, 0.0))
        if loaded <= 0.0:
            return self.homogeneous.copy()
        n = max(1, math.ceil(loaded / self.dt - 1e-9))
        h = loaded / n
        s = h * np.arange(n + 1)
        if loaded == self.delay:
            if self._full is None:
                self._full = self._kernel(s)
            kern = self._full
        else:
            kern = self._kernel(s)
        tq = np.maximum(t - s, 0.0)  # loaded part: t' >= 0 (the pitch is on), guard round-off
        f = self.loads(history, tq)
        wts = np.full(n + 1, h)
        wts[0] = wts[-1] = 0.5 * h
        return self.homogeneous + np.einsum("s,sij,sj->i", wts, kern, f)
