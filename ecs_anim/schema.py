"""A small schema language that validates YAML nodes and keeps their file positions.

A plugin describes each component's YAML with these types; the scene loader checks the node
tree against them, so every problem is reported at its own line and column, all at once::

    EMITTER = Record({
        "count": Int(default=100, min=1, max=50_000_000),
        "speed": Range(default=(0.0, 1.0), min=0.0),
        "color": Vec(3, default=(1, 1, 1)),
    })

``Schema.check(node, where)`` returns the Python value (defaults filled in, numbers as
floats, arrays as numpy) or ``INVALID`` after recording a problem. ``Schema.json_schema()``
describes the same rules as JSON Schema (draft 2020-12) for editors: type, bounds, lengths,
enums, default and the ``doc`` text as its ``description``; what JSON Schema cannot say (min <=
max, references to entities, a ``validate`` function's checks) stays in ``check`` and is said
in the description.
"""

from __future__ import annotations

import difflib as _difflib
import math as _math
import re as _re
from dataclasses import dataclass as _dataclass
from typing import Any as _Any, Callable as _Callable

import numpy as _np
import yaml as _yaml

from .errors import Problems as _Problems

INVALID = object()
"""Returned by a check that failed; the problem is already recorded."""

_REQUIRED = object()


def python_value(node: _yaml.Node) -> _Any:
    """Plain Python value of a YAML node (safe tags only). A constructor per call: one keeps
    every node and value it ever built (``constructed_objects``), which grew without bound
    over live reloads."""
    return _yaml.constructor.SafeConstructor().construct_object(node, deep=True)


def describe(node: _yaml.Node) -> str:
    """Short text of what the user wrote, for 'got ...' in messages."""
    try:
        text = repr(python_value(node))
    except Exception:  # noqa: BLE001 - an odd node still gets a message: what was written
        text = (_written(node) if isinstance(node, _yaml.ScalarNode)
                else f"a deeply nested {'list' if isinstance(node, _yaml.SequenceNode) else 'mapping'}")
    return text if len(text) <= 60 else text[:57] + "..."


def _written(node: _yaml.ScalarNode) -> str:
    """A tagged scalar as the user wrote it: ``!!int 'abc'``."""
    tag = node.tag.replace("tag:yaml.org,2002:", "!!")
    return f"{tag} {node.value!r}"


@_dataclass(slots=True)
class Where:
    """Where a check happens: problem sink, entity name and dotted key path."""

    problems: _Problems
    entity: str | None = None
    key: str | None = None

    def child(self, key: str | int) -> "Where":
        if isinstance(key, int):
            path = f"{self.key}[{key}]" if self.key else f"[{key}]"
        else:
            path = f"{self.key}.{key}" if self.key else key
        return Where(self.problems, self.entity, path)

    def fail(self, node, message: str):
        self.problems.add(node, message, entity=self.entity, key=self.key)
        return INVALID


class Schema:
    """Base of all schema types; ``default`` is used when a record key is absent."""

    default: _Any = _REQUIRED
    expected: str = "a value"
    doc: str = ""  #: one line for people: units and meaning (docs tables, editor hover)
    beyond: str = ""  #: what check() enforces that JSON Schema cannot say (added to the description)

    def check(self, node: _yaml.Node, where: Where) -> _Any:
        raise TypeError(f"{type(self).__name__} must implement check(node, where)")

    @property
    def required(self) -> bool:
        return self.default is _REQUIRED

    def json_schema(self) -> dict:
        """This schema as a JSON Schema (draft 2020-12) object: ``json_type()`` plus the
        description (``doc``, then ``beyond``) and the default when there is one."""
        out = self.json_type()
        text = "; ".join(t for t in (self.doc, self.beyond) if t)
        if text:
            out["description"] = text
        if self.default is not _REQUIRED and self.default is not None:
            out["default"] = json_value(self.default)
        return out

    def json_type(self) -> dict:
        """The JSON Schema keywords of the value's type and bounds (no description, no default)."""
        return {}


def json_value(value: _Any) -> _Any:
    """A default as plain JSON: tuples and arrays become lists."""
    if isinstance(value, dict):
        return {key: json_value(item) for key, item in value.items()}
    if isinstance(value, (tuple, list, _np.ndarray)):
        return [json_value(v) for v in value]
    if isinstance(value, _np.generic):
        return value.item()
    return value


def _number_json(kind: str, min=None, max=None, positive=False) -> dict:
    out: dict[str, _Any] = {"type": kind}
    if min is not None:
        out["minimum"] = min
    if positive and (min is None or min <= 0):
        out["exclusiveMinimum"] = 0
    if max is not None:
        out["maximum"] = max
    return out


_EXPONENT_FLOAT = _re.compile(r"[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+")
"""``1e9``, ``2E-3``: numbers in YAML 1.2 that PyYAML (YAML 1.1, which wants a dot) reads as strings."""


_LEADING_ZERO = _re.compile(r"[-+]?0[0-7_]+")
"""``010``: ten in YAML 1.2, but octal eight in YAML 1.1 (PyYAML); read as ten."""


def _number(node: _yaml.Node, where: Where, expected: str, integer: bool = False):
    plain_exponent = (isinstance(node, _yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:str"
                      and not node.style and _EXPONENT_FLOAT.fullmatch(node.value) is not None)
    if not isinstance(node, _yaml.ScalarNode) or not plain_exponent and node.tag not in (
        "tag:yaml.org,2002:int",
        "tag:yaml.org,2002:float",
    ):
        return where.fail(node, f"expected {expected}, got {describe(node)}")
    if not node.style and node.tag in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float") and ":" in node.value:
        # YAML 1.1 reads 1:30 as 90 (base 60): almost never what a scene author meant
        return where.fail(node, f"expected {expected}, got {node.value} (YAML 1.1 would read it in base 60 as "
                                f"{python_value(node):g}; write the number itself)")
    if not node.style and node.tag == "tag:yaml.org,2002:int" and _LEADING_ZERO.fullmatch(node.value):
        value = int(node.value.replace("_", ""), 10)  # 010 is ten (YAML 1.2), not octal eight (YAML 1.1)
        return value if integer else float(value)
    try:  # an explicit tag on text that is no number (!!int abc) fails here
        value = python_value(node) if not plain_exponent else float(node.value.replace("_", ""))
    except (ValueError, TypeError):
        return where.fail(node, f"expected {expected}, got {_written(node)} (not a number)")
    if integer:
        if node.tag != "tag:yaml.org,2002:int":
            return where.fail(node, f"expected {expected}, got {describe(node)}")
        return int(value)
    try:
        value = float(value)
    except OverflowError:  # an integer with hundreds of digits
        value = _math.inf
    if not _math.isfinite(value):
        return where.fail(node, f"expected a finite number, got {_short(node.value)}")
    if abs(value) > MAX_MAGNITUDE:
        return where.fail(node, f"must be between -{MAX_MAGNITUDE:g} and {MAX_MAGNITUDE:g} (the range the simulation "
                                f"computes in), got {_short(node.value)}")
    return value


MAX_MAGNITUDE = 1e18
"""Largest magnitude of any number in a scene: particle and vertex state is float32 (up to
3.4e38), so two such numbers multiplied (a position by a scale) still fit."""

MIN_POSITIVE = 1e-18
"""Smallest value of a ``positive`` number (a mass, a period, a timestep): systems divide by
them, and the quotient must stay within MAX_MAGNITUDE's range (5e-324 validated, then divided by zero)."""


def _short(text: str) -> str:
    return text if len(text) <= 40 else f"{text[:20]}...{text[-8:]} ({len(text)} characters)"


class Float(Schema):
    """A finite number, optionally bounded; ``positive`` excludes zero."""

    def __init__(self, default=_REQUIRED, *, min=None, max=None, positive=False, doc=""):
        self.default, self.min, self.max, self.positive, self.doc = default, min, max, positive, doc
        self.expected = "a positive number" if positive else "a number"

    def check(self, node, where):
        value = _number(node, where, self.expected)
        if value is INVALID:
            return value
        return _bounded(node, where, value, self)

    def json_type(self):
        return _number_json("number", self.min, self.max, self.positive)


class Int(Schema):
    """A whole number, optionally bounded."""

    def __init__(self, default=_REQUIRED, *, min=None, max=None, doc=""):
        self.default, self.min, self.max, self.positive, self.doc = default, min, max, False, doc
        self.expected = "a whole number"

    def check(self, node, where):
        value = _number(node, where, self.expected, integer=True)
        if value is INVALID:
            return value
        return _bounded(node, where, value, self)

    def json_type(self):
        return _number_json("integer", self.min, self.max)


def _bounded(node, where, value, schema):
    if schema.positive and value <= 0:
        return where.fail(node, f"must be positive, got {value:g}")
    if schema.positive and value < MIN_POSITIVE and (schema.min is None or schema.min < MIN_POSITIVE):
        return where.fail(node, f"must be at least {MIN_POSITIVE:g} (systems divide by it), got {value:g}")
    if schema.min is not None and value < schema.min:
        return where.fail(node, f"must be at least {schema.min:g}, got {value:g}")
    if schema.max is not None and value > schema.max:
        return where.fail(node, f"must be at most {schema.max:g}, got {value:g}")
    return value


class Str(Schema):
    """A string."""

    expected = "a string"

    def __init__(self, default=_REQUIRED, *, doc=""):
        self.default, self.doc = default, doc

    def check(self, node, where):
        if not isinstance(node, _yaml.ScalarNode) or node.tag != "tag:yaml.org,2002:str":
            return where.fail(node, f"expected a string, got {describe(node)}")
        return node.value

    def json_type(self):
        return {"type": "string"}


class Bool(Schema):
    """true or false."""

    expected = "true or false"

    def __init__(self, default=_REQUIRED, *, doc=""):
        self.default, self.doc = default, doc

    def check(self, node, where):
        if not isinstance(node, _yaml.ScalarNode) or node.tag != "tag:yaml.org,2002:bool":
            return where.fail(node, f"expected true or false, got {describe(node)}")
        try:
            return bool(python_value(node))
        except (KeyError, ValueError):  # !!bool maybe
            return where.fail(node, f"expected true or false, got {node.value!r}")

    def json_type(self):
        return {"type": "boolean"}


class Enum(Schema):
    """One string out of a fixed set."""

    def __init__(self, options, default=_REQUIRED, *, doc=""):
        self.options, self.default, self.doc = tuple(options), default, doc
        self.expected = "one of " + ", ".join(self.options)

    def check(self, node, where):
        value = Str().check(node, where)
        if value is INVALID:
            return value
        if value not in self.options:
            return where.fail(node, f"expected {self.expected}, got {value!r}{_did_you_mean(value, self.options)}")
        return value

    def json_type(self):
        return {"type": "string", "enum": list(self.options)}


class Vec(Schema):
    """A list of ``n`` finite numbers, returned as a float64 array (n,); ``nonzero``: not all 0
    (a direction or a normal)."""

    def __init__(self, n: int, default=_REQUIRED, *, min=None, positive=False, nonzero=False, doc=""):
        self.n, self.min, self.positive, self.nonzero, self.doc = n, min, positive, nonzero, doc
        self.default = default if default is _REQUIRED or default is None else tuple(float(x) for x in default)
        self.expected = f"a list of {n} numbers"

    def check(self, node, where):
        if not isinstance(node, _yaml.SequenceNode) or len(node.value) != self.n:
            length = f" of length {len(node.value)}" if isinstance(node, _yaml.SequenceNode) else ""
            return where.fail(node, f"expected {self.expected}, got {describe(node)}{length}")
        item = Float(min=self.min, positive=self.positive)
        values = [item.check(v, where) for v in node.value]
        if any(v is INVALID for v in values):
            return INVALID
        if self.nonzero and not any(values):
            return where.fail(node, f"must be a non-zero vector, got {[0] * self.n}")
        return _np.array(values, dtype=_np.float64)

    def json_type(self):
        out = _fixed_list(_number_json("number", self.min, positive=self.positive), self.n)
        if self.nonzero:
            out["not"] = {"items": {"const": 0}}  # not all zero
        return out


def _fixed_list(item: dict, n: int) -> dict:
    return {"type": "array", "items": item, "minItems": n, "maxItems": n}


class Range(Schema):
    """``[min, max]`` with min <= max, returned as a tuple of floats."""

    beyond = "[min, max] with min <= max"

    def __init__(self, default=_REQUIRED, *, min=None, doc=""):
        self.min, self.doc = min, doc
        self.default = default if default is _REQUIRED or default is None else (float(default[0]), float(default[1]))
        self.expected = "[min, max] with min <= max"

    def check(self, node, where):
        value = Vec(2, min=self.min).check(node, where)
        if value is INVALID:
            return value
        if value[0] > value[1]:
            return where.fail(node, f"must be {self.expected}, got [{value[0]:g}, {value[1]:g}]")
        return float(value[0]), float(value[1])

    def json_type(self):
        return _fixed_list(_number_json("number", self.min), 2)


class Array(Schema):
    """A list of rows of ``columns`` numbers, returned as an (N, columns) array.

    ``integer`` asks for whole numbers (faces, indices); ``ragged`` allows rows whose length
    is in ``columns`` (a tuple), returned as a list of tuples.
    """

    def __init__(self, columns, default=_REQUIRED, *, integer=False, min_rows=0, max_rows=50_000_000, doc=""):
        self.columns = columns if isinstance(columns, tuple) else (columns,)
        self.default, self.integer, self.min_rows, self.max_rows, self.doc = default, integer, min_rows, max_rows, doc
        width = " or ".join(str(c) for c in self.columns)
        self.expected = f"a list of rows of {width} {'whole numbers' if integer else 'numbers'}"

    def check(self, node, where):
        if not isinstance(node, _yaml.SequenceNode):
            return where.fail(node, f"expected {self.expected}, got {describe(node)}")
        if not self.min_rows <= len(node.value) <= self.max_rows:
            return where.fail(node, f"expected between {self.min_rows} and {self.max_rows} rows, got {len(node.value)}")
        rows = []
        for i, row in enumerate(node.value):
            if not isinstance(row, _yaml.SequenceNode) or len(row.value) not in self.columns:
                width = " or ".join(str(c) for c in self.columns)
                return where.child(i).fail(row, f"expected a row of {width} numbers, got {describe(row)}")
            values = [_number(v, where.child(i), "a whole number" if self.integer else "a number", self.integer) for v in row.value]
            if any(v is INVALID for v in values):
                return INVALID
            rows.append(values)
        if len(self.columns) > 1:
            return [tuple(r) for r in rows]
        dtype = _np.int64 if self.integer else _np.float64
        return _np.array(rows, dtype=dtype).reshape(len(rows), self.columns[0])

    def json_type(self):
        number = {"type": "integer" if self.integer else "number"}
        widths = sorted(set(self.columns))
        if widths == list(range(widths[0], widths[-1] + 1)):
            row = {"type": "array", "items": number, "minItems": widths[0], "maxItems": widths[-1]}
        else:
            row = {"anyOf": [_fixed_list(number, n) for n in widths]}
        out = {"type": "array", "items": row, "maxItems": self.max_rows}
        if self.min_rows:
            out["minItems"] = self.min_rows
        return out


class List(Schema):
    """A list whose every item matches ``item``."""

    def __init__(self, item: Schema, default=_REQUIRED, *, min_items=0, doc=""):
        self.item, self.default, self.min_items, self.doc = item, default, min_items, doc
        self.expected = f"a list of {item.expected}"

    def check(self, node, where):
        if not isinstance(node, _yaml.SequenceNode):
            return where.fail(node, f"expected {self.expected}, got {describe(node)}")
        if len(node.value) < self.min_items:
            return where.fail(node, f"expected at least {self.min_items} items, got {len(node.value)}")
        values = [self.item.check(v, where.child(i)) for i, v in enumerate(node.value)]
        return INVALID if any(v is INVALID for v in values) else values

    def json_type(self):
        out = {"type": "array", "items": self.item.json_schema()}
        if self.min_items:
            out["minItems"] = self.min_items
        return out


class Record(Schema):
    """A mapping with known keys; unknown keys get a 'did you mean'.

    ``validate(value, node, where)`` may add cross-field checks and return INVALID.
    ``one_of``: keys of which exactly one must be given (a plane or a sphere); ``validate``
    checks that with its own message, the JSON Schema says it as ``oneOf``.
    Returns a dict with every field present (defaults filled in) and ``"__node__"`` absent.
    """

    def __init__(self, fields: dict[str, Schema], default=_REQUIRED, *, validate: _Callable | None = None,
                 one_of: tuple[str, ...] = (), doc=""):
        self.fields, self.default, self.validate, self.doc = fields, default, validate, doc
        self.one_of = tuple(one_of)
        self.expected = "a mapping"

    def check(self, node, where):
        if not isinstance(node, _yaml.MappingNode):
            return where.fail(node, f"expected a mapping with keys {', '.join(self.fields)}, got {describe(node)}")
        out: dict[str, _Any] = {}
        nodes: dict[str, _yaml.Node] = {}
        ok = True
        for key_node, value_node in node.value:
            key = key_node.value
            if not isinstance(key_node, _yaml.ScalarNode):
                where.fail(key_node, f"a key must be a plain name, got {describe(key_node)}; expected one of {', '.join(self.fields)}")
                ok = False
                continue
            if key not in self.fields:
                where.child(key).fail(key_node, f"unknown key{_did_you_mean(key, self.fields)}; expected one of {', '.join(self.fields)}")
                ok = False
                continue
            if key in nodes:
                where.child(key).fail(key_node, "key given twice")
                ok = False
                continue
            nodes[key] = value_node
            value = self.fields[key].check(value_node, where.child(key))
            ok &= value is not INVALID
            out[key] = value
        for key, schema in self.fields.items():
            if key not in nodes:
                if schema.required:
                    where.child(key).fail(node, f"missing required key (expected {schema.expected})")
                    ok = False
                else:
                    out[key] = schema.default
        if not ok:
            return INVALID
        if self.validate is not None:
            return self.validate(out, nodes, node, where)
        return out

    def json_type(self):
        out = {"type": "object", "properties": {key: schema.json_schema() for key, schema in self.fields.items()},
               "additionalProperties": False}
        required = [key for key, schema in self.fields.items() if schema.required]
        if required:
            out["required"] = required
        if self.one_of:
            out["oneOf"] = [{"required": [key]} for key in self.one_of]
        return out


class OneKey(Schema):
    """A mapping with exactly one key chosen from ``options`` (e.g. ``{constant: [0, -10, 0]}``).

    Returns ``(key, value)``. ``options`` may be a dict or a callable returning one, so a
    registry that plugins extend later is read at check time (and at describe time);
    ``docs`` (the same) gives an option's one-line description when its schema has no doc.
    """

    def __init__(self, options, default=_REQUIRED, *, what="kind", docs=None, doc=""):
        self._options, self.default, self.what, self.doc = options, default, what, doc
        self._docs = docs
        self.expected = f"a mapping with one {what}"

    @property
    def options(self) -> dict[str, Schema]:
        return self._options() if callable(self._options) else self._options

    @property
    def docs(self) -> dict[str, str]:
        """Option -> its one-line description (from ``docs``, else its schema's doc)."""
        given = (self._docs() if callable(self._docs) else self._docs) or {}
        return {key: schema.doc or given.get(key, "") for key, schema in self.options.items()}

    def check(self, node, where):
        options = self.options
        if not isinstance(node, _yaml.MappingNode) or len(node.value) != 1:
            return where.fail(node, f"expected a mapping with exactly one {self.what} ({', '.join(options)}), got {describe(node)}")
        key_node, value_node = node.value[0]
        key = key_node.value
        if not isinstance(key_node, _yaml.ScalarNode):
            return where.fail(key_node, f"a {self.what} must be a plain name, got {describe(key_node)}; expected one of {', '.join(options)}")
        if key not in options:
            return where.fail(key_node, f"unknown {self.what} {key!r}{_did_you_mean(key, options)}; expected one of {', '.join(options)}")
        value = options[key].check(value_node, where.child(key))
        return INVALID if value is INVALID else (key, value)

    def json_type(self):
        docs, properties = self.docs, {}
        for key, schema in self.options.items():
            properties[key] = schema.json_schema()
            if docs[key]:
                properties[key]["description"] = docs[key]
        return {"type": "object", "properties": properties, "additionalProperties": False,
                "minProperties": 1, "maxProperties": 1}


class Either(Schema):
    """The first of several schemas that the node's YAML kind fits (scalar, list or mapping)."""

    def __init__(self, *choices: Schema, default=_REQUIRED, doc=""):
        self.choices, self.default, self.doc = choices, default, doc
        self.expected = " or ".join(c.expected for c in choices)

    def check(self, node, where):
        kinds = {Record: _yaml.MappingNode, OneKey: _yaml.MappingNode, List: _yaml.SequenceNode,
                 Vec: _yaml.SequenceNode, Array: _yaml.SequenceNode, Range: _yaml.SequenceNode}
        for choice in self.choices:
            if isinstance(node, kinds.get(type(choice), _yaml.ScalarNode)):
                return choice.check(node, where)
        return where.fail(node, f"expected {self.expected}, got {describe(node)}")

    def json_type(self):
        return {"anyOf": [choice.json_schema() for choice in self.choices]}


class AnyValue(Schema):
    """Anything; the builder checks it. ``like``: a schema that describes what the builder
    accepts (for the JSON Schema and the docs), when one can."""

    expected = "a value"

    def __init__(self, default=_REQUIRED, *, like: Schema | None = None, doc=""):
        self.default, self.like, self.doc = default, like, doc

    def check(self, node, where):
        return node

    def json_type(self):
        return self.like.json_type() if self.like is not None else {}


def child_node(node, key: str):
    """The value node of ``key`` in a mapping node (the node itself when absent), to locate
    a builder's error at the key it is about."""
    if isinstance(node, _yaml.MappingNode):
        for k, v in node.value:
            if k.value == key:
                return v
    return node


def _did_you_mean(word: str, options) -> str:
    close = _difflib.get_close_matches(str(word), list(options), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def did_you_mean(word: str, options) -> str:
    """' (did you mean 'x'?)' when a close option exists, else ''."""
    return _did_you_mean(word, options)
