"""What moves the lower rotor's response: Sobol indices over (d, Q, v, σ, γ, M) (§8.2, issue 27).

§8.2 asks for "a better understanding of how system parameters (rotor spacing, number of blades,
freestream flow, etc.) impact the dynamics" of the vortex sheets reaching the lower rotor.  This
study measures five features of the lower rotor's periodic response and computes their Sobol
first- and total-order indices with :func:`scipy.stats.sobol_indices` (Saltelli 2010 estimators,
scrambled Sobol' sampling) and bootstrap confidence intervals, every case evaluated on the sweep
engine (:func:`coaxflow.dataset.plan_cases`, local processes or a Dask cluster).

The rotor is §5.3's finite-blade coaxial rotor (the Chapter 7 recipe's base: θ_U = θ_L = 0.1605,
a = 5.73, climb η = 0.1, p² = 1.08, N = 2 states per harmonic, axial flow), observed at r̄ = 0.8,
ψ = 0 (Chapter 5's station) in its periodic steady state (harmonic balance, the Chapter 7
dataset's evaluation), over one revolution from Ωt = 24π:

* ``A_bp``: blade-passage amplitude of V_L, twice the modulus of its Q-per-revolution Fourier
  coefficient;
* ``d_bar``: arrival time of the upper sheets' signature, t̄ = d̄ = d/v (the model's delay; its
  images arrive at 2πk/Q + d̄);
* ``LU_pp``: size of that signature, the peak-to-peak of V_LU (the upper rotor's part of V_L,
  eq. 5.28) over a revolution;
* ``b_pp``: peak-to-peak flapping b_L of a lower blade over a revolution;
* ``V_mean``: revolution mean of V_L.

Inputs and ranges (uniform): d ∈ [0.1, 2] (§5.3, §7.2), Q ∈ {3, 4} (§5.3's rotors), v ∈ [0.05,
0.2] (§5.3 fixes v = 0.1 and notes v "could be realistically adjusted"; a factor 2 each way is
this study's choice), σ ∈ [0.05, 0.15] and γ ∈ [5, 8] (§7.2), and the harmonics through k = M/Q
∈ {1, 2} (M = Q or 2Q: §5.3 always takes M a multiple of Q; M = 3Q and 4Q cost 3-20 times more
per case, measured, so they are left out, and §5.3.3 finds M = 2Q enough for the flapping).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from coaxflow.sweep import CaseReduction

__all__ = ["FACTORS", "FEATURES", "ResponseFeatures", "SobolPlan", "FULL", "QUICK", "sobol_study", "sensitivity_study",
           "ishigami", "ISHIGAMI_INDICES"]


@dataclass(frozen=True)
class Factor:
    """One input: its name, the dotted config key it sets, and its range (``levels`` for a discrete one)."""

    name: str
    key: str
    low: float
    high: float
    levels: tuple[int, ...] = ()

    def dist(self):
        from scipy import stats

        if self.levels:
            return stats.randint(self.levels[0], self.levels[-1] + 1)
        return stats.uniform(self.low, self.high - self.low)


FACTORS = (
    Factor("d", "model.spacing", 0.1, 2.0),
    Factor("Q", "model.blades", 3, 4, levels=(3, 4)),
    Factor("v", "model.freestream", 0.05, 0.2),
    Factor("sigma", "model.sigma", 0.05, 0.15),
    Factor("gamma", "model.lock_number", 5.0, 8.0),
    Factor("M/Q", "model.harmonics", 1, 2, levels=(1, 2)),  # M = k Q
)
FEATURES = ("A_bp", "d_bar", "LU_pp", "b_pp", "V_mean")
FEATURE_DOCS = {
    "A_bp": "blade-passage amplitude of V_L (Q/rev Fourier amplitude) at r = 0.8, psi = 0",
    "d_bar": "arrival time of the upper sheets' signature, t = d/v",
    "LU_pp": "peak-to-peak of V_LU (the upper rotor's part of V_L) over a revolution at r = 0.8, psi = 0",
    "b_pp": "peak-to-peak flapping b_L of a lower blade over a revolution",
    "V_mean": "revolution mean of V_L at r = 0.8, psi = 0",
}
#: Samples per revolution of the periodic state (divisible by Q = 3 and 4, and by 2Q).
_SAMPLES = 240
STATION = 0.8


class ResponseFeatures(CaseReduction):
    """A :class:`~coaxflow.sweep.CaseReduction`: the features of one configuration's periodic state.

    ``case(config)`` builds the model, takes the trim's periodic steady state (harmonic balance)
    and measures :data:`FEATURES` over one revolution from ``t = solver.t_end`` at the first
    ``[output]`` station (r̄ = 0.8, ψ = 0 in this study's base).  A non-finite feature raises
    (numerical trouble is reported, not returned).
    """

    def case(self, config) -> xr.Dataset:
        from coaxflow.models import build_model
        from coaxflow.simulation import trim

        model = build_model(config)
        system = model.system()
        ss = trim(config, model=model, system=system, check_stability=False).steady
        Q = int(config.model.blades)
        t = float(config.solver.t_end) + np.linspace(0.0, 2.0 * math.pi, _SAMPLES, endpoint=False)
        VL = np.asarray(ss.output_at(system, "V_L", t))[:, 0]
        VLU = np.asarray(ss.output_at(system, "V_LU", t))[:, 0]
        bL = np.asarray(ss.output_at(system, "b_L", t))[:, 0]
        coef = np.fft.rfft(VL) / _SAMPLES
        out = {"A_bp": 2.0 * abs(coef[Q]), "d_bar": float(system.delay), "LU_pp": float(np.ptp(VLU)),
               "b_pp": float(np.ptp(bL)), "V_mean": float(np.mean(VL))}
        bad = [k for k, v in out.items() if not math.isfinite(v)]
        if bad:
            raise FloatingPointError(f"features {', '.join(bad)} are not finite")
        return xr.Dataset({k: xr.DataArray(float(v), attrs={"long_name": FEATURE_DOCS[k]}) for k, v in out.items()})

    def __call__(self, ds: xr.Dataset) -> xr.Dataset:
        raise TypeError("ResponseFeatures evaluates configurations (case), not runs")


RESPONSE_FEATURES = ResponseFeatures()


def base_config() -> dict:
    """The study's base configuration: the Chapter 7 recipe's rotor observed at r̄ = 0.8, ψ = 0."""
    from coaxflow.dataset import chapter7_recipe

    base = json.loads(json.dumps(chapter7_recipe().base))
    base["output"] = {"r": [STATION], "psi_deg": [0.0]}
    return base


def cases_of(x: np.ndarray) -> list[dict]:
    """Dotted-key cases of the sample points ``x`` (shape (6, n), rows in :data:`FACTORS` order)."""
    out = []
    for col in np.asarray(x, dtype=float).T:
        case = {}
        for f, v in zip(FACTORS, col):
            if f.levels:
                case[f.key] = int(round(v))
            else:
                case[f.key] = float(v)
        case["model.harmonics"] *= case["model.blades"]
        out.append(case)
    return out


class _Evaluator:
    """``f(x) -> (5, n)`` for :func:`scipy.stats.sobol_indices`: every new point on the sweep engine,
    points seen before from a cache (so the nested sample sizes cost the largest one only)."""

    def __init__(self, workers, scheduler, progress, cache_file: Path | None = None):
        self.workers, self.scheduler, self.progress = workers, scheduler, progress
        self.cache: dict[tuple, np.ndarray] = {}
        self.seconds = 0.0
        self.cache_file = None if cache_file is None else Path(cache_file)
        if self.cache_file is not None and self.cache_file.is_file():  # the features of cases run before
            saved = json.loads(self.cache_file.read_text(encoding="utf-8"))
            if saved.get("features") != list(FEATURES) or saved.get("base") != base_config():
                raise ValueError(f"{self.cache_file}: cases of another study (features or base configuration differ)")
            for rec in saved["cases"]:
                self.cache[tuple((k, v) for k, v in rec["case"])] = np.asarray(rec["values"], dtype=float)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        import time

        from coaxflow.dataset import plan_cases
        from coaxflow.sweep import sweep

        cases = cases_of(x)
        keys = [tuple(sorted(c.items())) for c in cases]
        new = list(dict.fromkeys(k for k in keys if k not in self.cache))
        if new:
            t0 = time.perf_counter()
            plan = plan_cases(base_config(), [dict(k) for k in new], reduce=RESPONSE_FEATURES)
            res = sweep(plan, workers=self.workers, scheduler=self.scheduler, progress=self.progress, reduce=RESPONSE_FEATURES)
            self.seconds += time.perf_counter() - t0
            if int(res.attrs["n_failed"]):
                bad = [plan.label(k) + ": " + str(m) for k, (s, m) in enumerate(zip(res.status.values, res.message.values)) if s != "ok"]
                raise RuntimeError(f"{len(bad)} of {len(new)} sensitivity cases failed: " + "; ".join(bad[:5]))
            values = np.column_stack([res[f].values for f in FEATURES])
            for k, row in zip(new, values):
                self.cache[k] = row
            self._save()
        return np.column_stack([self.cache[k] for k in keys])

    def _save(self) -> None:
        if self.cache_file is None:
            return
        from coaxflow.paths import write_text_atomic

        cases = [{"case": [list(kv) for kv in k], "values": v.tolist()} for k, v in self.cache.items()]
        write_text_atomic(self.cache_file, json.dumps({"features": list(FEATURES), "base": base_config(), "cases": cases}) + "\n")


@dataclass(frozen=True)
class SobolPlan:
    """Base sample sizes n (powers of 2; each costs n·(d + 2) model evaluations, nested), bootstrap
    resamples, confidence level and the seed of the scrambled Sobol' sequence."""

    sizes: tuple[int, ...]
    resamples: int = 999
    confidence: float = 0.95
    seed: int = 0


FULL = SobolPlan(sizes=(16, 32, 64, 128, 256))
QUICK = SobolPlan(sizes=(4, 8), resamples=99)


def _seeded_bootstrap(res, plan: SobolPlan):
    """``res.bootstrap`` drawn from a generator seeded with the plan's seed.

    scipy's ``SobolResult.bootstrap`` takes no generator: its resamples come from numpy's global
    state, so the intervals changed with whatever ran before (a test's width check passed alone and
    failed in the suite).  The global state is seeded for the call and put back afterwards.
    """
    saved = np.random.get_state()
    np.random.seed(plan.seed)
    try:
        return res.bootstrap(confidence_level=plan.confidence, n_resamples=plan.resamples)
    finally:
        np.random.set_state(saved)


def sobol_indices_at(func, n: int, dists, plan: SobolPlan) -> dict:
    """First- and total-order indices and their bootstrap intervals at base sample size ``n``."""
    from scipy.stats import sobol_indices

    import warnings

    res = sobol_indices(func=func, n=n, dists=dists, rng=np.random.default_rng(plan.seed))
    with warnings.catch_warnings():  # an index that is exactly 0 (d_bar of Q, say) has a degenerate bootstrap
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.filterwarnings("ignore", message="The BCa confidence interval cannot be calculated")
        boot = _seeded_bootstrap(res, plan)
    S1, ST = np.atleast_2d(res.first_order), np.atleast_2d(res.total_order)

    def ci(b):
        return np.atleast_2d(b.confidence_interval.low), np.atleast_2d(b.confidence_interval.high)

    (l1, h1), (lT, hT) = ci(boot.first_order), ci(boot.total_order)
    return {"n": n, "evaluations": n * (len(dists) + 2), "S1": S1, "S1_low": l1, "S1_high": h1, "ST": ST, "ST_low": lT, "ST_high": hT}


def sobol_study(plan: SobolPlan = FULL, *, workers=1, scheduler=None, progress=False, cache_file=None) -> dict:
    """Sobol indices of :data:`FEATURES` over :data:`FACTORS` at each size of ``plan``.

    Returns ``{"sizes": [per-size results], "features": ..., "factors": ..., "seconds": ...,
    "cases": distinct cases evaluated}``; the largest size is computed first, and the smaller
    ones reuse its points (the scrambled Sobol' sequence of one seed is nested).  ``cache_file``
    (JSON): the features of every case run, read first if it exists and written after each batch,
    so a larger plan, or a rerun, runs only the cases not yet there.
    """
    dists = [f.dist() for f in FACTORS]
    ev = _Evaluator(workers, scheduler, progress, cache_file)
    results = {n: sobol_indices_at(ev, n, dists, plan) for n in sorted(plan.sizes, reverse=True)}
    values = np.vstack(list(ev.cache.values()))
    return {"sizes": [results[n] for n in sorted(results)], "features": FEATURES, "factors": [f.name for f in FACTORS],
            "seconds": ev.seconds, "cases": len(ev.cache), "feature_range": {f: [float(values[:, i].min()), float(values[:, i].max())]
                                                                           for i, f in enumerate(FEATURES)}}


# ------------------------------------------------------------------------------ a known answer
def ishigami(x: np.ndarray, a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """The Ishigami function sin x₁ + a sin² x₂ + b x₃⁴ sin x₁ on [−π, π]³ (x: shape (3, n))."""
    return np.sin(x[0]) + a * np.sin(x[1]) ** 2 + b * x[2] ** 4 * np.sin(x[0])


def ishigami_indices(a: float = 7.0, b: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Its exact first- and total-order indices (Ishigami and Homma 1990; Sobol' and Levitan 1999)."""
    v1 = 0.5 * (1 + b * math.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * math.pi**8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


ISHIGAMI_INDICES = ishigami_indices()


# ------------------------------------------------------------------------------------- the study
def _table(result: dict) -> list[str]:
    last = result["sizes"][-1]
    lines = [f"| feature | index | " + " | ".join(result["factors"]) + " |", "|---|---|" + "---|" * len(result["factors"])]
    for i, feat in enumerate(result["features"]):
        for kind in ("S1", "ST"):
            cells = [f"{last[kind][i, j]:.3f} [{last[kind + '_low'][i, j]:.3f}, {last[kind + '_high'][i, j]:.3f}]"
                     for j in range(len(result["factors"]))]
            lines.append(f"| {feat} | {kind} | " + " | ".join(cells) + " |")
    return lines


def _figures(result: dict, out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from coaxflow.plots import save

    written = []
    last = result["sizes"][-1]
    factors, feats = result["factors"], result["features"]
    fig, axes = plt.subplots(1, len(feats), figsize=(3.2 * len(feats), 3.4), sharey=True)
    x = np.arange(len(factors))
    for i, (ax, feat) in enumerate(zip(axes, feats)):
        for kind, shift, colour in (("S1", -0.18, "tab:blue"), ("ST", 0.18, "tab:orange")):
            v = last[kind][i]
            err = np.vstack([v - last[kind + "_low"][i], last[kind + "_high"][i] - v]).clip(min=0)
            ax.bar(x + shift, v, 0.36, yerr=err, color=colour, label=kind, capsize=2)
        ax.set_xticks(x, factors, rotation=45)
        ax.set_title(feat)
        ax.axhline(0, color="k", lw=0.5)
    axes[0].set_ylabel(f"Sobol index (n = {last['n']}, {last['evaluations']} runs)")
    axes[0].legend()
    fig.suptitle("Sobol first-order (S1) and total-order (ST) indices, 95 % bootstrap intervals")
    fig.tight_layout()
    written.append(save(fig, out / "sensitivity_indices.png"))

    fig, axes = plt.subplots(1, len(feats), figsize=(3.2 * len(feats), 3.4), sharey=True)
    ns = [r["n"] for r in result["sizes"]]
    for i, (ax, feat) in enumerate(zip(axes, feats)):
        for j, name in enumerate(factors):
            ax.plot(ns, [r["ST"][i, j] for r in result["sizes"]], "o-", label=name)
        ax.set_xscale("log", base=2)
        ax.set_xlabel("base sample size n")
        ax.set_title(feat)
    axes[0].set_ylabel("total-order index ST")
    axes[-1].legend(fontsize=7)
    fig.suptitle("Convergence of the total-order indices with the sample size")
    fig.tight_layout()
    written.append(save(fig, out / "sensitivity_convergence.png"))
    return written


def _jsonable(result: dict) -> dict:
    def conv(v):
        if isinstance(v, np.ndarray):
            return np.round(v, 6).tolist()
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        return v

    return conv(result)


def sensitivity_study(out_dir, *, progress: bool = False, quick: bool = False) -> list[Path]:
    """``coaxflow reproduce sensitivity``: the Sobol study, its table, figures and summary JSON."""
    from coaxflow.paths import owned_directory, write_text_atomic

    out = owned_directory(out_dir, "study folder")
    plan = QUICK if quick else FULL
    result = sobol_study(plan, workers=1, progress=progress, cache_file=out / "sensitivity_cases.json")
    written = _figures(result, out)
    summary = {"plan": {"sizes": list(plan.sizes), "resamples": plan.resamples, "confidence": plan.confidence, "seed": plan.seed},
               "factors": [{"name": f.name, "key": f.key, "range": list(f.levels) or [f.low, f.high]} for f in FACTORS],
               "feature_docs": FEATURE_DOCS, **_jsonable(result)}
    written.append(write_text_atomic(out / "sensitivity_summary.json", json.dumps(summary, indent=1) + "\n"))
    last = result["sizes"][-1]
    table = [f"# Sobol indices (n = {last['n']}, {last['evaluations']} evaluations; {result['cases']} distinct cases in "
             f"sensitivity_cases.json, {result['seconds']:.0f} s of new runs)", "",
             *_table(result), ""]
    written.append(write_text_atomic(out / "sensitivity_table.md", "\n".join(table)))
    return written
