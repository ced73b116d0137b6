"""The maps between joint coordinates q and the paper's axes θ (docs/model.md), bit-reproducible.

θ = A·q, joint torques u = Aᵀ·T for axis torques T, and T = A⁻ᵀ·u. For a serial chain (every
link's angle is the sum of the hinge angles below it, the pinned biped's case) A is the
lower-triangular matrix of ones, and the maps are running sums and differences: computed with
``np.add.accumulate`` and elementwise subtraction, they add in a fixed order. A BLAS product
(``x @ A``) would do the same arithmetic, but OpenBLAS's small-matrix kernels sum in an order that
depends on the memory alignment of the operands, so results could differ in the last bit between
two runs of the same experiment. Any other A falls back to the matrix product.

All functions take a leading batch dimension: arrays of shape (..., 5).
"""

from __future__ import annotations

import numpy as np

__all__ = ["AXIS_NAMES", "JOINT_NAMES", "AxisMap"]

# The paper's axes θ1…θ5 are the absolute angles of these links (link 1 … link 5; the pinned
# model's body names).
AXIS_NAMES = ("stance_shank", "stance_thigh", "torso", "swing_thigh", "swing_shank")
# The five hinges of the chain, each driven by the motor of the same name, in tree order.
JOINT_NAMES = ("ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee")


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
            return np.add.accumulate(q, axis=-1, out=out)  # θ_k = q_1 + … + q_k
        return np.matmul(q, self._a_t, out=out)

    def joint_torque(self, axis_torque: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """u = Aᵀ·T (N·m): the joint torques that act as generalized torques T on θ."""
        if self.chain:  # u_j = T_j + … + T_n: a running sum from the last axis
            if out is None:
                shape = axis_torque.shape if type(axis_torque) is np.ndarray else np.shape(axis_torque)
                out = np.empty(shape)
            np.add.accumulate(axis_torque[..., ::-1], axis=-1, out=out[..., ::-1])
            return out
        return np.matmul(axis_torque, self.matrix, out=out)

    def axis_torque(self, joint_torque: np.ndarray) -> np.ndarray:
        """T = A⁻ᵀ·u (N·m): the generalized torques on θ of joint torques u."""
        if self.chain:  # T_k = u_k − u_(k+1), T_n = u_n
            exact = type(joint_torque) is np.ndarray and joint_torque.dtype == np.float64
            result = joint_torque.copy() if exact else np.array(joint_torque, dtype=np.float64, copy=True)
            result[..., :-1] -= joint_torque[..., 1:]
            return result
        return np.matmul(joint_torque, self._a_inv_t)
