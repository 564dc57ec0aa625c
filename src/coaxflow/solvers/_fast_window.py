r"""The co-state window of the ``fast`` scheme as a quadrature on the grid (eqs. 3.35-3.36).

.. math::

    c(t_m) = e^{-\Lambda\bar d}\,\delta_T + \sum_k W_k\, f_{m-N-e+k}

is the exact integral of the piecewise-cubic interpolant of the stored loads against the kernel
``e^{−Λu} K`` (:mod:`coaxflow.solvers.fast`).  :class:`WindowQuadrature` holds what that takes:
the propagators ``e^{−Λah}`` (contracting), the moments of every interval and stencil, the
standard weights ``W_k`` and, with a fractional delay, the correction of the stencils that reach
across the load's kink at ``d̄``.  Nondimensional time (Ωt) throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import scipy.linalg

from coaxflow.solvers import _fast_kernel as K
from coaxflow.solvers._fast_moments import STENCILS, chain_moments, decay_moments, lagrange

if TYPE_CHECKING:  # pragma: no cover - annotations only
    from coaxflow.solvers._fast_plan import StepGrid

__all__ = ["WindowQuadrature", "WindowMode", "window_mode", "SLIDING_MIN"]

#: Interior windows shorter than this are summed directly (cheaper than the block sums).
SLIDING_MIN = 16

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


@dataclass(frozen=True)
class WindowQuadrature:
    """The window's quadrature on ``grid`` for generator ``Λ`` and forcing ``K`` (see module doc).

    ``prop[a] = e^{−Λah}`` (a = 0..N; diagonal in modal coordinates), ``phi_d = e^{−Λd̄}``,
    ``phi_frac = e^{−Λφh}``, ``JL[q] = h ∫₀¹ e^{−Λhσ} σ^q dσ``; ``mom_k[t, k]`` (full intervals,
    ``× Φ_φ K``) and ``mom_p[t, k]`` (the partial far-end interval, ``× K``) for stencil type ``t``
    and node ``k``, ``core_k``/``core_p`` the same before their factor ``K``; ``weights[k]``, the
    standard weight of node ``m−N−e+k`` (k = 0..N+e), and in modal coordinates ``wcore[k]`` with
    ``weights = wcore K``; ``kappa``: every weight is ``diag(w_k) K`` (the kernel's κ mode).
    """

    grid: StepGrid
    e: int
    Lam: np.ndarray
    Kf: np.ndarray
    prop: np.ndarray
    phi_d: np.ndarray
    phi_frac: np.ndarray
    JL: list
    core_k: np.ndarray
    core_p: np.ndarray
    mom_k: np.ndarray
    mom_p: np.ndarray
    weights: np.ndarray
    wcore: np.ndarray | None
    kappa: bool
    _weights_of: dict = field(default_factory=dict, init=False, repr=False, compare=False)  # node_weight's sums

    @property
    def N(self) -> int:
        return self.grid.N

    @property
    def nc(self) -> int:
        return self.Lam.shape[0]

    @property
    def split(self) -> int:
        """1 when d̄ is a node (the load stencils split there), 0 with a fractional delay."""
        return 1 if self.grid.phi == 0.0 else 0

    @classmethod
    def build(cls, Lam: np.ndarray, Kf: np.ndarray, grid: StepGrid, delay: float, modal: bool) -> "WindowQuadrature":
        """The quadrature for ``Λ``, ``K`` on ``grid`` (``modal``: ``Λ`` is diagonal)."""
        N, phi, h = grid.N, grid.phi, grid.h
        frac = phi > 0.0
        e = 2 if frac else 0
        nc = Lam.shape[0]
        P1, _ = chain_moments(-Lam * h)  # e^{−Λh}
        JL = [h * M for M in decay_moments(Lam * h)]  # h ∫₀¹ e^{−Λhσ} σ^q dσ
        prop = np.empty((N + 1, nc, nc))
        if modal:  # modal coordinates: Λ diagonal, e^{−Λah} exactly diagonal
            mu = np.diag(Lam)
            for a in range(N + 1):
                prop[a] = np.diag(np.exp(-mu * (a * h)))
        else:
            prop[0] = np.eye(nc)
            for a in range(1, N + 1):
                prop[a] = prop[a - 1] @ P1  # contracting products: no growth of round-off
        phi_d = scipy.linalg.expm(-Lam * float(delay))
        phi_frac = scipy.linalg.expm(-Lam * (phi * h)) if frac else np.eye(nc)
        # the moments before their factor K (mom = core K): in modal coordinates they are diagonal
        core_k = np.zeros((len(STENCILS), 4, nc, nc))
        core_p = np.zeros((len(STENCILS), 4, nc, nc))
        if frac:  # partial interval [1−φ, 1] of σ: h∫ e^{−Λ(σ−1+φ)h} σ^q dσ, σ = 1 − φ + φu
            D = decay_moments(Lam * (phi * h))
            JP = [h * phi * sum(math.comb(q, i) * (1 - phi) ** (q - i) * phi**i * D[i] for i in range(q + 1)) for q in range(4)]
        for t, (off, deg) in enumerate(STENCILS):
            coef = lagrange(off, deg)
            for k in range(deg + 1):
                core_k[t, k] = phi_frac @ sum(coef[k, q] * JL[q] for q in range(4))
                if frac:
                    core_p[t, k] = sum(coef[k, q] * JP[q] for q in range(4))
        mom_k, mom_p = core_k @ Kf, core_p @ Kf
        weights, wcore = _standard_weights(N, e, frac, prop, mom_k, mom_p, core_k, core_p, modal)
        # κ mode: in modal coordinates every weight is diag(w_k) K, so the kernel keeps κ_j = K f_j
        # and a window node costs n_c multiply-adds instead of n_c²
        kappa = wcore is not None and _is_diagonal(wcore) and _is_diagonal(phi_d[None])
        return cls(grid=grid, e=e, Lam=Lam, Kf=Kf, prop=prop, phi_d=phi_d, phi_frac=phi_frac, JL=JL, core_k=core_k,
                   core_p=core_p, mom_k=mom_k, mom_p=mom_p, weights=weights, wcore=wcore, kappa=kappa)  # fmt: skip

    def _interval(self, m: int, j: int, node: int) -> tuple[int, int, int] | None:
        """Interval j's part of node ``node``'s weight in ``c(t_m)``: ``(t, k, a)``, the moment
        ``mom_k[t, k]`` after the propagator ``prop[a]``, or ``mom_p[t, k]`` for ``a = −1``."""
        N, e = self.N, self.e
        start, deg = K.load_stencil_general(j, m, N, e, self.split)
        if deg < 0 or not (start <= node <= start + deg):
            return None
        t = K.stencil_type(start - j, deg)
        return t, node - start, (-1 if j < m - N else j - (m - N))

    def node_weight(self, m: int, node: int) -> np.ndarray:
        """Weight matrix of load node ``node`` in ``c(t_m)`` with the actual (transient) stencils.

        Nodes whose intervals take the same moments after the same propagators (most of the
        window, away from its ends) have the same weight, to the bit: it is summed once
        (issue 25: the plan asked for 400 of them, 6 ms)."""
        first = m - self.N - (0 if self.split else 1)
        parts = tuple(p for j in range(max(first, node - 4), min(m - 1, node + 3) + 1) if (p := self._interval(m, j, node)))
        W = self._weights_of.get(parts)
        if W is None:
            W = np.zeros((self.nc, self.nc))
            for t, k, a in parts:
                W += self.mom_p[t, k] if a < 0 else self.prop[a] @ self.mom_k[t, k]
            self._weights_of[parts] = W
        return W.copy()

    def window_weights(self, m: int) -> np.ndarray:
        """Weights of the load nodes ``m−N−e−2 … m`` in ``c(t_m)`` (shape (N+e+3, nc, nc)).

        The direct per-interval sum with the actual stencils, for checks; it leaves out the
        segment-start upgrade at ``m = 1`` (and ``m = N + 1`` when d̄ is a node), which also
        uses ``f'``.
        """
        N, e = self.N, self.e
        lo = m - N - e - 2
        out = np.zeros((N + e + 3, self.nc, self.nc))
        for node in range(lo, m + 1):
            if node >= 0:
                out[node - lo] = self.node_weight(m, node)
        return out

    def kink_windows(self, m_first: int, m_last: int) -> np.ndarray:
        """Ξ_m for m = m_first..m_last: the error of the window's cubic stencils on the load's
        kink ½(t − d̄)₊² (times K), shape (count, nc, nc).

        The load's second derivative jumps at d̄ (which lies inside [t_N, t_{N+1}] when φ > 0).
        With the known jump Δf'', the window of the smooth part f − ½Δf''(t − d̄)₊² is
        fourth-order, and the kink itself is integrated exactly: ``c_m += Ξ_m Δf''`` with
        Ξ_m = Σ_j ∫_j e^{−Λ(t − t_m + d̄)} [q(t) − Σ_k ℓ_k(t) q(t_k)] dt K over the intervals j whose
        stencils reach across d̄ (16-point Gauss–Legendre on each smooth piece; the integrands are
        entire).

        On a piece [a, b] the kernel is factored, ``e^{−Λ(t − t_w)} = e^{−Λ(a − t_w)} e^{−Λ(t − a)}``:
        the first factor takes one value per lag a − t_w (whole steps plus one of a few fractions)
        and the second one set per piece length, so a few hundred exponentials serve all the
        windows where one per Gauss node and window (thousands) were taken before
        (:meth:`kink_windows_reference`, kept for the tests; the two agree to round-off).
        """
        memo: dict[tuple, np.ndarray] = {}  # the exponentials and the pieces' errors, shared by the windows
        return np.stack([self._kink_window(m, memo) for m in range(m_first, m_last + 1)])

    def _kink_pieces(self, m: int):
        """The smooth pieces of window m's kink integrand: ``(j, a, b, stencil nodes)``."""
        N, e, h, phi = self.N, self.e, self.grid.h, self.grid.phi
        db = (N + phi) * h
        tw = m * h - db  # window start
        for j in range(max(m - N - 1, N - 5), min(m - 1, N + 5) + 1):
            start, deg = K.load_stencil_general(j, m, N, e, 0)
            if deg < 0:
                continue
            lo = max(j * h, tw)
            hi = (j + 1) * h
            cuts = [lo] + ([db] if lo < db < hi else []) + [hi]
            for a, b in zip(cuts[:-1], cuts[1:]):
                yield j, a, b, start + np.arange(deg + 1)

    def _kink_error(self, j: int, a: float, b: float, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gauss nodes on [a, b], and weight × (q − its stencil interpolant) there."""
        h, db = self.grid.h, (self.N + self.grid.phi) * self.grid.h
        q = lambda t: 0.5 * np.maximum(t - db, 0.0) ** 2  # noqa: E731
        tg = 0.5 * (b - a) * _GL_X + 0.5 * (b + a)
        wg = 0.5 * (b - a) * _GL_W
        sig = (tg - j * h) / h  # interval coordinate
        deg = nodes.size - 1
        lag = np.ones((deg + 1, tg.size))
        for kk in range(deg + 1):  # Lagrange basis on the stencil nodes (in units of h)
            for ii in range(deg + 1):
                if ii != kk:
                    lag[kk] *= (sig + j - nodes[ii]) / (nodes[kk] - nodes[ii])
        return tg, wg * (q(tg) - q(nodes * h) @ lag)

    def _kink_window(self, m: int, memo: dict) -> np.ndarray:
        h = self.grid.h
        tw = m * h - (self.N + self.grid.phi) * h
        out = np.zeros((self.nc, self.nc))
        for j, a, b, nodes in self._kink_pieces(m):
            piece = ("piece", j, round(a / h, 11), round(b / h, 11), int(nodes[0]), nodes.size)
            if piece not in memo:  # ∫_a^b e^{−Λ(t − a)} err(t) dt by the Gauss rule
                tg, werr = self._kink_error(j, a, b, nodes)
                length = ("nodes", round((b - a) / h, 11))
                if length not in memo:
                    memo[length] = scipy.linalg.expm(-self.Lam[None] * (tg - a)[:, None, None])
                memo[piece] = np.tensordot(werr, memo[length], axes=1) if np.any(werr != 0.0) else None
            if memo[piece] is None:
                continue
            lag = ("lag", round((a - tw) / h, 11))
            if lag not in memo:
                memo[lag] = scipy.linalg.expm(-self.Lam * (a - tw))
            out += memo[lag] @ memo[piece]
        return out @ self.Kf

    def kink_windows_reference(self, m_first: int, m_last: int) -> np.ndarray:
        """:meth:`kink_windows` as it was: one ``e^{−Λ(t_g − t_w)}`` per Gauss node and lag (tests only)."""
        memo: dict[float, np.ndarray] = {}
        out = []
        for m in range(m_first, m_last + 1):
            tw = m * self.grid.h - (self.N + self.grid.phi) * self.grid.h
            acc = np.zeros((self.nc, self.nc))
            for j, a, b, nodes in self._kink_pieces(m):
                tg, werr = self._kink_error(j, a, b, nodes)
                for tt, we in zip(tg, werr):
                    if we != 0.0:
                        key = round((tt - tw) / self.grid.h, 11)
                        if key not in memo:
                            memo[key] = scipy.linalg.expm(-self.Lam * (tt - tw))
                        acc += we * memo[key]
            out.append(acc @ self.Kf)
        return np.stack(out)


def _standard_weights(N, e, frac, prop, mom_k, mom_p, core_k, core_p, modal):
    """The standard weights of the window nodes m−N−e+k (k = 0..N+e), and in modal coordinates
    also their diagonal factors wcore (weights = wcore K) for the κ mode."""
    nc = prop.shape[1]
    weights = np.zeros((N + e + 1, nc, nc))
    wcore = np.zeros((N + e + 1, nc, nc)) if modal else None
    # full interval a: [t_{m−N+a}, t_{m−N+a+1}], stencil s_w … s_w + 3 of type t; node s_w + k gets
    # prop[a] @ mom[t, k], added in the order (a, k) (np.add.at adds in order: the loop's sums to the bit)
    a = np.arange(N)
    s_w = np.minimum(np.maximum(a + e - 1, 0), N + e - 3)
    t = np.array([K.stencil_type(int(sw) - (ai + e), 3) for ai, sw in zip(range(N), s_w)], dtype=np.int64)
    nodes = (s_w[:, None] + np.arange(4)[None, :]).ravel()
    for acc, mom in ((weights, mom_k), (wcore, core_k)):
        if acc is not None and N:
            np.add.at(acc, nodes, (prop[:N, None] @ mom[t]).reshape(-1, nc, nc))
    if frac:  # the partial far-end interval, centred stencil m−N−2 … m−N+1
        t = K.stencil_type(-1, 3)
        for k in range(4):
            weights[k] += mom_p[t, k]
            if wcore is not None:
                wcore[k] += core_p[t, k]
    return weights, wcore


class WindowMode(NamedTuple):
    """How the kernel sums the window: ``mode`` ("direct" or "sliding"), the interior nodes
    ``klo..khi`` whose weight is ``e^{−Λ(k−k_lo)h} X`` (``length`` of them), the block ``block``."""

    mode: str
    klo: int
    khi: int
    length: int
    block: int


def window_mode(quad: WindowQuadrature, window: str) -> WindowMode:
    """The window sum for ``window`` ("auto": sliding block sums for long interiors, "direct",
    "sliding"); ``ValueError`` naming the field if it cannot be used."""
    N, e = quad.N, quad.e
    klo, khi = _interior(quad.weights[: N + e], quad.prop)
    L_w = khi - klo + 1 if khi >= klo else 0
    mode = window
    if window == "auto":
        mode = "sliding" if L_w >= SLIDING_MIN else "direct"
    if mode == "sliding" and L_w < 4:
        raise ValueError(f"window = 'sliding' needs a longer window (interior of {L_w} nodes)")
    if mode not in ("direct", "sliding"):
        raise ValueError(f"window must be 'auto', 'direct' or 'sliding', got {window!r}")
    return WindowMode(mode=mode, klo=klo, khi=khi, length=L_w, block=max(1, L_w // 2))


def _is_diagonal(W: np.ndarray) -> bool:
    """Whether every ``W[k]`` is diagonal (off-diagonal entries ≤ 1e-15 of the largest entry)."""
    off = W.copy()
    idx = np.arange(W.shape[-1])
    off[:, idx, idx] = 0.0
    return bool(np.abs(off).max(initial=0.0) <= 1e-15 * max(1e-300, float(np.abs(W).max(initial=0.0))))


def _interior(W: np.ndarray, prop: np.ndarray) -> tuple[int, int]:
    """The longest run k_lo..k_hi of window nodes with ``W[k] = e^{−Λ(k−k_lo)h} W[k_lo]``."""
    n = W.shape[0]
    best = (0, -1)
    scale = max(1e-300, float(np.abs(W).max()))
    k = 0
    while k < n:
        # the run from k: the first j > k with W[j] ≠ e^{−Λ(j−k)h} W[k], in batches of 4, 8, 16, …
        top, j, step = min(n, k + prop.shape[0]), k + 1, 4
        while j < top:
            hi = min(top, j + step)
            far = np.abs(W[j:hi] - prop[j - k : hi - k] @ W[k]).max(axis=(1, 2)) > 1e-13 * scale
            if far.any():
                j += int(np.argmax(far))
                break
            j, step = hi, 2 * step
        if j - 1 - k > best[1] - best[0]:
            best = (k, j - 1)
        k = j
    return best
