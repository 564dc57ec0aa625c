"""Building blocks of the validated configuration, shared by :mod:`coaxflow.config` and the models.

Each model kind defines its own ``[model]`` table (a pydantic class beside the model, in
``coaxflow/models/``) from these pieces; :mod:`coaxflow.config` assembles the tables.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, StrictBool, model_validator

__all__ = ["Strict", "Real", "Count", "FlappingKeys", "ModelTable"]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


def _real(v):
    """Numbers only: TOML booleans and strings are not silently coerced; NaN/inf are refused."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError("must be a number")
    if not math.isfinite(v):
        raise ValueError("must be a finite number")
    return v


def _count(v):
    """Whole numbers only (no booleans, strings or fractions)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (isinstance(v, float) and not v.is_integer()):
        raise ValueError("must be a whole number")
    return int(v)


#: A finite real number from TOML (int or float, not bool or str).
Real = Annotated[float, BeforeValidator(_real)]
#: A whole number from TOML.
Count = Annotated[int, BeforeValidator(_count)]


class FlappingKeys(Strict):
    flapping: StrictBool = Field(False, description="Include blade flapping.")
    lock_number: Real | None = Field(None, gt=0, le=50, description="Lock number γ, in (0, 50].")
    p_squared: Real | None = Field(None, gt=0, le=10, description="Flapping frequency squared p² (per rev²), in (0, 10].")

    @model_validator(mode="after")
    def _flapping_needs_parameters(self):
        if self.flapping:
            missing = [k for k in ("lock_number", "p_squared") if getattr(self, k) is None]
            if missing:
                raise ValueError(f"flapping: flapping = true needs {' and '.join(missing)} (both > 0)")
        else:
            extra = [k for k in ("lock_number", "p_squared") if getattr(self, k) is not None]
            if extra:
                raise ValueError(f"flapping: {' and '.join(extra)} given but flapping = false; set flapping = true or remove them")
        return self


class ModelTable(FlappingKeys):
    """What every ``[model]`` table tells the rest of the configuration (override per kind).

    ``rotors``: how many pitch inputs; ``delay_for(mode)``: the co-state window d̄ (Ωt) under a
    trim mode; ``period``: the period of the dynamics' periodic coefficients (Ωt) or None;
    ``load_sharing_key``: the ``[trim]`` key a load-sharing trim needs (``"C_T"`` or
    ``"total_lift"``); ``trim_modes``: the trim modes the kind accepts; ``closed_form``: whether
    ``method = "closed-form"`` exists for it; ``cyclic_pitch``: whether ``[trim]`` cyclic pitch applies.
    """

    rotors: ClassVar[int] = 2
    load_sharing_key: ClassVar[str] = "C_T"
    cyclic_pitch: ClassVar[bool] = False
    trim_modes: ClassVar[tuple[str, ...]] = ("load-sharing", "pitch")

    def delay_for(self, trim_mode: str) -> float:
        """The co-state window d̄ (Ωt); kinds with a ``delay`` property need not override this."""
        return self.delay

    @property
    def period(self) -> float | None:
        return None

    @property
    def closed_form(self) -> bool:
        return False

    def check(self, config) -> None:
        """Kind-specific checks of the whole configuration; raise ``ValueError("table.key: …")``."""
