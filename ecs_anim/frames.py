"""The step and frame arithmetic the commands share (render, bake, inspect): limits that refuse
a run of hours at once, the times of a frame range and the video formats."""

from __future__ import annotations

import math

import numpy as _np

MAX_STEPS = 1_000_000
"""Most fixed steps one command may simulate (10,000 s at 10 ms); a larger --time is refused at
once instead of running for hours (an empty scene takes about 30 us a step)."""

MAX_FRAMES = 1_000_000
"""Most frames one range may have (over 9 hours at 30 fps)."""

_H264 = {"codec": "libx264", "pix_fmt_out": "yuv420p", "quality": 8}
VIDEO_FORMATS = {
    ".mp4": _H264, ".mkv": _H264, ".mov": _H264, ".avi": _H264,
    # VP9 at constant quality; "realtime" keeps its encoder about as fast as x264's default
    ".webm": {"codec": "libvpx-vp9", "pix_fmt_out": "yuv420p", "quality": None,
              "output_params": ["-crf", "32", "-b:v", "0", "-deadline", "realtime", "-cpu-used", "8"]},
    # a palette made from the whole clip, then used for every frame: GIF's 256 colours, well chosen
    ".gif": {"codec": "gif", "pix_fmt_out": "pal8", "quality": None,
             "output_params": ["-filter_complex", "split[a][b];[a]palettegen=stats_mode=full[p];[b][p]paletteuse"]},
}
"""The encoder of each video container written through imageio-ffmpeg's ffmpeg."""

VIDEO_SUFFIXES = tuple(VIDEO_FORMATS)
"""Outputs written through imageio-ffmpeg."""


def check_steps(command: str, option: str, t: float, app) -> str | None:
    """Why reaching time ``t`` from 0 is refused, or None: a time that is not finite, or more than
    MAX_STEPS fixed steps of a scene that simulates (``app``: the App, or its timestep in
    seconds for a scene that is taken to simulate). A scene with nothing to simulate answers
    any finite time without stepping."""
    if not math.isfinite(t):
        return f"{command}: {option} must be a finite number of seconds, got {t:g}"
    if hasattr(app, "clock"):
        if not app.simulates():
            return None
        timestep = app.clock.timestep
    else:
        timestep = app
    steps = t / timestep  # may be inf (--time 1e308): compare before rounding
    if steps < MAX_STEPS + 0.5:
        return None
    count = f"{round(steps):,}" if steps < 1e15 else f"{steps:.3g}" if math.isfinite(steps) else "over 1e+308"
    return (f"{command}: {option} {t:g} s takes {count} steps of {timestep * 1000:g} ms; at most {MAX_STEPS:,} "
            f"steps are allowed ({MAX_STEPS * timestep:g} s at this timestep)")


def frame_times(start: float, end: float, fps: float) -> _np.ndarray:
    """start + i / fps for every i with a time <= end (with a hair of tolerance)."""
    count = int(_np.floor((end - start) * fps + 1e-6)) + 1
    return start + _np.arange(max(count, 0)) / fps


def check_frames(command: str, start: float, end: float, fps: float) -> str | None:
    """Why the frames start + i / fps <= end cannot be made (end before start, too many), or None."""
    if end < start:
        return f"{command}: --end ({end:g}) is before --start ({start:g})"
    if (end - start) * fps + 1 > MAX_FRAMES:
        return f"{command}: {(end - start) * fps + 1:,.0f} frames; at most {MAX_FRAMES:,} are allowed"
    return None


def load_frames(command: str, args):
    """(app, frame times, None) for a frames command's scene and range (args: scene, start,
    end, fps), or (None, None, why not) when the range takes more than MAX_STEPS."""
    from .app import App

    app = App().load(args.scene)
    refused = check_steps(command, "--end", args.end, app)
    if refused:
        return None, None, refused
    return app, frame_times(float(args.start or 0.0), args.end, args.fps), None
