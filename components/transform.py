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
    },
    default={"translation": (0, 0, 0), "rotation": (0, 0, 0), "scale": (1, 1, 1)},
)


@dataclass(slots=True)
class Transform:
    """Where an entity is: local values, its parent and children, and its world matrix.

    translation : (3,) float64, metres, in the parent's space
    rotation    : (3,) float64, degrees, applied as Rx(rx) Ry(ry) Rz(rz)
    scale       : (3,) float64
    world       : (4, 4) float64, parent world @ local; written by TransformPropagationSystem
    parent      : entity id of the parent, None for a root; children: entity ids
    """

    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    parent: int | None = None
    children: list[int] = field(default_factory=list)
    world: np.ndarray = field(default_factory=lambda: np.eye(4))
    depth: int = 0  #: 0 for roots; parents always have a smaller depth than their children

    schema = SCHEMA

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Transform":
        t = cls(
            translation=np.array(value["translation"], dtype=np.float64),
            rotation=np.array(value["rotation"], dtype=np.float64),
            scale=np.array(value["scale"], dtype=np.float64),
            parent=ctx.parent,
        )
        t.on_add(ctx.app, ctx.entity, ctx.parent)
        return t

    def on_add(self, app, entity: int, parent: int | None) -> None:
        """Link this entity under ``parent`` (None: a root): its parent, depth and the
        parent's children (``App.spawn`` calls this; a scene's entities link when built)."""
        self.parent = parent
        if parent is not None:
            above = app.try_component(parent, Transform)
            above.children.append(entity)
            self.depth = above.depth + 1

    def local(self) -> np.ndarray:
        """Local matrix T @ Rx @ Ry @ Rz @ S (4, 4)."""
        return math3d.compose(self.translation, self.rotation, self.scale)
