"""Errors a person can act on: every problem names file:line:column, entity and key."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Problem:
    """One thing wrong with a scene, located in the file the user wrote (line/column 1-based)."""

    file: str
    line: int
    column: int
    message: str
    entity: str | None = None
    key: str | None = None

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}:{self.column}: "
        who = f"entity '{self.entity}': " if self.entity else ""
        what = f"{self.key}: " if self.key else ""
        return f"{where}{who}{what}{self.message}"


class SceneError(Exception):
    """A scene could not be loaded; ``problems`` lists every problem found, in file order."""

    def __init__(self, problems: list[Problem]):
        self.problems = sorted(problems, key=lambda p: (p.file, p.line, p.column))
        super().__init__("\n".join(str(p) for p in self.problems))


class Problems:
    """Collects problems during loading so that validation reports all of them at once."""

    def __init__(self, file: str, earlier=()):
        self.file = file
        self.items: list[Problem] = []
        self.earlier: list[Problem] = list(earlier)  #: found by an earlier pass: consulted, not raised

    def add(self, node, message: str, *, entity: str | None = None, key: str | None = None) -> None:
        """Record a problem at a YAML node (or mark); ``node`` may be None for whole-file issues."""
        mark = getattr(node, "start_mark", node)
        line = mark.line + 1 if mark is not None else 1
        column = mark.column + 1 if mark is not None else 1
        self.items.append(Problem(self.file, line, column, message, entity, key))

    def __bool__(self) -> bool:
        return bool(self.items)

    def raise_if_any(self) -> None:
        if self.items:
            raise SceneError(self.items)


class PluginError(Exception):
    """A plugin could not be imported or built; the message names it."""
