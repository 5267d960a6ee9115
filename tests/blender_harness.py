"""Blender as a test client: run a bpy script in Blender's own Python and get its result back.

Blender (``bpy`` 5.0 from PyPI) needs Python 3.11 and numpy < 2, so it lives in a virtual
environment of its own: ``.venv-blender`` at the repository root (``.ci/run`` makes it:
``python3.11 -m venv .venv-blender && .venv-blender/bin/pip install "bpy==5.0.*"``), or the
Python named by the ECS_ANIM_BLENDER_PYTHON environment variable. Tests that need it call
``require_blender()``, which skips them with the reason where that Python or bpy is missing.

    from blender_harness import run_bpy
    result = run_bpy(SCRIPTS / "my_script.py", {"path": "x.glb"})   # the script's JSON

A script gets its arguments as a JSON file whose path follows ``--`` on its command line
(``json.load(open(sys.argv[sys.argv.index("--") + 1]))``), and writes its result where the
arguments' ``out`` says: JSON (``.json``) or numpy arrays (``.npz``, with a ``meta`` JSON text).
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = Path(__file__).resolve().parent / "blender_scripts"
ENV = "ECS_ANIM_BLENDER_PYTHON"


def blender_python() -> Path:
    """The Python that has bpy: $ECS_ANIM_BLENDER_PYTHON, else .venv-blender's."""
    return Path(os.environ.get(ENV) or ROOT / ".venv-blender" / "bin" / "python")


@functools.lru_cache(maxsize=None)
def missing() -> str | None:
    """Why Blender cannot run here (None: it can)."""
    python = blender_python()
    if not python.exists():
        return (f"Blender's Python not found at {python} (make it with .ci/run, or: python3.11 -m venv .venv-blender "
                f"&& .venv-blender/bin/pip install 'bpy==5.0.*'; or set {ENV})")
    try:
        done = subprocess.run([str(python), "-c", "import bpy; print(bpy.app.version_string)"], capture_output=True,
                              text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{python} cannot run bpy: {exc}"
    if done.returncode != 0:
        return f"{python} cannot import bpy: {done.stderr.strip().splitlines()[-1:] or done.returncode}"
    return None


def require_blender() -> None:
    """Skip the calling test, with the reason, where bpy cannot run."""
    why = missing()
    if why:
        pytest.skip(why)


def run_bpy(script, args: dict, *, suffix: str = ".json", timeout: float = 600):
    """Run ``script`` (a path, or the text of one) in Blender's Python with ``args``; returns its
    result: the JSON it wrote, or for ``suffix=".npz"`` a dict of its arrays with ``meta`` parsed."""
    require_blender()
    with tempfile.TemporaryDirectory(prefix="ecs-blender-") as folder:
        folder = Path(folder)
        if not isinstance(script, Path):
            (folder / "script.py").write_text(script)
            script = folder / "script.py"
        out = folder / f"result{suffix}"
        (folder / "args.json").write_text(json.dumps({**args, "out": str(out)}))
        done = subprocess.run([str(blender_python()), str(script), "--", str(folder / "args.json")],
                              capture_output=True, text=True, timeout=timeout, cwd=folder)
        if done.returncode != 0 or not out.exists():
            raise AssertionError(f"the bpy script {script.name} failed ({done.returncode}):\n{done.stdout[-3000:]}\n"
                                 f"{done.stderr[-3000:]}")
        if suffix == ".npz":
            with np.load(out) as data:
                result = {key: data[key] for key in data.files}
            result["meta"] = json.loads(str(result["meta"]))
            return result
        return json.loads(out.read_text())


def read_with_blender(files: list[dict]) -> list[dict]:
    """Import each ``{"path", "fps", "frames"}`` with Blender's own importer (glTF, USD, BVH, by the
    suffix) into an empty scene at that fps, and evaluate it at those frames. Per file: ``meta``
    (objects: type, parent, path, data name; bones per armature) and ``matrix`` (object -> (F, 4, 4)
    world matrices), ``head`` ((armature, bone) -> (F, 3)), ``verts`` (mesh object -> (F, V, 3)),
    all in Blender's world space (z up; ``Y_UP`` turns ours into it)."""
    data = run_bpy(SCRIPTS / "read_scene.py", {"files": [{**f, "path": str(f["path"])} for f in files]}, suffix=".npz")
    out = [{"meta": meta, "matrix": {}, "head": {}, "verts": {}} for meta in data["meta"]]
    for key, value in data.items():
        if key == "meta":
            continue
        i, kind, rest = key.split("/", 2)
        if kind == "head":
            arm, bone = rest.split("/", 1) if rest.count("/") else (rest, "")
            # bone names may hold '/': the armature's name is the one the meta lists
            for name in out[int(i)]["meta"]["bones"]:
                if rest.startswith(name + "/"):
                    arm, bone = name, rest[len(name) + 1:]
            out[int(i)][kind][(arm, bone)] = value
        else:
            out[int(i)][kind][rest] = value
    return out


Y_UP = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
"""Our y-up world to Blender's z-up one (x, y, z) -> (x, -z, y): what both importers apply."""
