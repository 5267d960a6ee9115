"""What the repository derives from the schemas stays current: the key tables of
docs/scene-format.md, schema/scene.schema.json and the scenes' editor headers."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from conftest import ROOT, SCENES
from ecs_anim import App
from ecs_anim.builtins import BUILTIN_PLUGINS
from ecs_anim.doc_tables import rewrite, table
from ecs_anim.scene_schema import DOCS, SECTIONS, scene_schema
from ecs_anim.schema import Enum, Float, Int, List, Range, Record, Str, Vec

HEADER = "# yaml-language-server: $schema=../schema/scene.schema.json"
SCENE_FORMAT = ROOT / "docs" / "scene-format.md"


def test_generated_tables_and_schema_file_are_current():
    pytest.importorskip("ecs_anim_vortex", reason="the docs list the vortex example's keys (pip install -e examples/plugin_vortex)")
    result = subprocess.run([sys.executable, "tools/generate_docs.py", "--check"], capture_output=True, text=True,
                            cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stderr


def test_shipped_schema_is_the_builtins_schema():
    """Checked here too, without the vortex example: the file the scenes' headers name."""
    shipped = json.loads((ROOT / "schema" / "scene.schema.json").read_text())
    assert shipped == scene_schema(App(plugins=list(BUILTIN_PLUGINS), entry_points=False)), \
        "schema/scene.schema.json is out of date: run python tools/generate_docs.py"


def test_a_new_key_changes_the_tables():
    """A plugin's new key shows in the table it belongs to: the committed docs no longer match."""
    committed = SCENE_FORMAT.read_text()
    app = App(plugins=list(BUILTIN_PLUGINS), entry_points=False)
    from ecs_anim.components.forces import FORCES, ForceKind

    app.register(FORCES, "lift", ForceKind(Float(default=1.0, min=0.0, doc="newtons upwards"), lambda value, ctx: None))
    rewritten = rewrite(committed, scene_schema(app, links=False))
    assert "| `lift` | number >= 0 | `1` | newtons upwards |" in rewritten
    assert rewritten != committed


def test_every_builtin_key_has_a_description():
    """No key is left for the editor and the tables without a meaning."""
    schema = scene_schema(App(plugins=list(BUILTIN_PLUGINS), entry_points=False), links=False)
    missing = []

    def walk(fragment: dict, path: str) -> None:
        for key, value in fragment.get("properties", {}).items():
            if not value.get("description"):
                missing.append(path + key)
            walk(value, f"{path}{key}.")
        for choice in (fragment.get("items"), *fragment.get("anyOf", ())):
            if isinstance(choice, dict):
                walk(choice, path)

    walk(schema, "")
    walk(schema["$defs"]["entity"], "entity: ")
    assert missing == [], f"keys without a doc=: {missing}"


def test_table_of_a_plugin_key():
    """Types, bounds, defaults and nested keys, worked out by hand."""
    app = App(plugins=list(BUILTIN_PLUGINS), entry_points=False)
    app.add_component("glow", schema=Record({
        "count": Int(default=10_000, min=1, max=20_000, doc="lamps"),
        "radius": Float(default=0.5, positive=True, max=100.0, doc="metres"),
        "tint": Vec(3, default=(1, 0.5, 0), min=0.0, doc="linear RGB"),
        "axis": Vec(3, default=(0, 1, 0), nonzero=True, doc="a | direction"),
        "span": Range(default=(0, 2), min=0.0, doc="seconds"),
        "mode": Enum(("soft", "hard", "off"), default="soft", doc="falloff"),
        "names": List(Str(), default=None, min_items=1, doc="entities"),
        "halo": Record({"size": Float(doc="metres")}, default=None, doc="an outer ring"),
    }), build=lambda value, ctx: None)
    assert table(scene_schema(app, links=False), "glow") == (
        "| key | type | default | meaning |\n"
        "|---|---|---|---|\n"
        "| `count` | whole number, 1 to 20 000 | `10 000` | lamps |\n"
        "| `radius` | number > 0, <= 100 | `0.5` | metres |\n"
        "| `tint` | 3 numbers >= 0 | `[1, 0.5, 0]` | linear RGB |\n"
        "| `axis` | 3 numbers, not all 0 | `[0, 1, 0]` | a \\| direction |\n"
        "| `span` | 2 numbers >= 0 | `[0, 2]` | seconds; min <= max |\n"
        "| `mode` | `soft`, `hard` or `off` | `soft` | falloff |\n"
        "| `names` | list of strings (at least 1) | none | entities |\n"
        "| `halo` | mapping | none | an outer ring |\n"
        "| `halo.size` | number | required | metres |\n"
    )


def _anchors(markdown: str) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation but - and _ dropped, spaces to -."""
    headings = re.findall(r"^#{1,6} (.+)$", markdown, re.M)
    return {re.sub(r"[^\w\- ]", "", h.lower()).replace(" ", "-") for h in headings}


def test_every_docs_link_lands_on_a_heading():
    markdown = SCENE_FORMAT.read_text()
    anchors = _anchors(markdown)
    assert set(SECTIONS.values()) <= anchors, f"missing sections: {set(SECTIONS.values()) - anchors}"
    in_page = set(re.findall(r"\]\(#([\w-]+)\)", markdown))
    assert in_page <= anchors, f"links to no heading: {in_page - anchors}"
    readme = (ROOT / "README.md").read_text()
    for anchor in re.findall(rf"\]\({DOCS}#([\w-]+)\)", readme):
        assert anchor in anchors


def test_every_builtin_key_has_a_section():
    app = App(plugins=list(BUILTIN_PLUGINS), entry_points=False)
    keys = {*app.components, *app.settings_schema}
    assert keys <= set(SECTIONS), f"built-in keys without a docs section: {keys - set(SECTIONS)}"


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_scene_names_the_shipped_schema(path):
    first = path.read_text().split("\n", 1)[0]
    assert first == HEADER, f"{path.name}: the first line should be {HEADER!r} (editor completion)"
    target = (path.parent / first.split("$schema=", 1)[1]).resolve()
    assert target == (ROOT / "schema" / "scene.schema.json").resolve() and target.is_file()
