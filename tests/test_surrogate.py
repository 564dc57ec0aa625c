"""Surrogates of V_L (Chapter 7): splits, metrics, determinism, persistence, the structured models, CLI."""

import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from coaxflow import surrogate as sg
from coaxflow.surrogate._shapes import RadialShapes
from coaxflow.surrogate.standin import QUICK_GRID, standin_dataset

pytest.importorskip("xgboost")
pytest.importorskip("sklearn")

R = np.linspace(0.0, 1.0, 101)  # with the float noise of a real table: R[7] = 0.07000000000000001
XGB_FAST = {"max_depth": 4, "learning_rate": 0.2, "trees": 40}


@pytest.fixture(scope="module")
def standin():
    """The infinite-blade stand-in on QUICK_GRID: 42 cases × 101 radii (a few seconds)."""
    return standin_dataset(QUICK_GRID, radii=R)


def _synthetic(harmonics=3, blades=3, states=2, spacings=(0.1, 0.3, 0.6, 1.0, 1.5, 2.0), sigmas=(0.05, 0.1, 0.15),
               gammas=(5.0, 6.5, 8.0), radii=R, decays=()):
    """V_L = Σ c_k(d, σ, γ) φ_k(r̄; d): exactly in the span of the shape functions, smooth coefficients
    (plus, for each rate μ_j in ``decays``, a term e^{−μ_j d} in every coefficient)."""
    shapes = RadialShapes(harmonics, blades, states)
    k = np.arange(shapes.size)
    mu = np.asarray(decays, dtype=float)
    rows = []
    for d in spacings:
        D = shapes.design(radii, d)
        for s in sigmas:
            for g in gammas:
                c = (0.1 + s * np.cos(k) + 0.01 * g * np.sin(2 * k) + 0.05 * np.sqrt(d) * (-1.0) ** k
                     + np.exp(-mu * d) @ np.cos(np.outer(np.arange(mu.size), k + 1))) / (1 + k)
                rows.append(np.column_stack([radii, np.full_like(radii, d), np.full_like(radii, s),
                                             np.full_like(radii, g), D @ c]))
    return pd.DataFrame(np.vstack(rows), columns=[*sg.FEATURES, sg.TARGET])


def _frame(r, **cols):
    n = len(r)
    return pd.DataFrame({"r": r, **{k: np.full(n, v) for k, v in cols.items()}})


# ------------------------------------------------------------------------------------------ splits
def test_random_split_holds_out_exactly_the_fraction_and_depends_only_on_the_seed():
    f = _frame(R, spacing=1.0, sigma=0.1, lock_number=5.0)
    for frac in (0.1, 0.2, 0.5, 0.9):
        train, test = sg.parse_split(f"random:{frac}").masks(f, seed=3)
        assert test.sum() == math.ceil(frac * len(f)) and np.all(train == ~test)
    a = sg.parse_split("random:0.3").masks(f, seed=1)[1]
    assert np.array_equal(a, sg.parse_split("random:0.3").masks(f, seed=1)[1])
    assert not np.array_equal(a, sg.parse_split("random:0.3").masks(f, seed=2)[1])


@pytest.mark.parametrize("step, expected", [(0.05, 21), (0.02, 51), (0.1, 11), (0.25, 5)])
def test_intermediate_split_trains_on_the_multiples_of_the_step(step, expected):
    f = pd.concat([_frame(R, spacing=d, sigma=0.1, lock_number=5.0) for d in (0.1, 0.2)], ignore_index=True)
    train, test = sg.parse_split(f"intermediate:{step}").masks(f)
    got = np.unique(np.round(f.r[train], 9))
    want = np.round(np.arange(expected) * step, 9)
    assert np.array_equal(got, want)
    assert train.sum() == 2 * expected and test.sum() == len(f) - 2 * expected
    if step == 0.05:  # float-noisy radii of a linspace: R[35] = 0.35000000000000003, and 0.35/0.05 = 6.999999999999999
        assert R[35] != 0.35 and train[35] and train[101 + 35] and not train[7]


@pytest.mark.parametrize("text", ["random:0", "random:1", "random:1.5", "random:-0.1", "intermediate:0",
                                  "intermediate:1", "random:abc", "random", "foo:0.2", "intermediate:nan"])
def test_bad_splits_are_refused(text):
    with pytest.raises(sg.SurrogateError, match="split"):
        sg.parse_split(text)


def test_a_split_without_test_rows_is_refused():
    f = _frame(np.arange(0, 1.01, 0.5), spacing=1.0, sigma=0.1, lock_number=5.0)
    with pytest.raises(sg.SurrogateError, match="no test"):
        sg.parse_split("intermediate:0.5").masks(f)


# ----------------------------------------------------------------------------------------- metrics
def test_metrics_against_hand_computations():
    pred, true = [1.0, 2.0, 3.0], [1.0, 0.0, 7.0]  # residuals 0, 2, −4
    m = sg.metrics(pred, true, n_train=9)
    assert m["l2_norm"] == pytest.approx(math.sqrt(20.0))
    assert m["rmse"] == pytest.approx(math.sqrt(20.0 / 3.0))
    assert m["max_abs"] == pytest.approx(4.0)
    assert m["rel_l2"] == pytest.approx(math.sqrt(20.0) / math.sqrt(50.0))
    assert (m["n_test"], m["n_train"]) == (3, 9)
    assert sg.l2_norm([0.5], [0.5]) == 0.0


# ------------------------------------------------------------------------------ determinism, files
@pytest.mark.parametrize("name, hp", [("xgboost", XGB_FAST), ("shape-rbf", {"harmonics": 0}), ("shape-gp", {"harmonics": 0})])
def test_training_is_deterministic_and_the_file_round_trips(standin, tmp_path, name, hp):
    m1, s1 = sg.train(standin, name, "random:0.2", seed=4, **hp)
    m2, s2 = sg.train(standin, name, "random:0.2", seed=4, **hp)
    assert s1 == s2
    p1, p2 = sg.save(m1, tmp_path / "a.npz"), sg.save(m2, tmp_path / "b.npz")
    assert p1.read_bytes() == p2.read_bytes()
    back = sg.load(p1)
    assert np.allclose(back.predict(standin), m1.predict(standin), rtol=0, atol=1e-12)
    meta = back.metadata()
    assert meta["features"] == list(sg.FEATURES) and meta["split"] == "random:0.2" and meta["seed"] == 4
    assert meta["hyperparameters"] == m1.hyperparameters
    assert back.info["coaxflow_version"] and back.info["metrics"]["n_test"] == s1["n_test"]
    assert sg.evaluate(back, standin, held_out=True)["l2_norm"] == pytest.approx(s1["l2_norm"], rel=1e-9, abs=1e-15)


def test_the_trained_state_is_public_and_an_untrained_model_has_none(tmp_path):
    """What save/load use: state_arrays() and restore(arrays, meta) of the model interface."""
    data = _synthetic(spacings=(0.2, 0.6, 1.0))
    for name, hp in [("shape-rbf", {}), ("xgboost", XGB_FAST)]:
        fresh = sg.create(name, **hp)
        with pytest.raises(sg.SurrogateError, match=f"model '{name}' is not trained; there is nothing to save"):
            fresh.state_arrays()
        with pytest.raises(sg.SurrogateError, match="is not trained"):
            sg.save(fresh, tmp_path / f"{name}.npz")
        assert not (tmp_path / f"{name}.npz").exists()
        m = sg.create(name, **hp).fit(data)
        arrays = m.state_arrays()
        assert arrays and all(isinstance(a, np.ndarray) and a.dtype != object for a in arrays.values())
        back = sg.create(name, **hp)
        assert back.restore(arrays, m.metadata()) is back
        assert np.array_equal(back.predict(data), m.predict(data))


def test_another_seed_gives_another_random_split(standin):
    a = sg.train(standin, "xgboost", "random:0.2", seed=0, **XGB_FAST)[1]
    b = sg.train(standin, "xgboost", "random:0.2", seed=1, **XGB_FAST)[1]
    assert a["l2_norm"] != b["l2_norm"]


def test_a_model_trained_on_other_features_is_refused_on_load(standin, tmp_path):
    m, _ = sg.train(standin, "xgboost", "random:0.2", features=("r", "spacing", "sigma"), **XGB_FAST)
    path = sg.save(m, tmp_path / "m.npz")
    with pytest.raises(sg.SurrogateError, match=r"trained on features \['r', 'spacing', 'sigma'\], expected"):
        sg.load(path)
    assert sg.load(path, features=None).predict(standin.drop(columns="lock_number")).shape == (len(standin),)


def test_unreadable_model_files_and_frames_missing_a_column(standin, tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_text("not a model")
    with pytest.raises(sg.SurrogateError, match="not a coaxflow surrogate"):
        sg.load(bad)
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(sg.SurrogateError, match="not a coaxflow surrogate"):
        sg.load(tmp_path / "other.npz")
    m, _ = sg.train(standin, "shape-rbf", "intermediate:0.05", harmonics=0)
    with pytest.raises(sg.SurrogateError, match="missing column 'sigma'"):
        m.predict(standin.drop(columns="sigma"))
    with pytest.raises(sg.SurrogateError, match="missing column 'V_L'"):
        sg.train(standin.drop(columns="V_L"), "xgboost")
    with pytest.raises(sg.SurrogateError, match="unknown model 'trees'"):
        sg.train(standin, "trees")
    with pytest.raises(sg.SurrogateError, match="max_depth: model 'shape-gp' has no such hyperparameter"):
        sg.train(standin, "shape-gp", max_depth=3)
    with pytest.raises(sg.SurrogateError, match="trees: must be >= 1"):
        sg.create("xgboost", trees=0)


def test_python_api_load_predict(standin, tmp_path):
    m, _ = sg.train(standin, "shape-gp", "intermediate:0.05", harmonics=0)
    path = sg.save(m, tmp_path / "vl.npz")
    frame = pd.DataFrame({"r": [0.0, 0.33, 0.97], "spacing": [0.25, 0.25, 1.2], "sigma": [0.08, 0.08, 0.12],
                          "lock_number": [6.0, 6.0, 7.1]})
    v = sg.load(path).predict(frame)
    assert isinstance(v, np.ndarray) and v.shape == (3,) and np.all(np.isfinite(v))


# ------------------------------------------------------------------------------ structured models
@pytest.mark.parametrize("name", ["shape-rbf", "shape-gp"])
def test_the_structured_models_reproduce_an_exactly_representable_profile(name):
    data = _synthetic()  # Q = 3, M = 3, N = 2, like the Chapter 7 data
    m, s = sg.train(data, name, "intermediate:0.05")
    assert m.info["states_used"] == 2  # found by cross-validation in r̄
    scale = np.abs(data.V_L).max()
    assert s["max_abs"] < 1e-6 * scale, s  # the GP passes within its small noise term of each case (1.1e-7)
    if name == "shape-rbf":
        assert s["max_abs"] < 1e-10 * scale, s


def test_the_shape_basis_keeps_the_harmonics_that_are_multiples_of_q():
    sh = RadialShapes(harmonics=3, blades=3, states=2)
    assert sh.shapes == ((0, 1), (0, 2), (3, 4), (3, 5)) and sh.size == 8
    assert RadialShapes(3, 1, 2).size == 16
    assert np.allclose(sh.design([0.0], 0.5)[0, 2:4], 0.0)  # P̄ₙ³ ∝ r̄³ vanishes on the axis


def test_window_decay_rates_are_the_eigenvalues_of_the_models_costate_generator_per_unit_flow():
    """μ of the decay inputs against the finite-blade model's own co-state window Λ_v (eq. 3.4): eig(Λ_v)/v."""
    from coaxflow.config import parse_config
    from coaxflow.dataset import chapter7_recipe
    from coaxflow.models import build_model
    from coaxflow.surrogate._shapes import window_decay_rates
    from coaxflow.sweep import with_overrides

    d = 0.3
    system = build_model(parse_config(with_overrides(chapter7_recipe().base, {"model.spacing": d}))).system()
    v = d / system.delay
    G = system.window.generator
    m = np.array([int(lab.split("[")[1][1:].split("_")[0]) for lab in system.costate_labels])
    cos = np.array(["[c" in lab for lab in system.costate_labels])
    idx = np.flatnonzero(cos & (m % 3 == 0))
    excited = np.sort(np.linalg.eigvals(G[np.ix_(idx, idx)]).real) / v
    assert np.allclose(window_decay_rates(3, 3, 2), excited, rtol=1e-12)
    every = np.unique(np.round(np.linalg.eigvals(G).real / v, 9))
    assert np.allclose(window_decay_rates(3, 1, 2), every, rtol=1e-8)  # blades = 1: every harmonic
    assert window_decay_rates(3, 3, 2)[0] == pytest.approx(2.0617269, rel=1e-7)  # slowest: e^{−2.06 d}


def test_decay_inputs_carry_a_window_decay_between_the_grid_spacings():
    """Coefficients with a term e^{−μd} (μ of the basis): the decay inputs cut the error between grid spacings."""
    from coaxflow.surrogate._shapes import window_decay_rates

    mu = np.array(window_decay_rates(3, 3, 2))
    train = _synthetic(spacings=(0.1, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0), gammas=(5.0, 8.0), decays=mu)
    fresh = _synthetic(spacings=(0.2, 0.4, 0.6), sigmas=(0.075, 0.125), gammas=(6.5,), decays=mu)
    rel = {}
    for decays in ("excited", "none"):
        m = sg.create("shape-gp", decays=decays, phase_harmonics=0).fit(train)
        rel[decays] = _case_rel(m.predict(fresh), fresh).max()
        assert m.info["decay_rates_used"] == (list(mu) if decays == "excited" else [])
    # measured: 2.7e-4 with the decay inputs, 1.5e-3 without
    assert rel["excited"] < 0.4 * rel["none"], rel


def test_resolved_decays_are_those_that_fall_at_most_e_fold_between_the_two_smallest_spacings():
    from coaxflow.surrogate._shapes import resolved_rates, window_decay_rates

    grid = np.round(np.arange(1, 21) * 0.1, 10)  # the Chapter 7 spacings: d₂ − d₁ = 0.1
    rates = window_decay_rates(12, 3, 2)
    assert resolved_rates(rates, grid) == tuple(mu for mu in rates if mu <= 10.0)
    assert resolved_rates(rates, grid) == pytest.approx((2.0617269, 5.01, 6.87), rel=2e-3)
    # the boundary: μ (d₂ − d₁) = 1 is kept, just above is not; the gap is that of the two smallest
    assert resolved_rates((4.0, 4.0 + 1e-9), [0.5, 0.75, 3.0]) == (4.0,)
    assert resolved_rates((4.0, 8.0), [3.0, 0.75, 0.5, 0.75]) == (4.0,)  # unsorted, repeated
    assert resolved_rates((0.1,), [0.4, 0.4]) == ()  # one spacing resolves nothing


def test_resolved_decays_are_what_a_fitted_model_uses_and_records():
    train = _synthetic(spacings=(0.1, 0.2, 0.4, 0.7, 1.0), gammas=(5.0, 8.0))
    from coaxflow.surrogate._shapes import window_decay_rates

    rates = window_decay_rates(3, 3, 2)  # 2.06, 5.01, 6.87, 13.18: the last falls 3.7× from 0.1 to 0.2
    m = sg.create("shape-rbf", decays="resolved", phase_harmonics=0).fit(train)
    assert m.info["decay_rates_used"] == list(rates[:3])
    assert sg.create("shape-rbf", decays="excited", phase_harmonics=0).fit(train).info["decay_rates_used"] == list(rates)


def test_cases_whose_radii_leave_a_gap_are_not_extrapolated():
    from coaxflow.surrogate._shapes import largest_gap

    assert largest_gap([0.1, 0.5, 0.6]) == pytest.approx(0.4) and largest_gap(R) == pytest.approx(0.01)
    data = _synthetic(spacings=(0.2, 0.4, 0.6, 0.8, 1.0))
    target = (data.spacing == 0.6) & (data.sigma == 0.1) & (data.lock_number == 6.5)
    train = data[~(target & (data.r > 0.7))]  # this case has no radius beyond 0.7
    m = sg.create("shape-rbf").fit(train)
    assert m.info["cases_skipped"] == 1 and m.info["cases_used"] == 44
    rel = np.linalg.norm(m.predict(data[target]) - data.V_L[target]) / np.linalg.norm(data.V_L[target])
    assert rel < 1e-3  # rebuilt from the neighbouring cases, not extrapolated from r̄ ≤ 0.7


def test_structured_model_beats_xgboost_on_intermediate_values(standin):
    """On intermediate:0.05 the shape models' L2 is far below the best Table 7-1 set's (issue 12 asks ≥ 10×)."""
    xgb = min(sg.train(standin, "xgboost", "intermediate:0.05", max_depth=md, learning_rate=lr, trees=nt)[1]["l2_norm"]
              for md, lr, nt in [(10, 0.05, 200), (5, 0.05, 1000)])
    exact = sg.train(standin, "shape-rbf", "intermediate:0.05", harmonics=0)[1]["l2_norm"]  # the stand-in's basis
    default = sg.train(standin, "shape-gp", "intermediate:0.05")[1]["l2_norm"]  # the Chapter 7 defaults (M = Q = 3)
    assert xgb > 0.5  # measured 0.93: step functions between the training radii
    assert xgb / exact > 1e8  # measured 1.6e10
    assert xgb / default > 10  # measured 264: the M = Q = 3 defaults on M = 0 data (extra m = 3 shapes, N ≤ 4 fits 21 radii)


def _case_rel(pred, frame):
    out = []
    for _, g in frame.assign(pred=pred).groupby(["spacing", "sigma", "lock_number"]):
        out.append(np.linalg.norm(g.pred - g.V_L) / np.linalg.norm(g.V_L))
    return np.array(out)


OFF_GRID = [(0.15, 0.075, 6.0), (0.55, 0.125, 7.0), (1.25, 0.09, 5.5), (1.8, 0.14, 7.9)]


def test_structured_model_between_grid_points(standin):
    """New (d, σ, γ) between the points of the coarse quick grid, simulated directly."""
    fresh = standin_dataset(cases=OFF_GRID, radii=R)
    gp = _case_rel(sg.train(standin, "shape-gp", "intermediate:0.05", harmonics=0)[0].predict(fresh), fresh)
    xgb = _case_rel(sg.train(standin, "xgboost", "random:0.2", max_depth=10, learning_rate=0.05, trees=200)[0]
                    .predict(fresh), fresh)
    # measured: shape-gp 1.93 % at d = 0.15 (between 0.1 and 0.2 of the grid), below 0.9 % elsewhere;
    # xgboost (trained on 80 % of all rows) 1.2-4.3 %
    assert gp.max() < 0.03 and gp.mean() < 0.5 * xgb.mean(), (gp, xgb)


@pytest.mark.slow
def test_structured_model_between_grid_points_on_the_denser_standin_grid():
    """STANDIN_GRID (20 spacings × 5 solidities × 3 Lock numbers): relative L2 over r̄ below 1 % off the grid."""
    from coaxflow.surrogate.standin import STANDIN_GRID

    data = standin_dataset(STANDIN_GRID, radii=R)
    fresh = standin_dataset(cases=OFF_GRID + [(0.35, 0.06, 5.2), (0.95, 0.14, 7.2)], radii=R)
    for name in ("shape-gp", "shape-rbf"):
        rel = _case_rel(sg.train(data, name, "intermediate:0.05", harmonics=0)[0].predict(fresh), fresh)
        assert rel.max() < 0.01, (name, rel)


# --------------------------------------------------------------------------------------------- CLI
@pytest.fixture(scope="module")
def table(standin, tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "standin.parquet"
    standin.to_parquet(path)
    return path


def _run(*args):
    from typer.testing import CliRunner

    from coaxflow.cli import app

    return CliRunner().invoke(app, [str(a) for a in args])


def test_cli_train_evaluate_models(table, tmp_path):
    out = tmp_path / "m.npz"
    res = _run("surrogate", "train", table, "--model", "xgboost", "--split", "random:0.2", "--seed", "2",
               "--out", out, "--max-depth", "3", "--learning-rate", "0.3", "--trees", "20")
    assert res.exit_code == 0, res.output
    line = res.stdout.strip().splitlines()
    assert len(line) == 1
    rec = json.loads(line[0])
    assert {"l2_norm", "rmse", "max_abs", "n_train", "n_test"} <= set(rec) and rec["n_test"] == math.ceil(0.2 * 4242)
    meta = sg.load(out).metadata()
    assert meta["hyperparameters"]["max_depth"] == 3 and meta["hyperparameters"]["trees"] == 20 and meta["seed"] == 2
    ev = _run("surrogate", "evaluate", out, table, "--held-out")
    assert ev.exit_code == 0 and json.loads(ev.stdout)["l2_norm"] == pytest.approx(rec["l2_norm"])
    shape = _run("surrogate", "train", table, "--model", "shape-rbf", "--split", "intermediate:0.05",
                 "--param", "harmonics=0", "--out", tmp_path / "s.npz")
    assert shape.exit_code == 0 and json.loads(shape.stdout)["l2_norm"] < 1e-6
    models = _run("surrogate", "models")
    assert models.exit_code == 0
    lines = models.stdout.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == list(sg.MODELS) and all(len(ln.split()) > 3 for ln in lines)


def _bad(tmp_path, args, field):
    out = tmp_path / "m.npz"
    before = set(tmp_path.iterdir())
    res = _run("surrogate", *args, "--out", out) if args[0] == "train" else _run("surrogate", *args)
    assert res.exit_code == 2, res.output
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and field in err[0] and "Traceback" not in res.output, res.stderr
    assert set(tmp_path.iterdir()) == before  # nothing written, no temporary left


def test_cli_bad_input_exits_2_naming_it(standin, table, tmp_path):
    no_sigma = tmp_path / "no_sigma.parquet"
    standin.drop(columns="sigma").to_parquet(no_sigma)
    garbage = tmp_path / "garbage.parquet"
    garbage.write_text("not parquet")
    _bad(tmp_path, ["train", no_sigma, "--model", "xgboost"], "'sigma'")
    _bad(tmp_path, ["train", table, "--model", "forest"], "--model")
    _bad(tmp_path, ["train", table, "--model", "xgboost", "--split", "random:1.2"], "split")
    _bad(tmp_path, ["train", table, "--model", "xgboost", "--split", "intermediate:0"], "split")
    _bad(tmp_path, ["train", garbage, "--model", "xgboost"], "garbage.parquet")
    _bad(tmp_path, ["train", tmp_path / "missing.parquet", "--model", "xgboost"], "missing.parquet")
    _bad(tmp_path, ["train", table, "--model", "shape-gp", "--max-depth", "4"], "--max-depth")
    _bad(tmp_path, ["train", table, "--model", "xgboost", "--param", "trees=-3"], "trees")
    _bad(tmp_path, ["train", table, "--model", "xgboost", "--seed", "-1"], "seed")
    _bad(tmp_path, ["evaluate", garbage, table], "garbage.parquet")
    _bad(tmp_path, ["evaluate", table, no_sigma], "not a coaxflow surrogate")
    res = _run("surrogate", "train", table, "--model", "xgboost", "--out", tmp_path / "nodir" / "m.npz")
    assert res.exit_code == 2 and "--out" in res.stderr


def test_cli_as_a_process(table, tmp_path):
    out = tmp_path / "m.npz"
    res = subprocess.run([sys.executable, "-m", "coaxflow.cli", "surrogate", "train", str(table), "--model", "xgboost",
                          "--split", "intermediate:0.05", "--trees", "10", "--out", str(out)], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["n_train"] == 42 * 21 and out.exists()
    bad = subprocess.run([sys.executable, "-m", "coaxflow.cli", "surrogate", "train", str(table), "--model", "nope",
                          "--out", str(tmp_path / "x.npz")], capture_output=True, text=True)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.npz").exists()


# ------------------------------------------------------------------------------------------- study
def test_chapter7_study_quick(standin, tmp_path):
    """The Chapter 7 study on the stand-in (quick grids): every figure family, Table 7-1, the comparison."""
    from coaxflow.studies.chapter7 import reproduce_chapter7

    off = standin_dataset(cases=OFF_GRID[:2], radii=R)
    written = reproduce_chapter7(tmp_path, data=standin, quick=True, shape_options={"harmonics": 0}, off_grid=off)
    names = {p.name for p in written}
    figs = {n.split("_")[1] for n in names if n.startswith("fig7_")}
    assert figs == {f"{k:02d}" for k in range(1, 37)}  # Figs. 7-1 to 7-36
    assert {"models_pred_vs_actual.png", "models_profiles_d0.2.png", "models_error_maps.png",
            "models_off_grid.png", "chapter7_summary.json"} <= names
    s = json.loads((tmp_path / "chapter7_summary.json").read_text())
    rows = s["table_7_1"]["rows"]
    assert [r["set"] for r in rows] == [1, 2, 3, 4] and all(len(r["l2_ours"]) == 3 for r in rows)
    assert rows[0]["l2_printed"] == [8.28, 8.04, 8.95]
    inter = s["intermediate"]
    assert set(inter) == {"0.02", "0.05"} and "grid" in inter["0.02"]
    for step in ("0.02", "0.05"):
        xgb_best = min(v["intermediate"]["l2_norm"] for v in inter[step]["sets"].values())
        assert xgb_best > 10 * s["models"]["shape-gp"][f"intermediate:{step}"]["l2_norm"]
    assert s["better_than_xgboost"]["intermediate:0.05"]["shape-rbf"] > 1e3
    assert s["dataset"]["cases"] == 42 and s["off_grid"]["n_cases"] == 2


def test_shape_gp_raises_the_noise_floor_only_when_the_tuned_kernel_is_not_positive_definite():
    """A near-noiseless kernel with long length scales (as tuned on a subset of the Chapter 7 cases:
    variance 382², noise 4e-10) fails Cholesky on all cases; the floor is raised step by step."""
    from sklearn.gaussian_process import GaussianProcessRegressor

    from coaxflow.surrogate.shape_gp import ShapeGPSurrogate

    rng = np.random.default_rng(0)
    U, Z = rng.uniform(size=(400, 3)), rng.normal(size=(400, 2))
    m = ShapeGPSurrogate()
    kernel = m._kernel(3)
    m._theta = np.log([382.0**2, 20.0, 30.0, 400.0, 4e-10])
    with pytest.raises(np.linalg.LinAlgError):
        GaussianProcessRegressor(kernel.clone_with_theta(m._theta), normalize_y=True, optimizer=None).fit(U, Z)
    gp, jitter = m._condition(kernel, U, Z)
    assert jitter in ShapeGPSurrogate.JITTERS
    assert np.exp(m._theta[-1]) == pytest.approx(382.0**2 * jitter, rel=1e-12)
    assert np.isfinite(gp.predict(U[:5])).all()
    well = np.log([1.0, 0.3, 0.3, 0.3, 1e-2])  # a well-conditioned kernel is left as tuned
    m._theta = well.copy()
    _, jitter = m._condition(kernel, U, Z)
    assert jitter is None and np.array_equal(m._theta, well)
