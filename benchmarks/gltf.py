"""A 60-joint character as glTF against the same character driven by BVH.

    python benchmarks/gltf.py            # 60 joints, 4 s at 30 fps, 6000-vertex skin, 7 rounds
    python benchmarks/gltf.py --smoke    # a quick check that it runs

The BVH scene (a procedural 60-joint skeleton: spine, neck, head, arms with five three-joint
fingers, legs with toes; every joint turning smoothly; a skin of 6000 vertices with automatic
weights, kept to 4 influences) is exported with ``ecs-anim export`` to a .glb and imported back
with ``gltf:``: the same joints, mesh and weights, its rotations now quaternion keys.

Figures, each the median of interleaved rounds in one process (the machine is shared):
  import   : App().load of the glTF scene (read the file, build 60 node entities, a skin) and of
             the BVH scene (parse the file, convert the tracks, build 60 bone entities).
  step     : one fixed step of each App at mid-clip, and its animation system alone
             (GltfAnimationSystem: one sampler evaluation per group, slerp, quaternion -> Euler;
             KeyframingSystem: the BVH's linear Bezier splines), from ``App.profile``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ecs_anim import App
from ecs_anim.systems.skinning.bvh import Joint, Motion, format_bvh
from ecs_anim.systems.gltf.reader import read_gltf
from ecs_anim.systems.gltf.export import export_gltf

ZXY = ("Zrotation", "Xrotation", "Yrotation")


def skeleton() -> list[tuple[str, int, tuple]]:
    """(name, parent index, offset cm) of 60 joints: a humanoid with fingers and three-joint toes."""
    joints: list[tuple[str, int, tuple]] = [("Hips", -1, (0, 95, 0))]

    def add(name, parent, offset):
        joints.append((name, parent, offset))
        return len(joints) - 1

    spine = 0
    for k in range(4):
        spine = add(f"Spine{k}", spine, (0, 12, 0))
    head = add("Head", add("Neck", spine, (0, 10, 0)), (0, 10, 0))
    add("HeadTop", head, (0, 12, 0))
    for side, sx in (("Left", 1), ("Right", -1)):
        arm = add(f"{side}Shoulder", spine, (sx * 8, 6, 0))
        arm = add(f"{side}Arm", arm, (sx * 12, 0, 0))
        arm = add(f"{side}ArmTwist", arm, (sx * 13, 0, 0))
        arm = add(f"{side}ForeArm", arm, (sx * 13, 0, 0))
        hand = add(f"{side}Hand", arm, (sx * 24, 0, 0))
        for f in range(5):
            finger = add(f"{side}Finger{f}a", hand, (sx * 8, 0, (f - 2) * 2.0))
            finger = add(f"{side}Finger{f}b", finger, (sx * 3, 0, 0))
            add(f"{side}Finger{f}c", finger, (sx * 2.5, 0, 0))
        leg = add(f"{side}UpLeg", 0, (sx * 10, -5, 0))
        leg = add(f"{side}Leg", leg, (0, -42, 0))
        foot = add(f"{side}Foot", leg, (0, -42, 0))
        toe = add(f"{side}Toe", foot, (0, -6, 8))
        add(f"{side}ToeTip", add(f"{side}ToeMid", toe, (0, 0, 3)), (0, 0, 2))
    return joints


def motion(seconds: float, fps: int = 30, seed: int = 0) -> Motion:
    """Every joint turning by smooth sums of sines (up to 25 degrees); the root also moves."""
    rng = np.random.default_rng(seed)
    frames = int(seconds * fps) + 1
    t = np.arange(frames) / fps
    joints, columns = [], []
    for name, parent, offset in skeleton():
        channels = (("Xposition", "Yposition", "Zposition") if parent < 0 else ()) + ZXY
        joint = Joint(name=name, parent=parent, offset=np.array(offset, float), channels=channels,
                      channel_start=sum(len(j.channels) for j in joints))
        if parent >= 0:
            joints[parent].children.append(len(joints))
        joints.append(joint)
        if parent < 0:
            columns += [5 * np.sin(2 * t), 95 + 2 * np.sin(4 * t), np.zeros(frames)]
        for _ in range(3):
            a, w, p = rng.uniform(5, 25), rng.uniform(1, 4), rng.uniform(0, 2 * np.pi)
            columns.append(a * np.sin(w * t + p))
    for j in joints:  # leaves get end sites so their bones have a length
        if not j.children:
            j.end_sites.append(np.array([0.0, 3.0, 0.0]))
    return Motion(joints, 1.0 / fps, np.stack(columns, axis=1))


def bvh_scene(folder: Path, seconds: float, segments: int) -> Path:
    (folder / "char.bvh").write_text(format_bvh(motion(seconds)))
    names = ", ".join(f"char/{name}" for name, _, _ in skeleton())
    (folder / "bvh.yaml").write_text(f"""duration: {seconds}
entities:
  - name: char
    skeleton: {{bvh: char.bvh, scale: 0.01}}
    children:
      - name: body
        transform: {{translation: [0, 1.2, 0], scale: [0.9, 2.3, 0.6]}}
        mesh: {{primitive: sphere, radius: 0.5, segments: {segments}, rings: {segments}}}
        skin: {{bones: [{names}], max_distance: 0.3, max_influences: 4}}
""")
    return folder / "bvh.yaml"


def median_ms(samples) -> float:
    return 1e3 * float(np.median(samples))


def main(argv: list[str]) -> None:
    smoke = "--smoke" in argv
    seconds, segments, rounds, steps = (1.0, 12, 1, 5) if smoke else (4.0, 78, 7, 50)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        bvh_yaml = bvh_scene(folder, seconds, segments)
        export_gltf(App().load(bvh_yaml), folder / "char.glb", fps=30.0)
        (folder / "gltf.yaml").write_text(f"duration: {seconds}\nentities:\n  - name: char\n    gltf: {{file: char.glb}}\n")
        asset = read_gltf(folder / "char.glb")
        vertices = sum(len(p.positions) for m in asset.meshes for p in m)
        print(f"character: {len(asset.skins[0].joints)} joints, {vertices} skinned vertices, "
              f"{len(asset.animations[0].channels)} channels over {seconds:g} s "
              f"({(folder / 'char.glb').stat().st_size / 1e3:.0f} kB .glb)")
        loads = {"gltf": [], "bvh": [], "read": []}
        steps_ms = {"gltf": [], "bvh": []}
        systems = {"gltf": [], "bvh": []}
        for _ in range(rounds):  # interleaved: both see the same machine load
            for kind, path in (("gltf", folder / "gltf.yaml"), ("bvh", bvh_yaml)):
                start = time.perf_counter()
                app = App().load(path)  # a fresh App: nothing cached from the last round
                loads[kind].append(time.perf_counter() - start)
                app.advance_to(seconds / 2)
                app.profile = {}
                start = time.perf_counter()
                app.step(steps)
                steps_ms[kind].append((time.perf_counter() - start) / steps)
                animation = "GltfAnimationSystem" if kind == "gltf" else "KeyframingSystem"
                systems[kind].append(np.median(app.profile[animation]))
            start = time.perf_counter()
            read_gltf(folder / "char.glb")
            loads["read"].append(time.perf_counter() - start)
    print(f"{'':34s} {'glTF':>9s} {'BVH':>9s} {'glTF/BVH':>9s}")
    print(f"{'import (App.load) ms':34s} {median_ms(loads['gltf']):9.1f} {median_ms(loads['bvh']):9.1f} "
          f"{np.median(loads['gltf']) / np.median(loads['bvh']):9.2f}")
    print(f"{'  of which read_gltf ms':34s} {median_ms(loads['read']):9.1f}")
    print(f"{'step ms':34s} {median_ms(steps_ms['gltf']):9.3f} {median_ms(steps_ms['bvh']):9.3f} "
          f"{np.median(steps_ms['gltf']) / np.median(steps_ms['bvh']):9.2f}")
    print(f"{'animation system per step ms':34s} {median_ms(systems['gltf']):9.3f} {median_ms(systems['bvh']):9.3f} "
          f"{np.median(systems['gltf']) / np.median(systems['bvh']):9.2f}")


if __name__ == "__main__":
    main(sys.argv)
