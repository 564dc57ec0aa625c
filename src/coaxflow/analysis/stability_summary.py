"""Stability summaries: the rightmost roots with the argument-principle count, the dominant Floquet
multipliers of a periodic system, and the one-line pre-run warning (docs/analysis.md §3, §7)."""

from __future__ import annotations

import hashlib
import math
import warnings
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from coaxflow.analysis.base import AnalysisError, as_system, one_thread, system_of
from coaxflow.analysis.characteristic_roots import roots
from coaxflow.analysis.counting import count_roots
from coaxflow.analysis.floquet_multipliers import FLOQUET_DEGREE, WARNING_MAX_ENTRIES, floquet
from coaxflow.analysis.monodromy import monodromy_entries
from coaxflow.analysis.spectrum import Root, Spectrum, pair_multiplicity

__all__ = ["Stability", "stability", "FloquetStability", "floquet_stability", "stability_warning", "system_digest", "StabilityNotCheckedWarning"]


@dataclass(frozen=True)
class Stability:
    """Stability of the delay system about any equilibrium (the system is linear).

    ``stable`` is True when every characteristic root has ``Re s < 0``; ``rightmost`` is the root
    that decides it; ``unstable_count`` the number of roots in the right half-plane (conjugate
    pairs count twice) by the argument principle, which agrees with ``spectrum``.
    """

    stable: bool
    abscissa: float
    rightmost: Root
    unstable_roots: tuple[Root, ...]
    unstable_count: int
    spectrum: Spectrum

    def as_dict(self) -> dict:
        return {
            "stable": self.stable,
            "abscissa": self.abscissa,
            "unstable_count": self.unstable_count,
            "rightmost": self.rightmost.as_dict(),
            **{k: v for k, v in self.spectrum.as_dict().items() if k != "abscissa"},
        }

    def message(self) -> str:
        r = self.rightmost
        what = f"s = {r.growth_rate:.6g}" + (f" ± {r.frequency:.6g}i" if r.oscillatory else "")
        if self.stable:
            return f"stable: rightmost root {what} (per unit Ωt), dominated by {', '.join(r.dominant())}"
        return (
            f"unstable: {self.unstable_count} root(s) in the right half-plane; rightmost {what} (per unit Ωt), "
            f"dominated by {', '.join(r.dominant())}"
        )


def stability(config_or_system, *, n: int = 3, points: int | None = None, verify: bool = False) -> Stability:
    """Is the system stable?  The rightmost roots (:func:`roots`, not otherwise verified) and the
    number of roots in the right half-plane by the argument principle (:func:`count_roots` at
    ``Re s = 0``), which must agree (the generator is refined up to twice if they do not).

    Cheap enough to call before a run: one discretised generator of moderate size and one phase
    sweep along the imaginary axis (docs/analysis.md §3).  ``verify=True`` also checks that the
    listed roots are the rightmost ones (as :func:`roots` does).  A periodic system is decided by
    its Floquet multipliers (:func:`floquet_stability`, always at two collocation levels).
    """
    system, _ = system_of(config_or_system)
    if system.is_periodic:  # always two collocation levels (no independent count)
        return floquet_stability(system, n=n, points=points, verify=True)
    system = as_system(system)
    with one_thread():
        count = count_roots(system, 0.0).count
        want = max(int(n), 1)
        M = points
        ig = -1
        for _ in range(3):
            spec = roots(system, n=max(want, count + 1), points=M, verify=verify)
            ig = sum(pair_multiplicity(r.value) * r.multiplicity for r in spec.unstable)
            if ig == count:
                if not verify:
                    spec = Spectrum(spec.roots, spec.delay, spec.points, spec.state_labels, "argument principle", 0.0, count)
                return Stability(
                    stable=count == 0 and spec.abscissa < 0,
                    abscissa=spec.abscissa,
                    rightmost=spec.rightmost,
                    unstable_roots=spec.unstable,
                    unstable_count=count,
                    spectrum=spec,
                )
            M = int(math.ceil(spec.points * 1.5))
    raise AnalysisError(
        f"the discretised generator finds {ig} roots with Re s > 0 but the argument principle counts {count}; increase points"
    )



@dataclass(frozen=True)
class FloquetStability(Stability):
    """Stability of a periodic delay system from its Floquet multipliers: stable when every
    multiplier has ``|μ| < 1`` (every exponent ``Re s < 0``).  ``unstable_count`` counts the
    listed multipliers outside the unit circle (pairs twice, with multiplicity); the list reaches
    inside the unit circle, so none of those resolved by the collocation is missing."""

    def as_dict(self) -> dict:
        d = super().as_dict()
        d["spectral_radius"] = self.spectrum.spectral_radius
        return d

    def message(self) -> str:
        r = self.rightmost
        what = f"s = {r.growth_rate:.6g}" + (f" ± {r.frequency:.6g}i" if r.oscillatory else "")
        dom = ", ".join(r.dominant())
        desc = (f"|μ| = {r.modulus:.6g} per period {r.period:.6g} ({what} per unit Ωt, "
                f"×{r.per_revolution:.4g} per revolution), dominated by {dom}")
        if self.stable:
            return f"stable: dominant Floquet multiplier {desc}"
        return f"unstable: {self.unstable_count} Floquet multiplier(s) outside the unit circle; dominant {desc}"


def _count_outside(modes) -> int:
    return sum((2 if abs(r.multiplier.imag) > 0 else 1) * r.multiplicity for r in modes if r.modulus > 1.0)


def floquet_stability(config_or_system, *, n: int = 3, points: int | None = None, verify: bool = True) -> FloquetStability:
    """Is the periodic system stable?  Its dominant Floquet multipliers (:func:`floquet`), listed
    until one lies inside the unit circle (``n`` doubled up to 48 while all listed are outside).
    ``verify=False`` uses one collocation level (the pre-run check); the listed multipliers are
    polished on Hill's matrix either way."""
    system, _ = system_of(config_or_system)
    want = max(int(n), 1)
    while True:
        spec = floquet(system, n=want, points=points, verify=verify)
        inside = any(r.modulus < 1.0 for r in spec.roots)
        if inside or len(spec.roots) < want or want >= 48:
            break
        want = min(48, 2 * want)
    if not inside and len(spec.roots) >= want:
        raise AnalysisError(f"all {len(spec.roots)} listed Floquet multipliers lie outside the unit circle; the count is open")
    unstable = tuple(r for r in spec.roots if r.modulus > 1.0)
    top = spec.rightmost
    return FloquetStability(
        stable=top.modulus < 1.0,
        abscissa=spec.abscissa,
        rightmost=top,
        unstable_roots=unstable,
        unstable_count=_count_outside(spec.roots),
        spectrum=spec,
    )


def stability_warning(config_or_system) -> str | None:
    """One line for the ``run`` command to warn with when the system is unstable (else None).

    Constant coefficients: the argument-principle count (:func:`count_roots`) first, a certificate
    on its own (a root on the axis raises): no root right of the axis means no warning, without
    the discretised generator's roots; otherwise the rightmost root from :func:`stability` names
    the growth.  Periodic coefficients (finite blades): the dominant Floquet multiplier from one
    collocation level, polished on Hill's matrix (:func:`floquet` with ``n=1, verify=False``,
    about 0.3 s for ``examples/finite_blade.toml``); a system whose discretisation would exceed
    :data:`WARNING_MAX_ENTRIES` is not checked and a :class:`StabilityNotCheckedWarning` says so
    (``coaxflow stability`` still analyses it up to :data:`FLOQUET_MAX_ENTRIES`).  Numerical
    trouble of the analysis itself is reported in the line rather than raised.

    The verdict is kept per system content (:func:`system_digest`; the last
    :data:`VERDICT_CACHE_SIZE` systems): a sweep over the pitch, or a trim and a run of one
    configuration in one process, analyse the system once.  Only "stable" is kept, and only when
    the analysis did not warn: an unstable or unchecked system is analysed, and warns, every time
    (Python shows a repeated warning again only after the warning filters change, which the
    analysis does).
    """
    system, _ = system_of(config_or_system)
    key = system_digest(system)
    if key in _VERDICTS:
        _VERDICTS.move_to_end(key)
        return _VERDICTS[key]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        verdict = _stability_warning(system)
    for w in caught:  # shown as they would have been, under the caller's filters
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    if verdict is None and not caught:  # an unstable or inconclusive system is analysed (and warns) each time
        _VERDICTS[key] = verdict
        while len(_VERDICTS) > VERDICT_CACHE_SIZE:
            _VERDICTS.popitem(last=False)
    return verdict


#: Systems whose pre-run verdict :func:`stability_warning` keeps.
VERDICT_CACHE_SIZE = 32
_VERDICTS: OrderedDict[bytes, None] = OrderedDict()


def system_digest(system) -> bytes:
    """A digest of everything of a :class:`~coaxflow.system.DelaySystem` its stability and the
    warning's wording depend on: the blocks, the co-state window, the delay, the period, the
    harmonics and the labels (not the outputs, which do not feed back)."""
    h = hashlib.blake2b(digest_size=20)

    def add(*items):
        for item in items:
            if isinstance(item, np.ndarray):
                a = np.ascontiguousarray(item)
                h.update(f"{a.dtype.str}{a.shape}".encode())
                h.update(a.tobytes())
            else:
                h.update(repr(item).encode())
            h.update(b"|")

    add(system.A, system.A_delay, system.B, system.E_costate, system.E_terminal, float(system.delay), system.period)
    w = system.window
    add(w.generator, w.forcing, w.state_map, w.input_map)
    add(system.state_labels, system.input_labels, system.costate_labels, sorted(system.fixed_inputs.items()))
    for name in sorted(system.periodic):
        hm = system.periodic[name]
        add(name, tuple(hm.ks), hm.cos, hm.sin)
    return h.digest()


def _stability_warning(system) -> str | None:
    periodic = system.is_periodic
    if periodic:
        T = system.dynamics_period
        need = monodromy_entries(system, T, FLOQUET_DEGREE)
        if need > WARNING_MAX_ENTRIES:
            warnings.warn(
                f"stability not checked before the run: the Floquet analysis of this periodic system ({system.n_states} "
                f"states, delay d̄ = {system.delay:g}) needs {need:.3g} entries, more than the pre-run limit "
                f"{WARNING_MAX_ENTRIES:.3g}; `coaxflow stability CONFIG` analyses it",
                StabilityNotCheckedWarning,
                stacklevel=4,  # the caller of stability_warning's caller (as before the verdict cache)
            )
            return None
    try:
        if periodic:  # the dominant multiplier decides; its count is `coaxflow stability`'s job
            r = floquet(system, n=1, verify=False, max_entries=WARNING_MAX_ENTRIES).rightmost
            if r.modulus < 1.0:
                return None
        else:
            with one_thread():
                if count_roots(system, 0.0).count == 0:  # the certificate: no root right of the axis
                    return None
            st = stability(system, n=1)
            if st.stable:
                return None
            r = st.rightmost
    except AnalysisError as err:
        return f"stability check inconclusive: {err}"
    what = f"{r.growth_rate:.4g}" + (f" ± {r.frequency:.4g}i" if r.oscillatory else "")
    if periodic:
        return (
            f"the system is unstable: Floquet multiplier |μ| = {r.modulus:.4g} per period {r.period:.4g} "
            f"(exponent s = {what} per unit Ωt, ×{r.per_revolution:.3g} per revolution), "
            f"dominated by {', '.join(r.dominant())}; the run will diverge"
        )
    return (
        f"the system is unstable: characteristic root s = {what} per unit Ωt (grows ×e every {1 / r.growth_rate:.3g}), "
        f"dominated by {', '.join(r.dominant())}; the run will diverge"
    )


class StabilityNotCheckedWarning(UserWarning):
    """The pre-run stability check skipped a system too large for it (the run goes ahead)."""


