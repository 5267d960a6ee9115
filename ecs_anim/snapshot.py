"""Snapshots of an App's simulated state: take one at any step, restore it later (seeking in a
viewer, resuming an interrupted bake), even in another process that loaded the same scene.

A snapshot is one pickle of everything a step reads and writes: the esper world's entities
and components, the ``__dict__`` of every simulation system (generators, derived tables,
scratch), the clock and the entity names. Objects that are the same in every load of the scene
are not copied but referred to by name (``persistent_id``): the App itself and the immutable
components of its build cache (meshes, geometry, automatic skin weights). Pickling keeps the
references between the pickled objects, so a system's list of Transforms still points at the
world's Transforms after a restore. A plugin whose state cannot be pickled as is (an open file,
a GPU buffer) gives its class ``__getstate__``/``__setstate__``, as for any pickle.
"""

from __future__ import annotations

import hashlib as _hashlib
import io as _io
import pickle as _pickle
import types as _types
from dataclasses import dataclass as _dataclass



FORMAT = 2
"""Version of the snapshot layout; a snapshot of another layout is refused."""


@_dataclass(frozen=True, slots=True)
class Snapshot:
    """The state of an App at one step, immutable: restore it as often as needed.

    time, steps : the clock when it was taken (seconds, fixed steps since time 0)
    scene_hash  : sha256 of the scene file it was taken from (restoring elsewhere is refused)
    data        : bytes, the pickled state (``len(data)`` is its size)
    """

    time: float
    steps: int
    scene_hash: str
    data: bytes
    format: int = FORMAT


def scene_hash(app) -> str:
    """sha256 (hex) of the loaded scene file's bytes, or "" for an App without a scene."""
    if app.scene is None:
        return ""
    return _hashlib.sha256(app.scene.path.read_bytes()).hexdigest()


def _simulation_systems(app) -> list:
    return list(app.stepped_systems)


def _shared(app) -> dict[int, tuple]:
    """id -> name of the objects a snapshot refers to instead of copying: the App, its build
    cache's values, and what its registries hold (each entry, and the object behind each bound
    method among an entry's fields, such as the collision hook's CollisionStep)."""
    shared = {id(app): ("app",)}
    for key, value in app._build_cache.items():
        shared[id(value)] = ("cache", key)
    seen: dict[str, int] = {}
    for registry, entries in app.registries.items():
        name = getattr(registry, "name", registry)
        where = (name, seen.setdefault(name, 0))  # by name (the nth of that name: two plugins may share one)
        seen[name] += 1
        for key, entry in entries.items():
            shared.setdefault(id(entry), ("registry", where, key))
            for field, owner in _method_owners(entry):
                shared.setdefault(id(owner), ("registry", where, key, field))
    return shared


def _method_owners(entry):
    """(field, object) for each field of a registry entry that is a bound method of an object."""
    fields = getattr(type(entry), "__slots__", ()) or tuple(getattr(entry, "__dict__", {}))
    for field in fields:
        owner = getattr(getattr(entry, field, None), "__self__", None)
        if owner is not None and not isinstance(owner, (type, _types.ModuleType)):
            yield field, owner


def _resolve(app, pid: tuple):
    """The object named ``pid`` (see _shared) in ``app``."""
    if pid[0] == "app":
        return app
    if pid[0] == "cache":
        return app._build_cache[pid[1]]
    name, nth = pid[1]
    entries = [e for r, e in app.registries.items() if getattr(r, "name", r) == name][nth]
    entry = entries[pid[2]]
    return entry if len(pid) == 3 else getattr(entry, pid[3]).__self__


class _Pickler(_pickle.Pickler):
    def __init__(self, file, shared: dict[int, tuple]):
        super().__init__(file, protocol=5)
        self._shared = shared

    def persistent_id(self, obj):
        return self._shared.get(id(obj))


class _Unpickler(_pickle.Unpickler):
    def __init__(self, file, app):
        super().__init__(file)
        self._app = app

    def persistent_load(self, pid):
        try:
            return _resolve(self._app, pid)
        except (KeyError, AttributeError, IndexError):
            raise ValueError(f"the snapshot refers to {pid!r}, which this App does not have "
                             f"(was it built with other plugins?)") from None


def take(app) -> Snapshot:
    """The App's state now (see the module's docstring)."""
    state = {
        **app.world_tables(),
        "systems": [(type(s).__qualname__, s.__dict__) for s in _simulation_systems(app)],
        "clock": app.clock,
        "names": app.names,
        "seed": app.seed,
        "world_resources": app.world_resources(),  # the TransformTable: the world's Transforms are its rows
    }
    buffer = _io.BytesIO()
    try:
        _Pickler(buffer, _shared(app)).dump(state)
    except (TypeError, AttributeError, _pickle.PicklingError) as exc:
        raise TypeError(f"the App's state cannot be snapshot: {exc} (a component or system holding it "
                        f"needs __getstate__/__setstate__)") from exc
    return Snapshot(app.clock.time, app.clock.steps, scene_hash(app), buffer.getvalue())


def restore(app, snapshot: Snapshot) -> None:
    """Put the App back in the state of ``snapshot``; the next step is the one that followed it.
    The App must have loaded the same scene file (same hash) with the same systems."""
    if snapshot.format != FORMAT:
        raise ValueError(f"snapshot format {snapshot.format} is not this version's ({FORMAT})")
    here = scene_hash(app)
    if snapshot.scene_hash != here:
        raise ValueError(f"the snapshot is of another scene (scene hash {snapshot.scene_hash[:12]}), "
                         f"this App has {here[:12] or 'no scene'}")
    state = _Unpickler(_io.BytesIO(snapshot.data), app).load()
    systems = _simulation_systems(app)
    names = [type(s).__qualname__ for s in systems]
    if names != [name for name, _ in state["systems"]]:
        raise ValueError(f"the snapshot was taken with the systems {[n for n, _ in state['systems']]}, "
                         f"this App runs {names}")
    app.set_world_tables(state)
    for system, (_, attributes) in zip(systems, state["systems"]):
        system.__dict__.clear()
        system.__dict__.update(attributes)
    clock = state["clock"]
    for field in type(clock).__slots__:
        setattr(app.clock, field, getattr(clock, field))
    app.names.clear()
    app.names.update(state["names"])
    app.name_of.clear()
    app.name_of.update({entity: name for name, entity in app.names.items()})
    app.seed = state["seed"]
    app.set_world_resources(state["world_resources"])
