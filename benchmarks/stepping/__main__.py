"""``python -m benchmarks.stepping``: the push envelopes with and without foot placement."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from benchmarks.common import jsonable
from benchmarks.stepping import INNER, PHASES, VARIANTS, run
from benchmarks.stepping.report import plot, write_markdown


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.stepping",
                                 description="Push envelopes of every joint-level controller with and "
                                             "without the ALIP foot-placement layer.",
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/results"),
                    help="folder for stepping.json and stepping.png")
    ap.add_argument("--doc", type=Path, default=Path("docs/stepping.md"),
                    help="the report generated from the JSON")
    ap.add_argument("--quick", action="store_true",
                    help="a short check: AFC-CA only, phase 0.5, a 4 N·s grid to 8 N·s, 1 s after the "
                         "push, a 2 s walk, a 3 s step-down, no terrain envelopes")
    ap.add_argument("--inner", nargs="+", choices=INNER, default=list(INNER), help="inner controllers")
    ap.add_argument("--grid", type=float, default=4.0, help="impulse grid step, N·s")
    ap.add_argument("--max", type=float, default=48.0, help="largest impulse scanned, N·s")
    ap.add_argument("--lookahead", type=int, default=1, help="grid points scanned past the first failure")
    ap.add_argument("--step", type=int, default=1, help="the step (touchdowns since reset) the push comes in")
    ap.add_argument("--duration", type=float, default=0.02, help="push duration, s")
    ap.add_argument("--after", type=float, default=2.0,
                    help="s of walking after the push that count as walked")
    ap.add_argument("--seconds", type=float, default=6.0, help="length of the undisturbed walk, s")
    ap.add_argument("--seed", type=int, default=0, help="env reset seed")
    ap.add_argument("--no-terrain", action="store_true", help="skip the step-down and the terrain envelopes")
    ap.add_argument("--terrain-inner", nargs="*", choices=INNER, default=["pd", "afc"],
                    help="inner controllers of the terrain envelopes")
    ap.add_argument("--terrain-seconds", type=float, default=6.0, help="length of a terrain run, s")
    ap.add_argument("--step-down-seconds", type=float, default=6.0,
                    help="length of a step-down/up run (the step at x = 1.5 m), s")
    ap.add_argument("--rough-seeds", type=int, default=2, help="rough-ground seeds that must all walk")
    ap.add_argument("--no-variants", action="store_true",
                    help="skip the layer's parameter variants around AFC-CA (benchmarks.stepping.VARIANTS)")
    ap.add_argument("--long-duration", type=float, default=0.1,
                    help="the second push duration (AFC-CA, forward columns), s; 0: none")
    ap.add_argument("--layered-inner", nargs="*", choices=INNER, default=None,
                    help="inner controllers measured with the layer too (default: all of --inner)")
    ap.add_argument("--cache", type=Path, default=None,
                    help="a folder keeping each unit's result; a later run reuses them")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes")
    ap.add_argument("--render", action="store_true",
                    help="only regenerate the figure and the report from OUT/stepping.json (no runs)")
    args = ap.parse_args(argv)
    figure = args.out / "stepping.png"
    if args.render:
        res = json.loads((args.out / "stepping.json").read_text())
        plot(res, figure)
        write_markdown(res, args.doc, figure)
        return res
    kwargs = dict(inner=tuple(args.inner), phases=PHASES, grid_step=args.grid, upper=args.max,
                  lookahead=args.lookahead, step=args.step, duration=args.duration, after=args.after,
                  seconds=args.seconds, seed=args.seed, terrain=not args.no_terrain,
                  terrain_inner=tuple(args.terrain_inner), terrain_seconds=args.terrain_seconds,
                  step_down_seconds=args.step_down_seconds, rough_seeds=args.rough_seeds, jobs=args.jobs,
                  long_duration=args.long_duration or None, layered_inner=args.layered_inner,
                  cache=None if args.cache is None else str(args.cache),
                  variants=() if args.no_variants else VARIANTS)
    if args.quick:
        kwargs.update(inner=("afc",), phases=(0.5,), grid_step=4.0, upper=8.0, lookahead=1, after=1.0,
                      seconds=2.0, terrain_inner=(), step_down_seconds=3.0, long_duration=None,
                      variants=())
    res = jsonable(run(quick=args.quick, log=lambda line: print(line, file=sys.stderr, flush=True), **kwargs))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "stepping.json").write_text(json.dumps(res, indent=1) + "\n")
    plot(res, figure)
    args.doc.parent.mkdir(parents=True, exist_ok=True)
    write_markdown(res, args.doc, figure)
    print(f"wrote {args.out / 'stepping.json'}, {figure}, {args.doc} ({res['wall_time_s']:.0f} s)",
          file=sys.stderr)
    return res


if __name__ == "__main__":
    main()
