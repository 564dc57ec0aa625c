"""Normalized associated Legendre functions of the ellipsoidal coordinates (Appendix B).

Everything here is dimensionless.  ``nu`` is the ellipsoidal coordinate ν ∈ [−1, 1]
(ν > 0 above a disk, ν = √(1 − r̄²) on its upper face) and ``eta`` is η ∈ [0, ∞)
(η = 0 on the disk, η → ∞ far away); see :mod:`coaxflow.geometry`.

Definitions (as in the dissertation)
------------------------------------
* ``pbar(n, m, nu)`` = P̄ₙᵐ(ν) = (−1)ᵐ Pₙᵐ(ν)/ρₙᵐ, ρₙᵐ² = ∫₀¹ (Pₙᵐ)² dν = (n+m)!/((2n+1)(n−m)!)
  (Eqs. B.6, B.8), with Pₙᵐ carrying the Condon–Shortley phase, so that P̄ₘᵐ > 0 on (−1, 1)
  and ∫₀¹ (P̄ₙᵐ)² dν = 1 (Eq. B.22).
* ``qbar(n, m, eta)`` = Q̄ₙᵐ(iη) = Qₙᵐ(iη)/Qₙᵐ(i0) (Eq. B.7): real, Q̄ₙᵐ(i0) = 1 (text after
  Eq. 4.8), decaying like η^−(n+1) as η → ∞.
* ``H(n, m)``, ``K(n, m)``: Eqs. B.16 and B.15.  Eq. 2.33 prints a different H
  (``H_eq_2_33``), kept only so the erratum can be demonstrated: with B.16 the recurrence
  B.13 reproduces the exact Q̄₂⁰; with 2.33 it does not (see tests/test_special.py).

Numerical method
----------------
P̄ₙᵐ: the closed form of P̄ₘᵐ and the upward three-term recurrence in n (Eq. B.10),
which is stable (it follows the dominant solution).

Q̄ₙᵐ(iη): the Q-functions are the *minimal* solution of the three-term recurrence B.13
in n, so forward recurrence loses about 2(n−m)·asinh(η)/ln 10 digits.  We use

* for η such that the forward loss is small (η ≤ 0.1 and the estimated amplification
  Σₙ acosh(1 + cₙcₙ₊₁η²/2) ≤ 7, cₙ = (2n+1)Kₙᵐ; ≈ 2(n_max−m)·asinh η for m = 0):
  forward recurrence B.13 started from the two exact seeds
  Q̄ₘ₋₁ᵐ(iη) = (1 + η²)^(−m/2)  (Hsieh's function, Eq. 2.37; B.13 holds at n = m with it)
  and Q̄ₘᵐ(iη) from the hypergeometric representation below (a rapidly convergent
  series in s = η²/(1+η²));
* otherwise: the backward recurrence for the ratios ρₙ = Q̄ₙ/Q̄ₙ₋₁ (Miller's algorithm
  written as a continued fraction), ρₙ = 1/((2n+1)Kₙᵐ η + ρₙ₊₁), started far enough
  above n_max that the dominant solution is suppressed below 1e-17, and anchored at the
  exact Q̄ₘ₋₁ᵐ.  Products of ratios neither overflow nor underflow spuriously.

Hypergeometric representation used for the seed (derived from DLMF 14.3.7 by the
Pfaff and 1 − w connection formulas, checked against mpmath.legenq)::

    Q̄ₙᵐ(iη) = w^((n+1)/2) ₂F₁(a, b; n+3/2; w) / ₂F₁(a, b; n+3/2; 1),
    w = 1/(1+η²),  a = (n+m+1)/2,  b = (n−m+1)/2,
            = w^((n+1)/2) [ ₂F₁(a, b; 1/2; s) − (1/Kₙᵐ) √s ₂F₁(n+3/2−a, n+3/2−b; 3/2; s) ],
    s = 1 − w,   1/Kₙᵐ = 2 Γ((n+m+2)/2) Γ((n−m+2)/2) / (Γ((n+m+1)/2) Γ((n−m+1)/2)).

The last identity is equivalent to B.15–B.16 (tested against exact double factorials).
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache

import numpy as np

__all__ = [
    "double_factorial",
    "H",
    "H_eq_2_33",
    "K",
    "inv_K_table",
    "pbar",
    "pbar_table",
    "pbar_deriv",
    "qbar",
    "qbar_table",
    "qbar_deriv",
    "q_at_i0",
]


# --------------------------------------------------------------------------------------
# Double factorials, H and K (Eqs. B.15-B.17)
# --------------------------------------------------------------------------------------
def double_factorial(n: int) -> int:
    """n!! as an exact integer (Eq. B.17), with (0)!! = (−1)!! = 1 and (−3)!! = −1.

    (−2)!! = ∞ in the text; it is never needed by a valid (n, m) and raises here.
    """
    n = int(n)
    if n in (0, -1):
        return 1
    if n == -3:
        return -1
    if n < -1:
        raise ValueError(f"({n})!! is not defined")
    out = 1
    for k in range(n, 0, -2):
        out *= k
    return out


def _check_nm(n: int, m: int, allow_m_minus_1: bool = False) -> tuple[int, int]:
    n, m = int(n), int(m)
    lo = m - 1 if allow_m_minus_1 else m
    if m < 0 or n < lo:
        raise ValueError(f"need 0 <= m <= n, got n={n}, m={m}")
    return n, m


@lru_cache(maxsize=None)
def _H_fraction(n: int, m: int) -> Fraction:
    # Eq. (B.16): H = (n+m-1)!! (n-m-1)!! / ((n+m)!! (n-m)!!)
    return Fraction(
        double_factorial(n + m - 1) * double_factorial(n - m - 1),
        double_factorial(n + m) * double_factorial(n - m),
    )


def H(n: int, m: int) -> float:
    """Hₙᵐ of Eq. (B.16), exact rational rounded once to float."""
    n, m = _check_nm(n, m)
    return float(_H_fraction(n, m))


def H_eq_2_33(n: int, m: int) -> float:
    """Hₙᵐ *as printed* in Eq. (2.33): (n+m+1)!!(n−m−1)!!/((n+m)!!(n−m)!!).

    Kept only to demonstrate the erratum (2.33 vs B.16); never used by the library.
    """
    n, m = _check_nm(n, m)
    return float(
        Fraction(
            double_factorial(n + m + 1) * double_factorial(n - m - 1),
            double_factorial(n + m) * double_factorial(n - m),
        )
    )


def K(n: int, m: int) -> float:
    """Kₙᵐ = (π/2)^((−1)^(n+m)) Hₙᵐ, Eq. (B.15) with H of Eq. (B.16)."""
    n, m = _check_nm(n, m)
    h = float(_H_fraction(n, m))
    # Eq. (B.15)
    return h * (math.pi / 2) if (n + m) % 2 == 0 else h * (2 / math.pi)


def inv_K_table(m: int, nmax: int) -> np.ndarray:
    """1/Kₙᵐ for n = m..nmax (float array), via 1/K = 2 r(n+m) r(n−m).

    r(p) = Γ(p/2+1)/Γ(p/2+1/2) obeys r(p+2) = r(p)(p+2)/(p+1), r(0) = 1/√π, r(1) = √π/2.
    Equivalent to Eqs. (B.15)-(B.16); usable for n far beyond the exact-integer range.
    """
    m, nmax = int(m), int(nmax)
    pmax = nmax + m
    r = np.empty(pmax + 1)
    r[0] = 1.0 / math.sqrt(math.pi)
    if pmax >= 1:
        r[1] = math.sqrt(math.pi) / 2.0
    for p in range(2, pmax + 1):
        r[p] = r[p - 2] * p / (p - 1)
    n = np.arange(m, nmax + 1)
    return 2.0 * r[n + m] * r[n - m]


# --------------------------------------------------------------------------------------
# P-bar (Eqs. B.6, B.8, B.10)
# --------------------------------------------------------------------------------------
def _pbar_mm_coeff(m: int) -> float:
    # P̄ₘᵐ(ν) = sqrt((2m+1) (2m-1)!!/(2m)!!) (1-ν²)^(m/2), from Eqs. (B.6), (B.8)
    c = 1.0
    for k in range(1, m + 1):
        c *= (2 * k - 1) / (2 * k)
    return math.sqrt((2 * m + 1) * c)


def pbar_table(nmax: int, m: int, nu) -> np.ndarray:
    """P̄ₙᵐ(ν) for n = m..nmax; returns shape (nmax−m+1,) + shape(nu).

    Upward recurrence in n, Eq. (B.10), from the closed form of P̄ₘᵐ.
    """
    nmax, m = _check_nm(nmax, m)
    nu = np.asarray(nu, dtype=float)
    out = np.empty((nmax - m + 1,) + nu.shape)
    s2 = np.clip((1.0 - nu) * (1.0 + nu), 0.0, None)  # 1-ν², accurate near |ν| = 1
    out[0] = _pbar_mm_coeff(m) * s2 ** (0.5 * m)
    if nmax >= m + 1:
        out[1] = math.sqrt(2 * m + 3) * nu * out[0]  # Eq. (B.10) at n = m
    for n in range(m + 1, nmax):
        a = math.sqrt((2 * n + 3) * (2 * n + 1) / ((n + 1) ** 2 - m * m))
        b = math.sqrt((n * n - m * m) / (4 * n * n - 1))
        out[n + 1 - m] = a * (nu * out[n - m] - b * out[n - 1 - m])  # Eq. (B.10)
    return out


def pbar(n: int, m: int, nu) -> np.ndarray:
    """Normalized associated Legendre function of the first kind P̄ₙᵐ(ν), Eqs. (B.6), (B.8).

    Dimensionless; vectorized over ``nu`` ∈ [−1, 1].  Parity P̄ₙᵐ(−ν) = (−1)^(n+m) P̄ₙᵐ(ν).
    """
    return pbar_table(n, m, nu)[-1]


def pbar_deriv(n: int, m: int, nu) -> np.ndarray:
    """dP̄ₙᵐ/dν from Eq. (B.18): (1−ν²) P̄' = √((2n+1)(n²−m²)/(2n−1)) P̄ₙ₋₁ᵐ − nν P̄ₙᵐ.

    At ν = ±1 the limits are returned: finite for m = 0 and m = 2, ±∞ for m = 1, 0 for
    m ≥ 3.  Accuracy degrades like ε/(1−ν²) very close to the endpoints.
    """
    n, m = _check_nm(n, m)
    nu = np.asarray(nu, dtype=float)
    tab = pbar_table(n, m, nu)
    prev = tab[-2] if n > m else np.zeros_like(nu)
    c = math.sqrt((2 * n + 1) * (n * n - m * m) / (2 * n - 1)) if n > m else 0.0
    num = c * prev - n * nu * tab[-1]  # Eq. (B.18)
    den = 1.0 - nu * nu
    end = den <= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(end, 0.0, num / np.where(end, 1.0, den))
    if np.any(end):
        sgn = np.where(nu > 0, 1.0, (-1.0) ** (n + m + 1))  # parity of the derivative
        if m == 0:
            lim = math.sqrt(2 * n + 1) * n * (n + 1) / 2.0
        elif m == 1:
            lim = -math.inf
        elif m == 2:
            rho = math.sqrt(math.factorial(n + 2) / (math.factorial(n - 2) * (2 * n + 1)))
            lim = -2.0 * ((n - 1) * n * (n + 1) * (n + 2) / 8.0) / rho
        else:
            lim = 0.0
        out = np.where(end, sgn * lim, out)
    return out


# --------------------------------------------------------------------------------------
# Q-bar (Eqs. B.7, B.9, B.13, B.20)
# --------------------------------------------------------------------------------------
_FORWARD_ETA_MAX = 0.1
_FORWARD_LOSS_MAX = 7.0  # nats: forward recurrence amplifies rounding by at most e^7 ≈ 1100


def _qbar_mm_small_eta(m: int, eta: np.ndarray) -> np.ndarray:
    """Q̄ₘᵐ(iη) from the s-form hypergeometric representation (see module docstring).

    For n = m: ₂F₁(a, 1/2; 1/2; s) = (1−s)^(−a) and the second series is
    ₂F₁(1, m+1; 3/2; s) with positive terms; accurate for s ≤ 0.01.
    """
    w = 1.0 / (1.0 + eta * eta)
    s = eta * eta * w
    term = np.ones_like(eta)
    tot = np.ones_like(eta)
    for k in range(400):
        term = term * (m + 1 + k) / (1.5 + k) * s
        tot = tot + term
        if np.all(term <= 1e-18 * tot):
            break
    invk = inv_K_table(m, m)[0]
    return w ** (-0.5 * m) - invk * w ** (0.5 * (m + 1)) * np.sqrt(s) * tot


def qbar_table(nmax: int, m: int, eta, *, start_at_m_minus_1: bool = False) -> np.ndarray:
    """Q̄ₙᵐ(iη) for n = m..nmax (or m−1..nmax); shape (rows,) + shape(eta).

    Stable for every η ≥ 0 (see module docstring): forward recurrence (Eq. B.13) where it
    loses at most e^7 in relative accuracy, backward ratio recurrence elsewhere.  Row
    n = m−1 (if requested, m ≥ 1) is Hsieh's Q̄ₘ₋₁ᵐ = (1+η²)^(−m/2) (Eq. 2.37).
    """
    nmax, m = _check_nm(nmax, m, allow_m_minus_1=True)
    eta = np.asarray(eta, dtype=float)
    if np.any(eta < 0) or not np.all(np.isfinite(eta)):
        raise ValueError("eta must be finite and >= 0")
    shape = eta.shape
    e = eta.ravel()
    nrow = nmax - m + 2  # rows n = m-1 .. nmax
    out = np.empty((nrow, e.size))
    out[0] = (1.0 + e * e) ** (-0.5 * m)  # Eq. (2.37); equals 1 for m = 0 (Q̄₋₁⁰ = 1)
    if nmax >= m:
        ninv = inv_K_table(m, nmax)  # 1/Kₙᵐ, n = m..nmax
        kfac = (2.0 * np.arange(m, nmax + 1) + 1.0) / ninv  # (2n+1) Kₙᵐ
        # Forward loss estimate: per step the dominant/minimal ratio grows by
        # exp(acosh(1 + cₙcₙ₊₁η²/2)), cₙ = (2n+1)Kₙᵐ (two-step eigenvalue of Eq. B.13;
        # → exp(2 asinh η) for large n).  Forward only where the total loss is <= e^7.
        cc = np.append(kfac[:-1] * kfac[1:], kfac[-1] ** 2 if kfac.size == 1 else kfac[-2] * kfac[-1])
        loss = np.zeros_like(e)
        for c2 in cc:
            loss += np.arccosh(1.0 + 0.5 * c2 * e * e)
        ash = np.arcsinh(e)
        fwd = (e <= _FORWARD_ETA_MAX) & (loss <= _FORWARD_LOSS_MAX)
        if np.any(fwd):
            ef = e[fwd]
            q = np.empty((nrow, ef.size))
            q[0] = out[0][fwd]
            q[1] = _qbar_mm_small_eta(m, ef)
            for i in range(1, nrow - 1):  # i is row of n = m-1+i; produce n+1
                n_idx = i - 1  # index into kfac for n = m + n_idx
                q[i + 1] = q[i - 1] - kfac[n_idx] * ef * q[i]  # Eq. (B.13)
            out[:, fwd] = q
        bwd = ~fwd
        if np.any(bwd):
            eb = e[bwd]
            # number of extra steps so that (ρ²)^L < 1e-17, ρ² = exp(-2 asinh η)
            extra = int(math.ceil(39.2 / (2.0 * float(np.min(ash[bwd]))))) + 10
            ntop = nmax + extra
            kf_all = (2.0 * np.arange(m, ntop + 1) + 1.0) / inv_K_table(m, ntop)
            # start from the asymptotic ratio 1/(η + √(1+η²))
            rho = 1.0 / (eb + np.sqrt(1.0 + eb * eb))
            ratios = np.empty((nmax - m + 1, eb.size))
            for n in range(ntop, m - 1, -1):
                rho = 1.0 / (kf_all[n - m] * eb + rho)  # Eq. (B.13) divided by Q̄ₙ
                if n <= nmax:
                    ratios[n - m] = rho
            qb = np.empty((nrow, eb.size))
            qb[0] = out[0][bwd]
            for i in range(1, nrow):
                qb[i] = qb[i - 1] * ratios[i - 1]
            out[:, bwd] = qb
    res = out if start_at_m_minus_1 else out[1:]
    return res.reshape((res.shape[0],) + shape)


def qbar(n: int, m: int, eta) -> np.ndarray:
    """Normalized associated Legendre function of the second kind Q̄ₙᵐ(iη), Eq. (B.7).

    Real and dimensionless; Q̄ₙᵐ(i0) = 1; vectorized over ``eta`` ≥ 0.
    Closed forms: Q̄₀⁰ = (2/π) arccot η, Q̄₁⁰ = 1 − η arccot η.
    """
    n, m = _check_nm(n, m)
    return qbar_table(n, m, eta)[-1]


def qbar_deriv(n: int, m: int, eta) -> np.ndarray:
    """dQ̄ₙᵐ(iη)/dη from Eq. (B.20): (1+η²) Q̄' = −[Q̄ₙ₊₁ᵐ/Kₙᵐ + (n+1) η Q̄ₙᵐ].

    Both terms have the same sign, so this is free of cancellation.  Q̄'(0) = −1/Kₙᵐ.
    """
    n, m = _check_nm(n, m)
    eta = np.asarray(eta, dtype=float)
    tab = qbar_table(n + 1, m, eta)
    invk = inv_K_table(m, n)[-1]
    return -(invk * tab[-1] + (n + 1) * eta * tab[-2]) / (1.0 + eta * eta)  # Eq. (B.20)


def q_at_i0(n: int, m: int) -> complex:
    """Qₙᵐ(i0), the normalizing constant of Eq. (B.9) (complex, exact up to rounding)."""
    n, m = _check_nm(n, m)
    ratio = double_factorial(n + m - 1) / double_factorial(n - m)
    phase = (-1) ** (m + n + 1) * (1j) ** (n + 1)
    if (m + n) % 2 == 0:
        return complex(math.pi / 2 * phase * ratio)  # Eq. (B.9), m+n even
    return complex(phase * ratio)  # Eq. (B.9), m+n odd
