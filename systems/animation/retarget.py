"""Retargeting: a clip recorded on one skeleton played on another (docs/animation.md, "Retargeting").

Bones are paired by name, through the naming conventions of common sources (NAMINGS): a name's
namespace (``mixamorig:``, ``robot/``, ``Armature|``) is dropped, then the convention's aliases
turn it into the canonical humanoid name (Hips, Spine, Chest, UpperChest, Neck, Head,
Left/RightShoulder, Arm, ForeArm, Hand, UpLeg, Leg, Foot, Toe), on both skeletons; an explicit
``map:`` (source bone -> target bone) wins over that.

For every paired target bone k (source bone m), with world rotations W (model space, at rest
and at frame f):

    W_target[f, k] = (W_source[f, m] W_source_rest[m]^-1) C_k W_target_rest[k]

where C_k is the smallest rotation taking k's rest limb direction (towards its first paired
child) onto m's: the rest-pose difference (a T-pose source on an arms-down character) is
compensated, and every limb points where the source's points at every frame. A bone without a
pair keeps its rest rotation relative to its parent. Only the root (the bone paired with the
source's root) takes a translation: the source root's path scaled by the ratio of the hip
heights (hips above the lowest paired joint, at rest), its frame-0 ground position moved onto
the target's rest position; vertical positions are kept from the source floor at y = 0, as
capture files have it. Both skeletons are y-up and face the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecs_anim.systems.animation import rotations as q_

CANONICAL = ("Hips", "Spine", "Chest", "UpperChest", "Neck", "Head", "LeftShoulder", "LeftArm", "LeftForeArm",
             "LeftHand", "RightShoulder", "RightArm", "RightForeArm", "RightHand", "LeftUpLeg", "LeftLeg", "LeftFoot",
             "LeftToe", "RightUpLeg", "RightLeg", "RightFoot", "RightToe")
"""The canonical humanoid bone names (Mixamo's, without its namespace, and the shipped character's)."""

_MIXAMO = {"Spine1": "Chest", "Spine2": "UpperChest", "LeftToeBase": "LeftToe", "RightToeBase": "RightToe"}
_CMU = {
    # the CMU library as converted for Poser/Daz (Bruce Hahne's BVH release)
    "hip": "Hips", "abdomen": "Spine", "chest": "Chest", "neck": "Neck", "head": "Head",
    "lCollar": "LeftShoulder", "lShldr": "LeftArm", "lForeArm": "LeftForeArm", "lHand": "LeftHand",
    "rCollar": "RightShoulder", "rShldr": "RightArm", "rForeArm": "RightForeArm", "rHand": "RightHand",
    "lThigh": "LeftUpLeg", "lShin": "LeftLeg", "lFoot": "LeftFoot", "rThigh": "RightUpLeg", "rShin": "RightLeg",
    "rFoot": "RightFoot",
    # ... and as converted for MotionBuilder (cgspeed's release): its Spine is the chest
    "LowerBack": "Spine", "Spine": "Chest", "Spine1": "UpperChest", "LeftToeBase": "LeftToe",
    "RightToeBase": "RightToe",
}
NAMINGS = {"exact": {}, "mixamo": _MIXAMO, "cmu": _CMU}
"""Naming convention -> alias -> canonical name (names not listed are taken as they are)."""


def short_name(name: str) -> str:
    """A bone's name without its namespace: the part after the last ':', '/' or '|'."""
    for sep in (":", "/", "|"):
        name = name.rsplit(sep, 1)[-1]
    return name


def naming_of(names: list[str]) -> str:
    """The convention a skeleton's names follow: mixamo (``mixamorig`` namespace), cmu (``hip`` and
    ``abdomen``, or ``LowerBack``/``LHipJoint``), else exact."""
    if any(n.lower().startswith("mixamorig") for n in names):
        return "mixamo"
    short = {short_name(n) for n in names}
    if {"hip", "abdomen"} <= short or "LowerBack" in short or "LHipJoint" in short:
        return "cmu"
    return "exact"


def canonical_names(names: list[str], naming: str = "auto") -> list[str]:
    """Each name as its canonical humanoid name under ``naming`` (auto: naming_of(names))."""
    table = NAMINGS[naming_of(names) if naming == "auto" else naming]
    return [table.get(short_name(n), short_name(n)) for n in names]


def pair_bones(source: list[str], target: list[str], naming: str = "auto", explicit: dict | None = None) -> np.ndarray:
    """(T,) int: for each target bone the index of its source bone, -1 for none. Canonical names
    pair first; ``explicit`` (source name -> target name or None) overrides. Unknown names in
    ``explicit`` raise ValueError naming them."""
    src, tgt = canonical_names(source, naming), canonical_names(target, "auto")
    pairs = np.full(len(target), -1, dtype=np.int64)
    used: set[int] = set()
    for fold in (lambda n: n, str.lower):  # exact names first, then ignoring case; a source bone pairs once
        by_name = {}
        for i, name in enumerate(src):
            if i not in used:
                by_name.setdefault(fold(name), i)
        for k, name in enumerate(tgt):
            i = by_name.get(fold(name), -1)
            if pairs[k] < 0 and i >= 0 and i not in used:
                pairs[k] = i
                used.add(i)
    if explicit:
        from ecs_anim.schema import did_you_mean

        src_index = {n: i for i, n in enumerate(source)} | {short_name(n): i for i, n in enumerate(source)}
        tgt_index = {n: i for i, n in enumerate(target)} | {short_name(n): i for i, n in enumerate(target)}
        for s, t in explicit.items():
            if s not in src_index:
                raise ValueError(f"map: the clip has no bone {s!r}{did_you_mean(s, [short_name(n) for n in source])}")
            pairs[pairs == src_index[s]] = -1
            if t is None:
                continue
            if t not in tgt_index:
                raise ValueError(f"map: {s!r} -> {t!r}: the character has no bone {t!r}"
                                 f"{did_you_mean(t, [short_name(n) for n in target])}")
            pairs[tgt_index[t]] = src_index[s]
    return pairs


@dataclass(slots=True)
class JointMotion:
    """Local transforms of a skeleton's joints over F frames, and at rest.

    names       : J joint names; parents : (J,) int64, -1 for a root (parents come first)
    times       : (F,) float64, seconds, increasing
    translation : (F, J, 3) float64, the source's units, in the parent's frame
    rotation    : (F, J, 4) float64 unit quaternions [x, y, z, w]
    scale       : (F, J, 3) float64
    rest_*      : the same at rest, (J, 3), (J, 4), (J, 3)
    animated    : (J,) bool, joints the clip moves (a glTF channel targets them; every BVH joint)
    """

    names: list[str]
    parents: np.ndarray
    times: np.ndarray
    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray
    rest_translation: np.ndarray
    rest_rotation: np.ndarray
    rest_scale: np.ndarray
    animated: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))


def forward(parents: np.ndarray, translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray):
    """World rotations (..., J, 4) and positions (..., J, 3) in the skeleton's model space, from
    local transforms (..., J, 3/4/3); parents come before children. Scales act on the children's
    offsets (axis by axis, as T R S does)."""
    world_q, world_p, world_s = np.empty_like(rotation), np.empty_like(translation), np.empty_like(scale)
    for j, p in enumerate(parents):  # load time: each joint needs its parent's
        if p < 0:
            world_q[..., j, :], world_p[..., j, :], world_s[..., j, :] = rotation[..., j, :], translation[..., j, :], scale[..., j, :]
        else:
            world_q[..., j, :] = q_.product(world_q[..., p, :], rotation[..., j, :])
            world_p[..., j, :] = world_p[..., p, :] + q_.rotate(world_q[..., p, :], world_s[..., p, :] * translation[..., j, :])
            world_s[..., j, :] = world_s[..., p, :] * scale[..., j, :]
    return world_q, world_p


def hip_height(positions: np.ndarray, root: int, paired: np.ndarray) -> float:
    """Height of joint ``root`` above the lowest of the ``paired`` joints (rest positions (J, 3))."""
    return float(positions[root, 1] - positions[paired, 1].min())


def retarget(source: JointMotion, target_parents: np.ndarray, target_rest: tuple, pairs: np.ndarray):
    """The source's motion on the target skeleton (the module docstring's rule).

    target_rest : (translation (T, 3), rotation (T, 4), scale (T, 3)), the target's rest locals
    pairs       : (T,) source index per target joint (pair_bones), -1 for none
    Returns (translation (F, T, 3), rotation (F, T, 4), scale (F, T, 3), paired (T,) bool, ratio).
    """
    rest_t, rest_q, rest_s = (np.asarray(a, dtype=np.float64) for a in target_rest)
    frames, count = len(source.times), len(target_parents)
    if not np.any(pairs >= 0):
        raise ValueError("no bone of the clip pairs with a bone of the character by name; give map: {clip bone: "
                         "character bone}")
    source_rest_q, source_rest_p = forward(source.parents, source.rest_translation, source.rest_rotation, source.rest_scale)
    source_q, source_p = forward(source.parents, source.translation, source.rotation, source.scale)
    target_rest_wq, target_rest_wp = forward(target_parents, rest_t, rest_q, rest_s)
    children = [[c for c in range(count) if target_parents[c] == k] for k in range(count)]
    source_ancestors = []
    for j in range(len(source.parents)):
        chain, p = set(), source.parents[j]
        while p >= 0:
            chain.add(int(p))
            p = source.parents[p]
        source_ancestors.append(chain)
    # C_k: the target's rest limb direction onto the source's
    correction = np.tile(q_.IDENTITY, (count, 1))
    for k in range(count):  # load time
        m = pairs[k]
        p = target_parents[k]
        correction[k] = correction[p] if p >= 0 else q_.IDENTITY  # a bone without a limb: its parent's
        if m < 0:
            continue
        for c in _descendants_first(children, k):
            mc = pairs[c]
            if mc < 0 or m not in source_ancestors[mc]:
                continue
            d_target = target_rest_wp[c] - target_rest_wp[k]
            d_source = source_rest_p[mc] - source_rest_p[m]
            if np.linalg.norm(d_target) > 1e-9 and np.linalg.norm(d_source) > 1e-9:
                correction[k] = q_.between(d_target, d_source)
                break
    world = np.empty((frames, count, 4))
    local_q = np.empty((frames, count, 4))
    for k in range(count):  # parents first
        p, m = target_parents[k], pairs[k]
        parent_world = world[:, p] if p >= 0 else np.tile(q_.IDENTITY, (frames, 1))
        if m >= 0:
            delta = q_.product(source_q[:, m], q_.conjugate(source_rest_q[m]))
            world[:, k] = q_.product(delta, q_.product(correction[k], target_rest_wq[k]))
            local_q[:, k] = q_.normalised(q_.product(q_.conjugate(parent_world), world[:, k]))
        else:
            local_q[:, k] = rest_q[k]
            world[:, k] = q_.product(parent_world, rest_q[k])
    local_q = q_.continuous(local_q)
    translation = np.broadcast_to(rest_t, (frames, count, 3)).copy()
    scale = np.broadcast_to(rest_s, (frames, count, 3)).copy()
    paired = pairs >= 0
    source_root = next((int(j) for j in range(len(source.parents)) if source.parents[j] < 0), 0)
    roots = [k for k in range(count) if pairs[k] == source_root] or [int(np.flatnonzero(paired)[0])]
    root, m = roots[0], pairs[roots[0]]
    target_height = hip_height(target_rest_wp, root, np.flatnonzero(paired))
    source_height = hip_height(source_rest_p, m, pairs[paired])
    ratio = target_height / source_height if source_height > 1e-9 else 1.0
    path = source_p[:, m] * ratio
    path[:, [0, 2]] += target_rest_wp[root, [0, 2]] - path[0, [0, 2]]
    p = target_parents[root]
    if p >= 0:  # into the root's parent frame (the parent rests: nothing above the root is paired)
        wq, wp = forward(target_parents, rest_t, rest_q, rest_s)
        scale_above = np.prod([rest_s[a] for a in _ancestors(target_parents, root)], axis=0)
        path = q_.rotate(q_.conjugate(wq[p]), path - wp[p]) / scale_above
    translation[:, root] = path
    return translation, local_q, scale, paired, ratio


def _descendants_first(children: list[list[int]], k: int) -> list[int]:
    """k's children, then their children (breadth first): where a limb's direction is looked for."""
    out, level = [], list(children[k])
    while level:
        out += level
        level = [c for j in level for c in children[j]]
    return out


def _ancestors(parents: np.ndarray, k: int) -> list[int]:
    out, p = [], parents[k]
    while p >= 0:
        out.append(int(p))
        p = parents[p]
    return out
