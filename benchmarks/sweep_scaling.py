"""How a sweep's planning scales: peak resident memory and time to the first result of a CLI sweep
of 48, 10⁵ and 10⁶ jobs (``python -m biped_env.experiments``, serial backend, an out file).

    python -m benchmarks.sweep_scaling --out docs/results          # writes sweep_planning.json
    python -m benchmarks.sweep_scaling --sizes 48 100000 --root /path/to/other/checkout

Each sweep is an AFC-CA grid (``k_in`` × ``filter_tau`` × seeds) of 10 ms undisturbed episodes,
run by the CLI in a subprocess with ``PYTHONPATH`` = ``--root`` (this checkout by default, so the
same script measures another version of the library). The first result is the first record line
in the out file's journal (one batch of ``chunk_size`` jobs, fsync'ed); at that moment the
subprocess's peak resident set (``VmHWM`` in /proc/PID/status, Linux) and the CPU time it has
used are read, and the subprocess is stopped. On a shared machine the CPU time is the figure to
compare: the wall-clock time also counts the others' load. The 48-job sweep is the floor: the
interpreter, MuJoCo, the first batch (compiling the kernels at their first call, if numba's cache
is cold) and nothing else; the larger sweeps' excess over it is the cost of planning. Each size
runs ``--repeats`` times and the fastest run counts (the machine may be shared: others' load only
slows a run down); the peak RSS is that run's.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.common import cli_parser
from biped_env.experiments.provenance import machine, versions

__all__ = ["sweep_text", "first_result", "report_block", "build_parser", "main"]

ROOT = Path(__file__).resolve().parent.parent


def sweep_text(n_jobs: int) -> str:
    """A sweep file of exactly ``n_jobs`` jobs: k_in × filter_tau × seeds, with the seeds axis the
    remainder of two near-equal parameter axes (``n_jobs`` = n_k · n_tau · n_seeds)."""
    n_seeds = 10 if n_jobs % 10 == 0 and n_jobs >= 1000 else 1
    rest = n_jobs // n_seeds
    n_k = max(d for d in range(1, math.isqrt(rest) + 1) if rest % d == 0)
    n_tau = rest // n_k
    kins = [round(0.2 + 1.3 * i / max(n_k - 1, 1), 9) for i in range(n_k)]
    taus = [round(0.005 + 0.045 * i / max(n_tau - 1, 1), 9) for i in range(n_tau)]
    return (f"seeds = {list(range(n_seeds))}\nmetrics = [\"tracking\"]\n"
            f"[scenario]\nduration = 0.01\ndisturbance = \"none\"\n"
            f"[[controller]]\nkind = \"afc\"\ngrid = {{ k_in = {kins}, filter_tau = {taus} }}\n")


def _peak_rss(pid: int) -> int:
    """The peak resident set of process ``pid`` in bytes (VmHWM)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError("VmHWM not in /proc/PID/status")


def _cpu_seconds(pid: int) -> float:
    """The CPU time (user + system) process ``pid`` has used so far, in s (/proc/PID/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def first_result(n_jobs: int, root: Path, timeout: float = 3600.0) -> dict[str, Any]:
    """Run a sweep of ``n_jobs`` jobs with the library at ``root`` until its first journal record:
    the seconds from the start of the subprocess, the CPU seconds it used, and its peak RSS then."""
    with tempfile.TemporaryDirectory() as tmp:
        sweep, out = Path(tmp) / "s.toml", Path(tmp) / "m.parquet"
        sweep.write_text(sweep_text(n_jobs))
        journal = out.with_name(out.name + ".journal.jsonl")
        env = {**os.environ, "PYTHONPATH": str(root), "MUJOCO_GL": "egl"}
        cmd = [sys.executable, "-m", "biped_env.experiments", str(sweep), "--out", str(out), "--no-progress",
               "--backend", "serial", "--max-jobs", str(max(n_jobs, 1))]
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, env=env, cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            while True:
                if proc.poll() is not None:
                    raise RuntimeError(f"the sweep ended (rc {proc.returncode}) before its first result: "
                                       f"{proc.stderr.read().decode()[-2000:]}")
                lines = journal.read_text().splitlines()[:3] if journal.exists() else []
                if any('"job_id"' in line for line in lines):
                    seconds = time.perf_counter() - start
                    peak, cpu = _peak_rss(proc.pid), _cpu_seconds(proc.pid)
                    break
                if time.perf_counter() - start > timeout:
                    raise RuntimeError(f"no result within {timeout} s")
                time.sleep(0.02)
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            proc.stderr.close()
    return {"jobs": n_jobs, "first_result_s": seconds, "first_result_cpu_s": cpu, "peak_rss_mb": peak / 2**20}


def report_block(result: dict[str, Any]) -> str:
    """The markdown table of ``sweep_planning.json`` (docs/guarantees.md, block "sweep_planning"):
    one row per size, one column group per labelled run ("before": the library before planning
    streamed, "after": this one)."""
    runs = result["runs"]
    named = ("before", "after")
    labels = [label for label in named if label in runs] + sorted(set(runs) - set(named))
    sizes = sorted({row["jobs"] for label in labels for row in runs[label]["rows"]})
    head = "| jobs | " + " | ".join(f"{label}: first result [s] (CPU s) | {label}: peak RSS [MB]"
                                     for label in labels) + " |"
    rows = [head, "|---|" + "---|---|" * len(labels)]
    for size in sizes:
        cells = []
        for label in labels:
            row = next((r for r in runs[label]["rows"] if r["jobs"] == size), None)
            if row is None:
                cells += ["–", "–"]
                continue
            cpu = f" ({row['first_result_cpu_s']:.1f})" if "first_result_cpu_s" in row else ""
            cells += [f"{row['first_result_s']:.1f}{cpu}", f"{row['peak_rss_mb']:.0f}"]
        rows.append(f"| {size:,} | " + " | ".join(cells) + " |")
    machine = runs[labels[-1]]["machine"]
    return (f"Generated from `docs/results/sweep_planning.json` (`python -m benchmarks.sweep_scaling`): "
            f"a CLI sweep (serial backend, an out file) of AFC-CA jobs until its first journal record, "
            f"on {machine['cpu_count']} shared CPUs (the CPU seconds are the figure to compare: the wall "
            f"clock also counts the others' load). The smallest sweep is the floor (interpreter, MuJoCo, "
            f"one batch).\n\n"
            + "\n".join(rows))


def build_parser():
    ap = cli_parser("python -m benchmarks.sweep_scaling",
                    "Peak resident memory and time to the first result of CLI sweeps of growing size\n"
                    "(serial backend, an out file); writes sweep_planning.json.")
    ap.add_argument("--sizes", type=int, nargs="+", default=[48, 100_000, 1_000_000],
                    help="sweep sizes (jobs)")
    ap.add_argument("--repeats", type=int, default=1, help="runs per size; the fastest counts")
    ap.add_argument("--root", type=Path, default=ROOT, help="the checkout whose library runs the sweeps")
    ap.add_argument("--label", default="", help="a name for this set of measurements (e.g. before/after)")
    ap.add_argument("--out", type=Path, default=None, help="a folder: write sweep_planning.json there")
    ap.add_argument("--report", action="store_true",
                    help="print the docs table of --out's sweep_planning.json, measure nothing")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    if args.report:
        block = report_block(json.loads((args.out / "sweep_planning.json").read_text()))
        print(block)
        return {"block": block}
    rows = []
    for n_jobs in args.sizes:
        runs = [first_result(n_jobs, args.root) for _ in range(args.repeats)]
        best = min(runs, key=lambda r: r["first_result_s"])
        print(f"{n_jobs:>9} jobs: first result after {best['first_result_s']:.1f} s "
              f"({best['first_result_cpu_s']:.1f} CPU s), peak RSS {best['peak_rss_mb']:.0f} MB",
              file=sys.stderr)
        rows.append(best)
    result = {"label": args.label, "root": str(args.root), "rows": rows, "repeats": args.repeats,
              "machine": machine(), "versions": versions()}
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / "sweep_planning.json"
        previous = json.loads(path.read_text()) if path.exists() else {}
        runs = {**previous.get("runs", {}), args.label or "current": result}
        path.write_text(json.dumps({"study": "sweep_planning", "runs": runs}, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main()
