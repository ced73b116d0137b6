"""Compiled loops of the batched step: one call where numpy would need a dozen.

A batch step of the vector env is dominated, at small N, by the fixed cost of numpy calls (about
1 µs each on the machines of ``benchmarks/speed.py``), not by arithmetic: clipping the actions,
the tracking error and the stance foot's ground reaction took ~40 numpy calls per step. Each function here
does one of those passes over all copies in one loop compiled by numba, with the same
floating-point operations in the same order as the numpy code it replaces (element-wise
products, sums over an axis from left to right as ``np.add.reduce`` does for five numbers), so the
results are bit-identical to the single env's. ``tests/test_kernels.py`` checks each against a
numpy transcription of its formula.

Every function writes into arrays the caller owns (``out`` arguments) and allocates nothing.
Shapes: N copies, nu actuators, five axes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from biped_env.accel import inline, kernel
from biped_env.accel import signature as _sig
from biped_env.model.axes import running_sum

__all__ = ["ACTIONS_WITHIN", "ACTIONS_BEYOND", "ACTIONS_NONFINITE", "scan_actions", "clip_actions",
           "foot_constants", "foot_reaction", "ground_reaction_law", "measure_rows", "link_acceleration",
           "measure_split", "measure_any", "measured_step", "gather_columns", "clocks_advanced",
           "clock_targets", "clocks_match", "sensor_chain"]

# Each kernel has one signature (one compile, at its first call: biped_env.accel). Arrays of any
# layout: views into the observation and sensor buffers are strided. Inputs are typed read-only
# (writable arrays pass too), outputs writable.
_F1, _F2, _F3 = "float64[:]", "float64[:, :]", "float64[:, :, :]"
_B1, _F, _I, _B = "boolean[:]", "float64", "int64", "boolean"
_B2 = "boolean[:, :]"
_R1, _R2, _R3 = (f"ro({t})" for t in (_F1, _F2, _F3))
_RB1 = "ro(boolean[:])"
_I1W = "int64[:]"
_RI1 = "ro(int64[:])"
_RI2 = "ro(int64[:, :])"
_VOID = "void"

# scan_actions' verdicts.
ACTIONS_WITHIN = 0  # every |a| within the smallest torque limit: nothing to clip
ACTIONS_BEYOND = 1  # finite, some beyond a limit: clip
ACTIONS_NONFINITE = 2  # a NaN or an infinity


@kernel(_sig(_I, _R2, _F))
def scan_actions(actions: np.ndarray, min_limit: float) -> int:
    """Classify (N, nu) actions (N·m) against ``min_limit`` (N·m, the smallest torque limit)."""
    verdict = ACTIONS_WITHIN
    for i in range(actions.shape[0]):
        for j in range(actions.shape[1]):
            a = actions[i, j]
            if not np.isfinite(a):
                return ACTIONS_NONFINITE
            if a > min_limit or a < -min_limit:
                verdict = ACTIONS_BEYOND
    return verdict


@kernel(_sig(_VOID, _R2, _R1, _F2, _B1))
def clip_actions(actions: np.ndarray, limit: np.ndarray, u: np.ndarray, clipped: np.ndarray) -> None:
    """u = min(max(a, −limit), limit) (a motor driver saturates; N·m) and clipped[i] = any u ≠ a.

    ``actions``, ``u``: (N, nu); ``limit``: (nu,) N·m, > 0; ``clipped``: (N,) bool."""
    for i in range(actions.shape[0]):
        hit = False
        for j in range(actions.shape[1]):
            a = actions[i, j]
            v = min(a, limit[j])
            v = max(v, -limit[j])
            u[i, j] = v
            hit = hit or v != a
        clipped[i] = hit


def foot_constants(foot: Any) -> np.ndarray:
    """A FootParams' ankle_height (m), friction (μ), heel and toe (m) as one read-only (4,) array
    (:func:`measured_step`'s ``foot_constants``)."""
    constants = np.array([foot.ankle_height, foot.friction, foot.heel, foot.toe] if foot is not None
                         else [0.0, 0.0, 0.0, 0.0])
    constants.flags.writeable = False
    return constants


@inline
def _error_row(i, theta_ref, true_theta, err, extent):
    """Row i of the tracking error err = θ̄ − θ (rad) and of the links' extent maxₖ |θₖ| (rad)."""
    largest = 0.0
    for k in range(5):
        err[i, k] = theta_ref[i, k] - true_theta[i, k]
        a = abs(true_theta[i, k])
        if a > largest:
            largest = a
    extent[i] = largest


@inline
def ground_reaction_law(c, minus_s, force_x, force_z, torque_y, ankle_applied, push_x, push_z, ankle_height,
                        friction, heel, toe):
    """The stance foot's ground reaction from one copy's ankle readings (:mod:`biped_env.model.foot`),
    the one source of :func:`foot_reaction`, :func:`measured_step` and the single env's info.

    Args: the site's x axis in the world (``c`` = cos θ1, ``minus_s`` = −sin θ1); the ankle's
    ``force_x``, ``force_z`` (N) and ``torque_y`` (N·m) in the site frame; ``ankle_applied`` the
    disturbance's generalized force on the ankle hinge (N·m); ``push_x``, ``push_z`` a torso push
    (N, world frame; 0.0 for none); ``ankle_height``, ``heel``, ``toe`` m; ``friction`` μ.

    Returns (Fx, Fz) N, the centre of pressure x_p m (inf where Fz ≤ 0), tipping (x_p outside
    [−heel, toe], or a lifting foot) and slipping (|Fx| > μ·Fz, or a lifting foot).
    """
    fx = c * force_x - minus_s * force_z  # site frame → world: x_w = c·x + s·z
    fz = c * force_z + minus_s * force_x  # z_w = −s·x + c·z
    fx -= push_x  # (x − 0.0 = x bit for bit: no push, no change)
    fz -= push_z
    if fz <= 0.0:  # the foot would lift: no centre of pressure
        return fx, fz, np.inf, True, True
    # −(M + h·Gx) with M = torque_y − ankle_applied (exactly the negation: IEEE rounding is
    # symmetric), and x_p = −(M + h·Gx) / Gz
    minus_moment = ankle_applied - torque_y
    minus_moment -= ankle_height * fx
    x = minus_moment / fz
    return fx, fz, x, x < -heel or x > toe, abs(fx) > friction * fz


@inline
def _foot_row(i, wrench, applied, ankle_row, push, ankle_height, friction, heel, toe, force, cop, tipping,
              slipping):
    """Row i of :func:`foot_reaction`: the ankle's applied moment Σ_k ankle_row[k]·applied[i, k]
    (from the last k), then :func:`ground_reaction_law`."""
    last = ankle_row.shape[0] - 1
    ankle = ankle_row[last] * applied[i, last]
    for k in range(last - 1, -1, -1):
        ankle = ankle + ankle_row[k] * applied[i, k]
    push_x, push_z = (push[i, 0], push[i, 2]) if push.shape[0] > 0 else (0.0, 0.0)
    fx, fz, x, tips, slips = ground_reaction_law(wrench[i, 6], wrench[i, 8], wrench[i, 0], wrench[i, 2],
                                                 wrench[i, 4], ankle, push_x, push_z, ankle_height, friction,
                                                 heel, toe)
    force[i, 0] = fx
    force[i, 1] = fz
    cop[i] = x
    tipping[i] = tips
    slipping[i] = slips


@kernel(_sig(_VOID, _R2, _R2, _R1, _R2, _F, _F, _F, _F, _F2, _F1, _B1, _B1))
def foot_reaction(wrench: np.ndarray, applied: np.ndarray, ankle_row: np.ndarray, push: np.ndarray,
                  ankle_height: float, friction: float, heel: float, toe: float, force: np.ndarray,
                  cop: np.ndarray, tipping: np.ndarray, slipping: np.ndarray) -> None:
    """The stance foot's ground reaction of every copy (:func:`biped_env.sim.foot_reaction.ground_reaction`).

    Args:
      wrench: (N, 9) ankle readings: force (N) and torque (N·m) in the site frame, then the site's
        x axis in the world (cos θ1, 0, −sin θ1).
      applied, ankle_row: the disturbance's generalized force on the ankle hinge (N·m) is
        Σ_k ankle_row[k]·applied[i, k], summed from the last k (for the axis torques d (N, 5) and
        the first column of A, the running sum of u = Aᵀ·d that qfrc_applied holds; for that force
        itself, (N, 1) and [1]).
      push: (N, 3) a torso push (N, world frame; its x and z are not carried by the foot), or
        (0, 3) for none.
      ankle_height, heel, toe: m; friction: μ.

    Writes ``force`` (N, 2) = (Fx, Fz) N, ``cop`` (N,) m (inf where Fz ≤ 0), ``tipping`` and
    ``slipping`` (N,) bool (a lifting foot tips and slips).
    """
    for i in range(wrench.shape[0]):
        _foot_row(i, wrench, applied, ankle_row, push, ankle_height, friction, heel, toe, force, cop, tipping,
                  slipping)


@inline
def _motor_torque(current, km):
    """τ = Km·I (N·m; eq. 9) of a motor's measured current I (A) and its Km (N·m/A)."""
    return current * km


@inline
def _measure_row(i, qv, sensors, km, theta_pair, readings, joint_torque):
    """Row i of :func:`measure_rows`."""
    n_accel = sensors.shape[1] - 5
    for r in range(2):
        running_sum(qv[i, r], theta_pair[i, r])
    for j in range(sensors.shape[1]):
        readings[i, j] = sensors[i, j]
    for k in range(5):
        joint_torque[i, k] = _motor_torque(sensors[i, n_accel + k], km[k])


@inline
def _link_acceleration_row(i, accel, inv_spacing, theta_ddot):
    """Row i of :func:`link_acceleration`."""
    for k in range(5):
        theta_ddot[i, k] = (accel[i, 6 * k + 3] - accel[i, 6 * k]) * inv_spacing[k]


@kernel(_sig(_VOID, _RI1, _R3, _R2, _R1, _F3, _F2, _F2))
def measure_rows(rows: np.ndarray, qv: np.ndarray, sensors: np.ndarray, km: np.ndarray,
                 theta_pair: np.ndarray, readings: np.ndarray, joint_torque: np.ndarray) -> None:
    """The encoders and the copied sensors of copies ``rows`` (serial chain, sensors adjacent).

    Args:
      rows: the row indices to measure (int64).
      qv: (N, 2, 5) joint angles q (rad) and rates q̇ (rad/s).
      sensors: (N, 30 + 5) MuJoCo's accelerometer readings (m/s²) then motor currents (A).
      km: (5,) Km per joint, N·m/A.

    Writes θ = A·q and θ̇ = A·q̇ (running sums over the chain, :func:`biped_env.model.axes.running_sum`) into
    ``theta_pair`` (N, 2, 5), the readings into ``readings`` (N, 35) and τ = Km·I (eq. 9) into
    ``joint_torque`` (N, 5).
    """
    for i in rows:
        _measure_row(i, qv, sensors, km, theta_pair, readings, joint_torque)


@kernel(_sig(_VOID, _R2, _R2, _R2, _F2, _F2, _F2))
def measure_split(qpos: np.ndarray, qvel: np.ndarray, sensors: np.ndarray, theta: np.ndarray,
                  theta_dot: np.ndarray, readings: np.ndarray) -> None:
    """:func:`measure_rows` for joint angles and rates in separate arrays (the single env reads
    them straight from MjData) and without τ: θ = A·q and θ̇ = A·q̇ (running sums over the chain,
    :func:`biped_env.model.axes.running_sum`) into ``theta``, ``theta_dot`` (N, 5), the
    accelerometer and current readings ``sensors`` (N, 35) copied into ``readings``."""
    for i in range(qpos.shape[0]):
        running_sum(qpos[i], theta[i])
        running_sum(qvel[i], theta_dot[i])
        for j in range(sensors.shape[1]):
            readings[i, j] = sensors[i, j]


@kernel(_sig(_VOID, _R2, _R2, _R2, _R2, _R1, _RI1, _F2, _F2, _F2, _F2, _F2))
def measure_any(q: np.ndarray, qdot: np.ndarray, sens_accel: np.ndarray, sens_current: np.ndarray,
                km: np.ndarray, actuated: np.ndarray, theta: np.ndarray, theta_dot: np.ndarray,
                accel: np.ndarray, current: np.ndarray, joint_torque: np.ndarray) -> None:
    """:func:`measure_rows` in the other cases, every copy: the sensors wherever they are and
    currents of the ``actuated`` joints only (a passive ankle).

    Args:
      q, qdot: (N, 5) joint angles (rad) and rates (rad/s) of a serial chain, or (0, 0) both
        (θ, θ̇ computed elsewhere: another axis map).
      sens_accel: (N, 30) accelerometer readings (m/s²); sens_current: (N, nu) motor currents (A).
      km: (nu,) Km per motor, N·m/A; actuated: (nu,) the joint (column) of each motor.

    Writes θ = A·q and θ̇ = A·q̇ (running sums over the chain) into ``theta``, ``theta_dot``
    (N, 5), the readings into ``accel`` (N, 30) and the actuated columns of ``current`` (N, 5)
    and, where ``joint_torque`` has rows, τ = Km·I (eq. 9) into its actuated columns (N, 5).
    """
    encoders = q.shape[0] > 0
    torques = joint_torque.shape[0] > 0
    for i in range(sens_accel.shape[0]):
        if encoders:
            running_sum(q[i], theta[i])
            running_sum(qdot[i], theta_dot[i])
        for j in range(sens_accel.shape[1]):
            accel[i, j] = sens_accel[i, j]
        for j in range(actuated.shape[0]):
            c = sens_current[i, j]
            current[i, actuated[j]] = c
            if torques:
                joint_torque[i, actuated[j]] = _motor_torque(c, km[j])


@kernel(_sig(_VOID, _RI1, _R2, _R1, _F2))
def link_acceleration(rows: np.ndarray, accel: np.ndarray, inv_spacing: np.ndarray,
                      theta_ddot: np.ndarray) -> None:
    """α_k = (a_x,distal − a_x,proximal) / spacing_k (rad/s², docs/model.md) of copies ``rows``.

    ``accel``: (N, 30) readings, link-major, proximal then distal site, xyz (m/s²);
    ``inv_spacing``: (5,) 1/m; writes ``theta_ddot`` (N, 5)."""
    for i in rows:
        _link_acceleration_row(i, accel, inv_spacing, theta_ddot)


@kernel(_sig(_VOID, _R3, _R2, _R1, _F3, _F2, _F2, _R1, _F2, _R2, _R2, _F2, _F1, _R2, _R2, _R1, _R2, _R1,
             _F2, _F1, _B2))
def measured_step(qv: np.ndarray, sensors: np.ndarray, km: np.ndarray, theta_pair: np.ndarray,
                  readings: np.ndarray, joint_torque: np.ndarray, inv_spacing: np.ndarray,
                  theta_ddot: np.ndarray, theta_ref: np.ndarray, true_theta: np.ndarray, err: np.ndarray,
                  extent: np.ndarray, wrench: np.ndarray, applied: np.ndarray, ankle_row: np.ndarray,
                  push: np.ndarray, foot: np.ndarray, force: np.ndarray, cop: np.ndarray,
                  foot_flags: np.ndarray) -> None:
    """The common batch step after the physics, every copy, in one call: :func:`measure_rows`,
    :func:`link_acceleration` (from the accelerometer readings, the first 30 of ``sensors``),
    the tracking error ``err`` = θ̄ − θ (rad, (N, 5)), the links' ``extent`` maxₖ |θₖ| (rad,
    (N,)) and, where ``wrench`` has rows,
    :func:`foot_reaction` (tipping and slipping into ``foot_flags`` (2, N); ``foot``: the foot's
    constants, :func:`foot_constants`), row by row (each row reads only what the same row wrote:
    the same values as the separate passes). For exact sensors (no chain between the readings
    and θ̈) and a reference written at reset only."""
    has_foot = wrench.shape[0] > 0
    for i in range(qv.shape[0]):
        _measure_row(i, qv, sensors, km, theta_pair, readings, joint_torque)
        _link_acceleration_row(i, sensors, inv_spacing, theta_ddot)
        _error_row(i, theta_ref, true_theta, err, extent)
        if has_foot:
            _foot_row(i, wrench, applied, ankle_row, push, foot[0], foot[1], foot[2], foot[3], force, cop,
                      foot_flags[0], foot_flags[1])


@kernel(_sig(_VOID, _R2, _RI2, _F1))
def gather_columns(obs: np.ndarray, table: np.ndarray, out: np.ndarray) -> None:
    """The observation rows (N, W) regrouped key by key into one flat buffer: for each row
    (start, offset, width) of ``table`` (K, 3), out[offset + i·width + j] = obs[i, start + j],
    so that each key's (N, width) block is contiguous (the vector env's fresh observation)."""
    n = obs.shape[0]
    for k in range(table.shape[0]):
        start, offset, width = table[k, 0], table[k, 1], table[k, 2]
        for i in range(n):
            base = offset + i * width
            for j in range(width):
                out[base + j] = obs[i, start + j]


@kernel(_sig(_VOID, _R1, _F, _I, _F1, _F1))
def clock_targets(time: np.ndarray, h: float, nstep: int, before: np.ndarray, expected: np.ndarray) -> None:
    """before = time and expected = time + h + … + h (``nstep`` additions, in MuJoCo's order of
    ``d->time += timestep``), s, for every copy: the clocks a clean step of ``nstep`` substeps of
    ``h`` s ends at (:class:`biped_env.sim.backends.StateBatch`)."""
    for i in range(time.shape[0]):
        t = time[i]
        before[i] = t
        for _ in range(nstep):
            t += h
        expected[i] = t


@kernel(_sig(_B, _R1, _R1))
def clocks_match(time: np.ndarray, expected: np.ndarray) -> bool:
    """Whether every clock equals its expected value (s): no copy was reset by MuJoCo."""
    for i in range(time.shape[0]):
        if time[i] != expected[i]:
            return False
    return True


@kernel(_sig(_B, _R1, _R1, _F1))
def clocks_advanced(after: np.ndarray, before: np.ndarray, advance: np.ndarray) -> bool:
    """advance = after − before (s) for every copy; whether every clock moved forward (a copy
    that blew up inside ``mujoco.rollout`` was reset by MuJoCo: its clock did not)."""
    forward = True
    for i in range(after.shape[0]):
        step = after[i] - before[i]
        advance[i] = step
        forward = forward and step > 0.0
    return forward


@inline
def _quantized(x, resolution):
    """resolution · round(x / resolution), halves to even (``np.rint``); resolution 0: x."""
    return np.rint(x / resolution) * resolution if resolution > 0.0 else x


@inline
def _noisy_row(x, i, normals, p, std, resolution):
    """Row i of x: + std·(copy i's normals from p on), then quantized; the next unused normal."""
    for k in range(x.shape[1]):
        v = x[i, k]
        if std > 0.0:
            v = v + normals[i, p + k] * std
        x[i, k] = _quantized(v, resolution)
    return p + x.shape[1] if std > 0.0 else p


@kernel(_sig(_VOID, _RI1, _F2, _F2, _F2, _F2, _R2, _I1W, _R1, _F, _B, _F2, _B1))
def sensor_chain(rows: np.ndarray, theta: np.ndarray, theta_dot: np.ndarray, accel: np.ndarray,
                 current: np.ndarray, normals: np.ndarray, pos: np.ndarray, config: np.ndarray,
                 accel_beta: float, has_filter: bool, accel_state: np.ndarray, primed: np.ndarray) -> None:
    """The readings of copies ``rows`` through :class:`biped_env.sim.sensors.SensorChain`, in its order.

    Args:
      rows: the copies (row indices, int64).
      theta, theta_dot (N, 5) rad, rad/s; accel (N, 30) m/s²; current (N, 5) A: processed in place.
      normals: (N, block) each copy's pre-drawn standard normals; pos: (N,) the first unused one
        of each row (advanced here by the readings that get noise).
      config: (7,) the noise standard deviations and quanta (0 = none): encoder_noise,
        encoder_resolution, encoder_rate_noise, accel_noise, accel_resolution, current_noise,
        current_resolution.
      accel_beta: the accelerometer low-pass's β (with ``has_filter``);
      accel_state (N, 30), primed (N,): its state (an unprimed row starts at its reading).

    Per reading: x + std·w (w the next normal of the copy, readings in the order θ, θ̇, a, I),
    then for the accelerometers y ← y + β(x − y), then quantization. The operations of the
    numpy chain, element by element.
    """
    enc_std, enc_res, rate_std, acc_std, acc_res, cur_std, cur_res = (
        config[0], config[1], config[2], config[3], config[4], config[5], config[6])
    for i in rows:
        p = _noisy_row(theta, i, normals, pos[i], enc_std, enc_res)
        p = _noisy_row(theta_dot, i, normals, p, rate_std, 0.0)
        fresh = has_filter and not primed[i]
        for k in range(accel.shape[1]):
            x = accel[i, k]
            if acc_std > 0.0:
                x = x + normals[i, p + k] * acc_std
            if has_filter:
                y = x if fresh else accel_state[i, k]  # (an unprimed filter starts at the reading)
                y += accel_beta * (x - y)  # y ← y + β(x − y)
                accel_state[i, k] = y
                x = y
            accel[i, k] = _quantized(x, acc_res)
        if has_filter:
            primed[i] = True
        if acc_std > 0.0:
            p += accel.shape[1]
        p = _noisy_row(current, i, normals, p, cur_std, cur_res)
        pos[i] = p
