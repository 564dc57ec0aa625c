"""What every co-state window strategy of the reference solvers is built from."""

from __future__ import annotations

import numpy as np

from coaxflow.system import CostateWindow

__all__ = ["WindowStrategy"]


class WindowStrategy:
    """Base of the strategies that give ``c(t) = δ(t − d̄ | t)`` to the RK4 driver.

    Holds the co-state equation (``window``), the delay ``d̄``, the terminal value ``δ_T``, the
    input signal and the step; subclasses implement ``__call__(t, history) -> c``.
    """

    def __init__(self, window: CostateWindow, delay: float, delta_T: np.ndarray, inputs, dt: float):
        self.w = window
        self.delay = float(delay)
        self.delta_T = np.asarray(delta_T, dtype=float)
        self.inputs = inputs
        self.dt = float(dt)

    def loads(self, history, tq: np.ndarray) -> np.ndarray:
        """The upper rotor's load ``f = G x + H u`` at times ``tq`` from the dense history."""
        return history(tq) @ self.w.state_map.T + self.inputs(tq) @ self.w.input_map.T
