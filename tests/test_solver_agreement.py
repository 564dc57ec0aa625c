"""Every solver against the reference ``march`` on multi-state models (issue 15).

Scalar problems (tests/test_solvers.py) cannot see the order of non-commuting factors (the
kernel e^{−Λ(d̄−s)}K of the co-state window, Λ and K in the propagators): here the systems have
several co-states.  Two cases: the infinite-blade model with flapping (4 states per rotor,
constant coefficients) and the finite-blade model with periodic coefficients (Q = 3, M = 3,
N = 2, flapping: 40 states, 14 co-states).  Each run crosses d̄ (the lower rotor's delayed terms
switch on), and each solver is held to its own order: the error falls by 2^order when dt halves,
and it stays below the measured error with a margin of 1.5 (docs/testing.md).

The reference's own error is far below the tolerances: march against march at half the step,
1.6e-9 (infinite blades, dt = 0.0125) and 6.9e-8 (finite blades, T/80), relative in V_L.
"""

import numpy as np
import pytest

from coaxflow.inputs import Step, WithFixed
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping
from coaxflow.solvers import SOLVERS, solve
from coaxflow.trim import pitch_for_loads

FLAP = Flapping(lock_number=6.2, p_squared=1.15)

#: Measured relative errors against march (max over the run; coarse step, fine step); the bounds
#: are 1.5 × these.  Fast's fine-step errors in x and V_U on the infinite-blade case are within a
#: few times the reference's own error, so only V_L and c are held to the order there.
MEASURED = {
    ("infinite", "convolution"): {"V_L": (2.17e-4, 5.43e-5), "V_U": (1.02e-5, 2.58e-6), "x": (6.29e-5, 1.60e-5), "c": (3.44e-3, 8.59e-4)},
    ("infinite", "fast"): {"V_L": (9.82e-7, 5.50e-8), "V_U": (1.84e-8, 2.31e-9), "x": (1.12e-7, 1.27e-8), "c": (8.56e-6, 6.07e-7)},
    ("periodic", "convolution"): {"V_L": (2.74e-3, 7.12e-4), "V_U": (2.90e-4, 7.35e-5), "x": (7.34e-4, 1.87e-4), "c": (1.05e-2, 2.59e-3)},
    ("periodic", "fast"): {"V_L": (8.84e-5, 6.42e-6), "V_U": (4.68e-6, 2.50e-7), "x": (1.44e-5, 6.93e-7), "c": (2.59e-4, 1.77e-5)},
}


class _Trim:
    C_T = 0.01


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.fixture(scope="module")
def infinite():
    m = InfiniteBladeCoaxial(states=4, sigma=0.09, lift_slope=5.9, freestream=0.13, spacing=0.3, flapping=FLAP)
    s = m.system()
    tr = pitch_for_loads(s, m.load_targets(_Trim))
    assert s.delay == pytest.approx(2.3077, abs=1e-4)  # t_end = 4 crosses d̄

    def run(method, dt):
        return solve(s, inputs=Step(tuple(tr.pitch)), terminal=tr.steady.terminal, method=method, dt=dt, t_end=4.0)

    steps = {"convolution": (0.05, 0.025), "fast": (0.1, 0.05)}  # fast's error at 0.025 is the reference's
    return s, run, run("march", 0.0125), steps, 0.0125


@pytest.fixture(scope="module")
def periodic():
    m = FiniteBladeCoaxial(blades=3, harmonics=3, states=2, sigma=0.09, lift_slope=5.9, freestream=0.13, climb=0.05,
                           spacing=0.3, flapping=FLAP)  # fmt: skip
    s = m.system()
    assert s.is_periodic and s.n_costates == 14
    T = s.dynamics_period

    def run(method, dt):
        inputs = WithFixed(Step((0.16, 0.18)), (0.05,))
        return solve(s, inputs=inputs, terminal=np.zeros(s.n_costates), method=method, dt=dt, t_end=4 * T)

    return s, run, run("march", T / 80), {"convolution": (T / 20, T / 40), "fast": (T / 20, T / 40)}, T / 80


def test_every_solver_has_an_agreement_check():
    checked = {name for _, name in MEASURED} | {"march"}
    assert checked == {k for k, v in SOLVERS.items() if not v.needs_closed_form}


@pytest.mark.parametrize("case", ["infinite", "periodic"])
@pytest.mark.parametrize("method", ["convolution", "fast"])
def test_solver_agrees_with_march_at_its_own_order(case, method, request):
    s, run, ref, steps, ref_dt = request.getfixturevalue(case)
    order = SOLVERS[method].order
    errs = []
    for dt in steps[method]:
        tr = run(method, dt)
        stride = round(dt / ref_dt)
        errs.append({name: _rel(tr.output(s, name), ref.output(s, name)[::stride]) for name in ("V_L", "V_U")}
                    | {"x": _rel(tr.x, ref.x[::stride]), "c": _rel(tr.costate, ref.costate[::stride])})  # fmt: skip
    measured = MEASURED[(case, method)]
    for name, (coarse, fine) in measured.items():
        assert errs[0][name] < 1.5 * coarse and errs[1][name] < 1.5 * fine, (name, errs)
    for name in ("V_L", "c") if (case, method) == ("infinite", "fast") else measured:
        ratio = errs[0][name] / errs[1][name]  # the solver's own order
        assert 2.0 ** (order - 0.5) < ratio < 2.0 ** (order + 0.5), (name, ratio, errs)
