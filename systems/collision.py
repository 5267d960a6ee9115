"""Collision: particles bounce off plane and sphere colliders, tested along each step's path.

Two systems in stage DYNAMICS bracket DynamicsSystem, and the search runs inside it:

- ``ColliderPlacement`` (before DynamicsSystem) places each collider in world space from its
  entity's Transform.world, once per step, and prepares the search constants.
- The dynamics block hook ``collision`` (systems/dynamics.add_block_hook) runs on each block
  of 16k particles right after DynamicsSystem integrated it, while the block's positions
  before the step (x0, a scratch copy dynamics makes) and after it (x1) are in cache: it picks
  the block's candidates (a superset of the particles any collider could move) and keeps
  their indices and x0 rows. No copy of the whole pool, no second read of it.
- ``CollisionSystem`` (after DynamicsSystem) gathers the candidates and resolves them as one
  small pool with ``collide``: for each, the segment x0 -> x1 is tested (plane: x0 on the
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
x0 into a whole-pool buffer and CollisionSystem runs ``collide`` over the whole pool. A pool
the hook did not see (time 0, every particle born this step) has not moved: only push-out.
Newborns of the step are not integrated: their path is empty (push-out only).

Colliders are static during a step (a moving collider pushes particles out but gives them no
velocity). Colliders are applied one after another, planes then spheres; a particle a sphere
moved is tested again against the later spheres and the planes (one round: a particle wedged
between colliders may stay inside the sphere it was pushed back into until the next step).

The search is vectorised in cache-sized blocks with reused work arrays: one float32 dot per
plane and one squared distance per sphere per particle, against a bound on the block's path
lengths (then each particle's own for the few near a sphere), pick the candidates (with a
slack, so rounding never hides one), which are then resolved together, vectorised, in float32. A hit particle is put a
rounding margin (4e-6 of the coordinates' size: 4 um at 1 m) outside the surface, so its
float32 position is never inside. Cost: see benchmarks/collisions.py.
"""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin, Stage, System
from ecs_anim.components.collider import Collider, summary, to_json
from ecs_anim.components.particles import Particles
from ecs_anim.components.transform import Transform
from ecs_anim.systems.dynamics import CHUNK, DynamicsSystem, add_block_hook

SLACK = 1e-4
"""Metres: a candidate test in float32 accepts particles this far outside a surface, so float32
rounding (about 2e-7 of the coordinates) never hides a particle that is just inside."""

_EYE = np.eye(4)


class CollisionStep:
    """What the collision systems and the dynamics block hook share during one step.

    colliders : the placed Collider components (planes and spheres), this step
    fused     : True when CollisionSystem runs right after DynamicsSystem: the hook then picks
                each block's candidates (x1 and x0 rows in cache) and CollisionSystem resolves
                only those; False when another system runs between them (it must see the
                integrated, unresolved positions, and may move particles): the hook then only
                copies each block's start-of-step positions into ``previous`` and
                CollisionSystem makes the full-pool pass
    found     : id(pool) -> list of (global indices (k,) intp, x0 rows (k, 3) float32)
    done      : ids of the pools the hook saw this step (integrated by DynamicsSystem)
    previous  : id(pool) -> (N, 3) float32 start-of-step positions (fused = False only)
    """

    def __init__(self) -> None:
        self.colliders: list[Collider] = []
        self.prepared = None
        self.fused = True
        self.found: dict[int, list] = {}
        self.done: set[int] = set()
        self.previous: dict[int, np.ndarray] = {}

    def clear(self) -> None:
        self.colliders, self.prepared = [], None
        self.found.clear()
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
        idx = search_block(pool.position[start:stop], old, self.prepared)
        if idx is not None:
            self.found.setdefault(key, []).append((idx + start, np.take(old, idx, axis=0)))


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
        step.prepared = _prepare(step.colliders)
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


def search_block(position: np.ndarray, previous: np.ndarray, prepared) -> np.ndarray | None:
    """Sorted local indices of the rows of one block (at most CHUNK rows) that collide() could
    move, or None: those ending within SLACK of a plane's inside (before any is resolved), and
    those within radius + their path length (+ slack) of a sphere's centre. A superset: a row
    left out is moved by no collider, so resolving only these gives collide()'s result."""
    planes, spheres, columns, limits, base, tols = prepared
    k = len(position)
    products, squares, steps, norms, mask = _scratch(CHUNK)
    p, m = products[:k], mask[:k]
    parts = []
    for j in range(len(planes)):
        np.dot(position, columns[j], out=p)
        np.less(p, limits[j], out=m)
        if m.any():
            parts.append(np.flatnonzero(m))
    if spheres:
        flat_position = position.reshape(-1)
        sq, step = squares[: 3 * k], steps[: 3 * k]
        np.subtract(flat_position, previous.reshape(-1), out=step)
        travel = 1.7320513 * (1.0 + 1e-6) * max(float(step.max()), -float(step.min()))
        np.multiply(flat_position, flat_position, out=sq)
        q = norms[:k]
        np.dot(sq.reshape(k, 3), _ONES, out=q)
        for j in range(len(spheres)):
            np.dot(position, columns[len(planes) + j], out=p)
            np.subtract(q, p, out=p)
            np.less(p, np.float32((base[j] + travel) ** 2 + tols[j]), out=m)
            if m.any():
                idx = np.flatnonzero(m)
                if travel > 0:
                    d = np.take(step.reshape(k, 3), idx, axis=0)
                    reach = np.sqrt(_rowdot(d, d))
                    reach += np.float32(base[j])
                    reach *= reach
                    reach += np.float32(tols[j])
                    idx = idx[np.take(p, idx) < reach]
                if len(idx):
                    parts.append(idx)
    return _union(parts) if parts else None


def resolve_found(pool: Particles, found, colliders) -> int:
    """collide() on the hook's candidates only: gathered, resolved as a small pool, put back."""
    if not found:
        return 0
    if len(found) == 1:
        idx, x0 = found[0]
    else:
        idx = np.concatenate([i for i, _ in found])
        x0 = np.concatenate([x for _, x in found])
    x1 = np.take(pool.position, idx, axis=0)
    v = np.take(pool.velocity, idx, axis=0)
    hits = collide(x1, v, x0, colliders)
    if hits:
        _put(pool.position, idx, x1)
        _put(pool.velocity, idx, v)
    return hits


def _prepare(colliders) -> tuple:
    """Per-step search constants: (planes, spheres, columns, limits, base, tols); columns are
    (3,) float32: a plane's normal, a sphere's 2 c."""
    planes = [c for c in colliders if c.shape == "plane"]
    spheres = [c for c in colliders if c.shape == "sphere"]
    columns = []
    limits = []
    for c in planes:
        columns.append(c.world_normal.astype(np.float32))
        offset = float(c.world_normal @ c.world_point)
        limits.append(np.float32(offset + SLACK * (1.0 + abs(offset))))
    base, tols = [], []
    for c in spheres:
        columns.append((2.0 * c.world_center).astype(np.float32))
        r, center = c.world_radius, c.world_center
        # float32 rounding of |x|^2 - 2 x.c is a few 1e-7 of (|c| + r)^2: widen by 1e-6 of it
        tols.append(SLACK * (1.0 + r) + 1e-6 * (1.0 + np.abs(center).sum() + r) ** 2 - center @ center)
        base.append(r + SLACK)
    return planes, spheres, columns, limits, base, tols


def collide(position: np.ndarray, velocity: np.ndarray, previous: np.ndarray, colliders, chunk: int = CHUNK) -> int:
    """Resolve the paths ``previous`` -> ``position`` ((N, 3) float32) against placed colliders.

    Writes ``position`` and ``velocity`` of the particles that hit; returns how many hits.
    Colliders are taken one after another, planes first, each with a pass over the pool in
    cache-sized blocks that picks its candidates in float32 (one dot per particle per plane:
    those that end the step inside; for the spheres one |x|^2 per particle and one x.(2c) per
    sphere: those that end within radius + L of the centre, L bounding the block's path
    lengths by its largest coordinate step times sqrt(3), then the few left each with its own
    path length: a path that meets the ball ends within radius + its length of the centre).
    Only the candidates are then resolved, vectorised in float32 (a hit is put a rounding
    margin outside the surface). Particles a sphere moved are tested again against the later
    spheres and then the planes, so touching colliders (a ball resting on the ground) do not
    leave a particle inside one of them. Work arrays are reused between calls.
    """
    n = len(position)
    if n == 0:
        return 0
    planes, spheres, columns, limits, base, tols = _prepare(colliders)
    scratch = _scratch(chunk)  # one size: a small pool does not add an entry
    products, squares, steps, norms, mask = scratch
    flat_position, flat_previous = position.reshape(-1), previous.reshape(-1)
    found = [[] for _ in colliders]
    same = previous is position
    hits = 0
    for j, (c, limit) in enumerate(zip(planes, limits)):
        for s in range(0, n, chunk):
            e = min(s + chunk, n)
            p, m = products[: e - s], mask[: e - s]
            np.dot(position[s:e], columns[j], out=p)  # x.n; inside where below n.point
            np.less(p, limit, out=m)
            if m.any():
                found[j].append(np.flatnonzero(m) + s)
        if found[j]:
            hits += len(_resolve_plane(c, position, velocity, previous, np.concatenate(found[j])))
    # the spheres are searched after the planes moved their hits, so they see the moved positions
    for s in range(0, n if spheres else 0, chunk):
        e = min(s + chunk, n)
        k = e - s
        x, p, m = position[s:e], products[:k], mask[:k]
        sq, step = squares[: 3 * k], steps[: 3 * k]
        if same:
            travel = 0.0
        else:  # a bound on every path length of the block: its largest coordinate step, times sqrt(3)
            np.subtract(flat_position[3 * s:3 * e], flat_previous[3 * s:3 * e], out=step)
            travel = 1.7320513 * (1.0 + 1e-6) * max(float(step.max()), -float(step.min()))
        np.multiply(flat_position[3 * s:3 * e], flat_position[3 * s:3 * e], out=sq)
        q = norms[:k]
        np.dot(sq.reshape(k, 3), _ONES, out=q)  # |x|^2
        for j in range(len(spheres)):
            # |x - c|^2 = |x|^2 - x.(2c) + |c|^2 < (r + L)^2
            column = len(planes) + j
            np.dot(x, columns[column], out=p)
            np.subtract(q, p, out=p)
            np.less(p, np.float32((base[j] + travel) ** 2 + tols[j]), out=m)
            if m.any():
                idx = np.flatnonzero(m)
                if travel > 0:  # then each with its own path length L: |x - c|^2 < (r + L)^2
                    d = np.take(step.reshape(k, 3), idx, axis=0)
                    reach = np.sqrt(_rowdot(d, d))
                    reach += np.float32(base[j])
                    reach *= reach
                    reach += np.float32(tols[j])
                    idx = idx[np.take(p, idx) < reach]
                found[column].append(idx + s)
    moved = []
    for c, idx in zip(spheres, found[len(planes):]):
        extra = [a for a in moved if len(a)]
        if idx or extra:
            # the search's blocks come in order (sorted, distinct); the re-tested ones do not
            candidates = np.concatenate(idx) if idx else np.zeros(0, dtype=np.intp)
            fixed = _resolve_sphere(c, position, velocity, previous, _union([candidates] + extra))
            hits += len(fixed)
            moved.append(fixed)
    if moved and planes:
        again = _union(moved)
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


_SCRATCH: dict[int, tuple] = {}


def _scratch(size: int) -> tuple:
    """Block work arrays (products, squares, steps, |x|^2, mask), reused by every step."""
    arrays = _SCRATCH.get(size)
    if arrays is None:
        arrays = _SCRATCH[size] = (
            np.empty(size, dtype=np.float32), np.empty(3 * size, dtype=np.float32), np.empty(3 * size, dtype=np.float32),
            np.empty(size, dtype=np.float32), np.empty(size, dtype=bool))
    return arrays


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
