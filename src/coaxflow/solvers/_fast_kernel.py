"""Compiled (numba) time loop of the ``fast`` solver and of the real-time stepper.

Everything a step needs lives in three flat arrays, so that a compiled call takes a handful of
arguments (numba's per-call dispatch cost grows with the argument count, which matters for the
real-time stepper):

* ``F`` (float64): every precomputed matrix, row-major, at the offsets stored in ``I``;
* ``I`` (int64): sizes, the offsets into ``F`` and into the state ``S``, the transient variants;
* ``S`` (float64): the mutable state: ring buffers of ``x``, ``ẋ`` and the load ``f``, the current
  co-state ``c`` and scratch vectors.

The layout is written by :mod:`coaxflow.solvers._fast_plan`; the scheme is documented in
:mod:`coaxflow.solvers.fast`.  No function here allocates: all vectors are slices of ``S`` by
offset, all loops are explicit.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# ---- header of I: sizes --------------------------------------------------------------------
I_N = 0  # window nodes per delay, N = d̄/h
I_NX = 1  # states n
I_P = 2  # inputs p
I_NC = 3  # co-states nc
I_R = 4  # ring length (N + 4)
I_NV = 5  # number of implicit-coupling variants (variant 0 is the standard one)
I_NY = 6  # stepper outputs
I_VMAX = 7  # largest node that has a non-standard variant
# ---- offsets into F ---------------------------------------------------------------------------
O_PHIA = 8  # e^{Ah}                                   (n, n)
O_QAD0 = 9  # Q00 A_d                                  (n, n)
O_QAD0D = 10  # Q10 A_d  (Hermite slope weight ×h)      (n, n)
O_QAD1 = 11  # Q01 A_d                                 (n, n)
O_QAD1D = 12  # Q11 A_d                                (n, n)
O_QC0 = 13  # Q00 E + Q10 E Λ                          (n, nc)
O_QF0 = 14  # Q10 E Φ_d K                              (n, nc)
O_QFD0 = 15  # −Q10 E K                                (n, nc)
O_QFD1 = 16  # −Q11 E K                                (n, nc)
O_Y = 17  # Q01 E + Q11 E Λ                            (n, nc)
O_KCONST = 18  # terminal-value part of the step       (n,)
O_QU = 19  # input-hold weights, 6 stencil types × 4   (6, 4, n, p)
O_WK = 20  # window weights of the known nodes         (nc, N·nc)
O_PDT = 21  # Φ_d δ_T                                  (nc,)
O_PA = 22  # e^{−Λ a h}, a = 0..N−1                    (N, nc, nc)
O_MOMK = 23  # interval moments × K, 6 types × 4       (6, 4, nc, nc)
O_ZV = 24  # implicit coupling per variant             (nv, n, nc)
O_MINV = 25  # (I − G Z_v)⁻¹ per variant               (nv, nc, nc)
O_WNEW = 26  # weight of the newest load node          (nv, nc, nc)
O_G = 27  # load map G                                 (nc, n)
O_H = 28  # load map H                                 (nc, p)
O_A = 29  # A                                          (n, n)
O_AD = 30  # A_d                                       (n, n)
O_E = 31  # E                                          (n, nc)
O_B = 32  # B                                          (n, p)
O_ETD = 33  # E_T δ_T                                  (n,)
O_OC = 34  # stepper outputs: C                        (ny, n)
O_OCD = 35  # C_d                                      (ny, n)
O_OE = 36  # E_c                                       (ny, nc)
O_OD = 37  # D                                         (ny, p)
O_OT = 38  # E_T,out δ_T                               (ny,)
O_PHID = 39  # Φ_d = e^{−Λ d̄}                          (nc, nc)
O_START = 50  # first-interval Hermite correction D_1    (nc, nc)
O_STEP = 51  # the step h                               (1,)
# ---- offsets into S ---------------------------------------------------------------------------
S_X = 40  # ring of x, R × n
S_XD = 41  # ring of ẋ (right limits), R × n
S_F = 42  # doubled ring of f (right limits), 2R × nc
S_C = 43  # current co-state c_n (nc)
S_R = 44  # scratch (n)
S_CK = 45  # scratch (nc)
S_TMP = 46  # scratch (nc)
S_RHS = 47  # scratch (nc)
S_LEN = 48  # length of S
I_VBASE = 52  # variant k's node m at I[I_VBASE + k] (k = 0 is the standard variant, node −1)

STENCIL_TYPES = 6  # (offset, degree) = (0,1), (−1,2), (0,2), (−2,3), (−1,3), (0,3)

# status codes returned by the kernels
OK = 0
NONFINITE = 1
BAD_INPUT = 2


@njit(cache=True, inline="always")
def stencil_type(offset: int, deg: int) -> int:
    """Index of the Lagrange stencil with nodes ``j+offset … j+offset+deg`` for interval ``[j, j+1]``."""
    return deg * (deg - 1) // 2 + offset + deg - 1


@njit(cache=True)
def load_stencil(j: int, m: int, N: int):
    """Interpolation stencil of the load on interval ``[t_j, t_{j+1}]`` in the window at ``t_m``.

    Returns ``(start, deg)``: the nodes ``start … start+deg``, or ``deg = −1`` for an interval
    before ``t = 0`` (no load there, the rotors were at rest).  The load is smooth on the
    segments ``[0, d̄]`` and ``[d̄, ∞)`` (it jumps at 0 and its second derivative jumps at d̄), so
    a stencil never crosses ``t = d̄``.  Inside a segment it is the cubic centred on the interval,
    shifted inward at the ends of the window; where the part of a segment inside the window
    holds fewer than four nodes, the stencil reaches up to two nodes before the window (the
    ring keeps them), and only where even that is impossible (the first steps after ``t = 0``
    and ``t = d̄``) is the degree lowered.
    """
    if j < 0:
        return 0, -1
    if j >= N:
        lo = N
        hi = m
    else:
        lo = 0
        hi = N if N < m else m
    left = lo if lo > m - N else m - N
    if hi - left < 3:
        left = m - N - 2
        if left < hi - 3:
            left = hi - 3
        if left < lo:
            left = lo
    deg = hi - left
    if deg > 3:
        deg = 3
    start = j - 1
    if start < left:
        start = left
    if start > hi - deg:
        start = hi - deg
    return start, deg


@njit(cache=True, inline="always")
def standard_start(j: int, m: int, N: int) -> int:
    """First node of the standard (breakpoint-free) cubic stencil of interval ``j`` at ``t_m``."""
    s = j - 1
    if s < m - N:
        s = m - N
    if s > m - 3:
        s = m - 3
    return s


# Reassociation lets LLVM vectorize the dot products (a few times faster); it changes round-off
# only.  No 'nnan'/'ninf' flags: the non-finite checks below must keep working.
_FM = {"reassoc", "contract"}


@njit(cache=True, fastmath=_FM)
def _mv(F, off, rows, cols, x, xo, y, yo, scale):
    """``y[yo:yo+rows] += scale · M @ x[xo:xo+cols]`` with ``M`` row-major at ``F[off:]``.

    Slices are views (no allocation); indexing them from ``range`` keeps the indices provably
    non-negative, so LLVM drops the wraparound checks and vectorizes the reduction.
    """
    xv = x[xo : xo + cols]
    for i in range(rows):
        row = F[off + i * cols : off + (i + 1) * cols]
        acc = 0.0
        for k in range(cols):
            acc += row[k] * xv[k]
        y[yo + i] += scale * acc


@njit(cache=True, fastmath=_FM)
def _mv_u(F, off, rows, cols, U, row, y, yo):
    """``y[yo:yo+rows] += M @ U[row, :]``."""
    for i in range(rows):
        acc = 0.0
        base = off + i * cols
        for k in range(cols):
            acc += F[base + k] * U[row, k]
        y[yo + i] += acc


@njit(cache=True, inline="always")
def _urow(j, umod):
    return j if umod == 0 else j % umod


@njit(cache=True, inline="always")
def _slot(j, R):
    s = j % R
    if s < 0:
        s += R
    return s



@njit(cache=True)
def _load_contrib(F, I, S, m, j, start, deg, scale, oo):
    """``S[oo:oo+nc] += scale · P_a Σ_k MomK[type, k] f_{start+k}`` for interval ``j`` at ``t_m``."""
    N = I[I_N]
    nc = I[I_NC]
    R = I[I_R]
    a = j - (m - N)
    t = stencil_type(start - j, deg)
    tmp = I[S_TMP]
    for i in range(nc):
        S[tmp + i] = 0.0
    for k in range(deg + 1):
        node = start + k
        if node < 0:
            continue  # no load before t = 0
        fo = I[S_F] + _slot(node, R) * nc
        _mv(F, I[O_MOMK] + ((t * 4 + k) * nc) * nc, nc, nc, S, fo, S, tmp, 1.0)
    _mv(F, I[O_PA] + a * nc * nc, nc, nc, S, tmp, S, oo, scale)


@njit(cache=True)
def _correct_one(F, I, S, m, j, oo):
    N = I[I_N]
    s_std = standard_start(j, m, N)
    start, deg = load_stencil(j, m, N)
    if deg == 3 and start == s_std:
        return
    if deg > 0:
        _load_contrib(F, I, S, m, j, start, deg, 1.0, oo)
    _load_contrib(F, I, S, m, j, s_std, 3, -1.0, oo)


@njit(cache=True)
def _corrections(F, I, S, m, oo):
    """Add the difference between the actual and the standard stencils near the breakpoints.

    Only intervals within three nodes of ``t = 0`` or ``t = d̄`` can differ, so this is empty once
    the window has passed ``t = d̄`` (``t_m > 2d̄ + 4h``): the steady cost is the dot product alone.
    """
    N = I[I_N]
    lo1 = m - N if m - N > -3 else -3
    hi1 = m - 1 if m - 1 < 3 else 3
    for j in range(lo1, hi1 + 1):
        _correct_one(F, I, S, m, j, oo)
    lo2 = m - N
    if lo2 < N - 3:
        lo2 = N - 3
    if lo2 < hi1 + 1:
        lo2 = hi1 + 1
    hi2 = m - 1 if m - 1 < N + 3 else N + 3
    for j in range(lo2, hi2 + 1):
        _correct_one(F, I, S, m, j, oo)


@njit(cache=True)
def _window_known(F, I, S, m, oo):
    """``S[oo:oo+nc] = Φ_d δ_T + Σ_{k=m−N}^{m−1} W_k f_k`` (+ breakpoint corrections).

    Eqs. 3.35-3.36 in matrix form: the exact finite-window convolution of the interpolated load
    history with the kernel e^{−Λu}K, as one contiguous matrix-vector product over the doubled
    ring buffer.  The newest node ``m`` is excluded (its slot is zero): it is coupled implicitly.
    """
    N = I[I_N]
    nc = I[I_NC]
    R = I[I_R]
    for i in range(nc):
        S[oo + i] = F[I[O_PDT] + i]
    fo = I[S_F] + _slot(m - N, R) * nc
    _mv(F, I[O_WK], nc, N * nc, S, fo, S, oo, 1.0)
    if m <= 2 * N + 4:
        _corrections(F, I, S, m, oo)


@njit(cache=True)
def _segment_start(F, I, S, U, umod, u_hi, node, oo):
    """Upgrade the newest interval ``[t_b, t_b + h]`` of a segment (``b = 0`` or ``d̄``) in ``c(t_b + h)``
    from linear to the quadratic through ``f_b``, ``f'(t_b⁺)`` and ``f_{b+1}``:
    ``S[oo:] += D_1 (f_b + h f'(t_b⁺))`` (the ``f_{b+1}`` part is in the implicit variant).

    ``f' = G ẋ + H u'`` with ``ẋ(t_b⁺)`` from the ring and ``u'`` from the available input samples
    (one-sided at ``t = 0``).  Without this the co-state — and every output that contains it —
    would be third-order accurate at these two nodes.
    """
    n = I[I_NX]
    nc = I[I_NC]
    p = I[I_P]
    R = I[I_R]
    tmp = I[S_TMP]
    h = F[I[O_STEP]]
    sb = _slot(node, R)
    for i in range(nc):
        S[tmp + i] = S[I[S_F] + sb * nc + i]  # f_b
    _mv(F, I[O_G], nc, n, S, I[S_XD] + sb * n, S, tmp, h)  # + h G ẋ_b
    hop = F[I[O_H] :]
    for k in range(p):
        if node == 0:
            r0, r1, r2, r3 = _urow(0, umod), _urow(1, umod), _urow(2, umod), _urow(3, umod)
            if u_hi >= 3:
                du = (-11.0 * U[r0, k] + 18.0 * U[r1, k] - 9.0 * U[r2, k] + 2.0 * U[r3, k]) / 6.0
            elif u_hi == 2:
                du = (-3.0 * U[r0, k] + 4.0 * U[r1, k] - U[r2, k]) / 2.0
            else:
                du = U[r1, k] - U[r0, k]
        else:  # cubic through t_{b−2} … t_{b+1}, differentiated at t_b
            rm2, rm1 = _urow(node - 2, umod), _urow(node - 1, umod)
            r0, r1 = _urow(node, umod), _urow(node + 1, umod)
            du = (U[rm2, k] - 6.0 * U[rm1, k] + 3.0 * U[r0, k] + 2.0 * U[r1, k]) / 6.0
        for i in range(nc):
            S[tmp + i] += hop[i * p + k] * du
    _mv(F, I[O_START], nc, nc, S, tmp, S, oo, 1.0)


@njit(cache=True)
def _variant(I, m):
    if m > I[I_VMAX]:
        return 0
    for k in range(1, I[I_NV]):
        if I[I_VBASE + k] == m:
            return k
    return 0


@njit(cache=True)
def _write_f(I, S, node, src):
    """Store the load vector ``S[src:src+nc]`` as node ``node`` in both halves of the f ring."""
    nc = I[I_NC]
    R = I[I_R]
    s = _slot(node, R)
    a = I[S_F] + s * nc
    b = I[S_F] + (s + R) * nc
    for i in range(nc):
        v = S[src + i]
        S[a + i] = v
        S[b + i] = v


@njit(cache=True)
def _xdot(F, I, S, m, U, urow):
    """``ẋ_m = A x_m + A_d x_{m−N} + E c_m + E_T δ_T + B u_m`` (right limit), into the ring."""
    n = I[I_NX]
    nc = I[I_NC]
    p = I[I_P]
    N = I[I_N]
    R = I[I_R]
    xo = I[S_X] + _slot(m, R) * n
    xdo = I[S_XD] + _slot(m, R) * n
    for i in range(n):
        S[xdo + i] = F[I[O_ETD] + i]
    _mv(F, I[O_A], n, n, S, xo, S, xdo, 1.0)
    if m - N >= 0:
        _mv(F, I[O_AD], n, n, S, I[S_X] + _slot(m - N, R) * n, S, xdo, 1.0)
    _mv(F, I[O_E], n, nc, S, I[S_C], S, xdo, 1.0)
    _mv_u(F, I[O_B], n, p, U, urow, S, xdo)


@njit(cache=True)
def start(F, I, S, U, umod):
    """Node 0 from rest: ``x_0 = 0``, ``c_0 = Φ_d δ_T``, ``f_0 = H u(0⁺)``, ``ẋ_0`` (right limit).

    Everything before ``t = 0`` is zero (§3.2.4): the rings start zeroed, and the load jumps from
    0 to ``f_0`` at ``t = 0`` (``f_0`` is stored as the right limit; intervals before 0 carry no
    load in the window quadrature).
    """
    nc = I[I_NC]
    p = I[I_P]
    for i in range(S.shape[0]):
        S[i] = 0.0
    c = I[S_C]
    for i in range(nc):
        S[c + i] = F[I[O_PDT] + i]
    rhs = I[S_RHS]
    _mv_u(F, I[O_H], nc, p, U, _urow(0, umod), S, rhs)
    _write_f(I, S, 0, rhs)
    _xdot(F, I, S, 0, U, _urow(0, umod))


@njit(cache=True)
def advance(F, I, S, nstep, U, umod, u_hi):
    """Advance from node ``nstep`` to ``m = nstep + 1``; return :data:`OK` or :data:`NONFINITE`.

    ``U`` holds the input samples (node ``j`` in row ``j``, or ``j % umod`` for a ring);
    ``u_hi`` is the last node whose input is available (``m`` for the causal stepper, the last
    grid node when the whole input history is known in advance).
    """
    n = I[I_NX]
    nc = I[I_NC]
    p = I[I_P]
    N = I[I_N]
    R = I[I_R]
    m = nstep + 1
    r = I[S_R]
    ck = I[S_CK]
    rhs = I[S_RHS]
    sn = _slot(nstep, R)
    # ---- explicit part of the exponential step with the Hermite hold on g --------------------
    for i in range(n):
        S[r + i] = F[I[O_KCONST] + i]
    _mv(F, I[O_PHIA], n, n, S, I[S_X] + sn * n, S, r, 1.0)
    _mv(F, I[O_QC0], n, nc, S, I[S_C], S, r, 1.0)
    _mv(F, I[O_QF0], n, nc, S, I[S_F] + sn * nc, S, r, 1.0)
    if nstep - N >= 0:  # x(t_n − d̄), and the right limits of ẋ and f there
        s0 = _slot(nstep - N, R)
        _mv(F, I[O_QAD0], n, n, S, I[S_X] + s0 * n, S, r, 1.0)
        _mv(F, I[O_QAD0D], n, n, S, I[S_XD] + s0 * n, S, r, 1.0)
        _mv(F, I[O_QFD0], n, nc, S, I[S_F] + s0 * nc, S, r, 1.0)
    if m - N > 0:  # left limits at t_m − d̄ (zero at and before t = 0)
        s1 = _slot(m - N, R)
        _mv(F, I[O_QAD1], n, n, S, I[S_X] + s1 * n, S, r, 1.0)
        _mv(F, I[O_QAD1D], n, n, S, I[S_XD] + s1 * n, S, r, 1.0)
        _mv(F, I[O_QFD1], n, nc, S, I[S_F] + s1 * nc, S, r, 1.0)
    # input hold: the Lagrange polynomial through up to four samples around [t_n, t_m]
    deg = u_hi if u_hi < 3 else 3
    us = nstep - 1
    if us > u_hi - deg:
        us = u_hi - deg
    if us < 0:
        us = 0
    t = stencil_type(us - nstep, deg)
    for k in range(deg + 1):
        _mv_u(F, I[O_QU] + ((t * 4 + k) * n) * p, n, p, U, _urow(us + k, umod), S, r)
    # ---- co-state window at t_m from the stored loads (newest node zeroed) ---------------------
    sm = _slot(m, R)
    fa = I[S_F] + sm * nc
    fb = I[S_F] + (sm + R) * nc
    for i in range(nc):
        S[fa + i] = 0.0
        S[fb + i] = 0.0
    _window_known(F, I, S, m, ck)
    if m == 1 or m == N + 1:
        _segment_start(F, I, S, U, umod, u_hi, m - 1, ck)
    # ---- implicit coupling through the newest load f_m, solved exactly ---------------------------
    # q = r + Y ck;  f_m = (I − G Z_v)⁻¹ (G q + H u_m);  x_m = q + Z_v f_m;  c_m = ck + W_v f_m
    v = _variant(I, m)
    _mv(F, I[O_Y], n, nc, S, ck, S, r, 1.0)
    tmp = I[S_TMP]
    for i in range(nc):
        S[tmp + i] = 0.0
    _mv(F, I[O_G], nc, n, S, r, S, tmp, 1.0)
    _mv_u(F, I[O_H], nc, p, U, _urow(m, umod), S, tmp)
    for i in range(nc):
        S[rhs + i] = 0.0
    _mv(F, I[O_MINV] + v * nc * nc, nc, nc, S, tmp, S, rhs, 1.0)  # rhs = f_m
    xo = I[S_X] + sm * n
    for i in range(n):
        S[xo + i] = S[r + i]
    _mv(F, I[O_ZV] + v * n * nc, n, nc, S, rhs, S, xo, 1.0)
    c = I[S_C]
    for i in range(nc):
        S[c + i] = S[ck + i]
    _mv(F, I[O_WNEW] + v * nc * nc, nc, nc, S, rhs, S, c, 1.0)
    _write_f(I, S, m, rhs)
    _xdot(F, I, S, m, U, _urow(m, umod))
    ok = True
    for i in range(n):
        if not np.isfinite(S[xo + i]):
            ok = False
    for i in range(nc):
        if not np.isfinite(S[c + i]):
            ok = False
    return OK if ok else NONFINITE


@njit(cache=True)
def solve_loop(F, I, S, U, n_steps, X, XD, C):
    """Whole-trajectory loop: fills ``X`` (x), ``XD`` (ẋ) and ``C`` (c) on nodes 0..n_steps.

    Returns 0 on success, else the node at which a non-finite value appeared.
    """
    n = I[I_NX]
    nc = I[I_NC]
    R = I[I_R]
    start(F, I, S, U, 0)
    for k in range(n_steps + 1):
        if k > 0:
            if advance(F, I, S, k - 1, U, 0, n_steps) != OK:
                return k
        s = _slot(k, R)
        for i in range(n):
            X[k, i] = S[I[S_X] + s * n + i]
            XD[k, i] = S[I[S_XD] + s * n + i]
        for i in range(nc):
            C[k, i] = S[I[S_C] + i]
    return 0


@njit(cache=True)
def outputs(F, I, S, m, U, umod, y):
    """Stepper outputs at node ``m``: ``y = C x + C_d x(t−d̄) + E c + E_T δ_T + D u``."""
    n = I[I_NX]
    nc = I[I_NC]
    p = I[I_P]
    N = I[I_N]
    R = I[I_R]
    ny = I[I_NY]
    for i in range(ny):
        y[i] = F[I[O_OT] + i]
    _mv(F, I[O_OC], ny, n, S, I[S_X] + _slot(m, R) * n, y, 0, 1.0)
    if m - N >= 0:
        _mv(F, I[O_OCD], ny, n, S, I[S_X] + _slot(m - N, R) * n, y, 0, 1.0)
    _mv(F, I[O_OE], ny, nc, S, I[S_C], y, 0, 1.0)
    _mv_u(F, I[O_OD], ny, p, U, _urow(m, umod), y, 0)


@njit(cache=True)
def stepper_start(F, I, S, U, u0):
    """Start the stepper from rest with ``u(0⁺) = u0`` (input ring of 4 rows)."""
    for k in range(u0.shape[0]):
        U[0, k] = u0[k]
    start(F, I, S, U, 4)


@njit(cache=True)
def stepper_step(F, I, S, U, nstep, u, y):
    """One real-time step from node ``nstep`` with the input sample ``u`` at the new node."""
    m = nstep + 1
    row = m % 4
    for k in range(u.shape[0]):
        if not np.isfinite(u[k]):
            return BAD_INPUT
        U[row, k] = u[k]
    st = advance(F, I, S, nstep, U, 4, m)
    outputs(F, I, S, m, U, 4, y)
    return st


@njit(cache=True)
def stepper_run(F, I, S, U, nstep, useq, Y):
    """``len(useq)`` real-time steps in one compiled loop; returns the number of steps done."""
    for k in range(useq.shape[0]):
        m = nstep + k + 1
        row = m % 4
        for q in range(useq.shape[1]):
            U[row, q] = useq[k, q]
        if advance(F, I, S, nstep + k, U, 4, m) != OK:
            return k
        outputs(F, I, S, m, U, 4, Y[k])
    return useq.shape[0]
