r"""Periodic coefficients: matrix-valued trigonometric polynomials in the rotor azimuth.

With a finite number of blades the loads are sums over blades at the azimuths
``ψ_q = ±t + 2π(q−1)/Q`` (eqs. 5.10–5.11), so the matrices of the delay system depend on the
time ``t = Ωt`` through ``cos(kt)`` and ``sin(kt)`` (Chapter 5).  This module holds the algebra
the models use to write such coefficients and the real form the solvers read:

* :class:`Fourier` — a matrix (or scalar) trigonometric polynomial
  ``X(t) = Σ_{k=−K}^{K} X_k e^{ikωt}`` stored by its complex coefficients (``X_{−k} = conj(X_k)``
  for a real function).  Sums, products (the harmonic convolution ``(XY)_k = Σ_j X_j Y_{k−j}``)
  and matrix products are exact: products of trigonometric polynomials are trigonometric
  polynomials.
* :class:`Harmonics` — the real form ``X(t) = X̄ + Σ_{k∈K} [C_k cos(kωt) + S_k sin(kωt)]`` with
  only the harmonics that are present, which is what :class:`~coaxflow.system.DelaySystem`
  stores beside each block's mean.

Everything is nondimensional: ``t`` is the azimuth Ωt in radians, ω is the fundamental of the
declared period (ω = 1 for a period of one revolution, 2π).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import reduce

import numpy as np

__all__ = ["Fourier", "Harmonics", "fundamental_divisor", "sample_fourier"]


def _pad(c: np.ndarray, K: int) -> np.ndarray:
    k0 = (c.shape[0] - 1) // 2
    if k0 == K:
        return c
    out = np.zeros((2 * K + 1,) + c.shape[1:], dtype=complex)
    out[K - k0 : K + k0 + 1] = c
    return out


@dataclass(frozen=True, eq=False)
class Fourier:
    """A real trigonometric polynomial with matrix (or scalar) values, ``Σ_k X_k e^{ikωt}``.

    ``coef`` has shape ``(2K+1,) + value_shape``; entry ``K + k`` is ``X_k``.  Construct with
    :meth:`const`, :meth:`cos`, :meth:`sin` and combine with ``+``, ``−``, ``*`` (scalars, or a
    scalar :class:`Fourier` times anything: the harmonic product) and ``@`` (harmonic matrix
    product; plain arrays act as constants).
    """

    coef: np.ndarray

    # ---- construction -------------------------------------------------------------------
    @staticmethod
    def const(value) -> "Fourier":
        a = np.asarray(value, dtype=complex)
        return Fourier(a[None, ...].copy())

    @staticmethod
    def cos(k: int, phase: float = 0.0) -> "Fourier":
        """``cos(kωt + phase)`` (scalar)."""
        return Fourier._exp_pair(k, phase, sine=False)

    @staticmethod
    def sin(k: int, phase: float = 0.0) -> "Fourier":
        """``sin(kωt + phase)`` (scalar)."""
        return Fourier._exp_pair(k, phase, sine=True)

    @staticmethod
    def _exp_pair(k: int, phase: float, sine: bool) -> "Fourier":
        k = int(k)
        K = abs(k)
        c = np.zeros(2 * K + 1, dtype=complex)
        z = np.exp(1j * phase)
        if k == 0:
            c[0] = (np.sin(phase) if sine else np.cos(phase)) + 0j
            return Fourier(c)
        # cos(kθ + φ) = (e^{i(kθ+φ)} + e^{−i(kθ+φ)})/2, sin = (… − …)/(2i)
        if sine:
            c[K + k] += z / 2j
            c[K - k] += -np.conj(z) / 2j
        else:
            c[K + k] += z / 2
            c[K - k] += np.conj(z) / 2
        return Fourier(c)

    # ---- views ------------------------------------------------------------------------------
    @property
    def K(self) -> int:
        return (self.coef.shape[0] - 1) // 2

    @property
    def shape(self) -> tuple[int, ...]:
        return self.coef.shape[1:]

    @property
    def mean(self) -> np.ndarray:
        """The constant part ``X_0`` (real)."""
        return self.coef[self.K].real.copy()

    def coefficient(self, k: int) -> np.ndarray:
        return self.coef[self.K + k] if abs(k) <= self.K else np.zeros(self.shape, dtype=complex)

    def at(self, t, omega: float = 1.0) -> np.ndarray:
        """Values at times ``t`` (array), shape ``t.shape + value_shape`` (real)."""
        t = np.asarray(t, dtype=float)
        ks = np.arange(-self.K, self.K + 1)
        ph = np.exp(1j * omega * np.multiply.outer(t, ks))  # t.shape + (2K+1,)
        return np.tensordot(ph, self.coef, axes=([-1], [0])).real

    def trimmed(self, tol: float = 0.0) -> "Fourier":
        """Drop the highest harmonics whose coefficients are all ≤ ``tol`` in magnitude."""
        K = self.K
        while K > 0 and np.abs(self.coef[self.K - K]).max(initial=0.0) <= tol and np.abs(self.coef[self.K + K]).max(initial=0.0) <= tol:
            K -= 1
        return Fourier(self.coef[self.K - K : self.K + K + 1].copy())

    # ---- algebra ----------------------------------------------------------------------------
    def _binary(self, other, fn) -> "Fourier":
        o = other if isinstance(other, Fourier) else Fourier.const(other)
        K = max(self.K, o.K)
        return Fourier(fn(_pad(self.coef, K), _pad(o.coef, K)))

    def __add__(self, other):
        return self._binary(other, np.add)

    __radd__ = __add__

    def __sub__(self, other):
        return self._binary(other, np.subtract)

    def __rsub__(self, other):
        return self._binary(other, lambda a, b: b - a)

    def __neg__(self):
        return Fourier(-self.coef)

    def __mul__(self, other):
        if isinstance(other, Fourier):
            return _convolve(self, other, lambda a, b: a * b)
        if isinstance(other, (int, float, complex, np.number)):
            return Fourier(self.coef * other)
        return NotImplemented  # e.g. a LinearForm: its __rmul__ applies the product per block

    __rmul__ = __mul__

    def __matmul__(self, other):
        if isinstance(other, Fourier):
            return _convolve(self, other, lambda a, b: a @ b)
        if isinstance(other, np.ndarray):
            return Fourier(self.coef @ other)
        return NotImplemented

    def __rmatmul__(self, other):
        return Fourier(np.asarray(other) @ self.coef)

    def keep_multiples(self, q: int, *, check: float) -> "Fourier":
        """Zero every harmonic that is not a multiple of ``q``, after checking it is ≤ ``check``.

        A sum over ``q`` identical, equally spaced blades keeps only the harmonics that are
        multiples of ``q`` (``Σ_q e^{ik·2π(q−1)/Q} = Q`` if Q divides k, else 0); computed
        numerically the others cancel to round-off, and this makes that exact.  Raises
        ``ArithmeticError`` if a discarded coefficient exceeds ``check`` (it would not be
        round-off).
        """
        K = self.K
        out = self.coef.copy()
        worst = 0.0
        for k in range(1, K + 1):
            if k % q:
                worst = max(worst, float(np.abs(out[K + k]).max(initial=0.0)), float(np.abs(out[K - k]).max(initial=0.0)))
                out[K + k] = 0.0
                out[K - k] = 0.0
        if worst > check:
            raise ArithmeticError(f"a harmonic that is not a multiple of {q} has magnitude {worst:.3g} > {check:.3g}")
        return Fourier(out).trimmed()

    __array_ufunc__ = None  # ``ndarray @ Fourier`` defers to __rmatmul__

    def real_form(self, tol: float = 0.0) -> tuple[np.ndarray, "Harmonics"]:
        """``(mean, harmonics)`` with harmonics whose coefficients exceed ``tol`` (absolute)."""
        K = self.K
        ks, cs, ss = [], [], []
        for k in range(1, K + 1):
            ck = self.coef[K + k]
            if np.abs(ck).max(initial=0.0) > tol or np.abs(self.coef[K - k]).max(initial=0.0) > tol:
                ks.append(k)
                cs.append(2.0 * ck.real)
                ss.append(-2.0 * ck.imag)
        return self.mean, Harmonics.from_lists(ks, cs, ss, self.shape)


def _convolve(a: Fourier, b: Fourier, op) -> Fourier:
    """The harmonic product: coefficient ``k`` of ``a·b`` is ``Σ_j op(a_j, b_{k−j})``."""
    Ka, Kb = a.K, b.K
    K = Ka + Kb
    first = op(a.coef[0], b.coef[0])
    out = np.zeros((2 * K + 1,) + np.shape(first), dtype=complex)
    for i in range(2 * Ka + 1):
        ai = a.coef[i]
        if not np.any(ai):
            continue
        for j in range(2 * Kb + 1):
            bj = b.coef[j]
            if np.any(bj):
                out[i + j] += op(ai, bj)
    return Fourier(out)


@dataclass(frozen=True, eq=False)
class Harmonics:
    """Real harmonic parts ``Σ_{k∈ks} [C_k cos(kωt) + S_k sin(kωt)]`` of a block (mean kept apart).

    ``ks`` are the harmonic numbers present (ascending, ≥ 1); ``cos`` and ``sin`` have shape
    ``(len(ks),) + value_shape``.
    """

    ks: tuple[int, ...]
    cos: np.ndarray
    sin: np.ndarray

    @staticmethod
    def none(shape) -> "Harmonics":
        z = np.zeros((0,) + tuple(shape))
        z.setflags(write=False)
        return Harmonics((), z, z)

    @staticmethod
    def from_lists(ks, cs, ss, shape) -> "Harmonics":
        if not ks:
            return Harmonics.none(shape)
        c = np.array(cs, dtype=float).reshape((len(ks),) + tuple(shape))
        s = np.array(ss, dtype=float).reshape((len(ks),) + tuple(shape))
        for a in (c, s):
            a.setflags(write=False)
        return Harmonics(tuple(int(k) for k in ks), c, s)

    def __bool__(self) -> bool:
        return bool(self.ks)

    def at(self, t, omega: float = 1.0) -> np.ndarray:
        """``Σ_k C_k cos(kωt) + S_k sin(kωt)`` at times ``t``, shape ``t.shape + value_shape``."""
        t = np.asarray(t, dtype=float)
        if not self.ks:
            return np.zeros(t.shape + self.cos.shape[1:])
        arg = omega * np.multiply.outer(t, np.asarray(self.ks, dtype=float))
        return np.tensordot(np.cos(arg), self.cos, axes=([-1], [0])) + np.tensordot(np.sin(arg), self.sin, axes=([-1], [0]))

    def derivative_at(self, t, omega: float = 1.0) -> np.ndarray:
        """Time derivative ``d/dt`` of :meth:`at`."""
        t = np.asarray(t, dtype=float)
        if not self.ks:
            return np.zeros(t.shape + self.cos.shape[1:])
        kw = omega * np.asarray(self.ks, dtype=float)
        arg = np.multiply.outer(t, kw)
        return np.tensordot(-np.sin(arg) * kw, self.cos, axes=([-1], [0])) + np.tensordot(np.cos(arg) * kw, self.sin, axes=([-1], [0]))

    def max_abs(self) -> float:
        return float(max(np.abs(self.cos).max(initial=0.0), np.abs(self.sin).max(initial=0.0)))


#: Coefficients of a sampled block below this fraction of its largest value are the discrete
#: transform's round-off (a few ε times the number of samples) and are set to zero.
CHOP = 1e-13


def sample_fourier(values: np.ndarray, *, check: float = 1e-12) -> Fourier:
    """Harmonic coefficients of a real periodic function from ``L = 2K + 3`` equispaced samples.

    ``values`` has shape ``(L,) + value_shape``: the function at ``t_l = l·T/L``, l = 0..L−1, over
    one period T.  A trigonometric polynomial of degree ≤ K is recovered exactly (the discrete
    Fourier transform of enough samples has no aliasing); the two extra samples let the top
    coefficient (degree K + 1) be checked: it must vanish to ``check`` relative to the largest
    coefficient, or the assumed degree was too low (``ArithmeticError``).  Coefficients below
    :data:`CHOP` times the largest sample are round-off and are zeroed, so a constant block comes
    out exactly constant.
    """
    L = values.shape[0]
    if L % 2 == 0 or L < 3:
        raise ValueError("sample_fourier needs an odd number of samples ≥ 3")
    K = (L - 3) // 2
    spec = np.fft.fft(values, axis=0) / L  # spec[k] = coefficient of e^{ikωt}, spec[L−k] of e^{−ikωt}
    top = max(float(np.abs(spec[K + 1]).max(initial=0.0)), float(np.abs(spec[L - K - 1]).max(initial=0.0)))
    scale = max(float(np.abs(spec).max(initial=0.0)), 1e-300)
    if top > check * scale:
        raise ArithmeticError(f"periodic coefficients have harmonics above degree {K} ({top:.3g} vs {scale:.3g})")
    coef = np.concatenate([spec[L - K :][:], spec[: K + 1]], axis=0)  # k = −K..−1, 0..K
    coef[np.abs(coef) <= CHOP * float(np.abs(values).max(initial=0.0))] = 0.0
    return Fourier(coef).trimmed()


def fundamental_divisor(ks) -> int:
    """gcd of the harmonic numbers present (the coefficients' period is the declared one / gcd)."""
    ks = [int(k) for k in ks if k]
    return reduce(math.gcd, ks) if ks else 0


