r"""The monodromy operator of a periodic delay system by piecewise Chebyshev collocation (docs/analysis.md §7.2).

The perturbation equation (7.1) is collocated over one period on a mesh of [0, T] given its
history on a mesh of [−d̄, 0]; the discretised monodromy operator's eigenvalues approximate the
Floquet multipliers, which :mod:`coaxflow.analysis.floquet_multipliers` then polishes on Hill's matrix.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from coaxflow.analysis.base import AnalysisError
from coaxflow.analysis.collocation import cheb, history_columns, lagrange_at
from coaxflow.system import DelaySystem

__all__ = ["FLOQUET_PIECE", "DENSE_MAX", "Mesh", "Monodromy", "bandwidth", "monodromy_meshes", "monodromy_entries"]

#: Longest piece (Ωt) of the piecewise Chebyshev meshes of the monodromy discretisation.
FLOQUET_PIECE = 1.25
#: Dense eigenvalues below this size of the discretised operator, Arnoldi (ARPACK) above.
DENSE_MAX = 900


def bandwidth(system: DelaySystem, T: float) -> int:
    """J: the highest harmonic of Ω = 2π/T in the blocks that enter the perturbation dynamics."""
    try:
        return max(max(system.fourier_blocks(nm, T)) for nm in ("A", "A_delay", "E_costate", "state_map"))
    except ValueError as err:
        raise AnalysisError(str(err)) from None


class Mesh:
    """A piecewise Chebyshev mesh: breaks ``b_0 < … < b_P``, degree ``M`` per piece, the extreme
    points ``b_i + (b_{i+1} − b_i)(1 − cos(kπ/M))/2`` as nodes (neighbours share an end node)."""

    def __init__(self, breaks: np.ndarray, M: int):
        self.breaks = np.asarray(breaks, dtype=float)
        self.P = self.breaks.size - 1
        self.M = int(M)
        t, Dm = cheb(self.M)
        self.y = -t  # ascending on [−1, 1]; d/dy = −d/dt
        self.Dy = -Dm
        a, b = self.breaks[:-1], self.breaks[1:]
        self.lengths = b - a
        inner = a[:, None] + self.lengths[:, None] * (self.y[None, 1:] + 1.0) / 2.0
        self.nodes = np.concatenate([self.breaks[:1], inner.ravel()])

    @property
    def size(self) -> int:
        return self.P * self.M + 1

    def weights(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Lagrange weights (len(x), M+1) of the pieces holding ``x``, and their global node indices."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        i = np.clip(np.searchsorted(self.breaks, x, side="right") - 1, 0, self.P - 1)
        a, b = self.breaks[i], self.breaks[i + 1]
        W = lagrange_at(self.y, np.clip(2.0 * (x - a) / (b - a) - 1.0, -1.0, 1.0))
        return W, i[:, None] * self.M + np.arange(self.M + 1)[None, :]


def monodromy_meshes(system: DelaySystem, T: float, M: int, piece: float) -> tuple[Mesh, Mesh]:
    """Solution mesh of [0, T] and history mesh of [−d̄, 0], equal pieces no longer than ``piece``."""
    d = float(system.delay)
    q = max(1, math.ceil(T / piece - 1e-9))
    p = max(1, math.ceil(d / piece - 1e-9))
    return Mesh(np.linspace(0.0, T, q + 1), M), Mesh(np.linspace(-d, 0.0, p + 1), M)


def monodromy_entries(system: DelaySystem, T: float, M: int, piece: float = FLOQUET_PIECE) -> float:
    """Entries of the dense blocks of :class:`Monodromy` at degree ``M``: the collocation matrix
    S and the window's history map Y (the rest is sparse)."""
    sol, hist = monodromy_meshes(system, T, M, piece)
    n, m = system.n_states, history_columns(system).size
    ns = sol.size - 1
    N = n + (hist.size - 1) * m
    return float(ns * n) ** 2 + float(ns * max(system.n_costates, 1)) * N


class Monodromy:
    r"""Chebyshev collocation of the monodromy operator ``U(T)`` of the perturbation equation

        ẋ(t) = A(t)x(t) + A_d(t)x(t−d̄) + E(t) ∫₀^d̄ e^{−Λ(d̄−σ)} K G(t−σ) x(t−σ) dσ      (7.1)

    on its history space (docs/analysis.md §7.2).  The state is ``x(0)`` (all states) and the
    history states (columns of ``A_d`` and ``K G``) at the nodes of a piecewise Chebyshev mesh of
    [−d̄, 0); the solution over [0, T] is a piecewise polynomial on a second mesh, collocated at its
    nodes: ``S Z + R Φ = 0`` for the solution values ``Z`` given the state ``Φ``, the window
    integral by Gauss-Legendre panels that never cross a break of either mesh.  The new state
    ``U Φ`` takes ``x(T)`` and the history ``x(T + θ)`` from the solution where ``T + θ ≥ 0`` and
    from the old history elsewhere: ``U = P_Z(−S⁻¹R) + P_Φ``.  ``R = R_d + E_b Y`` is kept
    factored: ``R_d`` (the derivative at t = 0 and the delayed states, sparse), ``Y`` the window's
    map from the history to the co-states c(t_r) (dense, nc rows per node), ``E_b`` the
    block-diagonal E(t_r).
    """

    def __init__(self, system: DelaySystem, T: float, M: int, piece: float = FLOQUET_PIECE):
        import scipy.sparse as sps

        self.system = system
        self.T = float(T)
        self.M = int(M)
        n = self.n = system.n_states
        d = self.d = float(system.delay)
        cols = self.cols = history_columns(system)
        m = self.m = cols.size
        sol, hist = self.sol, self.hist = monodromy_meshes(system, T, M, piece)
        ns, nh = sol.size - 1, hist.size - 1
        self.N = N = n + nh * m
        NZ = ns * n
        nc = system.n_costates
        S3 = np.zeros((NZ, ns, n))  # columns: the solution node j ≥ 1, state
        R0 = np.zeros((NZ, n))  # x(0), all states
        hr, hc, hv = [], [], []  # the delayed states' history columns (sparse)
        tr = sol.nodes[1:]
        A = system.block("A", tr)
        Ad = system.block("A_delay", tr)[:, :, cols] if m else None
        E = system.block("E_costate", tr)
        I = np.eye(n)
        for r in range(ns):  # x'(t_r) − A(t_r) x(t_r): the piece's differentiation row
            i, k = divmod(r, M)
            D = sol.Dy[k + 1] * (2.0 / sol.lengths[i])
            rows = slice(r * n, (r + 1) * n)
            for kk in range(M + 1):
                j = i * M + kk
                if j == 0:
                    R0[rows] += D[kk] * I
                else:
                    S3[rows, j - 1] += D[kk] * I
            S3[rows, r] -= A[r]

        def hist_col(g):
            return cols if g == nh else n + g * m + np.arange(m)

        def put(rows, mesh, W, idx, blocks):
            """Subtract Σ_k W_k · blocks_k (n × m) at the nodes idx of one piece of ``mesh``."""
            if mesh is hist:
                r_idx = np.arange(rows.start, rows.stop)
                for w_k, g, Bk in zip(W, idx, blocks):
                    hr.append(np.repeat(r_idx, m)), hc.append(np.tile(hist_col(g), n)), hv.append(-(w_k * Bk).ravel())
                return
            for w_k, j, Bk in zip(W, idx, blocks):
                if j == 0:
                    R0[rows][:, cols] -= w_k * Bk
                else:
                    S3[rows, j - 1][:, cols] -= w_k * Bk

        if m and np.any(Ad):
            for r in range(ns):  # − A_d(t_r) x(t_r − d̄)
                td = tr[r] - d
                mesh = sol if td >= 0 else hist
                W, idx = mesh.weights([td])
                put(slice(r * n, (r + 1) * n), mesh, W[0], idx[0], np.broadcast_to(Ad[r], (M + 1, n, m)))
        window = bool(m and nc and np.any(E))
        self.Yh = np.zeros((ns * nc, nh * m)) if window else None  # c(t_r) from the history nodes θ_g < 0
        self.Y0 = np.zeros((ns * nc, m)) if window else None  # … and from x(0)[cols]
        if window:
            self._window(tr, E, put, ns)
            self.EB = sps.block_diag(list(E), format="csr")  # (NZ, ns·nc)
        self.S = S3.reshape(NZ, NZ)
        R0s = sps.coo_matrix(R0)
        cat = lambda xs, dt=float: np.concatenate(xs) if xs else np.zeros(0, dtype=dt)  # noqa: E731
        self.Rd = sps.csr_matrix((np.concatenate([R0s.data, cat(hv)]),
                                  (np.concatenate([R0s.row, cat(hr, int)]), np.concatenate([R0s.col, cat(hc, int)]))),
                                 shape=(NZ, N))  # fmt: skip
        self.window = window
        # the new state: x(T) and the history x(T + θ) at the history nodes θ_g < 0
        rz, cz, vz = [np.arange(n)], [(ns - 1) * n + np.arange(n)], [np.ones(n)]
        rp, cp, vp = [], [], []
        if m:
            taus = hist.nodes[:-1] + T
            for g, tau in enumerate(taus):
                rows = n + g * m + np.arange(m)
                if tau >= 0:
                    W, idx = sol.weights([tau])
                    for w_k, j in zip(W[0], idx[0]):
                        if w_k == 0.0:
                            continue
                        if j == 0:
                            rp.append(rows), cp.append(cols), vp.append(np.full(m, w_k))
                        else:
                            rz.append(rows), cz.append((j - 1) * n + cols), vz.append(np.full(m, w_k))
                else:
                    W, idx = hist.weights([tau])
                    for w_k, gg in zip(W[0], idx[0]):
                        if w_k == 0.0:
                            continue
                        c = cols if gg == nh else n + gg * m + np.arange(m)
                        rp.append(rows), cp.append(c), vp.append(np.full(m, w_k))
        self.PZ = sps.csr_matrix((cat(vz), (cat(rz, int), cat(cz, int))), shape=(N, NZ))
        self.PP = sps.csr_matrix((cat(vp), (cat(rp, int), cat(cp, int))), shape=(N, N))

    def _window(self, tr, E, put, ns):
        """− E(t_r) ∫_{t_r−d̄}^{t_r} e^{−Λ(d̄−t_r+τ)} K G(τ) x(τ) dτ, panel by panel (τ = t_r − σ)."""
        system, d, n, M, cols = self.system, self.d, self.n, self.M, self.cols
        nc = system.n_costates
        window = system.window
        Kf = window.forcing
        rate = max(1.0, window.spectral_radius, bandwidth(system, self.T) * 2.0 * math.pi / self.T)
        gx, gw = np.polynomial.legendre.leggauss(int(math.ceil((M + 1) / 2)) + 10)
        for r in range(ns):
            if not np.any(E[r]):
                continue
            t = tr[r]
            rows = slice(r * n, (r + 1) * n)
            for mesh, lo, hi in ((self.hist, t - d, min(t, 0.0)), (self.sol, max(t - d, 0.0), t)):
                if hi <= lo:
                    continue
                b = mesh.breaks
                br = np.unique(np.concatenate([[lo, hi], b[(b > lo) & (b < hi)]]))
                for a, c in zip(br[:-1], br[1:]):
                    e = np.linspace(a, c, max(1, int(math.ceil(rate * (c - a) / 4.0))) + 1)
                    half = (e[1:] - e[:-1])[:, None] / 2.0
                    taus = ((e[:-1, None] + e[1:, None]) / 2.0 + half * gx[None, :]).ravel()
                    wts = (half * gw[None, :]).ravel()
                    u = d - t + taus
                    eu = window.propagate(u)  # e^{−Λu} at every quadrature lag
                    G = system.block("state_map", taus)[:, :, cols]
                    kern = wts[:, None, None] * (eu @ (Kf[None] @ G))  # (nq, nc, m)
                    W, idx = mesh.weights(np.clip(taus, a, c))
                    C = np.einsum("qk,qam->kam", W, kern)  # (M+1, nc, m): this piece's nodes
                    if mesh is self.hist:  # kept in co-state space: Y, applied with E(t_r) later
                        Yr = slice(r * nc, (r + 1) * nc)
                        for g, Cg in zip(idx[0], C):
                            if g == self.hist.size - 1:
                                self.Y0[Yr] -= Cg
                            else:
                                self.Yh[Yr, g * self.m : (g + 1) * self.m] -= Cg
                    else:
                        put(rows, mesh, np.ones(M + 1), idx[0], np.einsum("na,kam->knm", E[r], C))

    def eigenvalues(self, k: int, seed: int = 0) -> np.ndarray:
        """The ``k`` multipliers of largest modulus (all of them for small operators)."""
        import scipy.sparse.linalg as spla

        try:
            lu = scipy.linalg.lu_factor(self.S, check_finite=True)
        except (ValueError, np.linalg.LinAlgError) as err:
            raise AnalysisError(f"Floquet collocation: the collocation matrix is not usable ({err})") from None
        if np.any(np.diag(lu[0]) == 0) or not np.all(np.isfinite(lu[0])):
            raise AnalysisError("Floquet collocation: the collocation matrix is singular")
        if self.N <= DENSE_MAX or k >= self.N - 2:
            R = self.Rd.toarray()
            if self.window:
                R[:, self.n :] += self.EB @ self.Yh
                R[:, self.cols] += self.EB @ self.Y0
            U = self.PZ @ (-scipy.linalg.lu_solve(lu, R)) + self.PP.toarray()
            if not np.all(np.isfinite(U)):
                raise AnalysisError("Floquet collocation: the discretised monodromy operator is not finite")
            ev = np.linalg.eigvals(U)
        else:
            Rd, PZ, PP, n, cols, window = self.Rd, self.PZ, self.PP, self.n, self.cols, self.window
            EB, Yh, Y0 = (self.EB, self.Yh, self.Y0) if window else (None, None, None)

            def apply(v):
                rv = Rd @ v
                if window:
                    rv = rv + EB @ (Yh @ v[n:] + Y0 @ v[cols])
                return PZ @ (-scipy.linalg.lu_solve(lu, rv)) + PP @ v

            op = spla.LinearOperator((self.N, self.N), matvec=apply, dtype=float)
            v0 = np.random.default_rng(1234 + seed).standard_normal(self.N)
            ncv = min(self.N - 1, max(2 * k + 1, 40))
            try:
                ev = spla.eigs(op, k=k, which="LM", v0=v0, ncv=ncv, tol=1e-12, maxiter=20 * self.N, return_eigenvectors=False)
            except spla.ArpackNoConvergence as err:
                raise AnalysisError(f"Floquet multipliers: Arnoldi did not converge ({len(err.eigenvalues)} of {k})") from None
        if not np.all(np.isfinite(ev)):
            raise AnalysisError("Floquet collocation: non-finite multipliers")
        return ev[np.argsort(-np.abs(ev), kind="stable")][:k]


