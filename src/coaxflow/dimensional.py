r"""Dimensional results: the nondimensional model in SI units for a rotor of given size and speed.

coaxflow computes in the dissertation's units: time Ωt (rad of azimuth), velocities per ΩR, loads
per ρΩ²R², and thrust and torque coefficients per one disk area (coaxflow.performance:
C_T = T/(ρπR²(ΩR)²), C_Q = Q/(ρπR²(ΩR)²R), C_P = C_Q).  With ``[rotor] radius`` R (m), the tip
speed ΩR (m/s) or Ω (rad/s) and the density ρ (kg/m³) the same quantities are

.. math::

    t = \bar t/\Omega, \quad V = \bar V\,\Omega R, \quad T = C_T\,\rho\pi R^2(\Omega R)^2, \quad
    Q = C_Q\,\rho\pi R^2(\Omega R)^2 R, \quad P = \Omega Q = C_P\,\rho\pi R^2(\Omega R)^3 .

:func:`add_dimensional` adds them to a result (the nondimensional variables stay as they are):
the variable ``time`` (s) along ``t``, ``<V>_si`` (m s-1) for every velocity ``V_*``, and
``thrust_<X>`` (N), ``torque_<X>`` (N m), ``power_<X>`` (W) for each rotor ``X`` with their
sums ``thrust``, ``torque``, ``power`` where the coefficients are in the result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["RotorScale", "ISA_DENSITY", "add_dimensional", "dimensional_record"]

#: ISA sea-level air density (kg/m³), the default of ``[rotor] density``.
ISA_DENSITY = 1.225


@dataclass(frozen=True)
class RotorScale:
    """Size and speed of a rotor.

    Attributes
    ----------
    radius : float
        R (m).
    omega : float
        Ω (rad/s).
    density : float
        ρ (kg/m³).
    """

    radius: float
    omega: float
    density: float = ISA_DENSITY

    def __post_init__(self):
        for name in ("radius", "omega", "density"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"rotor.{name}: must be a positive finite number, got {v!r}")

    @classmethod
    def from_config(cls, rotor) -> "RotorScale | None":
        """The scale of a validated ``[rotor]`` table, or None when it gives no radius."""
        if rotor is None or rotor.radius is None:
            return None
        R = float(rotor.radius)
        omega = float(rotor.omega) if rotor.omega is not None else float(rotor.tip_speed) / R
        rho = float(rotor.density) if rotor.density is not None else ISA_DENSITY
        return cls(radius=R, omega=omega, density=rho)

    @property
    def tip_speed(self) -> float:
        """ΩR (m/s)."""
        return self.omega * self.radius

    @property
    def force(self) -> float:
        """ρπR²(ΩR)² (N): thrust per unit C_T."""
        return self.density * math.pi * self.radius**2 * self.tip_speed**2

    @property
    def moment(self) -> float:
        """ρπR²(ΩR)²R (N m): torque per unit C_Q."""
        return self.force * self.radius

    @property
    def power(self) -> float:
        """ρπR²(ΩR)³ (W): power per unit C_P = C_Q."""
        return self.force * self.tip_speed

    def attrs(self) -> dict:
        """Result attributes, SI: the scale as used (the config's own keys are stored beside them)."""
        return {"scale_radius_m": self.radius, "scale_omega_rad_per_s": self.omega, "scale_tip_speed_m_per_s": self.tip_speed,
                "scale_density_kg_per_m3": self.density}  # fmt: skip


def _rotor_roles(ds) -> list[str]:
    return [name[len("C_T_"):] for name in ds.data_vars if name.startswith("C_T_")]


def add_dimensional(ds, scale: RotorScale):
    """``ds`` with SI variables beside the nondimensional ones (module docstring); a new Dataset."""
    out = ds.copy()
    # a variable, not a coordinate: a sweep stacks it per case (its Ω may differ between cases)
    out["time"] = ("t", np.asarray(ds["t"].values, dtype=float) / scale.omega)
    out["time"].attrs.update(long_name="time t̄/Ω", units="s")
    for name in list(ds.data_vars):
        if name.startswith("V_") and not name.endswith("_si"):
            out[f"{name}_si"] = ds[name] * scale.tip_speed
            out[f"{name}_si"].attrs.update(long_name=f"{ds[name].attrs.get('long_name', name)}, times ΩR", units="m s-1")
    sums: dict[str, object] = {}
    for X in _rotor_roles(ds):
        pieces = [("thrust", f"C_T_{X}", scale.force, "N", "thrust T = C_T ρπR²(ΩR)²")]
        if f"C_Q_{X}" in ds:
            pieces += [("torque", f"C_Q_{X}", scale.moment, "N m", "torque Q = C_Q ρπR²(ΩR)²R"),
                       ("power", f"C_Q_{X}", scale.power, "W", "power P = ΩQ = C_Q ρπR²(ΩR)³")]  # fmt: skip
        for what, coef, factor, units, text in pieces:
            name = f"{what}_{X}"
            out[name] = ds[coef] * factor
            out[name].attrs.update(long_name=f"rotor {X} {text}", units=units)
            sums[what] = out[name] if what not in sums else sums[what] + out[name]
    if len(_rotor_roles(ds)) > 1:
        for what, total in sums.items():
            out[what] = total
            out[what].attrs.update(long_name=f"total {what} of the rotors", units=out[f"{what}_{_rotor_roles(ds)[0]}"].attrs["units"])
    out.attrs.update(scale.attrs())
    out.attrs["summary"] = (str(ds.attrs.get("summary", "")) + f" Also dimensional (coaxflow.dimensional, R = {scale.radius:g} m, "
                            f"ΩR = {scale.tip_speed:g} m/s, ρ = {scale.density:g} kg/m³): the variable time (s), velocities "
                            "<V>_si (m/s), thrust_<X> (N), torque_<X> (N m), power_<X> (W).").strip()
    return out


def dimensional_record(record: dict, scale: RotorScale, roles) -> dict:
    """The SI thrust (N), torque (N m) and power (W) of a performance record (per rotor and summed)."""
    out = {}
    for X in roles:
        if f"C_T_{X}" in record:
            out[f"thrust_{X}"] = record[f"C_T_{X}"] * scale.force
        if f"C_Q_{X}" in record:
            out[f"torque_{X}"] = record[f"C_Q_{X}"] * scale.moment
            out[f"power_{X}"] = record[f"C_Q_{X}"] * scale.power
    for what, coef, factor in (("thrust", "C_T", scale.force), ("torque", "C_Q", scale.moment), ("power", "C_Q", scale.power)):
        if coef in record:
            out[what] = record[coef] * factor
    return out
