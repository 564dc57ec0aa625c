"""The memory layout of the ``fast`` kernel's work arrays, and the one function that packs them.

The compiled kernel (:mod:`coaxflow.solvers._fast_kernel`) takes everything a step needs in
three flat arrays, so that a compiled call has a handful of arguments:

* ``F`` (float64): every precomputed matrix, row-major, at the offsets ``I[O_*]``; a matrix that
  depends on the azimuth phase is stored once per phase, ``I[T_*]`` apart;
* ``I`` (int64): the header — sizes and flags ``I[I_*]``, the offsets ``I[O_*]`` into ``F`` and
  ``I[S_*]`` into ``S``, the strides ``I[T_*]`` — then, from :data:`I_VBASE`, the nodes of the
  transient coupling variants and the delayed-state columns;
* ``S`` (float64): the mutable state: ring buffers of ``x``, ``ẋ`` (delayed columns), the load
  ``f`` and the window's sliding sums, the current co-state ``c`` and scratch vectors.

A slot is the header entry that names where one of these pieces lives.  The plan
(:mod:`coaxflow.solvers._fast_plan`) hands :func:`pack` a value for every slot and :func:`pack`
refuses a missing or unknown one; the kernel reads every slot (``tests/test_fast_layout.py``).
The constants are compiled into the kernel as literals: numba's on-disk cache of the kernel knows
only the kernel's own file, so the kernel records :func:`digest` of this table and refuses to
import with another one (change its ``LAYOUT_DIGEST`` with this file).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["pack", "digest", "slots", "OK", "NONFINITE", "BAD_INPUT"]

# ---- header of I: sizes and flags ----------------------------------------------------------------
I_N = 0  # whole steps per delay, d̄ = (N + φ) h
I_NX = 1  # states n
I_P = 2  # inputs p
I_NC = 3  # co-states nc
I_ND = 4  # delayed-state columns n_d
I_R = 5  # ring length of x, ẋ, f
I_NV = 6  # implicit-coupling variants (variant 0 is the standard one of each phase)
I_VMAX = 7  # largest node that has a non-standard variant (−1: none)
I_NY = 8  # stepper outputs
I_PH = 9  # azimuth phases P of the step matrices (1: constant coefficients)
I_PHO = 10  # phases of the stepper's output matrices
I_FRAC = 11  # 1 if the delay has a fractional part φ > 0
I_E = 12  # nodes before t_m − N h that the standard window stencils use (0, or 2 if φ > 0)
I_SPLIT = 13  # segment boundary at d̄ for the load stencils (1 if φ = 0, i.e. d̄ is a node)
I_WMODE = 14  # 0: window as one dot product; 1: sliding block sums
I_KLO = 15  # interior window indices k_lo..k_hi (node m − N − e + k) of the sliding sum
I_KHI = 16
I_BK = 17  # block length of the sliding sums
I_RG = 18  # ring length of g and the suffix sums
I_DCOL = 19  # offset in I of the n_d delayed-state column indices
I_XI0 = 20  # first node m whose window carries the load's kink at d̄ (−1: none)
I_XI1 = 21  # last such node
I_N2 = 22  # the step that contains 2d̄ (−1: none)
I_DIAG = 23  # 1: modal co-states, e^{−Λah} stored as diagonals (N+1, nc)
I_KAPPA = 24  # 1: window weights W_k = diag(w_k) K (modal co-states), read against the κ = K f ring
I_ASW = 25  # columns of [A | A_d | E] (delayed rows) up to the last nonzero one
# ---- offsets into F (a per-phase block has a stride T_* below) -----------------------------------
O_PHIA = 26  # M = [Φ_p | ∫ΦA_d H_0..3 | ∫ΦE H_0..3] per phase, row-major          (n, n + 4n_d + 4nc)
O_QU = 27  # input-hold weights per stencil type, [k = 0..3 | p] columns (6, n, 4p) per phase
O_JT = 28  # ∫Φ E_T δ_T                                           (n,) per phase
O_ZV = 29  # implicit coupling Z per phase, then per variant        (n, nc)
O_MINV = 30  # (I − G Z)⁻¹ [G | H] per phase, then per variant     (nc, n + p)
O_WNEW = 31  # weight of the newest load node per variant (0: standard)  (nc, nc)
O_H = 32  # load map H                                              (nc, p) per phase
O_AS = 33  # rows dcols of [A | A_d(dcols) | E] at the node's phase (n_d, n + n_d + nc) per phase
O_BS = 34  # rows dcols of B                                        (n_d, p) per phase
O_ETS = 35  # rows dcols of E_T δ_T                                 (n_d,) per phase
O_LAM = 36  # Λ                                                     (nc, nc)
O_KF = 37  # K                                                      (nc, nc)
O_PHIDK = 38  # Φ_d K                                               (nc, nc)
O_PDT = 39  # Φ_d δ_T                                               (nc,)
O_LPDT = 40  # Λ Φ_d δ_T                                            (nc,)
O_PA = 41  # e^{−Λ a h}, a = 0..N (diagonals if I_DIAG)             (N+1, nc, nc)
O_MOMK = 42  # full-interval moments × Φ_φ K, 6 types × 4           (6, 4, nc, nc)
O_MOMP = 43  # partial far-end interval moments × K, 6 types × 4    (6, 4, nc, nc)
O_WK = 44  # standard weights of the known nodes, direct mode       (nc, (N+e)·nc)
O_WLO = 45  # sliding mode: standard weights of nodes k < k_lo       (nc, k_lo·nc)
O_WHI = 46  # sliding mode: standard weights of nodes k_hi < k < N+e (nc, ·)
O_X = 47  # sliding mode: the interior weight pattern W_k = P^{k−k_lo} X    (nc, nc)
O_START = 48  # first-interval quadratic upgrade D_1                (nc, nc)
O_STEP = 49  # the step h, the fraction φ                           (2,)
O_HERM = 50  # Hermite weights at σ = 1 − φ: values and derivatives (8,)
O_LAGF = 51  # Lagrange weights of the load at σ = 1 − φ, 6 types × 4 (24,)
O_SG0 = 52  # G(0)B(0) and G(0)(E(0)Φ_d + E_T(0))δ_T: ẋ₀ seen by the load  (nc, p), (nc,)
O_SGN = 53  # node-N derivative of the load (φ = 0): G A + Ġ, G E, G E_T δ_T, G B, Ḣ at t_N
O_SPX = 54  # special step (φ > 0): ∫_{d̄} Φ A_d H_i(·−d̄), i = 1..3    (3, n, n_d)
O_SPK = 55  # special step (φ > 0): ∫_{d̄} Φ E (τ−d̄)^k/k!, k = 1, 2     (2, n, nc)
O_OC = 56  # stepper outputs per output phase: C (ny, n), C_d (ny, n_d), E_c (ny, nc), D (ny, p), E_T,out δ_T (ny,)
O_HD0 = 57  # Ḣ(0)                                                  (nc, p)
O_DW = 58  # κ mode: diagonals w_k of the standard weights, k = 0..N+e (N+e: the newest node)  (N+e+1, nc)
O_DPHID = 59  # κ mode: diagonal of Φ_d = e^{−Λd̄}                                     (nc,)
O_KD = 60  # A_d(d̄) (dcols rows), E(d̄)K (dcols rows), G A_d(d̄), G E K at d̄: ẍ and f'' jumps at d̄
O_XI = 61  # Ξ_m, m = XI0..XI1: c_m += Ξ_m Δf''(d̄)                        (count, nc, nc)
O_CXD = 62  # x_d(t_{2N+1}) += cx Δẍ, ẋ_d += cd Δẍ; then L₂ = t_{N2+1} − 2d̄   (3,)
O_SPX2 = 63  # ∫_{2d̄} Φ A_d (τ − 2d̄)²/2 (delayed columns)                  (n, n_d)
# ---- per-phase strides in F --------------------------------------------------------------------
T_PHIA = 64
T_QU = 65
T_JT = 66
T_ZV = 67
T_MINV = 68
T_H = 69
T_AS = 70
T_BS = 71
T_ETS = 72
T_O = 73  # stride of one output phase (the five blocks of O_OC together)
# ---- offsets into S ----------------------------------------------------------------------------
# S_OP1 … S_CK lie side by side: [x_n | x_d data (S_DX) | c_n | ċ_n (S_CD) | c_m, ċ_m (S_CK)], M's operand
S_OP1 = 74  # the operand of M: x_n (n), then the rest of it
S_DX = 75  # x_d, ẋ_d at t_n and t_{n+1} (4 × n_d); x_d(t_n) also feeds the outputs
S_CD = 76  # ċ_n (nc)
S_CK = 77  # c_m, then ċ_m (2 × nc)
S_X = 78  # ring of x, R × n
S_XD = 79  # ring of ẋ (dcols, right limits), R × n_d
S_F = 80  # doubled ring of f (right limits), 2R × nc
S_C = 81  # current co-state c_n (nc)
S_R = 82  # scratch (n)
S_TMP = 83  # scratch (nc)
S_RHS = 84  # scratch (nc)
S_OP3 = 85  # [x_m | x_d(t_m) | c_m]: operand of the ẋ rows
S_G = 86  # ring of g_j = X f_j (sliding), Rg × nc
S_SUF = 87  # ring of suffix sums (sliding), Rg × nc
S_PRE = 88  # forward prefix of the newest block (nc)
S_AGG = 89  # aggregates of the last 4 blocks (4 × nc)
S_FP0 = 90  # f'(0⁺) (nc), kept for the special step at d̄
S_TMP2 = 91  # scratch (max(nc, n_d))
S_DXX = 92  # Δẍ(d̄), delayed columns (n_d)
S_DFF = 93  # Δf''(d̄) (nc)
S_KAP = 94  # κ mode: doubled ring of κ_j = K f_j, 2R × nc
S_UOP = 95  # the input samples of the step's hold, 4 × p (zero past the stencil)
# ---- after the header -------------------------------------------------------------------------
I_VBASE = 96  # variant k's node m at I[I_VBASE + k] (k = 0 is the standard variant, node −1)

# status codes returned by the kernel's entry points
OK = 0
NONFINITE = 1
BAD_INPUT = 2

#: Header entries :func:`pack` fills itself from the variant nodes and the delayed columns.
_DERIVED = ("I_NV", "I_VMAX", "I_DCOL")


def slots(kind: str) -> dict[str, int]:
    """The slots of one kind by name: ``"I"`` (sizes and flags), ``"O"`` (offsets into F),
    ``"T"`` (strides in F) or ``"S"`` (offsets into S)."""
    return {k: v for k, v in globals().items() if k.startswith(kind + "_") and k != "I_VBASE" and type(v) is int}


def digest() -> str:
    """A hash of every constant of this table (the kernel compiles them in as literals)."""
    table = sorted((k, v) for k, v in globals().items() if k.isupper() and not k.startswith("_") and type(v) is int)
    return hashlib.sha256(repr(table).encode("ascii")).hexdigest()[:16]


def _check_names(kind: str, given, expected) -> None:
    missing, unknown = sorted(set(expected) - set(given)), sorted(set(given) - set(expected))
    if missing or unknown:
        raise ValueError(f"fast layout: {kind} slots missing {missing}, unknown {unknown}")


def pack(
    header: Mapping[str, int],
    blocks: Mapping[str, np.ndarray],
    strides: Mapping[str, int],
    state: Sequence[tuple[str | None, int]],
    variant_nodes: Sequence[int],
    dcols: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, int, dict[str, slice]]:
    """Lay the plan's pieces out in the kernel's arrays; return ``(F, I, len(S), blocks)``: the
    arrays (read-only), the length of ``S`` and where each ``O_*`` block lies in ``F``.

    ``header``: the value of every ``I_*`` slot but those derived here (the variant count and
    last node, the offset of the delayed columns); ``blocks``: the array of every ``O_*`` slot,
    packed into ``F`` in the given order; ``strides``: every ``T_*``; ``state``: the regions of
    ``S`` in order as ``(slot, length)`` (slot None: a region reached from the one before);
    ``variant_nodes``: the node of each non-standard coupling variant; ``dcols``: the delayed
    columns.  A missing or unknown slot is refused by name.
    """
    _check_names("header", header, [k for k in slots("I") if k not in _DERIVED])
    _check_names("F", blocks, slots("O"))
    _check_names("stride", strides, slots("T"))
    _check_names("state", [k for k, _ in state if k is not None], slots("S"))
    nv = len(variant_nodes)
    I = np.zeros(I_VBASE + 1 + nv + len(dcols), dtype=np.int64)
    for key, val in header.items():
        I[globals()[key]] = val
    I[I_NV] = 1 + nv
    I[I_VMAX] = max(variant_nodes) if nv else -1
    I[I_VBASE] = -1
    I[I_VBASE + 1 : I_VBASE + 1 + nv] = variant_nodes
    I[I_DCOL] = I_VBASE + 1 + nv
    I[I[I_DCOL] :] = dcols
    for key, val in strides.items():
        I[globals()[key]] = val
    parts, where, off = [], {}, 0
    for key, arr in blocks.items():
        a = np.ascontiguousarray(arr, dtype=float).ravel()
        I[globals()[key]] = off
        parts.append(a)
        where[key] = slice(off, off + a.size)
        off += a.size
    F = np.concatenate(parts)
    so = 0
    for key, size in state:
        if key is not None:
            I[globals()[key]] = so
        so += size
    F.setflags(write=False)
    I.setflags(write=False)
    return F, I, so, where
