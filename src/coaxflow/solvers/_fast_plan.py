"""Precomputation of the ``fast`` solver: exact step matrices and window weights, flat-packed.

See :mod:`coaxflow.solvers.fast` for the scheme.  This module computes, once per
(system, dt, δ_T[, outputs]):

* the grid: ``h`` (``dt``, or the divisor of the dynamics period nearest to it), the delay
  ``d̄ = (N + φ) h`` with ``N`` whole steps and a fraction ``φ ∈ [0, 1)``, the ``P`` azimuth
  phases of periodic coefficients;
* per phase ``p``: the transition ``Φ_p`` over the step and the exact integrals of the transition
  against each held signal — the delayed states, the co-state (cubic Hermite in value and
  slope), the inputs (Lagrange cubics), ``E_T δ_T`` — by one Van Loan block exponential for
  constant coefficients, or by Gauss–Legendre collocation of the adjoint transition over the
  step for periodic ones (:func:`~coaxflow.solvers._fast_moments.step_moments_periodic`);
* the window: moments ``h ∫ e^{−Λhσ} σ^q dσ`` over full and partial intervals, propagators
  ``e^{−Λ a h}`` (contracting), the standard weight of every stored load node, the interior
  pattern ``W_k = e^{−Λ(k−k_lo)h} X`` that the sliding block sums use, the transient variants of
  the implicit newest-load coupling near ``t = 0`` (and ``t = d̄`` when it is a node);
* with a fractional delay, the exact treatment of the step that contains ``d̄`` (the delayed
  states kink there and the co-state's slope jumps);

and packs them into the flat arrays read by :mod:`coaxflow.solvers._fast_kernel`.
:func:`build_plan` takes these stages in turn, each a function of its own (the window's
quadrature is :mod:`coaxflow.solvers._fast_window`, the moment integrals
:mod:`coaxflow.solvers._fast_moments`, the layout of the arrays
:mod:`coaxflow.solvers._fast_layout`), and returns one frozen :class:`FastPlan`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coaxflow.blas import one_blas_thread
from coaxflow.periodic import Harmonics
from coaxflow.solvers import _fast_layout as layout
from coaxflow.solvers._fast_moments import (
    HERMITE, STENCILS, TrigMatrix, chain_moments, lagrange, step_moments_constant, step_moments_periodic,
)
from coaxflow.solvers._fast_window import SLIDING_MIN, WindowQuadrature, window_mode
from coaxflow.solvers.base import StepSizeError
from coaxflow.system import DelaySystem

__all__ = ["FastPlan", "build_plan", "step_grid", "window_steps", "MIN_WINDOW_STEPS", "StepGrid", "SLIDING_MIN"]

#: The delay must span at least this many steps (a cubic needs four nodes per segment).
MIN_WINDOW_STEPS = 4


@dataclass(frozen=True)
class StepGrid:
    """The grid ``fast`` uses: step ``h``, delay ``d̄ = (N + φ) h``, ``P`` phases of the period."""

    h: float
    N: int
    phi: float
    P: int
    period: float | None


def step_grid(delay: float, dt: float, period: float | None = None) -> StepGrid:
    """The grid for a step ``dt`` (see :class:`StepGrid`); :class:`~coaxflow.solvers.base.StepSizeError`
    (a ``ValueError``) naming a dt that works.

    Rules: the delay must span at least :data:`MIN_WINDOW_STEPS` steps (any ``dt ≤ d̄/4``; its
    fractional part is handled); with periodic coefficients ``dt`` must divide the period
    ``T`` of the dynamics (2π/Q for Q blades), so that each step sees one of ``P = T/dt`` phases.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise StepSizeError(f"dt must be a positive finite step, got {dt}")
    P = 1
    h = float(dt)
    if period is not None:
        P = round(period / dt)
        if P < 1 or abs(P * dt - period) > 1e-9 * period:
            P2 = max(1, math.ceil(period / dt))
            raise StepSizeError(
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
        raise StepSizeError(
            f"method 'fast' needs at least {MIN_WINDOW_STEPS} steps per delay: d̄/dt = {ratio:.6g} "
            f"(d̄ = {delay:g}, dt = {h:g}); use dt ≤ {delay / MIN_WINDOW_STEPS:.6g}" + (f", e.g. dt = {hint:.10g}" if period is not None else ""),
            hint,
        )
    return StepGrid(h=h, N=int(N), phi=float(phi), P=int(P), period=period)


def window_steps(delay: float, dt: float) -> int:
    """Whole steps ``N`` in the delay for step ``dt`` (``ValueError`` if ``d̄/dt < 4``)."""
    return step_grid(delay, dt).N


@dataclass(frozen=True)
class FastPlan:
    """The ``fast`` scheme precomputed for one (system, dt, δ_T[, outputs]), packed for the kernel.

    ``F``, ``I`` and ``state_len``: the kernel's arrays and the length of its state ``S``
    (:mod:`coaxflow.solvers._fast_layout`; ``blocks`` says where each ``O_*`` block lies in
    ``F``).  ``system`` and ``delta_T`` are as given (original co-state coordinates);
    ``quadrature`` (the window, :class:`~coaxflow.solvers._fast_window.WindowQuadrature`) and
    ``variants`` (node ``m`` → its weight of the newest load, ``Z`` and ``(I − G Z)⁻¹``) are in the
    kernel's co-state coordinates, which ``costate_map`` (T⁻¹, or None) takes back to the original
    ones.  ``window`` is ``"direct"`` or ``"sliding"``; ``labels`` name the stepper's ``ny`` outputs.
    """

    F: np.ndarray
    I: np.ndarray
    state_len: int
    blocks: dict[str, slice]
    grid: StepGrid
    n: int
    p: int
    nc: int
    nd: int
    ny: int
    system: DelaySystem
    delta_T: np.ndarray
    dcols: np.ndarray  # state columns whose delayed values the scheme keeps
    window: str
    quadrature: WindowQuadrature
    variants: dict
    labels: tuple
    costate_map: np.ndarray | None  # T⁻¹ when the kernel runs in modal co-state coordinates

    @property
    def N(self) -> int:
        return self.grid.N

    @property
    def dt(self) -> float:
        return self.grid.h

    def new_state(self) -> np.ndarray:
        """A state array ``S`` for the kernel (zero: the kernel's start from rest fills it)."""
        return np.zeros(self.state_len)

    def state_at(self, S: np.ndarray, node: int) -> np.ndarray:
        """The states ``x`` at ``node`` (a copy) out of the kernel's state ``S`` (its ring keeps
        the newest nodes)."""
        n, R = self.n, int(self.I[layout.I_R])
        o = int(self.I[layout.S_X]) + (node % R) * n
        return S[o : o + n].copy()

    def costate_of(self, S: np.ndarray) -> np.ndarray:
        """The current co-state ``c = δ(t − d̄ | t)`` (a copy, original coordinates) out of ``S``."""
        o = int(self.I[layout.S_C])
        c = S[o : o + self.nc].copy()
        return c if self.costate_map is None else self.costate_map @ c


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

    BLAS runs on one thread here: the plan multiplies many small matrices, for which threads
    only cost (on a shared 2-core machine the build took 10-20× the CPU time with OpenBLAS's
    two threads, measured in one process).
    """
    with one_blas_thread():
        return _build(system, dt, delta_T, tuple(outputs), window, modal)


def _build(system: DelaySystem, dt: float, delta_T, outputs: tuple, window: str, modal: bool | None) -> FastPlan:
    original = system
    system, delta_T, tm = _coordinates(system, delta_T, modal)
    grid = step_grid(system.delay, dt, system.dynamics_period)
    nc = system.n_costates
    delta_T = np.asarray(delta_T, dtype=float).reshape(nc)
    if not np.all(np.isfinite(delta_T)):
        raise ValueError("terminal value δ_T contains non-finite entries")
    dcols = delayed_columns(system)
    cache = _periodic_blocks(system, dcols, delta_T) if grid.P > 1 or system.is_periodic else None
    phases = _step_operators(system, grid, dcols, delta_T, cache)
    w = system.window
    quad = WindowQuadrature.build(w.generator, w.forcing, grid, system.delay, modal=tm is not None)
    win = window_mode(quad, window)
    cpl = _coupling(system, quad, phases)
    brk = _breakpoints(system, dcols, quad, cache)
    outs = _stepper_outputs(system, outputs, grid.h, delta_T, dcols)
    F, I, state_len, blocks = _pack(system, dcols, delta_T, tm is not None, phases, quad, win, cpl, brk, outs)
    return FastPlan(
        F=F, I=I, state_len=state_len, blocks=blocks, grid=grid, n=system.n_states, p=system.n_inputs, nc=nc,
        nd=dcols.size, ny=outs.ny, system=original, delta_T=tm[1] @ delta_T if tm is not None else delta_T,
        dcols=dcols, window=win.mode, quadrature=quad, variants=dict(zip(cpl.nodes, cpl.variants)),
        labels=tuple(outs.labels), costate_map=tm[1] if tm is not None else None,  # c = T⁻¹ c̃
    )  # fmt: skip


def _coordinates(system: DelaySystem, delta_T, modal: bool | None):
    """``(system, δ_T, (T, T⁻¹) or None)`` in the co-state coordinates the kernel runs in."""
    tm = modal_transform(system) if modal in (None, True) else None
    if modal is True and tm is None:
        raise ValueError("modal = True needs Λ diagonalizable with real eigenvalues")
    if tm is None:
        return system, delta_T, None
    return _in_modal_coordinates(system, *tm), tm[0] @ np.asarray(delta_T, dtype=float).reshape(system.n_costates), tm


def _periodic_blocks(system: DelaySystem, dcols, delta_T) -> dict[str, TrigMatrix]:
    """The periodic blocks the step moments integrate: A, A_d (delayed columns), E, B, E_T δ_T."""
    om = system.omega
    hAd, hT = system.harmonics("A_delay"), system.harmonics("E_terminal")
    return {
        "A": TrigMatrix(system.A, system.harmonics("A"), om),
        "Ad": TrigMatrix(system.A_delay[:, dcols], Harmonics(hAd.ks, hAd.cos[:, :, dcols], hAd.sin[:, :, dcols]), om),
        "E": TrigMatrix(system.E_costate, system.harmonics("E_costate"), om),
        "B": TrigMatrix(system.B, system.harmonics("B"), om),
        "T": TrigMatrix((system.E_terminal @ delta_T)[:, None],
                        Harmonics(hT.ks, (hT.cos @ delta_T)[..., None], (hT.sin @ delta_T)[..., None]), om),
    }  # fmt: skip


@dataclass(frozen=True)
class _Phase:
    """The state step of one azimuth phase: the transition ``Phi``, the Hermite-hold moments of
    ``A_d x_d`` (``jad``) and ``E c`` (``je``), the input weights per stencil type and node
    (``qu``, (6, 4, n, p)) and ``jt = ∫Φ E_T δ_T``."""

    Phi: np.ndarray
    jad: np.ndarray
    je: np.ndarray
    qu: np.ndarray
    jt: np.ndarray


def _step_operators(system: DelaySystem, grid: StepGrid, dcols, delta_T, cache) -> list[_Phase]:
    """The state step of every phase: one Van Loan exponential for constant coefficients
    (``cache`` None), the variational equations over the step for periodic ones."""
    n, p, h = system.n_states, system.n_inputs, grid.h
    herm = [HERMITE[0], h * HERMITE[1], HERMITE[2], h * HERMITE[3]]  # data: value, slope·h→slope
    mono = [np.eye(4)[q] for q in range(4)]
    phases = []
    for ph in range(grid.P):
        t0 = ph * h
        if cache is None:
            Phi, _ = chain_moments(system.A * h)
            Ad = system.A_delay[:, dcols]
            jad = step_moments_constant(system.A, [Ad] * 4, h, h, herm)
            je = step_moments_constant(system.A, [system.E_costate] * 4, h, h, herm)
            jb = step_moments_constant(system.A, [system.B] * 4, h, h, mono)
            jt = step_moments_constant(system.A, [(system.E_terminal @ delta_T)[:, None]], h, h, [mono[0]])[0][:, 0]
        else:
            blocks = ([("Ad", herm[i]) for i in range(4)] + [("E", herm[i]) for i in range(4)]
                      + [("B", mono[q]) for q in range(4)] + [("T", mono[0])])  # fmt: skip
            Phi, mats = step_moments_periodic(n, t0, h, h, blocks, cache)
            jad, je, jb, jt = mats[0:4], mats[4:8], mats[8:12], mats[12][:, 0]
        qu = np.zeros((len(STENCILS), 4, n, p))
        for t, (off, deg) in enumerate(STENCILS):
            coef = lagrange(off, deg)
            for k in range(deg + 1):
                qu[t, k] = sum(coef[k, q] * jb[q] for q in range(4))
        phases.append(_Phase(Phi=Phi, jad=np.stack(jad), je=np.stack(je), qu=qu, jt=jt))
    return phases


@dataclass(frozen=True)
class _Coupling:
    """The implicit newest-load coupling ``c_m = ck + W f_m``, ``x_m = q + Z f_m``,
    ``f_m = (I − G Z)⁻¹ (G q + H u_m)``: per phase (``std``: ``(Z, (I − G Z)⁻¹)``, weight ``new``) and
    per transient node (``nodes``, ``variants``: ``(W, Z, (I − G Z)⁻¹)``); ``start`` is the
    quadratic upgrade ``D_1`` of a segment's first interval."""

    G_at: list
    H_at: list
    PhidK: np.ndarray
    new: np.ndarray
    std: list
    nodes: list
    variants: list
    start: np.ndarray


def _coupling(system: DelaySystem, quad: WindowQuadrature, phases: list[_Phase]) -> _Coupling:
    N, e, P, h = quad.N, quad.e, quad.grid.P, quad.grid.h
    nc, Lam, Kf, split = quad.nc, quad.Lam, quad.Kf, quad.split
    G_at = [system.block("state_map", ph * h) for ph in range(P)]
    H_at = [system.block("input_map", ph * h) for ph in range(P)]
    PhidK = quad.phi_d @ Kf

    def coupling(je, Wn, G):
        Z = je[2] @ Wn + je[3] @ (PhidK + Lam @ Wn)
        Mi = np.eye(nc) - G @ Z
        cond = np.linalg.cond(Mi)
        if not np.isfinite(cond) or cond > 1e12:
            raise np.linalg.LinAlgError(f"fast: implicit load coupling is singular (cond = {cond:.3g}); reduce dt")
        return Z, np.linalg.inv(Mi)

    std_new = quad.weights[N + e]
    variants = {}
    scale = max(1.0, float(np.abs(std_new).max()))
    last = 2 * N + 4 if split else N + 6
    differs: dict[bytes, bool] = {}  # most nodes share one weight (WindowQuadrature.node_weight)
    for m in range(1, last + 1):
        Wn = quad.node_weight(m, m)
        key = Wn.tobytes()
        if key not in differs:
            differs[key] = bool(np.abs(Wn - std_new).max() > 1e-14 * scale)
        if differs[key]:
            variants[m] = Wn
    # newest interval [t_b, t_b + h] of a segment (b = 0, and d̄ when it is a node) at t_b + h:
    # quadratic through f_b, f'(t_b⁺), f_{b+1} instead of linear (weights f_b: J0 − J2, h f'_b:
    # J1 − J2, f_{b+1}: J2 against linear f_b: J0 − J1, f_{b+1}: J1)
    D1 = quad.phi_frac @ quad.prop[N - 1] @ (quad.JL[1] - quad.JL[2]) @ Kf
    for m in (1, N + 1) if split else (1,):
        variants[m] = quad.node_weight(m, m) - D1
    std = [coupling(phases[ph].je, std_new, G_at[(ph + 1) % P]) for ph in range(P)]
    var_nodes = sorted(variants)
    var_list = [(variants[m], *coupling(phases[(m - 1) % P].je, variants[m], G_at[m % P])) for m in var_nodes]
    return _Coupling(G_at=G_at, H_at=H_at, PhidK=PhidK, new=std_new, std=std, nodes=var_nodes, variants=var_list, start=D1)


@dataclass(frozen=True)
class _Breakpoints:
    """With a fractional delay (φ > 0), the exact treatment of the breakpoints inside steps: the
    step that contains d̄ (``spx``, ``spk``), the jumps of ẍ and f'' at d̄ (``kd``, the kink windows
    ``xi`` for nodes ``xi0..xi1``, ``cxd``) and the step ``n2`` that contains 2d̄ (``spx2``).
    Without one, empty arrays and ``xi0, xi1, n2 = −1, −2, −1``."""

    spx: np.ndarray
    spk: np.ndarray
    kd: np.ndarray
    xi: np.ndarray
    cxd: np.ndarray
    spx2: np.ndarray
    xi0: int
    xi1: int
    n2: int


def _breakpoints(system: DelaySystem, dcols, quad: WindowQuadrature, cache) -> _Breakpoints:
    N, phi, h = quad.N, quad.grid.phi, quad.grid.h
    n, nc, nd, Kf = system.n_states, quad.nc, dcols.size, quad.Kf
    none = _Breakpoints(spx=np.zeros((3, n, nd)), spk=np.zeros((2, n, nc)), kd=np.zeros(0), xi=np.zeros(0),
                        cxd=np.zeros(3), spx2=np.zeros((n, nd)), xi0=-1, xi1=-2, n2=-1)  # fmt: skip
    if phi == 0.0:
        return none
    # ---- the step that contains d̄: exact delayed-state piece and co-state kink
    L = (1.0 - phi) * h
    t0 = N * h + phi * h  # = d̄
    shifted = [HERMITE[1], HERMITE[2], HERMITE[3]]  # data h ẋ_0, x_1, h ẋ_1
    kinks = [np.array([0.0, h, 0.0, 0.0]), np.array([0.0, 0.0, 0.5 * h * h, 0.0])]  # (τ−d̄), (τ−d̄)²/2
    if cache is None:
        spx = np.stack(step_moments_constant(system.A, [system.A_delay[:, dcols]] * 3, L, h, shifted))
        spk = np.stack(step_moments_constant(system.A, [system.E_costate] * 2, L, h, kinks))
    else:
        blocks = [("Ad", pl) for pl in shifted] + [("E", pl) for pl in kinks]
        _, mats = step_moments_periodic(n, t0, L, h, blocks, cache)
        spx, spk = np.stack(mats[:3]), np.stack(mats[3:])
    # ---- the second-derivative jump at d̄: ẍ and f'' jump by Δẍ = A_d(d̄)ẋ(0⁺) − E(d̄)K f(0⁺)
    db = float(system.delay)
    Ad_b = system.block("A_delay", db)[:, dcols]
    E_b = system.block("E_costate", db)
    G_b = system.block("state_map", db)
    kd = np.concatenate([Ad_b[dcols].ravel(), (E_b[dcols] @ Kf).ravel(), (G_b @ Ad_b).ravel(), (G_b @ E_b @ Kf).ravel()])
    xi0, xi1 = N + 1, 2 * N + 6
    xi = quad.kink_windows(xi0, xi1)
    sg = 1.0 - phi  # x_d(t_{2N+1}) interpolates interval [t_N, t_{N+1}], which holds d̄ at σ = φ
    Hs = HERMITE @ np.array([1.0, sg, sg**2, sg**3])
    dHs = HERMITE @ np.array([0.0, 1.0, 2 * sg, 3 * sg**2])
    k1, k1d = 0.5 * h * h * (1 - phi) ** 2, h * (1 - phi)  # κ(t_{N+1})/Δ and κ'(t_{N+1})/Δ
    cx = -Hs[2] * k1 - Hs[3] * h * k1d + 0.5 * h * h * max(sg - phi, 0.0) ** 2
    cd = (-dHs[2] * k1 - dHs[3] * h * k1d) / h + h * max(sg - phi, 0.0)
    two = 2.0 * phi
    n2, spx2, cxd = -1, none.spx2, np.array([cx, cd, 0.0])
    if abs(two - round(two)) > 1e-12:  # 2d̄ falls inside a step
        n2 = 2 * N + int(math.floor(two))
        L2 = (n2 + 1) * h - 2.0 * db
        poly2 = [np.array([0.0, 0.0, 0.5 * h * h, 0.0])]  # (τ − 2d̄)²/2 in powers of (τ − 2d̄)/h
        if cache is None:
            spx2 = step_moments_constant(system.A, [system.A_delay[:, dcols]], L2, h, poly2)[0]
        else:
            _, mats = step_moments_periodic(n, 2.0 * db, L2, h, [("Ad", poly2[0])], cache)
            spx2 = mats[0]
        cxd = np.array([cx, cd, L2])
    return _Breakpoints(spx=spx, spk=spk, kd=kd, xi=xi, cxd=cxd, spx2=spx2, xi0=xi0, xi1=xi1, n2=n2)


def _segment_starts(system: DelaySystem, quad: WindowQuadrature, delta_T) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the derivative of the load at the segment starts (t = 0⁺, and t_N when d̄ is a node)
    takes: ``G(0)B(0)`` and ``G(0)(E(0)Φ_d + E_T(0))δ_T``; ``Ḣ(0)``; at t_N: ``G A + Ġ``, ``G E``,
    ``G E_T δ_T``, ``G B``, ``Ḣ``."""
    G0, E0, ET0, B0 = (system.block(nm, 0.0) for nm in ("state_map", "E_costate", "E_terminal", "B"))
    sg0 = np.concatenate([(G0 @ B0).ravel(), G0 @ (E0 @ quad.phi_d + ET0) @ delta_T])
    hd0 = system.block_rate("input_map", 0.0)
    tN = quad.N * quad.grid.h
    GN = system.block("state_map", tN)
    sgn = np.concatenate([
        (GN @ system.block("A", tN) + system.block_rate("state_map", tN)).ravel(),
        (GN @ system.block("E_costate", tN)).ravel(),
        GN @ system.block("E_terminal", tN) @ delta_T,
        (GN @ system.block("B", tN)).ravel(),
        system.block_rate("input_map", tN).ravel(),
    ])  # fmt: skip
    return sg0, hd0, sgn


def _delay_interpolation(phi: float) -> tuple[np.ndarray, np.ndarray]:
    """Hermite (values and derivatives) and Lagrange (per stencil type) weights at σ = 1 − φ: the
    delayed states and loads read from the stored history with a fractional delay."""
    sig = 1.0 - phi
    powers = np.array([1.0, sig, sig**2, sig**3])
    dpowers = np.array([0.0, 1.0, 2 * sig, 3 * sig**2])
    hermw = np.concatenate([HERMITE @ powers, HERMITE @ dpowers])
    lagf = np.zeros((len(STENCILS), 4))
    for t, (off, deg) in enumerate(STENCILS):
        coef = lagrange(off, deg)
        lagf[t, : deg + 1] = coef[: deg + 1] @ powers
    return hermw, lagf


@dataclass(frozen=True)
class _Outputs:
    """The stepper's outputs: the blocks of each of the ``phases`` output phases, ``ny`` rows."""

    phases: list
    labels: list
    ny: int


def _stepper_outputs(system: DelaySystem, names: tuple, h: float, delta_T, dcols) -> _Outputs:
    out_periodic = any(system.harmonics(f"{nm}.{pt}") for nm in names if nm in system.outputs
                       for pt in ("C", "C_delay", "E_costate", "E_terminal", "D"))  # fmt: skip
    PO = 1
    if out_periodic:
        PO = round(system.period / h)
        if abs(PO * h - system.period) > 1e-9 * system.period:
            raise ValueError(f"outputs {names} are periodic over {system.period:.6g}: choose dt dividing it")
    out_phase = [_output_blocks(system, names, delta_T, dcols, t=q * h) for q in range(PO)]
    return _Outputs(phases=out_phase, labels=out_phase[0][-1], ny=out_phase[0][0].shape[0])


def _pack(system, dcols, delta_T, modal, phases, quad, win, cpl, brk, outs):
    """Everything above in the kernel's arrays (:func:`coaxflow.solvers._fast_layout.pack`)."""
    N, e, P, h, phi = quad.N, quad.e, quad.grid.P, quad.grid.h, quad.grid.phi
    n, p, nc, nd, ny = system.n_states, system.n_inputs, quad.nc, dcols.size, outs.ny
    Lam, Kf, phi_d, prop, weights = quad.Lam, quad.Kf, quad.phi_d, quad.prop, quad.weights
    mode, klo, khi = win.mode, win.klo, win.khi
    sliding = mode == "sliding"
    var_nodes, var_list, G_at, H_at = cpl.nodes, cpl.variants, cpl.G_at, cpl.H_at
    sg0, hd0, sgn = _segment_starts(system, quad, delta_T)
    hermw, lagf = _delay_interpolation(phi)
    Wstd = weights[: N + e]
    blocks = {
        "O_PHIA": np.concatenate([np.hstack([ph_.Phi, *ph_.jad, *ph_.je]).ravel() for ph_ in phases]),
        "O_QU": np.concatenate([ph_.qu.transpose(0, 2, 1, 3).ravel() for ph_ in phases]),  # (6, n, 4p)
        "O_JT": np.concatenate([np.ascontiguousarray(ph_.jt, dtype=float).ravel() for ph_ in phases]),
        "O_ZV": np.concatenate([z.ravel() for z, _ in cpl.std] + [v[1].ravel() for v in var_list]),
        "O_MINV": np.concatenate(
            [np.concatenate([(mi @ G_at[(ph + 1) % P]).ravel(), (mi @ H_at[(ph + 1) % P]).ravel()]) for ph, (_, mi) in enumerate(cpl.std)]
            + [np.concatenate([(v[2] @ G_at[m % P]).ravel(), (v[2] @ H_at[m % P]).ravel()]) for m, v in zip(var_nodes, var_list)]
        ),
        "O_WNEW": np.concatenate([cpl.new.ravel()] + [v[0].ravel() for v in var_list]),
        "O_H": np.concatenate([hh.ravel() for hh in H_at]),
        "O_AS": np.concatenate([np.hstack([system.block("A", ph * h)[dcols], system.block("A_delay", ph * h)[np.ix_(dcols, dcols)],
                                           system.block("E_costate", ph * h)[dcols]]).ravel() for ph in range(P)]),  # fmt: skip
        "O_BS": np.concatenate([system.block("B", ph * h)[dcols].ravel() for ph in range(P)]),
        "O_ETS": np.concatenate([(system.block("E_terminal", ph * h) @ delta_T)[dcols] for ph in range(P)]),
        "O_LAM": Lam,
        "O_KF": Kf,
        "O_PHIDK": cpl.PhidK,
        "O_PDT": phi_d @ delta_T,
        "O_LPDT": Lam @ phi_d @ delta_T,
        "O_PA": np.stack([np.diag(pa) for pa in prop]) if modal else prop,
        "O_MOMK": quad.mom_k,
        "O_MOMP": quad.mom_p,
        "O_WK": Wstd.transpose(1, 0, 2).reshape(nc, (N + e) * nc),
        "O_WLO": Wstd[:klo].transpose(1, 0, 2).reshape(nc, klo * nc) if sliding else np.zeros(0),
        "O_WHI": Wstd[khi + 1 :].transpose(1, 0, 2).reshape(nc, (N + e - 1 - khi) * nc) if sliding else np.zeros(0),
        "O_X": Wstd[klo] if sliding else np.zeros(0),
        "O_START": cpl.start,
        "O_STEP": np.array([h, phi]),
        "O_HERM": hermw,
        "O_LAGF": lagf,
        "O_SG0": sg0,
        "O_SGN": sgn,
        "O_SPX": brk.spx,
        "O_SPK": brk.spk,
        "O_OC": np.concatenate([np.concatenate([b[0].ravel(), b[1].ravel(), b[2].ravel(), b[3].ravel(), b[4]]) for b in outs.phases]),
        "O_HD0": hd0,
        "O_DW": np.stack([np.diag(wk) for wk in quad.wcore]) if quad.kappa else np.zeros(0),
        "O_DPHID": np.diag(phi_d) if quad.kappa else np.zeros(0),
        "O_KD": brk.kd,
        "O_XI": brk.xi,
        "O_CXD": brk.cxd,
        "O_SPX2": brk.spx2,
    }
    strides = {"T_PHIA": n * (n + 4 * nd + 4 * nc), "T_QU": len(STENCILS) * 4 * n * p, "T_JT": n, "T_ZV": n * nc,
               "T_MINV": nc * (n + p), "T_H": nc * p, "T_AS": nd * (n + nd + nc), "T_BS": nd * p, "T_ETS": nd,
               "T_O": ny * (n + nd + nc + p + 1)}  # fmt: skip
    Rg = win.length + 2 * win.block + 8
    R = N + e + 6  # the window's N + e + 1 nodes, the transient stencils' extra ones, the new slot
    used = np.flatnonzero(np.any(blocks["O_AS"].reshape(P * nd, n + nd + nc) != 0.0, axis=0))
    header = dict(I_N=N, I_NX=n, I_P=p, I_NC=nc, I_ND=nd, I_R=R, I_NY=ny, I_PH=P, I_PHO=len(outs.phases),
                  I_FRAC=1 if phi > 0.0 else 0, I_E=e, I_SPLIT=quad.split, I_WMODE=1 if sliding else 0, I_KLO=klo,
                  I_KHI=khi, I_BK=win.block, I_RG=Rg, I_XI0=brk.xi0, I_XI1=brk.xi1, I_N2=brk.n2, I_DIAG=1 if modal else 0,
                  I_KAPPA=1 if quad.kappa else 0, I_ASW=int(used[-1]) + 1 if used.size else 0)  # trailing zero columns skipped
    # the operand of M first: [x_n | x_d, ẋ_d at both ends (S_DX) | c_n | ċ_n (S_CD) | c_m | ċ_m (S_CK)]
    state = [("S_OP1", n), ("S_DX", 4 * nd), (None, nc), ("S_CD", nc), ("S_CK", 2 * nc),
             ("S_X", R * n), ("S_XD", R * nd), ("S_F", 2 * R * nc), ("S_C", nc), ("S_R", n), ("S_TMP", nc), ("S_RHS", nc),
             ("S_OP3", n + nd + nc), ("S_G", Rg * nc), ("S_SUF", Rg * nc), ("S_PRE", nc), ("S_AGG", 4 * nc), ("S_FP0", nc),
             ("S_TMP2", max(nc, nd)), ("S_DXX", nd), ("S_DFF", nc), ("S_KAP", 2 * R * nc if quad.kappa else 0), ("S_UOP", 4 * p)]  # fmt: skip
    return layout.pack(header, blocks, strides, state, var_nodes, dcols)
