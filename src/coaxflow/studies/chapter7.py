"""Chapter 7: gradient-boosted trees for the lower-disk velocity, reproduced, and the shape models beside them.

:func:`reproduce_chapter7` regenerates the figure families 7-1 to 7-36 and Table 7-1 from a Chapter 7
table (columns ``r, spacing, sigma, lock_number, V_L``) and adds figures comparing every registered
model: predicted against actual, profiles over r̄ at d = 0.2, γ = 5, σ = 0.1, and maps of the error
over (d, σ), side by side.  Everything in ``chapter7_summary.json`` is measured here.

What the dissertation varies (§7.3-7.4) and what we take:

* hyperparameters MD × LR × NT (Fig. 7-4): MD ∈ {2, 3, 5, 7, 10}, LR ∈ {0.001, 0.01, 0.05, 0.1, 0.15},
  NT ∈ {100, 200, 300, 500, 700, 1000}; the text names all of these values but not the full grid.
  One booster of 1000 trees is trained per (MD, LR, split) and read at each NT (its first NT trees).
* test sizes 10-90 % (Figs. 7-5 to 7-7) for the four (MD, LR) of Table 7-1, each read at every NT;
* intermediate values (§7.4.2): train on the radii that are multiples of Δr̄ = 0.02 (and 0.05),
  20 % of those rows held out as "test data from training set", the other radii as intermediate values.

All random splits use seed 0.  With ``data=None`` the table is the infinite-blade stand-in of
:mod:`coaxflow.surrogate.standin` on the Chapter 7 grid (``quick``: a 42-case grid), clearly labelled
as such in the summary; the finite-blade dataset replaces it once ``coaxflow dataset chapter7`` exists.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from coaxflow.paths import owned_directory, write_text_atomic
from coaxflow.surrogate import FEATURES, TARGET, MODELS, check_frame, create, metrics, parse_split
from coaxflow.surrogate.boosted import TABLE_7_1

__all__ = ["reproduce_chapter7", "chapter7_study", "off_grid_cases", "CHAPTER7_GRID", "FULL", "QUICK"]

#: The Chapter 7 grid (§7.2): d = 0.1-2 by 0.1, σ = 0.05-0.15 by 0.01, γ = 5-8 by 0.5 (1,540 cases).
CHAPTER7_GRID = {
    "spacing": tuple(np.round(np.arange(1, 21) * 0.1, 10)),
    "sigma": tuple(np.round(0.05 + 0.01 * np.arange(11), 10)),
    "lock_number": tuple(5.0 + 0.5 * np.arange(7)),
}
SEED = 0
CASE = {"spacing": 0.2, "lock_number": 5.0, "sigma": 0.1}  # Figs. 7-14 to 7-19, 7-25 to 7-28, 7-32 to 7-36
PRINTED_TEST_SIZES = (0.2, 0.5, 0.8)  # Table 7-1's L2 columns


@dataclass(frozen=True)
class _Plan:
    max_depth: tuple[int, ...]
    learning_rate: tuple[float, ...]
    trees: tuple[int, ...]  # the NT read off each booster; the booster has max(trees)
    test_sizes: tuple[float, ...]  # Figs. 7-5 to 7-7
    grid_test_sizes: tuple[float, ...]  # Fig. 7-4
    steps: tuple[float, ...] = (0.02, 0.05)
    grid_step: float = 0.02  # Figs. 7-20, 7-21
    off_grid_cases: int = 20  # stand-in only: new (d, σ, γ) simulated directly


FULL = _Plan(max_depth=(2, 3, 5, 7, 10), learning_rate=(0.001, 0.01, 0.05, 0.1, 0.15),
             trees=(100, 200, 300, 500, 700, 1000), test_sizes=tuple(np.round(np.arange(1, 10) * 0.1, 2)),
             grid_test_sizes=PRINTED_TEST_SIZES)
QUICK = _Plan(max_depth=(2, 10), learning_rate=(0.05, 0.15), trees=(10, 30, 60), test_sizes=PRINTED_TEST_SIZES,
              grid_test_sizes=(0.2,), off_grid_cases=2)


def _sets(plan: _Plan) -> dict[int, dict]:
    """Table 7-1, with NT capped at the plan's largest when the plan is smaller (quick)."""
    cap = max(plan.trees)
    return {k: {**v, "trees": min(v["trees"], cap)} for k, v in TABLE_7_1.items()}


class _Study:
    def __init__(self, frame, plan: _Plan, progress: bool, shape_options: dict):
        self.f, self.plan, self.progress = frame.reset_index(drop=True), plan, progress
        self.y = self.f[TARGET].to_numpy(dtype=float)
        self.shape_options = shape_options
        self._boosters: dict = {}
        self.timings: dict[str, float] = {}

    def log(self, msg: str) -> None:
        if self.progress:
            print(f"chapter7: {msg}", flush=True)

    # --- splits -------------------------------------------------------------------------------
    def random_split(self, frac: float, within=None):
        """(train, test) masks: ``frac`` of the rows (or of the rows in ``within``) held out."""
        if within is None:
            return parse_split(f"random:{frac:g}").masks(self.f, SEED)
        idx = np.flatnonzero(within)
        _, t = parse_split(f"random:{frac:g}").masks(self.f.iloc[idx], SEED)
        test = np.zeros(len(self.f), dtype=bool)
        test[idx[t]] = True
        return within & ~test, test

    def intermediate(self, step: float):
        """(train, held-out training rows, intermediate rows) for Δr̄ = step (§7.4.2)."""
        on, inter = parse_split(f"intermediate:{step:g}").masks(self.f)
        train, test = self.random_split(0.2, within=on)
        return train, test, inter

    # --- boosters -----------------------------------------------------------------------------
    def booster(self, md: int, lr: float, key: str, train: np.ndarray, trees: int | None = None):
        nt = max(self.plan.trees) if trees is None else trees
        k = (md, lr, nt, key)
        if k not in self._boosters:
            t0 = time.perf_counter()
            m = create("xgboost", seed=SEED, max_depth=md, learning_rate=lr, trees=nt)
            m.fit(self.f[train])
            self._boosters[k] = m
            self.timings[f"xgboost MD={md} LR={lr:g} NT={nt} {key}"] = time.perf_counter() - t0
        return self._boosters[k]

    def l2_by_trees(self, model, mask) -> list[float]:
        rows = self.f[mask]
        return [float(np.linalg.norm(model.predict(rows, trees=nt) - self.y[mask])) for nt in self.plan.trees]

    def grid(self, key: str, train, tests: dict[str, np.ndarray]) -> dict:
        """L2 over MD × LR × NT for each test mask in ``tests``."""
        out = {name: np.empty((len(self.plan.max_depth), len(self.plan.learning_rate), len(self.plan.trees)))
               for name in tests}
        for i, md in enumerate(self.plan.max_depth):
            for j, lr in enumerate(self.plan.learning_rate):
                m = self.booster(md, lr, key, train)
                for name, mask in tests.items():
                    out[name][i, j] = self.l2_by_trees(m, mask)
        return out


# ----------------------------------------------------------------------------------------------- entry
def reproduce_chapter7(out_dir, *, data=None, progress: bool = False, quick: bool = False,
                       shape_options: dict | None = None, off_grid=None) -> list[Path]:
    """Write the Chapter 7 figures, model comparisons and ``chapter7_summary.json`` into ``out_dir``.

    ``data``: a DataFrame or a parquet/csv path with the Chapter 7 columns; ``None`` builds the
    infinite-blade stand-in (Chapter 7 grid; ``quick``: :data:`~coaxflow.surrogate.standin.QUICK_GRID`).
    ``shape_options``: hyperparameters of the shape models (default: ``harmonics = 0`` on the
    stand-in, the models' own defaults, M = Q = 3, otherwise).  ``off_grid``: a table of cases
    simulated directly at parameters off the grid, for the relative-L2 target (made here for the
    stand-in).  ``quick`` shrinks every grid (NT ≤ 60) for a smoke run.  Returns the paths written.
    """
    from coaxflow.surrogate.data import read_table
    from coaxflow.surrogate.standin import QUICK_GRID, standin_dataset

    out = owned_directory(out_dir, "study folder")
    plan = QUICK if quick else FULL
    t_start = time.perf_counter()
    standin = data is None
    if standin:
        frame = standin_dataset(QUICK_GRID if quick else CHAPTER7_GRID, progress=progress)
    elif isinstance(data, (str, Path)):
        frame = read_table(data)
    else:
        frame = data
    check_frame(frame, (*FEATURES, TARGET), what="data")
    if shape_options is None:
        shape_options = {"harmonics": 0, "decays": "none"} if standin else {}  # the N = 6 stand-in: see surrogates.md
    if off_grid is None and standin:
        rng = np.random.default_rng(12)
        cases = [(round(float(rng.uniform(0.1, 2.0)) / 0.005) * 0.005, round(float(rng.uniform(0.05, 0.15)), 4),
                  round(float(rng.uniform(5.0, 8.0)), 3)) for _ in range(plan.off_grid_cases)]
        off_grid = standin_dataset(cases=cases)
    elif isinstance(off_grid, (str, Path)):
        off_grid = read_table(off_grid)

    st = _Study(frame, plan, progress, shape_options)
    written: list[Path] = []
    summary: dict = {
        "dataset": _describe(frame, standin),
        "plan": asdict(plan) | {"seed": SEED, "quick": quick, "trees_cap": max(plan.trees)},
        "shape_options": shape_options,
    }
    from coaxflow import plots  # noqa: F401  (selects the Agg backend)

    for group in (_group_data, _group_random, _group_intermediate, _group_models):
        st.log(group.__name__.removeprefix("_group_"))
        group(st, out, written, summary, off_grid=off_grid)
    summary["timings_s"] = {"total": time.perf_counter() - t_start, **{k: round(v, 3) for k, v in st.timings.items()}}
    path = out / "chapter7_summary.json"
    write_text_atomic(path, json.dumps(_jsonable(summary), indent=2))
    written.append(path)
    return written


#: Off-grid cases: this many drawn at random over the grid's range, plus the spacings of
#: :data:`NEAR_ROTOR_SPACINGS` (where the profile changes fastest with d) at random σ, γ.
OFF_GRID_RANDOM = 30
NEAR_ROTOR_SPACINGS = (0.115, 0.13, 0.145, 0.165, 0.185)


def off_grid_cases(seed: int = 1) -> list[dict[str, float]]:
    """Parameter sets between the Chapter 7 grid points, as dotted keys of the dataset recipe.

    ``numpy.random.default_rng(seed)`` draws d ∈ (0.1, 2) (rounded to 0.005), σ ∈ (0.05, 0.15) (4
    decimals) and γ ∈ (5, 8) (3 decimals) :data:`OFF_GRID_RANDOM` times, then σ and γ for each d of
    :data:`NEAR_ROTOR_SPACINGS`.  Cases that fall on a grid point are redrawn.
    """
    rng = np.random.default_rng(seed)
    grid = {k: np.asarray(v) for k, v in CHAPTER7_GRID.items()}

    def on_grid(d, s, g):
        return all(np.isclose(grid[k], v).any() for k, v in (("spacing", d), ("sigma", s), ("lock_number", g)))

    cases: list[tuple[float, float, float]] = []
    spacings = [None] * OFF_GRID_RANDOM + list(NEAR_ROTOR_SPACINGS)
    for d_fixed in spacings:
        while True:
            d = d_fixed if d_fixed is not None else round(round(float(rng.uniform(0.1, 2.0)) / 0.005) * 0.005, 4)
            s, g = round(float(rng.uniform(0.05, 0.15)), 4), round(float(rng.uniform(5.0, 8.0)), 3)
            if not on_grid(d, s, g):
                break
        cases.append((d, s, g))
    return [{"model.spacing": d, "model.sigma": s, "model.lock_number": g} for d, s, g in cases]


def _shape_options_from(path: Path, recipe_base: dict) -> dict:
    """The shape models' (harmonics, blades, freestream, decay_states) from a dataset file's own base config."""
    import tomllib

    base = recipe_base
    try:
        import pyarrow.parquet as pq

        meta = json.loads(pq.read_schema(path).metadata[b"coaxflow"])
        base = tomllib.loads(meta["base_config_toml"])
    except (KeyError, TypeError, ValueError, OSError):
        pass
    model = base["model"]
    return {"harmonics": int(model["harmonics"]), "blades": int(model["blades"]), "freestream": float(model["freestream"]),
            "decay_states": int(model.get("states", 2))}


def chapter7_study(out_dir, *, progress: bool = False, quick: bool = False, data=None, workers: int | None = None) -> list[Path]:
    """``coaxflow reproduce chapter7``: the study on the finite-blade Chapter 7 dataset.

    The dataset is ``data`` (a parquet file made by ``coaxflow dataset chapter7``) or, when it is not
    given, ``out_dir/chapter7.parquet``, built there on first use (1,540 periodic steady states: minutes
    on two cores) and reused afterwards.  The off-grid table (:func:`off_grid_cases`, simulated by
    the same recipe) is cached as ``out_dir/chapter7_off_grid.parquet``.  The shape models take
    Q, M and v from the dataset's base configuration.  ``quick`` runs the smoke version on the
    infinite-blade stand-in instead (seconds), labelled as such in the summary.
    """
    from coaxflow.dataset import build, chapter7_recipe, provenance, sample_cases, write_parquet

    out = owned_directory(out_dir, "study folder")
    if quick:
        return reproduce_chapter7(out, progress=progress, quick=True)
    recipe = chapter7_recipe()
    extra: list[Path] = []
    if data is None:
        data = out / "chapter7.parquet"
        if not data.is_file():
            rows, result = build(recipe, workers=workers, progress=progress)
            write_parquet(rows, data, provenance(recipe, result))
            extra.append(data)
    data = Path(data)
    off_path = out / "chapter7_off_grid.parquet"
    if not off_path.is_file():
        cases = off_grid_cases()
        off = sample_cases(recipe, cases, progress=progress)
        write_parquet(off, off_path, {"recipe": recipe.name, "cases_json": json.dumps(cases)})
        extra.append(off_path)
    return extra + reproduce_chapter7(out, data=data, progress=progress, shape_options=_shape_options_from(data, recipe.base),
                                      off_grid=off_path)


def _describe(frame, standin: bool) -> dict:
    cases = frame.groupby(["spacing", "sigma", "lock_number"]).ngroups
    desc = {"source": str(frame.attrs.get("source", "stand-in" if standin else "given table")),
            "stand_in": bool(standin), "rows": int(len(frame)), "cases": int(cases),
            "radii": int(frame["r"].nunique())}
    for c in ("r", "spacing", "sigma", "lock_number", TARGET):
        desc[f"{c}_range"] = [float(frame[c].min()), float(frame[c].max())]
    return desc


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


# ----------------------------------------------------------------------------------------------- figures
def _save(fig, path: Path, written: list[Path]) -> None:
    from coaxflow.plots import save

    written.append(save(fig, path))


def _plt():
    import matplotlib.pyplot as plt

    return plt


def _case_mask(st: _Study, spacing: float, sigma: float, lock_number: float) -> np.ndarray:
    """Rows of the grid case nearest to (d, σ, γ)."""
    f = st.f
    pick = {}
    for col, v in (("spacing", spacing), ("sigma", sigma), ("lock_number", lock_number)):
        vals = np.unique(f[col].to_numpy())
        pick[col] = vals[np.argmin(np.abs(vals - v))]
    return ((f.spacing == pick["spacing"]) & (f.sigma == pick["sigma"]) & (f.lock_number == pick["lock_number"])).to_numpy()


def _case_label(st: _Study, mask) -> str:
    row = st.f[mask].iloc[0]
    return f"d = {row.spacing:g}, γ = {row.lock_number:g}, σ = {row.sigma:g}"


def _profile(st: _Study, ax, model, test_mask, *, title: str, trees=None) -> None:
    """Actual V_L over r̄ at CASE, the model's prediction at every radius, the test radii marked."""
    cm = _case_mask(st, **CASE)
    rows = st.f[cm]
    r = rows.r.to_numpy()
    pred = model.predict(rows, trees=trees) if trees else model.predict(rows)
    t = test_mask[cm]
    ax.plot(r, rows[TARGET], "k-", lw=1.2, label="actual")
    ax.plot(r[~t], pred[~t], "o", ms=3, mfc="none", color="C0", label="predicted (training radii)")
    ax.plot(r[t], pred[t], "x", ms=4, color="C3", label="predicted (test radii)")
    ax.set(title=f"{title}\n{_case_label(st, cm)}", xlabel="r̄", ylabel="V_L")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def _pred_vs_actual(ax, pred, true, title):
    ax.plot(true, pred, ".", ms=1.5, alpha=0.5)
    lo, hi = float(min(true.min(), pred.min())), float(max(true.max(), pred.max()))
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
    ax.set(title=title, xlabel="actual V_L", ylabel="predicted V_L")
    ax.grid(alpha=0.3)


def _across_rotor(st: _Study, model, mask, title, path, written, trees=None):
    plt = _plt()
    rows = st.f[mask]
    pred = model.predict(rows, trees=trees) if trees else model.predict(rows)
    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    ax.plot(rows.r, rows[TARGET], ".", ms=2, color="0.6", label="actual")
    ax.plot(rows.r, pred, ".", ms=1.5, color="C3", alpha=0.6, label="predicted")
    ax.set(title=title, xlabel="r̄", ylabel="V_L")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, markerscale=4)
    _save(fig, path, written)


def _grid_figure(st: _Study, grids: list[tuple[str, np.ndarray, bool]], title: str, path, written):
    """One row per (label, L2[MD, LR, NT], trimmed scale); one heat map MD × NT per LR."""
    plt = _plt()
    p = st.plan
    nl = len(p.learning_rate)
    fig, axes = plt.subplots(len(grids), nl, figsize=(2.6 * nl + 1, 2.3 * len(grids) + 0.6), constrained_layout=True,
                             squeeze=False)
    for row, (label, L2, trimmed) in enumerate(grids):
        lo = float(np.nanmin(L2))
        vmin, vmax = (lo, 3.0 * lo) if trimmed else (lo, float(np.nanmax(L2)))
        for j, lr in enumerate(p.learning_rate):
            ax = axes[row, j]
            im = ax.imshow(L2[:, j, :], origin="lower", aspect="auto", cmap="viridis",
                           norm=_lognorm(vmin, vmax) if not trimmed else None, vmin=vmin if trimmed else None,
                           vmax=vmax if trimmed else None)
            ax.set_xticks(range(len(p.trees)), [str(t) for t in p.trees], fontsize=7)
            ax.set_yticks(range(len(p.max_depth)), [str(m) for m in p.max_depth], fontsize=7)
            ax.set_title(f"{label}, LR = {lr:g}", fontsize=8)
            if row == len(grids) - 1:
                ax.set_xlabel("NT")
            if j == 0:
                ax.set_ylabel("MD")
        fig.colorbar(im, ax=axes[row, :].tolist(), label="L2" + (" (scale trimmed to [min, 3·min])" if trimmed else ""),
                     shrink=0.9)
    fig.suptitle(title)
    _save(fig, path, written)


def _lognorm(vmin, vmax):
    from matplotlib.colors import LogNorm

    return LogNorm(vmin=max(vmin, 1e-300), vmax=max(vmax, vmin * 1.0001, 1e-300))


# ----------------------------------------------------------------------------------------------- groups
def _group_data(st: _Study, out, written, summary, **_):
    """Figs. 7-1 (features against V_L) and 7-8 (the spread of a 2 % training sample)."""
    plt = _plt()
    rng = np.random.default_rng(SEED)
    for num, frac, name in ((1, 1.0, "features"), (8, 0.02, "spread_2pct_training")):
        n = len(st.f)
        take = rng.permutation(n)[: max(1, int(round(frac * n)))] if frac < 1 else np.arange(n)
        if len(take) > 20000:
            take = rng.permutation(take)[:20000]
        rows = st.f.iloc[np.sort(take)]
        fig, axes = plt.subplots(1, 4, figsize=(14, 3.4), constrained_layout=True)
        for ax, col in zip(axes, FEATURES):
            ax.plot(rows[col], rows[TARGET], ".", ms=1.5, alpha=0.4)
            ax.set(xlabel=col, ylabel="V_L")
            ax.grid(alpha=0.3)
        what = "all rows" if frac == 1 else f"a {frac:.0%} training sample ({len(take)} rows)"
        fig.suptitle(f"Fig. 7-{num}: dataset variables against the lower-disk velocity, {what}")
        _save(fig, out / f"fig7_{num:02d}_{name}.png", written)
    summary["fig7_8_training_rows_2pct"] = int(round(0.02 * len(st.f)))


def _group_random(st: _Study, out, written, summary, **_):
    """Figs. 7-2 to 7-7, 7-9 to 7-19 and Table 7-1: random train-test splits."""
    plt = _plt()
    p = st.plan
    sets = _sets(p)
    # Fig. 7-4: MD × LR × NT at 20, 50, 80 % test size (and Figs. 7-9, 7-10 from the 20 % grid)
    grids = {}
    for ts in p.grid_test_sizes:
        train, test = st.random_split(ts)
        grids[ts] = st.grid(f"random:{ts:g}", train, {"test": test})["test"]
    rows = [(f"{round(100 * p.grid_test_sizes[0])} % test", grids[p.grid_test_sizes[0]], False)]
    rows += [(f"{round(100 * ts)} % test", grids[ts], True) for ts in p.grid_test_sizes]
    _grid_figure(st, rows, "Fig. 7-4: L2 norm over max depth × learning rate × trees", out / "fig7_04_grid.png", written)
    best = {}
    for ts, L2 in grids.items():
        i, j, k = np.unravel_index(np.nanargmin(L2), L2.shape)
        best[f"{ts:g}"] = {"max_depth": p.max_depth[i], "learning_rate": p.learning_rate[j], "trees": p.trees[k],
                           "l2_norm": float(L2[i, j, k])}
    summary["fig7_4_grid"] = {"max_depth": p.max_depth, "learning_rate": p.learning_rate, "trees": p.trees,
                              "l2_norm": {f"{ts:g}": L2 for ts, L2 in grids.items()}, "best": best,
                              "printed_best": {"0.2": "MD 10, LR 0.05, NT 200", "0.5": "MD 10, LR 0.05, NT 1000",
                                               "0.8": "MD 10, LR 0.05, NT 1000"}}
    g20 = grids[p.grid_test_sizes[0]]
    for num, fixed, axis_name in ((9, "max_depth", "learning_rate"), (10, "learning_rate", "max_depth")):
        values = (5, 10) if fixed == "max_depth" else (0.05, 0.1)
        values = [v for v in values if v in getattr(p, fixed)] or list(getattr(p, fixed))[-2:]
        fig, axes = plt.subplots(1, len(values), figsize=(5.5 * len(values), 3.8), constrained_layout=True, squeeze=False)
        for ax, v in zip(axes[0], values):
            fi = getattr(p, fixed).index(v)
            for oi, ov in enumerate(getattr(p, axis_name)):
                curve = g20[fi, oi] if fixed == "max_depth" else g20[oi, fi]
                ax.semilogy(p.trees, curve, "o-", ms=3, label=f"{'LR' if axis_name == 'learning_rate' else 'MD'} = {ov:g}")
            ax.set(title=f"{'MD' if fixed == 'max_depth' else 'LR'} = {v:g}, {round(100 * p.grid_test_sizes[0])} % test",
                   xlabel="NT", ylabel="L2")
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=7)
        fig.suptitle(f"Fig. 7-{num}: L2 against NT with {'MD' if fixed == 'max_depth' else 'LR'} fixed")
        _save(fig, out / f"fig7_{num:02d}_fixed_{'md' if fixed == 'max_depth' else 'lr'}.png", written)

    # Figs. 7-5 to 7-7: the four (MD, LR) of Table 7-1 over test sizes 10-90 %, read at every NT
    by_set = {k: np.empty((len(p.test_sizes), len(p.trees))) for k in sets}
    for a, ts in enumerate(p.test_sizes):
        train, test = st.random_split(ts)
        for k, s in sets.items():
            by_set[k][a] = st.l2_by_trees(st.booster(s["max_depth"], s["learning_rate"], f"random:{ts:g}", train), test)
    summary["fig7_5_test_size"] = {"test_sizes": p.test_sizes, "trees": p.trees,
                                   "l2_norm": {str(k): v for k, v in by_set.items()}}
    for num, keys, zoom in ((5, tuple(sets), False), (6, (3, 4), True)):
        fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys), 3.6), constrained_layout=True, squeeze=False)
        for ax, k in zip(axes[0], keys):
            L2 = by_set[k]
            for c, nt in enumerate(p.trees):
                ax.plot(100 * np.asarray(p.test_sizes), L2[:, c], "o-", ms=3, label=f"NT = {nt}")
            if zoom:  # the better-performing NT only (Fig. 7-6)
                good = L2[:, -2:]
                ax.set_ylim(0.9 * good.min(), 1.1 * good.max())
            s = sets[k]
            ax.set(title=f"set {k}: MD = {s['max_depth']}, LR = {s['learning_rate']:g}", xlabel="test size (%)", ylabel="L2")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)
        fig.suptitle(f"Fig. 7-{num}: L2 norm against test size" + (" (rescaled, sets 3 and 4)" if zoom else ""))
        _save(fig, out / f"fig7_{num:02d}_test_size{'_sets34' if zoom else ''}.png", written)
    fig, axes = plt.subplots(1, len(sets), figsize=(4.2 * len(sets), 3.6), constrained_layout=True, squeeze=False)
    for ax, (k, s) in zip(axes[0], sets.items()):
        for ts in PRINTED_TEST_SIZES:
            if ts in p.test_sizes:
                ax.semilogy(p.trees, by_set[k][p.test_sizes.index(ts)], "o-", ms=3, label=f"{round(100 * ts)} % test")
        ax.set(title=f"set {k}: MD = {s['max_depth']}, LR = {s['learning_rate']:g}", xlabel="NT", ylabel="L2")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle("Fig. 7-7: L2 norm against the number of trees")
    _save(fig, out / "fig7_07_trees.png", written)

    # Table 7-1 (each set at its own NT) and Figs. 7-11 to 7-19
    table = []
    models = {}
    for k, s in sets.items():
        ours = []
        for ts in PRINTED_TEST_SIZES:
            train, test = st.random_split(ts)
            m = st.booster(s["max_depth"], s["learning_rate"], f"random:{ts:g}", train)
            models[(k, ts)] = (m, test)
            pred = m.predict(st.f[test], trees=s["trees"])
            ours.append(metrics(pred, st.y[test], n_train=int(train.sum())))
        table.append({"set": k, "MD": s["max_depth"], "LR": s["learning_rate"], "NT": s["trees"],
                      "l2_printed": TABLE_7_1[k]["l2_printed"], "l2_ours": [o["l2_norm"] for o in ours],
                      "rmse_ours": [o["rmse"] for o in ours], "n_test": [o["n_test"] for o in ours]})
    summary["table_7_1"] = {"test_sizes": PRINTED_TEST_SIZES, "rows": table,
                            "note": "L2 = √Σ(pred − true)² grows with √n_test and the size of V_L, so only the "
                                    "ordering of the sets compares across datasets"}
    fig, axes = plt.subplots(len(sets), 3, figsize=(11, 3.2 * len(sets)), constrained_layout=True)
    for a, k in enumerate(sets):
        for b, ts in enumerate(PRINTED_TEST_SIZES):
            m, test = models[(k, ts)]
            _pred_vs_actual(axes[a, b], m.predict(st.f[test], trees=sets[k]["trees"]), st.y[test],
                            f"set {k}, {round(100 * ts)} % test")
    fig.suptitle("Fig. 7-11: predicted against actual velocity, the four hyperparameter sets")
    _save(fig, out / "fig7_11_pred_vs_actual.png", written)
    for num, k in ((12, 1), (13, 4)):
        m, test = models[(k, 0.2)]
        _across_rotor(st, m, test, f"Fig. 7-{num}: actual and predicted test velocities across the rotor, set {k}, 20 % test",
                      out / f"fig7_{num}_across_rotor_set{k}.png", written, trees=sets[k]["trees"])
    for num, k, ts in ((14, 1, 0.2), (15, 1, 0.5), (16, 1, 0.8), (17, 2, 0.2), (18, 3, 0.2), (19, 4, 0.2)):
        m, test = models[(k, ts)]
        fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
        _profile(st, ax, m, test, title=f"Fig. 7-{num}: set {k}, {round(100 * ts)} % test", trees=sets[k]["trees"])
        _save(fig, out / f"fig7_{num}_profile_set{k}_test{round(100 * ts)}.png", written)
    # Figs. 7-2 and 7-3: an over- and an underfit example
    plot_case = _case_mask(st, **CASE)
    sample_train, _ = st.random_split(0.98)
    deep = st.booster(10, 0.15, "random:0.98", sample_train)
    fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
    _profile(st, ax, deep, ~sample_train, title="Fig. 7-2: deep trees (MD 10, LR 0.15) on a 2 % training sample",
             trees=max(p.trees))
    _save(fig, out / "fig7_02_overfit_example.png", written)
    train20, test20 = st.random_split(0.2)
    under = st.booster(2, 0.15, "random:0.2", train20)
    fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
    _profile(st, ax, under, test20, title=f"Fig. 7-3: stumps of depth 2, LR 0.15, NT = {p.trees[0]} (underfit)",
             trees=p.trees[0])
    _save(fig, out / "fig7_03_underfit_example.png", written)
    summary["fig7_2_3"] = {"case": _case_label(st, plot_case),
                           "overfit_l2_on_case": float(np.linalg.norm(deep.predict(st.f[plot_case], trees=max(p.trees)) - st.y[plot_case])),
                           "underfit_l2_on_case": float(np.linalg.norm(under.predict(st.f[plot_case], trees=p.trees[0]) - st.y[plot_case]))}


def _group_intermediate(st: _Study, out, written, summary, **_):
    """Figs. 7-20 to 7-36: training on every Δr̄-th radius, testing on the radii between (§7.4.2)."""
    plt = _plt()
    p = st.plan
    sets = _sets(p)
    res = {}
    for step in p.steps:
        train, held, inter = st.intermediate(step)
        key = f"intermediate:{step:g}"
        no_tip = inter & (st.f.r.to_numpy() <= 0.9 + 1e-9)
        per_set = {}
        for k, s in sets.items():
            m = st.booster(s["max_depth"], s["learning_rate"], key, train)
            nt = s["trees"]
            per_set[str(k)] = {
                "train_test": metrics(m.predict(st.f[held], trees=nt), st.y[held], n_train=int(train.sum())),
                "intermediate": metrics(m.predict(st.f[inter], trees=nt), st.y[inter], n_train=int(train.sum())),
                "intermediate_r_le_0.9": metrics(m.predict(st.f[no_tip], trees=nt), st.y[no_tip]),
            }
        res[f"{step:g}"] = {"sets": per_set}
        if step == p.grid_step:
            g = st.grid(key, train, {"train_test": held, "intermediate": inter})
            res[f"{step:g}"]["grid"] = {"l2_norm": g}
            for num, name, label in ((20, "train_test", "test data from the training set"),
                                     (21, "intermediate", "intermediate values")):
                _grid_figure(st, [(f"Δr̄ = {step:g}", g[name], False), (f"Δr̄ = {step:g}", g[name], True)],
                             f"Fig. 7-{num}: L2 norm of {label}, Δr̄ = {step:g}", out / f"fig7_{num}_grid_{name}_dr{step:g}.png",
                             written)
                i, j, kk = np.unravel_index(np.nanargmin(g[name]), g[name].shape)
                res[f"{step:g}"][f"best_{name}"] = {"max_depth": p.max_depth[i], "learning_rate": p.learning_rate[j],
                                                    "trees": p.trees[kk], "l2_norm": float(g[name][i, j, kk])}
            m3 = st.booster(sets[3]["max_depth"], sets[3]["learning_rate"], key, train)
            nt3 = sets[3]["trees"]
            fig, ax = plt.subplots(figsize=(5, 4.5), constrained_layout=True)
            _pred_vs_actual(ax, m3.predict(st.f[held], trees=nt3), st.y[held], "Fig. 7-22: set 3, test data from training set")
            _save(fig, out / f"fig7_22_pred_vs_actual_train_test_set3_dr{step:g}.png", written)
            for num, k in ((23, 1), (24, 3)):
                m = st.booster(sets[k]["max_depth"], sets[k]["learning_rate"], key, train)
                _across_rotor(st, m, held, f"Fig. 7-{num}: test data from training set across the rotor, set {k}",
                              out / f"fig7_{num}_across_rotor_train_test_set{k}_dr{step:g}.png", written, trees=sets[k]["trees"])
            for num, k in zip(range(25, 29), (1, 2, 3, 4)):
                m = st.booster(sets[k]["max_depth"], sets[k]["learning_rate"], key, train)
                fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
                _profile(st, ax, m, held, title=f"Fig. 7-{num}: set {k}, test data from training set, Δr̄ = {step:g}",
                         trees=sets[k]["trees"])
                _save(fig, out / f"fig7_{num}_profile_train_test_set{k}_dr{step:g}.png", written)
            fig, ax = plt.subplots(figsize=(5, 4.5), constrained_layout=True)
            _pred_vs_actual(ax, m3.predict(st.f[inter], trees=nt3), st.y[inter], "Fig. 7-29: set 3, intermediate values")
            _save(fig, out / f"fig7_29_pred_vs_actual_intermediate_set3_dr{step:g}.png", written)
            for num, k in ((30, 1), (31, 3)):
                m = st.booster(sets[k]["max_depth"], sets[k]["learning_rate"], key, train)
                _across_rotor(st, m, inter, f"Fig. 7-{num}: intermediate values across the rotor, set {k}, Δr̄ = {step:g}",
                              out / f"fig7_{num}_across_rotor_intermediate_set{k}_dr{step:g}.png", written,
                              trees=sets[k]["trees"])
            # Fig. 7-35's caption prints set 1; its text (and the sequence) make it set 4
            for num, k in zip(range(32, 36), (1, 2, 3, 4)):
                m = st.booster(sets[k]["max_depth"], sets[k]["learning_rate"], key, train)
                fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
                _profile(st, ax, m, inter, title=f"Fig. 7-{num}: set {k}, intermediate values, Δr̄ = {step:g}",
                         trees=sets[k]["trees"])
                _save(fig, out / f"fig7_{num}_profile_intermediate_set{k}_dr{step:g}.png", written)
        if step == 0.05:
            m = st.booster(sets[3]["max_depth"], sets[3]["learning_rate"], key, train)
            fig, ax = plt.subplots(figsize=(6.5, 4.2), constrained_layout=True)
            _profile(st, ax, m, inter, title=f"Fig. 7-36: set 3, intermediate values, Δr̄ = {step:g}", trees=sets[3]["trees"])
            _save(fig, out / "fig7_36_profile_intermediate_set3_dr0.05.png", written)
    summary["intermediate"] = res
    summary["intermediate_printed"] = {"best_l2_dr0.02": 7.5, "best_l2_dr0.02_without_r_0.91_to_1": 2.95,
                                       "best_set_dr0.02": 3}


def _group_models(st: _Study, out, written, summary, *, off_grid=None):
    """Every registered model side by side: splits, predicted vs actual, profiles, error maps, off-grid."""
    plt = _plt()
    p = st.plan
    sets = _sets(p)
    splits = ["random:0.2", *[f"intermediate:{s:g}" for s in p.steps]]
    fitted: dict[tuple[str, str], tuple] = {}
    results: dict[str, dict] = {}
    names = [n for n, info in MODELS.items() if info.levels == 1]  # the models of one table (not multi-fidelity)
    for name in names:
        results[name] = {}
        for sp in splits:
            train, test = parse_split(sp).masks(st.f, SEED)
            t0 = time.perf_counter()
            if name == "xgboost":  # the best Table 7-1 set on this split's test rows (and its NT)
                best = None
                for k, s in sets.items():
                    m = st.booster(s["max_depth"], s["learning_rate"], sp if sp.startswith("random") else f"models {sp}", train)
                    l2 = float(np.linalg.norm(m.predict(st.f[test], trees=s["trees"]) - st.y[test]))
                    if best is None or l2 < best[0]:
                        best = (l2, k, m, s["trees"])
                _, k, m, nt = best
                pred = m.predict(st.f[test], trees=nt)
                extra = {"set": k}
                predict = (lambda mm, n: (lambda fr: mm.predict(fr, trees=n)))(m, nt)
            else:
                m = create(name, seed=SEED, **st.shape_options)
                m.fit(st.f[train])
                pred = m.predict(st.f[test])
                extra = {k_: m.info[k_] for k_ in ("states_used", "shape_functions", "kernel") if k_ in m.info}
                predict = m.predict
            results[name][sp] = metrics(pred, st.y[test], n_train=int(train.sum())) | extra | {
                "seconds": time.perf_counter() - t0}
            fitted[(name, sp)] = (predict, train, test)
    base = "intermediate:0.05" if "intermediate:0.05" in splits else splits[-1]
    summary["models"] = results
    summary["better_than_xgboost"] = {
        sp: {name: results["xgboost"][sp]["l2_norm"] / max(results[name][sp]["l2_norm"], 1e-300)
             for name in names if name != "xgboost"} for sp in splits}
    # predicted vs actual on the intermediate values, side by side
    fig, axes = plt.subplots(1, len(names), figsize=(4.4 * len(names), 4.2), constrained_layout=True, squeeze=False)
    for ax, name in zip(axes[0], names):
        predict, train, test = fitted[(name, base)]
        _pred_vs_actual(ax, predict(st.f[test]), st.y[test], f"{name}: L2 = {results[name][base]['l2_norm']:.3g}")
    fig.suptitle(f"Predicted against actual V_L on the held-out rows of {base}")
    _save(fig, out / "models_pred_vs_actual.png", written)
    # profiles at d = 0.2, γ = 5, σ = 0.1
    fig, axes = plt.subplots(len(splits), len(names), figsize=(4.6 * len(names), 3.4 * len(splits)),
                             constrained_layout=True, squeeze=False)
    cm = _case_mask(st, **CASE)
    rows = st.f[cm]
    for a, sp in enumerate(splits):
        for b, name in enumerate(names):
            predict, train, test = fitted[(name, sp)]
            ax = axes[a, b]
            pred = predict(rows)
            t = test[cm]
            ax.plot(rows.r, rows[TARGET], "k-", lw=1.2, label="actual")
            ax.plot(rows.r[~t], pred[~t], "o", ms=3, mfc="none", color="C0", label="training radii")
            ax.plot(rows.r[t], pred[t], "x", ms=4, color="C3", label="test radii")
            err = float(np.linalg.norm(pred[t] - rows[TARGET].to_numpy()[t])) if t.any() else float("nan")
            ax.set(title=f"{name}, {sp}: L2 on this case {err:.2g}", xlabel="r̄", ylabel="V_L")
            ax.title.set_fontsize(8)
            ax.grid(alpha=0.3)
            if a == 0 and b == 0:
                ax.legend(fontsize=7)
    fig.suptitle(f"V_L over r̄ at {_case_label(st, cm)}, each model and split")
    _save(fig, out / "models_profiles_d0.2.png", written)
    # error maps over (d, σ): relative L2 over r̄ of each case's held-out rows, at the γ nearest 5
    gam = np.unique(st.f.lock_number)[np.argmin(np.abs(np.unique(st.f.lock_number) - CASE["lock_number"]))]
    ds, ss = np.unique(st.f.spacing), np.unique(st.f.sigma)
    maps = {}
    for name in names:
        predict, train, test = fitted[(name, base)]
        sel = test & (st.f.lock_number.to_numpy() == gam)
        rows = st.f[sel]
        e = predict(rows) - rows[TARGET].to_numpy()
        grid = np.full((len(ss), len(ds)), np.nan)
        for (d, s), g in rows.assign(e=e).groupby(["spacing", "sigma"]):
            grid[np.searchsorted(ss, s), np.searchsorted(ds, d)] = np.linalg.norm(g.e) / np.linalg.norm(g[TARGET])
        maps[name] = grid
    allv = np.concatenate([m[np.isfinite(m)] for m in maps.values()])
    vmin, vmax = max(float(allv[allv > 0].min()) if (allv > 0).any() else 1e-16, 1e-16), max(float(allv.max()), 1e-15)
    fig, axes = plt.subplots(1, len(names), figsize=(4.4 * len(names), 3.8), constrained_layout=True, squeeze=False)
    for ax, name in zip(axes[0], names):
        im = ax.pcolormesh(ds, ss, np.where(maps[name] > 0, maps[name], vmin), norm=_lognorm(vmin, vmax), cmap="magma",
                           shading="nearest")
        ax.set(title=f"{name}", xlabel="d", ylabel="σ")
    fig.colorbar(im, ax=axes[0].tolist(), label="relative L2 over the held-out r̄ of each case")
    fig.suptitle(f"Error over (d, σ) at γ = {gam:g}, {base}")
    _save(fig, out / "models_error_maps.png", written)
    summary["error_maps"] = {"split": base, "lock_number": float(gam), "spacing": ds, "sigma": ss,
                             "relative_l2": maps}
    # off the grid: new (d, σ, γ) simulated directly, relative L2 over r̄ per case
    if off_grid is not None and len(off_grid):
        check_frame(off_grid, (*FEATURES, TARGET), what="off-grid data")
        off = {}
        keys = ["spacing", "sigma", "lock_number"]
        cases = off_grid.groupby(keys).ngroups
        for name in names:
            per = {}
            for sp in splits:
                predict, _, _ = fitted[(name, sp)]
                e = predict(off_grid) - off_grid[TARGET].to_numpy()
                rel = [float(np.linalg.norm(g.e) / np.linalg.norm(g[TARGET]))
                       for _, g in off_grid.assign(e=e).groupby(keys)]
                per[sp] = {"max": max(rel), "median": float(np.median(rel)), "per_case": rel}
            off[name] = per
        case_list = [list(k) for k, _ in off_grid.groupby(keys)]
        summary["off_grid"] = {"cases": case_list, "n_cases": int(cases), "relative_l2_over_r": off,
                               "target": "below 1 % for the better model"}
        fig, axes = plt.subplots(1, len(splits), figsize=(4.6 * len(splits), 3.6), constrained_layout=True, squeeze=False)
        x = np.arange(cases)
        w = 0.8 / len(names)
        for ax, sp in zip(axes[0], splits):
            for b, name in enumerate(names):
                ax.bar(x + b * w, np.maximum(off[name][sp]["per_case"], 1e-16), w, label=name)
            ax.set_yscale("log")
            ax.axhline(0.01, color="k", lw=0.8, ls="--")
            ax.set(title=f"trained on {sp}", xlabel="off-grid case", ylabel="relative L2 over r̄")
            ax.legend(fontsize=7)
        fig.suptitle("Cases off the training grid, simulated directly (dashed: 1 %)")
        _save(fig, out / "models_off_grid.png", written)
