"""Aging from a float64 birth time (exact ages) against the float32 running sum it replaced.

    python benchmarks/aging.py [--sizes 100000,1000000] [--repeats 15]

For each pool size: milliseconds per AgingSystem pass on the numpy path (ages and the death
rule, drawn for the next step: the ``aging`` particle system, ``age_and_die``, run by
``rules.run_alone`` block by block, age = time - birth, the rule in float64) and of the previous
one (age += dt in float32, the rule in float32), copied here as the reference, on the same pool;
repeats interleaved, medians and their ratio printed. (A pool on the compiled particle pass ages
inside the fused kernel instead; this is the path a pool takes off it.)
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from ecs_anim.components.particles import Particles, block_bounds
from ecs_anim import App
from ecs_anim.components.draws import step_key
from ecs_anim.systems.particles import rules
from ecs_anim.systems.particles.aging import AGING_RULE, aging_parameters
from ecs_anim.systems.particles.rules import CHUNK


_RNG = np.random.default_rng(1)


def running_sum(pool, age_min, age_max, dt, next_dt, block_work, draws):
    """The previous aging: float32 age += dt, the rule in float32 (one step late at age_max)."""
    dt32, next32 = np.float32(dt), np.float32(next_dt)
    amin, amax = np.float32(age_min), np.float32(age_max)
    width = amax - amin
    scale = np.float32(np.nextafter(width, np.float32(0)) * np.float32(2.0**-32)) if width > 0 else np.float32(0)
    age, dying, rng, n, born = pool.age, pool.dying, _RNG, pool.count, pool.born  # the old generator's draws
    bounds = block_bounds(born, n, CHUNK) if dt32 != 0 and len(born) else None
    for block, s in enumerate(range(0, n, CHUNK)):
        e = min(s + CHUNK, n)
        a, tmp = age[s:e], block_work[: e - s]
        np.add(a, dt32, out=a)
        if bounds is not None and bounds[block] < bounds[block + 1]:
            a[born[bounds[block]:bounds[block + 1]] - s] = 0.0
        np.add(a, next32, out=tmp)
        np.subtract(tmp, amin, out=tmp)
        u = draws[: e - s]
        np.copyto(u, rng.bit_generator.random_raw((e - s + 1) // 2).view(np.uint32)[: e - s], casting="unsafe")
        np.multiply(u, scale, out=u)
        np.greater(tmp, u, out=dying[s:e])


class _Emitter:
    """What the death rule's parameters read of an emitter."""

    def __init__(self, age_min: float, age_max: float) -> None:
        self.age_min, self.age_max = age_min, age_max


def age_and_mark(app, pool, age_min, age_max, time, next_time) -> None:
    """One AgingSystem pass on the numpy path: the birth-time ages and the death rule."""
    step = rules.Step(app, 0, _Emitter(age_min, age_max), pool, time, next_time)
    rules.run_alone(app, step, step_key(pool.stream, time), [("aging", AGING_RULE, aging_parameters(step))])


def pool_of(n: int) -> Particles:
    pool = Particles(n)
    pool.stream = 1
    pool.born = np.flatnonzero(np.random.default_rng(2).random(n) < 0.01)  # a step's newborns, 1 %
    return pool


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default="100000,1000000")
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    print(f"{'particles':>10} {'birth-time ms':>14} {'running-sum ms':>15} {'ratio':>6}")
    for n in (int(s) for s in args.sizes.split(",")):
        pool = pool_of(n)
        app = App()  # the built-ins: the aging rule registered first, on the DEATH draw column
        work32, draws32 = np.zeros(CHUNK, np.float32), np.zeros(CHUNK, np.float32)
        new, old = [], []
        for i in range(args.repeats):  # interleaved: the machine's noise falls on both
            start = time.perf_counter()
            age_and_mark(app, pool, 0.5, 4.0, 1.0 + i * 0.01, 1.01 + i * 0.01)
            new.append(time.perf_counter() - start)
            start = time.perf_counter()
            running_sum(pool, 0.5, 4.0, 0.01, 0.01, work32, draws32)
            old.append(time.perf_counter() - start)
        a, b = statistics.median(new) * 1e3, statistics.median(old) * 1e3
        print(f"{n:>10} {a:>14.3f} {b:>15.3f} {a / b:>6.2f}")


if __name__ == "__main__":
    main()
