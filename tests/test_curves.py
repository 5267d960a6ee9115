"""Keys compiled to Bezier segments: Blender's auto-clamped handles worked by hand, linear and
constant keys, explicit handles, extrapolation modes, and the located errors of bad keys."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BPoly, CubicHermiteSpline

from ecs_anim import App, SceneError
from ecs_anim.components.curves import Key, auto_clamped_tangents, compile_keys, hermite_points
from ecs_anim.components.transform import Transform
from ecs_anim.components.variation import KeyframeBezierSpline


def curve(times, values, interpolation="bezier", extrapolate="constant", **handles) -> KeyframeBezierSpline:
    """A spline through scalar keys (values as 1-D); handles: in_i / out_i = (dt, dv)."""
    keys = [Key(t, np.atleast_1d(np.asarray(v, float)), handle_in=handles.get(f"in_{i}"),
                handle_out=handles.get(f"out_{i}")) for i, (t, v) in enumerate(zip(times, values))]
    return KeyframeBezierSpline(*compile_keys(keys, interpolation, extrapolate), extrapolate, last=keys[-1].value)


def handles(spline: KeyframeBezierSpline) -> np.ndarray:
    """(K-1, 4) control values per segment (one component)."""
    return spline.points[:, 0].reshape(-1, 4)


def test_three_keys_with_a_local_extreme_get_flat_handles():
    # keys (0, 0), (1, 2), (3, 0): key 1 is a maximum -> flat handles; the ends are flat too
    # (constant extrapolation: Blender's automatic ease in and out)
    segments = handles(curve([0, 1, 3], [0, 2, 0]))
    assert np.allclose(segments, [[0, 0, 2, 2], [2, 2, 0, 0]], atol=1e-15)
    t = np.linspace(0, 3, 3001)
    assert curve([0, 1, 3], [0, 2, 0]).evaluate(t).max() <= 2.0 + 1e-12, "nothing overshoots the extreme key"


def test_four_keys_follow_the_mean_chord_slope_and_are_c1():
    # keys (0,0) (1,1) (2,3) (4,4); key 1: chord slopes 1 and 2, m = 1.5, handles 1 -+ 1.5/3
    # key 2: chord slopes 2 and 0.5, m = 1.25, handles 3 - 1.25/3 and 3 + 1.25 * 2/3
    spline = curve([0, 1, 2, 4], [0, 1, 3, 4])
    assert np.allclose(handles(spline), [[0, 0, 0.5, 1], [1, 1.5, 3 - 1.25 / 3, 3], [3, 3 + 2.5 / 3, 4, 4]],
                       atol=1e-14)
    for key in (1.0, 2.0):  # derivative from the left and right by the Bernstein derivative
        dt = 1e-6
        left = (spline.evaluate(key) - spline.evaluate(key - dt)) / dt
        right = (spline.evaluate(key + dt) - spline.evaluate(key)) / dt
        assert np.allclose(left, right, atol=1e-4), f"C1 at the smooth key t={key}"


def test_a_handle_past_its_neighbour_is_clamped_and_the_other_follows():
    # keys (0,0) (1,0.1) (2,3): key 1: m = (0.1 + 2.9)/2 = 1.5, left handle 0.1 - 0.5 = -0.4 is
    # below the previous key (0): pulled back to 0, the right handle collinear: 0.1 + 0.1 = 0.2
    segments = handles(curve([0, 1, 2], [0, 0.1, 3]))
    assert segments[0, 2] == pytest.approx(0.0, abs=1e-15) and segments[1, 1] == pytest.approx(0.2)
    values = curve([0, 1, 2], [0, 0.1, 3]).evaluate(np.linspace(0, 1, 1001))
    assert values.min() >= -1e-15, "no dip below the previous key"


def test_linear_ends_follow_the_chord_and_cycles_wrap_the_neighbours():
    tangent_in, tangent_out = auto_clamped_tangents([0, 1, 3], [[0], [2], [0]], "linear")
    assert tangent_out[0, 0] == pytest.approx(2.0) and tangent_in[2, 0] == pytest.approx(-1.0)
    # a cycle: key 0's previous key is key 1 one period (3 s) earlier, at (-2, 2): slopes -1 and 2
    tangent_in, _ = auto_clamped_tangents([0, 1, 3], [[0], [2], [0]], "cycle")
    assert tangent_in[0, 0] == 0.0, "key 0 is a minimum of the cycle: flat"
    tangent_in, tangent_out = auto_clamped_tangents([0, 1, 3], [[0], [1], [3]], "cycle_offset")
    # offset 3: previous key (1 - 3, 1 - 3) = (-2, -2): slopes 1 and 1 -> m = 1 at key 0
    assert tangent_out[0, 0] == pytest.approx(1.0) and tangent_in[2, 0] == pytest.approx(tangent_out[0, 0])


def test_linear_and_constant_keys_are_exact():
    t = np.linspace(-0.5, 4.5, 501)
    linear = curve([0, 1, 4], [1, 3, -3], "linear").evaluate(t)[:, 0]
    assert np.allclose(linear, np.interp(t, [0, 1, 4], [1, 3, -3]), rtol=0, atol=1e-14)
    step = curve([0, 1, 4], [1, 3, -3], "constant").evaluate(t)[:, 0]
    expected = np.where(t < 1, 1.0, np.where(t < 4, 3.0, -3.0))
    assert np.array_equal(step, expected), "a step holds its key's value exactly until the next key"


def test_explicit_handles_give_their_slope_and_match_scipy_hermite():
    # out handle of key 0: (0.5, 2) -> slope 4; key 1 has only an in handle (-1, -1): slope 1 on both sides
    spline = curve([0, 1, 3], [0, 1, 0], out_0=(0.5, 2.0), in_1=(-1.0, -1.0))
    reference = CubicHermiteSpline([0, 1, 3], [0, 1, 0], [4.0, 1.0, 0.0])
    t = np.linspace(0, 3, 301)
    assert np.allclose(spline.evaluate(t)[:, 0], reference(t), atol=1e-12)


def test_hermite_points_agree_with_scipy_bpoly_from_derivatives():
    # glTF CUBICSPLINE: values with in- and out-tangents per key
    rng = np.random.default_rng(3)
    times = np.array([0.0, 0.4, 1.5, 2.0])
    values, t_in, t_out = rng.normal(size=(3, 4, 2))
    points = hermite_points(times, values, t_in, t_out, ["bezier"] * 3)
    spline = KeyframeBezierSpline(times, points)
    for d in range(2):  # scipy: per segment [value, derivative] at each end
        segments = [BPoly.from_derivatives(times[i:i + 2], [[values[i, d], t_out[i, d]], [values[i + 1, d], t_in[i + 1, d]]])
                    for i in range(3)]
        for i, poly in enumerate(segments):
            t = np.linspace(times[i], times[i + 1], 50, endpoint=False)
            assert np.allclose(spline.evaluate(t)[:, d], poly(t), atol=1e-12), f"segment {i}, component {d}"


@pytest.mark.parametrize("mode, before, after", [
    # keys (1, 0) (2, 2) (3, 1), linear interpolation; checked at t = 0.25 and t = 4.5
    ("constant", 0.0, 1.0),
    ("linear", 2 * (0.25 - 1), 1 + (-1) * 1.5),                 # along the end segments' slopes 2 and -1
    ("cycle", 2 - 0.25, 2 - 0.5),                                 # period 2: 0.25 -> 2.25, 4.5 -> 2.5
    ("cycle_offset", 2 - 0.25 - 1, 2 - 0.5 + 1),                  # one period back: -1; forward: +1
])
def test_each_extrapolation_mode_before_and_after_the_keys(mode, before, after):
    spline = curve([1, 2, 3], [0, 2, 1], "linear", mode)
    assert spline.evaluate(0.25)[0] == pytest.approx(before), f"{mode} before the first key"
    assert spline.evaluate(4.5)[0] == pytest.approx(after), f"{mode} after the last key"
    many = spline.evaluate(np.array([0.25, 4.5, -3.7, 9.1]))[:, 0]
    one_by_one = [spline.evaluate(t)[0] for t in (0.25, 4.5, -3.7, 9.1)]
    assert np.allclose(many, one_by_one, atol=1e-12), "array and float paths agree"


def test_cycles_through_the_keyframing_system_repeat(write_scene):
    app = App().load(write_scene("""
        timestep_ms: 10
        entities:
          - name: walker
            variation:
              translation:
                keys: [[0, [0, 0, 0]], [0.5, [0, 1, 0]], [1, [1, 0, 0]]]
                extrapolate: cycle_offset
        """))
    app.advance_to(0.25)
    first = app.try_component(app.names["walker"], Transform).translation.copy()
    app.advance_to(2.25)
    again = app.try_component(app.names["walker"], Transform).translation
    assert np.allclose(again, first + [2, 0, 0], atol=1e-12), "two periods later: shifted by 2 x (last - first)"


BAD = [
    ("translation: {keys: [[0, [0, 0, 0]], [1, [0, 2]]]}", "4:", "expected a list of 3 numbers"),
    ("translation: {keys: [[0, [0, 0, 0]], [1, [0, 2, 0]], [0.5, [0, 0, 0]]]}", "keys[2]",
     "key times must increase strictly, got 0.5 after 1"),
    ("translation: {keys: [[0, [0, 0, 0]], [1, [1, 1, 1]]], interpolation: bezeir}", "interpolation",
     "did you mean 'bezier'?"),
    ("translation: {keys: [[0, [0, 0, 0]], {time: 1, value: [1, 1, 1], interpolation: lienar}]}", "keys[1].interpolation",
     "did you mean 'linear'?"),
    ("translation: {keys: [[0, [0, 0, 0]], [1, [1, 1, 1]]], extrapolate: cycles}", "extrapolate",
     "did you mean 'cycle'?"),
    ("translation: {keys: [[0, [0, 0, 0]], {time: 1, value: [1, 1, 1], in: [0.2, [0, 0, 0]]}]}", "keys[1].in",
     "a handle points before the key (dt < 0) for in"),
    ("translation: {keys: [[0, [0, 0, 0]]]}", "keys", "at least two"),
    ("translation: {keys: [[0, [0, 0, 0]], [1, [1, 1, 1]]], times: [0, 1]}", "times", "not both"),
    ("translation: {keys: [[0, [0, 0, 0]], [1, [1, 1, 1]]], interpolaton: linear}", "interpolaton",
     "did you mean 'interpolation'?"),
    ("translation: {times: [0, 1], points: [[0, 0, 0], [0, 0, 0], [1, 1, 1], [1, 1, 1]], interpolation: linear}",
     "interpolation", "applies to keys"),
]


@pytest.mark.parametrize("text, key, message", BAD, ids=[b[2][:30] for b in BAD])
def test_bad_keys_are_located_with_an_actionable_message(write_scene, text, key, message):
    path = write_scene(f"entities:\n  - name: ball\n    variation:\n      {text}\n")
    with pytest.raises(SceneError) as err:
        App().load(path)
    problems = [str(p) for p in err.value.problems]
    assert len(problems) == 1 and f"{path}:4:" in problems[0], problems
    assert message in problems[0] and key in problems[0], problems


def test_a_bad_key_exits_2_without_a_traceback_and_leaves_the_file(write_scene, cli):
    path = write_scene("entities:\n  - name: ball\n    variation:\n      " + BAD[1][0] + "\n")
    before = path.read_text()
    result = cli("validate", path)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert f"{path}:4:" in result.stderr and BAD[1][2] in result.stderr, result.stderr
    assert path.read_text() == before, "the scene file is never modified"


@pytest.mark.parametrize("scene, same_between", [("bounce", (1,)), ("robot_arm", (0, 1, 2))])
def test_keyed_scenes_move_as_their_raw_bezier_form(scene, same_between):
    """At the keys every world matrix is the raw form's; between them the components the raw
    form moved smoothly are the same curve too (the raw bounce's x jumped 0.5 m at each top,
    which keys do not copy)."""
    from conftest import ROOT

    keyed = App().load(ROOT / "scenes" / f"{scene}.yaml")
    raw = App().load(ROOT / "tests" / "data" / f"{scene}_raw.yaml")
    assert set(keyed.names) == set(raw.names)
    for t in [0, 1, 2, 3, 4, 5.0, 0.37, 1.5, 2.26, 3.81]:
        keyed.advance_to(t)
        raw.advance_to(t)
        at_key = float(t).is_integer()
        for name in raw.names:
            a, b = keyed.component(name, Transform).world, raw.component(name, Transform).world
            rows = slice(None) if at_key else list(same_between)
            assert np.abs(a[rows] - b[rows]).max() < 1e-12, f"{scene}: {name} at t={t}"


@pytest.mark.parametrize("mode", ["linear", "cycle", "cycle_offset"])
def test_a_group_of_extrapolating_splines_gives_each_its_own_values(mode):
    from ecs_anim.components.variation import SplineGroup

    rng = np.random.default_rng(6)
    splines = [curve([0, 0.5, 2], rng.normal(size=3), kind, mode) for kind in ("bezier", "linear", "constant")]
    [(group, members)] = SplineGroup.of(splines)
    for t in [-3.3, -0.1, 0.0, 0.7, 2.0, 2.4, 9.9]:
        for row, i in zip(group.evaluate(t), members):
            assert np.allclose(row, splines[i].evaluate(t), rtol=0, atol=1e-13), f"spline {i} at t={t}"


def test_the_cycles_scene_repeats_as_its_keys_say():
    from conftest import ROOT

    from ecs_anim.math3d import quaternion_matrix

    app = App().load(ROOT / "scenes" / "cycles.yaml")
    app.advance_to(2.5)
    wheel = app.component("wheel", Transform)
    # 2.5 periods of a quarter turn: 225 degrees about -z, rolled 2.5 * pi/4 m without slipping
    assert wheel.translation[0] == pytest.approx(-3 + 2.5 * np.pi / 4, abs=1e-12)
    turn = np.radians(-225)
    assert np.allclose(quaternion_matrix(wheel.orientation), [[np.cos(turn), -np.sin(turn), 0],
                                                              [np.sin(turn), np.cos(turn), 0], [0, 0, 1]], atol=1e-12)
    assert app.component("ticker", Transform).rotation[1] == pytest.approx(150), "five ticks of 30 degrees"
    hop = app.component("hopper", Transform).translation[1]
    app.advance_to(2.5 - 3 * 0.8)
    assert app.component("hopper", Transform).translation[1] == pytest.approx(hop, abs=1e-12), "a 0.8 s cycle"
