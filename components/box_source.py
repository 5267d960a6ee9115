"""Box source: the keys a ``shape: box`` emitter adds to ``emitter:`` (snow, rain, dust).

    emitter: {shape: box, position: [0, 6, 0], size: [8, 0, 8], velocity: [0, -6, 0], speed: [0, 0.5]}

A particle is born at a point uniform in the box of ``size`` centred on ``position`` (both in
the emitter entity's space, so the box turns and scales with the entity; a zero size makes a
rectangle or a line), with velocity ``velocity`` (world space, m/s) plus a spread: a uniform
random direction times a speed uniform in ``speed`` [min, max], the point source's draw.
"""

from ecs_anim.schema import Vec

FIELDS = {
    "size": Vec(3, default=(1, 1, 1), min=0.0, doc="shape box only: metres, the box's extent along the entity's "
                "axes, centred on position (entity space); a zero side gives a rectangle"),
    "velocity": Vec(3, default=(0, 0, 0), doc="shape box only: m/s, world space, every newborn's mean velocity; "
                    "speed then draws the spread, a random direction times a speed in [min, max] added to it"),
}
"""Keys that ``shape: box`` adds to ``emitter:``; on an emitter of another shape they are an error."""
