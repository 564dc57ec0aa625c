"""
Tandem rotors: two disks with offset hubs
=========================================

The configuration of ``examples/tandem.toml`` (issue 24, :doc:`/tandem`): the second rotor's hub 1.7 R aft of the first's
and 0.1 R below it, counter-rotating, in hover, both rotors trimmed to C_T = 0.005 (load sharing).
Each disk sees the other's potential field with its points moved by the offset, and the rear disk
feels the front rotor's wake (the adjoint co-states) only where the front wake reaches it
(:func:`coaxflow.tandem_coupling.wake_share`).  The velocities are over each disk in its own hub
frame; the interference makes the rear rotor need a different collective for the same thrust.
"""

import math

import matplotlib.pyplot as plt

import coaxflow
from coaxflow.contours import disk_contour, disk_field
from coaxflow.tandem_coupling import wake_share

cfg = coaxflow.parse_config({
    "model": {"kind": "finite-blade", "blades": 3, "harmonics": 2, "states": 2, "sigma": 0.1, "lift_slope": 5.73,
              "freestream": 0.1, "spacing": 0.1, "offset": [1.7, 0.0], "rotation": "counter",
              "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
    "trim": {"mode": "load-sharing", "C_T": 0.005},
    "solver": {"method": "fast", "dt": 2 * math.pi / 3 / 40, "t_end": 4 * math.pi, "terminal": "steady"},
    "output": {"r": [0.7], "psi_deg": [0.0]},
})
ds = coaxflow.run(cfg)
x0, y0 = cfg.model.offset
print(f"collective: front {ds.attrs['theta_U']:.5f} rad, rear {ds.attrs['theta_L']:.5f} rad")
print(f"share of the rear disk in the front rotor's wake (hover): {wake_share((x0, y0), cfg.model.spacing, 0.0):.3f}")

field = disk_field(ds, t=float(ds.t[-1]), r=[0.05 * i for i in range(21)], psi_deg=[3.0 * i for i in range(121)])
fig, axes = plt.subplots(1, 2, subplot_kw={"projection": "polar"}, figsize=(9, 4.2))
disk_contour(field, "V_U", ax=axes[0], title="front disk $V_U$")
disk_contour(field, "V_L", ax=axes[1], title="rear disk $V_L$ (1.7 R aft)")
fig.tight_layout()
