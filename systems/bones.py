"""Bone animation: each bone's box matrix, its inverse and normal matrix, from the hierarchy."""

from __future__ import annotations

import numpy as np

from ecs_anim import Stage, System, math3d
from ecs_anim.components.bone import Bone
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import Transform


class BoneSystem(System):
    """Writes Bone.m = Transform.world @ S(size), Bone.m_inv and Bone.nm every step, and the
    pose (m0, m0_inv, nm0_inv) on the first evaluation after each (re)build, at time 0.

    Stage SKINNING, before SkinningSystem. KEYFRAMING has already applied the bones'
    Variations and propagated world matrices. Inverses come from the inverse factors of
    every transform up the hierarchy, never from a general matrix inverse; they are kept
    in ``world_inverse`` (entity -> (4, 4)) for bones, skinned entities and their ancestors.
    """

    stage = Stage.SKINNING

    def reset(self) -> None:
        try_component = self.app.try_component
        wanted = [e for e, _ in self.query(Bone)] + [e for e, _ in self.query(Skin)]
        chain: dict[int, Transform] = {}
        for entity in wanted:
            while entity is not None and entity not in chain:
                transform = try_component(entity, Transform)
                if transform is None:
                    break
                chain[entity] = transform
                entity = transform.parent
        order = sorted(chain, key=lambda e: chain[e].depth)
        index = {e: i for i, e in enumerate(order)}
        self._entities = order
        self._transforms = [chain[e] for e in order]
        self._parents = [index.get(chain[e].parent, -1) for e in order]
        self._bones = [(index[e], bone, chain[e]) for e, bone in self.query(Bone) if e in index]
        self.world_inverse: dict[int, np.ndarray] = {}
        self._pose_pending = True

    def process(self, dt: float) -> None:
        if not self._entities:
            return
        transforms = self._transforms
        local_inverse = math3d.compose_inverse(
            np.array([t.translation for t in transforms]),
            np.array([t.rotation for t in transforms]),
            np.array([t.scale for t in transforms]),
        )
        world_inverse = local_inverse  # parents come first, so each row is final when read
        for i, p in enumerate(self._parents):
            if p >= 0:
                world_inverse[i] = local_inverse[i] @ world_inverse[p]
        self.world_inverse = dict(zip(self._entities, world_inverse))
        for i, bone, transform in self._bones:
            m = transform.world.copy()
            m[:, :3] *= bone.size  # world @ S(size)
            m_inv = world_inverse[i].copy()
            m_inv[:3] /= bone.size[:, None]  # S(1/size) @ world^-1
            bone.m, bone.m_inv, bone.nm = m, m_inv, m_inv[:3, :3].T.copy()
            if self._pose_pending:
                bone.m0, bone.m0_inv, bone.nm0_inv = m.copy(), m_inv.copy(), m[:3, :3].T.copy()
        self._pose_pending = False
