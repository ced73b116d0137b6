"""The paper's experiment, analysed: the paper's own numbers, the K_in grid and its optimum, the
stability edge and the filter-constant study (section 3.2.1). Pure functions on result dicts;
the runs come from :mod:`biped_env.experiments`."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from biped_env.experiments import Scenario, job
from biped_env.experiments.episode import T0_LATE

__all__ = ["PAPER", "DURATION", "T0_LATE", "FILTER_STUDY", "KIN_RANGE", "MARGIN_K_IN", "PD_MODES", "kin_grid",
           "refine_grid", "find_optimum", "kin_sweep", "good_range", "stability_limit", "filter_study",
           "merge_sweeps", "tau_label", "interval"]

# The paper's own numbers (section 5 and the conclusions).
PAPER = {
    "ate_pd": 0.1604,  # rad
    "ate_afc": 0.0408,  # rad
    "afc_over_pd": 0.25,  # "merely 25 %"
    "pd_axis1_final_error": 0.048,  # rad, "12.47 % of the desired reference value"
    "pd_axis1_final_error_percent": 12.47,
    "afc_axis1_settling_time": 0.31,  # s, "to remain within 0.16 % of its desired reference value"
    "afc_settling_band": 0.0016,
    "afc_max_error_after_0p54": 0.0203,  # rad, "below 0.0203 rad (for all of the five axes) after 0.54 s"
    "k_in_optimum": 4.2,
    "k_in_swept": [0.2, 4.0],
}

DURATION = 2.0  # s, section 4
PD_MODES = ("inertia", "direct")
# Filter constants (s) compared in the filter study; None = no filter.
FILTER_STUDY = (None, 0.002, 0.005, 0.010, 0.020, 0.050)
# K_in points of the sweep: a log grid over 0.05…6 and a refinement around its best point.
KIN_RANGE = (0.05, 6.0)
# The filter rule: the loop must stay stable for K_in from 1 up to this (a gain margin of 1.5:
# the real inertia may be a third smaller than the modelled diag(H)).
MARGIN_K_IN = 1.5


def kin_grid(n: int, lo: float = KIN_RANGE[0], hi: float = KIN_RANGE[1]) -> np.ndarray:
    """n log-spaced K_in values over [lo, hi], plus K_in = 1 (IN = diag(H), section 3.2.1 step 3)
    and K_in = 1.5 (the margin the filter rule asks for, :func:`filter_study`)."""
    return np.union1d(np.round(np.geomspace(lo, hi, n), 6), [1.0, MARGIN_K_IN])


def refine_grid(kins: np.ndarray, ates: Sequence[float | None], n: int) -> np.ndarray:
    """n new K_in points between the neighbours of the best stable point (denser where it matters)."""
    values = np.array([np.inf if a is None else a for a in ates])
    best = int(np.argmin(values))
    lo = kins[max(best - 1, 0)]
    hi = kins[min(best + 1, len(kins) - 1)]
    new = np.geomspace(lo, hi, n + 2)[1:-1]
    return np.setdiff1d(np.round(new, 6), np.round(kins, 6))


def find_optimum(kins: Sequence[float], results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The K_in of least ATE among stable points, and whether it is interior."""
    ates = np.array([r["ate"] if r["status"] == "stable" else np.inf for r in results])
    if not np.isfinite(ates).any():
        return {"k_in": None, "ate": None, "interior": False, "index": None}
    best = int(np.argmin(ates))
    interior = 0 < best < len(ates) - 1 and ates[best - 1] > ates[best] < ates[best + 1]
    return {"k_in": float(kins[best]), "ate": float(ates[best]), "interior": bool(interior), "index": best}


def kin_sweep(kins: Sequence[float], scenario: Scenario, filter_tau: float | None, seed: int,
              runner: Callable[..., list[dict[str, Any]]], desc: str = "K_in sweep",
              **runner_kw) -> dict[str, Any]:
    """ATE of AFC-CA against K_in (section 3.2.1), every point kept (unstable ones flagged)."""
    kins = np.sort(np.asarray(kins, dtype=np.float64))
    jobs = [job("afc", scenario, seed, k_in=float(k), filter_tau=filter_tau) for k in kins]
    results = runner(jobs, desc=desc, **runner_kw)
    return {
        "filter_tau": filter_tau,
        "k_in": kins.tolist(),
        "ate": [r["ate"] if r["status"] == "stable" else None for r in results],
        "ate_raw": [r.get("ate") for r in results],
        "max_error_after_t0": [r.get("max_error_after_t0") for r in results],
        "status": [r["status"] for r in results],
        "optimum": find_optimum(kins, results),
    }


def good_range(sweep: dict[str, Any], tolerance: float = 0.10) -> tuple[float, float] | None:
    """The K_in span (contiguous around the optimum) whose ATE is within ``tolerance`` of the best."""
    opt = sweep["optimum"]
    if opt["index"] is None:
        return None
    ates = [np.inf if a is None else a for a in sweep["ate"]]
    limit = opt["ate"] * (1.0 + tolerance)
    lo = hi = opt["index"]
    while lo > 0 and ates[lo - 1] <= limit:
        lo -= 1
    while hi < len(ates) - 1 and ates[hi + 1] <= limit:
        hi += 1
    return sweep["k_in"][lo], sweep["k_in"][hi]


def stability_limit(sweep: dict[str, Any], statuses: tuple[str, ...] = ("unstable", "limit_cycle")
                    ) -> list[float | None] | None:
    """[last stable K_in, first K_in above it whose status is in ``statuses``] above the optimum."""
    opt = sweep["optimum"]["index"]
    if opt is None:
        return None
    last = sweep["k_in"][opt]
    for k, status in zip(sweep["k_in"][opt:], sweep["status"][opt:], strict=True):
        if status in statuses:
            return [last, k]
        if status == "stable":
            last = k
    return [last, None]


def _stable_range(sweep: dict[str, Any]) -> str:
    ks = [k for k, s in zip(sweep["k_in"], sweep["status"], strict=True) if s == "stable"]
    return f"{min(ks):.3g}…{max(ks):.3g}" if ks else "none"


def filter_study(sweeps: Sequence[dict[str, Any]], chosen: float | None,
                 chosen_edge: Sequence[float | None] | None = None) -> dict[str, Any]:
    """The filter-constant comparison (same coarse K_in grid for every τ) and the decision rule.

    ``chosen_edge``: the stability edge of the chosen τ from the refined sweep (for the margin).
    """
    rows = []
    for sw in sweeps:
        gr = good_range(sw)
        opt = sw["optimum"]
        late = None if opt["index"] is None else sw["max_error_after_t0"][opt["index"]]
        row = {
            "filter_tau": sw["filter_tau"], "label": tau_label(sw["filter_tau"]),
            "k_in": opt["k_in"], "ate": opt["ate"], "max_error_after_t0": late,
            "good_range": "none" if gr is None else f"{gr[0]:.3g}…{gr[1]:.3g}",
            "good_range_ratio": None if gr is None else gr[1] / gr[0],
            "stable_range": _stable_range(sw),
        }
        rows.append(row)
        row["k_in_1_status"] = next(
            (st for k, st in zip(sw["k_in"], sw["status"], strict=True) if abs(k - 1.0) < 1e-9), None)
        row["margin_ok"] = all(st == "stable" for k, st in zip(sw["k_in"], sw["status"], strict=True)
                               if 1.0 - 1e-9 <= k <= MARGIN_K_IN + 1e-9)
        row["ate_at_k_in_1"] = next(
            (a for k, a in zip(sw["k_in"], sw["ate"], strict=True) if abs(k - 1.0) < 1e-9), None)
        row["stability_edge"] = stability_limit(sw)
    best = min(r["ate"] for r in rows if r["ate"] is not None)
    # Rule: the shortest filter (fastest disturbance rejection, least lag) whose loop is stable for
    # every K_in in [1, 1.5]: IN = the unscaled diagonal diag(H) (the paper's starting value) with a
    # gain margin of 1.5 for a robot lighter than its model.
    ordered = sorted(rows, key=lambda r: -1.0 if r["filter_tau"] is None else r["filter_tau"])
    ok = [r for r in ordered if r["margin_ok"]]
    recommended = ok[0]["filter_tau"] if ok else None
    unstable_at_1 = [r["label"] for r in ordered if not r["margin_ok"]]
    chosen_row = next((r for r in rows if r["filter_tau"] == chosen), None)
    decision = (
        f"All filter constants reach nearly the same best ATE (best {best:.4f} rad: the outer loop's "
        "step transient dominates it) at their own optimum K_in, but the filter moves the stability "
        "edge in K_in: the optimum always sits just below that edge, and a longer filter pushes the "
        "edge up while it slows the rejection of each pulse (max error after 0.54 s at the optimum "
        "grows with τ). Since the optimum is a cliff edge, the filter is chosen for margin, not for the "
        "last digit of ATE. Rule: the shortest τ whose loop is stable for every K_in in "
        f"[1, {MARGIN_K_IN:g}] "
        "(IN = the unscaled diag(H), the paper's starting value, with a gain margin of "
        f"{MARGIN_K_IN:g} for a robot lighter than its model) — "
        + (f"failing it: {', '.join(unstable_at_1)}; " if unstable_at_1 else "")
        + f"so τ = {tau_label(recommended)}. The default is τ = {tau_label(chosen)}"
        + ("" if chosen_row is None or chosen_row["k_in"] is None else
           f" (optimum K_in {chosen_row['k_in']:.3g}, ATE {chosen_row['ate']:.4f} rad, max error after "
           f"0.54 s {chosen_row['max_error_after_t0']:.4f} rad)")
        + (" — the rule's choice." if recommended == chosen else " — NOT the rule's choice on this run.")
        + " With it the loop stays stable up to K_in ≈ "
        + interval(chosen_edge if chosen_edge else (chosen_row or {}).get("stability_edge"))
        + "; the price of the longer filter is a slower rejection of each pulse (see the max-error column)."
    )
    return {"rows": rows, "recommended_filter_tau": recommended,
            "rule": f"shortest tau stable for every K_in in [1, {MARGIN_K_IN:g}]",
            "decision": decision}


def merge_sweeps(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    order = np.argsort(np.concatenate([a["k_in"], b["k_in"]]))
    merged: dict[str, Any] = {"filter_tau": a["filter_tau"]}
    for key in ("k_in", "ate", "ate_raw", "max_error_after_t0", "status"):
        both = list(a[key]) + list(b[key])
        merged[key] = [both[i] for i in order]
    fake = [{"ate": x, "status": s} for x, s in zip(merged["ate_raw"], merged["status"], strict=True)]
    merged["optimum"] = find_optimum(merged["k_in"], fake)
    return merged


def tau_label(tau: float | None) -> str:
    return "off" if tau is None else f"{tau * 1e3:g} ms"


def interval(edge: Sequence[float | None] | None, upper: bool = False) -> str:
    """'a–b' for a stability edge [last stable, first unstable]."""
    if edge is None:
        return "?"
    lo, hi = edge
    if upper:
        return "beyond the sweep" if hi is None else f"{hi:.3g}"
    return f"{lo:.3g} (the whole sweep)" if hi is None else f"{lo:.3g}–{hi:.3g}"
