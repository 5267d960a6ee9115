"""Plane and sphere colliders: bounce by hand-worked formulas, nobody ends a step inside."""

import math

import numpy as np
import pytest

from ecs_anim import App, SceneError, inspect
from ecs_anim.components.collider import Collider
from ecs_anim.components.particles import Particles

DT = 0.01


def load(write_scene, text):
    return App().load(write_scene(text))


def set_state(app, name, position, velocity):
    """Overwrite the pool after time 0 (long lives: emission replaces nobody)."""
    pool = app.component(name, Particles)
    pool.position[:] = np.asarray(position, dtype=np.float32).reshape(-1, 3)
    pool.velocity[:] = np.asarray(velocity, dtype=np.float32).reshape(-1, 3)
    return pool


def one_particle(write_scene, collider, forces="[]"):
    return load(write_scene, f"""
        timestep_ms: 10
        entities:
          - name: wall
            collider: {collider}
          - name: p
            emitter: {{count: 1, speed: [0, 0], age: [100, 200]}}
            forces: {forces}
        """)


def test_plane_hit_lands_on_the_crossing_and_reflects_with_restitution_and_friction(write_scene):
    app = one_particle(write_scene, "{plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0.5, friction: 0.25}")
    # 20 steps reach y = 0.012; step 21 would end at y = -0.038, crossing at s = 0.012 / 0.05
    pool = set_state(app, "p", [0.0, 1.012, 0.0], [2.0, -5.0, 0.0])
    app.step(21)
    s = 0.012 / 0.05
    x_cross = 2.0 * DT * (20 + s)
    assert pool.position[0] == pytest.approx([x_cross, 0.0, 0.0], abs=1e-5), "put on the plane where the path crossed it"
    assert pool.position[0, 1] >= 0.0
    assert pool.velocity[0] == pytest.approx([2.0 * 0.75, 5.0 * 0.5, 0.0], rel=1e-5), "normal * -e, tangential * (1 - f)"
    app.step(10)  # flies away freely at the reflected velocity
    assert pool.velocity[0] == pytest.approx([1.5, 2.5, 0.0], rel=1e-5)
    assert pool.position[0] == pytest.approx([x_cross + 10 * DT * 1.5, 10 * DT * 2.5, 0.0], abs=1e-4)


def test_sphere_oblique_hit_reflects_about_the_normal_at_the_hit_point(write_scene):
    app = one_particle(write_scene, "{sphere: {center: [0, 0, 0], radius: 1}, restitution: 0.8, friction: 0.1}")
    # along -x at height 0.5: meets the sphere at (sqrt(0.75), 0.5, 0)
    pool = set_state(app, "p", [0.95, 0.5, 0.0], [-10.0, 0.0, 0.0])  # to x = 0.85 in one step
    app.step(1)
    hx = math.sqrt(0.75)
    n = np.array([hx, 0.5, 0.0])
    v = np.array([-10.0, 0.0, 0.0])
    vn = v @ n
    expected = -0.8 * vn * n + 0.9 * (v - vn * n)
    assert pool.position[0] == pytest.approx([hx, 0.5, 0.0], abs=1e-5)
    assert np.linalg.norm(pool.position[0].astype(float)) >= 1.0
    assert pool.velocity[0] == pytest.approx(expected, rel=1e-5)


def test_head_on_sphere_hit_reverses_with_restitution(write_scene):
    app = one_particle(write_scene, "{sphere: {center: [0, 2, 0], radius: 0.5}, restitution: 0.6}")
    pool = set_state(app, "p", [3.0, 2.0, 0.0], [-10.0, 0.0, 0.0])
    for _ in range(60):
        app.step()
        assert np.linalg.norm(pool.position[0].astype(float) - [0, 2, 0]) >= 0.5
    assert pool.velocity[0] == pytest.approx([6.0, 0.0, 0.0], rel=1e-5)


def test_fast_particle_passing_through_in_one_step_is_caught(write_scene):
    # 500 m/s at 10 ms: 5 m per step, both ends outside a 1 m ball; only a segment test sees it
    app = one_particle(write_scene, "{sphere: {center: [0, 0, 0], radius: 1}, restitution: 1}")
    pool = set_state(app, "p", [2.5, 0.0, 0.0], [-500.0, 0.0, 0.0])
    app.step(1)
    assert pool.position[0] == pytest.approx([1.0, 0.0, 0.0], abs=1e-5)
    assert pool.velocity[0] == pytest.approx([500.0, 0.0, 0.0], rel=1e-6)


def _random_pool_scene(collider_entity: str, count: int = 3000) -> str:
    return f"""
        seed: 5
        timestep_ms: 10
        entities:
          {collider_entity}
          - name: spray
            transform: {{translation: [0, 3, 0]}}
            emitter: {{count: {count}, speed: [1, 8], age: [0.5, 1.5]}}
            forces: [{{constant: [0, -10, 0]}}]
        """


def test_nobody_ends_a_step_below_a_tilted_offset_plane(write_scene):
    # the plane is in its entity's space: turned 30 degrees about z and lifted 0.5 m
    app = load(write_scene, _random_pool_scene("""- name: ramp
            transform: {translation: [0, 0.5, 0], rotation: [0, 0, 30]}
            collider: {plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0.3, friction: 0.2}"""))
    pool = app.component("spray", Particles)
    a = math.radians(30)
    normal, point = np.array([-math.sin(a), math.cos(a), 0.0]), np.array([0.0, 0.5, 0.0])
    hits = 0
    for _ in range(150):
        app.step()
        distance = (pool.position.astype(np.float64) - point) @ normal
        assert distance.min() >= 0.0, f"a particle is {-distance.min():.3g} m below the plane at t={app.clock.time:.2f}"
        hits += int((distance < 1e-4).sum())
    assert hits > 1000, "the test must actually make particles hit the plane"


def test_nobody_ends_a_step_inside_a_sphere_and_restart_is_identical(write_scene):
    app = load(write_scene, _random_pool_scene("""- name: ball
            transform: {translation: [0, 2, 0], scale: [0.5, 0.5, 0.5]}
            collider: {sphere: {center: [0, 0, 0], radius: 2}, restitution: 0.7}"""))
    pool = app.component("spray", Particles)
    closest = np.inf
    for _ in range(120):
        app.step()
        d = np.linalg.norm(pool.position.astype(np.float64) - [0, 2, 0], axis=1)
        assert d.min() >= 1.0, f"a particle is inside the sphere (distance {d.min():.9f} < 1) at t={app.clock.time:.2f}"
        closest = min(closest, d.min())
    assert closest < 1.0 + 1e-4, "particles must reach the surface (scale 0.5 times radius 2 = 1)"
    final = pool.position.copy()
    app.restart()
    app.step(120)
    assert np.array_equal(app.component("spray", Particles).position, final)


def test_animated_sphere_pushes_particles_out_of_its_way(write_scene):
    app = load(write_scene, """
        timestep_ms: 10
        entities:
          - name: plough
            variation:
              translation: {times: [0, 1], points: [[-3, 0, 0], [-1, 0, 0], [1, 0, 0], [3, 0, 0]]}
            collider: {sphere: {radius: 0.5}, restitution: 0}
          - name: dust
            emitter: {count: 400, speed: [0, 0], age: [100, 200]}
        """)
    rng = np.random.default_rng(2)
    pool = set_state(app, "dust", rng.uniform([-2, -0.4, -0.4], [2, 0.4, 0.4], (400, 3)), np.zeros((400, 3)))
    moved = 0
    for _ in range(100):
        app.step()
        center = np.array(app.component("plough", Collider).surface.world_center)
        d = np.linalg.norm(pool.position.astype(np.float64) - center, axis=1)
        assert d.min() >= 0.5, f"a particle is inside the moving sphere at t={app.clock.time:.2f}"
    moved = np.count_nonzero(np.abs(pool.position[:, 1:]).max(axis=1) > 0.4 + 1e-6)
    assert moved > 50, "the sphere must have swept particles aside"


def moving_collider(write_scene, collider, points, forces="[]"):
    """A collider whose entity moves at constant speed (collinear, evenly spaced Bezier points)
    over [0, 10] s, and one particle at rest that it will meet."""
    return load(write_scene, f"""
        timestep_ms: 10
        entities:
          - name: mover
            variation: {{translation: {{times: [0, 10], points: {points}}}}}
            collider: {collider}
          - name: p
            emitter: {{count: 1, speed: [0, 0], age: [100, 200]}}
            forces: {forces}
        """)


def test_a_rising_plane_bats_a_particle_off_at_one_plus_restitution_times_its_speed(write_scene):
    # the ground rises at u = 2 m/s; a particle at rest at y = 0.5 is met at t = 0.25 s. In the
    # plane's frame it arrives at -u and leaves at +e u: in the world, v = u + e u = (1 + e) u
    app = moving_collider(write_scene, "{plane: {normal: [0, 1, 0]}, restitution: 0.5}",
                          "[[0, 0, 0], [0, 6.6666667, 0], [0, 13.333333, 0], [0, 20, 0]]")
    pool = set_state(app, "p", [0.0, 0.5, 0.0], [0.0, 0.0, 0.0])
    for _ in range(24):
        app.step()
        assert pool.velocity[0].tolist() == [0.0, 0.0, 0.0], "untouched before the plane arrives"
    app.step(2)
    assert pool.velocity[0] == pytest.approx([0.0, 3.0, 0.0], abs=1e-4)
    for _ in range(50):
        app.step()
        plane_y = app.component("mover", Collider).surface.world_point[1]
        assert pool.position[0, 1] >= plane_y, "never below the moving plane"
    assert pool.velocity[0] == pytest.approx([0.0, 3.0, 0.0], abs=1e-4), "it flies off faster than the plane"


def test_friction_with_a_sliding_plane_drags_a_resting_particle_to_its_speed(write_scene):
    # a conveyor: the ground slides along x at 1 m/s; each contact keeps (1 - friction) of the
    # particle's velocity relative to it, so v_x -> 1 + (1 - f)^k (v_x - 1) -> 1
    app = moving_collider(write_scene, "{plane: {normal: [0, 1, 0]}, restitution: 0, friction: 0.5}",
                          "[[0, 0, 0], [3.3333333, 0, 0], [6.6666667, 0, 0], [10, 0, 0]]",
                          forces="[{constant: [0, -10, 0]}]")
    pool = set_state(app, "p", [0.0, 0.001, 0.0], [0.0, 0.0, 0.0])
    app.step(200)
    assert pool.velocity[0, 0] == pytest.approx(1.0, abs=1e-3)
    assert pool.position[0, 1] >= 0.0 and pool.position[0, 1] < 0.01, "still resting on the belt"


def test_a_moving_sphere_hits_a_particle_head_on_with_twice_its_speed_when_elastic(write_scene):
    # the ball (radius 0.5) moves along +x at 3 m/s from x = -1 and meets the particle at x = 1
    app = moving_collider(write_scene, "{sphere: {radius: 0.5}, restitution: 1}",
                          "[[-1, 0, 0], [9, 0, 0], [19, 0, 0], [29, 0, 0]]")
    pool = set_state(app, "p", [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    app.step(100)
    assert pool.velocity[0] == pytest.approx([6.0, 0.0, 0.0], abs=1e-4), "an elastic wall at u sends it off at 2 u"
    centre = app.component("mover", Collider).surface.world_center
    assert np.linalg.norm(pool.position[0].astype(float) - centre) >= 0.5


def test_a_ball_faster_than_its_size_per_step_does_not_pass_through_what_it_meets(write_scene):
    # radius 0.1 at 60 m/s: 0.6 m per step, so its centre jumps from x = -0.35 to 0.25 over a
    # particle at rest at 0 that neither placement covers. Seen from the ball, the particle moved
    # from 0.6 to 0 and entered it at x = c + r: it is put there and leaves at 2 u (elastic)
    app = moving_collider(write_scene, "{sphere: {radius: 0.1}, restitution: 1}",
                          "[[-3.35, 0, 0], [196.65, 0, 0], [396.65, 0, 0], [596.65, 0, 0]]")
    pool = set_state(app, "p", [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    app.step(5)
    assert pool.velocity[0].tolist() == [0.0, 0.0, 0.0] and app.component("mover", Collider).surface.world_center[0] < -0.3
    app.step()
    centre = app.component("mover", Collider).surface.world_center
    assert centre[0] == pytest.approx(0.25, abs=1e-6)
    assert pool.position[0] == pytest.approx([0.35, 0.0, 0.0], abs=1e-5), "on the ball's front, where it was met"
    assert pool.velocity[0] == pytest.approx([120.0, 0.0, 0.0], rel=1e-5)
    app.step(3)
    assert np.linalg.norm(pool.position[0].astype(float) - app.component("mover", Collider).surface.world_center) > 0.1


def test_a_collider_with_emitters_stops_only_their_particles(write_scene):
    # rain and sparks fall onto the same floor; the floor names only the rain
    app = load(write_scene, """
        timestep_ms: 10
        entities:
          - name: floor
            collider: {plane: {normal: [0, 1, 0]}, restitution: 0, emitters: [rain]}
          - name: rain
            transform: {translation: [0, 1, 0]}
            emitter: {count: 200, speed: [0, 1], age: [100, 200]}
            forces: [{constant: [0, -10, 0]}]
          - name: sparks
            transform: {translation: [0, 1, 0]}
            emitter: {count: 200, speed: [0, 1], age: [100, 200]}
            forces: [{constant: [0, -10, 0]}]
        """)
    rain, sparks = app.component("rain", Particles), app.component("sparks", Particles)
    for _ in range(100):
        app.step()
        assert rain.position[:, 1].min() >= 0.0, "the floor stops the rain"
    assert sparks.position[:, 1].max() < -1.0, "the sparks fall through: the floor does not name them"
    assert app.component("floor", Collider).emitters == [app.entity("rain")]
    assert inspect.state(app)["entities"]["floor"]["collider"]["emitters"] == ["rain"]


def test_newborns_inside_a_collider_are_pushed_out_at_time_zero(write_scene):
    app = load(write_scene, """
        entities:
          - name: ball
            collider: {sphere: {radius: 1}}
          - name: inside
            emitter: {count: 200, shape: box, size: [1, 1, 1], speed: [0, 0], age: [100, 200]}
        """)
    d = np.linalg.norm(app.component("inside", Particles).position.astype(np.float64), axis=1)
    assert d.min() >= 1.0
    assert d.max() == pytest.approx(1.0, abs=1e-5)


def test_collider_world_space_shows_in_inspect(write_scene):
    from ecs_anim import inspect

    app = load(write_scene, """
        entities:
          - name: floor
            transform: {translation: [0, -1, 0], rotation: [90, 0, 0]}
            collider: {plane: {normal: [0, 0, 1]}, friction: 0.5}
        """)
    c = inspect.state(app)["entities"]["floor"]["collider"]
    assert c["shape"] == "plane" and c["friction"] == 0.5 and c["restitution"] == 0.5
    assert c["point"] == pytest.approx([0, -1, 0])
    assert c["normal"] == pytest.approx([0, -1, 0], abs=1e-12), "Rx(90) turns +z to -y"


@pytest.mark.parametrize("collider, line, phrase", [
    ("{plane: {normal: [0, 1, 0]}, sphere: {radius: 1}}", 3, "exactly one shape"),
    ("{restitution: 0.5}", 3, "exactly one shape"),
    ("{plane: {normal: [0, 0, 0]}}", 3, "non-zero vector"),
    ("{sphere: {radius: -1}}", 3, "must be positive"),
    ("{sphere: {radius: 1}, friction: 2}", 3, "at most 1"),
    ("{sphere: {radius: 1}, restitusion: 2}", 3, "did you mean 'restitution'"),
    ("{sphere: {radius: 1}, emitters: []}", 3, "at least 1 items"),
    ("{sphere: {radius: 1}, emitters: rain}", 3, "expected a list of"),
    ("{sphere: {radius: 1}, emitters: [rian]}", 3, "no entity named 'rian' (did you mean 'rain'?)"),
    ("{sphere: {radius: 1}, emitters: [rain, c]}", 3, "entity 'c' has no emitter"),
])
def test_bad_collider_gives_a_located_error(write_scene, collider, line, phrase, cli):
    path = write_scene(f"entities:\n  - name: c\n    collider: {collider}\n  - name: rain\n    emitter: {{count: 1}}\n")
    with pytest.raises(SceneError) as info:
        App().load(path)
    text = str(info.value)
    assert f"{path.name}:{line}:" in text and phrase in text and "entity 'c'" in text, text
    result = cli("validate", path)
    assert result.returncode == 2 and phrase in result.stderr and "Traceback" not in result.stderr


def test_particles_driven_into_the_crease_of_ball_and_ground_end_outside_both(write_scene):
    # the ball (centre 0.8 m up, radius 1) dips into the ground; the crease is the circle at
    # x^2 + z^2 = 0.36. Particles just above the ground run into the ball there: the sphere's
    # normal at the hit points down and out, so its push-out alone would leave them under ground.
    app = load(write_scene, """
        timestep_ms: 10
        entities:
          - name: ground
            collider: {plane: {normal: [0, 1, 0]}, restitution: 0.2}
          - name: ball
            transform: {translation: [0, 0.8, 0]}
            collider: {sphere: {radius: 1}, restitution: 0.2}
          - name: p
            emitter: {count: 500, speed: [0, 0], age: [100, 200]}
        """)
    rng = np.random.default_rng(8)
    angle = rng.uniform(0, 2 * np.pi, 500)
    radial = np.stack([np.cos(angle), np.zeros(500), np.sin(angle)], axis=1)
    start = radial * rng.uniform(0.605, 0.64, 500)[:, None]
    start[:, 1] = rng.uniform(5e-7, 4e-6, 500)  # skimming the ground: hits within the margin of it
    pool = set_state(app, "p", start, -radial * 5.0)
    app.step(1)
    x = pool.position.astype(np.float64)
    assert x[:, 1].min() >= 0.0, f"{np.count_nonzero(x[:, 1] < 0)} particles below the ground"
    distance = np.linalg.norm(x - [0, 0.8, 0], axis=1)
    assert distance.min() >= 1.0 - 1e-5, f"{np.count_nonzero(distance < 1)} particles inside the ball"
    assert np.count_nonzero(np.abs(np.linalg.norm(x[:, [0, 2]], axis=1) - 0.6) < 0.01) > 400, "they end in the crease"


def test_ball_resting_on_the_ground_leaves_nobody_inside_either(write_scene):
    # the sphere dips 0.2 m into the ground: pushing a particle out of one can push it into the other
    app = load(write_scene, _random_pool_scene("""- name: ground
            collider: {plane: {normal: [0, 1, 0]}, restitution: 0.2}
          - name: ball
            transform: {translation: [0.5, 0.8, 0]}
            collider: {sphere: {radius: 1}, restitution: 0.2}""", count=4000))
    pool = app.component("spray", Particles)
    worst_plane, worst_sphere = np.inf, np.inf
    for _ in range(150):
        app.step()
        x = pool.position.astype(np.float64)
        outside_ball = np.linalg.norm(x - [0.5, 0.8, 0], axis=1) - 1
        worst_plane = min(worst_plane, x[:, 1].min())
        worst_sphere = min(worst_sphere, outside_ball.min())
    assert worst_plane >= 0.0 and worst_sphere >= 0.0, (worst_plane, worst_sphere)


def test_the_shipped_bat_scene_bats_sand_without_letting_a_grain_through():
    # scenes/bat.yaml: a ball of radius 0.5 swings at up to 7.5 m/s through falling sand
    from pathlib import Path

    app = App().load(Path(__file__).resolve().parent.parent / "scenes" / "bat.yaml")
    pool = app.component("hopper", Particles)
    fastest = 0.0
    for _ in range(400):
        app.step()
        centre = app.component("bat", Collider).surface.world_center
        d = np.linalg.norm(pool.position.astype(np.float64) - centre, axis=1)
        assert d.min() >= 0.5, f"a grain is inside the ball at t={app.clock.time:.2f}"
        fastest = max(fastest, float(np.abs(pool.velocity[:, 0]).max()))
    # falling sand has almost no horizontal speed of its own (under 0.2 m/s): the ball gives it that, and a
    # bounce relative to the moving ball (restitution 0.3) gives more than the ball's own speed
    assert 7.5 < fastest < 20.0, fastest
