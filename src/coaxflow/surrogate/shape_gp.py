"""``shape-gp``: inflow shape functions in r̄, a Gaussian process across (d, σ, γ).

Stages 1 and 3 are those of :mod:`coaxflow.surrogate._shapes`.  Stage 2 is scikit-learn's
:class:`~sklearn.gaussian_process.GaussianProcessRegressor` with an anisotropic Matérn-5/2 kernel
(times a constant, plus a small white-noise term) over the scaled case parameters, shared by all
compressed profile components.  Its kernel hyperparameters are found by maximizing the marginal
likelihood on the ``opt_components`` leading components of at most ``opt_cases`` cases (drawn with
the seed; L-BFGS from one fixed start, so deterministic); the final process then conditions on every
case and component with that kernel.  A saved model stores the tuned kernel and re-conditions on
load (one Cholesky factorization).
"""

from __future__ import annotations

import warnings

import numpy as np

from coaxflow.surrogate._base import Param
from coaxflow.surrogate._shapes import ShapeSurrogate

__all__ = ["ShapeGPSurrogate"]


class ShapeGPSurrogate(ShapeSurrogate):
    name = "shape-gp"
    PARAMS = {
        **ShapeSurrogate.PARAMS,
        "opt_cases": Param(int, 300, "cases used to tune the kernel", low=2, high=100000),
        "opt_components": Param(int, 3, "leading profile components used to tune the kernel", low=1, high=1000),
        "nu": Param(float, 2.5, "Matern smoothness", choices=(0.5, 1.5, 2.5)),
        "min_length_scale": Param(float, 0.1, "smallest kernel length scale, in inputs scaled to [0, 1]", low=1e-4, high=10.0),
        "restarts": Param(int, 0, "extra optimizer starts (seeded) when tuning the kernel", low=0, high=50),
    }
    _theta: np.ndarray | None = None

    def _kernel(self, n_inputs: int):
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

        return (ConstantKernel(1.0, (1e-4, 1e6))
                * Matern(length_scale=[max(0.5, self.hyperparameters["min_length_scale"])] * n_inputs, length_scale_bounds=(self.hyperparameters["min_length_scale"], 1e3), nu=self.hyperparameters["nu"])
                + WhiteKernel(1e-8, (1e-14, 1e-2)))

    def _fit(self, X, y):
        self._theta = None  # tune afresh on every fit
        super()._fit(X, y)

    def _fit_regressor(self, U, Z):
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor

        self._const = None
        if U.shape[1] == 0 or len(U) == 1:
            self._const = Z.mean(axis=0)
            return
        h = self.hyperparameters
        kernel = self._kernel(U.shape[1])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            if self._theta is None:
                rng = np.random.default_rng(self.seed)
                sub = np.sort(rng.permutation(len(U))[: h["opt_cases"]])
                tuner = GaussianProcessRegressor(kernel, normalize_y=True, random_state=self.seed,
                                                 n_restarts_optimizer=h["restarts"])
                tuner.fit(U[sub], Z[sub, : h["opt_components"]])
                self._theta = tuner.kernel_.theta.copy()
            self._gp, jitter = self._condition(kernel, U, Z)
        self.info["kernel"] = str(self._gp.kernel_)
        self.info["jitter"] = jitter

    #: White-noise floors tried, relative to the kernel's variance, when the tuned kernel is not
    #: numerically positive definite on every case (a near-noiseless tuning on a subset can leave
    #: the noise ~1e-15 of the variance, below round-off for smooth, long length scales).
    JITTERS = (1e-13, 1e-12, 1e-11, 1e-10, 1e-9)

    def _condition(self, kernel, U, Z):
        """The final process on every case; raise the noise floor step by step if Cholesky fails."""
        from sklearn.gaussian_process import GaussianProcessRegressor

        theta = self._theta.copy()
        jitter = None
        for rel in (None, *self.JITTERS):
            if rel is not None:  # theta = log [variance, length scales…, noise]
                theta[-1] = max(self._theta[-1], theta[0] + np.log(rel))
                jitter = rel
            try:
                gp = GaussianProcessRegressor(kernel.clone_with_theta(theta), normalize_y=True, optimizer=None).fit(U, Z)
            except np.linalg.LinAlgError:
                continue
            self._theta = theta
            return gp, jitter
        raise np.linalg.LinAlgError(f"shape-gp: the kernel {kernel.clone_with_theta(theta)} is not positive definite on the "
                                    f"{len(U)} cases even with a noise floor of {self.JITTERS[-1]:g} of its variance")

    def _predict_regressor(self, U):
        if self._const is not None:
            return np.tile(self._const, (len(U), 1))
        return self._gp.predict(U)

    def _reset_tuning(self):
        self._theta = None

    def _tuning(self):
        return None if self._theta is None else self._theta.copy()

    def _set_tuning(self, state):
        self._theta = None if state is None else np.asarray(state, dtype=float)

    def _regressor_arrays(self):
        return {"theta": np.asarray(self._theta if self._theta is not None else [], dtype=float)}

    def _restore_regressor(self, arrays):
        theta = arrays.get("theta")
        self._theta = None if theta is None or theta.size == 0 else np.asarray(theta, dtype=float)
