"""Blender, the users' own client, reads our exports as ecs-anim plays them.

Every shipped scene is exported to glTF (.glb, and .gltf for one) and USD (.usdc, and .usda for
one), each file is imported by Blender's own importers (bpy 5.0, in its own venv: tests/blender.py)
and evaluated by Blender's depsgraph at every exported frame; node matrices, bone heads and
(skinned) vertices must match ecs-anim's state at the frame's time to 1e-4 m. Frames at 30 fps
over 10 ms steps fall between steps, so this also checks that the export and the App evaluate
each frame at its true time. The default run covers the first 0.5 s of every scene (the knee
bends there); ``-m slow`` covers each scene's whole duration, fountain_100k included.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from ecs_anim import App
from ecs_anim.components.transform import Transform
from blender_harness import missing, read_with_blender
from blender_compare import differences, ecs_frames

ALL = sorted(p.stem for p in (ROOT / "scenes").glob("*.yaml"))
SCENES = [name for name in ALL if name != "fountain_100k"]  # by default: its 100k particles are fountain's kind
FPS = 30
TOLERANCE = 1e-4
KINDS = {".glb": "gltf", ".gltf": "gltf", ".usdc": "usd", ".usda": "usd"}
TEXT_FORMS = {"robot_arm": (".gltf", ".usda")}  # the text forms, once: the same writers as the binary ones


def _export_all(folder, end_of, names) -> dict:
    """{(scene, suffix): (path, frame numbers)} for every scene and format."""
    from ecs_anim.frames import frame_times
    from ecs_anim.systems.gltf.export import export_gltf
    from ecs_anim.systems.usd.export import export_usd

    out = {}
    for name in names:
        app = App().load(ROOT / "scenes" / f"{name}.yaml")
        end = end_of(app)
        times = frame_times(0.0, end, FPS)
        frames = list(range(len(times)))
        for suffix in (".glb", ".usdc", *TEXT_FORMS.get(name, ())):
            path = folder / f"{name}{suffix}"
            if KINDS[suffix] == "gltf":
                export_gltf(app, path, FPS, end)
            else:
                export_usd(app, path, times, FPS)
            out[name, suffix] = (path, frames, _dual_quaternion_meshes(app))
    return out


def _dual_quaternion_meshes(app) -> list[str]:
    """The entities skinned with ``method: dual_quaternion``: glTF and USD carry linear blend
    skinning only, so in Blender their armature modifier gets Preserve Volume, the same
    blend (docs/skinning.md)."""
    from ecs_anim.components.skin import Skin

    return [app.name_of[e] for e, skin in app.query(Skin) if skin.method == "dual_quaternion"]


def _compare(folder, end_of, names=SCENES) -> dict:
    """{(scene, suffix): differences} of every export against the App at the frames' times."""
    from ecs_anim.systems.usd.export import _entity_paths

    if missing():
        pytest.skip(missing())
    exported = _export_all(folder, end_of, names)
    read = read_with_blender([{"path": path, "fps": FPS, "frames": frames, "preserve_volume": dq}
                              for path, frames, dq in exported.values()])
    results, ours = {}, {}
    for ((name, suffix), (path, frames, _)), blender in zip(exported.items(), read):
        app = App().load(ROOT / "scenes" / f"{name}.yaml")
        if name not in ours:
            ours[name] = (ecs_frames(app, np.array(frames) / FPS), _entity_paths(app))
        state, paths = ours[name]
        results[name, suffix] = differences(state, blender, KINDS[suffix], paths)
    return results


@pytest.fixture(scope="module")
def half_second(tmp_path_factory):
    return _compare(tmp_path_factory.mktemp("blender"), lambda app: 0.5)


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    return _compare(tmp_path_factory.mktemp("blender_whole"), lambda app: app.clock.duration or 2.0, ALL)


def _check(results, name):
    for (scene, suffix), found in results.items():
        if scene != name:
            continue
        where = f"{name}{suffix} in Blender"
        assert not found["missing"], f"{where}: no object for {found['missing']}"
        assert found["compared"] > 0, where
        for kind in ("matrix", "head", "verts"):
            assert found[kind] < TOLERANCE, f"{where}: {kind} off by {found[kind]:.3g} at {found['worst'][kind]!r}"


@pytest.mark.parametrize("name", SCENES)
def test_blender_reads_each_export_as_ecs_anim_plays_it(half_second, name):
    _check(half_second, name)


@pytest.mark.slow
@pytest.mark.parametrize("name", ALL)
def test_blender_reads_each_whole_export_as_ecs_anim_plays_it(whole, name):
    _check(whole, name)


def test_the_comparison_sees_an_error_of_a_millimetre(half_second, tmp_path):
    """The check can fail: a scene moved 1 mm after its export is caught, in matrices and vertices."""
    import json

    from ecs_anim.systems.gltf.export import export_gltf

    scene = (ROOT / "scenes" / "robot_arm.yaml").read_text()
    moved = scene.replace("translation: [0, 0.15, 0]", "translation: [0, 0.151, 0]", 1)
    assert moved != scene
    (tmp_path / "moved.yaml").write_text(moved)
    app = App().load(ROOT / "scenes" / "robot_arm.yaml")
    export_gltf(app, tmp_path / "arm.glb", FPS, 0.2)
    blender = read_with_blender([{"path": tmp_path / "arm.glb", "fps": FPS, "frames": list(range(7))}])[0]
    found = differences(ecs_frames(App().load(tmp_path / "moved.yaml"), np.arange(7) / FPS), blender, "gltf")
    assert 0.9e-3 < found["matrix"] < 1.1e-3 and 0.9e-3 < found["verts"] < 1.1e-3, json.dumps(
        {k: found[k] for k in ("matrix", "verts")})


SHARED_BONE = """
timestep_ms: 10
entities:
  - name: rig
    transform: {translation: [0, 0.3, 0]}
    children:
      - name: upper
        transform: {translation: [0.2, 0.1, 0]}
        bone: {size: [0.1, 1, 0.1]}
        variation:
          rotation: {keys: [[0, [0, 0, 0]], [1, [20, 0, 40]]], interpolation: linear}
        children:
          - name: lower
            transform: {translation: [0, 1, 0]}
            bone: {size: [0.1, 1, 0.1]}
            variation:
              rotation: {keys: [[0, [0, 0, 0]], [1, [0, 0, 60]]], interpolation: linear}
      - name: sleeve
        transform: {translation: [0.2, 1.1, 0]}
        mesh: {primitive: box, size: [0.3, 2, 0.3], subdivide: 3}
        skin: {bones: [upper, lower], max_distance: 1}
      - name: cuff
        transform: {translation: [0.2, 1.8, 0.1], rotation: [0, 30, 0]}
        mesh: {primitive: box, size: [0.4, 0.4, 0.4], subdivide: 2}
        skin: {bones: [lower], max_distance: 1}
"""


def test_two_meshes_skinned_to_one_bone_from_different_places(write_scene, tmp_path):
    """Blender keeps one rest pose per bone: the export gives each bone one inverse bind matrix for
    both skins (each mesh written where it is at the bind), so Blender moves both as we do (with a
    bind per skin, where the cuff binds only the lower bone, the sleeve was 17.5 cm off). Our own
    glTF import agrees too."""
    from ecs_anim.components.skin import Skin
    from ecs_anim.systems.gltf.export import export_gltf

    scene = write_scene(SHARED_BONE)
    app = App().load(scene)
    out = tmp_path / "shared.glb"
    report = export_gltf(app, out, FPS, 1.0)
    assert report.skins == 2 and not report.skipped, report
    frames = list(range(0, 31, 3))
    blender = read_with_blender([{"path": out, "fps": FPS, "frames": frames}])[0]
    found = differences(ecs_frames(App().load(scene), np.array(frames) / FPS), blender, "gltf")
    assert not found["missing"] and found["compared"] >= 3, found
    assert found["verts"] < TOLERANCE and found["head"] < TOLERANCE, found
    (tmp_path / "back.yaml").write_text("entities:\n  - name: back\n    gltf: {file: shared.glb}\n")
    back, ours = App().load(tmp_path / "back.yaml"), App().load(scene)
    for t in (0.0, 0.5, 1.0):
        back.advance_to(t)
        ours.advance_to(t)
        for name in ("sleeve", "cuff"):
            w, v = ours.component(name, Transform).world, ours.component(name, Skin).positions
            wb, vb = back.component(f"back/{name}", Transform).world, back.component(f"back/{name}", Skin).positions
            np.testing.assert_allclose(vb @ wb[:3, :3].T + wb[:3, 3], v @ w[:3, :3].T + w[:3, 3], atol=1e-5)


def test_a_usd_export_plays_at_its_speed_in_a_blender_scene_as_it_comes(cli, tmp_path):
    """``export -o x.usdc`` without --fps writes 24 fps, the rate a Blender scene has unless
    set: imported into a factory scene, frame f is the state at f / 24 s (at 30 fps Blender
    played robot_arm at 0.8x, 0.44 m off)."""
    from ecs_anim.systems.usd.export import _entity_paths

    if missing():
        pytest.skip(missing())
    out = tmp_path / "arm.usdc"
    done = cli("export", str(ROOT / "scenes" / "robot_arm.yaml"), "--end", "2", "-o", str(out))
    status, stdout, stderr = done.returncode, done.stdout, done.stderr
    assert status == 0 and "at 24 fps" in stdout and "note:" not in stderr, stderr
    frames = list(range(0, 49, 4))
    blender = read_with_blender([{"path": out, "frames": frames}])[0]  # no fps given: Blender's own 24
    assert blender["meta"]["fps"] == 24
    app = App().load(ROOT / "scenes" / "robot_arm.yaml")
    found = differences(ecs_frames(app, np.array(frames) / 24), blender, "usd", _entity_paths(app))
    assert not found["missing"] and found["compared"] > 0, found
    assert found["matrix"] < TOLERANCE, found


def test_a_usd_export_at_another_rate_says_what_to_set_in_blender(cli, tmp_path):
    out = tmp_path / "arm.usda"
    done = cli("export", str(ROOT / "scenes" / "robot_arm.yaml"), "--end", "1", "--fps", "30", "-o", str(out))
    status, stdout, stderr = done.returncode, done.stdout, done.stderr
    if status == 1:
        pytest.skip(stderr.strip())  # no usd-core
    assert status == 0 and "at 30 fps" in stdout, stderr
    assert "note: Blender's USD importer plays time codes as frames at its scene's frame rate (24 fps unless set): " \
           "set Blender's Output Properties > Frame Rate to 30" in stderr
    assert "timeCodesPerSecond = 30" in out.read_text()
