"""Collider: a plane or a sphere that particles bounce off, in its entity's world space."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecs_anim import math3d
from ecs_anim.schema import Float, List, Record, Str, Vec, did_you_mean


def _check_collider(value, nodes, node, where):
    shapes = [k for k in ("plane", "sphere") if k in nodes]
    if len(shapes) != 1:
        got = "both plane and sphere" if shapes else "neither"
        return where.fail(node, f"expected exactly one shape, plane: {{point, normal}} or sphere: {{center, radius}}; got {got}")
    return value


PLANE_SCHEMA = Record(
    {
        "point": Vec(3, default=(0, 0, 0), doc="metres, a point on the plane, in the entity's space"),
        "normal": Vec(3, default=(0, 1, 0), nonzero=True, doc="the side particles stay on (normalised)"),
    },
    default=None,
)

SPHERE_SCHEMA = Record(
    {
        "center": Vec(3, default=(0, 0, 0), doc="metres, in the entity's space"),
        "radius": Float(default=1.0, positive=True, doc="metres, times the entity's largest axis scale"),
    },
    default=None,
)

SCHEMA = Record(
    {
        "plane": PLANE_SCHEMA,
        "sphere": SPHERE_SCHEMA,
        "restitution": Float(default=0.5, min=0.0, doc="normal speed kept after a bounce (0 stops, 1 elastic)"),
        "friction": Float(default=0.0, min=0.0, max=1.0, doc="fraction of tangential speed lost per contact"),
        "emitters": List(Str(), default=None, min_items=1,
                         doc="names of the entities whose particles it stops; default: every emitter's"),
    },
    validate=_check_collider,
    one_of=("plane", "sphere"),
)


@dataclass(slots=True)
class Collider:
    """A surface that particles of every emitter bounce off (YAML ``collider:``).

    shape       : "plane" or "sphere"
    point       : (3,) float64, metres, a point of the plane, in the entity's local space
    normal      : (3,) float64, unit, the plane's outside (particles stay where (x - point).n >= 0)
    center      : (3,) float64, metres, the sphere's centre in the entity's local space
    radius      : metres, the sphere's radius in the entity's local space
    restitution : after a hit the normal velocity is -restitution times what it was
    friction    : after a hit the tangential velocity is (1 - friction) times what it was
    emitters    : entity ids of the emitters whose particles it acts on; None: every emitter
    emitter_names : their names, as written (None: every emitter)
    The collider moves with its entity: ColliderPlacement reads Transform.world every step and
    keeps the result in world_point/world_normal (plane) or world_center/world_radius (sphere).
    world_motion : (3, 4) float64 or None: the surface's velocity field over the last step,
               U = (W(t) W(t - dt)^-1 - I)[:3] / dt, so a point x of the surface moves at
               U [x, 1] m/s; None when the entity did not move (or at time 0)
    """

    shape: str
    restitution: float
    friction: float
    point: np.ndarray = None
    normal: np.ndarray = None
    center: np.ndarray = None
    radius: float = 0.0
    world_point: np.ndarray = None
    world_normal: np.ndarray = None
    world_center: np.ndarray = None
    world_radius: float = 0.0
    world_motion: np.ndarray | None = None
    emitters: list[int] | None = None
    emitter_names: list[str] | None = None

    schema = SCHEMA

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Collider":
        if value["plane"] is not None:
            normal = np.array(value["plane"]["normal"], dtype=np.float64)
            collider = cls("plane", value["restitution"], value["friction"],
                           point=np.array(value["plane"]["point"], dtype=np.float64), normal=normal / np.linalg.norm(normal))
        else:
            sphere = value["sphere"]
            collider = cls("sphere", value["restitution"], value["friction"],
                           center=np.array(sphere["center"], dtype=np.float64), radius=float(sphere["radius"]))
        if value["emitters"] is not None:
            names = collider.emitter_names = list(value["emitters"])
            nodes = next(v for k, v in ctx.node.value if k.value == "emitters").value
            ctx.defer(lambda: _resolve_emitters(collider, names, nodes, ctx))
        return collider

    def acts_on(self, entity: int) -> bool:
        """Whether the particles of the emitter on ``entity`` bounce off this collider."""
        return self.emitters is None or entity in self.emitters

    def world_plane(self, world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(point, unit normal), float64 (3,), in world space under the entity matrix ``world``."""
        point = world[:3, :3] @ self.point + world[:3, 3]
        normal = math3d.normal_matrix(world) @ self.normal
        length = np.linalg.norm(normal)
        # a plane scaled to nothing along two axes has no direction left: it keeps its own
        return point, normal / length if length > 0 else self.normal.copy()

    def world_sphere(self, world: np.ndarray) -> tuple[np.ndarray, float]:
        """(centre (3,) float64, radius) in world space. A non-uniform scale gives a sphere of the
        largest axis scale (colliders are spheres, not ellipsoids)."""
        center = world[:3, :3] @ self.center + world[:3, 3]
        scale = float(np.linalg.norm(world[:3, :3], axis=0).max())
        return center, self.radius * scale

    def place(self, world: np.ndarray, previous: np.ndarray | None = None, dt: float = 0.0) -> None:
        """Set the world_* fields from the entity matrix ``world``, and world_motion from the
        matrix ``previous`` it had dt seconds before (None: it did not move)."""
        if self.shape == "plane":
            self.world_point, self.world_normal = self.world_plane(world)
        else:
            self.world_center, self.world_radius = self.world_sphere(world)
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
    if collider.shape == "plane" and collider.world_point is not None:
        out.update(point=collider.world_point.tolist(), normal=collider.world_normal.tolist())
    elif collider.shape == "sphere" and collider.world_center is not None:
        out.update(center=collider.world_center.tolist(), radius=collider.world_radius)
    return out


def summary(collider: Collider) -> str:
    fmt = lambda v: "(" + ", ".join(f"{x:.3g}" for x in v) + ")"  # noqa: E731
    if collider.shape == "plane":
        where = f"plane through {fmt(collider.world_point)} normal {fmt(collider.world_normal)}" if collider.world_point is not None else "plane"
    else:
        where = f"sphere at {fmt(collider.world_center)} radius {collider.world_radius:.3g}" if collider.world_center is not None else "sphere"
    return f"{where}, restitution {collider.restitution:g}, friction {collider.friction:g}"
