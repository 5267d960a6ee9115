"""glTF animation: every animated node property takes its sampler's value at the current time."""

from __future__ import annotations

import numpy as np

from ecs_anim import System
from ecs_anim.components.gltf import NodeAnimation
from ecs_anim.components.transform import ORIENTATION, Transform
from ecs_anim.components.transform_table import PROPERTY_INDEX, TransformTable
from ecs_anim.systems.gltf.reader import sample
from ecs_anim.systems.core.keyframing import KeyframingSystem
from ecs_anim.systems.core.transform_propagation import TransformPropagationSystem
from ecs_anim.systems.core import stages


class GltfAnimationSystem(System):
    """Sets Transform.translation/rotation/scale of glTF nodes from their NodeAnimation at
    absolute time t, as the glTF 2.0 specification plays samplers (``ecs_anim.systems.gltf.reader.sample``).

    Stage KEYFRAMING, after KeyframingSystem, before TransformPropagationSystem. Reads
    NodeAnimation, writes the TransformTable's ``trs`` column (translations, scales) and its
    ``orientation`` column (rotations: glTF nodes are quaternion entities). Batched like
    keyframing: samplers that share their input keys, interpolation and property (a clip's
    channels usually share one time accessor) are stacked once per (re)build and evaluated as
    one array expression per step.
    """

    stage = stages.KEYFRAMING

    def simulates(self) -> bool:
        return False  # a function of the clock's time alone: evaluated at any time without steps

    def __init__(self) -> None:
        self._groups: list[tuple] = []  # (times, values, interpolation, path, entities (m,))
        self._targets: list[np.ndarray] = []  # per group: lines of the table's trs, as (rows * 3, 3)
        self._table, self._version = None, -1

    def reset(self) -> None:
        grouped: dict = {}
        for entity, (_, track) in self.query(Transform, NodeAnimation):
            for path, sampler in track.samplers.items():
                key = (sampler.times.tobytes(), sampler.interpolation, path)  # equal keys, even in two accessors
                times, values, entities = grouped.setdefault(key, (sampler.times, [], []))
                values.append(sampler.values * (track.factor if path != "rotation" else 1.0))
                entities.append(entity)
        self._groups = [(times, np.stack(values), interpolation, path, np.array(entities, dtype=np.int64))
                        for (_, interpolation, path), (times, values, entities) in grouped.items()]
        self._table = None

    def process(self, dt: float) -> None:
        if not self._groups:
            return
        table = self.app.resource(TransformTable)
        if table is not self._table or table.version != self._version:
            self._targets = [table.rows(entities) if path == "rotation" else 3 * table.rows(entities) + PROPERTY_INDEX[path]
                             for _, _, _, path, entities in self._groups]
            self._table, self._version = table, table.version
        lines = table.trs.reshape(-1, 3)
        orientation = table.column(ORIENTATION) if ORIENTATION in table.extra else None
        t = self.app.clock.time
        for (times, values, interpolation, path, entities), targets in zip(self._groups, self._targets):
            result = sample(times, values, interpolation, t, path == "rotation")
            if path == "rotation":  # glTF nodes are quaternion entities: the orientation column
                orientation[targets] = result
            else:
                lines[targets] = result
