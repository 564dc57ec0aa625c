"""An FMI 2.0 co-simulation FMU around the real-time stepper (:class:`coaxflow.stepper.Stepper`).

``build_fmu(config, out)`` writes ``out`` (a ``.fmu`` archive built with pythonfmu) whose slave
is :class:`RotorSlave`:

* inputs ``theta_U`` (and ``theta_L``): the collective pitch of each rotor (rad; the proof of
  concept's scaled pitch units), held constant over each communication step; fixed inputs of
  the model (the climb η of the finite-blade model) are parameters (``model.climb``), not inputs;
* outputs: the disk velocities at the config's ``[output]`` stations, ``V_U[i]``/``V_L[i]`` for
  station ``i`` (1-based, ``r`` varying slowest; the description names ``r`` and ``ψ``; a single
  row for the proof of concept: ``V_U``, ``V_L``), per ΩR, and the flapping angles ``b_U``,
  ``b_L`` (rad) when the model flaps — per blade for finite blades, ``b_U[q]``, ``b_L[q]``
  (q = 1 … Q, the blade at azimuth ±(t + 2π(q−1)/Q), eqs. 5.10-5.11);
* parameters, named like the config keys (``model.spacing``, ``model.k``, ``trim.C_T``,
  ``solver.dt``, ``solver.terminal``, ...), FMI variability ``fixed``: the host sets them after
  instantiation, before the end of initialization (each one changes the system matrices and the
  delay, so a change in mid-run would invalidate the stored history); every value is validated
  by the config's own rules, so a bad value fails at once, with a message naming it;
* calculated parameters ``theta_U_trim`` (, ``theta_L_trim``): the trimmed pitch of the
  parameters (App. D), the operating point a host will usually hold the inputs at.

Time is nondimensional ``Ωt``: the host's communication step ``H`` is a span of ``Ωt``, any
positive one.  The model advances on a fixed grid of sub-steps ``h ≤ solver.dt`` chosen at the
first communication step: ``h = H/m`` for the fewest ``m`` the stepper accepts
(:func:`substeps`; :func:`coaxflow.solvers.fast.step_grid` decides: any ``h ≤ d̄/4``, and for
periodic coefficients (finite blades) ``h`` must divide their period ``T = 2π/Q``), or, when
no split of ``H`` is accepted (e.g. ``H`` not a rational multiple of ``T``), the largest
``h ≤ solver.dt`` that divides ``T`` (:func:`grid_step`).  A communication point that falls
between two grid nodes (a partial last sub-step, e.g. fmpy's last step shortened to land on
the stop time) is answered by linear interpolation between the node before it and the node
after it, the latter computed ahead with the input held and then discarded: the model itself
stays on its grid, so any sequence of communication steps is accepted and none drifts.  At most
:data:`MAX_SUBSTEPS` sub-steps per communication step.  The model starts from rest at the start
time (§3.2.4), where the blade azimuths are those of the model's ``t = 0``.

The model description has a ``DefaultExperiment`` (start 0, stop ``solver.t_end``, step the grid
step of ``solver.dt``) and a unit on every real variable (``rad`` for pitch and flapping
angles, ``1`` for the nondimensional velocities, times and ratios, ``1/rad`` for the lift-curve
slope).

Errors: no exception ever reaches pythonfmu's C++ layer.  pythonfmu 0.7 releases its references
to the slave, its class and its log queue when a slave method raises, and releases them again in
``fmi2FreeInstance``: a failed call followed by ``fmi2FreeInstance`` corrupts the heap (measured:
a segmentation fault or "corrupted double-linked list" at the next instantiation or at exit in
3 of 6 runs of two failed steps, each freed, then a passing ``simulate_fmu``).  Every slave method
is therefore wrapped (:func:`_guarded`): an error is logged at status ``error`` and the instance
is marked failed; the call returns normally, and every later ``fmi2DoStep`` returns
``fmi2Discard`` with ``fmi2Terminated`` (fmpy's ``simulate_fmu`` then ends the run at the last
good communication point; the message is in the log with ``debug_logging=True``).  A bad
parameter value is so reported at the first ``fmi2DoStep`` after initialization; a refused
communication step (not positive and finite, more than :data:`MAX_SUBSTEPS` sub-steps, a
rollback) or a non-finite state ends the run at that step.

The FMU contains pythonfmu's Python part and the configuration, not coaxflow: the host process
must provide a Python interpreter in which ``coaxflow`` (with numpy, scipy, numba, pydantic) is
importable — see ``docs/analysis.md`` §5.
"""

from __future__ import annotations

import functools
import json
import math
import re
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
from pythonfmu.enums import Fmi2Status
from pythonfmu.fmi2slave import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String

from coaxflow.solvers import StepSizeError
from coaxflow.solvers.fast import step_grid

__all__ = ["RotorSlave", "build_fmu", "CONFIG_RESOURCE", "fmu_parameters", "grid_step", "substeps", "MAX_SUBSTEPS"]

#: File name of the embedded configuration in the FMU's ``resources`` folder.
CONFIG_RESOURCE = "coaxflow_config.json"

#: Most sub-steps one communication step may take (a longer step is refused, naming it).
MAX_SUBSTEPS = 10_000_000
#: Sub-steps advanced per compiled call within one communication step (bounds the memory).
_CHUNK = 4096

#: Config keys that become FMU parameters (when present and not None), by table.
_PARAMETER_KEYS = {
    "model": ("k", "h", "lambda", "states", "harmonics", "sigma", "lift_slope", "freestream", "climb", "advance_ratio",
              "spacing", "lock_number", "p_squared"),
    "trim": ("total_lift", "C_T", "theta_U", "theta_L"),
    "solver": ("dt", "terminal"),
}

_DESCRIPTIONS = {
    "model.k": "inflow feedback k (proof of concept)",
    "model.h": "cross feedback h (proof of concept)",
    "model.lambda": "lambda = D/M (per unit Omega t)",
    "model.states": "inflow states per rotor N (finite blades: per harmonic)",
    "model.harmonics": "highest inflow harmonic M (finite blades)",
    "model.climb": "climb (or wind) speed eta through the disks (per Omega R), a fixed input (finite blades)",
    "model.advance_ratio": "advance ratio mu (per Omega R; finite blades, no wake skew)",
    "model.sigma": "solidity sigma",
    "model.lift_slope": "lift-curve slope a (per rad)",
    "model.freestream": "flow parameter v (per Omega R); delay = spacing / v",
    "model.spacing": "rotor spacing d (rotor radii)",
    "model.lock_number": "Lock number gamma",
    "model.p_squared": "flapping frequency squared p^2 (per rev^2)",
    "trim.total_lift": "total lift of the proof of concept (load sharing)",
    "trim.C_T": "thrust coefficient of each rotor (load sharing)",
    "trim.theta_U": "upper-rotor pitch of the operating point (trim mode 'pitch')",
    "trim.theta_L": "lower-rotor pitch of the operating point (trim mode 'pitch')",
    "solver.dt": "largest internal sub-step (Omega t); each communication step is split into equal sub-steps",
    "solver.terminal": "co-state terminal condition: 'zero' or 'steady' (steady co-state of the trimmed pitch)",
}


#: Units of the FMU's real parameters (FMI 2.0 ``unit``); the others are nondimensional ("1").
_UNITS = {"model.lift_slope": "1/rad", "trim.theta_U": "rad", "trim.theta_L": "rad"}
#: The unit definitions the model description declares (name → SI base-unit exponents).
_UNIT_DEFINITIONS = {"1": {}, "rad": {"rad": "1"}, "1/rad": {"rad": "-1"}}

def _guarded(method, fallback=None):
    """Wrap a slave method that pythonfmu calls from C++ so that no exception reaches it (module
    docstring): an error is logged at status ``error``, the instance is marked failed (its
    ``do_step`` answers ``False`` from then on) and the call returns ``False``, or for a getter
    ``[fallback] * len(vrs)`` (pythonfmu reads one value per reference from the list)."""

    @functools.wraps(method)
    def call(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - every error is reported to the host, none is raised
            msg = str(exc) or type(exc).__name__
            if getattr(self, "_failure", None) is None:
                self._failure = msg
            self.log(msg, Fmi2Status.error)
            return False if fallback is None else [fallback] * len(args[0])

    return call


def fmu_parameters(data: dict) -> dict[str, object]:
    """The FMU parameters (``"table.key" → value``) of a config mapping (``model_dump(by_alias=True)``)."""
    out: dict[str, object] = {}
    for table, keys in _PARAMETER_KEYS.items():
        for key in keys:
            val = data.get(table, {}).get(key)
            if table == "trim" and key == "total_lift" and val is None and data["model"]["kind"].startswith("poc"):
                if data["trim"].get("mode", "load-sharing") == "load-sharing":
                    val = 1.0  # the proof of concept's default total lift (§3.3)
            if val is not None:
                out[f"{table}.{key}"] = val
    return out


def _allowed_step(delay: float, h: float, period: float | None = None) -> bool:
    """Whether the stepper accepts the step ``h`` for delay ``d̄`` (the ``fast`` rule,
    :func:`~coaxflow.solvers.fast.step_grid`: any ``h ≤ d̄/4``; with periodic coefficients ``h``
    must also divide their period)."""
    try:
        step_grid(delay, h, period)
    except StepSizeError:
        return False
    return True


def substeps(step: float, max_dt: float, delay: float, *, period: float | None = None, max_window: int = 100_000) -> int:
    """Number ``m`` of equal sub-steps of a communication ``step`` (Ωt): the smallest with
    ``step/m ≤ max_dt`` that the stepper accepts (for periodic coefficients of period ``period``:
    a sub-step that divides it, so the step must be a rational multiple of the period), trying
    up to 16× the fewest (and at most ``max_window`` sub-steps per delay).  Raises ``ValueError``
    naming the communication step.

    Parameters
    ----------
    step : float
        The host's communication step (Ωt), > 0.
    max_dt : float
        The largest sub-step (``solver.dt``, Ωt).
    delay : float
        The co-state window d̄ (Ωt); a sub-step must be at most d̄/4.
    period : float, optional
        Period of periodic coefficients (finite blades, Ωt).
    max_window : int
        Most sub-steps per delay.

    Returns
    -------
    int

    Examples
    --------
    >>> substeps(0.1, 0.05, 1.0)
    2
    >>> substeps(0.1, 0.5, 0.2)  # the delay 0.2 allows sub-steps of at most 0.05
    2
    """
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"communication step: must be positive and finite, got {step}")
    m0 = max(1, math.ceil(step / max_dt * (1.0 - 1e-12)))
    for m in range(m0, 16 * m0 + 64):
        h = step / m
        if delay / h > max_window:
            break
        if _allowed_step(delay, h, period):
            return m
    if period is not None:
        P = max(1, math.ceil(period / max_dt * (1.0 - 1e-12)))
        raise ValueError(
            f"communication step {step:g}: no split into m ≥ {m0} equal sub-steps (each ≤ solver.dt = {max_dt:g}) "
            f"divides the period of the periodic coefficients, T = {period:.10g}; use a whole multiple of T/P "
            f"(e.g. of {period / P:.10g} = T/{P})"
        )
    raise ValueError(
        f"communication step {step:g}: no split into m ≥ {m0} equal sub-steps (each ≤ solver.dt = {max_dt:g}) gives "
        f"a sub-step the stepper accepts (at most d̄/4 = {delay / 4:.6g} for the delay d̄ = {delay:g}, and at most "
        f"{max_window:,} sub-steps per delay); use e.g. a communication step of {delay / max(4, math.ceil(delay / max_dt)):.6g}"
    )


def grid_step(step: float, max_dt: float, delay: float, *, period: float | None = None) -> float:
    """The sub-step ``h`` of the model's grid for a first communication step ``step`` (Ωt): ``step/m``
    with ``m`` from :func:`substeps` when it finds one, else the largest ``h ≤ max_dt`` the stepper
    accepts with no relation to ``step`` (for periodic coefficients ``T/⌈T/max_dt⌉``, which divides
    the period ``T``; otherwise ``max_dt``).  Raises ``ValueError`` naming the step if none is accepted."""
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"communication step {step}: must be positive and finite")
    try:
        return step / substeps(step, max_dt, delay, period=period)
    except ValueError as exc:
        h = max_dt if period is None else period / max(1, math.ceil(period / max_dt * (1.0 - 1e-12)))
        if not _allowed_step(delay, h, period):
            raise exc from None
        return h


class RotorSlave(Fmi2Slave):
    """The co-simulation slave: one coaxflow model driven by the host's pitch inputs.

    Reads the configuration from ``resources/coaxflow_config.json``; builds the model and the
    stepper at the end of initialization (parameters validated there, errors name the key) and
    at the first step (the sub-step follows the communication step).
    """

    description = "coaxflow: coupled finite-state inflow and flapping of two rotors on one axis (Seidel 2020)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        res = Path(self.resources) if self.resources else Path(__file__).parent
        meta = json.loads((res / CONFIG_RESOURCE).read_text(encoding="utf-8"))
        self._data = meta["config"]
        self._layout = meta["layout"]
        self.author = "coaxflow"
        self.version = meta.get("coaxflow_version")
        self._params = fmu_parameters(self._data)
        self._u = {name: float(v) for name, v in self._layout["inputs"].items()}
        self._trim = dict(self._layout["inputs"])
        self._y = np.zeros(len(self._layout["outputs"]))
        self._stepper = None
        self._system = None
        self._config = None
        self._ready = False
        self._h = None
        self._t0 = 0.0
        self._failure: str | None = None  # the first error reported to the host (module docstring)
        self._t = 0.0  # host time since the start (the sum of the communication steps taken)
        self._node_y = self._y.copy()  # the outputs at the model's last grid node
        for name, value in self._params.items():
            self._register_parameter(name, value)
        for name in self._layout["inputs"]:
            self.register_variable(
                Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                     description=f"collective pitch {name} (rad)", start=float(self._u[name]),
                     getter=lambda n=name: self._u[n], setter=lambda v, n=name: self._set_input(n, v))
            )
        for i, (name, desc) in enumerate(zip(self._layout["outputs"], self._layout["output_descriptions"])):
            self.register_variable(
                Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                     description=desc, getter=lambda i=i: float(self._output(i)))
            )
        for name in self._layout["inputs"]:
            self.register_variable(
                Real(f"{name}_trim", causality=Fmi2Causality.calculatedParameter, variability=Fmi2Variability.fixed,
                     description=f"trimmed pitch {name} of the parameters (rad; App. D)",
                     getter=lambda n=name: float(self._trim[n]))
            )

    # the methods pythonfmu calls from C++ (module docstring: an exception must not double-free)
    enter_initialization_mode = _guarded(Fmi2Slave.enter_initialization_mode)
    terminate = _guarded(Fmi2Slave.terminate)
    get_integer = _guarded(Fmi2Slave.get_integer, 0)
    get_real = _guarded(Fmi2Slave.get_real, 0.0)
    get_boolean = _guarded(Fmi2Slave.get_boolean, False)
    get_string = _guarded(Fmi2Slave.get_string, "")
    set_integer = _guarded(Fmi2Slave.set_integer)
    set_real = _guarded(Fmi2Slave.set_real)
    set_boolean = _guarded(Fmi2Slave.set_boolean)
    set_string = _guarded(Fmi2Slave.set_string)

    # -- variables ---------------------------------------------------------------------------
    def _register_parameter(self, name: str, value) -> None:
        kw = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                  description=_DESCRIPTIONS.get(name, name), start=value)
        get = lambda n=name: self._params[n]  # noqa: E731
        put = lambda v, n=name: self._set_parameter(n, v)  # noqa: E731
        if isinstance(value, str):
            var = String(name, getter=get, setter=put, **kw)
        elif isinstance(value, int) and not isinstance(value, bool):
            var = Integer(name, getter=get, setter=put, **kw)
        else:
            var = Real(name, getter=get, setter=put, **kw)
        self.register_variable(var)

    def _set_parameter(self, name: str, value) -> None:
        if self._ready:
            raise ValueError(f"{name}: parameters are fixed after initialization")
        self._params[name] = value
        err = self._check(only=name)
        if err is not None:
            raise ValueError(err)

    def _set_input(self, name: str, value: float) -> None:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{name}: input must be finite, got {value}")
        self._u[name] = value

    def _configured(self) -> dict:
        data = json.loads(json.dumps(self._data))
        for key, val in self._params.items():
            table, k = key.split(".", 1)
            data[table][k] = val
        return data

    def _check(self, only: str | None = None) -> str | None:
        """The config error of the current parameters (for ``only``: just an error naming it)."""
        from coaxflow.config import ConfigError, parse_config

        try:
            self._config = parse_config(self._configured())
        except ConfigError as err:
            msg = str(err)
            if only is None or msg.startswith(only + ":"):
                return f"parameter {msg}"
            return None
        return None

    # -- FMI ---------------------------------------------------------------------------------
    @_guarded
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t0 = float(start_time or 0.0)

    @_guarded
    def exit_initialization_mode(self):
        import warnings

        from coaxflow import __version__
        from coaxflow.models import build_model
        from coaxflow.simulation import trim as trim_config

        err = self._check()
        if err is not None:
            raise ValueError(err)
        if self.version and self.version != __version__:
            self.log(f"FMU built with coaxflow {self.version}, running with {__version__}", Fmi2Status.warning)
        cfg = self._config
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            model = build_model(cfg)
            system = model.system()
            try:
                tr = trim_config(cfg, model=model, system=system)
            except (ValueError, np.linalg.LinAlgError) as exc:
                raise ValueError(f"parameter trim: the operating point cannot be trimmed ({exc})") from None
        for w in caught:  # e.g. an unstable system, edgewise flow without wake skew
            self.log(f"{type(w.message).__name__}: {w.message}", Fmi2Status.warning)
        self._system = system
        self._pitch = np.asarray(tr.pitch, dtype=float)
        for name, value in zip(self._layout["inputs"], self._pitch):
            self._trim[name] = float(value)
        # δ_T: zero, or the steady co-state of the trim (its periodic steady state for finite blades)
        self._delta_T = np.asarray(tr.steady.terminal, dtype=float) if cfg.solver.terminal == "steady" else np.zeros(system.n_costates)
        self._ready = True

    def _output(self, i: int) -> float:
        if self._stepper is None:
            return float(self._initial_outputs()[i]) if self._ready else 0.0
        return float(self._y[i])

    def _initial_outputs(self) -> np.ndarray:
        """Outputs at the start from rest: ``x = x(t−d̄) = 0``, ``c = e^{−Λd̄} δ_T`` (eq. 3.35 with no
        load history), the inputs as set (and the fixed ones, e.g. the climb), at the model's t = 0."""
        s = self._system
        c0 = s.window.decay(s.delay) @ self._delta_T
        u = s.full_input([self._u[n] for n in self._layout["inputs"]])
        z = np.zeros((1, s.n_states))
        out = []
        for name in self._layout["names"]:
            if name in s.outputs:
                out.append(s.evaluate_output(name, z, z, c0[None], self._delta_T, u[None], t=np.zeros(1))[0])
            else:  # a state (flapping angle of the constant-coefficient models): at rest
                out.append(np.zeros(1))
        return np.concatenate(out)

    def _build_stepper(self, step: float) -> None:
        from coaxflow.stepper import Stepper

        cfg = self._config
        h = grid_step(step, float(cfg.solver.dt), float(self._system.delay), period=self._system.dynamics_period)
        try:
            self._stepper = Stepper(self._system, dt=h, terminal=self._delta_T, outputs=tuple(self._layout["names"]))
        except ValueError as exc:
            raise ValueError(f"communication step {step:g} with the sub-step dt = {h:g}: {exc}") from None
        self._stepper.reset(u0=np.array([self._u[n] for n in self._layout["inputs"]]))
        self._h = self._stepper.dt
        if self._stepper.plan.ny != self._y.size:
            raise ValueError(f"internal: the stepper has {self._stepper.plan.ny} outputs, the FMU {self._y.size}")
        self._node_y = self._initial_outputs()

    def _advance(self, u: np.ndarray, k: int) -> None:
        """``k`` grid steps with the input ``u`` held, in chunks of at most :data:`_CHUNK` (bounded memory)."""
        done = 0
        while done < k:
            chunk = min(_CHUNK, k - done)
            self._node_y[:] = self._stepper.run(np.tile(u, (chunk, 1)))[-1]
            done += chunk

    @_guarded
    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._failure is not None:
            raise ValueError(f"the instance failed earlier ({self._failure}); it takes no more steps")
        if not self._ready:
            raise ValueError("do_step before the end of initialization")
        H = float(step_size)
        if not (math.isfinite(H) and H > 0):
            raise ValueError(f"communication step {step_size}: must be positive and finite")
        if H / float(self._config.solver.dt) > MAX_SUBSTEPS:
            raise ValueError(f"communication step {H:g}: more than {MAX_SUBSTEPS:,} sub-steps of at most solver.dt = "
                             f"{float(self._config.solver.dt):g}; at most {MAX_SUBSTEPS:,} are taken per communication step")
        if self._stepper is None:
            self._build_stepper(H)
        st, h = self._stepper, self._h
        if not math.isclose(current_time, self._t0 + self._t, rel_tol=1e-9, abs_tol=1e-9 * max(1.0, h)):
            raise ValueError(f"communication point t = {current_time:g} but the model is at t = {self._t0 + self._t:g} (no rollback)")
        target = (self._t + H) / h  # the new communication point, in grid steps from the start
        on_grid = abs(target - round(target)) <= 1e-8 * max(1.0, target)
        last = round(target) if on_grid else math.floor(target)
        k = max(0, last - st.n)
        if k > MAX_SUBSTEPS:
            raise ValueError(f"communication step {H:g}: {k:,} sub-steps of {h:g}; at most {MAX_SUBSTEPS:,} are taken per communication step")
        u = np.array([self._u[n] for n in self._layout["inputs"]], dtype=float)
        self._advance(u, k)
        if on_grid:
            self._y[:] = self._node_y
        else:  # a partial last sub-step: interpolate towards the next node, computed ahead and discarded
            snap = st.snapshot()
            ahead = st.step(u)
            st.restore(snap)
            w = target - st.n
            self._y[:] = (1.0 - w) * self._node_y + w * ahead
        self._t += H
        return True


# ---------------------------------------------------------------------------------------------
# building the archive
# ---------------------------------------------------------------------------------------------

_SCRIPT = '''"""FMU slave generated by `coaxflow fmu`: the model is coaxflow.fmu.RotorSlave with the
configuration in resources/{resource}."""

from coaxflow.fmu import RotorSlave

# pythonfmu 0.7's loader releases one reference to this module's namespace per instantiation
# that it never took (findClass: Py_DECREF of the borrowed PyModule_GetDict); hold spare
# references so that many instantiations in one process stay safe.
_NAMESPACE_REFS = [globals()] * 100_000


class {name}(RotorSlave):
    """coaxflow rotor model (configuration: {resource})."""
'''


def _layout(config) -> dict:
    """Inputs (with trimmed start values), output names/descriptions of the FMU for ``config``."""
    from coaxflow.models import build_model
    from coaxflow.simulation import trim as trim_config
    from coaxflow.stepper import default_outputs

    system = build_model(config).system()
    tr = trim_config(config)
    names = default_outputs(system)
    outputs, descs = [], []
    for name in names:
        if name in system.outputs:
            coords = system.output_coords.get(name, ())
            rows = system.outputs[name].C.shape[0]
            blade = name.startswith("b_")
            if rows == 1:
                outputs.append(name)
                descs.append(f"{name}: flapping angle (rad)" if blade else f"{name}: velocity per Omega R")
            else:
                for i, c in enumerate(coords):
                    outputs.append(f"{name}[{i + 1}]")
                    descs.append(f"{name} of blade {c}: flapping angle (rad)" if blade
                                 else f"{name} at {c.replace('psi=', 'psi_deg=')} (per Omega R)")
        else:
            outputs.append(name)
            descs.append(f"{name}: flapping angle (rad)")
    dt = float(config.solver.dt)
    return {
        "inputs": {lab: float(p) for lab, p in zip(system.controls, tr.pitch)},
        "experiment": {"startTime": 0.0, "stopTime": float(config.solver.t_end),
                       "stepSize": grid_step(dt, dt, float(system.delay), period=system.dynamics_period)},
        "names": list(names),
        "outputs": outputs,
        "output_descriptions": descs,
    }


def _model_name(text: str) -> str:
    """The model name made from ``text`` (``name=`` or the file's stem): a Python identifier of at
    most :data:`~coaxflow.paths.NAME_LIMIT` characters, since it names the slave's class and,
    as a path component, the script and the archive built in the private directory."""
    from coaxflow.paths import NAME_LIMIT

    name = re.sub(r"\W", "_", str(text))[:NAME_LIMIT] or "coaxflow_rotor"
    if not re.match(r"[A-Za-z_]", name[0]):
        name = "fmu_" + name[: NAME_LIMIT - 4]
    return name


def _unit(name: str, causality: str) -> str:
    """The unit of a real variable of the FMU (module docstring)."""
    if causality in ("input", "calculatedParameter") or name.startswith("b_"):
        return "rad"  # pitch, trimmed pitch, flapping angles
    if causality == "parameter":
        return _UNITS.get(name, "1")
    return "1"  # velocities per ΩR


def _finish_description(xml: bytes, experiment: dict) -> bytes:
    """What pythonfmu leaves out of the model description: the unit definitions and a unit on every
    real variable, the ``DefaultExperiment``, and the initial unknowns (FMI 2.0 §2.2.8 requires
    every output with initial 'calculated' and every calculated parameter among them)."""
    root = ET.fromstring(xml)
    children = list(root)
    units = ET.Element("UnitDefinitions")
    for uname, base in _UNIT_DEFINITIONS.items():
        ET.SubElement(ET.SubElement(units, "Unit", name=uname), "BaseUnit", **base)
    root.insert(children.index(root.find("CoSimulation")) + 1, units)
    if root.find("DefaultExperiment") is None:
        exp = ET.Element("DefaultExperiment", {k: repr(float(v)) for k, v in experiment.items()})
        root.insert(list(root).index(root.find("ModelVariables")), exp)
    variables = root.find("ModelVariables")
    idx = []
    for i, v in enumerate(variables.findall("ScalarVariable"), start=1):
        real = v.find("Real")
        if real is not None:
            real.set("unit", _unit(v.get("name"), v.get("causality")))
        if v.get("causality") in ("output", "calculatedParameter") and v.get("initial") in (None, "calculated", "approx"):
            idx.append(i)
    structure = root.find("ModelStructure")
    if idx and structure.find("InitialUnknowns") is None:
        iu = ET.SubElement(structure, "InitialUnknowns")
        for i in idx:
            ET.SubElement(iu, "Unknown", index=str(i))
    ET.indent(root, space="\t")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")


def build_fmu(config, out, *, name: str | None = None) -> Path:
    """Write the FMI 2.0 co-simulation FMU of ``config`` to ``out`` (``.fmu``) and return its path.

    The archive holds the slave script, the configuration and layout as JSON, pythonfmu's
    Python part and its binary; the host needs Python with coaxflow installed (module doc).
    ``name`` (default: the stem of ``out``) becomes the model name with every character that is
    not a letter, digit or ``_`` replaced by ``_`` (at most 80 characters).

    Parameters
    ----------
    config : Config
        A validated configuration (:func:`coaxflow.config.parse_config`); its ``solver.dt`` is the
        largest sub-step (Ωt) of a communication step (:func:`substeps`).
    out : str or Path
        The FMU file to write.
    name : str, optional
        The FMI model name.

    Returns
    -------
    Path
        ``out``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from coaxflow import parse_config
    >>> cfg = parse_config({"model": {"kind": "poc-single", "k": 1.0}, "trim": {"mode": "pitch", "theta_U": 1.0}})
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = build_fmu(cfg, pathlib.Path(tmp) / "rotor.fmu")
    ...     print(path.name, path.stat().st_size > 0)
    rotor.fmu True
    """
    from pythonfmu import FmuBuilder

    from coaxflow import __version__
    from coaxflow.paths import atomic_path, private_directory

    out = Path(out)
    name = _model_name(name or out.stem)
    layout = _layout(config)
    meta = {"config": config.model_dump(by_alias=True, mode="json"), "layout": layout, "coaxflow_version": __version__}
    with private_directory(prefix="coaxflow_fmu_") as tmp:
        src = tmp / "src"
        src.mkdir()
        script = src / f"{name.lower()}_slave.py"
        script.write_text(_SCRIPT.format(name=name, resource=CONFIG_RESOURCE), encoding="utf-8")
        res = src / CONFIG_RESOURCE
        res.write_text(json.dumps(meta, indent=1), encoding="utf-8")
        try:
            built = FmuBuilder.build_FMU(script, dest=tmp / f"{name}.fmu", project_files=[res])
        finally:  # the builder leaves the script's folder on sys.path and the module imported
            while str(src) in sys.path:
                sys.path.remove(str(src))
            sys.modules.pop(script.stem, None)
        with zipfile.ZipFile(built) as zin, atomic_path(out) as target:
            with zipfile.ZipFile(target, "w", compression=zipfile.ZIP_DEFLATED) as zout:
                for item in zin.infolist():
                    data = zin.read(item.filename)
                    if item.filename == "modelDescription.xml":
                        data = _finish_description(data, layout["experiment"])
                    zout.writestr(item, data)
    return out
