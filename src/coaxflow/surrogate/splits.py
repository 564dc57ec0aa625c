"""Train/test splits of the Chapter 7 table (§7.4).

* ``random:F`` holds out a fraction F of the rows, drawn at random with the seed (§7.4.1, the
  test sizes of Figs. 7-5 to 7-7): ⌈F·n⌉ test rows.
* ``intermediate:DR`` trains on the rows whose r̄ is a multiple of Δr̄ = DR and tests on the others
  (§7.4.2: "if Δr̄ = 0.02 the training data would contain all data points with r̄ = 0, 0.02, …, 1").
  A radius counts as a multiple when r̄/Δr̄ is within 1e-6 of a whole number, so 0.35/0.05 =
  6.999999999999999 is one and 0.07000000000000001/0.05 is not.

F and DR must lie in (0, 1); a split that would leave no training or no test row is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coaxflow.surrogate.data import SurrogateError

__all__ = ["Split", "parse_split", "MULTIPLE_TOL"]

MULTIPLE_TOL = 1e-6
KINDS = ("random", "intermediate")


@dataclass(frozen=True)
class Split:
    """A split rule; :meth:`masks` applies it to a frame."""

    kind: str
    value: float

    def __post_init__(self):
        if self.kind not in KINDS:
            raise SurrogateError(f"split: unknown kind {self.kind!r} (expected one of {', '.join(KINDS)})")
        v = self.value
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 < v < 1.0):
            raise SurrogateError(f"split: {self.kind} value must be in (0, 1), got {v!r}")

    def __str__(self) -> str:
        return f"{self.kind}:{self.value:g}"

    def masks(self, frame, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Boolean (train, test) masks over the rows of ``frame`` (complementary)."""
        n = len(frame)
        if self.kind == "random":
            n_test = math.ceil(self.value * n)
            test = np.zeros(n, dtype=bool)
            test[np.random.default_rng(seed).permutation(n)[:n_test]] = True
        else:
            if "r" not in frame.columns:
                raise SurrogateError("data: missing column 'r'")
            test = ~on_multiples(frame["r"].to_numpy(dtype=float), self.value)
        train = ~test
        if not train.any() or not test.any():
            raise SurrogateError(f"split {self}: leaves {'no training' if not train.any() else 'no test'} rows "
                                 f"in {n} rows")
        return train, test


def on_multiples(r: np.ndarray, step: float) -> np.ndarray:
    """True where r is a whole multiple of ``step`` (to :data:`MULTIPLE_TOL` in r/step)."""
    q = np.asarray(r, dtype=float) / step
    return np.abs(q - np.round(q)) < MULTIPLE_TOL


def parse_split(text) -> Split:
    """``"random:0.2"`` → Split("random", 0.2); raise :class:`SurrogateError` naming the problem."""
    if isinstance(text, Split):
        return text
    kind, sep, value = str(text).partition(":")
    kind = kind.strip()
    if not sep or kind not in KINDS:
        raise SurrogateError(f"split: expected random:F or intermediate:DR, got {text!r}")
    try:
        v = float(value)
    except ValueError:
        raise SurrogateError(f"split: {kind} value must be a number in (0, 1), got {value!r}") from None
    return Split(kind, v)
