"""Emission: the source creates every pool at time 0 and replaces dead particles in place."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ecs_anim import System
from ecs_anim.components.draws import Draws, step_key, stream_key, turn_cos_sin
from ecs_anim.components.emitter import Emitter
from ecs_anim.components.forces import Forces
from ecs_anim.components.particles import Particles, put_rows
from ecs_anim.components.transform import Transform
from ecs_anim.registries import EMITTER_SHAPES
from ecs_anim.systems.particles import fused_step


from ecs_anim.systems.core import stages


def unit_directions(rng: Draws, k: int, length: np.ndarray | None = None) -> np.ndarray:
    """(k, 3) float32 directions uniform on the unit sphere, times ``length`` (k,) if given.

    z uniform in [-1, 1) and azimuth u uniform in [0, 1) turns (Archimedes' hat-box theorem);
    two float32 draws per particle, z first, then the azimuth (cos and sin of 2 pi u by
    components/draws.turn_cos_sin, which the fused kernel computes alike). Columns are written
    one by one: (k, 3) * (k, 1) broadcasting is several times slower in numpy.
    """
    out = np.empty((k, 3), dtype=np.float32)
    z = rng.random(k, dtype=np.float32)
    z *= np.float32(2.0)
    z -= np.float32(1.0)
    cos, sin = turn_cos_sin(rng.random(k, dtype=np.float32))
    r = np.sqrt(np.maximum(np.float32(0.0), np.float32(1.0) - z * z))
    if length is not None:
        r *= length
        z *= length
    np.multiply(r, cos, out=out[:, 0])
    np.multiply(r, sin, out=out[:, 1])
    out[:, 2] = z
    return out


def point_source(emitter: Emitter, world: np.ndarray, rng: Draws, k: int):
    """Birth state of ``k`` particles from a point source (the point source, docs/architecture.md).

    Returns float32 (position, velocity, color): position is one (3,) row, the source point
    through the emitter's world matrix at birth; velocity (k, 3) is a uniform direction in
    WORLD space (not turned by the entity's rotation: a uniform sphere has no orientation) times
    a speed uniform in [speed_min, speed_max]; color (k, 3) is color + u * color_variation, u
    uniform in [0, 1) per channel. Draw order: speeds, directions (z, azimuth), colours. The fused
    step (systems/particles/fused_kernel.py) computes the same numbers in its compiled pass.
    """
    position = (world[:3, :3] @ emitter.position + world[:3, 3]).astype(np.float32)
    speed = rng.random(k, dtype=np.float32)
    speed *= np.float32(emitter.speed_max - emitter.speed_min)
    speed += np.float32(emitter.speed_min)
    velocity = unit_directions(rng, k, speed)
    color = rng.random((k, 3), dtype=np.float32)
    for channel in range(3):  # per column: see unit_directions
        column = color[:, channel]
        column *= np.float32(emitter.color_variation[channel])
        column += np.float32(emitter.color[channel])
    return position, velocity, color


def emit(emitter: Emitter, pool: Particles, index: np.ndarray | None, world: np.ndarray, source: Callable,
         key: int) -> None:
    """Give the particles at ``index`` (int array; None: the whole pool) a fresh birth state
    from ``source``, the emitter shape's source function (``ecs_anim.registries.EmitterShape``),
    with the draws of step key ``key`` (components/draws.py)."""
    k = pool.count if index is None else len(index)
    if k == 0:
        return
    draws = Draws(key, np.arange(pool.count) if index is None else index)
    position, velocity, color = source(emitter, world, draws, k)
    if index is None:
        pool.position[:] = position
        pool.velocity[:] = velocity
        pool.color[:] = color
        pool.age[:] = 0.0
        pool.dying[:] = False
        return
    put_rows(pool.position, index, position)
    put_rows(pool.velocity, index, velocity)
    put_rows(pool.color, index, color)
    pool.age[index] = 0.0
    pool.dying[index] = False
    if pool.uniform_mass is None:  # a plugin varies masses: a newborn starts at the emitter's
        pool.mass[index] = emitter.mass


def emit_pool(app, entity: int, emitter: Emitter, pool: Particles) -> None:
    """This step's births of one pool on the block path: every particle at its first
    evaluation, later those AgingSystem marked dying; sets ``pool.born``."""
    transform = app.try_component(entity, Transform)
    world = transform.world if transform is not None else np.eye(4)
    source = app.registry(EMITTER_SHAPES)[emitter.shape].source
    key = step_key(pool.stream, app.clock.time)
    if not pool.emitted:
        pool.born = np.arange(pool.count)
        emit(emitter, pool, None, world, source, key)
        pool.emitted = True
    else:
        pool.born = np.flatnonzero(pool.dying)
        emit(emitter, pool, pool.born, world, source, key)


class EmissionSystem(System):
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

    carries = (Particles,)  #: the pools: all it keeps from step to step besides its attributes

    def simulates(self) -> bool:
        return any(True for _ in self.query(Particles))  # state carried from step to step: the pools
    fused_safe = True  #: a built-in particle system (systems/particles/fused_step.py)

    def reset(self) -> None:
        for entity, (_, pool) in self.query(Emitter, Particles):
            pool.stream = stream_key(self.app.seed, "emitter:" + self.app.name_of[entity])

    def process(self, dt: float) -> None:
        fusable = fused_step.schedule_fusable(self.app)
        for entity, (emitter, pool) in self.query(Emitter, Particles):
            forces = self.app.try_component(entity, Forces)
            if fusable and fused_step.pool_fusable(self.app, emitter, pool, forces.forces if forces else ()):
                pool.deferred = True
            else:
                emit_pool(self.app, entity, emitter, pool)
