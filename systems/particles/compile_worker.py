"""Compiling kernels in a worker process, which fills numba's cache for this process to load.

A kernel compiled in this process holds the interpreter while numba types and lowers it (the
GIL: the steps on the numpy path meanwhile crawl), and an interpreter torn down under a thread
inside LLVM crashes, so a command had to wait for every compilation under way before it could
exit. A worker (``python -m ecs_anim.systems.particles.compile_worker``) compiles instead: it
is given a job on its stdin (a pickle, ``run``), compiles it with ``cache=True`` (numba's cache
writes each file to a temporary name and renames it into place: a file is whole or absent), and
exits 0. This process then loads the kernels from the cache (a fraction of a second). The worker
runs in a session of its own (``start_new_session``): a command that exits while it compiles
does not wait for it, nor does the user's Ctrl-C reach it; it finishes alone and the next run
finds the cache. While this process lives it waits for (reaps) each worker it started. Workers
of one generated module take turns (a lock file beside it): a second command started while the
first one's worker compiles waits for that worker and loads what it cached.

A job names a function by module and name (``"package.module:function"``, imported in the
worker: this module knows no kernel) with its arguments, and a lock file (or None) the worker
holds while it runs it; for the fused pass, ``codegen.compile_module`` with the generated
module's path and the rule and collision arguments. Any failure to start a worker (no
interpreter, no process left, arguments that cannot be pickled) returns None from ``run``, and
the caller compiles in this process, as it would without workers.
"""

from __future__ import annotations

import importlib
import os
import pickle
import signal
import subprocess
import sys

_STARTED: list[subprocess.Popen] = []
"""Every worker this process started (tests read it: each is waited for while this process lives)."""

NICE = 10
"""How much lower than this process a worker is scheduled: on a machine of few cores the steps
meanwhile keep their core, and the workers share what is left."""

TIMEOUT = 900.0
"""Seconds a worker may take (a fused pass compiles in seconds, a minute on a loaded machine);
past them it is stopped and the caller compiles in this process."""


def command() -> list[str]:
    """The worker's command line (a test replaces it, e.g. to hold the worker until it says go)."""
    return [sys.executable, "-m", "ecs_anim.systems.particles.compile_worker"]


def run(target: str, *args, lock: str | None = None) -> bool | None:
    """Call ``target(*args)`` (``"package.module:function"``) in a worker process holding
    ``lock`` (a file path, or None) and wait for it; True when it returned (the kernels it
    compiled are in numba's cache), False when it raised or was stopped after TIMEOUT, None when
    no worker could be started (the caller then compiles in this process). Blocks the calling
    thread only."""
    if not _interpreter():
        return None
    try:
        request = pickle.dumps((target, args, lock))
    except (pickle.PicklingError, TypeError, AttributeError):
        return None
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    try:
        worker = subprocess.Popen(command(), stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    except (OSError, ValueError):
        return None
    _STARTED.append(worker)
    try:
        worker.stdin.write(request)
        worker.stdin.close()
    except OSError:  # it died before reading: it exits non-zero
        pass
    try:
        return worker.wait(timeout=TIMEOUT) == 0
    except subprocess.TimeoutExpired:  # stuck: stopped (its SIGTERM handler removes a file half written)
        worker.terminate()
        worker.wait()
        return False


def _lower_priority() -> None:
    """Nice this worker by NICE. On Linux with autogroups (a session is a scheduling group of its
    own, shared fairly with the others whatever their tasks' nice) its group is niced too: else
    the worker's new session took as much CPU as the command (measured: a cold showcase render
    12.3 and 10.5 s, against 8.1 and 7.5 s with the workers held until the command's own
    compilation ended)."""
    if hasattr(os, "nice"):
        try:
            os.nice(NICE)
        except OSError:
            pass
    try:
        with open("/proc/self/autogroup", "w") as group:
            group.write(str(NICE))
    except OSError:
        pass


def _interpreter() -> bool:
    """Whether ``sys.executable`` is a Python interpreter that can run a worker (not a frozen
    application, nor a program embedding Python, whose executable would start itself again)."""
    name = os.path.basename(sys.executable or "").lower()
    return not getattr(sys, "frozen", False) and name.startswith(("python", "pypy"))


class Terminated(Exception):
    """SIGTERM in a worker, raised as an Exception so numba's cache writer removes its temporary file."""


def _terminate(signum, frame):
    raise Terminated()


def main() -> int:
    signal.signal(signal.SIGTERM, _terminate)
    _lower_priority()
    target, args, lock = pickle.loads(sys.stdin.buffer.read())
    module, _, name = target.partition(":")
    function = getattr(importlib.import_module(module), name)
    with _exclusive(lock):  # a worker of an earlier run compiling the same: wait, then load its cache
        function(*args)
    return 0


class _exclusive:
    """An advisory lock on ``path`` (flock, released when the worker exits however it exits);
    nothing where the system has no flock."""

    def __init__(self, path: str | None) -> None:
        self.path, self.file = path, None

    def __enter__(self):
        if self.path is None:
            return self
        try:
            import fcntl

            self.file = open(self.path, "a")
            fcntl.flock(self.file, fcntl.LOCK_EX)
        except (ImportError, OSError):
            pass
        return self

    def __exit__(self, *exc) -> None:
        if self.file is not None:
            self.file.close()


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Exception:
        sys.exit(1)
