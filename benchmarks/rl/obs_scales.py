"""Typical observation scales: per key, the largest |value| and the rms over one 2 s episode.

Cases: the paper's experiment (``Biped5AFC-v0`` defaults: direct drives, 1e4 N·m) under PD and
AFC-CA (K_in = 1), and the RL-ready configuration (``biped_env.rl``: RABBIT-class motors of
150 N·m) under AFC-CA at λ = 10/s (which holds it; the paper's gains fall there). Ideal sensors,
seed 0. The numbers say why a learner wants the observation normalised (keys differ by 1e4 or
more) and which keys saturate. Writes JSON (default ``docs/results/obs_scales.json``).

    python -m benchmarks.rl.obs_scales
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import biped_env  # noqa: F401  (registers the env)
from benchmarks.common import cli_parser
from biped_env.experiments.provenance import machine, versions
from biped_env.rl import RL_ENV_KWARGS
from biped_env.sim import OBS_LAYOUT
from controllers import AFCCAController, PDController

DEFAULT_OUT = Path("docs/results/obs_scales.json")
CASES: dict[str, tuple[dict[str, Any], type, dict[str, Any]]] = {
    "paper, PD": ({}, PDController, {}),
    "paper, AFC-CA": ({}, AFCCAController, {"k_in": 1.0}),
    "RL-ready, AFC-CA λ = 10/s": (RL_ENV_KWARGS, AFCCAController, {"k_in": 1.0, "bandwidth": 10.0}),
}


def scales(env_kwargs: dict[str, Any], cls: type, params: dict[str, Any], seed: int = 0) -> dict[str, Any]:
    """Per observation key: max |x| and rms over the episode's steps (and all elements)."""
    env = gym.make("Biped5AFC-v0", **env_kwargs)
    ctrl = cls.from_env(env, **params)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    trace = {key: [] for key in OBS_LAYOUT}
    steps = 0
    while True:
        obs, _, terminated, truncated, _ = env.step(ctrl(obs))
        steps += 1
        for key in OBS_LAYOUT:
            trace[key].append(obs[key])
        if terminated or truncated:
            break
    out: dict[str, Any] = {"steps": steps, "fell": bool(terminated), "keys": {}}
    for key, (_, unit) in OBS_LAYOUT.items():
        x = np.array(trace[key])
        out["keys"][key] = {"unit": unit, "max_abs": float(np.abs(x).max()),
                            "rms": float(np.sqrt(np.mean(x**2)))}
    return out


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.rl.obs_scales",
                    "Typical observation scales: per key, the largest |value| and the rms over one 2 s\n"
                    "episode, for the paper configuration (PD, AFC-CA) and the RL-ready one (AFC-CA).")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON result file")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    results = {name: scales(*case) for name, case in CASES.items()}
    out = {"benchmark": "obs_scales", "results": results, "seed": 0, "versions": versions(),
           "machine": machine()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2, ensure_ascii=False) + "\n")
    for name, r in results.items():
        print(name, {k: f"{v['max_abs']:.3g}" for k, v in r["keys"].items()})
    return out


if __name__ == "__main__":
    main()
