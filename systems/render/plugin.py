"""Rendering: the RENDER stage draws every registered drawable through ``ecs_anim.systems.render.gfx`` into the
host's RenderTarget (a typed resource: window or headless, ``ecs_anim.systems.render.view``).

Without a RenderTarget the system does nothing, so simulations and tests without GL never pay
for it. The camera (an ``ecs_anim.systems.render.gfx.Camera`` resource, made from the scene's ``camera:`` or
framed around the scene on first use) and the ViewState resource are the viewer's to change,
and a reload keeps them. Each drawable (an entry of ``view.DRAWABLES``) draws the entities with
its component. This plugin draws meshes, the engine's own geometry; the features that own
other components register theirs the same way (skins and bones: systems/skinning/draw.py,
particle pools: systems/particles/draw.py), so rendering knows none of them. It also owns the
``play`` and ``render`` commands (commands.py).
"""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin, Stage, System
from ecs_anim.components.material import Material
from ecs_anim.components.mesh import Mesh, box as _box
from ecs_anim.components.transform import Transform
from ecs_anim.registries import COMMANDS
from ecs_anim.schema import Float, List, Record, Vec
from ecs_anim.systems.render import gfx
from ecs_anim.systems.render.commands import PLAY, RENDER
from ecs_anim.systems.render.view import DRAWABLES, Drawable, Frame, RenderTarget, ViewState, drawables, \
    ensure_camera, scene_bounds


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


def draw_mesh(frame: Frame, entity: int, mesh) -> None:
    """A mesh in its entity's world space, with its Material, unless an earlier drawable drew
    it (a skin's deformed mesh: it notes the entity in ``frame.notes["meshes_drawn"]``)."""
    if entity in frame.notes.get("meshes_drawn", ()):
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
        self.app.init_resource(ViewState)
        for drawable in drawables(self.app):
            if drawable.reset is not None:
                drawable.reset(self.app)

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
        for drawable in drawables(app):
            for entity, component in self.query(drawable.component):
                drawable.draw(frame, entity, component)
        r.end()
        self.view_proj = r.view_proj


_bone = _box((2.0, 1.0, 2.0))  # the box primitive, moved up so a bone's box starts at its joint
_BONE_BOX = (_bone.vertices + np.float32([0, 0.5, 0]), _bone.normals, _bone.triangles)


class RenderPlugin(Plugin):
    """The RENDER stage, the ``lights:`` scene setting, the drawable of meshes, and the ``play``
    and ``render`` commands."""

    name = "render"

    def build(self, app: App) -> None:
        app.register(DRAWABLES, Mesh, Drawable(Mesh, draw_mesh, mesh_bounds, order=1))
        app.add_setting("lights", LIGHTS)
        app.add_system(RenderSystem())
        app.register(COMMANDS, "play", PLAY)
        app.register(COMMANDS, "render", RENDER)
