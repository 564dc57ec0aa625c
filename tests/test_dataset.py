"""The Chapter 7 dataset's grid: every corner of the (d, σ, γ) box is stable (Floquet multipliers).

``PeriodicSample.case`` skips the per-case stability check; this is the check it relies on.
"""

import itertools
import warnings

import pytest

from coaxflow.analysis import stability
from coaxflow.config import Config
from coaxflow.dataset import chapter7_recipe


def _corner_configs():
    recipe = chapter7_recipe()
    ends = {k: (min(v), max(v)) for k, v in recipe.axes.items()}
    for values in itertools.product(*ends.values()):
        data = {sec: dict(tab) for sec, tab in recipe.base.items()}
        for key, val in zip(ends, values):
            sec, name = key.split(".")
            data[sec][name] = val
        yield dict(zip(ends, values)), Config.model_validate(data)


# measured dominant moduli: 0.66-0.84 at d = 0.1 (2-3 s each), 0.72-0.80 at d = 2 (14-21 s each: slow)
@pytest.mark.parametrize("corner", [0, 1, 2, 3] + [pytest.param(k, marks=pytest.mark.slow) for k in (4, 5, 6, 7)])
def test_chapter7_grid_corners_are_stable(corner):
    where, cfg = list(_corner_configs())[corner]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # conditioning notes of the long-delay corners
        st = stability(cfg)
    assert st.stable, (where, st.message())
    assert st.rightmost.modulus < 0.999, (where, st.rightmost.modulus)


def test_sample_cases_are_rows_of_the_dataset_where_they_are_on_its_grid():
    import numpy as np

    from coaxflow.dataset import build, sample_cases

    recipe = chapter7_recipe(quick=True)
    rows, _ = build(recipe, workers=1, progress=False)
    case = {"model.spacing": 0.2, "model.sigma": 0.1, "model.lock_number": 6.0}
    got = sample_cases(recipe, [case])
    want = rows[(rows.spacing == 0.2) & (rows.lock_number == 6.0)].reset_index(drop=True)
    assert list(got.columns) == list(want.columns) and len(got) == len(want) == 101
    np.testing.assert_array_equal(got.to_numpy(), want.to_numpy())
    with pytest.raises(ValueError, match="not axes of the chapter7-quick recipe"):
        sample_cases(recipe, [{"model.states": 3}])


def test_the_refined_recipe_is_the_chapter7_grid_plus_one_spacing():
    """`coaxflow dataset chapter7-refined`: §7.2's runs, the same (d, σ, γ) box (so the corners above
    hold for it too), d = 0.15 added: 21 × 11 × 7 = 1,617 cases."""
    import math

    from coaxflow.dataset import RECIPES, chapter7_refined_recipe

    base, refined = chapter7_recipe(), chapter7_refined_recipe()
    assert RECIPES["chapter7-refined"] is chapter7_refined_recipe and refined.name == "chapter7-refined"
    assert refined.base == base.base and refined.reduce is base.reduce
    assert refined.axes["model.spacing"] == sorted([*base.axes["model.spacing"], 0.15])
    assert {k: v for k, v in refined.axes.items() if k != "model.spacing"} == {
        k: v for k, v in base.axes.items() if k != "model.spacing"}
    assert math.prod(len(v) for v in refined.axes.values()) == 1617
    assert chapter7_refined_recipe(quick=True).axes["model.spacing"] == [0.1, 0.15, 0.2]
