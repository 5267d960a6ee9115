"""Assets made in Blender play in ecs-anim as Blender plays them.

A bpy script (tests/blender_scripts/make_character.py) builds what a Blender user makes: an
armature, a tube skinned to it with automatic weights, two actions and a second mesh with a keyed
shape key; Blender's own glTF exporter writes it and Blender's own depsgraph evaluates each action
at every frame. Through ``gltf:`` each action must play within 1e-4 m of that evaluation (bone
heads and skinned vertices), and the file with shape keys is refused with the place in the scene
and what to do (ecs-anim does not play morph targets).
"""

from __future__ import annotations

import numpy as np
import pytest

from blender_compare import _vertex_distance
from blender_harness import SCRIPTS, Y_UP, missing, run_bpy
from conftest import run_cli
from ecs_anim import App
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import Transform

FRAMES = list(range(1, 32))  # Blender's frames 1..31 at 30 fps: glTF times f / 30 (the exporter's)
FPS = 30


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    if missing():
        pytest.skip(missing())
    folder = tmp_path_factory.mktemp("made_in_blender")
    return folder, run_bpy(SCRIPTS / "make_character.py", {"folder": str(folder), "frames": FRAMES}, suffix=".npz")


@pytest.mark.parametrize("action", ["Bend", "Twist"])
def test_an_action_made_in_blender_plays_as_blender_plays_it(made, action):
    folder, blender = made
    assert blender["meta"]["actions"] == ["Bend", "Twist"]
    (folder / f"{action}.yaml").write_text(f"timestep_ms: 10\nentities:\n  - name: hero\n"
                                           f"    gltf: {{file: character.glb, animation: {action}}}\n")
    app = App().load(folder / f"{action}.yaml")
    worst_head = worst_verts = 0.0
    moved = 0.0
    for i, frame in enumerate(FRAMES):
        app.advance_to(frame / FPS)  # 1/30 s is between two 10 ms steps: played at the frame's own time
        for bone in ("Base", "Mid", "Tip"):
            head = app.component(f"hero/{bone}", Transform).world[:3, 3]
            theirs = Y_UP[:3, :3].T @ blender[f"{action}/head/{bone}"][i]
            worst_head = max(worst_head, float(np.linalg.norm(head - theirs)))
        world = app.component("hero/Tube", Transform).world
        ours = app.component("hero/Tube", Skin).positions @ world[:3, :3].T + world[:3, 3]
        theirs = blender[f"{action}/verts"][i] @ Y_UP[:3, :3]
        worst_verts = max(worst_verts, _vertex_distance(ours[None], theirs[None]))
        moved = max(moved, float(np.abs(theirs - blender[f"{action}/verts"][0] @ Y_UP[:3, :3]).max()))
    assert moved > 0.3, f"{action} should move the tube (it moved {moved:.3f} m)"
    assert worst_head < 1e-4, f"{action}: bone heads off by {worst_head:.3g} m"
    assert worst_verts < 1e-4, f"{action}: skinned vertices off by {worst_verts:.3g} m"


def test_shape_keys_made_in_blender_are_refused_with_the_place_and_the_fix(made):
    folder, _ = made
    scene = folder / "shapes.yaml"
    scene.write_text("timestep_ms: 10\nentities:\n  - name: hero\n    gltf: {file: with_shape_keys.glb}\n")
    for command in ("validate", "inspect"):
        done = run_cli(command, str(scene))
        assert done.returncode == 2, (command, done.stdout, done.stderr)
        assert f"{scene}:4:11:" in done.stderr and "morph targets" in done.stderr, done.stderr
        assert "shape keys" in done.stderr and "Traceback" not in done.stderr, done.stderr
