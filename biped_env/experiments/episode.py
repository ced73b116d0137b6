"""Run copies that share a model in one vector env with one batched controller.

:func:`simulate` is the one loop: N copies of one model (a :class:`Scenario`'s
:meth:`~Scenario.model_key`), each with its own disturbance, seed and numeric controller gains,
stepped together for the scenario's duration. :func:`run_batch` turns its output into the
result dicts of the paper run; :mod:`biped_env.experiments.records` into table rows.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from biped_env.experiments.jobs import Job, batch_key, stacked_params
from biped_env.experiments.scenario import Scenario

__all__ = ["Trajectories", "simulate", "run_batch", "run_episode", "T0_LATE", "LATE_FRACTION"]

# s: the paper's "after 0.54 s" (section 5.2), the start of the late-error window.
T0_LATE = 0.54
# The runs whose torque hits the motor limit in the last quarter of the episode are limit cycles.
LATE_FRACTION = 0.25


@dataclasses.dataclass
class Trajectories:
    """What :func:`simulate` measured, copies on axis 1 (time first, axes last).

    Attributes:
      time: (T+1,) s, t = 0 (the reset) … duration.
      error: (T+1, N, 5) tracking error θ̄ − θ, rad.
      theta_ref: (T+1, N, 5) rad, or None when not kept.
      torque: (T, N, 5) joint torques applied, N·m.
      step_target: (N, 5) the reference at t = 0, rad.
      clipped_steps: (N,) control steps whose command hit the torque limit.
      ended: (N,) the step at which a copy terminated, −1 if it did not.
      reasons: the env's termination reason per copy (None if it ran to the end).
      saturated_late: (N,) the torque limit was hit in the last quarter of the run.
      dt: s, the control period.
      tipping_steps, slipping_steps: (N,) control steps during which a real stance foot (the
        env's ``foot``, :mod:`biped_env.model.foot`) would tip or slip; None when the env reports no foot.
    """

    time: np.ndarray
    error: np.ndarray
    theta_ref: np.ndarray | None
    torque: np.ndarray
    step_target: np.ndarray
    clipped_steps: np.ndarray
    ended: np.ndarray
    reasons: list[str | None]
    saturated_late: np.ndarray
    dt: float
    tipping_steps: np.ndarray | None = None
    slipping_steps: np.ndarray | None = None

    def status(self, i: int) -> tuple[str, str | None]:
        """("stable" | "unstable" | "limit_cycle", reason) of copy i."""
        if self.ended[i] >= 0:
            return "unstable", self.reasons[i]
        if self.saturated_late[i]:
            return "limit_cycle", "torque limit hit in the last quarter of the run"
        return "stable", None


def simulate(kind: str, params: Sequence[Mapping[str, Any]], scenario: Scenario,
             disturbances: Sequence[Any], seeds: Sequence[int], keep_reference: bool = False
             ) -> Trajectories:
    """Run N copies of ``scenario``'s model with controller ``kind`` for ``scenario.duration``.

    Args:
      params: per-copy controller parameters (same names; numeric ones may differ per copy and
        become (N,) arrays of one batched controller, the others must be equal).
      disturbances: per-copy Disturbance objects (or None), each used by one copy only.
      seeds: per-copy reset seeds.
      keep_reference: keep θ̄(t) (memory: (T+1)·N·5 floats).
    """
    from controllers import controller_class

    n = len(params)
    if not (len(disturbances) == len(seeds) == n) or n == 0:
        raise ValueError("simulate: params, disturbances and seeds need one entry per copy")
    specs = [Job(kind, tuple(sorted(p.items())), scenario) for p in params]
    # the info keys read below; a copy that ends is held (no physics spent on what follows)
    envs = scenario.make_vec_env(n, list(disturbances), info_level="metrics", autoreset_mode="Disabled",
                                 hold_ended=True)
    try:
        # The controller knows the nominal robot only (differs from the env when plant_mass_scale != 1).
        plant = envs.plant if scenario.plant_mass_scale == 1.0 else scenario.nominal_plant()
        ctrl = controller_class(kind).from_env(plant, **stacked_params(specs))
        n_steps = int(round(scenario.duration / envs.dt))
        obs, info = envs.reset(seed=[int(s) for s in seeds])
        ctrl.reset()
        step_target = np.array(obs["theta_ref"], dtype=np.float64)  # (N, 5)
        errors = np.empty((n_steps + 1, n, 5))
        refs = np.empty((n_steps + 1, n, 5)) if keep_reference else None
        torques = np.empty((n_steps, n, 5))
        errors[0] = info["tracking_error"]
        if refs is not None:
            refs[0] = obs["theta_ref"]
        ended = np.full(n, -1)
        reasons: list[str | None] = [None] * n
        saturated_late = np.zeros(n, dtype=bool)
        clipped = np.zeros(n, dtype=np.int64)
        tipping = np.zeros(n, dtype=np.int64)
        slipping = np.zeros(n, dtype=np.int64)
        foot = envs.sim.config.foot is not None
        late_start = int(n_steps * (1.0 - LATE_FRACTION))
        for k in range(n_steps):
            obs, _, terminated, _, info = envs.step(ctrl(obs))
            errors[k + 1] = info["tracking_error"]
            if refs is not None:
                refs[k + 1] = obs["theta_ref"]
            torques[k] = info["joint_torque"]
            running = ended < 0
            clipped += info["action_clipped"] & running
            if foot:
                tipping += info["foot_tipping"] & running
                slipping += info["foot_slipping"] & running
            if k >= late_start:
                saturated_late |= info["action_clipped"] & running
            if terminated.any():
                for i in np.flatnonzero(terminated & running):
                    ended[i], reasons[i] = k, envs.sim.reasons[i]
                if (ended >= 0).all():
                    break
        dt = envs.dt
    finally:
        envs.close()
    return Trajectories(np.arange(n_steps + 1) * dt, errors, refs, torques, step_target, clipped,
                        ended, reasons, saturated_late, dt, tipping if foot else None,
                        slipping if foot else None)


def run_batch(specs: Sequence[Job]) -> list[dict[str, Any]]:
    """Run jobs of one :func:`batch_key` together in a batched vector env with one batched
    controller (its numeric parameters, e.g. K_in, are (N,) arrays). Results equal those of one
    env per job to rounding (tests/test_paper.py checks it).

    Returns one result dict per job: label, kind, params, scenario, seed, status ("stable",
    "unstable" = the env terminated, "limit_cycle" = the torque limit was hit in the last quarter),
    reason, t_end (s) and, unless unstable, every metric of :func:`biped_env.metrics.summarize`
    (and with ``record``, the trajectories).
    """
    from biped_env import metrics

    specs = list(specs)
    if len({batch_key(spec) for spec in specs}) != 1:
        raise ValueError("run_batch: the jobs differ in kind, scenario, recording or non-numeric params")
    scenario = specs[0].scenario
    out = simulate(specs[0].kind, [dict(spec.params) for spec in specs], scenario,
                   [scenario.make_disturbance(spec.seed) for spec in specs], [spec.seed for spec in specs],
                   keep_reference=specs[0].record)
    results = []
    for i, spec in enumerate(specs):
        status, reason = out.status(i)
        result: dict[str, Any] = {
            "label": spec.label, "kind": spec.kind, "params": dict(spec.params),
            "scenario": dataclasses.asdict(spec.scenario), "seed": spec.seed,
            "status": status, "reason": reason,
            "t_end": (out.ended[i] + 1) * out.dt if status == "unstable" else scenario.duration,
        }
        if out.tipping_steps is not None:  # the stance foot a pin stands in for (s)
            result["foot_tipping_time"] = float(out.tipping_steps[i] * out.dt)
            result["foot_slipping_time"] = float(out.slipping_steps[i] * out.dt)
        if status == "unstable":
            result["ate"] = None
        else:
            result.update(metrics.summarize(out.time, out.error[:, i], out.step_target[i], out.torque[:, i],
                                            t0=T0_LATE))
            if spec.record:
                ref = out.theta_ref[:, i]
                result["trajectory"] = {
                    "time": out.time, "error": out.error[:, i], "theta_ref": ref,
                    "theta": ref - out.error[:, i], "torque": out.torque[:, i],
                }
        results.append(result)
    return results


def run_episode(spec: Job) -> dict[str, Any]:
    """Run one job in its own env; the metrics (and, with ``record``, the trajectories)."""
    return run_batch([spec])[0]
