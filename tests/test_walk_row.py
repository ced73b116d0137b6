"""The walking core's measurement row (biped_env/sim/walk_row.py) and the single env's step
contract: the matrices against the kinematics and the constraints, fresh arrays every step."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from biped_env.sim.sensors import REALISTIC_NOISE
from biped_env.walking.env import Biped5WalkEnv
from biped_env.walking.row import MOTOR_OF, MOTOR_SIGN, QPOS_OF, WALK_OBS_SIZE
from biped_env.world.gait import VirtualConstraints, _phi, theta_from_joint
from controllers import AFCCAController


def test_reference_matrix_is_the_bezier_reference():
    """R·f against Φ(θ_p, B(s)), Φ(θ̇_p, B′·ṡ), Φ(θ̈_p*, B″·ṡ² + B′·s̈*) by Horner's rule, past
    the ends of [0, 1] too (B, B′ at clip(s), B″ = 0)."""
    vc = VirtualConstraints()
    rng = np.random.default_rng(0)
    for _ in range(500):
        t1, t2 = rng.uniform(-0.6, 0.6, 2)
        r1, r2 = rng.uniform(-3.0, 3.0, 2)
        s, ref = vc.reference_row(t1, t2, r1, r2)
        p, p_dot = 0.5 * (t1 + t2), 0.5 * (r1 + r2)
        s_dot = p_dot * vc.inv_span
        p_ddot = vc.phase_acceleration(s)
        y, dy, ddy = vc.outputs_row(s)
        s_ddot = p_ddot * vc.inv_span
        accel = [dd * s_dot**2 + d * s_ddot for d, dd in zip(dy, ddy, strict=True)]
        expected = _phi(p, y) + _phi(p_dot, [d * s_dot for d in dy]) + _phi(p_ddot, accel)
        np.testing.assert_allclose(ref, expected, rtol=1e-12, atol=1e-11)


def _walk_to_stance_one(env, ctrl):
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    for _ in range(1000):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        assert not terminated
        if info["touchdown"]:
            return obs, info
    pytest.fail("no touchdown in 1 s")


def test_row_follows_the_stance_leg():
    """After a touchdown (leg 1 in stance) θ, θ̇ are A·q of the relabelled joints, the currents
    and torques are the motors' in action order with the stance leg's negated, τ = Km·I."""
    env = Biped5WalkEnv()
    ctrl = AFCCAController.from_env(env)
    obs, info = _walk_to_stance_one(env, ctrl)
    for _ in range(20):
        obs, _, _, _, info = env.step(ctrl(obs))
    assert obs["stance"][0] == 1
    q, v = env.data.qpos, env.data.qvel
    np.testing.assert_allclose(obs["theta"], theta_from_joint(q[list(QPOS_OF[1])]), atol=1e-12)
    np.testing.assert_allclose(obs["theta_dot"], theta_from_joint(v[list(QPOS_OF[1])]), atol=1e-12)
    idx = env.index
    current = env.data.sensordata[idx.current_adr: idx.current_adr + 4]
    motors = list(MOTOR_OF[1])
    np.testing.assert_array_equal(obs["current"], [0.0, *(np.array(MOTOR_SIGN) * current[motors])])
    np.testing.assert_allclose(info["joint_torque"], obs["current"][1:] * idx.torque_constant[motors],
                               rtol=1e-15)
    np.testing.assert_array_equal(obs["foot_contact"], [1.0, 0.0])
    assert 0.0 < obs["phase"][0] < 1.0 and obs["phase"][0] == pytest.approx(info["phase"])


def test_noisy_sensors_keep_the_true_torque():
    """With sensor noise the currents in the observation are noisy, the torques the motors
    applied (info) are not."""
    env = Biped5WalkEnv(sensor_noise=REALISTIC_NOISE)
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=2)
    ctrl.reset()
    for _ in range(50):
        obs, _, _, _, info = env.step(ctrl(obs))
    idx = env.index
    current = env.data.sensordata[idx.current_adr: idx.current_adr + 4]
    motors = list(MOTOR_OF[0])
    true = np.array(MOTOR_SIGN) * current[motors]
    np.testing.assert_allclose(info["joint_torque"], true * idx.torque_constant[motors], rtol=1e-15)
    assert not np.array_equal(obs["current"][1:], true)


def test_observations_and_info_are_fresh_every_step():
    env = Biped5WalkEnv()
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=0)
    first, first_info = env.step(ctrl(obs))[::4]
    kept = copy.deepcopy((first, first_info))
    for _ in range(3):
        obs, _, _, _, info = env.step(ctrl(obs))
    for key, value in first.items():
        np.testing.assert_array_equal(value, kept[0][key])  # not overwritten by later steps
        assert not np.shares_memory(value, obs[key]) and not np.shares_memory(value, env.sim.rows)
    for key in ("joint_torque", "disturbance"):
        np.testing.assert_array_equal(first_info[key], kept[1][key])
        assert not np.shares_memory(first_info[key], info[key])
    # Writing into the returned arrays does not touch the simulation: it goes on as a clone does.
    clone = copy.deepcopy(env)
    for value in (*obs.values(), info["joint_torque"], info["disturbance"]):
        value[...] = 1e3
    action = np.array([1.0, -1.0, 2.0, 0.5])
    for _ in range(5):
        a, b = env.step(action), clone.step(action)
        for key in a[0]:
            np.testing.assert_array_equal(a[0][key], b[0][key])
        assert a[1] == b[1]
    assert env.sim.obs.shape == (1, WALK_OBS_SIZE)


@pytest.mark.parametrize("action", [np.float32([3.0, -2.0, 1.0, 0.5]), [3.0, -2.0, 1.0, 0.5]])
def test_any_accepted_action_type_steps_like_float64(action):
    runs = []
    for a in (np.array([3.0, -2.0, 1.0, 0.5]), action):
        env = Biped5WalkEnv()
        env.reset(seed=0)
        obs, reward, _, _, info = env.step(a)
        runs.append((obs["theta"], reward, info["action_clipped"]))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1:] == runs[1][1:] == (runs[0][1], False)
