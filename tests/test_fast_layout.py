"""The ``fast`` kernel's memory layout (:mod:`coaxflow.solvers._fast_layout`): every slot is
written by the plan and read by the kernel, and no two slots share a header entry.

"Written" is enforced by :func:`~coaxflow.solvers._fast_layout.pack`, which refuses a missing or
unknown slot; "read" is checked twice: in the kernel's source, and by running the kernel with one
block of ``F`` at a time poisoned with NaN — a block the kernel reads makes the run non-finite.
"""

import re
from pathlib import Path

import numpy as np
import pytest

from coaxflow.models.poc import Flapping, PocCoaxialRotor
from coaxflow.solvers import _fast_kernel as K
from coaxflow.solvers import _fast_layout as L
from coaxflow.solvers.fast import build_plan
from coaxflow.stepper import default_outputs

FLAP = Flapping(lock_number=5.0, p_squared=1.08)
KINDS = ("I", "O", "T", "S")


def _kernel_body() -> str:
    text = Path(K.__file__).read_text(encoding="utf-8")
    return text.partition("\n@intrinsic")[2]  # after the imports: the compiled functions


def test_slots_are_distinct_and_fill_the_header():
    values = sorted(v for kind in KINDS for v in L.slots(kind).values())
    assert values == list(range(L.I_VBASE))


def test_every_slot_is_read_in_the_kernel_source():
    body = _kernel_body()
    unread = [name for kind in KINDS for name in L.slots(kind) if not re.search(rf"\b{name}\b", body)]
    assert unread == []


def _pieces():
    header = {k: 1 for k in L.slots("I") if k not in ("I_NV", "I_VMAX", "I_DCOL")}
    blocks = {k: np.ones(2) for k in L.slots("O")}
    strides = dict.fromkeys(L.slots("T"), 2)
    state = [(k, 3) for k in L.slots("S")]
    return header, blocks, strides, state


def test_pack_refuses_a_missing_or_unknown_slot_by_name():
    header, blocks, strides, state = _pieces()
    F, I, n_state, where = L.pack(header, blocks, strides, state, [7, 9], np.array([0, 4]))
    assert F.size == 2 * len(blocks) and n_state == 3 * len(state)
    assert [where[k] for k in blocks] == [slice(2 * i, 2 * i + 2) for i in range(len(blocks))]
    assert (I[L.I_NV], I[L.I_VMAX]) == (3, 9) and list(I[L.I_VBASE :]) == [-1, 7, 9, 0, 4]
    assert I[L.I_DCOL] == L.I_VBASE + 3 and not F.flags.writeable and not I.flags.writeable
    del blocks["O_SPX2"]
    with pytest.raises(ValueError, match=r"^fast layout: F slots missing \['O_SPX2'\], unknown \[\]$"):
        L.pack(header, blocks, strides, state, [], np.zeros(0, dtype=int))
    blocks["O_G"] = np.ones(1)
    with pytest.raises(ValueError, match=r"unknown \['O_G'\]"):
        L.pack(header, blocks, strides, state, [], np.zeros(0, dtype=int))
    header, blocks, strides, state = _pieces()
    with pytest.raises(ValueError, match=r"state slots missing \['S_UOP'\]"):
        L.pack(header, blocks, strides, state[:-1], [], np.zeros(0, dtype=int))
    del header["I_ASW"]
    with pytest.raises(ValueError, match=r"header slots missing \['I_ASW'\]"):
        L.pack(header, blocks, strides, state, [], np.zeros(0, dtype=int))


def _plans():
    """Plans that between them take every branch of the kernel: whole and fractional delays,
    modal (κ) and original co-state coordinates, direct and sliding windows."""
    s = PocCoaxialRotor(k=1.0, h=2.0, spacing=1.0, flapping=FLAP).system()
    dT = np.array([0.2])
    names = default_outputs(s)
    return s, {
        "whole, κ, direct": build_plan(s, 0.05, dT, names, window="direct"),
        "whole, full, direct": build_plan(s, 0.05, dT, names, window="direct", modal=False),
        "fractional, κ, sliding": build_plan(s, 0.0123, dT, names, window="sliding"),
        "fractional, full, sliding": build_plan(s, 0.0123, dT, names, window="sliding", modal=False),
    }


def _finite_run(plan, F, u) -> bool:
    """Whether the whole-trajectory loop and the stepper's loop (with its outputs) stay finite."""
    n = u.shape[0] - 1
    X, XDL, C = np.empty((n + 1, plan.n)), np.empty((n + 1, plan.nd)), np.empty((n + 1, plan.nc))
    if K.solve_loop(F, plan.I, plan.new_state(), u, 0, n + 1, X, XDL, C) != 0:
        return False
    S, U, Y = plan.new_state(), np.zeros((4, plan.p)), np.empty((n, plan.ny))
    K.stepper_start(F, plan.I, S, U, u[0])
    done = K.stepper_run(F, plan.I, S, U, 0, np.ascontiguousarray(u[1:]), Y)
    return done == n and bool(np.all(np.isfinite(Y)) and np.all(np.isfinite(X)) and np.all(np.isfinite(C)))


def test_every_block_of_F_is_written_by_the_plan_and_read_by_the_kernel():
    s, plans = _plans()
    written, read = set(), set()
    for plan in plans.values():
        n = 2 * plan.N + 40  # past the transients at 0, d̄ and 2d̄
        t = plan.dt * np.arange(n + 1)
        u = np.column_stack([0.3 + 0.1 * np.sin(1.3 * t), 0.4 + 0.05 * np.cos(0.7 * t)])
        assert _finite_run(plan, np.array(plan.F), u)
        for name, where in plan.blocks.items():
            if where.stop == where.start:
                continue  # this plan does not need the block
            written.add(name)
            F = np.array(plan.F)
            F[where] = np.nan
            if not _finite_run(plan, F, u):
                read.add(name)
    names = set(L.slots("O"))
    assert set(plans["whole, κ, direct"].blocks) == names
    assert sorted(names - written) == []  # a slot no plan fills
    assert sorted(written - read) == []  # a block packed but never read
