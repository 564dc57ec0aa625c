"""What every co-state window strategy of the reference solvers is built from."""

from __future__ import annotations

import numpy as np

from coaxflow.system import DelaySystem

__all__ = ["WindowStrategy"]


class WindowStrategy:
    """Base of the strategies that give ``c(t) = δ(t − d̄ | t)`` to the RK4 driver.

    Holds the system (its co-state equation ``window`` and the load maps, possibly periodic), the
    delay ``d̄``, the terminal value ``δ_T``, the input signal and the step; subclasses implement
    ``__call__(t, history) -> c``.
    """

    def __init__(self, system: DelaySystem, delta_T: np.ndarray, inputs, dt: float):
        self.system = system
        self.w = system.window
        self.delay = float(system.delay)
        self.delta_T = np.asarray(delta_T, dtype=float)
        self.inputs = inputs
        self.dt = float(dt)

    def loads(self, history, tq: np.ndarray) -> np.ndarray:
        """The upper rotor's load ``f = G(t) x + H(t) u`` at times ``tq`` from the dense history."""
        tq = np.atleast_1d(np.asarray(tq, dtype=float))
        x, u = history(tq), self.inputs(tq)
        if not (self.system.periodic.get("state_map") or self.system.periodic.get("input_map")):
            return x @ self.w.state_map.T + u @ self.w.input_map.T
        G = self.system.block("state_map", tq)
        H = self.system.block("input_map", tq)
        return np.einsum("tij,tj->ti", G, x) + np.einsum("tij,tj->ti", H, u)
