"""Rendering: the RENDER stage draws every registered drawable through ``ecs_anim.systems.render.gfx`` into the
host's RenderTarget (a typed resource: window or headless, ``ecs_anim.systems.render.view``).

Without a RenderTarget the system does nothing, so simulations and tests without GL never pay
for it. The camera (an ``ecs_anim.systems.render.gfx.Camera`` resource, made from the scene's ``camera:`` or
framed around the scene on first use) and the ViewState resource are the viewer's to change,
and a reload keeps them. Each drawable (``app.register_drawable(Component, draw, bounds)``)
draws the entities with its component; this plugin registers the built-in ones (skins, meshes,
bones, particles, in that order) exactly that way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecs_anim import App, Plugin, Stage, System
from ecs_anim.systems.render import gfx
from ecs_anim.registries import DRAWABLES
from ecs_anim.systems.render.view import Frame, RenderTarget, ViewState, ensure_camera, scene_bounds
from ecs_anim.components.material import Material
from ecs_anim.components.transform import Transform
from ecs_anim.schema import Enum, Float, List, Record, Vec, child_node

# The drawn components arrive from other plugins; each draw path is skipped if its
# component is not there, so rendering works whatever subset of plugins is installed.
try:
    from ecs_anim.components.mesh import Mesh, MeshSchema
except ImportError:  # pragma: no cover - depends on which plugins exist
    Mesh = None
try:
    from ecs_anim.components.particles import Particles
except ImportError:  # pragma: no cover
    Particles = None
try:
    from ecs_anim.components.skin import Skin
except ImportError:  # pragma: no cover
    Skin = None
try:
    from ecs_anim.components.bone import Bone
except ImportError:  # pragma: no cover
    Bone = None

PARTICLE_SHAPES = ("points", "spheres", "streaks", "geometry")
PARTICLE_ALIGN = ("none", "velocity")

BONE_PALETTE = np.array(
    [[0.9, 0.25, 0.2], [0.2, 0.55, 0.95], [0.25, 0.8, 0.3], [0.95, 0.75, 0.15], [0.7, 0.3, 0.85],
     [0.15, 0.8, 0.8], [0.95, 0.5, 0.1], [0.6, 0.6, 0.6]],
    dtype=np.float32,
)
"""Bones-view colours for the bones of a skin whose bones all have the same colour."""


@dataclass(slots=True)
class ParticleStyle:
    """How an emitter's particles are drawn (YAML key ``particle_style``).

    shape   : "points" (distance-attenuated discs), "spheres" (instanced), "streaks"
              (a line from each particle back along its velocity, e.g. rain) or "geometry"
              (the entity's ``geometry:`` mesh, instanced)
    size    : metres across (disc or sphere diameter; geometry: its longest bounding-box
              side), or None when not given (points and spheres: DEFAULT_POINT_SIZE;
              geometry: drawn at its authored size)
    streak  : seconds of velocity a streak covers (length = speed * streak)
    align   : "none" or "velocity" (geometry: its +y axis turned along the velocity)
    """

    shape: str = "points"
    size: float | None = None
    streak: float = 0.03
    align: str = "none"

    schema = Record(
        {
            "shape": Enum(PARTICLE_SHAPES, default="points", doc="points: distance-attenuated round GL points; "
                          "spheres: lit instanced spheres; streaks: a line from each particle back along its velocity "
                          "(rain, sparks); geometry: the entity's geometry: mesh, lit and instanced"),
            "size": Float(default=None, positive=True, max=100.0, doc="metres across: point disc or sphere diameter "
                          "(default 0.04); geometry: when given, the mesh is scaled uniformly so that the longest side "
                          "of its bounding box is size (default: its authored size)"),
            "streak": Float(default=0.03, positive=True, max=100.0,
                            doc="seconds of velocity a streak covers: its length is speed x streak"),
            "align": Enum(PARTICLE_ALIGN, default="none", doc="geometry: velocity turns each particle's mesh so its +y "
                          "axis runs along that particle's velocity (the shortest turn); none keeps the world's axes"),
        },
        doc="how the pool of this entity's emitter is drawn",
    )

    @property
    def diameter(self) -> float:
        """Disc or sphere diameter in metres."""
        return gfx.DEFAULT_POINT_SIZE if self.size is None else self.size

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "ParticleStyle":
        style = cls(value["shape"], value["size"], value["streak"], value["align"])
        ctx.defer(lambda: _check_emitter_given(ctx))
        if style.shape == "geometry":
            ctx.defer(lambda: _check_geometry_given(ctx))
        return style


def _check_emitter_given(ctx) -> None:
    """particle_style: and geometry: draw the entity's particle pool; without an emitter: they
    would do nothing."""
    if Particles is not None and ctx.app.try_component(ctx.entity, Particles) is None and not ctx.reported("emitter"):
        ctx.error(f"draws the particles of this entity's emitter:, and it has none (add an emitter: or remove {ctx.key}:)")


def _check_geometry_given(ctx) -> None:
    if ctx.reported("geometry") or ctx.reported("emitter"):
        return  # the geometry: (or emitter:) key is there but wrong: that message is enough
    if ParticleGeometry is None or ctx.app.try_component(ctx.entity, ParticleGeometry) is None:
        ctx.error("shape: geometry draws each particle as the entity's geometry:, but this entity has no "
                  "geometry: key (add e.g. geometry: {primitive: box, size: [0.1, 0.1, 0.1]}, or use spheres)",
                  child_node(ctx.node, "shape"), key=f"{ctx.key}.shape")




if Mesh is not None:

    @dataclass(slots=True)
    class ParticleGeometry:
        """The mesh every particle of the entity's pool is drawn as, when its particle_style
        shape is ``geometry`` (YAML key ``geometry``: the forms of ``mesh:``).

        mesh    : Mesh in particle space (metres, centred where the particle is)
        extent  : metres, longest side of the mesh's bounding box (> 0 for a drawable mesh)
        """

        mesh: Mesh
        extent: float

        @classmethod
        def from_yaml(cls, value: dict, ctx) -> "ParticleGeometry | None":
            ctx.defer(lambda: _check_emitter_given(ctx))
            mesh = Mesh.from_yaml(value, ctx)
            if mesh is None:
                return None
            extent = float(np.ptp(mesh.vertices, axis=0).max()) if len(mesh.vertices) else 0.0
            return cls(mesh, extent)

        def scale(self, style: ParticleStyle) -> float:
            """Factor from the authored mesh to the drawn one: 1, or ``size`` / extent."""
            if style.size is None or not self.extent > 0:
                return 1.0
            return style.size / self.extent

else:  # pragma: no cover - depends on which plugins exist
    ParticleGeometry = None


def _check_light(value, nodes, node, where):
    given = [k for k in ("direction", "position") if value[k] is not None]
    if len(given) != 1:
        return where.fail(node, f"a light needs exactly one of direction or position, got {' and '.join(given) or 'neither'}")
    return value


def _optional(schema):
    schema.default = None  # Vec turns a default into a tuple; None means "not given" here
    return schema


class _Lights(List):
    """The list of scene lights; at most gfx.MAX_LIGHTS - 1 beside the headlight."""

    def check(self, node, where):
        value = super().check(node, where)
        if isinstance(value, list) and len(value) > gfx.MAX_LIGHTS - 1:
            return where.fail(node, f"at most {gfx.MAX_LIGHTS - 1} lights, got {len(value)}")
        return value

    def json_type(self):
        return {**super().json_type(), "maxItems": gfx.MAX_LIGHTS - 1}


LIGHTS = _Lights(
    Record(
        {
            "direction": _optional(Vec(3, nonzero=True, doc="a sun: the direction its light travels, world space; "
                                       "give direction or position, not both")),
            "position": _optional(Vec(3, doc="a point light at this position (metres, world space), no falloff")),
            "color": Vec(3, default=(1, 1, 1), min=0.0, doc="linear RGB, each >= 0"),
            "intensity": Float(default=1.0, min=0.0, doc="multiplies color"),
        },
        validate=_check_light,
        one_of=("direction", "position"),
    ),
    default=[],
    doc="lights added to the headlight (a white light from just above the camera, always on)",
)


def _material(app: App, entity: int):
    material = app.try_component(entity, Material)
    if material is None:
        return np.array([0.8, 0.8, 0.8]), 32.0
    return material.color, material.shininess


def draw_skin(frame: Frame, entity: int, skin) -> None:
    """A skin: its mesh at the skinned positions (the rest pose until skinned), coloured by bone
    weight in the bones view. Notes its bones (``frame.notes["skinned"]``) for draw_bone."""
    mesh = frame.app.try_component(entity, Mesh)
    if mesh is None:
        return
    transform = frame.app.try_component(entity, Transform)
    bones = [int(b) for b in skin.bones]
    frame.notes.setdefault("skinned", set()).update(bones)
    color, shininess = _material(frame.app, entity)
    positions, normals = skin.positions, skin.normals
    if len(positions) != len(mesh.vertices):  # not skinned yet: draw the rest pose
        positions, normals = mesh.vertices, mesh.normals
    colors = mesh.colors  # an imported glTF's vertex colours, else None
    if frame.view.bones and Bone is not None and len(bones) and skin.weights is not None:
        bone_colors = _bone_colors(frame, bones)
        colors = np.asarray(skin.weights, dtype=np.float32) @ bone_colors  # sum of colour x weight
    frame.renderer.draw_mesh(("skin", entity), skin, positions, normals, mesh.triangles, mesh.edges,
                             transform.world, color=color, colors=colors, shininess=shininess,
                             mode=frame.view.mode, dynamic=True)


def _bone_colors(frame: Frame, bones: list[int]) -> np.ndarray:
    """(B, 3) colours of a skin's bones for the bones view. When they all share one colour
    (the default), weights would not show, so each bone gets one of BONE_PALETTE."""
    colors = np.array([frame.app.try_component(b, Bone).color for b in bones], dtype=np.float32)
    if len(bones) > 1 and np.ptp(colors, axis=0).max() < 1e-6:
        colors = BONE_PALETTE[np.arange(len(bones)) % len(BONE_PALETTE)]
    shown = frame.notes.setdefault("bone_colors", {})
    for b, color in zip(bones, colors):
        shown[b] = color
    return colors


def draw_mesh(frame: Frame, entity: int, mesh) -> None:
    """A mesh in its entity's world space, with its Material (a skin's mesh is draw_skin's)."""
    if Skin is not None and frame.app.try_component(entity, Skin) is not None:
        return
    transform = frame.app.try_component(entity, Transform)
    color, shininess = _material(frame.app, entity)
    frame.renderer.draw_mesh(("mesh", entity), mesh, mesh.vertices, mesh.normals, mesh.triangles,
                             mesh.edges, transform.world, color=color, colors=mesh.colors, shininess=shininess,
                             mode=frame.view.mode)


def mesh_bounds(app: App, entity: int, mesh) -> np.ndarray:
    """The 8 world-space corners of the mesh's box."""
    if not len(mesh.vertices):
        return np.zeros((0, 3))
    world = app.try_component(entity, Transform).world
    low, high = mesh.vertices.min(0), mesh.vertices.max(0)
    corners = np.where(gfx.BOX_VERTICES > 0.5, high, low)
    return corners @ world[:3, :3].T + world[:3, 3]


def draw_bone(frame: Frame, entity: int, bone) -> None:
    """A bone's box: solid alone, outlined over its skin in the bones view."""
    color = getattr(bone, "color", (0.9, 0.8, 0.3))
    view = frame.view
    if entity in frame.notes.get("skinned", ()):
        if view.bones:  # lighter than its weight colour so the box reads over the skin
            shown = frame.notes.get("bone_colors", {}).get(entity, color)
            frame.renderer.draw_box(bone.m, 0.5 + 0.5 * np.asarray(shown), outline=True, on_top=True)
    elif view.mode == "solid" and not view.bones:
        frame.renderer.draw_box(bone.m, color)
    else:
        frame.renderer.draw_box(bone.m, color, outline=True, on_top=view.bones)


def bone_bounds(app: App, entity: int, bone) -> np.ndarray:
    return gfx.BOX_VERTICES.astype(float) @ bone.m[:3, :3].T + bone.m[:3, 3]


def draw_particles(frame: Frame, entity: int, pool) -> None:
    """A particle pool as its ParticleStyle says (points, spheres, streaks or geometry)."""
    app, renderer = frame.app, frame.renderer
    style = app.try_component(entity, ParticleStyle) or _DEFAULT_STYLE
    geometry = None if ParticleGeometry is None else app.try_component(entity, ParticleGeometry)
    shape = particle_shape(frame.view, style, geometry is not None)
    if shape == "streaks":
        position = np.asarray(pool.position, dtype=np.float32)
        tail = position - np.asarray(pool.velocity, dtype=np.float32) * np.float32(style.streak)
        lines = np.stack((position, tail), axis=1).reshape(-1, 3)
        colors = np.repeat(np.asarray(pool.color, dtype=np.float32), 2, axis=0)
        renderer.draw_lines(("streaks", entity), pool, lines, colors)
    elif shape == "geometry":
        mesh = geometry.mesh
        renderer.draw_instanced(("geometry", entity), pool, mesh, mesh.vertices, mesh.normals,
                                mesh.triangles, pool.position, pool.color,
                                pool.velocity if style.align == "velocity" else None,
                                scale=geometry.scale(style))
    else:
        renderer.draw_points(("particles", entity), pool, pool.position, pool.color, style.diameter,
                             as_spheres=shape == "spheres")


def particle_bounds(app: App, entity: int, pool) -> np.ndarray:
    return np.asarray(pool.position, float)


class RenderSystem(System):
    """Draws every registered drawable with the app's camera and view options.

    Stage RENDER (once per drawn frame, never in a simulation step). Reads the RenderTarget,
    Camera and ViewState resources and, through the drawables, their components; writes
    nothing in the world. ``view_proj`` (4, 4) is the projection @ view matrix of the last frame.
    """

    stage = Stage.RENDER

    def __init__(self):
        self.renderer: gfx.Renderer | None = None
        self.view_proj = np.eye(4)

    def reset(self) -> None:
        styles = [style for _, style in self.query(ParticleStyle)]
        view = self.app.init_resource(ViewState)
        view.styles_geometry = bool(styles) and all(style.shape != "points" for style in styles)

    def process(self, dt: float) -> None:
        app = self.app
        target = app.get_resource(RenderTarget)
        if target is None:
            return
        if self.renderer is None or self.renderer.ctx is not target.ctx:
            self.renderer = gfx.Renderer(target.ctx, box=_BONE_BOX)
        r = self.renderer
        view = app.init_resource(ViewState)
        camera = ensure_camera(app)
        r.begin(target.framebuffer or target.ctx.screen, camera, app.settings.get("lights") or [],
                shadows=view.shadows, bounds=scene_bounds(app) if view.shadows else None)
        if view.grid:
            r.draw_grid()
        frame = Frame(app, r, view)
        for drawable in app.registry(DRAWABLES).values():
            for entity, component in self.query(drawable.component):
                drawable.draw(frame, entity, component)
        r.end()
        self.view_proj = r.view_proj


def particle_shape(view: ViewState, style: ParticleStyle, has_geometry: bool) -> str:
    """What an emitter's particles are drawn as now: its style, unless the P key (view.
    particle_geometry) or the points view mode says otherwise."""
    geometry = style.shape != "points" if view.particle_geometry is None else view.particle_geometry
    if view.mode == "points" or not geometry:
        return "points"
    if style.shape == "points":
        return "geometry" if has_geometry else "spheres"
    if style.shape == "geometry" and not has_geometry:  # built from Python without a geometry
        return "spheres"
    return style.shape


_DEFAULT_STYLE = ParticleStyle()

if Mesh is not None:
    from ecs_anim.components.mesh import box as _box

    _bone = _box((2.0, 1.0, 2.0))  # the box primitive, moved up so a bone's box starts at its joint
    _BONE_BOX = (_bone.vertices + np.float32([0, 0.5, 0]), _bone.normals, _bone.triangles)


class RenderPlugin(Plugin):
    """The RENDER stage, the ``lights:`` scene setting, the ``particle_style:`` and
    ``geometry:`` entity keys, and the drawables of skins, meshes, bones and particles."""

    name = "render"

    def build(self, app: App) -> None:
        for component, draw, bounds in ((Skin, draw_skin, None), (Mesh, draw_mesh, mesh_bounds),
                                        (Bone, draw_bone, bone_bounds), (Particles, draw_particles, particle_bounds)):
            if component is not None and (component is not Skin or Mesh is not None):
                app.register_drawable(component, draw, bounds)
        app.add_setting("lights", LIGHTS)
        app.add_component("particle_style", ParticleStyle)
        if ParticleGeometry is not None:
            geometry = MeshSchema(app).with_doc("the mesh each particle of this entity's emitter is drawn as (shape: "
                                                "geometry), in the particle's own space: the forms and keys of mesh:")
            app.add_component("geometry", ParticleGeometry, schema=geometry, cache=True)  # built once per load
        app.add_system(RenderSystem())
