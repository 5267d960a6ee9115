"""``ecs-anim render``: frames through a headless EGL context, no display needed.

One frame::                 ecs-anim render scene.yaml --time 1 -o frame.png
A range as video::          ecs-anim render scene.yaml --end 4 --fps 30 -o clip.mp4
A range as numbered PNGs::  ecs-anim render scene.yaml --end 4 -o frames_%04d.png

A range renders the frames at start + i / fps for i = 0, 1, ... while the time is <= end, in
order, each reached by fixed steps from time 0 (DESIGN §6), with a tqdm progress bar.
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
                 view: str = "solid", ctx=None):
        from .systems.render import ensure_camera, view_state

        self.app = app
        self.ctx = ctx or _gfx.create_headless_context()
        self.target = _gfx.Offscreen(self.ctx, size, samples)
        app.resources["gl"] = self.ctx
        app.resources["target"] = self.target.fbo
        state = view_state(app)
        state.bones = view == "bones"
        state.mode = "solid" if view == "bones" else view
        ensure_camera(app)

    def frame(self, time: float | None = None) -> _np.ndarray:
        if time is not None:
            self.app.advance_to(time)
        self.app.render()
        return self.target.read()

    def release(self) -> None:
        self.app.resources.pop("gl", None)
        self.app.resources.pop("target", None)
        self.target.release()


def render_command(args) -> int:
    """Entry of ``ecs-anim render`` (argparse Namespace: scene, time, output, size, start,
    end, fps, view). SceneError propagates to the CLI."""
    from .app import App

    output = str(args.output)
    size = parse_size(getattr(args, "size", None))
    ranged = getattr(args, "end", None) is not None
    suffix = _Path(output).suffix.lower()
    if not ranged and "%" in output:
        print(f"render: {output!r} is a numbered pattern; give --end (and --start, --fps) for a range", file=_sys.stderr)
        return 2
    if ranged and "%" not in output and suffix not in VIDEO_SUFFIXES:
        print(f"render: a range needs a video ({', '.join(VIDEO_SUFFIXES)}) or a pattern like frames_%04d.png, "
              f"got {output!r}", file=_sys.stderr)
        return 2
    if not ranged and suffix != ".png":
        print(f"render: one frame is written as PNG, got {output!r} (for a video give --end)", file=_sys.stderr)
        return 2
    folder = _Path(output).parent
    if not folder.is_dir():
        print(f"render: the folder of {output!r} does not exist ({folder}); create it first", file=_sys.stderr)
        return 2
    start = float(getattr(args, "start", 0.0) or 0.0)
    if ranged and args.end < start:
        print(f"render: --end ({args.end:g}) is before --start ({start:g})", file=_sys.stderr)
        return 2

    app = App().load(args.scene)
    try:
        renderer = HeadlessRenderer(app, size, view=getattr(args, "view", "solid") or "solid")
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
    finally:
        renderer.release()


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
