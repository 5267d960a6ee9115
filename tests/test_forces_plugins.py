"""Wind, drag and the box source, each a plugin on the public force and source hooks."""

import numpy as np
import pytest

from ecs_anim import App, SceneError
from ecs_anim.components.forces import Forces
from ecs_anim.components.particles import Particles
from ecs_anim.systems.particles.wind import GUST_SLOPE, Wind, WindPlugin

DT = 0.01


def test_drag_decays_speed_as_one_minus_k_dt_over_m_to_the_n(write_scene):
    for form in ("0.5", "{k: 0.5}"):
        app = App().load(write_scene(f"""
            entities:
              - name: p
                emitter: {{count: 500, speed: [1, 3], age: [100, 200], mass: 2}}
                forces: [{{drag: {form}}}]
            """))
        pool = app.component("p", Particles)
        v0 = pool.velocity.astype(np.float64).copy()
        x0 = pool.position.astype(np.float64).copy()
        n = 150
        app.step(n)
        factor = 1.0 - 0.5 * DT / 2.0
        assert pool.velocity == pytest.approx(v0 * factor**n, rel=2e-5), f"drag: {form}"
        # x_n = x_0 + dt v_0 sum_{i<n} factor^i, the geometric series of explicit Euler
        assert pool.position == pytest.approx(x0 + DT * v0 * (1 - factor**n) / (1 - factor), abs=2e-5)


def test_wind_adds_its_force_along_the_normalised_direction(write_scene):
    app = App().load(write_scene("""
        entities:
          - name: p
            emitter: {count: 50, speed: [0, 1], age: [100, 200], mass: 0.5}
            forces: [{constant: [0, -10, 0]}, {wind: {direction: [0, 0, 2], strength: 3}}]
        """))
    pool = app.component("p", Particles)
    v0, x0 = pool.velocity.astype(np.float64).copy(), pool.position.astype(np.float64).copy()
    n = 40
    app.step(n)
    a = np.array([0.0, -10.0, 3.0]) / 0.5
    assert pool.velocity == pytest.approx(v0 + a * n * DT, abs=1e-4)
    assert pool.position == pytest.approx(x0 + v0 * n * DT + a * DT**2 * n * (n - 1) / 2, abs=1e-4)


def test_gusts_are_continuous_bounded_and_actually_vary():
    wind = Wind([1, 0, 0], strength=2.0, amplitude=1.5, period=0.8, rng=np.random.default_rng(3))
    h = 1e-4
    t = np.arange(0.0, 20.0, h)
    f = np.array([wind.total(x)[0] for x in t])
    assert f.min() >= 2.0 - 1.5 - 1e-12 and f.max() <= 2.0 + 1.5 + 1e-12
    assert f.max() - f.min() > 1.5, "gusts must vary over 25 periods"
    jumps = np.abs(np.diff(f))
    assert jumps.max() <= GUST_SLOPE * 1.5 / 0.8 * h * 1.0001, "no jump anywhere, the knots included"
    # continuous derivative too: the slope changes by O(h) between neighbouring samples
    slope = np.diff(f) / h
    assert np.abs(np.diff(slope)).max() < 1e-2
    still = Wind([0, 1, 0], strength=2.0)
    assert still.total(0.3) == pytest.approx([0, 2, 0]) and still.total(7.1) == pytest.approx([0, 2, 0])


def test_gusting_wind_drives_each_step_by_its_value_at_the_step_start(write_scene):
    app = App().load(write_scene("""
        seed: 4
        entities:
          - name: p
            emitter: {count: 10, speed: [0, 0], age: [100, 200], mass: 2}
            forces: [{wind: {direction: [1, 0, 0], strength: 1, gust: {amplitude: 2, period: 0.05}}}]
        """))
    wind = app.component("p", Forces).forces[0]
    pool = app.component("p", Particles)
    expected = 0.0
    for step in range(30):
        expected += wind.total(step * DT)[0] / 2.0 * DT
        app.step()
    assert pool.velocity[:, 0] == pytest.approx(expected, rel=1e-5)
    first = pool.velocity.copy()
    app.restart()
    app.step(30)
    assert np.array_equal(app.component("p", Particles).velocity, first), "restart replays the same gusts"


def test_gust_seed_shares_gusts_and_the_stream_depends_on_the_scene_seed(write_scene):
    text = """
        seed: {seed}
        entities:
          - name: a
            emitter: {{count: 1, speed: [0, 0]}}
            forces: [{{wind: {{gust: {{amplitude: 1, seed: 9}}}}}}]
          - name: b
            emitter: {{count: 1, speed: [0, 0]}}
            forces: [{{wind: {{gust: {{amplitude: 1, seed: 9}}}}}}]
          - name: c
            emitter: {{count: 1, speed: [0, 0]}}
            forces: [{{wind: {{gust: {{amplitude: 1}}}}}}]
        """
    app = App().load(write_scene(text.format(seed=1)))
    knots = {n: app.component(n, Forces).forces[0].knots for n in "abc"}
    assert knots["a"] == knots["b"] and knots["a"] != knots["c"]
    other = App().load(write_scene(text.format(seed=2), "other.yaml"))
    assert other.component("a", Forces).forces[0].knots != knots["a"]


def test_box_source_fills_its_box_in_world_space_with_velocity_and_spread(write_scene):
    app = App().load(write_scene("""
        seed: 2
        entities:
          - name: sky
            transform: {translation: [1, 10, 0], rotation: [0, 90, 0]}
            emitter: {count: 40000, shape: box, position: [0, 0, 1], size: [4, 0, 2],
                      velocity: [0, -3, 0], speed: [0.5, 1], age: [100, 200]}
        """))
    pool = app.component("sky", Particles)
    x = pool.position.astype(np.float64)
    # Ry(90) sends local (x, y, z) to (z, y, -x): the 4 m side lies along world -z, the 2 m side
    # along world x; the box centre (0, 0, 1) goes to (1, 0, 0) + (1, 10, 0)
    lo, hi = np.array([1.0, 10.0, -2.0]), np.array([3.0, 10.0, 2.0])
    assert np.all(x >= lo - 1e-5) and np.all(x <= hi + 1e-5)
    assert x.mean(axis=0) == pytest.approx([2.0, 10.0, 0.0], abs=0.03)
    # uniform in each side: variance side^2 / 12
    assert x.var(axis=0) == pytest.approx([4 / 12, 0.0, 16 / 12], rel=0.03, abs=1e-9)
    spread = pool.velocity.astype(np.float64) - [0, -3, 0]
    speed = np.linalg.norm(spread, axis=1)
    assert speed.min() >= 0.5 - 1e-6 and speed.max() <= 1.0 + 1e-6
    assert np.abs(spread.mean(axis=0)).max() < 0.02, "the spread is isotropic around the velocity"


def test_box_emitter_keys_are_checked(write_scene):
    path = write_scene("entities:\n  - name: s\n    emitter: {shape: box, size: [1, -1, 1]}\n")
    with pytest.raises(SceneError, match=r"scene.yaml:3:.*emitter.size.*at least 0"):
        App().load(path)
    path = write_scene("entities:\n  - name: s\n    emitter: {shape: boxx}\n", "typo.yaml")
    with pytest.raises(SceneError, match=r"did you mean 'box'"):
        App().load(path)


@pytest.mark.parametrize("force, phrase", [
    ("{wind: {direction: [0, 0, 0]}}", "non-zero vector"),
    ("{wind: {gust: {period: 0}}}", "must be positive"),
    ("{wind: {strenght: 1}}", "did you mean 'strength'"),
    ("{drag: -1}", "at least 0"),
    ("{drag: {c: 1}}", "unknown key; expected one of k"),
    ("{drag: fast}", "expected"),
])
def test_bad_force_gives_a_located_error(write_scene, force, phrase):
    path = write_scene(f"entities:\n  - name: f\n    emitter: {{count: 1}}\n    forces:\n      - {force}\n")
    with pytest.raises(SceneError) as info:
        App().load(path)
    assert "scene.yaml:5:" in str(info.value) and phrase in str(info.value) and "entity 'f'" in str(info.value), str(info.value)


def test_force_plugins_work_alone_on_the_particles_plugin(write_scene):
    from ecs_anim.systems.core.plugin import CorePlugin
    from ecs_anim.systems.particles.plugin import ParticlesPlugin

    app = App(plugins=[CorePlugin, ParticlesPlugin, WindPlugin])
    app.load(write_scene("entities:\n  - name: p\n    emitter: {count: 3}\n    forces: [{wind: {strength: 2}}]\n"))
    assert isinstance(app.component("p", Forces).forces[0], Wind)
    with pytest.raises(SceneError, match="unknown force kind 'drag'"):
        App(plugins=[CorePlugin, ParticlesPlugin, WindPlugin]).load(
            write_scene("entities:\n  - name: p\n    emitter: {count: 3}\n    forces: [{drag: 1}]\n", "drag.yaml"))
