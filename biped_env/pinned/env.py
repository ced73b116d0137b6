"""The Gymnasium environment ``Biped5AFC-v0``: one biped (the simulation core with N = 1)."""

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
from biped_env.model.foot import DEFAULT_FOOT, FootParams
from biped_env.model.params import RABBIT, BipedParams
from biped_env.model.plant import PlantConstants
from biped_env.pinned.core import BipedSim
from biped_env.pinned.task import PinnedTask
from biped_env.rendering import OffscreenRenderer, RenderSettings
from biped_env.sim import (
    DEFAULT_TORQUE_LIMIT,
    OBS_LAYOUT,
    PAPER_DISTURBANCE,
    as_disturbance,
    make_sim_config,
)
from biped_env.sim.sensors import SensorConfig
from biped_env.sim.task import UNSET, task_from_kwargs
from biped_env.world.disturbances import Disturbance
from biped_env.world.references import Reference

__all__ = ["Biped5AFCEnv", "OBS_LAYOUT", "PAPER_DISTURBANCE", "DEFAULT_TORQUE_LIMIT", "REWARD_KWARGS",
           "observation_space", "publish_plant"]

# The env's keyword arguments that build its default task (biped_env.pinned.task.PinnedTask).
REWARD_KWARGS = ("ctrl_cost_weight", "healthy_reward", "fall_penalty", "theta_limit")


def observation_space() -> spaces.Dict:
    """The Dict observation space of one biped (float64 Boxes, unbounded)."""
    return spaces.Dict({key: spaces.Box(-np.inf, np.inf, shape=shape, dtype=np.float64)
                        for key, (shape, _) in OBS_LAYOUT.items()})


def publish_plant(sim: BipedSim, params: BipedParams) -> PlantConstants:
    """What a controller may know, read off the compiled model."""
    a = sim.index.axis_from_joint
    return PlantConstants(
        dt=sim.dt,
        axis_names=AXIS_NAMES,
        joint_names=JOINT_NAMES,
        axis_from_joint=a.copy(),
        joint_from_axis_torque=a.T.copy(),
        actuated_joints=sim.index.actuated_joints,
        inertia_diag=sim.link_inertia_diag(),
        motor_constant=sim.index.motor_constant.copy(),
        torque_limit=sim.torque_limit.copy(),
        params=params,
        gravity=sim.gravity(),
        armature=sim.index.armature.copy(),
    )


class Biped5AFCEnv(SimEnvMixin, gym.Env):
    r"""
    ## Description
    The planar 5-link biped of "Active Force Control of a 5-Link Biped Robot" in single-leg
    support: the stance foot is pinned to the ground, the stance leg (shank, thigh), the torso and
    the swing leg (thigh, shank) are five rigid links joined by five motor-driven hinges (ankle,
    stance knee, stance hip, swing hip, swing knee), all turning about the same axis. Parameters
    are RABBIT's (``biped_env/model/params.py``). The task is the paper's experiment (section 4): hold
    the links at a step reference θ̄ against pulsed disturbance torques.

    The paper's axes θ1…θ5 are the **absolute angles of the links from the vertical** (rad),
    positive about the hinge axis +y, i.e. a link pointing up (stance shank, stance thigh, torso)
    leans forward (+x) and a link hanging down (swing thigh, swing shank) swings backward. With
    joint angles q (child relative to parent), θ = A·q with the constant matrix A published as
    ``env.unwrapped.plant.axis_from_joint``; generalized torques T on θ are applied to the joints
    as u = Aᵀ·T.

    Each hinge has a DC motor, a MuJoCo actuator whose control is the torque command τ (the
    action), whose gain 1/(N·Km) turns it into the motor current I = τ/(N·Km) (A: the actuator
    force, read by the current sensor) and whose gear N·Km turns the current into the joint
    torque N·Km·I (eq. 9). By default (``actuators="paper"``) these are the paper's direct
    drives, N = 1 and Km = 0.263 N·m/A, without limits. ``actuators="rabbit"`` gives geared
    motors (N = 50, reflected rotor inertia 0.83 kg·m², current limits, gearbox friction, a
    current-loop lag; ``biped_env.model.actuators``, ``assets/README.md``); the action bounds are then
    the motors' torque limit N·Km·peak current where it is below ``torque_limit``. Optional: a
    current limit and a first-order current-loop lag.

    ## Action Space
    ``Box(-torque_limit, torque_limit, (5,), float32)``: joint torques in N·m (4 elements, without
    the ankle, when ``actuated_ankle=False``). Values are used in float64. Out-of-bounds actions
    are clipped to the motor limit (``info["action_clipped"]``); NaN or inf raises ValueError
    and leaves the simulation untouched.

    | Num | Action                          | Min           | Max          | XML name    | Unit |
    |-----|---------------------------------|---------------|--------------|-------------|------|
    | 0   | ankle torque (shank on foot)    | -torque_limit | torque_limit | ankle       | N·m  |
    | 1   | stance knee (thigh on shank)    | -torque_limit | torque_limit | stance_knee | N·m  |
    | 2   | stance hip (torso on thigh)     | -torque_limit | torque_limit | stance_hip  | N·m  |
    | 3   | swing hip (swing thigh on torso)| -torque_limit | torque_limit | swing_hip   | N·m  |
    | 4   | swing knee (shank on thigh)     | -torque_limit | torque_limit | swing_knee  | N·m  |

    The default ``torque_limit`` (1e4 N·m) does not saturate the paper's experiment.

    ## Observation Space
    A ``Dict`` of float64 arrays. Every (5,) array is in the paper's axis order, link 1 to 5
    (stance shank, stance thigh, torso, swing thigh, swing shank).

    | Key              | Shape     | Meaning                                          | Unit    | Sensor |
    |------------------|-----------|--------------------------------------------------|---------|--------|
    | theta            | (5,)      | link angles θ from the encoders                  | rad     | encoder |
    | theta_dot        | (5,)      | link rates θ̇                                     | rad/s   | encoder |
    | theta_ddot_meas  | (5,)      | link angular accelerations from accelerometers   | rad/s²  | derived |
    | current          | (5,)      | measured motor currents (0 for a passive ankle)  | A       | current |
    | theta_ref        | (5,)      | reference θ̄(t)                                   | rad     | — |
    | theta_dot_ref    | (5,)      | reference θ̇̄(t)                                  | rad/s   | — |
    | theta_ddot_ref   | (5,)      | reference θ̈̄(t)                                  | rad/s²  | — |
    | accelerometer    | (5, 2, 3) | raw readings: [link, proximal/distal, xyz]        | m/s²    | accel. |

    All bounds are ±inf. The accelerometers are MuJoCo ``accelerometer`` sensors, two per link on
    its axis (at 10 % and 90 % of its length, XML names ``<link>_accel_proximal|distal``), reading
    proper acceleration (gravity included) in the link frame. The link's angular acceleration is
    the difference of their x (tangential) readings over their signed spacing; gravity and the
    link's translation cancel. ``theta_ddot_meas`` and ``current`` belong to the control step just
    taken (they pair with the torque applied in it), so a controller using them has the one sample
    of delay of a real AFC loop. ``theta``/``theta_dot`` are at the end of the step. At reset the
    sensors read the home pose under zero current. A flat ``Box`` for RL libraries:
    :class:`biped_env.wrappers.FlattenObservation` (order of the table above).

    ## Rewards
    The env's **task** (:class:`biped_env.pinned.task.PinnedTask`, ``env.unwrapped.task``)
    combines what the simulation core measures after each step, one method per term:
    ``reward = (reward_tracking + reward_ctrl) + reward_survive`` (Walker2d-style; a term of
    weight 0 is left out of the sum) with

    * ``reward_survive = healthy_reward`` (1.0) for a step that ends with the biped up, and
      ``−fall_penalty`` (0 by default) for the step that ends the episode (``terminated``: the
      task's termination or a fault) (``_reward_survive``);
    * ``reward_tracking = −(1/5)·Σᵢ |θ̄ᵢ − θᵢ|`` (rad; true angles, not the noisy encoders), so the
      episode mean of −reward_tracking is the paper's average tracking error ATE (use it, not
      the reward, for the ATE) (``_reward_tracking``);
    * ``reward_ctrl = −ctrl_cost_weight·(1/n)·Σⱼ (τⱼ/torque_limitⱼ)²`` (0 by default;
      ``_reward_ctrl``).

    On a fault (a MuJoCo warning, a non-finite observation) the tracking and control terms are 0.
    The three terms are in ``info`` and sum to the reward. The keyword arguments
    ``ctrl_cost_weight``, ``healthy_reward``, ``fall_penalty`` and ``theta_limit`` build the
    default task; ``task=`` takes any other (e.g. ``PinnedTask(fall_penalty=10.0)`` or a
    subclass overriding a term), not both. The survival bonus makes holding the
    pose worth more than falling: a step up is worth ``healthy_reward`` minus its tracking error,
    positive while the mean error is below 1 rad, and a fall ends that income. Over the paper's
    2 s: PD earns about 1966, AFC-CA about 1981 (2000 steps, minus their ATE × 2000), zero torque
    (falls after 0.37 s) about 243, and slamming the motors to the limit (falls in ten steps)
    about 5 (``tests/test_reward.py``). ``healthy_reward=0`` gives the tracking-only reward of the
    first version.

    ## Reference
    ``reference=`` sets θ̄(t), with its exact θ̇̄ and θ̈̄ in the observation: the paper's step
    (default), a 5-sequence (a step to that target), ``biped_env.world.references.MinimumJerk(target,
    duration)`` (a smooth quintic move from the home pose with zero rate and acceleration at both
    ends: no torque kick at t = 0), ``SinusoidReference``, or any callable t → (θ̄, θ̇̄, θ̈̄).

    ## Starting State
    The home pose θ = 0 (every link vertical), at rest, plus uniform noise of
    ``reset_noise_scale`` rad (0 by default) on the joint angles. t = 0.

    ## Episode End
    ``terminated`` by the task's termination (``PinnedTask.get_termination``: a link further than
    ``theta_limit`` rad from the vertical, "theta_limit"), or by a fault of the simulation, which
    the core handles whatever the task says: a non-finite state or a MuJoCo warning (e.g. an
    instability; MuJoCo then resets its data itself), or a non-finite observation (from a user
    reference). Then
    ``info["unstable"]`` is True, ``info["termination_reason"]`` says why ("mujoco_warning",
    "theta_limit", "nonfinite_observation"), and the returned observation is the last valid one
    (for "nonfinite_observation": the offending one, with reward 0). ``truncated`` comes from ``TimeLimit``:
    ``episode_duration`` = 2.0 s of simulated time when made with ``gymnasium.make``, i.e.
    ⌈2.0 s / control_period⌉ steps (2000 at 1 kHz, 200 at 10 ms; ``biped_env.registration``).

    ## Info
    ``time`` (s), ``disturbance`` (torques on the axes applied during the step, N·m; a torso push
    as its equivalent axis torques), ``joint_torque`` (torque the motors applied, N·m, per joint),
    ``tracking_error`` (θ̄ − θ, rad), ``unstable`` (bool), ``termination_reason`` (str or None),
    ``action_clipped`` (bool), ``mujoco_warnings`` (count of MuJoCo warnings this episode),
    ``reward_survive``, ``reward_tracking``, ``reward_ctrl``. The stance foot that the pin stands in for
    (``foot=``, :mod:`biped_env.model.foot`; default heel 0.09 m, toe 0.15 m, ankle 0.03 m above the
    sole, μ = 0.8): ``ground_force`` ((Fx, Fz), N, the ground's force on the foot during the
    step, from MuJoCo's ankle force/torque sensors), ``cop`` (centre of pressure, m ahead of the
    ankle; inf when Fz ≤ 0), ``foot_tipping`` (CoP outside the sole, or Fz ≤ 0) and
    ``foot_slipping`` (|Fx| > μ·Fz). They cost ≈ 1.5 µs per step; ``foot=None`` leaves them out.

    ## Arguments
    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | ``render_mode`` | str or None | None | "rgb_array", "depth_array" (offscreen, EGL), "human" |
    | ``params`` | BipedParams | RABBIT | link masses, lengths, inertias, CoMs |
    | ``timestep`` | float | 0.001 | physics timestep, s |
    | ``control_period`` | float or None | None (= timestep) | s; a whole number of timesteps |
    | ``torque_limit`` | float or 5 floats | 1e4 | motor torque limit = action bounds, N·m |
    | ``current_limit`` | float or None | None | motor current limit, A |
    | ``current_lag`` | float or None | None | first-order current-loop time constant, s |
    | ``actuated_ankle`` | bool | True | False: passive ankle, 4 actions |
    | ``reference`` | Reference, 5 floats or None | paper step | θ̄(t); 5 floats: a step target |
    | ``disturbance`` | Disturbance or None | paper pulses | ``None``: off; the env keeps a copy |
    | ``sensor_noise`` | SensorConfig, dict or None | None | sensor imperfections, ``biped_env.sim.sensors`` |
    | ``task`` | task or None | None | reward and termination (None: ``PinnedTask`` of the four below) |
    | ``ctrl_cost_weight`` | float | 0.0 | weight of reward_ctrl |
    | ``healthy_reward`` | float ≥ 0 | 1.0 | reward per step that ends with the biped up |
    | ``fall_penalty`` | float ≥ 0 | 0.0 | subtracted on the step that ends the episode |
    | ``theta_limit`` | float | π/2 | rad, see Episode End |
    | ``reset_noise_scale`` | float | 0.0 | rad |
    | ``xml_file`` | path or None | None | a scene MJCF with the same named elements |
    | ``foot`` | FootParams or None | FootParams() | stance foot for the ground-reaction info |
    | ``actuators`` | ActuatorParams, str | "paper" | motors ("rabbit"): ``biped_env.model.actuators`` |
    | ``width``, ``height`` | int | 640, 480 | render size, px |
    | ``camera`` | str or int | "side" | render camera |
    | ``render_fast`` | bool | False | shadows, reflections, skybox off |

    ## Version History
    * v0: initial version; before the first release the default reward gained the survival
      term ``reward_survive`` (``healthy_reward`` = 1, ``fall_penalty`` = 0): with the
      tracking term alone every reward was negative and the fastest fall scored best. The ATE
      is −mean(``info["reward_tracking"]``), as before.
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
        torque_limit: float | Sequence[float] = DEFAULT_TORQUE_LIMIT,
        current_limit: float | None = None,
        current_lag: float | None = None,
        actuated_ankle: bool = True,
        reference: Reference | Sequence[float] | None = None,
        disturbance: Disturbance | str | None = PAPER_DISTURBANCE,
        sensor_noise: SensorConfig | Mapping[str, float] | None = None,
        task: PinnedTask | None = None,
        ctrl_cost_weight: float = UNSET,
        healthy_reward: float = UNSET,
        fall_penalty: float = UNSET,
        theta_limit: float = UNSET,
        reset_noise_scale: float = 0.0,
        xml_file: str | os.PathLike | None = None,
        actuators: ActuatorParams | str | None = None,
        foot: FootParams | bool | None = DEFAULT_FOOT,
        width: int = 640,
        height: int = 480,
        camera: str | int = "side",
        render_fast: bool = False,
    ) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        config = make_sim_config(
            params=params, timestep=timestep, control_period=control_period,
            torque_limit=torque_limit, current_limit=current_limit, current_lag=current_lag,
            actuated_ankle=actuated_ankle, reference=reference, sensor_noise=sensor_noise,
            reset_noise_scale=reset_noise_scale, xml_file=xml_file, actuators=actuators,
            foot=foot,
        )
        self.task = task_from_kwargs(task, PinnedTask, {
            "ctrl_cost_weight": ctrl_cost_weight, "healthy_reward": healthy_reward,
            "fall_penalty": fall_penalty, "theta_limit": theta_limit})
        self._render_settings = RenderSettings(width, height, camera, render_fast)
        # The env owns a copy of the disturbance: a stateful one (BandLimitedNoise) shared by two
        # envs, as gymnasium.make/SyncVectorEnv kwargs share it, would couple their random streams.
        self.sim = BipedSim(config, [copy.deepcopy(as_disturbance(disturbance))])
        self.model, self.index, self.data = self.sim.model, self.sim.index, self.sim.datas[0]
        self.frame_skip, self.dt = self.sim.frame_skip, self.sim.dt
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self._renderer: OffscreenRenderer | None = None
        self._viewer = None
        if render_mode is not None:  # validate the camera now, create the GL context later
            OffscreenRenderer(self.model, self._render_settings)

        with np.errstate(over="ignore"):  # a limit beyond float32's range is an inf bound
            limit32 = self.sim.torque_limit.astype(np.float32)
        self.action_space = spaces.Box(-limit32, limit32, shape=limit32.shape, dtype=np.float32)
        self.observation_space = observation_space()
        self.plant = publish_plant(self.sim, params)
        self._foot = self.sim.config.foot

    @property
    def disturbance(self) -> Disturbance | None:
        """The disturbance this env applies (None = off)."""
        return self.sim.disturbances[0]

    @property
    def sensor_config(self) -> SensorConfig:
        return self.sim.config.sensor

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode at the home pose (plus ``reset_noise_scale`` noise), t = 0."""
        super().reset(seed=seed)
        self.sim.reset(0, self.np_random)
        self._reset_done = True
        info = {"time": self.data.time, "tracking_error": self.sim.err[0].copy(),
                "unstable": bool(self.sim.diverged[0])}
        return self._observation(), info

    def step(self, action):
        """Apply joint torques ``action`` (N·m) for one control period."""
        if not self._reset_done:
            raise ResetNeeded("Cannot call step() before reset(): call env.reset() first")
        sim = self.sim
        actions = sim.check_actions(action)
        clipped = sim.step_one(actions, self.np_random)
        if clipped is None:  # after the episode's end: the last valid observation, no reward
            reward, terms, terminated, clipped = 0.0, dict.fromkeys(self.task.reward_terms, 0.0), True, False
        else:
            reward, terms, terminated = step_task(self.task, sim)
        info = self._info(clipped, terms)
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, False, info

    def _info(self, clipped: bool, terms: dict[str, float]) -> dict[str, Any]:
        sim = self.sim
        info = {
            "time": sim.time_of(0) if sim.n_diverged else self.data.time,
            "disturbance": sim.dist[0].copy(),
            "joint_torque": sim.applied_torque(0),
            "tracking_error": sim.err[0].copy(),
            "unstable": bool(sim.diverged[0]),
            "termination_reason": sim.reasons[0],
            "action_clipped": clipped,
            "mujoco_warnings": (int(self.data.warning.number.sum())
                                if sim.reasons[0] == "mujoco_warning" else 0),
            **terms,
        }
        if self._foot is not None:  # the stance foot's ground reaction (biped_env.model.foot)
            force, info["cop"], info["foot_tipping"], info["foot_slipping"] = \
                sim.ground_reaction_one(self._foot)
            info["ground_force"] = np.array(force)
        return info

    def _observation(self) -> dict[str, np.ndarray]:
        """A fresh copy each call (no memory shared between calls), cut into the keys.

        Literal slices of OBS_LAYOUT (the fastest way in CPython; tests/test_env.py checks them
        against OBS_SLICES)."""
        flat = self.sim.obs[0].copy()
        return {
            "theta": flat[0:5],
            "theta_dot": flat[5:10],
            "theta_ddot_meas": flat[10:15],
            "theta_ref": flat[15:20],
            "theta_dot_ref": flat[20:25],
            "theta_ddot_ref": flat[25:30],
            "accelerometer": flat[30:60].reshape((5, 2, 3)),
            "current": flat[60:65],
        }

    # ------------------------------------------------------------------ ground truth helpers
    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    def true_theta_ddot(self) -> np.ndarray:
        """MuJoCo's link angular accelerations θ̈ = A·q̈ of the last step (rad/s²); for tests."""
        return self.sim.true_theta_ddot(0)

    def true_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free θ (rad) and θ̇ (rad/s)."""
        return self.sim.true_state(0)
