"""Longer studies, run on demand: ``python -m pytest -m slow``."""

import json

import numpy as np
import pytest

from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping
from coaxflow.solvers.fast import build_plan, fast_trajectory
from coaxflow.studies import STUDIES
from coaxflow.trim import pitch_for_loads

pytestmark = pytest.mark.slow


class _Trim:
    C_T = 0.01


def test_full_chapter4_study(tmp_path):
    written = STUDIES["chapter4"](tmp_path)
    assert len([p for p in written if p.suffix == ".png"]) == 73  # Figs. 4-2 … 4-74
    summary = json.loads((tmp_path / "chapter4_summary.json").read_text())
    for d, reported in (("2", 1.92), ("5", 1.99), ("10", 2.0)):  # Fig. 4-35, §4.2.3
        assert all(abs(x - reported) < 0.015 for x in summary["fig4_35"]["at"][d])


def test_million_steps_of_the_ten_state_model_stay_bounded_and_do_not_drift():
    m = InfiniteBladeCoaxial(states=10, spacing=1.0, flapping=Flapping(5.0, 1.08))
    s = m.system()
    tr = pitch_for_loads(s, m.load_targets(_Trim))
    plan = build_plan(s, 0.05, tr.steady.terminal)
    n = 1_000_000
    u = np.tile(tr.pitch, (n + 1, 1))
    long = fast_trajectory(plan, u)
    short = fast_trajectory(plan, u[:4001])
    np.testing.assert_array_equal(long.x[:3997], short.x[:3997])  # same operations, bit for bit
    assert np.all(np.isfinite(long.x))
    # the peak is the start-up transient, reached within the short run; later there is no growth
    assert np.max(np.abs(long.x)) == np.max(np.abs(short.x))
    # after t = 1000 the distance to the steady state sits at round-off (measured 1.8e-13) for the
    # remaining 9.8·10⁵ steps: no drift from the window
    late = np.abs(long.x[20000:] - tr.steady.x).max(axis=1)
    assert late.max() < 1e-12
    np.testing.assert_allclose(long.x[-1], tr.steady.x, rtol=1e-9, atol=1e-12)  # t = 5·10⁴
    np.testing.assert_allclose(long.costate[-1], tr.steady.costate, rtol=1e-9, atol=1e-12)
