"""The walking benchmark: Biped5Walk-v0 with PD, AFC-CA, computed torque and the comparators
(sliding mode, DOB, ADRC, TDC).

    python -m benchmarks.walk --out docs/results            # full run (JSON, figure, report, video)
    python -m benchmarks.walk --out /tmp/walk --quick       # CI: short runs, coarse bisections

For each controller, built with ``from_env`` at its defaults and reset with seed 0:

* **walking**: 10 s from the gait's fixed point: steps, mean speed, step length and period
  against the orbit's (0.373 m, 0.482 s), peak joint torque against the motor limit, cost of
  transport CoT = ∫ Σⱼ |τⱼ·q̇ⱼ| dt / (m·g·distance) (absolute mechanical power of the four
  motors);
* **stability**: the Poincaré return map's dominant eigenvalue, from perturbed starts (the
  start velocity scaled by 0.9 … 1.1): the post-touchdown phase rate θ̇_p⁺ of step k + 1 against
  step k, a least-squares slope of the deviations from the unperturbed run's; against the data's
  0.60;
* **pushes**: the largest forward and backward torso impulse (N·s, over 20 ms) survived, at 25,
  50 and 75 % of the phase of step 2, by bisection (survived = no fall in the 3 s after the push
  and still walking: at least half the orbit's number of steps in that time);
* **stress**: the largest amplitude of the paper's pulses (period 0.5 s, 10 % duty, all five
  axes) survived for 10 s (no fall, at least half the orbit's steps), by bisection; 10 s with
  the realistic sensor noise (``biped_env.sim.sensors.REALISTIC_NOISE``); 10 s with the robot's
  masses and inertias ±10 % off the controllers' model (controllers built from the nominal env).

Writes ``walk.json`` (every number, seed, versions, machine), ``walk.png``, the "Walking" section
of ``REPORT.md`` (between ``<!-- BEGIN walking -->`` markers) and, unless ``--no-video``,
``walk.mp4`` (AFC-CA vs PD side by side) and ``walk_still.png`` (for the README).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import cli_parser, jsonable, versions

__all__ = ["main", "run", "walk_once", "largest_survived", "scan_survived", "poincare_eigenvalue"]

CONTROLLERS = ("pd", "afc", "ct", "smc", "dob", "adrc", "tdc")
NAMES = {"pd": "PD", "afc": "AFC-CA", "ct": "computed torque", "smc": "sliding mode", "dob": "DOB",
         "adrc": "ADRC", "tdc": "TDC"}
PUSH_PHASES = (0.25, 0.5, 0.75)
PUSH_STEP = 2  # the push comes in step 2 (after two touchdowns: a settled gait)
PUSH_DURATION = 0.02  # s
PUSH_MAX = 40.0  # N·s, the bisection's upper bracket
PUSH_AFTER = 3.0  # s of walking after the push that count as "survived"
# Fractions of each push result at which survival is checked again (a bisection assumes monotone).
PUSH_CHECKS, PUSH_CHECKS_QUICK = (0.25, 0.5, 0.75), (0.5,)
PULSE_MAX = 50.0  # N·m, the paper's amplitude
# Grid points scanned past the first failing pulse amplitude, for survivals above it.
PULSE_LOOKAHEAD, PULSE_LOOKAHEAD_QUICK = 8, 1
QVEL_SCALES = (0.9, 0.95, 1.05, 1.1)
MASS_SCALES = (0.9, 1.1)


def _controller(kind: str, env: Any) -> Any:
    from controllers import controller_class

    return controller_class(kind).from_env(env)  # the registry: pd, afc, ct and the comparators


def walk_once(kind: str, seconds: float, *, env_kwargs: dict | None = None, plant_env: Any = None,
              seed: int = 0, qvel_scale: float = 1.0, record: bool = False) -> dict[str, Any]:
    """One walk of ``seconds`` s; the controller is built from ``plant_env`` (default: the env)."""
    from biped_env.walking.env import Biped5WalkEnv

    env = Biped5WalkEnv(**(env_kwargs or {}))
    ctrl = _controller(kind, plant_env if plant_env is not None else env)
    obs, _ = env.reset(seed=seed, options={"qvel_scale": qvel_scale})
    ctrl.reset()
    steps = int(round(seconds / env.dt))
    lengths, durations, rates_plus = [], [], []
    peak = np.zeros(4)
    work = 0.0
    trace: dict[str, list] = {"t": [], "vx": [], "phase": [], "stance": [], "tau": []}
    info: dict[str, Any] = {"termination_reason": None, "time": 0.0}
    fell_at = None
    for _ in range(steps):
        action = ctrl(obs)
        obs, _, terminated, _, info = env.step(action)
        tau = info["joint_torque"]
        np.maximum(peak, np.abs(tau), out=peak)
        td = obs["theta_dot"]
        joint_rates = td[1:] - td[:-1]  # the chain's joint rates (stance knee, stance hip, …)
        work += float(np.abs(tau * joint_rates).sum()) * env.dt
        if info["touchdown"]:
            lengths.append(info["step_length"])
            durations.append(info["step_duration"])
            rates_plus.append(0.5 * (td[0] + td[1]))  # θ̇_p just after the touchdown
        if record:
            trace["t"].append(info["time"])
            trace["vx"].append(float(obs["base_velocity"][0]))
            trace["phase"].append(float(obs["phase"][0]))
            trace["stance"].append(int(obs["stance"][0]))
            trace["tau"].append(tau.tolist())
        if terminated:
            fell_at = info["time"]
            break
    distance = float(env.data.qpos[0] - env.sim.start_qpos[0])  # the hip's displacement, m
    elapsed = float(info["time"])
    mass = env.plant.params.total_mass
    settled = slice(2, None) if len(lengths) > 4 else slice(None)
    return {
        "fell": fell_at is not None, "fell_at_s": fell_at, "reason": info["termination_reason"],
        "time_s": elapsed, "steps": len(lengths), "distance_m": distance,
        "mean_speed_mps": distance / elapsed if elapsed > 0 else 0.0,
        "step_length_m": float(np.mean(lengths[settled])) if lengths else None,
        "step_period_s": float(np.mean(durations[settled])) if durations else None,
        "peak_torque_nm": peak.tolist(), "torque_limit_nm": env.plant.torque_limit.tolist(),
        "cost_of_transport": work / (mass * env.plant.gravity * distance) if distance > 0 else None,
        "rates_plus": rates_plus, "trace": trace if record else None,
    }


def _survives(kind: str, env_kwargs: dict, seconds: float, min_steps: int) -> bool:
    """No fall in ``seconds`` s, and still walking: at least ``min_steps`` touchdowns."""
    res = walk_once(kind, seconds, env_kwargs=env_kwargs)
    return not res["fell"] and res["steps"] >= min_steps


def largest_survived(survives, upper: float, iterations: int) -> dict[str, Any]:
    """Bisection for the largest x in [0, upper] with survives(x) (assumed monotone)."""
    if survives(upper):
        return {"value": upper, "bracket": [upper, None], "at_upper": True, "iterations": 1}
    low, high = 0.0, upper
    for _ in range(iterations):
        mid = 0.5 * (low + high)
        if survives(mid):
            low = mid
        else:
            high = mid
    return {"value": low, "bracket": [low, high], "at_upper": False, "iterations": iterations + 1}


def scan_survived(survives, upper: float, step: float, lookahead: int) -> dict[str, Any]:
    """Survival on the grid step, 2·step, … ≤ upper, from below: ``value`` is the largest grid
    amplitude with every smaller one surviving (0 if the first fails), ``first_failure`` the one
    after it (None: all survived), and ``survived_above`` the amplitudes among the ``lookahead``
    grid points past the first failure that survive anyway (survival need not be monotone in the
    amplitude: a bisection can land on either side of such a gap)."""
    grid = step * np.arange(1, int(round(upper / step)) + 1)
    value, first_failure, above, left, evaluations = 0.0, None, [], lookahead, 0
    for x in grid.tolist():
        ok = survives(x)
        evaluations += 1
        if first_failure is None:
            if ok:
                value = x
            else:
                first_failure = x
        else:
            if ok:
                above.append(x)
            left -= 1
        if first_failure is not None and left == 0:
            break
    return {"value": value, "first_failure": first_failure, "survived_above": above, "step": step,
            "lookahead": lookahead, "at_upper": first_failure is None, "evaluations": evaluations}


def poincare_eigenvalue(kind: str, seconds: float) -> dict[str, Any]:
    """Dominant eigenvalue of the return map from perturbed starts (see the module doc)."""
    nominal = walk_once(kind, seconds)["rates_plus"]
    fixed = float(np.mean(nominal[-4:]))  # the settled post-touchdown phase rate, rad/s
    xs, ys, runs = [], [], {}
    for scale in QVEL_SCALES:
        rates = walk_once(kind, seconds, qvel_scale=scale)["rates_plus"]
        runs[str(scale)] = rates
        dev = np.array(rates) - fixed
        for k in range(min(len(dev) - 1, 6)):
            if abs(dev[k]) > 2e-3:  # above the noise of the settled gait
                xs.append(dev[k])
                ys.append(dev[k + 1])
    xs_a, ys_a = np.array(xs), np.array(ys)
    slope = float(xs_a @ ys_a / (xs_a @ xs_a)) if len(xs_a) else None
    return {"eigenvalue": slope, "fixed_rate_plus": fixed, "pairs": len(xs), "runs": runs,
            "nominal": nominal}


def run(quick: bool = False, seed: int = 0) -> dict[str, Any]:
    from biped_env.model.params import RABBIT
    from biped_env.sim.sensors import REALISTIC_NOISE
    from biped_env.walking.env import Biped5WalkEnv
    from biped_env.world.disturbances import PulseTrain, TorsoImpulse
    from biped_env.world.gait import load_gait

    t0 = time.perf_counter()
    gait = load_gait()
    seconds = 3.0 if quick else 10.0
    iterations = 2 if quick else 6
    pulse_step = PULSE_MAX / 2 ** iterations  # the pulse scan's grid: the bisection's resolution
    push_after = 1.0 if quick else PUSH_AFTER
    results: dict[str, Any] = {}
    for kind in CONTROLLERS:
        row: dict[str, Any] = {"name": NAMES[kind]}
        row["walk"] = walk_once(kind, seconds, seed=seed, record=True)
        row["poincare"] = poincare_eigenvalue(kind, 3.0 if quick else 6.0)
        pushes: dict[str, Any] = {}
        for phase in PUSH_PHASES[1:2] if quick else PUSH_PHASES:
            for sign, direction in ((1.0, "forward"), (-1.0, "backward")):
                # A push in step 2 lands about 1 s in; then push_after s must pass without a fall.
                horizon = 1.0 + push_after + gait.step_duration
                # ... and the robot must still be walking: half the orbit's steps after the push.
                min_steps = PUSH_STEP + 1 + int(0.5 * push_after / gait.step_duration)

                def survives(j: float, kind=kind, phase=phase, sign=sign, horizon=horizon,
                             min_steps=min_steps) -> bool:
                    push = TorsoImpulse(impulse=sign * j, duration=PUSH_DURATION, phase=phase, step=PUSH_STEP)
                    return _survives(kind, {"disturbance": push}, horizon, min_steps)

                found = largest_survived(survives, PUSH_MAX, iterations)
                # the bisection assumes survival is monotone in the impulse: check below its result
                checks = PUSH_CHECKS_QUICK if quick else PUSH_CHECKS
                found["below"] = [[f * found["value"], survives(f * found["value"])]
                                  for f in checks if found["value"] > 0]
                pushes[f"{direction}@{phase:g}"] = found
        row["pushes"] = pushes

        def pulses_survive(amplitude: float, kind=kind) -> bool:
            return _survives(kind, {"disturbance": PulseTrain(amplitude=amplitude)}, seconds,
                             int(0.5 * seconds / gait.step_duration))

        lookahead = PULSE_LOOKAHEAD_QUICK if quick else PULSE_LOOKAHEAD
        pulses = scan_survived(pulses_survive, PULSE_MAX, pulse_step, lookahead)
        stress: dict[str, Any] = {"paper_pulses": pulses}
        stress["realistic_noise"] = _summary(walk_once(kind, seconds, seed=seed,
                                                       env_kwargs={"sensor_noise": REALISTIC_NOISE}))
        nominal_env = Biped5WalkEnv()
        for scale in MASS_SCALES:
            stress[f"mass_x{scale:g}"] = _summary(walk_once(
                kind, seconds, seed=seed, env_kwargs={"params": RABBIT.scaled(scale)}, plant_env=nominal_env))
        row["stress"] = stress
        results[kind] = row
        print(f"{NAMES[kind]}: {row['walk']['steps']} steps, {row['walk']['mean_speed_mps']:.3f} m/s, "
              f"λ = {row['poincare']['eigenvalue']}", file=sys.stderr)
    return {
        "what": "Biped5Walk-v0 with each controller at its defaults (from_env), from reset(seed=0)",
        "seed": seed, "quick": quick, "seconds": seconds, "bisection_iterations": iterations,
        "push": {"duration_s": PUSH_DURATION, "step": PUSH_STEP, "max_Ns": PUSH_MAX,
                 "checks": list(PUSH_CHECKS_QUICK if quick else PUSH_CHECKS),
                 "survive_after_s": push_after, "phases": list(PUSH_PHASES[1:2] if quick else PUSH_PHASES)},
        "pulses": {"period_s": 0.5, "duty": 0.1, "max_Nm": PULSE_MAX, "axes": "all five",
                   "grid_Nm": PULSE_MAX / 2 ** iterations,
                   "lookahead": PULSE_LOOKAHEAD_QUICK if quick else PULSE_LOOKAHEAD},
        "orbit": {"step_length_m": gait.step_length, "step_period_s": gait.step_duration,
                  "speed_mps": gait.speed, "poincare_slope": gait.poincare_slope,
                  "peak_torque_nm": gait.peak_torque.tolist(), "cost_of_transport_source": 0.246},
        "controllers": results,
        "versions": versions(),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                    "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None},
        "wall_time_s": time.perf_counter() - t0,
    }


def _summary(res: dict[str, Any]) -> dict[str, Any]:
    keys = ("fell", "fell_at_s", "reason", "time_s", "steps", "mean_speed_mps", "step_length_m",
            "step_period_s", "peak_torque_nm", "cost_of_transport")
    return {k: res[k] for k in keys}






def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.walk",
                "The walking benchmark: Biped5Walk-v0 under PD, AFC-CA, computed torque, sliding mode,\n"
                "DOB, ADRC and TDC: 10 s of walking, the Poincaré map's eigenvalue, the largest push\n"
                "survived by phase, the paper's pulses, sensor noise and mass mismatch. Writes walk.json,\n"
                "walk.png, the walking section of REPORT.md, walk.mp4 and walk_still.png into --out.")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    ap.add_argument("--quick", action="store_true", help="3 s runs and coarse bisections (for CI)")
    ap.add_argument("--no-video", action="store_true", help="do not write walk.mp4 and walk_still.png")
    ap.add_argument("--seed", type=int, default=0, help="seed of every run (reset noise, sensor noise)")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = build_parser()
    args = ap.parse_args(argv)
    from benchmarks.walk.report import plot, update_report

    res = jsonable(run(args.quick, args.seed))
    args.out.mkdir(parents=True, exist_ok=True)
    traces = {kind: res["controllers"][kind]["walk"].pop("trace") for kind in CONTROLLERS}
    (args.out / "walk.json").write_text(json.dumps(res, indent=1))
    plot(res, traces, args.out / "walk.png")
    update_report(res, args.out / "REPORT.md")
    if not args.no_video:
        from biped_env.walking.video import write_walk_comparison

        seconds = 2.0 if args.quick else 6.0
        write_walk_comparison(args.out / "walk.mp4", args.out / "walk_still.png", seconds=seconds,
                              still_at=min(1.6, seconds))
    print(f"wrote {args.out / 'walk.json'} ({res['wall_time_s']:.0f} s)", file=sys.stderr)
    return res


if __name__ == "__main__":
    main()
