r"""The characteristic matrix ``Δ(s)`` of a constant-coefficient delay system (docs/analysis.md §1).

.. math::

    \Delta(s) = sI - A - A_d e^{-s\bar d} - E\,W(s)\,K G, \qquad
    W(s) = \int_0^{\bar d} e^{-\Lambda(\bar d-\tau)} e^{-s\tau} d\tau

with the window transform ``W`` of :class:`~coaxflow.costate.CostateWindow` (eq. 1.3), its
derivative (eq. 1.7) and the transfer matrix from an input to output rows (eq. 1.9).  Units: ``s``
per unit Ωt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coaxflow.analysis.base import require_constant
from coaxflow.system import DelaySystem

__all__ = ["Characteristic", "OutputRows", "window_transform", "characteristic_matrix"]


@dataclass(frozen=True)
class OutputRows:
    """Rows of an output ``y = C x + C_d x(t−d̄) + E_c c + D u`` (the terminal part is constant)."""

    name: str
    coords: tuple[str, ...]
    C: np.ndarray
    Cd: np.ndarray
    Ec: np.ndarray
    D: np.ndarray


class Characteristic:
    """``Δ(s)``, ``Δ'(s)``, ``W(s)`` and transfer functions of one constant-coefficient system.

    ``W(s)`` is evaluated in the modal form of the co-state window (``Λ = V diag(μ) V⁻¹``, the
    scalar functions of docs/analysis.md eq. 1.4, :class:`~coaxflow.costate.CostateModes`), or,
    where Λ fails the window's modal rule (:data:`~coaxflow.costate.MODAL_CONDITION_MAX`), by the
    Van Loan block exponential (eq. 1.5).  ``use_eigen`` says which.
    """

    def __init__(self, system: DelaySystem):
        require_constant(system)
        self.system = system
        w = self.costate = system.window
        self.n = system.n_states
        self.d = float(system.delay)
        self.A = np.asarray(system.A, dtype=float)
        self.Ad = np.asarray(system.A_delay, dtype=float)
        self.E = np.asarray(system.E_costate, dtype=float)
        self.Lam = np.asarray(w.generator, dtype=float)
        self.KG = np.asarray(w.forcing @ w.state_map, dtype=float)
        self.KH = np.asarray(w.forcing @ w.input_map, dtype=float)
        self.nc = self.Lam.shape[0]
        self.modes = w.modes if self.nc else None
        self.use_eigen = self.modes is not None
        if self.use_eigen:
            V = self.V = self.modes.vectors
            self.EV = self.E @ V
            self.VKG = np.linalg.solve(V, self.KG)
            self.VKH = np.linalg.solve(V, self.KH)
        # where the delayed and window terms of Δ(s) can be nonzero (the lower rotor's rows, the
        # delayed columns): matrices() adds them there only; the rest would add exact zeros
        self._ad_at = np.ix_(*(np.flatnonzero(np.any(self.Ad != 0, axis=ax)) for ax in (1, 0)))
        self._ad = self.Ad[self._ad_at]
        self._ew_rows = np.flatnonzero(np.any(self.EV != 0, axis=1)) if self.nc and self.use_eigen else None

    # -- W(s) ---------------------------------------------------------------------------------
    def _factors(self, s) -> tuple[np.ndarray, np.ndarray]:
        return self.modes.window_factors(s, self.d)

    def window(self, s: complex) -> np.ndarray:
        """``W(s) = ∫₀^d̄ e^{−Λ(d̄−τ)} e^{−sτ} dτ`` (nc × nc, complex), docs/analysis.md eq. 1.3."""
        s = complex(s)
        if self.nc == 0:
            return np.zeros((0, 0), dtype=complex)
        if self.use_eigen:
            return self.costate.transform(s, self.d)
        return self.costate.block_transform(s, self.d)[0]

    def _ewkg(self, s: complex) -> np.ndarray:
        """``E W(s) K G`` (n × n)."""
        return self._ewkg_and_derivative(s)[0]

    def _ewkg_and_derivative(self, s: complex) -> tuple[np.ndarray, np.ndarray]:
        """``E W(s) K G`` and ``E W'(s) K G``."""
        if self.nc == 0:
            z = np.zeros((self.n, self.n), dtype=complex)
            return z, z
        if self.use_eigen:
            phi, dphi = self._factors(s)
            return (self.EV * phi) @ self.VKG, (self.EV * dphi) @ self.VKG
        W, dW = self.costate.block_transform(s, self.d)
        return self.E @ W @ self.KG, self.E @ dW @ self.KG

    # -- Δ(s) ---------------------------------------------------------------------------------
    def matrix(self, s: complex) -> np.ndarray:
        """``Δ(s) = sI − A − A_d e^{−sd̄} − E W(s) K G`` (docs/analysis.md eq. 1.6)."""
        s = complex(s)
        return s * np.eye(self.n) - self.A - self.Ad * np.exp(-s * self.d) - self._ewkg(s)

    def matrices(self, s) -> np.ndarray:
        """``Δ(s_k)`` for an array of points, shape (K, n, n) (eq. 1.6, vectorised)."""
        s = np.asarray(s, dtype=complex).reshape(-1)
        # sI − A − A_d e^{−sd̄} − E W KG term by term in place; the entries where a term is an exact
        # zero are left out (subtracting ±0 from them changes no bit), issue 25
        out = np.zeros((s.size, self.n, self.n), dtype=complex)
        idx = np.arange(self.n)
        out[:, idx, idx] = s[:, None]  # s·1 = s, and s·0 = +0 off the diagonal
        out -= self.A[None]
        out[(slice(None), *self._ad_at)] -= self._ad[None] * np.exp(-s * self.d)[:, None, None]
        if self.nc and self.use_eigen:
            phi, _ = self._factors(s)
            rows = self._ew_rows
            out[:, rows] -= (self.EV[None, rows, :] * phi[:, None, :]) @ self.VKG[None, :, :]
        elif self.nc:
            out -= np.stack([self._ewkg(sk) for sk in s])
        return out

    def matrix_and_derivative(self, s: complex) -> tuple[np.ndarray, np.ndarray]:
        """``Δ(s)`` and ``Δ'(s) = I + d̄ A_d e^{−sd̄} − E W'(s) K G`` (eq. 1.7)."""
        s = complex(s)
        e = np.exp(-s * self.d)
        M, dM = self._ewkg_and_derivative(s)
        D = s * np.eye(self.n) - self.A - self.Ad * e - M
        dD = np.eye(self.n) + self.d * self.Ad * e - dM
        return D, dD

    # -- transfer functions -------------------------------------------------------------------
    def transfer(self, s: complex, rows: OutputRows, j: int) -> np.ndarray:
        """``T(s)`` from input ``j`` to the output rows (docs/analysis.md eq. 1.9)."""
        s = complex(s)
        e = np.exp(-s * self.d)
        if self.nc and self.use_eigen:
            phi, _ = self._factors(s)
            b = self.system.B[:, j] + (self.EV * phi) @ self.VKH[:, j]
            EcV = rows.Ec @ self.V
            Cs = rows.C + rows.Cd * e + (EcV * phi) @ self.VKG
            Ds = rows.D[:, j] + (EcV * phi) @ self.VKH[:, j]
        else:
            W = self.window(s) if self.nc else np.zeros((0, 0))
            b = self.system.B[:, j] + (self.E @ W @ self.KH[:, j] if self.nc else 0.0)
            Cs = rows.C + rows.Cd * e + (rows.Ec @ W @ self.KG if self.nc else 0.0)
            Ds = rows.D[:, j] + (rows.Ec @ W @ self.KH[:, j] if self.nc else 0.0)
        D = self.matrix(s)
        x = np.linalg.solve(D, b)
        return Cs @ x + Ds


def window_transform(system: DelaySystem, s: complex) -> np.ndarray:
    """``W(s) = ∫₀^d̄ e^{−Λ(d̄−τ)} e^{−sτ} dτ = (Λ − sI)⁻¹(e^{−sd̄}I − e^{−Λd̄})`` (docs/analysis.md eq. 1.3).

    Parameters
    ----------
    system : DelaySystem
        A constant-coefficient system (its window and delay d̄, Ωt).
    s : complex
        Laplace variable (per unit Ωt).

    Returns
    -------
    (nc, nc) complex array
    """
    return Characteristic(system).window(s)


def characteristic_matrix(system: DelaySystem, s: complex) -> np.ndarray:
    """``Δ(s) = sI − A − A_d e^{−sd̄} − E W(s) K G`` (docs/analysis.md eq. 1.6); roots: ``det Δ = 0``.

    ``s`` per unit Ωt; returns the (n, n) complex matrix.
    """
    return Characteristic(system).matrix(s)
