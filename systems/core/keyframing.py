"""Keyframing: every property with a spline takes the spline's value at the current time."""

from __future__ import annotations

import numpy as np

from ecs_anim import System
from ecs_anim.components.spline_bank import SplineBank
from ecs_anim.components.transform import ORIENTATION, Transform
from ecs_anim.components.transform_table import PROPERTY_INDEX, TransformTable
from ecs_anim.components.variation import KeyframeBezierSpline, SplineGroup, Variation
from ecs_anim.systems.core import stages


GROUP_MIN = 32
"""Splines sharing their times are one SplineGroup from this many on; fewer join a SplineBank
(a group's fixed cost, about 10 us a step, is that of some 100 bank rows)."""


class KeyframingSystem(System):
    """Writes the translation, rotation and scale rows of the App's TransformTable from
    Variation splines at absolute time t (and quaternion orientations into its orientation
    column).

    Stage KEYFRAMING, before TransformPropagationSystem. Reads Variation, writes the table's
    ``trs`` column. Properties without a spline keep their authored values.

    Batched, with no loop over entities or channels on a tick: splines that share their
    keyframe times (a BVH's channels, or keys on the same beats) are one SplineGroup (from
    GROUP_MIN of them on), the others (each on its own times) are SplineBanks (segments padded,
    one search per row). Each batch is one evaluation and one scatter of its values into their
    lines of ``trs`` (viewed as (rows * 3, 3): row r's property p is line 3 r + p). Batches are
    made in table row order, so where a batch's lines are evenly spaced (a crowd with one
    spline each) the scatter is a plain strided slice copy.
    """

    stage = stages.KEYFRAMING

    def simulates(self) -> bool:
        return False  # a function of the clock's time alone: evaluated at any time without steps

    def __init__(self) -> None:
        self._channels = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), [])
        self._orientations: list[tuple] = []  # (group of orientation curves, entities (m,))
        self._writes: list[tuple] = []  # (group, bank or spline, its lines of trs: a slice or an index)
        self._table = None  # the table (and its version) the writes were made for
        self._version = -1

    def reset(self) -> None:
        # splines are immutable and the world only changes on rebuild: collect them once here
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
        self._channels = (np.array(entities, dtype=np.int64), np.array(properties, dtype=np.int64), splines)
        self._table = None

    def _prepare(self, table) -> None:
        """Batches and their target lines for the table as it is (rows move when it changes)."""
        table.plan()  # rows sorted by depth first, so the order below is the final one
        entities, properties, splines = self._channels
        rows = table.rows(entities)
        if np.any(rows < 0):
            raise RuntimeError("an entity with a Variation has no transform row")
        lines = 3 * rows + properties
        order = np.argsort(lines, kind="stable")
        lines, splines = lines[order], [splines[i] for i in order.tolist()]
        batches, alone = [], []
        for group, members in SplineGroup.of(splines):
            if len(members) >= GROUP_MIN:
                batches.append((group, members))
            else:
                alone += members
        banked = [i for i in alone if type(splines[i]) is KeyframeBezierSpline and splines[i].extrapolate == "constant"]
        for bank, members in SplineBank.of([splines[i] for i in banked]):
            batches.append((bank, [banked[m] for m in members]))
        banked = set(banked)  # another kind of spline, or a cycle: evaluated by itself (no per-tick setattr)
        batches += [(splines[i], [i]) for i in alone if i not in banked]
        self._writes = [(batch, _as_slice(lines[members])) for batch, members in batches]
        self._table, self._version = table, table.version

    def process(self, dt: float) -> None:
        t = self.app.clock.time
        table = self.app.resource(TransformTable)
        if self._orientations:
            column = table.column(ORIENTATION)
            for group, entities in self._orientations:
                column[table.rows(entities)] = group.evaluate(t)
        if table is not self._table or table.version != self._version:
            self._prepare(table)
        lines = table.trs.reshape(-1, 3)
        for batch, targets in self._writes:
            lines[targets] = batch.evaluate(t)


def _as_slice(lines: np.ndarray):
    """``lines`` (sorted) as a slice when they are evenly spaced (a strided copy, no index),
    else as they are."""
    if len(lines) > 1:
        step = int(lines[1] - lines[0])
        if step > 0 and np.all(np.diff(lines) == step):
            return slice(int(lines[0]), int(lines[-1]) + 1, step)
    return lines
