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

A job is a tuple whose first item names its kind; the one kind: ``("fused", path, name,
arguments, colliders)``, the generated fused-pass module at ``path`` (systems/particles/
codegen.py), compiled by ``codegen.warm`` for these rule arguments and collision arrays (or
None). Any failure to start a worker (no interpreter, no process left, a job that cannot be pickled)
returns None from ``run`` and the caller compiles in this process, as it would without workers.
"""

from __future__ import annotations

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


def run(job: tuple) -> bool | None:
    """Compile ``job`` (the module docstring) in a worker process and wait for it; True when it
    compiled (the kernels are in numba's cache), False when it failed or was stopped after
    TIMEOUT, None when no worker could be started (the caller then compiles in this process).
    Blocks the calling thread only."""
    try:
        request = pickle.dumps(job)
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


class Terminated(Exception):
    """SIGTERM in a worker, raised as an Exception so numba's cache writer removes its temporary file."""


def _terminate(signum, frame):
    raise Terminated()


def main() -> int:
    signal.signal(signal.SIGTERM, _terminate)
    if hasattr(os, "nice"):
        try:
            os.nice(NICE)
        except OSError:
            pass
    job = pickle.loads(sys.stdin.buffer.read())
    if job[0] != "fused":
        return 2
    import importlib.util

    from ecs_anim.systems.particles import codegen

    _, path, name, arguments, colliders = job
    with _exclusive(path + ".lock"):  # a worker of an earlier run compiling it: wait, then load its cache
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        codegen.warm(module, arguments, colliders)
    return 0


class _exclusive:
    """An advisory lock on ``path`` (flock, released when the worker exits however it exits);
    nothing where the system has no flock."""

    def __init__(self, path: str) -> None:
        self.path, self.file = path, None

    def __enter__(self):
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
