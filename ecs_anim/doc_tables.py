"""Markdown key tables (key | type | default | meaning) written from the scene's JSON Schema.

docs/scene-format.md holds one table per section between the markers

    <!-- keys: emitter -->
    ...
    <!-- end keys -->

(``<!-- keys: variation depth=1 -->`` stops at the first level of keys; ``variation.rotation``
names a key inside another)
and ``tools/generate_docs.py`` rewrites what lies between them from the descriptions the
schemas carry (``doc=``), the same text an editor shows on hover; so a key cannot be added
without showing up in the docs, and the docs cannot drift from the code. A plugin author can
document their own keys the same way: ``table(scene_schema(app, links=False), "mykey")``.
"""

from __future__ import annotations

import re as _re
from typing import Any as _Any

from .scene_schema import SECTIONS as _SECTIONS

MARKER = _re.compile(r"(<!-- keys: (?P<name>[\w.-]+)(?: depth=(?P<depth>\d+))? -->\n)(?P<body>.*?)(<!-- end keys -->)",
                     _re.S)

_HUGE = 2**53
"""Bounds past this (a seed's 2**63 - 1) are the machine's, not the scene's: tables leave them out."""


def table(schema: dict, name: str, depth: int = 99) -> str:
    """The markdown table of ``name``: ``top-level``, ``entity``, or an entity key (``emitter``)
    or top-level key (``lights``) of the JSON Schema document ``schema``, or a key inside one
    (``variation.rotation``); ``depth`` 1 lists only the first level of keys."""
    if name == "top-level":
        rows = _rows(schema["properties"], schema.get("required", ()), depth)
    elif name == "entity":
        entity = schema["$defs"]["entity"]
        rows = [(f"`{key}`", type_text(f), default_text(f, key in entity["required"]), _with_section(f, key))
                for key, f in entity["properties"].items()]
    else:
        first, *inner = name.split(".")
        fragment = schema["$defs"]["entity"]["properties"].get(first) or schema["properties"].get(first)
        for key in inner:
            fragment = (fragment or {}).get("properties", {}).get(key)
        if fragment is None:
            raise KeyError(f"no key {name!r} in the schema; known: {', '.join(schema['$defs']['entity']['properties'])}")
        while fragment.get("type") == "array" and isinstance(fragment.get("items"), dict):
            fragment = fragment["items"]  # forces:, lights: document their items' keys
        rows = _rows(fragment.get("properties", {}), fragment.get("required", ()), depth)
    lines = ["| key | type | default | meaning |", "|---|---|---|---|"]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _rows(properties: dict, required, depth: int, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """One row per key; a mapping of known keys (``camera``, ``wind``) gives a row when it has a
    description of its own, then (``depth`` permitting) rows for its keys as ``camera.eye``."""
    rows = []
    for key, fragment in properties.items():
        name = prefix + key
        nested = fragment.get("properties") if fragment.get("type") == "object" and depth > 1 else None
        if not nested or "description" in fragment:
            rows.append((f"`{name}`", type_text(fragment), default_text(fragment, key in required),
                         fragment.get("description", "")))
        if nested:
            rows += _rows(nested, fragment.get("required", ()), depth - 1, prefix=name + ".")
    return rows


def type_text(fragment: dict) -> str:
    """What a JSON Schema fragment accepts, in a few words: ``3 numbers >= 0``, ``whole number, 1 to 4096``
    (or its ``title``, when the schema gives one)."""
    if "title" in fragment:
        return fragment["title"]
    if "anyOf" in fragment:
        return " or ".join(type_text(choice) for choice in fragment["anyOf"])
    if "enum" in fragment:
        options = [f"`{option}`" for option in fragment["enum"]]
        return options[0] if len(options) == 1 else ", ".join(options[:-1]) + " or " + options[-1]
    if fragment.get("$ref", "").endswith("/entity"):
        return "entity"
    kind = fragment.get("type")
    if kind in ("number", "integer"):
        return ("whole number" if kind == "integer" else "number") + _bounds(fragment, " ")
    if kind == "string":
        return "string" if not fragment.get("minLength") else "string, not empty"
    if kind == "boolean":
        return "true or false"
    if kind == "null":
        return "null"
    if kind == "object":
        return "one-key mapping" if fragment.get("maxProperties") == 1 else "mapping"
    if kind == "array":
        return _array_text(fragment)
    return "any"


def _array_text(fragment: dict) -> str:
    items = fragment.get("items", {})
    low, high = fragment.get("minItems"), fragment.get("maxItems")
    if items.get("type") in ("number", "integer") and low is not None and low == high:
        text = f"{low} {'whole numbers' if items['type'] == 'integer' else 'numbers'}{_bounds(items, ' ')}"
        return text + (", not all 0" if "not" in fragment else "")
    if items.get("type") == "array":
        lo, hi = items.get("minItems"), items.get("maxItems")
        width = "" if lo is None else f"{lo} " if lo == hi else f"{lo} or {hi} " if hi - lo == 1 else f"{lo} to {hi} "
        inner = items.get("items", {})
        what = "whole numbers" if inner.get("type") == "integer" else "numbers"
        return f"list of rows of {width}{what}{_bounds(inner, ' ')}"
    item = type_text(items)
    plural = {"entity": "entities", "string": "strings", "mapping": "mappings", "one-key mapping": "one-key mappings"}
    for word in ("whole number", "number"):
        if item.startswith(word):
            item = word + "s" + item[len(word):]
            break
    text = f"list of {plural.get(item, item)}"
    if low:
        text += f" (at least {low})"
    if high is not None and high < _HUGE:
        text += f" (at most {high})"
    return text


def _bounds(fragment: dict, sep: str) -> str:
    low, high = fragment.get("minimum"), fragment.get("maximum")
    high = high if high is not None and high < _HUGE else None
    if low is not None and high is not None:
        return f",{sep}{number_text(low)} to {number_text(high)}"
    parts = []
    if "exclusiveMinimum" in fragment and (low is None or low <= fragment["exclusiveMinimum"]):
        parts.append(f"> {number_text(fragment['exclusiveMinimum'])}")
    elif low is not None:
        parts.append(f">= {number_text(low)}")
    if high is not None:
        parts.append(f"<= {number_text(high)}")
    return sep + ", ".join(parts) if parts else ""


def default_text(fragment: dict, required: bool) -> str:
    """``required``, the default as YAML (``[0, 1, 0]``), or ``none`` (optional, no default)."""
    if required:
        return "required"
    if "default" not in fragment:
        return "none"
    value = fragment["default"]
    if isinstance(value, dict):
        return "the defaults of its keys"
    return f"`{_yaml_text(value)}`"


def _yaml_text(value: _Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_yaml_text(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return number_text(value)
    return str(value)


def number_text(value: float) -> str:
    """A number as people write it: ``1`` for 1.0, ``0.03``, ``50 000 000``."""
    if isinstance(value, float) and value.is_integer() and abs(value) < _HUGE:
        value = int(value)
    if isinstance(value, int):
        return f"{value:,}".replace(",", " ") if abs(value) >= 10_000 else str(value)
    return f"{value:g}"


def _with_section(fragment: dict, key: str) -> str:
    text = fragment.get("description", "")
    anchor = _SECTIONS.get(key)
    if anchor and anchor != "entity":
        text += f" ([{key}](#{anchor}))"
    return text


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def rewrite(markdown: str, schema: dict) -> str:
    """``markdown`` with every marked table replaced by the one ``schema`` gives."""
    def table_of(match):
        depth = int(match.group("depth")) if match.group("depth") else 99
        return match.group(1) + table(schema, match.group("name"), depth) + match.group(5)

    return MARKER.sub(table_of, markdown)
