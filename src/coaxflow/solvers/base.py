"""What every solver shares: the :class:`Solver` interface, its registry and :class:`StepSizeError`.

A solver is an object registered in :data:`SOLVERS` under its ``[solver] method`` name
(:func:`register`); :func:`coaxflow.solvers.solve` looks it up, lets it check the system and the
step, and calls it.  This module imports no solver, so each solver module can derive from
:class:`Solver` without an import cycle; the package ``coaxflow.solvers`` registers them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover - annotations only
    from coaxflow.solvers.trajectory import Trajectory
    from coaxflow.system import DelaySystem

__all__ = ["Solver", "StepSizeError", "SOLVERS", "register"]


class StepSizeError(ValueError):
    """The step ``dt`` is unusable for the chosen method (stability or grid); ``suggested`` is a
    step that works, when one is known."""

    def __init__(self, message: str, suggested: float | None = None):
        super().__init__(message)
        self.suggested = suggested


class Solver:
    """A registered solution method: what it is, what it supports, and the rule its step obeys.

    Attributes
    ----------
    name : str
        The ``[solver] method`` key.
    order : int or None
        Global order of accuracy in ``dt`` for inputs smooth after ``t = 0`` (None: exact).
    periodic : bool
        Whether it integrates systems with periodic coefficients (finite blades).
    needs_closed_form : bool
        Whether it needs the model's closed-form solution (only some kinds have one).
    """

    name: str = ""
    order: int | None = None
    periodic: bool = False
    needs_closed_form: bool = False

    def check_step(self, *, dt: float, delay: float, period: float | None) -> None:
        """Raise :class:`StepSizeError` (naming a step that works) if ``dt`` cannot be used."""
        if not (dt > 0 and math.isfinite(dt)):
            raise StepSizeError(f"dt must be positive, got {dt}")

    def check_system(self, system: DelaySystem) -> None:
        """Raise :class:`StepSizeError` naming the registered solvers that take ``system`` if this
        one does not (periodic coefficients)."""
        if system.is_periodic and not self.periodic:
            raise StepSizeError(f"method '{self.name}' does not integrate periodic systems; use one of "
                                f"{', '.join(sorted(k for k, v in SOLVERS.items() if v.periodic))}")

    def __call__(self, system, inputs, delta_T, *, dt, n_steps, progress, model=None) -> Trajectory:  # pragma: no cover
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<solver {self.name!r}: order {self.order}, periodic {self.periodic}>"


#: The registered solvers by method name (filled by :mod:`coaxflow.solvers`).
SOLVERS: dict[str, Solver] = {}


def register(solver: Solver) -> Solver:
    """Add ``solver`` to :data:`SOLVERS` under its name (refusing a name taken twice); return it."""
    if solver.name in SOLVERS:
        raise ValueError(f"a solver named {solver.name!r} is already registered")
    SOLVERS[solver.name] = solver
    return solver
