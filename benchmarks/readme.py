"""Regenerate the measured blocks of README.md and docs/*.md from the benchmark outputs in
docs/results/.

    python -m benchmarks.paper --out docs/results --no-video
    python -m benchmarks.hardware --out docs/results
    python -m benchmarks.atlas --out docs/results --fresh
    python -m benchmarks.scaling --out docs/results
    python -m benchmarks.speed --out docs/results
    python -m benchmarks.walk --out docs/results
    python -m benchmarks.tuning --out docs/results
    python -m benchmarks.render_speed --out docs/results/render_speed.json
    python -m benchmarks.soak --out docs/results/soak.json
    python -m benchmarks.rl.obs_scales; python -m benchmarks.rl.recording; python -m benchmarks.rl
    python -m benchmarks.rl.walk_rl
    python -m benchmarks.rl walk-ppo; python -m benchmarks.rl walk-residual; python -m benchmarks.rl walk-eval
    python -m benchmarks.readme

Each block between ``<!-- BEGIN name -->`` and ``<!-- END name -->`` in README.md,
benchmarks/README.md or a page of docs/ is replaced by text built from those files only; nothing
in these blocks is typed by hand. Every run-time figure the documents give is such a block, read
from the wall time the benchmark recorded in its JSON. Links into docs/ are written relative to
the file that holds the block.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from pathlib import Path
from typing import Any

from benchmarks.atlas.report import machine_share
from benchmarks.common import cli_parser

__all__ = ["main", "blocks", "fill", "fill_all", "targets"]

ROOT = Path(__file__).resolve().parent.parent


def _section(markdown: str, heading: str) -> str:
    """The body of the ``## heading`` section of a generated markdown file."""
    match = re.search(rf"^## {re.escape(heading)}\n(.*?)(?=^## |\Z)", markdown, flags=re.S | re.M)
    if match is None:
        raise ValueError(f"no section '## {heading}' in the generated report")
    return match.group(1).strip()


def _paper_block(results: dict[str, Any], report: str) -> str:
    cfg = results["config"]
    head = (f"Generated from `docs/results/results.json` (seed {results['seed']}, "
            f"{results['machine']['platform']}, {results['machine']['cpu_count']} CPUs, "
            f"wall time {results['wall_time_s']:.1f} s; scenario: {cfg['scenario']}). "
            "ATE = mean over the episode's control steps and over the five axes of |θ̄ᵢ − θᵢ| (rad).")
    return "\n\n".join([head, _section(report, "Paper vs ours (section 5)")])


def _headline_block(results: dict[str, Any]) -> str:
    """The README's one table: the paper's headline numbers beside ours, and what the pulses add."""
    paper, ours, cfg = results["paper"], results["ours"], results["config"]
    rows = {r["controller"]: r for r in results.get("comparison") or []}

    def die(label: str) -> str:
        row = rows.get(label)
        return "—" if row is None or row.get("disturbance_induced_error") is None else \
            f"{row['disturbance_induced_error']:.4f}"

    lo, hi = paper["k_in_swept"]
    lines = [
        "| quantity | paper | ours |", "|---|---|---|",
        f"| ATE, PD [rad] | {paper['ate_pd']:.4f} | {ours['ate_pd_inertia']:.4f} (gains through diag(H)), "
        f"{ours['ate_pd_direct']:.4f} (gains as N·m/rad) |",
        f"| ATE, AFC-CA [rad] | {paper['ate_afc']:.4f} | {ours['ate_afc']:.4f} (K_in = {ours['k_in']:.3f}) |",
        f"| ATE ratio AFC-CA / PD | {100 * paper['afc_over_pd']:.0f} % | "
        f"{100 * ours['afc_over_pd_inertia']:.0f} % (diag(H)), {100 * ours['afc_over_pd_direct']:.0f} % "
        "(N·m/rad) |",
        f"| optimum K_in | {paper['k_in_optimum']:g} (swept {lo:.1f}…{hi:.1f}) | {ours['k_in_optimum']:.3f} "
        f"(at the stability edge; robust choice {ours['k_in_robust']:.3f}) |",
        f"| error the pulses cause, PD (diag(H)) / AFC-CA [rad] | — | {die('PD (inertia)')} / "
        f"{die('AFC-CA')} |",
    ]
    return (f"Generated from `docs/results/results.json` (seed {results['seed']}; {cfg['scenario']}; "
            f"the file's ATE: \"{results['ate_definition']}\"; the error the pulses cause = mean "
            "|θ_pulses − θ_no pulses| of the same controller).\n\n" + "\n".join(lines))


def _hardware_block(res: dict[str, Any]) -> str:
    from benchmarks.hardware.report import summary, table

    return (f"Generated from `docs/results/hardware.json` (seed {res['seed']}; `python -m "
            f"benchmarks.hardware --out docs/results`; setup and sources in REPORT.md).\n\n"
            f"{table(res)}\n\n{summary(res)}")


def _comparison_block(results: dict[str, Any]) -> str | None:
    """Every controller side by side (benchmarks/comparison.py), from results.json."""
    from benchmarks.paper.comparison import markdown

    rows = results.get("comparison")
    if not rows:
        return None
    return ("Generated from `docs/results/results.json` (the paper's scenario, seed "
            f"{results['seed']}). ATE and disturbance-induced error (mean |θ_disturbed − θ_undisturbed| "
            "against the same run without the pulses) in rad; worst ATE over robots with masses ×0.8 "
            "and ×1.2, controllers built for the nominal one.\n\n" + markdown(rows))


def _speed_block(speed_md: str, speed: dict[str, Any]) -> str:
    body = speed_md.split("\n", 2)[2].strip() if speed_md.startswith("# ") else speed_md.strip()
    top = speed["profile_env_step_top"][:4]
    costs = ", ".join(f"`{row['function']}` {row['tottime_s'] / speed['steps'] * 1e6:.2f} µs"
                      for row in top)
    return (f"Generated from `docs/results/speed.json`.\n\n{body}\n\nTop costs of one "
            f"`env.step` (cProfile, per step): {costs}.")


def _render_block(render: dict[str, Any]) -> str:
    rows = [f"| preset ({render['width']}×{render['height']}, MUJOCO_GL={render['mujoco_gl']}) | frames/s "
            "(median) | first render [s] |", "|---|---|---|"]
    for case in render["cases"]:
        name = ("fast" if case["fast"] else "default") + (" + reference ghost" if case["ghost"] else "")
        rows.append(f"| {name} | {case['fps_median']:.1f} | {case['first_render_s']:.2f} |")
    return (f"Generated from `docs/results/render_speed.json`: fast / default = "
            f"{render['speedup_fast']:.1f}×.\n\n" + "\n".join(rows))


def _obs_scales_block(scales: dict[str, Any]) -> str:
    cases = list(scales["results"])
    rows = ["| key | unit | " + " | ".join(f"{case}: max \\|x\\|" for case in cases) + " |",
            "|---|---|" + "---|" * len(cases)]
    first = scales["results"][cases[0]]["keys"]
    for key, entry in first.items():
        cells = [f"{scales['results'][case]['keys'][key]['max_abs']:.3g}" for case in cases]
        rows.append(f"| `{key}` | {entry['unit']} | " + " | ".join(cells) + " |")
    falls = [case for case in cases if scales["results"][case]["fell"]]
    tail = f" Fell: {', '.join(falls)}." if falls else " No case fell."
    return ("Generated from `docs/results/obs_scales.json` (`python -m benchmarks.obs_scales`: one 2 s "
            f"episode per case, ideal sensors, seed {scales['seed']}).{tail}\n\n" + "\n".join(rows))


def _recording_block(rec: dict[str, Any]) -> str:
    rows = ["| wrapper | scene | wall time [s] | frames | written fps | clip [s] | file [KiB] |",
            "|---|---|---|---|---|---|---|"]
    for r in rec["results"]:
        rows.append(f"| {r['wrapper']} | {'fast' if r['render_fast'] else 'default'} | {r['wall_s']:.1f} | "
                    f"{r['frames']} | {r['written_fps']} | {r['clip_duration_s']:g} | {r['file_kib']:.0f} |")
    return (f"Generated from `docs/results/recording.json` (`python -m benchmarks.recording`; "
            f"{rec['episode']}; one run's wall clock on {rec['machine']['cpu_count']} CPUs shared with "
            "other work, GL context creation included; the ratios matter, not the seconds).\n\n"
            + "\n".join(rows))


def _rl_block(rl: dict[str, Any]) -> str:
    t, b = rl["training"], rl["budget"]
    head = (f"Generated from `docs/results/rl.json` (`python -m benchmarks.rl`, seed {rl['seed']}, "
            f"stable-baselines3 {rl['versions']['stable_baselines3']}, torch {rl['versions']['torch']}, "
            f"{rl['machine']['cpu_count']} CPUs shared with other work). Budget: {b['steps']:,} steps or "
            f"{b['wall_s']:.0f} s of training, whichever comes first, {b['n_envs']} envs; this run did "
            f"{t['steps_done']:,} steps in {t['wall_s']:.0f} s ({t['steps_per_s']:.0f} steps/s, stopped by "
            f"the {'wall-time' if t['stopped_by'] == 'wall' else 'step'} budget). Every row is one 2 s "
            "episode of the RL-ready configuration, deterministic, with the disturbance (and once without, "
            "for the disturbance-induced error).")
    rows = ["| policy | return | time up [s] | ATE [rad] | disturbance-induced error [rad] |",
            "|---|---|---|---|---|"]
    for name, r in rl["results"].items():
        up = f"{r['time_up_s']:.3f}" + (" (fell)" if r["fell"] else "")
        rows.append(f"| {name} | {r['return']:.1f} | {up} | {r['ate_rad']:.4f} | "
                    f"{r['disturbance_induced_error_rad']:.4f} |")
    curve = t["curve"]
    if curve:
        first, last = curve[0], curve[-1]
        best = max(curve, key=lambda c: c["mean_return"])
        head += (f" Training episodes: mean return {first['mean_return']:.1f} (mean length "
                 f"{first['mean_length']:.0f} steps) after {first['steps']:,} steps, "
                 f"{last['mean_return']:.1f} ({last['mean_length']:.0f} steps) at the end, best "
                 f"{best['mean_return']:.1f} at {best['steps']:,} steps.")
    ppo = rl["results"].get("PPO")
    if ppo is not None:
        others = {n: r for n, r in rl["results"].items() if n != "PPO"}
        held = [n for n, r in others.items() if not r["fell"]]
        if ppo["fell"]:
            verdict = ("Within this budget PPO does not hold the pose: it falls after "
                       f"{ppo['time_up_s']:.3f} s")
            sooner = [n for n, r in others.items() if r["fell"] and r["time_up_s"] < ppo["time_up_s"]]
            if sooner:
                verdict += f", later than {', '.join(sooner)}"
        else:
            verdict = "Within this budget PPO holds the pose for the whole 2 s"
        if held:
            verdict += f"; {', '.join(held)} hold{'s' if len(held) == 1 else ''} it"
        better = [n for n, r in others.items() if r["ate_rad"] < ppo["ate_rad"]]
        if len(better) == len(others):
            verdict += ". Every baseline tracks better than PPO while up (lower ATE)."
        elif better:
            verdict += f". {', '.join(better)} track{'s' if len(better) == 1 else ''} better (lower ATE)."
        else:
            verdict += ". PPO has the lowest ATE."
        head += " " + verdict
    return head + "\n\n" + "\n".join(rows)


def _walk_rl_block(w: dict[str, Any]) -> str:
    """The RL-ready walking configuration (benchmarks/rl/walk_rl.py): control rates, start noise,
    observation scales, and the returns of walking against falling."""
    periods = sorted({row["control_period_s"] for row in w["rates"]})
    names = list(dict.fromkeys(row["controller"] for row in w["rates"]))
    cell = {(r["controller"], r["control_period_s"]): r for r in w["rates"]}

    def up(r: dict[str, Any]) -> str:
        return f"{r['time_up_s']:.2f} s, fell" if r["fell"] else f"10 s, {r['distance_m']:.2f} m"

    rates = ["| controller | " + " | ".join(f"{p * 1e3:g} ms ({cell[names[0], p]['episode_steps']:,} steps)"
                                           for p in periods) + " |", "|---|" + "---|" * len(periods)]
    rates += [f"| {n} | " + " | ".join(up(cell[n, p]) for p in periods) + " |" for n in names]
    levels = sorted({r["reset_noise_scale"] for r in w["noise"]})
    noise = ["| controller | " + " | ".join(f"±{s:g}" for s in levels) + " |", "|---|" + "---|" * len(levels)]
    for n in names:
        rows = sorted((r for r in w["noise"] if r["controller"] == n), key=lambda r: r["reset_noise_scale"])
        noise.append(f"| {n} | " + " | ".join(f"{r['walked_10s']}/{r['seeds']}" for r in rows) + " |")
    sc = w["scales"]
    scales = [r"| key | unit | in WALK_RL_KEYS | scale (p99 \|x\|) | max \|x\| | max / scale "
              r"| clipped at ±5 |", "|---|---|---|---|---|---|---|"]
    for key, v in sc["keys"].items():
        scales.append(f"| `{key}` | {v['unit']} | {'yes' if v['in_rl_keys'] else 'no'} | "
                      f"{v['scale']:.3g} | {v['max_abs']:.3g} | {v['max_over_scale']:.3g} | "
                      f"{100 * v['clipped_share']:.2f} % |")
    policies = list(dict.fromkeys(r["policy"] for r in w["returns"]))
    ret = {(r["policy"], r["task"]): r for r in w["returns"]}
    returns = ["| policy | time up [s] | distance [m] | WalkRLTask: return | per step | WalkTask: return "
               "| per step |", "|---|---|---|---|---|---|---|"]
    for p in policies:
        a, b = ret[p, "WalkRLTask"], ret[p, "WalkTask"]
        returns.append(f"| {p} | {a['time_up_s']:.2f}{' (fell)' if a['fell'] else ''} | "
                       f"{a['distance_m']:.2f} | {a['return']:.1f} | {a['return_per_step']:.3f} | "
                       f"{b['return']:.1f} | {b['return_per_step']:.3f} |")
    return ("Generated from `docs/results/walk_rl.json` (`python -m benchmarks.rl.walk_rl`, "
            f"{w['wall_s']:.0f} s on {w['machine'].get('cpu_count', '?')} CPUs).\n\n"
            "Walking 10 s of simulated time at each control period (seed 0, no start noise):\n\n"
            + "\n".join(rates) + "\n\nWalking 10 s at 5 ms from 20 seeds of start noise "
            "(`reset_noise_scale`, rad and rad/s):\n\n" + "\n".join(noise)
            + f"\n\nObservation scales (AFC-CA on the RL-ready configuration, {sc['seeds']} seeds, "
            f"{sc['samples']:,} samples):\n\n" + "\n".join(scales)
            + "\n\nReturns on the RL-ready configuration (5 ms, seed 0), under the RL task and "
            "the default one:\n\n" + "\n".join(returns) + _margins_line(w.get("margins")))


def _rl_walk_block(r: dict[str, Any]) -> str:
    """The walking RL baselines (benchmarks/rl/walk_baselines.py): budgets, curves, the table beside
    the classical controllers on the same seeds, the push envelopes."""
    lines = []
    for which, label in (("ppo", "PPO"), ("residual", "Residual over AFC-CA")):
        t = r.get("training", {}).get(which)
        if t is None:
            lines.append(f"- **{label}**: not trained.")
            continue
        b, curve = t["budget"], t["curve"]
        text = (f"- **{label}** (stable-baselines3 {t['versions'].get('stable_baselines3', '?')}, torch "
                f"{t['versions'].get('torch', '?')}): budget {b['steps']:,} steps or {b['wall_s']:.0f} s, "
                f"{b['n_envs']} envs in a {b['vec_env']}, {b['torch_threads']} torch thread, "
                f"CPU cores: {b['cores']}; "
                f"it did {t['steps_done']:,} steps in {t['wall_s']:.0f} s ({t['steps_per_s']:.0f} steps/s, "
                f"stopped by the {'wall-time' if t['stopped_by'] == 'wall' else 'step'} budget)")
        if t.get("push_max_Ns") is not None:
            text += (f"; correction ≤ ±{100 * t['residual_fraction']:.0f} % of the motor limit, one random "
                     f"push of up to ±{t['push_max_Ns']:g} N·s per training episode")
        if curve:
            first, last = curve[0], curve[-1]
            best = max(curve, key=lambda c: c["mean_return"])
            text += (f". Training episodes: mean return {first['mean_return']:.0f} (up "
                     f"{first['mean_time_up_s']:.2f} s) after {first['steps']:,} steps, "
                     f"{last['mean_return']:.0f} (up {last['mean_time_up_s']:.2f} s, {last['full_episodes']} "
                     f"of {last['episodes']} to 10 s) at the end, best {best['mean_return']:.0f} at "
                     f"{best['steps']:,} steps")
        lines.append(text + ".")
    head = "Generated from `docs/results/rl_walk.json` (`python -m benchmarks.rl walk-ppo`, `walk-residual`, "
    head += "`walk-eval`).\n\n" + "\n".join(lines)
    if "table" not in r:
        return head
    e, g = r["episodes"], r["push_grid"]
    phases = g["phases"]
    rows = ["| policy | walked 10 s | return | time up [s] | distance [m] | speed error [m/s] | CoT "
            "| largest push upright, forward / backward [N·s] |", "|---|---|---|---|---|---|---|---|"]
    for name, row in r["table"].items():
        scans = r["pushes"].get(name, {})
        if scans:
            fwd = "/".join(f"{scans[f'forward@{p:g}']['value']:g}" for p in phases)
            back = "/".join(f"{scans[f'backward@{p:g}']['value']:g}" for p in phases)
            push = f"{fwd} · {back}"
        else:
            push = "not scanned (falls unpushed)"
        cot = "—" if row["mean_cost_of_transport"] is None else f"{row['mean_cost_of_transport']:.3f}"
        rows.append(f"| {name} | {row['walked_10s']}/{len(row['episodes'])} | {row['mean_return']:.1f} | "
                    f"{row['mean_time_up_s']:.2f} | {row['mean_distance_m']:.2f} | "
                    f"{row['mean_speed_error_mps']:.3f} | {cot} | {push} |")
    cols = [f"{d} @ {100 * p:g} %" for p in phases for d in ("forward", "backward")]
    marks = ["| policy | " + " | ".join(cols) + " |", "|---|" + "---|" * (2 * len(phases))]
    for name, scans in r["pushes"].items():
        if scans:
            marks.append(f"| {name} | " + " | ".join(
                f"{scans[f'{d}@{p:g}']['value']:g} ({scans[f'{d}@{p:g}']['marks']})"
                for p in phases for d in ("forward", "backward")) + " |")
    verdicts = []
    ppo = r["table"].get("PPO")
    if ppo is not None:
        best = max(ppo["episodes"], key=lambda x: x["time_up_s"])
        verdicts.append(f"PPO walks the 10 s from {ppo['walked_10s']} of {len(ppo['episodes'])} seeds"
                        + ("" if ppo["walked_10s"] else f" (longest up: {best['time_up_s']:.2f} s, "
                           f"{best['distance_m']:.2f} m)"))
    res, afc = r["table"].get("AFC-CA + residual"), r["table"].get("AFC-CA")
    if res is not None and afc is not None:
        verdicts.append(f"the residual policy walks from {res['walked_10s']} of {len(res['episodes'])} seeds "
                        f"(AFC-CA alone: {afc['walked_10s']})")
        a, b = r["pushes"].get("AFC-CA", {}), r["pushes"].get("AFC-CA + residual", {})
        if a and b:
            up = [k for k in a if b[k]["value"] > a[k]["value"]]
            down = [k for k in a if b[k]["value"] < a[k]["value"]]
            named = {key: f" ({', '.join(v)})" if v else "" for key, v in (("up", up), ("down", down))}
            verdicts.append(f"against pushes it holds a larger push than AFC-CA alone in {len(up)} of "
                            f"{len(a)} scans{named['up']}, a smaller one in {len(down)}{named['down']}")
    if verdicts:
        head += "\n\n" + "; ".join(verdicts)[0].upper() + "; ".join(verdicts)[1:] + "."
    grid, at = g["impulses_Ns"], ", ".join(f"{100 * p:g}" for p in phases)
    seeds = f"{e['seeds'][0]}–{e['seeds'][-1]}" if len(e["seeds"]) > 1 else f"{e['seeds'][0]}"
    return (head + f"\n\nThe same episodes for every row: seeds {seeds} of start "
            f"noise (±{e['reset_noise_scale']:g}), {e['seconds']:g} s at {1e3 * e['control_period_s']:g} ms, "
            f"return under {e['task']}, means over the seeds (CoT over the walks that stayed up; speed error "
            f"|mean speed − {e['target_speed_mps']:.3f} m/s|). Pushes: the walking benchmark's grid "
            f"({grid[0]:g}, {grid[1] if len(grid) > 1 else grid[0]:g}, … {grid[-1]:g} N·s over "
            f"{1e3 * g['duration_s']:g} ms at {at} % of step {g['step']}, "
            f"{g['after_s']:g} s after, from below, {g['lookahead']} past the first fall) on "
            f"{g['configuration']}, seed {g['seed']}; the value at {at} % "
            "(every smaller push walked or stalled upright).\n\n" + "\n".join(rows)
            + "\n\nEach scan's cells (W walked, S stalled, F fell), from the smallest push:\n\n"
            + "\n".join(marks))


def _margins_line(m: dict[str, Any] | None) -> str:
    if m is None:
        return ""
    held = all(r["all_others_fell"] for r in m["rows"]) and not any(r["walking_fell"] for r in m["rows"])
    what = ("AFC-CA walks from every seed and every falling policy falls" if held
            else "not every seed separated walking from falling (see the JSON)")
    return (f"\n\nOver seeds 0–{m['seeds'] - 1} of start noise, under the RL task: {what}; walking "
            f"earns at least {m['min_episode_ratio']:.1f}× the best falling policy's return per episode "
            f"and {m['min_step_ratio']:.2f}× (+{m['min_step_gap']:.2f}) its return per step.")


def _atlas_block(atlas: dict[str, Any]) -> str:
    c, run = atlas["counts"], atlas["run"]
    rows = ["| motors | filter on Q′ | K_in ≥ 2× better than PD in every condition | K_in ≥ 2× better most "
            "often | worst-case-best K_in: conditions it fails / worst DIE where it survives [rad] |",
            "|---|---|---|---|---|"]
    for act in atlas["actuators"]:
        for label, f in atlas["per_filter"].items():
            a = f["by_actuators"][act]
            mw, rb = a["most_wins"], a["robust_best"]
            best = "none" if rb["k_in"] is None else (
                f"{rb['k_in']:.3g}: {rb['failed_conditions']} of {rb['conditions']} / {rb['worst_die']:.4f}")
            rows.append(f"| {act} | {label} | {a['wins_everywhere_text']} | {mw['k_in']:.3g} "
                        f"({100 * mw['win_fraction']:.0f} %) | {best} |")
    pd_fell = ", ".join(f"{n} of the {act} motors' conditions"
                        for act, n in atlas["pd"]["fell_by_actuators"].items())
    head = (f"Generated from `docs/results/atlas.json`: {c['episodes']:,} episodes ({c['jobs']:,} jobs and "
            f"their undisturbed twins) in {run['wall_s'] / 60:.1f} min on {run['backend']} × "
            f"{run['workers']} ({run['episodes_per_s']:.0f} episodes/s) on {atlas['machine']['cpu_count']} "
            f"CPUs (load average {run['load_average_before'][0]:.1f} → "
            f"{run['load_average_after'][0]:.1f}; {machine_share(run)})."
            + (f" Its workers' CPU time, {run['cpu_s']:.0f} s, is ≈ "
               f"{run['cpu_s'] / run['workers'] / 60:.1f} min on {run['workers']} cores of their own (an "
               "estimate from the CPU time)."
               if run.get("cpu_s") is not None and run["cpu_s"] == run["cpu_s"] else "")
            + f" PD fails in {pd_fell}.")
    return f"{head}\n\n**{atlas['headline']}**\n\n" + "\n".join(rows)


def _scaling_block(sc: dict[str, Any]) -> str:
    best = sc["best"]
    rows = ["| backend | 1 worker [episodes/s] | 2 workers [episodes/s] | speed-up | cores the run got "
            "(1 / 2 workers) | episodes per CPU second (1 / 2 workers) |", "|---|---|---|---|---|---|"]
    for backend in ("processes", "ray"):
        if f"{backend}:1" in best:
            one, two = best[f"{backend}:1"], best[f"{backend}:2"]
            rows.append(f"| {backend} | {one['episodes_per_s']:.1f} | {two['episodes_per_s']:.1f} | "
                        f"{sc['speedup_2_workers'][backend]:.2f}× | {one['cores_used']:.2f} / "
                        f"{two['cores_used']:.2f} | {one['episodes_per_cpu_s']:.1f} / "
                        f"{two['episodes_per_cpu_s']:.1f} |")
    per_cpu = [run["episodes_per_cpu_s"] for run in best.values()]
    spread = (max(per_cpu) - min(per_cpu)) / (sum(per_cpu) / len(per_cpu))
    text = (f"Generated from `docs/results/scaling.json`: {sc['jobs']} atlas jobs ({sc['chunks']} chunks "
            f"of {sc['chunk_size']}), fastest of {sc['repeats']} interleaved runs, load average "
            f"{sc['load_average_before'][0]:.1f} → {sc['load_average_after'][0]:.1f} on "
            f"{sc['machine']['cpu_count']} CPUs.\n\n" + "\n".join(rows)
            + f"\n\nEpisodes per CPU second stay within {100 * spread:.0f} % of each other over both "
            "backends and worker counts: splitting the work over workers costs at most that; the wall-clock "
            "speed-ups are the share of the two cores each run got from a machine shared with other "
            "work (the cores-used column), not a property of the backends.")
    if "ray" in sc:
        r, p = sc["ray"], sc["projection"]
        text += (f"\n\nRay's per-task overhead: {1e3 * r['task_overhead_s']:.2f} ms per task in a stream "
                 f"({1e3 * r['task_round_trip_s']:.2f} ms for one task's round trip) against "
                 f"{r['batch_compute_s']:.2f} s of compute per batch "
                 f"({100 * r['overhead_over_compute']:.2f} %). Starting a local instance took "
                 f"{r['init_s_min']:.1f} s.\n\n"
                 "**Projection** (arithmetic on these numbers, not a measurement): a "
                 f"{p['episodes']:,}-episode atlas on {p['cores']} cores, each as fast as a CPU second of "
                 "this machine's, "
                 f"is {p['chunks']:,} chunks in {p['waves']} waves of {p['chunk_s']:.2f} s, "
                 f"≈ {p['wall_s'] / 60:.0f} min ({p['episodes_per_s']:,.0f} episodes/s; the task overhead "
                 f"is {100 * p['overhead_fraction']:.2f} % of it).")
    return text


def blocks(results_dir: Path) -> dict[str, str]:
    """Block name → generated markdown."""
    out: dict[str, str] = {}
    results_file = results_dir / "results.json"
    if results_file.exists():
        out["headline"] = _headline_block(json.loads(results_file.read_text()))
        out["paper"] = _paper_block(json.loads(results_file.read_text()),
                                    (results_dir / "REPORT.md").read_text())
        comparison = _comparison_block(json.loads(results_file.read_text()))
        if comparison is not None:
            out["comparison"] = comparison
    hardware_file = results_dir / "hardware.json"
    if hardware_file.exists():
        out["hardware"] = _hardware_block(json.loads(hardware_file.read_text()))
    walk_file = results_dir / "walk.json"
    if walk_file.exists():
        from benchmarks.walk.report import gait_terrain_block, readme_block, terrain_cost_text

        out["walking"] = readme_block(json.loads(walk_file.read_text()))
        out["walking_terrain"] = gait_terrain_block(json.loads(walk_file.read_text()))
        cost = terrain_cost_text(json.loads(walk_file.read_text()))
        if cost:
            out["walking_terrain_cost"] = cost
    stepping_file = results_dir / "stepping.json"
    if stepping_file.exists():
        from benchmarks.stepping.report import readme_block as stepping_block

        out["stepping"] = stepping_block(json.loads(stepping_file.read_text()))
    speed_file = results_dir / "speed.json"
    if speed_file.exists():
        out["speed"] = _speed_block((results_dir / "SPEED.md").read_text(),
                                    json.loads(speed_file.read_text()))
    render_file = results_dir / "render_speed.json"
    if render_file.exists():
        out["render"] = _render_block(json.loads(render_file.read_text()))
    soak_file = results_dir / "soak.json"
    if soak_file.exists():
        soak = json.loads(soak_file.read_text())
        out["soak"] = (
            f"Generated from `docs/results/soak.json`: {soak['steps']:,} steps ({soak['episodes']} "
            f"episodes, {soak['terminated_episodes']} terminated, mean ATE {soak['mean_ate_rad']:.4f} "
            f"rad) in {soak['wall_s']:.1f} s ({soak['us_per_step']:.1f} µs/step with the PD law, "
            f"sensor noise and Gymnasium's wrappers). RSS {soak['rss_start_mib']:.1f} MiB after the "
            f"first episode, {soak['rss_end_mib']:.1f} MiB at the end; peak RSS "
            f"{soak['peak_rss_start_mib']:.1f} → {soak['peak_rss_end_mib']:.1f} MiB.")
    for name, builder in (("obs_scales", _obs_scales_block), ("recording", _recording_block),
                          ("rl", _rl_block), ("walk_rl", _walk_rl_block), ("rl_walk", _rl_walk_block)):
        path = results_dir / f"{name}.json"
        if path.exists():
            out[name] = builder(json.loads(path.read_text()))
    atlas_file = results_dir / "atlas.json"
    if atlas_file.exists():
        out["atlas"] = _atlas_block(json.loads(atlas_file.read_text()))
    walk_atlas_file = results_dir / "walk_atlas.json"
    if walk_atlas_file.exists():
        from benchmarks.walk_atlas.report import readme_block as walk_atlas_readme
        from benchmarks.walk_atlas.report import sweeps_block as walk_atlas_sweeps

        walk_atlas = json.loads(walk_atlas_file.read_text())
        out["walk_atlas"] = walk_atlas_sweeps(walk_atlas)
        out["walk_atlas_summary"] = walk_atlas_readme(walk_atlas)
    scaling_file = results_dir / "scaling.json"
    if scaling_file.exists():
        out["scaling"] = _scaling_block(json.loads(scaling_file.read_text()))
    planning_file = results_dir / "sweep_planning.json"
    if planning_file.exists():
        from benchmarks.sweep_scaling import report_block

        out["sweep_planning"] = report_block(json.loads(planning_file.read_text()))
    audit_file = results_dir / "sweep_audit.json"
    if audit_file.exists():
        from benchmarks.sweep_audit import report_block as audit_block

        out["sweep_audit"] = audit_block(json.loads(audit_file.read_text()))
    runtimes = _runtime_rows(results_dir)
    if runtimes:
        out["runtimes"] = _runtimes_block(runtimes)
    if results_file.exists():
        out["paper_runtime"] = _paper_runtime(json.loads(results_file.read_text()))
    return out


def _runtime_rows(results_dir: Path) -> list[dict[str, Any]]:
    """One row per benchmark whose JSON records its wall time: the command, what ran, the seconds."""
    specs = [  # (file, command, what the recorded time covers, wall time, quick?)
        ("results.json", "python -m benchmarks.paper",
         lambda d: "the whole run" + (", video included" if d.get("video") else ", without the video"),
         lambda d: d["wall_time_s"], lambda d: d["config"]["quick"]),
        ("hardware.json", "python -m benchmarks.hardware", lambda d: "the whole run",
         lambda d: d["wall_time_s"], lambda d: d["config"]["quick"]),
        ("walk.json", "python -m benchmarks.walk",
         lambda d: "the simulations (figure and video not included)",
         lambda d: d["wall_time_s"], lambda d: d["quick"]),
        ("stepping.json", "python -m benchmarks.stepping",
         lambda d: "the simulations: the span of its unit cache, written by several processes on a shared "
         "machine" if d.get("cache") else f"the simulations, {d.get('jobs', 1)} processes",
         lambda d: d["cache"]["span_s"] if d.get("cache") else d["wall_time_s"], lambda d: d["quick"]),
        ("tuning.json", "python -m benchmarks.tuning", lambda d: "the whole run",
         lambda d: d["wall_time_s"], lambda d: d["quick"]),
        ("atlas.json", "python -m benchmarks.atlas",
         lambda d: f"the sweep, {d['run']['backend']} × {d['run']['workers']}",
         lambda d: d["run"]["wall_s"], lambda d: d["run"]["quick"]),
        ("walk_atlas.json", "python -m benchmarks.walk_atlas",
         lambda d: f"the sweep, {d['run']['backend']} × {d['run']['workers']}"
         + ("" if d["complete"] else f", stopped at {d['jobs']:,} of its jobs"),
         lambda d: d["run"]["wall_s"], lambda d: d["run"]["quick"]),
        ("speed.json", "python -m benchmarks.speed", lambda d: "the whole run",
         lambda d: d["wall_time_s"], lambda d: d["quick"]),
        ("soak.json", "python -m benchmarks.soak", lambda d: f"{d['steps']:,} steps",
         lambda d: d["wall_s"], lambda d: False),
        ("rl.json", "python -m benchmarks.rl", lambda d: "the training (its wall-time budget)",
         lambda d: d["training"]["wall_s"], lambda d: False),
        ("walk_rl.json", "python -m benchmarks.rl.walk_rl", lambda d: "the whole run",
         lambda d: d["wall_s"], lambda d: False),
        ("rl_walk.json", "python -m benchmarks.rl walk-eval",
         lambda d: "the evaluation (training: its budgets)", lambda d: d["evaluation"]["wall_s"],
         lambda d: d["evaluation"]["quick"]),
    ]
    rows = []
    for name, command, what, wall, quick in specs:
        path = results_dir / name
        if not path.exists():
            continue
        data = json.loads(path.read_text())
        cpus = data.get("machine", {}).get("cpu_count") if isinstance(data.get("machine"), dict) else None
        rows.append({"file": name, "command": command + (" --quick" if quick(data) else ""),
                     "what": what(data), "wall_s": float(wall(data)), "cpus": cpus})
    return rows


def _duration(seconds: float) -> str:
    return f"{seconds:.1f} s" if seconds < 120 else f"{seconds:.0f} s ({seconds / 60:.1f} min)"


def _runtimes_block(rows: list[dict[str, Any]]) -> str:
    lines = ["| command | recorded in | wall time | what it covers | CPUs |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| `{r['command']}` | `docs/results/{r['file']}` | {_duration(r['wall_s'])} | "
                     f"{r['what']} | {r['cpus'] if r['cpus'] is not None else '—'} |")
    return ("Generated from the wall time each benchmark records in its JSON (one run each, on a "
            "machine shared with other work).\n\n"
            + "\n".join(lines))


def _paper_runtime(results: dict[str, Any]) -> str:
    m = results["machine"]
    video = "with the video" if results.get("video") else "without the video"
    return (f"The committed run (`docs/results/results.json`) took {_duration(results['wall_time_s'])} "
            f"on {m['cpu_count']} CPUs with {m.get('workers', 1)} worker processes, {video}.")


def targets(root: Path = ROOT) -> list[Path]:
    """The documents that hold generated blocks: README.md, benchmarks/README.md, docs/*.md."""
    return [root / "README.md", root / "benchmarks" / "README.md", *sorted((root / "docs").glob("*.md"))]


_LINK = re.compile(r"\]\((docs/[^)\s]+)\)")


def _relink(text: str, where: Path, root: Path) -> str:
    """Markdown link targets under docs/ made relative to the folder of the file ``where``."""
    base = where.parent

    def repl(match: re.Match[str]) -> str:
        return "](" + os.path.relpath(root / match.group(1), base).replace(os.sep, "/") + ")"

    return _LINK.sub(repl, text)


def fill(text: str, generated: dict[str, str], where: Path | None = None, root: Path = ROOT) -> str:
    """``text`` with each of its generated blocks replaced by the current one (links relative to
    ``where``). A block of ``text`` with no generated counterpart raises ``ValueError``."""
    for name in re.findall(r"<!-- BEGIN (\S+) -->", text):
        if name not in generated:
            raise ValueError(f"{where or 'the text'} has a block '{name}' that nothing generates")
    for name, body in generated.items():
        begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
        pattern = re.compile(rf"{re.escape(begin)}.*?{re.escape(end)}", flags=re.S)
        if where is not None:
            body = _relink(body, where, root)
        block = f"{begin}\n{body}\n{end}"
        text = pattern.sub(lambda _match, block=block: block, text)
    return text


def fill_all(generated: dict[str, str], root: Path = ROOT) -> dict[Path, str]:
    """Every target document as it must read; each generated block must land in one at least."""
    out = {path: fill(path.read_text(), generated, path, root) for path in targets(root) if path.exists()}
    placed = {name for text in out.values() for name in re.findall(r"<!-- BEGIN (\S+) -->", text)}
    missing = sorted(set(generated) - placed)
    if missing:
        raise ValueError(f"no document holds the generated blocks {missing}")
    return out


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.readme",
                    "Regenerate the measured blocks of README.md, benchmarks/README.md and docs/*.md from\n"
                    "the benchmark outputs in --results.")
    ap.add_argument("--results", type=Path, default=Path("docs/results"),
                    help="folder of the benchmark outputs (relative: to the repository root)")
    return ap


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    results = args.results if args.results.is_absolute() else ROOT / args.results
    generated = blocks(results)
    for path, text in fill_all(generated).items():
        if path.read_text() != text:
            path.write_text(text)
            print(f"updated {path.relative_to(ROOT)}", file=sys.stderr)
    print(f"blocks: {', '.join(sorted(generated))}", file=sys.stderr)


if __name__ == "__main__":
    main()
