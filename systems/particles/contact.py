"""The collision pass over a pool's paths, from the collider shapes' rules (docs/collisions.md).

A collider shape is its rules (components/collider.py, ``ColliderShape``): ``contact``, which
finds where one path meets the surface, and optionally ``near``, a float32 test true for every
path ``contact`` may hit. This module packs the placed colliders that act on a pool (``pack``),
and runs the pass on numpy columns (``resolve``); systems/particles/codegen.py writes the same
pass, calling the same rules and the framework's functions below, as compiled code (the fused
particle pass's collisions, or a kernel of their own on the numpy path). Neither contracts a
multiply and an add into one rounding, so the two give the same bits, and a pool may take
either path each step while the compiled one compiles.

Per block of rows, with x1 (the positions after the step) and x0 (before it: given, or rebuilt
as x1 - the step's displacement, exact in float64):

1. mark: each collider's ``near`` on the float32 path (its start as seen from the collider
   now when it moved: x0 + D [x0, 1], D its displacement field over the step); a shape
   without ``near`` marks every row;
2. gather the marked rows as float64;
3. each collider in turn (shapes in registration order, a shape's colliders in scene order)
   over them: ``contact`` on the path (its start moved with the collider: x0 + dt U [x0, 1]);
   a hit is put where the rule says, rounded to float32, and its velocity bounced about the
   normal (``bounce``; relative to the surface's velocity at the touched point when the
   collider moved, ``relative_bounce``). Each collider sees the position the earlier ones left;
4. a row that a collider of a later shape moved is tested again against the earlier shapes'
   colliders, push-out only (its path empty: start = end), one round;
5. written back as float32: a row no collider hit goes back exactly as it was.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ecs_anim.components.particles import rule_inputs, select

BLOCK = 1 << 14
"""Rows per block of the pass (the compiled pass's scratch holds this many)."""

# ---- a collider's common row (float64, ``Packed.tables[k][2]``) -------------------------------
RESTITUTION, FRICTION, MOVING, FIELD, DT = 0, 1, 2, 3, 15  #: FIELD .. FIELD + 11: U, 3 x 4 row-major
COMMON = 16
# ---- its near row (float32, ``Packed.tables[k][1]``): D = dt U, then the near parameters ------
NEAR_FIELD, NEAR_MOVING = 0, 12
NEAR_PARAMS = 13
# ---- the gathered candidates (float64, (CANDIDATE_ROWS, block)) ----------------------------
H_X0, H_X1, H_V, H_BY = 0, 3, 6, 9  #: H_BY: the last shape whose collider moved the row (-1: none)
CANDIDATE_ROWS = 10


def bounce(v, normal, restitution, friction):
    """The velocity after a contact with unit normal n: the normal part times -restitution if
    it points inwards (kept otherwise), the tangential part times (1 - friction)."""
    vx, vy, vz = v
    nx, ny, nz = normal
    vn = vx * nx + vy * ny + vz * nz
    keep = 1.0 - friction
    out = select(vn < 0.0, -restitution * vn, vn)
    return ((vx - vn * nx) * keep + out * nx, (vy - vn * ny) * keep + out * ny, (vz - vn * nz) * keep + out * nz)


def relative_bounce(v, point, normal, restitution, friction, u):
    """``bounce`` of the velocity relative to the collider's surface at ``point``, which moves
    at U [point, 1] (``u``: U's 12 entries, row-major)."""
    x, y, z = point
    ux = u[0] * x + u[1] * y + u[2] * z + u[3]
    uy = u[4] * x + u[5] * y + u[6] * z + u[7]
    uz = u[8] * x + u[9] * y + u[10] * z + u[11]
    bx, by, bz = bounce((v[0] - ux, v[1] - uy, v[2] - uz), normal, restitution, friction)
    return bx + ux, by + uy, bz + uz


def swept(start, u, dt):
    """The path's start seen from where the collider is now: x0 moved with the collider over
    the step, x0 + dt U [x0, 1] (float64)."""
    px, py, pz = start
    return (px + dt * (u[0] * px + u[1] * py + u[2] * pz + u[3]),
            py + dt * (u[4] * px + u[5] * py + u[6] * pz + u[7]),
            pz + dt * (u[8] * px + u[9] * py + u[10] * pz + u[11]))


def swept32(start, d):
    """``swept`` in float32 for the near test, with D = dt U (``d``: its 12 entries)."""
    bx, by, bz = start
    return (bx + (d[0] * bx + d[1] * by + d[2] * bz + d[3]),
            by + (d[4] * bx + d[5] * by + d[6] * bz + d[7]),
            bz + (d[8] * bx + d[9] * by + d[10] * bz + d[11]))


@dataclass(frozen=True)
class Shape:
    """A collider shape as the pass sees it: its rules and where each parameter sits in its rows.

    contact, near : the rules (near None: every row is a candidate)
    layout        : (name, width) of each contact parameter, in the rule's order (width 0: a scalar)
    near_layout   : the same for ``near``'s parameters
    skip_far      : the compiled pass asks ``near`` again before each contact (ColliderShape.skip_far)
    """

    contact: object
    near: object
    layout: tuple
    near_layout: tuple
    skip_far: bool = False

    def rules(self) -> tuple:
        return (self.contact,) if self.near is None else (self.contact, self.near)


def _layout(rule, values: dict, shape: str) -> tuple:
    names = [name for name in rule_inputs(rule) if name not in ("start", "end")]
    missing = [name for name in names if name not in values]
    if missing:
        raise ValueError(f"collider shape {shape!r}: its rule {rule.__name__} takes {', '.join(missing)}, which its "
                         "parameters() (or near_parameters()) does not give")
    return tuple((name, 0 if np.ndim(values[name]) == 0 else len(values[name])) for name in names)


def _row(layout: tuple, values: dict) -> list[float]:
    row = []
    for name, width in layout:
        row.extend([float(values[name])] if width == 0 else [float(x) for x in values[name]])
    return row


def _unpack(layout: tuple, row, first: int = 0) -> dict:
    """A packed row back to the rule's parameters (scalars of the row's type, tuples of them)."""
    out, k = {}, first
    for name, width in layout:
        out[name] = row[k] if width == 0 else tuple(row[k + j] for j in range(width))
        k += max(width, 1)
    return out


@dataclass
class Packed:
    """The colliders acting on one pool this step, as the pass reads them.

    shapes : the Shape of each shape kind present, in registration order (the compiled pass is
             generated for this tuple)
    tables : per shape, (parameters (C, w) float64, near (C, 13 + w') float32, common (C, 16)
             float64): one row per collider, in order
    problem : why these shapes' rules cannot be compiled, or None
    module : the compiled pass's module once ready (codegen.CollisionPlan), else None
    """

    shapes: tuple
    tables: tuple
    problem: str | None = None
    module: object = None

    def arrays(self) -> tuple:
        return tuple(a for table in self.tables for a in table)


def pack(colliders, dt: float, shapes: dict) -> Packed:
    """The placed ``colliders`` (Collider components) that act on a pool, packed by shape kind in
    the order of ``shapes`` (the registry, name -> ColliderShape class)."""
    kinds, tables, problem = [], [], None
    for name, cls in shapes.items():
        group = [c for c in colliders if c.shape == name]
        if not group:
            continue
        why = cls.compile_problem()
        problem = problem or (f"collider shape {name!r}: {why}" if why else None)
        first = group[0].surface
        displacements = [c.motion() * dt for c in group]
        layout = _layout(cls.contact, first.parameters(), name)
        near_layout = _layout(cls.near, first.near_parameters(None), name) if cls.near is not None else ()
        params, near, common = [], [], []
        for c, d in zip(group, displacements):
            moving = bool(d.any())
            params.append(_row(layout, c.surface.parameters()))
            near_row = _row(near_layout, c.surface.near_parameters(d if moving else None)) if cls.near else []
            near.append([*d.ravel(), float(moving), *near_row])
            common.append([c.restitution, c.friction, float(moving), *c.motion().ravel(), dt])
        kinds.append(Shape(cls.contact, cls.near, layout, near_layout, bool(cls.near and cls.skip_far)))
        tables.append((np.array(params, dtype=np.float64).reshape(len(group), -1),
                       np.array(near, dtype=np.float32).reshape(len(group), -1),
                       np.array(common, dtype=np.float64).reshape(len(group), COMMON)))
    return Packed(tuple(kinds), tuple(tables), problem)


def _columns(a: np.ndarray) -> tuple:
    return a[0], a[1], a[2]


def _contact_round(shape: Shape, table, h, by, kind: int, first: bool) -> int:
    """One shape's colliders over the gathered rows ``h`` ((9, m) float64; ``by``: H_BY's row).
    ``first``: the path test; else the push-out re-test of rows a later shape moved."""
    params, _, common = table
    hits = 0
    for c in range(len(params)):
        values = _unpack(shape.layout, params[c])
        restitution, friction, moving = common[c, RESTITUTION], common[c, FRICTION], common[c, MOVING] != 0.0
        u, dt = tuple(common[c, FIELD:FIELD + 12]), common[c, DT]
        end = _columns(h[H_X1:H_X1 + 3])
        if first:
            start = _columns(h[H_X0:H_X0 + 3])
            if moving:
                start = swept(start, u, dt)
        else:
            start = end
        hit, position, normal, point = shape.contact(start, end, **values)
        hit = np.asarray(hit, dtype=bool) & (True if first else by > kind)
        velocity = _columns(h[H_V:H_V + 3])
        if moving:
            out = relative_bounce(velocity, point, normal, restitution, friction, u)
        else:
            out = bounce(velocity, normal, restitution, friction)
        for axis in range(3):
            h[H_X1 + axis] = np.where(hit, np.asarray(position[axis]).astype(np.float32).astype(np.float64),
                                      h[H_X1 + axis])
            h[H_V + axis] = np.where(hit, out[axis], h[H_V + axis])
        if first:
            by[hit] = kind
        hits += int(np.count_nonzero(hit))
    return hits


def resolve(x1: np.ndarray, v: np.ndarray, x0: np.ndarray | None, moved: np.ndarray | None, packed: Packed,
            block: int = BLOCK) -> int:
    """The pass on numpy columns: the paths x0 -> x1 ((n, 3) float32; x1 and v written in place),
    x0 given or rebuilt as x1 - ``moved`` (exactly one of them None); returns the hits (a
    particle two colliders hit counts twice). See the module docstring."""
    hits, n = 0, len(x1)
    b, displaced = (x0, False) if moved is None else (moved, True)
    with np.errstate(all="ignore"):  # selects compute both sides; the side not taken may overflow
        for s in range(0, n, block):
            e = min(s + block, n)
            a, bb = x1[s:e], b[s:e]
            start32 = (a - bb) if displaced else bb
            mask = np.zeros(e - s, dtype=bool)
            for shape, (_, near, _) in zip(packed.shapes, packed.tables):
                if shape.near is None:
                    mask[:] = True
                    continue
                end = (a[:, 0], a[:, 1], a[:, 2])
                plain = (start32[:, 0], start32[:, 1], start32[:, 2])
                for c in range(len(near)):
                    row = near[c]
                    start = swept32(plain, tuple(row[NEAR_FIELD:NEAR_FIELD + 12])) if row[NEAR_MOVING] else plain
                    mask |= shape.near(start, end, **_unpack(shape.near_layout, row, NEAR_PARAMS))
            index = np.flatnonzero(mask)
            if not len(index):
                continue
            h = np.empty((9, len(index)))
            h[H_X1:H_X1 + 3] = a[index].T
            h[H_X0:H_X0 + 3] = (h[H_X1:H_X1 + 3] - bb[index].T) if displaced else bb[index].T
            h[H_V:H_V + 3] = v[s:e][index].T
            by = np.full(len(index), -1, dtype=np.int64)
            for kind, (shape, table) in enumerate(zip(packed.shapes, packed.tables)):
                hits += _contact_round(shape, table, h, by, kind, True)
            for kind, (shape, table) in enumerate(zip(packed.shapes[:-1], packed.tables[:-1])):
                if (by > kind).any():
                    hits += _contact_round(shape, table, h, by, kind, False)
            x1[s + index] = h[H_X1:H_X1 + 3].T
            v[s + index] = h[H_V:H_V + 3].T
    return hits


def scratch(block: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compiled pass's scratch for blocks of ``block`` rows (a multiple of 8): mask, index,
    gathered candidates."""
    return np.empty(block, dtype=np.uint8), np.empty(block, dtype=np.int64), np.empty((CANDIDATE_ROWS, block))
