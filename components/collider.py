"""Collider: a surface particles bounce off (a plane, a sphere, or a registered shape), in its
entity's world space."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ecs_anim import math3d
from ecs_anim.registries import Registry
from ecs_anim.schema import Float, List, Record, Str, Vec, did_you_mean

COLLIDER_SHAPES = Registry("collider shapes", type, "collider shape")
"""The shapes of ``collider:`` (``app.register(COLLIDER_SHAPES, name, ShapeClass)``, a
ColliderShape subclass; ``plane`` and ``sphere`` built in, by the collision plugin)."""


class ColliderShape:
    """One kind of collider surface: the value of its YAML key, its placement in world space
    and how particles bounce off it. Subclass, set ``schema`` (a Record, the value of
    ``collider: {NAME: ...}``) and register it: ``app.register(COLLIDER_SHAPES, NAME, cls)``.

    A shape whose ``kernel`` is "plane" or "sphere" is resolved by the compiled collision kernel
    from ``pack()``; a shape without one (``kernel = None``, a plugin's) implements ``collide``,
    a vectorised numpy pass over a block of particles, run after the kernel's colliders.
    """

    schema: ClassVar[Record]
    kernel: ClassVar[str | None] = None

    def __init__(self, value: dict) -> None:  # pragma: no cover - abstract
        raise TypeError(f"{type(self).__name__} must implement __init__(value)")

    def place(self, world: np.ndarray) -> None:
        """Compute the world-space geometry from the entity matrix ``world`` (4, 4) float64."""
        raise TypeError(f"{type(self).__name__} must implement place(world)")

    def to_json(self) -> dict:
        """World-space geometry for ``inspect --json`` (empty before the first placement)."""
        return {}

    def summary(self) -> str:
        return type(self).__name__.lower()

    def pack(self) -> list[float]:
        """The kernel's row of this shape's world-space geometry (kernel shapes only)."""
        raise TypeError(f"{type(self).__name__} has no compiled kernel")

    def collide(self, x1: np.ndarray, v: np.ndarray, x0: np.ndarray, restitution: float, friction: float) -> int:
        """Bounce the paths x0 -> x1 ((n, 3) float32, this step's start and end) off the surface:
        write x1 and v of the particles that hit in place; return the number of hits."""
        raise TypeError(f"{type(self).__name__} must implement collide(x1, v, x0, restitution, friction)")


class Plane(ColliderShape):
    """An infinite plane (YAML ``plane: {point, normal}``); particles stay on its normal's side.

    point  : (3,) float64, metres, a point of the plane, in the entity's local space
    normal : (3,) float64, unit, the plane's outside (particles stay where (x - point).n >= 0)
    world_point, world_normal : the same in world space, after ``place``
    """

    kernel = "plane"
    schema = Record(
        {
            "point": Vec(3, default=(0, 0, 0), doc="metres, a point of the plane (entity space)"),
            "normal": Vec(3, default=(0, 1, 0), nonzero=True,
                          doc="the outside: particles stay where (x - point) . normal >= 0; normalised, non-zero"),
        },
        default=None,
        doc="an infinite plane",
    )

    def __init__(self, value: dict) -> None:
        normal = np.array(value["normal"], dtype=np.float64)
        self.point, self.normal = np.array(value["point"], dtype=np.float64), normal / np.linalg.norm(normal)
        self.world_point = self.world_normal = None

    def place(self, world: np.ndarray) -> None:
        self.world_point = world[:3, :3] @ self.point + world[:3, 3]
        normal = math3d.normal_matrix(world) @ self.normal
        length = np.linalg.norm(normal)
        # a plane scaled to nothing along two axes has no direction left: it keeps its own
        self.world_normal = normal / length if length > 0 else self.normal.copy()

    def to_json(self) -> dict:
        if self.world_point is None:
            return {}
        return {"point": self.world_point.tolist(), "normal": self.world_normal.tolist()}

    def summary(self) -> str:
        if self.world_point is None:
            return "plane"
        return f"plane through {_fmt(self.world_point)} normal {_fmt(self.world_normal)}"

    def pack(self) -> list[float]:
        return [*self.world_normal, float(self.world_normal @ self.world_point)]


class Sphere(ColliderShape):
    """A ball (YAML ``sphere: {center, radius}``) that particles stay outside of.

    center : (3,) float64, metres, the sphere's centre in the entity's local space
    radius : metres, in the entity's local space
    world_center, world_radius : the same in world space, after ``place``; a non-uniform scale
             gives a sphere of the largest axis scale (colliders are spheres, not ellipsoids)
    """

    kernel = "sphere"
    schema = Record(
        {
            "center": Vec(3, default=(0, 0, 0), doc="metres (entity space)"),
            "radius": Float(default=1.0, positive=True, doc="metres, times the entity's largest axis scale"),
        },
        default=None,
        doc="a solid sphere",
    )

    def __init__(self, value: dict) -> None:
        self.center, self.radius = np.array(value["center"], dtype=np.float64), float(value["radius"])
        self.world_center, self.world_radius = None, 0.0

    def place(self, world: np.ndarray) -> None:
        self.world_center = world[:3, :3] @ self.center + world[:3, 3]
        self.world_radius = self.radius * float(np.linalg.norm(world[:3, :3], axis=0).max())

    def to_json(self) -> dict:
        if self.world_center is None:
            return {}
        return {"center": self.world_center.tolist(), "radius": self.world_radius}

    def summary(self) -> str:
        if self.world_center is None:
            return "sphere"
        return f"sphere at {_fmt(self.world_center)} radius {self.world_radius:.3g}"

    def pack(self) -> list[float]:
        return [*self.world_center, self.world_radius]


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.3g}" for x in v) + ")"


FIELDS = {
    "restitution": Float(default=0.5, min=0.0, doc="after a hit the normal velocity is -restitution times what "
                         "it was (0 stops, 1 elastic)"),
    "friction": Float(default=0.0, min=0.0, max=1.0,
                      doc="after a hit the tangential velocity is (1 - friction) times what it was"),
    "emitters": List(Str(), default=None, min_items=1,
                     doc="the entities whose particles it stops (default: every emitter); an unknown name or an "
                         "entity without emitter: is an error"),
}
"""The keys of ``collider:`` besides its shape's."""


class ColliderSchema(Record):
    """The ``collider:`` schema of one App: one key per registered collider shape
    (``COLLIDER_SHAPES``), exactly one of them given, then FIELDS."""

    def __init__(self, app):
        self.shapes = app.registry(COLLIDER_SHAPES)
        super().__init__(FIELDS, validate=self._check_one_shape,
                         doc="a surface particles bounce off, exactly one of its shapes, moving with the entity")

    @property
    def fields(self) -> dict:
        return {**{name: shape.schema for name, shape in self.shapes.items()}, **self._fields}

    @fields.setter
    def fields(self, value: dict) -> None:
        self._fields = value

    @property
    def one_of(self) -> tuple[str, ...]:
        return tuple(self.shapes)

    @one_of.setter
    def one_of(self, value) -> None:
        pass  # always the registered shapes

    def _check_one_shape(self, value, nodes, node, where):
        given = [name for name in self.shapes if name in nodes]
        if len(given) != 1:
            forms = " or ".join(f"{name}: {{{', '.join(shape.schema.fields)}}}" for name, shape in self.shapes.items())
            got = ("both " if len(given) == 2 else "") + " and ".join(given) if given else "neither"
            return where.fail(node, f"expected exactly one shape, {forms}; got {got}")
        return value


@dataclass(slots=True)
class Collider:
    """A surface that particles of every emitter bounce off (YAML ``collider:``).

    shape       : the registered shape's name ("plane", "sphere", ...)
    surface     : its ColliderShape, local and (after ``place``) world-space geometry
    restitution : after a hit the normal velocity is -restitution times what it was
    friction    : after a hit the tangential velocity is (1 - friction) times what it was
    emitters    : entity ids of the emitters whose particles it acts on; None: every emitter
    emitter_names : their names, as written (None: every emitter)
    notes       : why the pools it acts on cannot take the compiled pass, when they cannot
    The collider moves with its entity: ColliderPlacement reads Transform.world every step and
    places the surface in world space.
    world_motion : (3, 4) float64 or None: the surface's velocity field over the last step,
               U = (W(t) W(t - dt)^-1 - I)[:3] / dt, so a point x of the surface moves at
               U [x, 1] m/s; None when the entity did not move (or at time 0)
    """

    shape: str
    surface: ColliderShape
    restitution: float
    friction: float
    world_motion: np.ndarray | None = None
    emitters: list[int] | None = None
    emitter_names: list[str] | None = None
    notes: list[str] | None = None

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Collider":
        shapes = ctx.app.registry(COLLIDER_SHAPES)
        shape = next(name for name in shapes if value[name] is not None)
        collider = cls(shape, shapes[shape](value[shape]), value["restitution"], value["friction"], notes=[])
        if collider.surface.kernel is None:
            collider.notes.append(f"entity {ctx.name!r}: collider shape {shape!r} cannot be compiled (it has only a "
                                  "numpy collide); the pools it acts on step on the slower numpy path")
        if value["emitters"] is not None:
            names = collider.emitter_names = list(value["emitters"])
            nodes = next(v for k, v in ctx.node.value if k.value == "emitters").value
            ctx.defer(lambda: _resolve_emitters(collider, names, nodes, ctx))
        return collider

    def acts_on(self, entity: int) -> bool:
        """Whether the particles of the emitter on ``entity`` bounce off this collider."""
        return self.emitters is None or entity in self.emitters

    def place(self, world: np.ndarray, previous: np.ndarray | None = None, dt: float = 0.0) -> None:
        """Place the surface from the entity matrix ``world``, and set world_motion from the
        matrix ``previous`` it had dt seconds before (None: it did not move)."""
        self.surface.place(world)
        self.world_motion = None
        if previous is not None and dt > 0.0 and not np.array_equal(world, previous):
            try:  # a general inverse: the motion only needs to be finite, and a flat entity has none
                step = world @ np.linalg.inv(previous)
            except np.linalg.LinAlgError:
                return
            if np.isfinite(step).all():
                self.world_motion = (step - np.eye(4))[:3] / dt

    def motion(self) -> np.ndarray:
        """world_motion, or zeros for a collider that did not move."""
        return self.world_motion if self.world_motion is not None else np.zeros((3, 4))


def _resolve_emitters(collider: Collider, names: list[str], nodes: list, ctx) -> None:
    """Once every entity exists: the names of ``emitters:`` to entity ids, each with an Emitter."""
    from ecs_anim.components.emitter import Emitter

    collider.emitters = []
    for i, (name, node) in enumerate(zip(names, nodes)):
        entity = ctx.lookup(name)
        if entity is None:
            ctx.error(f"no entity named {name!r}{did_you_mean(name, ctx.app.names)}", node, key=f"collider.emitters[{i}]")
        elif ctx.app.try_component(entity, Emitter) is None:
            if ctx.reported("emitter", entity=name):  # a broken emitter: key has its own message
                continue
            ctx.error(f"entity {name!r} has no emitter (a collider stops particles of emitters only)", node,
                      key=f"collider.emitters[{i}]")
        else:
            collider.emitters.append(entity)


def to_json(collider: Collider) -> dict:
    """The collider in world space as last placed, for ``inspect --json``."""
    out = {"shape": collider.shape, "restitution": collider.restitution, "friction": collider.friction}
    if collider.emitter_names is not None:
        out["emitters"] = list(collider.emitter_names)
    out.update(collider.surface.to_json())
    return out


def summary(collider: Collider) -> str:
    return f"{collider.surface.summary()}, restitution {collider.restitution:g}, friction {collider.friction:g}"
