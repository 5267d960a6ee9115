"""What makes a frame read well, through a headless EGL context: multisampled edges, impostor
spheres, visible points, the overlay in headless frames."""

from __future__ import annotations

import numpy as np
import pytest

from ecs_anim import App

from ecs_anim.systems.render import gfx
from ecs_anim.systems.render.offscreen import HeadlessRenderer
from ecs_anim.systems.render.view import ViewState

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


def _frame(ctx, path, samples, size=SIZE, **options):
    app = App().load(path)
    renderer = HeadlessRenderer(app, size, samples=samples, ctx=ctx, **options)
    app.init_resource(ViewState).grid = False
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


def _blobs(mask):
    """Sizes (pixels) of the 4-connected blobs of a boolean image, largest first."""
    from scipy import ndimage

    labels, count = ndimage.label(mask)
    return sorted(np.bincount(labels.ravel())[1:], reverse=True) if count else []


@pytest.mark.parametrize("distance", [4, 12])
def test_points_view_of_a_mesh_draws_points_of_a_fixed_pixel_size(ctx, write_scene, distance):
    path = write_scene(f"""
        camera: {{eye: [0, 0, {distance}], target: [0, 0, 0], fov: 40}}
        entities:
          - name: tri
            mesh: {{vertices: [[-1, -1, 0], [1, -1, 0], [0, 1, 0]], faces: [[0, 1, 2]]}}
    """)
    app = App().load(path)
    renderer = HeadlessRenderer(app, SIZE, samples=0, ctx=ctx, view="points")
    app.init_resource(ViewState).grid = False
    lit = ~np.all(np.abs(renderer.frame().astype(int) - np.round(255 * np.array(gfx.CLEAR_COLOR))) <= 2, axis=-1)
    renderer.release()
    sizes = _blobs(lit)
    assert len(sizes) == 3, f"three vertices, three points: {sizes}"
    side = gfx.MESH_POINT_PIXELS
    assert all(0.6 * side**2 <= s <= side**2 for s in sizes), f"points of about {side} px across at any distance: {sizes}"


SPHERE = """
camera: {eye: [0, 0, 5], target: [0, 0, 0], fov: 30}
entities:
  - name: dots
    emitter: {count: 1, position: [0, 0, 0], speed: [0, 0], age: [100, 100], mass: 1, color: [0.2, 0.9, 0.3]}
    particle_style: {shape: spheres, size: 1.0}
  - name: wall
    mesh: {primitive: box, size: [3, 3, 0.02]}
    transform: {translation: [0.5, 0, 0.2]}
"""


def test_impostor_spheres_are_round_lit_and_meet_a_surface_where_a_sphere_would(ctx, write_scene):
    from ecs_anim import math3d

    size = (200, 200)
    app = App().load(write_scene(SPHERE))
    renderer = HeadlessRenderer(app, size, samples=0, ctx=ctx)
    app.init_resource(ViewState).grid = False
    pixels = renderer.frame().astype(int)
    renderer.release()
    green = (pixels[..., 1] > pixels[..., 0] + 30) & (pixels[..., 1] > pixels[..., 2] + 30)
    # a wall through z = 0.2 in front of the sphere's centre: the sphere (radius 0.5) pokes
    # through it inside the circle x^2 + y^2 <= 0.5^2 - 0.2^2 on the wall's side (x > -1)
    proj = math3d.perspective(30, 1.0, 0.1, 100.0) @ math3d.look_at([0, 0, 5], [0, 0, 0])
    rows, cols = np.mgrid[0:200, 0:200]
    ndc_x, ndc_y = (cols + 0.5) / 100 - 1, 1 - (rows + 0.5) / 100
    # the pixel's ray meets the wall plane z = 0.2 + 0.01 at x, y (by similar triangles from the eye)
    scale = (5 - 0.21) / proj[1, 1]
    x, y = ndc_x * scale, ndc_y * scale
    poke = x**2 + y**2 < 0.5**2 - 0.21**2
    inside = poke[2:-2, 2:-2]
    # > 0.9, not 1: the impostor ignores the perspective skew of a sphere off the view axis
    assert green[2:-2, 2:-2][inside].mean() > 0.9, "the sphere shows through the wall where it pokes out"
    ring = (x**2 + y**2 > (0.5**2 - 0.21**2) * 1.3) & (np.abs(x) < 1.4) & (np.abs(y) < 1.4)
    assert green[ring].mean() < 0.02, "elsewhere the wall hides the sphere: its depth is a sphere's, not a flat quad's"
    grey = pixels[green].mean(axis=1)
    assert grey.max() - grey.min() > 40, "shaded like a lit sphere, not one flat colour"


TINY = """
camera: {eye: [0, 0, 20], target: [0, 0, 0], fov: 30}
entities:
  - name: dot
    emitter: {count: 1, position: [0, 0, 0], speed: [0, 0], age: [100, 100], mass: 1, color: [0.2, 0.9, 0.3]}
    particle_style: {shape: spheres, size: %s}
"""


def test_a_sphere_of_a_few_pixels_has_the_colour_a_large_one_has_facing_the_eye(ctx, write_scene):
    """Sprites of at most 3 pixels are lit once, at the sphere's point facing the eye, by a
    second program; larger ones per pixel. On the view axis both see that point with the
    same normal and light, so the tiny sphere's one pixel is the big sphere's middle pixel."""
    size = (201, 201)  # the axis through the middle of pixel (100, 100)
    frames = {}
    for diameter in (0.1, 1.0):  # 1.9 and 19 pixels across at 20 m
        app = App().load(write_scene(TINY % diameter))
        renderer = HeadlessRenderer(app, size, samples=0, ctx=ctx)
        app.init_resource(ViewState).grid = False
        frames[diameter] = renderer.frame().astype(int)
        renderer.release()
    background = np.round(255 * np.array(gfx.CLEAR_COLOR))
    covered = {d: int((np.abs(f - background).max(axis=2) > 2).sum()) for d, f in frames.items()}
    assert 1 <= covered[0.1] <= 4, f"a 1.9-pixel sprite covers a pixel or so: {covered[0.1]}"
    assert abs(covered[1.0] - np.pi * 9.35**2) < 40, f"a 19-pixel sphere covers its disc: {covered[1.0]}"
    tiny, big = frames[0.1][100, 100], frames[1.0][100, 100]
    assert tiny[1] > tiny[0] + 60, f"the tiny sphere is drawn in its lit colour: {tiny}"
    assert np.abs(tiny - big).max() <= 2, f"tiny {tiny} vs the big one's middle {big}"


SHADOW = """
camera: {eye: [0, 6, 6], target: [0, 0, 0], fov: 45}
lights: [{direction: [0, -1, 0]}]
entities:
  - name: floor
    mesh: {primitive: box, size: [8, 0.02, 8]}
    transform: {translation: [0, -0.01, 0]}
    material: {color: [0.5, 0.5, 0.5]}
  - name: cube
    mesh: {primitive: box, size: [1, 1, 1]}
    transform: {translation: [1.5, 2, 0]}
"""


def test_a_sun_casts_the_shadow_of_a_cube_straight_down_onto_the_floor(ctx, write_scene):
    path = write_scene(SHADOW)
    size = (240, 180)
    lit, plain = (_frame(ctx, path, 0, size, shadows=on).astype(int) for on in (True, False))
    app = App().load(path)
    view_proj = gfx.Camera.from_setting(app.settings["camera"]).projection(size[0] / size[1]) @ \
        gfx.Camera.from_setting(app.settings["camera"]).view()
    below = [int(round(v)) for v in gfx.project(view_proj, [1.5, 0.0, 0.3], size)]  # under the cube, seen past it
    away = [int(round(v)) for v in gfx.project(view_proj, [-1.5, 0.0, 1.0], size)]
    darker = plain[below[1], below[0]].sum() - lit[below[1], below[0]].sum()
    assert darker > 60, f"the floor under the cube is in its shadow: {lit[below[1], below[0]]} vs {plain[below[1], below[0]]}"
    np.testing.assert_array_equal(lit[away[1], away[0]], plain[away[1], away[0]],
                                  err_msg="open floor is lit the same with or without shadows")
    assert np.abs(lit - plain).max(axis=2).astype(bool).mean() < 0.15, "only the shadow changes"


def test_without_shadows_and_samples_the_frame_is_as_lit_as_before(ctx, write_scene):
    """--no-shadows --samples 0: the lit shader with the shadow term switched off gives what
    Blinn-Phong alone gives: a flat face facing a sun straight on has the colour worked out
    by hand (sRGB of ambient + headlight + sun)."""
    path = write_scene("""
        camera: {eye: [0, 0, 5], target: [0, 0, 0], fov: 40}
        lights: [{direction: [0, 0, -1]}]
        entities:
          - name: wall
            mesh: {primitive: box, size: [4, 4, 0.1]}
            material: {color: [0.4, 0.4, 0.4], shininess: 0}
    """)
    pixels = _frame(ctx, path, 0, shadows=False).astype(int)
    head = np.array([0.0, 0.6, 1.0])
    head /= np.linalg.norm(head)  # the headlight leans 0.6 up from the view direction
    linear = 0.4 * (gfx.AMBIENT + 0.45 * head[2] + 1.0)
    expected = 255 * (1.055 * min(linear, 1.0) ** (1 / 2.4) - 0.055)
    assert np.abs(pixels[60, 80] - expected).max() <= 1.0, f"{pixels[60, 80]} vs {expected:.1f}"


@pytest.mark.parametrize("samples", [0, 4])
@pytest.mark.parametrize("scene", ["tests/data/before_viewer/robot_arm.yaml", "tests/data/before_viewer/skin_box.yaml",
                                   "tests/data/before_viewer/mocap.yaml"])
def test_without_shadows_a_scene_renders_as_it_did_before_the_viewer_work(ctx, scene, samples):
    """``--no-shadows`` with ``--samples 0`` (or 4) reproduces the frames of the renderer before
    the overlay, impostors and shadows were added (pixel for pixel here; within a few edge
    pixels on another Mesa). The references in
    tests/data/before_viewer were rendered by commit a3b87aa (the last before that work) at
    t = 1, 320x180, from these scene files (robot_arm, skin_box and mocap with its walk.bvh as
    they were then: the shipped ones were since rewritten with keys and stood on the ground,
    and the walk grounded); samples 4 was that
    renderer's default. Scenes with particles are left out: their random draws changed since."""
    from pathlib import Path

    from PIL import Image

    root = Path(__file__).resolve().parents[1]
    reference = np.asarray(Image.open(root / "tests/data/before_viewer" / f"{Path(scene).stem}_samples{samples}.png").convert("RGB"))
    app = App().load(root / scene)
    renderer = HeadlessRenderer(app, (320, 180), samples=samples, ctx=ctx, shadows=False)
    pixels = renderer.frame(1.0)
    renderer.release()
    # pixel for pixel on the machine that made the references; another Mesa (llvmpipe) may
    # round a few edge pixels or a colour level the other way
    difference = np.abs(pixels.astype(int) - reference).max(axis=2)
    assert (difference > 2).mean() <= 0.001 and difference.mean() <= 0.2, (
        f"{(difference > 2).sum()} pixels differ by more than 2 levels from the renderer before the viewer work")
