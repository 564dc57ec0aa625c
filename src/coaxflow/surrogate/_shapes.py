"""Structured surrogates: the lower-disk velocity as a finite sum of the inflow shape functions.

Physics (eqs. 5.28 and 5.30, 4.13 and 4.17).  On the lower disk V_L = V_LL + V_LU, and at a fixed
azimuth and time every term is a state or co-state times a radial shape function:

* on-disk shapes P̄ₙᵐ(ν_on(r̄)), ν_on = √(1 − r̄²): the lower rotor's own states, the upper rotor's
  delayed states and the co-states δ(t − d̄ | t);
* off-disk shapes P̄ₙᵐ(ν_off)Q̄ₙᵐ(iη_off) of the point r̄ a distance d above the disk: the co-states
  δ(t | t) of the upper rotor seen at the adjoint point.

The factors cos(mψ), sin(mψ) are constants at a fixed azimuth, so for every case (d, σ, γ) the profile
V_L(r̄) lies in the span of 2·H·N known functions of r̄ (H harmonics, N states each) that depend on
the case only through d.  In axial flow with Q identical blades only harmonics m that are multiples
of Q are excited (Chapter 5; issue 8's symmetry check), so the default keeps m ∈ {0, Q, 2Q, …} ≤ M.

Model (three stages, no hand-written learner):

1. **Per case, in r̄** — least squares of that case's training rows on the shapes at its d (columns
   scaled to unit norm, SVD truncated at ``rcond``), giving the profile at ``reference_radii`` radii
   r̄ = sin θ, θ uniform in [0, π/2] (dense near the rim, where the off-disk field of a close disk
   changes on the scale √d, docs/matrices.md §5).  Interpolation in r̄ is exact by construction
   whenever the data lies in the span.
2. **Across cases** — the reference profiles (centred, compressed by an SVD) as a smooth function of
   the case parameters, d entering as log d (or √d), through the co-state window decays e^{−μd}
   (:func:`window_decay_rates`) and, for bases with harmonics m > 0, through the delay phase cos, sin(kQd/v); each
   input scaled to [0, 1]: a radial-basis-function
   spline (scipy) or a Gaussian process (scikit-learn), chosen by the subclass.
3. **Prediction** — the predicted reference profile of a query case is projected back onto the shapes
   at the query's own d, which are then evaluated at the requested radii.

``states = "auto"`` picks N by 5-fold cross-validation over the training radii of up to 64 cases:
the smallest N whose held-out error is within 10 % of the best.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from coaxflow.surrogate._base import Param, Surrogate
from coaxflow.surrogate.data import SurrogateError

__all__ = ["RadialShapes", "ShapeSurrogate", "resolved_rates"]

_AUTO_CASES = 64
_AUTO_FOLDS = 5
_AUTO_SLACK = 1.10


class RadialShapes:
    """The 2·H·N radial functions of one basis: on-disk P̄ₙᵐ(ν_on), then off-disk P̄ₙᵐQ̄ₙᵐ at d."""

    def __init__(self, harmonics: int, blades: int, states: int):
        from coaxflow.basis import InflowBasis

        self.basis = InflowBasis(max_harmonic=int(harmonics), states_per_harmonic=int(states))
        self.shapes = tuple((m, n) for (m, n) in self.basis.shapes if m % int(blades) == 0)
        cos = self.basis.cos_index
        first_state = {int(self.basis.shape_index[i]): int(i) for i in cos}
        self._cols = np.array([first_state[self.basis.shapes.index(s)] for s in self.shapes], dtype=int)

    @property
    def size(self) -> int:
        return 2 * len(self.shapes)

    @property
    def labels(self) -> tuple[str, ...]:
        return tuple(f"on:P{n}^{m}" for m, n in self.shapes) + tuple(f"off:PQ{n}^{m}" for m, n in self.shapes)

    def on(self, r: np.ndarray) -> np.ndarray:
        """P̄ₙᵐ(ν_on(r̄)) at ψ = 0 (eq. 5.28), shape (len(r), H·N)."""
        from coaxflow.coupling import on_disk_shapes

        r = np.asarray(r, dtype=float)
        return on_disk_shapes(self.basis, r, np.zeros_like(r))[..., self._cols]

    def off(self, r: np.ndarray, d: float) -> np.ndarray:
        """P̄ₙᵐ(ν_off)Q̄ₙᵐ(iη_off) at the point r̄, d above the source disk, ψ = 0 (eq. 5.30)."""
        from coaxflow.coupling import off_disk_shapes

        r = np.asarray(r, dtype=float)
        return off_disk_shapes(self.basis, r, np.zeros_like(r), float(d))[..., self._cols]

    def design(self, r, d: float) -> np.ndarray:
        return np.hstack([self.on(r), self.off(r, d)])


@lru_cache(maxsize=64)
def _shapes(harmonics: int, blades: int, states: int) -> RadialShapes:
    return RadialShapes(harmonics, blades, states)


@lru_cache(maxsize=64)
def window_decay_rates(harmonics: int, blades: int, states: int) -> tuple[float, ...]:
    """Decay rates μ (per unit spacing d) of the upper rotor's co-state window at its far end.

    The co-states obey −δ* + Λ_v δ = K f with Λ_v = v M⁻¹D in axial flow (eqs. 2.42, 2.45, 3.4),
    so the window of length d̄ = d/v (eqs. 3.35–3.36) weighs the load history by e^{−Λ_v u},
    u ≤ d̄: at its far end e^{−M⁻¹D d}, whatever v.  Returns the distinct eigenvalues of M⁻¹D
    (real, positive) on the cosine states of the harmonics m = 0, Q, 2Q, … ≤ M (the ones an axial
    rotor with Q blades excites; ``blades = 1`` keeps every m) of the basis with ``states`` states
    per harmonic, in increasing order.  M⁻¹D is block-diagonal in m, so each block is solved alone.
    """
    from coaxflow.basis import InflowBasis
    from coaxflow.matrices import galerkin

    basis = InflowBasis(max_harmonic=int(harmonics), states_per_harmonic=int(states))
    A = galerkin(basis, warn=False).inflow_operator()  # M⁻¹D (χ = 0)
    rates: list[float] = []
    for m in range(0, int(harmonics) + 1, int(blades)):
        idx = np.flatnonzero((basis.m == m) & basis.is_cos)
        mu = np.linalg.eigvals(A[np.ix_(idx, idx)])
        if np.any(np.abs(mu.imag) > 1e-9 * np.abs(mu)) or np.any(mu.real <= 0.0):
            raise SurrogateError(f"window decays: M⁻¹D of harmonic {m} with {states} states has eigenvalues "
                                 f"{np.round(mu, 6).tolist()}, not real and positive")
        rates.extend(float(x) for x in mu.real)
    out: list[float] = []
    for x in sorted(rates):  # distinct to 1e-9 relative (the sine block repeats the cosine one)
        if not out or x > out[-1] * (1.0 + 1e-9):
            out.append(x)
    return tuple(out)


def resolved_rates(rates, spacings) -> tuple[float, ...]:
    """The decay rates μ (per unit d) whose e^{−μd} the training spacings resolve.

    Between the two smallest distinct spacings d₁ < d₂, where every decay changes fastest, an
    input e^{−μd} falls by e^{−μ(d₂ − d₁)}.  A regressor sees such an input at only those two
    values with anything between them; it interpolates it no better than it would a step.  So
    only μ (d₂ − d₁) ≤ 1 is kept (at most e-fold between neighbours).  On the Chapter 7 grid
    (d₂ − d₁ = 0.1) that keeps μ ≤ 10: 2.06, 5.01 and 6.87 of the M = 12 basis's ten rates.
    A single spacing resolves no decay (the input would be a constant).
    """
    d = np.unique(np.asarray(spacings, dtype=float))
    if d.size < 2:
        return ()
    gap = float(d[1] - d[0])
    return tuple(float(mu) for mu in rates if mu * gap <= 1.0)


def reference_radii(k: int) -> np.ndarray:
    """r̄ = sin θ at k points θ uniform in [0, π/2] (both ends included)."""
    return np.sin(np.linspace(0.0, 0.5 * math.pi, int(k)))


def _solve(X: np.ndarray, Y: np.ndarray, rcond: float) -> np.ndarray:
    """Least-squares coefficients of Y (n × k) on X (n × p), columns scaled to unit norm."""
    s = np.linalg.norm(X, axis=0)
    s[s == 0.0] = 1.0
    c, *_ = np.linalg.lstsq(X / s, Y, rcond=rcond)
    return c / s[:, None] if c.ndim == 2 else c / s


class _Cases:
    """The distinct parameter tuples of a table (all features but r̄) and their rows, sorted by r̄."""

    def __init__(self, X: np.ndarray, r_col: int):
        self.r_col = r_col
        self.p_cols = [j for j in range(X.shape[1]) if j != r_col]
        params = X[:, self.p_cols]
        self.params, inverse = np.unique(params, axis=0, return_inverse=True)
        inverse = np.asarray(inverse).ravel()
        order = np.lexsort((X[:, r_col], inverse))
        bounds = np.searchsorted(inverse[order], np.arange(len(self.params) + 1))
        self.rows = [order[bounds[i]:bounds[i + 1]] for i in range(len(self.params))]
        self.case_of_row = inverse

    def __len__(self) -> int:
        return len(self.params)


class ShapeSurrogate(Surrogate):
    """Base of ``shape-rbf`` and ``shape-gp`` (see the module docstring)."""

    _rates: tuple[float, ...] = ()

    REQUIRED_FEATURES = ("r", "spacing")
    PARAMS = {
        "harmonics": Param(int, 3, "highest harmonic M of the shape basis (the data's M: 3 in Chapter 7)", low=0, high=16),
        "blades": Param(int, 3, "blades Q: keep harmonics m that are multiples of Q (axial flow); 1 keeps all",
                        low=1, high=16),
        "states": Param(int, "auto", "states per harmonic N (n = m+1..m+N), or 'auto' (cross-validation in r)",
                        low=1, high=20, auto=True),
        "max_states": Param(int, 8, "largest N tried by states = auto", low=1, high=20),
        "max_gap": Param(float, 0.15, "cases whose training radii leave a wider gap in r are not used", low=0.01, high=1.0),
        "rcond": Param(float, 1e-13, "relative singular-value cut of the per-case least squares", low=0.0, high=0.1),
        "reference_radii": Param(int, 48, "radii at which case profiles are interpolated across cases", low=8, high=1000),
        "spacing_transform": Param(str, "log", "how d enters the regressor", choices=("log", "sqrt", "none")),
        "freestream": Param(float, 0.1, "flow through the disks v of the data (delay d/v); sets the delay phase", low=1e-6),
        "phase_harmonics": Param(int, 1, "K: cos, sin(k Q d/v), k = 1..K, join the regressor inputs when the "
                                 "basis has harmonics m > 0 (0: off)", low=0, high=8),
        "decays": Param(str, "excited", "co-state window decays e^(-mu d) as regressor inputs: 'excited' (mu of "
                        "the harmonics m = 0, Q, 2Q, ... of the data's basis), 'resolved' (those of them that fall by "
                        "at most e-fold between the two smallest training spacings), or 'none'",
                        choices=("excited", "resolved", "none")),
        "decay_states": Param(int, 2, "states per harmonic N of the model that made the data (its basis sets the "
                              "decay rates mu; Chapter 7: 2)", low=1, high=12),
    }

    # ----------------------------------------------------------------------------------------- fit
    def _fit(self, X, y):
        h = self.hyperparameters
        r_col, d_col = self.column("r"), self.column("spacing")
        if np.any(X[:, d_col] <= 0.0):
            raise SurrogateError("training data: column 'spacing' must be > 0")
        cases = _Cases(X, r_col)
        d_in_params = cases.p_cols.index(d_col)
        if h["states"] == "auto":
            states, scores = self._select_states(X, y, cases, d_in_params)
            self.info["states_cv"] = scores
        else:
            states = h["states"]
        shapes = _shapes(h["harmonics"], h["blades"], states)
        rho = reference_radii(max(h["reference_radii"], shapes.size + 8))
        keep, profiles = [], []
        for idx in _batches(X, cases, d_in_params, min_rows=shapes.size, max_gap=h["max_gap"]):
            d = cases.params[idx[0], d_in_params]
            rr = X[cases.rows[idx[0]], r_col]
            Y = np.column_stack([y[cases.rows[i]] for i in idx])
            C = _solve(shapes.design(rr, d), Y, h["rcond"])
            profiles.append((shapes.design(rho, d) @ C).T)
            keep.extend(idx)
        if not keep:
            raise SurrogateError(f"training data: no case has the {shapes.size} radii that {states} states per "
                                 f"harmonic need, spread with no gap wider than max_gap = {h['max_gap']:g} in r; "
                                 f"use fewer states, or a split that keeps more radii of each case")
        keep = np.asarray(keep)
        self._states = int(states)
        self._rho = rho
        self._params = cases.params[keep]
        self._d_index = d_in_params
        self._rates = self._decay_rates(self._params[:, d_in_params])
        Yref = np.vstack(profiles)
        self._set_regression(self._params, Yref)
        self.info.update(states_used=int(states), shape_functions=int(shapes.size), decay_rates_used=list(self._rates),
                         cases_used=int(len(keep)), cases_skipped=int(len(cases) - len(keep)))

    def _set_regression(self, params: np.ndarray, Yref: np.ndarray, transform: str | None = None) -> None:
        """Stage 2: compress the reference profiles and fit the regressor over the case parameters.

        ``transform`` (how d enters) is given when restoring a saved model.
        """
        self._Yref = Yref
        self._mean = Yref.mean(axis=0)
        _, S, Vt = np.linalg.svd(Yref - self._mean, full_matrices=False)
        k = max(1, int(np.sum(S > 1e-12 * S[0]))) if S.size and S[0] > 0 else 0
        self._Vt = Vt[:k]
        Z = (Yref - self._mean) @ self._Vt.T
        if transform is None:
            transform = self.hyperparameters["spacing_transform"]
        self._transform = transform
        self._fit_regressor(self._inputs(params, fit=True), Z)
        self.info["spacing_transform_used"] = transform

    def _inputs(self, params: np.ndarray, *, fit: bool = False) -> np.ndarray:
        """Regressor inputs: the case parameters, d transformed, scaled to [0, 1] on the training cases."""
        P = np.array(params, dtype=float, copy=True)
        t = self._transform
        j = self._d_index
        if t == "sqrt":
            P[:, j] = np.sqrt(P[:, j])
        elif t == "log":
            P[:, j] = np.log(P[:, j])
        d = np.asarray(params, dtype=float)[:, j]
        omega = self._phase_frequency()
        if omega:
            K = self.hyperparameters["phase_harmonics"]
            P = np.column_stack([P] + [f(k * omega * d) for k in range(1, K + 1) for f in (np.cos, np.sin)])
        if self._rates:  # the window's far end: e^{−μ d} (see window_decay_rates)
            P = np.column_stack([P] + [np.exp(-mu * d) for mu in self._rates])
        if fit:
            lo, hi = P.min(axis=0), P.max(axis=0)
            self._varying = np.flatnonzero(hi > lo)
            self._lo, self._span = lo, np.where(hi > lo, hi - lo, 1.0)
        return ((P - self._lo) / self._span)[:, self._varying]

    def _decay_rates(self, spacings: np.ndarray) -> tuple[float, ...]:
        """The μ of :func:`window_decay_rates` for this model's hyperparameters (empty if ``decays = 'none'``).

        ``decays = 'resolved'`` keeps the rates whose input e^{−μd} falls by at most e-fold between the
        two smallest distinct training spacings d₁ < d₂, μ (d₂ − d₁) ≤ 1 (:func:`resolved_rates`).
        """
        h = self.hyperparameters
        if h["decays"] == "none":
            return ()
        rates = window_decay_rates(h["harmonics"], h["blades"], h["decay_states"])
        return resolved_rates(rates, spacings) if h["decays"] == "resolved" else rates

    def _phase_frequency(self) -> float:
        """ω = Q/v (per unit d), or 0 when the basis is axisymmetric or the phase inputs are off.

        In the periodic regime the lower disk feels the upper rotor's blade-passage harmonics kQ
        (per revolution) delayed by d̄ = d/v, so the sampled profile depends on d through
        e^{−ikQd/v} as well as smoothly; at v = 0.1, Q = 3 that is a period of 0.21 in d, which a
        grid with Δd = 0.1 cannot resolve by smoothness alone.
        """
        h = self.hyperparameters
        if h["phase_harmonics"] == 0 or h["harmonics"] < h["blades"]:
            return 0.0
        return h["blades"] / h["freestream"]

    # ------------------------------------------------------------------------------------- predict
    def _predict(self, X):
        if np.any(X[:, self.column("spacing")] <= 0.0):
            raise SurrogateError("prediction frame: column 'spacing' must be > 0")
        h = self.hyperparameters
        shapes = _shapes(h["harmonics"], h["blades"], self._states)
        cases = _Cases(X, self.column("r"))
        Yq = self._reference_profiles(cases.params)
        out = np.empty(len(X))
        r = X[:, self.column("r")]
        d_all = cases.params[:, self._d_index]
        for d in np.unique(d_all):
            idx = np.flatnonzero(d_all == d)
            C = _solve(shapes.design(self._rho, d), Yq[idx].T, h["rcond"])  # (p, len(idx))
            rows = np.concatenate([cases.rows[i] for i in idx])
            which = np.concatenate([np.full(len(cases.rows[i]), k) for k, i in enumerate(idx)])
            out[rows] = np.einsum("ij,ji->i", shapes.design(r[rows], d), C[:, which])
        return out

    def _reference_profiles(self, params: np.ndarray) -> np.ndarray:
        U = self._inputs(params)
        Z = self._predict_regressor(U) if self._Vt.shape[0] else np.zeros((len(params), 0))
        return np.asarray(Z).reshape(len(params), -1) @ self._Vt + self._mean

    def coefficients(self, frame) -> np.ndarray:
        """Shape coefficients (rows: distinct cases of ``frame`` in sorted order; columns: :attr:`shape_labels`)."""
        from coaxflow.surrogate.data import check_frame

        check_frame(frame, self.features, what="frame")
        X = frame[list(self.features)].to_numpy(dtype=float)
        cases = _Cases(X, self.column("r"))
        h = self.hyperparameters
        shapes = _shapes(h["harmonics"], h["blades"], self._states)
        Yq = self._reference_profiles(cases.params)
        return np.vstack([_solve(shapes.design(self._rho, p[self._d_index]), Yq[i], h["rcond"])
                          for i, p in enumerate(cases.params)])

    @property
    def shape_labels(self) -> tuple[str, ...]:
        h = self.hyperparameters
        return _shapes(h["harmonics"], h["blades"], self._states).labels

    # ------------------------------------------------------------------------------ state selection
    def _select_states(self, X, y, cases: _Cases, d_in_params: int):
        h = self.hyperparameters
        r_col = cases.r_col
        rng = np.random.default_rng(self.seed)
        order = rng.permutation(len(cases))[:_AUTO_CASES]
        chosen = [i for i in order if len(cases.rows[i]) >= 2 * _AUTO_FOLDS
                  and largest_gap(X[cases.rows[i], r_col]) <= h["max_gap"]]
        if not chosen:
            raise SurrogateError(f"training data: states = auto needs cases with at least {2 * _AUTO_FOLDS} radii and "
                                 f"no gap wider than max_gap = {h['max_gap']:g} in r")
        n_min = min(len(cases.rows[i]) for i in chosen)
        scores = {}
        for N in range(1, h["max_states"] + 1):
            shapes = _shapes(h["harmonics"], h["blades"], N)
            if shapes.size > n_min * (_AUTO_FOLDS - 1) // _AUTO_FOLDS:
                break
            err = 0.0
            for i in chosen:
                rows = cases.rows[i]
                D = shapes.design(X[rows, r_col], cases.params[i, d_in_params])
                fold = np.arange(len(rows)) % _AUTO_FOLDS
                for f in range(_AUTO_FOLDS):
                    tr, te = fold != f, fold == f
                    c = _solve(D[tr], y[rows][tr], h["rcond"])
                    err += float(np.sum((D[te] @ c - y[rows][te]) ** 2))
            scores[N] = math.sqrt(err)
        if not scores:
            raise SurrogateError("training data: too few radii per case for even one state per harmonic")
        best = min(scores.values())
        states = min(N for N, e in scores.items() if e <= _AUTO_SLACK * best + 1e-300)
        return states, {str(k): v for k, v in scores.items()}

    # ---------------------------------------------------------------------------------- persistence
    def _arrays(self):
        return {"params": self._params, "reference_profiles": self._Yref, "rho": self._rho,
                **{f"regressor_{k}": v for k, v in self._regressor_arrays().items()}}

    def _restore(self, arrays, meta):
        self._states = int(meta["states_used"])
        self._rho = arrays["rho"]
        self._params = arrays["params"]
        self._d_index = [f for f in self.features if f != "r"].index("spacing")
        self._rates = tuple(float(x) for x in meta.get("decay_rates_used", ()))  # none in older files
        reg = {k[len("regressor_"):]: v for k, v in arrays.items() if k.startswith("regressor_")}
        self._restore_regressor(reg)
        self._set_regression(self._params, arrays["reference_profiles"], transform=meta["spacing_transform_used"])

    # --------------------------------------------------------------------------------- subclasses
    def _fit_regressor(self, U: np.ndarray, Z: np.ndarray) -> None:
        raise NotImplementedError

    def _predict_regressor(self, U: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _regressor_arrays(self) -> dict[str, np.ndarray]:
        return {}

    def _reset_tuning(self) -> None:
        """Forget tuned regressor settings (the next fit tunes afresh)."""

    def _tuning(self):
        return None

    def _set_tuning(self, state) -> None:
        """Reuse settings returned by :meth:`_tuning` (fits then skip tuning)."""

    def _restore_regressor(self, arrays: dict[str, np.ndarray]) -> None:
        """Called before the regression is rebuilt from the stored profiles (fixes what fitting would tune)."""


def largest_gap(r: np.ndarray) -> float:
    """The widest stretch of [0, 1] without a radius in ``r`` (the ends count)."""
    r = np.sort(np.asarray(r, dtype=float))
    return float(np.max(np.diff(np.concatenate([[0.0], r, [1.0]]))))


def _batches(X, cases: _Cases, d_in_params: int, *, min_rows: int, max_gap: float = 1.0):
    """Groups of case indices that share d and the same training radii (one SVD each).

    Cases with fewer radii than shape functions, or whose radii leave a gap wider than
    ``max_gap`` in r̄, are left out: their profile would be extrapolated, not interpolated.
    """
    groups: dict[tuple, list[int]] = {}
    for i, rows in enumerate(cases.rows):
        if len(rows) < min_rows or largest_gap(X[rows, cases.r_col]) > max_gap:
            continue
        key = (float(cases.params[i, d_in_params]), X[rows, cases.r_col].tobytes())
        groups.setdefault(key, []).append(i)
    return list(groups.values())
