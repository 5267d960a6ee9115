"""Unit quaternions [x, y, z, w] on arrays: the few operations blending, retargeting and IK
need that ecs_anim.math3d does not have (it has the product, slerp, matrices and powers)."""

from __future__ import annotations

import numpy as np

from ecs_anim import math3d
from ecs_anim.systems.gltf.reader import matrix_quaternion

product = math3d.quaternion_product
slerp = math3d.slerp
to_matrix = math3d.quaternion_matrix
from_matrix = matrix_quaternion
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse (..., 4) of unit quaternions q (..., 4)."""
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors v (..., 3) rotated by unit quaternions q (..., 4): R(q) v, without a matrix."""
    u, w = q[..., :3], q[..., 3:4]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def normalised(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation (..., 4) taking the direction of u (..., 3) onto that of v (not
    necessarily unit): about u x v by the angle between them. Opposite directions turn half
    way round an axis perpendicular to u; a zero vector gives the identity."""
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-300)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)
    dot = np.sum(u * v, axis=-1, keepdims=True)
    axis = np.cross(u, v)
    q = np.concatenate([axis, 1.0 + dot], axis=-1)  # (sin t n, 1 + cos t) = 2 cos(t/2) (sin(t/2) n, cos(t/2))
    opposite = (1.0 + dot[..., 0]) < 1e-12
    if np.any(opposite):  # no unique axis: any perpendicular one
        other = np.where(np.abs(u[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
        perpendicular = np.cross(u, other)
        perpendicular /= np.maximum(np.linalg.norm(perpendicular, axis=-1, keepdims=True), 1e-300)
        q = np.where(opposite[..., None], np.concatenate([perpendicular, np.zeros_like(dot)], axis=-1), q)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(norm > 1e-300, q / np.where(norm > 1e-300, norm, 1.0), IDENTITY)


def log(q: np.ndarray) -> np.ndarray:
    """Half rotation vectors (..., 3) of unit quaternions: axis x angle / 2, the shorter of q
    and -q (so |log q| <= pi / 2)."""
    q = np.where(q[..., 3:4] < 0, -q, q)
    sine = np.linalg.norm(q[..., :3], axis=-1, keepdims=True)
    half = np.arctan2(sine, q[..., 3:4])
    return q[..., :3] * np.divide(half, sine, out=np.ones_like(sine), where=sine > 1e-12)


def exp(v: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of half rotation vectors v (..., 3): the inverse of ``log``."""
    half = np.linalg.norm(v, axis=-1, keepdims=True)
    scale = np.divide(np.sin(half), half, out=np.ones_like(half), where=half > 1e-12)
    return np.concatenate([v * scale, np.cos(half)], axis=-1)


def continuous(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Quaternions (F, ...) with each negated where needed to stay on the side of the one
    before along ``axis`` 0 (so interpolating neighbours takes the short way)."""
    out = q.copy()
    for f in range(1, len(out)):  # load time: each frame depends on the last
        flip = np.sum(out[f] * out[f - 1], axis=-1) < 0
        out[f][flip] *= -1.0
    return out
