"""``ecs-anim export SCENE -o OUT``: the animation written for other tools, the format chosen by
the output's suffix among the exporters plugins registered (``app.register_exporter``: glTF's
``.glb``/``.gltf`` by the glTF plugin, USD's ``.usd``/``.usda``/``.usdc`` by the USD export
plugin; docs/cli.md, export).

    ecs-anim export scene.yaml [--end 4] [--start 0] [--fps 30] -o scene.usdc
"""

from __future__ import annotations

import sys as _sys
from pathlib import Path as _Path

from .registries import EXPORTERS as _EXPORTERS

EXIT_BAD_INPUT = 2
EXIT_MISSING_PACKAGE = 1


def export_command(args) -> int:
    """Entry of ``ecs-anim export`` (argparse Namespace: scene, output, start, end, fps): the
    output checked, the scene loaded (its plugins may add formats), then the exporter of the
    output's suffix runs (it checks the range it needs and prints what it wrote)."""
    from .app import App
    from .files import output_problem

    problem = output_problem(args.output, args.scene, "the output")
    if problem:
        print(f"export: {problem}", file=_sys.stderr)
        return EXIT_BAD_INPUT
    app = App().load(args.scene)
    exporters = app.registry(_EXPORTERS)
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
