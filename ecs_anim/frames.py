"""The step and frame arithmetic the commands share (render, bake, inspect): limits that refuse
a run of hours at once, the times of a frame range and the video formats."""

from __future__ import annotations

import numpy as _np

MAX_STEPS = 1_000_000
"""Most fixed steps one command may simulate (10,000 s at 10 ms); a larger --time is refused at
once instead of running for hours (an empty scene takes about 30 us a step)."""

MAX_FRAMES = 1_000_000
"""Most frames one range may have (over 9 hours at 30 fps)."""

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".avi", ".webm", ".gif")
"""Outputs written through imageio-ffmpeg."""


def check_steps(command: str, option: str, t: float, timestep: float) -> str | None:
    """Why reaching time ``t`` from 0 is refused, or None when it is within MAX_STEPS."""
    steps = round(t / timestep)
    if steps <= MAX_STEPS:
        return None
    count = f"{steps:,}" if steps < 10**15 else f"{steps:.3g}"
    return (f"{command}: {option} {t:g} s takes {count} steps of {timestep * 1000:g} ms; at most {MAX_STEPS:,} "
            f"steps are allowed ({MAX_STEPS * timestep:g} s at this timestep)")


def frame_times(start: float, end: float, fps: float) -> _np.ndarray:
    """start + i / fps for every i with a time <= end (with a hair of tolerance)."""
    count = int(_np.floor((end - start) * fps + 1e-6)) + 1
    return start + _np.arange(max(count, 0)) / fps
