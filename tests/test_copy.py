"""Copies: ``copy.deepcopy`` and pickle keep the whole simulation (MuJoCo state, actuator state,
sensor-filter state, RNG states, disturbance state), and the copy continues exactly like the
original. Gymnasium's own MuJoCo envs return a fresh env instead (Gymnasium issue #779).
Also through ``gymnasium.make``'s wrappers, and under ``AsyncVectorEnv`` (issue 6)."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers Biped5AFC-v0)
from biped_env.pinned.env import Biped5AFCEnv
from biped_env.sim.sensors import REALISTIC_NOISE
from biped_env.world.disturbances import BandLimitedNoise, Combined, PulseTrain, TorsoPush
from biped_env.wrappers import FlattenObservation
from tests._reliability import assert_same_step, pd_action, run_pd


def stateful_kwargs() -> dict:
    """Every kind of state an env carries: noise RNG, accelerometer filter, a Gauss–Markov
    disturbance, a current-loop lag (MuJoCo act), a push in progress, frame skipping."""
    return {
        "sensor_noise": REALISTIC_NOISE,
        "disturbance": Combined(PulseTrain(), BandLimitedNoise(amplitude=20.0), TorsoPush(80.0, 0.1, 0.2)),
        "reset_noise_scale": 0.02,
        "current_lag": 0.001,
        "control_period": 0.002,
    }


def roundtrip_pickle(env):
    return pickle.loads(pickle.dumps(env, protocol=pickle.HIGHEST_PROTOCOL))


def roundtrip_pickle_v2(env):
    return pickle.loads(pickle.dumps(env, protocol=2))


COPIERS = {"deepcopy": copy.deepcopy, "pickle": roundtrip_pickle, "pickle2": roundtrip_pickle_v2}


def _started(steps: int = 60, **kwargs):
    env = Biped5AFCEnv(**{**stateful_kwargs(), **kwargs})
    obs, _ = env.reset(seed=17)
    results = run_pd(env, steps, obs)
    return env, results[-1][0]


@pytest.mark.parametrize("copier", sorted(COPIERS))
def test_copy_mid_episode_continues_identically(copier):
    env, obs = _started()
    reference, obs_ref = _started()  # an env that is never copied
    assert env.time == pytest.approx(0.12) and env.sim.sensors._primed.all()  # mid-episode, mid-push
    clone = COPIERS[copier](env)
    assert clone.time == env.time  # not a fresh env (Gymnasium #779)
    assert clone.data is not env.data
    np.testing.assert_array_equal(clone.data.qpos, env.data.qpos)
    np.testing.assert_array_equal(clone.data.act, env.data.act)
    np.testing.assert_array_equal(clone.sim.sensors._accel_state, env.sim.sensors._accel_state)
    assert clone.np_random.bit_generator.state == env.np_random.bit_generator.state
    obs_clone = obs
    for k in range(300):
        r = env.step(pd_action(env.plant, obs))
        r_clone = clone.step(pd_action(clone.plant, obs_clone))
        r_ref = reference.step(pd_action(reference.plant, obs_ref))
        assert_same_step(r, r_clone, k)
        assert_same_step(r, r_ref, k)  # copying did not disturb the original
        obs, obs_clone, obs_ref = r[0], r_clone[0], r_ref[0]
    assert not r[2]


@pytest.mark.parametrize("copier", sorted(COPIERS))
def test_copy_is_independent_of_the_original(copier):
    env, obs = _started()
    reference, obs_ref = _started()
    clone = COPIERS[copier](env)
    # Drive the copy somewhere else entirely, reset it, step it again.
    run_pd(clone, 100, obs, plant=clone.plant)
    clone.step(np.full(5, 500.0))
    clone.reset(seed=3)
    run_pd(clone, 20, clone.reset(seed=4)[0])
    # The original has not moved.
    for k, (a, b) in enumerate(zip(run_pd(env, 100, obs), run_pd(reference, 100, obs_ref), strict=True)):
        assert_same_step(a, b, k)


@pytest.mark.parametrize("copier", sorted(COPIERS))
def test_copy_then_reset_with_seed_matches_a_fresh_env(copier):
    env, _ = _started()
    clone = COPIERS[copier](env)
    fresh = Biped5AFCEnv(**stateful_kwargs())
    ra, rb = clone.reset(seed=5), fresh.reset(seed=5)
    assert_same_step(ra, rb)
    for k, (a, b) in enumerate(zip(run_pd(clone, 80, ra[0]), run_pd(fresh, 80, rb[0]), strict=True)):
        assert_same_step(a, b, k)


@pytest.mark.parametrize("copier", sorted(COPIERS))
def test_copy_right_after_reset_and_of_a_terminated_env(copier):
    env = Biped5AFCEnv(**stateful_kwargs())
    obs, _ = env.reset(seed=0)
    clone = COPIERS[copier](env)
    for k, (a, b) in enumerate(zip(run_pd(env, 30, obs), run_pd(clone, 30, obs), strict=True)):
        assert_same_step(a, b, k)
    for _ in range(500):
        if env.step(np.full(5, 1e4))[2]:
            break
    dead = COPIERS[copier](env)
    assert_same_step(dead.step(np.zeros(5)), env.step(np.zeros(5)))
    assert dead.step(np.zeros(5))[4]["unstable"]


def test_copies_do_not_share_arrays_with_the_original():
    env, obs = _started()
    clone = copy.deepcopy(env)
    for name in ("qpos", "qvel", "act", "ctrl", "qfrc_applied", "sensordata"):
        assert not np.shares_memory(getattr(env.data, name), getattr(clone.data, name)), name
    for name in ("obs", "u", "dist", "err", "true_theta"):
        assert not np.shares_memory(getattr(env.sim, name), getattr(clone.sim, name)), name
    assert not np.shares_memory(env.sim.sensors._accel_state, clone.sim.sensors._accel_state)
    # The copy's views point into the copy's own MjData and buffers.
    assert clone.data is clone.sim.datas[0]
    # (Whatever views the core keeps into MjData, they point into the copy's own MjData.)
    own = [getattr(clone.data, f) for f in ("ctrl", "qfrc_applied", "xfrc_applied", "qpos", "qvel",
                                            "sensordata", "qfrc_actuator", "act")]
    theirs = [getattr(env.data, f) for f in ("ctrl", "qfrc_applied", "xfrc_applied", "qpos", "qvel",
                                             "sensordata", "qfrc_actuator", "act")]
    for view in clone.sim._data_views[0]:
        if isinstance(view, np.ndarray) and view.size and view.dtype == np.float64:
            assert any(np.shares_memory(view, arr) for arr in own)
            assert not any(np.shares_memory(view, arr) for arr in theirs)
    assert np.shares_memory(clone.sim.views["theta"], clone.sim.obs)


@pytest.mark.parametrize("copier", sorted(COPIERS))
def test_copy_through_gymnasium_make_wrappers(copier):
    def make():
        env = gym.make("biped_env:Biped5AFC-v0", max_episode_steps=150, **stateful_kwargs())
        obs, _ = env.reset(seed=21)
        return env, run_pd(env, 100, obs)[-1][0]

    env, obs = make()
    reference, obs_ref = make()
    clone = COPIERS[copier](env)
    assert type(clone) is type(env) and clone.unwrapped.time == env.unwrapped.time
    obs_clone, plant = obs, env.unwrapped.plant
    for k in range(50):
        r = env.step(pd_action(plant, obs))
        r_clone = clone.step(pd_action(plant, obs_clone))
        r_ref = reference.step(pd_action(plant, obs_ref))
        assert_same_step(r, r_clone, k)
        assert_same_step(r, r_ref, k)
        obs, obs_clone, obs_ref = r[0], r_clone[0], r_ref[0]
    assert r[3] and r_clone[3]  # TimeLimit's step count was copied: both truncate at step 150


def test_copy_through_flatten_observation():
    env = FlattenObservation(gym.make("biped_env:Biped5AFC-v0", **stateful_kwargs()))
    env.reset(seed=2)
    for _ in range(40):
        env.step(np.zeros(5) + 10.0)
    clone = pickle.loads(pickle.dumps(env))
    for k in range(40):
        assert_same_step(env.step(np.ones(5)), clone.step(np.ones(5)), k)


def test_pickle_after_rendering_drops_the_gl_context_and_renders_the_same():
    env = Biped5AFCEnv(render_mode="rgb_array", width=64, height=48, render_fast=True, **stateful_kwargs())
    obs, _ = env.reset(seed=0)
    run_pd(env, 20, obs)
    frame = env.render()
    assert env._renderer.is_open
    clone = pickle.loads(pickle.dumps(env))
    assert clone._renderer is None or not clone._renderer.is_open
    np.testing.assert_array_equal(clone.render(), frame)
    env.close()
    clone.close()


# ---------------------------------------------------------------------------------- vector envs
WORKER_TIMEOUT_S = 120.0  # a hung worker fails the test instead of hanging the suite


def _vector_rollout(vec, steps: int = 6) -> list:
    is_async = isinstance(vec, gym.vector.AsyncVectorEnv)
    if is_async:
        vec.reset_async(seed=[3, 4])
        out = [vec.reset_wait(timeout=WORKER_TIMEOUT_S)[0]]
    else:
        out = [vec.reset(seed=[3, 4])[0]]
    for k in range(steps):
        action = np.full(vec.action_space.shape, 2.0 * k, dtype=np.float32)
        if is_async:
            vec.step_async(action)
            out.append(vec.step_wait(timeout=WORKER_TIMEOUT_S)[0])
        else:
            out.append(vec.step(action)[0])
    return out


# Not "fork": a worker forked from a process that already holds an EGL context (as this pytest
# process does after the rendering tests) hangs in Mesa when it renders. That is a property of
# fork + GL, documented in docs/guarantees.md; "spawn" and "forkserver" start clean interpreters.
@pytest.mark.parametrize("context", [pytest.param("spawn", marks=pytest.mark.slow), "forkserver"])
def test_async_vector_env_matches_sync(context):
    """AsyncVectorEnv pickles the env fns and runs each env in a worker process; the renderer is
    lazy, so an rgb_array env crosses the process boundary and renders in the worker."""
    fns = [lambda: gym.make("biped_env:Biped5AFC-v0", render_mode="rgb_array", width=32, height=24,
                            render_fast=True, sensor_noise=REALISTIC_NOISE, reset_noise_scale=0.01)] * 2
    sync = gym.vector.SyncVectorEnv(fns)
    expected = _vector_rollout(sync)
    vec = gym.vector.AsyncVectorEnv(fns, context=context)
    try:
        got = _vector_rollout(vec)
        vec.call_async("render")
        frames = vec.call_wait(timeout=WORKER_TIMEOUT_S)
    finally:
        vec.close()
    sync.close()
    for k, (a, b) in enumerate(zip(got, expected, strict=True)):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"{key} at {k}")
    assert not np.array_equal(got[-1]["theta"][0], got[-1]["theta"][1])  # different seeds
    assert len(frames) == 2 and all(f.shape == (24, 32, 3) for f in frames)


# ---------------------------------------------------------------------------------- batched vector env
@pytest.mark.parametrize("copier", sorted(COPIERS))
@pytest.mark.parametrize("backend", ["loop", "rollout"])
def test_batched_vector_env_copy_and_bad_actions(backend, copier):
    """The batched Biped5AFCVectorEnv (both backends) copies mid-run and rejects a NaN action
    without touching any copy."""
    vector = pytest.importorskip("biped_env.pinned.vector")

    def make():
        envs = vector.Biped5AFCVectorEnv(3, backend=backend, sensor_noise=REALISTIC_NOISE,
                                         disturbance=BandLimitedNoise(amplitude=20.0), reset_noise_scale=0.01)
        obs, _ = envs.reset(seed=[5, 6, 7])
        for _ in range(30):
            obs = envs.step(pd_action(envs.plant, obs))[0]
        return envs, obs

    envs, obs = make()
    reference, obs_ref = make()
    bad = pd_action(envs.plant, obs)
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="action"):
        envs.step(bad)
    clone = COPIERS[copier](envs)
    obs_clone = obs
    for k in range(40):
        r = envs.step(pd_action(envs.plant, obs))
        r_clone = clone.step(pd_action(clone.plant, obs_clone))
        r_ref = reference.step(pd_action(reference.plant, obs_ref))
        for other, label in ((r_clone, "copy"), (r_ref, "reference")):
            for key in r[0]:
                np.testing.assert_array_equal(r[0][key], other[0][key], err_msg=f"{label} {key} at {k}")
            np.testing.assert_array_equal(r[1], other[1], err_msg=f"{label} reward at {k}")
        obs, obs_clone, obs_ref = r[0], r_clone[0], r_ref[0]
    assert not r[2].any()
    for e in (envs, clone, reference):
        e.close()


def _make_vec_traces(modes) -> dict:
    results = {}
    for mode in modes:
        extra = {"vector_kwargs": {"context": "spawn"}} if mode == "async" else {}
        vec = gym.make_vec("biped_env:Biped5AFC-v0", num_envs=2, vectorization_mode=mode,
                           sensor_noise=REALISTIC_NOISE, reset_noise_scale=0.01, **extra)
        try:
            obs, _ = vec.reset(seed=3)
            trace = [obs]
            for k in range(10):
                obs = vec.step(np.full((2, 5), 5.0 * k, dtype=np.float32))[0]
                trace.append(obs)
        finally:
            vec.close()
        results[mode] = trace
    return results


def test_make_vec_modes_agree():
    """gymnasium.make_vec: async (spawned workers), sync and the batched vector entry point give
    the same trajectories for the same seed, sensor noise on."""
    results = _make_vec_traces(("async", "sync", "vector_entry_point"))
    for k, (a, b) in enumerate(zip(results["async"], results["sync"], strict=True)):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=f"sync {key} at {k}")
    for k, (a, b) in enumerate(zip(results["async"], results["vector_entry_point"], strict=True)):
        for key in a:
            # One row's θ̈ comes from one small BLAS product, a batch's from elementwise
            # (distal − proximal)/spacing: equal to rounding, not to the bit (docs/guarantees.md).
            if key == "theta_ddot_meas":
                np.testing.assert_allclose(a[key], b[key], rtol=1e-13, atol=1e-12, err_msg=f"{key} at {k}")
            else:
                np.testing.assert_array_equal(a[key], b[key], err_msg=f"vector {key} at {k}")
