"""Disturbance application: the axis torques and torso pushes of each copy's Disturbance.

A mixin of :class:`biped_env.sim.core.BipedSim`: it turns a copy's disturbance at the current
time into its ``qfrc_applied`` rows (u = Aᵀ·d; a torso push as Jᵀ·F) and records the axis
torques in ``dist``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from biped_env.disturbances import Disturbance

__all__ = ["DisturbanceForces"]


class DisturbanceForces:
    """Applies each copy's disturbance for the coming step."""

    def _apply_pulses(self, stepped: np.ndarray, times: Callable[[], np.ndarray],
                      qfrc_rows: Sequence[np.ndarray]) -> None:
        """The pulse trains of all copies at once; rewrite the forces only where one switched.

        Nothing is evaluated while no copy can reach its next edge: ``_pulses_slack`` (s) is
        min_i(constant_until_i − t_i) over the copies' clocks at the coming step, counted down
        by dt a step (a copy that does not step only has more slack than that) and −∞ after a
        reset, so clocks that differ (copies reset at other times) keep their skips."""
        slack = self._pulses_slack
        if slack > 0.0:
            self._pulses_slack = slack - self.dt
            return
        times = times()
        on = self._pulses.on(times)
        self._pulses_slack = self._pulses.slack(times, on) - self.dt
        due = on != self._pulse_on
        changed = due & stepped
        if (due & ~stepped & ~self.diverged).any():
            # A copy skipped this step (being reset) still has a switch to make: look again next step.
            self._pulses_slack = -math.inf
        if not changed.any():
            return
        switched = np.flatnonzero(changed)
        for i in switched:
            self.dist[i] = self._pulses.torque_on[i] if on[i] else 0.0
            self.axes.joint_torque(self.dist[i], out=qfrc_rows[i])  # u = Aᵀ·d
        self._pulse_on[switched] = on[switched]

    def _apply_disturbance(self, i: int, disturbance: Disturbance, d: mujoco.MjData | None,
                           qfrc: np.ndarray, t: float | None = None) -> None:
        """Set copy i's applied forces ``qfrc`` for the coming step; record its axis torques.

        ``d``: copy i's MjData at the current state (None: synced from the state on demand)."""
        if t is None:
            t = d.time
        if t < self._steady_until[i]:
            return  # the disturbance promised no change before then: qfrc_applied holds it
        torque = disturbance.axis_torque(t)
        force = disturbance.torso_force(t)
        self._steady_until[i] = disturbance.constant_until(t) if force is None else -math.inf
        dist = self.dist[i]
        dist[:] = torque
        if force is not None or self._any_push:  # (recorded for the stance foot's reaction)
            self.push_force[i] = 0.0 if force is None else force
            self._any_push = True
        if force is not None:
            # The push as equivalent axis torques: Jᵀ·F at the torso CoM (current state),
            # mapped to the axes by A⁻ᵀ, and applied with the rest through qfrc_applied.
            d = self.sync(i) if d is None else d
            mujoco.mj_kinematics(self.model, d)
            mujoco.mj_comPos(self.model, d)
            push = self._push
            push[:] = 0.0
            body = self.index.torso_body_id
            mujoco.mj_applyFT(self.model, d, force, self._zero3, d.xipos[body], body, push)
            dist += self.axes.axis_torque(push[self.index.dof_adr])  # A⁻ᵀ·Jᵀ·F
        self.axes.joint_torque(dist, out=qfrc)  # u = Aᵀ·d

    # ------------------------------------------------------------------ sensors
