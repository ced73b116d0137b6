"""docs/gaits.md and gaits.png from the gait study's JSON (every number read from it)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.gaits import CONTROLLERS, NAMES


def _f(value: Any, digits: int = 3) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def walk_table(res: dict[str, Any]) -> str:
    lines = [
        "| gait | slope (°) | speed (m/s) | controller | measured (m/s) | error | CoT | peak τ (N·m) | "
        "λ mid-step | result |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in res["gaits"]:
        for kind in CONTROLLERS:
            c = row["controllers"][kind]
            result = "walked" if not c["fell"] else f"fell at {c['fell_at_s']:.2f} s ({c['reason']})"
            lines.append(
                f"| {row['file']} | {row['slope_deg']:+.0f} | {row['speed_mps']:.2f} | {NAMES[kind]} | "
                f"{c['mean_speed_mps']:.3f} | {100 * c['speed_error']:+.1f} % | "
                f"{_f(c['cost_of_transport'])} | "
                f"{max(c['peak_torque_nm']):.1f} | {_f(c['poincare_mid_step']['eigenvalue'], 2)} | "
                f"{result} |"
            )
    return "\n".join(lines)


def pd_table(res: dict[str, Any]) -> str:
    """PD's speed error per gait and its measured parts (docs/gaits.md, "Why PD walks fast")."""
    lines = [
        "| gait | PD speed error | step length error | step period error | σ after touchdown, PD / AFC-CA "
        "(kg·m²/s) | σ at mid-step, PD / AFC-CA | CoM ahead of the foot at mid-step, PD / AFC-CA (mm) | "
        "stance-knee error, PD / AFC-CA (mrad) | PD at λ = "
        f"{_bandwidth(res)}/s: speed error (knee error, mrad) | "
        "the knee offset as a static sag: orbit speed error |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in res["gaits"]:
        pd, afc = row["controllers"]["pd"], row["controllers"]["afc"]
        diag = row.get("pd_diagnostic")
        st, sa = pd["steady_steps"], afc["steady_steps"]
        com = (
            f"{1e3 * st['mid_step_com_offset_m']:+.1f} / {1e3 * sa['mid_step_com_offset_m']:+.1f}"
            if st["mid_step_com_offset_m"] is not None and sa["mid_step_com_offset_m"] is not None
            else "–"
        )
        lines.append(
            f"| {row['file']} | {100 * pd['speed_error']:+.1f} % | {_pct(st['length_error'])} | "
            f"{_pct(st['period_error'])} | {_f(st['post_impact_momentum'], 2)} / "
            f"{_f(sa['post_impact_momentum'], 2)} | {_f(st['mid_step_momentum'], 2)} / "
            f"{_f(sa['mid_step_momentum'], 2)} | {com} | {1e3 * pd['stance_knee_error_rad']:+.1f} / "
            f"{1e3 * afc['stance_knee_error_rad']:+.1f} | "
            + ("–" if diag is None else
               f"{100 * diag['speed_error']:+.1f} % ({1e3 * diag['stance_knee_error_rad']:+.1f})"
               + ("" if not diag["fell"] else " (fell)"))
            + f" | {_pct(None if diag is None else diag.get('static_sag_speed_error'))} |"
        )
    return "\n".join(lines)


def _pct_plain(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.0f} %"


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:+.1f} %"


def _bandwidth(res: dict[str, Any]) -> str:
    diag = next((g["pd_diagnostic"] for g in res["gaits"] if g.get("pd_diagnostic")), None)
    return "–" if diag is None else f"{diag['bandwidth']:g}"


def pd_summary(res: dict[str, Any]) -> str:
    rows = res["gaits"]
    errs = np.array([g["controllers"]["pd"]["speed_error"] for g in rows])
    periods = np.array([g["controllers"]["pd"]["steady_steps"]["period_error"] for g in rows], dtype=float)
    lengths = np.array([g["controllers"]["pd"]["steady_steps"]["length_error"] for g in rows], dtype=float)
    knees = np.array([g["controllers"]["pd"]["stance_knee_error_rad"] for g in rows])
    diags = [g["pd_diagnostic"] for g in rows if g.get("pd_diagnostic")]
    text = (
        f"Over the {len(rows)} gaits PD walks {100 * errs.min():+.1f} … {100 * errs.max():+.1f} % off the "
        f"gait's speed ({int(np.sum(np.abs(errs) <= 0.10))} within 10 %). Its steady steps are "
        f"{100 * np.nanmin(lengths):+.1f} … {100 * np.nanmax(lengths):+.1f} % off the orbit's length but "
        f"{100 * np.nanmin(periods):+.1f} … {100 * np.nanmax(periods):+.1f} % off its period; its stance "
        f"knee is {1e3 * np.abs(knees).min():.1f} … {1e3 * np.abs(knees).max():.1f} mrad more bent than "
        "the reference on average."
    )
    if diags:
        d = np.array([x["speed_error"] for x in diags])
        fell = sum(x["fell"] for x in diags)
        text += (
            f" The same law at λ = {diags[0]['bandwidth']:g}/s (Kp four times larger) walks "
            f"{100 * d.min():+.1f} … {100 * d.max():+.1f} % off ({int(np.sum(np.abs(d) <= 0.10))} of "
            f"{len(d)} within 10 %, {int(np.sum(np.abs(d) <= 0.05))} within 5 %"
            + (f", {fell} fell" if fell else "")
            + ")."
        )
    return text


def summary_counts(res: dict[str, Any]) -> str:
    lines = []
    for kind in CONTROLLERS:
        rows = [g["controllers"][kind] for g in res["gaits"]]
        walked = [c for c in rows if not c["fell"]]
        within10 = [c for c in walked if abs(c["speed_error"]) <= 0.10]
        within5 = [c for c in walked if abs(c["speed_error"]) <= 0.05]
        lines.append(
            f"- **{NAMES[kind]}**: {len(walked)} of {len(rows)} gaits walked for {res['seconds']:g} s; "
            f"{len(within10)} within 10 % of the gait's speed, {len(within5)} within 5 %."
        )
    return "\n".join(lines)


def optimizer_table(res: dict[str, Any]) -> str:
    lines = [
        "| file | speed (m/s) | slope (°) | seeded from | iterations | IPOPT (s) | cost J (N²·m·s) | "
        "step (m) | period (s) | orbit speed (m/s) | λ (zero dynamics) | CoT | peak τ (N·m) | "
        "peak q̇ (rad/s) | max \\|Ft/Fn\\| |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in res["optimizer"]["files"]:
        lines.append(
            f"| {r['file']} | {r['speed_mps']:.2f} | {r['slope_deg']:+.0f} | {r['seed']} | "
            f"{r['iterations']} | "
            f"{r['solve_time_s']:.1f} | {r['cost']:.1f} | {r['step_length_m']:.3f} | "
            f"{r['step_duration_s']:.3f} | {r['orbit_speed_mps']:.4f} | {r['poincare_slope']:.3f} | "
            f"{r['cost_of_transport']:.3f} | {r['peak_torque_nm']:.1f} | {r['peak_joint_speed_radps']:.2f} | "
            f"{r['max_friction_ratio']:.3f} |"
        )
    return "\n".join(lines)


def solve_time_summary(res: dict[str, Any]) -> str:
    rows = res["optimizer"]["files"]
    seeded = [r for r in rows if "gait_v" in r["seed"]]
    times = np.array([r["solve_time_s"] for r in seeded]) if seeded else np.array([np.nan])
    text = (
        f"From a library neighbour ({len(seeded)} solves): IPOPT median {np.median(times):.1f} s, "
        f"max {np.max(times):.1f} s; from the shipped FROST gait (the first, 0.75 m/s): "
        + ", ".join(f"{r['solve_time_s']:.1f} s" for r in rows if "gait_v" not in r["seed"])
        + "."
    )
    fresh = res["optimizer"].get("fresh_solves")
    if fresh:
        text += "\n\nFresh solves by the CLI's path (model build, NLP build, IPOPT, exact orbit):\n\n"
        text += "| speed (m/s) | seeded from | iterations | IPOPT (s) | total (s) | orbit speed (m/s) |\n"
        text += "|---|---|---|---|---|---|\n"
        for r in fresh:
            if r["ok"]:
                text += (
                    f"| {r['speed_mps']:.2f} | {r['seed']} | {r['iterations']} | {r['ipopt_s']:.1f} | "
                    f"{r['total_s']:.1f} | {r['orbit_speed_mps']:.4f} |\n"
                )
            else:
                text += (
                    f"| {r['speed_mps']:.2f} | {r['seed']} | – | – | {r['total_s']:.1f} | {r['error']} |\n"
                )
    return text


def change_table(res: dict[str, Any]) -> str:
    sc = res["speed_change"]
    lines = [
        "| controller | change | steps after it | mean \\|error\\| per step (m/s) | "
        "mean of the last 5 (m/s) | "
        "steps to settle (±5 %) | result |",
        "|---|---|---|---|---|---|---|",
    ]
    for kind in CONTROLLERS:
        c = sc["controllers"][kind]
        result = "walked" if not c["fell"] else f"fell at {c['fell_at_s']:.2f} s ({c['reason']})"
        previous = sc["plan"][0][1]
        for ch in c["changes"]:
            lines.append(
                f"| {NAMES[kind]} | {previous:g} → {ch['target_mps']:g} m/s at {ch['change_at_s']:g} s | "
                f"{ch['steps']} | {_f(ch['mean_error_mps'])} | {_f(ch['mean_error_last5_mps'])} | "
                f"{ch['steps_to_settle'] if ch['steps_to_settle'] is not None else 'not settled'} | "
                f"{result} |"
            )
            previous = ch["target_mps"]
    return "\n".join(lines)


def stop_text(res: dict[str, Any]) -> str:
    """The stop step and each controller's stop (docs/gaits.md, "Stop")."""
    stop = res.get("stop")
    if not stop or "controllers" not in stop:
        return "(not measured in this run)"
    t, o, step = stop["transition"], stop["optimizer"], stop["step"]
    text = (
        f"The stop step (`assets/gaits/{stop['file']}`, from {t['from']}): {step['length_m']:.3f} m in "
        f"{step['duration_s']:.3f} s, the feet {t['stance_m']:.3f} m apart at its end, the centre of mass "
        f"{t['com_ahead_of_rear_m']:.3f} m ahead of the rear foot; landing with the pose held, "
        f"{t['landing_energy_J']:.2f} J of kinetic energy against the {t['vault_energy_J']:.2f} J it "
        f"would take to vault the front foot. IPOPT: {o['iterations']} iterations, "
        f"{o['solve_time_s']:.1f} s (cost {o['cost']:.1f} N²·m²·s, from the gait itself).\n\n"
        f"`speed_command` {stop['plan'][0][1]:g} m/s, then 0 at {stop['plan'][1][0]:g} s; "
        f"{stop['seconds']:g} s; the last 2 s:\n\n"
        "| controller | stop step begins (s) | hip travel (mm) | max \\|q̇\\| (m/s, rad/s) | "
        "both feet's switches closed | at rest (\\|q̇\\| < "
        f"{stop['rest_speed']:g} over the last 0.5 s) | result |\n|---|---|---|---|---|---|---|\n"
    )
    for kind in CONTROLLERS:
        c = stop["controllers"][kind]
        result = "stood" if not c["fell"] else f"fell at {c['fell_at_s']:.2f} s ({c['reason']})"
        travel = "–" if c["hip_travel_last_2s_m"] is None else f"{1e3 * c['hip_travel_last_2s_m']:.1f}"
        text += (
            f"| {NAMES[kind]} | {_f(c['stop_step_begins_s'], 2)} | {travel} | "
            f"{_f(c['max_qvel_last_2s'], 4)} | "
            f"{_pct_plain(c['double_support_last_2s'])} of the time | {'yes' if c['at_rest'] else 'no'} | "
            f"{result} |\n"
        )
    return text


def anchor_text(res: dict[str, Any]) -> str:
    a = res["optimizer"].get("anchor")
    new = next(
        (r for r in res["optimizer"]["files"] if r["speed_mps"] == 0.75 and r["slope_deg"] == 0.0), None
    )
    if a is None or new is None:
        return "(not measured: CasADi was not installed when the study ran)"
    fs, fo = a["frost_stored"], a["frost_orbit_full_dynamics"]
    walked = next(g for g in res["gaits"] if g["file"] == new["file"])["controllers"]["afc"]
    return (
        "| | FROST (stored, no Coriolis) | FROST's constraints under full dynamics | "
        "this optimizer, 0.75 m/s |\n"
        "|---|---|---|---|\n"
        f"| speed (m/s) | {fs['speed_mps']:.3f} | {fo['speed_mps']:.4f} | {new['orbit_speed_mps']:.4f} |\n"
        f"| step length (m) | {fs['step_length_m']:.4f} | {fo['length_m']:.4f} | "
        f"{new['step_length_m']:.4f} |\n"
        f"| step period (s) | {fs['step_duration_s']:.4f} | {fo['duration_s']:.4f} | "
        f"{new['step_duration_s']:.4f} |\n"
        f"| cost J = ∫Στ² dt / L (N²·m·s) | – | {fo['cost_J_per_m']:.1f} | {new['cost']:.1f} |\n"
        f"| cost of transport (orbit) | – | {fo['cost_of_transport']:.3f} | "
        f"{new['cost_of_transport']:.3f} |\n"
        f"| peak τ (N·m) | {max(fs['peak_torque_nm']):.1f} | {max(fo['peak_abs_tau_Nm']):.1f} | "
        f"{new['peak_torque_nm']:.1f} |\n"
        f"| Poincaré eigenvalue (zero dynamics) | – | {fo['poincare_slope']:.3f} | "
        f"{new['poincare_slope']:.3f} |\n"
        f"| max \\|Ft/Fn\\| in stance | – | {fo['max_friction_ratio']:.3f} | "
        f"{new['max_friction_ratio']:.3f} |\n\n"
        f"AFC-CA walks the new 0.75 m/s gait for {res['seconds']:g} s at {walked['mean_speed_mps']:.3f} m/s "
        f"({100 * walked['speed_error']:+.1f} % of its speed)."
    )


def probe_text(res: dict[str, Any]) -> str:
    probe = res["optimizer"].get("probe")
    if not probe:
        return "(not probed in this run)"
    lines = [
        "| direction | speed (m/s) | result | torque / limit | joint speed / limit | "
        "stance friction / cone | "
        "impact friction / cone |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in ("slow", "fast"):
        for r in probe[name]:
            if r["ok"]:
                b = r["binding"]
                lines.append(
                    f"| {name} | {r['speed_mps']:.2f} | "
                    f"gait (cost {r['cost']:.0f}, λ {r['poincare_slope']:.2f}) | "
                    f"{b['torque']:.2f} | {b['joint speed']:.2f} | {b['friction (stance)']:.2f} | "
                    f"{b['friction (impact)']:.2f} |"
                )
            else:
                lines.append(f"| {name} | {r['speed_mps']:.2f} | no gait: {r['error']} | | | | |")
    return "\n".join(lines)


def plot(res: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
    flat = [g for g in res["gaits"] if g["slope_deg"] == 0.0]
    speeds = [g["speed_mps"] for g in flat]
    ax1.plot(speeds, speeds, "k--", lw=1, label="gait speed")
    for kind, marker in zip(CONTROLLERS, ("o", "s", "^"), strict=True):
        ok = [
            (g["speed_mps"], g["controllers"][kind]["mean_speed_mps"])
            for g in flat
            if not g["controllers"][kind]["fell"]
        ]
        bad = [g["speed_mps"] for g in flat if g["controllers"][kind]["fell"]]
        if ok:
            ax1.plot(*zip(*ok, strict=True), marker, ms=5, label=NAMES[kind])
        if bad:
            ax1.plot(bad, [0.02] * len(bad), "x", color="r")
    ax1.set(
        xlabel="library gait speed (m/s)",
        ylabel="measured mean speed (m/s)",
        title=f"flat-ground library, {res['seconds']:g} s walks (x: fell)",
    )
    ax1.legend()
    sc = res["speed_change"]
    for kind in CONTROLLERS:
        steps = sc["controllers"][kind]["steps"]
        ax2.plot([s["t"] for s in steps], [s["speed"] for s in steps], ".-", label=NAMES[kind])
    first = sc["controllers"][CONTROLLERS[0]]["steps"]
    ax2.step(
        [s["t"] for s in first],
        [s["command"] for s in first],
        where="post",
        color="0.5",
        lw=1,
        label="gait in effect",
    )
    plan = sc["plan"]
    end = max(s["t"] for s in first) if first else plan[-1][0]
    ax2.step(
        [p[0] for p in plan] + [end],
        [p[1] for p in plan] + [plan[-1][1]],
        "k--",
        where="post",
        lw=1,
        label="command",
    )
    ax2.set(xlabel="t (s)", ylabel="step speed, length / period (m/s)", title="speed changes while walking")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_doc(res: dict[str, Any], path: Path) -> None:
    template = (Path(__file__).with_name("gaits_template.md")).read_text(encoding="utf-8")
    v = res["versions"]
    fields = {
        "WALK_TABLE": walk_table(res),
        "WALK_SUMMARY": summary_counts(res),
        "PD_SUMMARY": pd_summary(res),
        "PD_TABLE": pd_table(res),
        "OPTIMIZER_TABLE": optimizer_table(res),
        "SOLVE_TIMES": solve_time_summary(res),
        "CHANGE_TABLE": change_table(res),
        "STOP": stop_text(res),
        "ANCHOR": anchor_text(res),
        "PROBE": probe_text(res),
        "PROVENANCE": (
            f"Generated by `python -m benchmarks.gaits` (seed {res['seed']}, {res['seconds']:g} s walks, "
            f"{res['elapsed_s']:.0f} s) on {res['machine']['platform']}, {res['machine']['cpu_count']} CPUs; "
            f"Python {v['python']}, MuJoCo {v['mujoco']}, Gymnasium {v['gymnasium']}, NumPy {v['numpy']}"
            + (f", CasADi {v['casadi']}" if v.get("casadi") else "")
            + "."
        ),
    }
    text = template
    for key, value in fields.items():
        text = text.replace("{{" + key + "}}", value)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
