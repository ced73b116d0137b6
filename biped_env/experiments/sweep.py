"""``run(jobs, backend=...)``: a sweep of jobs to a table of records, resumable.

    from biped_env.experiments import Scenario, grid, run

    jobs = grid("afc", Scenario(), seeds=range(3), params={"filter_tau": 0.02},
                param_grid={"k_in": [0.5, 1.0, 1.5]},
                scenario_grid={"plant_mass_scale": [0.8, 1.0, 1.2]},
                metrics=("tracking", "effort", "disturbance"))
    table = run(jobs, backend="processes", workers=2, out="sweep.parquet")

How a sweep is cut: jobs that share a model (:func:`~biped_env.experiments.jobs.model_key`) are
grouped, the jobs that share an undisturbed twin placed next to each other, and each group is cut
into chunks of at most ``chunk_size`` jobs. The cut depends on the job list and ``chunk_size``
only, never on the backend or the number of workers, and each chunk is one vector-env batch:
that is why every backend gives the same records bit for bit. A chunk is one task.

What :func:`run` promises (docs/guarantees.md, "Sweeps"):

- **Checked before anything runs.** Every job is validated first (:func:`~biped_env.experiments.jobs.
  validate_job`: its controller's parameter names, types, finiteness and ranges), as are the
  options and the out path; an error names the job, the parameter and the value, and nothing is
  computed or written.
- **One sweep per out file, one job list per out file.** ``out`` is locked for the run
  (:class:`~biped_env.experiments.table.OutLock`; a second run refuses, naming the holder). A run
  whose job list differs from the one the out file holds is refused (:class:`JobListChanged`)
  unless ``append=True``, which adds this sweep's jobs to the table.
- **Errors can be retried.** A job that raised is an error record; a rerun keeps it unless
  ``retry_errors=True``. A failing batch is bisected (``record_batch``).
- **Interrupts.** Ctrl-C (or SIGTERM through the CLI) stops the workers and raises
  :class:`SweepInterrupted` with the count of records saved; rerunning resumes.
- **Size.** More than ``max_jobs`` jobs (default 10⁶) are refused before they are built.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import signal
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from biped_env.experiments.backends import BACKENDS, ChunkFailed, make_backend
from biped_env.experiments.jobs import (
    DEFAULT_METRICS,
    Job,
    job,
    job_id,
    model_key,
    sweep_fingerprint,
    validate_job,
)
from biped_env.experiments.records import base_record, error_records, record_batch
from biped_env.experiments.scenario import Scenario
from biped_env.experiments.table import (
    Existing,
    Journal,
    OutLock,
    check_out_path,
    check_record_types,
    journal_path,
    load_existing,
    table_format,
    to_frame,
    write_table,
)

__all__ = ["run", "grid", "iter_grid", "grid_size", "plan_jobs", "plan_chunks", "DEFAULT_CHUNK_SIZE",
           "DEFAULT_MAX_JOBS", "JobListChanged", "SweepInterrupted", "TooManyJobs"]

# Jobs per chunk (one vector-env batch, one task). With their undisturbed twins (one per four
# disturbed jobs in a typical atlas) 48 jobs stay below the 64 copies from which the vector env
# steps with one mujoco.rollout thread per core (biped_env.sim.backends.ROLLOUT_THREADED_BATCH):
# so each worker uses one core, and N workers use N cores. A chunk of 48 two-second episodes is
# ≈ 0.5 s of compute, hundreds of times Ray's per-task overhead (benchmarks/scaling.py).
DEFAULT_CHUNK_SIZE = 48
# A sweep of more jobs is refused unless max_jobs says otherwise: 10⁶ jobs plan in about a
# minute and take about 1 GB before the first result.
DEFAULT_MAX_JOBS = 10**6


class TooManyJobs(ValueError):
    """A sweep larger than ``max_jobs`` (``--max-jobs``)."""


class JobListChanged(ValueError):
    """The out file holds the records of another job list (and ``append`` was not given)."""


class SweepInterrupted(KeyboardInterrupt):
    """The sweep was stopped (Ctrl-C, or SIGTERM through the CLI): ``saved`` of ``total``
    records are on disk in ``path`` (the out file's journal), and a rerun resumes from them."""

    def __init__(self, saved: int, total: int, path: os.PathLike | str | None,
                 signum: int = signal.SIGINT) -> None:
        super().__init__(saved, total, path, signum)
        self.saved, self.total, self.path, self.signum = saved, total, path, int(signum)

    @property
    def message(self) -> str:
        if self.path is None:
            return f"interrupted: {self.saved} of {self.total} records computed; none saved (no out file)"
        return (f"interrupted: saved {self.saved} of {self.total} records to {self.path}; "
                f"rerun the same command to resume")

    def __str__(self) -> str:
        return self.message


def _check_seeds(seeds: Iterable[int], where: str = "seeds") -> list[int]:
    seeds = list(seeds)
    if not seeds:
        raise ValueError(f"{where} must be a non-empty list of non-negative integers, got []")
    for seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"{where} must be non-negative integers, got {seed!r} in {seeds!r}")
    return seeds


def _check_axes(axes: Mapping[str, Sequence[Any]], where: str) -> dict[str, list]:
    out = {}
    for name, values in axes.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise ValueError(f"{where}.{name} must be a list of values, got {values!r}")
        values = list(values)
        if not values:
            raise ValueError(f"{where}.{name} must be a non-empty list of values, got []")
        out[name] = values
    return out


def grid_size(seeds: Sequence[int], param_grid: Mapping[str, Sequence[Any]] | None = None,
              scenario_grid: Mapping[str, Sequence[Any]] | None = None) -> int:
    """How many jobs :func:`grid` makes, without making them."""
    axes = [*(param_grid or {}).values(), *(scenario_grid or {}).values()]
    return len(seeds) * math.prod(len(values) for values in axes)


def iter_grid(kind: str, scenario: Scenario, seeds: Iterable[int] = (0,),
              params: Mapping[str, Any] | None = None,
              param_grid: Mapping[str, Sequence[Any]] | None = None,
              scenario_grid: Mapping[str, Sequence[Any]] | None = None,
              metrics: Sequence[str] = DEFAULT_METRICS, label: str = "") -> Iterator[Job]:
    """:func:`grid`'s jobs one at a time (a huge grid is never held whole). Its arguments are
    checked when it is called, its jobs when they are made."""
    params = dict(params or {})
    scen_axes = _check_axes(scenario_grid or {}, "scenario_grid")
    par_axes = _check_axes(param_grid or {}, "param_grid")
    fields = {f.name for f in dataclasses.fields(Scenario)}
    bad = set(scen_axes) - fields
    if bad:
        raise ValueError(f"scenario_grid: unknown Scenario fields {sorted(bad)}")
    both = set(par_axes) & set(params)
    if both:
        raise ValueError(f"param_grid and params both set {sorted(both)}")
    seeds = _check_seeds(seeds)
    return _grid_jobs(kind, scenario, seeds, params, par_axes, scen_axes, tuple(metrics), label)


def _grid_jobs(kind, scenario, seeds, params, par_axes, scen_axes, metrics, label) -> Iterator[Job]:
    for scen_values in itertools.product(*scen_axes.values()):
        scen = dataclasses.replace(scenario, **dict(zip(scen_axes, scen_values, strict=True)))
        for par_values in itertools.product(*par_axes.values()):
            p = {**params, **dict(zip(par_axes, par_values, strict=True))}
            for seed in seeds:
                yield job(kind, scen, seed, label=label or kind, metrics=metrics, **p)


def grid(kind: str, scenario: Scenario, seeds: Iterable[int] = (0,), params: Mapping[str, Any] | None = None,
         param_grid: Mapping[str, Sequence[Any]] | None = None,
         scenario_grid: Mapping[str, Sequence[Any]] | None = None,
         metrics: Sequence[str] = DEFAULT_METRICS, label: str = "") -> list[Job]:
    """The product of ``scenario_grid`` (Scenario fields → values) × ``param_grid`` (controller
    parameters → values) × ``seeds``, controller ``kind`` with the fixed ``params``; one
    :class:`Job` each, in that nesting order (:func:`iter_grid` makes them one at a time)."""
    return list(iter_grid(kind, scenario, seeds, params, param_grid, scenario_grid, metrics, label))


def too_many_jobs(count: int | None, max_jobs: int) -> TooManyJobs:
    size = f"{count} jobs" if count is not None else f"more than {max_jobs} jobs"
    return TooManyJobs(f"the sweep has {size}, above max_jobs = {max_jobs} (--max-jobs): a job is one "
                       f"episode, and 10⁶ of them take about 1 GB before the first result; split the "
                       f"sweep, or raise --max-jobs if this is what you mean")


def plan_jobs(jobs: Iterable[Job], max_jobs: int = DEFAULT_MAX_JOBS) -> tuple[list[str], list[Job]]:
    """The distinct jobs of ``jobs`` (by :func:`~biped_env.experiments.jobs.job_id`, first one
    kept) and their ids, each validated (:func:`~biped_env.experiments.jobs.validate_job`). Reads
    at most ``max_jobs`` + 1 of them: more raise :class:`TooManyJobs`; none raises ValueError."""
    if hasattr(jobs, "__len__") and len(jobs) > max_jobs:
        raise too_many_jobs(len(jobs), max_jobs)
    unique: dict[str, Job] = {}
    for index, spec in enumerate(jobs):
        if index >= max_jobs:
            raise too_many_jobs(None, max_jobs)
        validate_job(spec, index)
        unique.setdefault(job_id(spec), spec)
    if not unique:
        raise ValueError("jobs: the sweep has no jobs")
    return list(unique), list(unique.values())


def plan_chunks(jobs: Sequence[Job], chunk_size: int = DEFAULT_CHUNK_SIZE) -> list[list[int]]:
    """Indices of ``jobs`` cut into batches (see the module's docstring)."""
    _check_positive("chunk_size", chunk_size)
    groups: dict[tuple, dict[tuple, list[int]]] = {}
    for index, spec in enumerate(jobs):
        twin = (spec.params, spec.seed)
        groups.setdefault(model_key(spec), {}).setdefault(twin, []).append(index)
    chunks = []
    for clusters in groups.values():
        members = [i for cluster in clusters.values() for i in cluster]
        chunks.extend(members[i: i + chunk_size] for i in range(0, len(members), chunk_size))
    return chunks


def _check_positive(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")


def _check_options(backend: str, chunk_size: int, max_jobs: int, workers: int | None) -> None:
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    _check_positive("chunk_size", chunk_size)
    _check_positive("max_jobs", max_jobs)
    if workers is not None:
        _check_positive("workers", workers)


def _target(existing: Existing, order: Sequence[str], fingerprint: str, append: bool,
            out: Path) -> dict[str, Any]:
    """The description ({"fingerprint", "jobs"}) of the job list the out file will hold, or
    :class:`JobListChanged` if it holds another list's records and ``append`` is False."""
    plan = set(order)
    if append:
        ids = existing.ids | plan
        return {"fingerprint": sweep_fingerprint(ids), "jobs": len(ids)}
    if existing.journal_header is not None:
        previous, count = existing.journal_header["fingerprint"], existing.journal_header.get("jobs")
    elif existing.has_table:
        previous, count = existing.table_fingerprint, len(existing.table_ids)
    elif existing.rows and not existing.ids <= plan:  # a journal from before fingerprints
        previous, count = sweep_fingerprint(existing.ids), None
    else:
        previous, count = fingerprint, len(plan)
    if previous != fingerprint:
        held = f"{count} jobs" if count is not None else "other jobs"
        raise JobListChanged(
            f"out: {str(out)!r} holds the records of another job list ({held}, fingerprint {previous}; "
            f"this sweep: {len(plan)} jobs, fingerprint {fingerprint}): pass --append (append=True) to add "
            f"this sweep's jobs to it, or choose another --out")
    return {"fingerprint": fingerprint, "jobs": len(plan)}


def _check_writable(existing: Existing, specs: Sequence[Job], planned: Sequence[Sequence[int]],
                    fmt: str) -> None:
    """A Parquet table of the existing records and this sweep's can be written: no column of the
    existing records (a hand-edited or damaged journal) holds a value of another kind than this
    sweep's records do there, or mixes kinds. One record per batch stands for this sweep's."""
    if fmt != "parquet" or not existing.rows:
        return
    samples = [specs[chunk[0]] for chunk in planned] or specs[:1]
    check_record_types(existing.rows, existing.sources, expected_kinds(samples))


def expected_kinds(specs: Sequence[Job]) -> dict[str, str]:
    """The kind ("number", "bool", "str") of each column the records of ``specs`` have."""
    from biped_env.experiments.records import RECORD_KINDS, metric_columns
    from biped_env.experiments.table import _kind

    kinds = dict(RECORD_KINDS)
    for spec in specs:
        for column, value in base_record(spec).items():
            kind = _kind(value)
            if kind in ("number", "bool", "str"):
                kinds[column] = kind
        kinds.update(dict.fromkeys(metric_columns(spec, foot=True), "number"))
    return kinds


def run(jobs: Iterable[Job], backend: str = "serial", *, workers: int | None = None,
        address: str | None = None, chunk_size: int = DEFAULT_CHUNK_SIZE,
        out: os.PathLike | str | None = None, format: str | None = None, progress: bool = True,
        desc: str | None = None, append: bool = False, retry_errors: bool = False,
        max_jobs: int = DEFAULT_MAX_JOBS):
    """Run ``jobs`` on ``backend`` ("serial", "processes" or "ray") and return a pandas DataFrame
    with one record per distinct job (:mod:`biped_env.experiments.records`), in job order (then,
    with ``append``, the out file's other records).

    Args:
      workers: processes / local Ray CPUs (default: all CPUs); ignored by "serial".
      address: Ray only: an existing cluster's address ("auto", "HEAD_IP:6379").
      chunk_size: jobs per batch (one task each).
      out: a .parquet or .csv file. When given, it is locked for the run; finished batches go to
        its journal as they complete; an existing table/journal of the same job list is resumed
        (its finished jobs are skipped and kept); the whole table is written at the end.
      format: "parquet" or "csv" instead of the suffix of ``out``.
      progress: a tqdm bar over jobs (stderr).
      append: ``out`` may hold another job list's records: this sweep's jobs are added to them
        (without it, such an out file is refused: :class:`JobListChanged`).
      retry_errors: run again the jobs whose record in ``out`` is an error.
      max_jobs: refuse a sweep of more jobs (:class:`TooManyJobs`); ``jobs`` is read lazily.

    Jobs with equal :func:`~biped_env.experiments.jobs.job_id` run once. Every job is validated
    before anything runs or is written (:class:`~biped_env.experiments.jobs.JobError`).
    Raises :class:`SweepInterrupted` on Ctrl-C, after stopping the workers.
    """
    _check_options(backend, chunk_size, max_jobs, workers)
    if address is not None and backend != "ray":
        raise ValueError(f"address: only the ray backend connects to a cluster, not {backend!r}")
    order, specs = plan_jobs(jobs, max_jobs)
    fingerprint = sweep_fingerprint(order)
    if out is None:
        done: dict[str, dict[str, Any]] = {}
        _execute(specs, order, plan_chunks(specs, chunk_size), done, None, backend, workers, address,
                 progress, desc)
        return _frame(order, done, {"fingerprint": fingerprint, "jobs": len(order)})
    fmt = table_format(out, format)
    out = check_out_path(out)
    with OutLock(out):
        existing = load_existing(out, fmt)
        target = _target(existing, order, fingerprint, append, out)
        done = {row["job_id"]: row for row in existing.rows}
        if retry_errors:
            for key in order:
                if key in done and done[key].get("status") == "error":
                    del done[key]
        planned = [[i for i in chunk if order[i] not in done] for chunk in plan_chunks(specs, chunk_size)]
        planned = [chunk for chunk in planned if chunk]
        _check_writable(existing, specs, planned, fmt)
        journal = None
        if planned:
            header = None if existing.journal_header == target else target
            journal = Journal(journal_path(out), header)
        _execute(specs, order, planned, done, journal, backend, workers, address, progress, desc)
        frame = _frame(order, done, target)
        write_table(frame, out, fmt, sweep=target)
        journal_path(out).unlink(missing_ok=True)
    return frame


def _frame(order: Sequence[str], done: dict[str, dict[str, Any]], sweep: dict[str, Any]):
    """The table: this sweep's records in job order, then the out file's others (``append``)."""
    wanted = set(order)
    frame = to_frame([done[key] for key in order] + [row for key, row in done.items() if key not in wanted])
    frame.attrs["sweep"] = {**sweep, "sweep_jobs": len(order)}
    return frame


def _execute(specs: Sequence[Job], order: Sequence[str], planned: Sequence[Sequence[int]],
             done: dict[str, dict[str, Any]], journal: Journal | None, backend: str, workers: int | None,
             address: str | None, progress: bool, desc: str | None) -> None:
    """Run the ``planned`` chunks of ``specs``: each finished chunk's records into ``done`` (by job
    id) and ``journal``. A chunk that no worker survived becomes error records."""
    from tqdm import tqdm

    chunks = [[specs[i] for i in chunk] for chunk in planned]
    todo = sum(len(chunk) for chunk in chunks)
    bar = tqdm(total=len(specs), initial=len(specs) - todo, desc=desc, disable=not progress, unit="job",
               file=sys.stderr, dynamic_ncols=True)
    runner = results = None
    try:
        if chunks:
            runner = make_backend(backend, workers, address)
            results = runner.map(record_batch, chunks)
            for index, result in results:
                if isinstance(result, ChunkFailed):
                    result = error_records(chunks[index], result.message, reason="worker_died")
                for i, row in zip(planned[index], result, strict=True):  # rows come in the chunk's order
                    row["job_id"] = order[i]
                    done[order[i]] = row
                if journal is not None:
                    journal.write(result)
                bar.update(len(result))
    except KeyboardInterrupt as err:
        saved = sum(1 for key in order if key in done)
        raise SweepInterrupted(saved, len(order), journal.path if journal is not None else None,
                               getattr(err, "signum", signal.SIGINT)) from None
    finally:
        if results is not None:
            results.close()
        bar.close()
        if runner is not None:
            runner.close()
        if journal is not None:
            journal.close()
