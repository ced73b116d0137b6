"""The maps between joint coordinates q and the paper's axes θ (docs/model.md), bit-reproducible.

θ = A·q, joint torques u = Aᵀ·T for axis torques T, and T = A⁻ᵀ·u. For a serial chain (every
link's angle is the sum of the hinge angles below it, the pinned biped's case) A is the
lower-triangular matrix of ones, and the maps are running sums and differences of neighbours,
which add in a fixed order. A BLAS product
(``x @ A``) would do the same arithmetic, but OpenBLAS's small-matrix kernels sum in an order that
depends on the memory alignment of the operands, so results could differ in the last bit between
two runs of the same experiment. Any other A falls back to the matrix product.

All functions take a leading batch dimension: arrays of shape (..., 5).

The chain's two sums are written once, as the row helpers :func:`running_sum` (θ = A·q) and
:func:`reverse_running_sum` (u = Aᵀ·T): the compiled kernels (the encoders of
:mod:`biped_env.sim.kernels`, the controllers' torques of :mod:`controllers.kernels`) inline them,
and :class:`AxisMap` runs them over a batch through :func:`running_sum_rows` and
:func:`reverse_running_sum_rows`. Each adds in a fixed order, from one end of the chain.
"""

from __future__ import annotations

import numpy as np

from biped_env.accel import inline, kernel

__all__ = ["AXIS_NAMES", "JOINT_NAMES", "AxisMap", "reverse_running_sum", "running_sum"]

# The paper's axes θ1…θ5 are the absolute angles of these links (link 1 … link 5; the pinned
# model's body names).
AXIS_NAMES = ("stance_shank", "stance_thigh", "torso", "swing_thigh", "swing_shank")
# The five hinges of the chain, each driven by the motor of the same name, in tree order.
JOINT_NAMES = ("ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee")


@inline
def running_sum(values, out):
    """``out_k = values_1 + … + values_k``, k ascending: θ = A·q of a serial chain for one copy's
    (n,) joint angles (rad) or rates (rad/s)."""
    acc = values[0]
    out[0] = acc
    for k in range(1, values.shape[0]):
        acc = acc + values[k]  # θ_k = θ_(k−1) + q_k
        out[k] = acc


@inline
def reverse_running_sum(values, out):
    """``out_j = values_j + … + values_n``, j descending: u = Aᵀ·T of a serial chain for one copy's
    (n,) axis torques T (N·m), the joint torques that act as T on θ."""
    n = values.shape[0]
    acc = values[n - 1]
    out[n - 1] = acc
    for j in range(n - 2, -1, -1):
        acc = acc + values[j]  # u_j = u_(j+1) + T_j
        out[j] = acc


@kernel("void(ro(float64[:, :]), float64[:, :])")
def running_sum_rows(values: np.ndarray, out: np.ndarray) -> None:
    """:func:`running_sum` of every row of ``values`` (N, n) into ``out`` (N, n)."""
    for i in range(values.shape[0]):
        running_sum(values[i], out[i])


@kernel("void(ro(float64[:, :]), float64[:, :])")
def reverse_running_sum_rows(values: np.ndarray, out: np.ndarray) -> None:
    """:func:`reverse_running_sum` of every row of ``values`` (N, n) into ``out`` (N, n)."""
    for i in range(values.shape[0]):
        reverse_running_sum(values[i], out[i])


def _rows(rows_kernel, values, out: np.ndarray | None) -> np.ndarray:
    """``rows_kernel`` over ``values`` (..., n) as (N, n) rows, into ``out`` (a new array if None)."""
    values = np.asarray(values, dtype=np.float64)
    if out is None:
        out = np.empty(values.shape)
    elif out.shape != values.shape:
        raise ValueError(f"out must have the shape of the input {values.shape}, got {out.shape}")
    n = values.shape[-1]
    if values.ndim == 2:
        rows_kernel(values, out)
    elif values.ndim == 1:
        rows_kernel(values[None, :], out[None, :])
    else:
        flat_out = out.reshape(-1, n)
        if not np.shares_memory(flat_out, out):  # reshape copied: write through a contiguous buffer
            flat_out = np.empty((values.size // n, n))
            rows_kernel(values.reshape(-1, n), flat_out)
            out[...] = flat_out.reshape(out.shape)
        else:
            rows_kernel(values.reshape(-1, n), flat_out)
    return out


class AxisMap:
    """θ = A·q and its torque duals, for a constant 0/1 matrix A (n × n)."""

    def __init__(self, axis_from_joint: np.ndarray) -> None:
        a = np.array(axis_from_joint, dtype=np.float64)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise ValueError(f"axis_from_joint must be a square matrix, got shape {a.shape}")
        self.matrix = a
        self.chain = bool(np.array_equal(a, np.tril(np.ones_like(a))))
        self._a_t = a.T.copy()
        self._a_inv_t = np.linalg.inv(a).T.copy()

    def theta(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """θ = A·q (rad, or rad/s for rates)."""
        if self.chain:
            return _rows(running_sum_rows, q, out)  # θ_k = q_1 + … + q_k
        return np.matmul(q, self._a_t, out=out)

    def joint_torque(self, axis_torque: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """u = Aᵀ·T (N·m): the joint torques that act as generalized torques T on θ."""
        if self.chain:  # u_j = T_j + … + T_n: a running sum from the last axis
            return _rows(reverse_running_sum_rows, axis_torque, out)
        return np.matmul(axis_torque, self.matrix, out=out)

    def axis_torque(self, joint_torque: np.ndarray) -> np.ndarray:
        """T = A⁻ᵀ·u (N·m): the generalized torques on θ of joint torques u."""
        if self.chain:  # T_k = u_k − u_(k+1), T_n = u_n
            exact = type(joint_torque) is np.ndarray and joint_torque.dtype == np.float64
            result = joint_torque.copy() if exact else np.array(joint_torque, dtype=np.float64, copy=True)
            result[..., :-1] -= joint_torque[..., 1:]
            return result
        return np.matmul(joint_torque, self._a_inv_t)
