"""The compiled top-k skinning loop (numba): each vertex blends its k bone matrices and writes
its skinned position and normal, in one pass, straight into the (V, 3) arrays the renderer uploads.

The arithmetic is that of ``skinning.blend_top_k_numpy`` in the same order and in float32 with
no fast-math (so no fused multiply-adds or reassociation): both give bit-identical results,
and every vertex is independent, so any thread count gives the same bits too. One
specialization (float32 tables, int32 bone indices, C-contiguous), compiled on first use and
cached in ``__pycache__`` after (``numba_cache.ensure_cache_dir``).

The coefficient table's columns (``skinning.bone_coefficients``): 3j + i is K[i, j] for the
x, y, z and translation columns j of each bone's 3x4, then (when the bones are not rigid) the
three columns of its normal matrix.
"""

from __future__ import annotations

import numpy as np

from ecs_anim.numba_cache import ensure_cache_dir

ensure_cache_dir()  # before numba decorates a cache=True kernel: it refuses without a writable place

import numba  # noqa: E402 - after the cache place is settled

POINT_COLUMNS = 12  #: K's upper 3x4 by columns: x (0-2), y (3-5), z (6-8), translation (9-11)
NORMAL_COLUMNS = slice(12, 21)  #: a general normal matrix's columns, when the table has 21
TINY_LENGTH = np.float32(1e-30)  #: a normal shorter than this is divided by it instead (no NaN from 0 / 0)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def blend_top_k(coefficients, bones, weights, rest, rest_normals, positions, normals):
    """Write P = sum_j w_j K_j P0 and N = normalise(sum_j w_j N_j N0) of every vertex.

    coefficients : (B, 12) or (B, 21) float32, a row per bone (12: rigid, the normals use the
                   blended rotation)
    bones        : (V, k) int32 bone rows;  weights : (V, k) float32, their weights
    rest, rest_normals : (V, 3) float32;  positions, normals : (V, 3) float32, written
    """
    rigid = coefficients.shape[1] == POINT_COLUMNS
    for v in range(bones.shape[0]):
        w = weights[v, 0]
        b = bones[v, 0]
        a0, a1, a2, a3, a4, a5 = w * coefficients[b, 0], w * coefficients[b, 1], w * coefficients[b, 2], w * coefficients[b, 3], w * coefficients[b, 4], w * coefficients[b, 5]
        a6, a7, a8, a9, a10, a11 = w * coefficients[b, 6], w * coefficients[b, 7], w * coefficients[b, 8], w * coefficients[b, 9], w * coefficients[b, 10], w * coefficients[b, 11]
        n0 = n1 = n2 = n3 = n4 = n5 = n6 = n7 = n8 = np.float32(0.0)
        if not rigid:
            n0, n1, n2, n3, n4 = w * coefficients[b, 12], w * coefficients[b, 13], w * coefficients[b, 14], w * coefficients[b, 15], w * coefficients[b, 16]
            n5, n6, n7, n8 = w * coefficients[b, 17], w * coefficients[b, 18], w * coefficients[b, 19], w * coefficients[b, 20]
        for j in range(1, bones.shape[1]):
            w = weights[v, j]
            b = bones[v, j]
            a0 += w * coefficients[b, 0]
            a1 += w * coefficients[b, 1]
            a2 += w * coefficients[b, 2]
            a3 += w * coefficients[b, 3]
            a4 += w * coefficients[b, 4]
            a5 += w * coefficients[b, 5]
            a6 += w * coefficients[b, 6]
            a7 += w * coefficients[b, 7]
            a8 += w * coefficients[b, 8]
            a9 += w * coefficients[b, 9]
            a10 += w * coefficients[b, 10]
            a11 += w * coefficients[b, 11]
            if not rigid:
                n0 += w * coefficients[b, 12]
                n1 += w * coefficients[b, 13]
                n2 += w * coefficients[b, 14]
                n3 += w * coefficients[b, 15]
                n4 += w * coefficients[b, 16]
                n5 += w * coefficients[b, 17]
                n6 += w * coefficients[b, 18]
                n7 += w * coefficients[b, 19]
                n8 += w * coefficients[b, 20]
        if rigid:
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
