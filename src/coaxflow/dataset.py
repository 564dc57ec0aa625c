"""Tables of sampled runs built on the sweep engine; the Chapter 7 dataset (§7.2).

A :class:`Recipe` is a base run configuration, sweep axes and the columns they give.  Each case
of the sweep is reduced on its worker by :func:`sample_final` to the velocities at ψ = 0 at the
run's final time (and their means over the last revolution), over the ``[output] r`` stations;
:func:`to_rows` turns the stacked result into one row per (case, r).

Chapter 7 (§7.2): three-bladed coaxial rotors in axial flow with M = 3 harmonics, over
r̄ = 0…1 by 0.01, d = 0.1…2 by 0.1, σ = 0.05…0.15 by 0.01, γ = 5…8 by 0.5: 20 × 11 × 7 = 1540
runs and 155,540 rows.  The choices the dissertation leaves open are made in
:func:`chapter7_recipe` and documented in ``docs/sweeps.md``.
"""

from __future__ import annotations

import copy
import datetime as _dt
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from coaxflow._io import atomic_path
from coaxflow._version import __version__
from coaxflow.config import Config, parse_config
from coaxflow.sweep import CaseReduction, SweepPlan, evaluate_case, one_blas_thread, plan_sweep, sweep, with_overrides

__all__ = ["Recipe", "RECIPES", "chapter7_recipe", "chapter7_refined_recipe", "sample_final", "sample_cases", "to_rows", "build", "write_parquet", "config_toml",
           "PeriodicSample", "Fidelity", "CasesPlan", "plan_cases", "at_fidelity"]

#: Velocities sampled per case (when the run has them): ψ = 0, final time and last-revolution mean.
SAMPLED = ("V_L", "V_U")


@dataclass(frozen=True)
class Recipe:
    """A dataset: ``base`` run configuration (mapping), ``axes`` (dotted key → list), ``notes``."""

    name: str
    base: dict
    axes: dict
    notes: dict = field(default_factory=dict)
    reduce: object = None  # per-case evaluation: a CaseReduction such as PeriodicSample(), or sample_final (None: sample_final)
    #: the fidelity (harmonics M, fraction of the grid and its seed); None: the recipe as written
    fidelity: "Fidelity | None" = None

    @property
    def columns(self) -> tuple[str, ...]:
        """The row columns that come from the axes (the keys' last parts)."""
        return tuple(k.split(".")[-1] for k in self.axes)


def _grid(start: float, stop: float, step: float, ndigits: int = 6) -> list[float]:
    n = round((stop - start) / step)
    return [round(start + i * step, ndigits) for i in range(n + 1)]


class PeriodicSample(CaseReduction):
    """A case of the Chapter 7 dataset read off the periodic steady state (harmonic balance).

    A :class:`~coaxflow.sweep.CaseReduction`: ``case(config)`` builds the model, takes the trim's
    periodic steady state (harmonic balance with the config's steady terminal values,
    :func:`coaxflow.trim.periodic_steady_state`) and evaluates it at ``t = solver.t_end``: the
    same numbers :func:`sample_final` reads off a run of that config once its transient has
    decayed, without marching the transient (about 30 times cheaper per case).  Called on a run's Dataset it is :func:`sample_final` itself.

    The pre-run stability check is skipped per case (it would cost 0.5-1.6 s, more than the case
    itself): the Chapter 7 grid's eight corners are checked stable instead, in
    ``tests/test_dataset.py`` (dominant Floquet multipliers 0.66-0.84 per period, measured).
    """

    def case(self, config: Config) -> xr.Dataset:
        from coaxflow.models import build_model
        from coaxflow.simulation import trim

        model = build_model(config)
        system = model.system()
        tr = trim(config, model=model, system=system, check_stability=False)
        ss = tr.steady
        t_s = float(config.solver.t_end)
        r = np.asarray(config.output.r, dtype=float)
        npsi = len(config.output.psi_deg)
        if config.output.psi_deg[0] != 0.0:
            raise ValueError("PeriodicSample needs the first [output] psi_deg station at 0")
        out = {}
        for name in SAMPLED:
            if name not in system.outputs:
                continue
            v = ss.output_at(system, name, np.array([t_s]))[0].reshape(r.size, npsi)[:, 0]
            m = np.asarray(ss.output(system, name)).reshape(r.size, npsi)[:, 0] if system.is_periodic else v
            out[name] = xr.DataArray(v, dims="r", coords={"r": r})
            out[f"{name}_mean"] = xr.DataArray(m, dims="r", coords={"r": r}, attrs={"long_name": f"revolution mean of {name} at psi = 0"})
        res = xr.Dataset(out)
        res.attrs["t_sample"] = t_s
        for label, val in zip(model.inputs, tr.pitch):
            res.attrs[label] = float(val)
        res.attrs["delay"] = float(system.delay)
        return res

    def __call__(self, ds: xr.Dataset) -> xr.Dataset:
        return sample_final(ds)


def chapter7_recipe(*, quick: bool = False) -> Recipe:
    """The Chapter 7 dataset (§7.2) on the finite-blade model (Chapter 5).

    ``quick=True`` gives a small grid of the same recipe (for tests and examples); :func:`build`
    runs a recipe as a sweep, :func:`to_rows` turns the result into table rows.

    >>> r = chapter7_recipe(quick=True)
    >>> r.columns
    ('spacing', 'sigma', 'lock_number')

    Choices the dissertation leaves open, with the Chapter 5 fixed parameters where it states them
    (§5.3: θ_U = θ_L = 0.1605, γ = 5, p² = 1.08, σ = 0.1, axial flow with climb η = 0.1):

    * pitch given, not trimmed per case: θ_U = θ_L = 0.1605 in every run (§5.3's value), so a row
      depends on (d, σ, γ) through the flow only;
    * Q = 3 blades, M = 3 harmonics (§7.2), N = 2 states per harmonic (the model's default),
      flapping on with p² = 1.08, a = 5.73, v = 0.1, climb η = 0.1 (§7.2: "axial flow (climb)",
      §5.3's θ = 6C_T/(σa) + 1.5η needs η = 0.1), μ = 0;
    * the periodic regime, sampled at ψ = 0 at t = 12 revolutions (24π ≈ 75.4), a whole number of
      revolutions so the blades of both rotors stand at ψ = 0: each row is the periodic steady state
      (harmonic balance, steady terminal values) at that time — exactly the limit a run of the
      base config approaches, without the transient (see docs/sweeps.md for how closely a
      ``coaxflow run`` to t = 24π reproduces a row);
    * runs of ``--print-config`` use ``fast`` with 240 steps per revolution (dt = 2π/240, which
      divides the blade period 2π/3): they reproduce a row to 3.3e-6 relative (fast's own error
      at that step: 2.7e-4 at 60 steps per revolution, 5.3e-5 at 120, measured at d = 0.1).

    ``quick``: 2 × 1 × 2 cases of 2 revolutions, for smoke tests of the pipeline only.
    """
    revolutions = 2 if quick else 12
    steps_per_rev = 60 if quick else 240
    dt = 2.0 * math.pi / steps_per_rev
    base = {
        "model": {
            "kind": "finite-blade",
            "blades": 3,
            "harmonics": 3,
            "states": 2,
            "sigma": 0.1,
            "lift_slope": 5.73,
            "freestream": 0.1,
            "climb": 0.1,
            "advance_ratio": 0.0,
            "spacing": 1.0,
            "flapping": True,
            "lock_number": 5.0,
            "p_squared": 1.08,
        },
        "trim": {"mode": "pitch", "theta_U": 0.1605, "theta_L": 0.1605},
        "solver": {"method": "fast", "dt": dt, "t_end": revolutions * steps_per_rev * dt, "terminal": "steady"},
        "output": {"r": _grid(0.0, 1.0, 0.01, 2), "psi_deg": [0.0]},
    }
    if quick:
        axes = {"model.spacing": [0.1, 0.2], "model.sigma": [0.1], "model.lock_number": [5.0, 6.0]}
    else:
        axes = {
            "model.spacing": _grid(0.1, 2.0, 0.1, 1),
            "model.sigma": _grid(0.05, 0.15, 0.01, 2),
            "model.lock_number": _grid(5.0, 8.0, 0.5, 1),
        }
    notes = {
        "pitch": "given, theta_U = theta_L = 0.1605 rad in every case (trim.mode = 'pitch'; Chapter 5's value)",
        "sample": f"the periodic steady state (harmonic balance) at psi = 0, t = {revolutions} revolutions (Omega t = {revolutions * 2}*pi)",
        "states": "Q = 3 blades, M = 3 harmonics, N = 2 states per harmonic",
        "mean": "V_*_mean: mean over the last revolution of the values at psi = 0",
    }
    if quick:  # short runs: the pipeline is checked bit for bit against `coaxflow run`
        notes["sample"] = f"the run's state at psi = 0, t = {revolutions} revolutions (not yet periodic)"
        return Recipe("chapter7-quick", base, axes, notes, reduce=sample_final)
    return Recipe("chapter7", base, axes, notes, reduce=PERIODIC_SAMPLE)


def chapter7_refined_recipe(*, quick: bool = False) -> Recipe:
    """:func:`chapter7_recipe` with one more spacing, d = 0.15 (77 cases more, 1,617 in all).

    Not the dissertation's grid (§7.2 steps d by 0.1): between d = 0.1 and 0.2 the delay phase
    Qd/v turns 3.0 rad while the fastest co-state window decay e^{−μd} falls 3.7×, and the grid has
    only the interval's ends; this variant samples its middle (docs/chapter7.md §4).
    """
    base = chapter7_recipe(quick=quick)
    axes = dict(base.axes)
    axes["model.spacing"] = sorted({*axes["model.spacing"], 0.15})
    notes = dict(base.notes) | {"grid": "the Chapter 7 grid plus d = 0.15 (not in the dissertation)"}
    return Recipe(base.name.replace("chapter7", "chapter7-refined", 1), base.base, axes, notes, reduce=base.reduce)


@dataclass(frozen=True)
class Fidelity:
    """How much of a recipe to compute: ``harmonics`` M of the inflow, and a random ``fraction`` of
    its grid's cases drawn with ``seed`` (§8.2's dense low-harmonic and sparse high-harmonic sets).

    The chosen cases are the first ⌈fraction·n⌉ of ``numpy.random.default_rng(seed).permutation(n)``
    over the grid's n cases (C order), so with one seed a smaller fraction's cases are part of a
    larger one's.  ``fraction = 1`` is the whole grid.
    """

    harmonics: int = 3
    fraction: float = 1.0
    seed: int = 0

    def __post_init__(self):
        M, F, S = self.harmonics, self.fraction, self.seed
        if isinstance(M, bool) or not isinstance(M, (int, np.integer)) or not 0 <= M <= 40:
            raise ValueError(f"harmonics: must be a whole number in [0, 40] (the model's range), got {M!r}")
        if isinstance(F, bool) or not isinstance(F, (int, float)) or not (0.0 < F <= 1.0):  # False for NaN
            raise ValueError(f"fraction: must be in (0, 1], got {F!r}")
        if isinstance(S, bool) or not isinstance(S, (int, np.integer)) or S < 0:
            raise ValueError(f"seed: must be a whole number >= 0, got {S!r}")

    def cases(self, n: int) -> tuple[int, ...]:
        """The indices (C order over the grid of ``n`` cases, increasing) this fidelity computes."""
        if self.fraction >= 1.0:
            return tuple(range(n))
        k = max(1, math.ceil(self.fraction * n - 1e-9))
        return tuple(int(i) for i in np.sort(np.random.default_rng(self.seed).permutation(n)[:k]))

    def record(self, n: int) -> dict:
        """What the provenance says about this fidelity (``fidelity_json``)."""
        return {"harmonics": int(self.harmonics), "fraction": float(self.fraction),
                "seed": int(self.seed) if self.fraction < 1.0 else None,
                "n_grid_cases": int(n), "n_cases_chosen": len(self.cases(n))}


def at_fidelity(recipe: Recipe, fidelity: Fidelity) -> Recipe:
    """``recipe`` at ``fidelity``: its base configuration with ``model.harmonics`` = M, and (for a
    fraction below 1) only the chosen cases of its grid built (:func:`build`)."""
    base = copy.deepcopy(recipe.base)
    base["model"]["harmonics"] = int(fidelity.harmonics)
    notes = dict(recipe.notes)
    if "states" in notes:
        notes["states"] = notes["states"].replace("M = 3 harmonics", f"M = {int(fidelity.harmonics)} harmonics")
    if fidelity.fraction < 1.0:
        notes["fraction"] = (f"a random {fidelity.fraction:g} of the grid's cases: the first ceil(fraction * n) of "
                             f"numpy.random.default_rng({fidelity.seed}).permutation(n), n = the grid's cases in C order")
    name = recipe.name if fidelity.harmonics == 3 else f"{recipe.name}-m{int(fidelity.harmonics)}"
    return Recipe(name, base, recipe.axes, notes, reduce=recipe.reduce, fidelity=fidelity)


@dataclass(frozen=True)
class CasesPlan(SweepPlan):
    """A :class:`~coaxflow.sweep.SweepPlan` over a list of cases, not a product of axes.

    One axis, ``sample`` (the case's position in the list); :meth:`overrides` gives a case's own
    values by dotted key, so the engine's messages name them.  Built by :func:`plan_cases`.
    """

    cases: tuple = ()

    def overrides(self, k: int) -> dict:
        return dict(self.cases[k])


def plan_cases(base: dict, cases, *, reduce=None) -> CasesPlan:
    """A sweep plan of the given cases (mappings from dotted keys to values) on the base mapping:
    every case validated before any work, with a fingerprint of its own (for checkpoints).
    Raises :class:`~coaxflow.config.ConfigError` naming the first case a configuration rejects."""
    import hashlib

    from coaxflow.config import ConfigError
    from coaxflow.sweep import CHECKPOINT_FORMAT, Axis
    from coaxflow.sweep.plan import reduce_name

    cases = tuple(dict(c) for c in cases)
    if not cases:
        raise ConfigError("cases: no cases given")
    configs = []
    for c in cases:
        try:
            configs.append(parse_config(with_overrides(base, c)))
        except ConfigError as err:
            raise ConfigError(f"case {', '.join(f'{k}={v!r}' for k, v in c.items())}: {err}") from None
    n = len(cases)
    axis = Axis(key="sample", dim="sample", values=tuple(range(n)), labels=np.arange(n))
    rname = reduce_name(reduce)
    ident = {"format": CHECKPOINT_FORMAT, "version": __version__, "cases": [c.model_dump(by_alias=True, mode="json") for c in configs],
             "list": [sorted(c.items()) for c in cases], "reduce": rname}
    digest = hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()
    return CasesPlan(base=copy.deepcopy(dict(base)), axes=(axis,), configs=tuple(configs), fingerprint=digest,
                     reduce_name=rname, cases=cases)


def _grid_cases(recipe: Recipe) -> list[dict]:
    import itertools

    keys = list(recipe.axes)
    return [dict(zip(keys, combo)) for combo in itertools.product(*recipe.axes.values())]


#: The per-case evaluation of the datasets (a module-level instance, so workers can unpickle it).
PERIODIC_SAMPLE = PeriodicSample()

#: Datasets by name (``coaxflow dataset NAME``).
RECIPES = {"chapter7": chapter7_recipe, "chapter7-refined": chapter7_refined_recipe}


def sample_final(ds: xr.Dataset) -> xr.Dataset:
    """Reduce one run to the velocities at ψ = 0: at the final time, and over the last revolution.

    ``V_L``, ``V_U`` over ``r`` at ``t = t_end`` (the first azimuth station must be ψ = 0), and
    ``V_L_mean``, ``V_U_mean``: the mean of the samples in ``(t_end − 2π, t_end]``, the exact
    revolution mean of a periodic signal on a grid of whole steps per revolution.  Runs on the
    sweep's workers (``reduce=``), so only these few numbers travel and are checkpointed.
    """
    psi = ds["psi"].values
    if psi.size == 0 or psi[0] != 0.0:
        raise ValueError("sample_final needs the first [output] psi_deg station at 0")
    t = ds["t"].values
    last = t > t[-1] - 2.0 * math.pi + 1e-9 * max(1.0, abs(t[-1]))
    out = {}
    for name in SAMPLED:
        if name in ds:
            v = ds[name].isel(psi=0)
            out[name] = v.isel(t=-1).drop_vars("psi", errors="ignore").reset_coords(drop=True)
            out[f"{name}_mean"] = v.isel(t=np.flatnonzero(last)).mean("t").drop_vars("psi", errors="ignore").reset_coords(drop=True)
            out[f"{name}_mean"].attrs["long_name"] = f"mean of {name} at psi = 0 over the last revolution"
    res = xr.Dataset(out)
    res.attrs["t_sample"] = float(t[-1])
    return res


def to_rows(result: xr.Dataset):
    """One row per (case, r) of a sweep of :func:`sample_final`: the axes, ``r``, the velocities."""
    import pandas as pd

    keys = json.loads(result.attrs["sweep_keys"])
    dims = [d for d in result.status.dims]
    names = [n for n in result.data_vars if n.startswith(SAMPLED) and "r" in result[n].dims]
    frame = result[names].to_dataframe().reset_index()
    order = ["r", *dims, *names]
    frame = frame[[c for c in order if c in frame.columns]]
    frame.attrs = {}
    return pd.DataFrame(frame), keys


def config_toml(data: dict) -> str:
    """A configuration mapping as TOML (tables of scalars and lists of scalars)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int):
            return str(v)
        if isinstance(v, float):
            if not math.isfinite(v):
                raise ValueError(f"cannot write {v!r} in TOML")
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} in TOML")

    lines = []
    for table, sub in data.items():
        if not isinstance(sub, dict):
            raise TypeError(f"{table}: only tables at the top level")
        lines.append(f"[{table}]")
        lines.extend(f"{key} = {value(v)}" for key, v in sub.items())
        lines.append("")
    return "\n".join(lines)


def build(recipe: Recipe, *, workers=None, scheduler=None, checkpoint=None, resume=False, progress=None):
    """Run the recipe's sweep with :func:`sample_final` on the workers; return ``(rows, result)``.

    ``rows`` is a :class:`pandas.DataFrame` with one row per (case, r) of the cases that ran;
    ``result`` the stacked sweep Dataset (its ``status`` says which cases failed).  A recipe at a
    :class:`Fidelity` with a fraction below 1 runs only the chosen cases of its grid
    (:func:`plan_cases`); its result has one dimension, ``sample``.
    """
    reduce = recipe.reduce or sample_final
    plan = recipe_plan(recipe)
    result = sweep(plan, workers=workers, scheduler=scheduler, checkpoint=checkpoint, resume=resume, progress=progress, reduce=reduce)
    rows, _ = to_rows(result)
    ok = (result.status == "ok").to_dataframe(name="ok").reset_index()
    rows = rows.merge(ok, on=list(result.status.dims))
    rows = rows[rows.pop("ok")].reset_index(drop=True)
    if isinstance(plan, CasesPlan):  # the sample index -> the case's axis values
        sample = rows.pop("sample").to_numpy()
        for key, col in zip(recipe.axes, recipe.columns):
            values = np.array([float(c[key]) for c in plan.cases])
            rows.insert(1 + list(recipe.columns).index(col), col, values[sample])
    return rows, result


def recipe_plan(recipe: Recipe):
    """The sweep plan of a recipe: its whole grid, or the chosen cases of its :class:`Fidelity`."""
    reduce = recipe.reduce or sample_final
    if recipe.fidelity is None or recipe.fidelity.fraction >= 1.0:
        return plan_sweep(recipe.base, recipe.axes, reduce=reduce)
    grid = _grid_cases(recipe)
    return plan_cases(recipe.base, [grid[i] for i in recipe.fidelity.cases(len(grid))], reduce=reduce)


def sample_cases(recipe: Recipe, cases, *, progress: bool = False):
    """Rows of ``recipe`` at parameter sets that need not lie on its grid (one run per case).

    ``cases`` is a sequence of mappings from the recipe's dotted axis keys to values, e.g.
    ``{"model.spacing": 0.155, "model.sigma": 0.0731, "model.lock_number": 6.42}``.  Each case is
    evaluated exactly as the dataset's own cases are (the recipe's reduction on the recipe's base
    configuration), so the rows have the dataset's columns and can test a surrogate off the grid.
    A case that the configuration rejects raises :class:`~coaxflow.config.ConfigError` naming it.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    reduce = recipe.reduce or sample_final
    frames = []
    for case in tqdm(list(cases), disable=not progress, desc="off-grid cases", unit="case", leave=False):
        unknown = set(case) - set(recipe.axes)
        if unknown:
            raise ValueError(f"cases: {sorted(unknown)} are not axes of the {recipe.name} recipe ({', '.join(recipe.axes)})")
        config = parse_config(with_overrides(recipe.base, case))
        with one_blas_thread():  # as on the sweep's workers: the same numbers to the last bit
            ds, _ = evaluate_case(config, reduce)
        names = [n for n in ds.data_vars if n.startswith(SAMPLED) and "r" in ds[n].dims]
        frame = ds[names].to_dataframe().reset_index()
        for key in recipe.axes:
            frame[key.split(".")[-1]] = float(case[key])
        frames.append(frame[["r", *recipe.columns, *names]])
    return pd.concat(frames, ignore_index=True)


def provenance(recipe: Recipe, result: xr.Dataset) -> dict[str, str]:
    """What a dataset file records about itself (stored in the parquet schema metadata)."""
    t_sample = float(recipe.base["solver"]["t_end"])
    return {
        "coaxflow_version": __version__,
        "recipe": recipe.name,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "base_config_toml": config_toml(recipe.base),
        "sweep_json": json.dumps(recipe.axes),
        "t_sample": repr(t_sample),
        "psi_deg": "0.0",
        "n_cases": str(int(result.attrs["n_cases"])),
        "notes_json": json.dumps(recipe.notes),
        "fidelity_json": json.dumps((recipe.fidelity or Fidelity(int(recipe.base["model"].get("harmonics", 3)))).record(
            math.prod(len(v) for v in recipe.axes.values()))),
        "reproduce": (
            "coaxflow run of base_config_toml with " + ", ".join(recipe.axes) + " set to a row's "
            + ", ".join(recipe.columns) + " gives that row's V_L at psi = 0, t = t_sample, r = the row's r"
        ),
    }  # fmt: skip


#: Units and meaning of the dataset columns (Arrow field metadata ``units``, ``description``).
COLUMN_DOCS = {
    "r": ("1", "radial station r/R of the lower disk"),
    "spacing": ("1", "rotor spacing d (rotor radii)"),
    "sigma": ("1", "solidity of each rotor"),
    "lock_number": ("1", "Lock number gamma"),
    "C_T": ("1", "thrust coefficient of each rotor"),
    "V_L": ("1", "total velocity on the lower disk per Omega R at psi = 0 at t = t_sample (schema metadata), "
                 "in the periodic regime"),
    "V_U": ("1", "total velocity on the upper disk per Omega R at psi = 0 at t = t_sample (schema metadata), "
                 "in the periodic regime"),
    "V_L_mean": ("1", "revolution mean of V_L at psi = 0 (per Omega R): V_L is one instant, V_L_mean a whole revolution"),
    "V_U_mean": ("1", "revolution mean of V_U at psi = 0 (per Omega R): V_U is one instant, V_U_mean a whole revolution"),
}


def write_parquet(rows, path: Path, metadata: dict[str, str]) -> None:
    """Write ``rows`` to ``path`` atomically, with ``metadata`` under the schema key ``coaxflow`` and
    each documented column's ``units`` and ``description`` (:data:`COLUMN_DOCS`) in its field metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(rows, preserve_index=False)
    fields = []
    for field in table.schema:
        doc = COLUMN_DOCS.get(field.name)
        fields.append(field.with_metadata({b"units": doc[0].encode(), b"description": doc[1].encode()}) if doc else field)
    meta = dict(table.schema.metadata or {})
    meta[b"coaxflow"] = json.dumps(metadata).encode()
    table = table.cast(pa.schema(fields, metadata=meta))
    with atomic_path(Path(path)) as tmp:
        pq.write_table(table, tmp)


def read_metadata(path: Path) -> dict[str, str]:
    """The provenance stored by :func:`write_parquet`."""
    import pyarrow.parquet as pq

    return json.loads(pq.read_schema(path).metadata[b"coaxflow"])
