"""The box source plugin: ``emitter: {shape: box, size, velocity, speed}`` (components/box_source.py).

The shape is one rule, ``box_birth``, in the public form of every emitter shape
(components/emitter.EmitterShape): the numpy path and the fused pass both run it.
"""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin
from ecs_anim.components.box_source import FIELDS
from ecs_anim.components.draws import F32, F64, turn_cos_sin
from ecs_anim.components.emitter import EMITTER_SHAPES, Emitter, EmitterShape

BOX_DRAWS = {"x": F64, "y": F64, "z": F64, "dz": F32, "turn": F32, "speed": F64, "red": F64, "green": F64,
             "blue": F64}
"""The box source's draw streams: the point in the box (float64), the spread's direction (z,
then the azimuth in turns, float32 as the point source's), its speed, the colour's channels."""


def box_birth(x, y, z, dz, turn, speed, red, green, blue, center, size, world, velocity, speed_min, speed_span,
              color, variation):
    """The box source's birth rule: position = world @ (center + (u - 1/2) size), u uniform in
    [0, 1)^3 (entity space: the box turns and scales with the entity); velocity = velocity + d
    speed, d uniform on the unit sphere, speed uniform in [speed_min, speed_min + speed_span];
    colour as the point source's. float64 arithmetic in this order, rounded to float32 when
    stored (``world``: the (12,) rows 0 to 2 of the entity's world matrix)."""
    one, two, zero = np.float32(1.0), np.float32(2.0), np.float32(0.0)
    lx = (x - 0.5) * size[0] + center[0]
    ly = (y - 0.5) * size[1] + center[1]
    lz = (z - 0.5) * size[2] + center[2]
    position = (lx * world[0] + ly * world[1] + lz * world[2] + world[3],
                lx * world[4] + ly * world[5] + lz * world[6] + world[7],
                lx * world[8] + ly * world[9] + lz * world[10] + world[11])
    w = dz * two - one
    cos, sin = turn_cos_sin(turn)
    r = np.sqrt(np.maximum(zero, one - w * w))
    s = speed_min + speed_span * speed
    moving = (np.float64(r * cos) * s + velocity[0], np.float64(r * sin) * s + velocity[1],
              np.float64(w) * s + velocity[2])
    tint = (color[0] + red * variation[0], color[1] + green * variation[1], color[2] + blue * variation[2])
    return position, moving, tint


def box_parameters(emitter: Emitter, world: np.ndarray) -> dict:
    """``box_birth``'s parameters for one step, float64."""
    return {"center": np.asarray(emitter.position, dtype=np.float64),
            "size": np.asarray(emitter.params["size"], dtype=np.float64),
            "world": np.ascontiguousarray(world[:3, :4], dtype=np.float64).reshape(-1),
            "velocity": np.asarray(emitter.params["velocity"], dtype=np.float64),
            "speed_min": np.float64(emitter.speed_min),
            "speed_span": np.float64(emitter.speed_max) - emitter.speed_min,
            "color": np.asarray(emitter.color, dtype=np.float64),
            "variation": np.asarray(emitter.color_variation, dtype=np.float64)}


BOX = EmitterShape(box_birth, BOX_DRAWS, box_parameters, FIELDS, doc="births uniform in a box (snow, rain)")
"""The ``box`` emitter shape."""


class BoxSourcePlugin(Plugin):
    """Source shape ``box`` for emitters (snow, rain): random positions in a box, a mean
    velocity with a spread."""

    name = "box_source"

    def build(self, app: App) -> None:
        app.register(EMITTER_SHAPES, "box", BOX)
