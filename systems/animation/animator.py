"""AnimatorSystem: every animator's clips sampled and mixed into its joints' local transforms."""

from __future__ import annotations

import numpy as np

from ecs_anim import System
from ecs_anim.components.animator import Animator
from ecs_anim.components.transform import ORIENTATION
from ecs_anim.components.transform_table import TransformTable
from ecs_anim.systems.animation import rotations as q_
from ecs_anim.systems.core import stages


class AnimatorSystem(System):
    """Writes the local translation, rotation (the orientation column) and scale of every
    animator's joints from its clips at the current time (docs/animation.md, "Blending").

    Stage KEYFRAMING, after KeyframingSystem and GltfAnimationSystem, before
    TransformPropagationSystem (set ANIMATION). Reads Animator, writes the TransformTable.

    Per joint, layer by layer from the rest pose: a layer's override clips mix by their weights
    (rotations: the normalised weighted sum of the quaternions, each on the shorter arc from the
    layer's first clip; translations and scales: the weighted mean); where the layer's weights
    sum to w < 1 the result is slerp(below, mix, w) (translations and scales lerped), else the
    mix replaces what is below. Then the layer's additive clips add their change from their
    first frame, scaled by weight (rotations: exp(sum w log(delta)) after the pose).

    Batched over every clip of every animator: at reset each clip's frames (only the joints it
    moves) are stacked in one array; a step computes each clip's frame and fraction (a loop over
    clips), gathers the two frames of every row at once, slerps them in one call and sums rows
    into (joint, layer) groups with bincount; the layers (a handful) are composed in a loop.
    """

    stage = stages.KEYFRAMING

    def __init__(self) -> None:
        self._clips: list = []
        self._table, self._version = None, -1

    def simulates(self) -> bool:
        return False  # a pose is a function of the clock's time alone (the clips' times and weights)

    def reset(self) -> None:
        animators = [(e, a) for e, a in self.query(Animator) if a.joints and a.clips]
        self._animators = animators
        self._clips = [clip for _, a in animators for clip in a.clips]
        self._entities = [e for _, a in animators for e in a.joints]
        self._table, self._version = None, -1
        if not self._clips:
            return
        offsets = np.cumsum([0] + [len(a.joints) for _, a in animators])
        layers = sorted({clip.layer for clip in self._clips})
        self._layers = layers
        rank = {layer: i for i, layer in enumerate(layers)}
        joint_count, layer_count = int(offsets[-1]), len(layers)
        self._joint_count = joint_count
        self._rest = tuple(np.concatenate([getattr(a, name) for _, a in animators])
                           for name in ("rest_translation", "rest_rotation", "rest_scale"))
        blocks_t, blocks_q, blocks_s = [], [], []
        base, size, stride, groups, additive = [], [], [], [], []
        row = 0
        for k, (_, animator) in enumerate(animators):
            for clip in animator.clips:
                joints = clip.joints
                blocks_t.append(clip.translation[:, joints].reshape(-1, 3))
                blocks_q.append(clip.rotation[:, joints].reshape(-1, 4))
                blocks_s.append(clip.scale[:, joints].reshape(-1, 3))
                base.append(row)
                size.append(len(joints))
                stride.append(len(joints) if len(clip.times) > 1 else 0)
                groups.append((offsets[k] + joints) * layer_count + rank[clip.layer])
                additive.append(np.full(len(joints), clip.blend == "additive"))
                row += len(clip.times) * len(joints)
        self._frames_t, self._frames_q, self._frames_s = (np.concatenate(b) for b in (blocks_t, blocks_q, blocks_s))
        size = np.array(size, dtype=np.int64)
        self._clip_of_row = np.repeat(np.arange(len(self._clips)), size)
        self._base_row = np.repeat(np.array(base, dtype=np.int64), size)
        self._row_stride = np.repeat(np.array(stride, dtype=np.int64), size)
        self._size_row = np.repeat(size, size)
        self._joint_in_clip = np.concatenate([np.arange(n) for n in size]) if len(size) else np.zeros(0, np.int64)
        groups = np.concatenate(groups).astype(np.int64)
        self._additive = np.concatenate(additive)
        self._group_count = joint_count * layer_count
        self._override_rows = np.flatnonzero(~self._additive)
        self._additive_rows = np.flatnonzero(self._additive)
        self._override_groups = groups[self._override_rows]
        self._additive_groups = groups[self._additive_rows]
        # the shorter arc: each override row is aligned with the first row of its (joint, layer)
        first = np.full(self._group_count, -1, dtype=np.int64)
        unique, at = np.unique(self._override_groups, return_index=True)
        first[unique] = at
        self._reference = first[self._override_groups]
        self._layer_has_additive = [bool(np.any(self._additive_groups % layer_count == i)) for i in range(layer_count)]
        self._times = [clip.times for clip in self._clips]
        self._constant = np.array([not hasattr(clip.weight, "evaluate") for clip in self._clips])
        self._weights = np.array([clip.weight if not hasattr(clip.weight, "evaluate") else 0.0 for clip in self._clips],
                                 dtype=np.float64)
        start, self._slices = 0, {}
        for entity, animator in animators:  # the overlay reads each animator's slice of the step's weights
            self._slices[entity] = slice(start, start + len(animator.clips))
            start += len(animator.clips)
        self._show_weights()
        self._curves = [i for i, c in enumerate(self._constant) if not c]

    def _show_weights(self) -> None:
        """Each animator's ``weights``: its clips' weights now, written in place into the
        components as they are now (a restored snapshot brings new ones); an array is made
        only where a component has none of its size yet (at a reset)."""
        for entity, animator in self.query(Animator):
            where = self._slices.get(entity)
            if where is None:
                continue
            now = self._weights[where]
            if animator.weights.shape == now.shape and animator.weights.base is None:
                animator.weights[:] = now
            else:
                animator.weights = now.copy()

    def process(self, dt: float) -> None:
        if not self._clips:
            return
        table = self.app.resource(TransformTable)
        if table is not self._table or table.version != self._version:
            self._rows = table.rows(self._entities)
            self._table, self._version = table, table.version
        t = self.app.clock.time
        clips, weights = self._clips, self._weights
        for i in self._curves:
            weights[i] = clips[i].weight_at(t)
        if self._curves:
            self._show_weights()
        frame = np.empty(len(clips), dtype=np.int64)
        fraction = np.empty(len(clips))
        for i, clip in enumerate(clips):  # a loop over clips: a few scalar operations each
            tau = clip.local_time(t)
            times = self._times[i]
            if len(times) == 1:
                frame[i], fraction[i] = 0, 0.0
                continue
            f = min(max(int(np.searchsorted(times, tau, side="right")) - 1, 0), len(times) - 2)
            frame[i], fraction[i] = f, min(max((tau - times[f]) / (times[f + 1] - times[f]), 0.0), 1.0)
        clip_of_row = self._clip_of_row
        first = self._base_row + frame[clip_of_row] * self._size_row + self._joint_in_clip
        second = first + self._row_stride
        u = fraction[clip_of_row]
        rotation = q_.slerp(self._frames_q[first], self._frames_q[second], u)
        u = u[:, None]
        translation = self._frames_t[first] * (1 - u) + self._frames_t[second] * u
        scale = self._frames_s[first] * (1 - u) + self._frames_s[second] * u
        w = weights[clip_of_row]
        rest_t, rest_q, rest_s = self._rest
        pose_t, pose_q, pose_s = rest_t.copy(), rest_q.copy(), rest_s.copy()
        n, layers = self._group_count, len(self._layers)
        if len(self._override_rows):
            rows, groups = self._override_rows, self._override_groups
            q = rotation[rows]
            reference = q[self._reference]
            signed = w[rows] * np.where(np.sum(q * reference, axis=1) < 0, -1.0, 1.0)
            total = np.bincount(groups, w[rows], minlength=n).reshape(-1, layers)
            sum_q = _sums(groups, q, signed, n).reshape(-1, layers, 4)
            sum_t = _sums(groups, translation[rows], w[rows], n).reshape(-1, layers, 3)
            sum_s = _sums(groups, scale[rows], w[rows], n).reshape(-1, layers, 3)
        if len(self._additive_rows):
            rows, groups = self._additive_rows, self._additive_groups
            add_q = _sums(groups, q_.log(rotation[rows]), w[rows], n).reshape(-1, layers, 3)
            add_t = _sums(groups, translation[rows], w[rows], n).reshape(-1, layers, 3)
            add_s = _sums(groups, np.log(np.abs(scale[rows]) + 1e-300), w[rows], n).reshape(-1, layers, 3)
        for layer in range(layers):
            if len(self._override_rows):
                weight = total[:, layer]
                has = np.flatnonzero(weight > 0)
                if len(has):
                    amount = np.minimum(weight[has], 1.0)
                    mix = q_.normalised(sum_q[has, layer])
                    pose_q[has] = q_.slerp(pose_q[has], mix, amount)
                    amount = amount[:, None]
                    mean = 1.0 / weight[has][:, None]
                    pose_t[has] += amount * (sum_t[has, layer] * mean - pose_t[has])
                    pose_s[has] += amount * (sum_s[has, layer] * mean - pose_s[has])
            if self._layer_has_additive[layer]:
                pose_q = q_.normalised(q_.product(pose_q, q_.exp(add_q[:, layer])))
                pose_t += add_t[:, layer]
                pose_s *= np.exp(add_s[:, layer])
        rows = self._rows
        table.trs[rows, 0] = pose_t
        table.trs[rows, 2] = pose_s
        table.column(ORIENTATION)[rows] = pose_q


def _sums(groups: np.ndarray, values: np.ndarray, weights: np.ndarray, count: int) -> np.ndarray:
    """(count, D): the weighted sum of the rows of ``values`` (R, D) in each group (R,)."""
    return np.stack([np.bincount(groups, values[:, d] * weights, minlength=count) for d in range(values.shape[1])], axis=1)
