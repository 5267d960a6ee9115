"""Counter-based random draws: every particle's numbers come from (stream, step time, index, column).

A pool's draws are not a sequence consumed in order but a function of where they are used:

    u(stream, time, i, j) = splitmix64(step_key(stream, time) + (i * COLUMNS + j + 1) * GAMMA)

with ``stream`` the emitter's 64-bit key (scene seed and entity name, ``stream_key``), ``time``
the clock time of the step (float64; its bits key the step), ``i`` the particle's index in the
pool and ``j`` the draw column. A rule names its draw streams (``EmitterShape.draws``,
``ParticleSystem.draws``: name -> F32, F64 or U32) and receives each by that name; the columns
are given out by ``columns``: an emitter shape's streams are columns 0, 1, ... in the order it
names them, the particle systems' streams DEATH, DEATH - 1, ... in the order the systems were
registered (the death rule, registered first, draws ``death`` from column DEATH). So the same scene gives the same numbers whatever the block
size, the thread count or the order in which particles are visited, and the fused step
(systems/particles/codegen.py and kernel_lib.py, compiled) and the numpy path (here) draw the same numbers bit
for bit. The state is the clock: a snapshot that restores the clock restores the draws. Two
evaluations at the same time (the t = 0 evaluation after a prewarm's last step) draw alike.

SplitMix64 (Steele, Lea, Flood 2014) of consecutive counters passes BigCrush; keys of different
steps are themselves SplitMix64 outputs, so two steps' counter ranges (COLUMNS * N apart at
most) overlap with a chance of about steps^2 N COLUMNS / 2^64.

Conversions, identical in numpy and in the kernels:
- ``uniform32``: float32 k / 2^24 with k the top 24 bits (exact: every value is a float32);
- ``uniform64``: float64 k / 2^53 with k the top 53 bits;
- ``raw32``: the top 32 bits (the death rule compares k * scale in float64, as before).
- ``turn_cos_sin(u)``: cos and sin of 2 pi u for u in [0, 1), by quadrant and a polynomial in
  float64 (+ and * only, so numpy and the compiled kernel give the same bits; |error| < 1e-12),
  rounded to float32. A library cos/sin is not used: numpy's SIMD float32 cos and libm's differ
  in the last bit.
"""

from __future__ import annotations

import math as _math
import zlib as _zlib

import numpy as _np

GAMMA = 0x9E3779B97F4A7C15
"""SplitMix64's increment (the golden ratio times 2^64)."""

MIX1, MIX2 = 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
"""SplitMix64's two multipliers."""

COLUMNS = 64
"""Draw columns per particle per step: births use 0 .. DEATH - 1, the death rule DEATH."""

DEATH = COLUMNS - 1
"""The column of the death rule's u (the first particle system's first stream)."""

F32, F64, U32 = "float32", "float64", "uint32"
"""A draw stream's precision: ``uniform32``, ``uniform64``, or ``raw32`` (handed to the rule as a
float64 integer in [0, 2^32))."""

PRECISIONS = (F32, F64, U32)


def columns(names, first: int = 0, step: int = 1) -> dict[str, int]:
    """The columns of the streams ``names``, in order from ``first`` by ``step`` (an emitter shape's
    from 0 up, the particle systems' from DEATH down); a name twice is an error."""
    out: dict[str, int] = {}
    for k, name in enumerate(names):
        if name in out:
            raise ValueError(f"draw stream {name!r} is named twice")
        out[name] = first + step * k
    return out


def draw(key: int, index: _np.ndarray, column: int, precision: str) -> _np.ndarray:
    """The stream of ``precision`` at ``column`` for the particles ``index``, as a rule receives it
    (U32: the top 32 bits as float64, exact)."""
    if precision == F32:
        return uniform32(key, index, column)
    if precision == F64:
        return uniform64(key, index, column)
    return raw32(key, index, column).astype(_np.float64)

_U64 = _np.uint64
_MASK = (1 << 64) - 1
_HALF_PI = _math.pi / 2

# Taylor coefficients on [0, pi / 4]: sin to x^13, cos to x^14 (remainders below 1e-13)
SIN = tuple((-1) ** k / _math.factorial(2 * k + 1) for k in range(7))
COS = tuple((-1) ** k / _math.factorial(2 * k) for k in range(8))


def mix(z: int) -> int:
    """SplitMix64's finaliser of one Python int (mod 2^64)."""
    z &= _MASK
    z = ((z ^ (z >> 30)) * MIX1) & _MASK
    z = ((z ^ (z >> 27)) * MIX2) & _MASK
    return z ^ (z >> 31)


def stream_key(seed: int, name: str) -> int:
    """The 64-bit key of the stream ``name`` of a scene with ``seed`` (an emitter: "emitter:" + its name)."""
    return mix(mix(int(seed) * GAMMA + 1) + _zlib.crc32(name.encode()) * GAMMA)


def step_key(stream: int, time: float) -> int:
    """The key of one step of ``stream``: its clock time's float64 bits, mixed with the stream."""
    bits = int(_np.float64(time).view(_np.uint64))
    return mix(stream + mix(bits + GAMMA))


def _mixed(key: int, index: _np.ndarray, column: int) -> _np.ndarray:
    """splitmix64(key + (index * COLUMNS + column + 1) * GAMMA) for an int array ``index``, uint64."""
    z = index.astype(_U64) * _U64(COLUMNS * GAMMA & _MASK)
    z += _U64((key + (column + 1) * GAMMA) & _MASK)
    z ^= z >> _U64(30)
    z *= _U64(MIX1)
    z ^= z >> _U64(27)
    z *= _U64(MIX2)
    z ^= z >> _U64(31)
    return z


def uniform32(key: int, index: _np.ndarray, column: int) -> _np.ndarray:
    """float32 uniforms in [0, 1) (multiples of 2^-24) of column ``column`` for the particles ``index``."""
    u = (_mixed(key, index, column) >> _U64(40)).astype(_np.float32)
    u *= _np.float32(2.0**-24)
    return u


def uniform64(key: int, index: _np.ndarray, column: int) -> _np.ndarray:
    """float64 uniforms in [0, 1) (multiples of 2^-53)."""
    return (_mixed(key, index, column) >> _U64(11)).astype(_np.float64) * 2.0**-53


def raw32(key: int, index: _np.ndarray, column: int) -> _np.ndarray:
    """The top 32 bits, uint32."""
    return (_mixed(key, index, column) >> _U64(32)).astype(_np.uint32)


def turn_cos_sin(u: _np.ndarray) -> tuple[_np.ndarray, _np.ndarray]:
    """(cos 2 pi u, sin 2 pi u) as float32 for float32 u in [0, 1) (see the module docstring)."""
    q = u.astype(_np.float64) * 8.0  # eighths of a turn
    octant = _np.floor(q)
    f = q - octant  # [0, 1) of the octant
    odd = (octant.astype(_np.int64) & 1) == 1
    a = _np.where(odd, 1.0 - f, f) * (_HALF_PI / 2)  # [0, pi/4]: the angle to the nearest axis
    s, c = _sin_poly(a), _cos_poly(a)
    quarter = octant.astype(_np.int64) >> 1  # quadrant 0..3
    swap = odd  # odd octants: the nearer axis is the quadrant's end, cos and sin trade places
    c0, s0 = _np.where(swap, s, c), _np.where(swap, c, s)
    cos = _np.select([quarter == 0, quarter == 1, quarter == 2], [c0, -s0, -c0], s0)
    sin = _np.select([quarter == 0, quarter == 1, quarter == 2], [s0, c0, -s0], -c0)
    return cos.astype(_np.float32), sin.astype(_np.float32)


def _sin_poly(a):
    a2 = a * a
    p = SIN[6]
    for k in range(5, -1, -1):
        p = p * a2 + SIN[k]
    return p * a


def _cos_poly(a):
    a2 = a * a
    p = COS[7]
    for k in range(6, -1, -1):
        p = p * a2 + COS[k]
    return p


class Draws:
    """The draws of one step's newborns, handed to an emitter shape's ``source`` in place of a
    generator: ``random`` and ``uniform`` take the next columns (a (k, c) request takes c of
    them), so a source reads like one written for ``numpy.random.Generator``, and particle i
    gets the same numbers whichever others are born with it. Other Generator methods come from
    a generator seeded with the step key (deterministic, but they depend on how many are born).

    key   : the step key (``step_key``)
    index : (k,) int64, the pool indices of the newborns, in order
    """

    def __init__(self, key: int, index: _np.ndarray):
        self.key, self.index, self.column = key, _np.asarray(index, dtype=_np.int64), 0
        self._generator = None

    def _columns(self, size) -> tuple[int, tuple]:
        shape = (len(self.index),) if size is None else ((size,) if _np.isscalar(size) else tuple(size))
        if shape[0] != len(self.index):
            raise ValueError(f"draws come per newborn: the first dimension must be {len(self.index)}, got {shape}")
        width = int(_np.prod(shape[1:], dtype=_np.int64))
        if self.column + width > DEATH:
            raise ValueError(f"a birth may take at most {DEATH} draws per particle; this one asks for "
                             f"{self.column + width}")
        first, self.column = self.column, self.column + width
        return first, shape

    def random(self, size=None, dtype=_np.float64) -> _np.ndarray:
        """Uniform in [0, 1), shape ``size`` = k or (k, ...): float32 (24 bits) or float64 (53 bits)."""
        first, shape = self._columns(size)
        draw = uniform32 if _np.dtype(dtype) == _np.float32 else uniform64
        width = int(_np.prod(shape[1:], dtype=_np.int64))
        if width == 1 and len(shape) == 1:
            return draw(self.key, self.index, first)
        out = _np.stack([draw(self.key, self.index, first + j) for j in range(width)], axis=1)
        return out.reshape(shape)

    def uniform(self, low=0.0, high=1.0, size=None) -> _np.ndarray:
        """float64 uniform in [low, high), shape ``size`` (k or (k, ...))."""
        return low + (_np.asarray(high) - low) * self.random(size)

    def __getattr__(self, name):
        if self._generator is None:
            self._generator = _np.random.default_rng(_np.random.SeedSequence([self.key, len(self.index)]))
        return getattr(self._generator, name)
