"""Forward flight through the solvers and every entry point (issue 22).

* ``fast`` against ``march`` on a skewed coaxial run at 80 steps per blade period (the skewed
  generator has complex modes: the plan's window takes them in modal form);
* the periodic steady state by harmonic balance against a long run from its terminal co-state;
* ``stability``, ``response``, the stepper and the FMU accept a forward-flight configuration.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from coaxflow.config import parse_config
from coaxflow.inputs import Step, WithFixed
from coaxflow.models import FiniteBladeCoaxial, Flapping
from coaxflow.solvers import solve
from coaxflow.trim import periodic_steady_state
from tests.reference import assert_stepper_matches_run, last_period_distance

FLAP = Flapping(5.0, 1.08)
T3 = 2.0 * math.pi / 3.0


def _skewed(**kw):
    base = dict(blades=3, harmonics=1, states=1, spacing=0.25, freestream=0.1, advance_ratio=0.2, flapping=FLAP)
    return FiniteBladeCoaxial(**(base | kw))


@pytest.fixture(scope="module")
def skewed_system():
    m = _skewed()
    return m, m.system()


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_the_skewed_generator_has_complex_modes(skewed_system):
    """The reason the plan's modal path is not taken: skew couples the cosine and sine partitions."""
    _, s = skewed_system
    mu = np.linalg.eigvals(s.window.generator)
    assert np.abs(mu.imag).max() > 1e-3 * np.abs(mu).max()
    assert mu.real.min() > 0  # stable in reverse time


def test_fast_matches_march_in_forward_flight(skewed_system):
    """μ = 0.2 (χ = 63°), Q = 3, M = 1, flapping, 80 steps per blade period over two periods:
    measured 4.7e-7 (V_U) and 6.0e-7 (V_L) relative; the issue's bound is 1e-6.  The Q = 3, M = 6
    case is the slow test below."""
    _, s = skewed_system
    u = WithFixed(Step((0.1, 0.12)), tuple(s.fixed_values))
    zero = np.zeros(s.n_costates)
    runs = {m: solve(s, inputs=u, terminal=zero, method=m, dt=T3 / 80, t_end=2 * T3) for m in ("fast", "march")}
    for X in ("U", "L"):
        assert _rel(runs["fast"].output(s, f"V_{X}"), runs["march"].output(s, f"V_{X}")) <= 1e-6


@pytest.mark.slow
def test_fast_matches_march_in_forward_flight_at_six_harmonics():
    """The issue's case: μ = 0.2, Q = 3, M = 6, N = 2 with flapping, ``fast`` at 80 steps per blade
    period over three periods.  Its coefficients reach harmonic 28, and at 80 steps ``march`` (RK4)
    itself errs by 1.2e-6 (V_U) and 6.5e-6 (V_L) against ``march`` at 320 steps (measured), so the
    reference is ``march`` at 160 steps (3.7e-8 and 3.3e-8 from the 320-step run); bound 1e-6."""
    m = _skewed(harmonics=6, states=2)
    s = m.system()
    u = WithFixed(Step((0.1, 0.12)), tuple(s.fixed_values))
    zero = np.zeros(s.n_costates)
    fast = solve(s, inputs=u, terminal=zero, method="fast", dt=T3 / 80, t_end=3 * T3)
    ref = solve(s, inputs=u, terminal=zero, method="march", dt=T3 / 160, t_end=3 * T3)
    for X in ("U", "L"):
        assert _rel(fast.output(s, f"V_{X}"), ref.output(s, f"V_{X}")[::2]) <= 1e-6


def test_periodic_steady_state_is_the_long_run_in_forward_flight(skewed_system):
    """A run started with the harmonic balance's terminal co-state settles on its periodic state:
    after 40 blade periods at 80 steps per period the last period differs by the transient and
    fast's discretisation (measured 1.1e-6 in x and 4.2e-7 in the co-state, relative; bounds 2e-5
    and 2e-6)."""
    _, s = skewed_system
    err_x, err_c, ps, t = last_period_distance(s, (0.1, 0.12), periods=40)
    assert err_x < 2e-5 and err_c < 2e-6, (err_x, err_c)
    # the check tells the skewed coupling apart: the printed-terms model settles elsewhere
    off = FiniteBladeCoaxial(**{**_skewed().__dict__, "skew": "off"})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s_off = off.system()
    ps_off = periodic_steady_state(s_off, s_off.full_input((0.1, 0.12)))
    assert np.abs(ps_off.x - ps.x).max() > 100 * max(err_x, 1e-8) * np.abs(ps.x).max()


_CFG = {"model": {"kind": "finite-blade", "blades": 3, "harmonics": 1, "states": 1, "spacing": 0.25, "advance_ratio": 0.2,
                  "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
        "trim": {"mode": "pitch", "theta_U": 0.1, "theta_L": 0.12},
        "solver": {"dt": T3 / 40, "t_end": 4 * T3}}  # fmt: skip


def test_stability_run_and_the_stepper_accept_forward_flight():
    """The stepper's compiled steps are the run's (same plan, same terminal co-state) on a skewed case."""
    from coaxflow.analysis import stability

    cfg = parse_config(_CFG)
    st = stability(cfg)
    assert st.stable and st.abscissa < 0
    assert_stepper_matches_run(cfg, (0.1, 0.12))  # the stability check once, above


def test_the_fmu_builds_for_forward_flight(tmp_path):
    from coaxflow.fmu import build_fmu

    path = build_fmu(parse_config(_CFG), tmp_path / "ff.fmu")
    assert path.exists() and path.stat().st_size > 0
