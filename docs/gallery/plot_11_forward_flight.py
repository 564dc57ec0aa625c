"""
Forward flight
==============

With an advance ratio μ > 0 the wake is skewed by χ = atan(μ/v) and the inflow gains a fore-aft
gradient (docs/forward-flight.md).  First one isolated rotor carrying the elliptic (0, 1) load:
:func:`coaxflow.studies.forward_flight.fore_aft_gradient` fits λ_c/λ₀ to the model's on-disk
inflow and to the exact linearised field (:func:`coaxflow.flowfield.induced_velocity`), beside
Pitt-Peters' uniform-load value (15π/32) tan(χ/2).  Then a coaxial finite-blade run at μ = 0.1,
and the lower disk's velocity over the disk at its end.
"""

import math

import matplotlib.pyplot as plt

import coaxflow
from coaxflow.contours import disk_contour, disk_field
from coaxflow.studies.forward_flight import fore_aft_gradient

mus = [0.0, 0.05, 0.1, 0.2, 0.3]
grads = [fore_aft_gradient(mu, harmonics=2, states=2) for mu in mus]
fig, ax = plt.subplots(figsize=(6, 3.4))
chi = [g["chi_deg"] for g in grads]
ax.plot(chi, [g["gradient_states"] for g in grads], "o-", label="model (states)")
ax.plot(chi, [g["gradient_exact"] for g in grads], "s--", label="exact field")
ax.plot(chi, [g["pitt_peters_uniform"] for g in grads], "k:", label="Pitt-Peters (uniform load)")
ax.set_xlabel("wake skew χ (deg)")
ax.set_ylabel(r"fore-aft gradient $\lambda_c/\lambda_0$")
ax.legend(fontsize="small")
fig.tight_layout()

period = 2 * math.pi / 3
ds = coaxflow.run({
    "model": {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 1, "sigma": 0.1,
              "lift_slope": 5.73, "freestream": 0.1, "advance_ratio": 0.1, "spacing": 0.25,
              "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
    "trim": {"mode": "pitch", "theta_U": 0.15, "theta_L": 0.15},
    "solver": {"method": "fast", "dt": period / 20, "t_end": 6 * math.pi, "terminal": "steady"},
    "output": {"r": [0.7], "psi_deg": [0.0, 180.0]},
})
print(f"delay d̄ = {ds.attrs['delay']:.3f}")
field = disk_field(ds, t=float(ds.t[-1]), r=[0.05 * i for i in range(21)], psi_deg=[3.0 * i for i in range(121)])
fig2, axes = plt.subplots(1, 2, subplot_kw={"projection": "polar"}, figsize=(9, 4.2))
disk_contour(field, "V_U", ax=axes[0], title=r"upper disk $V_U$, $\mu$ = 0.1")
disk_contour(field, "V_L", ax=axes[1], title=r"lower disk $V_L$, $\mu$ = 0.1")
fig2.tight_layout()
