"""On demand (``pytest -m slow``): the issue 27 comparison on real tables of the Chapter 7 grid.

Builds the Chapter 7 grid at M = 6 (1,540 cases), 10 % of it at M = 12 (154 cases, seed 0) and the
35 off-grid cases at M = 12, single-process: about 9 min of runs on an idle core of this machine
(M = 6: 0.16-0.19 s a case, M = 12: 1.2-1.6 s, measured), then trains the multi-fidelity model and
the shape model on the 2, 5 and 10 % fractions.  docs/surrogates.md §9 has the full table, with
the M = 3 low level and (b), the shape model on all 1,540 M = 12 cases (1.17 %).
"""

from __future__ import annotations

import pytest


@pytest.mark.slow
def test_an_m6_population_and_2_percent_of_m12_beat_the_m12_fraction_alone():
    from coaxflow.dataset import Fidelity, at_fidelity, build, chapter7_recipe, sample_cases
    from coaxflow.studies.chapter7 import off_grid_cases
    from coaxflow.surrogate.fidelity_study import study

    recipe = chapter7_recipe()
    low, _ = build(at_fidelity(recipe, Fidelity(harmonics=6)), workers=1, progress=False)
    high_recipe = at_fidelity(recipe, Fidelity(harmonics=12, fraction=0.1, seed=0))
    high, _ = build(high_recipe, workers=1, progress=False)
    test = sample_cases(high_recipe, off_grid_cases())
    res = study(low, high, test, seed=0, fractions=(0.02, 0.05, 0.1), low_cost=0.129,
                options={"states": 2, "low_harmonics": 6}, all_high=False)
    rows = {r["fraction"]: r for r in res["rows"]}
    assert [r["high_cases"] for r in res["rows"]] == [31, 77, 154]
    mf, alone = rows[0.02]["multi_fidelity"]["rel_l2"], rows[0.02]["high_only"]["rel_l2"]
    # measured: 1.63 % against 3.92 % at 2 %; the shape model on 10 % (1.31 %) is within 12 % of (b)
    assert mf < 0.6 * alone, rows[0.02]
    assert mf < 1.5 * rows[0.1]["high_only"]["rel_l2"], res["rows"]
    assert rows[0.02]["data_cost"] < 0.25 * 1540
