"""The Sobol sensitivity study (issue 27): the machinery on a function with known indices, the
features of one case, the mapping of samples to cases, and (slow) the whole quick study."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

from coaxflow.studies.sensitivity import (FACTORS, FEATURES, ISHIGAMI_INDICES, RESPONSE_FEATURES, SobolPlan, base_config,
                                          cases_of, ishigami, sobol_indices_at)


def test_ishigami_indices_are_recovered_within_their_intervals():
    S1, ST = ISHIGAMI_INDICES
    np.testing.assert_allclose(S1, [0.3139, 0.4424, 0.0], atol=1e-4)  # the literature's values (a = 7, b = 0.1)
    np.testing.assert_allclose(ST, [0.5576, 0.4424, 0.2437], atol=1e-4)
    dists = [stats.uniform(-np.pi, 2 * np.pi)] * 3
    res = sobol_indices_at(ishigami, 1024, dists, SobolPlan(sizes=(1024,), resamples=99))
    for kind, exact in (("S1", S1), ("ST", ST)):
        got, low, high = res[kind][0], res[kind + "_low"][0], res[kind + "_high"][0]
        assert np.all(low <= exact) and np.all(exact <= high), (kind, low, exact, high)
        np.testing.assert_allclose(got, exact, atol=0.03)
        assert np.all(high - low < 0.2)
    small = sobol_indices_at(ishigami, 128, dists, SobolPlan(sizes=(128,), resamples=99))
    assert np.all(small["ST_high"] - small["ST_low"] > res["ST_high"][0] - res["ST_low"][0])  # intervals shrink with n


def test_the_intervals_depend_on_the_plan_seed_only_not_on_what_ran_before():
    dists = [stats.uniform(-np.pi, 2 * np.pi)] * 3
    plan = SobolPlan(sizes=(64,), resamples=49)
    np.random.seed(1)
    a = sobol_indices_at(ishigami, 64, dists, plan)
    np.random.seed(2)
    state = np.random.get_state()
    b = sobol_indices_at(ishigami, 64, dists, plan)
    assert np.random.get_state()[1].tolist() == state[1].tolist()  # the caller's global state is left alone
    for key in ("S1_low", "S1_high", "ST_low", "ST_high"):
        np.testing.assert_array_equal(a[key], b[key])
    other = sobol_indices_at(ishigami, 64, dists, SobolPlan(sizes=(64,), resamples=49, seed=plan.seed + 1))
    assert not np.array_equal(other["ST_low"], a["ST_low"])


def test_samples_become_cases_with_M_a_multiple_of_Q():
    x = np.array([[0.5, 1.9], [3.0, 4.0], [0.1, 0.05], [0.1, 0.15], [5.0, 8.0], [1.0, 2.0]])
    assert [f.name for f in FACTORS] == ["d", "Q", "v", "sigma", "gamma", "M/Q"]
    assert cases_of(x) == [
        {"model.spacing": 0.5, "model.blades": 3, "model.freestream": 0.1, "model.sigma": 0.1, "model.lock_number": 5.0, "model.harmonics": 3},
        {"model.spacing": 1.9, "model.blades": 4, "model.freestream": 0.05, "model.sigma": 0.15, "model.lock_number": 8.0, "model.harmonics": 8},
    ]


def test_the_features_of_one_case():
    from coaxflow.config import parse_config
    from coaxflow.sweep import with_overrides

    config = parse_config(with_overrides(base_config(), {"model.spacing": 0.7, "model.freestream": 0.14, "model.blades": 4,
                                                         "model.harmonics": 4}))
    ds = RESPONSE_FEATURES.case(config)
    assert set(ds.data_vars) == set(FEATURES)
    assert float(ds.d_bar) == pytest.approx(0.7 / 0.14, rel=1e-12)  # t = d/v, the arrival of the upper sheets
    for name in ("A_bp", "LU_pp", "b_pp", "V_mean"):
        assert 0.0 < float(ds[name]) < 0.1, name
    with pytest.raises(TypeError):
        RESPONSE_FEATURES(ds)


@pytest.mark.slow
def test_the_quick_study_writes_its_files_and_reuses_its_cases(tmp_path):
    import time

    from coaxflow.studies.sensitivity import sensitivity_study

    files = sensitivity_study(tmp_path, quick=True)
    assert {p.name for p in files} >= {"sensitivity_indices.png", "sensitivity_convergence.png", "sensitivity_summary.json",
                                        "sensitivity_table.md", "sensitivity_cases.json"} - {"sensitivity_cases.json"}
    summary = json.loads((tmp_path / "sensitivity_summary.json").read_text())
    assert [s["n"] for s in summary["sizes"]] == [4, 8]
    st = np.array(summary["sizes"][-1]["ST"])
    assert st[FEATURES.index("d_bar"), [1, 3, 4, 5]].tolist() == [0.0] * 4  # t = d/v moves with d and v only
    t0 = time.perf_counter()
    sensitivity_study(tmp_path, quick=True)  # every case is in sensitivity_cases.json now
    assert time.perf_counter() - t0 < 10
