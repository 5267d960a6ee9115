"""glTF 2.0 export: a loaded scene's hierarchy, meshes, materials, skins and animation as one
.glb or .gltf file (``ecs-anim export scene.yaml -o out.glb``; docs/cli.md).

What each thing becomes (docs/rendering.md has the user's view):

- every entity is a node (its name, its Transform at time 0 as TRS, the hierarchy kept);
- a Mesh is a mesh of one primitive (POSITION, NORMAL, indices; COLOR_0 for vertex colours)
  with a material whose base colour is the Material's colour;
- a Skin is that mesh's JOINTS_0/WEIGHTS_0 (the 4 largest weights of each vertex, renormalised)
  and a glTF skin whose inverse bind matrices are its bind pose (the pose at time 0, the BVH rest,
  or the glTF file's own), one per joint across all skins (``shared_binds``: Blender keeps one
  rest pose per bone), the vertices written in the space those read;
- keyframed translations and scales (Variation Bezier splines that are continuous, with constant
  extrapolation) are exact CUBICSPLINE channels: a Bezier segment p0..p3 over [t_k, t_k+1] is
  the Hermite segment with value p0, out-tangent 3 (p1 - p0) / dt and, at the next key, value p3
  and in-tangent 3 (p3 - p2) / dt;
- glTF-imported animation is written back as it was read (the same samplers);
- keyframed Euler rotations (which no glTF sampler reproduces; BVH-driven bones too) and splines
  with a jump are sampled at their own keys and on a 1/fps grid, straight from the splines:
  LINEAR channels (rotations as unit quaternions, slerped by readers), exact at each sample;
- every channel also gets a key at each frame i / fps inside its keys, an exact split of its
  segments (``on_frames``), so that Blender (which drops CUBICSPLINE tangents and lerps quaternion
  components) reads every frame as written;
- anything else that moves (a plugin's motion) is sampled at each frame's own time;
- particles are not exported.
"""

from __future__ import annotations

import os as _os
import tempfile as _tempfile
from dataclasses import dataclass, field
from pathlib import Path as _Path

import numpy as np

from ecs_anim import math3d as _math3d

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
FLOAT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5123, 5125


@dataclass(slots=True)
class ExportReport:
    """What was written: counts, and which channels are exact and which were sampled."""

    nodes: int = 0
    meshes: int = 0
    skins: int = 0
    exact: int = 0
    sampled: int = 0
    frames: int = 0
    skipped: list[str] = field(default_factory=list)


class _Buffer:
    """One binary buffer of aligned views, and the accessors on it."""

    def __init__(self, doc):
        self.doc, self.data = doc, bytearray()

    def accessor(self, array, kind: str, component=FLOAT, target=None, bounds=False) -> int:
        import pygltflib

        dtype = {FLOAT: "<f4", UNSIGNED_SHORT: "<u2", UNSIGNED_INT: "<u4", 5121: "u1"}[component]
        array = np.ascontiguousarray(array, dtype=dtype)
        self.data += b"\0" * (-len(self.data) % 4)
        view = pygltflib.BufferView(buffer=0, byteOffset=len(self.data), byteLength=array.nbytes, target=target)
        self.doc.bufferViews.append(view)
        self.data += array.tobytes()
        count = len(array) if kind != "MAT4" else len(array)
        accessor = pygltflib.Accessor(bufferView=len(self.doc.bufferViews) - 1, componentType=component,
                                      count=count, type=kind)
        if bounds:
            flat = array.reshape(count, -1).astype(np.float64)
            accessor.min, accessor.max = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        self.doc.accessors.append(accessor)
        return len(self.doc.accessors) - 1


def export_gltf(app, path, fps: float = 30.0, end: float | None = None) -> ExportReport:
    """Write ``app``'s scene to ``path`` (.glb or .gltf, one self-contained file, written to a
    temporary file beside it and renamed, so an interrupted export leaves nothing half-written).
    Animation covers [0, end]: ``end`` defaults to the scene's duration, else the last key of
    any animation. Leaves ``app`` at time ``end``."""
    import pygltflib

    from ecs_anim.components.bone import Bone
    from ecs_anim.components.gltf import NodeAnimation
    from ecs_anim.components.material import Material
    from ecs_anim.components.mesh import Mesh
    from ecs_anim.components.skin import Skin
    from ecs_anim.components.transform import Transform
    from ecs_anim.components.variation import KeyframeBezierSpline, Variation

    path = _Path(path)
    report = ExportReport()
    app.restart()
    entities = sorted(app.name_of, key=lambda e: app.try_component(e, Transform).depth)
    index = {e: i for i, e in enumerate(entities)}
    doc = pygltflib.GLTF2(asset=pygltflib.Asset(version="2.0", generator="ecs-anim"), scene=0,
                          scenes=[pygltflib.Scene(nodes=[])], nodes=[], meshes=[], materials=[], skins=[],
                          accessors=[], bufferViews=[], animations=[])
    buffer = _Buffer(doc)
    binds, spaces = shared_binds(app, [(e, skin) for e in entities if (skin := app.try_component(e, Skin)) is not None
                                       and skin.bones and skin.weights is not None], report)
    for e in entities:
        t = app.try_component(e, Transform)
        rotation = t.orientation if t.orientation is not None else _quaternions(t.rotation)
        node = pygltflib.Node(name=app.name_of[e], translation=t.translation.tolist(),
                              rotation=np.asarray(rotation, dtype=np.float64).tolist(), scale=t.scale.tolist(),
                              children=[index[c] for c in t.children if c in index])
        doc.nodes.append(node)
        if t.parent is None or t.parent not in index:
            doc.scenes[0].nodes.append(index[e])
    report.nodes = len(entities)

    for e in entities:
        mesh = app.try_component(e, Mesh)
        if mesh is None or not len(mesh.triangles):
            continue
        material = app.try_component(e, Material)
        color = material.color if material is not None else np.array([0.8, 0.8, 0.8])
        shininess = material.shininess if material is not None else 32.0
        skin = app.try_component(e, Skin)
        positions, normals = mesh.vertices, mesh.normals
        if skin is not None and skin.bones:
            positions, normals = skin.rest_positions, skin.rest_normals
            if e in spaces:  # into the space the shared inverse binds read (docs/rendering.md, glTF export)
                space = spaces[e]
                positions = positions @ space[:3, :3].T + space[:3, 3]
                normals = normals @ np.linalg.inv(space[:3, :3])
                normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-30)
        attributes = pygltflib.Attributes(
            POSITION=buffer.accessor(positions, "VEC3", target=ARRAY_BUFFER, bounds=True),
            NORMAL=buffer.accessor(normals, "VEC3", target=ARRAY_BUFFER))
        if mesh.colors is not None:
            attributes.COLOR_0 = buffer.accessor(mesh.colors, "VEC3", target=ARRAY_BUFFER)
            color = np.ones(3)
        if mesh.uvs is not None:
            attributes.TEXCOORD_0 = buffer.accessor(mesh.uvs, "VEC2", target=ARRAY_BUFFER)
        if skin is not None and skin.bones and skin.weights is not None:
            joints, weights = top_four(skin.weights)
            attributes.JOINTS_0 = buffer.accessor(joints, "VEC4", UNSIGNED_SHORT, target=ARRAY_BUFFER)
            attributes.WEIGHTS_0 = buffer.accessor(weights, "VEC4", target=ARRAY_BUFFER)
            doc.skins.append(pygltflib.Skin(
                joints=[index[b] for b in skin.bones],
                inverseBindMatrices=buffer.accessor(_skin_binds(app, skin, e, binds, spaces).transpose(0, 2, 1)
                                                    .reshape(-1, 16), "MAT4")))
            doc.nodes[index[e]].skin = len(doc.skins) - 1
            if skin.method != "linear":  # glTF has only linear blend skinning
                report.skipped.append(f"skin {app.name_of[e]!r} is {skin.method.replace('_', '-')} skinned: glTF "
                                      "skins blend linearly, so a viewer shows its weights with linear blend")
        indices = buffer.accessor(np.asarray(mesh.triangles).reshape(-1), "SCALAR", UNSIGNED_INT,
                                  target=ELEMENT_ARRAY_BUFFER)
        doc.materials.append(pygltflib.Material(
            name=app.name_of[e], pbrMetallicRoughness=pygltflib.PbrMetallicRoughness(
                baseColorFactor=[*np.clip(color, 0.0, 1.0).tolist(), 1.0], metallicFactor=0.0,
                roughnessFactor=float(np.sqrt(2.0 / (shininess + 2.0))))))
        doc.meshes.append(pygltflib.Mesh(name=app.name_of[e], primitives=[pygltflib.Primitive(
            attributes=attributes, indices=indices, material=len(doc.materials) - 1)]))
        doc.nodes[index[e]].mesh = len(doc.meshes) - 1
    report.meshes, report.skins = len(doc.meshes), len(doc.skins)

    # animation: exact channels first, then everything else that moves, sampled
    channels: list[tuple[int, str, np.ndarray, np.ndarray, str]] = []  # node, path, times, values, interpolation
    exact: set[tuple[int, str]] = set()
    last_key = 0.0
    curves = []  # (entity, property, spline) of keyframed properties that no sampler reproduces
    for e in entities:
        variation = app.try_component(e, Variation)
        for name, spline in (variation.splines.items() if variation is not None else ()):
            last_key = max(last_key, float(spline.times[-1]))
            if name == "orientation":  # a quaternion curve: glTF's own rotation channel when it can be
                exact_form = _orientation_channel(spline)
                if exact_form is not None:
                    channels.append((index[e], "rotation", spline.times, *exact_form))
                    exact.add((e, "rotation"))
                else:
                    curves.append((e, "rotation", spline))
            elif name != "rotation" and type(spline) is KeyframeBezierSpline and _continuous(spline):
                channels.append((index[e], name, spline.times, hermite_keys(spline), "CUBICSPLINE"))
                exact.add((e, name))
            else:
                curves.append((e, name, spline))
        track = app.try_component(e, NodeAnimation)
        for name, sampler in (track.samplers.items() if track is not None else ()):
            last_key = max(last_key, float(sampler.times[-1]))
            factor = track.factor if name != "rotation" else 1.0
            channels.append((index[e], name, sampler.times, sampler.values * factor, sampler.interpolation))
            exact.add((e, name))
    skeleton_end = _skeleton_end(app, entities)
    if end is None:
        end = app.clock.duration or max(last_key, skeleton_end)
    report.exact = len(channels)
    frames = _grid(fps, end)
    channels = [(node, name, *on_frames(key_times, values, interpolation, name == "rotation", frames))
                for node, name, key_times, values, interpolation in channels]
    grids: dict[bytes, np.ndarray] = {}  # one time grid (and accessor) per distinct key times
    for e, name, spline in curves:  # evaluated where they are keyed and on the fps grid, not stepped
        if spline.times.tobytes() not in grids:
            keys = spline.times[(spline.times > 0) & (spline.times < end)]
            grids[spline.times.tobytes()] = with_frames(np.unique(np.concatenate([[0.0], keys, [end]])), frames)
        key_times = grids[spline.times.tobytes()]
        values = np.asarray(spline.evaluate(key_times), dtype=np.float64)
        if name == "rotation":
            values = _continuous_quaternions(values if values.shape[-1] == 4 else _quaternions(values))
        channels.append((index[e], name, key_times, values, "LINEAR"))
        exact.add((e, name))
        report.sampled += 1
    times, trs = _sample(app, entities, frames)
    report.frames = len(times)
    if len(times) > 1:
        for k, e in enumerate(entities):
            for name, p in (("translation", 0), ("rotation", 1), ("scale", 2)):
                if (e, name) in exact:
                    continue
                values = np.array([frame[k][p] for frame in trs])  # (F, 3), or (F, 4) for a quaternion
                if np.ptp(values, axis=0).max() <= 1e-12:
                    continue
                if name == "rotation":
                    values = _continuous_quaternions(values if values.shape[1] == 4 else _quaternions(values))
                channels.append((index[e], name, times, values, "LINEAR"))
                report.sampled += 1
    if channels:
        animation = pygltflib.Animation(name="scene", samplers=[], channels=[])
        inputs: dict[bytes, int] = {}  # one input accessor per distinct key times
        for node, name, key_times, values, interpolation in channels:
            key = np.asarray(key_times, dtype=np.float32).tobytes()
            if key not in inputs:
                inputs[key] = buffer.accessor(key_times, "SCALAR", bounds=True)
            width = values.shape[-1]
            output = buffer.accessor(values.reshape(-1, width), f"VEC{width}")
            animation.samplers.append(pygltflib.AnimationSampler(input=inputs[key], output=output,
                                                                 interpolation=interpolation))
            animation.channels.append(pygltflib.AnimationChannel(
                sampler=len(animation.samplers) - 1, target=pygltflib.AnimationChannelTarget(node=node, path=name)))
        doc.animations.append(animation)
    if any(True for _ in _particle_entities(app)):
        report.skipped.append("particles (not exported)")
    _write(doc, buffer, path)
    return report


def hermite_keys(spline) -> np.ndarray:
    """(K+1, 3, D) glTF CUBICSPLINE keys (in-tangent, value, out-tangent) of a continuous Bezier
    spline: the same curve, segment for segment; the tangents outside the keys are 0."""
    p = spline.points.reshape(spline.segments, 4, -1)
    dt = np.diff(spline.times)[:, None]
    keys = np.zeros((spline.segments + 1, 3, p.shape[2]))
    keys[:-1, 1] = p[:, 0]
    keys[-1, 1] = p[-1, 3]
    keys[:-1, 2] = 3.0 * (p[:, 1] - p[:, 0]) / dt
    keys[1:, 0] = 3.0 * (p[:, 3] - p[:, 2]) / dt
    return keys


def _orientation_channel(spline):
    """(values, interpolation) of a quaternion curve glTF plays the same, or None: all segments
    slerped keys (LINEAR: the keys), or all a continuous Bezier of the components normalised
    (CUBICSPLINE: glTF normalises after the cubic too), with constant extrapolation."""
    if spline.extrapolate != "constant":
        return None
    if spline.slerped.all():
        return np.asarray(spline.keys, dtype=np.float64), "LINEAR"
    if not spline.slerped.any() and _continuous(spline.curve):
        return hermite_keys(spline.curve), "CUBICSPLINE"
    return None


def _continuous(spline) -> bool:
    """Whether a Bezier spline is one glTF CUBICSPLINE can carry: each segment starting where the
    last one ended, the last point held after the last key and before the first."""
    p = spline.points.reshape(spline.segments, 4, -1)
    return (spline.extrapolate == "constant" and np.allclose(p[1:, 0], p[:-1, 3], rtol=0, atol=1e-12)
            and np.allclose(spline.last, p[-1, 3], rtol=0, atol=1e-12))


def top_four(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """JOINTS_0 (V, 4) uint16 and WEIGHTS_0 (V, 4) float32 of dense weights (V, B): the four largest
    of each row (ties: the lower bone), renormalised so each row sums to 1 in float32."""
    w = np.asarray(weights, dtype=np.float64)
    if w.shape[1] < 4:
        w = np.concatenate([w, np.zeros((len(w), 4 - w.shape[1]))], axis=1)
    order = np.argsort(-w, axis=1, kind="stable")[:, :4]
    kept = np.take_along_axis(w, order, axis=1)
    kept = (kept / kept.sum(axis=1, keepdims=True)).astype(np.float32)
    kept[:, 0] = np.float32(1.0) - kept[:, 1:].sum(axis=1, dtype=np.float32)  # the sum is 1 in float32
    joints = np.where(kept > 0, order, 0)
    return joints.astype(np.uint16), kept


def _inverse_binds(app, skin, entity: int) -> np.ndarray:
    """(B, 4, 4) glTF inverse bind matrices of a Skin: its explicit bind pose, or the pose it took
    (bone pose at time 0 or a BVH rest) as S_b m0_inv_b W_skin(0): mesh space to joint frame."""
    from ecs_anim.components.bone import Bone

    if skin.bind_inverse is not None:
        return np.asarray(skin.bind_inverse, dtype=np.float64)
    out = []
    for b in skin.bones:
        bone = app.try_component(b, Bone)
        m = bone.m0_inv.copy()
        m[:3] *= bone.size[:, None]  # S(size) @ m0_inv: the joint frame's inverse
        out.append(m @ skin.skin_pose)
    out = np.array(out)
    out[:, 3] = (0.0, 0.0, 0.0, 1.0)  # exactly affine (a reader checks the last row)
    return out


def shared_binds(app, skins: list, report: ExportReport) -> tuple[dict, dict]:
    """One inverse bind matrix per joint for every skin that uses it (Blender's armature keeps
    one rest pose per bone; a joint bound from two places would move one of its meshes), and per
    skin the matrix C that takes its rest vertices into the space those matrices read.

    A skin's own inverse binds I_b map its mesh space to each joint's frame; with W its entity's
    world matrix at the bind, J_b = I_b W^-1 maps the world to joint b, the same for every skin
    bound at one pose, so the shared binds are J_b and C = W (the vertices are written in world
    space at the bind). A skin whose binds disagree with those already taken (a glTF file's own,
    bound elsewhere) takes C = J_b^-1 I_b when that one matrix serves all its joints, else keeps
    its own binds (valid glTF, which Blender may show apart: said in the report).
    Returns ({joint entity: (4, 4)}, {skin entity: C (4, 4)}); a skin not in the second keeps its
    own binds and vertices."""
    binds: dict[int, np.ndarray] = {}
    spaces: dict[int, np.ndarray] = {}
    for e, skin in skins:
        own = _inverse_binds(app, skin, e)
        world, world_inverse = skin.skin_pose, skin.skin_pose_inv
        if world is None or world_inverse is None:
            continue
        candidate = own @ world_inverse
        taken = [i for i, b in enumerate(skin.bones) if b in binds]
        space = world
        if taken and not all(np.allclose(binds[skin.bones[i]], candidate[i], rtol=0, atol=1e-6) for i in taken):
            space = np.linalg.inv(binds[skin.bones[taken[0]]]) @ own[taken[0]]
            if not all(np.allclose(binds[skin.bones[i]] @ space, own[i], rtol=0, atol=1e-6) for i in taken):
                report.skipped.append(f"{app.name_of[e]}: bound to its joints otherwise than another skin (own "
                                      "inverse binds kept; a reader with one rest pose per bone may move it)")
                continue
            candidate = own @ np.linalg.inv(space)
        for i, b in enumerate(skin.bones):
            binds.setdefault(b, candidate[i])
        spaces[e] = space
    return binds, spaces


def _skin_binds(app, skin, entity: int, binds: dict, spaces: dict) -> np.ndarray:
    """(B, 4, 4) the inverse bind matrices written for a skin: the shared ones (``shared_binds``)
    or, for a skin that keeps its own, its own."""
    if entity not in spaces:
        return _inverse_binds(app, skin, entity)
    out = np.array([binds[b] for b in skin.bones])
    out[:, 3] = (0.0, 0.0, 0.0, 1.0)  # exactly affine (a reader checks the last row)
    return out


def _sample(app, entities: list[int], times: np.ndarray) -> tuple[np.ndarray, list]:
    """Every entity's local TRS at each of ``times`` (the App evaluated at each time itself):
    per time, per entity, (translation (3,), rotation (3,) degrees or its orientation (4,)
    quaternion, scale (3,))."""
    from ecs_anim.components.transform import Transform

    rows = []
    for t in times:
        app.advance_to(float(t))  # between two steps a snapshot is restored: components are fetched anew
        transforms = [app.try_component(e, Transform) for e in entities]
        rows.append([(t.translation.copy(), t.rotation.copy() if t.orientation is None else t.orientation.copy(),
                      t.scale.copy()) for t in transforms])
    return np.asarray(times, dtype=np.float64), rows


def on_frames(times: np.ndarray, values: np.ndarray, interpolation: str, rotation: bool,
              frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """The same channel with a key at every frame time between its first and last key, so that
    a reader that interpolates otherwise than glTF says reads every frame as written (Blender
    lerps quaternion components where glTF slerps, and gives CUBICSPLINE keys automatic handles,
    dropping their tangents). Exact for a glTF reader: a LINEAR segment (a slerp for rotations)
    split at a point of it, and a CUBICSPLINE (Hermite) segment split with the value and
    derivative there, are the same curve. STEP channels are kept as they are."""
    times = np.asarray(times, dtype=np.float64)
    inside = frames[(frames > times[0]) & (frames < times[-1])]
    if interpolation == "STEP" or not len(inside):
        return times, values, interpolation
    new = with_frames(times, inside)
    if interpolation == "CUBICSPLINE":
        return new, _split_hermite(times, np.asarray(values, dtype=np.float64), new), interpolation
    values = np.asarray(values, dtype=np.float64)
    k = np.clip(np.searchsorted(times, new, side="right") - 1, 0, len(times) - 2)
    s = np.clip((new - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0)[:, None]
    a, b = values[k], values[k + 1]
    if not rotation:
        return new, a + s * (b - a), interpolation
    b = np.where(np.sum(a * b, axis=1, keepdims=True) < 0, -b, b)  # the shorter way, as glTF slerps
    cos = np.clip(np.sum(a * b, axis=1, keepdims=True), -1.0, 1.0)
    angle = np.arccos(cos)
    sin = np.sin(angle)
    with np.errstate(invalid="ignore", divide="ignore"):
        wa = np.where(sin > 1e-9, np.sin((1 - s) * angle) / sin, 1 - s)
        wb = np.where(sin > 1e-9, np.sin(s * angle) / sin, s)
    q = wa * a + wb * b
    return new, _continuous_quaternions(q / np.linalg.norm(q, axis=1, keepdims=True)), interpolation


def with_frames(times: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """The sorted union of ``times`` (kept) and the ``frames`` that are not on one of them: a
    frame within 1 us of a time, or equal to it in float32 (a file's times are float32, and so
    are keys read from one), is that time, so the keys written strictly increase."""
    times, frames = np.asarray(times, dtype=np.float64), np.asarray(frames, dtype=np.float64)
    if len(times) < 2:
        return np.union1d(times, frames)
    near = np.clip(np.searchsorted(times, frames), 1, len(times) - 1)
    below, above = times[near - 1], times[near]
    single = frames.astype(np.float32)
    apart = ((np.minimum(np.abs(frames - below), np.abs(above - frames)) > 1e-6)
             & (single != below.astype(np.float32)) & (single != above.astype(np.float32)))
    return np.union1d(times, frames[apart])


def _split_hermite(times: np.ndarray, keys: np.ndarray, new: np.ndarray) -> np.ndarray:
    """(N, 3, D) CUBICSPLINE keys at ``new`` (a superset of ``times``) of the Hermite curve with
    keys (K, 3, D) (in-tangent, value, out-tangent, per second): the old keys kept, each new one
    the curve's value and derivative there (in = out: the cubic is smooth inside a segment)."""
    k = np.clip(np.searchsorted(times, new, side="right") - 1, 0, len(times) - 2)
    dt = (times[k + 1] - times[k])[:, None]
    s = np.clip((new - times[k]) / dt[:, 0], 0.0, 1.0)[:, None]
    p0, m0, p1, m1 = keys[k, 1], keys[k, 2] * dt, keys[k + 1, 1], keys[k + 1, 0] * dt
    value = (2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1 + (s**3 - s**2) * m1
    slope = ((6 * s**2 - 6 * s) * p0 + (3 * s**2 - 4 * s + 1) * m0 + (-6 * s**2 + 6 * s) * p1
             + (3 * s**2 - 2 * s) * m1) / dt
    out = np.stack([slope, value, slope], axis=1)
    old = np.searchsorted(new, times)  # the original keys, with their own (possibly broken) tangents
    out[old] = keys
    return out


def _grid(fps: float, end: float) -> np.ndarray:
    """The frame times i / fps up to ``end`` (the render command's, ``frames.frame_times``) and
    ``end`` itself (just 0 when ``end`` is 0)."""
    from ecs_anim.frames import frame_times

    times = frame_times(0.0, end, fps)
    return times if end <= times[-1] + 1e-9 else np.append(times, end)


def _skeleton_end(app, entities) -> float:
    from ecs_anim.components.bone import Skeleton

    ends = [s.duration for e in entities if (s := app.try_component(e, Skeleton)) is not None]
    return max(ends, default=0.0)


def _particle_entities(app):
    try:
        from ecs_anim.components.particles import Particles
    except ImportError:  # pragma: no cover - the particles plugin ships with the core
        return
    for e in app.name_of:
        if app.try_component(e, Particles) is not None:
            yield e


_quaternions = _math3d.quaternion_from_euler
"""Unit quaternions (..., 4) x y z w of our Rx Ry Rz Euler angles (..., 3) in degrees."""


def _continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """The same rotations with signs chosen so that consecutive keys are on one hemisphere
    (readers slerp the shorter way anyway; this keeps the file's own values smooth)."""
    q = q.copy()
    for f in range(1, len(q)):  # export time, once per key
        if np.dot(q[f], q[f - 1]) < 0:
            q[f] = -q[f]
    return q


def _write(doc, buffer: _Buffer, path: _Path) -> None:
    import base64

    import pygltflib

    buffer.data += b"\0" * (-len(buffer.data) % 4)
    if path.suffix.lower() == ".glb":
        doc.buffers = [pygltflib.Buffer(byteLength=len(buffer.data))]
        doc.set_binary_blob(bytes(buffer.data))
        blobs = b"".join(doc.save_to_bytes())
    else:
        uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(buffer.data)).decode()
        doc.buffers = [pygltflib.Buffer(byteLength=len(buffer.data), uri=uri)]
        blobs = doc.to_json().encode()
    handle, temporary = _tempfile.mkstemp(dir=path.parent or ".", prefix=f".{path.name}.", suffix=".part")
    try:
        with _os.fdopen(handle, "wb") as out:
            out.write(blobs)
        umask = _os.umask(0)
        _os.umask(umask)
        _os.chmod(temporary, 0o666 & ~umask)  # as an ordinary new file (mkstemp makes it private)
        _os.replace(temporary, path)
    except BaseException:
        _os.unlink(temporary)
        raise


def export_command(app, args) -> int:
    """``export -o out.glb|.gltf``: the scene's animation as glTF 2.0 (docs/cli.md, export to
    glTF; the registered exporter: systems/export/command.py's EXPORTERS)."""
    import sys

    from ecs_anim.frames import check_steps

    if args.end is not None:
        refused = check_steps("export", "--end", args.end, app)
        if refused:
            print(refused, file=sys.stderr)
            return 2
    report = export_gltf(app, args.output, 30.0 if args.fps is None else args.fps, args.end)
    print(f"wrote {args.output}: {report.nodes} nodes, {report.meshes} meshes, {report.skins} skins, "
          f"{report.exact} exact and {report.sampled} sampled channels over {report.frames} frames"
          + "".join(f"; {s}" for s in report.skipped))
    return 0
