"""Compiled kernels when neither the install's __pycache__ nor $HOME is writable (issue 12)."""

import subprocess
import sys
import time

import pytest

from conftest import ROOT

# what numba sees in a shared install run by another user: no writable place of its own
NO_LOCATOR = """
from numba.core import caching
caching.InTreeCacheLocator.from_function = classmethod(lambda cls, func, path: None)
caching.UserWideCacheLocator.from_function = classmethod(lambda cls, func, path: None)
import sys
from ecs_anim.cli import main
sys.exit(main(sys.argv[1:]))
"""


def _run(*args, env=None):
    import os

    env = {**os.environ, **(env or {})}
    env.pop("NUMBA_CACHE_DIR", None)
    return subprocess.run([sys.executable, "-c", NO_LOCATOR, *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=300, env=env)


def test_without_a_writable_cache_place_a_command_runs_with_a_note(tmp_path):
    """numba refused at import (decorating a cache=True kernel), before compiling anything."""
    scene = tmp_path / "scene.yaml"  # a pool: its step imports the compiled pass's library (numba with it)
    scene.write_text("entities: [{name: a, emitter: {count: 10}}]\n")
    result = _run("inspect", scene, "--time", "0.02", env={"TMPDIR": str(tmp_path)})
    assert result.returncode == 0, result.stderr
    assert "no locator available" not in result.stderr and "Traceback" not in result.stderr
    assert result.stderr.startswith("note: numba cannot cache compiled kernels") and str(tmp_path) in result.stderr


@pytest.mark.slow  # compiles every collision kernel from nothing: a minute on a busy machine
def test_without_a_writable_cache_place_kernels_compile_and_cache_in_the_temporary_folder(tmp_path):
    scene = ROOT / "scenes" / "collisions.yaml"  # collisions compile numba kernels
    result = _run("inspect", scene, "--time", "0.2", env={"TMPDIR": str(tmp_path)})
    assert result.returncode == 0, result.stderr
    assert "no locator available" not in result.stderr and "Traceback" not in result.stderr
    assert "note: numba cannot cache compiled kernels" in result.stderr
    assert "caching them in" in result.stderr and str(tmp_path) in result.stderr
    # the passes compile in worker processes that go on after the command: wait for what they cache
    deadline = time.monotonic() + 600
    while not any(tmp_path.glob("ecs-anim-numba-*/**/*.nbi")) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert any(tmp_path.glob("ecs-anim-numba-*/**/*.nbi")), "the kernels are cached in the temporary folder"
    assert "3 entities" in result.stdout or "entities" in result.stdout


def test_with_a_writable_pycache_there_is_no_note():
    result = subprocess.run([sys.executable, "-m", "ecs_anim.cli", "validate", ROOT / "scenes" / "collisions.yaml"],
                            capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 0 and "note:" not in result.stderr, result.stderr


KERNEL = """
from ecs_anim.systems.numba_cache import cached, ensure_cache_dir
ensure_cache_dir()
import table
@cached(table)
def scaled(x):
    return x * table.FACTOR
print(scaled(2.0))
"""


def test_a_kernel_compiles_again_when_a_file_it_compiles_in_changes(tmp_path):
    """numba keys a cached kernel on its own file, so a constant read from another file would
    stay frozen in the cache (plain ``numba.njit(cache=True)`` here prints 6 twice);
    ``numba_cache.cached(table)`` keys it on that file too, so the change shows."""
    import os

    (tmp_path / "kernel.py").write_text(KERNEL, encoding="utf-8")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path)}

    def run(factor):
        (tmp_path / "table.py").write_text(f"FACTOR = {factor}\n", encoding="utf-8")
        result = subprocess.run([sys.executable, str(tmp_path / "kernel.py")], capture_output=True, text=True,
                                timeout=300, env=env, cwd=tmp_path)
        assert result.returncode == 0, result.stderr
        return float(result.stdout.split()[-1])

    assert run(3) == 6.0
    assert run(5) == 10.0, "the kernel compiled again after table.py changed"
    assert any((tmp_path / "cache").rglob("*.nbc")), "it is cached"
