"""The RL-ready walking configuration (biped_env.rl.make_walk_rl_env): Gymnasium's and SB3's
checks, the observation's layout, scales and key check, the 10 s limit at 5 ms, the start noise,
and the reward of WalkRLTask, under which walking beats every way of falling by a wide margin."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import biped_env  # noqa: F401  (registers the envs)
from benchmarks.rl.walk_rl import ConstantTorque, ForwardLunge
from biped_env.rl import (
    WALK_OBS_CLIP,
    WALK_RL_CONTROL_PERIOD,
    WALK_RL_KEYS,
    evaluate_walk,
    make_walk_rl_env,
    walk_flat_layout,
    walk_obs_scales,
    walk_rl_env_kwargs,
)
from biped_env.walking.rl_task import WalkRLTask
from biped_env.wrappers import RL_KEYS, FlattenObservation
from controllers import AFCCAController


def test_gymnasium_check_env_is_clean():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(make_walk_rl_env(), skip_render_check=True)
    # (Gymnasium's notice that a wrapped stack is not the raw env is no finding about the stack.)
    assert [str(w.message) for w in caught if "different from the unwrapped" not in str(w.message)] == []


def test_sb3_check_env_is_clean():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(make_walk_rl_env(), warn=True)
    assert [str(w.message) for w in caught] == []


def test_layout_actions_and_scaled_observation():
    env = make_walk_rl_env()
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert env.observation_space == gym.spaces.Box(-WALK_OBS_CLIP, WALK_OBS_CLIP, (46,), np.float64)
    layout = walk_flat_layout()
    assert list(layout) == list(WALK_RL_KEYS) and "accelerometer" not in layout
    assert layout["phase"] == slice(36, 37) and layout["ground_force"] == slice(43, 45)
    assert layout["speed_command"] == slice(45, 46)
    obs, _ = env.reset(seed=0)
    scale = walk_obs_scales()
    for _ in range(150):  # through the first touchdown (≈ 0.48 s = 96 steps)
        obs, _, terminated, _, info = env.step(np.zeros(4, np.float32))
        raw = env.unwrapped._observation()
        expect = np.clip(np.concatenate([np.ravel(raw[k]) for k in WALK_RL_KEYS]) / scale, -5, 5)
        np.testing.assert_allclose(obs, expect, rtol=1e-12, atol=0)
        if terminated:
            break
    np.testing.assert_allclose(info["joint_torque"], 0.0)
    assert env.unwrapped.dt == WALK_RL_CONTROL_PERIOD
    # Each key's scale is its measured 99th percentile: the orbit's θ reaches 0.79 rad, the
    # ground force at a touchdown reaches 70× its scale and is clipped.
    assert 0.5 < scale[layout["theta"]][0] < 1.0 and 100.0 < scale[layout["ground_force"]][0] < 1000.0
    assert np.all(scale[layout["stance"]] == 1.0)


def test_pinned_key_list_on_the_walking_env_warns():
    with pytest.warns(UserWarning, match="phase"):
        FlattenObservation(gym.make("Biped5Walk-v0"), keys=RL_KEYS)
    with pytest.warns(UserWarning, match="stance"):
        env = make_walk_rl_env(keys=RL_KEYS)
    assert env.observation_space.shape == (35,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FlattenObservation(gym.make("Biped5Walk-v0"), keys=WALK_RL_KEYS)
        FlattenObservation(gym.make("Biped5Walk-v0"), keys=["phase", "theta"])  # a deliberate choice


def test_ten_seconds_at_five_ms_and_seeds_differ():
    env = make_walk_rl_env()
    assert env.spec.max_episode_steps == 2000  # ⌈10 s / 5 ms⌉
    starts = [env.reset(seed=seed)[0] for seed in (0, 1, 0)]
    assert not np.array_equal(starts[0], starts[1])
    np.testing.assert_array_equal(starts[0], starts[2])
    theta0 = env.unwrapped.sim.start_qpos[2:7]
    env.reset(seed=1)
    offset = env.unwrapped.data.qpos[2:7] - theta0
    assert 0 < np.abs(offset).max() <= 0.01  # reset_noise_scale: uniform ±0.01 rad


def test_reward_keywords_go_into_the_rl_task():
    task = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs(fall_pitch=0.8)).unwrapped.task
    assert isinstance(task, WalkRLTask) and task.fall_pitch == 0.8
    with pytest.raises(ValueError, match="task="):
        walk_rl_env_kwargs(task=WalkRLTask(), fall_pitch=0.8)
    with pytest.raises(ValueError, match="velocity_sigma"):
        WalkRLTask(velocity_sigma=0.0)
    with pytest.raises(ValueError, match="gait_pitch"):
        WalkRLTask(gait_pitch=float("nan"))


def test_the_vector_env_pays_what_the_single_env_pays():
    kwargs = walk_rl_env_kwargs()
    single = gym.make("Biped5Walk-v0", **kwargs)
    envs = gym.make_vec("Biped5Walk-v0", num_envs=2, **walk_rl_env_kwargs())
    single.reset(seed=4)
    envs.reset(seed=4)
    for _ in range(200):
        _, r, terminated, _, info = single.step(np.full(4, 20.0))
        _, rv, _, _, infov = envs.step(np.full((2, 4), 20.0))
        np.testing.assert_allclose(rv[0], r, rtol=1e-14, atol=1e-14)
        for term in WalkRLTask.reward_terms:
            np.testing.assert_allclose(infov[term][0], info[term], rtol=1e-14, atol=1e-14)
        if terminated:
            assert info["reward_fall"] == -WalkRLTask().fall_penalty
            break
    assert terminated  # 20 N·m on every motor falls


# Margins (measured, docs/results/walk_rl.json): AFC-CA walking earns 3705 (1.85 per step); the
# best falling policy, the 0.4 rad lunge, 468 (1.01 per step). Asserted: ≥ 5× per episode,
# ≥ 1.5× and ≥ 0.5 more per step, against every policy that falls.
EPISODE_MARGIN = 5.0
STEP_RATIO = 1.5
STEP_GAP = 0.5


def test_walking_beats_every_way_of_falling():
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs())
    walking = evaluate_walk(AFCCAController.from_env(env), seed=0)
    assert not walking["fell"] and walking["steps"] == 2000 and walking["time_up_s"] == pytest.approx(10.0)
    assert walking["distance_m"] > 7.0
    falls = {
        "zero torque": ConstantTorque.from_env(env, level=0.0),
        "full torque +1": ConstantTorque.from_env(env, level=1.0),
        "full torque -1": ConstantTorque.from_env(env, level=-1.0),
        "lunge 0.6 rad": ForwardLunge.from_env(env, lean=0.6),
        "lunge 0.7 rad": ForwardLunge.from_env(env, lean=0.7),
    }
    for name, actor in falls.items():
        out = evaluate_walk(actor, seed=0)
        assert out["fell"], name
        assert out["terms"]["reward_fall"] == -WalkRLTask().fall_penalty, name
        assert walking["return"] >= EPISODE_MARGIN * max(out["return"], 1.0), (name, out["return"])
        assert walking["return_per_step"] >= STEP_RATIO * out["return_per_step"], name
        assert walking["return_per_step"] >= out["return_per_step"] + STEP_GAP, name
    # The lunges move forward before they fall: the velocity bell, not progress, pays.
    lunge = evaluate_walk(falls["lunge 0.6 rad"], seed=0)
    assert lunge["distance_m"] > 1.0
    pay = lunge["terms"]["reward_velocity"] / lunge["steps"]
    assert pay < 0.8 * walking["terms"]["reward_velocity"] / walking["steps"]
    # A lean small enough to keep walking (0.2 and 0.4 rad on the chatter-free contact) is not a
    # fall, but pays less than the gait.
    for lean in (0.2, 0.4):
        leaning = evaluate_walk(ForwardLunge.from_env(env, lean=lean), seed=0)
        assert not leaning["fell"] and leaning["return"] < 0.9 * walking["return"], lean


@pytest.mark.parametrize("env_id, seconds", [("Biped5AFC-v0", 2.0), ("Biped5Walk-v0", 10.0)])
def test_time_limit_is_in_simulated_seconds(env_id, seconds):
    assert gym.make(env_id).spec.max_episode_steps == round(seconds / 0.001)
    assert gym.make(env_id, control_period=0.01).spec.max_episode_steps == round(seconds / 0.01)
    assert gym.make_vec(env_id, num_envs=2, control_period=0.002).max_episode_steps == round(seconds / 0.002)
    env = gym.make(env_id, control_period=0.01, episode_duration=0.05, disturbance=None)
    env.reset(seed=0)
    n_act = env.action_space.shape[0]
    flags = [env.step(np.zeros(n_act))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True] and env.unwrapped.data.time == pytest.approx(0.05)
    assert gym.make(env_id, max_episode_steps=3).spec.max_episode_steps == 3  # gym.make's own shortens
    with pytest.raises(ValueError, match="episode_duration"):
        gym.make(env_id, episode_duration=-1.0)
