"""Prewarm: an emitter started ``prewarm`` seconds before t = 0, so its pool is already in steady state."""

from __future__ import annotations

import numpy as np

from ecs_anim.components.emitter import Emitter
from ecs_anim.components.particles import Particles
from ecs_anim.systems.core import stages
from ecs_anim.systems.particles.pool_system import PoolSystem


class PrewarmSystem(PoolSystem):
    """Runs each emitter's ``prewarm`` (Unity's Prewarm, Godot's preprocess) when the App
    restarts, so rain already falls steadily in the first frame instead of all being born at 0.

    A pool is full from its first step, and the death rule gives lifetimes a narrow spread, so a
    pool born at once stays in step for dozens of generations (rain fell in sheets). A prewarmed
    emitter instead starts at t = -prewarm (whole steps of the scene's timestep) and spreads its
    pool's first births evenly over one mean lifetime (each particle is re-born at the source
    every step until its own start, drawn from ``app.rng("prewarm:" + name)``), as an emitter
    that had been running would; then the particle stages (EMISSION, DYNAMICS, AGING) step it
    to t = 0 with the clock reading those negative times (a gust's phase, birth times). The rest
    of the scene is held at its pose at t = 0; pools without a prewarm wait, detached. A
    prewarm of at least one lifetime reaches the steady state. Deterministic on every restart.

    ``validate`` (``App.checking``) skips it: it makes state only, and 50M particles prewarmed
    for 2 s are minutes of work. Stage AGING, after AgingSystem; the work is all in reset(), which App.restart calls after
    the particle systems' resets and before the t = 0 evaluation. Reads Emitter.prewarm, age;
    writes Particles (through the particle systems).
    """

    stage = stages.AGING
    fused_pass = "prewarm"  #: steps the particle systems themselves (systems/particles/rules.py)

    def reset(self) -> None:
        app, clock = self.app, self.app.clock
        if app.checking:  # validate checks the scene; the prewarm only makes state
            return
        steps, starts = {}, {}
        for entity, (emitter, pool) in self.query(Emitter, Particles):
            steps[entity] = round(emitter.prewarm / clock.timestep)
            if steps[entity]:
                spread = mean_lifetime(emitter.age_min, emitter.age_max, clock.timestep, limit=emitter.prewarm)
                draws = app.rng("prewarm:" + app.name_of[entity]).random(pool.count)
                starts[entity] = (draws * (spread / clock.timestep)).astype(np.int64)
        total = max(steps.values(), default=0)
        if total == 0:
            return
        waiting = {entity: app.remove(entity, Particles) for entity, n in steps.items() if n < total}
        for system in app.systems:
            if system.stage == stages.KEYFRAMING:  # worlds at t = 0: where the emitters are
                system.process(0.0)
        steppers = [s for s in app.systems if s.stage in stages.PARTICLES and s is not self]
        for k in range(total + 1):
            remaining = total - k
            for entity in [e for e in waiting if steps[e] == remaining and remaining > 0]:
                app.insert(entity, waiting.pop(entity))
            clock.time = clock.origin_time = -remaining * clock.timestep  # AgingSystem's next time: + timestep
            for system in steppers:
                system.process(0.0 if k == 0 else clock.timestep)
            for entity, pool in self.query(Particles):
                if entity in starts:  # not started yet: born again at the next step
                    pool.dying |= starts[entity] > steps[entity] - remaining
        for entity, pool in waiting.items():
            app.insert(entity, pool)
        for _, pool in self.query(Particles):
            # the last draw was for t = timestep; the t = 0 evaluation draws it again (a re-roll of
            # the same rule), so none is replaced a step early at t = 0
            pool.dying[:] = False
        clock.time = clock.origin_time = 0.0

    def process(self, dt: float) -> None:
        pass  # all the work is done once, in reset()


def mean_lifetime(age_min: float, age_max: float, timestep: float, limit: float = float("inf")) -> float:
    """Seconds a particle lives on average under the death rule at ``timestep`` (AgingSystem):
    the sum over steps of the chance to be alive, the chance to die at age a being
    (a - age_min) / (age_max - age_min), clipped to [0, 1]. Summed a chunk of steps at a time
    and stopped once past ``limit`` (the answer is then ``limit``), so an ``age: [1, 5e7]``
    costs no 5e9-step array."""
    width = age_max - age_min
    last = int(np.ceil(age_max / timestep)) + 1
    total, alive, start = timestep, 1.0, 1
    while start <= last:
        stop = min(last, start + _CHUNK - 1)
        ages = np.arange(start, stop + 1) * timestep
        hazard = np.clip((ages - age_min) / width, 0.0, 1.0) if width > 0 else (ages >= age_max - 1e-9).astype(float)
        survival = alive * np.cumprod(1.0 - hazard)
        total += survival.sum() * timestep
        alive = float(survival[-1])
        if total >= limit or alive == 0.0:
            break
        start = stop + 1
    return float(min(total, limit))


_CHUNK = 1 << 20
"""Steps of mean_lifetime's sum taken at once (8 MB of float64)."""
