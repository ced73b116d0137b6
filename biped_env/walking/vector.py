"""A batched vector env of ``Biped5Walk-v0``: N walking bipeds on the shared walking core.

``gymnasium.make_vec("Biped5Walk-v0", num_envs=N)`` builds :class:`Biped5WalkVectorEnv`. It runs
the same :class:`biped_env.walking.core.WalkSim` as the single env, so copy i with seed s + i
follows exactly the trajectory of ``Biped5Walk-v0`` reset with seed s + i. Autoreset and seeding
as :class:`biped_env.pinned.vector.Biped5AFCVectorEnv` (Gymnasium's ``NEXT_STEP`` mode).

Backends (``backend=``), the same trajectories bit for bit:

* ``"loop"``: each copy's MjData stepped in turn by ``mj_step``, from Python;
* ``"rollout"``: every copy's physics is a ``mjSTATE_INTEGRATION`` row of one MuJoCo batch
  (``mujoco.batch.Batch``, :class:`biped_env.sim.backends.StateBatch`), and one call per control
  step advances them all in C; the controls and applied forces are written into the rows, the
  measurements read from the batch's outputs. (Not ``mujoco.rollout``: its state rows lack the
  contact solver's warm start, and the floor's contacts then land on other bits; see
  :mod:`biped_env.sim.backends`.) A torso push reads the copy's kinematics from its MjData,
  brought up to date from its row (``sim.sync(i)``), as does rendering;
* ``"auto"`` (default): "rollout" from :data:`~biped_env.sim.backends.ROLLOUT_MIN_BATCH` copies on.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from biped_env.env_common import check_vector_args, vector_disturbances
from biped_env.pinned.vector import Biped5AFCVectorEnv
from biped_env.rendering import RenderSettings
from biped_env.sim import kernels
from biped_env.sim.task import UNSET, task_from_kwargs
from biped_env.walking import kernels as wk
from biped_env.walking.core import WALK_OBS_LAYOUT, WALK_OBS_SLICES, WalkSim, make_walk_config
from biped_env.walking.env import (
    PRIVILEGED_KEYS,
    WALK_REWARD_KWARGS,
    check_privileged_obs,
    publish_walk_plant,
    walk_observation_space,
)
from biped_env.walking.task import WalkTask
from biped_env.world.disturbances import Disturbance

__all__ = ["Biped5WalkVectorEnv"]

# The single env's step info keys, in its order, then the task's reward terms.
_INFO_KEYS = ("time", "step_count", "step_length", "step_duration", "touchdown", "stance", "phase",
              "joint_torque", "disturbance", "torso_force", "action_clipped", "unstable",
              "termination_reason")


class Biped5WalkVectorEnv(Biped5AFCVectorEnv):
    """N independent ``Biped5Walk-v0`` copies with batched observations and actions.

    Args:
      num_envs: N.
      disturbance: one Disturbance (or None) copied into every env, or a sequence of N.
      max_episode_steps: truncation (⌈10 s / dt⌉ when made by ``make_vec``: ``episode_duration``,
        ``biped_env.registration``); None = never.
      autoreset_mode, render_mode, width, height, camera, render_fast: as
        :class:`biped_env.pinned.vector.Biped5AFCVectorEnv` (camera default "track").
      backend: "auto" (default: "rollout" from 8 copies on), "rollout" (one MuJoCo batch call per
        step) or "loop" (one ``mj_step`` per copy from Python); see the module doc. Same trajectories.
      threads: the rollout backend's physics threads (None: the calling thread below 64 copies,
        one per core from there; 0/1: the calling thread; k: k threads). Same trajectories.
      task: the reward and falls of every copy (:class:`biped_env.walking.task.WalkTask` or
        another task object); None: built from the reward keyword arguments (not both).
      privileged_obs: False leaves ``base_velocity`` and ``hip_height`` (exact simulator state)
        out of the observation, as the single env.
      sim_kwargs: the other keyword arguments of :class:`biped_env.walking.env.Biped5WalkEnv`.
    """

    def __init__(self, num_envs: int = 1, *,
                 disturbance: Disturbance | None | Sequence[Disturbance | None] = None,
                 max_episode_steps: int | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 render_mode: str | None = None, width: int = 640, height: int = 480,
                 camera: str | int = "track", render_fast: bool = False,
                 backend: str = "auto", threads: int | None = None, task: WalkTask | None = None,
                 privileged_obs: bool = True, **sim_kwargs: Any) -> None:
        mode = check_vector_args(num_envs, render_mode, self.metadata["render_modes"], autoreset_mode,
                                 max_episode_steps)
        self.privileged_obs = privileged = check_privileged_obs(privileged_obs)
        given = {key: sim_kwargs.pop(key, UNSET) for key in WALK_REWARD_KWARGS}
        task = task_from_kwargs(task, WalkTask, given)
        config = make_walk_config(**sim_kwargs)
        if isinstance(disturbance, str):
            raise ValueError("disturbance: the walking env has no default disturbance; pass one or None")
        sim = WalkSim(config, vector_disturbances(disturbance, int(num_envs)), backend=backend,
                      threads=threads)
        keep = [key for key in WALK_OBS_LAYOUT if privileged or key not in PRIVILEGED_KEYS]
        self._bind(sim, task, publish_walk_plant(sim), walk_observation_space(privileged),
                   {key: WALK_OBS_LAYOUT[key] for key in keep}, {key: WALK_OBS_SLICES[key] for key in keep},
                   mode, max_episode_steps, render_mode,
                   RenderSettings(width, height, camera, render_fast))
        self.gait = sim.gait  # the gait's data, as the single env publishes it (foot placement reads it)
        self._info_masks: tuple[tuple[str, ...], np.ndarray] | None = None  # (keys, template), see _info
        self._accel_shape = (self.num_envs, *WALK_OBS_LAYOUT["accelerometer"][0])

    def _observation(self) -> dict[str, np.ndarray]:
        """The walking layout's observation: with the privileged keys, :meth:`_layout_observation`'s
        plan written out (the width-5 keys, the accelerometers, the width-1 and the width-2 keys;
        tests/test_walk_vector_parity.py checks it against the plan: the literal dict is the fastest
        way in CPython); without them, the plan itself."""
        if not self.privileged_obs:
            return self._layout_observation()
        flat = np.empty(self._obs_size)
        kernels.gather_columns(self.sim.obs, self._obs_table, flat)
        (s0, e0, shape0), (s1, e1, _), (s2, e2, shape2), (s3, e3, shape3) = self._obs_groups
        five, ones = flat[s0:e0].reshape(shape0), flat[s2:e2].reshape(shape2)
        twos = flat[s3:e3].reshape(shape3)
        return {"theta": five[0], "theta_dot": five[1], "theta_ddot_meas": five[2], "theta_ref": five[3],
                "theta_dot_ref": five[4], "theta_ddot_ref": five[5],
                "accelerometer": flat[s1:e1].reshape(self._accel_shape), "current": five[6],
                "stance": ones[0], "phase": ones[1], "time_in_step": ones[2], "base_velocity": twos[0],
                "hip_height": ones[3], "foot_contact": twos[1], "ground_force": twos[2],
                "speed_command": ones[4]}

    def _reset_info(self, info: dict[str, Any], reset: np.ndarray) -> dict[str, Any]:
        """Put the reset info of copies ``reset`` into ``info`` (the single env's reset info)."""
        sim = self.sim
        values = {"time": sim.times(), "stance": sim.stance.copy(), "phase": sim.phase.copy(),
                  "step_count": sim.step_count.copy()}
        for key, value in values.items():
            if key in info:
                info[key][reset] = value[reset]
                info[f"_{key}"] = info[f"_{key}"] | reset
            else:
                value[~reset] = 0
                info[key], info[f"_{key}"] = value, reset.copy()
        return info

    def _info(self, present: np.ndarray | None) -> dict[str, Any]:
        """The step info; ``present``: copies that stepped (None = all), the others zeroed. The
        gait state's columns are gathered in one compiled call (:func:`walk_kernels.gait_info`)."""
        sim = self.sim
        if sim.n_diverged:
            reasons = np.empty(self.num_envs, dtype=object)
            reasons[:] = sim.reasons
        else:
            reasons = self._no_reasons.copy()
        n = self.num_envs  # the gait columns, rows of three fresh arrays (kernels.gait_info)
        floats, ints, flags = np.empty((4, n)), np.empty((2, n), dtype=np.int64), np.empty((2, n), dtype=bool)
        wk.gait_info(sim.work, sim.int_state, floats, ints, flags)
        info = {
            "time": sim.times(),
            "step_count": ints[0],
            "step_length": floats[0],
            "step_duration": floats[1],
            "touchdown": flags[0],
            "stance": ints[1],
            "phase": floats[2],
            "joint_torque": sim.torques.copy(),
            "disturbance": sim.dist.copy(),
            "torso_force": floats[3],
            "action_clipped": flags[1],
            "unstable": sim.diverged.copy(),
            "termination_reason": reasons,
            **self._terms,  # (fresh arrays of the task's)
        }
        if present is None:
            masks = self._info_masks
            if masks is None or len(masks[0]) != len(_INFO_KEYS) + len(self._terms):
                keys = _INFO_KEYS + tuple(self._terms)
                masks = self._info_masks = (tuple(f"_{key}" for key in keys),
                                            np.ones((len(keys), self.num_envs), dtype=bool))
            info.update(zip(masks[0], masks[1].copy(), strict=True))  # one fresh array, a row per mask
            return info
        if not present.any():
            return {}
        absent = ~present
        for key in _INFO_KEYS + tuple(self._terms):
            info[key][absent] = None if key == "termination_reason" else 0
            info[f"_{key}"] = present.copy()
        return info
