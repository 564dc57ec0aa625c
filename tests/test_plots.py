"""Figures (issue 13, items 8 and 13): no backend forced on import, a style sheet applied in a
context only, mathtext labels with units, figure numbers moved from titles into captions."""

import importlib
import io

import matplotlib
import numpy as np
import pytest

import coaxflow
from coaxflow import plots


@pytest.fixture(scope="module")
def multi():
    """A small multi-state result (the README's kind of run)."""
    return coaxflow.run({
        "model": {"kind": "infinite-blade", "states": 3, "spacing": 0.2, "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
        "trim": {"C_T": 0.01}, "solver": {"dt": 0.05, "t_end": 3.0}, "output": {"r": [0.6, 0.8], "psi_deg": [0.0]},
    })


def test_importing_plots_chooses_no_backend_and_sets_no_rcparams(monkeypatch):
    calls = []
    monkeypatch.setattr(matplotlib, "use", lambda *a, **k: calls.append(a))
    before = dict(matplotlib.rcParams)
    importlib.reload(plots)
    assert calls == []  # e.g. Jupyter keeps its inline backend
    assert dict(matplotlib.rcParams) == before


def test_the_style_sheet_applies_inside_figures_only(multi):
    spines = matplotlib.rcParams["axes.spines.top"]
    fig = plots.overview(multi)
    assert not fig.axes[0].spines["top"].get_visible()  # STYLE: no top spine
    assert matplotlib.rcParams["axes.spines.top"] == spines  # the user's settings are untouched
    matplotlib.pyplot.close(fig)


def test_axis_labels_are_mathtext_with_units_and_render():
    assert plots.axis_label("V_L", {"units": "1"}) == r"$V_{L}/\Omega R$"
    assert plots.axis_label("b_U", {"units": "rad"}) == "$b_{U}$ [rad]"
    assert plots.axis_label("b_U") == "$b_{U}$ [rad]"  # default units when no attributes
    assert plots.axis_label("psi", {"units": "degree"}) == r"$\psi$ [deg]"
    assert plots.axis_label("t", {"units": "rad"}) == r"$\Omega t$"
    assert plots.axis_label("pitch", {"units": "rad"}) == r"$\theta$ [rad]"
    assert plots.axis_label("pitch", {"units": "1"}) == r"$\theta$"  # proof of concept: model units
    names = ["t", "r", "psi", "V_U", "V_LU", "V_below", "alpha_U", "alpha_U_delayed", "delta_U", "delta_U_terminal",
             "tau_L", "b_L", "bdot_U", "flap_U", "C_T_L", "F_U", "pitch", "lag", "delta_profile", "state"]
    fig = matplotlib.figure.Figure()
    ax = fig.subplots()
    for k, name in enumerate(names):
        ax.text(0.0, k, plots.axis_label(name))
    fig.savefig(io.BytesIO(), format="png")  # a mathtext error would raise here


def test_plot_variable_draws_any_variable_and_asks_for_a_selection_when_too_many(multi):
    fig = plots.plot_variable(multi.V_L.sel(r=0.8, psi=0.0))
    ax = fig.axes[0]
    assert ax.get_xlabel() == r"$\Omega t$" and ax.get_ylabel() == r"$V_{L}/\Omega R$"
    assert "r/R" in ax.get_title() and len(ax.lines) == 1
    matplotlib.pyplot.close(fig)
    fig = plots.plot_variable(multi.alpha_U)  # one curve per state
    assert len(fig.axes[0].lines) == 3
    matplotlib.pyplot.close(fig)
    with pytest.raises(ValueError, match="single value"):
        plots.plot_variable(multi.V_L.isel(t=0, r=0, psi=0))


def test_save_moves_the_figure_number_into_the_caption_and_honours_format_and_dpi(tmp_path):
    t = np.linspace(0, 1, 11)
    fig = plots.time_histories({"a": (t, t)}, title="Fig. 3-12: α_L for the four cases", ylabel="V_L")
    assert fig.axes[0].get_ylabel() == r"$V_{L}/\Omega R$"  # a plain variable name becomes its label
    with plots.recording() as seen, plots.output_options(format="svg", dpi=50):
        path = plots.save(fig, tmp_path / "fig3_12_alpha_L.png")
    assert path == tmp_path / "fig3_12_alpha_L.svg" and path.read_text().lstrip().startswith("<?xml")
    assert fig.axes[0].get_title() == "α_L for the four cases"  # the number left the drawn title
    assert seen[0].number == "3-12" and seen[0].caption == "Fig. 3-12: α_L for the four cases"
    fig = plots.costate_profiles({1.0: (t, t)}, title="profiles")
    assert plots.save(fig, tmp_path / "p.png", dpi=30).read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig3_12_alpha_L.svg", "p.png"]  # no temporaries


def test_the_readme_selection_plots_a_time_history_with_labelled_axes(multi):
    lines = multi.V_L.sel(r=0.8, psi=0).plot()  # the README example
    ax = lines[0].axes
    assert "[1]" not in ax.get_xlabel() and "Ωt" in ax.get_xlabel() and "V/ΩR" in ax.get_ylabel()
    matplotlib.pyplot.close(ax.figure)
