"""The bake plugin: the ``ecs-anim bake`` command (commands.py; Zarr and Dask imported only when
it runs) and the registry of what a bake stores (channels.py)."""

from __future__ import annotations

from ecs_anim import App, Plugin
from ecs_anim.arguments import frame_range
from ecs_anim.registries import COMMANDS, Command


def configure_bake(p) -> None:
    frame_range(p, "the cache, e.g. cache.zarr (a folder)")
    p.add_argument("--force", action="store_true", help="replace a cache of another bake at -o")


class BakePlugin(Plugin):
    """``ecs-anim bake`` (needs the ``bake`` extra when it runs); ``render --cache`` and
    ``inspect --cache`` read what it wrote."""

    name = "bake"

    def build(self, app: App) -> None:
        app.register(COMMANDS, "bake", Command("simulate a range once and store every frame's state in a Zarr cache",
                                               configure_bake, "ecs_anim.systems.bake.commands:bake_command",
                                               trust=True))
