"""The stepping study's figure and ``docs/stepping.md``, both generated from ``stepping.json``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

__all__ = ["plot", "write_markdown", "summary"]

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
        fp, plain = entry["fp"]["pushes"], entry["plain"]["pushes"]
        out["stepping_gain"][kind] = {c: fp[c]["value"] - plain[c]["value"] for c in cols}
    if "afc" in ctrls and "pd" in ctrls:
        out["estimate_gain"] = {c: ctrls["afc"]["plain"]["pushes"][c]["value"]
                                - ctrls["pd"]["plain"]["pushes"][c]["value"] for c in cols}
    if "afc" in ctrls:
        afc = ctrls["afc"]
        for c in cols:
            value = afc["fp"]["pushes"][c]["value"]
            if c.startswith("forward"):
                best = res["best_joint_level_forward_Ns"].get(c.split("@")[1])
                if best is not None:
                    out["goal"][c] = {"value": value, "target": 2 * best, "met": value >= 2 * best}
            else:
                base = afc["plain"]["pushes"][c]["value"]
                out["goal"][c] = {"value": value, "target": base, "met": value >= base}
    for direction in ("forward", "backward"):
        lift = tds = total = 0
        for entry in ctrls.values():
            for c in cols:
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
            layered = [entry["fp"]["pushes"][f"{direction}@{p:g}"]["value"] for p in phases]
            bars = ax.bar(x, layered, width * 0.9, label=entry["name"], alpha=0.85)
            ax.scatter(x, plain, marker="_", s=120, color="k", zorder=3)
            del bars
        if direction == "forward":
            best = [2 * res["best_joint_level_forward_Ns"][f"{p:g}"] for p in phases]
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
    "controller sees them.")


def _marks(entry: dict[str, Any], column: str) -> list[str]:
    return ["".join(MARK[x["outcome"]] for x in entry[k]["pushes"][column]["cells"]) for k in ("plain", "fp")]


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
             f"up to {push['max_Ns']:g} N·s ({push['lookahead']} grid points past the first failure). "
             f"Walked: upright with a touchdown within {push['stall_s']:g} s, for "
             f"{push['survive_after_s']:g} s after the push; stalled: no touchdown for "
             f"{push['stall_s']:g} s but upright; fell. Seed {res['seed']}; "
             f"{res['machine'].get('platform', '')}; wall time {res['wall_time_s']:.0f} s.", "",
             "## Envelopes (N·s): without → with foot placement", "",
             "| controller | " + " | ".join(cols) + " | speed (m/s) |",
             "|---|" + "---|" * (len(cols) + 1)]
    for entry in ctrls.values():
        row = [f"{_cell(entry['plain']['pushes'][c])} → {_cell(entry['fp']['pushes'][c])}" for c in cols]
        speeds = [entry[k]["walk"]["speed_mps"] for k in ("plain", "fp")]
        speed = " → ".join("fell" if v is None else f"{v:.3f}" for v in speeds)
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
        lines += [f"- {c}: {g['value']:g} N·s against {g['target']:g}: {'met' if g['met'] else 'not met'}"
                  for c, g in s["goal"].items()]
        lines.append("")
    lines += ["## Terrain", "", res["terrain"], ""]
    path.write_text("\n".join(lines))


def _paragraph(res: dict[str, Any], s: dict[str, Any]) -> str:
    """The paragraph on stepping against AFC-CA's estimate, every number from ``s``."""
    ctrls = res["controllers"]
    gains = s["stepping_gain"]
    helped = [(ctrls[k]["name"], c, g) for k, row in gains.items() for c, g in row.items() if g > 0]
    hurt = [(ctrls[k]["name"], c, g) for k, row in gains.items() for c, g in row.items() if g < 0]
    n_cells = sum(len(row) for row in gains.values())

    def listed(items: list) -> str:
        return ", ".join(f"{n} {c} {g:+g} N·s" for n, c, g in items) or "none"

    text = (f"Foot placement raised the envelope in {len(helped)} of {n_cells} controller × column "
            f"cells ({listed(helped)}) and lowered it in {len(hurt)} ({listed(hurt)}); the others are "
            "unchanged. ")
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
    backward = s["failures"].get("backward", {})
    if backward.get("first_failures"):
        stalls = sum(1 for e in ctrls.values() for c, v in e["fp"]["pushes"].items()
                     if c.startswith("backward") and v["first_failure"] is not None
                     and next(x for x in v["cells"] if x["impulse_Ns"] == v["first_failure"])["outcome"]
                     == "stalled")
        text += (f"Backward, {stalls} of {backward['first_failures']} first failures with the layer are "
                 "stalls (upright, no touchdown for 2 s): the push stops the robot before the end pose and "
                 "shortening the step does not restart it. ")
    return text
