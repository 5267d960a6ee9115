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
velocity). Colliders are applied one after another; a particle pushed out of one collider
into another within one step is resolved by the next step.

The search is vectorised in cache-sized blocks: one float32 dot per plane and one squared
distance per sphere per particle pick the few candidates, which are then resolved exactly in
float64. Positions are put a rounding margin (about 1e-6 of their magnitude) outside the
surface, so the float32 result is never inside.
"""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin, Stage, System
from ecs_anim.components.collider import Collider, summary, to_json
from ecs_anim.components.particles import Particles
from ecs_anim.components.transform import Transform
from ecs_anim.systems.dynamics import DynamicsSystem

CHUNK = 1 << 15
"""Particles per block of the candidate search (its temporaries stay in cache)."""

SLACK = 1e-4
"""Metres: a candidate test in float32 accepts particles this far outside a surface, so float32
rounding (about 2e-7 of the coordinates) never hides a particle that is just inside."""

MARGIN = 1e-6
"""Relative distance outside the surface where a hit particle is put (float32 rounding is 6e-8)."""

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
    Per block, one matrix product gives every particle's projections on the plane normals and
    sphere centres; with |x|^2 and the block's largest step that picks the candidates.
    """
    n = len(position)
    planes = [c for c in colliders if c.shape == "plane"]
    spheres = [c for c in colliders if c.shape == "sphere"]
    # rows of W: plane normals (x.n below n.point + slack is a candidate), then 2 c per sphere,
    # since |x - c|^2 = |x|^2 - 2 x.c + |c|^2 < reach^2 is |x|^2 - x.(2c) < reach^2 - |c|^2
    rows, limits = [], []
    for c in planes:
        offset = float(c.world_normal @ c.world_point)
        rows.append(c.world_normal)
        limits.append(offset + SLACK * (1.0 + abs(offset)))
    for c in spheres:
        center, r = c.world_center, c.world_radius
        rows.append(2.0 * center)
        limits.append((r, float(center @ center), SLACK * (1.0 + r) + 1e-6 * (1.0 + np.abs(center).sum() + r) ** 2))
    w = np.array(rows, dtype=np.float32).reshape(len(rows), 3)
    size = min(chunk, n)
    projections = np.empty(len(rows) * size, dtype=np.float32)
    squares = np.empty(3 * size, dtype=np.float32)
    norms = np.empty(size, dtype=np.float32)
    test = np.empty(size, dtype=np.float32)
    mask = np.empty(size, dtype=bool)
    ones = np.ones(3, dtype=np.float32)
    flat_position, flat_previous = position.reshape(-1), previous.reshape(-1)
    hits = 0
    for s in range(0, n, chunk):
        e = min(s + chunk, n)
        k = e - s
        x1, p, m = position[s:e], projections[: len(rows) * k].reshape(len(rows), k), mask[:k]
        np.dot(w, x1.T, out=p)
        for j, c in enumerate(planes):
            np.less(p[j], limits[j], out=m)
            if m.any():
                hits += _resolve_plane(c, position, velocity, previous, np.flatnonzero(m) + s)
                if spheres:
                    np.dot(w, x1.T, out=p)  # hits moved particles: fresh projections for the spheres
        if spheres:
            sq = squares[: 3 * k]
            # the path is within `travel` of x1, so a ball it meets is within radius + travel of x1
            np.subtract(flat_position[3 * s:3 * e], flat_previous[3 * s:3 * e], out=sq)
            travel = 1.7320508 * max(float(sq.max()), -float(sq.min()))
            np.multiply(flat_position[3 * s:3 * e], flat_position[3 * s:3 * e], out=sq)
            np.dot(sq.reshape(k, 3), ones, out=norms[:k])
            for j, c in enumerate(spheres, start=len(planes)):
                r, cc, tol = limits[j]
                np.subtract(norms[:k], p[j], out=test[:k])
                np.less(test[:k], np.float32((r + travel) ** 2 - cc + tol), out=m)
                if m.any():
                    hits += _resolve_sphere(c, position, velocity, previous, np.flatnonzero(m) + s)
    return hits


_ROW = np.dtype((np.void, 12))


def _take(array: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``array[index]`` of an (N, 3) float32 array as float64; gathers 12-byte rows (fast)."""
    return np.take(array.view(_ROW).reshape(len(array)), index).view(np.float32).reshape(len(index), 3).astype(np.float64)


def _put(array: np.ndarray, index: np.ndarray, values: np.ndarray) -> None:
    """``array[index] = values`` for an (N, 3) float32 array."""
    values = np.ascontiguousarray(values, dtype=np.float32)
    np.put(array.view(_ROW).reshape(len(array)), index, values.view(_ROW).reshape(len(values)))


def bounce(v: np.ndarray, normal: np.ndarray, restitution: float, friction: float) -> np.ndarray:
    """(k, 3) velocities after a contact with unit ``normal`` ((3,) or (k, 3)): the normal part
    times -restitution if it points inwards (kept otherwise), the tangential part times (1 - friction)."""
    vn = np.sum(v * normal, axis=-1)
    tangential = v - vn[:, None] * normal
    vn = np.where(vn < 0.0, -restitution * vn, vn)
    return vn[:, None] * normal + (1.0 - friction) * tangential


def _margin(points: np.ndarray) -> np.ndarray:
    return MARGIN * (1.0 + np.abs(points).max(axis=1))


def _resolve_plane(c: Collider, position, velocity, previous, idx: np.ndarray) -> int:
    n = c.world_normal
    offset = float(n @ c.world_point)
    x1 = _take(position, idx)
    d1 = x1 @ n - offset
    inside = d1 < 0.0
    if not inside.any():
        return 0
    idx, x1, d1 = idx[inside], x1[inside], d1[inside]
    x0 = _take(previous, idx)
    d0 = x0 @ n - offset
    crossed = d0 >= 0.0
    # crossed: the point of the segment where the signed distance is 0; else the nearest surface point
    s = np.where(crossed, d0 / np.where(crossed, d0 - d1, 1.0), 0.0)
    hit = np.where(crossed[:, None], x0 + s[:, None] * (x1 - x0), x1)
    hit -= (hit @ n - offset)[:, None] * n
    hit += _margin(hit)[:, None] * n
    _put(position, idx, hit)
    _put(velocity, idx, bounce(_take(velocity, idx), n, c.restitution, c.friction))
    return len(idx)


def _resolve_sphere(c: Collider, position, velocity, previous, idx: np.ndarray) -> int:
    center, r = c.world_center, c.world_radius
    x1 = _take(position, idx)
    x0 = _take(previous, idx)
    q0, step, q1 = x0 - center, x1 - x0, x1 - center
    a = np.einsum("ij,ij->i", step, step)
    b = np.einsum("ij,ij->i", q0, step)
    c0 = np.einsum("ij,ij->i", q0, q0) - r * r
    c1 = np.einsum("ij,ij->i", q1, q1) - r * r
    disc = b * b - a * c0
    moving = a > 0.0
    root = (-b - np.sqrt(np.maximum(disc, 0.0))) / np.where(moving, a, 1.0)
    crossed = (c0 >= 0.0) & moving & (disc >= 0.0) & (root >= 0.0) & (root <= 1.0)
    fix = crossed | (c1 < 0.0)
    if not fix.any():
        return 0
    idx, x0, step, x1, root, crossed = idx[fix], x0[fix], step[fix], x1[fix], root[fix], crossed[fix]
    hit = np.where(crossed[:, None], x0 + root[:, None] * step, x1)
    radial = hit - center
    length = np.sqrt(np.einsum("ij,ij->i", radial, radial))
    at_center = length == 0.0
    normal = np.where(at_center[:, None], (0.0, 1.0, 0.0), radial / np.where(at_center, 1.0, length)[:, None])
    margin = MARGIN * (1.0 + r + float(np.abs(center).max()))
    _put(position, idx, center + normal * (r + margin))
    _put(velocity, idx, bounce(_take(velocity, idx), normal, c.restitution, c.friction))
    return len(idx)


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
