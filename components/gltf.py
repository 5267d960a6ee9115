"""GltfModel: a glTF file expanded into entities while the world is built; NodeAnimation: a
node's glTF animation channels.

``gltf: {file: hero.glb, animation: Walk, scale: 1}`` on an entity creates one entity per node
of the file's default scene, named ``<entity>/<node>``, nested as in the file under the entity:
its Transform from the node's TRS (or matrix), its Mesh (the file's normals, UVs, vertex colours
from the base colour), its Skin (explicit weights from JOINTS_n/WEIGHTS_n, the inverse bind
matrices as the bind pose), a Bone for each joint, and a NodeAnimation for each node the chosen
animation moves (GltfAnimationSystem plays it).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ecs_anim.components.bone import Bone
from ecs_anim.components.material import Material
from ecs_anim.components.mesh import Mesh, _unique_edges
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import Transform
from ecs_anim.files import read_once
import yaml as _yaml

from ecs_anim.schema import AnyValue, Either, Float, Int, Null, Record, Str, did_you_mean, python_value

_OTHER_CLIP = Record({
    "file": Str(doc="the other .gltf or .glb file, relative to the scene file"),
    "name": AnyValue(default=None, doc="its animation's name (or index)"),
    "index": AnyValue(default=None, doc="its animation's index"),
})
"""``animation: {file: walk.glb, name: Walk}``, for the JSON Schema (the builder checks it)."""

GLTF_SCHEMA = Record(
    {
        "file": Str(doc="a .gltf (JSON, buffers embedded as data: URIs or beside it) or .glb file, relative to "
                    "the scene file"),
        "animation": AnyValue(default=0, like=Either(Str(), Int(), Null(), _OTHER_CLIP),
                              doc="the animation to play: by its name, its index in the file, or null for none; the "
                                  "default is the file's first animation (none when it has none). {file: walk.glb, "
                                  "name: Walk} plays another file's clip on this model: its channels drive the nodes "
                                  "of the same name (a clip moving a node this file lacks is an error)"),
        "scale": Float(default=1.0, positive=True, doc="file units to metres (glTF is in metres): scales the file's "
                       "root nodes"),
    },
    doc="a glTF 2.0 model as entities: one per node, named ENTITY/NODE, nested under this entity",
)


@dataclass(slots=True)
class NodeAnimation:
    """The animated properties of one glTF node: path ("translation", "rotation", "scale") ->
    Sampler (ecs_anim.systems.gltf.reader). ``factor`` multiplies translations and scales (the model's
    ``scale:``, on the file's root nodes only)."""

    samplers: dict = field(default_factory=dict)
    factor: float = 1.0


@dataclass(slots=True)
class GltfModel:
    """A glTF file's nodes as entities below this one.

    nodes      : list[int], entity ids of the file's nodes (file order; nodes outside the default
                 scene are not created and have -1)
    node_names : list[str], their entity names, "<entity>/<node>"
    animation  : name of the animation played, or None
    duration   : seconds, its last key time (0 without one)
    notes      : what the file holds that is not drawn (points or lines primitives)
    """

    path: str = ""
    nodes: list[int] = field(default_factory=list)
    node_names: list[str] = field(default_factory=list)
    animation: str | None = None
    duration: float = 0.0
    notes: list[str] = field(default_factory=list)

    schema = GLTF_SCHEMA

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "GltfModel":
        from ecs_anim.systems.gltf import reader as gltf_module

        if not value["file"].strip():
            raise ValueError("the file path is empty; give a .gltf or .glb file, relative to the scene file")
        path = Path(os.path.abspath(Path(ctx.scene_dir) / value["file"]))  # resolve() raises on a symlink loop
        asset = _cached_asset(ctx, path, value["file"], gltf_module)
        choice = value["animation"]
        choice = python_value(choice) if isinstance(choice, _yaml.Node) else choice
        if isinstance(choice, dict):  # another file's clip on this skeleton, matched by node names
            animation = _animation_from(choice, asset, ctx, gltf_module)
        else:
            animation = _choose_animation(asset, choice)
        model = cls(path=str(path), nodes=[-1] * len(asset.nodes), node_names=[""] * len(asset.nodes),
                    animation=animation.name if animation else None,
                    duration=animation.duration if animation else 0.0, notes=list(asset.notes))
        try:
            created = _create_nodes(model, asset, value["scale"], ctx, gltf_module)
        except (TypeError, AttributeError, IndexError, KeyError) as exc:  # a member of an odd JSON type
            raise ValueError(f"{value['file']}: not a valid glTF document ({type(exc).__name__}: {exc})") from None
        if not created:
            return model
        animated: dict[int, NodeAnimation] = {}
        for node, path_name, sampler in (animation.channels if animation else ()):
            if model.nodes[node] < 0:
                continue
            track = animated.setdefault(node, NodeAnimation(factor=value["scale"] if asset.nodes[node].parent < 0 else 1.0))
            track.samplers[path_name] = sampler
        for node, track in animated.items():
            ctx.app.insert(model.nodes[node], track)
        return model


def _animation_from(choice: dict, asset, ctx, gltf_module):
    """``animation: {file: walk.glb, name: Walk}``: that file's animation (by ``name`` or
    ``index``, default its first), its channels moved to this file's nodes of the same name."""
    unknown = set(choice) - {"file", "name", "index"}
    if unknown or not isinstance(choice.get("file"), str) or not choice["file"].strip():
        raise ValueError("animation: expected a name, an index, null, or {file: other.glb, name: Clip} "
                         f"(keys file, name, index), got {choice!r}")
    other_path = Path(os.path.abspath(Path(ctx.scene_dir) / choice["file"]))
    other = _cached_asset(ctx, other_path, choice["file"], gltf_module)
    picked = _choose_animation(other, choice.get("name", choice.get("index", 0)))
    if picked is None:
        return None
    ours = {n.name: i for i, n in enumerate(asset.nodes) if n.name}
    channels, missing = [], []
    for node, path_name, sampler in picked.channels:
        name = other.nodes[node].name
        if name in ours:
            channels.append((ours[name], path_name, sampler))
        elif name not in missing:
            missing.append(name or f"node {node}")
    if missing:
        raise ValueError(f"animation: {choice['file']}'s {picked.name!r} moves nodes {asset.path.name} does not have: "
                         f"{', '.join(repr(m) for m in missing[:5])}{' ...' if len(missing) > 5 else ''}")
    return gltf_module.Animation(picked.name, channels)


def _choose_animation(asset, choice):
    animations = asset.animations
    if choice is None:
        return None
    if isinstance(choice, bool) or not isinstance(choice, (int, str)):
        raise ValueError(f"animation: expected an animation's name or index, or null, got {choice!r}")
    if isinstance(choice, int):
        if not animations:
            if choice == 0:
                return None  # the default, on a file without animations
            raise ValueError(f"animation: {asset.path.name} has no animations")
        if not 0 <= choice < len(animations):
            raise ValueError(f"animation: {asset.path.name} has {len(animations)} animation"
                             f"{'s' if len(animations) > 1 else ''} (valid indices 0..{len(animations) - 1}), got {choice}")
        return animations[choice]
    names = [a.name for a in animations]
    if choice not in names:
        listed = ", ".join(repr(n) for n in names) if names else "none"
        raise ValueError(f"animation: {asset.path.name} has no animation {choice!r}{did_you_mean(choice, names)}; "
                         f"it has {listed}")
    return animations[names.index(choice)]


def _cached_asset(ctx, path: Path, label: str, gltf_module):
    """The file read once per scene load (restarts reuse it)."""
    return read_once(ctx, path, "glTF", lambda: gltf_module.read_gltf(path, label), label)


def _entity_names(asset, prefix: str) -> list[str]:
    """``prefix/node`` per node; unnamed nodes are ``node_<i>``, a repeated name gets ``_<i>``."""
    names, seen = [], set()
    for i, node in enumerate(asset.nodes):
        base = (node.name or f"node_{i}").replace("/", "_")
        name = base if base not in seen else f"{base}_{i}"
        seen.add(name)
        names.append(f"{prefix}/{name}")
    return names


def _create_nodes(model: GltfModel, asset, scale: float, ctx, gltf_module) -> bool:
    names = _entity_names(asset, ctx.name)
    joints = {j for skin in asset.skins for j in skin.joints}
    order, stack = [], [(r, ctx.entity) for r in reversed(asset.roots)]
    while stack:  # parents before children
        node, parent = stack.pop()
        order.append((node, parent))
        stack.extend((c, node) for c in reversed(asset.nodes[node].children))
    for node, _ in order:
        if names[node] in ctx.app.names:
            ctx.error(f"node {node} of {asset.path.name} would be named {names[node]!r}, which another entity already has")
            return False
    for node, parent in order:
        n = asset.nodes[node]
        factor = scale if n.parent < 0 else 1.0
        transform = Transform(translation=n.translation * factor, scale=n.scale * factor)
        transform.orientation = n.rotation  # the node's quaternion as it is (Transform.orientation)
        components = [transform]
        if node in joints:
            components.append(Bone(size=_bone_size(asset, node), color=np.array([0.9, 0.75, 0.2])))
        parent_entity = ctx.entity if n.parent < 0 else model.nodes[parent]
        model.nodes[node] = ctx.spawn(names[node], components, parent=parent_entity)
        model.node_names[node] = names[node]
    for node, _ in order:  # meshes and skins once every joint exists
        n = asset.nodes[node]
        if n.mesh is not None and asset.meshes[n.mesh]:
            _add_mesh(model, asset, node, ctx)
    return True


def _bone_size(asset, node: int) -> np.ndarray:
    """A joint's box for the bones view: as long as the way to its first child (or a tenth of a
    file unit at a leaf), a tenth as wide."""
    n = asset.nodes[node]
    length = float(np.linalg.norm(asset.nodes[n.children[0]].translation)) if n.children else 0.0
    length = length if length > 1e-6 else 0.1
    return np.array([0.1 * length, length, 0.1 * length])


def _add_mesh(model: GltfModel, asset, node: int, ctx) -> None:
    n = asset.nodes[node]
    primitives = asset.meshes[n.mesh]
    offsets = np.cumsum([0] + [len(p.positions) for p in primitives])
    vertices = np.concatenate([p.positions for p in primitives])
    triangles = np.concatenate([p.triangles + o for p, o in zip(primitives, offsets)]).astype(np.uint32)
    colors = np.concatenate([p.colors for p in primitives])
    uvs = np.concatenate([p.uvs for p in primitives]) if all(p.uvs is not None for p in primitives) else None
    edges = _unique_edges(triangles.astype(np.int64), np.zeros((0, 4), np.int64))[0].astype(np.uint32)
    mesh = Mesh(vertices, np.concatenate([p.normals for p in primitives]), triangles, edges,
                colors=colors, uvs=uvs)
    entity = model.nodes[node]
    ctx.app.insert(entity, mesh, Material(color=np.ones(3), shininess=32.0))
    if n.skin is None:
        return
    skin = asset.skins[n.skin]
    if any(model.nodes[j] < 0 for j in skin.joints):
        ctx.error(f"{asset.path.name}: skin {n.skin} of node {node} uses joints outside the default scene")
        return
    weights = np.zeros((len(vertices), len(skin.joints)), np.float32)
    for p, o in zip(primitives, offsets):
        rows = np.repeat(np.arange(o, o + len(p.positions)), p.joints.shape[1])
        np.add.at(weights, (rows, p.joints.reshape(-1)), p.weights.reshape(-1))
    empty = weights.sum(axis=1) <= 0
    if empty.any():
        ctx.error(f"{asset.path.name}: mesh {n.mesh}: vertex {int(np.argmax(empty))} has no positive weight "
                  f"(WEIGHTS_0 sums to 0)")
        return
    ctx.app.insert(entity, Skin(
        bones=[model.nodes[j] for j in skin.joints], bone_names=[model.node_names[j] for j in skin.joints],
        weights=weights, explicit_weights=True, bind_inverse=skin.inverse_bind.copy(),
        rest_positions=vertices, rest_normals=mesh.normals, positions=vertices.copy(), normals=mesh.normals.copy()))
