r"""Solver ``fast``: exact exponential stepping with a compiled convolution window (§3.2).

The scheme
----------
On the grid ``t_n = n h`` with ``d̄ = N h`` (``N`` an integer ≥ 4, see :func:`window_steps`), write
the state equation of :class:`~coaxflow.system.DelaySystem` as ``ẋ = A x + g_s(t) + B u(t)`` with

.. math::

    g_s(t) = A_d\,x(t-\bar d) + E\,c(t) + E_T\,\delta_T .

**State step** (variation of constants, exact for the linear part):

.. math::

    x_{n+1} = e^{Ah} x_n + \int_0^h e^{A(h-\tau)}\,[g_s(t_n+\tau) + B u(t_n+\tau)]\,d\tau ,

with ``g_s`` held by the cubic Hermite polynomial through ``g_s`` and ``ġ_s`` at both ends of the
step, and ``u`` by the Lagrange cubic through the input samples around the step.  The
derivative needs no extra information: ``ġ_s = A_d ẋ(t−d̄) + E ċ`` and, differentiating the
window (eq. 3.35 in matrix form) under the integral sign,

.. math::

    \dot c(t) = e^{-\Lambda\bar d} K f(t) - K f(t-\bar d) + \Lambda\,[c(t) - e^{-\Lambda\bar d}\delta_T] ,

the forward-time co-state equation (eqs. 3.14, 3.20) read along the window.  All integrals of
``e^{A(h−τ)}`` against the polynomial basis come from one Van Loan block exponential, so the step
is exact for inputs and loads that are cubic over the step.

**Co-state window** (eqs. 3.35-3.36, the convolution of the upper rotor's load with the impulse
response ``g = λ e^{−λ(d−τ)}``, in matrix form with the kernel ``e^{−Λu} K``):

.. math::

    c(t_n) = e^{-\Lambda\bar d}\,\delta_T + \sum_{k=0}^{N} W_k\, f_{n-N+k}, \qquad
    W_k = \sum_{\text{intervals } a} e^{-\Lambda a h} \int_0^1 h\,e^{-\Lambda h\sigma}\,\ell_{a,k}(\sigma)\,d\sigma\; K ,

the exact integral of the piecewise-cubic interpolant ``Σ ℓ_{a,k} f_k`` of the stored load history
(centred four-node stencils, shifted inward at the window ends) against the kernel.  It is a
direct dot product over a ring buffer of the last ``N + 1`` loads (one contiguous matrix-vector
product over a doubled ring), contracting propagators only: the window is never slid with the
growing factor ``e^{+Λh}``, whose round-off amplification diverges within a few delays.

**Implicit coupling.**  ``c(t_{n+1})`` depends on the newest load ``f_{n+1} = G x_{n+1} + H u_{n+1}``
(weight ``W_N``), and ``x_{n+1}`` on ``c(t_{n+1})`` and ``ċ(t_{n+1})``.  Everything is linear, so with
``x_{n+1} = q + Z f_{n+1}`` the load solves ``(I − G Z) f_{n+1} = G q + H u_{n+1}`` exactly with a
precomputed inverse.

**Start from rest and breakpoints.**  Before ``t = 0`` everything is zero (§3.2.4); the pitch steps
on at ``t = 0``, so the load jumps there, the delayed terms kink at ``t = d̄`` (the load's second
derivative jumps there), and so on.  With ``d̄ = N h`` these breakpoints are nodes.  The Hermite
hold uses one-sided values at them (``ẋ(0⁻) = f(0⁻) = 0``), interval stencils of the load never
cross ``t = 0`` or ``t = d̄`` (lower degree where a segment holds fewer than four nodes, for a few
steps), and intervals before ``t = 0`` carry no load.  These transient stencils are applied as
corrections to the fixed dot product for ``t < 2d̄ + 4h`` only; afterwards a step is the fixed set
of dense operations, whatever the elapsed time.

**Order.**  Fourth order in ``h`` for inputs smooth for ``t > 0`` (steps, sinusoids; a ramp's corner
between nodes costs accuracy locally).  Measured in ``docs/performance.md`` and
``tests/test_fast.py``.

Periodic coefficients (finite blades, next)
-------------------------------------------
With azimuth-dependent matrices ``A(ψ)``, ``A_d(ψ)``, ``E(ψ)``, ``B(ψ)``, ``G(ψ)``, ``H(ψ)`` of period
``T = 2π/Q`` the same scheme takes ``T = P h`` (``P`` an integer, like ``N``) and per-phase matrices:
the state step over ``[t_n, t_{n+1}]`` uses the transition matrix and the polynomial-moment
integrals of phase ``n mod P`` (computed once, e.g. by a Magnus expansion or fine sub-stepping of
the variational equations), and the implicit-coupling inverse of that phase; the load history is
stored already mapped (``f_k = G(ψ_k) x_k + H(ψ_k) u_k``), so the window weights stay fixed as long
as the co-state generator ``Λ = v M⁻¹D`` and ``K`` are constant, which they are for the Peters–He
inflow matrices.  Memory grows by ``P`` copies of the step matrices; the per-step cost does not
change.  Only constant coefficients are implemented now.
"""

from __future__ import annotations

import time

import numpy as np
from tqdm.auto import tqdm

from coaxflow.solvers import _fast_kernel as K
from coaxflow.solvers._fast_plan import FastPlan, build_plan, step_grid, window_steps
from coaxflow.solvers.trajectory import Trajectory
from coaxflow.system import DelaySystem

__all__ = ["FastSolver", "build_plan", "window_steps", "step_grid", "FastPlan", "fast_trajectory", "CHUNK_SECONDS"]

#: A compiled run returns to Python about this often (interrupts, progress bar).
CHUNK_SECONDS = 0.5


def fast_trajectory(plan: FastPlan, u: np.ndarray, *, progress: bool = False) -> Trajectory:
    """Run the compiled loop of ``plan`` on input samples ``u`` (shape (n_steps+1, p), node-wise).

    The loop runs in chunks of about :data:`CHUNK_SECONDS` so that Ctrl-C and a progress bar
    work on long runs.  Raises :class:`FloatingPointError` with the time at which a non-finite
    value appeared.
    """
    u = np.ascontiguousarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] != plan.p or u.shape[0] < 2:
        raise ValueError(f"inputs must have shape (n_steps + 1, {plan.p}), got {u.shape}")
    if not np.all(np.isfinite(u)):
        bad = int(np.argmax(~np.all(np.isfinite(u), axis=1)))
        raise ValueError(f"inputs are non-finite at t = {bad * plan.dt:.6g}")
    n_steps = u.shape[0] - 1
    X = np.empty((n_steps + 1, plan.n))
    XDL = np.empty((n_steps + 1, plan.nd))
    C = np.empty((n_steps + 1, plan.nc))
    S = np.zeros(plan.state_len)
    k, chunk = 0, 256
    with tqdm(total=n_steps + 1, disable=not progress, desc="fast", unit="step", leave=False) as bar:
        while k <= n_steps:
            k1 = min(n_steps + 1, k + chunk)
            t0 = time.perf_counter()
            bad = K.solve_loop(plan.F, plan.I, S, u, k, k1, X, XDL, C)
            if bad:
                raise FloatingPointError(
                    f"fast: non-finite state or co-state at t = {bad * plan.dt:.6g}; the system is unstable"
                )
            bar.update(k1 - k)
            spent = time.perf_counter() - t0
            chunk = int(min(max(chunk * 2 if spent < CHUNK_SECONDS / 2 else chunk, 256), 1 << 22))
            k = k1
    t = plan.dt * np.arange(n_steps + 1)
    x_delay = np.zeros_like(X)
    x_delay[:, plan.dcols] = XDL
    if plan.costate_map is not None:  # back from modal co-state coordinates
        C = C @ plan.costate_map.T
    return Trajectory(t=t, x=X, x_delay=x_delay, costate=C, terminal=plan.delta_T.copy(), u=u, method="fast")


class FastSolver:
    """``SOLVERS["fast"]``: builds the plan, samples the inputs on the grid, runs the compiled loop.

    Order 4; periodic coefficients (dt must divide their period); any dt ≤ d̄/4 (the fraction
    of the delay is handled).  The inputs are sampled at the nodes only (``u(0)`` is taken as the
    value just after the start, ``u(0⁺)``); between nodes they are the Lagrange cubic through the
    surrounding samples (the whole input history is known in advance here; the real-time
    :class:`~coaxflow.stepper.Stepper` uses only past samples).
    """

    name = "fast"
    order = 4
    periodic = True
    needs_closed_form = False

    def check_step(self, *, dt: float, delay: float, period: float | None) -> None:
        from coaxflow.solvers import StepSizeError

        try:
            step_grid(delay, dt, period)
        except ValueError as err:
            raise StepSizeError(str(err), getattr(err, "suggested", None)) from None

    def check_system(self, system: DelaySystem) -> None:
        return None

    def __repr__(self) -> str:
        return "<solver 'fast': order 4, periodic True>"

    def __call__(self, system: DelaySystem, inputs, delta_T, *, dt: float, n_steps: int, progress: bool = False, model=None):
        plan = build_plan(system, dt, delta_T)
        if abs(plan.dt - dt) > 1e-9 * dt:
            from coaxflow.solvers import StepSizeError

            raise StepSizeError(f"fast: dt = {dt:g} does not divide the period; use dt = {plan.dt:.10g}")
        t = plan.dt * np.arange(n_steps + 1)
        u = np.asarray(inputs(t), dtype=float)
        if u.shape != (n_steps + 1, system.n_inputs):
            raise ValueError(f"inputs(t) must return shape ({n_steps + 1}, {system.n_inputs}), got {u.shape}")
        return fast_trajectory(plan, u, progress=progress)
