"""A vortex force for ecs-anim emitters, shipped as a separate package (see README.md).

Only the public API is used: ``Plugin``, ``Force``/``register_force`` and the schema DSL.
"""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin
from ecs_anim.components.forces import Force
from ecs_anim.schema import Float, Record, Vec

__all__ = ["Vortex", "VortexPlugin"]


SCHEMA = Record(
    {
        "center": Vec(3, default=(0, 0, 0), doc="metres, world space, a point on the axis"),
        "axis": Vec(3, default=(0, 1, 0), nonzero=True, doc="direction of the axis (normalised)"),
        "strength": Float(default=1.0, doc="newtons per metre of distance from the axis, tangential"),
        "pull": Float(default=0.0, doc="newtons per metre, towards the axis"),
    },
)


class Vortex(Force):
    """F = strength * (axis x (x - center)) - pull * r, r = (x - center) minus its part along axis.

    Depends on each particle's position: vectorised over the pool with its scratch array.
    """

    uniform = False

    def __init__(self, center, axis, strength: float, pull: float = 0.0):
        self.center = np.asarray(center, dtype=np.float32).reshape(3)
        axis = np.asarray(axis, dtype=np.float64).reshape(3)
        self.axis = (axis / np.linalg.norm(axis)).astype(np.float32)
        self.strength, self.pull = float(strength), float(pull)
        # axis x d is the matrix K @ d: one (N,3)x(3,3) product per step
        a = self.axis.astype(np.float64)
        cross = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        # -pull * (d - (d.a) a) = -pull (I - a a^T) d; both parts are linear in d
        self.matrix = (self.strength * cross - self.pull * (np.eye(3) - np.outer(a, a))).astype(np.float32)

    def accumulate(self, pool, t: float, out: np.ndarray) -> None:
        d = pool.scratch
        np.subtract(pool.position, self.center, out=d)
        out += d @ self.matrix.T

    def __repr__(self) -> str:
        return f"Vortex(axis {self.axis.tolist()}, strength {self.strength:g}, pull {self.pull:g})"


class VortexPlugin(Plugin):
    """Force kind ``vortex``: a swirl about an axis (see Vortex)."""

    name = "vortex"

    def build(self, app: App) -> None:
        app.register_force("vortex", SCHEMA,
                       lambda value, ctx: Vortex(value["center"], value["axis"], value["strength"], value["pull"]),
                       doc="{center, axis, strength, pull}: swirl about an axis")
