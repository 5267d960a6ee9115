"""The App: one isolated esper world, its plugins, systems, registries and clock."""

from __future__ import annotations

import importlib as _importlib
import importlib.metadata as _metadata
import itertools as _itertools
import time as _time
import zlib as _zlib
from dataclasses import dataclass as _dataclass
from pathlib import Path as _Path
from typing import Any as _Any, Callable as _Callable, ClassVar as _ClassVar, TypeVar as _TypeVar

import esper as _esper
import numpy as _np

from .schedule import Stage as _Stage, System as _System, as_tuple as _as_tuple, sort_systems as _sort_systems
from .schema import AnyValue as _AnyValue, Schema as _Schema
from . import registries as _registries
from .build import BuildContext, ComponentKind
from .errors import PluginError

TIMESTEPS_MS = (1, 5, 10, 50, 100, 500, 1000)
"""The timesteps that + and - cycle through, in milliseconds (docs/cli.md)."""

_world_ids = _itertools.count()
_T = _TypeVar("_T")


class Plugin:
    """A named unit that registers components (with YAML key and schema) and systems.

    Subclass, set ``name`` and implement ``build(app)``; built-ins are written the same way.
    """

    name: _ClassVar[str] = ""

    def build(self, app: "App") -> None:  # pragma: no cover - abstract
        raise TypeError(f"{type(self).__name__} must implement build(app)")


@_dataclass(slots=True)
class Clock:
    """Simulation time state. ``time`` advances by ``timestep`` seconds per fixed step."""

    timestep: float = 0.01  #: seconds per fixed step
    time: float = 0.0  #: seconds of simulated time
    steps: int = 0  #: fixed steps taken since time 0
    playing: bool = False  #: whether update() advances time
    accumulator: float = 0.0  #: real seconds not yet simulated (play mode)
    origin_time: float = 0.0  #: time when the timestep last changed
    origin_steps: int = 0  #: steps taken when the timestep last changed
    duration: float | None = None  #: seconds; play loops here when set


@_dataclass(slots=True)
class Inspector:
    """How a component shows up in ``inspect``: JSON fields and a one-line summary."""

    component: type
    key: str | None
    to_json: _Callable[[_Any], _Any]
    summary: _Callable[[_Any], str] | None = None


class App:
    """Owns one esper world, the registered plugins and the simulation clock.

    ``App()`` loads the built-in plugins and those found through the ``ecs_anim.plugins``
    entry-point group; ``App(plugins=[...])`` loads only the ones given (tests).
    """

    def __init__(self, plugins: list | None = None, *, entry_points: bool | None = None):
        self.world = f"ecs_anim_{next(_world_ids)}"
        self.components: dict[str, ComponentKind] = {}
        self.settings_schema: dict[str, _Schema] = {}
        self.registries: dict[str, dict[str, _Any]] = {}
        self.inspectors: list[Inspector] = []
        self.resources: dict[type, _Any] = {}  #: type -> the one resource of that type
        self.plugins: dict[str, Plugin] = {}
        self._entries: list[tuple[_System, tuple, tuple, tuple]] = []  # system, before, after, sets
        self._systems: list[_System] | None = None
        self._stepped: list[_System] = []  # the systems of a simulation step: all but RENDER's
        self.names: dict[str, int] = {}
        self.name_of: dict[int, str] = {}
        self.settings: dict[str, _Any] = {}
        self.seed = 0
        self.scene = None
        self.clock = Clock()
        self._between = None  # between two steps: the snapshot of the step before (advance_to)
        self._simulating: bool | None = None  # simulates(), once per (re)build
        self.profile: dict[str, list[float]] | None = None
        self.checking = False  #: a load only to check the scene (validate): systems may skip work that only makes state
        self._build_cache: dict = {}
        self._world_resources: list[type] = []  # the resources made afresh with each world
        _esper.switch_world(self.world)
        from .commands import ENGINE_COMMANDS

        for name, command in ENGINE_COMMANDS.items():
            self.register(_registries.COMMANDS, name, command)
        if plugins is None:
            for plugin, label in default_plugins(entry_points=True if entry_points is None else entry_points):
                self.add_plugin(plugin, label=label)
            return
        for plugin in plugins:
            self.add_plugin(plugin)
        if entry_points:
            for plugin, label in _entry_point_plugins():
                self.add_plugin(plugin, label=label)

    # ---- registration -------------------------------------------------------------------
    def add_plugin(self, plugin, *, label: str | None = None) -> Plugin:
        """Add a Plugin instance, class, or ``"module:Name"`` path; each name only once."""
        label = label or (plugin if isinstance(plugin, str) else getattr(plugin, "name", repr(plugin)))
        if isinstance(plugin, str):
            plugin = load_plugin_class(plugin)
        if isinstance(plugin, type):
            try:
                plugin = plugin()
            except Exception as exc:  # noqa: BLE001 - user code: say which plugin failed
                raise PluginError(f"plugin {label}: could not be created: {type(exc).__name__}: {exc}") from exc
        if not callable(getattr(plugin, "build", None)):
            raise PluginError(f"plugin {label}: {type(plugin).__name__} is not a plugin "
                              f"(expected a Plugin subclass with a name and build(app))")
        name = getattr(plugin, "name", None) or type(plugin).__name__
        if name in self.plugins:
            return self.plugins[name]
        self.plugins[name] = plugin
        self._activate()
        try:
            plugin.build(self)
        except PluginError:
            raise
        except Exception as exc:  # noqa: BLE001 - user code: say which plugin failed
            raise PluginError(f"plugin {name!r} failed to build: {type(exc).__name__}: {exc}") from exc
        return plugin

    def add_component(self, key: str, component: type | None = None, schema: _Schema | None = None, *,
                      build: _Callable | None = None, always: bool = False, cache: bool = False,
                      doc: str = "") -> None:
        """Register the YAML entity key ``key``.

        The value is checked against ``schema`` (default: ``component.schema``) and turned
        into a component by ``build(value, ctx)`` (default: ``component.from_yaml(value, ctx)``
        if the class has it, else ``component(**value)``).
        """
        if key in self.components or key in ("name", "children"):
            raise PluginError(f"YAML key {key!r} is registered twice")
        if schema is None:
            schema = getattr(component, "schema", None) or _AnyValue()
        if build is None:
            if component is None:
                raise PluginError(f"component key {key!r} needs a component class or a build function")
            from_yaml = getattr(component, "from_yaml", None)
            build = from_yaml if from_yaml is not None else (lambda value, ctx, _c=component: _c(**value))
        if not doc and component is not None:
            doc = (component.__doc__ or "").strip().split("\n")[0]
        self.components[key] = ComponentKind(key, schema, build, always, doc, cache)

    def add_setting(self, key: str, schema: _Schema) -> None:
        """Register a top-level scene key (e.g. ``lights``); its value lands in ``app.settings``."""
        self.settings_schema[key] = schema

    def add_system(self, system: _System, *, before=None, after=None, in_set=None) -> None:
        """Add a system. ``before``/``after``: system classes or SystemSets (each system of the
        set) of the same stage it must run before or after; ``in_set``: the SystemSets it
        belongs to, which others may order against."""
        if any(type(s) is type(system) for s, _, _, _ in self._entries):
            raise PluginError(f"{type(system).__name__} is added twice: one instance per system class")
        system.app = self
        self._entries.append((system, _as_tuple(before), _as_tuple(after), _as_tuple(in_set)))
        self._systems = None

    def registry(self, name) -> dict[str, _Any]:
        """The entries of a registry that plugins extend: a ``Registry`` (ecs_anim/registries.py),
        key -> entry in registration order (the particles' string-keyed ones take their name,
        ``"forces"``)."""
        return self.registries.setdefault(name, {})

    def register(self, registry: "_registries.Registry", key, entry) -> None:
        """Add ``entry`` under ``key`` to a plugin's typed ``registry`` (ecs_anim/registries.py,
        docs/plugins.md); a key registered twice, or an entry of the wrong type, is a
        PluginError naming both."""
        label = f"{registry.label or registry.name} {key.__name__ if isinstance(key, type) else repr(key)}"
        if not isinstance(entry, registry.entry):
            raise PluginError(f"{label}: expected a {registry.entry.__name__}, got {type(entry).__name__}")
        self._register(registry, key, entry, label)

    def _register(self, registry: str, key, entry, label: str) -> None:
        entries = self.registry(registry)
        if key in entries:
            raise PluginError(f"{label} is registered twice")
        entries[key] = entry

    def add_inspector(self, component: type, key: str | None, to_json: _Callable, summary: _Callable | None = None) -> None:
        """Show ``component`` in ``inspect``: ``to_json(c)`` goes under ``key`` of the entity's
        object (merged into it when key is None); ``summary(c)`` is one line for people."""
        self.inspectors.append(Inspector(component, key, to_json, summary))

    @property
    def systems(self) -> list[_System]:
        """All systems in run order (sorted once; cycles raise ScheduleError)."""
        if self._systems is None:
            self._systems = _sort_systems(self._entries)
            self._stepped = [s for s in self._systems if s.stage != _Stage.RENDER]
        return self._systems

    @property
    def stepped_systems(self) -> list[_System]:
        """The systems a simulation step runs, in order: every one but RENDER's."""
        self.systems  # sorts them, and picks these, once per change
        return self._stepped

    def get_system(self, system_type: type) -> _System | None:
        return next((s for s, _, _, _ in self._entries if type(s) is system_type), None)

    # ---- resources ----------------------------------------------------------------------
    def insert_resource(self, resource: _T) -> _T:
        """Make ``resource`` this app's one resource of its type (replacing one); returns it.
        Resources are how systems, plugins and hosts share state: one class per purpose."""
        self.resources[type(resource)] = resource
        return resource

    def get_resource(self, kind: type[_T]) -> _T | None:
        """The resource of type ``kind``, or None when there is none."""
        return self.resources.get(kind)

    def resource(self, kind: type[_T]) -> _T:
        """The resource of type ``kind``; a LookupError says who should have inserted it."""
        try:
            return self.resources[kind]
        except KeyError:
            raise LookupError(f"this app has no {kind.__name__} resource (a plugin or host inserts it with "
                              f"app.insert_resource, or app.init_resource({kind.__name__}) makes a default one)") from None

    def init_resource(self, kind: type[_T]) -> _T:
        """The resource of type ``kind``, made with ``kind()`` and inserted if there is none."""
        found = self.resources.get(kind)
        return found if found is not None else self.insert_resource(kind())

    def remove_resource(self, kind: type[_T]) -> _T | None:
        """Take the resource of type ``kind`` out of the app; returns it (None: there was none)."""
        if kind in self._world_resources:
            self._world_resources.remove(kind)
        return self.resources.pop(kind, None)

    def init_world_resource(self, kind: type[_T]) -> _T:
        """Make ``kind`` a resource of the world rather than of the app: one ``kind()`` now, and a
        fresh one whenever the world is rebuilt (load, restart, validate's trial build), saved
        and restored with snapshots. The core plugin's TransformTable is one (the columns every
        Transform is a row of): ``app.resource(TransformTable)``."""
        if kind not in self._world_resources:
            self._world_resources.append(kind)
        return self.insert_resource(kind())

    def _fresh_world_resources(self) -> dict[type, _Any]:
        """Replace every world resource by a new one; returns the ones replaced."""
        previous = {kind: self.resources.get(kind) for kind in self._world_resources}
        for kind in self._world_resources:
            self.resources[kind] = kind()
        return previous

    def world_resources(self) -> dict[type, _Any]:
        """The world resources now (type -> resource), as a snapshot saves them."""
        return {kind: self.resources[kind] for kind in self._world_resources}

    def set_world_resources(self, saved: dict[type, _Any]) -> None:
        """Put back world resources that ``world_resources`` returned (a snapshot restored)."""
        for kind, resource in saved.items():
            if kind not in self._world_resources:
                raise ValueError(f"{kind.__name__} is not a world resource of this App (was it built with other plugins?)")
            self.resources[kind] = resource

    # ---- world --------------------------------------------------------------------------
    def _activate(self) -> None:
        if _esper.current_world != self.world:
            _esper.switch_world(self.world)

    def query(self, *component_types: type):
        """Every entity with all of ``component_types``: ``(entity, component)`` for one type,
        ``(entity, (a, b, ...))`` for several."""
        self._activate()
        if len(component_types) == 1:
            return _esper.get_component(component_types[0])
        return _esper.get_components(*component_types)

    def spawn(self, name: str, components=(), parent: int | None = None) -> int:
        """Create the entity ``name`` with ``components`` and return its id: only while a scene
        is built (``ctx.spawn``; never per tick). A component that takes part in the hierarchy
        (Transform) links itself under the entity ``parent`` (None: a root) through its
        ``on_add(app, entity, parent)``."""
        if name in self.names:
            raise ValueError(f"an entity named {name!r} exists already")
        self._activate()
        entity = _esper.create_entity(*components)
        self.names[name] = entity
        self.name_of[entity] = name
        for component in components:
            on_add = getattr(component, "on_add", None)
            if on_add is not None:
                on_add(self, entity, parent)
        return entity

    def insert(self, entity: int, *components) -> None:
        """Add ``components`` to the existing ``entity`` (while a scene is built)."""
        self._activate()
        for component in components:
            _esper.add_component(entity, component)

    def remove(self, entity: int, component_type: type):
        """Take the ``component_type`` component off ``entity`` and return it (while a scene is
        built or restarted, never per tick: it clears esper's query caches)."""
        self._activate()
        return _esper.remove_component(entity, component_type)

    def world_tables(self) -> dict:
        """The world's own tables, for a snapshot: ``entities`` and ``components`` (esper's
        entity -> {type: component} and type -> entities), ``dead`` and ``entity_next``."""
        self._activate()
        return _esper_tables()

    def set_world_tables(self, tables: dict) -> None:
        """Make the world's tables those of ``world_tables()`` (a snapshot restored)."""
        self._activate()
        _set_esper_tables(tables)

    def components_of(self, entity: int) -> tuple:
        """All components of ``entity``."""
        self._activate()
        return _esper.components_for_entity(entity)

    def load(self, path) -> "App":
        """Load a scene file (raises SceneError listing every problem)."""
        from .errors import SceneError
        from .scene import parse_scene

        scene = parse_scene(self, _Path(path))
        if scene.problems:
            raise SceneError(scene.problems + self._trial_build(scene))
        previous = (self.scene, self._build_cache, self.clock.timestep, self.clock.duration, self.clock.time)
        self.scene, self._build_cache = scene, {}
        self.clock.timestep = scene.timestep_ms / 1000.0
        self.clock.duration = scene.duration
        try:
            self.restart()
        except SceneError:
            # a scene that fails to build leaves the app as it was (live reload keeps showing it)
            self.scene, self._build_cache, self.clock.timestep, self.clock.duration, time = previous
            if self.scene is not None:
                self.restart()
                self.advance_to(time)
            raise
        return self

    def _trial_build(self, scene) -> list:
        """Build problems of the entities that passed their schema checks, found in a scratch
        world, so ``validate`` reports missing bones and files together with schema problems."""
        from .errors import SceneError
        from .scene import build_world

        saved = (dict(self.names), dict(self.name_of), self.seed, self.settings, self._build_cache)
        self.names.clear()
        self.name_of.clear()
        self._build_cache = {}
        resources = self._fresh_world_resources()
        real_world, self.world = self.world, self.world + "_trial"
        self._activate()
        try:
            build_world(self, scene)
            found = []
        except SceneError as exc:
            found = [p for p in exc.problems if p.entity not in scene.invalid]
        except Exception:  # noqa: BLE001 - a builder confused by an invalid neighbour: schema problems suffice
            found = []
        finally:
            scratch, self.world = self.world, real_world
            self._activate()
            _esper.delete_world(scratch)
            self.names, self.name_of, self.seed, self.settings, self._build_cache = saved
            self.resources.update(resources)
        return found

    def restart(self) -> None:
        """Back to time 0: the world rebuilt from the scene, generators re-seeded, systems reset,
        then the first evaluation at t = 0 (no dynamics: dt = 0)."""
        from .scene import build_world

        self._activate()
        _esper.clear_database()
        self.names.clear()
        self.name_of.clear()
        self._fresh_world_resources()  # Transforms kept from before keep their values
        c = self.clock
        c.time, c.steps, c.accumulator, c.origin_time, c.origin_steps = 0.0, 0, 0.0, 0.0, 0
        self._between, self._simulating = None, None
        if self.scene is not None:
            build_world(self, self.scene)
        for system in self.systems:
            system.reset()
        self._run_stages(0.0)

    def rng(self, name: str) -> _np.random.Generator:
        """A generator derived from the scene seed and ``name`` (stable across runs and restarts)."""
        return _np.random.default_rng(_np.random.SeedSequence([self.seed, _zlib.crc32(name.encode())]))

    def entity(self, name: str) -> int:
        return self.names[name]

    def component(self, name: str, component_type: type):
        self._activate()
        return _esper.component_for_entity(self.names[name], component_type)

    def try_component(self, entity: int, component_type: type):
        self._activate()
        return _esper.try_component(entity, component_type)

    # ---- time ---------------------------------------------------------------------------
    def _run_stages(self, dt: float) -> None:
        self._activate()
        for system in self.stepped_systems:
            if self.profile is None:
                system.process(dt)
            else:
                start = _time.perf_counter()
                system.process(dt)
                self.profile.setdefault(type(system).__name__, []).append(_time.perf_counter() - start)

    def simulates(self) -> bool:
        """Whether a step carries state that the time alone does not give: some stepped system's
        ``simulates()`` (particles). Without one, every time is evaluated at once, with no steps
        (docs/architecture.md, time). Asked once per (re)build."""
        if self._simulating is None:
            self._simulating = any(system.simulates() for system in self.stepped_systems)
        return self._simulating

    def step(self, n: int = 1) -> None:
        """Advance ``n`` fixed steps of ``clock.timestep`` (from the step at or before the clock's
        time, when it stands between two steps). A run of over ``progress.PROGRESS_AFTER`` seconds
        says how far it is on stderr."""
        from .progress import StepProgress

        self._settle()
        c = self.clock
        progress = StepProgress(n, c.origin_time + (c.steps + n - c.origin_steps) * c.timestep) if n > 1 else None
        try:
            for i in range(n):
                c.steps += 1
                # time from a count, not a running sum, so 100 steps of 10 ms are exactly 1 s
                c.time = c.origin_time + (c.steps - c.origin_steps) * c.timestep
                self._run_stages(c.timestep)
                if progress is not None and not i & 63:
                    progress(i + 1, c.time)
        finally:
            if progress is not None:
                progress.close()

    def advance_to(self, t: float) -> None:
        """Put the App in its state at time t (t < 0 is 0), evaluated at t itself
        (docs/architecture.md, time): a scene with nothing to simulate (``simulates()``) is
        evaluated at t at once, with no steps; otherwise the fixed steps go to the last step at
        or before t (after a timestep change, counted from the time of the change; an earlier t
        restarts from time 0) and, where t falls between two steps, one shorter step of the
        remainder reaches t. That state is a view: the next step or advance starts again from
        the step before it, so the steps, and what they give, never depend on the times asked."""
        c = self.clock
        t = max(float(t), 0.0)
        self._settle()
        if not self.simulates():  # every stepped system is a function of the time: no steps
            if t < c.origin_time:
                c.origin_time, c.origin_steps = 0.0, 0
            c.steps = c.origin_steps + _grid_steps(t - c.origin_time, c.timestep)
            c.time = t
            self._run_stages(0.0)
            return
        target = c.origin_steps + _grid_steps(t - c.origin_time, c.timestep)
        if target < c.steps:
            self.restart()
            target = _grid_steps(t, c.timestep)
        self.step(target - c.steps)
        if t - c.time > 1e-9 * c.timestep:
            self._between_steps(t)

    def _between_steps(self, t: float) -> None:
        """The state at t, between the step just taken and the next one: one step of the
        remainder, from a saved copy of this step's state, which ``_settle`` puts back before
        stepping on."""
        c = self.clock
        grid = self._save_step()
        saved = (c.timestep, c.origin_time, c.origin_steps, c.steps)
        c.origin_time, c.origin_steps, c.timestep = c.time, c.steps, t - c.time
        c.steps, c.time = c.steps + 1, t
        try:
            self._run_stages(c.timestep)
        except BaseException:
            self._between = grid
            self._settle()
            raise
        c.timestep, c.origin_time, c.origin_steps, c.steps = saved
        self._between = grid

    def _save_step(self):
        """What ``_settle`` needs to put this step back: where every simulating system names the
        components it carries from step to step (``System.carries``), the clock, those systems'
        attributes and those components' values (arrays copied, the objects kept); else a
        snapshot of the whole world."""
        simulating = [system for system in self.stepped_systems if system.simulates()]
        kinds: set = set()
        for system in simulating:
            if system.carries is None:
                from .snapshot import take

                return take(self)
            kinds.update(system.carries)
        values = []
        for kind in kinds:
            for _, component in self.query(kind):
                fields = getattr(type(component), "__slots__", None) or tuple(vars(component))
                values.append((component, {name: _copied(getattr(component, name)) for name in fields
                                           if hasattr(component, name)}))
        clock = {name: getattr(self.clock, name) for name in Clock.__slots__}
        return _StepState(clock, [(system, dict(system.__dict__)) for system in simulating], values)

    def _settle(self) -> None:
        """Back from a time between two steps to the step before it (playback state kept)."""
        grid = self._between
        if grid is None:
            return
        c = self.clock
        kept = (c.playing, c.accumulator, c.duration)
        if isinstance(grid, _StepState):
            self._between = None
            for name, value in grid.clock.items():
                setattr(c, name, value)
            for system, attributes in grid.systems:
                system.__dict__.clear()
                system.__dict__.update(attributes)
            for component, values in grid.components:
                for name, value in values.items():
                    setattr(component, name, value)
        else:
            self.restore(grid)
        c.playing, c.accumulator, c.duration = kept

    def render(self) -> None:
        """Run the RENDER stage once (a drawn frame)."""
        self._activate()
        for system in self.systems:
            if system.stage == _Stage.RENDER:
                system.process(0.0)

    def snapshot(self):
        """The simulated state now, as an immutable :class:`ecs_anim.snapshot.Snapshot` (world,
        systems, clock); ``restore`` it any number of times, in this App or in another that
        loaded the same scene file. Stepping after a restore gives, byte for byte, what
        stepping on from the snapshot's time would have. Between two steps (``advance_to`` a
        time off the steps) it is the state of the step before; ``advance_to`` the time again
        after restoring it."""
        from .snapshot import take

        if self._between is None:
            return take(self)
        if not isinstance(self._between, _StepState):  # between two steps: the state of the step before
            return self._between
        t = self.clock.time
        self._settle()
        snapshot = take(self)
        self.advance_to(t)
        return snapshot

    def restore(self, snapshot) -> None:
        """Go back (or forward) to the state of ``snapshot`` (see ``snapshot``); a snapshot of
        another scene file, or taken with other systems, raises ValueError."""
        from .snapshot import restore

        self._between = None
        restore(self, snapshot)

    def play(self) -> None:
        self.clock.playing = True

    def pause(self) -> None:
        self.clock.playing = False

    def toggle_play(self) -> None:
        self.clock.playing = not self.clock.playing

    def set_timestep(self, ms: float) -> None:
        """Change the fixed step; time already simulated stays."""
        if not ms > 0:
            raise ValueError(f"timestep must be positive, got {ms} ms")
        self._settle()
        self.clock.origin_time, self.clock.origin_steps = self.clock.time, self.clock.steps
        self.clock.timestep = ms / 1000.0

    def cycle_timestep(self, direction: int) -> float:
        """Move to the next (+1) or previous (-1) timestep of TIMESTEPS_MS; returns ms."""
        current = self.clock.timestep * 1000.0
        if direction > 0:
            bigger = [t for t in TIMESTEPS_MS if t > current + 1e-9]
            ms = bigger[0] if bigger else TIMESTEPS_MS[0]
        else:
            smaller = [t for t in TIMESTEPS_MS if t < current - 1e-9]
            ms = smaller[-1] if smaller else TIMESTEPS_MS[-1]
        self.set_timestep(ms)
        return ms

    def update(self, real_seconds: float, max_steps: int = 1000) -> int:
        """Play mode: turn elapsed real time into whole fixed steps; returns steps taken.
        At ``duration`` playback loops back to time 0. A scene with nothing to simulate is then
        shown at the exact time (the steps' time plus the time not yet stepped)."""
        c = self.clock
        if not c.playing:
            return 0
        self._settle()
        c.accumulator += real_seconds
        taken = 0
        while c.accumulator >= c.timestep and taken < max_steps:
            c.accumulator -= c.timestep
            stepped = c.origin_time + (c.steps - c.origin_steps) * c.timestep  # not the shown time
            if c.duration is not None and stepped + c.timestep > c.duration + 1e-9:
                self.restart()
                c.playing = True
            else:
                self.step()
            taken += 1
        if taken == max_steps:
            c.accumulator = 0.0  # too slow to keep up: drop time rather than spiral
        if c.accumulator > 0.0 and not self.simulates():
            self.advance_to(c.origin_time + (c.steps - c.origin_steps) * c.timestep + c.accumulator)  # no steps
        return taken


def default_plugins(entry_points: bool = True) -> list[tuple[str, str | None]]:
    """(dotted path, label) of the plugins ``App()`` loads: the built-in ones, then (with
    ``entry_points``) those installed in the ``ecs_anim.plugins`` entry-point group."""
    from .builtins import BUILTIN_PLUGINS

    return [(path, None) for path in BUILTIN_PLUGINS] + (_entry_point_plugins() if entry_points else [])


def _entry_point_plugins() -> list[tuple[str, str]]:
    return [(f"{ep.value}", f"entry point {ep.name!r}") for ep in _metadata.entry_points(group="ecs_anim.plugins")]


def _esper_tables() -> dict:
    """esper 3 keeps a world's tables in module globals and has no public call that hands them
    over, so this and ``_set_esper_tables`` are the one place that reads its private names
    (``_entities``, ``_components``, ``_dead_entities``, ``_entity_count``), for snapshots;
    a future esper without them raises here, naming the version (pyproject.toml pins esper < 4)."""
    try:
        entity_next = next(_esper._entity_count)
        _esper._entity_count = _itertools.count(entity_next)  # next() consumed one: put it back
        return {"entities": _esper._entities, "components": _esper._components, "dead": _esper._dead_entities,
                "entity_next": entity_next}
    except AttributeError as exc:
        raise RuntimeError(f"snapshots need esper 3's world tables; esper {getattr(_esper, '__version__', '?')} "
                           f"has none ({exc})") from exc


def _set_esper_tables(tables: dict) -> None:
    """Make the current world's tables those of ``_esper_tables()`` (see there)."""
    for store, saved in ((_esper._entities, tables["entities"]), (_esper._components, tables["components"]),
                         (_esper._dead_entities, tables["dead"])):
        store.clear()
        store.update(saved)
    _esper._entity_count = _itertools.count(tables["entity_next"])
    _esper.clear_cache()


@_dataclass(slots=True)
class _StepState:
    """A step's state saved before a step of the remainder (``App._save_step``)."""

    clock: dict
    systems: list  # (system, its attributes)
    components: list  # (component, {field: value})


def _copied(value):
    """An array or a list copied (the step of the remainder writes into them); other values as they are."""
    if isinstance(value, _np.ndarray):
        return value.copy()
    if isinstance(value, list):
        return list(value)
    return value


def _grid_steps(t: float, timestep: float) -> int:
    """Fixed steps of ``timestep`` at or before ``t`` (>= 0), with a hair of tolerance so that
    a time written as 0.3 is the 30th step of 10 ms, not the 29th."""
    steps = _np.floor(t / timestep + 1e-9)
    return int(min(max(steps, 0.0), 2.0 ** 62))  # a time too far to step to (1e308 s) counts no more


def load_plugin_class(path: str):
    """Import ``"package.module:ClassName"``; errors name the plugin and what went wrong."""
    module_name, sep, attr = path.partition(":")
    if not sep or not module_name or not attr:
        raise PluginError(f"plugin {path!r}: expected 'module:ClassName'")
    try:
        module = _importlib.import_module(module_name)
    except Exception as exc:  # noqa: BLE001 - any import failure is the plugin's
        raise PluginError(f"plugin {path!r}: cannot import module {module_name!r}: {type(exc).__name__}: {exc}") from exc
    try:
        return getattr(module, attr)
    except AttributeError:
        raise PluginError(f"plugin {path!r}: module {module_name!r} has no {attr!r}") from None
