"""The entries of the App-scoped registries that plugins extend, one kind per registry.

Every way to extend ecs-anim beyond a component or a system is an entry here, added by a
plugin's ``build(app)`` through one ``app.register_...`` call (the built-ins are registered
the same way, in their own files). Registries belong to one App: two Apps in a process never
see each other's entries.

| registry (``app.registry(NAME)``) | entry | added by |
|---|---|---|
| PRIMITIVES      | Primitive     | ``app.register_primitive(name, build, fields, counts)`` |
| DRAWABLES       | Drawable      | ``app.register_drawable(component, draw, bounds)`` |
| EXPORTERS       | Exporter      | ``app.register_exporter(suffixes, export, available)`` |
| BAKE_CHANNELS   | BakeChannel   | ``app.register_bake_channel(kind, component, fields, ...)`` |
| CURVES          | the getter    | ``app.register_curves(component, curves)`` |
"""

from __future__ import annotations

from dataclasses import dataclass as _dataclass, field as _field
from typing import Any as _Any, Callable as _Callable

@_dataclass(frozen=True, slots=True)
class Registry:
    """A typed, App-scoped registry that a plugin defines and other plugins extend: ``key ->
    entry``, where every entry is an instance of ``entry`` (``object``: anything).

        SHAPES = Registry("torus shapes", ShapeEntry)        # defined once, in the plugin's file
        app.register(SHAPES, "torus", ShapeEntry(...))       # any plugin's build(app)
        app.registry(SHAPES)["torus"]                        # the systems that use it

    ``label`` names an entry in messages ("collider shape"). Registries compare by identity:
    two plugins each defining one called "shapes" have two registries."""

    name: str
    entry: type = object
    label: str = ""

    def __hash__(self) -> int:
        return id(self)

    def __eq__(self, other) -> bool:
        return self is other


PRIMITIVES = "mesh_primitives"
DRAWABLES = "drawables"
EXPORTERS = "exporters"
BAKE_CHANNELS = "bake_channels"
CURVES = "curves"


@_dataclass(slots=True)
class Primitive:
    """One ``primitive:`` of ``mesh:`` (and of a particle ``geometry:``).

    build  : ``build(**values) -> (vertices (V, 3), normals (V, 3) or None, triangles (T, 3),
             quads (Q, 4))``, float64 metres and int64 indices, counter-clockwise = front
    fields : its keys besides ``primitive`` and ``subdivide``: name -> schema with a default
    counts : ``counts(**values) -> (vertices, edges, triangles, quads)`` of the unsubdivided
             mesh, so a too-large one is refused before it is built (None: build it to count)
    """

    build: _Callable
    fields: dict = _field(default_factory=dict)
    counts: _Callable | None = None
    doc: str = ""


@_dataclass(slots=True)
class Drawable:
    """How entities with ``component`` are drawn in the RENDER stage.

    draw   : ``draw(frame, entity, component)`` once per such entity per drawn frame;
             ``frame`` carries the renderer, the view options and the app (systems/render/plugin.py)
    bounds : ``bounds(app, entity, component) -> (k, 3)`` world-space points it covers, so a
             camera framing the scene sees it (None: not framed)
    Drawables run in registration order (built-ins: skins, meshes, bones, particles).
    """

    component: type
    draw: _Callable
    bounds: _Callable | None = None


@_dataclass(slots=True)
class Exporter:
    """How ``ecs-anim export -o OUT`` writes an output of one suffix (ecs_anim/export.py).

    export    : ``export(app, args) -> exit status``: the scene (loaded, at time 0) written to
                ``args.output`` over what ``args.start``, ``args.end``, ``args.fps`` ask (each
                exporter checks the range it needs, writes atomically and prints what it wrote,
                or a located message and 2)
    available : ``available() -> None`` or why it cannot run here (a missing package: the
                command then exits 1 before simulating anything); None: always available
    """

    export: _Callable
    available: _Callable[[], str | None] | None = None
    doc: str = ""


@_dataclass(slots=True)
class BakeChannel:
    """What ``ecs-anim bake`` stores of each entity with ``component`` (systems/bake/cache.py).

    fields  : array field name -> row width (3 for (n, 3), 0 for (n,)), float32 in the cache,
              read from and written back to the component's attributes of those names
    count   : ``count(component) -> n``, the rows each field has
    include : ``include(component) -> bool``: stored at all (None: always)
    replace : write a cached frame back by rebinding the attributes (True) or into the
              component's arrays in place (False)
    derive  : ``derive(component, world)`` after a frame is put back: state drawn from the
              entity's world matrix (4, 4), not stored (a bone's box); with no fields, the
              channel stores nothing
    """

    component: type
    fields: dict = _field(default_factory=dict)
    count: _Callable | None = None
    include: _Callable | None = None
    replace: bool = False
    derive: _Callable | None = None
