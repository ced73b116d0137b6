"""Tracking metrics of the paper's experiment (section 5), batch-friendly.

Conventions: ``error`` is the tracking error e = θ̄ − θ (rad) with **time on axis 0 and the five
axes last**: shape (T, 5) for one run or (T, N, 5) for N runs; ``time`` is (T,) in s. The
samples are those of the episode, t = 0 (the reset, where e = the whole step), Δt, …, 2.0 s.

* ATE (the paper's "average tracking error", footnote 1; docs/model.md): the project's one ATE,
  ATE = (1 / (5·T)) Σ_{t=1..T} Σ_i |θ̄_i(t) − θ_i(t)|, the mean over the episode's T control steps
  of (1/5)·Σ|e| from ``info["tracking_error"]`` after each step, rad. The reset's sample (t = 0,
  where e is the whole step) is not a control step and is not counted; :func:`ate` takes the
  steps' errors, and :func:`summarize` (which gets the whole series) drops the t = 0 sample.
* per-axis ATE: the same mean over the control steps only, rad, shape (..., 5).
* RMSE: sqrt of the mean over time (and axes) of e², rad.
* max error after t0: max over t > t0 (and over the axes) of |e|, rad (paper: t0 = 0.54 s).
* settling time: the time after which |e_i| stays within ``band`` × |step_i| (a fraction of the
  step size on that axis, e.g. 0.02 = 2 % or 0.0016 = the paper's 0.16 %) up to ``until`` s;
  NaN when the last sample before ``until`` is outside the band.
* control effort: RMS and peak of the joint torques (N·m) and ∫Σ τ² dt (N²·m²·s).

Metrics that isolate disturbance rejection (ATE alone mostly measures the step transient and a
steady offset, not the response to the disturbance):

* disturbance-induced error: the mean over time and axes of |θ_disturbed − θ_undisturbed| (rad),
  two runs of the same controller, seed and settings, with and without the disturbance. It is
  exactly 0 without a disturbance.
* ATE after t0: the ATE over the samples t ≥ t0 (rad), e.g. after the step's transient.
* per pulse: for each disturbance window [start, end) the peak |e| (rad) from its start to the
  next window's start (or the end of the run), and the recovery time: from the window's start
  until |e| is back inside ``band`` (rad) for good, within that span (NaN if it is not).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "ATE_DEFINITION",
    "ate",
    "ate_per_axis",
    "rmse",
    "rmse_per_axis",
    "max_error_after",
    "settling_time",
    "control_effort",
    "summarize",
    "disturbance_induced_error",
    "ate_after",
    "pulse_metrics",
    "pulse_windows",
    "PAPER_BAND",
    "STANDARD_BAND",
    "joint_power",
    "cost_of_transport",
]

# The one ATE's definition, as results files and reports state it (:func:`ate`).
ATE_DEFINITION = ("ATE = mean over the episode's control steps (t = dt, 2 dt, ..., the end; not the "
                  "reset's t = 0) and over the 5 axes of |theta_ref_i - theta_i|, rad "
                  "(biped_env.metrics.ate)")

# The paper's settling band (section 5.2): within 0.16 % of the desired value.
PAPER_BAND = 0.0016
# The usual control-engineering band: 2 % of the step.
STANDARD_BAND = 0.02


def _error(error: Any) -> np.ndarray:
    e = np.asarray(error, dtype=np.float64)
    if e.ndim < 2:
        raise ValueError(f"error must have shape (T, ..., n_axes), got {e.shape}")
    if e.shape[0] == 0:
        raise ValueError("error must hold at least one time sample")
    return e


def _time(time: Any, e: np.ndarray) -> np.ndarray:
    t = np.asarray(time, dtype=np.float64)
    if t.shape != (e.shape[0],):
        raise ValueError(f"time must have shape ({e.shape[0]},) to match error, got {t.shape}")
    return t


def ate_per_axis(error: Any) -> np.ndarray:
    """Mean over the samples given (the control steps) of |e_i| (rad), shape (..., n_axes)."""
    return np.abs(_error(error)).mean(axis=0)


def ate(error: Any) -> float | np.ndarray:
    """ATE = mean over the control steps and the axes of |θ̄ − θ| (rad); ``error`` is
    ``info["tracking_error"]`` after each step, (T, 5) or (T, N, 5); a float for one run, (N,)
    for N."""
    value = ate_per_axis(error).mean(axis=-1)
    return float(value) if np.ndim(value) == 0 else value


def rmse_per_axis(error: Any) -> np.ndarray:
    """sqrt(mean over time of e_i²) (rad), shape (..., n_axes)."""
    return np.sqrt(np.square(_error(error)).mean(axis=0))


def rmse(error: Any) -> float | np.ndarray:
    """sqrt(mean over time and axes of e²) (rad)."""
    value = np.sqrt(np.square(_error(error)).mean(axis=(0, -1)))
    return float(value) if np.ndim(value) == 0 else value


def max_error_after(time: Any, error: Any, t0: float = 0.54, per_axis: bool = False):
    """max |e| over t > t0 (rad): over the axes too (default) or per axis (``per_axis``)."""
    e = _error(error)
    t = _time(time, e)
    late = np.abs(e[t > t0])
    if late.shape[0] == 0:
        raise ValueError(f"no samples after t0 = {t0} s (last sample at {t[-1]} s)")
    value = late.max(axis=0)
    if not per_axis:
        value = value.max(axis=-1)
    return float(value) if np.ndim(value) == 0 else value


def settling_time(time: Any, error: Any, step: Any, band: float = STANDARD_BAND,
                  until: float | None = None) -> np.ndarray:
    """Per-axis settling time (s) into ``band``·|step| (rad), up to ``until`` s (None = the end).

    ``step`` is the reference step per axis (rad), shape (n_axes,). Returns shape (..., n_axes);
    NaN where the error is outside the band at the last sample considered, ``time[0]`` where it
    never leaves the band.
    """
    e = _error(error)
    t = _time(time, e)
    if not (isinstance(band, (int, float)) and math.isfinite(band) and band > 0):
        raise ValueError(f"band must be a positive fraction of the step, got {band!r}")
    if until is not None:
        keep = t <= until
        e, t = e[keep], t[keep]
        if t.size == 0:
            raise ValueError(f"no samples up to until = {until} s")
    tol = band * np.abs(np.asarray(step, dtype=np.float64))
    outside = np.abs(e) > tol  # (T, ..., n)
    n_t = t.size
    # index of the last sample outside the band (−1 when none)
    last_out = n_t - 1 - np.argmax(outside[::-1], axis=0)
    last_out = np.where(outside.any(axis=0), last_out, -1)
    settled = last_out < n_t - 1
    first_in = np.clip(last_out + 1, 0, n_t - 1)
    return np.where(settled, t[first_in], np.nan)


def control_effort(time: Any, torque: Any) -> dict[str, Any]:
    """RMS and peak joint torque (N·m, overall and per joint) and ∫Σ τ² dt (N²·m²·s).

    ``torque`` has shape (T, ..., n_joints), sampled at ``time`` (T,) (uniform steps).
    """
    tau = np.asarray(torque, dtype=np.float64)
    t = np.asarray(time, dtype=np.float64)
    if tau.ndim < 2 or t.shape != (tau.shape[0],):
        raise ValueError(f"torque must be (T, ..., n_joints) with T = len(time), got {tau.shape}, {t.shape}")
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    sq = np.square(tau)
    return {
        "rms_torque": np.sqrt(sq.mean(axis=(0, -1))).tolist(),
        "rms_torque_per_joint": np.sqrt(sq.mean(axis=0)).tolist(),
        "peak_torque": np.abs(tau).max(axis=(0, -1)).tolist(),
        "peak_torque_per_joint": np.abs(tau).max(axis=0).tolist(),
        "integral_torque_sq": (sq.sum(axis=(0, -1)) * dt).tolist(),
    }


def _nan_to_none(value: Any) -> Any:
    array = np.asarray(value, dtype=np.float64)
    out = np.where(np.isfinite(array), array, np.nan).tolist()
    if isinstance(out, float):
        return None if math.isnan(out) else out
    return [None if isinstance(x, float) and math.isnan(x) else x for x in out]


def summarize(time: Any, error: Any, step: Any, torque: Any | None = None,
              t0: float = 0.54, settle_until: float = 0.5) -> dict[str, Any]:
    """All the metrics of one run as a JSON-ready dict (rad, s, N·m); ``time`` (T + 1,) and
    ``error`` (T + 1, n_axes): the reset's sample at t = 0, then one per control step.

    Settling times are given in two bands (2 % and the paper's 0.16 % of the step), over the whole
    run and up to ``settle_until`` s (the end of the first disturbance-free window: the paper's
    pulses return every 0.5 s). NaN (never settled) is written as None.
    """
    e = _error(error)
    t = _time(time, e)
    steps = e[1:]  # the control steps: the ATE leaves out the reset's sample at t = 0
    out: dict[str, Any] = {
        "ate": ate(steps),
        "ate_per_axis": ate_per_axis(steps).tolist(),
        "rmse": rmse(e),
        "rmse_per_axis": rmse_per_axis(e).tolist(),
        # None when the run ends before t0
        "max_error_after_t0": max_error_after(t, e, t0) if t[-1] > t0 else None,
        "max_error_after_t0_per_axis": (max_error_after(t, e, t0, per_axis=True).tolist()
                                        if t[-1] > t0 else None),
        "t0": t0,
        "final_error": e[-1].tolist(),
        "final_error_percent_of_step": (100.0 * np.abs(e[-1]) / np.abs(np.asarray(step))).tolist(),
    }
    for name, band in (("2pct", STANDARD_BAND), ("paper_0p16pct", PAPER_BAND)):
        out[f"settling_time_{name}"] = _nan_to_none(settling_time(t, e, step, band))
        out[f"settling_time_{name}_until_{settle_until:g}s"] = _nan_to_none(
            settling_time(t, e, step, band, until=settle_until))
    if torque is not None:
        out["control_effort"] = control_effort(t[1:] if len(torque) == len(t) - 1 else t, torque)
    return out


def disturbance_induced_error(theta_disturbed: Any, theta_undisturbed: Any) -> float | np.ndarray:
    """Mean over time and axes of |θ_disturbed − θ_undisturbed| (rad); float, or (N,) for runs
    stacked as (T, N, 5). The two arrays must have the same shape: the same controller, seed and
    settings, run with and without the disturbance."""
    a = _error(theta_disturbed)
    b = np.asarray(theta_undisturbed, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"theta_undisturbed must have the shape of theta_disturbed {a.shape}, got {b.shape}")
    return ate(a - b)


def ate_after(time: Any, error: Any, t0: float) -> float | np.ndarray:
    """ATE over the samples t ≥ t0 (rad): mean over those times and the axes of |e|."""
    e = _error(error)
    t = _time(time, e)
    if not (isinstance(t0, (int, float, np.floating)) and math.isfinite(t0)):
        raise ValueError(f"t0 must be a finite time in s, got {t0!r}")
    late = e[t >= t0 - 1e-12]
    if late.shape[0] == 0:
        raise ValueError(f"no samples at or after t0 = {t0} s (last sample at {t[-1]} s)")
    return ate(late)


def pulse_windows(start: float, period: float, duty: float, until: float) -> list[tuple[float, float]]:
    """The on-intervals [start + k·period, start + k·period + duty·period) that begin before
    ``until`` (s): the windows of a :class:`biped_env.world.disturbances.PulseTrain`."""
    for name, value in (("start", start), ("period", period), ("duty", duty), ("until", until)):
        if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value)):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
    if period <= 0 or not 0 < duty <= 1:
        raise ValueError(f"period must be positive and duty in (0, 1], got {period!r}, {duty!r}")
    count = max(0, math.ceil((until - start) / period - 1e-9))
    return [(start + k * period, start + (k + duty) * period) for k in range(count)]


def pulse_metrics(time: Any, error: Any, windows: Any, band: float) -> dict[str, np.ndarray]:
    """Per disturbance window: peak |e| and recovery time into ``band``.

    Args:
      time: (T,) s. error: (T, ..., n_axes) rad, the error to judge: θ̄ − θ, or better the
        disturbance-induced deviation θ_disturbed − θ_undisturbed (then ``band`` is about the
        disturbance alone).
      windows: K pairs (start, end) s, sorted; window k is analysed from its start to the next
        window's start (the last one: to the end of the run).
      band: rad, > 0: |e| ≤ band on every axis counts as recovered.

    Returns a dict of arrays with a leading K axis (then the batch dims of ``error``):
      ``peak_error`` (rad, max over the span and the axes), ``peak_time`` (s),
      ``peak_axis`` (0-based index of the axis), ``recovery_time`` (s from the window's start
      until |e| stays ≤ band to the span's end; 0 if it never leaves the band; NaN if it is
      outside the band at the span's last sample), ``start``, ``end`` (s).
    """
    e = _error(error)
    t = _time(time, e)
    if not (isinstance(band, (int, float, np.floating)) and math.isfinite(band) and band > 0):
        raise ValueError(f"band must be a positive error in rad, got {band!r}")
    w = np.asarray(windows, dtype=np.float64).reshape(-1, 2)
    if w.size and (np.any(w[:, 1] < w[:, 0]) or np.any(np.diff(w[:, 0]) <= 0)):
        raise ValueError(f"windows must be sorted (start, end) pairs with end ≥ start, got {windows!r}")
    batch = e.shape[1:-1]
    out = {key: np.full((len(w), *batch), np.nan) for key in ("peak_error", "peak_time", "recovery_time")}
    out["peak_axis"] = np.zeros((len(w), *batch), dtype=int)
    worst = np.abs(e).max(axis=-1)  # (T, ...)
    axis_of = np.abs(e).argmax(axis=-1)
    for k, (start, _) in enumerate(w):
        stop = w[k + 1, 0] if k + 1 < len(w) else math.inf
        span = (t >= start - 1e-12) & (t < stop - 1e-12)
        if not span.any():
            raise ValueError(f"windows: no samples in window {k} starting at {start} s")
        ts, ws, axs = t[span], worst[span], axis_of[span]
        i_peak = ws.argmax(axis=0)
        out["peak_error"][k] = np.take_along_axis(ws, i_peak[None], axis=0)[0]
        out["peak_time"][k] = ts[i_peak]
        out["peak_axis"][k] = np.take_along_axis(axs, i_peak[None], axis=0)[0]
        outside = ws > band
        n = len(ts)
        last_out = n - 1 - np.argmax(outside[::-1], axis=0)
        recovered = ~outside[-1]
        first_in = np.clip(last_out + 1, 0, n - 1)
        recovery = np.where(outside.any(axis=0), ts[first_in] - start, 0.0)
        out["recovery_time"][k] = np.where(recovered, recovery, np.nan)
    out["start"], out["end"] = w[:, 0].copy(), w[:, 1].copy()
    return out


def joint_power(torque: Any, theta_dot: Any) -> np.ndarray | float:
    """The walking biped's absolute mechanical power of its four motors, Σⱼ |τⱼ·q̇ⱼ| (W), with the
    chain's joint rates q̇ⱼ = θ̇ⱼ₊₁ − θ̇ⱼ (stance knee, stance hip, swing hip, swing knee) from the
    link rates θ̇ (rad/s, (..., 5)) and τ the joint torques (N·m, (..., 4), action order). Shape (...)."""
    td = np.asarray(theta_dot)
    joint_rates = td[..., 1:] - td[..., :-1]
    return np.abs(np.asarray(torque) * joint_rates).sum(axis=-1)


def cost_of_transport(work: float, mass: float, gravity: float, distance: float) -> float | None:
    """CoT = W / (m·g·d), dimensionless: W = ∫ Σⱼ |τⱼ·q̇ⱼ| dt (J, :func:`joint_power` over the run),
    m the robot's mass (kg), g (m/s²), d the hip's displacement (m); None when d ≤ 0 (no progress)."""
    return work / (mass * gravity * distance) if distance > 0 else None
