"""Memory a scene asks for, estimated before anything is allocated, against what the machine has.

A pool of 50 million particles or a 4096 x 4096 sphere is allowed by the schema, but on a
machine (or under an address-space limit) without the memory numpy would raise MemoryError
half-way through building, or the GL driver would crash while drawing. Builders call
``reserve`` with their estimate before allocating; the scene's running total is refused with
the figures when it exceeds what is available.
"""

from __future__ import annotations

import resource as _resource

BYTES_PER_PARTICLE = 100
"""Peak bytes per particle: 77 measured while building and stepping (state, birth time, force
and scratch rows, the death rule's draws), plus room for the renderer's instance buffers."""

BYTES_PER_VERTEX = 500
"""Peak bytes per mesh vertex while a primitive is built, subdivided and its normals and edges
found (460 measured for a 1024 x 1024 sphere)."""


class MemoryPlan:
    """A typed resource: the bytes the scene being built has reserved so far."""

    def __init__(self) -> None:
        self.planned = 0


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


def reserve(ctx, nbytes: int, what: str, node=None, key: str | None = None) -> bool:
    """Add ``nbytes`` (``what`` says for what) to the scene's total; False, with a located
    problem giving the figures, when the total exceeds the memory available."""
    plan = ctx.app.init_resource(MemoryPlan)
    plan.planned += nbytes
    planned = plan.planned
    available = available_bytes()
    if available is None or planned <= available:
        return True
    total = f" ({_gb(planned)} with the rest of the scene)" if planned > nbytes else ""
    ctx.error(f"{what} needs about {_gb(nbytes)} of memory{total}, more than the {_gb(max(available, 0))} "
              f"available to this process; nothing was allocated", node, key)
    return False


def _gb(nbytes: int) -> str:
    return f"{nbytes / 1e9:.2f} GB" if nbytes >= 1e8 else f"{nbytes / 1e6:.0f} MB"
