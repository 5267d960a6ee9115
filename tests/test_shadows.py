"""Shadows without acne (docs/rendering.md, "Shadows"): a sphere does not shadow its own lit
side, yet it still casts its shadow onto the floor, with a soft (filtered) edge."""

from __future__ import annotations

import numpy as np
import pytest

from ecs_anim import App
from ecs_anim.systems.render import gfx
from ecs_anim.systems.render.headless import HeadlessRenderer
from ecs_anim.systems.render.view import ViewState

pytestmark = pytest.mark.gl

SIZE = (640, 360)

SUN_SCENE = """
camera: {eye: [0, 2, 7], target: [0, 1, 0], fov: 45}
lights:
  - {direction: [-1, -2, -1], color: [1, 1, 1], intensity: 0.6}
entities:
  - name: ground
    mesh: {primitive: plane, size: [8, 8]}
    material: {color: [0.4, 0.4, 0.4], shininess: 0}
  - name: ball
    transform: {translation: [0, 1.2, 0]}
    mesh: {primitive: sphere, radius: 0.6}
    material: {color: [0.9, 0.3, 0.1]}
"""


def _pair(ctx, path, time):
    """(with shadows, without), each (h, w, 3) int, 0 samples so no edge is blended, no grid
    (its lines are not lit, so they are never shadowed)."""
    frames = []
    for shadows in (True, False):
        app = App().load(path)
        renderer = HeadlessRenderer(app, SIZE, samples=0, ctx=ctx, shadows=shadows)
        app.init_resource(ViewState).grid = False
        frames.append(renderer.frame(time).astype(int))
        renderer.release()
    return frames


def _ball(plain):
    """The orange ball's pixels: red well above blue (floor, grid and background are grey)."""
    return plain[..., 0] - plain[..., 2] > 60


@pytest.mark.parametrize("scene, time", [("scenes/bounce.yaml", 1.0), ("scenes/bounce.yaml", 3.0), ("sun", 0.0)])
def test_a_sphere_does_not_shadow_its_own_lit_side(ctx, write_scene, scene, time):
    """Acne: at most 1 % of the ball's pixels are darker by more than 8 grey levels with
    shadows than without (7.7 to 12 % before the slope-scaled bias and normal offset). The
    bounce scene's key light is the headlight (its shadows fall from above the eye), the sun
    scene's a sun at an angle."""
    from tests.conftest import ROOT

    path = write_scene(SUN_SCENE) if scene == "sun" else ROOT / scene
    lit, plain = _pair(ctx, path, time)
    ball = _ball(plain)
    assert ball.sum() > 1000, "the ball is in the frame"
    darkened = ((plain - lit).max(axis=2) > 8) & ball
    share = darkened.sum() / ball.sum()
    assert share <= 0.01, f"{100 * share:.1f} % of the ball is darkened by its own shadow"


def _shadow_centre(camera, lights, centre):
    """Where the ray from ``centre`` away from the shadow light meets the floor y = 0."""
    towards = gfx.shadow_direction(camera, lights)
    return np.asarray(centre, float) - towards * (centre[1] / towards[1])


@pytest.mark.parametrize("scene, time, centre", [("scenes/bounce.yaml", 1.0, [-1, 2.9, 0]),
                                                 ("scenes/bounce.yaml", 3.0, [2, 1.9, 0]),
                                                 ("sun", 0.0, [0, 1.2, 0])])
def test_the_ball_still_casts_its_shadow_on_the_floor(ctx, write_scene, scene, time, centre):
    """The floor where the ball's shadow falls (worked out along the shadow light from the
    ball's centre, the key's value at that time) is darker with shadows by 20 grey levels,
    while open floor a metre and a half away is lit the same either way."""
    from tests.conftest import ROOT

    path = write_scene(SUN_SCENE) if scene == "sun" else ROOT / scene
    app = App().load(path)
    camera = gfx.Camera.from_setting(app.settings["camera"])
    lights = app.settings.get("lights") or []
    view_proj = camera.projection(SIZE[0] / SIZE[1]) @ camera.view()
    lit, plain = _pair(ctx, path, time)
    under = _shadow_centre(camera, lights, centre)
    col, row = (int(round(v)) for v in gfx.project(view_proj, under, SIZE))
    shade, bright = lit[row, col].mean(), plain[row, col].mean()
    assert shade < bright - 20, f"the floor under the ball is in its shadow: {shade:.0f} vs {bright:.0f}"
    col, row = (int(round(v)) for v in gfx.project(view_proj, under + [1.5, 0, 0.5], SIZE))
    np.testing.assert_array_equal(lit[row, col], plain[row, col], err_msg="open floor is not shadowed")


def test_the_shadow_edge_is_soft(ctx, write_scene):
    """Percentage-closer filtering: across the edge of the ball's shadow on the floor the grey
    goes from shadow to lit through in-between values over several pixels, not in one step
    (a hard-edged map lookup gives only the two levels)."""
    path = write_scene(SUN_SCENE)
    lit, plain = _pair(ctx, path, 0.0)
    app = App().load(path)
    camera = gfx.Camera.from_setting(app.settings["camera"])
    view_proj = camera.projection(SIZE[0] / SIZE[1]) @ camera.view()
    under = _shadow_centre(camera, app.settings["lights"], [0, 1.2, 0])
    col, row = (int(round(v)) for v in gfx.project(view_proj, under, SIZE))
    drop = (plain[row] - lit[row]).mean(axis=1)  # grey levels the shadow takes, along the row
    floor = _ball(plain)[row] == 0
    deep = drop[col]
    between = floor & (drop > 0.1 * deep) & (drop < 0.9 * deep)
    assert deep > 20, "the row crosses the shadow"
    assert between.sum() >= 4, f"only {between.sum()} pixels between shadow and light along the row"
