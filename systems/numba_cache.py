"""Where numba caches the compiled kernels, when neither of its own places is writable.

numba caches a ``cache=True`` function in the ``__pycache__`` beside its source, else in the
user's cache folder (``~/.cache/numba``); when neither is writable (a shared install run by
another user with a read-only home) it refuses to compile at all ("cannot cache function
'_bounce': no locator available"). Then the kernels are cached in a folder of the system's
temporary directory for this user, with a note on stderr, so every command still runs.

It lives in systems/, the one place the kernels of every feature (and the spline kernel in
components/) share, not in the engine: the engine imports no numba (docs/architecture.md).
"""

from __future__ import annotations

import hashlib as _hashlib
import os as _os
import sys as _sys
import tempfile as _tempfile
from pathlib import Path as _Path

def _kernel_sources() -> list[_Path]:
    """One module file of each package whose modules compile with numba (components, systems):
    this module sits in systems/ (ecs_anim/systems when installed), beside components/."""
    here = _Path(__file__).resolve().parent
    return [folder / "__init__.py" for folder in (here.parent / "components", here) if (folder / "__init__.py").is_file()]


def _numba_can_cache(source: _Path) -> bool:
    """Whether one of numba's own locators (the ``__pycache__`` beside ``source``, the user's
    cache folder) would take a function of that file: numba's own test, run on a probe."""
    from numba.core import caching

    def probe():  # pragma: no cover - never called: its code object locates the probe
        pass

    return any(cls.from_function(probe, str(source)) is not None
               for cls in (caching.InTreeCacheLocator, caching.UserWideCacheLocator))


def ensure_cache_dir() -> str | None:
    """Point numba at a temporary cache folder when it has no writable place of its own;
    returns that folder (None when numba's own places work or NUMBA_CACHE_DIR is set)."""
    if _os.environ.get("NUMBA_CACHE_DIR"):
        return None
    sources = _kernel_sources()
    if all(_numba_can_cache(source) for source in sources):
        return None
    user = _os.getuid() if hasattr(_os, "getuid") else "user"
    folder = _Path(_tempfile.gettempdir()) / f"ecs-anim-numba-{user}"
    _os.environ["NUMBA_CACHE_DIR"] = str(folder)
    from numba.core import config

    config.CACHE_DIR = str(folder)  # numba read NUMBA_CACHE_DIR when it was imported
    print(f"note: numba cannot cache compiled kernels beside {sources[0].parent} or in the user's cache folder "
          f"(not writable); caching them in {folder}", file=_sys.stderr)
    return str(folder)


def cached(*modules, **flags):
    """``numba.njit(cache=True, **flags)`` for a kernel that also compiles in code or constants
    of other files (``modules``): numba keys a cached kernel on its own file only, so after one
    of those files changed (a ``git pull`` in an editable install) it would go on running the
    code it compiled before. The kernel's cache name gets a hash of those files' sources, so
    a change there compiles it afresh. Call after ``ensure_cache_dir()``."""
    import numba

    digest = _hashlib.sha256(b"".join(_Path(m.__file__).read_bytes() for m in modules)).hexdigest()[:12]

    def wrap(function):
        function.__qualname__ = f"{function.__qualname__}_{digest}"  # the cache file's name
        return numba.njit(cache=True, **flags)(function)

    return wrap
