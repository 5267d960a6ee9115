"""Transforms: rotation order T Rx Ry Rz S, hierarchy world matrices, keyframing, restart."""

import numpy as np
from scipy.spatial.transform import Rotation

from ecs_anim import App, math3d
from ecs_anim.components.transform_table import TransformTable
from ecs_anim.components.transform import Transform
from ecs_anim.components.variation import KeyframeBezierSpline


def test_rotation_about_each_axis_by_hand():
    # 90 degrees: x -> y about z, y -> z about x, z -> x about y (right-handed)
    assert np.allclose(math3d.rotation_z(90)[:3, :3] @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(math3d.rotation_x(90)[:3, :3] @ [0, 1, 0], [0, 0, 1])
    assert np.allclose(math3d.rotation_y(90)[:3, :3] @ [0, 0, 1], [1, 0, 0])


def test_euler_order_is_rx_ry_rz_against_scipy():
    rng = np.random.default_rng(3)
    for angles in rng.uniform(-180, 180, size=(20, 3)):
        # intrinsic X then Y then Z == matrix Rx @ Ry @ Rz acting on column vectors
        expected = Rotation.from_euler("XYZ", angles, degrees=True).as_matrix()
        assert np.allclose(math3d.rotation_xyz(angles)[:3, :3], expected, atol=1e-12)


def test_compose_hand_worked_90_degree_case():
    # T(1,2,3) Rx(90) S(2,1,1) applied to (1,1,0): S -> (2,1,0); Rx(90) -> (2,0,1); T -> (3,2,4)
    m = math3d.compose([1, 2, 3], [90, 0, 0], [2, 1, 1])
    assert np.allclose(m @ [1, 1, 0, 1], [3, 2, 4, 1])
    # order matters: Ry(90) then Rz(90) on x: Rz x = y, Ry y = y
    assert np.allclose(math3d.compose(rotation=[0, 90, 90])[:3, :3] @ [1, 0, 0], [0, 1, 0])


def test_compose_inverse_is_inverse():
    rng = np.random.default_rng(4)
    for _ in range(20):
        t, r, s = rng.normal(size=3), rng.uniform(-180, 180, 3), rng.uniform(0.2, 3, 3)
        assert np.allclose(math3d.compose_inverse(t, r, s) @ math3d.compose(t, r, s), np.eye(4), atol=1e-12)
    batch = math3d.compose(rng.normal(size=(5, 3)), rng.uniform(-90, 90, (5, 3)), np.ones((5, 3)))
    assert batch.shape == (5, 4, 4)


HIERARCHY = """
entities:
  - name: root
    transform: {translation: [1, 0, 0], rotation: [0, 0, 90]}
    children:
      - name: arm
        transform: {translation: [2, 0, 0], scale: [2, 2, 2]}
        children:
          - name: hand
            transform: {translation: [0, 1, 0], rotation: [90, 0, 0]}
"""


def test_hierarchy_world_matrices_by_hand(write_scene):
    app = App().load(write_scene(HIERARCHY))
    world = {n: app.component(n, Transform).world for n in ("root", "arm", "hand")}
    # root: Rz(90) then move by (1,0,0): origin -> (1,0,0), x axis -> y
    assert np.allclose(world["root"] @ [0, 0, 0, 1], [1, 0, 0, 1])
    # arm origin: root maps local (2,0,0) to (1,0,0) + Rz90 (2,0,0) = (1,2,0)
    assert np.allclose(world["arm"] @ [0, 0, 0, 1], [1, 2, 0, 1])
    # hand origin: arm scales (0,1,0) by 2 -> (0,2,0), rotates to (-2,0,0), adds (1,2,0) -> (-1,2,0)
    assert np.allclose(world["hand"] @ [0, 0, 0, 1], [-1, 2, 0, 1])
    # hand's local y: Rx(90) y = z, arm scale 2 -> 2z, root Rz keeps z -> (0,0,2)
    assert np.allclose(world["hand"][:3, :3] @ [0, 1, 0], [0, 0, 2])


ANIMATED = """
timestep_ms: 10
entities:
  - name: mover
    transform: {translation: [5, 5, 5], rotation: [0, 0, 10], scale: [1, 2, 1]}
    variation:
      translation: {times: [0, 1], points: [[0, 0, 0], [0, 0, 0], [3, 0, 0], [3, 0, 0]]}
    children:
      - name: child
        transform: {translation: [1, 0, 0]}
"""


def test_keyframed_property_follows_spline_others_stay_authored(write_scene):
    app = App().load(write_scene(ANIMATED))
    app.advance_to(0.5)
    t = app.component("mover", Transform)
    # s = 0.5 with control x = 0, 0, 3, 3: (0 + 0 + 3*3/8 + 3/8) = 1.5
    assert np.allclose(t.translation, [1.5, 0, 0])
    assert np.allclose(t.rotation, [0, 0, 10]), "rotation has no spline: the authored value stands"
    assert np.allclose(t.scale, [1, 2, 1])
    child = app.component("child", Transform)
    expected = math3d.compose([1.5, 0, 0], [0, 0, 10], [1, 2, 1]) @ math3d.compose([1, 0, 0])
    assert np.allclose(child.world, expected), "the child's world follows the animated parent in the same step"


def test_restart_restores_time_zero_and_authored_values(write_scene):
    app = App().load(write_scene(ANIMATED))
    start = {n: app.component(n, Transform).world.copy() for n in ("mover", "child")}
    app.advance_to(0.73)
    assert app.clock.steps == 73
    app.component("child", Transform).translation[:] = 99  # something a system or user poked
    app.restart()
    assert app.clock.time == 0 and app.clock.steps == 0
    assert np.allclose(app.component("child", Transform).translation, [1, 0, 0])
    for name, world in start.items():
        assert np.array_equal(app.component(name, Transform).world, world)


def test_two_runs_are_identical(write_scene):
    path = write_scene(ANIMATED)
    a, b = App().load(path), App().load(path)
    a.advance_to(0.9)
    b.step(90)
    assert np.array_equal(a.component("child", Transform).world, b.component("child", Transform).world)


def test_apps_do_not_share_worlds(write_scene):
    a = App().load(write_scene(ANIMATED, "a.yaml"))
    b = App().load(write_scene(HIERARCHY, "b.yaml"))
    a.step(10)
    assert set(a.names) == {"mover", "child"} and set(b.names) == {"root", "arm", "hand"}
    assert np.allclose(b.component("arm", Transform).world @ [0, 0, 0, 1], [1, 2, 0, 1])
    assert a.clock.steps == 10 and b.clock.steps == 0


def _random_tree_yaml(rng, count: int) -> tuple[str, dict[str, str | None]]:
    """A scene of ``count`` entities in a random forest (several roots, wide and deep levels),
    each with a random translation, rotation and scale; also returns name -> parent name."""
    parent_of: dict[str, str | None] = {}
    children: dict[str | None, list[str]] = {None: []}
    for i in range(count):
        name = f"e{i}"
        parent = None if i < 3 else f"e{rng.integers(0, i)}"  # any earlier entity: depths vary
        parent_of[name] = parent
        children.setdefault(parent, []).append(name)
        children[name] = []

    def entity(name: str, indent: str) -> list[str]:
        t, r, s = rng.normal(size=3).round(3), rng.uniform(-180, 180, 3).round(2), rng.uniform(0.3, 2, 3).round(2)
        lines = [f"{indent}- name: {name}",
                 f"{indent}  transform: {{translation: {t.tolist()}, rotation: {r.tolist()}, scale: {s.tolist()}}}"]
        if children[name]:
            lines.append(f"{indent}  children:")
            for child in children[name]:
                lines += entity(child, indent + "    ")
        return lines

    lines = ["entities:"]
    for root in children[None]:
        lines += entity(root, "  ")
    return "\n".join(lines) + "\n", parent_of


def test_world_matrices_of_a_random_forest_match_the_product_along_each_path(write_scene):
    # reference: each local matrix from the elementary factors T @ Rx @ Ry @ Rz @ S (not the
    # closed form the system uses), multiplied from the root down, entity by entity
    rng = np.random.default_rng(11)
    text, parent_of = _random_tree_yaml(rng, 60)
    app = App().load(write_scene(text))
    transforms = {name: app.component(name, Transform) for name in parent_of}
    depths = {t.depth for t in transforms.values()}
    assert len(depths) >= 4 and max(sum(t.depth == d for t in transforms.values()) for d in depths) >= 5, \
        "the forest must be both deep and wide to test the per-depth batching"

    def reference(name: str) -> np.ndarray:
        t = transforms[name]
        r = t.rotation
        local = (math3d.translation(t.translation) @ math3d.rotation_x(r[0]) @ math3d.rotation_y(r[1])
                 @ math3d.rotation_z(r[2]) @ math3d.scaling(t.scale))
        parent = parent_of[name]
        return local if parent is None else reference(parent) @ local

    for name, t in transforms.items():
        assert np.allclose(t.world, reference(name), atol=1e-12), f"{name} (depth {t.depth}): wrong world matrix"


def test_world_is_a_live_view_of_the_table_and_a_copy_keeps_a_step(write_scene):
    # the world matrix is written in place into the App's table every step (no copies out):
    # a matrix held across steps follows the entity, a copy keeps the step it was taken at
    app = App().load(write_scene(ANIMATED))
    app.advance_to(0.2)
    held = app.component("child", Transform).world
    snapshot = held.copy()
    app.advance_to(0.6)
    mover = app.component("mover", Transform)
    assert np.array_equal(held, mover.world @ math3d.compose([1, 0, 0])), "the held view reads this step's matrix"
    assert not np.allclose(held, snapshot), "the child moved meanwhile, so the copy from t = 0.2 differs"
    assert np.shares_memory(held, app.resource(TransformTable).world), "Transform.world is a view of the table's world column"


def test_every_property_follows_its_own_spline_when_splines_share_times(write_scene):
    # keyframing evaluates splines with the same times together: each must still land on
    # its own entity and property
    rng = np.random.default_rng(8)
    shared, other = [0, 1, 2], [0, 0.7]
    lines, expected = ["entities:"], {}
    for i in range(6):
        lines += [f"  - name: m{i}", "    variation:"]
        for prop in ("translation", "rotation", "scale")[: 1 + i % 3]:
            times = shared if (i + len(prop)) % 2 else other
            points = rng.normal(size=(4 * (len(times) - 1), 3)).round(3)
            lines.append(f"      {prop}: {{times: {times}, points: {points.tolist()}}}")
            expected[(f"m{i}", prop)] = KeyframeBezierSpline(times, points)
    app = App().load(write_scene("\n".join(lines) + "\n"))
    for t in (0.0, 0.35, 1.0, 1.5, 2.5):
        app.advance_to(t)
        for (name, prop), spline in expected.items():
            value = getattr(app.component(name, Transform), prop)
            assert np.array_equal(value, spline.evaluate(app.clock.time)), f"{name}.{prop} at t={t}"


def test_normal_matrix_is_the_inverse_transpose_up_to_a_positive_factor():
    rng = np.random.default_rng(12)
    for _ in range(20):
        m = math3d.compose(rng.normal(size=3), rng.uniform(-180, 180, 3), rng.uniform(0.2, 3, 3) * rng.choice([-1, 1], 3))
        n = math3d.normal_matrix(m)
        expected = np.linalg.inv(m[:3, :3]).T
        factor = n[0, 0] / expected[0, 0]
        assert factor > 0, "a mirroring scale must not flip the normals"
        assert np.allclose(n, factor * expected, atol=1e-12)


def test_normal_matrix_of_a_zero_scale_is_the_limit_not_an_error():
    # a sphere squashed flat along y: every normal turns along y, as the inverse transpose of
    # diag(1, e, 1) does when e -> 0; squashed along two axes: no surface, no normals
    n = math3d.normal_matrix(math3d.compose(rotation=[0, 0, 30], scale=[1, 0, 1]))
    normal = n @ np.array([0.6, 0.1, 0.8])
    assert np.allclose(normal / np.linalg.norm(normal), math3d.rotation_z(30)[:3, :3] @ [0, 1, 0])
    assert np.allclose(math3d.normal_matrix(math3d.compose(scale=[0, 0, 1])), 0)
