"""``ecs-anim export SCENE -o OUT``: the animation written for other tools, the format chosen by
the output's suffix among the exporters plugins registered (EXPORTERS, ``app.register(EXPORTERS,
".glb", Exporter(...))``: glTF's ``.glb``/``.gltf`` by the glTF plugin, USD's ``.usd``/``.usda``/
``.usdc`` by the USD export plugin; docs/cli.md, export). The export plugin owns the command;
this module imports no format library (each exporter imports its own when it runs).

    ecs-anim export scene.yaml [--end 4] [--start 0] [--fps 30] -o scene.usdc
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

from dataclasses import dataclass as _dataclass
from typing import Callable as _Callable

from ecs_anim import App as _App, Plugin as _Plugin
from ecs_anim.arguments import positive as _positive, seconds as _seconds
from ecs_anim.registries import COMMANDS as _COMMANDS, Command as _Command, Registry as _Registry

EXIT_BAD_INPUT = 2
EXIT_MISSING_PACKAGE = 1


@_dataclass(slots=True)
class Exporter:
    """How ``ecs-anim export -o OUT`` writes an output of one suffix: an entry of EXPORTERS.

    export    : ``export(app, args) -> exit status``: the scene (loaded, at time 0) written to
                ``args.output`` over what ``args.start``, ``args.end``, ``args.fps`` ask (each
                exporter checks the range it needs, writes atomically and prints what it wrote,
                or a located message and 2)
    available : ``available() -> None`` or why it cannot run here (a missing package: the
                command then exits 1 before simulating anything); None: always available
    """

    export: _Callable
    available: _Callable[[], str | None] | None = None
    doc: str = ""


EXPORTERS = _Registry("exporters", Exporter, "an exporter of")
"""Lower-case output suffix (".glb") -> Exporter; a plugin registers one per suffix it writes."""


def export_command(args) -> int:
    """Entry of ``ecs-anim export`` (argparse Namespace: scene, output, start, end, fps): the
    output checked, the scene loaded (its plugins may add formats), then the exporter of the
    output's suffix runs (it checks the range it needs and prints what it wrote)."""
    from ecs_anim.files import output_problem

    problem = output_problem(args.output, args.scene, "the output")
    if problem:
        print(f"export: {problem}", file=_sys.stderr)
        return EXIT_BAD_INPUT
    app = _App().load(args.scene)
    exporters = app.registry(EXPORTERS)
    suffix = _Path(args.output).suffix.lower()
    if suffix not in exporters:
        print(f"export: cannot write {args.output!r}: unknown suffix {suffix or '(none)'!r}; "
              f"known formats are {', '.join(exporters) or 'none'}", file=_sys.stderr)
        return EXIT_BAD_INPUT
    exporter = exporters[suffix]
    missing = exporter.available() if exporter.available is not None else None
    if missing:
        print(f"export: {missing}", file=_sys.stderr)
        return EXIT_MISSING_PACKAGE
    return exporter.export(app, args)


def configure_export(p) -> None:
    p.add_argument("scene")
    p.add_argument("-o", "--output", required=True,
                   help="out.glb, out.gltf, scene.usdc or scene.usda (the suffix picks the format)")
    p.add_argument("--fps", type=_positive, default=None,
                   help="frames per second: USD's frame rate (default 24, the rate Blender's USD importer plays at); "
                        "glTF's frames, on which every channel is keyed (default 30)")
    p.add_argument("--start", type=_seconds, default=0.0, help="USD: first frame time (default 0)")
    p.add_argument("--end", type=_seconds, default=None,
                   help="last time exported, seconds (USD: required; glTF: default the scene's duration, else the last key)")


class ExportPlugin(_Plugin):
    """``ecs-anim export``: the formats are the exporters other plugins register (glTF, USD)."""

    name = "export"

    def build(self, app: _App) -> None:
        app.register(_COMMANDS, "export", _Command("write the scene for other tools: glTF 2.0 (.glb, .gltf) or USD "
                                                   "(.usdc, .usda)", configure_export,
                                                   "ecs_anim.systems.export.command:export_command"))
