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
