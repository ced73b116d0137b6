"""Compiled control laws: PD and AFC-CA on a batch (N, 5) in one call.

The laws in :mod:`controllers.pd` and :mod:`controllers.afc` are written with numpy over a batch
axis, which at small N costs about twenty numpy calls per step, each ~1 µs of fixed overhead
(``benchmarks/speed.py`` counts them). These kernels compute the same laws in one loop compiled by
numba, element by element with the same floating-point operations in the same order, so their
actions are bit-identical to the numpy path (``tests/test_kernels.py`` checks it). The controllers
take them for the common case — float64 observations of shape (N, 5) or (5,) (pinned or walking)
and a serial-chain axis map (θ = A·q with A the lower-triangular ones) — and keep the numpy path
for everything else (other shapes, other axis maps).

Shapes: N rows, five axes, ``actuated``: the nu joint indices that carry an action.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types

__all__ = ["FILTER_NONE", "FILTER_PRIME", "FILTER_RUN", "pd_law", "afc_law"]

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
# Signatures given up front: compiled (or loaded from numba's cache) at import, not at the first
# call of an episode. Arrays of any layout.
# Inputs (observations, gains) typed read-only: writable arrays pass too.
_F2 = types.float64[:, :]
_R1, _R2 = (types.Array(types.float64, d, "A", readonly=True) for d in (1, 2))
_I1, _RB1 = (types.Array(t, 1, "A", readonly=True) for t in (types.int64, types.boolean))

# afc_law's filter modes
FILTER_NONE = 0  # no filter: Q̂ = Q'
FILTER_PRIME = 1  # first sample after a reset: Q̂ = Q'
FILTER_RUN = 2  # Q̂ ← Q̂ + β(Q' − Q̂), re-primed on the rows flagged in ``reprime``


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


@numba.njit(types.void(_R2, _R2, _R2, _R2, _R2, _R2, _R2, _R1, _I1, _F2), **_JIT)
def pd_law(theta, theta_dot, ref, ref_dot, ref_ddot, kp, kd, inertia, actuated, action):
    """PD, eq. (2)–(4): T = inertia·a (N·m on the axes), u = Aᵀ·T into ``action`` (N, nu).

    Observation arrays and the gains ``kp`` (1/s²), ``kd`` (1/s): (N, 5); ``inertia``: (5,) kg·m².
    """
    torque = np.empty(5)
    for i in range(theta.shape[0]):
        for k in range(5):
            torque[k] = inertia[k] * _auxiliary(theta, theta_dot, ref, ref_dot, ref_ddot, kp, kd, i, k)
        _write_action(torque, i, actuated, action)


@numba.njit(types.void(_R2, _R2, _R2, _R2, _R2, _R2, _R2, _R2, _R2, _R2, _R2, _R2, _R2, types.int64,
                        _RB1, _RB1, _RB1, _I1, _F2, _F2, _F2), **_JIT)
def afc_law(theta, theta_dot, ref, ref_dot, ref_ddot, theta_ddot, current, kp, kd, inertia, km, beta,
            q_hat, mode, reprime, swapped, holding, actuated, q_hat_out, command_out, action):
    """AFC-CA, eq. (7)–(10) and Figure 2, on every row.

    Args:
      theta … ref_ddot: the outer loop's observations (N, 5), rad, rad/s, rad/s².
      theta_ddot: θ̈' (N, 5) rad/s², from the accelerometers; current: I_t' (N, 5) A per joint.
      kp, kd, inertia (IN = K_in·diag(H), kg·m²), km (Km per joint, N·m/A), beta (the filter's
        β = 1 − e^(−Δt/τ)): (N, 5) gains, element-wise.
      q_hat: (N, 5) the last estimate Q̂ (N·m; read in FILTER_RUN mode and where ``holding``).
      mode: FILTER_NONE, FILTER_PRIME or FILTER_RUN; reprime: (N,) bool, rows reset since the
        last call (FILTER_RUN: they take Q̂ = Q').
      swapped, holding: (N,) bool, the walking env's touchdowns (:class:`controllers.base.ImpactHold`):
        rows whose stance leg swapped since the last call read the last Q̂ relabelled
        (θ⁺ = (θ5, …, θ1)⁻, :data:`controllers.base.RELABEL`); rows within the hold window after a
        touchdown keep it. All False in the pinned env.

    Writes Q̂ (N·m) into ``q_hat_out``, T_c = IN·a (N·m) into ``command_out`` and u = Aᵀ(T_c − Q̂)
    into ``action`` (N, nu).
    """
    torque = np.empty(5)
    for i in range(theta.shape[0]):
        for k in range(5):
            measured = km[i, k] * current[i, k]  # u' = Km·I_t' (eq. 9)
            if k < 4:  # T' = A⁻ᵀ·u': T'_k = u'_k − u'_(k+1)
                measured = measured - km[i, k + 1] * current[i, k + 1]
            q = inertia[i, k] * theta_ddot[i, k]
            q -= measured  # Q' = IN·θ̈' − T', eq. (8)
            last = q_hat[i, 4 - k] if swapped[i] else q_hat[i, k]  # (relabelled at a touchdown)
            if mode == FILTER_RUN and not reprime[i]:
                step = beta[i, k] * (q - last)
                step += last
                q = step  # Q̂ + β(Q' − Q̂): first-order low-pass
            if holding[i]:  # just after a touchdown: keep the estimate from before it
                q = last
            q_hat_out[i, k] = q
            command = inertia[i, k] * _auxiliary(theta, theta_dot, ref, ref_dot, ref_ddot, kp, kd, i, k)
            command_out[i, k] = command  # T_c = IN·a (Fig. 2)
            torque[k] = command - q  # T = IN·a − Q̂: I_t = I_c + I_a
        _write_action(torque, i, actuated, action)
