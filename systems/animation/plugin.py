"""The animation plugin: the ``animator:`` and ``ik:`` keys, their systems, the overlay's lines."""

from __future__ import annotations

from ecs_anim import App, Plugin, SystemSet
from ecs_anim.components.animator import Animator
from ecs_anim.components.ik import IK
from ecs_anim.systems.animation.animator import AnimatorSystem
from ecs_anim.systems.animation.clips import animator_from_yaml
from ecs_anim.systems.animation.ik import IKSystem
from ecs_anim.systems.core.keyframing import KeyframingSystem
from ecs_anim.systems.core.plugin import PROPAGATION
from ecs_anim.systems.gltf.animation import GltfAnimationSystem

ANIMATION = SystemSet("animation")
"""Stage KEYFRAMING, after keyframing and glTF animation, before PROPAGATION: animators write
their joints' local transforms (AnimatorSystem). A system that edits a character's local pose
by hand orders itself after it."""

IK_SET = SystemSet("ik")
"""Stage KEYFRAMING, after PROPAGATION: chains bent to their targets, world matrices below them
updated (IKSystem). Anything in KEYFRAMING that reads a character's final world matrices (a
prop held in a hand) orders itself after it; the skinning stage comes later anyway."""


def animator_summary(animator: Animator) -> str:
    return f"{len(animator.joints)} joints, " + ", ".join(
        f"{clip.name} {w:.2f}" for clip, w in zip(animator.clips, animator.weights))


def overlay_lines(app) -> list[str]:
    """One line per animator: its entity, then each clip and its weight now (play's overlay)."""
    lines = []
    for entity, animator in app.query(Animator):
        if animator.clips:
            clips = "  ".join(f"{clip.name} {w:.2f}" + (" +" if clip.blend == "additive" else "")
                              for clip, w in zip(animator.clips, animator.weights))
            lines.append(f"{app.name_of.get(entity, entity)}: {clips}")
    return lines


class AnimationPlugin(Plugin):
    name = "animation"

    def build(self, app: App) -> None:
        app.add_component("animator", Animator, build=animator_from_yaml)
        app.add_component("ik", IK)
        app.add_system(AnimatorSystem(), in_set=ANIMATION, after=(KeyframingSystem, GltfAnimationSystem),
                       before=PROPAGATION)
        app.add_system(IKSystem(), in_set=IK_SET, after=PROPAGATION)
        app.add_inspector(Animator, None, lambda a: {"clips": [c.name for c in a.clips], "weights": a.weights.tolist()},
                          animator_summary)
        from ecs_anim.systems.render.overlay import STATUS_LINES

        app.register(STATUS_LINES, "animator", overlay_lines)
