"""Visual regression: every shipped scene's frame at t = 1 (320 x 180, as `ecs-anim render
--time 1 --size 320x180` draws it) against its reference in tests/references/, under a
perceptual tolerance, so an unintended change to a picture fails.

The tolerance (docs/rendering.md, "Visual regression test"): both images are blurred by a
Gaussian of 2 pixels (so a sub-pixel shift of an edge, a different rasterizer's anti-aliasing or
a particle's speckle do not count, shapes and shading do), and at most 0.1 % of the pixels (57)
may differ by more than 10 grey levels in some channel. Measured on the shipped scenes: the same
scene drawn at t = 1.02 instead of 1 changes 0.3 to 47 % of the pixels, shadows switched off
0.1 to 0.9 % where a shadow shows; drawing it again changes none.

After an intended change: ``python tools/update_references.py`` (or with scene names), look at
the new PNGs, commit them.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from PIL import Image

from conftest import ROOT, SCENES

sys.path.insert(0, str(ROOT / "tools"))
import update_references  # noqa: E402 - tools/ is no package

pytestmark = pytest.mark.gl

BLUR_PIXELS = 2.0
"""Standard deviation of the Gaussian both images are blurred by before they are compared."""
LEVELS = 10
"""Grey levels (of 255) a blurred pixel may differ by in each channel before it counts as changed."""
CHANGED_SHARE = 0.001
"""Share of the pixels that may change (0.1 %: 57 of 320 x 180)."""
REGENERATE = "python tools/update_references.py"


def changed_pixels(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(h, w) bool: where the blurred images differ by more than LEVELS in some channel."""
    from scipy import ndimage

    blur = lambda image: ndimage.gaussian_filter(image.astype(float), (BLUR_PIXELS, BLUR_PIXELS, 0))  # noqa: E731
    return (np.abs(blur(a) - blur(b)) > LEVELS).any(axis=2)


def test_every_shipped_scene_has_a_reference():
    missing = [p.stem for p in SCENES if not (update_references.REFERENCES / f"{p.stem}.png").exists()]
    stale = [p.stem for p in update_references.REFERENCES.glob("*.png") if not (ROOT / "scenes" / p.name).with_suffix(".yaml").exists()]
    assert not missing, f"no reference for {missing}: run {REGENERATE} {' '.join(missing)}"
    assert not stale, f"references of scenes that are gone: {stale} (delete them)"


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_a_scene_looks_as_its_reference(ctx, path, tmp_path):
    reference_path = update_references.REFERENCES / f"{path.stem}.png"
    if not reference_path.exists():
        pytest.fail(f"no reference for {path.stem}: run {REGENERATE} {path.stem}")
    reference = np.asarray(Image.open(reference_path).convert("RGB"))
    pixels = update_references.render(path, ctx)
    assert pixels.shape == reference.shape, f"{path.stem}: {pixels.shape} against the reference's {reference.shape}"
    changed = changed_pixels(pixels, reference)
    if changed.mean() > CHANGED_SHARE:
        Image.fromarray(pixels).save(tmp_path / f"{path.stem}.png")
        Image.fromarray((changed * 255).astype(np.uint8)).save(tmp_path / f"{path.stem}_changed.png")
        pytest.fail(f"{path.stem} at t = 1 differs from tests/references/{path.stem}.png in {changed.sum()} pixels "
                    f"({changed.mean():.2%}, at most {CHANGED_SHARE:.1%} may change); the frame and the changed "
                    f"pixels are in {tmp_path}. If the change is intended, run {REGENERATE} {path.stem}")


def test_the_tolerance_catches_a_small_change_and_passes_the_same_frame(ctx):
    """The metric itself: the bounce frame drawn again passes; the ball 2 cm further along its
    path (t = 1.02, about 1 pixel) or without its shadow on the floor fails."""
    from ecs_anim import App
    from ecs_anim.systems.render.headless import HeadlessRenderer

    path = ROOT / "scenes" / "bounce.yaml"
    base = update_references.render(path, ctx)
    assert not changed_pixels(base, update_references.render(path, ctx)).any()
    for options, time in (({}, 1.02), ({"shadows": False}, 1.0)):
        renderer = HeadlessRenderer(App().load(path), update_references.SIZE, samples=update_references.SAMPLES,
                                    ctx=ctx, **options)
        other = renderer.frame(time)
        renderer.release()
        assert changed_pixels(base, other).mean() > CHANGED_SHARE, f"{options or time} went unnoticed"
