"""SplineBank: Bezier splines on distinct keyframe times, evaluated together (padded segments)."""

from __future__ import annotations

import numpy as np

from ecs_anim.components.variation import KeyframeBezierSpline


class SplineBank:
    """Splines of one value size whose keyframe times differ, evaluated at one time with array
    operations: their segments padded to the longest, one search per row, one Horner
    expression for all. The arithmetic is that of ``KeyframeBezierSpline.evaluate`` at a
    scalar time, so values are bit-identical to evaluating each spline alone.

    times    : (n, K+1) float64, seconds, each row's keyframe times then +inf as padding
    coeffs   : (n, K, 4, D) float64, power-basis coefficients per segment (zeros as padding)
    segments : (n,) int64, each row's own segment count
    start, end : (n,) float64, seconds, each row's first and last keyframe time
    first, last : (n, D) float64, the values before start and from end on
    """

    __slots__ = ("times", "coeffs", "segments", "start", "end", "first", "last", "_rows")

    def __init__(self, splines: list[KeyframeBezierSpline]):
        n, width = len(splines), max(spline.segments for spline in splines)
        dimension = splines[0].points.shape[1]
        self.times = np.full((n, width + 1), np.inf)
        self.coeffs = np.zeros((n, width, 4, dimension))
        self.segments = np.array([spline.segments for spline in splines], dtype=np.int64)
        for k in np.unique(self.segments).tolist():  # once per load: rows of k segments together
            rows = np.flatnonzero(self.segments == k)
            self.times[rows, :k + 1] = np.stack([splines[i].times for i in rows.tolist()])
            self.coeffs[rows, :k] = np.stack([splines[i]._coeffs for i in rows.tolist()])
        self.start = self.times[:, 0].copy()
        self.end = self.times[np.arange(n), self.segments]
        self.first = np.stack([spline.points[0] for spline in splines])
        self.last = np.stack([spline.last for spline in splines])
        self._rows = np.arange(n)

    @staticmethod
    def of(splines: list[KeyframeBezierSpline]) -> list[tuple["SplineBank", list[int]]]:
        """Banks covering ``splines`` (each with the positions in ``splines`` it holds): one per
        value size and power of two of segment counts, so padding at most doubles a row."""
        by_key: dict[tuple, list[int]] = {}
        for i, spline in enumerate(splines):
            key = (spline.points.shape[1], int(spline.segments - 1).bit_length())
            by_key.setdefault(key, []).append(i)
        return [(SplineBank([splines[i] for i in members]), members) for members in by_key.values()]

    def evaluate(self, t: float) -> np.ndarray:
        """(n, D) values at time t (a float)."""
        if self.times.shape[1] == 2:  # one segment each: no search, no gather
            k, c = 0, self.coeffs[:, 0]
            t0, t1 = self.times[:, 0], self.times[:, 1]
        else:  # segment k: the number of interior knots at or before t, within the row's own
            k = np.minimum((self.times[:, 1:-1] <= t).sum(axis=1), self.segments - 1)
            c = self.coeffs[self._rows, k]
            t0, t1 = self.times[self._rows, k], self.times[self._rows, k + 1]
        s = ((t - t0) / (t1 - t0))[:, None]
        out = c[:, 0] + s * (c[:, 1] + s * (c[:, 2] + s * c[:, 3]))
        before, after = t < self.start, t >= self.end
        if before.any():
            out[before] = self.first[before]
        if after.any():
            out[after] = self.last[after]
        return out
