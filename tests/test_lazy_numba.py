"""Commands on a scene that needs no compiled kernel do not import numba (issue 16: its import
alone costs a second or two, and the collision kernels compile only when a collider acts), and a
scene with colliders compiles only the kernels of its shapes, one version each (a cold start
compiles in seconds, not the half minute of every path)."""

import os
import subprocess
import sys

import pytest

from conftest import ROOT

# runs the CLI, then says which of the kernel modules (and numba) the command imported
PROBE = """
import sys
from ecs_anim.cli import main
code = main(sys.argv[1:])
print("imported:", sorted(m for m in ("numba", "ecs_anim.systems.particles.collision_kernels", "ecs_anim.components.spline_kernel")
                          if m in sys.modules))
sys.exit(code)
"""


def _imported(*args):
    result = subprocess.run([sys.executable, "-c", PROBE, *map(str, args)], capture_output=True, text=True,
                            cwd=ROOT, timeout=300)
    assert result.returncode == 0, result.stderr
    return result.stdout.splitlines()[-1]


@pytest.mark.parametrize("command", [["validate"], ["inspect", "--time", "1"]], ids=["validate", "inspect"])
@pytest.mark.parametrize("scene", ["gltf_character.yaml", "robot_arm.yaml", "skin_box.yaml", "mocap.yaml"])
def test_a_scene_without_colliders_imports_no_numba(scene, command):
    assert _imported(command[0], ROOT / "scenes" / scene, *command[1:]) == "imported: []"


def test_a_scene_with_colliders_imports_the_collision_kernels():
    assert "numba" in _imported("inspect", ROOT / "scenes" / "collisions.yaml", "--time", "0.05")


# steps a scene, then lists the collision kernels this process compiled and how many versions of
# each (run on an empty numba cache: a kernel loaded from the cache brings its callees' code along,
# and they show no signature)
COMPILED = """
import sys
from ecs_anim import App
App().load(sys.argv[1]).step(20)
from ecs_anim.systems.particles import collision_kernels as kernels
print({name: len(f.signatures) for name, f in vars(kernels).items() if getattr(f, "signatures", None)})
"""


def _compiled(scene, cache):
    result = subprocess.run([sys.executable, "-c", COMPILED, str(ROOT / "scenes" / scene)], capture_output=True,
                            text=True, cwd=ROOT, timeout=300, env={**os.environ, "NUMBA_CACHE_DIR": str(cache)})
    assert result.returncode == 0, result.stderr
    return eval(result.stdout.splitlines()[-1])  # noqa: S307 - a dict literal this test's own probe printed


@pytest.mark.parametrize("scene, shapes, absent, versions", [
    ("rain.yaml", {"_planes"}, {"_spheres", "_swept", "_relative_bounce"}, 1),  # one still plane
    # compiling from an empty cache takes 30 s to a minute on a busy machine: the other shapes in -m slow
    pytest.param("showcase.yaml", {"_planes", "_spheres"}, {"_swept", "_relative_bounce"}, 1,
                 marks=pytest.mark.slow, id="plane-sphere"),  # a still plane and sphere
    # the ball is still on the first step, then swings: the still version, then the moving one
    pytest.param("bat.yaml", {"_planes", "_spheres", "_swept", "_relative_bounce"}, set(), 2,
                 marks=pytest.mark.slow, id="moving-sphere"),
], ids=["plane", "plane-sphere", "moving-sphere"])
def test_a_scene_compiles_only_the_kernels_of_its_shapes_once_each(scene, shapes, absent, versions, tmp_path):
    compiled = _compiled(scene, tmp_path)
    assert shapes <= compiled.keys() and not absent & compiled.keys(), \
        f"{scene}: expected {sorted(shapes)} and none of {sorted(absent)} compiled, got {compiled}"
    assert all(count <= versions for count in compiled.values()), \
        f"{scene}: a kernel compiled more than {versions} version(s): {compiled}"
    assert "resolve_block" not in compiled, f"{scene}: the systems use resolve_paths, not resolve_block"
