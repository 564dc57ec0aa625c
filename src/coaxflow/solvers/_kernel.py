"""Matrix exponentials of the co-state generator at many spans (shared by the solvers)."""

from __future__ import annotations

import numpy as np

from coaxflow.costate import CostateModes, decay_matrices

__all__ = ["Propagator"]


class Propagator:
    """``s ↦ e^{−Λ s}`` for a fixed square ``Λ``, vectorized over spans ``s`` (reverse time, Ωt).

    In Λ's modal form when its eigenvectors pass the co-state window's modal rule
    (:meth:`coaxflow.costate.CostateModes.of`: unit-column cond(V) ≤ 1e8, real or complex modes),
    else by ``scipy.linalg.expm`` per span; the result is real, shape (ns, nc, nc).
    """

    def __init__(self, generator: np.ndarray):
        self.generator = np.asarray(generator, dtype=float)
        self.modes = CostateModes.of(self.generator)

    def __call__(self, s) -> np.ndarray:
        return decay_matrices(self.generator, s, self.modes)
