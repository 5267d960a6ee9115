"""Drag: linear air resistance F = -k v on every particle.

YAML, as an item of an emitter entity's ``forces:``: ``{drag: 0.5}`` or ``{drag: {k: 0.5}}``,
k in kg/s. Under explicit Euler with drag alone, speed decays as (1 - k dt / m)^n after n
steps (stable while k dt / m < 2, monotone while < 1); a constant force F0 plus drag tends to
the terminal velocity F0 / k.
"""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin
from ecs_anim.components.forces import FORCES, Force, ForceKind
from ecs_anim.schema import Either, Float, Record

SCHEMA = Either(
    Float(min=0.0, doc="k, kg/s"),
    Record({"k": Float(min=0.0, doc="kg/s")}),
    doc="k in kg/s, a number or {k: number}: F = -k v on each particle; with gravity m g the terminal speed is m g / k",
)


def drag(velocity, minus_k):
    """The drag rule: F = v (-k), newtons, float32."""
    vx, vy, vz = velocity
    return vx * minus_k, vy * minus_k, vz * minus_k


class Drag(Force):
    """Linear drag F = -k v (newtons) with k in kg/s; depends on each particle's velocity."""

    kernel = drag

    def __init__(self, k: float):
        self.k = float(k)

    def parameters(self, t: float) -> dict:
        return {"minus_k": np.float32(-self.k)}

    def __repr__(self) -> str:
        return f"Drag(k={self.k:g} kg/s)"


def build_drag(value, ctx) -> Drag:
    return Drag(value["k"] if isinstance(value, dict) else value)


class DragPlugin(Plugin):
    """Force kind ``drag`` (see the module docstring)."""

    name = "drag"

    def build(self, app: App) -> None:
        app.register(FORCES, "drag", ForceKind(SCHEMA, build_drag, doc="k or {k}: F = -k v, k in kg/s"))
