"""The box source plugin: ``emitter: {shape: box, size, velocity, speed}`` (components/box_source.py)."""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin
from ecs_anim.components.box_source import FIELDS
from ecs_anim.components.emitter import Emitter
from ecs_anim.systems.particles.emission import unit_directions


def box_source(emitter: Emitter, world: np.ndarray, rng, k: int):
    """Birth state of ``k`` particles from a box: float32 (position, velocity, color), each (k, 3).

    position = world @ (position + (u - 1/2) * size), u uniform in [0, 1)^3 per particle;
    velocity = velocity + d * speed, d uniform on the unit sphere, speed uniform in [speed_min,
    speed_max]; color as the point source. Draw order: positions, directions, speeds, colours.
    The arithmetic is float64 in this order, rounded to float32 at the end; the fused step
    (systems/particles/fused_kernel.py, ``_box_births``) computes the same numbers in its compiled pass.
    """
    size = np.asarray(emitter.params["size"], dtype=np.float64)
    local = rng.random((k, 3))
    local -= 0.5
    local *= size
    local += emitter.position
    position = np.empty((k, 3), dtype=np.float32)
    for row in range(3):  # written out, not a matmul: BLAS may fuse or reorder, the fused kernel does not
        w = world[row]
        position[:, row] = local[:, 0] * w[0] + local[:, 1] * w[1] + local[:, 2] * w[2] + w[3]
    velocity = np.asarray(unit_directions(rng, k), dtype=np.float64)
    velocity *= rng.uniform(emitter.speed_min, emitter.speed_max, k)[:, None]
    velocity += emitter.params["velocity"]
    color = emitter.color + rng.random((k, 3)) * emitter.color_variation
    return position, velocity.astype(np.float32), color.astype(np.float32)


class BoxSourcePlugin(Plugin):
    """Source shape ``box`` for emitters (snow, rain): random positions in a box, a mean
    velocity with a spread."""

    name = "box_source"

    def build(self, app: App) -> None:
        app.register_emitter_shape("box", box_source, FIELDS)
