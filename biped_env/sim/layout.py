"""Buffer layout: the flat observation rows, their keys, and the views the step works on.

One row of ``BipedSim.obs`` per copy holds every observation key in :data:`OBS_LAYOUT` order;
:data:`OBS_SLICES` cuts it. :class:`DataViews` and :class:`ViewPack` are the prepared views
(into MjData and into the batch buffers) the hot path reads and writes.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import mujoco
import numpy as np

__all__ = ["ALIGNMENT", "N_ACCEL", "OBS_LAYOUT", "OBS_SIZE", "OBS_SLICES", "DataViews", "ViewPack",
           "aligned", "layout_slices", "pair_view"]

# Observation keys → (shape, unit); in this order they make up the flat observation buffer.
OBS_LAYOUT: dict[str, tuple[tuple[int, ...], str]] = {
    "theta": ((5,), "rad"),
    "theta_dot": ((5,), "rad/s"),
    "theta_ddot_meas": ((5,), "rad/s²"),
    "theta_ref": ((5,), "rad"),
    "theta_dot_ref": ((5,), "rad/s"),
    "theta_ddot_ref": ((5,), "rad/s²"),
    # Last, in MuJoCo's sensordata order (accelerometers, then currents): one copy per step.
    "accelerometer": ((5, 2, 3), "m/s²"),
    "current": ((5,), "A"),
}


def layout_slices(layout: dict[str, tuple[tuple[int, ...], str]]) -> tuple[dict[str, slice], int]:
    """Each key's slice of the flat buffer a layout describes (keys in order), and its size."""
    slices: dict[str, slice] = {}
    start = 0
    for key, (shape, _) in layout.items():
        slices[key] = slice(start, start + math.prod(shape))
        start += math.prod(shape)
    return slices, start


OBS_SLICES, OBS_SIZE = layout_slices(OBS_LAYOUT)
N_ACCEL = 30  # 5 links × 2 sites × xyz


ALIGNMENT = 64  # bytes


def aligned(array: np.ndarray) -> np.ndarray:
    """A copy of ``array`` whose data starts on a 64-byte boundary.

    OpenBLAS's small-matrix kernels sum in an order that depends on the operands' alignment, so
    the buffers that enter a matrix product are aligned the same way in every process: the same
    experiment then gives the same bits.
    """
    raw = np.empty(array.nbytes + ALIGNMENT, dtype=np.uint8)
    start = -raw.ctypes.data % ALIGNMENT
    out = raw[start: start + array.nbytes].view(array.dtype).reshape(array.shape)
    out[...] = array
    return out


def pair_view(rows: np.ndarray) -> np.ndarray | None:
    """(N, 10) rows as an (N, 2, 5) view (no copy), or None where the memory does not allow it."""
    pair = rows.reshape(rows.shape[0], 2, 5)
    return pair if np.shares_memory(pair, rows) else None


class DataViews(NamedTuple):
    """One copy's MjData and the views into it that the step reads and writes."""

    data: mujoco.MjData
    ctrl: np.ndarray
    qfrc: np.ndarray  # qfrc_applied of the five hinges
    qpos: np.ndarray
    qvel: np.ndarray
    sens: np.ndarray
    qact: np.ndarray  # qfrc_actuator of the five hinges
    warn: np.ndarray  # warning counters


@dataclasses.dataclass(frozen=True)
class ViewPack:
    """Prepared views into the batch buffers for one set of rows (all copies, or one)."""

    rows: slice
    indices: range
    theta: np.ndarray
    theta_dot: np.ndarray
    current: np.ndarray
    theta_ddot: np.ndarray
    accel: np.ndarray
    true_theta: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    sens_accel: np.ndarray
    sens_current: np.ndarray
    accel_current: np.ndarray
    sens_accel_current: np.ndarray
    joint_torque: np.ndarray
    all_rows: np.ndarray  # (int64) every row index of the pack
    whole: bool  # the pack covers every copy (row i = copy i)
    # (rows, 2, 5): (q, q̇) and the observation's (θ, θ̇), adjacent in memory, so that one
    # running sum gives both (a serial chain, A = lower-triangular ones); None: two products.
    qv: np.ndarray | None = None
    theta_pair: np.ndarray | None = None
