"""The stepping study's figure and ``docs/stepping.md``, both generated from ``stepping.json``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

__all__ = ["plot", "write_markdown", "summary", "readme_block"]

MARK = {"walked": "w", "stalled": "s", "fell": "f"}


def _columns(res: dict[str, Any]) -> list[str]:
    phases = res["push"]["phases"]
    return [f"{d}@{p:g}" for d in ("forward", "backward") for p in phases]


def _cell(env: dict[str, Any]) -> str:
    above = env["survived_above"]
    return f"{env['value']:g}" + (f" (also {', '.join(f'{a:g}' for a in above)})" if above else "")


def summary(res: dict[str, Any]) -> dict[str, Any]:
    """Numbers the report's paragraphs state: per column the gain from stepping and from AFC-CA's
    estimate, the goal check, and what the first failures with the layer looked like."""
    ctrls = res["controllers"]
    cols = _columns(res)
    out: dict[str, Any] = {"stepping_gain": {}, "estimate_gain": {}, "goal": {}, "failures": {}}
    for kind, entry in ctrls.items():
        if "fp" not in entry:
            continue
        fp, plain = entry["fp"]["pushes"], entry["plain"]["pushes"]
        out["stepping_gain"][kind] = {c: fp[c]["value"] - plain[c]["value"] for c in cols}
    if "afc" in ctrls and "pd" in ctrls:
        out["estimate_gain"] = {c: ctrls["afc"]["plain"]["pushes"][c]["value"]
                                - ctrls["pd"]["plain"]["pushes"][c]["value"] for c in cols}
    if "afc" in ctrls and "fp" in ctrls["afc"]:
        afc = ctrls["afc"]
        for c in cols:
            value = afc["fp"]["pushes"][c]["value"]
            if c.startswith("forward"):
                best = res["best_joint_level_forward"].get(c.split("@")[1])
                if best is not None:
                    target = 2 * best["value"]
                    out["goal"][c] = {"value": value, "target": target, "met": value >= target,
                                      "best": best["value"], "best_controller": best["controller"]}
            else:
                base = afc["plain"]["pushes"][c]["value"]
                out["goal"][c] = {"value": value, "target": base, "met": value >= base}
    for direction in ("forward", "backward"):
        lift = tds = total = 0
        for entry in ctrls.values():
            for c in cols:
                if "fp" not in entry:
                    continue
                env = entry["fp"]["pushes"][c]
                first = next((x for x in env["cells"] if x["impulse_Ns"] == env["first_failure"]), None)
                if first is None or not c.startswith(direction):
                    continue
                total += 1
                lift += bool(first["liftoff_in_push"])
                tds += first["touchdowns_after_push"] == 0
        out["failures"][direction] = {"first_failures": total, "liftoff_in_push": lift,
                                      "no_touchdown_before_end": tds}
    return out


def plot(res: dict[str, Any], path: Path) -> None:
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ctrls = res["controllers"]
    phases = res["push"]["phases"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=False)
    width = 0.8 / max(len(ctrls), 1)
    for ax, direction in zip(axes, ("forward", "backward"), strict=True):
        for i, entry in enumerate(ctrls.values()):
            x = np.arange(len(phases)) + (i - (len(ctrls) - 1) / 2) * width
            plain = [entry["plain"]["pushes"][f"{direction}@{p:g}"]["value"] for p in phases]
            if "fp" in entry:
                layered = [entry["fp"]["pushes"][f"{direction}@{p:g}"]["value"] for p in phases]
            else:  # not measured with the layer: an empty bar at the joint-level value
                layered = plain
            label = entry["name"] + ("" if "fp" in entry else " (alone)")
            bars = ax.bar(x, layered, width * 0.9, label=label, alpha=0.85 if "fp" in entry else 0.25)
            ax.scatter(x, plain, marker="_", s=120, color="k", zorder=3)
            del bars
        if direction == "forward":
            best = [2 * res["best_joint_level_forward"][f"{p:g}"]["value"] for p in phases]
            ax.plot(np.arange(len(phases)), best, "r:", marker="x", label="goal (2× best joint-level)")
        ax.set_xticks(np.arange(len(phases)), [f"phase {p:g}" for p in phases])
        ax.set_ylabel("largest survived impulse (N·s)")
        ax.set_title(f"{direction} pushes, step {res['push']['step']}: bars with foot placement, — without")
    axes[0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


METHOD = (
    "`controllers/foot_placement.py` (`FootPlacement.from_env(env, inner=kind)`) wraps a "
    "joint-level controller. At every control step it computes, from the encoders only (θ, θ̇; "
    "the stance foot as the pivot; the privileged `base_velocity` is not read), the angular "
    "momentum L about the stance foot and the CoM; predicts L at the end of the step with the "
    "ALIP (L̇ = m·g·x_c, ẋ_c = L/(m·H), so L² − m²gH·x_c² is conserved up to the constraint's "
    "end pose); chooses the step length whose next step ends with the gait's L (one-step "
    "deadbeat, the touchdown's m·D·ż_c⁻ included, referenced to the orbit, dead band, limits, "
    "reach, low-pass); and shifts the last three Bezier coefficients of the swing hip and knee "
    "to land the foot there, recomputing θ̄, θ̇̄, θ̈̄ with the env's own R·f before the inner "
    "controller sees them. Then it keeps the stance foot on the floor: from the published model "
    "(the pivot's dynamics, the floor's force affine in the action) and the last step's residual "
    "against the measured `ground_force`, it predicts the floor's force of the inner action and, "
    "where it would leave F_z ≥ normal_force·m·g or |F_x| ≤ friction·F_z, moves the action by the "
    "least torque-limit-weighted change onto those constraints (the ground-reaction-aware "
    "saturation).")


def _marks(entry: dict[str, Any], column: str) -> list[str]:
    return ["".join(MARK[x["outcome"]] for x in entry[k]["pushes"][column]["cells"]) if k in entry else "—"
            for k in ("plain", "fp")]


def write_markdown(res: dict[str, Any], path: Path, figure: Path) -> None:
    ctrls = res["controllers"]
    cols = _columns(res)
    s = summary(res)
    push = res["push"]
    phases = ", ".join(f"{p:g}" for p in push["phases"])
    lines = ["# Push recovery by stepping: ALIP foot placement around every joint-level controller", "",
             "<!-- generated by `python -m benchmarks.stepping` from docs/results/stepping.json -->", "",
             "## Method", "", METHOD, "",
             f"Pushes: `TorsoImpulse` of {push['duration_s'] * 1000:g} ms in step {push['step']}, "
             f"forward and backward at phases {phases}, a grid scan from below on {push['grid_Ns']:g} N·s "
             f"up to {push['max_Ns']:g} N·s ({push['lookahead']} grid point(s) past the first failure). "
             f"Walked: upright with a touchdown within {push['stall_s']:g} s, for "
             f"{push['survive_after_s']:g} s after the push; stalled: no touchdown for "
             f"{push['stall_s']:g} s but upright; fell. Seed {res['seed']}; "
             f"{res['machine'].get('platform', '')}; "
             + (f"assembled from a cache of {res['cache']['units']} unit results written over "
                f"{res['cache']['span_s']:.0f} s by several processes on a shared machine"
                if res.get("cache") else f"wall time {res['wall_time_s']:.0f} s") + ".", "",
             "## Envelopes (N·s): without → with foot placement", "",
             "| controller | " + " | ".join(cols) + " | speed (m/s) |",
             "|---|" + "---|" * (len(cols) + 1)]
    for entry in ctrls.values():
        row = [f"{_cell(entry['plain']['pushes'][c])} → "
               + (_cell(entry["fp"]["pushes"][c]) if "fp" in entry else "—") for c in cols]
        speeds = [entry[k]["walk"]["speed_mps"] if k in entry else "—" for k in ("plain", "fp")]
        speed = " → ".join(v if isinstance(v, str) else "fell" if v is None else f"{v:.3f}" for v in speeds)
        lines.append(f"| {entry['name']} | " + " | ".join(row) + f" | {speed} |")
    lines += ["", f"![envelopes]({os.path.relpath(figure, path.parent)})", "",
              "Cells per grid impulse (w walked, s stalled, f fell; without / with the layer):", ""]
    for entry in ctrls.values():
        for c in cols:
            plain, layered = _marks(entry, c)
            lines.append(f"- {entry['name']} {c}: `{plain}` / `{layered}`")
    lines += ["", "## Where stepping helps, where joint-level rejection helps", "", _paragraph(res, s), ""]
    if s["goal"]:
        lines += ["Goal (AFC-CA with foot placement ≥ 2× today's best joint-level forward envelope, "
                  "no shrink backward):", ""]
        lines += [f"- {c}: {g['value']:g} N·s against {g['target']:g}"
                  + (f" (2 × {NAMES_BY_KIND.get(g['best_controller'], g['best_controller'])}'s "
                     f"{g['best']:g} alone)" if "best" in g else " (AFC-CA alone)")
                  + f": {'met' if g['met'] else 'not met'}" for c, g in s["goal"].items()]
        lines.append("")
    for variant in res.get("variants", []):
        name = NAMES_BY_KIND.get(variant["kind"], variant["kind"])
        params = ", ".join(f"{k} = {v:g}" for k, v in variant["layer"].items())
        goal = s["goal"]
        lines += [f"**{name} with the layer at {params}** (the other parameters at their defaults; push "
                  "envelopes only):", "",
                  "| column | default layer | " + params + " | goal |", "|---|---|---|---|"]
        for c in cols:
            if c not in variant["pushes"]:
                continue
            value = variant["pushes"][c]["value"]
            target = goal.get(c, {}).get("target")
            met = "" if target is None else (f"≥ {target:g}: " + ("met" if value >= target else "not met"))
            entry = ctrls[variant["kind"]]
            default = _cell(entry["fp"]["pushes"][c]) if "fp" in entry else "—"
            lines.append(f"| {c} | {default} | {_cell(variant['pushes'][c])} | {met} |")
        lines.append("")
    if "limits" in res:
        lines += ["## The limits of a forward push", "", _limits_text(res), ""]
    if res.get("anatomy"):
        an = res["anatomy"]
        who = NAMES_BY_KIND.get(an["kind"], an["kind"])
        lines += [f"Anatomy ({who}, 20 ms pushes at phase {an['phase']:g}, "
                  f"the {an['window_s'] * 1000:g} ms from the push's start; outcome 1 s after it):", "",
                  "| N·s | response | switch opened | least F_z (N) | largest \\|F_x\\|/F_z | "
                  "torque limit reached (ms) | outcome |", "|---|---|---|---|---|---|---|"]
        for r in an["runs"]:
            sat = "—" if r["saturated_ms"] is None else f"{r['saturated_ms']:g}"
            lines.append(f"| {r['impulse_Ns']:g} | {r['response']} | {'yes' if r['liftoff'] else 'no'} | "
                         f"{r['least_normal_N']:.0f} | {r['largest_friction_ratio']:.2f} | {sat} | "
                         f"{r['outcome']} |")
        lines.append("")
    if res.get("long_pushes"):
        lp = res["long_pushes"]
        name = NAMES_BY_KIND.get(lp["kind"], lp["kind"])
        fwd = [c for c in cols if c.startswith("forward")]
        ctrl = ctrls[lp["kind"]]
        lines += ["**The push's duration** (the same impulse over 20 ms and over "
                  f"{lp['duration_s'] * 1000:g} ms; {name}, forward, N·s):", "",
                  "| duration | " + " | ".join(f"{c} alone → with the layer" for c in fwd) + " |",
                  "|---|" + "---|" * len(fwd),
                  f"| {push['duration_s'] * 1000:g} ms | " + " | ".join(
                      f"{ctrl['plain']['pushes'][c]['value']:g} → {ctrl['fp']['pushes'][c]['value']:g}"
                      for c in fwd) + " |",
                  f"| {lp['duration_s'] * 1000:g} ms | " + " | ".join(
                      f"{lp['plain'][c]['value']:g} → {lp['fp'][c]['value']:g}" for c in fwd) + " |", ""]
    lines += ["## Terrain", "", *_terrain_lines(res), ""]
    path.write_text("\n".join(lines))


NAMES_BY_KIND = {"pd": "PD", "afc": "AFC-CA", "ct": "CT", "smc": "SMC", "dob": "DOB", "adrc": "ADRC",
                 "tdc": "TDC"}
TERRAIN_LABELS = {"uphill_deg": ("uphill (°)", 1.0), "downhill_deg": ("downhill (°)", 1.0),
                  "step_down_m": ("step down (cm)", 100.0), "step_up_m": ("step up (cm)", 100.0),
                  "rough_m": ("rough, peak to peak (cm)", 100.0)}


def _limits_text(res: dict[str, Any]) -> str:
    """The paragraph on the foot-keeping and reach limits, every number from the JSON."""
    lim = res["limits"]
    rows = lim["phases"]
    keep = "; ".join(f"phase {p}: " + ", ".join(
        (f"> {v:g}" if v >= 400 else f"{v:.0f}") + f" N·s over {d}" for d, v in r["keep_Ns"].items())
        for p, r in rows.items())
    reach = ", ".join(f"{r['reach_Ns']:.1f} N·s at phase {p}" for p, r in rows.items())
    lift = ", ".join(f"{r['hip_speed_mps']:.2f} m/s at phase {p} ({r['lift_impulse_Ns']:.0f} N·s to "
                     f"reach √(g·l))" for p, r in rows.items())
    an = res.get("anatomy")
    inner = [r for r in an["runs"] if r["response"] == "inner"] if an else []
    first_lift = next((r for r in inner if r["liftoff"]), None)
    runs = an["runs"] if an else []
    layer_kept = [r["impulse_Ns"] for r in runs if r["response"] == "layer" and not r["liftoff"]]
    zero_kept = [r["impulse_Ns"] for r in runs if r["response"] == "zero" and not r["liftoff"]]
    cause = ""
    if first_lift is not None:
        cause = (f" In the anatomy below, AFC-CA alone first opens the stance foot's contact switch at "
                 f"{first_lift['impulse_Ns']:g} N·s: an action reaches the torque limit "
                 f"{first_lift['saturated_ms']:g} ms after the push starts and |F_x|/F_z reaches "
                 f"{first_lift['largest_friction_ratio']:.2f} (the floor's μ is {lim['friction']:g}), so the "
                 "foot slips and unloads: the inner controller's answer to the torso's pitch, not the push, "
                 "takes the pivot away. With zero torque on every joint the foot stays on the floor at "
                 + (", ".join(f"{j:g}" for j in zero_kept) or "none") + " N·s (the robot then collapses: "
                 "that response keeps the foot but not the walk); with the layer at "
                 + (", ".join(f"{j:g}" for j in layer_kept) or "none") + " N·s.")
    layered_runs = [r for r in runs if r["response"] == "layer"]
    slide = ""
    if layered_runs:
        slide = (f" With the layer the least F_z over those pushes is "
                 f"{min(r['least_normal_N'] for r in layered_runs):.0f} N, while |F_x|/F_z still touches "
                 f"{max(r['largest_friction_ratio'] for r in layered_runs):.2f} (the prediction is one step "
                 "late and the motors' current loop lags: the foot can slide briefly, but stays loaded).")
    text = (
        "From the published model alone (`benchmarks/stepping/limits.py`, at the undisturbed walk's state "
        "where each push begins): the floor's force on the pivot foot, F = m·(ẍ_c, g + z̈_c) − F_push, "
        "is affine in the action and the push force. **Foot-keeping limit** (some action within the "
        f"{lim['torque_limit_Nm'][0]:g} N·m limits keeps F_z ≥ 0 and |F_x| ≤ μF_z, μ = {lim['friction']:g}, "
        f"at the push's first instant): {keep}: far above every push measured here; the limit is on the "
        "push's force J/T, so it grows with the push's duration." + cause + slide + " The layer's "
        "ground-reaction-aware saturation (step 5 of `controllers/foot_placement.py`: the inner action "
        f"projected onto F_z ≥ {res['layer_params']['normal_force']:g}·m·g and "
        f"|F_x| ≤ {res['layer_params']['friction']:g}·F_z "
        "with the model's one-step prediction, corrected by the last step's measured `ground_force`) "
        "is what keeps it. **One-step reach** (the ALIP deadbeat step of L + J·z_torso against the swing "
        f"leg's reach of {next(iter(rows.values()))['step_limit_m']:.3f} m): {reach}; past it one step "
        "cannot absorb the push and the recovery takes several steps. **Centripetal lift** (v_hip² > g·l, "
        f"√(g·l) = {lim['sqrt_gl_mps']:.2f} m/s for l = {lim['leg_m']:g} m): the hip moves at {lift}.")
    return text


def _terrain_lines(res: dict[str, Any]) -> list[str]:
    t = res.get("terrain")
    if not isinstance(t, dict) or not t.get("run"):
        return ["not measured (`--no-terrain`)."]
    ctrls = res["controllers"]
    lines = [f"**Unexpected {100 * t['step_down_m']:g} cm step-down** at x = {t['step_at_m']:g} m, "
             f"{t['step_down_seconds']:g} s from reset (outcome; distance walked):", "",
             "| controller | alone | with foot placement |", "|---|---|---|"]
    for entry in ctrls.values():
        cells = [f"{entry[k]['step_down']['outcome']} ({entry[k]['step_down']['distance_m']:.2f} m)"
                 if k in entry else "not measured" for k in ("plain", "fp")]
        lines.append(f"| {entry['name']} | " + " | ".join(cells) + " |")
    rows = [e for e in ctrls.values() if "terrain" in e["plain"]]
    if rows:
        keys = [s["key"] for s in t["scans"]]
        lines += ["", f"**Terrain envelopes** (grid scans from below, {t['seconds']:g} s a run, steps "
                  f"{t['step_down_seconds']:g} s; rough: {t['rough_seeds']} seeds that must all walk, "
                  f"wavelength {t['rough_wavelength_m']:g} m): alone → with foot placement", "",
                  "| controller | " + " | ".join(TERRAIN_LABELS[k][0] for k in keys) + " |",
                  "|---|" + "---|" * len(keys)]
        for e in rows:
            cells = []
            for k in keys:
                scale = TERRAIN_LABELS[k][1]
                cells.append(" → ".join(f"{e[v]['terrain'][k]['value'] * scale:g}" for v in ("plain", "fp")))
            lines.append(f"| {e['name']} | " + " | ".join(cells) + " |")
    return lines


def readme_block(res: dict[str, Any]) -> str:
    """The README's stepping lines: where stepping helps, where AFC-CA's estimate helps."""
    s = summary(res)
    ctrls = res["controllers"]
    cols = _columns(res)
    afc = ctrls.get("afc")
    parts = [f"Generated from `docs/results/stepping.json` ({res['push']['duration_s'] * 1000:g} ms torso "
             f"pushes in step {res['push']['step']}, largest survived N·s on a "
             f"{res['push']['grid_Ns']:g} N·s grid; "
             "[docs/stepping.md](docs/stepping.md)). "]
    if afc is not None and "fp" in afc:
        parts.append("AFC-CA alone → with the ALIP foot-placement layer: " + ", ".join(
            f"{c} {afc['plain']['pushes'][c]['value']:g} → {afc['fp']['pushes'][c]['value']:g}" for c in cols)
            + ". ")
    if s["goal"]:
        fwd = [(c, g) for c, g in s["goal"].items() if c.startswith("forward")]
        met = all(g["met"] for _, g in fwd)
        parts.append(("Goal met" if met else "Goal not met")
                     + " (≥ 2× the best joint-level controller forward: "
                     + ", ".join(f"{c} {g['value']:g} vs {g['target']:g}" for c, g in fwd) + "). ")
    for variant in res.get("variants", []):
        params = ", ".join(f"{k} = {v:g}" for k, v in variant["layer"].items())
        rows = [(c, g["target"], variant["pushes"][c]["value"]) for c, g in s["goal"].items()
                if c in variant["pushes"]]
        met = all(v >= t for _, t, v in rows)
        what = {"deadband": " (no stepping: the saturation alone)",
                "normal_force": " (no saturation: the stepping alone)"}
        note = "".join(w for k, w in what.items() if k in variant["layer"])
        parts.append(f"With the layer at {params}{note}: " + ", ".join(f"{c} {v:g}" for c, _, v in rows)
                     + (" (the goal met in these columns). " if met
                        else " (the goal not met in all of these). "))
    gains = s["stepping_gain"]
    helped = sum(1 for row in gains.values() for g in row.values() if g > 0)
    hurt = sum(1 for row in gains.values() for g in row.values() if g < 0)
    total = sum(len(row) for row in gains.values())
    parts.append(f"The default layer (stepping and saturation) raises the envelope in {helped} of {total} "
                 f"controller × column cells measured with it and lowers it in {hurt}. ")
    if s["estimate_gain"]:
        parts.append("Joint-level rejection (AFC-CA's estimate: AFC-CA against PD, both alone) changes it by "
                     + ", ".join(f"{c} {g:+g}" for c, g in s["estimate_gain"].items()) + " N·s")
        if "fp" in ctrls.get("pd", {}) and afc is not None and "fp" in afc:
            parts.append("; with the layer around both: " + ", ".join(
                f"{c} {afc['fp']['pushes'][c]['value'] - ctrls['pd']['fp']['pushes'][c]['value']:+g}"
                for c in cols) + " N·s")
        parts.append(". ")
    t = res.get("terrain")
    if isinstance(t, dict) and t.get("run"):
        walked = [e["name"] for e in ctrls.values() if e["plain"]["step_down"]["outcome"] == "walked"]
        layered = [e for e in ctrls.values() if "fp" in e]
        walked_fp = [e["name"] for e in layered if e["fp"]["step_down"]["outcome"] == "walked"]
        parts.append(f"A {100 * t['step_down_m']:g} cm unexpected step-down is walked by "
                     f"{len(walked)} of {len(ctrls)} controllers alone, and with the layer by "
                     f"{len(walked_fp)} of the "
                     f"{len(layered)} measured with it ({', '.join(e['name'] for e in layered)}).")
    return "".join(parts)


def _paragraph(res: dict[str, Any], s: dict[str, Any]) -> str:
    """The paragraph on stepping against AFC-CA's estimate, every number from ``s``."""
    ctrls = res["controllers"]
    gains = s["stepping_gain"]
    helped = [(ctrls[k]["name"], c, g) for k, row in gains.items() for c, g in row.items() if g > 0]
    hurt = [(ctrls[k]["name"], c, g) for k, row in gains.items() for c, g in row.items() if g < 0]
    n_cells = sum(len(row) for row in gains.values())

    def listed(items: list) -> str:
        return ", ".join(f"{n} {c} {g:+g} N·s" for n, c, g in items) or "none"

    text = (f"The layer (stepping and the saturation, at its defaults) raised the envelope in {len(helped)} "
            f"of {n_cells} controller × column cells measured with it ({listed(helped)}) and lowered it in "
            f"{len(hurt)} ({listed(hurt)}); the others are unchanged. ")
    parts = {next(iter(v["layer"])): v for v in res.get("variants", []) if len(v["layer"]) == 1}
    afc = ctrls.get("afc", {})
    if "deadband" in parts and "normal_force" in parts and "fp" in afc:
        fwd = [c for c in parts["deadband"]["pushes"] if c.startswith("forward")]
        text += ("Its two parts, AFC-CA, forward (alone / stepping alone / saturation alone / both): "
                 + ", ".join(f"{c} {afc['plain']['pushes'][c]['value']:g} / "
                             f"{parts['normal_force']['pushes'][c]['value']:g} / "
                             f"{parts['deadband']['pushes'][c]['value']:g} / "
                             f"{afc['fp']['pushes'][c]['value']:g}" for c in fwd)
                 + " N·s: stepping alone cannot act while the inner controller's torques lift the stance "
                   "foot; once the saturation keeps the foot, the moved foot adds its own share. ")
    if s["estimate_gain"]:
        text += ("AFC-CA's disturbance estimate (AFC-CA against PD, which is its outer loop alone) "
                 "changes the envelope by "
                 + ", ".join(f"{c} {g:+g}" for c, g in s["estimate_gain"].items()) + " N·s. ")
    margin = res["push"]["liftoff_margin_s"] * 1000
    for direction, f in s["failures"].items():
        if not f["first_failures"]:
            continue
        text += (f"Of the {f['first_failures']} first {direction} failures with the layer, "
                 f"{f['liftoff_in_push']} lifted the stance foot off the floor during the push (or within "
                 f"{margin:g} ms of its end) and {f['no_touchdown_before_end']} ended before any touchdown "
                 "after the push. ")
    forward = s["failures"].get("forward", {})
    if forward.get("first_failures") and forward["liftoff_in_push"] * 2 > forward["first_failures"]:
        text += ("Forward, most failures start with the point foot leaving the floor while the push acts: "
                 "the inner controller's hip torque against the torso's pitch unloads the stance foot, the "
                 "pivot is lost inside the pushed step, and a moved foot lands too late to "
                 "change the outcome; stepping then has nothing to act on. ")
    afc = ctrls.get("afc", {}).get("fp")
    if afc is not None:
        notes = []
        for c in _columns(res):
            env = afc["pushes"][c]
            first = next((x for x in env["cells"] if x["impulse_Ns"] == env["first_failure"]), None)
            if first is None or not c.startswith("forward"):
                continue
            lengths = ", ".join(f"{v:.3f}" for v in first["step_lengths_m"][:3]) or "none"
            command = first["max_commanded_step_m"]
            kept = "lifted" if first["liftoff_in_push"] else "kept"
            commanded = "" if command is None else f" (commanded up to {command:.3f} m)"
            notes.append(f"{c} at {env['first_failure']:g} N·s: {first['outcome']}, stance foot "
                         f"{kept} during the push, steps after it {lengths} m{commanded}")
        if notes:
            text += "AFC-CA's first forward failures with the layer: " + "; ".join(notes) + ". "
    backward = s["failures"].get("backward", {})
    if backward.get("first_failures"):
        stalls = sum(1 for e in ctrls.values() if "fp" in e for c, v in e["fp"]["pushes"].items()
                     if c.startswith("backward") and v["first_failure"] is not None
                     and next(x for x in v["cells"] if x["impulse_Ns"] == v["first_failure"])["outcome"]
                     == "stalled")
        text += (f"Backward, {stalls} of {backward['first_failures']} first failures with the layer are "
                 "stalls (upright, no touchdown for 2 s): the push stops the robot before the end pose and "
                 "shortening the step does not restart it. ")
    return text
