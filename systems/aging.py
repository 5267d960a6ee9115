"""Aging: ages advanced by the step, then the death rule drawn for each particle's next age."""

from __future__ import annotations

import numpy as np

from ecs_anim import Stage, System
from ecs_anim.components.emitter import Emitter
from ecs_anim.components.particles import Particles, block_bounds

CHUNK = 1 << 16
"""Particles per block, so the rule's temporaries stay in cache."""


class AgingSystem(System):
    """Advances ages and marks the particles the death rule kills at the NEXT step's time.

    Stage AGING (end of a step). age += dt (this step's newborns stay at 0); then with
    a = age + clock.timestep (the age at the next step) and u uniform in [0, 1) per particle,
    dying = a >= age_max, or (a - age_min) > u (age_max - age_min), so a < age_min never dies
    (the death rule, docs/architecture.md). u = k / 2^32 (rounded to float32) from the 32-bit halves of the emitter's
    generator's raw output, blockwise: faster than Generator.random and as uniform. EmissionSystem replaces the dying at the start of the next step, so the state
    at time t holds no particle the rule killed at t. Reads Emitter; writes Particles.age/dying.
    If the timestep changes between two steps, the draw was made for the old step's age.
    """

    stage = Stage.AGING

    def __init__(self) -> None:
        self._block = np.zeros(CHUNK, dtype=np.float32)
        self._draws = np.zeros(CHUNK, dtype=np.float32)

    def process(self, dt: float) -> None:
        next_dt = self.app.clock.timestep
        for _, (emitter, pool) in self.query(Emitter, Particles):
            age_and_mark(pool, emitter.age_min, emitter.age_max, dt, next_dt, self._block, self._draws)


def age_and_mark(pool: Particles, age_min: float, age_max: float, dt: float, next_dt: float,
                 block_work: np.ndarray, draws: np.ndarray) -> None:
    """age += dt except for this step's newborns, then draw ``pool.dying`` for age + next_dt."""
    dt32, next32 = np.float32(dt), np.float32(next_dt)
    amin, amax = np.float32(age_min), np.float32(age_max)
    width = amax - amin
    # u < 1 times the float below width is < width <= fl(a - amin) whenever a >= age_max, so
    # one comparison does all three cases of the rule exactly in float32
    scale = np.float32(np.nextafter(width, np.float32(0)) * np.float32(2.0**-32)) if width > 0 else np.float32(0)
    age, dying, rng, n, born = pool.age, pool.dying, pool.rng, pool.count, pool.born
    # this step's newborns (sorted) stay at age 0: set block by block, while the block is in cache
    bounds = block_bounds(born, n, CHUNK) if dt32 != 0 and len(born) else None
    for block, s in enumerate(range(0, n, CHUNK)):
        e = min(s + CHUNK, n)
        a, tmp = age[s:e], block_work[: e - s]
        if dt32 != 0:
            np.add(a, dt32, out=a)
            if bounds is not None and bounds[block] < bounds[block + 1]:
                a[born[bounds[block]:bounds[block + 1]] - s] = 0.0
        np.add(a, next32, out=tmp)
        np.subtract(tmp, amin, out=tmp)
        if width > 0:
            u = draws[: e - s]
            np.copyto(u, _raw_uint32(rng, e - s), casting="unsafe")
            np.multiply(u, scale, out=u)
            np.greater(tmp, u, out=dying[s:e])
        else:
            np.greater_equal(tmp, 0, out=dying[s:e])


def _raw_uint32(rng: np.random.Generator, k: int) -> np.ndarray:
    """k uniform 32-bit integers from the generator's raw 64-bit stream (the first k halves)."""
    return rng.bit_generator.random_raw((k + 1) // 2).view(np.uint32)[:k]
