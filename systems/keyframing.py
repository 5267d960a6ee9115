"""Keyframing: every property with a spline takes the spline's value at the current time."""

from __future__ import annotations

from ecs_anim import Stage, System
from ecs_anim.components.transform import Transform
from ecs_anim.components.variation import SplineGroup, Variation


class KeyframingSystem(System):
    """Sets Transform.translation/rotation/scale from Variation splines at absolute time t.

    Stage KEYFRAMING, before TransformPropagationSystem. Reads Variation, writes Transform.
    Properties without a spline keep their authored values.

    Batched: splines that share their keyframe times (a BVH's channels, or authored keys on
    the same beats) are evaluated as one SplineGroup, one segment search and one array
    expression per group; each property gets a row of that step's fresh result array. A
    spline alone on its times is evaluated by itself (its plain-float path is about 3x cheaper
    than a group's array expressions).
    """

    stage = Stage.KEYFRAMING
    _alone: list = []  # until the first reset(): nothing to evaluate
    _groups: list = []

    def reset(self) -> None:
        # splines are immutable and the world only changes on rebuild: group them once here
        targets, splines = [], []
        for _, (transform, variation) in self.query(Transform, Variation):
            for name, spline in variation.splines.items():
                targets.append((transform, name))
                splines.append(spline)
        groups = SplineGroup.of(splines)
        self._alone = [(*targets[m[0]], splines[m[0]]) for _, m in groups if len(m) == 1]
        self._groups = [(group, [targets[i] for i in m]) for group, m in groups if len(m) > 1]

    def process(self, dt: float) -> None:
        t = self.app.clock.time
        for transform, name, spline in self._alone:
            setattr(transform, name, spline.evaluate(t))
        for group, targets in self._groups:
            for (transform, name), value in zip(targets, group.evaluate(t)):
                setattr(transform, name, value)
