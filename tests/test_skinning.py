"""Skinning: capsule distance, automatic weights, pose inverses, rigid and bending motion, hierarchies,
the top-k layout against the dense formula."""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from ecs_anim import App, SceneError
from ecs_anim.components.bone import Bone
from ecs_anim.components.skin import Skin
from ecs_anim import math3d
from ecs_anim.systems.skinning import deform as skinning
from ecs_anim.systems.skinning.deform import capsule_distance, keep_largest, top_influences

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def load(tmp_path: Path, text: str) -> App:
    path = tmp_path / "scene.yaml"
    path.write_text(text)
    return App().load(path)


# Two bones of size 0.1 x 2 x 0.1: lower covers y in [-2, 0], upper covers [0, 2].
TWO_BONES = """
entities:
  - name: body
    mesh: {{vertices: {vertices}, faces: {faces}}}
    skin: {{bones: [lower, upper], max_distance: 1 {extra}}}
    children:
      - {{name: lower, transform: {{translation: [0, -2, 0]}}, bone: {{size: [0.1, 2, 0.1]}}}}
      - name: upper
        bone: {{size: [0.1, 2, 0.1]}}
        variation:
          rotation: {{times: [0, 2, 4], points: [[0, 0, 0], [0, 0, 0], [0, 0, 57.29578], [0, 0, 57.29578],
                                               [0, 0, 57.29578], [0, 0, 57.29578], [0, 0, 0], [0, 0, 0]]}}
"""


def two_bone_scene(tmp_path, vertices, extra=""):
    faces = [[i, (i + 1) % len(vertices), (i + 2) % len(vertices)] for i in range(0, len(vertices) - 2, 3)]
    return load(tmp_path, TWO_BONES.format(vertices=vertices, faces=faces, extra=extra))


# ---- capsule distance and weights -----------------------------------------------------------
def test_capsule_distance_in_the_three_y_regions():
    size = (0.1, 2.0, 0.1)
    # beside the segment (0 <= y <= 1): radial distance only, sx * x and sz * z
    assert capsule_distance([[3.0, 0.5, 4.0]], size)[0] == pytest.approx(0.5)  # sqrt(0.3^2 + 0.4^2)
    # below the base (y < 0): e = y, scaled by the length 2
    assert capsule_distance([[0.0, -0.25, 0.0]], size)[0] == pytest.approx(0.5)
    assert capsule_distance([[3.0, -0.2, 4.0]], size)[0] == pytest.approx(math.sqrt(0.25 + 0.16))
    # above the tip (y > 1): e = y - 1
    assert capsule_distance([[2.0, 1.5, 0.0]], size)[0] == pytest.approx(math.sqrt(0.04 + 1.0))
    # on the axis between the ends: zero
    assert capsule_distance([[0.0, 0.7, 0.0]], size)[0] == pytest.approx(0.0)


def test_automatic_weights_match_hand_worked_cases(tmp_path):
    near_lower = [0.5, -1.0, 0.0]  # 0.5 from lower; upper: e = -0.5 -> sqrt(0.25 + 1) > 1
    between = [0.3, -0.2, 0.0]  # 0.3 from lower; upper: e = -0.1 -> sqrt(0.09 + 0.04)
    beyond = [3.0, 1.0, 0.0]  # 3 from upper, sqrt(9 + 1) from lower: both out of reach
    app = two_bone_scene(tmp_path, [near_lower, between, beyond])
    w = app.component("body", Skin).weights
    assert w.shape == (3, 2) and w.dtype == np.float32
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-6, err_msg="weights must sum to 1")
    np.testing.assert_allclose(w[0], [1.0, 0.0], atol=1e-6, err_msg="a vertex near one bone belongs to it")
    lower, upper = 1.0 - 0.3, 1.0 - math.sqrt(0.13)
    np.testing.assert_allclose(w[1], [lower / (lower + upper), upper / (lower + upper)], atol=1e-6)
    np.testing.assert_allclose(w[2], [0.0, 1.0], atol=1e-6, err_msg="beyond reach: the nearest bone gets 1")


def test_skin_box_weights_sum_to_one_and_favour_the_nearer_bone():
    app = App().load(SCENES / "skin_box.yaml")
    skin = app.component("body", Skin)
    assert skin.weights.shape == (len(skin.rest_positions), 2)
    np.testing.assert_allclose(skin.weights.sum(axis=1), 1.0, atol=1e-6)
    y = skin.rest_positions[:, 1]
    assert np.all(skin.weights[y < -1.0, 0] == 1.0) and np.all(skin.weights[y > 1.0, 1] == 1.0)
    middle = np.abs(y) < 1e-6
    assert middle.any() and np.all(np.abs(skin.weights[middle, 0] - skin.weights[middle, 1]) < 0.2)


def test_max_influences_keeps_the_largest_and_renormalises():
    w = np.array([[0.5, 0.3, 0.2], [0.1, 0.1, 0.8]], np.float32)
    # row 2 ties at 0.1: the lower bone index is kept
    np.testing.assert_allclose(keep_largest(w, 2), [[0.625, 0.375, 0.0], [1 / 9, 0.0, 8 / 9]], atol=1e-6)


def test_max_influences_in_yaml_gives_one_bone_per_vertex(tmp_path):
    app = two_bone_scene(tmp_path, [[0.3, -0.2, 0.0], [0.3, 0.5, 0.0], [0.3, -0.6, 0.0]], extra=", max_influences: 1")
    w = app.component("body", Skin).weights
    np.testing.assert_allclose(w, [[1, 0], [0, 1], [1, 0]], atol=1e-6)


def test_explicit_weights_are_used_and_normalised(tmp_path):
    app = two_bone_scene(tmp_path, [[0.3, -0.2, 0.0], [0.3, 0.5, 0.0], [0.3, -0.6, 0.0]],
                         extra=", weights: [[1, 1], [0, 2], [3, 1]]")
    w = app.component("body", Skin).weights
    np.testing.assert_allclose(w, [[0.5, 0.5], [0, 1], [0.75, 0.25]], atol=1e-6)


# ---- the top-k layout ------------------------------------------------------------------------
def test_top_influences_are_the_non_zero_bones_in_order_padded_with_the_last():
    w = np.array([[0.0, 0.5, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0], [0.1, 0.2, 0.3, 0.4]], np.float32)
    bones, weights = top_influences(w)
    assert bones.dtype == np.int32 and weights.dtype == np.float32 and bones.shape == (3, 4)
    np.testing.assert_array_equal(bones, [[1, 3, 3, 3], [0, 0, 0, 0], [0, 1, 2, 3]])
    np.testing.assert_array_equal(weights, np.array([[0.5, 0.5, 0, 0], [1, 0, 0, 0], [0.1, 0.2, 0.3, 0.4]], np.float32))
    assert top_influences(w[:2])[0].shape == (2, 2), "k is the most any row has"
    assert top_influences(np.full((2, 5), 0.2, np.float32)) is None, "5 influences take the dense layout"


def _random_skin(vertices, bones, influences, general, seed=1):
    """Rest points and normals, (V, k) bones and weights, and (B, 4, 4) K with its normal matrices
    (scaled bones when ``general``: their inverse transposes differ from the rotations)."""
    rng = np.random.default_rng(seed)
    rest = rng.uniform(-1, 1, (vertices, 3)).astype(np.float32)
    normals = rng.normal(size=(vertices, 3)).astype(np.float32)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    columns = np.sort(np.argsort(rng.random((vertices, bones)), axis=1)[:, :influences], axis=1).astype(np.int32)
    weights = rng.random((vertices, influences)).astype(np.float32) + np.float32(0.05)
    weights /= weights.sum(axis=1, keepdims=True)
    scale = rng.uniform(0.5, 2.0, (bones, 3)) if general else np.ones((bones, 3))
    k = math3d.compose(rng.uniform(-1, 1, (bones, 3)), rng.uniform(-90, 90, (bones, 3)), scale)
    nk = np.linalg.inv(k[:, :3, :3]).transpose(0, 2, 1)
    return rest, normals, columns, weights, k, nk


def _dense_formula(rest, normals, columns, weights, k, nk):
    """P = sum_b w_b K_b P0, N = normalise(sum_b w_b N_b N0) with dense (V, B) weights, in float64."""
    dense = np.zeros((len(rest), len(k)))
    np.add.at(dense, (np.arange(len(rest))[:, None], columns), weights.astype(np.float64))
    p = np.einsum("vb,bij,vj->vi", dense, k[:, :3, :3], rest.astype(np.float64)) + dense @ k[:, :3, 3]
    n = np.einsum("vb,bij,vj->vi", dense, nk, normals.astype(np.float64))
    return p, n / np.linalg.norm(n, axis=1, keepdims=True)


def _blend(data):
    """The compiled top-k loop's positions and normals (systems/skinning/deform.py's blend_top_k)."""
    rest, normals, columns, weights, k, nk = data
    positions, out_normals = np.empty_like(rest), np.empty_like(normals)
    skinning.blend_top_k(k, nk, columns, weights, rest, normals, positions, out_normals)
    return positions, out_normals


def _dense_blend(data):
    """The same through the dense product, skinning.blend."""
    rest, normals, columns, weights, k, nk = data
    dense = np.zeros((len(rest), len(k)), np.float32)
    dense[np.arange(len(rest))[:, None], columns] = weights
    rest_h = np.ones((4, len(rest)), np.float32)
    rest_h[:3] = rest.T
    positions, out_normals = np.empty_like(rest), np.empty_like(normals)
    skinning.blend(k, nk, np.ascontiguousarray(dense.T), rest_h, np.ascontiguousarray(normals.T),
                   skinning.BlendBuffers(len(rest)), positions, out_normals)
    return positions, out_normals


@pytest.mark.parametrize("general", [False, True], ids=["rigid", "scaled"])
@pytest.mark.parametrize("influences", [1, 2, 4])
def test_top_k_blend_matches_the_dense_formula(general, influences):
    data = _random_skin(3000, 16, influences, general)
    positions, normals = _blend(data)
    expected_positions, expected_normals = _dense_formula(*data)
    np.testing.assert_allclose(positions, expected_positions, atol=2e-6, err_msg="positions")
    np.testing.assert_allclose(normals, expected_normals, atol=2e-6, err_msg="normals")


@pytest.mark.parametrize("general", [False, True], ids=["rigid", "scaled"])
def test_the_compiled_loop_and_the_dense_product_agree_to_a_few_ulps(general):
    data = _random_skin(5000, 16, 4, general)
    (p1, n1), (p2, n2) = _dense_blend(data), _blend(data)
    for a, b, what in ((p1, p2, "positions"), (n1, n2, "normals")):
        # other sums and fused multiply-adds: a few roundings of the largest term (|P| < 3 m) apart
        np.testing.assert_allclose(a, b, rtol=0, atol=4 * np.finfo(np.float32).eps * 3, err_msg=what)


HASH_BLEND = """
import hashlib, sys
sys.path.insert(0, {tests!r})
from test_skinning import _blend, _random_skin
p, n = _blend(_random_skin(30_000, 16, 4, general=True))
print(hashlib.sha256(p.tobytes() + n.tobytes()).hexdigest())
"""


def test_the_compiled_loop_is_bit_identical_across_runs_and_thread_counts():
    p, n = _blend(_random_skin(30_000, 16, 4, general=True))
    here = hashlib.sha256(p.tobytes() + n.tobytes()).hexdigest()
    code = HASH_BLEND.format(tests=str(Path(__file__).resolve().parent))
    for threads in ("1", "2"):
        env = {**os.environ, "NUMBA_NUM_THREADS": threads, "OMP_NUM_THREADS": threads,
               "OPENBLAS_NUM_THREADS": threads}
        result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
        assert result.returncode == 0, result.stderr
        assert result.stdout.split()[-1] == here, f"{threads} thread(s) gave other bits than this process"


FIVE_BONES = """
entities:
  - name: body
    mesh: {{vertices: [[0.1, 0.2, 0.0], [0.0, 0.5, 0.3], [-0.2, 0.1, 0.1]], faces: [[0, 1, 2]]}}
    skin: {{bones: [a, b, c, d, e], weights: [[1, 2, 3, 4, 5], [5, 4, 3, 2, 1], [1, 0, 0, 0, 1]] {extra}}}
    children:
      - {{name: a, bone: {{}}, variation: {{rotation: {{times: [0, 1], points: [[0, 0, 0], [0, 0, 0], [0, 0, 40], [0, 0, 40]]}}}}}}
      - {{name: b, bone: {{}}, transform: {{translation: [0.2, 0, 0]}}}}
      - {{name: c, bone: {{}}, variation: {{translation: {{times: [0, 1], points: [[0, 0, 0], [0, 0, 0], [0, 1, 0], [0, 1, 0]]}}}}}}
      - {{name: d, bone: {{}}, variation: {{rotation: {{times: [0, 1], points: [[0, 0, 0], [0, 0, 0], [30, 0, 0], [30, 0, 0]]}}}}}}
      - {{name: e, bone: {{}}, variation: {{scale: {{times: [0, 1], points: [[1, 1, 1], [1, 1, 1], [2, 1, 1], [2, 1, 1]]}}}}}}
"""


@pytest.mark.parametrize("extra, layout", [("", "dense"), (", max_influences: 4", "top-k")])
def test_a_skin_with_more_than_four_influences_takes_the_dense_path(tmp_path, monkeypatch, extra, layout):
    monkeypatch.setattr(skinning, "COMPILED_FROM", 0)  # a big skin's choice, on 3 vertices
    app = load(tmp_path, FIVE_BONES.format(extra=extra))
    skin = app.component("body", Skin)
    app.advance_to(1.0)
    assert (skin.influence_bones is None) == (layout == "dense"), f"expected the {layout} layout"
    if layout == "top-k":
        assert skin.influence_bones.shape == (3, 4) and skin.weights_t is None
    # the same deformation from the dense formula of the skin's (normalised, kept) weights
    bones = [app.component(name, Bone) for name in "abcde"]
    k = np.array([b.m @ b.m0_inv for b in bones])
    nk = np.linalg.inv(k[:, :3, :3]).transpose(0, 2, 1)
    columns = np.tile(np.arange(5, dtype=np.int32), (3, 1))
    positions, normals = _dense_formula(skin.rest_positions, skin.rest_normals, columns, skin.weights, k, nk)
    np.testing.assert_allclose(skin.positions, positions, atol=1e-5)
    np.testing.assert_allclose(skin.normals, normals, atol=1e-5)
    assert np.abs(skin.positions - skin.rest_positions).max() > 0.1, "the bones should have moved the skin"


def test_a_skin_takes_the_compiled_loop_from_compiled_from_vertices(monkeypatch):
    small = App().load(SCENES / "mocap.yaml")
    small.advance_to(1.3)
    monkeypatch.setattr(skinning, "COMPILED_FROM", 0)
    compiled = App().load(SCENES / "mocap.yaml")
    compiled.advance_to(1.3)
    for name in ("torso", "left_leg", "head"):
        a, b = small.component(name, Skin), compiled.component(name, Skin)
        assert a.influence_bones is None and a.weights_t is not None, f"{name}: a small skin keeps the dense product"
        assert b.influence_bones is not None and b.weights_t is None, f"{name}: at most 4 influences: the top-k loop"
        np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(a.normals, b.normals, rtol=0, atol=1e-6, err_msg=name)


# ---- pose and bone matrices -------------------------------------------------------------------
@pytest.mark.parametrize("scene", ["skin_box.yaml", "skin_slide.yaml", "mocap.yaml"])
def test_pose_inverse_times_pose_is_identity(scene):
    app = App().load(SCENES / scene)
    bones = [app.try_component(e, Bone) for e in app.names.values()]
    bones = [b for b in bones if b is not None]
    assert bones
    for bone in bones:
        np.testing.assert_allclose(bone.m0_inv @ bone.m0, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(bone.nm0_inv @ bone.nm, np.eye(3), atol=1e-12)  # at t = 0, nm is the pose's
    app.advance_to(0.77)
    for bone in bones:
        np.testing.assert_allclose(bone.m_inv @ bone.m, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(bone.nm, np.linalg.inv(bone.m[:3, :3]).T, atol=1e-12)


def test_bone_matrix_is_world_times_size_and_a_child_follows_its_parent(tmp_path):
    app = load(tmp_path, """
entities:
  - name: root
    transform: {translation: [1, 0, 0]}
    bone: {size: [0.2, 2, 0.3]}
    variation:
      rotation: {times: [0, 1], points: [[0, 0, 0], [0, 0, 30], [0, 0, 60], [0, 0, 90]]}
    children:
      - name: child
        transform: {translation: [0, 2, 0]}
        bone: {size: [0.1, 1, 0.1]}
""")
    app.advance_to(1.0)
    root, child = app.component("root", Bone), app.component("child", Bone)
    c, s = 0.0, 1.0  # rotation of 90 degrees about z
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    np.testing.assert_allclose(root.m[:3, :3], rz @ np.diag([0.2, 2, 0.3]), atol=1e-12)
    np.testing.assert_allclose(root.m[:3, 3], [1, 0, 0], atol=1e-12)
    # the child's joint sits at the parent's frame applied to (0, 2, 0), unscaled by the parent's size
    np.testing.assert_allclose(child.m[:3, 3], [1 - 2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(child.m[:3, :3], rz @ np.diag([0.1, 1, 0.1]), atol=1e-12)


# ---- skinning motion --------------------------------------------------------------------------
def test_translating_bone_moves_vertices_rigidly():
    app = App().load(SCENES / "skin_slide.yaml")
    skin = app.component("cube", Skin)
    np.testing.assert_allclose(skin.positions, skin.rest_positions, atol=1e-6)
    start = app.component("slider", Bone).m[:3, 3].copy()
    for t in (0.5, 2.0, 3.3):
        app.advance_to(t)
        shift = app.component("slider", Bone).m[:3, 3] - start
        assert np.linalg.norm(shift) > 0.1
        np.testing.assert_allclose(skin.positions, skin.rest_positions + shift, atol=1e-5,
                                   err_msg=f"t={t}: every vertex should move by the bone's shift")
        np.testing.assert_allclose(skin.normals, skin.rest_normals, atol=1e-6)


def _loop_skinning(rest, rest_normals, sizes, pose, now, max_distance):
    """Independent per-vertex LBS with general inverses: weights by the falloff of docs/architecture.md, then
    P = sum w_b M_b M0_b^-1 P0 and N = normalise(sum w_b (M_b M0_b^-1)^-T N0)."""
    positions, normals, weights = [], [], []
    for p, n in zip(rest.astype(float), rest_normals.astype(float)):
        d = []
        for size, m0 in zip(sizes, pose):
            local = np.linalg.inv(m0) @ np.append(p, 1.0)
            e = local[1] - min(max(local[1], 0.0), 1.0)
            d.append(math.sqrt((size[0] * local[0]) ** 2 + (size[2] * local[2]) ** 2 + (size[1] * e) ** 2))
        w = [max_distance - di if di < max_distance else 0.0 for di in d]
        if sum(w) == 0:
            w = [1.0 if i == int(np.argmin(d)) else 0.0 for i in range(len(d))]
        w = [wi / sum(w) for wi in w]
        q, k = np.zeros(3), np.zeros(3)
        for wi, m0, m in zip(w, pose, now):
            skinning = m @ np.linalg.inv(m0)
            q += wi * (skinning @ np.append(p, 1.0))[:3]
            k += wi * (np.linalg.inv(skinning[:3, :3]).T @ n)
        positions.append(q)
        normals.append(k / np.linalg.norm(k))
        weights.append(w)
    return np.array(positions), np.array(normals), np.array(weights)


def _rz(degrees):
    a = math.radians(degrees)
    m = np.eye(4)
    m[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return m


@pytest.mark.parametrize("t, angle", [(1.0, 57.29578 / 2), (2.0, 57.29578), (3.5, 57.29578 * (0.25 ** 3 + 3 * 0.25 ** 2 * 0.75))])
def test_rotating_bone_bends_the_box_as_the_formula_says(t, angle):
    app = App().load(SCENES / "skin_box.yaml")
    skin = app.component("body", Skin)
    app.advance_to(t)
    size = np.diag([0.1, 2.0, 0.1, 1.0])
    lower = np.eye(4)
    lower[1, 3] = -2.0
    pose = [lower @ size, size]
    now = [lower @ size, _rz(angle) @ size]
    positions, normals, weights = _loop_skinning(skin.rest_positions, skin.rest_normals, [(0.1, 2, 0.1)] * 2,
                                                 pose, now, 1.0)
    np.testing.assert_allclose(skin.weights, weights, atol=1e-6)
    np.testing.assert_allclose(skin.positions, positions, atol=1e-5)
    np.testing.assert_allclose(skin.normals, normals, atol=1e-5)
    moved = np.linalg.norm(skin.positions - skin.rest_positions, axis=1)
    assert moved.max() > 0.2, "the upper half should swing away"
    assert np.all(moved[skin.rest_positions[:, 1] < -1.0] < 1e-6), "the lower half stays put"


@pytest.mark.parametrize("scene, name", [("skin_box.yaml", "body"), ("mocap.yaml", "left_leg"), ("mocap.yaml", "torso")])
def test_normals_stay_unit_length(scene, name):
    app = App().load(SCENES / scene)
    skin = app.component(name, Skin)
    for t in (0.0, 0.6, 1.3, 1.9):
        app.advance_to(t)
        np.testing.assert_allclose(np.linalg.norm(skin.normals, axis=1), 1.0, atol=1e-5)


def test_skin_on_a_moved_entity_works_in_skin_space(tmp_path):
    # the same bend with the whole body placed elsewhere gives the same skin-space result
    plain = App().load(SCENES / "skin_box.yaml")
    text = re.sub(r"  - name: body\n(    transform: .*\n)?",  # replace the body's placement, or add one
                  "  - name: body\n    transform: {translation: [3, 1, -2], rotation: [20, 30, 40], scale: [1, 2, 1]}\n",
                  (SCENES / "skin_box.yaml").read_text())
    moved = load(tmp_path, text)
    for app in (plain, moved):
        app.advance_to(1.5)
    a, b = plain.component("body", Skin), moved.component("body", Skin)
    np.testing.assert_allclose(a.weights, b.weights, atol=1e-6)
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-5)
    np.testing.assert_allclose(a.normals, b.normals, atol=1e-5)


@pytest.mark.parametrize("squash", ["[1, 0, 1]", "[0, 0, 0]"])
def test_skin_scaled_to_zero_keeps_its_skin_space_shape(tmp_path, cli, squash):
    # animators hide things by scaling them to 0: the bones are children of the skin, so in
    # skin space the bend is the same as unscaled (K_b = G_b(t) G_b(0)^-1 never needs W^-1)
    plain = App().load(SCENES / "skin_box.yaml")
    text = (SCENES / "skin_box.yaml").read_text().replace(
        "    skin: {bones: [lower, upper], max_distance: 1}\n",
        "    skin: {bones: [lower, upper], max_distance: 1}\n"
        f"    variation: {{scale: {{times: [0, 1], points: [[1, 1, 1], [1, 1, 1], {squash}, {squash}]}}}}\n")
    squashed = load(tmp_path, text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no divide-by-zero or invalid-value warnings either
        for app in (plain, squashed):
            app.advance_to(1.5)
    a, b = plain.component("body", Skin), squashed.component("body", Skin)
    assert np.isfinite(b.positions).all() and np.isfinite(b.normals).all()
    np.testing.assert_allclose(b.positions, a.positions, atol=1e-5)
    np.testing.assert_allclose(b.normals, a.normals, atol=1e-5)
    assert np.abs(b.positions - b.rest_positions).max() > 0.2, "still bent by the upper bone"
    path = tmp_path / "scene.yaml"
    for extra in ([], ["--json"]):
        result = cli("inspect", str(path), "--time", "1.5", *extra)
        assert result.returncode == 0 and result.stderr == "", result.stderr
    np.testing.assert_allclose(json.loads(result.stdout)["entities"]["body"]["skin"]["positions"], a.positions, atol=1e-5)


def test_restart_returns_bones_and_skin_to_pose():
    app = App().load(SCENES / "skin_box.yaml")
    app.advance_to(2.0)
    assert np.abs(app.component("body", Skin).positions - app.component("body", Skin).rest_positions).max() > 0.5
    app.restart()
    skin = app.component("body", Skin)
    np.testing.assert_allclose(skin.positions, skin.rest_positions, atol=1e-6)


# ---- inspect and errors -----------------------------------------------------------------------
def test_inspect_json_has_skin_positions_normals_weights():
    from ecs_anim.inspect import state

    app = App().load(SCENES / "skin_box.yaml")
    app.advance_to(1.0)
    data = json.loads(json.dumps(state(app)))
    skin = data["entities"]["body"]["skin"]
    v = len(app.component("body", Skin).rest_positions)
    assert np.array(skin["positions"]).shape == (v, 3) and np.array(skin["normals"]).shape == (v, 3)
    assert np.array(skin["weights"]).shape == (v, 2)
    np.testing.assert_allclose(skin["positions"], app.component("body", Skin).positions, atol=1e-6)


def test_unknown_bone_name_is_a_located_error_with_a_suggestion(tmp_path):
    text = (SCENES / "skin_box.yaml").read_text().replace("bones: [lower, upper]", "bones: [lower, uper]")
    with pytest.raises(SceneError) as err:
        load(tmp_path, text)
    message = str(err.value)
    line = next(i for i, l in enumerate(text.splitlines(), 1) if "uper]" in l)
    assert f"scene.yaml:{line}:" in message and "'uper'" in message and "did you mean 'upper'" in message


def test_wrong_weight_rows_and_columns_are_located_errors(tmp_path):
    with pytest.raises(SceneError, match="weights has 2 rows but the mesh has 3 vertices"):
        two_bone_scene(tmp_path, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], extra=", weights: [[1, 0], [0, 1]]")
    with pytest.raises(SceneError, match=r"skin.weights\[1\]: expected a row of 2 numbers"):
        two_bone_scene(tmp_path, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], extra=", weights: [[1, 0], [0, 1, 0], [1, 0]]")
    with pytest.raises(SceneError, match="must not be negative"):
        two_bone_scene(tmp_path, [[0, 0, 0], [1, 0, 0], [0, 1, 0]], extra=", weights: [[1, 0], [-1, 2], [1, 0]]")


def test_skin_needs_a_mesh_and_bones_need_bone(tmp_path):
    with pytest.raises(SceneError) as err:
        load(tmp_path, """
entities:
  - name: body
    skin: {bones: [arm]}
    children:
      - {name: arm}
""")
    assert "needs a mesh" in str(err.value) and "entity 'arm' has no bone" in str(err.value)


# The bind-pose trap (docs/scene-format.md, skin: bind pose): a YAML skin binds to its bones'
# pose at t = 0; a bone keyed away from its rest (transform:) there gets a note.

SWING = """
entities:
  - name: arm
    mesh: {{primitive: box, size: [1, 4, 1]}}
    skin: {{bones: [upper], weights: [{weights}]}}
    children:
      - name: shoulder
        {shoulder}
        children:
          - name: upper
            {transform}
            bone: {{size: [0.1, 2, 0.1]}}
            variation:
              rotation: {{keys: [[0, [0, 0, {start}]], [1, [0, 0, -30]]], interpolation: linear}}
"""


def swing(write_scene, start=30, transform="", shoulder="transform: {}", vertices=24):
    return write_scene(SWING.format(start=start, transform=transform, shoulder=shoulder,
                                    weights=", ".join(["[1]"] * vertices)))


def test_a_bone_keyed_away_from_rest_at_time_0_gets_a_note_naming_skin_bone_and_fix(write_scene, cli):
    path = swing(write_scene)
    result = cli("validate", path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"{path}: ok (3 entities")
    notes = [line for line in result.stdout.splitlines() if line.startswith("note: ")]
    assert notes == [
        "note: entity 'arm': skin: bone 'upper' is keyed at t = 0 to rotation [0, 0, 30] where its rest "
        "(transform:) is [0, 0, 0]; the skin binds to its bones' pose at t = 0, so the mesh is undeformed in "
        "that pose and moves by the bone's motion from it, not from its rest (a swing through the rest bends "
        "it twice as far). Key 'upper' at its rest at t = 0, or, if the mesh is modelled around the t = 0 "
        "pose, make that its rest: transform: {rotation: [0, 0, 30]}"]
    inspected = cli("inspect", path, "--time", "1", "--json")
    assert inspected.returncode == 0
    assert notes[0] in inspected.stderr.splitlines(), "inspect prints the note on stderr"
    state = json.loads(inspected.stdout)  # and the state on stdout stays JSON
    # what the note warns of: the bone shows -30 degrees from its rest, the mesh (every vertex
    # on that bone) turned by -60, the motion from the t = 0 pose
    rest = load_positions(cli, swing(write_scene, start=0, transform="transform: {rotation: [0, 0, 30]}"), 0.0)
    turn = math.radians(-60)
    rz = np.array([[math.cos(turn), -math.sin(turn), 0], [math.sin(turn), math.cos(turn), 0], [0, 0, 1]])
    np.testing.assert_allclose(np.asarray(state["entities"]["arm"]["skin"]["positions"]), rest @ rz.T, atol=1e-5)


def load_positions(cli, path, t):
    result = cli("inspect", path, "--time", str(t), "--json")
    assert result.returncode == 0, result.stderr
    return np.asarray(json.loads(result.stdout)["entities"]["arm"]["skin"]["positions"])


@pytest.mark.parametrize("fix", ["keyed at rest at t = 0", "the t = 0 pose made the rest"])
def test_either_fix_the_note_names_silences_it(write_scene, cli, fix):
    path = (swing(write_scene, start=0) if fix == "keyed at rest at t = 0"
            else swing(write_scene, transform="transform: {rotation: [0, 0, 30]}"))
    result = cli("validate", path)
    assert result.returncode == 0 and "note:" not in result.stdout, result.stdout


def test_an_entity_keyed_between_the_skin_and_its_bone_is_named_with_the_bone_it_moves(write_scene, cli):
    shoulder = "variation: {translation: {keys: [[0, [0, 0.5, 0]], [1, [0, 0, 0]]]}}"
    result = cli("validate", swing(write_scene, start=0, shoulder=shoulder))
    assert result.returncode == 0
    assert ("note: entity 'arm': skin: entity 'shoulder' (it moves bone 'upper') is keyed at t = 0 to "
            "translation [0, 0.5, 0] where its rest (transform:) is [0, 0, 0];") in result.stdout


def test_no_shipped_scene_has_a_bind_note(cli):
    for name in ("skin_box", "skin_slide", "showcase", "mocap", "gltf_character"):
        result = cli("validate", SCENES / f"{name}.yaml")
        assert result.returncode == 0 and "binds to its bones' pose" not in result.stdout, (name, result.stdout)
