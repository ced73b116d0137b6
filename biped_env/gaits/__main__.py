"""The gait optimizer's command line (needs CasADi: ``pip install ".[gaits]"``).

    python -m biped_env.gaits optimize --speed 0.6 --slope 0 --out gait.json
    python -m biped_env.gaits library --out assets/gaits        # rebuild the shipped library

``optimize`` starts from the nearest library gait (speed, then slope), prints a progress line per
block of IPOPT iterations, checks the request before it solves and writes nothing when the
request is bad (exit 2: not a number, negative, out of range) or the optimizer finds no gait
(exit 1: infeasible, with the constraints that were violated most).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from biped_env.gaits.library import gait_library

# Requests outside these are refused before solving (m/s, degrees): no RABBIT gait is there.
SPEED_BOUNDS = (0.05, 3.0)
SLOPE_BOUNDS = (-20.0, 20.0)


def _settings_args(parser: argparse.ArgumentParser) -> None:
    from biped_env.gaits.settings import OptimizerSettings

    d = OptimizerSettings()
    parser.add_argument("--nodes", type=int, default=d.nodes, help="collocation intervals over one step")
    parser.add_argument("--torque-limit", type=float, default=d.torque_limit,
                        help="the motors' peak joint torque, N·m")
    parser.add_argument("--joint-speed-limit", type=float, default=d.joint_speed_limit,
                        help="the motors' joint speed limit, rad/s")
    parser.add_argument("--friction-use", type=float, default=d.friction_use,
                        help=f"fraction of the floor's friction coefficient ({d.friction}) the gait may use")
    parser.add_argument("--clearance", type=float, default=d.clearance,
                        help="the swing foot's clearance above the terrain at mid-step, m")
    parser.add_argument("--max-eigenvalue", type=float, default=d.max_eigenvalue,
                        help="bound on the zero dynamics' Poincaré eigenvalue (< 1: stable)")
    parser.add_argument("--max-iter", type=int, default=d.max_iter, help="IPOPT's iteration limit")
    parser.add_argument("--tol", type=float, default=d.tol, help="IPOPT's tolerance")
    parser.add_argument("--print-every", type=int, default=d.print_every,
                        help="a progress line every this many IPOPT iterations (0: none)")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m biped_env.gaits", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    opt = sub.add_parser("optimize", help="optimise one gait and write its JSON",
                         formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    opt.add_argument("--speed", type=float, required=True, help="forward speed, m/s")
    opt.add_argument("--slope", type=float, default=0.0, help="terrain slope, degrees (> 0 uphill)")
    opt.add_argument("--out", type=Path, required=True, help="the gait JSON to write")
    opt.add_argument("--seed", type=Path, default=None,
                     help="a gait JSON to start from (default: the nearest library gait)")
    _settings_args(opt)
    lib = sub.add_parser("library", help="rebuild the gait library by continuation from the shipped gait",
                         formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    lib.add_argument("--out", type=Path, default=Path("assets/gaits"), help="folder of the library's files")
    lib.add_argument("--speeds", type=float, nargs="+", default=[round(0.3 + 0.05 * k, 2) for k in range(19)],
                     help="flat-ground speeds, m/s")
    lib.add_argument("--slopes", type=float, nargs="+", default=[-4.0, -2.0, 2.0, 4.0],
                     help="slopes, degrees, made at each of --slope-speeds")
    lib.add_argument("--slope-speeds", type=float, nargs="+", default=[0.5, 0.75], help="m/s")
    lib.add_argument("--report", type=Path, default=None,
                     help="also write the solve log (times, costs, failures) to this JSON")
    _settings_args(lib)
    stop = sub.add_parser("stop", help="optimise the stop step from a gait to standing and write its JSON",
                          formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    stop.add_argument("--gait", type=Path, default=Path("assets/gaits/gait_v0.50_s+0.0.json"),
                      help="the flat-ground gait JSON the stop step leaves")
    stop.add_argument("--out", type=Path, default=Path("assets/gaits/transitions/stop_v0.50.json"),
                      help="the stop step's JSON to write")
    return parser


def _check_request(parser: argparse.ArgumentParser, speed: float, slope: float) -> None:
    if not math.isfinite(speed) or speed <= 0:
        parser.error(f"argument --speed: must be a positive finite number of m/s, got {speed!r}")
    if not SPEED_BOUNDS[0] <= speed <= SPEED_BOUNDS[1]:
        parser.error(f"argument --speed: {speed!r} m/s is infeasible for RABBIT: the optimizer takes "
                     f"{SPEED_BOUNDS[0]} … {SPEED_BOUNDS[1]} m/s")
    if not math.isfinite(slope) or not SLOPE_BOUNDS[0] <= slope <= SLOPE_BOUNDS[1]:
        parser.error(f"argument --slope: must be a finite number of degrees in {list(SLOPE_BOUNDS)}, "
                     f"got {slope!r}")


def _settings(args, speed: float, slope: float):
    from biped_env.gaits.settings import OptimizerSettings

    return OptimizerSettings(speed=speed, slope_deg=slope, nodes=args.nodes, torque_limit=args.torque_limit,
                             joint_speed_limit=args.joint_speed_limit, friction_use=args.friction_use,
                             clearance=args.clearance, max_eigenvalue=args.max_eigenvalue,
                             max_iter=args.max_iter, tol=args.tol, print_every=args.print_every)


def nearest_seed(speed: float, slope: float, directory: Path | None = None) -> tuple[str, object]:
    """The library gait nearest to (speed, slope) (distance |Δv|/0.1 m/s + |Δslope|/2°), else the
    shipped gait: (its label, the Gait)."""
    from biped_env.world.gait import load_gait, read_gait

    try:
        entries = gait_library(None if directory is None else str(directory))
    except (OSError, KeyError, ValueError):
        entries = ()
    if not entries:
        return "assets/rabbit_gait_0p75.json (shipped gait)", load_gait()
    best = min(entries, key=lambda e: abs(e.speed - speed) / 0.1 + abs(e.slope_deg - slope) / 2.0)
    return f"library {best.path.name}", read_gait(best.path)


def solve_one(settings, seed_label: str, seed, model=None, stream=sys.stderr):
    """Optimise and compute the exact orbit: (solution, orbit, document) or raise RuntimeError
    naming why no gait came out."""
    from biped_env.gaits.model import walker_model
    from biped_env.gaits.optimize import exact_orbit, gait_document, optimize_gait

    model = walker_model() if model is None else model
    solution = optimize_gait(settings, seed.alpha, seed.theta_minus, model=model, stream=stream)
    if not solution.success:
        worst = sorted(solution.violations.items(), key=lambda kv: -kv[1])[:3]
        detail = ", ".join(f"{name} {value:.3g}" for name, value in worst if value > 0) or "none violated"
        raise RuntimeError(f"--speed {settings.speed:g} m/s at --slope {settings.slope_deg:g}°: no gait "
                           f"(IPOPT: {solution.status}; worst constraints: {detail})")
    orbit = exact_orbit(model, solution.alpha, solution.theta_plus, solution.theta_minus,
                        slope=settings.slope)
    if orbit["w_fine"] is None:
        raise RuntimeError(f"--speed {settings.speed:g} m/s: the solution has no periodic orbit "
                           f"(Poincaré eigenvalue {orbit['poincare_slope']:.3g})")
    return solution, orbit, gait_document(solution, orbit, seed_label, model)


def _write(path: Path, document: dict) -> None:
    path.write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")


def _optimize(parser, args) -> int:
    _check_request(parser, args.speed, args.slope)
    if not args.out.parent.is_dir():
        parser.error(f"argument --out: the folder {str(args.out.parent)!r} does not exist")
    try:
        settings = _settings(args, args.speed, args.slope)
    except ValueError as err:
        parser.error(str(err))
    if args.seed is not None:
        from biped_env.world.gait import read_gait

        try:
            seed_label, seed = str(args.seed), read_gait(args.seed)
        except ValueError as err:
            parser.error(f"argument --seed: {err}")
    else:
        seed_label, seed = nearest_seed(args.speed, args.slope)
    print(f"optimising {args.speed:g} m/s at {args.slope:+g}° from {seed_label}", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        solution, orbit, document = solve_one(settings, seed_label, seed)
    except RuntimeError as err:
        print(f"error: {err}; nothing written", file=sys.stderr)
        return 1
    _write(args.out, document)
    print(f"wrote {args.out}: cost {solution.cost:.6g} N²·m·s, step {orbit['length_m']:.4f} m in "
          f"{orbit['duration_s']:.4f} s ({orbit['speed_mps']:.4f} m/s on the exact orbit), "
          f"Poincaré eigenvalue {orbit['poincare_slope']:.3f}; IPOPT {solution.iterations} iterations, "
          f"{solution.solve_time:.1f} s (total {time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return 0


def _library(parser, args) -> int:
    """Continuation: the flat speeds outward from the one nearest 0.75 m/s (seeded from the shipped
    gait), each from its solved neighbour; then the slopes at each slope speed, outward from 0°."""
    from biped_env.gaits.model import walker_model
    from biped_env.gaits.optimize import gait_name
    from biped_env.world.gait import gait_from_data, load_gait

    for v in args.speeds + args.slope_speeds:
        _check_request(parser, v, 0.0)
    for s in args.slopes:
        _check_request(parser, 0.75, s)
    args.out.mkdir(parents=True, exist_ok=True)
    model = walker_model()
    log: list[dict] = []
    solved: dict[tuple[float, float], object] = {}

    def run(speed: float, slope: float, seed_key) -> None:
        seed = load_gait() if seed_key is None else solved.get(seed_key)
        if seed is None:
            log.append({"speed_mps": speed, "slope_deg": slope, "ok": False,
                        "error": "no seed (neighbour failed)"})
            return
        label = "assets/rabbit_gait_0p75.json (shipped gait)" if seed_key is None else \
            gait_name(*seed_key) + ".json"
        print(f"{speed:.2f} m/s, {slope:+.1f}°, from {label}", file=sys.stderr, flush=True)
        settings = _settings(args, speed, slope)
        try:
            solution, orbit, document = solve_one(settings, label, seed, model=model)
        except RuntimeError as err:
            print(f"  failed: {err}", file=sys.stderr)
            log.append({"speed_mps": speed, "slope_deg": slope, "ok": False, "error": str(err),
                        "seed": label})
            return
        _write(args.out / f"{gait_name(speed, slope)}.json", document)
        solved[(speed, slope)] = gait_from_data(document)
        log.append({"speed_mps": speed, "slope_deg": slope, "ok": True, "seed": label, "cost": solution.cost,
                    "iterations": solution.iterations, "solve_time_s": solution.solve_time,
                    "poincare_slope": orbit["poincare_slope"], "step_length_m": orbit["length_m"]})
        print(f"  cost {solution.cost:.1f}, {solution.iterations} iterations, {solution.solve_time:.1f} s",
              file=sys.stderr, flush=True)

    speeds = sorted(args.speeds)
    start = min(range(len(speeds)), key=lambda k: abs(speeds[k] - 0.75))
    run(speeds[start], 0.0, None)
    for k in range(start + 1, len(speeds)):
        run(speeds[k], 0.0, (speeds[k - 1], 0.0))
    for k in range(start - 1, -1, -1):
        run(speeds[k], 0.0, (speeds[k + 1], 0.0))
    for v in args.slope_speeds:
        base = (v, 0.0) if (v, 0.0) in solved else None
        for sign in (1.0, -1.0):
            previous = base
            for s in sorted((x for x in args.slopes if x * sign > 0), key=abs):
                run(v, s, previous)
                previous = (v, s)
    if args.report is not None:
        args.report.write_text(json.dumps(log, indent=1) + "\n", encoding="utf-8")
    failed = [e for e in log if not e["ok"]]
    print(f"{len(log) - len(failed)} gaits written to {args.out}, {len(failed)} failed", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        import casadi  # noqa: F401
    except ImportError:
        parser.error('the optimizer needs CasADi: pip install "biped5afc[gaits]" (or pip install casadi)')
    if args.command == "optimize":
        return _optimize(parser, args)
    if args.command == "stop":
        return _stop(parser, args)
    return _library(parser, args)


def _stop(parser, args) -> int:
    """The stop step (:mod:`biped_env.gaits.transition`) after ``--gait``, written to ``--out``."""
    from biped_env.gaits.model import walker_model
    from biped_env.gaits.transition import optimize_stop, stop_document
    from biped_env.world.gait import read_gait

    try:
        gait = read_gait(args.gait)
    except ValueError as err:
        parser.error(f"argument --gait: {err}")
    if not args.out.parent.is_dir():
        parser.error(f"argument --out: the folder {str(args.out.parent)!r} does not exist")
    model = walker_model()
    result = optimize_stop(gait, model=model)
    if not result["success"]:
        worst = sorted(result["violations"].items(), key=lambda kv: -kv[1])[:3]
        print(f"error: no stop step after {str(args.gait)!r} (IPOPT: {result['status']}; worst constraints: "
              + ", ".join(f"{k} {v:.3g}" for k, v in worst) + "); nothing written", file=sys.stderr)
        return 1
    target = json.loads(args.gait.read_text(encoding="utf-8")).get("target", {}).get("speed_mps")
    document = stop_document(gait, result, model, gait_label=args.gait.name, gait_speed=target)
    _write(args.out, document)
    print(f"wrote {args.out}: cost {result['cost']:.1f} N²·m²·s, stance {result['stance_m']:.3f} m, landing "
          f"energy {result['landing_energy_J']:.2f} J of {result['vault_energy_J']:.2f} J to vault; IPOPT "
          f"{result['iterations']} iterations, {result['solve_time_s']:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
