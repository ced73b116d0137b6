"""Offscreen rendering speed: frames per second with the default scene and with the "fast" preset.

The fast preset switches shadows, reflections and the skybox off (``biped_env.rendering``). Each
preset renders ``--frames`` frames of a moving robot (the paper's experiment under a small PD
law, stepped between frames; stepping is not timed) through ``env.render()`` at 640×480, plus the
video path (reference ghost added to the scene). The first render (GL context creation) is timed
on its own. The frame rate is the median over ``--blocks`` blocks.

    MUJOCO_GL=egl python benchmarks/render_speed.py            # writes results/render_speed.json
    MUJOCO_GL=egl python benchmarks/render_speed.py --frames 30 --out /tmp/speed.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import biped_env  # noqa: E402  (sets MUJOCO_GL=egl on a machine without display)
from benchmarks.common import cli_parser  # noqa: E402
from biped_env.pinned.env import Biped5AFCEnv  # noqa: E402
from biped_env.rendering import PoseGhost  # noqa: E402

# Gains of the PD law that moves the robot between frames (1/s², 1/s), as in tests/test_video.py.
_KP, _KD = 900.0, 60.0
# Control steps between two rendered frames (20 ms at 1 kHz: a 50 fps video).
_STEPS_PER_FRAME = 20


def _pd(env: Biped5AFCEnv, obs: dict) -> np.ndarray:
    plant = env.plant
    torque = plant.inertia_diag * (_KP * (obs["theta_ref"] - obs["theta"]) - _KD * obs["theta_dot"])
    return plant.action_from_axis_torque(torque)


def measure(fast: bool, ghost: bool, width: int, height: int, frames: int, blocks: int, seed: int) -> dict:
    """Time ``frames`` renders in ``blocks`` blocks; returns first-render time and fps."""
    env = Biped5AFCEnv("rgb_array", width=width, height=height, render_fast=fast)
    obs, _ = env.reset(seed=seed)
    pose = PoseGhost(env.model, env.index) if ghost else None

    def render() -> np.ndarray:
        if pose is None:
            return env.render()
        pose.set_theta(obs["theta_ref"])
        return env.renderer.render(env.data, ghost=pose)

    start = time.perf_counter()
    image = render()
    first = time.perf_counter() - start
    assert image.shape == (height, width, 3) and image.dtype == np.uint8
    per_block = max(1, frames // blocks)
    rates = []
    for _ in range(blocks):
        elapsed = 0.0
        for _ in range(per_block):
            for _ in range(_STEPS_PER_FRAME):
                obs, *_ = env.step(_pd(env, obs))
            start = time.perf_counter()
            render()
            elapsed += time.perf_counter() - start
        rates.append(per_block / elapsed)
    env.close()
    return {"fast": fast, "ghost": ghost, "first_render_s": first, "fps_median": statistics.median(rates),
            "fps_blocks": rates, "frames": per_block * blocks}


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.render_speed",
                    "Offscreen rendering speed: frames per second with the default scene and with the fast\n"
                    "preset (shadows, reflections and skybox off), with and without the reference ghost.")
    ap.add_argument("--width", type=int, default=640, help="image width, px")
    ap.add_argument("--height", type=int, default=480, help="image height, px")
    ap.add_argument("--frames", type=int, default=60, help="frames per preset")
    ap.add_argument("--blocks", type=int, default=3, help="timing blocks per preset (the median counts)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the episode")
    ap.add_argument("--out", default="results/render_speed.json", help="JSON output path")
    return ap


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.frames < args.blocks or args.blocks < 1:
        parser.error("--frames must be at least --blocks, and --blocks at least 1")

    import mujoco

    cases = [measure(fast, ghost, args.width, args.height, args.frames, args.blocks, args.seed)
             for fast in (False, True) for ghost in (False, True)]
    by = {(c["fast"], c["ghost"]): c for c in cases}
    result = {
        "benchmark": "render_speed",
        "width": args.width,
        "height": args.height,
        "seed": args.seed,
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
        "versions": {"python": platform.python_version(), "mujoco": mujoco.__version__,
                     "numpy": np.__version__, "biped_env": biped_env.__version__},
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "cpu_count": os.cpu_count()},
        "cases": cases,
        "fps_default": by[(False, False)]["fps_median"],
        "fps_fast": by[(True, False)]["fps_median"],
        "speedup_fast": by[(True, False)]["fps_median"] / by[(False, False)]["fps_median"],
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"render speed at {args.width}x{args.height} (MUJOCO_GL={result['mujoco_gl']}, median of "
          f"{args.blocks} blocks):")
    for c in cases:
        name = ("fast" if c["fast"] else "default") + (" + ghost" if c["ghost"] else "")
        print(f"  {name:16s} {c['fps_median']:7.1f} frames/s   first render {c['first_render_s']:.2f} s")
    print(f"  fast / default: {result['speedup_fast']:.1f}x  -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
