"""Every controller side by side: the comparison table of the paper run (REPORT.md, README).

One row per controller (PD in both readings, AFC-CA, computed torque, sliding mode, DOB, ADRC,
time-delay control), all at their defaults (AFC-CA at the K_in the paper run's sweep finds):

* ATE in the paper's scenario (rad; mean over t and the five axes of |θ̄ − θ|);
* the disturbance-induced error: mean |θ_disturbed − θ_undisturbed| over the same run with and
  without the pulses (rad, :func:`biped_env.metrics.disturbance_induced_error`);
* the worst ATE under ±20 % mismatch: robots with link masses and inertias ×0.8 and ×1.2, the
  controller built from the nominal constants (a non-stable run is named);
* the peak joint torque in the paper's scenario (N·m; the step at t = 0 dominates it);
* the sensors the controller reads (checked by tests/test_comparison.py: it runs on those
  observation keys alone) and its parameters (read off the controller's parameter dataclass).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from biped_env.experiments import Job, Scenario, job

__all__ = ["COMPARATORS", "CONTROLLERS", "SENSOR_KEYS", "SENSOR_NAMES", "jobs", "table", "markdown",
           "parameters", "ROBUST_AFC"]

# Observation keys that come from a sensor (the references are not measurements).
SENSOR_NAMES = {"theta": "encoder angles", "theta_dot": "encoder rates",
                "theta_ddot_meas": "accelerometers", "current": "current sensors"}
# label → (registry kind, parameters beyond the defaults, sensor keys read, note on what else it needs)
CONTROLLERS: dict[str, tuple[str, dict[str, Any], tuple[str, ...], str]] = {
    "PD (inertia)": ("pd", {"mode": "inertia"}, ("theta", "theta_dot"), "diag(H)"),
    "PD (direct)": ("pd", {"mode": "direct"}, ("theta", "theta_dot"), ""),
    "AFC-CA": ("afc", {}, ("theta", "theta_dot", "theta_ddot_meas", "current"), "diag(H), Km"),
    "computed torque": ("ct", {}, ("theta", "theta_dot"), "the full model D, h, G"),
    "sliding mode": ("smc", {}, ("theta", "theta_dot"), "diag(H)"),
    "DOB": ("dob", {}, ("theta", "theta_dot"), "diag(H), its own command"),
    "ADRC": ("adrc", {}, ("theta",), "diag(H) (b₀), its own command"),
    "TDC": ("tdc", {}, ("theta", "theta_dot", "theta_ddot_meas", "current"), "diag(H), Km"),
}
SENSOR_KEYS = {label: keys for label, (_, _, keys, _) in CONTROLLERS.items()}
MISMATCH = (0.8, 1.2)
# ATE ratios within this fraction of 1 count as "the same" in the DOB/AFC-CA sentences.
SAME_WITHIN = 0.02


ROBUST_AFC = "AFC-CA (robust K_in)"


def _spec(label: str) -> tuple[str, dict[str, Any], tuple[str, ...], str]:
    return CONTROLLERS["AFC-CA"] if label == ROBUST_AFC else CONTROLLERS[label]


def _params(label: str, afc: dict[str, Any]) -> dict[str, Any]:
    kind, params, _, _ = _spec(label)
    return {**params, **afc} if kind == "afc" else dict(params)


def jobs(paper: Scenario, seed: int, afc: dict[str, Any],
         robust_afc: dict[str, Any] | None = None) -> list[Job]:
    """The runs of the table: per controller, the paper's scenario with and without the pulses
    (recorded, for θ) and the two mismatched robots. ``afc``: AFC-CA's K_in and filter;
    ``robust_afc``: those of the row "AFC-CA (robust K_in)" (only its jobs: run them apart, so
    they do not share a batch with the main AFC-CA runs)."""
    nodist = dataclasses.replace(paper, name="none", disturbance="none")
    robots = [dataclasses.replace(paper, name=f"robot ×{s:g}", plant_mass_scale=s) for s in MISMATCH]
    labels = [ROBUST_AFC] if robust_afc is not None else list(CONTROLLERS)
    out = []
    for label in labels:
        kind = _spec(label)[0]
        params = _params(label, robust_afc if robust_afc is not None else afc)
        out += [job(kind, paper, seed, True, f"{label}|dist", **params),
                job(kind, nodist, seed, True, f"{label}|nodist", **params)]
        out += [job(kind, robot, seed, False, f"{label}|{robot.name}", **params) for robot in robots]
    return out


def parameters(kind: str, params: dict[str, Any]) -> str:
    """The controller's parameters as built (defaults included), from its parameter dataclass."""
    from biped_env.experiments import Scenario as _Scenario
    from controllers import controller_class

    ctrl = controller_class(kind).from_env(_Scenario().nominal_plant(), **params)
    parts = []
    for field in dataclasses.fields(ctrl.params):
        value = getattr(ctrl.params, field.name)
        if value is None:
            continue
        parts.append(f"{field.name}={value:.4g}" if isinstance(value, float) else f"{field.name}={value}")
    return ", ".join(parts)


def table(results: Sequence[dict[str, Any]], afc: dict[str, Any],
          robust_afc: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """One row per controller from the results of :func:`jobs` (any order); with ``robust_afc``,
    the row "AFC-CA (robust K_in)" after AFC-CA's (its jobs among ``results``)."""
    from biped_env import metrics

    by_label = {r["label"]: r for r in results}
    labels = list(CONTROLLERS)
    if robust_afc is not None:
        labels.insert(labels.index("AFC-CA") + 1, ROBUST_AFC)
    rows = []
    for label in labels:
        kind, _, keys, needs = _spec(label)
        dist, nodist = by_label[f"{label}|dist"], by_label[f"{label}|nodist"]
        stable = dist["status"] == "stable" and nodist["status"] == "stable"
        die = (metrics.disturbance_induced_error(dist["trajectory"]["theta"], nodist["trajectory"]["theta"])
               if stable else None)
        worst: dict[str, Any] = {"ate": None, "case": None, "status": "stable"}
        for s in MISMATCH:
            run = by_label[f"{label}|robot ×{s:g}"]
            if run["status"] != "stable":
                worst = {"ate": None, "case": f"×{s:g}", "status": run["status"]}
                break
            if worst["ate"] is None or run["ate"] > worst["ate"]:
                worst = {"ate": run["ate"], "case": f"×{s:g}", "status": "stable"}
        params = _params(label, robust_afc if label == ROBUST_AFC else afc)
        rows.append({
            "controller": label, "kind": kind, "status": dist["status"],
            "ate": dist.get("ate"), "disturbance_induced_error": die,
            "max_error_after_t0": dist.get("max_error_after_t0"),
            "worst_mismatch_ate": worst["ate"], "worst_mismatch_case": worst["case"],
            "worst_mismatch_status": worst["status"],
            "peak_torque": dist["control_effort"]["peak_torque"] if dist["status"] != "unstable" else None,
            "sensors": [SENSOR_NAMES[k] for k in keys], "model": needs,
            "parameters": parameters(kind, params),
        })
    return rows


def _fmt(x: Any) -> str:
    return "—" if x is None else f"{x:.4f}" if abs(x) >= 1e-3 else f"{x:.2e}"


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The comparison table and the sentences computed from it."""
    lines = ["| controller | ATE [rad] | disturbance-induced error [rad] | worst ATE, robot mass ±20 % [rad] "
             "| peak torque [N·m] | sensors | model | parameters |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        worst = (f"{_fmt(r['worst_mismatch_ate'])} ({r['worst_mismatch_case']})"
                 if r["worst_mismatch_status"] == "stable"
                 else f"{r['worst_mismatch_status']} ({r['worst_mismatch_case']})")
        ate = _fmt(r["ate"]) if r["status"] == "stable" else r["status"]
        peak = "—" if r["peak_torque"] is None else f"{r['peak_torque']:.0f}"
        lines.append(f"| {r['controller']} | {ate} | {_fmt(r['disturbance_induced_error'])} | {worst} | "
                     f"{peak} | {', '.join(r['sensors'])} | {r['model'] or '—'} | {r['parameters']} |")
    ok = [r for r in rows if r["disturbance_induced_error"] is not None]
    best = min(ok, key=lambda r: r["disturbance_induced_error"])
    pd = next(r for r in rows if r["controller"] == "PD (inertia)")
    below = [r["controller"] for r in ok if r is not pd and r["disturbance_induced_error"]
             < pd["disturbance_induced_error"]]
    robust = [r["controller"] for r in rows if r["worst_mismatch_status"] != "stable"]
    factor = pd["disturbance_induced_error"] / best["disturbance_induced_error"]
    text = (f"Smallest disturbance-induced error: {best['controller']} "
            f"({_fmt(best['disturbance_induced_error'])} rad, {factor:.1f}× below PD (inertia)). "
            f"Below PD (inertia)'s {_fmt(pd['disturbance_induced_error'])} rad: {', '.join(below)}. ")
    text += ("Not stable on a robot 20 % lighter or heavier than its model: " + ", ".join(robust) + "."
             if robust else "Every controller stays stable on robots 20 % lighter and heavier.")
    peak_pd = pd["peak_torque"]
    higher = [f"{r['controller']} ({r['peak_torque']:.0f})" for r in rows
              if r["peak_torque"] is not None and r["peak_torque"] > 1.01 * peak_pd]
    if higher:
        text += (f" Peak torques above PD (inertia)'s {peak_pd:.0f} N·m (the step at t = 0): "
                 + ", ".join(higher) + " N·m.")
    return "\n".join(lines) + "\n\n" + text + (
        " The defaults of sliding mode, DOB, ADRC and TDC come from `python -m benchmarks.tuning` "
        "(`tuning.json`: stated procedure, every grid point): each is the lowest-ATE point of a grid "
        "among those stable, without limit cycle and without chattering on the nominal robot *and* "
        "on the ±20 % robots, whereas AFC-CA's K_in is the nominal optimum of its own sweep, at its "
        "stability edge (see Robustness)"
        + (f"; the row {ROBUST_AFC} has the K_in chosen for the mismatched robots instead." if any(
            r["controller"] == ROBUST_AFC for r in rows) else "."))


# The comparators of issue 12 (label → registry kind), at their defaults in the paper run's tables.
COMPARATORS = {"sliding mode": "smc", "DOB": "dob", "ADRC": "adrc", "TDC": "tdc"}


def dob_vs_afc_markdown(data: dict[str, Any]) -> str:
    """The DOB/AFC-CA table of :func:`benchmarks.tuning.dob_vs_afc` and what it shows."""
    tau_ms = 1e3 * data["filter_tau"]
    lines = [f"Both with IN = J_n = diag(H) and the same first-order filter (τ = {tau_ms:g} ms, "
             f"g = {data['cutoff']:g} rad/s): both estimate Q = IN·θ̈ − T. AFC-CA reads θ̈ from the "
             "accelerometers and T from the current sensors; the DOB differentiates the encoder rates and "
             "takes T from its own command.", "",
             "| condition | AFC-CA ATE [rad] | DOB ATE [rad] | AFC-CA dist.-induced [rad] "
             "| DOB dist.-induced [rad] | max action difference [N·m] |", "|---|---|---|---|---|---|"]

    def cell(entry: dict[str, Any], key: str) -> str:
        return _fmt(entry[key]) if entry["status"] == "stable" else entry["status"]

    for row in data["rows"]:
        a, d = row["AFC-CA"], row["DOB"]
        lines.append(f"| {row['condition']} | {cell(a, 'ate')} | {cell(d, 'ate')} | "
                     f"{cell(a, 'disturbance_induced_error')} | {cell(d, 'disturbance_induced_error')} | "
                     f"{row['max_action_difference']:.3g} |")
    ideal = data["rows"][0]
    groups: dict[str, list[str]] = {"worse": [], "same": [], "better": []}
    for r in data["rows"][1:]:
        a, d = r["AFC-CA"], r["DOB"]
        if d["status"] != "stable" and a["status"] == "stable":
            groups["worse"].append(f"{r['condition']} (DOB {d['status']})")
        elif a["status"] == "stable" and d["status"] == "stable":
            ratio = d["ate"] / a["ate"]
            key = "worse" if ratio > 1 + SAME_WITHIN else "better" if ratio < 1 - SAME_WITHIN else "same"
            groups[key].append(f"{r['condition']} (ATE ×{ratio:.2f})")
    text = (f"With ideal sensors the two laws give the same torques (largest difference "
            f"{ideal['max_action_difference']:.2g} N·m, rounding). ")
    if groups["worse"]:
        text += ("The DOB does worse where the torque it assumes is not the one applied: "
                 + ", ".join(groups["worse"]) + ". ")
    if groups["same"]:
        text += f"Within {100 * SAME_WITHIN:g} % of AFC-CA: " + ", ".join(groups["same"]) + ". "
    if groups["better"]:
        text += "The DOB does better under: " + ", ".join(groups["better"]) + "."
    return "\n".join(lines) + "\n\n" + text.strip()
