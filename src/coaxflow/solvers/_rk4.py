"""Classical fourth-order Runge–Kutta marching of a :class:`~coaxflow.system.DelaySystem`.

Shared by the reference solvers ``march`` and ``convolution``, which differ only in how they
obtain the delayed co-state ``c(t) = δ(t − d̄ | t)`` at each stage (a *window strategy*).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from tqdm.auto import tqdm

from coaxflow.solvers._history import History
from coaxflow.solvers._window import WindowStrategy
from coaxflow.solvers.trajectory import Trajectory
from coaxflow.system import DelaySystem

__all__ = ["integrate_rk4"]



def integrate_rk4(
    system: DelaySystem,
    inputs: Callable,
    delta_T: np.ndarray,
    *,
    dt: float,
    n_steps: int,
    window: WindowStrategy,
    method: str,
    progress: bool = False,
) -> Trajectory:
    """March ``ẋ = A x + A_d x(t−d̄) + E c + E_T δ_T + B u`` with RK4 on the grid ``t_i = i·dt``.

    ``window(t, history)`` returns ``c(t)``; it may query the history up to and slightly beyond
    the last completed node (stages inside the current step extrapolate the last interval).
    """
    n = system.n_states
    hist = History(n, dt, n_steps + 1)
    tau = system.delay
    t_grid = dt * np.arange(n_steps + 1)
    c_hist = np.zeros((n_steps + 1, system.n_costates))
    if system.is_periodic:  # coefficients at the stage time (Chapter 5)
        block = system.block

        def rhs(t, x, c):
            u = inputs(np.array([t]))[0]
            xd = hist(t - tau)[0]
            return (block("A", t) @ x + block("A_delay", t) @ xd + block("E_costate", t) @ c
                    + block("E_terminal", t) @ delta_T + block("B", t) @ u)  # fmt: skip
    else:
        const = system.E_terminal @ delta_T
        A, Ad, E, B = system.A, system.A_delay, system.E_costate, system.B

        def rhs(t, x, c):
            u = inputs(np.array([t]))[0]
            xd = hist(t - tau)[0]
            return A @ x + Ad @ xd + E @ c + const + B @ u

    with np.errstate(over="ignore", invalid="ignore"):  # blow-up is detected and reported below
        _march(hist, c_hist, t_grid, window, rhs, dt, n_steps, method, progress)

    x_delay = hist(t_grid - tau)
    return Trajectory(
        t=t_grid,
        x=hist.x.copy(),
        x_delay=x_delay,
        costate=c_hist,
        terminal=np.asarray(delta_T, dtype=float).copy(),
        u=inputs(t_grid),
        method=method,
        xdot=hist.xdot.copy(),
    )


def _march(hist, c_hist, t_grid, window, rhs, dt, n_steps, method, progress):
    """The RK4 time loop; fills ``hist`` and ``c_hist`` in place."""
    for i in tqdm(range(n_steps + 1), disable=not progress, desc=method, unit="step", leave=False):
        t = t_grid[i]
        x = hist.x[i]
        c1 = window(t, hist)
        c_hist[i] = c1
        k1 = rhs(t, x, c1)
        hist.set_derivative(i, k1)
        if i == n_steps:
            break
        c2 = window(t + 0.5 * dt, hist)
        k2 = rhs(t + 0.5 * dt, x + 0.5 * dt * k1, c2)
        k3 = rhs(t + 0.5 * dt, x + 0.5 * dt * k2, c2)
        c4 = window(t + dt, hist)
        k4 = rhs(t + dt, x + dt * k3, c4)
        x_next = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not np.all(np.isfinite(x_next)):
            raise FloatingPointError(
                f"{method}: non-finite state at t = {t + dt:.6g} (the system is unstable or dt too large)"
            )
        hist.push(x_next)

