"""The paper's experiment on hardware a robot could have (issue 9, section 4).

    python -m benchmarks.hardware --out docs/results

Setup (every number's source is in :data:`SENSOR_SOURCES`, ``assets/README.md`` and the report):

* motors: the ``"rabbit"`` actuators (N = 50, reflected rotor inertia 0.83 kg·m², 150 N·m /
  11.4 A peak, 40 N·m / 3.0 A continuous, gearbox friction, 0.5 ms current loop);
* reference: a minimum-jerk move from the home pose to the paper's θ̄ over :data:`MOVE_TIME`
  (a step would ask for thousands of N·m at t = 0), then hold; :data:`DURATION` s in all;
* sensors: :data:`HARDWARE_SENSORS` (a MEMS accelerometer, 17-bit encoders, a 12-bit current
  ADC);
* the stance foot: :data:`HARDWARE_FOOT`, long enough to carry the paper's pose at rest (its CoM
  is 0.254 m ahead of the ankle); the tipping time of the drawn foot (:data:`DEFAULT_FOOT`) is
  reported too;
* the paper's pulses (period 0.5 s, 10 % duty, on every axis) at 50 N·m, and the largest
  amplitude each controller survives without a fall or a tipping foot, found by bisection.

Writes ``hardware.json`` (every number, seed, versions, machine), ``hardware.png`` and the
hardware section of ``REPORT.md`` (between ``<!-- BEGIN hardware -->`` markers; the paper run
keeps it). ``python -m benchmarks.readme`` puts its table in README.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import cli_parser, jsonable
from biped_env.metrics import ATE_DEFINITION
from biped_env.model.actuators import RABBIT_ACTUATORS
from biped_env.model.foot import DEFAULT_FOOT, FootParams
from biped_env.model.params import GRAVITY as RABBIT_GRAVITY
from biped_env.model.params import RABBIT
from biped_env.sim.sensors import SensorConfig
from biped_env.world.references import PAPER_TARGET, MinimumJerk

__all__ = ["main", "build_parser", "HARDWARE_SENSORS", "HARDWARE_FOOT", "CONTROLLERS", "run_amplitudes",
           "bisect_amplitude", "SENSOR_SOURCES", "MOVE_TIME", "DURATION", "target_com", "target_com_x",
           "move_cop_shift"]

SEED = 0
DT = 0.001  # s, control period = physics timestep
DURATION = 3.0  # s
# s: the minimum-jerk move. With the foot below, a move in 0.5 s would tip it: the CoM
# (0.67 m up) must accelerate by up to 5.77·0.254 m/T², which needs a CoP 0.67·a/g behind it.
MOVE_TIME = 1.5
PAPER_AMPLITUDE = 50.0  # N·m, section 4
PULSE_PERIOD, PULSE_DUTY = 0.5, 0.1
# rad: a pulse counts as rejected once the deviation from the undisturbed run stays within 1 mrad
RECOVERY_BAND = 1e-3

# The stance foot of the hardware scenario: the paper assumes "base areas large enough to maintain
# balance"; at θ̄ the CoM is 0.254 m ahead of the ankle, so the toe must reach past it. 0.35 m
# leaves 0.096 m (30 N·m at the robot's 314 N weight) of margin; heel 0.10 m.
HARDWARE_FOOT = FootParams(heel=0.10, toe=0.35, ankle_height=DEFAULT_FOOT.ankle_height,
                           friction=DEFAULT_FOOT.friction)

_G = 9.81
_ACCEL_DENSITY = 25e-6 * _G  # m/s²/√Hz: ADXL355 noise density 25 µg/√Hz
_ACCEL_RANGE = 8.0 * _G  # m/s²: its ±8 g range (pulses accelerate the links by more than 2 g)
_ENCODER_BITS = 17  # on the motor shaft, read through the gear
_ENCODER_QUANTUM = 2 * math.pi / (2**_ENCODER_BITS * RABBIT_ACTUATORS.gear)  # rad at the joint
_CURRENT_SPAN = 30.0  # A: a ±15 A shunt-amplifier channel, covering the 11.4 A peak
_CURRENT_QUANTUM = _CURRENT_SPAN / 2**12  # A: 12-bit ADC
HARDWARE_SENSORS = SensorConfig(
    # white noise sampled at 1 kHz carries the density up to the 500 Hz Nyquist frequency;
    # the 200 Hz anti-alias low-pass then sets the bandwidth
    accel_noise=_ACCEL_DENSITY * math.sqrt(0.5 / DT),
    accel_bandwidth=200.0,
    accel_resolution=2 * _ACCEL_RANGE / 2**20,  # 20-bit output
    current_noise=_CURRENT_QUANTUM,  # 1 LSB rms
    current_resolution=_CURRENT_QUANTUM,
    encoder_resolution=_ENCODER_QUANTUM,
    # rates by differencing quantized angles over one period: std q/(Δt·√6)
    encoder_rate_noise=_ENCODER_QUANTUM / (DT * math.sqrt(6.0)),
)
SENSOR_SOURCES = {
    "accel_noise": "Analog Devices ADXL355 MEMS accelerometer, noise density 25 µg/√Hz (datasheet), "
                   "sampled at 1 kHz: 25 µg/√Hz × √500 Hz × 9.81 = 5.5e-3 m/s² rms per reading",
    "accel_bandwidth": "200 Hz first-order anti-alias low-pass (the ADXL355's digital filter is "
                       "set in steps; 200 Hz is below the 500 Hz Nyquist frequency)",
    "accel_resolution": "20-bit output over the ±8 g range: 16 g / 2²⁰ = 1.5e-4 m/s²",
    "encoder_resolution": "17-bit encoder on each motor shaft (the upper end of 12–17 bit; servo "
                          "motors carry one for commutation), read through the 50:1 gear: "
                          "2π/(2¹⁷·50) = 9.6e-7 rad at the joint (gearbox backlash and compliance "
                          "are not modelled)",
    "encoder_rate_noise": "rates by differencing the quantized angle over 1 ms: the difference of "
                          "two uniform quantization errors, std q/(Δt·√6) = 3.9e-4 rad/s",
    "current": "shunt amplifier + 12-bit ADC over ±15 A (covers the 11.4 A peak): quantum "
               "30 A / 4096 = 7.3 mA, noise 1 LSB rms",
}

# label → (controller kind, parameters). PD in both readings of eq. (2)–(4) (docs/model.md),
# AFC-CA with IN = diag(H) (K_in = 1: the estimate equals the published inertia diagonal,
# rotors included) and its default filter, computed torque with the exact model (rotors too).
CONTROLLERS: dict[str, tuple[str, dict[str, Any]]] = {
    "PD (inertia)": ("pd", {"mode": "inertia"}),
    "PD (direct)": ("pd", {"mode": "direct"}),
    "AFC-CA": ("afc", {"k_in": 1.0}),
    "computed torque": ("ct", {}),
    # The comparators of issue 12 at their defaults (tuned on the paper's scenario, not this one).
    "sliding mode": ("smc", {}),
    "DOB": ("dob", {}),
    "ADRC": ("adrc", {}),
    "TDC": ("tdc", {}),
}


def env_kwargs(foot: FootParams = HARDWARE_FOOT) -> dict[str, Any]:
    """The hardware scenario's env (without the disturbance)."""
    return {"actuators": "rabbit", "reference": MinimumJerk(PAPER_TARGET, MOVE_TIME),
            "sensor_noise": HARDWARE_SENSORS, "foot": foot}


def run_amplitudes(kind: str, params: Mapping[str, Any], amplitudes: Sequence[float],
                   seed: int = SEED, duration: float = DURATION) -> dict[str, np.ndarray]:
    """One run per pulse amplitude (N·m; 0 = undisturbed), all in one batched vector env with
    one controller; every copy has the same seed (the same sensor-noise samples).

    Returns arrays with time first, copies second: ``error`` (T+1, N, 5) rad, ``torque`` and
    ``current`` (T, N, 5) N·m and A, ``cop`` (T, N) m, ``ground_force`` (T, N, 2) N, ``clipped``
    (T, N) bool, ``ended`` (N,) the step a copy fell at (−1: it did not), ``time`` (T+1,) s.
    """
    from biped_env.pinned.vector import Biped5AFCVectorEnv
    from biped_env.world.disturbances import PulseTrain
    from controllers import controller_class

    n = len(amplitudes)
    disturbances = [PulseTrain(float(a), PULSE_PERIOD, PULSE_DUTY) if a > 0 else None for a in amplitudes]
    envs = Biped5AFCVectorEnv(n, disturbance=disturbances, **env_kwargs())
    try:
        ctrl = controller_class(kind).from_env(envs, **params)
        steps = int(round(duration / envs.dt))
        obs, info = envs.reset(seed=[seed] * n)
        ctrl.reset()
        error = np.zeros((steps + 1, n, 5))
        error[0] = info["tracking_error"]
        torque, current = np.zeros((steps, n, 5)), np.zeros((steps, n, 5))
        cop, force = np.full((steps, n), np.nan), np.full((steps, n, 2), np.nan)
        clipped = np.zeros((steps, n), dtype=bool)
        ended = np.full(n, -1)
        for k in range(steps):
            obs, _, terminated, _, info = envs.step(ctrl(obs))
            alive = ended < 0
            error[k + 1] = np.where(alive[:, None], info["tracking_error"], error[k])
            torque[k] = np.where(alive[:, None], info["joint_torque"], 0.0)
            current[k] = np.where(alive[:, None], obs["current"], 0.0)
            cop[k] = np.where(alive, info["cop"], np.nan)
            force[k] = np.where(alive[:, None], info["ground_force"], np.nan)
            clipped[k] = info["action_clipped"] & alive
            for i in np.flatnonzero(terminated & alive):
                ended[i] = k
            if (ended >= 0).all():
                break
    finally:
        envs.close()
    return {"time": np.arange(steps + 1) * DT, "error": error, "torque": torque, "current": current,
            "cop": cop, "ground_force": force, "clipped": clipped, "ended": ended}


def foot_flags(cop: np.ndarray, force: np.ndarray, foot: FootParams) -> tuple[np.ndarray, np.ndarray]:
    """Tipping and slipping per step for ``foot`` (same rules as the env's ``info``); steps after
    a fall (NaN) count as neither."""
    fz, fx = force[..., 1], force[..., 0]
    valid = np.isfinite(fz)
    lifting = valid & (fz <= 0)
    with np.errstate(invalid="ignore"):
        tipping = lifting | (valid & ((cop < -foot.heel) | (cop > foot.toe)))
        slipping = lifting | (valid & (np.abs(fx) > foot.friction * fz))
    return tipping, slipping


def survives(run: dict[str, np.ndarray], i: int) -> bool:
    """No fall and no step with the hardware foot tipping."""
    tipping, _ = foot_flags(run["cop"][:, i], run["ground_force"][:, i], HARDWARE_FOOT)
    return run["ended"][i] < 0 and not tipping.any()


def bisect_amplitude(kind: str, params: Mapping[str, Any], high: float = PAPER_AMPLITUDE,
                     rounds: int = 3, width: int = 16, seed: int = SEED) -> dict[str, Any]:
    """The largest pulse amplitude (N·m, up to ``high``) survived without a fall or a tipping
    foot: a ``width``-ary bisection. Each round runs ``width`` amplitudes evenly spread over the
    current bracket [lo, hi] in one batched env and keeps the sub-bracket between the last
    amplitude that survives (with every smaller one) and the next. Returns the bracket.
    """
    lo, hi = 0.0, float(high)
    first = run_amplitudes(kind, params, [0.0, hi], seed=seed)
    if not survives(first, 0):
        return {"survived": None, "failed": 0.0, "note": "fails without any pulse", "rounds": 0}
    if survives(first, 1):
        return {"survived": hi, "failed": None, "note": f"survives the paper's {hi:g} N·m", "rounds": 0}
    for _ in range(rounds):
        grid = np.linspace(lo, hi, width + 2)[1:-1]
        run = run_amplitudes(kind, params, grid, seed=seed)
        ok = [survives(run, i) for i in range(len(grid))]
        first_fail = ok.index(False) if False in ok else len(grid)
        new_lo = grid[first_fail - 1] if first_fail > 0 else lo
        new_hi = grid[first_fail] if first_fail < len(grid) else hi
        lo, hi = float(new_lo), float(new_hi)
    return {"survived": lo, "failed": hi, "note": None, "rounds": rounds}


def target_com_x() -> float:
    """x of the robot's CoM ahead of the ankle at the paper's θ̄ (m), from the link table."""
    return target_com()[0]


def target_com() -> tuple[float, float]:
    """(x, z) of the robot's CoM relative to the ankle at the paper's θ̄ (m), from the link table."""
    from biped_env.model.dynamics import lever_arms

    arms = lever_arms(RABBIT)  # p_k = Σ_j R[k, j]·(sin θ_j, cos θ_j)
    theta = np.array(PAPER_TARGET)
    x, z = arms @ np.sin(theta), arms @ np.cos(theta)
    return float(RABBIT.masses @ x / RABBIT.total_mass), float(RABBIT.masses @ z / RABBIT.total_mass)


def move_cop_shift(duration: float) -> float:
    """Estimate (m) of how far the CoP must leave the point under the CoM during a minimum-jerk
    move of ``duration`` s: the CoM's peak horizontal acceleration (10/√3)·x/T² (the quintic's,
    taking the CoM's x as moving like the angles) times its height over g."""
    x, z = target_com()
    return z * (10 / math.sqrt(3)) * x / duration**2 / RABBIT_GRAVITY


def _summary(run: dict[str, np.ndarray], i: int, twin: int, limit: np.ndarray, peak_current: np.ndarray,
             continuous: np.ndarray) -> dict[str, Any]:
    """The metrics of copy i (twin: the undisturbed copy)."""
    from biped_env import metrics

    t, e = run["time"], run["error"][:, i]
    fell = bool(run["ended"][i] >= 0)
    steps = run["torque"].shape[0] if not fell else int(run["ended"][i]) + 1
    torque, current = run["torque"][:steps, i], run["current"][:steps, i]
    out: dict[str, Any] = {"fell": fell, "fall_time": (run["ended"][i] + 1) * DT if fell else None}
    out["ate"] = metrics.ate(e)
    out["ate_after_move"] = metrics.ate_after(t, e, MOVE_TIME)
    out["disturbance_induced_error"] = (metrics.disturbance_induced_error(-e, -run["error"][:, twin])
                                        if i != twin else 0.0)
    out["max_error_after_move"] = metrics.max_error_after(t, e, MOVE_TIME)
    windows = metrics.pulse_windows(0.0, PULSE_PERIOD, PULSE_DUTY, t[-1])
    if i != twin and not fell:
        pulses = metrics.pulse_metrics(t, run["error"][:, twin] - e, windows, RECOVERY_BAND)
        out["pulse_peak_error"] = pulses["peak_error"].tolist()
        out["pulse_recovery_time"] = [None if math.isnan(x) else x for x in pulses["recovery_time"].tolist()]
    out["peak_torque_per_joint"] = np.abs(torque).max(axis=0).tolist()
    out["peak_current_per_joint"] = np.abs(current).max(axis=0).tolist()
    out["peak_torque"] = float(np.abs(torque).max())
    out["peak_current"] = float(np.abs(current).max())  # measured (sensor noise included)
    true_current = torque / RABBIT_ACTUATORS.torque_constant(5)  # the motors' current, A
    out["peak_true_current"] = float(np.abs(true_current).max())
    out["time_at_torque_limit"] = float(run["clipped"][:steps, i].sum() * DT)
    out["time_at_current_limit"] = float(
        np.any(np.abs(true_current) >= peak_current * (1 - 1e-9), axis=1).sum() * DT)
    out["time_above_continuous_current"] = float(np.any(np.abs(true_current) > continuous, axis=1).sum() * DT)
    out["exceeds_limits"] = bool((np.abs(torque) > limit * (1 + 1e-9)).any()
                                 or (np.abs(true_current) > peak_current * (1 + 1e-9)).any())
    for name, foot in (("", HARDWARE_FOOT), ("_default_foot", DEFAULT_FOOT)):
        tipping, slipping = foot_flags(run["cop"][:steps, i], run["ground_force"][:steps, i], foot)
        out[f"tipping_time{name}"] = float(tipping.sum() * DT)
        out[f"slipping_time{name}"] = float(slipping.sum() * DT)
    cop = run["cop"][:steps, i]
    out["cop_range"] = [float(np.nanmin(cop)), float(np.nanmax(cop))]
    return out


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    from biped_env.experiments.provenance import machine, versions

    t_start = time.perf_counter()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    n_joints = 5
    limit = RABBIT_ACTUATORS.joint_torque_limit(n_joints)
    peak_current = RABBIT_ACTUATORS.values("peak_current", n_joints)
    continuous = RABBIT_ACTUATORS.values("continuous_current", n_joints)
    rows: dict[str, Any] = {}
    traces: dict[str, dict[str, np.ndarray]] = {}
    for label, (kind, params) in CONTROLLERS.items():
        run = run_amplitudes(kind, params, [0.0, PAPER_AMPLITUDE], seed=args.seed)
        traces[label] = run
        rows[label] = {
            "kind": kind, "params": params,
            "paper_pulses": _summary(run, 1, 0, limit, peak_current, continuous),
            "no_disturbance": _summary(run, 0, 0, limit, peak_current, continuous),
            "largest_amplitude": bisect_amplitude(kind, params, rounds=1 if args.quick else 3,
                                                  width=8 if args.quick else 16, seed=args.seed),
        }
        if not args.no_progress:
            print(f"{label}: {rows[label]['largest_amplitude']}", flush=True)
    com_x = target_com_x()
    weight = RABBIT.total_mass * RABBIT_GRAVITY
    res: dict[str, Any] = {
        "statics": {
            "com_x_at_target_m": com_x, "weight_n": weight,
            "toe_margin_m": HARDWARE_FOOT.toe - com_x,
            # pulses on the five axes held rigidly: all their moment goes through the foot
            "static_amplitude_limit": (HARDWARE_FOOT.toe - com_x) * weight / 5,
            "default_foot_holds_target": bool(-DEFAULT_FOOT.heel <= com_x <= DEFAULT_FOOT.toe),
            "com_z_at_target_m": target_com()[1],
            "cop_shift_move_0p5s_m": move_cop_shift(0.5),
            "cop_shift_move_m": move_cop_shift(MOVE_TIME),
        },
        "description": "The paper's experiment on hardware: rabbit geared motors with limits, a "
                       "minimum-jerk reference, realistic sensors, a stance foot that can tip.",
        "ate_definition": ATE_DEFINITION,
        "controllers": rows,
        "config": {
            "duration_s": DURATION, "dt_s": DT, "move_time_s": MOVE_TIME, "target": list(PAPER_TARGET),
            "pulse_amplitude": PAPER_AMPLITUDE, "pulse_period_s": PULSE_PERIOD, "pulse_duty": PULSE_DUTY,
            "recovery_band_rad": RECOVERY_BAND,
            "actuators": {**dataclasses.asdict(RABBIT_ACTUATORS),
                          "joint_torque_limit": limit.tolist(),
                          "armature": RABBIT_ACTUATORS.armature(5).tolist(),
                          "torque_constant": RABBIT_ACTUATORS.torque_constant(5).tolist()},
            "sensors": dataclasses.asdict(HARDWARE_SENSORS), "sensor_sources": SENSOR_SOURCES,
            "foot": dataclasses.asdict(HARDWARE_FOOT), "default_foot": dataclasses.asdict(DEFAULT_FOOT),
            "controllers": {k: {"kind": v[0], **v[1]} for k, v in CONTROLLERS.items()},
            "bisection": {"rounds": 1 if args.quick else 3, "width": 8 if args.quick else 16,
                          "criterion": "no fall (the env terminates) and no step with the foot tipping"},
            "quick": args.quick,
        },
        "seed": args.seed, "versions": versions(), "machine": machine(),
    }
    plot(traces, out / "hardware.png")
    res["wall_time_s"] = time.perf_counter() - t_start
    (out / "hardware.json").write_text(json.dumps(jsonable(res), indent=1))
    from benchmarks.hardware.report import update_report

    update_report(res, out / "REPORT.md")
    return res




def plot(traces: dict[str, dict[str, np.ndarray]], path: Path) -> None:
    """Tracking error (max over the axes) and the CoP against the two feet, paper pulses."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_e, ax_cop, ax_i) = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for label, run in traces.items():
        t = run["time"]
        ax_e.semilogy(t, np.abs(run["error"][:, 1]).max(axis=-1) + 1e-9, label=label, lw=1)
        ax_cop.plot(t[1:], run["cop"][:, 1], lw=1, label=label)
        ax_i.plot(t[1:], np.abs(run["current"][:, 1]).max(axis=-1), lw=1, label=label)
    for value, style, name in ((HARDWARE_FOOT.toe, "-", "hardware foot"), (-HARDWARE_FOOT.heel, "-", None),
                               (DEFAULT_FOOT.toe, ":", "drawn foot"), (-DEFAULT_FOOT.heel, ":", None)):
        ax_cop.axhline(value, color="k", ls=style, lw=0.8, label=name)
    peak = RABBIT_ACTUATORS.values("peak_current", 5).max()
    ax_i.axhline(peak, color="k", lw=0.8, label="peak current")
    ax_e.set_ylabel("max |θ̄ − θ| (rad)")
    ax_cop.set_ylabel("CoP from ankle (m)")
    ax_cop.set_ylim(-1.0, 1.5)
    ax_i.set_ylabel("max |I| (A)")
    ax_i.set_xlabel("t (s)")
    ax_e.set_title(f"Hardware scenario: rabbit motors, minimum-jerk move over {MOVE_TIME:g} s, "
                   f"{PAPER_AMPLITUDE:g} N·m pulses")
    ax_e.legend(fontsize=8)
    ax_cop.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.hardware",
                "The paper's experiment on hardware a robot could have: RABBIT-class geared motors with\n"
                "their limits, a minimum-jerk move, realistic sensors and a foot that can tip; the largest\n"
                "pulse amplitude each controller survives, by bisection. Writes hardware.json,\n"
                "hardware.png and the hardware section of REPORT.md into --out.")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    ap.add_argument("--seed", type=int, default=SEED, help="seed of every run")
    ap.add_argument("--quick", action="store_true", help="a coarse bisection (for CI)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    return ap


if __name__ == "__main__":
    main()
