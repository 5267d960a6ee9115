"""The engine's shape (docs/architecture.md): no import cycles inside ecs_anim/, every module
importable on its own, the engine needing no plugin (no import of ecs_anim.systems or
ecs_anim.components), and only app.py reaching esper."""

from __future__ import annotations

import ast
import subprocess
import sys

from conftest import ROOT

ENGINE = sorted((ROOT / "ecs_anim").glob("*.py"))

def _imports(path):
    """(line, dotted module) of every import in the file, at any depth (lazy ones count: a
    cycle through a function-level import is still two modules that need each other)."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            yield from ((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative to ecs_anim
                base = "ecs_anim" + (f".{node.module}" if node.module else "")
                if node.module:
                    yield node.lineno, base
                else:
                    yield from ((node.lineno, f"ecs_anim.{alias.name}") for alias in node.names)
            elif node.module:
                yield node.lineno, node.module


def _graph() -> dict[str, set[str]]:
    names = {p.stem for p in ENGINE} - {"__init__"}
    graph = {}
    for path in ENGINE:
        if path.stem == "__init__":
            continue
        deps = set()
        for _, module in _imports(path):
            parts = module.split(".")
            if parts[0] == "ecs_anim" and len(parts) > 1 and parts[1] in names and parts[1] != path.stem:
                deps.add(parts[1])
        graph[path.stem] = deps
    return graph


def _cycle(graph):
    """One import cycle as a list of modules, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node):
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        state[node] = 2
        path.pop()
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_cycle_finder_finds_a_planted_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycles_inside_ecs_anim():
    cycle = _cycle(_graph())
    assert cycle is None, "ecs_anim modules import each other in a cycle: " + " -> ".join(cycle)


def test_every_engine_module_imports_first_in_a_fresh_interpreter():
    modules = [f"ecs_anim.{p.stem}" for p in ENGINE if p.stem != "__init__"]
    script = (
        "import importlib, sys\n"
        f"for name in {modules!r}:\n"
        "    for loaded in [m for m in sys.modules if m == 'ecs_anim' or m.startswith('ecs_anim.')]:\n"
        "        del sys.modules[loaded]\n"
        "    try:\n"
        "        importlib.import_module(name)\n"
        "    except Exception as exc:\n"
        "        print(f'{name}: {type(exc).__name__}: {exc}')\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert result.returncode == 0 and not result.stdout, result.stdout + result.stderr


def test_the_engine_imports_no_plugin():
    found = []
    for path in ENGINE:  # builtins.py names the built-in plugins by dotted path only, like an entry point
        for line, module in _imports(path):
            if module.startswith(("ecs_anim.systems", "ecs_anim.components")):
                found.append(f"ecs_anim/{path.name}:{line}: imports {module}")
    assert not found, "the engine must not import plugins:\n" + "\n".join(found)


def test_only_the_app_reaches_esper():
    found = [f"ecs_anim/{path.name}:{line}" for path in ENGINE if path.name != "app.py"
             for line, module in _imports(path) if module.split(".")[0] == "esper"]
    for folder in ("systems", "components"):
        found += [f"{path.relative_to(ROOT)}:{line}" for path in sorted((ROOT / folder).rglob("*.py"))
                  for line, module in _imports(path) if module.split(".")[0] == "esper"]
    assert not found, "only ecs_anim/app.py may use esper (the rest goes through the App): " + ", ".join(found)


def test_nothing_cites_a_design_document_the_reader_does_not_have():
    word = "DES" + "IGN"  # spelled apart so this file does not cite it either
    tracked = subprocess.run(["git", "ls-files"], capture_output=True, text=True, cwd=ROOT).stdout.split()
    found = [f"{name}:{i}" for name in tracked if name.endswith((".py", ".md", ".yaml", ".toml"))
             for i, line in enumerate((ROOT / name).read_text(encoding="utf-8", errors="replace").splitlines(), 1)
             if word in line]
    assert not found, f"cite docs/ instead of {word}: " + ", ".join(found)
