"""Collision: particles bounce off plane and sphere colliders, tested along each step's path.

Two systems in stage DYNAMICS bracket DynamicsSystem, and the work runs inside it:

- ``ColliderPlacement`` (before DynamicsSystem) places each collider in world space from its
  entity's Transform.world, once per step, and packs them for the kernel: per pool, the
  colliders that act on it (all, or those whose ``emitters:`` name its entity).
- The dynamics block hook ``collision`` (systems/dynamics.add_block_hook) runs on each block
  of 16k particles right after DynamicsSystem integrated it, while the block's positions
  after the step (x1) and its displacement (v dt, the scratch dynamics added: x0 = x1 - v dt,
  exact in float64 up to the float32 rounding of that addition, so dynamics copies no old
  positions) are in cache: one compiled pass (numba, ``_block``) finds and resolves the
  block's collisions in place.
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

A collider whose entity moved over the last step bounces particles relative to its surface:
the velocity field U of its motion (``Collider.world_motion``: (W(t) W(t - dt)^-1 - I) / dt)
gives the surface velocity u at the contact point, and v - u is reflected as above, then u is
added back (a rising floor bats a resting particle off at (1 + restitution) u; friction drags
particles along a sliding one). The path is tested as seen from the collider: its start x0
is moved with the collider over the step (x0 + dt U [x0, 1], where the collider now has x0 if
the particle had moved with it), so a ball faster than its own size per step still meets
what lies in its way, at the point where it met it. The kernel reads float32 positions and
velocities, works in float64 and writes float32. Per block: one branch-free float32 pass marks the particles that may hit (a plane and
a sphere tested together, x0 and x1 read once; conservative: plane x1 inside, sphere the
path's nearest point to the centre within the radius, each with a derived rounding slack);
the marked rows are compacted and gathered as float64 columns, and each collider runs one
branch-free pass (selects, no branches) over them, exact in float64; they are written back.
A moved particle is put a margin (MARGIN of the coordinates' size: 4 um at 1 m, far above
the float32 rounding of its position, 6e-8 per coordinate) outside the surface, and the tests
after it see its float32 position. Sequential (no threads): results do not depend on
scheduling. fastmath only allows FMA contraction (fewer roundings: the slacks still hold).
The kernel is compiled on first use (cached in __pycache__). Cost: see benchmarks/collisions.py.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from ecs_anim import App, Plugin, Stage, System, SystemSet
from ecs_anim.components.collider import Collider, ColliderSchema, Plane, Sphere, summary, to_json
from ecs_anim.components.particles import Particles
from ecs_anim.components.transform import Transform
from ecs_anim.systems.dynamics import CHUNK, DynamicsSystem, add_block_hook
from ecs_anim.systems.particles import INTEGRATION

MARGIN = 4e-6
"""Relative: a moved particle is put MARGIN * (1 + the collider's and its own coordinates'
size) outside the surface, so its float32 position (rounded by 2^-24 per coordinate) is never
inside."""

ROUND32 = 2.0 ** -18
"""Relative slack of the float32 sphere mark, times |x0 - c|^2 + |x1 - x0|^2 (``_mark``)."""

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
def _relative_bounce(vx, vy, vz, x, y, z, nx, ny, nz, restitution, friction, u, moving):
    """``_bounce`` of the velocity relative to the collider's surface at (x, y, z), which moves
    at U [x, 1] (``u``: the 12 entries of U, row-major, ``_field``); plain when not ``moving``."""
    if moving:
        ux = u[0] * x + u[1] * y + u[2] * z + u[3]
        uy = u[4] * x + u[5] * y + u[6] * z + u[7]
        uz = u[8] * x + u[9] * y + u[10] * z + u[11]
        bx, by, bz = _bounce(vx - ux, vy - uy, vz - uz, nx, ny, nz, restitution, friction)
        return bx + ux, by + uy, bz + uz
    return _bounce(vx, vy, vz, nx, ny, nz, restitution, friction)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _field(c):
    """The packed collider's velocity field U (``pack``) as 12 scalars, loaded before a loop."""
    return (c[6], c[7], c[8], c[9], c[10], c[11], c[12], c[13], c[14], c[15], c[16], c[17])


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _swept(px, py, pz, u, dt):
    """The path's start seen from where the collider is now: x0 moved with the collider over
    the step, x0 + dt U [x0, 1] (``u``: U's 12 entries, ``_field``)."""
    return (px + dt * (u[0] * px + u[1] * py + u[2] * pz + u[3]),
            py + dt * (u[4] * px + u[5] * py + u[6] * pz + u[7]),
            pz + dt * (u[8] * px + u[9] * py + u[10] * pz + u[11]))


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _moving(c) -> bool:
    """Whether the packed collider ``c`` moved over the last step (a non-zero velocity field)."""
    for k in range(6, 18):
        if c[k] != 0.0:
            return True
    return False


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _f32(x):
    return np.float64(np.float32(x))


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _mark(a, b, n, marks, mask, displaced) -> None:
    """mask[i] = 1 where row i of the flat (3n,) float32 x1 ``a`` and x0 ``b`` may hit a
    collider: one branch-free float32 pass per row of ``marks`` (``pack``), each testing one
    plane and one sphere together (x0 and x1 read once; flat indices let the compiler see the
    rows, float32 has twice the lanes of float64). With ``displaced`` ``b`` holds the displacement
    x1 - x0 instead and x0 is rebuilt as x1 - b (two more roundings, covered in ``_reach``).

    Plane (nx, ny, nz, reach, slack): x1.n < reach + slack (|x| + |y| + |z|). n and the offset are
    rounded to float32 (u = 2^-24 each), the dot product rounded three times (3 u sum |x_i|):
    ``pack`` raises the offset by 2^-20 of its size and slack = 2^-20 covers the rest, so no x1
    inside in exact arithmetic is left out.

    Sphere (cx, cy, cz, reach2, round32): the path's nearest point to the centre is x0 + s d,
    d = x1 - x0, s = clamp(-q.d / d.d, 0, 1), q = x0 - c; the test d.d |q + s d|^2 < reach d.d
    is made multiplied by d.d (no division, no branch). The centre is rounded to float32
    (covered in reach2, ``_reach``). Each of d, q, the three dot products and the three terms
    qq dd, 2 q.d t, t^2 (t = s dd <= dd) is rounded a few times, each rounding at most u of
    |q|^2 |d|^2, 2 |q| |d|^3, |d|^4: fewer than 32 roundings of at most u (|q| + |d|)^2 dd <=
    2 u (qq + dd) dd. So comparing with reach2 + round32 (qq + dd), round32 = 2^-18 = 64 u,
    never leaves out a path that meets the ball in exact arithmetic.

    A moving sphere (marks[k, 10] = 1) is tested on the path from x0 moved with it over the step
    (x0 + D [x0, 1], D its displacement field, float32 here, exact in the sphere pass): its
    reach is raised (``marks``) past the rounding of that start. A path it leaves out can only
    be one that does not end inside (x1 inside is always marked), so no particle ends inside.

    A pass with only one of the two gets an inert one (``pack``): it marks nothing."""
    mask[:n] = 0
    for k in range(marks.shape[0]):
        p = _pass(marks, k)
        swept = marks[k, 10] != 0.0  # its sphere moved: the path from x0 as seen from the sphere now
        if displaced:
            _mark_pass(a, b, n, p, mask, True, swept)
        else:
            _mark_pass(a, b, n, p, mask, False, swept)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _mark_pass(a, b, n, p, mask, displaced, swept) -> None:
    """One pass of ``_mark``; ``displaced`` (a constant where it is inlined): ``b`` holds the
    displacement x1 - x0, not x0; ``swept``: compiled both ways here, chosen per pass."""
    if swept:
        for i in range(n):
            mask[i] |= np.uint8(_near(a, b, i, p, displaced, True))
    else:
        for i in range(n):
            mask[i] |= np.uint8(_near(a, b, i, p, displaced, False))


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _pass(marks, k):
    """Mark pass k's parameters as float32 scalars, loaded once before the loop over rows:
    the plane, the sphere, and the sphere's displacement field over the step (``marks``)."""
    m = marks[k]
    f = np.float32
    return (f(m[0]), f(m[1]), f(m[2]), f(m[3]), f(m[4]), f(m[5]), f(m[6]), f(m[7]), f(m[8]), f(m[9]),
            f(m[11]), f(m[12]), f(m[13]), f(m[14]), f(m[15]), f(m[16]), f(m[17]), f(m[18]), f(m[19]),
            f(m[20]), f(m[21]), f(m[22]))


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _near(a, b, i, p, displaced, swept):
    """Row i of ``_mark``'s pass ``p``: x1 below the plane, or the path near the sphere; with
    ``displaced`` (constants where it is inlined) ``b`` holds x1 - x0; with ``swept`` the path
    starts at x0 + D [x0, 1]."""
    nx, ny, nz, reach, slack, cx, cy, cz, reach2, round32 = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9]
    ax, ay, az = a[3 * i], a[3 * i + 1], a[3 * i + 2]
    bx, by, bz = b[3 * i], b[3 * i + 1], b[3 * i + 2]
    if displaced:
        bx, by, bz = ax - bx, ay - by, az - bz
    if swept:
        bx, by, bz = (bx + (p[10] * bx + p[11] * by + p[12] * bz + p[13]),
                      by + (p[14] * bx + p[15] * by + p[16] * bz + p[17]),
                      bz + (p[18] * bx + p[19] * by + p[20] * bz + p[21]))
    below = ax * nx + ay * ny + az * nz < reach + slack * (abs(ax) + abs(ay) + abs(az))
    dx, dy, dz = ax - bx, ay - by, az - bz
    dd = dx * dx + dy * dy + dz * dz
    qx, qy, qz = bx - cx, by - cy, bz - cz
    qq = qx * qx + qy * qy + qz * qz
    r2 = reach2 + round32 * (qq + dd)
    qd = qx * dx + qy * dy + qz * dz
    t = -qd  # s d.d
    t = t if t > 0 else np.float32(0)
    t = t if t < dd else dd
    # d.d |q + s d|^2 = qq d.d + 2 s d.d q.d + (s d.d)^2; an empty path: qq alone
    return below | (qq * dd + (qd + qd) * t + t * t < r2 * dd) | (qq < r2)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _reach(sphere):
    """The squared radius the float32 pass tests, rounded up past the float32 centre's rounding
    (at most 2^-24 of each coordinate, counted twice), the rounding of a start rebuilt from the
    displacement (x1 - d: two roundings of at most 2^-24 of |c| + r near the ball) and the
    rounding of the square."""
    r = sphere[3] + 2.0 ** -21 * (abs(sphere[0]) + abs(sphere[1]) + abs(sphere[2]) + sphere[3])
    return r * r * (1.0 + 2.0 ** -20)


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _plane_rows(h, m, plane, first, moving) -> int:
    """One plane over the m gathered candidates ``h`` (float64 rows px py pz x y z vx vy vz
    moved), branch-free; returns the hits. ``first``: the path test (x1 inside: put on the
    plane at the crossing if x0 was outside, else pushed out from x1); otherwise the re-test
    after the spheres: push-out only, of the candidates a sphere moved (h[9] = 1). ``moving``
    (a constant where it is inlined): the path starts where x0 is seen from the plane now
    (``_swept``), and the bounce is relative to the plane's surface velocity."""
    nx, ny, nz, offset, restitution, friction = plane[0], plane[1], plane[2], plane[3], plane[4], plane[5]
    u, dt = _field(plane), plane[18]
    base = MARGIN * (1.0 + abs(offset))
    hits = 0
    for k in range(m):
        px, py, pz, x, y, z = h[0, k], h[1, k], h[2, k], h[3, k], h[4, k], h[5, k]
        if moving:
            px, py, pz = _swept(px, py, pz, u, dt)
        d1 = x * nx + y * ny + z * nz - offset
        hit = (d1 < 0.0) & (first | (h[9, k] != 0.0))
        d0 = px * nx + py * ny + pz * nz - offset
        cross = first & (d0 >= 0.0) & hit  # the path's point at distance 0, s = d0 / (d0 - d1)
        s = d0 / (d0 - d1 if cross else 1.0)
        x = px + s * (x - px) if cross else x
        y = py + s * (y - py) if cross else y
        z = pz + s * (z - pz) if cross else z
        depth = x * nx + y * ny + z * nz - offset - (base + MARGIN * max(abs(x), abs(y), abs(z)))
        vx, vy, vz = _relative_bounce(h[6, k], h[7, k], h[8, k], x, y, z, nx, ny, nz, restitution, friction, u, moving)
        # selects, not branches: every value is computed
        h[3, k] = _f32(x - depth * nx) if hit else h[3, k]
        h[4, k] = _f32(y - depth * ny) if hit else h[4, k]
        h[5, k] = _f32(z - depth * nz) if hit else h[5, k]
        h[6, k], h[7, k], h[8, k] = (vx, vy, vz) if hit else (h[6, k], h[7, k], h[8, k])
        hits += hit
    return hits


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _plane(h, m, plane, first) -> int:
    """``_plane_rows`` compiled twice: a still collider's loop has no surface-velocity code."""
    if _moving(plane):
        return _plane_rows(h, m, plane, first, True)
    return _plane_rows(h, m, plane, first, False)


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _sphere_rows(h, m, sphere, moving) -> int:
    """One sphere over the m gathered candidates (``_plane``), branch-free; returns the hits and
    sets h[9] = 1 on them. A path starting outside that meets the ball (the first root of
    |x0 + s (x1 - x0) - c| = r in [0, 1]) is put on the surface there; a particle ending inside
    without crossing is pushed out from x1; either leaves along the radius through that point.
    ``moving`` (a constant where it is inlined): the path starts where x0 is seen from the
    sphere now (``_swept``: a fast ball does not pass through what it meets), and the bounce is
    relative to the surface velocity."""
    cx, cy, cz, r, restitution, friction = sphere[0], sphere[1], sphere[2], sphere[3], sphere[4], sphere[5]
    u, dt = _field(sphere), sphere[18]
    out = r + MARGIN * (1.0 + max(abs(cx), abs(cy), abs(cz)) + r)
    r2 = r * r
    hits = 0
    for k in range(m):
        px, py, pz = h[0, k], h[1, k], h[2, k]
        if moving:
            px, py, pz = _swept(px, py, pz, u, dt)
        q0x, q0y, q0z = px - cx, py - cy, pz - cz
        sx, sy, sz = h[3, k] - px, h[4, k] - py, h[5, k] - pz
        q1x, q1y, q1z = q0x + sx, q0y + sy, q0z + sz
        c1 = q1x * q1x + q1y * q1y + q1z * q1z - r2
        c0 = q0x * q0x + q0y * q0y + q0z * q0z - r2
        a = sx * sx + sy * sy + sz * sz
        b = q0x * sx + q0y * sy + q0z * sz
        disc = b * b - a * c0  # first root of a s^2 + 2 b s + c0 = 0, for paths starting outside
        root = (-b - np.sqrt(disc if disc > 0.0 else 0.0)) / (a if a > 0.0 else 1.0)
        crossed = (c0 >= 0.0) & (a > 0.0) & (disc >= 0.0) & (root >= 0.0) & (root <= 1.0)
        hit = crossed | (c1 < 0.0)
        # the hit seen from the centre (or, for a particle found inside, its end point)
        rx = q0x + root * sx if crossed else q1x
        ry = q0y + root * sy if crossed else q1y
        rz = q0z + root * sz if crossed else q1z
        length = np.sqrt(rx * rx + ry * ry + rz * rz)
        centre = length == 0.0  # exactly at the centre: leave upwards
        inverse = 1.0 / (1.0 if centre else length)
        nx, ny, nz = (0.0 if centre else rx * inverse), (1.0 if centre else ry * inverse), (0.0 if centre else rz * inverse)
        vx, vy, vz = _relative_bounce(h[6, k], h[7, k], h[8, k], cx + nx * r, cy + ny * r, cz + nz * r,
                                      nx, ny, nz, restitution, friction, u, moving)
        # selects, not branches: every value is computed
        h[3, k] = _f32(cx + nx * out) if hit else h[3, k]
        h[4, k] = _f32(cy + ny * out) if hit else h[4, k]
        h[5, k] = _f32(cz + nz * out) if hit else h[5, k]
        h[6, k], h[7, k], h[8, k] = (vx, vy, vz) if hit else (h[6, k], h[7, k], h[8, k])
        h[9, k] = 1.0 if hit else h[9, k]
        hits += hit
    return hits


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _sphere(h, m, sphere) -> int:
    """``_sphere_rows`` compiled twice: a still collider's loop has no surface-velocity code."""
    if _moving(sphere):
        return _sphere_rows(h, m, sphere, True)
    return _sphere_rows(h, m, sphere, False)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _block(x1, v, x0, planes, spheres, marks, mask, index, h, displaced=False) -> int:
    """Resolve one block's paths x0 -> x1 ((n, 3) float32, n <= len(mask); x1 and v written in
    place): mark (``_mark``), compact the marked rows, gather them as float64 columns ``h``,
    run each collider over them (planes, spheres, planes again for those a sphere moved),
    write them back as float32 (a row no collider moved goes back unchanged, exactly)."""
    n = x1.shape[0]
    _mark(x1.reshape(3 * n), x0.reshape(3 * n), n, marks, mask, displaced)
    m = 0
    words = mask.view(np.uint64)
    for w in range((n + 7) // 8):  # 8 marks at a time: most words are 0
        if words[w]:
            for i in range(8 * w, min(8 * w + 8, n)):
                index[m] = i
                m += mask[i] != 0
    if m == 0:
        return 0
    for k in range(m):
        i = index[k]
        h[3, k], h[4, k], h[5, k] = x1[i, 0], x1[i, 1], x1[i, 2]
        if displaced:  # x1 - (x1 - x0), exact in float64: x0 up to the float32 rounding of x0 + v dt
            h[0, k], h[1, k], h[2, k] = h[3, k] - x0[i, 0], h[4, k] - x0[i, 1], h[5, k] - x0[i, 2]
        else:
            h[0, k], h[1, k], h[2, k] = x0[i, 0], x0[i, 1], x0[i, 2]
        h[6, k], h[7, k], h[8, k] = v[i, 0], v[i, 1], v[i, 2]
        h[9, k] = 0.0
    hits = 0
    for j in range(planes.shape[0]):
        hits += _plane(h, m, planes[j], True)
    for j in range(spheres.shape[0]):
        hits += _sphere(h, m, spheres[j])
    if spheres.shape[0]:
        for j in range(planes.shape[0]):
            hits += _plane(h, m, planes[j], False)
    for k in range(m):
        i = index[k]
        x1[i, 0], x1[i, 1], x1[i, 2] = h[3, k], h[4, k], h[5, k]
        v[i, 0], v[i, 1], v[i, 2] = h[6, k], h[7, k], h[8, k]
    return hits


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _collide(x1, v, x0, planes, spheres, marks, mask, index, h) -> int:
    """Resolve the paths x0 -> x1 ((n, 3) float32, rows of x1 and v written in place) against
    the packed colliders (``pack``), in blocks of len(mask) (scratch: mask (B,) uint8, a
    multiple of 8, index (B,) int64, h (10, B) float64); returns the number of hits (a particle
    hit by two colliders counts twice)."""
    n = x1.shape[0]
    block = mask.shape[0]
    hits = 0
    for s in range(0, n, block):
        e = min(s + block, n)
        hits += _block(x1[s:e], v[s:e], x0[s:e], planes, spheres, marks, mask, index, h)
    return hits


def warm_up() -> float:
    """Compile (or load from __pycache__) the kernel on a tiny input; returns seconds."""
    start = time.perf_counter()
    x = np.zeros((1, 3), dtype=np.float32)
    planes = np.array([[0.0, 1.0, 0.0, 1.0, 0.5, 0.0] + [0.0] * 13])
    spheres = np.array([[0.0, 0.0, 0.0, 2.0, 0.5, 0.0] + [0.0] * 13])
    _collide(x, x.copy(), x.copy(), planes, spheres, marks(planes, spheres), *scratch(8))
    return time.perf_counter() - start


def pack(colliders, dt: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's view of placed colliders, float64: planes (P, 19): unit normal, n.point,
    restitution, friction, then the surface's velocity field and the step ``dt``; spheres
    (S, 19): centre, radius, restitution, friction, the velocity field, dt; in order. The
    velocity field is the 3 x 4 matrix U (row-major) of Collider.world_motion: a surface point x
    moves at U [x, 1] m/s (all zero for a collider that did not move over the last step).
    Colliders of shapes without a kernel are left out (``ColliderShape.collide`` does those)."""
    rows = {kernel: [[*c.surface.pack(), c.restitution, c.friction, *c.motion().ravel(), dt]
                     for c in colliders if c.surface.kernel == kernel] for kernel in ("plane", "sphere")}
    return (np.array(rows["plane"], dtype=np.float64).reshape(-1, 19),
            np.array(rows["sphere"], dtype=np.float64).reshape(-1, 19))


def marks(planes: np.ndarray, spheres: np.ndarray) -> np.ndarray:
    """The mark passes (``_mark``), (max(P, S), 23) float64 (rounded to float32 there): plane k
    (normal, offset raised by 2^-20 of its size, slack 2^-20) and sphere k (centre, ``_reach``,
    ROUND32, then 1 and its displacement field D = dt U, 3 x 4 row-major, if it moved); the
    shorter list padded with inert entries (a plane whose inside is empty; a sphere of squared
    radius -1 without slack: nothing is nearer). A moving sphere's radius is raised by 2^-16 of
    (1 + |c|_1 + r + |D's translation|_1) (1 + |D's 3 x 3|_1), far past the float32 rounding of
    the moved start x0 + D [x0, 1] (a few 2^-24 of the same sizes)."""
    rows = np.zeros((max(len(planes), len(spheres)), 23))
    rows[:, 3], rows[:, 8] = -1e30, -1.0
    for k, (nx, ny, nz, offset) in enumerate(planes[:, :4]):
        rows[k, :5] = nx, ny, nz, offset + 2.0 ** -20 * abs(offset), 2.0 ** -20
    for k, sphere in enumerate(spheres):
        rows[k, 5:10] = *sphere[:3], _reach(sphere), ROUND32
        d = (sphere[6:18] * sphere[18]).reshape(3, 4)
        if d.any():
            extra = 2.0 ** -16 * (1.0 + np.abs(sphere[:3]).sum() + sphere[3] + np.abs(d[:, 3]).sum()) \
                * (1.0 + np.abs(d[:, :3]).sum())
            rows[k, 8] = (np.sqrt(rows[k, 8]) + extra) ** 2
            rows[k, 10], rows[k, 11:] = 1.0, d.ravel()
    return rows


def scratch(block: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's scratch for blocks of ``block`` rows: mask, index, gathered candidates."""
    return np.empty(block, dtype=np.uint8), np.empty(block, dtype=np.int64), np.empty((10, block))


def collide_others(colliders, x1: np.ndarray, v: np.ndarray, x0: np.ndarray) -> int:
    """The colliders whose shape has no compiled kernel, in order, on the paths x0 -> x1
    ((n, 3) float32; x1 and v written in place); returns their hits."""
    return sum(c.surface.collide(x1, v, x0, c.restitution, c.friction) for c in colliders)


class CollisionStep:
    """What the collision systems and the dynamics block hook share during one step.

    colliders : the placed Collider components (planes and spheres), this step
    packed    : id(pool) -> (planes (P, 19), spheres (S, 19), marks (K, 23)) float64, the
                kernel's view of the colliders that act on that pool (``pack``, ``marks``;
                pools that share their colliders share one); a pool absent has none
    others    : id(pool) -> the colliders acting on it whose shape has no kernel (their
                ``surface.collide`` runs after the kernel)
    fused     : True when CollisionSystem runs right after DynamicsSystem: the hook then
                resolves each block; False when another system runs between them (it must see
                the integrated, unresolved positions, and may move particles): the hook then
                only copies each block's start-of-step positions into ``previous`` and
                CollisionSystem makes the whole-pool pass
    hits      : hits the hook resolved this step
    done      : ids of the pools the hook saw this step (integrated by DynamicsSystem)
    previous  : id(pool) -> (N, 3) float32 start-of-step positions (fused = False only)
    scratch   : the kernel's scratch for CHUNK rows (``scratch``)
    """

    def __init__(self) -> None:
        self.colliders: list[Collider] = []
        self.packed: dict[int, tuple] = {}
        self.others: dict[int, list[Collider]] = {}
        self.fused = True
        self.hits = 0
        self.done: set[int] = set()
        self.previous: dict[int, np.ndarray] = {}
        self.scratch = scratch(CHUNK)

    def clear(self) -> None:
        self.colliders, self.packed, self.others, self.hits = [], {}, {}, 0
        self.done.clear()

    def wants(self, pool: Particles) -> bool:
        return pool.emitted and id(pool) in self.packed

    def block(self, pool: Particles, start: int, stop: int, moved: np.ndarray, dt: float, t: float) -> None:
        """The dynamics block hook (it takes the displacement ``moved`` = x1 - x0): rows
        [start, stop) resolved, or their x0 kept."""
        self.done.add(id(pool))
        if self.fused:
            x1, v = pool.position[start:stop], pool.velocity[start:stop]
            others = self.others.get(id(pool))
            x0 = x1 - moved if others else None
            self.hits += _block(x1, v, moved, *self.packed[id(pool)], *self.scratch, True)
            if others:
                self.hits += collide_others(others, x1, v, x0)
            return
        buffer = self.previous.get(id(pool))
        if buffer is None or buffer.shape != pool.position.shape:
            buffer = self.previous[id(pool)] = np.empty_like(pool.position)
        np.subtract(pool.position[start:stop], moved, out=buffer[start:stop])


class ColliderPlacement(System):
    """Places every Collider in world space from its entity's Transform.world, once per step.

    Stage DYNAMICS, before INTEGRATION (transforms are final after KEYFRAMING). Reads
    Collider, Transform.world and the schedule; writes the colliders' surfaces and the
    CollisionStep resource (which the dynamics block hook reads).
    """

    stage = Stage.DYNAMICS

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
        by_set: dict[tuple, tuple] = {}  # the colliders' indices -> their packing
        for entity, pool in self.query(Particles):
            acting = tuple(i for i, c in enumerate(step.colliders) if c.acts_on(entity))
            if acting and acting not in by_set:
                planes, spheres = pack([step.colliders[i] for i in acting], dt)
                by_set[acting] = planes, spheres, marks(planes, spheres)
            if acting:
                step.packed[id(pool)] = by_set[acting]
                others = [step.colliders[i] for i in acting if step.colliders[i].surface.kernel is None]
                if others:
                    step.others[id(pool)] = others
        kinds = [type(s) for s in self.app.systems]
        step.fused = (DynamicsSystem in kinds and CollisionSystem in kinds
                      and kinds.index(CollisionSystem) == kinds.index(DynamicsSystem) + 1)


class CollisionSystem(System):
    """Bounces every pool's particles off the Colliders that act on it (see the module docstring).

    Stage DYNAMICS, set COLLISION, after INTEGRATION. Reads the CollisionStep resource (placed colliders,
    the hook's hits, or the start-of-step positions it kept); writes Particles.position/velocity
    of the particles that hit in the pools the hook did not resolve. ``contacts`` counts the
    hits of the last step. A pool the hook did not see this step (time 0, every particle just
    born, no Emitter) has not moved: only its particles inside a collider are pushed out.
    """

    stage = Stage.DYNAMICS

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
                previous = pool.position  # not moved this step: push-out only
            elif step.fused:
                continue
            else:
                previous = step.previous[key]
            others = step.others.get(key)
            x0 = previous.copy() if others else None
            self.contacts += _collide(pool.position, pool.velocity, previous, *step.packed[key], *step.scratch)
            if others:
                self.contacts += collide_others(others, pool.position, pool.velocity, x0)


COLLISION = SystemSet("collision")
"""Stage DYNAMICS, after INTEGRATION: contacts resolved (CollisionSystem; with nothing between
it and DynamicsSystem the work runs inside DynamicsSystem's block hook). Positions are final
for the step after it."""


class CollisionPlugin(Plugin):
    """YAML ``collider:`` (components/collider.py); ColliderPlacement before DynamicsSystem, the
    collisions as its block hook ``collision``, CollisionSystem after it; inspect key ``collider``."""

    name = "collision"

    def build(self, app: App) -> None:
        app.register_collider_shape("plane", Plane)
        app.register_collider_shape("sphere", Sphere)
        app.add_component("collider", Collider, schema=ColliderSchema(app))
        step = app.insert_resource(CollisionStep())
        app.add_system(ColliderPlacement(), before=INTEGRATION)
        app.add_system(CollisionSystem(), in_set=COLLISION, after=INTEGRATION)
        add_block_hook(app, "collision", step.block, step.wants, displacement=True)
        app.add_inspector(Collider, "collider", to_json, summary)
