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
- **Size.** More than ``max_jobs`` jobs (default 10⁶) are refused before they are built, and
  planning streams (:func:`plan`): the list of jobs is never held, only their ids and the
  batches in flight.
"""

from __future__ import annotations

import bisect
import contextlib
import dataclasses
import itertools
import math
import os
import signal
import sys
import threading
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from biped_env.experiments.backends import BACKENDS, ChunkFailed, make_backend
from biped_env.experiments.jobs import (
    DEFAULT_METRICS,
    Job,
    fingerprint_of_ids,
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

__all__ = ["run", "grid", "iter_grid", "grid_size", "GridJobs", "ChainedJobs", "Plan", "plan", "plan_jobs",
           "plan_chunks", "DEFAULT_CHUNK_SIZE",
           "DEFAULT_MAX_JOBS", "JobListChanged", "SweepInterrupted", "TooManyJobs"]

# Jobs per chunk (one vector-env batch, one task). With their undisturbed twins (one per four
# disturbed jobs in a typical atlas) 48 jobs stay below the 64 copies from which the vector env
# steps with one mujoco.rollout thread per core (biped_env.sim.backends.ROLLOUT_THREADED_BATCH):
# so each worker uses one core, and N workers use N cores. A chunk of 48 two-second episodes is
# ≈ 0.5 s of compute, hundreds of times Ray's per-task overhead (benchmarks/scaling.py).
DEFAULT_CHUNK_SIZE = 48
# A sweep of more jobs is refused unless max_jobs says otherwise: planning streams (its time and
# memory to the first result: docs/results/sweep_planning.json), but a sweep holds its records
# until the table is written, and 10⁷ jobs plan for minutes before the first one runs.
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


class GridJobs(Sequence):
    """:func:`grid`'s jobs as a lazy sequence: job ``i`` is made when it is asked for (from the
    mixed-radix digits of ``i``: seeds fastest, then the parameter axes, then the scenario axes,
    each axis's last key fastest, as :func:`itertools.product` nests them), so a grid of 10⁶ jobs
    takes the memory of its axes, not of its jobs. Iterating makes them in order; ``grid(...)``
    is ``list(GridJobs(...))``. The arguments are checked when it is built."""

    def __init__(self, kind: str, scenario: Scenario, seeds: Iterable[int] = (0,),
                 params: Mapping[str, Any] | None = None,
                 param_grid: Mapping[str, Sequence[Any]] | None = None,
                 scenario_grid: Mapping[str, Sequence[Any]] | None = None,
                 metrics: Sequence[str] = DEFAULT_METRICS, label: str = "") -> None:
        self._params = dict(params or {})
        self._scen_axes = _check_axes(scenario_grid or {}, "scenario_grid")
        self._par_axes = _check_axes(param_grid or {}, "param_grid")
        fields = {f.name for f in dataclasses.fields(type(scenario))}  # a Scenario's or a WalkScenario's
        bad = set(self._scen_axes) - fields
        if bad:
            raise ValueError(f"scenario_grid: unknown Scenario fields {sorted(bad)}")
        both = set(self._par_axes) & set(self._params)
        if both:
            raise ValueError(f"param_grid and params both set {sorted(both)}")
        self._seeds = _check_seeds(seeds)
        self._kind, self._scenario, self._metrics, self._label = kind, scenario, tuple(metrics), label
        self._n_scen = math.prod(len(v) for v in self._scen_axes.values())
        self._n_par = math.prod(len(v) for v in self._par_axes.values())
        self._scenarios: dict[int, Scenario] = {}  # the last few scenarios made, by scenario index

    def __len__(self) -> int:
        return self._n_scen * self._n_par * len(self._seeds)

    def _scenario_at(self, index: int) -> Scenario:
        """The scenario of scenario-axes index ``index`` (cached: neighbouring jobs share it)."""
        scen = self._scenarios.get(index)
        if scen is None:
            values = _digits(index, self._scen_axes)
            scen = dataclasses.replace(self._scenario, **dict(zip(self._scen_axes, values, strict=True)))
            if len(self._scenarios) >= 256:
                self._scenarios.clear()
            self._scenarios[index] = scen
        return scen

    def _make(self, scen: Scenario, par_values: Sequence[Any], seed: int) -> Job:
        p = {**self._params, **dict(zip(self._par_axes, par_values, strict=True))}
        return job(self._kind, scen, seed, label=self._label or self._kind, metrics=self._metrics, **p)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise TypeError(f"GridJobs indices must be integers or slices, not {type(index).__name__}")
        n = len(self)
        index = int(index) + (n if index < 0 else 0)
        if not 0 <= index < n:
            raise IndexError(f"job index {index} out of range for a grid of {n} jobs")
        rest, seed = divmod(index, len(self._seeds))
        scen_index, par_index = divmod(rest, self._n_par)
        return self._make(self._scenario_at(scen_index), _digits(par_index, self._par_axes),
                          self._seeds[seed])

    def __iter__(self) -> Iterator[Job]:
        for scen_index in range(self._n_scen):
            scen = self._scenario_at(scen_index)
            for par_values in itertools.product(*self._par_axes.values()):
                for seed in self._seeds:
                    yield self._make(scen, par_values, seed)


def _digits(index: int, axes: Mapping[str, Sequence[Any]]) -> list[Any]:
    """The values of ``axes`` at position ``index`` of their product (the last axis fastest)."""
    values = []
    for axis in reversed(list(axes.values())):
        index, digit = divmod(index, len(axis))
        values.append(axis[digit])
    return values[::-1]


class ChainedJobs(Sequence):
    """Sequences of jobs one after the other, lazily (a sweep file's controllers)."""

    def __init__(self, parts: Sequence[Sequence[Job]]) -> None:
        self._parts = list(parts)
        self._starts = list(itertools.accumulate((len(p) for p in self._parts), initial=0))

    def __len__(self) -> int:
        return self._starts[-1]

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        n = len(self)
        index = int(index) + (n if index < 0 else 0)
        if not 0 <= index < n:
            raise IndexError(f"job index {index} out of range for a sweep of {n} jobs")
        part = bisect.bisect_right(self._starts, index) - 1
        return self._parts[part][index - self._starts[part]]

    def __iter__(self) -> Iterator[Job]:
        for part in self._parts:
            yield from part


def iter_grid(kind: str, scenario: Scenario, seeds: Iterable[int] = (0,),
              params: Mapping[str, Any] | None = None,
              param_grid: Mapping[str, Sequence[Any]] | None = None,
              scenario_grid: Mapping[str, Sequence[Any]] | None = None,
              metrics: Sequence[str] = DEFAULT_METRICS, label: str = "") -> Iterator[Job]:
    """:func:`grid`'s jobs one at a time (a huge grid is never held whole). Its arguments are
    checked when it is called, its jobs when they are made. :class:`GridJobs` is the same grid
    as a lazy sequence, which :func:`run` plans without holding its jobs."""
    return iter(GridJobs(kind, scenario, seeds, params, param_grid, scenario_grid, metrics, label))


def grid(kind: str, scenario: Scenario, seeds: Iterable[int] = (0,), params: Mapping[str, Any] | None = None,
         param_grid: Mapping[str, Sequence[Any]] | None = None,
         scenario_grid: Mapping[str, Sequence[Any]] | None = None,
         metrics: Sequence[str] = DEFAULT_METRICS, label: str = "") -> list[Job]:
    """The product of ``scenario_grid`` (Scenario fields → values) × ``param_grid`` (controller
    parameters → values) × ``seeds``, controller ``kind`` with the fixed ``params``; one
    :class:`Job` each, in that nesting order (:func:`iter_grid` makes them one at a time)."""
    return list(GridJobs(kind, scenario, seeds, params, param_grid, scenario_grid, metrics, label))


def too_many_jobs(count: int | None, max_jobs: int) -> TooManyJobs:
    size = f"{count} jobs" if count is not None else f"more than {max_jobs} jobs"
    return TooManyJobs(f"the sweep has {size}, above max_jobs = {max_jobs} (--max-jobs): a job is one "
                       f"episode, and a sweep's records are held in memory until its table is written; "
                       f"split the sweep, or raise --max-jobs if this is what you mean")


# ------------------------------------------------------------------------------------------ planning
def _job_codes(spec: Job, groups: dict[tuple, int]) -> tuple[int, int]:
    """The job's group (its :func:`~biped_env.experiments.jobs.model_key`, numbered in order of
    first appearance in ``groups``) and the hash of its twin key (params, seed): jobs of one group
    with equal twin keys share an undisturbed twin."""
    key = model_key(spec)
    group = groups.get(key)
    if group is None:
        group = groups[key] = len(groups)
    return group, hash((spec.params, spec.seed))


def _cut(group: np.ndarray, twin: np.ndarray, chunk_size: int) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """The batches of jobs with these codes: ``(order, spans)``, the batch ``k`` being
    ``order[spans[k][0]:spans[k][1]]`` (positions). Groups come in order of first appearance, and
    in each group the jobs of one twin key next to each other (twin keys in order of first
    appearance, jobs in their order); each group is cut into pieces of ``chunk_size`` jobs."""
    n = len(group)
    pairs = np.stack([group.astype(np.int64), twin.astype(np.int64)], axis=1)
    _, first, inverse = np.unique(pairs, axis=0, return_index=True, return_inverse=True)
    cluster_first = first[inverse.reshape(-1)]  # each job's cluster: the position of its first member
    order = np.lexsort((np.arange(n), cluster_first, group))
    ends = np.flatnonzero(np.diff(group[order])) + 1
    spans = []
    for start, stop in zip([0, *ends.tolist()], [*ends.tolist(), n], strict=True):
        spans.extend((i, min(i + chunk_size, stop)) for i in range(start, stop, chunk_size))
    return order, spans


class Plan:
    """A sweep's distinct jobs, held compactly: ``source`` (a sequence of jobs, possibly lazy) and,
    for each distinct job in job order, its place in ``source``, its id (a uint64), its group and
    twin codes, and the ids sorted: 36 bytes a job, so a plan of 10⁶ jobs takes ≈ 36 MB whatever
    the jobs. Jobs are
    made from ``source`` again when their batch is sent (:meth:`chunks`)."""

    def __init__(self, source: Sequence[Job], index: np.ndarray, ids: np.ndarray, group: np.ndarray,
                 twin: np.ndarray) -> None:
        self.source, self.index, self.ids, self.group, self.twin = source, index, ids, group, twin
        self.sorted_ids = np.sort(ids)
        self.fingerprint = fingerprint_of_ids(self.sorted_ids)

    def __len__(self) -> int:
        return len(self.ids)

    def job(self, position: int) -> Job:
        return self.source[int(self.index[position])]

    def key(self, position: int) -> str:
        return f"{int(self.ids[position]):016x}"

    def keys(self) -> Iterator[str]:
        for value in self.ids.tolist():
            yield f"{value:016x}"

    def contains(self, keys: Iterable[str]) -> np.ndarray:
        """For each job id in ``keys``: is it one of this plan's jobs?"""
        values, valid = ids_as_uint64(keys)
        found = np.zeros(len(values), dtype=bool)
        where = np.searchsorted(self.sorted_ids, values)
        inside = where < len(self.sorted_ids)
        found[inside] = self.sorted_ids[where[inside]] == values[inside]
        return found & valid

    def chunks(self, chunk_size: int, pending: np.ndarray | None = None) -> Iterator[np.ndarray]:
        """The batches (arrays of positions, see :func:`_cut`), made one at a time; with
        ``pending`` (a mask over positions), each batch without its jobs that are not pending,
        and empty batches left out (a resume keeps the cut of the whole sweep)."""
        order, spans = _cut(self.group, self.twin, chunk_size)
        for start, stop in spans:
            chunk = order[start:stop]
            if pending is not None:
                chunk = chunk[pending[chunk]]
            if len(chunk):
                yield chunk


def ids_as_uint64(keys: Iterable[str]) -> tuple[np.ndarray, np.ndarray]:
    """Job ids (16 hex digits) as uint64s, and which of them were such ids (others are 0)."""
    values, valid = [], []
    for key in keys:
        ok = isinstance(key, str) and len(key) == 16 and not key.strip("0123456789abcdef")
        values.append(int(key, 16) if ok else 0)
        valid.append(ok)
    return np.array(values, dtype=np.uint64), np.array(valid, dtype=bool)


def _source(jobs: Iterable[Job], max_jobs: int) -> Sequence[Job]:
    """``jobs`` as a sequence: a sequence (a list, :class:`GridJobs`) as it is; any other iterable
    read into a list, at most ``max_jobs`` + 1 of them (:class:`TooManyJobs`)."""
    if isinstance(jobs, Sequence) and not isinstance(jobs, (str, bytes)):
        if len(jobs) > max_jobs:
            raise too_many_jobs(len(jobs), max_jobs)
        return jobs
    if hasattr(jobs, "__len__") and len(jobs) > max_jobs:
        raise too_many_jobs(len(jobs), max_jobs)
    source = []
    for spec in jobs:
        if len(source) >= max_jobs:
            raise too_many_jobs(None, max_jobs)
        source.append(spec)
    return source


def plan(jobs: Iterable[Job], max_jobs: int = DEFAULT_MAX_JOBS) -> Plan:
    """The :class:`Plan` of ``jobs``, in one pass that holds no job: each job is made, validated
    (:func:`~biped_env.experiments.jobs.validate_job`), reduced to its id and codes, and dropped.
    Jobs with equal ids run once (the first is kept). More than ``max_jobs`` jobs raise
    :class:`TooManyJobs` before any is made (a sequence) or read (an iterator); none raises
    ValueError."""
    source = _source(jobs, max_jobs)
    n = len(source)
    ids = np.empty(n, dtype=np.uint64)
    group = np.empty(n, dtype=np.int32)
    twin = np.empty(n, dtype=np.int64)
    groups: dict[tuple, int] = {}
    count = 0
    for index, spec in enumerate(source):
        if index >= n:
            raise ValueError(f"jobs: the sequence yields more jobs than its length {n}")
        validate_job(spec, index)
        ids[index] = int(job_id(spec), 16)
        group[index], twin[index] = _job_codes(spec, groups)
        count += 1
    if count != n:
        raise ValueError(f"jobs: the sequence yields {count} jobs, not its length {n}")
    if not n:
        raise ValueError("jobs: the sweep has no jobs")
    _, first = np.unique(ids, return_index=True)
    if len(first) == n:
        index = np.arange(n, dtype=np.int64)
    else:
        index = np.sort(first).astype(np.int64)
    return Plan(source, index, ids[index], group[index], twin[index])


def plan_jobs(jobs: Iterable[Job], max_jobs: int = DEFAULT_MAX_JOBS) -> tuple[list[str], list[Job]]:
    """The distinct jobs of ``jobs`` (by :func:`~biped_env.experiments.jobs.job_id`, first one
    kept) and their ids, each validated, as lists (:func:`plan` is the compact form that
    :func:`run` uses). Reads at most ``max_jobs`` + 1 of them: more raise :class:`TooManyJobs`;
    none raises ValueError."""
    p = plan(jobs, max_jobs)
    return list(p.keys()), [p.job(k) for k in range(len(p))]


def plan_chunks(jobs: Sequence[Job], chunk_size: int = DEFAULT_CHUNK_SIZE) -> list[list[int]]:
    """Indices of ``jobs`` cut into batches (see the module's docstring)."""
    _check_positive("chunk_size", chunk_size)
    groups: dict[tuple, int] = {}
    codes = [_job_codes(spec, groups) for spec in jobs]
    if not codes:
        return []
    order, spans = _cut(np.array([c[0] for c in codes], dtype=np.int32),
                        np.array([c[1] for c in codes], dtype=np.int64), chunk_size)
    return [order[start:stop].tolist() for start, stop in spans]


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


def _target(existing: Existing, plan: Plan, append: bool, out: Path) -> dict[str, Any]:
    """The description ({"fingerprint", "jobs"}) of the job list the out file will hold, or
    :class:`JobListChanged` if it holds another list's records and ``append`` is False."""
    fingerprint = plan.fingerprint
    held = list(existing.ids)
    if append:
        others = [key for key, inside in zip(held, plan.contains(held), strict=True) if not inside]
        if not others:
            return {"fingerprint": fingerprint, "jobs": len(plan)}
        values, valid = ids_as_uint64(others)
        if valid.all():
            union = np.union1d(plan.sorted_ids, values)
            return {"fingerprint": fingerprint_of_ids(union), "jobs": len(union)}
        ids = set(plan.keys()) | set(others)  # ids of another form: the plain definition
        return {"fingerprint": sweep_fingerprint(ids), "jobs": len(ids)}
    if existing.journal_header is not None:
        previous, count = existing.journal_header["fingerprint"], existing.journal_header.get("jobs")
    elif existing.has_table:
        previous, count = existing.table_fingerprint, len(existing.table_ids)
    elif held and not plan.contains(held).all():  # a journal from before fingerprints
        previous, count = sweep_fingerprint(held), None
    else:
        previous, count = fingerprint, len(plan)
    if previous != fingerprint:
        held = f"{count} jobs" if count is not None else "other jobs"
        raise JobListChanged(
            f"out: {str(out)!r} holds the records of another job list ({held}, fingerprint {previous}; "
            f"this sweep: {len(plan)} jobs, fingerprint {fingerprint}): pass --append (append=True) to add "
            f"this sweep's jobs to it, or choose another --out")
    return {"fingerprint": fingerprint, "jobs": len(plan)}


def _check_writable(existing: Existing, plan: Plan, chunks: Iterable[np.ndarray], fmt: str) -> None:
    """A Parquet table of the existing records and this sweep's can be written: no column of the
    existing records (a hand-edited or damaged journal) holds a value of another kind than this
    sweep's records do there, or mixes kinds. One record per batch to run stands for this sweep's
    (made one at a time)."""
    if fmt != "parquet" or not existing.rows:
        return
    from biped_env.experiments.records import RECORD_KINDS

    kinds = dict(RECORD_KINDS)
    sampled = False
    for chunk in chunks:
        _add_kinds(kinds, plan.job(chunk[0]))
        sampled = True
    if not sampled:
        _add_kinds(kinds, plan.job(0))
    check_record_types(existing.rows, existing.sources, kinds)


def expected_kinds(specs: Sequence[Job]) -> dict[str, str]:
    """The kind ("number", "bool", "str") of each column the records of ``specs`` have."""
    from biped_env.experiments.records import RECORD_KINDS

    kinds = dict(RECORD_KINDS)
    for spec in specs:
        _add_kinds(kinds, spec)
    return kinds


def _add_kinds(kinds: dict[str, str], spec: Job) -> None:
    from biped_env.experiments.records import metric_columns
    from biped_env.experiments.table import _kind

    for column, value in base_record(spec).items():
        kind = _kind(value)
        if kind in ("number", "bool", "str"):
            kinds[column] = kind
    kinds.update(dict.fromkeys(metric_columns(spec, foot=True), "number"))


def run(jobs: Iterable[Job], backend: str = "serial", *, workers: int | None = None,
        address: str | None = None, chunk_size: int = DEFAULT_CHUNK_SIZE,
        out: os.PathLike | str | None = None, format: str | None = None, progress: bool = True,
        desc: str | None = None, append: bool = False, retry_errors: bool = False,
        max_jobs: int = DEFAULT_MAX_JOBS):
    """Run ``jobs`` on ``backend`` ("serial", "processes" or "ray") and return a pandas DataFrame
    with one record per distinct job (:mod:`biped_env.experiments.records`), in job order (then,
    with ``append``, the out file's other records).

    Args:
      jobs: a sequence of jobs (a list, :class:`GridJobs`, a sweep file's jobs), or any iterable
        (read into a list, at most ``max_jobs`` + 1 of them).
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
      max_jobs: refuse a sweep of more jobs (:class:`TooManyJobs`).

    Planning streams (:func:`plan`): one pass validates every job and keeps only its id and batch
    codes (36 bytes a job); batches are then made one at a time as the backend asks for them, so
    a sweep holds its jobs' records, the ids and the batches in flight, never its list of jobs.
    Jobs with equal :func:`~biped_env.experiments.jobs.job_id` run once. Every job is validated
    before anything runs or is written (:class:`~biped_env.experiments.jobs.JobError`).
    Raises :class:`SweepInterrupted` on Ctrl-C, after stopping the workers.
    """
    _check_options(backend, chunk_size, max_jobs, workers)
    if address is not None and backend != "ray":
        raise ValueError(f"address: only the ray backend connects to a cluster, not {backend!r}")
    if out is not None:  # the out path before the jobs: a bad one costs no planning
        fmt = table_format(out, format)
        out = check_out_path(out)
    the_plan = plan(jobs, max_jobs)
    sweep = {"fingerprint": the_plan.fingerprint, "jobs": len(the_plan)}
    if out is None:
        done: dict[str, dict[str, Any]] = {}
        _execute(the_plan, the_plan.chunks(chunk_size), len(the_plan), done, None, backend, workers, address,
                 progress, desc)
        return _frame(the_plan, done, sweep)
    with OutLock(out):
        existing = load_existing(out, fmt)
        target = _target(existing, the_plan, append, out)
        done = {row["job_id"]: row for row in existing.rows}
        if retry_errors:
            errors = [key for key, row in done.items() if row.get("status") == "error"]
            for key, inside in zip(errors, the_plan.contains(errors), strict=True):
                if inside:
                    del done[key]
        pending = _pending(the_plan, done)
        todo = int(pending.sum())
        _check_writable(existing, the_plan, the_plan.chunks(chunk_size, pending), fmt)
        journal = None
        if todo:
            header = None if existing.journal_header == target else target
            journal = Journal(journal_path(out), header)
        _execute(the_plan, the_plan.chunks(chunk_size, pending), todo, done, journal, backend, workers,
                 address, progress, desc)
        frame = _frame(the_plan, done, target)
        write_table(frame, out, fmt, sweep=target)
        journal_path(out).unlink(missing_ok=True)
    return frame


@contextlib.contextmanager
def _interrupts_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back while a batch's records are stored (in ``done``, the journal,
    the count of saved records), so that an interrupt never lands between the journal's fsync and
    the count: a signal that arrives meanwhile is handled, by the handler it would have met,
    when the block ends. In the main thread only (where Python runs signal handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    names = (signal.SIGINT, signal.SIGTERM)
    previous = {signum: signal.signal(signum, lambda signum, _frame: caught.append(signum))
                for signum in names}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if caught:
            handler = previous[caught[0]]
            if callable(handler):
                handler(caught[0], None)  # e.g. KeyboardInterrupt, or the CLI's SIGTERM
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), caught[0])  # the default action, now


def _pending(the_plan: Plan, done: Mapping[str, Any]) -> np.ndarray:
    """A mask over the plan's jobs: those without a record in ``done``."""
    values, valid = ids_as_uint64(done)
    return ~np.isin(the_plan.ids, values[valid])


def _frame(the_plan: Plan, done: dict[str, dict[str, Any]], sweep: dict[str, Any]):
    """The table: this sweep's records in job order, then the out file's others (``append``)."""
    keys = list(done)
    others = [done[key] for key, inside in zip(keys, the_plan.contains(keys), strict=True) if not inside]
    frame = to_frame([done[key] for key in the_plan.keys()] + others)
    frame.attrs["sweep"] = {**sweep, "sweep_jobs": len(the_plan)}
    return frame


def _execute(the_plan: Plan, chunks: Iterator[np.ndarray], todo: int, done: dict[str, dict[str, Any]],
             journal: Journal | None, backend: str, workers: int | None, address: str | None,
             progress: bool, desc: str | None) -> None:
    """Run the batches ``chunks`` (positions in ``the_plan``; ``todo`` jobs in all), each made
    when the backend takes it: each finished batch's records into ``done`` (by job id) and
    ``journal``. Only the batches in flight are held. A batch that no worker survived becomes
    error records."""
    from tqdm import tqdm

    total = len(the_plan)
    bar = tqdm(total=total, initial=total - todo, desc=desc, disable=not progress, unit="job",
               file=sys.stderr, dynamic_ncols=True)
    in_flight: dict[int, tuple[np.ndarray, list[Job]]] = {}

    def batches() -> Iterator[list[Job]]:
        for index, chunk in enumerate(chunks):
            specs = [the_plan.job(k) for k in chunk]
            in_flight[index] = (chunk, specs)
            yield specs

    runner = results = None
    computed = 0
    try:
        if todo:
            runner = make_backend(backend, workers, address)
            results = runner.map(record_batch, batches())
            for index, result in results:
                chunk, specs = in_flight.pop(index)
                if isinstance(result, ChunkFailed):
                    result = error_records(specs, result.message, reason="worker_died")
                with _interrupts_deferred():  # the records, the journal and the count agree
                    for k, row in zip(chunk.tolist(), result, strict=True):  # rows in the chunk's order
                        key = the_plan.key(k)
                        row["job_id"] = key
                        done[key] = row
                    if journal is not None:
                        journal.write(result)
                    computed += len(result)
                bar.update(len(result))
    except KeyboardInterrupt as err:
        saved = total - todo + computed
        raise SweepInterrupted(saved, total, journal.path if journal is not None else None,
                               getattr(err, "signum", signal.SIGINT)) from None
    finally:
        if results is not None:
            results.close()
        bar.close()
        if runner is not None:
            runner.close()
        if journal is not None:
            journal.close()
