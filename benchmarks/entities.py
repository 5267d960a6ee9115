"""Entities at scale: keyframed entities in chains of four and flat, against plain numpy.

Run: python benchmarks/entities.py [--sizes 1000 10000 100000] [--steps 30]
Each entity has a transform and a one-segment translation spline on its own keyframe times
(so no two share a SplineGroup: the distinct-times path). Chains are root > a > b > c; flat is
one level of roots. Per size and layout it prints:

Times are CPU seconds of this process (see median_pair).

- step: ms per ``App.step()`` (every built-in system, keyframing and propagation doing the
  work) against a plain-numpy yardstick doing the same work in the same run (evaluate every
  segment, compose every local matrix, one product per depth), repeats interleaved, medians;
  and the per-entity cost ratio between consecutive sizes (1.0: linear);
- load: seconds of ``App().load(path)`` (parse, validate, build, first evaluation) against the
  bare parse of the same file (``yaml.load`` with libyaml), medians of interleaved repeats;
- memory: bytes per entity the loaded App holds (tracemalloc, numpy arrays included).
Before timing, the App's world matrices are checked against the yardstick's.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import yaml

from ecs_anim import App, math3d
from ecs_anim.components.transform import Transform

CHAIN = 4  #: entities per chain: root > a > b > c
LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def scene_arrays(count: int, chains: bool, seed: int = 0) -> dict:
    """The scene's values: per entity its end time (s), 4 control points (metres), rotation
    (degrees) and scale, in file order; chains of CHAIN or all roots."""
    rng = np.random.default_rng(seed)
    return {
        "end": 1.0 + rng.permutation(count) / count,  # every entity on its own keyframe times
        "points": rng.normal(size=(count, 4, 3)).round(3),
        "rotation": rng.uniform(-30, 30, (count, 3)).round(1),
        "scale": rng.uniform(0.8, 1.2, (count, 3)).round(2),
        "depth": (np.arange(count) % CHAIN) if chains else np.zeros(count, dtype=np.int64),
    }


def write_scene(path: Path, values: dict) -> Path:
    lines = ["timestep_ms: 10", "entities:"]
    for i, depth in enumerate(values["depth"].tolist()):
        indent = "  " + "    " * depth
        if depth:
            lines.append(f"{indent[:-4]}  children:")
        lines.append(f"{indent}- name: e{i}")
        lines.append(f"{indent}  transform: {{translation: [0, 1, 0], rotation: {values['rotation'][i].tolist()}, "
                     f"scale: {values['scale'][i].tolist()}}}")
        lines.append(f"{indent}  variation: {{translation: {{times: [0, {values['end'][i]}], "
                     f"points: {values['points'][i].tolist()}}}}}")
    path.write_text("\n".join(lines) + "\n")
    return path


class Yardstick:
    """The same work in plain numpy, on arrays laid out for it (rows sorted by depth)."""

    def __init__(self, values: dict):
        depth = values["depth"]
        order = np.argsort(depth, kind="stable")
        self.order = order  # yardstick row i is file entity order[i]
        row_of = np.empty_like(order)
        row_of[order] = np.arange(len(order))
        points = values["points"][order]
        basis = np.array([[1, 0, 0, 0], [-3, 3, 0, 0], [3, -6, 3, 0], [-1, 3, -3, 1]], dtype=np.float64)
        self.coeffs = np.einsum("ij,njd->nid", basis, points)
        self.end = values["end"][order]
        self.last = points[:, 3]
        self.rotation, self.scale = values["rotation"][order], values["scale"][order]
        parent_file = np.where(depth > 0, np.arange(len(depth)) - 1, -1)  # chains: the entity before
        sorted_depth = depth[order]
        self.levels = []
        for d in np.unique(sorted_depth)[1:]:
            rows = np.flatnonzero(sorted_depth == d)
            self.levels.append((rows[0], rows[-1] + 1, row_of[parent_file[order[rows]]]))
        self.roots = int(np.sum(sorted_depth == 0))

    def step(self, t: float) -> np.ndarray:
        s = np.minimum(t / self.end, 1.0)[:, None]
        c = self.coeffs
        translation = c[:, 0] + s * (c[:, 1] + s * (c[:, 2] + s * c[:, 3]))
        translation[t >= self.end] = self.last[t >= self.end]
        world = math3d.compose(translation, self.rotation, self.scale)
        local = world.copy()
        for start, stop, parents in self.levels:
            world[start:stop] = world[parents] @ local[start:stop]
        return world


def check(app: App, yardstick: Yardstick, count: int) -> None:
    """The App's world matrices equal the yardstick's at the App's time."""
    expected = yardstick.step(app.clock.time)
    got = np.array([app.component(f"e{i}", Transform).world for i in yardstick.order.tolist()])
    error = np.abs(got - expected).max()
    assert error < 1e-9, f"{count} entities: the App's world matrices differ from plain numpy's by {error:g}"


def median_pair(first, second, repeats: int) -> tuple[float, float]:
    """Medians of ``repeats`` interleaved timings of two functions: seconds of this process's
    CPU time (on a shared machine wall time is mostly waiting for a core; both sides are
    single-threaded numpy)."""
    a, b = [], []
    for _ in range(repeats):
        for fn, out in ((first, a), (second, b)):
            start = time.process_time()
            fn()
            out.append(time.process_time() - start)
    return statistics.median(a), statistics.median(b)


def measure(tmp: Path, count: int, chains: bool, steps: int, loads: int) -> dict:
    values = scene_arrays(count, chains)
    path = write_scene(tmp / f"entities_{count}_{'chains' if chains else 'flat'}.yaml", values)
    text = path.read_text()
    load = parse = held = None
    if loads:  # load figures cost several loads: --loads 0 measures steps only
        load, parse = median_pair(lambda: App().load(path), lambda: yaml.load(text, Loader=LOADER), loads)
        gc.collect()
        tracemalloc.start()
        before = tracemalloc.get_traced_memory()[0]
    app = App().load(path)
    if loads:
        held = tracemalloc.get_traced_memory()[0] - before
        tracemalloc.stop()
    yardstick = Yardstick(values)
    app.step(3)
    check(app, yardstick, count)
    clock = app.clock
    step, numpy_step = median_pair(app.step, lambda: yardstick.step(clock.time), steps)
    check(app, yardstick, count)
    return {"step": step, "numpy": numpy_step, "load": load, "parse": parse, "bytes": held and held / count}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    parser.add_argument("--steps", type=int, default=30, help="interleaved step repeats per size")
    parser.add_argument("--loads", type=int, default=2, help="interleaved load repeats per size (0: steps only)")
    parser.add_argument("--layouts", nargs="+", choices=("chains", "flat"), default=["chains", "flat"])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for chains in [layout == "chains" for layout in args.layouts]:
            layout = f"chains of {CHAIN}" if chains else "flat"
            previous = None
            for count in args.sizes:
                r = measure(Path(tmp), count, chains, args.steps, args.loads)
                linear = "" if previous is None else \
                    f", per-entity cost ratio {(r['step'] / count) / (previous[1] / previous[0]):.2f} vs {previous[0]}"
                print(f"{layout:12s} {count:7d} entities: step {r['step'] * 1e3:8.3f} ms, plain numpy "
                      f"{r['numpy'] * 1e3:8.3f} ms, ratio {r['step'] / r['numpy']:.2f}x the yardstick{linear}")
                if r["load"] is not None:
                    print(f"{'':12s} {'':7s}           load {r['load']:8.3f} s, bare YAML parse {r['parse']:8.3f} s, "
                          f"ratio {r['load'] / r['parse']:.2f}x the parse; memory {r['bytes']:.0f} bytes per entity")
                previous = (count, r["step"])


if __name__ == "__main__":
    main()
