"""Animator: clips from glTF animations and BVH files, each with a speed, an offset, looping, a
weight curve, a bone mask and a blend mode, mixed on a character's joints (docs/animation.md).

``animator:`` goes on the entity that holds the character: a ``skeleton:`` (BVH) or a ``gltf:``
model. Its joints become quaternion entities driven by AnimatorSystem every step (the file's own
animation and the skeleton's keyframes stop playing on them)::

    animator:
      clips:
        - {name: march, gltf: 0}
        - {name: walk, bvh: walk.bvh, weight: {keys: [[0.25, 0], [0.75, 1]], interpolation: linear}}
        - {name: wave, bvh: wave.bvh, mask: [RightArm], layer: 1}
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import yaml

from ecs_anim.components.curves import BEZIER, INTERPOLATIONS, compile_keys
from ecs_anim.components.keys_schema import Keys
from ecs_anim.components.variation import EXTRAPOLATIONS, KeyframeBezierSpline
from ecs_anim.schema import (INVALID, AnyValue, Bool, Either, Enum, Float, Int, List, Record, Schema, Str, describe)

BLENDS = ("override", "additive")
NAMINGS = ("auto", "mixamo", "cmu", "exact")


def _scalar_keys(node):
    """A copy of a keys node whose ``[t, w]`` values are one-item lists ``[t, [w]]`` (so the
    vector key reader checks them, with the marks of the file)."""
    def wrap(value):
        if isinstance(value, yaml.ScalarNode):
            return yaml.SequenceNode("tag:yaml.org,2002:seq", [value], value.start_mark, value.end_mark)
        return value

    items = []
    for item in node.value if isinstance(node, yaml.SequenceNode) else ():
        if isinstance(item, yaml.SequenceNode) and len(item.value) == 2:
            item = yaml.SequenceNode(item.tag, [item.value[0], wrap(item.value[1])], item.start_mark, item.end_mark)
        elif isinstance(item, yaml.MappingNode):
            item = yaml.MappingNode(item.tag, [(k, wrap(v) if k.value == "value" else v) for k, v in item.value],
                                    item.start_mark, item.end_mark)
        items.append(item)
    return yaml.SequenceNode(node.tag, items, node.start_mark, node.end_mark) if isinstance(node, yaml.SequenceNode) else node


class WeightCurve(Schema):
    """A weight: a number, or a curve ``{keys: [[time, weight], ...], interpolation, extrapolate}``
    in the key syntax of variation: (docs/scene-format.md, "Keys"), at absolute time. Returns a
    float or a KeyframeBezierSpline of one dimension."""

    expected = "a number or {keys: [[time, weight], ...]}"

    def __init__(self, default=1.0, *, doc=""):
        self.default, self.doc = default, doc
        self.record = Record({
            "keys": Keys(1),
            "interpolation": Enum(INTERPOLATIONS, default=BEZIER, doc="keys: the interpolation of every key that does not say"),
            "extrapolate": Enum(EXTRAPOLATIONS, default="constant", doc="the weight before the first and after the last key"),
        })

    def check(self, node, where):
        if isinstance(node, yaml.ScalarNode):
            return Float(min=0.0).check(node, where)
        if not isinstance(node, yaml.MappingNode):
            return where.fail(node, f"expected {self.expected}, got {describe(node)}")
        node = yaml.MappingNode(node.tag, [(k, _scalar_keys(v) if k.value == "keys" else v) for k, v in node.value],
                                node.start_mark, node.end_mark)
        value = self.record.check(node, where)
        if value is INVALID:
            return INVALID
        times, points = compile_keys(value["keys"], value["interpolation"], value["extrapolate"])
        return KeyframeBezierSpline(times, points, value["extrapolate"], last=value["keys"][-1].value)

    def json_type(self):
        record = self.record.json_type()
        pair = {"type": "array", "prefixItems": [{"type": "number"}, {"type": "number"}], "minItems": 2, "maxItems": 2}
        key = {"type": "object", "properties": {"time": {"type": "number", "description": "seconds"},
                                                 "value": {"type": "number", "description": "the weight at the key"},
                                                 "interpolation": {"type": "string", "enum": list(INTERPOLATIONS),
                                                                   "description": "of the segment after this key"}},
               "required": ["time", "value"], "additionalProperties": False}
        record["properties"]["keys"] = {"type": "array", "minItems": 2, "items": {"anyOf": [pair, key]},
                                        "description": "keys [time, weight] or {time, value, interpolation}, at "
                                                       "least two, times strictly increasing"}
        return {"anyOf": [{"type": "number", "minimum": 0}, record]}


class BoneMap(Schema):
    """``map: {clip bone: character bone, ...}``; a null value leaves the clip bone out. Returns a dict."""

    expected = "a mapping of clip bone to character bone"

    def __init__(self, default=None, *, doc=""):
        self.default, self.doc = default, doc

    def check(self, node, where):
        if not isinstance(node, yaml.MappingNode):
            return where.fail(node, f"expected {self.expected}, got {describe(node)}")
        out = {}
        for key, value in node.value:
            if not isinstance(key, yaml.ScalarNode) or not isinstance(value, yaml.ScalarNode):
                return where.fail(value, f"expected clip bone: character bone (two names), got {describe(value)}")
            out[key.value] = None if value.tag.endswith(":null") else value.value
        return out

    def json_type(self):
        return {"type": "object", "additionalProperties": {"type": ["string", "null"]}}


def _one_source(value, nodes, node, where):
    given = [key for key in ("gltf", "bvh") if value[key] is not None]
    if len(given) != 1:
        return where.fail(node, "a clip comes from one place: gltf: (an animation of a glTF file) or bvh: (a BVH "
                                f"file), got {' and '.join(given) if given else 'neither'}")
    if value["file"] is not None and value["gltf"] is None:
        return where.child("file").fail(nodes["file"], "file: names the glTF file of gltf: (give gltf: too, or "
                                                       "bvh: for a BVH file)")
    return value


CLIP_SCHEMA = Record(
    {
        "name": Str(doc="the clip's name, unique in the animator (the overlay lists it)"),
        "gltf": AnyValue(default=None, like=Either(Str(), Int()),
                         doc="an animation of a glTF file, by name or index: of this entity's gltf: model (played as "
                             "it is), or of file: (retargeted)"),
        "file": Str(default=None, doc="with gltf:, another .gltf or .glb file (relative to the scene file) whose "
                                      "skeleton is retargeted onto this character"),
        "bvh": Str(default=None, doc="a BVH file, relative to the scene file, retargeted onto this character "
                                     "(docs/animation.md, Retargeting)"),
        "names": Enum(NAMINGS, default="auto", doc="the naming convention of the clip's bones: auto (found from the "
                                                   "names), mixamo, cmu, or exact"),
        "map": BoneMap(default=None, doc="clip bone -> character bone (null: leave the clip bone out), over the "
                                         "pairs the names make"),
        "speed": Float(default=1.0, doc="clip seconds per scene second (negative: backwards)"),
        "offset": Float(default=0.0, doc="seconds into the clip at scene time 0"),
        "loop": Bool(default=True, doc="wrap around at the clip's end (else hold its first and last pose)"),
        "weight": WeightCurve(default=1.0, doc="how much the clip counts: a number >= 0 or keys [[time, weight], ...] "
                                               "at scene time"),
        "mask": List(Str(), default=None, min_items=1,
                     doc="the character's bones the clip moves, each with the bones below it (default all)"),
        "blend": Enum(BLENDS, default="override",
                      doc="override: mixed with the layer's other clips over the layers below; additive: its change "
                          "from its first frame added on top"),
        "layer": Int(default=0, min=0, max=15, doc="layers apply in increasing order, each over the ones below"),
    },
    validate=_one_source,
    doc="one clip",
)


ANIMATOR_SCHEMA = Record(
    {"clips": List(CLIP_SCHEMA, min_items=1, doc="the clips, in order (docs/animation.md)")},
    doc="clips mixed on this entity's skeleton: or gltf: joints, with weights, masks and layers",
)


@dataclass(slots=True)
class Clip:
    """One clip baked onto the animator's joints at load.

    times       : (F,) float64, seconds from 0, increasing
    translation : (F, J, 3) float64, metres, local (additive clips: the change from frame 0)
    rotation    : (F, J, 4) float64, unit quaternions, local (additive: q0^-1 q), continuous over frames
    scale       : (F, J, 3) float64 (additive: the ratio to frame 0)
    joints      : (K,) int64, the animator joints (indices) it moves: those its source drives, in its mask
    weight      : a float, or a KeyframeBezierSpline (1-D) at scene time
    """

    name: str
    source: str
    times: np.ndarray
    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray
    joints: np.ndarray
    speed: float = 1.0
    offset: float = 0.0
    loop: bool = True
    weight: object = 1.0
    blend: str = "override"
    layer: int = 0

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def local_time(self, t: float) -> float:
        """Clip seconds at scene time t: offset + speed t, wrapped (loop) or held at the ends."""
        tau = self.offset + self.speed * t
        end = self.duration
        if end <= 0:
            return 0.0
        return tau % end if self.loop else min(max(tau, 0.0), end)

    def weight_at(self, t: float) -> float:
        w = self.weight
        return float(w) if not isinstance(w, KeyframeBezierSpline) else max(float(w.evaluate(t)[0]), 0.0)


@dataclass(slots=True)
class Animator:
    """A character's joints and the clips that move them (AnimatorSystem mixes them each step).

    joints      : list[int], entity ids of the character's joints, parents before children
    names       : their bone names (without the entity prefix)
    parents     : (J,) int64, index of each joint's parent joint, -1 for a root
    rest_*      : (J, 3), (J, 4), (J, 3) float64: the rest pose's local translation, rotation, scale
    clips       : list[Clip]
    weights     : (C,) float64, each clip's weight at the last step (what the overlay shows)
    """

    joints: list[int] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    parents: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    rest_translation: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    rest_rotation: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    rest_scale: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    clips: list[Clip] = field(default_factory=list)
    weights: np.ndarray = field(default_factory=lambda: np.zeros(0))

    schema = ANIMATOR_SCHEMA
