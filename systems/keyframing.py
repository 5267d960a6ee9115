"""Keyframing: every property with a spline takes the spline's value at the current time."""

from __future__ import annotations

from ecs_anim import Stage, System
from ecs_anim.components.transform import Transform
from ecs_anim.components.variation import Variation


class KeyframingSystem(System):
    """Sets Transform.translation/rotation/scale from Variation splines at absolute time t.

    Stage KEYFRAMING, before TransformPropagationSystem. Reads Variation, writes Transform.
    Properties without a spline keep their authored values.
    """

    stage = Stage.KEYFRAMING

    def process(self, dt: float) -> None:
        t = self.app.clock.time
        for _, (transform, variation) in self.query(Transform, Variation):
            for name, spline in variation.splines.items():
                setattr(transform, name, spline.evaluate(t))
