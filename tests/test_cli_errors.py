"""Bad input through the CLI: exit status 2, the line and column named, no traceback, file untouched."""

import pytest

CASES = {
    "yaml_syntax": ("entities:\n  - name: a\n    transform: {translation: [1, 2, 3}\n", 3, "YAML syntax error"),
    "wrong_type": ("entities:\n  - name: a\n    transform: {translation: hello}\n", 3, "expected a list of 3 numbers"),
    "vector_length": ("entities:\n  - name: a\n    transform:\n      scale: [1, 2]\n", 4, "got [1, 2] of length 2"),
    "nan": ("entities:\n  - name: a\n    transform: {rotation: [0, .nan, 0]}\n", 3, "finite number"),
    "infinite": ("entities:\n  - name: a\n    transform: {translation: [0, 0, .inf]}\n", 3, "finite number"),
    "times_not_increasing": (
        "entities:\n  - name: a\n    variation:\n      translation:\n        times: [0, 2, 1]\n"
        "        points: [[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0]]\n",
        5, "must increase strictly"),
    "points_per_segment": (
        "entities:\n  - name: a\n    variation:\n      rotation:\n        times: [0, 1]\n        points: [[0,0,0],[1,1,1]]\n",
        6, "need 4 control points (4 per segment), got 2"),
    "unknown_entity_key": ("entities:\n  - name: a\n    transfrom: {}\n", 3, "did you mean 'transform'"),
    "unknown_nested_key": ("entities:\n  - name: a\n    transform: {rotaton: [0, 0, 0]}\n", 3, "did you mean 'rotation'"),
    "unknown_top_key": ("entites: []\n", 1, "did you mean 'entities'"),
    "duplicate_names": ("entities:\n  - name: a\n  - name: b\n    children:\n      - name: a\n", 5, "duplicate entity name 'a'"),
    "missing_name": ("entities:\n  - transform: {}\n", 2, "needs a unique name"),
    "timestep_zero": ("timestep_ms: 0\nentities: []\n", 1, "timestep_ms: must be positive"),
    "timestep_negative": ("timestep_ms: -5\nentities: []\n", 1, "must be positive"),
    "top_level_list": ("- name: a\n", 1, "top level of a scene must be a mapping"),
    "empty_file": ("", 1, "empty"),
    "plugin_import": ("plugins: [no_such_package.weather:Wind]\nentities: []\n", 1, "cannot import module 'no_such_package.weather'"),
    "plugin_missing_class": ("plugins: ['ecs_anim.app:NoSuchPlugin']\nentities: []\n", 1, "has no 'NoSuchPlugin'"),
    "entities_not_list": ("entities: {a: 1}\n", 1, "expected a list of entities"),
    "missing_mesh_file": ("entities:\n  - name: m\n    mesh: {file: no_such_mesh.obj}\n", 3, "no_such_mesh.obj"),
    "missing_bone_reference": (
        "entities:\n  - name: body\n    mesh: {primitive: box}\n    skin: {bones: [uper]}\n"
        "    children:\n      - {name: upper, bone: {size: [0.1, 2, 0.1]}}\n",
        4, "no entity named 'uper' (did you mean 'upper'?)"),
    "key_of_another_shape": ("entities:\n  - name: e\n    emitter: {count: 10, size: [1, 1, 1]}\n", 3, "applies only to shape box"),
    "absurd_particle_count": ("entities:\n  - name: e\n    emitter: {count: 1000000000000}\n", 3, "must be at most"),
    "seed_float": ("seed: 1.5\nentities: []\n", 1, "seed: expected a whole number"),
    "light_direction_zero": ("lights: [{direction: [0, 0, 0]}]\nentities: []\n", 1,
                             "lights[0].direction: must be a non-zero vector, got [0, 0, 0]"),
    # found by the bad-input audit: each was a traceback, a hang or a misleading message
    "list_as_entity_key": ("entities:\n  - name: a\n    [x]: 1\n", 3, "a key must be a plain name"),
    "list_as_top_key": ("[x]: 1\nentities: []\n", 1, "a key must be a plain name"),
    "mapping_as_nested_key": ("entities:\n  - name: a\n    transform: {{x: 1}: 2}\n", 3, "a key must be a plain name"),
    "nesting_deeper_than_the_loader": ("entities: " + "[" * 1200 + "]" * 1200 + "\n", 1, "lists and mappings deep here"),
    "deep_but_loadable_nesting": ("entities:\n  - name: a\n    transform: {translation: " + "[" * 200 + "]" * 200 + "}\n",
                                  3, "expected a list of 3 numbers, got [[[[[[[[[["),
    "integer_too_large_for_a_float": (
        "entities:\n  - name: a\n    transform: {translation: [" + "9" * 400 + ", 0, 0]}\n", 3, "finite number"),
    "exponent_without_a_dot_is_a_number": ("timestep_ms: 1e9\nentities: []\n", 1, "must be at most 60000, got 1e+09"),
    # YAML 1.1 would read 070000 as octal 28672 (under the limit) and 1:30 as 90
    "leading_zero_is_decimal": ("timestep_ms: 070000\nentities: []\n", 1, "must be at most 60000, got 70000"),
    "base_60_is_refused": ("timestep_ms: 1:30\nentities: []\n", 1, "got 1:30 (YAML 1.1 would read it in base 60 as 90"),
    "empty_name": ("entities:\n  - name: ''\n", 2, "name must not be empty"),
    "int_tag_on_text": ("seed: !!int abc\nentities: []\n", 1, "seed: expected a whole number, got !!int 'abc' (not a number)"),
    "mesh_too_large_for_float32": ("entities:\n  - name: a\n    mesh: {primitive: box, size: [1e300, 1, 1]}\n", 3,
                                   "mesh.size: must be between -1e+18 and 1e+18 (the range the simulation computes in)"),
    "camera_target_at_eye": ("camera: {eye: [1, 2, 3], target: [1, 2, 3]}\nentities: []\n", 1,
                             "target must differ from its eye"),
    # keys that would silently do nothing on an entity without an emitter
    "forces_without_emitter": ("entities:\n  - name: a\n    forces: [{constant: [0, -10, 0]}]\n", 3,
                               "forces: act on the particles of this entity's emitter:, and it has none"),
    "particle_style_without_emitter": ("entities:\n  - name: a\n    particle_style: {shape: spheres}\n", 3,
                                       "particle_style: draws the particles of this entity's emitter:, and it has none"),
    "geometry_without_emitter": ("entities:\n  - name: a\n    geometry: {primitive: box}\n", 3,
                                 "geometry: draws the particles of this entity's emitter:, and it has none"),
}

WALK = ("HIERARCHY\nROOT hip\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
        " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n")
DEEP_BVH = ("HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\n" + "".join(f"JOINT j{i}\n{{\nOFFSET 0 1 0\n" for i in range(1, 301))
            + "}\n" * 301 + "MOTION\nFrames: 1\nFrame Time: 0.1\n\n")
TRIANGLE = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"

FILE_CASES = {  # scene text, side files (None: a folder), scene line, phrase
    "obj_with_nan": ("entities:\n  - name: m\n    mesh: {file: t.obj}\n", {"t.obj": TRIANGLE.replace(b"v 1 0 0", b"v 1 nan 0")},
                     3, "vertex 2 has a coordinate that is not finite"),
    "obj_not_utf8": ("entities:\n  - name: m\n    mesh: {file: t.obj}\n", {"t.obj": TRIANGLE + b"# caf\xe9\n"},
                     3, "line 5 is not UTF-8 text"),
    "gltf_not_json": ("entities:\n  - name: m\n    mesh: {file: t.gltf}\n", {"t.gltf": b"{not json"}, 3, "not valid glTF JSON"),
    "mesh_unknown_extension": ("entities:\n  - name: m\n    mesh: {file: t.stp}\n", {"t.stp": TRIANGLE}, 3,
                               "unsupported extension '.stp'"),
    "mesh_file_is_a_folder": ("entities:\n  - name: m\n    mesh: {file: models}\n", {"models": None}, 3, "models is a folder"),
    "mesh_file_empty_path": ("entities:\n  - name: m\n    mesh: {file: ''}\n", {}, 3, "the file path is empty"),
    "bvh_not_utf8": ("entities:\n  - name: f\n    skeleton: {bvh: w.bvh}\n", {"w.bvh": WALK.encode().replace(b"hip", b"h\xffp")},
                     3, "w.bvh:2: not UTF-8 text"),
    "bvh_too_deep": ("entities:\n  - name: f\n    skeleton: {bvh: w.bvh}\n", {"w.bvh": DEEP_BVH.encode()},
                     3, "joints nest more than 200 levels deep at 'j200'"),
    "bvh_empty_path": ("entities:\n  - name: f\n    skeleton: {bvh: ''}\n", {}, 3, "the bvh path is empty"),
    "bvh_is_a_folder": ("entities:\n  - name: f\n    skeleton: {bvh: w.bvh}\n", {"w.bvh": None}, 3, "w.bvh is a folder"),
}


def assert_refused(cli, case: str, path, line: int, phrase: str) -> None:
    """validate and inspect --json both refuse ``path``: exit 2, no traceback, the line and
    the phrase named, nothing half-done on stdout."""
    for command in (["validate", path], ["inspect", path, "--json"]):
        result = cli(*command)
        assert result.returncode == 2, f"{case}: exit {result.returncode}\n{result.stderr}"
        assert "Traceback" not in result.stderr, result.stderr
        assert f"{path.name}:{line}:" in result.stderr, f"{case}: line {line} not named in:\n{result.stderr}"
        assert phrase in result.stderr, f"{case}: {phrase!r} not in:\n{result.stderr}"
        assert result.stdout == "", "nothing half-done is printed on stdout"


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_gives_located_message_and_exit_2(case, write_scene, cli):
    text, line, phrase = CASES[case]
    path = write_scene(text, f"{case}.yaml")
    before = path.read_bytes()
    assert_refused(cli, case, path, line, phrase)
    assert path.read_bytes() == before, "the user's file must not be modified"


def test_missing_scene_file(cli, tmp_path):
    result = cli("validate", tmp_path / "nope.yaml")
    assert result.returncode == 2 and "scene file not found" in result.stderr and "Traceback" not in result.stderr


def test_validate_reports_every_problem_at_once(write_scene, cli):
    path = write_scene(
        "seed: x\n"
        "entities:\n"
        "  - name: a\n"
        "    transform: {translation: [1, 2]}\n"
        "  - name: b\n"
        "    transform: {scale: [1, 1, .nan]}\n"
        "    colour: [1, 0, 0]\n"
    )
    result = cli("validate", path)
    assert result.returncode == 2
    for where in (":1:7:", ":4:30:", ":6:31:", ":7:5:"):
        assert where in result.stderr, f"{where} missing from\n{result.stderr}"
    assert "4 problems found" in result.stderr
    assert "entity 'b'" in result.stderr, "the entity is named"


def test_a_broken_key_is_reported_once_not_again_by_the_keys_that_depend_on_it(write_scene, cli):
    # the geometry: file is missing: that is the problem, not "this entity has no geometry:"; an
    # invalid emitter: is the problem, not "forces: without an emitter"
    path = write_scene(
        "entities:\n"
        "  - name: spark\n"
        "    emitter: {count: 10}\n"
        "    particle_style: {shape: geometry}\n"
        "    geometry: {file: no_such_mesh.obj}\n"
        "  - name: rain\n"
        "    emitter: {count: -5}\n"
        "    forces: [{constant: [0, -10, 0]}]\n"
    )
    result = cli("validate", path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert ":5:" in result.stderr and "no_such_mesh.obj" in result.stderr
    assert ":7:" in result.stderr and "count" in result.stderr
    assert "2 problems found" in result.stderr, result.stderr


def test_a_broken_entity_named_elsewhere_is_reported_once(write_scene, cli):
    # a skin's bone and a collider's emitter whose own keys are broken: those keys are the
    # problems, not "entity 'b' has no bone" or "entity 'rain' has no emitter"
    path = write_scene(
        "entities:\n"
        "  - name: body\n"
        "    mesh: {primitive: box}\n"
        "    skin: {bones: [b]}\n"
        "    children:\n"
        "      - {name: b, bone: {size: [0, 1, 1]}}\n"
        "  - name: floor\n"
        "    collider: {plane: {normal: [0, 1, 0]}, emitters: [rain]}\n"
        "  - name: rain\n"
        "    emitter: {count: -5}\n"
    )
    result = cli("validate", path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert ":6:" in result.stderr and "bone.size" in result.stderr
    assert ":10:" in result.stderr and "emitter.count" in result.stderr
    assert "has no" not in result.stderr and "2 problems found" in result.stderr, result.stderr


def test_entities_scaled_to_zero_are_valid_input(write_scene, cli):
    # scale 0 is how animators hide things: no traceback from a singular matrix, no error
    path = write_scene(
        "entities:\n"
        "  - {name: flat, mesh: {primitive: sphere}, transform: {scale: [1, 0, 1]}}\n"
        "  - {name: gone, mesh: {primitive: box}, transform: {scale: [0, 0, 0]}}\n"
        "  - {name: floor, transform: {scale: [1, 0, 1]}, collider: {plane: {normal: [0, 1, 0]}}}\n"
    )
    result = cli("inspect", path, "--json")
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    assert '"normal": [0.0, 1.0, 0.0]' in result.stdout, "the squashed floor keeps its normal"


def test_bad_command_line_time(write_scene, cli):
    path = write_scene("entities: []\n")
    result = cli("inspect", path, "--time", "-1")
    assert result.returncode == 2 and "time >= 0" in result.stderr


def test_valid_scene_validates(write_scene, cli):
    path = write_scene("entities:\n  - name: a\n")
    result = cli("validate", path)
    assert result.returncode == 0, result.stderr
    assert "ok" in result.stdout


def test_validate_reports_schema_and_build_problems_together(write_scene, cli):
    path = write_scene(
        "entities:\n"
        "  - name: body\n"
        "    mesh: {primitive: box, size: [1, 4, 1]}\n"
        "    skin: {bones: [lowr]}\n"
        "    children:\n"
        "      - {name: lower, bone: {size: [0.1, 2, 0.1]}}\n"
        "  - name: bad\n"
        "    transform: {translation: [1, 2]}\n"
        "  - name: m\n"
        "    mesh: {file: nope.obj}\n"
    )
    result = cli("validate", path)
    assert result.returncode == 2
    assert ":4:" in result.stderr and "'lowr'" in result.stderr, "a missing bone is found even when the schema has problems"
    assert ":8:" in result.stderr and ":10:" in result.stderr and "nope.obj" in result.stderr
    assert "3 problems found" in result.stderr, result.stderr


def test_a_scene_that_fails_to_build_leaves_the_app_as_it_was(write_scene):
    from ecs_anim import App, SceneError
    from ecs_anim.components.transform import Transform

    good = write_scene("entities:\n  - name: a\n    transform: {translation: [1, 0, 0]}\n", "good.yaml")
    bad = write_scene("entities:\n  - name: b\n    mesh: {file: missing.obj}\n", "bad.yaml")
    app = App().load(good)
    app.step(25)
    with pytest.raises(SceneError, match="missing.obj"):
        app.load(bad)
    assert set(app.names) == {"a"} and app.clock.steps == 25, "live reload keeps showing the last good scene"
    assert app.component("a", Transform).world[0, 3] == 1


def test_render_into_a_missing_folder_is_a_clear_error(write_scene, cli, tmp_path):
    path = write_scene("entities:\n  - name: a\n")
    result = cli("render", path, "--time", "0", "-o", tmp_path / "no_such_dir" / "f.png")
    assert result.returncode == 2 and "does not exist" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("case", sorted(FILE_CASES))
def test_bad_side_file_gives_located_message_and_exit_2(case, write_scene, cli):
    text, files, line, phrase = FILE_CASES[case]
    path = write_scene(text, f"{case}.yaml")
    for name, data in files.items():
        (path.parent / name).mkdir() if data is None else (path.parent / name).write_bytes(data)
    before = {p: p.read_bytes() for p in path.parent.iterdir() if p.is_file()}
    assert_refused(cli, case, path, line, phrase)
    assert {p: p.read_bytes() for p in before} == before, "no file the user wrote is modified"


def test_scene_not_utf8_names_line_and_column(tmp_path, cli):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"entities:\n  - name: caf\xe9\n")
    result = cli("validate", path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "latin1.yaml:2:14:" in result.stderr and "not UTF-8" in result.stderr and "0xe9" in result.stderr, result.stderr


def test_scene_path_that_is_a_folder(tmp_path, cli):
    result = cli("validate", tmp_path)
    assert result.returncode == 2 and "is a folder" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.skipif(not hasattr(__import__("os"), "mkfifo"), reason="needs named pipes")
def test_scene_path_that_is_a_pipe_is_refused_not_waited_on(tmp_path, cli):
    import os

    os.mkfifo(tmp_path / "pipe.yaml")
    result = cli("validate", tmp_path / "pipe.yaml", timeout=20)
    assert result.returncode == 2 and "not a regular file" in result.stderr


def test_state_that_is_not_finite_is_reported_not_half_printed(write_scene, cli):
    # a bone scaled to zero makes the skin's bind inverse singular: NaN positions
    path = write_scene(
        "entities:\n"
        "  - name: body\n"
        "    mesh: {primitive: box}\n"
        "    skin: {bones: [b]}\n"
        "    children:\n"
        "      - {name: b, transform: {scale: [0, 0, 0]}, bone: {size: [0.1, 1, 0.1]}}\n"
    )
    for extra in ([], ["--json"]):
        result = cli("inspect", path, *extra)
        assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
        assert f"{path.name}:2:" in result.stderr and "entity 'body'" in result.stderr and "positions" in result.stderr
        assert "not finite" in result.stderr and result.stdout == "", "no half-printed state"


def test_time_that_needs_too_many_steps_is_refused_at_once(write_scene, cli):
    path = write_scene("timestep_ms: 0.001\nentities:\n  - name: a\n    emitter: {count: 1}\n")  # a simulation
    result = cli("inspect", path, "--time", "100", timeout=20)
    assert result.returncode == 2 and "100,000,000 steps of 0.001 ms" in result.stderr and "at most 1,000,000" in result.stderr
    # with nothing to simulate no step is taken, so no time is too far (docs/architecture.md, time)
    result = cli("inspect", write_scene("timestep_ms: 0.001\nentities:\n  - name: a\n", "still.yaml"), "--time", "100",
                 timeout=20)
    assert result.returncode == 0 and "time 100 s" in result.stdout, result.stderr


@pytest.mark.parametrize("args, phrase", [
    (["--time", "2", "--end", "1", "-o", "clip.mp4"], "not both"),
    (["--start", "1", "-o", "frame.png"], "--start 1 needs --end"),
    (["--end", "1", "-o", "f_%04d_%d.png"], "is not a frame pattern"),
    (["--end", "1", "-o", "f_100%.png"], "is not a frame pattern"),
    (["--end", "1", "-o", "f_%%.png"], "is not a frame pattern"),
    (["--end", "1", "-o", "f_%04d.mp4"], "numbered frames are written as PNG"),
    (["--end", "1e5", "--fps", "1000", "-o", "clip.mp4"], "at most 1,000,000 are allowed"),
    (["--end", "1", "--fps", "1e-300", "-o", "clip.mp4"], "expected frames per second between 0.01 and 1000"),
    (["--start", "1e9", "--end", "1e9", "-o", "clip.mp4"], "--end 1e+09 s takes 100,000,000,000 steps"),
    (["--time", "1e9", "-o", "frame.png"], "at most 1,000,000 steps"),
    (["--time", "0", "-o", "folder.png"], "is a folder"),
    (["--time", "0", "-o", "SCENE"], "is the scene file itself"),
    (["--time", "0", "--size", "\u0661\u0660\u0660x100", "-o", "frame.png"], "expected WIDTHxHEIGHT"),  # Arabic-Indic digits
])
def test_render_arguments_are_checked_before_rendering(args, phrase, tmp_path, cli):
    scene = tmp_path / "scene.png"  # a scene may have any name; rendering over it must be refused
    scene.write_text(SIMULATED, encoding="utf-8")
    (tmp_path / "folder.png").mkdir()
    args = [str(scene) if a == "SCENE" else str(tmp_path / a) if a.endswith((".png", ".mp4")) else a for a in args]
    result = cli("render", scene, *args, timeout=30)
    assert result.returncode == 2, result.stderr
    assert phrase in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert scene.read_text(encoding="utf-8") == SIMULATED
    assert not list(tmp_path.glob("f_*")) and not (tmp_path / "clip.mp4").exists(), "nothing is written"


SIMULATED = "entities:\n  - name: a\n    emitter: {count: 1}\n"
"""A scene that simulates (a pool), so the step limit applies to it."""


@pytest.mark.parametrize("state_file, phrase", [
    ("missing/state.json", "does not exist"), (".", "is a folder"), ("scene.yaml", "is the scene file itself")])
def test_play_checks_its_state_file_before_opening_a_window(state_file, phrase, write_scene, cli):
    path = write_scene("entities:\n  - name: a\n")
    result = cli("play", path, "--state-file", path.parent / state_file, timeout=30)
    assert result.returncode == 2 and phrase in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert path.read_text(encoding="utf-8") == "entities:\n  - name: a\n"



@pytest.mark.parametrize("case", ["nesting_deeper_than_the_loader", "base_60_is_refused", "leading_zero_is_decimal",
                                  "yaml_syntax", "exponent_without_a_dot_is_a_number", "deep_but_loadable_nesting"])
def test_the_pure_python_yaml_loader_gives_the_same_messages(write_scene, monkeypatch, case):
    # scenes parse with libyaml when PyYAML has it; without it the pure-Python loader must agree
    import yaml

    from ecs_anim import App, SceneError, scene

    text, line, phrase = CASES[case]
    path = write_scene(text)
    for loader in (scene._LOADER, yaml.SafeLoader):
        monkeypatch.setattr(scene, "_LOADER", loader)
        with pytest.raises(SceneError) as info:
            App().load(path)
        assert f"{path.name}:{line}:" in str(info.value) and phrase in str(info.value), f"{loader.__name__}: {info.value}"


@pytest.mark.parametrize("neighbour", ["", "  - name: box\n    transfrom: {}\n"])
def test_the_prewarm_limit_is_counted_in_the_scenes_own_timestep(write_scene, cli, neighbour):
    """200 s of prewarm in steps of 1 ms is 200,000 steps, twice the limit. validate builds the
    scene before the app's clock takes its timestep (and, with a typo beside it, in a trial
    world): the limit must be counted in the scene's 1 ms, not the app's default 10 ms (which
    gives 20,000 steps and no problem)."""
    path = write_scene("timestep_ms: 1\nentities:\n  - name: fountain\n    emitter: {count: 100, prewarm: 200}\n"
                       + neighbour)
    result = cli("validate", path)
    assert result.returncode == 2, result.stdout + result.stderr
    assert (f"{path.name}:4:36: entity 'fountain': emitter.prewarm: 200 s takes 200,000 steps of 1 ms; "
            f"at most 100,000 are allowed") in result.stderr, result.stderr
    assert ("did you mean 'transform'" in result.stderr) == bool(neighbour), result.stderr
    assert f"{1 + bool(neighbour)} problem" in result.stderr, result.stderr
