"""On demand (``pytest -m slow``): the issue 27 comparison on the real M = 3 and M = 12 tables.

Builds the Chapter 7 grid at M = 3 (1,540 cases), 10 % of it at M = 12 (154 cases, seed 0) and the
35 off-grid cases at M = 12, single-process: about 4 min of runs on an idle core of this machine
(M = 3: 0.04 s a case, M = 12: 1.2-1.3 s, measured), then trains the multi-fidelity model and the
shape model on the 2, 5 and 10 % fractions.  docs/surrogates.md §9 has the full table.
"""

from __future__ import annotations

import pytest


@pytest.mark.slow
def test_multi_fidelity_against_the_high_table_alone_on_chapter7():
    from coaxflow.dataset import Fidelity, at_fidelity, build, chapter7_recipe, sample_cases
    from coaxflow.studies.chapter7 import off_grid_cases
    from coaxflow.surrogate.fidelity_study import study

    recipe = chapter7_recipe()
    low, _ = build(recipe, workers=1, progress=False)
    high_recipe = at_fidelity(recipe, Fidelity(harmonics=12, fraction=0.1, seed=0))
    high, _ = build(high_recipe, workers=1, progress=False)
    test = sample_cases(high_recipe, off_grid_cases())
    res = study(low, high, test, seed=0, fractions=(0.02, 0.05, 0.1), low_cost=0.031, options={"states": 2}, all_high=False)
    rows = {r["fraction"]: r for r in res["rows"]}
    assert [r["high_cases"] for r in res["rows"]] == [31, 77, 154]
    for F in (0.05, 0.1):  # measured: 1.29 / 1.69 % and 1.29 / 1.39 % (multi-fidelity / high only)
        assert rows[F]["multi_fidelity"]["rel_l2"] < rows[F]["high_only"]["rel_l2"], rows[F]
