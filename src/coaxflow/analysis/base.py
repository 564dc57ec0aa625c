"""What every analysis shares: its errors, the system of a config or model, one BLAS thread."""

from __future__ import annotations


import numpy as np

from coaxflow.blas import one_blas_thread
from coaxflow.system import DelaySystem

__all__ = ["AnalysisError", "AnalysisInputError", "ComplexResponse", "system_of", "as_system", "require_constant", "one_thread"]


class AnalysisError(ValueError):
    """The analysis did not converge or is not possible (see :class:`AnalysisInputError`)."""


class AnalysisInputError(AnalysisError):
    """Bad request: unknown input, output or station, bad frequencies, or a periodic system."""


class ComplexResponse:
    """Gain and phase of a complex ``response`` array (frequency responses of every kind)."""

    response: np.ndarray

    @property
    def gain(self) -> np.ndarray:
        return np.abs(self.response)

    @property
    def phase_deg(self) -> np.ndarray:
        """Principal phase in (−180, 180] deg."""
        return np.degrees(np.angle(self.response))


def system_of(obj) -> tuple[DelaySystem, object | None]:
    """(system, config or None) for a Config, a model (``.system()``) or a DelaySystem."""
    from coaxflow.config import Config

    if isinstance(obj, Config):
        from coaxflow.models import build_model

        return build_model(obj).system(), obj
    if isinstance(obj, DelaySystem):
        return obj, None
    if hasattr(obj, "system") and callable(obj.system):
        return obj.system(), None
    raise TypeError(f"expected a coaxflow Config, a model or a DelaySystem, got {type(obj).__name__}")


def as_system(config_or_system) -> DelaySystem:
    """The constant-coefficient :class:`DelaySystem` of a config, a model or a system.

    Raises :class:`AnalysisInputError` for periodic (finite-blade) systems: they have no
    characteristic equation with constant coefficients (:func:`~coaxflow.analysis.roots` and
    :func:`~coaxflow.analysis.stability` treat them by :func:`~coaxflow.analysis.floquet`).
    """
    system, _ = system_of(config_or_system)
    require_constant(system)
    return system


def require_constant(system: DelaySystem) -> None:
    """Raise :class:`AnalysisInputError` if ``system`` has periodic coefficients."""
    if system.is_periodic:
        raise AnalysisInputError(
            "model.kind: the system has periodic coefficients (finite blades); a characteristic equation and "
            "frequency responses need constant coefficients (its stability: roots() / stability() give Floquet multipliers)"
        )


#: Small dense problems: multithreaded BLAS only adds overhead (7× on a loaded 2-core machine);
#: the analyses' name for :func:`coaxflow.blas.one_blas_thread`.
one_thread = one_blas_thread
