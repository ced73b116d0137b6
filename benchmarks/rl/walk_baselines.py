"""RL baselines on the walking env: PPO from scratch and a residual policy over AFC-CA, beside the
classical controllers on the same episodes.

Needs the optional extra: ``pip install ".[rl]"`` (stable-baselines3 and torch; not in CI).

* ``walk-ppo``: PPO (MLP 64×64) on :func:`biped_env.rl.make_walk_rl_env` (5 ms control, 10 s
  episodes of 2,000 steps, start noise ±0.01, WalkRLTask, actions in [−1, 1] = ±150 N·m, 46
  scaled observations), ``--n-envs`` copies in a DummyVecEnv under SB3's ``VecNormalize``
  (running observation and reward scaling), ``torch.set_num_threads(1)``.
* ``walk-residual``: PPO on :func:`biped_env.rl.make_walk_residual_env`: the policy's action adds
  at most ±20 % of the motor limit (±30 N·m) to AFC-CA's torques; the mean action's last layer
  starts at zero, so the untrained policy is AFC-CA; every training episode has one random torso
  push (:class:`biped_env.rl.RandomTorsoImpulse`: ±``--push-max`` N·s at a random phase of steps
  1–6, drawn from the env's seeded generator).

Both stop at ``--steps`` environment steps or ``--wall`` seconds of training, whichever comes
first; the learning curve (mean return and length of the training episodes of each rollout) and
the budget go into ``--out`` (``training.ppo`` / ``training.residual``); the policy is saved to
``--model``.zip with its ``VecNormalize`` statistics (``--model``_vecnormalize.pkl).

* ``walk-eval``: loads the saved policies and runs them beside AFC-CA, PD and CT on the same
  episodes of the RL-ready configuration: seeds 0–4 of start noise, 10 s each (return under
  WalkRLTask, time up, distance, the speed error |mean speed − v*| against the gait's speed v*,
  the walking benchmark's cost of transport ``benchmarks.walk.experiment.walk_once``), and the
  walking benchmark's push grid (``benchmarks.walk.experiment``: forward and backward torso
  impulses of 4, 8, … 40 N·s over 20 ms at 25, 50 and 75 % of step 2, scanned from below with
  ``scan_outcomes``, 3 s of walking after the push) on the RL-ready configuration from seed 0.
  Writes ``table`` and ``pushes`` into ``--out`` (keeps ``training``) and the learning curves
  beside it (``rl_walk.png``).

Run::

    python -m benchmarks.rl walk-ppo                  # the committed run (see --steps/--wall)
    python -m benchmarks.rl walk-residual
    python -m benchmarks.rl walk-eval
    python -m benchmarks.rl walk-ppo --steps 4096 --wall 60 --out /tmp/rl_walk.json --model /tmp/ppo
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.rl.budget import budget_callback
from biped_env.experiments.provenance import machine, versions
from biped_env.rl import (
    RESIDUAL_FRACTION,
    WALK_RL_CONTROL_PERIOD,
    WALK_RL_RESET_NOISE,
    RandomTorsoImpulse,
    ResidualPolicyActor,
    WalkPolicyActor,
    evaluate_walk,
    make_walk_residual_env,
    make_walk_rl_env,
    walk_rl_env_kwargs,
)

COMMANDS = ("walk-ppo", "walk-residual", "walk-eval")
DEFAULT_OUT = Path("docs/results/rl_walk.json")
DEFAULT_MODELS = {"ppo": Path("docs/results/rl_walk_ppo"), "residual": Path("docs/results/rl_walk_residual")}
# Training budgets on this 2-core machine shared with other work (wall seconds of training).
DEFAULT_BUDGETS = {"ppo": (2_000_000, 2100.0), "residual": (1_000_000, 1500.0)}
DEFAULT_PUSH_MAX = 20.0  # N·s: the training pushes' bound (AFC-CA falls to forward pushes of 4-12 N·s)
EVAL_SEEDS = 5
# PPO settings (SB3 defaults where not named). At 5 ms, γ = 0.99 looks 100 steps = 0.5 s ahead (one
# gait step); 4 × 512 steps per rollout; 5 epochs of minibatches of 512 keep the update's cost
# below the env's on one core.
PPO_SETTINGS: dict[str, Any] = {
    "n_steps": 512, "batch_size": 512, "n_epochs": 5, "gamma": 0.99, "gae_lambda": 0.95,
    "learning_rate": 3e-4, "clip_range": 0.2, "ent_coef": 0.0,
    "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.0},
}
# The residual: a smaller step and exploration (σ = e^−1.5 ≈ 0.22 of ±30 N·m ≈ 6.7 N·m) so that the
# first rollouts still walk; the mean action's layer starts at zero (the untrained policy is AFC-CA).
RESIDUAL_SETTINGS: dict[str, Any] = {
    **PPO_SETTINGS, "learning_rate": 1e-4,
    "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.5},
}


def _env_factory(which: str, push_max: float) -> Callable[[], Any]:
    if which == "ppo":
        return make_walk_rl_env
    return lambda: make_walk_residual_env(disturbance=RandomTorsoImpulse(push_max))


def build_model(which: str, venv: Any, seed: int) -> Any:
    """The untrained PPO model of ``which`` on ``venv``; for the residual, the mean action's last
    layer is zeroed, so the untrained policy's deterministic action is exactly 0 (AFC-CA alone)."""
    import torch
    from stable_baselines3 import PPO

    settings = PPO_SETTINGS if which == "ppo" else RESIDUAL_SETTINGS
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **settings)
    if which == "residual":
        with torch.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
    return model


def train(which: str, steps: int, wall_s: float, n_envs: int, seed: int, model_path: Path,
          push_max: float = DEFAULT_PUSH_MAX, log: Path | None = None) -> dict[str, Any]:
    """Train PPO (``which`` = "ppo") or the residual ("residual") within the budget; save the policy
    and its VecNormalize statistics; return the training record."""
    import torch
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    settings = PPO_SETTINGS if which == "ppo" else RESIDUAL_SETTINGS

    def time_up(lengths: list[int]) -> dict[str, Any]:
        return {"mean_time_up_s": float(np.mean(lengths)) * WALK_RL_CONTROL_PERIOD,
                "full_episodes": int(sum(n >= 2000 for n in lengths))}


    venv = make_vec_env(_env_factory(which, push_max), n_envs=n_envs, seed=seed)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=settings["gamma"])
    model = build_model(which, venv, seed)
    budget = budget_callback(wall_s, summarize=time_up, log=log)
    started = time.perf_counter()
    model.learn(total_timesteps=steps, callback=budget)
    wall = time.perf_counter() - started
    model_path.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(model_path))
    venv.save(f"{model_path}_vecnormalize.pkl")
    return {
        "budget": {"steps": steps, "wall_s": wall_s, "n_envs": n_envs, "vec_env": "DummyVecEnv",
                   "torch_threads": 1, "cores": "2, shared with other work"},
        "settings": settings, "seed": seed,
        "push_max_Ns": None if which == "ppo" else push_max,
        "residual_fraction": None if which == "ppo" else RESIDUAL_FRACTION,
        "steps_done": int(model.num_timesteps), "wall_s": round(wall, 1),
        "steps_per_s": round(model.num_timesteps / wall, 1), "stopped_by": budget.stopped_by,
        "curve": budget.curve, "model": f"{model_path}.zip", "vecnormalize": f"{model_path}_vecnormalize.pkl",
    }


def load_predict(model_path: Path, residual: bool) -> Callable[[np.ndarray], np.ndarray]:
    """The saved policy as flat observation → deterministic action, through its saved
    VecNormalize statistics (frozen)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(1)
    make = make_walk_residual_env if residual else make_walk_rl_env
    norm = VecNormalize.load(f"{model_path}_vecnormalize.pkl", DummyVecEnv([make]))
    norm.training, norm.norm_reward = False, False
    model = PPO.load(f"{model_path}.zip", device="cpu")

    def predict(flat: np.ndarray) -> np.ndarray:
        return model.predict(norm.normalize_obs(flat[None].astype(np.float32)), deterministic=True)[0][0]

    return predict


ROWS = ("AFC-CA", "PD", "CT", "PPO", "AFC-CA + residual")


def _rows(models: dict[str, Path]) -> list[str]:
    """The rows to evaluate: the classical controllers, and each policy that has been saved."""
    saved = {"PPO": models["ppo"], "AFC-CA + residual": models["residual"]}
    return [name for name in ROWS if name not in saved or Path(f"{saved[name]}.zip").exists()]


def _factory(name: str, models: dict[str, Path]) -> Callable[[Any], Any]:
    """Row name → factory env → actor (Dict observation → N·m)."""
    from controllers import AFCCAController, ComputedTorqueController, PDController

    classical = {"AFC-CA": AFCCAController.from_env, "PD": PDController.from_env,
                 "CT": ComputedTorqueController.from_env}
    if name in classical:
        return classical[name]
    if name == "PPO":
        from biped_env.wrappers import NormalizedAction

        stack, predict = make_walk_rl_env(), load_predict(models["ppo"], residual=False)
        env = stack
        while not isinstance(env, NormalizedAction):  # its scale (N·m per unit), not ScaleObservation's
            env = env.env
        scale = env.scale
        return lambda env: WalkPolicyActor(predict, stack, scale)
    rstack, rpredict = make_walk_residual_env(), load_predict(models["residual"], residual=True)
    bound = rstack.get_wrapper_attr("bound")
    return lambda env: ResidualPolicyActor(AFCCAController.from_env(env), rpredict, rstack, bound)


def _push_setup(push_grid: list[float] | None, lookahead: int | None) -> dict[str, Any]:
    from benchmarks.walk.experiment import (
        PUSH_AFTER,
        PUSH_DURATION,
        PUSH_GRID,
        PUSH_LOOKAHEAD,
        PUSH_MAX,
        PUSH_PHASES,
        PUSH_STEP,
        _grid,
    )
    from biped_env.world.gait import load_gait

    return {"impulses_Ns": _grid(PUSH_GRID, PUSH_MAX) if push_grid is None else list(push_grid),
            "lookahead": PUSH_LOOKAHEAD if lookahead is None else lookahead, "phases": list(PUSH_PHASES),
            "step": PUSH_STEP, "duration_s": PUSH_DURATION, "after_s": PUSH_AFTER,
            # as benchmarks.walk: the push lands ≈ 1 s in, then PUSH_AFTER s and one step follow
            "horizon_s": 1.0 + PUSH_AFTER + load_gait().step_duration, "seed": 0,
            "configuration": "the RL-ready walking configuration (5 ms, start noise ±0.01)"}


def _evaluate_row(name: str, models: dict[str, Path], seeds: int, grid: dict[str, Any]) -> dict[str, Any]:
    """One row: ``seeds`` episodes of 10 s, and (if it walked once) the push scans from seed 0."""
    from benchmarks.walk.experiment import _outcome, scan_outcomes, walk_once
    from biped_env.world.disturbances import TorsoImpulse
    from biped_env.world.gait import load_gait

    t0 = time.perf_counter()
    factory = _factory(name, models)
    target = load_gait().speed
    kwargs = walk_rl_env_kwargs()
    episodes = []
    for seed in range(seeds):
        r = evaluate_walk(_Built(factory), seed=seed)
        w = walk_once(factory, 10.0, env_kwargs=kwargs, seed=seed)
        speed = w["mean_speed_mps"]
        episodes.append({"seed": seed, "return": r["return"], "return_per_step": r["return_per_step"],
                         "fell": r["fell"], "time_up_s": r["time_up_s"], "distance_m": r["distance_m"],
                         "mean_speed_mps": speed, "speed_error_mps": abs(speed - target),
                         "cost_of_transport": w["cost_of_transport"], "steps_walked": w["steps"]})
    cots = [e["cost_of_transport"] for e in episodes
            if e["cost_of_transport"] is not None and not e["fell"]]
    row = {"episodes": episodes, "walked_10s": sum(not e["fell"] for e in episodes),
           "mean_return": float(np.mean([e["return"] for e in episodes])),
           "mean_time_up_s": float(np.mean([e["time_up_s"] for e in episodes])),
           "mean_distance_m": float(np.mean([e["distance_m"] for e in episodes])),
           "mean_speed_error_mps": float(np.mean([e["speed_error_mps"] for e in episodes])),
           "mean_cost_of_transport": float(np.mean(cots)) if cots else None}
    scans = {}
    if row["walked_10s"] > 0:
        for phase in grid["phases"]:
            for sign, direction in ((1.0, "forward"), (-1.0, "backward")):
                def pushed(j: float, phase=phase, sign=sign) -> dict[str, Any]:
                    push = TorsoImpulse(impulse=sign * j, duration=grid["duration_s"], phase=phase,
                                        step=grid["step"])
                    return _outcome(factory, {**kwargs, "disturbance": push}, grid["horizon_s"])

                scan = scan_outcomes(pushed, grid["impulses_Ns"], grid["lookahead"])
                scan.pop("details")
                scans[f"{direction}@{phase:g}"] = scan
    print(f"{name}: walked {row['walked_10s']}/{seeds}, return {row['mean_return']:.1f}, "
          f"pushes {[(k, v['value'], v['marks']) for k, v in scans.items()]} "
          f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return {"row": row, "pushes": scans}


def evaluate(models: dict[str, Path], seeds: int = EVAL_SEEDS, push_grid: list[float] | None = None,
             lookahead: int | None = None, workers: int = 1, rows: tuple[str, ...] = ROWS) -> dict[str, Any]:
    """Every row of ``rows`` on the same episodes (``seeds`` seeds of 10 s; the push scans from seed
    0), the rows spread over ``workers`` processes."""
    from concurrent.futures import ProcessPoolExecutor

    from biped_env.world.gait import load_gait

    grid = _push_setup(push_grid, lookahead)
    names = [name for name in _rows(models) if name in rows]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            done = list(pool.map(_evaluate_row, names, [models] * len(names), [seeds] * len(names),
                                 [grid] * len(names)))
    else:
        done = [_evaluate_row(name, models, seeds, grid) for name in names]
    return {"table": {n: d["row"] for n, d in zip(names, done, strict=True)},
            "pushes": {n: d["pushes"] for n, d in zip(names, done, strict=True)},
            "episodes": {"seeds": list(range(seeds)), "seconds": 10.0,
                         "control_period_s": WALK_RL_CONTROL_PERIOD, "reset_noise_scale": WALK_RL_RESET_NOISE,
                         "task": "WalkRLTask", "target_speed_mps": load_gait().speed},
            "push_grid": grid}


class _Built:
    """An actor built lazily from a factory on the env :func:`evaluate_walk` makes (on its first call)."""

    def __init__(self, factory: Callable[[Any], Any]) -> None:
        import gymnasium as gym

        self.actor = factory(gym.make("Biped5Walk-v0", **walk_rl_env_kwargs()))

    def reset(self) -> None:
        self.actor.reset()

    def __call__(self, obs: Any) -> Any:
        return self.actor(obs)


def plot_curves(out: dict[str, Any], path: Path) -> None:
    """The learning curves (mean return and time up of each rollout's training episodes against the
    steps) of the trainings in ``out``, written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_r, ax_t) = plt.subplots(1, 2, figsize=(10, 3.6))
    for which, label in (("ppo", "PPO"), ("residual", "AFC-CA + residual")):
        curve = out.get("training", {}).get(which, {}).get("curve", [])
        if curve:
            steps = np.array([c["steps"] for c in curve])
            weights = np.array([c["episodes"] for c in curve], dtype=float)
            for ax, key in ((ax_r, "mean_return"), (ax_t, "mean_time_up_s")):
                y = np.array([c[key] for c in curve])
                line, = ax.plot(steps, y, alpha=0.3, lw=0.8)
                # the mean over the episodes of the last 10 rollouts
                k = np.ones(min(10, len(y)))
                smooth = np.convolve(y * weights, k, "valid") / np.convolve(weights, k, "valid")
                ax.plot(steps[len(k) - 1:], smooth, color=line.get_color(), lw=2, label=label)
    ax_r.set(xlabel="environment steps", ylabel="mean training return (WalkRLTask)")
    ax_t.set(xlabel="environment steps", ylabel="mean time up [s] (10 s = walked)", ylim=(0, 10.5))
    ax_r.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _read(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text()) if path.exists() else {}


def _write(path: Path, out: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1, ensure_ascii=False) + "\n")


def _versions() -> dict[str, Any]:
    out = dict(versions())
    try:
        import stable_baselines3
        import torch

        out.update({"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__})
    except ImportError:
        pass
    return out


def build_parser() -> argparse.ArgumentParser:
    from benchmarks.common import cli_parser

    ap = cli_parser("python -m benchmarks.rl",
                    "RL baselines on Biped5Walk-v0 (stable-baselines3, needs pip install \".[rl]\"):\n"
                    "walk-ppo trains PPO on the RL-ready walking configuration, walk-residual a residual\n"
                    "policy over AFC-CA under random pushes, each within a budget of steps and wall time;\n"
                    "walk-eval runs both beside AFC-CA, PD and CT on the same seeds and the walking\n"
                    "benchmark's push grid.")
    ap.add_argument("command", choices=COMMANDS, help="what to run (no default: one of the three)")
    ap.add_argument("--steps", type=int, default=None,
                    help="environment steps budget (default: 2000000 for walk-ppo, 1000000 for "
                         "walk-residual)")
    ap.add_argument("--wall", type=float, default=None,
                    help="training wall-time budget, s (default: 2100 for walk-ppo, 1500 for "
                         "walk-residual)")
    ap.add_argument("--n-envs", type=int, default=4, help="environment copies (DummyVecEnv) (default: 4)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the training (default: 0)")
    ap.add_argument("--push-max", type=float, default=DEFAULT_PUSH_MAX,
                    help="walk-residual: the training pushes' bound, N·s (default: 20)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON result file (default: %(default)s)")
    ap.add_argument("--model", type=Path, default=None,
                    help="walk-ppo, walk-residual: policy path without suffix (default: "
                         "docs/results/rl_walk_ppo or docs/results/rl_walk_residual)")
    ap.add_argument("--ppo-model", type=Path, default=DEFAULT_MODELS["ppo"],
                    help="walk-eval: the PPO policy (default: %(default)s)")
    ap.add_argument("--residual-model", type=Path, default=DEFAULT_MODELS["residual"],
                    help="walk-eval: the residual policy (default: %(default)s)")
    ap.add_argument("--log", type=Path, default=None,
                    help="training: append each rollout's curve point to this file (default: none)")
    ap.add_argument("--workers", type=int, default=2,
                    help="walk-eval: processes the rows are spread over (default: 2)")
    ap.add_argument("--rows", default="",
                    help="walk-eval: comma-separated rows to (re)run, merged into --out's table, of "
                         f"{', '.join(ROWS)} (default: all)")
    ap.add_argument("--quick", action="store_true",
                    help="walk-eval: 1 seed and a 20 N·s push grid, for tests (default: off)")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.n_envs < 1 or (args.steps is not None and args.steps < 1) or (args.wall is not None
                                                                           and args.wall <= 0):
        parser.error("--steps, --wall and --n-envs must be positive")
    if not args.push_max > 0 or args.workers < 1:
        parser.error("--push-max and --workers must be positive")
    header = {"benchmark": "rl_walk", "env_id": "Biped5Walk-v0",
              "configuration": {"control_period_s": WALK_RL_CONTROL_PERIOD,
                                "reset_noise_scale": WALK_RL_RESET_NOISE, "task": "WalkRLTask",
                                "episode_s": 10.0, "residual_fraction": RESIDUAL_FRACTION},
              "versions": _versions(), "machine": machine()}
    if args.command in ("walk-ppo", "walk-residual"):
        which = "ppo" if args.command == "walk-ppo" else "residual"
        steps, wall = DEFAULT_BUDGETS[which]
        record = train(which, args.steps or steps, args.wall or wall, args.n_envs, args.seed,
                       args.model or DEFAULT_MODELS[which], args.push_max, args.log)
        record.update({"versions": _versions(), "machine": machine()})
        out = {**_read(args.out), **header}  # read after the training: the other one may have written
        out.setdefault("training", {})[which] = record
        _write(args.out, out)
        last = record["curve"][-1] if record["curve"] else {}
        print(f"{which}: {record['steps_done']} steps in {record['wall_s']} s "
              f"(stopped by {record['stopped_by']}); "
              f"last rollout: return {last.get('mean_return')}, up {last.get('mean_time_up_s')} s")
        return out
    started = time.perf_counter()
    quick = {"seeds": 1, "push_grid": [20.0], "lookahead": 0} if args.quick else {}
    models = {"ppo": args.ppo_model, "residual": args.residual_model}
    rows = tuple(name.strip() for name in args.rows.split(",")) if args.rows else ROWS
    unknown = [name for name in rows if name not in ROWS]
    if unknown:
        parser.error(f"--rows: unknown {unknown}, choose from {', '.join(ROWS)}")
    got = evaluate(models, workers=args.workers, rows=rows, **quick)
    out = {**_read(args.out), **header}  # read after the evaluation: a training may have written
    if args.rows:  # merge into the rows evaluated before, on the same episodes and grid
        for key in ("table", "pushes"):
            merged = {**out.get(key, {}), **got[key]}
            got[key] = {name: merged[name] for name in ROWS if name in merged}
    out.update(got)
    runs = out.get("evaluation", {}).get("runs", []) if args.rows else []
    runs.append({"rows": list(got["table"]) if not args.rows else list(rows), "workers": args.workers,
                 "wall_s": round(time.perf_counter() - started, 1),
                 "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None})
    out["evaluation"] = {"wall_s": round(sum(r["wall_s"] for r in runs), 1), "runs": runs,
                         "quick": args.quick, "versions": _versions(), "machine": machine()}
    _write(args.out, out)
    if not args.quick:
        plot_curves(out, args.out.with_suffix(".png"))
    return out


if __name__ == "__main__":
    main()
