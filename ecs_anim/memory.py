"""Memory a scene asks for, estimated before anything is allocated, against what the machine has.

A pool of 50 million particles or a 4096 x 4096 sphere is allowed by the schema, but on a
machine (or under an address-space limit) without the memory numpy would raise MemoryError
half-way through building, or the GL driver would crash while drawing. Builders call
``reserve`` with their estimate before allocating; the scene's running total is refused with
the figures when it exceeds what is available.
"""

from __future__ import annotations

import resource as _resource
import sys as _sys

BYTES_PER_PARTICLE = 100
"""Peak bytes per particle while the pool is built and stepped: 77 measured (state, birth time,
force and scratch rows, the death rule's draws)."""

BYTES_PER_VERTEX = 500
"""Peak bytes per mesh vertex while a primitive is built, subdivided and its normals and edges
found (460 measured for a 1024 x 1024 sphere)."""

COMPILER_BYTES = 400_000_000
"""Address space numba and its LLVM take to compile the particle kernels: 322 MB measured
(a 1,000-particle scene's process before and after its first step), reserved by the first
pool of a process that has not loaded numba yet. Under ``ulimit -v`` LLVM otherwise aborts
the process (SIGABRT, "Unable to allocate section memory") instead of raising."""

RENDERER_BYTES = 700_000_000
"""Address space of a headless GL context and its first frame (EGL, Mesa's llvmpipe and its
threads and shader compiler): 630 MB measured for a one-sphere scene."""

RENDER_BYTES_PER_PARTICLE = 300
"""What drawing adds per particle (instance buffers here and in the driver, bounds, the
shadow pass): 250 measured between 1M and 6M particles."""

RENDER_BYTES_PER_VERTEX = 450
"""What drawing adds per mesh vertex (vertex, normal and edge buffers, the driver's copies):
360 measured for a 1,000 x 1,000 sphere."""


class MemoryPlan:
    """A typed resource: the bytes the scene being built has reserved so far (with what drawing
    it adds, when it will be drawn) and the memory available when the build began."""

    def __init__(self) -> None:
        self.planned = 0
        self.compiler = False
        self.renderer = False
        self.drawn = 0  #: the part of ``planned`` that drawing adds (with a Drawing resource)
        self.drawing = 0  #: what drawing the items would add (counted whether or not they are drawn)
        self.available = available_bytes()


class Drawing:
    """A typed resource a command that draws (render, play) inserts before it loads the scene:
    the build then reserves what drawing each item adds, and the GL context, so a scene too
    big to draw is refused before anything is allocated (validate, inspect and bake draw
    nothing and do not count it)."""

    def __init__(self, command: str) -> None:
        self.command = command


def available_bytes() -> int | None:
    """Bytes this process may still allocate: the smaller of the kernel's MemAvailable and what
    is left under the address-space limit (``ulimit -v``); None when neither is known."""
    limits = []
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    limits.append(int(line.split()[1]) * 1024)
    except OSError:
        pass
    soft, _ = _resource.getrlimit(_resource.RLIMIT_AS)
    if soft != _resource.RLIM_INFINITY:
        limits.append(soft - _address_space_used())
    return min(limits) if limits else None


def _address_space_used() -> int:
    try:
        with open("/proc/self/statm") as f:
            import os

            return int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return 0


def start(app) -> None:
    """A scene's build begins: nothing reserved yet."""
    app.insert_resource(MemoryPlan())


def reserve(ctx, nbytes: int, what: str, node=None, key: str | None = None, *, render: int = 0,
            compiles: bool = False) -> bool:
    """Add ``nbytes`` (``what`` says for what) to the scene's total; False, with a located
    problem giving the figures, when the total exceeds the memory available when the build
    began. ``render``: the bytes drawing the item adds, counted (with RENDERER_BYTES once) when
    the app has a Drawing resource; ``compiles``: the item runs compiled (numba) kernels, whose
    compiler needs COMPILER_BYTES once per process."""
    app = ctx.app
    plan = app.init_resource(MemoryPlan)
    drawing = app.get_resource(Drawing)
    need = nbytes
    if compiles and not plan.compiler and "numba" not in _sys.modules:
        plan.compiler = True
        need += COMPILER_BYTES
    drawn = 0
    plan.drawing += render
    if drawing is not None and render:
        drawn = render + (0 if plan.renderer else RENDERER_BYTES)
        plan.renderer = True
    plan.planned += need + drawn
    plan.drawn += drawn
    planned, available = plan.planned, plan.available
    if available is None or planned <= available:
        return True
    fits_undrawn = planned - plan.drawn <= available
    plan.planned -= need + drawn  # refused: what follows is judged without it
    plan.drawn -= drawn
    rest = " and the kernel compiler" if plan.compiler else ""
    total = f" ({_gb(planned)} with the rest of the scene{rest})" if planned > nbytes + drawn else ""
    drawing_part = f" to simulate and {_gb(drawn)} more to draw with {drawing.command}, its GL context included" if drawn else ""
    message = (f"{what} needs about {_gb(nbytes)} of memory{drawing_part}{total}, more than the "
               f"{_gb(max(available, 0))} available to this process; nothing was allocated")
    if drawn and fits_undrawn:
        message += " (validate, inspect and bake do not draw, and fit)"
    ctx.error(message, node, key)
    return False


def drawing_note(app) -> str | None:
    """For ``validate``: a note when the loaded scene fits in memory but drawing it would not
    (render and play refuse it, validate, inspect and bake run)."""
    plan = app.get_resource(MemoryPlan)
    if plan is None or plan.available is None or not plan.drawing or app.get_resource(Drawing) is not None:
        return None
    need = plan.planned + plan.drawing + RENDERER_BYTES
    if need <= plan.available:
        return None
    return (f"drawing this scene needs about {_gb(need)} of memory, more than the {_gb(max(plan.available, 0))} "
            f"available to this process: render and play refuse it; validate, inspect and bake do not draw")


def _gb(nbytes: int) -> str:
    return f"{nbytes / 1e9:.2f} GB" if nbytes >= 1e8 else f"{nbytes / 1e6:.0f} MB"
