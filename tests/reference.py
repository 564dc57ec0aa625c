"""Independent references for the solver tests: delay problems solved by the method of steps.

A scalar delay system with a co-state window,

    ẋ = a(t) x + b x(t − τ) + e c(t) + u,     c(t) = e^{−λτ} δ_T + ∫₀^τ e^{−λ(τ−s)} k f(t − s) ds,
    f = g(t) x,

has, with ``c`` as a second state, the forward equations ``ċ = λ(c − e^{−λτ}δ_T) + e^{−λτ} k f(t) − k f(t − τ)``
(the window differentiated), so on each interval ``[jτ, (j+1)τ]`` it is an ODE driven by the
previous interval's solution: the method of steps.  Each interval is integrated with DOP853 at
rtol 1e-13 (its own dense output is the history of the next), splitting exactly at the
breakpoints ``jτ``.  Nothing here shares code with the solvers.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from coaxflow.periodic import Harmonics
from coaxflow.system import DelaySystem

__all__ = ["ScalarDelayProblem", "last_period_distance", "assert_stepper_matches_run", "POC_CONFIG"]


class ScalarDelayProblem:
    """``a(t) = a0 + a1 cos(ωt)``, ``g(t) = 1 + g1 sin(ωt)`` (periodic when a1 or g1 ≠ 0), step input u."""

    def __init__(self, *, a0=-2.0, a1=0.0, b=-0.5, e=0.3, lam=2.0, k=2.0, g1=0.0, omega=3.0, tau=0.9, u=1.0, dT=0.25):
        self.a0, self.a1, self.b, self.e, self.lam, self.k, self.g1 = a0, a1, b, e, lam, k, g1
        self.omega, self.tau, self.u, self.dT = omega, tau, u, dT

    @property
    def periodic(self) -> bool:
        return bool(self.a1 or self.g1)

    @property
    def period(self) -> float:
        return 2 * np.pi / self.omega

    def system(self) -> DelaySystem:
        periodic = {}
        if self.a1:
            periodic["A"] = Harmonics.from_lists([1], [[[self.a1]]], [[[0.0]]], (1, 1))
        if self.g1:
            periodic["state_map"] = Harmonics.from_lists([1], [[[0.0]]], [[[self.g1]]], (1, 1))
        return DelaySystem.build(
            A=[[self.a0]], A_delay=[[self.b]], B=[[1.0]], E_costate=[[self.e]], delay=self.tau,
            generator=[[self.lam]], forcing=[[self.k]], state_map=[[1.0]], input_map=[[0.0]],
            state_labels=("x",), input_labels=("u",), costate_labels=("c",),
            outputs={"y": {"C": [[1.0]], "C_delay": [[0.5]], "E_costate": [[0.2]]}}, output_coords={"y": ("y",)},
            period=self.period if periodic else None, periodic=periodic,
        )  # fmt: skip

    def solve(self, t_end: float):
        """Dense solution ``t ↦ (x, c, x(t − τ))`` on [0, t_end]."""
        a = lambda t: self.a0 + self.a1 * np.cos(self.omega * t)  # noqa: E731
        g = lambda t: 1.0 + self.g1 * np.sin(self.omega * t)  # noqa: E731
        phi = np.exp(-self.lam * self.tau)
        pieces = []
        y0 = [0.0, phi * self.dT]
        j = 0
        while j * self.tau < t_end:
            prev = pieces[-1] if pieces else None

            def rhs(t, y, prev=prev):
                xd = prev(t - self.tau)[0] if prev is not None else 0.0
                f, fd = g(t) * y[0], (g(t - self.tau) * xd if prev is not None else 0.0)
                return [a(t) * y[0] + self.b * xd + self.e * y[1] + self.u,
                        self.lam * (y[1] - phi * self.dT) + phi * self.k * f - self.k * fd]

            sol = solve_ivp(rhs, (j * self.tau, (j + 1) * self.tau), y0, method="DOP853", rtol=1e-13, atol=1e-15, dense_output=True)
            pieces.append(sol.sol)
            y0 = sol.y[:, -1]
            j += 1

        def at(t):
            t = np.atleast_1d(np.asarray(t, dtype=float))
            out = np.zeros((t.size, 3))
            for i, ti in enumerate(t):
                if ti <= 0:
                    continue
                jj = min(int(ti // self.tau), len(pieces) - 1)
                x, c = pieces[jj](ti)
                xd = pieces[jj - 1](ti - self.tau)[0] if jj >= 1 else 0.0
                out[i] = (x, c, xd)
            out[t <= 0, 1] = phi * self.dT
            return out

        return at


def last_period_distance(system, pitch, *, periods: int, steps_per_period: int = 80):
    """How far a ``fast`` run of a periodic system, started with its harmonic balance's terminal
    co-state (``coaxflow.trim.periodic_steady_state``), is from that periodic state over its last
    period: ``(err_x, err_c, ps, t)``, each error relative to the state's largest value."""
    from coaxflow.inputs import Step, WithFixed
    from coaxflow.solvers import solve
    from coaxflow.trim import periodic_steady_state

    T = system.dynamics_period
    ps = periodic_steady_state(system, system.full_input(tuple(pitch)))
    run = solve(system, inputs=WithFixed(Step(tuple(pitch)), tuple(system.fixed_values)), terminal=ps.terminal,
                method="fast", dt=T / steps_per_period, t_end=periods * T)  # fmt: skip
    last = slice(-(steps_per_period + 1), None)
    t = run.t[last]
    err_x = np.abs(run.x[last] - ps.x_at(t)).max() / np.abs(ps.x).max()
    err_c = np.abs(run.costate[last] - ps.costate_at(t)).max() / np.abs(ps.costate).max()
    return err_x, err_c, ps, t


def assert_stepper_matches_run(cfg, pitch, *, radius: float = 0.7, rtol_of_largest: float = 1e-10):
    """The compiled stepper (``Stepper.from_config``) steps a configuration as ``coaxflow.run`` does:
    V_U and V_L at (``radius``, ψ = 0) over the whole run, within ``rtol_of_largest`` of the run's
    largest value (pitch held at ``pitch``; the stability check skipped in both)."""
    import coaxflow
    from coaxflow.stepper import Stepper

    ds = coaxflow.run(cfg, check_stability=False)
    stepper = Stepper.from_config(cfg, check_stability=False)
    Y = stepper.run(np.tile(np.asarray(pitch, dtype=float), (ds.sizes["t"] - 1, 1)))
    for name in ("V_U", "V_L"):
        j = stepper.labels.index(f"{name}[r={radius:g},psi=0]")
        ref = ds[name].sel(r=radius, psi=0.0).values[1:]
        np.testing.assert_allclose(Y[:, j], ref, rtol=0, atol=rtol_of_largest * np.abs(ref).max())


#: A small valid run configuration (proof of concept, convolution, 20 steps) for the command-line
#: and path tests: the checks there are about files, not about the model.
POC_CONFIG = """
[model]
kind = "poc-coaxial"
spacing = 1.0
k = 0.8
h = 1.3
[solver]
method = "convolution"
dt = 0.05
t_end = 1.0
"""
