"""Transform propagation: world = parent world @ local, through the whole hierarchy."""

from __future__ import annotations

from ecs_anim import Stage, System
from ecs_anim.components.transform import Transform


class TransformPropagationSystem(System):
    """Writes Transform.world for every entity, parents before children, every step.

    Stage KEYFRAMING, after KeyframingSystem; anything that reads world matrices in that
    stage (e.g. a collider that follows an animated entity) orders itself after this.
    """

    stage = Stage.KEYFRAMING

    def reset(self) -> None:
        # the hierarchy only changes when the world is rebuilt, so sort it once here
        by_depth = sorted((t for _, t in self.query(Transform)), key=lambda t: t.depth)
        parent_of = self.app.try_component
        self._order = [(t, None if t.parent is None else parent_of(t.parent, Transform)) for t in by_depth]

    def process(self, dt: float) -> None:
        for transform, parent in self._order:
            local = transform.local()
            transform.world = local if parent is None else parent.world @ local
