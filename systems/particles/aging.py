"""Aging: ages read off each particle's birth time, then the death rule drawn for its next age."""

from __future__ import annotations

import numpy as np

from ecs_anim.components.draws import U32, step_key
from ecs_anim.components.emitter import Emitter
from ecs_anim.components.particles import Particles
from ecs_anim.systems.core import stages
from ecs_anim.systems.particles import rules
from ecs_anim.systems.particles.rules import ParticleSystem
from ecs_anim.systems.particles.pool_system import PoolSystem

AGE_TOLERANCE = 1e-9
"""Seconds: an age this close below age_max counts as age_max. Times are float64 counts of
steps (a particle born at 0.13 s is 0.49999999999999994 s old at 0.63 s); a step is at least 1 us."""


def age_and_die(birth, death, time, next_time, age_floor, death_scale):
    """The death rule (a particle system, the first): age = time - birth (float64, rounded to
    float32 when stored), and dying when the age at the next step's time passes the floor by more
    than u (age_max - age_min), u = death / 2^32 (``death``: the 32-bit draw of stream ``death``,
    column DEATH; ``death_scale``: ``death_scale(age_min, age_max)``, ``age_floor``: age_min -
    AGE_TOLERANCE). One comparison does the rule's three cases (never before age_min, always
    from age_max)."""
    return time - birth, ((next_time - birth) - age_floor) > death * death_scale


def aging_parameters(step) -> dict:
    """``age_and_die``'s parameters for one pool's step (rules.Step)."""
    emitter = step.emitter
    return {"time": np.float64(step.time), "next_time": np.float64(step.next_time),
            "age_floor": np.float64(emitter.age_min - AGE_TOLERANCE),
            "death_scale": np.float64(death_scale(emitter.age_min, emitter.age_max))}


AGING_RULE = ParticleSystem(age_and_die, ("age", "dying"), aging_parameters, {"death": U32},
                            doc="ages from birth times, and the death rule drawn for the next step")
"""The death rule as a particle system (registered first, as ``aging``, by ParticlesPlugin)."""


class AgingSystem(PoolSystem):
    """Sets ages and marks the particles the death rule kills at the NEXT step's time, then runs
    the other particle systems (systems/particles/rules.py), on the pools the fused pass did not
    step.

    Stage AGING (end of a step). Each particle's age is the clock time minus its birth time
    (float64, ``Particles.birth``; this step's newborns get birth = now), never a running
    float32 sum, so ``age: [0.5, 0.5]`` at 10 ms dies at exactly 0.5 s. Then with a = the age at
    the next step's time and u uniform in [0, 1) per particle, dying = a >= age_max, or
    (a - age_min) > u (age_max - age_min), so a < age_min never dies (the death rule, docs/architecture.md). u = k / 2^32
    with k the particle's 32-bit draw of the step, stream ``death`` (column DEATH, components/draws.py), so it
    does not depend on blocks or on which others die. A pool the fused step aged this step
    (``Particles.aged``; systems/particles/fused_step.py) is left as it is. EmissionSystem replaces the dying at the start of the next
    step, so the state at time t holds no particle the rule killed at t. Reads Emitter, clock;
    writes Particles.birth (newborns), age, dying, and what the other particle systems write.
    If the timestep changes between two steps, the draw was made for the old step's next time.
    """

    stage = stages.AGING
    fused_pass = "aging"  #: part of the compiled particle pass (systems/particles/rules.py)

    def process(self, dt: float) -> None:
        c = self.app.clock
        next_time = c.origin_time + (c.steps + 1 - c.origin_steps) * c.timestep  # as App.step counts it
        for entity, (emitter, pool) in self.query(Emitter, Particles):
            if pool.aged:
                pool.aged = False
                continue
            if len(pool.born):
                pool.birth[pool.born] = c.time
            step = rules.Step(self.app, entity, emitter, pool, c.time, next_time)
            rules.run_alone(self.app, step, step_key(pool.stream, c.time))


def death_scale(age_min: float, age_max: float) -> float:
    """The float64 factor of the 32-bit draw k in the death rule's u (age_max - age_min): u < 1 times
    the float below the width is < width <= a - age_min + tolerance whenever a reaches age_max, so
    one comparison does all three cases of the rule; 0 when age_min == age_max (dies when a >= age_min)."""
    width = float(age_max) - float(age_min)
    return np.nextafter(width, 0.0) * 2.0**-32 if width > 0 else 0.0
