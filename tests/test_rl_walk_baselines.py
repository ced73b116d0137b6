"""The walking RL baselines' parts (biped_env.rl: ResidualAction, RandomTorsoImpulse, the policy
actors; benchmarks.rl.walk_baselines): a zero residual is AFC-CA bit for bit, the correction is
bounded, the training pushes are seeded, and the trained policies load (where SB3 is installed;
CI has neither SB3 nor torch, so those tests skip)."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import biped_env  # noqa: F401  (registers the envs)
from biped_env.rl import (
    RESIDUAL_FRACTION,
    RandomTorsoImpulse,
    ResidualAction,
    ResidualPolicyActor,
    WalkPolicyActor,
    make_walk_residual_env,
    make_walk_rl_env,
    stack_observation,
    walk_rl_env_kwargs,
)
from controllers import AFCCAController

STEPS = 150  # 0.75 s at 5 ms: through the first touchdown


def _afc_trajectory(steps: int = STEPS, seed: int = 0) -> np.ndarray:
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs())
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    qpos = []
    for _ in range(steps):
        obs, *_ = env.step(ctrl(obs))
        qpos.append(env.unwrapped.data.qpos.copy())
    return np.array(qpos)


def test_zero_residual_is_afc_ca_bit_for_bit():
    env = make_walk_residual_env()
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert env.observation_space.shape == make_walk_rl_env().observation_space.shape
    env.reset(seed=0)
    qpos = []
    for _ in range(STEPS):
        _, _, _, _, info = env.step(np.zeros(4, np.float32))
        qpos.append(env.unwrapped.data.qpos.copy())
        assert np.array_equal(info["residual_torque"], np.zeros(4))
    assert np.array_equal(np.array(qpos), _afc_trajectory())


def test_the_correction_is_bounded_and_added_to_afc_ca():
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs())
    wrapped = ResidualAction(env, fraction=RESIDUAL_FRACTION)
    bound = RESIDUAL_FRACTION * np.asarray(env.unwrapped.plant.torque_limit, dtype=np.float64)
    np.testing.assert_array_equal(wrapped.bound, bound)
    obs, _ = wrapped.reset(seed=0)
    ctrl = AFCCAController.from_env(env)
    ctrl.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-3.0, 3.0, 4)  # beyond [−1, 1]: clipped to the bound
        base = ctrl(obs)
        obs, _, terminated, _, info = wrapped.step(a)
        np.testing.assert_array_equal(info["residual_torque"] + base, base + bound * np.clip(a, -1, 1))
        assert np.all(np.abs(info["residual_torque"]) <= bound + 1e-9)
        assert not terminated


def test_residual_errors_name_the_parameter():
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs())
    with pytest.raises(ValueError, match="fraction"):
        ResidualAction(env, fraction=0.0)
    with pytest.raises(ValueError, match="kind"):
        ResidualAction(env, base="nope")
    wrapped = ResidualAction(env)
    with pytest.raises(RuntimeError, match="reset"):
        wrapped.step(np.zeros(4))
    wrapped.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        wrapped.step(np.full(4, np.nan))
    with pytest.raises(ValueError, match="max_impulse"):
        RandomTorsoImpulse(-1.0)
    with pytest.raises(ValueError, match="steps"):
        RandomTorsoImpulse(10.0, steps=(-1,))


def test_random_pushes_are_seeded_and_bounded():
    env = make_walk_residual_env(disturbance=RandomTorsoImpulse(20.0, steps=(1, 2, 3)))

    def draw(seed: int) -> tuple[float, float, int]:
        env.reset(seed=seed)
        d = env.unwrapped.disturbance
        return d.impulse, d.phase, d.step

    draws = [draw(seed) for seed in range(8)]
    assert draw(3) == draws[3]  # one seed repeats
    assert len(set(draws)) == len(draws)  # seeds differ
    for impulse, phase, step in draws:
        assert -20.0 <= impulse <= 20.0 and 0.0 <= phase <= 1.0 and step in (1, 2, 3)


def test_policy_actors_see_the_training_stack_observation():
    stack = make_walk_rl_env()
    flat, _ = stack.reset(seed=0)
    raw, _ = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs()).reset(seed=0)
    np.testing.assert_array_equal(stack_observation(stack, raw), flat)
    seen = []
    actor = WalkPolicyActor(lambda o: seen.append(o) or np.full(4, 0.5), stack, np.full(4, 150.0))
    np.testing.assert_array_equal(actor(raw), np.full(4, 75.0))
    np.testing.assert_array_equal(seen[0], flat)
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs())
    obs, _ = env.reset(seed=0)
    alone = ResidualPolicyActor(AFCCAController.from_env(env), None, None, np.full(4, 30.0))
    nudged = ResidualPolicyActor(AFCCAController.from_env(env), lambda o: np.ones(4),
                                 make_walk_residual_env(), np.full(4, 30.0))
    alone.reset()
    nudged.reset()
    np.testing.assert_array_equal(nudged(obs), alone(obs) + 30.0)


RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def test_the_committed_policies_load_and_a_fresh_residual_is_afc_ca():
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("torch")
    from stable_baselines3.common.env_util import make_vec_env

    from benchmarks.rl.walk_baselines import _factory, build_model, load_predict

    models = {"ppo": RESULTS / "rl_walk_ppo", "residual": RESULTS / "rl_walk_residual"}
    for which, make in (("ppo", make_walk_rl_env), ("residual", make_walk_residual_env)):
        a = load_predict(models[which], residual=which == "residual")(make().reset(seed=0)[0])
        assert a.shape == (4,) and np.all(np.isfinite(a)), which
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs())
    obs, _ = env.reset(seed=0)
    for name in ("PPO", "AFC-CA + residual"):  # the evaluation's actors: Dict observation → N·m
        tau = _factory(name, models)(env)(obs)
        assert tau.shape == (4,) and np.all(np.isfinite(tau)), name
    # Untrained, the residual's deterministic action is exactly 0: the policy starts as AFC-CA.
    venv = make_vec_env(make_walk_residual_env, n_envs=1, seed=0)
    fresh = build_model("residual", venv, seed=0)
    obs = venv.reset()
    for _ in range(5):
        action = fresh.predict(obs, deterministic=True)[0]
        assert np.array_equal(action, np.zeros((1, 4), np.float32))
        obs, *_ = venv.step(action)


@pytest.mark.slow
def test_the_training_entry_points_save_loadable_policies(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("torch")
    from benchmarks.rl.walk_baselines import load_predict, main

    out = tmp_path / "rl_walk.json"
    for command, model in (("walk-ppo", tmp_path / "ppo"), ("walk-residual", tmp_path / "res")):
        res = main([command, "--steps", "512", "--wall", "120", "--n-envs", "1", "--out", str(out),
                    "--model", str(model)])
    assert set(res["training"]) == {"ppo", "residual"}
    assert res["training"]["ppo"]["steps_done"] >= 512 and res["training"]["residual"]["push_max_Ns"] == 20.0
    assert (tmp_path / "ppo.zip").exists() and (tmp_path / "res_vecnormalize.pkl").exists()
    a = load_predict(tmp_path / "ppo", residual=False)(make_walk_rl_env().reset(seed=0)[0])
    assert a.shape == (4,) and np.all(np.isfinite(a))
