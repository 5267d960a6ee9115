"""Transform propagation: world = parent world @ local, through the whole hierarchy."""

from __future__ import annotations

import numpy as np

from ecs_anim import Stage, System, math3d
from ecs_anim.components.transform import Transform


class TransformPropagationSystem(System):
    """Writes Transform.world for every entity, parents before children, every step.

    Stage KEYFRAMING, after KeyframingSystem; anything that reads world matrices in that
    stage (e.g. a collider that follows an animated entity) orders itself after this.

    Batched: every local matrix in one closed-form ``math3d.compose`` over the stacked
    translations, rotations and scales, then one stacked product per depth of the hierarchy
    (all entities of a depth at once). Each step's worlds are one new (E, 4, 4) array and
    Transform.world is a view of its row, so a world matrix read in an earlier step keeps its
    value.
    """

    stage = Stage.KEYFRAMING
    _order: list = []  # until the first reset(): nothing to propagate
    _levels: list = []
    _quaternion_rows: list = []

    def reset(self) -> None:
        # the hierarchy only changes when the world is rebuilt, so sort it once here
        self._order = sorted((t for _, t in self.query(Transform)), key=lambda t: t.depth)
        row = {id(t): i for i, t in enumerate(self._order)}
        parents = [self.app.try_component(t.parent, Transform) if t.parent is not None else None
                   for t in self._order]
        parent_row = np.array([-1 if p is None else row[id(p)] for p in parents], dtype=np.int64)
        # one (rows, parent rows) pair per depth below the roots; an entity whose parent has no
        # Transform is a root at any depth
        # entities whose rotation is a quaternion (orientation) get their rotation block from it
        self._quaternion_rows = [i for i, t in enumerate(self._order) if t.orientation is not None]
        depths = np.array([t.depth for t in self._order], dtype=np.int64)
        self._levels = []
        for depth in np.unique(depths):
            rows = np.flatnonzero((depths == depth) & (parent_row >= 0))
            if len(rows):
                self._levels.append((rows, parent_row[rows]))

    def process(self, dt: float) -> None:
        order = self._order
        if not order:
            return
        worlds = math3d.compose(np.array([t.translation for t in order]), np.array([t.rotation for t in order]),
                                np.array([t.scale for t in order]))
        if self._quaternion_rows:
            rows = self._quaternion_rows
            worlds[rows] = math3d.compose_quaternion(worlds[rows, :3, 3], np.array([order[i].orientation for i in rows]),
                                                     np.array([order[i].scale for i in rows]))
        for rows, parents in self._levels:
            if len(rows) == 1:  # a chain: one 4x4 product is cheaper than a stacked one
                worlds[rows[0]] = worlds[parents[0]] @ worlds[rows[0]]
            else:
                worlds[rows] = worlds[parents] @ worlds[rows]
        for transform, world in zip(order, worlds):
            transform.world = world
