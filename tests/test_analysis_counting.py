"""The argument-principle root count (coaxflow.analysis.counting, docs/analysis.md §2.4) on delay
equations whose roots are known in closed form, and its steps one by one.

ẋ = a x + b x(t − d̄) has the characteristic equation s − a − b e^{−sd̄} = 0.  With s = a + z/d̄ it
becomes z e^{z} = β with β = b d̄ e^{−a d̄}, so the roots are z = W_k(β) over the branches k of
Lambert's W, and the number with Re s > a is the number of branches with Re W_k(β) > 0.  For
β = −α < 0 pairs cross into the right half-plane at α = π/2 + 2πj (z = ±iα there): 2j roots for
π/2 + 2π(j−1) < α < π/2 + 2πj.  For β > 0 exactly one root (real) lies right of the line.
"""

import math

import mpmath as mp
import numpy as np
import pytest

from coaxflow.analysis import AnalysisError, count_roots, unstable_root_count
from coaxflow.analysis.counting import SAFE_BOUND, RootCounter
from coaxflow.system import DelaySystem


def _scalar(a: float, b: float, d: float = 1.0, *, window: float = 0.0, lam: float = 2.0) -> DelaySystem:
    """ẋ = a x + b x(t − d̄) + window·c, with the co-state window of f = x (Λ = K = lam)."""
    return DelaySystem.build(
        A=[[a]], A_delay=[[b]], B=[[1.0]], E_costate=[[window]], delay=d, generator=[[lam]], forcing=[[lam]],
        state_map=[[1.0]], input_map=[[0.0]], state_labels=("x",), input_labels=("u",), costate_labels=("c",),
    )


def _lambert_count(a: float, b: float, d: float) -> int:
    """Roots of s − a − b e^{−sd̄} with Re s > a, from the branches of Lambert's W (|k| ≤ 60)."""
    beta = b * d * math.exp(-a * d)
    return sum(1 for k in range(-60, 61) if mp.re(mp.lambertw(beta, k)) > 0)


def _crossing_count(alpha: float) -> int:
    return 2 * math.ceil((alpha - math.pi / 2) / (2 * math.pi)) if alpha > math.pi / 2 else 0


@pytest.mark.parametrize("alpha", [0.5, 1.5, 1.65, 3.0, 7.8, 7.9, 12.0, 14.2, 20.0])
def test_count_of_the_pure_delay_equation_is_the_closed_form(alpha):
    # ẋ = −α x(t − 1): 2j roots in the right half-plane between the crossings α = π/2 + 2πj
    rc = count_roots(_scalar(0.0, -alpha), 0.0)
    assert rc.count == _crossing_count(alpha) == _lambert_count(0.0, -alpha, 1.0)
    assert rc.sigma == 0.0 and rc.evaluations > 0
    assert unstable_root_count(_scalar(0.0, -alpha)) == rc.count


@pytest.mark.parametrize("a, b, d", [(-0.4, -3.0, 1.0), (0.3, -2.0, 2.5), (-1.0, 0.5, 1.0), (0.7, 1.2, 0.8), (-2.0, -25.0, 0.5)])
def test_count_right_of_a_shifted_line_is_the_lambert_count(a, b, d):
    # the roots with Re s > a of ẋ = a x + b x(t − d̄) are the branches of W with Re W_k(b d̄ e^{−ad̄}) > 0
    assert count_roots(_scalar(a, b, d), a).count == _lambert_count(a, b, d)


def test_count_on_several_lines_matches_the_roots_themselves():
    # the roots of ẋ = −6 x(t − 1) from Lambert's W; the count right of σ for lines between them
    alpha = 6.0
    roots = [complex(mp.lambertw(-alpha, k)) for k in range(-40, 41)]
    for sigma in (-1.0, -0.3, 0.2, 0.45):
        want = sum(1 for z in roots if z.real > sigma)
        assert count_roots(_scalar(0.0, -alpha), sigma).count == want, sigma


def test_count_with_the_window_agrees_with_the_discretised_generator():
    # with a co-state window the roots have no closed form: compare the count with the roots found
    # by collocation + Newton (an independent method) right of the line
    from coaxflow.analysis import roots

    system = _scalar(-0.2, -2.5, 1.0, window=1.5, lam=1.3)
    spec = roots(system, n=8, verify=False)
    for sigma in (-0.5, 0.0):
        listed = sum((2 if r.value.imag > 0 else 1) * r.multiplicity for r in spec.roots if r.value.real > sigma)
        assert spec.roots[-1].value.real < sigma  # the list reaches left of the line
        assert count_roots(system, sigma).count == listed


def test_counter_steps():
    counter = RootCounter(_scalar(0.0, -3.0), 0.0)
    # the bound (eq. 2.7) is an upper bound of ‖X(σ + iy)‖, X = ((s+α)I − A)⁻¹(A_d e^{−sd̄} + αI) here
    y = np.array([0.0, 0.7, 3.0, 40.0])
    s = 1j * y
    X = (-3.0 * np.exp(-s) + counter.alpha) / (s + counter.alpha)
    assert np.all(counter.bound(y) >= np.abs(X) * (1 - 1e-14))
    # the far bound holds beyond `far` and bounds the sampled one there
    far = counter.far()
    assert counter.far_bound(far) <= SAFE_BOUND < counter.far_bound(far / 2.0) or far == 2.0 * (counter.nA + counter.nL + counter.alpha)
    yf = np.array([far, 2 * far])
    assert np.all(counter.bound(yf) <= np.array([counter.far_bound(r) for r in yf]) * (1 + 1e-12))
    # g = det Δ / det((s+α)I − A) → 1 far out, and its phase is what eig_phase tracks there
    g = counter.g(np.array([1e6]))[0]
    assert abs(g - 1.0) < 1e-5
    assert math.isclose(float(np.angle(counter.g(np.array([50.0]))[0])), counter.eig_phase(50.0), abs_tol=1e-12)
    grid = counter.grid()
    assert grid[0] == 0.0 and np.all(np.diff(grid) > 0) and math.isclose(grid[-1], far)


def test_counter_refuses_a_root_on_the_line_and_a_sweep_too_long():
    # ẋ = −(π/2) x(t − 1) has the roots ±iπ/2 on the imaginary axis
    with pytest.raises(AnalysisError, match="lies on the line|root very near the line"):
        count_roots(_scalar(0.0, -math.pi / 2), 0.0)
    with pytest.raises(AnalysisError, match="more than 50 evaluations"):
        count_roots(_scalar(0.0, -3.0), 0.0, max_evaluations=50)


def test_a_system_without_states_has_no_roots():
    empty = DelaySystem.build(A=np.zeros((0, 0)), B=np.zeros((0, 1)), delay=1.0, generator=[[1.0]], forcing=[[1.0]],
                              state_map=np.zeros((1, 0)), input_map=[[0.0]], state_labels=(), input_labels=("u",),
                              costate_labels=("c",))
    rc = count_roots(empty, 0.0)
    assert (rc.count, rc.evaluations, rc.tail) == (0, 0, 0.0)
