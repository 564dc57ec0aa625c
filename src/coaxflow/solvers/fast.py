r"""Solver ``fast``: exact exponential stepping with a compiled convolution window (§3.2).

The full derivation, the cost model and the measured figures are in ``docs/performance.md``;
this is the summary.

The scheme
----------
On the grid ``t_n = n h`` with ``d̄ = (N + φ) h`` (``N ≥ 4`` whole steps and a fraction
``0 ≤ φ < 1``, :func:`step_grid`), write the state equation of :class:`~coaxflow.system.DelaySystem`
as ``ẋ = A x + g_s(t) + B u(t)`` with

.. math::

    g_s(t) = A_d\,x(t-\bar d) + E\,c(t) + E_T\,\delta_T .

**State step** (variation of constants, exact for the linear part):

.. math::

    x_{n+1} = \Phi_n x_n + \int_{t_n}^{t_{n+1}} \Phi(t_{n+1}, \tau)\,[g_s(\tau) + B u(\tau)]\,d\tau ,

with ``g_s`` held by the cubic Hermite polynomial through ``g_s`` and ``ġ_s`` at both ends of the
step and ``u`` by the Lagrange cubic through the input samples around the step.  ``ġ_s`` needs
nothing new: ``ġ_s = A_d ẋ(t−d̄) + E ċ`` and, differentiating the window under the integral,

.. math::

    \dot c(t) = e^{-\Lambda\bar d} K f(t) - K f(t-\bar d) + \Lambda\,[c(t) - e^{-\Lambda\bar d}\delta_T] ,

the forward-time co-state equation (eqs. 3.14, 3.20) read along the window.  For constant
coefficients ``Φ_n = e^{Ah}`` and the moment integrals come from one Van Loan block exponential;
for periodic ones (finite blades, period ``T = P h``) each of the ``P`` phases has its own
transition matrix and moments, integrated once at set-up (Gauss–Legendre collocation of the
adjoint transition, :mod:`coaxflow.solvers._fast_moments`; DOP853 is kept there as the reference).  A delay with a
fraction ``φ > 0`` reads ``x(t − d̄)`` and ``f(t − d̄)`` from the Hermite and Lagrange interpolants
of the stored history.

**Co-state window** (eqs. 3.35-3.36 in matrix form, kernel ``e^{−Λu} K``):

.. math::

    c(t_n) = e^{-\Lambda\bar d}\,\delta_T + \sum_k W_k\, f_{n-N+k},

the exact integral of the piecewise-cubic interpolant of the stored loads against the kernel
(the far-end partial interval of length ``φh`` included).  The interior of the sum is kept by
block sums (prefix of the newest block, aggregates of the full ones, backward-Horner suffixes of
the oldest) that use only the contracting powers ``e^{−Λah}``, so a step costs the same for any
``d̄/dt``; the few end nodes are direct products.  When ``Λ``'s eigenvectors are well conditioned
the co-states are carried in modal coordinates, where every propagator is a diagonal and every
weight is ``W_k = diag(w_k) K``: the kernel then stores ``κ_j = K f_j`` once per node and reads
the window as ``Σ_k w_k ⊙ κ_{n−N+k}``, ``n_c`` multiply-adds per node instead of ``n_c²``.  The
growing factor ``e^{+Λh}`` never appears.

**Implicit coupling.**  ``c(t_{n+1})`` depends on the newest load ``f_{n+1} = G x_{n+1} + H u_{n+1}``
and ``x_{n+1}`` on ``c(t_{n+1})``, ``ċ(t_{n+1})``; all linear, so ``f_{n+1} = (I − G Z)⁻¹ (G q + H u)``
with ``x_{n+1} = q + Z f_{n+1}`` and a precomputed ``(I − G Z)⁻¹ [G | H]`` per phase.

**Start from rest and breakpoints.**  Everything is zero before ``t = 0`` (§3.2.4); the load jumps
at ``t = 0``, ``x(t − d̄)`` and ``c`` kink at ``d̄``, ``ẍ`` and ``f''`` jump at ``d̄`` and ``2d̄``.
Load stencils never cross ``0`` or ``d̄``; a breakpoint inside a step (``φ > 0``) is integrated
exactly by its own correction terms.  After ``t ≈ 2d̄ + 4h`` a step is a fixed set of dense
products.

**Order.**  Fourth order in ``h`` for inputs smooth for ``t > 0``, with whole or fractional delays,
constant or periodic coefficients (``tests/test_fast.py``, ``tests/test_solvers.py``).
"""

from __future__ import annotations

import time

import numpy as np
from tqdm.auto import tqdm

from coaxflow.solvers._fast_layout import BAD_INPUT, OK
from coaxflow.solvers._fast_plan import FastPlan, build_plan, step_grid, window_steps
from coaxflow.solvers._fast_specialise import KERNELS, default_kernel, kernel_for
from coaxflow.solvers.base import Solver
from coaxflow.solvers.trajectory import Trajectory
from coaxflow.system import DelaySystem

__all__ = ["FastSolver", "build_plan", "window_steps", "step_grid", "FastPlan", "fast_trajectory", "CHUNK_SECONDS", "KERNELS",
           "kernel_for", "default_kernel", "OK", "BAD_INPUT"]

#: A compiled run returns to Python about this often (interrupts, progress bar).
CHUNK_SECONDS = 0.5


def fast_trajectory(plan: FastPlan, u: np.ndarray, *, progress: bool = False, kernel: str = "generic") -> Trajectory:
    """Run the compiled loop of ``plan`` on input samples ``u`` (shape (n_steps+1, p), node-wise).

    ``kernel``: ``"generic"`` (one compiled kernel for every plan) or ``"specialised"`` (the same
    kernel compiled for this plan's sizes: about half the time per step at N = 10, after a
    one-off compilation of about 14 s that numba caches on disk; see
    :mod:`coaxflow.solvers._fast_specialise`).

    The loop runs in chunks of about :data:`CHUNK_SECONDS` so that Ctrl-C and a progress bar
    work on long runs.  Raises :class:`FloatingPointError` with the time at which a non-finite
    value appeared.
    """
    kern = kernel_for(plan, kernel)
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
    S = plan.new_state()
    k, chunk = 0, 256
    with tqdm(total=n_steps + 1, disable=not progress, desc="fast", unit="step", leave=False) as bar:
        while k <= n_steps:
            k1 = min(n_steps + 1, k + chunk)
            t0 = time.perf_counter()
            bad = kern.solve_loop(plan.F, plan.I, S, u, k, k1, X, XDL, C)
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


class FastSolver(Solver):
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
        """:func:`step_grid`'s rule; raises :class:`~coaxflow.solvers.base.StepSizeError`."""
        step_grid(delay, dt, period)

    def __call__(self, system: DelaySystem, inputs, delta_T, *, dt: float, n_steps: int, progress: bool = False, model=None):
        plan = build_plan(system, dt, delta_T)  # refuses a dt that does not divide the period to 1e-9
        t = plan.dt * np.arange(n_steps + 1)
        u = np.asarray(inputs(t), dtype=float)
        if u.shape != (n_steps + 1, system.n_inputs):
            raise ValueError(f"inputs(t) must return shape ({n_steps + 1}, {system.n_inputs}), got {u.shape}")
        return fast_trajectory(plan, u, progress=progress)
