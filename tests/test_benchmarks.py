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
    (["particles.py", "--sizes", "10000", "--esper", "2000"],
     ["copy bandwidth", "ratio 256MB", "x stream", "one esper entity per particle at 2000"]),
    (["fused_step.py", "--sizes", "10000"], ["fused step", "x the bound"]),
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
    (["cold_start.py", "--scene", "scenes/robot_arm.yaml", "--time", "0.1", "--repeats", "1"],
     ["render scenes/robot_arm.yaml: cold", "validate scenes/robot_arm.yaml: cold", "cold - warm"]),  # no kernels: fast
    (["gltf.py", "--smoke"], ["60 joints", "import (App.load) ms", "step ms", "glTF/BVH"]),
    (["peer_skinning.py", "--smoke"], ["ecs-anim ms", "warp ms", "numpy ms", "/warp", "agree"]),
]


@pytest.mark.parametrize("args, expected", RUNS,
                         ids=[run.id if hasattr(run, "id") else run[0][0] for run in RUNS])
def test_benchmark_runs_and_prints_its_figures(args, expected):
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / args[0]), *args[1:]],
                            capture_output=True, text=True, timeout=180, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-2000:]
    for text in expected:
        assert text in result.stdout, f"{args[0]} did not print {text!r}:\n{result.stdout}"
    assert "nan" not in result.stdout.lower().split(), result.stdout


def test_peer_skinning_agrees_with_warp_and_numpy():
    """benchmarks/peer_skinning.py's rows at a tiny size: every peer's result agrees with ecs-anim's;
    without Warp the row says why, and the Warp part is skipped."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import peer_skinning
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    (row,) = peer_skinning.run(vertices=500, bones=8, repeats=1, rounds=1)
    assert row["agree"], f"the peers' skinned points or normals differ by more than {row['tolerance']}: {row}"
    assert row["numpy_ms"] > 0 and row["ecs_anim_over_numpy"] > 0
    if row["warp_ms"] is None:
        pytest.skip(f"the Warp part: {row['warp_reason']}")
    assert row["ecs_anim_over_warp"] > 0 and "warp_reason" not in row
