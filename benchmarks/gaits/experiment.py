"""The gait-library study: every library gait walked by PD, AFC-CA and computed torque, the
optimizer's solve times and limits, and speed changes while walking.

    python -m benchmarks.gaits                     # docs/results/gaits.json, gaits.png, docs/gaits.md
    python -m benchmarks.gaits --quick --out /tmp  # short walks, no probing

For each gait of ``assets/gaits`` and each controller (built with ``from_env`` at its defaults, reset
with the seed):

* **walking**: ``--seconds`` s from the gait's fixed point: mean speed (hip displacement over time)
  against the gait's, cost of transport CoT = ∫ Σⱼ |τⱼ·q̇ⱼ| dt / (m·g·distance), peak joint torque,
  or the fall (time and reason);
* **Poincaré eigenvalue at mid-step**: the return map sampled where the phase crosses s = 0.5 (not
  at the impact): the phase rate θ̇_p there in step k + 1 against step k, from starts with the
  velocity scaled by 0.9 … 1.1, a least-squares slope of the deviations from the unperturbed run's
  settled value;
* **speed changes**: ``speed_command`` 0.5 → 1.0 → 0.5 m/s; per step, its speed (length/duration)
  against the command: the mean error over the steps after each change and the steps until every
  later step is within 5 % of the command;
* **optimizer**: each file's solve time and iterations (measured when it was made), fresh solves
  from library seeds (``--solve-speeds``), the FROST anchor against the 0.75 m/s gait, and the
  speed limits found by probing past the library (``--probe``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import cli_parser, jsonable, machine, versions
from benchmarks.gaits import CONTROLLERS, NAMES

__all__ = ["build_parser", "main", "run", "walk_gait", "speed_change"]

QVEL_SCALES = (0.9, 0.95, 1.05, 1.1)
SETTLE_BAND = 0.05  # a step is settled within 5 % of the command
CHANGE_PLAN = ((0.0, 0.5), (4.0, 1.0), (16.0, 0.5))  # (time s, speed m/s)
CHANGE_SECONDS = 28.0


# The PD diagnostic: the same law at twice the paper's bandwidth (Kp × 4), 1/s.
PD_DIAGNOSTIC_BANDWIDTH = 60.0
# The phase rate "just after touchdown" is read this long after it (the soft impact is over), s.
POST_IMPACT_DELAY = 0.01
# The steady part of a walk for the step statistics: its last this many steps.
STEADY_STEPS = 6


def _controller(kind: str, env: Any, params: dict | None = None) -> Any:
    from controllers import controller_class

    return controller_class(kind).from_env(env, **(params or {}))


def _env_kwargs(entry: Any) -> dict[str, Any]:
    """A library gait's env: its file, on its real slope (``terrain=Slope``) where it has one."""
    from biped_env.world.terrain import Slope

    kwargs: dict[str, Any] = {"gait": str(entry.path)}
    if entry.slope_deg:
        kwargs["terrain"] = Slope(entry.slope_deg)
    return kwargs


def _momentum(env: Any, obs: dict) -> tuple[float, float]:
    """σ, the robot's angular momentum about its stance foot (kg·m²/s, about +y: forward rotation
    positive), and the centre of mass's x ahead of that foot (m), from the simulation's state:

        σ = L_c + M·((z_c − z_f)·ẋ_c − (x_c − x_f)·ż_c),   dσ/dt = M·g·(x_c − x_f)  (ankle unactuated)
    """
    import mujoco

    model, data = env.model, env.data
    mujoco.mj_subtreeVel(model, data)
    foot = data.site_xpos[env.sim.index.foot_site_ids[int(np.ravel(obs["stance"])[0])]]
    mass = float(model.body_subtreemass[1])
    r = data.subtree_com[1] - foot
    v = data.subtree_linvel[1]
    return float(data.subtree_angmom[1][1] + mass * (r[2] * v[0] - r[0] * v[2])), float(r[0])


def walk_gait(
    kind: str,
    env_kwargs: dict,
    seconds: float,
    *,
    seed: int = 0,
    qvel_scale: float = 1.0,
    params: dict | None = None,
) -> dict[str, Any]:
    """One walk; the phase rate at each mid-step crossing (s = 0.5) and each step's speed; over the
    last :data:`STEADY_STEPS` steps, the mean step length and period against the orbit's, the phase
    rate θ̇_p = (θ̇1 + θ̇2)/2 :data:`POST_IMPACT_DELAY` after touchdown (rad/s), and the walk's mean
    stance-knee tracking error e = (θ̄1 − θ̄2) − (θ1 − θ2) (rad; < 0: the stance knee more bent than
    the reference)."""
    from biped_env.walking.env import Biped5WalkEnv

    env = Biped5WalkEnv(**env_kwargs)
    ctrl = _controller(kind, env, params)
    obs, _ = env.reset(seed=seed, options={"qvel_scale": qvel_scale})
    ctrl.reset()
    peak = np.zeros(4)
    work = 0.0
    mid_rates, steps = [], []
    info: dict[str, Any] = {"termination_reason": None, "time": 0.0}
    fell_at, past_mid = None, False
    knee_error, post_rates, waiting_rate, post_sigma, mid_sigma = 0.0, [], False, [], []
    for _ in range(int(round(seconds / env.dt))):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        tau = info["joint_torque"]
        np.maximum(peak, np.abs(tau), out=peak)
        td = obs["theta_dot"]
        work += float(np.abs(tau * (td[1:] - td[:-1])).sum()) * env.dt
        err = obs["theta_ref"] - obs["theta"]
        knee_error += float(err[0] - err[1])
        if waiting_rate and float(obs["time_in_step"][0]) >= POST_IMPACT_DELAY:
            waiting_rate = False  # the phase rate once the impact is over
            post_rates.append(0.5 * float(td[0] + td[1]))
            post_sigma.append(_momentum(env, obs)[0])
        if info["touchdown"]:
            past_mid = False
            waiting_rate = True
            steps.append(
                {
                    "t": info["time"],
                    "length": info["step_length"],
                    "duration": info["step_duration"],
                    "command": float(obs["speed_command"][0]),
                }
            )
        elif not past_mid and info["phase"] >= 0.5:
            past_mid = True
            mid_rates.append(0.5 * float(td[0] + td[1]))
            mid_sigma.append(_momentum(env, obs))
        if terminated:
            fell_at = info["time"]
            break
    distance = float(env.data.qpos[0] - env.sim.start_qpos[0])
    elapsed = float(info["time"])
    mass = env.plant.params.total_mass
    steady = steps[-STEADY_STEPS:]
    gait = env.gait
    length = float(np.mean([s["length"] for s in steady])) if steady else None
    period = float(np.mean([s["duration"] for s in steady])) if steady else None
    return {
        "steady_steps": {
            "steps": len(steady),
            "step_length_m": length,
            "step_period_s": period,
            "orbit_step_length_m": gait.step_length,
            "orbit_step_period_s": gait.step_duration,
            "length_error": None if length is None else length / gait.step_length - 1.0,
            "period_error": None if period is None else period / gait.step_duration - 1.0,
            "post_impact_rate_radps": float(np.mean(post_rates[-STEADY_STEPS:])) if post_rates else None,
            "post_impact_momentum": float(np.mean(post_sigma[-STEADY_STEPS:])) if post_sigma else None,
            "mid_step_momentum": float(np.mean([m[0] for m in mid_sigma[-STEADY_STEPS:]])) if mid_sigma
            else None,
            "mid_step_com_offset_m": float(np.mean([m[1] for m in mid_sigma[-STEADY_STEPS:]])) if mid_sigma
            else None,
            "mid_step_rate_radps": float(np.mean(mid_rates[-STEADY_STEPS:])) if mid_rates else None,
        },
        "stance_knee_error_rad": knee_error / max(int(round(elapsed / env.dt)), 1),
        "fell": fell_at is not None,
        "fell_at_s": fell_at,
        "reason": info["termination_reason"],
        "time_s": elapsed,
        "steps": len(steps),
        "distance_m": distance,
        "mean_speed_mps": distance / elapsed if elapsed > 0 else 0.0,
        "peak_torque_nm": peak.tolist(),
        "cost_of_transport": work / (mass * env.plant.gravity * distance) if distance > 0 else None,
        "mid_rates": mid_rates,
        "step_log": steps,
    }


def mid_step_eigenvalue(kind: str, env_kwargs: dict, seconds: float, nominal: list[float]) -> dict[str, Any]:
    """Dominant eigenvalue of the return map at s = 0.5 (module doc)."""
    if len(nominal) < 6:
        return {"eigenvalue": None, "pairs": 0, "note": "too few steps in the nominal run"}
    fixed = float(np.mean(nominal[-4:]))
    xs, ys = [], []
    for scale in QVEL_SCALES:
        res = walk_gait(kind, env_kwargs, seconds, qvel_scale=scale)
        dev = np.array(res["mid_rates"]) - fixed
        for k in range(min(len(dev) - 1, 6)):
            if abs(dev[k]) > 2e-3:
                xs.append(dev[k])
                ys.append(dev[k + 1])
    if not xs:
        return {"eigenvalue": None, "pairs": 0, "fixed_mid_rate": fixed, "note": "no deviation above noise"}
    xa, ya = np.array(xs), np.array(ys)
    return {"eigenvalue": float(xa @ ya / (xa @ xa)), "pairs": len(xs), "fixed_mid_rate": fixed}


def speed_change(kind: str, seed: int = 0, seconds: float = CHANGE_SECONDS) -> dict[str, Any]:
    """0.5 → 1.0 → 0.5 m/s by speed_command (module doc)."""
    res = walk_gait(kind, {"speed_command": list(CHANGE_PLAN)}, seconds, seed=seed)
    changes = [t for t, _ in CHANGE_PLAN[1:]]
    targets = [v for _, v in CHANGE_PLAN[1:]]
    log = [{**s, "speed": s["length"] / s["duration"]} for s in res.pop("step_log")]
    phases = []
    for k, (t0, target) in enumerate(zip(changes, targets, strict=True)):
        t1 = changes[k + 1] if k + 1 < len(changes) else float("inf")
        after = [s for s in log if t0 < s["t"] <= t1]
        errors = [abs(s["speed"] - target) for s in after]
        settled = None
        for j in range(len(after)):
            if all(e <= SETTLE_BAND * target for e in errors[j:]):
                settled = j + 1
                break
        phases.append(
            {
                "change_at_s": t0,
                "target_mps": target,
                "steps": len(after),
                "mean_error_mps": float(np.mean(errors)) if errors else None,
                "mean_error_last5_mps": float(np.mean(errors[-5:])) if errors else None,
                "steps_to_settle": settled,
            }
        )
    return {
        "fell": res["fell"],
        "fell_at_s": res["fell_at_s"],
        "reason": res["reason"],
        "steps": log,
        "changes": phases,
    }


STOP_PLAN = ((0.0, 0.5), (3.0, 0.0))  # (time s, speed m/s): walk at 0.5 m/s, then stop
STOP_SECONDS = 10.0
STOP_REST_SPEED = 1e-2  # at rest: every joint and the base slower than this, m/s and rad/s


def stop_walk(kind: str, seed: int = 0, seconds: float = STOP_SECONDS) -> dict[str, Any]:
    """``speed_command`` 0.5 m/s, then 0 at 3 s (the library's stop, docs/gaits.md): when the stop
    step begins (the touchdown from which the ``speed_command`` observation is 0), the last 2 s
    (the hip's travel, the largest |q̇|, the fraction of the time both feet's switches are closed),
    whether it came to rest (|q̇| < :data:`STOP_REST_SPEED` over the
    last 0.5 s), or the fall."""
    from biped_env.walking.env import Biped5WalkEnv

    env = Biped5WalkEnv(speed_command=list(STOP_PLAN))
    ctrl = _controller(kind, env)
    obs, _ = env.reset(seed=seed)
    ctrl.reset()
    stood_at, fell_at, info = None, None, {"termination_reason": None}
    n = int(round(seconds / env.dt))
    tail = int(round(2.0 / env.dt))
    xs, speeds, both = [], [], 0
    for k in range(n):
        obs, _, terminated, _, info = env.step(ctrl(obs))
        if stood_at is None and info["touchdown"] and float(obs["speed_command"][0]) == 0.0:
            stood_at = info["time"]
        if k >= n - tail:
            xs.append(float(env.data.qpos[0]))
            speeds.append(float(np.abs(env.data.qvel).max()))
            both += int(np.all(np.ravel(obs["foot_contact"]) > 0.5))
        if terminated:
            fell_at = info["time"]
            break
    rest = speeds[-int(round(0.5 / env.dt)):] if speeds else []
    return {
        "fell": fell_at is not None,
        "fell_at_s": fell_at,
        "reason": info["termination_reason"],
        "stop_step_begins_s": stood_at,
        "hip_travel_last_2s_m": float(np.ptp(xs)) if xs else None,
        "max_qvel_last_2s": float(max(speeds)) if speeds else None,
        "double_support_last_2s": both / len(xs) if xs else None,
        "at_rest": bool(rest) and fell_at is None and max(rest) < STOP_REST_SPEED,
    }


def stop_study(seed: int = 0) -> dict[str, Any]:
    """The stop walked by each controller, and the stop step's record (its file's optimizer block)."""
    from biped_env.gaits.library import stop_transition

    stop = stop_transition()
    if stop is None:
        return {"note": "the library has no stop"}
    data = json.loads(stop.path.read_text())
    return {
        "plan": STOP_PLAN,
        "seconds": STOP_SECONDS,
        "rest_speed": STOP_REST_SPEED,
        "file": f"transitions/{stop.path.name}",
        "transition": {k: v for k, v in data["transition"].items() if k != "note"},
        "optimizer": {k: data["optimizer"][k] for k in ("cost", "status", "iterations", "solve_time_s")},
        "step": {k: data["hzd_orbit_full_dynamics"][k] for k in ("duration_s", "length_m")},
        "controllers": {kind: stop_walk(kind, seed) for kind in CONTROLLERS},
    }


def _optimizer_rows(entries) -> list[dict[str, Any]]:
    rows = []
    for e in entries:
        data = json.loads(e.path.read_text())
        opt, orbit = data["optimizer"], data["hzd_orbit_full_dynamics"]
        rows.append(
            {
                "file": e.path.name,
                "speed_mps": e.speed,
                "slope_deg": e.slope_deg,
                "seed": opt["seed"],
                "iterations": opt["iterations"],
                "solve_time_s": opt["solve_time_s"],
                "cost": opt["cost"],
                "step_length_m": orbit["length_m"],
                "step_duration_s": orbit["duration_s"],
                "orbit_speed_mps": orbit["speed_mps"],
                "poincare_slope": orbit["poincare_slope"],
                "cost_of_transport": orbit["cost_of_transport"],
                "peak_torque_nm": max(orbit["peak_abs_tau_Nm"]),
                "peak_joint_speed_radps": max(orbit["peak_abs_joint_speed_radps"]),
                "max_friction_ratio": orbit["max_friction_ratio"],
                "impulse_friction_ratio": orbit["impulse_friction_ratio"],
            }
        )
    return rows


def _fresh_solves(speeds: list[float]) -> list[dict[str, Any]]:
    """Each speed optimised from its nearest library gait, timed end to end (as the CLI does)."""
    from biped_env.gaits.__main__ import nearest_seed, solve_one
    from biped_env.gaits.model import walker_model
    from biped_env.gaits.settings import OptimizerSettings

    out = []
    for v in speeds:
        t0 = time.perf_counter()
        model = walker_model()
        label, seed = nearest_seed(v, 0.0)
        try:
            solution, orbit, _ = solve_one(
                OptimizerSettings(speed=v, print_every=0), label, seed, model=model, stream=sys.stderr
            )
            out.append(
                {
                    "speed_mps": v,
                    "seed": label,
                    "ok": True,
                    "iterations": solution.iterations,
                    "ipopt_s": solution.solve_time,
                    "total_s": time.perf_counter() - t0,
                    "orbit_speed_mps": orbit["speed_mps"],
                    "cost": solution.cost,
                }
            )
        except RuntimeError as err:
            out.append(
                {
                    "speed_mps": v,
                    "seed": label,
                    "ok": False,
                    "error": str(err),
                    "total_s": time.perf_counter() - t0,
                }
            )
    return out


def _binding(orbit: dict[str, Any], settings: Any) -> dict[str, float]:
    """How close the orbit is to each motor/contact limit (1 = at the limit)."""
    return {
        "torque": max(orbit["peak_abs_tau_Nm"]) / settings.torque_limit,
        "joint speed": max(orbit["peak_abs_joint_speed_radps"]) / settings.joint_speed_limit,
        "friction (stance)": orbit["max_friction_ratio"] / (settings.friction * settings.friction_use),
        "friction (impact)": orbit["impulse_friction_ratio"] / (settings.friction * settings.friction_use),
    }


def _probe(low: float, high: float) -> dict[str, Any]:
    """Speeds past the library's ends, by continuation, until the optimizer finds no gait."""
    from biped_env.gaits.__main__ import solve_one
    from biped_env.gaits.library import library_gait
    from biped_env.gaits.model import walker_model
    from biped_env.gaits.settings import OptimizerSettings
    from biped_env.world.gait import gait_from_data

    model = walker_model()
    result: dict[str, Any] = {}
    for name, start, step, stop in (("fast", high, 0.1, 1.5), ("slow", low, -0.05, 0.2)):
        seed, label, v, rows = library_gait(start), f"library {start:g} m/s", start, []
        while True:
            v = round(v + step, 3)
            if (step > 0 and v > stop) or (step < 0 and v < stop):
                break
            settings = OptimizerSettings(speed=v, print_every=0)
            try:
                solution, orbit, doc = solve_one(settings, label, seed, model=model, stream=sys.stderr)
            except RuntimeError as err:
                rows.append({"speed_mps": v, "ok": False, "error": str(err)})
                break
            rows.append(
                {
                    "speed_mps": v,
                    "ok": True,
                    "cost": solution.cost,
                    "poincare_slope": orbit["poincare_slope"],
                    "step_length_m": orbit["length_m"],
                    "binding": _binding(orbit, settings),
                }
            )
            seed, label = gait_from_data(doc), f"{v:g} m/s (probe)"
        result[name] = rows
    return result


def _static_sag(gaits: list[dict[str, Any]], entries) -> None:
    """Whether PD's speed error is a static sag: each gait's constraints with the stance knee row
    offset by PD's mean stance-knee error (α_knee_st − e, the knee bent by −e), their exact orbit
    under the full dynamics (:func:`biped_env.gaits.optimize.exact_orbit`): its speed against the
    gait's, stored as ``pd_diagnostic["static_sag_speed_error"]``."""
    from biped_env.gaits.model import walker_model
    from biped_env.gaits.optimize import exact_orbit
    from biped_env.world.gait import read_gait

    model = walker_model()
    for row, e in zip(gaits, entries, strict=True):
        g = read_gait(e.path)
        alpha = np.array(g.alpha, dtype=np.float64)
        alpha[1, :] -= row["controllers"]["pd"]["stance_knee_error_rad"]
        base = exact_orbit(model, g.alpha, g.theta_plus, g.theta_minus, samples=None)
        sag = exact_orbit(model, alpha, g.theta_plus, g.theta_minus, samples=None)
        row["pd_diagnostic"]["static_sag_speed_error"] = (
            sag["speed_mps"] / base["speed_mps"] - 1.0 if "speed_mps" in sag and "speed_mps" in base else None
        )


def _frost_anchor() -> dict[str, Any]:
    """The shipped FROST gait's constraints under this objective and model, against the library's
    0.75 m/s gait."""
    from biped_env.gaits.model import walker_model
    from biped_env.gaits.optimize import exact_orbit
    from biped_env.world.gait import load_gait

    g = load_gait()
    data = json.loads(open(g.source, encoding="utf-8").read())
    orbit = exact_orbit(walker_model(), g.alpha, g.theta_plus, g.theta_minus)
    return {
        "frost_stored": {
            "speed_mps": data["step"]["speed_mps"],
            "step_length_m": data["step"]["length_m"],
            "step_duration_s": data["step"]["duration_s"],
            "peak_torque_nm": data["verification"]["peak_abs_tau_Nm"],
        },
        "frost_orbit_full_dynamics": {
            k: orbit[k]
            for k in (
                "speed_mps",
                "length_m",
                "duration_s",
                "cost_J_per_m",
                "cost_of_transport",
                "poincare_slope",
                "peak_abs_tau_Nm",
                "max_friction_ratio",
                "swing_foot_min_gap_m",
            )
        },
    }


def _versions() -> dict[str, str]:
    out = versions()
    try:
        import casadi

        out["casadi"] = casadi.__version__
    except ImportError:
        pass
    return out


def run(
    quick: bool = False,
    seed: int = 0,
    seconds: float = 10.0,
    solve_speeds: tuple[float, ...] = (),
    probe: bool = True,
) -> dict[str, Any]:
    from biped_env.gaits import gait_library

    t0 = time.perf_counter()
    entries = gait_library()
    seconds = 3.0 if quick else seconds
    gaits = []
    for e in entries:
        row: dict[str, Any] = {
            "file": e.path.name,
            "speed_mps": e.speed,
            "slope_deg": e.slope_deg,
            "controllers": {},
        }
        kwargs = _env_kwargs(e)
        for kind in CONTROLLERS:
            res = walk_gait(kind, kwargs, seconds, seed=seed)
            nominal = res.pop("mid_rates")
            res.pop("step_log")
            res["speed_error"] = res["mean_speed_mps"] / e.speed - 1.0
            res["poincare_mid_step"] = (
                mid_step_eigenvalue(kind, kwargs, min(seconds, 5.0), nominal)
                if not res["fell"]
                else {"eigenvalue": None, "note": "fell"}
            )
            row["controllers"][kind] = res
            print(
                f"{e.path.name} {NAMES[kind]}: {res['mean_speed_mps']:.3f} m/s "
                f"({100 * res['speed_error']:+.1f} %), fell={res['fell']} "
                f"λ_mid={res['poincare_mid_step']['eigenvalue']}",
                file=sys.stderr,
                flush=True,
            )
        # The cause of PD's speed error (docs/gaits.md): the same law with Kp four times larger.
        diag = walk_gait("pd", kwargs, seconds, seed=seed, params={"bandwidth": PD_DIAGNOSTIC_BANDWIDTH})
        diag.pop("mid_rates")
        diag.pop("step_log")
        diag["speed_error"] = diag["mean_speed_mps"] / e.speed - 1.0
        diag["bandwidth"] = PD_DIAGNOSTIC_BANDWIDTH
        row["pd_diagnostic"] = diag
        print(f"{e.path.name} PD λ={PD_DIAGNOSTIC_BANDWIDTH:g}: {diag['mean_speed_mps']:.3f} m/s "
              f"({100 * diag['speed_error']:+.1f} %)", file=sys.stderr, flush=True)
        gaits.append(row)
    changes = {kind: speed_change(kind, seed, 12.0 if quick else CHANGE_SECONDS) for kind in CONTROLLERS}
    stop = stop_study(seed)
    result: dict[str, Any] = {
        "seed": seed,
        "seconds": seconds,
        "quick": quick,
        "versions": _versions(),
        "machine": machine(),
        "gaits": gaits,
        "speed_change": {"plan": CHANGE_PLAN, "settle_band": SETTLE_BAND, "controllers": changes},
        "stop": stop,
        "optimizer": {"files": _optimizer_rows(entries)},
    }
    try:
        import casadi  # noqa: F401

        have_casadi = True
    except ImportError:
        have_casadi = False
    if have_casadi:
        _static_sag(gaits, entries)
        result["optimizer"]["anchor"] = _frost_anchor()
        if solve_speeds:
            result["optimizer"]["fresh_solves"] = _fresh_solves(list(solve_speeds))
        if probe and not quick:
            low = min(e.speed for e in entries if e.slope_deg == 0.0)
            high = max(e.speed for e in entries if e.slope_deg == 0.0)
            result["optimizer"]["probe"] = _probe(low, high)
    result["elapsed_s"] = time.perf_counter() - t0
    return result


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser(
        "python -m benchmarks.gaits",
        "The gait-library study: each library gait walked by PD, AFC-CA and computed torque\n"
        "(speed, cost of transport, peak torque, Poincaré eigenvalue at mid-step), speed changes\n"
        "0.5 -> 1.0 -> 0.5 m/s, the optimizer's solve times and the speed limits it finds.\n"
        "Writes gaits.json and gaits.png into --out and the page --doc.",
    )
    ap.add_argument("--out", type=Path, default=Path("docs/results"), help="output folder")
    ap.add_argument(
        "--doc", type=Path, default=Path("docs/gaits.md"), help="the generated documentation page"
    )
    ap.add_argument("--seconds", type=float, default=10.0, help="length of each walk, s")
    ap.add_argument("--quick", action="store_true", help="3 s walks, a short speed change, no probing")
    ap.add_argument("--seed", type=int, default=0, help="seed of every run")
    ap.add_argument(
        "--solve-speeds",
        type=float,
        nargs="*",
        default=[0.62, 0.93],
        help="speeds (m/s) optimised afresh from the nearest library gait, timed",
    )
    ap.add_argument(
        "--no-probe", action="store_true", help="do not probe the optimizer past the library's speeds"
    )
    ap.add_argument(
        "--stop-only",
        action="store_true",
        help="measure only the stop, into the existing gaits.json of --out, and rewrite the page",
    )
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    from benchmarks.gaits.report import plot, write_doc

    if args.stop_only:
        res = json.loads((args.out / "gaits.json").read_text(encoding="utf-8"))
        res["stop"] = jsonable(stop_study(args.seed))
        (args.out / "gaits.json").write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")
        write_doc(res, args.doc)
        return res
    res = jsonable(run(args.quick, args.seed, args.seconds, tuple(args.solve_speeds), not args.no_probe))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "gaits.json").write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")
    plot(res, args.out / "gaits.png")
    write_doc(res, args.doc)
    return res
