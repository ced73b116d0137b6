"""The default reward: holding the pose beats falling; the ATE is still −mean(reward_tracking)."""

import gymnasium as gym
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers the env)
from biped_env.pinned.vector import Biped5AFCVectorEnv
from biped_env.world.disturbances import PulseTrain
from controllers import AFCCAController, PDController


def _episode(policy, seed=0, **kwargs):
    """(return, steps, ATE from reward_tracking, ATE from tracking_error, infos) of one episode."""
    env = gym.make("Biped5AFC-v0", **kwargs)
    obs, _ = env.reset(seed=seed)
    total, track, errors, infos = 0.0, [], [], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(env, obs))
        total += reward
        track.append(info["reward_tracking"])
        errors.append(np.abs(info["tracking_error"]).mean())
        infos.append(info)
        assert reward == pytest.approx(info["reward_survive"] + info["reward_tracking"]
                                       + info["reward_ctrl"], abs=1e-14)
        if terminated or truncated:
            return total, len(track), -np.mean(track), np.mean(errors), infos


def _slam(env, obs):
    return np.full(5, 1e4, np.float32)  # full torque on every motor: falls at once


def _controller(cls, **kw):
    made = {}

    def policy(env, obs):
        if "c" not in made:
            made["c"] = cls.from_env(env, **kw)
            made["c"].reset()
        return made["c"](obs)
    return policy


def test_falling_at_once_scores_below_pd_and_afc():
    fall, fall_steps, *_ = _episode(_slam)
    pd, pd_steps, pd_ate, pd_err, _ = _episode(_controller(PDController))
    afc, afc_steps, afc_ate, afc_err, _ = _episode(_controller(AFCCAController, k_in=1.0))
    zero, zero_steps, *_ = _episode(lambda env, obs: np.zeros(5, np.float32))
    assert fall_steps < 20 and zero_steps < 2000 and pd_steps == afc_steps == 2000
    assert fall < zero < pd < afc  # holding pays, longer pays more, better tracking pays more
    # The ATE is −mean(reward_tracking), unchanged by the survival term.
    assert pd_ate == pytest.approx(pd_err, rel=1e-12) and afc_ate == pytest.approx(afc_err, rel=1e-12)
    assert pd == pytest.approx(2000 * 1.0 - 2000 * pd_ate, rel=1e-9)
    # The numbers the env's docstring and the README quote (Rewards section).
    assert pd == pytest.approx(1966, abs=1) and afc == pytest.approx(1981, abs=1)
    assert zero == pytest.approx(243, abs=1) and fall == pytest.approx(5, abs=0.5)


def test_fall_penalty_and_healthy_reward_kwargs():
    _, _, _, _, infos = _episode(_slam, healthy_reward=0.2, fall_penalty=7.0)
    assert [i["reward_survive"] for i in infos[:-1]] == [0.2] * (len(infos) - 1)
    assert infos[-1]["reward_survive"] == -7.0 and infos[-1]["termination_reason"] == "theta_limit"
    total, *_ = _episode(_slam, healthy_reward=0.0)
    assert total < 0  # the tracking-only reward of the first version: always negative
    for bad in (-1.0, np.nan):
        for name in ("healthy_reward", "fall_penalty"):
            with pytest.raises(ValueError, match=name):
                gym.make("Biped5AFC-v0", **{name: bad})
    with pytest.raises(TypeError, match="fall_penalty"):
        gym.make("Biped5AFC-v0", fall_penalty="big")


@pytest.mark.parametrize("backend", ["loop", "rollout"])
def test_batch_survival_term_matches_single_env(backend):
    """The fall step (theta_limit) and a MuJoCo-warning blow-up both get −fall_penalty, in the
    batch as in the single env; copies already ended get nothing."""
    envs = Biped5AFCVectorEnv(3, disturbance=[PulseTrain(50.0), PulseTrain(1e14), PulseTrain(50.0)],
                              fall_penalty=5.0, backend=backend, max_episode_steps=None)
    envs.reset(seed=0)
    actions = np.zeros((3, 5))
    actions[2] = 1e4
    seen = np.zeros(3, dtype=bool)
    for _ in range(30):
        _, reward, terminated, _, info = envs.step(actions)
        np.testing.assert_allclose(reward, info["reward_survive"] + info["reward_tracking"]
                                   + info["reward_ctrl"], atol=1e-14)
        fresh = terminated & ~seen
        np.testing.assert_array_equal(info["reward_survive"][fresh], -5.0)
        np.testing.assert_array_equal(info["reward_survive"][~terminated & ~seen], 1.0)
        seen |= terminated
        if seen[1] and seen[2]:
            break
    assert seen[1] and seen[2] and not seen[0]
