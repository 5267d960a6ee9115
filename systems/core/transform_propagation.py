"""Transform propagation: world = parent world @ local, through the whole hierarchy."""

from __future__ import annotations

import numpy as np

from ecs_anim import System, math3d
from ecs_anim.components.transform import ORIENTATION, Transform
from ecs_anim.components.transform_table import TransformTable
from ecs_anim.systems.core import stages


SKIP_ROWS = 256
"""Tables of at most this many rows are compared with what the last step left (``_state``); a
larger one is computed every step: its byte copies would cost as much as the products (100k
keyframed entities: 33 MB copied twice a step)."""


def _none() -> None:
    return None


class _Left(tuple):
    """What a step left in the table (``TransformPropagationSystem._state``); a snapshot holds
    None instead (the table's bytes once are enough: the step after a restore computes)."""

    def __reduce__(self):
        return _none, ()


class TransformPropagationSystem(System):
    """Writes every row's local and world matrix in the App's TransformTable, every step.

    Stage KEYFRAMING, after KeyframingSystem; anything that reads world matrices in that
    stage (e.g. a collider that follows an animated entity) orders itself after this.

    On the table: every local matrix in one closed-form ``math3d.compose`` over the trs
    column, written in place; the table keeps its rows sorted by depth, so each depth below
    the roots is one contiguous block of rows whose worlds are one gather of the parents'
    worlds and one batched product written in place (``np.matmul(..., out=)``). Nothing is
    copied in or out per entity; ``Transform.world`` is a view of its row, overwritten each
    step (copy it to keep a step's value).

    A step that finds a small table (SKIP_ROWS) as the last one left it (the same rows, trs,
    orientations, local and world matrices, byte for byte) writes nothing: the products would
    give the same bits. A scene of a few transforms that stand still (a fountain) then pays a few
    byte compares instead of about 40 small numpy calls.
    """

    stage = stages.KEYFRAMING

    def simulates(self) -> bool:
        return False  # a function of the clock's time alone: evaluated at any time without steps

    def __init__(self) -> None:
        self._version = -1  # the table version the plan below was made for
        self._rows, self._rows_version = np.zeros(0, dtype=np.int64), None
        self._left: tuple | None = None  # the table as the last step left it (``_unchanged``)

    def reset(self) -> None:
        # transforms a plugin added by hand (esper.add_component(e, Transform(...))) get rows,
        # rows of deleted entities go: done once per build, never on a tick
        table = self.app.resource(TransformTable)
        pairs = self.query(Transform)
        table.sync([e for e, _ in pairs], [t for _, t in pairs])
        self._version = -1
        self._rows_version = None  # an entity may have become a quaternion one: look again
        self._left = None

    def _quaternion_rows(self, table) -> np.ndarray:
        """Rows whose orientation is set (found again only when the rows changed)."""
        if self._rows_version != (id(table), table.version):
            self._rows = np.flatnonzero(~np.isnan(table.column(ORIENTATION)[:table.count, 3]))
            self._rows_version = (id(table), table.version)
        return self._rows

    def _state(self, table, n: int) -> tuple:
        """What this step's products read and write, as bytes (compared with the last step's)."""
        orientation = table.column(ORIENTATION)[:n].tobytes() if ORIENTATION in table.extra else None
        return (table.trs[:n].tobytes(), orientation, table.local[:n].tobytes(), table.world[:n].tobytes())

    def process(self, dt: float) -> None:
        table = self.app.resource(TransformTable)
        n = table.count
        if not n:
            return
        left = self._left
        if left is not None and left[0] is table and left[1] == (table.version, n) and left[2] == self._state(table, n):
            return  # nothing moved since the last step, and nobody wrote its matrices (a small table only)
        root_stop, levels = table.plan()
        trs, local, world = table.trs, table.local[:n], table.world
        math3d.compose(trs[:n, 0], trs[:n, 1], trs[:n, 2], out=local)
        if ORIENTATION in table.extra:  # quaternion entities: T R(q) S instead of T Rx Ry Rz S
            rows = self._quaternion_rows(table)
            local[rows] = math3d.compose_quaternion(trs[rows, 0], table.column(ORIENTATION)[rows], trs[rows, 2])
        world[:root_stop] = local[:root_stop]
        for start, stop, parents, orphans in levels:
            if stop - start == 1:  # a chain: one 4x4 product is cheaper than a stacked one
                np.matmul(world[parents[0]], local[start], out=world[start])
            else:
                np.matmul(world[parents], local[start:stop], out=world[start:stop])
            if orphans is not None:  # entities whose parent has no Transform: roots
                world[start + orphans] = local[start + orphans]
        self._left = _Left((table, (table.version, n), self._state(table, n))) if n <= SKIP_ROWS else None
