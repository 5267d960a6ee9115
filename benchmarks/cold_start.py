"""Cold start: the first command after install (numba's cache empty) against the same command warm.

Cold: NUMBA_CACHE_DIR points at a new empty folder, so every kernel the command needs compiles
(with NUMBA_CACHE_DIR set numba uses only that folder, never the __pycache__ index files).
Warm: a folder that an earlier run of the same command filled. Cold and warm runs are
interleaved, each a fresh process; medians of wall time.

    python benchmarks/cold_start.py                      # render + validate of scenes/showcase.yaml
    python benchmarks/cold_start.py --scene scenes/robot_arm.yaml --repeats 1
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


def run(args: list[str], cache: str) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "ecs_anim.cli", *args], check=True, cwd=ROOT, capture_output=True,
                   env={**os.environ, "NUMBA_CACHE_DIR": cache})
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="scenes/showcase.yaml")
    parser.add_argument("--time", default="1")
    parser.add_argument("--repeats", type=int, default=3)
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        commands = {"render": ["render", options.scene, "--time", options.time, "-o", str(Path(folder) / "x.png")],
                    "validate": ["validate", options.scene]}
        for name, args in commands.items():
            warm_cache = str(Path(folder) / f"warm-{name}")
            run(args, warm_cache)  # fills the warm cache
            cold, warm = [], []
            for k in range(options.repeats):
                cold.append(run(args, str(Path(folder) / f"cold-{name}-{k}")))
                warm.append(run(args, warm_cache))
            c, w = statistics.median(cold), statistics.median(warm)
            print(f"{name} {options.scene}: cold {c:.2f} s, warm {w:.2f} s, cold - warm {c - w:.2f} s "
                  f"(medians of {options.repeats})")


if __name__ == "__main__":
    main()
