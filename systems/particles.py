"""The particles plugin: emitters, their pools, forces, and the emission/dynamics/aging systems."""

from __future__ import annotations

from ecs_anim import App, Plugin
from ecs_anim.components.emitter import Emitter, EmitterSchema
from ecs_anim.components.forces import CONSTANT_SCHEMA, ConstantForce, Forces, forces_schema
from ecs_anim.components.particles import Particles, summary, to_json
from ecs_anim.systems.aging import AgingSystem
from ecs_anim.systems.dynamics import DynamicsSystem
from ecs_anim.systems.emission import EmissionSystem, point_source


class ParticlesPlugin(Plugin):
    """YAML ``emitter:`` (an Emitter plus its Particles pool) and ``forces:`` (kinds in the
    ``"forces"`` registry, ``constant`` built in; shapes in the emitter shapes registry,
    ``point`` built in); systems EmissionSystem (EMISSION),
    DynamicsSystem (DYNAMICS) and AgingSystem (AGING); inspect key ``particles``."""

    name = "particles"

    def build(self, app: App) -> None:
        app.register_force("constant", CONSTANT_SCHEMA, lambda value, ctx: ConstantForce(value),
                       doc="[x, y, z] newtons on every particle")
        app.register_emitter_shape("point", point_source)
        app.add_component("emitter", Emitter, schema=EmitterSchema(app))
        app.add_component("forces", Forces, schema=forces_schema(app))
        app.add_system(EmissionSystem())
        app.add_system(DynamicsSystem())
        app.add_system(AgingSystem())
        app.add_inspector(Particles, "particles", to_json, summary)
