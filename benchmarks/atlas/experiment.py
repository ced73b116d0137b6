"""The robustness atlas: where does AFC-CA beat PD, and by how much, when the world is not the paper's?

    python -m benchmarks.atlas --out docs/results            # the full atlas (> 10,000 episodes)
    python -m benchmarks.atlas --quick --out /tmp/atlas      # CI: a small grid, the same outputs

The sweep (every combination, each episode 2 s at 1 kHz):

- AFC-CA's K_in (20 values, log-spaced) × the filter on Q′ (off, 10 ms, 20 ms);
- plant mismatch: the robot's link masses and inertias × 0.7 … 1.3 (7 values) while every
  controller keeps the nominal robot's constants;
- sensor noise: off, ``REALISTIC_NOISE``, 3 × ``REALISTIC_NOISE`` (every noise std and quantum ×3);
- motors: the paper's (direct drive, no torque limit) and RABBIT-class (``actuators="rabbit"``:
  gear 50, 150 N·m peak joint torque, friction, current lag);
- disturbance: the paper's pulses (50 N·m, 0.5 s period, 10 % duty), a 50 N·m 2 Hz sinusoid,
  band-limited torque noise (20 N·m rms, 5 Hz), a 200 N torso push for 0.1 s at 0.5 s;
- seeds 0, 1, 2: the reset draws the start pose within ±0.01 rad of home on every axis, and the
  seed drives the sensor and torque noise;
- the PD baseline (inertia reading, the same outer loop without the AFC loop) on the same grid.

Every cell tracks the paper's target θ̄ along a minimum-jerk path over 1 s
(``biped_env.world.references.MinimumJerk``), in both motor sets: under the RABBIT-class limit the
paper's step is infeasible (both controllers let the robot fall within 0.6 s), and one reference
for both keeps the motor axis a single factor. Each job runs with an undisturbed twin (same
controller, model, noise and seed, no disturbance), so the table holds the disturbance-induced
error (DIE, mean |θ_disturbed − θ_undisturbed|, rad) beside the ATE.

Outputs in ``--out``: ``atlas.parquet`` (one record per job; rerunning resumes from it),
``atlas.json`` (the summary: heatmap data, the region where AFC-CA beats PD by ≥ 2×, the K_in
that is best in the worst case, counts, timing, machine, load, versions), ``atlas_<filter>.png``
(heatmaps), ``atlas_wins.png`` and the atlas section of ``REPORT.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.atlas.analysis import summarize_atlas
from benchmarks.atlas.figures import plot_atlas, plot_wins
from benchmarks.atlas.report import write_atlas_section
from benchmarks.common import cli_parser
from biped_env.experiments import Job, Scenario, grid, load_records, run
from biped_env.experiments.provenance import machine, versions

__all__ = ["FULL", "QUICK", "DISTURBANCES", "atlas_jobs", "main"]

# The disturbances of the atlas: Scenario fields.
DISTURBANCES: dict[str, dict[str, Any]] = {
    "pulses": {"disturbance": "paper", "amplitude": 50.0},  # N·m, section 4
    "sinusoid": {"disturbance": "sinusoid", "amplitude": 50.0, "frequency": 2.0},  # N·m, Hz
    "noise": {"disturbance": "noise", "amplitude": 20.0, "bandwidth": 5.0},  # N·m rms, Hz
    # N on the torso for 0.1 s at 0.5 s (400 N, the paper run's push, felled every controller on
    # the RABBIT-class motors; 200 N is biped_env.world.disturbances.TorsoPush's default)
    "push": {"disturbance": "push", "push_force": 200.0},
}
# rad: the reset draws each axis within ± this of home (so the seeds differ in every cell).
RESET_NOISE = 0.01
# s: the minimum-jerk move to the paper's target.
REFERENCE_DURATION = 1.0

FULL: dict[str, Any] = {
    "k_in": np.round(np.geomspace(0.03, 4.0, 20), 4).tolist(),
    "filter_tau": [None, 0.01, 0.02],  # s; None = no filter
    "plant_mass_scale": [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3],
    "noise": [0.0, 1.0, 3.0],  # × REALISTIC_NOISE
    "actuators": ["paper", "rabbit"],
    "disturbances": list(DISTURBANCES),
    "seeds": [0, 1, 2],
    "duration": 2.0,  # s
}
QUICK: dict[str, Any] = {
    "k_in": [0.1, 1.0],
    "filter_tau": [None, 0.02],
    "plant_mass_scale": [0.7, 1.3],
    "noise": [0.0, 1.0],
    "actuators": ["paper", "rabbit"],
    "disturbances": list(DISTURBANCES),
    "seeds": [0],
    "duration": 2.0,
}
METRICS = ("tracking", "effort", "disturbance", "pulses")


def atlas_jobs(axes: dict[str, Any]) -> list[Job]:
    """Every AFC-CA and PD job of the atlas grid ``axes`` (:data:`FULL` or :data:`QUICK`)."""
    base = Scenario(name="atlas", duration=axes["duration"], reference="minimum_jerk",
                    reference_duration=REFERENCE_DURATION, env=(("reset_noise_scale", RESET_NOISE),))
    scenario_grid = {"plant_mass_scale": axes["plant_mass_scale"], "noise": axes["noise"],
                     "actuators": axes["actuators"]}
    jobs: list[Job] = []
    for name in axes["disturbances"]:
        scen = Scenario(**{**_fields(base), **DISTURBANCES[name], "name": name})
        jobs += grid("afc", scen, seeds=axes["seeds"], metrics=METRICS, scenario_grid=scenario_grid,
                     param_grid={"filter_tau": axes["filter_tau"], "k_in": axes["k_in"]})
        jobs += grid("pd", scen, seeds=axes["seeds"], metrics=METRICS, scenario_grid=scenario_grid,
                     params={"mode": "inertia"})
    return jobs


def _fields(scenario: Scenario) -> dict[str, Any]:
    import dataclasses

    return {f.name: getattr(scenario, f.name) for f in dataclasses.fields(scenario)}


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.atlas",
                "The robustness atlas: AFC-CA over K_in and its filter against PD, on robots up to 30 %\n"
                "off their model, noisy sensors, two motor sets and four disturbances. Writes\n"
                "atlas.parquet (resumable), atlas.json, the heatmaps and the atlas section of REPORT.md.")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    ap.add_argument("--quick", action="store_true", help="the small grid (for CI), the same outputs")
    ap.add_argument("--backend", choices=("serial", "processes", "ray"), default="processes",
                    help="where the batches run")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="worker processes or Ray CPUs (min(2, CPU count) here)")
    ap.add_argument("--address", default=None,
                    help="ray: an existing cluster's address (default: start a local instance)")
    ap.add_argument("--chunk-size", type=int, default=None,
                    help="jobs per batch (default: the sweep library's)")
    ap.add_argument("--fresh", action="store_true",
                    help="discard an existing atlas table instead of resuming from it")
    ap.add_argument("--analyse-only", action="store_true",
                    help="re-analyse the table in --out (keep atlas.json's run record) without running jobs")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    return ap


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    axes = QUICK if args.quick else FULL
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    table = out / "atlas.parquet"
    if args.fresh:
        table.unlink(missing_ok=True)
        (out / "atlas.parquet.journal.jsonl").unlink(missing_ok=True)
    jobs = atlas_jobs(axes)
    if args.analyse_only:
        import pandas as pd

        frame = pd.read_parquet(table)
        summary = summarize_atlas(frame, axes)
        summary["run"] = json.loads((out / "atlas.json").read_text())["run"]
    else:
        ids_before = {row["job_id"] for row in load_records(table)}
        done_before = len(ids_before)
        load_before = os.getloadavg()
        start = time.perf_counter()
        kwargs = {} if args.chunk_size is None else {"chunk_size": args.chunk_size}
        frame = run(jobs, args.backend, workers=args.workers, address=args.address, out=table,
                    progress=not args.no_progress, desc="atlas", **kwargs)
        wall = time.perf_counter() - start
        summary = summarize_atlas(frame, axes)
        episodes_now = summary["counts"]["episodes"] * (len(frame) - done_before) / max(1, len(frame))
        # CPU seconds the workers spent on this run's batches (each batch counted once)
        batches = frame[~frame["job_id"].isin(ids_before)].drop_duplicates(["batch_wall_s", "batch_cpu_s"])
        cpu = float(batches["batch_cpu_s"].sum()) if "batch_cpu_s" in batches else float("nan")
        summary["run"] = {
            "backend": args.backend, "workers": args.workers, "wall_s": wall, "quick": args.quick,
            "cpu_s": cpu, "cores_used": cpu / wall,
            "jobs_this_run": len(frame) - done_before, "resumed_jobs": done_before,
            "episodes_per_s": episodes_now / wall,
            "load_average_before": list(load_before), "load_average_after": list(os.getloadavg()),
            "command": "python -m benchmarks.atlas" + (" --quick" if args.quick else ""),
        }
    summary["grid"] = {k: v for k, v in axes.items()}
    summary["disturbances"] = DISTURBANCES
    summary["reset_noise_rad"] = RESET_NOISE
    summary["reference_duration_s"] = REFERENCE_DURATION
    summary["versions"] = versions()
    summary["machine"] = machine()
    figures = [plot_atlas(summary, label, out / f"atlas_{_slug(label)}.png") for label in summary["filters"]]
    figures.append(plot_wins(summary, out / "atlas_wins.png"))
    summary["figures"] = [p.name for p in figures]
    (out / "atlas.json").write_text(json.dumps(summary, indent=1, default=_json))
    write_atlas_section(summary, out / "REPORT.md")
    print(summary["headline"])
    counts, r = summary["counts"], summary["run"]
    print(f"{counts['episodes']} episodes ({counts['jobs']} jobs + twins; {r['jobs_this_run']} run now) in "
          f"{r['wall_s']:.1f} s on {r['backend']} × {r['workers']}; load average "
          f"{r['load_average_before'][0]:.1f} → {r['load_average_after'][0]:.1f}")
    return summary


def _slug(label: str) -> str:
    return label.replace(" ", "")


def _json(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON: {type(value).__name__}")


if __name__ == "__main__":
    main()
