"""The multi-fidelity surrogate (issue 27): an analytic low/high pair whose answer is known.

Low and high levels are built from the shape model's own radial functions (harmonic m = 0, two
states), so both are exactly representable: the low level varies in a complicated way over the
case parameters, the high one is ``RHO * low + delta`` with a simple δ.  Trained on a dense low
grid and 10 high cases, the multi-fidelity model must recover the high level far better than a
shape model trained on those 10 cases alone, and flipping the sign of ρ or δ must break it.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pandas as pd
import pytest

from coaxflow import surrogate as sg
from coaxflow.surrogate._shapes import RadialShapes

RHO = 1.3
R = np.round(np.linspace(0.0, 1.0, 21), 4)
OPTIONS = {"low_model": "shape-rbf", "delta_model": "shape-rbf", "low_harmonics": 0, "harmonics": 0, "states": 2,
           "rho": "constant"}  # the pair's rho is a constant


def _profiles(cases, level: str) -> pd.DataFrame:
    shapes = RadialShapes(0, 3, 2)  # on:P1^0, on:P3^0, off:PQ1^0, off:PQ3^0
    frames = []
    for d, s, g in cases:
        D = shapes.design(R, d)
        low = (np.sin(2.5 * d) * (1 + 8 * s) * D[:, 0] + 0.3 * np.cos(1.7 * d + g / 4) * D[:, 2]
               + 0.1 * np.sin(d + g / 8) * D[:, 2] ** 2)
        v = low if level == "low" else RHO * low + 0.3 * (1 + 5 * s) * D[:, 1] + 0.05 * d * D[:, 3]
        frames.append(pd.DataFrame({"r": R, "spacing": d, "sigma": s, "lock_number": g, "V_L": 1e-2 * v}))
    return pd.concat(frames, ignore_index=True)


@pytest.fixture(scope="module")
def problem():
    grid = list(itertools.product(np.round(np.linspace(0.2, 1.6, 15), 3), (0.05, 0.08, 0.11, 0.15), (5.0, 6.5, 8.0)))
    rng = np.random.default_rng(3)
    high_cases = [grid[i] for i in rng.choice(len(grid), 10, replace=False)]
    test_cases = [(round(float(rng.uniform(0.25, 1.55)), 3), round(float(rng.uniform(0.05, 0.15)), 4),
                   round(float(rng.uniform(5, 8)), 3)) for _ in range(8)]
    return _profiles(grid, "low"), _profiles(high_cases, "high"), _profiles(test_cases, "high")


@pytest.fixture(scope="module")
def trained(problem):
    low, high, _ = problem
    return sg.create("multi-fidelity", **OPTIONS).fit(high, low=low)


def _err(pred, test):
    return sg.rel_l2(pred, test["V_L"].to_numpy())


def test_beats_the_high_table_alone(problem, trained):
    low, high, test = problem
    alone = sg.create("shape-rbf", harmonics=0, states=2).fit(high)
    e_mf, e_alone = _err(trained.predict(test), test), _err(alone.predict(test), test)
    assert e_mf < 0.03, e_mf  # measured 0.0135
    assert e_mf < e_alone / 5, (e_mf, e_alone)  # measured 0.0997 alone
    # rho is the least-squares scale, not RHO itself: delta's shapes overlap low's, and the estimate
    # takes the overlap (measured 1.45)
    assert 1.0 < trained.info["rho_coefficients"][0] < 2.0


def test_rho_and_delta_both_matter(problem, trained, monkeypatch):
    _, _, test = problem
    base = _err(trained.predict(test), test)
    parts = trained.levels(test)
    np.testing.assert_allclose(parts["rho"] * parts["low"] + parts["delta"], trained.predict(test), rtol=1e-12, atol=1e-15)
    monkeypatch.setattr(trained, "_beta", -trained._beta)
    assert _err(trained.predict(test), test) > 10 * base  # rho's sign flipped
    monkeypatch.undo()
    delta = trained._delta
    monkeypatch.setattr(delta, "_predict", lambda X, f=delta._predict: -f(X))
    assert _err(trained.predict(test), test) > 10 * base  # delta's sign flipped
    monkeypatch.undo()
    assert _err(trained.predict(test), test) == base


def test_needs_the_low_table(problem):
    _, high, _ = problem
    with pytest.raises(sg.SurrogateError, match="low-fidelity"):
        sg.create("multi-fidelity", **OPTIONS).fit(high)
    with pytest.raises(sg.SurrogateError, match="--high"):
        sg.train(high, "shape-rbf", "random:0.2", low=high, harmonics=0, states=2)


def test_train_save_load(problem, tmp_path):
    low, high, test = problem
    est, scores = sg.train(high, "multi-fidelity", "random:0.2", low=low, **OPTIONS)
    assert scores["n_train"] == len(high) - int(np.ceil(0.2 * len(high)))  # the split is of the high table
    path = sg.save(est, tmp_path / "mf.npz")
    back = sg.load(path)
    np.testing.assert_allclose(back.predict(test), est.predict(test), rtol=1e-9, atol=1e-15)  # the RBF is re-solved on load
    assert back.info["n_train_low"] == len(low)
    assert sg.save(back, tmp_path / "again.npz").read_bytes() == path.read_bytes()


def _rewrite(src, dst, *, drop=None, arrays=None, meta=None):
    with np.load(src, allow_pickle=False) as npz:
        content = {k: npz[k] for k in npz.files}
    m = json.loads(str(content.pop("__metadata__")))
    if drop:
        content.pop(drop)
    content.update(arrays or {})
    m.update(meta or {})
    np.savez(dst, __metadata__=np.array(json.dumps(m)), **content)
    return dst


@pytest.mark.parametrize("change", [
    {"drop": "rho_beta"},
    {"drop": "low_params"},
    {"drop": "delta_reference_profiles"},
    {"arrays": {"rho_beta": np.ones(3)}},
    {"arrays": {"rho_span": np.zeros(3)}},
    {"meta": {"low": "not a table"}},
    {"meta": {"delta": {}}},
], ids=lambda c: next(iter(c)) + ":" + str(next(iter(next(iter(c.values())))) if isinstance(next(iter(c.values())), dict) else next(iter(c.values()))))
def test_damaged_files_are_refused(trained, tmp_path, change):
    good = sg.save(trained, tmp_path / "good.npz")
    bad = _rewrite(good, tmp_path / "bad.npz", **change)
    with pytest.raises(sg.SurrogateError, match="bad.npz"):
        sg.load(bad)


def test_registered_and_in_the_cli(problem, tmp_path):
    from typer.testing import CliRunner

    from coaxflow.cli import app

    assert "multi-fidelity" in sg.MODELS
    low, high, _ = problem
    low.to_parquet(tmp_path / "low.parquet")
    high.to_parquet(tmp_path / "high.parquet")
    runner = CliRunner()
    params = [x for k, v in OPTIONS.items() for x in ("--param", f"{k}={v}")]
    res = runner.invoke(app, ["surrogate", "train", str(tmp_path / "low.parquet"), "--high", str(tmp_path / "high.parquet"),
                              "--model", "multi-fidelity", "--out", str(tmp_path / "mf.npz"), *params])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output.strip().splitlines()[-1])["model"] == "multi-fidelity"
    res = runner.invoke(app, ["surrogate", "evaluate", str(tmp_path / "mf.npz"), str(tmp_path / "high.parquet")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["surrogate", "train", str(tmp_path / "low.parquet"), "--model", "multi-fidelity",
                              "--out", str(tmp_path / "x.npz"), *params])
    assert res.exit_code == 2 and "--high" in res.output
    res = runner.invoke(app, ["surrogate", "train", str(tmp_path / "low.parquet"), "--high", str(tmp_path / "high.parquet"),
                              "--model", "shape-rbf", "--out", str(tmp_path / "x.npz")])
    assert res.exit_code == 2 and "--high" in res.output


def test_the_fraction_table_on_the_analytic_pair(problem):
    from coaxflow.surrogate.fidelity_study import compare

    low, _, test = problem
    cases = list(low.groupby(["spacing", "sigma", "lock_number"]).indices)
    high = _profiles(cases, "high")
    order = [cases[i] for i in np.random.default_rng(0).permutation(len(cases))]
    res = compare(low, high, test, order=order, n_grid=len(cases), fractions=(0.05, 0.1, 2.0), options=OPTIONS, low_cost=0.1)
    rows = res["rows"]
    assert [r["high_cases"] for r in rows] == [9, 18, 360] and not rows[2]["available"]
    for r in rows[:2]:
        assert r["multi_fidelity"]["rel_l2"] < r["high_only"]["rel_l2"] / 3, r
        assert r["data_cost"] == pytest.approx(r["high_cases"] + 0.1 * len(cases))
    assert res["all_high"]["high_cases"] == len(cases) and res["all_high"]["rel_l2"] < rows[0]["high_only"]["rel_l2"]


@pytest.mark.parametrize("low_harmonics, harmonics, low_k, delta_k", [(3, 12, 1, 4), (6, 12, 2, 4), (0, 6, 1, 2)])
def test_each_level_gets_the_delay_phases_and_decays_of_its_own_table(low_harmonics, harmonics, low_k, delta_k):
    """A level's shape model follows the blade-passage harmonics kQ ≤ M of its table (K = M/Q,
    1 at least), and both levels take the window decays the multi-fidelity model is given."""
    mf = sg.create("multi-fidelity", low_harmonics=low_harmonics, harmonics=harmonics, decays="excited")
    low, delta = mf._level("low"), mf._level("delta")
    assert (low.hyperparameters["harmonics"], delta.hyperparameters["harmonics"]) == (low_harmonics, harmonics)
    assert (low.hyperparameters["phase_harmonics"], delta.hyperparameters["phase_harmonics"]) == (low_k, delta_k)
    assert low.hyperparameters["decays"] == delta.hyperparameters["decays"] == "excited"
    assert sg.create("multi-fidelity")._level("low").hyperparameters["decays"] == "resolved"  # the default
