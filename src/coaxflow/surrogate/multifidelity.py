"""``multi-fidelity``: a dense low-harmonic table corrected by a sparse high-harmonic one (§8.2).

§8.2 asks whether "a smaller sampling of higher harmonic solutions can be coupled with a dense
population of lower harmonic solutions to accurately predict intermediate higher harmonic
solutions".  This model is the autoregressive scheme of Kennedy and O'Hagan (2000), in the
recursive form of Le Gratiet and Garnier (2014), on the structured shape models of
:mod:`coaxflow.surrogate._shapes`:

    V_L^high(r̄; x) = ρ(x) · V_L^low(r̄; x) + δ(r̄; x),      x = (d, σ, γ)

1. **Low level** — a shape model (``low_model``: ``shape-gp`` or ``shape-rbf``) with the low table's
   basis (``low_harmonics``, e.g. M = 3) trained on every low-fidelity row.
2. **Scale** ρ(x) — least squares of the high rows on the low model's prediction at those rows:
   a constant (``rho = "constant"``, Kennedy–O'Hagan's choice), affine in the scaled case
   parameters (``"linear"``, the default: on the Chapter 7 grid at M = 3 and 12, ρ falls by 0.24
   across σ, and the held-out error at 10 % of the M = 12 cases was 1.29 % against 1.85 % with a
   constant, measured; docs/surrogates.md §9), or fixed at 1 (``"one"``: a pure discrepancy model).  Estimated
   before δ (the recursive scheme's decoupling: ρ is the regression coefficient of the high
   level on the low one, δ what is left).
3. **Discrepancy** δ — a shape model (``delta_model``) with the high table's basis (``harmonics``,
   e.g. M = 12) trained on the residual rows V_L^high − ρ·V_L^low.  The low model's profile lies in
   the span of the M = 3 shape functions, a subset of the M = 12 ones, so δ is again a finite sum
   of the high basis's shape functions: the structured model fits it case by case in r̄ as it
   fits V_L itself.

Why this and not co-kriging on the coefficients directly: the two levels' shape coefficients are
in different bases (M = 3 has 2·2·N, M = 12 has 2·5·N functions), so the low level enters through
its predicted profile, which both bases share; and the residual is small and smooth where the two
levels agree (the m = 0 and m = Q parts), which is what a sparse high table can learn.

Training needs two tables: :meth:`MultiFidelitySurrogate.fit` takes the high-fidelity frame and
``low=`` the low-fidelity one.  A saved model holds both levels' states (arrays prefixed ``low_``
and ``delta_``) and ρ's coefficients.
"""

from __future__ import annotations

import numpy as np

from coaxflow.surrogate._base import Param, Surrogate
from coaxflow.surrogate.data import TARGET, SurrogateError, check_frame

__all__ = ["MultiFidelitySurrogate", "LEVEL_MODELS"]

#: The models a level may use (structured, so the discrepancy is fitted in r̄ case by case).
LEVEL_MODELS = ("shape-gp", "shape-rbf")

#: Hyperparameters passed on to both levels' shape models (the low level takes ``low_harmonics``
#: as its ``harmonics``).
_SHARED = ("blades", "states", "freestream", "decay_states", "decays")


class MultiFidelitySurrogate(Surrogate):
    name = "multi-fidelity"
    REQUIRED_FEATURES = ("r", "spacing")
    PARAMS = {
        "low_model": Param(str, "shape-gp", "model of the low-fidelity level", choices=LEVEL_MODELS),
        "delta_model": Param(str, "shape-gp", "model of the discrepancy delta (high level)", choices=LEVEL_MODELS),
        "low_harmonics": Param(int, 3, "highest harmonic M of the low-fidelity table", low=0, high=16),
        "harmonics": Param(int, 12, "highest harmonic M of the high-fidelity table", low=0, high=16),
        "blades": Param(int, 3, "blades Q of the data (both levels)", low=1, high=16),
        "states": Param(int, "auto", "states per harmonic N of both levels' shape bases, or 'auto'", low=1, high=20, auto=True),
        "freestream": Param(float, 0.1, "flow through the disks v of the data (delay phase)", low=1e-6),
        "decay_states": Param(int, 2, "states per harmonic N of the model that made the data (decay rates)", low=1, high=12),
        "decays": Param(str, "resolved", "window-decay inputs of both levels: 'resolved' (the rates the training "
                        "spacings resolve), 'excited' (every rate of the basis) or 'none'",
                        choices=("excited", "resolved", "none")),
        "phase_harmonics": Param(int, "auto", "K of the discrepancy model's delay-phase inputs cos, sin(k Q d/v), k = 1..K; "
                                 "'auto': M/Q of the high table (every blade-passage harmonic kQ <= M)", low=0, high=8, auto=True),
        "rho": Param(str, "linear", "scale rho(x) of the low level: constant, linear in (d, sigma, gamma), or one",
                     choices=("constant", "linear", "one")),
    }

    # ------------------------------------------------------------------------------------- levels
    def _level(self, which: str):
        from coaxflow.surrogate.registry import create

        h = self.hyperparameters
        shared = {k: h[k] for k in _SHARED}
        if which == "low":  # its delay phases: every blade-passage harmonic kQ ≤ M of the low table
            return create(h["low_model"], features=self.features, seed=self.seed, harmonics=h["low_harmonics"],
                          phase_harmonics=self._auto_phases(h["low_harmonics"]), **shared)
        return create(h["delta_model"], features=self.features, seed=self.seed, harmonics=h["harmonics"],
                      phase_harmonics=self.phase_harmonics, **shared)

    def _auto_phases(self, harmonics: int) -> int:
        """M/Q for a table with M harmonics: 1 at least, 8 at most."""
        return min(8, max(1, harmonics // self.hyperparameters["blades"]))

    @property
    def phase_harmonics(self) -> int:
        """K of the discrepancy model: the hyperparameter, or for 'auto' M/Q (1 at least, 8 at most)."""
        K = self.hyperparameters["phase_harmonics"]
        return self._auto_phases(self.hyperparameters["harmonics"]) if K == "auto" else K

    def fit(self, frame, *, low=None) -> "MultiFidelitySurrogate":
        """Train on the high-fidelity rows ``frame`` and the low-fidelity rows ``low`` (both with the
        feature columns and ``V_L``)."""
        if low is None:
            raise SurrogateError(f"model {self.name!r} needs a low-fidelity table as well (--high HIGH with the "
                                 "low table as DATA; in Python fit(high, low=low))")
        cols = (*self.features, TARGET)
        check_frame(low, cols, what="low-fidelity data")
        check_frame(frame, cols, what="high-fidelity data")
        self._low = self._level("low").fit(low)
        X = frame[list(self.features)].to_numpy(dtype=float)
        yh = frame[TARGET].to_numpy(dtype=float)
        yl = self._low.predict(frame)
        self._set_scale_inputs(X)
        self._beta = self._fit_scale(X, yl, yh)
        residual = frame[list(self.features)].copy()
        residual[TARGET] = yh - self._rho(X) * yl
        self._delta = self._level("delta").fit(residual)
        self._fitted = True
        self.info.update(n_train=int(len(yh)), n_train_low=int(len(low)), rho_coefficients=[float(b) for b in self._beta],
                         low=self._low.metadata(), delta=self._delta.metadata())
        return self

    def _set_scale_inputs(self, X: np.ndarray) -> None:
        """Scaling of the case parameters (every feature but r̄) to [0, 1] on the high rows, for ρ(x)."""
        P = np.delete(X, self.column("r"), axis=1)
        lo, hi = P.min(axis=0), P.max(axis=0)
        self._lo, self._span = lo, np.where(hi > lo, hi - lo, 1.0)

    def _scale_design(self, X: np.ndarray) -> np.ndarray:
        mode = self.hyperparameters["rho"]
        if mode == "linear":
            P = (np.delete(X, self.column("r"), axis=1) - self._lo) / self._span
            return np.column_stack([np.ones(len(X)), P])
        return np.ones((len(X), 1))

    def _fit_scale(self, X, yl, yh) -> np.ndarray:
        """ρ's coefficients: least squares of yh on (design · yl); ρ = 1 for ``rho = 'one'``."""
        if self.hyperparameters["rho"] == "one":
            return np.ones(1)
        A = self._scale_design(X) * yl[:, None]
        if not np.any(A):
            raise SurrogateError("training data: the low-fidelity model predicts 0 on every high-fidelity row; "
                                 "rho cannot be estimated (use rho=one)")
        beta, *_ = np.linalg.lstsq(A, yh, rcond=None)
        return beta

    def _rho(self, X: np.ndarray) -> np.ndarray:
        """ρ(x) at the rows of X."""
        return self._scale_design(X) @ self._beta

    # ------------------------------------------------------------------------------------ predict
    def _predict(self, X):
        import pandas as pd

        frame = pd.DataFrame(X, columns=list(self.features))
        return self._rho(X) * self._low.predict(frame) + self._delta.predict(frame)

    def levels(self, frame) -> dict[str, np.ndarray]:
        """The parts of a prediction at the rows of ``frame``: ``low`` (V_L^low), ``rho``, ``delta``."""
        if not self._fitted:
            raise SurrogateError(f"model {self.name!r} is not trained")
        check_frame(frame, self.features, what="prediction frame")
        X = frame[list(self.features)].to_numpy(dtype=float)
        return {"low": self._low.predict(frame), "rho": self._rho(X), "delta": self._delta.predict(frame)}

    # -------------------------------------------------------------------------------- persistence
    def _arrays(self):
        return {"rho_beta": np.asarray(self._beta, dtype=float), "rho_lo": self._lo, "rho_span": self._span,
                **{f"low_{k}": v for k, v in self._low.state_arrays().items()},
                **{f"delta_{k}": v for k, v in self._delta.state_arrays().items()}}

    def _restore(self, arrays, meta):
        self._beta = np.asarray(arrays["rho_beta"], dtype=float)
        self._lo = np.asarray(arrays["rho_lo"], dtype=float)
        self._span = np.asarray(arrays["rho_span"], dtype=float)
        n_params = len(self.features) - 1
        want = n_params + 1 if self.hyperparameters["rho"] == "linear" else 1
        if self._beta.shape != (want,) or self._lo.shape != (n_params,) or self._span.shape != (n_params,):
            raise ValueError(f"rho arrays of shapes {self._beta.shape}, {self._lo.shape}, {self._span.shape} do not fit "
                             f"rho = {self.hyperparameters['rho']!r} over {n_params} case parameters")
        if not (np.all(np.isfinite(self._beta)) and np.all(np.isfinite(self._lo)) and np.all(self._span > 0)):
            raise ValueError("rho arrays: non-finite coefficients or a non-positive span")
        for which in ("low", "delta"):
            sub_meta = meta[which]
            if not isinstance(sub_meta, dict):
                raise TypeError(f"{which}: expected a table of the level's metadata, got {type(sub_meta).__name__}")
            level = self._level(which)
            level.info = {k: v for k, v in sub_meta.items() if k not in ("model", "features", "target", "seed", "hyperparameters")}
            prefix = f"{which}_"
            level.restore({k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}, sub_meta)
            setattr(self, f"_{which}", level)
