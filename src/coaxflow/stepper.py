"""Real-time stepping: advance a :class:`~coaxflow.system.DelaySystem` one step per call.

A flight simulator owns the clock: each frame it reads the pilot's collective pitch, advances the
rotor model by one step and reads back the induced velocities and flapping angles.
:class:`Stepper` is that loop's interface to coaxflow::

    from coaxflow.models.poc import Flapping, PocCoaxialRotor
    from coaxflow.stepper import Stepper

    system = PocCoaxialRotor(spacing=1.0, flapping=Flapping(5.0, 1.08)).system()
    st = Stepper(system, dt=0.02, terminal="zero")
    for frame in range(1000):
        v_u, v_l, b_u, b_l = st.step(theta_U, theta_L)   # outputs at t = (frame + 1)·dt

The scheme is exactly the ``fast`` solver's (:mod:`coaxflow.solvers.fast`), sharing its compiled
kernel; ``Stepper(...).run(u)`` reproduces ``solve(..., method="fast")`` to round-off for step
inputs.  Two differences follow from causality: the stepper only knows the input samples up to
the current step, so the input hold between samples uses the last four samples (one-sided), and
``u(0⁺)``, the input just after the start from rest, is the first step's input unless
:meth:`Stepper.reset` is given ``u0``.

Semantics: the model starts from rest at ``t = 0`` (§3.2.4).  ``step(u)`` takes ``u`` as the
input *at the new time* ``t_{n+1}`` and returns the outputs at ``t_{n+1}``; between samples the
input is interpolated (a step change of the pilot's pitch between two frames is seen as a change
over one step).  Time is nondimensional, ``Ωt``: at Ω = 40 rad/s a real-time frame of 1/50 s is
``dt = 0.8``; choose ``dt ≤ d̄/4`` (the delay need not be a whole number of steps; with periodic
coefficients ``dt`` must divide their period) and sub-step if the frame is longer.

Allocation: :meth:`Stepper.step` returns a new small array (the outputs); everything else is
preallocated, and :meth:`Stepper.step_into` writes into a caller's array with no allocation at
all.  :meth:`Stepper.run` advances many steps in one compiled loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coaxflow.solvers.fast import BAD_INPUT, KERNELS, OK, build_plan, default_kernel, kernel_for
from coaxflow.system import DelaySystem
from coaxflow.trim import operating_point

__all__ = ["Stepper", "StepperSnapshot", "default_outputs", "MAX_PITCH"]

#: Largest control input magnitude a step accepts (the config's limit on pitch, rad or model units).
MAX_PITCH = 100.0


def _controls(u, labels, when) -> np.ndarray:
    """Validate one step's control inputs: real numbers, one per control, finite, |u| ≤ MAX_PITCH.

    ``when()`` gives the time for an error message (evaluated only on error: this runs every step).
    """
    if isinstance(u, np.ndarray) and u.dtype.kind == "f":
        arr = u.reshape(-1)
    else:
        vals = list(u) if isinstance(u, (list, tuple, np.ndarray)) else [u]
        if any(isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)) for v in vals):
            raise TypeError(f"inputs {labels} must be numbers (pitch in rad), got {u!r}")
        arr = np.asarray(vals, dtype=float)
    if arr.size != len(labels):  # no broadcasting: one value per control (θ_U, θ_L)
        raise ValueError(f"expected {len(labels)} inputs {labels}, got {arr.size}")
    for v in arr.tolist():  # a few scalars: cheaper than array reductions
        if not -MAX_PITCH <= v <= MAX_PITCH:  # also False for NaN
            if not math.isfinite(v):
                raise ValueError(f"non-finite input {arr} at t = {when():.6g}")
            raise ValueError(f"input {arr} at t = {when():.6g} is beyond ±{MAX_PITCH:g} (pitch in rad)")
    return arr


def _out_buffer(out, ny: int) -> np.ndarray:
    """Check a caller's output array before the compiled step writes into it: a writable,
    C-contiguous float64 ``numpy.ndarray`` of shape ``(ny,)`` (the kernel writes ``ny`` values
    with no bounds check, so anything else is refused here, never passed on)."""
    if not isinstance(out, np.ndarray):
        raise TypeError(f"out must be a numpy array of float64, shape ({ny},); got {type(out).__name__}")
    if out.dtype != np.float64:
        raise TypeError(f"out must have dtype float64, got {out.dtype} (shape ({ny},) needed)")
    if out.shape != (ny,):
        raise ValueError(f"out must have shape ({ny},) (one entry per output label), got {out.shape}")
    if not out.flags.c_contiguous:
        raise ValueError("out must be C-contiguous (a view with strides is not accepted; pass a plain array)")
    if not out.flags.writeable:
        raise ValueError("out is read-only; pass a writable array")
    return out


def default_outputs(system: DelaySystem) -> tuple[str, ...]:
    """The total disk velocities (``V_U``, ``V_L``, or ``V_F``, ``V_T``) and the flapping angles
    (``b_U``, ``b_L``; per blade for finite blades) if the model flaps."""
    names = tuple(n for n in system.outputs if n.startswith("V_") and len(n) == 3)
    names += tuple(n for n in system.state_labels if n.startswith("b_") and len(n) == 3)
    names += tuple(n for n in system.outputs if n.startswith("b_") and len(n) == 3)
    if not names:
        names = tuple(system.outputs)
    return names


@dataclass(frozen=True)
class StepperSnapshot:
    """A saved stepper state (see :meth:`Stepper.snapshot`).

    It can be restored on the stepper that took it or on any stepper built from the same
    system, dt, terminal value and outputs (e.g. to branch a simulation).
    """

    state: np.ndarray
    inputs: np.ndarray
    step_index: int
    started: bool
    u0: np.ndarray | None
    fingerprint: int


class Stepper:
    """One-step-per-call integration of ``system`` from rest with the ``fast`` scheme.

    Parameters
    ----------
    system : DelaySystem
        The model's linear delay system (``model.system()``).
    dt : float
        Step (nondimensional, Ωt): any ``dt ≤ d̄/4`` (the delay spans ``N ≥ 4`` whole steps and a
        fraction, :func:`~coaxflow.solvers.fast.step_grid`); with periodic coefficients (finite
        blades) ``dt`` must divide their period.
    terminal : "zero", "steady" or array (nc,)
        Terminal value δ_T of the co-states (§3.2.4): zero, the steady co-state of the constant
        input ``steady_input`` (eqs. 4.65-4.66), or given values.
    steady_input : array (p,), optional
        The trim input for ``terminal="steady"``.
    outputs : sequence of str, optional
        Output names of the system (``"V_U"``, ``"V_L"``, ``"F_U"``, ...) and/or state labels
        (``"b_U"``, ...); default :func:`default_outputs`.  Multi-row outputs (stations) are
        flattened; :attr:`labels` names every entry of the returned vector.
    kernel : "specialised", "generic" or None
        The compiled step: the kernel compiled for this model's sizes (``"specialised"``: about
        half the time per step at N = 10, after a one-off compilation of about 15 s per model
        size, cached on disk and announced by a :class:`~coaxflow.solvers._fast_specialise.KernelBuildWarning`;
        see :mod:`coaxflow.solvers._fast_specialise`), or one kernel for every model
        (``"generic"``: no compilation).  None (the default): ``$COAXFLOW_STEPPER_KERNEL`` if set,
        else ``"specialised"``.

    See Also
    --------
    coaxflow.fmu.build_fmu : the same stepper inside an FMI 2.0 co-simulation FMU.

    References
    ----------
    C. Seidel, dissertation (2020): eqs. 2.45 and 3.4 (the co-state window), §3.2.4 (terminal
    conditions), eqs. 4.65-4.66 (steady co-state).

    Examples
    --------
    A host loop: one call per step of size ``solver.dt``, the pitch (rad or the model's units)
    in, the outputs (:attr:`labels`) out.

    >>> from coaxflow.stepper import Stepper
    >>> st = Stepper.from_config({"model": {"kind": "poc-coaxial", "k": 1.0, "spacing": 0.5},
    ...                           "trim": {"mode": "pitch", "theta_U": 1.0, "theta_L": 1.0},
    ...                           "solver": {"dt": 0.05, "t_end": 2.0}})
    >>> st.labels
    ('V_U', 'V_L')
    >>> for _ in range(40):
    ...     y = st.step(st.trim_pitch)
    >>> round(st.t, 6), y.shape
    (2.0, (2,))
    """

    def __init__(self, system: DelaySystem, *, dt: float, terminal="zero", steady_input=None, outputs=None,
                 kernel: str | None = None):
        if kernel is not None and kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
        kernel = default_kernel() if kernel is None else kernel
        nc = system.n_costates
        if isinstance(terminal, str):
            if terminal == "zero":
                delta_T = np.zeros(nc)
            elif terminal == "steady":
                if steady_input is None:
                    raise ValueError("terminal='steady' needs steady_input (the trim input, one value per control input)")
                su = np.asarray(steady_input, dtype=float).reshape(-1)
                full = system.full_input(su) if su.size == len(system.controls) else su
                delta_T = operating_point(system, full, terminal="steady").terminal
            else:
                raise ValueError(f"terminal must be 'zero', 'steady' or an array of {nc} values, got {terminal!r}")
        else:
            delta_T = np.asarray(terminal, dtype=float)
            if delta_T.shape != (nc,):
                raise ValueError(f"terminal must have shape ({nc},), got {delta_T.shape}")
        names = default_outputs(system) if outputs is None else tuple(outputs)
        if isinstance(outputs, str):
            names = (outputs,)
        self.system = system
        self.plan = build_plan(system, dt, delta_T, names)
        self.kernel = kernel
        self._kern = kernel_for(self.plan, kernel)
        self.outputs = names
        self.labels: tuple[str, ...] = tuple(self.plan.labels)
        self.delta_T = delta_T
        p = system.n_inputs
        self._nctrl = len(system.controls)
        self._labels_in = system.controls
        self._S = self.plan.new_state()
        self._U = np.zeros((4, p))
        self._u = np.zeros(p)
        self._u[self._nctrl :] = system.fixed_values  # fixed inputs (e.g. the climb η), constant
        self._y = np.zeros(self.plan.ny)
        self._n = 0
        self._started = False
        self._u0: np.ndarray | None = None
        self._F, self._I = self.plan.F, self.plan.I
        self._fingerprint = hash((self.plan.F.tobytes(), self.plan.I.tobytes()))
        self.trim_pitch: np.ndarray | None = None

    @classmethod
    def from_config(cls, config, *, outputs=None, check_stability: bool = True, kernel: str | None = None) -> "Stepper":
        """A stepper built from a config (a :class:`~coaxflow.config.Config`, a mapping of tables
        or a TOML path): its model, ``solver.dt``, terminal condition, and the trimmed pitch as the
        initial steady input (``u(0⁺)`` and, for ``terminal = "steady"``, the steady co-state of the
        trim).  :attr:`trim_pitch` holds that pitch.  ``check_stability`` as in
        :func:`coaxflow.simulation.trim` (an unstable system warns once, here); ``kernel`` as in
        :class:`Stepper`."""
        from coaxflow.config import as_config
        from coaxflow.models import build_model
        from coaxflow.simulation import trim

        config = as_config(config)
        model = build_model(config)
        system = model.system()
        tr = trim(config, model=model, system=system, check_stability=check_stability)
        terminal = tr.steady.terminal if config.solver.terminal == "steady" else "zero"
        st = cls(system, dt=config.solver.dt, terminal=terminal, outputs=outputs, kernel=kernel)
        st.trim_pitch = np.asarray(tr.pitch, dtype=float).copy()
        st.reset(u0=st.trim_pitch)
        return st

    # ---- properties ---------------------------------------------------------------------------
    @property
    def dt(self) -> float:
        return self.plan.dt

    @property
    def n(self) -> int:
        """Number of steps taken since the start from rest."""
        return self._n

    @property
    def t(self) -> float:
        """Current time (nondimensional, Ωt)."""
        return self._n * self.plan.dt

    @property
    def x(self) -> np.ndarray:
        """Current states (copy), labelled by ``system.state_labels``."""
        return self.plan.state_at(self._S, self._n)

    @property
    def costate(self) -> np.ndarray:
        """Current delayed co-state ``c = δ(t − d̄ | t)`` (copy)."""
        return self.plan.costate_of(self._S)

    # ---- control ------------------------------------------------------------------------------
    def reset(self, u0=None) -> None:
        """Back to rest at ``t = 0``; ``u0`` is the input just after the start (default: the first step's)."""
        self._S[:] = 0.0
        self._U[:] = 0.0
        self._n = 0
        self._started = False
        self._u0 = None if u0 is None else self._as_input(u0).copy()

    def _as_input(self, u) -> np.ndarray:
        """The whole input vector from the control values ``u`` (numbers only, |u| ≤ 100)."""
        arr = _controls(u, self._labels_in, self._next_t)
        full = self._u.copy()
        full[: self._nctrl] = arr
        return full

    def _next_t(self) -> float:
        return self.t + self.dt

    def _begin(self, u: np.ndarray) -> None:
        self._kern.stepper_start(self.plan.F, self.plan.I, self._S, self._U, self._u0 if self._u0 is not None else u)
        self._started = True

    def step_into(self, u, out: np.ndarray) -> np.ndarray:
        """Advance one step with input sample ``u`` (at the new time); write the outputs into ``out``.

        ``out`` must be a writable, C-contiguous float64 array of shape ``(len(labels),)``
        (``TypeError`` for another type or dtype, ``ValueError`` for another shape, layout or a
        read-only array; checked before the compiled step runs, and the step is then not taken).
        """
        _out_buffer(out, self.plan.ny)
        uu = self._u
        uu[: self._nctrl] = _controls(u, self._labels_in, self._next_t)
        if not self._started:
            self._begin(uu)
        st = self._kern.stepper_step(self._F, self._I, self._S, self._U, self._n, uu, out)
        if st == BAD_INPUT:
            raise ValueError(f"non-finite input {uu} at t = {self.t + self.dt:.6g}")
        self._n += 1
        if st != OK:
            raise FloatingPointError(f"stepper: non-finite state or co-state at t = {self.t:.6g}; reset() to continue")
        return out

    def step(self, *u) -> np.ndarray:
        """Advance one step: ``step(theta_U, theta_L)`` (or ``step(u_array)``); return the outputs.

        The returned array is new (entries named by :attr:`labels`); use :meth:`step_into` to
        avoid even that allocation.
        """
        if len(u) == 1:
            u = u[0]
        self.step_into(u, self._y)
        return self._y.copy()

    def run(self, u_seq) -> np.ndarray:
        """Advance ``len(u_seq)`` steps in one compiled loop; return the outputs, shape (steps, ny)."""
        raw = np.asarray(u_seq)
        if raw.dtype.kind not in "fiu" or raw.dtype == bool:
            raise TypeError(f"u_seq must hold numbers (pitch in rad), got dtype {raw.dtype}")
        useq = np.ascontiguousarray(raw, dtype=float)
        if useq.ndim == 1 and self._nctrl == 1:
            useq = useq[:, None]
        if useq.ndim != 2 or useq.shape[1] != self._nctrl:
            raise ValueError(f"u_seq must have shape (steps, {self._nctrl}) for {self.system.controls}, got {useq.shape}")
        if not np.all(np.isfinite(useq)) or np.abs(useq).max(initial=0.0) > MAX_PITCH:
            raise ValueError(f"u_seq: inputs must be finite and within ±{MAX_PITCH:g}")
        if self._nctrl < self._u.size:
            useq = np.hstack([useq, np.tile(self._u[self._nctrl :], (useq.shape[0], 1))])
        Y = np.empty((useq.shape[0], self.plan.ny))
        if useq.shape[0] == 0:
            return Y
        if not self._started:
            self._begin(useq[0])
        done = self._kern.stepper_run(self.plan.F, self.plan.I, self._S, self._U, self._n, useq, Y)
        self._n += done + (1 if done < useq.shape[0] else 0)
        if done < useq.shape[0]:
            raise FloatingPointError(f"stepper: non-finite state or co-state at t = {self.t:.6g}; reset() to continue")
        return Y

    def snapshot(self) -> StepperSnapshot:
        """Save the complete state (ring buffers included); :meth:`restore` returns to it exactly."""
        return StepperSnapshot(
            state=self._S.copy(), inputs=self._U.copy(), step_index=self._n, started=self._started,
            u0=None if self._u0 is None else self._u0.copy(), fingerprint=self._fingerprint,
        )  # fmt: skip

    def restore(self, snap: StepperSnapshot) -> None:
        """Return to a state saved by :meth:`snapshot` of this stepper."""
        if not isinstance(snap, StepperSnapshot):
            raise TypeError(f"expected a StepperSnapshot, got {type(snap).__name__}")
        if snap.fingerprint != self._fingerprint or snap.state.shape != self._S.shape:
            raise ValueError("snapshot was taken on a stepper with a different system, dt or terminal value")
        if not (np.all(np.isfinite(snap.state)) and np.all(np.isfinite(snap.inputs))):
            raise ValueError("snapshot holds non-finite values; it cannot be restored")
        if not (isinstance(snap.step_index, int) and snap.step_index >= 0):
            raise ValueError(f"snapshot step index must be a non-negative integer, got {snap.step_index!r}")
        if np.shape(snap.inputs) != self._U.shape:
            raise ValueError(f"snapshot inputs must have shape {self._U.shape}, got {np.shape(snap.inputs)}")
        u0 = None
        if snap.u0 is not None:
            u0 = np.array(snap.u0, dtype=float).reshape(-1)
            if u0.shape != self._u.shape or not np.all(np.isfinite(u0)):
                raise ValueError(f"snapshot u0 must hold {self._u.size} finite values, got {snap.u0!r}")
        self._S[:] = snap.state
        self._U[:] = snap.inputs
        self._n = snap.step_index
        self._started = snap.started
        self._u0 = u0

    def __repr__(self) -> str:
        return f"Stepper(n_states={self.plan.n}, dt={self.dt:g}, N={self.plan.N}, t={self.t:g}, outputs={self.outputs})"
