"""Scene YAML: parse with positions, validate against the registered schemas, build the world.

Parsing never changes the file. Every problem found is collected and raised together as a
SceneError, each located at file:line:column with the entity and key (docs/scene-format.md).
"""

from __future__ import annotations

from dataclasses import dataclass as _dataclass, field as _field
from pathlib import Path as _Path
from typing import Any as _Any

import numpy as _np
import yaml as _yaml

from .errors import Problems as _Problems, SceneError as _SceneError
from . import memory as _memory
from . import trust as _trust
from .files import file_problem as _file_problem
from .schema import (
    INVALID as _INVALID,
    Float as _Float,
    Int as _Int,
    List as _List,
    Record as _Record,
    Str as _Str,
    Vec as _Vec,
    Where as _Where,
    did_you_mean as _did_you_mean,
)

MAX_ENTITIES = 100_000

def _check_camera(value, nodes, node, where):
    if _np.array_equal(value["eye"], value["target"]):
        return where.child("target").fail(nodes.get("target", node), "the camera's target must differ from its eye "
                                          f"(both are {[float(x) for x in value['eye']]})")
    return value


CAMERA = _Record(
    {
        "eye": _Vec(3, default=(0, 2, 8), doc="metres, world space: where the camera is"),
        "target": _Vec(3, default=(0, 0, 0), doc="metres, world space: the point it looks at; must differ from eye"),
        "fov": _Float(default=45.0, min=1.0, max=179.0, doc="vertical field of view, degrees"),
    },
    default=None,
    validate=_check_camera,
    doc="the view of play and render; when left out, a camera that frames the whole scene as it is at "
        "time 0; keys left out of a given camera take their defaults",
)

SETTINGS = {
    "seed": _Int(default=0, min=0, max=2**63 - 1, doc="seeds every random generator (each derives its own stream "
                 "from the seed and its entity name); the same seed, scene and timestep give bit-identical state"),
    "timestep_ms": _Float(default=10.0, positive=True, min=0.001, max=60_000,  # 1 us ... 1 min
                          doc="fixed simulation step in milliseconds, whatever the frame rate"),
    "duration": _Float(default=None, positive=True, doc="seconds; play loops back to 0 here; render and inspect "
                       "do not use it (a render range needs --end)"),
    "camera": CAMERA,
}


@_dataclass(slots=True)
class EntitySpec:
    """One validated entity: its name, parent name and the validated value of each key."""

    name: str
    parent: str | None
    node: _Any
    values: dict[str, _Any] = _field(default_factory=dict)
    nodes: dict[str, _Any] = _field(default_factory=dict)
    problems: bool = False  #: whether checking this entity's own keys found problems


@_dataclass(slots=True)
class Scene:
    """A validated scene, ready to build (and rebuild on restart)."""

    path: _Path
    seed: int
    timestep_ms: float
    duration: float | None
    camera: dict | None
    settings: dict[str, _Any]
    entities: list[EntitySpec]
    plugins: list[str]
    problems: list = _field(default_factory=list)  #: schema problems (load raises them with build problems)
    invalid: set = _field(default_factory=set)  #: names of entities that had schema problems


_LOADER = getattr(_yaml, "CSafeLoader", _yaml.SafeLoader)
"""libyaml's parser when PyYAML has it (its wheels do): about 3x faster on big scenes, with the
same line and column marks; the pure-Python SafeLoader otherwise."""


def compose(path: _Path, problems: _Problems):
    """The YAML node tree of ``path``, or None with the problem recorded."""
    problem = _file_problem(path, "scene")  # a folder, a FIFO or device would block or never end
    if problem:
        problems.add(None, problem)
        return None
    try:
        data = path.read_bytes()
    except OSError as exc:
        problems.add(None, f"cannot read scene file: {exc.strerror or exc}")
        return None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start)
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1)
        problems.add(_yaml.Mark(str(path), exc.start, line, column, None, None),
                     f"the scene file is not UTF-8 text: byte 0x{data[exc.start]:02x} cannot be decoded "
                     f"(save the file as UTF-8)")
        return None
    crowded = _too_many_entities(text) if data.count(b"name") > MAX_ENTITIES else None
    if crowded:
        problems.add(*crowded)
        return None
    try:
        node = _yaml.compose(text, Loader=_LOADER)
    except RecursionError:
        mark, depth = _deepest(text)
        problems.add(mark, f"the YAML nests {depth} lists and mappings deep here, more than the loader can follow")
        return None
    except _yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        if "maximum nesting depth" in str(exc.problem):  # libyaml stops at 1000 levels
            problems.add(mark, "the YAML nests more than 1000 lists and mappings deep here, more than the loader can follow")
        else:
            unclosed = _unclosed_flow(text, exc)
            if unclosed:
                problems.add(*unclosed)
            else:
                problems.add(mark, f"YAML syntax error: {exc.problem or exc.context}{_syntax_hint(text, mark, str(exc.problem))}")
        return None
    except _yaml.YAMLError as exc:
        problems.add(None, f"YAML error: {exc}")
        return None
    if node is None:
        problems.add(None, "the scene file is empty; expected a mapping with 'entities'")
        return None
    if not isinstance(node, _yaml.MappingNode):
        problems.add(node, "the top level of a scene must be a mapping (seed, timestep_ms, entities, ...)")
        return None
    bad_alias = _alias_problem(node)
    if bad_alias:
        problems.add(*bad_alias)
        return None
    return node


def _too_many_entities(text: str) -> tuple | None:
    """(mark, message) at the first entity past MAX_ENTITIES, counted from the parser's event
    stream (entities and their children) without building the tree: a 1M-entity file is refused
    after reading a tenth of it, not after composing 20 MB into nodes (41 s, 1.6 GB). Only run
    when the file holds more ``name`` than MAX_ENTITIES (each entity needs one); a syntax
    error stops the count and is left to the composer to report."""
    stack: list[list] = []  # [kind, holds entities, expecting a key, last key]
    count = 0
    try:
        for event in _yaml.parse(text, Loader=_LOADER):
            parent = stack[-1] if stack else None
            is_start = isinstance(event, (_yaml.MappingStartEvent, _yaml.SequenceStartEvent))
            if is_start or isinstance(event, (_yaml.ScalarEvent, _yaml.AliasEvent)):
                key = None
                if parent is not None and parent[0] == "map":
                    if parent[2]:  # this node is a key
                        parent[2], parent[3] = False, getattr(event, "value", None)
                        if is_start:
                            stack.append(["map" if isinstance(event, _yaml.MappingStartEvent) else "seq", False, True, None])
                        continue
                    key, parent[2] = parent[3], True
                if not is_start:
                    continue
                if isinstance(event, _yaml.MappingStartEvent):
                    entity = parent is not None and parent[0] == "seq" and parent[1]
                    if entity:
                        count += 1
                        if count > MAX_ENTITIES:
                            return event.start_mark, (f"too many entities: more than {MAX_ENTITIES:,} (this is entity "
                                                      f"{count:,}); the scene was not read further")
                    stack.append(["map", entity, True, None])
                else:  # a list of entities: the top level's entities, an entity's children
                    holds = key == "entities" and len(stack) == 1 or key == "children" and parent[1]
                    stack.append(["seq", holds, False, None])
            elif isinstance(event, (_yaml.MappingEndEvent, _yaml.SequenceEndEvent)):
                stack.pop()
    except _yaml.YAMLError:
        return None
    return None


EXPANSION_LIMIT = 1000
"""How many times its own node count a file may grow to when its aliases are expanded. Real
scenes reuse an anchor a few times (well under 10x); an alias bomb (9 levels of 9 aliases,
a few hundred bytes) expands to 387 million nodes."""


def _alias_problem(root) -> tuple | None:
    """(node, message) for a recursive alias or an alias explosion, found before anything walks
    the tree: the composer shares an aliased node, so the tree is a graph; its expanded size is
    counted once per distinct node, and a node reached again while its own walk is open is a cycle."""
    size: dict[int, int] = {}  # id -> nodes in the expanded subtree
    open_ids: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        children = _children(node)
        if done:
            open_ids.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in children)
            continue
        if key in size:
            continue
        open_ids.add(key)
        stack.append((node, True))
        for child in children:
            if id(child) in open_ids:
                return child, ("a YAML alias here refers to the anchored node that contains it (a recursive alias), "
                               "which has no finite value; copy the part you meant instead")
            if id(child) not in size:
                stack.append((child, False))
    limit = EXPANSION_LIMIT * len(size) + 10_000
    if size[id(root)] <= limit:
        return None
    node = root  # the innermost node whose expansion alone passes the limit: where the bomb is
    while True:
        bigger = next((c for c in _children(node) if size[id(c)] > limit), None)
        if bigger is None:
            break
        node = bigger
    kind = "list" if isinstance(node, _yaml.SequenceNode) else "mapping"
    return node, (f"the YAML aliases expand this file to {size[id(root)]:,} nodes from {len(size):,} written "
                  f"(at most {EXPANSION_LIMIT}x is allowed); this {kind} alone expands to {size[id(node)]:,}. "
                  f"An alias bomb? Nothing was built")


def _children(node) -> list:
    if isinstance(node, _yaml.SequenceNode):
        return node.value
    if isinstance(node, _yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def _unclosed_flow(text: str, exc) -> tuple | None:
    """(mark, message) for a ``{`` or ``[`` left open on an earlier line than the one the parser
    stopped at: the parser reports the next line (``mesh:`` below ``transform: {translation:
    [1, 2, 3]``), but the fix, a ``}`` or a ``,``, belongs at the end of the last line with
    content before it. None for any other error."""
    context, opened, stopped = str(exc.context or ""), exc.context_mark, exc.problem_mark
    if not context.startswith("while parsing a flow") or opened is None or stopped is None or stopped.line <= opened.line:
        return None
    lines = text.split("\n")
    line = next((i for i in range(min(stopped.line, len(lines)) - 1, opened.line - 1, -1)
                 if _content(lines[i]).strip()), opened.line)
    column = len(_content(lines[line]).rstrip())
    bracket, closing = ("{", "}") if "mapping" in context else ("[", "]")
    mark = _yaml.Mark("", 0, line, column, None, None)
    return mark, (f"YAML syntax error: the '{bracket}' at line {opened.line + 1}, column {opened.column + 1} is not "
                  f"closed: a '{closing}' is missing at the end of this line (or a ',' if the next line continues it)")


def _content(line: str) -> str:
    """``line`` without a trailing comment (a ``#`` after a space, outside quotes)."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1] in " \t"):
            return line[:i]
    return line


def _syntax_hint(text: str, mark, problem: str) -> str:
    """A hint for the two syntax errors a hand-edited scene hits most: a tab, a bad indent."""
    lines = text.splitlines()
    line = lines[mark.line] if mark is not None and mark.line < len(lines) else ""
    if "\t" in line[: mark.column + 1 if mark is not None else 0] or "cannot start any token" in problem and "\t" in text:
        return " (tabs are not allowed in YAML indentation: indent with spaces)"
    if any(p in problem for p in _INDENT_PROBLEMS):
        return (" (check the indentation of this line and the line above: the keys of one mapping line up, "
                "and a value that holds ': ' needs quotes)")
    return ""


_INDENT_PROBLEMS = ("mapping values are not allowed", "expected <block end>", "did not find expected key",
                    "could not find expected ':'", "did not find expected '-' indicator")
"""PyYAML's and libyaml's words for a line indented deeper or shallower than its mapping."""


def _deepest(text: str):
    """Start of the first node at the deepest nesting of ``text`` (the parser keeps an explicit
    stack, so it reaches depths where the recursive composer gives up)."""
    depth, best, mark = 0, -1, None
    try:
        for event in _yaml.parse(text, Loader=_yaml.SafeLoader):
            if isinstance(event, (_yaml.MappingStartEvent, _yaml.SequenceStartEvent)):
                depth += 1
                if depth > best:
                    best, mark = depth, event.start_mark
            elif isinstance(event, (_yaml.MappingEndEvent, _yaml.SequenceEndEvent)):
                depth -= 1
    except _yaml.YAMLError:
        pass
    return mark, best


def _scalar_keys(node, problems: _Problems, entity: str | None = None) -> list:
    """The (key node, value node) pairs of a mapping whose keys are plain scalars; others are
    recorded as problems (``{[a]: 1}`` or ``? {x: 1}`` keys cannot name anything)."""
    pairs = []
    for key_node, value_node in node.value:
        if isinstance(key_node, _yaml.ScalarNode):
            pairs.append((key_node, value_node))
        else:
            problems.add(key_node, "a key must be a plain name, not a list or mapping", entity=entity)
    return pairs


def parse_scene(app, path: _Path) -> Scene:
    """Read, validate and return the scene at ``path``; plugins it names are added to ``app``."""
    from .errors import PluginError

    problems = _Problems(str(path))
    root = compose(path, problems)
    problems.raise_if_any()
    root_pairs = _scalar_keys(root, problems)
    top = {k.value: (k, v) for k, v in root_pairs}

    plugin_paths: list[str] = []
    plugin_failed = False
    if "plugins" in top:
        where = _Where(problems, key="plugins")
        value = _List(_Str()).check(top["plugins"][1], where)
        plugin_failed = value is _INVALID
        if value is not _INVALID:
            for item_node, plugin_path in zip(top["plugins"][1].value, value):
                try:
                    _add_plugin(app, plugin_path, path.parent)
                    plugin_paths.append(plugin_path)
                except PluginError as exc:
                    problems.add(item_node, f"{exc}; the keys it would add are not checked until it loads", key="plugins")
                    plugin_failed = True
    before_keys = len(problems.items)

    settings_schema = {**SETTINGS, **app.settings_schema}
    known = set(settings_schema) | {"entities", "plugins"}
    settings: dict[str, _Any] = {}
    seen: set[str] = set()
    for key_node, value_node in root_pairs:
        key = key_node.value
        if key in seen:
            problems.add(key_node, "key given twice", key=key)
            continue
        seen.add(key)
        if key not in known:
            problems.add(key_node, f"unknown top-level key{_did_you_mean(key, known)}; expected one of {', '.join(sorted(known))}", key=key)
        elif key in settings_schema:
            settings[key] = settings_schema[key].check(value_node, _Where(problems, key=key))
    for key, schema in settings_schema.items():
        if key not in settings:
            settings[key] = schema.default

    entities: list[EntitySpec] = []
    if "entities" not in top:
        problems.add(root, "missing required key 'entities' (a list of entities)")
    else:
        node = top["entities"][1]
        if not isinstance(node, _yaml.SequenceNode):
            problems.add(node, "expected a list of entities", key="entities")
        else:
            names: dict[str, _Any] = {}
            for item in node.value:
                _parse_entity(app, item, None, entities, names, problems)
    if len(entities) > MAX_ENTITIES:
        problems.add(root, f"too many entities: {len(entities):,} (at most {MAX_ENTITIES:,})")
        problems.raise_if_any()
    if plugin_failed:  # "unknown key" for what a plugin that did not load would add: noise
        problems.items[before_keys:] = [p for p in problems.items[before_keys:] if not p.message.startswith("unknown ")]
    return Scene(
        path=path,
        seed=settings.pop("seed"),
        timestep_ms=settings.pop("timestep_ms"),
        duration=settings.pop("duration"),
        camera=settings.pop("camera"),
        settings=settings,
        entities=entities,
        plugins=plugin_paths,
        problems=problems.items,
        invalid={e.name for e in entities if e.problems},
    )


def _add_plugin(app, plugin_path: str, folder: _Path) -> None:
    """``app.add_plugin``, except that a module from the scene's own folder is imported only
    when the user trusts that folder (ecs_anim/trust.py); PluginError otherwise, nothing run."""
    from .errors import PluginError

    local = _trust.local_module(plugin_path, folder)
    if local is None:
        app.add_plugin(plugin_path)
        return
    try:
        trusted = _trust.is_trusted(folder)
    except ValueError as exc:  # the user config file is broken: say so, trust nothing
        raise PluginError(f"plugin {plugin_path!r} is not imported: {exc}") from None
    if not trusted:
        raise PluginError(_trust.untrusted_message(plugin_path, local, folder))
    with _trust.importable(folder):
        app.add_plugin(plugin_path)


def _parse_entity(app, node, parent: str | None, out: list[EntitySpec], names: dict, problems: _Problems) -> None:
    if not isinstance(node, _yaml.MappingNode):
        problems.add(node, "expected an entity: a mapping with at least 'name'", key="entities")
        return
    pairs = _scalar_keys(node, problems, entity=f"<at line {node.start_mark.line + 1}>")
    keys = {k.value: (k, v) for k, v in pairs}
    name = None
    if "name" not in keys:
        problems.add(node, "entity without 'name' (every entity needs a unique name)")
    else:
        name_node = keys["name"][1]
        name = _Str().check(name_node, _Where(problems, key="name"))
        if name is _INVALID:
            name = None
        elif not name.strip():
            problems.add(name_node, "an entity name must not be empty", key="name")
            name = None
        elif name in names:
            first = names[name].start_mark.line + 1
            problems.add(name_node, f"duplicate entity name {name!r} (first used on line {first}); names must be unique", entity=name, key="name")
        else:
            names[name] = name_node
    label = name if name is not None else f"<unnamed at line {node.start_mark.line + 1}>"
    spec = EntitySpec(label, parent, node)
    before = len(problems.items)
    allowed = set(app.components) | {"name", "children"}
    seen: set[str] = set()
    for key_node, value_node in pairs:
        key = key_node.value
        if key in seen:
            problems.add(key_node, "key given twice", entity=label, key=key)
            continue
        seen.add(key)
        if key in ("name", "children"):
            continue
        if key not in app.components:
            problems.add(key_node, f"unknown key{_did_you_mean(key, allowed)}; known keys: {', '.join(sorted(allowed))}", entity=label, key=key)
            continue
        value = app.components[key].schema.check(value_node, _Where(problems, entity=label, key=key))
        if value is not _INVALID:
            spec.values[key] = value
            spec.nodes[key] = value_node
    spec.problems = len(problems.items) > before or name is None
    out.append(spec)
    if "children" in keys:
        children = keys["children"][1]
        if not isinstance(children, _yaml.SequenceNode):
            problems.add(children, "expected a list of child entities", entity=label, key="children")
            return
        for child in children.value:
            _parse_entity(app, child, label, out, names, problems)


def build_world(app, scene: Scene) -> None:
    """Create the entities of ``scene`` in ``app``'s (cleared) world, parents first."""
    from .build import BuildContext

    app.seed = scene.seed
    app.settings = dict(scene.settings)
    app.settings["camera"] = scene.camera
    problems = _Problems(str(scene.path), earlier=scene.problems)  # the schema's, for ctx.reported
    _memory.start(app)
    deferred: list = []
    for spec in scene.entities:
        if spec.name in app.names:  # a duplicate name (already reported): build the first only
            continue
        app.spawn(spec.name)
    done: set[str] = set()
    for spec in scene.entities:
        if spec.name in done:
            continue
        done.add(spec.name)
        entity = app.names[spec.name]
        parent = app.names.get(spec.parent) if spec.parent else None
        for key, kind in app.components.items():
            if key in spec.values:
                value, node = spec.values[key], spec.nodes[key]
            elif kind.always:
                value, node = kind.schema.default, spec.node
            else:
                continue
            ctx = BuildContext(app, entity, spec.name, parent, scene.path.parent, key, node, problems, deferred.append,
                               scene.timestep_ms / 1000.0)
            try:
                if kind.cache:
                    built = ctx.cached("component", lambda: kind.build(value, ctx))
                else:
                    built = kind.build(value, ctx)
            except _SceneError:
                raise
            except (ValueError, OSError) as exc:
                ctx.error(str(exc))
                continue
            for component in built if isinstance(built, tuple) else (built,):
                if component is not None:
                    app.insert(entity, component)
    for fn in deferred:
        fn()
    problems.raise_if_any()
