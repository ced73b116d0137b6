"""The task of ``Biped5AFC-v0``: hold the links at the reference θ̄, stay up, spend little torque.

:class:`PinnedTask` combines what :class:`biped_env.pinned.core.BipedSim` measures after each step
(:class:`biped_env.pinned.core.PinnedMeasurements`) into the reward and the termination, one
method per term (the shared rules: :mod:`biped_env.sim.task`). The env builds it from its reward
keyword arguments, or takes one: ``gym.make("Biped5AFC-v0", task=PinnedTask(fall_penalty=10.0))``
or a subclass that overrides a term.

Measurements read (N copies; one copy: floats and lists, ``m.xp`` the namespace):

============================ ========= ======================================================
``m.tracking_error``         (N, 5)    θ̄ − θ, rad (true angles, not the noisy encoders)
``m.theta``                  (N, 5)    the true link angles θ from the vertical, rad
``m.theta_extent``           (N,)      maxₖ |θₖ|: how far the furthest link is from the vertical, rad
``m.torque``                 (N, nu)   the torques the motors were commanded (clipped), N·m
``m.inv_torque_limit_sq``    (nu,)     1/limit², 1/(N·m)²
``m.fault``, ``m.any_fault`` (N,) bool MuJoCo warning or non-finite observation in this step
============================ ========= ======================================================
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from biped_env.sim.task import Task, check_fields, normalized_effort

__all__ = ["DEFAULT_FALL_PENALTY", "DEFAULT_HEALTHY_REWARD", "DEFAULT_THETA_LIMIT", "PinnedTask",
           "TRACKING_SCALE"]

# ------------------------------------------------------------------ constants (units)
# Reward per step for staying up (Walker2d's healthy_reward: 1 outweighs any mean tracking error
# below 1 rad, so staying up always pays), dimensionless per control step.
DEFAULT_HEALTHY_REWARD = 1.0
# Subtracted on the step that ends the episode (a fall or a fault), per episode.
DEFAULT_FALL_PENALTY = 0.0
# A link further than this from the vertical (rad) ends the episode ("left the sane range").
DEFAULT_THETA_LIMIT = math.pi / 2
# Weight of the control cost (dimensionless; its term is 0 at 0).
DEFAULT_CTRL_COST_WEIGHT = 0.0
# −1/5: the tracking term is minus the mean |θ̄ − θ| over the five axes (1/rad).
TRACKING_SCALE = -0.2


@dataclasses.dataclass(frozen=True)
class PinnedTask(Task):
    """Reward and termination of ``Biped5AFC-v0`` (Walker2d's form: survive + tracking + control).

    Args:
      ctrl_cost_weight: w ≥ 0 of ``reward_ctrl`` (0: the term is 0 and left out of the sum).
      healthy_reward: ≥ 0, reward per step that ends with the biped up.
      fall_penalty: ≥ 0, subtracted on the step that ends the episode (a fall or a fault).
      theta_limit: > 0, rad: a link further than this from the vertical ends the episode.

    With every weight 0 the reward is ``reward_tracking`` alone (the first version's).
    """

    ctrl_cost_weight: float = DEFAULT_CTRL_COST_WEIGHT
    healthy_reward: float = DEFAULT_HEALTHY_REWARD
    fall_penalty: float = DEFAULT_FALL_PENALTY
    theta_limit: float = DEFAULT_THETA_LIMIT

    reward_terms = ("reward_survive", "reward_tracking", "reward_ctrl")  # info's order
    terminations = (("theta_limit", "_terminated_theta_limit"),)

    def __post_init__(self) -> None:
        check_fields(self, {"ctrl_cost_weight": False, "healthy_reward": False, "fall_penalty": False,
                            "theta_limit": True})

    @property
    def shaped(self) -> bool:
        """Whether the reward is more than ``reward_tracking`` alone: any weight non-zero (the
        survival term is then computed and added, ±0 where both its weights are 0)."""
        return bool(self.ctrl_cost_weight or self.healthy_reward or self.fall_penalty)

    # ------------------------------------------------------------------ termination
    def _terminated_theta_limit(self, m: Any) -> Any:
        """A link beyond the sane range: maxₖ |θₖ| > theta_limit (rad)."""
        return m.theta_extent > self.theta_limit

    def get_termination(self, m: Any) -> Any:
        """(N,) bool: a link left the sane range (faults end a copy in the core, not here)."""
        return self._terminated_theta_limit(m)

    # ------------------------------------------------------------------ reward terms
    def _reward_tracking(self, m: Any) -> Any:
        """r_track = −(1/5)·Σₖ |θ̄ₖ − θₖ| (rad → reward), 0 on a fault (no fresh measurement).

        The episode mean of −r_track is the paper's ATE."""
        xp = m.xp
        track = xp.sum(xp.abs(m.tracking_error)) * TRACKING_SCALE  # Σ left to right, then × −1/5
        return xp.where(m.fault, 0.0, track) if m.any_fault else track

    def _reward_ctrl(self, m: Any) -> Any:
        """r_ctrl = −w·(1/nu)·Σⱼ (τⱼ/limitⱼ)² (dimensionless), 0 for w = 0 and on a fault."""
        xp = m.xp
        if not self.ctrl_cost_weight:
            return xp.zeros(m.num)
        ctrl = normalized_effort(m) * (-self.ctrl_cost_weight / len(m.inv_torque_limit_sq))
        return xp.where(m.fault, 0.0, ctrl) if m.any_fault else ctrl

    def _reward_survive(self, m: Any, terminated: Any) -> Any:
        """r_survive = healthy_reward for a step that ends up, −fall_penalty for the step that ends
        the episode (the termination, or a fault); 0 with every weight 0 (the tracking-only reward)."""
        xp = m.xp
        if not self.shaped:
            return xp.zeros(m.num)
        ended = (terminated | m.fault) if m.any_fault else terminated
        return xp.where(ended, -self.fall_penalty, self.healthy_reward)

    def get_reward(self, m: Any, terminated: Any = None) -> tuple[Any, dict[str, Any]]:
        """reward = (r_track + r_ctrl) + r_survive, a term of weight 0 left out; the terms by name."""
        if terminated is None:
            terminated = self.get_termination(m)
        track = self._reward_tracking(m)
        ctrl = self._reward_ctrl(m)
        survive = self._reward_survive(m, terminated)
        reward = track
        if self.ctrl_cost_weight:
            reward = reward + ctrl
        if self.shaped:
            reward = reward + survive
        return reward, {"reward_survive": survive, "reward_tracking": track, "reward_ctrl": ctrl}
