"""Transform: translation, rotation (degrees, X then Y then Z) and scale in a hierarchy."""

from __future__ import annotations

import numpy as np

from ecs_anim import math3d
from ecs_anim.components.transform_table import ROTATION, SCALE, TRANSLATION, TransformTable
from ecs_anim.schema import Record, Vec

ORIENTATION = "orientation"
"""The TransformTable column of quaternion rotations: (C, 4) float64 [x, y, z, w], NaN on the
rows of Euler entities; added when the first entity gets an orientation."""

SCHEMA = Record(
    {
        "translation": Vec(3, default=(0, 0, 0), doc="metres in the parent's space"),
        "rotation": Vec(3, default=(0, 0, 0),
                        doc="degrees about x, y, z; the local matrix is T Rx Ry Rz S (column vectors)"),
        "scale": Vec(3, default=(1, 1, 1), doc="per-axis factors"),
        "orientation": Vec(4, default=None, nonzero=True,
                           doc="a unit quaternion [x, y, z, w] (glTF, three.js and scipy order; normalised on "
                               "load) used instead of rotation: the local matrix is T R(q) S; never both"),
    },
    default={"translation": (0, 0, 0), "rotation": (0, 0, 0), "scale": (1, 1, 1), "orientation": None},
    validate=lambda value, nodes, node, where: (
        where.child("orientation").fail(nodes["orientation"], "an entity's rotation is Euler degrees (rotation:) "
                                        "or a quaternion (orientation:), never both")
        if "rotation" in nodes and "orientation" in nodes else value),
    doc="where the entity is in its parent's space; every entity has one (identity when left out)",
)


def _trs_view(index: int, doc: str) -> property:
    """A Transform attribute that reads and writes property ``index`` of the row's trs."""

    def get(self) -> np.ndarray:
        return self._table.trs[self._row, index]

    def set(self, value) -> None:
        self._table.trs[self._row, index] = value

    return property(get, set, doc=doc)


class Transform:
    """Where an entity is: local values, its parent and children, and its world matrix.

    The values live in a row of the App's TransformTable (the ``app.resource(TransformTable)``); the attributes
    are views of that row, so ``t.translation[1] = 2`` and ``t.rotation = (0, 90, 0)`` both
    write the table, and systems that work on every entity read the table's columns instead.
    A Transform made by hand (``Transform(translation=...)``) keeps its row in a table of its
    own until the App adopts it (when its entity's transforms are planned, see
    TransformTable.adopt).

    translation : (3,) float64, metres, in the parent's space
    rotation    : (3,) float64, degrees, applied as Rx(rx) Ry(ry) Rz(rz)
    orientation : (4,) float64 unit quaternion [x, y, z, w] used instead of rotation, or None
                  (an Euler entity); the table's "orientation" column, NaN on Euler rows
    scale       : (3,) float64
    world       : (4, 4) float64, parent world @ local; written by TransformPropagationSystem
                  in place every step (copy it to keep one step's value)
    parent      : entity id of the parent, None for a root
    children    : list of the children's entity ids
    depth       : 0 for roots; parents always have a smaller depth than their children
    """

    __slots__ = ("_table", "_row", "children")

    schema = SCHEMA

    def __init__(self, translation=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0),
                 parent: int | None = None, children: list[int] | None = None, world=None, depth: int = 0):
        table = TransformTable(capacity=1)
        table.add(0, self, parent, (translation, rotation, scale))
        self._table, self._row = table, 0
        self.children = [] if children is None else children
        self.depth = depth
        if world is not None:
            self.world = world

    @classmethod
    def _in_row(cls, table: TransformTable, entity: int, parent: int | None, trs) -> "Transform":
        """A Transform on a new row of ``table`` (no private table in between: scene loading)."""
        t = cls.__new__(cls)
        t._table, t.children = table, []
        t._row = table.add(entity, t, parent, trs)
        return t

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Transform":
        t = cls._in_row(ctx.app.resource(TransformTable), ctx.entity, ctx.parent,
                        (value["translation"], value["rotation"], value["scale"]))
        if value["orientation"] is not None:
            t.orientation = value["orientation"] / np.linalg.norm(value["orientation"])
        if ctx.parent is not None:
            parent = ctx.app.try_component(ctx.parent, Transform)
            if parent is not None:
                parent.children.append(ctx.entity)
        return t

    def on_add(self, app, entity: int, parent: int | None) -> None:
        """Link this entity under ``parent`` (None: a root): its parent, depth and the
        parent's children (``App.spawn`` calls this for the entities a builder spawns)."""
        self.parent = parent
        if parent is not None:
            above = app.try_component(parent, Transform)
            above.children.append(entity)
            self.depth = above.depth + 1

    # ---- the row's values, as views ---------------------------------------------------------
    translation = _trs_view(TRANSLATION, "(3,) float64 view, metres, in the parent's space")
    rotation = _trs_view(ROTATION, "(3,) float64 view, degrees about x, y, z")
    scale = _trs_view(SCALE, "(3,) float64 view, per-axis factors")

    @property
    def orientation(self) -> np.ndarray | None:
        """(4,) float64 view of the row's unit quaternion [x, y, z, w], or None: Euler rotation."""
        if ORIENTATION not in self._table.extra:
            return None
        q = self._table.column(ORIENTATION)[self._row]
        return None if np.isnan(q[3]) else q

    @orientation.setter
    def orientation(self, value) -> None:
        if ORIENTATION not in self._table.extra:
            self._table.add_column(ORIENTATION, (4,), np.nan)
        self._table.column(ORIENTATION)[self._row] = np.nan if value is None else value

    @property
    def world(self) -> np.ndarray:
        return self._table.world[self._row]

    @world.setter
    def world(self, value) -> None:
        self._table.world[self._row] = value

    @property
    def parent(self) -> int | None:
        parent = int(self._table.parent[self._row])
        return None if parent < 0 else parent

    @parent.setter
    def parent(self, value: int | None) -> None:
        self._table.parent[self._row] = -1 if value is None else value
        self._table.version += 1  # the hierarchy changed: plan again

    @property
    def depth(self) -> int:
        return int(self._table.depth[self._row])

    @depth.setter
    def depth(self, value: int) -> None:
        self._table.depth[self._row] = value
        self._table.version += 1

    @property
    def row(self) -> int:
        """This transform's row in its table (rows move: read it again after a rebuild)."""
        return self._row

    def local(self) -> np.ndarray:
        """Local matrix T @ Rx @ Ry @ Rz @ S, or T @ R(orientation) @ S (4, 4)."""
        if self.orientation is not None:
            return math3d.compose_quaternion(self.translation, self.orientation, self.scale)
        return math3d.compose(self.translation, self.rotation, self.scale)

    def _detach(self, table: TransformTable, row: int) -> None:
        """Called by ``table.remove``: keep this transform's values in a table of its own."""
        own = TransformTable(capacity=1)
        parent = int(table.parent[row])
        own.add(0, self, None if parent < 0 else parent, table.trs[row])
        own.world[0], own.depth[0] = table.world[row], table.depth[row]
        orientation = None if self.orientation is None else self.orientation.copy()
        self._table, self._row = own, 0
        if orientation is not None:
            self.orientation = orientation

    def __repr__(self) -> str:
        return (f"Transform(translation={self.translation.tolist()}, rotation={self.rotation.tolist()}, "
                f"scale={self.scale.tolist()}, parent={self.parent})")
