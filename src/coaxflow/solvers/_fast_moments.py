"""Exact moment integrals of the ``fast`` scheme (§3.2): transitions, holds and window moments.

* :func:`chain_moments`: ``e^Z`` and ``∫₀¹ e^{Z(1−s)} s^k ds`` from one Van Loan block exponential
  (the state step over constant coefficients);
* :func:`decay_moments`: ``∫₀¹ e^{−Zu} u^q du`` (the window's kernel ``e^{−Λu}K`` against the
  load interpolants);
* :func:`step_moments_constant`, :func:`step_moments_periodic`: the transition over a step
  against a held signal (a polynomial in time times a block), for constant coefficients in
  closed form, for periodic ones by Gauss–Legendre collocation of the adjoint transition
  (below); :func:`step_moments_periodic_ivp` is the former way, the variational equations by
  DOP853 at rtol 1e-13 with a Python right-hand side, kept as the reference the tests compare with;
* the interpolation bases: :data:`STENCILS` (the load's Lagrange stencils, in the kernel's
  ``stencil_type`` order), :func:`lagrange`, :data:`HERMITE`.

Dimensionless: every integral is over a step or part of it, in units of the step ``h``
(arguments say where).  Used by :mod:`coaxflow.solvers._fast_plan` and
:mod:`coaxflow.solvers._fast_window`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

__all__ = ["STENCILS", "HERMITE", "lagrange", "chain_moments", "decay_moments", "step_moments_constant",
           "TrigMatrix", "step_moments_periodic", "step_moments_periodic_ivp"]

#: The load stencils ``(offset, degree)``: nodes ``j+offset … j+offset+degree`` for interval
#: ``[t_j, t_{j+1}]``, indexed as the kernel's ``stencil_type(offset, degree)``.
STENCILS = [(0, 1), (-1, 2), (0, 2), (-2, 3), (-1, 3), (0, 3)]
#: The cubic Hermite basis h00, h10, h01, h11 in powers σ⁰..σ³ (the h factors of h10, h11 applied apart).
HERMITE = np.array([
    [1.0, 0.0, -3.0, 2.0],
    [0.0, 1.0, -2.0, 1.0],
    [0.0, 0.0, 3.0, -2.0],
    [0.0, 0.0, -1.0, 1.0],
])


def lagrange(offset: int, deg: int) -> np.ndarray:
    """Monomial coefficients ``c[k, q]`` of the Lagrange basis ``ℓ_k(σ) = Σ_q c[k,q] σ^q`` on the
    nodes ``σ = offset … offset+deg`` (shape (deg+1, 4))."""
    nodes = np.arange(offset, offset + deg + 1, dtype=float)
    out = np.zeros((deg + 1, 4))
    for k in range(deg + 1):
        poly = np.array([1.0])
        for i in range(deg + 1):
            if i != k:
                poly = np.convolve(poly, np.array([-nodes[i], 1.0])) / (nodes[k] - nodes[i])
        out[k, : poly.size] = poly
    return out


def chain_moments(Z: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """``e^Z`` and ``M_k = ∫₀¹ e^{Z(1−s)} s^k ds`` (k = 0..3) from one Van Loan block exponential.

    The exponential of the block matrix with ``Z`` in the corner and identities on the
    superdiagonal holds ``∫₀¹ e^{Z(1−s)} s^{k}/k! ds`` in block (0, k+1).
    """
    n = Z.shape[0]
    blk = np.zeros((5 * n, 5 * n))
    blk[:n, :n] = Z
    for k in range(4):
        blk[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n] = np.eye(n)
    ex = scipy.linalg.expm(blk)
    moments = [math.factorial(k) * ex[:n, (k + 1) * n : (k + 2) * n] for k in range(4)]
    return ex[:n, :n], moments


def decay_moments(Z: np.ndarray) -> list[np.ndarray]:
    """``∫₀¹ e^{−Zu} u^q du`` for q = 0..3 (σ = 1 − s in the chain moments of −Z)."""
    _, m = chain_moments(-Z)
    return [sum(math.comb(q, k) * (-1) ** k * m[k] for k in range(q + 1)) for q in range(4)]


def step_moments_constant(A, cols_list, L: float, h: float, polys) -> list[np.ndarray]:
    """``∫₀ᴸ e^{A(L−τ)} F ℓ(τ) dτ`` for constant ``F`` (each of ``cols_list``) and polynomials ℓ.

    ``polys[i]`` holds the coefficients of ℓ_i in powers of ``τ/h`` (degree ≤ 3).  Returns the
    list of ``Σ_q polys[i][q] (L/h)^q · L M_q(AL) @ F_i``.
    """
    _, M = chain_moments(A * L)
    r = L / h
    out = []
    for F, poly in zip(cols_list, polys):
        Jm = sum(poly[q] * r**q * L * M[q] for q in range(4) if poly[q] != 0.0)
        out.append(Jm @ F if not np.isscalar(Jm) else np.zeros((A.shape[0], F.shape[1])))
    return out


class TrigMatrix:
    """A matrix trigonometric polynomial ``M̄ + Σ_k [C_k cos(kωt) + S_k sin(kωt)]`` evaluated fast."""

    def __init__(self, mean, harmonics, omega):
        self.mean = np.ascontiguousarray(mean, dtype=float)
        self.ks = np.asarray(harmonics.ks, dtype=float)
        self.cs = np.concatenate([harmonics.cos, harmonics.sin]) if harmonics.ks else None
        self.omega = omega

    def __call__(self, t):
        if self.cs is None:
            return self.mean
        arg = self.omega * t * self.ks
        w = np.concatenate([np.cos(arg), np.sin(arg)])
        return self.mean + np.tensordot(w, self.cs, axes=1)

    def at(self, times) -> np.ndarray:
        """The matrix at each of a 1-D array of times: shape (len(times), rows, cols)."""
        times = np.asarray(times, dtype=float)
        out = np.broadcast_to(self.mean, (times.size, *self.mean.shape)).copy()
        if self.cs is not None:
            arg = self.omega * times[:, None] * self.ks[None, :]
            w = np.concatenate([np.cos(arg), np.sin(arg)], axis=1)
            out += np.tensordot(w, self.cs, axes=1)
        return out

    def bound(self) -> float:
        """An upper bound of ``max_t ‖M(t)‖_∞`` (the row sums of |M̄| + Σ_k (|C_k| + |S_k|))."""
        total = np.abs(self.mean)
        if self.cs is not None:
            total = total + np.abs(self.cs).sum(axis=0)
        return float(total.sum(axis=1).max()) if total.size else 0.0

    @property
    def top_frequency(self) -> float:
        """The highest angular frequency ``k ω`` present (0 for a constant)."""
        return float(self.omega * self.ks.max()) if self.cs is not None else 0.0


#: Gauss–Legendre nodes per collocation interval.  The adjoint transition over an interval of
#: "width" ρ = L·max(‖A‖₂, kω) ≤ RHO_MAX is interpolated to ~(ρ/2)^G/G! ≤ 1e-15 by G = 16 nodes.
COLLOCATION_NODES = 16
#: Widest interval (in the sense above) taken in one piece; wider steps are cut into pieces.
RHO_MAX = 1.6
#: Picard sweeps allowed per piece (each contracts by ρ/k at sweep k; ~20 suffice at ρ = 1.6).
MAX_SWEEPS = 60


def _collocation_rule(G: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes ``c`` and weights ``b`` of G-point Gauss–Legendre on [0, 1] and the backward
    integration matrix ``R[i, j] = ∫_{c_i}^1 ℓ_j(s) ds`` of its Lagrange basis ℓ_j.

    From the Legendre expansion ``ℓ_j(x) = w_j Σ_k (k + ½) P_k(x_j) P_k(x)`` on [−1, 1] (exact,
    since the rule integrates degree 2G − 2) and ``∫_{−1}^x P_k = (P_{k+1} − P_{k−1})/(2k + 1)``:
    no Vandermonde matrix, so R is accurate to round-off at any G.
    """
    x, w = np.polynomial.legendre.leggauss(G)
    Pk = np.stack([np.polynomial.legendre.legval(x, np.eye(G + 1)[k]) for k in range(G + 1)])  # (G+1, G) P_k(x_i)
    Ik = np.empty((G, G))  # ∫_{-1}^{x_i} P_k, k = 0..G-1
    Ik[0] = x + 1.0
    for k in range(1, G):
        Ik[k] = (Pk[k + 1] - Pk[k - 1]) / (2 * k + 1)
    coef = w[None, :] * ((np.arange(G) + 0.5)[:, None] * Pk[:G])  # coef[k, j] = w_j (k+½) P_k(x_j)
    fwd = 0.5 * (Ik.T @ coef)  # ∫_0^{c_i} ℓ_j on [0, 1]
    b = 0.5 * w
    return 0.5 * (x + 1.0), b, b[None, :] - fwd


_RULE: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _adjoint_at_nodes(A: TrigMatrix, t0: float, L: float, G: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``Ψ(τ_g) = Φ(t0 + L, τ_g)`` at the G Gauss nodes of [t0, t0 + L] and ``Φ(t0 + L, t0)``.

    Gauss–Legendre collocation of ``dΨ/dτ = −Ψ A(τ)``, ``Ψ(t0 + L) = I`` (the adjoint of the
    variational equation ``Ẇ = A W``), solved by Picard sweeps
    ``Ψ_i ← I + L Σ_j R_ij Ψ_j A(τ_j)``, each two batched products, until a sweep changes
    nothing above round-off.  Returns ``(τ, L b, Ψ, Φ)``: the nodes, the quadrature weights, Ψ
    of shape (G, n, n) and ``Φ(t0 + L, t0) = I + L Σ_j b_j Ψ_j A(τ_j)``.
    """
    c, b, R = _rule(G)
    tau = t0 + L * c
    Ag = A.at(tau)
    n = Ag.shape[1]
    eye = np.eye(n)
    Psi = np.broadcast_to(eye, Ag.shape).copy()
    LR = L * R
    flat = (G, n * n)
    tol = 4.0 * np.finfo(float).eps
    for _ in range(MAX_SWEEPS):
        new = (LR @ (Psi @ Ag).reshape(flat)).reshape(Ag.shape)
        new += eye
        change = float(np.max(np.abs(new - Psi)))
        Psi = new
        if change <= tol * max(1.0, float(np.max(np.abs(Psi)))):
            break
    else:
        raise ArithmeticError(f"fast: the step matrices did not converge over [{t0:.6g}, {t0 + L:.6g}] (collocation)")
    Phi = eye + L * (b @ (Psi @ Ag).reshape(flat)).reshape(n, n)
    return tau, L * b, Psi, Phi


def _norm_estimate(A: TrigMatrix, t0: float, L: float) -> float:
    """About ``max_τ ‖A(τ)‖₂`` over [t0, t0 + L]: power iterations on ``AᵀA`` at the Gauss nodes,
    with a margin of 25 % (never above the bound :meth:`TrigMatrix.bound`)."""
    c = _rule(COLLOCATION_NODES)[0]
    Ag = A.at(t0 + L * c)
    v = np.ones((Ag.shape[0], Ag.shape[2], 1))
    est = 0.0
    for _ in range(12):
        w = np.swapaxes(Ag, 1, 2) @ (Ag @ v)
        norm = np.sqrt(np.sum(w * w, axis=(1, 2)))
        if not np.all(norm > 0.0):
            return A.bound()
        est = float(np.sqrt(np.max(norm / np.sqrt(np.sum(v * v, axis=(1, 2))))))
        v = w / norm[:, None, None]
    return min(1.25 * est, A.bound())


def _rule(G: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if G not in _RULE:
        _RULE[G] = _collocation_rule(G)
    return _RULE[G]


def step_moments_periodic(n: int, t0: float, L: float, h: float, blocks, cache) -> tuple[np.ndarray, list[np.ndarray]]:
    """Transition ``Φ(t0+L, t0)`` and ``∫_{t0}^{t0+L} Φ(t0+L, τ) F_i(τ) ℓ_i((τ−t0)/h) dτ``.

    ``n``: the number of states; ``cache["A"]``: the state matrix ``A(τ)`` (a :class:`TrigMatrix`).
    ``blocks`` lists ``(F, poly)``: a key of ``cache`` (a :class:`TrigMatrix` of a block at the
    needed columns) and a polynomial ℓ in powers of ``(τ − t0)/h``.

    The step is cut into pieces of width ρ ≤ :data:`RHO_MAX` (ρ from :func:`_norm_estimate` and the
    highest frequency; one piece at Q = 3, M = 6, two at Q = 4, M = 16); on each the adjoint
    transition is found at Gauss nodes by :func:`_adjoint_at_nodes` and the moments are the
    Gauss quadrature of ``Ψ(τ) F(τ) ℓ(τ)`` (exact to round-off: the integrand is entire and the
    rule of degree 31), carried to ``t0 + L`` by the transitions of the pieces after it.  The
    same integrals as :func:`step_moments_periodic_ivp` (there by DOP853 at rtol 1e-13): the
    tests hold them within 1e-12 of each other.
    """
    A = cache["A"]
    rho = L * max(_norm_estimate(A, t0, L), A.top_frequency, *(cache[key].top_frequency for key, _ in blocks))
    pieces = max(1, math.ceil(rho / RHO_MAX))
    polys = [np.asarray(pl, dtype=float) for _, pl in blocks]
    keys = list(dict.fromkeys(key for key, _ in blocks))
    total = [np.zeros((n, cache[key].mean.shape[1])) for key, _ in blocks]
    Phi = np.eye(n)
    span = L / pieces
    for k in reversed(range(pieces)):  # from the last piece back: Phi = Φ(t0 + L, start of piece k)
        a = t0 + k * span
        tau, wq, Psi, Phik = _adjoint_at_nodes(A, a, span, COLLOCATION_NODES)
        s = (k * span + span * _rule(COLLOCATION_NODES)[0]) / h  # not (τ − t0)/h: t0 ≫ L would cost digits
        pw = np.stack([np.ones_like(s), s, s * s, s * s * s])  # (4, G)
        PsiF = {key: Psi @ cache[key].at(tau) for key in keys}  # (G, n, cols)
        for i, ((key, _), pl) in enumerate(zip(blocks, polys)):
            weights = wq * (pl @ pw)
            if np.any(weights != 0.0):
                total[i] += Phi @ np.tensordot(weights, PsiF[key], axes=1)
        Phi = Phi @ Phik
    return Phi, total


def step_moments_periodic_ivp(n: int, t0: float, L: float, h: float, blocks, cache) -> tuple[np.ndarray, list[np.ndarray]]:
    """The reference for :func:`step_moments_periodic` (its former implementation, kept for the tests).

    The variational equations ``Ẇ = A(τ)W + [0, F(τ)ℓ(τ)]``, ``W(t0) = [I, 0]`` are integrated
    with DOP853 (rtol 1e-13) and a Python right-hand side: the moments are exact to ~1e-13.
    """
    import scipy.integrate

    A = cache["A"]
    Fs = [cache[key] for key, _ in blocks]
    widths = [F.mean.shape[1] for F in Fs]
    ncol = n + sum(widths)
    polys = [np.asarray(pl, dtype=float) for _, pl in blocks]
    # group the blocks by their trig matrix, so each matrix is evaluated once per call
    groups: dict[str, list[tuple[int, int, np.ndarray]]] = {}
    o = n
    for (key, _), wd, pl in zip(blocks, widths, polys):
        groups.setdefault(key, []).append((o, wd, pl))
        o += wd

    def rhs(tau, w):
        W = w.reshape(n, ncol)
        out = A(tau) @ W
        s = (tau - t0) / h
        pw = np.array([1.0, s, s * s, s * s * s])
        for key, items in groups.items():
            Fm = cache[key](tau)
            for o_, wd, pl in items:
                lv = float(pl @ pw)
                if lv != 0.0:
                    out[:, o_ : o_ + wd] += lv * Fm
        return out.ravel()

    w0 = np.zeros((n, ncol))
    w0[:, :n] = np.eye(n)
    sol = scipy.integrate.solve_ivp(rhs, (t0, t0 + L), w0.ravel(), method="DOP853", rtol=1e-13, atol=1e-15)
    if not sol.success:
        raise ArithmeticError(f"fast: step matrices could not be integrated ({sol.message})")
    W = sol.y[:, -1].reshape(n, ncol)
    out, o = [], n
    for wd in widths:
        out.append(W[:, o : o + wd].copy())
        o += wd
    return W[:, :n].copy(), out
