"""Trim: pitch angles from load targets, steady states and steady terminal conditions (App. D).

The generic solver works on any :class:`~coaxflow.system.DelaySystem`: the steady outputs are
linear in the constant inputs, so the pitch that meets one load target per input solves a small
linear system (App. D's derivation, done numerically).  The dissertation's closed forms are kept
beside it as independent checks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coaxflow.system import DelaySystem, SteadyState, steady_state

__all__ = ["Trim", "pitch_for_loads", "poc_load_sharing_pitch"]


@dataclass(frozen=True)
class Trim:
    """A trimmed operating point: pitch inputs (rad, or the model's scaled units) and steady state."""

    pitch: np.ndarray
    steady: SteadyState


def pitch_for_loads(
    system: DelaySystem, targets: dict[str, tuple[int, float]], *, terminal: str = "steady"
) -> Trim:
    """Constant inputs ``u`` whose steady state meets ``targets`` (D.13-D.17, D.34-D.39).

    ``targets`` maps an output name to ``(row, value)``; there must be one target per input.
    ``terminal`` selects the co-state terminal condition used in the steady solution.
    """
    p = system.n_inputs
    if len(targets) != p:
        raise ValueError(f"need {p} load targets for {p} inputs, got {len(targets)}")
    G = np.empty((p, p))
    for j in range(p):
        ss = steady_state(system, np.eye(p)[j], terminal=terminal)
        for i, (name, (row, _)) in enumerate(targets.items()):
            G[i, j] = ss.output(system, name)[row]
    cond = np.linalg.cond(G)
    if not np.isfinite(cond) or cond > 1e10:
        raise np.linalg.LinAlgError(f"load-sharing trim is singular (cond = {cond:.3g})")
    goal = np.array([v for (_, v) in targets.values()], dtype=float)
    pitch = np.linalg.solve(G, goal)
    return Trim(pitch=pitch, steady=steady_state(system, pitch, terminal=terminal))


def poc_load_sharing_pitch(*, k: float, h: float, q: float, total: float = 1.0) -> tuple[float, float]:
    """Proof-of-concept load sharing in closed form, eqs. D.16-D.17 as corrected.

    With ``F_U = F_L = α_U = α_L = δ_U = F/2`` (D.15), eq. 3.19 gives ``θ_U = ½F(1 + k + q)`` and
    eq. 3.26 gives ``θ_L = ½F(1 + k + 2h − q)``; for ``h = k`` this is ``½F(1 + 3k − q)`` — the
    printed D.17 has ``+q``, a sign error (docs/errata.md; Table 3-1 confirms ``−q``).
    """
    half = 0.5 * total
    return half * (1.0 + k + q), half * (1.0 + k + 2.0 * h - q)
