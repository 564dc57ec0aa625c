r"""The rightmost characteristic roots of a constant-coefficient delay system (docs/analysis.md §2).

The rightmost eigenvalues of a Chebyshev collocation of the infinitesimal generator (the window
term by Gauss-Legendre quadrature, §2.1, :func:`~coaxflow.analysis.collocation.generator_matrix`),
each polished by Newton's method on ``det Δ(s) = 0`` (§2.2, eq. 2.3); that none is missing is
checked by the argument principle along a vertical line left of the last one listed (§2.4,
:mod:`coaxflow.analysis.counting`; where that sweep is too long, by repeating at 1.5× the nodes).
Periodic systems are handed to :func:`~coaxflow.analysis.floquet`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from coaxflow.analysis.base import AnalysisError, as_system, one_thread, system_of
from coaxflow.analysis.characteristic import Characteristic
from coaxflow.analysis.collocation import default_points, generator_matrix, history_columns
from coaxflow.analysis.counting import count_roots
from coaxflow.analysis.floquet_multipliers import floquet
from coaxflow.analysis.spectrum import Root, Spectrum, pair_multiplicity

__all__ = ["roots"]


@dataclass
class _Polished:
    s: complex
    steps: int
    last_step: float
    ok: bool
    reason: str = ""
    multiplicity: int = 1


def _newton(ch: Characteristic, s0: complex, *, tol: float = 1e-13, maxit: int = 40) -> _Polished:
    """Newton on ``det Δ(s) = 0``: ``s ← s − 1/tr(Δ(s)⁻¹Δ'(s))`` (docs/analysis.md eq. 2.3).

    A start that wanders off (moves by more than half its own size) or does not converge is
    reported as not ok: such starts are the discretisation's spurious eigenvalues.
    """
    s = complex(s0)
    last = math.inf
    reach = 0.5 * (1.0 + abs(s0))
    for k in range(1, maxit + 1):
        if s.real * ch.d < -600.0:
            return _Polished(s, k, last, False, "left the region where e^{-s d} is representable")
        D, dD = ch.matrix_and_derivative(s)
        if not (np.all(np.isfinite(D)) and np.all(np.isfinite(dD))):
            return _Polished(s, k, last, False, "non-finite characteristic matrix")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lu, piv = scipy.linalg.lu_factor(D, check_finite=False)
        if np.any(np.diag(lu) == 0):
            return _Polished(s, k, 0.0, True)  # exactly singular: s is a root
        tr = np.trace(scipy.linalg.lu_solve((lu, piv), dD, check_finite=False))
        if not np.isfinite(tr) or tr == 0:
            return _Polished(s, k, last, False, "zero or non-finite Newton derivative")
        step = 1.0 / tr
        s = s - step
        last = abs(step)
        if abs(s - s0) > reach:
            return _Polished(s, k, last, False, f"wandered from {s0:.4g} to {s:.4g}")
        if last <= tol * max(1.0, abs(s)):
            return _Polished(s, k, last, True)
    # a multiple root converges linearly; accept stagnation at the √eps level
    ok = last <= 1e-6 * max(1.0, abs(s))
    return _Polished(s, maxit, last, ok, "" if ok else f"no convergence in {maxit} steps (last step {last:.2e})")




def _make_root(ch: Characteristic, pol: _Polished, s_h: complex, labels) -> Root:
    s = pol.s
    if abs(s.imag) <= 1e-10 * max(1.0, abs(s)):
        s = complex(s.real, 0.0)
    elif s.imag < 0:
        s = s.conjugate()
    D = ch.matrix(s)
    U, sv, Vh = np.linalg.svd(D)
    v = Vh[-1].conj()
    w = U[:, -1]
    k = int(np.argmax(np.abs(v)))
    v = v * (abs(v[k]) / v[k])
    part = np.abs(np.conj(w) * v)
    part = part / part.sum() if part.sum() > 0 else part
    order = np.argsort(-part)
    res = float(sv[-1] / sv[0]) if sv[0] > 0 else 0.0
    return Root(
        value=s,
        participation=tuple((labels[i], float(part[i])) for i in order),
        vector=v,
        residual=res,
        newton_steps=pol.steps,
        correction=float(abs(s - (s_h if s_h.imag >= 0 else s_h.conjugate()))),
        multiplicity=pol.multiplicity,
    )




def _spectrum_at(ch: Characteristic, points: int, count: int, extra: int, cluster: bool = True):
    """Polish the rightmost eigenvalues of the discretised generator; distinct roots, rightmost first."""
    L = generator_matrix(ch.system, points)
    ev = np.linalg.eigvals(L)
    if not np.all(np.isfinite(ev)):
        raise AnalysisError(f"the discretised generator ({L.shape[0]} × {L.shape[0]}) has non-finite eigenvalues")
    ev_all = ev
    ev = ev[ev.imag >= -1e-9 * np.maximum(1.0, np.abs(ev))]
    ev = ev[np.argsort(-ev.real, kind="stable")]
    starts: list[complex] = []
    for sh in ev:  # one start per cluster (repeated spurious eigenvalues of the collocation)
        sh = complex(sh)
        if cluster and any(abs(sh - c) <= 1e-3 * (1.0 + abs(sh)) for c in starts):
            continue
        starts.append(sh)
        if len(starts) >= count + extra:
            break
    found: list[tuple[_Polished, complex]] = []
    for sh in starts:
        pol = _newton(ch, sh)
        if not pol.ok:
            continue  # a spurious eigenvalue of the discretisation; completeness is checked separately
        s = pol.s if pol.s.imag >= 0 else pol.s.conjugate()
        if abs(s.imag) <= 1e-10 * max(1.0, abs(s)):
            s = complex(s.real, 0.0)
        pol.s = s
        if any(abs(s - f.s) <= 1e-8 * max(1.0, abs(s)) for f, _ in found):
            continue
        found.append((pol, sh))
    found.sort(key=lambda fs: (-fs[0].s.real, fs[0].s.imag))
    _multiplicities(found, ev_all)
    return found


def _multiplicities(found, ev: np.ndarray) -> None:
    """Set each polished root's multiplicity: the generator eigenvalues (folded to Im ≥ 0) whose
    nearest polished root it is, within ten times its own generator error (at least 1e-8
    relative, at most 1e-3).  For a complex root only eigenvalues with Im > 0 count (the others
    are its conjugate's)."""
    if not found:
        return
    roots_ = np.array([p.s for p, _ in found])
    radius = np.array([min(max(10.0 * abs(p.s - (sh if sh.imag >= 0 else sh.conjugate())), 1e-8 * (1.0 + abs(p.s))),
                           1e-3 * (1.0 + abs(p.s))) for p, sh in found])  # fmt: skip
    counts = np.zeros(len(found), dtype=int)
    for e in ev:
        e = complex(e)
        f = e if e.imag >= 0 else e.conjugate()
        k = int(np.argmin(np.abs(roots_ - f)))
        if abs(roots_[k] - f) > radius[k]:
            continue
        if roots_[k].imag > 0 and e.imag <= 0:
            continue
        counts[k] += 1
    for (p, _), c in zip(found, counts):
        p.multiplicity = max(1, int(c))


def _gap_below(found, n: int) -> float:
    """A line between the n-th root and the next one to the left (for the completeness count)."""
    rn = found[n - 1][0].s.real
    below = [p.s.real for p, _ in found[n:] if p.s.real < rn - 1e-9 * max(1.0, abs(rn))]
    if below:
        return 0.5 * (rn + below[0])
    return rn - max(0.05, 0.1 * abs(rn))


def roots(config_or_system, *, n: int = 6, points: int | None = None, verify: bool = True,
          max_evaluations: int = 400_000) -> Spectrum:
    """The ``n`` rightmost characteristic roots (docs/analysis.md §2), conjugate pairs listed once.

    Parameters
    ----------
    config_or_system : Config, model or DelaySystem
        A validated config (the model is built from ``[model]``/``[output]``), a model, or a system.
        The roots do not depend on the trim: the system is linear.
    n : int
        How many roots (pairs count once).
    points : int, optional
        Chebyshev nodes on the delay interval for the discretised generator (default from d̄).
    verify : bool
        Check that no root is missing to the right of the ``n``-th: by the argument principle
        (:func:`count_roots`) on a line just left of it, or, where that sweep would take more
        than ``max_evaluations`` evaluations, by repeating at 1.5× the nodes.  The generator is
        refined (up to twice) while roots are missing; then :class:`AnalysisError`.

    Returns
    -------
    Spectrum
        Roots sorted by decreasing growth rate, each polished by Newton on ``det Δ(s) = 0`` to a
        relative step ≤ 1e-13, with participation factors of the states.  For a periodic
        (finite-blade) system, the dominant Floquet multipliers instead (:func:`floquet`, a
        :class:`FloquetSpectrum`; ``points`` is then the Chebyshev degree per piece).
    """
    system, _ = system_of(config_or_system)
    if system.is_periodic:
        return floquet(system, n=n, points=points, verify=verify)
    system = as_system(system)
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n}")
    n = int(n)
    labels = tuple(system.state_labels)
    with one_thread():
        ch = Characteristic(system)
        if history_columns(system).size == 0:
            # no delayed term reaches the dynamics: Δ(s) = sI − A, a finite spectrum (eq. 1.6)
            ev = np.linalg.eigvals(system.A)
            ev = ev[ev.imag >= -1e-12 * np.maximum(1.0, np.abs(ev))]
            ev = ev[np.lexsort((ev.imag, -ev.real))]
            sel = [(_Polished(complex(e), 0, 0.0, True), complex(e)) for e in ev[:n]]
            return Spectrum(tuple(_make_root(ch, p, sh, labels) for p, sh in sel), ch.d, 0, labels,
                            "finite spectrum (no delayed term in the dynamics)")
        M = int(points) if points is not None else default_points(system)
        extra = n + 6
        note = ""
        for attempt in range(3):
            found = _spectrum_at(ch, M, n, extra, cluster=attempt == 0)
            if len(found) < n:
                note = f"found only {len(found)} distinct roots at {M} nodes (asked for {n})"
                M, extra = int(math.ceil(M * 1.5)), 2 * extra
                continue
            sel = found[:n]
            if not verify:
                return Spectrum(tuple(_make_root(ch, p, sh, labels) for p, sh in sel), ch.d, M, labels)
            sigma = _gap_below(found, n)
            listed = sum(pair_multiplicity(p.s) * p.multiplicity for p, _ in found if p.s.real > sigma)
            try:
                rc = count_roots(system, sigma, max_evaluations=max_evaluations)
            except AnalysisError as err:
                if "not available" not in str(err) and "lies on the line" not in str(err):
                    raise
                rc = None
            if rc is not None:
                if rc.count == listed:
                    return Spectrum(tuple(_make_root(ch, p, sh, labels) for p, sh in sel), ch.d, M, labels,
                                    "argument principle", sigma, rc.count)
                if rc.count < listed:
                    raise AnalysisError(
                        f"inconsistent root count right of Re s = {sigma:.6g}: {listed} polished roots, "
                        f"{rc.count} by the argument principle (a multiple root, or ill-conditioning)"
                    )
                note = f"{rc.count - listed} root(s) right of Re s = {sigma:.6g} not found at {M} nodes"
            else:
                M2 = int(math.ceil(M * 1.5))
                found2 = _spectrum_at(ch, M2, n, extra)
                b = [p.s for p, _ in found2[: n + 2]]
                if len(found2) >= n and all(any(abs(p.s - y) <= 1e-8 * max(1.0, abs(p.s)) for y in b) for p, _ in sel):
                    return Spectrum(tuple(_make_root(ch, p, sh, labels) for p, sh in sel), ch.d, M, labels, "resolution")
                note = f"the rightmost roots changed between {M} and {M2} nodes"
            M, extra = int(math.ceil(M * 1.5)), 2 * extra
    raise AnalysisError(f"characteristic roots not resolved: {note} (delay d̄ = {ch.d:g}); try more points")
