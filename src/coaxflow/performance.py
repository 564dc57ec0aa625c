r"""Rotor performance from the blade elements (thrust, torque, power, figure of merit) and the nonlinear trims.

Blade elements (eqs. 4.23–4.28, 5.12–5.20, small angles), per unit span of a blade at radius r̄:
lift dL = ½ρ c(r̄) a (θ(r̄) U_T² − U_P U_T) for r̄₀ ≤ r̄ ≤ B (tip loss B) and drag
dD = ½ρ c(r̄) U_T² c_d(α) over the whole blade r̄₀ ≤ r̄ ≤ 1, with

    U_T = r̄ + μ sψ,   U_P = η + w + ḃ_q r̄ + μ b_q cψ,   α = θ(r̄) − U_P/U_T,   c_d = d0 + d1 α + d2 α²,

w the disk velocity the blade sees (the model's own velocity maps V_U, V_L at the blade point:
eqs. 4.12–4.17, 5.27–5.30), θ(r̄) = θ + twist·(r̄ − ¾)/(1 − r̄₀).  The thrust is the lift; the
in-plane force is lift·φ + drag with the inflow angle φ = U_P/U_T, so the torque is (dL φ + dD) r.
With σ(r̄) = σ s(r̄) = Qc(r̄)/(πR) and one disk area (Harrington's convention: C_T = T/(ρπR²(ΩR)²),
C_Q = Q/(ρπR²(ΩR)²R), the coaxial pair's thrust and torque summed and divided by ONE disk area):

    C_T  = (1/Q) Σ_q ∫_{r̄₀}^{B} (σ s/2) a (θ U_T² − U_P U_T) dr̄
    C_Qi = (1/Q) Σ_q ∫_{r̄₀}^{B} (σ s/2) a (θ U_T − U_P) U_P r̄ dr̄                     (induced: lift × φ)
    C_Q0 = (1/Q) Σ_q ∫_{r̄₀}^{1} (σ s/2) [d0 U_T² + d1(θ U_T² − U_P U_T) + d2(θ U_T − U_P)²] r̄ dr̄   (profile: U_T² c_d)

C_P = C_Q (power per ρπR²(ΩR)³), FM = C_T^{3/2}/(√2 C_Q) per rotor and for the system (C_T, C_Q
the sums).  The induced part includes the climb power η C_T and the flapping work (zero over a
period of a periodic steady state).  For infinitely many blades the sum over q is the azimuth mean,
and the axisymmetric integrand needs none.  The quantities are quadratic in the states: they are
post-processing of a steady state (revolution means over the periodic steady state) or of a
trajectory (instantaneous blade sums), not linear outputs of the delay system.

Trims on top of the linear load solve (:mod:`coaxflow.trim`):

* ``[trim] mode = "torque-balance"`` with the total ``C_T``: θ_U, θ_L with C_T,U + C_T,L = C_T and
  C_Q,U = C_Q,L (no net yaw moment).  The steady state is affine in the pitch, so three steady
  states (θ = 0, e_U, e_L) give U_P(θ) exactly and a Newton iteration on the quadratic torques
  converges to round-off; the torques of the final steady state are checked (1e-10 relative).
  One rotor: the collective to C_T.
* ``[model] freestream = "momentum"``: each rotor's Peters–He mass flow (:mod:`coaxflow.models.massflow`)
  from its own mean induced flow is a fixed point of the steady state, solved by Newton's method
  with a finite-difference Jacobian and Broyden updates (:func:`operating_point`); failure to
  converge raises :class:`OperatingPointError` naming the residual.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from coaxflow._schema import MOMENTUM, ConfigError
from coaxflow.config import as_config, parse_config
from coaxflow.coupling import DEFAULT_ORDER, blade_rule, theta_rule
from coaxflow.models import MODELS, build_model
from coaxflow.models.base import BladeElementsUnavailable
from coaxflow.model_cache import kept
from coaxflow.models.massflow import MassFlow, MassFlowError
from coaxflow.system import SteadyState
from coaxflow.trim import PeriodicSteadyState, Trim, operating_point as steady_at, pitch_for_loads

__all__ = [
    "RotorPerformance", "Performance", "OperatingPoint", "OperatingPointError", "steady_performance",
    "trajectory_performance", "disk_mean_flow", "torque_balance", "trim_model", "operating_point", "needs_operating_point",
    "polar", "polar_config", "blade_element_coefficients", "figure_of_merit", "has_blade_elements", "NORMALISATION",
    "TORQUE_TOLERANCE", "PERFORMANCE_VARIABLES",
]

#: How every C_T and C_Q here is normalised (labels, long_names, docs).
NORMALISATION = "per one disk area: C_T = T/(ρπR²(ΩR)²), C_Q = Q/(ρπR²(ΩR)²R)"
#: Relative torque mismatch ``|C_Q,U − C_Q,L|/C_Q,U`` a torque-balance trim must reach.
TORQUE_TOLERANCE = 1e-10
#: Relative residual of the momentum mass flows at which the fixed point is converged.
FLOW_TOLERANCE = 1e-10
#: A residual the iteration cannot reduce any more is accepted below this (the round-off floor of an
#: ill-conditioned basis, e.g. 16 states per rotor); above it the iteration has failed.
FLOW_STAGNATION = 1e-8
#: Most Newton/Broyden iterations of the momentum fixed point.
FLOW_ITERATIONS = 40


class OperatingPointError(ConfigError):
    """A nonlinear trim (torque balance, momentum mass flow) did not converge; the message names the residual."""


# ---------------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RotorPerformance:
    """Thrust and torque of one rotor, per one disk area: ``C_T``, induced ``C_Qi`` and profile ``C_Q0``."""

    role: str
    C_T: float
    C_Qi: float
    C_Q0: float

    @property
    def C_Q(self) -> float:
        """C_Q = C_Qi + C_Q0 (= C_P)."""
        return self.C_Qi + self.C_Q0

    @property
    def FM(self) -> float:
        """Figure of merit C_T^{3/2}/(√2 C_Q); NaN where undefined (C_T ≤ 0 or C_Q ≤ 0: not a hovering rotor)."""
        return figure_of_merit(self.C_T, self.C_Q)


def figure_of_merit(C_T, C_Q):
    """FM = C_T^{3/2}/(√2 C_Q) where C_T > 0 and C_Q > 0, else NaN (arrays broadcast)."""
    C_T, C_Q = np.asarray(C_T, dtype=float), np.asarray(C_Q, dtype=float)
    ok = (C_T > 0) & (C_Q > 0)
    out = np.where(ok, np.abs(C_T) ** 1.5 / (math.sqrt(2.0) * np.where(ok, C_Q, 1.0)), np.nan)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class Performance:
    """Each rotor's and the system's performance (C_T and C_Q summed over the rotors, one disk area)."""

    rotors: tuple[RotorPerformance, ...]

    @property
    def C_T(self) -> float:
        return sum(r.C_T for r in self.rotors)

    @property
    def C_Q(self) -> float:
        return sum(r.C_Q for r in self.rotors)

    @property
    def C_Qi(self) -> float:
        return sum(r.C_Qi for r in self.rotors)

    @property
    def C_Q0(self) -> float:
        return sum(r.C_Q0 for r in self.rotors)

    @property
    def FM(self) -> float:
        return figure_of_merit(self.C_T, self.C_Q)

    def as_dict(self) -> dict[str, float]:
        """``C_T_U, C_Q_U, C_Qi_U, C_Q0_U, FM_U, …`` per rotor, then the system's ``C_T, C_Q, C_Qi, C_Q0, FM``."""
        out = {}
        for r in self.rotors:
            out |= {f"C_T_{r.role}": r.C_T, f"C_Q_{r.role}": r.C_Q, f"C_Qi_{r.role}": r.C_Qi, f"C_Q0_{r.role}": r.C_Q0,
                    f"FM_{r.role}": r.FM}  # fmt: skip
        return out | {"C_T": self.C_T, "C_Q": self.C_Q, "C_Qi": self.C_Qi, "C_Q0": self.C_Q0, "FM": self.FM}


#: The per-rotor (``{}`` = role letter) and system variables a run's result carries, with their long_names.
PERFORMANCE_VARIABLES = {
    "C_Q_{}": "{} torque coefficient C_Q = C_P (induced + profile), per one disk area",
    "C_Qi_{}": "{} induced torque coefficient C_Qi (lift × inflow angle), per one disk area",
    "C_Q0_{}": "{} profile torque coefficient C_Q0 (section drag), per one disk area",
    "FM_{}": "{} figure of merit C_T^1.5/(√2 C_Q) (NaN where C_T ≤ 0 or C_Q ≤ 0)",
    "C_T": "total thrust coefficient of the rotors ΣC_T, per one disk area",
    "C_Q": "total torque coefficient of the rotors ΣC_Q = C_P, per one disk area",
    "FM": "figure of merit of the rotors ΣC_T^1.5/(√2 ΣC_Q), one disk area (NaN where undefined)",
}


# ---------------------------------------------------------------------------------------------
# the blade-element integrals
# ---------------------------------------------------------------------------------------------


def blade_element_coefficients(blade, r, w_lift, w_drag, theta, UT, UP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C_T, C_Qi, C_Q0) of one rotor from the blade-element integrals (module docstring).

    ``r``, ``w_lift``, ``w_drag``: the radial rule of :func:`coaxflow.coupling.blade_rule`; ``theta``
    the collective (at r̄ = 0.75), shape (..., 1, 1) or broadcastable; ``UT``, ``UP`` of shape
    (..., nq, nr) (blades q, radii r̄).  Returns arrays over the leading dimensions (the blade mean).
    """
    g = blade.geometry
    s = g.chord(r)
    th = theta + g.pitch_offset(r)
    a, half_sigma = blade.lift_slope, 0.5 * blade.sigma
    # the products in the order written (th U_T U_T − U_P U_T, ...), each once and in place: the
    # arrays are (time × blades × radii), so temporaries, not the arithmetic, cost (issue 25)
    tu = np.multiply(th, UT, out=np.empty(np.broadcast_shapes(np.shape(th), np.shape(UT), np.shape(UP))))
    lift = tu * UT
    lift -= UP * UT  # U_T² c_l / a
    lift *= s
    C_T = half_sigma * a * np.mean(lift @ w_lift, axis=-1)
    ua = np.subtract(tu, UP, out=tu)  # U_T α = th U_T − U_P
    q = ua * UP
    q *= s
    q *= r
    C_Qi = half_sigma * a * np.mean(q @ w_lift, axis=-1)
    d0, d1, d2 = g.drag
    drag = np.multiply(d0, UT, out=lift)
    drag *= UT
    q = np.multiply(d1, ua, out=q)
    q *= UT
    drag += q
    q = np.multiply(d2, ua, out=q)
    q *= ua
    drag += q  # U_T² c_d(α) = d0 U_T² + d1 U_T α U_T + d2 (U_T α)²
    drag *= s
    drag *= r
    C_Q0 = half_sigma * np.mean(drag @ w_drag, axis=-1)
    return C_T, C_Qi, C_Q0


class _Sampler:
    """The induced flow at the blade elements of a model, from its velocity maps (any state history).

    The maps are trigonometric polynomials of degree M in the azimuth, so they are evaluated on
    J = 2M + 1 azimuths ψ_j and interpolated exactly to the blade azimuths ψ_q(t).
    """

    def __init__(self, model, system, order: int = DEFAULT_ORDER):
        self.model, self.system = model, system
        self.blades = model.rotor_blades()
        b0 = self.blades[0]
        self.r, self.w_lift, self.w_drag = blade_rule(b0.geometry, b0.spacing, order, b0.radial_degree)
        self.M = int(b0.harmonics)
        J = 2 * self.M + 1
        self.psi_grid = 2.0 * math.pi * np.arange(J) / J
        rr, pp = np.meshgrid(self.r, np.rad2deg(self.psi_grid), indexing="ij")
        self.maps = kept("blade-element maps", model, lambda: model.velocity_maps(rr.ravel(), pp.ravel()), order)
        self.groups = model.state_groups()
        self.roles = tuple(model.roles)

    def signals(self, x, x_delay, costate, terminal) -> dict[str, np.ndarray]:
        """The stored signals the maps read, from state histories (rows over time)."""
        up = self.roles[0]
        out = {f"alpha_{X}": x[:, self.groups[f"alpha_{X}"]] for X in self.roles}
        out |= {f"alpha_{up}_delayed": x_delay[:, self.groups[f"alpha_{up}"]], f"delta_{up}": costate,
                f"delta_{up}_terminal": np.broadcast_to(terminal, costate.shape)}  # fmt: skip
        return {k: v for k, v in out.items() if k in self.maps.signals}

    def blade_azimuths(self, blade, t: np.ndarray) -> np.ndarray:
        """ψ_q(t) of the rotor's blades (eqs. 5.10-5.11), shape (nt, nq); one azimuth for infinite blades."""
        Q = max(int(blade.blades), 1)
        return blade.direction * (t[:, None] + 2.0 * math.pi * np.arange(Q)[None, :] / Q)

    def inflow(self, sig: dict, t: np.ndarray, roles=None) -> dict[str, np.ndarray]:
        """w at the blade elements of each rotor (or of ``roles``), role → (nt, nq, nr) (read only:
        may be a broadcast view)."""
        blades = [b for b in self.blades if roles is None or b.role in roles]
        V = self.maps.evaluate(sig, names=[f"V_{blade.role}" for blade in blades])
        nr, J = self.r.size, self.psi_grid.size
        out = {}
        for blade in blades:
            field_ = V[f"V_{blade.role}"].reshape(-1, nr, J)
            if J == 1:
                out[blade.role] = np.broadcast_to(field_[:, None, :, 0], (field_.shape[0], max(blade.blades, 1), nr))  # read only
                continue
            psi = self.blade_azimuths(blade, t)  # (nt, nq)
            dpsi = psi[:, :, None] - self.psi_grid[None, None, :]
            weights = (1.0 + 2.0 * sum(np.cos(m * dpsi) for m in range(1, self.M + 1))) / J  # trigonometric interpolation
            out[blade.role] = np.einsum("tqj,trj->tqr", weights, field_)
        return out

    def upwash(self, blade, w: np.ndarray, t: np.ndarray, flap) -> tuple[np.ndarray, np.ndarray]:
        """(U_T, U_P) of a rotor's blade elements, (nt, nq, nr); ``flap`` = (b_q, ḃ_q) of shape (nt, nq) or None."""
        r = self.r
        mu = blade.advance_ratio
        psi = self.blade_azimuths(blade, t)
        s = blade.direction * np.sin(psi)  # the lower rotor meets the in-plane flow as the mirror image (errata 5.13)
        UT = r[None, None, :] + mu * s[:, :, None]
        UP = blade.climb + w
        if flap is not None:
            b, bd = flap
            UP += bd[:, :, None] * r[None, None, :]
            UP += mu * (b * np.cos(psi))[:, :, None]
        return UT, UP


def _flap_history(sampler: _Sampler, blade, get) -> tuple[np.ndarray, np.ndarray] | None:
    """(b_q, ḃ_q) over time: ``get(name)`` reads a state group or an output (nt, nq or 1)."""
    if blade.flap is None:
        return None
    Q = max(int(blade.blades), 1)
    b, bd = (np.broadcast_to(get(name), (get(name).shape[0], Q)) for name in blade.flap)
    return np.asarray(b), np.asarray(bd)


def _getter(sampler: _Sampler, system, x, outputs):
    """A reader of a named signal: a state group (rows of ``x``) or a system output (``outputs(name)``)."""

    def get(name):
        if name in sampler.groups:
            return x[:, sampler.groups[name]]
        return outputs(name)

    return get


# ---------------------------------------------------------------------------------------------
# steady states and trajectories
# ---------------------------------------------------------------------------------------------


class _SteadySamples:
    """A steady state (constant or periodic) sampled over one revolution for the blade integrals."""

    def __init__(self, sampler: _Sampler, steady):
        system = sampler.system
        self.u = np.asarray(steady.u, dtype=float)
        blades = sampler.blades
        axisymmetric = all(b.blades == 0 for b in blades) and sampler.M == 0
        if hasattr(steady, "x_at"):  # periodic: exact revolution mean of a trigonometric polynomial
            g = round(float(steady.Omega))
            K = int(np.max(np.abs(steady.ks))) * g
            nt = 2 * (2 * K + 2 * sampler.M + 6) + 1
            t = 2.0 * math.pi * np.arange(nt) / nt
            x, xd, c = steady.x_at(t), steady.x_at(t - system.delay), steady.costate_at(t)
            outputs = lambda name: steady.output_at(system, name, t)  # noqa: E731
        else:
            nt = 1 if axisymmetric else 2 * (2 * sampler.M + 6) + 1
            t = 2.0 * math.pi * np.arange(nt) / nt
            x = np.broadcast_to(steady.x, (nt, steady.x.size))
            xd, c = x, np.broadcast_to(steady.costate, (nt, steady.costate.size))
            u = np.broadcast_to(self.u, (nt, self.u.size))
            outputs = lambda name: system.evaluate_output(name, x, xd, c, steady.terminal, u, t=t)  # noqa: E731  (maps may be periodic)
        self.t = t
        w = sampler.inflow(sampler.signals(x, xd, c, steady.terminal), t)
        get = _getter(sampler, system, x, outputs)
        self.UT, self.UP = {}, {}
        for blade in blades:
            self.UT[blade.role], self.UP[blade.role] = sampler.upwash(blade, w[blade.role], t, _flap_history(sampler, blade, get))


def _performance_of(sampler: _Sampler, UT: dict, UP: dict, u: np.ndarray) -> Performance:
    """Revolution means of the blade-element integrals (samples over one revolution)."""
    rotors = []
    for blade in sampler.blades:
        C_T, C_Qi, C_Q0 = blade_element_coefficients(blade, sampler.r, sampler.w_lift, sampler.w_drag,
                                                     float(u[blade.pitch_input]), UT[blade.role], UP[blade.role])  # fmt: skip
        rotors.append(RotorPerformance(blade.role, float(np.mean(C_T)), float(np.mean(C_Qi)), float(np.mean(C_Q0))))
    return Performance(tuple(rotors))


def steady_performance(model, system, steady, *, order: int = DEFAULT_ORDER) -> Performance:
    """Thrust, torque and figure of merit of each rotor over a steady state (revolution means for a
    periodic one: :class:`~coaxflow.trim.PeriodicSteadyState`), per one disk area."""
    sampler = _Sampler(model, system, order)
    smp = _SteadySamples(sampler, steady)
    return _performance_of(sampler, smp.UT, smp.UP, smp.u)


def trajectory_performance(model, system, traj, *, order: int = DEFAULT_ORDER, values: int = 2_000_000,
                           block: int = 65_536) -> dict[str, np.ndarray]:
    """The performance variables of a run (:data:`PERFORMANCE_VARIABLES`) at every time node: the blade
    sums at that instant (no averaging), per one disk area.

    The disk velocities are taken in chunks of about ``values`` values each (memory; the bits of
    their matrix products depend on the rows taken at once), the blade-element integrals in blocks
    of about ``block`` values, whose results do not depend on the blocks: their temporaries (0.5 MB
    each) are then reused from the heap and stay in the cache.  Over a whole chunk every temporary
    was a fresh mapping, and its page faults (7,500 for the 1,200 steps of 4 states per rotor with
    flapping) cost 30 ms, three times the arithmetic (issue 25).
    """
    sampler = _Sampler(model, system, order)
    nt = traj.t.size
    chunk = max(16, values // (sampler.r.size * sampler.psi_grid.size))
    names = [k.format(b.role) for k in PERFORMANCE_VARIABLES if "{}" in k for b in sampler.blades]
    out = {name: np.empty(nt) for name in names} | {f"C_T_{b.role}": np.empty(nt) for b in sampler.blades}
    flap_names = {n for b in sampler.blades if b.flap for n in b.flap}
    for a in range(0, nt, chunk):
        sl = slice(a, min(a + chunk, nt))
        t, x = traj.t[sl], traj.x[sl]
        sig = sampler.signals(x, traj.x_delay[sl], traj.costate[sl], traj.terminal)
        cache = {n: traj.output(system, n)[sl] for n in flap_names if n in system.outputs}
        get = _getter(sampler, system, x, cache.__getitem__)
        for blade in sampler.blades:  # one rotor's velocities at a time (fewer arrays at once)
            w = sampler.inflow(sig, t, (blade.role,))
            flap = _flap_history(sampler, blade, get)
            rows = max(1, block // (sampler.r.size * max(int(blade.blades), 1)))
            for b0 in range(0, t.size, rows):
                bl = slice(b0, min(b0 + rows, t.size))
                UT, UP = sampler.upwash(blade, w[blade.role][bl], t[bl], None if flap is None else (flap[0][bl], flap[1][bl]))
                theta = traj.u[sl, blade.pitch_input][bl, None, None]
                C_T, C_Qi, C_Q0 = blade_element_coefficients(blade, sampler.r, sampler.w_lift, sampler.w_drag, theta, UT, UP)
                X, at = blade.role, slice(a + bl.start, a + bl.stop)
                out[f"C_T_{X}"][at], out[f"C_Qi_{X}"][at], out[f"C_Q0_{X}"][at] = C_T, C_Qi, C_Q0
    roles = [b.role for b in sampler.blades]
    for X in roles:
        out[f"C_Q_{X}"] = out[f"C_Qi_{X}"] + out[f"C_Q0_{X}"]
        out[f"FM_{X}"] = figure_of_merit(out[f"C_T_{X}"], out[f"C_Q_{X}"])
    out["C_T"] = sum(out[f"C_T_{X}"] for X in roles)
    out["C_Q"] = sum(out[f"C_Q_{X}"] for X in roles)
    out["FM"] = figure_of_merit(out["C_T"], out["C_Q"])
    for X in roles:
        del out[f"C_T_{X}"]  # the model's own output C_T_X is in the result already
    return out


def disk_mean_flow(model, system, steady, *, order: int = DEFAULT_ORDER) -> dict[str, tuple[float, float]]:
    """Disk- and revolution-mean induced flow of each rotor, role → (mean V_X, mean V_XX), per ΩR.

    (1/π)∫∫ V r̄ dr̄ dψ over the whole disk (r̄ dr̄ = ν dν on the graded rule, 4(M + 1) + 1 azimuths,
    exact for harmonics ≤ M) of the total velocity on disk X (all rotors) and of its own part.
    The velocity is linear in the signals, so its revolution mean is the maps of the mean signals.
    """
    b0 = model.rotor_blades()[0]
    nu, r, w = theta_rule(b0.spacing, order, b0.radial_degree)
    n_psi = 4 * (b0.harmonics + 1) + 1
    psi = 360.0 * np.arange(n_psi) / n_psi
    rr, pp = np.meshgrid(r, psi, indexing="ij")
    weight = (np.repeat(w * nu, n_psi) / n_psi) * 2.0  # (1/π)∫dψ ∫ r dr = mean over ψ of 2∫ f ν dν
    maps = model.velocity_maps(rr.ravel(), pp.ravel()).reduce(weight)
    groups, roles = model.state_groups(), tuple(model.roles)
    up = roles[0]
    mean = {f"alpha_{X}": steady.x[groups[f"alpha_{X}"]] for X in roles}
    mean |= {f"alpha_{up}_delayed": steady.x[groups[f"alpha_{up}"]], f"delta_{up}": steady.costate,
             f"delta_{up}_terminal": steady.terminal}  # fmt: skip
    V = maps.evaluate({k: v for k, v in mean.items() if k in maps.signals})
    return {X: (float(V[f"V_{X}"][0]), float(V[f"V_{X}{X}"][0])) for X in roles}


# ---------------------------------------------------------------------------------------------
# trims
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Thrust:
    """The ``[trim]`` view a model's :meth:`load_targets` reads (C_T per rotor)."""

    C_T: float


def _steady(system, controls):
    return steady_at(system, system.full_input(np.asarray(controls, dtype=float)), terminal="steady")


def _superpose(states, weights):
    """Σ wₖ stateₖ of steady states under inputs uₖ: the steady state under Σ wₖ uₖ (they are affine in
    the inputs: Σ wₖ = 1).  None when periodic states were truncated at different harmonics."""
    w = [float(x) for x in weights]
    comb = lambda name: sum(wk * getattr(ss, name) for wk, ss in zip(w, states))  # noqa: E731
    first = states[0]
    if isinstance(first, SteadyState):
        return SteadyState(x=comb("x"), costate=comb("costate"), terminal=comb("terminal"), load=comb("load"), u=comb("u"))
    if any(ss.ks.size != first.ks.size for ss in states):
        return None
    return PeriodicSteadyState(system=first.system, u=comb("u"), terminal=comb("terminal"), ks=first.ks, X=comb("X"),
                               C=comb("C"), F=comb("F"), Omega=first.Omega,
                               truncation=max(ss.truncation for ss in states))  # fmt: skip


def torque_balance(model, system, C_T: float, *, order: int = DEFAULT_ORDER, max_iter: int = 30,
                   steady: Literal["solve", "superpose"] = "solve") -> tuple[Trim, dict]:
    """θ_U, θ_L with C_T,U + C_T,L = ``C_T`` (the model's thrust outputs) and C_Q,U = C_Q,L (no yaw moment).

    The steady state is affine in the pitch: three steady states (θ = 0, e_U, e_L) give U_P(θ) and
    the thrusts exactly, the torques are then quadratic in θ, and Newton's method on
    (C_T,U + C_T,L − C_T, C_Q,U − C_Q,L) converges to round-off.  One rotor: the collective for
    C_T (a linear solve).  ``steady = "solve"``: the steady state at the final pitch is solved anew
    and its torques checked; ``"superpose"``: it is the same combination of the three (exact up to
    round-off; the momentum iteration uses it, and solves the last one).  Returns the
    :class:`~coaxflow.trim.Trim` and ``{"iterations", "torque_mismatch"}``; raises
    :class:`OperatingPointError` if the torques of the final steady state differ by more than
    :data:`TORQUE_TOLERANCE` (relative).
    """
    roles = tuple(model.roles)
    if len(roles) == 1:
        tr = pitch_for_loads(system, model.load_targets(_Thrust(C_T)), terminal="steady")
        return tr, {"iterations": 0, "torque_mismatch": 0.0}
    sampler = _Sampler(model, system, order)
    probes = [np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, 1.0])]
    states = [_steady(system, p) for p in probes]
    smp = [_SteadySamples(sampler, ss) for ss in states]
    thrust = [np.array([float(np.ravel(ss.output(system, f"C_T_{X}"))[0]) for X in roles]) for ss in states]
    U, L = roles

    def at(theta):
        UP = {X: smp[0].UP[X] + theta[0] * (smp[1].UP[X] - smp[0].UP[X]) + theta[1] * (smp[2].UP[X] - smp[0].UP[X]) for X in roles}
        u = smp[0].u.copy()
        u[:2] = theta
        perf = _performance_of(sampler, smp[0].UT, UP, u)
        T = thrust[0] + theta[0] * (thrust[1] - thrust[0]) + theta[1] * (thrust[2] - thrust[0])
        q = {r.role: r.C_Q for r in perf.rotors}
        return np.array([T.sum() - C_T, q[U] - q[L]]), q

    G = np.column_stack([thrust[1] - thrust[0], thrust[2] - thrust[0]])  # the thrusts are affine in θ
    theta = np.linalg.solve(G, np.full(2, 0.5 * C_T) - thrust[0])  # start: equal thrusts
    it = 0
    for it in range(1, max_iter + 1):
        g, q = at(theta)
        scale = max(abs(q[U]), abs(q[L]), 1e-300)
        if abs(g[0]) <= 1e-15 * max(abs(C_T), 1e-300) and abs(g[1]) <= 1e-14 * scale:
            break
        h = 1e-6 * max(1e-3, float(np.max(np.abs(theta))))
        Jm = np.column_stack([(at(theta + h * e)[0] - g) / h for e in np.eye(2)])
        theta = theta - np.linalg.solve(Jm, g)
    final = _superpose(states, (1.0 - theta[0] - theta[1], theta[0], theta[1])) if steady == "superpose" else None
    if final is None:
        final = _steady(system, theta)
    fs = _SteadySamples(sampler, final)
    perf = _performance_of(sampler, fs.UT, fs.UP, fs.u)
    q = {r.role: r.C_Q for r in perf.rotors}
    mismatch = abs(q[U] - q[L]) / max(abs(q[U]), 1e-300)
    if not mismatch <= TORQUE_TOLERANCE:
        raise OperatingPointError(f"trim.C_T: the torque-balance trim did not converge (|C_Q,U − C_Q,L|/C_Q,U = {mismatch:.3g} after "
                                  f"{it} Newton steps); the torques may not balance at C_T = {C_T:g}")
    return Trim(pitch=theta, steady=final), {"iterations": it, "torque_mismatch": mismatch}


def trim_model(config, model, system, *, order: int = DEFAULT_ORDER,
               steady: Literal["solve", "superpose"] = "solve") -> tuple[Trim, dict]:
    """The trim of ``config.trim`` on a built model and system (no pitch-range or stability checks).

    ``load-sharing``: App. D's linear solve (:func:`coaxflow.trim.pitch_for_loads`); ``pitch``: the
    given pitch; ``wind-turbine``: the model's eq. 6.3; ``torque-balance``: :func:`torque_balance`.
    The steady state takes steady co-state terminal values (D.23).  Returns the trim and a report.
    ``steady``: see :func:`torque_balance`.
    """
    mode = config.trim.mode
    if mode == "load-sharing":
        return pitch_for_loads(system, model.load_targets(config.trim), terminal="steady"), {}
    if mode == "torque-balance":
        return torque_balance(model, system, config.trim.C_T, order=order, steady=steady)
    if mode == "wind-turbine":
        pitch = np.asarray(model.wind_turbine_pitch(), dtype=float)
    else:
        pitch = np.array([config.trim.theta_U] + ([config.trim.theta_L] if len(model.inputs) == 2 else []), dtype=float)
    return Trim(pitch=pitch, steady=_steady(system, pitch)), {}


# ---------------------------------------------------------------------------------------------
# the operating point (with the momentum-consistent flow)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class OperatingPoint:
    """A trimmed operating point: the model (its solved mass flow with ``freestream = "momentum"``),
    its system, the trim, the performance, and how the nonlinear solves converged."""

    model: object
    system: object
    trim: Trim
    report: dict = field(default_factory=dict)
    flow: MassFlow | None = None
    flow_jacobian: np.ndarray | None = None

    @property
    def performance(self) -> Performance | None:
        """Torque, power and figure of merit (None for a model without blade elements)."""
        try:
            return steady_performance(self.model, self.system, self.trim.steady)
        except BladeElementsUnavailable:
            return None


def has_blade_elements(model) -> bool:
    """Whether the model states blade elements (torque and power exist): the multi-state kinds."""
    try:
        model.rotor_blades()
    except (AttributeError, BladeElementsUnavailable):
        return False
    return True


def needs_operating_point(config) -> bool:
    """True when the model cannot be built before the trim (``freestream = "momentum"``)."""
    return getattr(config.model, "freestream", None) == MOMENTUM


def _climb(config) -> float:
    return float(getattr(config.model, "climb", 0.0))


def _own_flow(config, j: int, external: float) -> float:
    """Momentum theory for rotor j in the flow η + ``external``: its own induced flow v (per ΩR).

    Thrust given (load-sharing: C_T; torque-balance: C_T/R): C_T = 2(η + w + v)v.  Pitch given
    (pitch; wind-turbine: eq. 6.3): the same with the uniform-inflow blade element
    C_T = (σa/2)(θ/3 − λ/2), λ = η + w + v (eq. 4.32 with uniform V), a quadratic in v.
    """
    m, tr = config.model, config.trim
    lam0 = _climb(config) + external
    if tr.mode in ("load-sharing", "torque-balance"):
        c = tr.C_T if tr.mode == "load-sharing" else tr.C_T / m.rotors
        disc = lam0 * lam0 / 4.0 + c / 2.0
        return -lam0 / 2.0 + math.sqrt(max(disc, 0.0))
    if tr.mode == "wind-turbine":
        eta = _climb(config)
        nu = -eta / 3.0
        theta = 6.0 * (2.0 * nu * (eta + nu)) / (m.sigma * m.lift_slope) + 1.5 * (eta + nu)  # eqs. 6.1-6.3
    else:
        theta = tr.theta_U if j == 0 else tr.theta_L
    k = m.sigma * m.lift_slope / 2.0
    b = 2.0 * lam0 + k / 2.0
    c = k * theta / 3.0 - k * lam0 / 2.0
    return (-b + math.sqrt(max(b * b + 8.0 * c, 0.0))) / 4.0


def _flow_guess(config) -> np.ndarray:
    """(λ_X …, λ_m,X …) of momentum theory, rotor by rotor (the first guess of the fixed point).

    The upper rotor alone; the lower one in the upper's flow, which on the axis of a uniformly
    loaded disk is v_U(1 + d/√(1 + d²)) at depth d (v_U at d = 0, 2v_U far below); the lower rotor's
    flow reaches the upper disk as v_L(1 − d/√(1 + d²)).
    """
    eta = _climb(config)
    vU = _own_flow(config, 0, 0.0)
    if config.model.rotors == 1:
        return np.array([eta + vU, vU])
    d = float(config.model.spacing)
    below, above = 1.0 + d / math.hypot(1.0, d), 1.0 - d / math.hypot(1.0, d)
    vL = _own_flow(config, 1, below * vU)
    vU = _own_flow(config, 0, above * vL)
    vL = _own_flow(config, 1, below * vU)
    return np.array([eta + vU + above * vL, eta + vL + below * vU, vU, vL])


def operating_point(config, *, order: int = DEFAULT_ORDER, start: MassFlow | None = None,
                    jacobian: np.ndarray | None = None) -> OperatingPoint:
    """The trimmed operating point of a configuration, with the momentum-consistent flow if asked.

    A numeric ``freestream``: the model of the configuration and :func:`trim_model`.
    ``freestream = "momentum"``: the mass flow z = (λ_X, λ_m,X) of each rotor is the fixed point
    z = F(z) of "build the model with z, trim it, take the disk means of the steady state"
    (:func:`disk_mean_flow`): Newton's method with a finite-difference Jacobian and Broyden
    updates, with step halving; converged when ``|F(z) − z| ≤ 1e-10 |z|`` (or, when no step reduces it
    any more, ``≤ 1e-8 |z|``: the round-off floor of an ill-conditioned basis).  ``start``: a first guess
    (else momentum theory); ``jacobian``: of z ↦ F(z) − z at it (e.g. a neighbouring point's
    ``flow_jacobian``; else by finite differences).  Raises :class:`OperatingPointError` when it does not converge and
    :class:`~coaxflow.models.massflow.MassFlowError` when the flow through a disk reverses.
    """
    config = as_config(config)
    if not needs_operating_point(config):
        model = build_model(config)
        system = model.system()
        tr, report = trim_model(config, model, system, order=order)
        return OperatingPoint(model, system, tr, report)
    cls = MODELS[config.model.kind]
    R = config.model.rotors
    mu = float(getattr(config.model, "advance_ratio", 0.0))
    eta = _climb(config)
    last = {}

    def evaluate(z, steady="superpose"):
        flow = MassFlow(flow=tuple(z[:R]), own=tuple(z[R:]), advance_ratio=mu)
        model = cls.from_config(config, flow=flow)
        system = model.system()
        tr, report = trim_model(config, model, system, order=order, steady=steady)
        means = disk_mean_flow(model, system, tr.steady, order=order)
        roles = tuple(model.roles)
        znew = np.array([eta + means[X][0] for X in roles] + [means[X][1] for X in roles])
        last["point"] = OperatingPoint(model, system, tr, report, flow)
        return znew - z

    z = np.array(start.flow + start.own, dtype=float) if start is not None else _flow_guess(config)
    z, its, res, J = _newton_broyden(evaluate, z, jacobian)
    final = evaluate(z, steady="solve")  # the last steady state solved, not superposed
    op = last["point"]
    res = max(res, float(np.max(np.abs(final)) / np.max(np.abs(z))))
    return replace(op, report=op.report | {"flow_iterations": its, "flow_residual": res}, flow_jacobian=J)


def _newton_broyden(residual, z: np.ndarray, J: np.ndarray | None = None) -> tuple[np.ndarray, int, float, np.ndarray]:
    """Solve residual(z) = 0: an FD Jacobian (unless given), then Broyden updates with step halving
    (see operating_point).  Returns (z, iterations, relative residual, Jacobian)."""
    n = z.size

    def safe(zz):
        try:
            return residual(zz)
        except MassFlowError:
            return None

    r = residual(z)  # a first guess with reversed flow raises MassFlowError here
    if J is None or J.shape != (n, n):
        J = np.empty((n, n))
        for k in range(n):
            h = 1e-7 * max(abs(z[k]), 1e-4)
            zk = z.copy()
            zk[k] += h
            rk = residual(zk)
            J[:, k] = (rk - r) / h
    J = np.array(J, dtype=float)
    rel = float(np.max(np.abs(r)) / np.max(np.abs(z)))
    for it in range(1, FLOW_ITERATIONS + 1):
        if rel <= FLOW_TOLERANCE:
            return z, it - 1, rel, J
        try:
            dz = -np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            raise OperatingPointError("model.freestream: the momentum mass-flow iteration is singular") from None
        step = 1.0
        while True:
            znew = z + step * dz
            rnew = safe(znew)
            if rnew is not None and np.max(np.abs(rnew)) < (1.0 - 1e-4 * step) * np.max(np.abs(r)):
                break
            step *= 0.5
            if step < 1e-6 and rel <= FLOW_STAGNATION:  # at the round-off floor: converged as far as it goes
                return z, it, rel, J
            if step < 1e-6:
                raise OperatingPointError(
                    f"model.freestream: the momentum mass flow did not converge (residual {rel:.3g} of the flow after {it} "
                    "iterations, no step reduces it); the operating point may be past stall or in a reversed-flow state"
                )
        s = znew - z
        J = J + np.outer((rnew - r) - J @ s, s) / float(s @ s)  # Broyden's update
        z, r = znew, rnew
        rel = float(np.max(np.abs(r)) / np.max(np.abs(z)))
    if rel <= FLOW_TOLERANCE:
        return z, FLOW_ITERATIONS, rel, J
    raise OperatingPointError(f"model.freestream: the momentum mass flow did not converge in {FLOW_ITERATIONS} iterations "
                              f"(residual {rel:.3g} of the flow)")


# ---------------------------------------------------------------------------------------------
# the polar
# ---------------------------------------------------------------------------------------------


def polar_config(config, C_T: float):
    """``config`` trimmed on torque (collective for one rotor) to the total ``C_T`` with the momentum flow."""
    data = config.model_dump(by_alias=True, mode="json", exclude_unset=True)
    data["model"] = {**data["model"], "freestream": MOMENTUM}
    data["trim"] = {"mode": "torque-balance", "C_T": float(C_T)}
    return parse_config(data)


def polar(config, thrusts, *, order: int = DEFAULT_ORDER) -> list[dict]:
    """One record per total C_T (one disk area): torque-balance trim (collective for one rotor) with
    the momentum-consistent flow; ``C_T, C_Q, FM, theta_U[, theta_L], C_T_U[, C_T_L], C_Q_U[, C_Q_L]``."""
    config = as_config(config)
    records, start, last_ct, J = [], None, None, None
    for ct in thrusts:
        cfg = polar_config(config, ct)
        if start is not None:  # warm start: momentum scales the flow like √C_T (the Jacobian hardly changes)
            k = math.sqrt(ct / last_ct)
            start = MassFlow(tuple(k * v for v in start.flow), tuple(k * v for v in start.own), start.advance_ratio)
        op = operating_point(cfg, order=order, start=start, jacobian=J)
        start, last_ct, J = op.flow, ct, op.flow_jacobian
        perf = op.performance
        rec = {"C_T": perf.C_T, "C_Q": perf.C_Q, "FM": perf.FM}
        rec |= {name: float(v) for name, v in zip(op.model.inputs, op.trim.pitch)}
        rec |= {f"C_T_{r.role}": r.C_T for r in perf.rotors} | {f"C_Q_{r.role}": r.C_Q for r in perf.rotors}
        records.append(rec)
    return records
