"""Keyframing: every property with a spline takes the spline's value at the current time."""

from __future__ import annotations

import numpy as np

from ecs_anim import Stage, System
from ecs_anim.components.spline_bank import SplineBank
from ecs_anim.components.transform import Transform
from ecs_anim.components.transform_table import PROPERTIES
from ecs_anim.components.variation import KeyframeBezierSpline, SplineGroup, Variation


GROUP_MIN = 32
"""Splines sharing their times are one SplineGroup from this many on; fewer join a SplineBank
(a group's fixed cost, about 10 us a step, is that of some 100 bank rows)."""


class KeyframingSystem(System):
    """Writes the translation, rotation and scale columns of the App's TransformTable from
    Variation splines at absolute time t.

    Stage KEYFRAMING, before TransformPropagationSystem. Reads Variation, writes the table.
    Properties without a spline keep their authored values.

    Batched, with no loop over entities or channels on a tick: splines that share their
    keyframe times (a BVH's channels, or keys on the same beats) are one SplineGroup (from
    GROUP_MIN of them on), the others (each on its own times) are SplineBanks (segments padded,
    one search per row). Each batch is one evaluation and one scatter per property into the
    table's rows, a plain slice copy where its rows are consecutive (batches are built in
    table row order, so a crowd with a spline each writes whole columns).
    """

    stage = Stage.KEYFRAMING

    def __init__(self) -> None:
        self._channels = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), [])
        self._writes: list[tuple] = []  # (batch, [(column, rows, positions)]) for this table version
        self._table = None  # the table (and its version) the writes were made for
        self._version = -1

    def reset(self) -> None:
        # splines are immutable and the world only changes on rebuild: collect them once here
        entities, properties, splines = [], [], []
        for entity, (_, variation) in self.query(Transform, Variation):
            for name, spline in variation.splines.items():
                entities.append(entity)
                properties.append(PROPERTIES.index(name))
                splines.append(spline)
        self._channels = (np.array(entities, dtype=np.int64), np.array(properties, dtype=np.int64), splines)
        self._table = None

    def _prepare(self, table) -> None:
        """Batches and their target rows for the table as it is (rows move when it changes)."""
        table.plan()  # rows sorted by depth first, so the order below is the final one
        entities, properties, splines = self._channels
        rows = table.rows(entities)
        if np.any(rows < 0):
            raise RuntimeError("an entity with a Variation has no transform row")
        order = np.lexsort((rows, properties))  # by property, then row: consecutive rows
        rows, properties, splines = rows[order], properties[order], [splines[i] for i in order.tolist()]
        batches, alone = [], []
        for group, members in SplineGroup.of(splines):
            (batches if len(members) >= GROUP_MIN else alone).append((group, members))
        alone = [i for _, members in alone for i in members]
        beziers = [i for i in alone if type(splines[i]) is KeyframeBezierSpline]
        for bank, members in SplineBank.of([splines[i] for i in beziers]):
            batches.append((bank, [beziers[m] for m in members]))
        # another kind of spline: evaluated by itself (still no per-tick setattr)
        batches += [(splines[i], [i]) for i in alone if type(splines[i]) is not KeyframeBezierSpline]
        self._writes = [(batch, _scatters(rows[members], properties[members])) for batch, members in batches]
        self._table, self._version = table, table.version

    def process(self, dt: float) -> None:
        table = self.app.transforms
        if table is not self._table or table.version != self._version:
            self._prepare(table)
        t = self.app.clock.time
        for batch, scatters in self._writes:
            values = batch.evaluate(t)
            for name, rows, positions in scatters:
                getattr(table, name)[rows] = values if positions is None else values[positions]


def _scatters(rows: np.ndarray, properties: np.ndarray) -> list[tuple]:
    """Per property of a batch: (column name, its rows (a slice when consecutive), the batch
    positions holding it (None: all))."""
    out = []
    for p in np.unique(properties).tolist():
        positions = np.flatnonzero(properties == p)
        target = rows[positions]
        if len(target) and np.array_equal(target, np.arange(target[0], target[0] + len(target))):
            target = slice(int(target[0]), int(target[0]) + len(target))
        out.append((PROPERTIES[p], target, None if len(positions) == len(properties) else positions))
    return out
