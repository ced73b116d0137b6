"""Reproduce the paper's experiment (sections 3.2.1, 4, 5) and go past it.

    python -m benchmarks.paper --out results

writes into ``--out``: ``results.json`` (every number, the paper's beside ours, seed, versions,
machine, wall time), ``fig3a.png``/``fig3b.png`` (PD: joint angles, tracking errors),
``fig4a.png``/``fig4b.png`` (AFC-CA), ``fig_overlay.png`` (all controllers), ``kin_sweep.png`` +
``kin_sweep.json`` (ATE against K_in, section 3.2.1) and ``REPORT.md`` (generated, never edited).

ATE everywhere = mean over time (t = 0, Δt, …, 2 s) and over the five axes of |θ̄ᵢ − θᵢ|, rad
(:mod:`biped_env.metrics`).

Structure: every simulation is a :class:`Job` (a controller kind + parameters + a
:class:`Scenario` + a seed) and one function, :func:`run_jobs`, runs a list of them (here one
env per job, in a process pool). A batched vector env can replace it later without touching the
rest: the sweep, the tables and the figures only see the list of result dicts it returns.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["PAPER", "Scenario", "Job", "run_episode", "run_jobs", "kin_sweep", "find_optimum", "main"]

# The paper's own numbers (section 5 and the conclusions).
PAPER = {
    "ate_pd": 0.1604,  # rad
    "ate_afc": 0.0408,  # rad
    "afc_over_pd": 0.25,  # "merely 25 %"
    "pd_axis1_final_error": 0.048,  # rad, "12.47 % of the desired reference value"
    "pd_axis1_final_error_percent": 12.47,
    "afc_axis1_settling_time": 0.31,  # s, "to remain within 0.16 % of its desired reference value"
    "afc_settling_band": 0.0016,
    "afc_max_error_after_0p54": 0.0203,  # rad, "below 0.0203 rad (for all of the five axes) after 0.54 s"
    "k_in_optimum": 4.2,
    "k_in_swept": [0.2, 4.0],
}

DURATION = 2.0  # s, section 4
T0_LATE = 0.54  # s, section 5.2
# The runs whose torque hits the motor limit in the last quarter of the episode are limit cycles.
LATE_FRACTION = 0.25
PD_MODES = ("inertia", "direct")
# Filter constants (s) compared in the filter study; None = no filter.
FILTER_STUDY = (None, 0.002, 0.005, 0.010, 0.020, 0.050)
# K_in points of the sweep: a log grid over 0.05…6 and a refinement around its best point.
KIN_RANGE = (0.05, 6.0)
# The filter rule: the loop must stay stable for K_in from 1 up to this (a gain margin of 1.5:
# the real inertia may be a third smaller than the modelled diag(H)).
MARGIN_K_IN = 1.5


# ---------------------------------------------------------------------------------- scenarios
@dataclasses.dataclass(frozen=True)
class Scenario:
    """One experimental condition.

    Attributes:
      name: label in tables.
      disturbance: "paper" (pulses, section 4), "none", "sinusoid" (``amplitude`` N·m at
        ``frequency`` Hz on all axes) or "push" (``push_force`` N on the torso CoM, along +x, for
        0.1 s from 0.5 s).
      amplitude: pulse or sinusoid amplitude, N·m (paper: 50).
      frequency: Hz (sinusoid only).
      push_force: N (push only).
      noise: realistic sensor noise (``biped_env.sensors.REALISTIC_NOISE``) on, else ideal sensors.
      duration: s.
      plant_mass_scale: the simulated robot's link masses and inertias × this factor, while the
        controllers are built from the nominal robot's constants (plant/model mismatch).
    """

    name: str = "paper"
    disturbance: str = "paper"
    amplitude: float = 50.0
    frequency: float = 2.0
    push_force: float = 400.0
    noise: bool = False
    duration: float = DURATION
    plant_mass_scale: float = 1.0

    def _disturbance(self):
        from biped_env import disturbances

        kind = self.disturbance
        if kind == "paper":
            return disturbances.paper_disturbance(self.amplitude)
        if kind == "none":
            return None
        if kind == "sinusoid":
            return disturbances.Sinusoid(amplitude=self.amplitude, frequency=self.frequency)
        if kind == "push":
            return disturbances.TorsoPush(force=self.push_force, start=0.5, duration=0.1)
        raise ValueError(f"Scenario.disturbance must be paper, none, sinusoid or push, got {kind!r}")

    def _env_kwargs(self, nominal: bool) -> dict[str, Any]:
        from biped_env.params import RABBIT
        from biped_env.sensors import REALISTIC_NOISE

        params = RABBIT if nominal or self.plant_mass_scale == 1.0 else RABBIT.scaled(self.plant_mass_scale)
        return {"params": params, "sensor_noise": REALISTIC_NOISE if self.noise else None}

    def make_env(self, nominal: bool = False):
        """One env of this scenario (``nominal``: the robot the controllers are designed for)."""
        from biped_env.env import Biped5AFCEnv

        return Biped5AFCEnv(disturbance=self._disturbance(), **self._env_kwargs(nominal))

    def make_vec_env(self, num_envs: int):
        """``num_envs`` copies of this scenario in one batched vector env (no time limit)."""
        from biped_env.vector import Biped5AFCVectorEnv

        return Biped5AFCVectorEnv(num_envs, disturbance=[self._disturbance() for _ in range(num_envs)],
                                  **self._env_kwargs(nominal=False))

    def nominal_plant(self):
        """The PlantConstants the controllers are built from (the nominal robot)."""
        from biped_env.vector import Biped5AFCVectorEnv

        return Biped5AFCVectorEnv(1, disturbance=None, **self._env_kwargs(nominal=True)).plant

    def describe(self) -> str:
        kind = self.disturbance
        text = {
            "paper": f"pulses {self.amplitude:g} N·m, 0.5 s period, 10 % duty",
            "none": "no disturbance",
            "sinusoid": f"sinusoid {self.amplitude:g} N·m at {self.frequency:g} Hz",
            "push": f"torso push {self.push_force:g} N for 0.1 s at 0.5 s",
        }[kind]
        if self.plant_mass_scale != 1.0:
            text += f", robot mass ×{self.plant_mass_scale:g} (controllers tuned on the nominal robot)"
        return text + (", realistic sensor noise" if self.noise else "")


@dataclasses.dataclass(frozen=True)
class Job:
    """One simulation: controller ``kind`` ("pd", "afc", "ct") with ``params``, in ``scenario``."""

    kind: str
    params: tuple[tuple[str, Any], ...]
    scenario: Scenario
    seed: int = 0
    record: bool = False  # keep the trajectories (for figures)
    label: str = ""


def job(kind: str, scenario: Scenario, seed: int, record: bool = False, label: str = "", **params) -> Job:
    return Job(kind, tuple(sorted(params.items())), scenario, seed, record, label or kind)


def _controller_class(kind: str):
    from controllers import AFCCAController, ComputedTorqueController, PDController

    classes = {"pd": PDController, "afc": AFCCAController, "ct": ComputedTorqueController}
    if kind not in classes:
        raise ValueError(f"controller kind must be one of {sorted(classes)}, got {kind!r}")
    return classes[kind]


# ---------------------------------------------------------------------------------- the runner
# Controller parameters that may differ across the copies of one batch ((N,) arrays); others,
# such as computed torque's model scale, need a controller of their own.
BATCHED_PARAMS = frozenset({"k_in", "filter_tau", "bandwidth", "kp", "kd"})


def _batch_key(spec: Job) -> tuple:
    """Jobs with equal keys run together in one vector env: same controller kind, scenario and
    recording, and the same non-numeric parameters (numeric ones become per-copy arrays)."""
    fixed = tuple((k, v) for k, v in spec.params if not (k in BATCHED_PARAMS and _is_number(v)))
    return spec.kind, spec.scenario, spec.record, fixed


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _stacked_params(specs: Sequence[Job]) -> dict[str, Any]:
    """Per-job parameters as one controller's: equal values stay scalars, others become (N,)."""
    names = [k for k, _ in specs[0].params]
    out: dict[str, Any] = {}
    for name in names:
        values = [dict(spec.params)[name] for spec in specs]
        same = all(v == values[0] for v in values)
        out[name] = values[0] if same or not _is_number(values[0]) else np.array(values, dtype=np.float64)
    return out


def run_batch(specs: Sequence[Job]) -> list[dict[str, Any]]:
    """Run jobs of one :func:`_batch_key` together in a batched vector env (issue 5) with one
    batched controller (its numeric parameters, e.g. K_in, are (N,) arrays). Results equal those
    of one env per job (tests/test_paper.py checks it)."""
    from biped_env import metrics

    specs = list(specs)
    if len({_batch_key(spec) for spec in specs}) != 1:
        raise ValueError("run_batch: the jobs differ in kind, scenario, recording or non-numeric params")
    first, n = specs[0], len(specs)
    scenario = first.scenario
    envs = scenario.make_vec_env(n)
    # The controller knows the nominal robot only (differs from the env when plant_mass_scale != 1).
    plant = envs.plant if scenario.plant_mass_scale == 1.0 else scenario.nominal_plant()
    ctrl = _controller_class(first.kind).from_env(plant, **_stacked_params(specs))
    n_steps = int(round(scenario.duration / envs.dt))
    obs, info = envs.reset(seed=[spec.seed for spec in specs])
    ctrl.reset()
    step_target = np.array(obs["theta_ref"], dtype=np.float64)  # (N, 5)
    errors = np.empty((n_steps + 1, n, 5))
    refs = np.empty((n_steps + 1, n, 5))
    torques = np.empty((n_steps, n, 5))
    errors[0] = info["tracking_error"]
    refs[0] = obs["theta_ref"]
    ended = np.full(n, -1)  # step at which a copy terminated (-1: never)
    reasons: list[str | None] = [None] * n
    saturated_late = np.zeros(n, dtype=bool)
    late_start = int(n_steps * (1.0 - LATE_FRACTION))
    for k in range(n_steps):
        obs, _, terminated, _, info = envs.step(ctrl(obs))
        errors[k + 1] = info["tracking_error"]
        refs[k + 1] = obs["theta_ref"]
        torques[k] = info["joint_torque"]
        if k >= late_start:
            saturated_late |= info["action_clipped"] & (ended < 0)
        if terminated.any():
            for i in np.flatnonzero(terminated & (ended < 0)):
                ended[i], reasons[i] = k, envs.sim.reasons[i]
            if (ended >= 0).all():
                break
    envs.close()
    time_s = np.arange(n_steps + 1) * envs.dt
    results = []
    for i, spec in enumerate(specs):
        status, reason = "stable", None
        if ended[i] >= 0:
            status, reason = "unstable", reasons[i]
        elif saturated_late[i]:
            status, reason = "limit_cycle", "torque limit hit in the last quarter of the run"
        result: dict[str, Any] = {
            "label": spec.label, "kind": spec.kind, "params": dict(spec.params),
            "scenario": dataclasses.asdict(spec.scenario), "seed": spec.seed,
            "status": status, "reason": reason,
            "t_end": (ended[i] + 1) * envs.dt if status == "unstable" else scenario.duration,
        }
        if status == "unstable":
            result["ate"] = None
        else:
            result.update(metrics.summarize(time_s, errors[:, i], step_target[i], torques[:, i], t0=T0_LATE))
            if spec.record:
                result["trajectory"] = {
                    "time": time_s, "error": errors[:, i], "theta_ref": refs[:, i],
                    "theta": refs[:, i] - errors[:, i], "torque": torques[:, i],
                }
        results.append(result)
    return results


def run_episode(spec: Job) -> dict[str, Any]:
    """Run one job in its own env; the metrics (and, with ``record``, the trajectories)."""
    return run_batch([spec])[0]


def _worker_init() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def run_jobs(jobs: Sequence[Job], workers: int = 1, desc: str | None = None,
             progress: bool = True, batch_size: int = 64) -> list[dict[str, Any]]:
    """THE inner runner: run ``jobs`` and return one result dict each, in order.

    Jobs that differ only in numeric controller parameters (a K_in sweep) run together in
    batched vector envs of up to ``batch_size`` copies; the batches are shared out over
    ``workers`` processes (a chunk each, so both cores work on a sweep).
    """
    from tqdm import tqdm

    jobs = list(jobs)
    groups: dict[tuple, list[int]] = {}
    for index, spec in enumerate(jobs):
        groups.setdefault(_batch_key(spec), []).append(index)
    chunks: list[list[int]] = []
    for members in groups.values():
        size = min(batch_size, max(1, math.ceil(len(members) / max(1, workers))))
        chunks.extend(members[i: i + size] for i in range(0, len(members), size))
    bar = tqdm(total=len(jobs), desc=desc, disable=not progress, unit="run", file=sys.stderr)
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    batches = [[jobs[i] for i in chunk] for chunk in chunks]
    if workers <= 1 or len(batches) < 2:
        outputs = (run_batch(batch) for batch in batches)
        for chunk, output in zip(chunks, outputs, strict=True):
            for i, result in zip(chunk, output, strict=True):
                results[i] = result
            bar.update(len(chunk))
    else:
        import multiprocessing as mp

        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init) as pool:
            for chunk, output in zip(chunks, pool.map(run_batch, batches), strict=True):
                for i, result in zip(chunk, output, strict=True):
                    results[i] = result
                bar.update(len(chunk))
    bar.close()
    return results  # type: ignore[return-value]


# ---------------------------------------------------------------------------------- K_in sweep
def kin_grid(n: int, lo: float = KIN_RANGE[0], hi: float = KIN_RANGE[1]) -> np.ndarray:
    """n log-spaced K_in values over [lo, hi], plus K_in = 1 (IN = diag(H), section 3.2.1 step 3)
    and K_in = 1.5 (the margin the filter rule asks for, :func:`filter_study`)."""
    return np.union1d(np.round(np.geomspace(lo, hi, n), 6), [1.0, MARGIN_K_IN])


def refine_grid(kins: np.ndarray, ates: Sequence[float | None], n: int) -> np.ndarray:
    """n new K_in points between the neighbours of the best stable point (denser where it matters)."""
    values = np.array([np.inf if a is None else a for a in ates])
    best = int(np.argmin(values))
    lo = kins[max(best - 1, 0)]
    hi = kins[min(best + 1, len(kins) - 1)]
    new = np.geomspace(lo, hi, n + 2)[1:-1]
    return np.setdiff1d(np.round(new, 6), np.round(kins, 6))


def find_optimum(kins: Sequence[float], results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The K_in of least ATE among stable points, and whether it is interior."""
    ates = np.array([r["ate"] if r["status"] == "stable" else np.inf for r in results])
    if not np.isfinite(ates).any():
        return {"k_in": None, "ate": None, "interior": False, "index": None}
    best = int(np.argmin(ates))
    interior = 0 < best < len(ates) - 1 and ates[best - 1] > ates[best] < ates[best + 1]
    return {"k_in": float(kins[best]), "ate": float(ates[best]), "interior": bool(interior), "index": best}


def kin_sweep(kins: Sequence[float], scenario: Scenario, filter_tau: float | None, seed: int,
              runner: Callable[..., list[dict[str, Any]]], desc: str = "K_in sweep",
              **runner_kw) -> dict[str, Any]:
    """ATE of AFC-CA against K_in (section 3.2.1), every point kept (unstable ones flagged)."""
    kins = np.sort(np.asarray(kins, dtype=np.float64))
    jobs = [job("afc", scenario, seed, k_in=float(k), filter_tau=filter_tau) for k in kins]
    results = runner(jobs, desc=desc, **runner_kw)
    return {
        "filter_tau": filter_tau,
        "k_in": kins.tolist(),
        "ate": [r["ate"] if r["status"] == "stable" else None for r in results],
        "ate_raw": [r.get("ate") for r in results],
        "max_error_after_t0": [r.get("max_error_after_t0") for r in results],
        "status": [r["status"] for r in results],
        "optimum": find_optimum(kins, results),
    }


def good_range(sweep: dict[str, Any], tolerance: float = 0.10) -> tuple[float, float] | None:
    """The K_in span (contiguous around the optimum) whose ATE is within ``tolerance`` of the best."""
    opt = sweep["optimum"]
    if opt["index"] is None:
        return None
    ates = [np.inf if a is None else a for a in sweep["ate"]]
    limit = opt["ate"] * (1.0 + tolerance)
    lo = hi = opt["index"]
    while lo > 0 and ates[lo - 1] <= limit:
        lo -= 1
    while hi < len(ates) - 1 and ates[hi + 1] <= limit:
        hi += 1
    return sweep["k_in"][lo], sweep["k_in"][hi]


# ---------------------------------------------------------------------------------- figures
AXIS_LABELS = [f"θ{i}" for i in range(1, 6)]
COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_angles(traj: dict[str, np.ndarray], title: str, path: Path) -> None:
    """Figure 3a/4a: actual joint angles θᵢ [rad] against time [s], references dashed."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i in range(5):
        ax.plot(traj["time"], traj["theta"][:, i], color=COLORS[i], label=f"θ{i + 1}")
        ax.plot(traj["time"], traj["theta_ref"][:, i], color=COLORS[i], ls="--", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint angle θi [rad]")
    ax.set_xlim(0, traj["time"][-1])
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(ncol=5, fontsize=8, title="dashed: reference θ̄i", title_fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_errors(traj: dict[str, np.ndarray], title: str, path: Path) -> None:
    """Figure 3b/4b: tracking errors TEᵢ = θ̄ᵢ − θᵢ [rad] against time [s]."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i in range(5):
        ax.plot(traj["time"], traj["error"][:, i], color=COLORS[i], label=f"TE{i + 1}")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tracking error TEi [rad]")
    ax.set_xlim(0, traj["time"][-1])
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(ncol=5, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_overlay(runs: dict[str, dict[str, Any]], path: Path) -> None:
    """All controllers: TEᵢ per axis (one panel per axis), plus the mean |TE| over the axes."""
    plt = _plt()
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    for label, run in runs.items():
        traj = run["trajectory"]
        for i in range(5):
            axes.flat[i].plot(traj["time"], traj["error"][:, i], lw=1.0, label=label)
        axes.flat[5].plot(traj["time"], np.abs(traj["error"]).mean(axis=1), lw=1.0,
                          label=f"{label} (ATE {run['ate']:.4f} rad)")
    for i in range(5):
        axes.flat[i].set_ylabel(f"TE{i + 1} [rad]")
        axes.flat[i].grid(alpha=0.3)
    axes.flat[5].set_ylabel("mean over axes |TEi| [rad]")
    axes.flat[5].set_yscale("log")
    axes.flat[5].grid(alpha=0.3)
    axes.flat[5].legend(fontsize=7)
    axes.flat[0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Tracking error of every controller, paper scenario")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_sweep(sweeps: Sequence[dict[str, Any]], main_tau: float | None, path: Path,
               pd_ate: float | None = None) -> None:
    """ATE against K_in (log x), one curve per filter constant; unstable points as ×, optimum ★."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    finite = [a for s in sweeps for a in s["ate"] if a is not None]
    top = max(finite) * 1.6 if finite else 1.0
    for n, sweep in enumerate(sweeps):
        color = f"C{n}"
        tau = sweep["filter_tau"]
        label = "no filter" if tau is None else f"filter τ = {tau * 1e3:g} ms"
        main = tau == main_tau
        kins = np.array(sweep["k_in"])
        ates = np.array([np.nan if a is None else a for a in sweep["ate"]])
        ax.plot(kins, ates, "o-" if main else ".-", color=color, lw=2.0 if main else 0.8,
                ms=4 if main else 3, label=label + (" (chosen)" if main else ""))
        bad = np.array([s != "stable" for s in sweep["status"]])
        if bad.any():
            ax.plot(kins[bad], np.full(bad.sum(), top * (1.0 + 0.05 * n)), "x", color=color, ms=6)
        opt = sweep["optimum"]
        if opt["k_in"] is not None and main:
            ax.plot([opt["k_in"]], [opt["ate"]], "*", color="k", ms=14, zorder=5,
                    label=f"optimum K_in = {opt['k_in']:.3g} (ATE {opt['ate']:.4f} rad)")
    if pd_ate is not None:
        ax.axhline(pd_ate, color="gray", ls=":", label=f"pure PD (ATE {pd_ate:.4f} rad)")
    ax.axvline(PAPER["k_in_optimum"], color="gray", ls="--", lw=0.8, label="paper's optimum K_in = 4.2")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("K_in (coefficient of the estimated inertia matrix, eq. 10)")
    ax.set_ylabel("ATE [rad] (mean over time and 5 axes of |θ̄i − θi|)")
    ax.set_title("AFC-CA tuning curve (section 3.2.1); × at the top = unstable / limit cycle")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="center right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------- report
def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return f"{x:.{digits}g}" if abs(x) < 1e-3 or abs(x) >= 1e4 else f"{x:.{digits}f}"
    return str(x)


def _interval(edge: Sequence[float | None] | None, upper: bool = False) -> str:
    """'a–b' for a stability edge [last stable, first unstable]."""
    if edge is None:
        return "?"
    lo, hi = edge
    if upper:
        return "beyond the sweep" if hi is None else f"{hi:.3g}"
    return f"{lo:.3g} (the whole sweep)" if hi is None else f"{lo:.3g}–{hi:.3g}"


def _compare_settle(ours: float) -> str:
    paper = PAPER["afc_axis1_settling_time"]
    if abs(ours - paper) <= 0.1 * paper:
        diff = 100 * abs(ours - paper) / paper
        return f"ours ({ours:.3f} s) is within {diff:.0f} % of the paper's {paper} s."
    return f"ours settles {'faster' if ours < paper else 'slower'} than the paper's {paper} s."


def _row_ate(results: dict[str, Any], key: str) -> str:
    run = results[key]
    return _fmt(run.get("ate")) if run["status"] == "stable" else run["status"]


def _robustness_note(rows: Sequence[dict[str, Any]], runs: dict[str, Any]) -> str:
    """Sentences on the robustness rows (generated from the numbers)."""
    def get(case: str, ctrl: str) -> dict[str, Any] | None:
        return next((r for r in rows if r["case"].startswith(case) and r["controller"] == ctrl), None)

    nominal = {"PD (inertia)": "pd_inertia", "PD (direct)": "pd_direct", "AFC-CA": "afc",
               "computed torque": "ct"}
    changes = []
    for ctrl, key in nominal.items():
        row = get("noise", ctrl)
        if row and row["ate"] is not None and runs[key].get("ate"):
            changes.append(f"{ctrl} {100 * (row['ate'] / runs[key]['ate'] - 1):+.1f} %")
    text = "Sensor noise changes the ATE by " + ", ".join(changes) + ". "
    ct_rows = [r for r in rows if r["case"].startswith("model mass") and r["ate"] is not None]
    if ct_rows and runs["ct"].get("ate"):
        worst = max(ct_rows, key=lambda r: r["ate"])
        text += (f"Computed torque with a wrong mass model is worst at {worst['case']} "
                 f"({100 * (worst['ate'] / runs['ct']['ate'] - 1):+.0f} % ATE). ")
    tuned, unit = get("robot mass ×0.8", "AFC-CA"), get("robot mass ×0.8", "AFC-CA K_in=1")
    if tuned is None or unit is None:
        return text
    text += ("Plant mismatch (the robot lighter or heavier than the constants the controllers were "
             "built from): ")
    if tuned["status"] != "stable":
        text += ("AFC-CA at the tuned optimum K_in falls into a torque-limit cycle on a 20 % lighter robot, "
                 "because a lighter robot raises the effective K_in past the stability edge the optimum "
                 "sits on; ")
    else:
        text += "AFC-CA at the tuned optimum K_in stays stable on a 20 % lighter robot; "
    text += ("with K_in = 1 it " + ("stays stable" if unit["status"] == "stable" else "is unstable too")
             + f" (ATE {_fmt(unit['ate'])} rad). On a real robot, back off from the optimum.")
    return text


def write_report(res: dict[str, Any], path: Path) -> None:
    """REPORT.md from results.json's content (generated; never hand-edited)."""
    ours = res["ours"]
    pd, pdd, afc, ct = (res["runs"][k] for k in ("pd_inertia", "pd_direct", "afc", "ct"))
    p = PAPER
    ratio_i, ratio_d = ours["afc_over_pd_inertia"], ours["afc_over_pd_direct"]
    lines = [
        "# Paper reproduction: PD vs AFC-CA on the 5-link biped",
        "",
        "Generated by `python -m benchmarks.paper` — do not edit by hand. "
        f"Seed {res['seed']}, {res['machine']['platform']}, wall time {res['wall_time_s']:.1f} s.",
        "",
        f"Scenario: step to θ̄ = {list(res['config']['target'])} rad at t = 0, "
        f"{res['config']['scenario']}, {DURATION:g} s at 1 kHz. "
        "**ATE** = mean over time (t = 0 … 2 s) and over the five axes of |θ̄ᵢ − θᵢ| (rad). "
        f"AFC-CA: K_in = {_fmt(ours['k_in'], 3)} ({res['config']['k_in_source']}), filter on Q' "
        f"τ = {res['config']['filter_tau_label']}. PD: λ = 30/s (Kp = 900, Kd = 60), two readings: "
        "*inertia* (T = diag(H)·a, default) and *direct* (gains in N·m/rad, N·m·s/rad).",
        "",
        "## Paper vs ours (section 5)",
        "",
        "| quantity | paper | ours | comment |",
        "|---|---|---|---|",
    ]

    def sentence_ratio() -> str:
        def word(r: float) -> str:
            return "a larger reduction than" if r < 0.25 else "a smaller reduction than"

        return (f"Against PD's direct reading the ratio is {100 * ratio_d:.0f} %, {word(ratio_d)} the "
                f"paper's 25 %; against the inertia reading (a stiffer PD) {100 * ratio_i:.0f} %, "
                f"{word(ratio_i)} the paper's. AFC-CA cannot go below the ≈ {ours['ate_step_floor']:.4f} rad "
                "of the λ = 30/s step transient it shares with PD, so the ratio depends mostly on how "
                "badly the PD reading handles gravity, coupling and the pulses.")

    pd_ax1 = pdd["final_error"][0]
    pd_ax1_pct = pdd["final_error_percent_of_step"][0]
    afc_settle = afc["settling_time_paper_0p16pct_until_0.5s"][0]
    afc_settle_all = afc["settling_time_paper_0p16pct"][0]
    afc_late = afc["max_error_after_t0"]
    rows = [
        ("ATE, pure PD", f"{p['ate_pd']}", f"{_row_ate(res['runs'], 'pd_inertia')} (inertia), "
         f"{_row_ate(res['runs'], 'pd_direct')} (direct)",
         f"Ours is {p['ate_pd'] / pd['ate']:.0f}× (inertia) / {p['ate_pd'] / pdd['ate']:.1f}× (direct) "
         "smaller: "
         "the paper's robot parameters (Tzafestas/Lum) are unavailable and we use RABBIT's, and "
         "the paper does not define ATE precisely; the step transient alone gives ≈ "
         f"{ours['ate_step_floor']:.4f} rad with λ = 30/s."),
        ("ATE, AFC-CA", f"{p['ate_afc']}", _row_ate(res["runs"], "afc"),
         "Ours sits close to the step-transient floor of the λ = 30/s outer loop "
         f"({ours['ate_step_floor']:.4f} rad, computed torque with the exact model reaches "
         f"{_fmt(ct['ate'])}); the paper's is higher, consistent with its larger PD error."),
        ("ATE ratio AFC-CA / PD", "25 %", f"{100 * ratio_i:.1f} % (inertia), {100 * ratio_d:.1f} % (direct)",
         sentence_ratio()),
        ("PD axis-1 error at the end",
         f"{p['pd_axis1_final_error']} rad ({p['pd_axis1_final_error_percent']} %)",
         f"{abs(pd_ax1):.4f} rad ({pd_ax1_pct:.2f} %) direct; {abs(pd['final_error'][0]):.4f} rad "
         f"({pd['final_error_percent_of_step'][0]:.2f} %) inertia",
         "The direct reading (gains as N·m/rad) leaves a gravity-induced steady error of the same "
         "size as the paper's, which suggests the paper's PD is that reading; through diag(H) the "
         "loop is stiffer and the error several times smaller."),
        ("AFC-CA axis-1 settling into 0.16 % of θ̄₁", f"{p['afc_axis1_settling_time']} s",
         f"{_fmt(afc_settle, 3)} s (before the 0.5 s pulse); whole run: {_fmt(afc_settle_all, 3)}",
         "Settling measured as the time after which |TE₁| stays within 0.16 % of 0.385 rad "
         "(0.62 mrad) up to the next pulse at 0.5 s; "
         + (_compare_settle(afc_settle) if afc_settle is not None else "ours does not settle into "
            "that band before 0.5 s.")
         + (" Every later pulse kicks the error out of the band again (one sample of delay plus the "
            "filter let part of each 50 N·m edge through), so it never stays there to the end."
            if afc_settle_all is None else "")),
        ("AFC-CA max error after 0.54 s", f"< {p['afc_max_error_after_0p54']} rad",
         f"{afc_late:.4f} rad", (
             "Within the paper's bound: " if afc_late < p["afc_max_error_after_0p54"] else
             "Above the paper's bound: ")
         + "the residual error comes from the pulse edges at 1.0 and 1.5 s, which the delayed, "
           "filtered estimate cancels only after a few ms."),
        ("optimum K_in", f"{p['k_in_optimum']} (swept 0.2…4.0)",
         f"{_fmt(res['sweep']['optimum']['k_in'], 3)} (swept {res['sweep']['k_in'][0]:.3g}…"
         f"{res['sweep']['k_in'][-1]:.3g}, {len(res['sweep']['k_in'])} points)",
         "Our optimum depends on the sensor chain (NOTES.md §2): with exact sensors, one sample of delay "
         f"and no filter the loop is stable only up to K_in ≈ {_interval(res['unfiltered_stability_limit'])} "
         f"(it diverges from {_interval(res['unfiltered_divergence_limit'], upper=True)}); the "
         f"{res['config']['filter_tau_label']} filter on Q' moves the edge to "
         f"{_interval(res['stability_limit'])}, and the ATE keeps falling with K_in up to that edge, so "
         "the optimum sits just below it. The paper's 4.2 (outside its own 0.2…4.0 sweep) reflects its "
         "own Simulink loop and sensor model, which the paper does not give."),
    ]
    for q, a, b, c in rows:
        lines.append(f"| {q} | {a} | {b} | {c} |")
    lines += [
        "",
        f"AFC-CA under the paper's disturbance (ATE {afc['ate']:.4f} rad) "
        + ("tracks at least as well as" if afc["ate"] <= res["runs"]["pd_inertia_nodist"]["ate"] else
           "tracks worse than")
        + f" PD without any disturbance (ATE {res['runs']['pd_inertia_nodist']['ate']:.4f} rad inertia, "
        f"{res['runs']['pd_direct_nodist']['ate']:.4f} rad direct).",
        "",
        "## All metrics, paper scenario",
        "",
        "| controller | ATE [rad] | RMSE [rad] | max error after 0.54 s [rad] "
        "| settling 2 % (max over axes) [s] | RMS torque [N·m] | peak torque [N·m] |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, run in res["runs"].items():
        if run["status"] != "stable":
            lines.append(f"| {key} | {run['status']} | | | | | |")
            continue
        st = run["settling_time_2pct"]
        st_max = None if any(s is None for s in st) else max(st)
        ce = run["control_effort"]
        lines.append(f"| {key} | {run['ate']:.4f} | {run['rmse']:.4f} | {run['max_error_after_t0']:.4f} | "
                     f"{_fmt(st_max, 3) if st_max is not None else 'not settled'} | "
                     f"{ce['rms_torque']:.0f} | {ce['peak_torque']:.0f} |")
    lines += ["", "Per-axis ATE [rad] (axes 1…5):", ""]
    for key, run in res["runs"].items():
        if run["status"] == "stable":
            lines.append(f"- {key}: " + ", ".join(f"{v:.4f}" for v in run["ate_per_axis"]))
    # sweep and filter study
    sw = res["sweep"]
    n_bad = sum(s != "stable" for s in sw["status"])
    lines += [
        "",
        "## K_in tuning curve (section 3.2.1)",
        "",
        f"{len(sw['k_in'])} points over {sw['k_in'][0]:.3g}…{sw['k_in'][-1]:.3g} (log grid plus a "
        f"refinement around the best point), filter τ = {res['config']['filter_tau_label']}: optimum "
        f"K_in = {_fmt(sw['optimum']['k_in'], 3)}, ATE {_fmt(sw['optimum']['ate'])} rad, "
        f"{'interior' if sw['optimum']['interior'] else 'NOT interior'}; {n_bad} point(s) unstable or in a "
        "torque-limit cycle (× in `kin_sweep.png`). See `kin_sweep.json`.",
    ]
    if res.get("filter_study"):
        lines += [
            "",
            "### Filter constant (decision)",
            "",
            "| filter τ | optimum K_in | ATE at optimum [rad] | max error after 0.54 s there [rad] "
            f"| K_in range within 10 % of that ATE | stable K_in range | stable on [1, {MARGIN_K_IN:g}] |",
            "|---|---|---|---|---|---|---|",
        ]
        for row in res["filter_study"]["rows"]:
            lines.append(f"| {row['label']} | {_fmt(row['k_in'], 3)} | {_fmt(row['ate'])} | "
                         f"{_fmt(row['max_error_after_t0'])} | {row['good_range']} | {row['stable_range']} | "
                         f"{'yes' if row['margin_ok'] else 'no'} |")
        lines += ["", res["filter_study"]["decision"]]
    # past the paper
    lines += ["", "## Going past the paper", "", "### Robustness", "",
              f"Sensor noise: `REALISTIC_NOISE` = {res['noise_levels']}.", "",
              "| case | controller | ATE [rad] | max error after 0.54 s [rad] |", "|---|---|---|---|"]
    for row in res["robustness"]:
        lines.append(f"| {row['case']} | {row['controller']} | {_fmt(row['ate'])} "
                     f"{'' if row['status'] == 'stable' else '(' + row['status'] + ')'} | "
                     f"{_fmt(row['max_error_after_t0'])} |")
    lines += ["", _robustness_note(res["robustness"], res["runs"])]
    lines += ["", "### Disturbance variety", "",
              "| disturbance | " + " | ".join(res["variety_controllers"]) + " |",
              "|---|" + "---|" * len(res["variety_controllers"])]
    for name, row in res["variety"].items():
        cells = [(_fmt(v["ate"]) if v["status"] == "stable" else v["status"]) for v in row.values()]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "ATE in rad. " + res["variety_note"], ""]
    path.write_text("\n".join(lines) + "\n")


# ---------------------------------------------------------------------------------- main
def _tau_label(tau: float | None) -> str:
    return "off" if tau is None else f"{tau * 1e3:g} ms"


def _parse_tau(text: str) -> float | None:
    if text.lower() in ("none", "off", "0"):
        return None
    value = float(text)
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"--filter-tau must be positive seconds or 'none', got {text!r}")
    return value


def _positive(text: str) -> float:
    value = float(text)
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    from controllers import DEFAULT_FILTER_TAU

    ap = argparse.ArgumentParser(prog="python -m benchmarks.paper", description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder (default results/)")
    ap.add_argument("--amplitude", type=float, default=50.0,
                    help="disturbance pulse amplitude, N·m (paper 50)")
    ap.add_argument("--noise", action=argparse.BooleanOptionalAction, default=False,
                    help="realistic sensor noise in the paper scenario (default off: ideal sensors)")
    ap.add_argument("--kin", type=_positive, default=None,
                    help="AFC-CA K_in for the main runs (default: the optimum our sweep finds)")
    ap.add_argument("--filter-tau", type=_parse_tau, default=DEFAULT_FILTER_TAU,
                    help=f"AFC-CA filter time constant on Q', s, or 'none' (default {DEFAULT_FILTER_TAU})")
    ap.add_argument("--quick", action="store_true", help="fewer sweep points, no filter study (CI)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="processes for the runs (default min(2, cpu count))")
    ap.add_argument("--no-video", action="store_true", help="do not write the video (issue 4's hook)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    return ap


def write_video(out: Path, enabled: bool, scenario: Scenario, afc_kwargs: dict[str, Any]) -> str | None:
    """``out/pd_vs_afc.mp4``: PD and AFC-CA side by side in ``scenario`` (issue 4)."""
    if not enabled:
        return None
    from biped_env.video import write_paper_comparison

    env_kwargs = {"disturbance": scenario._disturbance(), **scenario._env_kwargs(nominal=True)}
    return str(write_paper_comparison(out, env_kwargs=env_kwargs, afc_kwargs=afc_kwargs).path)


def _versions() -> dict[str, str]:
    import gymnasium
    import mujoco

    return {"python": platform.python_version(), "mujoco": mujoco.__version__,
            "gymnasium": gymnasium.__version__, "numpy": np.__version__}


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items() if k != "trajectory"}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def stability_limit(sweep: dict[str, Any], statuses: tuple[str, ...] = ("unstable", "limit_cycle")
                    ) -> list[float | None] | None:
    """[last stable K_in, first K_in above it whose status is in ``statuses``] above the optimum."""
    opt = sweep["optimum"]["index"]
    if opt is None:
        return None
    last = sweep["k_in"][opt]
    for k, status in zip(sweep["k_in"][opt:], sweep["status"][opt:], strict=True):
        if status in statuses:
            return [last, k]
        if status == "stable":
            last = k
    return [last, None]


def _stable_range(sweep: dict[str, Any]) -> str:
    ks = [k for k, s in zip(sweep["k_in"], sweep["status"], strict=True) if s == "stable"]
    return f"{min(ks):.3g}…{max(ks):.3g}" if ks else "none"


def filter_study(sweeps: Sequence[dict[str, Any]], chosen: float | None,
                 chosen_edge: Sequence[float | None] | None = None) -> dict[str, Any]:
    """The filter-constant comparison (same coarse K_in grid for every τ) and the decision rule.

    ``chosen_edge``: the stability edge of the chosen τ from the refined sweep (for the margin).
    """
    rows = []
    for sw in sweeps:
        gr = good_range(sw)
        opt = sw["optimum"]
        late = None if opt["index"] is None else sw["max_error_after_t0"][opt["index"]]
        row = {
            "filter_tau": sw["filter_tau"], "label": _tau_label(sw["filter_tau"]),
            "k_in": opt["k_in"], "ate": opt["ate"], "max_error_after_t0": late,
            "good_range": "none" if gr is None else f"{gr[0]:.3g}…{gr[1]:.3g}",
            "good_range_ratio": None if gr is None else gr[1] / gr[0],
            "stable_range": _stable_range(sw),
        }
        rows.append(row)
        row["k_in_1_status"] = next(
            (st for k, st in zip(sw["k_in"], sw["status"], strict=True) if abs(k - 1.0) < 1e-9), None)
        row["margin_ok"] = all(st == "stable" for k, st in zip(sw["k_in"], sw["status"], strict=True)
                               if 1.0 - 1e-9 <= k <= MARGIN_K_IN + 1e-9)
        row["ate_at_k_in_1"] = next(
            (a for k, a in zip(sw["k_in"], sw["ate"], strict=True) if abs(k - 1.0) < 1e-9), None)
        row["stability_edge"] = stability_limit(sw)
    best = min(r["ate"] for r in rows if r["ate"] is not None)
    # Rule: the shortest filter (fastest disturbance rejection, least lag) whose loop is stable for
    # every K_in in [1, 1.5]: IN = the unscaled diagonal diag(H) (the paper's starting value) with a
    # gain margin of 1.5 for a robot lighter than its model.
    ordered = sorted(rows, key=lambda r: -1.0 if r["filter_tau"] is None else r["filter_tau"])
    ok = [r for r in ordered if r["margin_ok"]]
    recommended = ok[0]["filter_tau"] if ok else None
    unstable_at_1 = [r["label"] for r in ordered if not r["margin_ok"]]
    chosen_row = next((r for r in rows if r["filter_tau"] == chosen), None)
    decision = (
        f"All filter constants reach nearly the same best ATE (best {best:.4f} rad: the outer loop's "
        "step transient dominates it) at their own optimum K_in, but the filter moves the stability "
        "edge in K_in: the optimum always sits just below that edge, and a longer filter pushes the "
        "edge up while it slows the rejection of each pulse (max error after 0.54 s at the optimum "
        "grows with τ). Since the optimum is a cliff edge, the filter is chosen for margin, not for the "
        "last digit of ATE. Rule: the shortest τ whose loop is stable for every K_in in "
        f"[1, {MARGIN_K_IN:g}] "
        "(IN = the unscaled diag(H), the paper's starting value, with a gain margin of "
        f"{MARGIN_K_IN:g} for a robot lighter than its model) — "
        + (f"failing it: {', '.join(unstable_at_1)}; " if unstable_at_1 else "")
        + f"so τ = {_tau_label(recommended)}. The default is τ = {_tau_label(chosen)}"
        + ("" if chosen_row is None or chosen_row["k_in"] is None else
           f" (optimum K_in {chosen_row['k_in']:.3g}, ATE {chosen_row['ate']:.4f} rad, max error after "
           f"0.54 s {chosen_row['max_error_after_t0']:.4f} rad)")
        + (" — the rule's choice." if recommended == chosen else " — NOT the rule's choice on this run.")
        + " With it the loop stays stable up to K_in ≈ "
        + _interval(chosen_edge if chosen_edge else (chosen_row or {}).get("stability_edge"))
        + "; the price of the longer filter is a slower rejection of each pulse (see the max-error column)."
    )
    return {"rows": rows, "recommended_filter_tau": recommended,
            "rule": f"shortest tau stable for every K_in in [1, {MARGIN_K_IN:g}]",
            "decision": decision}


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    t_start = time.perf_counter()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    from biped_env.references import PAPER_TARGET
    from biped_env.sensors import REALISTIC_NOISE

    seed, tau = args.seed, args.filter_tau
    runner_kw = {"workers": max(1, args.workers), "progress": not args.no_progress}
    paper = Scenario("paper", "paper", amplitude=args.amplitude, noise=args.noise)

    # 1. K_in sweep (section 3.2.1): coarse log grid + refinement near the best point.
    n_coarse, n_fine = (9, 4) if args.quick else (19, 10)
    coarse = kin_grid(n_coarse)
    first = kin_sweep(coarse, paper, tau, seed, run_jobs, desc="K_in sweep (coarse)", **runner_kw)
    fine = refine_grid(coarse, first["ate"], n_fine)
    second = kin_sweep(fine, paper, tau, seed, run_jobs, desc="K_in sweep (refine)", **runner_kw)
    sweep = _merge_sweeps(first, second)
    # The bare loop (no filter), and the filter study (other constants) on the coarse grid.
    others = [t for t in FILTER_STUDY if t != tau] if not args.quick else [None] if tau is not None else []
    other_sweeps = [kin_sweep(coarse, paper, t, seed, run_jobs, desc=f"K_in sweep, τ={_tau_label(t)}",
                              **runner_kw) for t in others]
    unfiltered = next((s for s in [sweep, *other_sweeps] if s["filter_tau"] is None), None)
    k_in = args.kin if args.kin is not None else sweep["optimum"]["k_in"]
    if k_in is None:
        raise SystemExit("no stable K_in in the sweep: pass --kin")

    # 2. The paper scenario, every controller, with and without the disturbance.
    nodist = dataclasses.replace(paper, name="none", disturbance="none")
    specs = [
        job("pd", paper, seed, True, "pd_inertia", mode="inertia"),
        job("pd", paper, seed, True, "pd_direct", mode="direct"),
        job("afc", paper, seed, True, "afc", k_in=k_in, filter_tau=tau),
        job("afc", paper, seed, False, "afc_k_in_1", k_in=1.0, filter_tau=tau),
        job("ct", paper, seed, True, "ct"),
        job("pd", nodist, seed, False, "pd_inertia_nodist", mode="inertia"),
        job("pd", nodist, seed, False, "pd_direct_nodist", mode="direct"),
        job("afc", nodist, seed, False, "afc_nodist", k_in=k_in, filter_tau=tau),
        job("ct", nodist, seed, True, "ct_nodist"),
    ]
    # 3. Past the paper: sensor noise, model mismatch, disturbance variety.
    noisy = dataclasses.replace(paper, name="noise", noise=True)
    robust = [
        job("pd", noisy, seed, False, "noise|PD (inertia)", mode="inertia"),
        job("pd", noisy, seed, False, "noise|PD (direct)", mode="direct"),
        job("afc", noisy, seed, False, "noise|AFC-CA", k_in=k_in, filter_tau=tau),
        job("ct", noisy, seed, False, "noise|computed torque"),
    ] + [job("ct", paper, seed, False, f"model mass ×{s:g}|computed torque", mass_scale=s)
         for s in (0.5, 0.8, 1.2, 1.5)]
    for scale in (0.8, 1.2):
        heavy = dataclasses.replace(paper, name=f"robot ×{scale:g}", plant_mass_scale=scale)
        case = f"robot mass ×{scale:g}, controllers nominal"
        robust += [job("pd", heavy, seed, False, f"{case}|PD (inertia)", mode="inertia"),
                   job("afc", heavy, seed, False, f"{case}|AFC-CA", k_in=k_in, filter_tau=tau),
                   job("afc", heavy, seed, False, f"{case}|AFC-CA K_in=1", k_in=1.0, filter_tau=tau),
                   job("ct", heavy, seed, False, f"{case}|computed torque")]
    variety_scen = {
        f"pulses {3 * args.amplitude:g} N·m (3×)": dataclasses.replace(paper, amplitude=3 * args.amplitude),
        f"sinusoid {args.amplitude:g} N·m, 2 Hz": dataclasses.replace(paper, disturbance="sinusoid"),
        "torso push 400 N, 0.1 s at 0.5 s": dataclasses.replace(paper, disturbance="push"),
    }
    variety_ctrl = {"PD (inertia)": ("pd", {"mode": "inertia"}), "PD (direct)": ("pd", {"mode": "direct"}),
                    "AFC-CA": ("afc", {"k_in": k_in, "filter_tau": tau}), "computed torque": ("ct", {})}
    variety = [job(kind, scen, seed, False, f"{sname}|{cname}", **params)
               for sname, scen in variety_scen.items() for cname, (kind, params) in variety_ctrl.items()]
    results = run_jobs(specs + robust + variety, desc="controllers", **runner_kw)
    runs = {r["label"]: r for r in results[: len(specs)]}
    rob = results[len(specs): len(specs) + len(robust)]
    var = results[len(specs) + len(robust):]

    # 4. Figures.
    plot_angles(runs["pd_inertia"]["trajectory"], "Figure 3a – Actual joint angle θi from PD",
                out / "fig3a.png")
    plot_errors(runs["pd_inertia"]["trajectory"], "Figure 3b – Tracking error TEi from PD", out / "fig3b.png")
    plot_angles(runs["pd_direct"]["trajectory"], "Figure 3a (direct PD reading) – Actual joint angle θi",
                out / "fig3a_pd_direct.png")
    plot_errors(runs["pd_direct"]["trajectory"], "Figure 3b (direct PD reading) – Tracking error TEi",
                out / "fig3b_pd_direct.png")
    plot_angles(runs["afc"]["trajectory"], "Figure 4a – Actual joint angle θi from AFC-CA", out / "fig4a.png")
    plot_errors(runs["afc"]["trajectory"], "Figure 4b – Tracking error TEi from AFC-CA", out / "fig4b.png")
    labels = {"pd_inertia": "PD (inertia)", "pd_direct": "PD (direct)", "afc": f"AFC-CA K_in={k_in:.3g}",
              "ct": "computed torque"}
    plot_overlay({labels[k]: runs[k] for k in labels if runs[k]["status"] == "stable"},
                 out / "fig_overlay.png")
    sweeps_for_plot = [sweep, *other_sweeps]
    plot_sweep(sweeps_for_plot, tau, out / "kin_sweep.png", pd_ate=runs["pd_inertia"].get("ate"))

    # 5. Numbers.
    floor = runs["ct_nodist"]["ate"]  # exact model, no disturbance: the outer loop's own transient
    ours = {
        "ate_pd_inertia": runs["pd_inertia"].get("ate"), "ate_pd_direct": runs["pd_direct"].get("ate"),
        "ate_afc": runs["afc"].get("ate"), "ate_ct": runs["ct"].get("ate"),
        "k_in": k_in, "k_in_optimum": sweep["optimum"]["k_in"], "filter_tau": tau,
        "ate_step_floor": floor,
    }
    ok = all(ours[k] is not None for k in ("ate_pd_inertia", "ate_pd_direct", "ate_afc"))
    ours["afc_over_pd_inertia"] = ours["ate_afc"] / ours["ate_pd_inertia"] if ok else None
    ours["afc_over_pd_direct"] = ours["ate_afc"] / ours["ate_pd_direct"] if ok else None
    sweep_json = {"scenario": paper.describe(), "ate_definition": "mean over t and 5 axes of |θ̄−θ|, rad",
                  "main": sweep, "others": other_sweeps}
    (out / "kin_sweep.json").write_text(json.dumps(_jsonable(sweep_json), indent=1))
    var_table: dict[str, dict[str, Any]] = {}
    for r in var:
        sname, cname = r["label"].split("|")
        var_table.setdefault(sname, {})[cname] = {"ate": r.get("ate"), "status": r["status"],
                                                  "max_error_after_t0": r.get("max_error_after_t0")}
    res: dict[str, Any] = {
        "ate_definition": "ATE = mean over time (t = 0, dt, ..., 2 s) and over the 5 axes of "
                          "|theta_ref_i - theta_i|, rad",
        "paper": PAPER,
        "ours": ours,
        "runs": {k: _jsonable(v) for k, v in runs.items()},
        "sweep": sweep,
        "sweep_other_filters": other_sweeps,
        "unfiltered_stability_limit": None if unfiltered is None else stability_limit(unfiltered),
        "unfiltered_divergence_limit": (None if unfiltered is None
                                        else stability_limit(unfiltered, statuses=("unstable",))),
        "stability_limit": stability_limit(sweep),
        "filter_study": (filter_study([first, *other_sweeps], tau, stability_limit(sweep))
                         if len(other_sweeps) > 1 else None),
        "robustness": [{"case": r["label"].split("|")[0], "controller": r["label"].split("|")[1],
                        "ate": r.get("ate"), "status": r["status"],
                        "max_error_after_t0": r.get("max_error_after_t0")} for r in rob],
        "noise_levels": dataclasses.asdict(REALISTIC_NOISE),
        "variety": var_table,
        "variety_controllers": list(variety_ctrl),
        "variety_note": "AFC-CA keeps its tuned K_in and filter; computed torque has the exact model.",
        "config": {"target": list(PAPER_TARGET), "scenario": paper.describe(), "amplitude": args.amplitude,
                   "noise": args.noise, "filter_tau": tau, "filter_tau_label": _tau_label(tau),
                   "k_in_source": "--kin" if args.kin is not None else "sweep optimum", "quick": args.quick,
                   "duration_s": DURATION, "dt_s": 0.001, "bandwidth_per_s": 30.0},
        "seed": seed,
        "versions": _versions(),
        "machine": {"platform": platform.platform(), "cpu_count": os.cpu_count(),
                    "processor": platform.processor() or platform.machine(), "workers": runner_kw["workers"]},
    }
    res["video"] = write_video(out, not args.no_video, paper, {"k_in": k_in, "filter_tau": tau})
    res["wall_time_s"] = time.perf_counter() - t_start
    (out / "results.json").write_text(json.dumps(_jsonable(res), indent=1))
    write_report(res, out / "REPORT.md")
    _print_summary(res)
    return res


def _merge_sweeps(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    order = np.argsort(np.concatenate([a["k_in"], b["k_in"]]))
    merged: dict[str, Any] = {"filter_tau": a["filter_tau"]}
    for key in ("k_in", "ate", "ate_raw", "max_error_after_t0", "status"):
        both = list(a[key]) + list(b[key])
        merged[key] = [both[i] for i in order]
    fake = [{"ate": x, "status": s} for x, s in zip(merged["ate_raw"], merged["status"], strict=True)]
    merged["optimum"] = find_optimum(merged["k_in"], fake)
    return merged


def _print_summary(res: dict[str, Any]) -> None:
    o = res["ours"]

    def f(x):
        return "unstable" if x is None else f"{x:.4f}"

    print("ATE (mean over t and 5 axes of |θ̄−θ|, rad):  paper PD 0.1604, AFC-CA 0.0408")
    print(f"  PD inertia {f(o['ate_pd_inertia'])}  PD direct {f(o['ate_pd_direct'])}  "
          f"AFC-CA {f(o['ate_afc'])} (K_in {o['k_in']:.3g}, filter {res['config']['filter_tau_label']})  "
          f"computed torque {f(o['ate_ct'])}")
    if o["afc_over_pd_inertia"] is not None:
        print(f"  AFC/PD = {100 * o['afc_over_pd_inertia']:.1f} % (inertia), "
              f"{100 * o['afc_over_pd_direct']:.1f} % (direct); paper 25 %")
    opt = res["sweep"]["optimum"]
    print(f"  K_in optimum {opt['k_in']} (interior: {opt['interior']}); paper 4.2")
    print(f"wall time {res['wall_time_s']:.1f} s")


if __name__ == "__main__":
    main()
