"""The plot plugin: the ``ecs-anim plot`` command (command.py) and its registry of curves (curves.py)."""

from __future__ import annotations

from ecs_anim import App, Plugin
from ecs_anim.arguments import seconds
from ecs_anim.registries import COMMANDS, Command
from ecs_anim.systems.plot.command import CHANNELS


def configure_plot(p) -> None:
    p.add_argument("scene")
    p.add_argument("--entity", action="append", required=True, help="entity whose curves to draw (repeat for more)")
    p.add_argument("--channel", action="append", choices=list(CHANNELS),
                   help="only these curves (repeat for more; default: all of the entity's)")
    p.add_argument("--time", type=seconds, default=None, help="mark the values at this time in seconds")
    p.add_argument("-o", "--output", required=True, help="curves.png (or .svg, .pdf)")


class PlotPlugin(Plugin):
    """``ecs-anim plot`` (needs the ``plot`` extra when it runs)."""

    name = "plot"

    def build(self, app: App) -> None:
        app.register(COMMANDS, "plot", Command("draw entities' animation curves over time to an image (needs matplotlib)",
                                               configure_plot, "ecs_anim.systems.plot.command:plot_command"))
