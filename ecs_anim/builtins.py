"""The built-in plugins, in load order. Each is an ordinary Plugin written on the public API;
the engine names them by dotted path only, as an entry point names an installed plugin."""

BUILTIN_PLUGINS = [
    "ecs_anim.systems.core.plugin:CorePlugin",
    "ecs_anim.systems.particles.plugin:ParticlesPlugin",
    "ecs_anim.systems.particles.wind:WindPlugin",
    "ecs_anim.systems.particles.drag:DragPlugin",
    "ecs_anim.systems.particles.collision:CollisionPlugin",
    "ecs_anim.systems.particles.box_source:BoxSourcePlugin",
    "ecs_anim.systems.skinning.plugin:SkinPlugin",
    "ecs_anim.systems.gltf.plugin:GltfPlugin",
    "ecs_anim.systems.animation.plugin:AnimationPlugin",
    "ecs_anim.systems.usd.export:UsdExportPlugin",
    "ecs_anim.systems.render.plugin:RenderPlugin",
    "ecs_anim.systems.particles.draw:ParticleDrawPlugin",
    "ecs_anim.systems.bake.plugin:BakePlugin",
    "ecs_anim.systems.plot.plugin:PlotPlugin",
    "ecs_anim.systems.export.command:ExportPlugin",
]
