"""Cold start: the first command after install (numba's cache empty) against the same command warm.

Cold: NUMBA_CACHE_DIR points at a new empty folder, so every kernel the command needs compiles
(with NUMBA_CACHE_DIR set numba uses only that folder, never the __pycache__ index files).
Warm: a folder that an earlier run of the same command filled. Cold and warm runs are
interleaved, each a fresh process, each started once the compile workers the one before left
(filling numba's cache for the next run) have ended; medians of wall time and of the process's CPU time (user +
system: on a shared machine the wall time waits for a core, the CPU time does not). The load
average is printed before and after.

    python benchmarks/cold_start.py      # the README's first command's scene and showcase (colliders)
    python benchmarks/cold_start.py --scenes scenes/robot_arm.yaml --repeats 1
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

SCENES = ["scenes/gltf_character.yaml", "scenes/showcase.yaml"]
"""The README's first command's scene (no colliders) and showcase (a plane and a sphere collider)."""


def run(args: list[str], cache: str) -> tuple[float, float]:
    """Wall and CPU seconds of one ``ecs-anim ARGS`` in a fresh process with that numba cache."""
    start, before = time.perf_counter(), os.times()
    subprocess.run([sys.executable, "-m", "ecs_anim.cli", *args], check=True, cwd=ROOT, capture_output=True,
                   env={**os.environ, "NUMBA_CACHE_DIR": cache})
    after = os.times()
    return (time.perf_counter() - start,
            after.children_user - before.children_user + after.children_system - before.children_system)


def settle(timeout: float = 900.0) -> float:
    """Wait until no compile worker runs (a command exits while its workers fill numba's cache
    for the next run: the warm runs must find it filled, and no run should share the cores with
    them); returns the seconds waited."""
    start = time.perf_counter()
    while time.perf_counter() - start < timeout:
        found = subprocess.run(["pgrep", "-f", "ecs_anim.systems.particles.compile_worker"], capture_output=True)
        if found.returncode != 0:
            break
        time.sleep(0.2)
    return time.perf_counter() - start


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=SCENES)
    parser.add_argument("--time", default="1")
    parser.add_argument("--repeats", type=int, default=3)
    options = parser.parse_args()
    print(f"load average (1, 5, 15 min) before: {load()}")
    with tempfile.TemporaryDirectory() as folder:
        for scene in options.scenes:
            commands = {"render": ["render", scene, "--time", options.time, "-o", str(Path(folder) / "x.png")],
                        "validate": ["validate", scene]}
            for name, args in commands.items():
                warm_cache = str(Path(folder) / f"warm-{name}")
                run(args, warm_cache)  # fills the warm cache (with the workers it leaves)
                settle()
                cold, warm, workers = [], [], []
                for k in range(options.repeats):
                    cold.append(run(args, str(Path(folder) / f"cold-{name}-{k}")))
                    workers.append(settle())
                    warm.append(run(args, warm_cache))
                (c, c_cpu), (w, w_cpu) = ([statistics.median(t) for t in zip(*runs)] for runs in (cold, warm))
                print(f"{name} {scene}: cold {c:.2f} s, warm {w:.2f} s, cold - warm {c - w:.2f} s; "
                      f"CPU cold {c_cpu:.2f} s, warm {w_cpu:.2f} s, cold - warm {c_cpu - w_cpu:.2f} s "
                      f"(medians of {options.repeats}); the cold run's workers went on "
                      f"{statistics.median(workers):.1f} s after it")
    print(f"load average (1, 5, 15 min) after: {load()}")


if __name__ == "__main__":
    main()
