"""Aging: ages read off each particle's birth time, then the death rule drawn for its next age."""

from __future__ import annotations

import numpy as np

from ecs_anim import System
from ecs_anim.components.draws import DEATH, raw32, step_key
from ecs_anim.components.emitter import Emitter
from ecs_anim.components.particles import Particles
from ecs_anim.systems.core import stages

CHUNK = 1 << 16
"""Particles per block, so the rule's temporaries stay in cache."""

AGE_TOLERANCE = 1e-9
"""Seconds: an age this close below age_max counts as age_max. Times are float64 counts of
steps (a particle born at 0.13 s is 0.49999999999999994 s old at 0.63 s); a step is at least 1 us."""


class AgingSystem(System):
    """Sets ages and marks the particles the death rule kills at the NEXT step's time.

    Stage AGING (end of a step). Each particle's age is the clock time minus its birth time
    (float64, ``Particles.birth``; this step's newborns get birth = now), never a running
    float32 sum, so ``age: [0.5, 0.5]`` at 10 ms dies at exactly 0.5 s. Then with a = the age at
    the next step's time and u uniform in [0, 1) per particle, dying = a >= age_max, or
    (a - age_min) > u (age_max - age_min), so a < age_min never dies (the death rule, docs/architecture.md). u = k / 2^32
    with k the particle's 32-bit draw of the step, column DEATH (components/draws.py), so it
    does not depend on blocks or on which others die. A pool the fused step aged this step
    (``Particles.aged``; systems/particles/fused_step.py) is left as it is. EmissionSystem replaces the dying at the start of the next
    step, so the state at time t holds no particle the rule killed at t. Reads Emitter, clock;
    writes Particles.birth (newborns), age, dying. If the timestep changes between two steps,
    the draw was made for the old step's next time.
    """

    stage = stages.AGING

    carries = (Particles,)  #: the pools: all it keeps from step to step besides its attributes

    def simulates(self) -> bool:
        return any(True for _ in self.query(Particles))  # state carried from step to step: the pools
    fused_safe = True  #: a built-in particle system (systems/particles/fused_step.py)

    def __init__(self) -> None:
        self._block = np.zeros(CHUNK, dtype=np.float64)
        self._draws = np.zeros(CHUNK, dtype=np.float64)

    def process(self, dt: float) -> None:
        c = self.app.clock
        next_time = c.origin_time + (c.steps + 1 - c.origin_steps) * c.timestep  # as App.step counts it
        for _, (emitter, pool) in self.query(Emitter, Particles):
            if pool.aged:
                pool.aged = False
                continue
            age_and_mark(pool, emitter.age_min, emitter.age_max, c.time, next_time, self._block, self._draws)


def death_scale(age_min: float, age_max: float) -> float:
    """The float64 factor of the 32-bit draw k in the death rule's u (age_max - age_min): u < 1 times
    the float below the width is < width <= a - age_min + tolerance whenever a reaches age_max, so
    one comparison does all three cases of the rule; 0 when age_min == age_max (dies when a >= age_min)."""
    width = float(age_max) - float(age_min)
    return np.nextafter(width, 0.0) * 2.0**-32 if width > 0 else 0.0


def age_and_mark(pool: Particles, age_min: float, age_max: float, time: float, next_time: float,
                 block_work: np.ndarray, draws: np.ndarray) -> None:
    """Newborns' birth = ``time``; age = time - birth; ``pool.dying`` drawn for the age at ``next_time``."""
    scale = death_scale(age_min, age_max)
    key = step_key(pool.stream, time)
    birth, age, dying, n, born = pool.birth, pool.age, pool.dying, pool.count, pool.born
    if len(born):
        birth[born] = time
    for s in range(0, n, CHUNK):
        e = min(s + CHUNK, n)
        b, tmp = birth[s:e], block_work[: e - s]
        np.subtract(time, b, out=tmp)
        age[s:e] = tmp
        np.subtract(next_time, b, out=tmp)
        tmp -= age_min - AGE_TOLERANCE
        if scale > 0:
            u = draws[: e - s]
            np.multiply(raw32(key, np.arange(s, e), DEATH), scale, out=u)
            np.greater(tmp, u, out=dying[s:e])
        else:
            np.greater(tmp, 0.0, out=dying[s:e])
