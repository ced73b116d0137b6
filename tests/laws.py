"""The PD and AFC-CA laws derived again with numpy over a batch axis, for the tests only.

The library runs each law once, in :mod:`controllers.kernels` (element by element). This is an
independent transcription of the paper's equations with numpy's broadcasting — the former numpy
path of the controllers — in the same floating-point order, so that tests can compare the two
bit for bit. It reads and writes the state of the controller it is given (``_q_hat``,
``_reprime``, the touchdown state of its ``ImpactHold``), as the library's law does: a deep copy of
a controller stepped by :func:`action` follows the original stepped by ``ctrl(obs)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from controllers.afc import AFCCAController
from controllers.base import OUTER_LOOP_KEYS, RELABEL, Controller, get_obs_many
from controllers.pd import PDController

__all__ = ["action", "auxiliary_acceleration", "axis_torque", "estimate", "impact_update"]

_ESTIMATE_KEYS = ("theta_ddot_meas", "current")


def _shaped(ctrl: Controller, shape: tuple[int, ...]) -> list[np.ndarray]:
    """The controller's element-wise gains (Kp, Kd, then IN, Km, β for AFC-CA) broadcast to
    ``shape`` (materialised: a product of two arrays of one shape, as the numpy path had)."""
    return [np.array(np.broadcast_to(g, np.broadcast_shapes(np.shape(g), shape))) for g in ctrl._gains()]


def auxiliary_acceleration(ctrl: Controller, obs: Mapping[str, Any]) -> np.ndarray:
    """a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ) (rad/s²), eq. (2), shape (..., n)."""
    theta, theta_dot, ref, ref_dot, ref_ddot = get_obs_many(obs, OUTER_LOOP_KEYS, ctrl.n)
    kp, kd = _shaped(ctrl, theta.shape)[:2]
    a = kd * np.subtract(ref_dot, theta_dot)
    a += ref_ddot
    return np.add(a, kp * np.subtract(ref, theta))  # eq. (2)


def estimate(ctrl: AFCCAController, obs: Mapping[str, Any]) -> np.ndarray:
    """Q' = IN·θ̈' − A⁻ᵀ(Km·I_t') (N·m on the axes), eq. (7)–(9)."""
    theta_ddot, current = get_obs_many(obs, _ESTIMATE_KEYS, ctrl.n)
    inertia, km = _shaped(ctrl, theta_ddot.shape)[2:4]
    measured_torque = ctrl.plant.axis_torque_from_joint(km * current)  # T' = A⁻ᵀ(Km·I_t'), eq. (9)
    q = inertia * theta_ddot
    q -= measured_torque  # Q' = IN·θ̈' − T', eq. (8)
    return q


def impact_update(hold: Any, obs: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(swapped, holding) of an ImpactHold ``hold`` for ``obs``, and its state updated: the
    stance leg at the last call and whether the member has landed since its reset."""
    stance = np.asarray(obs["stance"], dtype=np.float64)[..., 0]
    time_in_step = np.asarray(obs["time_in_step"], dtype=np.float64)[..., 0]
    flat = stance.reshape(-1)
    if hold.state is None or hold.state.shape[1:] != flat.shape:
        swapped = np.zeros(flat.shape, dtype=bool)
        landed = swapped
    else:
        swapped = flat != hold.state[0]
        landed = (hold.state[1] != 0.0) | swapped
    hold.state = np.stack([flat, landed.astype(np.float64)])
    holding = landed & (time_in_step.reshape(-1) < hold.hold)
    return swapped.reshape(stance.shape), holding.reshape(stance.shape)


def axis_torque(ctrl: Controller, obs: Mapping[str, Any]) -> np.ndarray:
    """T (N·m on the axes) of PD (inertia·a) or AFC-CA (IN·a − Q̂, updating the state)."""
    if isinstance(ctrl, PDController):
        return ctrl._inertia * auxiliary_acceleration(ctrl, obs)
    q = estimate(ctrl, obs)
    q_hat = ctrl._q_hat
    held = None
    if "stance" in obs and q_hat is not None and q_hat.shape == q.shape:  # walking env
        swapped, holding = impact_update(ctrl._impact, obs)
        if swapped.any():  # the axes swapped at a touchdown: so does the estimate
            q_hat = np.where(swapped[..., None], q_hat[..., RELABEL], q_hat)
        if holding.any():
            held = (holding[..., None], q_hat)
    if ctrl._beta is None:
        q_hat = q
    elif q_hat is None or q_hat.shape != q.shape:
        q_hat = q.copy()  # first sample after reset: prime the filter
    else:
        step = _shaped(ctrl, q.shape)[4] * np.subtract(q, q_hat)
        step += q_hat
        q_hat = step  # Q̂ + β(Q' − Q̂): first-order low-pass
        if ctrl._reprime is not None:  # batch members reset since the last call
            q_hat = np.where(ctrl._reprime, q, q_hat)
            ctrl._reprime = None
    if held is not None:  # just after a touchdown: keep the estimate from before it
        q_hat = np.where(held[0], held[1], q_hat)
    ctrl._q_hat = q_hat
    a = auxiliary_acceleration(ctrl, obs)
    command = _shaped(ctrl, a.shape)[2] * a  # T_c = IN·a (Fig. 2)
    ctrl.disturbance_estimate = q_hat
    ctrl.command_torque = command
    return np.subtract(command, q_hat)  # T = IN·a − Q̂


def action(ctrl: Controller, obs: Mapping[str, Any]) -> np.ndarray:
    """u = Aᵀ·T (N·m, the env action) of :func:`axis_torque`."""
    return ctrl.action(axis_torque(ctrl, obs))
