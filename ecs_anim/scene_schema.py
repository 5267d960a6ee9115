"""The JSON Schema of the scene format as one App knows it: what editors complete and check.

``scene_schema(app)`` walks what ``app`` has registered (top-level settings, entity keys and
the registries behind them: force kinds, emitter shapes, ...) and asks each schema to describe
itself (``Schema.json_schema`` in ``ecs_anim.schema``), so a plugin's keys come out with no
extra work from its author. The result is JSON Schema draft 2020-12 that also reads as
draft-07 (``$defs`` reached by plain JSON pointers; the one 2020-12 keyword, ``prefixItems`` of
a key's ``[time, value]``, is only lost precision to a draft-07 reader), so older editor
plugins understand it too. ``ecs-anim schema`` prints or writes it; the repository ships the
built-ins' schema as ``schema/scene.schema.json``.
"""

from __future__ import annotations

import json as _json
import re as _re
from typing import Any as _Any

from .schema import List as _List, Schema as _Schema, Str as _Str

DIALECT = "https://json-schema.org/draft/2020-12/schema"
DOCS = "docs/scene-format.md"
"""Where each key is documented; descriptions end with a link into it."""

SECTIONS = {
    # top level
    "seed": "top-level", "timestep_ms": "top-level", "duration": "top-level", "camera": "top-level",
    "plugins": "top-level", "entities": "top-level", "lights": "lights-top-level",
    # entity keys
    "name": "entity", "children": "entity", "transform": "transform", "variation": "variation",
    "material": "entity", "mesh": "mesh--geometry-of-an-entity", "emitter": "emitter", "forces": "forces",
    "bone": "bone", "skin": "skin", "skeleton": "skeleton",
    "particle_style": "particle_style-on-an-emitter-entity", "geometry": "geometry-on-an-emitter-entity",
    "collider": "collider-entity-key", "gltf": "gltf--a-gltf-20-model-as-entities",
    "animator": "animator--clips-blended-on-a-character", "ik": "ik--chains-bent-to-a-target",
}
"""Key -> anchor of its section in docs/scene-format.md (GitHub's heading slugs); a plugin's
key that is not here gets its description without a link."""

PLUGINS = _List(_Str(), default=[], doc="plugins to import and build before the entities are checked, as "
                "\"module:ClassName\"; installed plugins (entry-point group ecs_anim.plugins) load without being named")
NAME = _Str(doc="not empty; unique in the scene (a second use is an error naming the first line); used by inspect, "
                "skins and error messages")
CHILDREN_DOC = "entities in this entity's space: child world = parent world x child local"
ENTITIES_DOC = "the scene's root entities; at most 100 000 entities in all, children included"


def scene_schema(app, *, links: bool = True) -> dict:
    """The whole scene format of ``app`` as one JSON Schema document (a dict ready for json.dump);
    ``links=False`` leaves the docs links out of the descriptions (for the docs themselves)."""
    from .scene import SETTINGS

    entity_ref = {"$ref": "#/$defs/entity"}
    link = _linked if links else (lambda fragment, key: fragment)
    settings = {**SETTINGS, **app.settings_schema}
    top = {key: link(schema.json_schema(), key) for key, schema in settings.items()}
    top["plugins"] = link(PLUGINS.json_schema(), "plugins")
    top["entities"] = link({"type": "array", "items": entity_ref, "description": ENTITIES_DOC}, "entities")
    keys = {"name": link({**NAME.json_schema(), "minLength": 1}, "name"),
            "children": link({"type": "array", "items": entity_ref, "description": CHILDREN_DOC,
                                 "default": []}, "children")}
    for key, kind in app.components.items():
        keys[key] = link(_component(kind), key)
    entity = {"type": "object", "description": "an entity: a name, its components by key, and its children",
              "properties": keys, "required": ["name"], "additionalProperties": False}
    return {
        "$schema": DIALECT,
        "title": "ecs-anim scene",
        "description": f"A scene file of ecs-anim (seed, timestep, camera, entities); see {DOCS}. Some rules "
                       "only `ecs-anim validate` checks: unique names, references to other entities, "
                       "keys that belong to one form or shape, spline lengths, files that must exist.",
        "type": "object",
        "properties": top,
        "required": ["entities"],
        "additionalProperties": False,
        "$defs": {"entity": entity},
    }


def _component(kind) -> dict:
    """An entity key's schema; its description is the component's own line when the schema has none."""
    out = kind.schema.json_schema()
    if "description" not in out and kind.doc:
        out["description"] = kind.doc
    return out


def _linked(fragment: dict, key: str) -> dict:
    """``fragment`` with the docs link of ``key``'s section after every description in it."""
    anchor = SECTIONS.get(key)
    if anchor is None:
        return fragment
    link = f" ({DOCS}#{anchor})"

    def walk(value: _Any) -> None:
        if isinstance(value, dict):
            if isinstance(value.get("description"), str):
                value["description"] += link
            for name, item in value.items():
                if name not in ("default", "enum", "const"):
                    walk(item)
        elif isinstance(value, list):
            for item in value:
                walk(item)

    walk(fragment)
    return fragment



_FLAT_LIST = _re.compile(r"\[\s*([^\[\]{}\"]*?)\s*\]")
"""A list of numbers (or nothing) spread over lines by json.dumps(indent=...)."""


def schema_text(app) -> str:
    """``scene_schema(app)`` as the text of a .json file: indented, lists of numbers on one line
    (``"default": [0.0, 1.0, 0.0]``), so the file reads and diffs well."""
    text = _json.dumps(scene_schema(app), indent=2, ensure_ascii=False)
    return _FLAT_LIST.sub(lambda m: "[" + ", ".join(part.strip() for part in m.group(1).split(",")) + "]", text) + "\n"
