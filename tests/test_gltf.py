"""glTF import: files the tests write, played by the project and by an independent evaluator
(tests/gltf_reference.py, from the specification with scipy rotations) that must agree."""

from __future__ import annotations

import io
import json
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ecs_anim import App, SceneError
from ecs_anim.components.gltf import GltfModel
from ecs_anim.components.mesh import Mesh
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import Transform
from gltf_reference import FLOAT, UINT8, UINT16, Builder, Evaluator

TIMES = [0.0, 0.13, 0.5, 0.77, 1.0, 1.2, 1.5, 2.4]  # keys, between keys, after the last


def quat(axis, degrees):
    return Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis, float) / np.linalg.norm(axis)).as_quat()


def rigged_strip(path, *, second_set=True):
    """An armature (a matrix node) with three chained joints, a mesh node offset from it (which a
    skin ignores), a 2 x 9 vertex strip skinned to the joints with JOINTS_0/1 and inverse binds,
    and one animation using all three samplers, rotations across more than 180 degrees included."""
    b = Builder()
    ys = np.linspace(0.0, 2.0, 9)
    positions = np.array([[x, y, 0.0] for y in ys for x in (-0.1, 0.1)], np.float32)
    normals = np.tile([0.0, 0.0, 1.0], (len(positions), 1)).astype(np.float32)
    strip = [[2 * r, 2 * r + 1, 2 * r + 3, 2 * r, 2 * r + 3, 2 * r + 2] for r in range(8)]
    # joint 0 at y 0, 1 at y 0.8, 2 at y 1.6 (mesh space); weights blend by height
    centres = np.array([0.0, 0.8, 1.6])
    raw = np.maximum(1.0 - np.abs(positions[:, 1:2] - centres) / 0.8, 0.0) + 1e-3
    weights = raw / raw.sum(axis=1, keepdims=True)
    joints0 = np.tile([0, 1, 2, 0], (len(positions), 1))
    w0 = np.concatenate([weights, np.zeros((len(positions), 1))], 1)
    attributes = {"POSITION": b.accessor(positions, "VEC3"), "NORMAL": b.accessor(normals, "VEC3")}
    if second_set:  # move a tenth of joint 2's weight to a fourth influence in the second set
        w1 = np.zeros((len(positions), 4))
        w1[:, 0] = 0.1 * w0[:, 2]
        w0[:, 2] *= 0.9
        attributes["JOINTS_1"] = b.accessor(np.tile([2, 0, 0, 0], (len(positions), 1)), "VEC4", UINT16)
        attributes["WEIGHTS_1"] = b.accessor(w1, "VEC4")
    attributes["JOINTS_0"] = b.accessor(joints0, "VEC4", UINT8)
    attributes["WEIGHTS_0"] = b.accessor(w0, "VEC4")
    mesh = b.add("meshes", {"primitives": [{"attributes": attributes,
                                            "indices": b.accessor(np.array(strip).reshape(-1), "SCALAR", UINT16)}]})
    armature_matrix = np.eye(4)
    armature_matrix[:3, :3] = Rotation.from_euler("y", 30, degrees=True).as_matrix() * 1.5
    armature_matrix[:3, 3] = [0.5, 0.0, -0.2]
    hip = b.node(name="Hip", translation=[0.0, 0.0, 0.0])
    knee = b.node(name="Knee", translation=[0.0, 0.8, 0.0])
    foot = b.node(name="Foot", translation=[0.0, 0.8, 0.0], rotation=quat([1, 0, 0], 10).tolist())
    b.doc["nodes"][hip]["children"] = [knee]
    b.doc["nodes"][knee]["children"] = [foot]
    body = b.node(name="Body", mesh=mesh, skin=0, translation=[3.0, 1.0, 0.0])  # ignored by skinning
    armature = b.node(root=True, name="Armature", matrix=armature_matrix.T.reshape(-1).tolist(),
                      children=[hip, body])
    # bind: the joints' rest frames in mesh space are translations to their centres
    ibm = np.array([np.linalg.inv(np.eye(4) + np.pad(np.array([[0, c, 0]]).T, ((0, 1), (3, 0)))) for c in centres])
    b.add("skins", {"joints": [hip, knee, foot], "skeleton": hip,
                    "inverseBindMatrices": b.accessor(ibm.transpose(0, 2, 1).reshape(-1), "MAT4")})
    keys = np.array([0.0, 0.5, 1.0, 2.0], np.float32)
    t_in = b.accessor(keys, "SCALAR")
    lin_t = b.accessor(np.array([[0, 0, 0], [0.3, 0.1, 0], [0.3, 0.4, -0.2], [0, 0, 0]]), "VEC3")
    lin_r = b.accessor(np.array([quat([0, 0, 1], 0), quat([0, 0, 1], 40), quat([0, 0, 1], 170),
                                 -quat([0, 0, 1], 250)]), "VEC4")  # the last key's sign flipped: shortest way
    cubic = []
    for k, angle in enumerate([0, 60, -30, 90]):
        q = quat([1, 0.5, 0], angle)
        cubic += [0.4 * np.array([0.1, -0.2, 0.3, 0.05]) * (k + 1), q, -0.3 * np.array([0.2, 0.1, -0.1, 0.0])]
    cub_r = b.accessor(np.array(cubic), "VEC4")
    step_s = b.accessor(np.array([[1, 1, 1], [1.2, 0.8, 1], [0.9, 1.1, 1.3], [1, 1, 1]]), "VEC3")
    cubic_t = b.accessor(np.array([[0, 0, 0], [0, 0.8, 0], [1, 0, 0],  # in, value, out per key
                                   [0.5, 0, 0], [0.2, 0.9, 0], [0, 0.5, 0],
                                   [0, 0, 1], [0, 0.7, 0.1], [-1, 0, 0],
                                   [0, 0, 0], [0, 0.8, 0], [0, 0, 0]]), "VEC3")
    b.add("animations", {"name": "Bend", "samplers": [
        {"input": t_in, "output": lin_t, "interpolation": "LINEAR"},
        {"input": t_in, "output": lin_r},
        {"input": t_in, "output": cub_r, "interpolation": "CUBICSPLINE"},
        {"input": t_in, "output": step_s, "interpolation": "STEP"},
        {"input": t_in, "output": cubic_t, "interpolation": "CUBICSPLINE"},
    ], "channels": [
        {"sampler": 0, "target": {"node": hip, "path": "translation"}},
        {"sampler": 1, "target": {"node": hip, "path": "rotation"}},
        {"sampler": 2, "target": {"node": knee, "path": "rotation"}},
        {"sampler": 3, "target": {"node": foot, "path": "scale"}},
        {"sampler": 4, "target": {"node": knee, "path": "translation"}},
    ]})
    b.add("animations", {"name": "Still", "samplers": [{"input": t_in, "output": step_s, "interpolation": "STEP"}],
                         "channels": [{"sampler": 0, "target": {"node": knee, "path": "scale"}}]})
    return b.save(path)


def scene(tmp_path, gltf="strip.gltf", extra="", entity_transform="{translation: [0, 0, 0]}"):
    (tmp_path / "scene.yaml").write_text(
        f"entities:\n  - name: hero\n    transform: {entity_transform}\n    gltf: {{file: {gltf}{extra}}}\n")
    return tmp_path / "scene.yaml"


@pytest.mark.parametrize("suffix", [".gltf", ".glb"])
def test_world_matrices_and_skinned_vertices_match_the_evaluator(tmp_path, suffix):
    path = rigged_strip(tmp_path / f"strip{suffix}")
    ref = Evaluator(path)
    app = App().load(scene(tmp_path, path.name))
    model = app.component("hero", GltfModel)
    assert model.node_names == ["hero/Hip", "hero/Knee", "hero/Foot", "hero/Body", "hero/Armature"]
    assert model.animation == "Bend" and model.duration == 2.0
    for t in TIMES:
        app.advance_to(t)
        for i, name in enumerate(model.node_names):
            np.testing.assert_allclose(app.component(name, Transform).world, ref.world(i, t), atol=1e-5,
                                       err_msg=f"{name} at t = {t}")
        body = app.component("hero/Body", Transform).world
        skin = app.component("hero/Body", Skin)
        ours = skin.positions @ body[:3, :3].T + body[:3, 3]
        np.testing.assert_allclose(ours, ref.skinned(3, t), atol=1e-5, err_msg=f"skinned strip at t = {t}")


def test_an_animation_is_chosen_by_name_or_index_or_none(tmp_path):
    path = rigged_strip(tmp_path / "strip.glb")
    ref = Evaluator(path)
    for choice, index in (("Still", 1), ("1", 1), ("0", 0), ("null", None)):
        app = App().load(scene(tmp_path, path.name, f", animation: {choice}"))
        app.advance_to(0.7)
        for i, name in enumerate(app.component("hero", GltfModel).node_names):
            np.testing.assert_allclose(app.component(name, Transform).world, ref.world(i, 0.7, index), atol=1e-5,
                                       err_msg=f"animation: {choice}, {name}")


def test_scale_and_the_entity_transform_apply_to_the_whole_model(tmp_path):
    path = rigged_strip(tmp_path / "strip.glb")
    ref = Evaluator(path)
    app = App().load(scene(tmp_path, path.name, ", scale: 0.5", "{translation: [1, 2, 3], rotation: [0, 90, 0]}"))
    outer = np.eye(4)
    outer[:3, :3] = Rotation.from_euler("y", 90, degrees=True).as_matrix()
    outer[:3, 3] = [1, 2, 3]
    outer = outer @ np.diag([0.5, 0.5, 0.5, 1.0])
    app.advance_to(0.6)
    body = app.component("hero/Body", Transform).world
    ours = app.component("hero/Body", Skin).positions @ body[:3, :3].T + body[:3, 3]
    expected = ref.skinned(3, 0.6) @ outer[:3, :3].T + outer[:3, 3]
    np.testing.assert_allclose(ours, expected, atol=1e-5)


def test_a_textured_material_becomes_vertex_colours(tmp_path):
    """Base colour factor x texture (sRGB decoded to linear) x COLOR_0, at each vertex's UV."""
    from PIL import Image

    b = Builder()
    image = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [128, 128, 128]]], np.uint8)
    png = io.BytesIO()
    Image.fromarray(image).save(png, format="PNG")
    png = png.getvalue()
    b.blob += png
    b.doc["bufferViews"].append({"buffer": 0, "byteOffset": 0, "byteLength": len(png)})
    b.add("images", {"bufferView": 0, "mimeType": "image/png"})
    b.add("textures", {"source": 0})
    b.add("materials", {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 1.0, 1.0, 1.0],
                                                 "baseColorTexture": {"index": 0}}})
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    uvs = np.array([[0.25, 0.25], [0.75, 0.25], [0.75, 0.75], [0.25, 0.75]], np.float32)  # the four texel centres
    colour0 = np.array([[1, 1, 1], [1, 1, 1], [1, 1, 1], [0.5, 0.5, 0.5]], np.float32)
    mesh = b.add("meshes", {"primitives": [{"attributes": {
        "POSITION": b.accessor(positions, "VEC3"), "TEXCOORD_0": b.accessor(uvs, "VEC2"),
        "COLOR_0": b.accessor(colour0, "VEC3")}, "indices": b.accessor([0, 1, 2, 0, 2, 3], "SCALAR", UINT16),
        "material": 0}]})
    b.node(root=True, name="card", mesh=mesh)
    path = b.save(tmp_path / "card.glb")
    app = App().load(scene(tmp_path, path.name))
    got = app.component("hero/card", Mesh)
    grey = ((128 / 255 + 0.055) / 1.055) ** 2.4
    # no NORMAL in the file: flat normals, so one vertex per corner of the triangles 0 1 2, 0 2 3
    corners = [0, 1, 2, 0, 2, 3]
    # texel (row, column) at (v, u): row 0 is the image's top; factor 0.5 on red; COLOR_0 halves vertex 3
    expected = np.array([[0.5, 0, 0], [0, 1, 0], [0.5 * grey, grey, grey], [0, 0, 0.5]])
    np.testing.assert_allclose(got.colors, expected[corners], atol=1e-6)
    np.testing.assert_allclose(got.uvs, uvs[corners])
    np.testing.assert_allclose(got.vertices, positions[corners])
    np.testing.assert_allclose(got.normals, np.tile([0, 0, 1.0], (6, 1)), atol=1e-6)


def test_the_files_normals_are_kept(tmp_path):
    b = Builder()
    normals = Rotation.random(3, random_state=4).apply([0, 0, 1]).astype(np.float32)
    mesh = b.add("meshes", {"primitives": [{"attributes": {
        "POSITION": b.accessor(np.eye(3), "VEC3"), "NORMAL": b.accessor(normals, "VEC3")}}]})
    b.node(root=True, name="tri", mesh=mesh)
    app = App().load(scene(tmp_path, b.save(tmp_path / "tri.gltf").name))
    np.testing.assert_allclose(app.component("hero/tri", Mesh).normals, normals, atol=1e-6)


def test_khronos_simple_skin_matches_the_evaluator(tmp_path):
    """The Khronos sample SimpleSkin (CC0, tests/data): four buffers, interleaved joints and
    weights (byteStride 16), a bone bending a strip over 5.5 s of slerped keys."""
    import shutil

    from conftest import ROOT

    shutil.copy(ROOT / "tests" / "data" / "SimpleSkin.gltf", tmp_path / "SimpleSkin.gltf")
    ref = Evaluator(tmp_path / "SimpleSkin.gltf")
    app = App().load(scene(tmp_path, "SimpleSkin.gltf"))
    names = app.component("hero", GltfModel).node_names
    assert names == ["hero/node_0", "hero/node_1", "hero/node_2"]
    corners = ref.read(0)[:, 0].astype(int)  # no NORMAL: flat normals, a vertex per triangle corner
    bent = 0.0
    for t in (0.0, 0.25, 1.3, 2.0, 3.7, 5.5, 6.0):
        app.advance_to(t)
        for i, name in enumerate(names):
            np.testing.assert_allclose(app.component(name, Transform).world, ref.world(i, t), atol=1e-5)
        world = app.component("hero/node_0", Transform).world
        ours = app.component("hero/node_0", Skin).positions @ world[:3, :3].T + world[:3, 3]
        np.testing.assert_allclose(ours, ref.skinned(0, t)[corners], atol=1e-5, err_msg=f"t = {t}")
        bent = max(bent, np.abs(ours[:, 0] - ref.skinned(0, 0.0)[corners, 0]).max())
    assert bent > 0.5, "the strip should bend"


# ---- problems -------------------------------------------------------------------------------
def _broken(tmp_path, edit):
    path = rigged_strip(tmp_path / "strip.gltf")
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(SceneError) as err:
        App().load(scene(tmp_path))
    assert len(err.value.problems) == 1, err.value.problems
    return str(err.value.problems[0])


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["accessors"][0].update(count=1000), "strip.gltf: accessor 0: reads bytes 0..12000 of buffer view 0, which has 216"),
    (lambda d: d["bufferViews"][1].update(byteOffset=10**6), "strip.gltf: buffer view 1: bytes 1000000..1000216 are out of range of buffer 0"),
    (lambda d: d["meshes"][0]["primitives"][0]["attributes"].update(NORMAL=99), "refers to accessor 99, but the file has"),
    (lambda d: d.update(extensionsRequired=["KHR_draco_mesh_compression"]), "needs extension KHR_draco_mesh_compression, which ecs-anim does not read"),
    (lambda d: d["meshes"][0]["primitives"][0].update(targets=[{"POSITION": 0}]), "mesh 0 primitive 0 has 1 morph targets, which ecs-anim does not play"),
    (lambda d: d["animations"][0]["channels"][0]["target"].update(path="weights"), "animates morph target weights"),
    (lambda d: d["animations"][0]["samplers"][0].update(interpolation="SMOOTH"), "unknown interpolation 'SMOOTH'"),
    (lambda d: d["skins"][0].update(joints=[0, 1]), "skin 0: inverseBindMatrices (accessor 7) has 3 items of 16, expected 2 MAT4"),
    (lambda d: d["skins"][0].update(joints=[0, 1], inverseBindMatrices=None), "a JOINTS_0 index is 2, but skin 0 has 2 joints"),
])
def test_a_broken_file_is_a_located_error(tmp_path, edit, message):
    problem = _broken(tmp_path, edit)
    assert problem.startswith(f"{tmp_path / 'scene.yaml'}:4:11: entity 'hero': gltf: "), problem
    assert message in problem, problem


def test_unknown_animation_and_missing_file_are_located(tmp_path):
    rigged_strip(tmp_path / "strip.gltf")
    with pytest.raises(SceneError, match=r"strip.gltf has no animation 'Bnd' \(did you mean 'Bend'\?\); it has 'Bend', 'Still'"):
        App().load(scene(tmp_path, extra=", animation: Bnd"))
    with pytest.raises(SceneError, match="has 2 animations \\(valid indices 0..1\\), got 5"):
        App().load(scene(tmp_path, extra=", animation: 5"))
    with pytest.raises(SceneError, match="glTF file not found: nope.glb"):
        App().load(scene(tmp_path, "nope.glb"))
    (tmp_path / "bad.gltf").write_text('{"asset": {"version": "2.0"},\n "nodes": [}')
    with pytest.raises(SceneError, match=r"bad.gltf: 2:12: not valid JSON"):
        App().load(scene(tmp_path, "bad.gltf"))


def test_cli_reports_a_broken_file_with_exit_2(tmp_path, capsys):
    from ecs_anim.cli import main

    path = rigged_strip(tmp_path / "strip.gltf")
    doc = json.loads(path.read_text())
    doc["accessors"][3]["bufferView"] = 77
    path.write_text(json.dumps(doc))
    assert main(["validate", str(scene(tmp_path))]) == 2
    err = capsys.readouterr().err
    assert "scene.yaml:4:11: entity 'hero': gltf: strip.gltf: accessor 3 refers to bufferView 77" in err, err
    assert "Traceback" not in err


def test_the_shipped_character_plays_its_own_animation():
    """scenes/gltf_character.yaml: the robot's skins keep the file's 4 influences and bind, and its
    feet move with the file's march while the BVH figure beside it walks."""
    from conftest import ROOT

    app = App().load(ROOT / "scenes" / "gltf_character.yaml")
    model = app.component("robot", GltfModel)
    assert model.animation == "scene" and model.duration == pytest.approx(2.0)
    foot = app.component("robot/left_foot", Skin)
    assert foot.bind_inverse is not None and np.count_nonzero(foot.weights, axis=1).max() <= 4
    rest = foot.positions.copy()
    ref = Evaluator(ROOT / "scenes" / "character.glb")
    names = [n["name"] for n in ref.doc["nodes"]]
    app.advance_to(0.9)
    assert np.abs(app.component("robot/left_foot", Skin).positions - rest).max() > 0.05, "the foot should move"
    world = app.component("robot/left_foot", Transform).world
    ours = app.component("robot/left_foot", Skin).positions @ world[:3, :3].T + world[:3, 3]
    lift = np.eye(4)
    lift[0, 3] = 0.55  # the robot entity's translation
    expected = ref.skinned(names.index("left_foot"), 0.9) @ lift[:3, :3].T + lift[:3, 3]
    np.testing.assert_allclose(ours, expected, atol=1e-5)


def test_a_gltf_skins_four_influences_take_the_top_k_loop(monkeypatch):
    """The character's skins (JOINTS_0/WEIGHTS_0) on the layout of a skin of COMPILED_FROM vertices:
    the file's 4 influences as (V, 4) bones and weights, skinned as the dense product skins them."""
    from conftest import ROOT
    from ecs_anim.systems.skinning import deform as skinning

    dense = App().load(ROOT / "scenes" / "gltf_character.yaml")
    monkeypatch.setattr(skinning, "COMPILED_FROM", 0)
    top_k = App().load(ROOT / "scenes" / "gltf_character.yaml")
    for app in (dense, top_k):
        app.advance_to(0.9)
    torso = top_k.component("robot/torso", Skin)
    assert torso.influence_bones.shape == (len(torso.rest_positions), 4) and torso.weights_t is None
    for name in ("robot/torso", "robot/left_foot", "robot/head"):
        a, b = dense.component(name, Skin), top_k.component(name, Skin)
        np.testing.assert_allclose(b.positions, a.positions, rtol=0, atol=1e-6, err_msg=name)
        np.testing.assert_allclose(b.normals, a.normals, rtol=0, atol=1e-6, err_msg=name)


def test_the_shipped_character_is_what_its_generator_makes(tmp_path):
    import sys

    from conftest import ROOT

    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import make_gltf_character
    finally:
        sys.path.pop(0)
    make_gltf_character.main(["", str(tmp_path / "character.glb")])
    made, shipped = Evaluator(tmp_path / "character.glb"), Evaluator(ROOT / "scenes" / "character.glb")
    # the same document and layout; the numbers as close as float32 math on another machine
    # (numpy, OpenBLAS) allows: 4 of them differ in the last bits with numpy 2.4.6 / OpenBLAS 0.3.31
    _assert_same_json(made.doc, shipped.doc, "")
    for index, accessor in enumerate(shipped.doc["accessors"]):
        a, b = made.read(index), shipped.read(index)
        if accessor["componentType"] == FLOAT:
            scale = max(1.0, float(np.abs(b).max(initial=0.0)))
            np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6 * scale, err_msg=f"accessor {index}")
        else:
            np.testing.assert_array_equal(a, b, err_msg=f"accessor {index} (integers: exact)")


def _assert_same_json(a, b, where: str) -> None:
    """Equal JSON, floats within float32 rounding (accessor bounds, node transforms)."""
    if isinstance(b, float) or isinstance(a, float):
        assert isinstance(a, (int, float)) and abs(a - b) <= 1e-6 * max(1.0, abs(b)), f"{where}: {a} != {b}"
    elif isinstance(b, dict):
        assert isinstance(a, dict) and a.keys() == b.keys(), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for key in b:
            _assert_same_json(a[key], b[key], f"{where}.{key}")
    elif isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b), f"{where}: {len(a)} items != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same_json(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


@pytest.mark.parametrize("seed, count", [(14, 60), pytest.param(1, 300, marks=pytest.mark.slow),
                                         pytest.param(2, 300, marks=pytest.mark.slow)])
def test_mutated_files_give_located_errors_never_a_traceback(tmp_path, seed, count):
    """Fixed-seed mutations of a valid file (a member replaced by a number, a string, a list, a
    negative or huge index, null): loading either works or raises SceneError at the gltf key,
    with no numpy warning (tests run with warnings as they are; -W error finds them)."""
    path = rigged_strip(tmp_path / "strip.gltf")
    original = json.loads(path.read_text())
    rng = np.random.default_rng(seed)
    replacements = [-1, 10**9, "x", [], {}, None, 2.5, [1, 2]]
    spots = []

    def walk(value, trail):
        if isinstance(value, dict):
            for k, v in value.items():
                if k != "uri":
                    spots.append(trail + [k])
                    walk(v, trail + [k])
        elif isinstance(value, list) and len(value) < 40:
            for i, v in enumerate(value):
                spots.append(trail + [i])
                walk(v, trail + [i])

    walk(original, [])
    scene_path = scene(tmp_path)
    for n in rng.choice(len(spots), min(count, len(spots)), replace=False):
        doc = json.loads(json.dumps(original))
        *parent, last = spots[n]
        target = doc
        for key in parent:
            target = target[key]
        target[last] = replacements[rng.integers(len(replacements))]
        path.write_text(json.dumps(doc))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # a numpy warning is a value gone wrong unnoticed
                App().load(scene_path)
        except SceneError as err:
            assert all(str(p).startswith(f"{scene_path}:4:11: entity 'hero': gltf: ") for p in err.problems), \
                (spots[n], err.problems)


def test_another_files_animation_plays_on_this_skeleton_by_node_names(tmp_path):
    """A second file with the same named nodes and other motion (here: the strip itself, its
    'Still' clip) drives the first file's nodes; a clip moving nodes it lacks is refused."""
    rigged_strip(tmp_path / "strip.glb")
    rigged_strip(tmp_path / "clips.glb")
    ref = Evaluator(tmp_path / "strip.glb")
    app = App().load(scene(tmp_path, "strip.glb", ", animation: {file: clips.glb, name: Still}"))
    app.advance_to(0.7)
    for i, name in enumerate(app.component("hero", GltfModel).node_names):
        np.testing.assert_allclose(app.component(name, Transform).world, ref.world(i, 0.7, 1), atol=1e-5)
    b = Builder()
    b.node(root=True, name="Tail", translation=[0, 0, 0])
    t_in = b.accessor(np.array([0.0, 1.0], np.float32), "SCALAR")
    b.add("animations", {"name": "Wag", "samplers": [{"input": t_in, "output": b.accessor(np.zeros((2, 3)), "VEC3")}],
                         "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]})
    b.save(tmp_path / "tail.glb")
    with pytest.raises(SceneError, match="animation: tail.glb's 'Wag' moves nodes strip.glb does not have: 'Tail'"):
        App().load(scene(tmp_path, "strip.glb", ", animation: {file: tail.glb}"))
