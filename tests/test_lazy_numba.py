"""Commands on a scene that needs no compiled kernel do not import numba (issue 16: its import
alone costs a second or two, and the collision kernels compile only when a collider acts)."""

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
@pytest.mark.parametrize("scene", ["robot_arm.yaml", "skin_box.yaml", "mocap.yaml"])
def test_a_scene_without_colliders_imports_no_numba(scene, command):
    assert _imported(command[0], ROOT / "scenes" / scene, *command[1:]) == "imported: []"


def test_a_scene_with_colliders_imports_the_collision_kernels():
    assert "numba" in _imported("inspect", ROOT / "scenes" / "collisions.yaml", "--time", "0.05")
