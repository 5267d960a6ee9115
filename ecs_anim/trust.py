"""Which folders' plugin modules may run: a scene is a file people download (docs/plugins.md).

A scene's ``plugins: [heat:HeatPlugin]`` may name a module that sits beside it (``heat.py`` or
a ``heat/`` package in the scene's folder). Importing it runs its code, so, as Blender does with
Auto Run Python Scripts, it is imported only when the user trusts that folder: ``--trust`` on
the command line, or the folder (or one above it) in ``trusted_folders`` of the user config
file (``$XDG_CONFIG_HOME/ecs-anim/config.yaml``, default ``~/.config/ecs-anim/config.yaml``).
Otherwise loading stops with a message naming the module and how to trust it, having executed
nothing. Installed plugins (entry points, ``pip install``, anything importable from outside the
scene's folder) load as before.
"""

from __future__ import annotations

import contextlib as _contextlib
import importlib.util as _util
import os as _os
import sys as _sys
from pathlib import Path as _Path

_flagged: set[_Path] = set()  # folders trusted by --trust in this process


def trust_folder(folder) -> None:
    """Trust ``folder`` for this process (what ``--trust`` does for the scene's folder)."""
    _flagged.add(_Path(folder).resolve())


def forget_flags() -> None:
    """Undo every trust_folder (each CLI command starts untrusted)."""
    _flagged.clear()


def config_path() -> _Path:
    """The user config file that lists trusted folders."""
    base = _os.environ.get("XDG_CONFIG_HOME") or _Path.home() / ".config"
    return _Path(base) / "ecs-anim" / "config.yaml"


def trusted_folders() -> list[_Path]:
    """``trusted_folders`` of the user config (relative entries are relative to the file);
    raises ValueError with file:line:column when the file is not such a list."""
    path = config_path()
    if not path.is_file():
        return []
    import yaml

    try:
        node = yaml.compose(path.read_text(encoding="utf-8"), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else str(path)
        raise ValueError(f"{where}: cannot read the ecs-anim config: {getattr(exc, 'problem', None) or exc}") from None
    if node is None:
        return []
    entries = dict((k.value, v) for k, v in node.value) if isinstance(node, yaml.MappingNode) else None
    folders = entries.get("trusted_folders") if entries is not None else None
    if folders is None:
        return []
    if not isinstance(folders, yaml.SequenceNode) or not all(isinstance(f, yaml.ScalarNode) for f in folders.value):
        mark = (folders or node).start_mark
        raise ValueError(f"{path}:{mark.line + 1}:{mark.column + 1}: trusted_folders must be a list of folder paths")
    return [(path.parent / _os.path.expanduser(f.value)).resolve() for f in folders.value]


def is_trusted(folder) -> bool:
    """Whether plugin modules in ``folder`` may be imported."""
    folder = _Path(folder).resolve()
    return any(folder == t or t in folder.parents for t in (*_flagged, *trusted_folders()))


def local_module(plugin: str, folder) -> _Path | None:
    """The file or package in ``folder`` that ``plugin`` ("module:Class") would import, when
    nothing installed provides that module; None otherwise. Runs no code: only the top-level
    name is looked up (finding a dotted name would import its parents)."""
    top = plugin.partition(":")[0].split(".")[0]
    if not top.isidentifier():
        return None
    folder = _Path(folder).resolve()
    for candidate in (folder / f"{top}.py", folder / top / "__init__.py"):
        if candidate.is_file():
            break
    else:
        return None
    try:
        spec = _util.find_spec(top)
    except (ImportError, ValueError):
        spec = None
    origin = _Path(spec.origin).resolve() if spec is not None and spec.origin else None
    if origin is not None and folder not in origin.parents:
        return None  # installed elsewhere: that one is imported, as it always was
    return candidate


@_contextlib.contextmanager
def importable(folder):
    """``folder`` first on sys.path while a trusted scene's plugin modules are imported."""
    entry = str(_Path(folder).resolve())
    _sys.path.insert(0, entry)
    try:
        yield
    finally:
        with _contextlib.suppress(ValueError):
            _sys.path.remove(entry)


def untrusted_message(plugin: str, module: _Path, folder) -> str:
    """Why ``plugin`` was not imported, and the two ways to trust its folder."""
    folder = _Path(folder).resolve()
    return (f"plugin {plugin!r} is {module.relative_to(folder)} in the scene's folder, and code beside a scene runs "
            f"only when you trust its folder (a scene may come from anyone); nothing was imported. To trust it, run "
            f"again with --trust, or add {str(folder)!r} to trusted_folders in {config_path()}")
