"""The walking atlas's generated text: the docs/sweeps.md block and the README's summary, from
``walk_atlas.json`` (``python -m benchmarks.readme`` puts them in place)."""

from __future__ import annotations

from typing import Any

__all__ = ["sweeps_block", "readme_block", "run_line"]


def _pct(x: Any) -> str:
    return "–" if x is None else f"{100 * x:.0f} %"


def run_line(s: dict[str, Any]) -> str:
    """How many episodes, how long, where, under what load, and whether the grid is complete."""
    run = s["run"]
    wall = run.get("wall_s")
    segs = run["segments"]
    loads = f"load average {run['load_average_before'][0]:.1f} → {run['load_average_after'][0]:.1f}"
    cpus = s["machine"]["cpu_count"]
    when = (f"in {wall / 60:.1f} min on {run['backend']} × {run['workers']} ({run['episodes_per_s']:.1f} "
            f"episodes/s) on {cpus} CPUs shared with other work ({loads}); the workers' CPU time "
            f"{run['workers_cpu_s']:.0f} s ({run['episodes_per_worker_cpu_s']:.1f} episodes per CPU second)"
            if wall else "(wall time not recorded)")
    text = (f"{s['episodes']:,} episodes of {s['grid']['duration_s']:g} s ({s['jobs']:,} jobs and "
            f"{s['twins']:,} undisturbed twins) {when}")
    if not s["complete"]:
        total = len(segs)
        spent = sum(seg["wall_s"] for seg in segs) / 60
        text += (f". **Incomplete**: the run was stopped after {spent:.0f} min in {total} "
                 f"segment{'s' if total > 1 else ''} with {s['jobs']:,} of the grid's jobs done, "
                 f"nominal robot first; `{s['command']}` runs the whole grid")
    return text


def sweeps_block(s: dict[str, Any]) -> str:
    """docs/sweeps.md: the run, the answer, and each controller's walk rate by condition family."""
    families = list(dict.fromkeys(s["families"].values()))
    pc = s["per_controller"]
    present = [f for f in families if any(pc[c]["walked_by_family"].get(f) is not None for c in pc)]
    head = "| controller | all | " + " | ".join(present) + " | fell | stalled |"
    rows = [head, "|" + "---|" * (len(present) + 4)]
    for label in s["controllers"]:
        p = pc[label]
        cells = " | ".join(_pct(p["walked_by_family"].get(f)) for f in present)
        rows.append(f"| {label} | {_pct(p['walked'])} | {cells} | {_pct(p['fell'])} | {_pct(p['stalled'])} |")
    return (f"Generated from `docs/results/walk_atlas.json`: {run_line(s)}.\n\n**{s['answer']}**\n\n"
            "Share of cells walked (a cell: condition × robot mass × sensor noise × seed):\n\n"
            + "\n".join(rows))


def readme_block(s: dict[str, Any]) -> str:
    """The README's summary: two sentences."""
    c = s["comparisons"].get("afc_vs_pd")
    text = (f"Walking atlas (`python -m benchmarks.walk_atlas`, [docs/sweeps.md](docs/sweeps.md)): "
            f"{run_line(s)}.")
    if c:
        text += (f" AFC-CA (K_in 1) walks where PD does not in {c['helps']} of {c['cells']:,} common cells "
                 f"and falls or stalls where PD walks in {c['hurts']}.")
    for key, v in s["comparisons"].items():
        if key.startswith("FP + AFC-CA"):
            text += f" Foot placement around AFC-CA: {v['helps']} cells won, {v['hurts']} lost."
    return text
