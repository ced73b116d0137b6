"""Measurement: encoders (θ = A·q), accelerometer pairs → θ̈, motor currents; ground truth.

A mixin of :class:`biped_env.pinned.core.BipedSim`: after a step it fills the observation rows from
the copied MuJoCo state and sensors (with the sensor chain's imperfections) and the reference.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from biped_env.model.foot import FootParams
from biped_env.sim import kernels
from biped_env.sim.foot_reaction import NO_PUSH
from biped_env.sim.layout import OBS_SLICES, ViewPack

__all__ = ["Measurement"]

_ROW0 = np.zeros(1, dtype=np.int64)  # the one row of a one-copy pack
_NO_READINGS = np.empty((0, 0))  # (kernels.measure_any: no rows, e.g. the encoders done elsewhere)
# the ground reaction's law as the Python function (a kernel's compile rebinds the module's name to
# numba's): on Python floats, for one copy, it costs less than a kernel call
_reaction_law = getattr(kernels.ground_reaction_law, "py_func", kernels.ground_reaction_law)


class Measurement:
    """Reads the sensors into the observation buffer; ground-truth accessors for tests."""

    def _read(self, i: int) -> None:
        """Copy i's state and sensors from its MjData into the batch arrays (after a reset)."""
        _, _, _, qpos, qvel, sens, _, _ = self._data_views[i]
        if not self._direct:
            self._qpos[i] = qpos
            self._qvel[i] = qvel
            self._sens[i] = sens

    def _pack(self, i: int | None) -> ViewPack:
        """Views of all copies (i = None) or of copy i, for :meth:`_measure`."""
        rows = slice(None) if i is None else slice(i, i + 1)
        v = self.views
        chain = self.axes.chain and self._qv is not None and self._theta_pair is not None
        accel = self._accel[rows]
        sens = self._sens[rows]
        return ViewPack(
            rows=rows, indices=range(self.num) if i is None else range(i, i + 1),
            theta=v["theta"][rows], theta_dot=v["theta_dot"][rows], current=v["current"][rows],
            theta_ddot=v["theta_ddot_meas"][rows], accel=accel,
            true_theta=self.true_theta[rows], qpos=self._qpos[rows], qvel=self._qvel[rows],
            sens_accel=sens[:, self._accel_adr], sens_current=sens[:, self._current_adr],
            accel_current=self.obs[rows, OBS_SLICES["accelerometer"].start:],
            sens_accel_current=sens[:, self._accel_adr.start: self._current_adr.stop],
            joint_torque=self.joint_torque[rows],
            all_rows=self._all_rows if i is None else _ROW0, whole=i is None,
            qv=self._qv[rows] if chain else None, theta_pair=self._theta_pair[rows] if chain else None,
        )

    def _measure(self, p: ViewPack, rngs: Sequence[np.random.Generator],
                 reference: bool = False, rows: np.ndarray | None = None) -> None:
        """Fill observation rows from the copied MuJoCo state and sensors.

        ``reference``: also write θ̄, θ̇̄, θ̈̄ (always done for a time-varying reference; a constant
        one is written at reset only). ``rows``: with ``p`` the whole batch's pack, the copies to
        measure (int64 indices; None: all of ``p``'s rows), e.g. those that stepped while others
        were being reset; ``rngs`` has one generator per copy of ``p``.
        """
        idx = p.all_rows if rows is None else rows
        if self._compiled_measure:
            # the common case in one compiled loop: θ = A·q and θ̇ = A·q̇ (encoders), the
            # accelerometers and currents copied, τ = Km·I (eq. 9)
            kernels.measure_rows(idx, p.qv, p.sens_accel_current, self._km, p.theta_pair, p.accel_current,
                                 p.joint_torque)
            if not self._ideal_encoders:
                p.true_theta[idx] = p.theta[idx]
        elif self._compiled_direct:  # one copy, read straight from MjData (the single env)
            kernels.measure_split(p.qpos, p.qvel, p.sens_accel_current, p.true_theta, p.theta_dot,
                                  p.accel_current)
            if not self._ideal_encoders:
                p.theta[:] = p.true_theta
        elif rows is None:
            self._read_sensors(p)
        else:
            raise RuntimeError("_measure: rows need the batch's compiled path")  # (see step)
        if not self.sensors.ideal:
            self._sense(p, rngs, idx, rows is not None)
        # α_k = (a_x,distal − a_x,proximal) / spacing_k  (docs/model.md)
        kernels.link_acceleration(idx, p.accel, self._inv_spacing, p.theta_ddot)
        if reference or not self._constant_reference:
            self._write_reference(p.rows if rows is None else rows, p.indices if rows is None else rows)

    def _sense(self, p: ViewPack, rngs: Sequence[np.random.Generator], idx: np.ndarray, subset: bool) -> None:
        """The sensor chain on rows ``idx`` of ``p``: the whole batch in one compiled pass where
        the chain can (:meth:`SensorChain.process`), else sensor by sensor (copy by copy for a
        subset)."""
        if p.whole and self.sensors.process(p.theta, p.theta_dot, p.accel, p.current, rngs, idx):
            return
        if not subset:
            self.sensors.encoder(p.theta, p.theta_dot, rngs, p.rows)
            self.sensors.accelerometer(p.accel, rngs, p.rows)
            self.sensors.current(p.current, rngs, p.rows)
            return
        for i in idx.tolist():
            one, gen = slice(i, i + 1), rngs[i: i + 1]
            self.sensors.encoder(p.theta[one], p.theta_dot[one], gen, one)
            self.sensors.accelerometer(p.accel[one], gen, one)
            self.sensors.current(p.current[one], gen, one)

    def _read_sensors(self, p: ViewPack) -> None:
        """The encoders and the copied sensors in the general case (one copy read straight from
        MjData, another axis map, a passive joint) in one compiled pass,
        :func:`kernels.measure_any`."""
        if p.qv is not None:  # θ = A·q and θ̇ = A·q̇ (encoders, a serial chain) into the pair
            q, qdot, theta, theta_dot = p.qv[:, 0], p.qv[:, 1], p.theta_pair[:, 0], p.theta_pair[:, 1]
        elif self.axes.chain:
            q, qdot, theta, theta_dot = p.qpos, p.qvel, p.true_theta, p.theta_dot
        else:  # another axis map: its matrix product
            self.axes.theta(p.qpos, out=p.true_theta)  # θ = A·q (encoders)
            self.axes.theta(p.qvel, out=p.theta_dot)  # θ̇ = A·q̇
            q = qdot = theta = theta_dot = _NO_READINGS
        # (one copy with adjacent sensors: its torque read from MjData on demand, applied_torque())
        torque = _NO_READINGS if self._direct and self._sensors_adjacent else p.joint_torque
        kernels.measure_any(q, qdot, p.sens_accel, p.sens_current, self._km, self._actuated_index, theta,
                            theta_dot, p.accel, p.current, torque)
        if not self._ideal_encoders:
            if p.qv is not None:
                p.true_theta[:] = p.theta
            else:
                p.theta[:] = p.true_theta

    def _write_reference(self, rows: slice | np.ndarray, indices: Sequence[int]) -> None:
        """θ̄, θ̇̄, θ̈̄ of copies ``indices`` (the observation rows ``rows``: a slice or the same
        indices) at their clocks. A batch is evaluated once per distinct clock (copies started
        together share one; copies reset since differ), or for every clock at once where the
        reference can (:func:`~biped_env.world.references.times_evaluator`): the values of one call per
        copy."""
        if len(indices) == 1:
            i = int(indices[0])
            v = self.views
            v["theta_ref"][i], v["theta_dot_ref"][i], v["theta_ddot_ref"][i] = self.reference(self.clock(i))
            self._check_reference(self.obs[i: i + 1, self._ref_span], [i], None)
            return
        times = (self._state[rows, 0] if self._runner is not None
                 else np.array([self.clock(i) for i in indices]))
        if np.minimum.reduce(times) == np.maximum.reduce(times):
            distinct, inverse = times[:1], None  # every row at one clock
        elif self._reference_at_times is not None:  # a reference evaluated for all clocks at once
            table = self._reference_at_times(times)
            self.obs[rows, self._ref_span] = table
            self._check_reference(table, indices, np.arange(len(table)))
            return
        else:
            distinct, inverse = np.unique(times, return_inverse=True)
        table = np.empty((len(distinct), self._ref_span.stop - self._ref_span.start))
        for row, t in zip(table, distinct.tolist(), strict=True):
            row[:5], row[5:10], row[10:] = self.reference(t)
        self.obs[rows, self._ref_span] = table[0] if inverse is None else table[inverse.ravel()]
        self._check_reference(table, indices, None if inverse is None else inverse.ravel())

    def _check_reference(self, table: np.ndarray, indices: Sequence[int], rows_of: np.ndarray | None) -> None:
        """The state and sensors are finite (MuJoCo checks); a user reference may not be: never
        pass a non-finite observation off as fine. ``table``: reference rows; copy ``indices[k]``
        has row ``rows_of[k]`` (None: row 0)."""
        if math.isfinite(float(np.add.reduce(table, axis=None))) or np.isfinite(table).all():
            return
        bad = ~np.isfinite(table).all(axis=1)
        for k, i in enumerate(indices):
            if bad[0 if rows_of is None else rows_of[k]] and not self.diverged[i]:
                self._fault(i, "nonfinite_observation")

    # ------------------------------------------------------------------ ground truth
    def applied_torque(self, i: int) -> np.ndarray:
        """A copy of the joint torques copy i's motors applied in its last step, N·m (5,)."""
        if self._direct and self._sensors_adjacent:
            return self._data_views[0].qact.copy()  # MjData.qfrc_actuator = Km·I
        return self.joint_torque[i].copy()

    def applied_torques(self) -> np.ndarray:
        """:meth:`applied_torque` of every copy, (N, 5)."""
        if self._direct and self._sensors_adjacent:
            return self._data_views[0].qact[None].copy()
        return self.joint_torque.copy()

    def _foot_reaction(self) -> None:
        """The stance foot's ground reaction of every copy in its last step into
        ``reaction_force``, ``reaction_cop`` and ``reaction_flags`` (see
        :func:`biped_env.sim.foot_reaction.ground_reaction`); the common step computes it inside
        :func:`biped_env.sim.kernels.measured_step` instead."""
        foot = self.config.foot
        # the disturbance's moment on the ankle hinge, (Aᵀ·d)_ankle = Σ_k A[k, 0]·d_k (N·m)
        kernels.foot_reaction(self._ankle_wrench(), self.dist, self._ankle_column,
                              self.push_force if self._any_push else NO_PUSH, foot.ankle_height,
                              foot.friction, foot.heel, foot.toe, self.reaction_force, self.reaction_cop,
                              self.reaction_flags[0], self.reaction_flags[1])

    def _ankle_wrench(self) -> np.ndarray:
        """(N, 9) the ankle's force/torque and frame readings of the last step (sensordata)."""
        adr = self.index.ankle_load_adr
        return self._sens[:, adr: adr + 9]

    def reaction_info(self, full: bool) -> dict[str, np.ndarray]:
        """Fresh copies of the last step's ground reaction (``track_reaction`` on): ``foot_tipping``
        and ``foot_slipping`` (N,) bool (two rows of one copy), with ``full`` also
        ``ground_force`` (N, 2) N and ``cop`` (N,) m."""
        tipping, slipping = self.reaction_flags.copy()
        if not full:
            return {"foot_tipping": tipping, "foot_slipping": slipping}
        return {"ground_force": self.reaction_force.copy(), "cop": self.reaction_cop.copy(),
                "foot_tipping": tipping, "foot_slipping": slipping}

    def ground_reaction_one(self, foot: FootParams) -> tuple[list[float], float, bool, bool]:
        """The stance foot's ground reaction (:meth:`_foot_reaction`) of copy 0 in Python floats
        (the single env's info, ≈ 1.5 µs), through the kernels' law
        (:func:`biped_env.sim.kernels.ground_reaction_law`, interpreted):
        ([Fx, Fz] N, CoP m (inf if Fz ≤ 0), tipping, slipping)."""
        adr = self.index.ankle_load_adr
        fx_s, _, fz_s, _, torque_y, _, c, _, minus_s = self._sens[0, adr: adr + 9].tolist()
        # the disturbance's generalized force on the ankle hinge, (Aᵀ·d)_ankle
        applied = (self._data_views[0].qfrc if self._runner is None else self._qfrc_rows_dof[0]).item(0)
        push_x, push_z = ((self.push_force.item(0, 0), self.push_force.item(0, 2)) if self._any_push
                          else (0.0, 0.0))
        fx, fz, cop, tipping, slipping = _reaction_law(
            c, minus_s, fx_s, fz_s, torque_y, applied, push_x, push_z, foot.ankle_height, foot.friction,
            foot.heel, foot.toe)
        return [fx, fz], cop, tipping, slipping

    def true_theta_ddot(self, i: int = 0) -> np.ndarray:
        """MuJoCo's θ̈ = A·q̈ of copy i's last step (rad/s²), for tests."""
        v0 = int(self.index.dof_adr[0])
        return self.axes.theta(self.datas[i].qacc[v0: v0 + 5])

    def true_state(self, i: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free θ (rad) and θ̇ (rad/s) of copy i."""
        return self.axes.theta(self._qpos[i]), self.axes.theta(self._qvel[i])

    def link_inertia_diag(self) -> np.ndarray:
        """diag(A⁻ᵀ·M·A⁻¹) at the home pose (kg·m²): the constant diag(H) in link coordinates."""
        scratch = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, scratch)
        mass = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, scratch, mass)
        dof = self.index.dof_adr
        a_inv = np.linalg.inv(self._a)
        return np.diag(a_inv.T @ mass[np.ix_(dof, dof)] @ a_inv).copy()
