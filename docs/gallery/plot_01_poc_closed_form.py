"""
Proof of concept against its closed form
========================================

The single rotor with one inflow state (Chapter 3.1.1, ``kind = "poc-single"``): after a pitch
step θ the inflow state follows eq. 3.33, α(t) = θ/(k+1) (1 − e^{−(k+1)λt}) with λ = 2π/3.  The
same configuration is run with the closed form and with a time-marching solver.
"""

import math

import matplotlib.pyplot as plt
import numpy as np

import coaxflow

base = {
    "model": {"kind": "poc-single", "k": 1.0, "spacing": 2.0},
    "trim": {"mode": "pitch", "theta_U": 1.0},
    "solver": {"dt": 0.05, "t_end": 6.0, "terminal": "steady"},
}
closed = coaxflow.run({**base, "solver": {**base["solver"], "method": "closed-form"}})
march = coaxflow.run({**base, "solver": {**base["solver"], "method": "march"}})

lam, k, theta = 2 * math.pi / 3, 1.0, 1.0
t = closed.t.values
alpha_333 = theta / (k + 1) * (1 - np.exp(-(k + 1) * lam * t))  # eq. 3.33

fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
ax1.plot(t, closed.alpha_U.squeeze(), label="closed-form solver")
ax1.plot(t, march.alpha_U.squeeze(), "--", label="march (RK4)")
ax1.plot(t[::10], alpha_333[::10], "k.", label="eq. 3.33")
ax1.set_ylabel(r"$\alpha_U$")
ax1.legend()
ax2.semilogy(t[1:], np.abs(march.alpha_U.squeeze() - alpha_333)[1:], label="|march − eq. 3.33|")
ax2.set_xlabel(r"$\Omega t$")
ax2.set_ylabel("error")
ax2.legend()
fig.tight_layout()

print(f"largest difference of the march from eq. 3.33: {np.max(np.abs(march.alpha_U.squeeze() - alpha_333)):.2e}")
