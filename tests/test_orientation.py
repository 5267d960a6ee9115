"""Quaternion rotation: slerp against scipy, Bezier keys normalised, the short way, Euler and
quaternion channels of one motion agreeing, inspect's two forms and the located errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from ecs_anim import App, SceneError, math3d
from ecs_anim.components.curves import Key
from ecs_anim.components.orientation import OrientationSpline
from ecs_anim.components.transform import Transform
from ecs_anim.components.variation import SplineGroup


def spline(times, quaternions, interpolation="linear", extrapolate="constant") -> OrientationSpline:
    keys = [Key(t, np.asarray(q, float)) for t, q in zip(times, quaternions)]
    return OrientationSpline.from_keys(keys, interpolation, extrapolate)


def test_linear_keys_are_scipy_slerp_to_1e9():
    rng = np.random.default_rng(11)
    times = np.array([0.0, 0.7, 1.5, 3.0, 3.2])
    rotations = Rotation.random(len(times), random_state=4)
    ours = spline(times, rotations.as_quat())  # scipy's order is [x, y, z, w] too
    t = rng.uniform(0, 3.2, 400)
    expected = Slerp(times, rotations)(t).as_matrix()
    got = math3d.quaternion_matrix(ours.evaluate(t))
    assert np.abs(got - expected).max() < 1e-9
    one = np.array([math3d.quaternion_matrix(ours.evaluate(float(x))) for x in t])
    assert np.abs(one - expected).max() < 1e-9, "float and array paths"


def test_slerp_takes_the_short_way():
    # 350 degrees about z written as the long way round: the short way is -10 degrees
    q0, q1 = [0, 0, 0, 1], Rotation.from_euler("z", 350, degrees=True).as_quat()
    q1 = -q1 if q1[3] > 0 else q1  # the representative that would go the long way
    halfway = spline([0, 1], [q0, q1]).evaluate(0.5)
    assert Rotation.from_quat(halfway).as_euler("xyz", degrees=True)[2] == pytest.approx(-5.0)


def test_bezier_keys_pass_through_the_keys_and_stay_unit():
    rotations = Rotation.from_euler("XYZ", [[0, 0, 0], [30, 60, 10], [90, 0, -45], [0, 10, 0]], degrees=True)
    ours = spline([0, 1, 2, 4], rotations.as_quat(), "bezier")
    at_keys = math3d.quaternion_matrix(ours.evaluate(np.array([0.0, 1.0, 2.0, 4.0])))
    assert np.abs(at_keys - rotations.as_matrix()).max() < 1e-12
    t = np.linspace(-1, 5, 601)
    assert np.allclose(np.linalg.norm(ours.evaluate(t), axis=1), 1.0, atol=1e-15)
    # smooth: the angle between samples 10 ms apart never jumps
    angles = (Rotation.from_quat(ours.evaluate(t[1:])) * Rotation.from_quat(ours.evaluate(t[:-1])).inv()).magnitude()
    assert angles.max() < 0.05, "no flip between neighbouring samples"


def test_cycle_and_constant_keys():
    rotations = Rotation.from_euler("z", [[0], [90], [0]], degrees=True).as_quat()
    cycle = spline([0, 1, 2], rotations, "linear", "cycle")
    assert np.allclose(math3d.quaternion_matrix(cycle.evaluate(2.5)), math3d.quaternion_matrix(cycle.evaluate(0.5)))
    step = spline([0, 1, 2], rotations, "constant")
    assert np.array_equal(step.evaluate(0.99), rotations[0]) and np.allclose(step.evaluate(1.5), rotations[1])


def test_cycle_offset_keeps_turning_by_the_keys_rotation():
    # a wheel keyed through a quarter turn about z in 1 s: at 2.5 s it has turned 225 degrees
    wheel = spline([0, 1], Rotation.from_euler("z", [[0], [90]], degrees=True).as_quat(), "linear", "cycle_offset")
    for t, degrees in [(2.5, 225), (-0.5, -45), (7.25, 652.5)]:
        expected = Rotation.from_euler("z", degrees, degrees=True).as_matrix()
        assert np.abs(math3d.quaternion_matrix(wheel.evaluate(t)) - expected).max() < 1e-12, f"t={t}"
    many = wheel.evaluate(np.array([2.5, -0.5, 7.25]))
    assert np.allclose(np.abs(np.sum(many * np.array([wheel.evaluate(x) for x in (2.5, -0.5, 7.25)]), axis=1)), 1)
    [(group, _)] = SplineGroup.of([wheel, spline([0, 1], Rotation.random(2, random_state=3).as_quat(), "linear",
                                                 "cycle_offset")])
    assert np.allclose(group.evaluate(2.5)[0], wheel.evaluate(2.5), atol=1e-15)


def test_a_group_gives_each_curve_its_own_values():
    rng = np.random.default_rng(2)
    curves = [spline([0, 1, 2], Rotation.random(3, random_state=i).as_quat(), kind)
              for i, kind in enumerate(["linear", "bezier", "constant", "linear"])]
    [(group, members)] = SplineGroup.of(curves)
    for t in [-1.0, 0.0, 0.3, 1.0, 1.7, 2.0, 3.0, *rng.uniform(0, 2, 20)]:
        for row, i in zip(group.evaluate(float(t)), members):
            assert np.allclose(row, curves[i].evaluate(float(t)), rtol=0, atol=1e-15), f"curve {i} at t={t}"


EULER_AND_QUATERNION = """
timestep_ms: 10
entities:
  - name: euler
    transform: {{translation: [1, 2, 3], scale: [1, 2, 0.5]}}
    variation:
      rotation: {{keys: {euler}, interpolation: linear}}
  - name: quaternion
    transform: {{translation: [1, 2, 3], scale: [1, 2, 0.5]}}
    variation:
      orientation: {{keys: {quaternion}, interpolation: {kind}}}
    children:
      - {{name: child, transform: {{translation: [0, 1, 0]}}}}
"""


@pytest.mark.parametrize("kind", ["linear", "bezier"])
def test_euler_and_quaternion_channels_of_one_motion_agree_at_the_keys(write_scene, kind):
    times, euler = [0, 0.5, 1.2, 2], [[0, 0, 0], [20, 80, -30], [-45, 10, 170], [10, -60, 5]]
    quaternion = Rotation.from_euler("XYZ", euler, degrees=True).as_quat()
    text = EULER_AND_QUATERNION.format(euler=[[t, e] for t, e in zip(times, euler)],
                                       quaternion=[[t, q.tolist()] for t, q in zip(times, quaternion)], kind=kind)
    app = App().load(write_scene(text))
    for t in times:
        app.advance_to(t)
        a = app.component("euler", Transform).world
        b = app.component("quaternion", Transform).world
        assert np.abs(a - b).max() < 1e-12, f"world matrices differ at the key t={t}"
        child = app.component("child", Transform).world
        assert np.allclose(child, b @ math3d.translation([0, 1, 0]), atol=1e-12), "children inherit the quaternion"


def test_inspect_json_reports_both_forms(write_scene, cli):
    path = write_scene("""
        entities:
          - {name: e, transform: {rotation: [0, 0, 90]}}
          - {name: q, transform: {orientation: [0, 0, 1, 1]}}
        """)
    result = cli("inspect", path, "--json")
    assert result.returncode == 0, result.stderr
    state = json.loads(result.stdout)["entities"]
    half = np.sqrt(0.5)
    for name in ("e", "q"):
        assert np.allclose(state[name]["rotation"], [0, 0, 90]), name
        assert np.allclose(state[name]["orientation"], [0, 0, half, half]), name
        assert np.allclose(state[name]["world"], state["e"]["world"], atol=1e-15), name
    assert state["e"]["rotation_mode"] == "euler" and state["q"]["rotation_mode"] == "quaternion"


BAD = [
    ("transform: {rotation: [0, 0, 1], orientation: [0, 0, 0, 1]}", "never both"),
    ("variation: {rotation: {keys: [[0, [0, 0, 0]], [1, [0, 0, 1]]]},"
     " orientation: {keys: [[0, [0, 0, 0, 1]], [1, [0, 0, 0, 1]]]}}", "never both"),
    ("transform: {rotation: [0, 0, 1]}\n    variation: {orientation: {keys: [[0, [0, 0, 0, 1]], [1, [0, 0, 0, 1]]]}}",
     "transform: has an Euler rotation"),
    ("transform: {orientation: [0, 0, 0, 1]}\n    variation: {rotation: {keys: [[0, [0, 0, 0]], [1, [0, 0, 1]]]}}",
     "transform: has an orientation"),
    ("variation: {orientation: {keys: [[0, [0, 0, 0, 0]], [1, [0, 0, 0, 1]]]}}", "length 0 is no rotation"),
    ("variation: {orientation: {keys: [[0, [0, 0, 0, 1]], [1, [0, 0, 0, 1]]], extrapolate: linear}}",
     "an orientation extrapolates as constant, cycle, cycle_offset"),
    ("variation: {orientation: {keys: [[0, [0, 0, 1]], [1, [0, 0, 0, 1]]]}}", "expected a list of 4 numbers"),
]


@pytest.mark.parametrize("text, message", BAD, ids=[b[1][:25] for b in BAD])
def test_rotation_errors_are_located(write_scene, text, message):
    path = write_scene(f"entities:\n  - name: arm\n    {text}\n")
    with pytest.raises(SceneError) as err:
        App().load(path)
    problems = [str(p) for p in err.value.problems]
    assert len(problems) == 1 and problems[0].startswith(f"{path}:") and message in problems[0], problems
    assert "entity 'arm'" in problems[0], problems


SKIN = """
timestep_ms: 10
entities:
  - name: arm
    mesh: {{primitive: box, size: [0.4, 2, 0.4], subdivide: 2}}
    skin: {{bones: [root, elbow], max_distance: 1.5}}
    children:
      - name: root
        transform: {{translation: [0, -1, 0]}}
        bone: {{size: [0.2, 1, 0.2]}}
        variation: {{{root}}}
        children:
          - name: elbow
            transform: {{translation: [0, 1, 0]}}
            bone: {{size: [0.2, 1, 0.2]}}
            variation: {{{elbow}}}
"""


def test_a_skin_bends_the_same_under_quaternion_and_euler_bones(write_scene):
    times, root, elbow = [0, 1, 2], [[0, 0, 0], [0, 40, 20], [10, 0, 0]], [[0, 0, 0], [0, 0, 70], [30, -20, 45]]

    def channel(name, eulers):
        if name == "rotation":
            return f"rotation: {{keys: {[[t, e] for t, e in zip(times, eulers)]}, interpolation: linear}}"
        q = Rotation.from_euler("XYZ", eulers, degrees=True).as_quat().tolist()
        return f"orientation: {{keys: {[[t, v] for t, v in zip(times, q)]}, interpolation: linear}}"

    euler = App().load(write_scene(SKIN.format(root=channel("rotation", root), elbow=channel("rotation", elbow)), "e.yaml"))
    quat = App().load(write_scene(SKIN.format(root=channel("orientation", root), elbow=channel("orientation", elbow)),
                                  "q.yaml"))
    from ecs_anim.components.skin import Skin

    for t in times:
        euler.advance_to(t)
        quat.advance_to(t)
        a, b = euler.component("arm", Skin).positions, quat.component("arm", Skin).positions
        assert np.abs(a - b).max() < 1e-5, f"skinned positions differ at the key t={t} (float32)"
    assert np.abs(a - euler.component("arm", Skin).rest_positions).max() > 0.3, "the bones did bend the skin"


def test_gltf_cubicspline_rotation_is_the_normalised_hermite_of_the_components():
    from scipy.interpolate import BPoly

    rng = np.random.default_rng(21)
    times = np.array([0.0, 0.5, 1.25])
    values = Rotation.random(3, random_state=5).as_quat()
    a, b = rng.normal(scale=0.5, size=(2, 3, 4))  # glTF in- and out-tangents, per second
    ours = OrientationSpline.from_hermite(times, values, a, b, ["bezier", "bezier"])
    for k in range(2):
        t = np.linspace(times[k], times[k + 1], 40, endpoint=False)
        raw = np.stack([BPoly.from_derivatives(times[k:k + 2], [[values[k, d], b[k, d]], [values[k + 1, d], a[k + 1, d]]])(t)
                        for d in range(4)], axis=1)
        expected = raw / np.linalg.norm(raw, axis=1, keepdims=True)
        assert np.allclose(ours.evaluate(t), expected, rtol=0, atol=1e-12), f"segment {k}"
    step = OrientationSpline.from_hermite(times, values, a, b, ["constant", "linear"])
    assert np.allclose(step.evaluate(0.49), values[0]) and np.allclose(step.evaluate(1.25), values[2])
