"""The walking observation row as one matrix product per stance leg.

Every entry of a ``Biped5Walk-v0`` observation row (:data:`WALK_OBS_LAYOUT`) is linear in

    z = [sensordata, qpos, qvel, 1, time_in_step, contact (stance, swing), f]

where f are the phase features of :class:`biped_env.world.gait.VirtualConstraints` (the reference is
R·f) and the contact flags are 0 or 1. What depends on the stance leg (the axis labels θ1 … θ5,
which accelerometers, motors and foot sensors belong to which axis, the signs of the stance
leg's motors) is a choice of columns, so each stance leg has one matrix M (:func:`row_maps`,
``ROW_SIZE`` × ``z_size``) and a row is ``M[stance] · z``: θ = A·q (docs/walking.md), θ̈ from the
accelerometer pairs, the raw accelerometers relabelled, the currents with the action's signs,
and past the observation the joint torques the motors applied (τ = N·Km·I, eq. 9, action order).

Both z and M are 64-byte aligned with a length that is a multiple of 8 floats (every row of M
starts aligned): OpenBLAS's small kernels sum in an order that depends on alignment
(:func:`biped_env.sim.layout.aligned`), and this keeps every copy and every process on the same
bits.
"""

from __future__ import annotations

import struct

import numpy as np

from biped_env.sim.layout import OBS_LAYOUT, layout_slices
from biped_env.walking.model import FloorIndex
from biped_env.world.gait import VirtualConstraints, theta_from_joint

__all__ = [
    "BODY_OF",
    "MOTOR_OF",
    "MOTOR_SIGN",
    "QPOS_OF",
    "ROW_SIZE",
    "TORQUE_SLICE",
    "WALK_OBS_LAYOUT",
    "WALK_OBS_SIZE",
    "WALK_OBS_SLICES",
    "ZLayout",
    "row_maps",
]

# Observation keys → (shape, unit), in flat-buffer order: the pinned env's, then the floor's.
WALK_OBS_LAYOUT: dict[str, tuple[tuple[int, ...], str]] = {
    **OBS_LAYOUT,
    "stance": ((1,), "-"),
    "phase": ((1,), "-"),
    "time_in_step": ((1,), "s"),
    "base_velocity": ((2,), "m/s"),
    "hip_height": ((1,), "m"),
    "foot_contact": ((2,), "-"),
    "ground_force": ((2,), "N"),
    "speed_command": ((1,), "m/s"),
}
WALK_OBS_SLICES, WALK_OBS_SIZE = layout_slices(WALK_OBS_LAYOUT)
# After the observation: the joint torques applied (N·m, action order); padded to 8 floats.
TORQUE_SLICE = slice(WALK_OBS_SIZE, WALK_OBS_SIZE + 4)
ROW_SIZE = -(-TORQUE_SLICE.stop // 8) * 8

# Per stance leg (0, 1): qpos indices of (pitch, hip_st, knee_st, hip_sw, knee_sw); physical
# link bodies (torso 0, thigh_0 1, shank_0 2, thigh_1 3, shank_1 4) of axes θ1…θ5; motors
# (hip_0 0, knee_0 1, hip_1 2, knee_1 3) of the actions (stance knee, stance hip, swing hip,
# swing knee) and their signs (the stance leg's hinges run from the torso down: negated).
QPOS_OF = ((2, 3, 4, 5, 6), (2, 5, 6, 3, 4))
BODY_OF = ((2, 1, 0, 3, 4), (4, 3, 0, 1, 2))
MOTOR_OF = ((1, 0, 2, 3), (3, 2, 0, 1))
MOTOR_SIGN = (-1.0, -1.0, 1.0, 1.0)


class ZLayout:
    """Where each part of z sits (offsets in floats), for a model with ``nq``, ``nv`` and
    ``nsensordata``. ``pack(z, offset, *qpos, *qvel, 1.0, time_in_step, contact_st, contact_sw,
    *f)`` writes everything after the sensor part (Python floats) straight into an aligned z,
    from byte ``offset``."""

    def __init__(self, nq: int, nv: int, nsensordata: int) -> None:
        self.sensor = slice(0, nsensordata)
        self.qpos = slice(nsensordata, nsensordata + nq)
        self.qvel = slice(self.qpos.stop, self.qpos.stop + nv)
        self.features = self.qvel.stop  # 1, time_in_step, contact_st, contact_sw, then f
        self.size = -(-(self.features + 4 + VirtualConstraints.N_FEATURES) // 8) * 8
        self._format = f"{nq + nv + 4 + VirtualConstraints.N_FEATURES}d"
        self.pack = struct.Struct(self._format).pack_into
        self.offset = 8 * self.qpos.start  # bytes

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "pack"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.pack = struct.Struct(self._format).pack_into


def row_maps(index: FloorIndex, layout: ZLayout, constraints: VirtualConstraints) -> np.ndarray:
    """M per stance leg (2, ROW_SIZE, layout.size): row = M[stance] · z (module doc)."""
    maps = np.zeros((2, ROW_SIZE, layout.size))
    axes = theta_from_joint(np.eye(5)).T  # θ = A·(pitch, hip_st, knee_st, hip_sw, knee_sw)
    q0, v0, s0, f0 = layout.qpos.start, layout.qvel.start, layout.sensor.start, layout.features
    accel = s0 + index.accel_adr
    current = s0 + index.current_adr
    inv_spacing = 1.0 / index.accel_spacing
    sl = WALK_OBS_SLICES
    ref = f0 + 4
    for st in (0, 1):
        m = maps[st]
        joints = list(QPOS_OF[st])
        m[sl["theta"], q0 + np.array(joints)] = axes
        m[sl["theta_dot"], v0 + np.array(joints)] = axes
        for k, body in enumerate(BODY_OF[st]):
            # α_k = (a_x,far − a_x,near) / spacing_k of the axis' physical link (docs/model.md)
            near = accel + 6 * body
            m[sl["theta_ddot_meas"].start + k, near + 3] = inv_spacing[body]
            m[sl["theta_ddot_meas"].start + k, near] = -inv_spacing[body]
            for j in range(6):
                m[sl["accelerometer"].start + 6 * k + j, near + j] = 1.0
        m[sl["theta_ref"].start: sl["theta_ddot_ref"].stop, ref: ref + VirtualConstraints.N_FEATURES] = \
            constraints.reference_matrix
        for j, (motor, sign) in enumerate(zip(MOTOR_OF[st], MOTOR_SIGN, strict=True)):
            m[sl["current"].start + 1 + j, current + motor] = sign  # the ankle's entry stays 0
            m[TORQUE_SLICE.start + j, current + motor] = sign * index.torque_constant[motor]
        m[sl["stance"].start, f0] = float(st)
        m[sl["phase"].start, ref + VirtualConstraints.FEATURE_PHASE] = 1.0  # clip(s)
        m[sl["time_in_step"].start, f0 + 1] = 1.0
        m[sl["base_velocity"].start, v0] = 1.0
        m[sl["base_velocity"].start + 1, v0 + 1] = 1.0
        m[sl["hip_height"].start, q0 + 1] = 1.0
        m[sl["foot_contact"].start, f0 + 2] = 1.0
        m[sl["foot_contact"].start + 1, f0 + 3] = 1.0
        # The floor on the stance foot (Fx, Fz): the contact sensor reports the foot on the floor.
        force = s0 + int(index.contact_adr[st])
        m[sl["ground_force"].start, force + 1] = -1.0
        m[sl["ground_force"].start + 1, force + 3] = -1.0
    return maps
