"""Skin: a mesh deformed by bones with linear blend or dual-quaternion skinning."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import yaml as _yaml

from ecs_anim.schema import INVALID, AnyValue, Array, Enum, Float, Int, List, Record, Str, did_you_mean

METHODS = ("linear", "dual_quaternion")
"""How a skin blends its bones (``skin: {method: ...}``, systems/skinning/deform.py)."""


def _check_skin(value, nodes, node, where):
    names = value["bones"]
    for i, name in enumerate(names):
        if name in names[:i]:
            return where.child("bones").child(i).fail(nodes["bones"].value[i], f"bone {name!r} is listed twice")
    if value["weights"] is not None:
        weights = Array(len(names)).check(value["weights"], where.child("weights"))
        if weights is INVALID:
            return INVALID
        if np.any(weights < 0):
            row = int(np.argwhere(weights < 0)[0, 0])
            return where.child("weights").child(row).fail(
                nodes["weights"].value[row], f"weights must not be negative, got {weights[row].tolist()}")
        sums = weights.sum(axis=1)
        if np.any(sums <= 0):
            row = int(np.argmax(sums <= 0))
            return where.child("weights").child(row).fail(
                nodes["weights"].value[row], f"a vertex needs a positive weight on some bone, got {weights[row].tolist()}")
        value["weights"] = weights
    if value["max_influences"] is not None and value["max_influences"] > len(names):
        value["max_influences"] = len(names)
    return value


SKIN_SCHEMA = Record(
    {
        "bones": List(Str(), min_items=1, doc="bone entities, in the order of the weight columns; an unknown "
                      "name, an entity without bone: or a name listed twice is an error"),
        "max_distance": Float(default=1.0, positive=True,
                              doc="metres: a bone farther than this from a vertex gets no weight (automatic weights)"),
        "weights": AnyValue(default=None, like=List(List(Float(min=0.0))),
                            doc="explicit weights: one row of B numbers per mesh vertex (after subdivide), in bones "
                                "order; each row needs a positive sum; rows are normalised (default: automatic)"),
        "max_influences": Int(default=None, min=1, doc="keep the k largest weights of each vertex (ties: the "
                              "earlier bone) and renormalise; more than B means B"),
        "method": Enum(METHODS, default="linear", doc="linear: blend the bones' matrices (linear blend skinning, "
                       "fast; a joint bent far pinches and a twist collapses); dual_quaternion: blend their rigid "
                       "motions as unit dual quaternions (Blender's Preserve Volume): a bent joint keeps its "
                       "thickness"),
    },
    validate=_check_skin,
    doc="deforms the mesh: of the same entity by linear blend (or dual-quaternion) skinning of the bones it names",
)


@dataclass(slots=True)
class Skin:
    """The skin of the entity's Mesh: which bones move it, with what weights, and where it is now.

    All positions and normals are in the skin entity's space (draw them with its
    Transform.world and the Mesh's triangles).

    bones          : list[int], bone entity ids in YAML order (the weight columns)
    bone_names     : list[str], their names
    max_distance   : metres, reach of a bone for automatic weights
    max_influences : int or None; at most this many non-zero weights per vertex
    method         : "linear" (blend the bones' matrices) or "dual_quaternion" (their rigid
                     motions, as unit dual quaternions: systems/skinning/deform.py)
    weights        : (V, B) float32, rows sum to 1; automatic unless given in YAML
    rest_positions : (V, 3) float32, metres, the mesh at time 0
    rest_normals   : (V, 3) float32, unit
    positions      : (V, 3) float32, metres, deformed; SkinningSystem
    normals        : (V, 3) float32, unit, deformed
    """

    bones: list[int] = field(default_factory=list)
    bone_names: list[str] = field(default_factory=list)
    max_distance: float = 1.0
    max_influences: int | None = None
    method: str = "linear"
    weights: np.ndarray | None = None
    rest_positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    rest_normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    explicit_weights: bool = False  #: True when weights came from the YAML
    #: what ``validate`` and ``inspect`` print as ``note:`` lines: the bones keyed away from their
    #: rest (``transform:``) at time 0, which this skin binds to (bind_note)
    notes: list[str] = field(default_factory=list)
    #: (B, 4, 4) float64 or None: an explicit bind pose, the inverse bind matrices taking skin
    #: space to each bone's joint frame (its Transform.world, not its box), as glTF's
    #: inverseBindMatrices; None binds to the bones' pose at time 0
    bind_inverse: np.ndarray | None = None
    # derived state of SkinningSystem (re-made on every rebuild of the world)
    posed: bool = False  #: pose captured and weights ready
    #: (V, k) int32, each vertex's bones with a non-zero weight (columns of weights, in order; k <= 4,
    #: a shorter row padded with its last bone), or None: some vertex has more (the dense layout below)
    influence_bones: np.ndarray | None = None
    influence_weights: np.ndarray | None = None  #: (V, k) float32, their weights (0 in the padding)
    rest_h: np.ndarray | None = None  #: dense layout: (4, V) float32, rest positions by coordinate, then ones
    rest_n: np.ndarray | None = None  #: dense layout: (3, V) float32, rest normals by coordinate
    weights_t: np.ndarray | None = None  #: dense layout: (B, V) float32, C-contiguous transpose of weights
    skin_pose: np.ndarray | None = None  #: (4, 4) skin entity world at time 0
    skin_pose_inv: np.ndarray | None = None  #: (4, 4) its inverse from the inverse factors
    bind_box_inverse: np.ndarray | None = None  #: (B, 4, 4) S(size)^-1 bind_inverse: skin space to box
    bind_box_normal: np.ndarray | None = None  #: (B, 3, 3) that matrix's normal matrix, S inv(IBM)^T

    schema = SKIN_SCHEMA

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Skin":
        skin = cls(bone_names=list(value["bones"]), max_distance=value["max_distance"],
                   max_influences=value["max_influences"], method=value["method"])
        if value["weights"] is not None:
            skin.weights = np.asarray(value["weights"], dtype=np.float32)
            skin.explicit_weights = True
        bones_node = _find_key(ctx.node, "bones")
        weights_node = _find_key(ctx.node, "weights")
        ctx.defer(lambda: _resolve(skin, ctx, bones_node, weights_node))
        return skin


def _find_key(node, key):
    if isinstance(node, _yaml.MappingNode):
        for k, v in node.value:
            if k.value == key:
                return v
    return None


def _resolve(skin: Skin, ctx, bones_node, weights_node) -> None:
    """Once every entity exists: bone names to ids, and the mesh's rest geometry."""
    from ecs_anim.components.bone import Bone, failed_skeletons

    app = ctx.app
    ok = True
    unread = failed_skeletons(ctx.problems)
    for i, name in enumerate(skin.bone_names):
        item = bones_node.value[i] if bones_node is not None else None
        entity = ctx.lookup(name)
        if entity is None and name.rpartition("/")[0] in unread:
            ok = False  # its skeleton's file already has an error of its own
        elif entity is None:
            ctx.error(f"no entity named {name!r}{did_you_mean(name, app.names)}", item, key=f"skin.bones[{i}]")
            ok = False
        elif app.try_component(entity, Bone) is None:
            if not ctx.reported("bone", entity=name):  # a broken bone: key has its own message
                ctx.error(f"entity {name!r} has no bone (give it a 'bone:' key)", item, key=f"skin.bones[{i}]")
            ok = False
        else:
            skin.bones.append(entity)
    try:
        from ecs_anim.components.mesh import Mesh
    except ImportError:  # pragma: no cover - the mesh component ships with the core
        Mesh = None
    mesh = app.try_component(ctx.entity, Mesh) if Mesh is not None else None
    if mesh is None:
        ctx.error("a skin needs a mesh on the same entity (add a 'mesh:' key)")
        ok = False
    if not ok:
        skin.bones.clear()
        return
    positions = np.ascontiguousarray(mesh.vertices, dtype=np.float32).reshape(-1, 3)
    normals = getattr(mesh, "normals", None)
    if normals is None or len(normals) != len(positions):
        normals = np.zeros_like(positions)
        normals[:, 1] = 1.0
    normals = np.ascontiguousarray(normals, dtype=np.float32).reshape(-1, 3)
    if skin.explicit_weights and len(skin.weights) != len(positions):
        ctx.error(f"weights has {len(skin.weights)} rows but the mesh has {len(positions)} vertices "
                  "(one row per vertex)", weights_node, key="skin.weights")
        skin.bones.clear()
        return
    skin.rest_positions = positions
    skin.rest_normals = normals
    skin.positions = positions.copy()
    skin.normals = normals.copy()
    if skin.bind_inverse is None:  # bound to the pose at time 0 (a glTF skin carries its own bind)
        skin.notes.extend(bind_notes(app, ctx.entity, skin))


BIND_TOLERANCE = 1e-6
"""Metres, degrees, scale factors or quaternion components: a key at time 0 further than this
from the ``transform:`` value is away from rest (bind_notes)."""


def _away_from_rest(transform, variation) -> list[tuple[str, list, list]]:
    """(property, value at time 0, rest value) of each of ``variation``'s curves whose value at
    time 0 is not the entity's ``transform:`` value (its rest)."""
    away = []
    for prop, spline in variation.splines.items():
        at_zero = np.asarray(spline.evaluate(0.0), dtype=np.float64)
        if prop == "orientation":
            rest = transform.orientation if transform.orientation is not None else np.array([0.0, 0.0, 0.0, 1.0])
            rest = np.asarray(rest, dtype=np.float64)
            if min(np.abs(at_zero - rest).max(), np.abs(at_zero + rest).max()) <= BIND_TOLERANCE:
                continue  # q and -q are one rotation
        else:
            rest = np.asarray(getattr(transform, prop), dtype=np.float64)
            if np.abs(at_zero - rest).max() <= BIND_TOLERANCE:
                continue
        away.append((prop, at_zero, rest))
    return away


def _numbers(values) -> str:
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"


def bind_notes(app, skin_entity: int, skin: Skin) -> list[str]:
    """The bind-pose trap (docs/scene-format.md, skin): a skin is bound to its bones' pose at time
    0, so a bone (or an entity between it and the skin) keyed away from its rest at t = 0 leaves
    the mesh undeformed in that pose, and the mesh then follows the bone's motion from there: a
    bone keyed from +30 to -30 degrees shows 30 degrees at the end and bends the mesh 60. One
    note per keyed entity, naming the skin, the entity, its curve at t = 0 and its rest, and the
    two fixes (key the rest at t = 0, or make the t = 0 pose the rest)."""
    from ecs_anim.components.transform import Transform
    from ecs_anim.components.variation import Variation
    from ecs_anim.components.bone import Bone

    above = set()  # the skin entity and its ancestors: keys there move skin and bones together
    entity = skin_entity
    while entity is not None and entity not in above:
        above.add(entity)
        transform = app.try_component(entity, Transform)
        entity = transform.parent if transform is not None else None
    skin_name = app.name_of.get(skin_entity, "?")
    notes, seen = [], set()
    for bone, bone_name in zip(skin.bones, skin.bone_names):
        entity = bone
        while entity is not None and entity not in above and entity not in seen:
            seen.add(entity)
            transform = app.try_component(entity, Transform)
            variation = app.try_component(entity, Variation)
            if transform is None:
                break
            away = _away_from_rest(transform, variation) if variation is not None else []
            if away:
                name = app.name_of.get(entity, "?")
                what = "bone" if app.try_component(entity, Bone) is not None else "entity"
                moved = "" if entity == bone else f" (it moves bone {bone_name!r})"
                keyed = "; ".join(f"{prop} {_numbers(value)} where its rest (transform:) is {_numbers(rest)}"
                                  for prop, value, rest in away)
                fix = ", ".join(f"{prop}: {_numbers(value)}" for prop, value, _ in away)
                notes.append(
                    f"entity {skin_name!r}: skin: {what} {name!r}{moved} is keyed at t = 0 to {keyed}; the skin "
                    f"binds to its bones' pose at t = 0, so the mesh is undeformed in that pose and moves by the "
                    f"bone's motion from it, not from its rest (a swing through the rest bends it twice as far). "
                    f"Key {name!r} at its rest at t = 0, or, if the mesh is modelled around the t = 0 pose, "
                    f"make that its rest: transform: {{{fix}}}")
            entity = transform.parent
    return notes
