r"""How many characteristic roots lie right of a vertical line: the argument principle (docs/analysis.md §2.4).

Write ``Δ(s) = ((s+α)I − A)(I − X(s))`` with ``X = ((s+α)I − A)⁻¹(A_d e^{−sd̄} + E W(s) K G + αI)``
and α chosen so that ``(s+α)I − A`` has no zero in ``Re s ≥ σ``.  Then the roots of ``Δ`` right of
the line are the zeros of ``g = det(I − X)``, which tends to 1 as ``|s| → ∞`` there, so

.. math::

    Z = -\frac{1}{\pi}\,\Delta_{y:0\to\infty} \arg g(\sigma + iy)              \qquad (2.5)

(conjugate symmetry).  Where a bound ``ρ(y) ≥ ‖X‖`` (eq. 2.7, sampled on a fine grid and bounded
in closed form far out) is ≤ 1/2, the eigenvalues of ``I − X`` stay in the right half-plane, so the
phase change over such a stretch (and over the whole tail) follows from its end points; elsewhere
the phase is tracked adaptively.  Independent of the discretised generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from coaxflow.analysis.base import AnalysisError, as_system
from coaxflow.analysis.characteristic import Characteristic
from coaxflow.system import DelaySystem

__all__ = ["RootCount", "RootCounter", "count_roots", "unstable_root_count"]

#: The perturbation bound that makes a stretch of the line safe: ‖X‖ ≤ 1/2 (eq. 2.7).
SAFE_BOUND = 0.5
#: Bytes of one stack of n × n complex matrices, one per point of the line, taken at once (113
#: points at n = 12, 8 at n = 44): such stacks are reused from the heap, where 500 points at once
#: (1.1 MB at n = 12) were fresh mappings each, whose page faults cost as much as the arithmetic
#: (issue 25).
BLOCK_BYTES = 2**18


@dataclass(frozen=True)
class RootCount:
    """Number of characteristic roots with ``Re s > sigma`` (with multiplicity, conjugates twice)."""

    count: int
    sigma: float
    tail: float  # frequency beyond which the perturbation bound holds
    evaluations: int


class RootCounter:
    r"""The argument-principle count of the roots of one system right of ``Re s = σ`` (eq. 2.5).

    Parameters
    ----------
    system : DelaySystem
        A constant-coefficient system.
    sigma : float
        The line ``Re s = σ`` (per unit Ωt).
    max_evaluations : int
        Most evaluations of the bound, of ``g`` and of the eigenvalue phase together; beyond it
        :class:`AnalysisError` (the certificate is not available).

    The steps, each a method: the bound ``ρ(y)`` (:meth:`bound`, eq. 2.7) and its closed form far
    out (:meth:`far_bound`, :meth:`far`), the grid along the line (:meth:`grid`), ``g``
    (:meth:`g`), the continuous phase where the bound holds (:meth:`eig_phase`), the adaptive
    phase tracking elsewhere (:meth:`tracked`), the sweep (:meth:`phase_change`) and the count
    (:meth:`count`).
    """

    def __init__(self, system: DelaySystem, sigma: float = 0.0, *, max_evaluations: int = 200_000):
        ch = self.ch = Characteristic(system)
        self.sigma = float(sigma)
        self.max_evaluations = int(max_evaluations)
        self.evaluations = 0
        n = ch.n
        if n == 0:
            return
        sigma = self.sigma
        self.eigA = np.linalg.eigvals(ch.A)
        self.alpha = max(0.0, float(np.max(self.eigA.real)) - sigma) + 1.0
        self.I = np.eye(n)
        self.decay = math.exp(-sigma * ch.d)
        # bounds in a diagonally balanced basis (a similarity: the spectrum of X does not change)
        probe = np.abs(ch.A) + np.abs(ch.Ad) + np.abs(ch.E) @ np.abs(ch.KG) + np.eye(n)
        _, (tvec, _) = scipy.linalg.matrix_balance(probe, permute=False, separate=True)
        T = np.asarray(tvec, dtype=float)
        self.Ab = ch.A * T[None, :] / T[:, None]
        self.Adb = ch.Ad * T[None, :] / T[:, None]
        self.Eb = ch.E / T[:, None]
        self.KGb = ch.KG * T[None, :]
        self.PKGb = (ch.costate.decay(ch.d) @ ch.KG) * T[None, :] if ch.nc else self.KGb
        self.Inc = np.eye(ch.nc)
        self.window = bool(ch.nc and np.any(self.Eb != 0))
        norm = lambda M: float(np.linalg.norm(M, 2)) if M.size else 0.0  # noqa: E731
        self.nA, self.nAd, self.nE = norm(self.Ab), norm(self.Adb), norm(self.Eb)
        self.nKG, self.nPKG, self.nL = norm(self.KGb), norm(self.PKGb), norm(ch.Lam)

    def _spend(self, k: int = 1) -> None:
        self.evaluations += k
        if self.evaluations > self.max_evaluations:
            raise AnalysisError(
                f"argument-principle count at Re s = {self.sigma:g}: more than {self.max_evaluations} evaluations needed; "
                "the certificate is not available for this system"
            )

    def bound(self, y) -> np.ndarray:
        """``‖X(σ+iy)‖ ≤ ‖R A_d‖e^{−σd̄} + ‖R E (Λ−s)⁻¹KG‖e^{−σd̄} + ‖R E (Λ−s)⁻¹e^{−Λd̄}KG‖ + α‖R‖``
        with ``R = ((s+α)I − A)⁻¹`` and ``W(s)KG = (Λ − sI)⁻¹(e^{−sd̄} − e^{−Λd̄})KG`` (eq. 2.7): the
        only fast factor along the line, ``e^{−iyd̄}``, enters through its modulus.  Vectorised in ``y``."""
        y = np.asarray(y, dtype=float)
        self._spend(y.size)
        try:
            terms = self._terms(y)
        except np.linalg.LinAlgError:
            return np.full(y.shape, np.inf)
        return self._combine(terms, _spectral_norms)

    def safe(self, y) -> np.ndarray:
        """``bound(y) <= SAFE_BOUND``, the same mask for less (issue 25: the SVDs were 85 % of the
        sweep's cost).  Each 2-norm is bracketed first, by the largest column and ``‖M‖_F``, then
        where that leaves the bound open by ``‖uᴴM‖/‖u‖`` with ``u = M e_j`` (``e_j`` the largest
        column) and ``‖MᴴM‖_F^{1/2}``; only where the bound's brackets still straddle the limit
        (by more than a relative 1e-9, far above their round-off) are the singular values
        computed, as :meth:`bound` computes them.  The points are taken a few at a time (:data:`BLOCK_BYTES`)
        (each matrix is computed on its own either way)."""
        y = np.asarray(y, dtype=float)
        self._spend(y.size)
        out = np.zeros(y.shape, dtype=bool)
        block = self._block()
        for a in range(0, y.size, block):
            part = self._safe_block(y[a : a + block])
            if part is None:  # a singular resolvent: unsafe everywhere, as bound() says then
                return np.zeros(y.shape, dtype=bool)
            out[a : a + block] = part
        return out

    def _block(self) -> int:
        """Points per stack (:data:`BLOCK_BYTES`)."""
        return max(4, BLOCK_BYTES // (16 * self.ch.n**2))

    def _safe_block(self, y: np.ndarray) -> np.ndarray | None:
        try:
            terms = self._terms(y)  # bound()'s matrices: the brackets' only error is their own round-off
        except np.linalg.LinAlgError:
            return None
        out = np.zeros(y.shape, dtype=bool)
        open_ = np.arange(y.size)
        with np.errstate(all="ignore"):  # an overflow leaves a bracket non-finite: open, decided below
            cols = [np.sum(M.real**2 + M.imag**2, axis=1) for M in terms]  # ‖M e_j‖²: the largest column and ‖M‖_F
            stages = [(cols, _largest_column, _frobenius_of_columns), (terms, _lower_norms, _schatten4_norms)]
            for mats, lower, upper in stages:
                part = [M[open_] for M in mats] if open_.size < y.size else mats
                unsafe = self._combine(part, lower) * (1.0 - 1e-9) > SAFE_BOUND
                held = self._combine(part, upper) * (1.0 + 1e-9) <= SAFE_BOUND
                out[open_[held]] = True
                open_ = open_[~(held | unsafe)]
                if not open_.size:
                    return out
        try:
            out[open_] = self._combine([M[open_] for M in terms], _spectral_norms) <= SAFE_BOUND
        except np.linalg.LinAlgError:
            return None
        return out

    def _terms(self, y: np.ndarray) -> list[np.ndarray]:
        """The stacks ``R A_d``, ``R`` (and ``R E (Λ−s)⁻¹KG``, ``R E (Λ−s)⁻¹e^{−Λd̄}KG``) of :meth:`bound`."""
        s = self.sigma + 1j * y
        R = np.linalg.inv((s + self.alpha)[:, None, None] * self.I[None] - self.Ab[None])
        terms = [R @ self.Adb[None], R]
        if self.window:
            RE = R @ self.Eb[None] @ np.linalg.inv(self.ch.Lam[None] - s[:, None, None] * self.Inc[None])
            terms += [RE @ self.KGb[None], RE @ self.PKGb[None]]
        return terms

    def _combine(self, terms: list, norm) -> np.ndarray:
        """The bound of eq. 2.7 from ``norm`` of each of :meth:`_terms` (in :meth:`bound`'s order)."""
        bound = norm(terms[0]) * self.decay + self.alpha * norm(terms[1])
        if self.window:
            bound = bound + norm(terms[2]) * self.decay + norm(terms[3])
        return np.where(np.isfinite(bound), bound, np.inf)

    def far_bound(self, r: float) -> float:
        """The bound for ``|s| ≥ r`` in closed form: ``‖R‖ ≤ 1/(|s+α| − ‖A‖)``, ``‖(Λ−s)⁻¹‖ ≤ 1/(|s| − ‖Λ‖)``."""
        sigma, alpha = self.sigma, self.alpha
        ra, rl = r - abs(sigma + alpha) - self.nA, r - abs(sigma) - self.nL
        if ra <= 0 or (self.window and rl <= 0):
            return math.inf
        return (self.nAd * self.decay + alpha + (self.nE * (self.nKG * self.decay + self.nPKG) / rl if self.window else 0.0)) / ra

    def far(self) -> float:
        """A frequency beyond which :meth:`far_bound` is at most :data:`SAFE_BOUND`."""
        far = max(2.0, 2.0 * (self.nA + self.nL + abs(self.sigma) + self.alpha))
        while self.far_bound(far) > SAFE_BOUND:
            far *= 2.0
        return far

    def grid(self) -> np.ndarray:
        """The sample frequencies ``y ≥ 0``: uniform on [0, 1], geometric on [1, :meth:`far`]."""
        far = self.far()
        return np.concatenate([np.linspace(0.0, 1.0, 101), np.geomspace(1.0, far, max(200, int(300 * math.log10(far))))[1:]])

    def g(self, y, *, spend: int | None = None) -> np.ndarray:
        """``g = det Δ(s) / det((s+α)I − A)`` at ``s = σ + iy`` for an array of ``y`` (``spend``:
        the evaluations to count, if not ``y.size``)."""
        y = np.asarray(y, dtype=float)
        self._spend(y.size if spend is None else spend)
        s = self.sigma + 1j * y
        sn, ln = np.empty(y.shape, dtype=complex), np.empty(y.shape)
        block = self._block()
        for a in range(0, y.size, block):  # small stacks: they stay in the cache (each determinant on its own)
            sn[a : a + block], ln[a : a + block] = np.linalg.slogdet(self.ch.matrices(s[a : a + block]))
        if np.any(sn == 0) or not np.all(np.isfinite(ln)):
            k = int(np.flatnonzero((sn == 0) | ~np.isfinite(ln))[0])
            raise AnalysisError(f"a characteristic root lies on the line Re s = {self.sigma:g} (at Im s ≈ {y[k]:.6g})")
        den = np.sum(np.log(s[:, None] + self.alpha - self.eigA[None, :]), axis=1)  # det((s+α)I − A) from eig(A)
        return sn * np.exp((ln - den.real) - 1j * den.imag)

    def eig_phase(self, y: float) -> float:
        """Σ Arg eig(I − X(σ+iy)): the continuous phase of g where ‖X‖ < 1."""
        self._spend()
        s = complex(self.sigma, y)
        lam = np.linalg.eigvals(np.linalg.solve((s + self.alpha) * self.I - self.ch.A, self.ch.matrix(s)))
        return float(np.sum(np.angle(lam)))

    def tracked(self, a: np.ndarray, b: np.ndarray) -> float:
        """Phase change of g over the intervals [a_k, b_k], by adaptive bisection in batches.

        Adjacent pieces share an end: g is evaluated once per distinct point (each value is that
        point's own, so the same numbers; counted as the two evaluations of before)."""
        ends, where = np.unique(np.concatenate([a, b]), return_inverse=True)
        try:
            g_ends = self.g(ends, spend=a.size + b.size)
        except AnalysisError:  # a root on the line: named as the evaluation in order names it
            self.evaluations -= a.size + b.size
            ga, gb = self.g(a), self.g(b)
        else:
            ga, gb = g_ends[where[: a.size]], g_ends[where[a.size :]]
        total = 0.0
        for _ in range(60):
            if a.size == 0:
                return total
            m = 0.5 * (a + b)
            gm = self.g(m)
            left, right, whole = np.angle(gm / ga), np.angle(gb / gm), np.angle(gb / ga)
            bad = (np.abs(left) > 0.4) | (np.abs(right) > 0.4) | (np.abs(left + right - whole) > 0.02)
            total += float(np.sum((left + right)[~bad]))
            a, b, ga, gb, m, gm = a[bad], b[bad], ga[bad], gb[bad], m[bad], gm[bad]
            a, b = np.concatenate([a, m]), np.concatenate([m, b])
            ga, gb = np.concatenate([ga, gm]), np.concatenate([gm, gb])
        raise AnalysisError(f"argument-principle count at Re s = {self.sigma:g}: the phase did not resolve (a root very near the line?)")

    def phase_change(self, ys: np.ndarray, safe: np.ndarray) -> float:
        """``Δ arg g`` along the line from ``y = 0`` to infinity: end-point phases over the stretches
        where the bound holds (``safe``), tracked phases over the others, the tail from its start."""
        step0 = math.pi / self.ch.d
        total = 0.0
        lo: list[int] = []  # the stretches [ys[i], ys[i+1]] to track
        i = 0
        tail = False
        while i < ys.size - 1:
            if safe[i]:
                j = i
                while j + 1 < ys.size and safe[j + 1]:
                    j += 1
                if j == ys.size - 1:  # the tail: the phase of g goes to 0 at infinity
                    total += -self.eig_phase(float(ys[i]))
                    tail = True
                    break
                if j > i:
                    total += self.eig_phase(float(ys[j])) - self.eig_phase(float(ys[i]))
                    i = j
                    continue
            # [ys[i], ys[i+1]] has an end point where the bound does not hold: track it
            lo.append(i)
            i += 1
        if not tail:
            raise AnalysisError(f"argument-principle count at Re s = {self.sigma:g}: the perturbation bound never held")
        if lo:
            idx = np.asarray(lo)
            total += self.tracked(*_subdivide(ys[idx], ys[idx + 1], step0))
        return total

    def count(self) -> RootCount:
        """The number of roots right of the line (eq. 2.5), which must come out whole."""
        if self.ch.n == 0:
            return RootCount(0, self.sigma, 0.0, 0)
        ys = self.grid()
        safe = self.safe(ys)
        z = -self.phase_change(ys, safe) / math.pi
        zr = round(z)
        if abs(z - zr) > 0.05 or zr < 0:
            raise AnalysisError(f"argument-principle count at Re s = {self.sigma:g} did not come out whole ({z:.3f})")
        Y = float(ys[np.flatnonzero(~safe)[-1] + 1]) if np.any(~safe) else 0.0
        return RootCount(int(zr), self.sigma, Y, self.evaluations)


def _subdivide(a: np.ndarray, b: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The pieces of the intervals [a_k, b_k] cut evenly into ⌈(b_k − a_k)/step⌉ (at least one):
    their left and right ends, in order.  The points are ``np.linspace(a_k, b_k, m_k + 1)``'s to
    the bit (j·h_k + a_k, the last b_k), built at once instead of one call per interval."""
    m = np.maximum(1, np.ceil((b - a) / step).astype(np.int64))  # pieces per interval
    start = np.concatenate([[0], np.cumsum(m + 1)[:-1]])
    k = np.arange(int(np.sum(m + 1)), dtype=float) - np.repeat(start, m + 1)
    delta = b - a
    h = delta / m
    zero = np.repeat(h == 0, m + 1)  # linspace's denormal case: (j/m)·Δ
    y = np.where(zero, k / np.repeat(m, m + 1) * np.repeat(delta, m + 1), k * np.repeat(h, m + 1)) + np.repeat(a, m + 1)
    last = start + m
    y[last] = b
    first = np.ones(y.size, dtype=bool)
    first[last] = False
    after = np.ones(y.size, dtype=bool)
    after[start] = False
    return y[first], y[after]


def _spectral_norms(M: np.ndarray) -> np.ndarray:
    """The 2-norm of each matrix of a stack (its largest singular value)."""
    return np.linalg.norm(M, 2, axis=(1, 2))


def _lower_norms(M: np.ndarray) -> np.ndarray:
    """``‖uᴴM‖/‖u‖ ≤ ‖M‖₂`` with ``u = M e_j``, ``e_j`` the largest column, for each matrix of a
    stack (0 for a zero matrix)."""
    j = np.argmax(np.sum(M.real**2 + M.imag**2, axis=1), axis=1)
    u = np.take_along_axis(M, j[:, None, None], axis=2)[:, :, 0]
    nu = np.linalg.norm(u, axis=1)
    return np.where(nu > 0, np.linalg.norm((np.conj(u)[:, None, :] @ M)[:, 0, :], axis=1) / np.where(nu > 0, nu, 1.0), 0.0)


def _largest_column(cols: np.ndarray) -> np.ndarray:
    """``max_j ‖M e_j‖ ≤ ‖M‖₂`` for each matrix of a stack, from its squared column norms."""
    return np.sqrt(np.max(cols, axis=1))


def _frobenius_of_columns(cols: np.ndarray) -> np.ndarray:
    """``‖M‖_F ≥ ‖M‖₂`` for each matrix of a stack, from its squared column norms."""
    return np.sqrt(np.sum(cols, axis=1))


def _schatten4_norms(M: np.ndarray) -> np.ndarray:
    """``‖MᴴM‖_F^{1/2} ≥ ‖M‖₂`` (the Schatten 4-norm) for each matrix of a stack."""
    G = np.conj(np.swapaxes(M, 1, 2)) @ M
    return np.sqrt(_frobenius_of_columns(np.sum(G.real**2 + G.imag**2, axis=1)))


def count_roots(config_or_system, sigma: float = 0.0, *, max_evaluations: int = 200_000) -> RootCount:
    r"""Number of characteristic roots with ``Re s > σ``, by the argument principle (eq. 2.5).

    Parameters
    ----------
    config_or_system : Config, model or DelaySystem
        A constant-coefficient system (or what builds one).
    sigma : float
        The line ``Re s = σ`` (per unit Ωt).
    max_evaluations : int
        Most evaluations of the sweep.

    Returns
    -------
    RootCount
        The count (with multiplicity, conjugate pairs twice), the line, the frequency beyond which
        the perturbation bound holds, the evaluations used.

    See :class:`RootCounter` and the module docstring for the method.  Raises
    :class:`AnalysisError` if a root lies on the line or the sweep would need more than
    ``max_evaluations`` evaluations.
    """
    return RootCounter(as_system(config_or_system), sigma, max_evaluations=max_evaluations).count()


def unstable_root_count(config_or_system, **kw) -> int:
    """Number of characteristic roots with ``Re s > 0`` (conjugate pairs twice), see :func:`count_roots`."""
    return count_roots(config_or_system, 0.0, **kw).count
