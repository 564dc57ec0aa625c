"""``shape-rbf``: inflow shape functions in r̄, a radial-basis-function spline across (d, σ, γ).

Stages 1 and 3 are those of :mod:`coaxflow.surrogate._shapes`.  Stage 2 is
:class:`scipy.interpolate.RBFInterpolator` over the scaled case parameters, one interpolant for all
compressed profile components: a polyharmonic kernel (no length scale to tune) plus a low-degree
polynomial, through every training case unless ``smoothing`` > 0.  Nothing is optimized, so
training is deterministic and takes well under a second for the 1,540 Chapter 7 cases.
"""

from __future__ import annotations

import numpy as np

from coaxflow.surrogate._base import Param
from coaxflow.surrogate._shapes import ShapeSurrogate
from coaxflow.surrogate.data import SurrogateError

__all__ = ["ShapeRBFSurrogate"]


class ShapeRBFSurrogate(ShapeSurrogate):
    name = "shape-rbf"
    PARAMS = {
        **ShapeSurrogate.PARAMS,
        "kernel": Param(str, "cubic", "RBF kernel (polyharmonic: no length scale)",
                        choices=("linear", "thin_plate_spline", "cubic", "quintic")),
        "smoothing": Param(float, 0.0, "RBF smoothing (0 interpolates every training case)", low=0.0),
    }

    def _fit_regressor(self, U, Z):
        from scipy.interpolate import RBFInterpolator

        self._const = None
        if U.shape[1] == 0 or len(U) == 1:  # a single case, or nothing varies
            self._const = Z.mean(axis=0)
            return
        kernel = self.hyperparameters["kernel"]
        if kernel == "quintic":  # its polynomial part is quadratic: needs 3 distinct values per input
            few = [j for j in range(U.shape[1]) if len(np.unique(U[:, j])) < 3]
            if few:
                raise SurrogateError("kernel: 'quintic' needs at least 3 distinct values of every case parameter; "
                                     "use kernel=cubic")
        self._rbf = RBFInterpolator(U, Z, kernel=kernel,
                                    smoothing=self.hyperparameters["smoothing"])

    def _predict_regressor(self, U):
        if self._const is not None:
            return np.tile(self._const, (len(U), 1))
        return self._rbf(U)
