"""A stand-in for the Chapter 7 dataset, built from the infinite-blade model (Chapter 4).

The real Chapter 7 table comes from finite-blade runs (Q = 3, M = 3; ``coaxflow dataset chapter7``).
Until it exists, the surrogate layer is developed and tested on a table with the same columns
(``r``, ``spacing``, ``sigma``, ``lock_number``, ``V_L``) made here: one ``coaxflow.run`` per
(d, σ, γ) of an infinite-blade coaxial rotor with flapping, load-shared to C_T on each rotor,
started from rest by a pitch step, and ``V_L`` sampled at ψ = 0 at the run's final time.

With ``t_end`` larger than the largest delay d̄ = d/v the sample lies after the upper rotor's wake
has reached the lower disk, so V_L varies smoothly with d; the flapping transient that is still
decaying makes it depend on γ (at the steady state it would not: ḃ = 0 there).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from coaxflow.surrogate.data import FEATURES, TARGET

__all__ = ["STANDIN_GRID", "QUICK_GRID", "standin_config", "standin_dataset", "finite_blade_standin"]

#: A coarse version of the Chapter 7 grid (d = 0.1-2 by 0.1, σ = 0.05-0.15 by 0.01, γ = 5-8 by 0.5).
STANDIN_GRID = {
    "spacing": tuple(np.round(np.arange(0.1, 2.01, 0.1), 10)),
    "sigma": (0.05, 0.075, 0.1, 0.125, 0.15),
    "lock_number": (5.0, 6.5, 8.0),
}
#: A grid small enough for tests (builds in a few seconds).
QUICK_GRID = {
    "spacing": (0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.0),
    "sigma": (0.05, 0.1, 0.15),
    "lock_number": (5.0, 8.0),
}
RADII = tuple(np.round(np.linspace(0.0, 1.0, 101), 10))


def standin_config(spacing: float, sigma: float, lock_number: float, *, radii=RADII, states: int = 6,
                   freestream: float = 0.1, C_T: float = 0.01, dt: float = 0.05, t_end: float = 30.0) -> dict:
    """The run config (as a dict for :func:`coaxflow.parse_config`) of one stand-in case."""
    return {
        "model": {"kind": "infinite-blade", "states": int(states), "sigma": float(sigma), "lift_slope": 5.73,
                  "freestream": float(freestream), "spacing": float(spacing), "flapping": True,
                  "lock_number": float(lock_number), "p_squared": 1.08},
        "trim": {"mode": "load-sharing", "C_T": float(C_T)},
        "solver": {"method": "fast", "dt": float(dt), "t_end": float(t_end), "terminal": "steady"},
        "output": {"r": [float(r) for r in radii], "psi_deg": [0.0]},
    }


def standin_dataset(grid: dict | None = None, *, cases=None, radii=RADII, progress: bool = False, **run_options):
    """Build the stand-in table: a pandas DataFrame with columns ``r, spacing, sigma, lock_number, V_L``.

    ``grid`` maps ``spacing``, ``sigma``, ``lock_number`` to value lists (their product is run;
    default :data:`STANDIN_GRID`); or give ``cases``, an iterable of (d, σ, γ) triples. The delay
    d̄ = d/v must span at least 4 steps ``dt`` (the fast solver's rule; any fraction of a step is
    allowed), i.e. d ≥ 4·v·dt = 0.02 with the defaults. ``run_options`` go to
    :func:`standin_config` (``states``, ``freestream``, ``C_T``, ``dt``, ``t_end``).
    """
    import pandas as pd

    from coaxflow.config import parse_config
    from coaxflow.simulation import run

    if cases is None:
        g = STANDIN_GRID if grid is None else grid
        cases = list(itertools.product(g["spacing"], g["sigma"], g["lock_number"]))
    cases = [tuple(float(v) for v in c) for c in cases]
    radii = np.asarray(radii, dtype=float)
    it = cases
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(cases, desc="stand-in cases", unit="case")
    blocks = []
    for d, s, g in it:
        cfg = parse_config(standin_config(d, s, g, radii=radii, **run_options))
        ds = run(cfg)
        v = ds["V_L"].isel(t=-1).sel(psi=0.0).values
        if not np.all(np.isfinite(v)):
            raise FloatingPointError(f"non-finite V_L in the stand-in case d={d}, sigma={s}, gamma={g}")
        blocks.append(np.column_stack([radii, np.full_like(radii, d), np.full_like(radii, s), np.full_like(radii, g), v]))
    frame = pd.DataFrame(np.vstack(blocks), columns=[*FEATURES, TARGET])
    frame.attrs["source"] = "stand-in: infinite-blade model (coaxflow.surrogate.standin), not the Chapter 7 finite-blade data"
    frame.attrs["t_sample"] = float(run_options.get("t_end", 30.0))
    return frame


def finite_blade_standin(cases, *, radii=RADII, blades: int = 3, harmonics: int = 3, states: int = 2,
                         C_T: float = 0.01, t_sample: float = 40.0, progress: bool = False):
    """A finite-blade table (Q = 3, M = 3 by default) from the periodic steady state, for checks.

    Each case (d, σ, γ) is load-shared to C_T on the revolution means (``coaxflow.trim``) and
    ``V_L`` is sampled at ψ = 0 at time ``t_sample`` of the periodic steady state.  This uses the
    first cut of the finite-blade model (issue 8) and its ``PeriodicSteadyState.output_at``; it
    costs about a second per case, so it is meant for measuring, not for tests.  The Chapter 7
    dataset proper comes from ``coaxflow dataset chapter7``.
    """
    import pandas as pd

    from coaxflow.config import parse_config
    from coaxflow.models import build_model
    from coaxflow.simulation import trim

    radii = np.asarray(radii, dtype=float)
    it = [tuple(float(v) for v in c) for c in cases]
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(it, desc="finite-blade cases", unit="case")
    period = 2.0 * math.pi / (blades // 2 if blades % 2 == 0 else blades)  # with flapping (issue 8)
    dt = period / math.ceil(period / 0.05 - 1e-9)
    blocks = []
    for d, s, g in it:
        cfg = parse_config({
            "model": {"kind": "finite-blade", "blades": blades, "harmonics": harmonics, "states": states, "sigma": s,
                      "spacing": d, "flapping": True, "lock_number": g, "p_squared": 1.08},
            "trim": {"mode": "load-sharing", "C_T": C_T},
            # not integrated (the periodic steady state is solved directly), but validated: dt divides 2π/Q
            "solver": {"method": "fast", "dt": dt, "t_end": dt * max(1, round(t_sample / dt))},
            "output": {"r": [float(r) for r in radii], "psi_deg": [0.0]},
        })
        tr = trim(cfg)
        system = build_model(cfg).system()
        v = np.asarray(tr.steady.output_at(system, "V_L", [t_sample]))[0]
        blocks.append(np.column_stack([radii, np.full_like(radii, d), np.full_like(radii, s), np.full_like(radii, g), v]))
    frame = pd.DataFrame(np.vstack(blocks), columns=[*FEATURES, TARGET])
    frame.attrs["source"] = (f"stand-in: finite-blade first cut, Q={blades}, M={harmonics}, N={states}, "
                             f"periodic steady state at t={t_sample:g}")
    return frame
