"""Particle rules written once (docs/plugins.md): a plugin's force, emitter shape and particle
system reach the compiled pass with the numpy path's bits; a rule that cannot be compiled is
named in a note; draw streams are given to rules by name."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from ecs_anim import App, Plugin, System
from ecs_anim.components import draws
from ecs_anim.components.draws import F64
from ecs_anim.components.emitter import EMITTER_SHAPES, EmitterShape
from ecs_anim.components.forces import FORCES, Force, ForceKind
from ecs_anim.components.particles import Particles
from ecs_anim.schema import Float
from ecs_anim.systems.core import stages
from ecs_anim.systems.particles import rules
from ecs_anim.systems.particles.fused_step import FusedStep

FIELDS = ("position", "velocity", "color", "age", "birth", "dying")


def _app(path, fused=True, plugins=()) -> App:
    app = App()
    for plugin in plugins:
        app.add_plugin(plugin)
    settings = app.resource(FusedStep)
    settings.background, settings.enabled = False, fused
    return app.load(path)


def _state(app, name="fountain"):
    pool = app.component(name, Particles)
    return {f: getattr(pool, f).copy() for f in FIELDS}


def _same_on_both_paths(path, plugins=(), steps=30, name="fountain"):
    """Step the scene fused and on the numpy path; the fused one must take the compiled pass
    every step and both must give the same bits."""
    fused, alone = _app(path, True, plugins), _app(path, False, plugins)
    fused.step(steps)
    alone.step(steps)
    pools = sum(1 for _ in fused.query(Particles))
    assert fused.resource(FusedStep).fused_steps == (steps + 1) * pools, "a pool did not take the compiled pass every step"
    assert alone.resource(FusedStep).fused_steps == 0
    a, b = _state(fused, name), _state(alone, name)
    for field in FIELDS:
        assert np.array_equal(a[field], b[field]), f"{field}: the fused pass differs from the rule run alone"
    return fused


def test_the_workshop_force_and_disc_shape_reach_the_fused_pass(write_scene):
    path = write_scene("""
        plugins: [ecs_anim_vortex.workshop:WorkshopPlugin]
        seed: 4
        entities:
          - name: fountain
            transform: {translation: [0.5, 1, 0], rotation: [10, 30, 0]}
            emitter: {count: 20000, shape: disc, radius: 0.4, speed: [2, 3], age: [0.2, 0.6], color_variation: [.2, .2, .2]}
            forces: [{constant: [0, -10, 0]}, {attractor: {center: [0, 1, 0], strength: 3}}]
    """)
    app = _same_on_both_paths(path)
    pool = app.component("fountain", Particles)
    # the disc's newborns: on the disc of radius 0.4 about the entity, in its xz plane
    world = app.component("fountain", __import__("ecs_anim").components.transform.Transform).world
    local = (pool.position[pool.born].astype(np.float64) - world[:3, 3]) @ world[:3, :3]
    assert np.abs(local[:, 1]).max() < 1e-5 and np.hypot(local[:, 0], local[:, 2]).max() <= 0.4 + 1e-5


def test_the_fade_system_colours_by_age_in_the_fused_pass(write_scene):
    path = write_scene("""
        plugins: [ecs_anim_vortex.fade:FadePlugin]
        seed: 5
        entities:
          - name: fountain
            emitter: {count: 20000, speed: [0, 2], age: [0.3, 1.5]}
            fade: {young: [1, 1, 0.5], old: [0.2, 0, 0], span: 0.5}
            forces: [{constant: [0, -10, 0]}, {drag: 0.3}]
          - name: plain
            emitter: {count: 1000, speed: [0, 2], color: [0, 1, 0]}
    """)
    app = _same_on_both_paths(path, steps=100)
    pool = app.component("fountain", Particles)
    u = np.minimum(pool.age.astype(np.float64) / 0.5, 1.0)[:, None]
    expected = np.array([1, 1, 0.5]) + (np.array([0.2, 0, 0]) - [1, 1, 0.5]) * u
    np.testing.assert_allclose(pool.color, expected, atol=1e-6, err_msg="colour is not young..old by age / span")
    assert (pool.age > 0.5).any() and (pool.age < 0.1).any(), "the check should see young and old particles"
    assert np.all(app.component("plain", Particles).color == [0, 1, 0]), "fade acts only on entities with fade:"


# ---- a shape whose streams are named out of argument order -------------------------------------
def crossed_birth(first, second, up):
    """Position (second, first, 0): the rule reads its draws by name, whatever their columns."""
    return (second, first, second * 0.0), (up * 0.0, up, up * 0.0), (first, second, first * 0.0)


CROSSED = EmitterShape(crossed_birth, {"second": F64, "first": F64}, lambda emitter, world: {"up": 1.0})


class CrossedPlugin(Plugin):
    name = "crossed"

    def build(self, app):
        app.register(EMITTER_SHAPES, "crossed", CROSSED)


def test_draw_streams_are_handed_to_rules_by_name(write_scene):
    path = write_scene("""
        seed: 9
        entities:
          - name: fountain
            emitter: {count: 5000, shape: crossed, age: [0.1, 0.3]}
    """)
    app = _same_on_both_paths(path, plugins=[CrossedPlugin], steps=20)
    pool = app.component("fountain", Particles)
    born = pool.born
    assert len(born) > 100
    key = draws.step_key(pool.stream, app.clock.time)
    # columns follow the declaration: "second" is column 0, "first" column 1
    np.testing.assert_array_equal(pool.position[born, 0], draws.uniform64(key, born, 0).astype(np.float32))
    np.testing.assert_array_equal(pool.position[born, 1], draws.uniform64(key, born, 1).astype(np.float32))
    assert draws.columns(["second", "first"]) == {"second": 0, "first": 1}
    with pytest.raises(ValueError, match="named twice"):
        draws.columns(["a", "a"])


def test_the_point_source_speed_is_its_named_stream(write_scene):
    path = write_scene("""
        seed: 2
        entities:
          - name: fountain
            emitter: {count: 3000, speed: [1, 3], age: [5, 6]}
    """)
    app = _app(path)
    pool = app.component("fountain", Particles)
    key = draws.step_key(pool.stream, 0.0)
    index = np.arange(pool.count)
    from ecs_anim.systems.particles.emission import POINT

    speed = 1 + 2 * draws.uniform32(key, index, draws.columns(POINT.draws)["speed"]).astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(pool.velocity, axis=1), speed, rtol=2e-6)


def test_system_streams_count_down_from_the_death_column():
    app = App()
    streams = rules.system_columns(app)
    assert streams["aging"] == {"death": (draws.DEATH, draws.U32)}
    app.register(rules.PARTICLE_SYSTEMS, "sparkle", rules.ParticleSystem(
        crossed_birth, ("color",), lambda step: None, {"glint": draws.F32, "hue": draws.F64}))
    assert rules.system_columns(app)["sparkle"] == {"glint": (draws.DEATH - 1, draws.F32),
                                                    "hue": (draws.DEATH - 2, draws.F64)}


# ---- rules that cannot be compiled --------------------------------------------------------------
class Spring(Force):
    """F = -k x in numpy only (no rule function): its pool steps on the numpy path."""

    def __init__(self, k):
        self.k = k

    def accumulate(self, pool, t, out):
        out -= self.k * pool.position


class SpringPlugin(Plugin):
    name = "spring"

    def build(self, app):
        app.register(FORCES, "spring", ForceKind(Float(positive=True), lambda value, ctx: Spring(value)))


class Writer(System):
    """A system among the particle stages that does not say it only reads."""

    stage = stages.DYNAMICS

    def process(self, dt):
        pass


class WriterPlugin(Plugin):
    name = "writer"

    def build(self, app):
        app.add_system(Writer())


def _notes(app):
    from ecs_anim.cli import _notes

    return _notes(app)


def test_a_numpy_only_force_is_named_in_a_note_and_steps_on_numpy(write_scene):
    path = write_scene("""
        entities:
          - name: fountain
            emitter: {count: 1000, speed: [0, 1]}
            forces: [{spring: 2}]
    """)
    app = _app(path, plugins=[SpringPlugin])
    app.step(3)
    assert app.resource(FusedStep).fused_steps == 0
    notes = _notes(app)
    assert any("entity 'fountain': force 'spring' cannot be compiled" in n and "numpy" in n for n in notes), notes


def test_a_system_that_may_write_particles_is_named_in_a_note(write_scene):
    path = write_scene("""
        entities:
          - name: fountain
            emitter: {count: 1000, speed: [0, 1]}
    """)
    app = _app(path, plugins=[WriterPlugin])
    app.step(2)
    assert app.resource(FusedStep).fused_steps == 0
    assert any("system Writer runs in stage dynamics and may write particles" in n for n in _notes(app)), _notes(app)
    Writer.reads_particles_only = True
    try:
        app = _app(path, plugins=[WriterPlugin])
        app.step(2)
        assert app.resource(FusedStep).fused_steps == 3, "a system that only reads keeps the compiled pass"
        assert not _notes(app)
    finally:
        del Writer.reads_particles_only


def test_a_rule_that_is_not_importable_is_named(write_scene):
    shape = EmitterShape(lambda up: ((up, up, up), (up, up, up), (up, up, up)), {}, lambda e, w: {"up": 1.0})
    assert "not a function at the top level" in shape.compile_problem
