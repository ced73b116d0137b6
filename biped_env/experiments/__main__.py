"""python -m biped_env.experiments SWEEP.toml --backend {serial,processes,ray} --out FILE

Runs the sweep described in SWEEP.toml (biped_env/experiments/spec.py documents the format) and
writes one record per job to FILE (.parquet or .csv). Rerunning with the same FILE resumes:
finished jobs are kept and skipped. --address connects the Ray backend to an existing cluster
(ray start --head on the head node, ray start --address=HEAD_IP:6379 on the workers).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from biped_env.experiments.backends import BACKENDS
from biped_env.experiments.spec import load_sweep
from biped_env.experiments.sweep import DEFAULT_MAX_JOBS, SweepInterrupted, run
from biped_env.experiments.table import FORMATS, JournalError, OutFileBusy

# Exit statuses: 0 every job has a record (error records included: see the summary line);
# 2 the sweep, an option or the out file was refused before anything ran; 128 + the signal
# (130 Ctrl-C, 143 SIGTERM) when interrupted, with what was finished saved for a resume.
EXIT_REFUSED = 2

DESCRIPTION = "Run a sweep of biped simulations described in a TOML file and write one record per job."

EPILOG = """\
Resume: rerun the same command; the jobs already in FILE or its journal (FILE.journal.jsonl) are
kept and skipped. A run holds a lock on FILE (FILE.lock): a second run on the same FILE refuses to
start and names the one that holds it. FILE is for one job list: a sweep with other jobs is
refused unless --append adds them to it. Exit status: 0 when every job has a record (jobs that
raised are error records: the summary counts them, and --retry-errors runs them again); 2 when
the sweep, an option or FILE is refused before anything runs; 130 on Ctrl-C and 143 on SIGTERM,
after saving the finished records.
"""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so the sweep stops as on Ctrl-C."""

    signum = signal.SIGTERM


def _on_sigterm(signum, frame) -> None:
    raise Terminated()


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m biped_env.experiments", description=DESCRIPTION,
                                 epilog=EPILOG, formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("sweep", type=Path, help="the sweep's TOML file")
    ap.add_argument("--out", type=Path, required=True, metavar="FILE",
                    help="the results table (.parquet or .csv); rerun with the same FILE to resume")
    ap.add_argument("--backend", choices=BACKENDS, default="serial",
                    help="where the batches run: this process, a local process pool, or Ray")
    ap.add_argument("--address", default=None,
                    help='ray only: an existing cluster ("auto" or HEAD_IP:6379); none: a local instance')
    ap.add_argument("--workers", type=_positive_int, default=None,
                    help="processes / local Ray CPUs; none: all CPUs")
    ap.add_argument("--format", choices=FORMATS, default=None,
                    help="the table's format; none: from the suffix of --out")
    ap.add_argument("--chunk-size", type=_positive_int, default=None,
                    help="jobs per batch and task; none: the sweep's chunk_size, else 48")
    ap.add_argument("--append", action="store_true",
                    help="add this sweep's jobs to a FILE that holds another job list's records "
                         "(without it, such a FILE is refused)")
    ap.add_argument("--retry-errors", action="store_true",
                    help="run again the jobs whose record in FILE is an error")
    ap.add_argument("--max-jobs", type=_positive_int, default=DEFAULT_MAX_JOBS,
                    help="refuse a sweep of more jobs than this")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def _summary(frame, out: Path, seconds: float) -> str:
    """One line: this sweep's records by status, where they went, and what to do about errors."""
    sweep = frame.attrs.get("sweep", {})
    mine = frame.iloc[: sweep.get("sweep_jobs", len(frame))]
    counts = mine["status"].value_counts().to_dict()
    line = (f"{len(mine)} records ({', '.join(f'{k}: {v}' for k, v in sorted(counts.items()))}) "
            f"→ {out} in {seconds:.1f} s")
    if len(frame) > len(mine):
        line += f"; the table holds {len(frame)} records ({len(frame) - len(mine)} of other sweeps)"
    if counts.get("error"):
        line += f"; {counts['error']} error records: rerun with --retry-errors to run them again"
    return line


def main(argv: Sequence[str] | None = None):
    """The command line; returns the table (a DataFrame). Exits (SystemExit) with the status
    described in the help's epilog on a refusal or an interrupt."""
    args = build_parser().parse_args(argv)
    if args.address is not None and args.backend != "ray":
        print("error: --address needs --backend ray", file=sys.stderr)
        raise SystemExit(EXIT_REFUSED)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    try:
        return _main(args)
    except SweepInterrupted as err:
        print(err.message, file=sys.stderr)
        raise SystemExit(128 + err.signum) from None
    except KeyboardInterrupt as err:  # before the sweep started: nothing was written
        print("interrupted before any job ran; nothing was written", file=sys.stderr)
        raise SystemExit(128 + int(getattr(err, "signum", signal.SIGINT))) from None
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


def _main(args: argparse.Namespace):
    try:
        jobs, settings = load_sweep(args.sweep, max_jobs=args.max_jobs)
    except (OSError, ValueError, TypeError) as err:
        print(f"error: {args.sweep}: {err}", file=sys.stderr)
        raise SystemExit(EXIT_REFUSED) from None
    start = time.perf_counter()
    try:
        frame = run(jobs, args.backend, workers=args.workers, address=args.address,
                    chunk_size=args.chunk_size or settings["chunk_size"], out=args.out, format=args.format,
                    progress=not args.no_progress, desc=args.sweep.stem, append=args.append,
                    retry_errors=args.retry_errors, max_jobs=args.max_jobs)
    except (ValueError, TypeError, OutFileBusy, JournalError) as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(EXIT_REFUSED) from None
    print(_summary(frame, args.out, time.perf_counter() - start), file=sys.stderr)
    return frame


if __name__ == "__main__":
    main()
