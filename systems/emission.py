"""Emission: the source creates every pool at time 0 and replaces dead particles in place."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ecs_anim import Stage, System
from ecs_anim.components.emitter import Emitter
from ecs_anim.components.particles import Particles
from ecs_anim.components.transform import Transform

_TWO_PI = 2.0 * math.pi


def unit_directions(rng: np.random.Generator, k: int) -> np.ndarray:
    """(k, 3) float64 directions uniform on the unit sphere (z uniform in [-1, 1), azimuth uniform:
    Archimedes' hat-box theorem); two draws per particle, z first then azimuth."""
    z = rng.uniform(-1.0, 1.0, k)
    phi = rng.uniform(0.0, _TWO_PI, k)
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def point_source(emitter: Emitter, world: np.ndarray, rng: np.random.Generator, k: int):
    """Birth state of ``k`` particles from a point source (DESIGN §4).

    Returns (position, velocity, color), each broadcastable to (k, 3): position is the source
    point through the emitter's world matrix at birth; velocity is a uniform direction in WORLD
    space (not turned by the entity's rotation: a uniform sphere has no orientation) times a
    speed uniform in [speed_min, speed_max]; color is color + u * color_variation, u uniform in
    [0, 1) per channel. Draw order: directions, speeds, colours.
    """
    position = world[:3, :3] @ emitter.position + world[:3, 3]
    velocity = unit_directions(rng, k)
    velocity *= rng.uniform(emitter.speed_min, emitter.speed_max, k)[:, None]
    color = emitter.color + rng.random((k, 3)) * emitter.color_variation
    return position, velocity, color


SOURCES: dict[str, Callable] = {"point": point_source}
"""Emitter shape -> source function ``(emitter, world, rng, k) -> (position, velocity, color)``
with arrays broadcastable to (k, 3); add a shape here and to components/emitter.SHAPES."""


def emit(emitter: Emitter, pool: Particles, index, world: np.ndarray) -> None:
    """Give the particles at ``index`` (a slice or an int array) a fresh birth state."""
    k = pool.count if isinstance(index, slice) else len(index)
    if k == 0:
        return
    position, velocity, color = SOURCES[emitter.shape](emitter, world, pool.rng, k)
    pool.position[index] = position
    pool.velocity[index] = velocity
    pool.color[index] = color
    pool.age[index] = 0.0
    pool.mass[index] = emitter.mass
    pool.dying[index] = False


class EmissionSystem(System):
    """Creates all ``count`` particles at time 0; later replaces those AgingSystem marked dying.

    Stage EMISSION (after KEYFRAMING, so Transform.world is current: a moving emitter leaves a
    trail). Reads Emitter, Transform, Particles.dying; writes the newborns' position, velocity,
    color, age, mass and Particles.born (indices of this step's newborns, which DynamicsSystem
    leaves un-integrated). Generators: ``app.rng("emitter:" + name)``, made in reset().
    """

    stage = Stage.EMISSION

    def reset(self) -> None:
        for entity, (_, pool) in self.query(Emitter, Particles):
            pool.rng = self.app.rng("emitter:" + self.app.name_of[entity])

    def process(self, dt: float) -> None:
        for entity, (emitter, pool) in self.query(Emitter, Particles):
            transform = self.app.try_component(entity, Transform)
            world = transform.world if transform is not None else np.eye(4)
            if not pool.emitted:
                pool.born = np.arange(pool.count)
                emit(emitter, pool, slice(None), world)
                pool.emitted = True
            else:
                pool.born = np.flatnonzero(pool.dying)
                emit(emitter, pool, pool.born, world)
