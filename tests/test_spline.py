"""KeyframeBezierSpline against the cubic Bernstein formula worked by hand (docs/architecture.md, conventions)."""

import numpy as np
import pytest

from ecs_anim.components.variation import KeyframeBezierSpline, SplineGroup

TIMES = [0.0, 1.0, 3.0]
POINTS = np.array(
    [[0, 0, 0], [1, 2, 0], [2, 2, 0], [3, 0, 0],      # segment 0 over [0, 1)
     [3, 0, 0], [3, -1, 1], [4, -1, 2], [5, 5, 5]],   # segment 1 over [1, 3)
    dtype=float,
)


def bernstein(points, s):
    b = [(1 - s) ** 3, 3 * s * (1 - s) ** 2, 3 * s**2 * (1 - s), s**3]
    return sum(w * np.asarray(p) for w, p in zip(b, points))


@pytest.fixture
def spline():
    return KeyframeBezierSpline(TIMES, POINTS)


def test_value_at_keyframe_times_is_segment_start(spline):
    assert np.allclose(spline.evaluate(0.0), POINTS[0])
    assert np.allclose(spline.evaluate(1.0), POINTS[4]), "t_1 starts segment 1 ([t_k, t_k+1) is half-open)"


def test_midpoint_of_segment_by_hand(spline):
    # s = 0.5: weights 1/8, 3/8, 3/8, 1/8 -> x = (0 + 3 + 6 + 3)/8 = 1.5, y = (0 + 6 + 6 + 0)/8 = 1.5
    assert np.allclose(spline.evaluate(0.5), [1.5, 1.5, 0.0])


def test_between_keyframes_matches_bernstein(spline):
    for t in [0.1, 0.37, 0.99, 1.2, 2.0, 2.999]:
        k = 0 if t < 1 else 1
        t0, t1 = TIMES[k], TIMES[k + 1]
        expected = bernstein(POINTS[4 * k: 4 * k + 4], (t - t0) / (t1 - t0))
        assert np.allclose(spline.evaluate(t), expected), f"t={t}"


def test_before_first_and_after_last(spline):
    assert np.allclose(spline.evaluate(-5.0), POINTS[0])
    assert np.allclose(spline.evaluate(3.0), POINTS[-1]), "from t_K on the value is p_{4K-1}"
    assert np.allclose(spline.evaluate(100.0), POINTS[-1])


def test_vectorised_and_scalar_paths_agree(spline):
    t = np.linspace(-1, 4, 1001)
    many = spline.evaluate(t)
    assert many.shape == (1001, 3)
    one_by_one = np.array([spline.evaluate(float(x)) for x in t])
    assert np.array_equal(many, one_by_one) or np.allclose(many, one_by_one, rtol=0, atol=1e-12)
    assert spline.evaluate(t.reshape(7, 143)).shape == (7, 143, 3)


def test_continuity_at_joined_keyframe(spline):
    # the authored control points join (p3 == p4), so the curve is continuous at t = 1
    assert np.allclose(spline.evaluate(1.0 - 1e-9), spline.evaluate(1.0), atol=1e-6)


def test_rejects_bad_input():
    with pytest.raises(ValueError, match="increasing"):
        KeyframeBezierSpline([0, 0], POINTS[:4])
    with pytest.raises(ValueError, match="control points"):
        KeyframeBezierSpline([0, 1], POINTS[:3])


def test_spline_groups_give_each_spline_its_own_values_bit_for_bit():
    # three splines on shared times, one on its own times, one with another value size
    rng = np.random.default_rng(5)
    shared = [0.0, 0.5, 1.25, 2.0]
    splines = [KeyframeBezierSpline(shared, rng.normal(size=(12, 3))) for _ in range(3)]
    splines.insert(1, KeyframeBezierSpline([0.0, 1.0, 3.0], rng.normal(size=(8, 3))))
    splines.append(KeyframeBezierSpline(shared, rng.normal(size=(12, 2))))
    groups = SplineGroup.of(splines)
    assert sorted(len(members) for _, members in groups) == [1, 1, 3], "grouped by times and value size"
    for t in [-1.0, 0.0, 0.3, 0.5, 1.0, 1.25, 1.9999, 2.0, 2.5, 3.0, 7.0, *rng.uniform(-0.5, 3.5, 30)]:
        for group, members in groups:
            values = group.evaluate(float(t))
            for row, i in zip(values, members):
                assert np.array_equal(row, splines[i].evaluate(float(t))), f"spline {i} at t={t}"


def test_many_times_take_the_compiled_loop_with_the_scalar_arithmetic(spline):
    from ecs_anim.components.variation import COMPILED_FROM

    rng = np.random.default_rng(8)
    t = np.concatenate([rng.uniform(-1, 4, COMPILED_FROM), [0.0, 1.0, 3.0, -1e-300, 2.9999999999999996]])
    many = spline.evaluate(t)
    assert many.shape == (len(t), 3)
    sample = np.r_[0:200, len(t) - 5:len(t)]
    one_by_one = np.array([spline.evaluate(float(x)) for x in t[sample]])
    assert np.array_equal(many[sample], one_by_one), "bit-identical to evaluate(float(t))"
    numpy_path = np.concatenate([spline.evaluate(chunk) for chunk in np.array_split(t, 4)])  # each below the threshold
    assert np.allclose(many, numpy_path, rtol=0, atol=1e-12)
