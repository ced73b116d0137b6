"""The sweep-reliability audit's table, re-run: each defect the fault-injection audit of
``biped_env.experiments`` found (issue #25: five defects, the smaller items, the env items), the
tests that reproduce it, and whether they pass now.

    python -m benchmarks.sweep_audit --out docs/results      # runs the tests, writes sweep_audit.json

It runs the fault suite (``tests/test_sweep_faults.py``, ``tests/test_env_faults.py``,
``tests/test_experiments_ray.py``) with its slow tests (``-m "slow or not slow"``) in one pytest
subprocess, reads each test's outcome from pytest's JUnit XML, and marks a row ok when every test
of the row ran and passed (all parameter cases of each). The table in docs/guarantees.md is
generated from the JSON (``python -m benchmarks.readme``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from benchmarks.common import cli_parser
from biped_env.experiments.provenance import machine, versions

__all__ = ["ROWS", "FILES", "outcomes", "report_block", "build_parser", "main"]

ROOT = Path(__file__).resolve().parent.parent
FILES = ("tests/test_sweep_faults.py", "tests/test_env_faults.py", "tests/test_experiments_ray.py")

# (the audit's finding, the tests that reproduce it): the wording, shortened.
ROWS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("1. a mixed-type grid (`k_in = [1.0, 1.5, \"2.0\"]`) or a wrong-typed journal value ran the "
     "whole sweep, then the Parquet write failed on every resume",
     ("test_mixed_type_grid_values_are_refused_at_planning_naming_the_key",
      "test_a_wrong_typed_journal_value_is_refused_before_any_compute")),
    ("2. two runs on one out file both exited 0 and lost 48 of the first run's records",
     ("test_a_second_run_on_a_locked_out_file_is_refused_naming_the_holder",
      "test_concurrent_runs_never_lose_records",
      "test_a_second_cli_run_on_a_busy_out_file_is_refused_and_the_first_keeps_everything")),
    ("3a. bad controller parameters (`k_in = nan`, −1, `k_inn`) found only at run time, rc 0",
     ("test_bad_controller_parameters_are_refused_before_any_compute",
      "test_the_cli_refuses_a_bad_sweep_with_status_2_and_writes_nothing")),
    ("3b. a failing batch re-ran job by job (7.4× slower)",
     ("test_a_failing_batch_is_bisected_not_rerun_job_by_job",)),
    ("3c. error records counted as finished, with no way to retry them",
     ("test_error_records_are_kept_on_resume_and_rerun_with_retry_errors",)),
    ("4a. kill -9 / SIGTERM of the CLI orphaned the pool workers (holding the journal and pipes)",
     ("test_kill_9_of_the_cli_leaves_no_worker_and_no_held_pipe", "test_kill_9_of_the_cli_at_random_moments",
      "test_ctrl_c_and_sigterm_stop_cleanly_with_a_resume_line")),
    ("4b. kill -9 of one worker aborted the sweep (BrokenProcessPool); Ray retried",
     ("test_kill_9_of_a_worker_is_retried_and_the_sweep_completes",
      "test_a_dead_workers_batch_is_retried_then_becomes_a_failure",
      "test_a_batch_no_worker_survives_becomes_error_records",
      "test_ray_backend_turns_a_batch_that_kills_every_worker_into_a_failure")),
    ("4c. Ray's DashboardAgent and RuntimeEnvAgent outlived kill -9 of a CLI that started a local Ray",
     ("test_the_ray_reaper_ends_its_sessions_processes_when_the_parent_is_killed",
      "test_kill_9_of_a_cli_that_started_a_local_ray_leaves_no_ray_process")),
    ("5. a resume with a changed job list mixed old and new records without a word",
     ("test_a_changed_job_list_is_refused_unless_append",
      "test_an_interrupted_journal_of_another_job_list_is_refused")),
    ("Ctrl-C printed a 20-line traceback, no \"saved N of M\"",
     ("test_ctrl_c_and_sigterm_stop_cleanly_with_a_resume_line",
      "test_an_interrupt_during_the_journal_write_is_counted_with_that_batch")),
    ("a journal with non-UTF-8 bytes, a JSON array or no `job_id` crashed without naming the file",
     ("test_a_damaged_journal_is_an_error_naming_the_file_and_line",)),
    ("a torn journal tail swallowed the next appended record",
     ("test_a_torn_journal_tail_is_skipped_and_never_swallows_the_next_record",)),
    ("`seeds = []`, `chunk_size = \"big\"`, `k_in = [1.0, [2.0]]`: errors late or not naming the key",
     ("test_bad_sweep_keys_are_errors_naming_the_key",
      "test_empty_sweeps_and_bad_out_paths_fail_before_any_compute")),
    ("an out path that is a directory failed only after all the compute",
     ("test_empty_sweeps_and_bad_out_paths_fail_before_any_compute",)),
    ("huge grids: no warning; 10⁶ jobs took 840 MB before the first result",
     ("test_huge_grids_are_refused_before_they_are_built",
      "test_planning_holds_no_job_list_only_the_batches_in_flight",
      "test_a_million_job_sweep_reaches_its_first_batch_holding_one_batch_of_jobs",
      "test_lazy_grids_ids_fingerprints_and_batches_are_those_of_the_job_list")),
    ("when every job diverged, the metric columns were missing instead of NaN",
     ("test_metric_columns_are_nan_when_every_job_diverges",)),
    ("env: an object array holding the string \"5\" was accepted as 5.0",
     ("test_an_object_array_holding_a_string_is_refused_like_the_list",
      "test_a_vector_env_refuses_an_object_array_with_a_string")),
    ("env: steps before reset went on without a word (raw) or reset (vector)",
     ("test_the_raw_env_refuses_to_step_before_reset",
      "test_a_vector_env_refuses_to_step_before_reset_instead_of_resetting")),
    ("env: a vector env pickled to ≈ 5 MB a copy",
     ("test_a_pickled_vector_env_shares_its_model_and_continues_bit_for_bit",)),
)


def outcomes(junit: Path) -> dict[str, list[str]]:
    """Test function name → the outcomes of its cases ("passed", "failed", "error", "skipped")."""
    found: dict[str, list[str]] = {}
    for case in ET.parse(junit).getroot().iter("testcase"):
        name = case.get("name", "").split("[", 1)[0]
        tags = {child.tag for child in case}
        outcome = ("failed" if "failure" in tags else "error" if "error" in tags
                   else "skipped" if "skipped" in tags else "passed")
        found.setdefault(name, []).append(outcome)
    return found


def report_block(result: dict[str, Any]) -> str:
    """The markdown table of ``sweep_audit.json`` (docs/guarantees.md, block "sweep_audit")."""
    lines = ["| the audit found | tests (cases passed / run) | now |", "|---|---|---|"]
    for row in result["rows"]:
        tests = "<br>".join(f"`{t['name']}` ({t['passed']}/{t['cases']})" for t in row["tests"])
        lines.append(f"| {row['finding']} | {tests} | {'ok' if row['ok'] else '**not ok**'} |")
    ok = sum(row["ok"] for row in result["rows"])
    return (f"Generated from `docs/results/sweep_audit.json` (`python -m benchmarks.sweep_audit`): "
            f"{result['summary']['passed']} of {result['summary']['cases']} test cases passed in "
            f"{result['wall_s'] / 60:.1f} min, slow ones included; {ok} of {len(result['rows'])} rows "
            f"ok.\n\n" + "\n".join(lines))


def build_parser():
    ap = cli_parser("python -m benchmarks.sweep_audit",
                    "Re-run the sweep-reliability audit's table: run the fault suite (slow tests\n"
                    "included) and record, for each defect the audit found, whether its tests pass.")
    ap.add_argument("--out", type=Path, default=None, help="a folder: write sweep_audit.json there")
    ap.add_argument("--report", action="store_true",
                    help="print the docs table of --out's sweep_audit.json, run nothing")
    return ap


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    if args.report:
        block = report_block(json.loads((args.out / "sweep_audit.json").read_text()))
        print(block)
        return {"block": block}
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        # Started as a background job (SIGINT ignored, which pytest would inherit): the suite's
        # Ctrl-C tests need SIGINT's default action, which a handled signal gets across exec.
        signal.signal(signal.SIGINT, signal.default_int_handler)
    with tempfile.TemporaryDirectory() as tmp:
        junit = Path(tmp) / "junit.xml"
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m",
                               "slow or not slow", f"--junitxml={junit}", *FILES], cwd=ROOT, env=env,
                              capture_output=True, text=True)
        wall = time.perf_counter() - start
        found = outcomes(junit)
    rows = []
    for finding, names in ROWS:
        tests = [{"name": name, "cases": len(found.get(name, [])),
                  "passed": found.get(name, []).count("passed")} for name in names]
        rows.append({"finding": finding, "tests": tests,
                     "ok": all(t["cases"] and t["passed"] == t["cases"] for t in tests)})
    cases = [outcome for case in found.values() for outcome in case]
    result = {"study": "sweep_audit", "rows": rows, "wall_s": wall, "pytest_rc": proc.returncode,
              "summary": {"cases": len(cases), "passed": cases.count("passed"),
                          "failed": cases.count("failed") + cases.count("error"),
                          "skipped": cases.count("skipped")},
              "pytest_tail": proc.stdout[-3000:], "machine": machine(), "versions": versions()}
    print(report_block(result), file=sys.stderr)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "sweep_audit.json").write_text(json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main()
