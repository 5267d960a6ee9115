"""IK: the solvers against triangles worked by hand, and IKSystem on scene chains.

A 3-4-5 triangle: bones of 3 m and 4 m reaching a target 5 m away bend by the law of cosines,
cos A = (3^2 + 5^2 - 4^2) / (2 * 3 * 5) = 0.6 at the root, so the middle joint sits at
3 (0.6 u + 0.8 v) for u towards the target and v towards the pole.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from ecs_anim import App
from ecs_anim.components.transform_table import TransformTable
from ecs_anim.errors import SceneError
from ecs_anim.systems.animation.ik import solve_fabrik, solve_two_bone


def test_two_bone_on_a_3_4_5_triangle():
    a, b, c = np.zeros((1, 3)), np.array([[0.0, 3.0, 0.0]]), np.array([[0.0, 7.0, 0.0]])
    middle, end = solve_two_bone(a, b, c, np.array([[5.0, 0.0, 0.0]]), pole=np.array([[0.0, 5.0, 0.0]]))
    np.testing.assert_allclose(middle, [[1.8, 2.4, 0.0]], atol=1e-12)
    np.testing.assert_allclose(end, [[5.0, 0.0, 0.0]], atol=1e-12)
    # no pole: the plane through the root, the target and the current middle joint
    middle, _ = solve_two_bone(a, b, c, np.array([[5.0, 0.0, 0.0]]))
    np.testing.assert_allclose(middle, [[1.8, 2.4, 0.0]], atol=1e-12)
    # a target along the straight chain leaves no plane: it bends towards bend (+z)
    middle, end = solve_two_bone(a, b, c, np.array([[0.0, 5.0, 0.0]]), bend=np.array([[0.0, 0.0, 1.0]]))
    np.testing.assert_allclose(middle, [[0.0, 1.8, 2.4]], atol=1e-12)
    np.testing.assert_allclose(end, [[0.0, 5.0, 0.0]], atol=1e-12)


def test_two_bone_out_of_reach_is_straight_towards_the_target():
    a, b, c = np.zeros((2, 3)), np.array([[0.0, 3.0, 0.0]] * 2), np.array([[0.0, 7.0, 0.0]] * 2)
    targets = np.array([[10.0, 0.0, 0.0], [0.0, -6.0, 8.0]])  # 10 m away, both
    middle, end = solve_two_bone(a, b, c, targets, pole=np.array([[0.0, 5.0, 0.0]] * 2))
    direction = targets / 10.0
    np.testing.assert_allclose(middle, 3 * direction, atol=1e-12)
    np.testing.assert_allclose(end, 7 * direction, atol=1e-12)


def test_fabrik_reaches_and_keeps_lengths_or_stretches_out():
    points = np.array([[[0.0, k, 0.0] for k in range(5)]] * 2)  # four bones of 1 m up y
    targets = np.array([[2.0, 2.0, 0.5], [0.0, 0.0, 10.0]])
    out = solve_fabrik(points, targets, iterations=100, tolerance=1e-7)
    assert np.linalg.norm(out[0, -1] - targets[0]) < 1e-4
    np.testing.assert_allclose(np.linalg.norm(np.diff(out, axis=1), axis=-1), 1.0, atol=1e-9)
    np.testing.assert_allclose(out[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(out[1], [[0, 0, k] for k in range(5)], atol=1e-12)  # straight towards (0, 0, 10)


ARM = """
duration: 1
entities:
  - name: ball
    transform: {{translation: [0, 0, 5]}}
    variation: {{translation: {{keys: [[0, [0, 0, 5]], [1, [4, 0, 3]]], interpolation: linear}}}}
  - name: rig
    transform: {{translation: [1, 0.5, 0]}}
    ik: [{chain}]
    children:
      - name: upper
        transform: {{{rotation}}}
        children:
          - name: lower
            transform: {{translation: [0, 3, 0]}}
            children:
              - name: hand
                transform: {{translation: [0, 4, 0]}}
"""


def world(app, name):
    table = app.resource(TransformTable)
    return table.world[table.row(app.entity(name))].copy()


@pytest.mark.parametrize("rotation", ["rotation: [0, 0, 0]", "orientation: [0, 0, 0, 1]"], ids=["euler", "quaternion"])
def test_a_scene_chain_reaches_a_point_within_1e4_m(write_scene, rotation):
    chain = "{bones: [upper, lower, hand], target: [5, 0, 0], pole: [0, 5, 0]}"
    app = App().load(write_scene(ARM.format(chain=chain, rotation=rotation)))
    rig = np.array([1.0, 0.5, 0.0])  # point targets and poles are in the rig's space
    assert np.linalg.norm(world(app, "hand")[:3, 3] - (rig + [5, 0, 0])) < 1e-4
    np.testing.assert_allclose(world(app, "lower")[:3, 3], rig + [1.8, 2.4, 0.0], atol=1e-9)
    app.step(3)  # solved again from the animated pose every step: the same
    assert np.linalg.norm(world(app, "hand")[:3, 3] - (rig + [5, 0, 0])) < 1e-4


def test_an_unreachable_target_gives_the_chain_fully_extended_towards_it(write_scene):
    chain = "{bones: [upper, lower, hand], target: [0, -20, 0], pole: [0, 0, 5]}"
    app = App().load(write_scene(ARM.format(chain=chain, rotation="rotation: [0, 0, 30]")))
    rig = np.array([1.0, 0.5, 0.0])
    np.testing.assert_allclose(world(app, "lower")[:3, 3], rig + [0, -3, 0], atol=1e-9)
    np.testing.assert_allclose(world(app, "hand")[:3, 3], rig + [0, -7, 0], atol=1e-9)


def test_an_entity_target_is_followed_as_it_moves(write_scene):
    chain = "{bones: [upper, lower, hand], target: ball}"
    app = App().load(write_scene(ARM.format(chain=chain, rotation="rotation: [0, 0, 10]")))
    for t in (0.0, 0.5, 1.0):
        app.advance_to(t)
        assert np.linalg.norm(world(app, "hand")[:3, 3] - world(app, "ball")[:3, 3]) < 1e-4, t


def test_a_weight_curve_blends_the_local_rotations(write_scene):
    """weight 0.5: each bone's local rotation is slerp(animated, solved, 0.5) (scipy)."""
    quaternions = {}
    for weight in (0, 1, 0.5):
        chain = f"{{bones: [upper, lower, hand], target: [4, 1, 1], weight: {weight}}}"
        app = App().load(write_scene(ARM.format(chain=chain, rotation="orientation: [0, 0, 0.258819, 0.965926]"),
                                     f"w{weight}.yaml"))
        table = app.resource(TransformTable)
        quaternions[weight] = [table.column("orientation")[table.row(app.entity(n))].copy()
                               if n == "upper" else Rotation.from_euler("XYZ", table.trs[table.row(app.entity(n)), 1],
                                                                        degrees=True).as_quat() for n in ("upper", "lower")]
    for k in range(2):
        halfway = Slerp([0, 1], Rotation.from_quat([quaternions[0][k], quaternions[1][k]]))(0.5)
        assert (halfway.inv() * Rotation.from_quat(quaternions[0.5][k])).magnitude() < 1e-9


NESTED = """
entities:
  - name: rig
    ik:
      - {bones: [s0, s1, s2, s3], solver: fabrik, target: [1, 2.5, 0], iterations: 200, tolerance: 1e-8}
      - {bones: [arm, fore, hand], target: [1.8, 3.0, 0.5]}
    children:
      - name: s0
        children:
          - name: s1
            transform: {translation: [0, 1, 0]}
            children:
              - name: s2
                transform: {translation: [0, 1, 0]}
                children:
                  - name: s3
                    transform: {translation: [0, 1, 0]}
                    children:
                      - name: arm
                        transform: {translation: [0.2, 0, 0]}
                        children:
                          - name: fore
                            transform: {translation: [0.6, 0, 0]}
                            children:
                              - name: hand
                                transform: {translation: [0.6, 0, 0]}
"""


def test_a_chain_below_another_is_solved_after_it(write_scene):
    app = App().load(write_scene(NESTED))
    assert np.linalg.norm(world(app, "s3")[:3, 3] - [1, 2.5, 0]) < 1e-4
    # 0.93 m from where the spine put the arm (1.2, 2.5, 0): in reach of its 1.2 m, not of where it was
    assert np.linalg.norm(world(app, "hand")[:3, 3] - [1.8, 3.0, 0.5]) < 1e-4


LEG = """
duration: 1
entities:
  - name: body
    variation: {translation: {keys: [[0, [0, 0, 0]], [1, [0, -0.3, 0]]], interpolation: linear}}
    ik: [{bones: [thigh, shin, ankle], floor: 0, end: keep}]
    children:
      - name: thigh
        transform: {translation: [0, 1, 0], rotation: [180, 0, 0]}
        children:
          - name: shin
            transform: {translation: [0, 0.45, 0], rotation: [-10, 0, 0]}
            children:
              - name: ankle
                transform: {translation: [0, 0.45, 0], rotation: [10, 0, 0]}
"""


def test_foot_ik_keeps_the_ankle_at_its_rest_height_above_the_floor(write_scene):
    """The body sinks 30 cm over a second; the ankle (rest height 1 - 0.45 - 0.45 cos 10 deg)
    stays at that height while the knee bends, and the thigh and shin keep their lengths."""
    app = App().load(write_scene(LEG))
    rest = 1 - 0.45 - 0.45 * np.cos(np.radians(10))
    for t in (0.0, 0.3, 0.6, 1.0):
        app.advance_to(t)
        ankle, shin, thigh = (world(app, n)[:3, 3] for n in ("ankle", "shin", "thigh"))
        assert abs(ankle[1] - rest) < 1e-6, t
        np.testing.assert_allclose([np.linalg.norm(shin - thigh), np.linalg.norm(ankle - shin)], 0.45, atol=1e-9)
    assert world(app, "thigh")[1, 3] == pytest.approx(0.7)


@pytest.mark.parametrize("chain, message", [
    ("{bones: [upper, lower, hand]}", "a chain reaches for a target: (a point or an entity) or stays above a floor:"),
    ("{bones: [upper, hand], target: [1, 0, 0], solver: two_bone}", "the two_bone solver takes 3 bones"),
    ("{bones: [upper, lowr, hand], target: [1, 0, 0]}", "bone 'lowr' is neither a bone"),
    ("{bones: [upper, hand, lower], target: [1, 0, 0]}", "'hand' is not a child of 'upper'"),
    ("{bones: [upper, lower, hand], target: bal}", "target 'bal' is no entity (did you mean 'ball'?)"),
])
def test_bad_chains_are_located_errors(write_scene, chain, message):
    with pytest.raises(SceneError) as caught:
        App().load(write_scene(ARM.format(chain=chain, rotation="rotation: [0, 0, 0]")))
    assert message in str(caught.value) and "scene.yaml:" in str(caught.value), str(caught.value)
