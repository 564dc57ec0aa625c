"""
Blade flapping
==============

The coaxial proof of concept with flapping blades (Lock number γ = 5, p² = 1.08; Chapter 3.2):
the flapping rate enters each rotor's lift (F = θ − kα − ḃ), and the lower rotor's flapping
answers the upper rotor's wake once the delay d̄ = d has passed (Fig. 3-20).
"""

import matplotlib.pyplot as plt

import coaxflow

cfg = {
    "model": {"kind": "poc-coaxial", "k": 1.0, "h": 1.0, "spacing": 2.0,
              "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
    "trim": {"mode": "load-sharing", "total_lift": 1.0},
    "solver": {"method": "march", "dt": 0.05, "t_end": 20.0, "terminal": "zero"},
}
ds = coaxflow.run(cfg)

fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
ax1.plot(ds.t, ds.b_U, label="$b_U$")
ax1.plot(ds.t, ds.b_L, label="$b_L$")
ax1.set_ylabel("flapping")
ax1.legend()
ax2.plot(ds.t, ds.V_U, label="$V_U$")
ax2.plot(ds.t, ds.V_L, label="$V_L$")
ax2.axvline(ds.attrs["delay"], color="grey", lw=0.8, ls=":")
ax2.set_xlabel(r"$\Omega t$")
ax2.set_ylabel("disk velocity")
ax2.legend()
fig.tight_layout()
