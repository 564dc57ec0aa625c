"""Results of the spectral analyses: characteristic roots and Floquet modes (docs/analysis.md §2, §7)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Root", "Spectrum", "FloquetMode", "FloquetSpectrum", "pair_multiplicity"]


def pair_multiplicity(s: complex) -> int:
    """How many roots ``s`` stands for in a count: 2 for a complex root (its conjugate too), else 1."""
    return 2 if s.imag > 0 else 1


@dataclass(frozen=True)
class Root:
    """One characteristic root ``s = σ + iω`` of the delay system (with its conjugate if ``ω > 0``).

    Attributes
    ----------
    value : complex
        The root (per unit Ωt), ``Im ≥ 0``.
    participation : tuple of (label, share)
        Participation of each state, ``|w̄_i v_i| / Σ|w̄_j v_j|`` with ``v``, ``w`` the right and
        left null vectors of ``Δ(s)``; largest first (scale-invariant).
    vector : array (n,)
        Right null vector ``Δ(s) v = 0``, normalised to ``‖v‖ = 1`` with its largest entry real.
    residual : float
        ``σ_min(Δ(s)) / σ_max(Δ(s))`` at the polished root.
    newton_steps : int
    correction : float
        ``|s − s_h|``: distance from the discretised generator's eigenvalue to the polished root.
    multiplicity : int
        How many eigenvalues of the discretised generator converge to the root (2 for the
        identical, uncoupled flapping of two rotors, for example); counted in completeness checks.
    """

    value: complex
    participation: tuple[tuple[str, float], ...]
    vector: np.ndarray = field(repr=False)
    residual: float
    newton_steps: int
    correction: float
    multiplicity: int = 1

    @property
    def growth_rate(self) -> float:
        """σ = Re s (per unit Ωt); > 0 grows."""
        return float(self.value.real)

    @property
    def frequency(self) -> float:
        """ω = Im s ≥ 0 (rad per unit Ωt, i.e. per revolution)."""
        return float(self.value.imag)

    @property
    def damping_ratio(self) -> float:
        """ζ = ``−σ/|s|`` (1 for a real decaying root)."""
        a = abs(self.value)
        return float(-self.value.real / a) if a > 0 else 0.0

    @property
    def time_constant(self) -> float:
        """−1/σ (Ωt) for a decaying root; ``inf`` if σ ≥ 0."""
        return float(-1.0 / self.value.real) if self.value.real < 0 else math.inf

    @property
    def oscillatory(self) -> bool:
        return self.value.imag > 0.0

    def dominant(self, share: float = 0.6, most: int = 5) -> tuple[str, ...]:
        """The fewest states (at most ``most``) that together hold ``share`` of the participation."""
        out, tot = [], 0.0
        for lab, p in self.participation:
            if tot >= share or len(out) >= most:
                break
            out.append(lab)
            tot += p
        return tuple(out)

    def as_dict(self) -> dict:
        return {
            "growth_rate": self.growth_rate,
            "frequency": self.frequency,
            "damping_ratio": self.damping_ratio,
            "dominant": list(self.dominant()),
            "participation": {lab: p for lab, p in self.participation if p >= 1e-3},
            "residual": self.residual,
            "newton_steps": self.newton_steps,
            "multiplicity": self.multiplicity,
        }


@dataclass(frozen=True)
class Spectrum:
    """The rightmost characteristic roots of a delay system (conjugates listed once).

    ``verification`` says how completeness was checked: ``"argument principle"`` (the number of
    roots right of ``sigma_check`` counted independently equals the roots listed there),
    ``"resolution"`` (the same polished roots at ``points`` and 1.5× as many nodes), or ``None``.
    """

    roots: tuple[Root, ...]
    delay: float
    points: int
    state_labels: tuple[str, ...]
    verification: str | None = None
    sigma_check: float | None = None
    count_check: int | None = None

    @property
    def rightmost(self) -> Root:
        return self.roots[0]

    @property
    def abscissa(self) -> float:
        """Spectral abscissa max Re s (per unit Ωt)."""
        return self.roots[0].growth_rate

    @property
    def unstable(self) -> tuple[Root, ...]:
        return tuple(r for r in self.roots if r.growth_rate > 0)

    def as_dict(self) -> dict:
        return {
            "delay": self.delay,
            "points": self.points,
            "verification": self.verification,
            "sigma_check": self.sigma_check,
            "count_check": self.count_check,
            "abscissa": self.abscissa,
            "roots": [r.as_dict() for r in self.roots],
        }




@dataclass(frozen=True)
class FloquetMode(Root):
    """One Floquet mode ``x(t) = e^{st} p(t)``, ``p`` T-periodic, of a periodic delay system.

    ``value`` is the Floquet exponent ``s`` (per unit Ωt) taken with the frequency at which the
    mode carries most of its energy: ``Im s`` is the harmonic ``harmonic`` of Ω = 2π/T plus the
    principal part (for constant coefficients exactly the characteristic root);
    ``multiplier = e^{sT}`` is the same for every ``s + ikΩ``.  ``growth_rate`` = Re s per unit
    Ωt, :attr:`per_revolution` = e^{2π Re s} the amplitude factor per revolution.  The other
    fields are those of :class:`Root`, for Hill's matrix (``participation`` summed over the
    harmonics, ``vector`` the harmonic-0 block of ``p``); ``correction`` is ``|μ − μ_h|`` between
    the polished multiplier and the collocated one, ``truncation`` the change of ``s`` between
    two Hill truncations.
    """

    multiplier: complex = 0j
    period: float = 0.0
    harmonic: int = 0
    truncation: float = 0.0
    harmonics: int = 0

    @property
    def per_revolution(self) -> float:
        """Amplitude factor per revolution (2π of Ωt), ``e^{2π Re s} = |μ|^{2π/T}``."""
        return float(math.exp(2.0 * math.pi * self.value.real))

    @property
    def modulus(self) -> float:
        return float(abs(self.multiplier))

    def as_dict(self) -> dict:
        return {
            **super().as_dict(),
            "multiplier": {"real": self.multiplier.real, "imag": self.multiplier.imag, "abs": abs(self.multiplier)},
            "per_revolution": self.per_revolution,
            "harmonic": self.harmonic,
            "truncation": self.truncation,
            "correction": self.correction,
        }


@dataclass(frozen=True)
class FloquetSpectrum(Spectrum):
    """The dominant Floquet multipliers of a periodic delay system (conjugate pairs once), largest first.

    ``points`` is the Chebyshev degree per piece of the finer collocation level, ``levels`` both
    degrees, ``level_change`` the largest change of a listed multiplier between them (relative to
    its modulus), ``harmonics`` the truncation of Hill's matrix used for polishing.
    """

    period: float = 0.0
    harmonics: int = 0
    levels: tuple[int, ...] = ()
    level_change: float = 0.0

    @property
    def spectral_radius(self) -> float:
        return self.roots[0].modulus

    def as_dict(self) -> dict:
        d = super().as_dict()
        d.update(analysis="floquet", period=self.period, spectral_radius=self.spectral_radius, harmonics=self.harmonics,
                 levels=list(self.levels), level_change=self.level_change)
        return d


