"""Shared fixtures: temp scenes, the CLI as a subprocess, fresh apps."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "scenes").glob("*.yaml"))

HEAVY_SCENES = {"snow", "fountain_100k"}
"""Shipped scenes that take seconds to load or step (snow prewarms 30k flakes, fountain_100k
holds 200k particles): tests that run every scene for one more property run these with
``-m slow`` (``scene_params``); loading, stepping and rendering every scene stay in every run."""


def scene_params(heavy=HEAVY_SCENES):
    """SCENES as pytest params named by stem, the ``heavy`` ones marked slow."""
    return [pytest.param(p, id=p.stem, marks=pytest.mark.slow if p.stem in heavy else ()) for p in SCENES]


@pytest.fixture
def write_scene(tmp_path):
    """write_scene(text, name="scene.yaml") -> Path of a dedented YAML file in tmp_path."""

    def write(text: str, name: str = "scene.yaml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
        return path

    return write


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run ``ecs-anim ARGS`` as a user would, capturing output."""
    return subprocess.run(
        [sys.executable, "-m", "ecs_anim.cli", *map(str, args)],
        capture_output=True, text=True, timeout=timeout, cwd=ROOT,
    )


SUBPROCESS_ONLY = ("play", "--workers", "--scheduler")
"""Runs ``cli`` leaves to a real process: a window, Dask's worker processes."""


def run_cli_here(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """``run_cli`` in this process (ecs_anim.cli.main with stdout and stderr captured): the same
    exit status and output, without a new interpreter and its imports (a second or more each on
    a busy machine, and the suite runs hundreds). What a process would print is printed: argparse's
    exit, a traceback escaping main (status 1), warnings. A hang is cut by an alarm after
    ``timeout`` s, as the subprocess would be. Modules the command imported from outside the
    installed packages (a scene's plugin in a temporary folder) are forgotten after it, as a new
    process would not have them."""
    import contextlib
    import io
    import os
    import signal
    import traceback
    import warnings

    from ecs_anim import cli as _cli

    argv = [str(a) for a in args]
    if any(a in SUBPROCESS_ONLY for a in argv):
        return run_cli(*args, timeout=timeout)
    out, err = io.StringIO(), io.StringIO()
    modules = set(sys.modules)
    path = list(sys.path)
    cwd = os.getcwd()

    def expired(signum, frame):
        raise subprocess.TimeoutExpired(["ecs-anim", *argv], timeout)

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        os.chdir(ROOT)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = lambda message, category, filename, lineno, file=None, line=None: err.write(
                warnings.formatwarning(message, category, filename, lineno, line))
            try:
                code = _cli.main(argv)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
                if isinstance(exc.code, str):
                    err.write(exc.code + "\n")
            except subprocess.TimeoutExpired:
                raise
            except BaseException:  # noqa: BLE001 - what the interpreter prints for an escaped exception
                err.write(traceback.format_exc())
                code = 1
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        os.chdir(cwd)
        sys.path[:] = path
        for name in set(sys.modules) - modules:
            origin = getattr(sys.modules[name], "__file__", None) or ""
            if origin and not origin.startswith((str(ROOT), sys.prefix, sys.base_prefix)):
                del sys.modules[name]
    return subprocess.CompletedProcess(["ecs-anim", *argv], code, out.getvalue(), err.getvalue())


@pytest.fixture
def cli():
    """``cli(*args, timeout=120)``: the CLI's exit status, stdout and stderr (run_cli_here)."""
    return run_cli_here


@pytest.fixture
def cli_process():
    """``cli`` in a real process, for what only a process shows (signals, fds, its environment)."""
    return run_cli


@pytest.fixture(scope="module")
def ctx():
    """A headless EGL OpenGL context shared by a test module's GL tests (skipped without EGL)."""
    from ecs_anim.systems.render import gfx

    try:
        context = gfx.create_headless_context()
    except gfx.HeadlessError as exc:
        pytest.skip(str(exc))
    yield context
    context.release()
