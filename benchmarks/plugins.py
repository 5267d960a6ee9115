"""Plugins at built-in speed: a 1M pool under gravity and drag, alone and with one plugin rule each.

    python benchmarks/plugins.py [--count 1000000] [--steps 300] [--warm 100] [--threads 1]

Four Apps step the same pool (seed, emitter, gravity and drag), interleaved step by step in one
process, so load on the machine falls on all alike; each row is the median step time and its
ratio to the pool alone, over t = 1 to 4 s (lives of 0.5 to 4 s: births and deaths every step, as
in a running fountain). The rules added:

- ``vortex``: the example plugin's force (examples/plugin_vortex), a rule reading position;
- ``reader``: a plugin System in stage DYNAMICS that only reads one age per step
  (``reads_particles_only = True``, systems/particles/rules.py);
- ``fade``: the example colour-by-age particle system (ecs_anim_vortex.fade), fused into the pass.

Every pool takes the fused pass (compiled before timing: ``FusedStep.background = False``);
the run says so, per App, from ``FusedStep.fused_steps``. Every App steps its pool on the same
number of threads (``--threads``, default 1; not the adaptive choice, which each App would make
from its own timings, so two Apps could differ by a thread rather than by the rule).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from ecs_anim import App, Plugin, System
from ecs_anim.components.particles import Particles
from ecs_anim.systems.core import stages
from ecs_anim.systems.particles.fused_step import FusedStep

SCENE = """
seed: 1
timestep_ms: 10
entities:
  - name: fountain
    emitter: {{count: {count}, speed: [0, 3], color: [.5, .5, .5], color_variation: [.5, .5, .5], age: [0.5, 4]}}
{extra}    forces: [{{constant: [0, -10, 0]}}, {{drag: 0.2}}{extra_force}]
"""

TARGETS = {"vortex": 1.2, "reader": 1.05, "fade": 1.1}
"""The issue's ceilings on each ratio to the pool alone."""


class ReadOneAge(System):
    """A plugin system among the particle stages that only reads: the first particle's age."""

    stage = stages.DYNAMICS
    reads_particles_only = True  # keeps the compiled pass (systems/particles/rules.py)

    def __init__(self) -> None:
        self.seen = 0.0

    def process(self, dt: float) -> None:
        for _, pool in self.query(Particles):
            self.seen = float(pool.age[0])


class ReaderPlugin(Plugin):
    name = "reader"

    def build(self, app) -> None:
        app.add_system(ReadOneAge())


def scenes(count: int) -> dict[str, tuple[str, list]]:
    """name -> (scene text, extra plugins)."""
    return {
        "alone": (SCENE.format(count=count, extra_force="", extra=""), []),
        "vortex": (SCENE.format(count=count, extra_force=", {vortex: {strength: 2, pull: 0.5}}", extra=""),
                   ["ecs_anim_vortex:VortexPlugin"]),
        "reader": (SCENE.format(count=count, extra_force="", extra=""), [ReaderPlugin]),
        "fade": (SCENE.format(count=count, extra_force="", extra="    fade: {span: 2}\n"),
                 ["ecs_anim_vortex.fade:FadePlugin"]),
    }


def build(text: str, plugins: list, folder: str, name: str, threads: int = 1) -> App:
    path = Path(folder) / f"{name}.yaml"
    path.write_text(text)
    app = App()
    for plugin in plugins:
        app.add_plugin(plugin)
    app.load(path)
    settings = app.resource(FusedStep)
    settings.background, settings.threads, settings.adaptive = False, threads, False
    return app


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, default=1_000_000)
    parser.add_argument("--steps", type=int, default=300, help="timed steps per App (3 s of the fountain)")
    parser.add_argument("--warm", type=int, default=100,
                        help="untimed steps first (compile, caches, and 1 s: the first deaths come at 0.5 s)")
    parser.add_argument("--threads", type=int, default=1, help="threads every App steps its pool on")
    args = parser.parse_args(argv)
    print(f"load average (1, 5, 15 min) before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as folder:
        apps = {name: build(text, plugins, folder, name, args.threads) for name, (text, plugins) in scenes(args.count).items()}
        for app in apps.values():
            app.step(args.warm)
        times = {name: [] for name in apps}
        for _ in range(args.steps):
            for name, app in apps.items():
                start = time.perf_counter()
                app.step()
                times[name].append(time.perf_counter() - start)
        fused = {name: app.resource(FusedStep).fused_steps >= args.warm + args.steps for name, app in apps.items()}
    alone = statistics.median(times["alone"])
    print(f"{args.count:,} particles under gravity and drag, {args.steps} interleaved steps each, medians:")
    print("| what the scene adds | step ms | ratio to the pool alone | target | fused pass |")
    print("|---|---|---|---|---|")
    for name, samples in times.items():
        median = statistics.median(samples)
        target = f"<= {TARGETS[name]}" if name in TARGETS else ""
        print(f"| {name} | {1e3 * median:.2f} | {median / alone:.3f}x | {target} | {'yes' if fused[name] else 'no'} |")
    print(f"load average (1, 5, 15 min) after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
