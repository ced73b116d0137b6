"""The compiled batch of :class:`biped_env.walking.task.WalkTask` (the default task, unmodified):
:func:`biped_env.walking.task.task_row`, its laws, for every copy in one kernel.

The vector env runs it where the task's :attr:`~biped_env.walking.task.WalkTask.fast_params` is
not None (:func:`biped_env.env_common.step_task_batch`); with ``BIPED5AFC_JIT=0`` the same source
runs interpreted. The task's methods (the generic path) give the same numbers bit for bit
(``tests/test_task_fast.py``).
"""

from __future__ import annotations

import numpy as np

from biped_env.accel import kernel
from biped_env.accel import signature as _sig
from biped_env.sim.task import effort_row, select
from biped_env.walking.task import task_row

__all__ = ["task_one", "task_rows"]

_V = "ro(float64[:])"
_T4 = "UniTuple(float64, 4)"


@kernel(_sig("Tuple((float64, float64, float64, float64, int64))", "UniTuple(float64, 5)", "float64",
             "float64", "float64", "float64", "float64", "float64", _T4, _T4, "boolean"))
def task_one(params: tuple, target: float, velocity: float, hip_height: float, pitch: float, contacts: float,
             foot_contacts: float, torque: tuple, inv_limit_sq: tuple, fault: bool) -> tuple:
    """:func:`task_row` of one copy (the single env: its Python numbers, the four torques and
    1/limit² as tuples; one call of a compiled function costs less than the laws interpreted):
    (reward, r_forward, r_survive, r_ctrl, fall code); ``params`` as :func:`task_rows`'."""
    return task_row(select, params[0], params[1], params[2], params[3], params[4], target, velocity,
                    hip_height, pitch, contacts, foot_contacts, effort_row(torque, inv_limit_sq),
                    len(inv_limit_sq), fault)


@kernel(_sig("int64", "ro(float64[::1])", "float64", _V, _V, _V, _V, _V, "ro(float64[:, :])",
             "ro(float64[:])", "ro(boolean[::1])", "float64[:, ::1]", "int64[::1]"))
def task_rows(params: np.ndarray, target: float, velocity: np.ndarray, hip_height: np.ndarray,
              pitch: np.ndarray, contacts: np.ndarray, foot_contacts: np.ndarray, torque: np.ndarray,
              inv_limit_sq: np.ndarray, fault: np.ndarray, out: np.ndarray, codes: np.ndarray) -> int:
    """:func:`task_row` of every copy: ``out[:, i]`` = (reward, r_forward, r_survive, r_ctrl) of copy
    i, ``codes[i]`` its fall (1 + index in ``WalkTask.terminations``, 0 for none); returns how many
    copies fell. ``params``: (forward_reward_weight, healthy_reward, ctrl_cost_weight, fall_height,
    fall_pitch); ``target`` the speed v*, m/s; the measurements (N,) (``torque`` (N, nu), N·m)."""
    count = len(inv_limit_sq)
    fallen = 0
    for i in range(velocity.shape[0]):
        reward, forward, survive, ctrl, code = task_row(
            select, params[0], params[1], params[2], params[3], params[4], target, velocity[i], hip_height[i],
            pitch[i], contacts[i], foot_contacts[i], effort_row(torque[i], inv_limit_sq), count, fault[i])
        out[0, i], out[1, i], out[2, i], out[3, i] = reward, forward, survive, ctrl
        codes[i] = code
        fallen += code != 0
    return fallen
