"""The inflow state set: which (m, n) pairs, cosine and sine parts, odd and even states.

Decision (ERRATA open decision 1)
---------------------------------
For each harmonic m = 0, 1, …, M the N states are **n = m+1, m+2, …, m+N**, for both the
cosine (α, all m) and sine (β, m ≥ 1) parts.  No n = m state is used, in particular not
Hsieh's m = n = 0 potential, whose Galerkin entry (C.16) is formally infinite and depends
on an ambiguous truncation N_max.  Evidence from the dissertation, all consistent with this:

* Ch. 4 uses "2, 4, 6, 10 states" for m = 0, and the figure captions say "2 inflow states
  (1 even and 1 odd)", "4 … (2 even and 2 odd)", "6 … (3 even and 3 odd)": n = 1..N gives
  exactly N/2 odd (n = 1, 3, …) and N/2 even (n = 2, 4, …) states.
* "the first odd state (m = 0, n = 1)" is the first state, α₁⁰, whose steady value
  √3 C_T/(4v) is quoted (§4.1.4, §4.2.1); the single-state limit D/M = 2π/3 (§3.3) is
  the (m, n) = (0, 1) state.
* "even states converge to zero": they are mass-source states (m + n even, Eq. 2.23),
  driven only through the odd/even coupling in [D]; with 2 states the even one is n = 2.

The alternative n = 0..N−1 would also give "1 even and 1 odd" but needs Eq. C.16 and the
log-divergent Eq. 2.38; nothing in the text requires it.

Which states carry load (ERRATA open decision 2): a lifting rotor has a pressure jump and
no mass injection (Eqs. 2.22–2.23), so the loads τ act only on the *pressure* (odd,
m + n odd) states; :attr:`InflowBasis.pressure_mask` is that mask.

State order and labels
----------------------
The state vector is ordered: all cosine states (m ascending, then n ascending), then all
sine states (m = 1..M, n ascending).  Labels are ``"{p}{m}_{n}"`` with p = ``c`` (cosine
state αₙᵐ) or ``s`` (sine state βₙᵐ); e.g. ``"c0_1"`` is α₁⁰ and ``"s2_4"`` is β₄².

Radial shapes: the coupling integrals (§4.1.2, §5.1) depend only on the radial functions
P̄ₙᵐ, shared by the cosine and sine states of the same (m, n).  :attr:`InflowBasis.shapes`
lists the distinct (m, n) pairs in cosine-block order, and :attr:`InflowBasis.shape_index`
maps each state to its shape.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np

__all__ = ["State", "InflowBasis"]

Part = Literal["c", "s"]


@dataclass(frozen=True)
class State:
    """One inflow state: harmonic m, radial index n, cosine ('c') or sine ('s') part."""

    m: int
    n: int
    part: Part

    @property
    def label(self) -> str:
        return f"{self.part}{self.m}_{self.n}"

    @property
    def is_pressure(self) -> bool:
        """Odd state (m + n odd): carries a pressure jump across the disk (Eq. 2.22)."""
        return (self.m + self.n) % 2 == 1


@dataclass(frozen=True)
class InflowBasis:
    """Ordered inflow state set for harmonics 0..``max_harmonic`` with N states each.

    Parameters
    ----------
    max_harmonic : int
        M ≥ 0, the highest azimuthal harmonic (M = 0: axisymmetric, infinite blades, Ch. 4).
    states_per_harmonic : int
        N ≥ 1; harmonic m uses n = m+1, …, m+N (see module docstring).

    The instance is hashable (frozen), so matrices built from it can be cached.
    """

    max_harmonic: int = 0
    states_per_harmonic: int = 1
    _states: tuple[State, ...] = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        M, N = self.max_harmonic, self.states_per_harmonic
        if not isinstance(M, (int, np.integer)) or M < 0:
            raise ValueError(f"max_harmonic must be an integer >= 0, got {M!r}")
        if not isinstance(N, (int, np.integer)) or N < 1:
            raise ValueError(f"states_per_harmonic must be an integer >= 1, got {N!r}")
        object.__setattr__(self, "max_harmonic", int(M))
        object.__setattr__(self, "states_per_harmonic", int(N))
        cos = [State(m, n, "c") for m in range(M + 1) for n in range(m + 1, m + N + 1)]
        sin = [State(m, n, "s") for m in range(1, M + 1) for n in range(m + 1, m + N + 1)]
        object.__setattr__(self, "_states", tuple(cos + sin))

    # ------------------------------------------------------------------ basic views
    @property
    def states(self) -> tuple[State, ...]:
        return self._states

    @property
    def size(self) -> int:
        """Number of states, (2M + 1)·N."""
        return len(self._states)

    def __len__(self) -> int:
        return self.size

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(s.label for s in self._states)

    @cached_property
    def m(self) -> np.ndarray:
        """Harmonic number of each state."""
        return np.array([s.m for s in self._states], dtype=int)

    @cached_property
    def n(self) -> np.ndarray:
        """Radial index of each state."""
        return np.array([s.n for s in self._states], dtype=int)

    @cached_property
    def is_cos(self) -> np.ndarray:
        return np.array([s.part == "c" for s in self._states])

    @property
    def is_sin(self) -> np.ndarray:
        return ~self.is_cos

    @cached_property
    def cos_index(self) -> np.ndarray:
        """Indices of the cosine (α) states in the state vector."""
        return np.flatnonzero(self.is_cos)

    @cached_property
    def sin_index(self) -> np.ndarray:
        """Indices of the sine (β) states in the state vector."""
        return np.flatnonzero(~self.is_cos)

    @cached_property
    def pressure_mask(self) -> np.ndarray:
        """True for odd (m + n odd, pressure) states: the only ones loads act on."""
        return (self.m + self.n) % 2 == 1

    @property
    def mass_source_mask(self) -> np.ndarray:
        """True for even (m + n even, mass-source) states."""
        return ~self.pressure_mask

    @cached_property
    def adjoint_diagonal(self) -> np.ndarray:
        """The diagonal (−1)^(n+1) of the co-state forcing, Eqs. (2.45), (5.3), (5.6)."""
        return np.where(self.n % 2 == 1, 1.0, -1.0)

    @property
    def n_max(self) -> int:
        """Largest radial index used, M + N."""
        return self.max_harmonic + self.states_per_harmonic

    # ------------------------------------------------------------------ radial shapes
    @cached_property
    def shapes(self) -> tuple[tuple[int, int], ...]:
        """Distinct radial shapes (m, n) in cosine-block order (length (M+1)·N)."""
        return tuple((s.m, s.n) for s in self._states if s.part == "c")

    @cached_property
    def shape_index(self) -> np.ndarray:
        """For each state, the index of its radial shape in :attr:`shapes`."""
        pos = {mn: i for i, mn in enumerate(self.shapes)}
        return np.array([pos[(s.m, s.n)] for s in self._states], dtype=int)

    def index(self, m: int, n: int, part: Part = "c") -> int:
        """Position of state (m, n, part) in the state vector (KeyError if absent)."""
        try:
            return self._index_map[(int(m), int(n), part)]
        except KeyError:
            raise KeyError(f"state m={m}, n={n}, part={part!r} is not in {self!r}") from None

    @cached_property
    def _index_map(self) -> dict[tuple[int, int, str], int]:
        return {(s.m, s.n, s.part): i for i, s in enumerate(self._states)}

    def harmonic_slice(self, m: int, part: Part = "c") -> slice:
        """Contiguous slice of the N states of harmonic m (cosine or sine part)."""
        start = self.index(m, m + 1, part)
        return slice(start, start + self.states_per_harmonic)
