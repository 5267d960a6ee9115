"""ecs-anim command line: play, render, inspect, validate (DESIGN §6).

Bad input never gives a traceback: the problems go to stderr, located, and the exit status is 2.
"""

from __future__ import annotations

import argparse
import json
import sys

from .app import PluginError
from .errors import SceneError
from .schedule import ScheduleError

EXIT_BAD_INPUT = 2


def _size(text: str) -> str:
    w, sep, h = text.lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit() or not (16 <= int(w) <= 8192 and 16 <= int(h) <= 8192):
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ecs-anim", description="Play, render and inspect ecs-anim scenes.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("play", help="open a window and play a scene with the keyboard")
    p.add_argument("scene")
    p.add_argument("--size", type=_size, default="960x540", help="window size WxH (default 960x540)")
    p.add_argument("--state-file", help="write the final state as JSON here on exit (for scripts and tests)")
    p.add_argument("--no-reload", action="store_true", help="do not watch the scene file for changes")

    p = sub.add_parser("render", help="render one frame (PNG) or a range (video or numbered PNGs), no screen needed")
    p.add_argument("scene")
    p.add_argument("-o", "--output", required=True, help="frame.png, clip.mp4 or frames_%%04d.png")
    p.add_argument("--time", type=_nonnegative, default=None, help="time of a single frame in seconds")
    p.add_argument("--start", type=_nonnegative, default=0.0, help="first frame time of a range (default 0)")
    p.add_argument("--end", type=_nonnegative, default=None, help="last frame time of a range")
    p.add_argument("--fps", type=_positive, default=30.0, help="frames per second of a range (default 30)")
    p.add_argument("--size", type=_size, default="960x540", help="image size WxH (default 960x540)")
    p.add_argument("--view", choices=["solid", "wireframe", "points", "bones"], default="solid", help="draw mode")

    p = sub.add_parser("inspect", help="simulate to a time and print the state")
    p.add_argument("scene")
    p.add_argument("--time", type=_nonnegative, default=0.0, help="seconds; reached by round(t / timestep) steps")
    p.add_argument("--json", action="store_true", help="print the DESIGN §6 JSON object")
    p.add_argument("--profile", action="store_true", help="print the time per step of each system")

    p = sub.add_parser("validate", help="check a scene and report every problem")
    p.add_argument("scene")
    return parser


def _load(path: str):
    from .app import App

    return App().load(path)


def cmd_validate(args) -> int:
    app = _load(args.scene)
    print(f"{args.scene}: ok ({len(app.names)} entities, timestep {app.clock.timestep * 1000:g} ms)")
    return 0


def cmd_inspect(args) -> int:
    from . import inspect

    app = _load(args.scene)
    if args.profile:
        app.profile = {}
    app.advance_to(args.time)
    if args.json:
        json.dump(inspect.state(app), sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print(inspect.summary(app))
    if args.profile:
        print(inspect.profile_report(app), file=sys.stderr if args.json else sys.stdout)
    return 0


def cmd_render(args) -> int:
    from .offscreen import render_command

    return render_command(args)


def cmd_play(args) -> int:
    from .viewer import play_command

    return play_command(args)


COMMANDS = {"validate": cmd_validate, "inspect": cmd_inspect, "render": cmd_render, "play": cmd_play}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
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


if __name__ == "__main__":
    sys.exit(main())
