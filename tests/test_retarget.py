"""Retargeting a BVH clip onto the glTF character: limbs point where the source's point, the
root follows the source's path scaled by hip height (docs/animation.md, "Retargeting").

The source is the shipped walk rebuilt on another skeleton: CMU names (hip, lThigh, rShldr),
every bone 15 % longer, arms resting straight out (a T-pose, where the robot's hang down),
and the hips travelling forward. Its joint positions come from the BVH reader's own forward
kinematics (Motion.world_matrices), a path independent of the retargeting code.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

from conftest import ROOT
from ecs_anim import App
from ecs_anim.components.transform_table import TransformTable
from ecs_anim.systems.animation.retarget import canonical_names, naming_of, pair_bones
from ecs_anim.systems.skinning.bvh import format_bvh, read_bvh

sys.path.insert(0, str(ROOT / "examples"))
from make_walk_bvh import walk_motion  # noqa: E402

GLB = ROOT / "scenes" / "character.glb"
CMU = {"Hips": "hip", "Spine": "abdomen", "Chest": "chest", "Neck": "neck", "Head": "head",
       "LeftArm": "lShldr", "LeftForeArm": "lForeArm", "LeftHand": "lHand", "RightArm": "rShldr",
       "RightForeArm": "rForeArm", "RightHand": "rHand", "LeftUpLeg": "lThigh", "LeftLeg": "lShin",
       "LeftFoot": "lFoot", "RightUpLeg": "rThigh", "RightLeg": "rShin", "RightFoot": "rFoot"}
LONGER = 1.15
SPEED = 40.0  # cm/s forward


def cmu_walk():
    motion = walk_motion()
    for joint in motion.joints:
        side = 1 if joint.name.startswith("Left") else -1
        if joint.name.endswith(("ForeArm", "Hand")):  # T-pose: the arm straight out along x
            joint.offset = np.array([side * np.linalg.norm(joint.offset), 0.0, 0.0])
            joint.end_sites = [np.array([side * 10.0, 0.0, 0.0]) for _ in joint.end_sites]
        if joint.parent >= 0:
            joint.offset = joint.offset * LONGER
        joint.name = CMU[joint.name]
    root = motion.joints[0]
    t = np.arange(motion.frames) * motion.frame_time
    motion.values[:, root.channel_start + 1] *= LONGER  # Yposition: hips as high as the legs are long
    motion.values[:, root.channel_start + 2] = SPEED * t  # Zposition: walking forward
    return motion


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    folder = tmp_path_factory.mktemp("retarget")
    (folder / "cmu_walk.bvh").write_text(format_bvh(cmu_walk(), digits=6))
    (folder / "scene.yaml").write_text(f"""
duration: 2
entities:
  - name: hero
    gltf: {{file: {GLB}, animation: null}}
    animator: {{clips: [{{name: walk, bvh: cmu_walk.bvh}}]}}
""")
    app = App().load(folder / "scene.yaml")
    source = read_bvh(folder / "cmu_walk.bvh")
    return app, source, source.world_matrices()


def _position(app, bone: str) -> np.ndarray:
    table = app.resource(TransformTable)
    return table.world[table.row(app.entity(f"hero/robot_{bone}")), :3, 3].copy()


LIMBS = [(a, b) for a, b in [("Hips", "Spine"), ("Spine", "Chest"), ("Chest", "Neck"), ("Neck", "Head"),
                             ("LeftArm", "LeftForeArm"), ("LeftForeArm", "LeftHand"), ("RightArm", "RightForeArm"),
                             ("RightForeArm", "RightHand"), ("LeftUpLeg", "LeftLeg"), ("LeftLeg", "LeftFoot"),
                             ("RightUpLeg", "RightLeg"), ("RightLeg", "RightFoot")]]


@pytest.mark.parametrize("frame", [0, 9, 15, 24, 30, 39, 51, 60])
def test_retargeted_limbs_point_along_the_sources_limbs(played, frame):
    app, source, world = played
    app.advance_to(frame / 30)
    names = [j.name for j in source.joints]
    worst = 0.0
    for a, b in LIMBS:
        ours = _position(app, b) - _position(app, a)
        theirs = world[frame, names.index(CMU[b]), :3, 3] - world[frame, names.index(CMU[a]), :3, 3]
        cos = np.dot(ours, theirs) / np.linalg.norm(ours) / np.linalg.norm(theirs)
        angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
        worst = max(worst, angle)
        assert angle < 2.0, f"frame {frame}: {a}->{b} points {angle:.3f} degrees away from the source's"
    # exact at the clip's frames, but the file's Frame Time is 0.033333 s, not 1/30: frame 60 plays
    # 0.2 ms early, so the scene time of a frame sits a hair past it
    assert worst < 0.01, f"at the clip's own frames the directions should agree, got {worst:.2e} degrees"


def test_limbs_between_frames_stay_within_two_degrees(played):
    app, source, world = played
    names = [j.name for j in source.joints]
    for t in (0.11, 0.54, 1.25):
        app.advance_to(t)
        f = int(np.floor(app.clock.time * 30 + 1e-9))
        s = app.clock.time * 30 - f
        for a, b in LIMBS:
            ours = _position(app, b) - _position(app, a)
            limb = world[:, names.index(CMU[b]), :3, 3] - world[:, names.index(CMU[a]), :3, 3]
            theirs = (1 - s) * limb[f] + s * limb[f + 1]
            cos = np.dot(ours, theirs) / np.linalg.norm(ours) / np.linalg.norm(theirs)
            assert np.degrees(np.arccos(np.clip(cos, -1, 1))) < 2.0, (t, a, b)


def test_the_root_follows_the_source_path_scaled_by_hip_height(played):
    app, source, world = played
    # hip heights above the lowest paired joint (the ankles), at rest, worked by hand:
    # robot 0.95 - 0.05 = 0.9 m; source (6 + 42 + 42) * 1.15 = 103.5 cm
    ratio = 0.9 / (90 * LONGER)
    start = world[0, 0, :3, 3]
    for frame in (0, 12, 30, 45, 57):  # at 2 s the clip wraps: a loop starts its path again
        app.advance_to(frame / 30)
        hips = _position(app, "Hips")
        path = world[frame, 0, :3, 3]
        expected = np.array([ratio * (path[0] - start[0]), ratio * path[1], ratio * (path[2] - start[2])])
        # 1e-5 m: the file's 0.033333 s frames run a hair behind 1/30 s
        np.testing.assert_allclose(hips, expected, atol=1e-5, err_msg=f"frame {frame}")
    assert _position(app, "Hips")[2] > 0.6, "76 cm forward at 0.9 / 103.5: the hips should be 66 cm on"


def test_naming_conventions_and_an_explicit_map():
    mixamo = ["mixamorig:Hips", "mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2", "mixamorig:LeftToeBase"]
    assert naming_of(mixamo) == "mixamo"
    assert canonical_names(mixamo) == ["Hips", "Spine", "Chest", "UpperChest", "LeftToe"]
    cgspeed = ["Hips", "LHipJoint", "LeftUpLeg", "LowerBack", "Spine", "Spine1", "Neck"]
    assert naming_of(cgspeed) == "cmu"
    assert canonical_names(cgspeed) == ["Hips", "LHipJoint", "LeftUpLeg", "Spine", "Chest", "UpperChest", "Neck"]
    daz = ["hip", "abdomen", "chest", "lShldr", "rShin"]
    assert canonical_names(daz) == ["Hips", "Spine", "Chest", "LeftArm", "RightLeg"]
    target = ["robot/Hips", "robot/Spine", "robot/Chest", "robot/LeftArm", "robot/RightLeg", "head"]
    assert pair_bones(daz, target).tolist() == [0, 1, 2, 3, 4, -1]
    assert pair_bones(daz, target, explicit={"lShldr": None, "abdomen": "Chest"}).tolist() == [0, -1, 1, -1, 4, -1]
    with pytest.raises(ValueError, match="the character has no bone 'Chset'"):
        pair_bones(daz, target, explicit={"chest": "Chset"})
