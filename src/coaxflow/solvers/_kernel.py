"""Matrix exponentials of the co-state generator at many spans (shared by the solvers)."""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["Propagator"]


class Propagator:
    """``s ↦ e^{−Λ s}`` for a fixed square ``Λ``, vectorized over spans ``s`` (reverse time).

    Uses the eigendecomposition ``Λ = V diag(μ) V⁻¹`` when ``V`` is well conditioned
    (cond(V) < 1e6) and falls back to ``scipy.linalg.expm`` per span otherwise.
    """

    def __init__(self, generator: np.ndarray):
        self.generator = np.asarray(generator, dtype=float)
        mu, V = np.linalg.eig(self.generator)
        self._eig = None
        if np.linalg.cond(V) < 1e6:
            self._eig = (mu, V, np.linalg.inv(V))

    def __call__(self, s) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if self._eig is not None:
            mu, V, Vi = self._eig
            e = np.exp(-np.multiply.outer(s, mu))  # (ns, nc)
            out = np.einsum("ij,sj,jk->sik", V, e, Vi)
            return np.real_if_close(out, tol=1e6).real
        return np.stack([scipy.linalg.expm(-self.generator * si) for si in s])
