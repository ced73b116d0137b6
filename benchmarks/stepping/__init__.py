"""Push recovery by stepping: the push envelopes of every joint-level controller with and without
the ALIP foot-placement layer (``controllers/foot_placement.py``).

    python -m benchmarks.stepping          # full: docs/results/stepping.json, .png, docs/stepping.md
    python -m benchmarks.stepping --quick --out /tmp/stepping --doc /tmp/stepping/stepping.md

For each inner controller (PD, AFC-CA, CT, SMC, DOB, ADRC, TDC), built with ``from_env`` at its
defaults, alone and inside ``FootPlacement.from_env(env, inner=kind)`` at its defaults, reset with
the seed:

* **undisturbed walk**: ``--seconds`` s from the gait's fixed point, the hip's mean speed;
* **push envelopes**: a torso impulse (``TorsoImpulse``, over ``--duration`` s) forward and
  backward at phases 0.25, 0.5 and 0.75 of step ``--step``, as a grid scan from below (the
  largest grid impulse with every smaller one survived, then the survivals among the
  ``--lookahead`` grid points past the first failure). Each run is **walked** (upright and a
  touchdown within 2 s, for ``--after`` s after the push), **stalled** (no touchdown for 2 s but
  upright) or **fell**; a failure also records whether the stance foot left the floor during
  the push (the push's window plus 30 ms), the touchdowns between the push and the fall, and the
  step lengths taken.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

__all__ = ["INNER", "NAMES", "PHASES", "episode", "run", "scan"]

INNER = ("pd", "afc", "ct", "smc", "dob", "adrc", "tdc")
NAMES = {"pd": "PD", "afc": "AFC-CA", "ct": "CT", "smc": "SMC", "dob": "DOB", "adrc": "ADRC", "tdc": "TDC"}
PHASES = (0.25, 0.5, 0.75)
STALL_TIME = 2.0  # s without a touchdown (upright) that counts as stalled
LIFTOFF_MARGIN = 0.03  # s after the push's end within which a stance-foot liftoff is the push's
# Today's best joint-level forward envelope (docs/results/walk.json, computed torque, the walking
# benchmark's bisection at step 2) and the goal: foot placement around AFC-CA at least twice it.
BEST_JOINT_LEVEL_FORWARD = {0.25: 16.875, 0.5: 10.625, 0.75: 5.625}


def _controller(kind: str, layered: bool, env: Any) -> Any:
    from controllers import REGISTRY, WRAPPERS

    return WRAPPERS["fp"].from_env(env, inner=kind) if layered else REGISTRY[kind].from_env(env)


def episode(kind: str, layered: bool, impulse: float, phase: float, *, step: int, duration: float,
            after: float, seed: int) -> dict[str, Any]:
    """One push (``impulse`` N·s, + forward) at ``phase`` of step ``step``; its outcome."""
    from biped_env.walking.env import Biped5WalkEnv
    from biped_env.world.disturbances import TorsoImpulse

    env = Biped5WalkEnv(disturbance=TorsoImpulse(impulse=impulse, duration=duration, phase=phase, step=step))
    ctrl = _controller(kind, layered, env)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    last_touchdown, push_t, liftoff, lengths, commanded = 0.0, None, False, [], []
    outcome, t = "walked", 0.0
    while True:
        action = ctrl(obs)
        if layered and push_t is not None:
            commanded.append(float(ctrl.last["step_length"][0]))
        obs, _, terminated, _, info = env.step(action)
        t = info["time"]
        if push_t is None and env.disturbance.start_time is not None:
            push_t = env.disturbance.start_time
        if push_t is not None and t <= push_t + duration + LIFTOFF_MARGIN and obs["foot_contact"][0] == 0.0:
            liftoff = True
        if info["touchdown"]:
            last_touchdown = t
            if push_t is not None:
                lengths.append(float(info["step_length"]))
        if terminated:
            outcome = "fell"
            break
        if t - last_touchdown >= STALL_TIME:
            outcome = "stalled"
            break
        if push_t is not None and t >= push_t + after:
            break
    return {"outcome": outcome, "liftoff_in_push": liftoff, "push_time_s": push_t,
            "end_after_push_s": None if push_t is None else t - push_t,
            "touchdowns_after_push": len(lengths), "step_lengths_m": lengths,
            "max_commanded_step_m": max(commanded) if commanded else None,
            "min_commanded_step_m": min(commanded) if commanded else None}


def scan(run_one, grid_step: float, upper: float, lookahead: int) -> dict[str, Any]:
    """The grid scan from below (module doc): ``run_one(j)`` gives an episode record."""
    grid = grid_step * np.arange(1, int(round(upper / grid_step)) + 1)
    value, first_failure, above, left, cells = 0.0, None, [], lookahead, []
    for j in grid.tolist():
        rec = run_one(j)
        cells.append({"impulse_Ns": j, **rec})
        ok = rec["outcome"] == "walked"
        if first_failure is None:
            if ok:
                value = j
            else:
                first_failure = j
        else:
            if ok:
                above.append(j)
            left -= 1
        if first_failure is not None and left == 0:
            break
    return {"value": value, "first_failure": first_failure, "survived_above": above, "cells": cells}


def mean_speed(kind: str, layered: bool, seconds: float, seed: int) -> dict[str, Any]:
    """The hip's mean speed (m/s) over ``seconds`` s undisturbed, and whether it fell."""
    from biped_env.walking.env import Biped5WalkEnv

    env = Biped5WalkEnv()
    ctrl = _controller(kind, layered, env)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    steps = int(round(seconds / env.dt))
    for k in range(steps):
        obs, _, terminated, _, _ = env.step(ctrl(obs))
        if terminated:
            return {"fell": True, "speed_mps": None, "time_s": (k + 1) * env.dt}
    return {"fell": False, "speed_mps": float(env.data.qpos[0] - env.sim.start_qpos[0]) / seconds,
            "time_s": seconds}


def run(*, inner: tuple[str, ...] = INNER, phases: tuple[float, ...] = PHASES, grid_step: float = 2.0,
        upper: float = 40.0, lookahead: int = 2, step: int = 1, duration: float = 0.02, after: float = 3.0,
        seconds: float = 10.0, seed: int = 0, quick: bool = False, log=print) -> dict[str, Any]:
    """Every inner controller alone and with the layer: undisturbed speed and push envelopes."""
    from benchmarks.common import machine, versions
    from controllers.foot_placement import FootPlacementParams

    t0 = time.perf_counter()
    results: dict[str, Any] = {}
    for kind in inner:
        entry: dict[str, Any] = {"name": NAMES[kind]}
        for layered in (False, True):
            label = "fp" if layered else "plain"
            walk = mean_speed(kind, layered, seconds, seed)
            envelopes = {}
            for direction, sign in (("forward", 1.0), ("backward", -1.0)):
                for phase in phases:
                    def run_one(j: float, kind=kind, phase=phase, sign=sign,
                                layered=layered) -> dict[str, Any]:
                        return episode(kind, layered, sign * j, phase, step=step, duration=duration,
                                       after=after, seed=seed)
                    envelopes[f"{direction}@{phase:g}"] = scan(run_one, grid_step, upper, lookahead)
            entry[label] = {"walk": walk, "pushes": envelopes}
            log(f"{NAMES[kind]:7s} {label:5s} speed {walk['speed_mps']} "
                + " ".join(f"{k} {v['value']:g}" for k, v in envelopes.items())
                + f"  ({time.perf_counter() - t0:.0f} s)")
        results[kind] = entry
    return {
        "what": "push envelopes with and without ALIP foot placement (benchmarks/stepping)",
        "seed": seed, "quick": quick,
        "push": {"step": step, "duration_s": duration, "grid_Ns": grid_step, "max_Ns": upper,
                 "lookahead": lookahead, "survive_after_s": after, "stall_s": STALL_TIME,
                 "liftoff_margin_s": LIFTOFF_MARGIN, "phases": list(phases)},
        "walk_seconds": seconds,
        "layer_params": FootPlacementParams().__dict__,
        "best_joint_level_forward_Ns": {f"{k:g}": v for k, v in BEST_JOINT_LEVEL_FORWARD.items()},
        "terrain": "not measured: the walking env has no terrain= argument on main yet",
        "controllers": results,
        "versions": versions(), "machine": machine(),
        "wall_time_s": time.perf_counter() - t0,
    }
