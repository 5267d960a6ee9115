"""Rendering: the RENDER stage draws the world through ``ecs_anim.gfx`` into whatever
framebuffer the host (window or headless) gives.

The host puts a moderngl context in ``app.resources["gl"]`` and, optionally, a framebuffer in
``app.resources["target"]`` (default: the context's screen). Without a context the system does
nothing, so simulations and tests without GL never pay for it. The camera lives in
``app.resources["camera"]`` (a :class:`ecs_anim.gfx.Camera`, made from the scene's ``camera:``
or framed around the scene on first use) and the view options in ``app.resources["view"]``
(a :class:`ViewState`), so the viewer's keys and mouse change them and a reload keeps them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecs_anim import App, Plugin, Stage, System
from ecs_anim import gfx
from ecs_anim.components.material import Material
from ecs_anim.components.transform import Transform
from ecs_anim.schema import Enum, Float, List, Record, Vec, child_node

# The drawn components arrive from other plugins; each draw path is skipped if its
# component is not there, so rendering works whatever subset of plugins is installed.
try:
    from ecs_anim.components.mesh import Mesh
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
class ViewState:
    """How the world is drawn; the viewer's V, B and P keys change it.

    mode               : "solid", "wireframe" or "points"
    bones              : draw bones over their skins and colour skins by bone weight
    particle_geometry  : None = each emitter's particle_style; True = geometry (the style's
                         spheres, streaks or geometry; a points style becomes the emitter's
                         ``geometry:`` if it has one, else spheres); False = GL points
    grid               : draw the ground grid
    shadows            : the key light casts shadows (a shadow map)
    """

    mode: str = "solid"
    bones: bool = False
    particle_geometry: bool | None = None
    grid: bool = True
    shadows: bool = True

    def cycle_mode(self) -> str:
        modes = gfx.VIEW_MODES
        self.mode = modes[(modes.index(self.mode) + 1) % len(modes)]
        return self.mode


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
            "shape": Enum(PARTICLE_SHAPES, default="points", doc="points, spheres, streaks or geometry"),
            "size": Float(default=None, positive=True, max=100.0, doc="metres across"),
            "streak": Float(default=0.03, positive=True, max=100.0, doc="seconds of velocity per streak"),
            "align": Enum(PARTICLE_ALIGN, default="none", doc="geometry: none, or velocity (+y along the velocity)"),
        }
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

        schema = Mesh.schema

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
            "direction": _optional(Vec(3, nonzero=True, doc="direction the light travels (a sun), world space")),
            "position": _optional(Vec(3, doc="metres, world space (a point light)")),
            "color": Vec(3, default=(1, 1, 1), min=0.0, doc="linear RGB"),
            "intensity": Float(default=1.0, min=0.0, doc="multiplies color"),
        },
        validate=_check_light,
        one_of=("direction", "position"),
    ),
    default=[],
    doc="scene lights besides the headlight",
)


def view_state(app: App) -> ViewState:
    """The app's ViewState (created on first use)."""
    view = app.resources.get("view")
    if view is None:
        view = app.resources["view"] = ViewState()
    return view


def scene_bounds(app: App) -> tuple[np.ndarray, np.ndarray] | None:
    """World-space box (low, high) around everything drawable, or None for an empty scene."""
    import esper

    app._activate()
    lows, highs = [], []

    def add(points):
        if len(points):
            lows.append(points.min(0))
            highs.append(points.max(0))

    if Mesh is not None:
        for _, (mesh, transform) in esper.get_components(Mesh, Transform):
            if len(mesh.vertices):
                low, high = mesh.vertices.min(0), mesh.vertices.max(0)
                corners = np.where(gfx.BOX_VERTICES > 0.5, high, low)  # the 8 corners of the mesh's box
                add(corners @ transform.world[:3, :3].T + transform.world[:3, 3])
    if Particles is not None:
        for _, pool in esper.get_component(Particles):
            add(np.asarray(pool.position, float))
    if Bone is not None:
        for _, bone in esper.get_component(Bone):
            add(gfx.BOX_VERTICES.astype(float) @ bone.m[:3, :3].T + bone.m[:3, 3])
    if not lows:
        return None
    return np.min(lows, 0), np.max(highs, 0)


def ensure_camera(app: App) -> gfx.Camera:
    """The app's camera: kept if there is one, else the scene's ``camera:``, else one that
    frames the scene as it is now (hosts call this right after loading, at time 0)."""
    camera = app.resources.get("camera")
    if camera is None:
        setting = app.settings.get("camera")
        if setting:
            camera = gfx.Camera.from_setting(setting)
        else:
            bounds = scene_bounds(app)
            camera = gfx.Camera.framing(*bounds) if bounds is not None else gfx.Camera()
        app.resources["camera"] = camera
    return camera


class RenderSystem(System):
    """Draws meshes, skins, bones and particle pools with the app's camera and view options.

    Stage RENDER (once per drawn frame, never in a simulation step). Reads Transform, Mesh,
    Material, Skin, Bone, Particles, ParticleStyle; writes nothing in the world. Leaves
    ``app.resources["view_proj"]`` (4, 4), the projection @ view matrix of the last frame.
    """

    stage = Stage.RENDER

    def __init__(self):
        self.renderer: gfx.Renderer | None = None

    def process(self, dt: float) -> None:
        app = self.app
        ctx = app.resources.get("gl")
        if ctx is None:
            return
        if self.renderer is None or self.renderer.ctx is not ctx:
            self.renderer = gfx.Renderer(ctx)
        r = self.renderer
        target = app.resources.get("target") or ctx.screen
        view = view_state(app)
        camera = ensure_camera(app)
        self._shown_color: dict[int, np.ndarray] = {}
        r.begin(target, camera, app.settings.get("lights") or [], shadows=view.shadows,
                bounds=scene_bounds(app) if view.shadows else None)
        if view.grid:
            r.draw_grid()
        skinned_bones = self._draw_skins(view) if Skin is not None and Mesh is not None else set()
        if Mesh is not None:
            self._draw_meshes(view)
        if Bone is not None:
            self._draw_bones(view, skinned_bones)
        if Particles is not None:
            self._draw_particles(view)
        r.end()
        app.resources["view_proj"] = r.view_proj

    def _material(self, entity: int):
        material = self.app.try_component(entity, Material)
        if material is None:
            return np.array([0.8, 0.8, 0.8]), 32.0
        return material.color, material.shininess

    def _draw_meshes(self, view: ViewState) -> None:
        for entity, (mesh, transform) in self.query(Mesh, Transform):
            if Skin is not None and self.app.try_component(entity, Skin) is not None:
                continue
            color, shininess = self._material(entity)
            self.renderer.draw_mesh(("mesh", entity), mesh, mesh.vertices, mesh.normals, mesh.triangles,
                                    mesh.edges, transform.world, color=color, shininess=shininess, mode=view.mode)

    def _draw_skins(self, view: ViewState) -> set[int]:
        skinned: set[int] = set()
        for entity, (skin, mesh, transform) in self.query(Skin, Mesh, Transform):
            bones = [int(b) for b in skin.bones]
            skinned.update(bones)
            color, shininess = self._material(entity)
            positions, normals = skin.positions, skin.normals
            if len(positions) != len(mesh.vertices):  # not skinned yet: draw the rest pose
                positions, normals = mesh.vertices, mesh.normals
            colors = None
            if view.bones and Bone is not None and len(bones) and skin.weights is not None:
                bone_colors = self._bone_colors(bones)
                colors = np.asarray(skin.weights, dtype=np.float32) @ bone_colors  # sum of colour x weight
            self.renderer.draw_mesh(("skin", entity), skin, positions, normals, mesh.triangles, mesh.edges,
                                    transform.world, color=color, colors=colors, shininess=shininess,
                                    mode=view.mode, dynamic=True)
        return skinned

    def _bone_colors(self, bones: list[int]) -> np.ndarray:
        """(B, 3) colours of a skin's bones for the bones view. When they all share one colour
        (the default), weights would not show, so each bone gets one of BONE_PALETTE."""
        colors = np.array([self.app.try_component(b, Bone).color for b in bones], dtype=np.float32)
        if len(bones) > 1 and np.ptp(colors, axis=0).max() < 1e-6:
            colors = BONE_PALETTE[np.arange(len(bones)) % len(BONE_PALETTE)]
        for b, color in zip(bones, colors):
            self._shown_color[b] = color
        return colors

    def _draw_bones(self, view: ViewState, skinned: set[int]) -> None:
        for entity, bone in self.query(Bone):
            color = getattr(bone, "color", (0.9, 0.8, 0.3))
            if entity in skinned:
                if view.bones:  # lighter than its weight colour so the box reads over the skin
                    shown = self._shown_color.get(entity, color)
                    self.renderer.draw_box(bone.m, 0.5 + 0.5 * np.asarray(shown), outline=True, on_top=True)
            elif view.mode == "solid" and not view.bones:
                self.renderer.draw_box(bone.m, color)
            else:
                self.renderer.draw_box(bone.m, color, outline=True, on_top=view.bones)

    def _draw_particles(self, view: ViewState) -> None:
        for entity, pool in self.query(Particles):
            style = self.app.try_component(entity, ParticleStyle) or _DEFAULT_STYLE
            shape = particle_shape(view, style, self._particle_geometry(entity) is not None)
            if shape == "streaks":
                position = np.asarray(pool.position, dtype=np.float32)
                tail = position - np.asarray(pool.velocity, dtype=np.float32) * np.float32(style.streak)
                lines = np.stack((position, tail), axis=1).reshape(-1, 3)
                colors = np.repeat(np.asarray(pool.color, dtype=np.float32), 2, axis=0)
                self.renderer.draw_lines(("streaks", entity), pool, lines, colors)
            elif shape == "geometry":
                geometry = self._particle_geometry(entity)
                mesh = geometry.mesh
                self.renderer.draw_instanced(("geometry", entity), pool, mesh, mesh.vertices, mesh.normals,
                                             mesh.triangles, pool.position, pool.color,
                                             pool.velocity if style.align == "velocity" else None,
                                             scale=geometry.scale(style))
            else:
                self.renderer.draw_points(("particles", entity), pool, pool.position, pool.color, style.diameter,
                                          as_spheres=shape == "spheres")

    def _particle_geometry(self, entity: int):
        return None if ParticleGeometry is None else self.app.try_component(entity, ParticleGeometry)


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


class RenderPlugin(Plugin):
    """The RENDER stage, the ``lights:`` scene setting and the ``particle_style:`` and
    ``geometry:`` entity keys."""

    name = "render"

    def build(self, app: App) -> None:
        app.add_setting("lights", LIGHTS)
        app.add_component("particle_style", ParticleStyle)
        if ParticleGeometry is not None:
            app.add_component("geometry", ParticleGeometry, cache=True)  # immutable: built once per load
        app.add_system(RenderSystem())
