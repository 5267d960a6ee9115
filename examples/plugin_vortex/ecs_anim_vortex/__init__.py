"""A vortex force for ecs-anim emitters, shipped as a separate package (see README.md).

Only the public API is used: ``Plugin``, the force form (``Force``, a rule function over named
fields and parameters, registered in ``FORCES``) and the schema DSL. The rule ``vortex`` is
written once: ecs-anim runs it on numpy columns or compiles it into the fused particle pass.
"""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin
from ecs_anim.components.forces import FORCES, Force, ForceKind
from ecs_anim.schema import Float, Record, Vec

__all__ = ["Vortex", "VortexPlugin", "vortex"]


SCHEMA = Record(
    {
        "center": Vec(3, default=(0, 0, 0), doc="metres, world space, a point on the axis"),
        "axis": Vec(3, default=(0, 1, 0), nonzero=True, doc="direction of the axis (normalised)"),
        "strength": Float(default=1.0, doc="F = strength * (axis x (x - center)): newtons per metre from the axis, tangential"),
        "pull": Float(default=0.0, doc="newtons per metre, towards the axis"),
    },
)


def vortex(position, center, matrix):
    """The vortex rule: F = M (x - center), newtons, float32; M (a (9,) row-major float32 3 x 3)
    is strength [axis]x - pull (I - axis axis^T), so F = strength axis x d - pull (d minus its
    part along the axis), d = x - center."""
    dx, dy, dz = position[0] - center[0], position[1] - center[1], position[2] - center[2]
    return (matrix[0] * dx + matrix[1] * dy + matrix[2] * dz,
            matrix[3] * dx + matrix[4] * dy + matrix[5] * dz,
            matrix[6] * dx + matrix[7] * dy + matrix[8] * dz)


class Vortex(Force):
    """F = strength * (axis x (x - center)) - pull * r, r = (x - center) minus its part along axis.

    Depends on each particle's position (the rule reads the field ``position``).
    """

    kernel = vortex

    def __init__(self, center, axis, strength: float, pull: float = 0.0):
        self.center = np.asarray(center, dtype=np.float32).reshape(3)
        axis = np.asarray(axis, dtype=np.float64).reshape(3)
        self.axis = (axis / np.linalg.norm(axis)).astype(np.float32)
        self.strength, self.pull = float(strength), float(pull)
        # axis x d is the matrix K @ d; -pull * (d - (d.a) a) = -pull (I - a a^T) d: both linear in d
        a = self.axis.astype(np.float64)
        cross = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        self.matrix = (self.strength * cross - self.pull * (np.eye(3) - np.outer(a, a))).astype(np.float32)

    def parameters(self, t: float) -> dict:
        return {"center": self.center, "matrix": self.matrix.reshape(-1)}

    def __repr__(self) -> str:
        return f"Vortex(axis {self.axis.tolist()}, strength {self.strength:g}, pull {self.pull:g})"


class VortexPlugin(Plugin):
    """Force kind ``vortex``: a swirl about an axis (see Vortex)."""

    name = "vortex"

    def build(self, app: App) -> None:
        app.register(FORCES, "vortex", ForceKind(
            SCHEMA, lambda value, ctx: Vortex(value["center"], value["axis"], value["strength"], value["pull"]),
            doc="{center, axis, strength, pull}: swirl about an axis (the example plugin, examples/plugin_vortex)"))
