"""Skinning: automatic weights once at load, then linear blend skinning of points and normals."""

from __future__ import annotations

import numpy as np

from ecs_anim import Stage, System
from ecs_anim.components.bone import Bone
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import Transform
from ecs_anim.systems.bones import BoneSystem


def capsule_distance(local_points: np.ndarray, size) -> np.ndarray:
    """Distance in metres from points in a bone's box space (V, 3) to the bone's axis segment.

    DESIGN §4: d = sqrt(sx^2 x^2 + sz^2 z^2 + sy^2 e^2) with e = y - clamp(y, 0, 1): the
    radial distance where 0 <= y <= 1, and to the nearer end below 0 or above 1.
    """
    p = np.asarray(local_points, dtype=np.float64)
    sx, sy, sz = (float(v) for v in size)
    e = p[..., 1] - np.clip(p[..., 1], 0.0, 1.0)
    return np.sqrt((sx * p[..., 0]) ** 2 + (sz * p[..., 2]) ** 2 + (sy * e) ** 2)


def automatic_weights(rest_positions: np.ndarray, pose_inverses: np.ndarray, sizes: np.ndarray,
                      max_distance: float) -> np.ndarray:
    """Weights (V, B) float32 of DESIGN §4: w_b = max_distance - d_b where d_b < max_distance,
    else 0, rows normalised; a vertex beyond reach of every bone goes wholly to the nearest.

    rest_positions : (V, 3) in skin space at time 0
    pose_inverses  : (B, 4, 4) inverse bone box matrices at time 0, in skin space
    sizes          : (B, 3) bone sizes
    """
    p = np.asarray(rest_positions, dtype=np.float64)
    count = len(pose_inverses)
    distances = np.empty((len(p), count))
    for b in range(count):  # one vectorised pass per bone (load time only)
        m = pose_inverses[b]
        distances[:, b] = capsule_distance(p @ m[:3, :3].T + m[:3, 3], sizes[b])
    weights = np.where(distances < max_distance, max_distance - distances, 0.0)
    sums = weights.sum(axis=1)
    unreached = sums <= 0.0
    if np.any(unreached):
        weights[unreached, np.argmin(distances[unreached], axis=1)] = 1.0
        sums[unreached] = 1.0
    return (weights / sums[:, None]).astype(np.float32)


def keep_largest(weights: np.ndarray, k: int) -> np.ndarray:
    """Keep the ``k`` largest weights of each row (ties: the lower bone index), renormalised."""
    weights = np.asarray(weights, dtype=np.float32)
    if k >= weights.shape[1]:
        return weights.copy()
    # stable sort on -w keeps the lower index first among equal weights
    order = np.argsort(-weights, axis=1, kind="stable")[:, :k]
    kept = np.zeros_like(weights)
    rows = np.arange(len(weights))[:, None]
    kept[rows, order] = weights[rows, order]
    return kept / kept.sum(axis=1, keepdims=True)


def blend_coefficients(skinning: np.ndarray, normal_skinning: np.ndarray) -> np.ndarray:
    """Stack per-bone matrices into a (21, B) float32 table for :func:`blend`.

    skinning        : (B, 4, 4) M_b(t) M_b(0)^-1 in skin space
    normal_skinning : (B, 3, 3) its inverse transpose
    Rows 0-11 are the columns of the upper 3x4 of ``skinning`` (x, y, z, translation),
    rows 12-20 the columns of ``normal_skinning``.
    """
    count = len(skinning)
    points = np.transpose(skinning[:, :3, :4], (2, 1, 0)).reshape(12, count)
    normals = np.transpose(normal_skinning, (2, 1, 0)).reshape(9, count)
    return np.ascontiguousarray(np.concatenate([points, normals]), dtype=np.float32)


class BlendBuffers:
    """Scratch arrays for :func:`blend`, sized once per skin."""

    __slots__ = ("blended", "points", "normals", "tmp", "length")

    def __init__(self, vertices: int):
        self.blended = np.empty((21, vertices), np.float32)
        self.points = np.empty((3, vertices), np.float32)
        self.normals = np.empty((3, vertices), np.float32)
        self.tmp = np.empty((3, vertices), np.float32)
        self.length = np.empty(vertices, np.float32)


def blend(coefficients: np.ndarray, weights_t: np.ndarray, rest_xyz: np.ndarray, rest_nxyz: np.ndarray,
          buffers: BlendBuffers, positions_out: np.ndarray, normals_out: np.ndarray) -> None:
    """Linear blend skinning of every vertex at once, in a (3, V) layout.

    P = sum_b w_b K_b P0 and N = normalise(sum_b w_b N_b N0): the per-vertex blended matrix
    is one dense product (21, B) @ (B, V), then nine multiply-adds per coordinate row.
    Writes positions_out and normals_out, both (V, 3) float32.
    """
    a, p, n, tmp = buffers.blended, buffers.points, buffers.normals, buffers.tmp
    np.matmul(coefficients, weights_t, out=a)
    x, y, z = rest_xyz
    np.multiply(a[0:3], x, out=p)
    np.multiply(a[3:6], y, out=tmp)
    p += tmp
    np.multiply(a[6:9], z, out=tmp)
    p += tmp
    p += a[9:12]
    nx, ny, nz = rest_nxyz
    np.multiply(a[12:15], nx, out=n)
    np.multiply(a[15:18], ny, out=tmp)
    n += tmp
    np.multiply(a[18:21], nz, out=tmp)
    n += tmp
    length = buffers.length
    np.multiply(n, n, out=tmp)
    np.sum(tmp, axis=0, out=length)
    np.sqrt(length, out=length)
    np.maximum(length, 1e-20, out=length)
    n /= length
    positions_out[...] = p.T
    normals_out[...] = n.T


class SkinningSystem(System):
    """Deforms every Skin with linear blend skinning of its bones.

    Stage SKINNING, after BoneSystem. Reads Bone matrices and the skin entity's Transform,
    writes Skin.positions/normals (skin space). On the first evaluation after each (re)build
    it captures the pose and, unless weights were given, computes automatic weights.
    """

    stage = Stage.SKINNING

    def reset(self) -> None:
        self._buffers: dict[int, BlendBuffers] = {}

    def process(self, dt: float) -> None:
        bone_system = self.app.get_system(BoneSystem)
        world_inverse = bone_system.world_inverse if bone_system is not None else {}
        try_component = self.app.try_component
        for entity, (skin, transform) in self.query(Skin, Transform):
            if not skin.bones or len(skin.rest_positions) == 0:
                continue
            bones = [try_component(b, Bone) for b in skin.bones]
            skin_inverse = world_inverse[entity]
            if not skin.posed:
                self._pose(skin, bones, transform.world, skin_inverse)
            # skin-space K_b = W^-1(t) M_b(t) M_b(0)^-1 W(0); normals use the inverse transposes
            m = np.array([b.m for b in bones])
            m0_inv = np.array([b.m0_inv for b in bones])
            nm = np.array([b.nm for b in bones])
            nm0_inv = np.array([b.nm0_inv for b in bones])
            k = skin_inverse @ m @ m0_inv @ skin.skin_pose
            nk = transform.world[:3, :3].T @ nm @ nm0_inv @ skin.skin_pose_inv[:3, :3].T
            buffers = self._buffers.get(entity)
            if buffers is None:
                buffers = self._buffers[entity] = BlendBuffers(len(skin.rest_positions))
            blend(blend_coefficients(k, nk), skin.weights_t, skin.rest_xyz, skin.rest_nxyz,
                  buffers, skin.positions, skin.normals)

    @staticmethod
    def _pose(skin: Skin, bones: list[Bone], skin_world: np.ndarray, skin_inverse: np.ndarray) -> None:
        skin.skin_pose, skin.skin_pose_inv = skin_world.copy(), skin_inverse.copy()
        if not skin.explicit_weights:
            # bone pose in skin space is W(0)^-1 M_b(0); its inverse M_b(0)^-1 W(0)
            pose_inverses = np.array([b.m0_inv @ skin_world for b in bones])
            sizes = np.array([b.size for b in bones])
            skin.weights = automatic_weights(skin.rest_positions, pose_inverses, sizes, skin.max_distance)
        else:
            skin.weights = (skin.weights / skin.weights.sum(axis=1, keepdims=True)).astype(np.float32)
        if skin.max_influences is not None:
            skin.weights = keep_largest(skin.weights, skin.max_influences)
        skin.weights_t = np.ascontiguousarray(skin.weights.T)
        skin.rest_xyz = np.ascontiguousarray(skin.rest_positions.T)
        skin.rest_nxyz = np.ascontiguousarray(skin.rest_normals.T)
        skin.posed = True
