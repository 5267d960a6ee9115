"""Orientation curves: an entity's rotation as unit quaternions [x, y, z, w] over time.

Keys are made the short way first (each key is negated where it is more than 180 degrees from
the one before, q and -q being the same rotation). Per segment:

- ``linear``: slerp (constant angular speed along the shortest arc);
- ``bezier``: the cubic of the four components (the keys' automatic or explicit tangents,
  exactly as for a vector curve), normalised: Blender's W/X/Y/Z curves and glTF's CUBICSPLINE;
- ``constant``: the key's rotation until the next key.

Extrapolation is ``constant``, ``cycle`` or ``cycle_offset``: each period turns on by the
rotation from the first key to the last, D = q_last q_first^-1, so after n periods the value is
D^n q(t folded) (a wheel keyed through a quarter turn keeps spinning). ``linear`` is refused at
load (a rotation has no single linear continuation).
"""

from __future__ import annotations

import bisect

import numpy as np

from ecs_anim import math3d
from ecs_anim.components.curves import LINEAR, Key, compile_keys, hermite_points, segment_kinds
from ecs_anim.components.bezier import KeyframeBezierSpline, SplineGroup, fold_time

EXTRAPOLATIONS = ("constant", "cycle", "cycle_offset")


def short_way(quaternions) -> np.ndarray:
    """(K, 4) unit quaternions, each negated where its dot product with the previous one (as
    returned) is negative, so consecutive keys are at most 180 degrees apart on the sphere."""
    q = np.array(quaternions, dtype=np.float64)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for i in range(1, len(q)):  # at load, once per key
        if np.dot(q[i - 1], q[i]) < 0:
            q[i] = -q[i]
    return q


class OrientationSpline:
    """A unit-quaternion curve over keyframe times.

    times   : (K+1,) float64, seconds, strictly increasing
    keys    : (K+1, 4) float64, unit quaternions [x, y, z, w] at the times, made the short way
    slerped : (K,) bool, segments interpolated by slerp (linear keys)
    curve   : the 4-component KeyframeBezierSpline of the other segments, normalised on evaluation
    extrapolate : "constant" or "cycle"
    """

    __slots__ = ("times", "keys", "slerped", "curve", "extrapolate", "offset", "_times_list")
    group_class: type  # set below: OrientationGroup

    def __init__(self, curve: KeyframeBezierSpline, keys, slerped):
        self.curve, self.times, self.extrapolate = curve, curve.times, curve.extrapolate
        self.keys = np.asarray(keys, dtype=np.float64)
        self.slerped = np.asarray(slerped, dtype=bool)
        self.offset = period_rotation(self.keys)
        self._times_list = self.times.tolist()

    @classmethod
    def from_keys(cls, keys: list[Key], interpolation: str, extrapolate: str) -> "OrientationSpline":
        quaternions = short_way([key.value for key in keys])
        aligned = [Key(k.time, q, k.interpolation, k.handle_in, k.handle_out) for k, q in zip(keys, quaternions)]
        times, points = compile_keys(aligned, interpolation, extrapolate)
        curve = KeyframeBezierSpline(times, points, extrapolate, last=quaternions[-1])
        return cls(curve, quaternions, [kind == LINEAR for kind in segment_kinds(aligned, interpolation)])

    @classmethod
    def from_hermite(cls, times, quaternions, tangent_in, tangent_out, kinds, extrapolate: str = "constant"
                     ) -> "OrientationSpline":
        """A curve through ``quaternions`` (K, 4) at ``times`` (K,) with per-key tangents (K, 4,
        per second) and one interpolation per segment, taken as given (not made the short way):
        glTF's rotation samplers exactly (CUBICSPLINE: "bezier" with its in/out tangents; LINEAR:
        "linear", slerp; STEP: "constant")."""
        values = np.asarray(quaternions, dtype=np.float64)
        points = hermite_points(times, values, np.asarray(tangent_in, float), np.asarray(tangent_out, float), kinds)
        curve = KeyframeBezierSpline(times, points, extrapolate, last=values[-1])
        return cls(curve, values, [kind == LINEAR for kind in kinds])

    @classmethod
    def from_points(cls, times, points, extrapolate: str) -> "OrientationSpline":
        """The raw Bezier form on the four components (normalised on evaluation)."""
        curve = KeyframeBezierSpline(times, points, extrapolate)
        return cls(curve, curve.points[::4].tolist() + [curve.points[-1]], np.zeros(curve.segments, dtype=bool))

    @property
    def group_key(self) -> tuple:
        return "orientation", self.times.tobytes(), self.extrapolate

    @property
    def segments(self) -> int:
        return len(self.times) - 1

    def evaluate(self, t):
        """Unit quaternion at time t: a float gives (4,), an array of shape (...) gives (..., 4)."""
        cycles = None
        if self.extrapolate != "constant":
            t, cycles = fold_time(t, self.times[0], self.times[-1])
        value = self.curve.evaluate_inside(t)
        t = np.asarray(t, dtype=np.float64)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.segments - 1)
        s = np.clip((t - self.times[k]) / (self.times[k + 1] - self.times[k]), 0.0, 1.0)
        slerped = self.slerped[k] & (t >= self.times[0]) & (t < self.times[-1])
        value = np.where(slerped[..., None], math3d.slerp(self.keys[k], self.keys[k + 1], s), value)
        value = value / np.linalg.norm(value, axis=-1, keepdims=True)
        if self.extrapolate == "cycle_offset":
            value = math3d.quaternion_product(math3d.quaternion_power(self.offset, cycles), value)
        return value

    def __repr__(self) -> str:
        return f"OrientationSpline({self.segments} segments over [{self.times[0]:g}, {self.times[-1]:g}] s)"


class OrientationGroup:
    """Orientation curves on shared times with one extrapolation mode, evaluated together at a
    float time (one segment search, one slerp and one Bezier expression for the group).

    keys    : (G, K+1, 4) float64, each curve's short-way key quaternions
    slerped : (G, K) bool
    """

    __slots__ = ("times", "keys", "slerped", "bezier", "extrapolate", "offset", "_times_list")

    def __init__(self, splines: list[OrientationSpline]):
        self.times, self.extrapolate = splines[0].times, splines[0].extrapolate
        self.keys = np.stack([spline.keys for spline in splines])
        self.slerped = np.stack([spline.slerped for spline in splines])
        self.bezier = SplineGroup([spline.curve for spline in splines])
        self.offset = np.stack([spline.offset for spline in splines])
        self._times_list = self.times.tolist()

    def evaluate(self, t: float) -> np.ndarray:
        """(G, 4) unit quaternions at time t (a float)."""
        times = self._times_list
        cycles = 0.0
        if self.extrapolate != "constant":
            t, cycles = fold_time(t, times[0], times[-1])
        value = self.bezier.evaluate_inside(t)
        if times[0] <= t < times[-1]:
            k = bisect.bisect_right(times, t) - 1
            rows = self.slerped[:, k]
            if rows.any():
                s = (t - times[k]) / (times[k + 1] - times[k])
                value[rows] = math3d.slerp(self.keys[rows, k], self.keys[rows, k + 1], np.full(rows.sum(), s))
        value /= np.linalg.norm(value, axis=-1, keepdims=True)
        if self.extrapolate == "cycle_offset" and cycles != 0:
            value = math3d.quaternion_product(math3d.quaternion_power(self.offset, cycles), value)
        return value


def period_rotation(keys: np.ndarray) -> np.ndarray:
    """(4,) D = q_last q_first^-1: what one period of a cycle_offset curve turns by."""
    first_inverse = keys[0] * np.array([-1.0, -1.0, -1.0, 1.0])
    return math3d.quaternion_product(keys[-1], first_inverse)


OrientationSpline.group_class = OrientationGroup
