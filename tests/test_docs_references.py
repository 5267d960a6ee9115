"""What README.md and docs/*.md name exists: every repository path, every ``ecs_anim`` module
and name (``ecs_anim.systems.render.headless.HeadlessRenderer``, ``module:Class``), and every
``ecs-anim`` command line in a code block parses with this installation's parser and names a
scene that is there. A rename that leaves a guide behind fails here."""

from __future__ import annotations

import contextlib
import importlib
import io
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
GUIDES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "examples" / "plugin_vortex" / "README.md"]
PLACEHOLDERS = ("NAME", "XDG_CONFIG_HOME", ".vscode/", "models/teapot.obj", "/shared/")
"""Paths the guides write as patterns or as the reader's own files, not the repository's."""

PATH = re.compile(r"(?<![\w/.:-])((?:[\w.-]+/)+[\w.-]+\.(?:py|yaml|md|json|glb|gltf|bvh|png|js|toml))\b")
MODULE = re.compile(r"\b(ecs_anim(?:\.\w+)+)(?::(\w+))?")
ENTRY_POINT_GROUPS = {"ecs_anim.plugins"}


def lines():
    for guide in GUIDES:
        for number, line in enumerate(guide.read_text(encoding="utf-8").splitlines(), 1):
            yield guide, number, line


def _where(guide, number):
    return f"{guide.relative_to(ROOT)}:{number}"


def test_every_path_the_guides_name_exists():
    missing = []
    for guide, number, line in lines():
        for path in PATH.findall(line):
            if any(p in path for p in PLACEHOLDERS):
                continue
            bases = (ROOT, guide.parent, ROOT / "examples" / "plugin_vortex")
            if not any((base / path).exists() for base in bases):
                missing.append(f"{_where(guide, number)}: {path}")
    assert not missing, "\n".join(missing)


def _resolve(dotted: str, attribute: str | None):
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for name in parts[i:] + ([attribute] if attribute else []):
            obj = getattr(obj, name)  # AttributeError: a stale name
        return obj
    raise ImportError(dotted)


def test_every_ecs_anim_module_and_name_the_guides_name_exists():
    missing = []
    for guide, number, line in lines():
        for dotted, attribute in MODULE.findall(line):
            if dotted in ENTRY_POINT_GROUPS:
                continue
            try:
                _resolve(dotted, attribute or None)
            except (ImportError, AttributeError) as exc:
                missing.append(f"{_where(guide, number)}: {dotted}{':' + attribute if attribute else ''} ({exc})")
    assert not missing, "\n".join(missing)


def _command_lines():
    for guide in GUIDES:
        block = False
        for number, line in enumerate(guide.read_text(encoding="utf-8").splitlines(), 1):
            if line.strip().startswith("```"):
                block = not block
                continue
            if not block:
                continue
            for part in line.split("&&"):
                part = part.split(" #")[0].strip()
                match = re.search(r"(?:^|\s)(?:\.venv/bin/)?ecs-anim\s+(.*)$", part)
                if match and not re.search(r"\[|\.\.\.|SCENE|\|", match.group(1)):  # a synopsis, not a command
                    yield guide, number, match.group(1)


def test_the_guides_have_command_lines_to_check():
    assert sum(1 for _ in _command_lines()) >= 10


def test_every_command_line_in_a_code_block_parses_and_its_scene_exists():
    from ecs_anim.cli import build_parser

    parser = build_parser()
    bad = []
    for guide, number, command in _command_lines():
        err = io.StringIO()
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                args = parser.parse_args(shlex.split(command))
        except SystemExit as exc:
            if exc.code:
                bad.append(f"{_where(guide, number)}: ecs-anim {command}: {err.getvalue().strip().splitlines()[-1]}")
            continue
        scene = getattr(args, "scene", None)
        if scene and not any(p in scene for p in PLACEHOLDERS) and not (ROOT / scene).exists() \
                and not (guide.parent / scene).exists():
            bad.append(f"{_where(guide, number)}: ecs-anim {command}: no scene {scene}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("stale", ["scenes/no_such_scene.yaml", "systems/particles/fused_kernel.py"])
def test_the_path_check_catches_a_stale_path(stale):
    assert PATH.findall(f"see `{stale}` for more") == [stale] and not (ROOT / stale).exists()


def test_ci_runs_the_readmes_test_command_exactly():
    """CI (.ci/run) runs the README's test command, character for character."""
    import re

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, re.S)
    command = next(b for b in blocks if "pytest" in b)
    assert "pytest -q" in command and "npm install" in command, command
    assert command in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
