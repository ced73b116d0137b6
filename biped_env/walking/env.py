"""The Gymnasium environment ``Biped5Walk-v0``: the biped walking on a floor (the walking core
with N = 1)."""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from biped_env.env_common import SimEnvMixin, check_render_mode, step_task
from biped_env.model.actuators import ActuatorParams
from biped_env.model.axes import AXIS_NAMES, JOINT_NAMES
from biped_env.model.params import RABBIT, BipedParams
from biped_env.model.plant import PlantConstants
from biped_env.rendering import OffscreenRenderer, RenderSettings
from biped_env.sim.config import as_disturbance
from biped_env.sim.sensors import SensorConfig
from biped_env.sim.task import UNSET, task_from_kwargs
from biped_env.walking import kernels as wk
from biped_env.walking.core import (
    DEFAULT_MIN_STEP_TIME,
    DEFAULT_WALK_TORQUE_LIMIT,
    WALK_OBS_LAYOUT,
    WalkSim,
    make_walk_config,
)
from biped_env.walking.model import FootPad
from biped_env.walking.task import WalkTask
from biped_env.world.disturbances import Disturbance
from biped_env.world.terrain import Terrain

__all__ = ["Biped5WalkEnv", "PRIVILEGED_KEYS", "WALK_ACTION_NAMES", "WALK_REWARD_KWARGS",
           "check_privileged_obs", "walk_observation_space", "publish_walk_plant"]

# Observation keys no robot measures as such: ``base_velocity`` is the hip's qvel (ẋ, ż) and
# ``hip_height`` its qpos z above the ground, both exact (noise-free even with sensor noise).
# ``privileged_obs=False`` leaves them out of the observation.
PRIVILEGED_KEYS = ("base_velocity", "hip_height")

# The env's keyword arguments that build its default task (biped_env.walking.task.WalkTask).
WALK_REWARD_KWARGS = ("forward_reward_weight", "healthy_reward", "ctrl_cost_weight", "fall_height",
                      "fall_pitch")

# The actions, in order: the four motors of the pinned chain without its ankle (Biped5AFC-v0
# with actuated_ankle=False), relabelled to the current stance leg.
WALK_ACTION_NAMES = JOINT_NAMES[1:]


def check_privileged_obs(privileged_obs: Any) -> bool:
    """``privileged_obs`` as a bool; TypeError naming it otherwise."""
    if not isinstance(privileged_obs, (bool, np.bool_)):
        raise TypeError(f"privileged_obs must be a bool, got {privileged_obs!r}")
    return bool(privileged_obs)


def walk_observation_space(privileged: bool = True) -> spaces.Dict:
    """The Dict observation space of one walking biped (float64 Boxes); ``privileged`` False
    leaves out :data:`PRIVILEGED_KEYS`."""
    bounds = {"stance": (0.0, 1.0), "phase": (0.0, 1.0), "foot_contact": (0.0, 1.0)}
    return spaces.Dict({
        key: spaces.Box(*bounds.get(key, (-np.inf, np.inf)), shape=shape, dtype=np.float64)
        for key, (shape, _) in WALK_OBS_LAYOUT.items() if privileged or key not in PRIVILEGED_KEYS
    })


def publish_walk_plant(sim: WalkSim) -> PlantConstants:
    """What a controller may know of the walking biped: in single support it is the pinned chain
    with a passive ankle (the stance foot is an unactuated pin), so A is that chain's, and the
    four actions are its knee/hip motors; diag(H) includes the motors' armature."""
    a = np.tril(np.ones((5, 5)))
    return PlantConstants(
        dt=sim.dt,
        axis_names=AXIS_NAMES,
        joint_names=JOINT_NAMES,
        axis_from_joint=a,
        joint_from_axis_torque=a.T.copy(),
        actuated_joints=(1, 2, 3, 4),
        inertia_diag=sim.link_inertia_diag(),
        motor_constant=sim.index.torque_constant.copy(),
        torque_limit=sim.torque_limit.copy(),
        params=sim.params,
        gravity=sim.gravity(),
        armature=sim.joint_armature(),
    )


class Biped5WalkEnv(SimEnvMixin, gym.Env):
    r"""
    ## Description
    The planar 5-link biped of ``Biped5AFC-v0`` (RABBIT's parameters, ``biped_env/model/params.py``)
    walking on a flat floor. The robot has a floating base (slide x, slide z and a pitch hinge at
    the hip on the torso, as Gymnasium's ``Walker2d`` and dm_control's ``walker``), two legs of a
    thigh and a shank, point feet (spheres of 3 mm) and four geared motors (hips and knees:
    the ``"rabbit"`` preset of :mod:`biped_env.model.actuators`: gear 50, armature 0.83 kg·m²,
    N·Km = 13.15 N·m/A, 150 N·m peak, gearbox friction, 0.5 ms current loop). The task: walk the RABBIT gait
    (``biped_env/world/gait.py``: a FROST-optimised step and the exact periodic orbit of its virtual
    constraints under full dynamics: 0.482 s, 0.373 m, 0.774 m/s).

    Everything is expressed **relative to the current stance leg**, so the paper's controllers
    see the single-support biped of ``Biped5AFC-v0`` with a passive ankle at every step: θ1 stance
    shank, θ2 stance thigh, θ3 torso, θ4 swing thigh, θ5 swing shank (absolute angles from the
    vertical, rad, positive about +y; the stance links point up, the swing links hang down). At
    every touchdown the roles swap and so do the axes: θ⁺ = (θ5, θ4, θ3, θ2, θ1)⁻.

    The reference θ̄, θ̇̄, θ̈̄ comes from the gait's **virtual constraints**: the four relative joint
    angles held on Bezier polynomials of the phase s = ((θ1 + θ2)/2 − θ⁺)/(θ⁻ − θ⁺), at the
    current phase (``biped_env/world/gait.py``). θ̄ − θ is zero along the unactuated phase direction.

    ## Action Space
    ``Box(-torque_limit, torque_limit, (4,), float32)``: joint torques in N·m, relabelled by
    stance, with the sign conventions of ``Biped5AFC-v0``'s joints (the pinned chain from the
    stance foot up; the stance foot is the passive ankle). Out-of-bounds values are clipped
    (``info["action_clipped"]``); NaN or inf raises ValueError.

    | Num | Action                                  | Physical motor           | Unit |
    |-----|-----------------------------------------|--------------------------|------|
    | 0   | stance knee (stance thigh on its shank) | −(knee of stance leg)    | N·m  |
    | 1   | stance hip (torso on stance thigh)      | −(hip of stance leg)     | N·m  |
    | 2   | swing hip (swing thigh on torso)        | +(hip of swing leg)      | N·m  |
    | 3   | swing knee (swing shank on its thigh)   | +(knee of swing leg)     | N·m  |

    The physical motors ``hip_0, knee_0, hip_1, knee_1`` act on the floor model's joints (thigh
    relative to torso, shank relative to thigh, gait-data convention): the stance leg's two get
    the negated actions, the swing leg's two the actions as they are.

    ## Observation Space
    A ``Dict`` of float64 arrays; every (5,) array is on the paper's axes (stance-relative).

    | Key              | Shape     | Meaning                                                  | Unit   |
    |------------------|-----------|----------------------------------------------------------|--------|
    | theta            | (5,)      | link angles θ from the encoders                          | rad    |
    | theta_dot        | (5,)      | link rates θ̇                                             | rad/s  |
    | theta_ddot_meas  | (5,)      | link angular accelerations from the accelerometer pairs  | rad/s² |
    | theta_ref        | (5,)      | θ̄ from the virtual constraints at the current phase      | rad    |
    | theta_dot_ref    | (5,)      | θ̇̄ = Φ(θ̇_p, B′(s)·ṡ)                                     | rad/s  |
    | theta_ddot_ref   | (5,)      | θ̈̄ = Φ(θ̈_p*, B″(s)·ṡ² + B′(s)·s̈*)                       | rad/s² |
    | accelerometer    | (5, 2, 3) | raw readings [axis, site nearer the link's hinge / far, xyz] | m/s² |
    | current          | (5,)      | motor currents, in action order after a 0 for the ankle  | A      |
    | stance           | (1,)      | the stance leg: 0 or 1                                   | -      |
    | phase            | (1,)      | s, clipped to [0, 1]                                     | -      |
    | time_in_step     | (1,)      | time since the last touchdown (or reset)                 | s      |
    | base_velocity    | (2,)      | hip velocity (ẋ, ż): **privileged** (MuJoCo's qvel)      | m/s    |
    | hip_height       | (1,)      | hip above the ground under it: **privileged** (qpos z − h(x)) | m |
    | foot_contact     | (2,)      | contact switch of the (stance, swing) foot: 0 or 1       | -      |
    | ground_force     | (2,)      | force of the floor on the stance foot (Fx, Fz)           | N      |
    | speed_command    | (1,)      | the speed of the gait the reference follows this step    | m/s    |

    ``current`` has the action's sign convention (the stance leg's currents negated), so
    Km·current is the action torque the motors applied: the AFC loop's measured torque.
    ``foot_contact`` is each foot's contact switch: the foot's ``touch`` sensor (its normal force)
    with hysteresis, closed above 0.1·m·g (31.4 N), open below 0.03·m·g (9.4 N); ``ground_force``
    comes from MuJoCo ``contact`` sensors on the feet. The two **privileged** keys are exact
    simulator state, noise-free even with ``sensor_noise`` (no encoder measures them):
    ``privileged_obs=False`` leaves them out of the observation and its space.
    ``theta_ddot_meas``/``current`` pair with the step just taken, as in v0.

    ## Rewards
    The env's **task** (:class:`biped_env.walking.task.WalkTask`, ``env.unwrapped.task``)
    combines what the simulation core measures after each step, one method per term, in
    Walker2d's form: ``reward = reward_forward + reward_survive + reward_ctrl`` with

    * ``reward_forward = forward_reward_weight · min(ẋ, v*) / v*``: the hip's forward progress
      over the step (ẋ = Δx/dt, m/s) up to the gait's speed v* = 0.774 m/s (``_reward_forward``);
    * ``reward_survive = healthy_reward`` every step the robot has not fallen (0 on the fall;
      ``_reward_survive``);
    * ``reward_ctrl = −ctrl_cost_weight · (1/4) Σⱼ (τⱼ/torque_limitⱼ)²`` (``_reward_ctrl``).

    On a fault (a MuJoCo warning) every term is 0. The terms are in ``info`` and sum to the
    reward. Walking at the gait's speed earns ≈ 2 per step, standing still ≈ 1, a fall ends the
    income. The keyword arguments ``forward_reward_weight``, ``healthy_reward``,
    ``ctrl_cost_weight``, ``fall_height`` and ``fall_pitch`` build the default task; ``task=``
    takes any other (e.g. ``WalkTask(fall_pitch=0.6)`` or a subclass overriding a term), not both.

    ## Starting State
    The gait's fixed point (the orbit's state just after a touchdown), leg 0 in stance, its foot
    on the floor at x = 0, plus uniform noise of ``reset_noise_scale`` (rad on the joint
    angles, rad/s on the joint rates).

    ## Episode End
    ``terminated`` on a fall, the task's termination (``WalkTask.get_termination``, one method per
    fall, the first that holds names it): hip lower than ``fall_height`` (m), torso pitch beyond
    ``fall_pitch`` (rad), or a body other than a foot touching the floor; or on a MuJoCo warning,
    a fault the core handles whatever the task says.
    ``info["termination_reason"]``: "hip_height", "torso_pitch", "body_contact",
    "mujoco_warning". ``truncated`` comes from ``TimeLimit``: ``episode_duration`` = 10 s of simulated time
    when made with ``gymnasium.make``, i.e. ⌈10 s / control_period⌉ steps (10,000 at 1 kHz, 2,000 at
    5 ms; ``biped_env.registration``).

    ## Impacts and Info
    A touchdown is the swing foot in floor contact while moving down, past mid-step (s > 0.5)
    and at least ``min_step_time`` s after the previous one. It swaps the stance leg (and the
    axes, the actions and the reference with it). ``info``: ``time`` (s), ``step_count``
    (touchdowns since reset), ``step_length`` (m) and ``step_duration`` (s) of the last step (0
    before the first), ``touchdown`` (bool, in this step), ``stance``, ``phase``, ``joint_torque``
    (torques applied, action order, N·m), ``disturbance`` (axis torques, N·m), ``torso_force``
    (horizontal push, N), ``action_clipped``, ``unstable``, ``termination_reason``,
    ``reward_forward``, ``reward_survive``, ``reward_ctrl``.

    ## Disturbances
    Any :class:`biped_env.world.disturbances.Disturbance`: the paper's axis pulses
    (``paper_disturbance(amplitude)``, on the stance-relative axes),
    :class:`~biped_env.world.disturbances.TorsoImpulse` (a push of a given impulse, N·s, at a time or at
    a phase of a chosen step), or ``Combined`` ones. Sensor imperfections: ``sensor_noise``.

    ## Arguments
    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | ``render_mode`` | str or None | None | "rgb_array", "depth_array" (offscreen, EGL), "human" |
    | ``params`` | BipedParams | RABBIT | link masses, lengths, inertias, CoMs |
    | ``timestep`` | float | 0.001 | physics timestep, s |
    | ``control_period`` | float or None | None (= timestep) | s; a whole number of timesteps |
    | ``torque_limit`` | float or 4 floats | 150 | joint torque limit = action bounds, N·m |
    | ``current_limit`` | float or None | None | motor current limit, A |
    | ``current_lag`` | float or None | None | first-order current-loop time constant, s (None: the motors') |
    | ``actuators`` | ActuatorParams or str | "rabbit" | motors and gearboxes, ``biped_env.model.actuators`` |
    | ``disturbance`` | Disturbance or None | None | the env keeps a copy |
    | ``sensor_noise`` | SensorConfig, dict or None | None | see ``biped_env.sim.sensors`` |
    | ``task`` | task or None | None | reward and falls (None: ``WalkTask`` of the weights and limits here) |
    | ``forward_reward_weight`` | float | 1.0 | weight of reward_forward |
    | ``healthy_reward`` | float | 1.0 | reward per step alive |
    | ``ctrl_cost_weight`` | float | 0.1 | weight of reward_ctrl |
    | ``reset_noise_scale`` | float | 0.0 | rad, rad/s |
    | ``min_step_time`` | float | 0.15 | s between accepted touchdowns |
    | ``fall_height`` | float | 0.55 | m |
    | ``fall_pitch`` | float | 1.0 | rad |
    | ``xml_file`` | path or None | None | a walking scene MJCF with the same named elements |
    | ``gait`` | None, m/s, path or Gait | None | None: the shipped gait; m/s: the library's (docs/gaits.md) |
    | ``speed_command`` | callable, list or None | None | t ↦ m/s or (time s, m/s) pairs (docs/gaits.md) |
    | ``terrain`` | Terrain or None | None (flat) | the ground (``biped_env.terrain``; see Terrain) |
    | ``privileged_obs`` | bool | True | False: no ``base_velocity``, ``hip_height`` in the observation |
    | ``foot_pad`` | FootPad, str or None | "switch" | chatter-free; "rigid" (None): chatters; "compliant" |
    | ``width``, ``height`` | int | 640, 480 | render size, px |
    | ``camera`` | str or int | "track" | "track" follows the hip; "side" is fixed |
    | ``render_fast`` | bool | False | shadows, reflections, skybox off |

    ``gait`` also takes a gait JSON's path or a :class:`~biped_env.world.gait.Gait`; a speed picks
    the flat-ground library gait of that speed or blends its two neighbours; a slope gait (the
    library's ±2°, ±4°) walks its real slope: give it ``terrain=Slope(degrees)``.
    ``speed_command``: at each touchdown the next step's gait moves through the library toward the
    command, by ≤ 0.05 m/s per step (:mod:`biped_env.gaits.command`); give ``gait`` or
    ``speed_command``, not both. The task's target speed is the first gait's. A command of 0 m/s
    stops: one optimised stop step from the 0.5 m/s gait into double support, then the pose held.

    ## Terrain
    ``terrain=`` takes ``biped_env.terrain``'s ``Flat()``, ``Slope(degrees)`` (uphill positive),
    ``Steps(heights, at)`` (m), ``Rough(amplitude, wavelength)`` (m; a heightfield redrawn at each
    reset from the env's seeded generator) or a sum of them, built as real MuJoCo geometry; the env
    keeps its own copy. ``hip_height`` (the observation and the task's fall test) is the hip above
    the ground under it, z − h(x); the feet's contact sensors count contacts with any ground geom,
    so a body contact fall is any other contact with the floor or the terrain. Where the ground
    behind the start is higher than at x = 0 (downhill), the start pose is lifted until the
    trailing foot is clear (``sim.start_lift``, m). Anything but a Terrain raises TypeError naming
    ``terrain``, before a model is built. A slope gait (``slope_deg`` ≠ 0) on a terrain of another
    slope warns (``biped_env.walking.core.check_gait_slope``).

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 1000}
    _reset_done = False  # step() before the first reset() raises ResetNeeded (as gymnasium.make's envs do)

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        params: BipedParams = RABBIT,
        timestep: float = 0.001,
        control_period: float | None = None,
        torque_limit: float | Sequence[float] = DEFAULT_WALK_TORQUE_LIMIT,
        current_limit: float | None = None,
        current_lag: float | None = None,
        actuators: ActuatorParams | str = "rabbit",
        disturbance: Disturbance | None = None,
        sensor_noise: SensorConfig | Mapping[str, float] | None = None,
        task: WalkTask | None = None,
        forward_reward_weight: float = UNSET,
        healthy_reward: float = UNSET,
        ctrl_cost_weight: float = UNSET,
        reset_noise_scale: float = 0.0,
        min_step_time: float = DEFAULT_MIN_STEP_TIME,
        fall_height: float = UNSET,
        fall_pitch: float = UNSET,
        xml_file: str | os.PathLike | None = None,
        gait: Any = None,
        speed_command: Any = None,
        terrain: Terrain | None = None,
        privileged_obs: bool = True,
        foot_pad: FootPad | str | None = "switch",
        width: int = 640,
        height: int = 480,
        camera: str | int = "track",
        render_fast: bool = False,
    ) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        self.privileged_obs = check_privileged_obs(privileged_obs)
        config = make_walk_config(
            params=params, timestep=timestep, control_period=control_period, torque_limit=torque_limit,
            current_limit=current_limit, current_lag=current_lag, actuators=actuators,
            sensor_noise=sensor_noise, reset_noise_scale=reset_noise_scale,
            min_step_time=min_step_time, xml_file=xml_file, gait=gait, speed_command=speed_command,
            terrain=terrain, foot_pad=foot_pad,
        )
        self.task = task_from_kwargs(task, WalkTask, {
            "forward_reward_weight": forward_reward_weight, "healthy_reward": healthy_reward,
            "ctrl_cost_weight": ctrl_cost_weight, "fall_height": fall_height, "fall_pitch": fall_pitch})
        if isinstance(disturbance, str):
            raise ValueError("disturbance: the walking env has no default disturbance; pass a "
                             "Disturbance (e.g. biped_env.disturbances.paper_disturbance(10.0)) or None")
        self._render_settings = RenderSettings(width, height, camera, render_fast)
        self.sim = WalkSim(config, [copy.deepcopy(as_disturbance(disturbance))])
        self.model, self.index, self.data = self.sim.model, self.sim.index, self.sim.datas[0]
        self.frame_skip, self.dt = self.sim.frame_skip, self.sim.dt
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self._renderer: OffscreenRenderer | None = None
        self._viewer = None
        if render_mode is not None:
            OffscreenRenderer(self.model, self._render_settings)
        with np.errstate(over="ignore"):
            limit32 = self.sim.torque_limit.astype(np.float32)
        self.action_space = spaces.Box(-limit32, limit32, shape=limit32.shape, dtype=np.float32)
        self.observation_space = walk_observation_space(self.privileged_obs)
        self.plant = publish_walk_plant(self.sim)
        self.gait = self.sim.gait

    @property
    def disturbance(self) -> Disturbance | None:
        """The disturbance this env applies (None = off)."""
        return self.sim.disturbances[0]

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start at the gait's fixed point (plus ``reset_noise_scale`` noise), t = 0.

        ``options={"qvel_scale": f}`` starts with the fixed point's velocity times f (a
        perturbed start, as the Poincaré-map measurement uses)."""
        super().reset(seed=seed)
        scale = 1.0
        if options and "qvel_scale" in options:
            scale = options["qvel_scale"]
            if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0.0 < scale < 10.0:
                raise ValueError(f"options['qvel_scale'] must be a number in (0, 10), got {scale!r}")
        self.sim.reset(0, self.np_random, qvel_scale=float(scale))
        self._reset_done = True
        return self._observation(), {"time": self.data.time, "stance": 0,
                                     "phase": self.sim.copies[0].phase, "step_count": 0}

    def step(self, action):
        """Apply the four joint torques ``action`` (N·m, stance-relative) for one control period."""
        if not self._reset_done:
            raise ResetNeeded("Cannot call step() before reset(): call env.reset() first")
        sim = self.sim
        stepped = sim.step_one(action, self.np_random)
        if self.render_mode == "human":
            self.render()
        f, n = sim.state_rows[0]
        state, flags = f.tolist(), n.tolist()  # the copy's state as Python numbers, read once
        if stepped:
            reward, terms, terminated = step_task(self.task, sim, state)
        else:  # after the fall: the last observation, no reward
            reward, terms, terminated = 0.0, dict.fromkeys(self.task.reward_terms, 0.0), True
        return self._observation(), reward, terminated, False, self._info(state, flags, terms)

    def _info(self, state: list[float], flags: list[int], terms: dict[str, float]) -> dict[str, Any]:
        """The step info from the copy's float and int state (``sim.state_rows[0]`` as lists) and
        the task's reward terms."""
        sim = self.sim
        return {
            "time": self.data.time if not sim.n_diverged else sim.time_of(0),
            "step_count": flags[wk.STEP_COUNT],
            "step_length": state[wk.STEP_LENGTH],
            "step_duration": state[wk.STEP_DURATION],
            "touchdown": flags[wk.TOUCHDOWN] != 0,
            "stance": flags[wk.STANCE],
            "phase": state[wk.PHASE],
            "joint_torque": sim.torque_rows[0].copy(),
            "disturbance": sim.dist[0].copy(),
            "torso_force": state[wk.PUSH],
            "action_clipped": flags[wk.CLIPPED] != 0,
            "unstable": sim.n_diverged != 0,  # N = 1: the one copy has diverged
            "termination_reason": sim.reasons[0],
            **terms,
        }

    def _observation(self) -> dict[str, np.ndarray]:
        """A fresh array each call, cut into the keys (literal slices of WALK_OBS_LAYOUT, the
        fastest way in CPython; tests/test_walk.py checks them against WALK_OBS_SLICES), less
        the privileged keys with ``privileged_obs=False``."""
        obs = self._full_observation()
        if not self.privileged_obs:
            for key in PRIVILEGED_KEYS:
                del obs[key]
        return obs

    def _full_observation(self) -> dict[str, np.ndarray]:
        flat = self.sim.obs_rows[0].copy()
        return {
            "theta": flat[0:5],
            "theta_dot": flat[5:10],
            "theta_ddot_meas": flat[10:15],
            "theta_ref": flat[15:20],
            "theta_dot_ref": flat[20:25],
            "theta_ddot_ref": flat[25:30],
            "accelerometer": flat[30:60].reshape((5, 2, 3)),
            "current": flat[60:65],
            "stance": flat[65:66],
            "phase": flat[66:67],
            "time_in_step": flat[67:68],
            "base_velocity": flat[68:70],
            "hip_height": flat[70:71],
            "foot_contact": flat[71:73],
            "ground_force": flat[73:75],
            "speed_command": flat[75:76],
        }

    # ------------------------------------------------------------------ ground truth helpers
    @property
    def time(self) -> float:
        return float(self.data.time)

    def foot_positions(self) -> np.ndarray:
        """World (x, z) of the two foot spheres' centres (legs 0, 1), m."""
        return self.sim.foot_positions(0)
