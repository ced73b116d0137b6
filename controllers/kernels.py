"""Compiled control laws: PD and AFC-CA on a batch (N, 5), or one observation (5,), in one call.

The laws in :mod:`controllers.pd` and :mod:`controllers.afc` are written with numpy over a batch
axis, which at small N costs about twenty numpy calls per step, each ~1 µs of fixed overhead
(``benchmarks/speed.py`` counts them). These kernels compute the same laws in one loop compiled by
numba, element by element with the same floating-point operations in the same order, so their
actions are bit-identical to the numpy path (``tests/test_kernels.py`` checks it). The controllers
hand them the observation arrays as they come (float64 (N, 5) rows of a vector env, or (5,) of
one env: ``*_one`` variants) and the gains packed into one array per batch size; numba's
dispatcher checks dtype and rank, the kernel checks the shapes and returns :data:`SHAPE_MISMATCH`
rather than computing on anything else (the controller then takes the numpy path, which
broadcasts or raises the error that names the key). Everything else about a step — the filter's
mode, the rows to re-prime, the walking env's touchdown bookkeeping — happens in the same call.

Shapes: N rows, five axes, ``actuated``: the nu joint indices that carry an action (a serial
chain θ = A·q with A the lower-triangular ones: u = Aᵀ·T is a running sum).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types

__all__ = ["FILTER_NONE", "FILTER_PRIME", "FILTER_RUN", "OK", "SHAPE_MISMATCH", "WALK_FIRST", "WALK_OFF",
           "WALK_TRACK", "afc_step", "afc_step_one", "pd_step", "pd_step_one", "walk_mode"]

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
# Signatures given up front: compiled (or loaded from numba's cache) at import, not at the first
# call of an episode. Arrays of any layout. Inputs (observations, gains) typed read-only: writable
# arrays pass too.
_F1, _F2, _F3 = types.float64[:], types.float64[:, :], types.float64[:, :, :]
_R1, _R2, _R3 = (types.Array(types.float64, d, "A", readonly=True) for d in (1, 2, 3))
_I1, _RB1 = (types.Array(t, 1, "A", readonly=True) for t in (types.int64, types.boolean))
_STATUS = types.int64

OK = 0
SHAPE_MISMATCH = 1  # an array's shape does not fit the others: nothing was written

# afc_step's filter modes
FILTER_NONE = 0  # no filter: Q̂ = Q'
FILTER_PRIME = 1  # first sample after a reset: Q̂ = Q'
FILTER_RUN = 2  # Q̂ ← Q̂ + β(Q' − Q̂), re-primed on the rows flagged in ``reprime``

# afc_step's touchdown modes (controllers.base.ImpactHold)
WALK_OFF = 0  # the pinned env, or the first call after a reset: no touchdown bookkeeping
WALK_FIRST = 1  # record the stance legs; no swap or hold yet
WALK_TRACK = 2  # swapped = stance ≠ the last call's; hold within ``hold`` s of a touchdown
_WALK = 4  # mode = filter mode + _WALK · touchdown mode


def walk_mode(touchdowns: int) -> int:
    """The touchdown mode as it enters afc_step's ``mode`` (added to the filter's mode)."""
    return _WALK * touchdowns


@numba.njit(inline="always")
def _auxiliary(theta, theta_dot, ref, ref_dot, ref_ddot, kp, kd, i, k):
    """a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ), eq. (2), in the numpy path's order."""
    a = kd[i, k] * (ref_dot[i, k] - theta_dot[i, k])
    a += ref_ddot[i, k]
    return a + kp[i, k] * (ref[i, k] - theta[i, k])


@numba.njit(inline="always")
def _write_action(torque, i, actuated, action):
    """u = Aᵀ·T for the chain (u_j = T_j + … + T_5, a running sum from the last axis), the
    actuated joints' entries into row i of ``action``."""
    joint = np.empty(5)
    acc = torque[4]
    joint[4] = acc
    for k in range(3, -1, -1):
        acc = acc + torque[k]
        joint[k] = acc
    for j in range(actuated.shape[0]):
        action[i, j] = joint[actuated[j]]


@numba.njit(inline="always")
def _rows_fit(n, arrays):
    """Whether every array of the tuple is (n, 5)."""
    for a in arrays:
        if a.shape[0] != n or a.shape[1] != 5:
            return False
    return True


@numba.njit(inline="always")
def _walk_fits(n, stance, time_in_step, touch):
    """Whether the walking arrays fit n rows."""
    return (stance.shape[0] == n and stance.shape[1] >= 1 and time_in_step.shape[0] == n
            and time_in_step.shape[1] >= 1 and touch.shape[0] == 2 and touch.shape[1] == n)


@numba.njit(inline="always")
def _pd_rows(theta, theta_dot, ref, ref_dot, ref_ddot, gains, inertia, actuated, action):
    n = theta.shape[0]
    if (not _rows_fit(n, (theta_dot, ref, ref_dot, ref_ddot)) or gains.shape[0] < 2
            or gains.shape[1] != n or gains.shape[2] != 5 or inertia.shape[0] != 5
            or action.shape[0] != n or action.shape[1] != actuated.shape[0]):
        return SHAPE_MISMATCH
    kp, kd = gains[0], gains[1]
    torque = np.empty(5)
    for i in range(n):
        for k in range(5):
            torque[k] = inertia[k] * _auxiliary(theta, theta_dot, ref, ref_dot, ref_ddot, kp, kd, i, k)
        _write_action(torque, i, actuated, action)
    return OK


@numba.njit(_STATUS(_R2, _R2, _R2, _R2, _R2, _R3, _R1, _I1, _F2), **_JIT)
def pd_step(theta, theta_dot, ref, ref_dot, ref_ddot, gains, inertia, actuated, action):
    """PD, eq. (2)–(4): T = inertia·a (N·m on the axes), u = Aᵀ·T into ``action`` (N, nu).

    Observation arrays: (N, 5); ``gains``: (≥ 2, N, 5), Kp (1/s²) and Kd (1/s) element-wise;
    ``inertia``: (5,) kg·m². Returns OK or SHAPE_MISMATCH."""
    return _pd_rows(theta, theta_dot, ref, ref_dot, ref_ddot, gains, inertia, actuated, action)


@numba.njit(_STATUS(_R1, _R1, _R1, _R1, _R1, _R3, _R1, _I1, _F1), **_JIT)
def pd_step_one(theta, theta_dot, ref, ref_dot, ref_ddot, gains, inertia, actuated, action):
    """:func:`pd_step` for one observation: arrays (5,), ``gains`` (≥ 2, 1, 5), ``action`` (nu,)."""
    return _pd_rows(theta[None, :], theta_dot[None, :], ref[None, :], ref_dot[None, :], ref_ddot[None, :],
                    gains, inertia, actuated, action[None, :])


@numba.njit(inline="always")
def _afc_rows(theta, theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, gains, q_hat, mode, reprime,
              stance, time_in_step, touch, hold, actuated, estimate, action):
    n = theta.shape[0]
    walk = mode // _WALK
    mode = mode % _WALK
    if (not _rows_fit(n, (theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, q_hat))
            or gains.shape[0] < 5 or gains.shape[1] != n or gains.shape[2] != 5
            or estimate.shape[0] != 2 or estimate.shape[1] != n or estimate.shape[2] != 5
            or action.shape[0] != n or action.shape[1] != actuated.shape[0]
            or (mode == FILTER_RUN and reprime.shape[0] != n)
            or (walk != WALK_OFF and not _walk_fits(n, stance, time_in_step, touch))):
        return SHAPE_MISMATCH
    kp, kd, inertia, km, beta = gains[0], gains[1], gains[2], gains[3], gains[4]
    torque = np.empty(5)
    for i in range(n):
        swapped = holding = False
        if walk != WALK_OFF:  # ImpactHold.update: the touchdowns since the last call
            now = stance[i, 0]
            landed = False
            if walk == WALK_TRACK:
                swapped = now != touch[0, i]
                landed = touch[1, i] != 0.0 or swapped
            touch[0, i] = now
            touch[1, i] = 1.0 if landed else 0.0
            holding = landed and time_in_step[i, 0] < hold
        for k in range(5):
            measured = km[i, k] * current[i, k]  # u' = Km·I_t' (eq. 9)
            if k < 4:  # T' = A⁻ᵀ·u': T'_k = u'_k − u'_(k+1)
                measured = measured - km[i, k + 1] * current[i, k + 1]
            q = inertia[i, k] * theta_ddot[i, k]
            q -= measured  # Q' = IN·θ̈' − T', eq. (8)
            last = q_hat[i, 4 - k] if swapped else q_hat[i, k]  # (relabelled at a touchdown)
            if mode == FILTER_RUN and not reprime[i]:
                step = beta[i, k] * (q - last)
                step += last
                q = step  # Q̂ + β(Q' − Q̂): first-order low-pass
            if holding:  # just after a touchdown: keep the estimate from before it
                q = last
            estimate[0, i, k] = q
            command = inertia[i, k] * _auxiliary(theta, theta_dot, ref, ref_dot, ref_ddot, kp, kd, i, k)
            estimate[1, i, k] = command  # T_c = IN·a (Fig. 2)
            torque[k] = command - q  # T = IN·a − Q̂: I_t = I_c + I_a
        _write_action(torque, i, actuated, action)
    return OK


@numba.njit(_STATUS(_R2, _R2, _R2, _R2, _R2, _R2, _R2, _R3, _R2, types.int64, _RB1, _R2, _R2, _F2,
                    types.float64, _I1, _F3, _F2), **_JIT)
def afc_step(theta, theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, gains, q_hat, mode, reprime,
             stance, time_in_step, touch, hold, actuated, estimate, action):
    """AFC-CA, eq. (7)–(10) and Figure 2, on every row.

    Args:
      theta … ref_ddot: the outer loop's observations (N, 5), rad, rad/s, rad/s².
      theta_ddot: θ̈' (N, 5) rad/s², from the accelerometers; current: I_t' (N, 5) A per joint.
      gains: (5, N, 5), element-wise: Kp (1/s²), Kd (1/s), IN = K_in·diag(H) (kg·m²), Km per
        joint (N·m/A), the filter's β = 1 − e^(−Δt/τ).
      q_hat: (N, 5) the last estimate Q̂ (N·m; read in FILTER_RUN mode and at touchdowns).
      mode: the filter's mode (FILTER_NONE, FILTER_PRIME or FILTER_RUN) plus :func:`walk_mode`
        of the touchdown mode (WALK_OFF, WALK_FIRST or WALK_TRACK); reprime: (N,) bool, rows
        reset since the last call (FILTER_RUN: they take Q̂ = Q').
      stance, time_in_step: the walking env's (N, 1) observations (leg 0/1, s since the last
        touchdown); hold: s. Rows whose stance leg swapped since the last call read the last Q̂
        relabelled (θ⁺ = (θ5, …, θ1)⁻, :data:`controllers.base.RELABEL`); rows within ``hold`` s
        after a touchdown keep it.
      touch: (2, N) the touchdown state of :class:`controllers.base.ImpactHold` (stance leg at
        the last call, landed 0/1), updated in place (unless WALK_OFF).

    Writes Q̂ (N·m) into ``estimate[0]``, T_c = IN·a (N·m) into ``estimate[1]`` and
    u = Aᵀ(T_c − Q̂) into ``action`` (N, nu). Returns OK or SHAPE_MISMATCH (nothing written).
    """
    return _afc_rows(theta, theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, gains, q_hat, mode,
                     reprime, stance, time_in_step, touch, hold, actuated, estimate, action)


@numba.njit(_STATUS(_R1, _R1, _R1, _R1, _R1, _R1, _R1, _R3, _R1, types.int64, _RB1, _R1, _R1, _F2,
                    types.float64, _I1, _F2, _F1), **_JIT)
def afc_step_one(theta, theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, gains, q_hat, mode, reprime,
                 stance, time_in_step, touch, hold, actuated, estimate, action):
    """:func:`afc_step` for one observation: arrays (5,), ``stance``/``time_in_step`` (1,),
    ``gains`` (5, 1, 5), ``estimate`` (2, 5) and ``action`` (nu,)."""
    return _afc_rows(theta[None, :], theta_dot[None, :], ref[None, :], ref_dot[None, :], ref_ddot[None, :],
                     theta_ddot[None, :], current[None, :], gains, q_hat[None, :], mode, reprime,
                     stance[None, :], time_in_step[None, :], touch, hold, actuated, estimate[:, None, :],
                     action[None, :])
