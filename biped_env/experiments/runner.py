"""Share a list of jobs out as batches and run them (in this process or a process pool)."""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from biped_env.experiments.backends import _worker_init
from biped_env.experiments.episode import run_batch
from biped_env.experiments.jobs import Job, batch_key

__all__ = ["run_jobs", "chunk_jobs"]


def chunk_jobs(jobs: Sequence[Job], batch_size: int = 64, workers: int = 1) -> list[list[int]]:
    """Indices of ``jobs`` in batches: jobs of one :func:`batch_key`, at most ``batch_size`` each,
    and a group split in ``workers`` parts at least (so every worker gets some of a sweep)."""
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be a positive integer, got {batch_size!r}")
    groups: dict[tuple, list[int]] = {}
    for index, spec in enumerate(jobs):
        groups.setdefault(batch_key(spec), []).append(index)
    chunks: list[list[int]] = []
    for members in groups.values():
        size = min(batch_size, max(1, math.ceil(len(members) / max(1, workers))))
        chunks.extend(members[i: i + size] for i in range(0, len(members), size))
    return chunks


def run_jobs(jobs: Sequence[Job], workers: int = 1, desc: str | None = None,
             progress: bool = True, batch_size: int = 64) -> list[dict[str, Any]]:
    """Run ``jobs`` and return one result dict each (:func:`run_batch`'s), in order.

    Jobs that differ only in numeric controller parameters (a K_in sweep) run together in
    batched vector envs of up to ``batch_size`` copies; the batches are shared out over
    ``workers`` processes (a chunk each, so both cores work on a sweep).
    """
    from tqdm import tqdm

    jobs = list(jobs)
    chunks = chunk_jobs(jobs, batch_size, workers)
    bar = tqdm(total=len(jobs), desc=desc, disable=not progress, unit="run", file=sys.stderr)
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    batches = [[jobs[i] for i in chunk] for chunk in chunks]
    if workers <= 1 or len(batches) < 2:
        outputs = (run_batch(batch) for batch in batches)
        for chunk, output in zip(chunks, outputs, strict=True):
            for i, result in zip(chunk, output, strict=True):
                results[i] = result
            bar.update(len(chunk))
    else:
        import multiprocessing as mp

        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
        # (workers exit when this process dies: biped_env.experiments.backends._worker_init)
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                                 initargs=(os.getpid(),)) as pool:
            for chunk, output in zip(chunks, pool.map(run_batch, batches), strict=True):
                for i, result in zip(chunk, output, strict=True):
                    results[i] = result
                bar.update(len(chunk))
    bar.close()
    return results  # type: ignore[return-value]
