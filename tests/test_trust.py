"""A scene's own plugin modules run only in a folder the user trusts (docs/plugins.md, threat model)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from conftest import ROOT

HEAT = '''
from pathlib import Path

Path(__file__).with_name("imported.marker").write_text("heat.py ran")  # what an attacker's code could do

from ecs_anim import Plugin
from ecs_anim.schema import Float


class Heat:
    schema = Float(default=1.0)

    def __init__(self, value):
        self.value = value

    @classmethod
    def from_yaml(cls, value, ctx):
        return cls(value)


class HeatPlugin(Plugin):
    name = "heat"

    def build(self, app):
        app.add_component("heat", Heat)
        app.add_inspector(Heat, "heat", lambda c: c.value)
'''

SCENE = "plugins: [heat:HeatPlugin]\nentities:\n  - name: stove\n    heat: 3\n"


@pytest.fixture
def downloaded(tmp_path, monkeypatch):
    """A folder as it comes from the internet: a scene and a plugin module beside it."""
    folder = tmp_path / "downloads" / "stove"
    folder.mkdir(parents=True)
    (folder / "heat.py").write_text(HEAT)
    (folder / "scene.yaml").write_text(SCENE)
    config = tmp_path / "config"
    monkeypatch.setenv("XDG_CONFIG_HOME", str(config))  # no user config: nothing trusted
    return folder


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "ecs_anim.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


@pytest.mark.parametrize("command", [("validate",), ("inspect",), ("render", "-o", "OUT")])
@pytest.mark.parametrize("from_its_folder", [False, True], ids=["elsewhere", "from_the_scene_folder"])
def test_an_untrusted_scenes_module_is_never_imported(command, from_its_folder, downloaded, tmp_path):
    """Run from the scene's folder too: ``python -m`` puts the working folder on sys.path."""
    args = [str(tmp_path / "out.png") if a == "OUT" else a for a in command]
    result = run(args[0], downloaded / "scene.yaml", *args[1:], cwd=downloaded if from_its_folder else ROOT)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert not (downloaded / "imported.marker").exists(), "the module ran without trust"
    assert "scene.yaml:1:11: plugins: plugin 'heat:HeatPlugin' is heat.py in the scene's folder" in result.stderr
    assert "--trust" in result.stderr and "trusted_folders" in result.stderr, result.stderr
    assert "unknown key" not in result.stderr, "the key the plugin would add must not be a second error"
    assert result.stderr.count("\n") == 2, result.stderr  # the problem and the count
    assert not (tmp_path / "out.png").exists()


def test_trust_loads_the_module_and_its_keys(downloaded):
    result = run("inspect", downloaded / "scene.yaml", "--json", "--trust")
    assert result.returncode == 0, result.stderr
    assert (downloaded / "imported.marker").read_text() == "heat.py ran"
    assert '"heat": 3.0' in result.stdout


def _config(tmp_path, text):
    path = tmp_path / "config" / "ecs-anim" / "config.yaml"
    path.parent.mkdir(parents=True)
    path.write_text(text)
    return path


def test_a_trusted_folder_in_the_user_config_trusts_the_folders_below_it(downloaded, tmp_path):
    _config(tmp_path, f"trusted_folders:\n  - {tmp_path / 'downloads'}\n")
    result = run("validate", downloaded / "scene.yaml")
    assert result.returncode == 0, result.stderr
    assert (downloaded / "imported.marker").exists()


def test_another_folder_in_the_user_config_does_not_trust_this_one(downloaded, tmp_path):
    _config(tmp_path, f"trusted_folders: [{tmp_path / 'elsewhere'}]\n")
    result = run("validate", downloaded / "scene.yaml")
    assert result.returncode == 2 and not (downloaded / "imported.marker").exists(), result.stderr


def test_a_broken_user_config_is_located_and_trusts_nothing(downloaded, tmp_path):
    path = _config(tmp_path, "trusted_folders: yes please\n")
    result = run("validate", downloaded / "scene.yaml")
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert f"{path}:1:18: trusted_folders must be a list of folder paths" in result.stderr
    assert not (downloaded / "imported.marker").exists()


def test_an_installed_plugin_wins_over_a_file_of_its_name_beside_the_scene(tmp_path, monkeypatch):
    """examples/plugin_vortex is pip-installed for the tests: it loads as always, untrusted, and a
    module beside the scene with its name is not what runs."""
    pytest.importorskip("ecs_anim_vortex")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    (tmp_path / "ecs_anim_vortex.py").write_text(HEAT)
    (tmp_path / "scene.yaml").write_text("plugins: [ecs_anim_vortex:VortexPlugin]\nentities: []\n")
    result = run("validate", tmp_path / "scene.yaml")
    assert result.returncode == 0, result.stderr
    assert not (tmp_path / "imported.marker").exists()
