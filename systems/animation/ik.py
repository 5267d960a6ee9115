"""Inverse kinematics: two-bone and FABRIK solvers on arrays of chains, and IKSystem."""

from __future__ import annotations

import numpy as np

from ecs_anim import System, math3d
from ecs_anim.components.ik import IK
from ecs_anim.components.transform import ORIENTATION, Transform
from ecs_anim.components.transform_table import TransformTable
from ecs_anim.systems.animation import rotations as q_
from ecs_anim.systems.core import stages


LEVEL_RANGE = 3.0
"""``end: level``: the end is fully level at ``height`` above the floor and not at all from
LEVEL_RANGE heights above that (a foot flattens as it comes down to land)."""


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def solve_two_bone(a, b, c, target, pole=None, bend=None):
    """New positions (N, 3) of the middle and end joints of N chains a -> b -> c (each (N, 3))
    reaching for ``target`` (N, 3), bending in the plane through a, the target and ``pole``
    (N, 3; default: the current middle joint b; where that plane is undefined, ``bend``, a
    direction (N, 3)). Bone lengths are kept; an unreachable target gives the chain straight
    towards it (or folded as far as it goes, for one too close).

    By the law of cosines, with l1 = |b - a|, l2 = |c - b| and d = |target - a| clamped to
    [|l1 - l2|, l1 + l2]: the middle joint is at a + l1 (cos A u + sin A v), cos A =
    (l1^2 + d^2 - l2^2) / (2 l1 d), u the unit direction to the target, v the unit pole
    direction perpendicular to u; the end at a + d u."""
    l1 = np.linalg.norm(b - a, axis=-1)
    l2 = np.linalg.norm(c - b, axis=-1)
    to_target = target - a
    distance = np.linalg.norm(to_target, axis=-1)
    u = np.where(distance[:, None] > 1e-12, to_target / np.maximum(distance, 1e-300)[:, None], _unit(c - a))
    d = np.clip(distance, np.abs(l1 - l2), l1 + l2)
    towards = (b if pole is None else pole) - a
    v = towards - u * np.sum(towards * u, axis=-1, keepdims=True)
    if bend is not None:
        flat = np.linalg.norm(v, axis=-1) < 1e-6 * np.maximum(l1, 1e-12)
        if np.any(flat):
            hint = bend - u * np.sum(bend * u, axis=-1, keepdims=True)
            v = np.where(flat[:, None], hint, v)
    v = _unit(v)
    cos_a = np.clip((l1 * l1 + d * d - l2 * l2) / np.maximum(2 * l1 * d, 1e-300), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a * cos_a)
    middle = a + l1[:, None] * (cos_a[:, None] * u + sin_a[:, None] * v)
    end = a + d[:, None] * u
    return middle, end


def solve_fabrik(points, target, iterations: int = 32, tolerance: float = 1e-6):
    """FABRIK (Aristidou and Lasenby 2011) on N chains of n joints at once: positions (N, n, 3)
    moved so the last reaches ``target`` (N, 3), the first stays and every bone keeps its
    length. A target beyond reach gives the chain straight towards it. Returns the new
    positions (N, n, 3)."""
    p = np.array(points, dtype=np.float64)
    lengths = np.linalg.norm(np.diff(p, axis=1), axis=-1)  # (N, n-1)
    root = p[:, 0].copy()
    reach = lengths.sum(axis=1)
    far = np.linalg.norm(target - root, axis=-1) >= reach
    if np.any(far):  # straight towards the target: the limit of FABRIK's passes
        direction = _unit(target[far] - root[far])
        offsets = np.concatenate([np.zeros((far.sum(), 1)), np.cumsum(lengths[far], axis=1)], axis=1)
        p[far] = root[far, None] + offsets[..., None] * direction[:, None]
    near = ~far
    if np.any(near):
        q, t, lens, r = p[near], target[near], lengths[near], root[near]
        n = q.shape[1]
        for _ in range(iterations):  # passes over the chains' joints, every chain at once
            if np.max(np.linalg.norm(q[:, -1] - t, axis=-1)) <= tolerance:
                break
            q[:, -1] = t
            for i in range(n - 2, -1, -1):
                q[:, i] = q[:, i + 1] + _unit(q[:, i] - q[:, i + 1]) * lens[:, i, None]
            q[:, 0] = r
            for i in range(n - 1):
                q[:, i + 1] = q[:, i] + _unit(q[:, i + 1] - q[:, i]) * lens[:, i, None]
        p[near] = q
    return p


def chain_rotations(old: np.ndarray, new: np.ndarray, follow_end: bool) -> np.ndarray:
    """World rotation changes (N, n, 4) that carry each bone of chains at ``old`` positions
    (N, n, 3) onto ``new``: bone i's change turns its direction (after the changes above it)
    onto the new one by the smallest rotation. The end joint keeps its world rotation (identity
    change) unless ``follow_end``."""
    count, n = old.shape[:2]
    change = np.tile(q_.IDENTITY, (count, n, 1))
    above = np.tile(q_.IDENTITY, (count, 1))
    for i in range(n - 1):  # down the chain: each bone turns after the one above it
        current = q_.rotate(above, old[:, i + 1] - old[:, i])
        above = q_.product(q_.between(current, new[:, i + 1] - new[:, i]), above)
        change[:, i] = above
    if follow_end:
        change[:, n - 1] = above
    return change


def world_quaternions(matrices: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of the rotation part of world matrices (..., 4, 4) (scale removed)."""
    r = matrices[..., :3, :3]
    return q_.from_matrix(r / np.maximum(np.linalg.norm(r, axis=-2, keepdims=True), 1e-300))


class IKSystem(System):
    """Bends every ik: chain so its end reaches its target (or stays above its floor), then
    brings the world matrices below the chains up to date.

    Stage KEYFRAMING, in set IK after PROPAGATION (the clips' pose has world matrices), so
    before the skinning stage. Reads IK and world matrices, writes the chain bones' local
    rotations (orientation column, or Euler degrees on Euler entities) and the world matrices
    of the chains' subtrees.

    Chains are solved together: all two-bone chains in one array call, FABRIK chains grouped by
    length; a chain below another's bones (an arm under a spine chain) waits for a later pass.
    """

    stage = stages.KEYFRAMING

    def simulates(self) -> bool:
        """True where a chain exists: a chain whose bones nothing else poses each step starts
        its solve from the last step's solution, so its state depends on the steps taken."""
        return any(True for _ in self.query(IK))

    def reset(self) -> None:
        self._chains = []
        for owner, ik in self.query(IK):
            for chain in ik.chains:
                self._chains.append((owner, chain))
        self._table, self._version = None, -1
        if not self._chains:
            return
        bones_of = [set(chain.bones) for _, chain in self._chains]
        passes = []
        for k, (_, chain) in enumerate(self._chains):
            ancestors, e = set(), self.app.try_component(chain.bones[0], Transform).parent
            while e is not None:
                ancestors.add(e)
                e = self.app.try_component(e, Transform).parent if self.app.try_component(e, Transform) else None
            passes.append(sum(1 for j, bones in enumerate(bones_of) if j != k and bones & ancestors))
        self._passes = []
        for level in sorted(set(passes)):
            members = [k for k, p in enumerate(passes) if p == level]
            groups = {}
            for k in members:
                chain = self._chains[k][1]
                groups.setdefault((chain.solver, len(chain.bones), chain.end), []).append(k)
            self._passes.append((members, list(groups.items())))
        for owner, chain in self._chains:
            rest = self._rest(owner, chain)
            if chain.floor is not None and chain.height is None:
                chain.height = float(rest[1, 3])
            chain.rest_end = world_quaternions(rest)

    def _rest(self, owner: int, chain) -> np.ndarray:
        """The end bone's matrix in its owner's space with every local transform as loaded (the rest)."""
        m, e = np.eye(4), chain.bones[-1]
        while e is not None and e != owner:
            t = self.app.try_component(e, Transform)
            m = t.local() @ m
            e = t.parent
        return m

    def _plan(self, table) -> None:
        """Table rows of the chains, their targets and subtrees, found again when rows move."""
        rows = table.rows
        self._bone_rows = [rows(chain.bones) for _, chain in self._chains]
        self._owner_rows = rows([owner for owner, _ in self._chains])
        self._quaternion = [~np.isnan(table.column(ORIENTATION)[r, 3]) if ORIENTATION in table.extra
                            else np.zeros(len(r), bool) for r in self._bone_rows]
        self._levels = []
        children: dict[int, list[int]] = {}
        parents = table.parent[:table.count]
        for row in range(table.count):
            p = int(parents[row])
            if p >= 0:
                children.setdefault(int(table.row_of[p]), []).append(row)
        for members, _ in self._passes:
            below, stack = set(), [int(self._bone_rows[k][0]) for k in members]
            while stack:
                r = stack.pop()
                if r not in below:
                    below.add(r)
                    stack.extend(children.get(r, ()))
            roots = {int(self._bone_rows[k][0]) for k in members}
            moved = sorted(below - roots, key=lambda r: (table.depth[r], r))
            levels = {}
            for r in moved:
                levels.setdefault(int(table.depth[r]), []).append(r)
            self._levels.append([(np.array(v), table.row_of[parents[np.array(v)]]) for _, v in sorted(levels.items())])
        self._table, self._version = table, table.version

    def process(self, dt: float) -> None:
        if not self._chains:
            return
        table = self.app.resource(TransformTable)
        if table is not self._table or table.version != self._version:
            self._plan(table)
        t = self.app.clock.time
        world = table.world
        for (members, groups), levels in zip(self._passes, self._levels):
            for (solver, n, end), ks in groups:
                rows = np.array([self._bone_rows[k] for k in ks])  # (N, n)
                points = world[rows, :3, 3]
                owners = world[self._owner_rows[ks]]
                targets = np.array([self._target(self._chains[k], world, points[i, -1], owners[i])
                                    for i, k in enumerate(ks)])
                if solver == "two_bone":
                    poles = [self._point(self._chains[k][1].pole, world, owners[i]) for i, k in enumerate(ks)]
                    pole = None if all(p is None for p in poles) else np.array(
                        [p if p is not None else points[i, 1] for i, p in enumerate(poles)])
                    bend = np.einsum("nij,nj->ni", owners[:, :3, :3], np.array([self._chains[k][1].bend for k in ks]))
                    middle, last = solve_two_bone(points[:, 0], points[:, 1], points[:, 2], targets, pole, bend)
                    new = np.stack([points[:, 0], middle, last], axis=1)
                else:
                    chain = self._chains[ks[0]][1]
                    new = solve_fabrik(points, targets, chain.iterations, chain.tolerance)
                change = chain_rotations(points, new, end == "follow")
                rotation = world_quaternions(world[rows])  # (N, n, 4)
                parent_rows = table.row_of[table.parent[rows[:, 0]]]
                above = world_quaternions(world[parent_rows])
                solved = q_.product(change, rotation)
                if end == "level":  # the end turns to its rest rotation as it nears the floor
                    level = q_.product(world_quaternions(owners), np.array([self._chains[k][1].rest_end for k in ks]))
                    above_floor = np.array([points[i, -1, 1] - self._chains[k][1].floor - self._chains[k][1].height
                                            for i, k in enumerate(ks)])
                    heights = np.array([max(self._chains[k][1].height, 1e-6) for k in ks])
                    amount = np.clip(1.0 - above_floor / (LEVEL_RANGE * heights), 0.0, 1.0)
                    solved[:, -1] = q_.slerp(rotation[:, -1], level, amount)
                upper = np.concatenate([above[:, None], solved[:, :-1]], axis=1)
                animated_upper = np.concatenate([above[:, None], rotation[:, :-1]], axis=1)
                local = q_.product(q_.conjugate(upper), solved)
                animated = q_.product(q_.conjugate(animated_upper), rotation)
                weight = np.array([self._weight(self._chains[k][1], t) for k in ks])
                local = q_.slerp(animated, local, np.broadcast_to(weight[:, None], local.shape[:2]))
                self._write(table, ks, rows, local)
            for rows, parent_rows in levels:  # the subtrees below, parents first
                world[rows] = world[parent_rows] @ table.local[rows]

    def _write(self, table, ks, rows, local) -> None:
        """Local rotations (N, n, 4) into the chains' rows, their local and world matrices."""
        orientation = table.column(ORIENTATION) if ORIENTATION in table.extra else None
        for i, k in enumerate(ks):  # per chain: a few bones each
            r, quaternion = rows[i], self._quaternion[k]
            if quaternion.any():
                orientation[r[quaternion]] = local[i][quaternion]
            if not quaternion.all():
                table.trs[r[~quaternion], 1] = math3d.euler_from_quaternion(local[i][~quaternion])
        flat = rows.reshape(-1)
        q = local.reshape(-1, 4)
        table.local[flat] = math3d.compose_quaternion(table.trs[flat, 0], q, table.trs[flat, 2])
        parent_rows = table.row_of[table.parent[flat]].reshape(rows.shape)
        world = table.world
        for j in range(rows.shape[1]):  # down the chain
            world[rows[:, j]] = world[parent_rows[:, j]] @ table.local[rows[:, j]]

    def _point(self, given, world, owner):
        if given is None:
            return None
        if isinstance(given, np.ndarray):
            return owner[:3, :3] @ given + owner[:3, 3]
        return world[self.app.resource(TransformTable).row(given), :3, 3]

    def _target(self, entry, world, end, owner) -> np.ndarray:
        _, chain = entry
        if chain.floor is not None:
            target = end.copy()
            target[1] = max(target[1], chain.floor + chain.height)
            return target
        return self._point(chain.target, world, owner)

    @staticmethod
    def _weight(chain, t: float) -> float:
        w = chain.weight
        return float(w) if not hasattr(w, "evaluate") else min(max(float(w.evaluate(t)[0]), 0.0), 1.0)
