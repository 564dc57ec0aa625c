r"""Harmonic transfer function of a periodic delay system (docs/analysis.md §7.8).

A linear time-periodic system answers a pitch input ``e^{iωt}`` not at ω alone but at ω and its
sidebands ``ω + mΩ`` (Ω = 2π/T, the coefficients' fundamental; for finite blades ``T`` is the blade
period and Ω the blade-passage frequency).  With ``x = Σ_k X_k e^{i(ω+kΩ)t}`` the forced state
equation (eq. 7.1 with its input) is Hill's matrix of §7.3 (eq. 7.4) at ``s = iω``:

.. math::

    \Delta_H(i\omega)\,X = \mathcal{T}(B)\,U + \mathcal{T}(E)\,\mathrm{diag}\,W(s_k)\,
    \mathcal{T}(KH)\,U, \qquad s_k = i(\omega + k\Omega)

with ``U`` the unit input at harmonic 0 and ``W`` the co-state window transform (eq. 1.3).  The
output ``y = C x + C_d x(t−d̄) + E_c c + D u`` has the harmonics (eq. 7.9)

.. math::

    Y = \mathcal{T}(C)X + \mathcal{T}(C_d)\,\mathrm{diag}(e^{-s_k\bar d})X
      + \mathcal{T}(E_c)\,\mathrm{diag}\,W(s_k)\,[\mathcal{T}(KG)X + \mathcal{T}(KH)U] + \mathcal{T}(D)U,

and ``T_m(iω) = Y_m`` is the harmonic transfer function (Wereley's): the input
``a sin(ωt + φ)`` gives, once transients have decayed, ``Σ_m a|T_m| sin((ω + mΩ)t + φ + arg T_m)``
about the periodic operating point.  For constant coefficients ``T_0`` is eq. (1.9) and the
sidebands vanish.  The truncation ``|k| ≤ K`` grows until the reported harmonics change by less
than ``rtol`` of their largest gain (reported as ``truncation_change``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from coaxflow.analysis.base import AnalysisError, AnalysisInputError, ComplexResponse, one_thread
from coaxflow.analysis.hill import Hill, block_toeplitz, check_hill_size
from coaxflow.system import DelaySystem

__all__ = ["HarmonicResponse", "harmonic_transfer", "output_period", "has_periodic_map"]

#: Relative change of the reported harmonics between two truncations at which the series is taken as converged.
HTF_RTOL = 1e-9
#: Most harmonics ``K`` of the truncation ``|k| ≤ K`` tried before giving up.
HTF_MAX_HARMONICS = 96

_OUTPUT_PARTS = ("C", "C_delay", "E_costate", "D")


@dataclass(frozen=True)
class HarmonicResponse(ComplexResponse):
    """Harmonic transfer function ``T_m(iω)`` of a periodic system (docs/analysis.md eq. 7.9).

    ``response[k, j, i]`` is the output row ``i``'s (``coords[i]``) component at the angular
    frequency ``freq[k] + sidebands[j]·base`` (rad per unit Ωt) per unit pitch input at
    ``freq[k]`` (rad): ``a sin(ωt + φ)`` in gives ``a|T_m| sin((ω + m·base)t + φ + arg T_m)`` out.
    ``base`` is Ω = 2π/``period`` (the blade-passage frequency of finite blades); ``truncation``
    the harmonics ``K`` kept and ``truncation_change`` the largest relative change of the reported
    harmonics from the previous truncation.
    """

    input: str
    output: str
    coords: tuple[str, ...]
    freq: np.ndarray
    sidebands: tuple[int, ...]
    base: float
    period: float
    response: np.ndarray
    truncation: int
    truncation_change: float

    def sideband(self, m: int) -> np.ndarray:
        """``T_m(iω)`` for every frequency and row, shape (len(freq), rows)."""
        try:
            j = self.sidebands.index(int(m))
        except ValueError:
            raise KeyError(f"sideband {m} was not computed (have {self.sidebands})") from None
        return self.response[:, j, :]

    def output_frequency(self, m: int) -> np.ndarray:
        """``ω + m·base`` (rad per unit Ωt) for every input frequency."""
        return self.freq + int(m) * self.base

    def as_dict(self) -> dict:
        return {
            "input": self.input,
            "output": self.output,
            "freq": self.freq.tolist(),
            "period": self.period,
            "base_frequency": self.base,
            "truncation": self.truncation,
            "truncation_change": self.truncation_change,
            "sidebands": [
                {
                    "m": m,
                    "output_freq": self.output_frequency(m).tolist(),
                    "rows": [
                        {
                            "coord": c,
                            "gain": np.abs(self.response[:, j, i]).tolist(),
                            "phase_deg": np.degrees(np.angle(self.response[:, j, i])).tolist(),
                            "real": self.response[:, j, i].real.tolist(),
                            "imag": self.response[:, j, i].imag.tolist(),
                        }
                        for i, c in enumerate(self.coords)
                    ],
                }
                for j, m in enumerate(self.sidebands)
            ],
        }


def output_period(system: DelaySystem, output: str) -> float:
    """The period of the harmonic balance for ``output``: the dynamics' period when the output's
    own coefficients repeat with it, else the declared period (e.g. one blade in the rotating frame)."""
    if system.dynamics_period is None:  # constant dynamics, a periodic output map (a blade's flapping)
        return float(system.period)
    T = float(system.dynamics_period)
    try:
        for part in _OUTPUT_PARTS:
            if output in system.outputs:
                system.fourier_blocks(f"{output}.{part}", T)
    except ValueError:
        return float(system.period)
    return T


def has_periodic_map(system: DelaySystem, output: str) -> bool:
    """True if output ``output``'s own coefficients carry harmonics (a state label: False)."""
    return any(bool(system.periodic.get(f"{output}.{part}")) for part in _OUTPUT_PARTS)


class _Rows:
    """Harmonics of one output's selected rows, ``{j: X_j}`` per part (eq. 7.9)."""

    def __init__(self, system: DelaySystem, name: str, rows: np.ndarray, T: float):
        n, p, nc = system.n_states, system.n_inputs, system.n_costates
        if name in system.outputs:
            self.parts = {
                part: {j: X[rows] for j, X in system.fourier_blocks(f"{name}.{part}", T).items()} for part in _OUTPUT_PARTS
            }
        else:  # a state
            i = system.state_labels.index(name)
            C = np.zeros((1, n), dtype=complex)
            C[0, i] = 1.0
            self.parts = {"C": {0: C}, "C_delay": {0: np.zeros((1, n))}, "E_costate": {0: np.zeros((1, nc))},
                          "D": {0: np.zeros((1, p))}}  # fmt: skip
        self.n_rows = next(iter(self.parts["C"].values())).shape[0]


def _solve(system: DelaySystem, rows: _Rows, j: int, w: float, T: float, K: int) -> np.ndarray:
    """``Y_k`` for ``|k| ≤ K`` (shape (2K+1, rows)) for a unit input ``j`` at ``ω = w`` (eq. 7.9)."""
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla

    n, p, nc = system.n_states, system.n_inputs, system.n_costates
    hill = Hill(system, T, K)
    ks = hill.ks
    nk = ks.size
    sk = 1j * (w + ks * hill.Om)
    D = hill.matrix(1j * w)
    U = np.zeros(nk * p, dtype=complex)
    U[K * p + j] = 1.0  # the unit input at harmonic 0
    TB = block_toeplitz(system.fourier_blocks("B", T), (n, p), K)
    rhs = TB @ U
    if nc:
        win = system.window
        Ws = sps.block_diag([win.transform(z, hill.d) for z in sk], format="csr")
        TKH = block_toeplitz({k: win.forcing @ H for k, H in system.fourier_blocks("input_map", T).items()}, (nc, p), K)
        TKG = block_toeplitz({k: win.forcing @ G for k, G in system.fourier_blocks("state_map", T).items()}, (nc, n), K)
        TE = block_toeplitz(system.fourier_blocks("E_costate", T), (n, nc), K)
        rhs = rhs + TE @ (Ws @ (TKH @ U))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            X = spla.splu(D).solve(rhs)
        except RuntimeError:
            raise AnalysisError(f"Hill's matrix is singular at ω = {w:g} (a Floquet exponent on the imaginary axis)") from None
    r = rows.n_rows
    ed = sps.diags(np.repeat(np.exp(-sk * hill.d), n))
    Y = block_toeplitz(rows.parts["C"], (r, n), K) @ X + block_toeplitz(rows.parts["C_delay"], (r, n), K) @ (ed @ X)
    Y = Y + block_toeplitz(rows.parts["D"], (r, p), K) @ U
    if nc:
        Y = Y + block_toeplitz(rows.parts["E_costate"], (r, nc), K) @ (Ws @ (TKG @ X + TKH @ U))
    return Y.reshape(nk, r)


def _coefficient_width(system: DelaySystem, T: float) -> int:
    """The highest harmonic of Ω in the dynamics' blocks (how far Hill's matrix couples)."""
    from coaxflow.system import DYNAMICS_BLOCKS

    return max((abs(j) for name in DYNAMICS_BLOCKS for j in system.fourier_blocks(name, T)), default=0)


def harmonic_transfer(
    system: DelaySystem,
    *,
    input_index: int,
    output: str,
    rows: np.ndarray,
    coords: tuple[str, ...],
    input_label: str,
    freq: Sequence[float],
    sidebands: int = 1,
    rtol: float = HTF_RTOL,
) -> HarmonicResponse:
    """``T_m(iω)`` for ``|m| ≤ sidebands`` at each ω of ``freq`` (rad per unit Ωt), eqs. 7.4 and 7.9.

    ``rows`` selects the output's rows (their labels ``coords``); ``output`` may be a state label.
    The truncation starts at ``K = sidebands + 2·J`` (J the coefficients' widest harmonic) and is
    raised by ``J`` (at least 2) until the reported harmonics change by less than ``rtol`` of their
    largest gain; :class:`AnalysisError` if that needs more than :data:`HTF_MAX_HARMONICS`.
    """
    if not (system.is_periodic or has_periodic_map(system, output)):
        raise AnalysisInputError("harmonic_transfer: the system and the output have constant coefficients; use frequency_response")
    if int(sidebands) != sidebands or not 0 <= sidebands <= 16:
        raise AnalysisInputError(f"--sidebands: an integer from 0 to 16, got {sidebands}")
    sidebands = int(sidebands)
    T = output_period(system, output)
    rsel = _Rows(system, output, np.asarray(rows), T)
    J = max(1, _coefficient_width(system, T), *(abs(j) for blocks in rsel.parts.values() for j in blocks))
    ms = tuple(range(-sidebands, sidebands + 1))
    w = np.asarray(freq, dtype=float)
    outs, K, change = [], sidebands + 2 * J, math.inf
    with one_thread():
        for wk in w:
            K_w, prev, delta = sidebands + 2 * J, None, math.inf
            while True:
                check_hill_size(system, K_w, J)
                Y = _solve(system, rsel, input_index, float(wk), T, K_w)
                cur = Y[[K_w + m for m in ms]]
                if prev is not None:
                    scale = max(float(np.max(np.abs(cur))), 1e-300)
                    delta = float(np.max(np.abs(cur - prev))) / scale
                    if delta <= rtol:
                        break
                if K_w + max(2, J) > HTF_MAX_HARMONICS:
                    raise AnalysisError(
                        f"harmonic transfer function at ω = {wk:g}: no convergence in the harmonics up to |k| = {K_w} "
                        f"(last relative change {delta:.2e}, tolerance {rtol:g})"
                    )
                prev, K_w = cur, K_w + max(2, J)
            if not np.all(np.isfinite(cur)):
                raise AnalysisError(f"harmonic transfer function at ω = {wk:g} is not finite (a Floquet exponent on the imaginary axis?)")
            outs.append(cur)
            K, change = (K_w, delta) if math.isinf(change) else (max(K, K_w), max(change, delta))
    return HarmonicResponse(
        input=input_label, output=output, coords=tuple(coords), freq=w, sidebands=ms, base=2.0 * math.pi / T,
        period=T, response=np.array(outs), truncation=int(K), truncation_change=float(change),
    )  # fmt: skip
