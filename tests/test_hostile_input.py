"""Hostile scene files and side files: refused at once, located, exit 2, memory flat (issue 12)."""

import os
import sys
import time

import pytest

from ecs_anim.app import App
from ecs_anim.errors import SceneError


def assert_refused(result, line: int, phrase: str, path) -> None:
    assert result.returncode == 2, f"exit {result.returncode}, stderr:\n{result.stderr}"
    assert "Traceback" not in result.stderr, result.stderr
    assert f"{path}:{line}:" in result.stderr, f"expected a problem at line {line}:\n{result.stderr}"
    assert phrase in result.stderr, f"expected {phrase!r} in:\n{result.stderr}"


def test_a_recursive_alias_in_children_is_refused_at_its_anchor(write_scene, cli):
    path = write_scene("seed: 1\nentities: &e [{name: x, children: *e}]\n")
    assert_refused(cli("validate", path, timeout=30), 2, "recursive alias", path)


def alias_bomb(levels: int = 9, width: int = 9) -> str:
    lines = [f"a0: &a0 [{', '.join(['lol'] * width)}]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]" for i in range(1, levels)]
    return "\n".join(lines) + f"\nentities:\n  - name: x\n    transform: {{translation: *a{levels - 1}}}\n"


def test_an_alias_bomb_is_refused_early_with_its_size(write_scene, cli):
    path = write_scene(alias_bomb())
    start = time.perf_counter()
    result = cli("validate", path, timeout=60)
    elapsed = time.perf_counter() - start
    # 9^9 leaves: the refusal must come from counting, not from expanding (83 s and 2.9 GB before)
    assert elapsed < 30, f"the refusal took {elapsed:.1f} s: the aliases were expanded"
    assert result.returncode == 2 and "Traceback" not in result.stderr and "alias bomb" in result.stderr, result.stderr
    line = int(result.stderr.split(f"{path}:")[1].split(":")[0])
    assert 1 <= line <= 9, f"the refusal must point at one of the anchored lists (lines 1-9), not line {line}"
    total = int(result.stderr.split("expand this file to ")[1].split(" nodes")[0].replace(",", ""))
    assert total > 9**9, f"the count of expanded nodes must include every leaf: {total:,}"


def test_reused_anchors_of_an_ordinary_scene_still_load(write_scene, cli):
    path = write_scene("""
        entities:
          - {name: a, transform: {translation: &p [1, 2, 3]}}
          - {name: b, transform: {translation: *p}}
    """)
    result = cli("inspect", path, "--json")
    assert result.returncode == 0, result.stderr
    assert '"translation": [1.0, 2.0, 3.0]' in result.stdout.replace("\n", "") or "[1.0, 2.0, 3.0]" in result.stdout


@pytest.mark.parametrize("text, line, phrase", [
    ("entities:\n  - name: a\n\ttransform: {}\n", 3, "tabs are not allowed in YAML indentation"),
    ("entities:\n  - name: a\n    transform: {}\n     mesh: {primitive: box}\n", 4, "check the indentation of this line"),
    ("entities:\n  - name: a\n    mesh: primitive: box\n", 3, "check the indentation of this line"),
], ids=["tab", "deeper_key", "colon_in_value"])
def test_yaml_indentation_and_tab_mistakes_get_a_hint(text, line, phrase, write_scene, cli):
    path = write_scene(text)
    assert_refused(cli("validate", path), line, phrase, path)


def test_a_syntax_error_that_is_not_about_indentation_gets_no_indentation_hint(write_scene, cli):
    path = write_scene("entities:\n  - name: a\n    transform: {translation: [1, 2, 3}\n")
    result = cli("validate", path)
    assert_refused(result, 3, "YAML syntax error", path)
    assert "indentation" not in result.stderr and "tabs" not in result.stderr


def _hostile_paths(tmp_path):
    fifo = tmp_path / "pipe.bvh"
    os.mkfifo(fifo)
    (tmp_path / "loop_a").symlink_to(tmp_path / "loop_b")
    (tmp_path / "loop_b").symlink_to(tmp_path / "loop_a")
    return {"/dev/zero": "is a device", "/dev/urandom": "is a device", str(fifo): "is a FIFO",
            str(tmp_path / "loop_a"): "symlink loop"}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs /dev/zero, FIFOs and symlinks")
@pytest.mark.parametrize("key", ["skeleton: {bvh: PATH}", "mesh: {file: PATH}"], ids=["bvh", "mesh"])
def test_side_files_that_never_end_block_or_loop_are_refused(key, write_scene, cli, tmp_path):
    for target, phrase in _hostile_paths(tmp_path).items():
        path = write_scene(f"entities:\n  - name: s\n    {key.replace('PATH', target)}\n")
        assert_refused(cli("validate", path, timeout=30), 3, phrase, path)


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6


@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="reads RSS from /proc")
@pytest.mark.parametrize("scene", ["good", "bad_value"])
def test_500_loads_keep_memory_flat(scene, write_scene):
    """What play's live reload does: before the fix a 2,000-item bad value kept 0.7 MB per load."""
    if scene == "good":
        path = write_scene("entities:\n  - {name: a, transform: {translation: [1, 2, 3]}}\n"
                           "  - {name: e, emitter: {count: 100}}\n")
    else:
        path = write_scene("entities:\n  - name: a\n    transform: {translation: [" + ", ".join(["1"] * 2000) + "]}\n")
    app = App()

    def load():
        try:
            app.load(path)
        except SceneError:
            assert scene == "bad_value"

    for _ in range(20):  # warm up caches and allocator pools
        load()
    before = _rss_mb()
    for _ in range(500):
        load()
    growth = _rss_mb() - before
    assert growth < 10, f"RSS grew {growth:.1f} MB over 500 loads"


BVH_FAR = ("HIERARCHY\nROOT hip\n{\n OFFSET 1e308 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n"
           " End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n")


@pytest.mark.parametrize("text, args, where, phrase", [
    ("timestep_ms: 5e-324\nentities: [{name: a}]\n", ("validate",), "scene.yaml:1:14:", "timestep_ms: must be at least 0.001"),
    ("timestep_ms: 1e-306\nentities: [{name: a}]\n", ("inspect", "--time", "0.5"), "scene.yaml:1:14:", "must be at least 0.001"),
    ("entities: [{name: a, emitter: {count: 10, mass: 1e-300}}]\n", ("inspect", "--time", "0.1"), "scene.yaml:1:49:",
     "emitter.mass: must be at least 1e-18 (systems divide by it)"),
    ("entities:\n  - name: a\n    emitter: {count: 10}\n    forces: [{wind: {strength: 1, gust: {amplitude: 1, period: 5e-324}}}]\n",
     ("inspect", "--time", "0.1"), "scene.yaml:4:", "gust.period: must be at least 1e-18"),
    ("entities: [{name: a, transform: {translation: [1e300, 0, 0]}}]\n", ("validate",), "scene.yaml:1:",
     "must be between -1e+18 and 1e+18"),
    ("entities: [{name: s, skeleton: {bvh: far.bvh}}]\n", ("inspect",), "far.bvh:4:", "must be between -1e+18 and 1e+18"),
    ("entities: [{name: s, skeleton: {bvh: far.bvh}}]\n", ("render", "-o", "x.png", "--size", "16x16"), "far.bvh:4:",
     "must be between -1e+18 and 1e+18"),
], ids=["timestep_denormal", "timestep_tiny", "mass_tiny", "gust_period_denormal", "translation_huge", "bvh_offset_inspect",
        "bvh_offset_render"])
def test_numbers_the_systems_cannot_compute_with_are_refused_where_written(text, args, where, phrase, write_scene, cli, tmp_path):
    (tmp_path / "far.bvh").write_text(BVH_FAR)
    path = write_scene(text)
    command, *rest = args
    result = cli(command, path, *[str(tmp_path / a) if a == "x.png" else a for a in rest])
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert where in result.stderr and phrase in result.stderr, result.stderr


@pytest.mark.parametrize("command", ["inspect", "render"])
def test_a_time_too_large_to_count_in_steps_is_refused(command, write_scene, cli, tmp_path):
    path = write_scene("entities: [{name: a, emitter: {count: 1}}]\n")  # a simulation: the step limit applies
    extra = ("-o", str(tmp_path / "x.png")) if command == "render" else ()
    result = cli(command, path, "--time", "1e308", *extra)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert "--time 1e+308 s takes over 1e+308 steps" in result.stderr and "at most 1,000,000" in result.stderr
    if command == "inspect":  # nothing to simulate: no steps, so the time is answered
        result = cli(command, write_scene("entities: [{name: a}]\n", "still.yaml"), "--time", "1e308")
        assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr


def _four_gigabytes():
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (4 * 2**30, 4 * 2**30))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="an address-space limit as in the report")
@pytest.mark.parametrize("text, where, phrase", [
    ("entities:\n  - name: e\n    emitter: {count: 50000000}\n", "scene.yaml:3:22: entity 'e': emitter.count:",
     "a pool of 50,000,000 particles needs about 5.00 GB of memory"),
    ("entities:\n  - name: m\n    mesh: {primitive: sphere, segments: 4096, rings: 4096}\n", "scene.yaml:3:11: entity 'm': mesh:",
     "a mesh of 16,773,122 vertices needs about 8.39 GB"),
    ("entities:\n" + "".join(f"  - name: e{i}\n    emitter: {{count: 9000000}}\n" for i in range(5)), "scene.yaml:",
     "with the rest of the scene"),
], ids=["particles", "sphere", "several_pools"])
def test_documented_maxima_that_do_not_fit_are_refused_before_allocating(text, where, phrase, write_scene):
    import subprocess

    from conftest import ROOT

    path = write_scene(text)
    result = subprocess.run([sys.executable, "-m", "ecs_anim.cli", "validate", str(path)], capture_output=True,
                            text=True, cwd=ROOT, timeout=120, preexec_fn=_four_gigabytes)
    assert result.returncode == 2 and "Traceback" not in result.stderr and "MemoryError" not in result.stderr, result.stderr
    assert where in result.stderr and phrase in result.stderr, result.stderr
    assert "available to this process; nothing was allocated" in result.stderr


# ---- the fuzzer's classes of issue 26: each refused within seconds and 4 GB, exit 2, located ----

def _limited(gigabytes: float):
    import resource

    def limit():
        size = int(gigabytes * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (size, size))

    return limit


def _run_limited(gigabytes, *args, timeout=120):
    import subprocess

    from conftest import ROOT

    return subprocess.run([sys.executable, "-m", "ecs_anim.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=timeout, preexec_fn=_limited(gigabytes))


def test_inspect_json_prints_states_up_to_its_documented_size(write_scene, monkeypatch, capsys):
    """Past cli.MAX_JSON_NUMBERS (lowered here) the state is refused before it is simulated,
    located at the largest entity, with nothing on stdout; at the limit it prints the state
    inspect.state gives, entity by entity."""
    import json

    from ecs_anim import cli, inspect

    path = write_scene("entities:\n  - name: a\n  - name: fountain\n    emitter: {count: 100}\n")
    monkeypatch.setattr(cli, "MAX_JSON_NUMBERS", 100 * 12 - 1)  # a particle holds 12 floats
    assert cli.main(["inspect", str(path), "--json", "--time", "0.2"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and f"{path}:3:5: entity 'fountain': inspect --json: the state holds about 1,200 numbers" in err
    assert "more than the 1,199 inspect --json prints" in err and "nothing was simulated" in err and "bake" in err

    monkeypatch.setattr(cli, "MAX_JSON_NUMBERS", 100 * 12)
    assert cli.main(["inspect", str(path), "--json", "--time", "0.2"]) == 0
    printed = json.loads(capsys.readouterr().out)
    app = App().load(path)
    app.advance_to(0.2)
    assert printed == json.loads(json.dumps(inspect.state(app))), "the streamed JSON is the state"
    assert len(printed["entities"]["fountain"]["particles"]["position"]) == 100


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="an address-space limit as in the report")
def test_a_pool_too_big_to_draw_is_refused_by_render_before_allocating(write_scene, tmp_path):
    """20M particles fit a 4 GB address space to simulate (validate accepts them) but not to draw:
    render died with SIGABRT (LLVM: "Unable to allocate section memory") or SIGSEGV after minutes.
    The estimate counts the compiler and drawing, so render refuses before the pool exists."""
    path = write_scene("entities:\n  - name: e\n    emitter: {count: 20000000}\n")
    result = _run_limited(4, "render", path, "--time", "0", "--size", "32x32", "-o", tmp_path / "x.png", timeout=60)
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert f"{path}:3:22: entity 'e': emitter.count: a pool of 20,000,000 particles needs about 2.00 GB of memory " \
           f"to simulate and 6.70 GB more to draw with render, its GL context included" in result.stderr, result.stderr
    assert "(validate, inspect and bake do not draw, and fit)" in result.stderr
    assert not (tmp_path / "x.png").exists()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="an address-space limit")
def test_validate_notes_a_scene_that_fits_but_cannot_be_drawn(write_scene, tmp_path):
    path = write_scene("entities:\n  - name: e\n    emitter: {count: 2000000}\n")
    # 2M particles: 0.2 GB + 0.4 GB of compiler to simulate, 0.6 + 0.7 GB more to draw
    result = _run_limited(1.5, "validate", path)
    assert result.returncode == 0, result.stderr
    assert "note: drawing this scene needs about 1.90 GB of memory" in result.stdout
    assert "render and play refuse it" in result.stdout
    refused = _run_limited(1.5, "render", path, "--size", "32x32", "-o", tmp_path / "x.png")
    assert refused.returncode == 2 and "to draw with render" in refused.stderr, refused.stderr
    roomy = _run_limited(8, "validate", path)
    assert roomy.returncode == 0 and "note:" not in roomy.stdout, "with room to draw, no note"


def test_a_scene_with_too_many_entities_is_refused_before_it_is_parsed_whole(write_scene, cli):
    from ecs_anim.scene import MAX_ENTITIES

    count = MAX_ENTITIES + 20_000
    path = write_scene("entities:\n" + "".join(f"  - {{name: e{i}, children: [{{name: c{i}}}]}}\n" if i == 5 else
                                                f"  - {{name: e{i}}}\n" for i in range(count)))
    result = cli("validate", path, timeout=60)
    # item 5 has a child (an entity too): the 100,001st entity is item 99,999, on line 100,001
    assert_refused(result, MAX_ENTITIES + 1, f"too many entities: more than {MAX_ENTITIES:,} "
                                         f"(this is entity {MAX_ENTITIES + 1:,}); the scene was not read further", path)
    assert f"{path}:{MAX_ENTITIES + 1}:5:" in result.stderr


def test_the_entity_count_follows_entities_and_children_only():
    from ecs_anim import scene

    text = ("entities:\n  - {name: a, children: [{name: b}, {name: c, children: [{name: d}]}]}\n"
            "  - name: e\n    mesh: {name: x, y: [{name: z}]}\n  - {name: f}\nother: [{name: g}, {name: h}]\n")
    limits = []
    for limit in (5, 6):
        saved, scene.MAX_ENTITIES = scene.MAX_ENTITIES, limit
        try:
            limits.append(scene._too_many_entities(text))
        finally:
            scene.MAX_ENTITIES = saved
    over, fits = limits
    assert over is not None and (over[0].line + 1, over[0].column + 1) == (5, 5), "f is entity 6, on line 5"
    assert fits is None, "a, b, c, d, e and f: 6 entities (mesh's and other's mappings are not entities)"
