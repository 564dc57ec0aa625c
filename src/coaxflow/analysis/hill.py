r"""Hill's matrix: the harmonic-balance characteristic matrix of a periodic delay system (docs/analysis.md §7.3).

For ``x = e^{st} Σ_k P_k e^{ikΩt}`` the perturbation equation (7.1) holds when Hill's matrix
(eq. 7.4) is singular; Newton's method on it polishes the collocated Floquet multipliers.  The
window enters through the co-state window's transform at ``s + ikΩ``
(:class:`~coaxflow.costate.CostateWindow`), in modal form or by its block exponential.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from coaxflow.analysis.base import AnalysisError
from coaxflow.system import DelaySystem

__all__ = ["Hill", "HillFailure", "HILL_MAX_FILL", "check_hill_size", "block_toeplitz"]

#: Largest estimated fill (complex entries) of the sparse LU of Hill's matrix.
HILL_MAX_FILL = 4.0e7


def check_hill_size(system: DelaySystem, K: int, J: int) -> None:
    """Refuse a Hill matrix whose LU would not fit: (2K+1)n rows, coupling 4J+1 harmonics wide."""
    n = system.n_states
    rows = (2 * K + 1) * n
    fill = float(rows) * min(rows, (4 * J + 1) * n)
    if fill > HILL_MAX_FILL:
        raise AnalysisError(
            f"Floquet multipliers: Hill's matrix at |k| ≤ {K} ({rows} rows, harmonics up to {J} of the period) "
            f"would need about {fill:.3g} entries in its factors (limit {HILL_MAX_FILL:.3g}); "
            "use fewer inflow harmonics or states"
        )


def block_toeplitz(blocks: dict, shape: tuple[int, int], K: int):
    """Block Toeplitz matrix 𝒯(X) (CSR, complex) of harmonics ``{j: X_j}`` truncated at ``|k| ≤ K``.

    Block row ``k`` and column ``m`` (both from −K to K) hold ``X_{k−m}``: the harmonic ``k`` of
    ``X(t) y(t)`` for ``y = Σ_m Y_m e^{imΩt}`` (docs/analysis.md eq. 7.4).
    """
    import scipy.sparse as sps

    r, c = shape
    nk = 2 * int(K) + 1
    rows, cols, vals = [], [], []
    for j, X in blocks.items():
        nz = np.nonzero(X)
        for a in range(max(0, j), min(nk, nk + j)):  # block row k = a − K, column m = k − j
            rows.append(nz[0] + a * r)
            cols.append(nz[1] + (a - j) * c)
            vals.append(X[nz])
    if not rows:
        return sps.csr_matrix((nk * r, nk * c), dtype=complex)
    return sps.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(nk * r, nk * c), dtype=complex)  # fmt: skip


class HillFailure(ArithmeticError):
    """Newton's method on Hill's matrix failed (caught and reported by the Floquet analysis)."""


class Hill:
    r"""Hill's characteristic matrix of the periodic delay system, truncated at ``|k| ≤ K``.

    For ``x = e^{st} Σ_k P_k e^{ikΩt}`` (Ω = 2π/T), eq. (7.1) holds when (docs/analysis.md eq. 7.4)

        Δ_H(s) = diag((s + ikΩ)I) − 𝒯(A) − 𝒯(A_d) diag(e^{−(s+ikΩ)d̄}) − 𝒯(E) diag(W(s+ikΩ)K) 𝒯(G)

    is singular, with 𝒯(X) the block Toeplitz matrix of the harmonics of X(t) and W the window
    transform (eq. 1.3).  For constant coefficients it is block diagonal, ``Δ(s + ikΩ)``.
    """

    def __init__(self, system: DelaySystem, T: float, K: int):
        import scipy.sparse as sps

        self.system, self.T, self.K = system, float(T), int(K)
        self.Om = 2.0 * math.pi / self.T
        self.d = float(system.delay)
        n, nc = system.n_states, system.n_costates
        self.n, self.nc = n, nc
        self.ks = np.arange(-self.K, self.K + 1)
        nk = self.ks.size
        self.N = nk * n
        self.TA = self._toeplitz(system.fourier_blocks("A", T), (n, n))
        self.TAd = self._toeplitz(system.fourier_blocks("A_delay", T), (n, n))
        TE = self._toeplitz(system.fourier_blocks("E_costate", T), (n, nc))
        TG = self._toeplitz(system.fourier_blocks("state_map", T), (nc, n))
        self.window = bool(nc and TE.nnz and TG.nnz)
        Kf = system.window.forcing
        self.modes = system.window.modes if nc else None
        self.modal = self.modes is not None
        if self.window and self.modal:
            V = self.modes.vectors
            self.EV = (TE @ sps.block_diag([V] * nk, format="csr")).tocsr()
            self.VKG = (sps.block_diag([np.linalg.solve(V, Kf)] * nk, format="csr") @ TG).tocsr()
        elif self.window:
            self.TE, self.TKG = TE, (sps.block_diag([Kf] * nk, format="csr") @ TG).tocsr()
        self.I = sps.identity(self.N, dtype=complex, format="csr")

    def _toeplitz(self, blocks: dict, shape):
        return block_toeplitz(blocks, shape, self.K)

    def _parts(self, s: complex, derivative: bool):
        import scipy.sparse as sps

        sk = complex(s) + 1j * self.ks * self.Om
        ed = sps.diags(np.repeat(np.exp(-sk * self.d), self.n))
        D = sps.diags(np.repeat(sk, self.n)) - self.TA - self.TAd @ ed
        dD = self.I + self.d * (self.TAd @ ed) if derivative else None
        if self.window and self.modal:
            phi, dphi = self.modes.window_factors(sk, self.d)
            D = D - self.EV @ sps.diags(phi.ravel()) @ self.VKG
            if derivative:
                dD = dD - self.EV @ sps.diags(dphi.ravel()) @ self.VKG
        elif self.window:
            Ws = [self.system.window.block_transform(z, self.d) for z in sk]
            D = D - self.TE @ sps.block_diag([w for w, _ in Ws], format="csr") @ self.TKG
            if derivative:
                dD = dD - self.TE @ sps.block_diag([w for _, w in Ws], format="csr") @ self.TKG
        return D, dD

    def matrix(self, s: complex):
        """``Δ_H(s)`` (CSC), docs/analysis.md eq. 7.4."""
        return self._parts(s, False)[0].tocsc()

    def matrix_and_derivative(self, s: complex):
        """``Δ_H(s)`` (CSC) and ``Δ_H'(s)`` (CSR), docs/analysis.md eqs. 7.4-7.5."""
        D, dD = self._parts(s, True)
        return D.tocsc(), dD.tocsr()

    def _lu(self, s: complex):
        """LU of ``Δ_H(s)`` (and ``Δ_H(s)``, ``Δ_H'(s)``); at an exactly singular matrix (``s`` a
        root to the last bit) the point is moved by 1e-11 relative, which Newton then undoes."""
        import scipy.sparse.linalg as spla

        for k in range(4):
            D, dD = self.matrix_and_derivative(s)
            if not (np.all(np.isfinite(D.data)) and np.all(np.isfinite(dD.data))):
                raise HillFailure("non-finite Hill matrix")
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    return spla.splu(D), D, dD
            except RuntimeError:  # exactly singular
                s = s + 1e-11 * (1 + 1j) * max(1.0, abs(s)) * 10**k
        raise HillFailure("Hill's matrix is singular at every point tried")

    def newton(self, s0: complex, v0: np.ndarray | None = None, *, tol: float = 1e-13, maxit: int = 30,
               reach: float | None = None) -> tuple[complex, np.ndarray, int]:
        """Nonlinear inverse iteration on ``Δ_H(s) v = 0`` from ``s0``: ``Δ_H(s_k) x = Δ_H'(s_k) v_k``,
        ``s_{k+1} = s_k − (u*v_k)/(u*x)``, ``v_{k+1} = x/‖x‖`` (quadratic for a simple root)."""
        s = complex(s0)
        reach = 0.25 * self.Om if reach is None else reach
        lu, _, dD = self._lu(s)
        if v0 is None:
            v = lu.solve(np.random.default_rng(7).standard_normal(self.N) + 0j)
            v = lu.solve(v / np.linalg.norm(v))
        else:
            v = np.asarray(v0, dtype=complex)
        v = v / np.linalg.norm(v)
        u = v.copy()
        for it in range(1, maxit + 1):
            x = lu.solve(dD @ v)
            den = np.vdot(u, x)
            if not np.isfinite(den) or den == 0:
                raise HillFailure("zero or non-finite Newton denominator")
            step = np.vdot(u, v) / den
            s = s - step
            v = x / np.linalg.norm(x)
            if abs(s - s0) > reach:
                raise HillFailure(f"wandered from {s0:.6g} to {s:.6g}")
            if abs(step) <= tol * max(1.0, abs(s)):
                return s, v, it
            lu, _, dD = self._lu(s)
        raise HillFailure(f"no convergence in {maxit} steps (last step {abs(step):.2e})")

    def blocks(self, v: np.ndarray) -> np.ndarray:
        return np.asarray(v).reshape(self.ks.size, self.n)

    def left(self, s: complex) -> tuple[np.ndarray, float]:
        """Left null vector of ``Δ_H(s)`` by two inverse iterations, and the residual of the right one."""
        lu, D, _ = self._lu(s)
        w = lu.solve(np.random.default_rng(11).standard_normal(self.N) + 0j, trans="H")
        w = lu.solve(w / np.linalg.norm(w), trans="H")
        return w / np.linalg.norm(w), float(abs(D).sum(axis=1).max())


