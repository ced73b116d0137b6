"""Determinism: the same seed and actions give bit-identical observations, rewards and infos, with
sensor noise and random disturbances on, within a process and across processes (issue 6)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers Biped5AFC-v0)
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.sim.sensors import REALISTIC_NOISE
from biped_env.world.disturbances import BandLimitedNoise, Combined, PulseTrain, TorsoPush
from biped_env.world.references import SinusoidReference
from tests._reliability import assert_same_step, digest, pd_action, run_pd

REPO = Path(__file__).resolve().parent.parent

CONFIGS = {
    "noise": {},
    "frame_skip+lag": {"control_period": 0.004, "current_lag": 0.002, "current_limit": 2000.0},
    "push+sinusoid": {"disturbance": Combined(BandLimitedNoise(amplitude=15.0), TorsoPush(100.0, 0.05, 0.05)),
                      "reference": SinusoidReference(frequency=2.0)},
    "passive_ankle": {"actuated_ankle": False, "disturbance": BandLimitedNoise(amplitude=5.0)},
}


def noisy_env(**kwargs) -> Biped5AFCEnv:
    """Every source of randomness on: sensor noise, a random disturbance, a random start."""
    kwargs.setdefault("sensor_noise", REALISTIC_NOISE)
    kwargs.setdefault("disturbance", Combined(PulseTrain(), BandLimitedNoise(amplitude=20.0)))
    kwargs.setdefault("reset_noise_scale", 0.02)
    return Biped5AFCEnv(**kwargs)


def episode(env, seed: int, steps: int = 300) -> list[tuple]:
    obs, info = env.reset(seed=seed)
    return [(obs, info), *run_pd(env, steps, obs)]


def _fresh(config: str) -> Biped5AFCEnv:
    # Disturbance objects hold state: give each env its own (as each process would).
    import copy

    return noisy_env(**copy.deepcopy(CONFIGS[config]))


@pytest.mark.parametrize("config", sorted(CONFIGS))
def test_same_seed_same_actions_bit_identical(config):
    a, b = episode(_fresh(config), 11), episode(_fresh(config), 11)
    for k, (ra, rb) in enumerate(zip(a, b, strict=True)):
        assert_same_step(ra, rb, k)
    assert not any(r[2] for r in a[1:])


def test_noise_is_really_on_different_seeds_differ():
    a, b = episode(noisy_env(), 1, 50), episode(noisy_env(), 2, 50)
    assert not np.array_equal(a[0][0]["theta"], b[0][0]["theta"])  # random start
    for key in ("theta_dot", "current", "accelerometer"):
        assert not np.array_equal(a[20][0][key], b[20][0][key]), key
    assert not np.array_equal(a[20][4]["disturbance"], b[20][4]["disturbance"])


def test_reset_seed_gives_the_same_episode_whatever_ran_before():
    reference = episode(noisy_env(), 7)
    env = noisy_env()
    # A messy history: other seeds, an unseeded reset, a rejected action, a fall, an unstable end.
    episode(env, 1, 123)
    env.reset()
    env.step(np.ones(env.action_space.shape))
    with pytest.raises(ValueError):
        env.step(np.full(env.action_space.shape, np.nan))
    env.reset(seed=99)
    for _ in range(400):
        if env.step(np.full(5, 1e4))[2]:  # full torque: flung out of theta_limit
            break
    else:
        pytest.fail("full torque did not end the episode")
    for k, (ra, rb) in enumerate(zip(episode(env, 7), reference, strict=True)):
        assert_same_step(ra, rb, k)
    # And again, straight away.
    for k, (ra, rb) in enumerate(zip(episode(env, 7), reference, strict=True)):
        assert_same_step(ra, rb, k)


def test_unseeded_resets_continue_the_generator_deterministically():
    def run(env):
        out = episode(env, 5, 30)
        for _ in range(3):
            obs, info = env.reset()
            out.append((obs, info))
            out.extend(run_pd(env, 30, obs))
        return out

    a, b = run(noisy_env()), run(noisy_env())
    for k, (ra, rb) in enumerate(zip(a, b, strict=True)):
        assert_same_step(ra, rb, k)
    assert not np.array_equal(a[0][0]["theta"], a[31][0]["theta"])  # a new random start


def test_gymnasium_make_matches_the_raw_env():
    kwargs = {"sensor_noise": REALISTIC_NOISE, "reset_noise_scale": 0.02,
              "disturbance": BandLimitedNoise(amplitude=20.0)}
    made = gym.make("biped_env:Biped5AFC-v0", **kwargs)
    raw = Biped5AFCEnv(**{**kwargs, "disturbance": BandLimitedNoise(amplitude=20.0)})
    for k, (ra, rb) in enumerate(zip(episode(made, 3, 100), episode(raw, 3, 100), strict=True)):
        assert_same_step(ra, rb, k)


def test_observations_do_not_share_memory():
    env = noisy_env()
    obs0, _ = env.reset(seed=0)
    kept = {k: v.copy() for k, v in obs0.items()}
    obs1 = env.step(pd_action(env.plant, obs0))[0]
    for key in obs0:
        np.testing.assert_array_equal(obs0[key], kept[key])
        assert not np.shares_memory(obs0[key], obs1[key])
    obs1["theta"][:] = 1e6  # scribbling on an observation changes nothing in the env
    obs2 = env.step(pd_action(env.plant, kept))[0]
    twin = noisy_env()
    twin.reset(seed=0)
    twin.step(pd_action(twin.plant, kept))
    np.testing.assert_array_equal(obs2["theta"], twin.step(pd_action(twin.plant, kept))[0]["theta"])


# ---------------------------------------------------------------------------------- across processes
SCRIPT = textwrap.dedent("""
    import gymnasium as gym
    from tests._reliability import digest, run_pd
    import biped_env
    from biped_env.world.disturbances import BandLimitedNoise, Combined, PulseTrain
    from biped_env.pinned.env import Biped5AFCEnv
    from biped_env.sim.sensors import REALISTIC_NOISE
    assert biped_env.__file__.startswith({repo!r}), biped_env.__file__

    def kwargs():
        return dict(sensor_noise=REALISTIC_NOISE, reset_noise_scale=0.02,
                    disturbance=Combined(PulseTrain(), BandLimitedNoise(amplitude=20.0)))

    def run(env, seed, steps):
        obs, info = env.reset(seed=seed)
        return [(obs, info), *run_pd(env, steps, obs)]

    raw = run(Biped5AFCEnv(**kwargs()), 2024, {steps})
    made = run(gym.make("biped_env:Biped5AFC-v0", **kwargs()), 2024, {steps})
    print(digest(raw).hexdigest(), digest(made).hexdigest())
""")
STEPS = 400


def _in_subprocess(hash_seed: str) -> list[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONHASHSEED": hash_seed, "MUJOCO_GL": "egl"}
    script = SCRIPT.format(repo=str(REPO), steps=STEPS)
    done = subprocess.run([sys.executable, "-c", script], env=env, cwd=REPO, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


@pytest.mark.slow
def test_bit_identical_across_processes():
    """Two fresh interpreters (different hash seeds) and this one produce the same hashes."""
    first, second = _in_subprocess("0"), _in_subprocess("12345")
    assert first == second
    raw = episode(noisy_env(disturbance=Combined(PulseTrain(), BandLimitedNoise(amplitude=20.0))), 2024,
                  STEPS)
    assert first[0] == digest(raw).hexdigest()
    assert first[1] == first[0]  # gymnasium.make's wrappers change nothing


def test_envs_built_from_one_disturbance_object_are_independent():
    """gymnasium.make / make_vec pass the same kwargs to every env: a stateful disturbance object
    must not couple their random streams (each env owns a copy)."""
    shared = BandLimitedNoise(amplitude=20.0)
    a, b = noisy_env(disturbance=shared), noisy_env(disturbance=shared)
    assert a.disturbance is not b.disturbance
    alone = noisy_env(disturbance=BandLimitedNoise(amplitude=20.0))
    a.reset(seed=1)
    b.reset(seed=2)
    alone.reset(seed=1)
    for k in range(100):  # interleaved stepping of b must not change a
        b.step(np.zeros(5))
        assert_same_step(a.step(np.zeros(5)), alone.step(np.zeros(5)), k)


def test_sync_and_async_vector_envs_agree_with_a_shared_disturbance_object():
    shared = BandLimitedNoise(amplitude=20.0)

    def fn():
        return gym.make("biped_env:Biped5AFC-v0", disturbance=shared, sensor_noise=REALISTIC_NOISE)

    def roll(vec, is_async):
        if is_async:
            vec.reset_async(seed=[1, 2])
            vec.reset_wait(timeout=120.0)
        else:
            vec.reset(seed=[1, 2])
        out = []
        for _ in range(20):
            if is_async:
                vec.step_async(np.zeros((2, 5), np.float32))
                obs, _, _, _, info = vec.step_wait(timeout=120.0)
            else:
                obs, _, _, _, info = vec.step(np.zeros((2, 5), np.float32))
            out.append((obs["theta_dot"].copy(), info["disturbance"].copy()))
        vec.close()
        return out

    sync = roll(gym.vector.SyncVectorEnv([fn, fn]), False)
    asyn = roll(gym.vector.AsyncVectorEnv([fn, fn], context="spawn"), True)
    for k, ((s_obs, s_dist), (a_obs, a_dist)) in enumerate(zip(sync, asyn, strict=True)):
        np.testing.assert_array_equal(s_dist, a_dist, err_msg=f"disturbance at {k}")
        np.testing.assert_array_equal(s_obs, a_obs, err_msg=f"theta_dot at {k}")


def test_gymnasium_env_checker_passes_with_noise_on():
    """Gymnasium's checker seeds reset twice and steps twice, comparing the results."""
    from gymnasium.utils.env_checker import check_env

    check_env(noisy_env(), skip_render_check=True)
