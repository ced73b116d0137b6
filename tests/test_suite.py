"""One suite for every env (dm_control's ``suite_test`` pattern): reliability, determinism, copies
and pickles, and fuzzing, parametrised over both env ids.

Each env runs in its most stateful configuration (sensor noise, a disturbance in progress, start
noise, a current-loop lag where the env has one) under its PD controller, so a copy or a reseed
that forgot any piece of state shows as a difference. World-specific checks stay in the worlds'
own test files (``test_reliability.py``, ``test_walk.py``, …).
"""

from __future__ import annotations

import copy
import pickle
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import biped_env  # noqa: F401  (registers the envs)
from biped_env.sim.sensors import REALISTIC_NOISE
from biped_env.world.disturbances import BandLimitedNoise, Combined, PulseTrain, TorsoImpulse, TorsoPush
from controllers import PDController
from tests._reliability import assert_same_step, digest

ENV_IDS = ("Biped5AFC-v0", "Biped5Walk-v0")


def stateful_kwargs(env_id: str) -> dict:
    """Every kind of state the env carries."""
    if env_id == "Biped5AFC-v0":
        return {"sensor_noise": REALISTIC_NOISE, "reset_noise_scale": 0.02, "current_lag": 0.001,
                "control_period": 0.002,
                "disturbance": Combined(PulseTrain(), BandLimitedNoise(amplitude=20.0),
                                        TorsoPush(80.0, 0.1, 0.2))}
    return {"sensor_noise": REALISTIC_NOISE, "reset_noise_scale": 0.01, "current_lag": 0.001,
            "disturbance": Combined(PulseTrain(amplitude=5.0), TorsoImpulse(impulse=2.0, phase=0.5, step=1))}


# Control steps before and after a copy: the walking env's second span crosses a touchdown.
SPANS = {"Biped5AFC-v0": (60, 100), "Biped5Walk-v0": (300, 400)}


def make(env_id: str, **kwargs):
    return gym.make(env_id, **{**stateful_kwargs(env_id), **kwargs})


def run(env, ctrl, steps: int, obs) -> list[tuple]:
    out = []
    for _ in range(steps):
        result = env.step(ctrl(obs))
        out.append(result)
        obs = result[0]
        if result[2] or result[3]:
            break
    return out


def started(env_id: str, seed: int = 17):
    env = make(env_id)
    ctrl = PDController.from_env(env)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    results = run(env, ctrl, SPANS[env_id][0], obs)
    return env, ctrl, results[-1][0]


@pytest.fixture(params=ENV_IDS)
def env_id(request):
    return request.param


# ---------------------------------------------------------------------------- the Gymnasium contract
def test_env_checker_passes_with_noise_on(env_id):
    env = make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_unknown_and_bad_kwargs_name_the_parameter(env_id):
    with pytest.raises(TypeError, match="not_a_setting"):
        gym.make(env_id, not_a_setting=1.0)
    for name, value in (("timestep", 0.0), ("timestep", float("nan")), ("torque_limit", -1.0)):
        with pytest.raises((TypeError, ValueError), match=name):
            gym.make(env_id, **{name: value})


# ---------------------------------------------------------------------------- determinism
def test_same_seed_same_actions_bit_identical(env_id):
    runs = []
    for _ in range(2):
        env, ctrl, obs = started(env_id)
        runs.append(run(env, ctrl, SPANS[env_id][1], obs))
    assert len(runs[0]) == len(runs[1])
    for k, (a, b) in enumerate(zip(*runs, strict=True)):
        assert_same_step(a, b, k)


def test_different_seeds_differ(env_id):
    a, b = (started(env_id, seed)[2] for seed in (3, 4))
    assert not np.array_equal(a["theta"], b["theta"])


def test_reset_seed_gives_the_same_episode_whatever_ran_before(env_id):
    env, ctrl, _ = started(env_id)  # mid-episode, mid-disturbance
    fresh = make(env_id)
    fresh_ctrl = PDController.from_env(fresh)
    first = (env.reset(seed=5), fresh.reset(seed=5))
    assert_same_step(*first, "reset")
    ctrl.reset()
    fresh_ctrl.reset()
    for k, (a, b) in enumerate(zip(run(env, ctrl, 50, first[0][0]), run(fresh, fresh_ctrl, 50, first[1][0]),
                                   strict=True)):
        assert_same_step(a, b, k)


def test_observations_do_not_share_memory(env_id):
    env, ctrl, obs = started(env_id)
    nxt = env.step(ctrl(obs))[0]
    for key in obs:
        assert not np.shares_memory(obs[key], nxt[key]), key
        for other in obs:
            if other != key:
                assert not np.shares_memory(obs[key], obs[other]), (key, other)


def test_bit_identical_across_processes(env_id):
    """A fresh interpreter gives the same episode, bit for bit (no state hides in a process)."""
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(__import__("pathlib").Path(__file__).resolve().parents[1])!r})
        from tests.test_suite import started, run, SPANS
        from tests._reliability import digest
        env, ctrl, obs = started({env_id!r})
        print(digest(run(env, ctrl, SPANS[{env_id!r}][1], obs)).hexdigest())
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    env, ctrl, obs = started(env_id)
    assert out.stdout.strip() == digest(run(env, ctrl, SPANS[env_id][1], obs)).hexdigest()


# ---------------------------------------------------------------------------- actions
BAD_ACTIONS = ("nan", "inf", "shape", "string", "complex", "none")


def bad_action(kind: str, shape: tuple) -> object:
    good = np.zeros(shape)
    return {"nan": np.where(np.arange(good.size) == 1, np.nan, good), "inf": good - np.inf,
            "shape": np.zeros(good.size + 1), "string": ["a"] * good.size, "complex": good + 1j,
            "none": None}[kind]


@pytest.mark.parametrize("kind", BAD_ACTIONS)
def test_bad_action_raises_and_leaves_the_trajectory_untouched(env_id, kind):
    env, ctrl, obs = started(env_id)
    twin, twin_ctrl, twin_obs = started(env_id)
    with pytest.raises(ValueError, match="action"):
        env.step(bad_action(kind, env.action_space.shape))
    for k, (a, b) in enumerate(zip(run(env, ctrl, 30, obs), run(twin, twin_ctrl, 30, twin_obs), strict=True)):
        assert_same_step(a, b, k)


@pytest.mark.parametrize("cast", [lambda a: a.astype(np.float32), list, tuple])
def test_castable_actions_are_accepted_as_float64(env_id, cast):
    env, _, _ = started(env_id)
    twin, _, _ = started(env_id)
    action = np.linspace(-1.0, 1.0, env.action_space.shape[0]).astype(np.float32).astype(np.float64)
    assert_same_step(env.step(cast(action)), twin.step(action))


def test_action_is_not_modified_in_place_and_is_clipped(env_id):
    env, _, _ = started(env_id)
    action = np.full(env.action_space.shape, 1e6)
    kept = action.copy()
    info = env.step(action)[4]
    np.testing.assert_array_equal(action, kept)
    assert info["action_clipped"]


# ---------------------------------------------------------------------------- copies and pickles
COPIERS = {"deepcopy": copy.deepcopy,
           "pickle": lambda x: pickle.loads(pickle.dumps(x, protocol=pickle.HIGHEST_PROTOCOL)),
           "pickle2": lambda x: pickle.loads(pickle.dumps(x, protocol=2))}


@pytest.mark.parametrize("copier", sorted(COPIERS))
def test_copy_mid_episode_continues_identically(env_id, copier):
    env, ctrl, obs = started(env_id)
    reference, ref_ctrl, ref_obs = started(env_id)  # never copied
    clone, clone_ctrl = COPIERS[copier](env), COPIERS[copier](ctrl)
    assert clone.unwrapped.data is not env.unwrapped.data
    assert clone.unwrapped.data.time == env.unwrapped.data.time > 0  # not a fresh env (Gymnasium #779)
    steps = SPANS[env_id][1]
    want = run(reference, ref_ctrl, steps, ref_obs)
    for results in (run(clone, clone_ctrl, steps, copy.deepcopy(obs)), run(env, ctrl, steps, obs)):
        assert len(results) == len(want)
        for k, (a, b) in enumerate(zip(results, want, strict=True)):
            assert_same_step(a, b, k)
    if env_id == "Biped5Walk-v0":
        assert sum(r[4]["touchdown"] for r in want) >= 1  # the copy carried the gait through a touchdown


@pytest.mark.parametrize("copier", sorted(COPIERS))
def test_copy_then_reset_with_seed_matches_a_fresh_env(env_id, copier):
    env, _, _ = started(env_id)
    clone = COPIERS[copier](env)
    fresh = make(env_id)
    assert_same_step(clone.reset(seed=9), fresh.reset(seed=9), "reset")
    action = np.zeros(env.action_space.shape)
    for k in range(20):
        assert_same_step(clone.step(action), fresh.step(action), k)


# ---------------------------------------------------------------------------- vector env
def test_vector_env_matches_single_envs(env_id):
    n, steps = 3, SPANS[env_id][0]
    kwargs = {k: v for k, v in stateful_kwargs(env_id).items() if k != "disturbance"}
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    ctrl = PDController.from_env(envs.unwrapped)
    obs, _ = envs.reset(seed=5)
    ctrl.reset()
    batch = []
    for _ in range(steps):
        obs, *_ = envs.step(ctrl(obs))
        batch.append(obs["theta"])
    for i in range(n):
        env = gym.make(env_id, **kwargs)
        single = PDController.from_env(env)
        o, _ = env.reset(seed=5 + i)
        single.reset()
        thetas = [r[0]["theta"] for r in run(env, single, steps, o)]
        np.testing.assert_array_equal(np.array(thetas), np.array(batch)[:, i])


# ---------------------------------------------------------------------------- fuzzing
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), seed=st.integers(0, 2**16))
def test_random_actions_never_crash_and_never_hide_nonfinite_values(env_id, data, seed):
    env = make(env_id)
    obs, _ = env.reset(seed=seed)
    limit = float(np.max(env.unwrapped.sim.torque_limit))
    n = env.action_space.shape[0]
    values = st.one_of(st.floats(-4 * limit, 4 * limit), st.sampled_from([np.nan, np.inf, -np.inf, 1e300]))
    for _ in range(25):
        action = np.array(data.draw(st.lists(values, min_size=n, max_size=n)))
        if not np.all(np.isfinite(action)):
            with pytest.raises(ValueError, match="action"):
                env.step(action)
            continue
        obs, reward, terminated, truncated, info = env.step(action)
        assert np.isfinite(reward)
        assert all(np.all(np.isfinite(v)) for v in obs.values()), "a non-finite observation"
        if terminated or truncated:
            break
    env.close()
