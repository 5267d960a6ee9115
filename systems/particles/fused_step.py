"""The fused particle step: a pool's births, forces, Euler, collisions and the particle systems in one pass.

Every rule of a pool's step is written once (docs/plugins.md): the emitter shape's birth rule,
the forces, the particle systems (the death rule first). A pool takes the fused step when each
of them can be compiled (a plain function importable by name), the pool has one mass for all
particles, and every system in the particle stages is part of the pass (``fused_pass``) or only
reads particles (``reads_particles_only``; systems/particles/rules.py). The pass itself is
generated from the rules (systems/particles/codegen.py) and compiled in the background (a
worker process fills numba's cache: systems/particles/compile_worker.py); any other pool, and
every pool while its kernel compiles, takes the numpy path: the same rules called on numpy
columns (EmissionSystem, DynamicsSystem's blocks with their hooks,
AgingSystem). Both draw the same counter-based numbers (components/draws.py) with the same
float32 arithmetic, so a pool steps to the same bits on either path (tests/test_fused_step.py).

How it runs: EmissionSystem leaves a fused pool's births to DynamicsSystem (``Particles.
deferred``); DynamicsSystem runs the compiled pass over the pool in blocks of ``FusedStep.block``
particles, each block born, integrated and aged in one visit; with colliders (the collision
hook's ``fuse``) each block's collisions are resolved right after it, while it is in cache;
AgingSystem then skips the pool (``Particles.aged``). When the collision hook cannot take the
compiled pass (a plugin collider shape acts on the pool, or a system runs between
DynamicsSystem and CollisionSystem) the births are made in numpy there and the pool takes the
numpy path for that step.

Threads: a pool of at least ``2 * PARALLEL_MIN`` particles may be cut into ``FusedStep.threads``
contiguous ranges of about equal size, stepped at once (the kernels release the GIL). Whether that
pays depends on the machine and on what else runs on it (on a 2-core machine another busy
process takes the second core and the hand-off is lost), so the step times itself: each pool
keeps a running mean of its step's time on one thread and on ``threads``, steps with the faster,
and takes the other once every PROBE steps to follow a change of load; while ``threads`` is the
faster, the interval doubles each time a try of one thread confirms it, up to PROBE_MAX (a
1-thread step every 16 cost about 3% of the step at 100k; a load that slows the threads shows at
once in their own mean, while a core that comes free is only seen by trying it)
(``FusedStep.adaptive``; off, a pool always takes ``threads``). Every particle's step depends only on its own state and
its own draws, so the result is the same bits for any block size and thread count: the choice
changes only the time.
"""

from __future__ import annotations

import os
import threading
import time as _time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ecs_anim.components.draws import columns, step_key
from ecs_anim.components.emitter import EMITTER_SHAPES
from ecs_anim.components.particles import rule_value
from ecs_anim.systems.particles import codegen, contact, rules

BLOCK = 1 << 14
"""Particles per block of the fused pass (the collision pass's scratch is sized by it)."""

PARALLEL_MIN = 1 << 15
"""Particles per thread below which a pool is stepped on one thread, whatever the timings say (a
thread hand-off costs tens of microseconds; 32k particles take about 0.13 ms on one core)."""

LANE_ALIGN = 64
"""Particles a lane's start is a multiple of (the kernels read the dying flags 8 at a time from
a multiple of 8; 64 keeps two lanes off one cache line of the flags)."""

PROBE = 16
"""Steps before the first try of the thread count not in use, and again after the choice changes
(``FusedStep.adaptive``)."""

PROBE_MAX = 256
"""The longest interval between two tries of one thread while ``threads`` is the faster (each try
that keeps the choice doubles the interval, up to this)."""

SMOOTHING = 0.5
"""Weight of the newest step in the running mean of a thread count's step time."""


_EXECUTOR: ThreadPoolExecutor | None = None


def _executor(threads: int) -> ThreadPoolExecutor:
    global _EXECUTOR
    if _EXECUTOR is None or _EXECUTOR._max_workers < threads - 1:
        _EXECUTOR = ThreadPoolExecutor(max(1, threads - 1), thread_name_prefix="ecs-anim-fused")
    return _EXECUTOR


class _Lane(threading.Thread):
    """A thread that runs one call at a time for ``_on_threads``: two locks hand the call over
    and back (an executor's future, queue and condition cost about 20 us a step at 100k)."""

    def __init__(self) -> None:
        super().__init__(daemon=True, name="ecs-anim-fused")
        self._go, self._done = threading.Lock(), threading.Lock()
        self._go.acquire()
        self._done.acquire()
        self._call = self._result = self._error = None
        self.start()

    def run(self) -> None:
        while True:
            self._go.acquire()
            try:
                self._result = self._call()
            except BaseException as exc:  # handed to the caller
                self._error = exc
            self._call = None
            self._done.release()

    def submit(self, call) -> None:
        self._call = call
        self._go.release()

    def result(self):
        self._done.acquire()
        error, self._error = self._error, None
        if error is not None:
            raise error
        return self._result


_LANES: list[_Lane] = []
_LANES_PID = [0]
_LANES_LOCK = threading.Lock()


def _on_threads(calls: list) -> list:
    """Each call's result, ``calls[0]`` on this thread and the others at once on lane threads
    (kept from step to step); while another thread uses the lanes, on the executor's."""
    if not _LANES_LOCK.acquire(blocking=False):
        futures = [_executor(len(calls)).submit(call) for call in calls[1:]]
        return [calls[0]()] + [f.result() for f in futures]
    try:
        if _LANES_PID[0] != os.getpid():  # a forked child has none of its parent's threads
            _LANES.clear()
            _LANES_PID[0] = os.getpid()
        while len(_LANES) < len(calls) - 1:
            _LANES.append(_Lane())
        lanes = _LANES[:len(calls) - 1]
        for lane, call in zip(lanes, calls[1:]):
            lane.submit(call)
        try:
            first = calls[0]()
        finally:
            others = []
            for lane in lanes:  # every lane waited for, even when this thread's call raised
                try:
                    others.append(lane.result())
                except BaseException as exc:
                    others.append(exc)
        for result in others:
            if isinstance(result, BaseException):
                raise result
        return [first] + others
    finally:
        _LANES_LOCK.release()


class FusedStep:
    """The fused step's settings and scratch (an App resource, inserted by ParticlesPlugin; not
    part of a snapshot: it holds no state across steps).

    enabled  : False sends every pool down the block path (tests compare the two)
    block    : particles per block
    threads  : ranges a large pool may be cut into (default: up to 2, the cores that pay here)
    adaptive : True: a pool takes one thread or ``threads``, whichever its own steps timed faster
               (see the module docstring); False: always ``threads``
    background : True: a kernel not compiled yet compiles in a worker process while its pools
               step on the numpy path (the same bits); False: the step compiles it in this
               process and waits for it (tests, benchmarks)
    """

    def __init__(self) -> None:
        self.enabled = True
        self.background = True
        self.compiler = codegen.Compiler()
        self.fused_steps = 0  #: pool steps the compiled pass has taken (a count for tests and benchmarks)
        self.block = BLOCK
        self.threads = min(2, os.cpu_count() or 1)
        self.adaptive = True
        self._born: dict[int, np.ndarray] = {}
        self._collide: dict[tuple, tuple] = {}  # (lanes, block) -> per-lane displacement and kernel scratch
        self._timing: dict[tuple, list] = {}  # (pool id, threads) -> thread_count's means and tries
        self._plans: dict[int, tuple] = {}  # pool id -> (what its plan is made of, the Plan, its arguments' order)

    def most_threads(self, n: int) -> int:
        """The threads a pool of ``n`` may take: ``threads``, at least PARALLEL_MIN particles each."""
        return max(1, min(self.threads, n // PARALLEL_MIN))

    def thread_count(self, pool) -> int:
        """The threads of this step of ``pool``: 1 below 2 PARALLEL_MIN particles; else ``threads``,
        or with ``adaptive`` the faster of 1 and ``threads`` so far (each tried once first, the
        other again every PROBE steps; one thread, while ``threads`` stays the faster, at
        intervals that double up to PROBE_MAX)."""
        most = self.most_threads(pool.count)
        if most == 1 or not self.adaptive:
            return most
        timing = self._timing.get((id(pool), most))
        if timing is None:  # [mean s on 1, mean s on most, steps to the next try, interval, the faster]
            timing = self._timing[(id(pool), most)] = [None, None, PROBE, PROBE, None]
        one, many = timing[0], timing[1]
        if many is None or one is None:
            return most if many is None else 1
        best, other = (1, most) if one <= many else (most, 1)
        if best != timing[4]:  # the choice changed (or was first made): try the other soon
            timing[2], timing[3], timing[4] = PROBE, PROBE, best
        timing[2] -= 1
        if timing[2] > 0:
            return best
        if best != 1:  # one thread keeps losing: try it less often
            timing[3] = min(2 * timing[3], PROBE_MAX)
        timing[2] = timing[3]
        return other

    def record(self, pool, threads: int, seconds: float) -> None:
        """Add one step's time on ``threads`` to the pool's running means (``thread_count``)."""
        timing = self._timing.get((id(pool), self.most_threads(pool.count)))
        if timing is not None:
            slot = 0 if threads == 1 else 1
            timing[slot] = seconds if timing[slot] is None else timing[slot] + SMOOTHING * (seconds - timing[slot])

    def lanes(self, n: int, count: int | None = None) -> list[tuple[int, int]]:
        """The contiguous ranges the pool of ``n`` is stepped in, one per thread (``count``
        threads; None: as many as ``threads`` and PARALLEL_MIN allow): equal shares, each a
        multiple of LANE_ALIGN particles (each lane steps its range in blocks from its start).
        Whole blocks per lane left 100k particles in 4 and 3 blocks of 16k: the first thread
        had 65% of the work."""
        if count is None:
            count = self.most_threads(n)
        per = max(LANE_ALIGN, -(-n // (count * LANE_ALIGN)) * LANE_ALIGN)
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
    """Whether the particle stages' schedule lets pools take the fused step (rules.schedule_problem)."""
    settings = app.get_resource(FusedStep)
    if settings is None or not settings.enabled:
        return False
    return rules.schedule_problem(app) is None


def pool_problem(app, emitter, pool, forces) -> str | None:
    """Why this pool's rules have no compiled form, or None (see the module docstring)."""
    if pool.uniform_mass is None:
        return "its particles have different masses"
    why = app.registry(EMITTER_SHAPES)[emitter.shape].compile_problem
    if why:
        return f"emitter shape {emitter.shape!r}: {why}"
    for force in forces:
        why = force.compile_problem
        if why:
            return f"force {type(force).__name__}: {why}"
    return None


def pool_fusable(app, emitter, pool, forces) -> bool:
    """Whether this pool's step has a compiled form (see the module docstring)."""
    return pool_problem(app, emitter, pool, forces) is None


_value = rule_value

_AS_IS = frozenset((np.float64, np.float32, np.int64, np.int32, np.uint32, np.uint64, np.bool_))
"""numpy scalar types ``rule_value`` gives back as they are (the common case, checked first)."""


def _argument(value):
    """``rule_value(value)``, with the values it leaves as they are recognised first."""
    kind = type(value)
    if kind is np.ndarray and value.flags.c_contiguous or kind in _AS_IS:
        return value
    return _value(value)


def plan(app, entity, emitter, pool, forces, world, t: float, time: float, next_time: float,
         settings: FusedStep | None = None):
    """This step's Plan (the rules the kernel is generated for) and the values of its parameters.

    The parameters' values are gathered afresh every step (they change with time); the Plan is
    built again only when what it is made of changed since the pool's last step (``settings``
    keeps one per pool; None: no cache): the emitter shape's rule and draws, the rules of the
    forces that read a field, each registered particle system's rule, draws and writes and
    whether it applies to this step, the integrator."""
    shape = app.registry(EMITTER_SHAPES)[emitter.shape]
    values = [shape.parameters(emitter, world)]
    field_forces = [force for force in forces if not force.uniform]
    values.extend(force.parameters(t) for force in field_forces)
    step = rules.Step(app, entity, emitter, pool, time, next_time)
    registered = app.registry(rules.PARTICLE_SYSTEMS)
    params = [system.parameters(step) for system in registered.values()]
    values.extend(v for v in params if v is not None)
    semi_implicit = emitter.integrator == "semi_implicit"
    inputs = (shape.kernel, tuple(shape.draws.items()), tuple(force.kernel for force in field_forces),
              tuple((name, system.kernel, system.writes, tuple(system.draws.items()), v is not None)
                    for (name, system), v in zip(registered.items(), params)), semi_implicit)
    plans = settings._plans if settings is not None else {}
    cached = plans.get(id(pool))
    if cached is None or cached[0] != inputs:
        shape_draws = columns(shape.draws)
        source = codegen.Rule(shape.kernel, "source", tuple((name, (shape_draws[name], precision))
                                                            for name, precision in shape.draws.items()))
        streams = rules.system_columns(app)
        systems = tuple(codegen.Rule(system.kernel, "system", tuple(streams[name].items()), system.writes)
                        for (name, system), v in zip(registered.items(), params) if v is not None)
        the_plan = codegen.Plan(source, tuple(codegen.Rule(force.kernel, "force") for force in field_forces),
                                systems, semi_implicit)
        cached = plans[id(pool)] = (inputs, the_plan, tuple(the_plan.arguments()))
    _, the_plan, order = cached
    return the_plan, [_argument(values[k][name]) for k, name in order]


def parameters(pool, forces, t: float, dt: float, time: float) -> np.ndarray:
    """The framework's parameter row (codegen names its entries) for one step."""
    row = [0.0] * codegen.PARAMS
    kick = (0.0, 0.0, 0.0)
    for force in forces:
        if force.uniform:
            kick = [a + b for a, b in zip(kick, force.total(t).tolist())]  # float64, as np.zeros(3) += total
    mass = pool.uniform_mass
    # as DynamicsSystem's numpy path rounds it: (total * dt / mass).astype(np.float32), in float64 to there
    row[codegen.KICK:codegen.KICK + 3] = [float(np.float32(a * dt / float(mass))) for a in kick]
    row[codegen.DT], row[codegen.SCALE] = float(np.float32(dt)), float(np.float32(dt / mass))
    row[codegen.TIME] = time
    row[codegen.ALL_BORN] = float(not pool.emitted)
    row[codegen.INTEGRATE] = float(dt > 0.0 and pool.emitted)
    return np.array(row)


def kernel(app, settings: FusedStep, the_plan, arguments, pool, colliders):
    """The compiled module of ``the_plan``, or None while it compiles (the pool then steps on
    the numpy path this step; codegen.Compiler)."""
    settings.compiler.wait = not settings.background
    return settings.compiler.get(the_plan, arguments, colliders)


def run(settings: FusedStep, module, pool, forces, t: float, dt: float, time: float, arguments,
        colliders: tuple | None = None) -> int:
    """One fused step of ``pool`` by the compiled ``module`` (``kernel``): births at ``time``,
    forces at ``t``, the systems at ``time``; ``colliders``: the colliders acting on the pool
    (contact.Packed), or None. Sets ``pool.born``; returns the
    collision hits."""
    p = parameters(pool, forces, t, dt, time)
    key = np.uint64(step_key(pool.stream, time))
    born = settings.born_buffer(pool)
    threads = settings.thread_count(pool)
    lanes = settings.lanes(pool.count, threads)
    flat = (pool.position.reshape(-1), pool.velocity.reshape(-1), pool.color.reshape(-1))
    arrays = (*flat, pool.age, pool.birth, pool.dying, born, p, key)
    if colliders is None or not p[codegen.INTEGRATE]:
        calls = [lambda s=s, e=e: module.step_range(s, e, settings.block, *arrays, *arguments) for s, e in lanes]
    else:
        moved, *scratch = settings.collide_scratch(len(lanes), contact.scratch)
        tables = colliders.arrays()
        calls = [lambda j=j, s=s, e=e: module.step_range_colliding(s, e, settings.block, *arrays, moved[j], *tables,
                                                                    *(a[j] for a in scratch), *arguments)
                 for j, (s, e) in enumerate(lanes)]
    started = _time.perf_counter()
    results = [calls[0]()] if len(calls) == 1 else _on_threads(calls)
    settings.record(pool, threads, _time.perf_counter() - started)
    settings.fused_steps += 1
    pool.born = np.concatenate([born[s:s + r[0]] for (s, _), r in zip(lanes, results)]) if len(lanes) > 1 \
        else born[:results[0][0]].copy()
    pool.emitted = True
    return sum(int(r[1]) for r in results)
