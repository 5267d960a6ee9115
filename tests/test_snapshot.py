"""App.snapshot() / App.restore(): restoring and stepping on gives, byte for byte, what a fresh
run gives at the same time, in the same App or in another that loaded the same scene."""

from __future__ import annotations

import pickle

import esper
import numpy as np
import pytest

from conftest import SCENES, scene_params
from ecs_anim import App


def world_bytes(app: App) -> dict:
    """Every numpy array of every component, by (entity, component, field), as raw bytes, and
    the clock: what a step reads and writes."""
    app._activate()
    out = {"clock": (app.clock.time, app.clock.steps)}
    for name, entity in app.names.items():
        for component in esper.components_for_entity(entity):
            for field in getattr(type(component), "__slots__", ()):
                value = getattr(component, field, None)
                if isinstance(value, np.ndarray) and not field.startswith("_"):
                    out[name, type(component).__name__, field] = (value.dtype.str, value.shape, value.tobytes())
    return out


@pytest.mark.parametrize("path", scene_params())
def test_restore_then_step_equals_a_fresh_run(path):
    app = App().load(path)
    app.advance_to(0.2)
    snapshot = app.snapshot()
    app.step(15)
    expected = world_bytes(app)
    fresh = App().load(path)
    fresh.advance_to(app.clock.time)
    assert world_bytes(fresh) == expected, "the simulation itself is not deterministic"

    app.step(7)  # move on, then go back
    app.restore(snapshot)
    assert app.clock.steps == snapshot.steps
    app.step(15)
    assert world_bytes(app) == expected, "restore in the same App, then stepping, differs from a fresh run"

    other = App().load(path)  # another App (as a resumed bake in a new process): from bytes
    other.restore(pickle.loads(pickle.dumps(snapshot)))
    other.step(15)
    assert world_bytes(other) == expected, "restore in a freshly loaded App differs from a fresh run"


def test_a_snapshot_restores_many_times_and_is_not_changed_by_stepping():
    path = next(p for p in SCENES if p.stem == "fountain")
    app = App().load(path)
    app.advance_to(0.5)
    snapshot = app.snapshot()
    at_snapshot = world_bytes(app)
    for _ in range(3):
        app.step(10)
        app.restore(snapshot)
        assert world_bytes(app) == at_snapshot
    assert app.clock.time == pytest.approx(0.5)


def test_a_snapshot_of_another_scene_is_refused(write_scene):
    path = next(p for p in SCENES if p.stem == "bounce")
    snapshot = App().load(path).snapshot()
    other = App().load(write_scene("timestep_ms: 10\nentities:\n  - name: box\n"))
    with pytest.raises(ValueError, match="another scene"):
        other.restore(snapshot)



class Tally:
    """A plugin's world resource: steps counted since the world was built."""

    def __init__(self):
        self.steps = 0


def test_a_world_resource_is_fresh_with_each_world_and_travels_with_snapshots(write_scene):
    """A plugin's world resource (as the core's TransformTable is) is a new one after restart,
    and validate's trial build leaves it alone; a snapshot takes it and restore puts the one of
    that time back, so a counter kept in it reads what it read then."""
    from ecs_anim import Plugin, SceneError, System
    from ecs_anim.components.transform import Transform
    from ecs_anim.components.transform_table import TransformTable
    from ecs_anim.systems.core import stages

    class Count(System):
        stage = stages.KEYFRAMING

        def process(self, dt):
            if dt > 0:
                self.app.resource(Tally).steps += 1

    class TallyPlugin(Plugin):
        name = "tally"

        def build(self, app):
            app.init_world_resource(Tally)
            app.add_system(Count())

    path = write_scene("entities:\n  - name: a\n    transform: {translation: [1, 2, 3]}\n")
    app = App(entry_points=False)
    app.add_plugin(TallyPlugin)
    app.load(path)
    app.step(5)
    saved = app.snapshot()
    app.step(3)
    assert app.resource(Tally).steps == 8
    app.restore(saved)
    assert app.resource(Tally).steps == 5, "restore puts back the tally of the snapshot's time"
    assert app.component("a", Transform).world[0, 3] == 1.0
    assert np.shares_memory(app.component("a", Transform).world, app.resource(TransformTable).world), \
        "the restored Transforms are rows of the restored table"
    app.restart()
    assert app.resource(Tally).steps == 0, "a restart builds a fresh world resource"
    app.step(2)
    bad = write_scene("entities:\n  - name: a\n    transfrom: {}\n", name="bad.yaml")
    with pytest.raises(SceneError):
        app.load(bad)  # its trial build uses scratch world resources, then puts these back
    assert app.resource(Tally).steps == 2
