"""Forces: the YAML ``forces:`` list of an emitter entity, built through a registry plugins extend.

Writing a force kind (what a wind, drag or vortex plugin does)::

    from ecs_anim.components.forces import Force
    from ecs_anim.schema import Float, Record

    class Drag(Force):
        '''Linear drag F = -k v (newtons), k in kg/s.'''
        def __init__(self, k):
            self.k = float(k)
        def accumulate(self, pool, t, out):
            out -= self.k * pool.velocity          # out: (N, 3) float32 newtons, add into it

    class DragPlugin(Plugin):
        name = "drag"
        def build(self, app):
            app.register_force("drag", Record({"k": Float(positive=True)}),
                               lambda value, ctx: Drag(value["k"]))

and in a scene: ``forces: [{constant: [0, -10, 0]}, {drag: {k: 0.5}}]``.

The force API (all a kind must provide):

- ``accumulate(pool, t, out)``: add the force on every particle of ``pool`` (a
  ``Particles``) at time ``t`` (seconds, the START of the step being integrated: explicit Euler
  evaluates forces at the old state) into ``out``, an (N, 3) float32 array in newtons.
  Vectorised over the whole pool; use ``out=`` ufunc arguments or ``pool.scratch`` ((N, 3)
  float32, free to overwrite) to avoid big temporaries. Read ``pool.position``/``velocity``/
  ``mass``/``age``; never write the pool.
- ``uniform``: class attribute, True when the force is the same vector on every particle (it
  may still vary with time, like a gusting wind without spatial variation). Such a force also
  implements ``total(t) -> (3,)`` newtons; DynamicsSystem then adds it once as a vector
  instead of calling ``accumulate``, so a pool under only uniform forces is integrated in two
  memory passes. ``accumulate`` must still be correct for uniform forces.

- ``linear_drag``: class or instance attribute, kg/s, for a force that is exactly
  F = -linear_drag * v (the built-in drag): the fused particle step (systems/particles/fused_step.py)
  compiles it. A non-uniform force without it (None, the default) sends its pool down the block
  path: EmissionSystem, DynamicsSystem's numpy blocks calling ``accumulate``, AgingSystem.
  Both paths give the same results for the built-in forces; the block path is slower (about
  3x at 1M particles, benchmarks/README.md).

Forces are summed inside ``DynamicsSystem`` (stage DYNAMICS) at the start of each step; there
is no separate accumulation system. Systems that change velocities (collisions) run
``after=DynamicsSystem``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecs_anim.components.particles import Particles
from ecs_anim.registries import FORCES
from ecs_anim.schema import List, OneKey, Vec

REGISTRY = FORCES
"""Name of the app registry of force kinds (``ecs_anim.registries.ForceKind``, added by
``app.register_force``)."""


class Force:
    """Base of force objects: the force on every particle of a pool (see the module docstring)."""

    uniform: bool = False  #: True when the same (3,) vector acts on every particle; see total()
    linear_drag: float | None = None  #: kg/s when the force is -linear_drag * v (compiled by the fused step)

    def accumulate(self, pool, t: float, out: np.ndarray) -> None:
        """Add this force at time ``t`` on each particle of ``pool`` into ``out`` (N, 3) newtons."""
        out += self.total(t)

    def total(self, t: float) -> np.ndarray:
        """The (3,) newtons on every particle at time ``t`` (uniform forces only)."""
        raise TypeError(f"{type(self).__name__} is not uniform; use accumulate()")


class ConstantForce(Force):
    """The same force, in newtons, on every particle at every time (e.g. gravity m g)."""

    uniform = True

    def __init__(self, vector):
        self.vector = np.asarray(vector, dtype=np.float32).reshape(3)

    def accumulate(self, pool, t: float, out: np.ndarray) -> None:
        out += self.vector

    def total(self, t: float) -> np.ndarray:
        return self.vector

    def __repr__(self) -> str:
        return f"ConstantForce({self.vector.tolist()} N)"


def forces_schema(app) -> List:
    """Schema of ``forces:`` for ``app``: kinds are read from its registry at check time, so kinds
    that plugins register after this call are accepted."""
    options = lambda: {kind: fk.schema for kind, fk in app.registry(REGISTRY).items()}  # noqa: E731
    docs = lambda: {kind: fk.doc for kind, fk in app.registry(REGISTRY).items()}  # noqa: E731
    return List(OneKey(options, what="force kind", docs=docs), default=[],
                doc="forces on the particles of this entity's emitter, added up; each item is one {kind: value}")


CONSTANT_SCHEMA = Vec(3, doc="newtons, world space: the same force on every particle at every time; gravity on "
                      "1 kg is [0, -10, 0]")


@dataclass(slots=True)
class Forces:
    """The forces acting on an emitter entity's particles, summed by DynamicsSystem.

    forces : list of Force objects, in YAML order; each adds (N, 3) newtons for the pool.
    """

    forces: list[Force] = field(default_factory=list)

    @classmethod
    def from_yaml(cls, value: list, ctx) -> "Forces":
        registry = ctx.app.registry(REGISTRY)
        ctx.defer(lambda: _check_emitter_given(ctx))
        return cls([registry[kind].build(item, ctx) for kind, item in value])


def _check_emitter_given(ctx) -> None:
    """forces: act on the entity's particle pool; without an emitter: they would do nothing."""
    if ctx.app.try_component(ctx.entity, Particles) is None and not ctx.reported("emitter"):
        ctx.error("act on the particles of this entity's emitter:, and it has none (add an emitter: or remove forces:)")
