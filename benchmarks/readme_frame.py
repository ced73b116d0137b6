"""The README's still: one frame of the PD vs AFC-CA comparison video → ``docs/comparison_frame.png``.

It is the frame of ``biped_env.video.write_paper_comparison`` (the paper's experiment, default
controllers, seed 0) at t = 0.52 s, inside the second disturbance pulse, at the video's own
settings (two 480×360 panels, fast preset), written as an 8-bit PNG. Needs the ``controllers``
package.

    MUJOCO_GL=egl python benchmarks/readme_frame.py
    MUJOCO_GL=egl python benchmarks/readme_frame.py --at 0.02 --out /tmp/frame.png
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import biped_env  # noqa: E402, F401  (sets MUJOCO_GL=egl on a machine without display)
from benchmarks.common import cli_parser  # noqa: E402
from biped_env.video import COMPARISON_PANEL, paper_comparison_still  # noqa: E402

# Time of the still (s): 20 ms into the second pulse (0.50–0.55 s), the lamp lit.
STILL_TIME = 0.52


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.readme_frame",
                    "The README's still: one frame of the PD vs AFC-CA comparison video, written as a PNG.")
    ap.add_argument("--at", type=float, default=STILL_TIME, help="time of the frame, s")
    ap.add_argument("--width", type=int, default=COMPARISON_PANEL[0], help="panel width, px")
    ap.add_argument("--height", type=int, default=COMPARISON_PANEL[1], help="panel height, px")
    ap.add_argument("--full-quality", action="store_true", help="shadows, reflections and skybox on")
    ap.add_argument("--out", default="docs/comparison_frame.png", help="PNG path")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    import imageio.v3 as iio

    frame = paper_comparison_still(args.at, width=args.width, height=args.height, fast=not args.full_quality)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(out, frame, optimize=True)
    size_kib = out.stat().st_size // 1024
    print(f"wrote {out}: {frame.shape[1]}x{frame.shape[0]} px, t = {args.at} s, {size_kib} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
