"""Shared fixtures: temp scenes, the CLI as a subprocess, fresh apps."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "scenes").glob("*.yaml"))


@pytest.fixture
def write_scene(tmp_path):
    """write_scene(text, name="scene.yaml") -> Path of a dedented YAML file in tmp_path."""

    def write(text: str, name: str = "scene.yaml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
        return path

    return write


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run ``ecs-anim ARGS`` as a user would, capturing output."""
    return subprocess.run(
        [sys.executable, "-m", "ecs_anim.cli", *map(str, args)],
        capture_output=True, text=True, timeout=timeout, cwd=ROOT,
    )


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture(scope="module")
def ctx():
    """A headless EGL OpenGL context shared by a test module's GL tests (skipped without EGL)."""
    from ecs_anim.systems.render import gfx

    try:
        context = gfx.create_headless_context()
    except gfx.HeadlessError as exc:
        pytest.skip(str(exc))
    yield context
    context.release()
