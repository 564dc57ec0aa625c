r"""Floquet multipliers of a periodic delay system (finite blades, Chapter 5; docs/analysis.md §7).

The multipliers ``μ = e^{sT}`` of the monodromy operator over the dynamics period ``T`` (2π/Q),
from a piecewise Chebyshev collocation of that operator on the history segment [−d̄, 0]
(:class:`~coaxflow.analysis.monodromy.Monodromy`) at two resolutions, each listed multiplier
polished by Newton's method on Hill's matrix (:class:`~coaxflow.analysis.hill.Hill`), the
harmonic-balance form of the characteristic matrix with the exact delay and window, at two
truncations.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from coaxflow.analysis.base import AnalysisError, AnalysisInputError, one_thread, system_of
from coaxflow.analysis.hill import Hill, HillFailure, check_hill_size
from coaxflow.analysis.monodromy import FLOQUET_PIECE, Monodromy, bandwidth, monodromy_entries
from coaxflow.analysis.spectrum import FloquetMode, FloquetSpectrum
from coaxflow.system import DelaySystem

__all__ = ["floquet", "FLOQUET_PIECE", "FLOQUET_DEGREE", "FLOQUET_STEP", "FLOQUET_MAX_ENTRIES", "WARNING_MAX_ENTRIES",
           "FLOQUET_FLOOR"]

#: Chebyshev degree per piece of the first discretisation level (the second adds FLOQUET_STEP).
FLOQUET_DEGREE = 10
FLOQUET_STEP = 4
#: Largest discretised monodromy operator (entries of its dense collocation blocks) analysed.
FLOQUET_MAX_ENTRIES = 3.0e7
#: Largest system the pre-run check (:func:`stability_warning`) analyses (same measure).
WARNING_MAX_ENTRIES = 2.5e6
#: Multipliers of the two levels are the same mode when they agree to this, relative to |μ|
#: (identification only: the listed values are polished on Hill's matrix).
_LEVEL_MATCH = 1e-3
#: Largest growth (e-foldings) of the dominant mode over one piece of the collocation mesh.
_PIECE_GROWTH = 3.0


def _dynamics_period(system: DelaySystem, period: float | None) -> float:
    """The period T of the monodromy: the dynamics' own, or ``period`` for a constant system."""
    T_dyn = system.dynamics_period if system.is_periodic else None
    if period is None:
        if T_dyn is None:
            raise AnalysisInputError("period: a constant-coefficient system has no period of its own; give period=T")
        return float(T_dyn)
    T = float(period)
    if not (math.isfinite(T) and T > 0):
        raise AnalysisInputError(f"period: must be positive and finite, got {period}")
    if T_dyn is not None and abs(T / T_dyn - round(T / T_dyn)) > 1e-9 * (T / T_dyn):
        raise AnalysisInputError(f"period: {T:g} is not a multiple of the dynamics period {T_dyn:.10g}")
    if T_dyn is not None and round(T / T_dyn) != 1:
        raise AnalysisInputError(f"period: use the dynamics period {T_dyn:.10g} itself (got {T:g})")
    return T



def _tolerance(mu: complex, rho: float) -> float:
    """How far apart two collocated versions of the multiplier ``mu`` may be (ρ: the largest)."""
    return _LEVEL_MATCH * abs(mu) + 1e-7 * rho


def _clusters(ev: np.ndarray) -> list[tuple[complex, int]]:
    """Collocated multipliers folded to Im ≥ 0, eigenvalues within 1e-6·|μ| merged: (mean,
    multiplicity), largest modulus first.  A complex cluster counts only its members with Im > 0
    (the others belong to the conjugate); a real one counts every member."""
    ev = np.asarray(ev, dtype=complex)
    folded = np.where(ev.imag < 0, ev.conj(), ev)
    order = np.argsort(-np.abs(folded), kind="stable")
    taken = np.zeros(ev.size, dtype=bool)
    out: list[tuple[complex, int]] = []
    for i in order:
        if taken[i]:
            continue
        z = folded[i]
        near = (~taken) & (np.abs(folded - z) <= 1e-6 * max(abs(z), 1e-300))
        taken |= near
        mean = complex(folded[near].mean())
        real = abs(mean.imag) <= 1e-9 * max(abs(mean), 1e-300)
        if real:
            mean = complex(mean.real, 0.0)
        count = int(np.sum(near)) if real else int(np.sum(near & (ev.imag > 0)))
        out.append((mean, max(1, count)))
    return out


def _match_levels(coarse, fine, count: int) -> float:
    """Worst ratio of the distance from each of the ``count`` leading fine multipliers to the
    nearest coarse one over its tolerance (:func:`_tolerance`); ≤ 1 when the levels agree."""
    if not fine:
        return 0.0
    rho = abs(fine[0][0])
    worst = 0.0
    for z, _ in fine[:count]:
        dist = min(abs(z - c) for c, _ in coarse) if coarse else math.inf
        worst = max(worst, dist / _tolerance(z, rho))
    return worst


#: Multipliers smaller than this fraction of the largest are not listed: within one period their
#: modes decay 1e4 times more than the dominant one, and the collocation resolves them poorly.
FLOQUET_FLOOR = 1e-4


def _polish_floquet(system: DelaySystem, T: float, mu: complex, J: int, labels) -> FloquetMode:
    """Polish one collocated multiplier on Hill's matrix: Newton from ``log(μ)/T``, re-centred on
    the harmonic that carries the mode, and repeated with a larger truncation as a check."""
    Om = 2.0 * math.pi / T
    if mu == 0:
        raise AnalysisError("Floquet multipliers: a zero multiplier cannot be polished")
    s0 = complex(math.log(abs(mu)), math.atan2(mu.imag, mu.real)) / T
    K = max(8, 2 * J + 4)
    for _ in range(4):
        check_hill_size(system, K + max(4, J), J)
        try:
            hill = Hill(system, T, K)
            s, v, steps = hill.newton(s0)
            P = hill.blocks(v)
            kstar = int(hill.ks[np.argmax(np.linalg.norm(P, axis=1))])
            if kstar:  # centre the copy s + ik*Ω whose energy sits at harmonic 0
                P2 = np.zeros_like(P)
                if kstar > 0:
                    P2[: P.shape[0] - kstar] = P[kstar:]
                else:
                    P2[-kstar:] = P[: P.shape[0] + kstar]
                s, v, more = hill.newton(s + 1j * kstar * Om, P2.ravel(), reach=0.25 * Om)
                steps += more
            K2 = K + max(4, J)
            big = Hill(system, T, K2)
            pad = np.zeros((big.ks.size, hill.n), dtype=complex)
            pad[K2 - K : K2 + K + 1] = hill.blocks(v)
            s2, v2, more = big.newton(s, pad.ravel(), reach=0.25 * Om)
        except HillFailure as err:
            raise AnalysisError(f"Floquet multiplier {mu:.6g}: Newton on Hill's matrix (K = {K}) failed: {err}") from None
        trunc = abs(s2 - s)
        if trunc <= 1e-10 * max(1.0, abs(s2)):
            break
        K = 2 * K
    else:
        raise AnalysisError(f"Floquet multiplier {mu:.6g}: Hill's truncation did not converge (change {trunc:.2e} at K = {K})")
    s, v, hill = s2, v2, big
    if abs(s.imag) <= 1e-12 * max(1.0, abs(s)):
        s = complex(s.real, 0.0)
    w, scale = hill.left(s)
    D = hill.matrix(s)
    res = float(np.linalg.norm(D @ v) / (scale * np.linalg.norm(v))) if scale > 0 else 0.0
    part = np.abs(np.conj(hill.blocks(w)) * hill.blocks(v)).sum(axis=0)
    part = part / part.sum() if part.sum() > 0 else part
    order = np.argsort(-part)
    P0 = hill.blocks(v)[hill.K]
    kmax = int(np.argmax(np.abs(P0)))
    P0 = P0 * (abs(P0[kmax]) / P0[kmax]) / max(np.linalg.norm(P0), 1e-300) if P0[kmax] != 0 else P0
    if s.imag < 0:  # the conjugate mode, with frequency ≥ 0 (a real system)
        s, P0 = s.conjugate(), P0.conjugate()
    mult = complex(np.exp(s * T))
    if not (np.isfinite(s) and np.isfinite(mult)):
        raise AnalysisError(f"Floquet multiplier {mu:.6g}: the polished exponent is not finite")
    near = min(abs(mult - mu), abs(mult - mu.conjugate()))
    return FloquetMode(
        value=s,
        participation=tuple((labels[i], float(part[i])) for i in order),
        vector=P0,
        residual=res,
        newton_steps=steps,
        correction=float(near),
        multiplier=mult,
        period=T,
        harmonic=int(round((s.imag - (math.atan2(mult.imag, mult.real) / T)) / Om)),
        truncation=float(trunc),
        harmonics=hill.K,
    )


def floquet(config_or_system, *, n: int = 6, points: int | None = None, period: float | None = None,
            verify: bool = True, max_entries: float = FLOQUET_MAX_ENTRIES) -> FloquetSpectrum:
    r"""The ``n`` dominant Floquet multipliers of a periodic delay system (docs/analysis.md §7).

    Parameters
    ----------
    config_or_system : Config, model or DelaySystem
        A periodic (finite-blade) system; a constant one needs ``period``.
    n : int
        How many multipliers (conjugate pairs once), largest modulus first.
    points : int, optional
        Chebyshev degree per piece of the first collocation level (default :data:`FLOQUET_DEGREE`).
    period : float, optional
        The period T of the monodromy; default the dynamics period (2π/Q for Q blades).
    verify : bool
        Collocate at two levels (degree ``points`` and ``points + 4``) and require the listed
        multipliers to agree (relative 1e-4; up to two refinements); without it one level.
    max_entries : float
        Refuse (:class:`AnalysisError`) a discretisation with more entries than this.

    Every listed multiplier is polished by Newton's method on Hill's matrix of the system (the
    harmonic-balance characteristic matrix with the exact delay and window, §7.3), at two
    truncations that must agree to 1e-10; the collocated and polished multipliers must agree.
    """
    system, _ = system_of(config_or_system)
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n}")
    n = int(n)
    T = _dynamics_period(system, period)
    labels = tuple(system.state_labels)
    J = bandwidth(system, T)
    M = FLOQUET_DEGREE if points is None else int(points)
    if M < 4:
        raise ValueError(f"points must be ≥ 4, got {points}")
    K0 = max(8, 2 * J + 4)
    check_hill_size(system, K0 + max(4, J), J)  # before the collocation: fail fast
    with one_thread():
        note = ""
        piece = FLOQUET_PIECE
        adapted = False
        for attempt in range(4):
            levels = (M, M + FLOQUET_STEP) if verify else (M,)
            need = max(monodromy_entries(system, T, lv, piece) for lv in levels)
            if need > max_entries:
                raise AnalysisError(
                    f"Floquet multipliers: the collocated monodromy operator would need {need:.3g} entries "
                    f"(limit {max_entries:.3g}) for {system.n_states} states and the delay d̄ = {system.delay:g}; "
                    "use fewer inflow states or harmonics, or a shorter spacing"
                )
            sets = []
            for i, lv in enumerate(levels):
                mo = Monodromy(system, T, lv, piece)
                sets.append(_clusters(mo.eigenvalues(min(2 * n + 8, mo.N), seed=i)))
            fine = sets[-1]
            rho = abs(fine[0][0])
            grow = math.log(max(rho, 1e-300)) / T
            if not adapted and grow * piece > _PIECE_GROWTH:  # a fast-growing mode: shorter pieces
                piece, adapted = _PIECE_GROWTH / grow, True
                continue
            fine = [(z, c) for z, c in fine if abs(z) >= FLOQUET_FLOOR * rho]
            count = min(n, len(fine))
            ratio = _match_levels(sets[0], fine, count) if verify else 0.0
            if ratio > 1.0:
                note = (f"the leading multipliers changed by up to {ratio:.3g} times the tolerance between degrees "
                        f"{levels[0]} and {levels[1]} (pieces of {piece:.3g})")
                M, piece = M + FLOQUET_STEP, piece / 2.0
                continue
            change = max((min(abs(z - c) for c, _ in sets[0]) / abs(z) for z, _ in fine[:count]), default=0.0) if verify else 0.0
            modes: list[FloquetMode] = []
            for mu, mult in fine[:count]:
                mode = _polish_floquet(system, T, mu, J, labels)
                if mode.correction > _tolerance(mu, rho):
                    raise AnalysisError(
                        f"Floquet multiplier {mu:.8g}: Hill's matrix polishes it to {mode.multiplier:.8g} "
                        f"(|Δμ| = {mode.correction:.2e}); the two methods disagree"
                    )
                for other in modes:
                    same = min(abs(other.multiplier - mode.multiplier), abs(other.multiplier - mode.multiplier.conjugate()))
                    if same <= 1e-9 * max(mode.modulus, 1e-300):
                        raise AnalysisError(
                            f"Floquet multipliers {other.multiplier:.8g} and {mu:.8g} polish to the same mode; "
                            "increase points"
                        )
                modes.append(dataclasses.replace(mode, multiplicity=mult))
            modes.sort(key=lambda r: (-r.modulus, r.value.imag))
            how = "two collocation levels, Hill's matrix" if verify else "Hill's matrix"
            return FloquetSpectrum(tuple(modes), float(system.delay), levels[-1], labels, how, None, None,
                                   period=T, harmonics=max(r.harmonics for r in modes), levels=levels, level_change=change)
    raise AnalysisError(f"Floquet multipliers not resolved: {note} (delay d̄ = {system.delay:g}); try more points")



