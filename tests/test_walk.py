"""Biped5Walk-v0: the floor model, the gait, impacts, the three controllers walking. The reliability,
determinism, copy and fuzz checks it shares with Biped5AFC-v0 are in ``test_suite.py``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers the envs)
from biped_env.walking.env import Biped5WalkEnv
from biped_env.world.disturbances import TorsoImpulse
from biped_env.world.gait import VirtualConstraints, load_gait, theta_from_joint
from controllers import AFCCAController, ComputedTorqueController, PDController

CONTROLLERS = {"pd": PDController, "afc": AFCCAController, "ct": ComputedTorqueController}


def walk(env, ctrl, steps, seed=0, record=False):
    """Run ``ctrl`` for ``steps`` steps; return the last obs, info and per-step records."""
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    rows = []
    info = {}
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(ctrl(obs))
        if record:
            rows.append((obs, reward, info, env.unwrapped.foot_positions()))
        if terminated or truncated:
            break
    return obs, info, rows


@pytest.fixture(scope="module", params=sorted(CONTROLLERS))
def ten_seconds(request):
    """Each controller through ``from_env`` for the registered 10 s episode, from reset(seed=0)."""
    env = gym.make("Biped5Walk-v0")
    ctrl = CONTROLLERS[request.param].from_env(env)
    obs, info, rows = walk(env, ctrl, 20_000, record=True)
    return request.param, env, info, rows


def test_registered_with_ten_second_limit():
    """The limit is 10 s of simulated time: 10,000 steps at 1 kHz, 1,000 at 10 ms, for the single
    and the vector env (biped_env.registration)."""
    assert gym.make("Biped5Walk-v0").spec.max_episode_steps == 10_000
    assert gym.make("Biped5Walk-v0", control_period=0.01).spec.max_episode_steps == 1_000
    assert gym.make("Biped5Walk-v0", episode_duration=2.5).spec.max_episode_steps == 2_500
    assert gym.make_vec("Biped5Walk-v0", num_envs=2, control_period=0.005).max_episode_steps == 2_000
    assert gym.make_vec("Biped5Walk-v0", num_envs=2, max_episode_steps=7).max_episode_steps == 7
    assert type(gym.make_vec("Biped5Walk-v0", num_envs=2)).__name__ == "Biped5WalkVectorEnv"


def test_each_controller_walks_ten_seconds(ten_seconds):
    name, env, info, rows = ten_seconds
    assert len(rows) == 10_000, f"{name} stopped after {len(rows)} steps ({info['termination_reason']})"
    assert not info["unstable"]
    assert info["step_count"] >= 20
    speed = (env.unwrapped.data.qpos[0] - env.unwrapped.sim.start_qpos[0]) / info["time"]  # hip displacement
    orbit = load_gait().speed
    assert abs(speed - orbit) <= 0.10 * orbit, f"{name}: {speed:.3f} m/s against the orbit's {orbit:.3f}"


def test_steps_are_the_gaits(ten_seconds):
    name, _, _, rows = ten_seconds
    lengths = np.array([info["step_length"] for _, _, info, _ in rows if info["touchdown"]])
    durations = np.array([info["step_duration"] for _, _, info, _ in rows if info["touchdown"]])
    gait = load_gait()
    assert len(lengths) >= 20
    np.testing.assert_allclose(lengths[2:], gait.step_length, rtol=0.1)
    np.testing.assert_allclose(durations[2:], gait.step_duration, rtol=0.15)
    assert np.all(durations >= 0.15)  # no false touchdowns


def test_contact_keeps_feet_within_millimetres_of_the_floor(ten_seconds):
    name, env, _, rows = ten_seconds
    radius = env.unwrapped.index.foot_radius
    stance_z = np.array([feet[info["stance"], 1] for _, _, info, feet in rows]) - radius
    assert stance_z.min() > -0.002, f"{name}: the stance foot sinks {-stance_z.min() * 1e3:.2f} mm"
    assert stance_z.max() < 0.002, f"{name}: the stance foot lifts {stance_z.max() * 1e3:.2f} mm"
    # The stance foot stays put between touchdowns (no slipping).
    slips, anchor = [], None
    for _, _, info, feet in rows:
        x = feet[info["stance"], 0]
        if info["touchdown"] or anchor is None:
            anchor = x
        slips.append(abs(x - anchor))
    assert max(slips) < 0.004, f"{name}: the stance foot slips {max(slips) * 1e3:.1f} mm"


def test_torques_stay_within_the_motor_limit(ten_seconds):
    _, env, _, rows = ten_seconds
    peak = max(np.abs(info["joint_torque"]).max() for _, _, info, _ in rows)
    assert peak <= env.unwrapped.sim.torque_limit.max() + 1e-9


def test_touchdown_swaps_roles_and_axes():
    env = Biped5WalkEnv()
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    assert obs["stance"][0] == 0 and obs["foot_contact"][1] == 0
    previous = obs
    for _ in range(1000):
        obs, _, terminated, _, info = env.step(ctrl(previous))
        assert not terminated
        if info["touchdown"]:
            break
        previous = obs
    else:
        pytest.fail("no touchdown in 1 s")
    assert info["step_count"] == 1 and obs["stance"][0] == 1 and info["stance"] == 1
    assert previous["phase"][0] > 0.95 and obs["phase"][0] < 0.05
    # θ⁺ = (θ5, θ4, θ3, θ2, θ1)⁻: the angles are continuous, only their labels swap.
    np.testing.assert_allclose(obs["theta"], previous["theta"][::-1], atol=0.01)
    assert obs["foot_contact"][0] == 1.0  # the new stance foot is down
    assert obs["ground_force"][1] > 0.0  # and carries the robot
    assert 0.3 < info["step_length"] < 0.45 and 0.4 < info["step_duration"] < 0.55
    # The actions follow the swap: leg 1 now stands, so the stance knee drives knee_1, negated.
    env.step(np.array([1.0, 0.0, 0.0, 0.0]))
    np.testing.assert_array_equal(env.data.ctrl, [0.0, 0.0, 0.0, -1.0])
    env.step(np.array([0.0, 0.0, 2.0, 0.0]))
    np.testing.assert_array_equal(env.data.ctrl, [2.0, 0.0, 0.0, 0.0])


def test_observation_matches_the_floor_model_kinematics():
    env = Biped5WalkEnv()
    obs, _ = env.reset(seed=0)
    q = env.data.qpos
    np.testing.assert_allclose(obs["theta"], theta_from_joint(q[2:7]), atol=1e-12)
    np.testing.assert_allclose(obs["hip_height"][0], q[1])
    # The start is the gait's fixed point: on the constraints, at the start of the phase.
    np.testing.assert_allclose(obs["theta_ref"], obs["theta"], atol=1e-4)
    assert abs(obs["phase"][0]) < 1e-3
    feet = env.foot_positions()
    np.testing.assert_allclose(feet[0], [0.0, env.index.foot_radius], atol=1e-12)
    assert feet[1, 1] > env.index.foot_radius - 0.002


def test_measured_theta_ddot_matches_mujoco():
    env = Biped5WalkEnv()
    ctrl = PDController.from_env(env)
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        obs, *_ = env.step(ctrl(obs))
    qacc = env.data.qacc  # after mj_step: the accelerations of the step just taken
    np.testing.assert_allclose(obs["theta_ddot_meas"], theta_from_joint(qacc[2:7]), atol=1e-6)


def test_reference_is_exact_on_the_orbit():
    gait = load_gait()
    theta = theta_from_joint(gait.orbit_q[1:-1, 2:])
    theta_dot = theta_from_joint(gait.orbit_dq[1:-1, 2:])
    ref, ref_dot, ref_ddot = (np.zeros_like(theta) for _ in range(3))
    s = VirtualConstraints().reference(theta, theta_dot, ref, ref_dot, ref_ddot)
    assert np.all(np.diff(s) > 0)
    np.testing.assert_allclose(ref, theta, atol=2e-5)
    np.testing.assert_allclose(ref_dot, theta_dot, atol=1e-4)
    np.testing.assert_allclose(ref_ddot, theta_from_joint(gait.orbit_ddq[1:-1, 2:]), atol=1e-2)


def test_reward_terms_sum_and_walking_beats_falling():
    env = gym.make("Biped5Walk-v0")
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=0)
    walked = 0.0
    for _ in range(1500):
        obs, reward, terminated, _, info = env.step(ctrl(obs))
        assert reward == pytest.approx(info["reward_forward"] + info["reward_survive"] + info["reward_ctrl"])
        walked += reward
        assert not terminated
    env.reset(seed=0)
    fallen = 0.0
    for _ in range(1500):
        _, reward, terminated, _, info = env.step(np.zeros(4))
        fallen += reward
        if terminated:
            break
    assert terminated and info["termination_reason"] in ("hip_height", "torso_pitch", "body_contact")
    assert walked > 1.5 * fallen > 0


@pytest.mark.parametrize("kwargs, name", [
    ({"torque_limit": -1.0}, "torque_limit"), ({"fall_height": -1.0}, "fall_height"),
    ({"ctrl_cost_weight": "a"}, "ctrl_cost_weight"), ({"timestep": 0.0}, "timestep"),
    ({"disturbance": "paper"}, "disturbance"), ({"camera": "nope", "render_mode": "rgb_array"}, "camera"),
])
def test_bad_settings_name_the_parameter(kwargs, name):
    with pytest.raises((TypeError, ValueError), match=name):
        Biped5WalkEnv(**kwargs)


def test_torso_impulse_delivers_its_impulse_at_the_phase():
    push = TorsoImpulse(impulse=-6.0, duration=0.02, phase=0.5, step=1)
    env = Biped5WalkEnv(disturbance=push)
    ctrl = AFCCAController.from_env(env)
    obs, _, rows = walk(env, ctrl, 1500, record=True)
    forces = np.array([info["torso_force"] for _, _, info, _ in rows])
    on = np.flatnonzero(forces)
    assert forces.sum() * env.dt == pytest.approx(-6.0, rel=1e-12)
    assert len(on) == 20 and np.all(np.diff(on) == 1)
    first = rows[on[0]][2]
    assert first["step_count"] == 1 and first["phase"] >= 0.5
    assert rows[on[0] - 1][2]["phase"] < 0.5 + 0.01
    # A push backwards slows the hip down while it lasts.
    vx = np.array([row[0]["base_velocity"][0] for row in rows])
    assert vx[on[-1]] < vx[on[0] - 1] - 0.1


def test_render_rgb_from_the_tracking_camera():
    env = Biped5WalkEnv(render_mode="rgb_array", width=160, height=120, render_fast=True)
    env.reset(seed=0)
    image = env.render()
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8 and image.std() > 5
    env.close()


def test_observation_keys_are_the_layout():
    from biped_env.walking.core import WALK_OBS_SLICES

    env = Biped5WalkEnv()
    obs, _ = env.reset(seed=0)
    flat = env.sim.obs[0]
    assert list(obs) == list(WALK_OBS_SLICES)
    for key, sl in WALK_OBS_SLICES.items():
        np.testing.assert_array_equal(obs[key].ravel(), flat[sl])
    assert env.observation_space.contains(obs)


def test_torso_impulse_at_a_time():
    push = TorsoImpulse(impulse=4.0, duration=0.01, start=0.3)
    env = Biped5WalkEnv(disturbance=push)
    _, _, rows = walk(env, PDController.from_env(env), 400, record=True)
    times = np.array([info["time"] for _, _, info, _ in rows])
    forces = np.array([info["torso_force"] for _, _, info, _ in rows])
    on = times[forces != 0]  # info["time"] is the end of the step the force acted in
    assert len(on) == 10 and on[0] == pytest.approx(0.301) and forces.sum() * env.dt == pytest.approx(4.0)
    with pytest.raises(ValueError, match="exactly one"):
        TorsoImpulse(impulse=1.0)
    with pytest.raises(ValueError, match="phase"):
        TorsoImpulse(impulse=1.0, phase=1.5)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_knee_stops_hold_the_knees_within_their_range(sign):
    """The knees' joint limits (0 rad = straight, 2.0 rad of flexion) hold against the full motor
    torque, where the gait itself never reaches them (0.50-1.04 rad)."""
    env = Biped5WalkEnv()
    env.reset(seed=0)
    lo, hi = env.model.jnt_range[env.model.joint("knee_0").id]
    assert (lo, hi) == (0.0, 2.0)
    knees = []
    for _ in range(300):
        _, _, terminated, _, _ = env.step(sign * np.array([150.0, 0.0, 0.0, 150.0]))
        knees.append(env.data.qpos[[4, 6]].copy())
        if terminated:
            break
    knees = np.array(knees)
    assert knees.min() > lo - 0.02 and knees.max() < hi + 0.02
    assert knees.min() < lo + 0.05 or knees.max() > hi - 0.05  # a stop was reached and held


def _stance_contact(kind, **env_kwargs):
    """10 s of ``kind`` walking from reset(seed=0): touchdowns, the times (s) outside the 15 ms after
    a touchdown (the impact) when the stance foot had no MuJoCo contact, the times its contact switch
    (``foot_contact[0]``) read open, and the deepest stance-foot penetration (m)."""
    env = gym.make("Biped5Walk-v0", **env_kwargs)
    base = env.unwrapped
    feet = base.sim.index.foot_geom_ids
    ctrl = CONTROLLERS[kind].from_env(env)
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    last_touchdown, losses, switch_open, deepest, touchdowns = 0.0, [], [], 0.0, 0
    for _ in range(10_000):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        assert not terminated
        data = base.data
        if info["touchdown"]:
            last_touchdown, touchdowns = data.time, touchdowns + 1
        stance_foot = feet[int(np.ravel(obs["stance"])[0])]
        depths = [-data.contact[j].dist for j in range(data.ncon)
                  if stance_foot in (data.contact[j].geom1, data.contact[j].geom2)]
        deepest = max([deepest, *depths])
        if data.time - last_touchdown > 0.015 + 1e-9:
            if not depths:
                losses.append(round(data.time, 3))
            if obs["foot_contact"][0] != 1.0:
                switch_open.append(round(data.time, 3))
    return touchdowns, losses, switch_open, deepest


@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_the_stance_foot_never_loses_contact_outside_the_impact(kind):
    """The DEFAULT Biped5Walk-v0 (the chatter-free contact, foot_pad="switch"), 10 s of walking: the
    stance foot touches the floor (a MuJoCo contact) and its contact switch reads 1 at every step
    except within 15 ms of a touchdown (the impact), and the foot never sinks more than 1 mm, impacts
    included (measured: 0 losses, deepest 0.64-0.67 mm)."""
    touchdowns, losses, switch_open, deepest = _stance_contact(kind)
    assert touchdowns >= 19
    assert losses == []
    assert switch_open == []
    assert deepest <= 1e-3


@pytest.mark.parametrize("kind", ["pd", "afc"])
def test_the_rigid_contact_still_chatters(kind):
    """foot_pad="rigid" is the old stiff contact, kept for comparison: at the end of every stance it
    breaks for single 1 ms steps (measured in 10 s: PD 142, computed torque 105, AFC-CA 106 losses),
    the chatter the default removes; its switch reads the contact count, so it flickers with it."""
    touchdowns, losses, switch_open, deepest = _stance_contact(kind, foot_pad="rigid")
    assert touchdowns >= 19
    assert len(losses) >= 5 * touchdowns  # several per stance
    assert len(switch_open) >= len(losses)
    assert deepest <= 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("timestep", [0.0005, 0.00025])
@pytest.mark.parametrize("kind", sorted(CONTROLLERS))
def test_the_walk_converges_in_the_timestep(kind, timestep):
    """10 s at a 0.5 ms and a 0.25 ms timestep (control at the timestep): the walking speed (hip
    displacement over time) and the mean step length (steps 3 on) within 2 % of the 1 ms walk's."""
    def measure(dt):
        env = gym.make("Biped5Walk-v0", timestep=dt, max_episode_steps=int(round(10.0 / dt)))
        ctrl = CONTROLLERS[kind].from_env(env)
        obs, _ = env.reset(seed=0)
        ctrl.reset()
        lengths = []
        while True:
            obs, _, terminated, truncated, info = env.step(ctrl(obs))
            assert not terminated
            if info["touchdown"]:
                lengths.append(info["step_length"])
            if truncated:
                break
        base = env.unwrapped
        return (base.data.qpos[0] - base.sim.start_qpos[0]) / info["time"], np.mean(lengths[2:])

    speed, length = measure(0.001)
    fine_speed, fine_length = measure(timestep)
    assert fine_speed == pytest.approx(speed, rel=0.02)
    assert fine_length == pytest.approx(length, rel=0.02)
