"""The compiled collision kernels (numba): find and resolve, in one pass over a block of
particles, the paths x0 -> x1 that meet the packed plane and sphere colliders. The systems
that call them are in collision.py; why each rounding slack is enough is in docs/collisions.md.

Calling contract (the systems use it; so can a fused particle step, per block or per pool)::

    planes, spheres = pack(colliders, dt)        # (P, ROW), (S, ROW) float64
    args = prepare(planes, spheres)              # (planes or None, spheres or None, moving or None, marks)
    mask, index, h = scratch(block)
    hits = resolve_paths(x1, v, None, moved, *args, mask, index, h)  # moved = x1 - x0, the displacement
    hits = resolve_paths(x1, v, x0, None, *args, mask, index, h)     # or x0 itself

x1, v and x0 or moved: (n, 3) float32, C-contiguous, any n (done in blocks of len(mask));
x1 and v are written in place. Only the code of the shapes present, and of moving colliders
when one moved, is compiled, once each (docs/collisions.md, what is compiled): a few seconds
cold. ``resolve_block(x1, v, x0, planes, spheres, marks, mask, index, h, displaced=False)``, the
earlier contract (one block, ``pack``'s arrays as they are, ``marks``), still works, with the
same results, but compiles every path on its first call.

The layouts below name every column the kernels read: a packed collider row (``pack``), a mark
pass (``marks``) and the gathered candidates of a block.
"""

from __future__ import annotations

import time

import numpy as np

from ecs_anim.systems.numba_cache import ensure_cache_dir

ensure_cache_dir()  # before numba decorates a cache=True kernel: it refuses without a writable place

import numba  # noqa: E402 - after the cache place is settled

# ---- the packed collider row (planes (P, ROW), spheres (S, ROW)) ----------------------------
NX, NY, NZ = 0, 1, 2  #: plane: unit normal; sphere: centre (CX, CY, CZ)
CX, CY, CZ = 0, 1, 2
OFFSET = 3  #: plane: n . point (metres)
RADIUS = 3  #: sphere: radius (metres)
RESTITUTION = 4
FRICTION = 5
FIELD = 6  #: FIELD .. FIELD + 11: the surface's velocity field U (3 x 4, row-major, 1/s and m/s)
DT = 18  #: the step, seconds
ROW = 19

# ---- a mark pass (``marks``): (max(P, S), MARK_ROW), one plane and one sphere tested together --
MARK_NORMAL = 0  #: 0, 1, 2: the plane's normal
MARK_REACH = 3  #: the plane's offset, raised past its rounding
MARK_SLACK = 4  #: times |x| + |y| + |z|: the dot product's rounding
MARK_CENTER = 5  #: 5, 6, 7: the sphere's centre
MARK_REACH2 = 8  #: the squared radius the float32 test uses (``_reach``)
MARK_ROUND = 9  #: ROUND32
MARK_MOVING = 10  #: 1 when the sphere moved: its path starts at x0 + D [x0, 1]
MARK_FIELD = 11  #: 11 .. 22: D = dt U, the sphere's displacement field over the step
MARK_ROW = 23

# ---- the gathered candidates (``resolve_block``'s h, (CANDIDATE_ROWS, B) float64) ----------------------
H_X0 = 0  #: 0, 1, 2: the path's start
H_X1 = 3  #: 3, 4, 5: its end (written back)
H_V = 6  #: 6, 7, 8: velocity (written back)
H_MOVED = 9  #: 1 once a sphere moved the candidate
CANDIDATE_ROWS = 10

MARGIN = 4e-6
"""Relative: a moved particle is put MARGIN * (1 + the collider's and its own coordinates'
size) outside the surface, so its float32 position (rounded by 2^-24 per coordinate) is never
inside."""

FAR = 2.0 ** -16
"""Relative: ``_spheres`` skips a row whose path's box is farther from the centre than r plus
FAR times the sizes (1 + |c| + r + the path's largest coordinate), far past the float64
rounding of its test (docs/collisions.md)."""

LARGE = 2.0 ** 100
"""Metres: a path with a coordinate past this is never skipped (no square of a size overflows)."""

ROUND32 = 2.0 ** -18
"""Relative slack of the float32 sphere mark, times |x0 - c|^2 + |x1 - x0|^2 (``_mark``)."""

@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _bounce(vx, vy, vz, nx, ny, nz, restitution, friction):
    """The velocity after a contact with unit normal n: the normal part times -restitution if
    it points inwards (kept otherwise), the tangential part times (1 - friction)."""
    vn = vx * nx + vy * ny + vz * nz
    keep = 1.0 - friction
    out = -restitution * vn if vn < 0.0 else vn
    return ((vx - vn * nx) * keep + out * nx, (vy - vn * ny) * keep + out * ny, (vz - vn * nz) * keep + out * nz)


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _relative_bounce(vx, vy, vz, x, y, z, nx, ny, nz, restitution, friction, u):
    """``_bounce`` of the velocity relative to the collider's surface at (x, y, z), which moves
    at U [x, 1] (``u``: the 12 entries of U, row-major, ``_field``)."""
    ux = u[0] * x + u[1] * y + u[2] * z + u[3]
    uy = u[4] * x + u[5] * y + u[6] * z + u[7]
    uz = u[8] * x + u[9] * y + u[10] * z + u[11]
    bx, by, bz = _bounce(vx - ux, vy - uy, vz - uz, nx, ny, nz, restitution, friction)
    return bx + ux, by + uy, bz + uz


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _field(c):
    """The packed collider's velocity field U (``pack``) as 12 scalars, loaded before a loop."""
    f = FIELD
    return (c[f], c[f + 1], c[f + 2], c[f + 3], c[f + 4], c[f + 5], c[f + 6], c[f + 7], c[f + 8], c[f + 9],
            c[f + 10], c[f + 11])


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _swept(px, py, pz, u, dt):
    """The path's start seen from where the collider is now: x0 moved with the collider over
    the step, x0 + dt U [x0, 1] (``u``: U's 12 entries, ``_field``)."""
    return (px + dt * (u[0] * px + u[1] * py + u[2] * pz + u[3]),
            py + dt * (u[4] * px + u[5] * py + u[6] * pz + u[7]),
            pz + dt * (u[8] * px + u[9] * py + u[10] * pz + u[11]))


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _moving(c) -> bool:
    """Whether the packed collider ``c`` moved over the last step (a non-zero velocity field)."""
    for k in range(FIELD, FIELD + 12):
        if c[k] != 0.0:
            return True
    return False


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _f32(x):
    return np.float64(np.float32(x))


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
def _near(a, b, i, p, displaced, planes, spheres, swept):
    """Row i of mark pass ``p`` (``_pass``): x1 below the plane, or the path near the sphere, of
    the flat (3n,) float32 x1 ``a`` and x0 ``b`` (with ``displaced``: x1 - x0). The flags are
    None or not, constants in the kernel this is inlined into: ``planes`` / ``spheres`` None
    (the scene has none) leave that test out, ``swept`` starts the path at x0 + D [x0, 1]."""
    nx, ny, nz, reach, slack, cx, cy, cz, reach2, round32 = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9]
    ax, ay, az = a[3 * i], a[3 * i + 1], a[3 * i + 2]
    near = False
    if planes is not None:
        near = ax * nx + ay * ny + az * nz < reach + slack * (abs(ax) + abs(ay) + abs(az))
    if spheres is not None:
        bx, by, bz = b[3 * i], b[3 * i + 1], b[3 * i + 2]
        if displaced is not None:
            bx, by, bz = ax - bx, ay - by, az - bz
        if swept is not None:
            bx, by, bz = (bx + (p[10] * bx + p[11] * by + p[12] * bz + p[13]),
                          by + (p[14] * bx + p[15] * by + p[16] * bz + p[17]),
                          bz + (p[18] * bx + p[19] * by + p[20] * bz + p[21]))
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
        near = near | (qq * dd + (qd + qd) * t + t * t < r2 * dd) | (qq < r2)
    return near


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _gather(x1, v, b, displaced, planes, spheres, moving, marks, mask, index, h) -> int:
    """Mark the rows of one block ((n, 3) float32 x1, v and b: x0, or with ``displaced`` x1 - x0;
    n <= len(mask)) that may hit a collider, compact them into ``index`` and gather them as
    float64 columns ``h``; returns their count. The mark: one branch-free float32 pass per row
    of ``marks``, each testing one plane and one sphere together (x0 and x1 read once; flat
    indices let the compiler see the rows, float32 has twice the lanes of float64); with
    ``displaced`` x0 is rebuilt as x1 - b (two more roundings, covered in ``_reach``). The
    rounding slacks that make it conservative (no path that meets a collider in exact arithmetic
    is left out) are worked out in docs/collisions.md. Compiled once per set of arguments that
    are None (``resolve_paths``); a pass of a moving sphere (``moving`` not None) is swept."""
    n = x1.shape[0]
    a, c = x1.reshape(3 * n), b.reshape(3 * n)
    mask[:n] = 0
    for k in range(marks.shape[0]):
        p = _pass(marks, k)
        if moving is not None and marks[k, MARK_MOVING] != 0.0:  # the path from x0 as seen from the sphere now
            for i in range(n):
                mask[i] |= np.uint8(_near(a, c, i, p, displaced, planes, spheres, True))
        else:
            for i in range(n):
                mask[i] |= np.uint8(_near(a, c, i, p, displaced, planes, spheres, None))
    m = np.int64(0)  # not the literal 0: the kernels m is passed to compile once, for int64
    words = mask.view(np.uint64)
    for w in range((n + 7) // 8):  # 8 marks at a time: most words are 0
        if words[w]:
            for i in range(8 * w, min(8 * w + 8, n)):
                index[m] = i
                m += mask[i] != 0
    for k in range(m):
        i = index[k]
        h[H_X1, k], h[H_X1 + 1, k], h[H_X1 + 2, k] = x1[i, 0], x1[i, 1], x1[i, 2]
        if displaced is not None:  # x1 - (x1 - x0), exact in float64: x0 up to the float32 rounding of x0 + v dt
            h[H_X0, k], h[H_X0 + 1, k], h[H_X0 + 2, k] = h[H_X1, k] - b[i, 0], h[H_X1 + 1, k] - b[i, 1], h[H_X1 + 2, k] - b[i, 2]
        else:
            h[H_X0, k], h[H_X0 + 1, k], h[H_X0 + 2, k] = b[i, 0], b[i, 1], b[i, 2]
        h[H_V, k], h[H_V + 1, k], h[H_V + 2, k] = v[i, 0], v[i, 1], v[i, 2]
        h[H_MOVED, k] = 0.0
    return m


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _planes(h, m, planes, first, moving) -> int:
    """Each plane in turn over the m gathered candidates ``h`` (float64 rows px py pz x y z vx
    vy vz moved), branch-free; returns the hits. ``first``: the path test (x1 inside: put on the
    plane at the crossing if x0 was outside, else pushed out from x1); otherwise the re-test
    after the spheres: push-out only, of the candidates a sphere moved (h[9] = 1). A plane that
    moved (only looked for when ``moving`` is not None: else that code is not compiled) tests
    the path from where x0 is seen from the plane now (``_swept``), and bounces relative to its
    surface velocity."""
    hits = 0
    for j in range(planes.shape[0]):
        plane = planes[j]
        nx, ny, nz, offset = plane[NX], plane[NY], plane[NZ], plane[OFFSET]
        restitution, friction = plane[RESTITUTION], plane[FRICTION]
        u, dt = _field(plane), plane[DT]
        base = MARGIN * (1.0 + abs(offset))
        shifted = moving is not None and _moving(plane)
        for k in range(m):
            px, py, pz, x, y, z = h[0, k], h[1, k], h[2, k], h[3, k], h[4, k], h[5, k]
            if shifted:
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
            if shifted:
                vx, vy, vz = _relative_bounce(h[6, k], h[7, k], h[8, k], x, y, z, nx, ny, nz, restitution, friction, u)
            else:
                vx, vy, vz = _bounce(h[6, k], h[7, k], h[8, k], nx, ny, nz, restitution, friction)
            # selects, not branches: every value is computed
            h[3, k] = _f32(x - depth * nx) if hit else h[3, k]
            h[4, k] = _f32(y - depth * ny) if hit else h[4, k]
            h[5, k] = _f32(z - depth * nz) if hit else h[5, k]
            h[6, k], h[7, k], h[8, k] = (vx, vy, vz) if hit else (h[6, k], h[7, k], h[8, k])
            hits += hit
    return hits


@numba.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _spheres(h, m, spheres, moving) -> int:
    """Each sphere in turn over the m gathered candidates (``_planes``), branch-free; returns
    the hits and sets h[9] = 1 on them. A path starting outside that meets the ball (the first
    root of |x0 + s (x1 - x0) - c| = r in [0, 1]) is put on the surface there; a particle ending
    inside without crossing is pushed out from x1; either leaves along the radius through that
    point. A sphere that moved (as in ``_planes``) tests the path from where x0 is seen from it
    now (``_swept``: a fast ball does not pass through what it meets), and bounces relative to
    its surface velocity."""
    hits = 0
    for j in range(spheres.shape[0]):
        sphere = spheres[j]
        cx, cy, cz, r = sphere[CX], sphere[CY], sphere[CZ], sphere[RADIUS]
        restitution, friction = sphere[RESTITUTION], sphere[FRICTION]
        u, dt = _field(sphere), sphere[DT]
        out = r + MARGIN * (1.0 + max(abs(cx), abs(cy), abs(cz)) + r)
        r2 = r * r
        shifted = moving is not None and _moving(sphere)
        size = 1.0 + max(abs(cx), abs(cy), abs(cz)) + r
        for k in range(m):
            px, py, pz = h[0, k], h[1, k], h[2, k]
            if shifted:
                px, py, pz = _swept(px, py, pz, u, dt)
            # far: the path's box farther from the centre than r + FAR of the sizes (docs/collisions.md):
            # the test below would find no hit, and a row without a hit is left as it is
            x, y, z = h[3, k], h[4, k], h[5, k]
            gx = max(min(px, x) - cx, cx - max(px, x), 0.0)
            gy = max(min(py, y) - cy, cy - max(py, y), 0.0)
            gz = max(min(pz, z) - cz, cz - max(pz, z), 0.0)
            span = size + max(abs(px), abs(py), abs(pz), abs(x), abs(y), abs(z))
            reach = r + FAR * span
            if (gx * gx + gy * gy + gz * gz > reach * reach) & (span < LARGE):
                continue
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
            if shifted:
                vx, vy, vz = _relative_bounce(h[6, k], h[7, k], h[8, k], cx + nx * r, cy + ny * r, cz + nz * r,
                                              nx, ny, nz, restitution, friction, u)
            else:
                vx, vy, vz = _bounce(h[6, k], h[7, k], h[8, k], nx, ny, nz, restitution, friction)
            # selects, not branches: every value is computed
            h[3, k] = _f32(cx + nx * out) if hit else h[3, k]
            h[4, k] = _f32(cy + ny * out) if hit else h[4, k]
            h[5, k] = _f32(cz + nz * out) if hit else h[5, k]
            h[6, k], h[7, k], h[8, k] = (vx, vy, vz) if hit else (h[6, k], h[7, k], h[8, k])
            h[9, k] = 1.0 if hit else h[9, k]
            hits += hit
    return hits


@numba.njit(cache=True, nogil=True, error_model="numpy")
def resolve_paths(x1, v, x0, moved, planes, spheres, moving, marks, mask, index, h) -> int:
    """Resolve the paths x0 -> x1 ((n, 3) float32; x1 and v written in place) against the
    kernel's colliders (``prepare``), in blocks of len(mask) (scratch: ``scratch``); returns
    the hits (a particle hit by two colliders counts twice). Exactly one of ``x0`` and ``moved``
    (the displacement x1 - x0: x0 is rebuilt as x1 - moved, exact in float64) is None.

    Per block: mark and gather the rows that may hit (``_gather``), run each collider over them
    (planes, spheres, planes again for those a sphere moved), write them back as float32 (a row
    no collider moved goes back unchanged, exactly). Each argument that is None (``x0`` or
    ``moved``, ``planes``, ``spheres``, ``moving``) leaves its code out of what is compiled, so
    a scene compiles only the kernels of its shapes, once each (module docstring)."""
    n, block, hits = x1.shape[0], mask.shape[0], 0
    for s in range(0, n, block):
        e = min(s + block, n)
        if x0 is not None:
            m = _gather(x1[s:e], v[s:e], x0[s:e], None, planes, spheres, moving, marks, mask, index, h)
        if moved is not None:
            m = _gather(x1[s:e], v[s:e], moved[s:e], True, planes, spheres, moving, marks, mask, index, h)
        if m == 0:
            continue
        # np.bool_, not the literals True and False: _planes compiles once for both passes
        if planes is not None:
            hits += _planes(h, m, planes, np.bool_(True), moving)
        if spheres is not None:
            moved_by = _spheres(h, m, spheres, moving)
            hits += moved_by
            if planes is not None and moved_by:  # no sphere hit: every h[H_MOVED] is 0, the re-test changes nothing
                hits += _planes(h, m, planes, np.bool_(False), moving)
        for k in range(m):
            i = s + index[k]
            x1[i, 0], x1[i, 1], x1[i, 2] = h[H_X1, k], h[H_X1 + 1, k], h[H_X1 + 2, k]
            v[i, 0], v[i, 1], v[i, 2] = h[H_V, k], h[H_V + 1, k], h[H_V + 2, k]
    return hits


@numba.njit(cache=True, nogil=True, error_model="numpy")
def resolve_block(x1, v, x0, planes, spheres, marks, mask, index, h, displaced=False) -> int:
    """``resolve_paths`` with every path compiled (x0 or the displacement, planes and spheres,
    still and moving): the earlier contract, for callers that pass ``pack``'s arrays as they
    are (planes or spheres may have no rows) and one block (n <= len(mask)). The first call
    compiles all of it (tens of seconds cold); ``prepare`` + ``resolve_paths`` only what a
    scene uses."""
    if displaced:
        return resolve_paths(x1, v, None, x0, planes, spheres, True, marks, mask, index, h)
    return resolve_paths(x1, v, x0, None, planes, spheres, True, marks, mask, index, h)


def warm_up() -> float:
    """Compile (or load from numba's cache) the kernels of still planes and spheres on a tiny
    input, the path a dynamics block takes (``resolve_paths`` with the displacement); returns
    seconds."""
    start = time.perf_counter()
    x = np.zeros((1, 3), dtype=np.float32)
    planes = np.array([[0.0, 1.0, 0.0, 1.0, 0.5, 0.0] + [0.0] * 13])
    spheres = np.array([[0.0, 0.0, 0.0, 2.0, 0.5, 0.0] + [0.0] * 13])
    resolve_paths(x, x.copy(), None, x.copy(), *prepare(planes, spheres), *scratch(8))
    return time.perf_counter() - start


def _reach(sphere: np.ndarray) -> float:
    """The squared radius the float32 pass tests, rounded up past the float32 centre's rounding
    (at most 2^-24 of each coordinate, counted twice), the rounding of a start rebuilt from the
    displacement (x1 - d: two roundings of at most 2^-24 of |c| + r near the ball) and the
    rounding of the square."""
    r = sphere[RADIUS] + 2.0 ** -21 * (abs(sphere[CX]) + abs(sphere[CY]) + abs(sphere[CZ]) + sphere[RADIUS])
    return r * r * (1.0 + 2.0 ** -20)


def pack(colliders, dt: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's view of placed colliders, float64: planes (P, 19): unit normal, n.point,
    restitution, friction, then the surface's velocity field and the step ``dt``; spheres
    (S, 19): centre, radius, restitution, friction, the velocity field, dt; in order. The
    velocity field is the 3 x 4 matrix U (row-major) of Collider.world_motion: a surface point x
    moves at U [x, 1] m/s (all zero for a collider that did not move over the last step).
    Colliders of shapes without a kernel are left out (``ColliderShape.collide`` does those)."""
    rows = {kernel: [[*c.surface.pack(), c.restitution, c.friction, *c.motion().ravel(), dt]
                     for c in colliders if c.surface.kernel == kernel] for kernel in ("plane", "sphere")}
    return (np.array(rows["plane"], dtype=np.float64).reshape(-1, ROW),
            np.array(rows["sphere"], dtype=np.float64).reshape(-1, ROW))


def marks(planes: np.ndarray, spheres: np.ndarray) -> np.ndarray:
    """The mark passes (``_mark``), (max(P, S), 23) float64 (rounded to float32 there): plane k
    (normal, offset raised by 2^-20 of its size, slack 2^-20) and sphere k (centre, ``_reach``,
    ROUND32, then 1 and its displacement field D = dt U, 3 x 4 row-major, if it moved); the
    shorter list padded with inert entries (a plane whose inside is empty; a sphere of squared
    radius -1 without slack: nothing is nearer). A moving sphere's radius is raised by 2^-16 of
    (1 + |c|_1 + r + |D's translation|_1) (1 + |D's 3 x 3|_1), far past the float32 rounding of
    the moved start x0 + D [x0, 1] (a few 2^-24 of the same sizes)."""
    rows = np.zeros((max(len(planes), len(spheres)), MARK_ROW))
    rows[:, MARK_REACH], rows[:, MARK_REACH2] = -1e30, -1.0
    for k, (nx, ny, nz, offset) in enumerate(planes[:, :OFFSET + 1]):
        rows[k, :MARK_SLACK + 1] = nx, ny, nz, offset + 2.0 ** -20 * abs(offset), 2.0 ** -20
    for k, sphere in enumerate(spheres):
        rows[k, MARK_CENTER:MARK_ROUND + 1] = *sphere[:RADIUS], _reach(sphere), ROUND32
        d = (sphere[FIELD:FIELD + 12] * sphere[DT]).reshape(3, 4)
        if d.any():
            extra = 2.0 ** -16 * (1.0 + np.abs(sphere[:RADIUS]).sum() + sphere[RADIUS] + np.abs(d[:, 3]).sum()) \
                * (1.0 + np.abs(d[:, :3]).sum())
            rows[k, MARK_REACH2] = (np.sqrt(rows[k, MARK_REACH2]) + extra) ** 2
            rows[k, MARK_MOVING], rows[k, MARK_FIELD:] = 1.0, d.ravel()
    return rows


def scratch(block: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's scratch for blocks of ``block`` rows (a multiple of 8): mask, index, gathered candidates."""
    return np.empty(block, dtype=np.uint8), np.empty(block, dtype=np.int64), np.empty((CANDIDATE_ROWS, block))


def prepare(planes: np.ndarray, spheres: np.ndarray) -> tuple:
    """``resolve_paths``' view of packed colliders (``pack``): (planes, spheres, moving, marks),
    planes None when there are none (their code is not compiled), spheres likewise, moving None
    when no collider moved over the step (the moving-surface code is not compiled), else True."""
    moving = bool(planes[:, FIELD:FIELD + 12].any() or spheres[:, FIELD:FIELD + 12].any())
    return (planes if len(planes) else None, spheres if len(spheres) else None, True if moving else None,
            marks(planes, spheres))
