"""Particle step cost against a memory-bandwidth bound, and against one esper entity per particle.

    python benchmarks/particles.py [--sizes 10000,100000,1000000,4000000]

For each pool size: milliseconds per fixed step of a fountain (point source, ages 0.5 to 4 s,
speeds 0 to 3 m/s, gravity), i.e. emission of the dead + explicit Euler + aging with the death
rule, and two ratios to a bound = N * BYTES_PER_PARTICLE / (copy bandwidth), the bandwidth
measured in this run as (bytes read + bytes written) / time of np.copyto (best of several):
- "ratio 256MB": the copy is 256 MB to 256 MB, out of every cache: a fixed memory bound;
- "ratio same": the copy's source + destination hold as many bytes as the pool arrays the step
  streams (N * FOOTPRINT), so a pool that stays in the last-level cache is compared with a copy
  that does too (cache effects in numerator and denominator).
- "stream ms": the machine's own figure for an ideal step: one in-place pass (np.add) over a
  buffer of N * FOOTPRINT bytes, so it reads and writes N * BYTES_PER_PARTICLE bytes once, warm
  like the step (repeated back to back); its 4M / 1M ratio is what linearity this memory
  hierarchy allows a step that streams its pool once.
Every size is warmed the same way (150 steps, then one untimed batch) and timed as the best of
7 batches; the median is printed too.
Then the 4M / 1M cost ratio (linear: 4), and the same fountain written the naive ECS way (one
esper entity per particle, a processor looping over them) at 10k.
"""

from __future__ import annotations

import argparse
import math
import random
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import esper
import numpy as np

from ecs_anim import App
from ecs_anim.components.particles import Particles
from ecs_anim.systems.core.plugin import CorePlugin
from ecs_anim.systems.particles.plugin import ParticlesPlugin

BYTES_PER_PARTICLE = 12 + 12 + 12 + 12 + 4 + 4 + 1 + 1
"""What one step must touch per particle: position read + write, velocity read + write, age read
+ write (float32), the dying flag written by aging and read by emission. Mass, colour and the
random draws are not counted (uniform mass is a scalar; draws are generated, not loaded)."""

FOOTPRINT = 12 + 12 + 4 + 1
"""Bytes per particle of the arrays a step streams (position, velocity, age, dying), in place."""

SCENE = """
seed: 1
timestep_ms: 10
entities:
"""
EMITTER = """
  - name: fountain{index}
    emitter: {{count: {count}, speed: [0, 3], color: [.5, .5, .5], color_variation: [1, 1, 1], age: [0.5, 4], mass: 1}}
    forces: [{{constant: [0, -10, 0]}}]
"""


def copy_bandwidth(nbytes: int = 256 * 2**20, repeats: int = 7) -> float:
    """Bytes per second moved by np.copyto (read + write) of ``nbytes`` into ``nbytes``, best of
    ``repeats`` (enough copies that each timing lasts a few ms)."""
    src = np.ones(max(nbytes // 4, 1024), dtype=np.float32)
    dst = np.empty_like(src)
    np.copyto(dst, src)
    inner = max(1, int(4e6 // src.nbytes))
    best = min(_timed(lambda: [np.copyto(dst, src) for _ in range(inner)]) for _ in range(repeats)) / inner
    return 2 * src.nbytes / best


def stream_ms(count: int, repeats: int = 7) -> float:
    """Best ms of one in-place ``np.add`` pass over N * FOOTPRINT bytes (read and written once:
    N * BYTES_PER_PARTICLE bytes moved), repeated back to back so it is as warm as the step."""
    buffer = np.ones(count * FOOTPRINT // 4, dtype=np.float32)
    np.add(buffer, 1.0, out=buffer)
    inner = max(1, int(2e8 // buffer.nbytes))
    return min(_timed(lambda: [np.add(buffer, 1.0, out=buffer) for _ in range(inner)]) for _ in range(repeats)) / inner * 1e3


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def pool_step_ms(count: int, directory: Path, pools: int = 1, batches: int = 7) -> tuple[float, float]:
    """(best, median) over ``batches`` of the mean ms per step (of ``pools`` emitters of ``count``
    each), after 1.5 s of simulated warm-up and one untimed batch, so the pools are replacing
    particles every step and every size starts equally warm."""
    path = directory / f"fountain_{count}x{pools}.yaml"
    path.write_text(SCENE + "".join(EMITTER.format(index=i, count=count) for i in range(pools)))
    app = App(plugins=[CorePlugin, ParticlesPlugin]).load(path)
    app.step(150)
    steps = max(10, min(200, int(2e7 / (count * pools))))
    app.step(steps)
    times = [_timed(lambda: app.step(steps)) / steps * 1e3 for _ in range(batches)]
    assert app.component("fountain0", Particles).born.size > 0, "the benchmark must include replacements"
    return min(times), statistics.median(times)


def evicted_step_ms(count: int, directory: Path, steps: int = 30) -> float:
    """Median ms per step when a 1 GiB buffer is rewritten before every step, so the pool comes
    from memory at every size (the warm figures let a 1M pool stay in this VM's large cache)."""
    path = directory / f"fountain_{count}_evicted.yaml"
    path.write_text(SCENE + EMITTER.format(index=0, count=count))
    app = App(plugins=[CorePlugin, ParticlesPlugin]).load(path)
    app.step(150)
    evict = np.ones(1 << 28, dtype=np.float32)
    times = []
    for _ in range(steps):
        np.add(evict, 1.0, out=evict)
        times.append(_timed(app.step) * 1e3)
    return statistics.median(times)


# ---- colliders on the fused step ----------------------------------------------------------------

COLLIDED_FOUNTAIN = """
seed: 1
timestep_ms: 10
entities:
  - name: fountain0
    transform: {{translation: [0, 0.3, 0]}}
    emitter: {{count: {count}, speed: [{speed}], age: [{age}], mass: 1}}
    forces: [{{constant: [0, -10, 0]}}]
"""
COLLIDERS = """
  - name: ground
    transform: {{translation: [0, {ground}, 0]}}
    collider: {{plane: {{point: [0, 0, 0], normal: [0, 1, 0]}}, restitution: 0.2, friction: 0.5}}
  - name: ball
    transform: {{translation: [3, {ground}, 0]}}
    collider: {{sphere: {{center: [0, 0, 0], radius: 0.5}}}}
"""


def collider_ratios(count: int, directory: Path, repeats: int = 7) -> dict[str, float]:
    """The step with a plane and a sphere / the same step without them, median of interleaved
    batches: "in flight" (the colliders 100 m below: every path is tested, none is near) and
    "resting" (the ground under the source, slow particles living 20 s: most lie on it)."""
    out = {}
    for case, ground, speed, age in (("in flight", -100, "0, 3", "0.5, 4"), ("resting", 0, "0, 0.5", "10, 30")):
        apps = []
        for colliders in (True, False):
            text = COLLIDED_FOUNTAIN.format(count=count, speed=speed, age=age)
            text += COLLIDERS.format(ground=ground) if colliders else ""
            path = directory / f"collided_{case.replace(' ', '_')}_{colliders}.yaml"
            path.write_text(text)
            app = App().load(path)
            app.step(300)
            apps.append(app)
        steps = max(5, min(100, int(1e7 / count)))
        times = [[], []]
        for _ in range(repeats):
            for j, app in enumerate(apps):
                times[j].append(_timed(lambda: app.step(steps)) / steps * 1e3)
        with_ms, without_ms = statistics.median(times[0]), statistics.median(times[1])
        out[case] = (with_ms, without_ms, with_ms / without_ms)
    return out


# ---- the naive way: one esper entity per particle --------------------------------------------

@dataclass(slots=True)
class Body:
    x: float
    y: float
    z: float
    vx: float
    vy: float
    vz: float
    age: float
    dying: bool = False


def _birth(body: Body, rng: random.Random) -> None:
    z = rng.uniform(-1, 1)
    phi = rng.uniform(0, 2 * math.pi)
    r = math.sqrt(1 - z * z)
    speed = rng.uniform(0, 3)
    body.x = body.y = body.z = 0.0
    body.vx, body.vy, body.vz = speed * r * math.cos(phi), speed * r * math.sin(phi), speed * z
    body.age, body.dying = 0.0, False


class NaiveParticles(esper.Processor):
    """The fountain with a Python loop over entities: the same rule, physics and replacement."""

    def __init__(self, rng: random.Random):
        self.rng = rng

    def process(self, dt: float) -> None:
        rng, age_min, width = self.rng, 0.5, 3.5
        for _, body in esper.get_component(Body):
            if body.dying:
                _birth(body, rng)
            else:
                body.x += body.vx * dt
                body.y += body.vy * dt
                body.z += body.vz * dt
                body.vy -= 10.0 * dt
                body.age += dt
            body.dying = (body.age + dt - age_min) / width > rng.random()


def esper_step_ms(count: int) -> float:
    esper.switch_world("benchmark_one_entity_per_particle")
    esper.clear_database()
    rng = random.Random(1)
    for _ in range(count):
        body = Body(0, 0, 0, 0, 0, 0, 0)
        _birth(body, rng)
        esper.create_entity(body)
    esper.add_processor(NaiveParticles(rng))
    for _ in range(150):
        esper.process(0.01)
    steps = 20
    batches = [_timed(lambda: [esper.process(0.01) for _ in range(steps)]) / steps * 1e3 for _ in range(3)]
    esper.clear_database()
    return statistics.median(batches)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="10000,100000,1000000,4000000")
    parser.add_argument("--colliders", type=int, default=1_000_000, help="particles for the colliders' cost (0: skip)")
    parser.add_argument("--esper", type=int, default=10_000, help="particles for the one-entity-each comparison")
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    bandwidth = copy_bandwidth()
    print(f"numpy copy bandwidth 256 MB: {bandwidth / 1e9:.1f} GB/s (read + write); {BYTES_PER_PARTICLE} bytes/particle/step; "
          f"same-size copies hold {FOOTPRINT} bytes/particle")
    print(f"{'particles':>10s} {'ms/step':>9s} {'median':>8s} {'bound ms':>9s} {'ratio 256MB':>12s} "
          f"{'same GB/s':>10s} {'ratio same':>11s} {'stream ms':>10s} {'x stream':>9s} {'ns/particle':>12s}")
    results, streams = {}, {}
    with tempfile.TemporaryDirectory() as directory:
        for count in sizes:
            ms, median = pool_step_ms(count, Path(directory))
            bound = count * BYTES_PER_PARTICLE / bandwidth * 1e3
            same = copy_bandwidth(count * FOOTPRINT // 2)
            same_bound = count * BYTES_PER_PARTICLE / same * 1e3
            results[count], streams[count] = ms, stream_ms(count)
            print(f"{count:10d} {ms:9.3f} {median:8.3f} {bound:9.3f} {ms / bound:12.2f} "
                  f"{same / 1e9:10.1f} {ms / same_bound:11.2f} {streams[count]:10.3f} {ms / streams[count]:9.2f} "
                  f"{ms * 1e6 / count:12.2f}")
    if 1_000_000 in results and 4_000_000 in results:
        print(f"linearity: 4M / 1M = {results[4_000_000] / results[1_000_000]:.2f} (ideal 4); one in-place stream over "
              f"the same bytes: 4M / 1M = {streams[4_000_000] / streams[1_000_000]:.2f}")
        with tempfile.TemporaryDirectory() as directory:  # the same 4M working set, as 4 pools of 1M
            four = pool_step_ms(1_000_000, Path(directory), pools=4)[0]
        print(f"4 pools of 1M (the 4M working set): {four:.3f} ms/step; 4M / (4 x 1M) = {results[4_000_000] / four:.2f}; "
              f"a lone 1M pool costs {4 * results[1_000_000] / four:.2f}x as much per particle")
        with tempfile.TemporaryDirectory() as directory:
            one, big = (evicted_step_ms(n, Path(directory)) for n in (1_000_000, 4_000_000))
        print(f"caches evicted before every step: 1M {one:.2f} ms ({one / (1e6 * BYTES_PER_PARTICLE / bandwidth * 1e3):.2f}x "
              f"the 256MB bound), 4M {big:.2f} ms; 4M / 1M = {big / one:.2f}")
    if args.colliders:
        with tempfile.TemporaryDirectory() as directory:
            for case, (with_ms, without_ms, ratio) in collider_ratios(args.colliders, Path(directory)).items():
                print(f"plane + sphere, {args.colliders} particles {case}: {with_ms:.3f} ms vs {without_ms:.3f} ms "
                      f"without colliders = {ratio:.2f}x")
    if args.esper:
        naive = esper_step_ms(args.esper)
        pool = results.get(args.esper)
        if pool is None:
            with tempfile.TemporaryDirectory() as directory:
                pool = pool_step_ms(args.esper, Path(directory))[0]
        print(f"one esper entity per particle at {args.esper}: {naive:.2f} ms/step, "
              f"{naive / pool:.0f}x the pool's {pool:.3f} ms/step")
    return 0


if __name__ == "__main__":
    sys.exit(main())
