"""The argument types and shapes that commands share (the engine's and the plugins'), so that
every command says the same thing about a bad size, time or rate (docs/cli.md).

A plugin's ``Command.configure(parser)`` uses them::

    from ecs_anim.arguments import seconds
    parser.add_argument("--time", type=seconds, default=0.0)
"""

from __future__ import annotations

import argparse as _argparse

MIN_FPS, MAX_FPS = 0.01, 1000.0
"""--fps range: ffmpeg stores the rate as a fraction and refuses 0 (what 1e-300 rounds to)."""


def size(text: str) -> str:
    """``WIDTHxHEIGHT``, each 16 to 8192 pixels."""
    w, sep, h = text.lower().partition("x")
    if not sep or not (w + h).isascii() or not w.isdigit() or not h.isdigit() or not (16 <= int(w) <= 8192 and 16 <= int(h) <= 8192):
        raise _argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT between 16 and 8192, e.g. 960x540, got {text!r}")
    return text.lower()


def seconds(text: str) -> float:
    """A finite time >= 0 in seconds."""
    try:
        value = float(text)
    except ValueError:
        raise _argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise _argparse.ArgumentTypeError(f"expected a finite time >= 0 s, got {text!r}")
    return value


def positive(text: str) -> float:
    """A finite number > 0."""
    value = seconds(text)
    if value == 0:
        raise _argparse.ArgumentTypeError("expected a positive number, got 0")
    return value


def samples(text: str) -> int:
    """Multisampling samples: 0 (off), 2, 4, 8 or 16."""
    if text not in ("0", "1", "2", "4", "8", "16"):
        raise _argparse.ArgumentTypeError(f"expected 0 (off), 2, 4, 8 or 16 samples, got {text!r}")
    return int(text)


def fps(text: str) -> float:
    """Frames per second between MIN_FPS and MAX_FPS."""
    value = seconds(text)
    if not MIN_FPS <= value <= MAX_FPS:
        raise _argparse.ArgumentTypeError(f"expected frames per second between {MIN_FPS:g} and {MAX_FPS:g}, got {text!r}")
    return value


def workers(text: str) -> int:
    """A number of worker processes, 1 to 256."""
    if not text.isdigit() or not 1 <= int(text) <= 256:
        raise _argparse.ArgumentTypeError(f"expected a number of worker processes from 1 to 256, got {text!r}")
    return int(text)


def frame_range(parser: _argparse.ArgumentParser, output: str) -> _argparse.ArgumentParser:
    """SCENE, -o OUTPUT and the frames start + i / fps <= end (``--end`` required), as bake takes them."""
    parser.add_argument("scene")
    parser.add_argument("-o", "--output", required=True, help=output)
    parser.add_argument("--start", type=seconds, default=0.0, help="first frame time (default 0)")
    parser.add_argument("--end", type=seconds, required=True, help="last frame time in seconds")
    parser.add_argument("--fps", type=positive, default=30.0, help="frames per second (default 30)")
    return parser
