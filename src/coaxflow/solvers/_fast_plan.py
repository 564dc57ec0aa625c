"""Precomputation of the ``fast`` solver: exact step matrices and window weights, flat-packed.

See :mod:`coaxflow.solvers.fast` for the scheme.  This module computes, once per
(system, dt, δ_T):

* the moments ``J^A_q = ∫₀ʰ e^{A(h−τ)} (τ/h)^q dτ`` (q = 0..3) and ``e^{Ah}`` from one Van Loan block
  exponential, hence the Hermite-hold weights of the state step and the Lagrange-hold weights of
  the inputs;
* the window moments ``J^Λ_q = h ∫₀¹ e^{−Λhσ} σ^q dσ`` and propagators ``P_a = e^{−Λah}``, hence the
  weight of every stored load node in the exact convolution (eqs. 3.35-3.36 in matrix form);
* the implicit-coupling matrices (the newest load node enters the co-state at the new time) for
  the standard stencil and the few transient ones near ``t = 0`` and ``t = d̄``;

and packs them into the flat arrays read by :mod:`coaxflow.solvers._fast_kernel`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from coaxflow.solvers import _fast_kernel as K
from coaxflow.system import DelaySystem

__all__ = ["FastPlan", "build_plan", "window_steps", "MIN_WINDOW_STEPS"]

#: The window must hold at least this many steps (a cubic needs four nodes per segment).
MIN_WINDOW_STEPS = 4

_TYPES = [(0, 1), (-1, 2), (0, 2), (-2, 3), (-1, 3), (0, 3)]  # (offset, degree), see stencil_type


def window_steps(delay: float, dt: float) -> int:
    """``N = d̄/dt``, which ``fast`` requires to be an integer ≥ :data:`MIN_WINDOW_STEPS`.

    With ``d̄`` a whole number of steps, the delayed states ``x(t_n − d̄) = x_{n−N}`` are grid
    values and the breakpoints of the solution (``t = 0, d̄, 2d̄``) fall on nodes, which keeps the
    scheme fourth order; a fractional part would need interpolation of the delayed states.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a positive finite step, got {dt}")
    ratio = delay / dt
    N = round(ratio)
    if N < 1 or abs(ratio - N) > 1e-9 * max(1.0, ratio):
        lo = max(MIN_WINDOW_STEPS, math.floor(ratio))
        hi = max(MIN_WINDOW_STEPS, math.ceil(ratio))
        options = f"dt = {delay / hi:.6g} (N = {hi})" + (f" or dt = {delay / lo:.6g} (N = {lo})" if lo != hi else "")
        raise ValueError(
            f"method 'fast' needs the delay to be a whole number of steps: d̄/dt = {delay:g}/{dt:g} = {ratio:.6g}; "
            f"use dt = d̄/N, e.g. {options}"
        )
    if N < MIN_WINDOW_STEPS:
        raise ValueError(
            f"method 'fast' needs at least {MIN_WINDOW_STEPS} steps per delay: d̄/dt = {N} "
            f"(d̄ = {delay:g}, dt = {dt:g}); use dt ≤ {delay / MIN_WINDOW_STEPS:.6g}"
        )
    return N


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


@dataclass
class FastPlan:
    """Flat-packed precomputation of the ``fast`` scheme for one (system, dt, δ_T[, outputs])."""

    F: np.ndarray
    I: np.ndarray
    N: int
    dt: float
    n: int
    p: int
    nc: int
    ny: int
    state_len: int
    weights: np.ndarray  # (N+1, nc, nc): standard weight of node m−N+k in c(t_m)
    variants: dict  # node m -> (W_new, Z, Minv) for the transient implicit couplings
    system: DelaySystem
    delta_T: np.ndarray
    # pieces kept for diagnostics and tests
    mom_k: np.ndarray  # (6, 4, nc, nc)
    prop: np.ndarray  # (N, nc, nc)
    phi_d: np.ndarray

    def node_weight(self, m: int, node: int) -> np.ndarray:
        """Weight matrix of load node ``node`` in ``c(t_m)`` with the actual (transient) stencils."""
        N = self.N
        W = np.zeros((self.nc, self.nc))
        for j in range(max(m - N, node - 4), min(m - 1, node + 3) + 1):
            start, deg = K.load_stencil(j, m, N)
            if deg < 0 or not (start <= node <= start + deg):
                continue
            t = K.stencil_type(start - j, deg)
            a = j - (m - N)
            W += self.prop[a] @ self.mom_k[t, node - start]
        return W

    def window_weights(self, m: int) -> np.ndarray:
        """Weights of the load nodes ``m−N−2 … m`` in ``c(t_m)`` (shape (N+3, nc, nc)).

        The direct per-interval sum with the actual stencils, for checks; it leaves out the
        segment-start upgrade at ``m = 1`` and ``m = N + 1`` (which also uses ``f'``).
        """
        N = self.N
        out = np.zeros((N + 3, self.nc, self.nc))
        for j in range(m - N, m):
            start, deg = K.load_stencil(j, m, N)
            if deg < 0:
                continue
            t = K.stencil_type(start - j, deg)
            a = j - (m - N)
            for k in range(deg + 1):
                node = start + k
                if node >= 0:
                    out[node - (m - N - 2)] += self.prop[a] @ self.mom_k[t, k]
        return out


def _output_blocks(system: DelaySystem, names, delta_T):
    """Stack the rows of the requested outputs; state labels are accepted as outputs too."""
    n, p, nc = system.n_states, system.n_inputs, system.n_costates
    C, Cd, Ec, D, T, labels = [], [], [], [], [], []
    for name in names:
        if name in system.outputs:
            o = system.outputs[name]
            C.append(o.C)
            Cd.append(o.C_delay)
            Ec.append(o.E_costate)
            D.append(o.D)
            T.append(o.E_terminal @ delta_T)
            coords = system.output_coords.get(name, ())
            rows = o.C.shape[0]
            labels += [name if rows == 1 else f"{name}[{c}]" for c in (coords or range(rows))]
        elif name in system.state_labels:
            i = system.state_labels.index(name)
            row = np.zeros((1, n))
            row[0, i] = 1.0
            C.append(row)
            Cd.append(np.zeros((1, n)))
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
        return z(n), z(n), z(nc), z(p), np.zeros(0), []
    return np.vstack(C), np.vstack(Cd), np.vstack(Ec), np.vstack(D), np.concatenate(T), labels


def build_plan(system: DelaySystem, dt: float, delta_T, outputs=()) -> FastPlan:
    """Precompute and pack the ``fast`` scheme for ``system`` on step ``dt`` (see module doc)."""
    N = window_steps(system.delay, dt)
    h = float(system.delay) / N  # the exact step on which d̄ = N h
    n, p, nc = system.n_states, system.n_inputs, system.n_costates
    delta_T = np.asarray(delta_T, dtype=float).reshape(nc)
    if not np.all(np.isfinite(delta_T)):
        raise ValueError("terminal value δ_T contains non-finite entries")
    A, Ad, B, E, ET = system.A, system.A_delay, system.B, system.E_costate, system.E_terminal
    w = system.window
    Lam, Kf, G, H = w.generator, w.forcing, w.state_map, w.input_map

    # ---- state step: e^{Ah} and J^A_q = h ∫₀¹ e^{Ah(1−s)} s^q ds ---------------------------------
    PhiA, mA = _chain_moments(A * h)
    JA = [h * M for M in mA]
    Q00 = 2 * JA[3] - 3 * JA[2] + JA[0]  # Hermite basis h00 = 2σ³ − 3σ² + 1
    Q10 = h * (JA[3] - 2 * JA[2] + JA[1])  # h·h10, h10 = σ³ − 2σ² + σ
    Q01 = -2 * JA[3] + 3 * JA[2]  # h01 = −2σ³ + 3σ²
    Q11 = h * (JA[3] - JA[2])  # h·h11, h11 = σ³ − σ²

    # ---- window: J^Λ_q = h ∫₀¹ e^{−Λhσ} σ^q dσ, P_a = e^{−Λ a h}, Φ_d = e^{−Λ d̄} ---------------------
    P1, mL = _chain_moments(-Lam * h)  # mL[k] = ∫₀¹ e^{−Λh(1−s)} s^k ds
    JL = []
    for q in range(4):  # σ = 1 − s: ∫ e^{−Λhσ} σ^q dσ = Σ_k C(q,k) (−1)^k mL[k]
        JL.append(h * sum(math.comb(q, k) * (-1) ** k * mL[k] for k in range(q + 1)))
    prop = np.empty((N, nc, nc))
    prop[0] = np.eye(nc)
    for a in range(1, N):
        prop[a] = prop[a - 1] @ P1  # contracting products: no growth of round-off
    phi_d = scipy.linalg.expm(-Lam * float(system.delay))

    mom_k = np.zeros((len(_TYPES), 4, nc, nc))
    qu = np.zeros((len(_TYPES), 4, n, p))
    for t, (off, deg) in enumerate(_TYPES):
        assert K.stencil_type(off, deg) == t
        coef = _lagrange(off, deg)
        for k in range(deg + 1):
            mom_k[t, k] = sum(coef[k, q] * JL[q] for q in range(4)) @ Kf
            qu[t, k] = sum(coef[k, q] * JA[q] for q in range(4)) @ B

    # standard weights of the window nodes m−N+k (k = 0..N)
    weights = np.zeros((N + 1, nc, nc))
    for a in range(N):  # interval a of the window: [t_{m−N+a}, t_{m−N+a+1}]
        s = min(max(a - 1, 0), N - 3)
        t = K.stencil_type(s - a, 3)
        for k in range(4):
            weights[s + k] += prop[a] @ mom_k[t, k]

    # ---- implicit coupling: c_m = ck + W f_m, x_m = q + Z f_m, f_m = (I − G Z)⁻¹ (G q + H u_m) -----
    Y = Q01 @ E + Q11 @ E @ Lam

    def coupling(Wn):
        Z = Y @ Wn + Q11 @ E @ phi_d @ Kf
        Mi = np.eye(nc) - G @ Z
        cond = np.linalg.cond(Mi)
        if not np.isfinite(cond) or cond > 1e12:
            raise np.linalg.LinAlgError(f"fast: implicit load coupling is singular (cond = {cond:.3g}); reduce dt")
        return Z, np.linalg.inv(Mi)

    plan_stub = FastPlan(
        F=np.zeros(0), I=np.zeros(0, dtype=np.int64), N=N, dt=h, n=n, p=p, nc=nc, ny=0, state_len=0,
        weights=weights, variants={}, system=system, delta_T=delta_T, mom_k=mom_k, prop=prop, phi_d=phi_d,
    )  # fmt: skip
    std_new = weights[N]
    variants = {}
    scale = max(1.0, float(np.abs(std_new).max()))
    for m in range(1, 2 * N + 8):
        Wn = plan_stub.node_weight(m, m)
        if np.abs(Wn - std_new).max() > 1e-14 * scale:
            variants[m] = Wn
    # newest interval [t_b, t_b + h] of a segment (b = 0, d̄) at t_b + h: quadratic through f_b,
    # f'(t_b⁺), f_{b+1} instead of linear (weights f_b: J0 − J2, h f'_b: J1 − J2, f_{b+1}: J2
    # against linear f_b: J0 − J1, f_{b+1}: J1)
    D1 = prop[N - 1] @ (JL[1] - JL[2]) @ Kf
    for m in (1, N + 1):
        variants[m] = plan_stub.node_weight(m, m) - D1
    Z0, M0 = coupling(std_new)
    var_nodes = sorted(variants)
    var_list = [(std_new, Z0, M0)] + [(variants[m], *coupling(variants[m])) for m in var_nodes]
    plan_stub.variants = {m: var_list[i + 1] for i, m in enumerate(var_nodes)}

    Cy, Cdy, Ey, Dy, Ty, _ = _output_blocks(system, tuple(outputs), delta_T)
    ny = Cy.shape[0]

    kconst = (Q00 + Q01) @ ET @ delta_T - (Q10 + Q11) @ E @ Lam @ phi_d @ delta_T
    blocks = {
        K.O_PHIA: PhiA,
        K.O_QAD0: Q00 @ Ad,
        K.O_QAD0D: Q10 @ Ad,
        K.O_QAD1: Q01 @ Ad,
        K.O_QAD1D: Q11 @ Ad,
        K.O_QC0: Q00 @ E + Q10 @ E @ Lam,
        K.O_QF0: Q10 @ E @ phi_d @ Kf,
        K.O_QFD0: -Q10 @ E @ Kf,
        K.O_QFD1: -Q11 @ E @ Kf,
        K.O_Y: Y,
        K.O_KCONST: kconst,
        K.O_QU: qu,
        K.O_WK: weights[:N].transpose(1, 0, 2).reshape(nc, N * nc),
        K.O_PDT: phi_d @ delta_T,
        K.O_PA: prop,
        K.O_MOMK: mom_k,
        K.O_ZV: np.stack([v[1] for v in var_list]),
        K.O_MINV: np.stack([v[2] for v in var_list]),
        K.O_WNEW: np.stack([v[0] for v in var_list]),
        K.O_G: G,
        K.O_H: H,
        K.O_A: A,
        K.O_AD: Ad,
        K.O_E: E,
        K.O_B: B,
        K.O_ETD: ET @ delta_T,
        K.O_OC: Cy,
        K.O_OCD: Cdy,
        K.O_OE: Ey,
        K.O_OD: Dy,
        K.O_OT: Ty,
        K.O_PHID: phi_d,
        K.O_START: D1,
        K.O_STEP: np.array([h]),
    }
    I = np.zeros(K.I_VBASE + len(var_list), dtype=np.int64)
    I[K.I_N], I[K.I_NX], I[K.I_P], I[K.I_NC] = N, n, p, nc
    R = N + 4  # the window's N + 1 nodes, two before it, and the slot being written
    I[K.I_R], I[K.I_NV], I[K.I_NY] = R, len(var_list), ny
    I[K.I_VMAX] = max(var_nodes) if var_nodes else -1
    I[K.I_VBASE] = -1
    for i, m in enumerate(var_nodes):
        I[K.I_VBASE + 1 + i] = m
    parts, off = [], 0
    for key, arr in blocks.items():
        a = np.ascontiguousarray(arr, dtype=float).ravel()
        I[key] = off
        parts.append(a)
        off += a.size
    F = np.concatenate(parts)
    F.setflags(write=False)
    # state layout
    so = 0
    for key, size in ((K.S_X, R * n), (K.S_XD, R * n), (K.S_F, 2 * R * nc), (K.S_C, nc), (K.S_R, n),
                      (K.S_CK, nc), (K.S_TMP, nc), (K.S_RHS, nc)):  # fmt: skip
        I[key] = so
        so += size
    I[K.S_LEN] = so
    I.setflags(write=False)
    plan_stub.F, plan_stub.I, plan_stub.ny, plan_stub.state_len = F, I, ny, so
    return plan_stub
