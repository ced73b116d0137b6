"""RL baseline: PPO (stable-baselines3) on the RL-ready configuration, beside PD and AFC-CA.

Needs the optional extra: ``pip install ".[rl]"`` (stable-baselines3 and torch; not in CI).

Training: PPO with an MLP policy on :func:`biped_env.rl.make_rl_env` (the paper's step reference
and 50 N·m pulses on RABBIT-class motors of 150 N·m, actions in [−1, 1], 35 flat observations),
``--n-envs`` copies in a DummyVecEnv under SB3's ``VecNormalize`` (running observation and reward
scaling). The budget is fixed twice: ``--steps`` environment steps, and ``--wall`` seconds of
training, whichever comes first (the JSON says which one stopped it and how many steps were done).

Evaluation (:func:`biped_env.rl.evaluate`, deterministic policy, seed ``--seed``): one 2 s episode
with the disturbance and one without, for the trained policy and for PD and AFC-CA (the paper's
gains, λ = 30/s, and AFC-CA at λ = 10/s, which holds these motors), each on the same
configuration: return, whether it fell, ATE (rad, −mean reward_tracking) and the
disturbance-induced error (rad, mean |θ_dist − θ_undist|).

Writes ``--out`` (JSON: budget, training curve, results, seed, versions, machine) and saves the
policy (``<model>.zip``) and the normalisation statistics (``<model>_vecnormalize.pkl``).

Run::

    python -m benchmarks.rl                          # the committed run (see --steps/--wall)
    python -m benchmarks.rl --steps 4096 --wall 60 --out /tmp/rl.json --model /tmp/ppo

``python -m benchmarks.rl walk-ppo``, ``walk-residual`` and ``walk-eval`` run the walking baselines
(:mod:`benchmarks.rl.walk_baselines`).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import cli_parser
from benchmarks.rl.budget import budget_callback
from biped_env.experiments.provenance import machine, versions
from biped_env.rl import RL_ENV_KWARGS, FlatPolicyActor, evaluate, make_rl_env

DEFAULT_STEPS = 1_000_000
DEFAULT_WALL_S = 1500.0  # 25 min of training on this 2-core (shared) machine
DEFAULT_OUT = Path("docs/results/rl.json")
DEFAULT_MODEL = Path("docs/results/rl_ppo")
# PPO settings (SB3 defaults where not named): 1 kHz control with 2000-step episodes wants a long
# horizon (γ = 0.995: ≈ 200 steps, 0.2 s) and a small initial action spread (σ = e⁻¹ ≈ 0.37 of
# 150 N·m) so that the first policies do not fall at once.
PPO_SETTINGS: dict[str, Any] = {
    "n_steps": 1024, "batch_size": 256, "n_epochs": 10, "gamma": 0.995, "gae_lambda": 0.95,
    "learning_rate": 3e-4, "clip_range": 0.2, "ent_coef": 0.0,
    "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.0},
}


def baselines(seed: int) -> dict[str, dict[str, Any]]:
    """PD and AFC-CA on the RL-ready configuration (torch-free)."""
    import gymnasium as gym

    from controllers import AFCCAController, PDController

    env = gym.make("Biped5AFC-v0", **RL_ENV_KWARGS)
    actors = {
        "PD (λ = 30/s)": PDController.from_env(env),
        "AFC-CA (λ = 30/s, K_in = 1)": AFCCAController.from_env(env, k_in=1.0),
        "AFC-CA (λ = 10/s, K_in = 1)": AFCCAController.from_env(env, k_in=1.0, bandwidth=10.0),
    }
    env.close()
    return {name: evaluate(actor, seed=seed) for name, actor in actors.items()}


def train(steps: int, wall_s: float, n_envs: int, seed: int, model_path: Path) -> dict[str, Any]:
    """Train PPO within the budget; save it; return the training record and an actor."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)


    venv = make_vec_env(lambda: make_rl_env(), n_envs=n_envs, seed=seed)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=PPO_SETTINGS["gamma"])
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **PPO_SETTINGS)
    budget = budget_callback(wall_s)
    started = time.perf_counter()
    model.learn(total_timesteps=steps, callback=budget)
    wall = time.perf_counter() - started
    model_path.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(model_path))
    venv.save(f"{model_path}_vecnormalize.pkl")
    venv.training = False

    def predict(flat: np.ndarray) -> np.ndarray:
        obs = venv.normalize_obs(flat[None].astype(np.float32))
        return model.predict(obs, deterministic=True)[0][0]

    scale = make_rl_env().get_wrapper_attr("scale")
    record = {
        "steps_done": int(model.num_timesteps), "wall_s": round(wall, 1),
        "steps_per_s": round(model.num_timesteps / wall, 1), "stopped_by": budget.stopped_by,
        "curve": budget.curve, "model": f"{model_path}.zip",
        "vecnormalize": f"{model_path}_vecnormalize.pkl",
    }
    return {"record": record, "actor": FlatPolicyActor(predict, scale)}


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.rl",
                    "RL baseline: PPO (stable-baselines3, needs pip install \".[rl]\") on the RL-ready\n"
                    "configuration within a fixed budget of steps and wall time, then one deterministic 2 s\n"
                    "episode each of PPO, PD and AFC-CA. Writes the JSON and the policy.")
    ap.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="environment steps budget")
    ap.add_argument("--wall", type=float, default=DEFAULT_WALL_S, help="training wall-time budget, s")
    ap.add_argument("--n-envs", type=int, default=4, help="environment copies (DummyVecEnv)")
    ap.add_argument("--seed", type=int, default=0, help="seed of training and evaluation")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON result file")
    ap.add_argument("--model", type=Path, default=DEFAULT_MODEL, help="policy path (no suffix)")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    import sys

    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in ("walk-ppo", "walk-residual", "walk-eval"):  # the walking baselines
        from benchmarks.rl.walk_baselines import main as walk_main

        return walk_main(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.steps < 1 or args.wall <= 0 or args.n_envs < 1:
        parser.error("--steps, --wall and --n-envs must be positive")
    import stable_baselines3
    import torch

    trained = train(args.steps, args.wall, args.n_envs, args.seed, args.model)
    results = {"PPO": evaluate(trained["actor"], seed=args.seed)}
    results.update(baselines(args.seed))
    out = {
        "benchmark": "rl",
        "configuration": {"env_id": "Biped5AFC-v0", "env_kwargs": RL_ENV_KWARGS,
                          "wrappers": ["NormalizedAction", "FlattenObservation(keys=RL_KEYS)",
                                       "VecNormalize(obs, reward)"],
                          "torque_limit_Nm": [float(v) for v in make_rl_env().get_wrapper_attr("scale")]},
        "budget": {"steps": args.steps, "wall_s": args.wall, "n_envs": args.n_envs},
        "ppo": PPO_SETTINGS,
        "training": trained["record"],
        "results": results,
        "seed": args.seed,
        "versions": {**versions(), "stable_baselines3": stable_baselines3.__version__,
                     "torch": torch.__version__},
        "machine": machine(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2, ensure_ascii=False) + "\n")
    for name, r in results.items():
        print(f"{name:30s} return {r['return']:8.1f}  up {r['time_up_s']:.3f} s  ATE {r['ate_rad']:.4f} rad"
              f"  DIE {r['disturbance_induced_error_rad']:.4f} rad")
    print(f"trained {trained['record']['steps_done']} steps in {trained['record']['wall_s']} s "
          f"(stopped by {trained['record']['stopped_by']}); wrote {args.out}")
    return out


if __name__ == "__main__":
    main()
