"""Metrics that isolate disturbance rejection, and K_in with a margin (issue 9, sections 5–7).

* :func:`disturbance_metrics`: for a run and its undisturbed twin (same controller, seed and
  settings), the disturbance-induced error, the ATE after 0.54 s and, per pulse, the peak
  deviation and the recovery time (:mod:`biped_env.metrics`).
* :func:`mismatch_sweep`: the K_in sweep again, on the sweep library
  (:func:`biped_env.experiments.run`), on the nominal robot and on robots with every link mass and
  inertia ×0.8 and ×1.2 while the controller keeps the nominal model, with the disturbance
  metrics on the nominal one. :func:`robust_choice` picks the K_in that minimises the worst ATE
  over those plants and its gain margin to the nominal stability edge.
* :func:`critically_damped_settling`: the settling time that follows from λ alone.
* :func:`late_error_peaks`: when and on which axis the error after 0.54 s peaks, per pulse.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from biped_env import metrics
from biped_env.experiments import Scenario
from biped_env.experiments.episode import T0_LATE
from biped_env.experiments.records import RECOVERY_BAND

__all__ = ["disturbance_metrics", "disturbance_metrics_of_jobs", "mismatch_sweep", "robust_choice",
           "critically_damped_settling",
           "late_error_peaks", "MISMATCH_SCALES", "RECOVERY_BAND"]

# The plants of the robust choice: every link mass and inertia × these factors (1 = nominal).
MISMATCH_SCALES = (0.8, 1.0, 1.2)


def _none_if_nan(x: float) -> float | None:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def disturbance_metrics(run: dict[str, Any], twin: dict[str, Any], windows: Sequence[tuple[float, float]],
                        t0: float = T0_LATE, band: float = RECOVERY_BAND) -> dict[str, Any]:
    """Section 5's metrics of ``run`` against ``twin`` (both with ``trajectory``, same reference).

    Returns: ``disturbance_induced_error`` (rad, mean over t and axes of |θ_d − θ_u|),
    ``ate_after_t0`` (rad, over t ≥ t0), ``ate_undisturbed`` (rad), ``t0`` (s), per pulse
    ``pulse_peak_error`` (rad) and ``pulse_recovery_time`` (s from the pulse's start until the
    deviation stays within ``band`` rad; None if not before the next pulse), their maxima, ``band``.
    """
    a, b = run["trajectory"], twin["trajectory"]
    deviation = np.asarray(a["theta"]) - np.asarray(b["theta"])  # θ_disturbed − θ_undisturbed
    time = np.asarray(a["time"])
    out: dict[str, Any] = {
        "disturbance_induced_error": metrics.disturbance_induced_error(a["theta"], b["theta"]),
        "ate_after_t0": metrics.ate_after(time, a["error"], t0),
        "ate_undisturbed": metrics.ate(np.asarray(b["error"])[1:]),  # the control steps (no t = 0)
        "t0": t0, "band": band,
    }
    if windows:
        pulses = metrics.pulse_metrics(time, deviation, windows, band)
        out["pulse_peak_error"] = pulses["peak_error"].tolist()
        out["pulse_recovery_time"] = [_none_if_nan(x) for x in pulses["recovery_time"].tolist()]
        out["pulse_peak_error_max"] = float(np.max(pulses["peak_error"]))
        rec = out["pulse_recovery_time"]
        out["pulse_recovery_time_max"] = None if any(r is None for r in rec) else max(rec)
    return out


def disturbance_metrics_of_jobs(jobs: Sequence[Any], runner, **runner_kw) -> list[dict[str, Any] | None]:
    """Section 5's metrics for each job: the job rerun with its trajectories beside its
    undisturbed twin (:meth:`Scenario.undisturbed`: same controller, seed, model and sensor noise),
    in a call of its own (so the jobs' own batches, and their numbers, stay as they are).
    None where either run diverged."""
    import dataclasses

    recorded = [dataclasses.replace(j, record=True) for j in jobs]
    twins: dict[tuple, Any] = {}
    for j in recorded:
        key = (j.kind, j.params, j.scenario.undisturbed(), j.seed)
        twins.setdefault(key, dataclasses.replace(j, scenario=key[2], label=f"{j.label} (twin)"))
    results = runner(recorded + list(twins.values()), **runner_kw)
    own, twin_results = results[: len(recorded)], dict(zip(twins, results[len(recorded):], strict=True))
    out: list[dict[str, Any] | None] = []
    for j, run in zip(recorded, own, strict=True):
        twin = twin_results[(j.kind, j.params, j.scenario.undisturbed(), j.seed)]
        if run["status"] == "unstable" or twin["status"] == "unstable":
            out.append(None)
            continue
        out.append(disturbance_metrics(run, twin, j.scenario.disturbance_windows()))
    return out


def late_error_peaks(trajectory: dict[str, Any], windows: Sequence[tuple[float, float]],
                     t0: float = T0_LATE) -> list[dict[str, Any]]:
    """For each pulse window starting at or after ``t0`` − its length (the spans after t0): the
    time, axis (1-based) and size of the largest |θ̄ − θ| from the window's start to the next."""
    time = np.asarray(trajectory["time"])
    error = np.abs(np.asarray(trajectory["error"]))
    out = []
    starts = [w[0] for w in windows] + [math.inf]
    for (start, end), stop in zip(windows, starts[1:], strict=True):
        span = (time > t0) & (time >= start) & (time < stop)
        if not span.any():
            continue
        idx = np.flatnonzero(span)
        flat = int(np.argmax(error[idx].max(axis=1)))
        k = idx[flat]
        axis = int(np.argmax(error[k]))
        out.append({"time": float(time[k]), "axis": axis + 1, "error": float(error[k, axis]),
                    "pulse_start": float(start), "pulse_end": float(end)})
    return out


def critically_damped_settling(bandwidth: float, band: float) -> float:
    """Time (s) after which the error of the ideal critically damped loop ë + 2λė + λ²e = 0 from
    a step (e(0) = step, ė(0) = 0: e/step = (1 + λt)·e^(−λt)) stays within ``band``·step."""
    if not (bandwidth > 0 and 0 < band < 1):
        raise ValueError(f"bandwidth must be positive and band in (0, 1), got {bandwidth!r}, {band!r}")
    # (1 + x)e^(−x) is decreasing for x > 0: bisection on x = λt.
    lo, hi = 0.0, 1.0
    while (1 + hi) * math.exp(-hi) > band:
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if (1 + mid) * math.exp(-mid) > band else (lo, mid)
    return hi / bandwidth


def mismatch_sweep(kins: Sequence[float], scenario: Scenario, filter_tau: float | None, seed: int,
                   workers: int = 1, progress: bool = False,
                   scales: Sequence[float] = MISMATCH_SCALES) -> dict[str, Any]:
    """AFC-CA against K_in on robots with link masses and inertias × ``scales`` (controller
    nominal), through :func:`biped_env.experiments.run`; disturbance metrics on every plant.

    Returns per scale (key ``f"{scale:g}"``): ``ate``, ``status``, ``disturbance_induced_error``,
    ``ate_after_t0``, ``pulse_peak_error_max``, ``pulse_recovery_time_max`` (lists over ``k_in``;
    None where not stable), and ``worst_ate`` (None where some plant is not stable).
    """
    from biped_env.experiments import grid, run

    kins = sorted(float(k) for k in kins)
    jobs = grid("afc", scenario, seeds=(seed,), params={"filter_tau": filter_tau}, param_grid={"k_in": kins},
                scenario_grid={"plant_mass_scale": list(scales)},
                metrics=("tracking", "disturbance", "pulses"))
    frame = run(jobs, backend="processes" if workers > 1 else "serial", workers=workers,
                progress=progress, desc="K_in × plant mismatch")
    per_scale: dict[str, dict[str, list]] = {}
    for scale in scales:
        rows = frame[np.isclose(frame["scenario.plant_mass_scale"], scale)].sort_values("param.k_in")
        stable = (rows["status"] == "stable").to_numpy()

        def column(name: str, rows=rows, stable=stable) -> list[float | None]:
            if name not in rows:
                return [None] * len(rows)
            values = rows[name].to_numpy(dtype=float)
            return [float(v) if ok and math.isfinite(v) else None
                    for v, ok in zip(values, stable, strict=True)]

        per_scale[f"{scale:g}"] = {
            "ate": column("ate"), "status": rows["status"].tolist(),
            "disturbance_induced_error": column("disturbance_induced_error"),
            "ate_after_t0": column("ate_after_t0"), "ate_undisturbed": column("ate_undisturbed"),
            "pulse_peak_error_max": column("event_peak_error_max"),
            "pulse_recovery_time_max": column("event_recovery_time_max"),
        }
    worst = []
    for i in range(len(kins)):
        values = [per_scale[f"{s:g}"]["ate"][i] for s in scales]
        worst.append(None if any(v is None for v in values) else max(values))
    return {"k_in": kins, "scales": list(scales), "filter_tau": filter_tau, "per_scale": per_scale,
            "worst_ate": worst, "recovery_band": RECOVERY_BAND}


def robust_choice(mismatch: dict[str, Any], edge: Sequence[float | None] | None,
                  nominal_k_in: float | None) -> dict[str, Any]:
    """The K_in of least worst-case ATE (stable on every plant), and the gain margins (the
    nominal stability edge's last stable K_in over the chosen K_in) of it and of the nominal
    optimum."""
    kins, worst = mismatch["k_in"], mismatch["worst_ate"]
    candidates = [i for i, w in enumerate(worst) if w is not None]
    if not candidates:
        return {"k_in": None, "worst_ate": None, "gain_margin": None, "nominal_gain_margin": None}
    best = min(candidates, key=lambda i: worst[i])
    k_r = kins[best]
    edge_lo = None if edge is None else edge[0]
    nominal = mismatch["per_scale"]["1"]
    nom_index = None if nominal_k_in is None else int(np.argmin(np.abs(np.array(kins) - nominal_k_in)))
    return {
        "k_in": k_r, "worst_ate": worst[best], "index": best,
        "nominal_ate": nominal["ate"][best],
        "disturbance_induced_error": nominal["disturbance_induced_error"][best],
        "gain_margin": None if edge_lo is None else edge_lo / k_r,
        "gain_margin_db": None if edge_lo is None else 20 * math.log10(edge_lo / k_r),
        "nominal_optimum": nominal_k_in,
        "nominal_optimum_worst_ate": None if nom_index is None else worst[nom_index],
        "nominal_optimum_statuses": (None if nom_index is None else
                                     {s: mismatch["per_scale"][s]["status"][nom_index]
                                      for s in mismatch["per_scale"]}),
        "nominal_gain_margin": (None if edge_lo is None or nominal_k_in is None else edge_lo / nominal_k_in),
        "stability_edge": None if edge is None else list(edge),
    }
