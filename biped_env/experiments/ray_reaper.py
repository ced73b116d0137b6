"""The reaper of a local Ray instance that a sweep started: it ends that instance's processes when
the sweep's process ends, however it ends (kill -9 included).

    python -I ray_reaper.py PARENT_PID SESSION_DIR      (started by RayBackend, stdin a pipe)

Ray's head processes are children of the driver, but its raylet's agents (``ray::DashboardAgent``,
``ray::RuntimeEnvAgent``) and workers are not, and they outlive a driver killed by SIGKILL
(a minute and more). So ``RayBackend`` gives a local instance a directory of its own
(``ray.init(_temp_dir=SESSION_DIR)``) and starts this script beside it, in a session of its
own, with a pipe on its stdin. The script waits until the pipe reaches end-of-file (the backend
closed it after ``ray.shutdown()``, or the kernel closed it because the driver died) or until its
parent's pid is gone, then kills every process of the instance: every process whose command line
names ``SESSION_DIR`` or that has a file open (or its working directory) in it (Ray's processes
log there), and their children; SIGTERM, then SIGKILL one second later, repeated until none is
left. Then it removes ``SESSION_DIR``. Processes of other Ray instances (other directories) are
never touched.

Stdlib only, run by path (``python -I``), so that it starts in a few milliseconds and imports
nothing of the package. Linux: it reads /proc.
"""

from __future__ import annotations

import os
import select
import shutil
import signal
import sys
import time

# s: how often the parent's pid is checked beside the pipe.
POLL = 0.5
# s: from SIGTERM to SIGKILL.
GRACE = 1.0


def session_processes(session_dir: str, exclude: set[int]) -> set[int]:
    """The pids of the processes of the Ray instance whose directory is ``session_dir``: named on
    their command line, or holding a file (or their working directory) in it, and the children
    of those (Ray's workers rename their process, so their command line no longer names it);
    never the pids in ``exclude`` (this process, and the driver while it lives)."""
    root = os.path.realpath(session_dir)
    prefix, found, parents = root + os.sep, set(), {}
    for name in os.listdir("/proc"):
        if not name.isdigit() or int(name) in exclude:
            continue
        pid = int(name)
        try:
            with open(f"/proc/{pid}/stat", "rb") as file:
                stat = file.read().rsplit(b")", 1)[1].split()
            if stat[0] == b"Z":  # a zombie holds nothing
                continue
            parents[pid] = int(stat[1])
            with open(f"/proc/{pid}/cmdline", "rb") as file:
                if root.encode() in file.read():
                    found.add(pid)
                    continue
            links = [f"/proc/{pid}/cwd"] + [f"/proc/{pid}/fd/{fd}" for fd in os.listdir(f"/proc/{pid}/fd")]
            for link in links:
                try:
                    target = os.readlink(link)
                except OSError:
                    continue
                if target == root or target.startswith(prefix):
                    found.add(pid)
                    break
        except (OSError, IndexError, ValueError):  # gone meanwhile, or not ours to read
            continue
    grown = True
    while grown:  # and their children, recursively
        children = {pid for pid, parent in parents.items() if parent in found and pid not in found}
        grown = bool(children)
        found |= children
    return found - exclude


def reap(session_dir: str, exclude: set[int] = frozenset(), rounds: int = 20) -> int:
    """Kill the processes of the instance in ``session_dir`` (SIGTERM, then SIGKILL), but those in
    ``exclude``, until none is left or after ``rounds`` rounds; return how many were signalled."""
    me, signalled = {os.getpid(), *exclude}, set()
    for _ in range(rounds):
        pids = session_processes(session_dir, me)
        if not pids:
            break
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for pid in pids:
                try:
                    os.kill(pid, sig)
                except OSError:
                    pass
            signalled |= pids
            deadline = time.monotonic() + GRACE
            while time.monotonic() < deadline and session_processes(session_dir, me) & pids:
                time.sleep(0.05)
    return len(signalled)


def wait_for_parent(parent: int) -> None:
    """Return when stdin reaches end-of-file or this process's parent is no longer ``parent``."""
    while os.getppid() == parent:
        ready, _, _ = select.select([sys.stdin], [], [], POLL)
        if ready and not os.read(sys.stdin.fileno(), 4096):
            return


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: ray_reaper.py PARENT_PID SESSION_DIR", file=sys.stderr)
        return 2
    parent, session_dir = int(argv[0]), argv[1]
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C of the terminal is the driver's to handle
    wait_for_parent(parent)
    reap(session_dir, exclude={parent} if os.getppid() == parent else set())
    shutil.rmtree(session_dir, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
