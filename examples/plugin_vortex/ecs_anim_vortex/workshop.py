"""A second example plugin: one of each of the five kinds of extension, on the public API only.

Not an entry point (a scene names it: ``plugins: [ecs_anim_vortex.workshop:WorkshopPlugin]``),
so installing the vortex package does not change every App. Each kind is one registration
call in ``WorkshopPlugin.build`` (``app.register(REGISTRY, key, entry)`` for the primitive and
the drawable, whose registries live with the core's mesh and the renderer), shaped like its
built-in sibling:

| kind | YAML | sibling |
|---|---|---|
| force           | ``forces: [{attractor: {center, strength}}]`` | systems/particles/drag.py |
| emitter shape   | ``emitter: {shape: disc, radius}``            | systems/particles/box_source.py |
| collider shape  | ``collider: {aabb: {center, size}}``          | Plane in components/collider.py |
| mesh primitive  | ``mesh: {primitive: torus, major, minor}``    | the box in components/mesh.py |
| drawable        | ``beacon: {size, color}``                     | draw_bone in systems/skinning/draw.py |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ecs_anim import App, Plugin
from ecs_anim.components.collider import ColliderShape
from ecs_anim.components.forces import Force
from ecs_anim.components.mesh import PRIMITIVES, Primitive
from ecs_anim.components.transform import Transform
from ecs_anim.schema import Float, Int, Record, Vec
from ecs_anim.systems.render.view import DRAWABLES, Drawable

__all__ = ["Attractor", "AxisAlignedBox", "Beacon", "WorkshopPlugin", "disc_source", "torus_polygons"]


# ---- a force ---------------------------------------------------------------------------------
class Attractor(Force):
    """A spring to a point: F = strength (center - x) newtons, strength in N/m, world space."""

    uniform = False

    def __init__(self, center, strength: float):
        self.center = np.asarray(center, dtype=np.float32).reshape(3)
        self.strength = np.float32(strength)

    def accumulate(self, pool, t: float, out: np.ndarray) -> None:
        pull = pool.scratch  # (N, 3) float32, free to overwrite
        np.subtract(self.center, pool.position, out=pull)
        np.multiply(pull, self.strength, out=pull)
        out += pull


ATTRACTOR = Record({"center": Vec(3, default=(0, 0, 0), doc="metres, world space"),
                    "strength": Float(default=1.0, min=0.0, doc="newtons per metre from the centre")})


# ---- an emitter shape ------------------------------------------------------------------------
DISC = {"radius": Float(default=0.5, positive=True, doc="metres, disc in the entity's xz plane (shape disc)")}


def disc_source(emitter, world: np.ndarray, rng: np.random.Generator, k: int):
    """Birth state of ``k`` particles on a disc: float32 (position, velocity, color), each (k, 3).

    position: uniform over the disc of ``radius`` about ``position`` in the entity's xz plane
    (r = radius sqrt(u), angle 2 pi w), through the entity's world matrix; velocity: the
    entity's +y in world space times a speed uniform in [speed_min, speed_max]; colour as the
    point source's. Draw order: radii, angles, speeds, colours.
    """
    radius = emitter.params["radius"] * np.sqrt(rng.random(k))
    angle = 2.0 * math.pi * rng.random(k)
    local = np.empty((k, 3))
    local[:, 0], local[:, 1], local[:, 2] = radius * np.cos(angle), 0.0, radius * np.sin(angle)
    local += emitter.position
    position = local @ world[:3, :3].T + world[:3, 3]
    up = world[:3, 1] / np.linalg.norm(world[:3, 1])
    velocity = rng.uniform(emitter.speed_min, emitter.speed_max, k)[:, None] * up
    color = emitter.color + rng.random((k, 3)) * emitter.color_variation
    return position.astype(np.float32), velocity.astype(np.float32), color.astype(np.float32)


# ---- a collider shape ------------------------------------------------------------------------
class AxisAlignedBox(ColliderShape):
    """A box with faces along the world axes (YAML ``aabb: {center, size}``); particles stay out.

    center, size   : (3,) float64, metres, in the entity's space (its rotation is not applied:
                     the box stays axis-aligned; its scale and translation are)
    world_low/high : (3,) float64, the box's corners in world space after ``place``
    A particle that ends a step inside is put on the nearest face and its velocity bounced off
    that face (push-out only: a particle faster than the box is thick per step may pass).
    """

    schema = Record({"center": Vec(3, default=(0, 0, 0), doc="metres, in the entity's space"),
                     "size": Vec(3, default=(1, 1, 1), positive=True, doc="metres, extent along x, y, z")},
                    default=None)

    def __init__(self, value: dict) -> None:
        self.center, self.size = np.array(value["center"]), np.array(value["size"])
        self.world_low = self.world_high = None

    def place(self, world: np.ndarray) -> None:
        center = world[:3, :3] @ self.center + world[:3, 3]
        half = 0.5 * self.size * np.linalg.norm(world[:3, :3], axis=0)
        self.world_low, self.world_high = center - half, center + half

    def to_json(self) -> dict:
        return {} if self.world_low is None else {"low": self.world_low.tolist(), "high": self.world_high.tolist()}

    def summary(self) -> str:
        return "aabb" if self.world_low is None else f"aabb {self.world_low.round(3).tolist()} to {self.world_high.round(3).tolist()}"

    def collide(self, x1, v, x0, restitution: float, friction: float) -> int:
        low, high = self.world_low.astype(np.float32), self.world_high.astype(np.float32)
        inside = np.flatnonzero(np.all((x1 > low) & (x1 < high), axis=1))
        if not len(inside):
            return 0
        x, u = x1[inside].astype(np.float64), v[inside].astype(np.float64)
        to_low, to_high = x - self.world_low, self.world_high - x  # (m, 3), both > 0
        depth = np.minimum(to_low, to_high)
        axis = np.argmin(depth, axis=1)
        rows = np.arange(len(inside))
        outward = np.where(to_high[rows, axis] < to_low[rows, axis], 1.0, -1.0)
        margin = 1e-6 * (1.0 + np.abs(x).max(axis=1))
        x[rows, axis] += outward * (depth[rows, axis] + margin)
        normal_speed = u[rows, axis] * outward
        kept = u * (1.0 - friction)
        kept[rows, axis] = np.where(normal_speed < 0.0, -restitution * normal_speed, normal_speed) * outward
        x1[inside], v[inside] = x, kept
        return len(inside)


# ---- a mesh primitive ------------------------------------------------------------------------
TORUS = {
    "major": Float(default=0.35, positive=True, doc="metres, centre of the tube to the torus's centre"),
    "minor": Float(default=0.15, positive=True, doc="metres, radius of the tube"),
    "segments": Int(default=32, min=3, max=4096, doc="divisions around the torus's axis (y)"),
    "sides": Int(default=16, min=3, max=4096, doc="divisions around the tube"),
}


def torus_polygons(major: float, minor: float, segments: int, sides: int):
    """A torus about y, centred: (vertices (V, 3), normals (V, 3), triangles (0, 3), quads (Q, 4)),
    V = Q = segments * sides, quads counter-clockwise seen from outside."""
    phi = np.arange(segments) * (2.0 * math.pi / segments)  # around y
    theta = np.arange(sides) * (2.0 * math.pi / sides)  # around the tube
    ring = np.stack([np.sin(phi), np.zeros(segments), np.cos(phi)], axis=1)  # (S, 3) unit, in xz
    normals = (np.cos(theta)[None, :, None] * ring[:, None, :]
               + np.sin(theta)[None, :, None] * np.array([0.0, 1.0, 0.0]))  # (S, s, 3)
    vertices = major * ring[:, None, :] + minor * normals
    i, j = np.meshgrid(np.arange(segments), np.arange(sides), indexing="ij")
    index = lambda a, b: (a % segments) * sides + (b % sides)  # noqa: E731
    quads = np.stack([index(i, j), index(i + 1, j), index(i + 1, j + 1), index(i, j + 1)], axis=-1)
    return vertices.reshape(-1, 3), normals.reshape(-1, 3), np.zeros((0, 3), np.int64), quads.reshape(-1, 4)


def torus_counts(major, minor, segments, sides):
    """(vertices, edges, triangles, quads) of the unsubdivided torus: a closed quad grid."""
    return segments * sides, 2 * segments * sides, 0, segments * sides


# ---- a drawable ------------------------------------------------------------------------------
@dataclass(slots=True)
class Beacon:
    """A marker box drawn at its entity (YAML ``beacon: {size, color}``).

    size  : (3,) float64, metres, the box's extent along the entity's x, y, z (from y = 0 up)
    color : (3,) float64, linear RGB
    """

    size: np.ndarray
    color: np.ndarray

    schema = Record({"size": Vec(3, default=(0.2, 0.4, 0.2), positive=True, doc="metres, x, y, z"),
                     "color": Vec(3, default=(1.0, 0.2, 0.1), min=0.0, doc="linear RGB")})

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Beacon":
        return cls(np.array(value["size"]), np.array(value["color"]))


def _beacon_matrix(app, entity: int, beacon: Beacon) -> np.ndarray:
    """The entity's world matrix times the box's scale (the renderer's box is (-1,0,-1)-(1,1,1))."""
    model = app.try_component(entity, Transform).world.copy()
    model[:, :3] *= beacon.size * np.array([0.5, 1.0, 0.5])
    return model


def draw_beacon(frame, entity: int, beacon: Beacon) -> None:
    frame.renderer.draw_box(_beacon_matrix(frame.app, entity, beacon), beacon.color)


def beacon_bounds(app, entity: int, beacon: Beacon) -> np.ndarray:
    model = _beacon_matrix(app, entity, beacon)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (0, 1) for z in (-1, 1)], dtype=float)
    return corners @ model[:3, :3].T + model[:3, 3]


class WorkshopPlugin(Plugin):
    """The force ``attractor``, the emitter shape ``disc``, the collider shape ``aabb``, the mesh
    primitive ``torus`` and the ``beacon`` drawable (see the module docstring)."""

    name = "workshop"

    def build(self, app: App) -> None:
        app.register_force("attractor", ATTRACTOR, lambda value, ctx: Attractor(value["center"], value["strength"]),
                           doc="{center, strength}: a spring to a point, N/m")
        app.register_emitter_shape("disc", disc_source, DISC)
        app.register_collider_shape("aabb", AxisAlignedBox)
        app.register(PRIMITIVES, "torus", Primitive(torus_polygons, TORUS, torus_counts))
        app.add_component("beacon", Beacon)
        app.register(DRAWABLES, Beacon, Drawable(Beacon, draw_beacon, beacon_bounds))
