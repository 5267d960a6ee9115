"""The compiled top-k skinning loop (numba): each vertex blends its k bone matrices and writes
its skinned position and normal, in one pass, straight into the (V, 3) arrays the renderer uploads.

All in float32, each multiply-add fused (one rounding instead of two: the only fast-math flag,
``contract``; no reassociation) and each influence's row packed into vector instructions (LLVM's
SLP vectorizer, ``_compile_with_slp``): the two changes that put it under Warp's kernel
(benchmarks/README.md, skinning). It agrees with the dense ``skinning.blend`` to a few float32
ulps. One thread does every vertex in order, so runs and thread counts give the same bits
(a prange over vertices ran slower on 2 shared cores and doubled the compile).

One specialization (``SIGNATURE``), compiled when this module is first imported (about 1.3 s;
SkinningSystem imports it for the first skin of COMPILED_FROM vertices), cached in
``__pycache__`` after (``numba_cache.ensure_cache_dir``).

The coefficient table's columns (``skinning.bone_coefficients``): 3j + i is K[i, j] for the
x, y, z and translation columns j of each bone's 3x4, then (when the bones are not rigid) the
three columns of its normal matrix.
"""

from __future__ import annotations

import numpy as np

from ecs_anim.systems.numba_cache import ensure_cache_dir

ensure_cache_dir()  # before numba decorates a cache=True kernel: it refuses without a writable place

import numba  # noqa: E402 - after the cache place is settled

POINT_COLUMNS = 12  #: K's upper 3x4 by columns: x (0-2), y (3-5), z (6-8), translation (9-11)
NORMAL_COLUMNS = 12  #: 12-20: a general normal matrix's columns, when the table has 21
TINY_LENGTH = np.float32(1e-30)  #: a normal shorter than this is divided by it instead (no NaN from 0 / 0)


def _blend_top_k(coefficients, bones, weights, rest, rest_normals, positions, normals):
    """Write P = sum_j w_j K_j P0 and N = normalise(sum_j w_j N_j N0) of every vertex.

    coefficients : (B, 12) or (B, 21) float32, a row per bone (12: rigid, the normals use the
                   blended rotation)
    bones        : (V, k) int32 bone rows;  weights : (V, k) float32, their weights
    rest, rest_normals : (V, 3) float32;  positions, normals : (V, 3) float32, written
    """
    c, m = coefficients, NORMAL_COLUMNS
    rigid = c.shape[1] == POINT_COLUMNS
    for v in range(bones.shape[0]):
        w, b = weights[v, 0], bones[v, 0]
        a0, a1, a2, a3, a4, a5 = w * c[b, 0], w * c[b, 1], w * c[b, 2], w * c[b, 3], w * c[b, 4], w * c[b, 5]
        a6, a7, a8, a9, a10, a11 = w * c[b, 6], w * c[b, 7], w * c[b, 8], w * c[b, 9], w * c[b, 10], w * c[b, 11]
        n0 = n1 = n2 = n3 = n4 = n5 = n6 = n7 = n8 = np.float32(0.0)
        if not rigid:
            n0, n1, n2, n3, n4 = w * c[b, m], w * c[b, m + 1], w * c[b, m + 2], w * c[b, m + 3], w * c[b, m + 4]
            n5, n6, n7, n8 = w * c[b, m + 5], w * c[b, m + 6], w * c[b, m + 7], w * c[b, m + 8]
        for j in range(1, bones.shape[1]):  # in column order: bone order
            w, b = weights[v, j], bones[v, j]
            a0, a1, a2 = a0 + w * c[b, 0], a1 + w * c[b, 1], a2 + w * c[b, 2]  # K's x column
            a3, a4, a5 = a3 + w * c[b, 3], a4 + w * c[b, 4], a5 + w * c[b, 5]  # y
            a6, a7, a8 = a6 + w * c[b, 6], a7 + w * c[b, 7], a8 + w * c[b, 8]  # z
            a9, a10, a11 = a9 + w * c[b, 9], a10 + w * c[b, 10], a11 + w * c[b, 11]  # translation
            if not rigid:  # the normal matrix's columns
                n0, n1, n2 = n0 + w * c[b, m], n1 + w * c[b, m + 1], n2 + w * c[b, m + 2]
                n3, n4, n5 = n3 + w * c[b, m + 3], n4 + w * c[b, m + 4], n5 + w * c[b, m + 5]
                n6, n7, n8 = n6 + w * c[b, m + 6], n7 + w * c[b, m + 7], n8 + w * c[b, m + 8]
        if rigid:  # the normals use the blended rotation
            n0, n1, n2, n3, n4, n5, n6, n7, n8 = a0, a1, a2, a3, a4, a5, a6, a7, a8
        x, y, z = rest[v, 0], rest[v, 1], rest[v, 2]
        positions[v, 0] = a0 * x + a3 * y + a6 * z + a9
        positions[v, 1] = a1 * x + a4 * y + a7 * z + a10
        positions[v, 2] = a2 * x + a5 * y + a8 * z + a11
        x, y, z = rest_normals[v, 0], rest_normals[v, 1], rest_normals[v, 2]
        nx = n0 * x + n3 * y + n6 * z
        ny = n1 * x + n4 * y + n7 * z
        nz = n2 * x + n5 * y + n8 * z
        length = np.sqrt(nx * nx + ny * ny + nz * nz)
        if length < TINY_LENGTH:
            length = TINY_LENGTH
        normals[v, 0] = nx / length
        normals[v, 1] = ny / length
        normals[v, 2] = nz / length


SIGNATURE = "void(f4[:, ::1], i4[:, ::1], f4[:, ::1], f4[:, ::1], f4[:, ::1], f4[:, ::1], f4[:, ::1])"
"""The one specialization: C-contiguous float32 tables and int32 bones."""


def _compile_with_slp(function):
    """``function`` compiled now (or loaded from the cache) with LLVM's SLP vectorizer on, which
    numba leaves off by default: it packs each influence's 12 multiply-adds into vector
    instructions (about 0.75x Warp's kernel instead of 0.9x). The switch is numba's own
    (NUMBA_SLP_VECTORIZE), set only while this one kernel compiles, so no other kernel changes."""
    previous = numba.config.SLP_VECTORIZE
    numba.config.SLP_VECTORIZE = 1
    try:
        return numba.njit(SIGNATURE, cache=True, nogil=True, error_model="numpy", fastmath={"contract"})(function)
    finally:
        numba.config.SLP_VECTORIZE = previous


blend_top_k = _compile_with_slp(_blend_top_k)
