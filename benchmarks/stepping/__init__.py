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
  step lengths taken;
* **the best joint-level controller**: per forward column the largest envelope among the inner
  controllers alone (this study's own scans, the same protocol): the goal's reference;
* **limits and anatomy** (``benchmarks/stepping/limits.py``): the largest forward impulse at which
  any action within the torque limits keeps the stance foot on the floor (20 and 100 ms), the
  one-step ALIP reach, the hip's speed against √(g·l); and the floor's force on the stance foot
  during AFC-CA's pushes under AFC-CA, zero torque and the layer;
* **the push's duration**: AFC-CA's forward envelopes with ``--long-duration`` s pushes;
* **terrain**: the 4 cm unexpected step-down (``Steps([-0.04], [1.5])``, ``--step-down-seconds`` s)
  for every inner controller, and for ``--terrain-inner`` the envelopes of slopes up and down, a
  step down and up at x = 1.5 m and rough ground (``--rough-seeds`` seeds that must all walk,
  wavelength 0.5 m), each a grid scan from below, alone and with the layer.

Units run in ``--jobs`` processes (one per controller × layer × part, in priority order: the
limits, the joint-level scans, AFC-CA with the layer, the step-down, the 100 ms pushes, the other
layered controllers (``--layered-inner``), the terrain envelopes); the results do not depend on it
(every run is its own env, reset with the seed). ``--cache DIR`` keeps each unit's result in DIR
and a later run reuses it (keyed by the unit alone: one folder per configuration).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["INNER", "NAMES", "PHASES", "best_joint_level", "episode", "run", "scan", "terrain_envelopes",
           "terrain_run"]

INNER = ("pd", "afc", "ct", "smc", "dob", "adrc", "tdc")
NAMES = {"pd": "PD", "afc": "AFC-CA", "ct": "CT", "smc": "SMC", "dob": "DOB", "adrc": "ADRC", "tdc": "TDC"}
PHASES = (0.25, 0.5, 0.75)
STALL_TIME = 2.0  # s without a touchdown (upright) that counts as stalled
LIFTOFF_MARGIN = 0.03  # s after the push's end within which a stance-foot liftoff is the push's
STEP_AT = 1.5  # m: where the terrain's step is (the walking benchmark's)
STEP_DOWN = 0.04  # m: the unexpected step-down every inner controller meets
ROUGH_WAVELENGTH = 0.5  # m
# Layer parameters measured beside the defaults (AFC-CA, push envelopes): a friction bound of 0.5
# leaves more margin to the floor's 0.9 (the prediction is one step late and the motors lag), at the
# price of acting in the undisturbed walk too (the defaults' 0.6 never does, so that walk is AFC-CA's
# bit for bit).
# Deadband 1 m turns the stepping off (the saturation alone), normal_force 0 the saturation (the
# stepping alone): forward columns only, to tell the two parts apart.
VARIANTS = ({"layer": {"friction": 0.5}, "directions": ("forward", "backward")},
            {"layer": {"deadband": 1.0}, "directions": ("forward",)},
            {"layer": {"normal_force": 0.0}, "directions": ("forward",)})


def _tag(layer: dict[str, Any]) -> str:
    return "_".join(f"{k}{v:g}" for k, v in sorted(layer.items()))
# The terrain envelopes' grids: (key, terrain of x, grid step, top), x in deg or m.
TERRAIN_SCANS = (("uphill_deg", "slope", 1.0, 2.0, 12.0), ("downhill_deg", "slope", -1.0, 2.0, 12.0),
                 ("step_down_m", "step", -1.0, 0.02, 0.12), ("step_up_m", "step", 1.0, 0.02, 0.12),
                 ("rough_m", "rough", 1.0, 0.02, 0.12))


def _controller(kind: str, layered: bool, env: Any, layer: dict[str, Any] | None = None) -> Any:
    """``kind`` at its defaults, alone or inside the layer (its defaults, or ``layer``'s values)."""
    from controllers import REGISTRY, WRAPPERS

    if layered:
        return WRAPPERS["fp"].from_env(env, inner=kind, **dict(layer or {}))
    return REGISTRY[kind].from_env(env)


def episode(kind: str, layered: bool, impulse: float, phase: float, *, step: int, duration: float,
            after: float, seed: int, layer: dict[str, Any] | None = None) -> dict[str, Any]:
    """One push (``impulse`` N·s, + forward) at ``phase`` of step ``step``; its outcome."""
    from biped_env.walking.env import Biped5WalkEnv
    from biped_env.world.disturbances import TorsoImpulse

    env = Biped5WalkEnv(disturbance=TorsoImpulse(impulse=impulse, duration=duration, phase=phase, step=step))
    ctrl = _controller(kind, layered, env, layer)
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


def terrain_run(kind: str, layered: bool, terrain: Any, seconds: float, seed: int) -> dict[str, Any]:
    """Walk ``seconds`` s on ``terrain``: walked, stalled (no touchdown for STALL_TIME s) or fell."""
    from biped_env.walking.env import Biped5WalkEnv

    env = Biped5WalkEnv(terrain=terrain)
    ctrl = _controller(kind, layered, env)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    last, outcome, steps = 0.0, "walked", 0
    for _ in range(int(round(seconds / env.dt))):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        if info["touchdown"]:
            last, steps = info["time"], steps + 1
        if terminated:
            outcome = "fell"
            break
        if info["time"] - last >= STALL_TIME:
            outcome = "stalled"
            break
    return {"outcome": outcome, "time_s": info["time"], "touchdowns": steps,
            "distance_m": float(env.data.qpos[0] - env.sim.start_qpos[0])}


def _terrain(what: str, sign: float, x: float) -> Any:
    from biped_env.world.terrain import Rough, Slope, Steps

    if what == "slope":
        return Slope(sign * x)
    if what == "step":
        return Steps([sign * x], [STEP_AT])
    return Rough(x, ROUGH_WAVELENGTH)


def terrain_envelopes(kind: str, layered: bool, *, seconds: float, step_seconds: float,
                      rough_seeds: int, lookahead: int, seed: int, keys=None) -> dict[str, Any]:
    """The terrain envelopes of the module doc (rough: every seed must walk); ``keys``: a subset."""
    out: dict[str, Any] = {}
    for key, what, sign, grid, top in TERRAIN_SCANS:
        if keys is not None and key not in keys:
            continue
        def run_one(x: float, what=what, sign=sign) -> dict[str, Any]:
            if what == "rough":
                runs = [terrain_run(kind, layered, _terrain(what, sign, x), seconds, seed + k)
                        for k in range(rough_seeds)]
                worst = next((r for r in runs if r["outcome"] != "walked"), runs[0])
                return {**worst, "walked_seeds": sum(r["outcome"] == "walked" for r in runs)}
            return terrain_run(kind, layered, _terrain(what, sign, x),
                               step_seconds if what == "step" else seconds, seed)
        out[key] = scan(run_one, grid, top, lookahead)
    return out


def scan(run_one, grid_step: float, upper: float, lookahead: int) -> dict[str, Any]:
    """The grid scan from below (module doc): ``run_one(j)`` gives an episode record."""
    grid = np.round(grid_step * np.arange(1, int(round(upper / grid_step)) + 1), 10)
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


def _pushes(kind: str, layered: bool, *, phases, grid_step, upper, lookahead, step, duration, after,
            seconds, seed, directions=("forward", "backward"), layer=None) -> dict[str, Any]:
    """One unit: the undisturbed walk (``seconds`` > 0) and the push envelopes of ``kind`` alone or
    layered."""
    walk = mean_speed(kind, layered, seconds, seed) if seconds > 0 else None
    envelopes = {}
    for direction, sign in (("forward", 1.0), ("backward", -1.0)):
        if direction not in directions:
            continue
        for phase in phases:
            def run_one(j: float, phase=phase, sign=sign) -> dict[str, Any]:
                return episode(kind, layered, sign * j, phase, step=step, duration=duration,
                               after=after, seed=seed, layer=layer)
            envelopes[f"{direction}@{phase:g}"] = scan(run_one, grid_step, upper, lookahead)
    return {"walk": walk, "pushes": envelopes}


def _unit(task: tuple) -> tuple[tuple, Any, float]:
    part, kind, layered, kwargs = task[:4]
    cache = task[4] if len(task) > 4 else None
    kwargs = dict(kwargs)
    tag = kwargs.pop("tag", "")  # a unit's name beside its part, kind and layer
    name = "_".join(str(x) for x in task[:3] + (kwargs.get("keys", [tag])[0],)) + ".json"
    if cache is not None and (Path(cache) / name).exists():
        return task[:3] + tuple(kwargs.get("keys", ())), json.loads((Path(cache) / name).read_text()), 0.0
    t0 = time.perf_counter()
    if part in ("pushes", "long_pushes", "variant_pushes"):
        value = _pushes(kind, layered, **kwargs)
    elif part == "anatomy":
        from benchmarks.stepping.limits import anatomy

        value = anatomy(**kwargs)
    elif part == "step_down":
        value = terrain_run(kind, layered, _terrain("step", -1.0, STEP_DOWN), kwargs["step_seconds"],
                            kwargs["seed"])
    elif part == "terrain":
        value = terrain_envelopes(kind, layered, **kwargs)
    else:
        from benchmarks.stepping.limits import limits

        value = limits(**kwargs)
    if cache is not None:
        from benchmarks.common import jsonable

        Path(cache).mkdir(parents=True, exist_ok=True)
        (Path(cache) / name).write_text(json.dumps(jsonable(value)))
        value = json.loads((Path(cache) / name).read_text())
    return task[:3] + tuple(kwargs.get("keys", ())), value, time.perf_counter() - t0


def _cache_span(cache: str) -> dict[str, Any]:
    """How many unit results the cache holds and the span of their writing (s): the computation's
    wall time when the study was assembled from the cache."""
    times = sorted(path.stat().st_mtime for path in Path(cache).glob("*.json"))
    return {"units": len(times), "span_s": times[-1] - times[0] if times else 0.0}


def best_joint_level(results: dict[str, Any], phases) -> dict[str, Any]:
    """Per forward column the largest envelope among the inner controllers alone, and which."""
    out = {}
    for phase in phases:
        col = f"forward@{phase:g}"
        kind = max(results, key=lambda k: results[k]["plain"]["pushes"][col]["value"])
        out[f"{phase:g}"] = {"value": results[kind]["plain"]["pushes"][col]["value"], "controller": kind}
    return out


def run(*, inner: tuple[str, ...] = INNER, phases: tuple[float, ...] = PHASES, grid_step: float = 4.0,
        upper: float = 48.0, lookahead: int = 1, step: int = 1, duration: float = 0.02, after: float = 2.0,
        seconds: float = 6.0, seed: int = 0, quick: bool = False, terrain: bool = True,
        terrain_inner: tuple[str, ...] = ("pd", "afc"), terrain_seconds: float = 6.0,
        step_down_seconds: float = 6.0, rough_seeds: int = 2, long_duration: float | None = 0.1,
        layered_inner: tuple[str, ...] | None = None, variants: tuple[dict[str, Any], ...] = VARIANTS,
        jobs: int = 1, cache: str | None = None, log=print) -> dict[str, Any]:
    """Every inner controller alone and (those in ``layered_inner``, None: all) with the layer:
    undisturbed speed, push envelopes, the limits and (``terrain``) the step-down and the terrain
    envelopes; ``variants``: layer parameters other than the defaults, around AFC-CA, push envelopes
    only (one unit per column). ``cache``: a folder keeping each unit's result, reused by a later
    call."""
    from concurrent.futures import ProcessPoolExecutor

    from benchmarks.common import machine, versions
    from controllers.foot_placement import FootPlacementParams

    t0 = time.perf_counter()
    push_kwargs = dict(phases=phases, grid_step=grid_step, upper=upper, lookahead=lookahead, step=step,
                       duration=duration, after=after, seconds=seconds, seed=seed)
    layered_inner = inner if layered_inner is None else tuple(k for k in inner if k in layered_inner)
    terrain_kwargs = {"seconds": terrain_seconds, "step_seconds": step_down_seconds,
                      "rough_seeds": rough_seeds, "lookahead": 1, "seed": seed}
    # In priority order: what the goal needs first, the terrain envelopes last.
    tasks: list[tuple] = [("limits", None, None, {"phases": phases, "step": step, "seed": seed}),
                          ("anatomy", None, None, {"kind": "afc", "step": step, "seed": seed,
                                                   **({"impulses": (8.0,)} if quick else {})})]
    tasks += [("pushes", kind, False, push_kwargs) for kind in inner]
    tasks += [("pushes", kind, True, push_kwargs) for kind in layered_inner if kind == "afc"]
    if terrain:
        tasks += [("step_down", kind, layered, {"step_seconds": step_down_seconds, "seed": seed})
                  for kind in inner for layered in (False, True) if not layered or kind in layered_inner]
    if long_duration is not None and "afc" in layered_inner:  # the push duration's role: AFC-CA, forward
        tasks += [("long_pushes", "afc", layered, {**push_kwargs, "duration": long_duration, "seconds": 0.0,
                                                   "directions": ("forward",)}) for layered in (False, True)]
    variant_tasks = []
    if "afc" in layered_inner:
        for variant in variants:
            tag = _tag(variant["layer"])
            variant_tasks += [("variant_pushes", "afc", True,
                               {**push_kwargs, "seconds": 0.0, "phases": (phase,), "directions": (d,),
                                "layer": dict(variant["layer"]), "tag": f"{tag}_{d}@{phase:g}"})
                              for d in variant["directions"] for phase in phases]
    tasks += variant_tasks
    tasks += [("pushes", kind, True, push_kwargs) for kind in layered_inner if kind != "afc"]
    if terrain:
        tasks += [("terrain", kind, layered, {**terrain_kwargs, "keys": (key,)})
                  for kind in terrain_inner if kind in inner for layered in (False, True)
                  if not layered or kind in layered_inner for key, *_ in TERRAIN_SCANS]
    tasks = [t + (cache,) for t in tasks]
    done: dict[tuple, Any] = {}
    variant_done: dict[str, dict[str, Any]] = {}
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for task, (key, value, wall) in zip(tasks, pool.map(_unit, tasks), strict=True):
            if key[0] == "variant_pushes":
                variant_done.setdefault(task[3]["tag"].rsplit("_", 1)[0], {}).update(value["pushes"])
                continue
            done[key] = value
            part, kind, layered = key[:3]
            label = "" if kind is None else f"{NAMES[kind]} {'fp' if layered else 'plain'}"
            extra = ""
            if part in ("pushes", "long_pushes", "variant_pushes"):
                extra = " ".join(f"{k} {v['value']:g}" for k, v in value["pushes"].items())
            elif part == "step_down":
                extra = value["outcome"]
            elif part == "terrain":
                extra = " ".join(f"{k} {v['value']:g}" for k, v in value.items())
            log(f"{part:11s} {label:13s} {extra}  ({wall:.0f} s; {time.perf_counter() - t0:.0f} s)")
    results: dict[str, Any] = {}
    for kind in inner:
        entry: dict[str, Any] = {"name": NAMES[kind]}
        for layered in (False, True):
            if ("pushes", kind, layered) not in done:
                continue
            row = dict(done[("pushes", kind, layered)])
            if terrain:
                row["step_down"] = done[("step_down", kind, layered)]
            scans = {k: v for key, value in done.items() if key[:3] == ("terrain", kind, layered)
                     for k, v in value.items()}
            if scans:
                row["terrain"] = scans
            entry["fp" if layered else "plain"] = row
        results[kind] = entry
    return {
        "what": "push envelopes with and without ALIP foot placement (benchmarks/stepping)",
        "seed": seed, "quick": quick,
        "push": {"step": step, "duration_s": duration, "grid_Ns": grid_step, "max_Ns": upper,
                 "lookahead": lookahead, "survive_after_s": after, "stall_s": STALL_TIME,
                 "liftoff_margin_s": LIFTOFF_MARGIN, "phases": list(phases)},
        "walk_seconds": seconds,
        "layer_params": FootPlacementParams().__dict__,
        "best_joint_level_forward": best_joint_level(results, phases),
        "limits": done[("limits", None, None)],
        "anatomy": done[("anatomy", None, None)],
        "long_pushes": None if ("long_pushes", "afc", True) not in done else {
            "duration_s": long_duration, "kind": "afc",
            "plain": done[("long_pushes", "afc", False)]["pushes"],
            "fp": done[("long_pushes", "afc", True)]["pushes"]},
        "terrain": {"run": terrain, "step_down_m": STEP_DOWN, "step_at_m": STEP_AT,
                    "step_down_seconds": step_down_seconds,
                    "envelope_inner": [k for k in terrain_inner if k in inner] if terrain else [],
                    "seconds": terrain_seconds, "rough_seeds": rough_seeds,
                    "rough_wavelength_m": ROUGH_WAVELENGTH, "lookahead": 1,
                    "scans": [{"key": k, "terrain": w, "sign": sg, "grid": g, "max": top}
                              for k, w, sg, g, top in TERRAIN_SCANS]},
        "controllers": results,
        "versions": versions(), "machine": machine(),
        "layered_inner": list(layered_inner),
        "variants": [{"kind": "afc", "layer": dict(v["layer"]), "pushes": variant_done[_tag(v["layer"])]}
                     for v in variants if "afc" in layered_inner],
        "wall_time_s": time.perf_counter() - t0, "jobs": jobs,
        "cache": None if cache is None else _cache_span(cache),
    }
