"""Checks on the files a scene names (scenes, meshes, BVH), before anything reads them.

A path may be a folder, a device that never ends (``/dev/zero``), a FIFO that blocks until a
writer comes, or a symlink loop; reading any of them would hang, exhaust memory or raise an
error no user can act on. Every reader asks ``file_problem`` first. Writers of one file go
through ``write_atomically``.
"""

from __future__ import annotations

import errno as _errno
import os as _os
import stat as _stat
import tempfile as _tempfile
from pathlib import Path as _Path


def file_problem(path, kind: str) -> str | None:
    """Why ``path`` cannot be read as a ``kind`` file ("scene", "mesh", "BVH"), or None when it
    is a regular file. Never opens the file (opening a FIFO would block)."""
    path = _Path(path)
    try:
        mode = path.stat().st_mode  # follows symlinks; a loop raises ELOOP
    except FileNotFoundError:  # the name as written, and where it was looked for (relative to the scene)
        return f"{kind} file not found: {path.name} (looked for {path.absolute()})"
    except OSError as exc:
        reason = "it is a symlink loop" if exc.errno == _errno.ELOOP else (exc.strerror or str(exc))
        return f"cannot read {kind} file {path}: {reason}"
    if _stat.S_ISDIR(mode):
        return f"{path} is a folder; expected a {kind} file"
    if not _stat.S_ISREG(mode):
        what = "a FIFO (named pipe)" if _stat.S_ISFIFO(mode) else "a device" if _stat.S_ISCHR(mode) or _stat.S_ISBLK(mode) else "not a regular file"
        return f"{path} is {what}, not a regular file; expected a {kind} file"
    return None


def write_atomically(path, write) -> None:
    """Call ``write(temporary_path)`` on a temporary file beside ``path`` (same suffix), then
    rename it over ``path``: an interrupted write leaves no half file."""
    path = _Path(path)
    fd, temporary = _tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    _os.close(fd)
    try:
        write(temporary)
        _os.replace(temporary, path)
    except BaseException:
        _Path(temporary).unlink(missing_ok=True)
        raise


def read_once(ctx, path, kind: str, read, *key):
    """``read()`` of the ``kind`` file at ``path`` (a BVH, a glTF) once per scene load: restarts
    reuse it through the build context's cache (``ctx.cached``; ``key``: what else the result
    depends on). A missing or unreadable file is a ValueError a person can act on."""
    try:
        path.stat()
    except FileNotFoundError:
        raise ValueError(f"{kind} file not found: {path.name} (looked for {path})") from None
    except OSError:  # a symlink loop, a folder without permission
        raise ValueError(file_problem(path, kind)) from None
    return ctx.cached((kind, str(path), *key), read)


def output_problem(name: str, scene: str, label: str) -> str | None:
    """Why the file ``name`` cannot be written (a name the OS refuses, a folder, a device, a
    missing or unwritable folder, or the ``scene`` file itself under any name, a hard link
    included: it must never be overwritten), checked before anything is loaded; None when it
    can. ``label`` names it in the message ("the output", "--state-file")."""
    if "\0" in name:
        return f"{label} {name!r} contains a NUL byte, which no file name may hold"
    path = _Path(name)
    too_long = next((part for part in path.parts if len(_os.fsencode(part)) > _NAME_MAX), None)
    if too_long is not None:
        return (f"{label}: the name {too_long[:40]!r}... is {len(_os.fsencode(too_long))} bytes long; "
                f"file names may have at most {_NAME_MAX}")
    if path.is_dir():
        return f"{label} {name!r} is a folder; give a file name"
    if not path.parent.is_dir():
        return f"the folder of {label} {name!r} does not exist ({path.parent}); create it first"
    if path.exists() and not path.is_file():
        return f"{label} {name!r} exists and is not a regular file (a device or a FIFO); give a file name"
    if path.exists() and _Path(scene).exists() and _os.path.samefile(path, scene):
        return f"{label} {name!r} is the scene file itself (the same file on disk); it would be overwritten"
    try:  # root passes every permission check: only a real file tells (/proc, a read-only mount)
        _tempfile.TemporaryFile(dir=path.parent).close()
    except OSError as exc:
        return f"cannot write {label} {name!r}: the folder {str(path.parent)!r} is not writable ({exc.strerror or exc})"
    return None


_NAME_MAX = 255
