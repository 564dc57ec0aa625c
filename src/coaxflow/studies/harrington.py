"""Validation: Harrington's coaxial rotor 1 in hover (NACA TN 2318, 1951) against the blade-element performance.

The measurement (``shared/validation/harrington_rotor1.csv``, digitized from the report's Fig. 4,
embedded here as :data:`MEASURED`): two 25-ft rotors, 2 blades each, R = 12.5 ft, spacing 2.33 ft
(d = 0.1864 R), solidity 0.027 per rotor (thrust-weighted chord), linear taper 2.92 root/tip,
untwisted, NACA four-digit symmetric sections, teetering hubs; coaxial (yaw trimmed: equal torques)
and one rotor alone; tip speeds 500 and 450 ft/s.  C_T and C_Q are per ONE disk area, the coaxial
rotor's thrusts and torques summed (the report's normalisation).

The model (nothing fitted to the points):

* geometry of the header: σ = 0.027, taper 2.92, no twist, no root cutout (the header gives none),
  tip loss B = 0.97 (the report's value), a = 5.73 per rad (§6.1's; the section is not stated);
* the drag polar c_d = d0 + d1 α + d2 α²: the shape d1 = −0.0216, d2 = 0.400 of the NACA 0012 rotor
  section polar c_d = 0.0087 − 0.0216α + 0.400α² (Bailey, NACA Rep. 716, 1941, as used in rotor
  texts, e.g. Gessow & Myers 1952), and d0 from the printed zero-thrust torque: at θ = 0 the
  untwisted blade has α = 0 everywhere, so C_Q0 = σ d0 ∫ s(r̄) r̄³ dr̄ for the coaxial pair, which
  with the tapered chord gives d0 = 0.01231 (the header's 0.0115 is the constant-chord σd0/8 per
  rotor);
* the momentum-consistent flow (``freestream = "momentum"``), torque balance for the coaxial rotor
  and the collective for the single one (:func:`coaxflow.performance.polar`);
* both kinds: infinite blades (N = 10 states) and Q = 2 finite blades (M = 2 harmonics, N = 4
  states per harmonic).

The nondimensional model has no tip speed: the 450 ft/s points meet the same prediction, and how
they differ from the 500 ft/s ones is the measured effect of Reynolds and Mach numbers.
``harrington_summary.json`` holds every number; docs/validation.md discusses them.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from coaxflow.config import parse_config
from coaxflow.coupling import BladeGeometry
from coaxflow.paths import owned_directory, write_text_atomic
from coaxflow.performance import operating_point, polar
from coaxflow.plots import polar_figure, save, style

__all__ = ["reproduce_harrington", "MEASURED", "GEOMETRY", "drag_polar", "model_table", "KINDS", "predict", "relative_errors",
           "interference_ratio", "PRINTED", "BAILEY_POLAR"]

#: (configuration, tip speed ft/s, C_Q, C_T) of the CSV (rotor 1, Fig. 4 of NACA TN 2318).
MEASURED = (
    ("coaxial", 500, 0.000083, 0.000225), ("coaxial", 500, 0.000091, 0.000661), ("coaxial", 500, 0.000104, 0.001021),
    ("coaxial", 500, 0.000124, 0.001513), ("coaxial", 500, 0.0001776, 0.002485), ("coaxial", 500, 0.0001853, 0.002593),
    ("coaxial", 500, 0.000208, 0.003016), ("coaxial", 500, 0.000228, 0.003126), ("coaxial", 500, 0.000240, 0.003291),
    ("coaxial", 500, 0.000277, 0.003743), ("coaxial", 500, 0.000272, 0.003821), ("coaxial", 500, 0.000308, 0.004217),
    ("coaxial", 500, 0.000354, 0.004615), ("coaxial", 500, 0.000390, 0.004926), ("coaxial", 500, 0.0004205, 0.005204),
    ("coaxial", 500, 0.0004625, 0.005575), ("coaxial", 450, 0.000200, 0.002887), ("coaxial", 450, 0.0002545, 0.003637),
    ("coaxial", 450, 0.000345, 0.004587), ("coaxial", 450, 0.000393, 0.005078), ("coaxial", 450, 0.000457, 0.005692),
    ("coaxial", 450, 0.000535, 0.006265), ("single", 500, 0.0000354, 0.000179), ("single", 500, 0.0000431, 0.000333),
    ("single", 500, 0.0000408, 0.000405), ("single", 500, 0.0000555, 0.000741), ("single", 500, 0.0000598, 0.000961),
    ("single", 500, 0.0000676, 0.001054), ("single", 500, 0.0000704, 0.00125), ("single", 500, 0.0000796, 0.001407),
    ("single", 500, 0.0000899, 0.001538), ("single", 500, 0.0001037, 0.001796), ("single", 500, 0.0001067, 0.001865),
    ("single", 500, 0.0001181, 0.002064), ("single", 500, 0.0001288, 0.002208), ("single", 500, 0.0001373, 0.002348),
    ("single", 500, 0.0001586, 0.002645), ("single", 500, 0.0001748, 0.002825), ("single", 500, 0.0001944, 0.0031),
    ("single", 500, 0.000236, 0.003468),
)  # fmt: skip

#: The report's printed numbers (CSV header): zero-thrust torque (coaxial, 500 ft/s), largest FM.
PRINTED = {"C_Q0_coaxial": 7.77e-5, "c_d0_header": 0.0115, "FM_max": {"coaxial": 0.635, "single": 0.615},
           "C_T_max": {"coaxial": 0.00557, "single": 0.00346}}  # fmt: skip
#: The NACA 0012 rotor-section polar c_d = 0.0087 − 0.0216α + 0.400α² (Bailey 1941); its d1, d2 are used.
BAILEY_POLAR = (0.0087, -0.0216, 0.400)
#: Rotor 1 (CSV header): σ per rotor, taper, spacing d/R, blades; the report's tip loss B; a per rad.
GEOMETRY = {"sigma": 0.027, "taper": 2.92, "spacing": 2.33 / 12.5, "blades": 2, "tip_loss": 0.97, "lift_slope": 5.73,
            "twist": 0.0, "root_cutout": 0.0}  # fmt: skip
#: The two model kinds compared (their resolution keys).
KINDS = {"infinite-blade": {"kind": "infinite-blade", "states": 10},
         "finite-blade Q=2": {"kind": "finite-blade", "blades": 2, "harmonics": 2, "states": 4}}  # fmt: skip
ROTORS = {"coaxial": 2, "single": 1}
#: Simple momentum theory of the coaxial pair's induced power over two isolated rotors at equal
#: total thrust: coplanar √2; lower rotor in the fully contracted upper wake, equal thrusts
#: (1 + √17)/4 (Leishman, Principles of Helicopter Aerodynamics, 2nd ed., 2006, §3.6; Leishman &
#: Syal, J. AHS 53(3), 2008); lower rotor in an uncontracted upper wake of velocity 2v_U over the
#: whole disk, equal thrusts, 1 + 1/√2 (derived in docs/validation.md).
MOMENTUM_RATIOS = {"coplanar": math.sqrt(2.0), "contracted wake": (1.0 + math.sqrt(17.0)) / 4.0,
                   "uncontracted wake": 1.0 + 1.0 / math.sqrt(2.0)}  # fmt: skip


def drag_polar() -> dict:
    """d0 from the printed C_Q0 with the tapered chord, d1 and d2 of Bailey's polar (module docstring)."""
    g = BladeGeometry(taper=GEOMETRY["taper"], root_cutout=GEOMETRY["root_cutout"], tip_loss=GEOMETRY["tip_loss"])
    m3 = g.moment(3, GEOMETRY["root_cutout"], 1.0)  # ∫ s r̄³ dr̄ over the whole blade (drag has no tip loss)
    d0 = PRINTED["C_Q0_coaxial"] / (GEOMETRY["sigma"] * m3)  # C_Q0 = 2 rotors × (σ/2) d0 ∫ s r̄³ dr̄
    return {"d0": d0, "d1": BAILEY_POLAR[1], "d2": BAILEY_POLAR[2], "chord_moment_3": m3,
            "d0_constant_chord": PRINTED["C_Q0_coaxial"] / (2.0 * GEOMETRY["sigma"] / 8.0)}  # fmt: skip


def model_table(kind: str, configuration: str) -> dict:
    """The ``[model]`` table of rotor 1 for a kind (:data:`KINDS`) and ``coaxial`` or ``single``."""
    g = {k: v for k, v in GEOMETRY.items() if k != "blades"}
    pol = drag_polar()
    return {**KINDS[kind], **g, "drag": [pol["d0"], pol["d1"], pol["d2"]], "freestream": "momentum",
            "rotors": ROTORS[configuration]}  # fmt: skip


def _config(kind: str, configuration: str, C_T: float = 0.003):
    table = {"model": model_table(kind, configuration), "trim": {"mode": "torque-balance", "C_T": C_T}}
    if KINDS[kind]["kind"] == "finite-blade":  # fast needs dt to divide the blade period 2π/Q
        Q = KINDS[kind]["blades"]
        table["solver"] = {"dt": 2.0 * math.pi / Q / 64, "t_end": 2.0 * math.pi / Q * 4}
    return parse_config(table)


def measured(configuration: str, tip_speed: int | None = 500) -> tuple[np.ndarray, np.ndarray]:
    """(C_T, C_Q) of the measured points, sorted by C_T (``tip_speed`` None: both speeds)."""
    rows = sorted((ct, cq) for c, v, cq, ct in MEASURED if c == configuration and (tip_speed is None or v == tip_speed))
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


def predict(kind: str, configuration: str, thrusts) -> list[dict]:
    """The model's polar records (:func:`coaxflow.performance.polar`) at the total C_T ``thrusts``."""
    return polar(_config(kind, configuration), [float(c) for c in thrusts])


def relative_errors(records: list[dict], configuration: str, tip_speed: int = 500) -> list[dict]:
    """C_Q,model/C_Q,measured − 1 at each measured C_T of a tip speed that the records were computed at."""
    by_ct = {round(r["C_T"], 9): r for r in records}
    out = []
    for ct, cq in zip(*measured(configuration, tip_speed)):
        rec = by_ct.get(round(float(ct), 9))
        if rec is None:
            continue
        fm_meas = ct**1.5 / (math.sqrt(2.0) * cq)
        out.append({"C_T": float(ct), "C_Q_measured": float(cq), "C_Q_model": rec["C_Q"], "rel_error": rec["C_Q"] / cq - 1.0,
                    "FM_measured": fm_meas, "FM_model": rec["FM"]})  # fmt: skip
    return out


def interference_ratio(spacings, *, C_T: float = 0.004, mode: str = "load-sharing") -> list[dict]:
    """Induced power of the coaxial pair over that of two isolated rotors at the same total C_T
    (infinite blades, rotor 1's blade without drag, the momentum flow), against the spacing d.

    ``mode``: ``load-sharing`` (equal thrusts C_T/2) or ``torque-balance``.
    """
    base = model_table("infinite-blade", "single") | {"drag": [0.0, 0.0, 0.0]}

    def induced(rotors, d, trim):
        cfg = parse_config({"model": base | {"rotors": rotors, "spacing": float(d)}, "trim": trim})
        return operating_point(cfg).performance

    iso = induced(1, 1.0, {"mode": "load-sharing", "C_T": 0.5 * C_T})
    kappa = iso.C_Qi / ((0.5 * C_T) ** 1.5 / math.sqrt(2.0))
    rows = []
    for d in spacings:
        trim = {"mode": mode, "C_T": 0.5 * C_T if mode == "load-sharing" else C_T}
        p = induced(2, d, trim)
        rows.append({"spacing": float(d), "ratio": p.C_Qi / (2.0 * iso.C_Qi), "upper_share": p.rotors[0].C_T / p.C_T,
                     "isolated_kappa": kappa})  # fmt: skip
    return rows


def _ratio_figure(rows_eq, rows_tb):
    import matplotlib.pyplot as plt

    with style():
        fig, ax = plt.subplots(constrained_layout=True)
        ax.plot([r["spacing"] for r in rows_eq], [r["ratio"] for r in rows_eq], marker="o", label="model, equal thrusts")
        if rows_tb:
            ax.plot([r["spacing"] for r in rows_tb], [r["ratio"] for r in rows_tb], marker="s", label="model, torque balance")
        styles = {"coplanar": ":", "contracted wake": "--", "uncontracted wake": "-."}
        for name, val in MOMENTUM_RATIOS.items():
            ax.axhline(val, color="gray", ls=styles[name], lw=1.0, label=f"momentum theory, {name}: {val:.3f}")
        ax.set(xscale="log", xlabel="rotor spacing d/R", ylabel="induced power: coaxial / two isolated rotors",
               title="Fig. V-3: coaxial interference against spacing (same total C_T, infinite blades)")
        ax.legend(fontsize=7)
    return fig


def reproduce_harrington(out: Path, *, progress: bool = False, quick: bool = False) -> list[Path]:
    """Write the rotor 1 figures, the C_Q error table and ``harrington_summary.json`` into ``out``.

    ``quick`` (smoke tests): the infinite-blade kind only, at two measured C_T per configuration,
    and the interference ratio at two spacings.
    """
    start = time.perf_counter()
    out = owned_directory(out, "study folder")
    written: list[Path] = []
    kinds = ["infinite-blade"] if quick else list(KINDS)
    summary: dict = {"geometry": GEOMETRY, "drag_polar": drag_polar(), "printed": PRINTED, "kinds": {k: KINDS[k] for k in kinds},
                     "normalisation": "C_T = T/(ρπR²(ΩR)²), C_Q = Q/(ρπR²(ΩR)²R): one disk area, rotors summed",
                     "quick": quick, "configurations": {}}  # fmt: skip
    for configuration in ("coaxial", "single"):
        ct500 = measured(configuration, 500)[0]
        ct_all = np.unique(np.concatenate([measured(configuration, None)[0], [0.0001]]))
        thrusts = ct500[[len(ct500) // 2, -1]] if quick else ct_all
        res: dict = {}
        curves = {}
        for kind in kinds:
            t0 = time.perf_counter()
            recs = predict(kind, configuration, thrusts)
            errs = relative_errors(recs, configuration)
            big = [e for e in errs if e["C_T"] >= 0.002]
            res[kind] = {"records": recs, "errors_500": errs, "seconds": time.perf_counter() - t0,
                         "max_abs_rel_error_C_T_ge_0.002": max((abs(e["rel_error"]) for e in big), default=None),
                         "FM_max_model_in_measured_range": max(r["FM"] for r in recs if r["C_T"] <= ct500.max() + 1e-12),
                         "FM_max_printed": PRINTED["FM_max"][configuration]}  # fmt: skip
            res[kind]["FM_max_difference"] = res[kind]["FM_max_model_in_measured_range"] - PRINTED["FM_max"][configuration]
            res[kind]["rel_error_450"] = [{"C_T": e["C_T"], "rel_error": e["rel_error"]} for e in relative_errors(recs, configuration, 450)]
            curves[f"{kind} (model)"] = ([r["C_T"] for r in recs], [r["C_Q"] for r in recs])
        summary["configurations"][configuration] = res
        meas = {f"measured, {v} ft/s": measured(configuration, v) for v in (500, 450) if measured(configuration, v)[0].size}
        num = "1" if configuration == "coaxial" else "2"
        what = "coaxial rotor (torque balance)" if configuration == "coaxial" else "single rotor"
        fig = polar_figure(curves, meas, title=f"Fig. V-{num}: Harrington rotor 1, {what}, hover, momentum flow; C_T, C_Q per one disk area")
        written.append(save(fig, out / f"figV_{num}_harrington_{configuration}_polar.png"))
    spacings = (0.1, 0.5) if quick else (0.05, 0.1, 0.186, 0.25, 0.5, 1.0, 2.0)
    rows_eq = interference_ratio(spacings)
    rows_tb = [] if quick else interference_ratio(spacings, mode="torque-balance")
    summary["interference"] = {"C_T_total": 0.004, "equal_thrust": rows_eq, "torque_balance": rows_tb,
                               "momentum_theory": MOMENTUM_RATIOS}  # fmt: skip
    written.append(save(_ratio_figure(rows_eq, rows_tb), out / "figV_3_interference_vs_spacing.png"))
    table = out / "harrington_errors.md"
    write_text_atomic(table, _error_table(summary))
    written.append(table)
    summary["seconds"] = time.perf_counter() - start
    path = out / "harrington_summary.json"
    write_text_atomic(path, json.dumps(summary, indent=1, default=float))
    written.append(path)
    return written


def _error_table(summary: dict) -> str:
    """Markdown: the relative C_Q error at each measured C_T (500 ft/s), per kind."""
    lines = ["# Harrington rotor 1: relative C_Q error at each measured C_T (500 ft/s)", "",
             "C_T, C_Q per one disk area; error = C_Q,model / C_Q,measured − 1; FM = C_T^1.5/(√2 C_Q).", ""]  # fmt: skip
    for configuration, res in summary["configurations"].items():
        kinds = list(res)
        lines += [f"## {configuration}", "", "| C_T | C_Q measured | FM measured | " + " | ".join(f"{k}: C_Q, error, FM" for k in kinds) + " |",
                  "|---|---|---|" + "---|" * len(kinds)]  # fmt: skip
        rows = {e["C_T"]: [e] for e in res[kinds[0]]["errors_500"]}
        for k in kinds[1:]:
            for e in res[k]["errors_500"]:
                rows.setdefault(e["C_T"], []).append(e)
        for ct in sorted(rows):
            es = rows[ct]
            cells = " | ".join(f"{e['C_Q_model']:.4g}, {100 * e['rel_error']:+.1f} %, {e['FM_model']:.3f}" for e in es)
            lines.append(f"| {ct:.6f} | {es[0]['C_Q_measured']:.4g} | {es[0]['FM_measured']:.3f} | {cells} |")
        lines.append("")
        for k in kinds:
            r = res[k]
            worst = r["max_abs_rel_error_C_T_ge_0.002"]
            lines.append(f"* {k}: largest |error| at C_T ≥ 0.002: " + (f"{100 * worst:.1f} %" if worst is not None else "—")
                         + f"; largest FM up to the largest C_T measured at 500 ft/s {r['FM_max_model_in_measured_range']:.3f} "
                         f"against the printed {r['FM_max_printed']:.3f}")
        lines.append("")
    return "\n".join(lines)
