"""Fault injection on the sweep library (biped_env.experiments): the reproductions of the defects
an audit of 100-job CLI sweeps found, each checked to be fixed. Bad specs, corrupted journals,
concurrent runs on one out file, changed job lists, failing batches, Ctrl-C / SIGTERM, kill -9 of
the CLI parent and of a worker. The CLI runs as a subprocess (PYTHONPATH = this checkout)."""

from __future__ import annotations

import json
import math
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest

from biped_env.experiments import (
    JobError,
    JobListChanged,
    JournalError,
    JournalWarning,
    OutFileBusy,
    RecordTypeError,
    Scenario,
    TooManyJobs,
    grid,
    job,
    job_id,
    load_records,
    run,
)
from biped_env.experiments import records as records_module
from biped_env.experiments import sweep as sweep_module
from biped_env.experiments.backends import ChunkFailed, ProcessBackend
from biped_env.experiments.spec import jobs_from_spec
from biped_env.experiments.table import Journal, OutLock, journal_path, lock_path, read_journal
from tests.test_experiments import comparable

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}


def tiny_jobs(n_seeds: int = 3, duration: float = 0.05, **params) -> list:
    params = {"filter_tau": 0.02, **params}
    return grid("afc", Scenario(duration=duration, disturbance="none"), seeds=range(n_seeds), params=params)


def out_files(out: Path) -> list[Path]:
    """The out file and every file of its sweep (journal, lock, temporary table)."""
    paths = (out, journal_path(out), lock_path(out), out.with_name(out.name + ".tmp"))
    return [p for p in paths if p.exists()]


@pytest.fixture
def no_compute(monkeypatch):
    """Fail the test if any batch is computed (run()'s serial backend calls record_batch here)."""
    def refuse(specs):
        raise AssertionError("a batch was computed")

    monkeypatch.setattr(sweep_module, "record_batch", refuse)


def spec_of(**controller) -> dict:
    return {"seeds": [0, 1], "scenario": {"duration": 0.05, "disturbance": "none"},
            "controller": [{"kind": "afc", "params": {"filter_tau": 0.02}, **controller}]}


# ---------------------------------------------------------------- 1. a sweep that can never be written
def test_mixed_type_grid_values_are_refused_at_planning_naming_the_key(tmp_path, no_compute) -> None:
    with pytest.raises(ValueError, match=r"controller\[0\]\.grid\.k_in\[2\].*'2\.0'"):
        jobs_from_spec(spec_of(grid={"k_in": [1.0, 1.5, "2.0"]}))
    jobs = [job("afc", Scenario(duration=0.05), 0, k_in=k) for k in (1.0, 1.5, "2.0")]
    out = tmp_path / "m.parquet"
    with pytest.raises(JobError, match=r"job 2 .*'k_in'.*'2\.0'"):
        run(jobs, out=out, progress=False)
    assert out_files(out) == []  # nothing written


def test_a_wrong_typed_journal_value_is_refused_before_any_compute(tmp_path, monkeypatch) -> None:
    jobs = tiny_jobs(3)
    out = tmp_path / "m.parquet"
    run(jobs[:2], out=out, progress=False)  # two records, then a journal line with a string for a number
    journal = journal_path(out)
    header = {"sweep": {"fingerprint": sweep_module.sweep_fingerprint(map(job_id, jobs)), "jobs": 3}}
    bad = {**load_records(out)[0], "ate": "abc"}
    out.unlink()
    journal.write_text(json.dumps(header) + "\n" + json.dumps(bad) + "\n")
    monkeypatch.setattr(sweep_module, "record_batch", lambda specs: pytest.fail("computed"))
    with pytest.raises(RecordTypeError, match=r"journal\.jsonl, line 2: column 'ate' holds 'abc'"):
        run(jobs, out=out, progress=False)
    assert not out.exists() and journal.exists()


# -------------------------------------------------------------- 2. two runs on one out file
def test_a_second_run_on_a_locked_out_file_is_refused_naming_the_holder(tmp_path, no_compute) -> None:
    out = tmp_path / "m.parquet"
    with OutLock(out):
        holder = json.loads(lock_path(out).read_text())
        with pytest.raises(OutFileBusy, match=rf"in use by another sweep \(pid {os.getpid()} on host"):
            run(tiny_jobs(), out=out, progress=False)
        assert holder["pid"] == os.getpid() and holder["started"]
    assert not lock_path(out).exists()  # released and removed


def test_concurrent_runs_never_lose_records(tmp_path, monkeypatch) -> None:
    """While one run is busy, a second run on the same file is refused; the first keeps all."""
    jobs = tiny_jobs(4)
    out = tmp_path / "m.parquet"
    started, release = threading.Event(), threading.Event()
    real = sweep_module.record_batch

    def slow(specs):
        started.set()
        release.wait(30)
        return real(specs)

    monkeypatch.setattr(sweep_module, "record_batch", slow)
    result = {}
    first = threading.Thread(target=lambda: result.update(frame=run(jobs, out=out, progress=False)))
    first.start()
    assert started.wait(30)
    try:
        with pytest.raises(OutFileBusy):
            run(tiny_jobs(4, duration=0.1), out=out, progress=False)
    finally:
        release.set()
        first.join(60)
    assert len(result["frame"]) == 4 and len(pd.read_parquet(out)) == 4


# -------------------------------------------------------------- 3. bad parameters, retries
@pytest.mark.parametrize("params, message", [
    ({"k_in": float("nan")}, r"job 0 \(afc, label 'afc', seed 0\): k_in must be finite, got nan"),
    ({"k_in": -1.0}, r"job 0 .*k_in must be positive, got -1\.0"),
    ({"k_inn": 1.0}, r"job 0 .*unknown parameter 'k_inn' = 1\.0"),
    ({"k_in": [2.0]}, r"job 0 .*'k_in' must be a number, got \[2\.0\]"),
])
def test_bad_controller_parameters_are_refused_before_any_compute(tmp_path, no_compute, params,
                                                                  message) -> None:
    out = tmp_path / "m.parquet"
    jobs = [job("afc", Scenario(duration=0.05), 0, **params)] + tiny_jobs(2)
    with pytest.raises(JobError, match=message):
        run(jobs, out=out, progress=False)
    assert out_files(out) == []


def test_the_cli_refuses_a_bad_sweep_with_status_2_and_writes_nothing(tmp_path) -> None:
    sweep = tmp_path / "s.toml"
    sweep.write_text('seeds = [0]\n[scenario]\nduration = 0.05\n[[controller]]\nkind = "afc"\n'
                     'params = { k_in = nan }\n')
    out = tmp_path / "m.parquet"
    proc = subprocess.run([sys.executable, "-m", "biped_env.experiments", str(sweep), "--out", str(out),
                           "--no-progress"], env=ENV, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "k_in must be finite, got nan" in proc.stderr and "Traceback" not in proc.stderr
    assert out_files(out) == []


def test_a_failing_batch_is_bisected_not_rerun_job_by_job(monkeypatch) -> None:
    calls = []
    real = records_module._record_batch

    def fail_on_seed_5(specs):
        calls.append(len(specs))
        if any(spec.seed == 5 for spec in specs):
            raise MemoryError("injected")
        return real(specs)

    monkeypatch.setattr(records_module, "_record_batch", fail_on_seed_5)
    jobs = tiny_jobs(16)
    rows = records_module.record_batch(jobs)
    assert [row["status"] for row in rows] == ["error" if s == 5 else "stable" for s in range(16)]
    assert "MemoryError: injected" in rows[5]["error"]
    assert [row["job_id"] for row in rows] == [job_id(j) for j in jobs]
    assert len(calls) == 1 + 2 * math.ceil(math.log2(16))  # 16 → 8 + 8 → 4 + 4 → 2 + 2 → 1 + 1
    assert sum(calls) < 16 + 16 * 2


def test_error_records_are_kept_on_resume_and_rerun_with_retry_errors(tmp_path, monkeypatch) -> None:
    jobs = tiny_jobs(3)
    out = tmp_path / "m.csv"
    real = records_module._record_batch

    def transient(specs):
        if any(spec.seed == 1 for spec in specs):
            raise MemoryError("transient")
        return real(specs)

    monkeypatch.setattr(records_module, "_record_batch", transient)
    first = run(jobs, out=out, progress=False)
    assert list(first["status"]) == ["stable", "error", "stable"]
    monkeypatch.setattr(records_module, "_record_batch", real)
    kept = run(jobs, out=out, progress=False)  # a plain resume keeps the error record
    assert list(kept["status"]) == ["stable", "error", "stable"]
    retried = run(jobs, out=out, progress=False, retry_errors=True)
    assert list(retried["status"]) == ["stable"] * 3
    np.testing.assert_array_equal(retried["batch_wall_s"][[0, 2]], first["batch_wall_s"][[0, 2]])  # not rerun
    fresh = run(jobs, progress=False)
    assert retried["ate"].tolist() == fresh["ate"].tolist()


# -------------------------------------------------------------- 4. dead workers
def poison(x: int) -> int:
    """Kill the worker on a negative input (as a segfault or the OOM killer would)."""
    if x < 0:
        os.kill(os.getpid(), signal.SIGKILL)
    return 10 * x


def test_a_dead_workers_batch_is_retried_then_becomes_a_failure() -> None:
    backend = ProcessBackend(workers=2, retries=3)
    results = dict(backend.map(poison, [1, 2, -1, 3, 4]))
    assert {k: v for k, v in results.items() if k != 2} == {0: 10, 1: 20, 3: 30, 4: 40}
    assert isinstance(results[2], ChunkFailed) and "4 times" in results[2].message


def test_a_batch_no_worker_survives_becomes_error_records(monkeypatch) -> None:
    jobs = tiny_jobs(2)
    monkeypatch.setattr(sweep_module, "make_backend", lambda *a: _Failing())
    frame = run(jobs, progress=False)
    assert list(frame["status"]) == ["error", "error"] and list(frame["reason"]) == ["worker_died"] * 2
    assert "ate" in frame.columns and frame["ate"].isna().all()


class _Failing:
    def map(self, fn, chunks):
        for index, _ in enumerate(chunks):
            yield index, ChunkFailed("the worker process died each of the 4 times it ran this batch")

    def close(self):
        pass


# -------------------------------------------------------------- 5. changed job lists
def test_a_changed_job_list_is_refused_unless_append(tmp_path, no_compute, monkeypatch) -> None:
    out = tmp_path / "m.parquet"
    first, other = tiny_jobs(3), tiny_jobs(3, duration=0.1)
    monkeypatch.setattr(sweep_module, "record_batch", records_module.record_batch)
    run(first, out=out, progress=False)
    for changed in (other, first[:2], first + other):  # other durations, a smaller grid, a larger one
        with pytest.raises(JobListChanged, match="another job list.*--append"):
            run(changed, out=out, progress=False)
    assert len(pd.read_parquet(out)) == 3
    both = run(other, out=out, progress=False, append=True)
    assert len(both) == 6 and list(both["job_id"][:3]) == [job_id(j) for j in other]
    assert both.attrs["sweep"]["sweep_jobs"] == 3
    again = run(other, out=out, progress=False, append=True)  # the same command again: nothing new
    pd.testing.assert_frame_equal(comparable(again), comparable(both))


def test_an_interrupted_journal_of_another_job_list_is_refused(tmp_path) -> None:
    out = tmp_path / "m.parquet"
    jobs = tiny_jobs(3)
    Journal(journal_path(out), {"fingerprint": "0123456789abcdef", "jobs": 7}).close()
    with pytest.raises(JobListChanged, match="7 jobs, fingerprint 0123456789abcdef"):
        run(jobs, out=out, progress=False)


# -------------------------------------------------------------- smaller items
@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_bytes(b'{"job_id": "a"}\n\xff\xfe{"job_id": "b"}\n{"job_id": "c"}\n'),
     r"line 2: not UTF-8"),
    (lambda p: p.write_text('{"job_id": "a"}\n[1, 2, 3]\n'), r"line 2: a JSON list where a record"),
    (lambda p: p.write_text('{"job_id": "a"}\n{"ate": 1.0}\n'), r"line 2: a record without a job_id"),
    (lambda p: p.write_text('{"job_id": "a"}\n{"job_id": \n{"job_id": "c"}\n'), r"line 2: not JSON"),
])
def test_a_damaged_journal_is_an_error_naming_the_file_and_line(tmp_path, no_compute, make, message) -> None:
    out = tmp_path / "m.parquet"
    make(journal_path(out))
    with pytest.raises(JournalError, match=rf"m\.parquet\.journal\.jsonl, {message}"):
        load_records(out)
    with pytest.raises(JournalError, match=message):
        run(tiny_jobs(), out=out, progress=False)


def test_a_torn_journal_tail_is_skipped_and_never_swallows_the_next_record(tmp_path) -> None:
    jobs = tiny_jobs(3)
    out = tmp_path / "m.parquet"
    journal = journal_path(out)
    rows = records_module.record_batch(jobs[:1])
    header = {"sweep": {"fingerprint": sweep_module.sweep_fingerprint(map(job_id, jobs)), "jobs": 3}}
    torn = json.dumps(records_module.record_batch(jobs[1:2])[0])[:40]
    journal.write_text(json.dumps(header) + "\n" + json.dumps(rows[0]) + "\n" + torn)
    with pytest.warns(JournalWarning, match="line 3: incomplete"):
        assert [r["job_id"] for r in load_records(out)] == [job_id(jobs[0])]
    writer = Journal(journal)  # appending after the torn line
    writer.write(records_module.record_batch(jobs[1:2]))
    writer.close()
    _, lines = read_journal(journal)  # no warning: the torn line was cut off before the append
    assert [row["job_id"] for _, row in lines] == [job_id(jobs[0]), job_id(jobs[1])]
    frame = run(jobs, out=out, progress=False)
    assert frame["status"].tolist() == ["stable"] * 3 and frame["batch_wall_s"][0] == rows[0]["batch_wall_s"]


@pytest.mark.parametrize("change, message", [
    ({"seeds": []}, r"seeds must be a non-empty list"),
    ({"chunk_size": "big"}, r"chunk_size must be a positive integer, got 'big'"),
    ({"controller": [{"kind": "afc", "grid": {"k_in": [1.0, [2.0]]}}]},
     r"controller\[0\]\.grid\.k_in\[1\] must be a single value"),
    ({"controller": [{"kind": "afc", "seeds": []}]}, r"controller\[0\]\.seeds must be a non-empty list"),
])
def test_bad_sweep_keys_are_errors_naming_the_key(change, message) -> None:
    with pytest.raises(ValueError, match=message):
        jobs_from_spec({**spec_of(), **change})


def test_empty_sweeps_and_bad_out_paths_fail_before_any_compute(tmp_path, no_compute) -> None:
    with pytest.raises(ValueError, match="seeds must be a non-empty list"):
        grid("afc", Scenario(), seeds=[])
    with pytest.raises(ValueError, match="no jobs"):
        run([], out=tmp_path / "m.parquet", progress=False)
    folder = tmp_path / "folder.parquet"
    folder.mkdir()
    with pytest.raises(ValueError, match="is a directory"):
        run(tiny_jobs(), out=folder, progress=False)
    with pytest.raises(ValueError, match="chunk_size"):
        run(tiny_jobs(), chunk_size="big", progress=False)
    assert list(tmp_path.iterdir()) == [folder] and list(folder.iterdir()) == []


def test_huge_grids_are_refused_before_they_are_built() -> None:
    spec = spec_of(grid={"k_in": [float(k) for k in range(1, 1001)],
                         "bandwidth": [float(b) for b in range(1, 101)]})
    spec["seeds"] = list(range(100))  # 10⁷ jobs
    with pytest.raises(TooManyJobs, match="10000000 jobs, above max_jobs = 1000000"):
        jobs_from_spec(spec)

    def endless():
        while True:
            yield job("afc", Scenario(duration=0.05), 0)

    with pytest.raises(TooManyJobs, match="more than 5 jobs"):  # an endless iterable: planning streams
        run(endless(), max_jobs=5, progress=False)


def test_metric_columns_are_nan_when_every_job_diverges(tmp_path) -> None:
    jobs = grid("afc", Scenario(duration=0.3, disturbance="paper"), seeds=[0, 1],
                params={"k_in": 4.0, "filter_tau": None},
                metrics=("tracking", "effort", "disturbance", "pulses"))
    frame = run(jobs, out=tmp_path / "m.parquet", progress=False)
    assert (frame["status"] == "unstable").all()
    for column in ("ate", "rmse", "peak_torque", "disturbance_induced_error", "event1_peak_error"):
        assert column in frame.columns and frame[column].isna().all(), column
    assert "ate" in pd.read_parquet(tmp_path / "m.parquet").columns


def test_cli_help_shows_every_flag_with_help_and_default_in_plain_text() -> None:
    from biped_env.experiments.__main__ import build_parser

    parser = build_parser()
    formatter = parser._get_formatter()
    for action in parser._actions:
        assert action.help, action.option_strings
        if action.option_strings and action.dest not in ("help", "out"):
            assert "(default: %(default)s)" in formatter._get_help_string(action), action.dest
    text = " ".join(parser.format_help().split())
    assert "--max-jobs MAX_JOBS refuse a sweep of more jobs than this (default: 1000000)" in text
    assert "--backend {serial,processes,ray}" in text and "(default: serial)" in text
    for mark in ("``", ":class:", ":func:", ":mod:", "#25", "issue"):
        assert mark not in text, mark


# -------------------------------------------------------------- signals and killed processes (CLI)
SWEEP = """
seeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]
metrics = ["tracking"]
chunk_size = 1
[scenario]
duration = 0.4
disturbance = "none"
[[controller]]
kind = "afc"
params = { filter_tau = 0.02 }
grid = { k_in = [0.5, 1.0] }
"""


def start_cli(tmp_path: Path, backend: str = "processes", sweep_text: str = SWEEP,
              **popen) -> tuple[subprocess.Popen, Path]:
    sweep = tmp_path / "s.toml"
    sweep.write_text(sweep_text)
    out = tmp_path / "m.parquet"
    cmd = [sys.executable, "-m", "biped_env.experiments", str(sweep), "--out", str(out), "--no-progress",
           "--backend", backend, "--workers", "2"]
    popen.setdefault("env", ENV)
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **popen)
    return proc, out


def wait_for_records(proc: subprocess.Popen, out: Path, n: int) -> None:
    journal = journal_path(out)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= n + 1:  # the header, n records
            return
        time.sleep(0.01)
    raise AssertionError(f"the sweep ended (rc {proc.poll()}) or stalled before {n} records")


def workers_of(proc: subprocess.Popen) -> list[psutil.Process]:
    return psutil.Process(proc.pid).children(recursive=True)


def assert_gone(processes: list[psutil.Process], within: float = 15.0) -> None:
    _, alive = psutil.wait_procs(processes, timeout=within)
    assert not alive, f"orphaned workers still alive: {alive}"


def _default_sigint() -> None:
    """In the CLI's child before exec: Ctrl-C's default action, even when this test runs where
    SIGINT is ignored (a background job of a non-interactive shell), which the child would
    inherit (and then rightly ignore Ctrl-C)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_and_sigterm_stop_cleanly_with_a_resume_line(tmp_path, signum, status) -> None:
    proc, out = start_cli(tmp_path, start_new_session=True, preexec_fn=_default_sigint)
    wait_for_records(proc, out, 2)
    workers = workers_of(proc)
    assert workers
    # Ctrl-C in a terminal signals the whole foreground process group, workers included.
    os.killpg(proc.pid, signum) if signum == signal.SIGINT else proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("interrupted: saved ") and "of 24 records to" in lines[0]
    assert lines[0].endswith("rerun the same command to resume")
    saved = int(lines[0].split()[2])
    assert saved == len(load_records(out)) >= 2
    assert_gone(workers)
    assert not lock_path(out).exists()


def test_an_interrupt_during_the_journal_write_is_counted_with_that_batch(tmp_path, monkeypatch) -> None:
    """The race the CLI's SIGTERM test met under load: the signal lands while a batch's journal
    line is being written (fsync). The interrupt waits for the batch to be stored, so the count in
    the message is what the journal holds."""
    class Interrupting(Journal):
        def write(self, rows):
            super().write(rows)
            os.kill(os.getpid(), signal.SIGINT)  # handled at the next bytecode: inside this write
            time.sleep(0.05)

    monkeypatch.setattr(sweep_module, "Journal", Interrupting)
    out = tmp_path / "m.parquet"
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # (ignored in a background job)
    try:
        with pytest.raises(KeyboardInterrupt) as caught:
            run(tiny_jobs(3), chunk_size=1, out=out, progress=False)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert caught.value.saved == len(load_records(out)) == 1 and caught.value.total == 3


@pytest.mark.slow
def test_kill_9_of_the_cli_leaves_no_worker_and_no_held_pipe(tmp_path) -> None:
    kill_cli_at_a_random_moment(tmp_path, random.Random(0))


@pytest.mark.slow
@pytest.mark.parametrize("trial", range(1, 6))
def test_kill_9_of_the_cli_at_random_moments(tmp_path, trial) -> None:
    kill_cli_at_a_random_moment(tmp_path, random.Random(trial))


def kill_cli_at_a_random_moment(tmp_path: Path, rng: random.Random) -> None:
    proc, out = start_cli(tmp_path)
    wait_for_records(proc, out, 1)
    time.sleep(rng.uniform(0.0, 0.5))
    workers = workers_of(proc)
    proc.kill()
    proc.communicate(timeout=60)  # returns only once no worker holds the pipes
    assert_gone(workers)
    # The lock died with its holder, and the rerun resumes to the same table as a fresh run.
    jobs, _ = jobs_from_spec({"seeds": list(range(12)), "metrics": ["tracking"],
                              "scenario": {"duration": 0.4, "disturbance": "none"},
                              "controller": [{"kind": "afc", "params": {"filter_tau": 0.02},
                                              "grid": {"k_in": [0.5, 1.0]}}]})
    resumed = run(jobs, chunk_size=1, out=out, progress=False)
    fresh = run(jobs, chunk_size=1, progress=False)
    pd.testing.assert_frame_equal(comparable(resumed), comparable(fresh), check_exact=True, check_dtype=False)


@pytest.mark.slow
def test_kill_9_of_a_worker_is_retried_and_the_sweep_completes(tmp_path) -> None:
    proc, out = start_cli(tmp_path)
    wait_for_records(proc, out, 2)
    workers = workers_of(proc)
    workers[0].kill()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    frame = pd.read_parquet(out)
    assert len(frame) == 24 and (frame["status"] == "stable").all()


@pytest.mark.slow
def test_a_second_cli_run_on_a_busy_out_file_is_refused_and_the_first_keeps_everything(tmp_path) -> None:
    """The audit's reproduction: the same sweep with another duration on the same file, started
    while the first runs. It is refused (the lock; or, should the first have finished meanwhile on
    a loaded machine, the changed job list), and the first run's records are all kept."""
    longer = SWEEP.replace("seeds = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]", f"seeds = {list(range(36))}")
    proc, out = start_cli(tmp_path, sweep_text=longer)
    wait_for_records(proc, out, 1)
    sweep = tmp_path / "other.toml"
    sweep.write_text(longer.replace("duration = 0.4", "duration = 0.2"))
    second = subprocess.run([sys.executable, "-m", "biped_env.experiments", str(sweep), "--out", str(out),
                             "--no-progress"], env=ENV, capture_output=True, text=True, timeout=120)
    first_running = proc.poll() is None
    assert second.returncode == 2, second.stderr
    if first_running:
        assert f"in use by another sweep (pid {proc.pid} on host" in second.stderr
    else:
        assert "another job list" in second.stderr
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    frame = pd.read_parquet(out)
    assert len(frame) == 72 and (frame["scenario.duration"] == 0.4).all()


# -------------------------------------------------------------- planning streams
def test_lazy_grids_ids_fingerprints_and_batches_are_those_of_the_job_list() -> None:
    """GridJobs is grid() made lazily; a plan's ids, fingerprint and batches are those the job
    list defines (an independent derivation of each here: the whole JSON payload, the sorted id
    strings, the grouping by model and twin in dicts)."""
    import dataclasses
    import hashlib

    from biped_env.experiments import GridJobs, plan, plan_chunks, sweep_fingerprint
    from biped_env.experiments.jobs import _canonical, model_key

    args = ("afc", Scenario(duration=0.05), range(3), {"filter_tau": None}, {"k_in": [0.5, 1, 2.5]},
            {"disturbance": ["none", "paper"], "plant_mass_scale": [0.8, 1.0]})
    lazy, listed = GridJobs(*args), grid(*args)
    assert len(lazy) == len(listed) == 36 and list(lazy) == listed
    assert [lazy[i] for i in range(-36, 36)] == listed + listed and lazy[5:9] == listed[5:9]
    for spec in listed + [job("pd", Scenario(name="ü", env=(("reset_noise_scale", 0.1),)), 2, mode="direct")]:
        payload = {"kind": spec.kind, "params": [[k, v] for k, v in spec.params],
                   "scenario": dataclasses.asdict(spec.scenario), "seed": int(spec.seed),
                   "metrics": sorted(spec.metrics)}
        text = json.dumps(_canonical(payload), sort_keys=True, separators=(",", ":"), default=repr)
        assert job_id(spec) == hashlib.sha256(text.encode()).hexdigest()[:16]
    the_plan = plan(lazy)
    assert the_plan.fingerprint == sweep_fingerprint(job_id(j) for j in listed)
    assert list(the_plan.keys()) == [job_id(j) for j in listed]
    groups: dict = {}
    for index, spec in enumerate(listed):
        groups.setdefault(model_key(spec), {}).setdefault((spec.params, spec.seed), []).append(index)
    expected = []
    for clusters in groups.values():
        members = [i for cluster in clusters.values() for i in cluster]
        expected.extend(members[i: i + 5] for i in range(0, len(members), 5))
    assert plan_chunks(listed, 5) == expected == [c.tolist() for c in the_plan.chunks(5)]
    assert len(expected) > 2 and len({model_key(listed[i]) for i in expected[0]}) == 1
    with_repeats = plan(listed + listed[:7])  # jobs with equal ids run once, the first kept
    assert list(with_repeats.keys()) == [job_id(j) for j in listed]


def _live_jobs_counter(monkeypatch) -> dict:
    """Count the Job objects alive at once among those a GridJobs makes (a weak set: a job
    dropped is no longer counted); ``peak`` is the most seen alive at one time."""
    import weakref

    live: weakref.WeakSet = weakref.WeakSet()
    stats = {"made": 0, "peak": 0}
    real = sweep_module.job

    def counting(*args, **kwargs):
        made = real(*args, **kwargs)
        live.add(made)
        stats["made"] += 1
        stats["peak"] = max(stats["peak"], len(live))
        return made

    monkeypatch.setattr(sweep_module, "job", counting)
    return stats


def _fake_batches(specs):
    """A batch's records without simulating: error records (metric columns NaN)."""
    return records_module.error_records(specs, "not simulated", reason="test")


def test_planning_holds_no_job_list_only_the_batches_in_flight(tmp_path, monkeypatch) -> None:
    """A sweep file's 1000 jobs are planned and run holding at most two batches of jobs (serial),
    and the plan holds the sweep's lazy sequence and a few arrays (36 bytes a job), never a list
    of jobs (hundreds of bytes each)."""
    from biped_env.experiments import plan

    stats = _live_jobs_counter(monkeypatch)
    monkeypatch.setattr(sweep_module, "record_batch", _fake_batches)

    def sweep(n_k: int):
        return jobs_from_spec({"seeds": list(range(10)), "metrics": ["tracking"],
                               "scenario": {"duration": 0.05, "disturbance": "none"},
                               "controller": [{"kind": "afc", "grid": {
                                   "k_in": [0.1 + 0.01 * i for i in range(n_k)],
                                   "filter_tau": [0.01, 0.02]}}]})[0]

    jobs = sweep(50)
    frame = run(jobs, chunk_size=16, out=tmp_path / "m.parquet", progress=False)
    assert len(frame) == 1000 and stats["made"] >= 2000  # each job made twice: planned, then sent
    assert stats["peak"] <= 2 * 16, stats  # the batch just run, and the next one being made

    kept = plan(jobs)  # what a plan holds: the lazy sequence itself, and 36 bytes a job
    assert kept.source is jobs and len(kept) == 1000
    arrays = (kept.index, kept.ids, kept.group, kept.twin, kept.sorted_ids)
    assert sum(a.nbytes for a in arrays) == 36 * 1000


@pytest.mark.slow
def test_a_million_job_sweep_reaches_its_first_batch_holding_one_batch_of_jobs(monkeypatch) -> None:
    """The issue's case: a 10⁶-job sweep file; the first batch is computed with at most one
    batch of jobs alive (planning made all 10⁶ and dropped each)."""
    stats = _live_jobs_counter(monkeypatch)

    class FirstBatch(Exception):
        pass

    def first_batch(specs):
        raise FirstBatch(len(specs))

    monkeypatch.setattr(sweep_module, "record_batch", first_batch)
    jobs, settings = jobs_from_spec({"seeds": list(range(10)), "metrics": ["tracking"],
                                     "scenario": {"duration": 0.05, "disturbance": "none"},
                                     "controller": [{"kind": "afc", "grid": {
                                         "k_in": [0.1 + 0.001 * i for i in range(1000)],
                                         "filter_tau": [0.01 + 0.0001 * i for i in range(100)]}}]})
    assert settings["n_jobs"] == 10**6
    with pytest.raises(FirstBatch, match="48"):
        run(jobs, progress=False)
    assert stats["made"] == 10**6 + 48 and stats["peak"] <= 2 * 48, stats


# -------------------------------------------------------------- a local Ray dies with the CLI
REAPED_SESSION = """
import os, subprocess, sys, time
from biped_env.experiments.backends import _start_reaper
session, other = sys.argv[1], sys.argv[2]
_start_reaper(session)
hold = "import sys, time; f = open(sys.argv[1], 'w'); time.sleep(600)"
spawn = ("import subprocess, sys, time; f = open(sys.argv[1], 'w'); "
         "subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)']); time.sleep(600)")
named = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)", session])
holder = subprocess.Popen([sys.executable, "-c", spawn, os.path.join(session, "log.txt")])
bystander = subprocess.Popen([sys.executable, "-c", hold, os.path.join(other, "log.txt")])
time.sleep(1.0)
print(named.pid, holder.pid, bystander.pid, flush=True)
time.sleep(600)
"""


def _short_dir(prefix: str) -> Path:
    """A directory under /tmp with a short path (Ray's socket paths must fit 107 characters)."""
    import tempfile

    return Path(tempfile.mkdtemp(prefix=prefix, dir="/tmp"))


def session_processes(folder: Path) -> list[psutil.Process]:
    """The live processes naming ``folder`` on their command line or holding a file (or their
    working directory) in it, found with psutil, and their children."""
    root, found = str(folder), []
    for proc in psutil.process_iter():
        try:
            if proc.status() == psutil.STATUS_ZOMBIE or proc.pid == os.getpid():
                continue
            paths = [proc.cwd(), *(f.path for f in proc.open_files())]
            if any(root in part for part in proc.cmdline()) or any(p.startswith(root) for p in paths):
                found.append(proc)
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            continue
    children = []
    for proc in found:
        try:
            children += proc.children(recursive=True)
        except psutil.NoSuchProcess:
            pass
    return [p for p in {p.pid: p for p in found + children}.values() if p.is_running()
            and p.status() != psutil.STATUS_ZOMBIE]


def test_the_ray_reaper_ends_its_sessions_processes_when_the_parent_is_killed() -> None:
    """Without Ray: a parent with a reaper, a process naming the session directory, one holding a
    file in it (with a child of its own that does neither), and a bystander holding a file in
    another directory. kill -9 of the parent: the session's three die, the bystander lives."""
    import shutil

    session, other = _short_dir("b5s"), _short_dir("b5o")
    parent = subprocess.Popen([sys.executable, "-c", REAPED_SESSION, str(session), str(other)], env=ENV,
                              stdout=subprocess.PIPE, text=True)
    try:
        named, holder, bystander = map(int, parent.stdout.readline().split())
        members = session_processes(session)
        assert {named, holder} <= {p.pid for p in members} and len(members) >= 4, members  # + the reaper
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 15
        while session_processes(session) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not session_processes(session), session_processes(session)
        assert psutil.pid_exists(bystander) and psutil.Process(bystander).status() != psutil.STATUS_ZOMBIE
        assert not session.exists()  # the reaper removed the session's directory
    finally:
        for proc in session_processes(other):
            proc.kill()
        parent.kill()
        shutil.rmtree(session, ignore_errors=True)
        shutil.rmtree(other, ignore_errors=True)


@pytest.mark.slow
def test_kill_9_of_a_cli_that_started_a_local_ray_leaves_no_ray_process(tmp_path) -> None:
    """The audit's reproduction: --backend ray without --address, kill -9 of the CLI after its
    first record. Every process of that Ray instance (found by its directory, under the CLI's
    TMPDIR: other Ray instances on this machine are not looked at) is gone within 30 s."""
    pytest.importorskip("ray")
    import shutil

    temp = _short_dir("b5r")
    try:
        proc, out = start_cli(tmp_path, backend="ray", env={**ENV, "TMPDIR": str(temp)})
        wait_for_records(proc, out, 1)
        ray_processes = session_processes(temp)
        names = " ".join(p.name() for p in ray_processes)
        assert "raylet" in names and len(ray_processes) >= 5, names
        proc.kill()
        proc.communicate(timeout=60)
        deadline = time.monotonic() + 30
        while session_processes(temp) and time.monotonic() < deadline:
            time.sleep(0.2)
        left = session_processes(temp)
        assert not left, [(p.pid, p.name()) for p in left]
        resumed = run(jobs_from_spec({"seeds": list(range(12)), "metrics": ["tracking"], "chunk_size": 1,
                                      "scenario": {"duration": 0.4, "disturbance": "none"},
                                      "controller": [{"kind": "afc", "params": {"filter_tau": 0.02},
                                                      "grid": {"k_in": [0.5, 1.0]}}]})[0],
                      chunk_size=1, out=out, progress=False)
        assert len(resumed) == 24 and (resumed["status"] == "stable").all()
    finally:
        for left in session_processes(temp):
            left.kill()
        shutil.rmtree(temp, ignore_errors=True)


def test_every_test_the_guarantees_and_the_audit_name_exists() -> None:
    """docs/guarantees.md and benchmarks/sweep_audit.py cite tests by name: each is defined."""
    import re

    from benchmarks.sweep_audit import FILES, ROWS

    defined = {name for path in (ROOT / "tests").glob("test_*.py")
               for name in re.findall(r"^def (test_\w+)", path.read_text(), flags=re.M)}
    cited = set(re.findall(r"`(test_\w+)`", (ROOT / "docs" / "guarantees.md").read_text()))
    assert cited and cited <= defined, sorted(cited - defined)
    in_files = {name for path in FILES for name in re.findall(r"^def (test_\w+)", (ROOT / path).read_text(),
                                                               flags=re.M)}
    audited = {name for _, names in ROWS for name in names}
    assert audited <= in_files, sorted(audited - in_files)
