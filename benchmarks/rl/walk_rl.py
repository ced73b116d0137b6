"""The RL-ready walking configuration, measured: control rates, start noise, observation scales,
and the returns of walking against every way of falling.

* **Rates.** AFC-CA, PD and CT (``from_env`` defaults) walking ``Biped5Walk-v0`` for 10 s of
  simulated time at control periods of 1, 2, 5 and 10 ms (seed 0, no start noise).
* **Start noise.** The three at the RL-ready 5 ms from seeds 0–19, ``reset_noise_scale`` 0.01 and
  0.02 (rad on the joint angles, rad/s on the rates).
* **Observation scales.** AFC-CA on the RL-ready configuration (``biped_env.rl.walk_rl_env_kwargs``),
  seeds 0–4: per observation key, max |x|, the 99th percentile of |x| (the scale
  ``biped_env.rl.make_walk_rl_env`` divides by) and the rms, and the share of entries the ±5 clip
  cuts. Written also to ``biped_env/walking/rl_obs_scales.json`` (the package's copy).
* **Returns.** Per episode and per step, under the RL task (``WalkRLTask``) and the default
  ``WalkTask``, at 5 ms: AFC-CA, PD, CT walking; zero torque; full torque (+1 and −1 on every
  motor); :class:`ForwardLunge` (AFC-CA tracking the gait with the torso's reference leaned
  forward by 0.2, 0.4, 0.6, 0.7 rad: on the contact with switches (``foot_pad="switch"``, the
  default) leans of 0.2 and 0.4 rad walk; 0.6 and 0.7 rad fall forward, as a PPO policy
  trained on the default reward learned to do); and over seeds 0–4 of start noise, walking's margin
  over the best of the falling policies, per episode and per step.

    python -m benchmarks.rl.walk_rl
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import biped_env  # noqa: F401  (registers the envs)
from benchmarks.common import cli_parser
from biped_env.experiments.provenance import machine, versions
from biped_env.rl import WALK_OBS_CLIP, WALK_RL_KEYS, evaluate_walk, walk_rl_env_kwargs
from biped_env.walking.core import WALK_OBS_LAYOUT
from biped_env.walking.task import WalkTask
from controllers import AFCCAController, ComputedTorqueController, PDController

DEFAULT_OUT = Path("docs/results/walk_rl.json")
SCALES_OUT = Path(__file__).resolve().parents[2] / "biped_env" / "walking" / "rl_obs_scales.json"
CONTROLLERS = {"AFC-CA": AFCCAController, "PD": PDController, "CT": ComputedTorqueController}
PERIODS = (0.001, 0.002, 0.005, 0.01)  # s
NOISES = (0.01, 0.02)  # rad, rad/s
NOISE_SEEDS = 20
SCALE_SEEDS = 5
LEANS = (0.2, 0.4, 0.6, 0.7)  # rad
FALLING_LEANS = (0.6, 0.7)  # rad: the lunges that fall (0.4 rad walks the 10 s at 1.16 m/s)


class ConstantTorque:
    """The same action every step: ``level`` · torque_limit on every motor (N·m; level in [−1, 1])."""

    def __init__(self, env: gym.Env, level: float) -> None:
        self.torque = float(level) * np.asarray(env.unwrapped.plant.torque_limit, dtype=np.float64)

    @classmethod
    def from_env(cls, env: gym.Env, level: float = 0.0) -> ConstantTorque:
        return cls(env, level)

    def reset(self) -> None:
        """Stateless."""

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.broadcast_to(self.torque, (*np.shape(obs["theta"])[:-1], len(self.torque))).copy()


class ForwardLunge:
    """A forward lunge: AFC-CA tracking the gait's reference with the torso's angle θ̄3 leaned
    forward by ``lean`` rad (θ3 > 0 leans the torso towards +x, the walking direction). The robot
    speeds up as it pitches over; a large lean falls forward (torso pitch or hip height)."""

    def __init__(self, inner: Any, lean: float) -> None:
        self.inner, self.lean = inner, float(lean)

    @classmethod
    def from_env(cls, env: gym.Env, lean: float = 0.7) -> ForwardLunge:
        return cls(AFCCAController.from_env(env), lean)

    def reset(self) -> None:
        self.inner.reset()

    def __call__(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        ref = np.array(obs["theta_ref"], dtype=np.float64)
        ref[..., 2] += self.lean
        return self.inner({**obs, "theta_ref": ref})


def _run(env: gym.Env, actor: Any, seed: int) -> dict[str, Any]:
    obs, _ = env.reset(seed=seed)
    actor.reset()
    x0 = float(env.unwrapped.data.qpos[0])
    while True:
        obs, _, terminated, truncated, info = env.step(actor(obs))
        if terminated or truncated:
            break
    return {"time_up_s": float(info["time"]), "fell": bool(terminated),
            "distance_m": float(env.unwrapped.data.qpos[0]) - x0,
            "termination_reason": info["termination_reason"], "steps_walked": int(info["step_count"])}


def rates() -> list[dict[str, Any]]:
    """Each controller at each control period, 10 s, seed 0, no start noise."""
    rows = []
    for period in PERIODS:
        for name, cls in CONTROLLERS.items():
            env = gym.make("Biped5Walk-v0", control_period=period)
            rows.append({"controller": name, "control_period_s": period,
                         "episode_steps": env.spec.max_episode_steps, **_run(env, cls.from_env(env), 0)})
    return rows


def noise() -> list[dict[str, Any]]:
    """Each controller at 5 ms from NOISE_SEEDS seeds of start noise."""
    rows = []
    for scale in NOISES:
        for name, cls in CONTROLLERS.items():
            env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs(reset_noise_scale=scale))
            ctrl = cls.from_env(env)
            runs = [_run(env, ctrl, seed) for seed in range(NOISE_SEEDS)]
            rows.append({"controller": name, "reset_noise_scale": scale, "seeds": NOISE_SEEDS,
                         "walked_10s": sum(not r["fell"] for r in runs),
                         "fell_seeds": [seed for seed, r in enumerate(runs) if r["fell"]]})
    return rows


def scales() -> dict[str, Any]:
    """Per key over AFC-CA's walks: max |x|, p99 |x| (the scale), rms, share beyond the clip."""
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs())
    ctrl = AFCCAController.from_env(env)
    trace: dict[str, list[np.ndarray]] = {key: [] for key in WALK_OBS_LAYOUT}
    fell = 0
    for seed in range(SCALE_SEEDS):
        obs, _ = env.reset(seed=seed)
        ctrl.reset()
        while True:
            obs, _, terminated, truncated, _ = env.step(ctrl(obs))
            for key in WALK_OBS_LAYOUT:
                trace[key].append(np.ravel(obs[key]))
            if terminated or truncated:
                fell += bool(terminated)
                break
    keys = {}
    for key, (_, unit) in WALK_OBS_LAYOUT.items():
        x = np.abs(np.array(trace[key]))
        p99 = float(np.percentile(x, 99))
        scale = p99 if p99 > 0 else 1.0
        keys[key] = {"unit": unit, "max_abs": float(x.max()), "p99_abs": p99,
                     "rms": float(np.sqrt(np.mean(x**2))), "scale": scale,
                     "max_over_scale": float(x.max() / scale),
                     "clipped_share": float(np.mean(x > WALK_OBS_CLIP * scale)),
                     "in_rl_keys": key in WALK_RL_KEYS}
    return {"seeds": SCALE_SEEDS, "samples": len(trace["theta"]), "fell": fell, "clip": WALK_OBS_CLIP,
            "keys": keys}


def returns() -> list[dict[str, Any]]:
    """Every policy's return per episode and per step, under WalkRLTask and WalkTask, seed 0."""
    policies: dict[str, tuple[Any, dict[str, Any]]] = {
        **{name: (cls, {}) for name, cls in CONTROLLERS.items()},
        "zero torque": (ConstantTorque, {"level": 0.0}),
        "full torque +1": (ConstantTorque, {"level": 1.0}),
        "full torque −1": (ConstantTorque, {"level": -1.0}),
        **{f"forward lunge {lean} rad": (ForwardLunge, {"lean": lean}) for lean in LEANS},
    }
    rows = []
    for name, (cls, params) in policies.items():
        for task_name, task in (("WalkRLTask", None), ("WalkTask", WalkTask())):
            overrides = {} if task is None else {"task": task}
            env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs(**overrides))
            out = evaluate_walk(cls.from_env(env, **params), seed=0, **overrides)
            rows.append({"policy": name, "task": task_name, **out})
    return rows


MARGIN_SEEDS = 5


def margins() -> dict[str, Any]:
    """Under WalkRLTask, per seed 0..MARGIN_SEEDS−1: AFC-CA's return against the best return and
    the best return per step of the policies that fall (zero and full torque, the lunges of 0.6
    and 0.7 rad); the smallest ratios over the seeds."""
    env = gym.make("Biped5Walk-v0", **walk_rl_env_kwargs())
    falling = [(ConstantTorque, {"level": level}) for level in (0.0, 1.0, -1.0)]
    falling += [(ForwardLunge, {"lean": lean}) for lean in FALLING_LEANS]
    rows = []
    for seed in range(MARGIN_SEEDS):
        walk = evaluate_walk(AFCCAController.from_env(env), seed=seed)
        outs = [evaluate_walk(cls.from_env(env, **params), seed=seed) for cls, params in falling]
        rows.append({"seed": seed, "walking_fell": walk["fell"], "walking_return": walk["return"],
                     "walking_per_step": walk["return_per_step"],
                     "all_others_fell": all(o["fell"] for o in outs),
                     "best_falling_return": max(o["return"] for o in outs),
                     "best_falling_per_step": max(o["return_per_step"] for o in outs)})
    return {"seeds": MARGIN_SEEDS, "rows": rows,
            "min_episode_ratio": min(r["walking_return"] / r["best_falling_return"] for r in rows),
            "min_step_ratio": min(r["walking_per_step"] / r["best_falling_per_step"] for r in rows),
            "min_step_gap": min(r["walking_per_step"] - r["best_falling_per_step"] for r in rows)}


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.rl.walk_rl",
                    "The RL-ready walking configuration measured: control rates, start noise,\n"
                    "observation scales, and the returns of walking against falling policies.")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON result file")
    ap.add_argument("--scales-out", type=Path, default=SCALES_OUT,
                    help="the package's scale table (read by biped_env.rl.walk_obs_scales)")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    start = time.perf_counter()
    measured = scales()
    args.scales_out.write_text(json.dumps({
        "source": "python -m benchmarks.rl.walk_rl: the 99th percentile of |x| per key, AFC-CA on the "
                  f"RL-ready walking configuration, seeds 0-{SCALE_SEEDS - 1}, 10 s each",
        "clip": WALK_OBS_CLIP, "scales": {key: v["scale"] for key, v in measured["keys"].items()}},
        indent=2, ensure_ascii=False) + "\n")
    out = {"benchmark": "walk_rl", "rates": rates(), "noise": noise(), "scales": measured,
           "returns": returns(), "margins": margins(), "versions": versions(), "machine": machine()}
    out["wall_s"] = time.perf_counter() - start
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2, ensure_ascii=False) + "\n")
    for row in out["rates"]:
        print(f"{row['controller']:7s} {row['control_period_s'] * 1e3:4.0f} ms: {row['time_up_s']:.2f} s")
    for row in out["returns"]:
        print(f"{row['policy']:22s} {row['task']:10s} {row['return']:9.1f} {row['return_per_step']:7.3f} "
              f"{row['time_up_s']:.2f} s")
    return out


if __name__ == "__main__":
    main()
