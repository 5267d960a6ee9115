"""Particle systems written as rules: per-particle updates that run alone in numpy or fused into
the compiled particle pass (docs/plugins.md, particle systems).

A particle system is a plain function over named fields (components/particles.FIELDS), named
draw streams and named parameters that returns the new values of the fields it ``writes``; it
runs at the end of each step, after the death rule (the first system, ``aging``), on every
particle of each pool it applies to, and on this step's newborns with their birth state::

    def color_by_age(age, young, old, span):       # age: a field; the rest parameters
        u = np.minimum(age / span, np.float32(1.0))
        return (young[0] + (old[0] - young[0]) * u, ...)

    app.register(PARTICLE_SYSTEMS, "color_by_age", ParticleSystem(
        color_by_age, writes=("color",), parameters=lambda step: {...} or None))

``parameters(step)`` (a ``Step``) returns the parameters for one pool's step, or None when the
system does not apply to that pool (e.g. its entity has no component of the plugin's).

An ordinary ``System`` in the particle stages (EMISSION, DYNAMICS, AGING) keeps the compiled
pass only when it says what it does to the pools: ``reads_particles_only = True`` (it reads
them, e.g. statistics or a probe; it then sees each pool as the pass leaves it, at the end of
the step's particle stages) or ``fused_pass`` (one of the pass's own systems, below). Any other
system there may write particles between the stages, so every pool steps on the numpy path
with it, and ``validate``/``inspect`` print a note naming it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ecs_anim.components.draws import DEATH, PRECISIONS, columns, draw
from ecs_anim.components.particles import FIELDS, compile_problem, field_columns, rule_inputs, store_field
from ecs_anim.registries import Registry
from ecs_anim.systems.core import stages

CHUNK = 1 << 16
"""Particles per block when the systems run on the numpy path (temporaries stay in cache)."""

PASS_STAGES = ("emission", "dynamics", "aging")
"""The parts of the compiled pass that must all be scheduled for it to run (``fused_pass``)."""


@dataclass(slots=True)
class ParticleSystem:
    """A per-particle system (see the module docstring).

    kernel     : the rule function: fields, draw streams and parameters by name -> the new value
                 of the one field in ``writes``, or a tuple of one value per field written
    writes     : the fields it writes, in the order it returns them
    parameters : ``parameters(step) -> dict | None`` once per pool per step (None: not this pool)
    draws      : its draw streams in order, name -> components/draws.F32, F64 or U32
    doc        : one line for people
    """

    kernel: Callable
    writes: tuple
    parameters: Callable
    draws: dict = field(default_factory=dict)
    doc: str = ""

    def __post_init__(self) -> None:
        self.writes = tuple(self.writes)
        unknown = [name for name in (*self.writes, *self.reads) if name not in FIELDS]
        if unknown or not self.writes:
            raise ValueError(f"a particle system writes one or more of {sorted(FIELDS)}; got writes {self.writes}")
        for name, precision in self.draws.items():
            if precision not in PRECISIONS:
                raise ValueError(f"draw stream {name!r}: precision must be one of {PRECISIONS}, got {precision!r}")

    @property
    def reads(self) -> tuple[str, ...]:
        return tuple(name for name in rule_inputs(self.kernel) if name in FIELDS and name not in self.draws)

    @property
    def compile_problem(self) -> str | None:
        return compile_problem(self.kernel)


PARTICLE_SYSTEMS = Registry("particle systems", ParticleSystem, "particle system")
"""The per-particle systems, run in registration order (``aging``, the death rule, first)."""


@dataclass(slots=True)
class Step:
    """What a particle system's ``parameters`` reads for one pool's step.

    app, entity, emitter, pool : the pool and its emitter entity
    time      : seconds, the clock time at the end of the step (ages are read at it)
    next_time : seconds, the next step's time (the death rule draws for it)
    """

    app: object
    entity: int
    emitter: object
    pool: object
    time: float
    next_time: float


def system_columns(app) -> dict[str, dict[str, tuple[int, str]]]:
    """Each registered system's draw streams: name -> (column, precision), from DEATH down in
    registration order (components/draws.py)."""
    out, first = {}, DEATH
    for name, system in app.registry(PARTICLE_SYSTEMS).items():
        cols = columns(system.draws, first, -1)
        out[name] = {stream: (cols[stream], system.draws[stream]) for stream in system.draws}
        first -= len(system.draws)
    return out


def applying(app, step: Step) -> list[tuple[str, ParticleSystem, dict]]:
    """(name, system, parameters) of the systems that apply to this pool's step, in order."""
    out = []
    for name, system in app.registry(PARTICLE_SYSTEMS).items():
        params = system.parameters(step)
        if params is not None:
            out.append((name, system, params))
    return out


def run_alone(app, step: Step, key: int, systems=None) -> None:
    """The particle systems of one pool's step on the numpy path: each rule on the pool's columns,
    block by block, in registration order (the newborns' ``birth`` already set)."""
    pool = step.pool
    streams = system_columns(app)
    for name, system, params in (systems if systems is not None else applying(app, step)):
        names = rule_inputs(system.kernel)
        own = streams[name]
        for s in range(0, pool.count, CHUNK):
            e = min(s + CHUNK, pool.count)
            index = None
            args = []
            for input_name in names:
                if input_name in own:
                    if index is None:
                        index = np.arange(s, e)
                    column, precision = own[input_name]
                    args.append(draw(key, index, column, precision))
                elif input_name in FIELDS:
                    args.append(field_columns(getattr(pool, input_name), input_name, s, e))
                else:
                    args.append(params[input_name])
            result = system.kernel(*args)
            if len(system.writes) == 1:
                result = (result,)
            for field_name, value in zip(system.writes, result):
                store_field(getattr(pool, field_name), field_name, s, e, value)


def schedule_problem(app) -> str | None:
    """Why the particle stages' schedule keeps every pool off the compiled pass, or None: a
    system there that neither is part of the pass (``fused_pass``) nor only reads particles
    (``reads_particles_only``), or a part of the pass missing."""
    parts = set()
    for system in app.stepped_systems:
        if system.stage.rank not in stages.PARTICLE_RANKS:
            continue
        part = getattr(system, "fused_pass", None)
        if part:
            parts.add(part)
        elif not getattr(system, "reads_particles_only", False):
            return (f"system {type(system).__name__} runs in stage {system.stage.name} and may write particles (it "
                    "does not say reads_particles_only = True)")
    missing = [part for part in PASS_STAGES if part not in parts]
    return f"the particle stages lack the pass's {', '.join(missing)}" if missing else None
