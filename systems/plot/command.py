"""``ecs-anim plot``: a picture of entities' curves over time, like a graph editor's.

One panel per (entity, channel): a line per component (x red, y green, z blue, w purple), the
keys as dots, each Bezier segment's handles as short segments from its keys, and the value at
``--time`` marked. Drawn with matplotlib (the ``plot`` extra) without a screen.
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

import numpy as _np

CHANNELS = ("translation", "rotation", "orientation", "scale")
"""The curves an entity may have, in the order they are drawn."""

UNITS = {"translation": "m", "rotation": "degrees", "orientation": "quaternion", "scale": "factor"}
COMPONENT_COLORS = ((0.85, 0.1, 0.1), (0.1, 0.6, 0.1), (0.1, 0.25, 0.9), (0.6, 0.2, 0.75))
"""RGB of the x, y, z lines (the axis colours of Blender and three.js) and of w (purple)."""

EXIT_MISSING_PACKAGE = 1
"""Exit status without matplotlib: a missing optional package (docs/cli.md, exit status)."""

FORMATS = (".png", ".svg", ".pdf")
SAMPLES = 801  #: points per line


def time_range(curves, duration: float | None, marked: float | None) -> tuple[float, float]:
    """(start, end) seconds shown: every curve's keys, the scene's duration and the marked
    time, with a margin of a tenth each side so extrapolation shows."""
    start = min(min(float(c.times[0]) for c in curves), 0.0)
    end = max([float(c.times[-1]) for c in curves] + [duration or 0.0, marked or 0.0])
    margin = 0.1 * (end - start)
    return start - margin, end + margin


def _keys_and_handles(curve):
    """Key times (K+1,), key values (K+1, D), and per drawn handle (time, value) pairs of the
    key and its handle end, for the Bezier segments that are not straight lines or steps."""
    bezier = getattr(curve, "curve", curve)  # an orientation's component curve
    times, points = bezier.times, bezier.points.reshape(-1, 4, bezier.points.shape[1])
    values = getattr(curve, "keys", _np.vstack([points[:, 0], bezier.last[None]]))
    p0, p1, p2, p3 = points[:, 0], points[:, 1], points[:, 2], points[:, 3]
    straight = _np.all(_np.isclose(p1, p0 + (p3 - p0) / 3) & _np.isclose(p2, p0 + 2 * (p3 - p0) / 3), axis=1)
    shown = ~straight & ~getattr(curve, "slerped", _np.zeros(len(points), dtype=bool))
    third = _np.diff(times) / 3
    handles = []
    for k in _np.flatnonzero(shown).tolist():  # drawn once: a handful of segments
        handles.append(((times[k], times[k] + third[k]), (p0[k], p1[k])))
        handles.append(((times[k + 1] - third[k], times[k + 1]), (p2[k], p3[k])))
    return times, values, handles


def draw(figure, panels, span: tuple[float, float], marked: float | None) -> None:
    """Draw ``panels`` ((entity name, channel, curve) each) on ``figure``, one axes per panel."""
    t = _np.linspace(span[0], span[1], SAMPLES)
    axes = figure.subplots(len(panels), 1, squeeze=False)[:, 0]
    for ax, (name, channel, curve) in zip(axes, panels):
        values = curve.evaluate(t)
        key_times, key_values, handles = _keys_and_handles(curve)
        labels = "xyzw"
        for d in range(values.shape[1]):
            color = COMPONENT_COLORS[d]
            ax.plot(t, values[:, d], color=color, linewidth=1.6, label=labels[d])
            ax.plot(key_times, key_values[:, d], "o", color=color, markersize=4.5)
            for times, ends in handles:
                ax.plot(times, [ends[0][d], ends[1][d]], color=color, linewidth=0.8, alpha=0.7)
        if marked is not None:
            ax.axvline(marked, color="0.2", linewidth=0.8, linestyle="--")
            now = curve.evaluate(marked)
            for d in range(values.shape[1]):
                ax.plot([marked], [now[d]], "D", color=COMPONENT_COLORS[d], markersize=6, markeredgecolor="k")
        ax.set_title(f"{name}: {channel} ({UNITS[channel]}, extrapolate {curve.extrapolate})", fontsize=10)
        ax.set_xlim(*span)
        ax.grid(True, color="0.9")
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8, frameon=False)
    axes[-1].set_xlabel("time (s)")


def _panels(app, entities: list[str], channels: list[str] | None) -> tuple[list, str | None]:
    """(panels, None) or ([], why) for the named entities and channels."""
    from ecs_anim.schema import did_you_mean
    from ecs_anim.systems.plot.curves import CURVES

    def curves_of(entity) -> dict:
        """channel -> curve of the entity, from every component with registered curves."""
        found = {}
        for component, entry in app.registry(CURVES).items():
            value = app.try_component(entity, component)
            if value is not None:
                found.update(entry.curves(value))
        return found

    panels = []
    for name in entities:
        if name not in app.names:
            return [], f"no entity {name!r} in {app.scene.path}{did_you_mean(name, app.names)}"
        curves = curves_of(app.names[name])
        if not curves:
            animated = [n for n, e in app.names.items() if curves_of(e)]
            return [], (f"entity {name!r} has no curves (no variation:); entities with curves: "
                        f"{', '.join(animated) or 'none'}")
        wanted = [c for c in CHANNELS if c in curves and (not channels or c in channels)]
        if not wanted:
            return [], f"entity {name!r} has no {' or '.join(channels)} curve; it has {', '.join(curves)}"
        panels += [(name, channel, curves[channel]) for channel in wanted]
    return panels, None


def plot_command(args) -> int:
    """Load the scene, draw the curves, write the image atomically (a temporary file renamed)."""
    from ecs_anim.app import App
    from ecs_anim.files import write_atomically
    from ecs_anim.files import output_problem

    output = _Path(args.output)
    problem = output_problem(args.output, args.scene, "the output")
    if problem is None and output.suffix.lower() not in FORMATS:
        problem = f"the output {args.output!r} must end in {', '.join(FORMATS)}"
    if problem is not None:
        print(f"plot: {problem}", file=_sys.stderr)
        return 2
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        print("plot: drawing curves needs matplotlib, which is not installed; install it with: "
              "pip install 'ecs-anim[plot]'", file=_sys.stderr)
        return EXIT_MISSING_PACKAGE
    app = App().load(args.scene)
    panels, why = _panels(app, args.entity, args.channel)
    if why is not None:
        print(f"plot: {why}", file=_sys.stderr)
        return 2
    figure = Figure(figsize=(9.6, 0.6 + 2.4 * len(panels)), dpi=100, layout="constrained")
    FigureCanvasAgg(figure)
    draw(figure, panels, time_range([c for _, _, c in panels], app.clock.duration, args.time), args.time)
    write_atomically(output, lambda temporary: figure.savefig(temporary, format=output.suffix[1:].lower()))
    print(f"wrote {args.output} ({len(panels)} curve{'s' if len(panels) != 1 else ''})")
    return 0
