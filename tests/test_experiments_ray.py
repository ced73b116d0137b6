"""Every backend gives the same records, bit for bit: serial, a process pool, local Ray (2 CPUs)."""

from __future__ import annotations

import os
import signal

import pandas as pd
import pytest

from biped_env.experiments import run
from tests.test_experiments import comparable, small_jobs

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray instance for this module (2 CPUs); the backend uses it as it is."""
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_serial_processes_and_ray_give_identical_records(local_ray) -> None:
    jobs = small_jobs(0.3)
    serial = run(jobs, "serial", chunk_size=3, progress=False)
    processes = run(jobs, "processes", workers=2, chunk_size=3, progress=False)
    on_ray = run(jobs, "ray", chunk_size=3, progress=False)
    assert len(serial) == len(jobs) and (serial["status"] == "stable").all()
    for other in (processes, on_ray):
        pd.testing.assert_frame_equal(comparable(serial), comparable(other), check_exact=True)


def negate(x: int) -> int:
    return -x


def test_ray_backend_reports_the_cluster_size(local_ray) -> None:
    from biped_env.experiments.backends import RayBackend

    backend = RayBackend()
    assert backend.workers == 2
    assert sorted(backend.map(negate, [1, 2, 3])) == [(0, -1), (1, -2), (2, -3)]
    backend.close()  # it did not start Ray, so it leaves it running
    assert ray.is_initialized()


def die_on_negative(x: int) -> int:
    if x < 0:
        os.kill(os.getpid(), signal.SIGKILL)  # as a segfault or the OOM killer would
    return x


@pytest.mark.slow
def test_ray_backend_turns_a_batch_that_kills_every_worker_into_a_failure(local_ray) -> None:
    """Ray retries the task (MAX_RETRIES); then the batch is a ChunkFailed, not an aborted sweep."""
    from biped_env.experiments.backends import ChunkFailed, RayBackend

    backend = RayBackend()
    results = dict(backend.map(die_on_negative, [1, -1, 2]))
    assert results[0] == 1 and results[2] == 2
    assert isinstance(results[1], ChunkFailed) and "died" in results[1].message
