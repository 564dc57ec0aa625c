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

Periodic coefficients (finite blades, Chapter 5).  Every block except the co-state operator may
depend on time through azimuth harmonics, ``X(t) = X̄ + Σ_k [C_k cos(kωt) + S_k sin(kωt)]`` with
``ω = 2π/period`` (:class:`~coaxflow.periodic.Harmonics`).  The block fields (``A``, ``B``, …, the
window's ``state_map``/``input_map``, the outputs' matrices) hold the means ``X̄``; the harmonic
parts are in :attr:`DelaySystem.periodic` under the block's name (``"A"``, ``"state_map"``,
``"V_L.C"``, …).  ``Λ`` and ``K`` must be constant: the co-state window is then a fixed
convolution of the already-mapped loads ``f(t') = G(t')x(t') + H(t')u(t')``.

Fixed inputs.  Some inputs are not controls but given constants that switch on with the pitch at
``t = 0`` (the climb or wind speed η of Chapters 5–6); :attr:`DelaySystem.fixed_inputs` names them
with their values.  They are the last inputs; trim solves for the others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from coaxflow.costate import CostateWindow
from coaxflow.periodic import Fourier, Harmonics, fundamental_divisor, sample_fourier

__all__ = [
    "CostateWindow", "LinearOutput", "DelaySystem", "LinearForm", "SignalSpace", "steady_state", "SteadyState",
    "PeriodicSystemError", "DYNAMICS_BLOCKS", "SampledForm",
]

#: Blocks that enter the dynamics (the state equation and the co-state load), by name.
DYNAMICS_BLOCKS = ("A", "A_delay", "B", "E_costate", "E_terminal", "state_map", "input_map")


class PeriodicSystemError(ValueError):
    """A constant-coefficient operation was asked of a system with periodic coefficients."""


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
    system matrices are read off the blocks; see :class:`SignalSpace`.  Each block is a
    :class:`~coaxflow.periodic.Fourier` polynomial, so a form may carry azimuth harmonics:
    multiply it by ``Fourier.cos(k)`` (a scalar) or by a Fourier matrix with ``@``.  The
    properties :attr:`x`, :attr:`xd`, :attr:`c`, :attr:`T`, :attr:`u` give the blocks' means.
    """

    parts: dict

    __array_ufunc__ = None  # let ``ndarray @ form`` defer to __rmatmul__

    @classmethod
    def of(cls, x, xd, c, T, u) -> "LinearForm":
        """A constant form from its five blocks (2-D arrays)."""
        return cls({k: Fourier.const(np.asarray(a, dtype=float)) for k, a in zip(_PARTS, (x, xd, c, T, u))})

    def block(self, part: str) -> Fourier:
        return self.parts[part]

    @property
    def x(self) -> np.ndarray:
        return self.parts["x"].mean

    @property
    def xd(self) -> np.ndarray:
        return self.parts["xd"].mean

    @property
    def c(self) -> np.ndarray:
        return self.parts["c"].mean

    @property
    def T(self) -> np.ndarray:
        return self.parts["T"].mean

    @property
    def u(self) -> np.ndarray:
        return self.parts["u"].mean

    @property
    def rows(self) -> int:
        return self.parts["x"].shape[0]

    @property
    def harmonic_order(self) -> int:
        """Highest harmonic number present in any block (0 for a constant form)."""
        return max(f.trimmed().K for f in self.parts.values())

    def _map(self, fn, other=None) -> "LinearForm":
        if other is None:
            return LinearForm({k: fn(self.parts[k]) for k in _PARTS})
        return LinearForm({k: fn(self.parts[k], other.parts[k]) for k in _PARTS})

    def __add__(self, other: "LinearForm") -> "LinearForm":
        if isinstance(other, SampledForm):
            return NotImplemented
        return self._map(lambda a, b: a + b, other)

    def __sub__(self, other: "LinearForm") -> "LinearForm":
        if isinstance(other, SampledForm):
            return NotImplemented
        return self._map(lambda a, b: a - b, other)

    def __neg__(self) -> "LinearForm":
        return self._map(lambda a: -a)

    def __rmul__(self, scalar) -> "LinearForm":
        """``scalar * form``: a number, a scalar :class:`Fourier` (harmonic product), or an array of
        one number per sample time (a :class:`SampledForm`)."""
        if isinstance(scalar, np.ndarray) and scalar.ndim == 1:
            return SampledForm.lift(self, scalar.size) * scalar
        if isinstance(scalar, Fourier):
            if scalar.shape != ():
                raise ValueError("use `matrix @ form` for a matrix-valued Fourier coefficient")
            return self._map(lambda a: scalar * a)
        s = float(scalar)
        return self._map(lambda a: a * s)

    __mul__ = __rmul__

    def __rmatmul__(self, matrix) -> "LinearForm":
        if isinstance(matrix, np.ndarray) and matrix.ndim == 3:  # one matrix per sample time
            return matrix @ SampledForm.lift(self, matrix.shape[0])
        if isinstance(matrix, Fourier):
            return self._map(lambda a: matrix @ a)
        m = np.atleast_2d(np.asarray(matrix, dtype=float))
        return self._map(lambda a: m @ a)

    def __truediv__(self, scalar: float) -> "LinearForm":
        s = 1.0 / float(scalar)
        return self._map(lambda a: a * s)

    def only(self, *parts: str) -> bool:
        """True if every block outside ``parts`` is zero."""
        return all(not np.any(self.parts[k].coef) for k in _PARTS if k not in parts)

    def keep_multiples(self, q: int, *, check: float) -> "LinearForm":
        """Zero the harmonics that are not multiples of ``q`` (see :meth:`Fourier.keep_multiples`)."""
        return self._map(lambda a: a.keep_multiples(q, check=check))

    @staticmethod
    def sampled(samples, *, check: float = 1e-12) -> "LinearForm":
        """The periodic form whose values at ``L = 2K + 3`` equispaced times over one period are
        ``samples`` (a :class:`SampledForm`, or a list of constant forms): exact for harmonics
        ≤ K; see :func:`coaxflow.periodic.sample_fourier`, which also checks the degree."""
        if isinstance(samples, SampledForm):
            return LinearForm({k: sample_fourier(samples.parts[k], check=check) for k in _PARTS})
        samples = list(samples)
        return LinearForm(
            {k: sample_fourier(np.stack([f.parts[k].coef[f.parts[k].K] for f in samples]), check=check) for k in _PARTS}
        )

    @staticmethod
    def stack(forms) -> "LinearForm":
        forms = list(forms)
        out = {}
        for k in _PARTS:
            K = max(f.parts[k].K for f in forms)
            out[k] = Fourier(np.concatenate([_pad_fourier(f.parts[k], K) for f in forms], axis=1))
        return LinearForm(out)


def _pad_fourier(f: Fourier, K: int) -> np.ndarray:
    if f.K == K:
        return f.coef
    out = np.zeros((2 * K + 1,) + f.shape, dtype=complex)
    out[K - f.K : K + f.K + 1] = f.coef
    return out


@dataclass(frozen=True, eq=False)
class SampledForm:
    """A linear form at ``L`` sample times: blocks of shape ``(L, rows, cols)`` (real).

    Models with periodic coefficients write their equations at all sample times at once (numbers
    per sample as arrays of shape ``(L,)``, matrices as ``(L, r, c)``); constant forms broadcast.
    :meth:`LinearForm.sampled` turns the result into harmonics.
    """

    parts: dict

    __array_ufunc__ = None

    @staticmethod
    def lift(form: "LinearForm | SampledForm", L: int) -> "SampledForm":
        if isinstance(form, SampledForm):
            return form
        return SampledForm({k: np.broadcast_to(form.parts[k].mean, (L,) + form.parts[k].shape) for k in _PARTS})

    @property
    def samples(self) -> int:
        return self.parts["x"].shape[0]

    @property
    def rows(self) -> int:
        return self.parts["x"].shape[1]

    def _other(self, other) -> "SampledForm":
        return SampledForm.lift(other, self.samples)

    def __add__(self, other):
        o = self._other(other)
        return SampledForm({k: self.parts[k] + o.parts[k] for k in _PARTS})

    __radd__ = __add__

    def __sub__(self, other):
        o = self._other(other)
        return SampledForm({k: self.parts[k] - o.parts[k] for k in _PARTS})

    def __rsub__(self, other):
        o = self._other(other)
        return SampledForm({k: o.parts[k] - self.parts[k] for k in _PARTS})

    def __neg__(self):
        return SampledForm({k: -v for k, v in self.parts.items()})

    def __mul__(self, scalar):
        s = np.asarray(scalar, dtype=float)
        s = s[:, None, None] if s.ndim == 1 else s
        return SampledForm({k: v * s for k, v in self.parts.items()})

    __rmul__ = __mul__

    def __rmatmul__(self, matrix):
        m = np.asarray(matrix, dtype=float)
        return SampledForm({k: m @ v for k, v in self.parts.items()})

    @staticmethod
    def stack(forms) -> "SampledForm":
        forms = list(forms)
        L = max(f.samples for f in forms if isinstance(f, SampledForm))
        forms = [SampledForm.lift(f, L) for f in forms]
        return SampledForm({k: np.concatenate([f.parts[k] for f in forms], axis=1) for k in _PARTS})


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
        return LinearForm.of(*(blocks[k] for k in _PARTS))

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
        return LinearForm.of(*(np.zeros((rows, sizes[k])) for k in _PARTS))


@dataclass(frozen=True)
class LinearOutput:
    """An output ``y = C x + C_d x(t−d̄) + E c + E_T δ_T + D u`` (all matrices (ny, ·); means)."""

    C: np.ndarray
    C_delay: np.ndarray
    E_costate: np.ndarray
    E_terminal: np.ndarray
    D: np.ndarray


_OUTPUT_PARTS = ("C", "C_delay", "E_costate", "E_terminal", "D")
_FORM_TO_OUTPUT = {"x": "C", "xd": "C_delay", "c": "E_costate", "T": "E_terminal", "u": "D"}


@dataclass(frozen=True)
class DelaySystem:
    """A linear system with one discrete delay ``d̄`` and an upper-rotor co-state window.

    Build with :meth:`DelaySystem.build` (or :meth:`from_forms`), which validates shapes and
    freezes arrays.  Labels name the rows of ``x``, ``u`` and the co-states; ``outputs`` maps
    names (``"V_U"``, ``"F_U"``, ...) to :class:`LinearOutput` maps whose rows are labelled by
    ``output_coords[name]``.  With periodic coefficients the block fields are the means and
    :attr:`periodic` holds the harmonic parts (see the module docstring); :attr:`period` is the
    declared period of all harmonics (Ωt, e.g. 2π for one revolution).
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
    period: float | None = None
    periodic: Mapping[str, Harmonics] = field(default_factory=dict)
    fixed_inputs: Mapping[str, float] = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_costates(self) -> int:
        return self.window.size

    @property
    def controls(self) -> tuple[str, ...]:
        """The inputs a trim solves for (every input that is not fixed)."""
        return tuple(lab for lab in self.input_labels if lab not in self.fixed_inputs)

    @property
    def fixed_values(self) -> np.ndarray:
        """Values of the fixed inputs, in input order (they follow the controls)."""
        return np.array([self.fixed_inputs[lab] for lab in self.input_labels if lab in self.fixed_inputs], dtype=float)

    def full_input(self, controls) -> np.ndarray:
        """The whole input vector: the given controls followed by the fixed inputs."""
        c = np.asarray(controls, dtype=float).reshape(-1)
        if c.size != len(self.controls):
            raise ValueError(f"expected {len(self.controls)} control inputs {self.controls}, got {c.size}")
        return np.concatenate([c, self.fixed_values])

    # ---- periodic coefficients ------------------------------------------------------------
    @property
    def is_periodic(self) -> bool:
        """True if any block that enters the dynamics carries harmonics."""
        return any(bool(self.periodic.get(name)) for name in DYNAMICS_BLOCKS)

    @property
    def omega(self) -> float:
        """Fundamental ω = 2π/period of the harmonics (per unit Ωt); 0 for a constant system."""
        return 2.0 * math.pi / self.period if self.period else 0.0

    def harmonics(self, name: str) -> Harmonics:
        """Harmonic parts of block ``name`` (empty if it is constant)."""
        h = self.periodic.get(name)
        return h if h is not None else Harmonics.none(self.block_mean(name).shape)

    @property
    def dynamics_period(self) -> float | None:
        """The period of the dynamics' coefficients: the declared period divided by the gcd of the
        harmonics present in :data:`DYNAMICS_BLOCKS` (outputs may have others); None if constant."""
        ks = sorted({k for name in DYNAMICS_BLOCKS for k in self.harmonics(name).ks})
        g = fundamental_divisor(ks)
        return self.period / g if g else None

    def block_mean(self, name: str) -> np.ndarray:
        """The mean (constant part) of block ``name``: a field (``"A"``, ``"B"``, …), the window's
        ``"state_map"``/``"input_map"``, or an output's part (``"V_L.C"``)."""
        if name in ("state_map", "input_map"):
            return getattr(self.window, name)
        if "." in name:
            out, part = name.split(".", 1)
            return getattr(self.outputs[out], part)
        return getattr(self, name)

    def fourier_blocks(self, name: str, period: float) -> dict[int, np.ndarray]:
        """Complex coefficients ``{j: X_j}`` of block ``name`` in harmonics of ``Ω = 2π/period``.

        ``X(t) = Σ_j X_j e^{ijΩt}`` with ``X_0`` the mean and ``X_{±j} = (C_k ∓ i S_k)/2`` from the
        real harmonics ``C_k cos(kωt) + S_k sin(kωt)`` of the declared period (ω = 2π/:attr:`period`,
        ``j = k·period/self.period``).  ``period`` (Ωt) is normally :attr:`dynamics_period`; raises
        ``ValueError`` if a harmonic of the block is not a harmonic of Ω.
        """
        mean = np.asarray(self.block_mean(name), dtype=float)
        out = {0: mean.astype(complex)}
        h = self.harmonics(name)
        if not h:
            return out
        ratio = self.period / float(period)  # declared period / T: a harmonic k of ω is k/ratio of Ω
        for k, C, S in zip(h.ks, h.cos, h.sin):
            j = k / ratio
            if abs(j - round(j)) > 1e-9 * max(1.0, abs(j)):
                raise ValueError(f"block {name}: harmonic {k} of the declared period is not a harmonic of T = {period:.10g}")
            j = int(round(j))
            out[j] = out.get(j, 0) + 0.5 * (C - 1j * S)
            out[-j] = out.get(-j, 0) + 0.5 * (C + 1j * S)
        return out

    def block(self, name: str, t) -> np.ndarray:
        """Block ``name`` at times ``t`` (scalar or array): mean + harmonics, shape t.shape + block."""
        mean = self.block_mean(name)
        t = np.asarray(t, dtype=float)
        h = self.periodic.get(name)
        if not h:
            return np.broadcast_to(mean, t.shape + mean.shape)
        return mean + h.at(t, self.omega)

    def block_rate(self, name: str, t) -> np.ndarray:
        """Time derivative of block ``name`` at times ``t``."""
        mean = self.block_mean(name)
        h = self.periodic.get(name)
        t = np.asarray(t, dtype=float)
        if not h:
            return np.zeros(t.shape + mean.shape)
        return h.derivative_at(t, self.omega)

    def require_constant(self, what: str) -> None:
        """Raise :class:`PeriodicSystemError` if the dynamics are periodic."""
        if self.is_periodic:
            raise PeriodicSystemError(f"{what} needs constant coefficients; this system is periodic (period {self.dynamics_period:.6g})")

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
        period: float | None = None,
        periodic: Mapping[str, Harmonics] | None = None,
        fixed_inputs: Mapping[str, float] | None = None,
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
        shapes = {"A": (n, n), "A_delay": (n, n), "B": (n, p), "E_costate": (n, nc), "E_terminal": (n, nc),
                  "state_map": (nc, n), "input_map": (nc, p)}  # fmt: skip
        for name, parts in (outputs or {}).items():
            ny = len((output_coords or {})[name])
            cols = {"C": n, "C_delay": n, "E_costate": nc, "E_terminal": nc, "D": p}
            outs[name] = LinearOutput(**{k: _frozen(parts.get(k, zeros(ny, cols[k])), (ny, cols[k]), f"{name}.{k}") for k in _OUTPUT_PARTS})
            shapes.update({f"{name}.{k}": (ny, cols[k]) for k in _OUTPUT_PARTS})
        harmonics = {}
        for name, h in (periodic or {}).items():
            if name not in shapes:
                raise ValueError(f"periodic part for unknown block {name!r}")
            if not h:
                continue
            if h.cos.shape[1:] != shapes[name] or h.sin.shape[1:] != shapes[name]:
                raise ValueError(f"harmonics of {name} must have shape {shapes[name]}, got {h.cos.shape[1:]}")
            if not (np.all(np.isfinite(h.cos)) and np.all(np.isfinite(h.sin))):
                raise ValueError(f"harmonics of {name} contain non-finite entries")
            harmonics[name] = h
        if harmonics and not (period is not None and math.isfinite(period) and period > 0):
            raise ValueError("a system with harmonics needs a positive period")
        fixed = {str(k): float(v) for k, v in (fixed_inputs or {}).items()}
        for lab in fixed:
            if lab not in tuple(input_labels):
                raise ValueError(f"fixed input {lab!r} is not an input")
        if fixed and tuple(input_labels)[-len(fixed):] != tuple(lab for lab in input_labels if lab in fixed):
            raise ValueError("fixed inputs must be the last inputs")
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
            period=float(period) if harmonics else None,
            periodic=MappingProxyType(harmonics),
            fixed_inputs=MappingProxyType(fixed),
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
        period: float | None = None,
        fixed_inputs: Mapping[str, float] | None = None,
    ) -> "DelaySystem":
        """Assemble from the state derivatives and the co-state load written as linear forms.

        ``derivatives`` has one row per state (``ẋ`` in terms of the signals); ``load`` is the
        upper rotor's load ``f`` that drives the co-states and may only involve ``x`` and ``u``.
        Forms with harmonics need ``period`` (the period of their fundamental, Ωt).
        """
        if not load.only("x", "u"):
            raise ValueError("the co-state load f may depend only on current states and inputs")
        periodic: dict[str, Harmonics] = {}

        def real(form: LinearForm, part: str, name: str) -> np.ndarray:
            mean, h = form.block(part).real_form()
            if h:
                periodic[name] = h
            return mean

        names = {"x": "A", "xd": "A_delay", "c": "E_costate", "T": "E_terminal", "u": "B"}
        blocks = {names[k]: real(derivatives, k, names[k]) for k in _PARTS}
        state_map = real(load, "x", "state_map")
        input_map = real(load, "u", "input_map")
        outs = {}
        for oname, form in (outputs or {}).items():
            outs[oname] = {_FORM_TO_OUTPUT[k]: real(form, k, f"{oname}.{_FORM_TO_OUTPUT[k]}") for k in _PARTS}
        if periodic and period is None:
            raise ValueError("forms with harmonics need the period of their fundamental")
        return cls.build(
            **blocks,
            delay=delay,
            generator=generator,
            forcing=forcing,
            state_map=state_map,
            input_map=input_map,
            state_labels=state_labels,
            input_labels=input_labels,
            costate_labels=costate_labels,
            outputs=outs,
            output_coords=output_coords,
            period=period,
            periodic=periodic,
            fixed_inputs=fixed_inputs,
        )

    def evaluate_output(self, name: str, x, x_delay, c, delta_T, u, t=None) -> np.ndarray:
        """Evaluate output ``name`` for signal arrays with time along the first axis.

        ``t`` (the times of the rows) is needed when the output's matrices carry harmonics.
        """
        o = self.outputs[name]
        x, x_delay, c, u = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (x, x_delay, c, u))
        dT = np.atleast_2d(delta_T)
        y = x @ o.C.T + x_delay @ o.C_delay.T + c @ o.E_costate.T + dT @ o.E_terminal.T + u @ o.D.T
        periodic = [(part, self.periodic[f"{name}.{part}"]) for part in _OUTPUT_PARTS if f"{name}.{part}" in self.periodic]
        if periodic:
            if t is None:
                raise ValueError(f"output {name} has periodic coefficients: give the times t")
            sig = {"C": x, "C_delay": x_delay, "E_costate": c, "E_terminal": np.broadcast_to(dT, (len(np.atleast_1d(t)), dT.shape[1])), "D": u}
            tt = np.atleast_1d(np.asarray(t, dtype=float))
            for part, h in periodic:
                M = h.at(tt, self.omega)  # (nt, ny, cols)
                y = y + np.einsum("tij,tj->ti", M, sig[part])
        return y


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

    Accuracy (measured, left as it is so that results do not move): with ``"steady"`` the delayed
    co-state ``c = (e^{−Λd̄}Λ⁻¹ + ∫₀^{d̄} e^{−Λs} ds) K f`` equals ``Λ⁻¹K f`` exactly, but it is formed
    from ``expm`` and the Van Loan gain, which at 20 axisymmetric states (cond(V) = 5e5) leaves
    5.7e-5 relative error at d = 0.2 against a 40-digit ``Λ⁻¹K f`` (1.8e-8 at 16 states, 3e-12 at
    10); modal exponentials instead would leave 4e-7, and ``c = Λ⁻¹K f`` itself (the δ_T computed
    here) 4e-12.
    """
    if terminal not in ("steady", "zero"):
        raise ValueError(f"terminal must be 'steady' or 'zero', got {terminal!r}")
    system.require_constant("steady_state (use coaxflow.trim.periodic_steady_state)")
    u = np.asarray(u, dtype=float).reshape(system.n_inputs)
    w = system.window
    Phi = w.decay(system.delay)
    W = w.window_gain(system.delay)
    # terminal T = Tf f with Tf = Λ⁻¹K (steady) or 0 (zero); c = Phi T + W f
    Tf = w.steady_gain if terminal == "steady" else np.zeros_like(W)
    Cf = Phi @ Tf + W
    Amat = system.A + system.A_delay + (system.E_costate @ Cf + system.E_terminal @ Tf) @ w.state_map
    rhs = -(system.B + (system.E_costate @ Cf + system.E_terminal @ Tf) @ w.input_map) @ u
    cond = np.linalg.cond(Amat)
    if not np.isfinite(cond) or cond > 1e12:
        raise np.linalg.LinAlgError(f"steady-state system is singular or ill-conditioned (cond = {cond:.3g})")
    x = np.linalg.solve(Amat, rhs)
    f = w.state_map @ x + w.input_map @ u
    return SteadyState(x=x, costate=Cf @ f, terminal=Tf @ f, load=f, u=u)
