"""Emitter: where and how an entity's particles are born, how long they live, how they move."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ecs_anim import memory
from ecs_anim.registries import Registry
from ecs_anim.schema import INVALID, Enum, Float, Int, Range, Record, Vec, child_node

from .draws import PRECISIONS
from .particles import Particles, compile_problem


@dataclass(slots=True)
class EmitterShape:
    """One ``shape:`` of ``emitter:``: where and how its particles are born, written once as a
    rule (docs/plugins.md, emitter shapes).

    kernel     : the birth rule, ``kernel(<draw streams>, <parameters>) -> (position, velocity,
                 color)``, each an (x, y, z) tuple (rounded to float32 when stored); its
                 parameters named in ``draws`` receive that stream's draw for the newborn, the
                 others the values of ``parameters`` of those names. The numpy path calls it on
                 arrays of every newborn's draws; the fused pass compiles it per newborn.
    draws      : the rule's draw streams in order, name -> components/draws.F32, F64 or U32
                 (their columns: components/draws.columns)
    parameters : ``parameters(emitter, world) -> dict`` once per step (``world``: the entity's
                 (4, 4) world matrix; ``emitter.params[key]`` the values of ``fields``)
    fields     : the keys only this shape takes (name -> schema with a default); on an emitter of
                 another shape they are an error
    source     : a numpy-only form, ``source(emitter, world, rng, k) -> (position, velocity,
                 color)`` (``rng``: components/draws.Draws), for a shape without a rule: its pools
                 step on the numpy path, and ``validate`` prints a note
    """

    kernel: Callable | None = None
    draws: dict = field(default_factory=dict)
    parameters: Callable | None = None
    fields: dict = field(default_factory=dict)
    doc: str = ""
    source: Callable | None = None

    def __post_init__(self) -> None:
        for name, precision in self.draws.items():
            if precision not in PRECISIONS:
                raise ValueError(f"draw stream {name!r}: precision must be one of {PRECISIONS}, got {precision!r}")
        if self.kernel is None and self.source is None:
            raise ValueError("an emitter shape needs a kernel (the birth rule) or a numpy source")

    @property
    def compile_problem(self) -> str | None:
        """Why this shape cannot be fused into the compiled pass, or None."""
        return compile_problem(self.kernel) if self.kernel is not None else "it has only a numpy source, no rule function"


EMITTER_SHAPES = Registry("emitter shapes", EmitterShape, "emitter shape")
"""The ``shape:`` values of ``emitter:`` (``app.register(EMITTER_SHAPES, name, EmitterShape(...))``;
``point`` built in, ``box`` by its plugin)."""

MAX_COUNT = 50_000_000
"""Largest pool one emitter may ask for (about 3 GB of particle state)."""

MAX_PREWARM = 600.0
"""Longest prewarm in seconds (and at most MAX_PREWARM_STEPS steps of the scene's timestep)."""

MAX_PREWARM_STEPS = 100_000
"""Most steps a prewarm may take: each restart and reload pays them."""

INTEGRATORS = ("explicit_euler", "semi_implicit")

FIELDS = {
    "count": Int(default=100, min=1, max=MAX_COUNT,
                 doc="particles in the pool; all are born at time 0 and the pool stays full"),
    "shape": None,  # the app's registered shapes, filled in by EmitterSchema
    "position": Vec(3, default=(0, 0, 0), doc="metres, source point in the entity's own space; births happen "
                    "there through the entity's world matrix at the time of birth, so a moving emitter leaves a trail"),
    "speed": Range(default=(0.0, 1.0), min=0.0, doc="m/s, speed at birth uniform in [min, max]; the direction is "
                   "uniform on the unit sphere in world space (the entity's rotation does not turn it)"),
    "color": Vec(3, default=(1, 1, 1), doc="linear RGB at birth, plus u * color_variation"),
    "color_variation": Vec(3, default=(0, 0, 0), doc="added to color times u, u uniform in [0, 1) per channel"),
    "age": Range(default=(1.0, 2.0), min=0.0, doc="seconds, [age_min, age_max] of the death rule drawn every "
                 "step: younger than age_min never dies, age_max or older always dies, between dies when "
                 "(age - age_min) / (age_max - age_min) > u, u uniform in [0, 1)"),
    "mass": Float(default=1.0, positive=True, doc="kilograms per particle (the force is divided by it)"),
    "integrator": Enum(INTEGRATORS, default="explicit_euler", doc="explicit_euler: x += v dt, then v += F/m dt "
                       "(old v); semi_implicit: v first, then x with the new v"),
    "prewarm": Float(default=0.0, min=0.0, max=MAX_PREWARM, doc="seconds: start the emitter this long before "
                     "t = 0 (Unity's Prewarm, Godot's preprocess), so its particles are already spread out in the "
                     "first frame; at most 100 000 steps"),
}
"""The keys every shape takes; a registered shape adds its own after them."""


class EmitterSchema(Record):
    """The ``emitter:`` schema of one App: FIELDS, ``shape`` one of the app's registered
    emitter shapes (``EMITTER_SHAPES``), and every shape's own keys, each an error
    on an emitter of another shape (e.g. ``size`` without ``shape: box``)."""

    def __init__(self, app):
        self.shapes = app.registry(EMITTER_SHAPES)
        super().__init__(FIELDS, validate=self._check_shape_keys, doc="the entity's pool of count particles: where "
                         "they are born, how fast, in what colour, how long they live")

    @property
    def fields(self) -> dict:
        fields = dict(self._fields, shape=Enum(tuple(self.shapes), default="point", doc="source shape: where births "
                                               "happen (plugins add shapes, with keys of their own)"))
        for shape in self.shapes.values():
            for key, schema in shape.fields.items():
                fields.setdefault(key, schema)
        return fields

    @fields.setter
    def fields(self, value: dict) -> None:
        self._fields = value

    def _check_shape_keys(self, value, nodes, node, where):
        shape, ok = value["shape"], True
        for key, key_node in nodes.items():
            owners = [name for name, s in self.shapes.items() if key in s.fields]
            if owners and shape not in owners:
                where.child(key).fail(key_node, f"applies only to shape {' or '.join(owners)}; this emitter's shape is {shape!r}")
                ok = False
        return value if ok else INVALID


@dataclass(slots=True)
class Emitter:
    """An entity's particle source and the rules its particles follow (YAML ``emitter:``).

    count           : particles in the pool
    shape           : a registered emitter shape ("point", "box", ...: app.registry(EMITTER_SHAPES))
    position        : (3,) float64, metres, source point in the entity's local space
    speed_min/max   : m/s, speed at birth uniform in [speed_min, speed_max]
    color           : (3,) float64, linear RGB; color_variation (3,) float64 added times u in [0, 1)
    age_min/max     : seconds; age < age_min never dies, age >= age_max always dies, between
                      dead when (age - age_min) / (age_max - age_min) > u (the death rule,
                      docs/architecture.md)
    mass            : kilograms per particle
    integrator      : "explicit_euler" (x += v dt, then v += F/m dt) or "semi_implicit" (v first)
    prewarm         : seconds the emitter runs before t = 0 (systems/particles/prewarm.py)
    notes           : why its pool cannot take the compiled pass, when it cannot (``validate``
                      and ``inspect`` print them)
    """

    count: int
    shape: str
    position: np.ndarray
    speed_min: float
    speed_max: float
    color: np.ndarray
    color_variation: np.ndarray
    age_min: float
    age_max: float
    mass: float
    integrator: str
    params: dict = None  #: the whole checked ``emitter:`` value, incl. its shape's own keys
    prewarm: float = 0.0  #: seconds simulated before t = 0 (systems/particles/prewarm.py)
    notes: list = None

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> tuple["Emitter", Particles]:
        emitter = cls(
            count=value["count"],
            shape=value["shape"],
            position=np.array(value["position"], dtype=np.float64),
            speed_min=value["speed"][0],
            speed_max=value["speed"][1],
            color=np.array(value["color"], dtype=np.float64),
            color_variation=np.array(value["color_variation"], dtype=np.float64),
            age_min=value["age"][0],
            age_max=value["age"][1],
            mass=value["mass"],
            integrator=value["integrator"],
            params=value,
            prewarm=value["prewarm"],
            notes=[],
        )
        why = ctx.app.registry(EMITTER_SHAPES)[emitter.shape].compile_problem
        if why:
            emitter.notes.append(f"entity {ctx.name!r}: emitter shape {emitter.shape!r} cannot be compiled ({why}); "
                                 "its pool steps on the slower numpy path")
        steps = value["prewarm"] / ctx.timestep
        if steps > MAX_PREWARM_STEPS:
            ctx.error(f"{value['prewarm']:g} s takes {steps:,.0f} steps of {ctx.timestep * 1000:g} ms; "
                      f"at most {MAX_PREWARM_STEPS:,} are allowed", node=child_node(ctx.node, "prewarm"), key="emitter.prewarm")
            emitter.prewarm = 0.0
        if not memory.reserve(ctx, emitter.count * memory.BYTES_PER_PARTICLE, f"a pool of {emitter.count:,} particles",
                              child_node(ctx.node, "count"), "emitter.count", compiles=True,
                              render=emitter.count * memory.RENDER_BYTES_PER_PARTICLE):
            return None
        try:
            pool = Particles(emitter.count)
        except MemoryError:
            raise ValueError(f"emitter.count: not enough memory for {emitter.count} particles") from None
        pool.mass.fill(emitter.mass)
        pool.uniform_mass = float(np.float32(emitter.mass))
        return emitter, pool
