r"""Chapter 6: two wind turbines in tandem (Figs. 6-1 to 6-48), their key numbers and physical checks.

Parameters of §6.1: wind η = 1/6 (the model's ``climb``), σ = 0.1, a = 5.73 (``lift_slope``; see
docs/chapter6.md for the printed θ = 0.0432, which needs a = 6.0), both turbines at the optimum
induced flow of momentum theory

    ν = −η/3 = −1/18,   C_T = 2ν(η + ν) = −1/81,   θ = 6C_T/(σa) + (3/2)(η + ν)          (6.1)-(6.3)

so θ_F = θ_T = 0.03739 rad with a = 5.73.  The flow through the disks is v = η + ν = 1/9, so the
delay is d̄ = d/v = 9d.  The other parameters are those of Chapter 5 (§5.3): N = 2 states per
harmonic, blade flapping with γ = 5, p² = 1.08 in every run, axial flow, zero co-state terminal
values (§5.1), velocities at r̄ = 0.8, ψ = 0 (§6.2).  Runs start from rest (pitch and wind step on at
t̄ = 0) and are integrated by ``fast`` with 40 steps per period of the coefficients (2π/Q; 64 steps
over 4π/Q for an even Q with flapping), i.e. dt = 0.05236 for Q = 3 and 0.04909 for Q = 4.

Every model is built from a ``[trim] mode = "wind-turbine"`` configuration, so the result names
are the dissertation's (V_F, V_T, V_FF, V_FT, V_TF, V_TT, b_F, b_T) and the pitch is the model's
own eq. 6.3.  Markers: dotted vertical lines at t̄ = d̄ (in the colour of their curve); on
single-spacing figures of the trailing turbine also the blade passages over ψ = 0 (red, dotted, at
2πk/Q) and the arrival of the sheets the front turbine's blades shed there (purple, dashed, at
2πk/Q + d̄), as §6.2.2 marks them.

Physical checks (``turbine_performance``, ``disk_mean_velocities``) are evaluated on the periodic
steady state (harmonic balance, :func:`coaxflow.trim.operating_point`, steady terminal values):

* disk- and revolution-mean induced flow, ``(1/π)∫∫ V r̄ dr̄ dψ`` over the fixed-frame disk with the
  model's shape functions, against ν of momentum theory; the identity mean V_FF = C_T,F/(2v)
  (the first pressure state is momentum theory) holds to round-off;
* the power each turbine takes from the wind, from the blade-element loads the model uses (eq. 5.12
  with U_T = r̄, μ = 0): the in-plane component L·U_P/U_T of the lift times Ωr gives
  ``C_P = −(σa/2Q) Σ_q ∫₀¹ (θ r̄² − U_P r̄) U_P dr̄`` (revolution mean; C_P > 0: power extracted) with
  U_P = η + w_q + ḃ_q r̄ the flow through the disk seen by blade q, and ``C_P,wind = 2C_P/η³`` =
  P/(½ρAV∞³), beside Betz's 16/27.  The same quadrature without U_P gives C_T, which must equal
  the model's own C_T output (checked).

Everything written to ``chapter6_summary.json`` is measured from these runs; docs/chapter6.md sets
it beside the statements of §6.2.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from coaxflow.coupling import theta_rule
from coaxflow.inputs import Step, WithFixed
from coaxflow.models.base import ROLE_NAMES
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.paths import owned_directory, write_text_atomic
from coaxflow.plots import save, time_histories
from coaxflow.solvers import solve
from coaxflow.trim import operating_point

__all__ = [
    "reproduce_chapter6", "PARAMETERS", "config", "turbine_model", "case", "steady", "disk_mean_velocities",
    "turbine_performance", "BETZ", "PRINTED_THETA",
]

ETA, SIGMA, LIFT_SLOPE, STATES = 1.0 / 6.0, 0.1, 5.73, 2
LOCK_NUMBER, P_SQUARED = 5.0, 1.08
R_STATION, PSI_STATION = 0.8, 0.0  # §6.2: "all velocities are presented at r̄ = 0.8 and ψ = 0"
PRINTED_THETA = 0.0432  # §6.1, as printed
BETZ = 16.0 / 27.0
T_END = 40.0  # Ωt: past d̄ = 18 (d = 2) by more than three revolutions
STEPS_ODD, STEPS_EVEN_FLAP = 40, 64
PARAMETERS = {"eta": ETA, "sigma": SIGMA, "lift_slope": LIFT_SLOPE, "states_per_harmonic": STATES,
              "lock_number": LOCK_NUMBER, "p_squared": P_SQUARED, "terminal": "zero", "r": R_STATION,
              "psi_deg": PSI_STATION, "t_end": T_END}  # fmt: skip

F, T = "F", "T"


def config(Q: int, M: int, d: float, *, lift_slope: float = LIFT_SLOPE, flapping: bool = True, t_end: float = T_END,
           states: int = STATES, r=(R_STATION,), psi_deg=(PSI_STATION,)) -> dict:
    """The ``[model]``/``[trim]``/``[solver]``/``[output]`` mapping of one Chapter 6 case.

    ``dt`` is the period of the coefficients (2π/Q, or 4π/Q for an even Q with flapping) over 40
    (64) steps, and ``t_end`` the first whole step at or after ``t_end``.
    """
    period = 2.0 * math.pi / (Q // 2 if (flapping and Q % 2 == 0) else Q)
    dt = period / (STEPS_EVEN_FLAP if (flapping and Q % 2 == 0) else STEPS_ODD)
    model = {"kind": "finite-blade", "blades": Q, "harmonics": M, "states": states, "sigma": SIGMA,
             "lift_slope": lift_slope, "climb": ETA, "spacing": float(d), "flapping": flapping}  # fmt: skip
    if flapping:
        model |= {"lock_number": LOCK_NUMBER, "p_squared": P_SQUARED}
    return {"model": model, "trim": {"mode": "wind-turbine"},
            "solver": {"method": "fast", "dt": dt, "t_end": dt * math.ceil(t_end / dt - 1e-9), "terminal": "zero"},
            "output": {"r": list(r), "psi_deg": list(psi_deg)}}  # fmt: skip


def turbine_model(Q: int, M: int, d: float, **kw) -> FiniteBladeCoaxial:
    """The finite-blade model of a Chapter 6 case, built from its wind-turbine configuration."""
    from coaxflow.config import parse_config

    return FiniteBladeCoaxial.from_config(parse_config(config(Q, M, d, **kw)))


@dataclass
class _Run:
    model: FiniteBladeCoaxial
    system: object
    traj: object
    pitch: tuple

    @property
    def t(self) -> np.ndarray:
        return self.traj.t

    def out(self, name: str) -> np.ndarray:
        y = self.traj.output(self.system, name)
        return y[:, 0]

    def last_rev(self, name: str) -> np.ndarray:
        return self.out(name)[self.t >= self.t[-1] - 2.0 * math.pi]


def case(Q: int, M: int, d: float, *, lift_slope: float = LIFT_SLOPE, t_end: float = T_END, cache: dict | None = None) -> _Run:
    """One time-marched Chapter 6 run from rest (``fast``, zero terminal values), optionally cached."""
    key = (Q, M, round(float(d), 9), lift_slope, t_end)
    if cache is not None and key in cache:
        return cache[key]
    cfg = config(Q, M, d, lift_slope=lift_slope, t_end=t_end)
    model = turbine_model(Q, M, d, lift_slope=lift_slope, t_end=t_end)
    system = model.system()
    pitch = model.wind_turbine_pitch()
    s = cfg["solver"]
    traj = solve(system, inputs=WithFixed(Step(pitch), tuple(system.fixed_values)), terminal=np.zeros(system.n_costates),
                 method="fast", dt=s["dt"], t_end=s["t_end"])  # fmt: skip
    run = _Run(model, system, traj, pitch)
    if cache is not None:
        cache[key] = run
    return run


def steady(model: FiniteBladeCoaxial, pitch=None):
    """(system, pitch, periodic steady state) of a model at its wind-turbine pitch (or ``pitch``)."""
    system = model.system()
    pitch = tuple(model.wind_turbine_pitch() if pitch is None else pitch)
    return system, pitch, operating_point(system, system.full_input(np.asarray(pitch, dtype=float)), terminal="steady")


# --- physical checks ---------------------------------------------------------------------------------

class _ConstantState:
    """A constant steady state (harmonics = 0) seen through the periodic-state interface."""

    def __init__(self, ss, period: float):
        self._ss, self.terminal, self.x, self.costate, self.period = ss, ss.terminal, ss.x, ss.costate, period

    def x_at(self, t):
        return np.broadcast_to(self.x, (np.size(t), self.x.size))

    def costate_at(self, t):
        return np.broadcast_to(self.costate, (np.size(t), self.costate.size))

    def output(self, system, name):
        return self._ss.output(system, name)


def _periodic(ss, model):
    return ss if hasattr(ss, "x_at") else _ConstantState(ss, 2.0 * math.pi / model.blades)


def _disk_rule(model: FiniteBladeCoaxial, order: int = 24):
    """Nodes (ν, r̄) and weights of ∫₀¹ f dν on the model's graded rule (rim-refined for close disks)."""
    return theta_rule(model.spacing, order=order, n_max=model.harmonics + model.states + 2)


def disk_mean_velocities(model: FiniteBladeCoaxial, system, ss, *, order: int = 24) -> dict[str, float]:
    """Disk- and revolution-mean of each velocity over the fixed-frame disk, (1/π)∫∫ V r̄ dr̄ dψ.

    The velocity is linear in the states, so its revolution mean is the shape functions applied to
    the revolution-mean states, co-states and terminal values (eqs. 5.27-5.30); the disk integral
    uses r̄ dr̄ = ν dν on the graded rule of :func:`coaxflow.coupling.theta_rule` and 4(M + 1) + 1
    equispaced azimuths (exact for harmonics ≤ M).
    """
    nu, r, w = _disk_rule(model, order)
    n_psi = 4 * (model.harmonics + 1) + 1
    psi = 360.0 * np.arange(n_psi) / n_psi
    rr, pp = np.meshgrid(r, psi, indexing="ij")
    weight = (np.repeat(w * nu, n_psi) / n_psi) * 2.0  # (1/π)∫dψ∫ r dr = mean over ψ of 2∫ f ν dν
    maps = model.velocity_maps(rr.ravel(), pp.ravel()).reduce(weight)
    g = model.state_groups()
    up, low = model.roles
    mean = {f"alpha_{up}": ss.x[g[f"alpha_{up}"]], f"alpha_{low}": ss.x[g[f"alpha_{low}"]],
            f"alpha_{up}_delayed": ss.x[g[f"alpha_{up}"]],  # the revolution mean of α(t − d̄) is that of α
            f"delta_{up}": ss.costate, f"delta_{up}_terminal": ss.terminal}  # fmt: skip
    return {name: float(v[0]) for name, v in maps.evaluate(mean).items()}


def _blade_inflow(model: FiniteBladeCoaxial, system, ss, t: np.ndarray, r: np.ndarray) -> dict[str, np.ndarray]:
    """Induced flow w seen by each blade (eqs. 5.15-5.16, 5.27-5.30): role -> (nt, Q, nr)."""
    Q = int(model.blades)
    up, low = model.roles
    g = model.state_groups()
    x, xd, c = ss.x_at(t), ss.x_at(t - system.delay), ss.costate_at(t)
    per_time = {f"alpha_{up}": x[:, g[f"alpha_{up}"]], f"alpha_{low}": x[:, g[f"alpha_{low}"]],
                f"alpha_{up}_delayed": xd[:, g[f"alpha_{up}"]], f"delta_{up}": c,
                f"delta_{up}_terminal": np.broadcast_to(ss.terminal, c.shape)}  # fmt: skip
    out = {}
    for X, direction in ((up, 1.0), (low, -1.0)):  # eqs. 5.10-5.11: the second rotor counter-rotates
        psi = direction * (t[:, None] + 2.0 * math.pi * np.arange(Q)[None, :] / Q)
        psi_deg = np.broadcast_to(np.rad2deg(psi)[:, :, None], (t.size, Q, r.size))
        rr = np.broadcast_to(r, psi_deg.shape)
        maps = model.velocity_maps(rr.ravel(), psi_deg.ravel())
        signals = {k: np.broadcast_to(v[:, None, None, :], psi_deg.shape + v.shape[-1:]).reshape(-1, v.shape[-1])
                   for k, v in per_time.items()}  # fmt: skip
        out[X] = maps.evaluate_pointwise(signals)[f"V_{X}"].reshape(psi_deg.shape)
    return out


def turbine_performance(model: FiniteBladeCoaxial, system, ss, pitch, *, order: int = 24, samples: int | None = None) -> dict:
    """Thrust and power of each rotor in the periodic steady state, from the blade-element loads.

    Per blade q (eq. 5.12, μ = 0, U_T = r̄): L̄_q = (πσa/2Q)(θ r̄² − U_P r̄) with U_P = η + w_q + ḃ_q r̄.
    Revolution means of

        C_T = (σa/2Q) Σ_q ∫₀¹ (θ r̄² − U_P r̄) dr̄,     C_P = −(σa/2Q) Σ_q ∫₀¹ (θ r̄² − U_P r̄) U_P dr̄,

    (C_P: power the rotor takes from the flow, per ρπR²(ΩR)³; the lift's in-plane part L·U_P/U_T
    times Ωr).  ``C_P_wind`` = 2C_P/η³ is P/(½ρAV∞³) with the free wind V∞ = ηΩR (Betz: 16/27);
    ``C_T_wind`` = −2C_T/η² (momentum optimum: 8/9).  ``C_P_without_flap_rate`` leaves ḃ r̄ out of the
    factor U_P (not out of the lift): in a periodic steady state the flap work ∮ ḃ ∫L r̄ dr̄ vanishes,
    so the two agree.  ``C_T_model`` is the model's own output (4/√3)τ₁⁰ for comparison.
    """
    ss = _periodic(ss, model)
    nu, r, w = _disk_rule(model, order)
    period = ss.period
    k_max = int(np.max(np.abs(ss.ks))) if hasattr(ss, "ks") else 0
    nt = samples or (2 * k_max + 9)
    t = period * np.arange(nt) / nt
    inflow = _blade_inflow(model, system, ss, t, r)
    Q, eta = int(model.blades), float(model.climb)
    k = model.sigma * model.lift_slope / (2.0 * Q)
    out = {}
    for j, X in enumerate(model.roles):
        theta = float(pitch[j])
        if model.flapping is not None and hasattr(ss, "output_at"):
            bdot = ss.output_at(system, f"bdot_{X}", t)
        else:
            bdot = np.zeros((nt, Q))
        up_flow = eta + inflow[X]  # η + w
        UP = up_flow + bdot[:, :, None] * r[None, None, :]
        h = theta * r - UP  # L̄ ∝ r̄ (θ r̄ − U_P); ∫ f r̄ dr̄ = ∫ f ν dν
        quad = w * nu
        C_T = k * float(np.mean(np.sum(h @ quad, axis=1)))
        C_P = -k * float(np.mean(np.sum((h * UP) @ quad, axis=1)))
        C_P0 = -k * float(np.mean(np.sum((h * up_flow) @ quad, axis=1)))
        out[X] = {"C_T": C_T, "C_T_model": float(np.ravel(ss.output(system, f"C_T_{X}"))[0]), "C_P": C_P,
                  "C_P_without_flap_rate": C_P0, "C_P_wind": 2.0 * C_P / eta**3, "C_T_wind": -2.0 * C_T / eta**2,
                  "C_P_wind_over_betz": 2.0 * C_P / eta**3 / BETZ}  # fmt: skip
    return out


def physical_check(model: FiniteBladeCoaxial, pitch=None) -> dict:
    """Momentum and Betz checks of one case at its periodic steady state (see the module docstring)."""
    system, pitch, ss = steady(model, pitch)
    op = model.wind_turbine_operating_point()
    up, low = model.roles
    v = float(model.freestream)
    means = disk_mean_velocities(model, system, ss)
    perf = turbine_performance(model, system, ss, pitch)
    C_TF = perf[up]["C_T_model"]
    return {
        "blades": int(model.blades), "harmonics": int(model.harmonics), "states": int(model.states), "spacing": float(model.spacing),
        "flapping": model.flapping is not None, "pitch": list(map(float, pitch)), "nu_momentum": op["nu"], "C_T_momentum": op["C_T"],
        "disk_mean": means,
        "front": {"mean_V_FF_over_nu": means[f"V_{up}{up}"] / op["nu"], "mean_V_F_over_nu": means[f"V_{up}"] / op["nu"],
                  "C_T_over_momentum": C_TF / op["C_T"],
                  "momentum_identity_rel_error": abs(means[f"V_{up}{up}"] - C_TF / (2.0 * v)) / abs(C_TF / (2.0 * v))},
        "trailing": {"mean_V_T_over_mean_V_F": means[f"V_{low}"] / means[f"V_{up}"],
                     "C_T_over_front": perf[low]["C_T_model"] / C_TF},
        "performance": perf,
        "quadrature_C_T_rel_error": max(abs(perf[X]["C_T"] / perf[X]["C_T_model"] - 1.0) for X in (up, low)),
    }  # fmt: skip


def model_consistent_pitch(model: FiniteBladeCoaxial) -> dict:
    """The common θ at which the model's own front-turbine thrust is eq. 6.2's C_T (C_T is affine in θ)."""
    system = model.system()
    goal = model.wind_turbine_operating_point()["C_T"]
    up = model.roles[0]
    g = [float(np.ravel(operating_point(system, system.full_input(np.array([th, th])), terminal="steady").output(system, f"C_T_{up}"))[0])
         for th in (0.0, 0.1)]  # fmt: skip
    theta = 0.1 * (goal - g[0]) / (g[1] - g[0])
    check = physical_check(model, (theta, theta))
    return {"theta": theta, "theta_eq_6_3": model.wind_turbine_pitch()[0], "check": check}


# --- figures -----------------------------------------------------------------------------------------

_LABEL = {f"V_{F}": r"$\bar V_F$", f"V_{T}": r"$\bar V_T$", f"V_{F}{F}": r"$\bar V_{FF}$", f"V_{F}{T}": r"$\bar V_{FT}$",
          f"V_{T}{T}": r"$\bar V_{TT}$", f"V_{T}{F}": r"$\bar V_{TF}$", f"b_{F}": "$b_F$", f"b_{T}": "$b_T$"}  # fmt: skip


def _what(name: str) -> str:
    role = name.split("_")[1][0]
    return ROLE_NAMES[role]


def _ylabel(name: str) -> str:
    return f"{_LABEL[name]} [rad] (blade 1)" if name.startswith("b_") else f"{_LABEL[name]}" + r"$/\Omega R$"


def _family_figure(runs: dict[str, _Run], name: str, title: str):
    """Curves of ``name`` from several runs, each with a dotted t̄ = d̄ line in its colour."""
    curves = {lab: (r.t, r.out(name)) for lab, r in runs.items()}
    fig = time_histories(curves, title=title, ylabel=_ylabel(name))
    ax = fig.axes[0]
    for line, r in zip(ax.get_lines(), runs.values()):
        ax.axvline(r.system.delay, color=line.get_color(), lw=0.9, ls=":")
    ax.legend(fontsize=7, title="dotted: t̄ = d̄", title_fontsize=7)
    return fig


def _passages(fig, run: _Run, *, sheets: bool):
    """Blade passages over ψ = 0 (red, 2πk/Q) and arriving sheets (purple, 2πk/Q + d̄); black t̄ = d̄."""
    ax = fig.axes[0]
    Q, d_bar, t_end = run.model.blades, run.system.delay, run.t[-1]
    for k in range(int(t_end / (2.0 * math.pi / Q)) + 1):
        tp = 2.0 * math.pi * k / Q
        ax.axvline(tp, color="red", lw=0.45, ls=":")
        if sheets and tp + d_bar <= t_end:
            ax.axvline(tp + d_bar, color="purple", lw=0.45, ls="--")
    ax.axvline(d_bar, color="black", lw=1.0)
    return fig


def _power_figure(power: dict, phys: dict):
    """C_P,wind of the front and trailing turbines and their sum vs d, Betz's limit, the isolated turbine."""
    d = np.array([float(k) for k in power])
    cF = np.array([v[F] for v in power.values()])
    cT = np.array([v[T] for v in power.values()])
    curves = {"front turbine": (d, cF), "trailing turbine": (d, cT), "sum (per disk area)": (d, cF + cT)}
    styles = {lab: {"marker": "o", "ms": 3} for lab in curves}
    fig = time_histories(curves, title="Power coefficients in the periodic steady state (Q = M = 3, a = "
                         f"{phys.get('lift_slope', LIFT_SLOPE):g})", ylabel=r"$C_P = P/(\frac{1}{2}\rho A V_\infty^3)$", styles=styles)
    ax = fig.axes[0]
    ax.axhline(BETZ, color="black", lw=1.0, ls="--", label="Betz 16/27")
    iso = [c for c in phys["cases"] if c["spacing"] == 100.0 and c["blades"] == 3 and c["harmonics"] == 3]
    if iso:
        ax.axhline(iso[0]["performance"][F]["C_P_wind"], color="0.5", lw=1.0, ls=":", label="front turbine alone (d = 100)")
    ax.set_xlabel("spacing d (rotor radii)")
    ax.legend(fontsize=7)
    return fig


def _max_to_min(run: _Run, name: str) -> float | None:
    """Mean time (Ωt) from a local maximum to the next local minimum over the last revolution."""
    t, y = run.t, run.out(name)
    late = t >= t[-1] - 2.0 * math.pi
    mx = np.nonzero(late[1:-1] & (y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    mn = np.nonzero(late[1:-1] & (y[1:-1] < y[:-2]) & (y[1:-1] <= y[2:]))[0] + 1
    gaps = [float(t[mn[mn > i][0]] - t[i]) for i in mx if np.any(mn > i)]
    return float(np.mean(gaps)) if gaps else None


def _extrema(y: np.ndarray) -> dict:
    return {"max": float(y.max()), "min": float(y.min()), "mean": float(y.mean()), "peak_to_peak": float(np.ptp(y))}


def _rel_change(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(b - a).max() / np.abs(a).max())


def _slope_jump(run: _Run, name: str, t0: float, m: int = 2) -> float | None:
    """|slope after − slope before| of ``name`` at the grid node nearest t0, over m steps."""
    t, y = run.t, run.out(name)
    dt = t[1] - t[0]
    k = int(round(t0 / dt))
    if k - m < 0 or k + m >= t.size:
        return None
    return float(abs((y[k + m] - y[k]) / (m * dt) - (y[k] - y[k - m]) / (m * dt)))


def _dominant_per_rev(run: _Run, name: str, revs: int = 2) -> float:
    t, y = run.t, run.out(name)
    y = y[t >= t[-1] - revs * 2.0 * math.pi]
    spec = np.abs(np.fft.rfft(y - y.mean()))
    freq = np.fft.rfftfreq(y.size, d=t[1] - t[0]) * 2.0 * math.pi
    return float(freq[np.argmax(spec[1:]) + 1])


@dataclass(frozen=True)
class _Plan:
    s1: tuple[float, ...]  # d = 0.1-0.9
    s2: tuple[float, ...]  # d = 1.1-1.9
    sf: tuple[float, ...]  # flapping, d = 0.1-2.0
    hd: tuple[float, ...]  # spacings of the harmonic families
    fams: tuple[tuple[int, int], ...]  # (Q, M) run at the spacing families
    harm: dict  # Q -> harmonics of the harmonic families
    t_end: float
    phys_isolated_states: tuple[int, ...]
    phys_cases: tuple[tuple[int, int, float], ...]
    helicopter_spacings: tuple[float, ...]


FULL = _Plan(s1=(0.1, 0.3, 0.5, 0.7, 0.9), s2=(1.1, 1.3, 1.5, 1.7, 1.9), sf=(0.1, 0.5, 1.0, 1.5, 2.0), hd=(0.1, 0.5, 1.0, 2.0),
             fams=((3, 3), (3, 6), (4, 4), (4, 8)), harm={3: (3, 6, 9, 12), 4: (4, 8, 12, 16)}, t_end=T_END,
             phys_isolated_states=(2, 4, 6, 10),
             phys_cases=((3, 3, 0.1), (3, 3, 0.5), (3, 3, 1.0), (3, 3, 2.0), (3, 3, 100.0),
                         (4, 4, 0.1), (4, 4, 0.5), (4, 4, 1.0), (4, 4, 2.0), (4, 4, 100.0),
                         (3, 0, 100.0), (3, 0, 0.5), (3, 6, 100.0), (3, 9, 100.0), (3, 12, 100.0), (4, 8, 100.0)),
             helicopter_spacings=tuple(round(0.1 * k, 1) for k in range(1, 21)))  # fmt: skip
QUICK = _Plan(s1=(0.1, 0.5), s2=(1.1,), sf=(0.1, 0.5), hd=(0.1,), fams=((3, 3),), harm={3: (0, 3), 4: ()},
              t_end=25.0, phys_isolated_states=(2,), phys_cases=((3, 3, 0.5), (3, 3, 100.0)),
              helicopter_spacings=(0.5, 2.0))  # fmt: skip

#: (figure, quantity, Q, M, spacing set) of §6.2.1 as the captions list them.
SPACING_FIGURES = (
    (1, "V_F", 3, 3, "s1"), (2, "V_F", 3, 6, "s1"), (3, "V_F", 4, 4, "s1"), (4, "V_F", 4, 8, "s1"),
    (5, "V_T", 3, 3, "s1"), (6, "V_T", 3, 6, "s2"), (7, "V_T", 4, 4, "s2"), (8, "V_T", 4, 8, "s2"),
    (13, "V_TT", 3, 3, "s1"), (14, "V_TT", 3, 3, "s2"), (15, "V_TT", 4, 4, "s1"), (16, "V_TT", 4, 4, "s2"),
    (17, "V_TF", 3, 3, "s1"), (18, "V_TF", 3, 3, "s2"), (19, "V_TF", 4, 4, "s1"), (20, "V_TF", 4, 4, "s2"),
    (39, "b_F", 3, 3, "sf"), (40, "b_F", 4, 4, "sf"), (41, "b_T", 3, 3, "sf"), (42, "b_T", 4, 4, "sf"),
)  # fmt: skip
COMPONENT_FIGURES = ((9, 3, 3, 0.1), (10, 3, 3, 0.5), (11, 4, 4, 0.1), (12, 4, 4, 0.5))
#: (figure, quantity, Q, d) of §6.2.2-6.2.3 with varied harmonics.  Figs. 6-46 to 6-48 are captioned
#: "front turbine", but §6.2.3 says Figs. 6-45 to 6-48 show b_T, and a front-turbine 6-47 would repeat
#: 6-44: they are drawn for the trailing turbine (docs/chapter6.md).
HARMONIC_FIGURES = (
    (21, "V_F", 3, 0.1), (22, "V_F", 3, 0.5), (23, "V_F", 4, 0.1), (24, "V_F", 4, 0.5),
    (25, "V_T", 3, 0.1), (26, "V_T", 3, 0.5), (27, "V_T", 3, 1.0), (28, "V_T", 3, 2.0),
    (29, "V_T", 4, 0.1), (30, "V_T", 4, 0.5), (31, "V_T", 4, 1.0), (32, "V_T", 4, 2.0),
    (33, "V_TT", 3, 0.1), (34, "V_TT", 4, 0.1),
    (35, "V_TF", 3, 0.1), (36, "V_TF", 3, 2.0), (37, "V_TF", 4, 0.1), (38, "V_TF", 4, 2.0),
    (43, "b_F", 3, 0.1), (44, "b_F", 4, 0.1), (45, "b_T", 3, 0.1), (46, "b_T", 3, 2.0), (47, "b_T", 4, 0.1), (48, "b_T", 4, 2.0),
)  # fmt: skip


def _runs_needed(plan: _Plan) -> list[tuple[int, int, float]]:
    need = set()
    for _, _, Q, M, rng in SPACING_FIGURES:
        if (Q, M) in plan.fams:
            need |= {(Q, M, d) for d in getattr(plan, rng)}
    for _, Q, M, d in COMPONENT_FIGURES:
        if (Q, M) in plan.fams and d in plan.s1:
            need.add((Q, M, d))
    for _, _, Q, d in HARMONIC_FIGURES:
        if d in plan.hd:
            need |= {(Q, M, d) for M in plan.harm[Q]}
    return sorted(need, key=lambda k: (k[0] * 100 + k[1], k[2]))


def reproduce_chapter6(out: Path, *, progress: bool = False, quick: bool = False, lift_slope: float = LIFT_SLOPE) -> list[Path]:
    """Write Figs. 6-1 to 6-48 and ``chapter6_summary.json`` into ``out``; return the paths written.

    ``quick`` (smoke tests, well under 30 s) runs Q = 3, M = 3 at three spacings and M = 0 at
    d = 0.1 (the harmonic families' code path), and the physical checks on three cases; figures
    whose cases are not run are skipped.
    ``lift_slope`` = 6.0 reproduces the printed θ = 0.0432 of §6.1 (the default 5.73 is the stated a;
    docs/chapter6.md).
    """
    import time

    start = time.perf_counter()
    out = owned_directory(out, "study folder")
    plan = QUICK if quick else FULL
    written: list[Path] = []
    cache: dict = {}
    summary: dict = {"parameters": PARAMETERS | {"lift_slope": lift_slope, "quick": quick, "t_end": plan.t_end}, "figures": {}}

    def write(fig, fname, caption):
        path = save(fig, out / fname)
        written.append(path)
        summary["figures"][Path(path).name] = caption

    needed = _runs_needed(plan)
    runs_timing = {}
    for Q, M, d in tqdm(needed, disable=not progress, desc="chapter6 runs", unit="run"):
        t0 = time.perf_counter()
        case(Q, M, d, lift_slope=lift_slope, t_end=plan.t_end, cache=cache)
        runs_timing[f"Q{Q}M{M}_d{d:g}"] = time.perf_counter() - t0

    def get(Q, M, d) -> _Run:
        return case(Q, M, d, lift_slope=lift_slope, t_end=plan.t_end, cache=cache)

    # ---- trim (§6.1) ---------------------------------------------------------------------------------
    m0 = turbine_model(3, 3, 0.5, lift_slope=lift_slope)
    op = m0.wind_turbine_operating_point()
    summary["trim"] = {"nu": op["nu"], "C_T": op["C_T"], "theta": op["theta"], "freestream_v": float(m0.freestream),
                       "printed_theta": PRINTED_THETA, "roles": list(m0.roles),
                       "theta_by_lift_slope": {f"{a:g}": turbine_model(3, 3, 0.5, lift_slope=a).wind_turbine_pitch()[0] for a in (5.73, 6.0)},
                       "lift_slope_reproducing_printed_theta": 6.0 * op["C_T"] / (SIGMA * (PRINTED_THETA - 1.5 * (ETA + op["nu"]))),
                       "delays": {f"d={d:g}": d / float(m0.freestream) for d in sorted(set(plan.s1 + plan.s2 + plan.sf + plan.hd))}}  # fmt: skip

    # ---- spacing families: Figs. 6-1 to 6-8, 6-13 to 6-20, 6-39 to 6-42 ------------------------------------
    fam_stats: dict = {}
    for fig_id, name, Q, M, rng in SPACING_FIGURES:
        if (Q, M) not in plan.fams:
            continue
        ds = getattr(plan, rng)
        runs = {f"d = {d:g} (d̄ = {get(Q, M, d).system.delay:.3g})": get(Q, M, d) for d in ds}
        what = _what(name)
        title = f"Fig. 6-{fig_id}: {_LABEL[name]} ({what}), Q = {Q}, M = {M}, d = {ds[0]:g}–{ds[-1]:g}"
        fname = f"fig6_{fig_id:02d}_{name}_Q{Q}_M{M}_d{ds[0]:g}-{ds[-1]:g}.png"
        write(_family_figure(runs, name, title), fname,
              f"{name} at r̄ = 0.8, ψ = 0 ({what}), Q = {Q}, M = {M}, spacings {list(ds)}")  # fmt: skip
        rows = {}
        for d in ds:
            r = get(Q, M, d)
            rows[f"{d:g}"] = _extrema(r.last_rev(name)) | {"delay": float(r.system.delay),
                                                            "slope_jump_at_dbar": _slope_jump(r, name, r.system.delay)}
        lasts = [get(Q, M, d).last_rev(name) for d in ds]
        stat = {"last_rev_by_spacing": rows,
                "spread_of_maxima": float(np.ptp([row["max"] for row in rows.values()])),
                "spread_of_minima": float(np.ptp([row["min"] for row in rows.values()])),
                "rel_change_between_neighbouring_spacings": {f"{a:g}->{b:g}": _rel_change(x, y)
                                                             for a, b, x, y in zip(ds[:-1], ds[1:], lasts[:-1], lasts[1:])}}  # fmt: skip
        if len(ds) > 1:  # before the first wake arrives, the runs differ only through the on-disk terms
            t_first = min(get(Q, M, d).system.delay for d in ds)
            r0 = get(Q, M, ds[0])
            early = r0.t < t_first
            ys = np.array([get(Q, M, d).out(name)[: r0.t.size][early] for d in ds])
            stat["spread_before_first_arrival_rel"] = float(np.ptp(ys, axis=0).max() / max(np.abs(ys).max(), 1e-300))
            if name in (f"V_{T}{T}",):  # Fig. 6-14's windows: 0 < t < 2π, 2π < t < 5π, t > 5π
                win = {}
                for lab, (a, b) in {"0-2pi": (0, 2 * math.pi), "2pi-5pi": (2 * math.pi, 5 * math.pi), "5pi-end": (5 * math.pi, 1e9)}.items():
                    sel = (r0.t >= a) & (r0.t < b)
                    yy = np.array([get(Q, M, d).out(name)[: r0.t.size][sel] for d in ds])
                    win[lab] = float(np.ptp(yy, axis=0).max() / np.abs(yy).max())
                stat["spread_by_window_rel"] = win
        if name.startswith("b_"):
            stat["dominant_frequency_per_rev_last_2_revs"] = {f"{d:g}": _dominant_per_rev(get(Q, M, d), name) for d in ds}
        fam_stats[f"fig6_{fig_id:02d}"] = {"quantity": name, "Q": Q, "M": M} | stat
    summary["spacing_families"] = fam_stats

    # ---- components: Figs. 6-9 to 6-12 ----------------------------------------------------------------------
    comps = {}
    for fig_id, Q, M, d in COMPONENT_FIGURES:
        if (Q, M) not in plan.fams or d not in plan.s1:
            continue
        r = get(Q, M, d)
        names = (f"V_{F}{F}", f"V_{F}{T}", f"V_{T}{T}", f"V_{T}{F}")
        curves = {_LABEL[n]: (r.t, r.out(n)) for n in names}
        fig = _passages(time_histories(curves, title=f"Fig. 6-{fig_id}: velocity components, Q = {Q}, M = {M}, d = {d:g}",
                                       ylabel=r"$\bar V/\Omega R$"), r, sheets=True)  # fmt: skip
        write(fig, f"fig6_{fig_id:02d}_components_Q{Q}_M{M}_d{d:g}.png", f"V_FF, V_FT, V_TT, V_TF at r̄ = 0.8, ψ = 0; Q = {Q}, M = {M}, d = {d:g}")
    for Q, M in plan.fams:
        if M != Q:
            continue
        by_d = {}
        for d in sorted(set(plan.s1 + plan.s2)):
            r = get(Q, M, d)
            row = {n: _extrema(r.last_rev(n)) for n in (f"V_{F}{F}", f"V_{F}{T}", f"V_{T}{T}", f"V_{T}{F}")}
            row["V_FT_over_V_FF_mean"] = row[f"V_{F}{T}"]["mean"] / row[f"V_{F}{F}"]["mean"]
            row["V_TF_over_V_FF_mean"] = row[f"V_{T}{F}"]["mean"] / row[f"V_{F}{F}"]["mean"]
            row["V_TF_over_V_FF_peak_to_peak"] = row[f"V_{T}{F}"]["peak_to_peak"] / row[f"V_{F}{F}"]["peak_to_peak"]
            by_d[f"{d:g}"] = row
        comps[f"Q{Q}M{M}"] = by_d
    summary["components_last_rev"] = comps

    # ---- harmonic families: Figs. 6-21 to 6-38, 6-43 to 6-48 ------------------------------------------------
    harm_stats = {}
    for fig_id, name, Q, d in HARMONIC_FIGURES:
        Ms = plan.harm[Q]
        if not Ms or d not in plan.hd:
            continue
        runs = {f"M = {M}": get(Q, M, d) for M in Ms}
        what = _what(name)
        fig = _passages(_family_figure(runs, name, f"Fig. 6-{fig_id}: {_LABEL[name]} ({what}), Q = {Q}, d = {d:g}, varied harmonics"),
                        next(iter(runs.values())), sheets=name[2:3] == T or name == f"b_{T}")  # fmt: skip
        write(fig, f"fig6_{fig_id:02d}_{name}_Q{Q}_d{d:g}_harmonics.png", f"{name} at r̄ = 0.8, ψ = 0 ({what}), Q = {Q}, d = {d:g}, M = {list(Ms)}")
        ref = runs[f"M = {Ms[-1]}"]
        harm_stats[f"fig6_{fig_id:02d}"] = {
            "quantity": name, "Q": Q, "d": d,
            "last_rev_rel_difference_to_highest_M": {lab: _rel_change(ref.last_rev(name), r.last_rev(name)) for lab, r in runs.items()},
            "whole_run_rel_difference_to_highest_M": {lab: _rel_change(ref.out(name), r.out(name)) for lab, r in runs.items()},
            "last_rev": {lab: _extrema(r.last_rev(name)) for lab, r in runs.items()},
            "last_rev_max_to_next_min": {lab: _max_to_min(r, name) for lab, r in runs.items()},
        }  # fmt: skip
    summary["harmonic_families"] = harm_stats

    # ---- key numbers of §6.2 -------------------------------------------------------------------------------
    key = {}
    for Q, M in plan.fams:
        key[f"Q{Q}M{M}_V_F_last_rev"] = {f"{d:g}": _extrema(get(Q, M, d).last_rev(f"V_{F}")) for d in plan.s1}
    # blade passage (t = 2πk/Q) between the neighbouring minimum and maximum of V_F (M = Q, d = 0.5)
    for Q, M in plan.fams:
        if M != Q or 0.5 not in plan.s1:
            continue
        r = get(Q, M, 0.5)
        t, y = r.t, r.out(f"V_{F}")
        P = round((2.0 * math.pi / Q) / (t[1] - t[0]))
        fracs = []
        for kk in range(int((t[-1] - 2.0 * math.pi) / (2.0 * math.pi / Q)) + 1, int(t[-1] / (2.0 * math.pi / Q))):
            i = int(round(2.0 * math.pi * kk / Q / (t[1] - t[0])))
            lo, hi = max(i - P // 2, 0), min(i + P // 2, t.size - 1)
            seg = y[lo : hi + 1]
            i_min, i_max = lo + int(np.argmin(seg)), lo + int(np.argmax(seg))
            if i_max != i_min:
                fracs.append(float((t[i] - t[i_min]) / (t[i_max] - t[i_min])))
        key[f"Q{Q}M{M}_d0.5_blade_passage_position_between_min_and_max"] = fracs
    # sheet arrivals and extrema of V_TF with the most harmonics (Figs. 6-35 to 6-38)
    for Q in (3, 4):
        Ms = plan.harm[Q]
        if not Ms:
            continue
        for d in plan.hd:
            r = get(Q, Ms[-1], d)
            t, y = r.t, r.out(f"V_{T}{F}")
            late = t >= t[-1] - 2.0 * math.pi
            imin = np.nonzero(late[1:-1] & (y[1:-1] < y[:-2]) & (y[1:-1] < y[2:]))[0] + 1
            Tb = 2.0 * math.pi / Q
            offs = [float(((t[i] - r.system.delay) / Tb + 0.5) % 1.0 - 0.5) for i in imin]
            key[f"Q{Q}M{Ms[-1]}_d{d:g}_V_TF_minima_offset_from_sheet_arrival_in_blade_periods"] = offs
    summary["key_numbers"] = key

    # ---- physical checks (periodic steady states) ---------------------------------------------------------
    phys = {"betz": BETZ, "lift_slope": lift_slope, "isolated_axisymmetric": [], "cases": []}
    for N in plan.phys_isolated_states:
        m = turbine_model(3, 0, 100.0, lift_slope=lift_slope, flapping=False, states=N)
        phys["isolated_axisymmetric"].append(physical_check(m))
    for Q, M, d in plan.phys_cases:
        phys["cases"].append(physical_check(turbine_model(Q, M, d, lift_slope=lift_slope)))
    # the wake's radial shape: axisymmetric tandem turbines (no flapping) with more radial states
    phys["axisymmetric_tandem_vs_states"] = {
        f"d={d:g}": {str(N): {X: c["performance"][X]["C_P_wind"] for X in (F, T)} | {"C_T_T_over_front": c["trailing"]["C_T_over_front"],
                                                                                    "mean_V_T_over_mean_V_F": c["trailing"]["mean_V_T_over_mean_V_F"]}
                     for N in plan.phys_isolated_states
                     for c in (physical_check(turbine_model(3, 0, d, lift_slope=lift_slope, flapping=False, states=N)),)}
        for d in (0.5, 2.0, 100.0)}  # fmt: skip
    phys["model_consistent_pitch_Q3M3_d0.5"] = model_consistent_pitch(turbine_model(3, 3, 0.5, lift_slope=lift_slope))
    # V_TF/V_FF (disk means) vs spacing beside the helicopter of Chapter 5 (θ = 0.1605, η = v = 0.1)
    power: dict = {}
    sat = {"definition": "revolution means of V_TF/V_FF (V_LU/V_UU): over the disk, and at r = 0.8, psi = 0",
           "wind_turbine": {}, "helicopter_ch5": {}}
    for d in plan.helicopter_spacings:
        m = turbine_model(3, 3, d, lift_slope=lift_slope)
        s, _, ss = steady(m)
        mean = disk_mean_velocities(m, s, ss)
        station = float(ss.output(s, f"V_{T}{F}")[0] / ss.output(s, f"V_{F}{F}")[0])
        sat["wind_turbine"][f"{d:g}"] = {"disk": mean[f"V_{T}{F}"] / mean[f"V_{F}{F}"], "station": station}
        perf = turbine_performance(m, s, ss, m.wind_turbine_pitch())
        power[f"{d:g}"] = {X: perf[X]["C_P_wind"] for X in (F, T)} | {"C_T_F_over_momentum": perf[F]["C_T_model"] / op["C_T"],
                                                                      "mean_V_F_over_nu": mean[f"V_{F}"] / op["nu"]}  # fmt: skip
        h = FiniteBladeCoaxial(blades=3, harmonics=3, states=STATES, sigma=SIGMA, lift_slope=5.73, freestream=0.1, climb=0.1,
                               spacing=d, flapping=m.flapping, stations=m.stations)  # fmt: skip
        s, _, ss = steady(h, (0.1605, 0.1605))
        mean = disk_mean_velocities(h, s, ss)
        station = float(ss.output(s, "V_LU")[0] / ss.output(s, "V_UU")[0])
        sat["helicopter_ch5"][f"{d:g}"] = {"disk": mean["V_LU"] / mean["V_UU"], "station": station}
    phys["V_TF_over_V_FF_vs_spacing"] = sat
    phys["power_vs_spacing_Q3M3"] = power
    write(_power_figure(power, phys), "chapter6_power_vs_spacing.png",
          "C_P,wind = P/(½ρAV∞³) of each turbine and their sum against the spacing (Q = M = 3, periodic steady state), beside Betz's 16/27")
    # sensitivity of the figures to a (Q = 3, M = 3): eq. 6.3 with a = 5.73 or 6.0, and the printed θ with a = 5.73
    sens = {}
    for d in ((0.5,) if quick else (0.1, 0.5, 2.0)):
        curves = {}
        for lab, a, th in (("a=5.73", 5.73, None), ("a=6.0", 6.0, None), ("a=5.73,theta=0.0432", 5.73, PRINTED_THETA)):
            m = turbine_model(3, 3, d, lift_slope=a)
            s, pitch, ss = steady(m, None if th is None else (th, th))
            tt = np.linspace(0.0, 2.0 * math.pi / 3.0, 240, endpoint=False)
            curves[lab] = {"V_F": ss.output_at(s, f"V_{F}", tt)[:, 0], "V_T": ss.output_at(s, f"V_{T}", tt)[:, 0],
                           "C_T_F": float(np.ravel(ss.output(s, f"C_T_{F}"))[0]), "theta": pitch[0]}  # fmt: skip
        base = curves["a=5.73"]
        sens[f"{d:g}"] = {lab: {"theta": c["theta"], "C_T_F": c["C_T_F"],
                                "V_F_rel_difference": _rel_change(base["V_F"], c["V_F"]), "V_T_rel_difference": _rel_change(base["V_T"], c["V_T"])}
                          for lab, c in curves.items()}  # fmt: skip
    phys["lift_slope_sensitivity_periodic_steady_state"] = sens
    summary["physical_checks"] = phys
    summary["runtime_s"] = {"runs": runs_timing, "total": time.perf_counter() - start}
    path = out / "chapter6_summary.json"
    write_text_atomic(path, json.dumps(summary, indent=2, default=float))
    written.append(path)
    return written
