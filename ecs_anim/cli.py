"""ecs-anim command line (docs/cli.md): the engine's inspect, validate and schema, and the commands
plugins register (play and render: render plugin; bake; plot; export; any installed plugin's).

Bad input never gives a traceback: the problems go to stderr, located, and the exit status is 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading

from .app import PluginError
from .errors import SceneError
from .frames import check_steps
from .schedule import ScheduleError

EXIT_BAD_INPUT = 2


def build_parser(commands=None) -> argparse.ArgumentParser:
    """The ``ecs-anim`` parser: one subcommand per registered Command (ecs_anim/registries.py), the
    engine's own (inspect, validate, schema, ecs_anim/commands.py) and the plugins' (play and
    render, bake, plot, export, and any an installed plugin adds); ``commands``: name -> Command
    (default: those of the built-in and installed plugins, ``plugin_commands()``)."""
    commands = plugin_commands() if commands is None else commands
    parser = argparse.ArgumentParser(prog="ecs-anim", description="Play, render and inspect ecs-anim scenes.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, command in commands.items():
        p = sub.add_parser(name, help=command.help)
        command.configure(p)
        if command.trust:
            p.add_argument("--trust", action="store_true",
                           help="let the scene import plugin modules from its own folder (runs their code; see docs/plugins.md)")
    return parser


def plugin_commands() -> dict:
    """name -> Command of the engine and of every built-in and installed plugin that builds; a
    plugin that fails is left out here and reported, located, when a command loads its App."""
    from .app import App, default_plugins
    from .registries import COMMANDS

    app = App(plugins=[], entry_points=False)
    for plugin, label in default_plugins():
        try:
            app.add_plugin(plugin, label=label)
        except PluginError:
            continue
    return app.registry(COMMANDS)


def _load(path: str, checking: bool = False):
    from .app import App

    app = App()
    app.checking = checking
    return app.load(path)


def cmd_validate(args) -> int:
    app = _load(args.scene, checking=True)  # checks the scene: no prewarm is simulated
    print(f"{args.scene}: ok ({len(app.names)} entities, timestep {app.clock.timestep * 1000:g} ms)")
    for note in _notes(app):
        print(f"note: {note}")
    return 0


def _notes(app) -> list[str]:
    """What components read that their files did not say (a BVH with more rows than ``Frames:``):
    the ``notes`` list a component may carry."""
    from .memory import drawing_note

    notes = []
    for entity in app.names.values():
        for component in app.components_of(entity):
            notes.extend(getattr(component, "notes", None) or ())
    too_big = drawing_note(app)
    return notes + ([too_big] if too_big else [])


def _non_finite(value, path: str = ""):
    """Dotted path of the first NaN or infinity in a JSON-like value, or None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else path
    if isinstance(value, dict):
        items = value.items()
    elif isinstance(value, (list, tuple)):
        items = ((f"[{i}]", v) for i, v in enumerate(value))
    else:
        return None
    for key, item in items:
        sub = f"{path}{key}" if str(key).startswith("[") else (f"{path}.{key}" if path else str(key))
        found = _non_finite(item, sub)
        if found is not None:
            return found
    return None


def _check_state(app, state: dict) -> str | None:
    """A located message when the simulated state holds NaN or infinity (e.g. a skin whose
    entity has a zero scale), so no half-printed JSON and no 'nan' in the summary."""
    for name, fields in state["entities"].items():
        found = _non_finite(fields)
        if found is not None:
            return _not_finite(app, name, found, state["time"])
    return None


def _entity_where(app, name: str) -> str:
    """``file:line:column:`` of the entity called ``name`` in the loaded scene."""
    where = f"{app.scene.path}:" if app.scene is not None else ""
    spec = next((e for e in (app.scene.entities if app.scene is not None else ()) if e.name == name), None)
    if spec is not None:
        where += f"{spec.node.start_mark.line + 1}:{spec.node.start_mark.column + 1}:"
    return where


def _not_finite(app, name: str, field: str, time: float) -> str:
    where = _entity_where(app, name)
    return (f"{where} entity '{name}': {field}: the state at t = {time:g} s is not finite (NaN or infinity); "
            f"a zero scale on a skin or bone, or values too large, can cause this. Nothing was printed.")


def _check_components(app) -> str | None:
    """_check_state for the summary, without building the JSON: every float array of every
    inspected component is tested in place (the summary never shows whole arrays, so a NaN
    would hide). Components inspect does not show (a bone's inverse matrices, infinite while
    its entity is scaled to 0) are not state a user reads."""
    import numpy as np

    shown = tuple(inspector.component for inspector in app.inspectors)
    for name, entity in app.names.items():
        for component in app.components_of(entity):
            if not isinstance(component, shown):
                continue
            for field in getattr(type(component), "__slots__", ()):
                value = getattr(component, field, None)
                if isinstance(value, np.ndarray) and value.dtype.kind == "f" and not np.isfinite(value).all():
                    return _not_finite(app, name, f"{type(component).__name__}.{field}", app.clock.time)
    return None


MAX_JSON_NUMBERS = 5_000_000
"""The most numbers ``inspect --json`` prints, counted over the float arrays of the components it
shows (docs/cli.md): 12 per particle (about 400,000 particles), 4 MB of memory and some 10 s
of a loaded 2-core machine per million. A bigger state is refused before it is simulated
(5M particles took 14 s to die of MemoryError at 3.6 GB); `bake` stores such states."""


def _json_numbers(app) -> tuple[int, str]:
    """(numbers, the entity holding most of them) in the arrays ``inspect --json`` would show."""
    import numpy as np

    shown = tuple(inspector.component for inspector in app.inspectors)
    total, largest, largest_name = 0, 0, ""
    for name, entity in app.names.items():
        here = 0
        for component in app.components_of(entity):
            if isinstance(component, shown):
                for field in getattr(type(component), "__slots__", ()):
                    value = getattr(component, field, None)
                    if isinstance(value, np.ndarray) and value.dtype.kind == "f":
                        here += value.size
        total += here
        if here > largest:
            largest, largest_name = here, name
    return total, largest_name


def _json_too_big(app, scene: str) -> str | None:
    """Why the state is too big for ``inspect --json``, located at its largest entity; None when it is not."""
    numbers, entity = _json_numbers(app)
    if numbers <= MAX_JSON_NUMBERS:
        return None
    return (f"{_entity_where(app, entity) or scene + ':'} entity '{entity}': inspect --json: the state holds about "
            f"{numbers:,} numbers (most in this entity), "
            f"more than the {MAX_JSON_NUMBERS:,} inspect --json prints (docs/cli.md); nothing was simulated. "
            f"`ecs-anim inspect` without --json summarises it, and `ecs-anim bake` stores every frame's state "
            f"in a Zarr cache that numpy reads")


def _state_json(app) -> list[str] | None:
    """``inspect --json``'s object as text parts, one entity at a time (the lists of one entity
    exist at a time, not the whole state's); None when a value is not finite."""
    from . import inspect

    parts = [f'{{"time": {json.dumps(app.clock.time)}, "entities": {{']
    try:
        for i, (name, entity) in enumerate(app.names.items()):
            fields = inspect.entity_state(app, entity)
            parts.append(f'{", " if i else ""}{json.dumps(name)}: {json.dumps(fields, allow_nan=False)}')
    except ValueError:
        return None
    parts.append("}}")
    return parts


def cmd_inspect(args) -> int:
    from . import inspect

    if args.cache:  # the bake plugin's reader, named by path like every plugin's command
        return _command("ecs_anim.systems.bake.commands:inspect_cache")(args)
    app = _load(args.scene)
    refused = check_steps("inspect", "--time", args.time, app)
    if refused:
        print(refused, file=sys.stderr)
        return EXIT_BAD_INPUT
    too_big = _json_too_big(app, args.scene) if args.json else None
    if too_big:
        print(too_big, file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.profile:
        app.profile = {}
    app.advance_to(args.time)
    for note in _notes(app):  # on stderr: the state on stdout stays what a script reads
        print(f"note: {note}", file=sys.stderr)
    if args.json:
        problem = _check_components(app)  # in place, before a byte is printed
        if problem:
            print(problem, file=sys.stderr)
            return EXIT_BAD_INPUT
        text = _state_json(app)
        if text is None:  # a derived value is not finite: say where (the slow walk runs only then)
            print(_check_state(app, inspect.state(app)), file=sys.stderr)
            return EXIT_BAD_INPUT
        for part in text:
            sys.stdout.write(part)
        sys.stdout.write("\n")
    else:
        problem = _check_components(app)
        if problem:
            print(problem, file=sys.stderr)
            return EXIT_BAD_INPUT
        print(inspect.summary(app))
    if args.profile:
        print(inspect.profile_report(app), file=sys.stderr if args.json else sys.stdout)
    return 0


def cmd_schema(args) -> int:
    from pathlib import Path

    from .app import App
    from .files import write_atomically
    from .scene_schema import schema_text

    output = Path(args.output) if args.output else None
    if output is not None and (output.is_dir() or not output.parent.is_dir()):
        why = "is a folder; give a file name" if output.is_dir() else f"is in a folder that does not exist ({output.parent})"
        print(f"schema: the output {args.output!r} {why}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:  # installed (entry-point) plugins, then those named
        app = App()
        for plugin in args.plugin:
            app.add_plugin(plugin)
    except PluginError as exc:
        print(f"schema: {exc}{_module_path_hint(exc, args.plugin)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    text = schema_text(app)
    if output is None:
        sys.stdout.write(text)
        return 0
    write_atomically(output, lambda temporary: Path(temporary).write_text(text, encoding="utf-8"))
    print(f"wrote {args.output} ({len(app.components)} entity keys)")
    return 0


def _module_path_hint(exc: PluginError, plugins: list[str]) -> str:
    """For ``schema --plugin mod:P`` whose module is not importable: where Python looked, and how
    to name a module that sits beside a scene (schema reads no scene, so no folder is trusted)."""
    missing = exc.__cause__
    if not isinstance(missing, ModuleNotFoundError) or not missing.name:
        return ""
    plugin = next((p for p in plugins if p.partition(":")[0].split(".")[0] == missing.name.split(".")[0]), None)
    if plugin is None:
        return ""
    top = missing.name.split(".")[0]
    here = next((c for c in (f"{top}.py", os.path.join(top, "__init__.py")) if os.path.isfile(c)), None)
    found = f" ({here} is in the current folder, which is not on it)" if here else ""
    return (f". Python looks for plugin modules on its module path{found}: for a module beside your scene, run "
            f"`PYTHONPATH=. ecs-anim schema --plugin {plugin}` in the scene's folder (this runs the module's code), "
            f"or install the plugin (pip install -e its folder)")


def _command(path: str):
    """The function at ``module:name``, imported when its command runs: the engine names the
    plugins that own commands by dotted path only, as builtins.py names the plugins."""
    import importlib

    module, _, name = path.partition(":")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:  # a plugin's runner that is not there: say which
        raise PluginError(f"cannot run {path!r}: {type(exc).__name__}: {exc}") from None


EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C or SIGTERM (128 + SIGINT, what shells report)."""


def _interrupt(signum, frame):
    raise KeyboardInterrupt  # SIGTERM unwinds like Ctrl-C: temporary outputs are removed on the way


def main(argv: list[str] | None = None) -> int:
    from . import trust

    commands = plugin_commands()
    args = build_parser(commands).parse_args(argv)
    trust.forget_flags()
    if getattr(args, "trust", False):
        trust.trust_folder(os.path.dirname(os.path.abspath(args.scene)))
    previous = signal.signal(signal.SIGTERM, _interrupt) if threading.current_thread() is threading.main_thread() else None
    try:
        return _command(commands[args.command].run)(args)
    except KeyboardInterrupt:
        print(f"{args.command}: interrupted; no partial output was left", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SceneError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        count = len(exc.problems)
        print(f"{count} problem{'s' if count != 1 else ''} found; nothing was changed.", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (PluginError, ScheduleError) as exc:
        print(f"{getattr(args, 'scene', '')}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # e.g. `ecs-anim inspect ... | head`
        return 0
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
