"""Writing output files so that nothing is lost: a temporary name, moved into place when complete.

A render, a video or a state file is written under a hidden temporary name in the folder of
its target and renamed onto the target only once complete (``os.replace``, atomic on one file
system). So an interrupted or failed write leaves the target as it was and no partial file,
and a target that is a hard link to another file (the scene itself) gets a new inode instead
of overwriting the file it shares one with.
"""

from __future__ import annotations

import contextlib as _contextlib
import os as _os
import shutil as _shutil
import tempfile as _tempfile
from pathlib import Path as _Path


@_contextlib.contextmanager
def replaced(target):
    """Yield a temporary path beside ``target`` (same suffix, so writers that pick a format by
    extension still do); on success it replaces ``target``, on any exception (Ctrl-C included)
    it is removed and the exception goes on."""
    target = _Path(target)
    fd, temp = _tempfile.mkstemp(prefix=f".{target.stem[:40]}.", suffix=f".part{target.suffix}", dir=target.parent or ".")
    _os.close(fd)
    temp = _Path(temp)
    _os.chmod(temp, 0o666 & ~_umask())  # mkstemp's 0600 would make every render private
    try:
        yield temp
        _os.replace(temp, target)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise


@_contextlib.contextmanager
def replaced_sequence(pattern: str):
    """Like ``replaced`` for a numbered sequence (``frames_%04d.png``): yields a pattern in a
    temporary folder beside the frames; when complete every frame is moved into place, and on
    any exception the folder is removed with what it holds."""
    parent = _Path(pattern).parent
    folder = _Path(_tempfile.mkdtemp(prefix=".frames.", suffix=".part", dir=parent if str(parent) else "."))
    try:
        yield str(folder / _Path(pattern).name)
        for frame in sorted(folder.iterdir()):
            _os.replace(frame, (parent / frame.name))
    finally:
        _shutil.rmtree(folder, ignore_errors=True)


def write_text(target, text: str) -> None:
    """``Path(target).write_text(text)`` through ``replaced``."""
    with replaced(target) as temp:
        temp.write_text(text, encoding="utf-8")


def _umask() -> int:
    mask = _os.umask(0o022)
    _os.umask(mask)
    return mask
