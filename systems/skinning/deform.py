"""Skinning: automatic weights once at load, then linear blend (or dual-quaternion) skinning of
points and normals."""

from __future__ import annotations

import numpy as np

from ecs_anim import System
from ecs_anim.components.bone import Bone
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import Transform
from ecs_anim.systems.skinning.bones import BoneSpaces
from ecs_anim.systems.core import stages


def capsule_distance(local_points: np.ndarray, size) -> np.ndarray:
    """Distance in metres from points in a bone's box space (V, 3) to the bone's axis segment.

    The weight falloff (docs/architecture.md): d = sqrt(sx^2 x^2 + sz^2 z^2 + sy^2 e^2) with e = y - clamp(y, 0, 1): the
    radial distance where 0 <= y <= 1, and to the nearer end below 0 or above 1.
    """
    p = np.asarray(local_points, dtype=np.float64)
    sx, sy, sz = (float(v) for v in size)
    e = p[..., 1] - np.clip(p[..., 1], 0.0, 1.0)
    return np.sqrt((sx * p[..., 0]) ** 2 + (sz * p[..., 2]) ** 2 + (sy * e) ** 2)


def automatic_weights(rest_positions: np.ndarray, pose_inverses: np.ndarray, sizes: np.ndarray,
                      max_distance: float) -> np.ndarray:
    """Weights (V, B) float32 of the weight falloff (docs/architecture.md): w_b = max_distance - d_b where d_b < max_distance,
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


SPARSE_INFLUENCES = 4
"""A skin of COMPILED_FROM vertices or more whose vertices have at most this many non-zero
weights each (glTF's one JOINTS_0 set, every ``max_influences`` up to 4) is skinned from (V, k)
bone indices and weights by the compiled loop; one with more takes the dense (B, V) product,
which reads every weight but runs on BLAS."""

COMPILED_FROM = 20_000
"""Vertices of a skin from which it runs the compiled top-k loop (systems/skinning/kernel.py).
Below, the dense product: at a few thousand vertices it costs about 1.2x the loop (mocap's 8
skins: 0.63 against 0.51 ms a step) but needs no numba, whose import and first compile (0.4 s
and 1.3 s) a command on a small skin (every shipped scene's) would pay for a few seconds saved
in an hour of frames; numpy's own gathers of the top-k layout are slower than both (1.0 ms)."""


def top_influences(weights: np.ndarray, k: int = SPARSE_INFLUENCES) -> tuple[np.ndarray, np.ndarray] | None:
    """The non-zero weights of each row of ``weights`` (V, B), in bone order: (V, n) int32 bone
    columns and (V, n) float32 weights, n the most any row has (at least 1); a shorter row is
    padded with its own last bone at weight 0. None when some row has more than ``k``."""
    weights = np.asarray(weights, dtype=np.float32)
    nonzero = weights != 0
    counts = nonzero.sum(axis=1)
    n = max(1, int(counts.max(initial=0)))
    if n > k:
        return None
    # a stable sort of "is zero" puts each row's non-zero columns first, in bone order
    bones = np.argsort(~nonzero, axis=1, kind="stable")[:, :n]
    padding = np.arange(n)[None, :] >= np.maximum(counts, 1)[:, None]
    last = np.take_along_axis(bones, np.maximum(counts - 1, 0)[:, None], axis=1)
    bones = np.where(padding, last, bones).astype(np.int32)
    kept = np.where(padding, np.float32(0.0), np.take_along_axis(weights, bones, axis=1))
    return bones, np.ascontiguousarray(kept, dtype=np.float32)


def normal_matrices(skinning: np.ndarray, normal_skinning: np.ndarray) -> np.ndarray | None:
    """``normal_skinning``, or None when every bone's equals its rotation part (rigid bones, the
    usual case: the normals then reuse the blended rotation)."""
    rigid = np.allclose(normal_skinning, skinning[:, :3, :3], rtol=0.0, atol=1e-9)
    return None if rigid else normal_skinning


def bone_coefficients(skinning: np.ndarray, normal_skinning: np.ndarray | None) -> np.ndarray:
    """One (12,) or (21,) float32 row per bone, (B, 12) or (B, 21), for the top-k blend.

    skinning        : (B, 4, 4) K_b = M_b(t) M_b(0)^-1 in skin space
    normal_skinning : (B, 3, 3) its inverse transpose, or None when it equals K_b's upper 3x3
    Column 3j + i is K_b[i, j]: the x, y, z and translation columns of the upper 3x4, then
    (when given) the columns of ``normal_skinning`` in 12-20.
    """
    count = len(skinning)
    points = np.transpose(skinning[:, :3, :4], (0, 2, 1)).reshape(count, 12)
    if normal_skinning is None:
        return np.ascontiguousarray(points, dtype=np.float32)
    normals = np.transpose(normal_skinning, (0, 2, 1)).reshape(count, 9)
    return np.ascontiguousarray(np.concatenate([points, normals], axis=1), dtype=np.float32)


def blend_coefficients(skinning: np.ndarray, normal_skinning: np.ndarray | None) -> np.ndarray:
    """The same table by rows, (12, B) or (21, B) float32, for the dense :func:`blend`: row 3j + i
    is K_b[i, j]."""
    return np.ascontiguousarray(bone_coefficients(skinning, normal_skinning).T)


def blend_top_k(skinning: np.ndarray, normal_skinning: np.ndarray, bones: np.ndarray, weights: np.ndarray,
                rest: np.ndarray, rest_normals: np.ndarray, positions: np.ndarray, normals: np.ndarray) -> None:
    """Linear blend skinning from k influences per vertex, written into (V, 3) positions and normals.

    P = sum_j w_j K_j P0 and N = normalise(sum_j w_j N_j N0): each vertex blends its bones'
    matrices in the order of its columns, then transforms its rest point and normal, all in
    float32, in one compiled pass (systems/skinning/kernel.py). It agrees with the dense
    :func:`blend` to a few float32 ulps (other sums, fused multiply-adds) and gives the same bits
    on every run.

    skinning, normal_skinning : (B, 4, 4) and (B, 3, 3) float64, skin space
    bones : (V, k) int32; weights : (V, k) float32 (:func:`top_influences`)
    rest, rest_normals : (V, 3) float32. Writes positions, normals (V, 3) float32, C-contiguous.
    """
    from ecs_anim.systems.skinning.kernel import blend_top_k as compiled  # numba: imported on first use

    compiled(bone_coefficients(skinning, normal_matrices(skinning, normal_skinning)), bones, weights, rest,
             rest_normals, positions, normals)


class BlendBuffers:
    """Scratch arrays for :func:`blend`, sized once per skin."""

    __slots__ = ("blended", "points", "normals", "length")

    def __init__(self, vertices: int):
        self.blended = np.empty((21, vertices), np.float32)
        self.points = np.empty((3, vertices), np.float32)
        self.normals = np.empty((3, vertices), np.float32)
        self.length = np.empty(vertices, np.float32)


def blend(skinning: np.ndarray, normal_skinning: np.ndarray, weights_t: np.ndarray, rest_h: np.ndarray,
          rest_n: np.ndarray, buffers: BlendBuffers, positions_out: np.ndarray, normals_out: np.ndarray) -> None:
    """Linear blend skinning of every vertex at once, in a (3, V) layout.

    P = sum_b w_b K_b P0 and N = normalise(sum_b w_b N_b N0). The per-vertex blended matrices
    are one dense product (rows, B) @ (B, V); each coordinate is then one einsum pass. When
    every N_b equals K_b's rotation part (rigid bones, the usual case) the normals reuse the
    blended 3x3 and the product has 12 rows instead of 21.

    skinning, normal_skinning : (B, 4, 4) and (B, 3, 3) float64, skin space
    weights_t : (B, V) float32; rest_h : (4, V) float32 rest positions with a row of ones;
    rest_n : (3, V) float32 rest normals. Writes positions_out, normals_out (V, 3) float32.
    """
    vertices = rest_h.shape[1]
    normal_skinning = normal_matrices(skinning, normal_skinning)
    rigid = normal_skinning is None
    coefficients = blend_coefficients(skinning, normal_skinning)
    a = buffers.blended[: len(coefficients)]
    np.matmul(coefficients, weights_t, out=a)
    p, n, length = buffers.points, buffers.normals, buffers.length
    np.einsum("jiv,jv->iv", a[:12].reshape(4, 3, vertices), rest_h, out=p)
    normal_rows = a[:9] if rigid else a[12:21]
    np.einsum("jiv,jv->iv", normal_rows.reshape(3, 3, vertices), rest_n, out=n)
    np.einsum("iv,iv->v", n, n, out=length)
    np.sqrt(length, out=length)
    np.maximum(length, 1e-30, out=length)
    positions_out[...] = p.T
    np.divide(n, length, out=normals_out.T)


# ---- dual-quaternion skinning (skin: {method: dual_quaternion}) ------------------------------
def rotation_quaternions(rotations: np.ndarray) -> np.ndarray:
    """(B, 4) unit quaternions (w, x, y, z) of rotation matrices (B, 3, 3), each from the largest
    of its four diagonal combinations (Shepperd's method: never a division by a small number)."""
    m = np.asarray(rotations, dtype=np.float64)
    m00, m01, m02 = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
    m10, m11, m12 = m[:, 1, 0], m[:, 1, 1], m[:, 1, 2]
    m20, m21, m22 = m[:, 2, 0], m[:, 2, 1], m[:, 2, 2]
    diagonals = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], 1)
    root = np.sqrt(np.maximum(diagonals, 1e-300)) * 2  # 4 |q_i| for each case i
    w = np.stack([root[:, 0] / 4, (m21 - m12) / root[:, 1], (m02 - m20) / root[:, 2], (m10 - m01) / root[:, 3]], 1)
    x = np.stack([(m21 - m12) / root[:, 0], root[:, 1] / 4, (m01 + m10) / root[:, 2], (m02 + m20) / root[:, 3]], 1)
    y = np.stack([(m02 - m20) / root[:, 0], (m01 + m10) / root[:, 1], root[:, 2] / 4, (m12 + m21) / root[:, 3]], 1)
    z = np.stack([(m10 - m01) / root[:, 0], (m02 + m20) / root[:, 1], (m12 + m21) / root[:, 2], root[:, 3] / 4], 1)
    case = np.argmax(diagonals, axis=1)[:, None]
    q = np.concatenate([np.take_along_axis(c, case, 1) for c in (w, x, y, z)], axis=1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def quaternion_matrices(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of unit quaternions (N, 4) (w, x, y, z)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


def polar(matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, S) with A = R S for each (B, 3, 3) A: R the nearest rotation (polar decomposition,
    by SVD; a reflection's last axis flipped), S = R^T A its stretch (the identity for a rigid bone)."""
    u, _, vt = np.linalg.svd(matrices)
    flip = np.linalg.det(u @ vt) < 0
    u[flip, :, 2] *= -1
    r = u @ vt
    return r, np.transpose(r, (0, 2, 1)) @ matrices


def dual_quaternions(skinning: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each bone's motion K_b (B, 4, 4) as a unit dual quaternion q_r + eps q_d, (B, 4) each
    (q_d = t q_r / 2, t the translation as a pure quaternion), and its stretch S_b (B, 3, 3)
    (K_b's 3x3 = R_b S_b), which dual quaternions cannot hold and is blended linearly."""
    k = np.asarray(skinning, dtype=np.float64)
    r, stretch = polar(k[:, :3, :3])
    real = rotation_quaternions(r)
    t = k[:, :3, 3]
    w, v = real[:, :1], real[:, 1:]
    dual = 0.5 * np.concatenate([-np.sum(t * v, axis=1, keepdims=True), w * t + np.cross(t, v)], axis=1)
    return real, dual, stretch


def blend_dual_quaternion(skinning: np.ndarray, weights: np.ndarray, rest: np.ndarray, rest_normals: np.ndarray,
                          positions: np.ndarray, normals: np.ndarray) -> None:
    """Dual-quaternion skinning (Kavan et al. 2008; Blender's Preserve Volume) of every vertex at
    once, written into (V, 3) float32 ``positions`` and ``normals``.

    Each vertex blends its bones' unit dual quaternions by its weights, each bone's taken on the
    side (q or -q, the same motion) nearer its heaviest bone's, normalises the sum and applies
    the rigid motion it stands for: P = R_v (S_v P0) + t_v, N = normalise(R_v S_v^-T N0), with
    S_v = sum_b w_b S_b the linearly blended stretch (the identity for rigid bones, then
    skipped). Where linear blend averages matrices, whose blend of two rotations is no rotation
    and shrinks (a bent joint pinches, a twist collapses), this blends rotations themselves.
    Vectorised over vertices (dense (V, B) weights), in float64.

    skinning : (B, 4, 4) K_b in skin space; weights : (V, B) rows summing to 1;
    rest, rest_normals : (V, 3).
    """
    real, dual, stretch = dual_quaternions(skinning)
    w = np.asarray(weights, dtype=np.float64)
    heaviest = np.argmax(w, axis=1)
    sides = np.where(real @ real.T >= 0.0, 1.0, -1.0)[heaviest]  # (V, B): +1 where the bone's q is on the pivot's side
    signed = w * sides
    blended_real, blended_dual = signed @ real, signed @ dual
    length = np.maximum(np.linalg.norm(blended_real, axis=1, keepdims=True), 1e-300)
    blended_real, blended_dual = blended_real / length, blended_dual / length
    rotation = quaternion_matrices(blended_real)
    wr, vr = blended_real[:, :1], blended_real[:, 1:]
    wd, vd = blended_dual[:, :1], blended_dual[:, 1:]
    translation = 2.0 * (wr * vd - wd * vr + np.cross(vr, vd))
    p0 = np.asarray(rest, dtype=np.float64)
    n0 = np.asarray(rest_normals, dtype=np.float64)
    if not np.allclose(stretch, np.eye(3), rtol=0.0, atol=1e-9):
        blended_stretch = np.einsum("vb,bij->vij", w, stretch)
        p0 = np.einsum("vij,vj->vi", blended_stretch, p0)
        n0 = np.einsum("vji,vj->vi", np.linalg.inv(blended_stretch), n0)  # S_v^-T N0
    positions[...] = np.einsum("vij,vj->vi", rotation, p0) + translation
    n = np.einsum("vij,vj->vi", rotation, n0)
    normals[...] = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


class SkinningSystem(System):
    """Deforms every Skin with linear blend skinning of its bones (dual-quaternion skinning for a
    skin whose ``method`` is dual_quaternion).

    Stage SKINNING, set SKINNING, after BONES. Reads Bone matrices, the BoneSpaces resource and the skin entity's Transform,
    writes Skin.positions/normals (skin space). On the first evaluation after each (re)build
    it captures the pose and, unless weights were given, computes automatic weights.
    """

    stage = stages.SKINNING

    def simulates(self) -> bool:
        return False  # a function of the clock's time alone: evaluated at any time without steps

    def reset(self) -> None:
        self._buffers: dict[int, BlendBuffers] = {}

    def process(self, dt: float) -> None:
        spaces = self.app.get_resource(BoneSpaces) or BoneSpaces()
        world_inverse, skin_space = spaces.world_inverse, spaces.skin_space
        try_component = self.app.try_component
        for entity, (skin, transform) in self.query(Skin, Transform):
            if not skin.bones or len(skin.rest_positions) == 0:
                continue
            bones = [try_component(b, Bone) for b in skin.bones]
            skin_inverse = world_inverse[entity]
            if not skin.posed:
                self._pose(skin, bones, transform.world, skin_inverse)
            # skin-space K_b = G_b(t) G_b(0)^-1 with G_b = W^-1 M_b, the bone's box in skin space
            # (from the local matrices below the skin when the bone descends from it: finite
            # even when the skin is scaled to 0); normals use the inverse transposes
            local = skin_space.get(entity, {})
            with np.errstate(invalid="ignore"):  # a bone outside a zero-scaled skin: NaN, as it is
                g = np.array([local[b][0] if b in local else skin_inverse @ bone.m
                              for b, bone in zip(skin.bones, bones)])
                g_normal = np.array([local[b][1][:3, :3].T if b in local else transform.world[:3, :3].T @ bone.nm
                                     for b, bone in zip(skin.bones, bones)])
            if skin.bind_box_inverse is not None:  # an explicit bind pose (glTF inverse bind matrices)
                k, nk = g @ skin.bind_box_inverse, g_normal @ skin.bind_box_normal
            else:
                m0_inv = np.array([b.m0_inv for b in bones])
                nm0_inv = np.array([b.nm0_inv for b in bones])
                k = g @ m0_inv @ skin.skin_pose
                nk = g_normal @ nm0_inv @ skin.skin_pose_inv[:3, :3].T
            if skin.method == "dual_quaternion":
                blend_dual_quaternion(k, skin.weights, skin.rest_positions, skin.rest_normals, skin.positions,
                                      skin.normals)
                continue
            if skin.influence_bones is not None:
                blend_top_k(k, nk, skin.influence_bones, skin.influence_weights, skin.rest_positions,
                            skin.rest_normals, skin.positions, skin.normals)
                continue
            buffers = self._buffers.get(entity)
            if buffers is None:
                buffers = self._buffers[entity] = BlendBuffers(len(skin.rest_positions))
            blend(k, nk, skin.weights_t, skin.rest_h, skin.rest_n, buffers, skin.positions, skin.normals)

    @staticmethod
    def _pose(skin: Skin, bones: list[Bone], skin_world: np.ndarray, skin_inverse: np.ndarray) -> None:
        skin.skin_pose, skin.skin_pose_inv = skin_world.copy(), skin_inverse.copy()
        if skin.bind_inverse is not None:
            # K_b = G_b(t) S_b^-1 IBM_b: the box in skin space now, back to the joint frame, then
            # the bind; normals use the inverse transposes, S_b inv(IBM_b)^T (a file's matrix: a
            # general inverse of its 3x3, once)
            sizes = np.array([b.size for b in bones])
            skin.bind_box_inverse = skin.bind_inverse / np.concatenate([sizes, np.ones((len(bones), 1))], 1)[:, :, None]
            skin.bind_box_normal = np.linalg.inv(skin.bind_inverse[:, :3, :3]).transpose(0, 2, 1) * sizes[:, :, None]
        if not skin.explicit_weights:
            # bone pose in skin space is W(0)^-1 M_b(0); its inverse M_b(0)^-1 W(0)
            pose_inverses = (skin.bind_box_inverse if skin.bind_inverse is not None
                             else np.array([b.m0_inv @ skin_world for b in bones]))
            sizes = np.array([b.size for b in bones])
            skin.weights = automatic_weights(skin.rest_positions, pose_inverses, sizes, skin.max_distance)
        else:
            skin.weights = (skin.weights / skin.weights.sum(axis=1, keepdims=True)).astype(np.float32)
        if skin.max_influences is not None:
            skin.weights = keep_largest(skin.weights, skin.max_influences)
        # the compiled loop's one specialization: C-contiguous float32 (V, 3) in and out
        for name in ("rest_positions", "rest_normals", "positions", "normals"):
            setattr(skin, name, np.ascontiguousarray(getattr(skin, name), dtype=np.float32))
        influences = top_influences(skin.weights) if len(skin.rest_positions) >= COMPILED_FROM else None
        skin.influence_bones, skin.influence_weights = influences if influences is not None else (None, None)
        if influences is None:  # a small skin, or more than SPARSE_INFLUENCES on some vertex: the dense layout
            skin.weights_t = np.ascontiguousarray(skin.weights.T)
            skin.rest_h = np.ones((4, len(skin.rest_positions)), np.float32)
            skin.rest_h[:3] = skin.rest_positions.T
            skin.rest_n = np.ascontiguousarray(skin.rest_normals.T)
        skin.posed = True
