"""The TransformTable: rows dense as entities come and go while the world is built, and the
world matrices right after (against products of elementary factors along each path)."""

import esper
import numpy as np
import pytest

from ecs_anim import App, Plugin, math3d
from ecs_anim.components.transform import Transform
from ecs_anim.components.transform_table import TransformTable
from ecs_anim.schema import Int


def reference_world(app: App, entity: int) -> np.ndarray:
    """T Rx Ry Rz S from the elementary matrices, multiplied from the root down; an entity
    whose parent has no Transform (or was deleted) is a root."""
    t = app.try_component(entity, Transform)
    r = t.rotation
    local = (math3d.translation(t.translation) @ math3d.rotation_x(r[0]) @ math3d.rotation_y(r[1])
             @ math3d.rotation_z(r[2]) @ math3d.scaling(t.scale))
    parent = None if t.parent is None else app.try_component(t.parent, Transform)
    return local if parent is None else reference_world(app, t.parent) @ local


def assert_table_matches_world(app: App) -> None:
    """Every Transform in the world has exactly one row, rows are dense, and each row's
    world matrix is the product along its path."""
    table = app.resource(TransformTable)
    pairs = esper.get_component(Transform)
    assert table.count == len(pairs), f"{table.count} rows for {len(pairs)} transforms"
    assert sorted(table.entity[:table.count].tolist()) == sorted(e for e, _ in pairs), "rows and entities differ"
    for entity, t in pairs:
        assert t._table is table, f"entity {entity}'s Transform is not a view of the App's table"
        assert table.entity[t.row] == entity and table.row(entity) == t.row, f"entity {entity}: row mix-up"
        assert table.owners[t.row] is t
        np.testing.assert_allclose(t.world, reference_world(app, entity), atol=1e-12,
                                   err_msg=f"entity {entity} ({app.name_of.get(entity)}): wrong world matrix")


class _Grow(Plugin):
    """Test plugin: ``grow: N`` adds N children by hand while the world is built (the way
    skeletons and importers do), ``doomed: 1`` deletes its entity at the end of the build."""

    name = "test_grow"

    def build(self, app: App) -> None:
        app.add_component("grow", schema=Int(min=0), build=self._grow)
        app.add_component("doomed", schema=Int(), build=self._doom)

    @staticmethod
    def _grow(value, ctx):
        parent = ctx.entity

        def spawn():
            parent_t = ctx.app.try_component(parent, Transform)
            for i in range(int(value)):
                t = Transform(translation=(i + 1, 0, 0), rotation=(0, 0, 30 * i), scale=(1, 2, 1),
                              parent=parent, depth=parent_t.depth + 1)
                child = esper.create_entity(t)
                parent_t.children.append(child)
                grandchild = esper.create_entity(Transform(translation=(0, 1, 0), parent=child, depth=t.depth + 1))
                t.children.append(grandchild)

        ctx.defer(spawn)
        return None

    @staticmethod
    def _doom(value, ctx):
        entity = ctx.entity
        ctx.defer(lambda: esper.delete_entity(entity, immediate=True))
        return None


SCENE = """
entities:
  - name: root
    transform: {translation: [1, 0, 0], rotation: [0, 0, 90]}
    grow: 3
    children:
      - name: doomed
        transform: {translation: [0, 2, 0], scale: [3, 3, 3]}
        doomed: 1
        children:
          - name: orphan
            transform: {translation: [0, 0, 5], rotation: [45, 0, 0]}
      - name: arm
        transform: {translation: [2, 0, 0]}
        variation:
          translation: {times: [0, 1], points: [[2, 0, 0], [2, 1, 0], [2, 2, 0], [2, 3, 0]]}
        grow: 2
  - name: far
    transform: {translation: [0, -4, 0]}
"""


def test_entities_added_and_deleted_while_building_keep_rows_and_worlds(write_scene):
    app = App()
    app.add_plugin(_Grow())
    app.load(write_scene(SCENE))
    # 5 authored less the deleted one, and (3 + 2) children with a grandchild each
    assert app.resource(TransformTable).count == 4 + 2 * 5
    assert_table_matches_world(app)
    orphan = app.component("orphan", Transform)
    np.testing.assert_allclose(orphan.world, math3d.compose([0, 0, 5], [45, 0, 0]),
                               err_msg="a child whose parent was deleted is a root: its world is its local matrix")
    app.advance_to(0.5)
    assert_table_matches_world(app)
    # the arm's spline still lands on the arm's row after rows moved: x = 2, y = 1.5 at s = 0.5
    np.testing.assert_allclose(app.component("arm", Transform).translation, [2, 1.5, 0], atol=1e-12)
    app.restart()  # a rebuild: a fresh table, the same rows again
    assert app.resource(TransformTable).count == 14
    assert_table_matches_world(app)


def test_writing_through_a_transform_view_moves_the_entity_and_its_children(write_scene):
    # what a plugin does: poke a Transform's values; the next step propagates them
    app = App()
    app.add_plugin(_Grow())
    app.load(write_scene(SCENE))
    root = app.component("root", Transform)
    root.rotation[2] = 0.0
    root.translation = (0, 0, 7)
    app.step()
    assert app.resource(TransformTable).translation[root.row].tolist() == [0, 0, 7], "the view writes the table"
    arm = app.component("arm", Transform)
    np.testing.assert_allclose(arm.world[:3, 3], [0, 0, 7] + arm.translation, atol=1e-12)


def test_rows_stay_dense_when_rows_are_removed_and_added():
    table = TransformTable(capacity=2)
    owners = {}
    for entity, parent in ((1, None), (2, 1), (3, 2), (4, 1), (5, None)):
        owners[entity] = Transform._in_row(table, entity, parent, ((entity, 0, 0), (0, 0, 0), (1, 1, 1)))
    assert table.capacity >= 5 and table.depth[:5].tolist() == [0, 1, 2, 1, 0]
    table.remove(2)  # the last row (entity 5) fills row 1
    assert table.count == 4 and table.row(2) == -1
    assert owners[5].row == 1 and owners[5].translation.tolist() == [5, 0, 0], "the moved row keeps its values"
    assert owners[3].parent is None and owners[3].depth == 0, "the child of a removed entity is a root"
    assert owners[2].translation.tolist() == [2, 0, 0], "a removed Transform keeps its values in a table of its own"
    owners[6] = Transform._in_row(table, 6, 4, ((6, 0, 0), (0, 0, 0), (1, 1, 1)))
    root_stop, levels = table.plan()
    depth = table.depth[:table.count]
    assert np.all(np.diff(depth) >= 0), "plan sorts rows by depth"
    assert [(stop - start) for start, stop, _, _ in levels] == [1, 1], "depth 1: entity 4, depth 2: entity 6"
    for entity, t in owners.items():
        if entity != 2:
            assert table.entity[t.row] == entity and t.translation[0] == entity


def test_a_child_added_before_its_parent_is_still_propagated_after_it():
    # importers may create a child before its parent: the table finds the depths itself
    table = TransformTable()
    child = Transform._in_row(table, 7, 8, ((0, 1, 0), (0, 0, 0), (1, 1, 1)))
    parent = Transform._in_row(table, 8, None, ((3, 0, 0), (0, 0, 90), (1, 1, 1)))
    root_stop, levels = table.plan()
    assert root_stop == 1 and parent.row == 0 and child.row == 1 and child.depth == 1


def test_a_cycle_is_reported():
    table = TransformTable()
    Transform._in_row(table, 1, 2, None)
    Transform._in_row(table, 2, 1, None)
    with pytest.raises(ValueError, match="cycle"):
        table.plan()


def test_an_added_column_moves_with_its_rows():
    # e.g. the quaternion orientation of the curves work: a plugin's column follows the rows
    table = TransformTable(capacity=1)
    for entity in (1, 2, 3):
        Transform._in_row(table, entity, None, None)
    orientation = table.add_column("orientation", (4,), (0.0, 0.0, 0.0, 1.0))
    orientation[table.row(3)] = (1, 0, 0, 0)
    table.remove(1)
    Transform._in_row(table, 4, None, None)  # grows the arrays past the first capacity
    column = table.column("orientation")
    assert column[table.row(3)].tolist() == [1, 0, 0, 0] and column[table.row(4)].tolist() == [0, 0, 0, 1]
