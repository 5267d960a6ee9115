"""Rewrites what the repository derives from the schemas, so the docs cannot drift from the code.

- ``schema/scene.schema.json``: the JSON Schema of the built-in plugins' scene format, which
  the shipped scenes name in their ``# yaml-language-server: $schema=...`` header;
- the key tables of ``docs/scene-format.md`` (between ``<!-- keys: NAME -->`` and
  ``<!-- end keys -->``), from the built-ins plus the vortex example plugin.

    python tools/generate_docs.py           # rewrite both
    python tools/generate_docs.py --check   # exit 1 naming what is out of date (tests run this)

Edit a key's ``doc=`` in its schema, never a generated table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ecs_anim import App
from ecs_anim.app import PluginError
from ecs_anim.builtins import BUILTIN_PLUGINS
from ecs_anim.doc_tables import rewrite
from ecs_anim.scene_schema import scene_schema, schema_text

ROOT = Path(__file__).resolve().parent.parent
SCHEMA_FILE = ROOT / "schema" / "scene.schema.json"
SCENE_FORMAT = ROOT / "docs" / "scene-format.md"
DOCUMENTED_EXAMPLES = ["ecs_anim_vortex:VortexPlugin"]
"""Example plugins whose keys docs/scene-format.md lists (pip install -e examples/plugin_vortex)."""


def builtin_app(*extra: str) -> App:
    """An App of the built-in plugins (and ``extra``), whatever else is installed."""
    return App(plugins=[*BUILTIN_PLUGINS, *extra], entry_points=False)


def expected() -> dict[Path, str]:
    """Each generated file and the text it should hold."""
    schema = schema_text(builtin_app())
    tables = rewrite(SCENE_FORMAT.read_text(encoding="utf-8"), scene_schema(builtin_app(*DOCUMENTED_EXAMPLES), links=False))
    return {SCHEMA_FILE: schema, SCENE_FORMAT: tables}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if a file is out of date")
    args = parser.parse_args(argv)
    try:
        files = expected()
    except PluginError as exc:  # the vortex example's keys are in the tables
        print(f"{exc}; install it with pip install -e examples/plugin_vortex", file=sys.stderr)
        return 2
    stale = []
    for path, text in files.items():
        current = path.read_text(encoding="utf-8") if path.exists() else None
        if current == text:
            continue
        stale.append(path.relative_to(ROOT))
        if not args.check:
            path.write_text(text, encoding="utf-8")
    if args.check and stale:
        print(f"out of date: {', '.join(map(str, stale))}; run python tools/generate_docs.py and commit the result",
              file=sys.stderr)
        return 1
    print("\n".join(f"wrote {path}" for path in stale) or "up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
