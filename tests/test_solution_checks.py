"""A check that replaces tests/test_solution.py's ``|V_L| < 0.5`` for a run whose V_L is 0.16 (issue 15).

The stiff case (N = 20, d = 1, dt = 0.05, where RK4 is unstable) run with ``fast`` must settle on
the steady state that the steady equations give without any time marching (App. D, checked
against the printed equations in tests/models/test_infinite_oracle.py), and approach it without
overshoot.  Measured at t = 200 (the slowest mode decays as e^{−0.038 t}): 3.6e-6 relative at the
stations r = 0.6, 0.7, 0.8; largest |V_L| over the run 0.99999989 of the steady one.
"""

import warnings

import numpy as np

from coaxflow.inputs import Step
from coaxflow.matrices import IllConditionedBasisWarning
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.solvers import solve
from coaxflow.trim import pitch_for_loads


class _Trim:
    C_T = 0.01


def test_fast_settles_the_stiff_twenty_state_run_on_the_steady_state():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedBasisWarning)  # cond(M) ≈ 3.4e11 at N = 20
        m = InfiniteBladeCoaxial(states=20, spacing=1.0)
        system = m.system()
        tr = pitch_for_loads(system, m.load_targets(_Trim))
    run = solve(system, inputs=Step(tuple(tr.pitch)), terminal=tr.steady.terminal, method="fast", dt=0.05, t_end=200.0)
    v = run.output(system, "V_L")
    steady = tr.steady.output(system, "V_L")
    assert np.all(np.isfinite(v))
    assert np.abs(v[-1] - steady).max() < 5.4e-6 * np.abs(steady).max()  # 1.5 × measured 3.6e-6
    assert np.abs(v).max() < 1.01 * np.abs(steady).max()  # no overshoot (measured 0.99999989)
