"""Seeking (ecs_anim.systems.render.timeline): backwards and forwards to any time gives exactly the state of
a fresh run to that time, on every shipped scene; snapshots bound a seek's cost."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SCENES, scene_params
from ecs_anim import App
from ecs_anim.systems.render.timeline import Timeline, world_digest


def _fresh(path, time):
    app = App().load(path)
    app.advance_to(time)
    return app


def _arrays(app) -> dict:
    """Every public array of every component, by (entity name, component, field): an independent
    check beside the digest (private ones, such as Particles' force sums, are scratch)."""
    out = {}
    for name, entity in app.names.items():
        for component in app.components_of(entity):
            for field in getattr(type(component), "__slots__", ()):
                if field.startswith("_"):
                    continue
                value = getattr(component, field, None)
                if isinstance(value, np.ndarray):
                    out[name, type(component).__name__, field] = value
    return out


def _assert_same(app, fresh, what):
    assert app.clock.time == fresh.clock.time and app.clock.steps == fresh.clock.steps, what
    ours, theirs = _arrays(app), _arrays(fresh)
    assert ours.keys() == theirs.keys(), what
    for key, value in theirs.items():
        assert ours[key].tobytes() == value.tobytes(), f"{what}: {key} differs from a fresh run"
    assert world_digest(app) == world_digest(fresh), f"{what}: generator states or scalars differ"


@pytest.mark.parametrize("path", scene_params())
def test_seek_back_and_forth_equals_fresh_runs(path):
    app = App().load(path)
    timeline = Timeline(app, every=20)
    app.advance_to(0.6)
    timeline.record()
    for target in (0.25, 0.0, 0.45, 0.7):  # back, to the start, forward past a snapshot, beyond
        timeline.seek(target)
        _assert_same(app, _fresh(path, target), f"{path.name}: seek to {target} s")


@pytest.mark.skipif(not hasattr(App, "snapshot"), reason="needs App.snapshot()/restore(); without them a seek re-simulates from 0")
def test_a_seek_costs_at_most_every_steps_once_visited(write_scene):
    app = App().load(write_scene("""
        timestep_ms: 10
        entities:
          - name: rain
            emitter: {count: 50, speed: [0, 1], age: [0.5, 1], mass: 1}
            forces: [{constant: [0, -9.8, 0]}]
    """))
    timeline = Timeline(app, every=25)
    assert timeline.seek(2.0) == 200, "the first visit simulates every step"
    for target in (1.37, 0.26, 1.99, 0.0, 0.24):
        taken = timeline.seek(target)
        assert taken < 25, f"seek to {target}: {taken} steps from the nearest snapshot"
    _assert_same(app, _fresh(app.scene.path, 0.24), "after many seeks")


def test_seek_after_a_timestep_change_counts_at_the_new_timestep(write_scene):
    path = write_scene("""
        timestep_ms: 10
        seed: 4
        entities:
          - name: spray
            emitter: {count: 30, speed: [1, 2], age: [0.3, 1], mass: 1}
    """)
    app = App().load(path)
    timeline = Timeline(app, every=10)
    timeline.seek(0.5)
    app.set_timestep(50)
    app.step(3)  # not a fresh run's state at 50 ms: the first 0.5 s were at 10 ms
    timeline.record()
    timeline.seek(0.3)
    fresh = App().load(path)
    fresh.set_timestep(50)
    fresh.advance_to(0.3)
    _assert_same(app, fresh, "seek at 50 ms")


def test_seek_keeps_the_play_state(write_scene):
    app = App().load(write_scene("timestep_ms: 10\nentities:\n  - name: a\n"))
    timeline = Timeline(app)
    app.play()
    timeline.seek(0.3)
    assert app.clock.playing and app.clock.time == pytest.approx(0.3)
    app.pause()
    timeline.seek(0.1)
    assert not app.clock.playing


def test_digest_sees_one_step_and_one_generator_draw(write_scene):
    path = write_scene("""
        timestep_ms: 10
        entities:
          - name: spray
            emitter: {count: 30, speed: [1, 2], age: [0.3, 1], mass: 1}
    """)
    a, b = _fresh(path, 0.2), _fresh(path, 0.2)
    assert world_digest(a) == world_digest(b)
    b.step()
    assert world_digest(a) != world_digest(b), "one more step must change the digest"
