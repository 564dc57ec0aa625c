"""The ``fast`` set-up of periodic systems (issue 25): the step moments by Gauss–Legendre
collocation and the factored kink windows against the implementations they replaced, which stay
beside them as references (``step_moments_periodic_ivp``: the variational equations by DOP853 at
rtol 1e-13 with a Python right-hand side; ``WindowQuadrature.kink_windows_reference``: one matrix
exponential per Gauss node and window).

Measured when this was written (finite-blade Q = 3, M = 6, N = 2, μ = 0.2, flapping, dt = T/40):
every block of the plan within 3e-14 of the old one relative to the block's largest entry, but
the sub-step blocks of the step that holds d̄ (``O_SPX``, ``O_SPK``: a step of 1.4 % of h there,
entries ≤ 1e-6) and of 2d̄ (``O_SPX2``, ≤ 1e-10), where the old integration lost digits
(it evaluated the polynomial holds at (τ − t0)/h with t0 ≈ 10 ≫ L, and its absolute tolerance is
1e-15): 9e-12 of those blocks, 1e-17 of the transition they are added to.  The collocation agrees
with a finer one (24 nodes, four times the pieces) to 6e-15 in every block.
"""

import warnings

import numpy as np
import pytest

from coaxflow.inputs import Step, WithFixed
from coaxflow.models.finite import FiniteBladeCoaxial
from coaxflow.models.infinite import InfiniteBladeCoaxial
from coaxflow.models.poc import Flapping
from coaxflow.solvers import _fast_moments as fm
from coaxflow.solvers import _fast_plan as fp
from coaxflow.solvers import _fast_window as fw
from coaxflow.solvers.fast import build_plan, fast_trajectory

FLAP = Flapping(lock_number=5.0, p_squared=1.08)
#: The blocks of a sub-step (the steps that hold d̄ and 2d̄ when the delay is fractional).
SUB_STEP = ("O_SPX", "O_SPK", "O_SPX2")


def _finite(blades=2, harmonics=2, states=1, mu=0.1, flapping=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # conditioning warnings of the bases
        return FiniteBladeCoaxial(blades=blades, harmonics=harmonics, states=states, spacing=0.5, climb=0.1,
                                  advance_ratio=mu, flapping=flapping).system()  # fmt: skip


@pytest.fixture(scope="module")
def periodic():
    """A periodic system with a fractional delay (μ = 0.1: harmonics of A up to 2Q) and its step."""
    s = _finite(flapping=FLAP)
    return s, s.dynamics_period / 24


def _cache(system, delta_T=None):
    dcols = fp.delayed_columns(system)
    delta_T = np.linspace(0.5, 1.5, system.n_costates) if delta_T is None else delta_T
    return fp._periodic_blocks(system, dcols, delta_T)


def _blocks(h):
    herm = [fm.HERMITE[0], h * fm.HERMITE[1], fm.HERMITE[2], h * fm.HERMITE[3]]
    mono = [np.eye(4)[q] for q in range(4)]
    return [("Ad", p) for p in herm] + [("E", p) for p in herm] + [("B", p) for p in mono] + [("T", mono[0])]


def _rel(a, b):
    scale = np.max(np.abs(b))
    return np.max(np.abs(a - b)) / scale if scale > 0 else np.max(np.abs(a))


def test_step_moments_match_the_dop853_reference(periodic):
    s, h = periodic
    cache = _cache(s)
    worst = 0.0
    for t0, L in ((0.0, h), (5 * h, h), (17 * h, h), (0.0, 0.3 * h)):
        Phi, mats = fm.step_moments_periodic(s.n_states, t0, L, h, _blocks(h), cache)
        Phi0, mats0 = fm.step_moments_periodic_ivp(s.n_states, t0, L, h, _blocks(h), cache)
        worst = max(worst, _rel(Phi, Phi0), *(_rel(a, b) for a, b in zip(mats, mats0)))
    assert worst < 1e-12, worst


def test_step_moments_converge_in_the_collocation(periodic, monkeypatch):
    """16 nodes against 24 nodes on four times as many pieces, and a step cut into pieces by a
    small ``RHO_MAX`` against the same step in one piece: round-off apart."""
    s, h = periodic
    cache = _cache(s)
    t0 = 2.0 * s.delay  # a sub-step far from t = 0, as the plan's step that holds 2d̄
    Phi, mats = fm.step_moments_periodic(s.n_states, t0, 0.02 * h, h, _blocks(h), cache)
    Phi_h, mats_h = fm.step_moments_periodic(s.n_states, 3 * h, h, h, _blocks(h), cache)
    monkeypatch.setattr(fm, "COLLOCATION_NODES", 24)
    monkeypatch.setattr(fm, "RHO_MAX", 0.05)
    Phi2, mats2 = fm.step_moments_periodic(s.n_states, t0, 0.02 * h, h, _blocks(h), cache)
    Phi2_h, mats2_h = fm.step_moments_periodic(s.n_states, 3 * h, h, h, _blocks(h), cache)
    for a, b in [(Phi, Phi2), (Phi_h, Phi2_h), *zip(mats, mats2), *zip(mats_h, mats2_h)]:
        assert _rel(a, b) < 2e-14


def test_collocation_rule_integrates_polynomials_exactly():
    c, b, R = fm._collocation_rule(16)
    for k in range(16):  # ∫_{c_i}^1 s^k ds from the nodal values of s^k
        np.testing.assert_allclose(R @ c**k, (1.0 - c ** (k + 1)) / (k + 1), rtol=0, atol=4e-16)
    assert abs(b.sum() - 1.0) < 1e-15


def test_a_step_that_cannot_converge_is_reported(periodic, monkeypatch):
    s, h = periodic
    monkeypatch.setattr(fm, "MAX_SWEEPS", 2)
    with pytest.raises(ArithmeticError, match="did not converge"):
        fm.step_moments_periodic(s.n_states, 0.0, h, h, _blocks(h), _cache(s))


@pytest.mark.parametrize("name", ["infinite-blade, fractional delay", "finite-blade, periodic"])
def test_kink_windows_match_the_reference(name):
    if name.startswith("infinite"):
        s, dt = InfiniteBladeCoaxial(states=4, spacing=0.2315).system(), 0.05
    else:
        s = _finite(flapping=FLAP)
        dt = s.dynamics_period / 24
    grid = fp.step_grid(s.delay, dt, s.dynamics_period)
    assert grid.phi > 0.0
    w = s.window
    quad = fw.WindowQuadrature.build(w.generator, w.forcing, grid, s.delay, modal=False)
    lo, hi = grid.N + 1, 2 * grid.N + 6
    new, old = quad.kink_windows(lo, hi), quad.kink_windows_reference(lo, hi)
    assert new.shape == old.shape and np.max(np.abs(old)) > 0
    assert _rel(new, old) < 1e-13


def _reference_plan(system, dt, delta_T, monkeypatch):
    """The plan as built before issue 25: DOP853 step moments and one exponential per node."""
    with monkeypatch.context() as m:
        m.setattr(fp, "step_moments_periodic", fm.step_moments_periodic_ivp)
        m.setattr(fw.WindowQuadrature, "kink_windows", fw.WindowQuadrature.kink_windows_reference)
        return build_plan(system, dt, delta_T)


def test_plan_operators_and_trajectory_match_the_reference_plan(periodic, monkeypatch):
    s, dt = periodic
    delta_T = np.zeros(s.n_costates)
    new, old = build_plan(s, dt, delta_T), _reference_plan(s, dt, delta_T, monkeypatch)
    np.testing.assert_array_equal(new.I, old.I)
    transition = np.max(np.abs(old.F[old.blocks["O_PHIA"]]))
    for name, sl in old.blocks.items():
        a, b = new.F[sl], old.F[sl]
        if not b.size:
            continue
        if name in SUB_STEP:  # entries ≤ 1e-4 here: against the transition they are added to
            assert np.max(np.abs(a - b)) <= 1e-12 * transition, name
        else:
            assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), name
    pitch = Step((0.16, 0.16))
    u = (WithFixed(pitch, tuple(s.fixed_values)) if s.fixed_inputs else pitch)(dt * np.arange(301))
    a, b = fast_trajectory(new, u), fast_trajectory(old, u)
    assert np.max(np.abs(b.x)) > 0.01 and _rel(a.x, b.x) < 1e-12 and _rel(a.costate, b.costate) < 1e-12


def test_the_plan_is_built_on_one_blas_thread(periodic, monkeypatch):
    seen = []
    real = fm.step_moments_periodic

    def spy(*args, **kwargs):
        from threadpoolctl import threadpool_info

        seen.append({d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas"})
        return real(*args, **kwargs)

    monkeypatch.setattr(fp, "step_moments_periodic", spy)
    s, dt = periodic
    build_plan(s, dt, np.zeros(s.n_costates))
    assert seen and all(threads <= {1} for threads in seen)
