"""Building an animator at load: the character's joints and rest pose, and each clip's source
(a glTF animation, a BVH file) sampled and, for another skeleton, retargeted onto it."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ecs_anim import math3d
from ecs_anim.components.animator import Animator, Clip
from ecs_anim.components.bone import Skeleton
from ecs_anim.components.gltf import GltfModel, NodeAnimation
from ecs_anim.components.transform import Transform
from ecs_anim.components.variation import Variation
from ecs_anim.files import read_once
import yaml

from ecs_anim.schema import child_node, did_you_mean, python_value
from ecs_anim.systems.animation import rotations as q_
from ecs_anim.systems.animation.retarget import JointMotion, pair_bones, retarget, short_name


def animator_from_yaml(value: dict, ctx) -> Animator:
    """The ``animator:`` of an entity: an empty Animator, filled once the skeleton's joints exist
    (the animation plugin's build of the key)."""
    animator = Animator()
    ctx.defer(lambda: build_animator(animator, value, ctx))
    return animator


def build_animator(animator: Animator, value: dict, ctx) -> None:
    """Fill ``animator`` (deferred: the entity's skeleton: or gltf: joints exist by now)."""
    app = ctx.app
    model = app.try_component(ctx.entity, GltfModel)
    if app.try_component(ctx.entity, Skeleton) is None and model is None:
        if not (ctx.reported("skeleton") or ctx.reported("gltf")):
            ctx.error("animator: needs the character on the same entity: a skeleton: (BVH) or a gltf: model")
        return
    names, joints, asset, order = _character(ctx)
    if not joints:
        return
    index = {e: i for i, e in enumerate(joints)}
    transforms = [app.try_component(e, Transform) for e in joints]
    parents = np.array([index.get(t.parent, -1) for t in transforms], dtype=np.int64)
    rest_t = np.array([t.translation for t in transforms], dtype=np.float64)
    rest_s = np.array([t.scale for t in transforms], dtype=np.float64)
    rest_q = np.array([t.orientation if t.orientation is not None else math3d.quaternion_from_euler(t.rotation)
                       for t in transforms], dtype=np.float64)
    from ecs_anim.components.bone import Bone

    for i, e in enumerate(joints):
        bone = app.try_component(e, Bone)
        if bone is not None and bone.rest is not None:  # a skeleton's rest: offsets
            rest_t[i], rest_q[i] = bone.rest[0], math3d.quaternion_from_euler(bone.rest[1])
    animator.joints, animator.names, animator.parents = joints, names, parents
    animator.rest_translation, animator.rest_rotation, animator.rest_scale = rest_t, rest_q, rest_s
    clips_node = child_node(ctx.node, "clips")
    seen: dict[str, int] = {}
    for i, spec in enumerate(value["clips"]):
        node = clips_node.value[i] if hasattr(clips_node, "value") and i < len(clips_node.value) else ctx.node
        if spec["name"] in seen:
            ctx.error(f"animator: two clips are named {spec['name']!r} (clips {seen[spec['name']]} and {i}); names "
                      f"are unique", child_node(node, "name"), key=f"animator.clips.{i}.name")
            continue
        seen[spec["name"]] = i
        try:
            # immutable once baked: restarts (play's loop, a scrub back) reuse it
            clip = ctx.cached(f"clip {i}", lambda: _clip(spec, animator, ctx, model, asset, order))
        except ValueError as exc:
            ctx.error(f"animator: clip {spec['name']!r}: {exc}", node, key=f"animator.clips.{i}")
            continue
        animator.clips.append(clip)
    animator.weights = np.zeros(len(animator.clips))
    # the animator drives these joints now: the file's animation and the keyframes stop
    for i, e in enumerate(joints):
        for kind in (NodeAnimation, Variation):
            if app.try_component(e, kind) is not None:
                app.remove(e, kind)
        transforms[i].orientation = rest_q[i] / np.linalg.norm(rest_q[i])


def character_bones(ctx) -> tuple[list[str], list[int]]:
    """The bone names (as the file names them) and entities of the skeleton: or gltf: model on
    ``ctx``'s entity, parents before children; empty lists without one."""
    names, joints, _, _ = _character(ctx)
    return names, joints


def _character(ctx):
    app = ctx.app
    skeleton, model = app.try_component(ctx.entity, Skeleton), app.try_component(ctx.entity, GltfModel)
    if model is not None and model.path:
        asset = _asset(ctx, Path(model.path), Path(model.path).name)
        order = [n for n in _gltf_order(asset) if n < len(model.nodes) and model.nodes[n] >= 0]
        return [asset.nodes[n].name or f"node_{n}" for n in order], [model.nodes[n] for n in order], asset, order
    if skeleton is not None:
        return [n.split("/", 1)[1] for n in skeleton.joint_names], list(skeleton.joints), None, None
    return [], [], None, None


def _clip(spec: dict, animator: Animator, ctx, model, asset, order) -> Clip:
    """One clip: its source's motion on the animator's joints, masked, made additive if asked."""
    count = len(animator.joints)
    factor = _root_factor(model, asset, order, animator)
    if spec["gltf"] is not None:
        choice = spec["gltf"]
        choice = python_value(choice) if isinstance(choice, yaml.Node) else choice
        if spec["file"] is None:
            if asset is None:
                raise ValueError("gltf: plays an animation of this entity's gltf: model, and this entity has a "
                                 "skeleton: (give file: for another glTF file's clip, or bvh:)")
            animation = _animation(asset, choice)
            motion = gltf_motion(asset, animation, order)
            translation = motion.translation.copy()
            roots = motion.parents < 0
            translation[:, roots] *= factor
            scale = motion.scale.copy()
            scale[:, roots] *= factor
            source = f"{asset.path.name}: {animation.name}"
            clip_t, clip_q, clip_s, driven = translation, motion.rotation, scale, motion.animated
        else:
            path = Path(os.path.abspath(Path(ctx.scene_dir) / spec["file"]))
            other = _asset(ctx, path, spec["file"])
            animation = _animation(other, choice)
            motion = gltf_motion(other, animation, _gltf_order(other))
            source = f"{spec['file']}: {animation.name} (retargeted)"
            clip_t, clip_q, clip_s, driven = _retargeted(motion, animator, spec)
    else:
        from ecs_anim.systems.skinning import bvh as bvh_module

        path = Path(os.path.abspath(Path(ctx.scene_dir) / spec["bvh"]))
        if not spec["bvh"].strip():
            raise ValueError("the bvh path is empty; give the BVH file, relative to the scene file")
        parsed = read_once(ctx, path, "BVH", lambda: bvh_module.read_bvh(path), "absolute")
        motion = bvh_motion(parsed)
        source = f"{spec['bvh']} (retargeted)"
        clip_t, clip_q, clip_s, driven = _retargeted(motion, animator, spec)
    mask = np.ones(count, dtype=bool) if spec["mask"] is None else _mask(spec["mask"], animator)
    if spec["blend"] == "additive":
        clip_t = clip_t - clip_t[:1]
        clip_q = q_.product(q_.conjugate(clip_q[:1]), clip_q)
        clip_s = clip_s / np.where(clip_s[:1] == 0, 1.0, clip_s[:1])
    return Clip(name=spec["name"], source=source, times=motion.times - motion.times[0],
                translation=np.ascontiguousarray(clip_t), rotation=np.ascontiguousarray(q_.continuous(clip_q)),
                scale=np.ascontiguousarray(clip_s), joints=np.flatnonzero(driven & mask).astype(np.int64),
                speed=spec["speed"], offset=spec["offset"], loop=spec["loop"], weight=spec["weight"],
                blend=spec["blend"], layer=spec["layer"])


def _retargeted(motion: JointMotion, animator: Animator, spec: dict):
    pairs = pair_bones(motion.names, animator.names, spec["names"], spec["map"])
    translation, rotation, scale, paired, _ = retarget(
        motion, animator.parents, (animator.rest_translation, animator.rest_rotation, animator.rest_scale), pairs)
    return translation, rotation, scale, paired


def _mask(names: list[str], animator: Animator) -> np.ndarray:
    """The joints under each named bone (itself included)."""
    lookup = {n: i for i, n in enumerate(animator.names)} | {short_name(n): i for i, n in enumerate(animator.names)}
    mask = np.zeros(len(animator.names), dtype=bool)
    for name in names:
        if name not in lookup:
            raise ValueError(f"mask: the character has no bone {name!r}"
                             f"{did_you_mean(name, [short_name(n) for n in animator.names])}")
        mask[lookup[name]] = True
    for j, p in enumerate(animator.parents):  # parents first: a child inherits its parent's membership
        if p >= 0 and mask[p]:
            mask[j] = True
    return mask


def _root_factor(model, asset, order, animator) -> float:
    """The gltf: model's ``scale:`` (its root nodes' Transform scale over the file's)."""
    if model is None or asset is None:
        return 1.0
    roots = [i for i, n in enumerate(order) if asset.nodes[n].parent < 0]
    if not roots:
        return 1.0
    file_scale = asset.nodes[order[roots[0]]].scale[0]
    return float(animator.rest_scale[roots[0], 0] / file_scale) if file_scale else 1.0


def _asset(ctx, path: Path, label: str):
    from ecs_anim.systems.gltf import reader as gltf_module

    return read_once(ctx, path, "glTF", lambda: gltf_module.read_gltf(path, label), label)


def _animation(asset, choice):
    from ecs_anim.components.gltf import _choose_animation

    animation = _choose_animation(asset, choice)
    if animation is None:
        raise ValueError(f"gltf: {asset.path.name} has no animations")
    return animation


def _gltf_order(asset) -> list[int]:
    """The default scene's nodes, parents before children (depth first from the roots)."""
    order, stack = [], list(reversed(asset.roots))
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed(asset.nodes[n].children))
    return order


def gltf_motion(asset, animation, order: list[int]) -> JointMotion:
    """The nodes ``order`` of a glTF asset over an animation: each channel sampled at every key
    time of the animation (exact for LINEAR keys), four points per segment of a CUBICSPLINE."""
    from ecs_anim.systems.gltf.reader import sample

    at = {n: i for i, n in enumerate(order)}
    keys = [s.times for _, _, s in animation.channels]
    for _, _, s in animation.channels:
        if s.interpolation == "CUBICSPLINE" and len(s.times) > 1:
            keys.append((s.times[:-1, None] + np.diff(s.times)[:, None] * np.array([0.25, 0.5, 0.75])).ravel())
    times = np.unique(np.concatenate(keys)) if keys else np.zeros(1)
    nodes = [asset.nodes[n] for n in order]
    count = len(order)
    rest_t = np.array([n.translation for n in nodes], dtype=np.float64).reshape(count, 3)
    rest_q = np.array([n.rotation for n in nodes], dtype=np.float64).reshape(count, 4)
    rest_s = np.array([n.scale for n in nodes], dtype=np.float64).reshape(count, 3)
    frames = len(times)
    translation = np.broadcast_to(rest_t, (frames, count, 3)).copy()
    rotation = np.broadcast_to(rest_q, (frames, count, 4)).copy()
    scale = np.broadcast_to(rest_s, (frames, count, 3)).copy()
    animated = np.zeros(count, dtype=bool)
    target = {"translation": translation, "rotation": rotation, "scale": scale}
    for node, path, sampler in animation.channels:
        if node not in at or path not in target:
            continue
        j = at[node]
        animated[j] = True
        values = sampler.values[None]
        target[path][:, j] = np.array([sample(sampler.times, values, sampler.interpolation, float(t), path == "rotation")[0]
                                       for t in times])  # load time
    parents = np.array([at.get(n.parent, -1) for n in nodes], dtype=np.int64)
    return JointMotion([n.name or f"node_{order[i]}" for i, n in enumerate(nodes)], parents, times, translation,
                       q_.continuous(rotation), scale, rest_t, rest_q, rest_s, animated)


def bvh_motion(motion) -> JointMotion:
    """A parsed BVH (ecs_anim.systems.skinning.bvh.Motion) as local transforms in file units;
    the rest pose is every joint at its OFFSET, unrotated."""
    count = len(motion.joints)
    translation = np.stack([motion.local_translations(i) for i in range(count)], axis=1)
    rotation = np.stack([q_.from_matrix(motion.local_rotations(i)) for i in range(count)], axis=1)
    rest_t = np.array([j.offset for j in motion.joints], dtype=np.float64)
    return JointMotion([j.name for j in motion.joints], np.array([j.parent for j in motion.joints], dtype=np.int64),
                       np.arange(motion.frames) * motion.frame_time, translation, q_.continuous(rotation),
                       np.ones((motion.frames, count, 3)), rest_t, np.tile(q_.IDENTITY, (count, 1)),
                       np.ones((count, 3)), np.ones(count, dtype=bool))
