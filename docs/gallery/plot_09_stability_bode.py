"""
Stability and a Bode plot
=========================

The delay systems are linear, so their stability and frequency response are exact
(:mod:`coaxflow.analysis`, docs/analysis.md): :func:`~coaxflow.analysis.roots` lists the rightmost
characteristic roots of Δ(s) (with the true delay and the co-state window, no Padé approximant),
and :func:`~coaxflow.analysis.frequency_response` evaluates the transfer function T(iω) from a
pitch input to an output.  The case: the coaxial proof of concept with flapping, d = 1.
The command-line equivalents are ``coaxflow stability CONFIG.toml`` and ``coaxflow response``.
"""

import matplotlib.pyplot as plt
import numpy as np

import coaxflow
from coaxflow.analysis import frequency_response, roots

cfg = coaxflow.parse_config({
    "model": {"kind": "poc-coaxial", "k": 1.0, "h": 1.0, "spacing": 1.0,
              "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
    "trim": {"mode": "load-sharing", "total_lift": 1.0},
}, time_steps=False)

spectrum = roots(cfg, n=8)
print(f"verified by: {spectrum.verification}")
for root in spectrum.roots:
    print(f"s = {root.value.real:+.4f} {root.value.imag:+.4f}i   dominated by {root.participation[0][0]}")

freq = np.logspace(-2, 1, 120)
fr = frequency_response(cfg, input="theta_U", output="V_L", freq=freq)

fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
ax1.loglog(fr.freq, fr.gain[:, 0])
ax1.set_ylabel(r"$|T(i\omega)|$, $\theta_U \to V_L$")
ax2.semilogx(fr.freq, fr.phase_unwrapped_deg[:, 0])
ax2.set_ylabel("phase (deg)")
ax2.set_xlabel(r"$\omega$ (rad per unit $\Omega t$)")
fig.tight_layout()

fig2, ax = plt.subplots(figsize=(4.5, 3.5))
s = np.array([r.value for r in spectrum.roots])
ax.plot(s.real, s.imag, "x", ms=8)
ax.plot(s.real, -s.imag, "x", ms=8, color="C0")
ax.axvline(0.0, color="k", lw=0.8)
ax.set_xlabel(r"Re $s$")
ax.set_ylabel(r"Im $s$")
ax.set_title("rightmost characteristic roots")
fig2.tight_layout()
