"""Collision: particles bounce off plane and sphere colliders, tested along each step's path.

Two systems in stage DYNAMICS bracket DynamicsSystem, and the search runs inside it:

- ``ColliderPlacement`` (before DynamicsSystem) places each collider in world space from its
  entity's Transform.world, once per step, and packs them for the search kernel.
- The dynamics block hook ``collision`` (systems/dynamics.add_block_hook) runs on each block
  of 16k particles right after DynamicsSystem integrated it, while the block's positions
  before the step (x0, a scratch copy dynamics makes) and after it (x1) are in cache: one
  compiled pass (numba, ``_search``) appends the block's candidates (index, which kinds of
  collider, x0 row) to the pool's candidate buffers. No copy of the whole pool, no second
  read of it.
- ``CollisionSystem`` (after DynamicsSystem) gathers the candidates and resolves them as one
  small pool with ``resolve``: for each, the segment x0 -> x1 is tested (plane: x0 on the
  outside, x1 inside; sphere: the segment meets the ball, the first root of
  |x0 + s (x1 - x0) - c| = r in [0, 1]); a hit is put on the surface at the crossing and its
  velocity reflected about the surface normal n there:
  v = -restitution (v.n) n + (1 - friction) (v - (v.n) n), the normal part flipped only if it
  points inwards. A particle inside a collider without having crossed it this step (born
  inside, or swept up by a moving collider) is pushed out to the nearest surface point the
  same way, so no particle ends a step inside a collider. The result is that of ``collide``
  over the whole pool (the particles left out are moved by no collider).

When another system is scheduled between DynamicsSystem and CollisionSystem (it must see the
integrated, unresolved positions, and may move particles), the hook only copies each block's
x0 into a whole-pool buffer and CollisionSystem runs ``collide`` (the same kernel over the
whole pool, then ``resolve``). A pool the hook did not see (time 0, every particle born this
step) has not moved: only push-out. Newborns of the step are not integrated: their path is
empty (push-out only).

Colliders are static during a step (a moving collider pushes particles out but gives them no
velocity). Colliders are applied one after another, planes then spheres; a particle a sphere
moved is tested again against the later spheres and the planes (one round: a particle wedged
between colliders may stay inside the sphere it was pushed back into until the next step).

The search (``_search``) reads each particle's x0 and x1 once, in float64: a candidate of the
planes ends the step within a slack of a plane's inside, one of the spheres has a path whose
nearest point to a centre is within the radius plus a slack (a conservative test: the slack
covers the float32 rounding of the exact resolution, so no particle it moves is left out).
The candidates are then resolved together, vectorised, in float32. A hit particle is put a
rounding margin (4e-6 of the coordinates' size: 4 um at 1 m) outside the surface, so its
float32 position is never inside. The kernel is compiled on first use (cached in
__pycache__: about 1.3 s the first time on this machine, about 0.2 s to load after). Cost: see
benchmarks/collisions.py.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from ecs_anim import App, Plugin, Stage, System
from ecs_anim.components.collider import Collider, summary, to_json
from ecs_anim.components.particles import Particles
from ecs_anim.components.transform import Transform
from ecs_anim.systems.dynamics import CHUNK, DynamicsSystem, add_block_hook

SLACK = 1e-4
"""Metres: the search accepts particles this far (times 1 + the collider's size) outside a
surface, so the float32 rounding of the resolution (about 2e-7 of the coordinates) never
makes a particle the search left out a hit."""

ROUNDING = 1e-6
"""Relative: the search's extra slack per metre of the particle's own coordinates (and, for
a sphere, per metre of |x0 - c|^2 / r: the rounding of the float32 quadratic's discriminant)."""

NEAR_PLANE, NEAR_SPHERE = 1, 2
"""Bits of a candidate's kind: near some plane, near some sphere."""

_EYE = np.eye(4)


@numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
def _plane_pass(a, n, nx, ny, nz, limit, mask) -> None:
    """mask[i] |= NEAR_PLANE where x1 (row i of the flat (3n,) ``a``) is within the slack of
    the plane's inside (one vectorised loop: flat indices let the compiler see the rows)."""
    for i in range(n):
        ax, ay, az = np.float64(a[3 * i]), np.float64(a[3 * i + 1]), np.float64(a[3 * i + 2])
        near = ax * nx + ay * ny + az * nz < limit + ROUNDING * (abs(ax) + abs(ay) + abs(az))
        mask[i] |= np.uint8(near)


@numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
def _sphere_pass(a, b, n, cx, cy, cz, radius, slack, inverse, mask) -> None:
    """mask[i] |= NEAR_SPHERE where the path x0 -> x1 (rows i of the flat ``b``, ``a``) comes
    within the slack of the ball: its nearest point to the centre is x0 + s d, d = x1 - x0,
    s = clamp(-(x0 - c).d / d.d, 0, 1); compared multiplied by d.d (no division, no branch)."""
    for i in range(n):
        ax, ay, az = np.float64(a[3 * i]), np.float64(a[3 * i + 1]), np.float64(a[3 * i + 2])
        bx, by, bz = np.float64(b[3 * i]), np.float64(b[3 * i + 1]), np.float64(b[3 * i + 2])
        dx, dy, dz = ax - bx, ay - by, az - bz
        dd = dx * dx + dy * dy + dz * dz
        qx, qy, qz = bx - cx, by - cy, bz - cz
        qq = qx * qx + qy * qy + qz * qz
        scale = abs(ax) + abs(ay) + abs(az) + abs(bx) + abs(by) + abs(bz)
        reach = radius + slack + ROUNDING * (scale + (qq + dd) * inverse)
        reach *= reach
        qd = qx * dx + qy * dy + qz * dz
        t = -qd  # s d.d
        t = t if t > 0.0 else 0.0
        t = t if t < dd else dd
        # d.d |x0 + s d - c|^2 = qq d.d + 2 s d.d q.d + (s d.d)^2; an empty path: qq alone
        near = (qq * dd + 2.0 * qd * t + t * t < reach * dd) | (qq < reach)
        mask[i] |= np.uint8(near) << 1


@numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
def _search(x1, x0, planes, spheres, start, index, kind, rows, count, mask):
    """Append the candidates among rows of ``x1``/``x0`` ((n, 3) float32, after/before the
    step) to ``index`` (start + row), ``kind`` (NEAR_* bits) and, when ``rows`` has rows, its
    x0 row; returns the new count (the buffers hold at least count + n more). ``mask``: (>= n,)
    uint8 scratch. One vectorised pass per collider over the block (in cache), then one
    compaction pass."""
    n = x1.shape[0]
    a, b = x1.reshape(3 * n), x0.reshape(3 * n)
    mask[:n] = 0
    for j in range(planes.shape[0]):
        _plane_pass(a, n, planes[j, 0], planes[j, 1], planes[j, 2], planes[j, 3], mask)
    for j in range(spheres.shape[0]):
        _sphere_pass(a, b, n, spheres[j, 0], spheres[j, 1], spheres[j, 2], spheres[j, 3], spheres[j, 4],
                     spheres[j, 5], mask)
    keep = rows.shape[0] > 0
    for i in range(n):
        if mask[i]:
            index[count] = start + i
            kind[count] = mask[i]
            if keep:
                rows[count, 0], rows[count, 1], rows[count, 2] = x0[i, 0], x0[i, 1], x0[i, 2]
            count += 1
    return count


@numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
def _near_spheres(position, previous, idx, spheres):
    """The entries of ``idx`` whose path previous -> position comes near some sphere (for the
    particles a plane moved: the spheres see their moved positions); the test of ``_search``."""
    k = len(idx)
    a, b = np.empty(3 * k, dtype=np.float32), np.empty(3 * k, dtype=np.float32)
    for i in range(k):
        for axis in range(3):
            a[3 * i + axis] = position[idx[i], axis]
            b[3 * i + axis] = previous[idx[i], axis]
    mask = np.zeros(k, dtype=np.uint8)
    for j in range(spheres.shape[0]):
        _sphere_pass(a, b, k, spheres[j, 0], spheres[j, 1], spheres[j, 2], spheres[j, 3], spheres[j, 4],
                     spheres[j, 5], mask)
    return idx[mask != 0]


def warm_up() -> float:
    """Compile (or load from __pycache__) the search kernels on a tiny input; returns seconds."""
    start = time.perf_counter()
    x = np.zeros((1, 3), dtype=np.float32)
    planes, spheres = np.zeros((1, 4)), np.zeros((1, 6))
    _search(x, x, planes, spheres, 0, np.empty(1, dtype=np.intp), np.empty(1, dtype=np.uint8), x.copy(), 0,
            np.empty(1, dtype=np.uint8))
    _near_spheres(x, x, np.zeros(1, dtype=np.intp), spheres)
    return time.perf_counter() - start


class Candidates:
    """Growable buffers of one pool's candidates this step: index (intp), kind (uint8 NEAR_*
    bits), rows (x0 rows, (capacity, 3) float32, only when kept); ``count`` are filled."""

    def __init__(self, capacity: int, rows: bool) -> None:
        self.index = np.empty(capacity, dtype=np.intp)
        self.kind = np.empty(capacity, dtype=np.uint8)
        self.rows = np.empty((capacity if rows else 0, 3), dtype=np.float32)
        self.count = 0
        self.mask = np.empty(CHUNK, dtype=np.uint8)

    def search(self, x1: np.ndarray, x0: np.ndarray, start: int, packed: tuple) -> None:
        """Append the candidates of the block x0 -> x1 (global rows start + i)."""
        need = self.count + len(x1)
        if need > len(self.index):
            size = max(need, 2 * len(self.index))
            self.index = np.resize(self.index, size)
            self.kind = np.resize(self.kind, size)
            if len(self.rows):
                self.rows = np.resize(self.rows, (size, 3))
        if len(x1) > len(self.mask):
            self.mask = np.empty(len(x1), dtype=np.uint8)
        self.count = _search(x1, x0, packed[0], packed[1], start, self.index, self.kind, self.rows, self.count,
                             self.mask)


class CollisionStep:
    """What the collision systems and the dynamics block hook share during one step.

    colliders : the placed Collider components (planes and spheres), this step
    packed    : (planes (P, 4) float64: normal, limit; spheres (S, 6) float64: centre, radius,
                slack, 1 / (radius + SLACK)), the search kernel's view of the placed colliders
    fused     : True when CollisionSystem runs right after DynamicsSystem: the hook then picks
                each block's candidates (x1 and x0 rows in cache) and CollisionSystem resolves
                only those; False when another system runs between them (it must see the
                integrated, unresolved positions, and may move particles): the hook then only
                copies each block's start-of-step positions into ``previous`` and
                CollisionSystem makes the full-pool pass
    found     : id(pool) -> Candidates (reused between steps)
    done      : ids of the pools the hook saw this step (integrated by DynamicsSystem)
    previous  : id(pool) -> (N, 3) float32 start-of-step positions (fused = False only)
    """

    def __init__(self) -> None:
        self.colliders: list[Collider] = []
        self.packed = None
        self.fused = True
        self.found: dict[int, Candidates] = {}
        self.done: set[int] = set()
        self.previous: dict[int, np.ndarray] = {}

    def clear(self) -> None:
        self.colliders, self.packed = [], None
        for candidates in self.found.values():
            candidates.count = 0
        self.done.clear()

    def wants(self, pool: Particles) -> bool:
        return bool(self.colliders) and pool.emitted

    def block(self, pool: Particles, start: int, stop: int, old: np.ndarray, dt: float, t: float) -> None:
        """The dynamics block hook: candidates of rows [start, stop), or their x0 kept."""
        key = id(pool)
        self.done.add(key)
        if not self.fused:
            buffer = self.previous.get(key)
            if buffer is None or buffer.shape != pool.position.shape:
                buffer = self.previous[key] = np.empty_like(pool.position)
            buffer[start:stop] = old
            return
        candidates = self.found.get(key)
        if candidates is None:
            candidates = self.found[key] = Candidates(max(CHUNK, pool.count // 8), rows=True)
        candidates.search(pool.position[start:stop], old, start, self.packed)


class ColliderPlacement(System):
    """Places every Collider in world space from its entity's Transform.world, once per step.

    Stage DYNAMICS, before DynamicsSystem (transforms are final after KEYFRAMING). Reads
    Collider, Transform.world and the schedule; writes the colliders' world_* fields and the
    shared CollisionStep (which the dynamics block hook reads).
    """

    stage = Stage.DYNAMICS

    def __init__(self, step: CollisionStep) -> None:
        self.step = step

    def reset(self) -> None:
        self.step.clear()
        self.step.found.clear()
        self.step.previous.clear()

    def process(self, dt: float) -> None:
        step = self.step
        step.clear()
        for entity, collider in self.query(Collider):
            transform = self.app.try_component(entity, Transform)
            collider.place(transform.world if transform is not None else _EYE)
            step.colliders.append(collider)
        if not step.colliders:
            return
        step.packed = pack(step.colliders)
        systems = self.app.systems
        kinds = [type(s) for s in systems]
        step.fused = (DynamicsSystem in kinds and CollisionSystem in kinds
                      and kinds.index(CollisionSystem) == kinds.index(DynamicsSystem) + 1)


class CollisionSystem(System):
    """Bounces every pool's particles off every Collider (see the module docstring).

    Stage DYNAMICS, after DynamicsSystem. Reads the shared CollisionStep (placed colliders,
    the candidates or start-of-step positions the dynamics block hook kept); writes
    Particles.position/velocity of the particles that hit. ``contacts`` counts the hits of
    the last step. A pool the hook did not see this step (time 0, every particle just born,
    no Emitter) has not moved: only its particles inside a collider are pushed out.
    """

    stage = Stage.DYNAMICS

    def __init__(self, step: CollisionStep | None = None) -> None:
        self.step = step if step is not None else CollisionStep()
        self.contacts = 0

    def reset(self) -> None:
        self.contacts = 0

    def process(self, dt: float) -> None:
        step = self.step
        self.contacts = 0
        if not step.colliders:
            return
        for entity, pool in self.query(Particles):
            if not pool.emitted:
                continue
            key = id(pool)
            if key not in step.done:
                self.contacts += collide(pool.position, pool.velocity, pool.position, step.colliders)
            elif step.fused:
                self.contacts += resolve_found(pool, step.found.get(key), step.colliders)
            else:
                self.contacts += collide(pool.position, pool.velocity, step.previous[key], step.colliders)


def pack(colliders) -> tuple:
    """The search kernel's view of placed colliders: (planes (P, 4): normal, the largest
    n.x1 counted as inside, offset + slack; spheres (S, 6): centre, radius, slack,
    1 / (radius + SLACK)), float64."""
    planes = np.zeros((0, 4))
    spheres = np.zeros((0, 6))
    for c in colliders:
        if c.shape == "plane":
            offset = float(c.world_normal @ c.world_point)
            planes = np.vstack([planes, [*c.world_normal, offset + SLACK * (1.0 + abs(offset))]])
        else:
            r, center = c.world_radius, c.world_center
            slack = SLACK * (1.0 + r + np.abs(center).sum())
            spheres = np.vstack([spheres, [*center, r, slack, 1.0 / (r + SLACK)]])
    return planes, spheres


def resolve_found(pool: Particles, found: Candidates | None, colliders) -> int:
    """resolve() on the hook's candidates only: gathered, resolved as a small pool, put back."""
    if found is None or found.count == 0:
        return 0
    k = found.count
    idx = found.index[:k]
    x0 = found.rows[:k]
    x1 = np.take(pool.position, idx, axis=0)
    v = np.take(pool.velocity, idx, axis=0)
    hits = resolve(x1, v, x0, np.arange(k), found.kind[:k], colliders)
    if hits:
        _put(pool.position, idx, x1)
        _put(pool.velocity, idx, v)
    return hits


_WHOLE = Candidates(CHUNK, rows=False)


def collide(position: np.ndarray, velocity: np.ndarray, previous: np.ndarray, colliders, chunk: int = CHUNK) -> int:
    """Resolve the paths ``previous`` -> ``position`` ((N, 3) float32) against placed colliders.

    Writes ``position`` and ``velocity`` of the particles that hit; returns how many hits.
    The compiled search (``_search``) picks the candidates in cache-sized blocks, then
    ``resolve`` resolves them in place."""
    n = len(position)
    if n == 0:
        return 0
    packed = pack(colliders)
    found = _WHOLE
    found.count = 0
    for s in range(0, n, chunk):
        e = min(s + chunk, n)
        found.search(position[s:e], previous[s:e], s, packed)
    if found.count == 0:
        return 0
    k = found.count
    return resolve(position, velocity, previous, found.index[:k], found.kind[:k], colliders, packed)


def resolve(position, velocity, previous, idx: np.ndarray, kind: np.ndarray, colliders, packed=None) -> int:
    """Resolve the candidates ``idx`` (sorted rows of ``position``, with their NEAR_* ``kind``
    bits) against the colliders, in place; returns how many hits.

    Planes first, each on every candidate near a plane (the exact test of ``_resolve_plane``
    keeps the particles inside it); then each sphere on the candidates near a sphere, those a
    plane moved whose moved path comes near a sphere, and those an earlier sphere moved; the
    particles a sphere moved are then tested again against the planes, so touching colliders
    (a ball resting on the ground) do not leave a particle inside one of them."""
    planes = [c for c in colliders if c.shape == "plane"]
    spheres = [c for c in colliders if c.shape == "sphere"]
    hits = 0
    pushed = []
    near = idx[(kind & NEAR_PLANE) != 0] if planes else idx[:0]
    if len(near):
        for c in planes:
            moved = _resolve_plane(c, position, velocity, previous, near)
            hits += len(moved)
            if len(moved):
                pushed.append(moved)
    if not spheres:
        return hits
    if packed is None:
        packed = pack(colliders)
    moved = []
    candidates = [idx[(kind & NEAR_SPHERE) != 0]]
    if pushed:  # the spheres see the positions the planes moved
        candidates.append(_near_spheres(position, previous, _union(pushed), packed[1]))
    candidates = _union(candidates)
    for c in spheres:
        parts = [candidates] + [a for a in moved if len(a)]
        if any(len(a) for a in parts):
            fixed = _resolve_sphere(c, position, velocity, previous, _union(parts))
            hits += len(fixed)
            moved.append(fixed)
    if moved and planes:
        again = _union(moved)
        if len(again):
            for c in planes:
                hits += len(_resolve_plane(c, position, velocity, previous, again, along_path=False))
    return hits


def _union(parts: list[np.ndarray]) -> np.ndarray:
    """The sorted distinct indices of ``parts`` (np.unique's hash path is slow on numpy 2.4)."""
    if len(parts) == 1:
        return parts[0]
    merged = np.concatenate(parts)
    merged.sort()
    if len(merged) > 1:
        keep = np.empty(len(merged), dtype=bool)
        keep[0] = True
        np.not_equal(merged[1:], merged[:-1], out=keep[1:])
        merged = merged[keep]
    return merged


_ROW = np.dtype((np.void, 12))


def _put(array: np.ndarray, index: np.ndarray, values: np.ndarray) -> None:
    """``array[index] = values`` for an (N, 3) float32 array."""
    values = np.ascontiguousarray(values, dtype=np.float32)
    np.put(array.view(_ROW).reshape(len(array)), index, values.view(_ROW).reshape(len(values)))


def bounce(v: np.ndarray, normal: np.ndarray, restitution: float, friction: float) -> np.ndarray:
    """(k, 3) velocities after a contact with unit ``normal`` ((3,) or (k, 3)): the normal part
    times -restitution if it points inwards (kept otherwise), the tangential part times (1 - friction)."""
    vn = _rowdot(v, normal) if normal.ndim == 2 else v @ normal
    tangential = v - vn[:, None] * normal
    vn = np.where(vn < 0, np.float32(-restitution) * vn, vn)
    tangential *= np.float32(1.0 - friction)
    tangential += vn[:, None] * normal
    return tangential


def _take32(array: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``array[index]`` of an (N, 3) float32 array, as (k, 3) float32."""
    return np.take(array, index, axis=0)  # faster than on a 12-byte row view, unlike np.put


MARGIN32 = 4e-6
"""Relative distance outside a plane where a hit particle is put; the plane path works in
float32, whose rounding of the distance is a few 1e-7 of the coordinates' size."""


def _resolve_plane(c: Collider, position, velocity, previous, idx: np.ndarray, along_path: bool = True) -> np.ndarray:
    """Resolve the candidates ``idx`` against plane ``c``; returns the indices it moved.
    ``along_path=False``: a particle inside goes to its nearest surface point, whatever its path
    (for particles another collider has already moved off their path)."""
    # float32 throughout: resting particles touch the ground every step, so this path is hot
    n = c.world_normal.astype(np.float32)
    offset = np.float32(c.world_normal @ c.world_point)
    x1 = _take32(position, idx)
    d1 = x1 @ n
    d1 -= offset
    inside = np.flatnonzero(d1 < 0)
    if len(inside) == 0:
        return inside
    if len(inside) < len(idx):
        idx, d1 = idx[inside], d1[inside]
        x1 = np.take(x1, inside, axis=0)
    x0 = _take32(previous if along_path else position, idx)
    d0 = x0 @ n
    d0 -= offset
    # crossed (d0 >= 0): the path's point at signed distance 0, s = d0 / (d0 - d1) in [0, 1];
    # else (started inside) s = 1: x1, then moved to its nearest surface point
    s = np.ones_like(d0)
    crossed = d0 >= 0
    np.divide(d0, d0 - d1, out=s, where=crossed)
    hit = x1 - x0
    hit *= s[:, None]
    hit += x0
    margin = np.float32(MARGIN32 * (1.0 + abs(float(offset)) + float(np.abs(hit).max())))
    depth = hit @ n
    depth -= offset + margin
    hit -= depth[:, None] * n
    _put(position, idx, hit)
    # v' = v M with M = (1 - f)(I - n n^T) - e n n^T: linear for the usual inward hit;
    # the rare particle already moving outwards keeps its normal part (M with +n n^T)
    v = _take32(velocity, idx)
    vn = v @ n
    nn = np.outer(c.world_normal, c.world_normal)
    tangential = (1.0 - c.friction) * (np.eye(3) - nn)
    v_new = v @ (tangential - c.restitution * nn).astype(np.float32)
    outward = np.flatnonzero(vn >= 0)
    if len(outward):
        v_new[outward] = v[outward] @ (tangential + nn).astype(np.float32)
    _put(velocity, idx, v_new)
    return idx


_ONES = np.ones(3, dtype=np.float32)


def _rowdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k,) float32 dot products of the rows of two (k, 3) float32 arrays."""
    return (a * b) @ _ONES


def _resolve_sphere(c: Collider, position, velocity, previous, idx: np.ndarray) -> np.ndarray:
    """Resolve the candidates ``idx`` against sphere ``c``; returns the indices it moved."""
    center, r = c.world_center.astype(np.float32), np.float32(c.world_radius)
    x1 = _take32(position, idx)
    x0 = _take32(previous, idx)
    q0, step = x0 - center, x1 - x0
    q1 = q0 + step
    c1 = _rowdot(q1, q1) - r * r
    c0 = _rowdot(q0, q0) - r * r
    a = _rowdot(step, step)
    b = _rowdot(q0, step)
    # first root of |q0 + s step|^2 = r^2, a s^2 + 2 b s + c0 = 0, for paths starting outside
    disc = b * b - a * c0
    moving = a > 0
    root = np.full_like(a, 2.0)
    np.divide(-b - np.sqrt(np.maximum(disc, 0)), a, out=root, where=moving)
    crossed = (c0 >= 0) & moving & (disc >= 0) & (root >= 0) & (root <= 1)
    fix = np.flatnonzero(crossed | (c1 < 0))
    if len(fix) == 0:
        return fix
    idx, q0, step, q1, root, crossed = idx[fix], q0[fix], step[fix], q1[fix], root[fix], crossed[fix]
    # the hit (or, for a particle found inside, its end point) seen from the centre
    radial = np.where(crossed[:, None], q0 + root[:, None] * step, q1)
    length = np.sqrt(_rowdot(radial, radial))
    at_center = length == 0
    if at_center.any():  # exactly at the centre: leave upwards
        radial[at_center] = (0.0, 1.0, 0.0)
        length[at_center] = 1.0
    normal = radial / length[:, None]
    margin = MARGIN32 * (1.0 + float(np.abs(c.world_center).max()) + c.world_radius)
    _put(position, idx, center + normal * np.float32(c.world_radius + margin))
    _put(velocity, idx, bounce(_take32(velocity, idx), normal, c.restitution, c.friction))
    return idx


class CollisionPlugin(Plugin):
    """YAML ``collider:`` (components/collider.py); ColliderPlacement before DynamicsSystem, the
    search as its block hook ``collision``, CollisionSystem after it; inspect key ``collider``."""

    name = "collision"

    def build(self, app: App) -> None:
        app.add_component("collider", Collider)
        step = CollisionStep()
        app.add_system(ColliderPlacement(step), before=DynamicsSystem)
        app.add_system(CollisionSystem(step), after=DynamicsSystem)
        add_block_hook(app, "collision", step.block, step.wants)
        app.add_inspector(Collider, "collider", to_json, summary)
