"""The engine's one registry form, and the entries of its own registries.

Every way to extend ecs-anim beyond a component, a setting, a system or a resource is an entry
of a typed :class:`Registry` that the plugin owning the idea defines, in its own files, and that
any plugin's ``build(app)`` extends with one call, ``app.register(REGISTRY, key, entry)``; the
systems that use it read ``app.registry(REGISTRY)``. Registries belong to one App: two Apps in a
process never see each other's entries. The engine defines only COMMANDS (the CLI's commands);
the others live with their features (docs/plugins.md lists them):

| registry | entry | defined in |
|---|---|---|
| COMMANDS        | Command       | ecs_anim/registries.py (the CLI, ecs_anim/cli.py) |
| PRIMITIVES      | Primitive     | components/mesh.py |
| DRAWABLES       | Drawable      | systems/render/view.py |
| BAKE_CHANNELS   | BakeChannel   | systems/bake/channels.py |
| EXPORTERS       | Exporter      | systems/export/command.py |
| CURVES          | Curves        | systems/plot/curves.py |
| FORCES          | ForceKind     | components/forces.py |
| EMITTER_SHAPES  | EmitterShape  | components/emitter.py |
| COLLIDER_SHAPES | the shape's class | components/collider.py |
| PARTICLE_SYSTEMS | ParticleSystem | systems/particles/rules.py |
"""

from __future__ import annotations

from dataclasses import dataclass as _dataclass
from typing import Callable as _Callable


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


@_dataclass(frozen=True, slots=True)
class Command:
    """One subcommand of ``ecs-anim`` (docs/cli.md), registered by the plugin that owns it:
    ``app.register(COMMANDS, "render", Command(help, configure, run))``.

    help      : the one line ``ecs-anim --help`` shows
    configure : ``configure(parser)`` adds the command's arguments to its argparse parser;
                it lives in a light module (no GL, no file formats) so that building the
                parser, and ``--help``, import nothing heavy
    run       : ``"package.module:function"``, imported only when the command runs;
                ``function(args) -> exit status`` (0 done, 2 bad input, a located message on stderr)
    trust     : whether the command takes ``--trust`` (it loads a scene whose folder may hold
                plugin modules, ecs_anim/trust.py)
    """

    help: str
    configure: _Callable
    run: str
    trust: bool = False


COMMANDS = Registry("commands", Command, "command")
"""The CLI's commands beyond the engine's own (inspect, validate, schema): play and render
(systems/render), bake (systems/bake), plot (systems/plot), export (systems/export)."""
