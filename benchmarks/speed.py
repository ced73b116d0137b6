"""Speed of Biped5AFC-v0, measured side by side with raw MuJoCo and Gymnasium's Walker2d-v5.

    python -m benchmarks.speed --out results

writes ``speed.json`` (every timing: median, min and max over repeats; seed, versions, machine)
and ``SPEED.md`` (the table). It is a benchmark, not a test: nothing here asserts a timing.

Harness. Every env is timed on a fixed, pre-recorded action sequence, and its *raw physics* is
the same MuJoCo calls on the same trajectory from a Python loop (the recorded controls — and for
our env the recorded applied forces — replayed through ``mj_step``, with the same resets; for
Walker2d also the ``mj_rnePostConstraint`` its ``MujocoEnv`` calls after every step — our model's
accelerometers make ``mj_step`` do that work itself). The
*overhead per step* is env time − raw time: what the env's Python costs on top of its own
physics. Our actions come from a PD run (so the biped never falls); Walker2d's are uniform random
in its action space (it falls and resets; the resets are excluded from both timings).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import platform
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import versions

__all__ = ["main"]

GOAL_OVERHEAD_RATIO = 0.75  # ours ≤ 0.75 × Walker2d's overhead per step
GOAL_AFC_STEPS_PER_S = 10_000  # closed loop env + AFC-CA, control steps per second
# Further closed loops timed beside PD and AFC-CA: registry kind → table name.
COMPARATOR_KINDS = {"ct": "computed torque", "smc": "sliding mode", "dob": "DOB", "adrc": "ADRC",
                    "tdc": "TDC"}
GOAL_WALK_OVERHEAD_RATIO = 0.75  # Biped5Walk-v0's overhead ≤ 0.75 × Walker2d's
GOAL_WALK_AFC_STEPS_PER_S = 20_000  # walking env + AFC-CA, control steps per second
GOAL_BATCH_RATIO = 2.0  # batched closed loop at N = 32 per model-step ≤ 2 × raw mj_step (nstep)
GOAL_BATCH8_RATIO = 4.0  # … and at N = 8 ≤ 4 × raw
GOAL_BATCH_FIXED_US = 60.0  # fixed cost a of t(N) = a + b·N per batch step, µs
BATCH_SIZES = (1, 8, 32, 128, 512)
# The sweeps' level (biped_env.experiments steps at info_level="metrics") carries the goals; the
# default Gymnasium info ("full", SyncVectorEnv's keys) is timed beside it.
BATCH_INFO_LEVELS = ("metrics", "full")
GOAL_INFO_LEVEL = "metrics"
# The fit needs one per-copy cost across N: every N runs in the rollout backend on the calling
# thread (the default from 8 to 63 copies). The defaults elsewhere (the loop backend at N = 1,
# one physics thread per core from 64 copies on) are timed beside it.
FIT_ENV = {"backend": "rollout", "threads": 0}
DEFAULT_ENV_SIZES = (1, 128, 512)
# The walking batch (Biped5Walk-v0 under make_vec, issue 23): batched env + batched AFC-CA per
# model-step against raw mj_step of the floor model at a walking state (a recorded AFC-CA walk's
# controls replayed from a Python loop), each repeat paired with its raw timing.
GOAL_WALK_BATCH32_RATIO = 1.4  # ≤ 1.4 × raw at N = 32
GOAL_WALK_BATCH8_RATIO = 2.0  # ≤ 2 × raw at N = 8
WALK_BATCH_SIZES = (1, 8, 32, 128)
WALK_FIT_ENV = {"backend": "rollout", "threads": 0}
WALK_RAW_STEPS = 1000  # the recorded walk replayed for the raw timing (1 s: a touchdown, both stances)
COUNT_BATCH_N = 32  # the batch whose Python-level operations per step are counted
RAW_BESIDE_BATCH_STEPS = 20_000  # raw mj_step timed before each batch repeat (≈ 0.1 s)
# A first start: `import biped_env, controllers` and the first 2 s episode of Biped5AFC-v0 + AFC-CA
# in a fresh process with an empty numba cache (the kernels compile at their first call).
GOAL_COLD_IMPORT_S = 2.0  # wall time of the import, s
GOAL_COLD_EPISODE_CPU_S = 10.0  # CPU time of the process (import, compiles, the episode), s
COLD_EPISODE_STEPS = 2000


def _stats(samples: list[float]) -> dict[str, float]:
    return {"median": statistics.median(samples), "min": min(samples), "max": max(samples),
            "n": len(samples)}


def _repeat(fn: Callable[[], float], repeats: int) -> dict[str, float]:
    fn()  # warm-up
    return _stats([fn() for _ in range(repeats)])


# ----------------------------------------------------------------------------- our env
def _record_pd_actions(steps: int, seed: int) -> np.ndarray:
    from biped_env import Biped5AFCEnv
    from controllers import PDController

    env = Biped5AFCEnv()
    ctrl = PDController.from_env(env)
    obs, _ = env.reset(seed=seed)
    actions = np.empty((steps, env.action_space.shape[0]))
    for k in range(steps):
        actions[k] = ctrl(obs)
        obs, _, terminated, _, _ = env.step(actions[k])
        if terminated:
            raise RuntimeError("the PD run used for the action sequence diverged")
    return actions


def _time_env(env, actions: np.ndarray, seed: int) -> float:
    """µs per env.step over the sequence (no resets needed: the PD trajectory never falls)."""
    env.reset(seed=seed)
    step = env.step
    start = time.perf_counter()
    for a in actions:
        step(a)
    return (time.perf_counter() - start) / len(actions) * 1e6


def _record_applied(env, actions: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The ctrl and qfrc_applied our env set at each step (to replay as raw physics)."""
    base = env.unwrapped
    base.reset(seed=seed)
    ctrl = np.empty((len(actions), base.model.nu))
    qfrc = np.empty((len(actions), base.model.nv))
    for k, a in enumerate(actions):
        base.step(a)
        ctrl[k] = base.data.ctrl
        qfrc[k] = base.data.qfrc_applied
    return ctrl, qfrc


def _time_raw_replay(model, data, ctrl: np.ndarray, qfrc: np.ndarray, nstep: int) -> float:
    """The recorded controls every step and the applied forces on the steps they change (as the
    env sets them), through ``mj_step`` from a Python loop."""
    import mujoco

    changed = np.ones(len(qfrc), dtype=bool)
    changed[1:] = (qfrc[1:] != qfrc[:-1]).any(axis=1)
    mujoco.mj_resetData(model, data)
    start = time.perf_counter()
    for c, f, new in zip(ctrl, qfrc, changed.tolist(), strict=True):
        data.ctrl[:] = c
        if new:
            data.qfrc_applied[:] = f
        mujoco.mj_step(model, data, nstep=nstep)
    return (time.perf_counter() - start) / len(ctrl) * 1e6


def _time_raw_native(model, steps: int) -> float:
    """µs per mj_step in MuJoCo's own loop (``nstep=``), the physical limit."""
    import mujoco

    data = mujoco.MjData(model)
    start = time.perf_counter()
    mujoco.mj_step(model, data, nstep=steps)
    return (time.perf_counter() - start) / steps * 1e6


def _time_closed_loop(make_ctrl: Callable, steps: int, seed: int) -> float:
    """Control steps per second of env + controller (one env, 1 kHz)."""
    from biped_env import Biped5AFCEnv

    env = Biped5AFCEnv()
    ctrl = make_ctrl(env)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    start = time.perf_counter()
    for _ in range(steps):
        obs, _, terminated, _, _ = env.step(ctrl(obs))
        if terminated:
            obs, _ = env.reset(seed=seed)
            ctrl.reset()
    return steps / (time.perf_counter() - start)


# ----------------------------------------------------------------------------- walking
def _walk_case(steps: int, seed: int, repeats: int) -> dict[str, Any]:
    """Biped5Walk-v0 on the same harness: the actions of an AFC-CA walk (it never falls),
    replayed through env.step, and the recorded ctrl/qfrc_applied through ``mj_step``."""
    import mujoco

    from biped_env.walking.env import Biped5WalkEnv
    from controllers import AFCCAController

    env = Biped5WalkEnv()
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=seed)
    actions = np.empty((steps, 4))
    for k in range(steps):
        actions[k] = ctrl(obs)
        obs, _, terminated, _, _ = env.step(actions[k])
        if terminated:
            raise RuntimeError("the AFC-CA walk used for the action sequence fell")
    ctrl_seq, qfrc_seq = _record_applied(env, actions, seed)
    raw = mujoco.MjData(env.model)

    def replay() -> float:
        raw.qpos[:], raw.qvel[:] = env.sim.start_qpos, env.sim.start_qvel
        changed = np.ones(len(qfrc_seq), dtype=bool)
        changed[1:] = (qfrc_seq[1:] != qfrc_seq[:-1]).any(axis=1)
        mujoco.mj_resetData(env.model, raw)
        raw.qpos[:], raw.qvel[:] = env.sim.start_qpos, env.sim.start_qvel
        start = time.perf_counter()
        for c, f, new in zip(ctrl_seq, qfrc_seq, changed.tolist(), strict=True):
            raw.ctrl[:] = c
            if new:
                raw.qfrc_applied[:] = f
            mujoco.mj_step(env.model, raw)
        return (time.perf_counter() - start) / len(ctrl_seq) * 1e6

    def closed_loop() -> float:
        walker = Biped5WalkEnv()
        afc = AFCCAController.from_env(walker)
        obs, _ = walker.reset(seed=seed)
        afc.reset()
        start = time.perf_counter()
        for _ in range(steps):
            obs, _, terminated, _, _ = walker.step(afc(obs))
            if terminated:
                obs, _ = walker.reset(seed=seed)
                afc.reset()
        return steps / (time.perf_counter() - start)

    env_t = _repeat(lambda: _time_env(env, actions, seed), repeats)
    raw_t = _repeat(replay, repeats)
    return {"env_step_us": env_t, "raw_python_us": raw_t,
            "raw_native_us": _repeat(lambda: _time_raw_native(env.model, steps), repeats),
            "overhead_us": env_t["median"] - raw_t["median"],
            "afc_steps_per_s": _repeat(closed_loop, repeats)}


# ----------------------------------------------------------------------------- walking batch
def _walk_batch_loop(n: int, seed: int, k_in: float, **env_kwargs: Any):
    """The batched walking vector env + one batched AFC-CA (K_in spread over the batch), reset."""
    from biped_env.walking.vector import Biped5WalkVectorEnv
    from controllers import AFCCAController

    envs = Biped5WalkVectorEnv(n, **env_kwargs)
    kins = np.linspace(0.5 * k_in, k_in, n) if n > 1 else k_in
    ctrl = AFCCAController.from_env(envs, k_in=kins)
    obs, _ = envs.reset(seed=seed)
    ctrl.reset()
    return envs, ctrl, obs


def _time_walk_batch(n: int, steps: int, seed: int, k_in: float, **env_kwargs: Any) -> float:
    """µs per model-step of the batched walking env + batched AFC-CA (from the gait's start)."""
    envs, ctrl, obs = _walk_batch_loop(n, seed, k_in, **env_kwargs)
    step = envs.step
    start = time.perf_counter()
    for _ in range(steps):
        obs, *_ = step(ctrl(obs))
    return (time.perf_counter() - start) / (steps * n) * 1e6 / envs.sim.frame_skip


def _walking_raw(seed: int) -> Callable[[int], float]:
    """A timer of raw ``mj_step`` on the floor model at a walking state: the controls and applied
    forces of a recorded AFC-CA walk (:data:`WALK_RAW_STEPS` steps from the gait's start, one
    touchdown) replayed from a Python loop, as many times as ``steps`` asks; µs per mj_step."""
    import mujoco

    from biped_env.walking.env import Biped5WalkEnv
    from controllers import AFCCAController

    env = Biped5WalkEnv()
    ctrl = AFCCAController.from_env(env)
    obs, _ = env.reset(seed=seed)
    actions = np.empty((WALK_RAW_STEPS, 4))
    for k in range(WALK_RAW_STEPS):
        actions[k] = ctrl(obs)
        obs, _, terminated, _, _ = env.step(actions[k])
        if terminated:
            raise RuntimeError("the AFC-CA walk used for the raw timing fell")
    ctrl_seq, qfrc_seq = _record_applied(env, actions, seed)
    model, data = env.model, mujoco.MjData(env.model)
    q0, v0 = env.sim.start_qpos, env.sim.start_qvel

    def raw(steps: int) -> float:
        elapsed, done = 0.0, 0
        while done < steps:
            mujoco.mj_resetData(model, data)
            data.qpos[:], data.qvel[:] = q0, v0
            mujoco.mj_forward(model, data)
            start = time.perf_counter()
            for c, f in zip(ctrl_seq, qfrc_seq, strict=True):
                data.ctrl[:] = c
                data.qfrc_applied[:] = f
                mujoco.mj_step(model, data)
            elapsed += time.perf_counter() - start
            done += len(ctrl_seq)
        return elapsed / done * 1e6

    return raw


def _walk_batch_vs_raw(n: int, steps: int, seed: int, k_in: float, repeats: int, raw: Callable[[int], float],
                       **env_kwargs: Any) -> dict[str, Any]:
    """:func:`_time_walk_batch` with the walking raw ``mj_step`` timed just before each repeat (the
    pinned batch line's pairing, :func:`_batch_vs_raw`): the batch's stats, ``raw_native_us`` (here
    the raw Python loop at a walking state) and ``over_raw`` (stats of the per-repeat ratios)."""
    def pair() -> tuple[float, float]:
        r = raw(RAW_BESIDE_BATCH_STEPS)
        return _time_walk_batch(n, steps, seed, k_in, **env_kwargs), r

    pair()  # warm-up
    pairs = [pair() for _ in range(repeats)]
    out: dict[str, Any] = _stats([b for b, _ in pairs])
    out["raw_native_us"] = _stats([r for _, r in pairs])
    out["over_raw"] = _stats([b / r for b, r in pairs])
    return out


def walk_batch(steps: int = 2000, repeats: int = 5, seed: int = 0, k_in: float = 1.0,
               sizes: tuple[int, ...] = WALK_BATCH_SIZES, backends: tuple[str, ...] = ("rollout", "loop")
               ) -> dict[str, Any]:
    """The walking batch line: per backend and N, µs per model-step of the batched walking env +
    batched AFC-CA, paired with raw ``mj_step`` of the floor model at a walking state; the fit
    t(N) = a + b·N per batch step (:func:`_fit_batch`) and the goals at N = 32 and N = 8 (rollout
    backend, physics on the calling thread)."""
    raw = _walking_raw(seed)
    by_backend = {
        backend: {str(n): _walk_batch_vs_raw(n, steps, seed, k_in, repeats, raw, backend=backend, threads=0)
                  for n in sizes}
        for backend in backends}
    fits = {backend: _fit_batch(per_n, statistics.median(d["raw_native_us"]["median"]
                                                          for d in per_n.values()))
            for backend, per_n in by_backend.items()}
    goals = {}
    for n, key, goal in ((32, "walk_batch32_over_raw", GOAL_WALK_BATCH32_RATIO),
                         (8, "walk_batch8_over_raw", GOAL_WALK_BATCH8_RATIO)):
        per_n = by_backend[backends[0]]
        if str(n) in per_n:
            measured = per_n[str(n)]["over_raw"]["median"]
            goals[key] = {"measured": measured, "goal": goal, "met": measured <= goal}
    return {"what": "batched Biped5Walk-v0 + batched AFC-CA, µs per model-step; over_raw: each repeat "
                    "against raw mj_step of the floor model at a walking state timed just before it",
            "steps": steps, "repeats": repeats, "seed": seed, "k_in": k_in, "goal_backend": backends[0],
            "env": WALK_FIT_ENV, "us_per_model_step_by_backend": by_backend, "fit_by_backend": fits,
            "goals": goals}


def _walk_batch_table(wb: dict[str, Any]) -> list[str]:
    """The walking batch line per backend and N, and the fit."""
    by = wb["us_per_model_step_by_backend"]
    backends = list(by)
    lines = ["Batched `Biped5Walk-v0` + batched AFC-CA (K_in spread over the batch), physics on the calling "
             "thread; × raw: each repeat against raw `mj_step` of the floor model at a walking state (a "
             "recorded AFC-CA walk replayed from a Python loop) timed just before it (median, min–max):", "",
             "| walking batch, N | " + " | ".join(f'backend "{b}": µs per model-step (min–max) | × raw'
                                                for b in backends) + " |",
             "|---|" + "---|---|" * len(backends)]
    for n in by[backends[0]]:
        cells = []
        for b in backends:
            d = by[b].get(n)
            if d is None:
                cells += ["—", "—"]
                continue
            r = d["over_raw"]
            cells += [f"{d['median']:.2f} ({d['min']:.2f}–{d['max']:.2f})",
                      f"{r['median']:.2f} ({r['min']:.2f}–{r['max']:.2f})"]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    fits = wb["fit_by_backend"]
    lines.append("| **fit t(N) = a + b·N** per batch step | " + " | ".join(
        f"a = {fits[b]['a_fixed_us']:.1f} µs, b = {fits[b]['b_per_copy_us']:.2f} µs | "
        f"b / raw = {fits[b]['b_over_raw']:.2f}" for b in backends) + " |")
    return lines


def _walk_batch_goal_rows(wb: dict[str, Any]) -> list[str]:
    rows = []
    for key, text in (("walk_batch32_over_raw", "walking batch N = 32 + batched AFC-CA, per model-step / raw "
                                                "`mj_step` at a walking state"),
                      ("walk_batch8_over_raw", "… N = 8")):
        if key in wb["goals"]:
            g = wb["goals"][key]
            rows.append(f"| {text} | {g['measured']:.2f} | ≤ {g['goal']} | {'yes' if g['met'] else 'no'} |")
    return rows


def _with_walk_batch(path: Path, steps: int, repeats: int, seed: int, quick: bool = False) -> dict[str, Any]:
    """``path``'s speed.json (if there is one) with the walking batch line measured anew
    (``--walk-batch-only``: the lead re-measures it alone on a quiet machine; ``quick``: N = 1
    and 8 only, one repeat, 100 steps)."""
    t_start = time.perf_counter()
    res = json.loads(path.read_text()) if path.exists() else {
        "what": "the walking batch line only (--walk-batch-only)", "versions": versions(),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count()}}
    wb = (walk_batch(100, 1, seed, sizes=(1, 8)) if quick else walk_batch(steps, repeats, seed))
    res["walk_batch"] = wb
    res["goals"] = {**res.get("goals", {}), **wb["goals"]}
    res["wall_time_s"] = res.get("wall_time_s", 0.0) if "ours" in res else time.perf_counter() - t_start
    return res


# ----------------------------------------------------------------------------- Walker2d
def _walker_case(steps: int, seed: int, repeats: int) -> dict[str, Any]:
    import gymnasium as gym
    import mujoco

    env = gym.make("Walker2d-v5").unwrapped
    rng = np.random.default_rng(seed)
    actions = rng.uniform(env.action_space.low, env.action_space.high,
                          (steps, env.action_space.shape[0])).astype(np.float32)
    ends: list[int] = []

    def run_env() -> float:
        env.reset(seed=seed)
        total, ends[:] = 0.0, []
        start = time.perf_counter()
        for k, a in enumerate(actions):
            _, _, terminated, _, _ = env.step(a)
            if terminated:
                total += time.perf_counter() - start
                ends.append(k)
                env.reset(seed=seed + k)
                start = time.perf_counter()
        total += time.perf_counter() - start
        return total / steps * 1e6

    def run_raw() -> float:
        model, data = env.model, env.data
        env.reset(seed=seed)
        resets = set(ends)
        total = 0.0
        start = time.perf_counter()
        for k, a in enumerate(actions):
            data.ctrl[:] = a
            mujoco.mj_step(model, data, nstep=env.frame_skip)
            mujoco.mj_rnePostConstraint(model, data)  # part of MujocoEnv's physics step
            if k in resets:
                total += time.perf_counter() - start
                env.reset(seed=seed + k)
                start = time.perf_counter()
        total += time.perf_counter() - start
        return total / steps * 1e6

    env_t = _repeat(run_env, repeats)
    raw_t = _repeat(run_raw, repeats)
    native = _repeat(lambda: _time_raw_native(env.model, steps) * env.frame_skip, repeats)
    return {"env_step_us": env_t, "raw_python_us": raw_t, "raw_native_us": native,
            "frame_skip": env.frame_skip, "resets": len(ends),
            "overhead_us": env_t["median"] - raw_t["median"]}


# ----------------------------------------------------------------------------- batch
def _batch_loop(n: int, seed: int, k_in: float, info_level: str = GOAL_INFO_LEVEL, **env_kwargs: Any):
    """The batched vector env + one batched AFC-CA (K_in spread over the batch), reset."""
    from biped_env.pinned.vector import Biped5AFCVectorEnv
    from controllers import AFCCAController

    envs = Biped5AFCVectorEnv(n, info_level=info_level, **env_kwargs)
    kins = np.linspace(0.5 * k_in, k_in, n) if n > 1 else k_in
    ctrl = AFCCAController.from_env(envs, k_in=kins)
    obs, _ = envs.reset(seed=seed)
    ctrl.reset()
    return envs, ctrl, obs


def _time_batch(n: int, steps: int, seed: int, k_in: float, info_level: str = GOAL_INFO_LEVEL,
                **env_kwargs: Any) -> float:
    """µs per model-step of the batched vector env + batched AFC-CA."""
    envs, ctrl, obs = _batch_loop(n, seed, k_in, info_level, **env_kwargs)
    step = envs.step
    start = time.perf_counter()
    for _ in range(steps):
        obs, *_ = step(ctrl(obs))
    return (time.perf_counter() - start) / (steps * n) * 1e6


def _batch_vs_raw(n: int, steps: int, seed: int, k_in: float, repeats: int, model,
                  info_level: str = GOAL_INFO_LEVEL, **env_kwargs: Any) -> dict[str, Any]:
    """:func:`_time_batch` with raw ``mj_step`` (MuJoCo's loop) timed just before each repeat:
    the ratio of each pair is immune to the machine changing speed during the run (this VM's raw
    step drifted by 1.6× within one run). The batch's stats, plus ``raw_native_us`` and
    ``over_raw`` (stats of the per-repeat ratios)."""
    def pair() -> tuple[float, float]:
        raw = _time_raw_native(model, RAW_BESIDE_BATCH_STEPS)
        return _time_batch(n, steps, seed, k_in, info_level, **env_kwargs), raw

    pair()  # warm-up
    pairs = [pair() for _ in range(repeats)]
    out: dict[str, Any] = _stats([b for b, _ in pairs])
    out["raw_native_us"] = _stats([r for _, r in pairs])
    out["over_raw"] = _stats([b / r for b, r in pairs])
    return out


def _batch_fits(batch_by_level: dict[str, dict[str, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """:func:`_fit_batch` at each info level, b / raw against the raw steps timed beside the batch."""
    return {level: _fit_batch(per_n, statistics.median(d["raw_native_us"]["median"] for d in per_n.values()))
            for level, per_n in batch_by_level.items()}


def refit(res: dict[str, Any]) -> dict[str, Any]:
    """``res`` (a speed.json) with the batch fit and its goal recomputed from its recorded per-N
    timings (``--refit``: a change of the fit needs no new timing)."""
    res = dict(res)
    res["batch_fit"] = _batch_fits(res["batch_us_per_model_step_by_info_level"])
    fixed = res["batch_fit"][res["batch_info_level"]]["a_fixed_us"]
    res["goals"] = {**res["goals"], "batch_fixed_us": {"measured": fixed, "goal": GOAL_BATCH_FIXED_US,
                                                       "met": fixed <= GOAL_BATCH_FIXED_US}}
    return res


def _fit_batch(per_model_step: dict[str, dict[str, float]], raw_native_us: float) -> dict[str, Any]:
    """Least-squares t(N) = a + b·N over the batch sizes, t = µs per *batch* step.

    Where each N was timed beside raw ``mj_step`` (``over_raw``: the per-repeat ratios), the line
    is fitted in raw steps per batch step (ratio × N), which a machine changing speed during the
    run does not bend, and a, b are given in µs at ``raw_native_us``; otherwise through the
    per-N medians in µs. The residuals are weighted by 1/t (relative): a timing's noise grows
    with its size (N = 512 takes 500× the time of N = 1), and unweighted, a few % of noise at
    N = 512 swings the intercept a by more than a itself (it came out −4 µs in one run)."""
    sizes = np.array([int(n) for n in per_model_step], dtype=float)
    paired = all("over_raw" in d for d in per_model_step.values())
    if paired:
        ratios = np.array([d["over_raw"]["median"] * int(n) for n, d in per_model_step.items()])
        per_batch = ratios * raw_native_us  # raw steps per batch step, in µs
    else:
        per_batch = np.array([d["median"] * int(n) for n, d in per_model_step.items()])
    weight = 1.0 / per_batch
    (a, b), residual, *_ = np.linalg.lstsq(np.column_stack([weight, sizes * weight]), per_batch * weight,
                                          rcond=None)
    return {"a_fixed_us": float(a), "b_per_copy_us": float(b), "b_over_raw": float(b / raw_native_us),
            "raw_native_us": raw_native_us, "in_raw_steps": paired, "weights": "1/t (relative residuals)",
            "sizes": sizes.astype(int).tolist(), "per_batch_step_us": per_batch.tolist(),
            "fit_residual_us": (per_batch - (a + b * sizes)).tolist()}


# Python-level operations, counted from the bytecode each step executes (sys.settrace with
# opcode events): every call (Python functions, builtins, numpy ufuncs and functions, MuJoCo),
# every operator (+, −, *, /, in-place; on arrays or scalars), comparison, and subscript (an
# array slice or index). Deterministic, unlike timings on a shared machine.
_COUNTED = {"CALL": "calls", "CALL_FUNCTION_EX": "calls", "BINARY_OP": "operators",
            "COMPARE_OP": "comparisons", "BINARY_SUBSCR": "subscripts", "STORE_SUBSCR": "subscripts"}


def _count_operations(fn: Callable[[], Any]) -> dict[str, int]:
    import dis

    names = dis.opname
    counts = dict.fromkeys(sorted(set(_COUNTED.values())), 0)
    counts["bytecodes"] = 0

    def tracer(frame, event, arg):
        frame.f_trace_opcodes = True
        if event == "opcode":
            counts["bytecodes"] += 1
            kind = _COUNTED.get(names[frame.f_code.co_code[frame.f_lasti]])
            if kind is not None:
                counts[kind] += 1
        return tracer

    sys.settrace(tracer)
    try:
        fn()
    finally:
        sys.settrace(None)
    return counts


def _operation_counts(n: int, seed: int, k_in: float, steps: int = 20) -> dict[str, Any]:
    """Operations per batch step of env.step and of the controller, separately, at each info level."""
    return {level: _count_loop(*_batch_loop(n, seed, k_in, level, **FIT_ENV), steps)
            for level in BATCH_INFO_LEVELS}


def _count_loop(envs, ctrl, obs, steps: int) -> dict[str, dict[str, float]]:
    for _ in range(5):  # past the first steps' one-off work
        obs, *_ = envs.step(ctrl(obs))
    totals: dict[str, dict[str, int]] = {}
    for _ in range(steps):
        done: dict[str, Any] = {}
        parts = (("controller", lambda done=done, obs=obs: done.setdefault("action", ctrl(obs))),
                 ("env", lambda done=done: done.setdefault("step", envs.step(done["action"]))))
        for name, fn in parts:
            counts = _count_operations(fn)
            totals[name] = {key: totals.get(name, {}).get(key, 0) + value for key, value in counts.items()}
        obs = done["step"][0]
    return {name: {key: value / steps for key, value in counts.items()} for name, counts in totals.items()}


def _sweep_times(points: int, workers_list: tuple[int, ...], seed: int) -> dict[str, Any]:
    """Wall time of a whole K_in sweep (points × 2 s runs), by process count."""
    from biped_env.experiments import Scenario, job, run_jobs

    kins = np.geomspace(0.05, 6.0, points)
    jobs = [job("afc", Scenario(), seed, k_in=float(k), filter_tau=0.02) for k in kins]
    out = {}
    for workers in workers_list:
        start = time.perf_counter()
        run_jobs(jobs, workers=workers, progress=False)
        out[str(workers)] = time.perf_counter() - start
    return out


def _profile(fn: Callable[[], None], top: int = 8) -> list[dict[str, Any]]:
    profiler = cProfile.Profile()
    profiler.enable()
    fn()
    profiler.disable()
    stats = pstats.Stats(profiler, stream=io.StringIO())
    rows = []
    for (file, line, name), (_, ncalls, tottime, cumtime, _) in stats.stats.items():  # type: ignore[attr-defined]
        rows.append({"function": f"{Path(file).name}:{line}({name})", "calls": ncalls,
                     "tottime_s": tottime, "cumtime_s": cumtime})
    rows.sort(key=lambda r: -r["tottime_s"])
    return rows[:top]


# ----------------------------------------------------------------------------- cold start
# Run in a fresh interpreter: the import's wall time, then the first episode; the process's CPU
# time at the end (interpreter start, import, the kernels' compiles or cache loads, the episode).
_COLD_CHILD = """
import json, resource, sys, time
t0 = time.perf_counter()
import biped_env, controllers
t1 = time.perf_counter()
import gymnasium as gym
from biped_env import accel
env = gym.make("Biped5AFC-v0")
ctrl = controllers.AFCCAController.from_env(env)
obs, _ = env.reset(seed=0)
ctrl.reset()
for _ in range(int(sys.argv[1])):
    obs, *_ = env.step(ctrl(obs))
t2 = time.perf_counter()
use = resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({"import_wall_s": t1 - t0, "episode_wall_s": t2 - t1,
                  "process_cpu_s": use.ru_utime + use.ru_stime,
                  "compiled_kernels": accel.compiled_kernels(), "jit": accel.enabled()}))
"""


def _cold_child(cache_dir: str, steps: int) -> dict[str, Any]:
    """One fresh process with numba's cache in ``cache_dir`` (numba then reads and writes only
    there, not the package's ``__pycache__``): its figures, and its wall time seen from here."""
    import subprocess

    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    env.pop("BIPED5AFC_JIT", None)  # (compiled, whatever the caller's setting)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _COLD_CHILD, str(steps)], env=env, check=True,
                         capture_output=True, text=True).stdout
    figures = json.loads(out.strip().splitlines()[-1])
    figures["process_wall_s"] = time.perf_counter() - t0
    return figures


def cold_start(steps: int = COLD_EPISODE_STEPS) -> dict[str, Any]:
    """The first start of the package: ``import biped_env, controllers`` (wall, s) and the first
    episode of Biped5AFC-v0 + AFC-CA (``steps`` control steps; the process's CPU time, s), in a
    fresh process with an empty numba cache ("cold"), then again with the cache that run wrote
    ("warm")."""
    import shutil
    import tempfile

    cache_dir = tempfile.mkdtemp(prefix="biped5afc-numba-cache-")
    try:
        cold = _cold_child(cache_dir, steps)
        warm = _cold_child(cache_dir, steps)
    finally:
        shutil.rmtree(cache_dir, ignore_errors=True)
    return {"what": "fresh processes; numba's cache in a new empty NUMBA_CACHE_DIR (cold), then the same "
                    "directory again (warm)",
            "episode_steps": steps, "cold": cold, "warm": warm}


def cold_goals(cold: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The cold-start goals from :func:`cold_start`'s figures."""
    imported, cpu = cold["cold"]["import_wall_s"], cold["cold"]["process_cpu_s"]
    return {"cold_import_wall_s": {"measured": imported, "goal": GOAL_COLD_IMPORT_S,
                                   "met": imported <= GOAL_COLD_IMPORT_S},
            "cold_first_episode_cpu_s": {"measured": cpu, "goal": GOAL_COLD_EPISODE_CPU_S,
                                         "met": cpu <= GOAL_COLD_EPISODE_CPU_S}}


def _cold_table(res: dict[str, Any]) -> list[str]:
    """The cold-start rows: import and first episode, cold and warm cache."""
    c = res["cold_start"]
    return [
        f"| first start (fresh process; {c['episode_steps']}-step episode of Biped5AFC-v0 + AFC-CA) | "
        "empty numba cache | cache written by that run |",
        "|---|---|---|",
        f"| `import biped_env, controllers`, wall s | {c['cold']['import_wall_s']:.2f} | "
        f"{c['warm']['import_wall_s']:.2f} |",
        f"| first episode, process CPU s (import, compiles, episode) | {c['cold']['process_cpu_s']:.2f} | "
        f"{c['warm']['process_cpu_s']:.2f} |",
        f"| first episode, wall s (after the import) | {c['cold']['episode_wall_s']:.2f} | "
        f"{c['warm']['episode_wall_s']:.2f} |",
        f"| kernels compiled or loaded | {len(c['cold']['compiled_kernels'])} | "
        f"{len(c['warm']['compiled_kernels'])} |",
    ]


# ----------------------------------------------------------------------------- main
def run(steps: int, repeats: int, seed: int, sweep_points: int, quick: bool) -> dict[str, Any]:
    import gymnasium as gym
    import mujoco

    import biped_env  # noqa: F401  (registers the env)
    from biped_env import Biped5AFCEnv
    from controllers import AFCCAController, PDController, controller_class
    from controllers.afc import DEFAULT_FILTER_TAU

    t_start = time.perf_counter()
    cold = cold_start()  # first, in fresh processes: nothing of this one's is warm there
    actions = _record_pd_actions(steps, seed)
    env = Biped5AFCEnv()
    made = gym.make("Biped5AFC-v0")
    ctrl_seq, qfrc_seq = _record_applied(env, actions, seed)
    raw_data = mujoco.MjData(env.model)

    ours = {
        "raw_native_us": _repeat(lambda: _time_raw_native(env.model, steps), repeats),
        "raw_python_us": _repeat(lambda: _time_raw_replay(env.model, raw_data, ctrl_seq, qfrc_seq, 1),
                                 repeats),
        "env_step_us": _repeat(lambda: _time_env(env, actions, seed), repeats),
        "make_env_step_us": _repeat(lambda: _time_env(made, actions, seed), repeats),
    }
    ours["overhead_us"] = ours["env_step_us"]["median"] - ours["raw_python_us"]["median"]
    ours["make_overhead_us"] = ours["make_env_step_us"]["median"] - ours["raw_python_us"]["median"]
    walker = _walker_case(steps, seed, repeats)
    walk = _walk_case(steps, seed, repeats)

    k_in = 1.0  # AFC-CA at K_in = 1 (IN = diag(H)) with the default 20 ms filter

    def afc(env):
        return AFCCAController.from_env(env, k_in=k_in)

    closed = {
        "pd_steps_per_s": _repeat(lambda: _time_closed_loop(PDController.from_env, steps, seed), repeats),
        "afc_steps_per_s": _repeat(lambda: _time_closed_loop(afc, steps, seed), repeats),
    }
    # Computed torque and the comparators of issue 12 at their defaults (controllers.REGISTRY).
    for kind in COMPARATOR_KINDS:
        closed[f"{kind}_steps_per_s"] = _repeat(
            lambda kind=kind: _time_closed_loop(controller_class(kind).from_env, steps, seed), repeats)
    batch_steps = max(200, steps // 8)
    batch_repeats = max(3, repeats // 2)
    batch_by_level = {
        level: {str(n): _batch_vs_raw(n, batch_steps, seed, k_in, batch_repeats, env.model, level, **FIT_ENV)
                for n in BATCH_SIZES}
        for level in BATCH_INFO_LEVELS}
    batch = batch_by_level[GOAL_INFO_LEVEL]
    batch_default = {str(n): _repeat(lambda n=n: _time_batch(n, batch_steps, seed, k_in), batch_repeats)
                     for n in DEFAULT_ENV_SIZES}
    walking_batch = walk_batch(batch_steps, batch_repeats, seed, k_in)

    def paper_run() -> float:
        start = time.perf_counter()
        _time_closed_loop(afc, 2000, seed)
        return time.perf_counter() - start

    paper_run_s = _repeat(paper_run, repeats)
    sweep = _sweep_times(sweep_points, (1, 2), seed)

    profile_env = _profile(lambda: _time_env(env, actions, seed))
    batch_env_n = 32

    def batch_once() -> None:
        _time_batch(batch_env_n, batch_steps, seed, k_in)

    profile_batch = _profile(batch_once)

    fits = _batch_fits(batch_by_level)
    fixed = fits[GOAL_INFO_LEVEL]["a_fixed_us"]
    batch8 = batch["8"]["over_raw"]["median"]
    operations = _operation_counts(COUNT_BATCH_N, seed, k_in)
    ratio_overhead = ours["overhead_us"] / walker["overhead_us"]
    walk_ratio = walk["overhead_us"] / walker["overhead_us"]
    walk_afc = walk["afc_steps_per_s"]["median"]
    batch32 = batch["32"]["over_raw"]["median"]
    afc_rate = closed["afc_steps_per_s"]["median"]
    return {
        "what": "µs per step unless stated; medians over repeats (min/max beside)",
        "harness": __doc__.split("Harness.")[1].strip(),
        "steps": steps, "repeats": repeats, "seed": seed, "quick": quick,
        "ours": ours,
        "walker2d_v5": walker,
        "walk": walk,
        "closed_loop": closed,
        "batch_us_per_model_step": batch,
        "batch_info_level": GOAL_INFO_LEVEL,
        "batch_us_per_model_step_by_info_level": batch_by_level,
        "batch_env": FIT_ENV,
        "batch_us_per_model_step_default_env": batch_default,
        "walk_batch": walking_batch,
        "batch_fit": fits,
        "batch_operations_per_step": {"n": COUNT_BATCH_N, "by_info_level": operations,
                                      "what": "Python-level operations executed per batch step "
                                              "(bytecode CALL, BINARY_OP, COMPARE_OP, subscripts)"},
        "batch_steps": batch_steps,
        "paper_run_2s_wall_s": paper_run_s,
        "kin_sweep": {"points": sweep_points, "wall_s_by_workers": sweep,
                      "speedup_2_workers": sweep["1"] / sweep["2"]},
        "goals": {
            "overhead_ratio_vs_walker": {"measured": ratio_overhead, "goal": GOAL_OVERHEAD_RATIO,
                                         "met": ratio_overhead <= GOAL_OVERHEAD_RATIO},
            "afc_closed_loop_steps_per_s": {"measured": afc_rate, "goal": GOAL_AFC_STEPS_PER_S,
                                            "met": afc_rate >= GOAL_AFC_STEPS_PER_S},
            "batch32_over_raw_native": {"measured": batch32, "goal": GOAL_BATCH_RATIO,
                                        "met": batch32 <= GOAL_BATCH_RATIO},
            "batch8_over_raw_native": {"measured": batch8, "goal": GOAL_BATCH8_RATIO,
                                       "met": batch8 <= GOAL_BATCH8_RATIO},
            "batch_fixed_us": {"measured": fixed, "goal": GOAL_BATCH_FIXED_US,
                               "met": fixed <= GOAL_BATCH_FIXED_US},
            "walk_overhead_ratio_vs_walker": {"measured": walk_ratio, "goal": GOAL_WALK_OVERHEAD_RATIO,
                                              "met": walk_ratio <= GOAL_WALK_OVERHEAD_RATIO},
            "walk_afc_closed_loop_steps_per_s": {"measured": walk_afc, "goal": GOAL_WALK_AFC_STEPS_PER_S,
                                                 "met": walk_afc >= GOAL_WALK_AFC_STEPS_PER_S},
            **walking_batch["goals"],
            **cold_goals(cold),
        },
        "cold_start": cold,
        "profile_env_step_top": profile_env,
        "profile_batch32_top": profile_batch,
        "afc_filter_tau_s": DEFAULT_FILTER_TAU,
        "versions": versions(),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                    "processor": platform.processor() or platform.machine(),
                    "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None},
        "wall_time_s": time.perf_counter() - t_start,
    }




def _batch_table(res: dict[str, Any]) -> list[str]:
    """The batched closed loop per N at each info level, the a + b·N fit and the operation counts."""
    levels = list(res["batch_us_per_model_step_by_info_level"])
    raw = res["ours"]["raw_native_us"]["median"]
    by_level = res["batch_us_per_model_step_by_info_level"]
    env = res.get("batch_env", {})
    lines = [f"Batched env + batched AFC-CA (K_in spread over the batch), backend \"{env.get('backend')}\" "
             f"with the physics on the calling thread (threads={env.get('threads')}) for every N, so that "
             "one per-copy cost b fits all N; × raw: each repeat against raw `mj_step` timed just before "
             "it (median, min–max of the ratios):", "",
             "| batched env + AFC-CA, N | " + " | ".join(
        f'info "{lv}": µs per model-step (min–max) | × raw' for lv in levels) + " |",
        "|---|" + "---|---|" * len(levels)]
    for n in by_level[levels[0]]:
        cells = []
        for lv in levels:
            d = by_level[lv][n]
            ratio = d["over_raw"] if "over_raw" in d else None  # (timed beside raw mj_step)
            cells += [f"{d['median']:.2f} ({d['min']:.2f}–{d['max']:.2f})",
                      f"{ratio['median']:.2f} ({ratio['min']:.2f}–{ratio['max']:.2f})" if ratio
                      else f"{d['median'] / raw:.2f}"]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    default = res.get("batch_us_per_model_step_default_env", {})
    if default:
        lines.append("| default backend and threads (info \"metrics\"): " + ", ".join(
            f"N = {n}: {d['median']:.2f} ({d['min']:.2f}–{d['max']:.2f})" for n, d in default.items())
            + " µs per model-step | " + " | ".join([""] * (2 * len(levels) - 1)) + " |")
    fits = res["batch_fit"]
    lines.append("| **fit t(N) = a + b·N** per batch step | " + " | ".join(
        f"a = {fits[lv]['a_fixed_us']:.1f} µs, b = {fits[lv]['b_per_copy_us']:.2f} µs | "
        f"b / raw = {fits[lv]['b_over_raw']:.2f}" for lv in levels) + " |")
    ops = res["batch_operations_per_step"]
    lines += ["", f"Python-level operations per batch step at N = {ops['n']} ({ops['what']}):", "",
              "| info level | part | calls | operators | comparisons | subscripts | bytecodes |",
              "|---|---|---|---|---|---|---|"]
    for lv, parts in ops["by_info_level"].items():
        for part, c in parts.items():
            lines.append(f"| {lv} | {part} | {c['calls']:.0f} | {c['operators']:.0f} | "
                         f"{c['comparisons']:.0f} | {c['subscripts']:.0f} | {c['bytecodes']:.0f} |")
    return lines


def _cold_markdown(res: dict[str, Any]) -> str:
    """SPEED.md's cold-start part alone (a ``--cold-only`` run without a full speed.json)."""
    g = res["goals"]
    lines = [*_cold_table(res), "", "| goal | measured | goal | met |", "|---|---|---|---|"]
    for key, text in (("cold_import_wall_s", "empty cache: `import biped_env, controllers`, wall s"),
                      ("cold_first_episode_cpu_s", "empty cache: first 2 s episode + AFC-CA, CPU s")):
        row = g[key]
        met = "yes" if row["met"] else "no"
        lines.append(f"| {text} | {row['measured']:.2f} | ≤ {row['goal']} | {met} |")
    return "\n".join(lines) + "\n"


def markdown(res: dict[str, Any]) -> str:
    """The SPEED.md table, from the JSON only."""
    if "ours" not in res:
        if "walk_batch" in res and "cold_start" not in res:
            return "\n".join(["| goal | measured | goal | met |", "|---|---|---|---|",
                              *_walk_batch_goal_rows(res["walk_batch"]), "",
                              *_walk_batch_table(res["walk_batch"])]) + "\n"
        return _cold_markdown(res)
    o, w, c, g = res["ours"], res["walker2d_v5"], res["closed_loop"], res["goals"]

    def m(d: dict[str, float], digits: int = 2) -> str:
        return f"{d['median']:.{digits}f} ({d['min']:.{digits}f}–{d['max']:.{digits}f})"

    def goal(key: str, text: str, sign: str, digits: int = 2) -> str:
        row = g[key]
        return (f"| {text} | {row['measured']:.{digits}f} | {sign} {row['goal']} | "
                f"{'yes' if row['met'] else 'no'} |")

    lines = [
        "| measurement | Biped5AFC-v0 | Walker2d-v5 |",
        "|---|---|---|",
        f"| raw `mj_step`, MuJoCo's loop (`nstep=`), µs/env step | {m(o['raw_native_us'])} | "
        f"{m(w['raw_native_us'])} (×{w['frame_skip']} substeps) |",
        f"| raw `mj_step`, Python loop, same trajectory, µs/env step | {m(o['raw_python_us'])} | "
        f"{m(w['raw_python_us'])} |",
        f"| `env.unwrapped.step`, µs | {m(o['env_step_us'])} | {m(w['env_step_us'])} |",
        f"| `gymnasium.make(...)` env step, µs | {m(o['make_env_step_us'])} | — |",
        f"| **Python overhead per step** (env − raw Python loop), µs | **{o['overhead_us']:.2f}** | "
        f"**{w['overhead_us']:.2f}** |",
        "",
        "| goal | measured | goal | met |",
        "|---|---|---|---|",
        goal("overhead_ratio_vs_walker", "our overhead / Walker2d's", "≤"),
        goal("afc_closed_loop_steps_per_s", "env + AFC-CA, control steps/s", "≥", 0),
    ]
    level = res.get("batch_info_level", "full")
    if "batch_fit" in res:
        lines += [
            goal("batch32_over_raw_native", f"batch N = 32 + batched AFC-CA (info \"{level}\"), "
                 "per model-step / raw `mj_step` (nstep)", "≤"),
            goal("batch8_over_raw_native", "… N = 8, per model-step / raw `mj_step` (nstep)", "≤"),
            goal("batch_fixed_us", f"fixed cost a per batch step (fit a + b·N, info \"{level}\"), µs",
                 "≤", 1),
        ]
    else:
        lines.append(goal("batch32_over_raw_native",
                          "batch N = 32 + batched AFC-CA, per model-step / raw `mj_step` (nstep)", "≤"))
    if "walk_batch" in res:
        lines += _walk_batch_goal_rows(res["walk_batch"])
    if "cold_start" in res:
        lines += [
            goal("cold_import_wall_s", "empty numba cache: `import biped_env, controllers`, wall s", "≤"),
            goal("cold_first_episode_cpu_s", "empty numba cache: first 2 s episode of Biped5AFC-v0 + AFC-CA, "
                 "process CPU s", "≤"),
        ]
    if "walk" in res and "walk_overhead_ratio_vs_walker" in g:
        wk = res["walk"]
        lines += [
            goal("walk_overhead_ratio_vs_walker", "Biped5Walk-v0 overhead / Walker2d's", "≤"),
            goal("walk_afc_closed_loop_steps_per_s", "Biped5Walk-v0 + AFC-CA, control steps/s", "≥", 0),
            "",
            "| walking (Biped5Walk-v0) | µs per step |",
            "|---|---|",
            f"| raw `mj_step`, MuJoCo's loop (`nstep=`) | {m(wk['raw_native_us'])} |",
            f"| raw `mj_step`, Python loop, same trajectory | {m(wk['raw_python_us'])} |",
            f"| `env.unwrapped.step` | {m(wk['env_step_us'])} |",
            f"| **Python overhead per step** | **{wk['overhead_us']:.2f}** |",
        ]
    if "cold_start" in res:
        lines += ["", *_cold_table(res)]
    lines += [
        "",
        "| closed loop / batch | value |",
        "|---|---|",
        f"| env + PD, control steps/s | {m(c['pd_steps_per_s'], 0)} |",
        f"| env + AFC-CA, control steps/s | {m(c['afc_steps_per_s'], 0)} |",
    ]
    for kind, name in COMPARATOR_KINDS.items():
        if f"{kind}_steps_per_s" in c:
            lines.append(f"| env + {name}, control steps/s | {m(c[f'{kind}_steps_per_s'], 0)} |")
    if "batch_fit" not in res:
        for n, d in res["batch_us_per_model_step"].items():
            lines.append(f"| batched env + AFC-CA, N = {n}, µs per model-step | {m(d)} |")
    sweep = res["kin_sweep"]
    lines += [
        f"| one 2 s paper run (env + AFC-CA, 2000 steps), s | {m(res['paper_run_2s_wall_s'], 3)} |",
        f"| K_in sweep, {sweep['points']} × 2 s runs, 1 process, s | {sweep['wall_s_by_workers']['1']:.2f} |",
        f"| K_in sweep, {sweep['points']} × 2 s runs, 2 processes, s | {sweep['wall_s_by_workers']['2']:.2f} "
        f"(×{sweep['speedup_2_workers']:.2f}) |",
        "",
    ]
    if "batch_fit" in res:
        lines += ["", *_batch_table(res)]
    if "walk_batch" in res:
        lines += ["", *_walk_batch_table(res["walk_batch"])]
    lines += [
        "",
        f"Machine: {res['machine']['platform']}, {res['machine']['cpu_count']} CPUs; "
        f"versions {', '.join(f'{k} {v}' for k, v in res['versions'].items())}; seed {res['seed']}; "
        f"{res['steps']} steps × {res['repeats']} repeats.",
    ]
    return "\n".join(lines) + "\n"


def _with_cold_start(path: Path) -> dict[str, Any]:
    """``path``'s speed.json (if there is one) with the cold-start rows and goals measured anew."""
    t_start = time.perf_counter()
    res = json.loads(path.read_text()) if path.exists() else {
        "what": "the first start of the package only (--cold-only)", "versions": versions(),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count()}}
    cold = cold_start()
    res["cold_start"] = cold
    res["goals"] = {**res.get("goals", {}), **cold_goals(cold)}
    res["wall_time_s"] = time.perf_counter() - t_start
    return res


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results)")
    ap.add_argument("--steps", type=int, default=20_000, help="steps per timed loop (default: 20000)")
    ap.add_argument("--repeats", type=int, default=7, help="repeats per timing, median reported (default: 7)")
    ap.add_argument("--sweep-points", type=int, default=31,
                    help="K_in points of the timed sweep (default: 31)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the recorded actions (default: 0)")
    ap.add_argument("--quick", action="store_true",
                    help="a short run (CI): fewer steps and repeats (default: off)")
    ap.add_argument("--refit", action="store_true",
                    help="recompute the batch fit and the goals from --out's speed.json (no timing; "
                         "default: off)")
    ap.add_argument("--cold-only", action="store_true",
                    help="time only the first start (import and first episode in fresh processes, empty "
                         "numba cache, then warm) and update those rows of --out's speed.json (default: off)")
    ap.add_argument("--walk-batch-only", action="store_true",
                    help="time only the walking batch line (batched Biped5Walk-v0 + AFC-CA against raw "
                         "mj_step at a walking state, N = 1, 8, 32, 128, both backends) and update those "
                         "rows of --out's speed.json (default: off)")
    args = ap.parse_args(argv)
    steps, repeats, points = (2000, 2, 4) if args.quick else (args.steps, args.repeats, args.sweep_points)
    if args.refit:
        res = refit(json.loads((args.out / "speed.json").read_text()))
    elif args.walk_batch_only:
        res = _with_walk_batch(args.out / "speed.json", max(200, steps // 8), max(3, repeats // 2), args.seed,
                               args.quick)
    elif args.cold_only:
        res = _with_cold_start(args.out / "speed.json")
    else:
        res = run(steps, repeats, args.seed, points, args.quick)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "speed.json").write_text(json.dumps(res, indent=1))
    table = markdown(res)
    (args.out / "SPEED.md").write_text("# Speed (generated by `python -m benchmarks.speed`)\n\n" + table)
    print(table)
    print(f"wall time {res['wall_time_s']:.1f} s; wrote {args.out / 'speed.json'} and "
          f"{args.out / 'SPEED.md'}", file=sys.stderr)
    return res


if __name__ == "__main__":
    main()
