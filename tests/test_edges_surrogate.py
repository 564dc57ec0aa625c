"""Malformed surrogate files (issue 28, item 13): every way a model file can be damaged ends in a
SurrogateError naming the file (the CLI: exit 2), and a table too small to fit does too."""

import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("xgboost")
pytest.importorskip("sklearn")

from coaxflow import surrogate as sg  # noqa: E402
from coaxflow.surrogate.standin import QUICK_GRID, standin_dataset  # noqa: E402

SRC = str(Path(__file__).resolve().parents[1] / "src")
XGB_FAST = {"max_depth": 3, "learning_rate": 0.3, "trees": 10}
TINY = {"spacing": (0.5, 1.0), "sigma": (0.1,), "lock_number": (5.0,)}


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    frame = standin_dataset(QUICK_GRID, radii=np.linspace(0.0, 1.0, 21))
    path = tmp_path_factory.mktemp("sg") / "good.npz"
    sg.save(sg.train(frame, "xgboost", "random:0.2", seed=0, **XGB_FAST)[0], path)
    return path


def _rewrite(good, path, change):
    """A copy of ``good`` with its metadata changed by ``change(meta, arrays)``."""
    with np.load(good, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta_key = next(k for k in arrays if "meta" in k)
    meta = json.loads(str(arrays[meta_key]))
    change(meta, arrays)
    arrays[meta_key] = np.array(meta if isinstance(meta, str) else json.dumps(meta))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())
    return path


def _nested(meta, arrays):
    meta.clear()
    meta["x"] = "PLACEHOLDER"


CASES = {
    "non-numeric seed": lambda m, a: m.update(seed="seven"),
    "float seed": lambda m, a: m.update(seed=1.5),
    "features wrong length": lambda m, a: m.update(features=m["features"][:-1]),
    "features not strings": lambda m, a: m.update(features=[1, 2, 3, 4]),
    "model name of other arrays": lambda m, a: m.update(model="shape-rbf"),
    "unknown model": lambda m, a: m.update(model="forest"),
    "hyperparameters not a table": lambda m, a: m.update(hyperparameters=[1, 2]),
    "bad hyperparameter": lambda m, a: m.update(hyperparameters={"trees": "many"}),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_damaged_model_file_is_a_surrogate_error_naming_it(good, tmp_path, case):
    path = _rewrite(good, tmp_path / "bad.npz", CASES[case])
    with pytest.raises(sg.SurrogateError) as err:
        sg.load(path, features=None)
    assert str(err.value).startswith(f"{path}: "), str(err.value)


def test_deeply_nested_metadata_is_a_surrogate_error(good, tmp_path):
    with np.load(good, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta_key = next(k for k in arrays if "meta" in k)
    arrays[meta_key] = np.array("[" * 100_000 + "]" * 100_000)
    path = tmp_path / "deep.npz"
    np.savez(path, **arrays)
    with pytest.raises(sg.SurrogateError, match=rf"^{path}: not a coaxflow surrogate model file"):
        sg.load(path)


def test_the_cli_exits_2_naming_the_file(good, tmp_path):
    path = _rewrite(good, tmp_path / "bad.npz", CASES["features wrong length"])
    table = tmp_path / "t.csv"
    standin_dataset(TINY, radii=np.linspace(0.0, 1.0, 5)).to_csv(table, index=False)
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-m", "coaxflow.cli", "surrogate", "evaluate", str(path), str(table)],
                         capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "internal error" not in lines[0], lines


def test_a_table_too_small_to_fit_is_a_surrogate_error():
    frame = standin_dataset(TINY, radii=np.linspace(0.0, 1.0, 21))  # two cases: scipy's RBF needs more
    with pytest.raises(sg.SurrogateError, match=r"^training data: model 'shape-rbf' cannot be fitted to these 42 rows \(ValueError: At least"):
        sg.create("shape-rbf").fit(frame)
