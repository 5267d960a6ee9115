"""Emission: the source creates every pool at time 0 and replaces dead particles in place.

The built-in ``point`` shape is a rule (``point_birth``) in the form every emitter shape takes
(components/emitter.EmitterShape, docs/plugins.md): the numpy path here calls it on arrays of
the newborns' draws, the fused pass compiles it per newborn (systems/particles/codegen.py).
"""

from __future__ import annotations

import numpy as np

from ecs_anim.components.draws import F32, Draws, columns, draw, step_key, stream_key, turn_cos_sin
from ecs_anim.components.emitter import EMITTER_SHAPES, Emitter, EmitterShape
from ecs_anim.components.forces import Forces
from ecs_anim.components.particles import Particles, put_rows, rule_inputs, rule_value
from ecs_anim.components.transform import Transform
from ecs_anim.systems.core import stages
from ecs_anim.systems.particles import fused_step, rules
from ecs_anim.systems.particles.pool_system import PoolSystem

POINT_DRAWS = {"speed": F32, "z": F32, "turn": F32, "red": F32, "green": F32, "blue": F32}
"""The point source's draw streams, float32 each: the speed, the direction (z, then the azimuth
in turns), the colour's three channels."""


def point_birth(speed, z, turn, red, green, blue, origin, speed_min, speed_span, color, variation):
    """The point source's birth rule (the point source, docs/architecture.md): at ``origin``
    (the source point through the entity's world matrix), with a direction uniform on the unit
    sphere in WORLD space (not turned by the entity: a uniform sphere has no orientation) times a
    speed uniform in [speed_min, speed_min + speed_span]; colour color + u variation per channel.

    The direction: z uniform in [-1, 1) and the azimuth a uniform turn (Archimedes' hat-box
    theorem), its cos and sin by components/draws.turn_cos_sin. float32 throughout.
    """
    zero, one, two = np.float32(0.0), np.float32(1.0), np.float32(2.0)
    s = speed * speed_span + speed_min
    dz = z * two - one
    cos, sin = turn_cos_sin(turn)
    r = np.sqrt(np.maximum(zero, one - dz * dz)) * s
    return ((origin[0], origin[1], origin[2]), (r * cos, r * sin, dz * s),
            (red * variation[0] + color[0], green * variation[1] + color[1], blue * variation[2] + color[2]))


def point_parameters(emitter: Emitter, world: np.ndarray) -> dict:
    """``point_birth``'s parameters for one step, float32 as the rule computes in."""
    return {"origin": (world[:3, :3] @ emitter.position + world[:3, 3]).astype(np.float32),
            "speed_min": np.float32(emitter.speed_min), "speed_span": np.float32(emitter.speed_max - emitter.speed_min),
            "color": emitter.color.astype(np.float32), "variation": emitter.color_variation.astype(np.float32)}


POINT = EmitterShape(point_birth, POINT_DRAWS, point_parameters, doc="every particle born at one point")
"""The ``point`` emitter shape."""


def _rows(values, k: int) -> np.ndarray:
    """A rule's (x, y, z) result (arrays of k, or numbers) as a (k, 3) float32 array."""
    out = np.empty((k, 3), dtype=np.float32)
    for axis in range(3):
        out[:, axis] = values[axis]
    return out


def births(shape: EmitterShape, emitter: Emitter, world: np.ndarray, key: int, index: np.ndarray):
    """The birth state of the particles ``index`` by ``shape``'s rule on numpy arrays of their
    draws: float32 (position, velocity, color), each (k, 3)."""
    params = shape.parameters(emitter, world)
    own = columns(shape.draws)
    args = [draw(key, index, own[name], shape.draws[name]) if name in own else rule_value(params[name])
            for name in rule_inputs(shape.kernel)]
    position, velocity, color = shape.kernel(*args)
    k = len(index)
    return _rows(position, k), _rows(velocity, k), _rows(color, k)


BIRTH_BLOCK = 1 << 16
"""Newborns per call of a shape's rule on the numpy path (a pool's first births are all of it)."""


def _store(pool: Particles, index: np.ndarray | None, start: int, state) -> None:
    """Write birth states (position, velocity, color; (k, 3) each) at ``index``, or at rows
    ``start`` onwards when ``index`` is None."""
    for array, value in zip((pool.position, pool.velocity, pool.color), state):
        if index is None:
            array[start:start + len(value)] = value
        else:
            put_rows(array, index, value)


def emit(emitter: Emitter, pool: Particles, index: np.ndarray | None, world: np.ndarray, shape: EmitterShape,
         key: int) -> None:
    """Give the particles at ``index`` (int array; None: the whole pool) a fresh birth state
    from ``shape`` (its rule, or its numpy source), with the draws of step key ``key``
    (components/draws.py)."""
    k = pool.count if index is None else len(index)
    if k == 0:
        return
    where = np.arange(pool.count) if index is None else index
    if shape.kernel is not None:  # a block at a time: the rule's temporaries stay a few MB
        for s in range(0, k, BIRTH_BLOCK):
            part = where[s:s + BIRTH_BLOCK]
            _store(pool, None if index is None else part, s, births(shape, emitter, world, key, part))
    else:
        _store(pool, index, 0, shape.source(emitter, world, Draws(key, where), k))
    if index is None:
        pool.age[:] = 0.0
        pool.dying[:] = False
        return
    pool.age[index] = 0.0
    pool.dying[index] = False
    if pool.uniform_mass is None:  # a plugin varies masses: a newborn starts at the emitter's
        pool.mass[index] = emitter.mass


def emit_pool(app, entity: int, emitter: Emitter, pool: Particles) -> None:
    """This step's births of one pool on the numpy path: every particle at its first
    evaluation, later those AgingSystem marked dying; sets ``pool.born``."""
    transform = app.try_component(entity, Transform)
    world = transform.world if transform is not None else np.eye(4)
    shape = app.registry(EMITTER_SHAPES)[emitter.shape]
    key = step_key(pool.stream, app.clock.time)
    if not pool.emitted:
        pool.born = np.arange(pool.count)
        emit(emitter, pool, None, world, shape, key)
        pool.emitted = True
    else:
        pool.born = np.flatnonzero(pool.dying)
        emit(emitter, pool, pool.born, world, shape, key)


class EmissionSystem(PoolSystem):
    """Creates all ``count`` particles at time 0; later replaces those AgingSystem marked dying.

    Stage EMISSION (after KEYFRAMING, so Transform.world is current: a moving emitter leaves a
    trail). Reads Emitter, Transform, Particles.dying; writes the newborns' position, velocity,
    color, age, mass and Particles.born (indices of this step's newborns, which DynamicsSystem
    leaves un-integrated). A pool that takes the fused step (systems/particles/fused_step.py) is only
    marked ``deferred``: DynamicsSystem makes its births in the same pass as the rest of its
    step. Draws: counter-based, keyed by ``Particles.stream`` (from the scene seed and
    "emitter:" + the entity's name, set in reset()) and the clock time (components/draws.py).
    """

    stage = stages.EMISSION
    fused_pass = "emission"  #: part of the compiled particle pass (systems/particles/rules.py)

    def reset(self) -> None:
        problem = rules.schedule_problem(self.app)
        for entity, (emitter, pool) in self.query(Emitter, Particles):
            pool.stream = stream_key(self.app.seed, "emitter:" + self.app.name_of[entity])
            note = (f"entity {self.app.name_of[entity]!r}: the particle pool steps on the slower numpy path: {problem}"
                    if problem else None)
            if emitter.notes is not None and note and note not in emitter.notes:
                emitter.notes.append(note)

    def process(self, dt: float) -> None:
        fusable = fused_step.schedule_fusable(self.app)
        for entity, (emitter, pool) in self.query(Emitter, Particles):
            forces = self.app.try_component(entity, Forces)
            if fusable and fused_step.pool_fusable(self.app, emitter, pool, forces.forces if forces else ()):
                pool.deferred = True
            else:
                emit_pool(self.app, entity, emitter, pool)
