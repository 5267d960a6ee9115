"""Commands on a scene that needs no compiled kernel do not import numba (its import alone costs a
second or two), and a scene with colliders compiles the collision pass of its shapes only, each
function once (docs/collisions.md, what is compiled)."""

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
print("imported:", sorted(m for m in ("numba", "ecs_anim.systems.particles.kernel_lib", "ecs_anim.components.spline_kernel")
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


# steps a scene with its kernels compiled here (an empty numba cache), then names the shapes of its
# collision pass and the pass's generated module; numba's cache then holds one file per compiled
# version of each of the module's functions (NAME.FUNCTION-LINE.py311.K.nbc)
COMPILED = """
import sys
from ecs_anim import App
from ecs_anim.systems.particles import fused_step
from ecs_anim.systems.particles.collision import CollisionStep
app = App().load(sys.argv[1])
app.resource(fused_step.FusedStep).background = False
app.step(20)
packed = next(iter(app.resource(CollisionStep).packed.values()))
print([shape.contact.__name__ for shape in packed.shapes])
print(repr(packed.module.__name__))
"""


def _compiled(scene, cache):
    result = subprocess.run([sys.executable, "-c", COMPILED, str(ROOT / "scenes" / scene)], capture_output=True,
                            text=True, cwd=ROOT, timeout=600, env={**os.environ, "NUMBA_CACHE_DIR": str(cache)})
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    shapes, module = eval(lines[-2]), eval(lines[-1])  # noqa: S307 - literals this test's own probe printed
    versions: dict[str, int] = {}
    for path in cache.glob(f"*/{module}.*.nbc"):
        function = path.name[len(module) + 1:].split("-")[0]
        versions[function] = versions.get(function, 0) + 1
    return shapes, versions


@pytest.mark.slow
@pytest.mark.parametrize("scene, shapes", [("rain.yaml", ["plane_contact"]),
                                           ("bat.yaml", ["plane_contact", "sphere_contact"])], ids=["plane", "moving-sphere"])
def test_a_scene_compiles_the_collision_pass_of_its_shapes_once_each(scene, shapes, tmp_path):
    """The collision pass is generated for the shapes a scene has, in registration order, and each
    of its functions compiles once (a moving collider takes a branch, not a second version)."""
    present, compiled = _compiled(scene, tmp_path)
    assert present == shapes
    expected = {"collide_moved", "_mark_moved", "_gather_moved"} | {f"_round{k}" for k in range(len(shapes))}
    assert expected <= compiled.keys(), f"{scene}: expected {sorted(expected)} compiled, got {compiled}"
    assert not any(f"_round{k}" in compiled for k in range(len(shapes), 4)), f"{scene}: a shape it lacks compiled"
    assert all(count == 1 for count in compiled.values()), f"{scene}: a function compiled twice: {compiled}"
