"""The cubic Bezier curves of keyframed animation: KeyframeBezierSpline (one curve), SplineGroup
(curves sharing their key times, evaluated together) and fold_time (cycles). Variation
(variation.py) and OrientationSpline (orientation.py) both build on this module, and neither
on the other's, so the three import in one direction."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

# Cubic Bernstein basis as a matrix: [B0..B3](s) = [1, s, s^2, s^3] @ _POWER_TO_BERNSTEIN
_POWER_TO_BERNSTEIN = np.array(
    [[1, 0, 0, 0], [-3, 3, 0, 0], [3, -6, 3, 0], [-1, 3, -3, 1]], dtype=np.float64
)


EXTRAPOLATIONS = ("constant", "linear", "cycle", "cycle_offset")
"""What a curve does before its first and after its last key (docs/scene-format.md, variation):
hold the end value, go on along the end tangent, repeat, or repeat shifted by (last - first)
each period (Blender's Cycles modifier without and with offset)."""


COMPILED_FROM = 50_000
"""Times per call from which ``evaluate`` runs the compiled loop (components/spline_kernel.py);
below, numpy's array expressions (no compile on first use for a plot or a test)."""


class KeyframeBezierSpline:
    """A piecewise cubic Bezier curve over keyframe times (docs/scene-format.md, variation).

    times  : (K+1,) float64, seconds, strictly increasing
    points : (4K, D) float64, four control points per segment
    extrapolate : one of EXTRAPOLATIONS, default "constant"
    last   : (D,) float64, the value from t_K on; default p_{4K-1} (a curve whose last segment
             is a step holds its last key's value there, not the step's)
    Segment k covers [t_k, t_{k+1}); with "constant" extrapolation the value before t_0 is p_0
    and from t_K on ``last``.
    """

    __slots__ = ("times", "points", "extrapolate", "last", "_coeffs", "_times_list", "_coeffs_list")

    def __init__(self, times, points, extrapolate: str = "constant", last=None):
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
        if extrapolate not in EXTRAPOLATIONS:
            raise ValueError(f"extrapolate must be one of {', '.join(EXTRAPOLATIONS)}, got {extrapolate!r}")
        self.extrapolate = extrapolate
        self.last = self.points[-1] if last is None else np.asarray(last, dtype=np.float64)

    @property
    def end_slopes(self) -> tuple[np.ndarray, np.ndarray]:
        """(D,) value per second at t_0 and at t_K: the tangents linear extrapolation follows."""
        p, t = self.points, self.times
        return 3 * (p[1] - p[0]) / (t[1] - t[0]), 3 * (p[-1] - p[-2]) / (t[-1] - t[-2])

    @property
    def segments(self) -> int:
        return len(self.times) - 1

    @property
    def first(self) -> np.ndarray:
        """(D,) the value at t_0."""
        return self.points[0]


    def evaluate(self, t):
        """Value at time t: a float gives (D,), an array of shape (...) gives (..., D)."""
        if self.extrapolate != "constant":
            return _extrapolated(self, t, self.evaluate_inside)
        return self.evaluate_inside(t)

    def evaluate_inside(self, t):
        """Value at time t as if extrapolation were constant (the curve between its keys)."""
        if np.ndim(t) == 0:
            return self._evaluate_scalar(float(t))
        return self._evaluate_many(np.asarray(t, dtype=np.float64))

    def _evaluate_scalar(self, t: float) -> np.ndarray:
        times = self._times_list
        if t < times[0]:
            return self.points[0].copy()
        if t >= times[-1]:
            return self.last.copy()
        k = bisect.bisect_right(times, t) - 1
        s = (t - times[k]) / (times[k + 1] - times[k])
        c0, c1, c2, c3 = self._coeffs_list[k]
        return np.array([a + s * (b + s * (c + s * d)) for a, b, c, d in zip(c0, c1, c2, c3)])

    def _evaluate_many(self, t: np.ndarray) -> np.ndarray:
        flat = t.reshape(-1)
        if flat.size >= COMPILED_FROM:
            from ecs_anim.components.spline_kernel import evaluate_many

            out = evaluate_many(self.times, self._coeffs, self.points[0], self.last, flat)
            return out.reshape(*t.shape, self.points.shape[1])
        k = np.clip(np.searchsorted(self.times, flat, side="right") - 1, 0, self.segments - 1)
        t0, t1 = self.times[k], self.times[k + 1]
        s = np.clip((flat - t0) / (t1 - t0), 0.0, 1.0)[:, None]
        c = self._coeffs[k]
        out = c[:, 0] + s * (c[:, 1] + s * (c[:, 2] + s * c[:, 3]))
        out[flat < self.times[0]] = self.points[0]
        out[flat >= self.times[-1]] = self.last
        return out.reshape(*t.shape, self.points.shape[1])

    def __repr__(self) -> str:
        return f"KeyframeBezierSpline({self.segments} segments over [{self.times[0]:g}, {self.times[-1]:g}] s)"


def fold_time(t, t0: float, t1: float):
    """(t folded into [t0, t1), whole periods t1 - t0 folded): the time a cycle repeats, for a
    float or an array."""
    period = t1 - t0
    if np.ndim(t) == 0:
        cycles = math.floor((float(t) - t0) / period)
        return min(max(t0 + (float(t) - t0 - cycles * period), t0), t1), float(cycles)
    t = np.asarray(t, dtype=np.float64)
    cycles = np.floor((t - t0) / period)
    return np.clip(t0 + (t - t0 - cycles * period), t0, t1), cycles


def _extrapolated(curve, t, inside):
    """Value of ``curve`` (a spline or a group: ``times``, ``extrapolate``, ``first``, ``last``
    and ``end_slopes``) at t under its extrapolation mode; ``inside(t)`` evaluates between keys.
    A float t gives (..., D), an array (shape S) gives (*S, ..., D)."""
    t0, t1 = float(curve.times[0]), float(curve.times[-1])
    if curve.extrapolate == "linear":
        start, end = curve.end_slopes
        if np.ndim(t) == 0:
            t = float(t)
            if t < t0:
                return curve.first + start * (t - t0)
            return curve.last + end * (t - t1) if t > t1 else inside(t)
        t = np.asarray(t, dtype=np.float64)
        out = inside(t)
        before, after = (t < t0)[..., None], (t > t1)[..., None]
        out = np.where(before, curve.first + start * (t - t0)[..., None], out)
        return np.where(after, curve.last + end * (t - t1)[..., None], out)
    folded, cycles = fold_time(t, t0, t1)
    out = inside(folded)
    if curve.extrapolate == "cycle_offset":
        out = out + (cycles if np.ndim(cycles) == 0 else cycles[..., None]) * (curve.last - curve.first)
    return out


class SplineGroup:
    """Splines that share one ``times`` array, one value size and one extrapolation mode,
    evaluated together: one segment search for the group and one array expression for all of
    them, with the same arithmetic as ``KeyframeBezierSpline.evaluate`` at a scalar time
    (bit-identical values).

    times  : (K+1,) float64, seconds, the shared keyframe times
    coeffs : (K, 4, G * D) float64, power-basis coefficients per segment, the splines' values
             side by side (spline g's component d in column g D + d), so a segment's four rows
             are contiguous and the expression runs over G D numbers at once
    first, last : (G, D) float64, the values at t_0 and at t_K
    end_slopes  : two (G, D) float64, values per second at t_0 and t_K (linear extrapolation)
    """

    __slots__ = ("times", "coeffs", "first", "last", "extrapolate", "end_slopes", "_times_list")

    def __init__(self, splines: list[KeyframeBezierSpline]):
        self.times = splines[0].times
        self.coeffs = np.concatenate([spline._coeffs for spline in splines], axis=2)
        self.first = np.stack([spline.points[0] for spline in splines])
        self.last = np.stack([spline.last for spline in splines])
        self.extrapolate = splines[0].extrapolate
        slopes = [spline.end_slopes for spline in splines]
        self.end_slopes = np.stack([s for s, _ in slopes]), np.stack([e for _, e in slopes])
        self._times_list = self.times.tolist()

    @staticmethod
    def of(splines: list) -> list[tuple["SplineGroup", list[int]]]:
        """The groups covering ``splines``, each with the positions in ``splines`` it holds.
        A spline of another kind (an OrientationSpline) has a ``group_key`` and ``group_class``
        of its own and is grouped with its like."""
        by_key: dict[tuple, list[int]] = {}
        for i, spline in enumerate(splines):
            by_key.setdefault(_group_key(spline), []).append(i)
        return [(_group_class(splines[members[0]])([splines[i] for i in members]), members)
                for members in by_key.values()]

    def evaluate(self, t: float) -> np.ndarray:
        """(G, D) values at time t (a float)."""
        if self.extrapolate != "constant":
            return _extrapolated(self, t, self.evaluate_inside)
        return self.evaluate_inside(t)

    def evaluate_inside(self, t: float) -> np.ndarray:
        """(G, D) values at time t as if extrapolation were constant."""
        times = self._times_list
        if t < times[0]:
            return self.first.copy()
        if t >= times[-1]:
            return self.last.copy()
        k = bisect.bisect_right(times, t) - 1
        s = (t - times[k]) / (times[k + 1] - times[k])
        c = self.coeffs[k]
        value = c[3] * s  # c0 + s (c1 + s (c2 + s c3)) in place: the same operations, fewer arrays
        value += c[2]
        value *= s
        value += c[1]
        value *= s
        value += c[0]
        return value.reshape(self.first.shape)


def _group_key(spline) -> tuple:
    key = getattr(spline, "group_key", None)
    if key is not None:
        return key
    return spline.times.tobytes(), spline.points.shape[1], spline.extrapolate


def _group_class(spline) -> type:
    return getattr(spline, "group_class", SplineGroup)
