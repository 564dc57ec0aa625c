"""Building blocks of the validated configuration, shared by :mod:`coaxflow.config` and the models.

Each model kind defines its own ``[model]`` table (a pydantic class beside the model, in
``coaxflow/models/``) from these pieces; :mod:`coaxflow.config` assembles the tables.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, StrictBool, model_validator

from coaxflow._errors import ConfigError
from coaxflow.coupling import BladeGeometry

__all__ = ["Strict", "Real", "Count", "Flow", "MOMENTUM", "FlappingKeys", "BladeKeys", "ModelTable", "ConfigError"]

#: The ``freestream`` value that asks for the momentum-consistent flow (coaxflow.models.massflow).
MOMENTUM = "momentum"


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


def _flow(v):
    """A flow parameter: a number, or the string ``"momentum"``."""
    if isinstance(v, str):
        if v == MOMENTUM:
            return v
        raise ValueError(f'must be a number (per ΩR) or "{MOMENTUM}"')
    return _real(v)


#: A finite real number from TOML (int or float, not bool or str).
Real = Annotated[float, BeforeValidator(_real)]
#: A whole number from TOML.
Count = Annotated[int, BeforeValidator(_count)]
#: The flow parameter v: a number (per ΩR) or ``"momentum"``.
Flow = Annotated[Union[float, str], BeforeValidator(_flow)]


def check_flow(v, *, lo: float = 0.0, hi: float = 10.0):
    """``freestream``'s range: ``"momentum"`` or a number in (lo, hi] (per ΩR)."""
    if v is None or v == MOMENTUM:
        return v
    if not (lo < v <= hi):
        raise ValueError(f'freestream: give the flow parameter v in ({lo:g}, {hi:g}] per ΩR, or "{MOMENTUM}" (got {v!r})')
    return v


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


class _RotorCount:
    """``table.rotors``: the ``rotors`` key of an instance, 2 on the class (as :class:`ModelTable`'s)."""

    def __get__(self, obj, cls=None) -> int:
        return 2 if obj is None else obj.rotor_count


class BladeKeys(Strict):
    """Rotor count, blade geometry and section drag of the multi-state kinds (neutral defaults:
    Chapters 4–7 are unchanged; see :class:`coaxflow.coupling.BladeGeometry`).

    The TOML key ``rotors`` is the field ``rotor_count`` (a field may not shadow
    :class:`ModelTable`'s class attribute ``rotors``, which every kind answers); ``table.rotors`` reads it.
    """

    rotor_count: Count = Field(2, alias="rotors", ge=1, le=2, description="Rotors: 2 (coaxial pair or tandem turbines) or 1 (an isolated rotor; V_below is the flow at depth spacing below it).")
    rotors: ClassVar[_RotorCount] = _RotorCount()
    taper: Real = Field(1.0, gt=0, le=10, description="Root/tip chord ratio of a linear taper, in (0, 10]; sigma stays the thrust-weighted solidity.")
    twist: Real = Field(0.0, ge=-1, le=1, description="Linear twist, tip minus root (rad), in [-1, 1]; the pitch θ is taken at r/R = 0.75.")
    root_cutout: Real = Field(0.0, ge=0, lt=0.9, description="Root cutout r0/R, in [0, 0.9): no blade inside it.")
    tip_loss: Real = Field(1.0, gt=0.1, le=1, description="Tip loss factor B, in (0.1, 1]: lift only for r/R < B, drag over the whole blade.")
    drag: tuple[Real, Real, Real] = Field((0.01, 0.0, 0.0), description="Section drag [d0, d1, d2]: c_d = d0 + d1 α + d2 α² (α in rad); c_d must be >= 0 for every α.")

    @model_validator(mode="after")
    def _blade(self):
        if not self.root_cutout < self.tip_loss:
            raise ValueError(f"root_cutout: must be below tip_loss = {self.tip_loss:g} (got {self.root_cutout:g})")
        d0, d1, d2 = self.drag
        if not (0.0 <= d0 <= 1.0 and abs(d1) <= 10.0 and 0.0 <= d2 <= 100.0):
            raise ValueError(f"drag: need 0 <= d0 <= 1, |d1| <= 10, 0 <= d2 <= 100 (got {list(self.drag)})")
        if d1 * d1 > 4.0 * d0 * d2:
            raise ValueError(f"drag: c_d = d0 + d1 α + d2 α² turns negative for some α (d1² > 4 d0 d2, got {list(self.drag)})")
        return self

    def blade_geometry(self) -> BladeGeometry:
        """The :class:`~coaxflow.coupling.BladeGeometry` of these keys."""
        return BladeGeometry(taper=self.taper, twist=self.twist, root_cutout=self.root_cutout, tip_loss=self.tip_loss,
                             drag=tuple(self.drag))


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
