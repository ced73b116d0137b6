"""The walking benchmark: Biped5Walk-v0 with PD, AFC-CA, computed torque and the comparators
(sliding mode, DOB, ADRC, TDC).

    python -m benchmarks.walk --out docs/results            # full run (JSON, figure, report, video)
    python -m benchmarks.walk --out /tmp/walk --quick       # tests: short runs, coarse grids
    python -m benchmarks.walk --out docs/results --slope-gaits-only   # only the slope-gait envelopes,
    python -m benchmarks.walk --out docs/results --terrain-cost-only  # or the cost of the ground,
                                                                      # merged into walk.json

For each controller, built with ``from_env`` at its defaults and reset with seed 0:

* **walking**: 10 s from the gait's fixed point: steps, mean speed, step length and period
  against the orbit's (0.373 m, 0.482 s), peak joint torque against the motor limit, cost of
  transport CoT = ∫ Σⱼ |τⱼ·q̇ⱼ| dt / (m·g·distance) (absolute mechanical power of the four
  motors);
* **stability**: the Poincaré return map's dominant eigenvalue, from perturbed starts (the
  start velocity scaled by 0.9 … 1.1), on the **mid-step section** s = 0.5: the phase rate θ̇_p
  where the phase s crosses 0.5 (linear interpolation between the two control steps around the
  crossing), of step k + 1 against step k, a least-squares slope of the deviations from the
  unperturbed run's; at 1 ms and 0.5 ms physics (control at 1 ms), against the data's 0.60.
  Beside it the old section just after the touchdown (θ̇_p⁺), which the impact's one-step
  resolution corrupts (its reading jitters by 0.01 rad/s from the penetration of the step);
* **outcomes**: every run ends **walked** (no fall, and no interval of ``STALL_GAP`` = 2 s,
  about four orbit steps, without a touchdown: from the start, between touchdowns, or from the
  last one to the end; the stepping benchmark's ``STALL_TIME``), **stalled** (no fall, but such
  an interval: upright in double support or standing; ``resumed`` says whether it walked on
  after it) or **fell** (the env terminated);
* **pushes**: forward and backward torso impulses (N·s, over 20 ms) at 25, 50 and 75 % of the
  phase of step 2, scanned on a grid from below (3 s of walking after the push);
* **stress**: the paper's pulses (period 0.5 s, 10 % duty, all five axes) for 10 s, scanned on
  a grid; 10 s with the realistic sensor noise (``biped_env.sim.sensors.REALISTIC_NOISE``); 10 s
  with the robot's masses and inertias ±10 % off the controllers' model (controllers built from
  the nominal env);
* **terrain** (when ``Biped5Walk-v0`` takes ``terrain=``; PD, AFC-CA and computed torque by
  default): slopes uphill and downhill walked for 10 s with the flat gait; an unexpected step down
  and up at x = 1.5 m (6 s); rough ground of a given amplitude (peak to peak, wavelength 0.5 m)
  for 10 s over 10 seeds (a cell's outcome is the worst of its seeds); and today's flat gait for
  10 s on issue #21's terrains (flat, ``Slope(1.0)``, ``Slope(-2.0)``, a 2 cm step down at
  x = 1.5 m, and gravity tilted by +1° and −2° over the flat floor): the outcome, and per settled
  step the length and period, the phase before and after the touchdown, the leg spread at impact
  and the impact's kinetic-energy loss (:func:`gait_on_terrain`);
* **slope gaits** (``slope_gaits``, with the terrain; ``--slope-gaits-only`` merges it into an
  existing walk.json): the steepest slope walked for 10 s uphill with the gait library's steepest
  uphill gait (+4°, 0.75 m/s) and downhill with its steepest downhill gait (−4°, 0.75 m/s), each a
  slope scan (:func:`slope_scan`, the flat gait's) on the same 1° grid up to ``SLOPE_GAIT_MAX``,
  starting at the gait's own slope, the gentler grid slopes walked once each;
* **the cost of the ground** (``terrain_cost``, with the terrain; ``--terrain-cost-only``): one
  env, PD's actions of a 2 s walk replayed through env.step, median of 7, steps per second of
  process CPU, on flat ground, ``Slope(1.0)``, ``Steps([-0.02], [1.5])`` and ``Rough(0.01, 0.5)``,
  on the default (``"switch"``) and the ``"rigid"`` contact, and AFC-CA in closed loop on flat
  ground by the same clock (:func:`terrain_cost`).

Every scan (:func:`scan_outcomes`) goes up its grid from below and reports the largest value with
every smaller grid value walked, the largest with every smaller one upright (walked or stalled),
the first fall, the values past the first fall (up to a lookahead) that were survived anyway, and
the outcome of every cell tried (``marks``: W walked, S stalled, F fell).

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

__all__ = ["main", "run", "walk_once", "largest_survived", "scan_survived", "scan_outcomes", "classify",
           "poincare_eigenvalue", "orbit_cost_of_transport", "source_cost_of_transport", "kinetic_energy",
           "tilt_gravity", "impact_summary", "gait_on_terrain", "slope_scan", "slope_gait_entries",
           "slope_gait_envelope", "slope_gaits_section", "terrain_cost", "merge_sections"]

CONTROLLERS = ("pd", "afc", "ct", "smc", "dob", "adrc", "tdc")
NAMES = {"pd": "PD", "afc": "AFC-CA", "ct": "computed torque", "smc": "sliding mode", "dob": "DOB",
         "adrc": "ADRC", "tdc": "TDC"}
PUSH_PHASES = (0.25, 0.5, 0.75)
PUSH_STEP = 2  # the push comes in step 2 (after two touchdowns: a settled gait)
PUSH_DURATION = 0.02  # s
PUSH_MAX = 40.0  # N·s, the top of the push grid
PUSH_AFTER = 3.0  # s of walking after the push
# The push grid's spacing (N·s) and the grid points scanned past the first fall.
PUSH_GRID, PUSH_GRID_QUICK = 4.0, 20.0
PUSH_LOOKAHEAD, PUSH_LOOKAHEAD_QUICK = 2, 0
PULSE_MAX = 50.0  # N·m, the paper's amplitude
PULSE_GRID, PULSE_GRID_QUICK = 50.0 / 32, 12.5  # N·m
# Grid points scanned past the first fall in the pulse amplitude, for survivals above it.
PULSE_LOOKAHEAD, PULSE_LOOKAHEAD_QUICK = 4, 0
QVEL_SCALES = (0.9, 0.95, 1.05, 1.1)
MASS_SCALES = (0.9, 1.1)
# An interval this long without a touchdown, upright, is a stall (s; ≈ 4 orbit steps of 0.482 s;
# benchmarks.stepping.STALL_TIME).
STALL_GAP = 2.0
OUTCOMES = ("walked", "stalled", "fell")
MARKS = {"walked": "W", "stalled": "S", "fell": "F"}
# The Poincaré section (phase s) and the physics timesteps it is measured at (control at 1 ms).
SECTION_PHASE = 0.5
POINCARE_TIMESTEPS = (0.001, 0.0005)
# Terrain envelopes: controllers, grids (spacing, top), run lengths, the step's position.
TERRAIN_CONTROLLERS = ("pd", "afc", "ct")
SLOPE_GRID, SLOPE_MAX = 1.0, 15.0  # degrees
STEP_GRID, STEP_MAX, STEP_AT, STEP_SECONDS = 0.01, 0.15, 1.5, 6.0  # m, m, m, s
ROUGH_GRID, ROUGH_MAX, ROUGH_WAVELENGTH, ROUGH_SEEDS = 0.01, 0.10, 0.5, 10  # m, m, m, -
TERRAIN_LOOKAHEAD = 1
# The slope-gait envelopes: the library's steepest uphill and downhill gaits at this speed (m/s; its
# fastest at that slope where it has none of this speed), on the flat gait's slope grid.
SLOPE_GAIT_SPEED = 0.75
SLOPE_GAIT_MAX = 25.0  # degrees, the top of their grid (Slope takes |degrees| < 30; the flat gait's is 15°)
# The cost of the ground (:func:`terrain_cost`): each (key, kind, args), PD's actions over COST_SECONDS s
# replayed COST_REPEATS times, on each contact (the default first).
COST_TERRAINS = (("flat", "flat", ()), ("slope", "slope", (1.0,)), ("steps", "steps", (-0.02, 1.5)),
                 ("rough", "rough", (0.01, 0.5)))
COST_SECONDS, COST_REPEATS, COST_CONTACTS = 2.0, 7, ("switch", "rigid")
# Today's flat gait on issue #21's terrains (key, kind, value): flat; real slopes (a tilted plane,
# degrees, uphill positive); a step (m, at STEP_AT); the same slopes by tilting gravity over the
# flat floor (the audit's probe; degrees).
GAIT_TERRAINS = (("flat", "flat", 0.0), ("slope+1", "slope", 1.0), ("slope-2", "slope", -2.0),
                 ("step-0.02", "step", -0.02), ("gravity+1", "gravity", 1.0), ("gravity-2", "gravity", -2.0))


def _controller(kind: Any, env: Any) -> Any:
    """``kind``: a registry name, or a factory env → controller (benchmarks.rl's trained policies)."""
    from controllers import controller_class

    if callable(kind):
        return kind(env)
    return controller_class(kind).from_env(env)  # the registry: pd, afc, ct and the comparators


def kinetic_energy(model: Any, scratch: Any, qpos: np.ndarray, qvel: np.ndarray) -> float:
    """T = ½·q̇ᵀ·M(q)·q̇ (J) of the floating-base model at (qpos, qvel), M MuJoCo's joint-space
    inertia with the motors' armature (the reflected rotor inertia is part of the robot's kinetic
    energy); ``scratch`` is an MjData of ``model`` that this overwrites."""
    import mujoco

    scratch.qpos[:] = qpos
    scratch.qvel[:] = qvel
    mujoco.mj_fwdPosition(model, scratch)  # M(q) into scratch
    mv = np.zeros(model.nv)
    mujoco.mj_mulM(model, scratch, mv, scratch.qvel)  # M·q̇
    return 0.5 * float(scratch.qvel @ mv)  # T = ½·q̇ᵀ·M·q̇


def tilt_gravity(env: Any, degrees: float) -> None:
    """Tilt the env's gravity by ``degrees`` in the sagittal plane (uphill positive), the floor
    unchanged: g = (−g·sin a, 0, −g·cos a): the outside audit's slope probe (the env itself walks
    slopes, slope gaits included, on the real ``Slope`` terrain with gravity vertical)."""
    import math

    g, a = float(np.linalg.norm(env.model.opt.gravity)), math.radians(degrees)
    env.model.opt.gravity[:] = (-g * math.sin(a), 0.0, -g * math.cos(a))


def walk_once(kind: str, seconds: float, *, env_kwargs: dict | None = None, plant_env: Any = None,
              seed: int = 0, qvel_scale: float = 1.0, record: bool = False, impacts: bool = False,
              gravity_tilt_deg: float = 0.0) -> dict[str, Any]:
    """One walk of ``seconds`` s; the controller is built from ``plant_env`` (default: the env).
    ``impacts``: also record each touchdown (``impacts`` of the result: time, step length and period,
    the phase s before and after, the leg spread at impact, the kinetic energy :func:`kinetic_energy`
    before the touchdown's step and one step after it);
    ``gravity_tilt_deg``: tilt gravity by it (:func:`tilt_gravity`) after the env is built."""
    import mujoco

    from biped_env import metrics
    from biped_env.walking.env import Biped5WalkEnv

    env = Biped5WalkEnv(**(env_kwargs or {}))
    if gravity_tilt_deg:
        tilt_gravity(env, gravity_tilt_deg)
    ctrl = _controller(kind, plant_env if plant_env is not None else env)
    obs, _ = env.reset(seed=seed, options={"qvel_scale": qvel_scale})
    ctrl.reset()
    scratch = mujoco.MjData(env.model) if impacts else None
    before = (env.data.qpos.copy(), env.data.qvel.copy())  # the state before the current step
    prev_phase, pending, impact_rows = None, None, []
    steps = int(round(seconds / env.dt))
    lengths, durations, rates_plus, rates_mid, touchdowns = [], [], [], [], []
    prev_s, prev_rate, prev_stance = None, 0.0, None
    peak = np.zeros(4)
    work = 0.0
    trace: dict[str, list] = {"t": [], "vx": [], "phase": [], "stance": [], "tau": []}
    info: dict[str, Any] = {"termination_reason": None, "time": 0.0}
    fell_at = None
    for _ in range(steps):
        action = ctrl(obs)
        obs, _, terminated, _, info = env.step(action)
        if impacts:
            if pending is not None:  # one step after the touchdown's step: the impact is over
                pending["ke_after_j"] = kinetic_energy(env.model, scratch, env.data.qpos, env.data.qvel)
                impact_rows.append(pending)
                pending = None
            if info["touchdown"]:
                th = obs["theta"]  # relabelled: θ1, θ2 the new stance leg's shank and thigh
                pending = {
                    "time_s": float(info["time"]), "step_length_m": float(info["step_length"]),
                    "step_period_s": float(info["step_duration"]),
                    "phase_before": prev_phase, "phase_after": float(info["phase"]),
                    # the angle between the lines foot → hip of the two legs (femur = tibia:
                    # a leg's line is at (θ_shank + θ_thigh)/2 from the vertical), rad
                    "leg_spread_rad": abs(0.5 * float(th[0] + th[1]) - 0.5 * float(th[3] + th[4])),
                    "ke_before_j": kinetic_energy(env.model, scratch, *before),
                }
            prev_phase = float(info["phase"])
            before = (env.data.qpos.copy(), env.data.qvel.copy())
        tau = info["joint_torque"]
        np.maximum(peak, np.abs(tau), out=peak)
        td = obs["theta_dot"]
        work += float(metrics.joint_power(tau, td)) * env.dt  # Σ|τ·q̇| over the chain's joint rates
        rate = 0.5 * (td[0] + td[1])  # θ̇_p = (θ̇1 + θ̇2)/2, rad/s
        s_now, stance = float(obs["phase"][0]), int(obs["stance"][0])
        if prev_s is not None and stance == prev_stance and prev_s < SECTION_PHASE <= s_now:
            # the mid-step section: θ̇_p at s = 0.5, linear in s between the two control steps
            w = (SECTION_PHASE - prev_s) / (s_now - prev_s)
            rates_mid.append(prev_rate + w * (rate - prev_rate))
        prev_s, prev_rate, prev_stance = s_now, rate, stance
        if info["touchdown"]:
            lengths.append(info["step_length"])
            durations.append(info["step_duration"])
            rates_plus.append(rate)  # θ̇_p just after the touchdown
            touchdowns.append(float(info["time"]))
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
        "cost_of_transport": metrics.cost_of_transport(work, mass, env.plant.gravity, distance),
        "rates_plus": rates_plus, "rates_mid": rates_mid, "touchdown_times": touchdowns,
        "trace": trace if record else None, "impacts": impact_rows if impacts else None,
    }


def classify(res: dict[str, Any], gap: float = STALL_GAP) -> dict[str, Any]:
    """The outcome of a run of :func:`walk_once`: "fell" (terminated), "stalled" (no fall, but an
    interval ≥ ``gap`` s without a touchdown: from the start, between two touchdowns, or from the
    last one to the end of the run) or "walked"; ``longest_gap_s`` that interval (s), ``resumed``
    whether touchdowns followed it (the robot stood, then walked on)."""
    times = [0.0, *res["touchdown_times"], float(res["time_s"])]
    gaps = np.diff(times)
    k = int(np.argmax(gaps))
    longest = float(gaps[k])
    if res["fell"]:
        outcome = "fell"
    else:
        outcome = "stalled" if longest >= gap else "walked"
    return {"outcome": outcome, "longest_gap_s": longest, "resumed": bool(k < len(gaps) - 1),
            "fell_at_s": res["fell_at_s"], "steps": res["steps"]}


def _outcome(kind: str, env_kwargs: dict, seconds: float, seed: int = 0) -> dict[str, Any]:
    """:func:`classify` of one :func:`walk_once`."""
    return classify(walk_once(kind, seconds, env_kwargs=env_kwargs, seed=seed))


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


def scan_outcomes(outcome, grid: Any, lookahead: int) -> dict[str, Any]:
    """Outcomes on ``grid`` (increasing values), from below. ``outcome(x)`` gives a dict with an
    "outcome" of :data:`OUTCOMES`. ``walked`` is the largest grid value with it and every smaller
    one walked, ``value`` the largest with every smaller one upright (walked or stalled; 0 if the
    first falls), ``first_failure`` the first fall (None: none), ``first_stall`` the first stall,
    ``survived_above`` the values among the ``lookahead`` grid points past the first fall that were
    survived anyway, ``cells`` [value, outcome] of every value tried, ``marks`` their letters
    (W walked, S stalled, F fell)."""
    walked, value, first_fall, first_stall, above, left = 0.0, 0.0, None, None, [], lookahead
    cells, details = [], []
    walking = True
    for x in [float(v) for v in grid]:
        got = outcome(x)
        o = got["outcome"]
        if o not in OUTCOMES:
            raise ValueError(f"outcome: must be one of {OUTCOMES}, got {o!r}")
        cells.append([x, o])
        details.append(got)
        if first_fall is None:
            if o == "fell":
                first_fall = x
            else:
                value = x
                if o == "stalled" and first_stall is None:
                    first_stall = x
                walking = walking and o == "walked"
                if walking:
                    walked = x
        else:
            if o != "fell":
                above.append(x)
            left -= 1
        if first_fall is not None and left <= 0:
            break
    return {"value": value, "walked": walked, "first_failure": first_fall, "first_stall": first_stall,
            "survived_above": above, "lookahead": lookahead, "at_upper": first_fall is None,
            "evaluations": len(cells), "cells": cells, "marks": "".join(MARKS[o] for _, o in cells),
            "details": details}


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


def _slope(runs: dict[str, list[float]], fixed: float) -> tuple[float | None, int]:
    """Least-squares slope through the origin of deviation k + 1 against deviation k (the first
    six steps of each perturbed run, deviations above 2e-3 rad/s: the settled gait's noise)."""
    xs, ys = [], []
    for rates in runs.values():
        dev = np.array(rates) - fixed
        for k in range(min(len(dev) - 1, 6)):
            if abs(dev[k]) > 2e-3:
                xs.append(dev[k])
                ys.append(dev[k + 1])
    xs_a, ys_a = np.array(xs), np.array(ys)
    return (float(xs_a @ ys_a / (xs_a @ xs_a)) if len(xs_a) else None), len(xs)


def poincare_eigenvalue(kind: str, seconds: float, env_kwargs: dict | None = None) -> dict[str, Any]:
    """Dominant eigenvalue of the return map from perturbed starts (see the module doc), on the
    mid-step section (``mid_step``: θ̇_p at s = 0.5) and just after the touchdown (``impact``:
    θ̇_p⁺); ``eigenvalue`` is the mid-step one."""
    nominal = walk_once(kind, seconds, env_kwargs=env_kwargs)
    perturbed = {str(scale): walk_once(kind, seconds, env_kwargs=env_kwargs, qvel_scale=scale)
                 for scale in QVEL_SCALES}
    out: dict[str, Any] = {}
    for section, key in (("mid_step", "rates_mid"), ("impact", "rates_plus")):
        fixed = float(np.mean(nominal[key][-4:]))  # the settled rate on the section, rad/s
        runs = {scale: res[key] for scale, res in perturbed.items()}
        slope, pairs = _slope(runs, fixed)
        out[section] = {"eigenvalue": slope, "fixed_rate": fixed, "pairs": pairs, "runs": runs,
                        "nominal": nominal[key]}
    out["eigenvalue"] = out["mid_step"]["eigenvalue"]
    return out


def orbit_cost_of_transport(gait: Any, mass: float, gravity: float) -> float:
    """CoT of the tracked orbit (``hzd_orbit_full_dynamics``) by the benchmark's formula:
    ∫ Σⱼ |τⱼ·q̇ⱼ| dt / (m·g·L) over one step (trapezoid on the orbit's samples; τ in N·m, q̇ of the
    four joints in rad/s, m in kg, g in m/s², L the step length in m)."""
    power = np.abs(gait.orbit_tau * gait.orbit_dq[:, 3:]).sum(axis=1)  # Σⱼ |τⱼ·q̇ⱼ|, W
    return float(np.trapezoid(power, gait.orbit_t) / (mass * gravity * gait.step_length))


def source_cost_of_transport(mass: float, gravity: float) -> float:
    """The same CoT of the gait file's FROST source step (its top-level t, dq, tau and
    step length)."""
    from biped_env.model.mjcf import asset_path
    from biped_env.world.gait import GAIT_FILE

    data = json.loads(Path(asset_path(GAIT_FILE)).read_text(encoding="utf-8"))
    power = np.abs(np.array(data["tau"]) * np.array(data["dq"])[:, 3:]).sum(axis=1)
    return float(np.trapezoid(power, np.array(data["t"])) / (mass * gravity * data["step"]["length_m"]))


def terrain_available() -> bool:
    """Whether ``Biped5Walk-v0`` takes ``terrain=`` (the terrain envelopes need it)."""
    import inspect

    from biped_env.walking.env import Biped5WalkEnv

    return "terrain" in inspect.signature(Biped5WalkEnv.__init__).parameters


def _grid(step: float, top: float) -> list[float]:
    return (step * np.arange(1, int(round(top / step)) + 1)).tolist()


def slope_scan(kind: str, sign: float, seconds: float, grid_deg: float = SLOPE_GRID,
               gait: str | None = None, start_deg: float | None = None,
               max_deg: float = SLOPE_MAX) -> dict[str, Any]:
    """The slope envelope's :func:`scan_outcomes` (one source for the flat gait's and the slope
    gaits'): ``Slope(sign·d)`` for d = grid_deg, 2·grid_deg, … ≤ ``max_deg`` (degrees; sign +1
    uphill, −1 downhill), each a ``seconds`` s walk from reset(seed=0), TERRAIN_LOOKAHEAD grid
    values past the first fall; ``gait``: the env's ``gait=`` (a library file; None: the flat
    default). ``start_deg``: the scan goes up from this grid value (a slope gait's own slope), and
    each grid value below it is walked once too, into ``gentler`` (``cells``, ``marks``,
    ``details``, as a scan's): a slope gait need not walk gentler ground, so its envelope is
    scanned from the slope it was made for. A slope gait off its own slope warns
    (``check_gait_slope``): the scan means it, so the warning is silenced here."""
    import warnings

    from biped_env.world.terrain import Slope

    extra = {} if gait is None else {"gait": gait}

    def outcome(d: float) -> dict[str, Any]:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="terrain: the gait was made for", category=UserWarning)
            return _outcome(kind, {**extra, "terrain": Slope(sign * d)}, seconds)

    grid = _grid(grid_deg, max_deg)
    if start_deg is None:
        return scan_outcomes(outcome, grid, TERRAIN_LOOKAHEAD)
    below = [x for x in grid if x < start_deg - 1e-9]
    scan = scan_outcomes(outcome, [x for x in grid if x >= start_deg - 1e-9], TERRAIN_LOOKAHEAD)
    details = [outcome(x) for x in below]
    scan["start"] = start_deg
    scan["gentler"] = {"cells": [[x, d["outcome"]] for x, d in zip(below, details, strict=True)],
                       "marks": "".join(MARKS[d["outcome"]] for d in details), "details": details}
    return scan


def terrain_envelope(kind: str, quick: bool = False) -> dict[str, Any]:
    """Slopes up and down, a step down and up at x = STEP_AT, rough ground over ROUGH_SEEDS seeds
    (see the module doc), each a :func:`scan_outcomes`."""
    from biped_env.world.terrain import Rough, Steps

    seconds = 3.0 if quick else 10.0
    step_seconds = 3.0 if quick else STEP_SECONDS
    seeds = 2 if quick else ROUGH_SEEDS
    scale = 4 if quick else 1  # quick: a coarser grid
    out: dict[str, Any] = {}
    for sign, name in ((1.0, "uphill_deg"), (-1.0, "downhill_deg")):
        out[name] = slope_scan(kind, sign, seconds, scale * SLOPE_GRID)
    for sign, name in ((-1.0, "step_down_m"), (1.0, "step_up_m")):
        out[name] = scan_outcomes(
            lambda h, sign=sign: _outcome(kind, {"terrain": Steps([sign * h], [STEP_AT])}, step_seconds),
            _grid(scale * STEP_GRID, STEP_MAX), TERRAIN_LOOKAHEAD)

    def rough(amplitude: float) -> dict[str, Any]:
        """The worst outcome over the seeds (stops at the first fall)."""
        per_seed = []
        for seed in range(seeds):
            per_seed.append(_outcome(kind, {"terrain": Rough(amplitude, ROUGH_WAVELENGTH)}, seconds, seed))
            if per_seed[-1]["outcome"] == "fell":
                break
        worst = max((r["outcome"] for r in per_seed), key=OUTCOMES.index)
        return {"outcome": worst, "seeds": [r["outcome"] for r in per_seed]}

    out["rough_m"] = scan_outcomes(rough, _grid(scale * ROUGH_GRID, ROUGH_MAX), TERRAIN_LOOKAHEAD)
    out["rough_m"]["seeds"] = seeds
    out["seconds"], out["step_seconds"] = seconds, step_seconds
    return out


def slope_gait_entries(speed: float = SLOPE_GAIT_SPEED) -> dict[str, Any]:
    """The gait library's steepest uphill and steepest downhill gait (``biped_env.gaits``), each at
    ``speed`` (m/s) where the library has it at that slope, else its fastest there: {"uphill":
    entry, "downhill": entry}, a direction left out when the library has no gait of that sign."""
    from biped_env.gaits.library import gait_library

    out: dict[str, Any] = {}
    entries = gait_library()
    for name, sign in (("uphill", 1.0), ("downhill", -1.0)):
        signed = [e for e in entries if sign * e.slope_deg > 0]
        if not signed:
            continue
        steepest = max(sign * e.slope_deg for e in signed)
        at = [e for e in signed if sign * e.slope_deg == steepest]
        exact = [e for e in at if abs(e.speed - speed) < 1e-9]
        out[name] = exact[0] if exact else max(at, key=lambda e: e.speed)
    return out


def slope_gait_envelope(kind: str, quick: bool = False) -> dict[str, Any]:
    """The steepest slope walked uphill with the library's steepest uphill gait and downhill with its
    steepest downhill gait (:func:`slope_gait_entries`): :func:`slope_scan` with ``gait=`` that
    file, up from the gait's own slope to SLOPE_GAIT_MAX (the gentler grid values walked once each),
    10 s walks (quick: 3 s, a 4° grid); ``uphill_deg`` / ``downhill_deg`` (absent when the library
    has no such gait)."""
    seconds = 3.0 if quick else 10.0
    grid = SLOPE_GRID * (4 if quick else 1)
    out: dict[str, Any] = {}
    for direction, entry in slope_gait_entries().items():
        sign = 1.0 if direction == "uphill" else -1.0
        out[f"{direction}_deg"] = slope_scan(kind, sign, seconds, grid, gait=str(entry.path),
                                             start_deg=abs(entry.slope_deg), max_deg=SLOPE_GAIT_MAX)
    return out


def slope_gaits_section(controllers: tuple[str, ...] = TERRAIN_CONTROLLERS, quick: bool = False,
                        seed: int = 0) -> dict[str, Any]:
    """walk.json's ``slope_gaits`` section: :func:`slope_gait_envelope` of each controller, with the
    gaits used, the grid, seed, versions, machine load and wall time (runnable on its own:
    ``--slope-gaits-only``)."""
    t0 = time.perf_counter()
    load_before = os.getloadavg() if hasattr(os, "getloadavg") else None
    gaits = {d: {"file": e.path.name, "speed_mps": e.speed, "slope_deg": e.slope_deg}
             for d, e in slope_gait_entries().items()}
    rows = {}
    for kind in controllers:
        rows[kind] = {"name": NAMES[kind], **slope_gait_envelope(kind, quick)}
        print(f"slope gaits, {NAMES[kind]}: " + ", ".join(
            f"{k} {v['marks']}" for k, v in rows[kind].items() if k != "name"), file=sys.stderr)
    return {
        "what": "the steepest slope walked from reset(seed=0) with the gait library's steepest uphill and "
                "downhill gaits (env gait=<file>, terrain=Slope(d)), a grid scan from below starting at "
                "the gait's own slope; the gentler grid slopes walked once each",
        "seed": seed, "quick": quick, "seconds": 3.0 if quick else 10.0,
        "grid_deg": SLOPE_GRID * (4 if quick else 1), "max_deg": SLOPE_GAIT_MAX,
        "lookahead": TERRAIN_LOOKAHEAD,
        "gaits": gaits, "controllers": rows, "versions": versions(),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                    "load_average_before": load_before,
                    "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None},
        "wall_time_s": time.perf_counter() - t0,
    }


def _replay_rate(env: Any, actions: np.ndarray, seed: int) -> float:
    """env.step calls per second of process CPU (time.process_time) over ``actions`` from
    reset(seed)."""
    env.reset(seed=seed)
    step = env.step
    start = time.process_time()
    for a in actions:
        step(a)
    return len(actions) / (time.process_time() - start)


def _closed_loop_rate(kind: str, env_kwargs: dict, steps: int, seed: int) -> float:
    """Control steps per second of process CPU of env + controller ``kind`` (one env)."""
    from biped_env.walking.env import Biped5WalkEnv

    env = Biped5WalkEnv(**env_kwargs)
    ctrl = _controller(kind, env)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    start = time.process_time()
    for _ in range(steps):
        obs, _, terminated, _, _ = env.step(ctrl(obs))
        if terminated:
            raise RuntimeError(f"the {NAMES[kind]} closed-loop walk fell")
    return steps / (time.process_time() - start)


def _median(samples: list[float]) -> dict[str, Any]:
    return {"median": float(np.median(samples)), "min": float(np.min(samples)),
            "max": float(np.max(samples)), "samples": [float(x) for x in samples]}


def _cost_terrains() -> list[tuple[str, Any]]:
    """(key, terrain) of :data:`COST_TERRAINS`."""
    from biped_env.world.terrain import Flat, Rough, Slope, Steps

    make = {"flat": lambda: Flat(), "slope": lambda d: Slope(d), "steps": lambda h, x: Steps([h], [x]),
            "rough": lambda a, w: Rough(a, w)}
    return [(key, make[what](*args)) for key, what, args in COST_TERRAINS]


def terrain_cost(seed: int = 0, seconds: float = COST_SECONDS, repeats: int = COST_REPEATS,
                 contacts: tuple[str, ...] = COST_CONTACTS) -> dict[str, Any]:
    """walk.json's ``terrain_cost`` section: what the ground costs one env. For each contact
    (``foot_pad``) and each of :data:`COST_TERRAINS`: PD's actions of a ``seconds`` s walk from
    reset(seed) on that ground, replayed through env.step ``repeats`` times, steps per second of
    process CPU (the median and its spread), and the change against flat ground of the same
    contact (%); beside it AFC-CA in closed loop on flat ground by the same clock. Runnable on its
    own (``--terrain-cost-only``)."""
    from biped_env.walking.env import Biped5WalkEnv

    t0 = time.perf_counter()
    load_before = os.getloadavg() if hasattr(os, "getloadavg") else None
    steps = int(round(seconds / 0.001))
    rows: dict[str, Any] = {}
    for contact in contacts:
        row: dict[str, Any] = {}
        for key, terrain in _cost_terrains():
            env = Biped5WalkEnv(terrain=terrain, foot_pad=contact)
            ctrl = _controller("pd", env)
            obs, _ = env.reset(seed=seed)
            ctrl.reset()
            actions = np.empty((steps, 4))
            for k in range(steps):
                actions[k] = ctrl(obs)
                obs, _, terminated, _, _ = env.step(actions[k])
                if terminated:
                    raise RuntimeError(f"terrain_cost: PD fell on {terrain!r} ({contact}); "
                                       "the replay needs a walk")
            row[key] = {"terrain": repr(terrain),
                        "steps_per_s": _median([_replay_rate(env, actions, seed) for _ in range(repeats)])}
        flat = row["flat"]["steps_per_s"]["median"]
        for value in row.values():
            value["vs_flat_pct"] = 100.0 * (value["steps_per_s"]["median"] / flat - 1.0)
        row["afc_closed_loop_flat"] = {"steps_per_s": _median(
            [_closed_loop_rate("afc", {"foot_pad": contact}, steps, seed) for _ in range(repeats)])}
        rows[contact] = row
        print(f"terrain cost ({contact}): " + ", ".join(
            f"{k} {v['steps_per_s']['median'] / 1e3:.1f} k/s" for k, v in row.items()), file=sys.stderr)
    return {
        "what": "one Biped5WalkEnv: PD's actions replayed through env.step (the median over the repeats "
                "of steps per second of process CPU), per contact and terrain; AFC-CA in closed loop on "
                "flat ground",
        "seed": seed, "seconds": seconds, "steps": steps, "repeats": repeats, "clock": "time.process_time",
        "default_contact": contacts[0], "terrains": [[k, repr(t)] for k, t in _cost_terrains()],
        "contacts": rows, "versions": versions(),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                    "load_average_before": load_before,
                    "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None},
        "wall_time_s": time.perf_counter() - t0,
    }


def _terrain_cases() -> list[tuple[str, dict[str, Any], float]]:
    """(key, env_kwargs, gravity tilt in degrees) of :data:`GAIT_TERRAINS`."""
    from biped_env.world.terrain import Slope, Steps

    cases = []
    for key, what, value in GAIT_TERRAINS:
        if what == "flat":
            cases.append((key, {}, 0.0))
        elif what == "slope":
            cases.append((key, {"terrain": Slope(value)}, 0.0))
        elif what == "step":
            cases.append((key, {"terrain": Steps([value], [STEP_AT])}, 0.0))
        else:  # "gravity": the flat floor, gravity tilted by value degrees
            cases.append((key, {}, value))
    return cases


def impact_summary(rows: list[dict[str, Any]], settled_from: int = 2) -> dict[str, Any]:
    """Means over the touchdowns from the ``settled_from``-th on (the start's transient left out) of
    :func:`walk_once`'s ``impacts``: step length L (m) and period T (s), the phase s just before
    (``phase_before``) and just after (``phase_after``) each touchdown, the leg spread at impact (rad),
    the kinetic energy just before (``ke_before_j``) and the loss over the impact
    (``ke_loss_j`` = T⁻ − T⁺, J per step; T⁺ one 1 ms step after the touchdown's step), its fraction
    of T⁻, and the loss per second (ΔT/T_step, W) and per metre (ΔT/L, J/m)."""
    rows = rows[settled_from:] if len(rows) > settled_from + 2 else rows
    if not rows:
        return {"steps": 0}

    def mean(key: str) -> float:
        return float(np.mean([r[key] for r in rows]))

    loss = np.array([r["ke_before_j"] - r["ke_after_j"] for r in rows])
    out = {k: mean(k) for k in ("step_length_m", "step_period_s", "phase_before", "phase_after",
                                "leg_spread_rad", "ke_before_j", "ke_after_j")}
    out.update({
        "steps": len(rows), "ke_loss_j": float(loss.mean()),
        "ke_loss_fraction": float(np.mean(loss / np.array([r["ke_before_j"] for r in rows]))),
        "ke_loss_per_s_w": float(loss.mean() / out["step_period_s"]),
        "ke_loss_per_m_j": float(loss.mean() / out["step_length_m"]),
        "speed_l_over_t_mps": out["step_length_m"] / out["step_period_s"],
    })
    return out


def gait_on_terrain(kind: str, quick: bool = False) -> dict[str, Any]:
    """Today's flat gait for 10 s from reset(seed=0) on each of :data:`GAIT_TERRAINS` (issue #21's
    slopes and step-down, and the same slopes by tilting gravity over the flat floor): the outcome,
    distance, touchdowns, speed, and :func:`impact_summary` of its steps."""
    seconds = 3.0 if quick else 10.0
    out: dict[str, Any] = {}
    for key, env_kwargs, tilt in _terrain_cases():
        res = walk_once(kind, seconds, env_kwargs=env_kwargs, impacts=True, gravity_tilt_deg=tilt)
        mid = np.array(res["rates_mid"][2:] or res["rates_mid"] or [np.nan])
        out[key] = {**classify(res), "distance_m": res["distance_m"], "mean_speed_mps": res["mean_speed_mps"],
                    "time_s": res["time_s"], "mid_step_rate": float(np.mean(mid)),
                    "cost_of_transport": res["cost_of_transport"],
                    **{f"impact_{k}": v for k, v in impact_summary(res["impacts"]).items()}}
    return out


def _timestep_key(timestep: float) -> str:
    return f"{timestep * 1e3:g}ms"


def run(quick: bool = False, seed: int = 0, terrain: bool = True,
        terrain_controllers: tuple[str, ...] = TERRAIN_CONTROLLERS,
        controllers: tuple[str, ...] = CONTROLLERS) -> dict[str, Any]:
    from biped_env.model.params import RABBIT
    from biped_env.sim.sensors import REALISTIC_NOISE
    from biped_env.walking.env import Biped5WalkEnv
    from biped_env.world.disturbances import PulseTrain, TorsoImpulse
    from biped_env.world.gait import load_gait

    t0 = time.perf_counter()
    gait = load_gait()
    seconds = 3.0 if quick else 10.0
    push_after = 1.0 if quick else PUSH_AFTER
    push_grid = _grid(PUSH_GRID_QUICK if quick else PUSH_GRID, PUSH_MAX)
    push_lookahead = PUSH_LOOKAHEAD_QUICK if quick else PUSH_LOOKAHEAD
    pulse_grid = _grid(PULSE_GRID_QUICK if quick else PULSE_GRID, PULSE_MAX)
    pulse_lookahead = PULSE_LOOKAHEAD_QUICK if quick else PULSE_LOOKAHEAD
    phases = PUSH_PHASES[1:2] if quick else PUSH_PHASES
    with_terrain = terrain and terrain_available()
    results: dict[str, Any] = {}
    for kind in controllers:
        row: dict[str, Any] = {"name": NAMES[kind]}
        row["walk"] = walk_once(kind, seconds, seed=seed, record=True)
        row["walk"].update(classify(row["walk"]))
        poincare_seconds = 3.0 if quick else 6.0
        sections = {_timestep_key(ts): poincare_eigenvalue(
            kind, poincare_seconds, None if ts == 0.001 else {"timestep": ts, "control_period": 0.001})
            for ts in POINCARE_TIMESTEPS}
        row["poincare"] = {"eigenvalue": sections[_timestep_key(POINCARE_TIMESTEPS[0])]["eigenvalue"],
                           "section_phase": SECTION_PHASE, "by_timestep": sections}
        pushes: dict[str, Any] = {}
        # A push in step 2 lands about 1 s in; then push_after s of walking follow.
        horizon = 1.0 + push_after + gait.step_duration
        for phase in phases:
            for sign, direction in ((1.0, "forward"), (-1.0, "backward")):
                def pushed(j: float, kind=kind, phase=phase, sign=sign, horizon=horizon) -> dict[str, Any]:
                    push = TorsoImpulse(impulse=sign * j, duration=PUSH_DURATION, phase=phase, step=PUSH_STEP)
                    return _outcome(kind, {"disturbance": push}, horizon)

                pushes[f"{direction}@{phase:g}"] = scan_outcomes(pushed, push_grid, push_lookahead)
        row["pushes"] = pushes

        def pulsed(amplitude: float, kind=kind) -> dict[str, Any]:
            return _outcome(kind, {"disturbance": PulseTrain(amplitude=amplitude)}, seconds)

        pulses = scan_outcomes(pulsed, pulse_grid, pulse_lookahead)
        pulses["step"] = pulse_grid[0]
        stress: dict[str, Any] = {"paper_pulses": pulses}
        stress["realistic_noise"] = _summary(walk_once(kind, seconds, seed=seed,
                                                       env_kwargs={"sensor_noise": REALISTIC_NOISE}))
        nominal_env = Biped5WalkEnv()
        for scale in MASS_SCALES:
            stress[f"mass_x{scale:g}"] = _summary(walk_once(
                kind, seconds, seed=seed, env_kwargs={"params": RABBIT.scaled(scale)}, plant_env=nominal_env))
        row["stress"] = stress
        if with_terrain and kind in terrain_controllers:
            row["gait_on_terrain"] = gait_on_terrain(kind, quick)
            row["terrain"] = terrain_envelope(kind, quick)
        results[kind] = row
        print(f"{NAMES[kind]}: {row['walk']['steps']} steps, {row['walk']['mean_speed_mps']:.3f} m/s, "
              f"λ(s = 0.5) = {row['poincare']['eigenvalue']} ({time.perf_counter() - t0:.0f} s)",
              file=sys.stderr)
    mass, gravity = RABBIT.total_mass, float(Biped5WalkEnv().plant.gravity)
    sections: dict[str, Any] = {}
    if with_terrain:
        sections["slope_gaits"] = slope_gaits_section(
            tuple(k for k in terrain_controllers if k in controllers), quick, seed)
        sections["terrain_cost"] = terrain_cost(seed, *((0.5, 3) if quick else (COST_SECONDS, COST_REPEATS)))
    return {
        "what": "Biped5Walk-v0 with each controller at its defaults (from_env), from reset(seed=0)",
        "seed": seed, "quick": quick, "seconds": seconds,
        "outcomes": {"stall_gap_s": STALL_GAP, "marks": MARKS},
        "poincare": {"section_phase": SECTION_PHASE, "timesteps_s": list(POINCARE_TIMESTEPS),
                     "control_period_s": 0.001, "qvel_scales": list(QVEL_SCALES),
                     "seconds": 3.0 if quick else 6.0},
        "push": {"duration_s": PUSH_DURATION, "step": PUSH_STEP, "max_Ns": PUSH_MAX,
                 "grid_Ns": push_grid[0], "lookahead": push_lookahead,
                 "after_s": push_after, "phases": list(phases)},
        "pulses": {"period_s": 0.5, "duty": 0.1, "max_Nm": PULSE_MAX, "axes": "all five",
                   "grid_Nm": pulse_grid[0], "lookahead": pulse_lookahead},
        "terrain": {"available": terrain_available(), "run": with_terrain,
                    "controllers": list(terrain_controllers) if with_terrain else [],
                    "slope_grid_deg": SLOPE_GRID * (4 if quick else 1), "slope_max_deg": SLOPE_MAX,
                    "step_grid_m": STEP_GRID * (4 if quick else 1), "step_max_m": STEP_MAX,
                    "step_at_m": STEP_AT, "step_seconds": 3.0 if quick else STEP_SECONDS,
                    "rough_grid_m": ROUGH_GRID * (4 if quick else 1), "rough_max_m": ROUGH_MAX,
                    "rough_wavelength_m": ROUGH_WAVELENGTH, "rough_seeds": 2 if quick else ROUGH_SEEDS,
                    "lookahead": TERRAIN_LOOKAHEAD,
                    "gait_terrains": [list(c) for c in GAIT_TERRAINS],
                    "gait_seconds": 3.0 if quick else 10.0},
        "orbit": {"step_length_m": gait.step_length, "step_period_s": gait.step_duration,
                  "speed_mps": gait.speed, "poincare_slope": gait.poincare_slope,
                  "peak_torque_nm": gait.peak_torque.tolist(),
                  "cost_of_transport": orbit_cost_of_transport(gait, mass, gravity),
                  "cost_of_transport_source": source_cost_of_transport(mass, gravity)},
        "controllers": results,
        **sections,
        "versions": versions(),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                    "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None},
        "wall_time_s": time.perf_counter() - t0,
    }


def _summary(res: dict[str, Any]) -> dict[str, Any]:
    keys = ("fell", "fell_at_s", "reason", "time_s", "steps", "mean_speed_mps", "step_length_m",
            "step_period_s", "peak_torque_nm", "cost_of_transport")
    return {**{k: res[k] for k in keys}, **classify(res)}






def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.walk",
                "The walking benchmark: Biped5Walk-v0 under PD, AFC-CA, computed torque, sliding mode,\n"
                "DOB, ADRC and TDC: 10 s of walking, the Poincaré map's eigenvalue at mid-step (1 and\n"
                "0.5 ms physics), push and pulse grid scans and (with terrain=) terrain envelopes, each\n"
                "run marked walked, stalled or fell, sensor noise and mass mismatch. Writes walk.json,\n"
                "walk.png, the walking section of REPORT.md, walk.mp4 and walk_still.png into --out.")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results)")
    ap.add_argument("--quick", action="store_true",
                    help="3 s runs and coarse grids, for tests (default: off, the full grids)")
    ap.add_argument("--no-video", action="store_true",
                    help="do not write walk.mp4 and walk_still.png (default: off, they are written)")
    ap.add_argument("--seed", type=int, default=0,
                    help="seed of every run (reset noise, sensor noise) (default: 0)")
    ap.add_argument("--no-terrain", action="store_true",
                    help="skip the terrain envelopes (default: off: they run when Biped5Walk-v0 "
                         "takes terrain=)")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS),
                    help=f"comma-separated controllers to run, of {','.join(CONTROLLERS)} (default: all)")
    ap.add_argument("--terrain-controllers", default=",".join(TERRAIN_CONTROLLERS),
                    help="comma-separated controllers of the terrain envelopes, of "
                         f"{','.join(CONTROLLERS)} (default: {','.join(TERRAIN_CONTROLLERS)})")
    ap.add_argument("--slope-gaits-only", action="store_true",
                    help="measure only the slope-gait envelopes (the --terrain-controllers) into the "
                         "existing walk.json of --out, and rewrite its REPORT.md section (default: off)")
    ap.add_argument("--terrain-cost-only", action="store_true",
                    help="measure only the cost of the ground (steps/s per terrain and contact) into the "
                         "existing walk.json of --out, and rewrite its REPORT.md section (default: off)")
    return ap


def merge_sections(out: Path, sections: dict[str, Any]) -> dict[str, Any]:
    """Put ``sections`` (jsonable) into ``out``/walk.json in place of those keys, write it back and
    rewrite the walking section of ``out``/REPORT.md; the rest of the file is kept as it is."""
    from benchmarks.walk.report import update_report

    path = out / "walk.json"
    res = json.loads(path.read_text())
    res.update(sections)
    path.write_text(json.dumps(res, indent=1))
    update_report(res, out / "REPORT.md")
    return res


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = build_parser()
    args = ap.parse_args(argv)
    chosen = {}
    for flag in ("controllers", "terrain_controllers"):
        chosen[flag] = tuple(k for k in getattr(args, flag).split(",") if k)
        unknown = [k for k in chosen[flag] if k not in CONTROLLERS]
        if unknown or not chosen[flag]:
            ap.error(f"--{flag.replace('_', '-')}: unknown {unknown or 'empty'}, "
                     f"choose from {','.join(CONTROLLERS)}")
    from benchmarks.walk.report import plot, update_report

    if args.slope_gaits_only or args.terrain_cost_only:
        if not (args.out / "walk.json").is_file():
            ap.error(f"--out: {args.out / 'walk.json'} does not exist; the -only runs merge into "
                     "a full run's")
        sections: dict[str, Any] = {}
        if args.slope_gaits_only:
            sections["slope_gaits"] = slope_gaits_section(chosen["terrain_controllers"], args.quick,
                                                          args.seed)
        if args.terrain_cost_only:
            sections["terrain_cost"] = terrain_cost(
                args.seed, *((0.5, 3) if args.quick else (COST_SECONDS, COST_REPEATS)))
        res = merge_sections(args.out, jsonable(sections))
        print(f"merged {', '.join(sections)} into {args.out / 'walk.json'}", file=sys.stderr)
        return res
    res = jsonable(run(args.quick, args.seed, not args.no_terrain, chosen["terrain_controllers"],
                       chosen["controllers"]))
    args.out.mkdir(parents=True, exist_ok=True)
    traces = {kind: row["walk"].pop("trace") for kind, row in res["controllers"].items()}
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
