"""Chapter 4 infinite-blade model: steady states, spacing limits, potential flow, adjoint theorem."""

import math
import warnings

import numpy as np
import pytest

from coaxflow.inputs import Step
from coaxflow.matrices import IllConditionedBasisWarning
from coaxflow.models.infinite import InfiniteBladeCoaxial, Stations
from coaxflow.models.poc import Flapping, PocCoaxialRotor
from coaxflow.solvers import solve
from coaxflow.system import steady_state
from coaxflow.trim import pitch_for_loads


class _Trim:
    C_T = 0.01


def _trimmed(**kw):
    m = InfiniteBladeCoaxial(**kw)
    s = m.system()
    return m, s, pitch_for_loads(s, m.load_targets(_Trim))


@pytest.mark.parametrize("N", [1, 2, 6, 10])
@pytest.mark.parametrize("d", [0.2, 1.0])
def test_steady_state_first_odd_states_and_even_states(N, d):
    m, s, tr = _trimmed(states=N, spacing=d)
    target = math.sqrt(3) / 4 * 0.01 / 0.1  # §4.1.4, D.35: (√3/4) C_T / v
    i = m.first_pressure_state
    assert tr.steady.x[i] == pytest.approx(target, rel=1e-12)
    assert tr.steady.x[N + i] == pytest.approx(target, rel=1e-12)
    assert tr.steady.terminal[i] == pytest.approx(target, rel=1e-12)
    even = ~m.basis.pressure_mask
    assert np.all(np.abs(tr.steady.x[:N][even]) < 1e-13)  # mass-source states → 0 (§4.2.1)
    assert np.all(np.abs(tr.steady.x[N:2 * N][even]) < 1e-13)
    assert np.all(np.abs(tr.steady.terminal[even]) < 1e-13)


def test_time_marched_run_settles_onto_the_steady_solution():
    m, s, tr = _trimmed(states=4, spacing=0.2)
    ss = tr.steady
    traj = solve(s, inputs=Step(tuple(tr.pitch)), terminal=ss.terminal, method="march", dt=0.05, t_end=60.0)
    # measured at t = 60: 8.9e-7 absolute (2e-5 relative): the slowest mode decays as e^{−0.18 t}
    assert np.max(np.abs(traj.x[-1] - ss.x)) < 1e-4 * np.max(np.abs(ss.x))
    assert np.max(np.abs(traj.output(s, "V_L")[-1] - ss.output(s, "V_L"))) < 1e-4 * np.max(np.abs(ss.output(s, "V_L")))


def test_steady_velocity_vanishes_at_the_tip():
    # §4.2.2: odd P̄ₙ⁰ vanish at ν = 0 (r̄ = 1) and the even (mass-source) states are zero in steady state
    m, s, tr = _trimmed(states=10, spacing=1.0, stations=Stations(r=(1.0,)))
    for name in ("V_UU", "V_LL"):  # self-induced; V_UL (the other rotor's field) does not vanish there
        assert abs(tr.steady.output(s, name)[0]) < 1e-13


def test_close_rotors_see_nearly_the_same_velocity():
    # d → 0: [C] → [B] and V_U → V_L (eqs. 4.69-4.73)
    st = Stations(r=(0.3, 0.5, 0.6, 0.7, 0.8))
    m, s, tr = _trimmed(states=10, spacing=0.01, stations=st)
    vu, vl = tr.steady.output(s, "V_U"), tr.steady.output(s, "V_L")
    assert np.max(np.abs(vu - vl)) < 0.03 * np.max(np.abs(vu))  # measured 2.5 % (C − B ~ √d)
    m2, s2, tr2 = _trimmed(states=10, spacing=1.0, stations=st)
    gap = np.max(np.abs(tr2.steady.output(s2, "V_U") - tr2.steady.output(s2, "V_L")))
    assert gap > 10 * np.max(np.abs(vu - vl))


@pytest.mark.parametrize("d, reported", [(2.0, 1.92), (5.0, 1.99), (10.0, 2.0)])
def test_ratio_of_lower_to_upper_induced_velocity_approaches_two(d, reported):
    # Fig. 4-35 at r = 0.6, 0.7, 0.8 with 10 states; momentum theory's doubling (4.74-4.76)
    m, s, tr = _trimmed(states=10, spacing=d, stations=Stations(r=(0.6, 0.7, 0.8)))
    ratio = tr.steady.output(s, "V_LU") / tr.steady.output(s, "V_UU")
    assert np.all(np.abs(ratio - reported) < 0.015), ratio


def test_far_lower_rotor_does_not_reach_the_upper_rotor():
    m, s, tr = _trimmed(states=10, spacing=50.0)
    # C decays like d^−(n+1): measured V_UL/V_UU = 1.8e-4 at d = 50
    assert np.max(np.abs(tr.steady.output(s, "V_UL"))) < 1e-3 * np.max(np.abs(tr.steady.output(s, "V_UU")))


@pytest.mark.parametrize("d", [0.1, 0.5, 1.0, 3.0])
def test_potential_flow_on_the_axis_with_one_pressure_state(d):
    # Below the upper disk by the adjoint theorem: V(z)/V(0) = 2 − Q̄₁⁰(iz) = 1 + z·arccot z;
    # above the lower disk: V(z)/V(0) = Q̄₁⁰(iz) = 1 − z·arccot z (shared/ERRATA.md, checks).
    m, s, tr = _trimmed(states=1, spacing=d, stations=Stations(r=(0.0,)))
    out = {k: tr.steady.output(s, k)[0] for k in ("V_UU", "V_LU", "V_UL", "V_LL")}
    arccot = math.atan(1.0 / d)
    assert out["V_LU"] / out["V_UU"] == pytest.approx(1.0 + d * arccot, rel=1e-12)
    assert out["V_UL"] / out["V_LL"] == pytest.approx(1.0 - d * arccot, rel=1e-12)


def _terminal_dependence(N, d):
    st = Stations(r=tuple(np.linspace(0.0, 0.95, 20)))
    m, s, tr = _trimmed(states=N, spacing=d, stations=st)
    a = steady_state(s, tr.pitch, terminal="steady").output(s, "V_L")
    b = steady_state(s, tr.pitch, terminal="zero").output(s, "V_L")
    return np.max(np.abs(a - b)) / np.max(np.abs(a))


@pytest.mark.parametrize("d", [0.2, 1.0])
def test_adjoint_theorem_terminal_dependence_shrinks_with_states(d):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedBasisWarning)  # N = 20: cond(M) ≈ 3e11
        dep = [_terminal_dependence(N, d) for N in (2, 4, 6, 10, 20)]
    # measured (d = 0.2): 3.8e-2, 1.7e-2, 4.6e-3, 4.2e-3, 9.9e-5; (d = 1): 2.2e-2 … 1.4e-4
    assert dep[-1] < 2e-4
    assert dep[-1] < dep[0] / 100
    assert all(b <= a * 1.05 for a, b in zip(dep, dep[1:])), dep


def test_adjoint_theorem_transient_difference_is_small_and_shrinks():
    diffs = []
    for N in (2, 6):
        m, s, tr = _trimmed(states=N, spacing=0.2)
        runs = []
        for terminal in ("zero", "steady"):
            dT = steady_state(s, tr.pitch, terminal="steady").terminal if terminal == "steady" else np.zeros(N)
            runs.append(solve(s, inputs=Step(tuple(tr.pitch)), terminal=dT, method="convolution", dt=0.05, t_end=10.0))
        vl = [r.output(s, "V_L") for r in runs]
        diffs.append(np.max(np.abs(vl[0] - vl[1])) / np.max(np.abs(vl[1])))
    assert diffs[1] < diffs[0] < 0.05, diffs


def test_steady_solution_converges_in_the_number_of_states():
    """Pitch converges fast; the disk-averaged velocity converges monotonically; point values
    oscillate with N (measured at r = 0.7: 0.066, 0.080, 0.060, 0.055, 0.067 for N = 2..10)."""
    r = np.linspace(0.0, 0.98, 50)
    pitch, mean_vu = {}, {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedBasisWarning)
        for N in (2, 4, 6, 10, 16, 20):
            m, s, tr = _trimmed(states=N, spacing=1.0, stations=Stations(r=tuple(r)))
            pitch[N] = tr.pitch
            mean_vu[N] = 2.0 * np.trapezoid(tr.steady.output(s, "V_U") * r, r)  # ∫ V 2r dr
    assert np.max(np.abs(pitch[10] - pitch[20])) < 1e-8  # rad; measured 5.7e-10
    assert np.max(np.abs(pitch[2] - pitch[20])) > 1e-3
    seq = np.array([mean_vu[N] for N in (2, 4, 6, 10, 16, 20)])
    assert np.all(np.diff(seq) < 0), seq  # monotone: 0.0614, 0.0596, 0.0592, 0.0584, 0.0578, 0.0577
    steps = np.abs(np.diff(seq))
    assert steps[-1] < steps[0] / 10


def test_time_step_convergence_of_the_histories():
    m, s, tr = _trimmed(states=4, spacing=0.2, flapping=Flapping(5.0, 1.08))
    dT = tr.steady.terminal
    run = lambda dt: solve(s, inputs=Step(tuple(tr.pitch)), terminal=dT, method="march", dt=dt, t_end=4.0)  # noqa: E731
    ref, a, b = run(0.00625), run(0.025), run(0.0125)
    ea = np.max(np.abs(a.output(s, "V_L") - ref.output(s, "V_L")[::4]))
    eb = np.max(np.abs(b.output(s, "V_L") - ref.output(s, "V_L")[::2]))
    assert math.log2(ea / eb) > 3.5, (ea, eb)


def test_one_state_far_apart_matches_the_proof_of_concept():
    """§4.1.1: with one state the two models share the upper rotor's equation; with the POC's
    k = h = κB₁₁, θ' = κA₁θ and v = 1 they agree where the off-disk terms vanish (large d).
    At small d they differ: the off-disk shape is P̄Q̄, not e^{−λd} (C₁₁/B₁₁ = 0.244 vs e^{−λ} = 0.123 at d = 1)."""
    d = 30.0
    m = InfiniteBladeCoaxial(states=1, spacing=d, freestream=1.0, sigma=0.1, lift_slope=5.73)
    s = m.system()
    from coaxflow.coupling import coupling

    cp = coupling(m.basis, d)
    kappa = 0.1 * 5.73 / 8
    k = kappa * cp.B[0, 0]
    poc = PocCoaxialRotor(k=k, h=k, spacing=d).system()
    theta = np.array([0.2, 0.3])
    a = solve(s, inputs=Step(tuple(theta)), terminal=[0.0], method="convolution", dt=0.05, t_end=40.0)
    b = solve(poc, inputs=Step(tuple(kappa * cp.A[0] * theta)), terminal=[0.0], method="convolution", dt=0.05, t_end=40.0)
    scale = np.max(np.abs(b.x))
    assert np.max(np.abs(a.x - b.x)) < 2e-3 * scale  # residual: C₁₁(30) and e^{−λ·30}
