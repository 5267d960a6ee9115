"""Every shipped scene loads, steps, restarts to the same state and inspects as the JSON of docs/cli.md."""

import json
import math

import numpy as np
import pytest

from ecs_anim import App, inspect
from conftest import SCENES


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_scene_loads_steps_and_restarts(path):
    from ecs_anim.components.transform import Transform
    from ecs_anim.systems.render.timeline import world_digest

    app = App().load(path)
    first = world_digest(app)  # every component's arrays and the generators' states, bit for bit
    app.advance_to(0.5)
    assert app.clock.time == pytest.approx(0.5)
    for name, entity in app.names.items():
        world = app.try_component(entity, Transform).world
        assert world.shape == (4, 4) and np.all(np.isfinite(world)), f"{path.name}: {name} world is not finite"
    app.restart()
    assert world_digest(app) == first, f"{path.name}: restart must return exactly to time 0"


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_scene_validates_through_cli(path, cli):
    result = cli("validate", path)
    assert result.returncode == 0, result.stderr


def test_inspect_json_contract(cli, tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text(
        "timestep_ms: 30\n"
        "entities:\n"
        "  - name: a\n"
        "    transform: {translation: [1, 0, 0]}\n"
        "    variation: {rotation: {times: [0, 1], points: [[0,0,0],[0,0,30],[0,0,60],[0,0,90]]}}\n"
    )
    result = cli("inspect", scene, "--time", "0.5", "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    # 0.5 is between the 16th and 17th steps of 30 ms: the keys are evaluated at 0.5 itself
    # (docs/architecture.md, time), where the nearest step would have been 0.51
    assert data["time"] == 0.5
    a = data["entities"]["a"]
    assert set(a) >= {"translation", "rotation", "scale", "world"}
    s = 0.5
    rz = 90 * (3 * s * (1 - s) ** 2 / 3 + 3 * s**2 * (1 - s) * 2 / 3 + s**3)  # Bernstein with 0, 30, 60, 90
    assert a["rotation"][2] == pytest.approx(rz)
    world = np.array(a["world"])  # row-major, column-vector convention: translation in the last column
    assert world[:3, 3] == pytest.approx([1, 0, 0])
    assert world[0, 1] == pytest.approx(-math.sin(math.radians(rz)))


def test_inspect_human_form_is_short(cli, tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text("entities:\n  - name: a\n")
    result = cli("inspect", scene, "--time", "1", "--profile")
    assert result.returncode == 0, result.stderr
    assert "time 1 s after 100 steps" in result.stdout
    assert "KeyframingSystem" in result.stdout and "mean ms" in result.stdout
