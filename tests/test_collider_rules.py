"""Collider shapes as rules (docs/plugins.md, collider shapes): a plugin's shape reaches the
compiled collision pass like the plane and the sphere, the compiled pass and the numpy one give
the same bits, and a shape whose rule cannot be compiled is named in a note and still collides."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from ecs_anim import App, Plugin
from ecs_anim.components.collider import COLLIDER_SHAPES, ColliderShape
from ecs_anim.components.particles import Particles
from ecs_anim.schema import Float, Record
from ecs_anim.systems.particles import codegen, contact
from ecs_anim.systems.particles.collision import CollisionStep
from ecs_anim.systems.particles.fused_step import FusedStep

FIELDS = ("position", "velocity", "color", "age", "birth", "dying")

SCENE = """
plugins: [ecs_anim_vortex.workshop:WorkshopPlugin]
seed: 3
timestep_ms: 10
entities:
  - name: ground
    collider: {plane: {normal: [0.1, 1, 0]}, restitution: 0.4, friction: 0.2}
  - name: ball
    transform: {translation: [0, 1.2, 0]}
    variation:
      translation: {times: [0, 1], points: [[0, 1.2, 0], [0.2, 1.1, 0], [0.4, 1.0, 0], [0.6, 0.9, 0]]}
    collider: {sphere: {radius: 0.35}, restitution: 0.8}
  - name: slab
    transform: {translation: [0, 2.0, 0]}
    collider: {aabb: {size: [1.6, 0.2, 1.6]}, restitution: 0.3, friction: 0.1}
  - name: fountain
    emitter: {count: 6000, shape: box, size: [0.6, 0, 0.6], velocity: [0, 6, 0], speed: [0, 2], age: [0.5, 1.5]}
    forces: [{constant: [0, -9.8, 0]}]
"""


def _app(path, fused: bool) -> App:
    app = App()
    settings = app.resource(FusedStep)
    settings.background, settings.enabled = False, fused
    return app.load(path)


def test_a_plugin_shape_reaches_the_fused_pass_with_the_numpy_paths_bits(write_scene):
    path = write_scene(SCENE)
    fused, alone = _app(path, True), _app(path, False)
    fused.step(60)
    alone.step(60)
    assert fused.resource(FusedStep).fused_steps == 61, "the pool the box acts on took the compiled pass every step"
    assert alone.resource(FusedStep).fused_steps == 0
    a, b = fused.component("fountain", Particles), alone.component("fountain", Particles)
    for field in FIELDS:
        assert np.array_equal(getattr(a, field), getattr(b, field)), f"{field}: the fused pass differs"
    packed = next(iter(fused.resource(CollisionStep).packed.values()))
    assert [s.contact.__name__ for s in packed.shapes] == ["plane_contact", "sphere_contact", "aabb_contact"]
    # the slab stopped drops under it: none inside the box, and some resting on or bouncing under it
    x = a.position.astype(np.float64)
    inside = np.all((x > [-0.8, 1.9, -0.8]) & (x < [0.8, 2.1, 0.8]), axis=1)
    assert not inside.any()


def _random_paths(n: int, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Paths around the scene's colliders: starts anywhere near them, short and long steps."""
    x0 = rng.uniform([-1.2, -0.3, -1.2], [1.2, 2.4, 1.2], (n, 3)).astype(np.float32)
    v = rng.normal(0, 3, (n, 3)).astype(np.float32)
    step = (v * rng.choice([0.01, 0.1, 0.5], (n, 1))).astype(np.float32)
    return x0 + step, v, step


def test_the_compiled_collision_pass_and_the_numpy_one_give_the_same_bits(write_scene):
    """The pass over the same random paths, compiled and on numpy columns, with still and moving
    colliders of all three shapes: bit for bit (the same rules, no contracted multiply-adds)."""
    app = _app(write_scene(SCENE), False)
    rng = np.random.default_rng(5)
    for steps in (1, 30):  # the ball still at first, then moving
        app.step(steps)
        packed = next(iter(app.resource(CollisionStep).packed.values()))
        assert packed.module is not None, "the collision pass compiled"
        x1, v, moved = _random_paths(20000, rng)
        compiled = (x1.copy(), v.copy())
        hits = packed.module.collide_moved(*compiled, moved, *packed.arrays(), *contact.scratch(1 << 14))
        numpy = (x1.copy(), v.copy())
        assert contact.resolve(*numpy, None, moved, packed) == hits > 100
        assert np.array_equal(compiled[0], numpy[0]) and np.array_equal(compiled[1], numpy[1])
        x0 = x1 - moved  # and from the paths' starts
        compiled, numpy = (x1.copy(), v.copy()), (x1.copy(), v.copy())
        hits = packed.module.collide_from(*compiled, x0, *packed.arrays(), *contact.scratch(1 << 14))
        assert contact.resolve(*numpy, x0, None, packed) == hits
        assert np.array_equal(compiled[0], numpy[0]) and np.array_equal(compiled[1], numpy[1])
    assert packed.tables[1][2][0, contact.MOVING] == 1.0, "the ball moved in the second round"


def test_the_box_rule_pushes_out_to_the_nearest_face_by_hand():
    """aabb_contact on numpy columns against the answer worked by hand."""
    from ecs_anim_vortex.workshop import aabb_contact

    points = np.array([[0.9, 0.0, 0.0], [0.5, 0.5, 1.5], [0.0, -0.95, 0.0]])  # near +x, outside, near -y
    end = (points[:, 0], points[:, 1], points[:, 2])
    hit, position, normal, point = aabb_contact(end, end, (-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))
    assert hit.tolist() == [True, False, True]
    assert np.allclose(np.stack(normal, 1)[[0, 2]], [[1, 0, 0], [0, -1, 0]])
    assert np.allclose(np.stack(point, 1)[[0, 2]], [[1, 0, 0], [0, -1, 0]])
    assert np.stack(position, 1)[0, 0] > 1.0 and np.stack(position, 1)[2, 1] < -1.0


def ceiling_contact(start, end, height):
    """Particles stay below ``height``: a path ending above it is put back on it."""
    x, y, z = end
    return y > height, (x, np.minimum(y, height) - 1e-6, z), (0.0 * x, -1.0 + 0.0 * x, 0.0 * x), (x, height + 0.0 * y, z)


class Ceiling(ColliderShape):
    """A ceiling whose rule is given as a lambda around the real one: not importable by name."""

    schema = Record({"height": Float(default=1.0)}, default=None)
    contact = staticmethod(lambda start, end, height: ceiling_contact(start, end, height))

    def __init__(self, value):
        self.height, self.world_height = value["height"], None

    def place(self, world):
        self.world_height = self.height + world[1, 3]

    def parameters(self):
        return {"height": self.world_height}


class CeilingPlugin(Plugin):
    name = "ceiling"

    def build(self, app):
        app.register(COLLIDER_SHAPES, "ceiling", Ceiling)


def test_a_shape_whose_rule_cannot_be_compiled_is_named_and_still_collides(write_scene):
    path = write_scene("""
        timestep_ms: 10
        entities:
          - name: lid
            collider: {ceiling: {height: 1}, restitution: 0.5}
          - name: p
            emitter: {count: 1, speed: [0, 0], age: [100, 200]}
    """)
    app = App()
    app.add_plugin(CeilingPlugin)
    app.resource(FusedStep).background = False
    app.load(path)
    from ecs_anim.cli import _notes

    notes = _notes(app)
    assert any("collider shape 'ceiling' cannot be compiled" in n and "not a function at the top level" in n
               for n in notes), notes
    app.step(1)
    pool = app.component("p", Particles)
    pool.position[:] = [[0.0, 0.99, 0.0]]
    pool.velocity[:] = [[1.0, 2.0, 0.0]]
    fused = app.resource(FusedStep).fused_steps
    app.step(1)  # to y = 1.01: put back under the lid, the upward 2 m/s bounced to -1 m/s
    assert pool.position[0, 1] < 1.0 and pool.position[0, 1] == pytest.approx(1.0, abs=1e-5)
    assert pool.velocity[0] == pytest.approx([1.0, -1.0, 0.0], rel=1e-6)
    assert app.resource(FusedStep).fused_steps == fused, "the pool the lid acts on steps on the numpy path"


def test_validate_names_no_note_for_the_workshop_box(cli):
    validated = cli("validate", ROOT / "examples" / "plugin_vortex" / "scenes" / "workshop.yaml", timeout=300)
    assert validated.returncode == 0, validated.stderr
    assert "note:" not in validated.stdout + validated.stderr


def test_a_shape_rule_missing_a_parameter_says_which():
    class Broken(ColliderShape):
        contact = staticmethod(ceiling_contact)

        def __init__(self, value):
            pass

        def parameters(self):
            return {"hieght": 1.0}

    class Placed:
        shape, surface, restitution, friction = "broken", Broken({}), 0.5, 0.0

        def motion(self):
            return np.zeros((3, 4))

    with pytest.raises(ValueError, match="takes height, which its parameters"):
        contact.pack([Placed()], 0.01, {"broken": Broken})
    assert codegen.CollisionPlan(()).rules() == ()
