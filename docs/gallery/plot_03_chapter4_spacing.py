"""
Chapter 4: rotor spacing
========================

The infinite-blade coaxial model (``kind = "infinite-blade"``, Chapter 4) in hover with load
sharing (C_T = 0.01 per rotor, σ = 0.1, v = 0.1).  The steady state of each spacing d comes from
:func:`coaxflow.trim`; the ratio of the lower-rotor velocity induced by the upper rotor to the upper
rotor's own (V_LU / V_UU, Fig. 4-35) grows with spacing towards 2, the far-wake value of
momentum theory.
"""

import matplotlib.pyplot as plt
import numpy as np

import coaxflow
from coaxflow.models import build_model


def config(d):
    return coaxflow.parse_config({
        "model": {"kind": "infinite-blade", "states": 6, "sigma": 0.1, "lift_slope": 5.73,
                  "freestream": 0.1, "spacing": float(d)},
        "trim": {"mode": "load-sharing", "C_T": 0.01},
        "output": {"r": [0.3, 0.5, 0.7, 0.9], "psi_deg": [0.0]},
    }, time_steps=False)


spacings = [0.05, 0.1, 0.25, 0.5, 1.0, 2.0]
r = np.array([0.3, 0.5, 0.7, 0.9])
fig, ax = plt.subplots(figsize=(6, 3.5))
for d in spacings:
    cfg = config(d)
    model = build_model(cfg)
    system = model.system()
    tr = coaxflow.trim(cfg, model=model, system=system)
    V_LU = np.ravel(tr.steady.output(system, "V_LU"))
    V_UU = np.ravel(tr.steady.output(system, "V_UU"))
    ax.plot(r, V_LU / V_UU, "o-", label=f"d = {d:g}")
    print(f"d = {d:4.2f}: θ_U = {tr.pitch[0]:.4f}, θ_L = {tr.pitch[1]:.4f} rad")
ax.set_xlabel(r"$\bar r$")
ax.set_ylabel(r"$V_{LU}/V_{UU}$")
ax.legend(fontsize="small", ncol=2)
ax.set_title("steady lower-disk velocity from the upper rotor, by spacing")
fig.tight_layout()
