"""Compiled (numba) time loop of the ``fast`` solver and of the real-time stepper.

Everything a step needs lives in three flat arrays ``F`` (the precomputed matrices), ``I`` (sizes,
offsets, strides) and ``S`` (the mutable state), so that a compiled call takes a handful of
arguments (numba's per-call dispatch cost grows with the argument count, which matters for the
real-time stepper).  Their layout is :mod:`coaxflow.solvers._fast_layout`; the plan
(:mod:`coaxflow.solvers._fast_plan`) fills them; the scheme is documented in
:mod:`coaxflow.solvers.fast`.  No function here allocates: all vectors are slices of ``S`` by
offset, all loops are explicit.
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit, types
from numba.core.errors import TypingError
from numba.extending import intrinsic

from coaxflow.solvers import _fast_layout
from coaxflow.solvers._fast_layout import (  # the slots of the work arrays and the status codes
    BAD_INPUT, I_ASW, I_BK, I_DCOL, I_DIAG, I_E, I_FRAC, I_KAPPA, I_KHI, I_KLO, I_N, I_N2, I_NC,
    I_ND, I_NV, I_NX, I_NY, I_P, I_PH, I_PHO, I_R, I_RG, I_SPLIT, I_VBASE, I_VMAX, I_WMODE, I_XI0,
    I_XI1, NONFINITE, OK, O_AS, O_BS, O_CXD, O_DPHID, O_DW, O_ETS, O_H, O_HD0, O_HERM, O_JT, O_KD,
    O_KF, O_LAGF, O_LAM, O_LPDT, O_MINV, O_MOMK, O_MOMP, O_OC, O_PA, O_PDT, O_PHIA, O_PHIDK, O_QU,
    O_SG0, O_SGN, O_SPK, O_SPX, O_SPX2, O_START, O_STEP, O_WHI, O_WK, O_WLO, O_WNEW, O_X, O_XI,
    O_ZV, S_AGG, S_C, S_CD, S_CK, S_DFF, S_DX, S_DXX, S_F, S_FP0, S_G, S_KAP, S_OP1, S_OP3, S_PRE,
    S_R, S_RHS, S_SUF, S_TMP, S_TMP2, S_UOP, S_X, S_XD, T_AS, T_BS, T_ETS, T_H, T_JT, T_MINV, T_O,
    T_PHIA, T_QU, T_ZV,
)

#: :func:`~coaxflow.solvers._fast_layout.digest` of the layout this file is compiled against.  The
#: slots become literals of the compiled code, and numba's on-disk cache knows only this file:
#: a change of the layout must change this line too, so that the cache is rebuilt.
LAYOUT_DIGEST = "1022b5f079ac8b58"
if _fast_layout.digest() != LAYOUT_DIGEST:  # pragma: no cover - a developer's edit of the layout
    raise ImportError(
        f"coaxflow.solvers._fast_layout changed: set LAYOUT_DIGEST = {_fast_layout.digest()!r} in {__name__} "
        "(numba's cache of the compiled kernel is keyed by this file only)"
    )

@intrinsic
def _data_pointer(typingctx, arr):
    """The data pointer of a C-contiguous array (for :func:`_unowned`)."""
    if not isinstance(arr, types.Array) or arr.layout != "C":
        raise TypingError(f"_unowned needs a C-contiguous array, got {arr}")
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data

    return sig, codegen


@njit(cache=True, inline="always")
def _unowned(a):
    """A view of ``a`` that carries no reference count.

    Every slice and every array argument of the helpers below would otherwise update the
    owner's reference count atomically (a quarter of a step's time at N = 10, measured with
    ``perf``).  The entry points take these views once, of their own C-contiguous arrays (the
    plan's, the state's, the trajectory's); the caller keeps the arrays alive.
    """
    return carray(_data_pointer(a), a.shape)


@njit(cache=True, inline="always")
def stencil_type(offset: int, deg: int) -> int:
    """Index of the Lagrange stencil with nodes ``j+offset … j+offset+deg`` for interval ``[j, j+1]``."""
    return deg * (deg - 1) // 2 + offset + deg - 1


@njit(cache=True)
def load_stencil_general(j: int, m: int, N: int, e: int, split: int):
    """Interpolation stencil of the load on interval ``[t_j, t_{j+1}]`` in the window at ``t_m``.

    Returns ``(start, deg)``: the nodes ``start … start+deg``, or ``deg = −1`` for an interval
    before ``t = 0`` (no load there, the rotors were at rest).  The load is smooth on the
    segments ``[0, d̄]`` and ``[d̄, ∞)`` when d̄ is a node (``split = 1``; it jumps at 0 and its
    second derivative jumps at d̄), on ``[0, ∞)`` otherwise, so a stencil never crosses a
    segment boundary.  Inside a segment it is the cubic centred on the interval, shifted inward
    at the ends of the window (whose standard stencils reach ``e`` nodes before ``t_m − N h``);
    where the part of a segment inside the window holds fewer than four nodes, the stencil
    reaches up to two more nodes back (the ring keeps them), and only where even that is
    impossible (the first steps after ``t = 0`` and ``t = d̄``) is the degree lowered.
    """
    if j < 0:
        return 0, -1
    if split == 1 and j >= N:
        lo = N
        hi = m
    else:
        lo = 0
        hi = m
        if split == 1 and N < m:
            hi = N
    wlo = m - N - e
    left = lo if lo > wlo else wlo
    if hi - left < 3:
        left = wlo - 2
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


@njit(cache=True)
def load_stencil(j: int, m: int, N: int):
    """:func:`load_stencil_general` for a delay of whole steps (e = 0, split at d̄)."""
    return load_stencil_general(j, m, N, 0, 1)


@njit(cache=True, inline="always")
def standard_start(j: int, m: int, N: int, e: int) -> int:
    """First node of the standard (breakpoint-free) cubic stencil of interval ``j`` at ``t_m``."""
    s = j - 1
    if s < m - N - e:
        s = m - N - e
    if s > m - 3:
        s = m - 3
    return s


# The per-step helpers below are inlined at numba's level: 6 % off a step at N = 10, 3 % at
# N = 20 (measured in one run against calls).  The products (`_mv_cols`, four rows per pass over
# the operand) are inlined too since issue 25: in the specialised kernel each call site then has
# literal sizes (N = 10: 0.68× the time per step of the single-row products as calls, N = 20:
# 0.61×, the generic kernel 0.94× and 0.92×; docs/performance.md, "The step against its
# arithmetic floor").  Single-row products inlined had lost their vectorization (1.4-2.1× slower).
# Reassociation lets LLVM vectorize the dot products (a few times faster); it changes round-off
# only.  No 'nnan'/'ninf' flags: the non-finite checks below must keep working.
_FM = {"reassoc", "contract"}


@njit(cache=True, fastmath=_FM, inline="always")
def _mv_cols(F, off, rows, ld, c0, cols, x, xo, y, yo, scale):
    """``y += scale · M[:, c0:c0+cols] @ x[xo:]`` for a row-major ``M`` with ``ld`` columns.

    Four rows at a time share each load of ``x`` (then the remaining rows one by one); each row's
    dot product is the same sum (its order of summation is the compiler's, as before)."""
    xb = np.uint64(xo)  # unsigned: no negative-index wraparound, so the dot vectorizes
    n4 = rows - rows % 4
    for i in range(0, n4, 4):
        b0 = np.uint64(off + i * ld + c0)
        b1 = b0 + np.uint64(ld)
        b2 = b1 + np.uint64(ld)
        b3 = b2 + np.uint64(ld)
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        for k in range(np.uint64(cols)):
            xk = x[xb + k]
            a0 += F[b0 + k] * xk
            a1 += F[b1 + k] * xk
            a2 += F[b2 + k] * xk
            a3 += F[b3 + k] * xk
        y[yo + i] += scale * a0
        y[yo + i + 1] += scale * a1
        y[yo + i + 2] += scale * a2
        y[yo + i + 3] += scale * a3
    for i in range(n4, rows):
        b = np.uint64(off + i * ld + c0)
        acc = 0.0
        for k in range(np.uint64(cols)):
            acc += F[b + k] * x[xb + k]
        y[yo + i] += scale * acc


@njit(cache=True, fastmath=_FM)
def _mv(F, off, rows, cols, x, xo, y, yo, scale):
    """``y[yo:yo+rows] += scale · M @ x[xo:xo+cols]`` with ``M`` row-major at ``F[off:]``."""
    _mv_cols(F, off, rows, cols, 0, cols, x, xo, y, yo, scale)


@njit(cache=True, fastmath=_FM)
def _mv_u(F, off, rows, cols, U, row, y, yo):
    """``y[yo:yo+rows] += M @ U[row, :]``."""
    for i in range(rows):
        acc = 0.0
        base = off + i * cols
        for k in range(cols):
            acc += F[base + k] * U[row, k]
        y[yo + i] += acc


@njit(cache=True, fastmath=_FM)
def _pmv(F, I, a, x, xo, y, yo, scale):
    """``y[yo:] += scale · e^{−Λ a h} x[xo:]`` (a diagonal in modal coordinates)."""
    nc = I[I_NC]
    if I[I_DIAG] == 1:
        d = I[O_PA] + a * nc
        for i in range(nc):
            y[yo + i] += scale * F[d + i] * x[xo + i]
    else:
        _mv(F, I[O_PA] + a * nc * nc, nc, nc, x, xo, y, yo, scale)


@njit(cache=True, inline="always")
def _urow(j, umod):
    return j if umod == 0 else j % umod


@njit(cache=True, inline="always")
def _slot(j, R):
    s = j % R
    if s < 0:
        s += R
    return s


@njit(cache=True, inline="always")
def _ph(I, j):
    """Azimuth phase of node ``j`` (0 for constant coefficients)."""
    P = I[I_PH]
    return j % P if P > 1 else 0


@njit(cache=True)
def _zero(S, o, k):
    for i in range(k):
        S[o + i] = 0.0


@njit(cache=True)
def _load_contrib(F, I, S, m, j, start, deg, scale, oo):
    """``S[oo:oo+nc] += scale · (kernel) Σ_k Mom[type, k] f_{start+k}`` for interval ``j`` at ``t_m``.

    Full intervals (j ≥ m − N) carry ``e^{−Λ a h}`` with a = j − (m − N) (and Φ_φ folded into the
    moments); the partial interval at the far end (j = m − N − 1, φ > 0) has its own moments.
    """
    N = I[I_N]
    nc = I[I_NC]
    R = I[I_R]
    t = stencil_type(start - j, deg)
    tmp = I[S_TMP2]
    _zero(S, tmp, nc)
    partial = j < m - N
    base = I[O_MOMP] if partial else I[O_MOMK]
    for k in range(deg + 1):
        node = start + k
        if node < 0:
            continue  # no load before t = 0
        fo = I[S_F] + _slot(node, R) * nc
        _mv(F, base + ((t * 4 + k) * nc) * nc, nc, nc, S, fo, S, tmp, 1.0)
    if partial:
        for i in range(nc):
            S[oo + i] += scale * S[tmp + i]
    else:
        a = j - (m - N)
        _pmv(F, I, a, S, tmp, S, oo, scale)


@njit(cache=True)
def _correct_one(F, I, S, m, j, oo):
    N = I[I_N]
    e = I[I_E]
    s_std = standard_start(j, m, N, e)
    start, deg = load_stencil_general(j, m, N, e, I[I_SPLIT])
    if deg == 3 and start == s_std:
        return
    if deg > 0:
        _load_contrib(F, I, S, m, j, start, deg, 1.0, oo)
    _load_contrib(F, I, S, m, j, s_std, 3, -1.0, oo)


@njit(cache=True)
def _corrections(F, I, S, m, oo):
    """Add the difference between the actual and the standard stencils near the breakpoints.

    Only intervals within three nodes of ``t = 0`` (or of ``t = d̄`` when it is a node) can differ,
    so this is empty once the window has passed them: the steady cost is the standard sum alone.
    """
    N = I[I_N]
    first = m - N - I[I_FRAC]  # oldest interval: the partial one when φ > 0
    lo1 = first if first > -3 else -3
    hi1 = m - 1 if m - 1 < 3 else 3
    for j in range(lo1, hi1 + 1):
        _correct_one(F, I, S, m, j, oo)
    if I[I_SPLIT] == 1:
        lo2 = first
        if lo2 < N - 3:
            lo2 = N - 3
        if lo2 < hi1 + 1:
            lo2 = hi1 + 1
        hi2 = m - 1 if m - 1 < N + 3 else N + 3
        for j in range(lo2, hi2 + 1):
            _correct_one(F, I, S, m, j, oo)


@njit(cache=True)
def _transient_until(I):
    """Last node whose window still holds a breakpoint that its standard stencils mishandle."""
    if I[I_SPLIT] == 1:
        return 2 * I[I_N] + 4
    return I[I_N] + 6


@njit(cache=True, inline="always")
def _sliding(F, I, S, m, oo):
    """Interior part of the standard window by block sums: Σ_{j=a}^{b} P^{j−a} g_j, g_j = X f_j.

    Blocks of ``Bk`` nodes: the newest (partial) block keeps a forward prefix referenced to its
    first node, each completed block its aggregate, and the oldest (partial) block the suffix
    sums ``Σ_{j=i}^{end} P^{j−i} g_j`` of every node i, computed by backward Horner one node per
    step while the block waits to enter the window's far end.  Only contracting powers P^k
    (k ≤ N) appear, so round-off never grows; the cost per step is a fixed handful of products.
    """
    N = I[I_N]
    nc = I[I_NC]
    e = I[I_E]
    Bk = I[I_BK]
    Rg = I[I_RG]
    R = I[I_R]
    a = m - N - e + I[I_KLO]
    b = m - N - e + I[I_KHI]
    if b < 0:
        return
    # g_b = X f_b (the newest interior node), into the g ring
    go = I[S_G] + _slot(b, Rg) * nc
    if I[I_KAPPA] == 1:  # X = diag(w_klo) K: g_b = w_klo ⊙ κ_b
        w = I[O_DW] + I[I_KLO] * nc
        ko = I[S_KAP] + _slot(b, R) * nc
        for i in range(nc):
            S[go + i] = F[w + i] * S[ko + i]
    else:
        _zero(S, go, nc)
        _mv(F, I[O_X], nc, nc, S, I[S_F] + _slot(b, R) * nc, S, go, 1.0)
    # forward prefix of the newest block
    beta_b = b // Bk
    sb = beta_b * Bk
    pre = I[S_PRE]
    if b == sb:
        _zero(S, pre, nc)
    _pmv(F, I, b - sb, S, go, S, pre, 1.0)
    if b == sb + Bk - 1:  # block complete: keep its aggregate
        ag = I[S_AGG] + (beta_b % 4) * nc
        for i in range(nc):
            S[ag + i] = S[pre + i]
    # one backward Horner step of the previous block's suffix sums
    beta_h = beta_b - 1
    if beta_h >= 0:
        pos = b - sb
        node = beta_h * Bk + Bk - 1 - pos
        so = I[S_SUF] + _slot(node, Rg) * nc
        g_node = I[S_G] + _slot(node, Rg) * nc
        for i in range(nc):
            S[so + i] = S[g_node + i]
        if pos > 0:
            _pmv(F, I, 1, S, I[S_SUF] + _slot(node + 1, Rg) * nc, S, so, 1.0)
    # combine: suffix of the oldest block, aggregates of the full blocks between, the prefix
    if sb <= a:  # a and b in one block: the plan's Bk ≤ (b − a + 1)/2 rules this out
        return
    _pmv(F, I, sb - a, S, pre, S, oo, 1.0)
    if a >= 0:
        beta_a = a // Bk
        so = I[S_SUF] + _slot(a, Rg) * nc
        for i in range(nc):
            S[oo + i] += S[so + i]
        first_mid = beta_a + 1
    else:
        first_mid = 0
    for beta in range(first_mid, beta_b):
        ag = I[S_AGG] + (beta % 4) * nc
        _pmv(F, I, beta * Bk - a, S, ag, S, oo, 1.0)


@njit(cache=True, fastmath=_FM, inline="always")
def _dw_sum(F, I, S, k0, k1, m, oo):
    """``S[oo:] += Σ_{k0 ≤ k < k1} w_k ⊙ κ_{m−N−e+k}`` (κ mode; the doubled ring is contiguous)."""
    nc = I[I_NC]
    w = I[O_DW] + k0 * nc
    ko = I[S_KAP] + _slot(m - I[I_N] - I[I_E] + k0, I[I_R]) * nc
    for i in range(nc):
        acc = 0.0
        for k in range(k1 - k0):
            acc += F[w + k * nc + i] * S[ko + k * nc + i]
        S[oo + i] += acc


@njit(cache=True, inline="always")
def _window_kappa(F, I, S, m, oo):
    """The standard window in κ mode: each weight is ``diag(w_k) K``, so ``W_k f_k = w_k ⊙ κ_k``."""
    N = I[I_N]
    e = I[I_E]
    if I[I_WMODE] == 0:
        _dw_sum(F, I, S, 0, N + e, m, oo)
        return
    _dw_sum(F, I, S, 0, I[I_KLO], m, oo)
    _dw_sum(F, I, S, I[I_KHI] + 1, N + e, m, oo)
    _sliding(F, I, S, m, oo)


@njit(cache=True, inline="always")
def _window_known(F, I, S, m, oo):
    """``S[oo:oo+nc] = Φ_d δ_T + Σ_{known nodes} W_k f_k`` (+ breakpoint corrections).

    Eqs. 3.35-3.36 in matrix form: the exact finite-window convolution of the interpolated load
    history with the kernel e^{−Λu}K.  The newest node ``m`` is excluded (its slot is zero): it is
    coupled implicitly.  Direct mode: one contiguous matrix-vector product over the doubled ring;
    sliding mode: the few end nodes directly and the interior by :func:`_sliding`.
    """
    N = I[I_N]
    nc = I[I_NC]
    R = I[I_R]
    e = I[I_E]
    for i in range(nc):
        S[oo + i] = F[I[O_PDT] + i]
    if I[I_KAPPA] == 1:
        _window_kappa(F, I, S, m, oo)
    elif I[I_WMODE] == 0:
        fo = I[S_F] + _slot(m - N - e, R) * nc
        _mv(F, I[O_WK], nc, (N + e) * nc, S, fo, S, oo, 1.0)
    else:
        klo = I[I_KLO]
        khi = I[I_KHI]
        if klo > 0:
            fo = I[S_F] + _slot(m - N - e, R) * nc
            _mv(F, I[O_WLO], nc, klo * nc, S, fo, S, oo, 1.0)
        nhi = N + e - 1 - khi
        if nhi > 0:
            fo = I[S_F] + _slot(m - N - e + khi + 1, R) * nc
            _mv(F, I[O_WHI], nc, nhi * nc, S, fo, S, oo, 1.0)
        _sliding(F, I, S, m, oo)
    if m <= _transient_until(I):
        _corrections(F, I, S, m, oo)
    if I[I_XI0] <= m <= I[I_XI1]:  # the load's kink at d̄: cubic stencils across it, corrected exactly
        _mv(F, I[O_XI] + (m - I[I_XI0]) * nc * nc, nc, nc, S, I[S_DFF], S, oo, 1.0)


@njit(cache=True)
def _du_at(U, umod, u_hi, node, k):
    """u'(t_node⁺)·h from the available input samples (one-sided at t = 0)."""
    if node == 0:
        r0, r1, r2, r3 = _urow(0, umod), _urow(1, umod), _urow(2, umod), _urow(3, umod)
        if u_hi >= 3:
            return (-11.0 * U[r0, k] + 18.0 * U[r1, k] - 9.0 * U[r2, k] + 2.0 * U[r3, k]) / 6.0
        if u_hi == 2:
            return (-3.0 * U[r0, k] + 4.0 * U[r1, k] - U[r2, k]) / 2.0
        return U[r1, k] - U[r0, k]
    rm2, rm1 = _urow(node - 2, umod), _urow(node - 1, umod)
    r0, r1 = _urow(node, umod), _urow(node + 1, umod)
    return (U[rm2, k] - 6.0 * U[rm1, k] + 3.0 * U[r0, k] + 2.0 * U[r1, k]) / 6.0


@njit(cache=True)
def _segment_start(F, I, S, U, umod, u_hi, node, oo):
    """Upgrade the newest interval ``[t_b, t_b + h]`` of a segment (``b = 0``, or ``d̄`` when it is
    a node) in ``c(t_b + h)`` from linear to the quadratic through ``f_b``, ``f'(t_b⁺)`` and
    ``f_{b+1}``: ``S[oo:] += D_1 (f_b + h f'(t_b⁺))`` (the ``f_{b+1}`` part is in the implicit
    variant).  ``f' = d/dt [G(t)x + H(t)u]`` at ``t_b⁺`` from the state equation; at ``t = 0``
    (x = 0) it is kept in ``S`` for the special step at ``d̄``.
    """
    n = I[I_NX]
    nc = I[I_NC]
    p = I[I_P]
    R = I[I_R]
    tmp = I[S_TMP]
    h = F[I[O_STEP]]
    sb = _slot(node, R)
    fp = I[S_FP0]
    if node == 0:  # f'(0⁺) = G(0)ẋ₀ + Ḣ(0)u₀ + H(0)u'(0⁺), ẋ₀ = E Φ_d δ_T + E_T δ_T + B u₀
        for i in range(nc):
            S[fp + i] = F[I[O_SG0] + nc * p + i]
        _mv_u(F, I[O_SG0], nc, p, U, _urow(0, umod), S, fp)
        _mv_u(F, I[O_HD0], nc, p, U, _urow(0, umod), S, fp)
    else:  # f'(t_N⁺) = (G A + Ġ) x_N + G E c_N + G E_T δ_T + G B u_N + Ḣ u_N + H u'
        o = I[O_SGN]
        for i in range(nc):
            S[fp + i] = F[o + nc * n + nc * nc + i]
        _mv(F, o, nc, n, S, I[S_X] + sb * n, S, fp, 1.0)
        _mv(F, o + nc * n, nc, nc, S, I[S_C], S, fp, 1.0)
        _mv_u(F, o + nc * n + nc * nc + nc, nc, p, U, _urow(node, umod), S, fp)
        _mv_u(F, o + nc * n + nc * nc + nc + nc * p, nc, p, U, _urow(node, umod), S, fp)
    hop = F[I[O_H] + _ph(I, node) * I[T_H] :]
    for i in range(nc):
        acc = 0.0
        for k in range(p):
            acc += hop[i * p + k] * _du_at(U, umod, u_hi, node, k)
        S[fp + i] += acc / h
    for i in range(nc):
        S[tmp + i] = S[I[S_F] + sb * nc + i] + h * S[fp + i]  # f_b + h f'(t_b⁺)
    _mv(F, I[O_START], nc, nc, S, tmp, S, oo, 1.0)


@njit(cache=True, inline="always")
def _variant(I, m):
    if m > I[I_VMAX]:
        return 0
    for k in range(1, I[I_NV]):
        if I[I_VBASE + k] == m:
            return k
    return 0


@njit(cache=True, inline="always")
def _write_f(F, I, S, node, src):
    """Store the load vector ``S[src:src+nc]`` as node ``node`` in both halves of the f ring
    (and, in κ mode, ``κ = K f`` in both halves of the κ ring)."""
    nc = I[I_NC]
    R = I[I_R]
    s = _slot(node, R)
    a = I[S_F] + s * nc
    b = I[S_F] + (s + R) * nc
    for i in range(nc):
        v = S[src + i]
        S[a + i] = v
        S[b + i] = v
    if I[I_KAPPA] == 1:
        ka = I[S_KAP] + s * nc
        kb = I[S_KAP] + (s + R) * nc
        _zero(S, ka, nc)
        _mv(F, I[O_KF], nc, nc, S, src, S, ka, 1.0)
        for i in range(nc):
            S[kb + i] = S[ka + i]


@njit(cache=True, inline="always")
def _x_delayed(F, I, S, t_node, out_x, out_d):
    """x(t − d̄) and ẋ(t − d̄) (delayed columns) at ``t = t_node`` into ``S[out_x]``, ``S[out_d]``.

    With d̄ = N h the values are the ring's (right limits); with a fraction φ they are the cubic
    Hermite interpolant of the history on ``[t_j, t_{j+1}]``, j = node − N − 1, at σ = 1 − φ
    (zero before t = 0, where the rotors are at rest: ẋ(0⁻) = 0).
    """
    nd = I[I_ND]
    n = I[I_NX]
    R = I[I_R]
    N = I[I_N]
    dc = I[I_DCOL]
    if I[I_FRAC] == 0:
        j = t_node - N
        if j < 0:
            _zero(S, out_x, nd)
            _zero(S, out_d, nd)
            return
        xo = I[S_X] + _slot(j, R) * n
        do = I[S_XD] + _slot(j, R) * nd
        for i in range(nd):
            S[out_x + i] = S[xo + I[dc + i]]
            S[out_d + i] = S[do + i]
        return
    j = t_node - N - 1
    if j < 0:
        _zero(S, out_x, nd)
        _zero(S, out_d, nd)
        return
    h = F[I[O_STEP]]
    hw = I[O_HERM]
    x0 = I[S_X] + _slot(j, R) * n
    x1 = I[S_X] + _slot(j + 1, R) * n
    d0 = I[S_XD] + _slot(j, R) * nd
    d1 = I[S_XD] + _slot(j + 1, R) * nd
    for i in range(nd):
        c = I[dc + i]
        a0, a1, b0, b1 = S[x0 + c], S[x1 + c], h * S[d0 + i], h * S[d1 + i]
        S[out_x + i] = F[hw] * a0 + F[hw + 1] * b0 + F[hw + 2] * a1 + F[hw + 3] * b1
        S[out_d + i] = (F[hw + 4] * a0 + F[hw + 5] * b0 + F[hw + 6] * a1 + F[hw + 7] * b1) / h
    if j == N:  # the interval holds d̄, where ẍ jumps: interpolate x − ½Δẍ(t−d̄)₊² and add it back
        cx = F[I[O_CXD]]
        cd = F[I[O_CXD] + 1]
        for i in range(nd):
            S[out_x + i] += cx * S[I[S_DXX] + i]
            S[out_d + i] += cd * S[I[S_DXX] + i]


@njit(cache=True, inline="always")
def _f_delayed(F, I, S, t_node, left, out, ring):
    """f(t − d̄) at ``t = t_node`` into ``S[out]`` (``left``: the left limit when d̄ is a node),
    interpolated in the ring at ``S[ring]`` (``I[S_F]``; ``I[S_KAP]`` gives K f(t − d̄))."""
    nc = I[I_NC]
    R = I[I_R]
    N = I[I_N]
    _zero(S, out, nc)
    if I[I_FRAC] == 0:
        j = t_node - N
        if j < 0 or (left and j == 0):
            return  # f(0⁻) = 0: the rotors were at rest
        fo = ring + _slot(j, R) * nc
        for i in range(nc):
            S[out + i] = S[fo + i]
        return
    j = t_node - N - 1  # interval [t_j, t_{j+1}] at σ = 1 − φ
    if j < 0:
        return
    start = j - 1
    if start < 0:
        start = 0
    top = t_node - 1  # newest node known when this is needed
    deg = top - start
    if deg > 3:
        deg = 3
    if start > top - deg:
        start = top - deg
    t = stencil_type(start - j, deg)
    lw = I[O_LAGF] + t * 4
    for k in range(deg + 1):
        w = F[lw + k]
        fo = ring + _slot(start + k, R) * nc
        for i in range(nc):
            S[out + i] += w * S[fo + i]


@njit(cache=True, inline="always")
def _cdot(F, I, S, c_off, fnow_off, fdel_off, out):
    """ċ = Φ_d K f(t) − K f(t − d̄) + Λ (c − Φ_d δ_T), the co-state equation along the window."""
    nc = I[I_NC]
    for i in range(nc):
        S[out + i] = -F[I[O_LPDT] + i]
    if I[I_KAPPA] == 1:  # the offsets are into the κ ring: Φ_d K f = φ_d ⊙ κ, K f(t − d̄) = κ_d
        lam = I[O_LAM]
        pd = I[O_DPHID]
        for i in range(nc):
            v = F[lam + i * (nc + 1)] * S[c_off + i] - S[fdel_off + i]
            if fnow_off >= 0:
                v += F[pd + i] * S[fnow_off + i]
            S[out + i] += v
        return
    if fnow_off >= 0:
        _mv(F, I[O_PHIDK], nc, nc, S, fnow_off, S, out, 1.0)
    _mv(F, I[O_KF], nc, nc, S, fdel_off, S, out, -1.0)
    if I[I_DIAG] == 1:  # modal co-states: Λ is diagonal
        lam = I[O_LAM]
        for i in range(nc):
            S[out + i] += F[lam + i * (nc + 1)] * S[c_off + i]
    else:
        _mv(F, I[O_LAM], nc, nc, S, c_off, S, out, 1.0)


@njit(cache=True, inline="always")
def _xdot(F, I, S, m, U, urow):
    """``ẋ_m`` (delayed columns, right limit) ``= A x_m + A_d x(t_m − d̄) + E c_m + E_T δ_T + B u_m``."""
    n = I[I_NX]
    nc = I[I_NC]
    p = I[I_P]
    nd = I[I_ND]
    R = I[I_R]
    q = _ph(I, m)
    xo = I[S_X] + _slot(m, R) * n
    xdo = I[S_XD] + _slot(m, R) * nd
    op = I[S_OP3]
    for i in range(n):
        S[op + i] = S[xo + i]
    for i in range(nd):
        S[op + n + i] = S[I[S_DX] + 2 * nd + i]  # x_d(t_m) (right limit)
    for i in range(nc):
        S[op + n + nd + i] = S[I[S_C] + i]
    for i in range(nd):
        S[xdo + i] = F[I[O_ETS] + q * I[T_ETS] + i]
    _mv_cols(F, I[O_AS] + q * I[T_AS], nd, n + nd + nc, 0, I[I_ASW], S, op, S, xdo, 1.0)
    _mv_u(F, I[O_BS] + q * I[T_BS], nd, p, U, urow, S, xdo)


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
    _write_f(F, I, S, 0, rhs)
    _xdot(F, I, S, 0, U, _urow(0, umod))
    if I[I_FRAC] == 1:  # the jumps at d̄ of ẍ and f'' follow from ẋ(0⁺) and f(0⁺)
        nd = I[I_ND]
        o = I[O_KD]
        xd0 = I[S_XD]  # ẋ_0 (delayed columns), slot 0
        _mv(F, o, nd, nd, S, xd0, S, I[S_DXX], 1.0)
        _mv(F, o + nd * nd, nd, nc, S, rhs, S, I[S_DXX], -1.0)
        _mv(F, o + nd * nd + nd * nc, nc, nd, S, xd0, S, I[S_DFF], 1.0)
        _mv(F, o + nd * nd + 2 * nd * nc, nc, nc, S, rhs, S, I[S_DFF], -1.0)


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
    nd = I[I_ND]
    m = nstep + 1
    q = _ph(I, nstep)  # phase of the step
    r = I[S_R]
    ck = I[S_CK]
    rhs = I[S_RHS]
    tmp = I[S_TMP]
    dx = I[S_DX]
    cd = I[S_CD]
    sn = _slot(nstep, R)
    # ---- delayed states at both ends of the step (x_d(t_n) was kept from the last step) -------
    for i in range(2 * nd):
        S[dx + i] = S[dx + 2 * nd + i]
    if nstep == 0 or I[I_FRAC] == 0:
        _x_delayed(F, I, S, nstep, dx, dx + nd)
    _x_delayed(F, I, S, m, dx + 2 * nd, dx + 3 * nd)
    if I[I_FRAC] == 0 and m - N == 0:  # left limit at t_m − d̄ = 0: ẋ(0⁻) = 0
        _zero(S, dx + 3 * nd, nd)
    special = I[I_FRAC] == 1 and nstep == N  # the step that contains d̄ (φ > 0)
    # ---- the state step: x_m = Φ x_n + holds of x_d, c, u, E_T δ_T -------------------------------
    # one product of M = [Φ | ∫ΦA_dH_0..3 | ∫ΦEH_0..3] with [x_n | x_d data | c_n | ċ_n | c_m | ċ_m],
    # taken once the window has given c_m (below)
    op = I[S_OP1]
    xn = I[S_X] + sn * n
    for i in range(n):
        S[op + i] = S[xn + i]
    for i in range(nc):
        S[op + n + 4 * nd + i] = S[I[S_C] + i]
    ring = I[S_KAP] if I[I_KAPPA] == 1 else I[S_F]
    _f_delayed(F, I, S, nstep, False, tmp, ring)
    _cdot(F, I, S, I[S_C], ring + sn * nc, tmp, cd)  # ċ_n, in place after c_n
    for i in range(n):
        S[r + i] = F[I[O_JT] + q * I[T_JT] + i]
    L1 = n + 4 * nd + 4 * nc
    m1 = I[O_PHIA] + q * I[T_PHIA]
    if special:  # x_d = 0 before d̄, the shifted Hermite piece of [0, h] after (exact)
        for i in range(4):  # take the ordinary hold of x_d back out
            _mv_cols(F, m1, n, L1, n + i * nd, nd, S, dx + i * nd, S, r, -1.0)
        h = F[I[O_STEP]]
        x1 = I[S_X] + _slot(1, R) * n
        d0 = I[S_XD] + _slot(0, R) * nd
        d1 = I[S_XD] + _slot(1, R) * nd
        spx = I[O_SPX]
        tm = I[S_TMP2]
        for i in range(nd):  # data h ẋ_0, x_1, h ẋ_1 (delayed columns)
            S[tm + i] = h * S[d0 + i]
        _mv(F, spx, n, nd, S, tm, S, r, 1.0)
        for i in range(nd):
            S[tm + i] = S[x1 + I[I[I_DCOL] + i]]
        _mv(F, spx + n * nd, n, nd, S, tm, S, r, 1.0)
        for i in range(nd):
            S[tm + i] = h * S[d1 + i]
        _mv(F, spx + 2 * n * nd, n, nd, S, tm, S, r, 1.0)
    if nstep == I[I_N2]:  # x_d's ẍ jumps at 2d̄ inside this step: hold x_d − ½Δẍ(τ−2d̄)₊², add it exactly
        L2 = F[I[O_CXD] + 2]
        tm = I[S_TMP2]
        _mv(F, I[O_SPX2], n, nd, S, I[S_DXX], S, r, 1.0)
        for i in range(nd):
            S[tm + i] = 0.5 * L2 * L2 * S[I[S_DXX] + i]
        _mv_cols(F, m1, n, L1, n + 2 * nd, nd, S, tm, S, r, -1.0)
        for i in range(nd):
            S[tm + i] = L2 * S[I[S_DXX] + i]
        _mv_cols(F, m1, n, L1, n + 3 * nd, nd, S, tm, S, r, -1.0)
    # input hold: the Lagrange polynomial through up to four samples around [t_n, t_m]
    deg = u_hi if u_hi < 3 else 3
    us = nstep - 1
    if us > u_hi - deg:
        us = u_hi - deg
    if us < 0:
        us = 0
    t = stencil_type(us - nstep, deg)
    uop = I[S_UOP]
    for k in range(4):  # the stencil's samples side by side: one product for the whole hold
        if k <= deg:
            row = _urow(us + k, umod)
            for j in range(p):
                S[uop + k * p + j] = U[row, j]
        else:
            for j in range(p):
                S[uop + k * p + j] = 0.0
    _mv(F, I[O_QU] + q * I[T_QU] + t * n * 4 * p, n, 4 * p, S, uop, S, r, 1.0)
    # ---- co-state window at t_m from the stored loads (newest node zeroed) ---------------------
    sm = _slot(m, R)
    fa = I[S_F] + sm * nc
    fb = I[S_F] + (sm + R) * nc
    for i in range(nc):
        S[fa + i] = 0.0
        S[fb + i] = 0.0
    _window_known(F, I, S, m, ck)
    if m == 1 or (I[I_SPLIT] == 1 and m == N + 1):
        _segment_start(F, I, S, U, umod, u_hi, m - 1, ck)
    # ċ_m without the newest load: −K f(t_m − d̄) + Λ (ck − Φ_d δ_T), after ck
    _f_delayed(F, I, S, m, True, tmp, ring)
    _cdot(F, I, S, ck, -1, tmp, ck + nc)
    _mv(F, m1, n, L1, S, op, S, r, 1.0)
    if special:  # the kink of c at d̄: c = ĉ + κ, κ = [Δ₁(τ−d̄) + Δ₂(τ−d̄)²/2]₊ (exact moments)
        _kink(F, I, S, m1, r)
        _zero(S, dx, 2 * nd)  # x_d(t_N) = ẋ_d(t_N) = 0
    # ---- implicit coupling through the newest load f_m, solved exactly ---------------------------
    # q = r;  f_m = (I − G Z_v)⁻¹ (G q + H u_m);  x_m = q + Z_v f_m;  c_m = ck + W_v f_m
    v = _variant(I, m)
    if v == 0:
        zo = I[O_ZV] + q * I[T_ZV]
        mo = I[O_MINV] + q * I[T_MINV]
    else:
        zo = I[O_ZV] + I[I_PH] * I[T_ZV] + (v - 1) * n * nc
        mo = I[O_MINV] + I[I_PH] * I[T_MINV] + (v - 1) * nc * (n + p)
    _zero(S, rhs, nc)
    _mv(F, mo, nc, n, S, r, S, rhs, 1.0)  # f_m = (I − G Z)⁻¹ (G q + H u_m), in two products
    for i in range(nc):
        acc = 0.0
        base = mo + nc * n + i * p
        for k in range(p):
            acc += F[base + k] * U[_urow(m, umod), k]
        S[rhs + i] += acc
    xo = I[S_X] + sm * n
    for i in range(n):
        S[xo + i] = S[r + i]
    _mv(F, zo, n, nc, S, rhs, S, xo, 1.0)
    _write_f(F, I, S, m, rhs)
    c = I[S_C]
    for i in range(nc):
        S[c + i] = S[ck + i]
    if v == 0 and I[I_KAPPA] == 1:  # W_new = diag(w_{N+e}) K
        w = I[O_DW] + (N + I[I_E]) * nc
        ko = I[S_KAP] + sm * nc
        for i in range(nc):
            S[c + i] += F[w + i] * S[ko + i]
    else:
        _mv(F, I[O_WNEW] + v * nc * nc, nc, nc, S, rhs, S, c, 1.0)
    _xdot(F, I, S, m, U, _urow(m, umod))
    acc = 0.0  # a NaN or an overflow anywhere makes the sum non-finite
    for i in range(n):
        acc += 0.0 * S[xo + i]
    for i in range(nc):
        acc += 0.0 * S[c + i]
    return OK if np.isfinite(acc) else NONFINITE


@njit(cache=True)
def _kink(F, I, S, m1, r):
    """Correct the co-state hold of the step that contains d̄ for the kink of c there.

    ``ċ`` jumps at d̄ by Δ₁ = −K f₀ and ``c̈`` by Δ₂ = −K f'(0⁺) + Λ Δ₁ (the window's far end
    crosses the load's jump at t = 0).  The hold interpolates ĉ = c − κ, κ = [Δ₁(τ−d̄) +
    Δ₂(τ−d̄)²/2]₊, and κ is integrated exactly: ``r += Jκ₁Δ₁ + Jκ₂Δ₂ − JE₂ κ(t_m) − JE₃ κ'(t_m)``.
    """
    n = I[I_NX]
    nc = I[I_NC]
    R = I[I_R]
    h = F[I[O_STEP]]
    phi = F[I[O_STEP] + 1]
    L = (1.0 - phi) * h  # t_m − d̄
    d1 = I[S_TMP]
    d2 = I[S_RHS]
    _zero(S, d1, nc)
    _mv(F, I[O_KF], nc, nc, S, I[S_F] + _slot(0, R) * nc, S, d1, -1.0)  # Δ₁ = −K f₀
    _zero(S, d2, nc)
    _mv(F, I[O_KF], nc, nc, S, I[S_FP0], S, d2, -1.0)
    _mv(F, I[O_LAM], nc, nc, S, d1, S, d2, 1.0)  # Δ₂ = −K f'(0⁺) + Λ Δ₁
    spk = I[O_SPK]
    _mv(F, spk, n, nc, S, d1, S, r, 1.0)
    _mv(F, spk + n * nc, n, nc, S, d2, S, r, 1.0)
    tm = I[S_TMP2]
    for i in range(nc):  # κ(t_m)
        S[tm + i] = S[d1 + i] * L + 0.5 * S[d2 + i] * L * L
    L1 = n + 4 * I[I_ND] + 4 * nc
    _mv_cols(F, m1, n, L1, L1 - 2 * nc, nc, S, tm, S, r, -1.0)
    for i in range(nc):  # κ'(t_m)
        S[tm + i] = S[d1 + i] + S[d2 + i] * L
    _mv_cols(F, m1, n, L1, L1 - nc, nc, S, tm, S, r, -1.0)


@njit(cache=True)
def solve_loop(F, I, S, U, k0, k1, X, XDL, C):
    """Whole-trajectory loop over nodes ``k0..k1−1``: fills ``X`` (x), ``XDL`` (x(t − d̄), delayed
    columns) and ``C`` (c).  ``k0 = 0`` starts from rest; later calls continue (chunked runs).

    Returns 0 on success, else the node at which a non-finite value appeared.
    """
    F = _unowned(F)
    I = _unowned(I)
    S = _unowned(S)
    U = _unowned(U)
    X = _unowned(X)
    XDL = _unowned(XDL)
    C = _unowned(C)
    n = I[I_NX]
    nc = I[I_NC]
    nd = I[I_ND]
    R = I[I_R]
    n_steps = U.shape[0] - 1
    for k in range(k0, k1):
        if k == 0:
            start(F, I, S, U, 0)
        elif advance(F, I, S, k - 1, U, 0, n_steps) != OK:
            return k
        s = _slot(k, R)
        for i in range(n):
            X[k, i] = S[I[S_X] + s * n + i]
        for i in range(nd):
            XDL[k, i] = S[I[S_DX] + 2 * nd + i]
        for i in range(nc):
            C[k, i] = S[I[S_C] + i]
    return 0


@njit(cache=True)
def outputs(F, I, S, m, U, umod, y):
    """Stepper outputs at node ``m``: ``y = C x + C_d x(t−d̄) + E c + E_T δ_T + D u`` (phase of m)."""
    n = I[I_NX]
    nc = I[I_NC]
    p = I[I_P]
    nd = I[I_ND]
    R = I[I_R]
    ny = I[I_NY]
    PO = I[I_PHO]
    q = m % PO if PO > 1 else 0
    base = q * I[T_O]
    oc = I[O_OC] + base
    ocd = oc + ny * n
    oe = ocd + ny * nd
    od = oe + ny * nc
    ot = od + ny * p
    for i in range(ny):
        y[i] = F[ot + i]
    _mv(F, oc, ny, n, S, I[S_X] + _slot(m, R) * n, y, 0, 1.0)
    _mv(F, ocd, ny, nd, S, I[S_DX] + 2 * nd, y, 0, 1.0)
    _mv(F, oe, ny, nc, S, I[S_C], y, 0, 1.0)
    _mv_u(F, od, ny, p, U, _urow(m, umod), y, 0)


@njit(cache=True)
def stepper_start(F, I, S, U, u0):
    """Start the stepper from rest with ``u(0⁺) = u0`` (input ring of 4 rows)."""
    F = _unowned(F)
    I = _unowned(I)
    S = _unowned(S)
    U = _unowned(U)
    for k in range(u0.shape[0]):
        U[0, k] = u0[k]
    start(F, I, S, U, 4)


@njit(cache=True)
def stepper_step(F, I, S, U, nstep, u, y):
    """One real-time step from node ``nstep`` with the input sample ``u`` at the new node."""
    F = _unowned(F)
    I = _unowned(I)
    S = _unowned(S)
    U = _unowned(U)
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
    F = _unowned(F)
    I = _unowned(I)
    S = _unowned(S)
    U = _unowned(U)
    for k in range(useq.shape[0]):
        m = nstep + k + 1
        row = m % 4
        for q in range(useq.shape[1]):
            U[row, q] = useq[k, q]
        if advance(F, I, S, nstep + k, U, 4, m) != OK:
            return k
        outputs(F, I, S, m, U, 4, Y[k])
    return useq.shape[0]
