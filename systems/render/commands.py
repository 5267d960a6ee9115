"""The render plugin's commands: ``ecs-anim play`` (a window) and ``ecs-anim render`` (images
and videos without a screen), docs/cli.md. Only their arguments live here, so the parser is
built without GL; each runner is imported when its command runs."""

from __future__ import annotations

import sys as _sys

from ecs_anim.arguments import fps, samples, seconds, size, workers
from ecs_anim.registries import Command

EXIT_BAD_INPUT = 2


def configure_play(p) -> None:
    p.add_argument("scene")
    p.add_argument("--size", type=size, default="960x540", help="window size WxH (default 960x540)")
    p.add_argument("--state-file", help="write the final state as JSON here on exit (for scripts and tests)")
    p.add_argument("--no-reload", action="store_true", help="do not watch the scene file for changes")
    p.add_argument("--paused", action="store_true", help="open paused (default: start playing)")
    p.add_argument("--samples", type=samples, default=4, help="multisampling (MSAA) samples, 0 = off (default 4)")
    p.add_argument("--no-shadows", action="store_true", help="no shadow from the key light (L toggles it)")


def configure_render(p) -> None:
    p.add_argument("scene")
    p.add_argument("-o", "--output", required=True, help="frame.png, clip.mp4 or frames_%%04d.png")
    p.add_argument("--time", type=seconds, default=None, help="time of a single frame in seconds")
    p.add_argument("--start", type=seconds, default=None, help="first frame time of a range (default 0)")
    p.add_argument("--end", type=seconds, default=None, help="last frame time of a range")
    p.add_argument("--fps", type=fps, default=None, help="frames per second of a range (default 30, or the cache's)")
    p.add_argument("--size", type=size, default="960x540", help="image size WxH (default 960x540)")
    p.add_argument("--view", choices=["solid", "wireframe", "points", "bones"], default="solid", help="draw mode")
    p.add_argument("--samples", type=samples, default=4, help="multisampling (MSAA) samples, 0 = off (default 4)")
    p.add_argument("--overlay", action="store_true", help="draw play's overlay (time, timestep, view, timeline) into the frames")
    p.add_argument("--no-shadows", action="store_true", help="no shadow from the key light")
    p.add_argument("--cache", help="draw the frames from this baked cache (ecs-anim bake) instead of simulating")
    p.add_argument("--workers", type=workers, default=None,
                   help="render a range in N worker processes through Dask (bakes first unless --cache)")
    p.add_argument("--scheduler", help="address of a Dask scheduler (tcp://HOST:8786) to render a range on")


def play(args) -> int:
    """``ecs-anim play``: --state-file checked before any window opens, then the viewer."""
    from ecs_anim.files import output_problem

    if args.state_file:
        problem = output_problem(args.state_file, args.scene, "--state-file")
        if problem:
            print(f"play: {problem}", file=_sys.stderr)
            return EXIT_BAD_INPUT
    from ecs_anim.systems.render.viewer import play_command

    return play_command(args)


PLAY = Command("open a window and play a scene with the keyboard", configure_play,
               "ecs_anim.systems.render.commands:play", trust=True)
RENDER = Command("render one frame (PNG) or a range (video or numbered PNGs), no screen needed", configure_render,
                 "ecs_anim.systems.render.offscreen:render_command", trust=True)
