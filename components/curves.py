"""Curves as animators write them: keys with an interpolation and handles, compiled to the
cubic Bezier segments of a KeyframeBezierSpline (docs/scene-format.md, "Keys").

A curve is K keys (t_i, y_i). The segment from key i to key i+1 (length h_i = t_{i+1} - t_i)
takes the interpolation of key i:

- ``constant``: y_i until t_{i+1} (a step; all four control points are y_i);
- ``linear``: the straight line (control points y_i + j (y_{i+1} - y_i) / 3, j = 0..3);
- ``bezier``: the cubic Hermite segment with the keys' tangents (value per second): control
  points y_i, y_i + h_i out_i / 3, y_{i+1} - h_i in_{i+1} / 3, y_{i+1}. Time stays linear in
  the Bezier parameter, so a handle's time length is always a third of its interval (Maya's
  non-weighted tangents, glTF's CUBICSPLINE; Blender's handle length is not kept).

Tangents are explicit (a key's ``in``/``out`` handle gives its slope) or automatic by
Blender's "auto clamped" rule (``auto_clamped_tangents``). ``hermite_points`` is the one place
that turns tangents into control points; glTF CUBICSPLINE data (values with in- and
out-tangents per key) compiles through it directly. The YAML of keys is read by
components/keys_schema.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

BEZIER, LINEAR, CONSTANT = "bezier", "linear", "constant"
INTERPOLATIONS = (BEZIER, LINEAR, CONSTANT)


@dataclass(slots=True)
class Key:
    """One key as written: when, what, how the segment after it moves, optional handles.

    value         : (D,) float64, the property's unit (metres, degrees, scale, quaternion)
    interpolation : of the segment that starts here; None takes the curve's
    handle_in, handle_out : (dt, (D,) dv) offsets from the key, dt < 0 for in and > 0 for out;
                    only their slope dv / dt is used (see the module docstring)
    """

    time: float
    value: np.ndarray
    interpolation: str | None = None
    handle_in: tuple[float, np.ndarray] | None = None
    handle_out: tuple[float, np.ndarray] | None = None


def _neighbours(times: np.ndarray, values: np.ndarray, extrapolate: str):
    """Times and values (K,), (K, D) of each key's previous and next key. The ends get a
    mirror image of their one neighbour (Blender's rule), or for a cycle the key one period
    away (shifted by last - first for cycle_offset), so the wrap is smooth."""
    t_prev, y_prev = np.empty_like(times), np.empty_like(values)
    t_next, y_next = np.empty_like(times), np.empty_like(values)
    t_prev[1:], y_prev[1:] = times[:-1], values[:-1]
    t_next[:-1], y_next[:-1] = times[1:], values[1:]
    if extrapolate in ("cycle", "cycle_offset"):
        period = times[-1] - times[0]
        shift = values[-1] - values[0] if extrapolate == "cycle_offset" else 0.0
        t_prev[0], y_prev[0] = times[-2] - period, values[-2] - shift
        t_next[-1], y_next[-1] = times[1] + period, values[1] + shift
    else:
        t_prev[0], y_prev[0] = 2 * times[0] - times[1], 2 * values[0] - values[1]
        t_next[-1], y_next[-1] = 2 * times[-1] - times[-2], 2 * values[-1] - values[-2]
    return t_prev, y_prev, t_next, y_next


def auto_clamped_tangents(times, values, extrapolate: str = "constant") -> tuple[np.ndarray, np.ndarray]:
    """In and out tangents (K, D), value per second, of Blender's auto-clamped handles, per
    component. For key i with neighbours (t_a, y_a) before and (t_b, y_b) after:

        m = ((y_i - y_a) / (t_i - t_a) + (y_b - y_i) / (t_b - t_i)) / 2   (mean of the two chord slopes)
        left handle  y_i - m (t_i - t_a) / 3,   right handle  y_i + m (t_b - t_i) / 3

    then clamped: a key that is a local extreme (y_a and y_b both >= or both <= y_i) gets flat
    handles; a handle past its neighbour's value is pulled back to it and the other handle
    follows to stay collinear. The first and last keys are flat under constant extrapolation
    (Blender's automatic ease in and out) and follow the chord to their neighbour under linear.
    """
    times, values = np.asarray(times, dtype=np.float64), np.asarray(values, dtype=np.float64)
    t_prev, y_prev, t_next, y_next = _neighbours(times, values, extrapolate)
    span_a, span_b = (times - t_prev)[:, None], (t_next - times)[:, None]
    slope = ((values - y_prev) / span_a + (y_next - values) / span_b) / 2
    left, right = values - slope * span_a / 3, values + slope * span_b / 3
    d_prev, d_next = y_prev - values, y_next - values
    clamped = np.ones(values.shape, dtype=bool)
    if extrapolate not in ("cycle", "cycle_offset"):  # an end has only its mirror: no clamping
        clamped[[0, -1]] = False
    extreme = clamped & (((d_prev <= 0) & (d_next <= 0)) | ((d_prev >= 0) & (d_next >= 0)))
    rising = d_prev <= 0  # coming up to the key (where it is not an extreme)
    left_past = clamped & ~extreme & np.where(rising, y_prev > left, y_prev < left)
    right_past = clamped & ~extreme & np.where(rising, y_next < right, y_next > right)
    left = np.where(extreme, values, np.where(left_past, y_prev, left))
    right = np.where(extreme, values, np.where(right_past, y_next, right))
    # the pulled-back handle wins; the other is set collinear with it through the key
    right = np.where(left_past | extreme, values + (values - left) * span_b / span_a, right)
    left = np.where(right_past & ~left_past & ~extreme, values - (right - values) * span_a / span_b, left)
    tangent_in, tangent_out = (values - left) / (span_a / 3), (right - values) / (span_b / 3)
    if extrapolate == "constant":
        tangent_in[[0, -1]] = tangent_out[[0, -1]] = 0.0
    return tangent_in, tangent_out


def hermite_points(times, values, tangent_in, tangent_out, interpolation) -> np.ndarray:
    """Bezier control points (4(K-1), D) of the curve through ``values`` (K, D) at ``times``
    (K,) with tangents ``tangent_in``/``tangent_out`` (K, D, value per second) and one
    interpolation name per segment (K-1 of them; see the module docstring). This is also
    glTF's CUBICSPLINE (in-tangent a_i, out-tangent b_i) and, with all "linear", its LINEAR;
    "constant" is its STEP."""
    times, values = np.asarray(times, dtype=np.float64), np.asarray(values, dtype=np.float64)
    start, end = values[:-1], values[1:]
    third = (np.diff(times) / 3)[:, None]
    kind = np.asarray(interpolation)[:, None, None]
    delta = end - start
    bezier = np.stack([start, start + tangent_out[:-1] * third, end - tangent_in[1:] * third, end], axis=1)
    linear = np.stack([start, start + delta / 3, start + 2 * delta / 3, end], axis=1)
    constant = np.stack([start] * 4, axis=1)
    points = np.where(kind == BEZIER, bezier, np.where(kind == LINEAR, linear, constant))
    return points.reshape(-1, values.shape[1])


def _slope(handle) -> np.ndarray:
    dt, dv = handle
    return np.asarray(dv, dtype=np.float64) / dt


def key_tangents(keys: list[Key], extrapolate: str) -> tuple[np.ndarray, np.ndarray]:
    """In and out tangents (K, D) of ``keys``: automatic, except where a key has handles; a
    key with one handle gets the other aligned to it (Blender's aligned handles), a key with
    both keeps both (a broken tangent, e.g. a bounce)."""
    times = np.array([key.time for key in keys])
    values = np.array([key.value for key in keys])
    tangent_in, tangent_out = auto_clamped_tangents(times, values, extrapolate)
    for i, key in enumerate(keys):  # at load, once per key: not on a tick
        given_in = None if key.handle_in is None else _slope(key.handle_in)
        given_out = None if key.handle_out is None else _slope(key.handle_out)
        if given_in is not None or given_out is not None:
            tangent_in[i] = given_in if given_in is not None else given_out
            tangent_out[i] = given_out if given_out is not None else given_in
    return tangent_in, tangent_out


def compile_keys(keys: list[Key], interpolation: str = BEZIER, extrapolate: str = "constant"):
    """(times (K,), points (4(K-1), D)) of a KeyframeBezierSpline through ``keys`` (at least
    two, times strictly increasing), each key's interpolation defaulting to ``interpolation``."""
    times = np.array([key.time for key in keys])
    values = np.array([key.value for key in keys])
    tangent_in, tangent_out = key_tangents(keys, extrapolate)
    kinds = segment_kinds(keys, interpolation)
    return times, hermite_points(times, values, tangent_in, tangent_out, kinds)


def segment_kinds(keys: list[Key], interpolation: str) -> list[str]:
    """The interpolation of each of the K-1 segments: its first key's, else the curve's."""
    return [key.interpolation or interpolation for key in keys[:-1]]
