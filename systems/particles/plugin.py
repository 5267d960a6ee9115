"""The particles plugin: emitters, their pools, forces, and the emission/dynamics/aging systems."""

from __future__ import annotations

from ecs_anim import App, Plugin, SystemSet
from ecs_anim.components.emitter import EMITTER_SHAPES, Emitter, EmitterSchema
from ecs_anim.components.forces import CONSTANT_SCHEMA, FORCES as FORCE_KINDS, ConstantForce, ForceKind, Forces, forces_schema
from ecs_anim.components.particles import Particles, summary, to_json
from ecs_anim.systems.bake.channels import BAKE_CHANNELS, BakeChannel
from ecs_anim.systems.particles.aging import AGING_RULE, AgingSystem
from ecs_anim.systems.particles.dynamics import DynamicsSystem
from ecs_anim.systems.particles.emission import POINT, EmissionSystem
from ecs_anim.systems.particles.rules import PARTICLE_SYSTEMS
from ecs_anim.systems.particles.fused_step import FusedStep
from ecs_anim.systems.particles.prewarm import PrewarmSystem


EMISSION = SystemSet("emission")
"""Stage EMISSION: particles born (every pool at time 0, then those AGING marked dying);
``Particles.born`` lists this step's newborns after it."""

FORCES = SystemSet("forces")
"""Stage DYNAMICS: the forces summed (inside DynamicsSystem, at the start of the step). Order
a system that prepares what a force reads (a temperature, a field) before it."""

INTEGRATION = SystemSet("integration")
"""Stage DYNAMICS: positions and velocities integrated over the step (DynamicsSystem, which
also runs the block hooks). Velocity fixes run after it; COLLISION is after it."""

AGING = SystemSet("aging")
"""Stage AGING: ages advanced and the death rule drawn (``Particles.dying``)."""


class ParticlesPlugin(Plugin):
    """YAML ``emitter:`` (an Emitter plus its Particles pool) and ``forces:`` (kinds in the
    FORCES registry, ``constant`` built in; shapes in EMITTER_SHAPES, ``point`` built in;
    per-particle systems in PARTICLE_SYSTEMS, the death rule ``aging`` first); systems EmissionSystem (EMISSION),
    DynamicsSystem (DYNAMICS) and AgingSystem (AGING); inspect key ``particles``."""

    name = "particles"

    def build(self, app: App) -> None:
        app.register(FORCE_KINDS, "constant", ForceKind(CONSTANT_SCHEMA, lambda value, ctx: ConstantForce(value),
                                                   doc="[x, y, z] newtons on every particle"))
        app.register(EMITTER_SHAPES, "point", POINT)
        app.register(PARTICLE_SYSTEMS, "aging", AGING_RULE)
        app.insert_resource(FusedStep())
        app.add_component("emitter", Emitter, schema=EmitterSchema(app))
        app.add_component("forces", Forces, schema=forces_schema(app))
        app.add_system(EmissionSystem(), in_set=EMISSION)
        app.add_system(DynamicsSystem(), in_set=(FORCES, INTEGRATION))
        app.add_system(AgingSystem(), in_set=AGING)
        app.add_system(PrewarmSystem(), after=AgingSystem)
        app.add_inspector(Particles, "particles", to_json, summary)
        app.register(BAKE_CHANNELS, "particles", BakeChannel(Particles, {"position": 3, "velocity": 3, "color": 3,
                                                                         "age": 0}, count=lambda pool: len(pool.position)))
