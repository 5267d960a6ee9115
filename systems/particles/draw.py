"""How particle pools are drawn: the ``particle_style:`` and ``geometry:`` keys and the pools'
drawable (systems/render/view.py), added by ParticleDrawPlugin.

The render plugin draws what the registered drawables ask and knows no particles; this plugin
registers the pools' drawable as any plugin does. It imports no GL (the renderer arrives in
the frame; gfx's constants are plain numbers)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecs_anim import App, Plugin
from ecs_anim.components.mesh import Mesh, MeshSchema
from ecs_anim.components.particles import Particles
from ecs_anim.schema import Enum, Float, Record, child_node
from ecs_anim.systems.render import gfx
from ecs_anim.systems.render.view import DRAWABLES, Drawable, Frame, ViewState

PARTICLE_SHAPES = ("points", "spheres", "streaks", "geometry")
PARTICLE_ALIGN = ("none", "velocity")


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
    if ctx.app.try_component(ctx.entity, Particles) is None and not ctx.reported("emitter"):
        ctx.error(f"draws the particles of this entity's emitter:, and it has none (add an emitter: or remove {ctx.key}:)")


def _check_geometry_given(ctx) -> None:
    if ctx.reported("geometry") or ctx.reported("emitter"):
        return  # the geometry: (or emitter:) key is there but wrong: that message is enough
    if ctx.app.try_component(ctx.entity, ParticleGeometry) is None:
        ctx.error("shape: geometry draws each particle as the entity's geometry:, but this entity has no "
                  "geometry: key (add e.g. geometry: {primitive: box, size: [0.1, 0.1, 0.1]}, or use spheres)",
                  child_node(ctx.node, "shape"), key=f"{ctx.key}.shape")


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


def draw_particles(frame: Frame, entity: int, pool) -> None:
    """A particle pool as its ParticleStyle says (points, spheres, streaks or geometry)."""
    app, renderer = frame.app, frame.renderer
    style = app.try_component(entity, ParticleStyle) or _DEFAULT_STYLE
    geometry = app.try_component(entity, ParticleGeometry)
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


def _reset_view(app: App) -> None:
    """After each load: whether every emitter's own style draws geometry, so the viewer's P key
    flips from what is drawn now (ViewState.styles_geometry)."""
    styles = [style for _, style in app.query(ParticleStyle)]
    app.init_resource(ViewState).styles_geometry = bool(styles) and all(style.shape != "points" for style in styles)


class ParticleDrawPlugin(Plugin):
    """The ``particle_style:`` and ``geometry:`` entity keys and the drawable of particle pools
    (points, spheres, streaks or instanced geometry), drawn after meshes and bones."""

    name = "particle_draw"

    def build(self, app: App) -> None:
        app.add_component("particle_style", ParticleStyle)
        geometry = MeshSchema(app).with_doc("the mesh each particle of this entity's emitter is drawn as (shape: "
                                            "geometry), in the particle's own space: the forms and keys of mesh:")
        app.add_component("geometry", ParticleGeometry, schema=geometry, cache=True)  # built once per load
        app.register(DRAWABLES, Particles, Drawable(Particles, draw_particles, particle_bounds, order=3,
                                                    reset=_reset_view))
