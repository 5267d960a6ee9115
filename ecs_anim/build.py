"""What a scene's entities are built with: the kind of each YAML key and the context its
builder gets (``from_yaml(value, ctx)``)."""

from __future__ import annotations

from dataclasses import dataclass as _dataclass
from pathlib import Path as _Path
from typing import Any as _Any, Callable as _Callable


@_dataclass(slots=True)
class ComponentKind:
    """How one YAML entity key becomes a component: its schema and its builder.

    ``build(value, ctx)`` returns a component instance (or a tuple of them, or None).
    ``always`` builds it from the schema defaults on entities that omit the key.
    """

    key: str
    schema: _Any  #: an ecs_anim.schema.Schema
    build: _Callable[[_Any, "BuildContext"], _Any]
    always: bool = False
    doc: str = ""
    cache: bool = False  #: the built component is immutable: reuse it on restart (e.g. a mesh)


@_dataclass(slots=True)
class BuildContext:
    """What a component builder may use while a scene is built."""

    app: _Any
    entity: int
    name: str
    parent: int | None
    scene_dir: _Path
    key: str  # the YAML key being built
    node: _Any  # its YAML node (for located errors)
    problems: _Any
    defer: _Callable[[_Callable[[], None]], None]
    timestep: float = 0.01  #: seconds per fixed step of the scene being built (its timestep_ms): validate
    #: builds a scene before, or without, the app's clock taking its timestep, so builders read this one

    def error(self, message: str, node=None, key: str | None = None) -> None:
        """Report a problem located at ``node`` (default: this key's node) and keep going."""
        self.problems.add(node if node is not None else self.node, message, entity=self.name, key=key or self.key)

    def reported(self, key: str, entity: str | None = None) -> bool:
        """Whether a problem was already reported for this entity's ``key`` (or a key inside
        it; ``entity``: the entity of that name instead), so a check that depends on that key
        can stay quiet instead of adding a second, misleading message."""
        name = self.name if entity is None else entity
        return any(p.entity == name and p.key is not None and (p.key == key or p.key.startswith(key + "."))
                   for p in (*self.problems.earlier, *self.problems.items))

    def cached(self, tag: str, compute: _Callable[[], _Any]) -> _Any:
        """``compute()`` once per scene load; restarts reuse the value (for costly, immutable
        derived data such as automatic skin weights)."""
        key = (self.name, self.key, tag)
        cache = self.app._build_cache
        if key not in cache:
            cache[key] = compute()
        return cache[key]

    def lookup(self, name: str) -> int | None:
        """Entity id of the entity called ``name`` (call from a deferred function)."""
        return self.app.names.get(name)

    def spawn(self, name: str, components=(), parent: int | None = None) -> int:
        """Create a further entity ``name`` (a skeleton's joint, a part of an imported file)
        with ``components``, under ``parent`` (an entity id; None: a root); returns its id.
        ``App.spawn`` says how the hierarchy is linked."""
        return self.app.spawn(name, components, parent)
