"""Error against the high-fidelity fraction: the multi-fidelity model beside shape models (issue 27).

:func:`compare` trains, for each fraction F of the high-fidelity cases (the first ⌈F·n⌉ of one
seeded permutation, so the sets are nested, as :class:`coaxflow.dataset.Fidelity` draws them):

* ``multi-fidelity``: every low-fidelity case plus those high cases;
* ``(a) high only``: the shape model (the multi-fidelity model's ``delta_model``) on those high
  cases alone;

and once ``(b) all high``: the shape model on every high case given.  Each is measured on the
held-out cases ``test`` (relative L2 over all their rows, and per case; ``…_far``: the same over the
cases with d ≥ :data:`NEAR` only).  Training uses every row
of the training cases.  ``data cost`` counts runs in units of one high-fidelity run, with the
measured cost ratio of a low to a high run (``low_cost``).
"""

from __future__ import annotations

import math
import time

import numpy as np

from coaxflow.surrogate.data import FEATURES, TARGET
from coaxflow.surrogate.metrics import rel_l2
from coaxflow.surrogate.registry import create

__all__ = ["compare", "study", "draw_order", "FRACTIONS", "case_errors"]

FRACTIONS = (0.02, 0.05, 0.1, 0.2, 0.5)


def _case_keys(frame):
    return [c for c in FEATURES if c != "r"]


def case_errors(pred, test) -> np.ndarray:
    """Relative L2 over r̄ of each held-out case."""
    keys = _case_keys(test)
    out = []
    e = np.asarray(pred) - test[TARGET].to_numpy()
    for _, idx in test.groupby(keys).indices.items():
        out.append(np.linalg.norm(e[idx]) / np.linalg.norm(test[TARGET].to_numpy()[idx]))
    return np.asarray(out)


#: The spacing from which the near-rotor cases are counted apart (chapter7.md §4: the grid has only
#: d = 0.1 and 0.2 around the fastest change of the delay phase and window decays).
NEAR = 0.2


def _score(model, test) -> dict:
    pred = model.predict(test)
    per = case_errors(pred, test)
    far = test["spacing"].to_numpy() >= NEAR
    out = {"rel_l2": rel_l2(pred, test[TARGET].to_numpy()), "largest": float(per.max()), "median": float(np.median(per))}
    if far.any():
        per_far = case_errors(pred[far], test[far])
        out.update(rel_l2_far=rel_l2(pred[far], test[TARGET].to_numpy()[far]), largest_far=float(per_far.max()),
                   cases_far=int(per_far.size))
    return out


def compare(low, high, test, *, order, n_grid: int, fractions=FRACTIONS, low_cost: float = 1.0, options=None,
            all_high: bool = True) -> dict:
    """The table of :mod:`this module <coaxflow.surrogate.fidelity_study>`.

    ``order``: the high cases (tuples of the case columns spacing, sigma, lock_number) in their
    seeded draw order; a fraction F takes the first ⌈F·n_grid⌉ of them (``n_grid``: the cases of the
    full high-fidelity grid, which ``order`` may cover only in part).  ``options``: hyperparameters
    of the multi-fidelity model (its ``delta_model`` with the same shared ones is (a) and (b)).
    """
    options = dict(options or {})
    mf_template = create("multi-fidelity", **options)
    h = mf_template.hyperparameters
    shape_options = {"harmonics": h["harmonics"], "blades": h["blades"], "states": h["states"], "freestream": h["freestream"],
                     "decay_states": h["decay_states"], "decays": h["decays"], "phase_harmonics": mf_template.phase_harmonics}
    keys = _case_keys(high)
    index = high.set_index(keys).index
    rows = []
    for F in fractions:
        k = math.ceil(F * n_grid - 1e-9)
        if k > len(order):
            rows.append({"fraction": F, "high_cases": k, "available": False})
            continue
        chosen = index.isin(order[:k])
        sub = high[chosen]
        t0 = time.perf_counter()
        mf = create("multi-fidelity", **options).fit(sub, low=low)
        t_mf = time.perf_counter() - t0
        alone = create(h["delta_model"], **shape_options).fit(sub)
        low_cases = len(low.groupby(keys))
        rows.append({"fraction": F, "high_cases": k, "available": True, "multi_fidelity": _score(mf, test),
                     "high_only": _score(alone, test), "rho": mf.info["rho_coefficients"], "fit_seconds_mf": t_mf,
                     "data_cost": k + low_cost * low_cases})
    n_all = len(high.groupby(keys))
    best = {"high_cases": n_all, "data_cost": n_all}
    if all_high:
        best.update(_score(create(h["delta_model"], **shape_options).fit(high), test))
    return {"rows": rows, "all_high": best,
            "low_cases": len(low.groupby(keys)), "test_cases": len(test.groupby(keys)), "options": options,
            "low_cost": low_cost}


def draw_order(axes: dict, seed: int = 0) -> list[tuple]:
    """The cases of a recipe's grid (tuples of the axis values, C order) in the order
    :class:`coaxflow.dataset.Fidelity` draws them with ``seed``: a fraction F is the first ⌈F·n⌉."""
    import itertools

    grid = list(itertools.product(*axes.values()))
    return [grid[i] for i in np.random.default_rng(seed).permutation(len(grid))]


def study(low, high, test, *, seed: int = 0, fractions=FRACTIONS, low_cost: float = 1.0, options=None, all_high: bool = True) -> dict:
    """:func:`compare` on tables made by ``coaxflow dataset chapter7`` (``high`` at ``--fraction F
    --seed seed`` with F at least the largest fraction, or the whole grid) and off-grid ``test`` rows
    (e.g. :func:`coaxflow.dataset.sample_cases` of :func:`coaxflow.studies.chapter7.off_grid_cases`)."""
    from coaxflow.dataset import chapter7_recipe

    axes = chapter7_recipe().axes
    have = set(map(tuple, high[[k.split(".")[-1] for k in axes]].drop_duplicates().to_numpy().tolist()))
    drawn = draw_order(axes, seed)
    order = [c for c in drawn if c in have]
    if set(drawn[: len(order)]) != have:
        from coaxflow.surrogate.data import SurrogateError

        raise SurrogateError(f"high: its {len(have)} cases are not the first of the grid's draw with seed {seed} "
                             "(build it with coaxflow dataset chapter7 --fraction F --seed SEED)")
    n_grid = int(np.prod([len(v) for v in axes.values()]))
    return compare(low, high, test, order=order, n_grid=n_grid, fractions=fractions, low_cost=low_cost, options=options,
                   all_high=all_high)
