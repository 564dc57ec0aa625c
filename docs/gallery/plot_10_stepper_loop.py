"""
The stepper in a simulator loop
===============================

:class:`coaxflow.stepper.Stepper` advances the model by one step per call, as a flight simulator
or a controller in the loop needs (the FMU of ``coaxflow fmu`` wraps the same object).  Here a
host loop holds the coaxial proof of concept at the load-shared operating point, then applies a
collective gust of pitch at Ωt = 5 and an integral controller on the lower rotor's pitch that
brings the lower-disk velocity back to its trim value.
"""

import matplotlib.pyplot as plt
import numpy as np

from coaxflow.stepper import Stepper

cfg = {
    "model": {"kind": "poc-coaxial", "k": 1.0, "h": 1.0, "spacing": 1.0},
    "trim": {"mode": "load-sharing", "total_lift": 1.0},
    "solver": {"dt": 0.05, "t_end": 30.0, "terminal": "steady"},
}
stepper = Stepper.from_config(cfg)
theta_trim = stepper.trim_pitch.copy()
print("outputs:", stepper.labels, " trim pitch:", np.round(theta_trim, 4))

# settle at the trim first, then record the target
for _ in range(400):
    y = stepper.step(theta_trim)
target = y[stepper.labels.index("V_L")]

t, V_U, V_L, theta_L = [], [], [], []
integral, gain = 0.0, 0.4
for _ in range(600):
    gust = 0.1 if 5.0 <= stepper.t - 20.0 < 6.0 else 0.0
    pitch = theta_trim + np.array([gust, gust + integral])
    y = stepper.step(pitch)
    error = target - y[stepper.labels.index("V_L")]
    integral += gain * error * stepper.dt
    t.append(stepper.t - 20.0)
    V_U.append(y[0])
    V_L.append(y[1])
    theta_L.append(pitch[1])

fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
ax1.plot(t, V_U, label="$V_U$")
ax1.plot(t, V_L, label="$V_L$")
ax1.axhline(target, color="grey", lw=0.8, ls=":")
ax1.legend()
ax2.plot(t, theta_L, color="C2", label=r"$\theta_L$ (controller)")
ax2.set_xlabel(r"$\Omega t$ after settling")
ax2.legend()
fig.tight_layout()
