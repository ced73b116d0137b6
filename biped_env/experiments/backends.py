"""Where the batches run: this process, a local process pool, or a Ray cluster.

A backend maps a function over chunks and yields ``(chunk_index, result)`` as chunks finish (in
any order). It reads the chunks (any iterable) as it can send them, and holds only those in
flight. The results do not depend on the backend: each chunk is one batch whose composition is
fixed before it is sent (``biped_env.experiments.sweep``), so every backend gives the same
records, bit for bit.

Ray (``pip install "biped5afc[ray]"``), as its documentation recommends:
- one task per chunk of jobs (a chunk is a whole vector-env batch of up to ``chunk_size``
  episodes: seconds of compute against Ray's per-task overhead of about a millisecond);
- results streamed back with ``ray.wait`` as they finish, with a bounded number of tasks in flight;
- nothing large through the driver: a task's argument is its list of job specs (a few kB), its
  result the rows of its table (a few kB); trajectories never leave the worker.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from typing import Any

__all__ = ["BACKENDS", "MAX_RETRIES", "ChunkFailed", "make_backend", "SerialBackend", "ProcessBackend",
           "RayBackend"]

BACKENDS = ("serial", "processes", "ray")
# How many times a chunk whose worker died (killed, out of memory, a crash in native code) is
# retried on a fresh worker before its jobs become error records: Ray's default for tasks.
MAX_RETRIES = 3
# s: how often a worker checks that the process that started it is still there.
WATCHDOG_PERIOD = 1.0
_PR_SET_PDEATHSIG = 1


class ChunkFailed:
    """What a backend yields for a chunk that produced no result (its worker died each time it
    ran it): the caller turns it into error records."""

    def __init__(self, message: str) -> None:
        self.message = message

    def __repr__(self) -> str:
        return f"ChunkFailed({self.message!r})"


def _die_with_parent(parent: int) -> None:
    """Make this worker exit when ``parent`` does, however it ends (kill -9 included): the kernel's
    parent-death signal on Linux, and a thread that polls the parent's pid everywhere."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the watchdog alone
            pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            threading.Event().wait(WATCHDOG_PERIOD)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _worker_init(parent: int | None = None) -> None:
    """A pool worker: one thread of BLAS, Ctrl-C left to the parent (which stops the pool and
    reports), SIGTERM its default action, no file descriptors of the parent's sweep (its out-file
    lock and journal), and an exit when the parent dies."""
    from biped_env.experiments.table import close_inherited_files

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # SIGTERM (the pool's shutdown) ends a worker quietly, not through a handler inherited from the
    # parent (the CLI's raises an exception, whose traceback the worker would print)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    close_inherited_files()
    if parent is not None:
        _die_with_parent(parent)


class SerialBackend:
    """Every chunk in this process, in order."""

    name = "serial"
    workers = 1

    def map(self, fn: Callable[[Any], Any], chunks: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        for index, chunk in enumerate(chunks):
            yield index, fn(chunk)

    def close(self) -> None:
        pass


class ProcessBackend:
    """A ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes (fork on Linux).

    Workers exit within seconds when this process dies, whatever kills it. A worker that dies
    (a crash, kill -9, out of memory) breaks the pool: the chunks that were running are then
    retried one at a time on a fresh pool, so that a crash is charged to the chunk that caused it,
    up to ``retries`` times each; a chunk that kills its worker every time yields
    :class:`ChunkFailed`.
    """

    name = "processes"

    def __init__(self, workers: int | None = None, retries: int = MAX_RETRIES) -> None:
        self.workers = _workers(workers)
        self.retries = retries

    def _pool(self):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=_worker_init,
                                   initargs=(os.getpid(),))

    def map(self, fn: Callable[[Any], Any], chunks: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        source = enumerate(chunks)  # read as workers free up: only the chunks in flight are held
        held: dict[int, Any] = {}  # chunks sent and not finished, or waiting for a retry
        suspects: deque[int] = deque()  # running when a worker died: retried one at a time
        deaths: dict[int, int] = {}
        limit = 2 * self.workers  # in flight: every worker busy, one queued behind each
        exhausted = False
        pool = None

        def take() -> int | None:
            nonlocal exhausted
            if exhausted:
                return None
            try:
                index, chunk = next(source)
            except StopIteration:
                exhausted = True
                return None
            held[index] = chunk
            return index

        try:
            while suspects or not exhausted:
                if pool is None:
                    pool = self._pool()
                alone = bool(suspects)
                futures = {}
                while len(futures) < (1 if alone else limit):
                    index = suspects.popleft() if alone else take()
                    if index is None:
                        break
                    futures[pool.submit(fn, held[index])] = index
                broken = False
                while futures:
                    done, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for future in done:
                        index = futures.pop(future)
                        try:
                            result = future.result()
                        except BrokenProcessPool:
                            broken = True
                            deaths[index] = deaths.get(index, 0) + 1
                            if deaths[index] <= self.retries:
                                suspects.append(index)
                                continue
                            result = ChunkFailed(f"the worker process died each of the {deaths[index]} "
                                                 f"times it ran this batch")
                        del held[index]
                        deaths.pop(index, None)
                        yield index, result
                    if broken:
                        continue  # the pool is gone: collect the other futures' failures
                    while not alone and len(futures) < limit:
                        index = take()
                        if index is None:
                            break
                        futures[pool.submit(fn, held[index])] = index
                if broken:
                    _stop(pool)
                    pool = None
        finally:
            if pool is not None:
                _stop(pool)

    def close(self) -> None:
        pass


def _stop(pool) -> None:
    """Shut a process pool down now: queued work cancelled, its workers terminated and reaped."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)
        if process.is_alive():  # pragma: no cover - a worker that ignores SIGTERM
            process.kill()
            process.join(timeout=5)


def _session_dir() -> str:
    """A new directory for a local Ray instance's session (its logs and sockets). Ray's socket
    paths (≈ 60 characters below it) must fit a Unix socket's 107, so a long temp dir gives way
    to /tmp."""
    import tempfile

    base = tempfile.gettempdir()
    if len(base) > 40 and os.path.isdir("/tmp"):
        base = "/tmp"
    return tempfile.mkdtemp(prefix="biped5afc-ray-", dir=base)


def _start_reaper(session_dir: str):
    """Start ``ray_reaper.py`` for the Ray instance in ``session_dir``: a process of its own session
    (a terminal's Ctrl-C does not reach it), with a pipe from this process on its stdin. It ends
    the instance's processes and removes the directory when the pipe closes or this process
    dies (biped_env/experiments/ray_reaper.py)."""
    import subprocess
    from pathlib import Path

    script = Path(__file__).with_name("ray_reaper.py")
    return subprocess.Popen([sys.executable, "-I", str(script), str(os.getpid()), session_dir],
                            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, close_fds=True)


class RayBackend:
    """Ray tasks, one per chunk. ``address``: an existing cluster ("auto", or "HEAD_IP:6379";
    ``ray start --head`` there, ``ray start --address=HEAD_IP:6379`` on the workers); None starts
    a local instance with ``workers`` CPUs (default: all of this machine's). A Ray instance that
    is already initialised in this process is used as it is.

    A local instance it starts dies with this process: it runs in a session directory of its own
    (``ray.init(_temp_dir=...)``), and a reaper process (:func:`_start_reaper`) kills every process
    of that directory when this process ends, kill -9 included, or when :meth:`close` has shut
    Ray down (Ray's agents and workers otherwise outlive a killed driver)."""

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        try:
            import ray
        except ImportError as err:  # pragma: no cover - depends on the install
            raise ImportError('backend "ray" needs Ray: pip install "biped5afc[ray]"') from err
        self._ray = ray
        self._started = False
        self._reaper = None
        self.session_dir: str | None = None  # a local instance's directory (None: not started here)
        if not ray.is_initialized():
            if address is not None:
                ray.init(address=address, log_to_driver=False)
            else:
                num_cpus = _workers(workers)
                self.session_dir = _session_dir()
                self._reaper = _start_reaper(self.session_dir)
                try:
                    # "local": a new instance even where ``ray start`` left a cluster address behind
                    ray.init(address="local", num_cpus=num_cpus, include_dashboard=False,
                             log_to_driver=False, _temp_dir=self.session_dir)
                except BaseException:
                    self._stop_reaper()
                    raise
            self._started = True
        self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))

    def map(self, fn: Callable[[Any], Any], chunks: Iterable[Any]) -> Iterator[tuple[int, Any]]:
        ray = self._ray
        # A task whose worker dies is retried up to MAX_RETRIES times (Ray's default, explicit here).
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(fn)
        limit = 2 * self.workers  # tasks in flight: every CPU busy, one queued behind it
        pending: dict[Any, int] = {}
        queue = iter(enumerate(chunks))
        try:
            for index, chunk in queue:
                pending[task.remote(chunk)] = index
                if len(pending) >= limit:
                    break
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    index = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
                            ray.exceptions.ObjectLostError) as err:
                        result = ChunkFailed(f"the Ray worker died each time it ran this batch "
                                             f"({MAX_RETRIES} retries): {type(err).__name__}")
                    yield index, result
                for index, chunk in queue:
                    pending[task.remote(chunk)] = index
                    if len(pending) >= limit:
                        break
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._started:
            self._ray.shutdown()
            self._started = False
        self._stop_reaper()

    def _stop_reaper(self, timeout: float = 30.0) -> None:
        """Close the reaper's pipe and wait for it: it ends what is left of the local instance and
        removes its directory."""
        reaper, self._reaper = self._reaper, None
        if reaper is None:
            return
        reaper.stdin.close()
        try:
            reaper.wait(timeout=timeout)
        except Exception:  # pragma: no cover - a reaper that hangs: leave it to finish
            pass


def _workers(workers: int | None) -> int:
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer or None, got {workers!r}")
    return workers


def make_backend(backend: str, workers: int | None = None, address: str | None = None):
    """The backend called ``backend`` (one of :data:`BACKENDS`)."""
    if address is not None and backend != "ray":
        raise ValueError(f"address: only the ray backend connects to a cluster, not {backend!r}")
    if backend == "serial":
        return SerialBackend()
    if backend == "processes":
        return ProcessBackend(workers)
    if backend == "ray":
        return RayBackend(workers, address)
    raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
