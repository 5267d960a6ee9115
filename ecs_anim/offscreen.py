"""``ecs-anim render``: frames through a headless EGL context, no display needed.

One frame::                 ecs-anim render scene.yaml --time 1 -o frame.png
A range as video::          ecs-anim render scene.yaml --end 4 --fps 30 -o clip.mp4
A range as numbered PNGs::  ecs-anim render scene.yaml --end 4 -o frames_%04d.png

A range renders the frames at start + i / fps for i = 0, 1, ... while the time is <= end, in
order, each reached by fixed steps from time 0 (docs/architecture.md, Time), with a tqdm progress bar.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

import numpy as _np

from . import gfx as _gfx

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".avi", ".webm", ".gif")
"""Outputs written through imageio-ffmpeg."""

DEFAULT_SAMPLES = 4
"""Multisampling of rendered images (edges without staircases)."""


def parse_size(text: str | tuple | None, default=(960, 540)) -> tuple[int, int]:
    """``"WxH"`` -> (w, h)."""
    if text is None:
        return default
    if isinstance(text, tuple):
        return int(text[0]), int(text[1])
    w, _, h = str(text).lower().partition("x")
    return int(w), int(h)


def frame_times(start: float, end: float, fps: float) -> _np.ndarray:
    """start + i / fps for every i with a time <= end (with a hair of tolerance)."""
    count = int(_np.floor((end - start) * fps + 1e-6)) + 1
    return start + _np.arange(max(count, 0)) / fps


class HeadlessRenderer:
    """An App drawn into an offscreen framebuffer: ``frame(t)`` -> (h, w, 3) uint8 pixels.

    ``view`` is a draw mode ("solid", "wireframe", "points") or "bones" (solid, skins
    coloured by bone weight). The camera is fixed when the scene is loaded, at time 0, so all
    frames of a range (and renders at different times) share it.
    """

    def __init__(self, app, size: tuple[int, int] = (960, 540), *, samples: int = DEFAULT_SAMPLES,
                 view: str = "solid", ctx=None, seek=None, overlay: bool = False, shadows: bool = True):
        from .systems.render import ensure_camera, view_state

        self.app = app
        self.seek = seek or app.advance_to  #: seek(t) puts the app in its state at time t
        self.ctx = ctx or _gfx.create_headless_context()
        self.target = _gfx.Offscreen(self.ctx, size, samples)
        app.resources["gl"] = self.ctx
        app.resources["target"] = self.target.fbo
        state = view_state(app)
        state.bones = view == "bones"
        state.mode = "solid" if view == "bones" else view
        state.shadows = shadows
        ensure_camera(app)
        self.overlay = self.controls = None
        if overlay:
            from .overlay import Overlay
            from .viewer import Controls

            self.controls = Controls(app, out=lambda text: None)
            self.overlay = Overlay(self.ctx, self.target.size)

    def frame(self, time: float | None = None) -> _np.ndarray:
        """The image at ``time`` (seconds; None: now), (h, w, 3) uint8, top row first."""
        if time is not None:
            self.seek(time)
        self.app.render()
        if self.overlay is None:
            return self.target.read()
        resolved = self.target.resolve()  # the overlay is drawn sharp over the resolved scene
        resolved.viewport = (0, 0, *self.target.size)
        self.overlay.draw(resolved, self.controls)
        return self.target.read(resolve=False)

    def release(self) -> None:
        self.app.resources.pop("gl", None)
        self.app.resources.pop("target", None)
        if self.overlay is not None:
            self.overlay.release()
        self.target.release()


def render_command(args) -> int:
    """Entry of ``ecs-anim render`` (argparse Namespace: scene, time, output, size, start,
    end, fps, view). SceneError propagates to the CLI."""
    from .app import App

    if getattr(args, "workers", None) or getattr(args, "scheduler", None):
        from .parallel import render_parallel_command

        return render_parallel_command(args)
    if getattr(args, "cache", None):
        from .bake_cli import cached_range

        problem = cached_range(args)
        if problem:
            print(f"render: {problem}", file=_sys.stderr)
            return 2
    output = str(args.output)
    size = parse_size(getattr(args, "size", None))
    ranged = getattr(args, "end", None) is not None
    problem = _check_output(args, output, ranged)
    if problem:
        print(f"render: {problem}", file=_sys.stderr)
        return 2
    start = float(getattr(args, "start", 0.0) or 0.0)

    app = App().load(args.scene)
    from .cli import check_steps

    last = float(args.end) if ranged else float(args.time or 0.0)
    refused = check_steps("render", "--end" if ranged else "--time", last, app.clock.timestep)
    if refused:
        print(refused, file=_sys.stderr)
        return 2
    seek = None
    if getattr(args, "cache", None):
        from .bake_cli import cache_seek

        seek, problem = cache_seek(app, args.cache)
        if problem:
            print(f"render: {problem}", file=_sys.stderr)
            return 2
    try:
        renderer = HeadlessRenderer(app, size, view=getattr(args, "view", "solid") or "solid", seek=seek,
                                    samples=getattr(args, "samples", DEFAULT_SAMPLES),
                                    overlay=getattr(args, "overlay", False), shadows=not getattr(args, "no_shadows", False))
    except _gfx.HeadlessError as exc:
        print(f"render: {exc}", file=_sys.stderr)
        return 1
    try:
        if not ranged:
            time = float(args.time or 0.0)
            _gfx.save_png(renderer.frame(time), output)
            print(f"wrote {output} (t = {app.clock.time:g} s, {size[0]}x{size[1]})")
            return 0
        fps = float(getattr(args, "fps", 30.0) or 30.0)
        times = frame_times(start, float(args.end), fps)
        _render_range(renderer, times, output, fps, size)
        return 0
    except OSError as exc:  # a read-only folder, a full disk, ...
        print(f"render: cannot write {exc.filename or output!r}: {exc.strerror or exc}", file=_sys.stderr)
        return 2
    finally:
        renderer.release()


MAX_FRAMES = 1_000_000
"""Most frames one range may have (over 9 hours at 30 fps)."""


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


def output_problem(name: str, scene: str, label: str) -> str | None:
    """Why the file ``name`` cannot be written (a folder, a missing folder, or the ``scene``
    file itself, which must never be overwritten), checked before anything is loaded; None
    when it can. ``label`` names it in the message ("the output", "--state-file")."""
    path = _Path(name)
    if path.is_dir():
        return f"{label} {name!r} is a folder; give a file name"
    if not path.parent.is_dir():
        return f"the folder of {label} {name!r} does not exist ({path.parent}); create it first"
    if path.exists() and _Path(scene).exists() and path.resolve() == _Path(scene).resolve():
        return f"{label} {name!r} is the scene file itself; it would be overwritten"
    return None


def _render_range(renderer: HeadlessRenderer, times, output: str, fps: float, size) -> None:
    from tqdm import tqdm

    _Path(output).parent.mkdir(parents=True, exist_ok=True) if _Path(output).parent != _Path("") else None
    bar = tqdm(times, desc="render", unit="frame", file=_sys.stderr)
    if "%" in output:
        for i, t in enumerate(bar):
            _gfx.save_png(renderer.frame(float(t)), output % i)
        print(f"wrote {len(times)} frames {output % 0} .. {output % (len(times) - 1)}")
        return
    import imageio_ffmpeg

    # yuv420p needs even sizes; pad by repeating the last column/row
    w, h = size
    even = (w + w % 2, h + h % 2)
    writer = imageio_ffmpeg.write_frames(output, even, fps=fps, quality=8, macro_block_size=1,
                                         pix_fmt_out="yuv420p" if not output.lower().endswith(".gif") else "rgb24")
    writer.send(None)
    try:
        for t in bar:
            pixels = renderer.frame(float(t))
            if even != (w, h):
                pixels = _np.pad(pixels, ((0, even[1] - h), (0, even[0] - w), (0, 0)), mode="edge")
            writer.send(_np.ascontiguousarray(pixels))
    finally:
        writer.close()
    print(f"wrote {output} ({len(times)} frames at {fps:g} fps, {w}x{h})")
