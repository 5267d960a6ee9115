"""Dynamics: every pool integrated over the step under the sum of its entity's forces."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ecs_anim.components.emitter import Emitter
from ecs_anim.components.forces import Forces
from ecs_anim.components.particles import Particles, block_bounds, rows
from ecs_anim.components.transform import Transform
from ecs_anim.systems.particles import fused_step
from ecs_anim.systems.core import stages
from ecs_anim.systems.particles.emission import emit_pool
from ecs_anim.systems.particles.pool_system import PoolSystem

CHUNK = 1 << 14
"""Particles per block of the integration loop: the block's temporaries stay in cache, so a
step touches memory only for the pool itself (a Python loop over blocks, not particles)."""

RESTORE = 1 << 20
"""Particles per group (a multiple of CHUNK) after which this step's newborns are put back:
24 MB of position and velocity, still in the last-level cache when the group ends, while a
put after the whole pass of a 4M pool missed the cache on every newborn row; per group rather
than per block, so a 1M pool makes one numpy call for it, not 64 (with block hooks they are
put back per block, before the hooks see the block)."""

BLOCK_HOOKS = "dynamics.block_hooks"
"""``app.registry(BLOCK_HOOKS)``: name -> BlockHook, called inside the integration loop."""


@dataclass(frozen=True, slots=True)
class BlockHook:
    """Work done on each block of a pool right after DynamicsSystem integrated it, while the
    block is still in cache.

    call  : ``call(pool, start, stop, displacement, dt, t)`` after rows [start, stop) of ``pool``
            were integrated (this step's newborns, ``pool.born``, are back at their unintegrated
            position and velocity); ``displacement`` is the block's (stop - start, 3) float32
            ``x1 - x0`` as the integration added it (v dt; 0 for a newborn), so the start of each
            path is x0 = x1 - displacement up to the float32 rounding of that addition (a
            scratch, valid during the call only; the hook may write it); ``t`` is the time at the
            start of the step, ``dt`` the step in seconds. The hook may write any rows of the
            block [start, stop) of the pool. (One form for every hook: a copy of the old
            positions would cost about 0.4 ms per 1M particles that v dt already carries.)
    wants : ``wants(pool) -> bool``, asked once per pool per step; when no hook wants a pool, it is
            integrated without the copy or the calls. None: every pool.
    fuse  : ``fuse(pool) -> contact.Packed | None``: the hook's work as the fused step's compiled
            collision pass (the colliders acting on the pool, resolved on each block's displacement,
            systems/particles/fused_step.py); None (the default, or returned) sends the pool down the
            block path, where ``call`` runs
    record : ``record(pool, hits)``, called after a fused step ran the hook's pass on ``pool``
    Hooks are not called at dt = 0, nor for a pool whose every particle was born this step.
    """

    call: Callable
    wants: Callable | None = None
    fuse: Callable | None = None
    record: Callable | None = None


def add_block_hook(app, name: str, call: Callable, wants: Callable | None = None, *,
                   fuse: Callable | None = None, record: Callable | None = None) -> None:
    """Register ``call`` (see BlockHook) under ``name`` (replacing one of that name)."""
    app.registry(BLOCK_HOOKS)[name] = BlockHook(call, wants, fuse, record)


class DynamicsSystem(PoolSystem):
    """Integrates every particle pool with explicit Euler (or semi-implicit) under the summed forces.

    Stage DYNAMICS. Forces are summed here, at the start of the step, from the state at the
    start of the step (time t - dt): uniform forces once as a (3,) vector, others through
    ``force.accumulate(pool, t - dt, pool.force)``. Then, with a = F / m:
    explicit_euler: x += v dt, then v += a dt (old v on the right);
    semi_implicit:  v += a dt, then x += v dt.
    Particles born this step (Particles.born) are not integrated. Block hooks
    (``add_block_hook``, registry ``dynamics.block_hooks``) run on each block right after it is
    integrated, with the block's displacement (the collision
    search runs there).
    A pool EmissionSystem deferred (``Particles.deferred``) takes the fused step instead: births,
    forces, Euler, the hooks' compiled collision pass and aging in one compiled pass
    (systems/particles/fused_step.py), also at dt = 0 (births and aging only); when a hook wanting the pool
    has no compiled form, or while the pass compiles, its births are made here in numpy and it
    takes the blocks.
    Other velocity fixes run ``after=DynamicsSystem``. Reads Emitter, Forces; writes
    Particles.position/velocity.
    """

    stage = stages.DYNAMICS
    fused_pass = "dynamics"  #: part of the compiled particle pass (systems/particles/rules.py)

    def __init__(self) -> None:
        self._blocks = Blocks()

    def process(self, dt: float) -> None:
        app, clock = self.app, self.app.clock
        t = clock.time - dt
        next_time = clock.origin_time + (clock.steps + 1 - clock.origin_steps) * clock.timestep  # as AgingSystem
        hooks = tuple(app.registries.get(BLOCK_HOOKS, {}).values())
        for entity, (emitter, pool) in self.query(Emitter, Particles):
            component = app.try_component(entity, Forces)
            forces = component.forces if component is not None else ()
            wanted = tuple(h for h in hooks if h.wants is None or h.wants(pool)) if dt > 0.0 else ()
            if pool.deferred:
                pool.deferred = False
                colliders = _fused_colliders(wanted, pool)
                if colliders is not False:
                    transform = app.try_component(entity, Transform)
                    world = transform.world if transform is not None else np.eye(4)
                    settings = app.resource(fused_step.FusedStep)
                    plan, arguments = fused_step.plan(app, entity, emitter, pool, forces, world, t, clock.time, next_time,
                                                      settings)
                    module = fused_step.kernel(app, settings, plan, arguments, pool, colliders)
                    if module is not None:  # compiled: else the numpy path while it compiles (the same bits)
                        hits = fused_step.run(settings, module, pool, forces, t, dt, clock.time, arguments, colliders)
                        if colliders is not None:
                            wanted[0].record(pool, hits)
                        pool.aged = True
                        continue
                emit_pool(app, entity, emitter, pool)
            if dt > 0.0:
                integrate(pool, forces, t, dt, semi_implicit=emitter.integrator == "semi_implicit",
                          blocks=self._blocks, hooks=wanted)


def _fused_colliders(hooks, pool):
    """The compiled collision pass of the hooks that want ``pool``: None with no hook, the one
    hook's colliders (contact.Packed), or False when a hook has no compiled form (or several want it)."""
    if not hooks:
        return None
    if len(hooks) > 1 or hooks[0].fuse is None:
        return False
    packed = hooks[0].fuse(pool)
    return False if packed is None else packed


class Blocks:
    """Cache-sized work arrays reused by every step (no per-step allocation of big temporaries)."""

    def __init__(self) -> None:
        self.work = np.zeros((CHUNK, 3), dtype=np.float32)  # a block's v dt (its displacement)
        self.kick_work = np.zeros((CHUNK, 3), dtype=np.float32)  # the field kick's temporary
        self.kick = np.zeros((CHUNK, 3), dtype=np.float32)  # a dt repeated: (n, 3) + (3,) broadcasts slowly
        self.inverse_mass = np.zeros(CHUNK, dtype=np.float32)


def integrate(pool: Particles, forces, t: float, dt: float, *, semi_implicit: bool = False,
              blocks: Blocks | None = None, hooks=()) -> None:
    """Advance ``pool`` by ``dt`` seconds under ``forces`` evaluated at time ``t``; newborns stay.
    ``hooks``: BlockHooks (or plain calls, BlockHook.call's form), called on each block after
    it is integrated."""
    blocks = blocks or Blocks()
    n = pool.count
    born = pool.born
    if len(born) == n:  # every particle was born this step: none is integrated
        return
    keep = len(born) > 0
    if keep:  # gather the newborns (their rows are hot: emission just wrote them)
        born_position, born_velocity = np.take(rows(pool.position), born), np.take(rows(pool.velocity), born)
        group_size = CHUNK if hooks else RESTORE  # hooks must see the block's newborns back in place
        bounds = block_bounds(born, n, group_size)
    total = np.zeros(3, dtype=np.float64)
    field = []
    for force in forces:
        if force.uniform:
            total += force.total(t)
        else:
            field.append(force)
    dt32 = np.float32(dt)
    mass = pool.uniform_mass
    scale = dt32 if mass is None else np.float32(dt / mass)
    # the uniform part, repeated over a block: a dt with one mass, else newtons
    kick = (total * dt / mass if mass is not None else total).astype(np.float32)
    blocks.kick.reshape(-1)[:] = np.tile(kick, CHUNK)
    if field or mass is None:
        pool.force.fill(0.0)
        for force in field:
            force.accumulate(pool, t, pool.force)
        mode = "field" if mass is not None else "field_mass"
    else:
        mode = "uniform" if kick.any() else "none"
    x, v, m = pool.position, pool.velocity, pool.mass
    force = pool.force if mode.startswith("field") else None
    work = blocks.work
    hooks = tuple(h if isinstance(h, BlockHook) else BlockHook(h) for h in hooks)
    for s in range(0, n, CHUNK):
        e = min(s + CHUNK, n)
        xs, vs, moved = x[s:e], v[s:e], work[: e - s]
        if semi_implicit:
            _kick(mode, vs, blocks, force, m, s, e, scale)
        np.multiply(vs, dt32, out=moved)
        np.add(xs, moved, out=xs)
        if not semi_implicit:
            _kick(mode, vs, blocks, force, m, s, e, scale)
        if keep and (e % group_size == 0 or e == n):  # put the group's newborns back while it is in cache
            group = (e - 1) // group_size
            lo, hi = bounds[group], bounds[group + 1]
            if lo < hi:
                np.put(rows(x), born[lo:hi], born_position[lo:hi])
                np.put(rows(v), born[lo:hi], born_velocity[lo:hi])
                if hooks:
                    np.put(rows(moved), born[lo:hi] - s, _ZERO_ROW)  # a newborn did not move
        for hook in hooks:
            hook.call(pool, s, e, moved, dt, t)


_ZERO_ROW = rows(np.zeros((1, 3), dtype=np.float32))


def _kick(mode, vs, blocks, force, m, s, e, scale) -> None:
    """v += F / m dt on one block [s, e); ``scale`` is dt / m with one mass, else dt."""
    kick, tmp = blocks.kick[: e - s], blocks.kick_work[: e - s]
    if mode == "uniform":
        np.add(vs, kick, out=vs)
    elif mode == "field":
        np.multiply(force[s:e], scale, out=tmp)
        np.add(tmp, kick, out=tmp)
        np.add(vs, tmp, out=vs)
    elif mode == "field_mass":  # per-particle masses (slower: (n, 3) * (n, 1) broadcasts)
        inverse = blocks.inverse_mass[: e - s]
        np.divide(scale, m[s:e], out=inverse)
        np.add(force[s:e], kick, out=tmp)
        np.multiply(tmp, inverse[:, None], out=tmp)
        np.add(vs, tmp, out=vs)
