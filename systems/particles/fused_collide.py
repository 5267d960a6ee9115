"""The fused step with collisions (numba): each block of systems/particles/fused_kernel.py's pass is
resolved against the planes and spheres right after it is stepped, while it is in cache, by the
collision kernel the block hook uses (collision_kernels.resolve_paths, from the block's
displacement, compiled for the scene's shapes only). Its own module so that a scene without colliders never compiles the collision
kernels."""

from __future__ import annotations

import numpy as np

from ecs_anim.components import draws
from ecs_anim.systems.numba_cache import cached, ensure_cache_dir

ensure_cache_dir()

from ecs_anim.systems.particles import collision_kernels  # noqa: E402

from ecs_anim.systems.particles import fused_kernel  # noqa: E402
from ecs_anim.systems.particles.collision_kernels import resolve_paths  # noqa: E402
from ecs_anim.systems.particles.fused_kernel import fused_block  # noqa: E402


@cached(collision_kernels, fused_kernel, draws, nogil=True, error_model="numpy", boundscheck=False)
def step_range(start, stop, block, x, v, c, age, birth, dying, born, p, key, moved, planes, spheres, moving, marks,
               mask, index, h):
    """fused_kernel.step_range, then the collisions of each block; (planes, spheres, moving,
    marks) as collision_kernels.prepare makes them (None leaves a shape's code out); ``moved``
    (3 block,) float32 and (mask, index, h) are this range's scratch. Returns (newborns, hits)."""
    k = 0
    hits = 0
    for s in range(start, stop, block):
        e = min(s + block, stop)
        shift = moved[: 3 * (e - s)]
        k += fused_block(s, e, x, v, c, age, birth, dying, born, p, key, shift, start + k)
        hits += resolve_paths(x[3 * s:3 * e].reshape((e - s, 3)), v[3 * s:3 * e].reshape((e - s, 3)), None,
                              shift.reshape((e - s, 3)), planes, spheres, moving, marks, mask, index, h)
    return k, hits
