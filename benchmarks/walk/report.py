"""The walking benchmark's figure, its REPORT.md section and the README block, from walk.json only."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import write_block

__all__ = ["plot", "section", "table", "push_table", "stress_table", "terrain_table", "scan_cell",
           "update_report", "readme_block", "gait_terrain_table", "gait_mechanism_table",
           "gait_mechanism_text", "gait_terrain_block", "slope_gait_table", "slope_gait_text",
           "slope_gait_cell", "terrain_cost_text", "BEGIN", "END"]

BEGIN, END = "<!-- BEGIN walking -->", "<!-- END walking -->"


def _f(value: Any, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _poincare(row: dict[str, Any], section: str, timestep: str) -> Any:
    by = row["poincare"].get("by_timestep", {}).get(timestep)
    return None if by is None else by[section]["eigenvalue"]


def _outcome_text(s: dict[str, Any]) -> str:
    """A run's outcome in words (walked / stalled / fell)."""
    if s["fell"]:
        return f"fell at {s['fell_at_s']:.2f} s ({s['reason']})"
    if s.get("outcome") == "stalled":
        then = ", then walked on" if s.get("resumed") else ""
        return f"stalled ({s['longest_gap_s']:.1f} s without a step{then}; {s['steps']} steps)"
    return f"{s['steps']} steps, {s['mean_speed_mps']:.3f} m/s"


def table(res: dict[str, Any]) -> str:
    """Walking, stability and stress, one row per controller."""
    orbit = res["orbit"]
    ts = [f"{t * 1e3:g}ms" for t in res["poincare"]["timesteps_s"]]
    ms = [f"{t * 1e3:g} ms" for t in res["poincare"]["timesteps_s"]]
    lines = [
        f"| controller | steps in {res['seconds']:g} s | mean speed (m/s) | step length (m) "
        "| step period (s) | peak torque / limit (N·m) | cost of transport "
        f"| Poincaré λ, mid-step ({ms[0]}) | mid-step ({ms[1]}) | at the impact ({ms[0]} / {ms[1]}) |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| orbit (data) | {res['seconds'] / orbit['step_period_s']:.1f} | {orbit['speed_mps']:.3f} | "
        f"{orbit['step_length_m']:.3f} | {orbit['step_period_s']:.3f} | "
        f"{max(orbit['peak_torque_nm']):.1f} | {orbit['cost_of_transport']:.3f} "
        f"(source gait {orbit['cost_of_transport_source']:.3f}) | {orbit['poincare_slope']:.3f} | | |",
    ]
    for row in res["controllers"].values():
        w = row["walk"]
        fell = f" (fell at {w['fell_at_s']:.2f} s)" if w["fell"] else (
            " (stalled)" if w.get("outcome") == "stalled" else "")
        impact = " / ".join(_f(_poincare(row, "impact", t), 2) for t in ts)
        lines.append(
            f"| {row['name']} | {w['steps']}{fell} | {_f(w['mean_speed_mps'])} | {_f(w['step_length_m'])} | "
            f"{_f(w['step_period_s'])} | {max(w['peak_torque_nm']):.1f} / {max(w['torque_limit_nm']):.0f} | "
            f"{_f(w['cost_of_transport'])} | {_f(_poincare(row, 'mid_step', ts[0]), 3)} | "
            f"{_f(_poincare(row, 'mid_step', ts[1]), 3)} | {impact} |")
    return "\n".join(lines)


def scan_cell(scan: dict[str, Any], scale: float = 1.0, digits: int = 1) -> str:
    """A grid scan as a table cell: the largest value with every smaller one upright (≥ when the
    whole grid was), the largest walked when smaller, survivals past the first fall, and the
    outcome of each grid value tried (W walked, S stalled, F fell), in grid order."""
    def v(x: float) -> str:
        return f"{x * scale:.{digits}f}"

    if scan["at_upper"]:
        cell = f"≥ {v(scan['value'])}"
    elif scan["value"] == 0 and scan["first_failure"] is not None:
        cell = f"< {v(scan['first_failure'])}"  # the first grid value fell
    else:
        cell = v(scan["value"])
    if scan.get("walked") is not None and scan["walked"] < scan["value"]:
        cell += f" (walks ≤ {v(scan['walked'])})"
    if scan.get("survived_above"):
        cell += " (also " + ", ".join(v(x) for x in scan["survived_above"]) + ")"
    if scan.get("marks"):
        cell += f" `{scan['marks']}`"
    return cell


def push_table(res: dict[str, Any]) -> str:
    keys = list(next(iter(res["controllers"].values()))["pushes"])
    head = " | ".join(k.replace("@", " at ") for k in keys)
    lines = [f"| controller | {head} |", "|---|" + "---|" * len(keys)]
    for row in res["controllers"].values():
        cells = [scan_cell(row["pushes"][k]) for k in keys]
        lines.append(f"| {row['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def stress_table(res: dict[str, Any]) -> str:
    lines = ["| controller | paper pulses survived (N·m) | realistic noise | mass ×0.9 | mass ×1.1 |",
             "|---|---|---|---|---|"]
    for row in res["controllers"].values():
        st = row["stress"]
        lines.append(f"| {row['name']} | {scan_cell(st['paper_pulses'])} | "
                     f"{_outcome_text(st['realistic_noise'])} | "
                     f"{_outcome_text(st['mass_x0.9'])} | {_outcome_text(st['mass_x1.1'])} |")
    return "\n".join(lines)


TERRAIN_COLUMNS = (("uphill_deg", "uphill (°)", 1.0, 1), ("downhill_deg", "downhill (°)", 1.0, 1),
                   ("step_down_m", "step down (cm)", 100.0, 0), ("step_up_m", "step up (cm)", 100.0, 0),
                   ("rough_m", "rough, peak to peak (cm)", 100.0, 1))


def terrain_table(res: dict[str, Any]) -> str:
    """The terrain envelopes, one row per controller that ran them ("" when none did)."""
    rows = [row for row in res["controllers"].values() if row.get("terrain")]
    if not rows:
        return ""
    lines = ["| controller | " + " | ".join(c[1] for c in TERRAIN_COLUMNS) + " |",
             "|---|" + "---|" * len(TERRAIN_COLUMNS)]
    for row in rows:
        cells = [scan_cell(row["terrain"][key], scale, digits) for key, _, scale, digits in TERRAIN_COLUMNS]
        lines.append(f"| {row['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def terrain_text(res: dict[str, Any]) -> str:
    """What the terrain table measured, or why there is none."""
    t = res.get("terrain", {})
    if not t.get("run"):
        why = ("the `Biped5Walk-v0` it ran had no `terrain=`" if not t.get("available")
               else "the run skipped them (`--no-terrain`)")
        return f"**Terrain**: not measured in this run ({why})."
    return (f"**Terrain** (the flat gait, each scan from below): a slope uphill and downhill "
            f"({t['slope_grid_deg']:g}° grid, {res['seconds']:g} s); an unexpected step down and up at "
            f"x = {t['step_at_m']:g} m ({t['step_grid_m'] * 100:g} cm grid, {t['step_seconds']:g} s); rough "
            f"ground ({t['rough_grid_m'] * 100:g} cm grid of the peak-to-peak amplitude, wavelength "
            f"{t['rough_wavelength_m']:g} m, {res['seconds']:g} s on each of {t['rough_seeds']} seeds; "
            "a cell is the worst outcome of its seeds, and stops at the first seed that falls). Marks and "
            "values as in the push table.")


def _signed_deg(value: float) -> str:
    return _num(value, "+g") + "°"


def _slope_gait_rows(res: dict[str, Any]) -> list[tuple[str, dict[str, Any], dict[str, Any]]]:
    """(kind, the slope-gait envelope, the flat gait's terrain envelope or {}) per controller of the
    ``slope_gaits`` section."""
    sg = res.get("slope_gaits") or {}
    flat = res.get("controllers", {})
    return [(kind, row, (flat.get(kind) or {}).get("terrain") or {})
            for kind, row in sg.get("controllers", {}).items()]


def _deg(scan: dict[str, Any]) -> str:
    """A slope scan's envelope in degrees: "≥ x°" (the whole grid upright), "< x°" (its first value
    fell), else "x°", with "(walks ≤ y°)" where fewer were walked than upright."""
    def v(x: float) -> str:
        return f"{x:g}°"

    if scan["at_upper"]:
        text = f"≥ {v(scan['value'])}"
    elif scan["value"] == 0 and scan["first_failure"] is not None:
        text = f"< {v(scan['first_failure'])}"
    else:
        text = v(scan["value"])
    if scan.get("walked") is not None and scan["walked"] < scan["value"]:
        text += f" (walks ≤ {v(scan['walked'])})"
    return text


def slope_gait_cell(scan: dict[str, Any]) -> str:
    """A slope-gait scan as a table cell: :func:`scan_cell` of the scan up from the gait's own slope,
    and the marks of the gentler grid slopes, each walked once."""
    cell = scan_cell(scan)
    if scan.get("start") is not None:
        cell += f" from {scan['start']:g}°"
        gentler = scan.get("gentler") or {}
        if gentler.get("cells"):
            lo, hi = gentler["cells"][0][0], gentler["cells"][-1][0]
            span = f"{lo:g}°" if lo == hi else f"{lo:g}–{hi:g}°"
            cell += f"; {span}: `{gentler['marks']}`"
    return cell


def slope_gait_table(res: dict[str, Any]) -> str:
    """The slope envelopes with the flat gait beside those with the library's steepest slope gaits
    (walk.json's ``slope_gaits``), one row per controller ("" when not measured)."""
    rows = _slope_gait_rows(res)
    if not rows:
        return ""
    gaits = res["slope_gaits"]["gaits"]
    cols = []
    for direction in ("uphill", "downhill"):
        cols.append((direction, "flat gait", None))
        if direction in gaits:
            g = gaits[direction]
            cols.append((direction, f"{_signed_deg(g['slope_deg'])} gait ({g['speed_mps']:g} m/s)", g))
    lines = ["| controller | " + " | ".join(f"{d} (°), {label}" for d, label, _ in cols) + " |",
             "|---|" + "---|" * len(cols)]
    for _, row, flat in rows:
        cells = []
        for direction, _, g in cols:
            scan = (row if g is not None else flat).get(f"{direction}_deg")
            cells.append("—" if scan is None else slope_gait_cell(scan) if g is not None else scan_cell(scan))
        lines.append(f"| {row['name']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _gain(new: dict[str, Any], old: dict[str, Any]) -> tuple[float | None, str]:
    """The slope gait's envelope minus the flat gait's (degrees) and its text ("≥ +x°" when the
    slope gait's scan reached its grid's top; None when the flat gait's did: unknown)."""
    if old["at_upper"]:
        return None, "the flat gait's grid top reached too"
    gain = new["value"] - old["value"]
    return gain, ("≥ " if new["at_upper"] else "") + _num(gain, "+g") + "°"


def slope_gait_text(res: dict[str, Any]) -> str:
    """How far the slope gaits extend the flat gait's slope envelope, in words from the numbers
    ("" when not measured)."""
    rows = _slope_gait_rows(res)
    if not rows:
        return ""
    sg = res["slope_gaits"]
    parts = []
    for direction in ("uphill", "downhill"):
        g = sg["gaits"].get(direction)
        if g is None:
            parts.append(f"The gait library has no {direction} gait.")
            continue
        key = f"{direction}_deg"
        items, gains, names, uneven = [], [], [], []
        for _, row, flat in rows:
            new, old = row[key], flat.get(key)
            text = f"{row['name']} {_deg(new)}"
            if old is not None:
                gain, words = _gain(new, old)
                text += f" (flat gait {_deg(old)}: {words})"
                if gain is not None:
                    gains.append(gain)
                    names.append(row["name"])
            items.append(text)
            gentler = new.get("gentler") or {}
            if gentler.get("cells") and set(gentler["marks"]) != {"W"}:
                uneven.append(f"{row['name']} " + ", ".join(
                    f"{o} on {x:g}°" + (f" (at {d['fell_at_s']:.1f} s)" if o == "fell" else "")
                    for (x, o), d in zip(gentler["cells"], gentler["details"], strict=True) if o != "walked"))
        up = [n for n, x in zip(names, gains, strict=True) if x > 0]
        verdict = ""
        if gains:
            who = ("every controller's" if len(up) == len(rows) else "no controller's" if not up
                   else "the envelope of " + ", ".join(up) + " only; its")
            verdict = f" The {_signed_deg(g['slope_deg'])} gait extends {who} envelope" + (
                f", by {_range([x for x in gains if x > 0], '+g')}°" if up else "") + "."
        gentle = (" Of the grid slopes gentler than its own, " + "; ".join(uneven)
                  + "; every other gentler cell walked." if uneven else
                  " With every controller it walks every grid slope gentler than its own too.")
        parts.append(f"**{direction.capitalize()} with the {_signed_deg(g['slope_deg'])} gait** "
                     f"(`{g['file']}`, {g['speed_mps']:g} m/s), the steepest slope with every grid slope "
                     "from the gait's own up to it upright (walked or stalled): " + "; ".join(items) + "."
                     + verdict + gentle)
    head = (f"**Slope gaits** (walk.json's `slope_gaits`, `python -m benchmarks.walk --slope-gaits-only`): "
            f"the library's steepest uphill and downhill gaits, `gait=<file>` on `terrain=Slope(d)`, "
            f"{sg['seconds']:g} s from `reset(seed={sg['seed']})`, on a {sg['grid_deg']:g}° grid up to "
            f"{sg['max_deg']:g}°: scanned from below starting at the gait's own slope "
            f"({sg['lookahead']} grid value past the first fall), and each gentler grid slope walked once "
            "(after the semicolon; a gait need not walk ground gentler than it was made for). A gait off "
            "its own slope warns; the scan silences that. Marks as in the push table; beside them the "
            f"flat gait's slope envelopes (scanned from {res['terrain']['slope_grid_deg']:g}°).")
    return "\n\n".join([head, slope_gait_table(res), " ".join(parts)])


COST_NAMES = {"flat": "flat", "slope": "`Slope`", "steps": "`Steps`", "rough": "`Rough`"}


def terrain_cost_text(res: dict[str, Any]) -> str:
    """The cost of the ground in words from walk.json's ``terrain_cost`` ("" when not measured)."""
    tc = res.get("terrain_cost")
    if not tc:
        return ""
    contacts = list(tc["contacts"])
    default, others = tc["default_contact"], [c for c in contacts if c != tc["default_contact"]]
    rows = tc["contacts"]

    def k(x: dict[str, Any]) -> str:
        return f"{x['steps_per_s']['median'] / 1e3:.1f} k"

    terrains = dict(tc["terrains"])
    cells = []
    for key in terrains:
        here = rows[default][key]
        text = f"{COST_NAMES.get(key, key)} (`{terrains[key]}`) {k(here)}"
        extra = [] if key == "flat" else [f"{_num(here['vs_flat_pct'], '+.0f')} %"]
        extra += [f"{c} {k(rows[c][key])}" for c in others]
        cells.append(text + (f" ({'; '.join(extra)})" if extra else ""))
    costliest = min((key for key in terrains if key != "flat"),
                    key=lambda key: rows[default][key]["steps_per_s"]["median"], default=None)
    goal = 20e3
    above = [c for c in contacts if rows[c]["afc_closed_loop_flat"]["steps_per_s"]["median"] >= goal]
    below = [c for c in contacts if c not in above]

    def named(cs: list[str]) -> str:
        return " and ".join(f"`{c}`" + (" (the default)" if c == default else "") for c in cs)

    goal_text = f"the {goal / 1e3:g} k goal"
    verdict = "; ".join(x for x in [f"{named(above)} above {goal_text}" if above else "",
                                    f"{named(below)} below " + ("it" if above else goal_text)
                                    if below else ""] if x)
    afc = rows[default]["afc_closed_loop_flat"]
    load = tc["machine"].get("load_average")
    load_text = f", load average {load[0]:.1f} on {tc['machine']['cpu_count']} CPUs" if load else ""
    other_afc = ", ".join(f"{c} {k(rows[c]['afc_closed_loop_flat'])}" for c in others)
    return (f"The cost of the ground (generated from walk.json's `terrain_cost`, `python -m benchmarks.walk "
            f"--terrain-cost-only`: one env, PD's actions of a {tc['seconds']:g} s walk from "
            f"`reset(seed={tc['seed']})` replayed through `env.step`, median of {tc['repeats']}, steps per "
            f"second of process CPU{load_text}), on the default contact `foot_pad=\"{default}\"`"
            + (f" (beside it {', '.join(f'`{c}`' for c in others)})" if others else "") + ": "
            + "; ".join(cells) + "."
            + (f" {COST_NAMES.get(costliest, costliest)} costs most." if costliest else "")
            + f" AFC-CA in closed loop on flat ground by the same clock: {k(afc)} steps/s"
            + (f" ({other_afc})" if others else "") + f": {verdict}.")


GAIT_TERRAIN_NAMES = {"flat": "flat", "slope+1": "`Slope(1.0)`", "slope-2": "`Slope(-2.0)`",
                      "step-0.02": "`Steps([-0.02], [1.5])`", "gravity+1": "gravity tilted +1°",
                      "gravity-2": "gravity tilted −2°"}


def _gait_rows(res: dict[str, Any]) -> list[dict[str, Any]]:
    return [row for row in res["controllers"].values() if row.get("gait_on_terrain")]


def gait_terrain_table(res: dict[str, Any]) -> str:
    """Today's flat gait on issue #21's terrains: outcome, distance (hip displacement, m) and
    touchdowns per controller ("" when no controller ran them)."""
    rows = _gait_rows(res)
    if not rows:
        return ""
    keys = list(rows[0]["gait_on_terrain"])
    lines = ["| terrain | " + " | ".join(r["name"] for r in rows) + " |", "|---|" + "---|" * len(rows)]
    for key in keys:
        cells = []
        for r in rows:
            g = r["gait_on_terrain"][key]
            what = g["outcome"] if g["outcome"] != "fell" else f"fell at {g['fell_at_s']:.2f} s"
            cells.append(f"{what}: {g['distance_m']:.2f} m, {g['steps']} steps, "
                         f"{g['mean_speed_mps']:.3f} m/s")
        lines.append(f"| {GAIT_TERRAIN_NAMES.get(key, key)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


MECHANISM_KEYS = ("flat", "slope+1", "slope-2", "gravity+1", "gravity-2")


def gait_mechanism_table(res: dict[str, Any]) -> str:
    """Per controller and terrain: the settled steps' length, period, phase before and after the
    touchdown, leg spread at impact and the impact's kinetic-energy loss."""
    rows = _gait_rows(res)
    if not rows:
        return ""
    lines = ["| controller | ground | speed (m/s) | L (m) | T (s) | s⁻ → s⁺ | θ̇_p at s = 0.5 (rad/s) "
             "| leg spread (rad) | KE⁻ → KE⁺ (J) | lost per step (J, %) | lost per s (W) "
             "| lost per m (J/m) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for key in MECHANISM_KEYS:
            g = r["gait_on_terrain"].get(key)
            if g is None or not g.get("impact_steps"):
                continue
            lines.append(
                f"| {r['name']} | {GAIT_TERRAIN_NAMES[key]} | {g['mean_speed_mps']:.3f} | "
                f"{g['impact_step_length_m']:.3f} | {g['impact_step_period_s']:.3f} | "
                f"{g['impact_phase_before']:.3f} → {g['impact_phase_after']:.3f} | "
                f"{g['mid_step_rate']:.3f} | {g['impact_leg_spread_rad']:.3f} | "
                f"{g['impact_ke_before_j']:.1f} → {g['impact_ke_after_j']:.1f} | "
                f"{g['impact_ke_loss_j']:.1f} ({100 * g['impact_ke_loss_fraction']:.1f} %) | "
                f"{g['impact_ke_loss_per_s_w']:.1f} | {g['impact_ke_loss_per_m_j']:.1f} |")
    return "\n".join(lines)


def _num(value: float, fmt: str) -> str:
    return format(value, fmt).replace("-", "−")


def _range(values: list[float], fmt: str) -> str:
    """min–max of ``values`` (one number when they agree to the format; "a to b" when signed)."""
    lo, hi = _num(min(values), fmt), _num(max(values), fmt)
    if lo == hi:
        return lo
    signed = any(c in lo + hi for c in "+−")
    return f"{lo} to {hi}" if signed else f"{lo}–{hi}"


def _direction(deltas: list[float], up: str, down: str, mixed: str) -> str:
    return up if all(d > 0 for d in deltas) else down if all(d < 0 for d in deltas) else mixed


def gait_mechanism_text(res: dict[str, Any]) -> str:
    """The slope's effect on the flat gait in words, every claim computed from the numbers: on the
    real slopes against flat ground, and the tilted-gravity probe ("" when not measured)."""
    rows = [r for r in _gait_rows(res) if all(r["gait_on_terrain"].get(k, {}).get("impact_steps")
                                               for k in MECHANISM_KEYS)]
    if not rows:
        return ""
    names = ", ".join(r["name"] for r in rows)

    def vals(key: str, field: str) -> list[float]:
        return [r["gait_on_terrain"][key][field] for r in rows]

    def span(key: str) -> list[float]:
        return [a - b for a, b in zip(vals(key, "impact_phase_before"), vals(key, "impact_phase_after"),
                                      strict=True)]

    def rel(key: str, field: str) -> list[float]:
        return [100 * (a / b - 1) for a, b in zip(vals(key, field), vals("flat", field), strict=True)]

    def diff(key: str, field: str, scale: float = 1.0) -> list[float]:
        return [scale * (a - b) for a, b in zip(vals(key, field), vals("flat", field), strict=True)]

    def pct(values: list[float]) -> str:
        return _range(values, "+.1f") + " %"

    parts = []
    for key, word in (("slope+1", "uphill"), ("slope-2", "downhill")):
        dv, dl = rel(key, "mean_speed_mps"), rel(key, "impact_step_length_m")
        dt = rel(key, "impact_step_period_s")
        dspan = [100 * (a / b - 1) for a, b in zip(span(key), span("flat"), strict=True)]
        drate = rel(key, "mid_step_rate")
        dj, dw = rel(key, "impact_ke_loss_j"), rel(key, "impact_ke_loss_per_s_w")
        dm = rel(key, "impact_ke_loss_per_m_j")
        df = diff(key, "impact_ke_loss_fraction", 100.0)
        when = _direction(diff(key, "impact_phase_before"), "late", "early",
                          "neither early nor late throughout")
        spread = _direction(diff(key, "impact_leg_spread_rad"), "larger", "smaller",
                            "not consistently smaller or larger")
        speed = _direction(dv, "faster", "slower", "not consistently faster or slower")
        fraction = _direction(df, "a larger", "a smaller", "not consistently a smaller or larger")
        joules = _direction(dm, "more", "less", "not consistently more or less")
        period_rules = all(abs(t) > abs(length) for t, length in zip(dt, dl, strict=True))
        parts.append(
            f"**{GAIT_TERRAIN_NAMES[key]} ({word}) against flat ground** ({names}): the swing foot meets "
            f"the ground {when}, at s⁻ = {_range(vals(key, 'impact_phase_before'), '.3f')} (flat "
            f"{_range(vals('flat', 'impact_phase_before'), '.3f')}), with a {spread} leg spread, "
            f"{_range(vals(key, 'impact_leg_spread_rad'), '.3f')} rad (flat "
            f"{_range(vals('flat', 'impact_leg_spread_rad'), '.3f')}); the next step starts at s⁺ = "
            f"{_range(vals(key, 'impact_phase_after'), '.3f')} (flat "
            f"{_range(vals('flat', 'impact_phase_after'), '.3f')}), "
            f"so the phase a step spans changes by {pct(dspan)} and the mid-step phase rate by {pct(drate)}. "
            f"Step length {pct(dl)}, period {pct(dt)}: speed {pct(dv)} ({speed}"
            + ("; the period changes more than the length, so the speed v = L/T follows the period"
               if period_rules else "") + "). "
            f"The impact loses {_range([100 * v for v in vals(key, 'impact_ke_loss_fraction')], '.1f')} % "
            "of the "
            f"kinetic energy before it ({_range(df, '+.1f')} points: {fraction} fraction than on flat "
            f"ground); in joules {pct(dj)} per step, {pct(dw)} per second and {pct(dm)} per metre "
            f"({joules} energy lost per metre walked); cost of transport "
            f"{_range(vals(key, 'cost_of_transport'), '.3f')} (flat "
            f"{_range(vals('flat', 'cost_of_transport'), '.3f')}).")
    tilt = [(k, rel(k, "mean_speed_mps")) for k in ("gravity+1", "gravity-2")]
    parts.append(
        "**Gravity tilted instead** (the flat floor, the issue's probe): " + "; ".join(
            f"{GAIT_TERRAIN_NAMES[k]}: speed {_range(vals(k, 'mean_speed_mps'), '.3f')} m/s ({pct(d)}), "
            f"s⁻ = {_range(vals(k, 'impact_phase_before'), '.3f')}, spread "
            f"{_range(vals(k, 'impact_leg_spread_rad'), '.3f')} rad, loss "
            f"{_range([100 * v for v in vals(k, 'impact_ke_loss_fraction')], '.1f')} % per step"
            for k, d in tilt) + (
            ": the touchdown geometry stays the flat gait's, and the walk slows uphill and speeds up "
            "downhill, the opposite of the real slopes." if all(x < 0 for x in tilt[0][1])
            and all(x > 0 for x in tilt[1][1]) and all(x > 0 for x in rel("slope+1", "mean_speed_mps"))
            and all(x < 0 for x in rel("slope-2", "mean_speed_mps")) else "."))
    return "\n\n".join(parts)


def gait_terrain_block(res: dict[str, Any]) -> str:
    """The ``walking_terrain`` block of docs/walking.md: today's gait on issue #21's terrains and the
    slope's mechanism, from walk.json."""
    if not _gait_rows(res):
        return terrain_text(res)
    t = res["terrain"]
    return "\n\n".join(x for x in [
        f"Generated from `docs/results/walk.json` (`python -m benchmarks.walk`): today's flat gait for "
        f"{t.get('gait_seconds', res['seconds']):g} s from `reset(seed=0)` (the step at x = "
        f"{t['step_at_m']:g} m; "
        "hip displacement, touchdowns, mean speed; `test_today_gait_walks_ten_seconds_on`, slow, asserts "
        "the real terrains):",
        gait_terrain_table(res),
        "The settled steps (touchdowns 3 on): L and T the step length and period, s⁻ the phase at the "
        "last control step before the touchdown and s⁺ at the touchdown's step (after the swap), the "
        "phase rate at mid-step, the spread between the legs' foot-to-hip lines at impact, the kinetic "
        "energy ½·q̇ᵀ·M(q)·q̇ (armature included) before the touchdown's 1 ms step (KE⁻) and one step "
        "after it (KE⁺), and the loss KE⁻ − KE⁺ per step, per second (÷ T) and per metre (÷ L):",
        gait_mechanism_table(res),
        gait_mechanism_text(res),
    ] if x)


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
        spread = max(eig.values()) - min(eig.values())
        parts.append("Poincaré eigenvalues at mid-step: " + ", ".join(f"{k} {v:.3f}" for k, v in eig.items())
                     + f" (data: {orbit['poincare_slope']:.3f}; spread {spread:.3f}); "
                     + ("all inside the unit circle: the gait is stable for every controller."
                        if stable else "not all inside the unit circle."))
        ts = [f"{t * 1e3:g}ms" for t in res["poincare"]["timesteps_s"]]
        moved = {}
        for section in ("mid_step", "impact"):
            pairs = [(_poincare(r, section, ts[0]), _poincare(r, section, ts[1])) for r in rows.values()]
            moved[section] = max((abs(a - b) for a, b in pairs if a is not None and b is not None),
                                 default=0.0)
        parts.append(f"Halving the physics timestep moves the mid-step eigenvalues by at most "
                     f"{moved['mid_step']:.3f}, the impact section's by up to {moved['impact']:.3f}.")
    cot = [r["walk"]["cost_of_transport"] for r in rows.values() if r["walk"]["cost_of_transport"]]
    if cot:
        parts.append(f"Cost of transport {min(cot):.3f}–{max(cot):.3f}, against the tracked orbit's "
                     f"{orbit['cost_of_transport']:.3f} (same formula).")
    best = {}
    for r in rows.values():
        for key, p in r["pushes"].items():
            if key not in best or p["value"] > best[key][1]:
                best[key] = (r["name"], p["value"])
    by_direction = {}
    for r in rows.values():
        for k, p in r["pushes"].items():
            direction = k.split("@")[0]
            stalled, total = by_direction.get(direction, (0, 0))
            by_direction[direction] = (stalled + (p.get("first_stall") is not None), total + 1)
    if by_direction:
        parts.append("Push scans that stalled before any fall: " + ", ".join(
            f"{s} of {n} {d}" for d, (s, n) in by_direction.items()) + ".")
    if best:
        parts.append("Largest push without a fall: " + "; ".join(
            f"{k.replace('@', ' at ')} phase: {v[0]} ({v[1]:.1f} N·s)" for k, v in best.items()) + ".")
    return " ".join(parts)


def section(res: dict[str, Any]) -> str:
    mode = " (quick mode: short runs, coarse grids)" if res["quick"] else ""
    push, pc = res["push"], res["poincare"]
    stall = res["outcomes"]["stall_gap_s"]
    blocks = [
        f"## Walking (Biped5Walk-v0){mode}",
        "Generated by `python -m benchmarks.walk` from `walk.json` "
        f"(seed {res['seed']}, {res['machine']['platform']}, wall time {res['wall_time_s']:.0f} s). "
        "Each controller at its defaults through `from_env`; cost of transport = ∫ Σ|τ·q̇| dt / "
        "(m·g·distance), the orbit's by the same formula over its samples. Poincaré eigenvalue: slope "
        f"of the phase rate θ̇_p's deviation, step k + 1 against step k, on the section s = "
        f"{pc['section_phase']:g} (θ̇_p interpolated linearly in s between the two control steps around "
        f"the crossing), from starts with the velocity scaled by {min(pc['qvel_scales']):g} … "
        f"{max(pc['qvel_scales']):g} ({pc['seconds']:g} s each), at two physics timesteps (control at "
        f"{pc['control_period_s'] * 1e3:g} ms); the last column is the old section just after the "
        "touchdown, which the one-step impact corrupts.",
        table(res),
        f"**Outcomes**: a run **walked** (W) when it did not fall and never went {stall:g} s without a "
        f"touchdown (from the start, between touchdowns, or from the last touchdown to the end); it "
        f"**stalled** (S) when it did not fall but had such an interval (standing in double support, "
        "whether or not it walked on later); it **fell** (F) when the env terminated. Each scan goes up "
        "its grid from below: the number is the largest value with every smaller grid value upright "
        "(walked or stalled; ≥ when the whole grid was), \"walks ≤\" the largest with every smaller "
        "one walked, \"also\" the values past the first fall survived anyway, and the letters the "
        "outcome of each grid value tried, in order.",
        f"**Pushes**: torso impulses (N·s over {push['duration_s'] * 1e3:.0f} ms, in step {push['step']}, "
        f"at a phase of that step) on a {push['grid_Ns']:g} N·s grid up to {push['max_Ns']:g} N·s "
        f"({push['lookahead']} grid values past the first fall); each run lasts {push['after_s']:g} s "
        "after the push.",
        push_table(res),
        f"**Stress** (each {res['seconds']:g} s): the paper's pulses (period 0.5 s, 10 % duty, all "
        f"five axes) on a {res['pulses']['grid_Nm']:.4g} N·m grid ({res['pulses']['lookahead']} grid values "
        "past the first fall); realistic sensor noise; the robot's masses and inertias scaled by "
        "0.9 / 1.1 with the controllers built for the nominal robot.",
        stress_table(res),
        terrain_text(res),
    ]
    if terrain_table(res):
        blocks.append(terrain_table(res))
    if slope_gait_text(res):
        blocks.append(slope_gait_text(res))
    if _gait_rows(res):
        blocks.append(gait_terrain_block(res))
    if terrain_cost_text(res):
        blocks.append(terrain_cost_text(res))
    blocks += [summary(res), "![walking](walk.png)"]
    return "\n\n".join(blocks)


def update_report(res: dict[str, Any], path: Path) -> None:
    """Write the section into ``path`` between the walking markers (appended if absent)."""
    write_block(path, 'walking', section(res))


def readme_block(res: dict[str, Any]) -> str:
    return "\n\n".join([
        f"Generated from `docs/results/walk.json` (seed {res['seed']}; `python -m benchmarks.walk "
        "--out docs/results`; details in REPORT.md).",
        "![AFC-CA (left) and PD (right) walking; the pale ghost is the reference pose]"
        "(docs/results/walk_still.png)",
        table(res), push_table(res), stress_table(res), terrain_text(res),
        *([terrain_table(res)] if terrain_table(res) else []),
        *([slope_gait_text(res)] if slope_gait_text(res) else []), summary(res),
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
