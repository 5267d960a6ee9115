"""Collision: particles bounce off plane and sphere colliders, tested along each step's path.

Two systems in stage DYNAMICS bracket DynamicsSystem:

- ``StepStartPositions`` (before DynamicsSystem) copies every pool's positions, so the path of
  each particle over the step is the segment from that copy (x0) to where dynamics put it (x1).
  The copy is the only extra memory pass; it is skipped while the world has no collider.
- ``CollisionSystem`` (after DynamicsSystem) places each collider in world space from its
  entity's Transform.world, then for every pool finds the particles whose segment entered a
  collider (plane: x0 on the outside, x1 inside; sphere: the segment meets the ball, the first
  root of |x0 + s (x1 - x0) - c| = r in [0, 1]), puts each on the surface at the crossing and
  reflects its velocity about the surface normal n there:
  v = -restitution (v.n) n + (1 - friction) (v - (v.n) n), the normal part flipped only if it
  points inwards. A particle inside a collider without having crossed it this step (born
  inside, or swept up by a moving collider) is pushed out to the nearest surface point the
  same way, so no particle ends a step inside a collider.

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
from ecs_anim.systems.dynamics import DynamicsSystem

CHUNK = 1 << 14
"""Particles per block of the candidate search (its temporaries stay in cache)."""

SLACK = 1e-4
"""Metres: a candidate test in float32 accepts particles this far outside a surface, so float32
rounding (about 2e-7 of the coordinates) never hides a particle that is just inside."""

_EYE = np.eye(4)


class StepStartPositions(System):
    """Keeps each pool's positions as they were at the start of the step (after emission).

    Stage DYNAMICS, before DynamicsSystem. Reads Particles.position; writes ``previous``
    (entity -> (N, 3) float32 metres, world space). Does nothing while there is no Collider.
    """

    stage = Stage.DYNAMICS

    def __init__(self) -> None:
        self.previous: dict[int, np.ndarray] = {}

    def reset(self) -> None:
        self.previous.clear()

    def process(self, dt: float) -> None:
        if not any(True for _ in self.query(Collider)):
            return
        for entity, pool in self.query(Particles):
            buffer = self.previous.get(entity)
            if buffer is None or buffer.shape != pool.position.shape:
                buffer = self.previous[entity] = np.empty_like(pool.position)
            np.copyto(buffer, pool.position)


class CollisionSystem(System):
    """Bounces every pool's particles off every Collider (see the module docstring).

    Stage DYNAMICS, after DynamicsSystem. Reads Collider, Transform.world and the step-start
    positions of StepStartPositions; writes Particles.position/velocity of the particles that
    hit, and the colliders' world_* fields. ``contacts`` counts the hits of the last step.
    """

    stage = Stage.DYNAMICS

    def __init__(self, start: StepStartPositions | None = None) -> None:
        self.start = start if start is not None else StepStartPositions()
        self.contacts = 0

    def reset(self) -> None:
        self.contacts = 0

    def process(self, dt: float) -> None:
        colliders = []
        for entity, collider in self.query(Collider):
            transform = self.app.try_component(entity, Transform)
            collider.place(transform.world if transform is not None else _EYE)
            colliders.append(collider)
        self.contacts = 0
        if not colliders:
            return
        for entity, pool in self.query(Particles):
            if not pool.emitted:
                continue
            previous = self.start.previous.get(entity)
            if previous is None or previous.shape != pool.position.shape:
                previous = pool.position  # no step-start copy: only push-out of particles inside
            self.contacts += collide(pool.position, pool.velocity, previous, colliders)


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
    planes = [c for c in colliders if c.shape == "plane"]
    spheres = [c for c in colliders if c.shape == "sphere"]
    size = min(chunk, n)
    scratch = _scratch(size)
    columns = []  # one (3,) float32 vector per collider: its normal (plane), 2 c (sphere)
    limits = []
    for c in planes:
        columns.append(c.world_normal.astype(np.float32))
        offset = float(c.world_normal @ c.world_point)
        limits.append(np.float32(offset + SLACK * (1.0 + abs(offset))))
    base, tols = [], []
    for j, c in enumerate(spheres):
        columns.append((2.0 * c.world_center).astype(np.float32))
        r, center = c.world_radius, c.world_center
        # float32 rounding of |x|^2 - 2 x.c is a few 1e-7 of (|c| + r)^2: widen by 1e-6 of it
        tols.append(SLACK * (1.0 + r) + 1e-6 * (1.0 + np.abs(center).sum() + r) ** 2 - center @ center)
        base.append(r + SLACK)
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
    """YAML ``collider:`` (components/collider.py); StepStartPositions before and CollisionSystem
    after DynamicsSystem; inspect key ``collider`` (world-space shape)."""

    name = "collision"

    def build(self, app: App) -> None:
        app.add_component("collider", Collider)
        start = StepStartPositions()
        app.add_system(start, before=DynamicsSystem)
        app.add_system(CollisionSystem(start), after=DynamicsSystem)
        app.add_inspector(Collider, "collider", to_json, summary)
