"""Biped5AFC-v0: sensors, motors, disturbances, rewards and the Gymnasium contract."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import biped_env
from biped_env import Biped5AFCEnv
from biped_env.model.dynamics import LinkDynamics
from biped_env.sim.sensors import REALISTIC_NOISE
from biped_env.world.disturbances import (
    BandLimitedNoise,
    Combined,
    PulseTrain,
    Sinusoid,
    StepDisturbance,
    TorsoPush,
)
from biped_env.world.references import PAPER_TARGET, SinusoidReference
from biped_env.wrappers import FlattenObservation, flat_layout
from tests.helpers import inline_pd

TORQUE_WAVE = np.array([40.0, -25.0, 15.0, 30.0, -10.0])  # N·m


def _wave(k):
    return TORQUE_WAVE * np.sin(0.01 * k * np.arange(1, 6))


def test_registered_and_makeable_without_import():
    code = ("import gymnasium as gym; e = gym.make('biped_env:Biped5AFC-v0'); "
            "o, _ = e.reset(seed=0); print(e.spec.max_episode_steps, sorted(o))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.startswith("2000 ")
    assert "theta_ddot_meas" in out.stdout


def test_check_env_passes():
    check_env(Biped5AFCEnv(), skip_render_check=True)


def test_unknown_kwarg_raises_type_error():
    with pytest.raises(TypeError):
        gym.make("Biped5AFC-v0", not_a_kwarg=1)


def test_control_period_must_be_whole_number_of_steps():
    with pytest.raises(ValueError, match="control_period"):
        Biped5AFCEnv(timestep=0.001, control_period=0.0025)
    env = Biped5AFCEnv(timestep=0.001, control_period=0.004)
    assert env.frame_skip == 4 and env.dt == pytest.approx(0.004)
    assert env.metadata["render_fps"] == 250
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(5))
    assert info["time"] == pytest.approx(0.004)


def test_accelerometer_angular_acceleration_matches_mujoco():
    """Noise off: (a_x,distal − a_x,proximal)/spacing equals MuJoCo's A·q̈ to 1e-6 rad/s²."""
    env = Biped5AFCEnv()
    env.reset(seed=0)
    worst = 0.0
    for k in range(500):
        obs, *_ = env.step(_wave(k))
        # theta_ddot_meas pairs with the step just taken, as does data.qacc after mj_step.
        worst = max(worst, np.abs(obs["theta_ddot_meas"] - env.true_theta_ddot()).max())
    assert worst < 1e-6


def test_current_times_km_is_the_applied_joint_torque():
    env = Biped5AFCEnv()
    env.reset(seed=0)
    km = env.plant.motor_constant
    for k in range(200):
        action = _wave(k)
        obs, *_, info = env.step(action)
        np.testing.assert_allclose(obs["current"] * km, info["joint_torque"], atol=1e-9)
        np.testing.assert_allclose(info["joint_torque"], action, atol=1e-9)  # ideal motor


def test_current_lag_and_limit():
    lagged = Biped5AFCEnv(current_lag=0.01, disturbance=None)
    lagged.reset(seed=0)
    step = np.full(5, 10.0)
    torques = []
    for _ in range(30):
        obs, *_, info = lagged.step(step)
        np.testing.assert_allclose(obs["current"] * lagged.plant.motor_constant,
                                   info["joint_torque"], atol=1e-9)
        torques.append(info["joint_torque"][0])
    # First-order lag, τ = 10 ms: the applied torque rises monotonically towards 10 N·m.
    assert np.all(np.diff(torques) > 0) and torques[-1] < 10.0
    assert torques[-1] == pytest.approx(10.0 * (1 - np.exp(-0.029 / 0.01)), rel=0.05)
    limited = Biped5AFCEnv(current_limit=100.0, disturbance=None)
    limited.reset(seed=0)
    obs, *_, info = limited.step(np.full(5, 1000.0))
    np.testing.assert_allclose(obs["current"], 100.0)
    np.testing.assert_allclose(info["joint_torque"], 100.0 * 0.263)


def test_paper_pulse_is_on_10_percent_of_each_period_on_every_axis():
    env = Biped5AFCEnv()
    obs, _ = env.reset(seed=0)
    on = []
    for _ in range(2000):
        obs, *_, info = env.step(inline_pd(env.plant, obs))
        d = info["disturbance"]
        assert set(np.unique(d)) <= {0.0, 50.0}
        assert np.all(d == d[0])  # every axis together
        on.append(d[0] != 0.0)
    on = np.array(on).reshape(4, 500)  # four periods of 0.5 s at 1 ms
    assert np.all(on.sum(axis=1) == 50)  # exactly 10 %
    assert np.all(on[:, :50]) and not np.any(on[:, 50:])


def test_pulse_train_parameters():
    pulse = PulseTrain(amplitude=20.0, period=0.2, duty=0.25, axes=(1, 3), start=0.1)
    assert not pulse.is_on(0.05)
    np.testing.assert_array_equal(pulse.axis_torque(0.1), [0, 20, 0, 20, 0])
    assert pulse.is_on(0.149) and not pulse.is_on(0.15) and pulse.is_on(0.3)
    with pytest.raises(ValueError, match="duty"):
        PulseTrain(duty=1.5)
    with pytest.raises(ValueError, match="axes"):
        PulseTrain(axes=(7,))


@pytest.mark.parametrize("disturbance", [
    PulseTrain(), StepDisturbance(30.0, axes=(2,)), Sinusoid(40.0, 3.0),
    BandLimitedNoise(20.0, 5.0), TorsoPush(300.0, start=0.0, duration=1.0),
    Combined(Sinusoid(20.0, 1.0), TorsoPush(-150.0, start=0.0, duration=1.0)),
], ids=lambda d: type(d).__name__)
def test_disturbance_enters_eq1_as_generalized_axis_torque(disturbance):
    """MuJoCo's θ̈ = D⁻¹(T_motor + d − h − G), with d = info["disturbance"] (eq. 1)."""
    env = Biped5AFCEnv(disturbance=disturbance)
    dyn = LinkDynamics(env.plant.params)
    a_inv_t = np.linalg.inv(env.plant.axis_from_joint).T
    obs, _ = env.reset(seed=3)
    theta, theta_dot = env.true_state()
    seen = 0.0
    for k in range(300):
        obs, _, terminated, *_, info = env.step(inline_pd(env.plant, obs) + _wave(k))
        assert not terminated
        torque = a_inv_t @ info["joint_torque"] + info["disturbance"]
        expected = dyn.forward_dynamics(theta, theta_dot, torque)
        np.testing.assert_allclose(env.true_theta_ddot(), expected, rtol=1e-8, atol=1e-8)
        seen = max(seen, np.abs(info["disturbance"]).max())
        theta, theta_dot = env.true_state()
    assert seen > 1.0


def test_default_torque_limit_does_not_saturate_the_paper_experiment():
    env = Biped5AFCEnv()
    obs, _ = env.reset(seed=0)
    peak = 0.0
    for _ in range(2000):
        action = inline_pd(env.plant, obs)
        obs, _, terminated, _, info = env.step(action)
        assert not info["action_clipped"] and not terminated
        peak = max(peak, np.abs(action).max())
    assert peak < 0.5 * env.plant.torque_limit.min()


def test_out_of_bounds_action_is_clipped_and_reported():
    env = Biped5AFCEnv(torque_limit=50.0, disturbance=None)
    env.reset(seed=0)
    *_, info = env.step(np.array([80.0, 0, 0, 0, -500.0]))
    assert info["action_clipped"]
    np.testing.assert_allclose(info["joint_torque"], [50.0, 0, 0, 0, -50.0])
    assert env.action_space.high[0] == np.float32(50.0)


def test_reward_terms_sum_and_mean_reward_is_the_ate():
    env = Biped5AFCEnv(ctrl_cost_weight=0.1)
    obs, _ = env.reset(seed=0)
    rewards, errors = [], []
    for _ in range(300):
        obs, reward, _, _, info = env.step(inline_pd(env.plant, obs))
        assert reward == pytest.approx(info["reward_survive"] + info["reward_tracking"] + info["reward_ctrl"],
                                       abs=1e-15)
        assert info["reward_ctrl"] < 0
        rewards.append(info["reward_tracking"])
        errors.append(np.abs(info["tracking_error"]).mean())
        np.testing.assert_allclose(info["tracking_error"], obs["theta_ref"] - obs["theta"])
    assert -np.mean(rewards) == pytest.approx(np.mean(errors))


def test_info_has_the_documented_keys_every_step():
    env = Biped5AFCEnv()
    env.reset(seed=0)
    for _ in range(3):
        *_, info = env.step(np.zeros(5))
        for key in ("time", "disturbance", "joint_torque", "tracking_error", "unstable"):
            assert key in info
        assert info["disturbance"].shape == (5,) and info["unstable"] is False


def test_same_seed_gives_bit_identical_trajectories_with_noise():
    def run(seed):
        env = Biped5AFCEnv(sensor_noise=REALISTIC_NOISE, disturbance=BandLimitedNoise(30.0, 4.0))
        obs, _ = env.reset(seed=seed)
        trace = []
        for _ in range(200):
            obs, reward, *_ = env.step(inline_pd(env.plant, obs))
            trace.append(np.concatenate([np.ravel(v) for v in obs.values()] + [[reward]]))
        return np.array(trace)

    first, again, other = run(7), run(7), run(8)
    assert first.tobytes() == again.tobytes()
    assert not np.array_equal(first, other)


def test_sensor_noise_levels_and_low_pass():
    env = Biped5AFCEnv(sensor_noise={"accel_noise": 0.5, "current_noise": 0.1}, disturbance=None)
    env.reset(seed=0)
    readings, currents = [], []
    for _ in range(400):
        obs, *_ = env.step(np.zeros(5))
        readings.append(obs["accelerometer"][2, 0, 1])  # torso, proximal, y: truly 0 (planar)
        currents.append(obs["current"][3])  # commanded 0 A
    assert np.std(readings) == pytest.approx(0.5, rel=0.15)
    assert np.std(currents) == pytest.approx(0.1, rel=0.15)
    filtered = Biped5AFCEnv(sensor_noise={"accel_noise": 0.5, "accel_bandwidth": 20.0},
                            disturbance=None)
    filtered.reset(seed=0)
    smooth = [filtered.step(np.zeros(5))[0]["accelerometer"][2, 0, 1] for _ in range(400)]
    assert np.std(smooth[50:]) < 0.5 * np.std(readings)
    with pytest.raises(ValueError, match="unknown keys"):
        Biped5AFCEnv(sensor_noise={"acel_noise": 0.1})


def test_time_varying_reference():
    ref = SinusoidReference(amplitude=[0.1] * 5, frequency=2.0)
    env = Biped5AFCEnv(reference=ref, disturbance=None)
    obs, _ = env.reset(seed=0)
    for _ in range(10):
        obs, *_, info = env.step(np.zeros(5))
    theta, theta_dot, theta_ddot = ref(info["time"])
    np.testing.assert_allclose(obs["theta_ref"], theta)
    np.testing.assert_allclose(obs["theta_dot_ref"], theta_dot)
    np.testing.assert_allclose(obs["theta_ddot_ref"], theta_ddot)
    step = Biped5AFCEnv(reference=[0.1, 0.2, 0.0, 0.0, 0.3])
    np.testing.assert_allclose(step.reset(seed=0)[0]["theta_ref"], [0.1, 0.2, 0.0, 0.0, 0.3])
    with pytest.raises(ValueError, match="reference"):
        Biped5AFCEnv(reference=[0.1, 0.2])


def test_observations_never_share_memory():
    env = Biped5AFCEnv()
    first, _ = env.reset(seed=0)
    second, *_ = env.step(np.zeros(5))
    third, *_ = env.step(np.zeros(5))
    for key in first:
        assert not np.shares_memory(first[key], second[key])
        assert not np.shares_memory(second[key], third[key])
    np.testing.assert_allclose(first["theta_ref"], PAPER_TARGET)


def test_published_constants_are_what_a_controller_needs():
    env = gym.make("Biped5AFC-v0")
    plant = biped_env.plant_constants(env)
    np.testing.assert_allclose(plant.inertia_diag, LinkDynamics(plant.params).inertia_diag, rtol=1e-12)
    assert plant.dt == 0.001 and plant.motor_constant[0] == 0.263
    np.testing.assert_array_equal(plant.joint_from_axis_torque, plant.axis_from_joint.T)
    with pytest.raises(ValueError):
        plant.inertia_diag[0] = 1.0  # read-only


def test_flatten_observation_layout():
    env = FlattenObservation(Biped5AFCEnv())
    flat, _ = env.reset(seed=0)
    assert flat.shape == (65,) and env.observation_space.contains(flat)
    layout = flat_layout()
    np.testing.assert_allclose(flat[layout["theta_ref"]], PAPER_TARGET)
    assert layout["accelerometer"] == slice(30, 60)
    raw = Biped5AFCEnv()
    obs, _ = raw.reset(seed=0)
    obs, *_ = raw.step(np.full(5, 3.0))
    for key, view in raw.sim.views.items():  # the literal slices of _observation()
        np.testing.assert_array_equal(obs[key], view[0])
    np.testing.assert_array_equal(env.observation(obs), raw.sim.obs[0])


def test_unactuated_ankle_env():
    env = Biped5AFCEnv(actuated_ankle=False, disturbance=None)
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (4,)
    obs, *_, info = env.step(np.full(4, 5.0))
    assert obs["current"][0] == 0.0 and info["joint_torque"][0] == 0.0
    np.testing.assert_allclose(info["joint_torque"][1:], 5.0)


def test_pulse_constant_until_never_skips_an_edge():
    """The env skips re-evaluating a pulse before constant_until(t): the output must not change."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        pulse = PulseTrain(amplitude=1.0, period=rng.uniform(0.01, 1.0), duty=rng.uniform(0.01, 1.0),
                           start=rng.uniform(0.0, 0.5))
        t0 = rng.uniform(0.0, 3.0)
        until = pulse.constant_until(t0)
        assert until >= t0 - 1e-12
        for t in np.linspace(t0, until, 7):
            assert pulse.is_on(t) == pulse.is_on(t0)
        assert pulse.is_on(until + 2e-6 * pulse.period) != pulse.is_on(t0) or pulse.duty == 1.0


def test_installed_package_loads_from_any_working_directory(tmp_path):
    """The MJCF ships with the package: the env builds from another directory, no PYTHONPATH."""
    import os
    from pathlib import Path

    code = ("import gymnasium as gym; from biped_env.model.mjcf import asset_path; "
            "e = gym.make('biped_env:Biped5AFC-v0'); e.reset(seed=0); print(asset_path())")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True,
                         text=True, check=True)
    assert Path(out.stdout.strip().splitlines()[-1]).is_file()
