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
    rc = count_roots(empty, -0.5)
    assert (rc.count, rc.sigma, rc.evaluations, rc.tail) == (0, -0.5, 0, 0.0)


# ------------------------------------------------------------------ two states: the sweep's branches
def _oscillator(eps=0.02, d=1.5):
    """ẋ = A x + ε x(t − d̄), A a lightly damped oscillator (eigenvalues a = −0.05 ± 5i), no co-states.

    A_d = εI commutes with A, so the characteristic function is Π_a (s − a − ε e^{−sd̄}) and the roots
    are s = a + W_k(ε d̄ e^{−ad̄})/d̄.  Along Re s = 0 the resolvent of A peaks near y = 5: the bound
    holds on [0, ≈3.2], fails on [≈3.2, ≈6.7] and holds again in the tail — every branch of the sweep.
    """
    return DelaySystem.build(
        A=[[-0.05, 5.0], [-5.0, -0.05]], A_delay=eps * np.eye(2), B=np.ones((2, 1)), delay=d,
        generator=np.zeros((0, 0)), forcing=np.zeros((0, 0)), state_map=np.zeros((0, 2)), input_map=np.zeros((0, 1)),
        state_labels=("x", "y"), input_labels=("u",), costate_labels=(),
    )


def _oscillator_count(sigma, eps=0.02, d=1.5) -> int:
    return sum(1 for a in (-0.05 + 5j, -0.05 - 5j) for k in range(-60, 61)
               if (a + complex(mp.lambertw(eps * d * mp.exp(-a * d), k)) / d).real > sigma)


@pytest.mark.parametrize("sigma", [0.0, -0.04, -0.1, -1.0, -2.5])
def test_count_with_a_safe_stretch_before_the_unsafe_one_is_the_lambert_count(sigma):
    counter = RootCounter(_oscillator(), sigma)
    ys = counter.grid()
    safe = counter.bound(ys) <= SAFE_BOUND
    if sigma > -0.5:  # safe, unsafe, safe: the end-point phase of a safe stretch that is not the tail
        assert safe[0] and not safe.all() and safe[-1] and np.count_nonzero(np.diff(safe.astype(int))) == 2
    assert counter.count().count == _oscillator_count(sigma)


def _coupled(sigma_shift=0.0):
    """Two badly scaled states with a delayed term and a two-co-state window (non-normal Λ)."""
    return DelaySystem.build(
        A=[[-1.0, 40.0], [-0.02, -2.0]], A_delay=[[0.1, 5.0], [0.0, 0.2]], B=np.ones((2, 1)),
        E_costate=[[1.0, 0.5], [0.0, 0.02]], delay=2.5, generator=[[1.0, 3.0], [0.0, 2.0]],
        forcing=[[1.0, 0.0], [0.2, 1.0]], state_map=[[1.0, 0.0], [0.5, 30.0]], input_map=np.zeros((2, 1)),
        state_labels=("x", "y"), input_labels=("u",), costate_labels=("c1", "c2"),
    )


def test_balanced_matrices_are_a_similarity_and_the_bound_holds_in_that_basis():
    import scipy.linalg

    system = _coupled()
    ch = RootCounter(system, 0.0).ch
    KG, PKG = ch.KG, scipy.linalg.expm(-ch.Lam * ch.d) @ ch.KG
    for sigma in (0.0, -0.3, 0.4):
        c = RootCounter(system, sigma)
        assert c.window and c.alpha == max(0.0, float(np.max(np.linalg.eigvals(ch.A).real)) - sigma) + 1.0
        assert math.isclose(c.decay, math.exp(-sigma * ch.d), rel_tol=1e-15)
        ev = lambda M: np.sort_complex(np.linalg.eigvals(M))  # noqa: E731
        for bal, orig in ((c.Ab, ch.A), (c.Adb, ch.Ad), (c.Eb @ c.KGb, ch.E @ KG), (c.Eb @ c.PKGb, ch.E @ PKG),
                          (c.Ab + 0.3 * c.Adb + 0.7 * c.Eb @ c.KGb - 0.2 * c.Eb @ c.PKGb,
                           ch.A + 0.3 * ch.Ad + 0.7 * ch.E @ KG - 0.2 * ch.E @ PKG)):
            np.testing.assert_allclose(ev(bal), ev(orig), rtol=1e-9, atol=1e-9 * np.abs(orig).max())
        # ‖X(σ+iy)‖ in the balanced basis, X = R (A_d e^{−sd̄} + E W(s) K G + αI), never exceeds the bound
        y = np.concatenate([np.linspace(0.0, 3.0, 61), np.geomspace(3.0, 400.0, 60)])
        rho = c.bound(y)
        for yk, rk in zip(y, rho):
            s = complex(sigma, yk)
            R = np.linalg.inv((s + c.alpha) * np.eye(2) - c.Ab)
            W = np.linalg.solve(ch.Lam - s * np.eye(2), np.exp(-s * ch.d) * c.KGb - c.PKGb)  # W(s) K G, balanced
            X = R @ (c.Adb * np.exp(-s * ch.d) + c.Eb @ W + c.alpha * np.eye(2))
            assert np.linalg.norm(X, 2) <= rk * (1 + 1e-12), (sigma, yk)
        # beyond `far` the closed form bounds the sampled bound, and it is ≤ 1/2 there
        far = c.far()
        for r in (far, 1.5 * far, 4 * far):
            assert c.bound(np.array([r]))[0] <= c.far_bound(r) * (1 + 1e-12) and c.far_bound(r) <= SAFE_BOUND
        # below the radius where the closed form holds it is refused (inf), just above it finite
        edge = abs(sigma + c.alpha) + c.nA
        assert c.far_bound(edge) == math.inf and c.far_bound(0.0) == math.inf
        assert c.far_bound(max(edge, abs(sigma) + c.nL) + 0.5) < math.inf
        assert c.far_bound(abs(sigma) + c.nL) == math.inf  # the window's resolvent bound needs |s| > ‖Λ‖


def test_scalar_bound_is_eq_2_7_term_by_term():
    # n = 1: the balanced basis is the original one and every norm is a modulus, so ρ(y) is eq. 2.7
    a, b, lam, k, g, e, d, sigma = -0.7, 0.9, 1.3, 1.3, 0.8, 1.5, 2.5, -0.2
    system = DelaySystem.build(A=[[a]], A_delay=[[b]], B=[[1.0]], E_costate=[[e]], delay=d, generator=[[lam]],
                               forcing=[[k]], state_map=[[g]], input_map=[[0.0]], state_labels=("x",),
                               input_labels=("u",), costate_labels=("c",))
    c = RootCounter(system, sigma)
    alpha = max(0.0, a - sigma) + 1.0
    assert c.alpha == alpha
    y = np.array([0.0, 0.4, 1.3, 7.0, 90.0])
    s = sigma + 1j * y
    R = 1.0 / (s + alpha - a)
    want = (np.abs(R * b) * math.exp(-sigma * d) + np.abs(R * e * k * g / (lam - s)) * math.exp(-sigma * d)
            + np.abs(R * e * math.exp(-lam * d) * k * g / (lam - s)) + alpha * np.abs(R))
    np.testing.assert_allclose(c.bound(y), want, rtol=1e-13)
    r = 50.0
    far_want = (abs(b) * math.exp(-sigma * d) + alpha + abs(e) * (abs(k * g) * math.exp(-sigma * d)
                + abs(math.exp(-lam * d) * k * g)) / (r - abs(sigma) - lam)) / (r - abs(sigma + alpha) - abs(a))
    assert math.isclose(c.far_bound(r), far_want, rel_tol=1e-13)
    # without a window term (E = 0) the closed form has only the delayed and α parts
    c0 = RootCounter(_scalar(a, b, d), sigma)
    assert not c0.window
    assert math.isclose(c0.far_bound(r), (abs(b) * math.exp(-sigma * d) + alpha) / (r - abs(sigma + alpha) - abs(a)), rel_tol=1e-13)


def test_long_delay_winds_fast_and_is_still_counted():
    # d̄ = 10: e^{−iyd̄} turns by π every 0.31 along the line; the tracked pieces must follow it
    for a, b in ((-0.05, -0.5), (0.02, -1.1), (-0.3, 0.9)):
        assert count_roots(_scalar(a, b, 10.0), a).count == _lambert_count(a, b, 10.0)


def test_tail_is_where_the_bound_holds_from_on_and_the_grid_has_no_gap():
    for system, sigma in ((_oscillator(), 0.0), (_coupled(), -0.3), (_scalar(0.0, -3.0), 0.0)):
        c = RootCounter(system, sigma)
        ys = c.grid()
        safe = c.bound(ys) <= SAFE_BOUND
        rc = RootCounter(system, sigma).count()
        last = np.flatnonzero(~safe)[-1]
        assert rc.tail == ys[last + 1] and np.all(safe[last + 1 :]) and rc.sigma == sigma
        steps = np.diff(ys)
        assert ys[0] == 0.0 and np.all(steps > 0) and np.all(steps <= np.maximum(0.0101, 0.05 * ys[:-1]))


def test_evaluations_are_counted_and_the_cap_is_inclusive():
    c = RootCounter(_scalar(0.0, -3.0))
    assert (c.sigma, c.max_evaluations, c.evaluations) == (0.0, 200_000, 0)
    c.bound(np.array([0.0, 1.0, 2.0, 3.0]))
    c.g(np.array([0.5, 1.5, 2.5]))
    c.eig_phase(0.7)
    assert c.evaluations == 8
    need = count_roots(_oscillator(), 0.0).evaluations
    assert count_roots(_oscillator(), 0.0, max_evaluations=need).count == 0
    with pytest.raises(AnalysisError, match="more than 60 evaluations needed; the certificate is not available for this system"):
        count_roots(_oscillator(), 0.0, max_evaluations=60)
    with pytest.raises(AnalysisError, match="the certificate is not available"):
        unstable_root_count(_oscillator(), max_evaluations=60)
    assert count_roots(_scalar(0.0, -3.0)).count == count_roots(_scalar(0.0, -3.0), 0.0).count == 2  # σ = 0 by default


def test_a_root_exactly_on_the_line_is_named():
    # ẋ = 0: Δ(s) = s vanishes at s = 0, a point of the sweep
    with pytest.raises(AnalysisError, match=r"a characteristic root lies on the line Re s = 0 \(at Im s ≈ 0\)"):
        count_roots(_scalar(0.0, 0.0), 0.0)


def test_the_count_must_come_out_whole_and_non_negative():
    for total, msg in ((0.3 * math.pi, r"did not come out whole \(-0.300\)"), (math.pi, r"did not come out whole \(-1.000\)")):
        c = RootCounter(_scalar(0.0, -3.0), 0.0)
        c.phase_change = lambda ys, safe, total=total: total
        with pytest.raises(AnalysisError, match=msg):
            c.count()
    c = RootCounter(_scalar(0.0, -3.0), 0.0)
    c.phase_change = lambda ys, safe: -2.04 * math.pi  # within 0.05 of a whole count: accepted
    assert c.count().count == 2
    c = RootCounter(_scalar(0.0, -3.0), 0.0)
    with pytest.raises(AnalysisError, match="the perturbation bound never held"):
        c.phase_change(c.grid(), np.zeros(c.grid().size, dtype=bool))


def _two_oscillators(eps=0.02, d=1.5):
    """Oscillators at 5 and 15 rad per unit Ωt (eigenvalues −0.05 ± 5i, −0.1 ± 15i), A_d = εI: the
    bound fails near both, so a safe stretch lies between two unsafe ones."""
    A = np.zeros((4, 4))
    A[:2, :2] = [[-0.05, 5.0], [-5.0, -0.05]]
    A[2:, 2:] = [[-0.1, 15.0], [-15.0, -0.1]]
    return DelaySystem.build(
        A=A, A_delay=eps * np.eye(4), B=np.ones((4, 1)), delay=d, generator=np.zeros((0, 0)),
        forcing=np.zeros((0, 0)), state_map=np.zeros((0, 4)), input_map=np.zeros((0, 1)),
        state_labels=("x1", "y1", "x2", "y2"), input_labels=("u",), costate_labels=(),
    ), (-0.05 + 5j, -0.05 - 5j, -0.1 + 15j, -0.1 - 15j)


@pytest.mark.parametrize("sigma", [0.0, -0.07, -0.2])
def test_a_safe_stretch_between_two_unsafe_ones(sigma):
    system, eig = _two_oscillators()
    eps, d = 0.02, 1.5
    c = RootCounter(system, sigma)
    safe = c.bound(c.grid()) <= SAFE_BOUND
    assert np.count_nonzero(np.diff(safe.astype(int))) == 4  # safe, unsafe, safe, unsafe, safe
    want = sum(1 for a in eig for k in range(-60, 61) if (a + complex(mp.lambertw(eps * d * mp.exp(-a * d), k)) / d).real > sigma)
    assert c.count().count == want


def test_many_roots_of_a_long_strong_delay():
    # ẋ = −50 x(t − 10): 160 roots right of the imaginary axis, the phase turning fast far out
    assert count_roots(_scalar(0.0, -50.0, 10.0), 0.0).count == 160 == sum(
        1 for k in range(-150, 151) if mp.re(mp.lambertw(-500.0, k)) > 0)


def test_bound_holds_everywhere_gives_tail_zero():
    rc = count_roots(_scalar(-10.0, 0.5), 0.0)
    assert (rc.count, rc.tail) == (0, 0.0)


def test_bound_at_an_eigenvalue_of_the_window_is_infinite():
    # σ = λ: (Λ − s)⁻¹ does not exist at y = 0; that point is simply not safe
    c = RootCounter(_scalar(-0.5, 0.2, 1.0, window=0.3, lam=1.3), 1.3)
    assert c.bound(np.array([0.0]))[0] == math.inf and np.isfinite(c.bound(np.array([0.5]))[0])


def _coaxial_system():
    from coaxflow.config import parse_config
    from coaxflow.models import build_model

    cfg = parse_config({"model": {"kind": "infinite-blade", "states": 4, "spacing": 1.0, "flapping": True, "lock_number": 5.0,
                                  "p_squared": 1.08}, "trim": {"C_T": 0.01}})  # fmt: skip
    return build_model(cfg).system()


@pytest.mark.parametrize("sigma", [0.0, -0.05, 0.1])
@pytest.mark.parametrize("which", ["coaxial", "window", "no delay term"])
def test_the_bracketed_mask_is_the_bound_mask(which, sigma):
    # safe() brackets the 2-norms before any SVD; the mask must be bound(y) <= SAFE_BOUND to the point
    system = {"coaxial": _coaxial_system, "window": lambda: _scalar(-0.3, -1.2, 1.5, window=0.8, lam=1.5),
              "no delay term": lambda: _scalar(-1.0, 0.0, 1.0)}[which]()  # fmt: skip
    c = RootCounter(system, sigma)
    ys = c.grid()
    want = c.bound(ys) <= SAFE_BOUND
    got = c.safe(ys)
    assert got.dtype == bool and np.array_equal(got, want)
    if which == "coaxial":
        assert 0 < np.count_nonzero(want) < ys.size  # both kinds of points, near the limit too
    assert c.evaluations == 2 * ys.size


def test_the_norm_brackets_hold_and_are_tight_on_rank_one():
    from coaxflow.analysis.counting import _frobenius_of_columns, _largest_column, _lower_norms, _schatten4_norms, _spectral_norms

    rng = np.random.default_rng(3)
    M = rng.standard_normal((200, 6, 6)) + 1j * rng.standard_normal((200, 6, 6))
    M[:50] *= rng.uniform(0, 1, (50, 6, 1)) ** 8  # very unequal columns
    M[0] = 0.0
    two = _spectral_norms(M)
    cols = np.sum(np.abs(M) ** 2, axis=1)
    col, lo, f, s4 = _largest_column(cols), _lower_norms(M), _frobenius_of_columns(cols), _schatten4_norms(M)
    assert lo[0] == two[0] == f[0] == col[0] == 0.0
    assert np.all(col <= lo * (1 + 1e-13)) and np.all(lo <= two * (1 + 1e-13))  # the power step only tightens
    assert np.all(two <= s4 * (1 + 1e-13)) and np.all(s4 <= f * (1 + 1e-13))
    r1 = rng.standard_normal((5, 6, 1)) @ rng.standard_normal((5, 1, 6))  # rank one: every bracket is exact
    np.testing.assert_allclose(_lower_norms(r1), _spectral_norms(r1), rtol=1e-13)
    np.testing.assert_allclose(_schatten4_norms(r1), _spectral_norms(r1), rtol=1e-13)


def test_the_tracked_pieces_are_linspace_to_the_bit():
    from coaxflow.analysis.counting import _subdivide

    rng = np.random.default_rng(5)
    for _ in range(50):
        ys = np.sort(rng.uniform(0.0, 40.0, 30))
        ys[7] = ys[8]  # an empty interval: one piece [a, a]
        idx = np.sort(rng.choice(ys.size - 1, size=12, replace=False))
        step = math.pi / rng.uniform(0.2, 6.0)
        parts = [np.linspace(ys[i], ys[i + 1], max(2, int(math.ceil((ys[i + 1] - ys[i]) / step)) + 1)) for i in idx]
        a, b = _subdivide(ys[idx], ys[idx + 1], step)
        assert np.array_equal(a, np.concatenate([p[:-1] for p in parts])) and np.array_equal(b, np.concatenate([p[1:] for p in parts]))
