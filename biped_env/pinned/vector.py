"""A batched Gymnasium vector env: N bipeds stepped together in one process.

``gymnasium.make_vec("Biped5AFC-v0", num_envs=N)`` builds :class:`Biped5AFCVectorEnv` (the
registered ``vector_entry_point``). It runs the same simulation core as the single env
(:class:`biped_env.sim.BipedSim`), so copy i with seed s + i follows exactly the trajectory of
``Biped5AFC-v0`` reset with seed s + i. Observations are the single env's Dict with a leading
batch dimension, so the controllers in ``controllers/`` (written over a leading batch axis) drive
all N at once, with per-copy parameters such as K_in of shape (N,).

Autoreset follows Gymnasium 1.x's modes (``autoreset_mode=``, declared in
``metadata["autoreset_mode"]``), with the same observations, rewards, flags and info as
``SyncVectorEnv`` over single envs:

* ``NEXT_STEP`` (default): the step after a copy terminates or truncates resets that copy (its
  action is ignored, reward 0, terminated = truncated = False, and its info is the reset info).
* ``SAME_STEP``: a copy that ends is reset in the same step; the step's observation and info are
  in ``info["final_obs"]`` / ``info["final_info"]``, and the returned observation is the reset one.
* ``DISABLED``: no autoreset; reset ended copies with ``reset(options={"reset_mask": mask})``.

``gymnasium.make_vec`` passes the mode as a keyword (``make_vec("Biped5AFC-v0", 4,
autoreset_mode="SameStep")``, or ``AutoresetMode.SAME_STEP``): for a registered
``vector_entry_point`` Gymnasium itself refuses ``vector_kwargs`` and asks for plain keywords.
``vector_kwargs={"autoreset_mode": ...}`` works with ``vectorization_mode="sync"``
(SyncVectorEnv).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from biped_env.env_common import check_vector_args, step_task_batch, vector_disturbances
from biped_env.pinned.core import BipedSim
from biped_env.pinned.env import REWARD_KWARGS, observation_space, publish_plant
from biped_env.pinned.task import PinnedTask
from biped_env.rendering import OffscreenRenderer, RenderSettings
from biped_env.sim import (
    OBS_LAYOUT,
    OBS_SLICES,
    PAPER_DISTURBANCE,
    kernels,
    make_sim_config,
)
from biped_env.sim.task import UNSET, task_from_kwargs
from biped_env.world.disturbances import Disturbance

__all__ = ["Biped5AFCVectorEnv", "INFO_LEVELS"]

# The single env's info keys, in its order (``mujoco_warnings`` is the single env's only), then
# the task's reward terms (``task.reward_terms``).
_STEP_INFO_KEYS = ("time", "disturbance", "joint_torque", "tracking_error", "unstable",
                   "termination_reason", "action_clipped")
_RESET_INFO_KEYS = ("time", "tracking_error", "unstable")
_FOOT_INFO_KEYS = ("ground_force", "cop", "foot_tipping", "foot_slipping")
# info_level="metrics": what biped_env.metrics and the sweep records read per step.
_METRICS_INFO_KEYS = ("joint_torque", "tracking_error", "termination_reason", "action_clipped")
_METRICS_FOOT_KEYS = ("foot_tipping", "foot_slipping")
INFO_LEVELS = ("full", "metrics", "none")


class Biped5AFCVectorEnv(gym.vector.VectorEnv):
    """N independent ``Biped5AFC-v0`` copies with batched observations and actions.

    Args:
      num_envs: N.
      disturbance: one Disturbance (or None, or "paper") copied into every env, or a sequence
        of N of them (e.g. a sweep over disturbance amplitudes).
      max_episode_steps: truncation after this many steps (⌈2.0 s / dt⌉ when made by ``make_vec``:
        ``episode_duration``, ``biped_env.registration``); None = never.
      autoreset_mode: a ``gymnasium.vector.AutoresetMode`` or its value ("NextStep",
        "SameStep", "Disabled"); see the module doc.
      render_mode: None, "rgb_array" or "depth_array": :meth:`render` returns a tuple of N
        frames, as Gymnasium's vector envs do. ("human" is for a single env.)
      width, height, camera, render_fast: the single env's render settings.
      backend: "auto" (default: one ``mujoco.rollout`` call per step from 8 copies on),
        "rollout" or "loop" (one ``mj_step`` per copy from Python). Same trajectories.
      threads: the rollout backend's physics threads (None: the calling thread below 64 copies,
        one per core from there; 0/1: the calling thread; k: a pool of k). Same trajectories.
      info_level: what ``step`` puts in ``info`` (``reset`` always returns the full reset info):

        * ``"full"`` (default): every key of the single env, with Gymnasium's ``_key`` masks,
          exactly as ``SyncVectorEnv`` over single envs gives them;
        * ``"metrics"``: only what :mod:`biped_env.metrics` and the sweep records need per step:
          ``joint_torque``, ``tracking_error``, ``termination_reason``, ``action_clipped`` (and
          ``foot_tipping``, ``foot_slipping`` with a stance foot), with their masks
          (``benchmarks/speed.py`` times both levels);
        * ``"none"``: no step keys (autoreset still adds the reset info of copies it resets, and
          ``final_obs``/``final_info`` in ``SAME_STEP`` mode).
      hold_ended: with ``autoreset_mode="Disabled"``: copies that ended are *held* until reset —
        not stepped (no physics spent on them), their last observation, reward 0, terminated and
        truncated False, no step info — instead of ``step`` raising (as ``SyncVectorEnv`` asserts).
        For loops that run a batch to its end and ignore what follows an ending (the sweeps of
        :mod:`biped_env.experiments`).
      task: the reward and termination of every copy (:class:`biped_env.pinned.task.PinnedTask`
        or another task object); None: built from ctrl_cost_weight, healthy_reward, fall_penalty
        and theta_limit (not both). The vector env calls it once per step on the whole batch.
      sim_kwargs: the other keyword arguments of :class:`biped_env.pinned.env.Biped5AFCEnv` (params,
        timestep, control_period, torque_limit, current_limit, current_lag, actuated_ankle,
        reference, sensor_noise, ctrl_cost_weight, healthy_reward, fall_penalty, theta_limit,
        reset_noise_scale, xml_file, actuators),
        the same for every copy.

    Info: the single env's keys with Gymnasium's ``_key`` masks, except ``mujoco_warnings``
    (the rollout backend cannot count them; ``termination_reason`` says "mujoco_warning").

    Attributes:
      plant: the :class:`biped_env.model.plant.PlantConstants` shared by all copies.
      sim: the simulation core.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array", "depth_array"]}

    def __init__(
        self,
        num_envs: int = 1,
        *,
        disturbance: Disturbance | str | None | Sequence[Disturbance | None] = PAPER_DISTURBANCE,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera: str | int = "side",
        render_fast: bool = False,
        backend: str = "auto",
        threads: int | None = None,
        info_level: str = "full",
        hold_ended: bool = False,
        task: PinnedTask | None = None,
        **sim_kwargs: Any,
    ) -> None:
        mode = check_vector_args(num_envs, render_mode, self.metadata["render_modes"], autoreset_mode,
                                 max_episode_steps)
        if info_level not in INFO_LEVELS:
            raise ValueError(f"info_level must be one of {INFO_LEVELS}, got {info_level!r}")
        if not isinstance(hold_ended, bool):
            raise TypeError(f"hold_ended must be a bool, got {hold_ended!r}")
        if hold_ended and mode is not AutoresetMode.DISABLED:
            raise ValueError("hold_ended=True needs autoreset_mode='Disabled' "
                             "(the other modes reset ended copies)")
        task = task_from_kwargs(task, PinnedTask, {key: sim_kwargs.pop(key, UNSET) for key in REWARD_KWARGS})
        config = make_sim_config(**sim_kwargs)  # typed and checked there; unknown → TypeError
        sim = BipedSim(config, vector_disturbances(disturbance, int(num_envs)), backend=backend,
                       threads=threads)
        self._bind(sim, task, publish_plant(sim, config.model.params), observation_space(), OBS_LAYOUT,
                   OBS_SLICES, mode, max_episode_steps, render_mode,
                   RenderSettings(width, height, camera, render_fast))
        self._hold_ended = hold_ended
        foot = config.foot is not None
        self.info_level = info_level
        self._step_info_keys = {
            "full": _STEP_INFO_KEYS + tuple(task.reward_terms) + (_FOOT_INFO_KEYS if foot else ()),
            "metrics": _METRICS_INFO_KEYS + (_METRICS_FOOT_KEYS if foot else ()),
            "none": (),
        }[info_level]
        self._step_mask_keys = tuple(f"_{key}" for key in self._step_info_keys)
        self._all_masks = np.ones((len(self._step_info_keys), self.num_envs), dtype=bool)
        self._foot_info = foot and info_level != "none"
        sim.track_reaction = self._foot_info  # the core computes the reaction in each step

    def _bind(self, sim: Any, task: Any, plant: Any, single_observation_space: spaces.Dict,
              layout: Mapping[str, Any], slices: Mapping[str, slice], mode: AutoresetMode,
              max_episode_steps: int | None, render_mode: str | None,
              render_settings: RenderSettings) -> None:
        """Everything past the core's construction, shared with the walking vector env: spaces
        from the core's torque limits and the observation layout, render settings, the per-copy
        generators and bookkeeping buffers."""
        self.sim = sim
        self.task = task  # the reward and termination (biped_env.sim.task)
        self._terms: dict[str, np.ndarray] = {}  # the last step's reward terms, by name
        self.num_envs = sim.num
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.autoreset_mode = mode
        self.render_mode = render_mode
        self.plant = plant
        self.dt = sim.dt
        self.metadata = {**self.metadata, "autoreset_mode": mode,
                         "render_fps": int(round(1.0 / self.dt))}
        self._renderer: OffscreenRenderer | None = None
        self._render_settings = render_settings
        if render_mode is not None:  # validate the camera now, create the GL context later
            OffscreenRenderer(sim.model, render_settings)

        with np.errstate(over="ignore"):  # a limit beyond float32's range is an inf bound
            limit32 = sim.torque_limit.astype(np.float32)
        self.single_action_space = spaces.Box(-limit32, limit32, shape=limit32.shape, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = single_observation_space
        self.observation_space = batch_space(single_observation_space, self.num_envs)

        self._rngs: list[np.random.Generator] = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._hold_ended = False  # DISABLED mode: ended copies raise on step (True: they are held)
        self._clock = 0  # steps taken by this vector env
        self._episode_start = np.zeros(self.num_envs, dtype=np.int64)  # _clock at each copy's reset
        self._needs_reset = np.ones(self.num_envs, dtype=bool)
        self._any_needs_reset = True
        self._never_reset = np.ones(self.num_envs, dtype=bool)  # step() refuses until each is reset
        items = [(key, slices[key], (self.num_envs, *shape) if len(shape) > 1 else None)
                 for key, (shape, _) in layout.items()]
        self._zeros = np.zeros(self.num_envs)
        self._false = np.zeros(self.num_envs, dtype=bool)
        self._true = np.ones(self.num_envs, dtype=bool)
        self._no_reasons = np.full(self.num_envs, None, dtype=object)
        self._obs_plan(items)
        self._max_elapsed = 0  # ≥ max(_elapsed): no copy can be truncated before it reaches the limit

    @property
    def _elapsed(self) -> np.ndarray:
        """(N,) steps since each copy's reset."""
        return self._clock - self._episode_start

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Reset all copies (or those in ``options["reset_mask"]``; the info then covers those).

        ``seed``: an int s seeds copy i with s + i (as Gymnasium's vector envs do); a sequence
        gives one seed per copy; None keeps the generators (fresh entropy the first time).
        """
        mask = self._true
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},)")
        if seed is not None:
            seeds = ([seed + i for i in range(self.num_envs)] if isinstance(seed, (int, np.integer))
                     else list(seed))
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: expected {self.num_envs} seeds, got {len(seeds)}")
            for i in np.flatnonzero(mask):
                if seeds[i] is not None:
                    self._rngs[i] = seeding.np_random(seeds[i])[0]
        for i in np.flatnonzero(mask):
            self._reset_copy(int(i))
        self._needs_reset[mask] = False
        self._any_needs_reset = bool(self._needs_reset.any())
        self._never_reset[mask] = False
        return self._observation(), self._reset_info({}, mask.copy())

    def _reset_copy(self, i: int) -> None:
        self.sim.reset(i, self._rngs[i])
        self._episode_start[i] = self._clock

    def _reset_info(self, info: dict[str, Any], reset: np.ndarray) -> dict[str, Any]:
        """Put the reset info of copies ``reset`` into ``info`` (the single env's reset info)."""
        sim = self.sim
        values = {"time": sim.times(), "tracking_error": sim.err.copy(), "unstable": sim.diverged.copy()}
        for key in _RESET_INFO_KEYS:
            value = values[key]
            if key in info:  # step info of the other copies: overwrite the reset ones
                info[key][reset] = value[reset]
                info[f"_{key}"] = info[f"_{key}"] | reset
            else:
                value[~reset] = 0
                info[key], info[f"_{key}"] = value, reset.copy()
        return info

    # ------------------------------------------------------------------ step
    def step(self, actions):
        """Joint torques (N, nu), N·m, for every copy; see the module doc for autoreset."""
        sim = self.sim
        actions = sim.check_actions(actions, batched=True)
        if not self._any_needs_reset:  # the common step: none to reset or hold (_needs_reset all False)
            self._clock += 1
            self._max_elapsed += 1
            sim.step(actions, self._rngs)
            reward, self._terms = step_task_batch(self.task, sim)
            limit = self.max_episode_steps
            if not sim.n_diverged and (limit is None or self._max_elapsed < limit):  # and nobody ends
                false = self._false
                return self._observation(), reward, false.copy(), false.copy(), self._info(None)
            return self._step_outcome(reward, False, self._needs_reset, False)
        if self._never_reset.any():  # (only the first step after construction gets here)
            never = np.flatnonzero(self._never_reset).tolist()
            raise ResetNeeded(f"Cannot call step() before reset(): copies {never} were never reset; "
                              f"call reset() first")
        resetting = self._needs_reset  # (held copies, with hold_ended)
        held = self.autoreset_mode is AutoresetMode.DISABLED
        if held:
            if not self._hold_ended:
                raise RuntimeError(
                    f"step: copies {np.flatnonzero(resetting).tolist()} have ended and "
                    "autoreset_mode is DISABLED; reset them with reset(options={'reset_mask': mask})")
            self._clock += 1
        else:
            self._clock += 1
            for i in np.flatnonzero(resetting):
                self._reset_copy(int(i))  # (0 steps elapsed after this one)
            self._max_elapsed = int(self._elapsed.max())
        sim.step(actions, self._rngs, skip=resetting)
        reward, self._terms = step_task_batch(self.task, sim)
        return self._step_outcome(reward, True, resetting, held)

    def _step_outcome(self, reward: np.ndarray, any_reset: bool, resetting: np.ndarray, held: bool):
        """The step's return once the core has stepped and the task has priced it (``reward``, a
        fresh array): flags, rewards, info and the autoreset bookkeeping (``resetting``: the
        copies reset or held this step, if ``any_reset``)."""
        sim = self.sim
        limit = self.max_episode_steps
        truncating = limit is not None and self._max_elapsed >= limit
        terminated = sim.terminated.copy() if sim.n_diverged else self._false.copy()
        truncated = self._elapsed >= limit if truncating else self._false.copy()
        if any_reset:
            terminated[resetting] = False
            truncated[resetting] = False
            reward[resetting] = 0.0
            info = self._info(~resetting)
            if not held:
                info = self._reset_info(info, resetting.copy())
        else:
            info = self._info(None)
        if sim.n_diverged or truncating:
            ended = terminated | truncated
            any_ended = bool(ended.any())
        else:
            ended, any_ended = self._false.copy(), False
        if self.autoreset_mode is AutoresetMode.SAME_STEP:
            if any_ended:
                info = self._reset_same_step(info, ended)
            self._needs_reset = self._false.copy()
            self._any_needs_reset = False
        elif held:  # they stay held until reset
            self._needs_reset = ended | resetting
            self._any_needs_reset = True
        else:
            self._needs_reset = ended
            self._any_needs_reset = any_ended
        return self._observation(), reward, terminated, truncated, info

    def _reset_same_step(self, info: dict[str, Any], ended: np.ndarray) -> dict[str, Any]:
        """SAME_STEP: final_obs/final_info for the copies that ended, then reset them."""
        obs = self._observation()
        final_obs = np.full(self.num_envs, None, dtype=object)
        final_info: dict[str, Any] = {}
        for key, value in info.items():
            if key.startswith("_"):
                continue
            part = value.copy()
            part[~ended] = None if part.dtype == object else 0
            final_info[key], final_info[f"_{key}"] = part, ended.copy()
        for i in np.flatnonzero(ended):
            final_obs[i] = {key: value[i] for key, value in obs.items()}
            self._reset_copy(int(i))
        for key in list(info):  # the ended copies' step info moves to final_info
            if not key.startswith("_"):
                mask = info[f"_{key}"] & ~ended
                if mask.any():
                    info[key][ended] = None if info[key].dtype == object else 0
                    info[f"_{key}"] = mask
                else:
                    del info[key], info[f"_{key}"]
        info["final_obs"], info["_final_obs"] = final_obs, ended.copy()
        info["final_info"], info["_final_info"] = final_info, ended.copy()
        return self._reset_info(info, ended)

    def _obs_plan(self, items: list[tuple[str, slice, tuple[int, ...] | None]]) -> None:
        """How :meth:`_observation` cuts one fresh buffer into the keys: keys of one flat width
        form a group, a (K, N, width) block of the buffer; a key is a row of its block, a
        contiguous (N, width) array (reshaped where its shape has more axes)."""
        n = self.num_envs
        widths: dict[int, list[tuple[str, slice, tuple[int, ...] | None]]] = {}
        for item in items:
            widths.setdefault(item[1].stop - item[1].start, []).append(item)
        table, groups, plan, offset = [], [], [], 0
        for width, members in widths.items():
            groups.append((offset, offset + len(members) * n * width, (len(members), n, width)))
            for k, (key, sl, shape) in enumerate(members):
                table.append((sl.start, offset + k * n * width, width))
                plan.append((key, len(groups) - 1, k, shape))
            offset += len(members) * n * width
        self._obs_table = np.array(table, dtype=np.int64).reshape(-1, 3)
        self._obs_groups, self._obs_size = tuple(groups), offset
        order = {key: i for i, (key, _, _) in enumerate(items)}
        self._obs_keys_plan = tuple(sorted(plan, key=lambda entry: order[entry[0]]))  # the layout's key order
        # the pinned layout's two blocks for _observation: the width-5 keys, then the accelerometers
        self._five_stop, self._five_shape = groups[0][1], groups[0][2]
        self._accel_shape = (n, *OBS_LAYOUT["accelerometer"][0])

    def _observation(self) -> dict[str, np.ndarray]:
        """:meth:`_layout_observation` for the pinned env's OBS_LAYOUT, its plan written out (seven
        keys of width 5, then the accelerometers; tests/test_vector.py checks it against the
        plan): the literal dict is the fastest way in CPython."""
        flat = np.empty(self._obs_size)
        kernels.gather_columns(self.sim.obs, self._obs_table, flat)
        stop = self._five_stop
        five = flat[:stop].reshape(self._five_shape)
        return {"theta": five[0], "theta_dot": five[1], "theta_ddot_meas": five[2], "theta_ref": five[3],
                "theta_dot_ref": five[4], "theta_ddot_ref": five[5],
                "accelerometer": flat[stop:].reshape(self._accel_shape), "current": five[6]}

    def _layout_observation(self) -> dict[str, np.ndarray]:
        """The observation of any layout, by the plan of :meth:`_obs_plan`."""
        # One fresh, contiguous array per key (as SyncVectorEnv's batches are): what a policy
        # computes on them takes numpy's fast path, unlike strided views of one buffer. One
        # allocation and one compiled gather (not a copy per key); the keys share no memory.
        flat = np.empty(self._obs_size)
        kernels.gather_columns(self.sim.obs, self._obs_table, flat)
        blocks = [flat[start:stop].reshape(shape) for start, stop, shape in self._obs_groups]
        obs = {}
        for key, group, row, shape in self._obs_keys_plan:
            obs[key] = blocks[group][row] if shape is None else blocks[group][row].reshape(shape)
        return obs

    def _info(self, present: np.ndarray | None) -> dict[str, Any]:
        """The step info at ``info_level``; ``present``: copies that stepped (None = all), the
        others zeroed."""
        keys = self._step_info_keys
        if not keys or (present is not None and not present.any()):
            return {}  # (nobody stepped: no step keys at all, as in SyncVectorEnv)
        sim = self.sim
        if sim.n_diverged:
            reasons = np.empty(self.num_envs, dtype=object)
            reasons[:] = sim.reasons
        else:
            reasons = self._no_reasons.copy()
        if self.info_level == "full":
            info = {
                "time": sim.times(),
                "disturbance": sim.dist.copy(),
                "joint_torque": sim.applied_torques(),
                "tracking_error": sim.err.copy(),
                "unstable": sim.diverged.copy(),
                "termination_reason": reasons,
                "action_clipped": sim.clipped.copy(),
                **self._terms,  # (fresh arrays of the task's)
            }
        else:
            info = {"joint_torque": sim.applied_torques(), "tracking_error": sim.err.copy(),
                    "termination_reason": reasons, "action_clipped": sim.clipped.copy()}
        if self._foot_info:  # the stance foot's ground reaction (biped_env.model.foot), from the step
            info.update(sim.reaction_info(full=self.info_level == "full"))
        return self._with_masks(info, keys, present)

    def _with_masks(self, info: dict[str, Any], keys: Sequence[str], present: np.ndarray | None
                    ) -> dict[str, Any]:
        """Add Gymnasium's ``_key`` masks (one fresh array each) to the step info of ``keys``;
        zero the entries of copies not ``present`` (None = all present)."""
        if present is None:
            # all True: rows of one fresh copy of a template (separate arrays to the user)
            info.update(zip(self._step_mask_keys, self._all_masks.copy(), strict=False))  # (lengths match)
            return info
        absent = ~present
        for key in keys:
            info[key][absent] = None if key == "termination_reason" else 0
            info[f"_{key}"] = present.copy()
        return info

    # ------------------------------------------------------------------ rendering
    def render(self) -> tuple[np.ndarray, ...] | None:
        """One frame per copy (as ``SyncVectorEnv.render``): RGB (H, W, 3) uint8 or depth (H, W).

        The loop backend draws each copy's MjData as the single env does (MuJoCo's poses of the
        last step's start: ``mj_step`` integrates after computing them); the rollout backend keeps
        only the state, so its frames show the poses at the step's end, one step (1 ms) later."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to the env")
            return None
        if self._renderer is None:
            self._renderer = OffscreenRenderer(self.sim.model, self._render_settings)
        depth = self.render_mode == "depth_array"
        frames = []
        for i in range(self.num_envs):
            d = self.sim.sync(i)
            if self.sim.backend == "rollout":  # the MjData holds the state only: compute its poses
                mujoco.mj_kinematics(self.sim.model, d)
            frames.append(self._renderer.render(d, depth=depth))
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        """Release the GL context, if one was opened."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
