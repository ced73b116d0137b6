"""The stance foot's ground reaction, CoP, tipping and slipping, against hand calculations."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from biped_env.model.dynamics import LinkDynamics
from biped_env.model.foot import DEFAULT_FOOT, FootParams
from biped_env.model.params import RABBIT
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.pinned.vector import Biped5AFCVectorEnv
from biped_env.world.disturbances import PulseTrain, TorsoPush
from biped_env.world.references import PAPER_TARGET
from controllers import AFCCAController, PDController


def _com_x(theta: np.ndarray) -> float:
    """Hand calculation: x of the robot's CoM from the ankle, from the link table alone."""
    links = RABBIT.links
    s = np.sin(theta)
    l1, l2, l4 = links[0].length, links[1].length, links[3].length
    knee, hip = l1 * s[0], l1 * s[0] + l2 * s[1]
    xs = [links[0].com * s[0], knee + links[1].com * s[1], hip + links[2].com * s[2],
          hip - links[3].com * s[3], hip - l4 * s[3] - links[4].com * s[4]]
    return float(np.dot(RABBIT.masses, xs) / RABBIT.total_mass)


def _hold(env, theta):
    """Put the robot at rest at ``theta`` and apply the gravity-compensating torques."""
    env.reset(seed=0)
    q = np.linalg.solve(env.plant.axis_from_joint, theta)
    env.data.qpos[env.index.qpos_adr] = q
    env.data.qvel[:] = 0.0
    mujoco.mj_forward(env.model, env.data)
    gravity = LinkDynamics(env.plant.params).inverse_dynamics(theta, np.zeros(5), np.zeros(5))
    return env.plant.action_from_axis_torque(gravity)


POSES = [np.zeros(5), np.array(PAPER_TARGET), np.array([-0.1, 0.05, -0.2, 0.3, 0.4])]


@pytest.mark.parametrize("theta", POSES)
def test_static_reaction_is_the_weight_under_the_centre_of_mass(theta) -> None:
    env = Biped5AFCEnv(disturbance=None)
    action = _hold(env, theta)
    *_, info = env.step(action)
    weight = RABBIT.total_mass * 9.81  # 313.92 N
    np.testing.assert_allclose(info["ground_force"], [0.0, weight], atol=1e-6)
    assert info["cop"] == pytest.approx(_com_x(theta), abs=1e-9)
    # with no horizontal force the CoP is also −(ankle torque)/weight
    assert info["cop"] == pytest.approx(-action[0] / weight, abs=1e-9)
    assert not info["foot_slipping"]
    assert info["foot_tipping"] == (not -DEFAULT_FOOT.heel <= _com_x(theta) <= DEFAULT_FOOT.toe)


def test_paper_pose_tips_the_default_foot_but_not_a_long_one() -> None:
    """At θ̄ the CoM is 0.254 m ahead of the ankle: beyond the drawn foot's 0.15 m toe."""
    assert _com_x(np.array(PAPER_TARGET)) == pytest.approx(0.2544, abs=1e-4)
    long_foot = FootParams(heel=0.10, toe=0.35)
    env = Biped5AFCEnv(disturbance=None, foot=long_foot)
    *_, info = env.step(_hold(env, np.array(PAPER_TARGET)))
    assert not info["foot_tipping"]
    env = Biped5AFCEnv(disturbance=None)
    *_, info = env.step(_hold(env, np.array(PAPER_TARGET)))
    assert info["foot_tipping"]


def test_dynamic_reaction_obeys_newton_and_the_ankle_torque() -> None:
    """In a disturbed, moving run: (Fx, Fz) = Σ mᵢ·(aᵢ − g), the rate of the robot's linear
    momentum less its weight (each link's CoM acceleration from MuJoCo at the step's start
    state), and the moment about the ankle is the ankle motor's torque (the pulses are external
    torques on the links, not loads through the foot)."""
    env = Biped5AFCEnv()  # the paper's pulses
    ctrl = PDController.from_env(env)
    obs, _ = env.reset(seed=0)
    scratch = mujoco.MjData(env.model)
    acc = np.zeros(6)
    masses = RABBIT.masses
    checked = 0
    for _ in range(120):
        action = ctrl(obs)
        scratch.qpos[:], scratch.qvel[:] = env.data.qpos, env.data.qvel
        obs, _, _, _, info = env.step(action)
        scratch.ctrl[:], scratch.qfrc_applied[:] = env.data.ctrl, env.data.qfrc_applied
        mujoco.mj_forward(env.model, scratch)
        mujoco.mj_rnePostConstraint(env.model, scratch)
        momentum_rate = np.zeros(3)
        for k, body in enumerate(env.index.link_body_ids):
            mujoco.mj_objectAcceleration(env.model, scratch, mujoco.mjtObj.mjOBJ_BODY, int(body), acc, 0)
            momentum_rate += masses[k] * acc[3:]  # proper acceleration: a − g
        np.testing.assert_allclose(info["ground_force"], momentum_rate[[0, 2]], rtol=1e-9, atol=1e-7)
        fx, fz = info["ground_force"]
        expected_cop = -(info["joint_torque"][0] + DEFAULT_FOOT.ankle_height * fx) / fz
        assert info["cop"] == pytest.approx(expected_cop, abs=1e-9)
        checked += bool(info["disturbance"].any())
    assert checked > 10  # pulses were on during part of the run


def test_torso_push_held_still_is_taken_by_the_ground() -> None:
    """Home pose, 100 N forward push at the torso's CoM (1.04 m up), motors cancelling its
    joint torques (z_push − z_joint)·F by hand: the robot stays at rest, so the ground pulls
    back with 100 N and carries the push's moment: CoP = (1.04 + h)·100 N / weight."""
    force = 100.0
    env = Biped5AFCEnv(disturbance=TorsoPush(force=force, start=0.0, duration=1.0))
    env.reset(seed=0)
    z_push = RABBIT.links[0].length + RABBIT.links[1].length + RABBIT.links[2].com  # 1.04 m
    joint_heights = np.array([0.0, 0.4, 0.8])
    action = np.zeros(5)
    action[:3] = -(z_push - joint_heights) * force
    *_, info = env.step(action)
    assert np.abs(env.data.qacc).max() < 1e-9  # in equilibrium
    weight = RABBIT.total_mass * 9.81
    np.testing.assert_allclose(info["ground_force"], [-force, weight], atol=1e-7)
    assert info["cop"] == pytest.approx((z_push + DEFAULT_FOOT.ankle_height) * force / weight, abs=1e-9)
    assert info["foot_tipping"]  # 0.341 m: beyond the toe


def test_slipping_when_friction_is_too_small() -> None:
    env = Biped5AFCEnv(disturbance=None, foot=FootParams(friction=0.0))
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=0)
    obs, _, _, _, info = env.step(ctrl(obs))  # the step's kick accelerates the CoM forward
    assert abs(info["ground_force"][0]) > 0 and info["foot_slipping"]


def test_foot_none_leaves_the_info_out_and_bad_foot_raises() -> None:
    env = Biped5AFCEnv(foot=None)
    env.reset(seed=0)
    *_, info = env.step(np.zeros(5))
    assert "cop" not in info and "ground_force" not in info
    with pytest.raises(ValueError, match="foot.toe"):
        FootParams(toe=-0.1)
    with pytest.raises(TypeError, match="foot"):
        Biped5AFCEnv(foot="big")
    with pytest.raises(TypeError, match="foot.friction"):
        FootParams(friction="high")


def test_vector_env_reports_the_same_reaction() -> None:
    kwargs = {"disturbance": PulseTrain(50.0, 0.5, 0.1)}
    single = Biped5AFCEnv(**kwargs)
    batch = Biped5AFCVectorEnv(3, **kwargs)
    ctrl1, ctrl3 = PDController.from_env(single), PDController.from_env(batch)
    obs1, _ = single.reset(seed=0)
    obs3, _ = batch.reset(seed=0)
    for _ in range(80):
        obs1, _, _, _, info1 = single.step(ctrl1(obs1))
        obs3, _, _, _, info3 = batch.step(ctrl3(obs3))
    for i in range(3):
        np.testing.assert_allclose(info3["ground_force"][i], info1["ground_force"], rtol=1e-12, atol=1e-9)
        assert info3["cop"][i] == pytest.approx(info1["cop"], abs=1e-12)
        assert bool(info3["foot_tipping"][i]) == info1["foot_tipping"]
        assert bool(info3["foot_slipping"][i]) == info1["foot_slipping"]
    assert info3["ground_force"].shape == (3, 2) and info3["foot_tipping"].dtype == bool
    assert math.isfinite(info1["cop"])
