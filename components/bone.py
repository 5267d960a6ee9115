"""Bone: a box in its entity's joint frame that drives a skin; Skeleton: bones read from a BVH file."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ecs_anim.components.transform import Transform
from ecs_anim.components.variation import KeyframeBezierSpline, Variation
from ecs_anim.files import read_once
from ecs_anim.schema import Enum, Float, Record, Str, Vec

BONE_SCHEMA = Record(
    {
        "size": Vec(3, default=(0.1, 1.0, 0.1), positive=True,
                    doc="metres: half-width in x, length in y, half-width in z"),
        "color": Vec(3, default=(0.9, 0.75, 0.2), min=0.0, doc="linear RGB of the bone when the viewer shows bones (B)"),
    },
    doc="this entity is a bone: a box from its joint along local +y, size[1] metres long, that skins follow",
)


@dataclass(slots=True)
class Bone:
    """A bone of a skeleton: its box in the entity's joint frame and the matrices skinning needs.

    The entity's Transform (and Variation) give the joint frame T Rx Ry Rz; a child bone
    inherits that frame but not its parent's size, because ``size`` is not in the Transform.

    size    : (3,) float64, metres; the bone box is (-1,0,-1)x(1,1,1) scaled by size
    color   : (3,) float64, linear RGB
    m       : (4, 4) float64, world matrix of the box: Transform.world @ S(size); BoneSystem
    m_inv   : (4, 4) float64, inverse of m, built from the inverse factors of the hierarchy
    nm      : (3, 3) float64, normal matrix of m (inverse transpose of its upper 3x3)
    m0      : (4, 4) float64, m at time 0 (the pose)
    m0_inv  : (4, 4) float64, inverse of the pose, from the inverse factors, never a general inverse
    nm0_inv : (3, 3) float64, inverse of the pose's normal matrix (= upper 3x3 of m0, transposed)
    rest    : None, or (translation (3,), rotation (3,) degrees): the local values the pose is
              taken with instead of the Transform's at time 0 (a BVH skeleton's ``rest: offsets``)
    """

    size: np.ndarray = field(default_factory=lambda: np.array([0.1, 1.0, 0.1]))
    color: np.ndarray = field(default_factory=lambda: np.array([0.9, 0.75, 0.2]))
    m: np.ndarray = field(default_factory=lambda: np.eye(4))
    m_inv: np.ndarray = field(default_factory=lambda: np.eye(4))
    nm: np.ndarray = field(default_factory=lambda: np.eye(3))
    m0: np.ndarray = field(default_factory=lambda: np.eye(4))
    m0_inv: np.ndarray = field(default_factory=lambda: np.eye(4))
    nm0_inv: np.ndarray = field(default_factory=lambda: np.eye(3))
    rest: tuple[np.ndarray, np.ndarray] | None = None

    schema = BONE_SCHEMA

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Bone":
        return cls(size=np.array(value["size"], dtype=np.float64), color=np.array(value["color"], dtype=np.float64))


SKELETON_SCHEMA = Record(
    {
        "bvh": Str(doc="path of the BVH file, relative to the scene file"),
        "scale": Float(default=1.0, positive=True,
                       doc="BVH units to metres (0.01 for centimetres); scales offsets and positions"),
        "bone_size": Float(default=0.03, positive=True, doc="metres: half-width (x and z size) of every bone box"),
        "color": Vec(3, default=(0.9, 0.75, 0.2), min=0.0, doc="linear RGB of the bones"),
        "positions": Enum(("absolute", "additive"), default="absolute",
                          doc="how position channels read: the joint's position in its parent's frame, replacing "
                              "the OFFSET's coordinate (Blender; files with 6 channels on every joint, or a root "
                              "with an OFFSET and absolute positions, need it), or a shift added to the OFFSET "
                              "(three.js)"),
        "rest": Enum(("first_frame", "offsets"), default="first_frame",
                     doc="the bind pose of skins on these bones: the bones at time 0 (the first frame), or the "
                         "file's rest, every joint at its OFFSET with no rotation (Mixamo's frame 0 is not a T-pose)"),
    },
    doc="reads a BVH file and creates one bone entity per joint, named ENTITY/JOINT, keyframed from its frames",
)


@dataclass(slots=True)
class Skeleton:
    """A bone hierarchy built from a BVH file: one bone entity per joint, keyframed from its frames.

    joints      : list[int], entity ids of the joints in file order (parents before children)
    joint_names : list[str], their entity names, "<entity>/<joint>"
    frame_time  : seconds between BVH frames
    frames      : number of BVH frames; the motion covers [0, (frames - 1) * frame_time]
    notes       : what the reader noticed but read anyway (more rows than ``Frames:``)
    """

    joints: list[int] = field(default_factory=list)
    joint_names: list[str] = field(default_factory=list)
    frame_time: float = 0.0
    frames: int = 0
    path: str = ""
    notes: list[str] = field(default_factory=list)

    schema = SKELETON_SCHEMA

    @property
    def duration(self) -> float:
        return max(self.frames - 1, 0) * self.frame_time

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Skeleton":
        # The joints become entities now, while the world is built (never per tick), so
        # that skins (deferred) can look them up by name and the propagation sorts them.
        from ecs_anim.systems.skinning import bvh as bvh_module

        path = Path(os.path.abspath(Path(ctx.scene_dir) / value["bvh"]))  # resolve() raises on a symlink loop
        try:
            if not value["bvh"].strip():
                raise ValueError("the bvh path is empty; give the BVH file, relative to the scene file")
            tracks, motion = _cached_tracks(ctx, path, value["scale"], value["positions"], bvh_module)
        except (ValueError, OSError):
            # skins naming "<entity>/<joint>" would each report a missing bone: say it once
            failed_skeletons(ctx.problems).add(ctx.name)
            raise
        skeleton = cls(frame_time=motion.frame_time, frames=motion.frames, path=str(path), notes=list(motion.notes))
        entities: list[int] = []
        for track in tracks:
            name = f"{ctx.name}/{track.name}"
            if name in ctx.app.names:
                ctx.error(f"joint {track.name!r} of {value['bvh']} would be named {name!r}, which another entity already has")
                return skeleton
            parent_entity = ctx.entity if track.parent < 0 else entities[track.parent]
            transform = Transform(translation=track.translation[0].copy(), rotation=track.rotation[0].copy())
            splines = {}
            times = np.arange(motion.frames, dtype=np.float64) * motion.frame_time
            if motion.frames >= 2:
                if track.animated_translation:
                    splines["translation"] = _linear_spline(times, track.translation)
                if track.animated_rotation:
                    splines["rotation"] = _linear_spline(times, track.rotation)
            size = np.array([value["bone_size"], track.length, value["bone_size"]])
            bone = Bone(size=size, color=np.array(value["color"], dtype=np.float64))
            if value["rest"] == "offsets":
                bone.rest = (track.rest_translation, track.rest_rotation)
            components = [transform, bone] + ([Variation(splines)] if splines else [])
            entities.append(ctx.spawn(name, components, parent=parent_entity))
            skeleton.joint_names.append(name)
        skeleton.joints = entities
        return skeleton


def failed_skeletons(problems) -> set[str]:
    """Names of entities whose skeleton could not be read in this build (kept on its problems)."""
    failed = getattr(problems, "failed_skeletons", None)
    if failed is None:
        failed = problems.failed_skeletons = set()
    return failed


def _linear_spline(times: np.ndarray, values: np.ndarray) -> KeyframeBezierSpline:
    """Piecewise linear Bezier spline through ``values`` (F, D) at ``times`` (F,): control
    points p, p + (q-p)/3, p + 2(q-p)/3, q per segment, so it is exact at every frame."""
    p, q = values[:-1], values[1:]
    d = q - p
    points = np.stack([p, p + d / 3.0, p + 2.0 * d / 3.0, q], axis=1).reshape(-1, values.shape[1])
    return KeyframeBezierSpline(times, points)


def _cached_tracks(ctx, path: Path, scale: float, positions: str, bvh_module):
    """The joint tracks and motion of a BVH file, read once per scene load."""

    def read():
        motion = bvh_module.read_bvh(path, positions)
        return bvh_module.joint_tracks(motion, scale), motion

    return read_once(ctx, path, "BVH", read, scale, positions)
