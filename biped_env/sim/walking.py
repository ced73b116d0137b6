"""The floor base's simulation core: N walking bipeds stepped together (``Biped5Walk-v0``).

:class:`WalkSim` is the peer of :class:`biped_env.sim.core.BipedSim` for the floor model
(:mod:`biped_env.floor_model`). It shares the checked settings (:mod:`biped_env.sim.config`),
the action check, the motors (:func:`biped_env.actuators.apply_actuators`), the sensor chain and
the disturbances. Each copy is stepped in its own MjData (like the pinned core's "loop"
backend) and measured with one matrix product per copy (:mod:`biped_env.sim.walk_row`: the
observation row is linear in MjData's readings and a few features computed on Python floats),
the fastest way for one copy. What it adds is what a floor needs:

* **axes relative to the stance leg.** The paper's θ1 … θ5 (stance shank, stance thigh, torso,
  swing thigh, swing shank; absolute angles from the vertical, rad) are read from the physical
  joints through the current stance flag; so are the accelerometers (θ̈) and the currents;
* **actions relabelled the same way**: (stance knee, stance hip, swing hip, swing knee), the
  joints of the pinned chain of ``Biped5AFC-v0`` with a passive ankle (knee = thigh on shank,
  hip = torso on thigh for the stance leg; hip = thigh on torso, knee = shank on thigh for the
  swing leg), N·m. The stance leg's physical motors get the negated torques (its hinges are
  defined from the torso down, the chain's from the foot up);
* **the reference from the virtual constraints** at the current phase (:mod:`biped_env.gait`);
* **touchdown**: the swing foot in contact, moving down, past mid-step (s > 0.5) and at least
  ``min_step_time`` after the last touchdown swaps the stance flag, i.e. the roles and the axes
  (θ⁺ = (θ5, θ4, θ3, θ2, θ1)⁻), and records the step's length and duration;
* **falls**: hip below ``fall_height``, torso pitch beyond ``fall_pitch``, or a body other than a
  foot touching the floor;
* **the reward** of Walker2d's form (forward progress up to the gait's speed, alive, effort).
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from biped_env.actuators import ActuatorParams
from biped_env.disturbances import Disturbance
from biped_env.floor_model import load_floor_model
from biped_env.gait import VirtualConstraints, theta_from_joint
from biped_env.model import ModelConfig
from biped_env.params import GRAVITY, RABBIT, BipedParams
from biped_env.sensors import SensorChain, SensorConfig
from biped_env.sim.config import _frame_skip, _number, _torque_limit
from biped_env.sim.core import BipedSim
from biped_env.sim.layout import aligned
from biped_env.sim.walk_row import (
    MOTOR_OF,
    QPOS_OF,
    ROW_SIZE,
    TORQUE_SLICE,
    WALK_OBS_LAYOUT,
    WALK_OBS_SIZE,
    WALK_OBS_SLICES,
    ZLayout,
    row_maps,
)

__all__ = [
    "DEFAULT_WALK_TORQUE_LIMIT",
    "WALK_OBS_LAYOUT",
    "WALK_OBS_SLICES",
    "WALK_OBS_SIZE",
    "WalkConfig",
    "WalkSim",
    "make_walk_config",
]

_FLOAT64 = np.dtype(np.float64)

# RABBIT-class joint torque limit (N·m): the gait needs ≤ 33 N·m (orbit peak).
DEFAULT_WALK_TORQUE_LIMIT = 150.0
# A touchdown is accepted only this long (s) after the last one: scuffing is not a step.
DEFAULT_MIN_STEP_TIME = 0.15
# Fall limits: hip height (m; 0.74 m on the gait) and torso pitch (rad; ≈ 0.2 rad on the gait).
DEFAULT_FALL_HEIGHT = 0.55
DEFAULT_FALL_PITCH = 1.0

@dataclasses.dataclass(frozen=True, eq=False)
class WalkConfig:
    """Validated settings of the walking core (see ``Biped5WalkEnv``'s Arguments table)."""

    model: ModelConfig
    frame_skip: int
    torque_limit: float | Sequence[float]
    sensor: SensorConfig
    forward_reward_weight: float
    healthy_reward: float
    ctrl_cost_weight: float
    reset_noise_scale: float
    min_step_time: float
    fall_height: float
    fall_pitch: float


def make_walk_config(
    *,
    params: BipedParams = RABBIT,
    timestep: float = 0.001,
    control_period: float | None = None,
    torque_limit: float | Sequence[float] = DEFAULT_WALK_TORQUE_LIMIT,
    current_limit: float | None = None,
    current_lag: float | None = None,
    actuators: ActuatorParams | str = "rabbit",
    sensor_noise: SensorConfig | dict | None = None,
    forward_reward_weight: float = 1.0,
    healthy_reward: float = 1.0,
    ctrl_cost_weight: float = 0.1,
    reset_noise_scale: float = 0.0,
    min_step_time: float = DEFAULT_MIN_STEP_TIME,
    fall_height: float = DEFAULT_FALL_HEIGHT,
    fall_pitch: float = DEFAULT_FALL_PITCH,
    xml_file: Any = None,
) -> WalkConfig:
    """Check every setting and name the offending parameter (TypeError / ValueError)."""
    model = ModelConfig(params=params, timestep=timestep, current_limit=current_limit,
                        current_lag=current_lag, xml_file=xml_file, base="floor", actuators=actuators)
    return WalkConfig(
        model=model,
        frame_skip=_frame_skip(timestep, control_period),
        torque_limit=torque_limit,
        sensor=SensorConfig.from_any(sensor_noise),
        forward_reward_weight=_number("forward_reward_weight", forward_reward_weight),
        healthy_reward=_number("healthy_reward", healthy_reward),
        ctrl_cost_weight=_number("ctrl_cost_weight", ctrl_cost_weight),
        reset_noise_scale=_number("reset_noise_scale", reset_noise_scale),
        min_step_time=_number("min_step_time", min_step_time),
        fall_height=_number("fall_height", fall_height),
        fall_pitch=_number("fall_pitch", fall_pitch, strict=True),
    )


class _Copy:
    """One copy's gait state and last-step results, as Python scalars (the per-copy step reads
    and writes these; :class:`WalkSim` publishes them as (N,) arrays)."""

    __slots__ = ("stance", "phase", "time_in_step", "step_count", "step_length", "step_duration",
                 "touchdown", "push", "x_before", "reward", "reward_forward", "reward_survive",
                 "reward_ctrl", "clipped", "q", "v", "landed", "hip", "pitch", "x", "foot_contacts",
                 "encoders", "ctrl", "steady_until")

    def __init__(self, nu: int) -> None:
        self.clear(nu)

    def clear(self, nu: int) -> None:
        self.stance = 0
        self.phase = 0.0
        self.time_in_step = 0.0
        self.step_count = 0
        self.step_length = 0.0
        self.step_duration = 0.0
        self.touchdown = False
        self.push = 0.0
        self.x_before = 0.0
        self.reward = self.reward_forward = self.reward_survive = self.reward_ctrl = 0.0
        self.clipped = False
        # The last measurement's qpos and qvel (m, rad; m/s, rad/s), as lists.
        self.q: list[float] = [0.0] * 7
        self.v: list[float] = [0.0] * 7
        self.landed = False
        self.hip = self.pitch = self.x = 0.0
        self.foot_contacts = 0.0
        # The encoders' (θ, θ̇) of the last measurement with sensor noise (None: ideal sensors).
        self.encoders: tuple[list[float], list[float]] | None = None
        self.ctrl = [0.0] * nu
        self.steady_until = -math.inf

    def __getstate__(self) -> dict[str, Any]:
        return {name: getattr(self, name) for name in self.__slots__}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name, value in state.items():
            setattr(self, name, value)


def _published(name: str, dtype: type = np.float64, doc: str = "") -> property:
    def get(self: WalkSim) -> np.ndarray:
        return np.array([getattr(c, name) for c in self.copies], dtype=dtype)

    return property(get, doc=doc)


class WalkSim:
    """N walking bipeds.

    Attributes:
      model, index: the compiled floor model and its addresses (:class:`FloorIndex`).
      datas: the N MjData. dt: control period, s.
      rows: (N, ROW_SIZE) measurement rows (:mod:`biped_env.sim.walk_row`): obs = rows[:, :WALK_OBS_SIZE],
        the observation rows, with ``views[key]`` (N, …) views into them, and torques =
        rows[:, TORQUE_SLICE] (the torques the motors applied in the last step, action order, N·m),
        ``torque_rows[i]`` its row i.
      copies: the per-copy state (:class:`_Copy`); the arrays below are fresh (N,) copies of it:
      true_theta: (N, 5) noise-free θ (rad). stance: (N,) the stance leg (0 or 1).
      phase: (N,) s of the current step (unclipped). time_in_step: (N,) s since the last
        touchdown (or reset). step_count: (N,) touchdowns since reset.
      step_length, step_duration: (N,) of the last completed step (m, s; 0 before the first).
      touchdown: (N,) bool, a touchdown in the last step.
      joint_torque: (N, 4) torques the motors applied in the last step, in action order (N·m).
      push: (N,) the horizontal torso force of the last step (N).
      reward, reward_forward, reward_survive, reward_ctrl: (N,) the last step's reward terms.
      dist: (N, 5) axis torques of the disturbance in the last step (N·m).
      diverged (= terminated): (N,) bool; reasons: per copy, why (or None).
    """

    check_actions = BipedSim.check_actions  # the same action contract as the pinned core

    stance = _published("stance", np.int64)
    phase = _published("phase")
    time_in_step = _published("time_in_step")
    step_count = _published("step_count", np.int64)
    step_length = _published("step_length")
    step_duration = _published("step_duration")
    touchdown = _published("touchdown", bool)
    push = _published("push")
    reward = _published("reward")
    reward_forward = _published("reward_forward")
    reward_survive = _published("reward_survive")
    reward_ctrl = _published("reward_ctrl")
    clipped = _published("clipped", bool)

    def __init__(self, config: WalkConfig, disturbances: Sequence[Disturbance | None],
                 backend: str = "loop") -> None:
        if backend not in ("loop", "auto"):
            raise ValueError(f"backend must be 'loop' or 'auto' for the walking env, got {backend!r}")
        self.config = config
        self.num = n = len(disturbances)
        if n < 1:
            raise ValueError("num_envs must be at least 1")
        self.backend = "loop"
        self.model, self.index = load_floor_model(config.model)
        self.datas = [mujoco.MjData(self.model) for _ in range(n)]
        self.frame_skip = config.frame_skip
        self.dt = config.model.timestep * config.frame_skip
        self.disturbances = list(disturbances)
        self.params = config.model.params
        nu = self.model.nu
        self.torque_limit = _torque_limit(config.torque_limit, nu)
        self._min_limit = float(self.torque_limit.min())
        self._within_limits = False
        with np.errstate(over="ignore"):
            inv_limit_sq = 1.0 / self.torque_limit**2
        self._batch_shape = (n, nu)
        self._action_shape = (nu,) if n == 1 else (n, nu)
        self.sensors = SensorChain(config.sensor, self.dt, shape=(n, 30))
        self.constraints = VirtualConstraints()
        self.gait = self.constraints.gait
        self.target_speed = self.gait.speed
        idx = self.index
        self._lengths = np.array([link.length for link in self.params.links])
        # The measurement: row i = maps[stance] · z_i (biped_env/sim/walk_row.py), all aligned.
        self._z_layout = ZLayout(self.model.nq, self.model.nv, self.model.nsensordata)
        self._maps = aligned(row_maps(idx, self._z_layout, self.constraints))
        self._z = aligned(np.zeros((n, self._z_layout.size)))
        self.rows = aligned(np.zeros((n, ROW_SIZE)))
        self.copies = [_Copy(nu) for _ in range(n)]
        self.dist = np.zeros((n, 5))
        self.stepped = np.ones(n, dtype=bool)
        self.diverged = np.zeros(n, dtype=bool)
        self.terminated = self.diverged
        self.n_diverged = 0
        self.reasons: list[str | None] = [None] * n
        self.fault_time = np.zeros(n)
        self._zero3 = np.zeros(3)
        self._clean_warnings = bytes(self.datas[0].warning.number.nbytes)
        self._start_qpos, self._start_qvel = self._fixed_point()
        # Python-float copies of the constants the per-copy step reads.
        cfg = config
        self._limits = self.torque_limit.tolist()
        self._inv_limit_sq = inv_limit_sq.tolist()
        self._effort_scale = -cfg.ctrl_cost_weight / 4.0
        self._forward_weight, self._survive_reward = cfg.forward_reward_weight, cfg.healthy_reward
        self._fall_height, self._fall_pitch = cfg.fall_height, cfg.fall_pitch
        self._min_step_time = cfg.min_step_time
        self._qpos_of = [list(joints) for joints in QPOS_OF]
        self._motor_of = [list(motors) for motors in MOTOR_OF]
        self._length_list = self._lengths.tolist()
        self._contact_adr = (int(idx.contact_adr[0]), int(idx.contact_adr[1]))
        self._accel = slice(idx.accel_adr, idx.accel_adr + 30)
        self._current = slice(idx.current_adr, idx.current_adr + 4)
        self._ideal = self.sensors.ideal
        self._bind_views()

    # ------------------------------------------------------------------ copies
    def _bind_views(self) -> None:
        """The observation and torque views of ``rows``, and per copy the MjData arrays the step
        reads and writes (qpos, qvel, sensordata, ctrl, warning counts) with the parts of its z
        and its row, bound once: reading an MjData attribute builds a new array each time."""
        self.obs = self.rows[:, :WALK_OBS_SIZE]
        self.torques = self.rows[:, TORQUE_SLICE]
        self.torque_rows = list(self.torques)  # per copy, bound once
        self.views = {key: self.obs[:, sl].reshape((self.num, *WALK_OBS_LAYOUT[key][0]))
                      for key, sl in WALK_OBS_SLICES.items()}
        zl = self._z_layout
        self._map_of = list(self._maps)  # per stance, bound once
        self._pack_ctrl = struct.Struct(f"{self.model.nu}d").pack_into
        self._data_views = [(d.qpos, d.qvel, d.sensordata, d.ctrl, d.warning.number, z, z[zl.sensor], row)
                            for d, z, row in zip(self.datas, self._z, self.rows, strict=True)]

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for name in ("views", "_data_views", "obs", "torques", "_map_of", "_pack_ctrl", "torque_rows"):
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._maps, self._z, self.rows = aligned(self._maps), aligned(self._z), aligned(self.rows)
        self._bind_views()

    @property
    def true_theta(self) -> np.ndarray:
        """(N, 5) noise-free θ of the last measurement (rad)."""
        return np.array([self._true_state(c.q, c.v, c.stance)[0] for c in self.copies])

    @property
    def joint_torque(self) -> np.ndarray:
        """(N, 4) torques the motors applied in the last step, action order (N·m)."""
        return self.torques.copy()

    def _true_state(self, q: list[float], v: list[float], stance: int) -> tuple[list[float], list[float]]:
        """Noise-free θ (rad) and θ̇ (rad/s) from qpos/qvel lists, relabelled by ``stance``:
        θ = A·(pitch, hip_st, knee_st, hip_sw, knee_sw) (gait README; theta_from_joint)."""
        _, i1, i2, i3, i4 = self._qpos_of[stance]
        p, t2, t4 = q[2], q[2] + q[i1], q[2] + q[i3]
        r2, r4 = v[2] + v[i1], v[2] + v[i3]
        return [t2 + q[i2], t2, p, t4, t4 + q[i4]], [r2 + v[i2], r2, v[2], r4, r4 + v[i4]]

    # ------------------------------------------------------------------ start
    @property
    def start_qpos(self) -> np.ndarray:
        """The start state's qpos (the gait's fixed point; hip x = −0.17 m over the foot at 0)."""
        return self._start_qpos.copy()

    @property
    def start_qvel(self) -> np.ndarray:
        """The start state's qvel (m/s, rad/s)."""
        return self._start_qvel.copy()

    def _fixed_point(self) -> tuple[np.ndarray, np.ndarray]:
        """The gait's post-touchdown fixed point as floor-model qpos/qvel, stance = leg 0, the
        stance foot's sphere resting on the floor at x = 0."""
        g = self.gait
        qpos = np.zeros(self.model.nq)
        qvel = np.zeros(self.model.nv)
        qpos[2:7] = g.q_start[2:7]  # (pitch, hip_st, knee_st, hip_sw, knee_sw), leg 0 = stance
        qvel[0:7] = g.dq_start
        theta = theta_from_joint(qpos[2:7][None])[0]
        l1, l2 = self._lengths[0], self._lengths[1]
        qpos[0] = l1 * math.sin(theta[0]) + l2 * math.sin(theta[1])  # hip above the stance foot
        qpos[1] = l1 * math.cos(theta[0]) + l2 * math.cos(theta[1]) + self.index.foot_radius
        # The stance foot at rest: hip velocity from the leg's rotation about the foot.
        rates = theta_from_joint(qvel[2:7][None])[0]
        qvel[0] = l1 * math.cos(theta[0]) * rates[0] + l2 * math.cos(theta[1]) * rates[1]
        qvel[1] = -l1 * math.sin(theta[0]) * rates[0] - l2 * math.sin(theta[1]) * rates[1]
        return qpos, qvel

    def reset(self, i: int, rng: np.random.Generator, qvel_scale: float = 1.0) -> None:
        """Put copy ``i`` at the gait's fixed point (plus reset noise on the joint angles and
        rates) at t = 0, stance leg 0, and measure. ``qvel_scale`` multiplies the start velocity
        (a perturbed start off the fixed point, e.g. for the Poincaré map)."""
        self.sensors.reset(i)  # first: puts the generator back before the reset draws
        d = self.datas[i]
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = self._start_qpos
        d.qvel[:] = self._start_qvel * qvel_scale
        scale = self.config.reset_noise_scale
        if scale > 0:
            d.qpos[2:7] += rng.uniform(-scale, scale, 5)
            d.qvel[2:7] += rng.uniform(-scale, scale, 5)
        if self.diverged[i]:
            self.n_diverged -= 1
        self.diverged[i] = False
        self.reasons[i] = None
        self.stepped[i] = True
        c = self.copies[i]
        c.clear(self.model.nu)
        self.dist[i] = 0.0
        disturbance = self.disturbances[i]
        if disturbance is not None:
            disturbance.reset(rng, self.dt)
        mujoco.mj_forward(self.model, d)
        c.x_before = float(d.qpos[0])
        self._measure_row(i, rng, True)

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray, rngs: Sequence[np.random.Generator],
             skip: np.ndarray | None = None) -> None:
        """Advance every copy that has not fallen (and is not in ``skip``) by one control period.

        ``actions``: (N, 4) from :meth:`check_actions`, in action order (stance knee, stance hip,
        swing hip, swing knee), N·m. Results: ``reward`` and its terms, ``terminated``,
        ``clipped``, ``stepped``, the gait state and the observation rows. Each copy is stepped
        in its own MjData and measured by :meth:`_measure_row` (the same code for N = 1 and N > 1,
        so a vector env's copy follows the single env's trajectory bit for bit).
        """
        stepped = self.stepped
        np.logical_not(self.diverged, out=stepped)
        if skip is not None:
            stepped &= ~skip
        within = self._within_limits
        rows = actions.tolist()
        for i, c in enumerate(self.copies):
            if stepped[i]:
                self._step_row(i, c, rows[i], rngs[i], within)
            else:
                c.reward = c.reward_forward = c.reward_survive = c.reward_ctrl = 0.0

    def step_one(self, action: Any, rng: np.random.Generator) -> bool:
        """:meth:`step` for a single copy (N = 1): ``action`` the four joint torques (N·m), any
        value :meth:`check_actions` accepts, checked here (a bad one raises ValueError and leaves
        the state alone). Returns whether the copy has fallen (results in ``copies[0]``)."""
        within = False
        if type(action) is np.ndarray and action.dtype is _FLOAT64 and action.shape == self._action_shape:
            values = action.tolist()
            u0, u1, u2, u3 = values
            lim = self._min_limit
            # Every torque within the smallest limit, hence finite (NaN fails every comparison):
            # nothing to check further and nothing to clip.
            within = -lim <= u0 <= lim and -lim <= u1 <= lim and -lim <= u2 <= lim and -lim <= u3 <= lim
        if not within:
            values = self.check_actions(action).tolist()
            within = self._within_limits
        c = self.copies[0]
        if self.n_diverged:
            self.stepped[0] = False
            c.reward = c.reward_forward = c.reward_survive = c.reward_ctrl = 0.0
            return True
        self._step_row(0, c, values, rng, within)
        return self.n_diverged != 0

    def _step_row(self, i: int, c: _Copy, action: list[float], rng: np.random.Generator,
                  within: bool) -> None:
        d = self.datas[i]
        clipped = False
        if not within:  # a motor driver saturates
            clipped_action = [max(-lim, min(lim, u)) for u, lim in zip(action, self._limits, strict=True)]
            clipped = clipped_action != action
            action = clipped_action
        c.clipped = clipped
        m0, m1, m2, m3 = self._motor_of[c.stance]
        ctrl = c.ctrl
        ctrl[m0] = -action[0]  # the stance leg's hinges run from the torso down: negated
        ctrl[m1] = -action[1]
        ctrl[m2] = action[2]
        ctrl[m3] = action[3]
        views = self._data_views[i]
        self._pack_ctrl(views[3], 0, *ctrl)  # into MjData's ctrl (struct: no list → array conversion)
        disturbance = self.disturbances[i]
        if disturbance is not None:
            disturbance.observe_phase(d.time, c.step_count, c.phase)
            self._apply_disturbance(i, c, disturbance, d)
        t0 = d.time
        if self.frame_skip == 1:  # positional: pybind11's keyword parsing costs ~0.2 µs
            mujoco.mj_step(self.model, d)
        else:
            mujoco.mj_step(self.model, d, nstep=self.frame_skip)
        if views[4].tobytes() != self._clean_warnings:  # NaN/huge state: MuJoCo reset it
            self._diverge(i, "mujoco_warning")
            self.fault_time[i] = t0 + self.dt
            d.qfrc_applied[:] = 0.0
            c.steady_until = -math.inf
            c.reward = c.reward_forward = c.reward_survive = c.reward_ctrl = 0.0
            return
        c.time_in_step += self.dt
        self._measure_row(i, rng, True)
        if c.landed:
            self._swap(i, c)
        if c.hip < self._fall_height:  # falls: hip too low, torso too far over, a body on the floor
            self._diverge(i, "hip_height")
        elif abs(c.pitch) > self._fall_pitch:
            self._diverge(i, "torso_pitch")
        elif d.ncon > c.foot_contacts:
            self._diverge(i, "body_contact")
        velocity = (c.x - c.x_before) / self.dt  # m/s over the step (Walker2d's Δx/dt)
        c.x_before = c.x
        target = self.target_speed
        forward = self._forward_weight * (velocity if velocity < target else target) / target
        survive = 0.0 if self.n_diverged and self.diverged[i] else self._survive_reward
        w0, w1, w2, w3 = self._inv_limit_sq
        u0, u1, u2, u3 = action
        effort = (u0 * u0 * w0 + u1 * u1 * w1 + u2 * u2 * w2 + u3 * u3 * w3) * self._effort_scale
        c.reward_forward = forward
        c.reward_survive = survive
        c.reward_ctrl = effort
        c.reward = forward + survive + effort

    def _swap(self, i: int, c: _Copy) -> None:
        """Touchdown of copy i: record the step, swap the stance leg and re-measure in the new
        labels (this step's sensor readings, no new noise)."""
        t = self._true_state(c.q, c.v, c.stance)[0]
        l1, l2, _, l4, l5 = self._length_list
        c.step_length = (l1 * math.sin(t[0]) + l2 * math.sin(t[1])
                         - l4 * math.sin(t[3]) - l5 * math.sin(t[4]))
        c.step_duration = c.time_in_step
        c.step_count += 1
        c.stance = 1 - c.stance
        c.time_in_step = 0.0
        c.steady_until = -math.inf  # the axis map changed: re-apply the disturbance
        self._measure_row(i, None, False)
        c.touchdown = True

    def _diverge(self, i: int, reason: str) -> None:
        self.diverged[i] = True
        self.reasons[i] = reason
        self.n_diverged += 1

    # ------------------------------------------------------------------ disturbances
    def _apply_disturbance(self, i: int, c: _Copy, disturbance: Disturbance, d: mujoco.MjData) -> None:
        """Copy i's applied forces for the coming step: axis torques d on θ (stance-relative) as
        generalized forces Aᵀ·d on (pitch, hip_st, knee_st, hip_sw, knee_sw), plus a torso push
        as Jᵀ·F at the torso's CoM."""
        t = d.time
        if t < c.steady_until:
            return
        torque = disturbance.axis_torque(t)
        force = disturbance.torso_force(t)
        c.steady_until = disturbance.constant_until(t) if force is None else -math.inf
        dist = self.dist[i]
        dist[:] = torque
        qfrc = d.qfrc_applied
        qfrc[:] = 0.0
        d1, d2, d3, d4, d5 = dist.tolist()
        # θ = A·(pitch, hip_st, knee_st, hip_sw, knee_sw): columns of A summed by rows of d.
        qfrc[self._qpos_of[c.stance]] = (d1 + d2 + d3 + d4 + d5, d1 + d2, d1, d4 + d5, d5)
        c.push = 0.0 if force is None else float(force[0])
        if force is not None:
            mujoco.mj_kinematics(self.model, d)
            mujoco.mj_comPos(self.model, d)
            body = self.index.torso_body_id
            mujoco.mj_applyFT(self.model, d, force, self._zero3, d.xipos[body], body, qfrc)

    # ------------------------------------------------------------------ measurement
    def _measure_row(self, i: int, rng: np.random.Generator | None, noise: bool) -> None:
        """Fill copy i's measurement row from its MjData, relabelled by the stance flag: the
        features into z, then row = maps[stance] · z (:mod:`biped_env.sim.walk_row`).

        ``noise=False`` (the re-measure after a stance swap in the same step) reuses this step's
        processed readings (z's sensor part and the encoders), relabelled, and draws no new noise."""
        c = self.copies[i]
        qpos, qvel, sensordata, _, _, z, z_sensor, row = self._data_views[i]
        st = c.stance
        q = qpos.tolist()
        v = qvel.tolist()
        encoders = None
        if noise:
            z_sensor[:] = sensordata
            if not self._ideal:
                encoders = c.encoders = self._noisy_readings(i, rng, q, v, st, z_sensor)
        elif c.encoders is not None:  # after a swap: the same readings, relabelled (θ⁺ = (θ5, …, θ1)⁻)
            encoders = c.encoders = (c.encoders[0][::-1], c.encoders[1][::-1])
        if encoders is None:  # ideal encoders: θ1, θ2 = A·q (see _true_state)
            _, i1, i2, _, _ = self._qpos_of[st]
            t2, r2 = q[2] + q[i1], v[2] + v[i1]
            t1, r1 = t2 + q[i2], r2 + v[i2]
        else:
            (t1, t2, *_), (r1, r2, *_) = encoders
        s, features = self.constraints.phase_features(t1, t2, r1, r2)
        fa, fb = self._contact_adr
        found_a, found_b = sensordata.item(fa), sensordata.item(fb)
        if st == 0:
            found_st, found_sw = found_a, found_b
        else:
            found_st, found_sw = found_b, found_a
        tis = c.time_in_step
        zl = self._z_layout
        zl.pack(z, zl.offset, *q, *v, 1.0, tis, 1.0 if found_st > 0.0 else 0.0,
                1.0 if found_sw > 0.0 else 0.0, *features)
        self._map_of[st].dot(z, out=row)
        if encoders is not None:  # the encoders' readings, and the torques from the true currents
            row[0:5], row[5:10] = encoders
            row[TORQUE_SLICE] = self._maps[st, TORQUE_SLICE, zl.sensor].dot(sensordata)
        c.q, c.v = q, v
        c.phase = s
        c.hip, c.pitch, c.x = q[1], q[2], q[0]
        c.foot_contacts = found_a + found_b
        c.landed = False
        if noise:
            c.touchdown = False
            if found_sw > 0.0 and s > 0.5 and tis >= self._min_step_time:
                # Swing foot height rate relative to the stance foot (m/s), leg kinematics.
                l1, l2, _, l4, l5 = self._length_list
                t, w = self._true_state(q, v, st)
                z_rate = (-l1 * math.sin(t[0]) * w[0] - l2 * math.sin(t[1]) * w[1]
                          + l4 * math.sin(t[3]) * w[3] + l5 * math.sin(t[4]) * w[4])
                c.landed = z_rate < 0.0

    def _noisy_readings(self, i: int, rng: np.random.Generator | None, q: list[float], v: list[float],
                        stance: int, z_sensor: np.ndarray) -> tuple[list[float], list[float]]:
        """The sensor chain on copy i's readings: the accelerometers and currents in place in
        z's sensor part (physical order), the encoders on the true (θ, θ̇) (axis order), which
        it returns as lists (rad, rad/s)."""
        theta, rates = self._true_state(q, v, stance)
        enc, enc_rate = np.array([theta]), np.array([rates])
        self.sensors.encoder(enc, enc_rate, [rng])
        self.sensors.accelerometer(z_sensor[None, self._accel], [rng], slice(i, i + 1))
        self.sensors.current(z_sensor[None, self._current], [rng])
        return enc[0].tolist(), enc_rate[0].tolist()

    # ------------------------------------------------------------------ ground truth
    def times(self) -> np.ndarray:
        """Simulation time of each copy, s (at a MuJoCo-warning fault: the fault's time)."""
        return np.array([self.time_of(i) for i in range(self.num)])

    def time_of(self, i: int) -> float:
        return float(self.fault_time[i]) if self.reasons[i] == "mujoco_warning" else self.datas[i].time

    def clock(self, i: int) -> float:
        return self.datas[i].time

    def sync(self, i: int) -> mujoco.MjData:
        """Copy i's MjData (always up to date: the walking core steps the MjData themselves)."""
        return self.datas[i]

    def foot_positions(self, i: int = 0) -> np.ndarray:
        """World (x, z) of each foot sphere's centre (legs 0, 1), m, shape (2, 2)."""
        d = self.datas[i]
        mujoco.mj_kinematics(self.model, d)
        return d.site_xpos[self.index.foot_site_ids][:, [0, 2]].copy()

    def link_inertia_diag(self) -> np.ndarray:
        """diag of the single-support inertia matrix in link coordinates (kg·m²), stance foot
        fixed: Jᵀ·M·J with q(θ) the floor model's coordinates as functions of θ (armature
        included). Constant in link coordinates; read at the start pose."""
        scratch = mujoco.MjData(self.model)
        scratch.qpos[:] = self._start_qpos
        mujoco.mj_forward(self.model, scratch)
        mass = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, scratch, mass)
        theta = theta_from_joint(self._start_qpos[2:7][None])[0]
        l1, l2 = self._lengths[0], self._lengths[1]
        jac = np.zeros((self.model.nv, 5))  # ∂q/∂θ (stance leg 0)
        jac[0, 0], jac[0, 1] = l1 * math.cos(theta[0]), l2 * math.cos(theta[1])
        jac[1, 0], jac[1, 1] = -l1 * math.sin(theta[0]), -l2 * math.sin(theta[1])
        jac[2:7] = np.linalg.inv(theta_from_joint(np.eye(5)).T)
        return np.diag(jac.T @ mass @ jac).copy()

    def joint_armature(self) -> np.ndarray:
        """Armature of the pinned chain's joints (ankle, stance knee, stance hip, swing hip,
        swing knee), kg·m²: the floor model's motors (the ankle has none)."""
        arm = self.model.dof_armature
        return np.array([0.0, arm[4], arm[3], arm[5], arm[6]])

    def gravity(self) -> float:
        return float(-self.model.opt.gravity[2]) or GRAVITY

