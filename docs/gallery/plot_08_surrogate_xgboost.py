"""
A surrogate against xgboost
===========================

Chapter 7 trains gradient-boosted trees (xgboost) on the lower-disk velocity V_L(r̄; d, σ, γ) of
the finite-blade model.  Here a small grid of the same dataset recipe
(:func:`coaxflow.dataset.chapter7_recipe`, 12 cases) is built in this process, and two models of
:mod:`coaxflow.surrogate` are trained on every fifth radial station (``split =
"intermediate:0.05"``, Fig. 7-36) and tested on the stations in between: ``xgboost`` and
``shape-rbf`` (the velocity as a sum of the inflow shape functions in r̄, docs/surrogates.md).
"""

import dataclasses

import matplotlib.pyplot as plt

from coaxflow import surrogate
from coaxflow.dataset import build, chapter7_recipe

quick = chapter7_recipe(quick=True)
recipe = dataclasses.replace(quick, axes={"model.spacing": [0.1, 0.15, 0.2, 0.3],
                                          "model.sigma": [0.08, 0.1, 0.12],
                                          "model.lock_number": [5.0]})
rows, result = build(recipe, workers=1, progress=False)
print(f"{len(rows)} rows, {int((result.status == 'ok').sum())} cases")

models = {}
for name in ("xgboost", "shape-rbf"):
    models[name], scores = surrogate.train(rows, name, "intermediate:0.05", seed=0)
    print(f"{name:10s} rmse {scores['rmse']:.2e}  max |error| {scores['max_abs']:.2e}  "
          f"(trained on {scores['n_train']}, tested on {scores['n_test']} rows)")

case = rows[(rows.spacing == 0.15) & (rows.sigma == 0.1)]
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(case.r, case.V_L, "k-", lw=2, label="finite-blade model")
ax.plot(case.r[::5], case.V_L[::5], "ko", label="training stations")
for name, model in models.items():
    ax.plot(case.r, model.predict(case), "--", label=name)
ax.set_xlabel(r"$\bar r$")
ax.set_ylabel(r"$V_L$ (per ΩR)")
ax.set_title("d = 0.15, σ = 0.1, γ = 5")
ax.legend(fontsize="small")
fig.tight_layout()
