"""The sweep plan: axes, their coordinate labels, one validated configuration per case, the fingerprint.

Nothing here runs a case.  :func:`load_sweep` reads a sweep file, :func:`plan_sweep` validates
every case before any work and fixes the fingerprint that ties a checkpoint to its sweep, and
:func:`with_overrides` puts a case's values into a configuration mapping at dotted keys (also
used by :func:`coaxflow.dataset.sample_cases` for cases off a recipe's grid).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import re
import types
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coaxflow._version import __version__
from coaxflow.config import Config, ConfigError, parse_config, read_toml

__all__ = ["Axis", "SweepPlan", "CHECKPOINT_FORMAT", "RESERVED_NAMES", "MAX_SWEEP_CASES", "MAX_SWEEP_BYTES", "load_sweep",
           "plan_sweep", "with_overrides", "is_case_scalar", "reduce_name", "short_repr", "check_sweep_size"]

#: Version of the checkpoint layout (part of every sweep's fingerprint; see :mod:`.checkpoint`).
CHECKPOINT_FORMAT = 1

_ROLES = ("U", "L", "F", "T")

#: Names a swept dimension does not take (the runs' dimensions and variables, the per-case
#: variables): an axis whose last part is one of them, or the name of a variable or coordinate
#: of its runs, is named after its whole key instead (``trim.theta_U`` → ``trim_theta_U``).
RESERVED_NAMES = frozenset(
    {"t", "state", "r", "psi", "rotor", "profile_time", "lag", "blade", "mode", "case",
     "status", "message", "delay", "pitch", "delta_profile", "V_below"}
    | {f"{v}_{role}" for role in _ROLES
       for v in ("theta", "alpha", "beta", "delta", "epsilon", "V", "b", "bdot", "flap", "flaprate", "tau", "F", "C_T")}
    | {f"{v}_{role}{end}" for role in _ROLES for v in ("alpha", "beta", "delta", "epsilon") for end in ("_terminal", "_delayed")}
    | {f"V_{a}{b}" for a in _ROLES for b in _ROLES}
    | {"time", "thrust", "torque", "power"} | {f"{v}_{role}" for role in _ROLES for v in ("thrust", "torque", "power")}
)  # fmt: skip

#: Most cases a sweep may hold: every case's configuration is validated and kept before any work
#: (a sweep of 10⁷ cases took 1.1 GiB and a minute before this limit).
MAX_SWEEP_CASES = 50_000
#: Largest estimated stacked result (bytes) of a sweep without a per-case reduction: the cases'
#: results are stacked in memory before the file is written.
MAX_SWEEP_BYTES = 4 * 2**30


def is_case_scalar(name: str) -> bool:
    """Per-case numbers taken from each run's attributes: the trimmed pitch ``theta_*`` and ``delay``."""
    return name == "delay" or re.fullmatch(r"theta_[A-Z]", name) is not None


@dataclass(frozen=True)
class Axis:
    """One swept key: its dotted ``key``, dimension name ``dim``, TOML ``values``, coordinate ``labels``."""

    key: str
    dim: str
    values: tuple
    labels: np.ndarray = field(compare=False, repr=False)


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: the base mapping, the axes and one validated :class:`Config` per case."""

    base: dict
    axes: tuple[Axis, ...]
    configs: tuple[Config, ...]
    fingerprint: str
    reduce_name: str | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a.values) for a in self.axes)

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(a.dim for a in self.axes)

    def __len__(self) -> int:
        return len(self.configs)

    def overrides(self, k: int) -> dict[str, Any]:
        """The values that case ``k`` puts into the base configuration, by dotted key."""
        idx = np.unravel_index(k, self.shape)
        return {a.key: a.values[i] for a, i in zip(self.axes, idx)}

    def label(self, k: int) -> str:
        """Case ``k`` as ``key=value, ...`` (for messages)."""
        return _label(self.overrides(k))


def short_repr(v) -> str:
    """A value as it reads in a message: JSON for lists, tables and text, ``repr`` otherwise."""
    return json.dumps(v, ensure_ascii=False) if isinstance(v, (list, dict, str)) else repr(v)


def _label(overrides: Mapping[str, Any]) -> str:
    return ", ".join(f"{key}={short_repr(v)}" for key, v in overrides.items())


def _flatten_axes(table: Mapping, prefix: str = "") -> dict[str, Any]:
    """``[sweep]`` keys as dotted keys: TOML's unquoted ``model.spacing = [...]`` is a nested table."""
    out = {}
    for key, val in table.items():
        name = f"{prefix}{key}"
        if isinstance(val, Mapping):
            if not val:
                raise ConfigError(f"sweep.{name}: empty table; give a list of values")
            out.update(_flatten_axes(val, f"{name}."))
        else:
            out[name] = val
    return out


def load_sweep(path: str | Path) -> tuple[dict, dict[str, list]]:
    """Read a sweep file: an ordinary run configuration plus a ``[sweep]`` table.

    Returns ``(base, axes)``: the configuration mapping without ``[sweep]``, and the dotted keys
    with their lists.  Only the file is read here; :func:`plan_sweep` validates the cases.
    """
    path = Path(path)
    data = read_toml(path, "sweep file")  # one reader for every TOML file: encoding, size, syntax
    if "sweep" not in data:
        raise ConfigError(f"sweep: {path} has no [sweep] table of dotted keys and lists, e.g. \"model.spacing\" = [0.5, 1.0]")
    table = data.pop("sweep")
    if not isinstance(table, Mapping):
        raise ConfigError("sweep: must be a table of dotted keys and lists")
    return data, _flatten_axes(table)


def _base_mapping(config) -> dict:
    """The base configuration as a mapping: only the keys a :class:`Config` was given when that
    mapping parses back to the same configuration, else every field."""
    if isinstance(config, Config):
        base = config.model_dump(by_alias=True, mode="json", exclude_unset=True)
        try:
            same = parse_config(base) == config
        except ConfigError:
            same = False
        return base if same else config.model_dump(by_alias=True, mode="json")
    if isinstance(config, Mapping):
        return copy.deepcopy(dict(config))
    raise TypeError(f"config must be a Config or a mapping, not {type(config).__name__}")


def with_overrides(base: Mapping, overrides: Mapping[str, Any]) -> dict:
    """A deep copy of ``base`` with each dotted key of ``overrides`` set (tables created as needed).

    ``with_overrides({"model": {"spacing": 1.0}}, {"model.spacing": 0.5, "trim.C_T": 0.01})`` is
    ``{"model": {"spacing": 0.5}, "trim": {"C_T": 0.01}}``; :class:`ConfigError` names a key
    whose path runs into a value that is not a table.
    """
    data = copy.deepcopy(dict(base))
    for key, val in overrides.items():
        parts = key.split(".")
        node = data
        for i, part in enumerate(parts[:-1]):
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"sweep.{key}: {'.'.join(parts[: i + 1])} is not a table")
            node = nxt
        node[parts[-1]] = copy.deepcopy(val)
    return data


def _labels(values: list) -> np.ndarray:
    """Coordinate labels for an axis: the values themselves when scalar, else their JSON text."""
    if all(isinstance(v, bool) for v in values):
        return np.array(values, dtype=bool)
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=np.int64)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=float)
    if all(isinstance(v, str) for v in values):
        return np.array(values, dtype=str)
    return np.array([json.dumps(v, sort_keys=True, ensure_ascii=False, default=str) for v in values], dtype=str)


def _axis_values(key, values) -> tuple[tuple, np.ndarray]:
    """One axis's values and labels, checked: a dotted ``table.key``, a non-empty list, no repeats."""
    if not isinstance(key, str) or len(key.split(".")) < 2 or not all(key.split(".")):
        raise ConfigError(f"sweep.{key}: a swept key names a table and a key, e.g. 'model.spacing'")
    if key.split(".")[0] == "sweep":
        raise ConfigError(f"sweep.{key}: the [sweep] table cannot be swept")
    if isinstance(values, tuple):
        values = list(values)
    if not isinstance(values, list):
        raise ConfigError(f"sweep.{key}: must be a list of values (got {values!r})")
    if not values:
        raise ConfigError(f"sweep.{key}: the list of values is empty")
    labels = _labels(values)
    uniq, counts = np.unique(labels, return_counts=True)
    if uniq.size != labels.size:
        raise ConfigError(f"sweep.{key}: repeated value {short_repr(uniq[counts > 1][0].item())}")
    return tuple(values), labels


def _axes(raw: Mapping[str, Any]) -> tuple[Axis, ...]:
    """The axes in the order given, each named after its key's last part unless that is taken."""
    if not isinstance(raw, Mapping):
        raise ConfigError("sweep: axes must map dotted keys to lists of values")
    if not raw:
        raise ConfigError("sweep: the [sweep] table is empty; give at least one dotted key and a list, e.g. \"model.spacing\" = [0.5, 1.0]")
    checked = [(key, *_axis_values(key, values)) for key, values in raw.items()]
    last = [key.split(".")[-1] for key, _, _ in checked]
    out = []
    for (key, values, labels), name in zip(checked, last):
        dim = name if (last.count(name) == 1 and name not in RESERVED_NAMES) else key.replace(".", "_")
        out.append(Axis(key, dim, values, labels))
    dims = [a.dim for a in out]
    for a in out:
        if dims.count(a.dim) > 1 or a.dim in RESERVED_NAMES:
            raise ConfigError(f"sweep.{a.key}: its dimension name {a.dim!r} clashes with another axis or a result variable")
    return tuple(out)


def _attribute(err: ConfigError, overrides: Mapping[str, Any]) -> ConfigError:
    """Name the swept key behind a case's validation error, or else the whole case."""
    msg = str(err)
    loc, _, rest = msg.partition(": ")
    for key, val in overrides.items():
        if loc == key or key.startswith(loc + ".") or loc.startswith(key + "."):
            if rest.startswith("unknown key"):  # with the config's "did you mean …" when there is one
                return ConfigError(f"sweep.{key}: {rest}")
            return ConfigError(f"sweep.{key} = {short_repr(val)}: {rest}")
    return ConfigError(f"sweep: case {_label(overrides)}: {msg}")


#: Callables named by themselves; any other callable (an instance of a class with ``__call__``)
#: is named by its class.
_NAMED = (type, types.FunctionType, types.BuiltinFunctionType, types.MethodType)


def reduce_name(reduce) -> str | None:
    """The name a per-case reduction is known by in the fingerprint and the result's ``reduce``
    attribute: ``module.qualname`` of a function, of the class of any other callable (so that
    every instance of a class, in every process, has the same name)."""
    if reduce is None:
        return None
    if not callable(reduce):
        raise TypeError("reduce must be a callable taking and returning an xarray.Dataset")
    named = reduce if isinstance(reduce, _NAMED) else type(reduce)
    return f"{named.__module__}.{named.__qualname__}"


def _check_case_count(ax) -> None:
    n = 1
    for a in ax:
        n *= len(a.values)
    if n > MAX_SWEEP_CASES:
        sizes = " × ".join(str(len(a.values)) for a in ax)
        raise ConfigError(f"sweep: {sizes} = {n:,} cases, more than the {MAX_SWEEP_CASES:,} a sweep may hold; "
                          "give fewer values or split the sweep")


#: Most distinct case structures (kind, sizes, output grid) whose result size is estimated from a
#: built model; further ones take the largest size per step met so far.
_SIZE_PROBES = 16


def _structure(cfg) -> tuple:
    """What decides a case's result size per step: the kind, its sizes and the output grid (not
    the spacing, the pitch or the other values a sweep usually varies)."""
    m = cfg.model
    sizes = tuple(getattr(m, k, None) for k in ("states", "harmonics", "blades", "rotors", "flapping"))
    return (m.kind, sizes, cfg.output.model_dump_json(), cfg.rotor.dimensional)


def check_sweep_size(configs, limit: float = MAX_SWEEP_BYTES) -> None:
    """Refuse a sweep whose stacked result (every case's Dataset) is estimated above ``limit``
    bytes: :func:`coaxflow.simulation.estimate_result` of one case per distinct structure (a model
    build each, at most :data:`_SIZE_PROBES`), times each case's own number of steps."""
    from coaxflow._schema import MOMENTUM
    from coaxflow.simulation import estimate_result

    sizes: dict[tuple, tuple[int, int]] = {}
    total, first = 0.0, None
    for cfg in configs:
        key = _structure(cfg)
        if key not in sizes:
            if len(sizes) < _SIZE_PROBES:
                probe = cfg
                if getattr(probe.model, "freestream", None) == MOMENTUM:  # solved with the trim; sizes do not depend on it
                    probe = probe.replace(model={"freestream": 0.1})
                est = estimate_result(probe)
                sizes[key] = (est.per_step, est.profile_values)
            else:
                sizes[key] = max(sizes.values())
        per_step, profile = sizes[key]
        steps = round(cfg.solver.t_end / cfg.solver.dt) + 1
        bytes_ = 8.0 * (per_step * steps + profile)
        first = bytes_ if first is None else first
        total += bytes_
    if total > limit:
        raise ConfigError(f"sweep: {len(configs):,} cases would stack to about {total / 1e9:.3g} GB (limit {limit / 1e9:.3g} GB; "
                          f"the first case alone {first / 1e6:.3g} MB); give fewer cases, a shorter solver.t_end, a larger "
                          "solver.dt or fewer [output] stations")


def plan_sweep(config, axes: Mapping[str, Any], *, reduce: Callable | None = None) -> SweepPlan:
    """Validate a sweep before any work: every axis and every case configuration.

    ``config`` is a :class:`Config` or a configuration mapping (as read from TOML); ``axes`` maps
    dotted keys to lists.  Raises :class:`ConfigError` naming the key (``sweep.model.spacing =
    -1.0: ...``) for an unknown key, a value any case rejects, an empty list or a non-list.
    """
    base = _base_mapping(config)
    ax = _axes(axes)
    _check_case_count(ax)
    configs = []
    for combo in itertools.product(*(a.values for a in ax)):
        overrides = {a.key: v for a, v in zip(ax, combo)}
        data = with_overrides(base, overrides)  # its own errors name their key already
        try:
            configs.append(parse_config(data))
        except ConfigError as err:
            raise _attribute(err, overrides) from None
    rname = reduce_name(reduce)
    ident = {
        "format": CHECKPOINT_FORMAT,
        "version": __version__,
        "axes": [[a.key, a.dim, list(a.values)] for a in ax],
        "cases": [c.model_dump(by_alias=True, mode="json") for c in configs],
        "reduce": rname,
    }
    digest = hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()
    return SweepPlan(base=base, axes=ax, configs=tuple(configs), fingerprint=digest, reduce_name=rname)
