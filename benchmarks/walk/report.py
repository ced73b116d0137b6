"""The walking benchmark's figure, its REPORT.md section and the README block, from walk.json only."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import write_block

__all__ = ["plot", "section", "table", "update_report", "readme_block", "BEGIN", "END"]

BEGIN, END = "<!-- BEGIN walking -->", "<!-- END walking -->"


def _f(value: Any, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def table(res: dict[str, Any]) -> str:
    """Walking, stability and stress, one row per controller."""
    orbit = res["orbit"]
    lines = [
        f"| controller | steps in {res['seconds']:g} s | mean speed (m/s) | step length (m) "
        "| step period (s) | peak torque / limit (N·m) | cost of transport | Poincaré eigenvalue |",
        "|---|---|---|---|---|---|---|---|",
        f"| orbit (data) | {res['seconds'] / orbit['step_period_s']:.1f} | {orbit['speed_mps']:.3f} | "
        f"{orbit['step_length_m']:.3f} | {orbit['step_period_s']:.3f} | "
        f"{max(orbit['peak_torque_nm']):.1f} | {orbit['cost_of_transport_source']:.3f} (source gait) | "
        f"{orbit['poincare_slope']:.2f} |",
    ]
    for row in res["controllers"].values():
        w = row["walk"]
        fell = f" (fell at {w['fell_at_s']:.2f} s)" if w["fell"] else ""
        lines.append(
            f"| {row['name']} | {w['steps']}{fell} | {_f(w['mean_speed_mps'])} | {_f(w['step_length_m'])} | "
            f"{_f(w['step_period_s'])} | {max(w['peak_torque_nm']):.1f} / {max(w['torque_limit_nm']):.0f} | "
            f"{_f(w['cost_of_transport'])} | {_f(row['poincare']['eigenvalue'], 2)} |")
    return "\n".join(lines)


def push_table(res: dict[str, Any]) -> str:
    keys = list(next(iter(res["controllers"].values()))["pushes"])
    head = " | ".join(k.replace("@", " at ") for k in keys)
    lines = [f"| controller | {head} |", "|---|" + "---|" * len(keys)]
    for row in res["controllers"].values():
        cells = []
        for k in keys:
            p = row["pushes"][k]
            cell = f"≥ {p['value']:.1f}" if p["at_upper"] else f"{p['value']:.1f}"
            failed = [x for x, ok in p.get("below", []) if not ok]
            if failed:
                cell += " (fell at " + ", ".join(f"{x:.1f}" for x in failed) + ")"
            cells.append(cell)
        lines.append(f"| {row['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def stress_table(res: dict[str, Any]) -> str:
    lines = ["| controller | paper pulses survived (N·m) | realistic noise | mass ×0.9 | mass ×1.1 |",
             "|---|---|---|---|---|"]

    def walked(s: dict[str, Any]) -> str:
        if s["fell"]:
            return f"fell at {s['fell_at_s']:.2f} s ({s['reason']})"
        return f"{s['steps']} steps, {s['mean_speed_mps']:.3f} m/s"

    for row in res["controllers"].values():
        st = row["stress"]
        p = st["paper_pulses"]
        pulse = f"≥ {p['value']:.1f}" if p["at_upper"] else f"{p['value']:.1f}"
        if p.get("survived_above"):
            pulse += " (also " + ", ".join(f"{x:.1f}" for x in p["survived_above"]) + ")"
        lines.append(f"| {row['name']} | {pulse} | {walked(st['realistic_noise'])} | "
                     f"{walked(st['mass_x0.9'])} | {walked(st['mass_x1.1'])} |")
    return "\n".join(lines)


def summary(res: dict[str, Any]) -> str:
    """Prose computed from the numbers."""
    rows = res["controllers"]
    orbit = res["orbit"]
    walked = [r["name"] for r in rows.values() if not r["walk"]["fell"]]
    within = [r["name"] for r in rows.values() if not r["walk"]["fell"]
              and abs(r["walk"]["mean_speed_mps"] - orbit["speed_mps"]) <= 0.1 * orbit["speed_mps"]]
    parts = [f"{len(walked)} of {len(rows)} controllers walked the full {res['seconds']:g} s "
             f"({', '.join(walked) or 'none'}); {len(within)} within 10 % of the orbit's speed "
             f"{orbit['speed_mps']:.3f} m/s."]
    eig = {r["name"]: r["poincare"]["eigenvalue"] for r in rows.values()
           if r["poincare"]["eigenvalue"] is not None}
    if eig:
        stable = all(abs(v) < 1 for v in eig.values())
        parts.append("Measured Poincaré eigenvalues: " + ", ".join(f"{k} {v:.2f}" for k, v in eig.items())
                     + f" (data: {orbit['poincare_slope']:.2f}); "
                     + ("all inside the unit circle: the gait is stable for every controller."
                        if stable else "not all inside the unit circle."))
    best = {}
    for r in rows.values():
        for key, p in r["pushes"].items():
            if key not in best or p["value"] > best[key][1]:
                best[key] = (r["name"], p["value"])
    checks = [ok for r in rows.values() for p in r["pushes"].values() for _, ok in p.get("below", [])]
    if checks:
        parts.append(f"Re-checks of the push results at smaller impulses: {sum(checks)} of {len(checks)} "
                     "survived" + ("." if all(checks) else " (the others are marked in the push table)."))
    if best:
        parts.append("Largest push survived: " + "; ".join(
            f"{k.replace('@', ' at ')} phase: {v[0]} ({v[1]:.1f} N·s)" for k, v in best.items()) + ".")
    return " ".join(parts)


def push_checks(res: dict[str, Any]) -> str:
    """The fractions at which the push results were re-checked, as text."""
    fractions = [f"{f:g}" for f in res["push"].get("checks", [])]
    if len(fractions) > 1:
        return ", ".join(fractions[:-1]) + " and " + fractions[-1] + " times its value"
    return f"{fractions[0]} times its value" if fractions else "no fraction"


def section(res: dict[str, Any]) -> str:
    mode = " (quick mode: short runs, coarse bisections)" if res["quick"] else ""
    push = res["push"]
    return "\n\n".join([
        f"## Walking (Biped5Walk-v0){mode}",
        "Generated by `python -m benchmarks.walk` from `walk.json` "
        f"(seed {res['seed']}, {res['machine']['platform']}, wall time {res['wall_time_s']:.0f} s). "
        "Each controller at its defaults through `from_env`; cost of transport = ∫ Σ|τ·q̇| dt / "
        "(m·g·distance). Poincaré eigenvalue: slope of the post-touchdown phase rate's deviation, "
        "step k + 1 against step k, from starts with the velocity scaled by 0.9 … 1.1.",
        table(res),
        f"**Pushes**: largest torso impulse survived (N·s over {push['duration_s'] * 1e3:.0f} ms, "
        f"in step {push['step']}, at a phase of that step; survived = no fall in the "
        f"{push['survive_after_s']:g} s after it and still walking (at least half the orbit's steps in "
        f"that time); bisection, {res['bisection_iterations']} halvings "
        f"of [0, {push['max_Ns']:g}]; a bisection assumes that every smaller impulse is survived too, "
        f"so each result was checked again at {push_checks(res)}: in brackets, the impulses among "
        "those where the robot fell).",
        push_table(res),
        f"**Stress** (each {res['seconds']:g} s): the paper's pulses (period 0.5 s, 10 % duty, all "
        f"five axes): the largest amplitude A such that every amplitude on a "
        f"{res['pulses']['grid_Nm']:.2f} N·m grid up to A was survived; in brackets, amplitudes among "
        f"the next {res['pulses']['lookahead']} grid points past the first failure that were survived "
        "too (survival is not monotone in the amplitude: a bisection would land on either side of "
        "such a gap); realistic sensor noise; the robot's masses and inertias scaled by 0.9 / 1.1 "
        "with the controllers built for the nominal robot.",
        stress_table(res),
        summary(res),
        "![walking](walk.png)",
    ])


def update_report(res: dict[str, Any], path: Path) -> None:
    """Write the section into ``path`` between the walking markers (appended if absent)."""
    write_block(path, 'walking', section(res))


def readme_block(res: dict[str, Any]) -> str:
    return "\n\n".join([
        f"Generated from `docs/results/walk.json` (seed {res['seed']}; `python -m benchmarks.walk "
        "--out docs/results`; details in REPORT.md).",
        "![AFC-CA (left) and PD (right) walking; the pale ghost is the reference pose]"
        "(docs/results/walk_still.png)",
        table(res), push_table(res), stress_table(res), summary(res),
        "Video: `docs/results/walk.mp4` (AFC-CA vs PD, tracking camera, reference ghost).",
    ])


def plot(res: dict[str, Any], traces: dict[str, dict[str, list]], path: Path) -> None:
    """Hip speed and joint torques over the walk, and the push limits by phase."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 10))
    for kind, trace in traces.items():
        if not trace:
            continue
        name = res["controllers"][kind]["name"]
        t = np.array(trace["t"])
        axes[0].plot(t, trace["vx"], lw=0.8, label=name)
        axes[1].plot(t, np.abs(np.array(trace["tau"])).max(axis=1), lw=0.6, label=name)
    axes[0].axhline(res["orbit"]["speed_mps"], color="k", ls="--", lw=0.8, label="orbit's mean speed")
    axes[0].set_ylabel("hip ẋ (m/s)")
    axes[0].legend(fontsize=8)
    axes[1].set_ylabel("max |τ| over joints (N·m)")
    axes[1].set_xlabel("time (s)")
    width = 0.12
    keys = list(next(iter(res["controllers"].values()))["pushes"])
    for k, row in enumerate(res["controllers"].values()):
        values = [row["pushes"][key]["value"] * (1 if key.startswith("forward") else -1) for key in keys]
        axes[2].bar(np.arange(len(keys)) + (k - 1) * width, values, width, label=row["name"])
    axes[2].set_xticks(np.arange(len(keys)), [key.replace("@", "\n") for key in keys], fontsize=8)
    axes[2].set_ylabel("largest push survived (N·s, − = backward)")
    axes[2].axhline(0, color="k", lw=0.5)
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
