"""Particles: one emitter's fixed pool of particles as struct-of-arrays float32 numpy."""

from __future__ import annotations

import inspect as _inspect
import sys as _sys
import weakref as _weakref
from dataclasses import dataclass, field

import numpy as np

FIELDS = {"position": np.float32, "velocity": np.float32, "color": np.float32, "age": np.float32,
          "birth": np.float64, "dying": np.bool_}
"""The per-particle fields a rule may name: a rule's parameter called ``position`` receives each
particle's position (an (x, y, z) tuple of float32; velocity and color alike), ``age`` a float32,
``birth`` a float64, ``dying`` a bool. A value a rule writes is rounded to the field's type."""

_np_bool = np.bool_

VECTORS = ("position", "velocity", "color")
"""The fields of three components, handed to and returned by rules as (x, y, z) tuples."""


def _f32(*shape) -> np.ndarray:
    return np.zeros(shape, dtype=np.float32)


@dataclass(slots=True)
class Particles:
    """Fixed pool of one emitter's particles; index i is one particle for its whole life.

    The pool is full from time 0 on: a dead particle is replaced in place by a newborn, so a
    renderer draws all ``count`` particles every frame.

    position : (N, 3) float32, metres, world space
    velocity : (N, 3) float32, metres per second, world space
    color    : (N, 3) float32, linear RGB (color + u * color_variation, may exceed 1)
    age      : (N,)   float32, seconds since birth (time - birth, set by AgingSystem each step)
    birth    : (N,)   float64, seconds, the clock time each particle was born (before 0 while prewarming)
    mass     : (N,)   float32, kilograms
    dying    : (N,)   bool, marked by AgingSystem at the end of a step: the particle is dead at
               the next step's time and EmissionSystem replaces it at the start of that step
    born     : (k,)   int64, SORTED indices of the particles born in the current step (all N at
               time 0); dynamics and aging rely on the order to handle them block by block
    emitted  : whether the initial ``count`` particles exist (False until the time-0 evaluation)
    uniform_mass : the one mass of every particle (kg), or None if masses differ; DynamicsSystem
               uses the scalar path when set, so a plugin writing ``mass`` per particle sets None
    stream   : the 64-bit key of the emitter's draws (components/draws.py), set by EmissionSystem.reset
    deferred : EmissionSystem left this step's births to DynamicsSystem's fused step (systems/particles/fused_step.py)
    aged     : the fused step aged the pool this step, so AgingSystem leaves it
    """

    count: int
    position: np.ndarray = None
    velocity: np.ndarray = None
    color: np.ndarray = None
    age: np.ndarray = None
    birth: np.ndarray = None
    mass: np.ndarray = None
    dying: np.ndarray = None
    born: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    emitted: bool = False
    uniform_mass: float | None = None
    stream: int = 0
    deferred: bool = False
    aged: bool = False
    _scratch: np.ndarray | None = None
    _force: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.count
        for name, shape in (("position", (n, 3)), ("velocity", (n, 3)), ("color", (n, 3)), ("age", (n,)), ("mass", (n,))):
            if getattr(self, name) is None:
                setattr(self, name, _f32(*shape))
        if self.birth is None:
            self.birth = np.zeros(n, dtype=np.float64)
        if self.dying is None:
            self.dying = np.zeros(n, dtype=bool)

    def __len__(self) -> int:
        return self.count

    @property
    def scratch(self) -> np.ndarray:
        """(N, 3) float32 work array that force kinds may overwrite freely (allocated on first use)."""
        if self._scratch is None:
            self._scratch = _f32(self.count, 3)
        return self._scratch

    @property
    def force(self) -> np.ndarray:
        """(N, 3) float32 newtons: where DynamicsSystem sums non-uniform forces (first use allocates)."""
        if self._force is None:
            self._force = _f32(self.count, 3)
        return self._force


_ROW = np.dtype((np.void, 12))


def rows(array: np.ndarray) -> np.ndarray:
    """An (N, 3) float32 C-contiguous array seen as (N,) 12-byte items: np.take/np.put on rows
    through this view are several times faster than ``array[index]`` fancy indexing."""
    return array.view(_ROW).reshape(len(array))


def put_rows(array: np.ndarray, index: np.ndarray, values) -> None:
    """``array[index] = values`` for an (N, 3) float32 array; ``values`` is (k, 3) or one (3,) row."""
    values = np.ascontiguousarray(values, dtype=np.float32).reshape(-1, 3)
    np.put(rows(array), index, rows(values))


def block_bounds(index: np.ndarray, n: int, chunk: int) -> np.ndarray:
    """For sorted indices into a pool of ``n``, cut in blocks [s, s + chunk): ``index[b[j]:b[j+1]]``
    are the indices that fall in block j (so a blocked pass touches them while the block is in cache)."""
    return np.searchsorted(index, np.arange(0, n + chunk, chunk))


def to_json(pool: Particles) -> dict:
    """The pool for ``inspect --json`` (docs/cli.md), in pool order, as plain Python floats."""
    return {
        "position": pool.position.tolist(),
        "velocity": pool.velocity.tolist(),
        "color": pool.color.tolist(),
        "age": pool.age.tolist(),
    }


def summary(pool: Particles) -> str:
    """One line for people: count, position bounds, speed and age ranges (never whole arrays)."""
    if not pool.emitted or pool.count == 0:
        return f"{pool.count} particles, not emitted yet"
    lo, hi = pool.position.min(axis=0), pool.position.max(axis=0)
    speed = np.sqrt(np.einsum("ij,ij->i", pool.velocity, pool.velocity))
    fmt = lambda v: "(" + ", ".join(f"{x:.3g}" for x in v) + ")"  # noqa: E731
    return (f"{pool.count} particles in {fmt(lo)}..{fmt(hi)}, speed {speed.min():.3g}..{speed.max():.3g} m/s, "
            f"age {pool.age.min():.3g}..{pool.age.max():.3g} s")


def rule_inputs(function) -> tuple[str, ...]:
    """The names a rule function takes, in order (each is a field, a draw stream or a parameter)."""
    try:
        return _INPUTS[function]
    except (KeyError, TypeError):  # not seen yet, or not hashable
        names = tuple(_inspect.signature(function).parameters)
    try:
        _INPUTS[function] = names
    except TypeError:
        pass
    return names


_INPUTS: _weakref.WeakKeyDictionary = _weakref.WeakKeyDictionary()
"""rule_inputs of each function seen (read every step of every pool: ``inspect.signature`` took
a tenth of the numpy path's step)."""


def compile_problem(function) -> str | None:
    """Why the rule ``function`` cannot be fused into the compiled particle pass, or None: the
    generated kernel imports it by module and name, so it must be a plain function at the top
    level of an importable module (numba then compiles it; the numpy path calls it as it is)."""
    if function is None:
        return "it has no rule function (only a numpy form)"
    if not _inspect.isfunction(function):
        return f"its rule {function!r} is not a plain function"
    module, name = function.__module__, function.__qualname__
    loaded = _sys.modules.get(module) if module not in (None, "__main__") else None
    if loaded is None or "<" in name or "." in name or getattr(loaded, name, None) is not function:
        return (f"its rule {module}.{name} is not a function at the top level of an importable module "
                "(the fused kernel imports it by name)")
    return None


def rule_value(value):
    """A rule parameter as the compiled kernel and numpy both type it: Python numbers become
    numpy scalars (float64, int64), sequences arrays; numpy values stay as they are (so a rule
    gives the same bits on both paths: a Python float beside a float32 column would stay float32
    in numpy but be float64 in the kernel)."""
    if isinstance(value, (bool, _np_bool)):
        return np.bool_(value)
    if isinstance(value, float):
        return np.float64(value)
    if isinstance(value, int):
        return np.int64(value)
    if isinstance(value, (list, tuple)):
        return np.ascontiguousarray(value)
    if isinstance(value, np.ndarray) and not value.flags.c_contiguous:
        return np.ascontiguousarray(value)
    return value


def field_columns(array: np.ndarray, name: str, start: int, stop: int):
    """The rows [start, stop) of a pool field as a rule receives them in numpy: a tuple of three
    column views for a vector field, else the slice."""
    if name in VECTORS:
        return tuple(array[start:stop, axis] for axis in range(3))
    return array[start:stop]


def store_field(array: np.ndarray, name: str, start: int, stop: int, value) -> None:
    """Write a rule's value for rows [start, stop) into the pool field (rounded to its type)."""
    if name in VECTORS:
        for axis in range(3):
            array[start:stop, axis] = value[axis]
    else:
        array[start:stop] = value


def select(condition, a, b):
    """``a`` where ``condition`` holds, else ``b``: np.where on numpy columns; in a compiled rule
    (systems/particles/kernel_lib.py) ``a if condition else b`` on one particle's scalars. Rules
    written with it (and numpy's elementwise functions) run unchanged on both paths."""
    return np.where(condition, a, b)
