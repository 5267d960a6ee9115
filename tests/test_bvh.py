"""BVH: the reader against hand-written files and scipy, the writer, and skeleton: bone entities."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ecs_anim import App, SceneError
from ecs_anim.systems.skinning.bvh import BvhError, format_bvh, joint_tracks, parse_bvh, read_bvh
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
    # position channels are the joint's position (Blender): they replace the OFFSET's coordinates
    np.testing.assert_array_equal(motion.local_translations(0)[2], [2, 11, 0])
    np.testing.assert_array_equal(motion.local_translations(1)[2], [0, -4, 0])
    # ... or, read the three.js way, add to it
    additive = parse_bvh(SMALL, "small.bvh", positions="additive")
    np.testing.assert_array_equal(additive.local_translations(0)[2], [1.5 + 2, 2 + 11, -3])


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
        t = np.array([(motion.channel(i, f"{a}position")[frame] + (o if motion.positions == "additive" else 0.0))
                      if f"{a}position" in joint.channels else o for a, o in zip("XYZ", joint.offset)])
        if joint.parent < 0:
            worlds.append((t, r))
        else:
            pt, pr = worlds[joint.parent]
            worlds.append((pt + pr @ t, pr @ r))
    return worlds


def _skeleton_scene(tmp_path, bvh_text, scale=1.0, extra="", positions="absolute", rest="first_frame"):
    (tmp_path / "small.bvh").write_text(bvh_text)
    (tmp_path / "scene.yaml").write_text(f"""
entities:
  - name: rig
    transform: {{translation: [0, 0, 0]}}
    skeleton: {{bvh: small.bvh, scale: {scale}, bone_size: 0.05, positions: {positions}, rest: {rest}}}
{extra}""")
    return App().load(tmp_path / "scene.yaml")


@pytest.mark.parametrize("scale, positions", [(1.0, "absolute"), (0.01, "absolute"), (1.0, "additive")])
def test_skeleton_bones_replay_the_frames_exactly(tmp_path, scale, positions):
    app = _skeleton_scene(tmp_path, SMALL, scale, positions=positions)
    motion = parse_bvh(SMALL, positions=positions)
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
    np.testing.assert_allclose(app.component("rig/Hips", Transform).world[:3, 3], [0.6, 10, 0], atol=1e-9)
    app.advance_to(0.4)  # 60% from frame 1 to 2: root y from 10 to 11
    np.testing.assert_allclose(app.component("rig/Hips", Transform).world[:3, 3], [1.6, 10.6, 0], atol=1e-9)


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
    shipped_text, made_text = (SCENES / "walk.bvh").read_text(), format_bvh(make_walk_bvh.walk_motion())
    # the hierarchy as text; the motion's numbers (4 decimals, from sines) to one unit of the last
    # digit, which another machine's libm may round the other way
    assert made_text.split("MOTION")[0] == shipped_text.split("MOTION")[0]
    made, motion = parse_bvh(made_text), read_bvh(SCENES / "walk.bvh")
    assert made.frames == motion.frames and made.frame_time == motion.frame_time
    np.testing.assert_allclose(made.values, motion.values, rtol=0, atol=1.5e-4)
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


# ---- real-world BVH text (what Blender reads) -------------------------------------------------
ALL_SIX = """HIERARCHY
ROOT Hips
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Left Up Leg
  {
    OFFSET 10 -5 0
    CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
    JOINT LeftLeg
    {
      OFFSET 0 -40 2
      CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
      End Site LeftLeg_end
      {
        OFFSET 0 -40 0
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 91 3  10 0 0  10 -5 0  0 30 20  0 -40 2  -45 0 0
2 92 4  0 0 15  10 -5 0  0 0 60  0 -40 2  0 10 0
"""


def test_absolute_channels_on_every_joint_keep_the_offset_lengths(tmp_path):
    """Bandai-Namco style: 6 channels on every joint, positions equal to the OFFSETs. Read as the
    joint's position (Blender), every bone is as long as its OFFSET at every frame and the root
    is where its channels say; the additive reading would double the bones and lift the root."""
    app = _skeleton_scene(tmp_path, ALL_SIX)
    names = app.component("rig", Skeleton).joint_names
    assert names == ["rig/Hips", "rig/Left_Up_Leg", "rig/LeftLeg"], "a name with spaces joins its words with '_'"
    for frame, root in ((0, [1, 91, 3]), (1, [2, 92, 4])):
        app.advance_to(frame * 0.5)
        worlds = [app.component(n, Transform).world[:3, 3] for n in names]
        np.testing.assert_allclose(worlds[0], root, atol=1e-9)
        assert np.linalg.norm(worlds[1] - worlds[0]) == pytest.approx(np.linalg.norm([10, -5, 0]), abs=1e-9)
        assert np.linalg.norm(worlds[2] - worlds[1]) == pytest.approx(np.linalg.norm([0, -40, 2]), abs=1e-9)
    app = _skeleton_scene(tmp_path, ALL_SIX, positions="additive")
    worlds = [app.component(n, Transform).world[:3, 3] for n in names]
    np.testing.assert_allclose(worlds[0], [1, 181, 3], atol=1e-9)
    assert np.linalg.norm(worlds[1] - worlds[0]) == pytest.approx(2 * np.linalg.norm([10, -5, 0]), abs=1e-9)


def test_a_byte_order_mark_and_an_end_site_name_are_read(tmp_path):
    path = tmp_path / "bom.bvh"
    path.write_bytes(b"\xef\xbb\xbf" + ALL_SIX.encode())
    motion = read_bvh(path)
    assert [j.name for j in motion.joints] == ["Hips", "Left_Up_Leg", "LeftLeg"]
    np.testing.assert_array_equal(motion.joints[2].end_sites[0], [0, -40, 0])
    assert motion.frames == 2 and not motion.notes


def test_more_rows_than_frames_are_read_and_validate_says_so(tmp_path, capsys):
    from ecs_anim.cli import main

    extra = ALL_SIX + "3 93 5  0 0 0  10 -5 0  0 0 0  0 -40 2  0 0 0\n"
    motion = parse_bvh(extra, "extra.bvh")
    assert motion.frames == 3 and motion.values[2, 1] == 93
    assert motion.notes == ["extra.bvh: Frames: says 2 but the MOTION section has 3 rows; all 3 are read"]
    _skeleton_scene(tmp_path, extra)
    assert main(["validate", str(tmp_path / "scene.yaml")]) == 0
    out = capsys.readouterr().out
    assert "note: " in out and "Frames: says 2 but the MOTION section has 3 rows" in out, out
    with pytest.raises(BvhError, match="2 frames of 18 channels need 36 values, got 18"):
        parse_bvh(ALL_SIX.replace("2 92 4  0 0 15  10 -5 0  0 0 60  0 -40 2  0 10 0\n", ""), "short.bvh")


def test_rest_offsets_binds_a_skin_to_the_offsets_not_frame_0(tmp_path):
    """Frame 0 bends the knee (as Mixamo's frame 0 is not a T-pose); frame 1 is the rest (no
    rotation, positions at the OFFSETs). With ``rest: offsets`` the skin is undeformed at frame 1
    and bent at frame 0; with the default (first frame) it is the other way round."""
    text = ALL_SIX.replace("1 91 3  10 0 0  10 -5 0  0 30 20  0 -40 2  -45 0 0",
                           "0 90 0  0 0 0  10 -5 0  0 0 0  0 -40 2  0 0 60")
    text = text.replace("2 92 4  0 0 15  10 -5 0  0 0 60  0 -40 2  0 10 0",
                        "0 90 0  0 0 0  10 -5 0  0 0 0  0 -40 2  0 0 0")
    skin = """  - name: leg
    transform: {translation: [10, 45, 0]}
    mesh: {primitive: box, size: [4, 80, 4], subdivide: 2}
    skin: {bones: [rig/Left_Up_Leg, rig/LeftLeg], max_distance: 30}
"""
    for rest, straight, bent in (("offsets", 0.5, 0.0), ("first_frame", 0.0, 0.5)):
        app = _skeleton_scene(tmp_path, text, extra=skin, rest=rest)
        app.advance_to(straight)
        leg = app.component("leg", Skin)  # going back to 0 rebuilds the world: fetch it after each move
        np.testing.assert_allclose(leg.positions, leg.rest_positions, atol=1e-4, err_msg=f"rest: {rest}")
        app.advance_to(bent)
        leg = app.component("leg", Skin)
        assert np.abs(leg.positions - leg.rest_positions).max() > 5, f"rest: {rest}: the knee should bend the skin"
