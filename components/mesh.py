"""Mesh: triangle geometry of an entity, from a primitive, inline polygons or a file.

YAML forms (all take ``subdivide: n``, 0..6 levels of midpoint subdivision)::

    mesh: {primitive: box, size: [1, 4, 1], subdivide: 3}
    mesh: {primitive: sphere, radius: 0.5, segments: 32, rings: 16}
    mesh: {primitive: cylinder, radius: 0.5, height: 1, segments: 32}
    mesh: {primitive: plane, size: [2, 2]}
    mesh: {vertices: [[0,0,0], [1,0,0], [1,1,0], [0,1,0]], faces: [[0, 1, 2, 3]]}
    mesh: {file: models/teapot.obj}           # relative to the scene file's folder

The plain functions ``box``, ``sphere``, ``cylinder``, ``plane``, ``polygons``,
``subdivide`` and ``vertex_normals`` build the same meshes from Python.
"""

from __future__ import annotations

from dataclasses import dataclass, field as _field
from pathlib import Path as _Path

import numpy as _np

from ecs_anim import memory as _memory
from ecs_anim.files import file_problem as _file_problem
from ecs_anim.registries import Registry as _Registry
from ecs_anim.schema import INVALID as _INVALID
from ecs_anim.schema import child_node
from ecs_anim.schema import AnyValue as _AnyValue
from ecs_anim.schema import Array as _Array
from ecs_anim.schema import Enum as _Enum
from ecs_anim.schema import Either as _Either
from ecs_anim.schema import Float as _Float
from ecs_anim.schema import Int as _Int
from ecs_anim.schema import Record as _Record
from ecs_anim.schema import Str as _Str
from ecs_anim.schema import Vec as _Vec

MAX_VERTICES = 20_000_000
"""Most vertices a mesh may have after subdivision (about 0.5 GB of positions and normals)."""

MAX_SUBDIVIDE = 6

MAX_COORDINATE = 1e18
"""Largest |coordinate| of a mesh in metres: float32 holds up to 3.4e38, and normals take products
of two coordinates, so anything beyond about 1e19 turns into infinity."""


@dataclass(slots=True)
class Primitive:
    """One ``primitive:`` of ``mesh:`` (and of a particle ``geometry:``): an entry of PRIMITIVES.

    build  : ``build(**values) -> (vertices (V, 3), normals (V, 3) or None, triangles (T, 3),
             quads (Q, 4))``, float64 metres and int64 indices, counter-clockwise = front
    fields : its keys besides ``primitive`` and ``subdivide``: name -> schema with a default
    counts : ``counts(**values) -> (vertices, edges, triangles, quads)`` of the unsubdivided
             mesh, so a too-large one is refused before it is built (None: build it to count)
    """

    build: object
    fields: dict = _field(default_factory=dict)
    counts: object = None
    doc: str = ""


PRIMITIVES = _Registry("mesh primitives", Primitive, "mesh primitive")
"""The shapes ``mesh: {primitive: name}`` takes: ``app.register(PRIMITIVES, "torus", Primitive(build,
fields, counts))``; the core plugin registers BUILT_IN_PRIMITIVES (systems/core/plugin.py)."""



@dataclass(slots=True)
class Mesh:
    """Triangle mesh in the entity's local space, ready to upload.

    vertices  : (V, 3) float32, metres, entity local space
    normals   : (V, 3) float32, unit length
    triangles : (F, 3) uint32, vertex indices, counter-clockwise seen from the front
    edges     : (E, 2) uint32, unique edges of the polygons (quad diagonals excluded), lo < hi
    colors    : (V, 3) float32 linear RGB or None: per-vertex colours, drawn instead of the
                Material's colour (a glTF file's base colour and texture)
    uvs       : (V, 2) float32 or None: texture coordinates as the file gave them
    """

    vertices: _np.ndarray
    normals: _np.ndarray
    triangles: _np.ndarray
    edges: _np.ndarray
    colors: _np.ndarray | None = None
    uvs: _np.ndarray | None = None

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Mesh | None":
        levels, kind = value["subdivide"], value["primitive"]
        if kind is not None:
            primitive = ctx.app.registry(PRIMITIVES)[kind]
            args = {k: value[k] for k in primitive.fields}
            if primitive.counts is not None:  # refuse before building
                count = _predict_vertices(*primitive.counts(**args), levels)
            else:
                vertices, normals, tris, quads = primitive.build(**args)
                count = subdivided_vertex_count(len(vertices), tris, quads, levels)
        elif value["file"] is not None:
            loaded = _load_file(ctx.scene_dir / value["file"]) if value["file"].strip() else "the file path is empty"
            if isinstance(loaded, str):
                ctx.error(loaded, child_node(ctx.node, "file"), key=f"{ctx.key}.file")
                return None
            (vertices, tris), quads, normals = loaded, _NO_QUADS, None
            count = subdivided_vertex_count(len(vertices), tris, quads, levels)
        else:
            vertices, normals = value["vertices"], value["normals"]
            tris, quads = _split_faces(value["faces"])
            count = subdivided_vertex_count(len(vertices), tris, quads, levels)
        if count > MAX_VERTICES:
            ctx.error(f"the mesh would have {count:,} vertices after subdivide: {levels}; at most {MAX_VERTICES:,} "
                      f"are allowed (use fewer levels or a coarser mesh)", child_node(ctx.node, "subdivide"),
                      key=f"{ctx.key}.subdivide")
            return None
        if not _memory.reserve(ctx, count * _memory.BYTES_PER_VERTEX, f"a mesh of {count:,} vertices",
                               render=count * _memory.RENDER_BYTES_PER_VERTEX):
            return None
        if kind is not None and primitive.counts is not None:
            vertices, normals, tris, quads = primitive.build(**args)
        vertices = _np.asarray(vertices, dtype=_np.float64)
        largest = float(_np.abs(vertices).max(initial=0.0))
        if largest > MAX_COORDINATE:
            ctx.error(f"the mesh reaches {largest:.3g} m from its origin; at most {MAX_COORDINATE:.0e} m is allowed "
                      f"(vertices are 32-bit floats)")
            return None
        return _subdivide(vertices, normals, tris, quads, levels)


def box(size=(1.0, 1.0, 1.0)) -> Mesh:
    """Box centred at the origin: 6 quads, 24 vertices, flat outward normals."""
    return _subdivide(*box_polygons(size), 0)


def plane(size=(1.0, 1.0)) -> Mesh:
    """Rectangle ``size = [x, z]`` in the xz plane, centred, facing +y."""
    return _subdivide(*plane_polygons(size), 0)


def sphere(radius: float = 0.5, segments: int = 32, rings: int = 16) -> Mesh:
    """UV sphere centred at the origin with smooth (radial) normals.

    ``segments`` around y, ``rings`` from pole to pole; one vertex per pole, no seam, so
    the mesh is closed by index: 2 + (rings - 1) * segments vertices.
    """
    return _subdivide(*sphere_polygons(radius, segments, rings), 0)


def cylinder(radius: float = 0.5, height: float = 1.0, segments: int = 32) -> Mesh:
    """Capped cylinder along y, centred; smooth side normals, flat caps (triangle fans)."""
    return _subdivide(*cylinder_polygons(radius, height, segments), 0)


def polygons(vertices, faces, normals=None) -> Mesh:
    """Mesh of triangles and quads (quads split in two); normals computed when not given."""
    return subdivide(vertices, faces, 0, normals)


def subdivide(vertices, faces, levels: int, normals=None) -> Mesh:
    """``levels`` of midpoint subdivision of triangles and quads (a list of 3- or 4-index faces).

    A triangle becomes 4 triangles (edge midpoints); a quad becomes 4 quads (edge midpoints
    and the face centre). A midpoint is shared by the faces on its edge, so no cracks.
    Given ``normals`` are interpolated and renormalised; otherwise area-weighted vertex
    normals are computed from the result.
    """
    if not 0 <= levels <= MAX_SUBDIVIDE:
        raise ValueError(f"subdivision levels must be 0..{MAX_SUBDIVIDE}, got {levels}")
    tris, quads = _split_faces(faces)
    vertices = _np.asarray(vertices, dtype=_np.float64).reshape(-1, 3)
    _check_indices(len(vertices), tris, quads)
    if normals is not None:
        normals = _np.asarray(normals, dtype=_np.float64).reshape(-1, 3)
        if len(normals) != len(vertices):
            raise ValueError(f"got {len(normals)} normals for {len(vertices)} vertices")
    return _subdivide(vertices, normals, tris, quads, levels)


def vertex_normals(vertices, triangles) -> _np.ndarray:
    """Area-weighted unit vertex normals (V, 3) float32; +y for a vertex on no non-degenerate triangle."""
    v = _np.asarray(vertices, dtype=_np.float64)
    t = _np.asarray(triangles, dtype=_np.int64).reshape(-1, 3)
    face = _np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])  # length = twice the area
    out = _np.zeros_like(v)
    for corner in range(3):
        for axis in range(3):
            out[:, axis] += _np.bincount(t[:, corner], weights=face[:, axis], minlength=len(v))
    return _unit(out).astype(_np.float32)


def subdivided_vertex_count(vertices: int, tris, quads, levels: int) -> int:
    """How many vertices ``levels`` of subdivision would make (without doing it)."""
    t, q = len(tris), len(quads)
    e = len(_unique_edges(tris, quads)[0]) if levels else 0
    return _predict_vertices(vertices, e, t, q, levels)


def _predict_vertices(v: int, e: int, t: int, q: int, levels: int) -> int:
    for _ in range(levels):
        v, e, t, q = v + e + q, 2 * e + 3 * t + 4 * q, 4 * t, 4 * q
    return v


# --- building blocks ------------------------------------------------------------------


_NO_TRIS = _np.zeros((0, 3), dtype=_np.int64)
_NO_QUADS = _np.zeros((0, 4), dtype=_np.int64)


def _split_faces(faces):
    """(T, 3) and (Q, 4) int64 arrays from a list of 3/4-index faces or a 2-D array."""
    if isinstance(faces, _np.ndarray) and faces.ndim == 2:
        width = faces.shape[1]
        if width not in (3, 4):
            raise ValueError(f"faces must have 3 or 4 indices, got {width}")
        faces = faces.astype(_np.int64)
        return (faces, _NO_QUADS) if width == 3 else (_NO_TRIS, faces)
    for i, f in enumerate(faces):
        if len(f) not in (3, 4):
            raise ValueError(f"face {i} has {len(f)} indices; a face has 3 (triangle) or 4 (quad)")
    tris = [f for f in faces if len(f) == 3]
    quads = [f for f in faces if len(f) == 4]
    return (_np.array(tris, dtype=_np.int64).reshape(-1, 3), _np.array(quads, dtype=_np.int64).reshape(-1, 4))


def _check_indices(count: int, tris, quads) -> None:
    for name, faces in (("triangle", tris), ("quad", quads)):
        out_of_range = (faces < 0) | (faces >= count)
        if out_of_range.any():
            i = int(_np.flatnonzero(out_of_range.any(axis=1))[0])
            raise ValueError(f"{name} {i} uses vertex index {faces[i][out_of_range[i]][0]}, "
                             f"but there are {count} vertices (valid: 0..{count - 1})")


def _unit(n: _np.ndarray) -> _np.ndarray:
    length = _np.linalg.norm(n, axis=1, keepdims=True)
    out = n / _np.where(length > 1e-20, length, 1.0)
    out[length[:, 0] <= 1e-20] = (0.0, 1.0, 0.0)
    return out


def _unique_edges(tris, quads):
    """Unique undirected edges (E, 2) (lo < hi) and, per directed polygon edge, its index."""
    directed = _np.concatenate([
        _np.stack([tris, _np.roll(tris, -1, axis=1)], axis=2).reshape(-1, 2),
        _np.stack([quads, _np.roll(quads, -1, axis=1)], axis=2).reshape(-1, 2),
    ])
    lo, hi = _np.minimum(directed[:, 0], directed[:, 1]), _np.maximum(directed[:, 0], directed[:, 1])
    stride = int(hi.max()) + 1 if len(hi) else 1
    keys, inverse = _np.unique(lo * stride + hi, return_inverse=True)
    return _np.stack([keys // stride, keys % stride], axis=1), inverse.reshape(-1)


def _split_edges(edges, base, tm, qm, centre):
    """Edges after one level, built directly (each a new pair, so no np.unique needed).

    Every midpoint id is above every old id and every centre above every midpoint, which
    keeps each built pair ordered lo < hi.
    """
    mid = base + _np.arange(len(edges))
    inner = _np.concatenate([tm[:, [0, 1]], tm[:, [1, 2]], tm[:, [2, 0]]])
    return _np.concatenate([
        _np.stack([edges[:, 0], mid], 1), _np.stack([edges[:, 1], mid], 1),  # halves of old edges
        _np.sort(inner, axis=1),                                               # inside triangles
        _np.stack([qm.reshape(-1), _np.repeat(centre, 4)], 1),                # midpoints to centre
    ])


def _subdivide(vertices, normals, tris, quads, levels: int) -> Mesh:
    v = vertices
    n = None if normals is None else _np.asarray(normals, dtype=_np.float64)
    edges = None
    for _ in range(levels):
        edges, inverse = _unique_edges(tris, quads)
        base, e_count = len(v), len(edges)
        mid = base + inverse  # vertex id of each directed edge's midpoint, polygon order
        tm = mid[: 3 * len(tris)].reshape(-1, 3)      # midpoints of (a,b), (b,c), (c,a)
        qm = mid[3 * len(tris):].reshape(-1, 4)       # midpoints of (a,b), (b,c), (c,d), (d,a)
        centre = (base + e_count + _np.arange(len(quads)))
        v = _np.concatenate([v, (v[edges[:, 0]] + v[edges[:, 1]]) * 0.5, v[quads].mean(axis=1)])
        if n is not None:
            n = _np.concatenate([n, (n[edges[:, 0]] + n[edges[:, 1]]) * 0.5, n[quads].mean(axis=1)])
        a, b, c = tris.T
        ab, bc, ca = tm.T
        tris = _np.stack([
            _np.stack([a, ab, ca], 1), _np.stack([ab, b, bc], 1),
            _np.stack([ca, bc, c], 1), _np.stack([ab, bc, ca], 1),
        ], axis=1).reshape(-1, 3)
        a, b, c, d = quads.T
        ab, bc, cd, da = qm.T
        quads = _np.stack([
            _np.stack([a, ab, centre, da], 1), _np.stack([ab, b, bc, centre], 1),
            _np.stack([centre, bc, c, cd], 1), _np.stack([da, centre, cd, d], 1),
        ], axis=1).reshape(-1, 4)
        edges = _split_edges(edges, base, tm, qm, centre)
    triangles = _np.concatenate([tris, quads[:, [0, 1, 2, 0, 2, 3]].reshape(-1, 3)])
    if n is None:
        normals32 = vertex_normals(v, triangles)
    else:
        length = _np.linalg.norm(n, axis=1)
        normals32 = _unit(n).astype(_np.float32)
        degenerate = length < 1e-12  # opposite normals averaged away: use the surface's
        if degenerate.any():
            normals32[degenerate] = vertex_normals(v, triangles)[degenerate]
    if edges is None:
        edges = _unique_edges(tris, quads)[0]
    return Mesh(
        vertices=_np.ascontiguousarray(v, dtype=_np.float32),
        normals=_np.ascontiguousarray(normals32, dtype=_np.float32),
        triangles=_np.ascontiguousarray(triangles, dtype=_np.uint32),
        edges=_np.ascontiguousarray(edges, dtype=_np.uint32),
    )


def box_polygons(size):
    half = _np.asarray(size, dtype=_np.float64) * 0.5
    vertices, normals = [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            normal = _np.zeros(3)
            normal[axis] = sign
            u = _np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            w = _np.cross(normal, u)  # u x w = normal, so a -> a+u -> a+u+w is counter-clockwise
            for du, dw in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                vertices.append((normal + du * u + dw * w) * half)
                normals.append(normal)
    quads = _np.arange(24, dtype=_np.int64).reshape(6, 4)
    return _np.array(vertices), _np.array(normals), _NO_TRIS, quads


def plane_polygons(size):
    x, z = _np.asarray(size, dtype=_np.float64) * 0.5
    vertices = _np.array([[-x, 0, z], [x, 0, z], [x, 0, -z], [-x, 0, -z]])
    normals = _np.tile([0.0, 1.0, 0.0], (4, 1))
    return vertices, normals, _NO_TRIS, _np.array([[0, 1, 2, 3]], dtype=_np.int64)


def sphere_polygons(radius, segments, rings):
    theta = _np.linspace(0.0, _np.pi, rings + 1)[1:-1]                    # polar angle from +y
    phi = _np.arange(segments) * (2.0 * _np.pi / segments)               # azimuth about y
    st, ct = _np.sin(theta)[:, None], _np.cos(theta)[:, None]
    ring = _np.stack([st * _np.sin(phi), _np.broadcast_to(ct, (len(theta), segments)), st * _np.cos(phi)], axis=2)
    normals = _np.concatenate([[[0.0, 1.0, 0.0]], ring.reshape(-1, 3), [[0.0, -1.0, 0.0]]])
    top, bottom = 0, len(normals) - 1
    j = _np.arange(segments)
    jn = (j + 1) % segments
    row = lambda r, col: 1 + r * segments + col  # noqa: E731 - index of ring r, column col
    zeros = _np.zeros(segments, dtype=_np.int64)
    tris = _np.concatenate([
        _np.stack([zeros + top, row(0, j), row(0, jn)], axis=1),
        _np.stack([zeros + bottom, row(rings - 2, jn), row(rings - 2, j)], axis=1),
    ])
    r = _np.arange(rings - 2)[:, None]
    quads = _np.stack([row(r, j), row(r + 1, j), row(r + 1, jn), row(r, jn)], axis=2).reshape(-1, 4)
    return normals * radius, normals, tris, quads


def cylinder_polygons(radius, height, segments):
    phi = _np.arange(segments) * (2.0 * _np.pi / segments)
    around = _np.stack([_np.sin(phi), _np.zeros(segments), _np.cos(phi)], axis=1)
    h = height * 0.5
    up = _np.array([0.0, 1.0, 0.0])
    side_top, side_bottom = around * radius + up * h, around * radius - up * h
    vertices = [side_top, side_bottom, [up * h], side_top, [-up * h], side_bottom]
    normals = [around, around, [up], _np.tile(up, (segments, 1)), [-up], _np.tile(-up, (segments, 1))]
    j = _np.arange(segments)
    jn = (j + 1) % segments
    s = segments
    quads = _np.stack([j, s + j, s + jn, jn], axis=1)  # side, outward
    top_centre, bottom_centre = 2 * s, 3 * s + 1
    zeros = _np.zeros(s, dtype=_np.int64)
    tris = _np.concatenate([
        _np.stack([zeros + top_centre, top_centre + 1 + j, top_centre + 1 + jn], axis=1),
        _np.stack([zeros + bottom_centre, bottom_centre + 1 + jn, bottom_centre + 1 + j], axis=1),
    ])
    return _np.concatenate(vertices), _np.concatenate(normals), tris, quads


BUILT_IN_PRIMITIVES = {
    "box": (box_polygons, {"size": _Vec(3, default=(1.0, 1.0, 1.0), positive=True,
                                        doc="full extents [x, y, z] in metres, centred at the origin")},
            lambda size: (24, 24, 0, 6)),
    "sphere": (sphere_polygons, {
        "radius": _Float(default=0.5, positive=True, doc="metres"),
        "segments": _Int(default=32, min=3, max=4096, doc="divisions around the y axis"),
        "rings": _Int(default=16, min=2, max=4096, doc="divisions from pole to pole"),
    }, lambda radius, segments, rings: (2 + (rings - 1) * segments, segments * (2 * rings - 1), 2 * segments,
                                         (rings - 2) * segments)),
    "cylinder": (cylinder_polygons, {
        "radius": _Float(default=0.5, positive=True, doc="metres"),
        "height": _Float(default=1.0, positive=True, doc="metres along y, centred"),
        "segments": _Int(default=32, min=3, max=4096, doc="divisions around the y axis"),
    }, lambda radius, height, segments: (4 * segments + 2, 7 * segments, 2 * segments, segments)),
    "plane": (plane_polygons, {"size": _Vec(2, default=(1.0, 1.0), positive=True,
                                            doc="full extents [x, z] in metres, centred at the origin")},
              lambda size: (4, 4, 0, 1)),
}
"""The built-in primitives, each a Primitive's (build, fields, counts);
counts is (vertices, edges, triangles, quads), so a too-large one is refused unbuilt. Every
default primitive fits the unit cube."""


def _load_file(path: _Path):
    """(vertices, triangles) of a mesh file, or a message saying why it can't be read."""
    problem = _file_problem(path, "mesh")
    if problem:
        return problem
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        return f"cannot read mesh file {path}: unsupported extension {suffix or '(none)'!r}; expected {', '.join(MESH_SUFFIXES)}"
    if suffix in (".obj", ".gltf") or suffix == ".ply" and path.read_bytes()[:200].find(b"format ascii") >= 0:
        data = path.read_bytes()
        try:
            data.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = data.count(b"\n", 0, exc.start) + 1
            return (f"cannot read mesh file {path}: line {line} is not UTF-8 text (byte 0x{data[exc.start]:02x}); "
                    f"{'an ASCII PLY' if suffix == '.ply' else 'an ' + suffix[1:].upper()} file is plain text")
        if suffix == ".gltf":
            import json as _json

            try:
                _json.loads(data)
            except ValueError as exc:
                return f"cannot read mesh file {path}:{getattr(exc, 'lineno', 1)}: not valid glTF JSON ({getattr(exc, 'msg', exc)})"
    try:
        import trimesh as _trimesh

        loaded = _trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # noqa: BLE001 - any reader failure is the user's file
        return f"cannot read mesh file {path}: it is not a valid {suffix[1:].upper()} file ({type(exc).__name__}: {exc})"
    faces = getattr(loaded, "faces", None)
    if faces is None or len(faces) == 0:
        return f"mesh file {path} has no triangles (expected an OBJ, PLY, glTF or GLB mesh)"
    vertices = _np.asarray(loaded.vertices, dtype=_np.float64)
    if not _np.isfinite(vertices).all():
        bad = int(_np.argwhere(~_np.isfinite(vertices).all(axis=1))[0, 0])
        return f"mesh file {path}: vertex {bad + 1} has a coordinate that is not finite ({vertices[bad].tolist()})"
    return vertices, _np.asarray(faces, dtype=_np.int64)


MESH_SUFFIXES = (".obj", ".ply", ".gltf", ".glb")
"""Mesh file formats read through trimesh."""


# --- YAML -----------------------------------------------------------------------------




def _takers_doc(entries) -> str:
    """One key's description from the primitives that take it: ``sphere, cylinder: metres
    (default 0.5)``; primitives with the same description and default share one part."""
    parts: dict[str, list[str]] = {}
    for name, schema in entries:
        default = schema.default
        shown = f"[{', '.join(f'{x:g}' for x in default)}]" if isinstance(default, tuple) else f"{default:g}"
        parts.setdefault(f"{schema.doc} (default {shown})", []).append(name)
    return "; ".join(f"{', '.join(names)}: {text}" for text, names in parts.items())


class MeshSchema(_Record):
    """The ``mesh:`` (and particle ``geometry:``) schema of one App: exactly one of
    ``primitive`` (one of the app's registered primitives, PRIMITIVES, with
    its own keys), ``vertices`` + ``faces`` or ``file``; all take ``subdivide``."""

    def __init__(self, app):
        self.primitives = app.registry(PRIMITIVES)
        super().__init__(FIELDS, validate=self._validate, one_of=("primitive", "vertices", "file"),
                         doc="the entity's geometry, in its local space (metres): exactly one of a primitive, "
                             "inline vertices + faces, or a file, plus subdivide")

    @property
    def fields(self) -> dict:
        """``primitive``, the primitives' keys (each checked in ``_validate`` by the schema of
        the primitive given: box and plane both take ``size``, of 3 and 2 numbers), FIELDS."""
        fields = {"primitive": _Enum(tuple(self.primitives), default=None, doc="which primitive shape (plugins add "
                                     "more); each built-in one fits in the unit cube centred at the origin")}
        takers: dict[str, list] = {}
        for name, primitive in self.primitives.items():
            for key, schema in primitive.fields.items():
                takers.setdefault(key, []).append((name, schema))
        for key, entries in takers.items():
            schemas = [schema for _, schema in entries]
            same = len({repr(schema.json_type()) for schema in schemas}) == 1
            like = schemas[0] if same else _Either(*schemas)
            fields[key] = _AnyValue(default=None, like=like, doc=_takers_doc(entries))
        return {**fields, **self._fields}

    @fields.setter
    def fields(self, value: dict) -> None:
        self._fields = value

    def _validate(self, value: dict, nodes: dict, node, where):
        forms = [k for k in ("primitive", "vertices", "file") if k in nodes]
        if "faces" in nodes and "vertices" not in forms:
            forms.append("vertices")
        if len(forms) != 1:
            got = " and ".join(forms) if forms else "none of them"
            return where.fail(node, f"a mesh needs exactly one of primitive, vertices + faces or file; got {got}")
        form = forms[0]
        primitive = self.primitives.get(value["primitive"]) if form == "primitive" else None
        allowed = {"primitive": ("primitive",) + tuple(primitive.fields if primitive else ()),
                   "vertices": ("vertices", "normals", "faces"), "file": ("file",)}[form] + ("subdivide",)
        ok = True
        for key in nodes:
            if key not in allowed:
                what = f"primitive {value['primitive']}" if form == "primitive" else f"a {form} mesh"
                takes = ", ".join(k for k in allowed if k not in ("primitive",))
                where.child(key).fail(nodes[key], f"does not apply to {what}; it takes {takes}")
                ok = False
        if not ok:
            return _INVALID
        if form == "primitive":
            for key, schema in primitive.fields.items():
                value[key] = schema.check(nodes[key], where.child(key)) if key in nodes else schema.default
                ok &= value[key] is not _INVALID
            return value if ok else _INVALID
        if form == "file":
            return value
        return _validate_inline(value, nodes, node, where)


def _validate_inline(value, nodes, node, where):
    if "faces" not in nodes or "vertices" not in nodes:
        missing = "faces" if "faces" not in nodes else "vertices"
        return where.child(missing).fail(node, f"an inline mesh needs both vertices and faces; {missing} is missing")
    vertices, faces, normals = value["vertices"], value["faces"], value["normals"]
    count = len(vertices)
    for i, face in enumerate(faces):
        bad = [k for k in face if not 0 <= k < count]
        if bad:
            return where.child("faces").child(i).fail(
                nodes["faces"].value[i],
                f"face {i} uses vertex index {bad[0]}, but there are {count} vertices (valid: 0..{count - 1})")
    if normals is not None:
        if len(normals) != count:
            return where.child("normals").fail(nodes["normals"], f"got {len(normals)} normals for {count} vertices; give one normal per vertex")
        length = _np.linalg.norm(normals, axis=1)
        zero = _np.flatnonzero(length < 1e-12)
        if len(zero):
            i = int(zero[0])
            return where.child("normals").child(i).fail(nodes["normals"].value[i], f"normal {i} has zero length; normals must point somewhere")
    return value


FIELDS = {
    "vertices": _Array(3, default=None, min_rows=1, doc="inline: positions in metres"),
    "normals": _Array(3, default=None, doc="inline: one per vertex, non-zero, normalised on load (default: "
                      "computed, area-weighted)"),
    "faces": _Array((3, 4), default=None, integer=True, min_rows=1,
                    doc="inline: rows of 3 or 4 vertex indices (they may mix), counter-clockwise seen from the "
                        "front; quads are split into 2 triangles"),
    "file": _Str(default=None, doc="file: an .obj, .ply, .gltf or .glb path, relative to the scene file's folder "
                 "(other extensions are refused); coordinates beyond 1e18 m and NaN vertices are errors"),
    "subdivide": _Int(default=0, min=0, max=MAX_SUBDIVIDE, doc="any form: levels of midpoint subdivision"),
}
"""The keys of ``mesh:`` besides ``primitive`` and the primitives' own."""
