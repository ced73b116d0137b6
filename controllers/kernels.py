"""The control laws of PD (eq. 2–4) and AFC-CA (eq. 7–10, Figure 2), and the outer loop (eq. 2)
that the other controllers share: each written once, here, element by element.

These functions are the laws the controllers run, for every input: a batch (N, n) of
observations, or one observation (n,) (the ``*_one`` variants). Plain Python on scalars and
arrays, compiled by numba at the first call where numba is available (:mod:`biped_env.accel`;
``BIPED5AFC_JIT=0`` runs the same source interpreted). A numpy over a batch axis costs, at
small N, about twenty numpy calls per step of ~1 µs fixed overhead each; one compiled loop costs
one call. The controllers (:mod:`controllers.pd`, :mod:`controllers.afc`) hand them float64
arrays (converting and validating what is not, with errors that name the observation key) and
the gains packed into one array per batch size; a kernel checks the shapes and returns
:data:`SHAPE_MISMATCH` rather than computing on anything else. Everything else about a step —
the filter's mode, the rows to re-prime, the walking env's touchdown bookkeeping — happens in the
same call. ``tests/test_kernels.py`` checks the laws bit for bit against an independent numpy
derivation (``tests/laws.py``).

Shapes: N rows, n axes (five for the biped); ``actuated``: the nu joint indices that carry an
action; ``maps``: the axis map θ = A·q as (2, n, n) float64 [A, A⁻ᵀ], or (0, 0, 0) for a serial
chain (A the lower-triangular ones: u = Aᵀ·T is a running sum from the last axis and
T = A⁻ᵀ·u a difference of neighbours, as :class:`biped_env.model.axes.AxisMap` computes them).
"""

from __future__ import annotations

import numpy as np

from biped_env.accel import inline, kernel
from biped_env.accel import signature as _sig
from biped_env.model.axes import reverse_running_sum

__all__ = ["FILTER_NONE", "FILTER_PRIME", "FILTER_RUN", "OK", "SHAPE_MISMATCH", "WALK_FIRST", "WALK_OFF",
           "WALK_TRACK", "afc_step", "afc_step_one", "outer_loop", "pd_step", "pd_step_one", "walk_mode"]

# Each kernel has one signature (one compile, at its first call: biped_env.accel). Arrays of any
# layout. Inputs (observations, gains) typed read-only: writable arrays pass too.
_F1, _F2, _F3 = "float64[:]", "float64[:, :]", "float64[:, :, :]"
_R1, _R2, _R3 = (f"ro({t})" for t in (_F1, _F2, _F3))
_I1, _RB1 = "ro(int64[:])", "ro(boolean[:])"
_STATUS = "int64"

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


@inline
def _auxiliary(theta, theta_dot, ref, ref_dot, ref_ddot, kp, kd, i, k):
    """a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ) (rad/s²), eq. (2), row i, axis k."""
    a = kd[i, k] * (ref_dot[i, k] - theta_dot[i, k])
    a += ref_ddot[i, k]
    return a + kp[i, k] * (ref[i, k] - theta[i, k])


@inline
def _write_action(torque, i, maps, actuated, joint, action):
    """u = Aᵀ·T of row i of ``torque`` (N·m), the actuated joints' entries into row i of
    ``action``; ``joint`` (n,) scratch. A chain: u_j = T_j + … + T_n, a running sum from the last
    axis (``AxisMap.joint_torque``); any other A: u_j = Σ_k T_k·A[k, j], k ascending."""
    n = joint.shape[0]
    if maps.shape[0] == 0:
        reverse_running_sum(torque[i], joint)
    else:
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += torque[i, k] * maps[0, k, j]
            joint[j] = acc
    for j in range(actuated.shape[0]):
        action[i, j] = joint[actuated[j]]


@inline
def _measured_axis_torque(km, current, maps, i, k):
    """T'_k = (A⁻ᵀ·u')_k of row i, u' = Km·I_t' per joint (eq. 9), N·m. A chain:
    T'_k = u'_k − u'_(k+1) (T'_n = u'_n, ``AxisMap.axis_torque``); any other A:
    Σ_j u'_j·(A⁻ᵀ)[j, k], j ascending."""
    n = current.shape[1]
    if maps.shape[0] == 0:
        measured = km[i, k] * current[i, k]  # u' = Km·I_t' (eq. 9)
        if k < n - 1:
            measured = measured - km[i, k + 1] * current[i, k + 1]
        return measured
    measured = 0.0
    for j in range(n):
        measured += (km[i, j] * current[i, j]) * maps[1, j, k]
    return measured


@inline
def _rows_fit(n, m, arrays):
    """Whether every array of the tuple is (n, m)."""
    for a in arrays:
        if a.shape[0] != n or a.shape[1] != m:
            return False
    return True


@inline
def _maps_fit(m, maps, actuated, action, n):
    """Whether the axis maps, actuated indices and the action fit n rows of m axes."""
    if maps.shape[0] != 0 and (maps.shape[0] < 2 or maps.shape[1] != m or maps.shape[2] != m):
        return False
    for j in range(actuated.shape[0]):
        if actuated[j] < 0 or actuated[j] >= m:
            return False
    return action.shape[0] == n and action.shape[1] == actuated.shape[0]


@inline
def _walk_fits(n, stance, time_in_step, touch):
    """Whether the walking arrays fit n rows."""
    return (stance.shape[0] == n and stance.shape[1] >= 1 and time_in_step.shape[0] == n
            and time_in_step.shape[1] >= 1 and touch.shape[0] == 2 and touch.shape[1] == n)


@inline
def _outer_rows(theta, theta_dot, ref, ref_dot, ref_ddot, gains, a):
    n, m = theta.shape[0], theta.shape[1]
    if (not _rows_fit(n, m, (theta_dot, ref, ref_dot, ref_ddot)) or a.shape[0] != n or a.shape[1] != m
            or gains.shape[0] < 2
            or gains.shape[1] != n or gains.shape[2] != m):
        return SHAPE_MISMATCH
    kp, kd = gains[0], gains[1]
    for i in range(n):
        for k in range(m):
            a[i, k] = _auxiliary(theta, theta_dot, ref, ref_dot, ref_ddot, kp, kd, i, k)  # eq. (2)
    return OK


@kernel(_sig(_STATUS, _R2, _R2, _R2, _R2, _R2, _R3, _F2))
def outer_loop(theta, theta_dot, ref, ref_dot, ref_ddot, gains, a):
    """The outer loop, eq. (2): a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ) into ``a`` (N, n), rad/s².

    Observation arrays: (N, n) rad, rad/s, rad/s²; ``gains``: (≥ 2, N, n), Kp (1/s²) and Kd
    (1/s) element-wise. Returns OK or SHAPE_MISMATCH (nothing written)."""
    return _outer_rows(theta, theta_dot, ref, ref_dot, ref_ddot, gains, a)


@inline
def _pd_rows(theta, theta_dot, ref, ref_dot, ref_ddot, gains, inertia, maps, actuated, torque, action):
    n, m = theta.shape[0], theta.shape[1]
    if (not _rows_fit(n, m, (theta_dot, ref, ref_dot, ref_ddot)) or torque.shape[0] != n
            or torque.shape[1] != m or gains.shape[0] < 2
            or gains.shape[1] != n or gains.shape[2] != m or inertia.shape[0] != m
            or not _maps_fit(m, maps, actuated, action, n)):
        return SHAPE_MISMATCH
    kp, kd = gains[0], gains[1]
    joint = np.empty(m)
    for i in range(n):
        for k in range(m):
            # T = inertia·a (N·m on the axes), a of eq. (2)
            torque[i, k] = inertia[k] * _auxiliary(theta, theta_dot, ref, ref_dot, ref_ddot, kp, kd, i, k)
        _write_action(torque, i, maps, actuated, joint, action)  # u = Aᵀ·T
    return OK


@kernel(_sig(_STATUS, _R2, _R2, _R2, _R2, _R2, _R3, _R1, _R3, _I1, _F2, _F2))
def pd_step(theta, theta_dot, ref, ref_dot, ref_ddot, gains, inertia, maps, actuated, torque, action):
    """PD, eq. (2)–(4): T = inertia·a (N·m on the axes) into ``torque`` (N, n), u = Aᵀ·T into
    ``action`` (N, nu).

    Observation arrays: (N, n); ``gains``: (≥ 2, N, n), Kp (1/s²) and Kd (1/s) element-wise;
    ``inertia``: (n,) kg·m²; ``maps``, ``actuated``: module doc. Returns OK or SHAPE_MISMATCH."""
    return _pd_rows(theta, theta_dot, ref, ref_dot, ref_ddot, gains, inertia, maps, actuated, torque, action)


@kernel(_sig(_STATUS, _R1, _R1, _R1, _R1, _R1, _R3, _R1, _R3, _I1, _F1, _F1))
def pd_step_one(theta, theta_dot, ref, ref_dot, ref_ddot, gains, inertia, maps, actuated, torque, action):
    """:func:`pd_step` for one observation: arrays (n,), ``gains`` (≥ 2, 1, n), ``torque`` (n,),
    ``action`` (nu,)."""
    return _pd_rows(theta[None, :], theta_dot[None, :], ref[None, :], ref_dot[None, :], ref_ddot[None, :],
                    gains, inertia, maps, actuated, torque[None, :], action[None, :])


@inline
def _afc_rows(theta, theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, gains, q_hat, mode, reprime,
              stance, time_in_step, touch, hold, maps, actuated, estimate, action):
    n, m = theta.shape[0], theta.shape[1]
    walk = mode // _WALK
    mode = mode % _WALK
    if (not _rows_fit(n, m, (theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, q_hat))
            or gains.shape[0] < 5 or gains.shape[1] != n or gains.shape[2] != m
            or estimate.shape[0] != 3 or estimate.shape[1] != n or estimate.shape[2] != m
            or not _maps_fit(m, maps, actuated, action, n)
            or (mode == FILTER_RUN and reprime.shape[0] != n)
            or (walk != WALK_OFF and not _walk_fits(n, stance, time_in_step, touch))):
        return SHAPE_MISMATCH
    kp, kd, inertia, km, beta = gains[0], gains[1], gains[2], gains[3], gains[4]
    torque = estimate[2]
    joint = np.empty(m)
    for i in range(n):
        swapped = holding = False
        if walk != WALK_OFF:  # ImpactHold: the touchdowns since the last call
            now = stance[i, 0]
            landed = False
            if walk == WALK_TRACK:
                swapped = now != touch[0, i]  # the stance leg swapped
                landed = touch[1, i] != 0.0 or swapped  # landed since the reset
            touch[0, i] = now
            touch[1, i] = 1.0 if landed else 0.0
            holding = landed and time_in_step[i, 0] < hold
        for k in range(m):
            measured = _measured_axis_torque(km, current, maps, i, k)  # T' = A⁻ᵀ·(Km·I_t'), eq. (9)
            q = inertia[i, k] * theta_ddot[i, k]
            q -= measured  # Q' = IN·θ̈' − T', eq. (8)
            last = q_hat[i, m - 1 - k] if swapped else q_hat[i, k]  # (relabelled at a touchdown)
            if mode == FILTER_RUN and not reprime[i]:
                step = beta[i, k] * (q - last)
                step += last
                q = step  # Q̂ + β(Q' − Q̂): first-order low-pass
            if holding:  # just after a touchdown: keep the estimate from before it
                q = last
            estimate[0, i, k] = q
            command = inertia[i, k] * _auxiliary(theta, theta_dot, ref, ref_dot, ref_ddot, kp, kd, i, k)
            estimate[1, i, k] = command  # T_c = IN·a (Fig. 2)
            torque[i, k] = command - q  # T = IN·a − Q̂: I_t = I_c + I_a
        _write_action(torque, i, maps, actuated, joint, action)  # u = Aᵀ·T
    return OK


@kernel(_sig(_STATUS, _R2, _R2, _R2, _R2, _R2, _R2, _R2, _R3, _R2, "int64", _RB1, _R2, _R2, _F2,
             "float64", _R3, _I1, _F3, _F2))
def afc_step(theta, theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, gains, q_hat, mode, reprime,
             stance, time_in_step, touch, hold, maps, actuated, estimate, action):
    """AFC-CA, eq. (7)–(10) and Figure 2, on every row.

    Args:
      theta … ref_ddot: the outer loop's observations (N, n), rad, rad/s, rad/s².
      theta_ddot: θ̈' (N, n) rad/s², from the accelerometers; current: I_t' (N, n) A per joint.
      gains: (5, N, n), element-wise: Kp (1/s²), Kd (1/s), IN = K_in·diag(H) (kg·m²), Km per
        joint (N·m/A), the filter's β = 1 − e^(−Δt/τ).
      q_hat: (N, n) the last estimate Q̂ (N·m; read in FILTER_RUN mode and at touchdowns).
      mode: the filter's mode (FILTER_NONE, FILTER_PRIME or FILTER_RUN) plus :func:`walk_mode`
        of the touchdown mode (WALK_OFF, WALK_FIRST or WALK_TRACK); reprime: (N,) bool, rows
        reset since the last call (FILTER_RUN: they take Q̂ = Q').
      stance, time_in_step: the walking env's (N, 1) observations (leg 0/1, s since the last
        touchdown); hold: s. Rows whose stance leg swapped since the last call read the last Q̂
        relabelled (θ⁺ = (θn, …, θ1)⁻, :data:`controllers.base.RELABEL`); rows within ``hold`` s
        after a touchdown keep it.
      touch: (2, N) the touchdown state of :class:`controllers.base.ImpactHold` (stance leg at
        the last call, landed 0/1), updated in place (unless WALK_OFF).
      maps, actuated: module doc.

    Writes Q̂ (N·m) into ``estimate[0]``, T_c = IN·a (N·m) into ``estimate[1]``, the axis
    torques T = T_c − Q̂ into ``estimate[2]`` and u = Aᵀ·T into ``action`` (N, nu). Returns OK or
    SHAPE_MISMATCH (nothing written).
    """
    return _afc_rows(theta, theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, gains, q_hat, mode,
                     reprime, stance, time_in_step, touch, hold, maps, actuated, estimate, action)


@kernel(_sig(_STATUS, _R1, _R1, _R1, _R1, _R1, _R1, _R1, _R3, _R1, "int64", _RB1, _R1, _R1, _F2,
             "float64", _R3, _I1, _F2, _F1))
def afc_step_one(theta, theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, gains, q_hat, mode, reprime,
                 stance, time_in_step, touch, hold, maps, actuated, estimate, action):
    """:func:`afc_step` for one observation: arrays (n,), ``stance``/``time_in_step`` (1,),
    ``gains`` (5, 1, n), ``estimate`` (3, n) and ``action`` (nu,)."""
    return _afc_rows(theta[None, :], theta_dot[None, :], ref[None, :], ref_dot[None, :], ref_ddot[None, :],
                     theta_ddot[None, :], current[None, :], gains, q_hat[None, :], mode, reprime,
                     stance[None, :], time_in_step[None, :], touch, hold, maps, actuated,
                     estimate[:, None, :], action[None, :])
