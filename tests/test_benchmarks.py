"""Every benchmark in benchmarks/ runs on a clean checkout and prints the figures its README cites.

Tiny sizes: these check that a user can run each script and read its ratios, not the speed
(speed is never asserted in tests; the figures live in benchmarks/README.md).
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import ROOT

RUNS = [
    # script and tiny arguments, then text each run must print
    (["particles.py", "--sizes", "10000", "--esper", "2000", "--colliders", "5000"],
     ["copy bandwidth", "ratio 256MB", "x stream", "one esper entity per particle at 2000", "in flight", "resting"]),
    (["fused_step.py", "--sizes", "10000"], ["fused step", "x the bound"]),
    (["plugins.py", "--count", "5000", "--steps", "3", "--warm", "2"],
     ["ratio to the pool alone", "| vortex |", "| reader |", "| fade |"]),
    (["collisions.py", "--count", "10000", "--steps", "3"], ["in flight", "resting", "ratio", "hits/step"]),
    (["skinning.py", "--smoke"], ["topk-compiled ms", "dense/topk", "empty cache", "(compile)", "SkinningSystem"]),
    pytest.param(["render.py", "--frames", "2", "--size", "160x90", "--counts", "300"],
                 ["bare moderngl draw", "overhead (system / bare)", "impostors / points", "overlay's cost", "shadows' cost"],
                 marks=pytest.mark.gl, id="render.py"),  # headless EGL
    (["keyframes.py"], ["64-bone pose", "vectorised speed-up over naive", "ratio to BPoly"]),
    (["entities.py", "--sizes", "200", "400", "--steps", "3", "--loads", "1"],
     ["chains of 4", "flat", "x the yardstick", "per-entity cost ratio", "x the parse", "bytes per entity"]),
    pytest.param(["bake.py", "--clip", "0.2", "--size", "64x36", "--repeats", "1", "--bake-clip", "0.1",
                  "--scenes", "showcase", "--no-single-thread"],
                 ["frames/s, ", "MB per frame", "speed-up 2 workers / 1", "2-worker frames"],
                 marks=pytest.mark.gl, id="bake.py"),  # headless EGL, Dask workers
    (["aging.py", "--sizes", "10000", "--repeats", "3"], ["birth-time ms", "running-sum ms", "ratio"]),
    (["cold_start.py", "--scenes", "scenes/robot_arm.yaml", "--time", "0.1", "--repeats", "1"],
     ["render scenes/robot_arm.yaml: cold", "validate scenes/robot_arm.yaml: cold", "cold - warm"]),  # no kernels: fast
    (["gltf.py", "--smoke"], ["60 joints", "import (App.load) ms", "step ms", "glTF/BVH"]),
    (["animation.py", "--smoke"], ["60 joints each", "ratio animated / plain", "AnimatorSystem ms", "IKSystem ms"]),
    (["peer_skinning.py", "--smoke"], ["ecs-anim ms", "warp ms", "numpy ms", "/warp", "agree"]),
    (["peers.py", "--smoke"], ["| work | ecs-anim ms | Warp ms | numpy ms | ecs-anim / Warp |", "skinning, 500 vertices"]),
]


FAST = {"aging.py", "collisions.py"}
"""The scripts the default run tries (a few seconds each); the others (10 s to a minute each on a
busy 2-core machine: compiles, workers, GL) run with ``-m slow``, which CI runs too."""


def _with_speed(run):
    values, marks, name = (run.values, list(run.marks), run.id) if hasattr(run, "id") else (run, [], run[0][0])
    if name not in FAST:
        marks.append(pytest.mark.slow)
    return pytest.param(*values, marks=marks, id=name)


@pytest.mark.parametrize("args, expected", [_with_speed(run) for run in RUNS])
def test_benchmark_runs_and_prints_its_figures(args, expected):
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / args[0]), *args[1:]],
                            capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-2000:]
    for text in expected:
        assert text in result.stdout, f"{args[0]} did not print {text!r}:\n{result.stdout}"
    assert "nan" not in result.stdout.lower().split(), result.stdout


def test_peers_run_the_same_work_and_agree_at_a_tiny_size():
    """benchmarks/peers.py: the particle step (with and without colliders) and top-4 skinning in
    ecs-anim, numpy and Warp agree before they are timed; without Warp its part is skipped, with
    the reason the rows carry."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import peers
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    table = peers.rows([3000], 500, 8, repeats=1, rounds=1)
    assert len(table) == 3 and all(r["agree"] for r in table), f"the peers disagree: {table}"
    assert all(r["numpy_ms"] > 0 and r["over_numpy"] > 0 for r in table)
    missing = {r["warp_reason"] for r in table if r["warp_reason"]}
    if missing:
        pytest.skip(f"the Warp part: {missing.pop()}")
    assert all(r["warp_ms"] > 0 and r["over_warp"] > 0 for r in table)
