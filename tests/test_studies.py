"""Smoke tests of the figure studies (reduced runs): files written, key numbers computed."""

import json
import math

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
    assert [row["d"] for row in summary["table_3_1"]] == [0.2, 1.0, 2.0, 4.0]
