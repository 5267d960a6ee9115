"""The animator: clips sampled and blended on a glTF character, against scipy's rotations.

Each expectation is worked by an independent method: the pose of each clip played alone
(weight 1, one clip) is read from the table, then scipy.spatial.transform (Slerp, Rotation)
gives what their blend must be; translations are the weighted mean by hand.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from conftest import ROOT
from ecs_anim import App
from ecs_anim.components.animator import Animator
from ecs_anim.components.transform_table import TransformTable
from ecs_anim.errors import SceneError

GLB = ROOT / "scenes" / "character.glb"
WALK = ROOT / "scenes" / "walk.bvh"
WAVE = ROOT / "scenes" / "wave.bvh"


def scene(write_scene, clips: str, name: str = "scene.yaml"):
    clips = "\n".join(" " * 16 + line.strip() for line in clips.splitlines()).lstrip()
    return write_scene(f"""
        duration: 2
        entities:
          - name: hero
            gltf: {{file: {GLB}, animation: null}}
            animator:
              clips:
                {clips}
        """, name)


def pose(path, t: float):
    """Local (translation (J, 3), quaternion (J, 4)) of the animator's joints at time t, and the names."""
    app = App().load(path)
    app.advance_to(t)
    animator = app.component("hero", Animator)
    table = app.resource(TransformTable)
    rows = table.rows(animator.joints)
    return table.trs[rows, 0].copy(), table.column("orientation")[rows].copy(), animator


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Degrees between rotations given as quaternions (..., 4)."""
    return np.degrees((Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude())


MARCH = "          - {name: march, gltf: 0, weight: %s}"
WALK_CLIP = f"          - {{name: walk, bvh: {WALK}, offset: 0.6, weight: %s}}"


def test_a_half_and_half_blend_is_slerp_halfway(write_scene):
    t = 0.9
    _, march, animator = pose(scene(write_scene, MARCH % 1, "march.yaml"), t)
    _, walk, _ = pose(scene(write_scene, WALK_CLIP % 1, "walk.yaml"), t)
    _, both, _ = pose(scene(write_scene, MARCH % 0.5 + "\n" + WALK_CLIP % 0.5, "both.yaml"), t)
    moved = [i for i, name in enumerate(animator.names) if "/" in name]  # the skeleton's joints
    apart = angle_between(march[moved], walk[moved])
    assert apart.max() > 10, "the two clips should pose the joints differently for this test to mean anything"
    for i in moved:
        halfway = Slerp([0, 1], Rotation.from_quat([march[i], walk[i]]))(0.5)
        assert angle_between(both[i], halfway.as_quat()) < 1e-6, animator.names[i]


def test_other_weights_are_the_normalised_sum_close_to_slerp(write_scene):
    """(1 - s, s): the normalised weighted sum (docs/animation.md), which differs from slerp by
    less than the bound written there for clips up to 60 degrees apart."""
    t, s = 1.3, 0.8
    _, march, animator = pose(scene(write_scene, MARCH % 1, "march.yaml"), t)
    _, walk, _ = pose(scene(write_scene, WALK_CLIP % 1, "walk.yaml"), t)
    _, both, _ = pose(scene(write_scene, MARCH % (1 - s) + "\n" + WALK_CLIP % s, "both.yaml"), t)
    moved = [i for i, name in enumerate(animator.names) if "/" in name]
    for i in moved:
        a, b = march[i], walk[i] * (1 if np.dot(march[i], walk[i]) >= 0 else -1)
        expected = (1 - s) * a + s * b
        assert angle_between(both[i], expected / np.linalg.norm(expected)) < 1e-6
        theta = angle_between(a, b)
        if theta < 60:
            slerped = Slerp([0, 1], Rotation.from_quat([a, b]))(s).as_quat()
            assert angle_between(both[i], slerped) < 0.5, (animator.names[i], theta)


def test_translations_blend_linearly_and_weights_below_one_show_the_rest(write_scene):
    t = 0.7
    march_t, march_q, animator = pose(scene(write_scene, MARCH % 1, "march.yaml"), t)
    walk_t, _, _ = pose(scene(write_scene, WALK_CLIP % 1, "walk.yaml"), t)
    both_t, _, _ = pose(scene(write_scene, MARCH % 0.25 + "\n" + WALK_CLIP % 0.75, "both.yaml"), t)
    hips = animator.names.index("robot/Hips")
    np.testing.assert_allclose(both_t[hips], 0.25 * march_t[hips] + 0.75 * walk_t[hips], atol=1e-12)
    # one clip at weight 0.3: 30 % of the way from the rest pose (slerp; lerp for translations)
    part_t, part_q, _ = pose(scene(write_scene, MARCH % 0.3, "part.yaml"), t)
    for i in [i for i, name in enumerate(animator.names) if "/" in name]:
        expected = Slerp([0, 1], Rotation.from_quat([animator.rest_rotation[i], march_q[i]]))(0.3).as_quat()
        assert angle_between(part_q[i], expected) < 1e-6
    np.testing.assert_allclose(part_t[hips], animator.rest_translation[hips] + 0.3 * (march_t[hips] - animator.rest_translation[hips]), atol=1e-12)


def test_a_crossfade_follows_its_weight_keys(write_scene):
    path = scene(write_scene, "          - {name: march, gltf: 0, weight: {keys: [[0.25, 1], [0.75, 0]], interpolation: linear}}\n"
                              f"          - {{name: walk, bvh: {WALK}, weight: {{keys: [[0.25, 0], [0.75, 1]], interpolation: linear}}}}")
    app = App().load(path)
    animator = app.component("hero", Animator)
    for t, walk in ((0.0, 0.0), (0.25, 0.0), (0.4, 0.3), (0.5, 0.5), (0.75, 1.0), (1.5, 1.0)):
        app.advance_to(t)
        np.testing.assert_allclose(animator.weights, [1 - walk, walk], atol=1e-9, err_msg=f"t = {t}")


def test_speed_offset_and_loop_are_clip_time(write_scene):
    """offset + speed t, wrapped by the clip's 2 s: speed 2 at t = 0.8 with offset 0.2 is clip
    time 1.8, which offset 1.8 at t = 0 shows; loop: false holds the last pose past the end."""
    fast, _, _ = pose(scene(write_scene, "          - {name: m, gltf: 0, speed: 2, offset: 0.2}", "fast.yaml"), 0.8)
    direct, _, _ = pose(scene(write_scene, "          - {name: m, gltf: 0, offset: 1.8}", "direct.yaml"), 0.0)
    np.testing.assert_allclose(fast, direct, atol=1e-12)
    wrapped, _, _ = pose(scene(write_scene, "          - {name: m, gltf: 0, offset: 0.5}", "wrapped.yaml"), 1.9)
    early, _, _ = pose(scene(write_scene, "          - {name: m, gltf: 0, offset: 0.4}", "early.yaml"), 0.0)
    np.testing.assert_allclose(wrapped, early, atol=1e-12)  # 0.5 + 1.9 = 2.4 -> 0.4
    end, end_q, _ = pose(scene(write_scene, "          - {name: m, gltf: 0, loop: false, offset: 2.0}", "end.yaml"), 0.0)
    past, past_q, _ = pose(scene(write_scene, "          - {name: m, gltf: 0, loop: false, offset: 1.5}", "past.yaml"), 1.5)
    np.testing.assert_allclose(past, end, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(past_q * end_q, axis=1)), 1.0, atol=1e-12)


def test_a_masked_layer_overrides_only_its_bones(write_scene):
    t = 1.1
    _, base, animator = pose(scene(write_scene, MARCH % 1, "base.yaml"), t)
    wave_clip = f"          - {{name: wave, bvh: {WAVE}, mask: [RightArm], layer: 1}}"
    _, wave, _ = pose(scene(write_scene, wave_clip, "wave.yaml"), t)
    _, layered, _ = pose(scene(write_scene, MARCH % 1 + "\n" + wave_clip, "layered.yaml"), t)
    arm = {"robot/RightArm", "robot/RightForeArm", "robot/RightHand"}
    for i, name in enumerate(animator.names):
        expected = wave[i] if name in arm else base[i]
        assert angle_between(layered[i], expected) < 1e-6, name
    assert angle_between(base[animator.names.index("robot/RightArm")], wave[animator.names.index("robot/RightArm")]) > 20


def test_an_additive_clip_adds_its_change_from_its_first_frame(write_scene):
    """base (x) (q0^-1 q(t))^w, with scipy's rotations; the additive clip's translation change
    is added."""
    t, w = 0.9, 0.6
    base_t, base, animator = pose(scene(write_scene, MARCH % 1, "base.yaml"), t)
    walk_t, walk, _ = pose(scene(write_scene, WALK_CLIP % 1, "walk.yaml"), t)
    # the additive clip's first frame is clip time 0, not the offset: take it from offset 0
    zero_t, zero, _ = pose(scene(write_scene, f"          - {{name: walk, bvh: {WALK}, offset: 0}}", "zero.yaml"), 0.0)
    added = MARCH % 1 + "\n" + WALK_CLIP.replace("weight: %s", f"weight: {w}, blend: additive")
    sum_t, total, _ = pose(scene(write_scene, added, "added.yaml"), t)
    for i, name in enumerate(animator.names):
        if "/" not in name:
            continue
        delta = Rotation.from_quat(zero[i]).inv() * Rotation.from_quat(walk[i])
        expected = Rotation.from_quat(base[i]) * Rotation.from_rotvec(delta.as_rotvec() * w)
        assert angle_between(total[i], expected.as_quat()) < 1e-6, name
    hips = animator.names.index("robot/Hips")
    np.testing.assert_allclose(sum_t[hips], base_t[hips] + w * (walk_t[hips] - zero_t[hips]), atol=1e-9)


@pytest.mark.parametrize("clips, message", [
    ("          - {name: a, gltf: Dance}", "no animation 'Dance'"),
    ("          - {name: a, gltf: 0}\n          - {name: a, gltf: 0}", "two clips are named 'a'"),
    ("          - {name: a, gltf: 0, bvh: walk.bvh}", "a clip comes from one place"),
    ("          - {name: a, gltf: 0, mask: [RightArmm]}", "no bone 'RightArmm' (did you mean 'RightArm'?)"),
    (f"          - {{name: a, bvh: {WALK}, map: {{Hipz: Hips}}}}", "the clip has no bone 'Hipz'"),
    ("          - {name: a, bvh: missing.bvh}", "BVH file not found: missing.bvh"),
    ("          - {name: a, gltf: 0, weight: {keys: [[0, 1]]}}", "at least two"),
])
def test_bad_clips_are_located_errors(write_scene, clips, message):
    with pytest.raises(SceneError) as caught:
        App().load(scene(write_scene, clips))
    text = str(caught.value)
    assert message in text, text
    assert "scene.yaml:" in text, text


def test_an_animator_needs_a_character(write_scene):
    path = write_scene(f"""
        entities:
          - name: hero
            animator: {{clips: [{{name: a, bvh: {WALK}}}]}}
        """)
    with pytest.raises(SceneError, match="needs the character on the same entity"):
        App().load(path)
