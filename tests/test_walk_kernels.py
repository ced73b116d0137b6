"""The walking core's compiled step (biped_env/walking/kernels.py) against a transcription of
the Python step it replaced: the measurement row as ``maps[stance] · z`` (numpy) with the phase
features of ``VirtualConstraints.phase_features``, the touchdown test and swap, the measurements
the task reads; and the walking task (biped_env/walking/task.py) on them against a numpy
transcription of its falls and reward (Walker2d's form)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_env.walking import kernels as wk
from biped_env.walking.env import Biped5WalkEnv
from biped_env.walking.row import MOTOR_OF, MOTOR_SIGN, QPOS_OF, ROW_SIZE
from biped_env.walking.task import WalkTask
from controllers import AFCCAController


def _true_state(q, v, stance):
    """θ (rad), θ̇ (rad/s) = A·(pitch, hip_st, knee_st, hip_sw, knee_sw), relabelled by stance."""
    _, i1, i2, i3, i4 = QPOS_OF[stance]
    p, t2, t4 = q[2], q[2] + q[i1], q[2] + q[i3]
    r2, r4 = v[2] + v[i1], v[2] + v[i3]
    return [t2 + q[i2], t2, p, t4, t4 + q[i4]], [r2 + v[i2], r2, v[2], r4, r4 + v[i4]]


def _reference_switches(sim, n, sensordata, reset):
    """The feet's contact switches (legs 0, 1) after a measurement. With a foot pad: from the touch
    sensors' normal force F (N), closed above switch_on·m·g, kept closed down to switch_off·m·g
    (hysteresis); a reset: F > switch_on·m·g. The rigid default: closed while the foot's contact
    sensor counts a contact."""
    pad = sim.config.foot_pad
    if pad is None:
        return [float(sensordata[sim.index.contact_adr[leg]]) > 0.0 for leg in (0, 1)]
    weight = sum(sim.model.body_mass) * abs(sim.model.opt.gravity[2])
    on, off = pad.switch_on * weight, pad.switch_off * weight
    switches = []
    for leg in (0, 1):
        force = float(sensordata[sim.index.touch_adr[leg]])
        was = bool(n[wk.SWITCH + leg]) and not reset
        switches.append(force >= off if was else force > on)
    return switches


def _reference_measure(sim, q, v, sensordata, stance, tis, switches):
    """Phase s, the row (ROW_SIZE,), the feet's contact count and the swing foot's switch, as the
    former Python step (ideal sensors): z packed from MjData's arrays and the phase features, then a
    dense product."""
    t, w = _true_state(q, v, stance)
    s, features = sim.constraints.phase_features(t[0], t[1], w[0], w[1])
    fa, fb = (float(sensordata[a]) for a in sim.index.contact_adr[:2])
    on_st, on_sw = switches[stance], switches[1 - stance]
    zl = sim._z_layout
    z = np.zeros(zl.size)
    z[zl.sensor], z[zl.qpos], z[zl.qvel] = sensordata, q, v
    z[zl.features: zl.features + 4] = [1.0, tis, float(on_st), float(on_sw)]
    z[zl.features + 4: zl.features + 4 + len(features)] = features
    return s, sim._maps[stance] @ z, fa + fb, on_sw


_FALLS = (None, "hip_height", "torso_pitch", "body_contact")


def _reference_step(sim, before_f, before_n, q, v, sensordata, ncon, step=True, task=None):
    """The former ``_step_row`` after the physics (and ``_swap``), on a copy of the state: (row,
    float state, int state, fall reason or None, reward terms or None)."""
    cfg = sim.config
    task = task or WalkTask()
    f, n = before_f.copy(), before_n.copy()
    st = int(n[wk.STANCE])
    tis = f[wk.TIME_IN_STEP] + (sim.dt if step else 0.0)
    switches = _reference_switches(sim, n, sensordata, reset=not step)
    n[wk.SWITCH: wk.SWITCH + 2] = switches
    s, row, contacts, on_sw = _reference_measure(sim, q, v, sensordata, st, tis, switches)
    touchdown = False
    l1, l2, _, l4, l5 = sim._lengths.tolist()
    if step and on_sw and s > 0.5 and tis >= cfg.min_step_time:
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
            s, row, contacts, on_sw = _reference_measure(sim, q, v, sensordata, st, tis, switches)
    n[wk.STANCE], n[wk.TOUCHDOWN] = st, int(touchdown)
    f[wk.TIME_IN_STEP], f[wk.PHASE], f[wk.FOOT_CONTACTS] = tis, s, contacts
    fall = (1 if q[1] < task.fall_height else
            2 if abs(q[2]) > task.fall_pitch else
            3 if ncon > contacts else 0)
    terms = None
    if step:
        velocity = (q[0] - f[wk.X_BEFORE]) / sim.dt
        f[wk.VELOCITY], f[wk.CONTACTS] = velocity, ncon
        target = sim.target_speed
        forward = task.forward_reward_weight * min(velocity, target) / target
        survive = 0.0 if fall else task.healthy_reward
        u = f[wk.U: wk.U + 4]
        effort = -task.ctrl_cost_weight / 4.0 * float(np.sum(u * u / sim.torque_limit**2))
        terms = {"reward_forward": forward, "reward_survive": survive, "reward_ctrl": effort}
    else:
        fall = 0
    f[wk.X_BEFORE] = q[0]
    return row, f, n, _FALLS[fall], terms


def _assert_task_matches(task, m, expected, fall=None):
    """The task on the kernel's measurements ``m`` against the transcription's fall and terms."""
    terminated = task.get_termination(m)
    reward, terms = task.get_reward(m, terminated)
    assert bool(np.all(terminated)) == (expected[3] is not None)
    if expected[3] is not None:
        assert task.termination_reasons(m, [0]) == [expected[3]]
    for key, value in expected[4].items():
        np.testing.assert_allclose(terms[key], value, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(reward, sum(expected[4].values()), rtol=1e-12, atol=1e-14)


def _assert_matches(sim, row, f, n, expected, step=True):
    row_ref, f_ref, n_ref = expected[:3]
    np.testing.assert_allclose(row, row_ref, rtol=1e-12, atol=1e-10)
    np.testing.assert_array_equal(n, n_ref)
    cols = [wk.PHASE, wk.TIME_IN_STEP, wk.STEP_LENGTH, wk.STEP_DURATION, wk.X_BEFORE, wk.FOOT_CONTACTS]
    cols += [wk.VELOCITY, wk.CONTACTS] if step else []
    np.testing.assert_allclose(f[cols], f_ref[cols], rtol=1e-12, atol=1e-12)


def test_walk_step_matches_the_python_step_on_both_legs_and_at_touchdowns():
    """Every step of an AFC-CA walk (1.5 s: three touchdowns, both stance legs): the kernel's row,
    gait state and measurements equal the former Python/numpy computation from the same MjData,
    and the env's reward terms (the task's) the transcription's."""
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
        before_n[wk.CLIPPED] = int(np.any(before_f[wk.U: wk.U + 4] != a))
        obs, _, terminated, _, info = env.step(a)
        assert not terminated
        expected = _reference_step(sim, before_f, before_n, d.qpos.copy(), d.qvel.copy(),
                                   d.sensordata.copy(), d.ncon)
        _assert_matches(sim, sim.rows[0], f, n, expected)
        _assert_task_matches(env.task, sim.measurements(), expected)
        for key, value in expected[4].items():
            assert info[key] == pytest.approx(value, rel=1e-12, abs=1e-15)
        seen.add(info["stance"])
        touchdowns += info["touchdown"]
    assert touchdowns >= 3 and seen == {0, 1}


@pytest.mark.parametrize("stance", [0, 1])
@pytest.mark.parametrize("contacts", [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)])
@pytest.mark.parametrize("force", [0.0, 20.0, 100.0])
@pytest.mark.parametrize("closed", [(0, 0), (1, 1), (0, 1)])
@pytest.mark.parametrize("pad", ["switch", None])
def test_measurement_with_each_contact_pattern(stance, contacts, force, closed, pad):
    """The reset measurement and a step's measurement with the feet's contact readings and normal
    forces forced (N: below F_off = 9.4 N, between F_off and F_on = 31.4 N, above), the switches
    closed or open before, on both stance legs, late in a step (s > 0.5: a swing contact may land);
    with the contact switch of foot_pad="switch" and with the rigid default's contact count."""
    env = Biped5WalkEnv(foot_pad=pad)
    env.reset(seed=1)
    sim, d = env.sim, env.data
    d.qpos[:], d.qvel[:] = sim.start_qpos, sim.start_qvel
    rng = np.random.default_rng(stance)
    d.qpos[2:7] += rng.uniform(-0.05, 0.05, 5)
    d.qvel[2:7] += rng.uniform(-0.5, 0.5, 5)
    d.qvel[3:7] *= -1.0  # rates of either sign
    for adr, touch, value in zip(sim.index.contact_adr[:2], sim.index.touch_adr[:2], contacts, strict=True):
        d.sensordata[adr] = value
        d.sensordata[touch] = value * force
    _, qpos, qvel, sensordata, _, warnings, _, row, work, n = sim._data_views[0]
    f = sim.float_state[0]
    for tis in (0.0, 0.3):
        for mode in (wk.MODE_RESET, wk.MODE_STEP):
            n[wk.STANCE] = stance
            n[wk.SWITCH: wk.SWITCH + 2] = closed
            f[wk.TIME_IN_STEP] = tis
            before_f, before_n = f.copy(), n.copy()
            verdict = wk.walk_measure(mode, 2, qpos, qvel, sensordata, warnings, work, row, n, sim._consts,
                                      sim._iconsts)
            assert verdict == wk.MEASURED
            expected = _reference_step(sim, before_f, before_n, qpos.copy(), qvel.copy(),
                                       sensordata.copy(), 2, step=mode == wk.MODE_STEP)
            _assert_matches(sim, row, f, n, expected, step=mode == wk.MODE_STEP)
            if mode == wk.MODE_STEP:
                _assert_task_matches(env.task, sim.measurements(), expected)
                _assert_task_matches(env.task, sim.measurement_one(), expected)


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
    d.sensordata[sim.index.touch_adr[1]] = 200.0  # N: its switch closes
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
    _assert_task_matches(env.task, sim.measurements(), expected)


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


@pytest.mark.parametrize("fall", ["hip_height", "torso_pitch", "body_contact"])
def test_each_fall_is_the_tasks_and_names_the_reason(fall):
    """Each fall condition of the task, forced in the measurements, terminates with its reason
    (the first that holds), zeroes the survival term, and a swapped task's limit moves it."""
    env = Biped5WalkEnv()
    env.reset(seed=0)
    env.step(np.zeros(4))
    sim = env.sim
    f = sim.float_state[0]
    f[wk.HIP], f[wk.PITCH], f[wk.CONTACTS], f[wk.FOOT_CONTACTS] = 0.7, 0.1, 1.0, 1.0
    if fall == "hip_height":
        f[wk.HIP] = 0.5
    elif fall == "torso_pitch":
        f[wk.PITCH] = -1.2
    else:
        f[wk.CONTACTS] = 3.0
    for m in (sim.measurements(), sim.measurement_one()):
        task = env.task
        terminated = task.get_termination(m)
        assert bool(np.all(terminated)) and task.termination_reasons(m, [0]) == [fall]
        assert np.all(task.get_reward(m, terminated)[1]["reward_survive"] == 0.0)
        loose = WalkTask(fall_height=0.4, fall_pitch=1.5)
        assert bool(np.all(loose.get_termination(m))) == (fall == "body_contact")
