"""Keyframing: every property with a spline takes the spline's value at the current time."""

from __future__ import annotations

import numpy as np

from ecs_anim import Stage, System
from ecs_anim.components.spline_bank import SplineBank
from ecs_anim.components.transform import ORIENTATION, Transform
from ecs_anim.components.transform_table import PROPERTY_INDEX
from ecs_anim.components.variation import KeyframeBezierSpline, SplineGroup, Variation


class KeyframingSystem(System):
    """Writes the translation, rotation and scale rows of the App's TransformTable from
    Variation splines at absolute time t.

    Stage KEYFRAMING, before TransformPropagationSystem. Reads Variation, writes the table's
    ``trs`` column. Properties without a spline keep their authored values.

    Batched, with no loop over entities or channels on a tick: splines that share their
    keyframe times (a BVH's channels, or keys on the same beats) are one SplineGroup, the
    others (each on its own times) are SplineBanks (segments padded, one search per row).
    Each group or bank is one evaluation and one scatter of its values into their rows of
    ``trs`` (viewed as (rows * 3, 3): row r's property p is line 3 r + p).
    """

    stage = Stage.KEYFRAMING

    def __init__(self) -> None:
        self._batches: list[tuple] = []  # (group or bank, entities (m,), properties (m,))
        self._orientations: list[tuple] = []  # (group of orientation curves, entities (m,))
        self._targets: list[np.ndarray] = []  # per batch: lines of the table's trs, as (rows * 3, 3)
        self._table = None  # the table (and its version) the targets were computed for
        self._version = -1

    def reset(self) -> None:
        # splines are immutable and the world only changes on rebuild: batch them once here
        entities, properties, splines = [], [], []
        orientations: list[tuple] = []  # (entity, OrientationSpline): the table's orientation column
        for entity, (_, variation) in self.query(Transform, Variation):
            for name, spline in variation.splines.items():
                if name == ORIENTATION:
                    orientations.append((entity, spline))
                    continue
                entities.append(entity)
                properties.append(PROPERTY_INDEX[name])
                splines.append(spline)
        self._orientations = [(group, np.array([orientations[i][0] for i in members], dtype=np.int64))
                              for group, members in SplineGroup.of([spline for _, spline in orientations])]
        entities, properties = np.array(entities, dtype=np.int64), np.array(properties, dtype=np.int64)
        self._batches = []
        alone: list[int] = []
        for group, members in SplineGroup.of(splines):
            if len(members) > 1:
                self._batches.append((group, entities[members], properties[members]))
            else:
                alone.append(members[0])
        beziers = [i for i in alone if type(splines[i]) is KeyframeBezierSpline and splines[i].extrapolate == "constant"]
        for bank, members in SplineBank.of([splines[i] for i in beziers]):
            chosen = [beziers[m] for m in members]
            self._batches.append((bank, entities[chosen], properties[chosen]))
        banked = set(beziers)
        for i in alone:  # another kind of spline, or a cycle: evaluated by itself (no per-tick setattr)
            if i not in banked:
                self._batches.append((splines[i], entities[[i]], properties[[i]]))
        self._table = None

    def _lines(self) -> np.ndarray:
        """The trs column as (capacity * 3, 3), with the batches' target lines up to date."""
        table = self.app.transforms
        if table is not self._table or table.version != self._version:
            self._targets = [3 * table.rows(entities) + props for _, entities, props in self._batches]
            self._table, self._version = table, table.version
        return table.trs.reshape(-1, 3)

    def process(self, dt: float) -> None:
        t = self.app.clock.time
        if self._orientations:
            table = self.app.transforms
            column = table.column(ORIENTATION)
            for group, entities in self._orientations:
                column[table.rows(entities)] = group.evaluate(t)
        if not self._batches:
            return
        lines = self._lines()
        for (batch, _, _), targets in zip(self._batches, self._targets):
            lines[targets] = batch.evaluate(t)
