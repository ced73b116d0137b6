"""Recording benchmark: time to record one 2 s episode through Gymnasium's ``RecordVideo``.

The episode is the paper's experiment (``Biped5AFC-v0``, 2000 steps at 1 kHz) under the paper's PD
law (``controllers.PDController``), at 640×480, one MP4 written per case:

* ``RecordVideo``: Gymnasium's wrapper as it is: it renders every step and writes at
  ``metadata["render_fps"]`` = the control rate, i.e. a 1000-fps file of 2000 frames;
* ``SubsampledRecordVideo(fps=25)`` (``biped_env.wrappers``): one frame every 40 steps, a 25-fps
  real-time clip of 50 frames; with the default scene and with ``render_fast=True``.

Each case is timed from the env's creation to the closed file (GL context creation included), and
the file is read back (imageio) for its frame count and frame rate (ffmpeg's reading of the
container; it may say 0 for a 1000-fps file); the clip's duration is frames / written fps.
Writes JSON (default ``docs/results/recording.json``) with versions and machine. The machine may
be loaded by other work: the times are one run's wall-clock.

    python -m benchmarks.rl.recording                 # all cases (the plain one takes minutes)
    python -m benchmarks.rl.recording --quick --out /tmp/recording.json   # subsampled cases only
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import biped_env  # noqa: F401  (registers the env; EGL on a machine without display)
from benchmarks.common import cli_parser
from biped_env.experiments.provenance import machine, versions

DEFAULT_OUT = Path("docs/results/recording.json")
FPS = 25


def record_episode(subsampled: bool, fast: bool, folder: Path, seed: int = 0) -> dict[str, Any]:
    """Record one episode; returns its timing and what the written file holds."""
    import gymnasium as gym
    import imageio.v3 as iio

    from biped_env.wrappers import SubsampledRecordVideo
    from controllers import PDController

    start = time.perf_counter()
    env = gym.make("Biped5AFC-v0", render_mode="rgb_array", render_fast=fast)
    prefix = f"{'sub' if subsampled else 'plain'}-{'fast' if fast else 'default'}"
    if subsampled:
        env = SubsampledRecordVideo(env, str(folder), fps=FPS, name_prefix=prefix)
    else:
        env = gym.wrappers.RecordVideo(env, str(folder), name_prefix=prefix)
    written_fps = env.frames_per_sec
    ctrl = PDController.from_env(env)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    steps = 0
    while True:
        obs, _, terminated, truncated, _ = env.step(ctrl(obs))
        steps += 1
        if terminated or truncated:
            break
    env.close()
    wall = time.perf_counter() - start
    path = folder / f"{prefix}-episode-0.mp4"
    meta = iio.immeta(path)
    frames = sum(1 for _ in iio.imiter(path))
    return {
        "wrapper": "SubsampledRecordVideo(fps=25)" if subsampled else "gymnasium RecordVideo",
        "render_fast": fast, "steps": steps, "wall_s": round(wall, 2), "frames": frames,
        "written_fps": written_fps, "file_fps": float(meta.get("fps") or 0.0),
        "clip_duration_s": round(frames / written_fps, 3),
        "file_kib": round(path.stat().st_size / 1024, 1),
    }


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.rl.recording",
                    "Wall time to record one 2 s episode through Gymnasium's RecordVideo (every step) and\n"
                    "through biped_env.wrappers.SubsampledRecordVideo (25 fps), default and fast scene.\n"
                    "Needs moviepy (pip install \".[video]\").")
    ap.add_argument("--quick", action="store_true", help="skip plain RecordVideo (its two slow cases)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON result file")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    import moviepy

    cases = [(True, False), (True, True)] + ([] if args.quick else [(False, True), (False, False)])
    with tempfile.TemporaryDirectory() as tmp:
        results = [record_episode(sub, fast, Path(tmp) / f"case{k}") for k, (sub, fast) in enumerate(cases)]
    out = {"benchmark": "recording", "episode": "Biped5AFC-v0, PD, 2000 steps (2 s at 1 kHz), 640x480",
           "fps": FPS, "results": results, "seed": 0,
           "versions": {**versions(), "moviepy": moviepy.__version__}, "machine": machine()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    for r in results:
        print(f"{r['wrapper']:32s} fast={r['render_fast']!s:5s} {r['wall_s']:7.1f} s  {r['frames']} frames"
              f" at {r['written_fps']:g} fps = {r['clip_duration_s']} s of video")
    return out


if __name__ == "__main__":
    main()
