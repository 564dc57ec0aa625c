"""The raw result of a solver: signals on the time grid (before labelling into a Dataset)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Trajectory"]


@dataclass(frozen=True)
class Trajectory:
    """Signals of a :class:`~coaxflow.system.DelaySystem` on the grid ``t`` (nondimensional Ωt).

    ``x`` (nt, n) states; ``x_delay`` (nt, n) = x(t − d̄); ``costate`` (nt, nc) = δ(t − d̄ | t);
    ``terminal`` (nc,) = δ_T; ``u`` (nt, p) inputs (rad); ``xdot`` (nt, n) state derivatives
    (used for dense Hermite interpolation of the history, may be ``None``).
    """

    t: np.ndarray
    x: np.ndarray
    x_delay: np.ndarray
    costate: np.ndarray
    terminal: np.ndarray
    u: np.ndarray
    method: str
    xdot: np.ndarray | None = None

    def output(self, system, name: str) -> np.ndarray:
        """Evaluate one of the system's linear outputs over the grid, shape (nt, ny)."""
        return system.evaluate_output(name, self.x, self.x_delay, self.costate, self.terminal, self.u, t=self.t)
