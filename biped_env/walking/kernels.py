"""Compiled step of the walking core: what follows ``mj_step`` in one call per copy and step.

A control step of ``Biped5Walk-v0`` spends ~11 µs in ``mujoco.mj_step``; the Python around it
(the measurement row of :mod:`biped_env.walking.row` as a BLAS product, the phase features of
:meth:`biped_env.world.gait.VirtualConstraints.phase_features` on Python floats, the touchdown test and
the stance swap) took 3–5× that, in attribute reads, list
conversions and calls of ~0.1–1 µs each. :func:`walk_measure` does all of it in one loop compiled
by numba, and publishes what the task (:mod:`biped_env.walking.task`: the reward and the falls)
reads: the forward velocity, hip height, pitch and contact counts; :func:`walk_actuate` clips
the action and writes MjData's controls before the physics.
The single env and the vector env (``biped_env/walking/vector.py``) call the same kernels per copy,
so a vector env's copy stays bit-identical to a single env.

The copy's state lives in two small arrays the caller owns, a float64 one (columns below, the
last measurement's qpos and qvel at the end) and an int64 one; :class:`biped_env.walking.core.WalkSim`
reads them back for ``info``. The row is ``M[stance] · z`` as before, summed over the nonzeros of
M (:func:`sparse_maps`, in column order from 0.0): deterministic in any memory layout, no BLAS.
The phase features are :meth:`~biped_env.world.gait.VirtualConstraints.phase_features`' operations in
the same order (the table search is ``bisect_right``'s), so they are its bits;
``tests/test_walk_kernels.py`` checks the row, the swap and the published measurements against a
transcription of the former Python step.

Units: s, m, rad, N·m (see the column comments). Shapes: nq, nv (7 each for the floor model),
ROW_SIZE rows, z of ``ZLayout.size``.
"""

from __future__ import annotations

import math

import numpy as np

from biped_env.accel import inline, kernel
from biped_env.accel import signature as _sig

__all__ = [
    "ACTUATE_NONFINITE",
    "ACTUATE_OK",
    "MEASURED",
    "MODE_RESET",
    "MUJOCO_WARNING",
    "MODE_STEP",
    "float_state_size",
    "gait_info",
    "pack_constants",
    "sparse_maps",
    "walk_actuate",
    "walk_actuate_rows",
    "walk_measure",
    "walk_measure_rows",
    "walk_true_axes",
]

# Each kernel has one signature (one compile, at its first call: biped_env.accel). Inputs typed
# read-only (writable arrays pass too). Contiguous arrays ("C"): every argument but the action and
# the warning counts is a whole MjData array or a row of the core's own buffers, and unit strides
# make the row's gather loop ~1.5× faster than "A" (a strided array raises TypeError). The action
# (any float64 (4,) the env accepts) and MjData.warning.number (a field of a record array) may be
# strided.
_F1, _I1W = "float64[::1]", "int64[::1]"
_R1 = "ro(float64[::1])"
_RA1 = "ro(float64[:])"
_RI1 = "ro(int64[::1])"
_RW1 = "ro(int32[:])"  # MjData.warning.number: strided
_I = "int64"

# Float state columns (one row per copy).
PHASE = 0  # s of the current step (unclipped), -
TIME_IN_STEP = 1  # s since the last touchdown (or reset)
STEP_LENGTH = 2  # m, of the last completed step (0 before the first)
STEP_DURATION = 3  # s, of the last completed step
PUSH = 4  # horizontal torso force of the last step, N (written by the Python disturbance path)
X_BEFORE = 5  # hip x at the start of the step, m
VELOCITY = 6  # the hip's forward velocity over the last step, Δx/dt, m/s
CONTACTS = 7  # MuJoCo's contacts after the last step (MjData.ncon)
HIP, PITCH, X = 8, 9, 10  # hip height (m), torso pitch (rad), hip x (m) of the last measurement
FOOT_CONTACTS = 11  # sum of the feet's contact sensor readings (contacts)
STEADY_UNTIL = 12  # s, the disturbance's forces hold until then (−inf: re-apply)
U = 13  # (4) the applied (clipped) action, action order, N·m
ENC = 17  # (10) the encoders' θ (rad) and θ̇ (rad/s) of the last noisy measurement, axis order
Q = 27  # (nq) then (nv): qpos and qvel of the last measurement (m, rad; m/s, rad/s)

# Int state columns.
STANCE = 0  # the stance leg, 0 or 1
STEP_COUNT = 1  # touchdowns since reset
TOUCHDOWN = 2  # 1: a touchdown in the last step
CLIPPED = 3  # 1: the last action was clipped
SWITCH = 4  # (2) per leg (0, 1): the foot's contact switch, 1 closed (see _switch)
INT_STATE_SIZE = 6

# Float constants (the ``consts`` argument).
C_DT = 0  # control period, s
C_MIN_STEP_TIME = 1  # s
C_THETA_PLUS, C_INV_SPAN = 2, 3  # θ⁺ (rad), 1/(θ⁻ − θ⁺) (1/rad)
C_LIMIT = 4  # (4) torque limits, N·m
C_LENGTH = 8  # (5) link lengths, m
C_F_ON, C_F_OFF = 13, 14  # the contact switch's thresholds on the foot's normal force, N (F_off < F_on)
N_CONSTS = 15

# Int constants (the ``iconsts`` argument).
I_CONTACT = 0  # (2) sensordata address of each foot's contact sensor (legs 0, 1)
I_TOUCH = 31  # (2) sensordata address of each foot's touch sensor (normal force, N; legs 0, 1)
I_QPOS_OF = 2  # (2 × 5) QPOS_OF, stance-major
I_MOTOR_OF = 12  # (2 × 4) MOTOR_OF, stance-major
I_Z_QPOS = 20  # z's offset of qpos (qvel follows)
I_Z_FEATURES = 21  # z's offset of (1, time_in_step, contact_st, contact_sw), then f
I_TORQUE = 22  # (2) the row's torque slice (start, stop)
I_NOISY = 24  # 1: sensor noise on (z's sensor part and ENC come from the Python sensor chain)
I_STATE_SIZE = 25  # the float state's length (z follows it in a copy's work row)
I_PTR, I_COL = 26, 27  # offsets of the maps' ``ptr`` (2 × (ROW_SIZE + 1)) and ``col`` in iconsts
I_VAL, I_TABLE, I_TABLE_LEN = 28, 29, 30  # offsets of ``val`` and the phase table in consts, its K
N_ICONSTS = 33

# walk_measure's modes and verdicts, walk_actuate's verdicts.
MODE_RESET = 0  # measure a reset copy (x_before = x, no time advance, no touchdown)
MODE_STEP = 1  # after mj_step: advance, measure, swap at a touchdown, the task's measurements
MEASURED = 0  # the step was measured
MUJOCO_WARNING = 1  # a MuJoCo warning in the step (MuJoCo reset the state): nothing was written
ACTUATE_OK = 0
ACTUATE_NONFINITE = 2  # a NaN or an infinity: nothing written


def float_state_size(nq: int, nv: int) -> int:
    """Length of a copy's float state row for a model with ``nq``, ``nv``."""
    return Q + nq + nv


def pack_constants(consts: np.ndarray, iconsts: np.ndarray, maps: np.ndarray,
                   table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The kernels' two constant arrays: ``consts`` (N_CONSTS) then the maps' nonzeros and the
    phase table (2, K: the orbit's s samples, θ̈_p*(s) in rad/s²), and ``iconsts`` (N_ICONSTS)
    then the maps' ``ptr`` and ``col`` (:func:`sparse_maps`); the offsets go into iconsts (one
    array of each type: every array argument costs the call ~0.1 µs)."""
    ptr, col, val = sparse_maps(maps)
    iconsts = iconsts.copy()
    iconsts[I_PTR] = N_ICONSTS
    iconsts[I_COL] = N_ICONSTS + ptr.size
    iconsts[I_VAL] = N_CONSTS
    iconsts[I_TABLE] = N_CONSTS + val.size
    iconsts[I_TABLE_LEN] = table.shape[1]
    return (np.concatenate([consts, val, np.ravel(table)]),
            np.concatenate([iconsts, np.ravel(ptr), col]).astype(np.int64))


def sparse_maps(maps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The row maps M (2, ROW_SIZE, z size) as compressed rows: ``ptr`` (2, ROW_SIZE + 1) int64
    into ``col`` (int64) and ``val`` (float64), each row's nonzeros in column order."""
    stances, rows, _ = maps.shape
    ptr = np.zeros((stances, rows + 1), dtype=np.int64)
    cols, vals = [], []
    count = 0
    for st in range(stances):
        ptr[st, 0] = count
        for r in range(rows):
            nonzero = np.flatnonzero(maps[st, r])
            cols.append(nonzero)
            vals.append(maps[st, r, nonzero])
            count += len(nonzero)
            ptr[st, r + 1] = count
    return ptr, np.concatenate(cols).astype(np.int64), np.concatenate(vals).astype(np.float64)


@inline
def _actuate(action, consts, iconsts, state, istate, ctrl):
    """One copy's clipped action into its controls (:func:`walk_actuate`'s law; finite action)."""
    clipped = False
    base = I_MOTOR_OF + 4 * istate[STANCE]
    for j in range(4):
        a = action[j]
        lim = consts[C_LIMIT + j]
        u = max(-lim, min(lim, a))
        clipped = clipped or u != a
        state[U + j] = u
        ctrl[iconsts[base + j]] = -u if j < 2 else u
    istate[CLIPPED] = 1 if clipped else 0


@kernel(_sig(_I, _RA1, _R1, _RI1, _F1, _I1W, _F1))
def walk_actuate(action: np.ndarray, consts: np.ndarray, iconsts: np.ndarray, state: np.ndarray,
                 istate: np.ndarray, ctrl: np.ndarray) -> int:
    """Clip the action (4,) N·m (a motor driver saturates: u = max(−limit, min(limit, a))) and
    write the physical motors' controls: ``ctrl[MOTOR_OF[stance][j]] = sign_j · u_j`` (the stance
    leg's two negated). Stores u (``U``) and ``CLIPPED``. Returns ``ACTUATE_NONFINITE`` without
    writing anything when an entry is NaN or infinite, else ``ACTUATE_OK``."""
    for j in range(4):
        if not np.isfinite(action[j]):
            return ACTUATE_NONFINITE
    _actuate(action, consts, iconsts, state, istate, ctrl)
    return ACTUATE_OK


@kernel(_sig(_I, "ro(float64[:, :])", _R1, _RI1, "float64[:, ::1]", "int64[:, ::1]", "float64[:, :]"))
def walk_actuate_rows(actions: np.ndarray, consts: np.ndarray, iconsts: np.ndarray, work: np.ndarray,
                      istate: np.ndarray, ctrl: np.ndarray) -> int:
    """:func:`walk_actuate` for every copy at once (the rollout backend's batch): ``actions`` (N, 4)
    N·m, ``work`` / ``istate`` the copies' state rows, ``ctrl`` (N, nu) their controls (rows of
    the batch's state). Returns ``ACTUATE_NONFINITE`` without writing anything when any entry is
    NaN or infinite, else ``ACTUATE_OK``."""
    n = actions.shape[0]
    for i in range(n):
        for j in range(4):
            if not np.isfinite(actions[i, j]):
                return ACTUATE_NONFINITE
    for i in range(n):
        _actuate(actions[i], consts, iconsts, work[i], istate[i], ctrl[i])
    return ACTUATE_OK


@inline
def _true_state(state, iconsts, stance, nq, k):
    """Noise-free θ_k (rad) and θ̇_k (rad/s) of the stored measurement, relabelled by ``stance``
    (:func:`_axis_state` of the qpos and qvel stored in the state row)."""
    return _axis_state(state, Q, state, Q + nq, iconsts, stance, k)


@inline
def _axis_state(q, q0, v, v0, iconsts, stance, k):
    """Noise-free θ_k (rad) and θ̇_k (rad/s) from qpos q[q0:] and qvel v[v0:], relabelled by
    ``stance``: θ = A·(pitch, hip_st, knee_st, hip_sw, knee_sw) (walking.WalkSim._true_state)."""
    base = I_QPOS_OF + 5 * stance
    t, r = q[q0 + 2], v[v0 + 2]  # θ3 = pitch: the torso
    # from the torso out along the leg of axis k: the stance leg's hip then knee (k = 1, 0), or
    # the swing leg's (k = 3, 4), each joint's angle and rate added in turn
    first, joints = (base + 1, 2 - k) if k < 2 else (base + 3, k - 2)
    for m in range(joints):
        i = iconsts[first + m]
        t, r = t + q[q0 + i], r + v[v0 + i]
    return t, r


@inline
def _phase_features(t1, t2, r1, r2, consts, iconsts, z, f0):
    """s and the 23 phase features f into z[f0:] (VirtualConstraints.phase_features, same order
    of operations; the phase table in consts: the orbit's s samples, then θ̈_p* (rad/s²))."""
    inv_span = consts[C_INV_SPAN]
    p = 0.5 * (t1 + t2)
    p_dot = 0.5 * (r1 + r2)
    s = (p - consts[C_THETA_PLUS]) * inv_span
    s_dot = p_dot * inv_span
    t0 = iconsts[I_TABLE]
    size = iconsts[I_TABLE_LEN]
    pdd = t0 + size
    last = size - 1
    if s <= consts[t0]:
        p_ddot = consts[pdd]
    elif s >= consts[t0 + last]:
        p_ddot = consts[pdd + last]
    else:
        lo, hi = 0, size  # bisect_right(s samples, s) − 1
        while lo < hi:
            mid = (lo + hi) // 2
            if s < consts[t0 + mid]:
                hi = mid
            else:
                lo = mid + 1
        k = lo - 1
        w = (s - consts[t0 + k]) / (consts[t0 + k + 1] - consts[t0 + k])
        p_ddot = consts[pdd + k] + w * (consts[pdd + k + 1] - consts[pdd + k])
    s_ddot = p_ddot * inv_span
    if 0.0 <= s <= 1.0:
        x = s
        v = s_dot * s_dot  # B″ is zero outside [0, 1]
    else:
        x = 0.0 if s < 0.0 else 1.0
        v = 0.0
    x2 = x * x
    x3 = x2 * x
    x4 = x3 * x
    z[f0] = p
    z[f0 + 1] = p_dot
    z[f0 + 2] = p_ddot
    z[f0 + 3] = 1.0
    z[f0 + 4] = x
    z[f0 + 5] = x2
    z[f0 + 6] = x3
    z[f0 + 7] = x4
    z[f0 + 8] = x4 * x
    z[f0 + 9] = s_dot
    z[f0 + 10] = s_dot * x
    z[f0 + 11] = s_dot * x2
    z[f0 + 12] = s_dot * x3
    z[f0 + 13] = s_dot * x4
    z[f0 + 14] = v
    z[f0 + 15] = v * x
    z[f0 + 16] = v * x2
    z[f0 + 17] = v * x3
    z[f0 + 18] = s_ddot
    z[f0 + 19] = s_ddot * x
    z[f0 + 20] = s_ddot * x2
    z[f0 + 21] = s_ddot * x3
    z[f0 + 22] = s_ddot * x4
    return s


@inline
def _switch(mode, sensordata, istate, consts, iconsts):
    """Each foot's contact switch from its measured normal force F (its touch sensor, N), with
    hysteresis: an open switch closes when F > F_on, a closed one opens when F < F_off (< F_on), so
    a force that dips for a sample (MuJoCo's contact breaking and re-forming) or hovers near one
    threshold does not make it chatter. A reset sets each switch from F > F_on."""
    for leg in range(2):
        force = sensordata[iconsts[I_TOUCH + leg]]
        if mode == MODE_RESET or istate[SWITCH + leg] == 0:
            istate[SWITCH + leg] = 1 if force > consts[C_F_ON] else 0
        elif force < consts[C_F_OFF]:
            istate[SWITCH + leg] = 0


@inline
def _measure(fresh, qpos, qvel, sensordata, work, row, istate, consts, iconsts):
    """The measurement row of the stored stance (walking.WalkSim's former ``_measure_row``).

    ``fresh``: this step's first measurement (stores qpos/qvel, clears the touchdown flag, tests
    for a landing, which it returns); False: the re-measure after a swap (same readings, new
    labels). ``foot_contact`` is the switches' state (stance, swing); ``FOOT_CONTACTS`` the contact
    sensors' counts (MuJoCo's contacts of the feet, for the body-contact fall). z's sensor part
    holds the readings: copied from ``sensordata`` here with ideal sensors, written by the Python
    sensor chain with noise (then θ1, θ2 and the row's θ, θ̇ come
    from ``ENC`` and the torques from the true ``sensordata``)."""
    nq, nv, n_sensor = qpos.shape[0], qvel.shape[0], sensordata.shape[0]
    noisy = iconsts[I_NOISY] != 0
    st = istate[STANCE]
    z0 = iconsts[I_STATE_SIZE]  # z follows the state in the work row
    if fresh:
        for k in range(nq):
            work[Q + k] = qpos[k]
        for k in range(nv):
            work[Q + nq + k] = qvel[k]
        if not noisy:
            for k in range(n_sensor):
                work[z0 + k] = sensordata[k]
    if noisy:
        t1, t2, r1, r2 = work[ENC], work[ENC + 1], work[ENC + 5], work[ENC + 6]
    else:
        t1, r1 = _true_state(work, iconsts, st, nq, 0)
        t2, r2 = _true_state(work, iconsts, st, nq, 1)
    q0, f0 = z0 + iconsts[I_Z_QPOS], z0 + iconsts[I_Z_FEATURES]
    s = _phase_features(t1, t2, r1, r2, consts, iconsts, work, f0 + 4)
    found_a = sensordata[iconsts[I_CONTACT]]
    found_b = sensordata[iconsts[I_CONTACT + 1]]
    sw_leg = 1 - st
    on_st, on_sw = istate[SWITCH + st], istate[SWITCH + sw_leg]
    tis = work[TIME_IN_STEP]
    for k in range(nq + nv):
        work[q0 + k] = work[Q + k]
    work[f0] = 1.0
    work[f0 + 1] = tis
    work[f0 + 2] = 1.0 if on_st != 0 else 0.0
    work[f0 + 3] = 1.0 if on_sw != 0 else 0.0
    # row = M[stance] · z over M's nonzeros (column order, from 0.0)
    n_rows = row.shape[0]
    ptr = iconsts[I_PTR] + st * (n_rows + 1)
    col, val = iconsts[I_COL], iconsts[I_VAL]
    for r in range(n_rows):
        acc = 0.0
        for k in range(iconsts[ptr + r], iconsts[ptr + r + 1]):
            acc += consts[val + k] * work[z0 + iconsts[col + k]]
        row[r] = acc
    if noisy:  # the encoders' readings, and the torques from the true currents
        for k in range(10):
            row[k] = work[ENC + k]
        for r in range(iconsts[I_TORQUE], iconsts[I_TORQUE + 1]):
            acc = 0.0
            for k in range(iconsts[ptr + r], iconsts[ptr + r + 1]):
                c = iconsts[col + k]
                acc += consts[val + k] * (sensordata[c] if c < n_sensor else work[z0 + c])
            row[r] = acc
    work[PHASE] = s
    work[HIP] = work[Q + 1]
    work[PITCH] = work[Q + 2]
    work[X] = work[Q]
    work[FOOT_CONTACTS] = found_a + found_b
    landed = False
    if fresh:
        istate[TOUCHDOWN] = 0
        if on_sw != 0 and s > 0.5 and tis >= consts[C_MIN_STEP_TIME]:
            # Swing foot height rate relative to the stance foot (m/s), leg kinematics.
            a0, w0 = _true_state(work, iconsts, st, nq, 0)
            a1, w1 = _true_state(work, iconsts, st, nq, 1)
            a3, w3 = _true_state(work, iconsts, st, nq, 3)
            a4, w4 = _true_state(work, iconsts, st, nq, 4)
            l1, l2 = consts[C_LENGTH], consts[C_LENGTH + 1]
            l4, l5 = consts[C_LENGTH + 3], consts[C_LENGTH + 4]
            z_rate = (-l1 * math.sin(a0) * w0 - l2 * math.sin(a1) * w1
                      + l4 * math.sin(a3) * w3 + l5 * math.sin(a4) * w4)
            landed = z_rate < 0.0
    return landed


@inline
def _step_measure(mode, ncon, qpos, qvel, sensordata, work, row, istate, consts, iconsts):
    """:func:`walk_measure` after its warning check (the law, for one copy)."""
    state = work
    if mode == MODE_RESET:
        state[X_BEFORE] = qpos[0]
        _switch(mode, sensordata, istate, consts, iconsts)
        _measure(True, qpos, qvel, sensordata, work, row, istate, consts, iconsts)
        return MEASURED
    dt = consts[C_DT]
    state[TIME_IN_STEP] += dt
    nq = qpos.shape[0]
    _switch(mode, sensordata, istate, consts, iconsts)
    if _measure(True, qpos, qvel, sensordata, work, row, istate, consts, iconsts):
        st = istate[STANCE]
        a0, _ = _true_state(state, iconsts, st, nq, 0)
        a1, _ = _true_state(state, iconsts, st, nq, 1)
        a3, _ = _true_state(state, iconsts, st, nq, 3)
        a4, _ = _true_state(state, iconsts, st, nq, 4)
        l1, l2 = consts[C_LENGTH], consts[C_LENGTH + 1]
        l4, l5 = consts[C_LENGTH + 3], consts[C_LENGTH + 4]
        state[STEP_LENGTH] = l1 * math.sin(a0) + l2 * math.sin(a1) - l4 * math.sin(a3) - l5 * math.sin(a4)
        state[STEP_DURATION] = state[TIME_IN_STEP]
        istate[STEP_COUNT] += 1
        istate[STANCE] = 1 - st
        state[TIME_IN_STEP] = 0.0
        state[STEADY_UNTIL] = -np.inf  # the axis map changed: re-apply the disturbance
        if iconsts[I_NOISY] != 0:  # the same readings, relabelled
            for k in range(2):
                for j in range(2):
                    a, b = ENC + 5 * k + j, ENC + 5 * k + 4 - j
                    state[a], state[b] = state[b], state[a]
        _measure(False, qpos, qvel, sensordata, work, row, istate, consts, iconsts)
        istate[TOUCHDOWN] = 1
    state[VELOCITY] = (state[X] - state[X_BEFORE]) / dt  # m/s over the step (Walker2d's Δx/dt)
    state[X_BEFORE] = state[X]
    state[CONTACTS] = ncon
    return MEASURED


@kernel(_sig(_I, _I, _I, _R1, _R1, _R1, _RW1, _F1, _F1, _I1W, _R1, _RI1))
def walk_measure(mode: int, ncon: int, qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray,
                 warnings: np.ndarray, work: np.ndarray, row: np.ndarray, istate: np.ndarray,
                 consts: np.ndarray, iconsts: np.ndarray) -> int:
    """One copy's step after the physics (``MODE_STEP``), or its measurement after a reset
    (``MODE_RESET``).

    Args:
      mode: MODE_STEP or MODE_RESET. ncon: MjData.ncon (contacts after the step).
      qpos, qvel, sensordata: the copy's MjData arrays (m, rad; m/s, rad/s; the sensors' units).
      warnings: MjData.warning.number (int32): any nonzero count in MODE_STEP returns
        MUJOCO_WARNING at once (the state diverged; MuJoCo reset it).
      work: the copy's float state (module columns, ``iconsts[I_STATE_SIZE]`` long), then z
        (``ZLayout``; its sensor part the processed readings with sensor noise on).
      row: (ROW_SIZE) the measurement row, written. istate: the copy's int state.
      consts, iconsts: the core's constants (:func:`pack_constants`).

    MODE_STEP: time_in_step += dt; the contact switches (:func:`_switch`); measure; at a touchdown
    (the swing foot's switch closed, the foot moving down, s > 0.5, time_in_step ≥ min_step_time)
    record the step (length from the legs' kinematics, duration), swap the stance leg (θ⁺ = (θ5, …,
    θ1)⁻, encoders too), re-measure; then what the
    task reads: ``VELOCITY`` = Δx/dt of the hip over the step (m/s) and ``CONTACTS`` = ncon
    (beside ``HIP``, ``PITCH``, ``FOOT_CONTACTS`` and ``U`` of the measurement). Returns
    MEASURED, or MUJOCO_WARNING (nothing written).
    """
    if mode == MODE_STEP:
        for k in range(warnings.shape[0]):
            if warnings[k] != 0:
                return MUJOCO_WARNING
    return _step_measure(mode, ncon, qpos, qvel, sensordata, work, row, istate, consts, iconsts)


@kernel(_sig(_I, "ro(int32[::1])", "ro(float64[:, :])", "ro(float64[:, :])", "ro(float64[:, ::1])",
             "ro(boolean[::1])", "float64[:, ::1]", "float64[:, ::1]", "int64[:, ::1]", _R1, _RI1))
def walk_measure_rows(ncon: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray,
                      blown: np.ndarray, work: np.ndarray, rows: np.ndarray, istate: np.ndarray,
                      consts: np.ndarray, iconsts: np.ndarray) -> int:
    """:func:`walk_measure` (``MODE_STEP``) for every copy at once, after the rollout backend's
    batch step: ``ncon`` (N,) and ``qpos``, ``qvel``, ``sensordata`` (N, ·) the batch's outputs,
    ``blown`` (N,) the copies MuJoCo reset in the step (left untouched: their fault is the
    caller's), ``work``, ``rows``, ``istate`` the copies' state and measurement rows, one gait's
    constants for all. With sensor noise, z's sensor part and ``ENC`` hold the chain's readings
    (as :func:`walk_measure` takes them). Returns the number of touchdowns in the step."""
    touchdowns = 0
    for i in range(ncon.shape[0]):
        if blown[i]:
            continue
        _step_measure(MODE_STEP, ncon[i], qpos[i], qvel[i], sensordata[i], work[i], rows[i], istate[i],
                      consts, iconsts)
        touchdowns += istate[i, TOUCHDOWN]
    return touchdowns


@kernel(_sig("void", "ro(float64[:, ::1])", "ro(int64[:, ::1])", "float64[:, ::1]", "int64[:, ::1]",
             "boolean[:, ::1]"))
def gait_info(work: np.ndarray, istate: np.ndarray, floats: np.ndarray, ints: np.ndarray,
              flags: np.ndarray) -> None:
    """The step info's gait columns of every copy in one call (the vector env's ``info``):
    ``floats`` (4, N) = STEP_LENGTH (m), STEP_DURATION (s), PHASE, PUSH (N); ``ints`` (2, N) =
    STEP_COUNT, STANCE; ``flags`` (2, N) = TOUCHDOWN, CLIPPED."""
    for i in range(work.shape[0]):
        floats[0, i] = work[i, STEP_LENGTH]
        floats[1, i] = work[i, STEP_DURATION]
        floats[2, i] = work[i, PHASE]
        floats[3, i] = work[i, PUSH]
        ints[0, i] = istate[i, STEP_COUNT]
        ints[1, i] = istate[i, STANCE]
        flags[0, i] = istate[i, TOUCHDOWN] != 0
        flags[1, i] = istate[i, CLIPPED] != 0


@kernel(_sig("void", "ro(float64[:, :])", "ro(float64[:, :])", "ro(int64[:, ::1])", _RI1, _RI1,
             "float64[:, ::1]", "float64[:, ::1]"))
def walk_true_axes(qpos: np.ndarray, qvel: np.ndarray, istate: np.ndarray, iconsts: np.ndarray,
                   rows: np.ndarray, theta: np.ndarray, rates: np.ndarray) -> None:
    """The noise-free θ (rad) and θ̇ (rad/s), axis order, of copies ``rows`` from their qpos and
    qvel (N, ·), relabelled by each copy's stance (:func:`_axis_state`): the encoders' input of
    the batch's sensor chain (the rollout backend with sensor noise)."""
    for i in rows:
        st = istate[i, STANCE]
        for k in range(5):
            theta[i, k], rates[i, k] = _axis_state(qpos[i], 0, qvel[i], 0, iconsts, st, k)
