"""The fused particle pass compiles in a worker process (systems/particles/compile_worker.py):
a command that ends while the worker compiles exits without waiting for it, the worker fills
numba's cache on its own, the next run loads the kernels from that cache, and the pools give
the same bits whichever path stepped them. A worker that cannot start or fails leaves the
compilation to this process, as before. Each run is a fresh interpreter with its own cache."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT

SCENE = """
seed: 11
timestep_ms: 10
entities:
  - name: spray
    transform: {translation: [0, 1, 0]}
    emitter: {count: 3000, speed: [0.5, 2], color: [.5, .5, .5], color_variation: [.3, .3, .3],
              age: [0.05, 0.2]}
    forces: [{constant: [0, -9.81, 0]}, {drag: 0.3}]
"""
"""A pool whose pass has a force that reads a field (drag), so a kernel is generated for it."""

# steps the scene 12 times (with "missing", "fails" or "plain": once, then 11 more when the pass is
# ready); the worker's command is replaced per the mode (argv[2]): "hold"
# (it waits for the file argv[3] before it compiles), "missing" (no such program) or "fails"
# (exits 3 at once), "plain" (as it is); with "wait" the pass compiles before the first step (in this process,
# FusedStep.background False). Prints the pools' digest and what the compilation did.
PROBE = """
import hashlib, json, sys
from ecs_anim.systems.particles import compile_worker
mode = sys.argv[2]
HOLD = ("import os, sys, time\\nend = time.monotonic() + 900\\n"
        "while not os.path.exists(%r):\\n    if time.monotonic() > end: sys.exit(4)\\n    time.sleep(0.05)\\n"
        "from ecs_anim.systems.particles.compile_worker import main\\nsys.exit(main())")
if mode == "hold":
    compile_worker.command = lambda: [sys.executable, "-c", HOLD % sys.argv[3]]
elif mode == "missing":
    compile_worker.command = lambda: [sys.argv[3]]
elif mode == "fails":
    compile_worker.command = lambda: [sys.executable, "-c", "import sys; sys.exit(3)"]
from ecs_anim import App
from ecs_anim.components.particles import Particles
from ecs_anim.systems.particles.fused_step import FusedStep
app = App()
settings = app.resource(FusedStep)
settings.background = mode != "wait"
app.load(sys.argv[1])
if mode in ("missing", "fails", "plain"):  # the first step starts the compilation; the others take the pass
    app.step(1)
    settings.compiler.join()
    app.step(11)
else:
    app.step(12)
if mode == "hold":  # the compile thread writes the module before it starts the worker
    import time
    deadline = time.monotonic() + 120
    while not compile_worker._STARTED and time.monotonic() < deadline:
        time.sleep(0.01)
digest = hashlib.sha256()
for _, pool in sorted(app.query(Particles), key=lambda item: item[0]):
    for name in ("position", "velocity", "color", "age", "birth", "dying"):
        digest.update(getattr(pool, name).tobytes())
modules = list(settings.compiler.ready.values())
stats = [(dict(m.step_range.stats.cache_hits), dict(m.step_range.stats.cache_misses)) for m in modules]
print(json.dumps({
    "digest": digest.hexdigest(), "fused_steps": settings.fused_steps, "ready": len(modules),
    "failed": list(settings.compiler.failed.values()),
    "cache_hits": sum(len(h) for h, _ in stats), "cache_misses": sum(len(m) for _, m in stats),
    "workers": [w.pid for w in compile_worker._STARTED],
    "running": [w.poll() is None for w in compile_worker._STARTED],
}))
"""


def _probe(scene, cache, mode, extra="", timeout=600):
    result = subprocess.run([sys.executable, "-c", PROBE, str(scene), mode, str(extra)], capture_output=True,
                            text=True, cwd=ROOT, timeout=timeout, env={**os.environ, "NUMBA_CACHE_DIR": str(cache)})
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.splitlines()[-1])


def _finished(pid: int) -> bool:
    """Whether process ``pid`` has ended (gone, or a zombie its new parent has not reaped yet)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except (FileNotFoundError, ProcessLookupError):
        return True
    except OSError:
        return not _alive(pid)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _cached(cache: Path) -> list[Path]:
    """numba's index files of the generated fused-pass modules in ``cache``."""
    return sorted(cache.rglob("ecs_anim_fused_*.nbi"))


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads process states from /proc")
def test_a_command_exits_while_its_worker_compiles_and_the_next_run_finds_the_cache(write_scene, tmp_path):
    scene, cache, gate = write_scene(SCENE), tmp_path / "cache", tmp_path / "go"
    # the worker is held until after the command has exited: had the exit waited for it, the
    # command would never end (the probe's timeout)
    try:
        first = _probe(scene, cache, "hold", gate, timeout=300)
        assert first["workers"] and all(first["running"]), f"a worker was compiling when the command ended: {first}"
        assert first["fused_steps"] == 0, "every step took the numpy path while the pass compiled"
        assert not _cached(cache), "nothing compiled before the worker was let go"
    finally:
        gate.touch()  # the worker goes on alone, its parent gone (and none is left waiting if this failed)
    deadline = time.monotonic() + 600  # compiling on a busy machine: generous, and not a speed check
    while time.monotonic() < deadline and not (all(map(_finished, first["workers"])) and _cached(cache)):
        time.sleep(0.2)
    assert all(map(_finished, first["workers"])), "the worker finished"
    assert _cached(cache), "the worker filled numba's cache"
    assert not [p for p in cache.rglob("*") if ".tmp" in p.name], "no partial file is left in the cache"

    second = _probe(scene, cache, "wait")
    assert second["ready"] == 1 and second["fused_steps"] > 0, second
    assert second["cache_hits"] >= 1 and second["cache_misses"] == 0, \
        f"the next run loaded the kernels from the worker's cache, compiling nothing: {second}"
    assert second["digest"] == first["digest"], "the numpy path and the compiled pass give the same bits"
    assert second["workers"] == [], "a run that compiles in its own process starts no worker"
    third = _probe(scene, cache, "plain")
    assert third["workers"] == [] and third["fused_steps"] == 11, \
        f"with the kernels in the cache a run loads them at once, starting no worker: {third}"
    assert third["digest"] == first["digest"]


@pytest.mark.parametrize("mode", ["missing", "fails"])
def test_a_worker_that_cannot_start_or_fails_leaves_the_compilation_to_the_command(write_scene, tmp_path, mode):
    scene = write_scene(SCENE)
    result = _probe(scene, tmp_path / "cache", mode, tmp_path / "no-such-python")
    assert result["failed"] == [] and result["ready"] == 1, f"the pass compiled in the command's process: {result}"
    assert result["fused_steps"] > 0, "the pools then took it"
    assert len(result["workers"]) == (mode == "fails"), "a worker was started where one can be"
    assert not any(result["running"]), "each worker started was waited for (no zombie while the command lives)"
    reference = _probe(scene, tmp_path / "cache-2", "wait")
    assert result["digest"] == reference["digest"], "the same bits as a run compiled before its first step"
