"""
Load sharing and Table 3-1
==========================

The coaxial proof of concept (``kind = "poc-coaxial"``, k = h = 1) trimmed for equal lift
(App. D.1).  :func:`coaxflow.trim` solves the steady equations of the delay system; the corrected
closed form D.16-D.17 (:func:`coaxflow.trim.poc_load_sharing_pitch`) and the printed Table 3-1 are
beside it.  The lower rotor needs more pitch, the less so the farther the wake has decayed.
"""

import math

import matplotlib.pyplot as plt

import coaxflow
from coaxflow.trim import poc_load_sharing_pitch

table_3_1 = {0.2: (1.33, 1.67), 1.0: (1.06, 1.94), 2.0: (1.01, 1.99), 4.0: (1.00, 2.00)}
lam = 2 * math.pi / 3

print(" d    θ_U    θ_L    D.16-17 θ_U, θ_L   Table 3-1")
for d, printed in table_3_1.items():
    tr = coaxflow.trim({"model": {"kind": "poc-coaxial", "k": 1.0, "h": 1.0, "spacing": d},
                        "trim": {"mode": "load-sharing", "total_lift": 1.0}})
    closed = poc_load_sharing_pitch(k=1.0, h=1.0, q=math.exp(-lam * d))
    print(f"{d:3.1f}  {tr.pitch[0]:.4f} {tr.pitch[1]:.4f}   {closed[0]:.4f}, {closed[1]:.4f}     {printed}")

# the response to the trimmed pitch step at d = 1
ds = coaxflow.run({"model": {"kind": "poc-coaxial", "k": 1.0, "h": 1.0, "spacing": 1.0},
                   "trim": {"mode": "load-sharing", "total_lift": 1.0},
                   "solver": {"method": "convolution", "dt": 0.05, "t_end": 8.0}})
fig, ax = plt.subplots(figsize=(6, 3.5))
for name in ("V_U", "V_L", "F_U", "F_L"):
    ax.plot(ds.t, ds[name], label=name)
ax.axvline(ds.attrs["delay"], color="grey", lw=0.8, ls=":")
ax.set_xlabel(r"$\Omega t$")
ax.legend(ncol=2)
ax.set_title("load-shared step, d = 1 (the dotted line: the delay)")
fig.tight_layout()
