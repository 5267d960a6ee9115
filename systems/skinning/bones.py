"""Bone animation: each bone's box matrix, its inverse and normal matrix, from the hierarchy."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ecs_anim import System, math3d
from ecs_anim.components.bone import Bone
from ecs_anim.components.skin import Skin
from ecs_anim.components.transform import ORIENTATION, Transform
from ecs_anim.components.transform_table import TransformTable
from ecs_anim.systems.core import stages


@dataclass(slots=True)
class BoneSpaces:
    """The inverses BoneSystem computes each step for SkinningSystem (a typed resource).

    world_inverse : entity -> (4, 4) float64, the inverse world matrix of each bone, skinned
                    entity and their ancestors, from inverse factors (infinite where a scale is 0)
    skin_space    : skin entity -> bone entity -> (G, G^-1), (4, 4) float64 each, the bone's box
                    in skin space for bones below their skin (BoneSystem's docstring)
    """

    world_inverse: dict = field(default_factory=dict)
    skin_space: dict = field(default_factory=dict)


class BoneSystem(System):
    """Writes Bone.m = Transform.world @ S(size), Bone.m_inv and Bone.nm every step, and the
    pose (m0, m0_inv, nm0_inv) on the first evaluation after each (re)build, at time 0; a bone
    with ``Bone.rest`` takes its rest values instead of its Transform's in that pose (and so do
    the bones below it, through their parents).

    Stage SKINNING, before SkinningSystem. KEYFRAMING has already applied the bones'
    Variations and propagated world matrices; the local factors are gathered from the App's
    TransformTable columns (one fancy index per column). Inverses come from the inverse factors of
    every transform up the hierarchy, never from a general matrix inverse; they are kept
    in the BoneSpaces resource's ``world_inverse`` (entity -> (4, 4)) for bones, skinned
    entities and their ancestors (infinite where a scale is 0).

    Its ``skin_space`` (skin entity -> bone entity -> (G, G^-1)) holds, for each bone that
    descends from its skin's entity (a rig below its mesh), the bone's box in skin space
    G = L_1 ... L_b S(size), the product of the local matrices from the skin down to the bone,
    and its inverse from the inverse factors. It never goes through the skin's world matrix,
    so it stays finite when the skin (or an ancestor) is scaled to 0, where W_s^-1 M_b is not.
    """

    stage = stages.SKINNING

    def simulates(self) -> bool:
        return False  # a function of the clock's time alone: evaluated at any time without steps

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
        self._table, self._version = None, -1  # the table rows of _entities, found on the first step
        self._transforms = [chain[e] for e in order]
        # quaternion joints (orientation) are known once the world is built: look once, not per step
        self._quaternion_joints = any(t.orientation is not None for t in self._transforms)
        self._parents = [index.get(chain[e].parent, -1) for e in order]
        self._bones = [(index[e], bone, chain[e]) for e, bone in self.query(Bone) if e in index]
        self._has_rest = any(bone.rest is not None for _, bone, _ in self._bones)
        # per skin: its descendant bones, each with the chain rows from below the skin down to it
        self._skin_paths: dict[int, list[tuple[int, Bone, list[int]]]] = {}
        for skin_entity, skin in self.query(Skin):
            paths = []
            for b in skin.bones:
                bone = try_component(b, Bone)
                path, e = [], b
                while e is not None and e != skin_entity and e in chain:
                    path.append(index[e])
                    e = chain[e].parent
                if bone is not None and e == skin_entity:
                    paths.append((b, bone, path[::-1]))
            if paths:
                self._skin_paths[skin_entity] = paths
        self.app.insert_resource(BoneSpaces())
        self._pose_pending = True

    def process(self, dt: float) -> None:
        if not self._entities:
            return
        table = self.app.resource(TransformTable)
        if table is not self._table or table.version != self._version:  # rows moved: find them again
            self._rows = table.rows(self._entities)
            self._table, self._version = table, table.version
        rows = self._rows
        factors = (table.translation[rows], table.rotation[rows], table.scale[rows])
        quaternions = None  # bones whose rotation is a quaternion (orientation, NaN on Euler rows)
        if self._quaternion_joints:
            quaternions = table.column(ORIENTATION)[rows]
        moved = (factors[0], quaternions, factors[2])
        with np.errstate(divide="ignore", invalid="ignore"):  # a zero scale: infinite, see skin_space
            local_inverse = math3d.with_orientations(math3d.compose_inverse(*factors), *moved, inverse=True)
        spaces = self.app.resource(BoneSpaces)
        if self._skin_paths:
            local = math3d.with_orientations(math3d.compose(*factors), *moved)
            spaces.skin_space = self._in_skin_space(local, local_inverse)
        world_inverse = local_inverse  # parents come first, so each row is final when read
        with np.errstate(invalid="ignore"):
            for i, p in enumerate(self._parents):
                if p >= 0:
                    world_inverse[i] = local_inverse[i] @ world_inverse[p]
        spaces.world_inverse = dict(zip(self._entities, world_inverse))
        pose = self._rest_pose(factors) if self._pose_pending and self._has_rest else None
        for i, bone, transform in self._bones:
            m = transform.world.copy()
            m[:, :3] *= bone.size  # world @ S(size)
            m_inv = world_inverse[i].copy()
            m_inv[:3] /= bone.size[:, None]  # S(1/size) @ world^-1
            bone.m, bone.m_inv, bone.nm = m, m_inv, m_inv[:3, :3].T.copy()
            if self._pose_pending:
                if pose is not None:
                    m, m_inv = pose[0][i].copy(), pose[1][i].copy()
                    m[:, :3] *= bone.size
                    m_inv[:3] /= bone.size[:, None]
                bone.m0, bone.m0_inv, bone.nm0_inv = m.copy(), m_inv.copy(), m[:3, :3].T.copy()
        self._pose_pending = False

    def _rest_pose(self, factors) -> tuple[np.ndarray, np.ndarray]:
        """World matrices (and inverses) of the chain with every ``Bone.rest`` in place of the
        Transform's values: the pose of skins bound to a skeleton's rest."""
        translations, rotations, scales = (f.copy() for f in factors)
        for i, bone, _ in self._bones:
            if bone.rest is not None:
                translations[i], rotations[i] = bone.rest
                scales[i] = 1.0
        local = math3d.compose(translations, rotations, scales)
        with np.errstate(divide="ignore", invalid="ignore"):
            local_inverse = math3d.compose_inverse(translations, rotations, scales)
            for i, p in enumerate(self._parents):
                if p >= 0:
                    local[i] = local[p] @ local[i]
                    local_inverse[i] = local_inverse[i] @ local_inverse[p]
        return local, local_inverse

    def _in_skin_space(self, local: np.ndarray, local_inverse: np.ndarray) -> dict:
        """skin_space for this step: products of the chain's local matrices (and inverses)."""
        out = {}
        for skin_entity, paths in self._skin_paths.items():
            pairs, below = {}, {}  # below: chain row -> its matrix in skin space, and the inverse
            for b, bone, path in paths:
                g, g_inv = np.eye(4), np.eye(4)
                for row in path:  # a row has one path from the skin: computed once per skin
                    if row not in below:
                        below[row] = (g @ local[row], local_inverse[row] @ g_inv)
                    g, g_inv = below[row]
                g = g.copy()
                g[:, :3] *= bone.size  # G S(size)
                g_inv = g_inv.copy()
                g_inv[:3] /= bone.size[:, None]  # S(1/size) G^-1
                pairs[b] = (g, g_inv)
            out[skin_entity] = pairs
        return out
