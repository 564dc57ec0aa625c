"""The linear delay system with a co-state window: the contract between models and solvers.

Every fidelity level of the dissertation (Chapter 3 proof of concept, Chapter 4 infinite blades,
Chapter 5 finite blades) reduces to the same shape (see ``docs/architecture.md``):

.. math::

    \\dot x(t) = A\\,x(t) + A_d\\,x(t-\\bar d) + E\\,c(t) + E_T\\,\\delta_T + B\\,u(t)

    c(t) = \\delta(t-\\bar d \\mid t), \\qquad
    -\\delta^* + \\Lambda_v\\,\\delta = K\\,f(t'), \\quad \\delta(t \\mid t) = \\delta_T

    f(t') = G\\,x(t') + H\\,u(t')

where ``x`` are the forward states (inflow states of both rotors, flapping angles and rates),
``u`` the inputs (collective pitch of each rotor, rad), ``f`` the load that drives the upper
rotor's co-states, ``c`` the co-state at the far end of the delay window that the lower rotor
feels, and ``δ_T`` the terminal value of the co-states at the current time (zero or steady,
§3.2.4).  Solving the co-state equation backward over the window gives exactly

.. math::

    c(t) = e^{-\\Lambda_v \\bar d}\\,\\delta_T + \\int_0^{\\bar d} e^{-\\Lambda_v(\\bar d-s)}\\,K\\,f(t-s)\\,ds

(the dissertation's eqs. 3.35-3.36 in matrix form).  All quantities are nondimensional: time
``t = Ωt`` (rad of rotor azimuth), velocities by ΩR, lengths by R.

A model assembles a :class:`DelaySystem`; a solver integrates any :class:`DelaySystem` and never
knows rotor physics.  Outputs (velocities, loads) are linear maps of the same signals.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np
import scipy.linalg

__all__ = ["CostateWindow", "LinearOutput", "DelaySystem", "LinearForm", "SignalSpace", "steady_state", "SteadyState"]


def _frozen(a, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.array(a, dtype=float, copy=True)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite entries")
    arr.setflags(write=False)
    return arr


_PARTS = ("x", "xd", "c", "T", "u")


@dataclass(frozen=True, eq=False)
class LinearForm:
    """Rows of a linear map of the signals ``(x(t), x(t−d̄), c(t), δ_T, u(t))``.

    Models write their equations with these forms (``F_U = θ_U − k·α_U − q·α_L``) and the
    system matrices are read off the blocks; see :class:`SignalSpace`.
    """

    x: np.ndarray
    xd: np.ndarray
    c: np.ndarray
    T: np.ndarray
    u: np.ndarray

    __array_ufunc__ = None  # let ``ndarray @ form`` defer to __rmatmul__

    @property
    def rows(self) -> int:
        return self.x.shape[0]

    def _map(self, fn, other=None) -> "LinearForm":
        if other is None:
            return LinearForm(*(fn(getattr(self, k)) for k in _PARTS))
        return LinearForm(*(fn(getattr(self, k), getattr(other, k)) for k in _PARTS))

    def __add__(self, other: "LinearForm") -> "LinearForm":
        return self._map(np.add, other)

    def __sub__(self, other: "LinearForm") -> "LinearForm":
        return self._map(np.subtract, other)

    def __neg__(self) -> "LinearForm":
        return self._map(np.negative)

    def __rmul__(self, scalar: float) -> "LinearForm":
        return self._map(lambda a: float(scalar) * a)

    def __rmatmul__(self, matrix) -> "LinearForm":
        m = np.atleast_2d(np.asarray(matrix, dtype=float))
        return self._map(lambda a: m @ a)

    def __truediv__(self, scalar: float) -> "LinearForm":
        return self._map(lambda a: a / float(scalar))

    def only(self, *parts: str) -> bool:
        """True if every block outside ``parts`` is zero."""
        return all(not np.any(getattr(self, k)) for k in _PARTS if k not in parts)

    @staticmethod
    def stack(forms) -> "LinearForm":
        forms = list(forms)
        return LinearForm(*(np.vstack([getattr(f, k) for f in forms]) for k in _PARTS))


@dataclass(frozen=True)
class SignalSpace:
    """Sizes of the signals of a delay system, and selectors that build :class:`LinearForm` rows."""

    n: int
    p: int
    nc: int

    def _form(self, part: str, idx) -> LinearForm:
        sizes = {"x": self.n, "xd": self.n, "c": self.nc, "T": self.nc, "u": self.p}
        idx = np.atleast_1d(np.arange(sizes[part])[idx])
        blocks = {k: np.zeros((len(idx), sizes[k])) for k in _PARTS}
        blocks[part][np.arange(len(idx)), idx] = 1.0
        return LinearForm(**blocks)

    def x(self, idx) -> LinearForm:
        """Current states ``x(t)[idx]``."""
        return self._form("x", idx)

    def xd(self, idx) -> LinearForm:
        """Delayed states ``x(t − d̄)[idx]``."""
        return self._form("xd", idx)

    def c(self, idx=slice(None)) -> LinearForm:
        """Delayed co-states ``δ(t − d̄ | t)[idx]``."""
        return self._form("c", idx)

    def T(self, idx=slice(None)) -> LinearForm:
        """Co-states at the current time, the terminal values ``δ(t | t)[idx] = δ_T[idx]``."""
        return self._form("T", idx)

    def u(self, idx) -> LinearForm:
        """Inputs ``u(t)[idx]``."""
        return self._form("u", idx)

    def zero(self, rows: int = 1) -> LinearForm:
        sizes = {"x": self.n, "xd": self.n, "c": self.nc, "T": self.nc, "u": self.p}
        return LinearForm(**{k: np.zeros((rows, sizes[k])) for k in _PARTS})


@dataclass(frozen=True)
class CostateWindow:
    """Backward co-state equation of the upper rotor, ``-δ* + Λ_v δ = K f`` (eqs. 2.45, 3.4).

    Attributes
    ----------
    generator : (nc, nc) array
        ``Λ_v = v M⁻¹D`` (nondimensional, per unit Ωt); stable in reverse time.
    forcing : (nc, nc) array
        ``K = M⁻¹D S`` with ``S = diag((−1)^{n+1})`` (eq. 2.45).
    state_map, input_map : (nc, n), (nc, p) arrays
        ``f = G x + H u``: the upper rotor's pressure coefficients (loads) in terms of the states
        and inputs at the same instant.
    """

    generator: np.ndarray
    forcing: np.ndarray
    state_map: np.ndarray
    input_map: np.ndarray

    @property
    def size(self) -> int:
        return self.generator.shape[0]

    def decay(self, s: float) -> np.ndarray:
        """``e^{−Λ_v s}``, the homogeneous co-state propagator over a reverse-time span ``s``."""
        return scipy.linalg.expm(-self.generator * s)

    def window_gain(self, s: float) -> np.ndarray:
        """``∫₀ˢ e^{−Λ_v u} du · K``: the co-state gain of a load held constant over span ``s``."""
        n = self.size
        # Van Loan block exponential: exp([[−Λ, K], [0, 0]] s) holds ∫ e^{−Λu} du K in its corner.
        blk = np.zeros((2 * n, 2 * n))
        blk[:n, :n] = -self.generator
        blk[:n, n:] = self.forcing
        return scipy.linalg.expm(blk * s)[:n, n:]


@dataclass(frozen=True)
class LinearOutput:
    """An output ``y = C x + C_d x(t−d̄) + E c + E_T δ_T + D u`` (all matrices (ny, ·))."""

    C: np.ndarray
    C_delay: np.ndarray
    E_costate: np.ndarray
    E_terminal: np.ndarray
    D: np.ndarray


@dataclass(frozen=True)
class DelaySystem:
    """A linear system with one discrete delay ``d̄`` and an upper-rotor co-state window.

    Build with :meth:`DelaySystem.build`, which validates shapes and freezes arrays.  Labels name
    the rows of ``x``, ``u`` and the co-states; ``outputs`` maps names (``"V_U"``, ``"F_U"``, ...)
    to :class:`LinearOutput` maps whose rows are labelled by ``output_coords[name]``.
    """

    A: np.ndarray
    A_delay: np.ndarray
    B: np.ndarray
    E_costate: np.ndarray
    E_terminal: np.ndarray
    delay: float
    window: CostateWindow
    state_labels: tuple[str, ...]
    input_labels: tuple[str, ...]
    costate_labels: tuple[str, ...]
    outputs: Mapping[str, LinearOutput] = field(default_factory=dict)
    output_coords: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_costates(self) -> int:
        return self.window.size

    @classmethod
    def build(
        cls,
        *,
        A,
        A_delay=None,
        B,
        E_costate=None,
        E_terminal=None,
        delay: float,
        generator,
        forcing,
        state_map,
        input_map,
        state_labels,
        input_labels,
        costate_labels,
        outputs: Mapping[str, Mapping[str, np.ndarray]] | None = None,
        output_coords: Mapping[str, tuple[str, ...]] | None = None,
    ) -> "DelaySystem":
        """Validate and freeze the matrices of a delay system (see the class docstring)."""
        n = len(state_labels)
        p = len(input_labels)
        nc = len(costate_labels)
        if not (np.isfinite(delay) and delay > 0.0):
            raise ValueError(f"delay must be a positive finite time, got {delay}")
        zeros = lambda r, c: np.zeros((r, c))  # noqa: E731
        window = CostateWindow(
            generator=_frozen(generator, (nc, nc), "generator"),
            forcing=_frozen(forcing, (nc, nc), "forcing"),
            state_map=_frozen(state_map, (nc, n), "state_map"),
            input_map=_frozen(input_map, (nc, p), "input_map"),
        )
        outs = {}
        for name, parts in (outputs or {}).items():
            ny = len((output_coords or {})[name])
            outs[name] = LinearOutput(
                C=_frozen(parts.get("C", zeros(ny, n)), (ny, n), f"{name}.C"),
                C_delay=_frozen(parts.get("C_delay", zeros(ny, n)), (ny, n), f"{name}.C_delay"),
                E_costate=_frozen(parts.get("E_costate", zeros(ny, nc)), (ny, nc), f"{name}.E_costate"),
                E_terminal=_frozen(parts.get("E_terminal", zeros(ny, nc)), (ny, nc), f"{name}.E_terminal"),
                D=_frozen(parts.get("D", zeros(ny, p)), (ny, p), f"{name}.D"),
            )
        return cls(
            A=_frozen(A, (n, n), "A"),
            A_delay=_frozen(zeros(n, n) if A_delay is None else A_delay, (n, n), "A_delay"),
            B=_frozen(B, (n, p), "B"),
            E_costate=_frozen(zeros(n, nc) if E_costate is None else E_costate, (n, nc), "E_costate"),
            E_terminal=_frozen(zeros(n, nc) if E_terminal is None else E_terminal, (n, nc), "E_terminal"),
            delay=float(delay),
            window=window,
            state_labels=tuple(state_labels),
            input_labels=tuple(input_labels),
            costate_labels=tuple(costate_labels),
            outputs=MappingProxyType(outs),
            output_coords=MappingProxyType({k: tuple(v) for k, v in (output_coords or {}).items()}),
        )

    @classmethod
    def from_forms(
        cls,
        *,
        derivatives: LinearForm,
        load: LinearForm,
        generator,
        forcing,
        delay: float,
        state_labels,
        input_labels,
        costate_labels,
        outputs: Mapping[str, LinearForm] | None = None,
        output_coords: Mapping[str, tuple[str, ...]] | None = None,
    ) -> "DelaySystem":
        """Assemble from the state derivatives and the co-state load written as linear forms.

        ``derivatives`` has one row per state (``ẋ`` in terms of the signals); ``load`` is the
        upper rotor's load ``f`` that drives the co-states and may only involve ``x`` and ``u``.
        """
        if not load.only("x", "u"):
            raise ValueError("the co-state load f may depend only on current states and inputs")
        outs = {
            name: {"C": form.x, "C_delay": form.xd, "E_costate": form.c, "E_terminal": form.T, "D": form.u}
            for name, form in (outputs or {}).items()
        }
        return cls.build(
            A=derivatives.x,
            A_delay=derivatives.xd,
            B=derivatives.u,
            E_costate=derivatives.c,
            E_terminal=derivatives.T,
            delay=delay,
            generator=generator,
            forcing=forcing,
            state_map=load.x,
            input_map=load.u,
            state_labels=state_labels,
            input_labels=input_labels,
            costate_labels=costate_labels,
            outputs=outs,
            output_coords=output_coords,
        )

    def evaluate_output(self, name: str, x, x_delay, c, delta_T, u) -> np.ndarray:
        """Evaluate output ``name`` for signal arrays with time along the first axis."""
        o = self.outputs[name]
        return (
            np.asarray(x) @ o.C.T
            + np.asarray(x_delay) @ o.C_delay.T
            + np.asarray(c) @ o.E_costate.T
            + np.atleast_2d(delta_T) @ o.E_terminal.T
            + np.asarray(u) @ o.D.T
        )


@dataclass(frozen=True)
class SteadyState:
    """Constant solution of a :class:`DelaySystem` under constant input ``u``."""

    x: np.ndarray
    costate: np.ndarray  # c = δ(t − d̄ | t)
    terminal: np.ndarray  # δ_T
    load: np.ndarray  # f
    u: np.ndarray

    def output(self, system: DelaySystem, name: str) -> np.ndarray:
        return system.evaluate_output(name, self.x[None], self.x[None], self.costate[None], self.terminal, self.u[None])[0]


def steady_state(system: DelaySystem, u, *, terminal: str = "steady") -> SteadyState:
    """Solve for the constant solution under constant input ``u`` (§3.2.4, App. D).

    With all derivatives zero and delayed signals equal to current ones (D.10-D.11), the states
    satisfy ``0 = (A + A_d) x + E c + E_T δ_T + B u`` with the co-state window of a constant load,
    ``c = e^{−Λ_v d̄} δ_T + ∫₀^{d̄} e^{−Λ_v s} ds K f`` and ``f = G x + H u``.  ``terminal="steady"``
    sets ``δ_T = Λ_v⁻¹ K f`` (the steady co-state, eqs. 4.65-4.66), ``"zero"`` sets ``δ_T = 0``.
    """
    if terminal not in ("steady", "zero"):
        raise ValueError(f"terminal must be 'steady' or 'zero', got {terminal!r}")
    u = np.asarray(u, dtype=float).reshape(system.n_inputs)
    w = system.window
    Phi = w.decay(system.delay)
    W = w.window_gain(system.delay)
    # terminal T = Tf f with Tf = Λ⁻¹K (steady) or 0 (zero); c = Phi T + W f
    Tf = np.linalg.solve(w.generator, w.forcing) if terminal == "steady" else np.zeros_like(W)
    Cf = Phi @ Tf + W
    Amat = system.A + system.A_delay + (system.E_costate @ Cf + system.E_terminal @ Tf) @ w.state_map
    rhs = -(system.B + (system.E_costate @ Cf + system.E_terminal @ Tf) @ w.input_map) @ u
    cond = np.linalg.cond(Amat)
    if not np.isfinite(cond) or cond > 1e12:
        raise np.linalg.LinAlgError(f"steady-state system is singular or ill-conditioned (cond = {cond:.3g})")
    x = np.linalg.solve(Amat, rhs)
    f = w.state_map @ x + w.input_map @ u
    return SteadyState(x=x, costate=Cf @ f, terminal=Tf @ f, load=f, u=u)
