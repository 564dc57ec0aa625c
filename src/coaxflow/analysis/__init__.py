r"""Linear analysis of the constant-coefficient delay systems: characteristic roots, stability and
frequency response, all exact (the true delay and the co-state window, no Padé approximants).

Every model is a :class:`~coaxflow.system.DelaySystem` (``docs/architecture.md``)

.. math::

    \dot x = A x + A_d x(t-\bar d) + E c(t) + E_T \delta_T + B u, \qquad f = G x + H u,

    c(t) = e^{-\Lambda\bar d}\delta_T + \int_0^{\bar d} e^{-\Lambda(\bar d-s)} K f(t-s)\,ds

(the dissertation's eqs. 3.35-3.36 in matrix form).  ``δ_T`` is constant, so it shifts the
equilibrium only.  The Laplace transform of the perturbation equations (derived in
``docs/analysis.md`` §1) gives the characteristic matrix

.. math::

    \Delta(s) = sI - A - A_d e^{-s\bar d} - E\,W(s)\,K G, \qquad
    W(s) = \int_0^{\bar d} e^{-\Lambda(\bar d-\tau)} e^{-s\tau} d\tau
         = (\Lambda - sI)^{-1}\,(e^{-s\bar d} I - e^{-\Lambda\bar d}),

an entire function of ``s`` (§1.2), and the transfer matrix from the inputs to an output
``y = C x + C_d x(t−d̄) + E_c c + E_T δ_T + D u``

.. math::

    T(s) = [C + C_d e^{-s\bar d} + E_c W(s) K G]\,\Delta(s)^{-1}\,[B + E W(s) K H] + D + E_c W(s) K H

(§1.3).  Roots: the rightmost eigenvalues of a Chebyshev collocation of the infinitesimal
generator of the delay equation (the window term by Gauss-Legendre quadrature, §2.1), each
polished by Newton's method on ``det Δ(s) = 0`` (§2.2); that none is missing is checked by the
argument principle along a vertical line left of the last one listed (§2.4; where that sweep is
too long, by repeating at 1.5× the nodes).  Stability counts the roots right of the imaginary
axis the same way.

Periodic coefficients (finite blades, Chapter 5): the Floquet multipliers ``μ = e^{sT}`` of the
monodromy operator over the dynamics period ``T`` (2π/Q), from a piecewise Chebyshev collocation
of that operator on the history segment [−d̄, 0] (the window's distributed kernel by
Gauss-Legendre quadrature) at two resolutions, each listed multiplier polished by Newton's method
on Hill's matrix, the harmonic-balance form of the characteristic matrix with the exact delay
and window, at two truncations (:func:`floquet`, docs/analysis.md §7).  Frequency responses stay
constant-coefficient only.

Units: time is nondimensional ``Ωt``; a root ``s = σ + iω`` has growth rate ``σ`` and angular
frequency ``ω`` per unit ``Ωt`` (``ω = 1`` is once per revolution).  Frequency responses take the
same angular frequency; inputs are pitch angles (rad, or the proof of concept's scaled units),
outputs velocities per ``ΩR`` (or the model's loads and states).

The package, along its seams: :mod:`~coaxflow.analysis.base` (errors, the system of a config),
:mod:`~coaxflow.analysis.characteristic` (``Δ(s)``, ``W(s)``, transfer matrices),
:mod:`~coaxflow.analysis.collocation` (the discretised generator), :mod:`~coaxflow.analysis.characteristic_roots`,
:mod:`~coaxflow.analysis.counting` (the argument principle), :mod:`~coaxflow.analysis.floquet_multipliers`
with :mod:`~coaxflow.analysis.monodromy` and :mod:`~coaxflow.analysis.hill`,
:mod:`~coaxflow.analysis.response`, :mod:`~coaxflow.analysis.stability_summary`; the result types in
:mod:`~coaxflow.analysis.spectrum`.  The co-state window itself (its modes, ``W(s)``) is
:class:`coaxflow.costate.CostateWindow`.
"""

from __future__ import annotations

from coaxflow.analysis.base import AnalysisError, AnalysisInputError, as_system
from coaxflow.analysis.characteristic import Characteristic, characteristic_matrix, window_transform
from coaxflow.analysis.characteristic_roots import roots
from coaxflow.analysis.collocation import generator_matrix
from coaxflow.analysis.counting import RootCount, count_roots, unstable_root_count
from coaxflow.analysis.floquet_multipliers import (  # the limits, as before the split: coaxflow.analysis.FLOQUET_MAX_ENTRIES …
    FLOQUET_DEGREE,
    FLOQUET_FLOOR,
    FLOQUET_MAX_ENTRIES,
    FLOQUET_PIECE,
    FLOQUET_STEP,
    WARNING_MAX_ENTRIES,
    floquet,
)
from coaxflow.analysis.hill import HILL_MAX_FILL
from coaxflow.analysis.harmonic_response import HarmonicResponse, has_periodic_map
from coaxflow.analysis.response import FrequencyResponse, frequency_response, harmonic_response, parse_output_spec, transfer_function
from coaxflow.analysis.spectrum import FloquetMode, FloquetSpectrum, Root, Spectrum
from coaxflow.analysis.stability_summary import (
    FloquetStability,
    Stability,
    StabilityNotCheckedWarning,
    floquet_stability,
    stability,
    stability_warning,
)

__all__ = [
    "AnalysisError",
    "AnalysisInputError",
    "Root",
    "Spectrum",
    "Stability",
    "FrequencyResponse",
    "Characteristic",
    "as_system",
    "window_transform",
    "characteristic_matrix",
    "transfer_function",
    "roots",
    "stability",
    "stability_warning",
    "unstable_root_count",
    "count_roots",
    "RootCount",
    "generator_matrix",
    "frequency_response",
    "harmonic_response",
    "HarmonicResponse",
    "has_periodic_map",
    "parse_output_spec",
    "floquet",
    "floquet_stability",
    "FloquetMode",
    "FloquetSpectrum",
    "FloquetStability",
    "StabilityNotCheckedWarning",
]
