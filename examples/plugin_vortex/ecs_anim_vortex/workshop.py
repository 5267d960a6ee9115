"""A second example plugin: one of each of the five kinds of extension, on the public API only.

Not an entry point (a scene names it: ``plugins: [ecs_anim_vortex.workshop:WorkshopPlugin]``),
so installing the vortex package does not change every App. Each kind is one
``app.register(REGISTRY, name, entry)`` call in ``WorkshopPlugin.build`` (each registry lives
with its feature: the particles', the core's mesh, the renderer's), shaped like its built-in
sibling. The force and the emitter shape are rules (plain functions over named fields, draws and
parameters) that reach the fused particle pass, and so is the collider shape's contact (the
collision pass, fused into the particle pass or compiled on its own):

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
from ecs_anim.components.collider import COLLIDER_SHAPES, ColliderShape
from ecs_anim.components.draws import F32, F64, turn_cos_sin
from ecs_anim.components.emitter import EMITTER_SHAPES, EmitterShape
from ecs_anim.components.forces import FORCES, Force, ForceKind
from ecs_anim.components.particles import select
from ecs_anim.components.mesh import PRIMITIVES, Primitive
from ecs_anim.components.transform import Transform
from ecs_anim.schema import Float, Int, Record, Vec
from ecs_anim.systems.render.view import DRAWABLES, Drawable

__all__ = ["Attractor", "AxisAlignedBox", "Beacon", "DISC", "WorkshopPlugin", "aabb_contact", "aabb_near", "attractor",
           "disc_birth", "torus_polygons"]


# ---- a force ---------------------------------------------------------------------------------
def attractor(position, center, strength):
    """The attractor's rule: F = strength (center - x), newtons, float32."""
    return ((center[0] - position[0]) * strength, (center[1] - position[1]) * strength,
            (center[2] - position[2]) * strength)


class Attractor(Force):
    """A spring to a point: F = strength (center - x) newtons, strength in N/m, world space."""

    kernel = attractor

    def __init__(self, center, strength: float):
        self.center = np.asarray(center, dtype=np.float32).reshape(3)
        self.strength = np.float32(strength)

    def parameters(self, t: float) -> dict:
        return {"center": self.center, "strength": self.strength}


ATTRACTOR = Record({"center": Vec(3, default=(0, 0, 0), doc="metres, world space"),
                    "strength": Float(default=1.0, min=0.0, doc="newtons per metre from the centre")})


# ---- an emitter shape ------------------------------------------------------------------------
DISC_FIELDS = {"radius": Float(default=0.5, positive=True, doc="metres, disc in the entity's xz plane (shape disc)")}


def disc_birth(radius, turn, speed, red, green, blue, size, world, up, speed_min, speed_span, color, variation):
    """The disc's birth rule: position uniform over the disc of ``size`` about the emitter's
    position in the entity's xz plane (r = size sqrt(u), azimuth a uniform turn), through the
    entity's world matrix (``world``: its (12,) rows 0 to 2, the emitter's position folded into
    the last column); velocity the entity's unit +y (``up``) times a speed uniform in
    [speed_min, speed_min + speed_span]; colour as the point source's. float64, except the
    azimuth's cos and sin (components/draws.turn_cos_sin, float32: the same bits in numpy and
    compiled, where a library cos may differ in the last bit)."""
    r = size * np.sqrt(radius)
    cos, sin = turn_cos_sin(turn)
    lx, lz = r * np.float64(cos), r * np.float64(sin)
    position = (lx * world[0] + lz * world[2] + world[3], lx * world[4] + lz * world[6] + world[7],
                lx * world[8] + lz * world[10] + world[11])
    s = speed_min + speed_span * speed
    return (position, (s * up[0], s * up[1], s * up[2]),
            (color[0] + red * variation[0], color[1] + green * variation[1], color[2] + blue * variation[2]))


def disc_parameters(emitter, world: np.ndarray) -> dict:
    """``disc_birth``'s parameters for one step."""
    placed = np.array(world[:3, :4], dtype=np.float64)
    placed[:, 3] = world[:3, :3] @ emitter.position + world[:3, 3]  # the disc's centre, world space
    up = world[:3, 1] / np.linalg.norm(world[:3, 1])
    return {"size": np.float64(emitter.params["radius"]), "world": placed.reshape(-1), "up": up,
            "speed_min": np.float64(emitter.speed_min), "speed_span": np.float64(emitter.speed_max) - emitter.speed_min,
            "color": np.asarray(emitter.color, dtype=np.float64),
            "variation": np.asarray(emitter.color_variation, dtype=np.float64)}


DISC = EmitterShape(disc_birth, {"radius": F64, "turn": F32, "speed": F64, "red": F64, "green": F64, "blue": F64},
                    disc_parameters, DISC_FIELDS, doc="births on a disc in the entity's xz plane, upwards")
"""The ``disc`` emitter shape."""


# ---- a collider shape ------------------------------------------------------------------------
def aabb_contact(start, end, low, high):
    """The box rule (push-out only): a path that ends inside the box is put on the face nearest
    its end, 1e-6 of its size outside, with that face's outward normal; float64."""
    x, y, z = end
    inside = (x > low[0]) & (x < high[0]) & (y > low[1]) & (y < high[1]) & (z > low[2]) & (z < high[2])
    depth_x, depth_y, depth_z = (np.minimum(x - low[0], high[0] - x), np.minimum(y - low[1], high[1] - y),
                                 np.minimum(z - low[2], high[2] - z))
    on_x = (depth_x <= depth_y) & (depth_x <= depth_z)
    on_y = select(on_x, False, depth_y <= depth_z)
    on_z = select(on_x, False, select(on_y, False, True))
    # the outward normal of the nearest face: +1 towards high when that side is nearer
    nx = select(on_x, select(high[0] - x < x - low[0], 1.0, -1.0), 0.0)
    ny = select(on_y, select(high[1] - y < y - low[1], 1.0, -1.0), 0.0)
    nz = select(on_z, select(high[2] - z < z - low[2], 1.0, -1.0), 0.0)
    depth = select(on_x, depth_x, select(on_y, depth_y, depth_z))
    push = depth + 1e-6 * (1.0 + np.maximum(np.maximum(abs(x), abs(y)), abs(z)))
    return inside, (x + nx * push, y + ny * push, z + nz * push), (nx, ny, nz), (x + nx * depth, y + ny * depth,
                                                                                z + nz * depth)


def aabb_near(start, end, low, high):
    """Whether a path may end inside the box, in float32 (the box grown by 2^-20 of its size)."""
    x, y, z = end
    return (x >= low[0]) & (x <= high[0]) & (y >= low[1]) & (y <= high[1]) & (z >= low[2]) & (z <= high[2])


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
    contact = aabb_contact
    near = aabb_near

    def __init__(self, value: dict) -> None:
        self.center, self.size = np.array(value["center"]), np.array(value["size"])
        self.world_low = self.world_high = None

    def place(self, world: np.ndarray) -> None:
        center = world[:3, :3] @ self.center + world[:3, 3]
        half = 0.5 * self.size * np.linalg.norm(world[:3, :3], axis=0)
        self.world_low, self.world_high = center - half, center + half

    def parameters(self) -> dict:
        return {"low": tuple(self.world_low), "high": tuple(self.world_high)}

    def near_parameters(self, displacement) -> dict:
        grow = 2.0 ** -20 * (1.0 + np.abs(np.concatenate([self.world_low, self.world_high])).max())
        return {"low": tuple(self.world_low - grow), "high": tuple(self.world_high + grow)}

    def to_json(self) -> dict:
        return {} if self.world_low is None else {"low": self.world_low.tolist(), "high": self.world_high.tolist()}

    def summary(self) -> str:
        return "aabb" if self.world_low is None else f"aabb {self.world_low.round(3).tolist()} to {self.world_high.round(3).tolist()}"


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
        app.register(FORCES, "attractor", ForceKind(
            ATTRACTOR, lambda value, ctx: Attractor(value["center"], value["strength"]),
            doc="{center, strength}: a spring to a point, N/m"))
        app.register(EMITTER_SHAPES, "disc", DISC)
        app.register(COLLIDER_SHAPES, "aabb", AxisAlignedBox)
        app.register(PRIMITIVES, "torus", Primitive(torus_polygons, TORUS, torus_counts))
        app.add_component("beacon", Beacon)
        app.register(DRAWABLES, Beacon, Drawable(Beacon, draw_beacon, beacon_bounds))
