"""The RL-ready configuration and its torch-free evaluation (CI), and the PPO baseline's entry
point with a tiny budget where stable-baselines3 is installed (the ``rl`` extra)."""

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import biped_env  # noqa: F401  (registers the env)
from biped_env.rl import RL_ENV_KWARGS, FlatPolicyActor, evaluate, make_rl_env
from controllers import AFCCAController, PDController


def test_rl_env_spaces_and_checks():
    env = make_rl_env()
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (5,), np.float32)
    assert env.observation_space.shape == (35,)
    np.testing.assert_array_equal(env.get_wrapper_attr("scale"), 150.0)  # the rabbit motors, N·m
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for _ in range(20):  # the motors' 0.5 ms current loop settles
        _, _, _, _, info = env.step(np.ones(5, np.float32))
    np.testing.assert_allclose(info["joint_torque"], 150.0, rtol=1e-6)
    normalized = make_rl_env(normalize_obs=True)
    assert isinstance(normalized, gym.wrappers.NormalizeObservation)


def test_evaluate_reports_the_ate_and_the_disturbance_induced_error():
    env = gym.make("Biped5AFC-v0", **RL_ENV_KWARGS)
    hold = evaluate(AFCCAController.from_env(env, k_in=1.0, bandwidth=10.0), seed=0)
    assert not hold["fell"] and hold["steps"] == 2000 and hold["time_up_s"] == pytest.approx(2.0)
    assert 0 < hold["disturbance_induced_error_rad"] < hold["ate_rad"] < 0.1
    # An independent ATE: mean |θ̄ − θ| of the same episode.
    env.reset(seed=0)
    ctrl = AFCCAController.from_env(env, k_in=1.0, bandwidth=10.0)
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    errors = []
    for _ in range(2000):
        obs, _, _, _, info = env.step(ctrl(obs))
        errors.append(np.abs(info["tracking_error"]).mean())
    assert hold["ate_rad"] == pytest.approx(np.mean(errors), rel=1e-12)
    # With the disturbance off in both runs the two runs are the same: no induced error.
    calm = evaluate(PDController.from_env(env), seed=0, disturbance=None)
    assert calm["disturbance_induced_error_rad"] == 0.0
    # The paper's gains saturate 150 N·m motors and fall: evaluate says so.
    pd = evaluate(PDController.from_env(env), seed=0)
    assert pd["fell"] and pd["termination_reason"] == "theta_limit" and pd["return"] < hold["return"]


def test_flat_policy_actor_scales_and_clips():
    seen = []
    actor = FlatPolicyActor(lambda flat: (seen.append(flat), np.array([0.5, -2.0, 0, 1, 0.1]))[1],
                            np.full(5, 150.0))
    env = gym.make("Biped5AFC-v0", **RL_ENV_KWARGS)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(actor(obs), [75.0, -150.0, 0.0, 150.0, 15.0])
    flat = make_rl_env().observation(obs)
    np.testing.assert_array_equal(seen[0], flat)  # the same vector the RL stack gives


def test_ppo_baseline_with_a_tiny_budget(tmp_path):
    pytest.importorskip("stable_baselines3")
    from benchmarks.rl import baseline as rl

    out = rl.main(["--steps", "1024", "--wall", "120", "--n-envs", "1",
                   "--out", str(tmp_path / "rl.json"), "--model", str(tmp_path / "ppo")])
    saved = json.loads((tmp_path / "rl.json").read_text())
    assert saved["training"]["steps_done"] >= 1024 and saved["training"]["stopped_by"] == "steps"
    assert (tmp_path / "ppo.zip").exists() and (tmp_path / "ppo_vecnormalize.pkl").exists()
    assert set(saved["results"]) == {"PPO", "PD (λ = 30/s)", "AFC-CA (λ = 30/s, K_in = 1)",
                                     "AFC-CA (λ = 10/s, K_in = 1)"}
    assert out["results"]["PPO"]["steps"] >= 1
    from stable_baselines3 import PPO
    PPO.load(str(tmp_path / "ppo.zip"))  # the saved policy loads


def test_sb3_check_env_passes_without_warnings():
    pytest.importorskip("stable_baselines3")
    import warnings

    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(make_rl_env(), warn=True)
    assert [str(w.message) for w in caught] == []
    with warnings.catch_warnings(record=True) as caught:  # the raw env: what the wrappers fix
        warnings.simplefilter("always")
        sb3_check_env(gym.make("Biped5AFC-v0"), warn=True)
    messages = " ".join(str(w.message) for w in caught)
    assert "symmetric and normalized Box action space" in messages and "image" in messages
