"""BVH: the reader against hand-written files and scipy, the writer, and skeleton: bone entities."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ecs_anim import App, SceneError
from ecs_anim.bvh import BvhError, format_bvh, joint_tracks, parse_bvh, read_bvh
from ecs_anim.components.bone import Bone, Skeleton
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import Transform

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 1.5 2 -3
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Knee
  {
    OFFSET 0 -4 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 -5 1
    }
  }
  JOINT Tail
  {
    OFFSET 0 0 -2
    CHANNELS 1 Yrotation
    End Site
    {
      OFFSET 0 0 -1
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.25
0 10 0  0 0 0  0 0 0  0
1 10 0  90 0 0  30 0 0  45
2 11 0  90 45 0  60 10 -20  90
"""


def test_reader_gets_offsets_channels_and_frames():
    motion = parse_bvh(SMALL, "small.bvh")
    assert [j.name for j in motion.joints] == ["Hips", "Knee", "Tail"]
    assert [j.parent for j in motion.joints] == [-1, 0, 0]
    np.testing.assert_array_equal(motion.joints[0].offset, [1.5, 2, -3])
    np.testing.assert_array_equal(motion.joints[1].offset, [0, -4, 0])
    np.testing.assert_array_equal(motion.joints[1].end_sites[0], [0, -5, 1])
    assert motion.joints[0].channels == ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
    assert motion.joints[1].channels == ("Xrotation", "Yrotation", "Zrotation")
    assert [j.channel_start for j in motion.joints] == [0, 6, 9]
    assert motion.frames == 3 and motion.frame_time == 0.25 and motion.values.shape == (3, 10)
    np.testing.assert_array_equal(motion.channel(2, "Yrotation"), [0, 45, 90])
    np.testing.assert_array_equal(motion.channel(1, "Xrotation"), [0, 30, 60])
    # position channels add to the offset
    np.testing.assert_array_equal(motion.local_translations(0)[2], [1.5 + 2, 2 + 11, -3])


@pytest.mark.parametrize("order", ["".join(p) for p in itertools.permutations("XYZ")])
def test_each_rotation_order_matches_scipy(order):
    angles = np.array([[10.0, -35.0, 70.0], [-120.0, 80.0, 15.0], [33.0, 0.5, -170.0]])
    text = ("HIERARCHY\nROOT J\n{\n OFFSET 0 0 0\n CHANNELS 3 " + " ".join(f"{a}rotation" for a in order)
            + "\n End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 3\nFrame Time: 0.1\n"
            + "\n".join(" ".join(str(v) for v in row) for row in angles) + "\n")
    motion = parse_bvh(text)
    # listed order = intrinsic rotations in that order: R = R_first @ R_second @ R_third
    expected = Rotation.from_euler(order, angles, degrees=True).as_matrix()
    np.testing.assert_allclose(motion.local_rotations(0), expected, atol=1e-12)


def _fk_scipy(motion, frame):
    """World position and rotation of each joint at one frame, with scipy rotations."""
    worlds = []
    for i, joint in enumerate(motion.joints):
        rot_channels = [c for c in joint.channels if c.endswith("rotation")]
        values = [motion.channel(i, c)[frame] for c in rot_channels]
        r = Rotation.from_euler("".join(c[0] for c in rot_channels), values, degrees=True).as_matrix() \
            if rot_channels else np.eye(3)
        t = joint.offset + np.array([motion.channel(i, f"{a}position")[frame] if f"{a}position" in joint.channels
                                     else 0.0 for a in "XYZ"])
        if joint.parent < 0:
            worlds.append((t, r))
        else:
            pt, pr = worlds[joint.parent]
            worlds.append((pt + pr @ t, pr @ r))
    return worlds


def _skeleton_scene(tmp_path, bvh_text, scale=1.0, extra=""):
    (tmp_path / "small.bvh").write_text(bvh_text)
    (tmp_path / "scene.yaml").write_text(f"""
entities:
  - name: rig
    transform: {{translation: [0, 0, 0]}}
    skeleton: {{bvh: small.bvh, scale: {scale}, bone_size: 0.05}}
{extra}""")
    return App().load(tmp_path / "scene.yaml")


@pytest.mark.parametrize("scale", [1.0, 0.01])
def test_skeleton_bones_replay_the_frames_exactly(tmp_path, scale):
    app = _skeleton_scene(tmp_path, SMALL, scale)
    motion = parse_bvh(SMALL)
    skeleton = app.component("rig", Skeleton)
    assert skeleton.joint_names == ["rig/Hips", "rig/Knee", "rig/Tail"] and skeleton.frames == 3
    hips, knee, tail = (app.component(n, Transform) for n in skeleton.joint_names)
    assert hips.parent == app.entity("rig") and knee.parent == app.entity("rig/Hips")
    assert (hips.depth, knee.depth) == (1, 2)
    assert app.entity("rig/Knee") in hips.children
    for frame in range(3):
        app.advance_to(frame * 0.25)
        for name, (t, r), joint in zip(skeleton.joint_names, _fk_scipy(motion, frame), motion.joints):
            bone = app.component(name, Bone)
            world = app.component(name, Transform).world
            np.testing.assert_allclose(world[:3, 3], scale * t, atol=1e-9, err_msg=f"{name} frame {frame}")
            # the bone runs along its limb: its tip is the mean of its children's offsets
            # (the end site for Knee and Tail), in the joint's rotated frame
            tails = [motion.joints[c].offset for c in joint.children] + joint.end_sites
            tip = bone.m @ np.array([0, 1, 0, 1.0])
            np.testing.assert_allclose(tip[:3], scale * (t + r @ np.mean(tails, axis=0)), atol=1e-9)
            assert bone.size[0] == 0.05


def test_skeleton_interpolates_linearly_between_frames(tmp_path):
    app = _skeleton_scene(tmp_path, SMALL)
    app.advance_to(0.15)  # 60% of the way from frame 0 to frame 1: root x from 0 to 1
    np.testing.assert_allclose(app.component("rig/Hips", Transform).world[:3, 3], [1.5 + 0.6, 12, -3], atol=1e-9)
    app.advance_to(0.4)  # 60% from frame 1 to 2: root y from 10 to 11
    np.testing.assert_allclose(app.component("rig/Hips", Transform).world[:3, 3], [1.5 + 1.6, 12.6, -3], atol=1e-9)


def test_euler_conversion_is_continuous_through_full_turns(tmp_path):
    frames = np.arange(0, 730, 10.0)  # two full turns about y, in 10 degree steps
    text = ("HIERARCHY\nROOT J\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n End Site\n {\n"
            "  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: %d\nFrame Time: 0.1\n" % len(frames)
            + "\n".join(f"5 {y} 20" for y in frames) + "\n")
    track = joint_tracks(parse_bvh(text))[0]
    # the turn passes near the XYZ gimbal lock, where angles move fast, but they never wrap
    steps = np.abs(np.diff(track.rotation, axis=0))
    assert steps.max() < 45, f"Euler angles jump by {steps.max():.1f} degrees between frames"
    assert np.ptp(track.rotation, axis=0).max() > 360, "two full turns should unwrap past 360 degrees"
    expected = Rotation.from_euler("ZYX", np.stack([np.full_like(frames, 5), frames, np.full_like(frames, 20)], 1),
                                   degrees=True).as_matrix()
    ours = Rotation.from_euler("XYZ", track.rotation, degrees=True).as_matrix()
    np.testing.assert_allclose(ours, expected, atol=1e-9)


def test_writer_round_trips():
    motion = parse_bvh(SMALL)
    again = parse_bvh(format_bvh(motion))
    assert [(j.name, j.parent, j.channels) for j in again.joints] == [(j.name, j.parent, j.channels) for j in motion.joints]
    for a, b in zip(again.joints, motion.joints):
        np.testing.assert_allclose(a.offset, b.offset)
        np.testing.assert_allclose(np.array(a.end_sites), np.array(b.end_sites))
    np.testing.assert_allclose(again.values, motion.values)
    assert again.frame_time == motion.frame_time


@pytest.mark.parametrize("edit, line, message", [
    (("CHANNELS 3 Xrotation Yrotation Zrotation", "CHANNELS 3 Xrotation Wrotation Zrotation"), 9, "unknown channel 'Wrotation'"),
    (("OFFSET 0 -4 0", "OFFSET 0 -4 x"), 8, "expected an OFFSET coordinate (a number), got 'x'"),
    (("Frame Time: 0.25", "Frame Time: 0"), 27, "Frame Time must be positive"),
    (("2 11 0  90 45 0  60 10 -20  90", "2 11 0  90 45 0  60 10 -20"), 30, "3 frames of 10 channels need 30 values, got 29"),
    (("  JOINT Tail", "  JOINT Knee"), 15, "joint name 'Knee' is used twice"),
    (("MOTION", "MOTON"), 25, "got 'MOTON'"),
])
def test_reader_errors_name_the_line(edit, line, message):
    text = SMALL.replace(*edit)
    with pytest.raises(BvhError) as err:
        parse_bvh(text, "bad.bvh")
    assert str(err.value).startswith(f"bad.bvh:{line}: "), str(err.value)
    assert message in str(err.value)


def test_unreadable_bvh_in_a_scene_is_a_located_error(tmp_path):
    with pytest.raises(SceneError) as err:
        _skeleton_scene(tmp_path, SMALL.replace("OFFSET 0 -4 0", "OFFSET 0 -4"))
    assert "scene.yaml:5:" in str(err.value) and "small.bvh:9:" in str(err.value)
    (tmp_path / "scene.yaml").write_text(
        "entities:\n  - name: rig\n    skeleton: {bvh: missing.bvh}\n"
        "  - name: leg\n    mesh: {primitive: box}\n    skin: {bones: [rig/Knee, rig/Tail]}\n")
    with pytest.raises(SceneError, match="BVH file not found: missing.bvh") as err:
        App().load(tmp_path / "scene.yaml")
    assert len(err.value.problems) == 1, "the skin's bones of an unread skeleton should not add problems"


def test_shipped_walk_is_what_the_generator_makes():
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import make_walk_bvh
    finally:
        sys.path.pop(0)
    assert (SCENES / "walk.bvh").read_text() == format_bvh(make_walk_bvh.walk_motion())
    motion = read_bvh(SCENES / "walk.bvh")
    assert motion.frames == 61 and abs(motion.frame_time - 1 / 30) < 1e-6
    np.testing.assert_allclose(motion.values[0], motion.values[-1], atol=1e-4, err_msg="the clip should loop")
    orders = {tuple(c for c in j.channels if c.endswith("rotation")) for j in motion.joints}
    assert len(orders) >= 5


def test_mocap_scene_skins_a_figure_to_the_walk():
    app = App().load(SCENES / "mocap.yaml")
    assert app.component("figure", Skeleton).duration == pytest.approx(2.0, abs=1e-4)
    leg = app.component("left_leg", Skin)
    assert leg.bone_names == ["figure/LeftUpLeg", "figure/LeftLeg"]
    np.testing.assert_allclose(leg.weights.sum(axis=1), 1.0, atol=1e-6)
    rest = leg.positions.copy()
    app.advance_to(0.9)
    foot = app.component("figure/LeftFoot", Transform).world[:3, 3]
    assert np.abs(leg.positions - rest).max() > 0.05, "the leg should move while walking"
    # the lowest vertices of the leg stay near the ankle joint (skin space = figure space + offset)
    lowest = leg.positions[np.argsort(leg.rest_positions[:, 1])[:20]] + app.component("left_leg", Transform).translation
    assert np.linalg.norm(lowest.mean(axis=0) - foot) < 0.1
