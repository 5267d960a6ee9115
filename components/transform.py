"""Transform: translation, rotation (degrees, X then Y then Z) and scale in a hierarchy."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecs_anim import math3d
from ecs_anim.schema import Record, Vec

SCHEMA = Record(
    {
        "translation": Vec(3, default=(0, 0, 0), doc="metres, in the parent's space"),
        "rotation": Vec(3, default=(0, 0, 0), doc="degrees about x, y, z; M = T Rx Ry Rz S"),
        "scale": Vec(3, default=(1, 1, 1), doc="per-axis scale factors"),
        "orientation": Vec(4, default=None, nonzero=True, doc="unit quaternion [x, y, z, w]; instead of rotation"),
    },
    default={"translation": (0, 0, 0), "rotation": (0, 0, 0), "scale": (1, 1, 1), "orientation": None},
    validate=lambda value, nodes, node, where: (
        where.child("orientation").fail(nodes["orientation"], "an entity's rotation is Euler degrees (rotation:) "
                                        "or a quaternion (orientation:), never both")
        if "rotation" in nodes and "orientation" in nodes else value),
)


@dataclass(slots=True)
class Transform:
    """Where an entity is: local values, its parent and children, and its world matrix.

    translation : (3,) float64, metres, in the parent's space
    rotation    : (3,) float64, degrees, applied as Rx(rx) Ry(ry) Rz(rz)
    orientation : (4,) float64 unit quaternion [x, y, z, w] used instead of rotation, or None
                  (an Euler entity); set from transform: or by orientation curves
    scale       : (3,) float64
    world       : (4, 4) float64, parent world @ local; written by TransformPropagationSystem
    rest_*      : the authored values, restored on restart
    """

    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    parent: int | None = None
    children: list[int] = field(default_factory=list)
    world: np.ndarray = field(default_factory=lambda: np.eye(4))
    depth: int = 0  #: 0 for roots; parents always have a smaller depth than their children
    orientation: np.ndarray | None = None

    schema = SCHEMA

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Transform":
        t = cls(
            translation=np.array(value["translation"], dtype=np.float64),
            rotation=np.array(value["rotation"], dtype=np.float64),
            scale=np.array(value["scale"], dtype=np.float64),
            parent=ctx.parent,
        )
        if value["orientation"] is not None:
            t.orientation = value["orientation"] / np.linalg.norm(value["orientation"])
        if ctx.parent is not None:
            parent = ctx.app.try_component(ctx.parent, Transform)
            parent.children.append(ctx.entity)
            t.depth = parent.depth + 1
        return t

    def local(self) -> np.ndarray:
        """Local matrix T @ Rx @ Ry @ Rz @ S, or T @ R(orientation) @ S (4, 4)."""
        if self.orientation is not None:
            return math3d.compose_quaternion(self.translation, self.orientation, self.scale)
        return math3d.compose(self.translation, self.rotation, self.scale)
