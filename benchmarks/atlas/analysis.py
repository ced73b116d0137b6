"""The atlas table, analysed: per-cell aggregates, AFC-CA against PD, the ≥ 2× region, the K_in
that is best in the worst case. Pure functions of the records (a pandas DataFrame) → JSON-ready
dicts; every sentence of the summary is built from the numbers.

A *cell* is one (K_in, filter, mismatch, sensor noise, motors, disturbance) for AFC-CA, or one
(mismatch, sensor noise, motors, disturbance) for PD, averaged over the seeds. A cell **fails**
when any of its runs falls (the env terminates it: a link beyond π/2, divergence) or its
undisturbed twin is not stable (it falls, or it sits at the torque limit in the last quarter of
the run without any disturbance: an unstable loop held by saturation). Saturating *under* a
disturbance is allowed (the RABBIT-class motors saturate during every 50 N·m pulse) and shows in
``saturation_time``. AFC-CA **beats PD by ≥ 2×** in a cell when it does not fail and its
disturbance-induced error (DIE) is at most half of PD's in the same condition, or PD fails there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from biped_env.metrics import ATE_DEFINITION

__all__ = ["summarize_atlas", "filter_label", "CONDITIONS", "WIN_RATIO"]

# AFC-CA "beats PD by ≥ 2×": its DIE at most this fraction of PD's.
WIN_RATIO = 0.5
# The columns that make a condition (besides the controller's own parameters).
CONDITIONS = ["scenario.plant_mass_scale", "scenario.noise", "scenario.actuators", "scenario.name"]
_FAIL_STATUS = ("unstable", "error")
_TWIN_FAIL = ("unstable", "limit_cycle")


def filter_label(tau: Any) -> str:
    """"off" for no filter, else the time constant in ms ("20 ms")."""
    if tau is None or (isinstance(tau, float) and math.isnan(tau)):
        return "off"
    return f"{1e3 * tau:g} ms"


def _finite(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _cells(frame):
    """AFC-CA cells and PD cells (seed means; ``fell``: any failed run in the cell)."""
    df = frame.copy()
    twin = df["twin_status"] if "twin_status" in df else None
    df["fell"] = df["status"].isin(_FAIL_STATUS)
    if twin is not None:
        df["fell"] |= twin.isin(_TWIN_FAIL)
    agg = {"ate": ("ate", "mean"), "die": ("disturbance_induced_error", "mean"), "fell": ("fell", "any"),
           "saturation": ("saturation_time", "mean"), "event_peak": ("event_peak_error_max", "mean"),
           "runs": ("status", "size")}
    afc = df[df["kind"] == "afc"].copy()
    afc["filter"] = afc["param.filter_tau"].map(filter_label)
    afc_cells = afc.groupby(["filter", "param.k_in", *CONDITIONS], dropna=False).agg(**agg).reset_index()
    pd_cells = df[df["kind"] == "pd"].groupby(CONDITIONS, dropna=False).agg(**agg).reset_index()
    merged = afc_cells.merge(pd_cells, on=CONDITIONS, suffixes=("", "_pd"), how="left")
    inf = np.inf
    die_afc = np.where(merged["fell"], inf, merged["die"])
    die_pd = np.where(merged["fell_pd"].fillna(True).astype(bool), inf, merged["die_pd"])
    with np.errstate(invalid="ignore", divide="ignore"):
        merged["ratio"] = die_afc / die_pd  # inf/inf → NaN, x/inf → 0
        merged["ratio_ate"] = (np.where(merged["fell"], inf, merged["ate"])
                               / np.where(merged["fell_pd"].fillna(True).astype(bool), inf, merged["ate_pd"]))
    merged["die_or_inf"] = die_afc
    merged["ate_or_inf"] = np.where(merged["fell"], inf, merged["ate"])
    pd_fell = merged["fell_pd"].fillna(True).astype(bool)
    merged["wins"] = ~merged["fell"] & (pd_fell | (merged["ratio"] <= WIN_RATIO))
    return merged, pd_cells


def _order(labels: Sequence[str]) -> list[str]:
    """Filter labels by time constant, "off" first."""
    return sorted(set(labels), key=lambda v: -1.0 if v == "off" else float(v.split()[0]))


def _condition_text(row) -> str:
    return (f"mass ×{row['scenario.plant_mass_scale']:g}, noise ×{row['scenario.noise']:g}, "
            f"{row['scenario.actuators']} motors, {row['scenario.name']}")


def _worst_by_k(sub, kins: Sequence[float]):
    """Per K_in: the worst (largest) DIE over the conditions it survives (NaN: it survives none)."""
    return sub[~sub["fell"]].groupby("param.k_in")["die"].max().reindex(kins)


def _robust_best(sub, kins: Sequence[float]) -> dict[str, Any]:
    """The K_in that fails in the fewest conditions of ``sub`` and, among those, has the least
    worst DIE over the conditions it survives; with its figures."""
    fails = sub.groupby("param.k_in")["fell"].sum()
    worst = _worst_by_k(sub, kins)
    ranking = sorted(kins, key=lambda k: (int(fails.loc[k]),
                                          np.inf if np.isnan(worst.loc[k]) else worst.loc[k]))
    best_k = ranking[0] if np.isfinite(worst.loc[ranking[0]]) else None
    best: dict[str, Any] = {"k_in": best_k}
    if best_k is not None:
        at = sub[sub["param.k_in"] == best_k]
        ok = at[~at["fell"]]
        worst_row = ok.loc[ok["die"].idxmax()]
        best.update(failed_conditions=int(fails.loc[best_k]), conditions=int(len(at)),
                    worst_die=float(worst.loc[best_k]), worst_ate=_finite(ok["ate"].max()),
                    worst_condition=_condition_text(worst_row),
                    worst_ratio_vs_pd=_finite(ok["ratio"].max()),
                    median_ratio_vs_pd=_finite(at["ratio"].median()),
                    win_fraction=float(at["wins"].mean()))
    return best


def _wins_everywhere(sub, kins: Sequence[float]) -> list[float]:
    """The K_in at which AFC-CA beats PD by ≥ 2× in every condition of ``sub``."""
    wins = sub.groupby("param.k_in")["wins"].all()
    return [k for k in kins if bool(wins.loc[k])]


def _most_wins(sub) -> dict[str, Any]:
    """The K_in at which AFC-CA beats PD by ≥ 2× in the most conditions of ``sub``."""
    share = sub.groupby("param.k_in")["wins"].mean()
    return {"k_in": float(share.idxmax()), "win_fraction": float(share.max())}


def _kin_text(chosen: Sequence[float], kins: Sequence[float]) -> str:
    """K_in values as runs of neighbours on the grid: "0.853…1.1", "0.109, 0.66" or "none"."""
    if not chosen:
        return "none"
    index = [kins.index(k) for k in chosen]
    runs: list[list[int]] = [[index[0]]]
    for i in index[1:]:
        if i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ", ".join(f"{kins[r[0]]:.3g}" if len(r) == 1 else f"{kins[r[0]]:.3g}…{kins[r[-1]]:.3g}"
                     for r in runs)


def summarize_atlas(frame, axes: dict[str, Any]) -> dict[str, Any]:
    """The JSON summary of an atlas table (see the module's docstring for the definitions)."""
    cells, pd_cells = _cells(frame)
    kins = sorted(cells["param.k_in"].unique().tolist())
    masses = sorted(cells["scenario.plant_mass_scale"].unique().tolist())
    filters = _order(cells["filter"].unique().tolist())
    actuators = list(dict.fromkeys(axes["actuators"]))
    n_conditions = len(pd_cells)
    per_filter: dict[str, Any] = {}
    for label in filters:
        sub = cells[cells["filter"] == label]
        heat: dict[str, Any] = {}
        for act in actuators:
            part = sub[sub["scenario.actuators"] == act]
            worst = part.groupby(["scenario.plant_mass_scale", "param.k_in"]).agg(
                ate=("ate_or_inf", "max"), die=("die_or_inf", "max"), fell=("fell", "sum"))
            heat[act] = {key: [[_finite(worst.loc[(m, k), key]) for k in kins] for m in masses]
                         for key in ("ate", "die")}
            heat[act]["fell"] = [[int(worst.loc[(m, k), "fell"]) for k in kins] for m in masses]
        wins = sub.groupby(["scenario.plant_mass_scale", "param.k_in"])["wins"].mean()
        win_matrix = [[float(wins.loc[(m, k)]) for k in kins] for m in masses]
        everywhere = _wins_everywhere(sub, kins)
        by_mass = {f"{m:g}": [k for j, k in enumerate(kins) if row[j] == 1.0]
                   for m, row in zip(masses, win_matrix, strict=True)}
        best = _robust_best(sub, kins)
        by_actuators = {}
        for act in actuators:
            part = sub[sub["scenario.actuators"] == act]
            every = _wins_everywhere(part, kins)
            share = part.groupby(["scenario.plant_mass_scale", "param.k_in"])["wins"].mean()
            by_actuators[act] = {"conditions": int(len(part) // len(kins)), "wins_everywhere_k_in": every,
                                 "win_fraction": [[float(share.loc[(m, k)]) for k in kins] for m in masses],
                                 "wins_everywhere_text": _kin_text(every, kins),
                                 "most_wins": _most_wins(part), "robust_best": _robust_best(part, kins),
                                 "fell_fraction": float(part["fell"].mean())}
        per_filter[label] = {
            "heatmaps": heat, "win_fraction": win_matrix, "wins_everywhere_k_in": everywhere,
            "wins_everywhere_text": _kin_text(everywhere, kins), "wins_all_conditions_by_mass": by_mass,
            "win_fraction_overall": float(sub["wins"].mean()), "fell_fraction": float(sub["fell"].mean()),
            "robust_best": best, "most_wins": _most_wins(sub), "by_actuators": by_actuators,
            "worst_die_by_k_in": [_finite(v) for v in _worst_by_k(sub, kins)],
            "failed_conditions_by_k_in": [int(sub[sub["param.k_in"] == k]["fell"].sum()) for k in kins],
        }
    ranked = {lab: (f["robust_best"]["failed_conditions"], f["robust_best"]["worst_die"])
              for lab, f in per_filter.items() if f["robust_best"]["k_in"] is not None}
    overall_label = min(ranked, key=ranked.get) if ranked else None
    pd_die = np.where(pd_cells["fell"], np.inf, pd_cells["die"])
    pd_ok = pd_cells[~pd_cells["fell"]]
    pd_summary = {"cells": int(len(pd_cells)), "fell": int(pd_cells["fell"].sum()),
                  "worst_die": _finite(pd_ok["die"].max()) if len(pd_ok) else None,
                  "median_die": _finite(np.median(pd_die)),
                  "worst_ate": _finite(pd_ok["ate"].max()) if len(pd_ok) else None,
                  "fell_by_actuators": pd_cells.groupby("scenario.actuators")["fell"].sum().astype(int)
                                       .reindex(actuators, fill_value=0).to_dict()}
    statuses = frame["status"].value_counts().to_dict()
    # every job's share of its batch's episodes (jobs + their twins)
    episodes = float((frame["batch_episodes"] / frame["batch_size"]).sum())
    counts = {"jobs": int(len(frame)), "episodes": int(round(episodes)),
              "afc_jobs": int((frame["kind"] == "afc").sum()), "pd_jobs": int((frame["kind"] == "pd").sum()),
              "afc_cells": int(len(cells)), "conditions": n_conditions,
              "status": {k: int(v) for k, v in statuses.items()}}
    summary = {"definitions": {
        "cell": "seed mean of one grid point; AFC-CA: (K_in, filter, mismatch, noise, motors, disturbance)",
        "fails": "a run of the cell falls, or its undisturbed twin falls or sits at the torque limit in the "
                 "last quarter of the run",
        "beats_pd_2x": f"AFC-CA does not fail and its DIE ≤ {WIN_RATIO:g} × PD's in the same condition "
                       "(or PD fails there)",
        "die": "disturbance-induced error: mean over time and axes of |θ_disturbed − θ_undisturbed|, rad",
        "ate": ATE_DEFINITION,
        "robust_best": "the K_in that fails in the fewest conditions and, among those, has the least worst "
                       "DIE over the conditions it survives"},
        "k_in": kins, "mass_scale": masses, "filters": filters, "actuators": actuators,
        "per_filter": per_filter, "pd": pd_summary, "counts": counts,
        "robust_best_filter": overall_label,
        "win_fraction_overall": float(cells["wins"].mean())}
    summary["headline"] = _headline(summary)
    return summary


def _headline(s: dict[str, Any]) -> str:
    parts = [f"AFC-CA beats PD by ≥ 2× in disturbance-induced error in "
             f"{100 * s['win_fraction_overall']:.0f} % of its {s['counts']['afc_cells']:,} cells"]
    for act in s["actuators"]:
        per = {lab: f["by_actuators"][act] for lab, f in s["per_filter"].items()}
        n = next(iter(per.values()))["conditions"]
        every = [(lab, p["wins_everywhere_text"]) for lab, p in per.items() if p["wins_everywhere_k_in"]]
        pd_fell = s["pd"]["fell_by_actuators"].get(act, 0)
        if every:
            parts.append(f"with the {act} motors it does so in every one of their {n} conditions for K_in "
                         + "; ".join(f"{text} (filter {lab})" for lab, text in every))
        else:
            best = max(per.items(), key=lambda item: item[1]["most_wins"]["win_fraction"])
            most = best[1]["most_wins"]
            parts.append(f"with the {act} motors no K_in does so in all of their {n} conditions (PD fails in "
                         f"{pd_fell} of them; the best K_in wins {100 * most['win_fraction']:.0f} % of them: "
                         f"{most['k_in']:.3g}, filter {best[0]})")
    best = s["robust_best_filter"]
    if best is not None:
        rb = s["per_filter"][best]["robust_best"]
        pd_worst = s["pd"]["worst_die"]
        pd_text = "—" if pd_worst is None else f"{pd_worst:.4f} rad"
        parts.append(f"over all conditions the worst-case-best K_in is {rb['k_in']:.3g} with filter {best}: "
                     f"it fails in {rb['failed_conditions']} of {rb['conditions']} conditions (PD: "
                     f"{s['pd']['fell']}), and its worst DIE elsewhere is {rb['worst_die']:.4f} rad, at "
                     f"{rb['worst_condition']} (PD's worst where it survives: {pd_text})")
    return "; ".join(parts) + "."
