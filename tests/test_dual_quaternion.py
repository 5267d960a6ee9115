"""Dual-quaternion skinning (``skin: {method: dual_quaternion}``, Blender's Preserve Volume):
the skinned vertices against the formula of Kavan et al. (2008), written here vertex by vertex
with Hamilton products and scipy's quaternions, and the volume it keeps where linear blend
pinches (scenes/skin_box.yaml: the left box linear, the right one dual-quaternion)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ecs_anim import App
from ecs_anim.components.mesh import Mesh
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import Transform
from conftest import ROOT


def _mul(a, b):
    """Hamilton product of quaternions (w, x, y, z)."""
    aw, av, bw, bv = a[0], np.asarray(a[1:]), b[0], np.asarray(b[1:])
    return np.r_[aw * bw - av @ bv, aw * bv + bw * av + np.cross(av, bv)]


def _conj(q):
    return np.r_[q[0], -np.asarray(q[1:])]


def _reference(motions, weights, rest, rest_normals):
    """Kavan et al.'s DLB, one vertex at a time: each bone's rigid motion (R, t) as the dual
    quaternion (q, t q / 2), the bones taken on the side of the vertex's heaviest one, summed by
    weight and divided by the real part's length; the point then goes to q p q* + 2 q_d q*."""
    duals = []
    for m in motions:
        x, y, z, w = Rotation.from_matrix(m[:3, :3]).as_quat()  # scipy: scalar last
        q = np.r_[w, x, y, z]
        duals.append((q, 0.5 * _mul(np.r_[0.0, m[:3, 3]], q)))
    positions, normals = [], []
    for p, n, row in zip(rest, rest_normals, weights):
        pivot = duals[int(np.argmax(row))][0]
        real, dual = np.zeros(4), np.zeros(4)
        for (q, d), w in zip(duals, row):
            side = 1.0 if q @ pivot >= 0 else -1.0
            real, dual = real + side * w * q, dual + side * w * d
        length = np.linalg.norm(real)
        real, dual = real / length, dual / length
        moved = _mul(_mul(real, np.r_[0.0, p]), _conj(real))[1:]
        translation = 2 * _mul(dual, _conj(real))[1:]
        positions.append(moved + translation)
        turned = _mul(_mul(real, np.r_[0.0, n]), _conj(real))[1:]
        normals.append(turned / np.linalg.norm(turned))
    return np.array(positions), np.array(normals)


def _motions(app, skin_name):
    """Each bone's motion in skin space, from the worlds: K_b = W^-1 M_b(t) M_b(0)^-1 W (the skin
    entity W does not move in these scenes; M_b(0) was recorded at load)."""
    skin_world = app.component(skin_name, Transform).world
    return [np.linalg.inv(skin_world) @ app.component(name, Transform).world @ app._rest[name] @ skin_world
            for name in app.component(skin_name, Skin).bone_names]


def _load(path):
    app = App().load(path)
    app.advance_to(0.0)
    app._rest = {name: np.linalg.inv(app.component(name, Transform).world) for name in app.names}
    return app


@pytest.mark.parametrize("time", [1.0, 2.0, 3.3])
def test_skin_box_right_box_is_kavans_formula(time):
    """At the full bend (t = 2: the upper bone turned 1 rad about z, worked out from the keys)
    and on the way (t = 1, 3.3), every vertex and normal of the right box is the reference's."""
    app = _load(ROOT / "scenes" / "skin_box.yaml")
    app.advance_to(time)
    skin = app.component("body_dq", Skin)
    motions = _motions(app, "body_dq")
    if time == 2.0:
        np.testing.assert_allclose(motions[1][:3, :3], Rotation.from_euler("z", 1.0).as_matrix(), atol=1e-6)
    expected, normals = _reference(motions, skin.weights.astype(float), skin.rest_positions, skin.rest_normals)
    np.testing.assert_allclose(skin.positions, expected, atol=2e-6)
    np.testing.assert_allclose(skin.normals, normals, atol=2e-6)


TWIST = """
entities:
  - name: arm
    mesh: {primitive: box, size: [0.4, 3, 0.4], subdivide: 3}
    skin: {bones: [root, tip], max_distance: 1.2, method: dual_quaternion}
    children:
      - name: root
        transform: {translation: [0, -1.5, 0]}
        bone: {size: [0.1, 1.5, 0.1]}
      - name: tip
        bone: {size: [0.1, 1.5, 0.1]}
        variation:   # twisted half a turn about its length while bending and sliding
          rotation: {keys: [[0, [0, 0, 0]], [1, [30, 170, 20]]]}
          translation: {keys: [[0, [0, 0, 0]], [1, [0.2, 0.3, -0.1]]]}
"""


def test_a_twisting_sliding_bone_is_kavans_formula(write_scene):
    """Rotation about all three axes (170 degrees of twist: linear blend collapses there) and a
    translation (the dual part), against the reference at three times."""
    app = _load(write_scene(TWIST))
    for t in (0.3, 0.7, 1.0):
        app.advance_to(t)
        skin = app.component("arm", Skin)
        expected, normals = _reference(_motions(app, "arm"), skin.weights.astype(float), skin.rest_positions,
                                       skin.rest_normals)
        np.testing.assert_allclose(skin.positions, expected, atol=5e-6, err_msg=f"t = {t}")
        np.testing.assert_allclose(skin.normals, normals, atol=5e-6, err_msg=f"t = {t}")


def _volume(vertices, triangles):
    """Volume enclosed by a closed triangle mesh (divergence theorem)."""
    a, b, c = (vertices[triangles[:, i]].astype(float) for i in range(3))
    return abs(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6


def test_dual_quaternions_keep_the_volume_linear_blend_loses():
    """At the full bend (t = 2) skin_box's linear box has lost over 4 % of its 4 m^3 (the pinch
    at the inner corner); the dual-quaternion box keeps it within 2 %."""
    app = _load(ROOT / "scenes" / "skin_box.yaml")
    app.advance_to(2.0)
    triangles = app.component("body", Mesh).triangles
    rest = _volume(app.component("body", Skin).rest_positions, triangles)
    linear = _volume(app.component("body", Skin).positions, triangles) / rest
    dual = _volume(app.component("body_dq", Skin).positions, triangles) / rest
    assert rest == pytest.approx(4.0, rel=1e-6)
    assert linear < 0.96, f"linear blend kept {linear:.1%} of the volume"
    assert abs(dual - 1) < 0.02, f"dual quaternions kept {dual:.1%} of the volume"
    assert abs(dual - 1) < abs(linear - 1) / 3, f"{dual:.1%} against linear blend's {linear:.1%}"


def test_a_misspelt_method_names_the_choices(write_scene):
    from ecs_anim.errors import SceneError

    path = write_scene(TWIST.replace("method: dual_quaternion", "method: dual_quaternoin"))
    with pytest.raises(SceneError) as info:
        App().load(path)
    message = str(info.value)
    assert ":4:" in message and "linear, dual_quaternion" in message and "did you mean 'dual_quaternion'" in message, message
