"""The Gymnasium environment ``Biped5AFC-v0``."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from biped_env.disturbances import Disturbance, paper_disturbance
from biped_env.model import AXIS_NAMES, JOINT_NAMES, ModelConfig, load_model
from biped_env.params import GRAVITY, RABBIT, BipedParams
from biped_env.plant import PlantConstants
from biped_env.references import Reference, as_reference
from biped_env.rendering import OffscreenRenderer, RenderSettings
from biped_env.sensors import SensorChain, SensorConfig

__all__ = ["Biped5AFCEnv", "OBS_LAYOUT", "PAPER_DISTURBANCE", "DEFAULT_TORQUE_LIMIT"]

# Default motor torque limit (N·m) = the action bounds. The paper's experiment asks for up to
# ≈2.3 kN·m at the ankle at t = 0 (Kp·0.385 rad through diag(H) and Aᵀ); this limit leaves it
# unsaturated (tests/test_env.py checks that). A realistic limit is the ``torque_limit`` kwarg.
DEFAULT_TORQUE_LIMIT = 1.0e4
# A link further than this from the vertical (rad) ends the episode as "left the sane range".
DEFAULT_THETA_LIMIT = math.pi / 2

# Sentinel: the paper's disturbance (a fresh one per env). ``disturbance=None`` turns it off.
PAPER_DISTURBANCE = "paper"

# Observation keys → (shape, unit); in this order they make up the flat observation buffer.
OBS_LAYOUT: dict[str, tuple[tuple[int, ...], str]] = {
    "theta": ((5,), "rad"),
    "theta_dot": ((5,), "rad/s"),
    "theta_ddot_meas": ((5,), "rad/s²"),
    "current": ((5,), "A"),
    "theta_ref": ((5,), "rad"),
    "theta_dot_ref": ((5,), "rad/s"),
    "theta_ddot_ref": ((5,), "rad/s²"),
    "accelerometer": ((5, 2, 3), "m/s²"),
}


def _slices() -> dict[str, tuple[slice, tuple[int, ...]]]:
    out, start = {}, 0
    for key, (shape, _) in OBS_LAYOUT.items():
        size = int(np.prod(shape))
        out[key] = (slice(start, start + size), shape)
        start += size
    return out


_OBS_SLICES = _slices()
OBS_SIZE = sum(int(np.prod(shape)) for shape, _ in OBS_LAYOUT.values())
# Attributes that are views into MjData (or built on them): rebuilt after copy/unpickle.
_VIEW_ATTRS = ("_qpos", "_qvel", "_qacc", "_ctrl", "_qfrc_applied", "_xfrc_torso",
               "_accel_raw", "_current_raw", "_qfrc_actuator", "_warnings")


def _as_limit(value: float | Sequence[float], n: int) -> np.ndarray:
    try:
        limit = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)).copy()
    except (TypeError, ValueError) as err:
        raise ValueError(f"torque_limit must be a positive number or {n} of them, got {value!r}") from err
    if not np.all(np.isfinite(limit)) or np.any(limit <= 0):
        raise ValueError(f"torque_limit must be positive and finite, got {value!r}")
    return limit


class Biped5AFCEnv(gym.Env):
    r"""
    ## Description
    The planar 5-link biped of "Active Force Control of a 5-Link Biped Robot" in single-leg
    support: the stance foot is pinned to the ground, the stance leg (shank, thigh), the torso and
    the swing leg (thigh, shank) are five rigid links joined by five motor-driven hinges (ankle,
    stance knee, stance hip, swing hip, swing knee), all turning about the same axis. Parameters
    are RABBIT's (``biped_env/params.py``). The task is the paper's experiment (section 4): hold
    the links at a step reference θ̄ against pulsed disturbance torques.

    The paper's axes θ1…θ5 are the **absolute angles of the links from the vertical** (rad),
    positive about the hinge axis +y, i.e. a link pointing up (stance shank, stance thigh, torso)
    leans forward (+x) and a link hanging down (swing thigh, swing shank) swings backward. With
    joint angles q (child relative to parent), θ = A·q with the constant matrix A published as
    ``env.unwrapped.plant.axis_from_joint``; generalized torques T on θ are applied to the joints
    as u = Aᵀ·T.

    Each hinge has a DC motor: the MuJoCo actuator's control is the armature current I (A) and
    its gear is the motor constant Km = 0.263 N·m/A, so the joint torque is Km·I. The action is
    the joint torque; the env commands I = τ/Km.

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
    ``reward = reward_tracking + reward_ctrl`` with

    * ``reward_tracking = −(1/5)·Σᵢ |θ̄ᵢ − θᵢ|`` (rad; true angles, not the noisy encoders), so the
      episode mean of −reward_tracking is the paper's average tracking error ATE;
    * ``reward_ctrl = −ctrl_cost_weight·(1/n)·Σⱼ (τⱼ/torque_limitⱼ)²`` (0 by default).

    Both terms are in ``info`` and sum to the reward.

    ## Starting State
    The home pose θ = 0 (every link vertical), at rest, plus uniform noise of
    ``reset_noise_scale`` rad (0 by default) on the joint angles. t = 0.

    ## Episode End
    ``terminated`` when the simulation diverges: a non-finite state, a MuJoCo warning (e.g. an
    instability; MuJoCo then resets its data itself), or a link further than ``theta_limit`` rad
    from the vertical. Then ``info["unstable"]`` is True, ``info["termination_reason"]`` says why,
    and the returned observation is the last valid one. ``truncated`` comes from ``TimeLimit``:
    2000 steps (2.0 s at 1 kHz) when made with ``gymnasium.make``.

    ## Info
    ``time`` (s), ``disturbance`` (torques on the axes applied during the step, N·m; a torso push
    as its equivalent axis torques), ``joint_torque`` (torque the motors applied, N·m, per joint),
    ``tracking_error`` (θ̄ − θ, rad), ``unstable`` (bool), ``termination_reason`` (str or None),
    ``action_clipped`` (bool), ``mujoco_warnings`` (count of MuJoCo warnings this episode),
    ``reward_tracking``, ``reward_ctrl``.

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
    | ``reference`` | Reference, 5 floats or None | paper step | θ̄(t) (a 5-sequence is a step target) |
    | ``disturbance`` | Disturbance or None | paper pulses | ``None`` turns it off |
    | ``sensor_noise`` | SensorConfig, dict or None | None | sensor imperfections, see ``biped_env.sensors`` |
    | ``ctrl_cost_weight`` | float | 0.0 | weight of reward_ctrl |
    | ``theta_limit`` | float | π/2 | rad, see Episode End |
    | ``reset_noise_scale`` | float | 0.0 | rad |
    | ``xml_file`` | path or None | None | a scene MJCF with the same named elements |
    | ``width``, ``height`` | int | 640, 480 | render size, px |
    | ``camera`` | str or int | "side" | render camera |
    | ``render_fast`` | bool | False | shadows, reflections, skybox off |

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 1000}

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
        ctrl_cost_weight: float = 0.0,
        theta_limit: float = DEFAULT_THETA_LIMIT,
        reset_noise_scale: float = 0.0,
        xml_file: str | os.PathLike | None = None,
        width: int = 640,
        height: int = 480,
        camera: str | int = "side",
        render_fast: bool = False,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.model_config = ModelConfig(
            params=params, timestep=timestep, actuated_ankle=actuated_ankle,
            current_limit=current_limit, current_lag=current_lag, xml_file=xml_file,
        )
        self.model, self.index = load_model(self.model_config)
        self.data = mujoco.MjData(self.model)
        self.frame_skip = self._frame_skip(timestep, control_period)
        self.dt = timestep * self.frame_skip
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}

        nu = self.model.nu
        self._torque_limit = _as_limit(torque_limit, nu)
        self._reference = as_reference(reference)
        if disturbance == PAPER_DISTURBANCE:
            disturbance = paper_disturbance()
        if disturbance is not None and not isinstance(disturbance, Disturbance):
            raise TypeError(
                f"disturbance must be a biped_env.disturbances.Disturbance or None, got {disturbance!r}"
            )
        self.disturbance = disturbance
        self.sensor_config = SensorConfig.from_any(sensor_noise)
        self._sensors = SensorChain(self.sensor_config, self.dt, n_accel=30)
        self.ctrl_cost_weight = self._nonneg("ctrl_cost_weight", ctrl_cost_weight)
        self.theta_limit = self._nonneg("theta_limit", theta_limit, strict=True)
        self.reset_noise_scale = self._nonneg("reset_noise_scale", reset_noise_scale)
        self._render_settings = RenderSettings(width, height, camera, render_fast)
        self._renderer: OffscreenRenderer | None = None
        self._viewer = None
        if render_mode is not None:  # validate the camera now, create the context later
            OffscreenRenderer(self.model, self._render_settings)

        limit32 = self._torque_limit.astype(np.float32)
        self.action_space = spaces.Box(-limit32, limit32, shape=(nu,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {key: spaces.Box(-np.inf, np.inf, shape=shape, dtype=np.float64)
             for key, (shape, _) in OBS_LAYOUT.items()}
        )
        self.plant = self._publish(params)
        self._precompute()
        self._bind_views()
        self._reset_state()

    # ------------------------------------------------------------------ construction helpers
    @staticmethod
    def _frame_skip(timestep: float, control_period: float | None) -> int:
        if control_period is None:
            return 1
        if isinstance(control_period, bool) or not isinstance(control_period, (int, float)):
            raise TypeError(f"control_period must be a number, got {type(control_period).__name__}")
        if not math.isfinite(control_period) or control_period <= 0:
            raise ValueError(f"control_period must be positive, got {control_period!r}")
        ratio = control_period / timestep
        skip = int(round(ratio))
        if skip < 1 or abs(ratio - skip) > 1e-9 * max(1.0, ratio):
            raise ValueError(
                f"control_period ({control_period} s) must be a whole number of physics "
                f"timesteps ({timestep} s)"
            )
        return skip

    @staticmethod
    def _nonneg(name: str, value: object, strict: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
            raise TypeError(f"{name} must be a number, got {type(value).__name__}")
        if not math.isfinite(value) or value < 0 or (strict and value == 0):
            kind = "positive" if strict else "non-negative"
            raise ValueError(f"{name} must be {kind} and finite, got {value!r}")
        return float(value)

    def _publish(self, params: BipedParams) -> PlantConstants:
        """Constants a controller may know, read off the compiled model."""
        a = self.index.axis_from_joint
        a_inv = np.linalg.inv(a)
        scratch = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, scratch)
        mass = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, scratch, mass)
        dof = self.index.dof_adr
        link_inertia = a_inv.T @ mass[np.ix_(dof, dof)] @ a_inv  # D = A⁻ᵀ M A⁻¹
        return PlantConstants(
            dt=self.dt,
            axis_names=AXIS_NAMES,
            joint_names=JOINT_NAMES,
            axis_from_joint=a.copy(),
            joint_from_axis_torque=a.T.copy(),
            actuated_joints=self.index.actuated_joints,
            inertia_diag=np.diag(link_inertia).copy(),
            motor_constant=self.index.motor_constant.copy(),
            torque_limit=self._torque_limit.copy(),
            params=params,
            gravity=float(-self.model.opt.gravity[2]) if self.model.opt.gravity[2] else GRAVITY,
        )

    def _precompute(self) -> None:
        """Everything the step needs that does not change."""
        idx = self.index
        self._a = idx.axis_from_joint.copy()
        self._a_t = self._a.T.copy()
        self._a_inv_t = np.linalg.inv(self._a).T.copy()
        self._inv_km = 1.0 / idx.motor_constant
        self._inv_spacing = 1.0 / idx.accel_spacing
        self._actuated = np.array(idx.actuated_joints)
        self._all_actuated = len(idx.actuated_joints) == 5
        self._obs = np.zeros(OBS_SIZE)
        self._views = {key: self._obs[sl].reshape(shape) for key, (sl, shape) in _OBS_SLICES.items()}
        self._accel_flat = self._obs[_OBS_SLICES["accelerometer"][0]]
        self._accel_diff = np.zeros(5)
        self._true_theta = np.zeros(5)
        self._err = np.zeros(5)
        self._u = np.zeros(self.model.nu)
        self._dist = np.zeros(5)
        self._push_qfrc = np.zeros(self.model.nv)
        self._zero_torque = np.zeros(3)
        self._inv_limit_sq = 1.0 / self._torque_limit**2
        self._neg_torque_limit = -self._torque_limit
        self._ref_view = self._views["theta_ref"]
        self._constant_reference = bool(getattr(self._reference, "constant", False))
        self._obs_items = [(key, sl, shape if len(shape) > 1 else None)
                           for key, (sl, shape) in _OBS_SLICES.items()]

    def _bind_views(self) -> None:
        """Array views into MjData, re-made after a copy (views do not survive deepcopy)."""
        d, idx = self.data, self.index
        q0, v0 = idx.qpos_adr[0], idx.dof_adr[0]  # contiguous (checked by load_model)
        self._qpos = d.qpos[q0: q0 + 5]
        self._qvel = d.qvel[v0: v0 + 5]
        self._qacc = d.qacc[v0: v0 + 5]
        self._ctrl = d.ctrl
        self._qfrc_applied = d.qfrc_applied[v0: v0 + 5]
        self._xfrc_torso = d.xfrc_applied[idx.torso_body_id]
        self._accel_raw = d.sensordata[idx.accel_adr: idx.accel_adr + 30]
        self._current_raw = d.sensordata[idx.current_adr: idx.current_adr + self.model.nu]
        self._qfrc_actuator = d.qfrc_actuator[v0: v0 + 5]
        self._warnings = d.warning.number

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for attr in _VIEW_ATTRS:
            state.pop(attr, None)
        state["_viewer"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._views = {key: self._obs[sl].reshape(shape) for key, (sl, shape) in _OBS_SLICES.items()}
        self._accel_flat = self._obs[_OBS_SLICES["accelerometer"][0]]
        self._ref_view = self._views["theta_ref"]
        self._bind_views()

    # ------------------------------------------------------------------ episode
    def _reset_state(self) -> None:
        self._diverged = False
        self._termination_reason: str | None = None
        self._warnings_clean = self._warnings.tobytes()  # zero after mj_resetData
        self._sensors.reset()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode at the home pose (plus ``reset_noise_scale`` noise), t = 0."""
        super().reset(seed=seed)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("home").id)
        if self.reset_noise_scale > 0:
            self._qpos += self.np_random.uniform(-self.reset_noise_scale, self.reset_noise_scale, 5)
        self._bind_views()
        self._reset_state()
        if self.disturbance is not None:
            self.disturbance.reset(self.np_random, self.dt)
        mujoco.mj_forward(self.model, self.data)
        self._views["current"][:] = 0.0
        self._measure(reference=True)
        return self._observation(), self._reset_info()

    def _reset_info(self) -> dict[str, Any]:
        np.subtract(self._views["theta_ref"], self._true_theta, out=self._err)
        return {"time": self.data.time, "tracking_error": self._err.copy(), "unstable": False}

    # ------------------------------------------------------------------ step
    def _check_action(self, action: Any) -> np.ndarray:
        if type(action) is np.ndarray and action.dtype == np.float64:
            a = action
        else:
            try:
                a = np.asarray(action, dtype=np.float64)
            except (TypeError, ValueError) as err:
                raise ValueError(f"action must be numeric, got {action!r}") from err
        if a.shape != self._u.shape:
            raise ValueError(f"action must have shape {self._u.shape}, got {a.shape}")
        # a·a is finite iff every element is finite, unless it overflows: then check properly.
        if not math.isfinite(a.dot(a)) and not np.isfinite(a).all():
            raise ValueError(f"action must be finite (no NaN or inf), got {a}")
        return a

    def step(self, action):
        """Apply joint torques ``action`` (N·m) for one control period."""
        a = self._check_action(action)
        if self._diverged:  # stay terminated until reset; never step a broken state
            return self._observation(), 0.0, True, False, self._terminal_info()
        u = self._u
        np.minimum(a, self._torque_limit, out=u)  # a motor driver saturates
        np.maximum(u, self._neg_torque_limit, out=u)
        clipped = u.tobytes() != a.tobytes()
        np.multiply(u, self._inv_km, out=self._ctrl)  # I_c = τ / Km  (eq. 9)
        if self.disturbance is not None:
            self._apply_disturbance(self.data.time)
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)

        # MuJoCo flags NaN/huge qpos, qvel, qacc as warnings (and resets its data itself).
        if self._warnings.tobytes() != self._warnings_clean:
            return self._diverge("mujoco_warning")
        self._measure()
        obs = self._observation()
        err = self._err
        np.subtract(self._ref_view, self._true_theta, out=err)
        err_list = err.tolist()
        r_track = -sum(map(abs, err_list)) / 5.0
        r_ctrl = (-self.ctrl_cost_weight * float(u.dot(u * self._inv_limit_sq)) / u.size
                  if self.ctrl_cost_weight else 0.0)
        theta = self._true_theta.tolist()
        out_of_range = max(theta) > self.theta_limit or min(theta) < -self.theta_limit
        if out_of_range:
            self._diverged = True
            self._termination_reason = "theta_limit"
        info = {
            "time": self.data.time,
            "disturbance": self._dist.copy(),
            "joint_torque": self._qfrc_actuator.copy(),
            "tracking_error": err.copy(),
            "unstable": out_of_range,
            "termination_reason": self._termination_reason,
            "action_clipped": clipped,
            "mujoco_warnings": 0,
            "reward_tracking": r_track,
            "reward_ctrl": r_ctrl,
        }
        if self.render_mode == "human":
            self.render()
        return obs, r_track + r_ctrl, out_of_range, False, info

    def _diverge(self, reason: str):
        """End the episode: keep the last valid observation, report why."""
        self._diverged = True
        self._termination_reason = reason
        self.data.qfrc_applied[:] = 0.0
        return self._observation(), 0.0, True, False, self._terminal_info()

    def _apply_disturbance(self, t: float) -> None:
        """Set qfrc_applied (and the push) for the coming step; record the axis torques."""
        dist = self.disturbance
        np.copyto(self._dist, dist.axis_torque(t))
        force = dist.torso_force(t)
        if force is not None:
            # The push as equivalent axis torques: generalized joint force Jᵀ·F at the torso CoM
            # (at the current state), mapped to the axes by A⁻ᵀ.
            model, data = self.model, self.data
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            self._push_qfrc[:] = 0.0
            mujoco.mj_applyFT(model, data, force, self._zero_torque,
                              data.xipos[self.index.torso_body_id], self.index.torso_body_id,
                              self._push_qfrc)
            self._dist += self._a_inv_t @ self._push_qfrc[self.index.dof_adr]
        self._a_t.dot(self._dist, out=self._qfrc_applied)  # u = Aᵀ·d

    def _terminal_info(self) -> dict[str, Any]:
        return {
            "time": self.data.time,
            "disturbance": self._dist.copy(),
            "joint_torque": np.zeros(5),
            "tracking_error": self._err.copy(),
            "unstable": True,
            "termination_reason": self._termination_reason,
            "action_clipped": False,
            "mujoco_warnings": int(self._warnings.sum()),
            "reward_tracking": 0.0,
            "reward_ctrl": 0.0,
        }

    # ------------------------------------------------------------------ sensors
    def _measure(self, reference: bool = False) -> None:
        """Fill the observation buffer from the sensors (through preallocated views).

        ``reference``: also write θ̄, θ̇̄, θ̈̄ (always done for a time-varying reference; a constant
        one is written once per episode).
        """
        v = self._views
        self._a.dot(self._qpos, out=self._true_theta)  # θ = A·q
        v["theta"][:] = self._true_theta
        self._a.dot(self._qvel, out=v["theta_dot"])
        accel = self._accel_flat
        accel[:] = self._accel_raw
        current = v["current"]
        if self._all_actuated:
            current[:] = self._current_raw
        else:
            current[self._actuated] = self._current_raw
        if not self._sensors.ideal:
            rng, sensors = self.np_random, self._sensors
            sensors.encoder(v["theta"], v["theta_dot"], rng)
            sensors.accelerometer(accel, rng)
            sensors.current(current, rng)
        # α_k = (a_x,distal − a_x,proximal) / spacing_k  (NOTES.md §3)
        np.subtract(accel[3::6], accel[0::6], out=self._accel_diff)
        np.multiply(self._accel_diff, self._inv_spacing, out=v["theta_ddot_meas"])
        if reference or not self._constant_reference:
            ref, ref_dot, ref_ddot = self._reference(self.data.time)
            v["theta_ref"][:] = ref
            v["theta_dot_ref"][:] = ref_dot
            v["theta_ddot_ref"][:] = ref_ddot

    def _observation(self) -> dict[str, np.ndarray]:
        flat = self._obs.copy()  # one fresh buffer per call: no memory shared between calls
        return {key: flat[sl] if shape is None else flat[sl].reshape(shape)
                for key, sl, shape in self._obs_items}

    # ------------------------------------------------------------------ ground truth helpers
    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    def true_theta_ddot(self) -> np.ndarray:
        """MuJoCo's link angular accelerations θ̈ = A·q̈ of the last step (rad/s²); for tests."""
        return self._a @ self._qacc

    def true_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free θ (rad) and θ̇ (rad/s)."""
        return self._a @ self._qpos, self._a @ self._qvel

    # ------------------------------------------------------------------ rendering
    @property
    def renderer(self) -> OffscreenRenderer:
        """The lazily created offscreen renderer (no GL context until the first render)."""
        if self._renderer is None:
            self._renderer = OffscreenRenderer(self.model, self._render_settings)
        return self._renderer

    def render(self):
        """An RGB (H, W, 3) uint8 image, a depth (H, W) float32 map (m), or a window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to the env")
            return None
        if self.render_mode == "human":
            if self._viewer is None:
                from mujoco import viewer

                self._viewer = viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
            return None
        return self.renderer.render(self.data, depth=self.render_mode == "depth_array")

    def close(self) -> None:
        """Release the GL context and any viewer window."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
