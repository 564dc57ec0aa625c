"""
Wind turbines and Betz
======================

Two turbines on one axis (Chapter 6): the finite-blade model with the wind η = 1/6 through the
disks, each turbine trimmed by eqs. 6.1-6.3 (``[trim] mode = "wind-turbine"``).  The run shows the
front (F) and trailing (T) velocities; the periodic steady state of each spacing then gives each
turbine's power coefficient in wind-energy units, C_P,wind = 2C_P/η³, beside Betz's 16/27
(:func:`coaxflow.studies.chapter6.physical_check`, docs/chapter6.md).
"""

import math

import matplotlib.pyplot as plt

import coaxflow
from coaxflow.models import build_model
from coaxflow.studies.chapter6 import physical_check

period = 2 * math.pi / 3


def config(d, t_end=6 * math.pi):
    return {
        "model": {"kind": "finite-blade", "blades": 3, "harmonics": 3, "states": 2, "sigma": 0.1,
                  "lift_slope": 5.73, "climb": 1 / 6, "spacing": d,
                  "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
        "trim": {"mode": "wind-turbine"},
        "solver": {"method": "fast", "dt": period / 20, "t_end": t_end, "terminal": "zero"},
        "output": {"r": [0.8], "psi_deg": [0.0]},
    }


ds = coaxflow.run(config(0.5))
F, T = "F", "T"  # the model's role letters for turbines: front and trailing
fig, ax = plt.subplots(figsize=(6, 3.2))
ax.plot(ds.t, ds[f"V_{F}"].squeeze(), label=r"front $V_F$")
ax.plot(ds.t, ds[f"V_{T}"].squeeze(), label=r"trailing $V_T$")
ax.set_xlabel(r"$\Omega t$")
ax.set_ylabel(r"velocity at $\bar r$ = 0.8, ψ = 0 (per ΩR)")
ax.legend()
fig.tight_layout()

betz = 16 / 27
spacings = [0.1, 0.5, 1.0, 2.0]
front, trailing = [], []
for d in spacings:
    check = physical_check(build_model(coaxflow.parse_config(config(d))))
    perf = check["performance"]
    front.append(perf["F"]["C_P_wind"])
    trailing.append(perf["T"]["C_P_wind"])
    print(f"d = {d:3.1f}: C_P,wind front {front[-1]:.3f} ({front[-1] / betz:.3f} of Betz), trailing {trailing[-1]:.3f}")

fig2, ax2 = plt.subplots(figsize=(6, 3.2))
ax2.plot(spacings, front, "o-", label="front")
ax2.plot(spacings, trailing, "s-", label="trailing")
ax2.plot(spacings, [f + t for f, t in zip(front, trailing)], "^-", label="sum")
ax2.axhline(betz, color="k", ls="--", lw=0.8, label="Betz 16/27")
ax2.set_xlabel("spacing d (radii)")
ax2.set_ylabel(r"$C_{P,\mathrm{wind}}$")
ax2.legend(fontsize="small")
fig2.tight_layout()
