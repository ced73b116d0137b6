"""Geared motors (biped_env.model.actuators): inertia, current and limit relations against MuJoCo."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from biped_env.model.actuators import (
    ACTUATOR_PRESETS,
    RABBIT_ACTUATORS,
    ActuatorParams,
    apply_actuators,
    resolve_actuators,
)
from biped_env.model.axes import JOINT_NAMES
from biped_env.model.mjcf import ModelConfig, asset_path
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.pinned.model import load_model
from biped_env.world.references import PAPER_TARGET
from controllers import AFCCAController, ComputedTorqueController, PDController

GEARED = ActuatorParams(gear=50.0, rotor_inertia=3.32e-4, name="geared, ideal")


def _mass_matrix_on_axes(model, index, q) -> np.ndarray:
    data = mujoco.MjData(model)
    data.qpos[index.qpos_adr] = q
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    a_inv = np.linalg.inv(index.axis_from_joint)
    dof = index.dof_adr
    return a_inv.T @ full[np.ix_(dof, dof)] @ a_inv


def test_rabbit_preset_matches_the_gait_data() -> None:
    n = len(JOINT_NAMES)
    np.testing.assert_allclose(RABBIT_ACTUATORS.armature(n), 0.83, rtol=1e-12)  # 50² · 3.32e-4
    np.testing.assert_allclose(RABBIT_ACTUATORS.torque_constant(n), 50 * 0.263)
    # limit from the peak current unless given
    np.testing.assert_allclose(RABBIT_ACTUATORS.joint_torque_limit(n),
                               50 * 0.263 * RABBIT_ACTUATORS.values("peak_current", n))
    # The RABBIT gait peaks at 34 N·m: the motors must carry it continuously enough, with margin.
    assert (RABBIT_ACTUATORS.joint_torque_limit(n) > 34.0).all()
    assert ACTUATOR_PRESETS["paper"].armature(n).max() == 0.0
    assert not ACTUATOR_PRESETS["paper"].limited and RABBIT_ACTUATORS.limited


def test_geared_inertia_matches_mujoco_mass_matrix_at_any_pose() -> None:
    """diag(H) published = MuJoCo's diagonal in link coordinates at every pose, and it is the
    paper model's diagonal plus the constant diagonal of A⁻ᵀ·diag(N²J_m)·A⁻¹."""
    plain = Biped5AFCEnv(disturbance=None)
    geared = Biped5AFCEnv(disturbance=None, actuators="rabbit")
    model, index = geared.model, geared.index
    arm = 50**2 * 3.32e-4
    # A = lower-triangular ones → A⁻¹ bidiagonal: joint k carries θ_k − θ_(k−1), so the rotor of
    # joint k adds arm to H_(k−1,k−1) and H_kk (hand calculation).
    by_hand = np.array([2 * arm, 2 * arm, 2 * arm, 2 * arm, arm])
    np.testing.assert_allclose(geared.plant.inertia_diag - plain.plant.inertia_diag, by_hand, rtol=1e-9)
    np.testing.assert_allclose(np.diag(geared.plant.armature_inertia), by_hand, rtol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, 5)
        h = _mass_matrix_on_axes(model, index, q)
        np.testing.assert_allclose(np.diag(h), geared.plant.inertia_diag, rtol=1e-9)
        h_plain = _mass_matrix_on_axes(plain.model, plain.index, q)
        np.testing.assert_allclose(h - h_plain, geared.plant.armature_inertia, atol=1e-9)


def test_current_times_gear_times_km_is_the_applied_torque() -> None:
    env = Biped5AFCEnv(disturbance=None, actuators=GEARED)
    env.reset(seed=0)
    action = np.array([40.0, -25.0, 10.0, 5.0, -2.0])
    obs, _, _, _, info = env.step(action)
    np.testing.assert_allclose(obs["current"], action / (50 * 0.263), rtol=1e-12)  # I = τ/(N·Km)
    np.testing.assert_allclose(obs["current"] * env.plant.motor_constant, info["joint_torque"], rtol=1e-12)
    v0 = int(env.index.dof_adr[0])
    np.testing.assert_allclose(env.data.qfrc_actuator[v0: v0 + 5], action, rtol=1e-12)
    np.testing.assert_allclose(env.plant.motor_constant, 13.15)


def test_torque_beyond_the_peak_current_is_clipped_to_the_motor_limit() -> None:
    no_lag = dataclasses.replace(RABBIT_ACTUATORS, current_lag=None)  # (the lag delays I by a step)
    env = Biped5AFCEnv(disturbance=None, actuators=no_lag)
    limit = RABBIT_ACTUATORS.joint_torque_limit(5)
    np.testing.assert_allclose(env.plant.torque_limit, limit)
    np.testing.assert_allclose(env.action_space.high, limit.astype(np.float32))
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.full(5, 1e4, dtype=np.float32))  # out of bounds: clipped
    assert info["action_clipped"]
    peak = RABBIT_ACTUATORS.values("peak_current", 5)
    assert np.all(np.abs(obs["current"]) <= peak * (1 + 1e-12))
    np.testing.assert_allclose(info["joint_torque"], limit, rtol=1e-12)
    # a smaller torque_limit kwarg wins
    assert Biped5AFCEnv(actuators="rabbit", torque_limit=20.0).plant.torque_limit.max() == 20.0


@pytest.mark.parametrize("kind", [PDController, AFCCAController, ComputedTorqueController])
def test_rabbit_preset_never_exceeds_its_limits(kind) -> None:
    """Under the paper's step and pulses the commands saturate; current and torque never pass the
    limits (current loop lag included)."""
    env = Biped5AFCEnv(actuators="rabbit")
    ctrl = kind.from_env(env)
    obs, _ = env.reset(seed=0)
    peak = RABBIT_ACTUATORS.values("peak_current", 5)
    limit = RABBIT_ACTUATORS.joint_torque_limit(5)
    saturated = 0
    for _ in range(600):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        assert np.all(np.abs(obs["current"]) <= peak * (1 + 1e-9))
        assert np.all(np.abs(info["joint_torque"]) <= limit * (1 + 1e-9))
        saturated += info["action_clipped"]
        if terminated:
            break
    assert saturated > 0  # the test exercised the limits


def test_computed_torque_knows_the_rotors() -> None:
    """With ideal geared motors (no friction, no limits) computed torque still linearises the
    plant exactly: the same trajectory as on the direct drives, to rounding."""
    runs = []
    for actuators in ("paper", GEARED):
        env = Biped5AFCEnv(disturbance=None, actuators=actuators)
        ctrl = ComputedTorqueController.from_env(env)
        obs, _ = env.reset(seed=0)
        thetas = []
        for _ in range(400):
            obs, *_ = env.step(ctrl(obs))
            thetas.append(obs["theta"])
        runs.append(np.array(thetas))
    np.testing.assert_allclose(runs[1], runs[0], atol=1e-7)
    assert np.abs(runs[0][-1] - PAPER_TARGET).max() < 1e-3


def test_paper_preset_is_the_default_bit_for_bit() -> None:
    outs = []
    for kwargs in ({}, {"actuators": "paper"}, {"actuators": None}):
        env = Biped5AFCEnv(**kwargs)
        ctrl = AFCCAController.from_env(env)
        obs, _ = env.reset(seed=1)
        for _ in range(200):
            obs, *_ = env.step(ctrl(obs))
        outs.append(obs["theta"].tobytes() + obs["current"].tobytes())
    assert outs[0] == outs[1] == outs[2]


def test_friction_appears_as_joint_damping_and_frictionloss() -> None:
    model, index = load_model(ModelConfig(actuators="rabbit"))
    dof = index.dof_adr
    np.testing.assert_allclose(model.dof_damping[dof], RABBIT_ACTUATORS.values("viscous_friction", 5))
    np.testing.assert_allclose(model.dof_frictionloss[dof], RABBIT_ACTUATORS.values("coulomb_friction", 5))
    np.testing.assert_allclose(model.actuator_dynprm[:, 0], RABBIT_ACTUATORS.current_lag)


def test_unactuated_ankle_gets_no_rotor() -> None:
    env = Biped5AFCEnv(actuators="rabbit", actuated_ankle=False)
    assert env.plant.armature[0] == 0.0 and (env.plant.armature[1:] == pytest.approx(0.83))
    assert env.action_space.shape == (4,)


def test_apply_actuators_on_a_bare_spec_and_bad_names() -> None:
    spec = mujoco.MjSpec.from_file(str(asset_path("scene.xml")))
    apply_actuators(spec, "rabbit", ["stance_knee"], ["stance_knee"])
    model = spec.compile()
    assert model.dof_armature[model.joint("stance_knee").dofadr[0]] == pytest.approx(0.83)
    assert model.dof_armature[model.joint("ankle").dofadr[0]] == 0.0
    with pytest.raises(ValueError, match="joint"):
        apply_actuators(mujoco.MjSpec.from_file(str(asset_path("scene.xml"))), "rabbit", ["nope"], ["ankle"])


def test_bad_actuator_settings_raise_naming_the_parameter() -> None:
    with pytest.raises(ValueError, match="actuators"):
        resolve_actuators("maxon")
    with pytest.raises(ValueError, match="actuators"):
        Biped5AFCEnv(actuators="maxon")
    with pytest.raises(TypeError, match="actuators"):
        Biped5AFCEnv(actuators=3.0)
    with pytest.raises(ValueError, match="gear"):
        ActuatorParams(gear=0.0)
    with pytest.raises(ValueError, match="rotor_inertia"):
        ActuatorParams(rotor_inertia=-1.0)
    with pytest.raises(ValueError, match="peak_current"):
        ActuatorParams(peak_current=math.nan)
    with pytest.raises(TypeError, match="motor_constant"):
        ActuatorParams(motor_constant="fast")
    with pytest.raises(ValueError, match="same length"):
        ActuatorParams(gear=(1, 2, 3, 4, 5), rotor_inertia=(0, 0))
    with pytest.raises(ValueError, match="current_lag"):
        ActuatorParams(current_lag=0.0)
    with pytest.raises(ValueError, match="gear"):
        Biped5AFCEnv(actuators=ActuatorParams(gear=(1.0, 2.0)))
