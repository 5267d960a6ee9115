"""glTF animation: every animated node property takes its sampler's value at the current time."""

from __future__ import annotations

import numpy as np

from ecs_anim import Stage, System
from ecs_anim.components.gltf import NodeAnimation
from ecs_anim.components.transform import Transform
from ecs_anim.gltf import euler_degrees, sample
from ecs_anim.systems.keyframing import KeyframingSystem
from ecs_anim.systems.transform_propagation import TransformPropagationSystem


class GltfAnimationSystem(System):
    """Sets Transform.translation/rotation/scale of glTF nodes from their NodeAnimation at
    absolute time t, as the glTF 2.0 specification plays samplers (``ecs_anim.gltf.sample``).

    Stage KEYFRAMING, after KeyframingSystem, before TransformPropagationSystem. Reads
    NodeAnimation, writes Transform. Batched like keyframing: samplers that share their input
    keys, interpolation and property (a clip's channels usually share one time accessor) are
    stacked once per (re)build and evaluated as one array expression per step; rotations become
    our Euler angles in one vectorised conversion.
    """

    stage = Stage.KEYFRAMING
    _groups: list = []  # until the first reset(): nothing to play

    def reset(self) -> None:
        grouped: dict = {}
        for _, (transform, track) in self.query(Transform, NodeAnimation):
            for path, sampler in track.samplers.items():
                key = (id(sampler.times), sampler.interpolation, path)
                times, values, targets = grouped.setdefault(key, (sampler.times, [], []))
                values.append(sampler.values * (track.factor if path != "rotation" else 1.0))
                targets.append(transform)
        self._groups = [(times, np.stack(values), interpolation, path, targets)
                        for (_, interpolation, path), (times, values, targets) in grouped.items()]

    def process(self, dt: float) -> None:
        t = self.app.clock.time
        for times, values, interpolation, path, targets in self._groups:
            rotation = path == "rotation"
            result = sample(times, values, interpolation, t, rotation)
            if rotation:
                result = euler_degrees(result)
            for transform, value in zip(targets, result):
                setattr(transform, path, value)
