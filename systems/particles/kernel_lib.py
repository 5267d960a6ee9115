"""The compiled side of the particle rules' vocabulary (numba): the counter-based draws of
components/draws.py one particle at a time, and ``turn_cos_sin`` for a scalar, so a rule that
calls ``draws.turn_cos_sin`` runs the same arithmetic in numpy and in the fused kernel.

Imported only by the generated fused kernels (systems/particles/codegen.py): a scene whose pools
step on the numpy path never imports numba for its particles.
"""

from __future__ import annotations

import numpy as np

from ecs_anim.components import draws
from ecs_anim.components.draws import COLUMNS, COS, GAMMA, MIX1, MIX2, SIN
from ecs_anim.components.particles import select
from ecs_anim.systems.particles import contact
from ecs_anim.systems.numba_cache import ensure_cache_dir

ensure_cache_dir()  # before numba decorates a cache=True kernel: it refuses without a writable place

import numba  # noqa: E402 - after the cache place is settled
from numba.extending import overload  # noqa: E402

FLAGS = dict(nogil=True, error_model="numpy", boundscheck=False)
"""The flags of every particle kernel: no GIL (lanes step on threads), numpy's float errors."""

_GAMMA, _MIX1, _MIX2 = np.uint64(GAMMA), np.uint64(MIX1), np.uint64(MIX2)
ROW = np.uint64(COLUMNS * GAMMA & (1 << 64) - 1)
"""The counter's step from particle i to i + 1 (mod 2^64)."""

_S0, _S1, _S2, _S3, _S4, _S5, _S6 = SIN
_C0, _C1, _C2, _C3, _C4, _C5, _C6, _C7 = COS


@numba.njit(cache=True, **FLAGS)
def counter(key, i, column):
    """key + (i COLUMNS + column + 1) GAMMA: the counter of draw ``column`` of particle ``i``."""
    return key + (np.uint64(i) * np.uint64(COLUMNS) + np.uint64(column + 1)) * _GAMMA


@numba.njit(cache=True, **FLAGS)
def mix(z):
    """SplitMix64's finaliser (components/draws.mix)."""
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True, **FLAGS)
def uniform32(key, i, column):
    """components/draws.uniform32 of one particle."""
    return np.float32(mix(counter(key, i, column)) >> np.uint64(40)) * np.float32(2.0**-24)


@numba.njit(cache=True, **FLAGS)
def uniform64(key, i, column):
    """components/draws.uniform64 of one particle."""
    return np.float64(mix(counter(key, i, column)) >> np.uint64(11)) * 2.0**-53


@numba.njit(cache=True, **FLAGS)
def raw32(key, i, column):
    """components/draws.raw32 of one particle, as a float64 (exact: an int64 to float64
    conversion below 2^32, cheaper than the unsigned one)."""
    return np.float64(np.int64(mix(counter(key, i, column)) >> np.uint64(32)))


@overload(select)
def _select(condition, a, b):
    """components/particles.select on one particle: a branch-free select of two scalars (or tuples)."""
    def impl(condition, a, b):
        return a if condition else b
    return impl


@overload(contact.bounce)
def _bounce(v, normal, restitution, friction):
    """contact.bounce, which contact.relative_bounce calls, compiled on one particle."""
    return contact.bounce


def generated(here: str, name: str):
    """The generated module ``name`` beside the generated module at ``here`` (codegen.load wrote
    it first), imported once: a fused pass calls the collision pass of its shapes from there."""
    import importlib.util
    import os
    import sys

    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.spec_from_file_location(name, os.path.join(os.path.dirname(here), name + ".py"))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        sys.modules[name] = module
    return module


DRAW = {draws.F32: "uniform32", draws.F64: "uniform64", draws.U32: "raw32"}
"""A draw stream's precision -> the function of this module that draws it."""


def _turn_cos_sin_scalar(u):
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


@overload(draws.turn_cos_sin, jit_options=FLAGS)
def _overload_turn_cos_sin(u):
    if isinstance(u, numba.types.Float):
        return _turn_cos_sin_scalar
    return None
