"""Variation: keyframed cubic Bezier splines that drive transform properties over time."""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np

from ecs_anim.schema import Array, Float, List, Record

# Cubic Bernstein basis as a matrix: [B0..B3](s) = [1, s, s^2, s^3] @ _POWER_TO_BERNSTEIN
_POWER_TO_BERNSTEIN = np.array(
    [[1, 0, 0, 0], [-3, 3, 0, 0], [3, -6, 3, 0], [-1, 3, -3, 1]], dtype=np.float64
)


class KeyframeBezierSpline:
    """A piecewise cubic Bezier curve over keyframe times (DESIGN §4).

    times  : (K+1,) float64, seconds, strictly increasing
    points : (4K, D) float64, four control points per segment
    Segment k covers [t_k, t_{k+1}); before t_0 the value is p_0, from t_K on p_{4K-1}.
    """

    __slots__ = ("times", "points", "_coeffs", "_times_list", "_coeffs_list")

    def __init__(self, times, points):
        self.times = np.asarray(times, dtype=np.float64)
        self.points = np.asarray(points, dtype=np.float64)
        k = len(self.times) - 1
        if k < 1 or np.any(np.diff(self.times) <= 0):
            raise ValueError("keyframe times must be at least two, strictly increasing")
        if self.points.ndim != 2 or len(self.points) != 4 * k:
            raise ValueError(f"{k} segments need {4 * k} control points, got {len(self.points)}")
        # power-basis coefficients per segment: value = c0 + s c1 + s^2 c2 + s^3 c3
        self._coeffs = np.einsum("ij,kjd->kid", _POWER_TO_BERNSTEIN, self.points.reshape(k, 4, -1))
        self._times_list = self.times.tolist()
        self._coeffs_list = self._coeffs.tolist()  # plain floats: one evaluation avoids numpy call overhead

    @property
    def segments(self) -> int:
        return len(self.times) - 1

    def evaluate(self, t):
        """Value at time t: a float gives (D,), an array of shape (...) gives (..., D)."""
        if np.ndim(t) == 0:
            return self._evaluate_scalar(float(t))
        return self._evaluate_many(np.asarray(t, dtype=np.float64))

    def _evaluate_scalar(self, t: float) -> np.ndarray:
        times = self._times_list
        if t < times[0]:
            return self.points[0].copy()
        if t >= times[-1]:
            return self.points[-1].copy()
        k = bisect.bisect_right(times, t) - 1
        s = (t - times[k]) / (times[k + 1] - times[k])
        c0, c1, c2, c3 = self._coeffs_list[k]
        return np.array([a + s * (b + s * (c + s * d)) for a, b, c, d in zip(c0, c1, c2, c3)])

    def _evaluate_many(self, t: np.ndarray) -> np.ndarray:
        flat = t.reshape(-1)
        k = np.clip(np.searchsorted(self.times, flat, side="right") - 1, 0, self.segments - 1)
        t0, t1 = self.times[k], self.times[k + 1]
        s = np.clip((flat - t0) / (t1 - t0), 0.0, 1.0)[:, None]
        c = self._coeffs[k]
        out = c[:, 0] + s * (c[:, 1] + s * (c[:, 2] + s * c[:, 3]))
        out[flat < self.times[0]] = self.points[0]
        out[flat >= self.times[-1]] = self.points[-1]
        return out.reshape(*t.shape, self.points.shape[1])

    def __repr__(self) -> str:
        return f"KeyframeBezierSpline({self.segments} segments over [{self.times[0]:g}, {self.times[-1]:g}] s)"


class SplineGroup:
    """Splines that share one ``times`` array and one value size, evaluated together: one
    segment search for the group and one array expression for all of them, with the same
    arithmetic as ``KeyframeBezierSpline.evaluate`` at a scalar time (bit-identical values).

    times  : (K+1,) float64, seconds, the shared keyframe times
    coeffs : (G, K, 4, D) float64, each spline's power-basis coefficients per segment
    first, last : (G, D) float64, the values before t_0 and from t_K on
    """

    __slots__ = ("times", "coeffs", "first", "last", "_times_list")

    def __init__(self, splines: list[KeyframeBezierSpline]):
        self.times = splines[0].times
        self.coeffs = np.stack([spline._coeffs for spline in splines])
        self.first = np.stack([spline.points[0] for spline in splines])
        self.last = np.stack([spline.points[-1] for spline in splines])
        self._times_list = self.times.tolist()

    @staticmethod
    def of(splines: list[KeyframeBezierSpline]) -> list[tuple["SplineGroup", list[int]]]:
        """The groups covering ``splines``, each with the positions in ``splines`` it holds."""
        by_key: dict[tuple, list[int]] = {}
        for i, spline in enumerate(splines):
            by_key.setdefault((spline.times.tobytes(), spline.points.shape[1]), []).append(i)
        return [(SplineGroup([splines[i] for i in members]), members) for members in by_key.values()]

    def evaluate(self, t: float) -> np.ndarray:
        """(G, D) values at time t (a float)."""
        times = self._times_list
        if t < times[0]:
            return self.first.copy()
        if t >= times[-1]:
            return self.last.copy()
        k = bisect.bisect_right(times, t) - 1
        s = (t - times[k]) / (times[k + 1] - times[k])
        c = self.coeffs[:, k]
        return c[:, 0] + s * (c[:, 1] + s * (c[:, 2] + s * c[:, 3]))


def _check_spline(value, nodes, node, where):
    times, points = value["times"], value["points"]
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            return where.child("times").fail(
                nodes["times"].value[i],
                f"keyframe times must increase strictly, got {times[i]:g} after {times[i - 1]:g}",
            )
    k = len(times) - 1
    if len(points) != 4 * k:
        return where.child("points").fail(
            nodes["points"],
            f"{len(times)} times make {k} segments, which need {4 * k} control points (4 per segment), got {len(points)}",
        )
    return KeyframeBezierSpline(times, points)


def spline_schema(dimensions: int = 3) -> Record:
    """Schema of one keyframed spline: ``{times: [...], points: [[...], ...]}``."""
    return Record(
        {
            "times": List(Float(), min_items=2, doc="seconds: K+1 strictly increasing times for K segments"),
            "points": Array(dimensions, doc="exactly 4K control points, four per segment, in the property's unit"),
        },
        default=None,
        validate=_check_spline,
        doc="a keyframed cubic Bezier spline, evaluated at the absolute simulation time",
    )


PROPERTIES = ("translation", "rotation", "scale")


@dataclass(slots=True)
class Variation:
    """Splines that drive an entity's Transform properties; a missing one leaves the authored value.

    splines : property name ("translation", "rotation" or "scale") -> KeyframeBezierSpline
              whose values are metres, degrees or scale factors.
    """

    splines: dict[str, KeyframeBezierSpline] = field(default_factory=dict)

    schema = Record({name: spline_schema(3) for name in PROPERTIES},
                    doc="keyframed splines driving transform properties; one left out keeps its transform value")

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Variation":
        return cls({name: spline for name, spline in value.items() if spline is not None})
