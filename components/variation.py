"""Variation: keyframed cubic Bezier splines that drive transform properties over time."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecs_anim.components.curves import BEZIER, INTERPOLATIONS, compile_keys
from ecs_anim.components.keys_schema import Keys
from ecs_anim.components.bezier import (  # noqa: F401 - re-exported: the curves a Variation holds
    COMPILED_FROM, EXTRAPOLATIONS, KeyframeBezierSpline, SplineGroup, fold_time,
)
from ecs_anim.components.orientation import EXTRAPOLATIONS as ROTATION_EXTRAPOLATIONS, OrientationSpline
from ecs_anim.schema import INVALID, Array, Enum, Float, List, Record, child_node


def _check_spline(value, nodes, node, where):
    if "keys" in nodes:
        for raw in ("times", "points"):
            if raw in nodes:
                return where.child(raw).fail(nodes[raw], "give keys: or times: with points:, not both")
        return value["keys"]
    if "interpolation" in nodes:
        return where.child("interpolation").fail(nodes["interpolation"], "interpolation applies to keys:; "
                                                 "times: with points: are Bezier control points already")
    for raw in ("times", "points"):
        if raw not in nodes:
            return where.child(raw).fail(node, f"missing required key {raw}: (or give keys: [[time, value], ...])")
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
    return KeyframeBezierSpline(times, points, value["extrapolate"])


def _check_curve(value, nodes, node, where):
    """A property's curve: the raw form as it is, keys compiled to Bezier segments."""
    checked = _check_spline(value, nodes, node, where)
    if checked is INVALID or isinstance(checked, KeyframeBezierSpline):
        return checked
    times, points = compile_keys(checked, value["interpolation"], value["extrapolate"])
    return KeyframeBezierSpline(times, points, value["extrapolate"], last=checked[-1].value)


def curve_fields(dimensions: int) -> dict:
    """The YAML keys of one curve: ``keys:`` (with ``interpolation:``) or ``times:`` with
    ``points:``, and ``extrapolate:`` for either."""
    return {
        "keys": Keys(dimensions),
        "interpolation": Enum(INTERPOLATIONS, default=BEZIER, doc="keys: the interpolation of every key that does not say"),
        "extrapolate": Enum(EXTRAPOLATIONS, default="constant", doc="the value before the first and after the last key (keys and raw form)"),
        "times": List(Float(), min_items=2, default=None,
                      doc="raw form: seconds, K+1 strictly increasing times for K segments"),
        "points": Array(dimensions, default=None,
                        doc="raw form: exactly 4K control points, four per segment, in the property's unit"),
    }


def spline_schema(dimensions: int = 3) -> Record:
    """Schema of one keyframed curve: ``{keys: [[t, value], ...], interpolation, extrapolate}``
    or the raw Bezier form ``{times: [...], points: [[...], ...]}``."""
    return Record(curve_fields(dimensions), default=None, validate=_check_curve,
                  doc="a keyframed curve, evaluated at the absolute simulation time: keys, or times with points")


PROPERTIES = ("translation", "rotation", "scale")


def _check_orientation(value, nodes, node, where):
    """An orientation curve: quaternion keys or raw points, never a zero quaternion."""
    if value["extrapolate"] not in ROTATION_EXTRAPOLATIONS:
        return where.child("extrapolate").fail(
            nodes["extrapolate"], f"an orientation extrapolates as {', '.join(ROTATION_EXTRAPOLATIONS)}, "
                                  f"got {value['extrapolate']!r} (a rotation has no single linear continuation)")
    checked = _check_spline(value, nodes, node, where)
    if checked is INVALID:
        return checked
    rows = checked.points if isinstance(checked, KeyframeBezierSpline) else [key.value for key in checked]
    for i, row in enumerate(rows):
        if np.linalg.norm(row) < 1e-9:
            form = f"points[{i}]" if isinstance(checked, KeyframeBezierSpline) else f"keys[{i}]"
            return where.child(form).fail(node, "a quaternion [x, y, z, w] of length 0 is no rotation "
                                                "(the identity is [0, 0, 0, 1])")
    if isinstance(checked, KeyframeBezierSpline):
        return OrientationSpline.from_points(checked.times, checked.points, value["extrapolate"])
    return OrientationSpline.from_keys(checked, value["interpolation"], value["extrapolate"])


def _one_rotation(value, nodes, node, where):
    if "rotation" in nodes and "orientation" in nodes:
        return where.child("orientation").fail(
            nodes["orientation"], "an entity's rotation is Euler degrees (rotation:) or a quaternion "
                                  "(orientation:), never both")
    return value


@dataclass(slots=True)
class Variation:
    """Splines that drive an entity's Transform properties; a missing one leaves the authored value.

    splines : property name -> curve: "translation", "rotation" or "scale" -> KeyframeBezierSpline
              whose values are metres, degrees or scale factors; "orientation" ->
              OrientationSpline of unit quaternions [x, y, z, w] (never with "rotation").
    """

    splines: dict[str, "KeyframeBezierSpline | OrientationSpline"] = field(default_factory=dict)

    schema = Record({**{name: spline_schema(3) for name in PROPERTIES},
                     "orientation": Record(curve_fields(4), default=None, validate=_check_orientation,
                                           doc="a keyframed curve of unit quaternions [x, y, z, w]; it makes the "
                                               "entity's rotation a quaternion (no rotation curve beside it)")},
                    validate=_one_rotation,
                    doc="keyframed curves driving transform properties; one left out keeps its transform value")

    @classmethod
    def from_yaml(cls, value: dict, ctx) -> "Variation":
        variation = cls({name: spline for name, spline in value.items() if spline is not None})
        if "orientation" in variation.splines or "rotation" in variation.splines:
            ctx.defer(lambda: _check_rotation_mode(variation, ctx))
        return variation


def _check_rotation_mode(variation: Variation, ctx) -> None:
    """The Transform's rotation is of the kind the curves drive: quaternion curves need no Euler
    rotation in transform: (and turn the Transform to quaternion mode), Euler curves no
    transform orientation:."""
    from ecs_anim.components.transform import Transform

    transform = ctx.app.try_component(ctx.entity, Transform)
    if transform is None or ctx.reported("transform"):
        return
    if "orientation" in variation.splines and transform.orientation is None:
        if np.any(transform.rotation != 0):
            ctx.error("orientation: keys drive a quaternion, but transform: has an Euler rotation; an "
                      "entity's rotation is one or the other (give transform: {orientation: [x, y, z, w]})",
                      child_node(ctx.node, "orientation"), key="variation.orientation")
            return
        transform.orientation = np.array([0.0, 0.0, 0.0, 1.0])
    if "rotation" in variation.splines and transform.orientation is not None:
        ctx.error("rotation: keys drive Euler degrees, but transform: has an orientation (a quaternion); an "
                  "entity's rotation is one or the other (use orientation: keys)", child_node(ctx.node, "rotation"),
                  key="variation.rotation")
