"""The workshop example plugin (examples/plugin_vortex/ecs_anim_vortex/workshop.py) adds, through
the public API only, a force, an emitter shape, a collider shape, a mesh primitive and a
drawable; its scene uses all five, and each does its job. Also: two Apps with different plugin
sets in one process never see each other's keys, shapes, primitives or systems."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ecs_anim import App, SceneError
from ecs_anim.components.collider import Collider
from ecs_anim.components.mesh import Mesh
from ecs_anim.components.particles import Particles

workshop = pytest.importorskip("ecs_anim_vortex.workshop",
                               reason="the vortex example is not installed (pip install -e examples/plugin_vortex)")

SCENE = Path(__file__).resolve().parent.parent / "examples" / "plugin_vortex" / "scenes" / "workshop.yaml"
PLUGIN = "plugins: [ecs_anim_vortex.workshop:WorkshopPlugin]\n"


def test_attractor_force_is_a_spring_to_its_centre(write_scene):
    path = write_scene(PLUGIN + "entities:\n  - name: e\n    emitter: {count: 3, position: [1, 2, 0], speed: [0, 0], mass: 0.5}\n"
                       "    forces: [{attractor: {center: [0, 0, 3], strength: 2}}]\n")
    app = App().load(path)
    app.step()  # explicit Euler: x stays (v was 0), v += F / m dt with F = 2 (c - x)
    pool = app.component("e", Particles)
    expected = 2.0 * (np.array([0, 0, 3]) - np.array([1, 2, 0])) / 0.5 * 0.01
    assert np.allclose(pool.velocity, expected, rtol=1e-6), pool.velocity


def test_disc_source_fills_its_disc_uniformly_and_sprays_along_the_entity_up(write_scene):
    path = write_scene(PLUGIN + "entities:\n  - name: e\n    transform: {translation: [1, 2, 3], rotation: [90, 0, 0]}\n"
                       "    emitter: {count: 20000, shape: disc, radius: 0.5, speed: [2, 3]}\n")
    app = App().load(path)
    pool = app.component("e", Particles)
    offset = pool.position.astype(float) - [1, 2, 3]
    # rotated 90 deg about x: the entity's xz plane is the world's xy plane, its +y is world +z
    assert np.abs(offset[:, 2]).max() < 1e-6, "born in the disc's plane"
    radius = np.hypot(offset[:, 0], offset[:, 1])
    assert radius.max() <= 0.5 + 1e-6
    inner = np.mean(radius < 0.25)  # uniform over the area: a quarter inside half the radius
    assert abs(inner - 0.25) < 4 * np.sqrt(0.25 * 0.75 / len(radius)), inner
    direction = pool.velocity / np.linalg.norm(pool.velocity, axis=1, keepdims=True)
    assert np.allclose(direction, [0, 0, 1], atol=1e-6)
    speed = np.linalg.norm(pool.velocity, axis=1)
    assert speed.min() >= 2 - 1e-5 and speed.max() <= 3 + 1e-5


def test_box_shape_keys_are_refused_on_another_shape(write_scene):
    path = write_scene(PLUGIN + "entities:\n  - name: e\n    emitter: {radius: 1}\n")
    with pytest.raises(SceneError, match="applies only to shape disc"):
        App().load(path)


def _highest_under_slab(path) -> float:
    """The highest any particle below the slab's footprint gets over 1.5 s."""
    app, highest = App().load(path), -np.inf
    for t in np.arange(0.05, 1.5, 0.05):
        app.advance_to(t)
        pool = app.component("fountain", Particles)
        under = np.all(np.abs(pool.position[:, [0, 2]]) < 0.8, axis=1)
        highest = max(highest, float(pool.position[under, 1].max()))
    return highest


def test_aabb_collider_stops_the_fountain_under_the_slab(tmp_path):
    assert App().load(SCENE).component("slab", Collider).surface.world_low[1] == pytest.approx(2.1)
    highest = _highest_under_slab(SCENE)
    assert highest <= 2.1 + 1e-5, f"a particle got into or through the slab (y = {highest})"
    # without the collider the same drops rise past the slab's top: the box is what stops them
    free = tmp_path / "free.yaml"
    free.write_text(SCENE.read_text().replace("    collider: {aabb: {size: [1.6, 0.2, 1.6]}, restitution: 0.3}\n", ""))
    assert _highest_under_slab(free) > 2.3


def test_torus_primitive_lies_on_its_tube(write_scene):
    path = write_scene(PLUGIN + "entities:\n  - name: t\n    mesh: {primitive: torus, major: 2, minor: 0.5, segments: 12, sides: 8}\n"
                       "  - name: s\n    mesh: {primitive: torus, segments: 5, sides: 4, subdivide: 2}\n")
    app = App().load(path)
    mesh = app.component("t", Mesh)
    v = mesh.vertices.astype(float)
    assert len(v) == 12 * 8 and len(mesh.triangles) == 2 * 12 * 8
    tube = np.hypot(np.hypot(v[:, 0], v[:, 2]) - 2.0, v[:, 1])
    assert np.allclose(tube, 0.5, atol=1e-6), "every vertex is minor from the tube's centre circle"
    centre = 2.0 * np.stack([v[:, 0], 0 * v[:, 1], v[:, 2]], 1) / np.hypot(v[:, 0], v[:, 2])[:, None]
    assert np.allclose(mesh.normals, (v - centre) / 0.5, atol=1e-5), "normals point away from the tube's centre"
    # triangles face outwards: their normal agrees with the vertex normals
    a, b, c = (v[mesh.triangles[:, k]] for k in range(3))
    assert np.all(np.einsum("ij,ij->i", np.cross(b - a, c - a), mesh.normals[mesh.triangles[:, 0]]) > 0)
    # the counts it declares predict subdivision (a too-large torus is refused before it is built)
    v0, e0, t0, q0 = workshop.torus_counts(1, 1, 5, 4)
    from ecs_anim.components.mesh import _predict_vertices

    assert _predict_vertices(v0, e0, t0, q0, 2) == len(app.component("s", Mesh).vertices)


def test_beacon_drawable_is_framed_by_the_camera(write_scene):
    from ecs_anim.systems.render.view import scene_bounds

    path = write_scene(PLUGIN + "entities:\n  - name: b\n    transform: {translation: [1, 0, 2]}\n"
                       "    beacon: {size: [0.4, 1, 0.2]}\n")
    low, high = scene_bounds(App().load(path))
    assert np.allclose(low, [0.8, 0, 1.9]) and np.allclose(high, [1.2, 1, 2.1])


@pytest.mark.gl
def test_the_workshop_scene_draws_beacon_torus_and_particles(ctx):
    from ecs_anim.systems.render import gfx
    from ecs_anim.systems.render.offscreen import HeadlessRenderer
    from ecs_anim.systems.render.plugin import RenderSystem
    from ecs_anim.systems.render.view import ViewState

    app = App().load(SCENE)
    renderer = HeadlessRenderer(app, (320, 180), samples=0, ctx=ctx)
    app.init_resource(ViewState).grid = False
    pixels = renderer.frame(1.0).astype(int)
    view_proj = app.get_system(RenderSystem).view_proj
    column, row = gfx.project(view_proj, [1.2, 0.6, 1.2], (320, 180))  # the beacon's middle
    r, g, b = pixels[int(row), int(column)]
    assert r > 120 and r > g + 80 and r > b + 80, f"the beacon is drawn red there, got {(r, g, b)}"
    column, row = gfx.project(view_proj, [0.0, 0.3, 1.02], (320, 180))  # the torus's near side
    r, g, b = pixels[int(row), int(column)]
    assert r > 100 and g > 70 and b < r - 40, f"the torus is drawn gold there, got {(r, g, b)}"
    renderer.release()


def test_two_apps_never_see_each_others_keys_shapes_primitives_or_systems(write_scene):
    from ecs_anim.components.collider import COLLIDER_SHAPES
    from ecs_anim.components.emitter import EMITTER_SHAPES
    from ecs_anim.components.forces import FORCES
    from ecs_anim.components.mesh import PRIMITIVES
    from ecs_anim.systems.render.view import DRAWABLES
    from ecs_anim.systems.core.plugin import CorePlugin
    from ecs_anim.systems.particles.collision import CollisionSystem
    from ecs_anim.systems.particles.plugin import ParticlesPlugin

    full = App(plugins=None)
    full.add_plugin(workshop.WorkshopPlugin)
    bare = App(plugins=[CorePlugin, ParticlesPlugin])
    assert {"box", "disc"} <= set(full.registry(EMITTER_SHAPES)) and set(bare.registry(EMITTER_SHAPES)) == {"point"}
    assert "attractor" in full.registry(FORCES) and "attractor" not in bare.registry(FORCES)
    assert "aabb" in full.registry(COLLIDER_SHAPES) and not bare.registry(COLLIDER_SHAPES)
    assert "torus" in full.registry(PRIMITIVES) and "torus" not in bare.registry(PRIMITIVES)
    assert workshop.Beacon in full.registry(DRAWABLES) and not bare.registry(DRAWABLES)
    assert full.get_system(CollisionSystem) is not None and bare.get_system(CollisionSystem) is None
    assert "collider" not in bare.components and "beacon" not in bare.components
    # and through scenes: what the full App accepts, the bare one refuses with the reason
    for text, message in [("emitter: {shape: box}", "expected one of point, got 'box'"),
                          ("emitter: {shape: disc}", "expected one of point, got 'disc'"),
                          ("mesh: {primitive: torus}", "expected one of box, sphere, cylinder, plane, got 'torus'"),
                          ("emitter: {}\n    forces: [{attractor: {}}]", "unknown force kind 'attractor'")]:
        path = write_scene(f"entities:\n  - name: e\n    {text}\n")
        full.load(path)
        with pytest.raises(SceneError, match=message):
            bare.load(path)
    # the full App's world is its own: loading into the bare one left it as it was
    assert set(full.names) == {"e"} and full.component("e", Particles) is not None
