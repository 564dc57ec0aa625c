"""
Finite blades: disk contours
============================

The finite-blade coaxial model (``kind = "finite-blade"``, Chapter 5): Q = 3 blades per rotor,
M = 3 harmonics, N = 2 states per harmonic, flapping, v = 0.1, climb η = 0.1 and spacing d = 0.5
(the delay d̄ = d/v = 5).  After five revolutions the lower-disk velocity carries the imprint of
the upper rotor's blades; :func:`coaxflow.contours.disk_field` evaluates the model's velocity maps
over the disk and :func:`coaxflow.contours.disk_contour` draws it with the blades (red) and the
arriving vortex sheets (dashed), as in Fig. 5-54.
"""

import math

import matplotlib.pyplot as plt

import coaxflow
from coaxflow.contours import disk_contour, disk_field

period = 2 * math.pi / 3  # blade passage: fast needs dt to divide 2π/Q
cfg = {
    "model": {"kind": "finite-blade", "blades": 3, "harmonics": 3, "states": 2, "sigma": 0.1,
              "lift_slope": 5.73, "freestream": 0.1, "climb": 0.1, "spacing": 0.5,
              "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
    "trim": {"mode": "pitch", "theta_U": 0.1605, "theta_L": 0.1605},
    "solver": {"method": "fast", "dt": period / 20, "t_end": 10 * math.pi, "terminal": "zero"},
    "output": {"r": [0.8], "psi_deg": [0.0]},
}
ds = coaxflow.run(cfg)

field = disk_field(ds, t=float(ds.t[-1]), r=[0.05 * i for i in range(21)], psi_deg=[3.0 * i for i in range(121)])
fig, axes = plt.subplots(1, 2, subplot_kw={"projection": "polar"}, figsize=(9, 4.2))
disk_contour(field, "V_U", ax=axes[0], title="upper disk $V_U$")
disk_contour(field, "V_L", ax=axes[1], title="lower disk $V_L$")
fig.tight_layout()

fig2, ax = plt.subplots(figsize=(6, 3))
ax.plot(ds.t, ds.V_L.sel(r=0.8, psi=0.0), label=r"$V_L$ at $\bar r$ = 0.8, ψ = 0")
ax.plot(ds.t, ds.V_U.sel(r=0.8, psi=0.0), label=r"$V_U$")
ax.set_xlabel(r"$\Omega t$")
ax.legend()
fig2.tight_layout()
