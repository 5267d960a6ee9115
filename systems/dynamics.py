"""Dynamics: every pool integrated over the step under the sum of its entity's forces."""

from __future__ import annotations

import numpy as np

from ecs_anim import Stage, System
from ecs_anim.components.emitter import Emitter
from ecs_anim.components.forces import Forces
from ecs_anim.components.particles import Particles

CHUNK = 1 << 14
"""Particles per block of the integration loop: the block's temporaries stay in cache, so a
step touches memory only for the pool itself (a Python loop over blocks, not particles)."""


class DynamicsSystem(System):
    """Integrates every particle pool with explicit Euler (or semi-implicit) under the summed forces.

    Stage DYNAMICS. Forces are summed here, at the start of the step, from the state at the
    start of the step (time t - dt): uniform forces once as a (3,) vector, others through
    ``force.accumulate(pool, t - dt, pool.force)``. Then, with a = F / m:
    explicit_euler: x += v dt, then v += a dt (old v on the right);
    semi_implicit:  v += a dt, then x += v dt.
    Particles born this step (Particles.born) are not integrated. Collisions and other velocity
    fixes run ``after=DynamicsSystem``. Reads Emitter, Forces; writes Particles.position/velocity.
    """

    stage = Stage.DYNAMICS

    def __init__(self) -> None:
        self._block = np.zeros((CHUNK, 3), dtype=np.float32)

    def process(self, dt: float) -> None:
        if dt <= 0.0:
            return
        t = self.app.clock.time - dt
        for entity, (emitter, pool) in self.query(Emitter, Particles):
            forces = self.app.try_component(entity, Forces)
            integrate(pool, forces.forces if forces is not None else (), t, dt,
                      semi_implicit=emitter.integrator == "semi_implicit", block=self._block)


def integrate(pool: Particles, forces, t: float, dt: float, *, semi_implicit: bool = False,
              block: np.ndarray | None = None) -> None:
    """Advance ``pool`` by ``dt`` seconds under ``forces`` evaluated at time ``t``; newborns stay."""
    if block is None:
        block = np.zeros((CHUNK, 3), dtype=np.float32)
    n = pool.count
    born = pool.born
    keep = 0 < len(born) < n
    if keep:  # gather the few newborns, put them back untouched after the whole-pool pass
        born_position, born_velocity = pool.position[born], pool.velocity[born]
    total = np.zeros(3, dtype=np.float64)
    field = []
    for force in forces:
        if force.uniform:
            total += force.total(t)
        else:
            field.append(force)
    dt32 = np.float32(dt)
    accel_dt = None  # (3,) float32 when every particle gets the same a dt
    if field:
        pool.force[:] = total.astype(np.float32)
        for force in field:
            force.accumulate(pool, t, pool.force)
    elif pool.uniform_mass is not None:
        accel_dt = (total / pool.uniform_mass * dt).astype(np.float32)
    else:
        pool.force[:] = total.astype(np.float32)
    x, v, m = pool.position, pool.velocity, pool.mass
    for s in range(0, n, CHUNK):
        e = min(s + CHUNK, n)
        xs, vs, tmp = x[s:e], v[s:e], block[: e - s]
        if semi_implicit:
            _kick(vs, tmp, accel_dt, pool, m, s, e, dt32)
        np.multiply(vs, dt32, out=tmp)
        xs += tmp
        if not semi_implicit:
            _kick(vs, tmp, accel_dt, pool, m, s, e, dt32)
    if keep:
        pool.position[born] = born_position
        pool.velocity[born] = born_velocity


def _kick(vs, tmp, accel_dt, pool, m, s, e, dt32) -> None:
    """v += F / m dt on one block."""
    if accel_dt is not None:
        if accel_dt.any():
            vs += accel_dt
        return
    np.divide(pool.force[s:e], m[s:e, None], out=tmp)
    tmp *= dt32
    vs += tmp
