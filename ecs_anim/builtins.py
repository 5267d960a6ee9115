"""The built-in plugins, in load order. Each is an ordinary Plugin written on the public API."""

BUILTIN_PLUGINS = [
    "ecs_anim.systems.core:CorePlugin",
    "ecs_anim.systems.particles:ParticlesPlugin",
    "ecs_anim.systems.wind:WindPlugin",
    "ecs_anim.systems.drag:DragPlugin",
    "ecs_anim.systems.collision:CollisionPlugin",
    "ecs_anim.systems.box_source:BoxSourcePlugin",
    "ecs_anim.systems.skin_plugin:SkinPlugin",
    "ecs_anim.systems.gltf_plugin:GltfPlugin",
    "ecs_anim.systems.usd_export:UsdExportPlugin",
    "ecs_anim.systems.render:RenderPlugin",
]
