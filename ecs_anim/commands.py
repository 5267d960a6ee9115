"""The engine's own commands, registered in every App before its plugins (docs/cli.md): inspect,
validate and schema work on any scene whatever plugins it uses. Their runners live in
ecs_anim/cli.py; a plugin that registers one of these names is refused as registered twice."""

from __future__ import annotations

from .arguments import seconds as _seconds
from .registries import Command as _Command


def configure_inspect(p) -> None:
    p.add_argument("scene")
    p.add_argument("--time", type=_seconds, default=0.0, help="seconds; reached by round(t / timestep) steps")
    p.add_argument("--json", action="store_true", help="print the state as one JSON object (docs/cli.md)")
    p.add_argument("--profile", action="store_true", help="print the time per step of each system")
    p.add_argument("--cache", help="read the frame at --time from this baked cache instead of simulating")


def configure_validate(p) -> None:
    p.add_argument("scene")


def configure_schema(p) -> None:
    p.add_argument("-o", "--output", help="file to write, e.g. scene.schema.json (default: print it)")
    p.add_argument("--plugin", action="append", default=[], metavar="MODULE:CLASS",
                   help="describe this plugin's keys too (repeat for more); installed plugins are always in")


ENGINE_COMMANDS = {
    "inspect": _Command("simulate to a time and print the state", configure_inspect, "ecs_anim.cli:cmd_inspect",
                        trust=True),
    "validate": _Command("check a scene and report every problem", configure_validate, "ecs_anim.cli:cmd_validate",
                         trust=True),
    "schema": _Command("print or write the JSON Schema of scenes, for completion in editors", configure_schema,
                       "ecs_anim.cli:cmd_schema"),
}
"""name -> Command of the engine's commands."""
