"""Pitch input signals ``u(t)`` (rad) as functions of nondimensional time ``t = Ωt``.

All signals are zero before ``t = 0``: the rotors start from rest (§3.2.4).  A signal is any
callable mapping an array of times of shape ``(nt,)`` to inputs of shape ``(nt, p)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Step", "Ramp", "Sinusoid", "WithFixed"]


@dataclass(frozen=True)
class Step:
    """Step of the collective pitch at ``t = 0`` to ``values`` (rad, one per rotor), eq. 3.8."""

    values: tuple[float, ...]

    def __call__(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.where(t[:, None] >= 0.0, np.asarray(self.values, dtype=float)[None, :], 0.0)

    @property
    def final(self) -> np.ndarray:
        """Input held as ``t → ∞`` (for steady-state terminal conditions)."""
        return np.asarray(self.values, dtype=float)


@dataclass(frozen=True)
class Ramp:
    """Linear ramp from 0 at ``t = 0`` to ``values`` (rad) at ``t = duration``, then held."""

    values: tuple[float, ...]
    duration: float

    def __call__(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        frac = np.clip(t / self.duration, 0.0, 1.0)
        return frac[:, None] * np.asarray(self.values, dtype=float)[None, :]

    @property
    def final(self) -> np.ndarray:
        return np.asarray(self.values, dtype=float)


@dataclass(frozen=True)
class Sinusoid:
    """``mean + amplitude·sin(frequency·t + phase)`` for ``t ≥ 0`` (rad; frequency per unit Ωt)."""

    mean: tuple[float, ...]
    amplitude: tuple[float, ...]
    frequency: float
    phase: float = 0.0

    def __call__(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        m = np.asarray(self.mean, dtype=float)[None, :]
        a = np.asarray(self.amplitude, dtype=float)[None, :]
        val = m + a * np.sin(self.frequency * t[:, None] + self.phase)
        return np.where(t[:, None] >= 0.0, val, 0.0)

    @property
    def final(self) -> np.ndarray:
        """The mean input: steady terminal conditions use the mean load."""
        return np.asarray(self.mean, dtype=float)


@dataclass(frozen=True)
class WithFixed:
    """A pitch signal followed by fixed inputs (e.g. the climb η) that step on at ``t = 0``."""

    signal: object
    fixed: tuple[float, ...]

    def __call__(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        on = (t[:, None] >= 0.0) * np.asarray(self.fixed, dtype=float)[None, :]
        return np.hstack([self.signal(t), on])

    @property
    def final(self) -> np.ndarray:
        return np.concatenate([self.signal.final, np.asarray(self.fixed, dtype=float)])
