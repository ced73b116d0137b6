"""The floor base's simulation core: N walking bipeds stepped together (``Biped5Walk-v0``).

:class:`WalkSim` is the peer of :class:`biped_env.pinned.core.BipedSim` for the floor model
(:mod:`biped_env.walking.model`). It shares the checked settings (:mod:`biped_env.sim.config`),
the action check, the motors (:func:`biped_env.model.actuators.apply_actuators`), the sensor chain,
the disturbances and the backends' choice (:mod:`biped_env.sim.backends`). On the "loop" backend
each copy is stepped in its own MjData; on the "rollout" backend every copy is a row of one MuJoCo
batch (:class:`biped_env.sim.backends.StateBatch`) and one call steps them all. Around the
physics two compiled kernels (:mod:`biped_env.walking.kernels`, per copy or over the batch) clip
the action into the controls and then do everything that follows the physics in one call: the
observation row (:mod:`biped_env.walking.row`: linear in MjData's readings and the phase
features), the touchdown and the swap, and the measurements the task reads
(:class:`WalkMeasurements`). The copy's gait state lives in
small float and int state arrays (``float_state``, ``int_state``; columns in
:mod:`biped_env.walking.kernels`).
What it adds is what a floor needs:

* **axes relative to the stance leg.** The paper's θ1 … θ5 (stance shank, stance thigh, torso,
  swing thigh, swing shank; absolute angles from the vertical, rad) are read from the physical
  joints through the current stance flag; so are the accelerometers (θ̈) and the currents;
* **actions relabelled the same way**: (stance knee, stance hip, swing hip, swing knee), the
  joints of the pinned chain of ``Biped5AFC-v0`` with a passive ankle (knee = thigh on shank,
  hip = torso on thigh for the stance leg; hip = thigh on torso, knee = shank on thigh for the
  swing leg), N·m. The stance leg's physical motors get the negated torques (its hinges are
  defined from the torso down, the chain's from the foot up);
* **the reference from the virtual constraints** at the current phase (:mod:`biped_env.world.gait`);
* **touchdown**: the swing foot in contact, moving down, past mid-step (s > 0.5) and at least
  ``min_step_time`` after the last touchdown swaps the stance flag, i.e. the roles and the axes
  (θ⁺ = (θ5, θ4, θ3, θ2, θ1)⁻), and records the step's length and duration;
* **the measurements of the task** (:mod:`biped_env.walking.task`, which owns the reward and the
  falls): the hip's forward velocity, its height, the torso's pitch, MuJoCo's and the feet's
  contact counts, the applied torques.
"""

from __future__ import annotations

import bisect
import copy
import dataclasses
import math
import warnings as _warnings
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from biped_env.model.actuators import ActuatorParams
from biped_env.model.mjcf import ModelConfig
from biped_env.model.params import RABBIT, BipedParams
from biped_env.sim.backends import StateBatch, check_threads, resolve_backend
from biped_env.sim.base import SimCore
from biped_env.sim.config import checked_number, frame_skip, torque_limits
from biped_env.sim.sensors import SensorChain, SensorConfig
from biped_env.sim.task import BATCH, ONE
from biped_env.walking import kernels as wk
from biped_env.walking.model import SWITCH_PAD, FootPad, as_foot_pad, load_floor_model
from biped_env.walking.row import (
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
from biped_env.world.disturbances import Disturbance
from biped_env.world.gait import VirtualConstraints, theta_from_joint
from biped_env.world.terrain import Composite, Flat, Slope, Steps, Terrain, _Field, as_terrain

__all__ = [
    "DEFAULT_WALK_TORQUE_LIMIT",
    "WALK_OBS_LAYOUT",
    "WALK_OBS_SLICES",
    "WALK_OBS_SIZE",
    "WalkConfig",
    "WalkMeasurements",
    "WalkSim",
    "make_walk_config",
]

_FLOAT64 = np.dtype(np.float64)
_actuate, _measure = wk.walk_actuate, wk.walk_measure  # module globals: one lookup less per step
_HIP_ROW = WALK_OBS_SLICES["hip_height"].start  # the row's hip height

# RABBIT-class joint torque limit (N·m): the gait needs ≤ 33 N·m (orbit peak).
DEFAULT_WALK_TORQUE_LIMIT = 150.0
# A touchdown is accepted only this long (s) after the last one: scuffing is not a step.
DEFAULT_MIN_STEP_TIME = 0.15
# The feet's contact switches (biped_env/walking/kernels.py, _switch) on the touch sensor's normal
# force, as fractions of the body weight W = m·|g| (313.9 N for RABBIT): a switch closes above
# F_on = 0.1·W (31.4 N) and opens below F_off = 0.03·W (9.4 N).
# The rigid contact's switch reads the foot's contact count: open below this (the smallest
# positive float: open exactly when the foot has no contact), closed above 0; a foot pad brings
# its own thresholds on the normal force.
RIGID_SWITCH_OFF = 5e-324


class WalkMeasurements:
    """What the walking core measures after a step, for its task (:mod:`biped_env.walking.task`).

    For a batch (:meth:`WalkSim.measurements`) the fields are views of the core's state, valid
    until the next step; for one copy (:meth:`WalkSim.measurement_one`) Python floats, bools
    and lists. ``xp``: their namespace (:mod:`biped_env.sim.task`); ``num``: N.

    Fields: ``forward_velocity`` (N,) the hip's Δx/dt over the step, m/s; ``target_speed`` the
    gait's speed, m/s; ``hip_height`` (N,) m; ``pitch`` (N,) the torso's pitch, rad;
    ``contacts`` (N,) MuJoCo's contacts (ncon); ``foot_contacts`` (N,) the feet's contact
    sensors' sum; ``torque`` (N, 4) the applied (clipped) actions, N·m; ``inv_torque_limit_sq``
    (4,) 1/limit², 1/(N·m)²; ``fault`` (N,) bool, a MuJoCo warning in this step (the copy ends in
    the core; its fields are the last valid ones) and ``any_fault``.
    """

    __slots__ = ("xp", "num", "forward_velocity", "target_speed", "hip_height", "pitch", "contacts",
                 "foot_contacts", "torque", "inv_torque_limit_sq", "fault", "any_fault")

    def __init__(self, xp: Any, num: int, forward_velocity: Any, target_speed: float, hip_height: Any,
                 pitch: Any, contacts: Any, foot_contacts: Any, torque: Any, inv_torque_limit_sq: Any,
                 fault: Any, any_fault: bool) -> None:
        self.xp, self.num = xp, num
        self.forward_velocity, self.target_speed = forward_velocity, target_speed
        self.hip_height, self.pitch = hip_height, pitch
        self.contacts, self.foot_contacts = contacts, foot_contacts
        self.torque, self.inv_torque_limit_sq = torque, inv_torque_limit_sq
        self.fault, self.any_fault = fault, any_fault


@dataclasses.dataclass(frozen=True, eq=False)
class WalkConfig:
    """Validated settings of the walking core (see ``Biped5WalkEnv``'s Arguments table). The
    reward and the falls are not the core's: they are the env's task (:mod:`biped_env.walking.task`)."""

    model: ModelConfig
    frame_skip: int
    torque_limit: float | Sequence[float]
    sensor: SensorConfig
    reset_noise_scale: float
    min_step_time: float
    gait: Any = None  # a Gait, or None: the shipped one (biped_env.gaits.command.resolve_gait)
    speed_command: Any = None  # a SpeedCommand or None (biped_env.gaits.command)
    terrain: Terrain = dataclasses.field(default_factory=Flat)
    foot_pad: FootPad | None = SWITCH_PAD  # None: the rigid contact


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
    reset_noise_scale: float = 0.0,
    min_step_time: float = DEFAULT_MIN_STEP_TIME,
    xml_file: Any = None,
    gait: Any = None,
    speed_command: Any = None,
    terrain: Terrain | None = None,
    foot_pad: FootPad | str | None = "switch",
) -> WalkConfig:
    """Check every setting and name the offending parameter (TypeError / ValueError): ``terrain``
    first (None = :class:`~biped_env.world.terrain.Flat`; anything but a Terrain raises TypeError
    naming it, a bad terrain's own parameters were checked when it was made), before any model is built."""
    from biped_env.gaits.command import resolve_gait, resolve_speed_command

    terrain = as_terrain(terrain)
    foot_pad = as_foot_pad(foot_pad)
    if gait is not None and speed_command is not None:
        raise ValueError("gait and speed_command: give one of them (a speed command picks the gaits itself)")
    model = ModelConfig(params=params, timestep=timestep, current_limit=current_limit,
                        current_lag=current_lag, xml_file=xml_file, base="floor", actuators=actuators)
    return WalkConfig(
        model=model,
        frame_skip=frame_skip(timestep, control_period),
        torque_limit=torque_limit,
        sensor=SensorConfig.from_any(sensor_noise),
        reset_noise_scale=checked_number("reset_noise_scale", reset_noise_scale),
        min_step_time=checked_number("min_step_time", min_step_time),
        gait=resolve_gait(gait),
        speed_command=resolve_speed_command(speed_command),
        terrain=copy.deepcopy(terrain),
        foot_pad=foot_pad,
    )


# A copy's place in a speed command's stop (biped_env.gaits.command): walking, on the stop step, standing.
_WALKING, _STOPPING, _STANDING = 0, 1, 2


def terrain_slope(terrain: Terrain) -> float:
    """The slope of ``terrain``'s planar part, degrees (uphill positive): a :class:`Slope`'s, the sum
    of a Composite's Slope parts, 0 for any other."""
    if isinstance(terrain, Slope):
        return terrain.degrees
    if isinstance(terrain, Composite):
        return math.degrees(math.atan(sum(math.tan(p.angle) for p in terrain.parts if isinstance(p, Slope))))
    return 0.0


def check_gait_slope(gait: Any, terrain: Terrain) -> None:
    """A gait is made for a ground slope (``slope_deg``, degrees, 0 for flat ground; the optimizer's
    swing-foot clearance and touchdown are over the inclined ground, :mod:`biped_env.gaits`) and
    walks it on the real terrain: a slope gait expects ``terrain=Slope(slope_deg)``. Where the
    gait's slope and the terrain's planar slope (:func:`terrain_slope`) differ by more than 0.01°,
    this warns (a UserWarning naming both). A flat-ground gait walks any terrain without a warning
    (uneven ground is a disturbance for it)."""
    slope = float(getattr(gait, "slope_deg", 0.0) or 0.0)
    ground = terrain_slope(terrain)
    if slope and abs(slope - ground) > 0.01:
        _warnings.warn(f"terrain: the gait was made for a {slope:g}° slope (terrain=Slope({slope:g})), "
                       f"but the terrain {terrain!r} has a slope of {ground:g}°", UserWarning, stacklevel=3)


class _Ground:
    """h(x) of one copy's ground, m, as its MuJoCo geometry realises it, for the hip height z − h(x):
    a Slope x·tan(a); Steps the level of the stretch; a heightfield (Rough, sums) the linear
    interpolation of its samples (MuJoCo's triangles along x), re-read after each redraw."""

    __slots__ = ("kind", "tan", "at", "levels", "x0", "inv_dx", "heights", "terrain")

    def __init__(self, terrain: Terrain) -> None:
        self.terrain = terrain
        if isinstance(terrain, Slope):
            self.kind, self.tan = 0, math.tan(terrain.angle)
        elif isinstance(terrain, Steps):
            self.kind, self.at, self.levels = 1, list(terrain.at), terrain.levels().tolist()
        elif isinstance(terrain, _Field):
            self.kind = 2
            self.redraw()
        else:
            raise TypeError(f"terrain: no ground height for {terrain!r}")

    def redraw(self) -> None:
        """Re-sample a heightfield's profile (after ``resample``)."""
        grid = self.terrain._grid()
        self.x0, self.inv_dx = float(grid[0]), 1.0 / float(grid[1] - grid[0])
        self.heights = self.terrain._profile(grid).tolist()

    def __call__(self, x: float) -> float:
        if self.kind == 0:
            return x * self.tan
        if self.kind == 1:
            return self.levels[bisect.bisect_right(self.at, x)]
        u = (x - self.x0) * self.inv_dx
        h = self.heights
        k = min(max(int(math.floor(u)), 0), len(h) - 2)
        w = min(max(u - k, 0.0), 1.0)
        return h[k] + w * (h[k + 1] - h[k])


def _float_column(k: int) -> property:
    return property(lambda self: self.f.item(k), lambda self, value: self.f.__setitem__(k, value))


def _int_column(k: int, kind: type = int) -> property:
    return property(lambda self: kind(self.n.item(k)), lambda self, value: self.n.__setitem__(k, value))


class _Copy:
    """One copy's gait state and last-step results as attributes: views of its rows ``f`` and
    ``n`` of :class:`WalkSim`'s float and int state (columns in :mod:`biped_env.walking.kernels`,
    which reads and writes them); the Python disturbance path and ``info`` go through these."""

    __slots__ = ("f", "n", "_nq", "_nv", "_noisy")

    def __init__(self, f: np.ndarray, n: np.ndarray, nq: int, nv: int, noisy: bool) -> None:
        self.f, self.n, self._nq, self._nv, self._noisy = f, n, nq, nv, noisy

    stance = _int_column(wk.STANCE)
    step_count = _int_column(wk.STEP_COUNT)
    touchdown = _int_column(wk.TOUCHDOWN, bool)
    clipped = _int_column(wk.CLIPPED, bool)
    phase = _float_column(wk.PHASE)
    time_in_step = _float_column(wk.TIME_IN_STEP)
    step_length = _float_column(wk.STEP_LENGTH)
    step_duration = _float_column(wk.STEP_DURATION)
    push = _float_column(wk.PUSH)
    x_before = _float_column(wk.X_BEFORE)
    velocity = _float_column(wk.VELOCITY)
    contacts = _float_column(wk.CONTACTS)
    hip = _float_column(wk.HIP)
    pitch = _float_column(wk.PITCH)
    x = _float_column(wk.X)
    foot_contacts = _float_column(wk.FOOT_CONTACTS)
    steady_until = _float_column(wk.STEADY_UNTIL)

    @property
    def q(self) -> list[float]:
        """The last measurement's qpos (m, rad)."""
        return self.f[wk.Q: wk.Q + self._nq].tolist()

    @property
    def v(self) -> list[float]:
        """The last measurement's qvel (m/s, rad/s)."""
        return self.f[wk.Q + self._nq: wk.Q + self._nq + self._nv].tolist()

    @property
    def encoders(self) -> tuple[list[float], list[float]] | None:
        """The encoders' (θ, θ̇) of the last measurement with sensor noise (None: ideal sensors)."""
        if not self._noisy:
            return None
        return self.f[wk.ENC: wk.ENC + 5].tolist(), self.f[wk.ENC + 5: wk.ENC + 10].tolist()

    def clear(self) -> None:
        self.f[:] = 0.0
        self.f[wk.STEADY_UNTIL] = -math.inf
        self.n[:] = 0


def _published(column: int, kind: str = "float", doc: str = "") -> property:
    def get(self: WalkSim) -> np.ndarray:
        if kind == "float":
            return self.float_state[:, column].copy()
        values = self.int_state[:, column].copy()
        return values.astype(bool) if kind == "bool" else values

    return property(get, doc=doc)


class WalkSim(SimCore):
    """N walking bipeds.

    Args:
      config: from :func:`make_walk_config`. disturbances: one Disturbance (or None) per copy.
      backend: "loop" (``mj_step`` on each copy's MjData in turn), "rollout" (every copy a row of
        one MuJoCo batch, one call per step) or "auto" ("rollout" from
        :data:`~biped_env.sim.backends.ROLLOUT_MIN_BATCH` copies on). Same trajectories.
      threads: the rollout backend's physics threads (:func:`biped_env.sim.backends.physics_threads`).

    Attributes:
      model, index: the compiled floor model and its addresses (:class:`FloorIndex`).
      datas: the N MjData. dt: control period, s.
      rows: (N, ROW_SIZE) measurement rows (:mod:`biped_env.walking.row`): obs = rows[:, :WALK_OBS_SIZE],
        the observation rows, with ``views[key]`` (N, …) views into them, and torques =
        rows[:, TORQUE_SLICE] (the torques the motors applied in the last step, action order, N·m),
        ``torque_rows[i]`` its row i.
      float_state (N, ·), int_state (N, 4): the per-copy gait state and last-step results
        (columns in :mod:`biped_env.walking.kernels`; float_state is the front of ``work``,
        whose rest is each copy's z), ``state_rows[i]`` copy i's two rows;
      copies: attribute views of that state (:class:`_Copy`); the arrays below are fresh (N,)
        copies of it:
      true_theta: (N, 5) noise-free θ (rad). stance: (N,) the stance leg (0 or 1).
      phase: (N,) s of the current step (unclipped). time_in_step: (N,) s since the last
        touchdown (or reset). step_count: (N,) touchdowns since reset.
      step_length, step_duration: (N,) of the last completed step (m, s; 0 before the first).
      touchdown: (N,) bool, a touchdown in the last step.
      joint_torque: (N, 4) torques the motors applied in the last step, in action order (N·m).
      push: (N,) the horizontal torso force of the last step (N).
      dist: (N, 5) axis torques of the disturbance in the last step (N·m).
      diverged (= terminated): (N,) bool; reasons: per copy, why (or None); fault: (N,) bool, a
        MuJoCo warning in the last step.
    The core computes no reward: :meth:`measurements` is what the task reads.
    """

    _VIEWS = ("views", "_data_views", "obs", "torques", "torque_rows", "obs_rows", "state_rows", "copies",
              "float_state", "_z", "_z_sensor", "_batch_measurements", "_one_measurement")

    stance = _published(wk.STANCE, "int")
    phase = _published(wk.PHASE)
    time_in_step = _published(wk.TIME_IN_STEP)
    step_count = _published(wk.STEP_COUNT, "int")
    step_length = _published(wk.STEP_LENGTH)
    step_duration = _published(wk.STEP_DURATION)
    touchdown = _published(wk.TOUCHDOWN, "bool")
    push = _published(wk.PUSH)
    clipped = _published(wk.CLIPPED, "bool")

    def __init__(self, config: WalkConfig, disturbances: Sequence[Disturbance | None],
                 backend: str = "loop", threads: int | None = None) -> None:
        self.config = config
        self.num = n = len(disturbances)
        if n < 1:
            raise ValueError("num_envs must be at least 1")
        self.backend = resolve_backend(backend, n)
        self._threads = check_threads(threads)
        # The ground: one deep copy of the terrain per copy (a Rough one carries its drawn profile).
        # A seeded terrain gives every copy its own MjModel (its own heightfield, redrawn at each
        # reset from that copy's generator); any other terrain is one model shared by all.
        self.terrain = config.terrain
        built = copy.deepcopy(self.terrain)
        self.model, self.index = load_floor_model(config.model, None if isinstance(built, Flat) else built,
                                                  config.foot_pad)
        if built.seeded:
            self.terrains = [built] + [copy.deepcopy(built) for _ in range(n - 1)]
            self.models = [self.model] + [copy.deepcopy(self.model) for _ in range(n - 1)]
        else:
            self.terrains, self.models = [built] * n, [self.model] * n
        self._grounds = None if isinstance(built, Flat) else [_Ground(t) for t in self.terrains]
        self.datas = [mujoco.MjData(m) for m in self.models]
        self.frame_skip = config.frame_skip
        self.dt = config.model.timestep * config.frame_skip
        self.disturbances = list(disturbances)
        self.params = config.model.params
        nu = self.model.nu
        self.torque_limit = torque_limits(config.torque_limit, nu)
        self._min_limit = float(self.torque_limit.min())
        self._within_limits = False
        with np.errstate(over="ignore"):
            inv_limit_sq = 1.0 / self.torque_limit**2
        self._inv_limit_sq, self._inv_limit_sq_list = inv_limit_sq, inv_limit_sq.tolist()
        self._batch_shape = (n, nu)
        self._action_shape = (nu,) if n == 1 else (n, nu)
        self.sensors = SensorChain(config.sensor, self.dt, shape=(n, 30))
        # The gait: the shipped one, the one asked for, or the library's for the speed command at t = 0.
        self.speed_command = config.speed_command
        self._stop = None  # the library's stop (with a speed command)
        gait = config.gait
        if self.speed_command is not None:
            from biped_env.gaits.library import speed_range, stop_transition

            self._speed_range = speed_range(0.0)
            self._stop = stop_transition()  # None: no stop in the library, a command of 0 holds its slowest
            gait = self._library_gait(min(max(self.speed_command(0.0), self._speed_range[0]),
                                          self._speed_range[1]))
        self.constraints = VirtualConstraints(gait)
        self.gait = self.constraints.gait
        check_gait_slope(self.gait, self.terrain)
        self.target_speed = self.gait.speed
        idx = self.index
        self._lengths = np.array([link.length for link in self.params.links])
        # The measurement: row i = maps[stance] · z_i (biped_env/walking/row.py), summed by the
        # kernel over the nonzeros of the maps (biped_env/walking/kernels.py).
        zl = self._z_layout = ZLayout(self.model.nq, self.model.nv, self.model.nsensordata)
        # The speed_command row: the command (clipped to the library) with one, else the gait's speed.
        self._command0 = self.target_speed if self.speed_command is None else \
            min(max(self.speed_command(0.0), self._speed_range[0]), self._speed_range[1])
        self._maps = self._speed_maps(self.constraints, self._command0)
        self.rows = np.zeros((n, ROW_SIZE))
        # Per copy, the gait state and the last step's results (columns: biped_env.walking.kernels), then z:
        # ``work`` rows; float_state and _z are views of them.
        self._state_size = wk.float_state_size(self.model.nq, self.model.nv)
        self.work = np.zeros((n, self._state_size + zl.size))
        self.work[:, wk.STEADY_UNTIL] = -math.inf
        self.int_state = np.zeros((n, wk.INT_STATE_SIZE), dtype=np.int64)
        self.dist = np.zeros((n, 5))
        self.stepped = np.ones(n, dtype=bool)
        self._all_stepped = True
        self.fault = np.zeros(n, dtype=bool)  # a MuJoCo warning in the last step
        self.any_fault = False
        self.diverged = np.zeros(n, dtype=bool)
        self.terminated = self.diverged
        self.n_diverged = 0
        self.reasons: list[str | None] = [None] * n
        self.fault_time = np.zeros(n)
        self._zero3 = np.zeros(3)
        self._clean_warnings = bytes(self.datas[0].warning.number.nbytes)
        self._start_qpos, self._start_qvel = self._fixed_point()
        self.start_lift = np.zeros(n)  # m, per copy: how far the start was raised off the terrain
        self._qpos_of = [list(joints) for joints in QPOS_OF]
        self._length_list = self._lengths.tolist()
        self._accel = slice(idx.accel_adr, idx.accel_adr + 30)
        self._current = slice(idx.current_adr, idx.current_adr + 4)
        self._ideal = self.sensors.ideal
        self._consts, self._iconsts = self._kernel_constants()
        # Per copy, the kernels' constants of its current gait (a speed command switches them).
        self._copy_consts = [(self._consts, self._iconsts)] * n
        self._copy_speed = [self._command0] * n
        self._switch_cache: dict[float | str, tuple[np.ndarray, np.ndarray]] = {}
        self._copy_mode = [_WALKING] * n  # per copy: walking, on the stop step, standing
        # The rollout backend: every copy's physics as a row of one MuJoCo batch (sim/backends.py),
        # stepped in one call; the MjData are brought up to date only where needed (:meth:`sync`).
        self._physics = (StateBatch(self.models, self.datas, self.frame_skip, self._threads)
                         if self.backend == "rollout" else None)
        self._restarted = True  # a copy was reset since the last rollout step (its clock is 0)
        self._disturbed = [i for i, dist in enumerate(self.disturbances) if dist is not None]
        # Every copy on one gait: the rollout step's actuation, sensor chain and measurement each
        # in one compiled call over the batch (walk_actuate_rows, SensorChain.process,
        # walk_measure_rows).
        self._rows_kernels = self.speed_command is None
        self._axes = (np.zeros((n, 5)), np.zeros((n, 5)))  # θ, θ̇ of the batch's encoders (noisy)
        self._no_blowups = np.zeros(n, dtype=bool)
        self._no_warnings = np.zeros(self.datas[0].warning.number.shape, dtype=np.int32)
        self._warned = self._no_warnings.copy()
        self._warned[0] = 1  # (a blown copy's counts for walk_measure: any nonzero one)
        self._bind_views()

    # ------------------------------------------------------------------ gaits
    def _speed_maps(self, constraints: VirtualConstraints, speed: float) -> np.ndarray:
        """The row maps of ``constraints`` with the ``speed_command`` row = speed (m/s)."""
        maps = row_maps(self.index, self._z_layout, constraints)
        maps[:, WALK_OBS_SLICES["speed_command"].start, self._z_layout.features] = speed  # × the 1 of z
        return maps

    @staticmethod
    def _library_gait(speed: float):
        from biped_env.gaits.library import library_gait

        return library_gait(speed)

    def _switch_gait(self, i: int, t: float) -> None:
        """At copy i's touchdown: the next step's gait from the speed command (biped_env.gaits.command).
        The task's target speed stays the first gait's. A command of 0 with the library's stop: at the
        stop's gait speed the next step is the stop step, after it the standing reference for good
        (``speed_command`` observation 0 on both)."""
        mode = self._copy_mode[i]
        if mode == _STANDING:
            return
        stop = self._stop
        if mode == _STOPPING:  # the stop step's touchdown: stand
            self._copy_consts[i], self._copy_mode[i] = self._transition_constants("standing"), _STANDING
            return
        if stop is not None and self.speed_command(t) == 0.0 and abs(self._copy_speed[i] - stop.speed) < 1e-6:
            self._copy_consts[i], self._copy_mode[i] = self._transition_constants("stop"), _STOPPING
            self._copy_speed[i] = 0.0
            return
        speed = self.speed_command.next_speed(self._copy_speed[i], t, *self._speed_range,
                                              stop=None if stop is None else stop.speed)
        key = round(speed, 9)
        if key == round(self._copy_speed[i], 9):
            return
        if key not in self._switch_cache:
            constraints = VirtualConstraints(self._library_gait(key))
            saved = self.constraints, self._maps
            self.constraints = constraints
            self._maps = self._speed_maps(constraints, key)
            self._switch_cache[key] = self._kernel_constants()
            self.constraints, self._maps = saved
        self._copy_consts[i] = self._switch_cache[key]
        self._copy_speed[i] = speed

    def _transition_constants(self, which: str) -> tuple[np.ndarray, np.ndarray]:
        """The kernels' constants of the stop step (``"stop"``) or the standing reference
        (``"standing"``), cached; their ``speed_command`` row is 0."""
        key = f"transition {which}"
        if key not in self._switch_cache:
            gait = self._stop.step if which == "stop" else self._stop.standing
            saved = self.constraints, self._maps
            self.constraints = VirtualConstraints(gait)
            self._maps = self._speed_maps(self.constraints, 0.0)
            self._switch_cache[key] = self._kernel_constants()
            self.constraints, self._maps = saved
        return self._switch_cache[key]

    def commanded_speed(self, i: int = 0) -> float:
        """The speed of copy i's current gait, m/s (the ``speed_command`` observation)."""
        return self._copy_speed[i]

    def _kernel_constants(self) -> tuple[np.ndarray, np.ndarray]:
        """The constants of the kernels (float and int columns of biped_env/walking/kernels.py)."""
        cfg, zl = self.config, self._z_layout
        consts = np.zeros(wk.N_CONSTS)
        consts[wk.C_DT] = self.dt
        consts[wk.C_MIN_STEP_TIME] = cfg.min_step_time
        consts[wk.C_THETA_PLUS] = self.constraints.theta_plus
        consts[wk.C_INV_SPAN] = self.constraints.inv_span
        consts[wk.C_LIMIT: wk.C_LIMIT + 4] = self.torque_limit
        consts[wk.C_LENGTH: wk.C_LENGTH + 5] = self._lengths
        weight = self.body_weight
        pad = cfg.foot_pad
        if pad is None:  # the rigid contact: the switch closed exactly while the foot has a contact
            consts[wk.C_F_ON], consts[wk.C_F_OFF] = 0.0, RIGID_SWITCH_OFF
        else:
            consts[wk.C_F_ON], consts[wk.C_F_OFF] = pad.switch_on * weight, pad.switch_off * weight
        iconsts = np.zeros(wk.N_ICONSTS, dtype=np.int64)
        iconsts[wk.I_CONTACT: wk.I_CONTACT + 2] = self.index.contact_adr[:2]
        # The switch's input: the touch sensor's normal force (N) with a pad; for the rigid contact
        # the contact sensor's count of contacts (the switch closed exactly while the foot has one).
        switch_input = self.index.contact_adr if pad is None else self.index.touch_adr
        iconsts[wk.I_TOUCH: wk.I_TOUCH + 2] = switch_input[:2]
        iconsts[wk.I_QPOS_OF: wk.I_QPOS_OF + 10] = np.ravel(QPOS_OF)
        iconsts[wk.I_MOTOR_OF: wk.I_MOTOR_OF + 8] = np.ravel(MOTOR_OF)
        iconsts[wk.I_Z_QPOS], iconsts[wk.I_Z_FEATURES] = zl.qpos.start, zl.features
        iconsts[wk.I_TORQUE], iconsts[wk.I_TORQUE + 1] = TORQUE_SLICE.start, TORQUE_SLICE.stop
        iconsts[wk.I_NOISY] = 0 if self._ideal else 1
        iconsts[wk.I_STATE_SIZE] = self._state_size
        vc = self.constraints
        return wk.pack_constants(consts, iconsts, self._maps, np.array([vc._s_table, vc._pdd_table]))

    # ------------------------------------------------------------------ copies
    def _bind_views(self) -> None:
        """The observation and torque views of ``rows``, and per copy the MjData arrays the step
        reads and writes (qpos, qvel, sensordata, ctrl, warning counts) with the parts of its z
        and its row, bound once: reading an MjData attribute builds a new array each time."""
        self.obs = self.rows[:, :WALK_OBS_SIZE]
        self.torques = self.rows[:, TORQUE_SLICE]
        self.torque_rows = list(self.torques)  # per copy, bound once
        self.obs_rows = list(self.obs)
        self.views = {key: self.obs[:, sl].reshape((self.num, *WALK_OBS_LAYOUT[key][0]))
                      for key, sl in WALK_OBS_SLICES.items()}
        zl = self._z_layout
        self.float_state = self.work[:, :self._state_size]
        self._z = self.work[:, self._state_size:]
        self._z_sensor = self._z[:, zl.sensor]  # (N, nsensordata): the readings the rows are made of
        self.state_rows = list(zip(self.float_state, self.int_state, strict=True))  # per copy
        self.copies = [_Copy(f, n, self.model.nq, self.model.nv, not self._ideal) for f, n in self.state_rows]
        fs = self.float_state  # the task's measurements of every copy, as views of the state
        self._batch_measurements = WalkMeasurements(
            BATCH, self.num, fs[:, wk.VELOCITY], self.target_speed, fs[:, wk.HIP], fs[:, wk.PITCH],
            fs[:, wk.CONTACTS], fs[:, wk.FOOT_CONTACTS], fs[:, wk.U: wk.U + 4], self._inv_limit_sq,
            self.fault, False)
        # copy 0's in Python numbers, its fields rewritten by measurement_one each step
        self._one_measurement = WalkMeasurements(ONE, 1, 0.0, self.target_speed, 0.0, 0.0, 0.0, 0.0, [],
                                                 self._inv_limit_sq_list, False, False)
        self._data_views = [
            (d, d.qpos, d.qvel, d.sensordata, d.ctrl, d.warning.number, z[zl.sensor], row, work, n)
            for d, z, row, work, n in zip(self.datas, self._z, self.rows, self.work, self.int_state,
                                          strict=True)]

    @property
    def body_weight(self) -> float:
        """The robot's weight m·|g|, N (the contact switches' thresholds are fractions of it)."""
        mass = self.model.body_subtreemass[self.index.torso_body_id]
        return float(mass * np.linalg.norm(self.model.opt.gravity))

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
        θ = A·(pitch, hip_st, knee_st, hip_sw, knee_sw) (docs/walking.md; theta_from_joint)."""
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
        d, model = self.datas[i], self.models[i]
        if self.terrains[i].seeded:  # a new ground from the copy's generator, before the reset noise
            self.terrains[i].resample(model, rng)
            self._grounds[i].redraw()
            if self._physics is not None:
                self._physics.models_changed()
        mujoco.mj_resetData(model, d)
        d.qpos[:] = self._start_qpos
        d.qvel[:] = self._start_qvel * qvel_scale
        if self._grounds is not None:
            self._lift_start(i, model, d)
        scale = self.config.reset_noise_scale
        if scale > 0:
            d.qpos[2:7] += rng.uniform(-scale, scale, 5)
            d.qvel[2:7] += rng.uniform(-scale, scale, 5)
        if self.diverged[i]:
            self.n_diverged -= 1
        self.diverged[i] = False
        self.reasons[i] = None
        self.stepped[i] = True
        self.copies[i].clear()
        self._copy_consts[i] = (self._consts, self._iconsts)
        self._copy_speed[i] = self._command0
        self._copy_mode[i] = _WALKING
        self.dist[i] = 0.0
        disturbance = self.disturbances[i]
        if disturbance is not None:
            disturbance.reset(rng, self.dt)
        mujoco.mj_forward(model, d)
        self._measure(i, rng, wk.MODE_RESET)  # x_before = x
        if self._physics is not None:
            self._physics.load(i, d)
            self._restarted = True

    def _lift_start(self, i: int, model: mujoco.MjModel, d: mujoco.MjData) -> None:
        """Raise copy i's start pose until neither foot sphere is below its ground: the fixed point
        has both feet at z = r over x = 0 and x ≈ −0.37 m, and ground higher behind the start (a
        downhill slope: h(−0.37) = 13 mm at −2°) would bury the trailing foot. The lift
        Δz = max(0, maxⱼ h(xⱼ) + r − zⱼ) (m) drops the robot onto its stance foot in the first ms;
        ``start_lift[i]`` records it (0 wherever the ground behind is not higher, e.g. uphill)."""
        mujoco.mj_kinematics(model, d)
        feet = d.site_xpos[self.index.foot_site_ids]
        ground = self._grounds[i]
        lift = max(0.0, *(ground(float(x)) + self.index.foot_radius - float(z) for x, _, z in feet))
        d.qpos[1] += lift
        self.start_lift[i] = lift

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray, rngs: Sequence[np.random.Generator],
             skip: np.ndarray | None = None) -> None:
        """Advance every copy that has not fallen (and is not in ``skip``) by one control period.

        ``actions``: (N, 4) from :meth:`check_actions`, in action order (stance knee, stance hip,
        swing hip, swing knee), N·m.
        Results: the task's measurements (:meth:`measurements`), ``terminated`` (ended: a fault
        here, or by the task through :meth:`end`), ``fault``, ``clipped``, ``stepped``, the gait
        state and the observation rows. On the loop backend each copy is stepped in its own
        MjData by :meth:`_step_row` (the same code for N = 1 and N > 1, so a vector env's copy
        follows the single env's trajectory bit for bit); on the rollout backend by
        :meth:`_step_rollout`, every copy's physics in one batch call, the same laws per copy.
        """
        self._clear_faults()
        self._mark_stepped(skip)
        stepped = self.stepped
        if self._physics is not None:
            self._step_rollout(actions, rngs, stepped)
            return
        for i, action in enumerate(actions):
            if stepped[i]:
                self._step_row(i, action, rngs[i])

    def _step_rollout(self, actions: np.ndarray, rngs: Sequence[np.random.Generator],
                      stepped: np.ndarray) -> None:
        """The rollout backend's step: every stepping copy's action into its row's controls, its
        disturbance into its row's applied forces, one batch call for the physics, then each copy's
        measurement as on the loop backend (:meth:`_after_physics`). A copy's first step of an
        episode (t = 0, where the clock cannot tell a blow-up) is taken in its own MjData
        (:meth:`_step_row`) and loaded back into its row."""
        physics = self._physics
        everyone = self._all_stepped
        if self._restarted:
            at_zero = physics.time == 0.0
            fresh = at_zero & stepped
            self._restarted = bool((at_zero & ~stepped).any())  # (reset copies held this step)
            if fresh.any():
                for i in np.flatnonzero(fresh).tolist():
                    self._step_row(i, actions[i], rngs[i])
                    if not self.diverged[i]:
                        physics.load(i, self.datas[i])
                stepped = stepped & ~fresh
                everyone = False
        if everyone and self._rows_kernels:
            self._step_rollout_rows(actions, rngs)
            return
        rows = range(self.num) if everyone else np.flatnonzero(stepped).tolist()
        if not rows:
            return
        ctrl, qfrc, times = physics.ctrl, physics.qfrc_applied, physics.time
        for i in rows:
            f, n = self.state_rows[i]
            consts, iconsts = self._copy_consts[i]
            if _actuate(actions[i], consts, iconsts, f, n, ctrl[i]):
                self.check_actions(actions[i])  # a NaN or an infinity: raises, nothing was written
            if self.disturbances[i] is not None:
                self._disturb_row(i, times.item(i), qfrc[i])
        blown = physics.step(None if everyone else np.asarray(rows, dtype=np.int32))
        blown_set = () if blown is None else set(blown.tolist())
        t0 = physics.before
        qpos, qvel, sens, ncon = physics.qpos, physics.qvel, physics.sensordata, physics.ncon
        for i in rows:
            warnings = self._warned if i in blown_set else self._no_warnings
            self._after_physics(i, rngs[i], int(ncon[i]), qpos[i], qvel[i], sens[i], warnings,
                                i in blown_set, t0.item(i), qfrc[i], times.item(i))

    def _step_rollout_rows(self, actions: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """The rollout step of every copy on one gait: the actuation, the physics, the sensor
        chain (with noise, :meth:`_noisy_rows`) and the measurement each one call over the batch;
        the disturbances, blow-ups and the terrain's hip height copy by copy."""
        physics = self._physics
        consts, iconsts = self._consts, self._iconsts
        if wk.walk_actuate_rows(actions, consts, iconsts, self.work, self.int_state, physics.ctrl):
            self.check_actions(actions, batched=True)  # a NaN or an infinity: raises, nothing written
        if self._disturbed:
            times, qfrc = physics.time, physics.qfrc_applied
            for i in self._disturbed:
                self._disturb_row(i, times.item(i), qfrc[i])
        blown = physics.step()
        mask = self._no_blowups
        if blown is not None:
            mask = mask.copy()
            mask[blown] = True
        if not self._ideal:
            self._noisy_rows(np.flatnonzero(~mask), rngs)
        wk.walk_measure_rows(physics.ncon, physics.qpos, physics.qvel, physics.sensordata, mask, self.work,
                             self.rows, self.int_state, consts, iconsts)
        if blown is not None:
            for i in blown.tolist():
                self._after_physics(i, None, 0, physics.qpos[i], physics.qvel[i], physics.sensordata[i],
                                    self._warned, True, physics.before.item(i), physics.qfrc_applied[i], 0.0)
        if self._grounds is not None:
            for i in range(self.num):
                if not mask[i]:
                    self._above_ground(i, self.state_rows[i][0], self.rows[i])

    def _noisy_rows(self, rows: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """The sensor chain on the readings of copies ``rows`` (int64) after a rollout step, as
        :meth:`_noisy_readings` does copy by copy: the batch's sensordata into z's sensor part, the
        accelerometers and currents processed there, the encoders on the true (θ, θ̇)
        (:func:`walk_kernels.walk_true_axes`) into ``ENC``; in one pass of the chain
        (:meth:`SensorChain.process`: the same readings and chain state), else copy by copy."""
        physics, z = self._physics, self._z_sensor
        z[rows] = physics.sensordata[rows]
        theta, rates = self._axes
        wk.walk_true_axes(physics.qpos, physics.qvel, self.int_state, self._iconsts, rows, theta, rates)
        if self.sensors.process(theta, rates, z[:, self._accel], z[:, self._current], rngs, rows):
            f = self.float_state
            f[rows, wk.ENC: wk.ENC + 5] = theta[rows]
            f[rows, wk.ENC + 5: wk.ENC + 10] = rates[rows]
            return
        for i in rows.tolist():
            f, n = self.state_rows[i]
            self._noisy_readings(i, rngs[i], f, n, physics.qpos[i], physics.qvel[i], physics.sensordata[i],
                                 self._data_views[i][6])

    def _disturb_row(self, i: int, t: float, qfrc: np.ndarray) -> None:
        """Copy i's disturbance for the coming step (the rollout backend: into its row's applied
        forces ``qfrc``; ``t`` its clock, s)."""
        c, disturbance = self.copies[i], self.disturbances[i]
        disturbance.observe_phase(t, c.step_count, c.phase)
        self._apply_disturbance(i, c, disturbance, t, qfrc)

    @property
    def all_stepped(self) -> bool:
        """Whether every copy was advanced in the last step."""
        return self._all_stepped

    def measurements(self) -> WalkMeasurements:
        """The last step's measurements of every copy (views of the state)."""
        m = self._batch_measurements
        m.any_fault = self.any_fault
        return m

    def measurement_one(self, state: list[float] | None = None) -> WalkMeasurements:
        """Copy 0's measurements of its last step in Python numbers (``state``: its float state
        row as a list, read here when not given). One object, rewritten at each call."""
        if state is None:
            state = self.float_state[0].tolist()
        m = self._one_measurement
        m.forward_velocity, m.hip_height, m.pitch = state[wk.VELOCITY], state[wk.HIP], state[wk.PITCH]
        m.contacts, m.foot_contacts = state[wk.CONTACTS], state[wk.FOOT_CONTACTS]
        m.torque = state[wk.U: wk.U + 4]
        m.fault = m.any_fault = self.any_fault
        return m

    def step_one(self, action: Any, rng: np.random.Generator) -> bool:
        """:meth:`step` for a single copy (N = 1): ``action`` the four joint torques (N·m), any
        value :meth:`check_actions` accepts, checked here (a bad one raises ValueError and leaves
        the state alone). Returns whether the copy was stepped (False: it had ended; results in
        ``copies[0]`` and :meth:`measurement_one`)."""
        if (type(action) is not np.ndarray or action.dtype is not _FLOAT64
                or action.shape != self._action_shape):
            action = self.check_actions(action)
        if self.n_diverged:
            self.check_actions(action)  # a NaN or inf raises even after the fall
            self.stepped[0] = False
            self._all_stepped = False
            return False
        self._clear_faults()
        self._step_row(0, action, rng)
        return True

    def _step_row(self, i: int, action: np.ndarray, rng: np.random.Generator) -> None:
        """Copy i's step: the (clipped) action into MjData's ctrl (:func:`walk_kernels.walk_actuate`),
        the disturbance, the physics, then :func:`walk_kernels.walk_measure` (measure, touchdown,
        the task's measurements). ``action``: (4,) float64, N·m; a NaN or inf raises ValueError
        before anything changes."""
        d, qpos, qvel, sensordata, ctrl, warnings, z_sensor, row, f, n = self._data_views[i]
        consts, iconsts = self._copy_consts[i]
        if _actuate(action, consts, iconsts, f, n, ctrl):
            self.check_actions(action)  # a NaN or an infinity: raises, nothing was written
        disturbance = self.disturbances[i]
        if disturbance is not None:
            c = self.copies[i]
            disturbance.observe_phase(d.time, c.step_count, c.phase)
            self._apply_disturbance(i, c, disturbance, d.time, d.qfrc_applied)
        t0 = d.time
        model = self.models[i]
        if self.frame_skip == 1:  # positional: pybind11's keyword parsing costs ~0.2 µs
            mujoco.mj_step(model, d)
        else:
            mujoco.mj_step(model, d, nstep=self.frame_skip)
        self._after_physics(i, rng, d.ncon, qpos, qvel, sensordata, warnings,
                            not self._ideal and warnings.tobytes() != self._clean_warnings, t0,
                            d.qfrc_applied, d.time)

    def _after_physics(self, i: int, rng: np.random.Generator, ncon: int, qpos: np.ndarray, qvel: np.ndarray,
                       sensordata: np.ndarray, warnings: np.ndarray, warned: bool, t0: float,
                       qfrc: np.ndarray, t: float) -> None:
        """Copy i after its physics (either backend): :func:`walk_kernels.walk_measure` on its
        readings (``ncon``, ``qpos``, ``qvel``, ``sensordata``; ``warnings`` its MuJoCo warning
        counts, ``warned`` whether they show one, needed only with sensor noise), or the fault of
        a blown-up step (``t0``: the step's start, s; ``qfrc`` its applied forces, cleared); then a
        speed command's gait switch at a touchdown (``t``: the clock after the step, s) and the
        hip height over the terrain."""
        _, _, _, _, _, _, z_sensor, row, f, n = self._data_views[i]
        consts, iconsts = self._copy_consts[i]
        if self._ideal:  # the kernel checks MuJoCo's warnings first
            verdict = _measure(wk.MODE_STEP, ncon, qpos, qvel, sensordata, warnings, f, row, n,
                               consts, iconsts)
        elif warned:  # before the sensor chain draws noise
            verdict = wk.MUJOCO_WARNING
        else:
            self._noisy_readings(i, rng, f, n, qpos, qvel, sensordata, z_sensor)
            verdict = _measure(wk.MODE_STEP, ncon, qpos, qvel, sensordata, warnings, f, row, n,
                               consts, iconsts)
        if verdict == wk.MUJOCO_WARNING:  # NaN/huge state: MuJoCo reset it (a fault)
            self._fault(i, "mujoco_warning")
            self.fault_time[i] = t0 + self.dt
            qfrc[:] = 0.0
            f[wk.STEADY_UNTIL] = -math.inf
        else:
            if self.speed_command is not None and n[wk.TOUCHDOWN]:
                self._switch_gait(i, t)
            if self._grounds is not None:
                self._above_ground(i, f, row)

    def _above_ground(self, i: int, f: np.ndarray, row: np.ndarray) -> None:
        """Copy i's hip height above the ground under the hip, z − h(x) (m): in the task's
        measurement (``HIP``) and the observation's ``hip_height`` (flat ground: z itself, untouched)."""
        h = self._grounds[i](f.item(wk.X))
        f[wk.HIP] = f.item(wk.HIP) - h
        row[_HIP_ROW] = row.item(_HIP_ROW) - h

    # ------------------------------------------------------------------ disturbances
    def _apply_disturbance(self, i: int, c: _Copy, disturbance: Disturbance, t: float,
                           qfrc: np.ndarray) -> None:
        """Copy i's applied forces for the coming step (``t``: its clock, s; ``qfrc``: its applied
        generalized forces, its MjData's or its batch row's): axis torques d on θ (stance-relative)
        as generalized forces Aᵀ·d on (pitch, hip_st, knee_st, hip_sw, knee_sw), plus a torso
        push as Jᵀ·F at the torso's CoM (the kinematics from the copy's MjData, :meth:`sync`)."""
        if t < c.steady_until:
            return
        torque = disturbance.axis_torque(t)
        force = disturbance.torso_force(t)
        c.steady_until = disturbance.constant_until(t) if force is None else -math.inf
        dist = self.dist[i]
        dist[:] = torque
        qfrc[:] = 0.0
        d1, d2, d3, d4, d5 = dist.tolist()
        # θ = A·(pitch, hip_st, knee_st, hip_sw, knee_sw): columns of A summed by rows of d.
        qfrc[self._qpos_of[c.stance]] = (d1 + d2 + d3 + d4 + d5, d1 + d2, d1, d4 + d5, d5)
        c.push = 0.0 if force is None else float(force[0])
        if force is not None:
            model, d = self.models[i], self.sync(i)
            mujoco.mj_kinematics(model, d)
            mujoco.mj_comPos(model, d)
            body = self.index.torso_body_id
            mujoco.mj_applyFT(model, d, force, self._zero3, d.xipos[body], body, qfrc)

    # ------------------------------------------------------------------ measurement
    def _measure(self, i: int, rng: np.random.Generator | None, mode: int) -> None:
        """Copy i's measurement row from its MjData, relabelled by the stance flag, in ``mode``
        (:data:`walk_kernels.MODE_RESET` here; the step measures in :meth:`_step_row`)."""
        d, qpos, qvel, sensordata, _, warnings, z_sensor, row, f, n = self._data_views[i]
        if not self._ideal:
            self._noisy_readings(i, rng, f, n, qpos, qvel, sensordata, z_sensor)
        consts, iconsts = self._copy_consts[i]
        _measure(mode, d.ncon, qpos, qvel, sensordata, warnings, f, row, n, consts, iconsts)
        if self._grounds is not None:
            self._above_ground(i, f, row)

    def _noisy_readings(self, i: int, rng: np.random.Generator | None, f: np.ndarray, n: np.ndarray,
                        qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray,
                        z_sensor: np.ndarray) -> None:
        """The sensor chain on copy i's readings: the accelerometers and currents in place in
        z's sensor part (physical order), the encoders on the true (θ, θ̇) (axis order) into
        the copy's float state (``ENC``: rad, rad/s), for :func:`walk_kernels.walk_measure`."""
        z_sensor[:] = sensordata
        theta, rates = self._true_state(qpos.tolist(), qvel.tolist(), int(n[wk.STANCE]))
        enc, enc_rate = np.array([theta]), np.array([rates])
        self.sensors.encoder(enc, enc_rate, [rng])
        self.sensors.accelerometer(z_sensor[None, self._accel], [rng], slice(i, i + 1))
        self.sensors.current(z_sensor[None, self._current], [rng])
        f[wk.ENC: wk.ENC + 5] = enc[0]
        f[wk.ENC + 5: wk.ENC + 10] = enc_rate[0]

    # ------------------------------------------------------------------ ground truth
    def clock(self, i: int) -> float:
        """Copy i's physics time, s."""
        return self.datas[i].time if self._physics is None else self._physics.time.item(i)

    def times(self) -> np.ndarray:
        """Simulation time of each copy, s, shape (N,) (at a MuJoCo-warning fault: the fault's
        time, not MuJoCo's reset clock)."""
        if self._physics is not None and not self.n_diverged:
            return self._physics.time.copy()
        return super().times()

    def sync(self, i: int) -> mujoco.MjData:
        """Copy i's MjData with its state (the loop backend steps the MjData themselves; the
        rollout backend copies its row in: the state only, derived fields need mj_kinematics)."""
        d = self.datas[i]
        if self._physics is not None:
            self._physics.store(i, d)
        return d

    def foot_positions(self, i: int = 0) -> np.ndarray:
        """World (x, z) of each foot sphere's centre (legs 0, 1), m, shape (2, 2)."""
        d = self.sync(i)
        mujoco.mj_kinematics(self.models[i], d)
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
