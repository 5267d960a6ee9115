"""``ecs-anim export SCENE --end T -o OUT``: the animation written for other tools, the format
chosen by the output's suffix (``EXPORTERS``; USD today, room for glTF's ``.glb``).

    ecs-anim export scene.yaml --end 4 [--start 0] [--fps 30] -o scene.usdc
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

EXIT_BAD_INPUT = 2
EXIT_MISSING_PACKAGE = 1


def _usd():
    from . import usd_export

    try:
        import pxr  # noqa: F401
    except ImportError:
        return None, usd_export.MISSING
    return usd_export.export_usd, None


EXPORTERS = {".usd": _usd, ".usda": _usd, ".usdc": _usd}
"""Output suffix -> () -> (export(app, output, times, fps, progress=...), or None and why not)."""


def export_command(args) -> int:
    """Entry of ``ecs-anim export`` (argparse Namespace: scene, output, start, end, fps)."""
    from tqdm import tqdm

    from .frames import check_frames, load_frames
    from .offscreen import output_problem

    suffix = _Path(args.output).suffix.lower()
    start = float(args.start or 0.0)
    problem = None
    if suffix not in EXPORTERS:
        problem = f"export: cannot write {args.output!r}: known formats are {', '.join(EXPORTERS)}"
    elif output_problem(args.output, args.scene, "the output"):
        problem = "export: " + output_problem(args.output, args.scene, "the output")
    problem = problem or check_frames("export", start, args.end, args.fps)
    if problem:
        print(problem, file=_sys.stderr)
        return EXIT_BAD_INPUT
    exporter, missing = EXPORTERS[suffix]()
    if exporter is None:
        print(f"export: {missing}", file=_sys.stderr)
        return EXIT_MISSING_PACKAGE
    app, times, refused = load_frames("export", args)
    if refused:
        print(refused, file=_sys.stderr)
        return EXIT_BAD_INPUT
    bar = tqdm(total=len(times), desc="export", unit="frame", file=_sys.stderr)
    try:
        counts = exporter(app, args.output, times, args.fps, progress=lambda i: bar.update(1))
    except OSError as exc:
        print(f"export: cannot write {args.output!r}: {exc.strerror or exc}", file=_sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        bar.close()
    print(f"wrote {args.output}: {counts['frames']} frames at {args.fps:g} fps, {counts['xforms']} xforms, "
          f"{counts['meshes']} meshes, {counts['points']} particle pools")
    return 0
