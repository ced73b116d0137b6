"""The env items of the sweep-reliability audit: strings inside object arrays, steps before reset,
and the size of a pickled vector env (the model shared, not one copy per MjData)."""

from __future__ import annotations

import copy
import pickle

import gymnasium as gym
import numpy as np
import pytest

from biped_env.pinned.env import Biped5AFCEnv
from biped_env.pinned.vector import Biped5AFCVectorEnv
from biped_env.walking.env import Biped5WalkEnv
from biped_env.walking.vector import Biped5WalkVectorEnv

SINGLE = [(Biped5AFCEnv, 5), (Biped5WalkEnv, 4)]
VECTOR = [(Biped5AFCVectorEnv, 5, {}), (Biped5AFCVectorEnv, 5, {"backend": "rollout"}),
          (Biped5WalkVectorEnv, 4, {})]


@pytest.mark.parametrize("make, nu", SINGLE)
def test_an_object_array_holding_a_string_is_refused_like_the_list(make, nu) -> None:
    env = make()
    env.reset(seed=0)
    zeros = [0.0] * (nu - 1)
    for bad in (["5"] * nu, np.array(["5"] * nu, dtype=object), np.array(zeros + ["5"], dtype=object),
                np.array(zeros + [1j], dtype=object), np.array(zeros + [b"5"], dtype=object)):
        state = env.unwrapped.sim.datas[0].qpos.copy()
        with pytest.raises(ValueError, match="action must be real numbers"):
            env.step(bad)
        np.testing.assert_array_equal(env.unwrapped.sim.datas[0].qpos, state)  # nothing stepped
    env.step(np.array([1, 2.0, np.float32(3), True] + [0] * (nu - 4), dtype=object))  # real numbers are fine


@pytest.mark.parametrize("make, nu, kwargs", VECTOR)
def test_a_vector_env_refuses_an_object_array_with_a_string(make, nu, kwargs) -> None:
    env = make(2, **kwargs)
    env.reset(seed=0)
    bad = np.zeros((2, nu), dtype=object)
    bad[1, 2] = "5"
    with pytest.raises(ValueError, match="action must be real numbers"):
        env.step(bad)


@pytest.mark.parametrize("make, nu", SINGLE)
def test_the_raw_env_refuses_to_step_before_reset(make, nu) -> None:
    env = make()
    with pytest.raises(gym.error.ResetNeeded, match="before reset"):
        env.step(np.zeros(nu))
    env.reset(seed=0)
    env.step(np.zeros(nu))
    assert copy.deepcopy(env).step(np.zeros(nu)) is not None  # a copy of a reset env is reset too


@pytest.mark.parametrize("make, nu, kwargs", VECTOR)
def test_a_vector_env_refuses_to_step_before_reset_instead_of_resetting(make, nu, kwargs) -> None:
    env = make(3, **kwargs)
    with pytest.raises(gym.error.ResetNeeded, match=r"copies \[0, 1, 2\] were never reset"):
        env.step(np.zeros((3, nu)))
    env.reset(seed=0, options={"reset_mask": np.array([True, False, True])})
    with pytest.raises(gym.error.ResetNeeded, match=r"copies \[1\] were never reset"):
        env.step(np.zeros((3, nu)))
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.zeros((3, nu)))
    assert not terminated.any() and np.isfinite(reward).all()


@pytest.mark.parametrize("make, nu, kwargs", VECTOR)
def test_a_pickled_vector_env_shares_its_model_and_continues_bit_for_bit(make, nu, kwargs) -> None:
    sizes = {}
    for n in (1, 30):
        env = make(n, **kwargs)
        env.reset(seed=3)
        sizes[n] = len(pickle.dumps(env))
    assert (sizes[30] - sizes[1]) / 29 <= 200_000  # bytes per copy (was ≈ 5 MB: the model in each MjData)
    env = make(4, **kwargs)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    actions = [rng.normal(0, 20, (4, nu)) for _ in range(30)]
    for a in actions[:10]:
        env.step(a)
    clone = pickle.loads(pickle.dumps(env))
    for a in actions[10:]:
        mine, theirs = env.step(a), clone.step(a)
        for key in mine[0]:
            np.testing.assert_array_equal(mine[0][key], theirs[0][key])
        np.testing.assert_array_equal(mine[1], theirs[1])
