"""``ecs-anim render``: frames through a headless EGL context, no display needed.

One frame::                 ecs-anim render scene.yaml --time 1 -o frame.png
A range as video::          ecs-anim render scene.yaml --end 4 --fps 30 -o clip.mp4
A range as numbered PNGs::  ecs-anim render scene.yaml --end 4 -o frames_%04d.png

A range renders the frames at start + i / fps for i = 0, 1, ... while the time is <= end, in
order, each reached by fixed steps from time 0 (docs/cli.md), with a tqdm progress bar.
"""

from __future__ import annotations

import os as _os
import sys as _sys
from pathlib import Path as _Path

import numpy as _np

from ecs_anim.systems.render import gfx as _gfx
from ecs_anim import output as _output
from ecs_anim.files import output_problem
from ecs_anim.systems.render.headless import DEFAULT_SAMPLES, HeadlessRenderer
from ecs_anim.frames import MAX_FRAMES, VIDEO_FORMATS, VIDEO_SUFFIXES, check_steps, frame_times

def parse_size(text: str | tuple | None, default=(960, 540)) -> tuple[int, int]:
    """``"WxH"`` -> (w, h)."""
    if text is None:
        return default
    if isinstance(text, tuple):
        return int(text[0]), int(text[1])
    w, _, h = str(text).lower().partition("x")
    return int(w), int(h)


def render_command(args) -> int:
    """Entry of ``ecs-anim render`` (argparse Namespace: scene, time, output, size, start,
    end, fps, view). SceneError propagates to the CLI."""
    from ecs_anim.app import App

    if getattr(args, "cache", None):
        from ecs_anim.systems.bake.commands import EXIT_MISSING_PACKAGE, cached_range, needs_zarr

        missing = needs_zarr("render --cache")
        if missing:
            print(f"render: {missing.partition(': ')[2]}", file=_sys.stderr)
            return EXIT_MISSING_PACKAGE
        problem = cached_range(args)
        if problem:
            print(f"render: {problem}", file=_sys.stderr)
            return 2
    output = str(args.output)
    size = parse_size(getattr(args, "size", None))
    ranged = getattr(args, "end", None) is not None
    problem = _check_output(args, output, ranged)
    parallel = getattr(args, "workers", None) or getattr(args, "scheduler", None)
    if problem is None and parallel:
        from ecs_anim.systems.bake.parallel import needs_dask, parallel_problem

        problem = parallel_problem(args, ranged)
        missing = None if problem else needs_dask()
        if missing:
            print(f"render: {missing}", file=_sys.stderr)
            return 1  # a missing optional package (docs/cli.md, exit status)
    if problem:
        print(f"render: {problem}", file=_sys.stderr)
        return 2
    start = float(getattr(args, "start", 0.0) or 0.0)

    from ecs_anim.memory import Drawing

    app = App()
    if not parallel:  # the memory estimate counts drawing (workers draw in processes of their own)
        app.insert_resource(Drawing("render"))
    app.load(args.scene)

    last = float(args.end) if ranged else float(args.time or 0.0)
    refused = check_steps("render", "--end" if ranged else "--time", last, app)
    if refused:
        print(refused, file=_sys.stderr)
        return 2
    seek = None
    if getattr(args, "cache", None):
        from ecs_anim.systems.bake.commands import cache_seek

        seek, problem = cache_seek(app, args.cache)
        if problem:
            print(f"render: {problem}", file=_sys.stderr)
            return 2
    fps = float(getattr(args, "fps", 30.0) or 30.0)
    times = frame_times(start, float(args.end), fps) if ranged else [float(args.time or 0.0)]
    view = getattr(args, "view", "solid") or "solid"
    try:
        if parallel:
            from ecs_anim.systems.bake.parallel import ParallelRenderer

            renderer = ParallelRenderer(app, times, size, view, cache=getattr(args, "cache", None), fps=fps,
                                        workers=args.workers, scheduler=args.scheduler, scratch=_Path(output).parent,
                                        samples=getattr(args, "samples", DEFAULT_SAMPLES),
                                        shadows=not getattr(args, "no_shadows", False))
        else:
            renderer = HeadlessRenderer(app, size, view=view, seek=seek, samples=getattr(args, "samples", DEFAULT_SAMPLES),
                                        overlay=getattr(args, "overlay", False),
                                        shadows=not getattr(args, "no_shadows", False))
    except _gfx.HeadlessError as exc:
        print(f"render: {exc}", file=_sys.stderr)
        return 1
    try:
        if not ranged:
            pixels = renderer.frame(times[0])
            with _output.replaced(output) as temp:
                _gfx.save_png(pixels, temp)
            print(f"wrote {output} (t = {app.clock.time:g} s, {size[0]}x{size[1]})")
            return 0
        _render_range(renderer, times, output, fps, size)
        return 0
    except OSError as exc:  # a read-only folder, a full disk, ffmpeg refusing, ...
        print(f"render: cannot write {output!r}: {_os_reason(exc)}; nothing was written", file=_sys.stderr)
        return 2
    except _gfx.HeadlessError as exc:  # a worker process found no EGL
        print(f"render: {exc}", file=_sys.stderr)
        return 1
    finally:
        renderer.release()


def _os_reason(exc: OSError) -> str:
    """One line of why a write failed: the OS's words, or the first line of the message."""
    return exc.strerror or next((line.strip() for line in str(exc).splitlines() if line.strip()), type(exc).__name__)


def _check_output(args, output: str, ranged: bool) -> str | None:
    """Why the render arguments cannot work, before the scene is loaded (or None)."""
    start = getattr(args, "start", None)
    time = getattr(args, "time", None)
    suffix = _Path(output).suffix.lower()
    if ranged and time is not None:
        return (f"give --time T for one frame or --start/--end for a range, not both "
                f"(got --time {time:g} and --end {args.end:g})")
    if not ranged and start:
        return f"--start {start:g} needs --end (a range); for one frame give --time"
    if not ranged and "%" in output:
        return f"{output!r} is a numbered pattern; give --end (and --start, --fps) for a range"
    if ranged and "%" not in output and suffix not in VIDEO_SUFFIXES:
        return (f"a range needs a video ({', '.join(VIDEO_SUFFIXES)}) or a pattern like frames_%04d.png, "
                f"got {output!r}")
    if not ranged and suffix != ".png":
        return f"one frame is written as PNG, got {output!r} (for a video give --end)"
    if ranged and "%" in output:
        try:
            first, second = output % 0, output % 1
        except (TypeError, ValueError) as exc:
            return f"{output!r} is not a frame pattern ({exc}); use one %d field, e.g. frames_%04d.png (%% for a literal %)"
        if first == second:
            return f"{output!r} gives every frame the same name; use one %d field, e.g. frames_%04d.png"
        if _Path(first).suffix.lower() != ".png":
            return f"numbered frames are written as PNG, got {output!r} (for a video give e.g. clip.mp4)"
    if ranged:
        start_value = float(start or 0.0)
        if args.end < start_value:
            return f"--end ({args.end:g}) is before --start ({start_value:g})"
        count = (args.end - start_value) * float(getattr(args, "fps", 30.0) or 30.0) + 1
        if count > MAX_FRAMES:
            return (f"--start {start_value:g} --end {args.end:g} at --fps {getattr(args, 'fps', 30.0) or 30.0:g} is "
                    f"{count:,.0f} frames; at most {MAX_FRAMES:,} are allowed")
    names = [output % 0, output % 1] if ranged and "%" in output else [output]
    for name in names:
        problem = output_problem(name, args.scene, "the output")
        if problem:
            return problem
    return None


"""Longest file name (one path component) in bytes on Linux, macOS and Windows file systems."""


def _render_range(renderer: HeadlessRenderer, times, output: str, fps: float, size) -> None:
    """Every frame at ``times`` into a video or numbered PNGs, under temporary names until complete."""
    from tqdm import tqdm

    bar = tqdm(times, desc="render", unit="frame", file=_sys.stderr)
    if "%" in output:
        with _output.replaced_sequence(output) as pattern:
            for i, t in enumerate(bar):
                _gfx.save_png(renderer.frame(float(t)), pattern % i)
        print(f"wrote {len(times)} frames {output % 0} .. {output % (len(times) - 1)}")
        return
    with _output.replaced(output) as temp:
        _write_video(renderer, bar, str(temp), _Path(output).suffix.lower(), fps, size)
    w, h = size
    print(f"wrote {output} ({len(times)} frames at {fps:g} fps, {w}x{h})")


def _write_video(renderer: HeadlessRenderer, times, path: str, suffix: str, fps: float, size) -> None:
    import imageio_ffmpeg

    # yuv420p needs even sizes; pad by repeating the last column/row
    w, h = size
    even = (w + w % 2, h + h % 2)
    # quiet: ffmpeg's own lines would reach the terminal around ours; a failure is one line below
    writer = imageio_ffmpeg.write_frames(path, even, fps=fps, macro_block_size=1, ffmpeg_log_level="quiet",
                                         **VIDEO_FORMATS[suffix])
    try:
        writer.send(None)
        try:
            for t in times:
                pixels = renderer.frame(float(t))
                if even != (w, h):
                    pixels = _np.pad(pixels, ((0, even[1] - h), (0, even[0] - w), (0, 0)), mode="edge")
                writer.send(_np.ascontiguousarray(pixels))
        finally:
            writer.close()
    except OSError as exc:  # imageio-ffmpeg's message is the OS error, then the whole ffmpeg command
        raise OSError(f"ffmpeg stopped encoding {suffix} with {VIDEO_FORMATS[suffix]['codec']} ({_os_reason(exc)})") from None
    if _os.path.getsize(path) == 0:  # ffmpeg gave up before writing (its exit status is not reported)
        raise OSError(f"ffmpeg wrote nothing encoding {suffix} with {VIDEO_FORMATS[suffix]['codec']}")
