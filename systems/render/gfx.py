"""GL side of rendering: shaders, GPU buffers, the camera and a headless framebuffer.

Nothing here knows about components: :class:`Renderer` draws arrays it is given (meshes,
points, lines, instanced spheres) into any moderngl framebuffer, so the same code draws into
a moderngl-window window and into an EGL :class:`Offscreen` target. The render system
(``ecs_anim.systems.render.plugin``) walks the world and feeds it.

Colours in are linear RGB; the fragment shaders write sRGB, like a PNG or a screen expects.
"""

from __future__ import annotations

import math as _math
from dataclasses import dataclass as _dataclass, field as _field
from importlib import resources as _resources
from typing import Any as _Any, Hashable as _Hashable

import numpy as _np

from ecs_anim import math3d as _m

MAX_LIGHTS = 8
"""Lights the lit shader takes, the headlight included."""

CLEAR_COLOR = (0.11, 0.12, 0.14)
"""Background as stored in the image (sRGB values in [0, 1]; a clear is not gamma-encoded)."""

AMBIENT = 0.18
"""Ambient fraction of a surface's colour, lit or not."""

DEFAULT_POINT_SIZE = 0.04
"""Particle diameter in metres when a pool does not say."""

VIEW_MODES = ("solid", "wireframe", "points")
"""What V cycles through."""

MESH_POINT_PIXELS = 4.0
"""Point size of the points view of a mesh, in pixels (whatever the distance)."""


def shader_source(name: str, defines: tuple[str, ...] = ()) -> str:
    """Text of ``systems/render/shaders/<name>`` with ``#include "file"`` lines expanded and a
    ``#define`` of each of ``defines`` after its ``#version`` line."""
    text = _resources.files("ecs_anim.systems.render").joinpath("shaders", name).read_text(encoding="utf-8")
    out = []
    for line in text.splitlines():
        if line.startswith("#include"):
            out.append(shader_source(line.split('"')[1]))
        else:
            out.append(line)
            if line.startswith("#version"):
                out.extend(f"#define {name}" for name in defines)
    return "\n".join(out) + "\n"


class HeadlessError(RuntimeError):
    """No headless OpenGL context could be created (EGL missing or broken)."""


def create_headless_context():
    """A standalone OpenGL 3.3 context through EGL: no display needed."""
    import moderngl

    try:
        return moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as exc:  # noqa: BLE001 - any driver failure gets one clear message
        raise HeadlessError(
            f"cannot create a headless OpenGL context through EGL ({type(exc).__name__}: {exc}); "
            "install Mesa's EGL (e.g. apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri)"
        ) from exc


# ---- camera -------------------------------------------------------------------------------
@_dataclass(slots=True)
class Camera:
    """A perspective camera looking from ``eye`` at ``target``; the viewer orbits and zooms it.

    eye, target : (3,) float64, metres, world space
    fov         : vertical field of view, degrees
    """

    eye: _np.ndarray = _field(default_factory=lambda: _np.array([0.0, 2.0, 8.0]))
    target: _np.ndarray = _field(default_factory=lambda: _np.zeros(3))
    fov: float = 45.0

    @classmethod
    def from_setting(cls, value: dict | None) -> "Camera":
        if not value:
            return cls()
        return cls(_np.array(value["eye"], dtype=float), _np.array(value["target"], dtype=float), float(value["fov"]))

    @classmethod
    def framing(cls, low, high, fov: float = 45.0) -> "Camera":
        """A camera slightly above and in front (+z) of a box, seeing all of it."""
        low, high = _np.asarray(low, float), _np.asarray(high, float)
        center = (low + high) / 2
        radius = max(float(_np.linalg.norm(high - low)) / 2, 0.5)
        distance = radius / _math.sin(_math.radians(fov) / 2) * 1.1
        direction = _np.array([0.0, 0.35, 1.0]) / _np.linalg.norm([0.0, 0.35, 1.0])
        return cls(center + distance * direction, center, fov)

    @property
    def distance(self) -> float:
        return float(_np.linalg.norm(self.eye - self.target))

    def view(self) -> _np.ndarray:
        return _m.look_at(self.eye, self.target)

    def projection(self, aspect: float) -> _np.ndarray:
        d = max(self.distance, 1e-3)
        return _m.perspective(self.fov, aspect, max(d * 0.01, 0.01), d * 50 + 100)

    def orbit(self, yaw_degrees: float, pitch_degrees: float) -> None:
        """Turn the eye around the target: yaw about world up, pitch kept inside +-89 deg."""
        offset = self.eye - self.target
        r = _np.linalg.norm(offset)
        yaw = _math.atan2(offset[0], offset[2]) + _math.radians(yaw_degrees)
        pitch = _math.asin(_np.clip(offset[1] / r, -1, 1)) + _math.radians(pitch_degrees)
        pitch = max(min(pitch, _math.radians(89)), _math.radians(-89))
        self.eye = self.target + r * _np.array(
            [_math.cos(pitch) * _math.sin(yaw), _math.sin(pitch), _math.cos(pitch) * _math.cos(yaw)]
        )

    def copy(self) -> "Camera":
        return Camera(self.eye.copy(), self.target.copy(), self.fov)

    def frame(self, low, high) -> None:
        """Aim at the centre of the box (low, high) from the distance that shows all of it,
        keeping the direction the camera looks from (Blender's View All)."""
        framed = Camera.framing(low, high, self.fov)
        direction = self.eye - self.target
        norm = _np.linalg.norm(direction)
        direction = direction / norm if norm > 1e-9 else framed.eye - framed.target
        self.target = framed.target
        self.eye = framed.target + framed.distance * direction / _np.linalg.norm(direction)

    def zoom(self, factor: float) -> None:
        """Move the eye towards (factor < 1) or away from (> 1) the target."""
        self.eye = self.target + (self.eye - self.target) * max(factor, 1e-3)


SHADOW_MAP_SIZE = 1024
"""Pixels per side of the key light's shadow map."""

SHADOW_STRENGTH = 0.7
"""Share of the key light a full shadow takes away (1 would leave shadowed ground ambient-black)."""

SHADOW_CASTING_PARTICLES = 10_000
"""Sphere particle pools up to this many cast shadows (a fountain's drops); larger ones (snow,
spray) only receive them: their shadows are a speckle that would draw the pool a second time."""

SHADOW_OFFSET = (2.0, 4.0)
"""glPolygonOffset (factor, units) of the shadow pass, so lit surfaces do not shadow themselves."""

SHADOW_NORMAL_OFFSET = 2.0
"""Map texels a lookup moves out along the surface normal where the light grazes (times the
sine of the angle to the light; three.js' normalBias): no acne on curved surfaces."""

SHADOW_SLOPE_BIAS = 1.0
"""Map texels of depth a lookup is lowered by, times 1 + tan(angle to the light) (a slope-scaled
bias, the depth a surface at that angle spans across a texel)."""


def _set_uniforms(program, **values) -> None:
    """Set the uniforms ``program`` has (a GLSL compiler drops those a shader never reads)."""
    for name, value in values.items():
        if name in program:
            program[name].value = value


def key_light(lights: list[dict]) -> int:
    """Index (in pack_lights' order) of the light that casts shadows: the scene's first sun
    (a light with a direction), else light 0, the headlight."""
    for i, light in enumerate(list(lights)[: MAX_LIGHTS - 1], start=1):
        if light.get("direction") is not None:
            return i
    return 0


def shadow_direction(camera: Camera, lights: list[dict]) -> _np.ndarray:
    """(3,) unit vector towards the light whose shadows are drawn: the scene's first sun, else
    a light high above the eye (mostly overhead, leaning a little towards the camera), so
    shadows fall just below and behind what casts them and the sides the camera sees stay lit:
    heights and landings read at a glance, as in Blender's solid view."""
    key = key_light(lights)
    if key:
        return -_np.asarray(list(lights)[key - 1]["direction"], float)
    towards_eye = camera.eye - camera.target
    towards_eye = towards_eye / max(float(_np.linalg.norm(towards_eye)), 1e-9)
    direction = towards_eye + _np.array([0.0, 4.0, 0.0])
    return direction / _np.linalg.norm(direction)


def shadow_view_proj(towards_light, low, high) -> tuple[_np.ndarray, _np.ndarray]:
    """(view, projection) of an orthographic camera looking along a sun's light onto the box
    (low, high) in world space, its square just holding the box's bounding sphere. The box is
    stretched down to the ground (y = 0), where shadows are looked for."""
    low, high = _np.minimum(_np.asarray(low, float), [_np.inf, 0.0, _np.inf]), _np.asarray(high, float)
    center = (low + high) / 2
    radius = max(float(_np.linalg.norm(high - low)) / 2, 0.5) * 1.05
    direction = _np.asarray(towards_light, float) / max(float(_np.linalg.norm(towards_light)), 1e-9)
    up = _np.array([0.0, 1.0, 0.0]) if abs(direction[1]) < 0.99 else _np.array([0.0, 0.0, 1.0])
    view = _m.look_at(center + direction * 2 * radius, center, up)
    proj = _m.orthographic(radius, radius, radius * 0.01, radius * 4)
    return view, proj


def pack_lights(camera: Camera, lights: list[dict]) -> tuple[_np.ndarray, _np.ndarray]:
    """(MAX_LIGHTS, 4) positions and (MAX_LIGHTS, 3) colours for the lit shader.

    Light 0 is a headlight shining along the view direction, tilted down from above; it dims to half when the scene
    brings its own lights so they stay visible.
    """
    positions = _np.zeros((MAX_LIGHTS, 4), dtype="f4")
    colors = _np.zeros((MAX_LIGHTS, 3), dtype="f4")
    head = camera.eye - camera.target
    head = head / max(_np.linalg.norm(head), 1e-9) + _np.array([0.0, 0.6, 0.0])  # a bit above the eye, so floors catch light
    positions[0, :3] = head / max(_np.linalg.norm(head), 1e-9)
    colors[0] = 0.85 if not lights else 0.45
    for i, light in enumerate(lights[: MAX_LIGHTS - 1], start=1):
        if light.get("position") is not None:
            positions[i] = (*light["position"], 1.0)
        else:
            d = _np.asarray(light["direction"], float)
            positions[i, :3] = -d / max(_np.linalg.norm(d), 1e-9)  # shader wants "towards the light"
        colors[i] = _np.asarray(light["color"], float) * light["intensity"]
    return positions, colors


# ---- geometry helpers -----------------------------------------------------------------------
BOX_VERTICES = _np.array(
    [[x, y, z] for x in (-1, 1) for y in (0, 1) for z in (-1, 1)], dtype="f4"
)
"""Corners of the bone box (-1,0,-1) x (1,1,1); index = 4*(x>0) + 2*(y>0) + (z>0)."""

BOX_EDGES = _np.array(
    [[a, b] for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1], dtype="u4"
)


def grid_lines(half_size: int = 10, spacing: float = 1.0) -> tuple[_np.ndarray, _np.ndarray]:
    """Ground grid on y = 0: positions (L*2, 3) and colours; the x axis red, z axis blue."""
    ticks = _np.arange(-half_size, half_size + 1) * spacing
    extent = half_size * spacing
    n = len(ticks)
    along_x = _np.stack([_np.full(n, -extent), _np.zeros(n), ticks, _np.full(n, extent), _np.zeros(n), ticks], 1)
    along_z = _np.stack([ticks, _np.zeros(n), _np.full(n, -extent), ticks, _np.zeros(n), _np.full(n, extent)], 1)
    lines = _np.concatenate([along_x, along_z]).reshape(-1, 3)
    colors = _np.full((len(lines), 3), 0.07)
    mid = n // 2
    colors[2 * mid: 2 * mid + 2] = (0.45, 0.06, 0.06)  # z = 0 line: the x axis
    colors[2 * (n + mid): 2 * (n + mid) + 2] = (0.06, 0.1, 0.5)  # x = 0 line: the z axis
    return lines.astype("f4"), colors.astype("f4")


# ---- GPU buffers ---------------------------------------------------------------------------
class _Stream:
    """A vertex buffer rewritten every frame: orphaned and written, never recreated unless
    the data grows."""

    def __init__(self, ctx, data: _np.ndarray):
        self.ctx = ctx
        self.buffer = ctx.buffer(reserve=max(data.nbytes, 16), dynamic=True)
        self.write(data)

    def write(self, data: _np.ndarray) -> bool:
        """Upload ``data``; returns True when the buffer had to be recreated (bigger data)."""
        data = _np.ascontiguousarray(data, dtype="f4")
        if data.nbytes > self.buffer.size:
            self.buffer.release()
            self.buffer = self.ctx.buffer(reserve=data.nbytes, dynamic=True)
            self.buffer.write(data)
            return True
        self.buffer.orphan(self.buffer.size)
        self.buffer.write(data)
        return False

    def release(self) -> None:
        self.buffer.release()


class _GpuMesh:
    """One mesh on the GPU: positions, normals, optional vertex colours, triangle and edge
    indices, and the vertex arrays that draw it lit, as lines or as points."""

    def __init__(self, renderer: "Renderer", source, vertices, normals, triangles, edges, colors=None):
        ctx = renderer.ctx
        self.source = source  # the object these buffers were made from (cache identity)
        self.count = len(vertices)
        self.positions = _Stream(ctx, vertices)
        self.normals = _Stream(ctx, normals if normals is not None else _np.zeros_like(vertices))
        self.colors = _Stream(ctx, colors if colors is not None else _np.zeros_like(vertices))
        self.tri = ctx.buffer(_np.ascontiguousarray(triangles, dtype="u4").tobytes() or b"\0" * 12)
        self.tri_count = int(_np.size(triangles))
        self.edge = ctx.buffer(_np.ascontiguousarray(edges, dtype="u4").tobytes() or b"\0" * 8)
        self.edge_count = int(_np.size(edges))
        self.renderer = renderer
        self._build_vaos()

    def _build_vaos(self) -> None:
        ctx, r = self.renderer.ctx, self.renderer
        attrs = [(self.positions.buffer, "3f", "in_position"), (self.normals.buffer, "3f", "in_normal"),
                 (self.colors.buffer, "3f", "in_color")]
        flat = [(self.positions.buffer, "3f", "in_position"), (self.colors.buffer, "3f", "in_color")]
        self.vao_lit = ctx.vertex_array(r.lit, attrs, index_buffer=self.tri, index_element_size=4, skip_errors=True)
        self.vao_edges = ctx.vertex_array(r.flat, flat, index_buffer=self.edge, index_element_size=4, skip_errors=True)
        self.vao_points = ctx.vertex_array(r.flat, flat, skip_errors=True)

    def update(self, positions=None, normals=None, colors=None) -> None:
        grown = False
        for stream, data in ((self.positions, positions), (self.normals, normals), (self.colors, colors)):
            if data is not None:
                grown |= stream.write(data)
        if grown:
            self._release_vaos()
            self._build_vaos()
        if positions is not None:
            self.count = len(positions)

    def _release_vaos(self) -> None:
        for vao in (self.vao_lit, self.vao_edges, self.vao_points):
            vao.release()

    def release(self) -> None:
        self._release_vaos()
        for b in (self.positions, self.normals, self.colors):
            b.release()
        self.tri.release()
        self.edge.release()


class _GpuPoints:
    """A point cloud (or line list) rewritten every frame: positions and colours."""

    def __init__(self, renderer: "Renderer", source, positions, colors):
        ctx = renderer.ctx
        self.source = source
        self.renderer = renderer
        self.positions = _Stream(ctx, positions)
        self.colors = _Stream(ctx, colors)
        self.count = len(positions)
        self._build()

    def _build(self) -> None:
        r = self.renderer
        self.vao = r.ctx.vertex_array(r.flat, [(self.positions.buffer, "3f", "in_position"),
                                               (self.colors.buffer, "3f", "in_color")], skip_errors=True)
        self.vao_spheres = [r.ctx.vertex_array(program, [(self.positions.buffer, "3f", "in_position"),
                                                         (self.colors.buffer, "3f", "in_color")], skip_errors=True)
                            for program in r.impostors]

    def update(self, positions, colors) -> None:
        grown = self.positions.write(positions)
        grown |= self.colors.write(colors)
        self.count = len(positions)
        if grown:
            self._release_arrays()
            self._build()

    def _release_arrays(self) -> None:
        for vao in (self.vao, *self.vao_spheres):
            vao.release()

    def release(self) -> None:
        self._release_arrays()
        self.positions.release()
        self.colors.release()


class _GpuGeometry:
    """A static mesh for instancing: positions, normals and triangle indices, uploaded once."""

    def __init__(self, renderer: "Renderer", source, vertices, normals, triangles):
        ctx = renderer.ctx
        self.source = source
        vertices = _np.ascontiguousarray(vertices, dtype="f4")
        normals = vertices if normals is None else _np.ascontiguousarray(normals, dtype="f4")
        self.positions = ctx.buffer(vertices.tobytes() or b"\0" * 12)
        self.normals = ctx.buffer(normals.tobytes() or b"\0" * 12)
        self.tri = ctx.buffer(_np.ascontiguousarray(triangles, dtype="u4").tobytes() or b"\0" * 12)
        self.tri_count = int(_np.size(triangles))

    def release(self) -> None:
        for b in (self.positions, self.normals, self.tri):
            b.release()


class _GpuInstances:
    """Per-instance positions, colours and (optionally) velocities, orphaned and rewritten
    every frame, and the vertex array that draws a _GpuGeometry once per instance."""

    def __init__(self, renderer: "Renderer", source, geometry: _GpuGeometry, positions, colors, velocities):
        ctx = renderer.ctx
        self.source = source
        self.renderer = renderer
        self.geometry = geometry
        self.positions = _Stream(ctx, positions)
        self.colors = _Stream(ctx, colors)
        self.velocities = None if velocities is None else _Stream(ctx, velocities)
        self.count = len(positions)
        self._build()

    def _build(self) -> None:
        r, g = self.renderer, self.geometry
        attrs = [(g.positions, "3f", "in_position"), (g.normals, "3f", "in_normal"),
                 (self.positions.buffer, "3f/i", "in_offset"), (self.colors.buffer, "3f/i", "in_icolor")]
        if self.velocities is not None:
            attrs.append((self.velocities.buffer, "3f/i", "in_ivelocity"))
        self.vao = r.ctx.vertex_array(r.lit, attrs, index_buffer=g.tri, index_element_size=4, skip_errors=True)

    def update(self, geometry: _GpuGeometry, positions, colors, velocities) -> None:
        rebuild = geometry is not self.geometry or (velocities is None) != (self.velocities is None)
        self.geometry = geometry
        rebuild |= self.positions.write(positions)
        rebuild |= self.colors.write(colors)
        if velocities is None:
            if self.velocities is not None:
                self.velocities.release()
                self.velocities = None
        elif self.velocities is None:
            self.velocities = _Stream(self.renderer.ctx, velocities)
        else:
            rebuild |= self.velocities.write(velocities)
        self.count = len(positions)
        if rebuild:
            self.vao.release()
            self._build()

    def release(self) -> None:
        self.vao.release()
        for s in (self.positions, self.colors, self.velocities):
            if s is not None:
                s.release()


class Renderer:
    """Draws arrays into a framebuffer with a moderngl context it is given.

    Per frame: ``begin(target, camera, lights)``, then ``draw_*`` calls, then ``end()``. The
    draws upload their buffers at once and are queued: end() runs the lit ones into the key
    light's shadow map first (when shadows are on), then all of them into the target.
    Buffers are cached by a key the caller gives (e.g. an entity id) and rebuilt when the
    ``source`` object behind the key changes; keys not drawn in a frame are released at end().
    """

    def __init__(self, ctx, *, box):
        """``box``: the bone box (-1,0,-1) x (1,1,1) as (vertices, normals, triangles), given by
        the render plugin (the mesh primitives are a plugin's, not the engine's). Sphere
        particles need no mesh: they are impostors (draw_points)."""
        import moderngl

        self.ctx = ctx
        self._mgl = moderngl
        self.lit = ctx.program(vertex_shader=shader_source("lit.vert"), fragment_shader=shader_source("lit.frag"))
        self.flat = ctx.program(vertex_shader=shader_source("flat.vert"), fragment_shader=shader_source("flat.frag"))
        # impostor spheres in two passes (impostor.vert): those lit per pixel, those of a few pixels
        self.impostors = tuple(ctx.program(vertex_shader=shader_source("impostor.vert", defines),
                                           fragment_shader=shader_source("impostor.frag", defines))
                               for defines in ((), ("SMALL_SPRITES",)))
        gv, gc = grid_lines()
        self._grid = _GpuPoints(self, "grid", gv, gc)
        bv, bn, bt = box
        self._box = _GpuMesh(self, "box", bv, bn, bt, _np.zeros((0, 2), "u4"))
        self._box_lines = _GpuMesh(self, "box-lines", BOX_VERTICES, None, _np.zeros((0, 3), "u4"), BOX_EDGES)
        self._cache: dict[_Hashable, _Any] = {}
        self._seen: set = set()
        self._queue: list = []
        self._shadow_map = self._shadow_fbo = None  # made on the first shadowed frame
        self._no_shadow = ctx.depth_texture((1, 1), data=_np.ones(1, "f4").tobytes())  # bound when not sampling
        self._no_shadow.compare_func = "<="
        self._light_view_proj = None
        self.view = self.proj = self.view_proj = _np.eye(4)
        self.eye = _np.zeros(3)

    # ---- frame ------------------------------------------------------------------------
    def begin(self, target, camera: Camera, lights: list[dict] = (), clear=CLEAR_COLOR, *,
              shadows: bool = False, bounds=None) -> None:
        """Start a frame into ``target`` with the camera and lights. ``shadows``: the key light
        casts shadows onto lit surfaces, over the world box ``bounds`` (low, high) that holds
        everything that casts or receives them. Draws are queued and run at end()."""
        target.use()
        x, y, w, h = target.viewport
        self.target, self.clear = target, clear
        self.viewport_height = max(h, 1)
        self.view = camera.view()
        self.proj = camera.projection(w / max(h, 1))
        self.view_proj = self.proj @ self.view
        self.eye = camera.eye
        positions, colors = pack_lights(camera, list(lights))
        key = key_light(lights)
        for program in (self.lit, *self.impostors):
            _set_uniforms(program, u_eye=tuple(camera.eye), u_ambient=AMBIENT,
                          u_light_count=1 + min(len(lights), MAX_LIGHTS - 1), u_key_light=key)
            program["u_light_position"].write(positions.tobytes())
            program["u_light_color"].write(colors.tobytes())
        self._light_view_proj = None
        self._shadow_texel_metres = 0.0
        if shadows and bounds is not None:
            self._shadow_towards = shadow_direction(camera, lights)
            self._light_view_proj = shadow_view_proj(self._shadow_towards, *bounds)
            self._shadow_texel_metres = 2.0 / self._light_view_proj[1][0, 0] / SHADOW_MAP_SIZE
        self._set_camera(self.view, self.proj, (w, h))
        self._queue: list[tuple[_Any, bool]] = []
        self._seen = set()

    def _set_camera(self, view, proj, viewport) -> None:
        """The matrices of the pass: the camera's, or the key light's (the shadow pass)."""
        view_proj = proj @ view
        self.lit["u_view_proj"].write(view_proj.T.astype("f4").tobytes())
        for imp in self.impostors:
            imp["u_view"].write(view.T.astype("f4").tobytes())
            imp["u_proj"].write(proj.T.astype("f4").tobytes())
            imp["u_view_inverse"].write(_np.linalg.inv(view).T.astype("f4").tobytes())
            imp["u_shininess"].value = 16.0
            # pixels per metre at distance 1: the y scale times half the height
            imp["u_pixels_per_unit"].value = float(proj[1, 1] * max(viewport[1], 1) / 2)
        flat = self.flat
        flat["u_view"].write(view.T.astype("f4").tobytes())
        flat["u_proj"].write(proj.T.astype("f4").tobytes())
        flat["u_pixels_per_unit"].value = float(proj[1, 1] * max(viewport[1], 1) / 2)

    def _draw(self, run, casts_shadow: bool = False, cast=None) -> None:
        """Queue a draw for end(); ``casts_shadow``: it is run in the shadow pass too (or
        ``cast`` is, a cheaper draw of the same shape)."""
        self._queue.append((run, cast or (run if casts_shadow else None)))

    def end(self) -> None:
        """Run the frame: the shadow pass (the queued lit draws, depth only, from the key
        light), then every queued draw into the target; then release the buffers of keys not
        drawn this frame (entities gone after a reload)."""
        ctx, mgl = self.ctx, self._mgl
        ctx.disable(mgl.CULL_FACE | mgl.BLEND)
        ctx.enable(mgl.DEPTH_TEST | mgl.PROGRAM_POINT_SIZE)
        shadowed = self._light_view_proj is not None
        if shadowed:
            self._shadow_pass()
        self.target.use()
        self.target.clear(*self.clear, 1.0, depth=1.0)
        x, y, w, h = self.target.viewport
        self._set_camera(self.view, self.proj, (w, h))
        for program in (self.lit, *self.impostors):
            _set_uniforms(program, u_depth_only=0, u_shadows=int(shadowed), u_shadow_map=1,
                          u_shadow_strength=SHADOW_STRENGTH, u_shadow_texel=1.0 / SHADOW_MAP_SIZE,
                          u_shadow_offset=SHADOW_NORMAL_OFFSET * self._shadow_texel_metres)
            if shadowed:
                # one texel of world distance in map depth units (an orthographic map: depth is
                # linear, d(depth)/d(metre) = -proj[2, 2] / 2)
                depth_per_metre = abs(float(self._light_view_proj[1][2, 2])) / 2
                _set_uniforms(program, u_shadow_towards=tuple(float(v) for v in self._shadow_towards),
                              u_shadow_bias=SHADOW_SLOPE_BIAS * self._shadow_texel_metres * depth_per_metre)
            if shadowed and "u_light_view_proj" in program:
                program["u_light_view_proj"].write(self._shadow_lookup().T.astype("f4").tobytes())
        (self._shadow_map if shadowed else self._no_shadow).use(location=1)
        for run, _ in self._queue:
            run()
        self._queue = []
        for key in [k for k in self._cache if k not in self._seen]:
            self._cache.pop(key).release()

    def _shadow_pass(self) -> None:
        if self._shadow_map is None:
            self._shadow_map = self.ctx.depth_texture((SHADOW_MAP_SIZE, SHADOW_MAP_SIZE))
            self._shadow_map.compare_func = "<="
            self._shadow_map.repeat_x = self._shadow_map.repeat_y = False
            self._shadow_fbo = self.ctx.framebuffer(depth_attachment=self._shadow_map)
        self._no_shadow.use(location=1)  # never sample the map being drawn
        self._shadow_fbo.use()
        self._shadow_fbo.clear(depth=1.0)
        view, proj = self._light_view_proj
        self._set_camera(view, proj, (SHADOW_MAP_SIZE, SHADOW_MAP_SIZE))
        self._shadow_pixels_per_metre = proj[1, 1] * SHADOW_MAP_SIZE / 2
        for program in (self.lit, *self.impostors):
            _set_uniforms(program, u_depth_only=1, u_shadows=0)
        self.ctx.polygon_offset = SHADOW_OFFSET
        for _, cast in self._queue:
            if cast is not None:
                cast()
        self.ctx.polygon_offset = (0.0, 0.0)

    def _shadow_lookup(self) -> _np.ndarray:
        view, proj = self._light_view_proj
        return proj @ view

    def _cached(self, key, source, make):
        self._seen.add(key)
        entry = self._cache.get(key)
        if entry is not None and entry.source is not source:
            entry.release()
            entry = None
        if entry is None:
            entry = self._cache[key] = make()
            entry.fresh = True
        else:
            entry.fresh = False
        return entry

    # ---- uniforms -----------------------------------------------------------------------
    def _set_model(self, model) -> None:
        model = _np.asarray(model, dtype=float)
        self.lit["u_model"].write(model.T.astype("f4").tobytes())
        self.lit["u_normal_matrix"].write(_m.normal_matrix(model).T.astype("f4").tobytes())
        self.flat["u_model"].write(model.T.astype("f4").tobytes())

    def _flat(self, color=None, point_size: float = 0.0, round_points: bool = False, point_pixels: float = 0.0) -> None:
        f = self.flat
        f["u_use_vertex_color"].value = 0.0 if color is not None else 1.0
        f["u_color"].value = tuple(float(c) for c in (color if color is not None else (1, 1, 1)))
        f["u_point_size"].value = float(point_size)
        f["u_point_pixels"].value = float(point_pixels)
        f["u_round_points"].value = int(round_points)

    def _lit(self, color=None, shininess: float = 32.0, instanced: bool = False, radius: float = 1.0,
             align: bool = False) -> None:
        lit = self.lit
        lit["u_align"].value = int(align)
        lit["u_use_vertex_color"].value = 0.0 if color is not None else 1.0
        lit["u_color"].value = tuple(float(c) for c in (color if color is not None else (1, 1, 1)))
        lit["u_shininess"].value = float(shininess)
        lit["u_instanced"].value = int(instanced)
        lit["u_radius"].value = float(radius)

    # ---- draws (queued; run at end()) ----------------------------------------------------
    def draw_grid(self) -> None:
        def run():
            self._set_model(_np.eye(4))
            self._flat(None)
            self._grid.vao.render(self._mgl.LINES)

        self._draw(run)

    def draw_mesh(self, key, source, vertices, normals, triangles, edges, model, *, color=None,
                  colors=None, shininess: float = 32.0, mode: str = "solid", dynamic: bool = False) -> None:
        """A mesh with a model matrix. ``color`` (3,) or per-vertex ``colors`` (V,3).
        ``dynamic``: vertices/normals/colors change every frame (a skin): rewrite them."""
        entry = self._cached(key, source, lambda: _GpuMesh(self, source, vertices, normals, triangles, edges, colors))
        if dynamic and not entry.fresh:
            entry.update(vertices, normals, colors)
        color = color if colors is None else None

        def run():
            self._set_model(model)
            if mode == "solid":
                self._lit(color, shininess)
                entry.vao_lit.render(self._mgl.TRIANGLES, vertices=entry.tri_count)
            elif mode == "wireframe":
                self._flat(color)
                if entry.edge_count:
                    entry.vao_edges.render(self._mgl.LINES, vertices=entry.edge_count)
            else:
                self._flat(color, round_points=True, point_pixels=MESH_POINT_PIXELS)
                entry.vao_points.render(self._mgl.POINTS, vertices=entry.count)

        self._draw(run, casts_shadow=mode == "solid")

    def draw_points(self, key, source, positions, colors, size: float = DEFAULT_POINT_SIZE,
                    as_spheres: bool = False) -> None:
        """World-space points, rewritten every frame: discs ``size`` metres across (distance-
        attenuated GL points) or lit spheres of that diameter, drawn as impostors (one point
        sprite per point, covering its silhouette; the sphere's surface and depth are found
        per pixel)."""
        entry = self._cached(key, source, lambda: _GpuPoints(self, source, positions, colors))
        if not entry.fresh:
            entry.update(positions, colors)

        def run():
            self._set_model(_np.eye(4))
            if as_spheres:
                for program, vao in zip(self.impostors, entry.vao_spheres):
                    program["u_radius"].value = float(size / 2)
                    vao.render(self._mgl.POINTS, vertices=entry.count)
            else:
                self._flat(None, point_size=size, round_points=True)
                entry.vao.render(self._mgl.POINTS, vertices=entry.count)

        def cast():  # a sphere's shadow is its disc: round points of its diameter in the map
            self._set_model(_np.eye(4))
            self._flat(None, round_points=True, point_pixels=max(size * self._shadow_pixels_per_metre, 1.0))
            entry.vao.render(self._mgl.POINTS, vertices=entry.count)

        self._draw(run, cast=cast if as_spheres and entry.count <= SHADOW_CASTING_PARTICLES else None)

    def draw_instanced(self, key, source, mesh_source, vertices, normals, triangles, positions, colors,
                       velocities=None, *, scale: float = 1.0, shininess: float = 16.0) -> None:
        """One lit mesh drawn once per row of ``positions`` (N, 3), in one draw call: each
        instance is the mesh scaled by ``scale``, turned so its +y axis runs along its row of
        ``velocities`` (N, 3) when given (not turned where the velocity is 0), moved to its
        position and coloured by its row of ``colors`` (N, 3).

        The mesh's buffers are made once per ``mesh_source`` object; the per-instance
        buffers (cached by ``source``) are orphaned and rewritten every frame."""
        geometry = self._cached(("instanced-mesh", key), mesh_source,
                                lambda: _GpuGeometry(self, mesh_source, vertices, normals, triangles))
        entry = self._cached(key, source, lambda: _GpuInstances(self, source, geometry, positions, colors, velocities))
        if not entry.fresh:
            entry.update(geometry, positions, colors, velocities)

        def run():
            self._set_model(_np.eye(4))
            self._lit(None, shininess, instanced=True, radius=scale, align=velocities is not None)
            entry.vao.render(self._mgl.TRIANGLES, vertices=geometry.tri_count, instances=entry.count)

        self._draw(run, casts_shadow=True)

    def draw_lines(self, key, source, positions, colors) -> None:
        """World-space line segments (pairs of rows), rewritten every frame."""
        entry = self._cached(key, source, lambda: _GpuPoints(self, source, positions, colors))
        if not entry.fresh:
            entry.update(positions, colors)

        def run():
            self._set_model(_np.eye(4))
            self._flat(None)
            entry.vao.render(self._mgl.LINES, vertices=entry.count)

        self._draw(run)

    def draw_box(self, model, color, *, outline: bool = False, on_top: bool = False) -> None:
        """The bone box (-1,0,-1)x(1,1,1) under ``model``: solid and lit, or as 12 edges
        (``on_top``: drawn over everything, so bones show through their skin)."""
        def run():
            self._set_model(model)
            if outline:
                if on_top:
                    self.ctx.disable(self._mgl.DEPTH_TEST)
                self._flat(color)
                self._box_lines.vao_edges.render(self._mgl.LINES, vertices=self._box_lines.edge_count)
                if on_top:
                    self.ctx.enable(self._mgl.DEPTH_TEST)
            else:
                self._lit(color, 16.0)
                self._box.vao_lit.render(self._mgl.TRIANGLES, vertices=self._box.tri_count)

        self._draw(run, casts_shadow=not outline)

    def release(self) -> None:
        for entry in self._cache.values():
            entry.release()
        self._cache.clear()
        for thing in (self._grid, self._box, self._box_lines):
            thing.release()
        for thing in (self.lit, self.flat, *self.impostors, self._no_shadow, self._shadow_fbo, self._shadow_map):
            if thing is not None:
                thing.release()


# ---- headless target ------------------------------------------------------------------------
class Offscreen:
    """An offscreen framebuffer of ``size`` (w, h) pixels, optionally multisampled, whose
    pixels read back as an (h, w, 3) uint8 array, top row first."""

    def __init__(self, ctx, size: tuple[int, int], samples: int = 0):
        self.ctx = ctx
        self.size = (int(size[0]), int(size[1]))
        max_samples = getattr(ctx, "max_samples", 0) or 0
        self.samples = min(samples, max_samples) if samples > 1 else 0
        self.fbo = ctx.framebuffer(
            color_attachments=[ctx.renderbuffer(self.size, 4, samples=self.samples)],
            depth_attachment=ctx.depth_renderbuffer(self.size, samples=self.samples),
        )
        self._resolve = ctx.framebuffer(color_attachments=[ctx.renderbuffer(self.size, 4)]) if self.samples else None

    def resolve(self):
        """The single-sample framebuffer holding the drawn image (multisampling resolved)."""
        if self._resolve is None:
            return self.fbo
        self.ctx.copy_framebuffer(self._resolve, self.fbo)
        return self._resolve

    def read(self, resolve: bool = True) -> _np.ndarray:
        """The image, top row first; ``resolve=False`` reads what resolve() left (an overlay
        drawn over the resolved image)."""
        source = self.resolve() if resolve else (self._resolve or self.fbo)
        data = source.read(components=3, alignment=1)
        w, h = self.size
        return _np.frombuffer(data, dtype=_np.uint8).reshape(h, w, 3)[::-1].copy()

    def release(self) -> None:
        for fb in (self.fbo, self._resolve):
            if fb is not None:
                for a in (*fb.color_attachments, fb.depth_attachment):
                    if a is not None:
                        a.release()
                fb.release()


def save_png(pixels: _np.ndarray, path) -> None:
    """Write an (h, w, 3) uint8 image as PNG."""
    from PIL import Image

    Image.fromarray(pixels, "RGB").save(path)


def project(view_proj: _np.ndarray, point, size: tuple[int, int]) -> tuple[float, float]:
    """Pixel (column, row from the top) where a world point lands in a ``size`` (w, h) image."""
    clip = view_proj @ _np.append(_np.asarray(point, float), 1.0)
    ndc = clip[:3] / clip[3]
    w, h = size
    return (ndc[0] + 1) / 2 * w, (1 - ndc[1]) / 2 * h
