"""Commands on a scene that needs no compiled kernel do not import numba (issue 16: its import
alone costs a second or two, and the collision kernels compile only when a collider acts), and a
scene with colliders compiles only the kernels of its shapes, one version each (a cold start
compiles in seconds, not the half minute of every path)."""

import subprocess
import sys

import pytest

from conftest import ROOT

# runs the CLI, then says which of the kernel modules (and numba) the command imported
PROBE = """
import sys
from ecs_anim.cli import main
code = main(sys.argv[1:])
print("imported:", sorted(m for m in ("numba", "ecs_anim.systems.collision_kernels", "ecs_anim.components.spline_kernel")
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


# steps a scene, then lists the collision kernels this process compiled (or loaded from the cache)
# and how many versions of each
COMPILED = """
import sys
from ecs_anim import App
App().load(sys.argv[1]).step(20)
from ecs_anim.systems import collision_kernels as kernels
print({name: len(f.signatures) for name, f in vars(kernels).items() if getattr(f, "signatures", None)})
"""


def _compiled(scene):
    result = subprocess.run([sys.executable, "-c", COMPILED, str(ROOT / "scenes" / scene)], capture_output=True,
                            text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 0, result.stderr
    return eval(result.stdout.splitlines()[-1])  # noqa: S307 - a dict literal this test's own probe printed


@pytest.mark.parametrize("scene, shapes, absent", [
    ("rain.yaml", {"_planes"}, {"_spheres", "_swept", "_relative_bounce"}),  # one still plane
    ("showcase.yaml", {"_planes", "_spheres"}, {"_swept", "_relative_bounce"}),  # a still plane and sphere
    ("bat.yaml", {"_planes", "_spheres", "_swept", "_relative_bounce"}, set()),  # the sphere moves
], ids=["plane", "plane-sphere", "moving-sphere"])
def test_a_scene_compiles_only_the_kernels_of_its_shapes_once_each(scene, shapes, absent):
    compiled = _compiled(scene)
    assert shapes <= compiled.keys() and not absent & compiled.keys(), \
        f"{scene}: expected {sorted(shapes)} and none of {sorted(absent)} compiled, got {compiled}"
    assert all(count == 1 for count in compiled.values()), f"{scene}: a kernel compiled more than once: {compiled}"
    assert "resolve_block" not in compiled, f"{scene}: the systems use resolve_paths, not resolve_block"
