"""The task of ``Biped5Walk-v0``: walk forward at the gait's speed without falling (Walker2d's form).

:class:`WalkTask` combines what :class:`biped_env.walking.core.WalkSim` measures after each step
(:class:`biped_env.walking.core.WalkMeasurements`) into the reward and the falls, one method per
term (the shared rules: :mod:`biped_env.sim.task`). The env builds it from its reward keyword
arguments, or takes one: ``gym.make("Biped5Walk-v0", task=WalkTask(fall_pitch=0.6))``.

Measurements read (N copies; one copy: floats and lists, ``m.xp`` the namespace):

============================ ========= ======================================================
``m.forward_velocity``       (N,)      the hip's Δx/dt over the step, m/s
``m.target_speed``           float     the gait's speed v*, m/s
``m.hip_height``             (N,)      the hip's height above the floor, m
``m.pitch``                  (N,)      the torso's pitch, rad
``m.contacts``               (N,)      MuJoCo's contacts after the step (``ncon``)
``m.foot_contacts``          (N,)      the feet's contacts (their contact sensors' sum)
``m.torque``                 (N, 4)    the torques the motors were commanded (clipped), N·m
``m.inv_torque_limit_sq``    (4,)      1/limit², 1/(N·m)²
``m.fault``, ``m.any_fault`` (N,) bool a MuJoCo warning in this step
============================ ========= ======================================================
"""

from __future__ import annotations

import dataclasses
from typing import Any

from biped_env.sim.task import Task, check_fields, checked_weight, normalized_effort

__all__ = ["DEFAULT_FALL_HEIGHT", "DEFAULT_FALL_PITCH", "WalkTask"]

# ------------------------------------------------------------------ constants (units)
# Fall limits: hip height (m; 0.74 m on the gait) and torso pitch (rad; ≈ 0.2 rad on the gait).
DEFAULT_FALL_HEIGHT = 0.55
DEFAULT_FALL_PITCH = 1.0
DEFAULT_FORWARD_REWARD_WEIGHT = 1.0  # reward per step at the gait's speed
DEFAULT_HEALTHY_REWARD = 1.0  # reward per step alive
DEFAULT_CTRL_COST_WEIGHT = 0.1  # dimensionless, on the mean squared torque over its limit


@dataclasses.dataclass(frozen=True)
class WalkTask(Task):
    """Reward and falls of ``Biped5Walk-v0``.

    Args:
      forward_reward_weight: ≥ 0, weight of ``reward_forward``.
      healthy_reward: ≥ 0, reward per step the robot has not fallen.
      ctrl_cost_weight: ≥ 0, weight of ``reward_ctrl``.
      fall_height: ≥ 0, m: a hip below it is a fall.
      fall_pitch: > 0, rad: a torso pitched further is a fall.
      target_speed: > 0, m/s, the speed up to which progress pays; None: the gait's.
    """

    forward_reward_weight: float = DEFAULT_FORWARD_REWARD_WEIGHT
    healthy_reward: float = DEFAULT_HEALTHY_REWARD
    ctrl_cost_weight: float = DEFAULT_CTRL_COST_WEIGHT
    fall_height: float = DEFAULT_FALL_HEIGHT
    fall_pitch: float = DEFAULT_FALL_PITCH
    target_speed: float | None = None

    reward_terms = ("reward_forward", "reward_survive", "reward_ctrl")  # info's order
    terminations = (("hip_height", "_fall_hip_height"), ("torso_pitch", "_fall_torso_pitch"),
                    ("body_contact", "_fall_body_contact"))

    def __post_init__(self) -> None:
        check_fields(self, {"forward_reward_weight": False, "healthy_reward": False,
                            "ctrl_cost_weight": False, "fall_height": False, "fall_pitch": True})
        if self.target_speed is not None:
            object.__setattr__(self, "target_speed", checked_weight("target_speed", self.target_speed,
                                                                    strict=True))

    # ------------------------------------------------------------------ falls (termination)
    def _fall_hip_height(self, m: Any) -> Any:
        """The hip too low: hip height < fall_height (m)."""
        return m.hip_height < self.fall_height

    def _fall_torso_pitch(self, m: Any) -> Any:
        """The torso too far over: |pitch| > fall_pitch (rad)."""
        return abs(m.pitch) > self.fall_pitch

    def _fall_body_contact(self, m: Any) -> Any:
        """A body other than a foot on the floor: more contacts than the feet's."""
        return m.contacts > m.foot_contacts

    def get_termination(self, m: Any) -> Any:
        """(N,) bool: a fall (hip height, torso pitch or a body contact; faults end a copy in the
        core, not here)."""
        return self._fall_hip_height(m) | self._fall_torso_pitch(m) | self._fall_body_contact(m)

    # ------------------------------------------------------------------ reward terms
    def _reward_forward(self, m: Any) -> Any:
        """r_forward = forward_reward_weight · min(ẋ, v*) / v* (ẋ = Δx/dt of the hip, m/s)."""
        v = m.forward_velocity
        target = m.target_speed if self.target_speed is None else self.target_speed
        forward = self.forward_reward_weight * m.xp.where(v < target, v, target) / target
        return m.xp.where(m.fault, 0.0, forward) if m.any_fault else forward

    def _reward_survive(self, m: Any, terminated: Any) -> Any:
        """r_survive = healthy_reward every step the robot has not fallen (0 on the fall, a fault)."""
        xp = m.xp
        ended = (terminated | m.fault) if m.any_fault else terminated
        return xp.where(ended, 0.0, self.healthy_reward)

    def _reward_ctrl(self, m: Any) -> Any:
        """r_ctrl = −ctrl_cost_weight · (1/4) Σⱼ (τⱼ/limitⱼ)² (0 on a fault)."""
        ctrl = normalized_effort(m) * (-self.ctrl_cost_weight / len(m.inv_torque_limit_sq))
        return m.xp.where(m.fault, 0.0, ctrl) if m.any_fault else ctrl

    def get_reward(self, m: Any, terminated: Any = None) -> tuple[Any, dict[str, Any]]:
        """reward = r_forward + r_survive + r_ctrl (left to right); the terms by name."""
        if terminated is None:
            terminated = self.get_termination(m)
        forward = self._reward_forward(m)
        survive = self._reward_survive(m, terminated)
        ctrl = self._reward_ctrl(m)
        return forward + survive + ctrl, {"reward_forward": forward, "reward_survive": survive,
                                          "reward_ctrl": ctrl}
