"""The YAML of keys: ``keys: [[time, value], {time, value, interpolation, in, out}, ...]`` and
their handles, checked with located messages and returned as components.curves.Key."""

from __future__ import annotations

import yaml

from ecs_anim.components.curves import INTERPOLATIONS, Key
from ecs_anim.schema import INVALID, Enum, Float, Record, Schema, Vec, describe


def _time_and_value(dimensions: int) -> dict:
    """JSON Schema of ``[number, [dimensions numbers]]``."""
    return {"type": "array", "prefixItems": [{"type": "number"}, Vec(dimensions).json_type()],
            "minItems": 2, "maxItems": 2}


class Handle(Schema):
    """A handle ``[dt, [dv, ...]]``: offsets from its key in seconds and in value; ``sign`` -1
    for ``in`` (before the key), +1 for ``out``."""

    def __init__(self, dimensions: int, sign: int, default=None):
        self.dimensions, self.sign, self.default = dimensions, sign, default
        self.expected = f"[dt, [{', '.join(['dv'] * dimensions)}]]"

    doc = "handle offsets from the key: seconds, then value; only the slope dv/dt is used"
    beyond = "dt < 0 for in, dt > 0 for out"

    def check(self, node, where):
        if not isinstance(node, yaml.SequenceNode) or len(node.value) != 2:
            return where.fail(node, f"expected a handle {self.expected} (time and value offsets from the key), "
                                    f"got {describe(node)}")
        dt = Float().check(node.value[0], where)
        dv = Vec(self.dimensions).check(node.value[1], where)
        if dt is INVALID or dv is INVALID:
            return INVALID
        if dt * self.sign <= 0:
            side = "before the key (dt < 0) for in" if self.sign < 0 else "after the key (dt > 0) for out"
            return where.fail(node.value[0], f"a handle points {side}, got dt = {dt:g}")
        return dt, dv

    def json_type(self):
        return _time_and_value(self.dimensions)


def _key_record(dimensions: int) -> Record:
    return Record({
        "time": Float(doc="seconds"),
        "value": Vec(dimensions),
        "interpolation": Enum(INTERPOLATIONS, default=None, doc="of the segment after this key"),
        "in": Handle(dimensions, -1),
        "out": Handle(dimensions, +1),
    })


class Keys(Schema):
    """``keys:``: a list of at least two keys, each ``[time, value]`` or ``{time, value,
    interpolation, in, out}``, times strictly increasing; returns a list of Key."""

    def __init__(self, dimensions: int, default=None):
        self.dimensions, self.default = dimensions, default
        self.record = _key_record(dimensions)
        self.expected = "a list of keys [time, value]"

    doc = "keys [time, value] or {time, value, interpolation, in, out}, at least two"
    beyond = "times strictly increasing"

    def check(self, node, where):
        if not isinstance(node, yaml.SequenceNode) or len(node.value) < 2:
            count = f" with {len(node.value)} key" if isinstance(node, yaml.SequenceNode) else ""
            return where.fail(node, f"expected {self.expected}, at least two, got {describe(node)}{count} "
                                    f"(a value that never changes belongs in transform:)")
        keys = [self._key(item, where.child(i)) for i, item in enumerate(node.value)]
        if any(key is INVALID for key in keys):
            return INVALID
        for i in range(1, len(keys)):
            if keys[i].time <= keys[i - 1].time:
                return where.child(i).fail(_time_node(node.value[i]),
                                           f"key times must increase strictly, got {keys[i].time:g} after "
                                           f"{keys[i - 1].time:g}")
        return keys

    def json_type(self):
        pair = _time_and_value(self.dimensions)
        return {"type": "array", "minItems": 2, "items": {"anyOf": [pair, self.record.json_schema()]}}

    def _key(self, node, where):
        if isinstance(node, yaml.MappingNode):
            fields = self.record.check(node, where)
            if fields is INVALID:
                return INVALID
            return Key(fields["time"], fields["value"], fields["interpolation"], fields["in"], fields["out"])
        if not isinstance(node, yaml.SequenceNode) or len(node.value) != 2:
            return where.fail(node, f"expected a key [time, [{', '.join(['v'] * self.dimensions)}]] or "
                                    f"{{time: t, value: [...], interpolation: ..., in: ..., out: ...}}, "
                                    f"got {describe(node)}")
        time, value = Float().check(node.value[0], where), Vec(self.dimensions).check(node.value[1], where)
        return INVALID if time is INVALID or value is INVALID else Key(time, value)


def _time_node(key_node):
    if isinstance(key_node, yaml.MappingNode):
        return next((v for k, v in key_node.value if k.value == "time"), key_node)
    return key_node.value[0]
