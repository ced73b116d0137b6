"""The compiled batch of :class:`biped_env.pinned.task.PinnedTask` (the default task, unmodified):
:func:`biped_env.pinned.task.task_row`, its laws, for every copy in one kernel.

The vector env runs it where the task's :attr:`~biped_env.pinned.task.PinnedTask.fast_params` is
not None (:func:`biped_env.env_common.step_task_batch`); with ``BIPED5AFC_JIT=0`` the same source
runs interpreted. The task's methods (the generic path) give the same numbers bit for bit
(``tests/test_task_fast.py``).
"""

from __future__ import annotations

import numpy as np

from biped_env.accel import kernel
from biped_env.accel import signature as _sig
from biped_env.pinned.task import task_row
from biped_env.sim.task import abs_sum_row, effort_row, select

__all__ = ["task_one", "task_rows"]

_T5 = "UniTuple(float64, 5)"


@kernel(_sig("Tuple((float64, float64, float64, float64, int64))", "UniTuple(float64, 4)", _T5, "float64",
             _T5, _T5, "boolean"))
def task_one(params: tuple, tracking_error: tuple, theta_extent: float, torque: tuple, inv_limit_sq: tuple,
             fault: bool) -> tuple:
    """:func:`task_row` of one copy with five motors (the single env: its Python numbers, the rows
    as tuples; one call of a compiled function costs less than the laws interpreted): (reward,
    r_survive, r_tracking, r_ctrl, 1 if it ends); ``params`` as :func:`task_rows`'."""
    return task_row(select, params[0], params[1], params[2], params[3], abs_sum_row(tracking_error),
                    theta_extent, effort_row(torque, inv_limit_sq), len(inv_limit_sq), fault)


@kernel(_sig("int64", "ro(float64[::1])", "ro(float64[:, :])", "ro(float64[:])", "ro(float64[:, :])",
             "ro(float64[:])", "ro(boolean[::1])", "float64[:, ::1]", "int64[::1]"))
def task_rows(params: np.ndarray, tracking_error: np.ndarray, theta_extent: np.ndarray, torque: np.ndarray,
              inv_limit_sq: np.ndarray, fault: np.ndarray, out: np.ndarray, codes: np.ndarray) -> int:
    """:func:`task_row` of every copy: ``out[:, i]`` = (reward, r_survive, r_tracking, r_ctrl) of
    copy i, ``codes[i]`` 1 if its episode ends at the theta limit (else 0); returns how many end.
    ``params``: (ctrl_cost_weight, healthy_reward, fall_penalty, theta_limit); the measurements
    ``tracking_error`` (N, 5) rad, ``theta_extent`` (N,) rad, ``torque`` (N, nu) N·m."""
    count = len(inv_limit_sq)
    ended = 0
    for i in range(theta_extent.shape[0]):
        reward, survive, track, ctrl, code = task_row(
            select, params[0], params[1], params[2], params[3], abs_sum_row(tracking_error[i]),
            theta_extent[i], effort_row(torque[i], inv_limit_sq), count, fault[i])
        out[0, i], out[1, i], out[2, i], out[3, i] = reward, survive, track, ctrl
        codes[i] = code
        ended += code
    return ended
