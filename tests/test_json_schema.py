"""The scene format as JSON Schema (``ecs-anim schema``), checked with the jsonschema library:
shipped scenes pass, each kind of mistake the schema can express is caught where validate
catches it, and plugins' keys come out without their authors doing anything."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest
import yaml

from conftest import ROOT, SCENES
from ecs_anim import App
from ecs_anim.builtins import BUILTIN_PLUGINS
from ecs_anim.errors import SceneError
from ecs_anim.scene_schema import scene_schema

jsonschema = pytest.importorskip("jsonschema", reason="the JSON Schema tests need jsonschema (pip install -e '.[test]')")


@pytest.fixture(scope="module")
def validator():
    """A draft 2020-12 validator of the schema of the built-ins alone."""
    schema = scene_schema(App(plugins=list(BUILTIN_PLUGINS), entry_points=False))
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def error_paths(validator, text: str) -> list[list]:
    """The JSON paths of every error jsonschema finds in the YAML ``text``."""
    return [list(error.absolute_path) for error in validator.iter_errors(yaml.safe_load(text))]


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_every_shipped_scene_validates(validator, path):
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(yaml.safe_load(path.read_text()))]
    assert errors == [], f"{path.name} fails the JSON Schema that validate accepts"


MALFORMED = {
    # kind: (scene, the path jsonschema must report)
    "wrong_type": ("entities:\n  - name: e\n    emitter: {count: many}\n", ["entities", 0, "emitter", "count"]),
    "wrong_type_string": ("entities:\n  - name: 7\n", ["entities", 0, "name"]),
    "float_for_whole_number": ("seed: 1.5\nentities: []\n", ["seed"]),
    "out_of_range_max": ("camera: {fov: 180}\nentities: []\n", ["camera", "fov"]),
    "out_of_range_min": ("entities:\n  - name: e\n    emitter: {count: 0}\n", ["entities", 0, "emitter", "count"]),
    "out_of_range_positive": ("timestep_ms: 0\nentities: []\n", ["timestep_ms"]),
    "out_of_range_in_vector": ("entities:\n  - name: e\n    material: {color: [1, -0.5, 0]}\n",
                               ["entities", 0, "material", "color", 1]),
    "out_of_range_in_list_item": ("entities:\n  - name: e\n    emitter: {}\n    forces: [{drag: -1}]\n",
                                  ["entities", 0, "forces", 0, "drag"]),
    "unknown_top_key": ("entites: []\n", []),
    "unknown_entity_key": ("entities:\n  - name: e\n    transfrom: {}\n", ["entities", 0]),
    "unknown_nested_key": ("entities:\n  - name: e\n    transform: {rotaton: [0, 0, 0]}\n", ["entities", 0, "transform"]),
    "unknown_key_in_child": ("entities:\n  - name: e\n    children:\n      - {name: c, meshh: {}}\n",
                             ["entities", 0, "children", 0]),
    "unknown_force_kind": ("entities:\n  - name: e\n    emitter: {}\n    forces: [{gravity: [0, -10, 0]}]\n",
                           ["entities", 0, "forces", 0]),
    "two_force_kinds_in_one_item": ("entities:\n  - name: e\n    emitter: {}\n    forces: [{constant: [0, 1, 0], drag: 1}]\n",
                                    ["entities", 0, "forces", 0]),
    "wrong_vector_length": ("entities:\n  - name: e\n    transform: {translation: [0, 1]}\n",
                            ["entities", 0, "transform", "translation"]),
    "wrong_range_length": ("entities:\n  - name: e\n    emitter: {speed: [0, 1, 2]}\n", ["entities", 0, "emitter", "speed"]),
    "wrong_row_length": ("entities:\n  - name: e\n    mesh: {vertices: [[0, 0, 0], [1, 0]], faces: [[0, 1, 0]]}\n",
                         ["entities", 0, "mesh", "vertices", 1]),
    "list_for_mapping": ("entities:\n  - name: e\n    transform: [0, 0, 0]\n", ["entities", 0, "transform"]),
    "list_for_mapping_top": ("camera: [0, 1, 2]\nentities: []\n", ["camera"]),
    "mapping_for_list": ("entities: {e: {}}\n", ["entities"]),
    "enum": ("entities:\n  - name: e\n    emitter: {integrator: rk4}\n", ["entities", 0, "emitter", "integrator"]),
    "zero_direction": ("entities:\n  - name: e\n    emitter: {}\n    forces: [{wind: {direction: [0, 0, 0]}}]\n",
                       ["entities", 0, "forces", 0, "wind", "direction"]),
    "missing_name": ("entities:\n  - transform: {}\n", ["entities", 0]),
    "missing_entities": ("seed: 1\n", []),
    "empty_name": ("entities:\n  - name: ''\n", ["entities", 0, "name"]),
    "both_collider_shapes": ("entities:\n  - name: c\n    collider: {plane: {}, sphere: {}}\n", ["entities", 0, "collider"]),
    "light_without_direction_or_position": ("lights: [{color: [1, 1, 1]}]\nentities: []\n", ["lights", 0]),
    "too_many_lights": ("lights: [" + ", ".join(["{position: [0, 1, 0]}"] * 8) + "]\nentities: []\n", ["lights"]),
    "mesh_with_two_forms": ("entities:\n  - name: m\n    mesh: {primitive: box, file: a.obj}\n", ["entities", 0, "mesh"]),
    "one_key_only": ("entities:\n  - name: e\n    variation: {rotation: {keys: [[0, [0, 0, 0]]]}}\n",
                     ["entities", 0, "variation", "rotation", "keys"]),
    "key_value_wrong_length": ("entities:\n  - name: e\n    variation: {rotation: {keys: [[0, [0, 0]], [1, [0, 0, 1]]]}}\n",
                               ["entities", 0, "variation", "rotation", "keys", 0]),
    "skin_without_bones": ("entities:\n  - name: s\n    skin: {bones: []}\n", ["entities", 0, "skin", "bones"]),
}


@pytest.mark.parametrize("text, path", MALFORMED.values(), ids=MALFORMED.keys())
def test_malformed_scene_is_rejected_where_validate_rejects_it(validator, text, path, tmp_path):
    assert path in error_paths(validator, text), f"jsonschema should report {path}; got {error_paths(validator, text)}"
    scene = tmp_path / "scene.yaml"
    scene.write_text(text)
    with pytest.raises(SceneError):  # the editor's red line is a mistake validate reports too
        App().load(scene)


def test_the_fixed_scenes_pass_both(validator, tmp_path):
    """The same keys, written right, pass jsonschema and validate: the schema is not stricter."""
    text = textwrap.dedent("""
        seed: 2
        timestep_ms: 5
        camera: {eye: [0, 1, 4], fov: 179}
        lights: [{direction: [0, -1, 0]}, {position: [1, 2, 3], intensity: 0}]
        entities:
          - name: e
            transform: {translation: [0, 1, 0], rotation: [0, 0, 0]}
            material: {color: [1, 0.5, 0], shininess: 0}
            emitter: {count: 1, speed: [0, 0], integrator: semi_implicit, shape: box, size: [0, 0, 0]}
            forces: [{constant: [0, -10, 0]}, {drag: 0}, {drag: {k: 1}}, {wind: {direction: [0, 0, 1], gust: {seed: 3}}}]
            children:
              - {name: c, mesh: {vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], faces: [[0, 1, 3, 2], [0, 1, 2]]}}
          - name: floor
            collider: {plane: {normal: [0, 1, 0]}, friction: 1, emitters: [e]}
          - name: ball
            mesh: {primitive: plane, size: [2, 3]}
            variation:
              rotation: {keys: [[0, [0, 0, 0]], {time: 1, value: [0, 0, 90], in: [-0.5, [0, 0, 60]]}], extrapolate: cycle}
              scale: {times: [0, 1], points: [[1, 1, 1], [1, 1, 1], [2, 2, 2], [2, 2, 2]]}
    """)
    assert error_paths(validator, text) == []
    scene = tmp_path / "scene.yaml"
    scene.write_text(text)
    App().load(scene)


def test_keys_carry_type_range_default_and_a_docs_link(validator):
    emitter = validator.schema["$defs"]["entity"]["properties"]["emitter"]
    count = emitter["properties"]["count"]
    assert (count["type"], count["minimum"], count["maximum"], count["default"]) == ("integer", 1, 50_000_000, 100)
    assert count["description"].endswith("(docs/scene-format.md#emitter)")
    assert emitter["additionalProperties"] is False
    speed = emitter["properties"]["speed"]
    assert (speed["minItems"], speed["maxItems"], speed["default"]) == (2, 2, [0.0, 1.0])
    assert "min <= max" in speed["description"], "what JSON Schema cannot check is said in the description"
    timestep = validator.schema["properties"]["timestep_ms"]
    assert (timestep["minimum"], timestep["maximum"]) == (0.001, 60_000), "1 us to 1 min (docs/scene-format.md)"


def test_an_installed_plugin_key_appears_in_the_schema():
    pytest.importorskip("ecs_anim_vortex", reason="the vortex example is not installed (pip install -e examples/plugin_vortex)")
    bare = scene_schema(App(plugins=list(BUILTIN_PLUGINS), entry_points=False))
    assert "vortex" not in _force_kinds(bare)
    schema = scene_schema(App())  # entry-point plugins, as `ecs-anim schema` builds it
    vortex = _force_kinds(schema)["vortex"]
    assert set(vortex["properties"]) == {"center", "axis", "strength", "pull"}
    assert vortex["properties"]["axis"]["default"] == [0.0, 1.0, 0.0]
    validator = jsonschema.Draft202012Validator(schema)
    good = "entities:\n  - name: e\n    emitter: {}\n    forces: [{vortex: {strength: 2}}]\n"
    assert error_paths(validator, good) == []
    bad = "entities:\n  - name: e\n    emitter: {}\n    forces: [{vortex: {axis: [0, 0, 0]}}]\n"
    assert ["entities", 0, "forces", 0, "vortex", "axis"] in error_paths(validator, bad)


def _force_kinds(schema: dict) -> dict:
    return schema["$defs"]["entity"]["properties"]["forces"]["items"]["properties"]


GLOW_PLUGIN = '''
from dataclasses import dataclass
from ecs_anim import Plugin
from ecs_anim.schema import Float, Record

@dataclass
class Glow:
    """A light that particles near it pick up."""
    radius: float
    schema = Record({"radius": Float(default=1.0, positive=True, doc="metres")})

class GlowPlugin(Plugin):
    name = "glow"
    def build(self, app):
        app.add_component("glow", Glow)
'''


def schema_cli(*args, cwd, pythonpath=None) -> subprocess.CompletedProcess:
    env = None
    if pythonpath is not None:
        import os
        env = {**os.environ, "PYTHONPATH": str(pythonpath)}
    return subprocess.run([sys.executable, "-m", "ecs_anim.cli", "schema", *map(str, args)],
                          capture_output=True, text=True, timeout=120, cwd=cwd, env=env)


def test_cli_writes_the_schema_with_a_plugin_given_on_the_command_line(tmp_path):
    (tmp_path / "glow_plugin.py").write_text(GLOW_PLUGIN)
    out = tmp_path / "scene.schema.json"
    result = schema_cli("-o", out, "--plugin", "glow_plugin:GlowPlugin", cwd=tmp_path, pythonpath=tmp_path)
    assert result.returncode == 0, result.stderr
    glow = json.loads(out.read_text())["$defs"]["entity"]["properties"]["glow"]
    assert glow["description"] == "A light that particles near it pick up.", "a plugin key without a doc gets its class's line"
    assert glow["properties"]["radius"] == {"type": "number", "exclusiveMinimum": 0, "description": "metres", "default": 1.0}
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == [], "no temporary file is left behind"


def test_cli_prints_the_schema_of_the_installed_app(tmp_path):
    result = schema_cli(cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == scene_schema(App())


@pytest.mark.parametrize("args, message", [
    (["--plugin", "no_such_module:Plugin"], "cannot import module 'no_such_module'"),
    (["-o", "missing/scene.schema.json"], "does not exist"),
    (["-o", "."], "is a folder"),
])
def test_cli_bad_arguments_exit_2_with_a_message(tmp_path, args, message):
    kept = tmp_path / "scene.schema.json"
    kept.write_text("mine")
    result = schema_cli(*args, "-o", kept, cwd=tmp_path) if "-o" not in args else schema_cli(*args, cwd=tmp_path)
    assert result.returncode == 2
    assert message in result.stderr and "Traceback" not in result.stderr
    assert kept.read_text() == "mine", "a failed run leaves an existing output as it was"


def test_each_schema_class_describes_itself():
    """Every class of the schema language, against the JSON Schema written out by hand."""
    from ecs_anim.schema import AnyValue, Array, Bool, Either, Enum, Float, Int, List, OneKey, Range, Record, Str, Vec

    number = {"type": "number"}
    assert Float(default=2.0, min=0.0, max=5.0, doc="m").json_schema() == \
        {"type": "number", "minimum": 0.0, "maximum": 5.0, "description": "m", "default": 2.0}
    assert Float(positive=True).json_schema() == {"type": "number", "exclusiveMinimum": 0}
    assert Int(min=3, max=4096).json_schema() == {"type": "integer", "minimum": 3, "maximum": 4096}
    assert Str(default="a").json_schema() == {"type": "string", "default": "a"}
    assert Bool(default=False).json_schema() == {"type": "boolean", "default": False}
    assert Enum(("a", "b"), default="a").json_schema() == {"type": "string", "enum": ["a", "b"], "default": "a"}
    assert Vec(3, nonzero=True).json_schema() == \
        {"type": "array", "items": number, "minItems": 3, "maxItems": 3, "not": {"items": {"const": 0}}}
    assert Range(default=(0, 1), min=0.0).json_schema() == \
        {"type": "array", "items": {"type": "number", "minimum": 0.0}, "minItems": 2, "maxItems": 2,
         "description": "min <= max", "default": [0.0, 1.0]}
    assert Array((3, 4), integer=True, min_rows=1, max_rows=10).json_schema() == \
        {"type": "array", "minItems": 1, "maxItems": 10,
         "items": {"type": "array", "items": {"type": "integer"}, "minItems": 3, "maxItems": 4}}
    assert Array((2, 4), max_rows=10).json_schema()["items"] == \
        {"anyOf": [{"type": "array", "items": number, "minItems": n, "maxItems": n} for n in (2, 4)]}
    assert List(Str(), min_items=1, default=None).json_schema() == {"type": "array", "items": {"type": "string"}, "minItems": 1}
    assert Record({"a": Float(), "b": Int(default=1)}, one_of=("a", "b")).json_schema() == \
        {"type": "object", "properties": {"a": number, "b": {"type": "integer", "default": 1}},
         "additionalProperties": False, "required": ["a"], "oneOf": [{"required": ["a"]}, {"required": ["b"]}]}
    assert OneKey(lambda: {"k": Float()}, docs={"k": "a kind"}).json_schema() == \
        {"type": "object", "properties": {"k": {"type": "number", "description": "a kind"}},
         "additionalProperties": False, "minProperties": 1, "maxProperties": 1}
    assert Either(Float(), Record({"k": Float()})).json_schema() == \
        {"anyOf": [number, {"type": "object", "properties": {"k": number}, "additionalProperties": False, "required": ["k"]}]}
    assert AnyValue().json_schema() == {}, "a value only its builder checks: the editor accepts anything"
    assert AnyValue(like=Vec(2)).json_schema() == {"type": "array", "items": number, "minItems": 2, "maxItems": 2}
    assert Float(doc="old").with_doc("new").doc == "new"
