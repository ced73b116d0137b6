"""The simulation core: N independent pinned bipeds stepped together.

:class:`BipedSim` owns one MjModel and N MjData, the motors, sensors, disturbances and the
reference. Every array it holds has a leading batch dimension N. The single environment
(:class:`biped_env.pinned.env.Biped5AFCEnv`) is this core with N = 1, and the vector environment
(:class:`biped_env.pinned.vector.Biped5AFCVectorEnv`) is the same core with N > 1, so the two give
bit-identical trajectories by construction.

Per control step, for each copy: current command I = τ/Km (eq. 9) with τ clipped to the torque
limit, the disturbance's axis torques d applied to the joints as Aᵀ·d (and a torso push as a
body force; :mod:`biped_env.sim.forces`), ``mj_step`` × frame_skip (:mod:`biped_env.sim.backends`),
then the sensors are read (:mod:`biped_env.sim.measure`): encoders (θ = A·q), the accelerometer
pairs (α = Δa_x / spacing, docs/model.md) and the motor-current sensors. The core computes no
reward: it publishes the measurements (:class:`PinnedMeasurements`) that the env's task
(:mod:`biped_env.pinned.task`) combines.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import mujoco
import numpy as np

from biped_env.model.axes import AxisMap
from biped_env.pinned.model import ModelIndex, load_model
from biped_env.sim import kernels
from biped_env.sim.backends import LoopStepping, RolloutStepping, check_threads, resolve_backend
from biped_env.sim.base import SimCore
from biped_env.sim.config import SimConfig, torque_limits
from biped_env.sim.foot_reaction import NO_PUSH
from biped_env.sim.forces import DisturbanceForces
from biped_env.sim.layout import N_ACCEL, OBS_LAYOUT, OBS_SIZE, OBS_SLICES, DataViews, pair_view
from biped_env.sim.measure import Measurement
from biped_env.sim.sensors import SensorChain
from biped_env.sim.task import BATCH, ONE
from biped_env.world.disturbances import Disturbance, PulseBatch, PulseTrain
from biped_env.world.references import times_evaluator

__all__ = ["BipedSim", "PinnedMeasurements"]

_NO_WRENCH = np.zeros((0, 9))  # (kernels.measured_step: no ground reaction wanted)


class PinnedMeasurements:
    """What the pinned core measures after a step, for its task (:mod:`biped_env.pinned.task`).

    For a batch (:meth:`BipedSim.measurements`) the fields are views of the core's (N, …)
    arrays, valid until the next step; for one copy (:meth:`BipedSim.measurement_one`) Python
    floats, bools and lists. ``xp``: their namespace (:mod:`biped_env.sim.task`); ``num``: N.

    Fields: ``tracking_error`` (N, 5) θ̄ − θ, rad; ``theta`` (N, 5) the true θ, rad;
    ``theta_extent`` (N,) maxₖ |θₖ|, how far the furthest link is from the vertical, rad; ``torque``
    (N, nu) the applied (clipped) torque commands, N·m; ``inv_torque_limit_sq`` (nu,)
    1/limit², 1/(N·m)²; ``fault`` (N,) bool, a MuJoCo warning or a non-finite observation in
    this step (the copy ends in the core; its fields are the last valid ones) and ``any_fault``.
    """

    __slots__ = ("xp", "num", "tracking_error", "theta", "theta_extent", "torque", "inv_torque_limit_sq",
                 "fault", "any_fault")

    def __init__(self, xp: Any, num: int, tracking_error: Any, theta: Any, theta_extent: Any, torque: Any,
                 inv_torque_limit_sq: Any, fault: Any, any_fault: bool) -> None:
        self.xp, self.num = xp, num
        self.tracking_error, self.theta, self.theta_extent = tracking_error, theta, theta_extent
        self.torque = torque
        self.inv_torque_limit_sq, self.fault, self.any_fault = inv_torque_limit_sq, fault, any_fault

# Views (into MjData, the observation buffer or the rollout's arrays): not pickled, rebuilt.
_VIEW_NAMES = ("_data_views", "views", "_accel", "_pack_all", "_batch_measurements", "_row0",
               "_qfrc_rows_dof", "_theta_ref", "_rollout_all", "_out_last", "_out_time", "_state_time",
               "_fused_args")


class BipedSim(SimCore, LoopStepping, RolloutStepping, DisturbanceForces, Measurement):
    """N copies of the biped. All public arrays are (N, …) and are overwritten in place.

    Args:
      config: from :func:`make_sim_config`.
      disturbances: one Disturbance (or None) per copy; each copy owns its object.
      threads: the rollout backend's physics threads: None (default) = the calling thread below
        :data:`~biped_env.sim.backends.ROLLOUT_THREADED_BATCH` copies, one per core from there;
        0 or 1 = the calling thread; k > 1 = a pool of k. Same trajectories.
      backend: "loop" (``mj_step`` on each copy's MjData in turn) or "rollout" (all copies in
        one ``mujoco.rollout`` call, in C); "auto" takes "rollout" from
        :data:`~biped_env.sim.backends.ROLLOUT_MIN_BATCH` copies on. Both give the same trajectories.

    Attributes:
      model, index: the compiled model and its addresses.
      datas: the N MjData.
      dt: control period, s.
      obs: (N, OBS_SIZE) measurement buffer; ``views[key]`` are (N, …) views into it.
      true_theta: (N, 5) noise-free θ (rad). err: (N, 5) θ̄ − θ (rad).
      dist: (N, 5) axis torques of the disturbance applied in the last step (N·m).
      joint_torque: (N, 5) torques the motors applied in the last step (N·m).
      push_force: (N, 3) force of a torso push in the last step (N, world frame; 0 without one).
      diverged: (N,) bool; reasons: per copy, why it diverged (or None); fault: (N,) bool, the
        copies whose simulation failed in the last step.
    """

    def __init__(self, config: SimConfig, disturbances: Sequence[Disturbance | None],
                 backend: str = "loop", threads: int | None = None) -> None:
        self.config = config
        self.num = len(disturbances)
        if self.num < 1:
            raise ValueError("num_envs must be at least 1")
        self.model, self.index = load_model(config.model)
        self.datas = [mujoco.MjData(self.model) for _ in range(self.num)]
        self.frame_skip = config.frame_skip
        self.dt = config.model.timestep * config.frame_skip
        self.disturbances = list(disturbances)
        self._any_disturbance = any(d is not None for d in self.disturbances)
        self.reference = config.reference
        # The action bounds: the given limit, or the motors' (N·Km·peak current) where smaller.
        motors = config.model.actuators.take(self.index.actuated_joints, 5)
        self.torque_limit = np.minimum(torque_limits(config.torque_limit, self.model.nu),
                                       motors.joint_torque_limit(self.model.nu))
        n, nu = self.num, self.model.nu
        self.sensors = SensorChain(config.sensor, self.dt, shape=(n, N_ACCEL))
        idx: ModelIndex = self.index
        self._a = idx.axis_from_joint.copy()
        self.axes = AxisMap(self._a)
        self._ankle_column = np.ascontiguousarray(self._a[:, 0])  # (Aᵀ·d)_ankle = Σ_k A[k, 0]·d_k
        self._km = idx.motor_constant.copy()
        self._inv_spacing = 1.0 / idx.accel_spacing
        self._neg_limit = -self.torque_limit
        self._min_limit = float(self.torque_limit.min())
        self._within_limits = False
        self._any_clipped = False
        with np.errstate(over="ignore"):  # a limit beyond 1e154 N·m: its (unused) weight is 0
            self._inv_limit_sq = 1.0 / self.torque_limit**2
        self._inv_limit_sq_list = self._inv_limit_sq.tolist()
        self._actuated = list(idx.actuated_joints)
        self._actuated_index = np.array(self._actuated, dtype=np.int64)  # (kernels.measure_any)
        self._all_actuated = len(self._actuated) == 5
        self._constant_reference = bool(getattr(self.reference, "constant", False))
        # θ̄ rows at many clocks in one call (MinimumJerk.at_times), where the reference has it
        self._reference_at_times = times_evaluator(self.reference)
        self.obs = np.zeros((n, OBS_SIZE))
        self.true_theta = np.zeros((n, 5))
        self.err = np.zeros((n, 5))
        self.theta_extent = np.zeros(n)  # rad, maxₖ |θₖ| of each copy
        self.dist = np.zeros((n, 5))
        self.joint_torque = np.zeros((n, 5))
        self.u = np.zeros((n, nu))
        self._batch_shape = (n, nu)
        self._action_shape = (nu,) if n == 1 else (n, nu)
        self._ctrl = np.zeros((n, nu))
        self._qv = np.zeros((n, 2, 5))  # (q, q̇) of each copy, side by side (ViewPack.qv)
        self._qpos, self._qvel = self._qv[:, 0], self._qv[:, 1]
        self._sens = np.zeros((n, self.model.nsensordata))
        self._all_rows = np.arange(n, dtype=np.int64)  # every copy's row (the kernels' rows)
        self._push = np.zeros(self.model.nv)
        self.push_force = np.zeros((n, 3))  # N, world frame: a torso push in the last step
        self._any_push = False
        self._zero3 = np.zeros(3)
        self._steady_until = np.full(n, -math.inf)  # s, see Disturbance.constant_until
        self.diverged = np.zeros(n, dtype=bool)
        self.n_diverged = 0
        self.reasons: list[str | None] = [None] * n
        self.fault_time = np.zeros(n)  # s, when a copy diverged through a MuJoCo warning
        self.fault = np.zeros(n, dtype=bool)  # the copies whose simulation failed in the last step
        self.any_fault = False
        self.stepped = np.ones(n, dtype=bool)
        self._all_stepped = True  # every entry of ``stepped`` is True
        self.terminated = self.diverged  # a copy stays terminated from its divergence to its reset
        self.clipped = np.zeros(n, dtype=bool)
        self._foot_constants = kernels.foot_constants(config.foot)
        # The stance foot's ground reaction of the last step (biped_env.model.foot), computed in each
        # step while ``track_reaction`` (a vector env whose info reports it sets it): N, m, flags.
        self.track_reaction = False
        self.reaction_force = np.zeros((n, 2))
        self.reaction_cop = np.zeros(n)
        self.reaction_flags = np.zeros((2, n), dtype=bool)  # tipping, slipping
        self._accel_adr = slice(idx.accel_adr, idx.accel_adr + N_ACCEL)
        self._current_adr = slice(idx.current_adr, idx.current_adr + nu)
        self._clean_warnings = bytes(self.datas[0].warning.number.nbytes)
        self._ref_span = slice(OBS_SLICES["theta_ref"].start, OBS_SLICES["theta_ddot_ref"].stop)
        cfg = config.sensor
        self._ideal_encoders = cfg.encoder_noise == 0.0 and cfg.encoder_resolution is None
        self._sensors_adjacent = (self._all_actuated and self._current_adr.start == self._accel_adr.stop
                                  and OBS_SLICES["current"].start == OBS_SLICES["accelerometer"].stop)
        self.backend = resolve_backend(backend, n)
        self._threads = check_threads(threads)
        self._runner = None
        self._restarted = True  # some copy is at t = 0 (see _physics_rollout)
        # A batch of pure pulse trains (the paper's disturbance, amplitude/period sweeps) is
        # evaluated in one vectorised call; qfrc_applied is rewritten only where a pulse switches.
        # (Also one copy on the rollout backend: the batch step's path at every N. The single
        # env's step_one applies its disturbance itself.)
        self._pulses = (PulseBatch(self.disturbances) if (n > 1 or self.backend == "rollout") and all(
            type(d) is PulseTrain for d in self.disturbances) else None)
        self._pulse_on = np.zeros(n, dtype=bool)
        self._pulses_slack = -math.inf  # s, see DisturbanceForces._apply_pulses
        self._bind_views()
        self._make_obs_views()
        if self.backend == "rollout":
            self._setup_rollout()

    def _make_obs_views(self) -> None:
        self.views = {key: self.obs[:, sl].reshape((self.num, *OBS_LAYOUT[key][0]))
                      for key, sl in OBS_SLICES.items()}
        self._accel = self.obs[:, OBS_SLICES["accelerometer"]]
        if self._ideal_encoders:  # θ read = true θ: one array, no copy per step
            self.true_theta = self.views["theta"]
        self._row0 = (self.err[0], self.true_theta[0], self.views["theta_ref"][0])
        self._theta_ref = self.views["theta_ref"]
        assert OBS_SLICES["theta"].stop == OBS_SLICES["theta_dot"].start
        self._theta_pair = pair_view(self.obs[:, OBS_SLICES["theta"].start: OBS_SLICES["theta_dot"].stop])
        self._pack_all = self._pack(None)
        self._batch_measurements = PinnedMeasurements(  # views: one object, its any_fault set per step
            BATCH, self.num, self.err, self.true_theta, self.theta_extent, self._ctrl, self._inv_limit_sq,
            self.fault, False)
        # the batch's measurement in compiled loops (kernels.measure_rows), any subset of copies:
        # a serial chain, accelerometers and currents adjacent, copies not read straight from MjData
        self._compiled_measure = (self._pack_all.qv is not None and self._sensors_adjacent
                                  and not self._direct)
        # … and the single env's, read from MjData (kernels.measure_split)
        self._compiled_direct = self._direct and self.axes.chain and self._sensors_adjacent
        # … and with exact sensors and a reference written at reset only, the whole step after
        # the physics (measurement, θ̈, θ̄ − θ, the foot's reaction) in one (kernels.measured_step)
        self._fused_step = (self._compiled_measure and self.sensors.ideal and self._ideal_encoders
                            and self._constant_reference)
        p = self._pack_all
        self._fused_args = (  # measured_step's arrays that stay bound (the others change per step)
            (p.qv, p.sens_accel_current, self._km, p.theta_pair, p.accel_current, p.joint_torque,
             self._inv_spacing, p.theta_ddot, self._theta_ref, self.true_theta, self.err,
             self.theta_extent),
            (self._foot_constants, self.reaction_force, self.reaction_cop, self.reaction_flags))

    def _bind_views(self) -> None:
        """Per-copy views into MjData (views do not survive a deepcopy or pickle)."""
        idx = self.index
        q0, v0 = int(idx.qpos_adr[0]), int(idx.dof_adr[0])
        self._data_views = [
            DataViews(d, d.ctrl, d.qfrc_applied[v0: v0 + 5], d.qpos[q0: q0 + 5], d.qvel[v0: v0 + 5],
                       d.sensordata, d.qfrc_actuator[v0: v0 + 5], d.warning.number)
            for d in self.datas
        ]
        # One copy: read the state and sensors straight from MjData (no per-step copies).
        # Several: copy each MjData's into the batch arrays, then process them together.
        self._direct = self.num == 1 and self.backend == "loop"
        if self._direct:
            views = self._data_views[0]
            self._qpos, self._qvel, self._sens = views.qpos[None], views.qvel[None], views.sens[None]
            self._qv = None
        elif self.backend == "loop":
            self._qpos, self._qvel = self._qv[:, 0], self._qv[:, 1]

    _VIEWS = _VIEW_NAMES

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        if self._ideal_encoders:
            state.pop("true_theta", None)  # a view of the observation buffer
        state["_runner"] = None  # a C thread pool: re-created on unpickling
        for attr in ("_qpos", "_qvel", "_sens", "_qv") if self._direct or self.backend == "rollout" else ():
            state.pop(attr, None)  # views of MjData or of the rollout's outputs
        state.pop("_theta_pair", None)  # a view of the observation buffer
        if not self._direct and self.backend == "loop":
            state.pop("_qpos", None)  # views of _qv
            state.pop("_qvel", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._restore_datas()
        if self.backend == "rollout":
            from mujoco import rollout

            self._runner = rollout.Rollout(nthread=self._nthread)
            self._bind_control()
            self._rollout_output_views()
        self._bind_views()
        self._make_obs_views()

    # ------------------------------------------------------------------ reset
    def reset(self, i: int, rng: np.random.Generator) -> None:
        """Put copy ``i`` at the home pose (plus reset noise) at t = 0 and read its sensors."""
        self.sensors.reset(i)  # first: puts the generator back before the reset draws
        d = self.datas[i]
        mujoco.mj_resetDataKeyframe(self.model, d, self.model.key("home").id)
        scale = self.config.reset_noise_scale
        if scale > 0:
            q0 = int(self.index.qpos_adr[0])
            d.qpos[q0: q0 + 5] += rng.uniform(-scale, scale, 5)
        if self.diverged[i]:
            self.n_diverged -= 1
        self.diverged[i] = False
        self.reasons[i] = None
        self.stepped[i] = True
        self.dist[i] = 0.0
        self.push_force[i] = 0.0
        self.joint_torque[i] = 0.0
        self._reset_disturbance(i, rng)
        mujoco.mj_forward(self.model, d)
        if self._runner is not None:
            mujoco.mj_getState(self.model, d, self._state[i], self._state_spec)
            self._qfrc_rows[i] = 0.0
            self._restarted = True
        self._read(i)
        self._measure(self._pack(i), [rng], reference=True)
        np.subtract(self.views["theta_ref"][i], self.true_theta[i], out=self.err[i])
        self.theta_extent[i] = np.abs(self.true_theta[i]).max()

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray, rngs: Sequence[np.random.Generator],
             skip: np.ndarray | None = None) -> None:
        """Advance every copy that has not diverged (and is not in ``skip``) by one control period.

        Args:
          actions: (N, nu) joint torques, N·m, from :meth:`check_actions`.
          rngs: one generator per copy (sensor noise).
          skip: optional (N,) bool, copies to leave untouched this step (e.g. being reset).

        Results: the measurements (:meth:`measurements`: ``err`` = θ̄ − θ, ``true_theta``, the
        applied torques), ``terminated`` (ended, now or before: a fault here, or by the task
        through :meth:`end`), ``fault`` (the simulation failed in this step: a MuJoCo warning, a
        non-finite observation), ``clipped`` (action saturated) and ``stepped`` (whether the copy
        was advanced). Copies not advanced, or that faulted, keep their last valid observation.
        """
        if self._within_limits:
            u = actions
            if self._any_clipped:
                self.clipped[:] = False
                self._any_clipped = False
        else:
            u = self.u
            kernels.clip_actions(actions, self.torque_limit, u, self.clipped)  # a motor driver saturates
            self._any_clipped = True
        self._ctrl[:] = u  # the motors' gain 1/Km makes the current I_c = τ/Km (eq. 9)
        self._clear_faults()
        everyone = self._mark_stepped(skip)
        stepped = self.stepped
        if self._runner is not None:
            warned = self._physics_rollout(stepped, everyone)
        else:
            warned = self._physics_loop(stepped, everyone)
        if everyone and not warned and self._fused_step:  # the common step: one compiled call
            measuring, reacting = self._fused_args
            kernels.measured_step(
                *measuring, self._ankle_wrench() if self.track_reaction else _NO_WRENCH,
                self.dist, self._ankle_column, self.push_force if self._any_push else NO_PUSH, *reacting)
            return
        if everyone and not warned:  # every copy stepped: measure them together
            self._measure(self._pack_all, rngs)
        elif self._compiled_measure:
            rows = np.flatnonzero(stepped & ~self.diverged)  # the copies that stepped, together
            if len(rows):
                self._measure(self._pack_all, rngs, rows=rows)
        else:
            for i in np.flatnonzero(stepped & ~self.diverged):
                self._measure(self._pack(int(i)), rngs[i: i + 1])
        np.subtract(self._theta_ref, self.true_theta, out=self.err)  # θ̄ − θ, every copy
        np.maximum.reduce(np.abs(self.true_theta), axis=1, out=self.theta_extent)
        if self.track_reaction:
            self._foot_reaction()

    @property
    def all_stepped(self) -> bool:
        """Whether every copy was advanced in the last step."""
        return self._all_stepped

    def measurements(self) -> PinnedMeasurements:
        """The last step's measurements of every copy (views of the core's arrays)."""
        m = self._batch_measurements
        m.any_fault = self.any_fault
        return m

    def measurement_one(self) -> PinnedMeasurements:
        """Copy 0's measurements of its last step in Python numbers (:meth:`step_one`'s)."""
        theta = self._row0[1].tolist()
        return PinnedMeasurements(ONE, 1, self._row0[0].tolist(), theta, max(map(abs, theta)),
                                  self._data_views[0].ctrl.tolist(), self._inv_limit_sq_list,
                                  self.any_fault, self.any_fault)

    def step_one(self, action: np.ndarray, rng: np.random.Generator) -> bool | None:
        """:meth:`step` for a single copy (N = 1): the single env's hot path.

        Returns whether the action was clipped, or None (nothing done) if the copy had ended.
        The measurements are then :meth:`measurement_one`'s.
        """
        d, ctrl, qfrc, _, _, _, _, warn = self._data_views[0]
        if self.n_diverged:
            self.stepped[0] = False
            self._all_stepped = False
            return None
        self._clear_faults()
        a = action
        if self._within_limits:
            u, clipped = a, False
        else:
            u = self.u[0]
            np.minimum(a, self.torque_limit, out=u)  # a motor driver saturates
            np.maximum(u, self._neg_limit, out=u)
            clipped = u.tobytes() != a.tobytes()
        ctrl[:] = u  # the motors' gain 1/Km makes the current I_c = τ/Km (eq. 9)
        disturbance = self.disturbances[0]
        if disturbance is not None:
            self._apply_disturbance(0, disturbance, d, qfrc)
        t0 = d.time
        mujoco.mj_step(self.model, d, nstep=self.frame_skip)
        if warn.tobytes() != self._clean_warnings:  # NaN/huge state: MuJoCo reset its data
            self._fail(0, t0, qfrc)  # a fault: the last valid measurements stay
            return clipped
        self._measure(self._pack_all, (rng,))
        if self.n_diverged:  # non-finite reference (a fault)
            return clipped
        err, true_theta, ref = self._row0
        np.subtract(ref, true_theta, out=err)  # θ̄ − θ
        return clipped

    # ------------------------------------------------------------------ ground truth
    def times(self) -> np.ndarray:
        """Simulation time of each copy, s, shape (N,) (at a MuJoCo-warning fault: the fault's
        time, not MuJoCo's reset clock)."""
        if self._runner is not None and not self.n_diverged:
            return self._state[:, 0].copy()
        return super().times()

    def clock(self, i: int) -> float:
        """Copy i's physics time, s."""
        return float(self._state[i, 0]) if self._runner is not None else self.datas[i].time
