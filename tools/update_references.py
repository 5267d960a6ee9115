"""Render the visual regression test's references: every shipped scene at t = 1, 320 x 180.

    python tools/update_references.py            # all of scenes/*.yaml -> tests/references/NAME.png
    python tools/update_references.py bounce rain  # only these

Run it after an intended change to the pictures (a scene, a shader, the particle rules), look at
the new PNGs, and commit them with the change: tests/test_visual_regression.py compares each
scene's frame with its reference under a perceptual tolerance (docs/rendering.md, "Visual
regression test"). Each file is written whole or not at all (a temporary file, then renamed).
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
REFERENCES = ROOT / "tests" / "references"
SIZE = (320, 180)
"""Pixels (w, h): small, so the whole gallery renders in seconds and the PNGs stay small."""
TIME = 1.0
"""Seconds: the time every shipped scene must read at a glance."""
SAMPLES = 4
"""Multisampling, as `ecs-anim render` draws by default (shadows on, solid view, grid)."""


def render(path, ctx) -> np.ndarray:
    """The frame (h, w, 3) uint8 of the scene file at TIME, drawn as `ecs-anim render --time 1
    --size 320x180` draws it, through a headless context ``ctx``."""
    from ecs_anim import App
    from ecs_anim.systems.render.headless import HeadlessRenderer

    renderer = HeadlessRenderer(App().load(path), SIZE, samples=SAMPLES, ctx=ctx)
    try:
        return renderer.frame(TIME)
    finally:
        renderer.release()


def main(argv: list[str]) -> int:
    from ecs_anim.systems.render import gfx

    names = argv[1:]
    scenes = sorted((ROOT / "scenes").glob("*.yaml"))
    unknown = [n for n in names if not (ROOT / "scenes" / f"{n}.yaml").exists()]
    if unknown:
        print(f"update_references: no scene {', '.join(unknown)} under scenes/", file=sys.stderr)
        return 2
    if names:
        scenes = [ROOT / "scenes" / f"{n}.yaml" for n in names]
    REFERENCES.mkdir(parents=True, exist_ok=True)
    ctx = gfx.create_headless_context()
    from PIL import Image

    for path in scenes:
        pixels = render(path, ctx)
        out = REFERENCES / f"{path.stem}.png"
        handle, temporary = tempfile.mkstemp(suffix=".png", dir=REFERENCES)
        os.close(handle)
        try:
            Image.fromarray(pixels, "RGB").save(temporary, optimize=True)
            os.chmod(temporary, 0o644)  # mkstemp makes it private; a reference is an ordinary file
            os.replace(temporary, out)
        finally:
            if os.path.exists(temporary):
                os.unlink(temporary)
        print(f"wrote {out.relative_to(ROOT)}")
    ctx.release()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
