"""Datasets at other fidelities (issue 27): ``coaxflow dataset chapter7 --harmonics M --fraction F --seed S``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from coaxflow.cli import app
from coaxflow.dataset import Fidelity, at_fidelity, build, chapter7_recipe, plan_cases, provenance, read_metadata, sample_cases, write_parquet


@pytest.mark.parametrize("kwargs, field", [({"harmonics": -1}, "harmonics"), ({"harmonics": 41}, "harmonics"),
                                           ({"harmonics": 2.5}, "harmonics"), ({"fraction": 0.0}, "fraction"),
                                           ({"fraction": 1.5}, "fraction"), ({"fraction": math.nan}, "fraction"),
                                           ({"seed": -1}, "seed"), ({"seed": True}, "seed")])
def test_fidelity_checks_its_fields(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        Fidelity(**kwargs)


def test_fractions_of_one_seed_are_nested():
    n = 1540
    sets = [set(Fidelity(fraction=f, seed=4).cases(n)) for f in (0.02, 0.05, 0.1, 0.2, 0.5)]
    assert [len(s) for s in sets] == [31, 77, 154, 308, 770]  # ceil(F n)
    assert all(a < b for a, b in zip(sets, sets[1:]))
    assert sets[2] != set(Fidelity(fraction=0.1, seed=5).cases(n))
    assert Fidelity().cases(n) == tuple(range(n))


def test_a_fraction_builds_its_cases_on_the_sweep_engine(tmp_path):
    recipe = at_fidelity(chapter7_recipe(), Fidelity(harmonics=4, fraction=2 / 1540, seed=7))
    assert recipe.base["model"]["harmonics"] == 4 and recipe.name == "chapter7-m4"
    rows, result = build(recipe, workers=1, progress=False)
    chosen = Fidelity(harmonics=4, fraction=2 / 1540, seed=7).cases(1540)
    grid = [(d, s, g) for d in recipe.axes["model.spacing"] for s in recipe.axes["model.sigma"] for g in recipe.axes["model.lock_number"]]
    cases = [dict(zip(recipe.axes, grid[i])) for i in chosen]
    assert sorted(set(map(tuple, rows[list(recipe.columns)].to_numpy()))) == sorted(grid[i] for i in chosen)
    direct = sample_cases(recipe, cases)  # one run per case in this process: the same numbers
    key = ["spacing", "sigma", "lock_number", "r"]
    a, b = rows.sort_values(key).reset_index(drop=True), direct.sort_values(key).reset_index(drop=True)
    np.testing.assert_array_equal(a[direct.columns].to_numpy(), b.to_numpy())
    meta = provenance(recipe, result)
    assert json.loads(meta["fidelity_json"]) == {"harmonics": 4, "fraction": 2 / 1540, "seed": 7, "n_grid_cases": 1540,
                                                 "n_cases_chosen": 2}
    assert "harmonics = 4" in meta["base_config_toml"]
    write_parquet(rows, tmp_path / "f.parquet", meta)
    assert json.loads(read_metadata(tmp_path / "f.parquet")["fidelity_json"])["seed"] == 7


def test_the_default_recipe_records_its_fidelity():
    recipe = chapter7_recipe(quick=True)
    meta = provenance(recipe, type("R", (), {"attrs": {"n_cases": 4}})())
    assert json.loads(meta["fidelity_json"]) == {"harmonics": 3, "fraction": 1.0, "seed": None, "n_grid_cases": 4, "n_cases_chosen": 4}


def test_a_case_list_names_the_case_a_configuration_rejects():
    from coaxflow.config import ConfigError

    base = chapter7_recipe().base
    with pytest.raises(ConfigError, match=r"case model.spacing=-1.0"):
        plan_cases(base, [{"model.spacing": 0.5}, {"model.spacing": -1.0}])
    plan = plan_cases(base, [{"model.spacing": 0.5}, {"model.spacing": 0.7}])
    assert plan.label(1) == "model.spacing=0.7" and len(plan) == 2
    assert plan.fingerprint != plan_cases(base, [{"model.spacing": 0.5}, {"model.spacing": 0.8}]).fingerprint


@pytest.mark.parametrize("args, message", [
    (["--harmonics", "41"], "--harmonics: must be a whole number in [0, 40]"),
    (["--harmonics", "-1"], "--harmonics: must be a whole number in [0, 40]"),
    (["--fraction", "0"], "--fraction: must be in (0, 1]"),
    (["--fraction", "1.01"], "--fraction: must be in (0, 1]"),
    (["--fraction", "nan"], "--fraction: must be in (0, 1]"),
    (["--seed", "3"], "--seed: only used with --fraction"),
    (["--fraction", "0.1", "--seed", "-2"], "--seed: must be a whole number >= 0"),
])
def test_the_cli_refuses_bad_fidelities(tmp_path, args, message):
    res = CliRunner().invoke(app, ["dataset", "chapter7", "--out", str(tmp_path / "x.parquet"), *args])
    assert res.exit_code == 2, res.output
    assert message in res.output
    assert not (tmp_path / "x.parquet").exists()


def test_print_config_shows_the_harmonics():
    res = CliRunner().invoke(app, ["dataset", "chapter7", "--harmonics", "12", "--print-config"])
    assert res.exit_code == 0 and "harmonics = 12" in res.output
