"""The walking atlas's numbers from its table: where each controller walks, AFC-CA against PD (its
outer loop alone), and stepping (the foot-placement layer) against the same controller without it.

A **cell** is one condition (``scenario.name``) × robot mass × sensor noise × seed; a controller's
outcome in it is walked / stalled / fell (:mod:`biped_env.experiments.walking`). "Walk rate" is the
share of cells walked. A pairwise comparison (A against B) counts the cells where A walks and B
does not ("helps") and the other way round ("hurts"), over the cells both have a record for.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["summarize", "compare", "answer"]

CELL = ["scenario.name", "scenario.plant_mass_scale", "scenario.noise", "seed"]


def _rate(frame, outcome: str = "walked") -> float:
    return float((frame["status"] == outcome).mean()) if len(frame) else math.nan


def _median(values) -> float | None:
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else None


def compare(frame, a: str, b: str) -> dict[str, Any]:
    """A against B (controller labels) over their common cells: helps/hurts counts, overall and
    by family, mass and sensor noise, and where both walk the median ratio A/B of the peak
    phase-aligned deviation (disturbed cells), of |speed error| and of the cost of transport."""
    left = frame[frame["label"] == a].set_index(CELL)
    right = frame[frame["label"] == b].set_index(CELL)
    common = left.index.intersection(right.index)
    left, right = left.loc[common], right.loc[common]
    a_walks, b_walks = (left["status"] == "walked").to_numpy(), (right["status"] == "walked").to_numpy()
    helps, hurts = a_walks & ~b_walks, ~a_walks & b_walks
    family = left["family"].to_numpy()
    mass = left.index.get_level_values("scenario.plant_mass_scale").to_numpy()
    noise = left.index.get_level_values("scenario.noise").to_numpy()

    def by(keys: np.ndarray) -> dict[str, dict[str, int]]:
        out = {}
        for key in dict.fromkeys(keys.tolist()):
            m = keys == key
            out[f"{key:g}" if isinstance(key, float) else str(key)] = {
                "cells": int(m.sum()), "helps": int(helps[m].sum()), "hurts": int(hurts[m].sum()),
                "a_walks": int(a_walks[m].sum()), "b_walks": int(b_walks[m].sum())}
        return out

    both = a_walks & b_walks
    ratios = {}
    for column in ("deviation_peak", "cost_of_transport"):
        if column in left:
            x, y = left[column].to_numpy(dtype=float)[both], right[column].to_numpy(dtype=float)[both]
            ok = np.isfinite(x) & np.isfinite(y) & (y > 0)
            ratios[column] = _median(x[ok] / y[ok]) if ok.any() else None
    if "speed_error" in left:
        x = np.abs(left["speed_error"].to_numpy(dtype=float)[both])
        y = np.abs(right["speed_error"].to_numpy(dtype=float)[both])
        ok = np.isfinite(x) & np.isfinite(y) & (y > 0)
        ratios["abs_speed_error"] = _median(x[ok] / y[ok]) if ok.any() else None
    return {"a": a, "b": b, "cells": int(len(common)), "helps": int(helps.sum()), "hurts": int(hurts.sum()),
            "a_walks": int(a_walks.sum()), "b_walks": int(b_walks.sum()), "both_walk": int(both.sum()),
            "by_family": by(family), "by_mass": by(mass.astype(float)), "by_noise": by(noise.astype(float)),
            "median_ratio_where_both_walk": ratios,
            "helps_conditions": _top(left.index[helps]), "hurts_conditions": _top(left.index[hurts])}


def _top(index, n: int = 6) -> list[list[Any]]:
    """The conditions that occur most often in ``index`` (of cells), with their counts."""
    names = index.get_level_values("scenario.name").tolist() if len(index) else []
    counts: dict[str, int] = {}
    for name in names:
        counts[name] = counts.get(name, 0) + 1
    return [[k, v] for k, v in sorted(counts.items(), key=lambda kv: -kv[1])[:n]]


def summarize(frame, axes: dict[str, Any], conds: Sequence[tuple[str, str]]) -> dict[str, Any]:
    """The atlas's summary (every number the JSON, figures and paragraph use)."""
    frame = frame.copy()
    families = dict(conds)
    frame["family"] = frame["scenario.name"].map(families).fillna("other")
    batches = frame.dropna(subset=["batch_episodes"]).drop_duplicates(["batch_wall_s", "batch_cpu_s"])
    episodes = int(batches["batch_episodes"].sum()) + int((frame["status"] == "error").sum())
    labels = [c for c in axes["controllers"] if c in set(frame["label"])]
    cond_names = [name for name, _ in conds]
    per_controller = {}
    walks = []
    for label in labels:
        rows = frame[frame["label"] == label]
        plain = rows[rows["scenario.name"] == "undisturbed"]
        per_controller[label] = {
            "jobs": int(len(rows)),
            "walked": _rate(rows), "stalled": _rate(rows, "stalled"), "fell": _rate(rows, "fell"),
            "errors": int((rows["status"] == "error").sum()),
            "walked_by_family": {f: _rate(rows[rows["family"] == f])
                                 for f in dict.fromkeys(families.values())},
            "walked_by_mass": {f"{m:g}": _rate(rows[rows["scenario.plant_mass_scale"] == m])
                               for m in axes["mass_scale"]},
            "walked_by_noise": {f"{s:g}": _rate(rows[rows["scenario.noise"] == s]) for s in axes["noise"]},
            "undisturbed": {  # medians over the undisturbed flat-ground runs that walked
                f"{column}_median": _median(plain.loc[plain["status"] == "walked", column])
                for column in ("speed_error", "cost_of_transport", "step_length_std", "foot_slip")
            },
        }
        walks.append([_rate(rows[rows["scenario.name"] == name]) for name in cond_names])
    comparisons = {}
    if AFC_PD[0] in labels and AFC_PD[1] in labels:
        comparisons["afc_vs_pd"] = compare(frame, *AFC_PD)
    kin = {label: per_controller[label]["walked"] for label in labels if label.startswith("AFC-CA K_in")}
    for a, b in STEPPING:
        if a in labels and b in labels:
            comparisons[f"{a} vs {b}"] = compare(frame, a, b)
    summary = {
        "episodes": episodes, "jobs": int(len(frame)), "twins": episodes - int(len(frame)),
        "status_counts": {k: int(v) for k, v in frame["status"].value_counts().items()},
        "controllers": labels, "conditions": cond_names,
        "families": families, "walk_rate": walks, "per_controller": per_controller,
        "afc_k_in_walk_rate": kin, "comparisons": comparisons,
        "definitions": {
            "outcome": "walked / stalled / fell: fell = the env terminated; stalled = upright with an "
                       "interval of 2 s without a touchdown (biped_env.experiments.walking.STALL_GAP)",
            "cell": "condition x robot mass x sensor noise x seed",
            "helps": "cells where A walks and B does not (hurts: the other way round)",
            "deviation_peak": "largest phase-aligned per-step deviation from the undisturbed twin, rad",
        },
    }
    summary["answer"] = answer(summary)
    return summary


AFC_PD = ("AFC-CA K_in 1", "PD")
STEPPING = (("FP + PD", "PD"), ("FP + AFC-CA", "AFC-CA K_in 1"))


def _families_where(c: dict[str, Any], key: str, top: int = 3) -> str:
    """", most under pushes (3 of 6), …" for the families with most ``key`` cells ("" if none)."""
    rows = sorted(((f, v[key], v["cells"]) for f, v in c["by_family"].items() if v[key]), key=lambda r: -r[1])
    where = ", ".join(f"{f} ({n} of {cells})" for f, n, cells in rows[:top])
    return f", most under {where}" if rows else ""


def _pct(x: float | None) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{100 * x:.0f} %"


def answer(s: dict[str, Any]) -> str:
    """The atlas's answer in one paragraph, generated from the numbers."""
    parts = []
    pc = s["per_controller"]
    if pc:
        best = max(pc, key=lambda k: pc[k]["walked"])
        worst = min(pc, key=lambda k: pc[k]["walked"])
        parts.append(f"Over {s['episodes']:,} episodes, {best} walks in {_pct(pc[best]['walked'])} of its "
                     f"cells and {worst} in {_pct(pc[worst]['walked'])}.")
    c = s["comparisons"].get("afc_vs_pd")
    if c:
        ratio = c["median_ratio_where_both_walk"]
        dev = ratio.get("deviation_peak")
        parts.append(
            f"AFC-CA (K_in 1) against PD, its outer loop alone, over {c['cells']:,} common cells: "
            f"AFC-CA walks in {c['a_walks']:,} and PD in {c['b_walks']:,}; the estimate helps (AFC-CA "
            f"walks, PD does not) in {c['helps']} cells{_families_where(c, 'helps')}, and "
            f"hurts (PD walks, AFC-CA does not) in {c['hurts']}{_families_where(c, 'hurts')}"
            + (f"; where both walk a disturbance, AFC-CA's peak deviation from its undisturbed twin is "
               f"{dev:.2f}× PD's (median)" if dev is not None else "") + ".")
        mass = c["by_mass"]
        shifts = [f"×{m}: {v['helps']} / {v['hurts']}" for m, v in mass.items()]
        parts.append("Helps / hurts by robot mass: " + ", ".join(shifts) + ".")
    kin = s["afc_k_in_walk_rate"]
    if kin:
        rates = ", ".join(f"{k.split()[-1]}: {_pct(v)}" for k, v in kin.items())
        parts.append(f"AFC-CA's walk rate by K_in: {rates}.")
    for a, b in STEPPING:
        c = s["comparisons"].get(f"{a} vs {b}")
        if c:
            fam = c["by_family"]
            pushes = [f"{f} {v['helps']} / {v['hurts']} of {v['cells']}"
                      for f, v in fam.items() if "push" in f]
            parts.append(f"Stepping ({a} against {b}) helps in {c['helps']} cells and hurts in {c['hurts']}"
                         + (f" (pushes, helps / hurts: {'; '.join(pushes)})" if pushes else "") + ".")
    return " ".join(parts)
