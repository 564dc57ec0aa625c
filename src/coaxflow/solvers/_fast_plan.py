"""Precomputation of the ``fast`` solver: exact step matrices and window weights, flat-packed.

See :mod:`coaxflow.solvers.fast` for the scheme.  This module computes, once per
(system, dt, δ_T[, outputs]):

* the grid: ``h`` (``dt``, or the divisor of the dynamics period nearest to it), the delay
  ``d̄ = (N + φ) h`` with ``N`` whole steps and a fraction ``φ ∈ [0, 1)``, the ``P`` azimuth
  phases of periodic coefficients;
* per phase ``p``: the transition ``Φ_p`` over the step and the exact integrals of the transition
  against each held signal — the delayed states, the co-state (cubic Hermite in value and
  slope), the inputs (Lagrange cubics), ``E_T δ_T`` — by one Van Loan block exponential for
  constant coefficients, or by integrating the variational equations (DOP853 at 1e-13) over the
  step for periodic ones;
* the window: moments ``h ∫ e^{−Λhσ} σ^q dσ`` over full and partial intervals, propagators
  ``e^{−Λ a h}`` (contracting), the standard weight of every stored load node, the interior
  pattern ``W_k = e^{−Λ(k−k_lo)h} X`` that the sliding block sums use, the transient variants of
  the implicit newest-load coupling near ``t = 0`` (and ``t = d̄`` when it is a node);
* with a fractional delay, the exact treatment of the step that contains ``d̄`` (the delayed
  states kink there and the co-state's slope jumps);

and packs them into the flat arrays read by :mod:`coaxflow.solvers._fast_kernel`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.integrate
import scipy.linalg

from coaxflow.solvers import _fast_kernel as K
from coaxflow.system import DelaySystem

__all__ = ["FastPlan", "build_plan", "step_grid", "window_steps", "MIN_WINDOW_STEPS", "StepGrid", "SLIDING_MIN"]

#: The delay must span at least this many steps (a cubic needs four nodes per segment).
MIN_WINDOW_STEPS = 4
#: Interior windows shorter than this are summed directly (cheaper than the block sums).
SLIDING_MIN = 16

_TYPES = [(0, 1), (-1, 2), (0, 2), (-2, 3), (-1, 3), (0, 3)]  # (offset, degree), see stencil_type
_HERMITE = np.array([  # h00, h10, h01, h11 in powers σ⁰..σ³ (the h factors of h10, h11 applied apart)
    [1.0, 0.0, -3.0, 2.0],
    [0.0, 1.0, -2.0, 1.0],
    [0.0, 0.0, 3.0, -2.0],
    [0.0, 0.0, -1.0, 1.0],
])


class _StepError(ValueError):
    """A step fast cannot use; ``suggested`` is a step that works (or None)."""

    def __init__(self, message: str, suggested: float | None = None):
        super().__init__(message)
        self.suggested = suggested


@dataclass(frozen=True)
class StepGrid:
    """The grid ``fast`` uses: step ``h``, delay ``d̄ = (N + φ) h``, ``P`` phases of the period."""

    h: float
    N: int
    phi: float
    P: int
    period: float | None


def step_grid(delay: float, dt: float, period: float | None = None) -> StepGrid:
    """The grid for a step ``dt`` (see :class:`StepGrid`); ``ValueError`` naming a dt that works.

    Rules: the delay must span at least :data:`MIN_WINDOW_STEPS` steps (any ``dt ≤ d̄/4``; its
    fractional part is handled); with periodic coefficients ``dt`` must divide the period
    ``T`` of the dynamics (2π/Q for Q blades), so that each step sees one of ``P = T/dt`` phases.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise _StepError(f"dt must be a positive finite step, got {dt}")
    P = 1
    h = float(dt)
    if period is not None:
        P = round(period / dt)
        if P < 1 or abs(P * dt - period) > 1e-9 * period:
            P2 = max(1, math.ceil(period / dt))
            raise _StepError(
                f"method 'fast' needs dt to divide the period of the periodic coefficients, T = {period:.10g} "
                f"(T/dt = {period / dt:.6g}); use dt = T/P, e.g. dt = {period / P2:.10g} (P = {P2})",
                period / P2,
            )
        h = period / P
    ratio = delay / h
    N = math.floor(ratio + 1e-9)
    phi = ratio - N
    if phi < 1e-9:
        phi = 0.0
    if N < MIN_WINDOW_STEPS:
        hint = delay / MIN_WINDOW_STEPS
        if period is not None:
            hint = period / math.ceil(period / hint)
        raise _StepError(
            f"method 'fast' needs at least {MIN_WINDOW_STEPS} steps per delay: d̄/dt = {ratio:.6g} "
            f"(d̄ = {delay:g}, dt = {h:g}); use dt ≤ {delay / MIN_WINDOW_STEPS:.6g}" + (f", e.g. dt = {hint:.10g}" if period is not None else ""),
            hint,
        )
    return StepGrid(h=h, N=int(N), phi=float(phi), P=int(P), period=period)


def window_steps(delay: float, dt: float) -> int:
    """Whole steps ``N`` in the delay for step ``dt`` (``ValueError`` if ``d̄/dt < 4``)."""
    return step_grid(delay, dt).N


def _lagrange(offset: int, deg: int) -> np.ndarray:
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


def _chain_moments(Z: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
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


def _decay_moments(Z: np.ndarray) -> list[np.ndarray]:
    """``∫₀¹ e^{−Zu} u^q du`` for q = 0..3 (σ = 1 − s in the chain moments of −Z)."""
    _, m = _chain_moments(-Z)
    return [sum(math.comb(q, k) * (-1) ** k * m[k] for k in range(q + 1)) for q in range(4)]


def _step_moments_constant(A, cols_list, L: float, h: float, polys) -> list[np.ndarray]:
    """``∫₀ᴸ e^{A(L−τ)} F ℓ(τ) dτ`` for constant ``F`` (each of ``cols_list``) and polynomials ℓ.

    ``polys[i]`` holds the coefficients of ℓ_i in powers of ``τ/h`` (degree ≤ 3).  Returns the
    list of ``Σ_q polys[i][q] (L/h)^q · L M_q(AL) @ F_i``.
    """
    _, M = _chain_moments(A * L)
    r = L / h
    out = []
    for F, poly in zip(cols_list, polys):
        Jm = sum(poly[q] * r**q * L * M[q] for q in range(4) if poly[q] != 0.0)
        out.append(Jm @ F if not np.isscalar(Jm) else np.zeros((A.shape[0], F.shape[1])))
    return out


class _TrigMatrix:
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


def _step_moments_periodic(system: DelaySystem, t0: float, L: float, h: float, blocks, cache) -> tuple[np.ndarray, list[np.ndarray]]:
    """Transition ``Φ(t0+L, t0)`` and ``∫_{t0}^{t0+L} Φ(t0+L, τ) F_i(τ) ℓ_i((τ−t0)/h) dτ``.

    ``blocks`` lists ``(F, poly)``: a key of ``cache`` (a :class:`_TrigMatrix` of a block at the
    needed columns) and a polynomial ℓ in powers of ``(τ − t0)/h``.  The variational equations
    ``Ẇ = A(τ)W + [0, F(τ)ℓ(τ)]``, ``W(t0) = [I, 0]`` are integrated with DOP853 (rtol 1e-13): the
    moments are exact to ~1e-13.
    """
    n = system.n_states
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


@dataclass
class FastPlan:
    """Flat-packed precomputation of the ``fast`` scheme for one (system, dt, δ_T[, outputs])."""

    F: np.ndarray
    I: np.ndarray
    grid: StepGrid
    n: int
    p: int
    nc: int
    nd: int
    ny: int
    state_len: int
    weights: np.ndarray  # (N+e+1, nc, nc): standard weight of node m−N−e+k in c(t_m)
    system: DelaySystem
    delta_T: np.ndarray
    dcols: np.ndarray  # state columns whose delayed values the scheme keeps
    window: str  # "direct" or "sliding"
    e: int
    mom_k: np.ndarray  # (6, 4, nc, nc) full-interval moments × Φ_φ K
    mom_p: np.ndarray  # (6, 4, nc, nc) partial-interval moments × K
    prop: np.ndarray  # (N+1, nc, nc)
    phi_d: np.ndarray
    variants: dict = field(default_factory=dict)
    labels: tuple = ()
    costate_map: np.ndarray | None = None  # T⁻¹ when the kernel runs in modal co-state coordinates

    @property
    def N(self) -> int:
        return self.grid.N

    @property
    def dt(self) -> float:
        return self.grid.h

    @property
    def split(self) -> int:
        return 1 if self.grid.phi == 0.0 else 0

    def _interval(self, m: int, j: int, node: int) -> np.ndarray | None:
        N, e = self.N, self.e
        start, deg = K.load_stencil_general(j, m, N, e, self.split)
        if deg < 0 or not (start <= node <= start + deg):
            return None
        t = K.stencil_type(start - j, deg)
        if j < m - N:
            return self.mom_p[t, node - start]
        return self.prop[j - (m - N)] @ self.mom_k[t, node - start]

    def node_weight(self, m: int, node: int) -> np.ndarray:
        """Weight matrix of load node ``node`` in ``c(t_m)`` with the actual (transient) stencils."""
        W = np.zeros((self.nc, self.nc))
        first = m - self.N - (0 if self.split else 1)
        for j in range(max(first, node - 4), min(m - 1, node + 3) + 1):
            w = self._interval(m, j, node)
            if w is not None:
                W += w
        return W

    def window_weights(self, m: int) -> np.ndarray:
        """Weights of the load nodes ``m−N−e−2 … m`` in ``c(t_m)`` (shape (N+e+3, nc, nc)).

        The direct per-interval sum with the actual stencils, for checks; it leaves out the
        segment-start upgrade at ``m = 1`` (and ``m = N + 1`` when d̄ is a node), which also
        uses ``f'``.
        """
        N, e = self.N, self.e
        lo = m - N - e - 2
        out = np.zeros((N + e + 3, self.nc, self.nc))
        for node in range(lo, m + 1):
            if node >= 0:
                out[node - lo] = self.node_weight(m, node)
        return out


def _output_blocks(system: DelaySystem, names, delta_T, dcols, t=0.0):
    """Stack the rows of the requested outputs at time ``t``; state labels are outputs too."""
    n, p, nc = system.n_states, system.n_inputs, system.n_costates
    C, Cd, Ec, D, T, labels = [], [], [], [], [], []
    for name in names:
        if name in system.outputs:
            blk = {part: system.block(f"{name}.{part}", t) for part in ("C", "C_delay", "E_costate", "E_terminal", "D")}
            C.append(blk["C"])
            Cd.append(blk["C_delay"][:, dcols])
            Ec.append(blk["E_costate"])
            D.append(blk["D"])
            T.append(blk["E_terminal"] @ delta_T)
            coords = system.output_coords.get(name, ())
            rows = blk["C"].shape[0]
            labels += [name if rows == 1 else f"{name}[{c}]" for c in (coords or range(rows))]
        elif name in system.state_labels:
            i = system.state_labels.index(name)
            row = np.zeros((1, n))
            row[0, i] = 1.0
            C.append(row)
            Cd.append(np.zeros((1, len(dcols))))
            Ec.append(np.zeros((1, nc)))
            D.append(np.zeros((1, p)))
            T.append(np.zeros(1))
            labels.append(name)
        else:
            raise ValueError(
                f"unknown output {name!r}; choose from outputs {sorted(system.outputs)} "
                f"or states {list(system.state_labels)}"
            )
    if not names:
        z = lambda c: np.zeros((0, c))  # noqa: E731
        return z(n), z(len(dcols)), z(nc), z(p), np.zeros(0), []
    return np.vstack(C), np.vstack(Cd), np.vstack(Ec), np.vstack(D), np.concatenate(T), labels


def delayed_columns(system: DelaySystem) -> np.ndarray:
    """State columns that enter delayed: those of ``A_d`` and of every output's ``C_delay``."""
    used = np.zeros(system.n_states, dtype=bool)
    mats = [system.A_delay] + [o.C_delay for o in system.outputs.values()]
    for name in ["A_delay"] + [f"{k}.C_delay" for k in system.outputs]:
        h = system.harmonics(name)
        mats += list(h.cos) + list(h.sin)
    for M in mats:
        used |= np.any(M != 0.0, axis=0)
    return np.flatnonzero(used).astype(np.int64)


#: Largest cond(V) of Λ's eigenvectors for which the co-states are taken in modal coordinates.
MODAL_COND_MAX = 1e8


def modal_transform(system: DelaySystem):
    """``(T, T⁻¹)`` with ``T Λ T⁻¹`` diagonal, or None: Λ's modes under the co-state window's rule
    (:meth:`coaxflow.costate.CostateModes.of`, unit-column cond ≤ 1e8), when they are real.

    Λ = vM⁻¹D of the Peters–He matrices is similar to the symmetric M^{−1/2} v D M^{−1/2}: real
    eigenvalues, but its eigenvectors are far from orthogonal for many states (cond ≈ √cond(M),
    5e5 at N = 20).  Powers e^{−Λah} formed by repeated products then lose digits to transient
    growth (‖e^{−Λah}‖ reaches ~300 at N = 20, 8e-7 relative error after 10 products, measured),
    and the window weights, large and of both signs, cancel.  In modal coordinates every
    propagator is a diagonal of decaying exponentials: exact, truly contracting.
    """
    modes = system.window.modes  # the co-state window's one modal rule (coaxflow.costate)
    if modes is None or not modes.is_real:  # the kernel needs real diagonal modes
        return None
    return modes.inverse.copy(), modes.vectors.copy()  # the plan owns its arrays


def _in_modal_coordinates(system: DelaySystem, T: np.ndarray, Tinv: np.ndarray) -> DelaySystem:
    """The same system with co-states c̃ = T c: Λ̃ = TΛT⁻¹ (diagonal), K̃ = TK, E → E T⁻¹."""
    import dataclasses

    from coaxflow.periodic import Harmonics
    from coaxflow.system import CostateWindow, LinearOutput

    w = system.window
    Lt = T @ w.generator @ Tinv
    Lt = np.diag(np.diag(Lt))  # drop the round-off off the diagonal
    win = CostateWindow(generator=Lt, forcing=T @ w.forcing, state_map=w.state_map, input_map=w.input_map)
    right = lambda M: M @ Tinv  # noqa: E731
    periodic = dict(system.periodic)
    names = ["E_costate", "E_terminal"] + [f"{o}.{p}" for o in system.outputs for p in ("E_costate", "E_terminal")]
    for name in names:
        h = system.periodic.get(name)
        if h:
            periodic[name] = Harmonics(h.ks, h.cos @ Tinv, h.sin @ Tinv)
    outs = {k: LinearOutput(C=o.C, C_delay=o.C_delay, E_costate=right(o.E_costate), E_terminal=right(o.E_terminal), D=o.D)
            for k, o in system.outputs.items()}  # fmt: skip
    return dataclasses.replace(system, E_costate=right(system.E_costate), E_terminal=right(system.E_terminal),
                               window=win, outputs=outs, periodic=periodic)  # fmt: skip


def build_plan(system: DelaySystem, dt: float, delta_T, outputs=(), *, window: str = "auto", modal: bool | None = None) -> FastPlan:
    """Precompute and pack the ``fast`` scheme for ``system`` on step ``dt`` (see module doc).

    ``window``: ``"direct"`` (one dot product over the stored loads, cost ∝ d̄/dt), ``"sliding"``
    (block sums, cost independent of d̄/dt) or ``"auto"`` (sliding for long windows).
    ``modal``: take the co-states in Λ's eigenvector coordinates (default: when Λ is
    diagonalizable with real eigenvalues and well-conditioned eigenvectors; see
    :func:`modal_transform`).  Trajectories and outputs are always in the original coordinates.
    """
    original = system
    tm = modal_transform(system) if modal in (None, True) else None
    if modal is True and tm is None:
        raise ValueError("modal = True needs Λ diagonalizable with real eigenvalues")
    if tm is not None:
        system = _in_modal_coordinates(system, *tm)
        delta_T = tm[0] @ np.asarray(delta_T, dtype=float).reshape(system.n_costates)
    grid = step_grid(system.delay, dt, system.dynamics_period)
    N, phi, P, h = grid.N, grid.phi, grid.P, grid.h
    frac = 1 if phi > 0.0 else 0
    e = 2 if frac else 0
    split = 1 - frac
    n, p, nc = system.n_states, system.n_inputs, system.n_costates
    delta_T = np.asarray(delta_T, dtype=float).reshape(nc)
    if not np.all(np.isfinite(delta_T)):
        raise ValueError("terminal value δ_T contains non-finite entries")
    dcols = delayed_columns(system)
    nd = dcols.size
    w = system.window
    Lam, Kf = w.generator, w.forcing
    periodic = P > 1 or system.is_periodic

    # ---- per-phase step matrices -------------------------------------------------------------
    herm = [_HERMITE[0], h * _HERMITE[1], _HERMITE[2], h * _HERMITE[3]]  # data: value, slope·h→slope
    mono = [np.eye(4)[q] for q in range(4)]
    phases = []
    cache = {}
    if periodic:
        om = system.omega
        sub = lambda name, cols: (system._block_mean(name)[:, cols],  # noqa: E731
                                  type(system.harmonics(name))(system.harmonics(name).ks, system.harmonics(name).cos[:, :, cols], system.harmonics(name).sin[:, :, cols]))
        cache["A"] = _TrigMatrix(system.A, system.harmonics("A"), om)
        cache["Ad"] = _TrigMatrix(*sub("A_delay", dcols), om)
        cache["E"] = _TrigMatrix(system.E_costate, system.harmonics("E_costate"), om)
        cache["B"] = _TrigMatrix(system.B, system.harmonics("B"), om)
        hT = system.harmonics("E_terminal")
        cache["T"] = _TrigMatrix((system.E_terminal @ delta_T)[:, None],
                                 type(hT)(hT.ks, (hT.cos @ delta_T)[..., None], (hT.sin @ delta_T)[..., None]), om)
    for ph in range(P):
        t0 = ph * h
        if not periodic:
            Phi, _ = _chain_moments(system.A * h)
            Ad = system.A_delay[:, dcols]
            jad = _step_moments_constant(system.A, [Ad] * 4, h, h, herm)
            je = _step_moments_constant(system.A, [system.E_costate] * 4, h, h, herm)
            jb = _step_moments_constant(system.A, [system.B] * 4, h, h, mono)
            jt = _step_moments_constant(system.A, [(system.E_terminal @ delta_T)[:, None]], h, h, [mono[0]])[0][:, 0]
        else:
            blocks = ([("Ad", herm[i]) for i in range(4)] + [("E", herm[i]) for i in range(4)]
                      + [("B", mono[q]) for q in range(4)] + [("T", mono[0])])  # fmt: skip
            Phi, mats = _step_moments_periodic(system, t0, h, h, blocks, cache)
            jad, je, jb, jt = mats[0:4], mats[4:8], mats[8:12], mats[12][:, 0]
        qu = np.zeros((len(_TYPES), 4, n, p))
        for t, (off, deg) in enumerate(_TYPES):
            coef = _lagrange(off, deg)
            for k in range(deg + 1):
                qu[t, k] = sum(coef[k, q] * jb[q] for q in range(4))
        phases.append(dict(Phi=Phi, jad=np.stack(jad), je=np.stack(je), qu=qu, jt=jt))

    # ---- window ------------------------------------------------------------------------------
    P1, _ = _chain_moments(-Lam * h)  # e^{−Λh}
    JL = [h * M for M in _decay_moments(Lam * h)]  # h ∫₀¹ e^{−Λhσ} σ^q dσ
    prop = np.empty((N + 1, nc, nc))
    if tm is not None:  # modal coordinates: Λ diagonal, e^{−Λah} exactly diagonal
        mu = np.diag(Lam)
        for a in range(N + 1):
            prop[a] = np.diag(np.exp(-mu * (a * h)))
    else:
        prop[0] = np.eye(nc)
        for a in range(1, N + 1):
            prop[a] = prop[a - 1] @ P1  # contracting products: no growth of round-off
    phi_d = scipy.linalg.expm(-Lam * float(system.delay))
    phi_frac = scipy.linalg.expm(-Lam * (phi * h)) if frac else np.eye(nc)
    # the moments before their factor K (mom = core K): in modal coordinates they are diagonal
    core_k = np.zeros((len(_TYPES), 4, nc, nc))
    core_p = np.zeros((len(_TYPES), 4, nc, nc))
    if frac:  # partial interval [1−φ, 1] of σ: h∫ e^{−Λ(σ−1+φ)h} σ^q dσ, σ = 1 − φ + φu
        D = _decay_moments(Lam * (phi * h))
        JP = [h * phi * sum(math.comb(q, i) * (1 - phi) ** (q - i) * phi**i * D[i] for i in range(q + 1)) for q in range(4)]
    for t, (off, deg) in enumerate(_TYPES):
        coef = _lagrange(off, deg)
        for k in range(deg + 1):
            core_k[t, k] = phi_frac @ sum(coef[k, q] * JL[q] for q in range(4))
            if frac:
                core_p[t, k] = sum(coef[k, q] * JP[q] for q in range(4))
    mom_k, mom_p = core_k @ Kf, core_p @ Kf
    # standard weights of the window nodes m−N−e+k (k = 0..N+e), and in modal coordinates also
    # their diagonal factors wcore (weights = wcore K) for the κ mode below
    weights = np.zeros((N + e + 1, nc, nc))
    wcore = np.zeros((N + e + 1, nc, nc)) if tm is not None else None
    for a in range(N):  # full interval a: [t_{m−N+a}, t_{m−N+a+1}]
        s_w = min(max(a + e - 1, 0), N + e - 3)
        t = K.stencil_type(s_w - (a + e), 3)
        for k in range(4):
            weights[s_w + k] += prop[a] @ mom_k[t, k]
            if wcore is not None:
                wcore[s_w + k] += prop[a] @ core_k[t, k]
    if frac:  # the partial far-end interval, centred stencil m−N−2 … m−N+1
        t = K.stencil_type(-1, 3)
        for k in range(4):
            weights[k] += mom_p[t, k]
            if wcore is not None:
                wcore[k] += core_p[t, k]
    # κ mode: in modal coordinates every weight is diag(w_k) K, so the kernel keeps κ_j = K f_j
    # and a window node costs n_c multiply-adds instead of n_c²
    kappa = wcore is not None and _is_diagonal(wcore) and _is_diagonal(phi_d[None])

    plan = FastPlan(F=np.zeros(0), I=np.zeros(0, dtype=np.int64), grid=grid, n=n, p=p, nc=nc, nd=nd, ny=0, state_len=0,
                    weights=weights, system=system, delta_T=delta_T, dcols=dcols, window="direct", e=e,
                    mom_k=mom_k, mom_p=mom_p, prop=prop, phi_d=phi_d)  # fmt: skip

    # sliding block sums: the interior nodes whose weight is e^{−Λ(k−k_lo)h} X
    klo, khi = _interior(weights[: N + e], prop)
    L_w = khi - klo + 1 if khi >= klo else 0
    mode = window
    if window == "auto":
        mode = "sliding" if L_w >= SLIDING_MIN else "direct"
    if mode == "sliding" and L_w < 4:
        raise ValueError(f"window = 'sliding' needs a longer window (interior of {L_w} nodes)")
    if mode not in ("direct", "sliding"):
        raise ValueError(f"window must be 'auto', 'direct' or 'sliding', got {window!r}")
    plan.window = mode
    Bk = max(1, L_w // 2)

    # ---- implicit coupling: c_m = ck + W f_m, x_m = q + Z f_m, f_m = (I − G Z)⁻¹ (G q + H u_m) -----
    G_at = [system.block("state_map", ph * h) for ph in range(P)]
    H_at = [system.block("input_map", ph * h) for ph in range(P)]
    PhidK = phi_d @ Kf

    def coupling(je, Wn, G):
        Z = je[2] @ Wn + je[3] @ (PhidK + Lam @ Wn)
        Mi = np.eye(nc) - G @ Z
        cond = np.linalg.cond(Mi)
        if not np.isfinite(cond) or cond > 1e12:
            raise np.linalg.LinAlgError(f"fast: implicit load coupling is singular (cond = {cond:.3g}); reduce dt")
        return Z, np.linalg.inv(Mi)

    std_new = weights[N + e]
    variants = {}
    scale = max(1.0, float(np.abs(std_new).max()))
    last = 2 * N + 4 if split else N + 6
    for m in range(1, last + 1):
        Wn = plan.node_weight(m, m)
        if np.abs(Wn - std_new).max() > 1e-14 * scale:
            variants[m] = Wn
    # newest interval [t_b, t_b + h] of a segment (b = 0, and d̄ when it is a node) at t_b + h:
    # quadratic through f_b, f'(t_b⁺), f_{b+1} instead of linear (weights f_b: J0 − J2, h f'_b:
    # J1 − J2, f_{b+1}: J2 against linear f_b: J0 − J1, f_{b+1}: J1)
    D1 = phi_frac @ prop[N - 1] @ (JL[1] - JL[2]) @ Kf
    for m in (1, N + 1) if split else (1,):
        variants[m] = plan.node_weight(m, m) - D1
    std = [coupling(phases[ph]["je"], std_new, G_at[(ph + 1) % P]) for ph in range(P)]
    var_nodes = sorted(variants)
    var_list = [(variants[m], *coupling(phases[(m - 1) % P]["je"], variants[m], G_at[m % P])) for m in var_nodes]
    plan.variants = {m: var_list[i] for i, m in enumerate(var_nodes)}

    # ---- the step that contains d̄ (φ > 0): exact delayed-state piece and co-state kink -----------
    spx = np.zeros((3, n, nd))
    spk = np.zeros((2, n, nc))
    if frac:
        L = (1.0 - phi) * h
        t0 = N * h + phi * h  # = d̄
        shifted = [_HERMITE[1], _HERMITE[2], _HERMITE[3]]  # data h ẋ_0, x_1, h ẋ_1
        kinks = [np.array([0.0, h, 0.0, 0.0]), np.array([0.0, 0.0, 0.5 * h * h, 0.0])]  # (τ−d̄), (τ−d̄)²/2
        if not periodic:
            spx = np.stack(_step_moments_constant(system.A, [system.A_delay[:, dcols]] * 3, L, h, shifted))
            spk = np.stack(_step_moments_constant(system.A, [system.E_costate] * 2, L, h, kinks))
        else:
            blocks = [("Ad", pl) for pl in shifted] + [("E", pl) for pl in kinks]
            _, mats = _step_moments_periodic(system, t0, L, h, blocks, cache)
            spx, spk = np.stack(mats[:3]), np.stack(mats[3:])

    # ---- the second-derivative jump at d̄ (φ > 0): ẍ and f'' jump by Δẍ = A_d(d̄)ẋ(0⁺) − E(d̄)K f(0⁺) --
    xi0, xi1, n2 = -1, -2, -1
    kd = np.zeros(0)
    xi = np.zeros(0)
    cxd = np.zeros(3)
    spx2 = np.zeros((n, nd))
    if frac:
        db = float(system.delay)
        Ad_b = system.block("A_delay", db)[:, dcols]
        E_b = system.block("E_costate", db)
        G_b = system.block("state_map", db)
        kd = np.concatenate([Ad_b[dcols].ravel(), (E_b[dcols] @ Kf).ravel(), (G_b @ Ad_b).ravel(), (G_b @ E_b @ Kf).ravel()])
        xi0, xi1 = N + 1, 2 * N + 6
        xi = np.stack([_kink_window(plan, m, Lam, Kf, h, phi) for m in range(xi0, xi1 + 1)])
        sg = 1.0 - phi  # x_d(t_{2N+1}) interpolates interval [t_N, t_{N+1}], which holds d̄ at σ = φ
        Hs = _HERMITE @ np.array([1.0, sg, sg**2, sg**3])
        dHs = _HERMITE @ np.array([0.0, 1.0, 2 * sg, 3 * sg**2])
        k1, k1d = 0.5 * h * h * (1 - phi) ** 2, h * (1 - phi)  # κ(t_{N+1})/Δ and κ'(t_{N+1})/Δ
        cx = -Hs[2] * k1 - Hs[3] * h * k1d + 0.5 * h * h * max(sg - phi, 0.0) ** 2
        cd = (-dHs[2] * k1 - dHs[3] * h * k1d) / h + h * max(sg - phi, 0.0)
        two = 2.0 * phi
        if abs(two - round(two)) > 1e-12:  # 2d̄ falls inside a step
            n2 = 2 * N + int(math.floor(two))
            L2 = (n2 + 1) * h - 2.0 * db
            poly2 = [np.array([0.0, 0.0, 0.5 * h * h, 0.0])]  # (τ − 2d̄)²/2 in powers of (τ − 2d̄)/h
            if not periodic:
                spx2 = _step_moments_constant(system.A, [system.A_delay[:, dcols]], L2, h, poly2)[0]
            else:
                _, mats = _step_moments_periodic(system, 2.0 * db, L2, h, [("Ad", poly2[0])], cache)
                spx2 = mats[0]
            cxd = np.array([cx, cd, L2])
        else:
            cxd = np.array([cx, cd, 0.0])

    # ---- derivative of the load at the segment starts ------------------------------------------
    G0, E0, ET0, B0 = (system.block(nm, 0.0) for nm in ("state_map", "E_costate", "E_terminal", "B"))
    sg0 = np.concatenate([(G0 @ B0).ravel(), G0 @ (E0 @ phi_d + ET0) @ delta_T])
    hd0 = system.block_rate("input_map", 0.0)
    tN = N * h
    GN = system.block("state_map", tN)
    sgn = np.concatenate([
        (GN @ system.block("A", tN) + system.block_rate("state_map", tN)).ravel(),
        (GN @ system.block("E_costate", tN)).ravel(),
        GN @ system.block("E_terminal", tN) @ delta_T,
        (GN @ system.block("B", tN)).ravel(),
        system.block_rate("input_map", tN).ravel(),
    ])  # fmt: skip

    # ---- fractional delay: Hermite and Lagrange weights at σ = 1 − φ ---------------------------
    sig = 1.0 - phi
    powers = np.array([1.0, sig, sig**2, sig**3])
    dpowers = np.array([0.0, 1.0, 2 * sig, 3 * sig**2])
    hermw = np.concatenate([_HERMITE @ powers, _HERMITE @ dpowers])
    lagf = np.zeros((len(_TYPES), 4))
    for t, (off, deg) in enumerate(_TYPES):
        coef = _lagrange(off, deg)
        lagf[t, : deg + 1] = coef[: deg + 1] @ powers

    # ---- stepper outputs per output phase ---------------------------------------------------------
    names = tuple(outputs)
    out_periodic = any(system.harmonics(f"{nm}.{pt}") for nm in names if nm in system.outputs
                       for pt in ("C", "C_delay", "E_costate", "E_terminal", "D"))  # fmt: skip
    PO = 1
    if out_periodic:
        PO = round(system.period / h)
        if abs(PO * h - system.period) > 1e-9 * system.period:
            raise ValueError(f"outputs {names} are periodic over {system.period:.6g}: choose dt dividing it")
    out_phase = [_output_blocks(system, names, delta_T, dcols, t=q * h) for q in range(PO)]
    labels = out_phase[0][-1]
    ny = out_phase[0][0].shape[0]

    # ---- pack ---------------------------------------------------------------------------------------
    def per_phase(key):
        return np.concatenate([np.ascontiguousarray(ph_[key], dtype=float).ravel() for ph_ in phases])

    Wstd = weights[: N + e]
    blocks_f = {
        K.O_PHIA: np.concatenate([np.hstack([ph_["Phi"], *ph_["jad"], *ph_["je"]]).ravel() for ph_ in phases]),
        K.O_JAD: np.zeros(0),
        K.O_JE: np.zeros(0),
        K.O_QU: np.concatenate([ph_["qu"].transpose(0, 2, 1, 3).ravel() for ph_ in phases]),  # (6, n, 4p)
        K.O_JT: per_phase("jt"),
        K.O_ZV: np.concatenate([z.ravel() for z, _ in std] + [v[1].ravel() for v in var_list]),
        K.O_MINV: np.concatenate(
            [np.concatenate([(mi @ G_at[(ph + 1) % P]).ravel(), (mi @ H_at[(ph + 1) % P]).ravel()]) for ph, (_, mi) in enumerate(std)]
            + [np.concatenate([(v[2] @ G_at[m % P]).ravel(), (v[2] @ H_at[m % P]).ravel()]) for m, v in zip(var_nodes, var_list)]
        ),
        K.O_WNEW: np.concatenate([std_new.ravel()] + [v[0].ravel() for v in var_list]),
        K.O_G: np.concatenate([g.ravel() for g in G_at]),
        K.O_H: np.concatenate([hh.ravel() for hh in H_at]),
        K.O_AS: np.concatenate([np.hstack([system.block("A", ph * h)[dcols], system.block("A_delay", ph * h)[np.ix_(dcols, dcols)],
                                           system.block("E_costate", ph * h)[dcols]]).ravel() for ph in range(P)]),  # fmt: skip
        K.O_ADS: np.concatenate([system.block("A_delay", ph * h)[np.ix_(dcols, dcols)].ravel() for ph in range(P)]),
        K.O_ES: np.concatenate([system.block("E_costate", ph * h)[dcols].ravel() for ph in range(P)]),
        K.O_BS: np.concatenate([system.block("B", ph * h)[dcols].ravel() for ph in range(P)]),
        K.O_ETS: np.concatenate([(system.block("E_terminal", ph * h) @ delta_T)[dcols] for ph in range(P)]),
        K.O_LAM: Lam,
        K.O_KF: Kf,
        K.O_PHIDK: PhidK,
        K.O_PDT: phi_d @ delta_T,
        K.O_LPDT: Lam @ phi_d @ delta_T,
        K.O_PA: np.stack([np.diag(pa) for pa in prop]) if tm is not None else prop,
        K.O_MOMK: mom_k,
        K.O_MOMP: mom_p,
        K.O_WK: Wstd.transpose(1, 0, 2).reshape(nc, (N + e) * nc),
        K.O_WLO: Wstd[:klo].transpose(1, 0, 2).reshape(nc, klo * nc) if mode == "sliding" else np.zeros(0),
        K.O_WHI: Wstd[khi + 1 :].transpose(1, 0, 2).reshape(nc, (N + e - 1 - khi) * nc) if mode == "sliding" else np.zeros(0),
        K.O_X: Wstd[klo] if mode == "sliding" else np.zeros(0),
        K.O_START: D1,
        K.O_STEP: np.array([h, phi]),
        K.O_HERM: hermw,
        K.O_LAGF: lagf,
        K.O_SG0: sg0,
        K.O_SGN: sgn,
        K.O_SPX: spx,
        K.O_SPK: spk,
        K.O_OC: np.concatenate([np.concatenate([b[0].ravel(), b[1].ravel(), b[2].ravel(), b[3].ravel(), b[4]]) for b in out_phase]),
        K.O_HD0: hd0,
        K.O_DW: np.stack([np.diag(wk) for wk in wcore]) if kappa else np.zeros(0),
        K.O_DPHID: np.diag(phi_d) if kappa else np.zeros(0),
        K.O_KD: kd,
        K.O_XI: xi,
        K.O_CXD: cxd,
        K.O_SPX2: spx2,
    }
    strides = {K.T_PHIA: n * (n + 4 * nd + 4 * nc), K.T_JAD: 0, K.T_JE: 0, K.T_QU: len(_TYPES) * 4 * n * p, K.T_JT: n,
               K.T_ZV: n * nc, K.T_MINV: nc * (n + p), K.T_G: nc * n, K.T_H: nc * p, K.T_AS: nd * (n + nd + nc), K.T_ADS: nd * nd,
               K.T_ES: nd * nc, K.T_BS: nd * p, K.T_ETS: nd, K.T_O: ny * (n + nd + nc + p + 1)}  # fmt: skip
    Rg = L_w + 2 * Bk + 8
    R = N + e + 6  # the window's N + e + 1 nodes, the transient stencils' extra ones, the new slot
    I = np.zeros(K.I_VBASE + 1 + len(var_list) + nd, dtype=np.int64)
    I[K.I_N], I[K.I_NX], I[K.I_P], I[K.I_NC], I[K.I_ND] = N, n, p, nc, nd
    I[K.I_R], I[K.I_NV], I[K.I_NY] = R, 1 + len(var_list), ny
    I[K.I_VMAX] = max(var_nodes) if var_nodes else -1
    I[K.I_PH], I[K.I_PHO], I[K.I_FRAC], I[K.I_E], I[K.I_SPLIT] = P, PO, frac, e, split
    I[K.I_WMODE] = 1 if mode == "sliding" else 0
    I[K.I_KLO], I[K.I_KHI], I[K.I_BK], I[K.I_RG] = klo, khi, Bk, Rg
    I[K.I_XI0], I[K.I_XI1], I[K.I_N2] = xi0, xi1, n2
    I[K.I_DIAG] = 1 if tm is not None else 0
    I[K.I_KAPPA] = 1 if kappa else 0
    as_rows = blocks_f[K.O_AS].reshape(P * nd, n + nd + nc)
    used = np.flatnonzero(np.any(as_rows != 0.0, axis=0))
    I[K.I_ASW] = int(used[-1]) + 1 if used.size else 0  # trailing zero columns skipped
    I[K.I_VBASE] = -1
    for i, m in enumerate(var_nodes):
        I[K.I_VBASE + 1 + i] = m
    I[K.I_DCOL] = K.I_VBASE + 1 + len(var_list)
    I[I[K.I_DCOL] : I[K.I_DCOL] + nd] = dcols
    for key, val in strides.items():
        I[key] = val
    parts, off = [], 0
    for key, arr in blocks_f.items():
        a = np.ascontiguousarray(arr, dtype=float).ravel()
        I[key] = off
        parts.append(a)
        off += a.size
    Fv = np.concatenate(parts)
    Fv.setflags(write=False)
    # the operand of M first: [x_n | x_d, ẋ_d at both ends (S_DX) | c_n | ċ_n (S_CD) | c_m | ċ_m (S_CK)]
    I[K.S_OP1], I[K.S_DX], I[K.S_CD], I[K.S_CK] = 0, n, n + 4 * nd + nc, n + 4 * nd + 2 * nc
    so = n + 4 * nd + 4 * nc
    for key, size in ((K.S_X, R * n), (K.S_XD, R * nd), (K.S_F, 2 * R * nc), (K.S_C, nc), (K.S_R, n),
                      (K.S_TMP, nc), (K.S_RHS, nc), (K.S_OP3, n + nd + nc),
                      (K.S_G, Rg * nc), (K.S_SUF, Rg * nc), (K.S_PRE, nc), (K.S_AGG, 4 * nc), (K.S_FP0, nc),
                      (K.S_TMP2, max(nc, nd)), (K.S_DXX, nd), (K.S_DFF, nc), (K.S_KAP, 2 * R * nc if kappa else 0), (K.S_UOP, 4 * p)):  # fmt: skip
        I[key] = so
        so += size
    I[K.S_LEN] = so
    I.setflags(write=False)
    plan.F, plan.I, plan.ny, plan.state_len = Fv, I, ny, so
    plan.labels = tuple(labels)
    plan.system = original
    plan.costate_map = tm[1] if tm is not None else None  # c = T⁻¹ c̃
    plan.delta_T = tm[1] @ delta_T if tm is not None else delta_T
    return plan


_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def _kink_window(plan: "FastPlan", m: int, Lam, Kf, h: float, phi: float) -> np.ndarray:
    """Ξ_m: the error of the window's cubic stencils on the load's kink ½(t − d̄)₊² (times K).

    The load's second derivative jumps at d̄ (which lies inside [t_N, t_{N+1}] when φ > 0).  With
    the known jump Δf'', the window of the smooth part f − ½Δf''(t − d̄)₊² is fourth-order, and
    the kink itself is integrated exactly: ``c_m += Ξ_m Δf''`` with Ξ_m = Σ_j ∫_j e^{−Λ(t − t_m + d̄)}
    [q(t) − Σ_k ℓ_k(t) q(t_k)] dt K over the intervals j whose stencils reach across d̄ (16-point
    Gauss–Legendre on each smooth piece; the integrands are entire).
    """
    N, e = plan.N, plan.e
    db = (N + phi) * h
    tw = m * h - db  # window start
    out = np.zeros((plan.nc, plan.nc))
    memo = plan.__dict__.setdefault("_kink_memo", {})

    def decay(arg):  # e^{−Λ·arg}; the same lags recur from one m to the next
        key = round(arg / h, 11)
        if key not in memo:
            memo[key] = scipy.linalg.expm(-Lam * arg)
        return memo[key]

    q = lambda t: 0.5 * np.maximum(t - db, 0.0) ** 2  # noqa: E731
    for j in range(max(m - N - 1, N - 5), min(m - 1, N + 5) + 1):
        start, deg = K.load_stencil_general(j, m, N, e, 0)
        if deg < 0:
            continue
        lo = max(j * h, tw)
        hi = (j + 1) * h
        nodes = start + np.arange(deg + 1)
        qk = q(nodes * h)
        cuts = [lo] + ([db] if lo < db < hi else []) + [hi]
        for a, b in zip(cuts[:-1], cuts[1:]):
            tg = 0.5 * (b - a) * _GL_X + 0.5 * (b + a)
            wg = 0.5 * (b - a) * _GL_W
            sig = (tg - j * h) / h  # interval coordinate
            lag = np.ones((deg + 1, tg.size))
            for kk in range(deg + 1):  # Lagrange basis on the stencil nodes (in units of h)
                for ii in range(deg + 1):
                    if ii != kk:
                        lag[kk] *= (sig + j - nodes[ii]) / (nodes[kk] - nodes[ii])
            err = q(tg) - qk @ lag
            for tt, ww, ee in zip(tg, wg, err):
                if ee != 0.0:
                    out += ww * ee * decay(tt - tw)
    return out @ Kf


def _is_diagonal(W: np.ndarray) -> bool:
    """Whether every ``W[k]`` is diagonal (off-diagonal entries ≤ 1e-15 of the largest entry)."""
    off = W.copy()
    idx = np.arange(W.shape[-1])
    off[:, idx, idx] = 0.0
    return bool(np.abs(off).max(initial=0.0) <= 1e-15 * max(1e-300, float(np.abs(W).max(initial=0.0))))


def _interior(W: np.ndarray, prop: np.ndarray) -> tuple[int, int]:
    """The longest run k_lo..k_hi of window nodes with ``W[k] = e^{−Λ(k−k_lo)h} W[k_lo]``."""
    n = W.shape[0]
    best = (0, -1)
    scale = max(1e-300, float(np.abs(W).max()))
    k = 0
    while k < n:
        j = k + 1
        while j < n and j - k < prop.shape[0] and np.abs(W[j] - prop[j - k] @ W[k]).max() <= 1e-13 * scale:
            j += 1
        if j - 1 - k > best[1] - best[0]:
            best = (k, j - 1)
        k = j
    return best
