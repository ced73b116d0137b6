"""The walking core's compiled step (biped_env/sim/walk_kernels.py) against a transcription of
the Python step it replaced: the measurement row as ``maps[stance] · z`` (numpy) with the phase
features of ``VirtualConstraints.phase_features``, the touchdown test and swap, falls, reward."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_env.walking import kernels as wk
from biped_env.walking.env import Biped5WalkEnv
from biped_env.walking.row import MOTOR_OF, MOTOR_SIGN, QPOS_OF, ROW_SIZE
from controllers import AFCCAController


def _true_state(q, v, stance):
    """θ (rad), θ̇ (rad/s) = A·(pitch, hip_st, knee_st, hip_sw, knee_sw), relabelled by stance."""
    _, i1, i2, i3, i4 = QPOS_OF[stance]
    p, t2, t4 = q[2], q[2] + q[i1], q[2] + q[i3]
    r2, r4 = v[2] + v[i1], v[2] + v[i3]
    return [t2 + q[i2], t2, p, t4, t4 + q[i4]], [r2 + v[i2], r2, v[2], r4, r4 + v[i4]]


def _reference_measure(sim, q, v, sensordata, stance, tis):
    """Phase s, the row (ROW_SIZE,) and the contact readings, as the former Python step (ideal
    sensors): z packed from MjData's arrays and the phase features, then a dense product."""
    t, w = _true_state(q, v, stance)
    s, features = sim.constraints.phase_features(t[0], t[1], w[0], w[1])
    fa, fb = (float(sensordata[a]) for a in sim.index.contact_adr[:2])
    found_st, found_sw = (fa, fb) if stance == 0 else (fb, fa)
    zl = sim._z_layout
    z = np.zeros(zl.size)
    z[zl.sensor], z[zl.qpos], z[zl.qvel] = sensordata, q, v
    z[zl.features: zl.features + 4] = [1.0, tis, float(found_st > 0.0), float(found_sw > 0.0)]
    z[zl.features + 4: zl.features + 4 + len(features)] = features
    return s, sim._maps[stance] @ z, fa + fb, found_sw


def _reference_step(sim, before_f, before_n, q, v, sensordata, ncon, step=True):
    """The former ``_step_row`` after the physics (and ``_swap``), on a copy of the state."""
    cfg = sim.config
    f, n = before_f.copy(), before_n.copy()
    st = int(n[wk.STANCE])
    tis = f[wk.TIME_IN_STEP] + (sim.dt if step else 0.0)
    s, row, contacts, found_sw = _reference_measure(sim, q, v, sensordata, st, tis)
    touchdown = False
    l1, l2, _, l4, l5 = sim._lengths.tolist()
    if step and found_sw > 0.0 and s > 0.5 and tis >= cfg.min_step_time:
        t, w = _true_state(q, v, st)
        z_rate = (-l1 * math.sin(t[0]) * w[0] - l2 * math.sin(t[1]) * w[1]
                  + l4 * math.sin(t[3]) * w[3] + l5 * math.sin(t[4]) * w[4])
        if z_rate < 0.0:
            touchdown = True
            f[wk.STEP_LENGTH] = (l1 * math.sin(t[0]) + l2 * math.sin(t[1])
                                 - l4 * math.sin(t[3]) - l5 * math.sin(t[4]))
            f[wk.STEP_DURATION] = tis
            n[wk.STEP_COUNT] += 1
            st = 1 - st
            tis = 0.0
            s, row, contacts, found_sw = _reference_measure(sim, q, v, sensordata, st, tis)
    n[wk.STANCE], n[wk.TOUCHDOWN] = st, int(touchdown)
    f[wk.TIME_IN_STEP], f[wk.PHASE], f[wk.FOOT_CONTACTS] = tis, s, contacts
    fall = (wk.FALL_HIP_HEIGHT if q[1] < cfg.fall_height else
            wk.FALL_TORSO_PITCH if abs(q[2]) > cfg.fall_pitch else
            wk.FALL_BODY_CONTACT if ncon > contacts else wk.FALL_NONE)
    if step:
        velocity = (q[0] - f[wk.X_BEFORE]) / sim.dt
        target = sim.target_speed
        forward = cfg.forward_reward_weight * min(velocity, target) / target
        survive = 0.0 if fall else cfg.healthy_reward
        u = f[wk.U: wk.U + 4]
        effort = -cfg.ctrl_cost_weight / 4.0 * float(np.sum(u * u / sim.torque_limit**2))
        f[wk.REWARD_FORWARD], f[wk.REWARD_SURVIVE], f[wk.REWARD_CTRL] = forward, survive, effort
        f[wk.REWARD] = forward + survive + effort
    else:
        fall = wk.FALL_NONE
    f[wk.X_BEFORE] = q[0]
    return row, f, n, fall


def _assert_matches(sim, row, f, n, expected):
    row_ref, f_ref, n_ref, _ = expected
    np.testing.assert_allclose(row, row_ref, rtol=1e-12, atol=1e-10)
    np.testing.assert_array_equal(n, n_ref)
    cols = [wk.PHASE, wk.TIME_IN_STEP, wk.STEP_LENGTH, wk.STEP_DURATION, wk.X_BEFORE, wk.REWARD,
            wk.REWARD_FORWARD, wk.REWARD_SURVIVE, wk.REWARD_CTRL, wk.FOOT_CONTACTS]
    np.testing.assert_allclose(f[cols], f_ref[cols], rtol=1e-12, atol=1e-12)


def test_walk_step_matches_the_python_step_on_both_legs_and_at_touchdowns():
    """Every step of an AFC-CA walk (1.5 s: three touchdowns, both stance legs): the kernel's row,
    gait state and reward equal the former Python/numpy computation from the same MjData."""
    env = Biped5WalkEnv()
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=0)
    sim, d = env.sim, env.data
    f, n = sim.state_rows[0]
    seen = set()
    touchdowns = 0
    for _ in range(1500):
        before_f, before_n = f.copy(), n.copy()
        before_f[wk.U: wk.U + 4] = np.clip(a := ctrl(obs), -sim.torque_limit, sim.torque_limit)
        obs, _, terminated, _, info = env.step(a)
        assert not terminated
        expected = _reference_step(sim, before_f, before_n, d.qpos.copy(), d.qvel.copy(),
                                   d.sensordata.copy(), d.ncon)
        _assert_matches(sim, sim.rows[0], f, n, expected)
        seen.add(info["stance"])
        touchdowns += info["touchdown"]
    assert touchdowns >= 3 and seen == {0, 1}


@pytest.mark.parametrize("stance", [0, 1])
@pytest.mark.parametrize("contacts", [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)])
def test_measurement_with_each_contact_pattern(stance, contacts):
    """The reset measurement and a step's measurement with the feet's contact readings forced
    both ways, on both stance legs, late in a step (s > 0.5: a swing contact may land)."""
    env = Biped5WalkEnv()
    env.reset(seed=1)
    sim, d = env.sim, env.data
    d.qpos[:], d.qvel[:] = sim.start_qpos, sim.start_qvel
    rng = np.random.default_rng(stance)
    d.qpos[2:7] += rng.uniform(-0.05, 0.05, 5)
    d.qvel[2:7] += rng.uniform(-0.5, 0.5, 5)
    d.qvel[3:7] *= -1.0  # rates of either sign
    for adr, value in zip(sim.index.contact_adr[:2], contacts, strict=True):
        d.sensordata[adr] = value
    _, qpos, qvel, sensordata, _, warnings, _, row, work, n = sim._data_views[0]
    f = sim.float_state[0]
    for tis in (0.0, 0.3):
        for mode in (wk.MODE_RESET, wk.MODE_STEP):
            n[wk.STANCE] = stance
            f[wk.TIME_IN_STEP] = tis
            before_f, before_n = f.copy(), n.copy()
            fall = wk.walk_measure(mode, 2, qpos, qvel, sensordata, warnings, work, row, n, sim._consts,
                                   sim._iconsts)
            expected = _reference_step(sim, before_f, before_n, qpos.copy(), qvel.copy(),
                                       sensordata.copy(), 2, step=mode == wk.MODE_STEP)
            _assert_matches(sim, row, f, n, expected)
            assert fall == expected[3]


def test_forced_touchdown_swaps_and_re_measures():
    """A state near the end of the orbit's step with the swing foot's contact reading on: the kernel
    lands, swaps the stance leg and re-measures as the Python step did."""
    env = Biped5WalkEnv()
    env.reset(seed=0)
    sim, d = env.sim, env.data
    gait = sim.gait
    q, dq = gait.orbit_q[-2], gait.orbit_dq[-2]  # (x, z, pitch, hip_st, knee_st, hip_sw, knee_sw)
    d.qpos[:], d.qvel[:] = sim.start_qpos, sim.start_qvel
    d.qpos[2:7], d.qvel[2:7] = q[2:7], dq[2:7]
    d.sensordata[sim.index.contact_adr[1]] = 1.0  # leg 1 (swing) touches
    _, qpos, qvel, sensordata, _, warnings, _, row, work, n = sim._data_views[0]
    f = sim.float_state[0]
    f[wk.TIME_IN_STEP] = 0.4
    before_f, before_n = f.copy(), n.copy()
    wk.walk_measure(wk.MODE_STEP, 0, qpos, qvel, sensordata, warnings, work, row, n, sim._consts,
                    sim._iconsts)
    expected = _reference_step(sim, before_f, before_n, qpos.copy(), qvel.copy(), sensordata.copy(), 0)
    assert n[wk.TOUCHDOWN] == 1 and n[wk.STANCE] == 1 and n[wk.STEP_COUNT] == 1
    assert f[wk.TIME_IN_STEP] == 0.0 and f[wk.STEP_DURATION] == pytest.approx(0.4 + sim.dt)
    _assert_matches(sim, row, f, n, expected)


def test_actuate_clips_and_relabels_and_rejects_non_finite():
    env = Biped5WalkEnv(torque_limit=[10.0, 20.0, 30.0, 40.0])
    env.reset(seed=0)
    sim = env.sim
    _, _, _, _, ctrl, _, _, _, work, n = sim._data_views[0]
    for stance in (0, 1):
        n[wk.STANCE] = stance
        action = np.array([-15.0, 5.0, 35.0, -1.0])
        assert wk.walk_actuate(action, sim._consts, sim._iconsts, work, n, ctrl) == wk.ACTUATE_OK
        u = np.array([-10.0, 5.0, 30.0, -1.0])
        np.testing.assert_array_equal(work[wk.U: wk.U + 4], u)
        assert n[wk.CLIPPED] == 1
        expected = np.zeros(4)
        expected[list(MOTOR_OF[stance])] = u * np.array(MOTOR_SIGN)
        np.testing.assert_array_equal(ctrl, expected)
        kept = ctrl.copy(), work.copy(), n.copy()
        assert wk.walk_actuate(np.array([1.0, np.nan, 0.0, 0.0]), sim._consts, sim._iconsts, work, n,
                               ctrl) == wk.ACTUATE_NONFINITE
        for a, b in zip(kept, (ctrl, work, n), strict=True):
            np.testing.assert_array_equal(a, b)
    assert sim.rows.shape == (1, ROW_SIZE)
