"""Disk velocities as linear maps of a model's stored signals (eqs. 4.12-4.17, 5.27-5.30).

A multi-state model states its disk velocities once, as :class:`VelocityMaps` at any points
(r̄, ψ) (:meth:`coaxflow.models.base.RotorModel.velocity_maps`); the model's velocity outputs
(:meth:`VelocityMaps.forms`), :func:`coaxflow.solution.velocity_profile` and
:func:`coaxflow.contours.disk_field` (:meth:`VelocityMaps.evaluate`) all use them.
"""

from __future__ import annotations

import functools
import operator
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Mapping

import numpy as np

if TYPE_CHECKING:
    from coaxflow.system import LinearForm

__all__ = ["VelocityMaps"]


@dataclass(frozen=True, eq=False)
class VelocityMaps:
    """Linear maps from stored signals to the disk velocities at points (r̄, ψ) (eqs. 4.12-4.17, 5.27-5.30).

    Attributes
    ----------
    r, psi_deg : (npts,) arrays
        The points: radius r̄ = r/R in [0, 1] and fixed-frame azimuth ψ (deg).
    components : mapping
        ``{component: {signal: matrix}}``: component ``V_XY`` (velocity on disk X due to rotor
        Y, per ΩR) is ``Σ_signal signal @ matrix.T`` with ``matrix`` of shape (npts, size of the
        signal).  Signals are named as the result variables that store them (``alpha_U``,
        ``alpha_U_delayed``, ``delta_U``, ``delta_U_terminal``, …).
    totals : mapping
        ``{total: (component, …)}``: ``V_U = V_UU + V_UL`` and ``V_L = V_LL + V_LU`` (eqs. 4.67-4.68,
        5.15-5.16).
    """

    r: np.ndarray
    psi_deg: np.ndarray
    components: Mapping[str, Mapping[str, np.ndarray]]
    totals: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    def __post_init__(self):
        comps = {k: MappingProxyType(dict(v)) for k, v in self.components.items()}
        object.__setattr__(self, "components", MappingProxyType(comps))
        object.__setattr__(self, "totals", MappingProxyType({k: tuple(v) for k, v in self.totals.items()}))
        for total, parts in self.totals.items():
            missing = [p for p in parts if p not in comps]
            if missing:
                raise ValueError(f"total {total} sums unknown components {missing}")

    @property
    def names(self) -> tuple[str, ...]:
        """Every velocity the maps give: the components, then the totals."""
        return tuple(self.components) + tuple(self.totals)

    @property
    def signals(self) -> tuple[str, ...]:
        """The stored signals the maps read."""
        return tuple(dict.fromkeys(s for c in self.components.values() for s in c))

    def _assemble(self, term) -> dict:
        """``{velocity: Σ_signal term(signal, matrix)}`` over the components, then the totals (left folds)."""
        out = {name: functools.reduce(operator.add, (term(s, mat) for s, mat in parts.items()))
               for name, parts in self.components.items()}  # fmt: skip
        for name, parts in self.totals.items():
            out[name] = functools.reduce(operator.add, (out[p] for p in parts))
        return out

    def _require(self, signals: Mapping) -> None:
        missing = [s for s in self.signals if s not in signals]
        if missing:
            raise KeyError(f"velocity maps need the signals {', '.join(missing)}")

    def evaluate(self, signals: Mapping[str, np.ndarray], names=None) -> dict[str, np.ndarray]:
        """The velocities from signal arrays of shape (..., size): each result has shape (..., npts).

        Signals of different leading shapes broadcast (a terminal value over ``state`` against a
        history over (``t``, ``state``)).  ``names``: only these velocities (components or totals),
        the same numbers summed in place, so a long history holds fewer arrays at once.
        """
        self._require(signals)
        term = lambda s, mat: np.asarray(signals[s], dtype=float) @ mat.T  # noqa: E731
        if names is None:
            return self._assemble(term)
        return {name: self._only(term, name) for name in names}

    def _only(self, term, name: str) -> np.ndarray:
        """One velocity, as :meth:`_assemble` sums it (the same left folds), accumulated in place."""
        if name in self.totals:
            return functools.reduce(_add_into, (self._only(term, p) for p in self.totals[name]))
        if name not in self.components:
            raise KeyError(f"no velocity {name!r} in the maps (they give {', '.join(self.names)})")
        return functools.reduce(_add_into, (term(s, mat) for s, mat in self.components[name].items()))

    def evaluate_pointwise(self, signals: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The velocities when each point has its own signal values: ``signals[s]`` of shape
        (npts, size) (e.g. the states at the time each blade point is taken); results (npts,)."""
        self._require(signals)
        return self._assemble(lambda s, mat: np.einsum("ps,ps->p", mat, np.asarray(signals[s], dtype=float)))

    def reduce(self, weight) -> "VelocityMaps":
        """The maps of a weighted sum over the points (``weight`` of shape (npts,)): one point, e.g.
        a disk mean (its ``r``, ``psi_deg`` are NaN)."""
        w = np.asarray(weight, dtype=float).reshape(1, -1)
        comps = {name: {s: w @ mat for s, mat in parts.items()} for name, parts in self.components.items()}
        return VelocityMaps(r=np.full(1, np.nan), psi_deg=np.full(1, np.nan), components=comps, totals=self.totals)

    def forms(self, selectors: Mapping[str, "LinearForm"]) -> dict[str, "LinearForm"]:
        """The same maps as :class:`~coaxflow.system.LinearForm` outputs of a delay system.

        ``selectors`` gives the form that selects each signal (``{"alpha_U": sp.x(slice(0, S)),
        "delta_U": sp.c(), …}``).
        """
        return self._assemble(lambda s, mat: mat @ selectors[s])


def _add_into(acc: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``acc + b``, into ``acc`` (a fresh product of :meth:`VelocityMaps._only`) when it has the sum's shape."""
    if acc.shape == np.broadcast_shapes(acc.shape, b.shape):
        acc += b
        return acc
    return acc + b
