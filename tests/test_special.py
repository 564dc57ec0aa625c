"""Special functions of Appendix B against independent oracles (mpmath, closed forms, quadrature)."""

from __future__ import annotations

import math
from math import comb

import mpmath as mp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coaxflow.special import (
    H,
    H_eq_2_33,
    K,
    double_factorial,
    inv_K_table,
    pbar,
    pbar_deriv,
    pbar_table,
    q_at_i0,
    qbar,
    qbar_deriv,
    qbar_table,
)

DPS = 40


# ----------------------------------------------------------------------------- oracles
def p_ref(n: int, m: int, nu: float) -> mp.mpf:
    """P̄ₙᵐ(ν) from the explicit Rodrigues polynomial in 90-digit arithmetic (Eqs. B.6, B.8)."""
    with mp.workdps(90):
        x = mp.mpf(nu)
        tot = mp.mpf(0)
        for k in range((n - m) // 2 + 1):
            p = n - 2 * k
            ff = 1
            for t in range(m):
                ff *= p - t
            tot += (-1) ** k * comb(n, k) * comb(2 * n - 2 * k, n) * ff * x ** (p - m)
        tot /= mp.mpf(2) ** n
        rho = mp.sqrt(mp.factorial(n + m) / (mp.factorial(n - m) * (2 * n + 1)))
        return (1 - x * x) ** (mp.mpf(m) / 2) * tot / rho


def q_ref_hyp(n: int, m: int, eta: float) -> mp.mpf:
    """Q̄ₙᵐ(iη) = w^((n+1)/2) ₂F₁(a,b;n+3/2;w)/₂F₁(a,b;n+3/2;1), w = 1/(1+η²), at 40 digits."""
    with mp.workdps(DPS):
        return _q_hyp_raw(n, m, eta)


def _q_hyp_raw(n, m, eta):
    # at the caller's precision (for mp.diff, which raises the working precision itself)
    w = 1 / (1 + mp.mpf(eta) ** 2)
    a = mp.mpf(n + m + 1) / 2
    b = mp.mpf(n - m + 1) / 2
    c = n + mp.mpf(3) / 2
    return w ** (mp.mpf(n + 1) / 2) * mp.hyp2f1(a, b, c, w) / mp.hyp2f1(a, b, c, 1)


def q_ref_legenq(n: int, m: int, eta: float) -> mp.mpf:
    """Q̄ₙᵐ(iη) = Qₙᵐ(iη)/Qₙᵐ(i0⁺) straight from mpmath.legenq (type 3), no derivation of ours."""
    with mp.workdps(DPS):
        z = mp.mpc(0, eta)
        z0 = mp.mpc(0, mp.mpf("1e-32"))
        return (mp.legenq(n, m, z, type=3) / mp.legenq(n, m, z0, type=3)).real


def p_err(v, r) -> float:
    # relative error; the denominator is floored at 1e-3 (P̄ is O(1) to O(√(2n+1))),
    # so near a zero of P̄ this is an absolute error below 1e-15.
    return float(abs(mp.mpf(float(v)) - r) / max(abs(r), mp.mpf("1e-3")))


# ------------------------------------------------------------------ P̄ against mpmath
def test_pbar_random_against_mpmath():
    rng = np.random.default_rng(20200)
    worst = 0.0
    for _ in range(250):
        m = int(rng.integers(0, 65))
        n = int(rng.integers(m, 65))
        nu = float(rng.uniform(-1, 1))
        worst = max(worst, p_err(pbar(n, m, nu), p_ref(n, m, nu)))
    assert worst <= 1e-12


@settings(max_examples=40, deadline=None)
@given(
    m=st.integers(0, 64),
    dn=st.integers(0, 64),
    nu=st.floats(-1.0, 1.0, allow_nan=False),
)
def test_pbar_hypothesis(m, dn, nu):
    n = min(m + dn, 64)
    assert p_err(pbar(n, m, nu), p_ref(n, m, nu)) <= 1e-12


def test_pbar_endpoints_and_parity():
    for n in range(0, 12):
        for m in range(0, n + 1):
            assert pbar(n, m, 1.0) == pytest.approx(math.sqrt(2 * n + 1) if m == 0 else 0.0, abs=1e-13)
            nu = np.linspace(-1, 1, 21)
            np.testing.assert_allclose(pbar(n, m, -nu), (-1) ** (n + m) * pbar(n, m, nu), atol=1e-13)


def test_pbar_vectorized_shape():
    nu = np.linspace(-1, 1, 12).reshape(3, 4)
    assert pbar(5, 2, nu).shape == (3, 4)
    assert pbar_table(7, 2, nu).shape == (6, 3, 4)
    np.testing.assert_allclose(pbar_table(7, 2, nu)[3], pbar(5, 2, nu))


# ------------------------------------------------------------------ Q̄ against mpmath
def test_qbar_random_against_mpmath():
    rng = np.random.default_rng(44)
    worst = 0.0
    for _ in range(250):
        m = int(rng.integers(0, 65))
        n = int(rng.integers(m, 65))
        u = rng.random()
        eta = float(10 ** rng.uniform(-4, 3)) if u < 0.6 else float(rng.uniform(0, 0.5))
        r = q_ref_hyp(n, m, eta)
        if abs(r) > mp.mpf("1e-250"):
            worst = max(worst, float(abs(mp.mpf(float(qbar(n, m, eta))) - r) / abs(r)))
    assert worst <= 1e-10


@settings(max_examples=40, deadline=None)
@given(
    m=st.integers(0, 64),
    dn=st.integers(0, 64),
    eta=st.one_of(st.floats(0.0, 1e3), st.floats(0.0, 0.3)),
)
def test_qbar_hypothesis(m, dn, eta):
    n = min(m + dn, 64)
    r = q_ref_hyp(n, m, eta)
    if abs(r) > mp.mpf("1e-250"):
        assert float(abs(mp.mpf(float(qbar(n, m, eta))) - r) / abs(r)) <= 1e-10


@pytest.mark.parametrize(
    "n,m,eta",
    [(0, 0, 0.5), (1, 0, 0.5), (3, 1, 0.3), (10, 4, 2.0), (40, 30, 0.07), (64, 64, 500.0), (64, 0, 1000.0), (64, 10, 0.01), (20, 3, 0.2)],
)
def test_qbar_against_mpmath_legenq(n, m, eta):
    """Independent of our hypergeometric derivation: mpmath's own Qₙᵐ on the imaginary axis."""
    r = q_ref_legenq(n, m, eta)
    assert float(abs(mp.mpf(float(qbar(n, m, eta))) - r) / abs(r)) <= 1e-10


def test_qbar_is_one_on_disk():
    for m in range(0, 65, 7):
        np.testing.assert_allclose(qbar_table(64, m, 0.0), 1.0, rtol=1e-14)


def test_qbar_closed_forms():
    eta = np.concatenate([[0.0], np.geomspace(1e-4, 1e3, 200)])
    acot = np.arctan2(1.0, eta)
    np.testing.assert_allclose(qbar(0, 0, eta), 2 / np.pi * acot, rtol=1e-13)
    # Q̄₁⁰ = 1 − η arccot η: cancellation for large η in the closed form itself, so
    # compare with the series η arccot η = 1 − 1/(3η²) + 1/(5η⁴) − … there.
    big = eta > 1e2
    exact = 1 - eta * acot
    x = 1 / eta[big] ** 2
    exact[big] = x / 3 - x**2 / 5 + x**3 / 7 - x**4 / 9
    np.testing.assert_allclose(qbar(1, 0, eta), exact, rtol=1e-10)
    # Q̄₂⁰ = (2/π)[(1+3η²) arccot η − 3η] (ERRATA 2.33 vs B.16), checked where not cancelling
    sm = eta < 1.0
    np.testing.assert_allclose(qbar(2, 0, eta[sm]), 2 / np.pi * ((1 + 3 * eta[sm] ** 2) * acot[sm] - 3 * eta[sm]), rtol=1e-12)
    # Hsieh's alternative function (Eq. 2.37) is the row n = m-1
    for m in (1, 2, 5):
        np.testing.assert_allclose(qbar_table(m, m, eta, start_at_m_minus_1=True)[0], (1 + eta**2) ** (-m / 2))


def test_qbar_far_field_decay():
    # Q̄ₙᵐ(iη) ~ c η^-(n+1)
    for n, m in [(1, 0), (4, 2), (9, 9)]:
        e1, e2 = 1e3, 2e3
        ratio = qbar(n, m, e2) / qbar(n, m, e1)
        assert ratio == pytest.approx(2.0 ** (-(n + 1)), rel=1e-5)


# --------------------------------------------------------------------- recurrences
NU = np.linspace(-0.99, 0.99, 41)
ETA = np.concatenate([[0.0], np.geomspace(1e-3, 1e2, 40)])


@pytest.mark.parametrize("m", [0, 1, 3, 10])
def test_recurrence_B10_B11_B12(m):
    for n in range(m + 1, m + 15):
        lhs = pbar(n + 1, m, NU)
        a = math.sqrt((2 * n + 3) * (2 * n + 1) / ((n + 1) ** 2 - m**2))
        b = math.sqrt((n**2 - m**2) / (4 * n**2 - 1))
        np.testing.assert_allclose(lhs, a * (NU * pbar(n, m, NU) - b * pbar(n - 1, m, NU)), atol=1e-12)  # B.10
        if m >= 1:
            c = math.sqrt((2 * n + 3) / ((n + m + 1) * (n + m)))
            rhs = c * (
                math.sqrt((n - m + 1) * (n - m) / (2 * n - 1)) * pbar(n - 1, m, NU)
                + np.sqrt(1 - NU**2) * math.sqrt(2 * n + 1) * pbar(n, m - 1, NU)
            )
            np.testing.assert_allclose(lhs, rhs, atol=1e-12)  # B.11
        if n >= m + 1 and m + 1 <= n:
            rhs = (
                math.sqrt((2 * n + 1) * (n + m) / ((2 * n - 1) * (n + m + 1))) * pbar(n - 1, m, NU)
                - (n - m) / math.sqrt((n + m + 1) * (n - m)) * NU * pbar(n, m, NU)
            ) / np.sqrt(1 - NU**2)
            np.testing.assert_allclose(pbar(n, m + 1, NU), rhs, atol=1e-11)  # B.12


@pytest.mark.parametrize("m", [0, 1, 4, 20])
def test_recurrence_B13_B14(m):
    tab = qbar_table(m + 20, m, ETA, start_at_m_minus_1=True)  # rows n = m-1 ..
    for n in range(m, m + 19):
        row = n - m + 1
        rhs = tab[row - 1] - (2 * n + 1) * K(n, m) * ETA * tab[row]  # B.13
        np.testing.assert_allclose(tab[row + 1], rhs, rtol=1e-9, atol=1e-14)
    tab1 = qbar_table(m + 20, m + 1, ETA)
    for n in range(m + 1, m + 19):
        rhs = (qbar(n - 1, m, ETA) - (n - m) * K(n, m) * ETA * qbar(n, m, ETA)) / np.sqrt(1 + ETA**2)  # B.14
        np.testing.assert_allclose(tab1[n - m - 1], rhs, rtol=1e-9, atol=1e-14)


def test_recurrence_B13_with_eq_2_33_fails():
    """ERRATA 2.33 vs B.16: with H of 2.33 the recurrence does not give the exact Q̄₂⁰."""
    eta = np.array([0.1, 0.5, 1.0, 2.0])
    acot = np.arctan2(1.0, eta)
    k_233 = H_eq_2_33(1, 0) * 2 / math.pi
    q2_233 = qbar(0, 0, eta) - 3 * k_233 * eta * qbar(1, 0, eta)
    exact = 2 / np.pi * ((1 + 3 * eta**2) * acot - 3 * eta)
    assert np.all(np.abs(q2_233 - exact) > 0.05)
    assert K(1, 0) == pytest.approx(2 / math.pi) and K(0, 0) == pytest.approx(math.pi / 2)


# --------------------------------------------------------------------- derivatives
def test_pbar_deriv_against_mpmath():
    rng = np.random.default_rng(7)
    for _ in range(60):
        m = int(rng.integers(0, 20))
        n = int(rng.integers(m, 30))
        nu = float(rng.uniform(-0.98, 0.98))
        with mp.workdps(60):
            d = mp.diff(lambda x: p_ref(n, m, x), mp.mpf(nu))
        scale = max(abs(d), mp.mpf(1))
        assert float(abs(mp.mpf(float(pbar_deriv(n, m, nu))) - d) / scale) < 1e-10


def test_pbar_deriv_endpoint_limits():
    for n in range(0, 8):
        for m in (0, 2, 3):
            if m > n:
                continue
            if m == 3:  # P̄ ∝ (1-ν²)^(3/2): derivative vanishes at the ends
                assert float(pbar_deriv(n, m, 1.0)) == 0.0 == float(pbar_deriv(n, m, -1.0))
                continue
            for end in (1.0, -1.0):
                near = end * (1 - 1e-7)
                fd = (pbar(n, m, near) - pbar(n, m, end)) / (near - end)
                assert float(pbar_deriv(n, m, end)) == pytest.approx(float(fd), rel=1e-4, abs=1e-5)


def test_B19_corrected_form():
    """B.19 as printed has dP̄ₙ^(m+1) on the left; the identity holds with dP̄ₙᵐ (our reading)."""
    for n, m in [(3, 0), (5, 2), (9, 4)]:
        lhs = (1 - NU**2) * pbar_deriv(n, m, NU)
        rhs = math.sqrt((n + m + 1) * (n - m)) * np.sqrt(1 - NU**2) * pbar(n, m + 1, NU) - m * NU * pbar(n, m, NU)
        np.testing.assert_allclose(lhs, rhs, atol=1e-11)
        printed = (1 - NU**2) * pbar_deriv(n, m + 1, NU)
        assert np.max(np.abs(printed - rhs)) > 1e-3


def test_qbar_deriv_B20_against_mpmath():
    for n, m, eta in [(0, 0, 0.3), (1, 0, 2.0), (5, 3, 0.05), (12, 2, 7.0), (30, 30, 0.8)]:
        with mp.workdps(DPS):
            d = mp.diff(lambda e: _q_hyp_raw(n, m, e), mp.mpf(eta))
        assert float(qbar_deriv(n, m, eta)) == pytest.approx(float(d), rel=1e-10)
    for n, m in [(0, 0), (3, 1), (8, 8)]:
        assert float(qbar_deriv(n, m, 0.0)) == pytest.approx(-1.0 / K(n, m), rel=1e-13)


def test_B21_with_B9():
    """B.21: (1+η²)Q̄' = √(1+η²) [Qₙ^(m+1)(i0)/Qₙᵐ(i0)] Q̄ₙ^(m+1) + mη Q̄ₙᵐ, with B.9."""
    eta = np.array([0.05, 0.3, 1.0, 3.0])
    for n, m in [(2, 0), (3, 1), (6, 2), (7, 4)]:
        ratio = q_at_i0(n, m + 1) / q_at_i0(n, m)
        assert abs(ratio.imag) < 1e-12
        lhs = (1 + eta**2) * qbar_deriv(n, m, eta)
        rhs = np.sqrt(1 + eta**2) * ratio.real * qbar(n, m + 1, eta) + m * eta * qbar(n, m, eta)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-10)


# ------------------------------------------------------------------ H, K, double !!
def test_double_factorial():
    assert [double_factorial(k) for k in (-3, -1, 0, 1, 2, 5, 6)] == [-1, 1, 1, 1, 2, 15, 48]
    with pytest.raises(ValueError):
        double_factorial(-2)


def test_inv_K_table_matches_exact_B15_B16():
    for m in range(0, 65, 4):
        tab = inv_K_table(m, 128)
        exact = np.array([1.0 / K(n, m) for n in range(m, 129)])
        np.testing.assert_allclose(tab, exact, rtol=1e-13)


def test_K_against_Q_at_i0_slope():
    # Q̄'(0) = −1/K is an independent mpmath check of B.15/B.16
    for n, m in [(0, 0), (1, 0), (2, 1), (5, 2), (6, 6)]:
        with mp.workdps(DPS):
            d0 = mp.diff(lambda e: _q_hyp_raw(n, m, e), mp.mpf("1e-30"))
        assert -1.0 / float(d0) == pytest.approx(K(n, m), rel=1e-9)


# ---------------------------------------------------- orthogonality & area (B.22-B.27)
def _gl01(npts=160):
    x, w = np.polynomial.legendre.leggauss(npts)
    return (x + 1) / 2, w / 2


def test_orthogonality_and_area_integrals():
    x, w = _gl01()

    def U(j, n, m):  # Eq. (B.23)
        return math.sqrt(H(n, m) / H(j, m)) * math.sqrt((2 * j + 1) * (2 * n + 1)) / ((j + n + 1) * (j - n)) * (-1) ** ((j + n - 2 * m - 1) // 2)

    def A(j, n, m):  # Eq. (B.25)
        return 2 / math.sqrt(H(n, m) * H(j, m)) * math.sqrt((2 * n + 1) * (2 * j + 1)) / ((n + j + 2) * (n + j)) * (-1) ** ((n + j - 2 * m) // 2) / ((j - n) ** 2 - 1)

    def G(j, n, m):  # Eq. (B.26)
        if j == n == m == 0:
            return 0.5
        return (
            math.sqrt(H(j, m) * H(n, m)) * math.sqrt((2 * j + 1) * (2 * n + 1)) * (2 * m * m - n * n - j * j - n - j)
            / ((n + j + 2) * (n + j)) * (-1) ** ((n + j - 2 * m) // 2) / ((n - j) ** 2 - 1)
        )

    def Dd(j, n, m):  # Eq. (B.27)
        return 1 / math.sqrt(H(j, m) * H(n, m) * (2 * j + 1) * (2 * n + 1)) if abs(j - n) == 1 else 0.0

    for m in range(0, 6):
        P = pbar_table(m + 9, m, x)
        for n in range(m, m + 10):
            for j in range(m, m + 10):
                pp = P[j - m] * P[n - m]
                q0 = float(w @ pp)
                q1 = float(w @ (pp * x))
                jo, no = (j + m) % 2, (n + m) % 2
                ref0 = float(j == n) if jo == no else (U(j, n, m) if no == 0 else U(n, j, m))
                ref1 = A(j, n, m) if (jo and no) else (G(j, n, m) if not (jo or no) else Dd(j, n, m))
                assert q0 == pytest.approx(ref0, abs=1e-13)
                assert q1 == pytest.approx(ref1, abs=1e-13)


def test_invalid_indices():
    with pytest.raises(ValueError):
        pbar(2, 3, 0.1)
    with pytest.raises(ValueError):
        qbar(1, 2, 0.1)
    with pytest.raises(ValueError):
        qbar(1, 0, -1.0)
