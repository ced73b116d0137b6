"""Tune the comparators' defaults (SMC, DOB, ADRC, TDC) by one stated procedure, and measure
how the disturbance observer differs from AFC-CA.

    python -m benchmarks.tuning --out docs/results

writes ``tuning.json`` (every grid point, the choices, seed, versions, machine). The constants
``DEFAULT_*`` in ``controllers/smc.py``, ``dob.py``, ``adrc.py``, ``tdc.py`` are the choices of
this file; tests/test_comparators.py checks that they agree with docs/results/tuning.json.

**The procedure** (the same for every controller; the outer loop stays the paper's λ = 30/s):

1. One free parameter per controller is searched on a log grid (:data:`GRIDS`): SMC's boundary
   layer Φ, the DOB's Q-filter bandwidth g, ADRC's observer bandwidth ω_o, TDC's K_in. The
   nominal model numbers stay the plant's published diag(H) (inertia_scale = 1).
2. Each grid point runs the paper's scenario (50 N·m pulses, 2 s at 1 kHz, ideal sensors, seed 0)
   on the nominal robot and on robots whose link masses and inertias are ×0.8 and ×1.2 (the
   controller always built from the nominal constants).
3. A point is **admissible** when, on all three robots, the run is stable (no termination), has
   no torque-limit cycle (no clipping in the last quarter) and does not chatter: at most
   :data:`CHATTER_LIMIT` torque reversals per joint per second (sign changes of the torque
   increment; a smooth torque reverses only at its extrema, a torque that chatters at 1 kHz
   reverses at almost every sample, up to 1000/s).
4. The default is the admissible point with the **lowest ATE on the nominal robot**.

SMC has a second parameter, the switching gain K, which its theory sets from the disturbance
bound rather than by search (Slotine & Li 1991 §7.1: K > sup|Q|): K is measured first as
(1 + :data:`SMC_GAIN_MARGIN`) × max over axes of sup |Q_i(t)| over the regulation phase
t ≥ :data:`REGULATION_START` s (after the step transient, so the pulses at 0.5, 1.0, 1.5 s and
gravity) of the lumped disturbance Q = diag(H)·θ̈ − T, read with the sensors AFC-CA uses
(accelerometers, currents) in the paper's scenario under the SMC's own equivalent control (PD),
rounded up to 10 N·m. The bound over the whole run, step transient included, is written beside it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import cli_parser, jsonable
from biped_env.experiments import Scenario, job, run_jobs
from biped_env.experiments.provenance import machine, versions
from biped_env.metrics import ATE_DEFINITION

__all__ = ["CHATTER_LIMIT", "GRIDS", "MISMATCH", "torque_reversals", "admissible", "choose",
           "disturbance_bound", "tune", "dob_vs_afc", "main"]

# Torque reversals per joint per second above which a run counts as chattering (1/10 of the
# 1 kHz loop's maximum of 1000/s; PD and AFC-CA reverse 6–25 times per second in the paper run).
CHATTER_LIMIT = 100.0
# Robot mass factors the defaults must also be admissible on (± 20 % model mismatch).
MISMATCH = (0.8, 1.2)
# s: start of the regulation phase over which SMC's disturbance bound is measured.
REGULATION_START = 0.3
# η of the gain condition, as a fraction of the bound: K = (1 + margin)·sup|Q|.
SMC_GAIN_MARGIN = 0.2
# The searched parameter of each controller: (parameter, grid lo, grid hi, points).
GRIDS: dict[str, tuple[str, float, float, int]] = {
    "smc": ("boundary_layer", 0.05, 5.0, 21),
    "dob": ("cutoff", 10.0, 400.0, 21),
    "adrc": ("observer_bandwidth", 50.0, 2000.0, 21),
    "tdc": ("k_in", 0.02, 0.5, 21),
}
QUICK_POINTS = 7


def torque_reversals(torque: Any, dt: float) -> float | np.ndarray:
    """Torque reversals per joint per second: sign changes of Δτ, mean over joints (1/s).

    ``torque`` (N·m) has time on axis 0 and joints last: (T, n) or (T, N, n); returns a float or
    (N,). A smooth torque reverses only at its extrema; a chattering one at every sample (1/dt).
    """
    tau = np.asarray(torque, dtype=np.float64)
    if tau.ndim < 2 or tau.shape[0] < 3:
        raise ValueError(f"torque must be (T ≥ 3, ..., n_joints), got {tau.shape}")
    step = np.sign(np.diff(tau, axis=0))
    flips = (step[1:] * step[:-1] < 0).sum(axis=0)  # (..., n)
    value = flips.mean(axis=-1) / (tau.shape[0] * dt)
    return float(value) if np.ndim(value) == 0 else value


def admissible(row: dict[str, Any]) -> bool:
    """Step 3 of the procedure: stable, no limit cycle, no chattering on every robot of ``row``."""
    return all(case["status"] == "stable" and case["reversals"] <= CHATTER_LIMIT
               for case in row["robots"].values())


def choose(rows: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """Step 4: the admissible row with the lowest nominal ATE (None when none is admissible)."""
    ok = [r for r in rows if admissible(r)]
    return min(ok, key=lambda r: r["robots"]["1"]["ate"]) if ok else None


def _robot(scale: float) -> Scenario:
    return Scenario(name=f"robot ×{scale:g}", plant_mass_scale=scale)


def _case(result: dict[str, Any], dt: float) -> dict[str, Any]:
    out = {"status": result["status"], "ate": result.get("ate")}
    if result["status"] != "unstable":
        torque = result["trajectory"]["torque"]
        out["reversals"] = torque_reversals(torque, dt)
        out["peak_torque"] = float(np.abs(torque).max())
    else:
        out["reversals"] = math.inf
        out["peak_torque"] = None
    return out


def tune(kind: str, values: Sequence[float], fixed: dict[str, Any], seed: int,
         **runner_kw: Any) -> dict[str, Any]:
    """Steps 2–4 for one controller: every value on the three robots; the rows and the choice."""
    name = GRIDS[kind][0]
    scales = (1.0, *MISMATCH)
    jobs = [job(kind, _robot(s), seed, True, f"{kind}|{s:g}|{v!r}", **{**fixed, name: float(v)})
            for s in scales for v in values]
    results = run_jobs(jobs, desc=f"tuning {kind}", **runner_kw)
    dt = 1e-3
    rows = []
    for i, v in enumerate(values):
        robots = {f"{s:g}": _case(results[j * len(values) + i], dt) for j, s in enumerate(scales)}
        rows.append({name: float(v), "robots": robots})
    for row in rows:
        row["admissible"] = admissible(row)
    best = choose(rows)
    return {"parameter": name, "fixed": fixed, "grid": [float(v) for v in values], "rows": rows,
            "chosen": None if best is None else best[name],
            "chosen_ate": None if best is None else best["robots"]["1"]["ate"]}


def disturbance_bound(seed: int = 0) -> dict[str, Any]:
    """sup |Q_i| (N·m) per axis, Q = diag(H)·θ̈' − A⁻ᵀ(Km·I') from the accelerometers and currents,
    in the paper's scenario on the nominal robot under PD (SMC with K = 0): over the regulation
    phase t ≥ REGULATION_START and over the whole run."""
    from controllers import PDController

    env = Scenario().make_env()
    plant = env.plant
    ctrl = PDController.from_env(env)
    km = np.zeros(plant.n_axes)
    km[list(plant.actuated_joints)] = plant.motor_constant
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    lumped, times = [], []
    for _ in range(int(round(Scenario().duration / plant.dt))):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        if terminated:
            raise RuntimeError("the PD run of the disturbance-bound measurement terminated")
        torque = plant.axis_torque_from_joint(km * obs["current"])  # T' on the axes (eq. 9)
        lumped.append(plant.inertia_diag * obs["theta_ddot_meas"] - torque)  # Q = H θ̈ − T (eq. 8)
        times.append(info["time"] - plant.dt)  # the measurements belong to the step just taken
    q = np.abs(np.array(lumped))
    t = np.array(times)
    regulation = q[t >= REGULATION_START - 1e-12].max(axis=0)
    bound = float(regulation.max())
    gain = 10.0 * math.ceil((1.0 + SMC_GAIN_MARGIN) * bound / 10.0)
    env.close()
    return {"sup_q_regulation": regulation.tolist(), "sup_q_whole_run": q.max(axis=0).tolist(),
            "regulation_start_s": REGULATION_START, "bound": bound, "margin": SMC_GAIN_MARGIN,
            "switching_gain": gain}


def dob_vs_afc(seed: int = 0) -> dict[str, Any]:
    """DOB (encoder rates, own command) against AFC-CA (accelerometers, measured current) with the
    same nominal inertia diag(H) and the same first-order filter (g = 1/τ), in conditions where
    their inputs differ: ideal sensors (they should agree), a current-loop lag (the applied torque
    trails the command), a current limit below the commanded torques (the DOB does not see the
    clipping: its estimate winds up) and realistic sensor noise. ATE, the disturbance-induced
    error (rad), peak torque and the largest difference between their actions, per condition."""
    from biped_env import metrics
    from controllers.afc import DEFAULT_FILTER_TAU

    tau = DEFAULT_FILTER_TAU
    conditions: dict[str, dict[str, Any]] = {
        "ideal sensors": {}, "current lag 2 ms": {"current_lag": 0.002},
        "current limit 5000 A (1315 N·m)": {"current_limit": 5000.0},
        "current limit 2000 A (526 N·m)": {"current_limit": 2000.0},
        "realistic sensor noise": {"noise": True},
    }
    controllers = {"AFC-CA": ("afc", {"k_in": 1.0, "filter_tau": tau}),
                   "DOB": ("dob", {"cutoff": 1.0 / tau, "inertia_scale": 1.0})}
    out: dict[str, Any] = {"filter_tau": tau, "cutoff": 1.0 / tau, "inertia_scale": 1.0, "rows": []}
    for cname, env_kw in conditions.items():
        row: dict[str, Any] = {"condition": cname}
        actions = {}
        for label, (kind, params) in controllers.items():
            runs = [_run_env(kind, params, env_kw, dist, seed) for dist in (True, False)]
            ok = all(r["status"] == "stable" for r in runs)
            row[label] = {
                "status": runs[0]["status"] if runs[0]["status"] != "stable" else runs[1]["status"],
                "ate": metrics.ate(runs[0]["error"]) if ok else None,
                "disturbance_induced_error": (
                    metrics.disturbance_induced_error(runs[0]["theta"], runs[1]["theta"]) if ok else None),
                "peak_torque": float(np.abs(runs[0]["torque"]).max()) if ok else None,
            }
            actions[label] = runs[0]["actions"]
        n = min(len(a) for a in actions.values())
        row["max_action_difference"] = float(np.abs(actions["AFC-CA"][:n] - actions["DOB"][:n]).max())
        out["rows"].append(row)
    return out


def _run_env(kind: str, params: dict[str, Any], env_kw: dict[str, Any], disturbed: bool, seed: int,
             ) -> dict[str, Any]:
    """One 2 s run of the paper scenario with extra env settings: status, θ, error, torque, actions."""
    from biped_env.pinned.env import Biped5AFCEnv
    from biped_env.sim.sensors import REALISTIC_NOISE
    from biped_env.world import disturbances
    from controllers import controller_class

    kw = dict(env_kw)
    noise = kw.pop("noise", False)
    env = Biped5AFCEnv(disturbance=disturbances.paper_disturbance() if disturbed else None,
                       sensor_noise=REALISTIC_NOISE if noise else None, **kw)
    ctrl = controller_class(kind).from_env(env, **params)
    obs, info = env.reset(seed=seed)
    ctrl.reset()
    thetas, errors = [obs["theta_ref"] - info["tracking_error"]], [info["tracking_error"]]
    torques, actions = [], []
    status = "stable"
    for _ in range(2000):
        action = ctrl(obs)
        obs, _, terminated, _, info = env.step(action)
        actions.append(action)
        if terminated:
            status = "unstable"
            break
        errors.append(info["tracking_error"])
        thetas.append(obs["theta_ref"] - info["tracking_error"])
        torques.append(info["joint_torque"])
    env.close()
    return {"status": status, "theta": np.array(thetas), "error": np.array(errors),
            "torque": np.array(torques), "actions": np.array(actions)}


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.tuning",
                "Tune the comparators' defaults (sliding mode, DOB, ADRC, TDC) by one stated procedure,\n"
                "and measure where the disturbance observer differs from AFC-CA. Writes tuning.json\n"
                "(every grid point and the choices) into --out.")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_POINTS} grid points each (for CI)")
    ap.add_argument("--seed", type=int, default=0, help="seed of every run")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="processes for the runs (min(2, CPU count) here)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    return ap


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    t_start = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    runner_kw = {"workers": max(1, args.workers), "progress": not args.no_progress}
    bound = disturbance_bound(args.seed)
    fixed = {"smc": {"switching_gain": bound["switching_gain"]}, "dob": {}, "adrc": {}, "tdc": {}}
    tuned = {}
    for kind, (_, lo, hi, n) in GRIDS.items():
        values = np.geomspace(lo, hi, QUICK_POINTS if args.quick else n)
        tuned[kind] = tune(kind, values, fixed[kind], args.seed, **runner_kw)
    tuned["smc"]["disturbance_bound"] = bound
    res = {
        "procedure": __doc__.split("**The procedure**")[1].strip(),
        "chatter_limit_per_s": CHATTER_LIMIT, "mismatch": list(MISMATCH),
        "scenario": Scenario().describe(), "ate_definition": ATE_DEFINITION,
        "controllers": tuned,
        "dob_vs_afc": dob_vs_afc(args.seed),
        "quick": args.quick, "seed": args.seed, "versions": versions(),
        "machine": {**machine(), "workers": runner_kw["workers"]},
        "wall_time_s": time.perf_counter() - t_start,
    }
    (args.out / "tuning.json").write_text(json.dumps(jsonable(res), indent=1))
    for kind, t in tuned.items():
        print(f"{kind}: {t['parameter']} = {t['chosen']} (ATE {t['chosen_ate']}) {t['fixed']}")
    for row in res["dob_vs_afc"]["rows"]:
        print(row)
    return res




if __name__ == "__main__":
    main()
