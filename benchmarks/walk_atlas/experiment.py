"""The walking robustness atlas: which controller keeps ``Biped5Walk-v0`` walking, and where does
AFC-CA's estimate help or hurt the walking robot?

    python -m benchmarks.walk_atlas --out docs/results          # the full atlas (> 10,000 episodes)
    python -m benchmarks.walk_atlas --quick --out /tmp/wa       # CI: a small grid, the same outputs

The sweep (walking jobs of :mod:`biped_env.experiments.walking`, each episode 5 s at 1 kHz from the
gait's fixed point, the sweep library's processes backend with 2 workers by default):

- controllers (``from_env`` defaults): PD, AFC-CA at K_in 0.5, 1.0 (its default), 1.5 and 2.0,
  computed torque, sliding mode, DOB, ADRC, TDC, and PD and AFC-CA (K_in 1.0) inside the ALIP
  foot-placement layer (``controllers.FootPlacement``: kinds ``fp+pd``, ``fp+afc``);
- plant mismatch: the robot's masses and inertias × 0.8, 0.9, 1.0, 1.1, 1.2 (the controllers keep
  the nominal robot's constants);
- sensor noise: off, ``REALISTIC_NOISE``, 3 × it;
- conditions: undisturbed on flat ground; torso pushes (20 ms, as the walking benchmark's)
  forward 2, 4, 8 N·s and backward 4, 12, 24 N·s at phases 0.25, 0.5, 0.75 of step 2; the paper's
  pulses (period 0.5 s, 10 % duty, all axes) at 2.5, 5, 10 N·m; band-limited torque noise (5 Hz)
  at 4, 8, 16 N·m rms; slopes −8°, −4°, +2°, +4° (the flat gait); a step of −3 cm and +3 cm at
  x = 1.5 m; rough ground 2 cm and 4 cm (wavelength 0.5 m); the library's gaits at 0.5 and
  1.0 m/s on flat ground;
- seeds: 0 and 1 where anything is random (sensor noise, torque noise, rough ground), 0 alone
  where the episode is deterministic (its seeds would repeat it bit for bit).

Each disturbed job's undisturbed twin is the undisturbed job of its controller, model and seed
(one episode shared by all of them), so the table holds the phase-aligned deviation from it.
Jobs are listed nominal first (mass × 1.0, no sensor noise), so that a run cut short has every
controller on the nominal robot.

Outputs in ``--out``: ``walk_atlas.parquet`` (one record per job; rerunning resumes from it),
``walk_atlas.json`` (``"episodes"``, the summary, the answer paragraph, timing, load, machine,
versions) and the figures ``walk_atlas_walks.png`` (where each controller walks) and
``walk_atlas_afc.png`` (AFC-CA against PD, and stepping against not).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks.common import cli_parser, jsonable, machine, versions
from biped_env.experiments import SweepInterrupted, WalkScenario, job, load_records, run, to_frame

__all__ = ["FULL", "QUICK", "CONTROLLERS", "conditions", "atlas_jobs", "main", "COMMAND"]

METRICS_DISTURBED = ("tracking", "effort", "disturbance")
METRICS_PLAIN = ("tracking", "effort")
# (label, kind, params): the controllers of the atlas.
CONTROLLERS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("PD", "pd", {}),
    ("AFC-CA K_in 0.5", "afc", {"k_in": 0.5}),
    ("AFC-CA K_in 1", "afc", {"k_in": 1.0}),
    ("AFC-CA K_in 1.5", "afc", {"k_in": 1.5}),
    ("AFC-CA K_in 2", "afc", {"k_in": 2.0}),
    ("CT", "ct", {}),
    ("SMC", "smc", {}),
    ("DOB", "dob", {}),
    ("ADRC", "adrc", {}),
    ("TDC", "tdc", {}),
    ("FP + PD", "fp+pd", {}),
    ("FP + AFC-CA", "fp+afc", {"k_in": 1.0}),
)
# The AFC-CA the answer compares with PD (its default K_in), and the stepping pairs.
AFC_LABEL, PD_LABEL = "AFC-CA K_in 1", "PD"
STEPPING_PAIRS = (("FP + PD", "PD"), ("FP + AFC-CA", "AFC-CA K_in 1"))

FULL: dict[str, Any] = {
    "duration_s": 5.0,
    "mass_scale": [1.0, 0.8, 0.9, 1.1, 1.2],
    "noise": [0.0, 1.0, 3.0],
    "push_forward_Ns": [2.0, 4.0, 8.0],
    "push_backward_Ns": [4.0, 12.0, 24.0],
    "push_phases": [0.25, 0.5, 0.75],
    "push_step": 2,
    "push_duration_s": 0.02,
    "pulses_Nm": [2.5, 5.0, 10.0],
    "torque_noise_Nm": [4.0, 8.0, 16.0],
    "torque_noise_bandwidth_Hz": 5.0,
    "slopes_deg": [-8.0, -4.0, 2.0, 4.0],
    "steps_m": [-0.03, 0.03],
    "step_at_m": 1.5,
    "rough_m": [0.02, 0.04],
    "rough_wavelength_m": 0.5,
    "gaits_mps": [0.5, 1.0],
    "seeds": [0, 1],
    "controllers": [label for label, _, _ in CONTROLLERS],
}
QUICK: dict[str, Any] = {
    **FULL,
    "duration_s": 1.5,
    "mass_scale": [1.0, 1.2],
    "noise": [0.0, 1.0],
    "push_forward_Ns": [8.0],
    "push_backward_Ns": [24.0],
    "push_phases": [0.5],
    "push_step": 1,
    "pulses_Nm": [10.0],
    "torque_noise_Nm": [16.0],
    "slopes_deg": [4.0],
    "steps_m": [],
    "rough_m": [0.04],
    "gaits_mps": [],
    "seeds": [0, 1],
    "controllers": ["PD", "AFC-CA K_in 1", "FP + AFC-CA"],
}
COMMAND = "python -m benchmarks.walk_atlas --out docs/results --fresh"


def conditions(axes: dict[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    """(label, family, WalkScenario fields) of every condition of one robot (mass, noise)."""
    out: list[tuple[str, str, dict[str, Any]]] = [("undisturbed", "undisturbed", {})]
    push = {"disturbance": "push", "push_step": axes["push_step"], "push_duration": axes["push_duration_s"]}
    for phase in axes["push_phases"]:
        for j in axes["push_forward_Ns"]:
            out.append((f"push +{j:g} N·s @{phase:g}", "push forward",
                        {**push, "impulse": j, "push_phase": phase}))
        for j in axes["push_backward_Ns"]:
            out.append((f"push −{j:g} N·s @{phase:g}", "push backward",
                        {**push, "impulse": -j, "push_phase": phase}))
    for a in axes["pulses_Nm"]:
        out.append((f"pulses {a:g} N·m", "pulses", {"disturbance": "paper", "amplitude": a}))
    for a in axes["torque_noise_Nm"]:
        out.append((f"torque noise {a:g} N·m", "torque noise",
                    {"disturbance": "noise", "amplitude": a, "bandwidth": axes["torque_noise_bandwidth_Hz"]}))
    for d in axes["slopes_deg"]:
        out.append((f"slope {d:+g}°", "slope", {"terrain": "slope", "slope": d}))
    for h in axes["steps_m"]:
        out.append((f"step {h * 100:+g} cm", "step", {"terrain": "steps", "step_height": h,
                                                      "step_at": axes["step_at_m"]}))
    for a in axes["rough_m"]:
        out.append((f"rough {a * 100:g} cm", "rough", {"terrain": "rough", "rough_amplitude": a,
                                                       "rough_wavelength": axes["rough_wavelength_m"]}))
    for v in axes["gaits_mps"]:
        out.append((f"gait {v:g} m/s", "gait", {"gait": v}))
    return out


def _random(fields: dict[str, Any], noise: float) -> bool:
    """Whether an episode of these conditions draws anything (else its seeds repeat it)."""
    return bool(noise) or fields.get("disturbance") == "noise" or fields.get("terrain") == "rough"


def atlas_jobs(axes: dict[str, Any]) -> list:
    """The atlas's jobs, nominal robot first; each job's label is its controller's label."""
    chosen = [c for c in CONTROLLERS if c[0] in axes["controllers"]]
    jobs = []
    conds = conditions(axes)
    for mass in axes["mass_scale"]:
        for noise in axes["noise"]:
            for name, _family, fields in conds:
                disturbed = fields.get("disturbance", "none") != "none"
                # the undisturbed job is named as the twins are, so that it *is* their twin
                scenario = WalkScenario(name=name if disturbed or fields else "undisturbed",
                                        duration=axes["duration_s"], plant_mass_scale=mass, noise=noise,
                                        **fields)
                seeds = axes["seeds"] if _random(fields, noise) else axes["seeds"][:1]
                for seed in seeds:
                    for label, kind, params in chosen:
                        jobs.append(job(kind, scenario, seed, label=label,
                                        metrics=METRICS_DISTURBED if disturbed else METRICS_PLAIN, **params))
    return jobs


def _alarm(signum, frame) -> None:
    raise KeyboardInterrupt  # the sweep stops its workers and saves what finished (SweepInterrupted)


def _stop_after(minutes: float | None, previous: Any = None) -> Any:
    """Interrupt this process (as Ctrl-C) after ``minutes``; None: cancel, restoring ``previous``."""
    if minutes is None:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        if previous is not None:
            signal.signal(signal.SIGALRM, previous)
        return None
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, 60.0 * minutes)
    return old


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.walk_atlas",
                    "The walking robustness atlas: eleven controllers walking Biped5Walk-v0 under plant\n"
                    "mismatch, sensor noise, pushes, pulses, torque noise, terrain and other gaits. Writes\n"
                    "walk_atlas.parquet (resumable), walk_atlas.json and the figures.")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    ap.add_argument("--quick", action="store_true", help="the small grid (for CI), the same outputs")
    ap.add_argument("--backend", choices=("serial", "processes", "ray"), default="processes",
                    help="where the batches run")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="worker processes or Ray CPUs (min(2, CPU count) here)")
    ap.add_argument("--address", default=None, help="ray: an existing cluster's address")
    ap.add_argument("--chunk-size", type=int, default=None, help="jobs per batch (default: the library's)")
    ap.add_argument("--fresh", action="store_true", help="discard an existing table instead of resuming")
    ap.add_argument("--analyse-only", action="store_true",
                    help="re-analyse the table in --out (keep the JSON's run record) without running jobs")
    ap.add_argument("--max-minutes", type=float, default=None,
                    help="stop the sweep after this long, keep what finished (a rerun resumes), analyse it")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    from benchmarks.walk_atlas.analysis import summarize
    from benchmarks.walk_atlas.figures import plot_afc, plot_walks

    args = build_parser().parse_args(argv)
    axes = QUICK if args.quick else FULL
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    table = out / "walk_atlas.parquet"
    if args.fresh:
        table.unlink(missing_ok=True)
        (out / "walk_atlas.parquet.journal.jsonl").unlink(missing_ok=True)
    jobs = atlas_jobs(axes)
    segments_file = out / "walk_atlas.parquet.runs.json"  # the timed runs of this table (resumes)
    if args.fresh:
        segments_file.unlink(missing_ok=True)
    segments = json.loads(segments_file.read_text()) if segments_file.exists() else []
    if args.analyse_only:
        frame = to_frame(load_records(table))
    else:
        done_before = len(load_records(table))
        load_before = os.getloadavg()
        start, cpu_start = time.perf_counter(), os.times()
        kwargs = {} if args.chunk_size is None else {"chunk_size": args.chunk_size}
        previous = _stop_after(args.max_minutes)
        interrupted = False
        try:
            frame = run(jobs, args.backend, workers=args.workers, address=args.address, out=table,
                        progress=not args.no_progress, desc="walk atlas", **kwargs)
        except SweepInterrupted as err:  # --max-minutes (or Ctrl-C): analyse what was saved
            print(err.message, file=sys.stderr)
            frame, interrupted = to_frame(load_records(table)), True
        finally:
            _stop_after(None, previous)
        wall = time.perf_counter() - start
        end = os.times()
        segments.append({
            "wall_s": wall, "jobs_before": done_before, "jobs_after": len(frame), "interrupted": interrupted,
            "backend": args.backend, "workers": args.workers,
            "process_cpu_s": (end.children_user + end.children_system) - (cpu_start.children_user
                                                                          + cpu_start.children_system),
            "load_average_before": list(load_before), "load_average_after": list(os.getloadavg())})
        segments_file.write_text(json.dumps(segments, indent=1))
    if not segments:
        raise SystemExit(f"{out}: no timed run of this table to analyse (run it first)")
    fresh = [s for s in segments if s["jobs_before"] == 0]
    batches = frame.dropna(subset=["batch_cpu_s"]).drop_duplicates(["batch_wall_s", "batch_cpu_s"])
    wall = sum(s["wall_s"] for s in segments[segments.index(fresh[-1]):]) if fresh else None
    run_record = {
        "backend": segments[-1]["backend"], "workers": segments[-1]["workers"], "quick": args.quick,
        "wall_s": wall, "segments": segments,
        "workers_cpu_s": float(batches["batch_cpu_s"].sum()),
        "load_average_before": segments[0]["load_average_before"],
        "load_average_after": segments[-1]["load_average_after"],
        "command": COMMAND.replace("--out docs/results", f"--out {out}") + (" --quick" if args.quick else ""),
    }
    summary = summarize(frame, axes, [(label, family) for label, family, _ in conditions(axes)])
    run_record["episodes_per_s"] = summary["episodes"] / wall if (wall := run_record["wall_s"]) else None
    run_record["episodes_per_worker_cpu_s"] = summary["episodes"] / run_record["workers_cpu_s"]
    summary["run"] = run_record
    summary["complete"] = summary["jobs"] >= len(jobs)  # False: a run cut short (rerun to resume)
    summary["grid"] = axes
    summary["command"] = COMMAND + (" --quick" if args.quick else "")
    summary["versions"] = versions()
    summary["machine"] = machine()
    figures = [plot_walks(summary, out / "walk_atlas_walks.png"),
               plot_afc(summary, out / "walk_atlas_afc.png")]
    summary["figures"] = [p.name for p in figures]
    (out / "walk_atlas.json").write_text(json.dumps(jsonable(summary), indent=1))
    print(summary["answer"])
    print(f"{summary['episodes']} episodes ({summary['jobs']} jobs + {summary['twins']} twins) in "
          f"{sum(s['wall_s'] for s in segments):.1f} s on {run_record['backend']} × {run_record['workers']}; "
          f"load average "
          f"{run_record['load_average_before'][0]:.1f} → {run_record['load_average_after'][0]:.1f}")
    return summary


if __name__ == "__main__":
    main()
