"""ecs-anim command line: play, render, inspect, validate, schema, export (docs/cli.md).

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


def _size(text: str) -> str:
    w, sep, h = text.lower().partition("x")
    if not sep or not (w + h).isascii() or not w.isdigit() or not h.isdigit() or not (16 <= int(w) <= 8192 and 16 <= int(h) <= 8192):
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT between 16 and 8192, e.g. 960x540, got {text!r}")
    return text.lower()


def _nonnegative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite time >= 0 s, got {text!r}")
    return value


def _positive(text: str) -> float:
    value = _nonnegative(text)
    if value == 0:
        raise argparse.ArgumentTypeError("expected a positive number, got 0")
    return value


def _samples(text: str) -> int:
    if text not in ("0", "1", "2", "4", "8", "16"):
        raise argparse.ArgumentTypeError(f"expected 0 (off), 2, 4, 8 or 16 samples, got {text!r}")
    return int(text)


def _fps(text: str) -> float:
    value = _nonnegative(text)
    if not MIN_FPS <= value <= MAX_FPS:
        raise argparse.ArgumentTypeError(f"expected frames per second between {MIN_FPS:g} and {MAX_FPS:g}, got {text!r}")
    return value


MIN_FPS, MAX_FPS = 0.01, 1000.0
"""--fps range: ffmpeg stores the rate as a fraction and refuses 0 (what 1e-300 rounds to)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ecs-anim", description="Play, render and inspect ecs-anim scenes.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("play", help="open a window and play a scene with the keyboard")
    p.add_argument("scene")
    p.add_argument("--size", type=_size, default="960x540", help="window size WxH (default 960x540)")
    p.add_argument("--state-file", help="write the final state as JSON here on exit (for scripts and tests)")
    p.add_argument("--no-reload", action="store_true", help="do not watch the scene file for changes")
    p.add_argument("--paused", action="store_true", help="open paused (default: start playing)")
    p.add_argument("--samples", type=_samples, default=4, help="multisampling (MSAA) samples, 0 = off (default 4)")
    p.add_argument("--no-shadows", action="store_true", help="no shadow from the key light (L toggles it)")

    p = sub.add_parser("render", help="render one frame (PNG) or a range (video or numbered PNGs), no screen needed")
    p.add_argument("scene")
    p.add_argument("-o", "--output", required=True, help="frame.png, clip.mp4 or frames_%%04d.png")
    p.add_argument("--time", type=_nonnegative, default=None, help="time of a single frame in seconds")
    p.add_argument("--start", type=_nonnegative, default=None, help="first frame time of a range (default 0)")
    p.add_argument("--end", type=_nonnegative, default=None, help="last frame time of a range")
    p.add_argument("--fps", type=_fps, default=None, help="frames per second of a range (default 30, or the cache's)")
    p.add_argument("--size", type=_size, default="960x540", help="image size WxH (default 960x540)")
    p.add_argument("--view", choices=["solid", "wireframe", "points", "bones"], default="solid", help="draw mode")
    p.add_argument("--samples", type=_samples, default=4, help="multisampling (MSAA) samples, 0 = off (default 4)")
    p.add_argument("--overlay", action="store_true", help="draw play's overlay (time, timestep, view, timeline) into the frames")
    p.add_argument("--no-shadows", action="store_true", help="no shadow from the key light")
    p.add_argument("--cache", help="draw the frames from this baked cache (ecs-anim bake) instead of simulating")
    p.add_argument("--workers", type=_workers, default=None,
                   help="render a range in N worker processes through Dask (bakes first unless --cache)")
    p.add_argument("--scheduler", help="address of a Dask scheduler (tcp://HOST:8786) to render a range on")

    p = sub.add_parser("inspect", help="simulate to a time and print the state")
    p.add_argument("scene")
    p.add_argument("--time", type=_nonnegative, default=0.0, help="seconds; reached by round(t / timestep) steps")
    p.add_argument("--json", action="store_true", help="print the state as one JSON object (docs/cli.md)")
    p.add_argument("--profile", action="store_true", help="print the time per step of each system")
    p.add_argument("--cache", help="read the frame at --time from this baked cache instead of simulating")

    p = _frames_command(sub, "bake", "simulate a range once and store every frame's state in a Zarr cache",
                        "the cache, e.g. cache.zarr (a folder)")
    p.add_argument("--force", action="store_true", help="replace a cache of another bake at -o")

    p = sub.add_parser("plot", help="draw entities' animation curves over time to an image (needs matplotlib)")
    p.add_argument("scene")
    p.add_argument("--entity", action="append", required=True, help="entity whose curves to draw (repeat for more)")
    p.add_argument("--channel", action="append", choices=["translation", "rotation", "orientation", "scale"],
                   help="only these curves (repeat for more; default: all of the entity's)")
    p.add_argument("--time", type=_nonnegative, default=None, help="mark the values at this time in seconds")
    p.add_argument("-o", "--output", required=True, help="curves.png (or .svg, .pdf)")

    p = sub.add_parser("validate", help="check a scene and report every problem")
    p.add_argument("scene")

    p = sub.add_parser("schema", help="print or write the JSON Schema of scenes, for completion in editors")
    p.add_argument("-o", "--output", help="file to write, e.g. scene.schema.json (default: print it)")
    p.add_argument("--plugin", action="append", default=[], metavar="MODULE:CLASS",
                   help="describe this plugin's keys too (repeat for more); installed plugins are always in")

    p = sub.add_parser("export", help="write the scene for other tools: glTF 2.0 (.glb, .gltf) or USD (.usdc, .usda)")
    p.add_argument("scene")
    p.add_argument("-o", "--output", required=True,
                   help="out.glb, out.gltf, scene.usdc or scene.usda (the suffix picks the format)")
    p.add_argument("--fps", type=_positive, default=30.0,
                   help="frames per second: USD's frame rate; glTF's samples of motion not exported exactly (default 30)")
    p.add_argument("--start", type=_nonnegative, default=0.0, help="USD: first frame time (default 0)")
    p.add_argument("--end", type=_nonnegative, default=None,
                   help="last time exported, seconds (USD: required; glTF: default the scene's duration, else the last key)")
    for command in ("play", "render", "inspect", "validate", "bake"):
        if command in sub.choices:
            sub.choices[command].add_argument(
                "--trust", action="store_true",
                help="let the scene import plugin modules from its own folder (runs their code; see docs/plugins.md)")
    return parser


def _frames_command(sub, name: str, help: str, output: str) -> argparse.ArgumentParser:
    """A subcommand over the frames start + i / fps <= end (bake, export)."""
    p = sub.add_parser(name, help=help)
    p.add_argument("scene")
    p.add_argument("-o", "--output", required=True, help=output)
    p.add_argument("--start", type=_nonnegative, default=0.0, help="first frame time (default 0)")
    p.add_argument("--end", type=_nonnegative, required=True, help="last frame time in seconds")
    p.add_argument("--fps", type=_positive, default=30.0, help="frames per second (default 30)")
    return p


def _workers(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 256:
        raise argparse.ArgumentTypeError(f"expected a number of worker processes from 1 to 256, got {text!r}")
    return int(text)


def _load(path: str):
    from .app import App

    return App().load(path)


def cmd_validate(args) -> int:
    app = _load(args.scene)
    print(f"{args.scene}: ok ({len(app.names)} entities, timestep {app.clock.timestep * 1000:g} ms)")
    for note in _notes(app):
        print(f"note: {note}")
    return 0


def _notes(app) -> list[str]:
    """What components read that their files did not say (a BVH with more rows than ``Frames:``):
    the ``notes`` list a component may carry."""
    notes = []
    for entity in app.names.values():
        for component in app.components_of(entity):
            notes.extend(getattr(component, "notes", None) or ())
    return notes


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


def _not_finite(app, name: str, field: str, time: float) -> str:
    where = f"{app.scene.path}:" if app.scene is not None else ""
    spec = next((e for e in (app.scene.entities if app.scene is not None else ()) if e.name == name), None)
    if spec is not None:
        where += f"{spec.node.start_mark.line + 1}:{spec.node.start_mark.column + 1}:"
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


def cmd_inspect(args) -> int:
    from . import inspect

    if args.cache:
        return _command("ecs_anim.systems.bake.commands:inspect_cache")(args)
    app = _load(args.scene)
    refused = check_steps("inspect", "--time", args.time, app)
    if refused:
        print(refused, file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.profile:
        app.profile = {}
    app.advance_to(args.time)
    if args.json:
        state = inspect.state(app)
        try:
            text = json.dumps(state, allow_nan=False)
        except ValueError:  # NaN or infinity somewhere: say where (the slow walk runs only then)
            print(_check_state(app, state), file=sys.stderr)
            return EXIT_BAD_INPUT
        sys.stdout.write(text + "\n")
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
        print(f"schema: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    text = schema_text(app)
    if output is None:
        sys.stdout.write(text)
        return 0
    write_atomically(output, lambda temporary: Path(temporary).write_text(text, encoding="utf-8"))
    print(f"wrote {args.output} ({len(app.components)} entity keys)")
    return 0


def _command(path: str):
    """The function at ``module:name``, imported when its command runs: the engine names the
    plugins that own commands by dotted path only, as builtins.py names the plugins."""
    import importlib

    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


def cmd_render(args) -> int:
    return _command("ecs_anim.systems.render.offscreen:render_command")(args)


def _check_state_file(args) -> str | None:
    """Why --state-file cannot be written, checked before any window opens."""
    from .files import output_problem

    if not args.state_file:
        return None
    problem = output_problem(args.state_file, args.scene, "--state-file")
    return f"play: {problem}" if problem else None


def cmd_play(args) -> int:
    problem = _check_state_file(args)
    if problem:
        print(problem, file=sys.stderr)
        return EXIT_BAD_INPUT

    return _command("ecs_anim.systems.render.viewer:play_command")(args)


def cmd_plot(args) -> int:
    return _command("ecs_anim.systems.plot.command:plot_command")(args)


def cmd_bake(args) -> int:
    return _command("ecs_anim.systems.bake.commands:bake_command")(args)


def cmd_export(args) -> int:
    """The suffix of -o picks the exporter a plugin registered (ecs_anim/export.py)."""
    from .export import export_command

    return export_command(args)


COMMANDS = {"validate": cmd_validate, "inspect": cmd_inspect, "render": cmd_render, "play": cmd_play,
            "bake": cmd_bake, "schema": cmd_schema, "plot": cmd_plot, "export": cmd_export}


EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C or SIGTERM (128 + SIGINT, what shells report)."""


def _interrupt(signum, frame):
    raise KeyboardInterrupt  # SIGTERM unwinds like Ctrl-C: temporary outputs are removed on the way


def main(argv: list[str] | None = None) -> int:
    from . import trust

    args = build_parser().parse_args(argv)
    trust.forget_flags()
    if getattr(args, "trust", False):
        trust.trust_folder(os.path.dirname(os.path.abspath(args.scene)))
    previous = signal.signal(signal.SIGTERM, _interrupt) if threading.current_thread() is threading.main_thread() else None
    try:
        return COMMANDS[args.command](args)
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
