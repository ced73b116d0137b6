"""Stepping backends of the simulation cores: how the N copies' physics is advanced.

* "loop": ``mj_step`` on each copy's own MjData in turn, from Python (:class:`LoopStepping`);
* "rollout": all copies in one call into MuJoCo's C, per control step: the pinned core through
  ``mujoco.rollout`` (:class:`RolloutStepping`), the walking core through MuJoCo's batch
  (:class:`StateBatch`, ``mujoco.batch.Batch``).

Both give the same trajectories. Shared by both cores: the choice of backend
(:func:`resolve_backend`: "auto" takes "rollout" from :data:`ROLLOUT_MIN_BATCH` copies on), the
``threads`` check and the thread rule (:func:`check_threads`, :func:`physics_threads`).
:class:`LoopStepping` and :class:`RolloutStepping` are mixins of
:class:`biped_env.pinned.core.BipedSim`: they read and write its buffers (``_ctrl``, ``_qpos``,
``_qvel``, ``_sens``, ``_state``) and report a copy that blew up through ``_fail``.

Why the walking core does not use ``mujoco.rollout``: a rollout starts every call from a
``mjSTATE_FULLPHYSICS`` row, which does not hold the constraint solver's warm start
(``qacc_warmstart``), and a rollout either zeroes it or takes it as an input it never returns.
The pinned chain has no contacts, so its solver never runs and the warm start is never read; the
floor model's Newton solver starts from it at every contact, and from a zero warm start it lands
on other bits (measured: 1406 of 2000 steps of an AFC-CA walk differ after one rollout step from
the same state). MuJoCo's batch keeps each copy as its ``mjSTATE_INTEGRATION`` row (warm start,
controls and applied forces included) and steps every row in one call, bit-identical to
``mj_step`` on one MjData per copy.
"""

from __future__ import annotations

import functools
import math
import os

import mujoco
import numpy as np

from biped_env.sim import kernels
from biped_env.sim.layout import pair_view

__all__ = ["BACKENDS", "ROLLOUT_MIN_BATCH", "ROLLOUT_THREADED_BATCH", "LoopStepping", "RolloutStepping",
           "StateBatch", "check_threads", "physics_threads", "resolve_backend"]

BACKENDS = ("loop", "rollout", "auto")
# Below this many copies the rollout runs on the calling thread (no pool: ``Rollout(nthread=0)``).
# Between two control steps the Python side (controller, sensors, rewards) runs for tens of µs,
# long enough for a pool's workers to fall asleep, and handing a small batch to a pool and
# waking it costs more than a second core gives back (measured, µs per call at N = 8 / 32,
# CPU time: calling thread 35 / 129, a pool of one 51 / 146, of two 63 / 157; N = 128 with two
# threads on an idle machine: 3.7 → 2.6 µs per model-step). From here on, one thread per core.
ROLLOUT_THREADED_BATCH = 64
# From this many copies on, backend="auto" steps them in one mujoco.rollout call.
ROLLOUT_MIN_BATCH = 8


def resolve_backend(backend: str, n: int) -> str:
    """The backend that steps ``n`` copies: "loop" or "rollout" as given; "auto" = "rollout" from
    :data:`ROLLOUT_MIN_BATCH` copies on, else "loop". ValueError naming ``backend`` otherwise."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "auto":
        return "rollout" if n >= ROLLOUT_MIN_BATCH else "loop"
    return backend


def check_threads(threads: object) -> int | None:
    """``threads`` as given (None, or an int ≥ 0); ValueError naming it otherwise."""
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer))
                                or threads < 0):
        raise ValueError(f"threads must be None or a non-negative integer, got {threads!r}")
    return None if threads is None else int(threads)


def physics_threads(threads: int | None, n: int) -> int:
    """Threads of the rollout backend's pool for ``n`` copies; 0 = the calling thread, no pool.
    None: the calling thread below :data:`ROLLOUT_THREADED_BATCH` copies, one per core from there;
    0 or 1: the calling thread; k > 1: k."""
    if threads is None:
        return 0 if n < ROLLOUT_THREADED_BATCH else max(1, os.cpu_count() or 1)
    return 0 if threads <= 1 else threads


class LoopStepping:
    """The "loop" backend: one ``mj_step`` call per copy (and the fault handling both share)."""

    def _physics_loop(self, stepped: np.ndarray, everyone: bool) -> bool:
        """mj_step each copy's own MjData in turn; True if a copy diverged."""
        model, nstep, clean = self.model, self.frame_skip, self._clean_warnings
        warned = False
        pulses = self._pulses is not None
        if pulses:
            self._apply_pulses(stepped, lambda: np.array([d.time for d in self.datas]),
                               [views.qfrc for views in self._data_views])
        for i, (d, ctrl, qfrc, qpos, qvel, sens, _, warn) in enumerate(self._data_views):
            if not everyone and not stepped[i]:
                continue
            ctrl[:] = self._ctrl[i]
            disturbance = self.disturbances[i]
            if disturbance is not None and not pulses:
                self._apply_disturbance(i, disturbance, d, qfrc)
            t0 = d.time
            mujoco.mj_step(model, d, nstep=nstep)
            # MuJoCo flags NaN/huge qpos, qvel, qacc as warnings and resets its data itself:
            # keep the last valid measurements and end the episode.
            if warn.tobytes() != clean:
                self._fail(i, t0, qfrc)
                warned = True
                continue
            if not self._direct:
                self._qpos[i] = qpos
                self._qvel[i] = qvel
                self._sens[i] = sens
        return warned

    def _fail(self, i: int, t0: float, qfrc: np.ndarray) -> None:
        self._fault(i, "mujoco_warning")
        self.fault_time[i] = t0 + self.dt
        qfrc[:] = 0.0
        self._steady_until[i] = -math.inf


class RolloutStepping:
    """The "rollout" backend: every copy in one ``mujoco.rollout`` call."""

    def _setup_rollout(self) -> None:
        from mujoco import rollout

        model, n, nu, nv = self.model, self.num, self.model.nu, self.model.nv
        self._state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        self._control_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
        nstate = mujoco.mj_stateSize(model, self._state_spec)
        self._state = np.zeros((n, nstate))  # (time, qpos, qvel, act, …) per copy
        for d, row in zip(self.datas, self._state, strict=True):
            mujoco.mj_getState(model, d, row, self._state_spec)
        q0, v0 = int(self.index.qpos_adr[0]), int(self.index.dof_adr[0])
        self._state_qpos = slice(1 + q0, 1 + q0 + 5)
        self._state_qvel = slice(1 + model.nq + v0, 1 + model.nq + v0 + 5)
        self._control = np.zeros((n, self.frame_skip, nu + nv))
        self._qfrc_rows = np.zeros((n, nv))
        self._bind_control()
        self._out_state = np.zeros((n, self.frame_skip, nstate))
        self._out_sens = np.zeros((n, self.frame_skip, model.nsensordata))
        nthread = physics_threads(self._threads, n)  # 0: this thread
        self._thread_datas = [mujoco.MjData(model) for _ in range(max(1, nthread))]
        self._models = [model] * n
        self._chunk = max(1, math.ceil(n / max(1, nthread)))
        self._nthread = nthread
        self._runner = rollout.Rollout(nthread=nthread)
        self._setup_batches()
        self._bind_rollout_outputs()
        self._make_obs_views()  # the measurement packs now read the rollout's outputs

    def _bind_rollout_outputs(self) -> None:
        """The copies' latest qpos, qvel and sensordata are views of the rollout's last output
        step: a clean step measures straight from there, with no copies in between."""
        last_state, last_sens = self._out_state[:, -1], self._out_sens[:, -1]
        last_state[:, self._state_qpos] = self._qpos
        last_state[:, self._state_qvel] = self._qvel
        last_sens[...] = self._sens
        self._rollout_output_views()

    def _rollout_output_views(self) -> None:
        """Bind ``_qpos``, ``_qvel``, ``_sens`` (and ``_qv``, where q and q̇ are adjacent in the
        state row) to the rollout's last output step, and the prepared call of every copy."""
        # mujoco.rollout.Rollout.rollout with skip_checks=True passes its arguments straight to
        # its C++ pool (``rollout_.rollout``: models, datas, nstep, control_spec, initial state,
        # initial warmstart, control, state and sensordata outputs, chunk size); calling that
        # directly saves the wrapper's frame on every step.
        self._rollout_all = functools.partial(
            self._runner.rollout_.rollout, self._models, self._thread_datas, self.frame_skip,
            int(self._control_spec), self._state, None, self._control, self._out_state, self._out_sens,
            self._chunk)
        last_state = self._out_state[:, -1]
        self._out_last = last_state
        self._out_time = last_state[:, 0]
        self._state_time = self._state[:, 0]
        self._advance = np.zeros(self.num)
        self._qpos = last_state[:, self._state_qpos]
        self._qvel = last_state[:, self._state_qvel]
        self._sens = self._out_sens[:, -1]
        qv = last_state[:, self._state_qpos.start: self._state_qvel.stop]
        self._qv = pair_view(qv) if self._state_qpos.stop == self._state_qvel.start else None

    def _bind_control(self) -> None:
        """With one physics step per control step, the motor commands and applied forces live
        in the rollout's control array itself (views), so nothing is copied into it per step."""
        v0, nu = int(self.index.dof_adr[0]), self.model.nu
        self._control_views = self.frame_skip == 1
        if self._control_views:
            self._control[:, 0, :nu] = self._ctrl
            self._control[:, 0, nu:] = self._qfrc_rows
            self._ctrl = self._control[:, 0, :nu]
            self._qfrc_rows = self._control[:, 0, nu:]
        self._qfrc_rows_dof = self._qfrc_rows[:, v0: v0 + 5]

    # ------------------------------------------------------------------ copies
    def _physics_rollout(self, stepped: np.ndarray, everyone: bool) -> bool:
        """All copies in one ``mujoco.rollout`` call (C loops over the copies).

        The copies' physics state lives in ``self._state`` (mjSTATE_FULLPHYSICS rows); the
        MjData are brought up to date only where needed (:meth:`sync`). A copy that blows up
        inside the rollout is reset by MuJoCo, which restarts its clock: its time comes back no
        later than it went in, which is how it is found (rollout clears the warnings of one
        trajectory before the next on the same thread, so they cannot be read afterwards). A
        copy's first step of an episode (t = 0, where that test cannot tell) is taken in its own
        MjData, where the warning is seen directly.
        """
        if everyone and self._control_views and not self._restarted:
            # The common step, every copy advancing: a pulse batch between its edges needs no
            # work, and the outputs need no copies (``_qpos`` … are views of them).
            if self._pulses is not None and self._pulses_slack > 0.0:
                self._pulses_slack -= self.dt
            elif self._pulses is not None or self._any_disturbance:
                self._apply_disturbances(stepped, everyone)
            self._rollout_all()
            if kernels.clocks_advanced(self._out_time, self._state_time, self._advance):
                self._state[...] = self._out_last
                return False
            return self._after_blowup(slice(None), self._out_last, self._out_sens[:, -1], self._advance)
        nu, state = self.model.nu, self._state
        if self._pulses is not None or self._any_disturbance:
            self._apply_disturbances(stepped, everyone)
        control = self._control
        if not self._control_views:  # several physics steps per control step: hold the inputs
            control[:, :, :nu] = self._ctrl[:, None, :]
            control[:, :, nu:] = self._qfrc_rows[:, None, :]
        warned = False
        if self._restarted:  # copies reset since the last step: their first step in own MjData
            self._restarted = False
            starting = stepped & (state[:, 0] == 0.0)
            if starting.any():
                warned = self._step_in_own_data(np.flatnonzero(starting))
                stepped = stepped & ~starting
                everyone = False
        if not everyone and not stepped.any():
            return warned
        if everyone:
            self._rollout_all()
            rows: slice | np.ndarray = slice(None)
            out_state, out_sens = self._out_state[:, -1], self._out_sens[:, -1]
        else:
            rows = np.flatnonzero(stepped)
            n = len(rows)
            out_all = np.empty((n, self.frame_skip, state.shape[1]))
            sens_all = np.empty((n, self.frame_skip, self.model.nsensordata))
            self._runner.rollout(self._models[:n], self._thread_datas, np.ascontiguousarray(state[rows]),
                                 np.ascontiguousarray(control[rows]), control_spec=self._control_spec,
                                 skip_checks=True, nstep=self.frame_skip, state=out_all, sensordata=sens_all,
                                 chunk_size=max(1, math.ceil(n / len(self._thread_datas))))
            out_state, out_sens = out_all[:, -1], sens_all[:, -1]
        # A copy MuJoCo reset (it blew up) comes back with its clock no later than it went in.
        advance = out_state[:, 0] - state[rows, 0]
        if np.minimum.reduce(advance) <= 0.0:
            return self._after_blowup(rows, out_state, out_sens, advance, everyone)
        state[rows] = out_state
        if not everyone:  # (otherwise _qpos, _qvel and _sens are views of these outputs)
            self._qpos[rows] = out_state[:, self._state_qpos]
            self._qvel[rows] = out_state[:, self._state_qvel]
            self._sens[rows] = out_sens
        return warned

    def _after_blowup(self, rows: slice | np.ndarray, out_state: np.ndarray, out_sens: np.ndarray,
                      advance: np.ndarray, everyone: bool = True) -> bool:
        """End the copies among ``rows`` whose clock did not advance (MuJoCo reset them), keep
        the others' outputs; True (a copy diverged)."""
        state = self._state
        blown = advance <= 0.0
        indices = np.arange(self.num)[rows]
        for j in np.flatnonzero(blown):
            i = int(indices[j])
            self._fail(i, float(state[i, 0]), self._qfrc_rows[i])
        keep = ~blown
        rows, out_state, out_sens = indices[keep], out_state[keep], out_sens[keep]
        state[rows] = out_state
        if not everyone:
            self._qpos[rows] = out_state[:, self._state_qpos]
            self._qvel[rows] = out_state[:, self._state_qvel]
            self._sens[rows] = out_sens
        return True

    def _apply_disturbances(self, stepped: np.ndarray, everyone: bool) -> None:
        """Every stepping copy's disturbance for the coming step (rollout backend)."""
        state = self._state
        if self._pulses is not None:
            self._apply_pulses(stepped, lambda: state[:, 0], self._qfrc_rows_dof)
            return
        # Sinusoids and noise in their batches (DisturbanceForces._setup_batches), the other
        # axis torques copy by copy (each disturbance owns its state), then u = Aᵀ·d for all
        # the copies that changed in one call; a torso push takes the full path of its copy.
        times = state[:, 0]
        changed = self._apply_batched(times, stepped, everyone)
        if changed is None:  # one batch of every copy: done
            return
        steady, dist = self._steady_until, self.dist
        for i in self._loose:
            t = times.item(i)
            disturbance = self.disturbances[i]
            if t < steady[i] or not (everyone or stepped[i]):
                continue
            if disturbance.torso_force(t) is not None:
                self._apply_disturbance(i, disturbance, None, self._qfrc_rows_dof[i], t=t)
                continue
            dist[i] = disturbance.axis_torque(t)
            steady[i] = disturbance.constant_until(t)
            if self._any_push:  # (recorded for the stance foot's reaction)
                self.push_force[i] = 0.0
            changed.append(i)
        if changed:
            self._qfrc_rows_dof[changed] = self.axes.joint_torque(dist[changed])  # u = Aᵀ·d

    def _step_in_own_data(self, indices: np.ndarray) -> bool:
        """Step copies ``indices`` from their states in their own MjData (rollout backend)."""
        model, spec, clean, nu = self.model, self._state_spec, self._clean_warnings, self.model.nu
        warned = False
        for i in indices:
            d, ctrl, _, qpos, qvel, sens, _, warn = self._data_views[i]
            mujoco.mj_setState(model, d, self._state[i], spec)
            ctrl[:] = self._control[i, 0, :nu]
            d.qfrc_applied[:] = self._qfrc_rows[i]
            t0 = d.time
            mujoco.mj_step(model, d, nstep=self.frame_skip)
            if warn.tobytes() != clean:
                self._fail(i, t0, self._qfrc_rows[i])
                warn[:] = 0  # this MjData is reused (synced) later
                warned = True
                continue
            mujoco.mj_getState(model, d, self._state[i], spec)
            self._qpos[i] = qpos
            self._qvel[i] = qvel
            self._sens[i] = sens
        return warned

    def sync(self, i: int) -> mujoco.MjData:
        """Copy i's MjData brought up to date with its physics state (rollout backend)."""
        d = self.datas[i]
        if self._runner is not None:
            mujoco.mj_setState(self.model, d, self._state[i], self._state_spec)
        return d


class StateBatch:
    """N copies' physics as the ``mjSTATE_INTEGRATION`` rows of one ``mujoco.batch.Batch``
    (MuJoCo ≥ 4.1), stepped in one call: the walking core's "rollout" backend.

    A row holds everything ``mj_step`` carries from one step to the next (time, qpos, qvel, act,
    the solver's warm start, ctrl, qfrc_applied, …), so stepping the rows is bit for bit
    ``mj_step`` on one MjData per copy (module doc). Copy i runs on ``models[i]`` (the caller's
    models: a copy's own heightfield, or edits of a shared model, are seen by the next step).

    Attributes (live (N, …) views, valid for the batch's life): ``state`` the rows; ``time`` s,
    ``qpos``, ``qvel``, ``ctrl``, ``qfrc_applied`` views of them (a write is the input of the next
    step); ``sensordata``, ``ncon`` the last step's outputs, computed, as MjData's after
    ``mj_step``, at the start of its last substep (read-only).

    A copy that blows up is reset by MuJoCo inside the step, which restarts its clock from 0;
    :meth:`step` finds it by its clock (the batch's warning counters do not show it): a clean
    step ends at t + h + … + h (frame_skip additions, as MuJoCo sums them), a reset one elsewhere,
    except a reset at the first substep of a step from t = 0 (the caller steps such copies in
    their own MjData, where the warning is seen).
    """

    SPEC = mujoco.mjtState.mjSTATE_INTEGRATION

    def __init__(self, models: list[mujoco.MjModel], datas: list[mujoco.MjData], frame_skip: int,
                 threads: int | None = None) -> None:
        self._models = list(models)
        self.num, self.frame_skip = len(self._models), int(frame_skip)
        self._threads = threads
        self._build(None)
        for i, d in enumerate(datas):
            self.load(i, d)

    def _build(self, rows: np.ndarray | None) -> None:
        from mujoco import batch as mj_batch

        model = self._models[0]
        nthread = physics_threads(self._threads, self.num)
        self._batch = mj_batch.Batch(model, self.num, nthread=max(1, nthread))  # 1: the caller only
        self._batch.set_models(self._models)
        b = self._batch
        self.state = b.state
        if rows is not None:
            self.state[...] = rows
        self.time = b.bind("time")
        self.qpos, self.qvel = b.bind("qpos"), b.bind("qvel")
        self.ctrl, self.qfrc_applied = b.bind("ctrl"), b.bind("qfrc_applied")
        self.sensordata, self.ncon = b.bind("sensordata"), b.bind("ncon")
        self._h = float(model.opt.timestep)
        self._expected = np.zeros(self.num)
        self.before = np.zeros(self.num)  # s, each copy's clock before the last step

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for name in ("_batch", "state", "time", "qpos", "qvel", "ctrl", "qfrc_applied",
                     "sensordata", "ncon"):
            state.pop(name, None)
        state["_rows"] = self.state.copy()
        return state

    def __setstate__(self, state: dict) -> None:
        rows = state.pop("_rows")
        self.__dict__.update(state)
        self._build(rows)

    def load(self, i: int, d: mujoco.MjData) -> None:
        """Copy i's row from its MjData ``d`` (after a reset, or a step taken in ``d``)."""
        mujoco.mj_getState(self._models[i], d, self.state[i], self.SPEC)

    def store(self, i: int, d: mujoco.MjData) -> mujoco.MjData:
        """Copy i's row into its MjData ``d`` (its state; derived fields need mj_forward/kinematics)."""
        mujoco.mj_setState(self._models[i], d, self.state[i], self.SPEC)
        return d

    def models_changed(self) -> None:
        """Re-read the models (after one was rebuilt or its heightfield redrawn)."""
        self._batch.set_models(self._models)

    def step(self, ids: np.ndarray | None = None) -> np.ndarray | None:
        """Advance copies ``ids`` (sorted int32 indices; None: all) by frame_skip substeps in one
        call. Returns the indices (into the copies) whose clock shows MuJoCo reset them, or None;
        ``before`` holds every copy's clock before the step (s)."""
        expected = self._expected
        kernels.clock_targets(self.time, self._h, self.frame_skip, self.before, expected)
        if ids is None:
            self._batch.step(None, self.frame_skip)
            if kernels.clocks_match(self.time, expected):
                return None
            return np.flatnonzero(self.time != expected)
        self._batch.step(ids, self.frame_skip)
        blown = self.time[ids] != expected[ids]
        return ids[blown] if blown.any() else None
