r"""Frequency response of a constant-coefficient delay system (docs/analysis.md §1.3, eq. 1.9).

.. math::

    T(s) = [C + C_d e^{-s\bar d} + E_c W(s) K G]\,\Delta(s)^{-1}\,[B + E W(s) K H] + D + E_c W(s) K H

at ``s = iω``: gain and phase from a pitch input to an output's rows (velocities per ΩR at
stations, loads, states).  Periodic systems have no transfer function and are refused.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from coaxflow.analysis.base import AnalysisError, AnalysisInputError, ComplexResponse, system_of
from coaxflow.analysis.characteristic import Characteristic, OutputRows
from coaxflow.system import DelaySystem

__all__ = [
    "FrequencyResponse", "frequency_response", "harmonic_response", "transfer_function", "parse_output_spec", "output_rows",
    "row_selection", "input_index",
]

_STATION = re.compile(r"^\s*(r|psi|psi_deg)\s*=\s*([-+0-9.eE]+)\s*$")


def parse_output_spec(spec: str) -> tuple[str, tuple[float, float] | None]:
    """``"V_L@r=0.7,psi=0"`` → ``("V_L", (0.7, 0.0))``; ``"V_L"`` → ``("V_L", None)``.

    ``psi`` (deg) defaults to 0 when only ``r`` is given.  Raises ``ValueError`` naming the part.
    """
    name, sep, rest = spec.partition("@")
    name = name.strip()
    if not name:
        raise ValueError(f"empty output name in {spec!r}")
    if not sep:
        return name, None
    vals: dict[str, float] = {}
    for part in rest.split(","):
        m = _STATION.match(part)
        if not m:
            raise ValueError(f"station {part.strip()!r} in {spec!r}: write r=<radius>,psi=<deg>")
        key = "psi" if m.group(1).startswith("psi") else "r"
        try:
            vals[key] = float(m.group(2))
        except ValueError:
            raise ValueError(f"station {part.strip()!r} in {spec!r}: not a number") from None
        if not math.isfinite(vals[key]):
            raise ValueError(f"station {part.strip()!r} in {spec!r}: not a finite number")
    if "r" not in vals:
        raise ValueError(f"station in {spec!r} needs r=<radius>")
    return name, (vals["r"], vals.get("psi", 0.0))


def _coord_station(label: str) -> tuple[float, float] | None:
    m = re.match(r"^r=([-+0-9.eE]+),psi=([-+0-9.eE]+)$", label)
    return (float(m.group(1)), float(m.group(2))) if m else None


def _same_station(a, b) -> bool:
    return math.isclose(a[0], b[0], abs_tol=1e-9) and math.isclose((a[1] - b[1] + 180.0) % 360.0 - 180.0, 0.0, abs_tol=1e-9)


def row_selection(system: DelaySystem, name: str, station) -> tuple[tuple[str, ...], np.ndarray]:
    """Labels and row indices of output (or state) ``name``, all rows or the one at ``station``."""
    if name in system.outputs:
        o = system.outputs[name]
        coords = tuple(system.output_coords.get(name, ())) or tuple(str(i) for i in range(o.C.shape[0]))
        rows = np.arange(o.C.shape[0])
        if station is not None:
            hits = [i for i, c in enumerate(coords) if (st := _coord_station(c)) is not None and _same_station(st, station)]
            if not hits:
                have = ", ".join(coords)
                raise AnalysisInputError(f"--output: output {name!r} has no station r={station[0]:g},psi={station[1]:g} (stations: {have})")
            rows = np.array(hits[:1])
        return tuple(coords[i] for i in rows), rows
    if name in system.state_labels:
        if station is not None:
            raise AnalysisInputError(f"--output: {name!r} is a state; it has no stations")
        return (name,), np.array([0])
    raise AnalysisInputError(
        f"--output: unknown output {name!r}; choose from {', '.join(sorted(system.outputs))} "
        f"or a state ({', '.join(system.state_labels)})"
    )


def output_rows(system: DelaySystem, name: str, station) -> OutputRows:
    n, p, nc = system.n_states, system.n_inputs, system.n_costates
    coords, rows = row_selection(system, name, station)
    if name in system.outputs:
        o = system.outputs[name]
        if any(f"{name}.{part}" in system.periodic for part in ("C", "C_delay", "E_costate", "E_terminal", "D")):
            raise AnalysisInputError(
                f"--output: {name!r} has periodic coefficients (e.g. a blade's flapping seen in the rotating frame); "
                "a frequency response needs a constant output map"
            )
        return OutputRows(name, coords, o.C[rows], o.C_delay[rows], o.E_costate[rows], o.D[rows])
    i = system.state_labels.index(name)
    C = np.zeros((1, n))
    C[0, i] = 1.0
    return OutputRows(name, coords, C, np.zeros((1, n)), np.zeros((1, nc)), np.zeros((1, p)))


def input_index(system: DelaySystem, name: str) -> int:
    labels = tuple(system.input_labels)
    if name not in labels:
        raise AnalysisInputError(f"--input: unknown input {name!r}; choose from {', '.join(labels)}")
    return labels.index(name)


def transfer_function(system: DelaySystem, s, *, input: str, output: str, station=None) -> np.ndarray:
    """``T(s)`` (complex, shape (len(s), rows)) from ``input`` to ``output`` (docs/analysis.md eq. 1.9)."""
    ch = Characteristic(system)
    rows = output_rows(system, output, station)
    j = input_index(system, input)
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    return np.array([ch.transfer(si, rows, j) for si in s])



@dataclass(frozen=True)
class FrequencyResponse(ComplexResponse):
    """Gain and phase of the exact transfer function ``T(iω)`` (docs/analysis.md eq. 1.9).

    ``response[k, i]`` is ``T(iω_k)`` for output row ``i`` (labelled ``coords[i]``): a pitch
    input ``θ̄ + a sin(ωt + φ)`` gives, once transients have decayed, the output
    ``ȳ + a |T| sin(ωt + φ + arg T)``.
    """

    input: str
    output: str
    coords: tuple[str, ...]
    freq: np.ndarray
    response: np.ndarray

    @property
    def phase_unwrapped_deg(self) -> np.ndarray:
        """Phase unwrapped along the frequencies in the order given (deg)."""
        return np.degrees(np.unwrap(np.angle(self.response), axis=0))

    def as_dict(self) -> dict:
        return {
            "input": self.input,
            "output": self.output,
            "freq": self.freq.tolist(),
            "rows": [
                {
                    "coord": c,
                    "gain": self.gain[:, i].tolist(),
                    "phase_deg": self.phase_deg[:, i].tolist(),
                    "real": self.response[:, i].real.tolist(),
                    "imag": self.response[:, i].imag.tolist(),
                }
                for i, c in enumerate(self.coords)
            ],
        }


def _refuse_periodic_response(system: DelaySystem, config) -> None:
    """Frequency responses are for constant coefficients only (issue 14): one line naming the kind.

    Only the finite-blade kind has periodic coefficients; its table names the harmonics and blades.
    """
    from coaxflow.models.finite import FiniteBladeModel

    if not system.is_periodic:
        return
    m = config.model if config is not None else None
    if isinstance(m, FiniteBladeModel):
        what = f"model.kind: '{m.kind}' with harmonics = {m.harmonics} (blades = {m.blades}) has periodic coefficients"
    else:
        what = f"model.kind: the system has periodic coefficients (period {system.dynamics_period:.6g})"
    raise AnalysisInputError(
        f"{what}; a frequency response needs constant coefficients (use harmonics = 0 for the axisymmetric "
        "model, or `coaxflow stability` for its Floquet multipliers)"
    )


def _with_station(config, station):
    """The config with ``[output]`` reduced to one station (for a station not on the grid)."""
    from coaxflow.config import parse_config

    data = config.model_dump(by_alias=True)
    data["output"]["r"] = [float(station[0])]
    data["output"]["psi_deg"] = [float(station[1])]
    data["output"]["profile_times"] = []
    return parse_config(data)


def _prepare(config_or_system, output: str, station, freq, *, periodic: str):
    """The system (rebuilt for a station off the output grid), the output name and station, and
    the frequencies, checked (``periodic="refuse"``: constant coefficients only)."""
    try:
        name, st = parse_output_spec(output)
        if station is not None:
            st = parse_output_spec(f"{name}@{station}")[1] if isinstance(station, str) else (float(station[0]), float(station[1]))
    except ValueError as err:
        raise AnalysisInputError(f"--output: {err}") from None
    w = np.atleast_1d(np.asarray(freq, dtype=float))
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise AnalysisInputError("--freq: frequencies must be finite and ≥ 0 (rad per unit Ωt)")
    system, config = system_of(config_or_system)
    if periodic == "refuse":
        _refuse_periodic_response(system, config)
    if st is not None and config is not None and name in system.outputs:
        coords = system.output_coords.get(name, ())
        on_grid = any((c := _coord_station(x)) is not None and _same_station(c, st) for x in coords)
        if not on_grid and any(_coord_station(x) is not None for x in coords):
            from coaxflow.config import ConfigError
            from coaxflow.models import build_model

            try:
                system = build_model(_with_station(config, st)).system()
            except ConfigError as err:
                raise AnalysisInputError(f"--output: station {st}: {err}") from None
    return system, name, st, w


def frequency_response(
    config_or_system, *, input: str, output: str, station: tuple[float, float] | str | None = None, freq: Sequence[float]
) -> FrequencyResponse:
    """Gain and phase of the transfer function from ``input`` to ``output`` at angular frequencies ``freq``.

    Parameters
    ----------
    input : str
        An input label (``"theta_U"``, ``"theta_L"``).
    output : str
        An output name of the system (``"V_L"``, ``"F_U"``, ...) or a state label (``"b_U"``);
        ``"V_L@r=0.7,psi=0"`` selects a station too.
    station : (r, psi_deg) or "r=..,psi=..", optional
        One station of a multi-station output; for a config, a station off the ``[output]`` grid
        is built specially (the velocity shapes at that point).  Default: every row.
    freq : sequence of float
        Angular frequencies ω ≥ 0 (rad per unit Ωt, i.e. per revolution).
    """
    system, name, st, w = _prepare(config_or_system, output, station, freq, periodic="refuse")
    rows = output_rows(system, name, st)
    j = input_index(system, input)
    ch = Characteristic(system)
    resp = np.array([ch.transfer(1j * wi, rows, j) for wi in w])
    if not np.all(np.isfinite(resp)):
        raise AnalysisError("the transfer function is not finite at some frequency (a root on the imaginary axis?)")
    return FrequencyResponse(input=input, output=name, coords=rows.coords, freq=w, response=resp)


def harmonic_response(
    config_or_system,
    *,
    input: str,
    output: str,
    station: tuple[float, float] | str | None = None,
    freq: Sequence[float],
    sidebands: int = 1,
):
    """Harmonic transfer function of a periodic system (docs/analysis.md §7.8, eq. 7.9).

    Parameters
    ----------
    input, output, station, freq
        As for :func:`frequency_response`; outputs with periodic coefficients (a blade's flapping
        ``b_U`` in the rotating frame) are allowed, also on constant dynamics (``harmonics = 0``).
    sidebands : int
        Report the output harmonics ``ω + mΩ`` for ``|m| ≤ sidebands`` (0 to 16), Ω = 2π/T the
        coefficients' fundamental (the blade-passage frequency for finite blades).

    Returns
    -------
    HarmonicResponse
        ``response[k, j, i]`` = ``T_m(iω_k)`` for ``m = sidebands[j]`` and output row ``i``.
    """
    from coaxflow.analysis.harmonic_response import harmonic_transfer

    from coaxflow.analysis.harmonic_response import has_periodic_map

    system, name, st, w = _prepare(config_or_system, output, station, freq, periodic="allow")
    if not (system.is_periodic or has_periodic_map(system, name)):
        raise AnalysisInputError("the system and the output have constant coefficients: use frequency_response (no sidebands)")
    coords, rows = row_selection(system, name, st)
    return harmonic_transfer(system, input_index=input_index(system, input), output=name, rows=rows, coords=coords,
                             input_label=input, freq=w, sidebands=sidebands)  # fmt: skip
