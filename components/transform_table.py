"""TransformTable: every entity's transform as one row of App-owned struct-of-arrays columns."""

from __future__ import annotations

import numpy as np

TRANSLATION, ROTATION, SCALE = 0, 1, 2
"""Index of each property in ``trs[row]``: translation, rotation, scale."""

PROPERTY_INDEX = {"translation": TRANSLATION, "rotation": ROTATION, "scale": SCALE}


class TransformTable:
    """The transforms of one world, one row per entity, rows dense (0 .. count-1).

    trs         : (C, 3, 3) float64; trs[r, 0] translation (metres, in the parent's space),
                  trs[r, 1] rotation (degrees, Rx Ry Rz), trs[r, 2] scale (factors). One array, so
                  keyframing lands every property of every entity with one scatter per group.
    local       : (C, 4, 4) float64, T Rx Ry Rz S of the row; written by TransformPropagationSystem
    world       : (C, 4, 4) float64, parent world @ local; written by TransformPropagationSystem
    entity      : (C,) int64, the esper entity of the row
    parent      : (C,) int64, the parent's entity, -1 for a root
    depth       : (C,) int64, 0 for roots, parent's depth + 1 below
    extra       : name -> (C, ...) array, columns a plugin adds with ``add_column`` (an orientation
                  quaternion, say); they move with the rows like the built-in ones
    row_of      : (E,) int64, entity -> row, -1 where the entity has no row
    owners      : list of the Transform of each row (its ``_row`` is kept right as rows move)

    C is the capacity (it doubles as rows are added); only rows below ``count`` are live. Rows
    move when an entity is removed (the last row fills the hole) and when ``plan()`` sorts them
    by depth, so code keeps entities, not rows, across a rebuild, and asks ``row_of`` again
    when ``version`` has changed. Views of a row (``Transform.translation``) are views of the
    current arrays: they stay valid while no row is added (adding happens while the world is
    built, never on a tick).
    """

    def __init__(self, capacity: int = 16):
        self.count = 0
        self.version = 0  #: bumped whenever a row is added, removed or moved
        self.extra: dict[str, tuple[np.ndarray, tuple, object]] = {}
        self.owners: list = []
        self._allocate(max(int(capacity), 1))
        self.row_of = np.full(16, -1, dtype=np.int64)
        self._plan: tuple | None = None

    # ---- storage -----------------------------------------------------------------------
    def _allocate(self, capacity: int) -> None:
        old = getattr(self, "trs", None)
        n = self.count
        trs = np.zeros((capacity, 3, 3))
        trs[:, SCALE] = 1.0
        local = np.broadcast_to(np.eye(4), (capacity, 4, 4)).copy()
        world = local.copy()
        entity = np.full(capacity, -1, dtype=np.int64)
        parent = np.full(capacity, -1, dtype=np.int64)
        depth = np.zeros(capacity, dtype=np.int64)
        if old is not None:
            for new, current in ((trs, self.trs), (local, self.local), (world, self.world), (entity, self.entity),
                                 (parent, self.parent), (depth, self.depth)):
                new[:n] = current[:n]
        self.trs, self.local, self.world = trs, local, world
        self.entity, self.parent, self.depth = entity, parent, depth
        for name, (column, shape, fill) in list(self.extra.items()):
            grown = np.empty((capacity, *shape), dtype=column.dtype)
            grown[:] = fill
            grown[:n] = column[:n]
            self.extra[name] = (grown, shape, fill)

    @property
    def translation(self) -> np.ndarray:
        """(C, 3) view of trs[:, 0], metres."""
        return self.trs[:, TRANSLATION]

    @property
    def rotation(self) -> np.ndarray:
        """(C, 3) view of trs[:, 1], degrees."""
        return self.trs[:, ROTATION]

    @property
    def scale(self) -> np.ndarray:
        """(C, 3) view of trs[:, 2], factors."""
        return self.trs[:, SCALE]

    @property
    def capacity(self) -> int:
        return len(self.entity)

    def add_column(self, name: str, shape: tuple, fill, dtype=np.float64) -> np.ndarray:
        """Add a per-row column (e.g. ``("orientation", (4,), (0, 0, 0, 1))``); existing and new
        rows start at ``fill``. Returns the (C, *shape) array (ask ``column(name)`` after adds)."""
        if name in self.extra or name in ("trs", "local", "world", "entity", "parent", "depth"):
            raise ValueError(f"the transform table already has a column {name!r}")
        column = np.empty((self.capacity, *shape), dtype=dtype)
        column[:] = fill
        self.extra[name] = (column, tuple(shape), fill)
        return column

    def column(self, name: str) -> np.ndarray:
        """The (C, ...) array of an added column."""
        return self.extra[name][0]

    # ---- rows ----------------------------------------------------------------------------
    def add(self, entity: int, owner, parent: int | None = None, trs=None) -> int:
        """A new row for ``entity`` (with ``owner``, its Transform); returns the row. ``trs``:
        its (3, 3) translation, rotation, scale (default: identity)."""
        if entity < len(self.row_of) and self.row_of[entity] >= 0:
            raise ValueError(f"entity {entity} already has a transform row")
        if self.count == self.capacity:
            self._allocate(2 * self.capacity)
        if entity >= len(self.row_of):
            grown = np.full(max(2 * len(self.row_of), entity + 1), -1, dtype=np.int64)
            grown[:len(self.row_of)] = self.row_of
            self.row_of = grown
        row = self.count
        self.count += 1
        self.entity[row] = entity
        self.parent[row] = -1 if parent is None else parent
        parent_row = self.row(parent)
        self.depth[row] = 0 if parent_row < 0 else self.depth[parent_row] + 1
        if trs is None:
            self.trs[row] = ((0, 0, 0), (0, 0, 0), (1, 1, 1))
        else:
            self.trs[row] = trs
        self.local[row] = self.world[row] = np.eye(4)
        for column, _, fill in self.extra.values():
            column[row] = fill
        self.row_of[entity] = row
        self.owners.append(owner)
        self.version += 1
        return row

    def adopt(self, entity: int, transform) -> int:
        """Give ``transform`` (made by hand, in a table of its own) a row here for ``entity``,
        with its values, parent, depth and world; it is a view of this table after."""
        source, source_row = transform._table, transform._row
        if source is self:
            return source_row
        parent = int(source.parent[source_row])
        row = self.add(entity, transform, None if parent < 0 else parent, source.trs[source_row])
        if self.row(parent) < 0:  # a parent without a row yet: keep the depth it was given
            self.depth[row] = source.depth[source_row]
        self.world[row] = source.world[source_row]
        for name, (column, shape, fill) in source.extra.items():  # e.g. an orientation
            if name not in self.extra:
                self.add_column(name, shape, fill, column.dtype)
            self.column(name)[row] = column[source_row]
        transform._table, transform._row = self, row
        return row

    def sync(self, entities, transforms) -> None:
        """Make the rows match the world's transforms: ``entities`` (n,) and ``transforms``
        (their Transform components). Transforms made by hand are adopted, rows of entities
        that lost their Transform (or were deleted) are removed."""
        entities = np.asarray(entities, dtype=np.int64)
        if len(entities) == self.count and np.array_equal(np.sort(entities), np.sort(self.entity[:self.count])):
            foreign = [i for i, t in enumerate(transforms) if t._table is not self]
            if not foreign:
                return
        present = set(entities.tolist())
        for entity in [int(e) for e in self.entity[:self.count] if int(e) not in present]:
            self.remove(entity)
        for entity, transform in zip(entities.tolist(), transforms):
            if transform._table is not self:
                if self.row(entity) >= 0:  # the entity's Transform was replaced
                    self.remove(entity)
                self.adopt(entity, transform)

    def row(self, entity: int | None) -> int:
        """The row of ``entity``, -1 when it has none."""
        if entity is None or entity < 0 or entity >= len(self.row_of):
            return -1
        return int(self.row_of[entity])

    def rows(self, entities) -> np.ndarray:
        """(n,) int64 rows of an array of entities (-1 where one has no row)."""
        entities = np.asarray(entities, dtype=np.int64)
        inside = (entities >= 0) & (entities < len(self.row_of))
        return np.where(inside, self.row_of[np.where(inside, entities, 0)], -1)

    def remove(self, entity: int) -> None:
        """Drop ``entity``'s row; the last row moves into it, so rows stay dense. Its children
        (rows whose parent it was) become roots."""
        row = self.row(entity)
        if row < 0:
            raise KeyError(f"entity {entity} has no transform row")
        last = self.count - 1
        owner = self.owners[row]
        owner._detach(self, row)
        if row != last:
            self._move(last, row)
        self.owners.pop()
        self.row_of[entity] = -1
        self.entity[last], self.parent[last] = -1, -1
        self.count = last
        live = self.parent[:self.count]
        live[live == entity] = -1
        self.depth[:self.count][live == -1] = 0
        self.version += 1

    def _move(self, source: int, target: int) -> None:
        for column in (self.trs, self.local, self.world, self.entity, self.parent, self.depth,
                       *(c for c, _, _ in self.extra.values())):
            column[target] = column[source]
        self.owners[target] = self.owners[source]
        self.owners[target]._row = target
        self.row_of[self.entity[target]] = target

    # ---- hierarchy -----------------------------------------------------------------------
    def plan(self) -> tuple[int, list[tuple[int, int, np.ndarray, np.ndarray | None]]]:
        """The propagation plan, rows sorted by depth first (once per change of rows):
        ``(root_stop, levels)``: rows 0:root_stop are roots (world = local), and each level
        ``(start, stop, parent_rows, orphans)`` is the contiguous rows start:stop of one depth
        below with their parents' rows (all in earlier levels); ``orphans`` (usually None) are
        positions in the level whose parent has no row, roots too."""
        if self._plan is not None and self._plan[0] == self.version:
            return self._plan[1], self._plan[2]
        n = self.count
        if np.any(np.diff(self.depth[:n]) < 0):
            self._permute(np.argsort(self.depth[:n], kind="stable"))
        parent_row = self.rows(self.parent[:n])
        has_parent = parent_row >= 0
        if np.any(self.depth[:n][has_parent] != self.depth[parent_row[has_parent]] + 1):
            self._recompute_depths(parent_row)  # a child added before its parent, a removed parent
            self._permute(np.argsort(self.depth[:n], kind="stable"))
            parent_row = self.rows(self.parent[:n])
        depth = self.depth[:n]
        starts = np.flatnonzero(np.diff(depth, prepend=-1)).tolist()
        stops = starts[1:] + [n]
        levels = []
        for start, stop in zip(starts[1:], stops[1:]):
            parents = parent_row[start:stop]
            orphans = np.flatnonzero(parents < 0)
            levels.append((start, stop, parents, orphans if len(orphans) else None))
        root_stop = stops[0] if n else 0
        self._plan = (self.version, root_stop, levels)
        return root_stop, levels

    def _recompute_depths(self, parent_row: np.ndarray) -> None:
        """Depths from the parent links, one array pass per level of the deepest chain."""
        n = self.count
        depth = np.zeros(n, dtype=np.int64)
        has_parent = parent_row >= 0
        for _ in range(n + 1):
            updated = np.where(has_parent, depth[np.maximum(parent_row, 0)] + 1, 0)
            if np.array_equal(updated, depth):
                self.depth[:n] = depth
                return
            depth = updated
        raise ValueError("the transform hierarchy has a cycle: an entity is its own ancestor")

    def _permute(self, order: np.ndarray) -> None:
        """Rows in the new order ``order`` (new row i holds old row order[i])."""
        n = self.count
        for column in (self.trs, self.local, self.world, self.entity, self.parent, self.depth,
                       *(c for c, _, _ in self.extra.values())):
            column[:n] = column[order]
        self.owners = [self.owners[i] for i in order.tolist()]
        for row, owner in enumerate(self.owners):
            owner._row = row
        self.row_of[self.entity[:n]] = np.arange(n)
        self.version += 1
