"""Collision: particles bounce off colliders (planes, spheres, a plugin's shapes), tested along each step's path.

Two systems in stage DYNAMICS bracket DynamicsSystem, and the work runs inside it:

- ``ColliderPlacement`` (before DynamicsSystem) places each collider in world space from its
  entity's Transform.world, once per step, and packs them for the kernel: per pool, the
  colliders that act on it (all, or those whose ``emitters:`` name its entity).
- The dynamics block hook ``collision`` (systems/dynamics.add_block_hook) runs on each block
  of 16k particles right after DynamicsSystem integrated it, while the block's positions
  after the step (x1) and its displacement (v dt, the scratch dynamics added: x0 = x1 - v dt,
  exact in float64 up to the float32 rounding of that addition, so dynamics copies no old
  positions) are in cache: the collision pass (systems/particles/contact.py, generated from
  the shapes' rules) finds and resolves the block's collisions in place, compiled once its
  kernel is ready, on numpy columns meanwhile (the same bits).
- On the fused step (systems/particles/fused_step.py) the hook's ``fuse`` hands the colliders to
  the compiled pass, which resolves each block right after stepping it (``record`` counts the hits).
- ``CollisionSystem`` (after DynamicsSystem) handles what the hook did not see: a pool not
  integrated this step (time 0, every particle born this step) has not moved, so only
  push-out; and the fallback below. It also sums the hits of the step (``contacts``).

For each particle the segment x0 -> x1 is tested against each collider, shape by shape in
registration order (planes, spheres, then a plugin's), each by its shape's contact rule
(plane: x1 inside, x0 outside; sphere: the path meets the ball, the first root of
|x0 + s (x1 - x0) - c| = r in [0, 1]; components/collider.py); a hit is put on the surface at the crossing and its
velocity reflected about the surface normal n there:
v = -restitution (v.n) n + (1 - friction) (v - (v.n) n), the normal part flipped only if it
points inwards. A particle inside a collider without having crossed it this step (born
inside, or swept up by a moving collider; a newborn's path is empty) is pushed out to the
nearest surface point the same way, so no particle ends a step inside a collider. Each
collider sees the position the earlier ones left; a particle a later shape moved is then tested
again against the earlier shapes (push-out only, one round: a particle wedged between colliders
may stay inside the sphere it was pushed back into until the next step).

When another system is scheduled between DynamicsSystem and CollisionSystem (it must see the
integrated, unresolved positions, and may move particles), the hook only copies each block's
x0 into a whole-pool buffer and CollisionSystem runs the same kernel over the whole pool.

A collider whose entity moved over the last step bounces particles relative to its surface:
the velocity field U of its motion (``Collider.world_motion``: (W(t) W(t - dt)^-1 - I) / dt)
gives the surface velocity u at the contact point, and v - u is reflected as above, then u is
added back (a rising floor bats a resting particle off at (1 + restitution) u; friction drags
particles along a sliding one). The path is tested as seen from the collider: its start x0
is moved with the collider over the step (x0 + dt U [x0, 1], where the collider now has x0 if
the particle had moved with it), so a ball faster than its own size per step still meets
what lies in its way, at the point where it met it. The pass reads float32 positions and
velocities, works in float64 and writes float32; its rounding analysis is in docs/collisions.md.
Cost: see benchmarks/collisions.py.
"""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin, SystemSet
from ecs_anim.components.collider import COLLIDER_SHAPES, Collider, ColliderSchema, Plane, Sphere, summary, to_json
from ecs_anim.components.particles import Particles
from ecs_anim.components.transform import Transform
from ecs_anim.systems.particles import codegen, contact, fused_step
from ecs_anim.systems.particles.dynamics import CHUNK, DynamicsSystem, add_block_hook
from ecs_anim.systems.particles.plugin import INTEGRATION
from ecs_anim.systems.core import stages
from ecs_anim.systems.particles.pool_system import PoolSystem

_EYE = np.eye(4)


class CollisionStep:
    """What the collision systems and the dynamics block hook share during one step.

    colliders : the placed Collider components, this step
    packed    : id(pool) -> the colliders that act on that pool (contact.Packed: their rules and
                rows, and the compiled pass once it is ready; pools that share their colliders
                share one); a pool absent has none
    fused     : True when CollisionSystem runs right after DynamicsSystem: the hook then
                resolves each block; False when another system runs between them (it must see
                the integrated, unresolved positions, and may move particles): the hook then
                only copies each block's start-of-step positions into ``previous`` and
                CollisionSystem makes the whole-pool pass
    hits      : hits the hook resolved this step
    done      : ids of the pools the hook saw this step (integrated by DynamicsSystem)
    previous  : id(pool) -> (N, 3) float32 start-of-step positions (fused = False only)
    scratch   : the compiled pass's scratch for CHUNK rows
    """

    def __init__(self) -> None:
        self.colliders: list[Collider] = []
        self.packed: dict[int, contact.Packed] = {}
        self.fused = True
        self.hits = 0
        self.done: set[int] = set()
        self.previous: dict[int, np.ndarray] = {}
        self.scratch = contact.scratch(CHUNK)

    def clear(self) -> None:
        self.colliders, self.packed, self.hits = [], {}, 0
        self.done.clear()

    def wants(self, pool: Particles) -> bool:
        return pool.emitted and id(pool) in self.packed

    def fuse(self, pool: Particles):
        """The hook's work for the fused step: the colliders acting on ``pool`` (contact.Packed),
        or None when the fused step cannot take it (a shape whose rules cannot be compiled acts
        on the pool, or a system runs between DynamicsSystem and CollisionSystem)."""
        packed = self.packed[id(pool)]
        if not self.fused or packed.problem:
            return None
        return packed

    def record(self, pool: Particles, hits: int) -> None:
        """The fused step resolved ``pool``'s collisions: ``hits`` of them."""
        self.hits += hits
        self.done.add(id(pool))

    def resolve(self, packed, x1: np.ndarray, v: np.ndarray, x0, moved) -> int:
        """The collision pass over the paths (contact.resolve's arguments): compiled when its
        kernel is ready, else on numpy columns (the same bits)."""
        module = packed.module
        if module is None:
            return contact.resolve(x1, v, x0, moved, packed)
        if x0 is None:
            return module.collide_moved(x1, v, moved, *packed.arrays(), *self.scratch)
        return module.collide_from(x1, v, x0, *packed.arrays(), *self.scratch)

    def block(self, pool: Particles, start: int, stop: int, moved: np.ndarray, dt: float, t: float) -> None:
        """The dynamics block hook (it takes the displacement ``moved`` = x1 - x0): rows
        [start, stop) resolved, or their x0 kept."""
        self.done.add(id(pool))
        if self.fused:
            self.hits += self.resolve(self.packed[id(pool)], pool.position[start:stop], pool.velocity[start:stop],
                                      None, moved)
            return
        buffer = self.previous.get(id(pool))
        if buffer is None or buffer.shape != pool.position.shape:
            buffer = self.previous[id(pool)] = np.empty_like(pool.position)
        np.subtract(pool.position[start:stop], moved, out=buffer[start:stop])


class ColliderPlacement(PoolSystem):
    """Places every Collider in world space from its entity's Transform.world, once per step.

    Stage DYNAMICS, before INTEGRATION (transforms are final after KEYFRAMING). Reads
    Collider, Transform.world and the schedule; writes the colliders' surfaces and the
    CollisionStep resource (which the dynamics block hook reads).
    """

    stage = stages.DYNAMICS
    reads_particles_only = True  #: moves no particle: the fused step may run (systems/particles/rules.py)

    def reset(self) -> None:
        step = self.app.resource(CollisionStep)
        step.clear()
        step.previous.clear()
        self._worlds: dict[int, np.ndarray] = {}  # entity -> its world matrix at the last step

    def process(self, dt: float) -> None:
        step = self.app.resource(CollisionStep)
        step.clear()
        worlds = {}
        for entity, collider in self.query(Collider):
            transform = self.app.try_component(entity, Transform)
            world = transform.world.copy() if transform is not None else _EYE  # the table's row changes next step
            collider.place(world, self._worlds.get(entity), dt)
            worlds[entity] = world
            step.colliders.append(collider)
        self._worlds = worlds
        if not step.colliders:
            return
        shapes = self.app.registry(COLLIDER_SHAPES)
        settings = self.app.get_resource(fused_step.FusedStep)
        by_set: dict[tuple, contact.Packed] = {}  # the colliders' indices -> their packing
        for entity, pool in self.query(Particles):
            acting = tuple(i for i, c in enumerate(step.colliders) if c.acts_on(entity))
            if not acting:
                continue
            if acting not in by_set:
                packed = by_set[acting] = contact.pack([step.colliders[i] for i in acting], dt, shapes)
                if packed.problem is None and settings is not None:
                    settings.compiler.wait = not settings.background
                    packed.module = settings.compiler.get(codegen.CollisionPlan(packed.shapes), (), packed)
            step.packed[id(pool)] = by_set[acting]
        kinds = [type(s) for s in self.app.systems]
        step.fused = (DynamicsSystem in kinds and CollisionSystem in kinds
                      and kinds.index(CollisionSystem) == kinds.index(DynamicsSystem) + 1)


class CollisionSystem(PoolSystem):
    """Bounces every pool's particles off the Colliders that act on it (see the module docstring).

    Stage DYNAMICS, set COLLISION, after INTEGRATION. Reads the CollisionStep resource (placed colliders,
    the hook's hits, or the start-of-step positions it kept); writes Particles.position/velocity
    of the particles that hit in the pools the hook did not resolve. ``contacts`` counts the
    hits of the last step. A pool the hook did not see this step (time 0, every particle just
    born, no Emitter) has not moved: only its particles inside a collider are pushed out.
    """

    stage = stages.DYNAMICS
    fused_pass = "collision"  #: part of the compiled particle pass (systems/particles/rules.py)

    def __init__(self) -> None:
        self.contacts = 0

    def reset(self) -> None:
        self.contacts = 0

    def process(self, dt: float) -> None:
        step = self.app.resource(CollisionStep)
        self.contacts = 0
        if not step.colliders:
            return
        self.contacts = step.hits
        for entity, pool in self.query(Particles):
            key = id(pool)
            if not pool.emitted or key not in step.packed:
                continue
            if key not in step.done:
                # not moved this step: push-out only, as a zero displacement (x0 = x1 exactly)
                x0, moved = None, np.zeros_like(pool.position)
            elif step.fused:
                continue
            else:
                x0, moved = step.previous[key], None
            self.contacts += step.resolve(step.packed[key], pool.position, pool.velocity, x0, moved)


COLLISION = SystemSet("collision")
"""Stage DYNAMICS, after INTEGRATION: contacts resolved (CollisionSystem; with nothing between
it and DynamicsSystem the work runs inside DynamicsSystem's block hook). Positions are final
for the step after it."""


class CollisionPlugin(Plugin):
    """YAML ``collider:`` (components/collider.py); ColliderPlacement before DynamicsSystem, the
    collisions as its block hook ``collision``, CollisionSystem after it; inspect key ``collider``."""

    name = "collision"

    def build(self, app: App) -> None:
        app.register(COLLIDER_SHAPES, "plane", Plane)
        app.register(COLLIDER_SHAPES, "sphere", Sphere)
        app.add_component("collider", Collider, schema=ColliderSchema(app))
        step = app.insert_resource(CollisionStep())
        app.add_system(ColliderPlacement(), before=INTEGRATION)
        app.add_system(CollisionSystem(), in_set=COLLISION, after=INTEGRATION)
        add_block_hook(app, "collision", step.block, step.wants, fuse=step.fuse, record=step.record)
        app.add_inspector(Collider, "collider", to_json, summary)
