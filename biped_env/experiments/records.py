"""Table rows: one flat record per job, from a batch of jobs that share a model.

A record holds the job's id, label, kind, seed, its parameters (``param.<name>``) and scenario
fields (``scenario.<field>``), status and termination reason, the metric groups the job asked
for (:data:`biped_env.experiments.jobs.METRICS`), the versions and the wall time. Units: rad, s,
N·m. Missing numbers are NaN (e.g. the metrics of a run that diverged); a job that raised is a
record with ``status = "error"`` and the exception in ``error``.

Jobs asking for "disturbance" or "pulses" get an undisturbed twin (same controller, gains,
model, sensor noise and seed; :meth:`Scenario.undisturbed`), run in the same vector env and
shared by every job of the batch that has the same twin.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Sequence
from typing import Any

import numpy as np

from biped_env.experiments.episode import T0_LATE, Trajectories, simulate
from biped_env.experiments.jobs import Job, model_key
from biped_env.experiments.record_base import base_record
from biped_env.experiments.record_base import copies as _copies

__all__ = ["record_batch", "base_record", "error_records", "metric_columns", "RECOVERY_BAND",
           "TIMING_COLUMNS"]

# rad: a disturbance event counts as rejected once the deviation from the undisturbed twin stays
# within 1 mrad on every axis (≈ 0.16 % of the paper's 0.385 rad step, section 5.2's band).
RECOVERY_BAND = 1e-3
# Columns that describe how the job ran, not what it computed: timing (machine, moment; the
# batch's wall and CPU time in its worker) and its batch (jobs in it, episodes simulated with the
# twins). Left out of comparisons.
TIMING_COLUMNS = ("wall_s", "batch_wall_s", "batch_cpu_s", "batch_size", "batch_episodes")
# What the columns every record may have hold (the metric columns hold numbers: metric_columns).
RECORD_KINDS = {**dict.fromkeys(("job_id", "label", "kind", "metrics", "status", "reason", "error",
                                 "twin_status"), "str"),
                **dict.fromkeys(("seed", "t_end", *TIMING_COLUMNS), "number")}


def _tracking(out: Trajectories, idx: np.ndarray) -> dict[str, np.ndarray]:
    """Tracking metrics of the copies ``idx``, each an array over them (rad, s)."""
    from biped_env import metrics

    e = out.error[:, idx]  # (T+1, J, 5)
    per_axis = metrics.ate_per_axis(e[1:])  # (J, 5): the ATE over the control steps (no t = 0)
    cols: dict[str, np.ndarray] = {"ate": per_axis.mean(axis=-1), "rmse": metrics.rmse(e)}
    cols.update({f"ate_axis{k + 1}": per_axis[:, k] for k in range(5)})
    cols["max_error_after_t0"] = (metrics.max_error_after(out.time, e, T0_LATE) if out.time[-1] > T0_LATE
                                  else np.full(len(idx), np.nan))
    settle = metrics.settling_time(out.time, e, out.step_target[idx], metrics.STANDARD_BAND)
    cols["settling_time_2pct"] = settle.max(axis=-1)  # NaN if an axis never settles
    cols["final_error"] = np.abs(e[-1]).max(axis=-1)
    return cols


def _effort(out: Trajectories, idx: np.ndarray) -> dict[str, np.ndarray]:
    """RMS and peak joint torque (N·m), ∫Στ² dt (N²·m²·s), time at the torque limit (s) and, when
    the env models the stance foot, the time it would tip or slip (s)."""
    from biped_env import metrics

    effort = metrics.control_effort(out.time[1:], out.torque[:, idx])
    cols = {"rms_torque": np.asarray(effort["rms_torque"]), "peak_torque": np.asarray(effort["peak_torque"]),
            "integral_torque_sq": np.asarray(effort["integral_torque_sq"]),
            "saturation_time": out.clipped_steps[idx] * out.dt}
    if out.tipping_steps is not None:  # s during which a real stance foot would tip / slip
        cols["foot_tipping_time"] = out.tipping_steps[idx] * out.dt
        cols["foot_slipping_time"] = out.slipping_steps[idx] * out.dt
    return cols


def _disturbance(out: Trajectories, idx: np.ndarray, twins: np.ndarray) -> dict[str, np.ndarray]:
    """Disturbance-induced error (rad, against the twins), the twins' ATE, ATE after 0.54 s."""
    from biped_env import metrics

    e, e_twin = out.error[:, idx], out.error[:, twins]
    # θ_d − θ_u = (θ̄ − e_d) − (θ̄ − e_u): the two runs share the reference.
    cols = {"disturbance_induced_error": metrics.disturbance_induced_error(-e, -e_twin),
            "ate_undisturbed": metrics.ate(e_twin[1:])}  # the control steps, as "ate"
    cols["ate_after_t0"] = (metrics.ate_after(out.time, e, T0_LATE) if out.time[-1] >= T0_LATE
                            else np.full(len(idx), np.nan))
    return cols


def _pulses(out: Trajectories, idx: np.ndarray, twins: np.ndarray,
            windows: list[tuple[float, float]]) -> dict[str, np.ndarray]:
    """Per disturbance event k: peak deviation from the twin (rad) and recovery time (s)."""
    from biped_env import metrics

    cols: dict[str, np.ndarray] = {"n_events": np.full(len(idx), len(windows))}
    if not windows:
        return cols
    deviation = out.error[:, twins] - out.error[:, idx]  # θ_disturbed − θ_undisturbed, rad
    result = metrics.pulse_metrics(out.time, deviation, windows, RECOVERY_BAND)  # (K, J)
    for k in range(len(windows)):
        cols[f"event{k + 1}_peak_error"] = result["peak_error"][k]
        cols[f"event{k + 1}_recovery_time"] = result["recovery_time"][k]
    cols["event_peak_error_max"] = result["peak_error"].max(axis=0)
    cols["event_recovery_time_max"] = result["recovery_time"].max(axis=0)  # NaN: one never recovered
    return cols


def record_batch(specs: Sequence[Job]) -> list[dict[str, Any]]:
    """One record per job of ``specs`` (jobs of one :func:`~biped_env.experiments.jobs.model_key`)
    run in one vector env with their twins. If the batch raises, it is cut in halves and each half
    retried (recursively), so that only the failing jobs become error records: one failing job
    among N costs about 2·log2(N) smaller batches, not N single runs."""
    specs = list(specs)
    if len({model_key(spec) for spec in specs}) != 1:
        raise ValueError("record_batch: the jobs differ in kind, model or non-numeric parameters")
    start, cpu_start = time.perf_counter(), time.process_time()
    rows = _bisected(specs)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    for row in rows:
        row.setdefault("batch_size", len(specs))
        row.setdefault("batch_wall_s", wall)
        row.setdefault("batch_cpu_s", cpu)
        row.setdefault("wall_s", wall / len(specs))
    return rows


def _bisected(specs: list[Job]) -> list[dict[str, Any]]:
    """:func:`_record_batch` of ``specs``; if it raises, of each half in turn, down to single jobs
    (a single job that raises is an error record)."""
    try:
        return _record_batch(specs)
    except Exception:  # noqa: BLE001 — a failing job becomes a record, not a failed sweep
        if len(specs) == 1:
            return error_records(specs, traceback.format_exc(limit=4), reason="exception")
        half = len(specs) // 2
        return _bisected(specs[:half]) + _bisected(specs[half:])


def error_records(specs: Sequence[Job], error: str, reason: str = "exception") -> list[dict[str, Any]]:
    """The records of jobs that produced no result (``status = "error"``, the message in ``error``,
    every metric column they asked for NaN)."""
    rows = []
    for spec in specs:
        row = base_record(spec)
        row.update(status="error", reason=reason, error=error)
        row.update(dict.fromkeys(metric_columns(spec), np.nan))
        rows.append(row)
    return rows


TRACKING_COLUMNS = ("ate", "rmse", *(f"ate_axis{k + 1}" for k in range(5)), "max_error_after_t0",
                    "settling_time_2pct", "final_error")
EFFORT_COLUMNS = ("rms_torque", "peak_torque", "integral_torque_sq", "saturation_time")
FOOT_COLUMNS = ("foot_tipping_time", "foot_slipping_time")
DISTURBANCE_COLUMNS = ("disturbance_induced_error", "ate_undisturbed", "ate_after_t0")


def metric_columns(spec: Job, foot: bool = False) -> list[str]:
    """The metric columns of ``spec``'s record, in order (``foot``: the env models the stance
    foot). A run without a result (diverged, error) has each of them NaN, so a table of runs
    that all diverged still has its metric columns. A walking job's: its own
    (:func:`biped_env.experiments.walking.walk_metric_columns`)."""
    from biped_env.experiments.walking import is_walk, walk_metric_columns

    if is_walk(spec.scenario):
        return walk_metric_columns(spec)
    columns: list[str] = []
    if "tracking" in spec.metrics:
        columns += TRACKING_COLUMNS
    if "effort" in spec.metrics:
        columns += EFFORT_COLUMNS + (FOOT_COLUMNS if foot else ())
    if "disturbance" in spec.metrics:
        columns += DISTURBANCE_COLUMNS
    if "pulses" in spec.metrics:
        n_events = len(spec.scenario.disturbance_windows())
        columns.append("n_events")
        if n_events:
            for k in range(n_events):
                columns += [f"event{k + 1}_peak_error", f"event{k + 1}_recovery_time"]
            columns += ["event_peak_error_max", "event_recovery_time_max"]
    return columns


def _record_batch(specs: list[Job]) -> list[dict[str, Any]]:
    from biped_env.experiments.walk_records import record_walk_batch
    from biped_env.experiments.walking import is_walk

    if is_walk(specs[0].scenario):  # the walking world's records (biped_env.experiments.walking)
        return record_walk_batch(specs)
    copies, own, twins = _copies(specs)
    model = specs[0].scenario.model_key()
    out = simulate(specs[0].kind, [dict(p) for p, _, _ in copies], model,
                   [scenario.make_disturbance(seed) for _, scenario, seed in copies],
                   [seed for _, _, seed in copies])
    rows = []
    for spec, i, twin in zip(specs, own, twins, strict=True):
        row = base_record(spec)
        row["batch_episodes"] = len(copies)
        status, reason = out.status(i)
        t_end = float((out.ended[i] + 1) * out.dt) if status == "unstable" else spec.scenario.duration
        row.update(status=status, reason=reason, error=None, t_end=t_end)
        if twin is not None:
            row["twin_status"] = out.status(twin)[0]
        row.update(dict.fromkeys(metric_columns(spec, foot=out.tipping_steps is not None), np.nan))
        rows.append(row)
    # Metrics: each group computed over every job that asks for it at once (arrays over jobs);
    # a diverged run (or twin) has none: its data after the divergence is the autoreset's.
    ran = [n for n, i in enumerate(own) if out.ended[i] < 0]
    paired = [n for n in ran if twins[n] is not None and out.ended[twins[n]] < 0]
    groups = [("tracking", ran, None), ("effort", ran, None), ("disturbance", paired, None)]
    windows: dict[tuple, list[int]] = {}
    for n in paired:
        if "pulses" in specs[n].metrics:
            windows.setdefault(tuple(specs[n].scenario.disturbance_windows()), []).append(n)
    groups += [("pulses", members, list(w)) for w, members in windows.items()]
    for group, members, events in groups:
        members = [n for n in members if group in specs[n].metrics]
        if not members:
            continue
        idx = np.array([own[n] for n in members])
        if group == "tracking":
            cols = _tracking(out, idx)
        elif group == "effort":
            cols = _effort(out, idx)
        else:
            tw = np.array([twins[n] for n in members])
            cols = _disturbance(out, idx, tw) if group == "disturbance" else _pulses(out, idx, tw, events)
        for column, values in cols.items():
            for n, value in zip(members, np.asarray(values).tolist(), strict=True):
                rows[n][column] = value
    return rows
