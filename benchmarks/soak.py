"""Soak test: 10⁶ control steps of ``Biped5AFC-v0`` with memory measured along the way.

The env runs the paper's experiment (step reference, pulsed disturbance) with realistic sensor
noise (``biped_env.sim.sensors.REALISTIC_NOISE``) under a PD law on the axes (docs/model.md, eq. 2–4:
a = θ̈̄ + Kd(θ̇̄ − θ̇) + Kp(θ̄ − θ), T = diag(H)·a, Kp = 900 /s², Kd = 60 /s), and is reset every
``episode_steps`` steps (2000 = the paper's 2.0 s), so 10⁶ steps are 500 episodes. The controller is
written out here so that the soak does not depend on the ``controllers`` package.

Memory: the process's resident set size (RSS, MiB) is sampled every ``sample_every`` steps
(psutil, or /proc when psutil is missing); the peak RSS (``resource.getrusage`` ru_maxrss) is read
after the first episode ("start") and at the end ("end"). Memory is flat when the end values exceed
the start values by less than ``--tolerance-mib``. Results go to a JSON file (default
``results/soak.json``) with the seed and versions.

Run::

    PYTHONPATH=. python benchmarks/soak.py                 # 10⁶ steps, writes results/soak.json
    PYTHONPATH=. python benchmarks/soak.py --steps 20000   # a quick look
    pytest -m soak                                         # the opt-in test (tests/test_reliability.py)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np

# Proportional and derivative gains of the paper's PD law (section 4: λ = 30 /s, Kp = λ², Kd = 2λ).
KP = 900.0  # 1/s²
KD = 60.0  # 1/s
DEFAULT_STEPS = 1_000_000
DEFAULT_TOLERANCE_MIB = 20.0


def rss_mib() -> float:
    """Current resident set size of this process, MiB."""
    try:
        import psutil

        return psutil.Process().memory_info().rss / 2**20
    except ImportError:  # Linux fallback
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far, MiB (ru_maxrss is KiB on Linux, B on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 2**10


def make_env(seed: int):
    import gymnasium as gym

    import biped_env  # noqa: F401  (registers the env, picks MUJOCO_GL)
    from biped_env.sim.sensors import REALISTIC_NOISE

    env = gym.make("biped_env:Biped5AFC-v0", sensor_noise=REALISTIC_NOISE,
                   max_episode_steps=None, disable_env_checker=True)
    env.reset(seed=seed)
    return env


def pd_action(plant, obs: dict) -> np.ndarray:
    """Joint torques (N·m) of the PD law through diag(H) (eq. 2–4)."""
    a = (obs["theta_ddot_ref"] + KD * (obs["theta_dot_ref"] - obs["theta_dot"])
         + KP * (obs["theta_ref"] - obs["theta"]))
    return plant.action_from_axis_torque(plant.inertia_diag * a)


def run(steps: int = DEFAULT_STEPS, episode_steps: int = 2000, seed: int = 0,
        sample_every: int = 10_000, progress: bool = False) -> dict:
    """Run the soak; returns the results dictionary (see the module docstring)."""
    if steps < 2 * episode_steps:
        raise ValueError(f"steps must be at least two episodes ({2 * episode_steps}), got {steps}")
    env = make_env(seed)
    plant = env.unwrapped.plant
    obs, _ = env.reset(seed=seed)
    samples: list[tuple[int, float]] = []
    episodes = terminated_episodes = 0
    ate_sum = 0.0  # Σ over steps of mean|θ̄ − θ| (rad)
    start_rss = start_peak = None
    t0 = time.perf_counter()
    for k in range(1, steps + 1):
        obs, reward, terminated, truncated, info = env.step(pd_action(plant, obs))
        ate_sum -= info["reward_tracking"]
        if terminated or k % episode_steps == 0:
            terminated_episodes += bool(terminated)
            episodes += 1
            obs, _ = env.reset(seed=seed + episodes)
        if k == episode_steps:  # after the first episode: imports, caches and buffers are warm
            start_rss, start_peak = rss_mib(), peak_rss_mib()
        if k % sample_every == 0:
            samples.append((k, rss_mib()))
            if progress:
                print(f"{k:>9d} steps  rss {samples[-1][1]:.1f} MiB", flush=True)
    wall = time.perf_counter() - t0
    env.close()
    end_rss, end_peak = rss_mib(), peak_rss_mib()
    import gymnasium
    import mujoco

    return {
        "steps": steps,
        "episode_steps": episode_steps,
        "episodes": episodes,
        "terminated_episodes": terminated_episodes,
        "mean_ate_rad": ate_sum / steps,
        "seed": seed,
        "wall_s": wall,
        "us_per_step": wall / steps * 1e6,
        "rss_start_mib": start_rss,
        "rss_end_mib": end_rss,
        "peak_rss_start_mib": start_peak,
        "peak_rss_end_mib": end_peak,
        "rss_growth_mib": end_rss - start_rss,
        "peak_rss_growth_mib": end_peak - start_peak,
        "rss_samples_mib": samples,
        "versions": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "mujoco": mujoco.__version__,
            "gymnasium": gymnasium.__version__,
        },
        "machine": platform.platform(),
    }


def build_parser() -> argparse.ArgumentParser:
    from benchmarks.common import cli_parser

    ap = cli_parser("python -m benchmarks.soak",
                    "Soak test: 10^6 control steps of Biped5AFC-v0 (PD law, realistic sensor noise, reset\n"
                    "every episode) with the resident memory sampled along the way.")
    ap.add_argument("--steps", type=int, default=DEFAULT_STEPS, help="control steps in all")
    ap.add_argument("--episode-steps", type=int, default=2000, help="steps per episode (2000 = 2 s)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    ap.add_argument("--sample-every", type=int, default=10_000, help="steps between RSS samples")
    ap.add_argument("--tolerance-mib", type=float, default=DEFAULT_TOLERANCE_MIB,
                    help="growth below which memory counts as flat, MiB")
    ap.add_argument("--out", type=Path, default=Path("results/soak.json"), help="JSON output path")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    result = run(args.steps, args.episode_steps, args.seed, args.sample_every, progress=True)
    result["tolerance_mib"] = args.tolerance_mib
    result["flat"] = bool(result["peak_rss_growth_mib"] < args.tolerance_mib
                          and result["rss_growth_mib"] < args.tolerance_mib)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"{result['steps']} steps in {result['wall_s']:.1f} s ({result['us_per_step']:.1f} µs/step), "
          f"{result['episodes']} episodes ({result['terminated_episodes']} terminated), "
          f"mean ATE {result['mean_ate_rad']:.4g} rad")
    print(f"RSS start {result['rss_start_mib']:.1f} MiB, end {result['rss_end_mib']:.1f} MiB; "
          f"peak RSS start {result['peak_rss_start_mib']:.1f} MiB, end {result['peak_rss_end_mib']:.1f} MiB; "
          f"flat: {result['flat']} (tolerance {args.tolerance_mib} MiB) -> {args.out}")
    return 0 if result["flat"] else 1


if __name__ == "__main__":
    sys.exit(main())
