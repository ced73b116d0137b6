"""Experiments at scale: declarative scenarios and jobs, batched runs, result tables, backends.

    from biped_env.experiments import Scenario, grid, run

    jobs = grid("afc", Scenario(noise=1.0), seeds=range(3), params={"filter_tau": 0.02},
                param_grid={"k_in": [0.5, 1.0, 1.5]}, metrics=("tracking", "effort", "disturbance"))
    table = run(jobs, backend="processes", out="sweep.parquet")   # a pandas DataFrame

or from the command line, ``python -m biped_env.experiments SWEEP.toml --backend ray --out
sweep.parquet``. Jobs that share a model (same scenario model, controller kind and non-numeric
parameters; disturbances and seeds may differ) run together in one batched vector env
(:class:`biped_env.pinned.vector.Biped5AFCVectorEnv`) with one batched controller whose numeric gains
are (N,) arrays. Controller kinds are the keys of ``controllers.REGISTRY``. Backends: "serial",
"processes" (``concurrent.futures``) and "ray" (``pip install "biped5afc[ray]"``); they give the
same records bit for bit. An interrupted sweep resumes from its output file; the promises a
sweep keeps (a lock on the out file, validation before compute, retries, clean interrupts) are
listed in :mod:`biped_env.experiments.sweep` and docs/guarantees.md.

The paper run (``benchmarks/paper/experiment.py``) uses the lower-level :func:`run_jobs`, which returns
nested result dicts with the trajectories for its figures.
"""

from biped_env.experiments.backends import BACKENDS, make_backend
from biped_env.experiments.episode import Trajectories, run_batch, run_episode, simulate
from biped_env.experiments.jobs import (
    BATCHED_PARAMS,
    DEFAULT_METRICS,
    METRICS,
    Job,
    JobError,
    batch_key,
    job,
    job_id,
    model_key,
    stacked_params,
    sweep_fingerprint,
    validate_job,
)
from biped_env.experiments.records import (
    RECOVERY_BAND,
    TIMING_COLUMNS,
    error_records,
    metric_columns,
    record_batch,
)
from biped_env.experiments.runner import chunk_jobs, run_jobs
from biped_env.experiments.scenario import DISTURBANCES, Scenario, noise_config
from biped_env.experiments.sweep import (
    DEFAULT_CHUNK_SIZE,
    DEFAULT_MAX_JOBS,
    GridJobs,
    JobListChanged,
    SweepInterrupted,
    TooManyJobs,
    grid,
    iter_grid,
    plan,
    plan_chunks,
    plan_jobs,
    run,
)
from biped_env.experiments.table import (
    JournalError,
    JournalWarning,
    OutFileBusy,
    RecordTypeError,
    load_records,
    to_frame,
    write_table,
)
from biped_env.experiments.walk_records import record_walk_batch, simulate_walk
from biped_env.experiments.walking import WalkScenario

__all__ = [
    "BACKENDS",
    "BATCHED_PARAMS",
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_MAX_JOBS",
    "DEFAULT_METRICS",
    "DISTURBANCES",
    "METRICS",
    "RECOVERY_BAND",
    "TIMING_COLUMNS",
    "Job",
    "JobError",
    "JobListChanged",
    "JournalError",
    "JournalWarning",
    "OutFileBusy",
    "RecordTypeError",
    "Scenario",
    "SweepInterrupted",
    "TooManyJobs",
    "Trajectories",
    "WalkScenario",
    "batch_key",
    "chunk_jobs",
    "error_records",
    "grid",
    "iter_grid",
    "GridJobs",
    "plan",
    "job",
    "job_id",
    "load_records",
    "make_backend",
    "metric_columns",
    "model_key",
    "noise_config",
    "plan_chunks",
    "plan_jobs",
    "record_batch",
    "record_walk_batch",
    "run",
    "run_batch",
    "run_episode",
    "run_jobs",
    "simulate",
    "simulate_walk",
    "stacked_params",
    "sweep_fingerprint",
    "to_frame",
    "validate_job",
    "write_table",
]
