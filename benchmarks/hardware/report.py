"""The hardware scenario's report section and README table, generated from ``hardware.json``.

Every number and every comparison in the text is computed from the results; nothing is typed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from benchmarks.common import write_block

__all__ = ["section", "table", "summary", "update_report", "BEGIN", "END"]

BEGIN, END = "<!-- BEGIN hardware -->", "<!-- END hardware -->"


def _f(x: Any, digits: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if x == 0:
            return "0"
        return f"{x:.{digits}g}" if abs(x) < 1e-2 or abs(x) >= 1e4 else f"{x:.{digits}f}"
    return str(x)


def _amplitude(entry: dict[str, Any]) -> str:
    if entry["survived"] is None:
        return "none (tips or falls without pulses)"
    if entry["failed"] is None:
        return f"≥ {entry['survived']:g}"
    return f"{entry['survived']:.2f}"


def table(res: dict[str, Any]) -> str:
    """The results table (markdown), one row per controller, at the paper's pulse amplitude."""
    cfg = res["config"]
    amp = cfg["pulse_amplitude"]
    head = ("| controller | ATE (rad) | ATE, no pulses | disturbance-induced error | ATE after "
            f"{cfg['move_time_s']:g} s | max pulse peak (rad) | max recovery (s) | peak torque (N·m) | "
            "peak current (A) | time at limit (s) | tipping (s) | tipping, drawn foot (s) | "
            "slipping (s) | "
            "fell | largest amplitude survived (N·m) |")
    rows = [head, "|" + "---|" * 15]
    for label, row in res["controllers"].items():
        p, quiet = row["paper_pulses"], row["no_disturbance"]
        peaks = p.get("pulse_peak_error") or []
        recov = p.get("pulse_recovery_time") or []
        rec = None if not recov else (None if any(r is None for r in recov) else max(recov))
        rec_text = "not recovered" if recov and rec is None else _f(rec)
        rows.append(
            f"| {label} | {_f(p['ate'])} | {_f(quiet['ate'])} | {_f(p['disturbance_induced_error'])} | "
            f"{_f(p['ate_after_move'])} | {_f(max(peaks) if peaks else None)} | {rec_text} | "
            f"{_f(p['peak_torque'], 1)} | {_f(p.get('peak_true_current', p['peak_current']))} | "
            f"{_f(p['time_at_torque_limit'])} | "
            f"{_f(p['tipping_time'])} | {_f(p['tipping_time_default_foot'])} | {_f(p['slipping_time'])} | "
            f"{_f(p['fell'])} | {_amplitude(row['largest_amplitude'])} |")
    note = (f"Pulses of {amp:g} N·m on every axis (period {cfg['pulse_period_s']:g} s, "
            f"{100 * cfg['pulse_duty']:g} % on), {cfg['duration_s']:g} s, seed {res['seed']}. "
            "ATE = mean over the control steps and the five axes of |θ̄ᵢ − θᵢ|; the disturbance-induced "
            "error is the same mean of |θ_pulses − θ_no pulses| (same controller, seed and sensor noise); "
            "pulse peaks "
            f"and recovery (back within {1000 * cfg['recovery_band_rad']:g} mrad of the undisturbed run) "
            "are of that deviation. Peak current: the motor's (joint torque / N·Km; the sensor reads it with "
            "its noise, `peak_current` in the JSON); time at limit: steps whose "
            "torque command was clipped. Tipping/slipping: time during which a real foot would tip "
            "(CoP outside the sole) or slip (|Fx| > μ·Fz).")
    return "\n".join(rows) + "\n\n" + note


def summary(res: dict[str, Any]) -> str:
    """The findings in sentences (computed from the numbers)."""
    return _prose(res)


def _prose(res: dict[str, Any]) -> str:
    rows = res["controllers"]
    cfg = res["config"]
    amp = cfg["pulse_amplitude"]
    foot, drawn = cfg["foot"], cfg["default_foot"]
    p = {k: v["paper_pulses"] for k, v in rows.items()}
    quiet = {k: v["no_disturbance"] for k, v in rows.items()}
    limit_t = [v["time_at_torque_limit"] for v in p.values()]
    tip_t = [v["tipping_time"] for v in p.values()]
    falls = [k for k, v in p.items() if v["fell"]]
    text = [
        f"At the paper's {amp:g} N·m the motors are at their torque limit for "
        f"{min(limit_t):.2f}–{max(limit_t):.2f} s of the {cfg['duration_s']:g} s, and the foot "
        f"(heel {foot['heel']:g} m, toe {foot['toe']:g} m) would tip for "
        f"{min(tip_t):.2f}–{max(tip_t):.2f} s: "
        + ("no controller holds the paper's pulses on real motors and a real foot"
           if all(t > 0 for t in tip_t) else "some controllers keep the foot flat")
        + (f"; {', '.join(falls)} fell." if falls else "; none falls (the pin holds the robot up).")]
    cops = [v["cop_range"][1] for v in p.values()]
    text.append(f"The CoP the pin demands reaches {min(cops):.2f}–{max(cops):.2f} m ahead of the ankle.")
    st = res["statics"]
    if "cop_shift_move_m" in st:
        text.append(f"The move takes {cfg['move_time_s']:g} s because a faster one tips the foot: the "
                    f"CoM ({st['com_z_at_target_m']:.2f} m up) accelerating by up to (10/√3)·x/T² needs "
                    f"the CoP about z·a/g away from under it, ≈ {st['cop_shift_move_0p5s_m']:.2f} m for a "
                    f"0.5 s move (the heel is {foot['heel']:g} m behind the ankle) and ≈ "
                    f"{st['cop_shift_move_m']:.3f} m for {cfg['move_time_s']:g} s.")
    tipping_quiet = [k for k, v in quiet.items() if v["tipping_time"] > 0]
    if tipping_quiet:
        text.append("Without any pulse, " + ", ".join(
            f"{k} already tips the foot (CoP up to {quiet[k]['cop_range'][1]:.3f} m, for "
            f"{quiet[k]['tipping_time']:.3f} s)" for k in tipping_quiet) + ".")
    drawn_quiet = [v["tipping_time_default_foot"] for v in quiet.values()]
    text.append(f"The drawn foot (toe {drawn['toe']:g} m) tips for "
                f"{min(drawn_quiet):.2f}–{max(drawn_quiet):.2f} s "
                f"even without pulses: at θ̄ the robot's CoM is {st['com_x_at_target_m']:.3f} m ahead of the "
                "ankle, so the paper's pose needs the large base it assumes.")
    survived = {k: v["largest_amplitude"]["survived"] for k, v in rows.items()
                if v["largest_amplitude"]["survived"] is not None}
    if survived:
        top = max(survived.values())
        best = [k for k, v in survived.items() if v == top]
        order = sorted(survived, key=survived.get, reverse=True)
        spread = (top - min(survived.values())) / top if top > 0 else 0.0
        text.append("Largest pulse amplitude survived without a fall or a tipping foot (bisection): "
                    + ", ".join(f"{k} {survived[k]:.2f} N·m" for k in order) + "; "
                    + (" and ".join(best) + (" tie" if len(best) > 1 else " survives the largest"))
                    + f" at {top / amp:.1%} of the paper's amplitude.")
        bound = st["static_amplitude_limit"]
        capped = top <= bound
        text.append(f"The survivors lie within {100 * spread:.0f} % of each other"
                    + (", all below the static bound" if capped else "; the best exceeds the static bound")
                    + f" of {bound:.2f} N·m: a robot that holds its pose must pass the pulses' whole moment "
                    "through the foot, and the sole's margin ahead of the CoM "
                    f"({st['toe_margin_m']:.3f} m × {st['weight_n']:.0f} N) covers pulses of that size on "
                    "five axes at rest"
                    + ("; so the foot, more than the controller, sets the limit, and the move and its "
                       "transients use part of the margin." if capped else "."))
    die = {k: v["disturbance_induced_error"] for k, v in p.items()}
    lo = min(die, key=die.get)
    text.append(f"Disturbance-induced error at {amp:g} N·m: lowest for {lo} ({die[lo]:.4f} rad), "
                + ", ".join(f"{k} {v:.4f}" for k, v in die.items() if k != lo) + " rad.")
    exceed = [k for k, v in rows.items() if v["paper_pulses"]["exceeds_limits"]
              or v["no_disturbance"]["exceeds_limits"]]
    text.append("The applied torques and currents stay within the motors' limits in every run."
                if not exceed else f"Limits exceeded in: {', '.join(exceed)} (a bug).")
    return " ".join(text)


def _params(spec: dict[str, Any]) -> str:
    return ", ".join([spec["kind"], *(f"{p}={q}" for p, q in spec.items() if p != "kind")])


def section(res: dict[str, Any]) -> str:
    """The REPORT.md section (markdown, with its heading)."""
    cfg = res["config"]
    act = cfg["actuators"]
    src = cfg["sensor_sources"]
    setup = (
        f"Setup: `\"rabbit\"` motors (gear {act['gear']:g}, reflected rotor inertia "
        f"{act['armature'][0]:.2f} kg·m², torque constant {act['torque_constant'][0]:.2f} N·m/A, limit "
        f"{act['joint_torque_limit'][0]:g} N·m = {act['peak_current']:.2f} A peak, "
        f"{act['continuous_current']:.2f} A continuous, viscous {act['viscous_friction']:g} N·m·s/rad and "
        f"Coulomb {act['coulomb_friction']:g} N·m gearbox losses, {1000 * act['current_lag']:g} ms current "
        f"loop; derivation in `assets/README.md`); a minimum-jerk move to θ̄ over {cfg['move_time_s']:g} s; "
        f"the foot heel {cfg['foot']['heel']:g} m / toe {cfg['foot']['toe']:g} m from the ankle, μ = "
        f"{cfg['foot']['friction']:g}. Controllers: "
        + ", ".join(f"{k} ({_params(v)})" for k, v in cfg["controllers"].items()) + ".")
    sensors = "Sensors (source of each number):\n" + "\n".join(f"- {k}: {v}" for k, v in src.items())
    return "\n\n".join([
        "## Hardware scenario (`python -m benchmarks.hardware`)",
        f"Generated from `hardware.json` (seed {res['seed']}, {res['machine']['platform']}, "
        f"wall time {res['wall_time_s']:.1f} s).",
        setup, sensors, table(res), _prose(res), "![hardware](hardware.png)"])


def update_report(res: dict[str, Any], path: Path) -> None:
    """Write the section into ``path`` between the hardware markers (appended if absent)."""
    write_block(path, 'hardware', section(res))
