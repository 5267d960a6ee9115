"""Stages, the System base class, named system sets and the once-per-load sort of systems inside a stage."""

from __future__ import annotations

from dataclasses import dataclass
from functools import total_ordering
from typing import ClassVar, Iterable


@total_ordering
@dataclass(frozen=True, slots=True)
class Stage:
    """A phase of a tick: every system names its ``stage``, and stages run in ``rank`` order
    (inside one, systems order by before/after and named sets). The list is open: the engine
    defines only RENDER (drawing, once per drawn frame, never in a simulation step); the
    simulation's stages belong to the plugins that fill them (systems/core/stages.py: keyframing 0,
    emission 1, dynamics 2, aging 3, skinning 4), and a plugin adds its own anywhere between
    them with ``Stage("cloth", 2.5)``. Stages compare by rank; two stages of one rank and other
names are refused when the systems are sorted (a ScheduleError naming both), since they would
run as one."""

    name: str
    rank: float

    def __eq__(self, other) -> bool:
        return isinstance(other, Stage) and self.rank == other.rank

    def __lt__(self, other: "Stage") -> bool:
        return self.rank < other.rank

    def __hash__(self) -> int:
        return hash(self.rank)

    def __repr__(self) -> str:
        return f"Stage({self.name!r}, {self.rank:g})"


Stage.RENDER = Stage("render", float("inf"))


class System:
    """Behaviour that runs over components once per step of its stage.

    Subclasses set ``stage`` and implement ``process(dt)``; ``dt`` is the step in seconds
    just taken (0 on the first evaluation at time 0). ``reset()`` runs after the world is
    built or rebuilt (load and restart), before the first evaluation. ``self.app`` is the
    owning App; ``self.query(A, B)`` yields ``(entity, (a, b))`` in this app's world.
    """

    stage: ClassVar[Stage]
    app: "App"  # noqa: F821 - the owning ecs_anim.app.App, set by App.add_system
    carries: ClassVar[tuple | None] = None
    """For a system that ``simulates()``: the component types whose values it carries from one
    step to the next (the particle systems: Particles). With it, and the system's own attributes
    (kept by a shallow copy), the App saves a step's state cheaply to show a time between two
    steps; None (unknown) makes it take a whole snapshot instead (docs/architecture.md, time)."""

    def reset(self) -> None:
        """Called after every (re)build of the world; re-create derived state here."""

    def process(self, dt: float) -> None:  # pragma: no cover - abstract
        raise TypeError(f"{type(self).__name__} must implement process(dt)")

    def simulates(self) -> bool:
        """Whether this system's state at time t depends on the steps taken to reach it (a
        simulation: particles), after ``reset()``. A system whose ``process`` at any clock time
        gives that time's state by itself (keyframes, world matrices, bones, skins) returns
        False, so the App evaluates it at any time without stepping (docs/architecture.md,
        time). The default, True, is always safe."""
        return True

    def query(self, *component_types):
        """``self.app.query``: ``(entity, a)`` for one type, ``(entity, (a, b))`` for several."""
        return self.app.query(*component_types)


@dataclass(frozen=True, slots=True)
class SystemSet:
    """A named group of systems that other systems order against, as in Bevy
    (``TransformSystem::TransformPropagate``): ``app.add_system(S(), after=INTEGRATION)``
    runs S after every system in the set, whichever classes those are. A system joins sets
    with ``app.add_system(S(), in_set=...)``; sets compare by name. The built-in sets are
    defined by the plugins that fill them (keyframing and propagation in systems/core/plugin.py,
    emission, forces, integration and aging in systems/particles/plugin.py, collision in
    systems/particles/collision.py, bones and skinning in systems/skinning/plugin.py)."""

    name: str

    def __repr__(self) -> str:
        return f"SystemSet({self.name!r})"


def as_tuple(x) -> tuple:
    """``before=``/``after=``/``in_set=`` as a tuple: None, one item, or a list of them."""
    if x is None:
        return ()
    if isinstance(x, (list, tuple, set)):
        return tuple(x)
    return (x,)


class ScheduleError(Exception):
    """Systems that cannot be ordered (a cycle, or before/after across stages)."""


def sort_systems(entries: Iterable[tuple[System, tuple, tuple, tuple]]) -> list[System]:
    """Order systems by stage, then by before/after constraints inside the stage; ties keep
    registration order. Entries are (system, before, after, sets); before and after name
    system classes or SystemSets (a set stands for each system in it). Constraints naming
    systems or sets that are not registered are ignored (so a plugin may order against an
    optional one)."""
    entries = list(entries)
    _check_ranks(entries)
    by_type = {type(s): s for s, _, _, _ in entries}
    members: dict[SystemSet, list[type]] = {}
    for system, _, _, sets in entries:
        for system_set in sets:
            members.setdefault(system_set, []).append(type(system))

    def targets(names) -> list[type]:
        found = []
        for name in names:
            found.extend(members.get(name, ()) if isinstance(name, SystemSet) else (name,) if name in by_type else ())
        return found

    edges: dict[type, set[type]] = {type(s): set() for s, _, _, _ in entries}  # a -> b: a runs first
    for system, before, after, _ in entries:
        me = type(system)
        for other in targets(before):
            if other is not me:
                _check_same_stage(system, by_type[other], "before")
                edges[me].add(other)
        for other in targets(after):
            if other is not me:
                _check_same_stage(system, by_type[other], "after")
                edges[other].add(me)
    order = {type(s): i for i, (s, _, _, _) in enumerate(entries)}
    indegree = {t: 0 for t in edges}
    for following in edges.values():
        for t in following:
            indegree[t] += 1
    ready = sorted((t for t, d in indegree.items() if d == 0), key=lambda t: (by_type[t].stage, order[t]))
    result: list[System] = []
    while ready:
        t = ready.pop(0)
        result.append(by_type[t])
        for nxt in edges[t]:
            indegree[nxt] -= 1
            if indegree[nxt] == 0:
                ready.append(nxt)
        ready.sort(key=lambda t: (by_type[t].stage, order[t]))
    if len(result) != len(entries):
        stuck = sorted(t.__name__ for t, d in indegree.items() if d > 0)
        raise ScheduleError("systems cannot be ordered, their before/after form a cycle: " + " -> ".join(stuck))
    return sorted(result, key=lambda s: s.stage)  # stable: keeps the constraint order in a stage


def _check_ranks(entries) -> None:
    """Two stages of one rank would run as one, in no order a reader could see: refuse them."""
    seen: dict[float, tuple[Stage, System]] = {}
    for system, _, _, _ in entries:
        stage = system.stage
        first = seen.setdefault(stage.rank, (stage, system))
        if first[0].name != stage.name:
            raise ScheduleError(
                f"stages {first[0].name!r} ({type(first[1]).__name__}) and {stage.name!r} ({type(system).__name__}) "
                f"both have rank {stage.rank:g}: two stages of one rank would run as one; give one of them a rank "
                f"of its own (e.g. Stage({stage.name!r}, {stage.rank + 0.5:g}))")


def _check_same_stage(a: System, b: System, relation: str) -> None:
    if a.stage != b.stage:
        raise ScheduleError(
            f"{type(a).__name__} (stage {a.stage.name.upper()}) cannot run {relation} {type(b).__name__} "
            f"(stage {b.stage.name.upper()}): before/after only order systems inside one stage"
        )
