"""Generate scenes/walk.bvh: a small procedural walk cycle at 30 frames per second.

Frame 0 is the rest pose (standing straight, arms down), which is the pose skins are bound
in; the stride fades in over 0.5 s, one 1 s stride follows, and it fades out over 0.5 s back
to the rest pose, so the 2 s clip loops without a jump.

The figure is about 1.7 m tall, in centimetres (load it with ``scale: 0.01``), facing +z,
walking on the spot, the stance foot's sole on y = 0 in every frame (``ground``). Joints use several channel orders on purpose (ZXY like most capture
files, and XYZ, YXZ, ZYX, XZY), so the shipped file exercises every path of the reader.

    python examples/make_walk_bvh.py            # writes scenes/walk.bvh
    python examples/make_walk_bvh.py out.bvh
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ecs_anim.systems.skinning.bvh import Joint, Motion, format_bvh

FPS = 30
CYCLE = 1.0  # seconds per stride (two steps)
FADE = 0.5  # seconds to fade the stride in, and out again
ZXY = ("Zrotation", "Xrotation", "Yrotation")

# name, parent, offset (cm), channels, end site offset or None
SKELETON = [
    ("Hips", None, (0, 0, 0), ("Xposition", "Yposition", "Zposition") + ZXY, None),
    ("Spine", "Hips", (0, 10, 0), ZXY, None),
    ("Chest", "Spine", (0, 25, 0), ("Xrotation", "Yrotation", "Zrotation"), None),
    ("Neck", "Chest", (0, 22, 0), ZXY, None),
    ("Head", "Neck", (0, 8, 0), ("Yrotation", "Xrotation", "Zrotation"), (0, 20, 0)),
    ("LeftArm", "Chest", (22, 18, 0), ("Zrotation", "Yrotation", "Xrotation"), None),
    ("LeftForeArm", "LeftArm", (0, -28, 0), ("Xrotation", "Zrotation", "Yrotation"), None),
    ("LeftHand", "LeftForeArm", (0, -25, 0), ZXY, (0, -10, 0)),
    ("RightArm", "Chest", (-22, 18, 0), ("Zrotation", "Yrotation", "Xrotation"), None),
    ("RightForeArm", "RightArm", (0, -28, 0), ("Xrotation", "Zrotation", "Yrotation"), None),
    ("RightHand", "RightForeArm", (0, -25, 0), ZXY, (0, -10, 0)),
    ("LeftUpLeg", "Hips", (10, -6, 0), ZXY, None),
    ("LeftLeg", "LeftUpLeg", (0, -42, 0), ZXY, None),
    ("LeftFoot", "LeftLeg", (0, -42, 0), ("Xrotation", "Zrotation", "Yrotation"), (0, -6, 14)),
    ("RightUpLeg", "Hips", (-10, -6, 0), ZXY, None),
    ("RightLeg", "RightUpLeg", (0, -42, 0), ZXY, None),
    ("RightFoot", "RightLeg", (0, -42, 0), ("Xrotation", "Zrotation", "Yrotation"), (0, -6, 14)),
]


def pose(phase: np.ndarray, amount: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """Channel values (degrees, centimetres) per joint at stride phases (radians, F), each
    deviation from the rest pose scaled by ``amount`` (F,) in [0, 1]."""
    s, c, e = np.sin(phase), np.cos(phase), amount
    # A leg hangs along -y, so a negative x rotation swings its foot forward (+z).
    knee = lambda swing: 5.0 + 40.0 * np.maximum(0.0, swing) ** 2  # noqa: E731 - bends in the swing
    return {
        "Hips": {"Xposition": e * 2.0 * s, "Yposition": 95.0 + e * (2.0 * np.cos(2 * phase) - 3.0),
                 "Xrotation": e * 2.0, "Yrotation": e * 6.0 * s, "Zrotation": e * 3.0 * s},
        "Spine": {"Yrotation": e * -4.0 * s, "Xrotation": e * 3.0},
        "Chest": {"Yrotation": e * -4.0 * s, "Zrotation": e * -2.0 * s},
        "Neck": {"Yrotation": e * 4.0 * s},
        "Head": {"Xrotation": e * 2.0 * np.sin(2 * phase), "Yrotation": e * 2.0 * s},
        "LeftArm": {"Xrotation": e * 20.0 * s, "Zrotation": e * 6.0},
        "LeftForeArm": {"Xrotation": e * -(15.0 + 12.0 * np.maximum(0.0, -s))},
        "RightArm": {"Xrotation": e * -20.0 * s, "Zrotation": e * -6.0},
        "RightForeArm": {"Xrotation": e * -(15.0 + 12.0 * np.maximum(0.0, s))},
        "LeftUpLeg": {"Xrotation": e * -25.0 * s},
        "LeftLeg": {"Xrotation": e * knee(c)},
        "LeftFoot": {"Xrotation": e * (-0.3 * knee(c) + 5.0 * s)},
        "RightUpLeg": {"Xrotation": e * 25.0 * s},
        "RightLeg": {"Xrotation": e * knee(-c)},
        "RightFoot": {"Xrotation": e * (-0.3 * knee(-c) - 5.0 * s)},
    }


def walk_motion(fps: int = FPS, cycle: float = CYCLE, fade: float = FADE) -> Motion:
    """The walk as a Motion of round((cycle + 2 fade) fps) + 1 frames; first and last are the rest pose."""
    frames = int(round((cycle + 2 * fade) * fps)) + 1
    t = np.arange(frames) / fps
    total = cycle + 2 * fade
    phase = 2.0 * np.pi * (t - fade) / cycle  # the stride keeps moving while it fades
    ramp = np.clip(np.minimum(t, total - t) / fade, 0.0, 1.0)
    amount = ramp * ramp * (3.0 - 2.0 * ramp)  # smoothstep
    values_by_joint = pose(phase, amount)
    joints: list[Joint] = []
    index: dict[str, int] = {}
    columns = []
    for name, parent, offset, channels, end in SKELETON:
        joint = Joint(name=name, parent=index[parent] if parent else -1, offset=np.array(offset, float),
                      channels=channels, channel_start=sum(len(j.channels) for j in joints),
                      end_sites=[np.array(end, float)] if end else [])
        if parent:
            joints[index[parent]].children.append(len(joints))
        index[name] = len(joints)
        joints.append(joint)
        values = values_by_joint.get(name, {})
        columns += [values.get(ch, np.zeros(frames)) for ch in channels]
    return ground(Motion(joints, 1.0 / fps, np.stack(columns, axis=1)))


SOLE = np.array([[x, -6.0, z] for x in (-5.0, 5.0) for z in (-7.0, 15.0)])
"""cm, in each foot joint's frame: the corners of the sole, 6 cm below the ankle (the end site's
height), heel 7 cm behind it, toe 15 cm ahead; the scenes' foot boxes have their bottom there."""


def ground(motion: Motion) -> Motion:
    """The root raised or lowered in every frame so the lower sole of the two touches y = 0:
    the stance foot stands on the floor all through the stride, neither sinking into it nor
    floating (a capture cleaned up by "grounding the root"; no joint angle changes, so this is
    not IK: the swing foot goes where its angles take it)."""
    world = motion.world_matrices()
    lowest = np.full(motion.frames, np.inf)
    for foot in ("LeftFoot", "RightFoot"):
        m = world[:, motion.joint(foot)]
        sole = m[:, 1, :3] @ SOLE.T + m[:, 1, 3:4]  # (F, 4): the corners' heights
        lowest = np.minimum(lowest, sole.min(axis=1))
    hips = motion.joints[motion.joint("Hips")]
    motion.values[:, hips.channel_start + hips.channels.index("Yposition")] -= lowest
    return motion


def main(argv: list[str]) -> None:
    out = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent.parent / "scenes" / "walk.bvh"
    out.write_text(format_bvh(walk_motion()), encoding="utf-8")
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv)
