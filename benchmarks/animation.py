"""Characters with two blended clips and four IK chains against the same characters playing one clip.

    python benchmarks/animation.py            # 100 characters of 60 joints, 7 interleaved rounds of 10 steps
    python benchmarks/animation.py --smoke    # 3 characters, a quick check that it runs

The character is benchmarks/gltf.py's: a 60-joint humanoid (spine, neck, head, arms with five
three-joint fingers, legs with toes) whose BVH motion turns every joint, exported to a .glb
with a small skin (a sphere of 17 x 17 segments, 4 influences per vertex). Two scenes of N
copies on a grid, stepped at mid-clip:

  plain    : each plays the file's animation (GltfAnimationSystem), nothing else;
  animated : each has an animator of two clips of that file (the second 1.3 s on, 10 % faster)
             crossfading by weight keys, and ik: of four chains: both legs two-bone with foot
             IK on the floor, both arms FABRIK (4 bones) reaching for points.

Printed: the median step of each (ms), their ratio (the cost blending and IK add to a step),
and the animated scene's AnimatorSystem and IKSystem per step, from ``App.profile``. Each
figure is the median over interleaved rounds in one process (the machine is shared).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gltf import bvh_scene  # noqa: E402  (benchmarks/gltf.py: the 60-joint character)

from ecs_anim import App  # noqa: E402
from ecs_anim.systems.gltf.export import export_gltf  # noqa: E402

ARMS = "{bones: [%sArm, %sArmTwist, %sForeArm, %sHand], solver: fabrik, target: [%g, 1.1, 0.35], iterations: 16, tolerance: 1e-5}"


def scenes(folder: Path, count: int) -> tuple[Path, Path]:
    export_gltf(App().load(bvh_scene(folder, 4.0, 17)), folder / "char.glb", fps=30.0)
    side = int(np.ceil(np.sqrt(count)))
    plain, animated = ["duration: 4", "entities:"], ["duration: 4", "entities:"]
    for k in range(count):
        at = [1.2 * (k % side), 0, 1.2 * (k // side)]
        plain += [f"  - name: c{k}", f"    transform: {{translation: {at}}}", "    gltf: {file: char.glb}"]
        animated += [
            f"  - name: c{k}", f"    transform: {{translation: {at}}}", "    gltf: {file: char.glb, animation: null}",
            "    animator:", "      clips:",
            "        - {name: a, gltf: 0, weight: {keys: [[1, 1], [3, 0]], interpolation: linear}}",
            "        - {name: b, gltf: 0, offset: 1.3, speed: 1.1, weight: {keys: [[1, 0], [3, 1]], interpolation: linear}}",
            "    ik:",
            "      - {bones: [LeftUpLeg, LeftLeg, LeftFoot], floor: 0}",
            "      - {bones: [RightUpLeg, RightLeg, RightFoot], floor: 0}",
            "      - " + ARMS % ("Left", "Left", "Left", "Left", 0.45),
            "      - " + ARMS % ("Right", "Right", "Right", "Right", -0.45),
        ]
    (folder / "plain.yaml").write_text("\n".join(plain) + "\n")
    (folder / "animated.yaml").write_text("\n".join(animated) + "\n")
    return folder / "plain.yaml", folder / "animated.yaml"


def main(argv: list[str]) -> None:
    smoke = "--smoke" in argv
    count, rounds, steps = (3, 1, 3) if smoke else (100, 7, 10)
    with tempfile.TemporaryDirectory() as tmp:
        plain_path, animated_path = scenes(Path(tmp), count)
        apps = {"plain": App().load(plain_path), "animated": App().load(animated_path)}
        joints = sum(1 for _ in apps["plain"].query(__import__("ecs_anim.components.bone", fromlist=["Bone"]).Bone))
        print(f"{count} characters, {joints // count} joints each; animated: 2 clips and 4 IK chains each")
        step_ms = {name: [] for name in apps}
        systems = {"AnimatorSystem": [], "IKSystem": []}
        for app in apps.values():
            app.advance_to(2.0)  # mid-clip, mid-crossfade; the rounds step on from there
        for _ in range(rounds):  # interleaved: both see the same machine load
            for name, app in apps.items():
                app.profile = {}
                start = time.perf_counter()
                app.step(steps)
                step_ms[name].append(1e3 * (time.perf_counter() - start) / steps)
                if name == "animated":
                    for system in systems:
                        systems[system].append(1e3 * float(np.median(app.profile[system])))
        plain, animated = (float(np.median(step_ms[n])) for n in ("plain", "animated"))
        print(f"{'plain step ms (one glTF clip)':40s} {plain:9.2f}")
        print(f"{'animated step ms (2 clips, 4 IK chains)':40s} {animated:9.2f}")
        print(f"{'ratio animated / plain':40s} {animated / plain:9.3f}")
        for system, samples in systems.items():
            print(f"{'  ' + system + ' ms':40s} {float(np.median(samples)):9.2f}")


if __name__ == "__main__":
    main(sys.argv)
