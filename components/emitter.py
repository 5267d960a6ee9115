"""Emitter: where and how an entity's particles are born, how long they live, how they move."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecs_anim.schema import INVALID, Enum, Float, Int, Range, Record, Vec

from .particles import Particles

MAX_COUNT = 50_000_000
"""Largest pool one emitter may ask for (about 3 GB of particle state)."""

SHAPES = ("point",)
"""Source shapes; systems/emission.py has one source function per shape (SOURCES)."""

INTEGRATORS = ("explicit_euler", "semi_implicit")

SHAPE_DOC = "source shape: where births happen (plugins add shapes, with keys of their own)"

SCHEMA = Record(
    {
        "count": Int(default=100, min=1, max=MAX_COUNT,
                     doc="particles in the pool; all are born at time 0 and the pool stays full"),
        "shape": Enum(SHAPES, default="point", doc=SHAPE_DOC),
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
    },
    validate=lambda value, nodes, node, where: _check_shape_keys(value, nodes, where),
    doc="the entity's pool of count particles: where they are born, how fast, in what colour, how long they live",
)

SHAPE_KEYS: dict[str, set[str]] = {"point": set()}
"""Shape -> the keys only that shape takes (filled by register_shape)."""


def _check_shape_keys(value, nodes, where):
    """A key that belongs to another shape is a mistake (e.g. ``size`` without ``shape: box``)."""
    shape, ok = value["shape"], True
    for key, key_node in nodes.items():
        owners = [s for s, keys in SHAPE_KEYS.items() if key in keys]
        if owners and shape not in owners:
            where.child(key).fail(key_node, f"applies only to shape {' or '.join(owners)}; this emitter's shape is {shape!r}")
            ok = False
    return value if ok else INVALID


def register_shape(name: str, fields: dict | None = None) -> None:
    """Hook for source-shape plugins: accept ``shape: name`` in ``emitter:`` and the shape's own
    keys ``fields`` (schemas with defaults); their values reach the source function (put it in
    systems/emission.SOURCES) as ``emitter.params[key]``. Module-wide and idempotent, like SOURCES."""
    global SHAPES
    if name not in SHAPES:
        SHAPES = SHAPES + (name,)
        SCHEMA.fields["shape"] = Enum(SHAPES, default="point", doc=SHAPE_DOC)
    for key, schema in (fields or {}).items():
        SCHEMA.fields.setdefault(key, schema)
    SHAPE_KEYS.setdefault(name, set()).update(fields or {})


@dataclass(slots=True)
class Emitter:
    """An entity's particle source and the rules its particles follow (YAML ``emitter:``).

    count           : particles in the pool
    shape           : "point" (see SHAPES)
    position        : (3,) float64, metres, source point in the entity's local space
    speed_min/max   : m/s, speed at birth uniform in [speed_min, speed_max]
    color           : (3,) float64, linear RGB; color_variation (3,) float64 added times u in [0, 1)
    age_min/max     : seconds; age < age_min never dies, age >= age_max always dies, between
                      dead when (age - age_min) / (age_max - age_min) > u (DESIGN §4)
    mass            : kilograms per particle
    integrator      : "explicit_euler" (x += v dt, then v += F/m dt) or "semi_implicit" (v first)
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
    params: dict = None  #: the whole checked ``emitter:`` value, incl. keys of register_shape

    schema = SCHEMA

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
        )
        try:
            pool = Particles(emitter.count)
        except MemoryError:
            raise ValueError(f"emitter.count: not enough memory for {emitter.count} particles") from None
        pool.mass.fill(emitter.mass)
        pool.uniform_mass = float(np.float32(emitter.mass))
        return emitter, pool
