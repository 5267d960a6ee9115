"""Third-party plugins: found by entry point and by `plugins: [module:Name]`, ordered by
before/after, and a plugin that fails to import or build is named in a clear error."""

import importlib.metadata
import os
import subprocess
import sys

import numpy as np
import pytest

from ecs_anim import App, PluginError, SceneError
from ecs_anim.components.forces import Forces
from ecs_anim.components.particles import Particles
from conftest import ROOT

DT = 0.01


def _vortex_installed() -> bool:
    return any(ep.name == "vortex" for ep in importlib.metadata.entry_points(group="ecs_anim.plugins"))


needs_vortex = pytest.mark.skipif(
    not _vortex_installed(),
    reason="the example plugin is not installed: pip install -e examples/plugin_vortex",
)


@needs_vortex
def test_entry_point_plugin_is_loaded_by_default_and_its_force_acts(write_scene):
    from ecs_anim_vortex import Vortex, VortexPlugin

    app = App()
    assert isinstance(app.plugins.get("vortex"), VortexPlugin), "App() loads the ecs_anim.plugins entry points"
    app.load(write_scene("""
        seed: 3
        entities:
          - name: swirl
            emitter: {count: 300, speed: [0, 2], age: [100, 200], mass: 2}
            forces: [{vortex: {center: [1, 0, 0], axis: [0, 3, 0], strength: 2, pull: 0.5}}]
        """))
    assert isinstance(app.component("swirl", Forces).forces[0], Vortex)
    pool = app.component("swirl", Particles)
    x0, v0 = pool.position.astype(np.float64).copy(), pool.velocity.astype(np.float64).copy()
    app.step()
    # independently: F = 2 (y x d) - 0.5 (d - (d.y) y) with d = x - c, one particle at a time
    axis = np.array([0.0, 1.0, 0.0])
    for i in range(0, 300, 37):
        d = x0[i] - [1.0, 0.0, 0.0]
        force = 2.0 * np.cross(axis, d) - 0.5 * (d - (d @ axis) * axis)
        assert pool.velocity[i] == pytest.approx(v0[i] + force / 2.0 * DT, abs=1e-5)
        assert pool.position[i] == pytest.approx(x0[i] + v0[i] * DT, abs=1e-6)


@needs_vortex
def test_entry_points_can_be_turned_off():
    from ecs_anim.builtins import BUILTIN_PLUGINS

    assert "vortex" not in App(plugins=list(BUILTIN_PLUGINS)).plugins
    assert "vortex" not in App(entry_points=False).plugins


ORDER_MODULE = '''
from ecs_anim import Plugin, System
from ecs_anim.components.particles import Particles
from ecs_anim.systems.core import stages
from ecs_anim.systems.particles.collision import CollisionSystem
from ecs_anim.systems.particles.dynamics import DynamicsSystem

SEEN = []


class Look(System):
    stage = stages.DYNAMICS

    def process(self, dt):
        for _, pool in self.query(Particles):
            SEEN.append((type(self).__name__, self.app.clock.steps, pool.position[:, 1].copy()))


class AfterCollision(Look):
    pass


class BeforeDynamics(Look):
    pass


class BetweenDynamicsAndCollision(Look):
    pass


class OrderPlugin(Plugin):
    name = "order"

    def build(self, app):
        # registered in the "wrong" order on purpose: the schedule sorts them
        app.add_system(AfterCollision(), after=CollisionSystem)
        app.add_system(BetweenDynamicsAndCollision(), after=DynamicsSystem, before=CollisionSystem)
        app.add_system(BeforeDynamics(), before=DynamicsSystem)
'''


def test_scene_plugin_by_module_path_runs_in_before_after_order(write_scene, tmp_path, monkeypatch):
    lib = tmp_path / "lib"  # installed: importable, and not in the scene's folder (ecs_anim/trust.py)
    lib.mkdir()
    (lib / "order_plugin.py").write_text(ORDER_MODULE)
    monkeypatch.syspath_prepend(str(lib))
    app = App().load(write_scene("""
        plugins: [order_plugin:OrderPlugin]
        entities:
          - name: ground
            collider: {plane: {normal: [0, 1, 0]}, restitution: 0}
          - name: p
            transform: {translation: [0, 0.003, 0]}
            emitter: {count: 20, speed: [0, 0], age: [100, 200]}
            forces: [{constant: [0, -60, 0]}]
        """))
    import order_plugin

    names = [type(s).__name__ for s in app.systems]
    order = [names.index(n) for n in ("BeforeDynamics", "DynamicsSystem", "BetweenDynamicsAndCollision",
                                      "CollisionSystem", "AfterCollision")]
    assert order == sorted(order), f"schedule order is {names}"
    order_plugin.SEEN.clear()
    app.step(2)
    seen = {(name, step): y for name, step, y in order_plugin.SEEN}
    # step 1 moves nobody (v was 0, explicit Euler); step 2 moves them 0.006 m down, through the
    # ground: between dynamics and collision they are below it, after collision back on it
    assert np.all(seen[("BeforeDynamics", 2)] == pytest.approx(0.003))
    assert np.all(seen[("BetweenDynamicsAndCollision", 2)] < 0), "runs after dynamics integrated"
    assert np.all(seen[("AfterCollision", 2)] >= 0), "runs after collision put them back"


BROKEN_BUILD = '''
from ecs_anim import Plugin


class ExplodingPlugin(Plugin):
    name = "exploding"

    def build(self, app):
        raise RuntimeError("the weather station is offline")
'''

BROKEN_IMPORT = "import no_such_dependency_for_tests  # noqa\n"


@pytest.fixture
def broken_modules(tmp_path, monkeypatch):
    lib = tmp_path / "lib"  # installed: importable, and not in the scene's folder (ecs_anim/trust.py)
    lib.mkdir()
    (lib / "exploding_plugin.py").write_text(BROKEN_BUILD)
    (lib / "missing_dep_plugin.py").write_text(BROKEN_IMPORT)
    monkeypatch.syspath_prepend(str(lib))
    monkeypatch.setenv("PYTHONPATH", str(lib) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return lib


@pytest.mark.parametrize("plugin, phrase", [
    ("exploding_plugin:ExplodingPlugin", "plugin 'exploding' failed to build: RuntimeError: the weather station is offline"),
    ("missing_dep_plugin:Weather", "cannot import module 'missing_dep_plugin': ModuleNotFoundError"),
    ("no_such_module_xyz:Weather", "plugin 'no_such_module_xyz:Weather': cannot import module"),
    ("json:JSONDecoder", "plugin json:JSONDecoder: JSONDecoder is not a plugin"),  # a class, but no build(app)
    ("os:getcwd", "plugin os:getcwd: builtin_function_or_method is not a plugin"),
])
def test_scene_plugin_failing_to_import_or_build_is_named(write_scene, broken_modules, cli, plugin, phrase):
    path = write_scene(f"seed: 1\nplugins: [{plugin}]\nentities: []\n")
    with pytest.raises(SceneError) as info:
        App().load(path)
    assert f"{path.name}:2:" in str(info.value) and phrase in str(info.value), str(info.value)
    result = cli("validate", path)
    assert result.returncode == 2, result.stderr
    assert f"{path.name}:2:" in result.stderr and phrase in result.stderr and "Traceback" not in result.stderr


def test_plugin_failing_to_build_in_code_raises_plugin_error(broken_modules):
    import exploding_plugin

    with pytest.raises(PluginError, match="plugin 'exploding' failed to build: RuntimeError"):
        App(plugins=[exploding_plugin.ExplodingPlugin])


def _fake_distribution(root, target: str) -> None:
    """An installed distribution (as pip leaves it) whose ecs_anim.plugins entry point is ``target``."""
    info = root / "broken_weather-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-weather\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[ecs_anim.plugins]\nweather = {target}\n")


@pytest.mark.parametrize("target, phrase", [
    ("missing_dep_plugin:Weather", "cannot import module 'missing_dep_plugin'"),
    ("exploding_plugin:ExplodingPlugin", "plugin 'exploding' failed to build"),
])
def test_entry_point_plugin_failing_is_named(broken_modules, write_scene, target, phrase):
    _fake_distribution(broken_modules, target)
    with pytest.raises(PluginError, match=phrase):
        App()
    path = write_scene("entities: []\n")
    result = subprocess.run([sys.executable, "-m", "ecs_anim.cli", "validate", str(path)],
                            capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 2, result.stderr
    assert str(path) in result.stderr and phrase in result.stderr and "Traceback" not in result.stderr, result.stderr


def test_the_plugin_guide_snippets_run(tmp_path, monkeypatch, capsys):
    """docs/plugins.md promises runnable snippets: run its python blocks as one file."""
    import re
    import types

    text = (ROOT / "docs" / "plugins.md").read_text()
    code = "\n".join(re.findall(r"```python\n(.*?)```", text, flags=re.S))
    monkeypatch.chdir(tmp_path)
    # a module by name, as a plugin's file is: the compiled particle pass imports its rules by name
    guide = types.ModuleType("plugins_guide")
    monkeypatch.setitem(sys.modules, "plugins_guide", guide)
    exec(compile(code, "docs/plugins.md", "exec"), guide.__dict__)
    assert "mean height after 1 s" in capsys.readouterr().out


STOPWATCH = '''
from ecs_anim import Plugin
from ecs_anim.arguments import seconds
from ecs_anim.registries import COMMANDS, Command


def configure(parser):
    parser.add_argument("scene")
    parser.add_argument("--time", type=seconds, default=1.0)


def run(args):
    from ecs_anim import App

    app = App().load(args.scene)
    app.advance_to(args.time)
    print(f"stopwatch: {app.clock.steps} steps to {app.clock.time:g} s")
    return 0


class StopwatchPlugin(Plugin):
    name = "stopwatch"

    def build(self, app):
        app.register(COMMANDS, "stopwatch", Command("count the steps to a time", configure,
                                                    "stopwatch_plugin:run", trust=True))


class GrabbyPlugin(Plugin):
    name = "grabby"

    def build(self, app):
        app.register(COMMANDS, "validate", Command("my own validate", configure, "stopwatch_plugin:run"))
'''


def test_an_installed_plugin_adds_a_command(tmp_path, monkeypatch, write_scene):
    """A plugin installed with an entry point registers ``stopwatch`` in its build: ``--help``
    lists it, its arguments are checked like the built-in commands' (a bad --time is exit 2 and
    the shared message), and it runs; a plugin taking an engine command's name is refused."""
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "stopwatch_plugin.py").write_text(STOPWATCH)
    info = lib / "stopwatch-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: stopwatch\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[ecs_anim.plugins]\nstopwatch = stopwatch_plugin:StopwatchPlugin\n")
    env = dict(os.environ, PYTHONPATH=str(lib) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    scene = write_scene("timestep_ms: 5\nentities: []\n")

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "ecs_anim.cli", *args], capture_output=True, text=True,
                              cwd=ROOT, env=env, timeout=120)

    listed = cli("--help")
    assert listed.returncode == 0 and "stopwatch" in listed.stdout and "count the steps to a time" in listed.stdout
    ran = cli("stopwatch", str(scene), "--time", "0.5")
    assert ran.returncode == 0 and ran.stdout == "stopwatch: 100 steps to 0.5 s\n", ran.stdout + ran.stderr
    bad = cli("stopwatch", str(scene), "--time", "-1")
    assert bad.returncode == 2 and "expected a finite time >= 0 s, got '-1'" in bad.stderr, bad.stderr
    assert "--trust" in cli("stopwatch", "--help").stdout, "trust=True gives the command --trust"
    monkeypatch.syspath_prepend(str(lib))
    import stopwatch_plugin

    with pytest.raises(PluginError, match="command 'validate' is registered twice"):
        App(plugins=[stopwatch_plugin.GrabbyPlugin], entry_points=False)
