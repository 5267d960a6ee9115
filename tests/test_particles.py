"""Particles: point source, forces, Euler dynamics, the death rule, determinism, inspect, errors."""

from __future__ import annotations

import math

import esper
import numpy as np
import pytest

from ecs_anim import App, Plugin, SceneError
from ecs_anim.components.forces import FORCES, Force, ForceKind
from ecs_anim.components.particles import Particles
from ecs_anim.schema import Float

EXACT_MS = 7.8125  # 1/128 s: ages k/128 are exact in float32, so the rule's edges are exact


def make_app(plugins=None) -> App:
    """Only the plugins under test, so other features being built cannot break these tests."""
    from ecs_anim.systems.core.plugin import CorePlugin
    from ecs_anim.systems.particles.plugin import ParticlesPlugin

    return App(plugins=plugins or [CorePlugin, ParticlesPlugin])


def load(write_scene, text: str, plugins=None) -> App:
    return make_app(plugins).load(write_scene(text))


def pool_of(app: App, name: str = "fountain") -> Particles:
    return app.component(name, Particles)


def emitter_scene(emitter: str, forces: str = "", seed: int = 0, timestep_ms: float = 10, extra: str = "") -> str:
    return f"""
    seed: {seed}
    timestep_ms: {timestep_ms}
    entities:
      - name: fountain
        emitter: {emitter}
        {('forces: ' + forces) if forces else ''}
    {extra}
    """


# ---- point source ---------------------------------------------------------------------------

def test_births_at_the_source_in_world_space_leave_a_trail(write_scene):
    # the emitter rides x = 3t inside a parent turned 90 deg about y and moved to z = 5, so its
    # world source point (0, 1, 0) is at (0, 1, 5 - 3t); speed 0 keeps every particle where born
    app = load(write_scene, """
    timestep_ms: 10
    entities:
      - name: arm
        transform: {translation: [0, 0, 5], rotation: [0, 90, 0]}
        children:
          - name: fountain
            variation:
              translation: {times: [0, 1], points: [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]}
            emitter: {count: 2000, position: [0, 1, 0], speed: [0, 0], age: [0.0, 0.2]}
    """)
    pool = pool_of(app)
    np.testing.assert_allclose(pool.position, np.tile([0, 1, 5], (2000, 1)), atol=1e-6,
                               err_msg="at time 0 every particle is at the world source point")
    for _ in range(5):
        app.step(10)
        t = app.clock.time
        newborn = pool.age == 0
        assert newborn.sum() > 0, "ages [0, 0.2] must replace particles every step"
        np.testing.assert_allclose(pool.position[newborn], np.tile([0, 1, 5 - 3 * t], (newborn.sum(), 1)), atol=1e-5,
                                   err_msg=f"newborns at t={t} are not at the moving source")
        birth_time = t - pool.age.astype(np.float64)
        expected = np.stack([np.zeros_like(birth_time), np.ones_like(birth_time), 5 - 3 * birth_time], axis=1)
        np.testing.assert_allclose(pool.position, expected, atol=1e-4,
                                   err_msg="a still particle must stay where the source was at its birth")
        assert np.ptp(pool.position[:, 2]) > 0.1, "a moving emitter leaves a trail, not a single point"


def test_speeds_lie_in_range_with_the_uniform_mean(write_scene):
    n, lo, hi = 100_000, 1.0, 3.0
    pool = pool_of(load(write_scene, emitter_scene(f"{{count: {n}, speed: [{lo}, {hi}]}}")))
    speed = np.linalg.norm(pool.velocity.astype(np.float64), axis=1)
    assert speed.min() >= lo * (1 - 1e-6) and speed.max() <= hi * (1 + 1e-6), (speed.min(), speed.max())
    sigma = (hi - lo) / math.sqrt(12 * n)
    assert abs(speed.mean() - (lo + hi) / 2) < 5 * sigma, f"mean speed {speed.mean()} vs {(lo + hi) / 2}"
    # uniform, not just right on average: a quarter of the speeds in each quarter of the range
    quarters = np.histogram(speed, bins=4, range=(lo, hi))[0] / n
    assert np.all(np.abs(quarters - 0.25) < 5 * math.sqrt(0.25 * 0.75 / n)), quarters


def test_directions_are_uniform_on_the_sphere(write_scene):
    n = 100_000
    pool = pool_of(load(write_scene, emitter_scene(f"{{count: {n}, speed: [2, 2]}}")))
    d = pool.velocity.astype(np.float64)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    # uniform on the sphere: E[d] = 0 (var 1/3 per axis), E[d d^T] = I/3
    # (var of x^2 is E[x^4] - 1/9 = 1/5 - 1/9 = 4/45; of x y is E[x^2 y^2] = 1/15)
    assert np.all(np.abs(d.mean(axis=0)) < 5 * math.sqrt(1 / 3 / n)), d.mean(axis=0)
    second = d.T @ d / n
    diag_bound, off_bound = 5 * math.sqrt(4 / 45 / n), 5 * math.sqrt(1 / 15 / n)
    assert np.all(np.abs(np.diag(second) - 1 / 3) < diag_bound), second
    off = second[~np.eye(3, dtype=bool)]
    assert np.all(np.abs(off) < off_bound), second


def test_colours_are_color_plus_up_to_the_variation(write_scene):
    n = 50_000
    pool = pool_of(load(write_scene, emitter_scene(f"{{count: {n}, color: [0.5, 0.2, 0.0], color_variation: [1, 0.5, 0]}}")))
    c = pool.color.astype(np.float64)
    base, var = np.array([0.5, 0.2, 0.0]), np.array([1, 0.5, 0])
    assert np.all(c >= base - 1e-7) and np.all(c <= base + var + 1e-7), (c.min(axis=0), c.max(axis=0))
    assert np.all(np.abs(c.mean(axis=0) - (base + var / 2)) <= 5 * var / math.sqrt(12 * n) + 1e-7), c.mean(axis=0)
    assert c[:, 0].max() > 1.49 and c[:, 0].min() < 0.51, "the whole [color, color + variation) is used"


# ---- dynamics -------------------------------------------------------------------------------

LONG_LIFE = "age: [1000, 1000]"


@pytest.mark.parametrize("integrator, offset", [("explicit_euler", -1), ("semi_implicit", +1)])
def test_euler_matches_the_closed_form(write_scene, integrator, offset):
    # constant a: explicit x_n = x0 + n dt v0 + a dt^2 n(n-1)/2; semi-implicit has n(n+1)/2
    app = load(write_scene, emitter_scene(
        f"{{count: 500, position: [1, 2, 3], speed: [0, 4], mass: 2, {LONG_LIFE}, integrator: {integrator}}}",
        forces="[{constant: [2, -20, 6]}]"))
    pool = pool_of(app)
    x0, v0 = pool.position.astype(np.float64), pool.velocity.astype(np.float64)
    a, dt, n = np.array([1.0, -10.0, 3.0]), 0.01, 120
    app.step(n)
    expected_x = x0 + n * dt * v0 + a * dt**2 * n * (n + offset) / 2
    expected_v = v0 + n * dt * a
    scale = np.abs(expected_x).max()
    np.testing.assert_allclose(pool.position, expected_x, rtol=0, atol=n * 4e-7 * scale,
                               err_msg=f"{integrator} position differs from the closed form")
    np.testing.assert_allclose(pool.velocity, expected_v, rtol=0, atol=n * 4e-7 * np.abs(expected_v).max())


def test_without_forces_particles_move_in_straight_lines(write_scene):
    app = load(write_scene, emitter_scene(f"{{count: 200, speed: [1, 2], {LONG_LIFE}}}"))
    pool = pool_of(app)
    v0 = pool.velocity.copy()
    app.step(50)
    np.testing.assert_array_equal(pool.velocity, v0)
    np.testing.assert_allclose(pool.position, 0.5 * v0.astype(np.float64), atol=1e-5)


class Spring(Force):
    """F = -k x: depends on each particle's position (the non-uniform path)."""

    def __init__(self, k):
        self.k = k

    def accumulate(self, pool, t, out):
        np.multiply(pool.position, -self.k, out=pool.scratch)
        out += pool.scratch


class SpringPlugin(Plugin):
    name = "spring"

    def build(self, app):
        app.register(FORCES, "spring", ForceKind(Float(positive=True), lambda value, ctx: Spring(value)))


def _one_step_velocity_change(write_scene, mass: float, forces: str, plugins=None):
    app = load(write_scene, emitter_scene(f"{{count: 300, position: [1, 0, 0], speed: [0, 1], mass: {mass}, {LONG_LIFE}}}",
                                          forces=forces), plugins=plugins)
    pool = pool_of(app)
    x0, v0 = pool.position.astype(np.float64), pool.velocity.astype(np.float64)
    app.step()
    return x0, v0, pool.position.astype(np.float64), pool.velocity.astype(np.float64)


@pytest.mark.parametrize("mass", [0.5, 2.0, 8.0])
def test_mass_divides_the_force(write_scene, mass):
    x0, v0, x1, v1 = _one_step_velocity_change(write_scene, mass, "[{constant: [4, -8, 2]}]")
    np.testing.assert_allclose(v1 - v0, np.tile(np.array([4, -8, 2]) / mass * 0.01, (300, 1)), atol=1e-6)
    np.testing.assert_allclose(x1 - x0, 0.01 * v0, atol=1e-6, err_msg="explicit Euler moves with the old velocity")


def test_forces_add(write_scene):
    _, v0, _, v1 = _one_step_velocity_change(write_scene, 2.0, "[{constant: [1, 0, 0]}, {constant: [0, -3, 0]}, {constant: [0, 1, 5]}]")
    np.testing.assert_allclose(v1 - v0, np.tile(np.array([1, -2, 5]) / 2.0 * 0.01, (300, 1)), atol=1e-6)


def test_a_plugin_force_kind_and_a_constant_add_per_particle(write_scene):
    from ecs_anim.systems.core.plugin import CorePlugin
    from ecs_anim.systems.particles.plugin import ParticlesPlugin

    plugins = [CorePlugin, ParticlesPlugin, SpringPlugin]
    x0, v0, x1, v1 = _one_step_velocity_change(write_scene, 4.0, "[{spring: 3}, {constant: [0, -8, 0]}]", plugins)
    # births at (1, 0, 0) with speeds up to 1: F = -3 x0 + (0, -8, 0) on every particle
    expected = (-3 * x0 + np.array([0, -8, 0])) / 4.0 * 0.01
    np.testing.assert_allclose(v1 - v0, expected, atol=1e-6)
    app = load(write_scene, emitter_scene(f"{{count: 300, speed: [0, 1], {LONG_LIFE}}}", forces="[{spring: 3}]"), plugins)
    pool = pool_of(app)
    x_prev, v_prev = pool.position.astype(np.float64), pool.velocity.astype(np.float64)
    app.step()  # the force is evaluated at the start of the step, from the old positions
    np.testing.assert_allclose(pool.velocity, v_prev - 3 * x_prev * 0.01, atol=1e-6)


def test_per_particle_masses_divide_their_own_force(write_scene):
    # a plugin that gives particles different masses sets uniform_mass = None (the general path)
    from ecs_anim.systems.core.plugin import CorePlugin
    from ecs_anim.systems.particles.plugin import ParticlesPlugin

    app = load(write_scene, emitter_scene(f"{{count: 40000, position: [1, 0, 0], speed: [0, 1], {LONG_LIFE}}}",
                                          forces="[{constant: [0, -8, 4]}, {spring: 2}]"),
               [CorePlugin, ParticlesPlugin, SpringPlugin])
    pool = pool_of(app)
    pool.mass[:] = np.linspace(0.5, 4.0, pool.count, dtype=np.float32)
    pool.uniform_mass = None
    x0, v0 = pool.position.astype(np.float64), pool.velocity.astype(np.float64)
    app.step()
    force = np.array([0, -8, 4]) - 2 * x0
    np.testing.assert_allclose(pool.velocity, v0 + force / pool.mass[:, None].astype(np.float64) * 0.01, atol=1e-6)
    np.testing.assert_allclose(pool.position, x0 + v0 * 0.01, atol=1e-6)


def test_newborns_are_not_integrated_in_their_birth_step(write_scene):
    app = load(write_scene, emitter_scene("{count: 5000, position: [0, 1, 0], speed: [1, 1], age: [0.0, 0.05]}",
                                          forces="[{constant: [0, -10, 0]}]"))
    pool = pool_of(app)
    app.step(7)
    newborn = pool.age == 0
    assert newborn.sum() > 100
    np.testing.assert_allclose(pool.position[newborn], np.tile([0, 1, 0], (newborn.sum(), 1)), atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(pool.velocity[newborn], axis=1), 1.0, atol=1e-6,
                               err_msg="a newborn keeps its birth velocity: no force applied yet")
    assert np.all(pool.position[~newborn, 1] < 1.0 + 0.07), "the others were integrated"


def test_block_hooks_see_each_block_and_its_displacement(write_scene):
    # a pool of 40000 spans three blocks of 16k; with lives of at most 0.05 s newborns appear in
    # every step, and a hook must see them unmoved (displacement 0, where they were born)
    from ecs_anim.systems.particles.dynamics import add_block_hook

    app = load(write_scene, emitter_scene("{count: 40000, position: [0, 1, 0], speed: [1, 2], age: [0.0, 0.05]}",
                                          forces="[{constant: [0, -10, 0]}]"))
    pool = pool_of(app)
    seen = []
    add_block_hook(app, "moved", lambda p, s, e, d, dt, t: seen.append((s, e, d.copy(), p.position[s:e].copy())))
    app.step(3)
    before_v, before_x = pool.velocity.copy(), pool.position.copy()
    seen.clear()
    app.step()
    assert [(s, e) for s, e, *_ in seen] == [(0, 16384), (16384, 32768), (32768, 40000)]
    born = np.zeros(len(pool), bool)
    born[pool.born] = True
    assert 100 < born.sum() < len(pool)
    for s, e, moved, x1 in seen:
        expected = before_v[s:e] * np.float32(0.01)  # explicit Euler: x1 = x0 + v0 dt
        np.testing.assert_array_equal(moved[~born[s:e]], expected[~born[s:e]])
        assert not moved[born[s:e]].any(), "a newborn did not move"
        np.testing.assert_array_equal(x1[~born[s:e]], (before_x[s:e] + expected)[~born[s:e]])
        np.testing.assert_allclose((x1 - moved)[~born[s:e]], before_x[s:e][~born[s:e]], rtol=0, atol=1e-6,
                                   err_msg="x0 = x1 - displacement, to the rounding of the addition")


# ---- the death rule ----------------------------------------------------------------------------

@pytest.mark.parametrize("age_min, age_max", [(0.25, 0.5), (52 / 128, 57 / 128)])
def test_no_death_before_age_min_and_none_lives_to_age_max(write_scene, age_min, age_max):
    app = load(write_scene, emitter_scene(f"{{count: 20000, age: [{age_min}, {age_max}]}}", timestep_ms=EXACT_MS))
    pool = pool_of(app)
    dt = app.clock.timestep
    deaths, oldest = 0, 0.0
    for _ in range(300):
        before = pool.age.copy()
        app.step()
        replaced = pool.born
        deaths += len(replaced)
        # a replaced particle would have been (before + dt) old now; none younger than age_min
        assert np.all(before[replaced] + dt >= age_min), f"a particle died at age {(before[replaced] + dt).min()}"
        assert np.all(pool.age < age_max), f"a particle lived to {pool.age.max()} >= age_max {age_max}"
        assert np.all(pool.age[replaced] == 0)
        oldest = max(oldest, float(pool.age.max()))
    assert deaths > 20000, "particles must die and be replaced"
    assert oldest > age_min + 0.6 * (age_max - age_min), f"particles live on past age_min (oldest {oldest})"


def test_equal_age_bounds_kill_exactly_at_that_age(write_scene):
    app = load(write_scene, emitter_scene("{count: 100, age: [0.5, 0.5]}", timestep_ms=EXACT_MS))
    pool = pool_of(app)
    app.step(63)  # 63/128 s < 0.5
    assert np.all(pool.age == np.float32(63 / 128))
    app.step()  # 64/128 = 0.5: all die at once and are replaced
    assert np.all(pool.age == 0) and len(pool.born) == 100


@pytest.mark.parametrize("t", [0.6, 1.0, 1.3])
def test_first_generation_survival_matches_the_rule(write_scene, t):
    n, age_min, age_max, dt = 40_000, 0.5, 1.5, 0.01
    app = load(write_scene, emitter_scene(f"{{count: {n}, age: [{age_min}, {age_max}]}}", seed=11))
    steps = round(t / dt)
    app.step(steps)
    survivors = int(np.sum(pool_of(app).age > t - dt / 2))  # never replaced: as old as the scene
    ages = dt * np.arange(1, steps + 1)
    p = float(np.prod(1 - np.clip((ages - age_min) / (age_max - age_min), 0, 1)))
    sigma = math.sqrt(n * p * (1 - p))
    assert abs(survivors - n * p) <= 5 * sigma + 1, f"{survivors} survivors at t={t}, expected {n * p:.1f} +- {sigma:.1f}"


# ---- determinism ------------------------------------------------------------------------------

FOUNTAIN = """
seed: {seed}
entities:
  - name: fountain
    variation:
      translation: {{times: [0, 1], points: [[0, 0, 0], [1, 1, 0], [2, 1, 0], [3, 0, 0]]}}
    emitter: {{count: 3000, speed: [0, 3], color: [.5, .5, .5], color_variation: [1, 1, 1], age: [0.1, 0.6]}}
    forces: [{{constant: [0, -10, 0]}}]
  - name: second
    emitter: {{count: 1000, speed: [0, 3], age: [0.1, 0.6]}}
"""


def _state(app, name="fountain"):
    pool = pool_of(app, name)
    return [pool.position.copy(), pool.velocity.copy(), pool.color.copy(), pool.age.copy()]


def _assert_same(a, b, what):
    for x, y, field in zip(a, b, ("position", "velocity", "color", "age")):
        assert x.tobytes() == y.tobytes(), f"{what}: {field} differs"


def test_restart_equals_fresh_load_and_reruns_are_bit_identical(write_scene):
    path = write_scene(FOUNTAIN.format(seed=4))
    app = make_app().load(path)
    app.step(80)
    first = _state(app)
    app.step(13)
    app.restart()
    app.step(80)
    _assert_same(_state(app), first, "restart")
    fresh = make_app().load(path)
    fresh.step(80)
    _assert_same(_state(fresh), first, "fresh load")
    assert not np.array_equal(_state(fresh, "second")[1], first[1]), "emitters draw from their own generators"


def test_different_seeds_differ(write_scene):
    a = make_app().load(write_scene(FOUNTAIN.format(seed=1), "a.yaml"))
    b = make_app().load(write_scene(FOUNTAIN.format(seed=2), "b.yaml"))
    a.step(30)
    b.step(30)
    assert not np.array_equal(_state(a)[1], _state(b)[1])
    assert not np.array_equal(_state(a)[3], _state(b)[3]), "deaths are drawn from the seed too"


def test_no_entities_created_per_step_and_the_pool_stays_full(write_scene):
    app = make_app().load(write_scene(FOUNTAIN.format(seed=0)))
    entities = len(esper._entities)
    app.step(100)
    assert len(esper._entities) == entities
    pool = pool_of(app)
    assert pool.position.shape == (3000, 3) and pool.position.dtype == np.float32
    assert np.isfinite(pool.position).all()


# ---- inspect ----------------------------------------------------------------------------------

def test_inspect_json_and_summary(write_scene):
    import json

    from ecs_anim.inspect import state, summary

    app = make_app().load(write_scene(FOUNTAIN.format(seed=0)))
    app.advance_to(0.25)
    data = json.loads(json.dumps(state(app)))
    particles = data["entities"]["fountain"]["particles"]
    pool = pool_of(app)
    assert set(particles) >= {"position", "velocity", "color", "age"}
    np.testing.assert_array_equal(np.array(particles["position"], dtype=np.float32), pool.position)
    np.testing.assert_array_equal(np.array(particles["age"], dtype=np.float32), pool.age)
    assert len(particles["velocity"]) == 3000 and len(particles["color"][0]) == 3
    text = summary(app)
    assert "3000 particles" in text and len(text) < 1000


# ---- YAML errors ------------------------------------------------------------------------------

@pytest.mark.parametrize("emitter, phrase", [
    ("{count: 0}", "at least 1"),
    ("{count: 100000000000}", "at most"),
    ("{count: 10, mass: 0}", "positive"),
    ("{count: 10, age: [3, 1]}", "min <= max"),
    ("{count: 10, speed: [-1, 1]}", "at least 0"),
    ("{count: 10, integrator: rk4}", "explicit_euler"),
    ("{count: 10, colour: [1, 1, 1]}", "did you mean 'color'"),
])
def test_bad_emitter_is_a_located_error(write_scene, emitter, phrase):
    with pytest.raises(SceneError) as info:
        load(write_scene, emitter_scene(emitter))
    message = str(info.value)
    assert phrase in message and "entity 'fountain'" in message and ":5:" in message, message


def test_unknown_force_kind_is_a_located_error(write_scene):
    with pytest.raises(SceneError) as info:
        load(write_scene, emitter_scene("{count: 10}", forces="[{constnat: [0, -1, 0]}]"))
    message = str(info.value)
    assert "did you mean 'constant'" in message and ":6:" in message and "forces" in message, message


def test_shipped_fountain_scene(write_scene):
    from pathlib import Path

    app = App().load(Path(__file__).resolve().parent.parent / "scenes" / "fountain.yaml")  # shipped: all built-ins
    pool = pool_of(app)
    assert pool.count == 100
    assert np.all((pool.color >= 0.5) & (pool.color <= 1.5))
    app.advance_to(2.0)
    assert np.all(pool.age < 10) and np.all(pool.velocity[:, 1] <= 3 + 1e-5)
