"""Benchmarks of the solvers: µs per step, real-time factor, speed-up of ``fast`` (issue 5).

``run_benchmarks()`` times, in one process on one machine, the proof of concept (coaxial,
flapping, d = 1) and the infinite-blade model at N = 2, 10, 20 states (flapping, d = 1, so
d̄ = d/v = 10), with ``fast``, ``march`` and ``convolution`` on the same configuration and step.
The reference solvers are run over a shorter span and compared per step: their cost per step
grows with the loaded part of the window, so their figure is the difference of a run to ``d̄``
and a run to ``t_reference > d̄`` (steps with a full window only; ``quick`` takes the plain
average from ``t = 0``, which flatters them).  Real-time factor = simulated seconds per wall-clock second,
with Ω = 40 rad/s, i.e. one second of flight is 40 units of Ωt:

    RTF = (dt / Ω) / (seconds per step).

Performance is measured here, never asserted by timed unit tests.
"""

from __future__ import annotations

import math
import os
import platform
import time
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

from coaxflow.inputs import Step, WithFixed
from coaxflow.solvers import SOLVERS, grid_steps
from coaxflow.system import DelaySystem
from coaxflow.trim import operating_point

__all__ = ["OMEGA", "BenchCase", "default_cases", "run_benchmarks", "format_benchmarks", "print_benchmarks", "machine"]

#: Rotor speed used for the real-time factor (rad/s): one second is 40 units of Ωt.
OMEGA = 40.0


@dataclass(frozen=True)
class BenchCase:
    """One benchmark configuration: a system factory, its step and the spans per method."""

    name: str
    build: Callable[[], DelaySystem]
    dt: float
    t_fast: float  # span of the fast run (Ωt)
    t_reference: float  # span of the march / convolution runs (Ωt), > delay
    pitch: tuple[float, ...]
    extra_fast_dts: tuple[float, ...] = ()  # further steps timed with fast only
    methods: tuple[str, ...] | None = None  # None: every method asked for; else only these
    terminal: str = "steady"  # co-state terminal value: the steady one of the pitch, or zero
    group: str = ""  # cases of one scan (e.g. the window-length scan) share a group
    stepper_dt: float | None = None  # also time the real-time stepper's compiled loop at this step
    stepper_kernels: tuple[str, ...] = ("generic", "specialised")  # kernels timed for the stepper


def machine() -> str:
    """One line describing this machine (for the printed and documented figures)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def default_cases(*, quick: bool = False) -> tuple[list[BenchCase], list[str]]:
    """The issue's cases; infinite-blade ones only if :mod:`coaxflow.models.infinite` imports.

    Returns ``(cases, notes)``.  ``quick`` shortens every span (for smoke tests).
    """
    from coaxflow.models.poc import Flapping, PocCoaxialRotor

    notes: list[str] = []
    scale = 0.1 if quick else 1.0
    cases = [
        BenchCase(
            "poc-coaxial flapping d=1",
            lambda: PocCoaxialRotor(spacing=1.0, flapping=Flapping(5.0, 1.08)).system(),
            dt=0.02,
            t_fast=max(20.0, 4000.0 * scale),
            t_reference=1.4 if quick else 3.0,  # d̄ = 1
            pitch=(1.0, 1.5),
        )
    ]
    try:
        from coaxflow.models.infinite import InfiniteBladeCoaxial
    except ImportError as exc:  # the infinite-blade model is optional for the bench
        notes.append(f"infinite-blade cases skipped: cannot import coaxflow.models.infinite ({exc})")
        return cases, notes
    for N in (2, 10, 20):

        def build(N=N):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # conditioning warnings of large bases
                return InfiniteBladeCoaxial(
                    states=N, sigma=0.1, lift_slope=5.73, freestream=0.1, spacing=1.0, flapping=Flapping(5.0, 1.08)
                ).system()

        # RK4 (march, convolution) is unstable at dt = 0.05 for N = 20 (|eig A|·dt ≈ 3.7 > 2.8):
        # that case is compared at dt = 0.025 and fast alone is timed at 0.05 as well.
        dt = 0.025 if N == 20 else 0.05
        cases.append(
            BenchCase(
                f"infinite-blade N={N} flapping d=1",
                build,
                dt=dt,
                t_fast=max(40.0, 4000.0 * scale),
                t_reference=10.0 + (20 * dt if quick else 5.0),  # d̄ = 10
                pitch=(0.05, 0.05),
                extra_fast_dts=(0.05,) if N == 20 else (),
                stepper_dt=0.05 if N in (10, 20) else None,
            )
        )
    # window-length scan: N = 10, flapping, dt = 0.05, d̄/dt = 100 … 1600 (d = 0.5 … 8, v = 0.1)
    for ratio in (100, 200, 400, 800, 1600):
        d = ratio * 0.05 * 0.1

        def build(d=d):
            return InfiniteBladeCoaxial(states=10, spacing=d, flapping=Flapping(5.0, 1.08)).system()

        cases.append(BenchCase(f"window scan N=10 d̄/dt={ratio}", build, dt=0.05, t_fast=max(40.0, 4000.0 * scale),
                               t_reference=0.0, pitch=(0.05, 0.05), methods=("fast",), group="window scan",
                               stepper_dt=0.05, stepper_kernels=("generic",)))  # fmt: skip
    # finite blades (Chapter 5): Q = 3, M = 3 and Q = 4, M = 16, flapping, d = 1, zero terminal values
    from coaxflow.models.finite import FiniteBladeCoaxial

    for Q, M, P, refs in ((3, 3, 40, True), (4, 16, 32, False)):

        def build(Q=Q, M=M):
            return FiniteBladeCoaxial(blades=Q, harmonics=M, states=2, spacing=1.0, climb=0.1,
                                      flapping=Flapping(5.0, 1.08)).system()  # fmt: skip

        period = 2 * math.pi / (Q // 2 if Q % 2 == 0 else Q)  # of the dynamics (flapping, even Q: 4π/Q)
        dt = period / P
        cases.append(BenchCase(
            f"finite-blade Q={Q} M={M} flapping d=1", build, dt=dt, t_fast=max(20 * dt, 2000.0 * scale),
            t_reference=10.0 + (5 * dt if quick else 2.0), pitch=(0.1605, 0.1605),
            methods=None if (refs and not quick) else ("fast",), terminal="zero",
            stepper_dt=None if refs else dt, stepper_kernels=("specialised",),  # the default kernel (issue 25)
        ))  # fmt: skip
    # forward flight (issue 22): Q = 3, M = 6, N = 2, μ = 0.2 (χ = 63°), flapping, d = 0.25, 80 steps
    # per blade period; the stepper's real-time factor is the figure of merit (goal ≥ 100 at Ω = 40 rad/s)

    def build_forward():
        return FiniteBladeCoaxial(blades=3, harmonics=6, states=2, spacing=0.25, freestream=0.1, advance_ratio=0.2,
                                  flapping=Flapping(5.0, 1.08)).system()  # fmt: skip

    dt = (2 * math.pi / 3) / 80
    cases.append(BenchCase(
        "forward flight Q=3 M=6 N=2 mu=0.2 flapping d=0.25", build_forward, dt=dt, t_fast=max(20 * dt, 2000.0 * scale),
        t_reference=0.0, pitch=(0.1, 0.12), methods=("fast",), terminal="zero", stepper_dt=dt,
    ))  # fmt: skip
    return cases, notes


def _time_solver(method: str, system: DelaySystem, inputs, delta_T, dt: float, t_end: float) -> tuple[float, int]:
    n = grid_steps(dt, t_end)
    t0 = time.perf_counter()
    SOLVERS[method](system, inputs, delta_T, dt=dt, n_steps=n, progress=False)
    return time.perf_counter() - t0, n


def _time_window_steps(
    method: str, system: DelaySystem, inputs, delta_T, dt: float, t_ref: float, quick: bool = False, repeat: int = 1
) -> tuple[float, int, str]:
    """Per-step cost of a reference solver with the window fully loaded (``quick``: plain average).

    Two runs (to ``d̄`` and to ``t_ref > d̄``); the difference covers only steps whose window is
    full, where the reference solvers' cost per step is steady (the first delay, with a partly
    loaded window, is cheaper for them and would flatter them). Returns the seconds, the steps they
    cover and which of the two was timed (``"full window"`` or ``"whole run"``).
    """
    if quick:
        secs, n = _time_solver(method, system, inputs, delta_T, dt, dt * round(t_ref / dt))
        return secs, n, "whole run"
    d = system.delay
    t_a = dt * math.floor(d / dt + 1e-9)
    t_b = dt * round(t_ref / dt)
    # A pair whose difference is small is timed again (best of up to ``repeat`` interleaved pairs):
    # one noisy pair on a loaded machine must not decide the fallback below, which changes what the
    # record counts. Long runs, whose difference is large, are timed once.
    sa = sb = math.inf
    for _ in range(max(1, repeat)):
        a, na = _time_solver(method, system, inputs, delta_T, dt, t_a)
        b, nb = _time_solver(method, system, inputs, delta_T, dt, t_b)
        sa, sb = min(sa, a), min(sb, b)
        if sb - sa > 0.25 * sb:
            break
    if sb - sa <= 0.05 * sb:  # set-up dominates (periodic kernels): the difference is timer noise
        return sb, nb, "whole run"
    return sb - sa, nb - na, "full window"


def _time_fast(system, inputs, delta_T, dt, t_end, repeat) -> tuple[float, int, float, float]:
    """Best-of-``repeat`` wall and CPU time of the compiled loop (plan and compilation excluded)."""
    from coaxflow.solvers.fast import build_plan, fast_trajectory

    t0 = time.perf_counter()
    plan = build_plan(system, dt, delta_T)
    plan_s = time.perf_counter() - t0
    n = max(1, round(t_end / dt))
    u = inputs(dt * np.arange(n + 1))
    fast_trajectory(plan, u[: min(n + 1, 64)])  # compile, or load numba's cache
    best, best_cpu = math.inf, math.inf
    for _ in range(max(1, repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        fast_trajectory(plan, u)
        best, best_cpu = min(best, time.perf_counter() - t0), min(best_cpu, time.process_time() - c0)
    return best, n, plan_s, best_cpu


def _time_stepper(system, pitch, dt, t_end, repeat, kernel, terminal="steady") -> dict:
    """Best-of-``repeat`` wall and CPU time of :meth:`Stepper.run` over ``t_end`` (compilation
    excluded), and in the same rounds, interleaved, the CPU time of the step's arithmetic floor
    (:class:`coaxflow.solvers.floor.Floor`: the same multiply-adds as dense loops, outputs included).

    Returns the record's fields: ``steps``, ``seconds``, ``us_per_step``, ``cpu_us_per_step``,
    ``floor_us_per_step`` (CPU), ``floor_ratio`` (step / floor, CPU times), ``floor_macs``,
    ``floor_kb`` (matrix data a step reads), ``floor_resident_mb`` (all its phases)."""
    from coaxflow.solvers.floor import Floor, step_cost
    from coaxflow.stepper import Stepper

    st = Stepper(system, dt=dt, terminal=terminal, steady_input=pitch, kernel=kernel)
    cost = step_cost(st.plan)
    floor = Floor(cost)
    n = max(1, round(t_end / dt))
    u = np.tile(np.asarray(pitch, dtype=float), (n, 1))
    st.run(u[:64])  # compile, or load numba's cache
    floor.seconds_per_step(64, 1)  # compile the floor's loop
    best, best_cpu, best_floor = math.inf, math.inf, math.inf
    for _ in range(max(1, repeat)):
        st.reset()
        t0, c0 = time.perf_counter(), time.process_time()
        st.run(u)
        best, best_cpu = min(best, time.perf_counter() - t0), min(best_cpu, time.process_time() - c0)
        best_floor = min(best_floor, floor.seconds_per_step(n, 1))
    cpu_us, floor_us = 1e6 * best_cpu / n, 1e6 * best_floor
    return dict(steps=n, seconds=best, us_per_step=1e6 * best / n, cpu_us_per_step=cpu_us, floor_us_per_step=floor_us,
                floor_ratio=cpu_us / floor_us, floor_macs=cost.macs(), floor_kb=cost.streamed() / 1e3,
                floor_resident_mb=cost.resident() / 1e6)  # fmt: skip


def run_benchmarks(
    cases: list[BenchCase] | None = None,
    *,
    methods: tuple[str, ...] = ("fast", "march", "convolution"),
    quick: bool = False,
    repeat: int = 3,
    log: Callable[[str], None] | None = None,
) -> list[dict]:
    """Time every case with every method; return one record per (case, method).

    Records: ``case``, ``method``, ``n_states``, ``n_costates``, ``window_steps`` (d̄/dt),
    ``dt``, ``steps`` timed, ``seconds``, ``us_per_step`` (wall), ``cpu_us_per_step`` (``fast`` and
    ``stepper``), ``realtime_factor`` (Ω = 40 rad/s, from wall time),
    ``speedup`` (for ``fast``: dict of µs-per-step ratios over the other methods), ``note``,
    ``timing`` (reference solvers: ``"full window"`` when ``steps`` counts only the steps after
    the first delay, ``"whole run"`` when set-up dominates or ``quick`` is set).
    Cases with ``stepper_dt`` also time the real-time stepper's compiled loop
    (:meth:`~coaxflow.stepper.Stepper.run`) with each kernel (method ``"stepper"``, field
    ``kernel``, with ``cpu_us_per_step``; the specialised kernel is left out of ``quick`` runs,
    for its one-off compilation) and, in the same rounds, the step's arithmetic floor
    (:mod:`coaxflow.solvers.floor`): ``floor_us_per_step`` (CPU), ``floor_ratio`` (the step's
    CPU time over the floor's), ``floor_macs``, ``floor_kb`` and ``floor_resident_mb``.
    The ``fast`` timing excludes the one-off precomputation (``plan_seconds``, also reported)
    and the numba compilation (warmed up first); it is the best of ``repeat`` runs.  A reference
    solver that fails (RK4 unstable at that step) gets a record with ``note`` and NaN figures.
    """
    say = log or (lambda s: None)
    if cases is None:
        cases, notes = default_cases(quick=quick)
        for note in notes:
            say(note)
    records: list[dict] = []
    for case in cases:
        system = case.build()
        pitch = np.asarray(case.pitch, dtype=float)
        inputs = Step(tuple(pitch)) if not system.fixed_inputs else WithFixed(Step(tuple(pitch)), tuple(system.fixed_values))
        if case.terminal == "steady":
            delta_T = operating_point(system, system.full_input(pitch), terminal="steady").terminal
        else:
            delta_T = np.zeros(system.n_costates)
        base = dict(
            case=case.name,
            n_states=system.n_states,
            n_costates=system.n_costates,
            delay=system.delay,
            dt=case.dt,
            window_steps=int(round(system.delay / case.dt)),
        )
        per_step: dict[str, float] = {}
        use = tuple(m for m in methods if case.methods is None or m in case.methods)
        runs = [(m, case.dt) for m in use] + [("fast", dt) for dt in case.extra_fast_dts if "fast" in use]
        for method, dt in runs:
            rec = dict(base, method=method, dt=dt, window_steps=int(round(system.delay / dt)), group=case.group)
            try:
                if method == "fast":
                    secs, steps, plan_s, cpu = _time_fast(system, inputs, delta_T, dt, case.t_fast, repeat)
                    rec["plan_seconds"] = plan_s
                    rec["cpu_us_per_step"] = 1e6 * cpu / steps
                else:
                    secs, steps, rec["timing"] = _time_window_steps(
                        method, system, inputs, delta_T, dt, case.t_reference, quick, repeat
                    )
            except FloatingPointError as exc:
                rec.update(steps=0, seconds=math.nan, us_per_step=math.nan, realtime_factor=math.nan, note=str(exc))
                records.append(rec)
                say(f"{case.name:34s} {method:12s} dt={dt:g}: failed ({exc})")
                continue
            us = 1e6 * secs / steps
            if dt == case.dt:
                per_step[method] = us
            rec.update(steps=steps, seconds=secs, us_per_step=us, realtime_factor=(dt / OMEGA) / (us * 1e-6))
            records.append(rec)
            say(f"{case.name:34s} {method:12s} dt={dt:<6g} {us:12.2f} µs/step  RTF {rec['realtime_factor']:10.3g}")
        if case.stepper_dt is not None and "fast" in use:
            for kernel in tuple(k for k in case.stepper_kernels if not (quick and k == "specialised")):
                dt = case.stepper_dt
                rec = dict(base, method="stepper", kernel=kernel, dt=dt, window_steps=int(round(system.delay / dt)), group=case.group)
                rec.update(_time_stepper(system, pitch, dt, case.t_fast, repeat, kernel, case.terminal))
                us = rec["us_per_step"]
                rec["realtime_factor"] = (dt / OMEGA) / (us * 1e-6)
                records.append(rec)
                say(f"{case.name:34s} {'stepper':12s} dt={dt:<6g} {us:12.2f} µs/step  RTF {rec['realtime_factor']:10.3g}  "
                    f"({kernel} kernel, {rec['floor_ratio']:.2f}× its floor)")
            gen = [r for r in records if r["case"] == case.name and r["method"] == "stepper"]
            if len(gen) == 2:  # the specialised kernel against the generic one, in this run
                gen[1]["speedup"] = {"generic kernel (CPU time)": gen[0]["cpu_us_per_step"] / gen[1]["cpu_us_per_step"]}
        if "fast" in per_step:
            for rec in records:
                if rec["case"] == case.name and rec["method"] == "fast" and rec["dt"] == case.dt:
                    rec["speedup"] = {m: per_step[m] / per_step["fast"] for m in per_step if m != "fast"}
    return records


def window_scan_ratio(records: list[dict]) -> float | None:
    """Cost per step at the longest scanned window over that at d̄/dt = 200 (the cost model: 1).

    From the stepper's compiled loop in CPU time where it was timed (else ``fast``'s wall time):
    on a shared machine other jobs stretch wall time by run-to-run factors up to 2 (measured),
    and the ``fast`` solve also counts its BLAS threads and the trajectory's assembly."""
    found = _window_scan(records)
    return None if found is None else found[0]


def _window_scan(records: list[dict]) -> tuple[float, str] | None:
    """:func:`window_scan_ratio` and what it was measured on."""
    def pick(method, key):
        return {r["window_steps"]: r[key] for r in records
                if r.get("group") == "window scan" and r["method"] == method and key in r}  # fmt: skip

    for method, key, source in (("stepper", "cpu_us_per_step", "stepper, CPU time"), ("fast", "us_per_step", "fast, wall time")):
        scan = pick(method, key)
        if 200 in scan and len(scan) >= 2:
            return scan[max(scan)] / scan[200], source
    return None


def _label(record: dict) -> str:
    kernel = record.get("kernel")
    return record["method"] if kernel is None else f"{record['method']}/{kernel[:4]}"


def format_benchmarks(records: list[dict]) -> str:
    """A plain-text table of :func:`run_benchmarks` records (with the machine line)."""
    lines = [
        f"machine: {machine()}",
        f"real-time factor at Ω = {OMEGA:g} rad/s (1 s of flight = {OMEGA:g} Ωt)",
        "",
        f"{'case':34s} {'n':>4s} {'nc':>4s} {'dt':>6s} {'d̄/dt':>6s} {'method':12s} {'µs/step':>12s} "
        f"{'RTF':>10s}  fast speed-up; stepper against its floor",
    ]
    for r in records:
        sp = r.get("note", "")[:40]
        if "speedup" in r:
            sp = ", ".join((f"{v:,.0f}× " if v >= 10 else f"{v:.2f}× ") + k for k, v in r["speedup"].items())
        if "floor_ratio" in r:
            sp = (sp + "; " if sp else "") + f"{r['floor_ratio']:.2f}× floor ({r['floor_us_per_step']:.2f} µs)"
        lines.append(
            f"{r['case']:34s} {r['n_states']:4d} {r['n_costates']:4d} {r['dt']:6g} {r['window_steps']:6d} "
            f"{_label(r):12s} {r['us_per_step']:12.2f} {r['realtime_factor']:10.3g}  {sp}"
        )
    found = _window_scan(records)
    if found is not None:
        ratio, source = found
        longest = max(r["window_steps"] for r in records if r.get("group") == "window scan")
        lines += ["", f"window scan: cost per step ({source}) at d̄/dt = {longest} over d̄/dt = 200: {ratio:.2f}× (1.00 = cost independent of the delay)"]
    if any("floor_ratio" in r for r in records):
        lines += ["", "floor: the step's multiply-adds as dense vectorised loops (coaxflow.solvers.floor), CPU time, timed "
                      "in the same rounds as the stepper; × floor = the stepper's CPU time over it"]
    return "\n".join(lines)


def print_benchmarks(records: list[dict]) -> None:
    """Print :func:`format_benchmarks`."""
    print(format_benchmarks(records))
