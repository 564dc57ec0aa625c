"""Harmonic transfer function of periodic systems (docs/analysis.md §7.8, eq. 7.9).

Checked against (1) the exact transfer function of a constant-coefficient system, where the
sidebands vanish and ``T_0`` is eq. (1.9), and (2) a long forced run of the time-domain solver: the
difference of a run with a sinusoidal pitch and one without, fitted by sinusoids at ``ω + mΩ``
after the transients have decayed.
"""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest

from coaxflow import analysis as an
from coaxflow.analysis.harmonic_response import _Rows, _solve
from coaxflow.config import load_config, parse_config
from coaxflow.inputs import Sinusoid, WithFixed
from coaxflow.models import build_model
from coaxflow.solvers import solve

FINITE = "examples/finite_blade.toml"


def _root():
    from pathlib import Path

    return Path(__file__).resolve().parent.parent


def test_constant_coefficients_give_the_transfer_function_and_no_sidebands():
    cfg = parse_config({"model": {"kind": "infinite-blade", "states": 3, "spacing": 0.5}, "trim": {"C_T": 0.01},
                       "output": {"r": [0.3, 0.8], "psi_deg": [0.0]}})
    system = build_model(cfg).system()
    assert not system.is_periodic
    coords, rows = an.response.row_selection(system, "V_L", None)
    ref = an.transfer_function(system, 1j * np.array([0.2, 2.5]), input="theta_U", output="V_L")
    for k, w in enumerate((0.2, 2.5)):
        Y = _solve(system, _Rows(system, "V_L", rows, 2.0 * math.pi), 0, w, 2.0 * math.pi, 4)
        np.testing.assert_allclose(Y[4], ref[k], rtol=1e-11, atol=1e-14)
        assert np.max(np.abs(np.delete(Y, 4, axis=0))) < 1e-14 * np.max(np.abs(ref[k]))


FORWARD = {"kind": "finite-blade", "blades": 3, "harmonics": 4, "states": 2, "spacing": 0.25, "advance_ratio": 0.2,
           "flapping": True, "lock_number": 5.0, "p_squared": 1.08}  # skewed wake (χ = 63°), issue 22


@functools.lru_cache(maxsize=None)
def _system(case: str):
    if case == "example":
        return build_model(load_config(_root() / FINITE, time_steps=False)).system()
    cfg = parse_config({"model": FORWARD, "trim": {"mode": "pitch", "theta_U": 0.1, "theta_L": 0.1}}, time_steps=False)
    return build_model(cfg).system()


@pytest.fixture(scope="module")
def finite_system():
    return _system("example")


def _forced_components(system, output, w, freqs, *, t_end=110.0, window=40.0, amp=1e-3):
    """The output's components at ``freqs`` per unit pitch (θ_U) amplitude, from two fast runs."""
    Tp = system.dynamics_period
    dt = Tp / 40
    n = int(round(t_end / dt))
    fixed = tuple(system.fixed_values)
    ys = []
    for a in (amp, 0.0):
        inp = WithFixed(Sinusoid(mean=(0.1, 0.12), amplitude=(a, 0.0), frequency=w), fixed)
        tr = solve(system, inputs=inp, terminal=np.zeros(system.n_costates), method="fast", dt=dt, t_end=n * dt)
        ys.append(tr.output(system, output))
    y = (ys[0] - ys[1]) / amp
    sel = tr.t > tr.t[-1] - window
    t = tr.t[sel]
    M = np.hstack([np.sin(np.outer(t, freqs)), np.cos(np.outer(t, freqs))])
    coef, *_ = np.linalg.lstsq(M, y[sel], rcond=None)
    resid = float(np.max(np.abs(y[sel] - M @ coef)))
    nf = len(freqs)
    return coef[:nf] + 1j * coef[nf:], resid, float(np.max(np.abs(y[sel])))


@pytest.mark.parametrize(
    "case, output, w, sidebands, base, nonzero",
    [
        ("example", "V_L", 0.3, 3, 3.0, (-3, -2, -1, 0, 1, 2, 3)),  # fixed-frame velocity: blade passage Ω = 3/rev
        ("example", "b_L", 0.7, 7, 1.0, (-6, 0, 6)),  # one blade in its rotating frame: harmonics of 1/rev, only 0 and ±6 excited
        ("forward", "V_L", 0.5, 5, 3.0, tuple(range(-5, 6))),  # μ = 0.2, skewed wake
    ],
)
def test_harmonic_transfer_function_matches_a_long_forced_run(case, output, w, sidebands, base, nonzero):
    system = _system(case)
    h = an.harmonic_response(system, input="theta_U", output=output, freq=[w], sidebands=sidebands)
    assert h.base == pytest.approx(base, rel=1e-12)
    assert h.sidebands == tuple(range(-sidebands, sidebands + 1))
    assert h.truncation_change < 1e-9
    fit, resid, ymax = _forced_components(system, output, w, w + np.array(h.sidebands) * h.base)
    assert resid < 1e-4 * ymax  # the fitted sinusoids are the whole steady response
    T = h.response[0]  # (sidebands, rows)
    scale = float(np.max(np.abs(T)))
    assert np.max(np.abs(T - fit)) < 2e-4 * scale, np.max(np.abs(T - fit)) / scale
    big = {m for j, m in enumerate(h.sidebands) if np.max(np.abs(T[j])) > 5e-5 * scale}
    assert big == set(nonzero)


def test_cli_response_of_a_periodic_system(tmp_path):
    from typer.testing import CliRunner

    from coaxflow.cli import app

    cfg = _root() / FINITE
    fig = tmp_path / "htf.png"
    args = ["response", str(cfg), "--input", "theta_U", "--output", "V_L@r=0.7,psi=0", "--freq-range", "0.1", "1", "--points", "3",
            "--sidebands", "2", "--json", "--plot", str(fig)]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    np.testing.assert_allclose(out["freq"], [0.1, math.sqrt(0.1), 1.0], rtol=1e-12)
    assert [s["m"] for s in out["sidebands"]] == [-2, -1, 0, 1, 2] and out["base_frequency"] == pytest.approx(3.0)
    assert out["gain_units"] == "(V/ΩR) per rad"
    ref = an.harmonic_response(load_config(cfg, time_steps=False), input="theta_U", output="V_L@r=0.7,psi=0", freq=out["freq"], sidebands=2)
    for j, s in enumerate(out["sidebands"]):
        np.testing.assert_allclose(s["rows"][0]["gain"], ref.gain[:, j, 0], rtol=1e-12)
        np.testing.assert_allclose(s["output_freq"], np.array(out["freq"]) + s["m"] * 3.0, rtol=1e-12)
    assert fig.stat().st_size > 1000
    text = CliRunner().invoke(app, ["response", str(cfg), "--input", "theta_L", "--output", "V_L@r=0.7,psi=0", "--freq", "0.5"])
    assert text.exit_code == 0 and "harmonic transfer function" in text.stdout and "ω + mΩ" in text.stdout


@pytest.mark.parametrize(
    "args, field",
    [
        (["--freq-range", "0.1", "-5"], "--freq-range"),
        (["--freq-range", "0", "1"], "--freq-range"),
        (["--freq-range", "1", "x"], "--freq-range"),
        (["--freq-range", "0.1", "1", "--freq", "2"], "--freq-range"),
        (["--freq-range", "0.1", "1", "--points", "1"], "--points"),
        (["--freq", "1", "--sidebands", "17"], "--sidebands"),
        (["--freq", "1", "--sidebands", "-1"], "--sidebands"),
    ],
)
def test_cli_response_range_options_exit_2(tmp_path, monkeypatch, args, field):
    from typer.testing import CliRunner

    from coaxflow.cli import app

    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["response", str(_root() / FINITE), "--input", "theta_U", "--output", "V_L", *args])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"coaxflow: error: {field}"), res.stderr
    assert list(tmp_path.iterdir()) == []


def test_harmonic_response_refuses_what_it_cannot_do(finite_system):
    cfg = parse_config({"model": {"kind": "infinite-blade", "states": 2}, "trim": {"C_T": 0.01}})
    with pytest.raises(an.AnalysisInputError, match="constant coefficients"):
        an.harmonic_response(cfg, input="theta_U", output="V_L", freq=[1.0])
    with pytest.raises(an.AnalysisInputError, match="^--sidebands"):
        an.harmonic_response(finite_system, input="theta_U", output="V_L", freq=[1.0], sidebands=40)
    with pytest.raises(an.AnalysisInputError, match="^--output: unknown output"):
        an.harmonic_response(finite_system, input="theta_U", output="V_Q", freq=[1.0])
