r"""The upper rotor's co-state window: Λ's modes, e^{−Λs}, the window transform W(s), harmonic blocks.

The co-states of the upper rotor obey the backward equation ``−δ* + Λ δ = K f`` (eqs. 2.45, 3.4);
over the delay window ``d̄`` it gives the co-state the lower rotor feels (eqs. 3.35-3.36 in matrix
form)

.. math::

    c(t) = e^{-\Lambda\bar d}\,\delta_T + \int_0^{\bar d} e^{-\Lambda(\bar d-s)}\,K\,f(t-s)\,ds .

Every consumer of that window — the steady state and trim (App. D), the harmonic balance of
periodic systems (Chapter 5), the characteristic matrix and Floquet analysis (docs/analysis.md),
the solvers — takes its pieces from :class:`CostateWindow`: the decay ``e^{−Λs}``, the held-load
gain ``∫₀ˢ e^{−Λu} du K``, the steady co-state ``Λ⁻¹K f``, and the window transform

.. math::

    W(s) = \int_0^{\bar d} e^{-\Lambda(\bar d-\tau)} e^{-s\tau}\,d\tau
         = (\Lambda - sI)^{-1}\,(e^{-s\bar d} I - e^{-\Lambda\bar d})

(docs/analysis.md eq. 1.3) with its derivative, at complex ``s`` and at the azimuth harmonics
``s = ikΩ``.

**The modal rule** (:meth:`CostateModes.of`, one rule for every site that uses modes).
``Λ = V diag(μ) V⁻¹`` is used when the eigenvector matrix, its columns normalised to unit 2-norm,
has ``cond₂(V) ≤`` :data:`MODAL_CONDITION_MAX` ``= 1e8``; otherwise the functions fall back to
matrix exponentials (scipy's ``expm``, Van Loan block exponentials).  Why so: a function of Λ
formed in modal coordinates carries a relative error of about ``cond(V)·ε`` (ε = 2.2e-16), so 1e8
keeps it below ~2e-8, far below the discretisation errors it feeds, while the Peters–He
operators, which are similar to symmetric matrices but have far-from-orthogonal eigenvectors
(cond ≈ 5e5 at 20 axisymmetric states, 500 at 10), keep their exact, truly contracting modal form:
against a 40-digit reference, ``e^{−Λd̄}`` for 20 axisymmetric states (v = 0.1, d̄ = 10) has
relative error 8.6e-11 in modal form and 7.2e-8 by ``expm``; for ``examples/infinite_blade.toml``
3.8e-14 and 6.1e-14 (measured); repeated products of ``expm``'s ``e^{−Λh}`` lose digits to
transient growth (8e-7 relative after ten steps at 20 states, measured for the fast solver).
Normalising the columns makes the number a property of the basis, not of LAPACK's scaling.  A
defective or nearly defective Λ (a Jordan block) fails the test.  The eigenvalues are *real* when
``max |Im μ| ≤ 1e-12·max(1, max|μ|)``; then μ and V are taken real.  Otherwise the modes are
complex (the skewed wake of forward flight gives conjugate pairs): everything below is written in
complex modal form and returns real matrices where the quantity is real (``e^{−Λs}`` for a real Λ).

Two exponentials, kept apart so that results do not move: :meth:`CostateWindow.decay` is scipy's
``expm`` (the steady state, the FMU's initial co-state, the collocation kernels of the
characteristic roots), :meth:`CostateWindow.propagate` the modal form under the rule (the
solvers' propagator, the trim's harmonic balance, the monodromy collocation), as each site used
before the window had one home.

Units: spans ``s`` and the delay ``d̄`` in Ωt (rad of rotor azimuth), ``Λ`` and the Laplace variable
per unit Ωt; ``K`` maps the upper rotor's loads to co-state rates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["CostateWindow", "CostateModes", "decay_matrices", "MODAL_CONDITION_MAX", "REAL_SPECTRUM_TOL"]

#: Largest cond₂ of Λ's unit-column eigenvector matrix for which the modal form is used.
MODAL_CONDITION_MAX = 1e8
#: Eigenvalues count as real when every ``|Im μ|`` is at most this times ``max(1, max|μ|)``.
REAL_SPECTRUM_TOL = 1e-12

_SERIES = 1.0 / np.array([math.factorial(k + 1) for k in range(30)], dtype=float)  # 1/(k+1)!


def _phi1(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``φ₁(z) = (e^z − 1)/z`` and ``φ₁'(z)`` by their Taylor series (for ``|z| < 1``)."""
    z = np.asarray(z, dtype=complex)
    p = np.zeros_like(z)
    dp = np.zeros_like(z)
    zk = np.ones_like(z)
    for k in range(_SERIES.size):
        p = p + _SERIES[k] * zk
        if k + 1 < _SERIES.size:
            dp = dp + (k + 1) * _SERIES[k + 1] * zk
        zk = zk * z
    return p, dp


def _window_factors(mu, s, d: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Scalar window transforms for eigenvalues ``μ`` of ``Λ`` (docs/analysis.md eq. 1.4), broadcast.

    ``φ(μ, s) = ∫₀^d̄ e^{−μ(d̄−τ)} e^{−sτ} dτ = (e^{−sd̄} − e^{−μd̄})/(μ − s)`` and its derivative
    ``∂φ/∂s = (φ − d̄ e^{−sd̄})/(μ − s)``; near ``s = μ`` (``|z| < 1``, ``z = (μ − s)d̄``) the same
    functions as ``d̄ e^{−μd̄} φ₁(z)`` and ``−d̄² e^{−μd̄} φ₁'(z)``, free of cancellation.
    """
    mu = np.asarray(mu, dtype=complex)
    s = np.asarray(s, dtype=complex)
    z = (mu - s) * d
    es = np.broadcast_to(np.exp(-s * d), z.shape)
    em = np.broadcast_to(np.exp(-mu * d), z.shape)
    small = np.abs(z) < 1.0
    with np.errstate(invalid="ignore"):  # 0/0 at s = μ exactly (then es = em); the series replaces it
        phi = (es - em) / (mu - s)
        dphi = (phi - d * es) / (mu - s)
    if np.any(small):
        p, dp = _phi1(z[small])
        phi[small] = d * em[small] * p
        dphi[small] = -d * d * em[small] * dp
    return phi, dphi


@dataclass(frozen=True, eq=False)
class CostateModes:
    """``Λ = V diag(μ) V⁻¹`` under the modal rule of this module (build with :meth:`of`).

    Attributes
    ----------
    values : (nc,) array
        Eigenvalues μ (per unit Ωt); real dtype when the spectrum is real, else complex.
    vectors : (nc, nc) array
        Eigenvectors V, columns of unit 2-norm (real when the spectrum is real).
    inverse : (nc, nc) array
        V⁻¹.
    condition : float
        cond₂(V), at most :data:`MODAL_CONDITION_MAX`.
    """

    values: np.ndarray
    vectors: np.ndarray
    inverse: np.ndarray
    condition: float

    @classmethod
    def of(cls, generator) -> "CostateModes | None":
        """The modes of ``generator`` if they pass the rule (module docstring), else None."""
        Lam = np.asarray(generator, dtype=float)
        if Lam.size == 0:
            return None
        mu, V = np.linalg.eig(Lam)
        if np.abs(mu.imag).max(initial=0.0) <= REAL_SPECTRUM_TOL * max(1.0, np.abs(mu).max()):
            mu, V = mu.real, V.real
        V = V / np.linalg.norm(V, axis=0)
        cond = float(np.linalg.cond(V))
        if not math.isfinite(cond) or cond > MODAL_CONDITION_MAX:
            return None
        Vi = np.linalg.inv(V)
        for a in (mu, V, Vi):
            a.setflags(write=False)
        return cls(values=mu, vectors=V, inverse=Vi, condition=cond)

    @property
    def is_real(self) -> bool:
        """True when μ and V are real (a real diagonalising basis exists)."""
        return not np.iscomplexobj(self.values)

    def decay(self, spans) -> np.ndarray:
        """``e^{−Λs} = V diag(e^{−μs}) V⁻¹`` for a 1-D array of spans ``s`` (Ωt), shape (ns, nc, nc), real."""
        s = np.asarray(spans, dtype=float).reshape(-1)
        e = np.exp(-np.multiply.outer(s, self.values))  # (ns, nc)
        out = (self.vectors[None] * e[:, None, :]) @ self.inverse[None]
        return out.real if np.iscomplexobj(out) else out

    def window_factors(self, s, delay: float) -> tuple[np.ndarray, np.ndarray]:
        """``φ(μ_j, s)`` and ``∂φ/∂s`` (eq. 1.4) for complex ``s`` of any shape: shape s.shape + (nc,).

        ``W(s) = V diag(φ(μ, s)) V⁻¹`` and ``W'(s) = V diag(∂φ/∂s) V⁻¹``.
        """
        return _window_factors(self.values, np.asarray(s)[..., None], float(delay))


def decay_matrices(generator, spans, modes: CostateModes | None = None) -> np.ndarray:
    """``e^{−Λs}`` for a 1-D array of spans ``s`` (Ωt), shape (ns, nc, nc), real: in modal form when
    ``modes`` (from :meth:`CostateModes.of`) are given, else by ``scipy.linalg.expm`` per span."""
    s = np.atleast_1d(np.asarray(spans, dtype=float)).reshape(-1)
    if modes is not None:
        return modes.decay(s)
    G = np.asarray(generator, dtype=float)
    from scipy.linalg import expm  # on first use: importing coaxflow.config must not load scipy

    return np.stack([expm(-G * si) for si in s])


@dataclass(frozen=True)
class CostateWindow:
    """Backward co-state equation of the upper rotor, ``-δ* + Λ_v δ = K f`` (eqs. 2.45, 3.4).

    Attributes
    ----------
    generator : (nc, nc) array
        ``Λ_v = v M⁻¹D`` (nondimensional, per unit Ωt); stable in reverse time.
    forcing : (nc, nc) array
        ``K = M⁻¹D S`` with ``S = diag((−1)^{n+1})`` (eq. 2.45).
    state_map, input_map : (nc, n), (nc, p) arrays
        ``f = G x + H u``: the upper rotor's pressure coefficients (loads) in terms of the states
        and inputs at the same instant.

    The modal decomposition of Λ (:attr:`modes`) and the steady gain are computed once per
    window and cached on it.
    """

    generator: np.ndarray
    forcing: np.ndarray
    state_map: np.ndarray
    input_map: np.ndarray

    @property
    def size(self) -> int:
        return self.generator.shape[0]

    @cached_property
    def modes(self) -> CostateModes | None:
        """Λ's modes under the modal rule (module docstring), or None (then matrix exponentials)."""
        return CostateModes.of(self.generator)

    @cached_property
    def spectral_radius(self) -> float:
        """``max |μ|`` over the eigenvalues of Λ (per unit Ωt; 0 without co-states): the fastest
        co-state rate, which sizes quadrature panels over the window."""
        return float(np.max(np.abs(np.linalg.eigvals(self.generator)))) if self.size else 0.0

    @cached_property
    def steady_gain(self) -> np.ndarray:
        """``Λ⁻¹K``: the steady co-state of a constant load is ``Λ⁻¹K f`` (eqs. 4.65-4.66)."""
        gain = np.linalg.solve(self.generator, self.forcing)
        gain.setflags(write=False)
        return gain

    def decay(self, s) -> np.ndarray:
        """``e^{−Λ_v s}``, the homogeneous co-state propagator over a reverse-time span ``s`` (Ωt),
        by ``scipy.linalg.expm`` (the same exponential the steady state has always used).

        A scalar span gives (nc, nc); a 1-D array of spans (ns, nc, nc).  Real.  For the modal
        form under the rule of this module see :meth:`propagate`.
        """
        spans = np.asarray(s, dtype=float)
        out = decay_matrices(self.generator, spans)
        return out[0] if spans.ndim == 0 else out

    def propagate(self, spans) -> np.ndarray:
        """``e^{−Λ_v s}`` for a 1-D array of spans (Ωt), shape (ns, nc, nc), real: in modal form
        (``V diag(e^{−μs}) V⁻¹``, cheap for many spans and truly contracting) when Λ passes the modal
        rule, else as :meth:`decay`."""
        return decay_matrices(self.generator, spans, self.modes)

    def window_gain(self, s: float) -> np.ndarray:
        """``∫₀ˢ e^{−Λ_v u} du · K``: the co-state gain of a load held constant over span ``s``."""
        n = self.size
        # Van Loan block exponential: exp([[−Λ, K], [0, 0]] s) holds ∫ e^{−Λu} du K in its corner.
        blk = np.zeros((2 * n, 2 * n))
        blk[:n, :n] = -self.generator
        blk[:n, n:] = self.forcing
        from scipy.linalg import expm

        return expm(blk * s)[:n, n:]

    # ---- the window transform W(s) (docs/analysis.md §1) -----------------------------------
    def block_transform(self, s: complex, delay: float) -> tuple[np.ndarray, np.ndarray]:
        """``W(s)`` and ``W'(s)`` from ``exp`` of ``[[−Λ, I, 0], [0, −sI, I], [0, 0, −sI]]·d̄``
        (Van Loan, docs/analysis.md eq. 1.5): exact for any Λ, the fallback of the modal form."""
        m = self.size
        s = complex(s)
        I = np.eye(m)
        F = np.zeros((3 * m, 3 * m), dtype=complex)
        F[:m, :m] = -self.generator
        F[:m, m : 2 * m] = I
        F[m : 2 * m, m : 2 * m] = -s * I
        F[m : 2 * m, 2 * m :] = I
        F[2 * m :, 2 * m :] = -s * I
        from scipy.linalg import expm

        X = expm(F * float(delay))
        return X[:m, m : 2 * m], -X[:m, 2 * m :]

    def transform(self, s: complex, delay: float) -> np.ndarray:
        """``W(s) = ∫₀^d̄ e^{−Λ(d̄−τ)} e^{−sτ} dτ`` (nc × nc, complex; docs/analysis.md eq. 1.3).

        Parameters
        ----------
        s : complex
            Laplace variable (per unit Ωt).
        delay : float
            The window length d̄ (Ωt).
        """
        if self.size == 0:
            return np.zeros((0, 0), dtype=complex)
        modes = self.modes
        if modes is None:
            return self.block_transform(s, delay)[0]
        phi, _ = modes.window_factors(complex(s), delay)
        return (modes.vectors * phi) @ modes.inverse

    def transform_and_derivative(self, s: complex, delay: float) -> tuple[np.ndarray, np.ndarray]:
        """``W(s)`` and ``W'(s) = dW/ds`` (docs/analysis.md eqs. 1.3-1.5); see :meth:`transform`."""
        if self.size == 0:
            z = np.zeros((0, 0), dtype=complex)
            return z, z
        modes = self.modes
        if modes is None:
            return self.block_transform(s, delay)
        phi, dphi = modes.window_factors(complex(s), delay)
        V, Vi = modes.vectors, modes.inverse
        return (V * phi) @ Vi, (V * dphi) @ Vi

    def harmonic_transforms(self, delay: float, omega: float, ks) -> dict[int, np.ndarray]:
        """The azimuth-harmonic blocks ``{k: W(ikΩ)}`` for the harmonic numbers ``ks`` (Chapter 5).

        ``W(ikΩ) = ∫₀^d̄ e^{−Λ(d̄−s)} e^{−ikΩs} ds = e^{−ikΩd̄}(Λ − ikΩ)⁻¹(I − e^{−(Λ−ikΩ)d̄})`` is
        the window's action on harmonic k of the load; ``omega`` is Ω (per unit Ωt), ``delay`` d̄.
        """
        ks = [int(k) for k in np.atleast_1d(ks)]
        modes = self.modes
        if modes is None:
            return {k: self.block_transform(1j * k * omega, delay)[0] for k in ks}
        phi, _ = modes.window_factors(1j * float(omega) * np.array(ks, dtype=float), delay)
        V, Vi = modes.vectors, modes.inverse
        return {k: (V * g) @ Vi for k, g in zip(ks, phi)}
