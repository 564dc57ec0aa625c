"""Messages a new user meets (issue 28, items 7, 10 and 15): a result that lacks a variable, the
flapping legend of finite blades, a misspelt key, a negative number in a list option."""

import os
import subprocess
import sys
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

import coaxflow  # noqa: E402

SRC = str(Path(__file__).resolve().parents[1] / "src")
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FINITE = {
    "model": {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 2, "climb": 0.1, "spacing": 0.5,
              "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
    "trim": {"mode": "pitch", "theta_U": 0.16, "theta_L": 0.16},
    "solver": {"dt": 2.0943951023931953 / 20, "t_end": 2.0943951023931953},
    "output": {"r": [0.8]},
}


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "coaxflow.cli", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=900)


@pytest.fixture(scope="module")
def finite_result():
    return coaxflow.run(coaxflow.parse_config(FINITE))


@pytest.mark.parametrize(
    "data, message",
    [
        ({"model": {"kind": "finite-blade", "lock_numbr": 5.0}}, "model.lock_numbr: unknown key; did you mean 'lock_number'?"),
        ({"model": {"kind": "poc-coaxial", "spaceing": 1.0}}, "model.spaceing: unknown key; did you mean 'spacing'?"),
        ({"model": {"kind": "poc-coaxial"}, "solver": {"t_ned": 1.0}}, "solver.t_ned: unknown key; did you mean 't_end'?"),
        ({"model": {"kind": "poc-coaxial"}, "ouptut": {}}, "ouptut: unknown key; did you mean 'output'?"),
        ({"model": {"kind": "poc-coaxial"}, "solver": {"zzz": 1}}, "solver.zzz: unknown key"),  # nothing close
    ],
)
def test_a_misspelt_key_gets_did_you_mean(data, message):
    with pytest.raises(coaxflow.ConfigError) as err:
        coaxflow.parse_config(data)
    assert str(err.value) == message


def test_plot_of_a_result_that_lacks_a_variable_exits_2_naming_it(finite_result, tmp_path):
    from coaxflow._io import write_netcdf

    path = tmp_path / "lacking.nc"
    write_netcdf(finite_result.drop_vars("alpha_U_delayed"), path)
    res = _cli("plot", path, "--out", tmp_path / "p.png")
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "'alpha_U_delayed'" in lines[0] and "internal error" not in lines[0], lines
    assert not (tmp_path / "p.png").exists()


def test_flapping_legend_numbers_each_blade_once(finite_result):
    from coaxflow import plots

    fig = plots.overview(finite_result)
    ax = next(a for a in fig.axes if a.get_title() == "flapping")
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == [f"$b_{{{X}}}$ [rad], blade {q}" for X in "UL" for q in (1, 2, 3)]
    assert len(ax.get_lines()) == 6


@pytest.mark.parametrize(
    "args, option",
    [
        (("response", EXAMPLES / "poc_coaxial.toml", "--input", "theta_U", "--output", "V_L", "--freq", "0.1", "-5"), "--freq"),
        (("response", EXAMPLES / "poc_coaxial.toml", "--input", "theta_U", "--output", "V_L", "--freq", "-5"), "--freq"),
        (("performance", EXAMPLES / "harrington_rotor1.toml", "--thrust", "0.004", "-0.002"), "--thrust"),
    ],
)
def test_a_negative_number_in_a_list_option_names_the_option_and_range(args, option):
    res = _cli(*args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"coaxflow: error: {option}:") and "No such option" not in lines[0]
    assert ("≥ 0" in lines[0]) if option == "--freq" else ("(0, 0.1]" in lines[0])


def test_stability_explains_the_state_names_it_lists(tmp_path):
    """Item 10: the dominant-state columns name states like alpha_U[c0_2], z_U[1s], b_L; the report
    explains each pattern it used, once, and only those."""
    import tomllib

    from coaxflow.cli.analysis import _STATE_NAMES

    res = _cli("stability", EXAMPLES / "infinite_blade.toml")
    assert res.returncode == 0, res.stderr
    texts = {prefix: text for prefix, text in _STATE_NAMES}
    assert res.stdout.count(texts["alpha_"]) == 1 and res.stdout.count(texts["b_"]) == 1
    assert texts["z_"] not in res.stdout  # no multiblade coordinates in an infinite-blade model
    cfg = tomllib.loads((EXAMPLES / "finite_blade.toml").read_text())
    cfg["model"] |= {"harmonics": 1, "states": 1}
    small = tmp_path / "small.toml"
    small.write_text("\n".join(f"[{t}]\n" + "\n".join(f"{k} = {v!r}".replace("'", '"').replace("True", "true").replace("False", "false")
                                                      for k, v in tab.items()) for t, tab in cfg.items()) + "\n")
    res = _cli("stability", small, "--roots", "8")
    assert res.returncode == 0, res.stderr
    assert texts["z_"] in res.stdout and texts["b_"] not in res.stdout
