"""Smoke tests of the figure studies (reduced runs): files written, key numbers computed."""

import json
import math

import numpy as np

import pytest

from coaxflow.studies import STUDIES


def test_chapter4_quick_writes_the_figure_families_and_the_summary(tmp_path):
    written = STUDIES["chapter4"](tmp_path, quick=True)
    assert written and all(p.exists() and p.stat().st_size > 0 for p in written)
    names = {p.name for p in written}
    for expected in (
        "chapter4_summary.json",
        "fig4_02_alpha_U_N2_d0.2.png",  # state histories
        "fig4_08_alpha_L_N2_d0.2.png",
        "fig4_14_delta_delayed_N2_d0.2.png",  # time-delayed co-states
        "fig4_20_delta_full_N2_d0.2.png",  # full co-state profile
        "fig4_26_V_U_profile_vs_N_d0.2.png",  # steady profiles over r
        "fig4_35_ratio_V_LU_V_UU.png",
        "fig4_41_V_L_history_vs_d.png",
        "fig4_43_b_L_vs_d.png",  # flapping (§4.3)
        "fig4_74_V_L_history_vs_d_flapping.png",
    ):
        assert expected in names, expected
    summary = json.loads((tmp_path / "chapter4_summary.json").read_text())

    # Fig. 4-35 (§4.2.3): V_LU/V_UU = 1.92 at d = 2, 1.99 at d = 5, 2.0 at d = 10, r̄ = 0.6-0.8.
    at = summary["fig4_35"]["at"]
    for d, reported in (("2", 1.92), ("5", 1.99), ("10", 2.0)):
        assert len(at[d]) == 3
        assert all(abs(x - reported) < 0.02 for x in at[d]), (d, at[d])

    # §4.1.4: α₁U = α₁L = δ₁U = (√3/4)C_T/v, even states → 0.
    assert summary["alpha1"]["expected"] == pytest.approx(math.sqrt(3) / 4 * 0.01 / 0.1)
    assert summary["alpha1"]["max_rel_error"] < 1e-10
    assert summary["alpha1"]["max_abs_even"] < 1e-10

    # d → 0 (eqs. 4.69-4.73): V_U ≈ V_L away from the tip at d = 0.01, and far apart at d = 1.
    comps = summary["components_vs_spacing"]["by_spacing"]
    assert comps["0.01"]["rel_max_abs_V_U_minus_V_L_r<=0.8"] < 0.05
    assert comps["1"]["rel_max_abs_V_U_minus_V_L_r<=0.8"] > 0.5

    # Adjoint theorem: the terminal-condition dependence shrinks with N.
    dep = summary["terminal_dependence_steady"]["by_spacing_then_N"]["0.2"]
    assert dep["10"] < dep["2"]


def test_chapter3_quick_writes_its_figures(tmp_path):
    written = STUDIES["chapter3"](tmp_path, quick=True)
    names = {p.name for p in written}
    assert all(p.exists() for p in written)
    assert "chapter3_summary.json" in names
    assert sum(n.endswith(".png") for n in names) >= 20
    summary = json.loads((tmp_path / "chapter3_summary.json").read_text())
    table = {0.2: (1.33, 1.67), 1.0: (1.06, 1.94), 2.0: (1.01, 1.99), 4.0: (1.00, 2.00)}  # Table 3-1 (k = h = 1)
    lam = 2 * math.pi / 3
    for key in ("table_3_1", "flapping"):
        rows = summary[key]
        assert [row["d"] for row in rows] == sorted(table)
        for row in rows:
            e = math.exp(-lam * row["d"])
            assert (round(row["theta_U"], 2), round(row["theta_L"], 2)) == table[row["d"]]
            # D.16-D.17 (corrected): ½F(1 + k + q), ½F(1 + 3k − q) with F = 1, k = h = 1, q = e^{−λd}
            assert row["theta_U"] == pytest.approx(0.5 * (2 + e), rel=1e-12)
            assert row["theta_L"] == pytest.approx(0.5 * (4 - e), rel=1e-12)
    for row in summary["table_3_1"]:  # rigid runs are settled at t = 10: the steady closed forms
        e = math.exp(-lam * row["d"])
        # V_U = α_U + e^{−λd}α_L, V_L = α_L + α_U + δ_U − e^{−λd}δ_U with α = δ = ½; F = ½.
        # Measured distance at t = 10: ≤ 1.4e-7 (d = 4, the slowest transient); bound 1.5×.
        for name, value in (("V_U", 0.5 * (1 + e)), ("V_L", 1.5 - 0.5 * e), ("F_U", 0.5), ("F_L", 0.5)):
            assert row[name] == pytest.approx(value, abs=2.1e-7), (row["d"], name)


def test_chapter7_study_reads_the_dataset_it_is_given_and_simulates_the_off_grid_cases(tmp_path, monkeypatch):
    """The registered chapter7 entry: Q, M, N, v from the file's own base config; off-grid rows off the grid."""
    import pandas as pd

    from coaxflow.dataset import build, chapter7_recipe, provenance, write_parquet
    from coaxflow.studies import chapter7

    recipe = chapter7_recipe(quick=True)
    rows, result = build(recipe, workers=1, progress=False)
    meta = provenance(recipe, result)
    meta["base_config_toml"] = meta["base_config_toml"].replace("harmonics = 3", "harmonics = 2").replace("states = 2", "states = 3")
    data = tmp_path / "d.parquet"
    write_parquet(rows, data, meta)
    seen = {}
    monkeypatch.setattr(chapter7, "reproduce_chapter7", lambda out, **kw: seen.update(kw) or [])
    monkeypatch.setattr(chapter7, "OFF_GRID_RANDOM", 2)
    monkeypatch.setattr(chapter7, "NEAR_ROTOR_SPACINGS", (0.115,))
    written = chapter7.chapter7_study(tmp_path / "out", data=data)
    assert seen["data"] == data and seen["shape_options"] == {"harmonics": 2, "blades": 3, "freestream": 0.1,
                                                                   "decay_states": 3}
    off = pd.read_parquet(seen["off_grid"])
    assert written == [seen["off_grid"]] and len(off) == 3 * 101
    grid = chapter7.CHAPTER7_GRID
    for d, s, g in off[["spacing", "sigma", "lock_number"]].drop_duplicates().itertuples(index=False):
        assert not (np.isclose(grid["spacing"], d).any() and np.isclose(grid["sigma"], s).any()
                    and np.isclose(grid["lock_number"], g).any())
    assert 0.115 in set(off.spacing)
    assert np.isfinite(off.V_L).all() and off.V_L.abs().max() > 1e-3


def test_reproduce_data_option_is_for_chapter7_only(tmp_path):
    from typer.testing import CliRunner

    from coaxflow.cli import app

    (tmp_path / "d.parquet").write_bytes(b"x")
    res = CliRunner().invoke(app, ["reproduce", "chapter3", "--out", str(tmp_path / "f"), "--data", str(tmp_path / "d.parquet")])
    assert res.exit_code == 2 and "only chapter7" in res.output
    res = CliRunner().invoke(app, ["reproduce", "chapter7", "--out", str(tmp_path / "f"), "--data", str(tmp_path / "none.parquet")])
    assert res.exit_code == 2 and "no such file" in res.output
