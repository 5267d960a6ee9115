"""Collider: a surface particles bounce off (a plane, a sphere, or a registered shape), in its
entity's world space."""

from __future__ import annotations

import types as _types
from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np

from ecs_anim import math3d
from ecs_anim.components.particles import compile_problem, select
from ecs_anim.registries import Registry
from ecs_anim.schema import Float, List, Record, Str, Vec, did_you_mean

COLLIDER_SHAPES = Registry("collider shapes", type, "collider shape")
"""The shapes of ``collider:`` (``app.register(COLLIDER_SHAPES, name, ShapeClass)``, a
ColliderShape subclass; ``plane`` and ``sphere`` built in, by the collision plugin)."""


MARGIN = 4e-6
"""Relative: a particle a collider moves is put MARGIN * (1 + the collider's and its own
coordinates' size) outside the surface, so its float32 position (rounded by 2^-24 per
coordinate) is never inside (docs/collisions.md)."""

FAR = 2.0 ** -16
"""Relative: ``sphere_contact`` finds no hit for a path whose box is farther from the centre
than r plus FAR times the sizes (1 + |c| + r + the path's largest coordinate), far past the
float64 rounding of its test (docs/collisions.md)."""

LARGE = 2.0 ** 100
"""Metres: a path with a coordinate past this is never ruled out as far (no square of a size overflows)."""

ROUND32 = 2.0 ** -18
"""Relative slack of the float32 sphere test ``sphere_near``, times |x0 - c|^2 + |x1 - x0|^2."""


# ---- the rules of the built-in shapes (docs/plugins.md, collider shapes) ------------------------
def plane_contact(start, end, normal, offset):
    """The plane rule: a path from ``start`` to ``end`` that ends behind the plane (n . x <
    ``offset``) is put on the plane where it crossed it (or, if it started behind it too, pushed
    out from its end) and MARGIN outside; float64. Returns (hit, where the particle goes, the
    unit normal there, the surface point touched)."""
    px, py, pz = start
    x, y, z = end
    nx, ny, nz = normal
    d1 = x * nx + y * ny + z * nz - offset
    hit = d1 < 0.0
    d0 = px * nx + py * ny + pz * nz - offset
    cross = (d0 >= 0.0) & hit  # the path's point at distance 0, s = d0 / (d0 - d1)
    s = d0 / select(cross, d0 - d1, 1.0)
    x = select(cross, px + s * (x - px), x)
    y = select(cross, py + s * (y - py), y)
    z = select(cross, pz + s * (z - pz), z)
    base = MARGIN * (1.0 + abs(offset))
    depth = x * nx + y * ny + z * nz - offset - (base + MARGIN * np.maximum(np.maximum(abs(x), abs(y)), abs(z)))
    return hit, (x - depth * nx, y - depth * ny, z - depth * nz), (nx, ny, nz), (x, y, z)


def plane_near(start, end, normal, reach, slack):
    """Whether a path may end behind the plane, in float32 with the slack of its rounding
    (``reach``: the offset raised by 2^-20 of its size; ``slack`` 2^-20 times |x|_1)."""
    x, y, z = end
    return x * normal[0] + y * normal[1] + z * normal[2] < reach + slack * (abs(x) + abs(y) + abs(z))


def sphere_contact(start, end, center, radius):
    """The sphere rule: a path starting outside that meets the ball (the first root of
    |x0 + s (x1 - x0) - c| = r in [0, 1]) is put on the surface there, a path ending inside
    without crossing is pushed out from its end; either leaves along the radius through that
    point, MARGIN outside. Float64; returns as ``plane_contact`` does."""
    px, py, pz = start
    x, y, z = end
    cx, cy, cz = center
    r = radius
    size = 1.0 + np.maximum(np.maximum(abs(cx), abs(cy)), abs(cz)) + r
    out = r + MARGIN * size
    # far: the path's box farther from the centre than r + FAR of the sizes: no hit (docs/collisions.md)
    gx = np.maximum(np.maximum(np.minimum(px, x) - cx, cx - np.maximum(px, x)), 0.0)
    gy = np.maximum(np.maximum(np.minimum(py, y) - cy, cy - np.maximum(py, y)), 0.0)
    gz = np.maximum(np.maximum(np.minimum(pz, z) - cz, cz - np.maximum(pz, z)), 0.0)
    span = size + np.maximum(np.maximum(np.maximum(abs(px), abs(py)), np.maximum(abs(pz), abs(x))),
                             np.maximum(abs(y), abs(z)))
    reach = r + FAR * span
    far = (gx * gx + gy * gy + gz * gz > reach * reach) & (span < LARGE)
    q0x, q0y, q0z = px - cx, py - cy, pz - cz
    sx, sy, sz = x - px, y - py, z - pz
    q1x, q1y, q1z = q0x + sx, q0y + sy, q0z + sz
    r2 = r * r
    c1 = q1x * q1x + q1y * q1y + q1z * q1z - r2
    c0 = q0x * q0x + q0y * q0y + q0z * q0z - r2
    a = sx * sx + sy * sy + sz * sz
    b = q0x * sx + q0y * sy + q0z * sz
    disc = b * b - a * c0  # first root of a s^2 + 2 b s + c0 = 0, for paths starting outside
    root = (-b - np.sqrt(select(disc > 0.0, disc, 0.0))) / select(a > 0.0, a, 1.0)
    crossed = (c0 >= 0.0) & (a > 0.0) & (disc >= 0.0) & (root >= 0.0) & (root <= 1.0)
    hit = select(far, False, crossed | (c1 < 0.0))
    # the hit seen from the centre (or, for a particle found inside, its end point)
    rx = select(crossed, q0x + root * sx, q1x)
    ry = select(crossed, q0y + root * sy, q1y)
    rz = select(crossed, q0z + root * sz, q1z)
    length = np.sqrt(rx * rx + ry * ry + rz * rz)
    centre = length == 0.0  # exactly at the centre: leave upwards
    inverse = 1.0 / select(centre, 1.0, length)
    nx, ny, nz = select(centre, 0.0, rx * inverse), select(centre, 1.0, ry * inverse), select(centre, 0.0, rz * inverse)
    return (hit, (cx + nx * out, cy + ny * out, cz + nz * out), (nx, ny, nz),
            (cx + nx * r, cy + ny * r, cz + nz * r))


def sphere_near(start, end, center, reach2, round32):
    """Whether a path may come near the ball, in float32: the squared distance from the centre
    to the segment below ``reach2`` (the radius's square raised past its rounding) plus
    ``round32`` times |x0 - c|^2 + |x1 - x0|^2 (docs/collisions.md)."""
    ax, ay, az = end
    bx, by, bz = start
    dx, dy, dz = ax - bx, ay - by, az - bz
    dd = dx * dx + dy * dy + dz * dz
    qx, qy, qz = bx - center[0], by - center[1], bz - center[2]
    qq = qx * qx + qy * qy + qz * qz
    r2 = reach2 + round32 * (qq + dd)
    qd = qx * dx + qy * dy + qz * dz
    t = -qd  # s d.d
    t = select(t > 0, t, np.float32(0))
    t = select(t < dd, t, dd)
    # d.d |q + s d|^2 = qq d.d + 2 s d.d q.d + (s d.d)^2; an empty path: qq alone
    return (qq * dd + (qd + qd) * t + t * t < r2 * dd) | (qq < r2)


class ColliderShape:
    """One kind of collider surface: the value of its YAML key, its placement in world space
    and its rules (docs/plugins.md, collider shapes). Subclass, set ``schema`` (a Record, the
    value of ``collider: {NAME: ...}``) and ``contact``, and register it:
    ``app.register(COLLIDER_SHAPES, NAME, cls)``.

    contact : the rule, a plain function at the top level of a module:
              ``contact(start, end, **parameters) -> (hit, position, normal, point)`` on one
              path (or on numpy columns: the rule is written with components/particles.select
              and numpy's elementwise functions), float64: ``start`` and ``end`` are the path's
              (x, y, z) over the step (its start as seen from the collider now, when the
              collider moved), the rest the shape's ``parameters()`` by name; it returns whether
              the path meets the surface or ends inside, where the particle is put (outside),
              the unit outward normal there and the surface point it touched (whose velocity,
              when the collider moves, the bounce is relative to). The framework bounces the
              velocity (restitution, friction) and keeps a particle no collider hit exactly as
              it was.
    near    : optional, a rule ``near(start, end, **near_parameters) -> bool`` in float32 that is
              true for every path ``contact`` may hit (it may be true for more): only those are
              gathered for ``contact``. None: every particle is tested.
    skip_far : True: the compiled pass also asks ``near`` before each gathered row's contact
              (the same bits: a row near rules out is one contact does not hit), which pays
              where the contact costs much more than the test (the sphere's roots); False (the
              default) runs the contact on every gathered row, branch-free (the plane's).
    The same rules run on numpy columns and compiled into the collision pass (the fused particle
    pass, or its own compiled kernel on the numpy path), with the same bits.
    """

    schema: ClassVar[Record]
    contact: ClassVar[Callable | None] = None
    near: ClassVar[Callable | None] = None
    skip_far: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for name in ("contact", "near"):
            rule = cls.__dict__.get(name)
            if isinstance(rule, _types.FunctionType):  # a plain function, not a method of the shape
                setattr(cls, name, staticmethod(rule))

    def __init__(self, value: dict) -> None:  # pragma: no cover - abstract
        raise TypeError(f"{type(self).__name__} must implement __init__(value)")

    def place(self, world: np.ndarray) -> None:
        """Compute the world-space geometry from the entity matrix ``world`` (4, 4) float64."""
        raise TypeError(f"{type(self).__name__} must implement place(world)")

    def parameters(self) -> dict:
        """The contact rule's parameters, placed (world space): name -> a float or a tuple of floats."""
        return {}

    def near_parameters(self, displacement: np.ndarray | None) -> dict:
        """The near rule's parameters (rounded to float32), placed; ``displacement``: the
        collider's (3, 4) displacement field over the step (a point x of it moved by D [x, 1]),
        or None when it did not move (a near test then covers the path seen from the collider)."""
        return {}

    def to_json(self) -> dict:
        """World-space geometry for ``inspect --json`` (empty before the first placement)."""
        return {}

    def summary(self) -> str:
        return type(self).__name__.lower()

    @classmethod
    def compile_problem(cls) -> str | None:
        """Why this shape's rules cannot be compiled into the collision pass, or None."""
        for name in ("contact", "near"):
            rule = getattr(cls, name)
            if rule is None and name == "near":
                continue
            why = compile_problem(rule)
            if why:
                return why
        return None


class Plane(ColliderShape):
    """An infinite plane (YAML ``plane: {point, normal}``); particles stay on its normal's side.

    point  : (3,) float64, metres, a point of the plane, in the entity's local space
    normal : (3,) float64, unit, the plane's outside (particles stay where (x - point).n >= 0)
    world_point, world_normal : the same in world space, after ``place``
    """

    schema = Record(
        {
            "point": Vec(3, default=(0, 0, 0), doc="metres, a point of the plane (entity space)"),
            "normal": Vec(3, default=(0, 1, 0), nonzero=True,
                          doc="the outside: particles stay where (x - point) . normal >= 0; normalised, non-zero"),
        },
        default=None,
        doc="an infinite plane",
    )
    contact = plane_contact
    near = plane_near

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

    def parameters(self) -> dict:
        return {"normal": tuple(self.world_normal), "offset": float(self.world_normal @ self.world_point)}

    def near_parameters(self, displacement) -> dict:
        offset = float(self.world_normal @ self.world_point)
        return {"normal": tuple(self.world_normal), "reach": offset + 2.0 ** -20 * abs(offset), "slack": 2.0 ** -20}

    def to_json(self) -> dict:
        if self.world_point is None:
            return {}
        return {"point": self.world_point.tolist(), "normal": self.world_normal.tolist()}

    def summary(self) -> str:
        if self.world_point is None:
            return "plane"
        return f"plane through {_fmt(self.world_point)} normal {_fmt(self.world_normal)}"


class Sphere(ColliderShape):
    """A ball (YAML ``sphere: {center, radius}``) that particles stay outside of.

    center : (3,) float64, metres, the sphere's centre in the entity's local space
    radius : metres, in the entity's local space
    world_center, world_radius : the same in world space, after ``place``; a non-uniform scale
             gives a sphere of the largest axis scale (colliders are spheres, not ellipsoids)
    """

    schema = Record(
        {
            "center": Vec(3, default=(0, 0, 0), doc="metres (entity space)"),
            "radius": Float(default=1.0, positive=True, doc="metres, times the entity's largest axis scale"),
        },
        default=None,
        doc="a solid sphere",
    )
    contact = sphere_contact
    near = sphere_near
    skip_far = True  # its contact (a root, two square roots) costs several near tests

    def __init__(self, value: dict) -> None:
        self.center, self.radius = np.array(value["center"], dtype=np.float64), float(value["radius"])
        self.world_center, self.world_radius = None, 0.0

    def place(self, world: np.ndarray) -> None:
        self.world_center = world[:3, :3] @ self.center + world[:3, 3]
        self.world_radius = self.radius * float(np.linalg.norm(world[:3, :3], axis=0).max())

    def parameters(self) -> dict:
        return {"center": tuple(self.world_center), "radius": self.world_radius}

    def near_parameters(self, displacement) -> dict:
        """The squared radius the float32 test uses, raised past the float32 centre's rounding (at
        most 2^-24 of each coordinate, counted twice), the rounding of a start rebuilt from the
        displacement (x1 - d: two roundings of at most 2^-24 of |c| + r near the ball) and the
        rounding of the square; for a sphere that moved, the radius is raised by 2^-16 of
        (1 + |c|_1 + r + |D's translation|_1) (1 + |D's 3 x 3|_1), far past the float32 rounding
        of the moved start x0 + D [x0, 1] (a few 2^-24 of the same sizes)."""
        c, r = self.world_center, self.world_radius
        reach = r + 2.0 ** -21 * (abs(c[0]) + abs(c[1]) + abs(c[2]) + r)
        reach2 = reach * reach * (1.0 + 2.0 ** -20)
        if displacement is not None and displacement.any():
            extra = 2.0 ** -16 * (1.0 + np.abs(c).sum() + r + np.abs(displacement[:, 3]).sum()) \
                * (1.0 + np.abs(displacement[:, :3]).sum())
            reach2 = (np.sqrt(reach2) + extra) ** 2
        return {"center": tuple(c), "reach2": float(reach2), "round32": ROUND32}

    def to_json(self) -> dict:
        if self.world_center is None:
            return {}
        return {"center": self.world_center.tolist(), "radius": self.world_radius}

    def summary(self) -> str:
        if self.world_center is None:
            return "sphere"
        return f"sphere at {_fmt(self.world_center)} radius {self.world_radius:.3g}"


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
        why = shapes[shape].compile_problem()
        if why:
            collider.notes.append(f"entity {ctx.name!r}: collider shape {shape!r} cannot be compiled ({why}); the "
                                  "pools it acts on step on the slower numpy path")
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
