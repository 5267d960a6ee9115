"""Drag: linear air resistance F = -k v on every particle.

YAML, as an item of an emitter entity's ``forces:``: ``{drag: 0.5}`` or ``{drag: {k: 0.5}}``,
k in kg/s. Under explicit Euler with drag alone, speed decays as (1 - k dt / m)^n after n
steps (stable while k dt / m < 2, monotone while < 1); a constant force F0 plus drag tends to
the terminal velocity F0 / k.
"""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin
from ecs_anim.components.forces import Force
from ecs_anim.schema import Either, Float, Record

SCHEMA = Either(
    Float(min=0.0, doc="k, kg/s"),
    Record({"k": Float(min=0.0, doc="kg/s")}),
    doc="k in kg/s, a number or {k: number}: F = -k v on each particle; with gravity m g the terminal speed is m g / k",
)


class Drag(Force):
    """Linear drag F = -k v (newtons) with k in kg/s; depends on each particle's velocity."""

    uniform = False

    def __init__(self, k: float):
        self.k = float(k)
        self.linear_drag = self.k  # the fused step compiles F = -k v

    def accumulate(self, pool, t: float, out: np.ndarray) -> None:
        if self.k == 0.0:
            return
        scratch = pool.scratch
        np.multiply(pool.velocity, np.float32(-self.k), out=scratch)
        out += scratch

    def __repr__(self) -> str:
        return f"Drag(k={self.k:g} kg/s)"


def build_drag(value, ctx) -> Drag:
    return Drag(value["k"] if isinstance(value, dict) else value)


class DragPlugin(Plugin):
    """Force kind ``drag`` (see the module docstring)."""

    name = "drag"

    def build(self, app: App) -> None:
        app.register_force("drag", SCHEMA, build_drag, doc="k or {k}: F = -k v, k in kg/s")
