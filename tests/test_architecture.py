"""The house's shape (docs/architecture.md): no import cycle anywhere in ecs_anim/, components/
or systems/ (function-level imports count), every engine module importable on its own, the
engine importing only esper, numpy, pyyaml and the standard library (no plugin, no heavy
library, at any depth), validate and --help loading no heavy library, and only app.py reaching
esper."""

from __future__ import annotations

import ast
import subprocess
import sys

from conftest import ROOT, SCENES

ENGINE = sorted((ROOT / "ecs_anim").glob("*.py"))
PACKAGES = {"ecs_anim": ROOT / "ecs_anim", "ecs_anim.components": ROOT / "components",
            "ecs_anim.systems": ROOT / "systems"}
"""Each installed package and the folder it is in (pyproject.toml's package-dir)."""

ENGINE_LIBRARIES = {"esper", "numpy", "yaml"}
"""What the engine may import besides the standard library and itself."""

HEAVY = ("moderngl", "moderngl_window", "imgui_bundle", "pygltflib", "trimesh", "pxr", "zarr", "dask",
         "matplotlib", "PIL", "imageio_ffmpeg")
"""Libraries of one feature each (GL, windows, formats, caches, plots, images, video): the engine
never imports them, and commands that do not need them (validate, --help) never load them."""

KNOWN_CYCLES: set[frozenset] = set()
"""Cycles tolerated for now: none (the particle rules' rewrite removed the last)."""


def _module_files() -> dict[str, object]:
    """Dotted module name -> file, for every module of the three packages."""
    found = {}
    for package, folder in PACKAGES.items():
        for path in sorted(folder.rglob("*.py")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([package, *parts])] = path
    return found


MODULES = _module_files()


def _imports(name: str, path):
    """(line, dotted module) of every import in the file, at any depth (lazy ones count: a cycle
    through a function-level import is still two modules that need each other). ``from P import
    m`` names the module P.m when there is one, else P."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            yield from ((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module
            submodules = [f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in MODULES]
            yield from ((node.lineno, module) for module in submodules)
            if len(submodules) < len(node.names):
                yield node.lineno, base


def _graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports (a package's ``__init__`` only when named)."""
    graph = {}
    for name, path in MODULES.items():
        deps = set()
        for _, module in _imports(name, path):
            parts = module.split(".")
            while parts and ".".join(parts) not in MODULES:
                parts.pop()
            if parts and ".".join(parts) != name:
                deps.add(".".join(parts))
        graph[name] = deps
    return graph


def _cycles(graph) -> list[list[str]]:
    """Every import cycle, one per strongly connected group of modules (Tarjan), as a path."""
    index, low, stack, on_stack, groups = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return groups


def test_the_cycle_finder_finds_a_planted_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []
    assert sorted(map(tuple, _cycles({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c", "a"}}))) == [("a", "b"), ("c", "d")]


def test_the_import_reader_sees_function_level_and_relative_imports():
    graph = _graph()
    assert "ecs_anim.scene" in graph["ecs_anim.app"], "app.py imports scene inside a method"
    assert "ecs_anim.registries" in graph["ecs_anim.app"], "from . import registries names the module"
    assert "ecs_anim.components.bezier" in graph["ecs_anim.components.orientation"]
    assert len(MODULES) > 100 and "ecs_anim.systems.render.plugin" in MODULES


def test_no_import_cycle_anywhere():
    found = [cycle for cycle in _cycles(_graph()) if frozenset(cycle) not in KNOWN_CYCLES]
    assert not found, "modules that import each other (a cycle): " + "; ".join(" <-> ".join(c) for c in found)
    gone = [sorted(c) for c in KNOWN_CYCLES if sorted(c) not in _cycles(_graph())]
    assert not gone, f"a known cycle is gone: remove it from KNOWN_CYCLES: {gone}"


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


def test_the_engine_imports_only_esper_numpy_pyyaml_and_itself():
    """At any depth: a function-level ``import moderngl`` in the engine is still the engine
    needing GL. builtins.py names the built-in plugins by dotted path only, like an entry point."""
    engine = {name for name in MODULES if name.count(".") == 1 and not name.startswith(("ecs_anim.systems",
                                                                                          "ecs_anim.components"))}
    found = []
    for path in ENGINE:
        name = "ecs_anim" if path.stem == "__init__" else f"ecs_anim.{path.stem}"
        for line, module in _imports(name, path):
            top = module.split(".")[0]
            if module.startswith(("ecs_anim.systems", "ecs_anim.components")):
                found.append(f"ecs_anim/{path.name}:{line}: imports the plugin module {module}")
            elif top == "ecs_anim":
                if module != "ecs_anim" and module not in engine:
                    found.append(f"ecs_anim/{path.name}:{line}: imports {module}, not an engine module")
            elif top not in ENGINE_LIBRARIES and top not in sys.stdlib_module_names:
                found.append(f"ecs_anim/{path.name}:{line}: imports {module}")
    assert not found, "the engine imports only esper, numpy, pyyaml and the standard library:\n" + "\n".join(found)


def test_the_architecture_checks_would_catch_a_heavy_import(tmp_path):
    path = tmp_path / "bad.py"
    path.write_text("def f():\n    from PIL import Image\n    import ecs_anim.systems.render.gfx\n", encoding="utf-8")
    assert [m for _, m in _imports("ecs_anim.bad", path)] == ["PIL", "ecs_anim.systems.render.gfx"]


def test_validate_and_help_load_no_heavy_library():
    """``import ecs_anim, ecs_anim.cli``, ``ecs-anim --help`` and ``validate`` of every shipped
    scene, in one fresh interpreter: none of HEAVY is imported (validate of a particle scene
    may compile its kernels with numba, which is no feature's own)."""
    script = (
        "import contextlib, io, sys\n"
        "import ecs_anim, ecs_anim.cli\n"
        f"heavy = {HEAVY!r}\n"
        "def loaded(when):\n"
        "    found = sorted(m for m in sys.modules if m.split('.')[0] in heavy)\n"
        "    if found: print(when, 'loaded', found[:5])\n"
        "loaded('import ecs_anim, ecs_anim.cli')\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        "        ecs_anim.cli.main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
        "loaded('ecs-anim --help')\n"
        f"for scene in {[str(s) for s in SCENES]!r}:\n"
        "    with contextlib.redirect_stdout(io.StringIO()):\n"
        "        status = ecs_anim.cli.main(['validate', scene])\n"
        "    if status: print('validate', scene, 'exit', status)\n"
        "    loaded('validate ' + scene)\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0 and not result.stdout, result.stdout + result.stderr


def test_only_the_app_reaches_esper():
    found = [f"{path.relative_to(ROOT)}:{line}" for name, path in MODULES.items() if name != "ecs_anim.app"
             for line, module in _imports(name, path) if module.split(".")[0] == "esper"]
    assert not found, "only ecs_anim/app.py may use esper (the rest goes through the App): " + ", ".join(found)


def test_nothing_cites_a_design_document_the_reader_does_not_have():
    word = "DES" + "IGN"  # spelled apart so this file does not cite it either
    tracked = subprocess.run(["git", "ls-files"], capture_output=True, text=True, cwd=ROOT).stdout.split()
    found = [f"{name}:{i}" for name in tracked if name.endswith((".py", ".md", ".yaml", ".toml"))
             for i, line in enumerate((ROOT / name).read_text(encoding="utf-8", errors="replace").splitlines(), 1)
             if word in line]
    assert not found, f"cite docs/ instead of {word}: " + ", ".join(found)
