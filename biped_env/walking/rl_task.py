"""The walking task for a learner: a reward under which walking beats every way of falling.

:class:`biped_env.walking.task.WalkTask` pays ``min(ẋ, v*)/v*`` + 1 per step alive: the start
already moves at ≈ 0.8 m/s, so zero torque earns 1.95 per step, AFC-CA's walk 1.96 and a
policy that lunges forward and falls 1.97; only survival time separates them, and a fall costs
nothing. :class:`WalkRLTask` (the task of :func:`biped_env.rl.make_walk_rl_env`) keeps its falls
(the same termination methods) and its control cost, and changes the pay:

* ``reward_velocity = velocity_weight · exp(−(ẋ − v*)²/σ²)``: tracking the gait's speed, so
  the speed a forward fall picks up pays less, not more (σ = ``velocity_sigma``, m/s);
* ``reward_survive = healthy_reward`` every step up (0 on the fall, a fault);
* ``reward_posture = −posture_weight · (pitch − pitch*)²``: the torso's pitch (rad) off the
  gait's mean ``pitch*`` (a lunge pitches the torso forward first);
* ``reward_ctrl``: WalkTask's, −ctrl_cost_weight · (1/4) Σⱼ (τⱼ/limitⱼ)²;
* ``reward_fall = −fall_penalty`` on the step that ends the episode in a fall (or a fault).

The weights are per control step, chosen for the RL-ready control period of 5 ms (2,000 steps
in the 10 s episode): walking the gait earns ≈ 1.85 per step; the fall penalty (100) is the pay
of ≈ 50 steps (0.25 s) of walking, so a fall after 1 s gives back over a quarter of the ≈ 370
earned by then, and the falling policies of ``tests/test_rl_walk.py`` earn at most 1.01 per step
(docs/rl.md has the table). Swap it
like any task: ``gym.make("Biped5Walk-v0", task=WalkRLTask(fall_penalty=200.0))``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from biped_env.model.checks import finite_number
from biped_env.sim.task import check_fields
from biped_env.walking.task import WalkTask

__all__ = ["DEFAULT_FALL_PENALTY", "DEFAULT_GAIT_PITCH", "DEFAULT_POSTURE_WEIGHT", "DEFAULT_VELOCITY_SIGMA",
           "WalkRLTask"]

# ------------------------------------------------------------------ constants (units)
DEFAULT_VELOCITY_WEIGHT = 1.0  # reward per step at the gait's speed
DEFAULT_VELOCITY_SIGMA = 0.25  # m/s: exp(−1) = 0.37 of the pay at v* ± σ
DEFAULT_POSTURE_WEIGHT = 1.0  # per rad² of pitch error
DEFAULT_GAIT_PITCH = 0.21  # rad: the torso's mean pitch on the gait (AFC-CA, PD, CT walking at 5 ms: 0.208)
DEFAULT_FALL_PENALTY = 100.0  # reward once, on the step that ends in a fall


@dataclasses.dataclass(frozen=True)
class WalkRLTask(WalkTask):
    """Reward and falls of the RL-ready walking configuration (see the module).

    Args (besides :class:`WalkTask`'s ``healthy_reward``, ``ctrl_cost_weight``, ``fall_height``,
    ``fall_pitch``, ``target_speed``; ``forward_reward_weight`` is unused here):
      velocity_weight: ≥ 0, weight of ``reward_velocity``.
      velocity_sigma: > 0, m/s, the width σ of the speed-tracking bell.
      posture_weight: ≥ 0, per rad², weight of ``reward_posture``.
      gait_pitch: rad, the torso pitch pitch* the posture term centres on.
      fall_penalty: ≥ 0, paid once on the step that ends in a fall or a fault.
    """

    velocity_weight: float = DEFAULT_VELOCITY_WEIGHT
    velocity_sigma: float = DEFAULT_VELOCITY_SIGMA
    posture_weight: float = DEFAULT_POSTURE_WEIGHT
    gait_pitch: float = DEFAULT_GAIT_PITCH
    fall_penalty: float = DEFAULT_FALL_PENALTY

    reward_terms = ("reward_velocity", "reward_survive", "reward_posture", "reward_ctrl", "reward_fall")

    def __post_init__(self) -> None:
        super().__post_init__()
        check_fields(self, {"velocity_weight": False, "velocity_sigma": True, "posture_weight": False,
                            "fall_penalty": False})
        object.__setattr__(self, "gait_pitch", finite_number("gait_pitch", self.gait_pitch))

    # ------------------------------------------------------------------ reward terms
    def _reward_velocity(self, m: Any) -> Any:
        """r_velocity = velocity_weight · exp(−(ẋ − v*)²/σ²) (ẋ = Δx/dt of the hip, m/s; 0 on a fault)."""
        xp = m.xp
        target = m.target_speed if self.target_speed is None else self.target_speed
        err = (m.forward_velocity - target) * (1.0 / self.velocity_sigma)
        bell = self.velocity_weight * _exp(xp, -(err * err))
        return xp.where(m.fault, 0.0, bell) if m.any_fault else bell

    def _reward_posture(self, m: Any) -> Any:
        """r_posture = −posture_weight · (pitch − pitch*)² (rad; 0 on a fault)."""
        err = m.pitch - self.gait_pitch
        posture = (err * err) * -self.posture_weight
        return m.xp.where(m.fault, 0.0, posture) if m.any_fault else posture

    def _reward_fall(self, m: Any, terminated: Any) -> Any:
        """r_fall = −fall_penalty on the step that ends in a fall or a fault, else 0."""
        ended = (terminated | m.fault) if m.any_fault else terminated
        return m.xp.where(ended, -self.fall_penalty, 0.0)

    def get_reward(self, m: Any, terminated: Any = None) -> tuple[Any, dict[str, Any]]:
        """reward = r_velocity + r_survive + r_posture + r_ctrl + r_fall (left to right); the terms."""
        if terminated is None:
            terminated = self.get_termination(m)
        velocity = self._reward_velocity(m)
        survive = self._reward_survive(m, terminated)
        posture = self._reward_posture(m)
        ctrl = self._reward_ctrl(m)
        fall = self._reward_fall(m, terminated)
        return (velocity + survive + posture + ctrl + fall,
                {"reward_velocity": velocity, "reward_survive": survive, "reward_posture": posture,
                 "reward_ctrl": ctrl, "reward_fall": fall})


def _exp(xp: Any, x: Any) -> Any:
    """eˣ in the task's namespace: NumPy's exp on a batch, math.exp on one copy's float (the same
    correctly rounded libm call for both on this platform is not guaranteed, so tests compare the
    two to a relative 1e-15, not bit for bit)."""
    if xp.name == "python":
        return math.exp(x)
    import numpy as np

    return np.exp(x)
