"""Generate scenes/character.glb: a small skinned, animated glTF character (CC0, made here).

A blocky robot of eight skinned parts on a 17-joint skeleton marching on the spot (the walk of
examples/make_walk_bvh.py at twice the cadence: 0.5 s strides, 2 s in all, looping). It is
built as an ecs-anim scene driven by that motion and written with ``ecs-anim export``'s glTF
writer, so the file holds an ordinary glTF skin (JOINTS_0/WEIGHTS_0, inverse bind matrices)
and a LINEAR quaternion animation that any glTF viewer plays.

    python examples/make_gltf_character.py            # writes scenes/character.glb
    python examples/make_gltf_character.py out.glb
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from make_walk_bvh import walk_motion

from ecs_anim import App
from ecs_anim.systems.skinning.bvh import format_bvh
from ecs_anim.systems.gltf.export import export_gltf

PARTS = [  # name, translation, mesh, colour, bones, reach (m): the torso from the hips to the neck,
    # the head on it, the soles on the floor (the walk is grounded: make_walk_bvh.ground)
    ("torso", (0, 1.195, 0), "{primitive: box, size: [0.36, 0.65, 0.24], subdivide: 2}", (0.85, 0.35, 0.1),
     ["Hips", "Spine", "Chest", "Neck"], 0.35),
    ("head", (0, 1.64, 0), "{primitive: box, size: [0.22, 0.24, 0.22], subdivide: 1}", (0.75, 0.75, 0.8),
     ["Neck", "Head"], 0.3),
    ("left_arm", (0.23, 1.175, 0), "{primitive: box, size: [0.1, 0.65, 0.1], subdivide: 2}", (0.75, 0.75, 0.8),
     ["LeftArm", "LeftForeArm", "LeftHand"], 0.15),
    ("right_arm", (-0.23, 1.175, 0), "{primitive: box, size: [0.1, 0.65, 0.1], subdivide: 2}", (0.75, 0.75, 0.8),
     ["RightArm", "RightForeArm", "RightHand"], 0.15),
    ("left_leg", (0.1, 0.47, 0), "{primitive: box, size: [0.14, 0.86, 0.15], subdivide: 2}", (0.3, 0.3, 0.35),
     ["LeftUpLeg", "LeftLeg"], 0.15),
    ("right_leg", (-0.1, 0.47, 0), "{primitive: box, size: [0.14, 0.86, 0.15], subdivide: 2}", (0.3, 0.3, 0.35),
     ["RightUpLeg", "RightLeg"], 0.15),
    ("left_foot", (0.1, 0.035, 0.04), "{primitive: box, size: [0.12, 0.07, 0.24], subdivide: 1}", (0.85, 0.35, 0.1),
     ["LeftLeg", "LeftFoot"], 0.1),
    ("right_foot", (-0.1, 0.035, 0.04), "{primitive: box, size: [0.12, 0.07, 0.24], subdivide: 1}", (0.85, 0.35, 0.1),
     ["RightLeg", "RightFoot"], 0.1),
]


def character_scene(bvh_name: str) -> str:
    lines = ["duration: 2", "entities:", "  - name: robot",
             f"    skeleton: {{bvh: {bvh_name}, scale: 0.01, bone_size: 0.02}}", "    children:"]
    for name, at, mesh, colour, bones, reach in PARTS:
        lines += [f"      - name: {name}", f"        transform: {{translation: {list(at)}}}", f"        mesh: {mesh}",
                  f"        material: {{color: {list(colour)}, shininess: 48}}",
                  f"        skin: {{bones: [{', '.join('robot/' + b for b in bones)}], max_distance: {reach}}}"]
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> None:
    out = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent.parent / "scenes" / "character.glb"
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "march.bvh").write_text(format_bvh(walk_motion(cycle=0.5, fade=0.75)), encoding="utf-8")
        (Path(folder) / "robot.yaml").write_text(character_scene("march.bvh"), encoding="utf-8")
        report = export_gltf(App().load(Path(folder) / "robot.yaml"), out, fps=30.0)
    print(f"wrote {out}: {report.nodes} nodes, {report.skins} skins, {report.sampled + report.exact} channels")


if __name__ == "__main__":
    main(sys.argv)
