"""The batched vector env: same trajectories as N single envs, Gymnasium vector semantics."""

import gymnasium as gym
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers the env)
from biped_env import Biped5AFCEnv
from biped_env.pinned.vector import Biped5AFCVectorEnv
from biped_env.sim.sensors import REALISTIC_NOISE
from biped_env.world.disturbances import BandLimitedNoise, PulseTrain, TorsoPush
from tests.helpers import inline_pd


def test_make_vec_uses_the_batched_env():
    envs = gym.make_vec("Biped5AFC-v0", num_envs=3)
    assert isinstance(envs, Biped5AFCVectorEnv)
    obs, info = envs.reset(seed=0)
    assert obs["theta"].shape == (3, 5) and obs["accelerometer"].shape == (3, 5, 2, 3)
    assert envs.observation_space.contains(obs)
    assert envs.max_episode_steps == 2000


@pytest.mark.parametrize("backend", ["loop", "rollout"])
@pytest.mark.parametrize("noise", [None, REALISTIC_NOISE], ids=["ideal", "noisy"])
def test_batch_equals_n_single_envs(noise, backend):
    """Copy i of the batch follows the single env seeded s + i: the physics bit for bit (same
    actions → same MuJoCo state), the derived readings to rounding (BLAS sums a batch of rows
    in another order than one row)."""
    disturbances = [PulseTrain(50.0), PulseTrain(80.0, period=0.3), BandLimitedNoise(30.0, 4.0),
                    TorsoPush(200.0, start=0.05, duration=0.05)]
    n = len(disturbances)
    batch = Biped5AFCVectorEnv(n, disturbance=disturbances, sensor_noise=noise, backend=backend)
    singles = [Biped5AFCEnv(disturbance=d, sensor_noise=noise) for d in
               [PulseTrain(50.0), PulseTrain(80.0, period=0.3), BandLimitedNoise(30.0, 4.0),
                TorsoPush(200.0, start=0.05, duration=0.05)]]
    obs_b, _ = batch.reset(seed=10)
    obs_s = [env.reset(seed=10 + i)[0] for i, env in enumerate(singles)]
    gains = np.array([900.0, 400.0, 1600.0, 900.0])[:, None]
    for _ in range(150):
        actions = inline_pd(batch.plant, obs_b, kp=gains, kd=2 * np.sqrt(gains))
        obs_b, rew_b, term_b, trunc_b, info_b = batch.step(actions)
        for i, env in enumerate(singles):
            single_action = inline_pd(env.plant, obs_s[i], kp=gains[i, 0], kd=2 * np.sqrt(gains[i, 0]))
            np.testing.assert_allclose(single_action, actions[i], rtol=1e-12, atol=1e-9)  # same law
            obs_s[i], rew, term, trunc, info = env.step(actions[i])
            np.testing.assert_array_equal(batch.sim.sync(i).qpos, env.data.qpos)
            np.testing.assert_array_equal(batch.sim.sync(i).qvel, env.data.qvel)
            for key in obs_s[i]:
                np.testing.assert_allclose(obs_b[key][i], obs_s[i][key], rtol=1e-12, atol=1e-12)
            assert rew_b[i] == pytest.approx(rew, abs=1e-14) and term_b[i] == term
            np.testing.assert_array_equal(info_b["disturbance"][i], info["disturbance"])


@pytest.mark.parametrize("backend", ["loop", "rollout"])
def test_autoreset_next_step_and_truncation(backend):
    envs = Biped5AFCVectorEnv(2, max_episode_steps=5, disturbance=None, backend=backend)
    obs, _ = envs.reset(seed=0)
    for _ in range(5):
        obs, reward, terminated, truncated, _ = envs.step(inline_pd(envs.plant, obs))
    assert truncated.all() and not terminated.any()
    obs, reward, terminated, truncated, info = envs.step(inline_pd(envs.plant, obs))
    np.testing.assert_array_equal(obs["theta"], 0.0)  # reset, action ignored
    np.testing.assert_array_equal(reward, 0.0)
    # As SyncVectorEnv: the reset copies' info is their reset info, no step keys.
    assert not truncated.any() and info["_time"].all() and "disturbance" not in info
    assert set(info) == {"time", "tracking_error", "unstable", "_time", "_tracking_error", "_unstable"}


@pytest.mark.parametrize("backend", ["loop", "rollout"])
def test_divergent_copy_terminates_alone(backend):
    envs = Biped5AFCVectorEnv(2, disturbance=[PulseTrain(50.0), PulseTrain(1e7)], backend=backend)
    obs, _ = envs.reset(seed=0)
    ended = None
    for step in range(300):
        obs, reward, terminated, truncated, info = envs.step(inline_pd(envs.plant, obs))
        assert np.all(np.isfinite(obs["theta"]))
        if terminated[1]:
            ended = step
            assert info["unstable"][1] and not terminated[0]
            break
    assert ended is not None


def test_bad_arguments():
    with pytest.raises(ValueError, match="num_envs"):
        Biped5AFCVectorEnv(0)
    with pytest.raises(ValueError, match="disturbance"):
        Biped5AFCVectorEnv(2, disturbance=[PulseTrain()])
    envs = Biped5AFCVectorEnv(2)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        envs.step(np.full((2, 5), np.nan))


def test_mujoco_warning_in_one_copy_leaves_the_others_exact():
    """A copy blown up by an absurd force (MuJoCo warns and resets it) ends alone, in either
    backend, and the other copies go on exactly as without it."""
    huge = [PulseTrain(50.0), PulseTrain(1e14), PulseTrain(60.0)]
    runs = {}
    for backend in ("loop", "rollout"):
        envs = Biped5AFCVectorEnv(3, disturbance=[PulseTrain(d.amplitude) for d in huge], backend=backend,
                                  max_episode_steps=None)
        obs, _ = envs.reset(seed=1)
        reasons = None
        trace = []
        for _ in range(20):
            obs, _, terminated, _, info = envs.step(inline_pd(envs.plant, obs))
            if terminated[1] and reasons is None:
                reasons = list(envs.sim.reasons)
            trace.append(obs["theta"][[0, 2]].copy())
            assert np.all(np.isfinite(obs["theta"]))
        runs[backend] = np.array(trace)
        assert reasons == [None, "mujoco_warning", None]
    np.testing.assert_array_equal(runs["loop"], runs["rollout"])


@pytest.mark.parametrize("n", [1, 3])
def test_joint_torque_info_is_km_times_current(n):
    envs = Biped5AFCVectorEnv(n)
    obs, _ = envs.reset(seed=0)
    for _ in range(5):
        actions = inline_pd(envs.plant, obs)
        obs, _, _, _, info = envs.step(actions)
        km = envs.plant.motor_constant
        np.testing.assert_allclose(info["joint_torque"], obs["current"] * km, atol=1e-9)
        np.testing.assert_allclose(info["joint_torque"], actions, rtol=1e-12)


@pytest.mark.parametrize("threads", [0, 2])
def test_rollout_threads_give_the_same_trajectories(threads):
    """The physics thread count is a speed setting only: bit-identical states and observations."""
    default = Biped5AFCVectorEnv(9, backend="rollout")
    other = Biped5AFCVectorEnv(9, backend="rollout", threads=threads)
    obs_d, _ = default.reset(seed=4)
    obs_o, _ = other.reset(seed=4)
    for _ in range(60):
        obs_d, rew_d, *_ = default.step(inline_pd(default.plant, obs_d))
        obs_o, rew_o, *_ = other.step(inline_pd(other.plant, obs_o))
        for key in obs_d:
            np.testing.assert_array_equal(obs_o[key], obs_d[key])
        np.testing.assert_array_equal(rew_o, rew_d)
    np.testing.assert_array_equal(other.sim._state, default.sim._state)


@pytest.mark.parametrize("threads", [-1, 1.5, True, "2"])
def test_bad_threads_are_rejected_by_name(threads):
    with pytest.raises(ValueError, match="threads"):
        Biped5AFCVectorEnv(2, threads=threads)


@pytest.mark.parametrize("backend", ["loop", "rollout"])
def test_hold_ended_keeps_an_ended_copy_still_and_the_others_exact(backend):
    """autoreset_mode="Disabled", hold_ended=True: a copy that ends is not stepped again (same
    observation, reward 0, not terminated again, no step info) until reset, and the other copies
    follow their single envs bit for bit meanwhile."""
    n, kick = 4, 1
    env = Biped5AFCVectorEnv(n, backend=backend, autoreset_mode="Disabled", hold_ended=True)
    singles = [Biped5AFCEnv() for _ in range(n)]
    obs, _ = env.reset(seed=3)
    for i, single in enumerate(singles):
        single.reset(seed=3 + i)
    ended_at, held_obs = None, None
    for k in range(120):
        action = inline_pd(env.plant, obs)
        if ended_at is None:
            action[kick] = 3e3  # copy 1 falls
        obs, reward, terminated, truncated, info = env.step(action)
        for i in range(n):
            if i != kick:
                o, r, *_ = singles[i].step(action[i])
                assert all(o[key].tobytes() == obs[key][i].tobytes() for key in o) and r == reward[i]
        if ended_at is None and terminated[kick]:
            ended_at, held_obs = k, {key: value[kick].copy() for key, value in obs.items()}
        elif ended_at is not None:
            assert not terminated[kick] and not truncated[kick] and reward[kick] == 0.0
            assert not info["_tracking_error"][kick] and info["_tracking_error"].sum() == n - 1
            assert all(obs[key][kick].tobytes() == held_obs[key].tobytes() for key in obs)
    assert ended_at is not None
    obs, _ = env.reset(seed=3, options={"reset_mask": np.arange(n) == kick})  # reset frees it
    obs, reward, terminated, *_ = env.step(inline_pd(env.plant, obs))
    assert reward[kick] != 0.0 and not terminated.any()


def test_hold_ended_needs_the_disabled_mode():
    with pytest.raises(ValueError, match="hold_ended"):
        Biped5AFCVectorEnv(2, hold_ended=True)
    with pytest.raises(TypeError, match="hold_ended"):
        Biped5AFCVectorEnv(2, autoreset_mode="Disabled", hold_ended=1)


@pytest.mark.parametrize("n", [1, 3])
def test_the_written_out_observation_is_the_layouts(n):
    """The pinned env's literal observation equals the generic one cut by the layout's plan:
    keys in OBS_LAYOUT's order, shapes (n, *shape), values the core's observation rows; fresh
    contiguous arrays that share no memory with each other or with the core."""
    from biped_env.sim.layout import OBS_LAYOUT, OBS_SLICES

    env = Biped5AFCVectorEnv(n)
    obs, _ = env.reset(seed=2)
    obs, *_ = env.step(np.zeros((n, 5)))
    generic = env._layout_observation()
    assert list(obs) == list(generic) == list(OBS_LAYOUT)
    arrays = list(obs.values())
    for key, value in obs.items():
        assert value.shape == (n, *OBS_LAYOUT[key][0]) and value.flags.c_contiguous, key
        np.testing.assert_array_equal(value, generic[key])
        np.testing.assert_array_equal(value.reshape(n, -1), env.sim.obs[:, OBS_SLICES[key]])
        assert not np.shares_memory(value, env.sim.obs)
        assert sum(np.shares_memory(value, other) for other in arrays) == 1, key
