"""
Harrington's coaxial rotor
==========================

Rotor performance against measurement (docs/validation.md): Harrington's coaxial rotor 1 (NACA
TN 2318) with its taper, tip loss and drag polar, the infinite-blade model with the
momentum-consistent flow (``freestream = "momentum"``) and a torque-balance trim at each total
thrust.  :func:`coaxflow.studies.harrington.predict` computes the polar
(:func:`coaxflow.performance.polar`); the measured points are
:func:`coaxflow.studies.harrington.measured`.  The command ``coaxflow reproduce harrington``
draws the full figure set.
"""

import matplotlib.pyplot as plt
import numpy as np

from coaxflow.performance import figure_of_merit
from coaxflow.studies.harrington import measured, predict, relative_errors

ct_meas, cq_meas = measured("coaxial")
kind = "infinite-blade"  # a key of KINDS (the other: "finite-blade Q=2")
records = predict(kind, "coaxial", ct_meas)
ct = np.array([r["C_T"] for r in records])
cq = np.array([r["C_Q"] for r in records])
for e in relative_errors(records, "coaxial"):
    print(f"C_T = {e['C_T']:.4f}: C_Q model/measured − 1 = {e['rel_error']:+.3f}")

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
ax1.plot(cq_meas, ct_meas, "ko", label="Harrington (measured)")
ax1.plot(cq, ct, "C0-", label=f"coaxflow ({kind})")
ax1.set_xlabel("$C_Q$")
ax1.set_ylabel("$C_T$")
ax1.legend(fontsize="small")
ax2.plot(ct_meas, figure_of_merit(ct_meas, cq_meas), "ko", label="measured")
ax2.plot(ct, figure_of_merit(ct, cq), "C0-", label="coaxflow")
ax2.set_xlabel("$C_T$")
ax2.set_ylabel("figure of merit")
ax2.legend(fontsize="small")
fig.tight_layout()
