"""Solvers for :class:`~coaxflow.system.DelaySystem`: one entry point, a registry of methods.

``solve(system, inputs=..., terminal=..., method=..., dt=..., t_end=...)`` returns a
:class:`~coaxflow.solvers.trajectory.Trajectory`.  Methods:

* ``"march"`` — reference: forward RK4, co-states re-marched backward by RK4 at every stage
  (the dissertation's approach, §3.2.2);
* ``"convolution"`` — forward RK4, co-states by trapezoid quadrature of the exact convolution
  kernel (§3.2.3);
* ``"fast"`` — exact exponential stepping with a cubic Hermite hold, co-states as a compiled
  dot product of the stored load history with the exact window weights (eqs. 3.35-3.36);
  fourth order, cost per step independent of elapsed time (:mod:`coaxflow.solvers.fast`).

A solver knows nothing of rotors: it integrates the matrices it is given.  What every solver
shares (:class:`~coaxflow.solvers.base.Solver`, :class:`~coaxflow.solvers.base.StepSizeError`,
the registry :data:`SOLVERS`) is in :mod:`coaxflow.solvers.base`; this package registers them.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from coaxflow.solvers._rk4 import integrate_rk4
from coaxflow.solvers.base import SOLVERS, Solver, StepSizeError, register
from coaxflow.solvers.convolution import TrapezoidConvolution
from coaxflow.solvers.fast import FastSolver
from coaxflow.solvers.march import BackwardMarch
from coaxflow.solvers.trajectory import Trajectory
from coaxflow.system import DelaySystem

__all__ = ["solve", "SOLVERS", "Solver", "Trajectory", "grid_steps", "StepSizeError", "rk4_stable_step"]


def _rk4_amplification(z: np.ndarray) -> np.ndarray:
    """|R(z)| of classical RK4, R(z) = 1 + z + z²/2 + z³/6 + z⁴/24."""
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


def rk4_stable_step(eigenvalues: np.ndarray) -> float:
    """Largest step for which RK4 is stable on every decaying mode ``e^{λt}`` (Re λ < 0).

    Growing modes (Re λ ≥ 0) are the system's own behaviour, not a step-size matter, and are
    left out.  Found by bisection on ``max |R(λ h)| ≤ 1``; ``inf`` if no mode decays.
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    lam = lam[lam.real < -1e-14]
    if lam.size == 0:
        return math.inf
    ok = lambda h: np.all(_rk4_amplification(lam * h) <= 1.0 + 1e-12)  # noqa: E731
    lo, hi = 0.0, 2.8 / np.max(np.abs(lam))
    while ok(hi):
        lo, hi = hi, 2.0 * hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def _rk4_eigenvalues(system: DelaySystem) -> np.ndarray:
    """Eigenvalues of A (at a few phases for periodic systems) that bound RK4's step."""
    if not system.is_periodic:
        return np.linalg.eigvals(system.A)
    T = system.dynamics_period
    return np.concatenate([np.linalg.eigvals(system.block("A", t)) for t in np.linspace(0.0, T, 8, endpoint=False)])


class _RK4Solver(Solver):
    """A reference solver: RK4 states with a pluggable co-state window strategy."""

    periodic = True

    def __init__(self, name: str, strategy: type, order: int):
        self.name, self.strategy, self.order = name, strategy, order

    def __call__(self, system, inputs, delta_T, *, dt, n_steps, progress, model=None):
        # RK4 marches the states forward, and (march) the co-states backward with −Λ_v.
        eig = _rk4_eigenvalues(system)
        if self.strategy is BackwardMarch:
            eig = np.concatenate([eig, -np.linalg.eigvals(system.window.generator)])
        h_max = rk4_stable_step(eig)
        if dt > h_max:
            raise StepSizeError(
                f"{self.name}: RK4 is unstable at dt = {dt:g} for this system (stable for dt ≤ {h_max:.4g}); "
                "reduce dt or use method = 'fast'"
            )
        win = self.strategy(system, delta_T, inputs, dt)
        return integrate_rk4(
            system, inputs, delta_T, dt=dt, n_steps=n_steps, window=win, method=self.name, progress=progress
        )


class _ClosedForm(Solver):
    """``closed-form``: the model's own exact solution (eqs. 3.33-3.34 for the single rotor)."""

    name = "closed-form"
    order = None
    needs_closed_form = True

    def __call__(self, system, inputs, delta_T, *, dt, n_steps, progress, model=None):
        if model is None or not hasattr(model, "closed_form_trajectory"):
            raise ValueError("method 'closed-form' needs a model with a closed-form solution")
        t = dt * np.arange(n_steps + 1)
        return model.closed_form_trajectory(t, float(inputs.final[0]), delta_T)


register(_RK4Solver("march", BackwardMarch, 4))
register(_RK4Solver("convolution", TrapezoidConvolution, 2))
register(FastSolver())
register(_ClosedForm())


def grid_steps(dt: float, t_end: float) -> int:
    """Number of steps of size ``dt`` that reach ``t_end`` (which must be a multiple of ``dt``)."""
    n = round(t_end / dt)
    if n < 1 or not math.isclose(n * dt, t_end, rel_tol=1e-9, abs_tol=1e-12):
        raise ValueError(f"t_end = {t_end} must be a positive integer multiple of dt = {dt}")
    return n


def solve(
    system: DelaySystem,
    *,
    inputs: Callable,
    terminal: np.ndarray,
    method: str = "fast",
    dt: float,
    t_end: float,
    progress: bool = False,
    model=None,
) -> Trajectory:
    """Integrate ``system`` from rest at ``t = 0`` to ``t_end`` on a grid of step ``dt``.

    Parameters
    ----------
    inputs : callable
        ``u(t)`` for an array of nondimensional times, shape (nt, p), zero for ``t < 0``.
    terminal : (nc,) array
        Terminal value ``δ_T`` of the co-states at the current time (zero or steady).
    method : str
        A key of :data:`SOLVERS`.
    dt, t_end : float
        Step and final time (nondimensional, Ωt).
    model : optional
        The model, for ``method = "closed-form"``.

    Returns
    -------
    Trajectory
        States, co-state windows and outputs on the grid ``t = 0, dt, …, t_end``.

    Raises
    ------
    ValueError
        Unknown method, or ``t_end`` not a whole multiple of ``dt``.
    StepSizeError
        ``dt`` not accepted by the method for this delay (and period).

    Examples
    --------
    >>> import numpy as np
    >>> from coaxflow import parse_config
    >>> from coaxflow.models import build_model
    >>> from coaxflow.solvers import solve
    >>> system = build_model(parse_config({"model": {"kind": "poc-single", "k": 1.0}})).system()
    >>> traj = solve(system, inputs=lambda t: np.ones((np.size(t), 1)), terminal=np.zeros(1),
    ...              method="march", dt=0.05, t_end=1.0)
    >>> traj.t.shape
    (21,)
    """
    try:
        solver = SOLVERS[method]
    except KeyError:
        raise ValueError(f"unknown method {method!r}; choose one of {sorted(SOLVERS)}") from None
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt must be positive, got {dt}")
    solver.check_system(system)
    solver.check_step(dt=dt, delay=system.delay, period=system.dynamics_period)
    n_steps = grid_steps(dt, t_end)
    delta_T = np.asarray(terminal, dtype=float).reshape(system.n_costates)
    return solver(system, inputs, delta_T, dt=dt, n_steps=n_steps, progress=progress, model=model)
