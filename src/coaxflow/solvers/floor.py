"""The arithmetic floor of one ``fast`` step: its multiply-adds, and a loop that does only them.

A step of the compiled kernel (:mod:`coaxflow.solvers.fast`, the real-time
:class:`~coaxflow.stepper.Stepper`) is a fixed set of dense products whose sizes the plan fixes:
the fused state and co-state hold, the input hold, the implicit coupling of the newest load,
``κ = K f``, the ẋ history rows, ċ, the co-state window and, in the stepper, the output map
(docs/performance.md, "Cost model").  :func:`step_cost` counts them from a plan, product by
product, with the number of azimuth phases each one cycles through (a periodic system stores
``P`` copies of every per-phase matrix, so its step streams a different matrix every step).

:class:`Floor` lays out matrices of exactly those sizes and phase counts, contiguous, and runs
them as plain vectorised matrix–vector and element-wise loops with none of the kernel's
bookkeeping (ring indices, stencils, transient checks): what is left of a step when nothing but
its multiply-adds and its memory traffic is paid.  ``coaxflow bench`` times it in the same
process as the stepper and reports the ratio step / floor, which on a shared machine is stable
where absolute times drift by 2× (docs/performance.md, "The step against its arithmetic floor").

Counted as one multiply-add: every multiplication of the steady step (after the transient,
outside the steps that hold a breakpoint); copies and plain additions count nothing.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from coaxflow.solvers import _fast_layout as layout

__all__ = ["Product", "StepCost", "step_cost", "Floor", "MATVEC", "ELEMENTWISE"]

#: Kinds of :class:`Product`: a matrix–vector product, and element-wise products of two vectors.
MATVEC = 0
ELEMENTWISE = 1

# the floor's values stay of order one: each step feeds its results back into its operands
_FEED = 1e-3


@dataclass(frozen=True)
class Product:
    """One product of a step: ``rows × cols`` multiply-adds (``kind`` :data:`MATVEC`) or ``cols``
    element-wise products (:data:`ELEMENTWISE`, ``rows = 1``), its data cycling through ``phases``
    stored copies (one per azimuth phase of a periodic system, else 1)."""

    name: str
    kind: int
    rows: int
    cols: int
    phases: int = 1
    stepper_only: bool = False  # the stepper's output map (not in a whole-trajectory solve)

    @property
    def macs(self) -> int:
        return self.rows * self.cols


@dataclass(frozen=True)
class StepCost:
    """The multiply-adds of one steady step of a plan (:func:`step_cost`), product by product."""

    products: tuple[Product, ...]
    n: int
    nc: int
    nd: int
    p: int
    ny: int

    def macs(self, *, outputs: bool = True) -> int:
        """Multiply-adds per step; ``outputs=False`` leaves out the stepper's output map (the
        cost model's table counts the solver's step)."""
        return sum(q.macs for q in self.products if outputs or not q.stepper_only)

    def streamed(self, *, outputs: bool = True) -> int:
        """Bytes of matrix data one step reads (float64): every product reads its matrix once."""
        return 8 * self.macs(outputs=outputs)

    def resident(self, *, outputs: bool = True) -> int:
        """Bytes of matrix data the step cycles through (all phases of every product)."""
        return 8 * sum(q.macs * q.phases for q in self.products if outputs or not q.stepper_only)

    def table(self) -> list[tuple[str, int, int]]:
        """``(name, multiply-adds per step, phases)`` of every product."""
        return [(q.name, q.macs, q.phases) for q in self.products]


def _h(plan, slot: str) -> int:
    return int(plan.I[getattr(layout, slot)])


def _sliding_ops(N: int, e: int, klo: int, khi: int, bk: int) -> float:
    """Average number of length-``n_c`` propagator products (``e^{−Λah}`` times a vector, or the
    interior pattern ``X`` on the newest node) per steady step of the sliding block sums, read off
    the kernel's ``_sliding`` over one block cycle."""
    total = 0
    m0 = 8 * (N + e + bk)  # far past the transient
    for m in range(m0, m0 + bk):
        a, b = m - N - e + klo, m - N - e + khi
        sb = (b // bk) * bk
        ops = 2  # g_b, the newest block's prefix
        if b - sb > 0:
            ops += 1  # one backward Horner step of a suffix
        if sb > a:
            ops += 1  # the newest prefix, propagated to a
            ops += max(0, b // bk - (a // bk + 1))  # the aggregates of the full blocks between
        total += ops
    return total / bk


def step_cost(plan) -> StepCost:
    """The multiply-adds of one steady step of ``plan`` (a :class:`~coaxflow.solvers.fast.FastPlan`).

    Sizes: ``n`` states, ``n_c`` co-states, ``n_d`` delayed columns, ``p`` inputs, ``w`` the ẋ
    rows' columns up to the last nonzero one, ``ny`` stepper outputs; ``P`` phases of the step's
    matrices (``P_o`` of the outputs).  The window: ``sliding`` (``k_lo`` and ``n_hi`` end nodes
    directly, the interior by block sums) or ``direct`` (all ``N + e`` known nodes); modal
    co-states with the κ ring make its weights element-wise.
    """
    n, p, nc, nd, ny = plan.n, plan.p, plan.nc, plan.nd, plan.ny
    P, PO = _h(plan, "I_PH"), _h(plan, "I_PHO")
    N, e = _h(plan, "I_N"), _h(plan, "I_E")
    kappa, diag, frac = _h(plan, "I_KAPPA") == 1, _h(plan, "I_DIAG") == 1, _h(plan, "I_FRAC") == 1
    sliding = _h(plan, "I_WMODE") == 1
    klo, khi, bk, w = _h(plan, "I_KLO"), _h(plan, "I_KHI"), _h(plan, "I_BK"), _h(plan, "I_ASW")
    mv, ew = MATVEC, ELEMENTWISE
    prods = [
        Product("state and co-state holds", mv, n, n + 4 * nd + 4 * nc, P),
        Product("input hold", mv, n, 4 * p, P),
        Product("newest load (I − GZ)⁻¹[G | H]", mv, nc, n + p, P),
        Product("x_m = q + Z f_m", mv, n, nc, P),
        Product("ẋ history rows [A | A_d | E]", mv, nd, w, P),
        Product("ẋ history rows B", mv, nd, p, P),
    ]
    if frac:  # Hermite values and slopes of x(t − d̄), Lagrange f(t − d̄) at both ends of the step
        prods.append(Product("delayed values at σ = 1 − φ", ew, 1, 10 * nd + 8 * nc))
    if kappa:
        prods.append(Product("κ = K f of the newest load", mv, nc, nc))
        prods.append(Product("newest load's weight w ⊙ κ", ew, 1, nc))
        prods.append(Product("ċ twice", ew, 1, 3 * nc))
    else:
        prods.append(Product("newest load's weight", mv, nc, nc))
        prods.append(Product("ċ twice (K, Φ_d K)", mv, nc, 3 * nc))
        prods.append(Product("ċ twice (Λ)", ew, 1, 2 * nc) if diag else Product("ċ twice (Λ)", mv, nc, 2 * nc))
    ends = (klo + (N + e - 1 - khi)) if sliding else (N + e)
    if kappa:
        ops = _sliding_ops(N, e, klo, khi, bk) if sliding else 0.0
        prods.append(Product("window", ew, 1, ends * nc + round(ops * nc)))
    else:
        prods.append(Product("window end nodes" if sliding else "window", mv, nc, ends * nc))
        if sliding:
            ops = _sliding_ops(N, e, klo, khi, bk)
            prods.append(Product("window X f_b", mv, nc, nc))
            if diag:
                prods.append(Product("window block sums", ew, 1, round((ops - 1) * nc)))
            else:
                prods.append(Product("window block sums", mv, nc, round((ops - 1) * nc)))
    prods.append(Product("finiteness check", ew, 1, n + nc))
    prods.append(Product("stepper outputs", mv, ny, n + nd + nc + p, PO, stepper_only=True))
    return StepCost(tuple(q for q in prods if q.macs > 0), n, nc, nd, p, ny)


# ---- the floor loop --------------------------------------------------------------------------------
_FM = {"reassoc", "contract"}


def _loop_source(spec: list[tuple[int, ...]]) -> str:
    """Source of the floor loop for ``spec`` (rows: kind, rows, cols, phases, offset in ``D``,
    operand offset in ``X``, result offset in ``Y``), every size and offset a literal, as the
    specialised kernel's are: the compiler unrolls and vectorises each product for its sizes."""
    body = []
    for kind, rows, cols, ph, d0, xo, yo in spec:
        size = rows * cols
        base = f"{d0} + (s % {ph}) * {size}" if ph > 1 else f"{d0}"
        body.append(f"        b = np.uint64({base})")
        if kind == MATVEC:  # four rows at a time share each operand load, then the rest one by one
            if rows >= 4:
                body += [f"        for i in range(0, {rows - 3}, 4):",
                         f"            r = b + np.uint64(i * {cols})",
                         "            a0 = a1 = a2 = a3 = 0.0",
                         f"            for k in range(np.uint64({cols})):",
                         f"                xk = X[np.uint64({xo}) + k]",
                         "                a0 += D[r + k] * xk",
                         f"                a1 += D[r + np.uint64({cols}) + k] * xk",
                         f"                a2 += D[r + np.uint64({2 * cols}) + k] * xk",
                         f"                a3 += D[r + np.uint64({3 * cols}) + k] * xk",
                         f"            Y[{yo} + i] = a0",
                         f"            Y[{yo} + i + 1] = a1",
                         f"            Y[{yo} + i + 2] = a2",
                         f"            Y[{yo} + i + 3] = a3"]  # fmt: skip
            for i in range(rows - rows % 4, rows):
                body += [f"        r = b + np.uint64({i * cols})",
                         "        acc = 0.0",
                         f"        for k in range(np.uint64({cols})):",
                         f"            acc += D[r + k] * X[np.uint64({xo}) + k]",
                         f"        Y[{yo + i}] = acc"]  # fmt: skip
        else:
            body += [f"        for k in range(np.uint64({cols})):",
                     f"            Y[np.uint64({yo}) + k] = D[b + k] * X[np.uint64({xo}) + k]"]  # fmt: skip
    for kind, rows, cols, ph, d0, xo, yo in spec:  # the next step's operands depend on this step's results
        m = min(rows if kind == MATVEC else cols, cols)
        body += [f"        for i in range({m}):", f"            X[{xo} + i] = 1.0 + {_FEED!r} * Y[{yo} + i]"]
    return "def floor_loop(D, X, Y, steps, start):\n    for s in range(start, start + steps):\n" + "\n".join(body or ["        pass"]) + "\n"


def _compile(spec: list[tuple[int, ...]]):
    namespace: dict = {"np": np}
    exec(compile(_loop_source(spec), "<coaxflow floor loop>", "exec"), namespace)  # generated from sizes only
    return njit(fastmath=_FM)(namespace["floor_loop"])


class Floor:
    """Matrices of a :class:`StepCost`'s sizes and phase counts and the loop that multiplies them.

    ``Floor(cost, outputs=True)``: random matrices (entries in [−1, 1] / cols, fixed seed) for
    every product (``outputs=False`` leaves out the stepper's output map), in one contiguous
    array, each product's phases side by side; operands in one vector ``X``, results in ``Y``.
    A floor step multiplies every product's matrix of the step's phase with its operand and
    feeds each result back into its operand (so no step can be skipped or hoisted), and nothing
    else.  The loop is compiled for these sizes (a second or two, once per :class:`Floor`).
    :meth:`run` does ``steps`` floor steps and returns ``(X, Y)``; :meth:`seconds_per_step`
    times it (CPU time, best of ``repeat``); :meth:`reference` is the same in numpy (tests).
    """

    def __init__(self, cost: StepCost, *, outputs: bool = True, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.products = tuple(q for q in cost.products if outputs or not q.stepper_only)
        spec, blocks, d_off, x_off, y_off = [], [], 0, 0, 0
        for q in self.products:
            size = q.rows * q.cols
            blocks.append(rng.uniform(-1.0, 1.0, q.phases * size) / q.cols)
            spec.append((q.kind, q.rows, q.cols, q.phases, d_off, x_off, y_off))
            d_off += q.phases * size
            x_off += q.cols
            y_off += q.rows if q.kind == MATVEC else q.cols
        self.D = np.concatenate(blocks) if blocks else np.zeros(0)
        self.spec = tuple(spec)
        self.X0, self.Y0 = np.ones(x_off), np.zeros(y_off)
        self.macs = sum(q.macs for q in self.products)
        self._loop = None

    def _compiled(self):
        if self._loop is None:
            self._loop = _compile(list(self.spec))
        return self._loop

    def run(self, steps: int, start: int = 0, X: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``steps`` floor steps from the operands ``X`` (default: all ones) at step number
        ``start``; the new operands and the last results ``(X, Y)``."""
        X = self.X0.copy() if X is None else np.array(X, dtype=float)
        Y = self.Y0.copy()
        self._compiled()(self.D, X, Y, int(steps), int(start))
        return X, Y

    def reference(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`run` from the start, evaluated product by product with numpy."""
        X, Y = self.X0.copy(), self.Y0.copy()
        for s in range(steps):
            for kind, rows, cols, ph, d0, xo, yo in self.spec:
                base = d0 + (s % ph) * rows * cols
                x = X[xo : xo + cols]
                if kind == MATVEC:
                    Y[yo : yo + rows] = self.D[base : base + rows * cols].reshape(rows, cols) @ x
                else:
                    Y[yo : yo + cols] = self.D[base : base + cols] * x
            for kind, rows, cols, ph, d0, xo, yo in self.spec:
                m = min(rows if kind == MATVEC else cols, cols)
                X[xo : xo + m] = 1.0 + _FEED * Y[yo : yo + m]
        return X, Y

    def seconds_per_step(self, steps: int, repeat: int = 3) -> float:
        """CPU seconds per floor step: the best of ``repeat`` runs of ``steps`` (compiled first)."""
        loop = self._compiled()
        X, Y = self.run(min(steps, 8))
        best = math.inf
        for _ in range(max(1, repeat)):
            c0 = time.process_time()
            loop(self.D, X, Y, int(steps), 0)
            best = min(best, time.process_time() - c0)
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y))):  # pragma: no cover - the feedback keeps them of order one
            raise FloatingPointError("floor loop: non-finite values")
        return best / steps
