"""Generate scenes/wave.bvh: a right-hand wave recorded on a skeleton unlike the shipped character's.

Made here (ours, CC0 like the other generated assets). The skeleton is named as the CMU motion
library's Poser/Daz conversion names it (hip, abdomen, chest, lShldr, rForeArm, lThigh, ...),
is 8 % taller than scenes/character.glb's robot, and rests in a T-pose (arms straight out
along x) where the robot's arms hang down, so playing it on the robot needs every part of
retargeting: the CMU names, the rest-pose difference and the hip-height scale
(docs/animation.md). The right arm is raised 50 degrees above the horizontal, the forearm
bent up and swinging from the elbow twice a second; the rest of the body holds the T-pose.
2 s at 30 frames per second, in centimetres; it loops.

    python examples/make_wave_bvh.py            # writes scenes/wave.bvh
    python examples/make_wave_bvh.py out.bvh
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ecs_anim.systems.skinning.bvh import Joint, Motion, format_bvh

FPS = 30
SECONDS = 2.0
ZXY = ("Zrotation", "Xrotation", "Yrotation")
POSITION = ("Xposition", "Yposition", "Zposition")
K = 1.08  # taller than the robot

# name, parent, offset (cm), end site or None
SKELETON = [
    ("hip", None, (0, 0, 0), None),
    ("abdomen", "hip", (0, 11, 0), None),
    ("chest", "abdomen", (0, 26, 0), None),
    ("neck", "chest", (0, 24, 0), None),
    ("head", "neck", (0, 9, 0), (0, 21, 0)),
    ("lCollar", "chest", (4, 19, 0), None),
    ("lShldr", "lCollar", (19, 0, 0), None),
    ("lForeArm", "lShldr", (30, 0, 0), None),
    ("lHand", "lForeArm", (27, 0, 0), (11, 0, 0)),
    ("rCollar", "chest", (-4, 19, 0), None),
    ("rShldr", "rCollar", (-19, 0, 0), None),
    ("rForeArm", "rShldr", (-30, 0, 0), None),
    ("rHand", "rForeArm", (-27, 0, 0), (-11, 0, 0)),
    ("lThigh", "hip", (11, -6, 0), None),
    ("lShin", "lThigh", (0, -45, 0), None),
    ("lFoot", "lShin", (0, -45, 0), (0, -6, 15)),
    ("rThigh", "hip", (-11, -6, 0), None),
    ("rShin", "rThigh", (0, -45, 0), None),
    ("rFoot", "rShin", (0, -45, 0), (0, -6, 15)),
]
HIP_HEIGHT = 96.0 * K  # cm: hips above the ankles (6 + 45 + 45)


def wave_motion(fps: int = FPS, seconds: float = SECONDS) -> Motion:
    frames = int(round(seconds * fps)) + 1  # the last frame repeats the first: it loops
    t = np.arange(frames) / fps
    swing = np.sin(2 * np.pi * 2.0 * t)  # twice a second
    # the right arm points along -x: a negative z rotation lifts it (towards +y)
    channels = {
        "hip": {"Yposition": np.full(frames, HIP_HEIGHT)},
        "rShldr": {"Zrotation": np.full(frames, -50.0), "Yrotation": np.full(frames, -10.0)},
        "rForeArm": {"Zrotation": -60.0 - 25.0 * swing},
        "rHand": {"Zrotation": -10.0 * swing},
        "head": {"Yrotation": np.full(frames, -10.0)},
    }
    joints: list[Joint] = []
    index: dict[str, int] = {}
    columns = []
    for name, parent, offset, end in SKELETON:
        own = POSITION + ZXY if parent is None else ZXY
        joint = Joint(name=name, parent=index[parent] if parent else -1, offset=np.array(offset, float) * K,
                      channels=own, channel_start=sum(len(j.channels) for j in joints),
                      end_sites=[np.array(end, float) * K] if end else [])
        if parent:
            joints[index[parent]].children.append(len(joints))
        index[name] = len(joints)
        joints.append(joint)
        columns += [channels.get(name, {}).get(ch, np.zeros(frames)) for ch in own]
    return Motion(joints, 1.0 / fps, np.stack(columns, axis=1))


def main(argv: list[str]) -> None:
    out = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent.parent / "scenes" / "wave.bvh"
    out.write_text(format_bvh(wave_motion(), digits=3), encoding="utf-8")
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv)
