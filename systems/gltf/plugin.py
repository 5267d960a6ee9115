"""The glTF plugin: the ``gltf:`` key (a file's nodes, meshes, skins and animation as entities)
and the system that plays glTF animations."""

from __future__ import annotations

from ecs_anim import App, Plugin
from ecs_anim.components.gltf import GltfModel
from ecs_anim.systems.export.command import EXPORTERS, Exporter
from ecs_anim.systems.gltf.animation import GltfAnimationSystem
from ecs_anim.systems.core.keyframing import KeyframingSystem
from ecs_anim.systems.core.transform_propagation import TransformPropagationSystem


def _summary(model: GltfModel) -> str:
    played = f"playing {model.animation!r} ({model.duration:g} s)" if model.animation else "no animation"
    return f"{sum(1 for e in model.nodes if e >= 0)} nodes, {played}"


def _export(app, args) -> int:
    """``export -o out.glb|.gltf`` (systems/gltf/export.py, imported when an export runs)."""
    from ecs_anim.systems.gltf.export import export_command

    return export_command(app, args)


class GltfPlugin(Plugin):
    name = "gltf"

    def build(self, app: App) -> None:
        app.add_component("gltf", GltfModel)
        app.add_system(GltfAnimationSystem(), after=KeyframingSystem, before=TransformPropagationSystem)
        app.add_inspector(GltfModel, None, lambda m: {}, _summary)
        exporter = Exporter(_export, doc="glTF 2.0: nodes, meshes, skins and their animation (--end: default the "
                                         "scene's duration)")
        for suffix in (".glb", ".gltf"):
            app.register(EXPORTERS, suffix, exporter)
