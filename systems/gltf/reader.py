"""glTF 2.0 assets: read a .gltf or .glb file into plain arrays, and play its samplers.

``read_gltf(path)`` gives an ``Asset``: nodes (TRS, matrices decomposed), meshes (positions,
the file's normals, UVs, vertex colours from the base colour factor, texture and COLOR_0,
JOINTS_n/WEIGHTS_n), skins (joints, inverse bind matrices) and animations (samplers with
their keyframes). The JSON is read by attribute (missing members read None) and the
accessors are decoded here with numpy (strides, normalised integers, sparse substitution);
pygltflib's dataclass decoder was 100x slower (0.4 s for a 60-joint character).

Every problem raises ``GltfError`` whose message starts with the file's name and says what is
wrong where (``hero.glb: accessor 7: reads bytes 0..960 of buffer view 2, which has 480``).

``sample(times, values, interpolation, t, rotation)`` evaluates stacked samplers exactly as
the glTF 2.0 specification's Appendix C says: STEP holds, LINEAR lerps (slerps unit
quaternions, the shortest way), CUBICSPLINE is the Hermite spline of the in-tangents, values
and out-tangents (quaternions normalised after); before the first key the first value holds,
after the last the last.
"""

from __future__ import annotations

import base64 as _base64
import json as _json
from dataclasses import dataclass, field
from pathlib import Path as _Path

import numpy as np

from ecs_anim import math3d as _math3d

COMPONENT_TYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
"""glTF componentType -> numpy dtype."""

TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}

NORMALISED_DIVISORS = {np.int8: 127.0, np.uint8: 255.0, np.int16: 32767.0, np.uint16: 65535.0}
"""A normalised integer c reads as max(c / divisor, -1) (glTF 2.0, 3.11)."""

SUPPORTED_EXTENSIONS = ("KHR_materials_emissive_strength", "KHR_materials_unlit", "KHR_texture_transform",
                        "KHR_mesh_quantization")
"""Required extensions read anyway: they change nothing we read (quantised attributes are
normalised integers, which the accessor reader decodes), or only shading we do not do."""

MAX_COORDINATE = 1e18
"""Largest |number| read in a node's transform (as meshes: products of two stay finite)."""

INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
PATHS = {"translation": 3, "rotation": 4, "scale": 3}
"""Animated node properties and their value sizes (morph ``weights`` are refused)."""


class GltfError(ValueError):
    """A glTF file that cannot be read; the message starts with the file's name."""


@dataclass(slots=True)
class Node:
    """One glTF node.

    translation : (3,) float64, file units, in the parent's space
    rotation    : (4,) float64, unit quaternion x, y, z, w
    scale       : (3,) float64
    """

    name: str
    parent: int = -1
    children: list[int] = field(default_factory=list)
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    mesh: int | None = None
    skin: int | None = None


@dataclass(slots=True)
class Primitive:
    """One triangle primitive, its vertices unwelded where the file gave no normals (flat normals).

    positions : (V, 3) float32, file units, mesh space
    normals   : (V, 3) float32, unit
    uvs       : (V, 2) float32 or None, TEXCOORD_0
    colors    : (V, 3) float32, linear RGB: base colour factor x texture at the UV x COLOR_0
    triangles : (T, 3) uint32, counter-clockwise
    joints    : (V, 4n) int64, skin joint indices of JOINTS_0.. (n sets), or None
    weights   : (V, 4n) float32, their weights
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray | None
    colors: np.ndarray
    triangles: np.ndarray
    joints: np.ndarray | None = None
    weights: np.ndarray | None = None


@dataclass(slots=True)
class Skin:
    """joints: node indices; inverse_bind: (J, 4, 4) float64, mesh space -> each joint's space."""

    joints: list[int]
    inverse_bind: np.ndarray
    name: str = ""


@dataclass(slots=True)
class Sampler:
    """Keyframes of one animated property.

    times  : (K,) float64, seconds, strictly increasing
    values : (K, D) float64, or (K, 3, D) for CUBICSPLINE (in-tangent, value, out-tangent)
    """

    times: np.ndarray
    values: np.ndarray
    interpolation: str
    input: int  #: accessor index of ``times``; samplers sharing it are evaluated together


@dataclass(slots=True)
class Animation:
    """channels: (node index, path, Sampler); duration: the last key time, seconds."""

    name: str
    channels: list[tuple[int, str, Sampler]]

    @property
    def duration(self) -> float:
        return max((float(s.times[-1]) for _, _, s in self.channels), default=0.0)


@dataclass(slots=True)
class Asset:
    """A read glTF file: nodes, the default scene's roots, meshes (lists of primitives), skins,
    animations, and notes on what was left out (points and lines primitives)."""

    path: _Path
    nodes: list[Node]
    roots: list[int]
    meshes: list[list[Primitive]]
    skins: list[Skin]
    animations: list[Animation]
    notes: list[str] = field(default_factory=list)


def read_gltf(path, label: str | None = None) -> Asset:
    """Read a .gltf or .glb file (raises GltfError naming the file, as ``label`` when given (the
    path as the scene wrote it), and what is wrong)."""
    from ecs_anim.files import file_problem

    path = _Path(path)
    problem = file_problem(path, "glTF")
    if problem:
        raise GltfError(problem)
    try:
        return _Reader(path, label or path.name).asset()
    except (TypeError, AttributeError, KeyError, IndexError, ValueError) as exc:
        if isinstance(exc, GltfError):
            raise
        # a member of the wrong JSON type (a number where a list belongs, ...)
        raise GltfError(f"{label or path.name}: not a valid glTF document ({type(exc).__name__}: {exc})") from None


# ---- the reader -----------------------------------------------------------------------------
class _Node(dict):
    """A JSON object read by attribute, a missing member reading None (``node.mesh``)."""

    __slots__ = ()

    def __getattr__(self, name):
        return self.get(name)


def _attributes(value):
    """The JSON tree with every object as a _Node."""
    if isinstance(value, dict):
        return _Node((k, _attributes(v)) for k, v in value.items())
    if isinstance(value, list):
        return [_attributes(v) for v in value]
    return value


def _glb_chunks(data: bytes, label: str) -> tuple[bytes, bytes | None]:
    """The JSON chunk and the binary chunk (or None) of a GLB file (glTF 2.0, 4.4)."""
    import struct

    if len(data) < 20:
        raise GltfError(f"{label}: a GLB file of {len(data)} bytes is shorter than its header")
    _, version, length = struct.unpack_from("<4sII", data)
    if version != 2:
        raise GltfError(f"{label}: GLB version {version}; only glTF 2.0 (version 2) is read")
    if length > len(data):
        raise GltfError(f"{label}: the GLB header says {length} bytes but the file has {len(data)}")
    chunks, at = [], 12
    while at + 8 <= length:
        size, kind = struct.unpack_from("<I4s", data, at)
        if at + 8 + size > length:
            raise GltfError(f"{label}: GLB chunk {len(chunks)} runs past the end of the file")
        chunks.append((kind, data[at + 8:at + 8 + size]))
        at += 8 + size
    if not chunks or chunks[0][0] != b"JSON":
        raise GltfError(f"{label}: a GLB file must start with a JSON chunk")
    binary = next((c for k, c in chunks[1:] if k == b"BIN\0"), None)
    return chunks[0][1], binary


class _Reader:
    def __init__(self, path: _Path, label: str):
        self.path, self.label = path, label
        data = path.read_bytes()
        blob = None
        if data[:4] == b"glTF":
            data, blob = _glb_chunks(data, self.label)
        try:
            text = data.decode("utf-8-sig")
            document = _json.loads(text)
        except UnicodeDecodeError:
            raise self.error("neither a GLB file nor UTF-8 JSON text") from None
        except ValueError as exc:
            raise self.error(f"{exc.lineno}:{exc.colno}: not valid JSON ({exc.msg})") from None
        if not isinstance(document, dict):
            raise self.error("the JSON document is not an object")
        document = _attributes(document)
        self.doc, self.blob = document, blob
        self.buffers: dict[int, bytes] = {}
        self.accessors: dict[int, np.ndarray] = {}
        version = str((document.asset or {}).get("version", "") or "")
        if not version.startswith("2."):
            raise self.error(f"asset.version is {version or 'missing'}; only glTF 2.0 is read")
        unsupported = [e for e in (document.extensionsRequired or []) if e not in SUPPORTED_EXTENSIONS]
        if unsupported:
            raise self.error(f"needs extension{'s' if len(unsupported) > 1 else ''} {', '.join(unsupported)}, "
                             f"which ecs-anim does not read (supported: {', '.join(SUPPORTED_EXTENSIONS)})")

    def error(self, message: str) -> GltfError:
        return GltfError(f"{self.label}: {message}")

    def item(self, kind: str, index, what: str):
        items = getattr(self.doc, kind) or []
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
            raise self.error(f"{what} refers to {kind[:-1]} {index!r}, but the file has {len(items)} "
                             f"{kind} (valid: 0..{len(items) - 1})" if items else
                             f"{what} refers to {kind[:-1]} {index!r}, but the file has no {kind}")
        return items[index]

    # buffers and accessors
    def buffer(self, index: int) -> bytes:
        if index not in self.buffers:
            buffer = self.item("buffers", index, f"a buffer view")
            uri = buffer.uri
            if uri is None:
                if index != 0 or self.blob is None:
                    raise self.error(f"buffer {index} has no uri and is not a GLB's binary chunk")
                data = self.blob
            elif uri.startswith("data:"):
                try:
                    data = _base64.b64decode(uri.split(",", 1)[1], validate=True)
                except (ValueError, IndexError):
                    raise self.error(f"buffer {index}: its data: uri is not base64") from None
            else:
                from urllib.parse import unquote

                file = self.path.parent / unquote(uri)
                if not file.is_file():
                    raise self.error(f"buffer {index}: file {uri!r} not found (looked for {file})")
                data = file.read_bytes()
            if buffer.byteLength is None or len(data) < buffer.byteLength:
                raise self.error(f"buffer {index} should have {buffer.byteLength} bytes but has {len(data)}")
            self.buffers[index] = data
        return self.buffers[index]

    def view_bytes(self, index: int, what: str) -> tuple[bytes, int, int, int | None]:
        """(buffer, start, length, stride) of buffer view ``index``, range-checked."""
        view = self.item("bufferViews", index, what)
        data = self.buffer(view.buffer)
        start, length = view.byteOffset or 0, view.byteLength or 0
        if start + length > len(data):
            raise self.error(f"buffer view {index}: bytes {start}..{start + length} are out of range of "
                             f"buffer {view.buffer}, which has {len(data)}")
        return data, start, length, view.byteStride

    def accessor(self, index: int, what: str = "an attribute") -> np.ndarray:
        """Accessor ``index`` as a (count, n) array: float64 for floats and normalised integers,
        int64 for other integers (cached: samplers sharing an input share its array)."""
        if index in self.accessors:
            return self.accessors[index]
        a = self.item("accessors", index, what)
        if a.componentType not in COMPONENT_TYPES or a.type not in TYPE_SIZES:
            raise self.error(f"accessor {index}: unknown componentType {a.componentType} or type {a.type!r}")
        dtype, n = np.dtype(COMPONENT_TYPES[a.componentType]), TYPE_SIZES[a.type]
        count = a.count or 0
        if a.bufferView is None:
            out = np.zeros((count, n), dtype)
        else:
            data, start, length, stride = self.view_bytes(a.bufferView, f"accessor {index}")
            stride = stride or n * dtype.itemsize
            offset = a.byteOffset or 0
            end = offset + stride * (count - 1) + n * dtype.itemsize if count else offset
            if end > length:
                raise self.error(f"accessor {index}: reads bytes {offset}..{end} of buffer view {a.bufferView}, "
                                 f"which has {length}")
            if (start + offset) % dtype.itemsize:
                raise self.error(f"accessor {index}: starts at byte {start + offset}, not a multiple of its "
                                 f"component size {dtype.itemsize}")
            out = np.ndarray((count, n), dtype, data, start + offset, (stride, dtype.itemsize)).copy()
        if a.sparse is not None and a.sparse.count:
            out = self._sparse(index, a, out)
        if dtype.kind == "f":
            out = out.astype(np.float64)
        elif a.normalized:
            out = np.maximum(out / NORMALISED_DIVISORS[COMPONENT_TYPES[a.componentType]], -1.0)
        else:
            out = out.astype(np.int64)
        if out.dtype.kind == "f" and not np.isfinite(out).all():
            raise self.error(f"accessor {index}: has values that are not finite (NaN or infinity)")
        self.accessors[index] = out
        return out

    def _sparse(self, index, a, out):
        sparse = a.sparse
        kind = np.dtype(COMPONENT_TYPES.get(sparse.indices.componentType, np.uint32))
        data, start, length, _ = self.view_bytes(sparse.indices.bufferView, f"accessor {index}'s sparse indices")
        at = start + (sparse.indices.byteOffset or 0)
        if at + sparse.count * kind.itemsize > start + length:
            raise self.error(f"accessor {index}: its sparse indices run past buffer view {sparse.indices.bufferView}")
        rows = np.frombuffer(data, kind, sparse.count, at).astype(np.int64)
        if rows.size and (rows.min() < 0 or rows.max() >= len(out)):
            raise self.error(f"accessor {index}: a sparse index is out of range 0..{len(out) - 1}")
        data, start, length, _ = self.view_bytes(sparse.values.bufferView, f"accessor {index}'s sparse values")
        at = start + (sparse.values.byteOffset or 0)
        if at + out[:1].nbytes * sparse.count > start + length:
            raise self.error(f"accessor {index}: its sparse values run past buffer view {sparse.values.bufferView}")
        out = out.copy()
        out[rows] = np.frombuffer(data, out.dtype, sparse.count * out.shape[1], at).reshape(-1, out.shape[1])
        return out

    # the document
    def asset(self) -> Asset:
        doc = self.doc
        nodes = [self.node(i, n) for i, n in enumerate(doc.nodes or [])]
        for i, node in enumerate(doc.nodes or []):
            for c in node.children or []:
                self.item("nodes", c, f"node {i}'s children")
                if nodes[c].parent >= 0:
                    raise self.error(f"node {c} has two parents (nodes {nodes[c].parent} and {i})")
                nodes[c].parent = i
                nodes[i].children.append(c)
        if doc.scenes:
            scene = self.item("scenes", doc.scene if doc.scene is not None else 0, "the default scene")
            roots = list(scene.nodes or [])
            for r in roots:
                self.item("nodes", r, "the scene")
        else:
            roots = [i for i, n in enumerate(nodes) if n.parent < 0]
        self._check_acyclic(nodes, roots)
        notes: list[str] = []
        meshes = [self.mesh(i, m, notes) for i, m in enumerate(doc.meshes or [])]
        skins = [self.skin(i, s) for i, s in enumerate(doc.skins or [])]
        for i, node in enumerate(nodes):
            if node.skin is not None and node.mesh is None:
                raise self.error(f"node {i} has a skin but no mesh")
            if node.skin is not None and any(p.joints is None for p in meshes[node.mesh]):
                raise self.error(f"node {i} has skin {node.skin} but mesh {node.mesh} has no JOINTS_0/WEIGHTS_0")
            if node.skin is not None:
                joints = len(skins[node.skin].joints)
                for p in meshes[node.mesh]:
                    if p.joints.size and p.joints.max() >= joints:
                        raise self.error(f"mesh {node.mesh}: a JOINTS_0 index is {p.joints.max()}, but skin "
                                         f"{node.skin} has {joints} joints")
        animations = [self.animation(i, a) for i, a in enumerate(doc.animations or [])]
        return Asset(self.path, nodes, roots, meshes, skins, animations, notes)

    def _check_acyclic(self, nodes, roots):
        seen, stack = set(), list(roots)
        while stack:
            i = stack.pop()
            if i in seen:
                raise self.error(f"node {i} is reached twice from the scene (a cycle or a shared child)")
            seen.add(i)
            stack.extend(nodes[i].children)

    def node(self, i: int, n) -> Node:
        if not isinstance(n, dict):
            raise self.error(f"node {i} is not a JSON object")
        if n.name is not None and not isinstance(n.name, str):
            raise self.error(f"node {i}: name must be a string, got {n.name!r}")
        node = Node(name=n.name or "", mesh=n.mesh, skin=n.skin)
        if n.mesh is not None:
            self.item("meshes", n.mesh, f"node {i}")
        if n.skin is not None:
            self.item("skins", n.skin, f"node {i}")
        if n.matrix is not None and list(n.matrix) != [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]:
            m = np.array(n.matrix, dtype=np.float64)
            if m.shape != (16,):
                raise self.error(f"node {i}: matrix must have 16 numbers, got {m.size}")
            if not np.isfinite(m).all() or np.abs(m).max() > MAX_COORDINATE:
                raise self.error(f"node {i}: matrix has a number that is not finite or beyond {MAX_COORDINATE:g}")
            node.translation, node.rotation, node.scale = decompose(m.reshape(4, 4).T)  # column-major
        else:
            for name, size in (("translation", 3), ("rotation", 4), ("scale", 3)):
                value = getattr(n, name)
                if value is not None:
                    value = np.array(value, dtype=np.float64)
                    if value.shape != (size,) or not np.isfinite(value).all() or np.abs(value).max() > MAX_COORDINATE:
                        raise self.error(f"node {i}: {name} must be {size} finite numbers, got {list(value)}")
                    setattr(node, name, value)
            length = np.linalg.norm(node.rotation)
            if abs(length - 1.0) > 1e-3:
                raise self.error(f"node {i}: rotation {node.rotation.tolist()} is not a unit quaternion")
            node.rotation = node.rotation / length
        return node

    def mesh(self, index: int, mesh, notes: list[str]) -> list[Primitive]:
        out = []
        for k, p in enumerate(mesh.primitives or []):
            where = f"mesh {index} primitive {k}"
            if p.targets:
                raise self.error(f"{where} has {len(p.targets)} morph targets, which ecs-anim does not play; "
                                 f"remove them (in Blender: delete the shape keys) or export without them")
            mode = 4 if p.mode is None else p.mode
            if mode not in (4, 5, 6):
                notes.append(f"{self.label}: {where} draws {['points', 'lines', 'a line loop', 'a line strip'][mode] if mode < 4 else 'mode ' + str(mode)}, "
                             f"which is not drawn")
                continue
            out.append(self.primitive(where, p, mode))
        return out

    def primitive(self, where: str, p, mode: int) -> Primitive:
        attributes = p.attributes or {}
        if attributes.get("POSITION") is None:
            raise self.error(f"{where} has no POSITION attribute")
        positions = self.accessor(attributes["POSITION"], f"{where}'s POSITION")
        if positions.shape[1] != 3 or positions.dtype.kind != "f":
            raise self.error(f"{where}: POSITION (accessor {attributes['POSITION']}) must be float VEC3")
        if positions.size and np.abs(positions).max() > MAX_COORDINATE:
            raise self.error(f"{where}: POSITION has a coordinate beyond {MAX_COORDINATE:g}")
        count = len(positions)

        def attribute(name, width):
            i = attributes.get(name)
            if i is None:
                return None
            value = self.accessor(i, f"{where}'s {name}")
            if len(value) != count or value.shape[1] < width:
                raise self.error(f"{where}: {name} (accessor {i}) has {len(value)} items of {value.shape[1]}, "
                                 f"expected {count} of {width} (one per POSITION)")
            return value

        if p.indices is not None:
            indices = self.accessor(p.indices, f"{where}'s indices").reshape(-1)
            if indices.dtype.kind == "f" or indices.size and (indices.min() < 0 or indices.max() >= count):
                raise self.error(f"{where}: an index (accessor {p.indices}) is outside 0..{count - 1}")
        else:
            indices = np.arange(count)
        triangles = _triangles(indices, mode)
        normals = attribute("NORMAL", 3)
        uvs = attribute("TEXCOORD_0", 2)
        colors = self.base_colors(where, p.material, uvs, count)
        vertex_colors = attribute("COLOR_0", 3)
        if vertex_colors is not None:
            colors = colors * vertex_colors[:, :3]
        joints, weights = [], []
        for n in range(4):
            j, w = attribute(f"JOINTS_{n}", 4), attribute(f"WEIGHTS_{n}", 4)
            if (j is None) != (w is None):
                raise self.error(f"{where} has {'JOINTS' if w is None else 'WEIGHTS'}_{n} without its "
                                 f"{'WEIGHTS' if w is None else 'JOINTS'}_{n}")
            if j is None:
                break
            joints.append(j.astype(np.int64))
            weights.append(w.astype(np.float32))
        joints = np.concatenate(joints, axis=1) if joints else None
        weights = np.concatenate(weights, axis=1) if weights else None
        if normals is None:  # the specification asks for flat normals: one vertex per corner
            corners = triangles.reshape(-1)
            positions, colors = positions[corners], colors[corners]
            uvs = uvs[corners] if uvs is not None else None
            joints = joints[corners] if joints is not None else None
            weights = weights[corners] if weights is not None else None
            face = np.cross(positions[1::3] - positions[0::3], positions[2::3] - positions[0::3])
            normals = np.repeat(face, 3, axis=0)
            triangles = np.arange(len(corners)).reshape(-1, 3)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(length > 1e-20, normals / np.where(length > 1e-20, length, 1.0), [0.0, 1.0, 0.0])
        return Primitive(positions.astype(np.float32), normals.astype(np.float32),
                         None if uvs is None else uvs.astype(np.float32), colors.astype(np.float32),
                         triangles.astype(np.uint32), joints, weights)

    def base_colors(self, where: str, material_index, uvs, count: int) -> np.ndarray:
        """(V, 3) linear RGB: the material's base colour factor times its texture at each UV."""
        if material_index is None:
            return np.ones((count, 3))
        material = self.item("materials", material_index, where)
        pbr = material.pbrMetallicRoughness
        factor = np.array((pbr.baseColorFactor if pbr and pbr.baseColorFactor else [1, 1, 1, 1])[:3], np.float64)
        colors = np.broadcast_to(factor, (count, 3)).copy()
        texture = pbr.baseColorTexture if pbr else None
        if texture is not None and uvs is not None and (texture.texCoord or 0) == 0:
            colors *= sample_texture(self.image(texture.index, f"material {material_index}"), uvs)
        return colors

    def image(self, texture_index: int, what: str) -> np.ndarray:
        """(H, W, 3) float64 linear RGB of a texture's image."""
        import io

        from PIL import Image

        texture = self.item("textures", texture_index, f"{what}'s baseColorTexture")
        if texture.source is None:
            raise self.error(f"texture {texture_index} has no image source")
        image = self.item("images", texture.source, f"texture {texture_index}")
        if image.bufferView is not None:
            data, start, length, _ = self.view_bytes(image.bufferView, f"image {texture.source}")
            raw = data[start:start + length]
        elif image.uri and image.uri.startswith("data:"):
            raw = _base64.b64decode(image.uri.split(",", 1)[1])
        elif image.uri:
            from urllib.parse import unquote

            file = self.path.parent / unquote(image.uri)
            if not file.is_file():
                raise self.error(f"image {texture.source}: file {image.uri!r} not found (looked for {file})")
            raw = file.read_bytes()
        else:
            raise self.error(f"image {texture.source} has neither a uri nor a bufferView")
        try:
            pixels = np.asarray(Image.open(io.BytesIO(raw)).convert("RGB"), dtype=np.float64) / 255.0
        except Exception as exc:  # noqa: BLE001 - any decoder failure is the user's image
            raise self.error(f"image {texture.source} cannot be decoded ({exc})") from None
        return srgb_to_linear(pixels)

    def skin(self, index: int, s) -> Skin:
        joints = list(s.joints or [])
        if not joints:
            raise self.error(f"skin {index} has no joints")
        for j in joints:
            self.item("nodes", j, f"skin {index}'s joints")
        if s.inverseBindMatrices is None:
            inverse_bind = np.broadcast_to(np.eye(4), (len(joints), 4, 4)).copy()
        else:
            m = self.accessor(s.inverseBindMatrices, f"skin {index}'s inverseBindMatrices")
            if m.shape != (len(joints), 16):
                raise self.error(f"skin {index}: inverseBindMatrices (accessor {s.inverseBindMatrices}) has "
                                 f"{m.shape[0]} items of {m.shape[1]}, expected {len(joints)} MAT4")
            inverse_bind = m.reshape(-1, 4, 4).transpose(0, 2, 1).copy()  # column-major
            singular = np.abs(np.linalg.det(inverse_bind[:, :3, :3])) < 1e-12
            if singular.any():
                raise self.error(f"skin {index}: inverse bind matrix {int(np.argmax(singular))} (accessor "
                                 f"{s.inverseBindMatrices}) is singular; a joint's bind pose must be invertible")
        return Skin(joints, inverse_bind, s.name or "")

    def animation(self, index: int, a) -> Animation:
        name = a.name or f"animation_{index}"
        samplers = {}
        channels = []
        for c, channel in enumerate(a.channels or []):
            where = f"animation {index} ({name!r}) channel {c}"
            target = channel.target
            if target is None or target.node is None:
                continue  # a channel without a node targets an extension's object: nothing to play
            self.item("nodes", target.node, where)
            if target.path == "weights":
                raise self.error(f"{where} animates morph target weights, which ecs-anim does not play")
            if target.path not in PATHS:
                raise self.error(f"{where}: unknown target path {target.path!r}; expected one of {', '.join(PATHS)}")
            key = channel.sampler
            if key not in samplers:
                samplers[key] = self.sampler(index, a, key, target.path, where)
            channels.append((target.node, target.path, samplers[key]))
        return Animation(name, channels)

    def sampler(self, index, a, key, path, where) -> Sampler:
        samplers = a.samplers or []
        if not isinstance(key, int) or not 0 <= key < len(samplers):
            raise self.error(f"{where} refers to sampler {key!r}, but animation {index} has {len(samplers)}")
        s = samplers[key]
        interpolation = s.interpolation or "LINEAR"
        if interpolation not in INTERPOLATIONS:
            raise self.error(f"animation {index} sampler {key}: unknown interpolation {interpolation!r}; "
                             f"expected one of {', '.join(INTERPOLATIONS)}")
        times = self.accessor(s.input, f"animation {index} sampler {key}'s input")
        if times.shape[1] != 1 or times.dtype.kind != "f" or not len(times):
            raise self.error(f"animation {index} sampler {key}: input (accessor {s.input}) must be float SCALAR keys")
        times = times[:, 0]
        if np.any(np.diff(times) <= 0):
            k = int(np.argmax(np.diff(times) <= 0))
            raise self.error(f"animation {index} sampler {key}: input (accessor {s.input}) times must increase, "
                             f"but key {k + 1} ({times[k + 1]:g} s) is not after key {k} ({times[k]:g} s)")
        values = self.accessor(s.output, f"animation {index} sampler {key}'s output")
        size, per_key = PATHS[path], (3 if interpolation == "CUBICSPLINE" else 1)
        if values.shape != (len(times) * per_key, size) or values.dtype.kind != "f":
            raise self.error(f"animation {index} sampler {key}: output (accessor {s.output}) has {values.shape[0]} "
                             f"items of {values.shape[1]}; {interpolation} {path} with {len(times)} keys needs "
                             f"{len(times) * per_key} of {size}")
        if path == "rotation" and per_key == 1:  # unit by the spec; exporters round them (SimpleSkin's are
            length = np.linalg.norm(values, axis=1, keepdims=True)  # 0.05% long): read as the rotations meant
            if np.any(length < 1e-6):
                raise self.error(f"animation {index} sampler {key}: output (accessor {s.output}) has a zero quaternion")
            values = values / length
        if per_key == 3:
            values = values.reshape(len(times), 3, size)
        return Sampler(times, values, interpolation, s.input)


def _triangles(indices: np.ndarray, mode: int) -> np.ndarray:
    """(T, 3) triangles of TRIANGLES (4), TRIANGLE_STRIP (5) or TRIANGLE_FAN (6) indices."""
    if mode == 4:
        return indices[: len(indices) // 3 * 3].reshape(-1, 3)
    k = np.arange(max(len(indices) - 2, 0))
    if mode == 5:  # every other strip triangle flips to keep the winding
        odd = k % 2 == 1
        return np.stack([indices[k + odd], indices[k + 1 - odd], indices[k + 2]], axis=1)
    return np.stack([np.full_like(k, indices[0]), indices[k + 1], indices[k + 2]], axis=1)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear (the sRGB transfer function)."""
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def sample_texture(image: np.ndarray, uvs: np.ndarray) -> np.ndarray:
    """(V, 3) bilinear samples of ``image`` (H, W, 3) at ``uvs`` (V, 2), repeating outside [0, 1]
    (glTF's default wrap); v = 0 is the image's top row, as glTF says."""
    h, w = image.shape[:2]
    x = np.asarray(uvs[:, 0], np.float64) * w - 0.5
    y = np.asarray(uvs[:, 1], np.float64) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    pick = lambda yy, xx: image[yy % h, xx % w]  # noqa: E731
    top = pick(y0, x0) * (1 - fx) + pick(y0, x0 + 1) * fx
    bottom = pick(y0 + 1, x0) * (1 - fx) + pick(y0 + 1, x0 + 1) * fx
    return top * (1 - fy) + bottom * fy


# ---- transforms -----------------------------------------------------------------------------
def matrix_quaternion(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) x, y, z, w of rotation matrices (..., 3, 3) (Shepperd's method:
    the largest of the four candidates, so no division by a small number), w >= 0."""
    r = np.asarray(r, dtype=np.float64)
    trace = r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2]
    candidates = np.stack([
        np.stack([1 + 2 * r[..., 0, 0] - trace, r[..., 0, 1] + r[..., 1, 0], r[..., 0, 2] + r[..., 2, 0],
                  r[..., 2, 1] - r[..., 1, 2]], -1),
        np.stack([r[..., 0, 1] + r[..., 1, 0], 1 + 2 * r[..., 1, 1] - trace, r[..., 1, 2] + r[..., 2, 1],
                  r[..., 0, 2] - r[..., 2, 0]], -1),
        np.stack([r[..., 0, 2] + r[..., 2, 0], r[..., 1, 2] + r[..., 2, 1], 1 + 2 * r[..., 2, 2] - trace,
                  r[..., 1, 0] - r[..., 0, 1]], -1),
        np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1],
                  1 + trace], -1),
    ], -2)
    diagonal = np.stack([r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]], -1)
    best = np.where(trace > diagonal.max(axis=-1), 3, np.argmax(diagonal, axis=-1))
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0, -q, q)


def decompose(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(translation, unit quaternion x y z w, scale) of an affine matrix (4, 4) without shear
    (glTF requires node matrices to be TRS); a mirror puts a negative scale on x."""
    translation = m[:3, 3].copy()
    scale = np.linalg.norm(m[:3, :3], axis=0)
    if np.linalg.det(m[:3, :3]) < 0:
        scale[0] = -scale[0]
    rotation = m[:3, :3] / np.where(scale == 0, 1.0, scale)
    return translation, matrix_quaternion(rotation), scale


# ---- samplers -------------------------------------------------------------------------------
def sample(times: np.ndarray, values: np.ndarray, interpolation: str, t: float, rotation: bool = False) -> np.ndarray:
    """Values (N, D) at time ``t`` of N samplers sharing ``times`` (K,), values (N, K, D) or
    (N, K, 3, D) for CUBICSPLINE; ``rotation``: unit quaternions (slerp; normalised after a cubic)."""
    cubic = interpolation == "CUBICSPLINE"
    if cubic and rotation:  # a key's value too: normalised, as between keys
        key = lambda k: values[:, k, 1] / np.linalg.norm(values[:, k, 1], axis=1, keepdims=True)  # noqa: E731
    else:
        key = (lambda k: values[:, k, 1]) if cubic else (lambda k: values[:, k])
    if t <= times[0] or len(times) == 1:
        return key(0).copy()
    if t >= times[-1]:
        return key(len(times) - 1).copy()
    k = int(np.searchsorted(times, t, side="right")) - 1
    if interpolation == "STEP":
        return key(k).copy()
    dt = times[k + 1] - times[k]
    s = (t - times[k]) / dt
    if cubic:
        s2, s3 = s * s, s * s * s
        out = ((2 * s3 - 3 * s2 + 1) * values[:, k, 1] + dt * (s3 - 2 * s2 + s) * values[:, k, 2]
               + (-2 * s3 + 3 * s2) * values[:, k + 1, 1] + dt * (s3 - s2) * values[:, k + 1, 0])
        return out / np.linalg.norm(out, axis=1, keepdims=True) if rotation else out
    a, b = values[:, k], values[:, k + 1]
    if not rotation:
        return a + s * (b - a)
    return _math3d.slerp(a, b, s)  # the shorter way, as the specification's Appendix C
