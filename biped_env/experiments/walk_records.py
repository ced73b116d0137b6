"""The walking world's simulation and records (the module doc of
:mod:`biped_env.experiments.walking` defines the scenarios and every record column)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from biped_env.experiments.walking import (
    DEVIATION_PHASES,
    DEVIATION_STEPS,
    RECOVERY_BAND,
    SETTLED_FROM,
    SETTLED_MIN,
    STALL_GAP,
    WalkScenario,
    split_kind,
    walk_metric_columns,
)

__all__ = ["WalkTrajectories", "classify_outcome", "record_walk_batch", "simulate_walk", "step_deviation"]


# ---------------------------------------------------------------------------------------- the loop
@dataclasses.dataclass
class WalkTrajectories:
    """What :func:`simulate_walk` measured, one entry per copy (arrays (N, ...)).

    Attributes:
      dt: control period, s. command: the gait's speed, m/s. mass, gravity: the simulated robot's.
      t_end: (N,) s, when the copy ended (fell) or the duration. fell: (N,) bool. reasons: per copy.
      touchdowns: per copy, the touchdown times (s); lengths, periods: per copy, the completed
        steps' length (m) and duration (s).
      distance: (N,) the hip's displacement, m. work: (N,) ∫Σ|τ·q̇| dt, J.
      error_sum: (N,) Σ over control steps of mean |θ̄ − θ| (rad); steps_run: (N,) control steps.
      torque_sq: (N,) Σ over steps and joints of τ², N²·m²; peak: (N,) N·m; clipped: (N,) steps.
      slips: per copy, each stance foot's horizontal travel over its stance, m.
      samples: (N, K, J, 5) true θ of step k at phase DEVIATION_PHASES[j] (NaN: not reached), or None.
    """

    dt: float
    command: float
    mass: float
    gravity: float
    t_end: np.ndarray
    fell: np.ndarray
    reasons: list
    touchdowns: list
    lengths: list
    periods: list
    distance: np.ndarray
    work: np.ndarray
    error_sum: np.ndarray
    steps_run: np.ndarray
    torque_sq: np.ndarray
    peak: np.ndarray
    clipped: np.ndarray
    slips: list
    samples: np.ndarray | None


# Per process: nominal envs the controllers of a mismatched plant are built from (by model kwargs).
_NOMINAL: dict[Any, Any] = {}


def _nominal_env(scenario: WalkScenario):
    key = scenario.model_key()
    if key not in _NOMINAL:
        from biped_env.walking.vector import Biped5WalkVectorEnv

        if len(_NOMINAL) > 16:
            _NOMINAL.clear()
        _NOMINAL[key] = Biped5WalkVectorEnv(1, disturbance=None, **scenario.env_kwargs(nominal=True))
    return _NOMINAL[key]


def make_controller(kind: str, env: Any, params: dict[str, Any]):
    """Controller ``kind`` (a registry kind or "fp+<kind>") built from ``env`` with ``params``."""
    from controllers import WRAPPERS, controller_class

    layered, inner_kind = split_kind(kind)
    inner = controller_class(inner_kind).from_env(env, **params)
    return WRAPPERS["fp"].from_env(env, inner=inner) if layered else inner


def simulate_walk(kind: str, params: Sequence[dict[str, Any]], scenario: WalkScenario,
                  disturbances: Sequence[Any], seeds: Sequence[int], phase_aligned: bool = True
                  ) -> WalkTrajectories:
    """Run N copies of ``scenario``'s model with controller ``kind`` for ``scenario.duration``.

    ``params``: per-copy controller parameters (numeric ones become (N,) arrays of one batched
    controller); ``disturbances``: per-copy Disturbance objects (or None); ``seeds``: per-copy
    reset seeds; ``phase_aligned``: sample θ at the phases of :data:`DEVIATION_PHASES` in each step.
    """
    from biped_env import metrics
    from biped_env.experiments.jobs import Job, stacked_params

    n = len(params)
    if not (len(disturbances) == len(seeds) == n) or n == 0:
        raise ValueError("simulate_walk: params, disturbances and seeds need one entry per copy")
    specs = [Job(kind, tuple(sorted(p.items())), scenario) for p in params]
    envs = scenario.make_vec_env(n, list(disturbances))
    try:
        sim = envs.sim
        plant_env = envs if scenario.plant_mass_scale == 1.0 else _nominal_env(scenario)
        ctrl = make_controller(kind, plant_env, stacked_params(specs))
        n_steps = int(round(scenario.duration / envs.dt))
        dt = float(envs.dt)
        obs, _ = envs.reset(seed=[int(s) for s in seeds])
        ctrl.reset()
        start_x = float(sim.start_qpos[0])
        alive = np.ones(n, dtype=bool)
        t_end = np.full(n, float(n_steps) * dt)
        work, error_sum = np.zeros(n), np.zeros(n)
        steps_run = np.zeros(n, dtype=np.int64)
        torque_sq, peak = np.zeros(n), np.zeros(n)
        clipped = np.zeros(n, dtype=np.int64)
        touchdowns: list[list[float]] = [[] for _ in range(n)]
        lengths: list[list[float]] = [[] for _ in range(n)]
        periods: list[list[float]] = [[] for _ in range(n)]
        slips: list[list[float]] = [[] for _ in range(n)]
        stance0 = sim.stance
        stance_x = np.array([sim.foot_positions(i)[stance0[i], 0] for i in range(n)])
        phases = np.asarray(DEVIATION_PHASES)
        samples = None
        if phase_aligned:
            k_max = int(math.ceil(scenario.duration / 0.1)) + 2
            samples = np.full((n, k_max, len(phases), 5), np.nan)
            # the true θ: the encoders' when the sensors are ideal, else the core's noise-free θ
            true_theta = (lambda: sim.true_theta) if scenario.noise else (lambda: obs["theta"])
            prev_theta, prev_s = true_theta(), sim.phase
            prev_k = sim.step_count
        for _ in range(n_steps):
            action = ctrl(obs)
            obs, _, terminated, _, info = envs.step(action)
            ran = alive.copy()  # the copies this step advanced (an ended one is held)
            tau = sim.joint_torque
            td = obs["theta_dot"]
            power = metrics.joint_power(tau, td)  # (N,) W: Σ|τ·q̇|
            work[ran] += power[ran] * dt
            sq = np.square(tau).sum(axis=-1)
            torque_sq[ran] += sq[ran]
            np.maximum(peak, np.where(ran, np.abs(tau).max(axis=-1), 0.0), out=peak)
            clipped[ran] += sim.clipped[ran]
            err = np.abs(obs["theta_ref"] - obs["theta"]).mean(axis=-1)
            error_sum[ran] += err[ran]
            steps_run[ran] += 1
            landed = np.flatnonzero(sim.touchdown & ran)
            if landed.size:
                length, period, stance = sim.step_length, sim.step_duration, sim.stance
                for i in landed.tolist():
                    touchdowns[i].append(sim.time_of(i))
                    lengths[i].append(float(length[i]))
                    periods[i].append(float(period[i]))
                    feet = sim.foot_positions(i)
                    old = 1 - int(stance[i])  # the foot that was in stance until now
                    slips[i].append(float(feet[old, 0] - stance_x[i]))
                    stance_x[i] = feet[int(stance[i]), 0]
            if phase_aligned:
                theta, s_now, k_now = true_theta(), sim.phase, sim.step_count
                same = ran & (k_now == prev_k)
                cross = same[:, None] & (prev_s[:, None] < phases) & (phases <= s_now[:, None])  # (N, J)
                if cross.any():
                    rows, cols = np.nonzero(cross)
                    w = (phases[cols] - prev_s[rows]) / (s_now[rows] - prev_s[rows])
                    value = prev_theta[rows] + w[:, None] * (theta[rows] - prev_theta[rows])
                    steps = k_now[rows]
                    keep = steps < samples.shape[1]
                    samples[rows[keep], steps[keep], cols[keep]] = value[keep]
                prev_theta, prev_s, prev_k = theta, s_now, k_now
            ended = ran & np.asarray(terminated, dtype=bool)
            if ended.any():
                for i in np.flatnonzero(ended).tolist():
                    t_end[i] = sim.time_of(i)
                alive &= ~ended
                if not alive.any():
                    break
        for i in np.flatnonzero(alive).tolist():
            t_end[i] = sim.time_of(i)  # the clock at the end (as the walking benchmark's elapsed time)
        distance = np.array([float(sim.sync(i).qpos[0]) - start_x for i in range(n)])
        stance = sim.stance
        for i in range(n):  # the stance foot at the end: its travel since its touchdown
            slips[i].append(float(sim.foot_positions(i)[stance[i], 0] - stance_x[i]))
        plant = envs.plant
        return WalkTrajectories(
            dt=dt, command=float(sim.target_speed), mass=float(plant.params.total_mass),
            gravity=float(plant.gravity), t_end=t_end, fell=~alive, reasons=list(sim.reasons),
            touchdowns=touchdowns, lengths=lengths, periods=periods, distance=distance, work=work,
            error_sum=error_sum, steps_run=steps_run, torque_sq=torque_sq, peak=peak, clipped=clipped,
            slips=slips, samples=samples)
    finally:
        envs.close()


# ---------------------------------------------------------------------------------------- records
def classify_outcome(touchdowns: Sequence[float], t_end: float, fell: bool,
                     gap: float = STALL_GAP) -> tuple[str, float, float]:
    """(outcome, when, longest gap): "fell" (at ``t_end``), "stalled" (no fall, but an interval ≥
    ``gap`` s without a touchdown: from the start, between touchdowns or from the last to the end;
    when = its start) or "walked" (when = NaN). The walking benchmark's ``classify``."""
    times = np.array([0.0, *touchdowns, float(t_end)])
    gaps = np.diff(times)
    k = int(np.argmax(gaps))
    longest = float(gaps[k])
    if fell:
        return "fell", float(t_end), longest
    if longest >= gap:
        return "stalled", float(times[k]), longest
    return "walked", math.nan, longest


def _stats(values: list[float]) -> tuple[float, float]:
    settled = values[SETTLED_FROM:] if len(values) > SETTLED_MIN else values
    if not settled:
        return math.nan, math.nan
    arr = np.asarray(settled)
    return float(arr.mean()), float(arr.std())


def _gait(out: WalkTrajectories, i: int) -> dict[str, float]:
    from biped_env import metrics

    outcome, when, longest = classify_outcome(out.touchdowns[i], out.t_end[i], bool(out.fell[i]))
    elapsed = float(out.t_end[i])
    speed = float(out.distance[i]) / elapsed if elapsed > 0 else math.nan
    length_mean, length_std = _stats(out.lengths[i])
    period_mean, period_std = _stats(out.periods[i])
    cot = metrics.cost_of_transport(float(out.work[i]), out.mass, out.gravity, float(out.distance[i]))
    steps = int(out.steps_run[i])
    return {"outcome": outcome, "steps": len(out.touchdowns[i]), "mean_speed": speed,
            "speed_error": speed - out.command, "step_length_mean": length_mean,
            "step_length_std": length_std, "step_period_mean": period_mean, "step_period_std": period_std,
            "cost_of_transport": math.nan if cot is None else cot,
            "constraint_ate": float(out.error_sum[i]) / steps if steps else math.nan,
            "outcome_time": when, "longest_gap": longest}


def _effort(out: WalkTrajectories, i: int) -> dict[str, float]:
    steps = int(out.steps_run[i])
    slips = np.abs(np.asarray(out.slips[i]))
    return {"rms_torque": math.sqrt(float(out.torque_sq[i]) / (4 * steps)) if steps else math.nan,
            "peak_torque": float(out.peak[i]), "integral_torque_sq": float(out.torque_sq[i]) * out.dt,
            "saturation_time": float(out.clipped[i]) * out.dt,
            "foot_slip": float(slips.sum()), "foot_slip_max": float(slips.max()) if slips.size else math.nan}


def step_deviation(samples: np.ndarray, twin: np.ndarray) -> np.ndarray:
    """(K,) the phase-aligned deviation of each step: mean over phases and axes of |θ − θ_twin|
    (rad), NaN for a step that either run did not reach through at least half of its phases."""
    diff = np.abs(samples - twin)  # (K, J, 5)
    present = np.isfinite(diff).all(axis=-1)  # (K, J)
    enough = present.sum(axis=-1) >= (samples.shape[1] + 1) // 2
    total = np.where(present[..., None], diff, 0.0).reshape(len(diff), -1).sum(axis=-1)
    count = 5 * present.sum(axis=-1)
    return np.where(enough, total / np.maximum(count, 1), np.nan)


def _deviation(out: WalkTrajectories, i: int, twin: int, start: int) -> dict[str, float]:
    import warnings

    dev = step_deviation(out.samples[i], out.samples[twin])[start:]
    cols: dict[str, float] = {f"deviation_step{k + 1}": (float(dev[k]) if k < len(dev) else math.nan)
                              for k in range(DEVIATION_STEPS)}
    valid = np.flatnonzero(np.isfinite(dev))
    if valid.size == 0:
        cols.update(deviation_peak=math.nan, deviation_mean=math.nan, recovery_steps=math.nan, common_steps=0)
        return cols
    last = int(valid[-1])
    seen = dev[: last + 1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        cols["deviation_peak"] = float(np.nanmax(seen))
        cols["deviation_mean"] = float(np.nanmean(seen))
    above = np.flatnonzero(~(seen < RECOVERY_BAND))  # NaN steps count as not recovered
    if above.size == 0:
        cols["recovery_steps"] = 0.0
    elif above[-1] == last:
        cols["recovery_steps"] = math.nan  # still off the twin at the last common step
    else:
        cols["recovery_steps"] = float(above[-1] + 1)
    cols["common_steps"] = float(valid.size)
    return cols


def record_walk_batch(specs: Sequence[Any]) -> list[dict[str, Any]]:
    """One record per walking job of ``specs`` (one model key), run in one vector env with their
    undisturbed twins (shared by the jobs that have the same twin); the metric columns of
    :func:`walk_metric_columns`."""
    from biped_env.experiments.record_base import base_record
    from biped_env.experiments.record_base import copies as _copies

    copies, own, twins = _copies(specs)
    model = specs[0].scenario.model_key()
    out = simulate_walk(specs[0].kind, [dict(p) for p, _, _ in copies], model,
                        [scenario.make_disturbance(seed) for _, scenario, seed in copies],
                        [seed for _, _, seed in copies],
                        phase_aligned=any(t is not None for t in twins))
    rows = []
    for spec, i, twin in zip(specs, own, twins, strict=True):
        row = base_record(spec)
        row["batch_episodes"] = len(copies)
        gait = _gait(out, i)
        row.update(status=gait["outcome"], reason=out.reasons[i], error=None, t_end=float(out.t_end[i]))
        if twin is not None:
            row["twin_status"] = _gait(out, twin)["outcome"]
        row.update(dict.fromkeys(walk_metric_columns(spec), np.nan))
        if "tracking" in spec.metrics:
            row.update({k: v for k, v in gait.items() if k != "outcome"})
        if "effort" in spec.metrics:
            row.update(_effort(out, i))
        if "disturbance" in spec.metrics:
            row.update(_deviation(out, i, twin, spec.scenario.disturbance_step))
        rows.append(row)
    return rows
