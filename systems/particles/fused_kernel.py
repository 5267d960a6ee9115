"""The compiled fused particle step (numba): emission of the dead, forces, Euler and aging in one
pass over a range of a pool. The Python side (which pools, the parameters, the threads) is
systems/particles/fused_step.py; the draws are components/draws.py's, with the same arithmetic.

The layout below names every entry of the step's parameter row ``p`` (float64; the float32
entries hold float32 values, so reading them back is exact).
"""

from __future__ import annotations

import numpy as np

from ecs_anim.components import draws
from ecs_anim.components.draws import COLUMNS, COS, DEATH, GAMMA, MIX1, MIX2, SIN
from ecs_anim.systems.numba_cache import cached, ensure_cache_dir

ensure_cache_dir()  # before numba decorates a cache=True kernel: it refuses without a writable place


# ---- the parameter row ``p`` (PARAMS float64) --------------------------------------------------
SOURCE = 0  #: 0, 1, 2: the birth position, world space (float32 values)
SPEED_MIN = 3  #: float32(speed_min)
SPEED_SPAN = 4  #: float32(speed_max - speed_min)
COLOR = 5  #: 5, 6, 7: float32 colour at birth
VARIATION = 8  #: 8, 9, 10: float32 colour variation
KICK = 11  #: 11, 12, 13: float32 uniform forces times dt / m (m/s)
DT = 14  #: float32 step (s)
DRAG = 15  #: float32 -k of the linear drag (kg/s), 0 without
SCALE = 16  #: float32 dt / m
TIME = 17  #: float64 clock time at the end of the step (births, ages)
NEXT_TIME = 18  #: float64 the next step's time (the death rule's age)
AGE_FLOOR = 19  #: float64 age_min - AGE_TOLERANCE
DEATH_SCALE = 20  #: float64 the u32 scale of the death rule (0: age_min == age_max)
MODE = 21  #: 0 no force, 1 uniform only (v += kick), 2 drag (v += (f dt / m + kick), f = 0 + v (-k))
SEMI_IMPLICIT = 22  #: 1: v first, then x with the new v
ALL_BORN = 23  #: 1 at the pool's first evaluation: every particle is born
INTEGRATE = 24  #: 1 when dt > 0
SHAPE = 25  #: the source: POINT or BOX
# the box source's entries (systems/particles/box_source.py), float64 values
BOX_CENTER = 26  #: 26, 27, 28: the box's centre, entity space (emitter.position)
BOX_SIZE = 29  #: 29, 30, 31: its extent along the entity's axes
BOX_WORLD = 32  #: 32 .. 43: the entity's world matrix, rows 0 to 2 of 4 entries
BOX_VELOCITY = 44  #: 44, 45, 46: the newborns' mean velocity, world space
BOX_SPEED_MIN = 47  #: speed_min of the spread
BOX_SPEED_SPAN = 48  #: speed_max - speed_min
BOX_COLOR = 49  #: 49, 50, 51: colour at birth
BOX_VARIATION = 52  #: 52, 53, 54: colour variation
PARAMS = 55

POINT, BOX = 0, 1
"""The sources with a compiled form: systems/emission.point_source, systems/box_source.box_source."""

_GAMMA, _MIX1, _MIX2 = np.uint64(GAMMA), np.uint64(MIX1), np.uint64(MIX2)

_S0, _S1, _S2, _S3, _S4, _S5, _S6 = SIN
_C0, _C1, _C2, _C3, _C4, _C5, _C6, _C7 = COS

_FLAGS = dict(nogil=True, error_model="numpy", boundscheck=False)


def _kernel(**extra):
    """A cached kernel of this file; its cache also follows components/draws.py, whose
    constants it compiles in (``numba_cache.cached``)."""
    return cached(draws, **_FLAGS, **extra)


_ROW = np.uint64(COLUMNS * GAMMA & (1 << 64) - 1)  # the counter's step from particle i to i + 1


@_kernel(inline="always")
def _counter(key, i, column):
    """key + (i COLUMNS + column + 1) GAMMA: the counter of draw ``column`` of particle ``i``;
    the next particle's is this plus _ROW (mod 2^64)."""
    return key + (np.uint64(i) * np.uint64(COLUMNS) + np.uint64(column + 1)) * _GAMMA


@_kernel(inline="always")
def _mix(z):
    """SplitMix64's finaliser (components/draws.mix)."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@_kernel(inline="always")
def _draw(key, i, column):
    """splitmix64(key + (i COLUMNS + column + 1) GAMMA) (components/draws.py)."""
    return _mix(_counter(key, i, column))


@_kernel(inline="always")
def _dies(z, b, next_time, age_floor, death_scale):
    """The death rule of a particle born at ``b`` with death counter ``z`` (aging.age_and_mark):
    its top 32 bits as u (an int64 to float64 conversion, exact below 2^32 and cheaper than
    the unsigned one), compared with the age at the next step."""
    u = np.float64(np.int64(_mix(z) >> np.uint64(32))) * death_scale
    return (next_time - b) - age_floor > u


@_kernel(inline="always")
def _uniform32(key, i, column):
    return np.float32(_draw(key, i, column) >> np.uint64(40)) * np.float32(2.0**-24)


@_kernel(inline="always")
def _uniform64(key, i, column):
    return np.float64(_draw(key, i, column) >> np.uint64(11)) * 2.0**-53


@_kernel(inline="always")
def _turn_cos_sin(u):
    """(cos 2 pi u, sin 2 pi u), float32, as components/draws.turn_cos_sin computes them."""
    q = np.float64(u) * 8.0
    octant = np.floor(q)
    f = q - octant
    o = np.int64(octant)
    odd = (o & 1) == 1
    a = ((1.0 - f) if odd else f) * (np.pi / 2 / 2)
    a2 = a * a
    s = ((((((_S6 * a2 + _S5) * a2 + _S4) * a2 + _S3) * a2 + _S2) * a2 + _S1) * a2 + _S0) * a
    c = (((((((_C7 * a2 + _C6) * a2 + _C5) * a2 + _C4) * a2 + _C3) * a2 + _C2) * a2 + _C1) * a2 + _C0)
    c0, s0 = (s, c) if odd else (c, s)
    quarter = o >> 1
    if quarter == 0:
        return np.float32(c0), np.float32(s0)
    if quarter == 1:
        return np.float32(-s0), np.float32(c0)
    if quarter == 2:
        return np.float32(-c0), np.float32(-s0)
    return np.float32(s0), np.float32(-c0)


@_kernel()
def fused_block(start, stop, x, v, c, age, birth, dying, born, p, key, moved, first) -> int:
    """One block [start, stop) of the step; writes this step's newborns' indices from
    ``born[first]`` on and returns how many. ``x``, ``v``, ``c``: the pool's (N, 3) float32
    position, velocity and colour seen flat, (3N,): numba indexes a flat array several times
    faster than rows of a 2-d one. ``moved`` (3 (stop - start),) float32, or empty: each
    particle's displacement x1 - x0 (0 for a newborn), for the collision pass.

    Four loops over the block, which stays in cache, each without a per-particle branch so
    the compiler can vectorise them: the newborns listed (the dying flags read 8 at a time when
    the block starts at a multiple of 8),
    everyone integrated, the newborns' birth state written over theirs, every age and death
    drawn. A particle's numbers are those of the one-particle-at-a-time rule."""
    f32 = np.float32
    everyone, integrate = p[ALL_BORN] != 0.0, p[INTEGRATE] != 0.0
    k = first
    if everyone:
        for i in range(start, stop):
            born[k] = i
            k += 1
    elif (start & 7) == 0:  # 8 flags at a time: most words are 0
        words = dying[start:start + ((stop - start) >> 3 << 3)].view(np.uint64)
        for w in range(words.shape[0]):
            if words[w]:
                for i in range(start + 8 * w, start + 8 * w + 8):
                    born[k] = i
                    k += dying[i]
        for i in range(start + 8 * words.shape[0], stop):
            born[k] = i
            k += dying[i]
    else:
        for i in range(start, stop):
            born[k] = i
            k += dying[i]
    n = stop - start
    xs, vs, cs = x[3 * start:3 * stop], v[3 * start:3 * stop], c[3 * start:3 * stop]  # views from 0: see step_range
    ages, births, flags = age[start:stop], birth[start:stop], dying[start:stop]
    if integrate:  # ages and death draws in the same loop: one pass less (-30% at 1M)
        _integrate(n, xs, vs, moved, p, ages, births, flags, _counter(key, start, DEATH))
    time, next_time, age_floor, death_scale = p[TIME], p[NEXT_TIME], p[AGE_FLOOR], p[DEATH_SCALE]
    zero = f32(0.0)
    keep_moved = moved.shape[0] > 0
    if p[SHAPE] == BOX:
        _box_births(start, born[first:k], xs, vs, cs, p, key)
    else:
        _point_births(start, born[first:k], xs, vs, cs, p, key)
    for q in range(first, k):  # the newborns' birth, and their age and death drawn again from it
        i = born[q] - start
        births[i] = time
        if integrate:
            ages[i] = time - time
            flags[i] = _dies(_counter(key, start + i, DEATH), time, next_time, age_floor, death_scale)
        if keep_moved:
            moved[3 * i] = moved[3 * i + 1] = moved[3 * i + 2] = zero
    if keep_moved and not integrate:
        moved[:] = zero
    if not integrate:
        z = _counter(key, start, DEATH)
        for i in range(n):
            b = births[i]
            ages[i] = time - b
            flags[i] = _dies(z, b, next_time, age_floor, death_scale)
            z += _ROW
    return k - first


@_kernel(inline="always")
def _point_births(start, born, xs, vs, cs, p, key):
    """The point source's birth state of the newborns ``born`` (pool indices) written into the
    block's flat views: speed, direction (z, azimuth), colour, as systems/emission.point_source."""
    f32 = np.float32
    sx, sy, sz = f32(p[SOURCE]), f32(p[SOURCE + 1]), f32(p[SOURCE + 2])
    speed_min, speed_span = f32(p[SPEED_MIN]), f32(p[SPEED_SPAN])
    cr, cg, cb = f32(p[COLOR]), f32(p[COLOR + 1]), f32(p[COLOR + 2])
    vr, vg, vb = f32(p[VARIATION]), f32(p[VARIATION + 1]), f32(p[VARIATION + 2])
    zero, one, two = f32(0.0), f32(1.0), f32(2.0)
    for q in range(born.shape[0]):
        i = born[q]
        j = 3 * (i - start)
        speed = _uniform32(key, i, 0) * speed_span + speed_min
        z = _uniform32(key, i, 1) * two - one
        cos, sin = _turn_cos_sin(_uniform32(key, i, 2))
        r = np.sqrt(max(zero, one - z * z)) * speed
        vs[j], vs[j + 1], vs[j + 2] = r * cos, r * sin, z * speed
        xs[j], xs[j + 1], xs[j + 2] = sx, sy, sz
        cs[j] = _uniform32(key, i, 3) * vr + cr
        cs[j + 1] = _uniform32(key, i, 4) * vg + cg
        cs[j + 2] = _uniform32(key, i, 5) * vb + cb


@_kernel(inline="always")
def _box_births(start, born, xs, vs, cs, p, key):
    """The box source's birth state, as systems/box_source.box_source computes it (float64, in
    its order, rounded to float32): position in the box through the world matrix, the mean
    velocity plus a direction times a speed, colour."""
    f32 = np.float32
    one, two, zero = f32(1.0), f32(2.0), f32(0.0)
    w = p[BOX_WORLD:BOX_WORLD + 12]
    for q in range(born.shape[0]):
        i = born[q]
        j = 3 * (i - start)
        lx = (_uniform64(key, i, 0) - 0.5) * p[BOX_SIZE] + p[BOX_CENTER]
        ly = (_uniform64(key, i, 1) - 0.5) * p[BOX_SIZE + 1] + p[BOX_CENTER + 1]
        lz = (_uniform64(key, i, 2) - 0.5) * p[BOX_SIZE + 2] + p[BOX_CENTER + 2]
        for row in range(3):
            xs[j + row] = f32(lx * w[4 * row] + ly * w[4 * row + 1] + lz * w[4 * row + 2] + w[4 * row + 3])
        z = _uniform32(key, i, 3) * two - one
        cos, sin = _turn_cos_sin(_uniform32(key, i, 4))
        r = np.sqrt(max(zero, one - z * z))
        speed = p[BOX_SPEED_MIN] + p[BOX_SPEED_SPAN] * _uniform64(key, i, 5)
        vs[j] = f32(np.float64(r * cos) * speed + p[BOX_VELOCITY])
        vs[j + 1] = f32(np.float64(r * sin) * speed + p[BOX_VELOCITY + 1])
        vs[j + 2] = f32(np.float64(z) * speed + p[BOX_VELOCITY + 2])
        for channel in range(3):
            u = _uniform64(key, i, 6 + channel)
            cs[j + channel] = f32(p[BOX_COLOR + channel] + u * p[BOX_VARIATION + channel])


@_kernel()
def _integrate(n, x, v, moved, p, ages, births, flags, z) -> None:
    """Euler over the n particles of a block (``x``, ``v``: its flat views; newborns too: their
    state is written after), with every age and death drawn from the birth times as they were
    (``z``: the block's first death counter; the newborns' are drawn again after), one loop per
    force mode and integrator; ``moved`` gets v dt when it is not empty. The sums are the block
    path's: force = 0 + v (-k), v += force dt / m + kick."""
    f32 = np.float32
    kx, ky, kz = f32(p[KICK]), f32(p[KICK + 1]), f32(p[KICK + 2])
    dt, drag, scale = f32(p[DT]), f32(p[DRAG]), f32(p[SCALE])
    mode, semi = int(p[MODE]), p[SEMI_IMPLICIT] != 0.0
    aging = (p[TIME], p[NEXT_TIME], p[AGE_FLOOR], p[DEATH_SCALE])
    zero = f32(0.0)
    if mode == 0:
        kx = ky = kz = zero
    keep = moved.shape[0] > 0
    if mode == 2:
        if semi:
            _euler(n, x, v, moved, kx, ky, kz, dt, drag, scale, True, True, keep, ages, births, flags, z, aging)
        else:
            _euler(n, x, v, moved, kx, ky, kz, dt, drag, scale, True, False, keep, ages, births, flags, z, aging)
    elif semi:
        _euler(n, x, v, moved, kx, ky, kz, dt, drag, scale, False, True, keep, ages, births, flags, z, aging)
    else:
        _euler(n, x, v, moved, kx, ky, kz, dt, drag, scale, False, False, keep, ages, births, flags, z, aging)


@_kernel(inline="always")
def _euler(n, x, v, moved, kx, ky, kz, dt, drag, scale, dragged, semi, keep, ages, births, flags, z, aging):
    """The Euler loop, with the age and the death draw of each particle (``aging``: time,
    next time, age floor, death scale; the counter ``z`` steps by _ROW, an add in place of a
    multiply); ``dragged``, ``semi`` and ``keep`` are constants where it is inlined, so each of
    its forms is a loop without branches (a kick of 0 adds 0: exact, as the block path leaves
    v alone, except that -0 becomes +0)."""
    zero = np.float32(0.0)
    time, next_time, age_floor, death_scale = aging
    for i in range(n):
        b = births[i]
        ages[i] = time - b
        flags[i] = _dies(z, b, next_time, age_floor, death_scale)
        z += _ROW
        j = 3 * i
        ux, uy, uz = v[j], v[j + 1], v[j + 2]
        if dragged:
            ax, ay, az = (zero + ux * drag) * scale + kx, (zero + uy * drag) * scale + ky, (zero + uz * drag) * scale + kz
        else:
            ax, ay, az = kx, ky, kz
        if semi:
            ux, uy, uz = ux + ax, uy + ay, uz + az
        dx, dy, dz = ux * dt, uy * dt, uz * dt
        x[j] += dx
        x[j + 1] += dy
        x[j + 2] += dz
        if semi:
            v[j], v[j + 1], v[j + 2] = ux, uy, uz
        else:
            v[j], v[j + 1], v[j + 2] = ux + ax, uy + ay, uz + az
        if keep:
            moved[j], moved[j + 1], moved[j + 2] = dx, dy, dz


@_kernel()
def step_range(start, stop, block, x, v, c, age, birth, dying, born, p, key) -> int:
    """The step over rows [start, stop) in blocks of ``block``, no collisions (x, v, c flat, as
    ``fused_block`` takes them); returns the newborns, whose indices it wrote to
    born[start:start + returned]."""
    moved = np.zeros(0, dtype=np.float32)
    k = 0
    for s in range(start, stop, block):
        k += fused_block(s, min(s + block, stop), x, v, c, age, birth, dying, born, p, key, moved, start + k)
    return k
