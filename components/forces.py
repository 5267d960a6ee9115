"""Forces: the YAML ``forces:`` list of an emitter entity, built through a registry plugins extend.

A force is a rule written once (docs/plugins.md, forces): a plain function over named
per-particle fields and named parameters that returns (fx, fy, fz) newtons. The framework runs
it vectorised in numpy over the pool (the numpy path) or compiles it into the fused particle
pass (systems/particles/fused_step.py), with the same float32 arithmetic on both::

    def drag(velocity, k):                      # velocity: a field; k: a parameter
        vx, vy, vz = velocity
        return vx * k, vy * k, vz * k

    class Drag(Force):
        kernel = drag
        def __init__(self, k):
            self.k = np.float32(-k)
        def parameters(self, t):
            return {"k": self.k}

    app.register(FORCES, "drag", ForceKind(SCHEMA, lambda value, ctx: Drag(value["k"])))

The force API:

- ``kernel``: the rule function. Its parameters named like a field of components/particles.FIELDS
  (``position``, ``velocity``, ``color``, ``age``, ``birth``) receive each particle's value at
  the start of the step (vectors as (x, y, z) tuples); the others receive the values of
  ``parameters(t)`` of those names. It uses arithmetic, comparisons, ``np.sqrt``/``np.maximum``
  style ufuncs and ``np.float32``/``np.float64`` casts only, so it runs on numpy columns and,
  compiled, on one particle; write constants as ``np.float32(2.0)`` (a bare ``2.0`` is float64
  in the kernel and float32 beside a float32 column in numpy). Each component of its result
  is rounded to float32 and the forces are summed in float32 in YAML order.
- ``parameters(t)``: name -> value at time ``t`` (the START of the step), once per step:
  numbers (``np.float32``/``np.float64``), tuples or arrays.
- ``uniform``: derived: a kernel that reads no field is the same on every particle; it is
  evaluated once per step (``total``) and added as one vector, like the constant force.
- A force without a kernel (a subclass that only overrides ``accumulate(pool, t, out)``, a
  numpy pass adding newtons into ``out``) cannot be compiled: its pool steps on the numpy path,
  and ``validate``/``inspect`` print a note naming it.

Forces are summed inside ``DynamicsSystem`` (stage DYNAMICS) at the start of each step; there
is no separate accumulation system. Systems that change velocities (collisions) run
``after=DynamicsSystem``.
"""

from __future__ import annotations

import types as _types
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ecs_anim.components.particles import FIELDS, Particles, compile_problem, field_columns, rule_inputs
from ecs_anim.registries import Registry
from ecs_anim.schema import List, OneKey, Vec

CHUNK = 1 << 16
"""Particles per block when a force runs on the numpy path (its temporaries stay in cache)."""


@dataclass(slots=True)
class ForceKind:
    """One item kind of an emitter's ``forces:`` list: ``{kind: value}``.

    schema : checks ``value``
    build  : ``build(value, ctx) -> Force``, the object DynamicsSystem sums
    """

    schema: Any
    build: Callable[[Any, Any], Any]
    doc: str = ""


FORCES = Registry("forces", ForceKind, "force kind")
"""The force kinds of ``forces:`` (``app.register(FORCES, kind, ForceKind(...))``; ``constant``
built in, ``drag`` and ``wind`` by their plugins)."""

REGISTRY = FORCES


class Force:
    """Base of force objects: a rule and its parameters (see the module docstring)."""

    kernel: Callable | None = None  #: the rule: named fields and parameters -> (fx, fy, fz) newtons

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        kernel = cls.__dict__.get("kernel")
        if isinstance(kernel, _types.FunctionType):  # a plain function, not a method of the force
            cls.kernel = staticmethod(kernel)

    def parameters(self, t: float) -> dict:
        """The rule's parameters at time ``t`` (seconds, the start of the step): name -> value."""
        return {}

    @property
    def reads(self) -> tuple[str, ...]:
        """The per-particle fields the rule reads."""
        return tuple(name for name in rule_inputs(self.kernel) if name in FIELDS) if self.kernel else ()

    @property
    def uniform(self) -> bool:
        """True when the rule reads no field: the same (3,) vector on every particle (``total``)."""
        return self.kernel is not None and not self.reads

    @property
    def compile_problem(self) -> str | None:
        """Why this force cannot be fused into the compiled pass, or None."""
        if self.kernel is None:
            return "it has only a numpy form (accumulate), no rule function"
        return None if self.uniform else compile_problem(self.kernel)

    def total(self, t: float) -> np.ndarray:
        """The (3,) newtons on every particle at time ``t`` (uniform forces only)."""
        if not self.uniform:
            raise TypeError(f"{type(self).__name__} is not uniform; use accumulate()")
        return np.array(self.kernel(**self.parameters(t)))

    def accumulate(self, pool, t: float, out: np.ndarray) -> None:
        """Add this force at time ``t`` on each particle of ``pool`` into ``out`` (N, 3) float32
        newtons: the rule on numpy columns, block by block, each component rounded to float32."""
        if self.uniform:
            out += self.total(t).astype(np.float32)
            return
        params, names = self.parameters(t), rule_inputs(self.kernel)
        for s in range(0, pool.count, CHUNK):
            e = min(s + CHUNK, pool.count)
            args = [field_columns(getattr(pool, name), name, s, e) if name in FIELDS else params[name] for name in names]
            result = self.kernel(*args)
            for axis in range(3):
                out[s:e, axis] += np.asarray(result[axis]).astype(np.float32, copy=False)


def constant(vector):
    """The constant force's rule: the same newtons on every particle."""
    return vector[0], vector[1], vector[2]


class ConstantForce(Force):
    """The same force, in newtons, on every particle at every time (e.g. gravity m g)."""

    kernel = constant

    def __init__(self, vector):
        self.vector = np.asarray(vector, dtype=np.float32).reshape(3)

    def parameters(self, t: float) -> dict:
        return {"vector": self.vector}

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
    notes  : the forces that cannot be compiled and why (``validate`` and ``inspect`` print them)
    """

    forces: list[Force] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @classmethod
    def from_yaml(cls, value: list, ctx) -> "Forces":
        registry = ctx.app.registry(REGISTRY)
        ctx.defer(lambda: _check_emitter_given(ctx))
        forces = cls([registry[kind].build(item, ctx) for kind, item in value])
        for (kind, _), force in zip(value, forces.forces):
            why = force.compile_problem if force is not None else None
            if why:
                forces.notes.append(f"entity {ctx.name!r}: force {kind!r} cannot be compiled ({why}); "
                                    "its pool steps on the slower numpy path")
        return forces


def _check_emitter_given(ctx) -> None:
    """forces: act on the entity's particle pool; without an emitter: they would do nothing."""
    if ctx.app.try_component(ctx.entity, Particles) is None and not ctx.reported("emitter"):
        ctx.error("act on the particles of this entity's emitter:, and it has none (add an emitter: or remove forces:)")
