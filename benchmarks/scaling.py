"""How a sweep scales: episodes/s on 1 and 2 local workers (process pool and Ray), Ray's per-task
overhead against a batch's compute, and a projection to a 100-core cluster.

    python -m benchmarks.scaling --out docs/results     # writes scaling.json
    python -m benchmarks.scaling --quick --out /tmp/s   # CI: a few chunks, processes only

The job set is a slice of the atlas (``benchmarks.atlas``): AFC-CA on the paper's pulses,
sinusoid, band-limited noise and push, realistic sensor noise, 2 s episodes, with the undisturbed
twins, in chunks of the library's default size. Each configuration runs ``--repeats`` times,
interleaved with the others, and the fastest run counts (the machine is shared: the others'
load only ever slows a run down). Beside the wall-clock rate each run records the CPU time its
workers spent on the batches: ``cores_used`` = CPU s / wall s says how much of the machine the
run actually got, and episodes per CPU second is the rate free of the others' load. The
projection is arithmetic on these measurements, labelled as such: a cluster's cores are taken to
be as fast as a CPU second of this machine's (its episodes per CPU second), and each chunk to
cost its compute plus Ray's measured per-task round trip.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import cli_parser
from biped_env.experiments import DEFAULT_CHUNK_SIZE, Scenario, grid, plan_chunks, run
from biped_env.experiments.provenance import machine, versions

__all__ = ["scaling_jobs", "ray_task_overhead", "project", "main"]

# The projection's target: a 10⁶-episode atlas on 100 cores.
CLUSTER_CORES = 100
CLUSTER_EPISODES = 1_000_000


def scaling_jobs(chunks: int, chunk_size: int = DEFAULT_CHUNK_SIZE) -> list:
    """``chunks`` × ``chunk_size`` AFC-CA jobs of the atlas kind (2 s, four disturbances)."""
    from benchmarks.atlas.experiment import DISTURBANCES, REFERENCE_DURATION, RESET_NOISE

    per_disturbance = math.ceil(chunks * chunk_size / len(DISTURBANCES))
    n_k = math.ceil(per_disturbance / 2)
    kins = np.round(np.geomspace(0.2, 1.5, n_k), 5).tolist()
    jobs = []
    for name, fields in DISTURBANCES.items():
        scen = Scenario(name=name, noise=1.0, reference="minimum_jerk", reference_duration=REFERENCE_DURATION,
                        env=(("reset_noise_scale", RESET_NOISE),), **fields)
        jobs += grid("afc", scen, seeds=[0, 1], params={"filter_tau": 0.02}, param_grid={"k_in": kins},
                     metrics=("tracking", "effort", "disturbance", "pulses"))
    return jobs[: chunks * chunk_size] if len(jobs) > chunks * chunk_size else jobs


def _timed_run(jobs, backend: str, workers: int, chunk_size: int) -> dict[str, Any]:
    start = time.perf_counter()
    frame = run(jobs, backend, workers=workers, chunk_size=chunk_size, progress=False)
    wall = time.perf_counter() - start
    episodes = float((frame["batch_episodes"] / frame["batch_size"]).sum())
    batches = frame.drop_duplicates(["batch_wall_s", "batch_cpu_s"])
    cpu = float(batches["batch_cpu_s"].sum())  # CPU seconds the workers spent on the batches
    return {"wall_s": wall, "episodes": episodes, "episodes_per_s": episodes / wall,
            "cpu_s": cpu, "cores_used": cpu / wall, "episodes_per_cpu_s": episodes / cpu,
            "batch_compute_s_median": float(batches["batch_wall_s"].median()), "batches": int(len(batches))}


def ray_task_overhead(n_tasks: int = 200) -> dict[str, float]:
    """Ray's cost per task on the running instance: one no-op task's round trip (submit → get,
    one at a time), and the throughput cost per task of ``n_tasks`` no-ops in flight at once."""
    import ray

    @ray.remote
    def noop(x: int) -> int:
        return x

    ray.get(noop.remote(0))  # the workers are up
    latencies = []
    for i in range(20):
        start = time.perf_counter()
        ray.get(noop.remote(i))
        latencies.append(time.perf_counter() - start)
    start = time.perf_counter()
    ray.get([noop.remote(i) for i in range(n_tasks)])
    per_task = (time.perf_counter() - start) / n_tasks
    return {"round_trip_s_median": statistics.median(latencies), "throughput_s_per_task": per_task}


def project(per_core_episodes_per_s: float, chunk_size: int, episodes_per_job: float,
            batch_compute_s: float, task_overhead_s: float, cores: int = CLUSTER_CORES,
            episodes: int = CLUSTER_EPISODES) -> dict[str, Any]:
    """The wall time of ``episodes`` on ``cores`` identical cores (arithmetic, not a measurement).

    Each chunk (``chunk_size`` jobs, ``episodes_per_job`` episodes each with the twins) costs its
    compute at ``per_core_episodes_per_s`` plus ``task_overhead_s``; chunks spread evenly over the
    cores, so the wall time is ⌈chunks / cores⌉ chunk times.
    """
    chunk_episodes = chunk_size * episodes_per_job
    chunks = math.ceil(episodes / chunk_episodes)
    chunk_s = chunk_episodes / per_core_episodes_per_s + task_overhead_s
    waves = math.ceil(chunks / cores)
    wall = waves * chunk_s
    return {"cores": cores, "episodes": episodes, "chunks": chunks, "chunk_s": chunk_s, "waves": waves,
            "wall_s": wall, "episodes_per_s": episodes / wall,
            "overhead_fraction": task_overhead_s / chunk_s,
            "batch_compute_s_measured": batch_compute_s}


def build_parser() -> argparse.ArgumentParser:
    ap = cli_parser("python -m benchmarks.scaling",
                "Episodes per second of a slice of the atlas on 1 and 2 local workers, for the process\n"
                "pool and for Ray; Ray's per-task overhead; a projection to a large cluster (arithmetic,\n"
                "labelled as such). Writes scaling.json into --out.")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    ap.add_argument("--quick", action="store_true", help="a few chunks, processes only (for CI)")
    ap.add_argument("--chunks", type=int, default=8, help="chunks in the job set")
    ap.add_argument("--repeats", type=int, default=2, help="interleaved runs each (the fastest counts)")
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray measurements")
    return ap


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    chunks = 2 if args.quick else args.chunks
    chunk_size = 8 if args.quick else DEFAULT_CHUNK_SIZE
    repeats = 1 if args.quick else args.repeats
    use_ray = not (args.quick or args.no_ray)
    jobs = scaling_jobs(chunks, chunk_size)
    configs = [("processes", 1), ("processes", 2)] + ([("ray", 1), ("ray", 2)] if use_ray else [])
    load_before = os.getloadavg()
    results: dict[str, list[dict[str, Any]]] = {f"{b}:{w}": [] for b, w in configs}
    ray_info: dict[str, Any] = {}
    for _ in range(repeats):
        for backend, workers in configs:
            if backend == "ray":
                import ray

                start = time.perf_counter()
                ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False)
                ray_info.setdefault("init_s", []).append(time.perf_counter() - start)
                try:
                    results[f"ray:{workers}"].append(_timed_run(jobs, "ray", workers, chunk_size))
                    if workers == max(w for b, w in configs if b == "ray"):
                        ray_info.setdefault("overhead", []).append(ray_task_overhead())
                finally:
                    ray.shutdown()
            else:
                results[f"{backend}:{workers}"].append(_timed_run(jobs, backend, workers, chunk_size))
    best = {key: max(runs, key=lambda r: r["episodes_per_s"]) for key, runs in results.items()}
    out: dict[str, Any] = {"jobs": len(jobs), "chunk_size": chunk_size,
                           "chunks": len(plan_chunks(jobs, chunk_size)), "repeats": repeats,
                           "runs": results, "best": best}
    speedups = {}
    for backend in ("processes", "ray"):
        if f"{backend}:1" in best:
            one, two = best[f"{backend}:1"], best[f"{backend}:2"]
            speedups[backend] = two["episodes_per_s"] / one["episodes_per_s"]
    out["speedup_2_workers"] = speedups
    if ray_info:
        overhead = min(o["throughput_s_per_task"] for o in ray_info["overhead"])
        round_trip = min(o["round_trip_s_median"] for o in ray_info["overhead"])
        batch = best["ray:1"]["batch_compute_s_median"]
        out["ray"] = {"init_s_min": min(ray_info["init_s"]), "task_overhead_s": overhead,
                      "task_round_trip_s": round_trip, "batch_compute_s": batch,
                      "overhead_over_compute": overhead / batch}
        per_core = best["ray:1"]["episodes_per_cpu_s"]
        episodes_per_job = best["ray:1"]["episodes"] / len(jobs)
        out["projection"] = project(per_core, chunk_size, episodes_per_job, batch, round_trip)
        out["projection"]["note"] = ("projection, not a measurement: 100 cores each as fast as one CPU "
                                     "second of this machine (episodes per CPU second, Ray, 1 worker), each "
                                     "chunk its compute plus one task round trip, no other cluster effects")
    out["load_average_before"] = list(load_before)
    out["load_average_after"] = list(os.getloadavg())
    out["versions"] = versions()
    out["machine"] = machine()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "scaling.json").write_text(json.dumps(out, indent=1))
    for key, r in best.items():
        print(f"{key:12s} {r['episodes_per_s']:7.1f} episodes/s ({r['episodes']:.0f} episodes in "
              f"{r['wall_s']:.1f} s)")
    print("speed-up with 2 workers:", {k: round(v, 2) for k, v in speedups.items()})
    if "ray" in out:
        r = out["ray"]
        print(f"ray: task overhead {1e3 * r['task_overhead_s']:.2f} ms vs batch compute "
              f"{r['batch_compute_s']:.2f} s ({100 * r['overhead_over_compute']:.2f} %); projection: "
              f"{out['projection']['wall_s'] / 60:.1f} min for {CLUSTER_EPISODES:,} episodes on "
              f"{CLUSTER_CORES} cores")
    return out


if __name__ == "__main__":
    main()
