"""Seeking an App to any time, backwards included, with the state a fresh run would have.

The viewer's timeline bar, Left, Home and End go through :class:`Timeline`. A seek to time t
gives exactly (bit for bit, particles and random generators included) the state that a fresh
load's ``advance_to(t)`` gives: the steps to the last one at or before t at the current timestep,
then t itself (docs/architecture.md, time). It restores the nearest
kept snapshot at or before the target and simulates the remaining steps, so a seek costs at
most ``every`` steps once the range has been visited; snapshots are kept every ``every``
steps of play and of each seek.

A snapshot is only valid for the scene and timestep it was taken under: a reload or a
timestep change (+/-) drops them. The state reached by playing after a timestep change is not
a fresh run's (its first steps were at the old timestep), so none is kept from it; the next
seek re-simulates from time 0 at the new timestep.
"""

from __future__ import annotations

import math

import bisect as _bisect

DEFAULT_EVERY = 100
"""Steps between snapshots (1 s at the default 10 ms timestep)."""


class Timeline:
    """Snapshots of one App every ``every`` steps, and seeks that use them.

    furthest : seconds, the latest time reached (the bar's end when the scene has no duration)
    """

    def __init__(self, app, every: int = DEFAULT_EVERY):
        self.app = app
        self.every = max(int(every), 1)
        self._key = None
        self._steps: list[int] = []  # sorted step counts with a snapshot
        self._snapshots: dict[int, object] = {}
        self.furthest = 0.0

    # ---- bookkeeping ------------------------------------------------------------------
    def _fresh(self) -> bool:
        """Whether the App's state is a fresh run's (no timestep change since time 0)."""
        c = self.app.clock
        return c.origin_steps == 0 and c.origin_time == 0.0

    def _check_key(self) -> None:
        key = (id(self.app.scene), self.app.clock.timestep)
        if key != self._key:
            self._key = key
            self._steps.clear()
            self._snapshots.clear()

    def record(self) -> None:
        """Keep a snapshot of the current state if it is due (call after steps are taken)."""
        c = self.app.clock
        self.furthest = max(self.furthest, c.time)
        if not self._fresh():
            return
        self._check_key()
        last = self._steps[-1] if self._steps else 0
        if c.steps >= last + self.every and c.steps not in self._snapshots:
            self._keep(c.steps)

    def _keep(self, steps: int) -> None:
        if not hasattr(self.app, "snapshot"):  # an App without snapshots: seeks re-simulate from 0
            return
        self._snapshots[steps] = self.app.snapshot()
        _bisect.insort(self._steps, steps)

    # ---- seeking ----------------------------------------------------------------------
    def steps_for(self, time: float) -> int:
        """Step count of the last step at or before ``time`` at the current timestep (>= 0)."""
        return max(int(math.floor(time / self.app.clock.timestep + 1e-9)), 0)

    def seek(self, time: float) -> int:
        """Go to ``time`` (seconds, >= 0), evaluated at that time itself (``App.advance_to``:
        between two steps, or with no steps at all for a scene with nothing to simulate);
        returns the steps simulated to get there."""
        app = self.app
        if hasattr(app, "simulates") and not app.simulates():
            self.furthest = max(self.furthest, app.clock.time)
            playing = app.clock.playing
            app.advance_to(time)
            app.clock.accumulator, app.clock.playing = 0.0, playing
            return 0
        taken = self.seek_steps(self.steps_for(time))
        if hasattr(app, "simulates"):
            playing = app.clock.playing
            app.advance_to(time)  # from the step at or before it: the remainder, if any
            app.clock.accumulator, app.clock.playing = 0.0, playing
        return taken

    def seek_steps(self, target: int) -> int:
        """Go to the state after ``target`` fixed steps from time 0; playback state is kept."""
        app = self.app
        c = app.clock
        playing = c.playing
        self.furthest = max(self.furthest, c.time)
        self._check_key()
        here = c.steps if self._fresh() else -1
        i = _bisect.bisect_right(self._steps, target) - 1
        base = self._steps[i] if i >= 0 else 0
        if not here <= target or here < base:  # the current state is not on the way: jump
            if base > 0:
                app.restore(self._snapshots[base])
            else:
                app.restart()
        taken = 0
        while c.steps < target:
            n = min(target - c.steps, self.every - c.steps % self.every)
            app.step(n)
            taken += n
            if c.steps % self.every == 0 and c.steps not in self._snapshots:
                self._keep(c.steps)
        c.accumulator = 0.0
        c.playing = playing
        self.furthest = max(self.furthest, c.time)
        return taken


def world_digest(app) -> str:
    """A SHA-256 of the App's simulated state: the clock's time and steps, every entity's
    components (arrays by dtype, shape and bytes; numbers by repr) and the random generator
    states its systems hold. Two Apps with equal digests hold bit-identical state; the state
    file of ``play`` records it, so a test compares a window's state with a fresh run's.
    A system's other attributes (scratch buffers, caches) are not state and are left out, and so
    are a component's private ones (a leading ``_``: Particles' scratch and force sums, a
    Transform's link to its table)."""
    import hashlib

    import numpy as np

    digest = hashlib.sha256()
    seen: set[int] = set()

    def add(value, depth: int = 0, generators_only: bool = False) -> None:
        if isinstance(value, np.random.Generator):
            digest.update(repr(value.bit_generator.state).encode())
        elif isinstance(value, np.ndarray):
            if not generators_only:
                digest.update(f"{value.dtype}{value.shape}".encode())
                digest.update(np.ascontiguousarray(value).tobytes())
        elif value is None or isinstance(value, (bool, int, float, str, np.generic)):
            if not generators_only:
                digest.update(repr(value).encode())
        elif depth > 4 or id(value) in seen:
            return
        elif isinstance(value, (list, tuple)):
            for item in value:
                add(item, depth + 1, generators_only)
        elif isinstance(value, dict):
            for key in sorted(value, key=repr):
                add(key, depth + 1, generators_only)
                add(value[key], depth + 1, generators_only)
        else:
            seen.add(id(value))
            names = getattr(type(value), "__slots__", None) or sorted(getattr(value, "__dict__", {}))
            if not generators_only:
                digest.update(type(value).__name__.encode())
            for name in names:
                if name != "app" and not name.startswith("_") and hasattr(value, name):
                    add(getattr(value, name), depth + 1, generators_only)

    add((app.clock.time, app.clock.steps))
    for name in sorted(app.names):
        digest.update(name.encode())
        for component in sorted(app.components_of(app.names[name]), key=lambda c: type(c).__name__):
            add(component)
    for system in app.systems:
        add(system, generators_only=True)
    return digest.hexdigest()
