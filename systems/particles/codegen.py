"""The fused particle kernel, generated from a pool's rules and compiled by numba.

A pool's step on the fused path is one compiled pass (systems/particles/fused_step.py); this
module writes that pass's source for one combination of rules (a ``Plan``: the emitter shape's
birth rule, the forces that read a field, the particle systems, the integrator, collisions or
not), as a small Python module that imports each rule function by name and calls it per
particle: the rules are the ones the numpy path calls on arrays, so there is no second copy of
any rule. The module goes in the kernel folder (``kernel_folder``) under a name that hashes
its text and the sources of the rules' modules, so numba caches it like any kernel and an edit
of a rule compiles it afresh.

Each block [start, stop) of the pool, while it is in cache:

1. the newborns listed (those the death rule marked, or everyone at the first evaluation);
2. everyone integrated (with dt > 0): F = 0 + f1 + f2 ... (each force's rule, rounded to
   float32), a = F dt / m + kick (the uniform forces, one vector), explicit Euler or
   semi-implicit; then the particle systems (the death rule first) on the new state;
3. the newborns' birth state from the shape's rule, written over theirs, and the systems again
   for them (age 0); without dt, births and then the systems on everyone.

With colliders (the collision hook's compiled pass) the systems that read a field a collision
writes (position, velocity) run after the block's collisions instead, as on the numpy path.

Compiling: ``Compiler.get`` returns the compiled module, or None while it compiles: a thread
has a worker process compile it into numba's cache (systems/particles/compile_worker.py), then
loads it from there. Meanwhile the pool steps on the numpy path, whose arithmetic is the same,
so a scene gives the same bits whichever path each step took; a command that ends while a
worker compiles does not wait for it (the worker fills the cache for the next run).
"""

from __future__ import annotations

import atexit
import hashlib
import importlib.util
import os
import sys
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path

from ecs_anim.components.particles import FIELDS, VECTORS, rule_inputs
from ecs_anim.systems.particles import contact as _c

VERSION = 2
"""Bumped when the template changes (it is part of every generated module's hash)."""

# ---- the framework's parameter row ``p`` (float64), the same for every plan -------------------
KICK = 0  #: 0, 1, 2: float32 uniform forces times dt / m (m/s)
DT = 3  #: float32 step (s)
SCALE = 4  #: float32 dt / m
TIME = 5  #: float64 clock time at the end of the step (births)
ALL_BORN = 6  #: 1 at the pool's first evaluation: every particle is born
INTEGRATE = 7  #: 1 when dt > 0 and the pool exists
PARAMS = 8


@dataclass(frozen=True)
class Rule:
    """One rule in a plan: its function, where its inputs come from and what it writes.

    function : the rule function (imported by the generated module by module and name)
    kind     : "source", "force" or "system"
    draws    : stream name -> (column, precision)
    writes   : the fields a system writes, in the order it returns them
    """

    function: object
    kind: str
    draws: tuple = ()
    writes: tuple = ()

    @property
    def inputs(self) -> tuple[str, ...]:
        return rule_inputs(self.function)

    @property
    def parameters(self) -> tuple[str, ...]:
        """Its inputs that are parameters (neither a field nor a draw stream)."""
        streams = dict(self.draws)
        fields = FIELDS if self.kind != "source" else {}
        return tuple(name for name in self.inputs if name not in fields and name not in streams)

    @property
    def reads(self) -> tuple[str, ...]:
        return () if self.kind == "source" else tuple(name for name in self.inputs if name in FIELDS)


@dataclass(frozen=True)
class Plan:
    """A combination of rules the generated kernel is compiled for (one module per plan)."""

    source: Rule
    forces: tuple[Rule, ...]
    systems: tuple[Rule, ...]
    semi_implicit: bool

    def rules(self) -> tuple[Rule, ...]:
        return (self.source, *self.forces, *self.systems)

    def arguments(self) -> list[tuple[int, str]]:
        """(rule number, parameter name) of every rule parameter, in the kernels' argument order."""
        return [(k, name) for k, rule in enumerate(self.rules()) for name in rule.parameters]

    def late_systems(self) -> bool:
        """Whether a system reads or writes a field that collisions write (run after them)."""
        return any(name in ("position", "velocity") for rule in self.systems for name in (*rule.reads, *rule.writes))


_LOADS = {"position": ("px", "py", "pz", "xs"), "velocity": ("ux", "uy", "uz", "vs"), "color": ("cr", "cg", "cb", "cs")}
_SCALARS = {"age": ("ages", "np.float32"), "birth": ("births", "np.float64"), "dying": ("flags", "np.bool_")}


def _arg(k: int, name: str) -> str:
    return f"r{k}_{name}"


class _Writer:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def __call__(self, indent: int, text: str = "") -> None:
        self.lines.extend(("    " * indent + line) if line else "" for line in text.splitlines() or [""])

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"


def _field(name: str, index: str = "i") -> str:
    """The expression of a field's value for the particle at block row ``index`` (j = 3 index)."""
    if name in VECTORS:
        a, b, c, array = _LOADS[name]
        return f"({array}[j], {array}[j + 1], {array}[j + 2])"
    return f"{_SCALARS[name][0]}[{index}]"


def _call(k: int, rule: Rule, values: dict[str, str], particle: str) -> str:
    """The call of rule ``k`` with each input bound: a field's expression, a draw, a parameter."""
    streams = dict(rule.draws)
    args = []
    for name in rule.inputs:
        if name in streams:
            column, precision = streams[name]
            function = {"float32": "uniform32", "float64": "uniform64", "uint32": "raw32"}[precision]
            args.append(f"_lib.{function}(key, {particle}, {column})")
        elif name in values:
            args.append(values[name])
        else:
            args.append(_arg(k, name))
    return f"_rule{k}({', '.join(args)})"


def _systems(w: _Writer, indent: int, plan: Plan, first: int) -> None:
    """The particle systems of one particle (block row i, j = 3 i, pool index start + i)."""
    for n, rule in enumerate(plan.systems):
        k = first + n
        values = {name: _field(name) for name in rule.reads}
        call = _call(k, rule, values, "start + i")
        names = [f"s{k}_{m}" for m in range(len(rule.writes))]
        w(indent, f"{', '.join(names)} = {call}")
        for name, value in zip(rule.writes, names):
            if name in VECTORS:
                array = _LOADS[name][3]
                w(indent, f"{array}[j], {array}[j + 1], {array}[j + 2] = {value}")
            else:
                array, cast = _SCALARS[name]
                w(indent, f"{array}[i] = {cast}({value})")


def source(plan, shapes: tuple | None = None, collision: str | None = None) -> str:
    """The Python source of the generated module for ``plan`` (a Plan, or a CollisionPlan: the
    collision pass alone), with the collision pass of ``shapes`` (contact.Shape, in order) or
    without one (None): the fused pass calls the functions of the generated module named
    ``collision`` (the CollisionPlan's, in the same folder), so they compile once for both."""
    if isinstance(plan, CollisionPlan):
        return _collision_module(plan.shapes)
    w = _Writer()
    rules = plan.rules()
    w(0, f'"""Generated by ecs_anim.systems.particles.codegen (version {VERSION}); do not edit.\n\n'
         f'source {_name(plan.source)}; forces {", ".join(map(_name, plan.forces)) or "uniform only"}; '
         f'systems {", ".join(map(_name, plan.systems)) or "none"}; '
         f'{"semi-implicit" if plan.semi_implicit else "explicit"} Euler."""')
    _imports(w)
    for k, rule in enumerate(rules):
        w(0, f"_rule{k} = {_jit(rule.function)}")
    w(0)
    if shapes:
        w(0, f"collide_moved = _lib.generated(__file__, {collision!r}).collide_moved")
        w(0)
    extra = ", ".join(_arg(k, name) for k, name in plan.arguments())
    extra = ", " + extra if extra else ""
    source_extra = ", ".join(_arg(0, name) for name in plan.source.parameters)
    source_extra = ", " + source_extra if source_extra else ""
    first_system = 1 + len(plan.forces)

    # births: the shape's rule for each newborn
    w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
    w(0, f"def births(start, newborns, xs, vs, cs, key{source_extra}):")
    w(1, "for q in range(newborns.shape[0]):")
    w(2, "i = newborns[q]")
    w(2, "j = 3 * (i - start)")
    w(2, f"(px, py, pz), (vx, vy, vz), (cr, cg, cb) = {_call(0, plan.source, {}, 'i')}")
    w(2, "xs[j], xs[j + 1], xs[j + 2] = px, py, pz")
    w(2, "vs[j], vs[j + 1], vs[j + 2] = vx, vy, vz")
    w(2, "cs[j], cs[j + 1], cs[j + 2] = cr, cg, cb")
    w(0)

    # the systems over rows [lo, hi) of a block, or over a list of rows
    w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
    w(0, f"def systems_range(start, lo, hi, xs, vs, cs, ages, births, flags, key{extra}):")
    w(1, "for i in range(lo, hi):")
    w(2, "j = 3 * i")
    _systems(w, 2, plan, first_system)
    w(1, "return 0")
    w(0)
    w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
    w(0, f"def systems_rows(start, rows, xs, vs, cs, ages, births, flags, key{extra}):")
    w(1, "for q in range(rows.shape[0]):")
    w(2, "i = rows[q] - start")
    w(2, "j = 3 * i")
    _systems(w, 2, plan, first_system)
    w(1, "return 0")
    w(0)

    for keep in (False, True):
        suffix = "_moved" if keep else ""
        inline_systems = not (keep and plan.late_systems())
        w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
        w(0, f"def integrate{suffix}(start, n, xs, vs, cs, moved, p, ages, births, flags, key{extra}):")
        w(1, "f32 = np.float32")
        w(1, "kx, ky, kz = f32(p[0]), f32(p[1]), f32(p[2])")
        w(1, "dt, scale = f32(p[3]), f32(p[4])")
        w(1, "zero = f32(0.0)")
        w(1, "for i in range(n):")
        w(2, "j = 3 * i")
        w(2, "ux, uy, uz = vs[j], vs[j + 1], vs[j + 2]")
        if plan.forces:
            w(2, "fx = fy = fz = zero")
            for n_force, rule in enumerate(plan.forces):
                k = 1 + n_force
                values = {name: _field(name) for name in rule.reads}
                values["velocity"] = "(ux, uy, uz)"
                w(2, f"gx, gy, gz = {_call(k, rule, values, 'start + i')}")
                w(2, "fx, fy, fz = fx + f32(gx), fy + f32(gy), fz + f32(gz)")
            w(2, "ax, ay, az = fx * scale + kx, fy * scale + ky, fz * scale + kz")
        else:
            w(2, "ax, ay, az = kx, ky, kz")
        if plan.semi_implicit:
            w(2, "ux, uy, uz = ux + ax, uy + ay, uz + az")
        w(2, "dx, dy, dz = ux * dt, uy * dt, uz * dt")
        w(2, "xs[j] += dx")
        w(2, "xs[j + 1] += dy")
        w(2, "xs[j + 2] += dz")
        if plan.semi_implicit:
            w(2, "vs[j], vs[j + 1], vs[j + 2] = ux, uy, uz")
        else:
            w(2, "vs[j], vs[j + 1], vs[j + 2] = ux + ax, uy + ay, uz + az")
        if keep:
            w(2, "moved[j], moved[j + 1], moved[j + 2] = dx, dy, dz")
        if inline_systems:
            _systems(w, 2, plan, first_system)
        w(1, "return 0")
        w(0)

        # one block: newborns listed, everyone integrated, the newborns' births and systems
        w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
        w(0, f"def block{suffix}(start, stop, x, v, c, age, birth, dying, born, p, key, moved, first{extra}):")
        w(1, "everyone, stepping = p[6] != 0.0, p[7] != 0.0")
        w(1, "k = first")
        w(1, "if everyone:")
        w(2, "for i in range(start, stop):")
        w(3, "born[k] = i")
        w(3, "k += 1")
        w(1, "elif (start & 7) == 0:  # 8 flags at a time: most words are 0")
        w(2, "words = dying[start:start + ((stop - start) >> 3 << 3)].view(np.uint64)")
        w(2, "for wd in range(words.shape[0]):")
        w(3, "if words[wd]:")
        w(4, "for i in range(start + 8 * wd, start + 8 * wd + 8):")
        w(5, "born[k] = i")
        w(5, "k += dying[i]")
        w(2, "for i in range(start + 8 * words.shape[0], stop):")
        w(3, "born[k] = i")
        w(3, "k += dying[i]")
        w(1, "else:")
        w(2, "for i in range(start, stop):")
        w(3, "born[k] = i")
        w(3, "k += dying[i]")
        w(1, "n = stop - start")
        w(1, "xs, vs, cs = x[3 * start:3 * stop], v[3 * start:3 * stop], c[3 * start:3 * stop]")
        w(1, "ages, bs, flags = age[start:stop], birth[start:stop], dying[start:stop]")
        w(1, "time = p[5]")
        w(1, "if stepping:")
        w(2, f"integrate{suffix}(start, n, xs, vs, cs, moved, p, ages, bs, flags, key{extra})")
        w(1, f"births(start, born[first:k], xs, vs, cs, key{source_extra})")
        w(1, "for q in range(first, k):")
        w(2, "bs[born[q] - start] = time")
        if keep:
            w(2, "i = born[q] - start")
            w(2, "moved[3 * i] = moved[3 * i + 1] = moved[3 * i + 2] = np.float32(0.0)")
        if inline_systems:
            w(1, "if stepping:")
            w(2, f"systems_rows(start, born[first:k], xs, vs, cs, ages, bs, flags, key{extra})")
            w(1, "else:")
            w(2, f"systems_range(start, 0, n, xs, vs, cs, ages, bs, flags, key{extra})")
        w(1, "return k - first")
        w(0)

    # the step over rows [start, stop) in blocks, without collisions
    w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
    w(0, f"def step_range(start, stop, block_size, x, v, c, age, birth, dying, born, p, key{extra}):")
    w(1, "moved = np.zeros(0, dtype=np.float32)")
    w(1, "k = 0")
    w(1, "for s in range(start, stop, block_size):")
    w(2, f"k += block(s, min(s + block_size, stop), x, v, c, age, birth, dying, born, p, key, moved, start + k{extra})")
    w(1, "return k, 0")
    w(0)

    if not shapes:
        return w.text()
    # with collisions: each block resolved right after it is stepped (the pass of ``_collision``)
    tables = _tables(shapes)
    w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
    w(0, "def step_range_colliding(start, stop, block_size, x, v, c, age, birth, dying, born, p, key, moved,")
    w(0, f"                         {tables}, mask, index, h{extra}):")
    w(1, "k = 0")
    w(1, "hits = 0")
    w(1, "for s in range(start, stop, block_size):")
    w(2, "e = min(s + block_size, stop)")
    w(2, "shift = moved[:3 * (e - s)]")
    w(2, f"k += block_moved(s, e, x, v, c, age, birth, dying, born, p, key, shift, start + k{extra})")
    w(2, "hits += collide_moved(x[3 * s:3 * e].reshape((e - s, 3)), v[3 * s:3 * e].reshape((e - s, 3)),")
    w(2, f"                      shift.reshape((e - s, 3)), {tables}, mask, index, h)")
    if plan.late_systems():
        w(2, f"systems_range(s, 0, e - s, x[3 * s:3 * e], v[3 * s:3 * e], c[3 * s:3 * e], age[s:e], birth[s:e], "
             f"dying[s:e], key{extra})")
    w(1, "return k, hits")
    return w.text()


@dataclass(frozen=True)
class CollisionPlan:
    """The collision pass alone, for the shapes present (contact.Shape, in order): the kernel a
    pool on the numpy path calls in DynamicsSystem's block hook."""

    shapes: tuple

    def rules(self) -> tuple:
        return ()


def _jit(function) -> str:
    """The generated module's line that compiles a rule function, imported by module and name."""
    return f"numba.njit(**_lib.FLAGS)(getattr(_import({function.__module__!r}), {function.__qualname__!r}))"


def _tables(shapes: tuple) -> str:
    """The collision pass's table arguments: per shape k, its parameters, near and common rows."""
    return ", ".join(f"p{k}, n{k}, c{k}" for k in range(len(shapes)))


def _loads(layout: tuple, row: str, first: int) -> list[str]:
    """The expressions of a rule's parameters from a packed row (contact._unpack)."""
    out, k = [], first
    for _, width in layout:
        out.append(f"{row}[{k}]" if width == 0 else "(" + ", ".join(f"{row}[{k + j}]" for j in range(width)) + ",)")
        k += max(width, 1)
    return out


# the generated pass writes the candidate rows h[0:3] x0, h[3:6] x1, h[6:9] v and h[9] (the shape
# that moved the row) as literals, as contact.py names them
assert (_c.H_X0, _c.H_X1, _c.H_V, _c.H_BY, _c.CANDIDATE_ROWS) == (0, 3, 6, 9, 10)


def _width(layout: tuple) -> int:
    return sum(max(width, 1) for _, width in layout)


def _grouped(layout: tuple, names: list[str]) -> list[str]:
    """The rule's parameters from local scalars ``names`` (a vector as a tuple of them)."""
    out, k = [], 0
    for _, width in layout:
        out.append(names[k] if width == 0 else "(" + ", ".join(names[k:k + width]) + ",)")
        k += max(width, 1)
    return out


def _collision(w: _Writer, shapes: tuple) -> None:
    """The collision pass (systems/particles/contact.py, whose ``resolve`` is its numpy form):
    ``collide_moved(x1, v, moved, tables..., mask, index, h)`` with the step's displacement and
    ``collide_from(x1, v, x0, ...)`` with the paths' starts; (n, 3) float32, x1 and v written."""
    for k, shape in enumerate(shapes):
        w(0, f"_contact{k} = {_jit(shape.contact)}")
        if shape.near is not None:
            w(0, f"_near{k} = {_jit(shape.near)}")
    for name in ("bounce", "relative_bounce", "swept", "swept32"):
        w(0, f"_{name} = numba.njit(**_lib.FLAGS)(_contact.{name})")
    w(0)
    u = ", ".join(f"c[{_c.FIELD + j}]" for j in range(12))
    nears = [k for k, shape in enumerate(shapes) if shape.near is not None]
    for displaced in (True, False):
        if not nears:
            break
        # one pass over the block per r, testing collider r of every shape with a near rule
        # (as many passes as the most colliders of one shape), flat rows and the parameters as
        # local scalars: the loop is one vectorised pass; swept starts only in a pass where a
        # collider moved (a still one's D is zero: its start stays exactly as it was)
        suffix = "_moved" if displaced else "_from"
        w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
        w(0, f"def _mark{suffix}(x1, b, n, {', '.join(f'n{k}' for k in nears)}, mask):")
        w(1, "a, c = x1.reshape(3 * n), b.reshape(3 * n)")
        w(1, f"passes = max({', '.join(f'n{k}.shape[0]' for k in nears)}{', 0' if len(nears) == 1 else ''})")
        w(1, "for r in range(passes):")
        calls = {}
        for k in nears:
            shape = shapes[k]
            names = [f"q{k}_{j}" for j in range(_width(shape.near_layout))]
            w(2, f"use{k} = r < n{k}.shape[0]")
            w(2, f"row{k} = n{k}[min(r, n{k}.shape[0] - 1)]")
            w(2, f"d{k} = ({', '.join(f'row{k}[{_c.NEAR_FIELD + j}]' for j in range(12))},)")
            if names:
                w(2, f"{', '.join(names)}, = {', '.join(f'row{k}[{_c.NEAR_PARAMS + j}]' for j in range(len(names)))},")
            params = ", ".join(_grouped(shape.near_layout, names))
            calls[k] = params
        w(2, f"moving = {' or '.join(f'(use{k} and row{k}[{_c.NEAR_MOVING}] != 0.0)' for k in nears)}")
        for moving in (True, False):
            w(2, "if moving:" if moving else "else:")
            w(3, "for i in range(n):")
            w(4, "ax, ay, az = a[3 * i], a[3 * i + 1], a[3 * i + 2]")
            w(4, "bx, by, bz = c[3 * i], c[3 * i + 1], c[3 * i + 2]")
            if displaced:
                w(4, "bx, by, bz = ax - bx, ay - by, az - bz")
            tests = []
            for k in nears:
                start = f"_swept32((bx, by, bz), d{k})" if moving else "(bx, by, bz)"
                params = calls[k]
                tests.append(f"(use{k} & _near{k}({start}, (ax, ay, az){', ' + params if params else ''}))")
            w(4, f"mask[i] |= np.uint8({' | '.join(tests)})")
        w(0)
    for k, shape in enumerate(shapes):
        w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
        w(0, f"def _round{k}(h, m, p, common, near, first):")
        w(1, "hits = 0")
        w(1, "for r in range(p.shape[0]):")
        w(2, "row, c = p[r], common[r]")
        params = _loads(shape.layout, "row", 0)
        w(2, f"params = ({', '.join(params)}{',' if params else ''})")
        w(2, f"restitution, friction, moving, dt = c[{_c.RESTITUTION}], c[{_c.FRICTION}], c[{_c.MOVING}] != 0.0, "
             f"c[{_c.DT}]")
        w(2, "sweep = moving & first")
        w(2, f"u = ({u},)")
        if shape.skip_far:
            w(2, "nrow = near[r]")
            w(2, f"d = ({', '.join(f'nrow[{_c.NEAR_FIELD + j}]' for j in range(12))},)")
            near_params = _loads(shape.near_layout, "nrow", _c.NEAR_PARAMS)
            w(2, f"nparams = ({', '.join(near_params)}{',' if near_params else ''})")
        w(2, "for q in range(m):")
        w(3, "end = (h[3, q], h[4, q], h[5, q])")
        if shape.skip_far:
            # a path the near test rules out for this collider is one its contact does not hit:
            # skipping it is the same bits (the test is conservative, docs/collisions.md)
            w(3, "f32 = np.float32")
            w(3, "end32 = (f32(end[0]), f32(end[1]), f32(end[2]))")
            w(3, "start32 = end32 if not first else (f32(h[0, q]), f32(h[1, q]), f32(h[2, q]))")
            w(3, "if sweep:")
            w(4, "start32 = _swept32(start32, d)")
            w(3, f"if not _near{k}(start32, end32, *nparams):")
            w(4, "continue")
        w(3, "start = (h[0, q] if first else end[0], h[1, q] if first else end[1], h[2, q] if first else end[2])")
        w(3, "if sweep:")
        w(4, "start = _swept(start, u, dt)")
        w(3, f"hit, position, normal, point = _contact{k}(start, end, *params)")
        w(3, f"hit = hit & (first | (h[9, q] > {k}))")
        w(3, "velocity = (h[6, q], h[7, q], h[8, q])")
        w(3, "if moving:")
        w(4, "vx, vy, vz = _relative_bounce(velocity, point, normal, restitution, friction, u)")
        w(3, "else:")
        w(4, "vx, vy, vz = _bounce(velocity, normal, restitution, friction)")
        w(3, "# selects, not branches: a row the rule did not hit keeps its values exactly")
        w(3, "h[3, q] = np.float64(np.float32(position[0])) if hit else h[3, q]")
        w(3, "h[4, q] = np.float64(np.float32(position[1])) if hit else h[4, q]")
        w(3, "h[5, q] = np.float64(np.float32(position[2])) if hit else h[5, q]")
        w(3, "h[6, q] = vx if hit else velocity[0]")
        w(3, "h[7, q] = vy if hit else velocity[1]")
        w(3, "h[8, q] = vz if hit else velocity[2]")
        w(3, f"h[9, q] = {float(k)} if hit & first else h[9, q]")
        w(3, "hits += np.int64(hit)")
        w(1, "return hits")
        w(0)
    tables = _tables(shapes)
    for displaced in (True, False):
        suffix = "_moved" if displaced else "_from"
        w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
        w(0, f"def _gather{suffix}(x1, v, b, n, mask, index, h):")
        w(1, "m = np.int64(0)")
        w(1, "words = mask.view(np.uint64)")
        w(1, "for wd in range((n + 7) // 8):  # 8 marks at a time: most words are 0")
        w(2, "if words[wd]:")
        w(3, "for i in range(8 * wd, min(8 * wd + 8, n)):")
        w(4, "index[m] = i")
        w(4, "m += mask[i] != 0")
        w(1, "for q in range(m):")
        w(2, "i = index[q]")
        w(2, "h[3, q], h[4, q], h[5, q] = x1[i, 0], x1[i, 1], x1[i, 2]")
        if displaced:  # x1 - (x1 - x0), exact in float64: x0 up to the float32 rounding of x0 + v dt
            w(2, "h[0, q], h[1, q], h[2, q] = h[3, q] - b[i, 0], h[4, q] - b[i, 1], h[5, q] - b[i, 2]")
        else:
            w(2, "h[0, q], h[1, q], h[2, q] = b[i, 0], b[i, 1], b[i, 2]")
        w(2, "h[6, q], h[7, q], h[8, q] = v[i, 0], v[i, 1], v[i, 2]")
        w(2, "h[9, q] = -1.0")
        w(1, "return m")
        w(0)
        w(0, "@numba.njit(cache=True, **_lib.FLAGS)")
        w(0, f"def collide{suffix}(x1, v, b, {tables}, mask, index, h):")
        w(1, "n, block, hits = x1.shape[0], mask.shape[0], 0")
        w(1, "for s in range(0, n, block):")
        w(2, "e = min(s + block, n)")
        w(2, "rows = e - s")
        w(2, "a, bb, vv = x1[s:e], b[s:e], v[s:e]")
        w(2, "mask[:rows] = 0")
        nears = [k for k, shape in enumerate(shapes) if shape.near is not None]
        if nears:
            w(2, f"_mark{suffix}(a, bb, rows, {', '.join(f'n{k}' for k in nears)}, mask)")
        for k, shape in enumerate(shapes):
            if shape.near is None:
                w(2, "mask[:rows] = 1")
        w(2, f"m = _gather{suffix}(a, vv, bb, rows, mask, index, h)")
        w(2, "if m == 0:")
        w(3, "continue")
        for k in range(len(shapes)):
            w(2, f"hits{k} = _round{k}(h, m, p{k}, c{k}, n{k}, np.bool_(True))")
            w(2, f"hits += hits{k}")
        for k in range(len(shapes) - 1):  # rows a later shape moved: push-out against the earlier ones
            later = " + ".join(f"hits{j}" for j in range(k + 1, len(shapes)))
            w(2, f"if {later}:")
            w(3, f"hits += _round{k}(h, m, p{k}, c{k}, n{k}, np.bool_(False))")
        w(2, "for q in range(m):")
        w(3, "i = index[q]")
        w(3, "a[i, 0], a[i, 1], a[i, 2] = h[3, q], h[4, q], h[5, q]")
        w(3, "vv[i, 0], vv[i, 1], vv[i, 2] = h[6, q], h[7, q], h[8, q]")
        w(1, "return hits")
        w(0)


def _collision_module(shapes: tuple) -> str:
    """The source of a module holding the collision pass alone (CollisionPlan)."""
    w = _Writer()
    w(0, f'"""Generated by ecs_anim.systems.particles.codegen (version {VERSION}); do not edit.\n\n'
         f'The collision pass of {", ".join(_rule_name(s.contact) for s in shapes)}."""')
    _imports(w)
    _collision(w, shapes)
    return w.text()


def _imports(w: _Writer) -> None:
    """What every generated module imports."""
    w(0, "import numpy as np")
    w(0, "import numba")
    w(0, "from ecs_anim.systems.particles import kernel_lib as _lib")
    w(0, "from ecs_anim.systems.particles import contact as _contact")
    w(0, "from importlib import import_module as _import")
    w(0)


def _rule_name(function) -> str:
    return f"{function.__module__}.{function.__qualname__}"


def _name(rule: Rule) -> str:
    return f"{rule.function.__module__}.{rule.function.__qualname__}"


def _digest(plan, shapes, text: str) -> str:
    h = hashlib.sha256(text.encode())
    shapes = plan.shapes if isinstance(plan, CollisionPlan) else shapes
    functions = [rule.function for rule in plan.rules()] + [f for shape in shapes or () for f in shape.rules()]
    for function in functions:
        module = sys.modules.get(function.__module__)
        path = getattr(module, "__file__", None)
        if path and os.path.exists(path):
            h.update(Path(path).read_bytes())
    for module in ("ecs_anim.systems.particles.kernel_lib", "ecs_anim.components.draws",
                   "ecs_anim.systems.particles.contact", "ecs_anim.components.particles"):
        h.update(Path(importlib.util.find_spec(module).origin).read_bytes())
    return h.hexdigest()[:16]


def kernel_folder() -> Path:
    """Where the generated modules are written: beside numba's cache when NUMBA_CACHE_DIR is set,
    else the user's cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``)/ecs-anim/kernels, else a
    folder of the temporary directory."""
    from ecs_anim.systems.numba_cache import ensure_cache_dir

    ensure_cache_dir()
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / "ecs_anim_kernels"
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "ecs-anim" / "kernels"
    for folder in (base, Path(tempfile.gettempdir()) / f"ecs-anim-kernels-{os.getuid() if hasattr(os, 'getuid') else 0}"):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            if os.access(folder, os.W_OK):
                return folder
        except OSError:
            continue
    raise OSError("no writable folder for the generated particle kernels")


def load(plan, shapes: tuple | None = None):
    """Write (if new) and import the generated module of ``plan`` with the collision pass of
    ``shapes`` (or none); its kernels compile on first call."""
    collision = load(CollisionPlan(shapes)).__name__ if shapes and not isinstance(plan, CollisionPlan) else None
    text = source(plan, shapes, collision)
    name = f"ecs_anim_fused_{_digest(plan, shapes, text)}"
    if name in sys.modules:
        return sys.modules[name]
    folder = kernel_folder()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.py"
    if not path.exists() or path.read_text() != text:
        partial = path.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp")
        partial.write_text(text)
        os.replace(partial, path)  # whole or absent: another process may be importing it
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules[name] = module
    return module


def _examples(module, arguments, tables) -> list:
    """(kernel, arguments) of each kernel ``warm`` compiles: a tiny pool of the types a real pool
    has, with these rule ``arguments`` and collision ``tables`` (contact.Packed.arrays(), or None:
    without the collision pass)."""
    import numpy as np

    from ecs_anim.systems.particles import contact

    n = 8
    x = np.zeros(3 * n, np.float32)
    calls = []
    if hasattr(module, "step_range"):
        small = (x, x.copy(), x.copy(), np.zeros(n, np.float32), np.zeros(n), np.zeros(n, bool),
                 np.zeros(n, np.int64), np.zeros(PARAMS), np.uint64(0))
        calls.append((module.step_range, (0, n, n, *small, *arguments)))
        if tables is not None:
            calls.append((module.step_range_colliding, (0, n, n, *small, np.zeros(3 * n, np.float32), *tables,
                                                        *contact.scratch(n), *arguments)))
    else:  # the collision pass alone
        rows = x.reshape(n, 3)
        for kernel in (module.collide_moved, module.collide_from):
            calls.append((kernel, (rows, rows.copy(), rows.copy(), *tables, *contact.scratch(n))))
    return calls


def warm(module, arguments, tables) -> None:
    """Compile ``module``'s step kernels (or load them from numba's cache) for these rule
    ``arguments`` and collision ``tables`` by calling them once on a tiny pool (``_examples``)."""
    for kernel, example in _examples(module, arguments, tables):
        kernel(*example)


def compile_module(path: str, name: str, arguments, tables) -> None:
    """``warm`` the generated module at ``path`` (what a compile worker runs: compile_worker.run)."""
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    warm(module, arguments, tables)


def cached(module, arguments, tables) -> bool:
    """Whether numba's cache holds every kernel ``warm`` would compile (then loading them here
    takes a fraction of a second, and no worker is needed). Reads numba's cache index as numba
    does on a call (its key: the argument types, the machine, the function's bytecode); False
    when it cannot tell."""
    try:
        from numba import typeof
        from numba.core.typing.typeof import Purpose

        for kernel, example in _examples(module, arguments, tables):
            signature = tuple(typeof(value, Purpose.argument) for value in example)
            cache = kernel._cache
            if cache._index_key(signature, kernel.targetctx.codegen()) not in cache._cache_file._load_index():
                return False
        return True
    except Exception:  # numba's cache is not numba's public API: a version that differs compiles as before
        return False


_IN_PROCESS: set[threading.Thread] = set()
"""The threads compiling or loading kernels in this process now (joined at exit)."""

_EXIT = threading.Lock()
_exiting = False


@atexit.register
def _finish_compiling() -> None:
    """At exit, let a compilation in this process finish: an interpreter torn down under a thread
    inside LLVM crashes. A thread still waiting for its worker is not waited for (the worker goes
    on alone and fills numba's cache), and none starts to compile after this."""
    global _exiting
    with _EXIT:
        _exiting = True
        threads = list(_IN_PROCESS)
    for thread in threads:
        thread.join()


def _import_compiler() -> None:
    """Import numba and the kernels' libraries here, before the compile thread starts: a module
    this thread is still importing is partially initialised in the other (numba.core.caching's
    "cannot import name 'NullCache'"), and the pass would fall back to numpy for good."""
    import numba  # noqa: F401
    import numba.core.caching  # noqa: F401
    from numba.core.registry import cpu_target

    from ecs_anim.systems.particles import kernel_lib  # noqa: F401

    cpu_target.target_context  # created once, here: ``cached`` reads it from the compile thread


class Compiler:
    """The generated kernels of each plan, compiled in the background.

    ``get(plan, arguments, colliders)`` returns the module when its kernels are compiled (loaded
    from numba's cache or compiled), else starts or waits for the compilation and returns None:
    the caller steps that pool on the numpy path meanwhile. Each compilation has a thread: when
    numba's cache lacks the kernels (``cached``) it has a worker process compile them into the
    cache (compile_worker.run), then loads them from there; where no worker could be started or
    the worker failed it compiles here (an error is then this thread's to report). ``wait`` (set
    by tests and benchmarks) makes ``get`` compile here and block until the kernels are ready. A
    plan whose compilation failed is remembered with the error (``failed``); its pools stay on
    the numpy path.
    """

    def __init__(self) -> None:
        self.ready: dict[tuple, object] = {}
        self.failed: dict[tuple, str] = {}
        self.wait = False
        self._pending: dict[tuple, threading.Thread] = {}
        self._lock = threading.Lock()

    def get(self, plan, arguments, packed=None):
        """The module of ``plan`` (a Plan, or a CollisionPlan) once its kernels are compiled for
        these rule ``arguments`` and the colliders ``packed`` (contact.Packed: with their
        collision pass; None: without), else None."""
        shapes = packed.shapes if packed is not None else None
        key = (plan, shapes)
        module = self.ready.get(key)
        if module is not None or key in self.failed:
            return module
        with self._lock:
            thread = self._pending.get(key)
            if thread is None:
                _import_compiler()
                tables = packed.arrays() if packed is not None else None
                thread = threading.Thread(target=self._compile, args=(key, arguments, tables, self.wait),
                                          daemon=True, name="ecs-anim-compile")
                self._pending[key] = thread
                thread.start()
        if self.wait:
            thread.join()
        return self.ready.get(key)

    def _compile(self, key, arguments, tables, here: bool) -> None:
        plan, shapes = key
        try:
            module = load(plan, shapes)
            if not here and not cached(module, arguments, tables):
                # a worker compiles into numba's cache; then the kernels load from there
                from ecs_anim.systems.particles import compile_worker

                compile_worker.run("ecs_anim.systems.particles.codegen:compile_module", module.__file__,
                                   module.__name__, arguments, tables, lock=module.__file__ + ".lock")
            with _EXIT:
                if _exiting:
                    return  # the command ends: the cache the worker filled serves the next run
                _IN_PROCESS.add(threading.current_thread())
            warm(module, arguments, tables)  # from the cache; compiled here if the worker failed
        except Exception as exc:  # a rule numba cannot compile: its pools stay on the numpy path
            self.failed[key] = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
            names = [_name(rule) for rule in plan.rules()] + [_rule_name(f) for s in shapes or () for f in s.rules()]
            print(f"note: the fused particle pass could not be compiled for {', '.join(names)} "
                  f"({self.failed[key]}); those pools step on the numpy path", file=sys.stderr)
            return
        finally:
            with _EXIT:
                _IN_PROCESS.discard(threading.current_thread())
        self.ready[key] = module

    def join(self) -> None:
        """Wait for every compilation under way."""
        for thread in list(self._pending.values()):
            thread.join()
