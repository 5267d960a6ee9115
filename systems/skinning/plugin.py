"""The skinning plugin: bones, skins, BVH skeletons, their systems, the ``skin`` inspector, and
how skins and bones are baked (systems/bake/channels.py) and drawn (draw.py)."""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin, SystemSet
from ecs_anim.components.bone import Bone, Skeleton
from ecs_anim.components.skin import Skin
from ecs_anim.systems.bake.channels import BAKE_CHANNELS, BakeChannel
from ecs_anim.systems.render.view import DRAWABLES, Drawable
from ecs_anim.systems.skinning.bones import BoneSystem
from ecs_anim.systems.skinning.deform import SkinningSystem
from ecs_anim.systems.skinning.draw import bone_bounds, draw_bone, draw_skin


def skin_json(skin: Skin) -> dict:
    """``inspect --json`` (docs/cli.md): deformed positions and normals (skin space) and weights V x B in bone order."""
    weights = skin.weights if skin.weights is not None else np.zeros((len(skin.positions), len(skin.bones)))
    return {"positions": skin.positions.tolist(), "normals": skin.normals.tolist(), "weights": weights.tolist()}


def skin_summary(skin: Skin) -> str:
    if len(skin.positions) == 0:
        return f"{len(skin.bone_names)} bones, no vertices"
    lo, hi = skin.positions.min(axis=0), skin.positions.max(axis=0)
    fmt = lambda v: "(" + ", ".join(f"{x:.3f}" for x in v) + ")"  # noqa: E731
    return f"{len(skin.positions)} vertices, {len(skin.bones)} bones, bounds {fmt(lo)}-{fmt(hi)}"


def skeleton_summary(skeleton: Skeleton) -> str:
    return f"{len(skeleton.joints)} joints, {skeleton.frames} frames of {skeleton.frame_time * 1000:g} ms"


BONES = SystemSet("bones")
"""Stage SKINNING: bone matrices from the bones' world transforms (BoneSystem)."""

SKINNING = SystemSet("skinning")
"""Stage SKINNING, after BONES: skinned vertices and normals (SkinningSystem)."""


def _bone_box(bone: Bone, world) -> None:
    """A cached frame's bone box matrix from its world matrix, as BoneSystem makes it."""
    m = world.copy()
    m[:, :3] *= bone.size
    bone.m = m


class SkinPlugin(Plugin):
    name = "skin"

    def build(self, app: App) -> None:
        app.add_component("bone", Bone)
        app.add_component("skin", Skin)
        app.add_component("skeleton", Skeleton)
        app.add_system(BoneSystem(), in_set=BONES, before=SKINNING)
        app.add_system(SkinningSystem(), in_set=SKINNING, after=BONES)
        app.add_inspector(Skin, "skin", skin_json, skin_summary)
        app.register(BAKE_CHANNELS, "skins", BakeChannel(Skin, {"positions": 3, "normals": 3},
                                                         count=lambda skin: len(skin.rest_positions),
                                                         include=lambda skin: len(skin.rest_positions) > 0,
                                                         replace=True))
        app.register(BAKE_CHANNELS, "bones", BakeChannel(Bone, derive=_bone_box))
        app.register(DRAWABLES, Skin, Drawable(Skin, draw_skin))
        app.register(DRAWABLES, Bone, Drawable(Bone, draw_bone, bone_bounds, order=2))
        app.add_inspector(Skeleton, None, lambda s: {}, skeleton_summary)
