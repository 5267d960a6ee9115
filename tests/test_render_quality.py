"""What makes a frame read well, through a headless EGL context: multisampled edges, the
overlay in headless frames."""

from __future__ import annotations

import numpy as np
import pytest

from ecs_anim import App, gfx
from ecs_anim.offscreen import HeadlessRenderer
from ecs_anim.systems.render import view_state

pytestmark = pytest.mark.gl

SIZE = (160, 120)

BOX = """
camera: {eye: [0, 0, 6], target: [0, 0, 0], fov: 40}
entities:
  - name: box
    mesh: {primitive: box, size: [2, 2, 2]}
    transform: {rotation: [0, 0, 17]}
    material: {color: [0.9, 0.9, 0.9], shininess: 0}
"""


@pytest.fixture(scope="module")
def ctx():
    try:
        context = gfx.create_headless_context()
    except gfx.HeadlessError as exc:
        pytest.skip(str(exc))
    yield context
    context.release()


def _frame(ctx, path, samples, size=SIZE, **options):
    app = App().load(path)
    renderer = HeadlessRenderer(app, size, samples=samples, ctx=ctx, **options)
    view_state(app).grid = False
    pixels = renderer.frame()
    renderer.release()
    return pixels


def _edge_values(pixels) -> np.ndarray:
    """Grey levels of the pixels that are neither background nor the box's front face: on a
    tilted box facing the camera, only anti-aliasing makes such values along its edges."""
    grey = pixels.astype(int).mean(axis=2)
    background = np.round(255 * np.mean(gfx.CLEAR_COLOR))
    face = np.median(grey[50:70, 70:90])  # the middle of the face
    between = (np.abs(grey - background) > 3) & (np.abs(grey - face) > 3)
    return grey[between]


def test_four_samples_blend_the_edges_and_zero_does_not(ctx, write_scene):
    path = write_scene(BOX)
    aliased, smooth = _frame(ctx, path, 0), _frame(ctx, path, 4)
    assert len(_edge_values(aliased)) == 0, "without MSAA an edge pixel is either face or background"
    assert len(_edge_values(smooth)) > 40, "with 4 samples the tilted edges have blended pixels"
    background = np.round(255 * np.mean(gfx.CLEAR_COLOR))
    values = _edge_values(smooth)
    face = np.median(smooth.astype(int).mean(axis=2)[50:70, 70:90])
    assert np.all((values > min(background, face)) & (values < max(background, face))), \
        "blended pixels lie between the face and the background"


def test_overlay_goes_into_headless_frames_only_when_asked(ctx, write_scene):
    path = write_scene(BOX)
    size = (480, 320)
    plain, overlaid = _frame(ctx, path, 0, size), _frame(ctx, path, 0, size, overlay=True)
    panel = np.abs(overlaid[8:60, 8:200].astype(int) - plain[8:60, 8:200]).max(axis=2)
    assert (panel > 60).mean() > 0.03, "the status panel's text is in the frame"
    bar = overlaid[-20:-10, 20:460].astype(int)
    assert np.abs(bar - plain[-20:-10, 20:460]).max() > 10, "the timeline bar is along the bottom"
    middle = (slice(140, 220), slice(200, 280))
    np.testing.assert_array_equal(overlaid[middle], plain[middle], err_msg="the overlay leaves the scene alone")
