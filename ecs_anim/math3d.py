"""4x4 matrix helpers: the one place for transform math.

Conventions (docs/architecture.md): matrices act on column vectors (p' = M p); angles are in degrees;
a local matrix is ``T(translation) @ Rx(rx) @ Ry(ry) @ Rz(rz) @ S(scale)``. Every function
accepts a single vector (3,) or a batch (..., 3) and returns (4, 4) or (..., 4, 4) float64.
"""

from __future__ import annotations

import math as _math

import numpy as _np


def _batch(v) -> _np.ndarray:
    return _np.asarray(v, dtype=_np.float64)


def identity(batch: tuple[int, ...] = ()) -> _np.ndarray:
    """Identity matrices of shape (*batch, 4, 4)."""
    return _np.broadcast_to(_np.eye(4), (*batch, 4, 4)).copy()


def translation(t) -> _np.ndarray:
    """T(t): translation by t (..., 3) metres."""
    t = _batch(t)
    m = identity(t.shape[:-1])
    m[..., :3, 3] = t
    return m


def scaling(s) -> _np.ndarray:
    """S(s): axis-aligned scale by s (..., 3)."""
    s = _batch(s)
    m = identity(s.shape[:-1])
    m[..., 0, 0], m[..., 1, 1], m[..., 2, 2] = s[..., 0], s[..., 1], s[..., 2]
    return m


def _axis_rotation(degrees, i: int, j: int) -> _np.ndarray:
    a = _np.radians(_batch(degrees))
    c, s = _np.cos(a), _np.sin(a)
    m = identity(a.shape)
    m[..., i, i], m[..., i, j] = c, -s
    m[..., j, i], m[..., j, j] = s, c
    return m


def rotation_x(degrees) -> _np.ndarray:
    """Rx: rotation about x by ``degrees`` (right-handed: y turns towards z)."""
    return _axis_rotation(degrees, 1, 2)


def rotation_y(degrees) -> _np.ndarray:
    """Ry: rotation about y by ``degrees`` (z turns towards x)."""
    return _axis_rotation(degrees, 2, 0)


def rotation_z(degrees) -> _np.ndarray:
    """Rz: rotation about z by ``degrees`` (x turns towards y)."""
    return _axis_rotation(degrees, 0, 1)


def rotation_xyz(degrees) -> _np.ndarray:
    """Rx(rx) @ Ry(ry) @ Rz(rz) for Euler angles (..., 3) in degrees."""
    r = _batch(degrees)
    return rotation_x(r[..., 0]) @ rotation_y(r[..., 1]) @ rotation_z(r[..., 2])


def compose(translation_=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1), out=None) -> _np.ndarray:
    """The local matrix T @ Rx @ Ry @ Rz @ S, for one transform or a batch; ``out``: a
    (..., 4, 4) float64 array to write a batch into (the transform table's local column)."""
    if out is None and _np.ndim(translation_) == 1 and _np.ndim(rotation) == 1 and _np.ndim(scale) == 1:
        return _compose_one(translation_, rotation, scale)
    return _compose_many(_batch(translation_), _batch(rotation), _batch(scale), out)


def _compose_one(t, r, s) -> _np.ndarray:
    # One transform is the common case on a tick; the closed form of Rx Ry Rz avoids
    # building and multiplying five 4x4 matrices (about 15x faster for a single call).
    cx, sx = _math.cos(_math.radians(r[0])), _math.sin(_math.radians(r[0]))
    cy, sy = _math.cos(_math.radians(r[1])), _math.sin(_math.radians(r[1]))
    cz, sz = _math.cos(_math.radians(r[2])), _math.sin(_math.radians(r[2]))
    s0, s1, s2 = float(s[0]), float(s[1]), float(s[2])
    return _np.array([
        [cy * cz * s0, -cy * sz * s1, sy * s2, float(t[0])],
        [(sx * sy * cz + cx * sz) * s0, (cx * cz - sx * sy * sz) * s1, -sx * cy * s2, float(t[1])],
        [(sx * sz - cx * sy * cz) * s0, (cx * sy * sz + sx * cz) * s1, cx * cy * s2, float(t[2])],
        [0.0, 0.0, 0.0, 1.0],
    ])


def _compose_many(t: _np.ndarray, r: _np.ndarray, s: _np.ndarray, out=None) -> _np.ndarray:
    # The same closed form over a batch (..., 3), broadcast: about 20 array operations
    # whatever the batch size, where five batched 4x4 products cost several times more.
    c, n = _np.cos(_np.radians(r)), _np.sin(_np.radians(r))
    cx, cy, cz = c[..., 0], c[..., 1], c[..., 2]
    sx, sy, sz = n[..., 0], n[..., 1], n[..., 2]
    shape = _np.broadcast_shapes(t.shape[:-1], r.shape[:-1], s.shape[:-1])
    m = _np.zeros((*shape, 4, 4)) if out is None else out
    if out is not None:
        m[..., 3, :3] = 0.0
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2] = cy * cz, -cy * sz, sy
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2] = sx * sy * cz + cx * sz, cx * cz - sx * sy * sz, -sx * cy
    m[..., 2, 0], m[..., 2, 1], m[..., 2, 2] = sx * sz - cx * sy * cz, cx * sy * sz + sx * cz, cx * cy
    m[..., :3, :3] *= s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def compose_inverse(translation_=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1)) -> _np.ndarray:
    """Inverse of :func:`compose` from the inverse factors, never a general inverse:
    S(1/s) @ Rz(-rz) @ Ry(-ry) @ Rx(-rx) @ T(-t)."""
    r = _batch(rotation)
    inverse_rotation = rotation_z(-r[..., 2]) @ rotation_y(-r[..., 1]) @ rotation_x(-r[..., 0])
    return scaling(1.0 / _batch(scale)) @ inverse_rotation @ translation(-_batch(translation_))


def normal_matrix(m: _np.ndarray) -> _np.ndarray:
    """The matrix that turns normals under m (..., 4, 4), to be renormalised after: the inverse
    transpose of m's upper 3x3 times |det|, computed as its cofactor matrix times the sign of
    the determinant (no general inverse). It is defined when m is singular too: under a scale
    of 0 along one axis every normal with a part along that axis turns along it (the limit of the
    inverse transpose: a squashed sphere is a lit disc), and under a scale of 0 along two or three
    axes normals are 0 (there is no surface left to light)."""
    a = _batch(m)[..., :3, :3]
    # C[i, j] = a[i+1, j+1] a[i+2, j+2] - a[i+1, j+2] a[i+2, j+1] (indices mod 3): row i is row
    # i+1 x row i+2, all three crosses in one expression (np.cross costs 25 us a call)
    below, above = a[..., _NEXT, :], a[..., _PREV, :]
    cofactors = below[..., _NEXT] * above[..., _PREV] - below[..., _PREV] * above[..., _NEXT]
    det = _np.einsum("...i,...i->...", a[..., 0, :], cofactors[..., 0, :])
    return cofactors * _np.where(det < 0, -1.0, 1.0)[..., None, None]


_NEXT, _PREV = _np.array([1, 2, 0]), _np.array([2, 0, 1])  # index i + 1 and i + 2, mod 3


def look_at(eye, target, up=(0, 1, 0)) -> _np.ndarray:
    """View matrix of a camera at ``eye`` looking at ``target`` (OpenGL convention, -z forward)."""
    eye, target, up = _batch(eye), _batch(target), _batch(up)
    f = target - eye
    f = f / _np.linalg.norm(f)
    s = _np.cross(f, up)
    if _np.linalg.norm(s) < 1e-9:  # looking straight along up: pick another up
        s = _np.cross(f, (0.0, 0.0, 1.0))
    s = s / _np.linalg.norm(s)
    u = _np.cross(s, f)
    m = _np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_degrees: float, aspect: float, near: float, far: float) -> _np.ndarray:
    """OpenGL perspective projection with a vertical field of view in degrees."""
    f = 1.0 / _np.tan(_np.radians(fov_y_degrees) / 2.0)
    m = _np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(half_width: float, half_height: float, near: float, far: float) -> _np.ndarray:
    """OpenGL orthographic projection of the box [-w, w] x [-h, h] x [-near, -far] (eye space)."""
    m = _np.eye(4)
    m[0, 0] = 1.0 / half_width
    m[1, 1] = 1.0 / half_height
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


def euler_xyz(m: _np.ndarray) -> _np.ndarray:
    """Euler angles (..., 3) in degrees with Rx(a) @ Ry(b) @ Rz(c) equal to the rotation in
    m (..., 3+, 3+); b in [-90, 90]. At b = +-90 (gimbal lock) c is 0 and a carries the turn."""
    r = _np.asarray(m, dtype=_np.float64)[..., :3, :3]
    sb = _np.clip(r[..., 0, 2], -1.0, 1.0)
    b = _np.arcsin(sb)
    a = _np.arctan2(-r[..., 1, 2], r[..., 2, 2])
    c = _np.arctan2(-r[..., 0, 1], r[..., 0, 0])
    locked = _np.abs(sb) > 1.0 - 1e-12
    a = _np.where(locked, _np.arctan2(r[..., 2, 1], r[..., 1, 1]), a)
    c = _np.where(locked, 0.0, c)
    return _np.degrees(_np.stack([a, b, c], axis=-1))


# Quaternions are (..., 4) float64 arrays [x, y, z, w] (glTF, three.js and scipy order); a
# unit quaternion q and -q are the same rotation.


def quaternion_matrix(q) -> _np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions q (..., 4) [x, y, z, w]."""
    q = _batch(q)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = _np.empty((*q.shape[:-1], 3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    m[..., 2, 0], m[..., 2, 1], m[..., 2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
    return m


def quaternion_product(a, b) -> _np.ndarray:
    """a b (..., 4): the rotation b, then a (as matrices, R(a b) = R(a) @ R(b))."""
    a, b = _batch(a), _batch(b)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return _np.stack([aw * bx + ax * bw + ay * bz - az * by,
                      aw * by - ax * bz + ay * bw + az * bx,
                      aw * bz + ax * by - ay * bx + az * bw,
                      aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def quaternion_from_euler(degrees) -> _np.ndarray:
    """Unit quaternions (..., 4) of the Euler rotations Rx(rx) @ Ry(ry) @ Rz(rz), degrees (..., 3)."""
    half = _np.radians(_batch(degrees)) / 2
    c, s = _np.cos(half), _np.sin(half)
    zero = _np.zeros_like(c[..., 0])
    qx = _np.stack([s[..., 0], zero, zero, c[..., 0]], axis=-1)
    qy = _np.stack([zero, s[..., 1], zero, c[..., 1]], axis=-1)
    qz = _np.stack([zero, zero, s[..., 2], c[..., 2]], axis=-1)
    return quaternion_product(quaternion_product(qx, qy), qz)


def euler_from_quaternion(q) -> _np.ndarray:
    """Euler angles (..., 3) in degrees of unit quaternions (..., 4), as :func:`euler_xyz`."""
    return euler_xyz(quaternion_matrix(q))


def slerp(q0, q1, s) -> _np.ndarray:
    """Spherical linear interpolation (..., 4) from q0 to q1 at fractions s (...), the short way
    (q1 is negated where q0 . q1 < 0); constant angular speed, exact at s = 0 and 1 up to rounding.
    Nearly equal quaternions (angle under 1e-6 rad) are interpolated linearly and normalised."""
    q0, q1, s = _batch(q0), _batch(q1), _batch(s)[..., None]
    dot = _np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = _np.where(dot < 0, -q1, q1)
    dot = _np.minimum(_np.abs(dot), 1.0)
    angle = _np.arccos(dot)
    small = angle < 1e-6
    sin = _np.where(small, 1.0, _np.sin(angle))
    w0 = _np.where(small, 1 - s, _np.sin((1 - s) * angle) / sin)
    w1 = _np.where(small, s, _np.sin(s * angle) / sin)
    out = w0 * q0 + w1 * q1
    return out / _np.linalg.norm(out, axis=-1, keepdims=True)


def compose_quaternion(translation_, orientation, scale) -> _np.ndarray:
    """The local matrix T @ R(q) @ S (..., 4, 4) of a quaternion-rotated transform (the
    counterpart of :func:`compose` for an entity whose rotation is a quaternion)."""
    t, q, s = _batch(translation_), _batch(orientation), _batch(scale)
    shape = _np.broadcast_shapes(t.shape[:-1], q.shape[:-1], s.shape[:-1])
    m = _np.zeros((*shape, 4, 4))
    m[..., :3, :3] = quaternion_matrix(q) * s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def compose_inverse_quaternion(translation_, orientation, scale) -> _np.ndarray:
    """Inverse of :func:`compose_quaternion` from the inverse factors: S(1/s) @ R(q)^T @ T(-t)."""
    t, q, s = _batch(translation_), _batch(orientation), _batch(scale)
    shape = _np.broadcast_shapes(t.shape[:-1], q.shape[:-1], s.shape[:-1])
    m = _np.zeros((*shape, 4, 4))
    rotation_t = _np.swapaxes(quaternion_matrix(q), -1, -2) / s[..., :, None]
    m[..., :3, :3] = rotation_t
    m[..., :3, 3] = -(rotation_t @ t[..., :, None])[..., 0]
    m[..., 3, 3] = 1.0
    return m


def with_orientations(matrices: _np.ndarray, translation_, orientation, scale, inverse: bool = False) -> _np.ndarray:
    """``matrices`` (n, 4, 4) from :func:`compose` (or ``compose_inverse``) with the rows whose
    ``orientation`` (n, 4) is not NaN recomposed from their quaternion: a batch where some
    entities' rotation is a quaternion. ``orientation`` None: no such rows."""
    if orientation is None:
        return matrices
    rows = _np.flatnonzero(~_np.isnan(orientation[:, 3]))
    if len(rows):
        build = compose_inverse_quaternion if inverse else compose_quaternion
        matrices[rows] = build(_batch(translation_)[rows], orientation[rows], _batch(scale)[rows])
    return matrices


def quaternion_power(q, n) -> _np.ndarray:
    """The rotation of unit quaternion q (..., 4) applied n times (n (...) float, whole numbers
    or not): the same axis, n times the angle (the shorter of q and -q is used)."""
    q = _np.where(_batch(q)[..., 3:4] < 0, -_batch(q), _batch(q))
    sine = _np.linalg.norm(q[..., :3], axis=-1, keepdims=True)
    half = _np.arctan2(sine, q[..., 3:4]) * _batch(n)[..., None]
    axis = _np.divide(q[..., :3], sine, out=_np.zeros_like(q[..., :3]), where=sine > 0)
    return _np.concatenate([axis * _np.sin(half), _np.cos(half)], axis=-1)
