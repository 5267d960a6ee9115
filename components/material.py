"""Material: how a mesh looks."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecs_anim.schema import Float, Record, Vec


@dataclass(slots=True)
class Material:
    """Surface colour of a mesh.

    color     : (3,) float64, linear RGB in [0, 1]
    shininess : Blinn-Phong exponent; 0 means Lambert only
    """

    color: np.ndarray = field(default_factory=lambda: np.array([0.8, 0.8, 0.8]))
    shininess: float = 32.0

    schema = Record(
        {
            "color": Vec(3, default=(0.8, 0.8, 0.8), min=0.0, doc="linear RGB, each >= 0"),
            "shininess": Float(default=32.0, min=0.0, doc="Blinn-Phong exponent; 0 for Lambert"),
        },
        doc="how the entity's mesh looks (grey when left out)",
    )

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Material":
        return cls(np.array(value["color"]), value["shininess"])
