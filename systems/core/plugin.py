"""The core plugin: transforms, variations, meshes, materials, keyframing and propagation."""

from __future__ import annotations

import numpy as np

from ecs_anim import App, Plugin, SystemSet, math3d
from ecs_anim.components.material import Material
from ecs_anim.components.mesh import BUILT_IN_PRIMITIVES, PRIMITIVES, Mesh, MeshSchema, Primitive
from ecs_anim.components.transform import Transform
from ecs_anim.components.transform_table import TransformTable
from ecs_anim.components.variation import Variation
from ecs_anim.systems.core.keyframing import KeyframingSystem
from ecs_anim.systems.core.transform_propagation import TransformPropagationSystem
from ecs_anim.systems.plot.curves import CURVES, Curves


def _transform_json(t: Transform) -> dict:
    # both forms of the rotation, whichever drives the entity (docs/cli.md, inspect)
    euler = t.rotation if t.orientation is None else math3d.euler_from_quaternion(t.orientation)
    quaternion = t.orientation if t.orientation is not None else math3d.quaternion_from_euler(t.rotation)
    return {
        "translation": t.translation.tolist(),
        "rotation": euler.tolist(),
        "orientation": quaternion.tolist(),
        "rotation_mode": "euler" if t.orientation is None else "quaternion",
        "scale": t.scale.tolist(),
        "world": t.world.tolist(),
    }


def _transform_summary(t: Transform) -> str:
    x, y, z = t.world[:3, 3]
    if t.orientation is not None:
        return f"at ({x:.3f}, {y:.3f}, {z:.3f}), orientation {np.round(t.orientation, 4).tolist()} [x, y, z, w]"
    return f"at ({x:.3f}, {y:.3f}, {z:.3f}), rotation {np.round(t.rotation, 3).tolist()} deg"


KEYFRAMING = SystemSet("keyframing")
"""Stage KEYFRAMING: splines evaluated into the local transform values. Order a system that
sets local values by hand after it, before PROPAGATION."""

PROPAGATION = SystemSet("propagation")
"""Stage KEYFRAMING, after KEYFRAMING: world matrices from the hierarchy. Transform.world is
final after it; order anything in KEYFRAMING that reads world matrices after it."""


class CorePlugin(Plugin):
    name = "core"

    def build(self, app: App) -> None:
        app.init_world_resource(TransformTable)  # the columns every Transform is a row of
        app.add_component("transform", Transform, always=True)
        app.add_component("variation", Variation)
        app.register(CURVES, Variation, Curves(Variation, lambda variation: variation.splines))
        app.add_component("material", Material)
        for name, (build, fields, counts) in BUILT_IN_PRIMITIVES.items():
            app.register(PRIMITIVES, name, Primitive(build, fields, counts))
        app.add_component("mesh", Mesh, schema=MeshSchema(app), cache=True)  # immutable: built once per load
        app.add_system(KeyframingSystem(), in_set=KEYFRAMING, before=PROPAGATION)
        app.add_system(TransformPropagationSystem(), in_set=PROPAGATION)
        app.add_inspector(Transform, None, _transform_json, _transform_summary)
