"""Collision: particles bounce off plane and sphere colliders, tested along each step's path.

Two systems in stage DYNAMICS bracket DynamicsSystem, and the work runs inside it:

- ``ColliderPlacement`` (before DynamicsSystem) places each collider in world space from its
  entity's Transform.world, once per step, and packs them for the kernel.
- The dynamics block hook ``collision`` (systems/dynamics.add_block_hook) runs on each block
  of 16k particles right after DynamicsSystem integrated it, while the block's positions
  before the step (x0, a scratch copy dynamics makes) and after it (x1) are in cache: one
  compiled pass (numba, ``_collide``) finds and resolves the block's collisions in place.
- ``CollisionSystem`` (after DynamicsSystem) handles what the hook did not see: a pool not
  integrated this step (time 0, every particle born this step) has not moved, so only
  push-out; and the fallback below. It also sums the hits of the step (``contacts``).

For each particle the segment x0 -> x1 is tested against each collider, planes then spheres,
in order (plane: x1 inside, x0 outside; sphere: the path meets the ball, the first root of
|x0 + s (x1 - x0) - c| = r in [0, 1]); a hit is put on the surface at the crossing and its
velocity reflected about the surface normal n there:
v = -restitution (v.n) n + (1 - friction) (v - (v.n) n), the normal part flipped only if it
points inwards. A particle inside a collider without having crossed it this step (born
inside, or swept up by a moving collider; a newborn's path is empty) is pushed out to the
nearest surface point the same way, so no particle ends a step inside a collider. Each
collider sees the position the earlier ones left; a particle a sphere moved is then tested
again against the planes (push-out only, one round: a particle wedged between colliders may
stay inside the sphere it was pushed back into until the next step).

When another system is scheduled between DynamicsSystem and CollisionSystem (it must see the
integrated, unresolved positions, and may move particles), the hook only copies each block's
x0 into a whole-pool buffer and CollisionSystem runs the same kernel over the whole pool.

Colliders are static during a step (a moving collider pushes particles out but gives them no
velocity). The kernel reads float32 positions and velocities, works in float64 and writes
float32: a first branch-free pass per collider marks the particles that may hit (plane: x1
inside, the exact test; sphere: the path's nearest point to the centre within the radius and
a float64 rounding slack), then each marked particle is resolved. A moved particle is put a
margin (MARGIN of the coordinates' size: 4 um at 1 m, far above the float32 rounding of its
position, 6e-8 per coordinate) outside the surface, and the tests after it see its float32
position. The kernel is compiled on first use (cached in __pycache__). Cost: see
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

MARGIN = 4e-6
"""Relative: a moved particle is put MARGIN * (1 + the collider's and its own coordinates'
size) outside the surface, so its float32 position (rounded by 2^-24 per coordinate) is never
inside."""

ROUND32 = 2.0 ** -18
"""Relative slack of the float32 sphere pass, times |x0 - c|^2 + |x1 - x0|^2 (``_sphere_pass``)."""

_EYE = np.eye(4)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _bounce(vx, vy, vz, nx, ny, nz, restitution, friction):
    """The velocity after a contact with unit normal n: the normal part times -restitution if
    it points inwards (kept otherwise), the tangential part times (1 - friction)."""
    vn = vx * nx + vy * ny + vz * nz
    keep = 1.0 - friction
    out = -restitution * vn if vn < 0.0 else vn
    return ((vx - vn * nx) * keep + out * nx, (vy - vn * ny) * keep + out * ny, (vz - vn * nz) * keep + out * nz)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _f32(x):
    return np.float64(np.float32(x))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _mark(a, b, n, planes, spheres, mask) -> None:
    """mask[i] = 1 where row i may hit a collider (one vectorised pass per collider over the
    flat (3n,) x1 ``a`` and x0 ``b``: flat indices let the compiler see the rows)."""
    mask[:n] = 0
    for j in range(planes.shape[0]):
        nx, ny, nz, offset = planes[j, 0], planes[j, 1], planes[j, 2], planes[j, 3]
        for i in range(n):
            d = np.float64(a[3 * i]) * nx + np.float64(a[3 * i + 1]) * ny + np.float64(a[3 * i + 2]) * nz
            mask[i] |= np.uint8(d < offset)
    for j in range(spheres.shape[0]):
        _sphere_pass(a, b, n, np.float32(spheres[j, 0]), np.float32(spheres[j, 1]), np.float32(spheres[j, 2]),
                     np.float32(_reach(spheres[j])), np.float32(ROUND32), mask)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _reach(sphere):
    """The squared radius the float32 pass tests, rounded up past the float32 centre's rounding
    (at most 2^-24 of each coordinate, counted twice) and the rounding of the square."""
    r = sphere[3] + 2.0 ** -23 * (abs(sphere[0]) + abs(sphere[1]) + abs(sphere[2]))
    return r * r * (1.0 + 2.0 ** -20)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sphere_pass(a, b, n, cx, cy, cz, reach2, round32, mask) -> None:
    """mask[i] |= 1 where the path x0 -> x1 (rows i of the flat float32 ``b``, ``a``) may meet the
    ball: its nearest point to the centre is x0 + s d, d = x1 - x0, s = clamp(-q.d / d.d, 0, 1),
    q = x0 - c; the test d.d |q + s d|^2 < reach d.d is made multiplied by d.d (no division, no
    branch), in float32 (twice the lanes of float64).

    Slack: the inputs are float32 (exact), c is rounded to float32 (covered in ``reach2``). Each
    of d, q, the three dot products and the three terms qq dd, 2 q.d t, t^2 (t = s dd <= dd) is
    rounded a few times, each rounding at most u = 2^-24 of |q|^2 |d|^2, 2 |q| |d|^3, |d|^4:
    fewer than 32 roundings of at most u (|q| + |d|)^2 dd <= 2 u (qq + dd) dd. So comparing
    with reach + round32 (qq + dd), round32 = 2^-18 = 64 u, never leaves out a path that meets
    the ball in exact arithmetic, and the exact float64 test (``_resolve``) has rounding of
    about 1e-16 of the same sizes."""
    for i in range(n):
        ax, ay, az = a[3 * i], a[3 * i + 1], a[3 * i + 2]
        bx, by, bz = b[3 * i], b[3 * i + 1], b[3 * i + 2]
        dx, dy, dz = ax - bx, ay - by, az - bz
        dd = dx * dx + dy * dy + dz * dz
        qx, qy, qz = bx - cx, by - cy, bz - cz
        qq = qx * qx + qy * qy + qz * qz
        reach = reach2 + round32 * (qq + dd)
        qd = qx * dx + qy * dy + qz * dz
        t = -qd  # s d.d
        t = t if t > 0 else np.float32(0)
        t = t if t < dd else dd
        # d.d |q + s d|^2 = qq d.d + 2 s d.d q.d + (s d.d)^2; an empty path: qq alone
        near = (qq * dd + (qd + qd) * t + t * t < reach * dd) | (qq < reach)
        mask[i] |= np.uint8(near)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _resolve(x1, v, x0, i, planes, spheres) -> int:
    """Resolve row i of the paths x0 -> x1 against every collider in place; returns its hits."""
    px, py, pz = np.float64(x0[i, 0]), np.float64(x0[i, 1]), np.float64(x0[i, 2])
    x, y, z = np.float64(x1[i, 0]), np.float64(x1[i, 1]), np.float64(x1[i, 2])
    vx, vy, vz = np.float64(v[i, 0]), np.float64(v[i, 1]), np.float64(v[i, 2])
    hits = 0
    for j in range(planes.shape[0]):
        nx, ny, nz, offset = planes[j, 0], planes[j, 1], planes[j, 2], planes[j, 3]
        d1 = x * nx + y * ny + z * nz - offset
        if d1 < 0.0:
            d0 = px * nx + py * ny + pz * nz - offset
            if d0 >= 0.0:  # crossed: the path's point at distance 0, s = d0 / (d0 - d1) in [0, 1]
                s = d0 / (d0 - d1)
                x, y, z = px + s * (x - px), py + s * (y - py), pz + s * (z - pz)
            # else started inside: x1, moved to its nearest surface point
            margin = MARGIN * (1.0 + abs(offset) + max(abs(x), abs(y), abs(z)))
            depth = x * nx + y * ny + z * nz - offset - margin
            x, y, z = _f32(x - depth * nx), _f32(y - depth * ny), _f32(z - depth * nz)
            vx, vy, vz = _bounce(vx, vy, vz, nx, ny, nz, planes[j, 4], planes[j, 5])
            hits += 1
    sphere_moved = False
    for j in range(spheres.shape[0]):
        cx, cy, cz, r = spheres[j, 0], spheres[j, 1], spheres[j, 2], spheres[j, 3]
        q0x, q0y, q0z = px - cx, py - cy, pz - cz
        sx, sy, sz = x - px, y - py, z - pz
        q1x, q1y, q1z = q0x + sx, q0y + sy, q0z + sz
        c1 = q1x * q1x + q1y * q1y + q1z * q1z - r * r
        c0 = q0x * q0x + q0y * q0y + q0z * q0z - r * r
        a = sx * sx + sy * sy + sz * sz
        b = q0x * sx + q0y * sy + q0z * sz
        crossed = False
        root = 0.0
        if c0 >= 0.0 and a > 0.0:  # first root of a s^2 + 2 b s + c0 = 0, for paths starting outside
            disc = b * b - a * c0
            if disc >= 0.0:
                root = (-b - np.sqrt(disc)) / a
                crossed = 0.0 <= root <= 1.0
        if not (crossed or c1 < 0.0):
            continue
        if crossed:  # the hit seen from the centre (or, for a particle found inside, its end point)
            rx, ry, rz = q0x + root * sx, q0y + root * sy, q0z + root * sz
        else:
            rx, ry, rz = q1x, q1y, q1z
        length = np.sqrt(rx * rx + ry * ry + rz * rz)
        if length == 0.0:  # exactly at the centre: leave upwards
            rx, ry, rz, length = 0.0, 1.0, 0.0, 1.0
        nx, ny, nz = rx / length, ry / length, rz / length
        out = r + MARGIN * (1.0 + max(abs(cx), abs(cy), abs(cz)) + r)
        x, y, z = _f32(cx + nx * out), _f32(cy + ny * out), _f32(cz + nz * out)
        vx, vy, vz = _bounce(vx, vy, vz, nx, ny, nz, spheres[j, 4], spheres[j, 5])
        hits += 1
        sphere_moved = True
    if sphere_moved:  # a particle a sphere moved may now be inside a plane: push it out
        for j in range(planes.shape[0]):
            nx, ny, nz, offset = planes[j, 0], planes[j, 1], planes[j, 2], planes[j, 3]
            d1 = x * nx + y * ny + z * nz - offset
            if d1 < 0.0:
                margin = MARGIN * (1.0 + abs(offset) + max(abs(x), abs(y), abs(z)))
                depth = d1 - margin
                x, y, z = _f32(x - depth * nx), _f32(y - depth * ny), _f32(z - depth * nz)
                vx, vy, vz = _bounce(vx, vy, vz, nx, ny, nz, planes[j, 4], planes[j, 5])
                hits += 1
    if hits:
        x1[i, 0], x1[i, 1], x1[i, 2] = x, y, z
        v[i, 0], v[i, 1], v[i, 2] = vx, vy, vz
    return hits


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _collide(x1, v, x0, planes, spheres, mask) -> int:
    """Resolve the paths x0 -> x1 ((n, 3) float32, rows of x1 and v written in place) against
    the packed colliders, in blocks of len(mask) (uint8 scratch); returns the number of hits
    (a particle hit by two colliders counts twice)."""
    n = x1.shape[0]
    a, b = x1.reshape(3 * n), x0.reshape(3 * n)
    block = mask.shape[0]  # a multiple of 8
    hits = 0
    for s in range(0, n, block):
        e = min(s + block, n)
        _mark(a[3 * s:3 * e], b[3 * s:3 * e], e - s, planes, spheres, mask)
        words = mask.view(np.uint64)
        for w in range((e - s + 7) // 8):  # 8 marks at a time: most words are 0
            if words[w]:
                for i in range(8 * w, min(8 * w + 8, e - s)):
                    if mask[i]:
                        hits += _resolve(x1, v, x0, s + i, planes, spheres)
    return hits


def warm_up() -> float:
    """Compile (or load from __pycache__) the kernel on a tiny input; returns seconds."""
    start = time.perf_counter()
    x = np.zeros((1, 3), dtype=np.float32)
    planes = np.array([[0.0, 1.0, 0.0, 1.0, 0.5, 0.0]])
    spheres = np.array([[0.0, 0.0, 0.0, 2.0, 0.5, 0.0]])
    _collide(x, x.copy(), x.copy(), planes, spheres, np.empty(8, dtype=np.uint8))
    return time.perf_counter() - start


def pack(colliders) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's view of placed colliders, float64: planes (P, 6): unit normal, n.point,
    restitution, friction; spheres (S, 6): centre, radius, restitution, friction; in order."""
    planes = [[*c.world_normal, float(c.world_normal @ c.world_point), c.restitution, c.friction]
              for c in colliders if c.shape == "plane"]
    spheres = [[*c.world_center, c.world_radius, c.restitution, c.friction] for c in colliders if c.shape == "sphere"]
    return np.array(planes, dtype=np.float64).reshape(-1, 6), np.array(spheres, dtype=np.float64).reshape(-1, 6)


class CollisionStep:
    """What the collision systems and the dynamics block hook share during one step.

    colliders : the placed Collider components (planes and spheres), this step
    packed    : (planes (P, 6), spheres (S, 6)) float64, the kernel's view of them (``pack``)
    fused     : True when CollisionSystem runs right after DynamicsSystem: the hook then
                resolves each block; False when another system runs between them (it must see
                the integrated, unresolved positions, and may move particles): the hook then
                only copies each block's start-of-step positions into ``previous`` and
                CollisionSystem makes the whole-pool pass
    hits      : hits the hook resolved this step
    done      : ids of the pools the hook saw this step (integrated by DynamicsSystem)
    previous  : id(pool) -> (N, 3) float32 start-of-step positions (fused = False only)
    mask      : (CHUNK,) uint8 kernel scratch
    """

    def __init__(self) -> None:
        self.colliders: list[Collider] = []
        self.packed = None
        self.fused = True
        self.hits = 0
        self.done: set[int] = set()
        self.previous: dict[int, np.ndarray] = {}
        self.mask = np.empty(CHUNK, dtype=np.uint8)

    def clear(self) -> None:
        self.colliders, self.packed, self.hits = [], None, 0
        self.done.clear()

    def wants(self, pool: Particles) -> bool:
        return bool(self.colliders) and pool.emitted

    def block(self, pool: Particles, start: int, stop: int, old: np.ndarray, dt: float, t: float) -> None:
        """The dynamics block hook: rows [start, stop) resolved, or their x0 kept."""
        self.done.add(id(pool))
        if self.fused:
            planes, spheres = self.packed
            self.hits += _collide(pool.position[start:stop], pool.velocity[start:stop], old, planes, spheres,
                                  self.mask)
            return
        buffer = self.previous.get(id(pool))
        if buffer is None or buffer.shape != pool.position.shape:
            buffer = self.previous[id(pool)] = np.empty_like(pool.position)
        buffer[start:stop] = old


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
        step.packed = pack(step.colliders)
        kinds = [type(s) for s in self.app.systems]
        step.fused = (DynamicsSystem in kinds and CollisionSystem in kinds
                      and kinds.index(CollisionSystem) == kinds.index(DynamicsSystem) + 1)


class CollisionSystem(System):
    """Bounces every pool's particles off every Collider (see the module docstring).

    Stage DYNAMICS, after DynamicsSystem. Reads the shared CollisionStep (placed colliders,
    the hook's hits, or the start-of-step positions it kept); writes Particles.position/velocity
    of the particles that hit in the pools the hook did not resolve. ``contacts`` counts the
    hits of the last step. A pool the hook did not see this step (time 0, every particle just
    born, no Emitter) has not moved: only its particles inside a collider are pushed out.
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
        self.contacts = step.hits
        planes, spheres = step.packed
        for entity, pool in self.query(Particles):
            if not pool.emitted:
                continue
            key = id(pool)
            if key not in step.done:
                previous = pool.position  # not moved this step: push-out only
            elif step.fused:
                continue
            else:
                previous = step.previous[key]
            self.contacts += _collide(pool.position, pool.velocity, previous, planes, spheres, step.mask)


class CollisionPlugin(Plugin):
    """YAML ``collider:`` (components/collider.py); ColliderPlacement before DynamicsSystem, the
    collisions as its block hook ``collision``, CollisionSystem after it; inspect key ``collider``."""

    name = "collision"

    def build(self, app: App) -> None:
        app.add_component("collider", Collider)
        step = CollisionStep()
        app.add_system(ColliderPlacement(step), before=DynamicsSystem)
        app.add_system(CollisionSystem(step), after=DynamicsSystem)
        add_block_hook(app, "collision", step.block, step.wants)
        app.add_inspector(Collider, "collider", to_json, summary)
