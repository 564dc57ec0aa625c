"""
A parameter sweep
=================

:func:`coaxflow.sweep` runs every case of a product of dotted keys and stacks the results along
one dimension per key (here ``spacing``, and ``trim_C_T``: ``C_T`` is taken by a result variable).  ``workers=1`` runs the cases in this
process; ``workers=N`` uses N local processes and ``scheduler="tcp://host:8786"`` a Dask cluster
(docs/sweeps.md).  The same sweep from the command line is ``coaxflow sweep FILE.toml --out
result.nc`` with a ``[sweep]`` table (``examples/sweep_spacing.toml``).
"""

import matplotlib.pyplot as plt

import coaxflow

base = {
    "model": {"kind": "infinite-blade", "states": 4, "sigma": 0.1, "lift_slope": 5.73,
              "freestream": 0.1, "spacing": 1.0, "flapping": True, "lock_number": 5.0, "p_squared": 1.08},
    "trim": {"mode": "load-sharing", "C_T": 0.01},
    "solver": {"method": "fast", "dt": 0.05, "t_end": 30.0, "terminal": "steady"},
    "output": {"r": [0.7], "psi_deg": [0.0]},
}
ds = coaxflow.sweep(base, {"model.spacing": [0.25, 0.5, 1.0, 2.0], "trim.C_T": [0.005, 0.01]},
                    workers=1, progress=False)
print(ds.sizes)
print("status:", sorted(set(ds.status.values.ravel().tolist())))

fig, axes = plt.subplots(1, 2, sharey=True, figsize=(8, 3.4))
for ax, ct in zip(axes, ds.trim_C_T.values):
    for d in ds.spacing.values:
        ax.plot(ds.t, ds.V_L.sel(spacing=d, trim_C_T=ct, r=0.7, psi=0.0), label=f"d = {d:g}")
    ax.set_title(f"$C_T$ = {ct:g} per rotor")
    ax.set_xlabel(r"$\Omega t$")
axes[0].set_ylabel(r"$V_L$ at $\bar r$ = 0.7")
axes[0].legend(fontsize="small")
fig.tight_layout()
