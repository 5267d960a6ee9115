"""The fused particle step: a pool's births, forces, Euler, collisions and aging in one pass.

A pool takes the fused step when everything its step needs has a compiled form: the point
source (systems/emission.point_source) or the box source (systems/box_source.box_source), forces that are uniform (``Force.uniform``, summed to one
vector per step) or linear in velocity (``Force.linear_drag``: the built-in drag), one mass for
all particles, and the only systems of the particle stages (EMISSION, DYNAMICS, AGING) are the
built-in ones (``fused_safe``: EmissionSystem, ColliderPlacement, DynamicsSystem,
CollisionSystem, AgingSystem, PrewarmSystem). Any other pool takes the block path: the three
stages in numpy (EmissionSystem, DynamicsSystem's blocks with their hooks, AgingSystem). Both
draw the same counter-based numbers (components/draws.py) with the same float32 arithmetic, so
a pool steps to the same bits on either path (tests/test_fused_step.py).

How it runs: EmissionSystem leaves a fused pool's births to DynamicsSystem (``Particles.
deferred``); DynamicsSystem runs the compiled pass (systems/particles/fused_kernel.py) over the pool in
blocks of ``FusedStep.block`` particles, each block born, integrated and aged in one visit;
with colliders (the collision hook's ``fuse``) each block's collisions are resolved right
after it, while it is in cache (systems/particles/fused_collide.py); AgingSystem then skips the pool
(``Particles.aged``). When the collision hook cannot take the compiled pass (a plugin collider
shape acts on the pool, or a system runs between DynamicsSystem and CollisionSystem) the births
are made in numpy there and the pool takes the block path for that step.

Threads: a pool of at least ``2 * PARALLEL_MIN`` particles may be cut into ``FusedStep.threads``
contiguous ranges of whole blocks, stepped at once (the kernels release the GIL). Whether that
pays depends on the machine and on what else runs on it (on a 2-core machine another busy
process takes the second core and the hand-off is lost), so the step times itself: each pool
keeps a running mean of its step's time on one thread and on ``threads``, steps with the faster,
and every PROBE steps takes the other once to follow a change of load (``FusedStep.adaptive``;
off, a pool always takes ``threads``). Every particle's step depends only on its own state and
its own draws, so the result is the same bits for any block size and thread count: the choice
changes only the time.
"""

from __future__ import annotations

import os
import time as _time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ecs_anim.systems.core import stages
from ecs_anim.components.draws import step_key
from ecs_anim.registries import EMITTER_SHAPES

BLOCK = 1 << 14
"""Particles per block of the fused pass (the collision pass's scratch is sized by it)."""

PARALLEL_MIN = 1 << 15
"""Particles per thread below which a pool is stepped on one thread, whatever the timings say (a
thread hand-off costs tens of microseconds; 32k particles take about 0.13 ms on one core)."""

PROBE = 16
"""Steps between two tries of the thread count not in use (``FusedStep.adaptive``)."""

SMOOTHING = 0.5
"""Weight of the newest step in the running mean of a thread count's step time."""


_EXECUTOR: ThreadPoolExecutor | None = None
_KINDS: dict | None = None  # source function -> fused_kernel.POINT / BOX (source_kind)


def _executor(threads: int) -> ThreadPoolExecutor:
    global _EXECUTOR
    if _EXECUTOR is None or _EXECUTOR._max_workers < threads - 1:
        _EXECUTOR = ThreadPoolExecutor(max(1, threads - 1), thread_name_prefix="ecs-anim-fused")
    return _EXECUTOR


class FusedStep:
    """The fused step's settings and scratch (an App resource, inserted by ParticlesPlugin; not
    part of a snapshot: it holds no state across steps).

    enabled  : False sends every pool down the block path (tests compare the two)
    block    : particles per block
    threads  : ranges a large pool may be cut into (default: up to 2, the cores that pay here)
    adaptive : True: a pool takes one thread or ``threads``, whichever its own steps timed faster
               (see the module docstring); False: always ``threads``
    """

    def __init__(self) -> None:
        self.enabled = True
        self.block = BLOCK
        self.threads = min(2, os.cpu_count() or 1)
        self.adaptive = True
        self._born: dict[int, np.ndarray] = {}
        self._collide: dict[tuple, tuple] = {}  # (lanes, block) -> per-lane displacement and kernel scratch
        self._timing: dict[tuple, list] = {}  # (pool id, threads) -> [mean s on 1, mean s on threads, steps]

    def most_threads(self, n: int) -> int:
        """The threads a pool of ``n`` may take: ``threads``, at least PARALLEL_MIN particles each."""
        return max(1, min(self.threads, n // PARALLEL_MIN))

    def thread_count(self, pool) -> int:
        """The threads of this step of ``pool``: 1 below 2 PARALLEL_MIN particles; else ``threads``,
        or with ``adaptive`` the faster of 1 and ``threads`` so far (each tried once first, the
        other again every PROBE steps)."""
        most = self.most_threads(pool.count)
        if most == 1 or not self.adaptive:
            return most
        timing = self._timing.setdefault((id(pool), most), [None, None, 0])
        one, many, steps = timing
        timing[2] = steps + 1
        if many is None or one is None:
            return most if many is None else 1
        best, other = (1, most) if one <= many else (most, 1)
        return other if steps % PROBE == PROBE - 1 else best

    def record(self, pool, threads: int, seconds: float) -> None:
        """Add one step's time on ``threads`` to the pool's running means (``thread_count``)."""
        timing = self._timing.get((id(pool), self.most_threads(pool.count)))
        if timing is not None:
            slot = 0 if threads == 1 else 1
            timing[slot] = seconds if timing[slot] is None else timing[slot] + SMOOTHING * (seconds - timing[slot])

    def lanes(self, n: int, count: int | None = None) -> list[tuple[int, int]]:
        """The contiguous ranges of whole blocks the pool of ``n`` is stepped in, one per thread
        (``count`` threads; None: as many as ``threads`` and PARALLEL_MIN allow)."""
        if count is None:
            count = self.most_threads(n)
        blocks = -(-n // self.block)
        per = -(-blocks // count) * self.block  # whole blocks per lane
        return [(s, min(s + per, n)) for s in range(0, n, per)] or [(0, 0)]

    def born_buffer(self, pool) -> np.ndarray:
        buffer = self._born.get(id(pool))
        if buffer is None or len(buffer) != pool.count:
            buffer = self._born[id(pool)] = np.empty(pool.count, dtype=np.int64)
        return buffer

    def collide_scratch(self, lanes: int, scratch) -> tuple:
        """Per lane: a (3 block,) float32 displacement and the collision kernel's scratch."""
        key = (lanes, self.block)
        if key not in self._collide:
            parts = [scratch(-(-self.block // 8) * 8) for _ in range(lanes)]  # the mask is read 8 bytes at a time
            moved = np.zeros((lanes, 3 * self.block), dtype=np.float32)
            self._collide[key] = (moved, *(np.stack([p[j] for p in parts]) for j in range(len(parts[0]))))
        return self._collide[key]


def schedule_fusable(app) -> bool:
    """Whether the particle stages run only the built-in particle systems (``fused_safe``) and
    all three of EmissionSystem, DynamicsSystem and AgingSystem."""
    settings = app.get_resource(FusedStep)
    if settings is None or not settings.enabled:
        return False
    staged = [s for s in app.stepped_systems if s.stage.rank in stages.PARTICLE_RANKS]
    if not all(getattr(s, "fused_safe", False) for s in staged):
        return False
    names = {type(s).__name__ for s in staged}
    return {"EmissionSystem", "DynamicsSystem", "AgingSystem"} <= names


def pool_fusable(app, emitter, pool, forces) -> bool:
    """Whether this pool's step has a compiled form (see the module docstring)."""
    if pool.uniform_mass is None or source_kind(app, emitter) is None:
        return False
    field = [f for f in forces if not f.uniform]
    return len(field) <= 1 and all(getattr(f, "linear_drag", None) is not None for f in field)


def source_kind(app, emitter) -> int | None:
    """fused_kernel.POINT or BOX when the emitter's shape has one of the sources with a compiled
    form (systems/emission.point_source, systems/box_source.box_source), else None."""
    global _KINDS
    if _KINDS is None:  # imported here: emission imports this module
        from ecs_anim.systems.particles import fused_kernel as k
        from ecs_anim.systems.particles.box_source import box_source
        from ecs_anim.systems.particles.emission import point_source

        _KINDS = {point_source: k.POINT, box_source: k.BOX}
    return _KINDS.get(app.registry(EMITTER_SHAPES)[emitter.shape].source)


def parameters(emitter, pool, forces, world, t: float, dt: float, time: float, next_time: float, kind: int = 0):
    """The kernel's parameter row (systems/particles/fused_kernel.py names its entries) for one step of a
    source of ``kind`` (``source_kind``)."""
    from ecs_anim.systems.particles import fused_kernel as k
    from ecs_anim.systems.particles.aging import AGE_TOLERANCE, death_scale

    p = np.zeros(k.PARAMS)
    f32 = lambda value: np.float64(np.float32(value))  # noqa: E731
    p[k.SOURCE:k.SOURCE + 3] = (world[:3, :3] @ emitter.position + world[:3, 3]).astype(np.float32)
    p[k.SPEED_MIN], p[k.SPEED_SPAN] = f32(emitter.speed_min), f32(emitter.speed_max - emitter.speed_min)
    p[k.COLOR:k.COLOR + 3] = emitter.color.astype(np.float32)
    p[k.VARIATION:k.VARIATION + 3] = emitter.color_variation.astype(np.float32)
    total = np.zeros(3, dtype=np.float64)
    drag = [f for f in forces if not f.uniform]
    for force in forces:
        if force.uniform:
            total += force.total(t)
    mass = pool.uniform_mass
    kick = (total * dt / mass).astype(np.float32)  # as DynamicsSystem's block path rounds it
    p[k.KICK:k.KICK + 3] = kick
    p[k.DT], p[k.SCALE] = f32(dt), f32(dt / mass)
    if drag:
        p[k.DRAG], p[k.MODE] = (f32(-drag[0].linear_drag) if drag[0].linear_drag != 0.0 else 0.0), 2
    else:
        p[k.MODE] = 1 if kick.any() else 0
    p[k.TIME], p[k.NEXT_TIME] = time, next_time
    p[k.AGE_FLOOR] = emitter.age_min - AGE_TOLERANCE
    p[k.DEATH_SCALE] = death_scale(emitter.age_min, emitter.age_max)
    p[k.SEMI_IMPLICIT] = emitter.integrator == "semi_implicit"
    p[k.ALL_BORN] = not pool.emitted
    p[k.INTEGRATE] = dt > 0.0 and pool.emitted
    p[k.SHAPE] = kind
    if kind == k.BOX:
        p[k.BOX_CENTER:k.BOX_CENTER + 3] = emitter.position
        p[k.BOX_SIZE:k.BOX_SIZE + 3] = emitter.params["size"]
        p[k.BOX_WORLD:k.BOX_WORLD + 12] = world[:3, :4].reshape(-1)
        p[k.BOX_VELOCITY:k.BOX_VELOCITY + 3] = emitter.params["velocity"]
        p[k.BOX_SPEED_MIN] = emitter.speed_min
        p[k.BOX_SPEED_SPAN] = np.float64(emitter.speed_max) - emitter.speed_min
        p[k.BOX_COLOR:k.BOX_COLOR + 3] = emitter.color
        p[k.BOX_VARIATION:k.BOX_VARIATION + 3] = emitter.color_variation
    return p


def run(settings: FusedStep, emitter, pool, forces, world, t: float, dt: float, time: float, next_time: float,
        colliders: tuple | None = None, kind: int = 0) -> int:
    """One fused step of ``pool`` (births at ``time``, forces at ``t``, ages at ``time``, the death
    rule for ``next_time``); ``colliders``: (planes, spheres, moving, marks) of the collision
    kernels (collision_kernels.prepare), or None; ``kind``: the source (``source_kind``). Sets
    ``pool.born``; returns the collision hits."""
    from ecs_anim.systems.particles import fused_kernel as k

    p = parameters(emitter, pool, forces, world, t, dt, time, next_time, kind)
    key = np.uint64(step_key(pool.stream, time))
    born = settings.born_buffer(pool)
    threads = settings.thread_count(pool)
    lanes = settings.lanes(pool.count, threads)
    flat = (pool.position.reshape(-1), pool.velocity.reshape(-1), pool.color.reshape(-1))
    arrays = (*flat, pool.age, pool.birth, pool.dying, born, p, key)
    if colliders is None or not p[k.INTEGRATE]:
        calls = [lambda s=s, e=e: (k.step_range(s, e, settings.block, *arrays), 0) for s, e in lanes]
    else:
        from ecs_anim.systems.particles import collision_kernels

        from ecs_anim.systems.particles import fused_collide

        moved, *scratch = settings.collide_scratch(len(lanes), collision_kernels.scratch)
        calls = [lambda j=j, s=s, e=e: fused_collide.step_range(s, e, settings.block, *arrays, moved[j], *colliders,
                                                                  *(a[j] for a in scratch))
                 for j, (s, e) in enumerate(lanes)]
    started = _time.perf_counter()
    if len(calls) == 1:
        results = [calls[0]()]
    else:
        futures = [_executor(len(calls)).submit(call) for call in calls[1:]]
        results = [calls[0]()] + [f.result() for f in futures]
    settings.record(pool, threads, _time.perf_counter() - started)
    pool.born = np.concatenate([born[s:s + r[0]] for (s, _), r in zip(lanes, results)]) if len(lanes) > 1 \
        else born[:results[0][0]].copy()
    pool.emitted = True
    return sum(int(r[1]) for r in results)
