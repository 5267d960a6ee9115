"""Rendering through a headless EGL context: every shipped scene, the bounce ball's height,
particles where the simulation puts them, bone colouring, skin buffers, lights, the render
command's outputs."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ecs_anim import App, SceneError, math3d
from ecs_anim import gfx
from ecs_anim.offscreen import HeadlessRenderer, frame_times, render_command
from ecs_anim.systems.render import view_state

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "scenes").glob("*.yaml"))
SIZE = (160, 120)

pytestmark = pytest.mark.gl


@pytest.fixture(scope="module")
def ctx():
    try:
        context = gfx.create_headless_context()
    except gfx.HeadlessError as exc:
        pytest.skip(str(exc))
    yield context
    context.release()


def headless(ctx, path, view="solid", size=SIZE, samples=0):
    app = App().load(path)
    return app, HeadlessRenderer(app, size, samples=samples, view=view, ctx=ctx)


def background_mask(pixels: np.ndarray) -> np.ndarray:
    bg = np.round(255 * np.array(gfx.CLEAR_COLOR)).astype(int)  # a clear writes its value as is
    return np.all(np.abs(pixels.astype(int) - bg) <= 2, axis=-1)


def srgb(c):
    """The sRGB transfer curve, written out here independently of the shader."""
    c = np.clip(np.asarray(c, float), 0, 1)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def pixel_of(point, eye, target, fov, size):
    """Where a world point lands (column, row from the top), by the textbook pipeline."""
    w, h = size
    view = math3d.look_at(eye, target)
    proj = math3d.perspective(fov, w / h, 0.1, 100.0)
    clip = proj @ view @ np.append(point, 1.0)
    x, y = clip[0] / clip[3], clip[1] / clip[3]
    return (x + 1) / 2 * w, (1 - y) / 2 * h


@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_every_scene_renders_at_t1_to_png(ctx, path, tmp_path):
    app, r = headless(ctx, path)
    out = tmp_path / f"{path.stem}.png"
    gfx.save_png(r.frame(1.0), out)
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape == (SIZE[1], SIZE[0], 3)
    view_state(app).grid = False  # what the scene itself puts on screen
    drawn = ~background_mask(r.frame())
    assert drawn.mean() < 0.98, f"{path.name}: the background is not where expected"
    assert drawn.sum() >= 40, f"{path.name}: almost nothing drawn at t = 1 ({drawn.sum()} pixels)"
    r.release()


def _ball_rows(pixels):
    # the ball's material is (0.9, 0.3, 0.1): the only strongly red-over-green pixels
    p = pixels.astype(int)
    mask = (p[..., 0] > 120) & (p[..., 0] - p[..., 1] > 60)
    assert mask.sum() > 20, "ball not found in the image"
    return np.nonzero(mask)[0]


def test_bounce_ball_is_higher_in_the_image_at_t1_than_at_t0(ctx):
    path = ROOT / "scenes" / "bounce.yaml"
    if not path.exists():
        pytest.skip("scenes/bounce.yaml not shipped")
    app, r = headless(ctx, path)
    row0 = _ball_rows(r.frame(0.0)).mean()
    row1 = _ball_rows(r.frame(1.0)).mean()
    # at t = 1 the ball is at the top of its first hop (y = 2.4 m), at t = 0 on the ground
    assert row1 < row0 - 10, f"ball centre row {row1:.1f} at t=1 should be well above {row0:.1f} at t=0"
    r.release()


PARTICLE_SCENE = """
seed: 3
camera: {eye: [1, 2, 6], target: [0, 0.5, 0], fov: 40}
entities:
  - name: spark
    transform: {translation: [0.5, 0.8, -0.5]}
    emitter: {count: 1, position: [0, 0, 0], speed: [1, 1], color: [0.2, 0.9, 0.4],
              color_variation: [0, 0, 0], age: [100, 100], mass: 1}
    particle_style: {shape: points, size: 0.25}
"""


def test_a_particle_appears_where_the_simulation_puts_it(ctx, write_scene):
    from ecs_anim.components.particles import Particles

    app, r = headless(ctx, write_scene(PARTICLE_SCENE))
    pixels = r.frame(0.5)
    position = app.component("spark", Particles).position[0].astype(float)
    assert np.linalg.norm(position - [0.5, 0.8, -0.5]) == pytest.approx(0.5, abs=1e-4)  # 1 m/s for 0.5 s
    col, row = pixel_of(position, [1, 2, 6], [0, 0.5, 0], 40, SIZE)
    expected = np.round(255 * srgb([0.2, 0.9, 0.4]))
    got = pixels[int(row), int(col)].astype(float)
    assert np.abs(got - expected).max() <= 3, f"pixel ({col:.1f}, {row:.1f}) is {got}, expected the particle's {expected}"
    # and that colour appears nowhere far from there
    rows, cols = np.nonzero(np.all(np.abs(pixels.astype(float) - expected) <= 3, axis=-1))
    assert np.hypot(rows - row, cols - col).max() < 8


def test_streaks_run_back_along_the_velocity(ctx, write_scene):
    from ecs_anim.components.particles import Particles

    scene = PARTICLE_SCENE.replace("{shape: points, size: 0.25}", "{shape: streaks, streak: 0.6}")
    app, r = headless(ctx, write_scene(scene))
    pixels = r.frame(0.5)
    pool = app.component("spark", Particles)
    p, v = pool.position[0].astype(float), pool.velocity[0].astype(float)
    expected = np.round(255 * srgb([0.2, 0.9, 0.4]))
    mid = pixel_of(p - 0.3 * v, [1, 2, 6], [0, 0.5, 0], 40, SIZE)
    beyond = pixel_of(p + 0.3 * v, [1, 2, 6], [0, 0.5, 0], 40, SIZE)
    near = lambda c, r_: np.abs(pixels[int(r_) - 1:int(r_) + 2, int(c) - 1:int(c) + 2].astype(float) - expected).max(-1).min()
    assert near(*mid) <= 3, "no streak colour halfway back along the velocity"
    assert near(*beyond) > 3, "streak colour ahead of the particle"


def test_bones_view_colours_the_skin_by_bone_weights(ctx):
    path = ROOT / "scenes" / "skin_box.yaml"
    if not path.exists():
        pytest.skip("scenes/skin_box.yaml not shipped")
    _, solid = headless(ctx, path, "solid")
    _, bones = headless(ctx, path, "bones")
    a, b = solid.frame(1.0).astype(int), bones.frame(1.0).astype(int)
    changed = np.abs(a - b).max(-1) > 30
    assert changed.sum() > 200, f"bones view and solid view differ in only {changed.sum()} pixels"
    # the two bones get different colours, so the weighted skin shows more than one hue
    hues = {tuple(px // 32) for px in b[changed]}
    assert len(hues) > 3


def test_skin_buffers_are_rewritten_not_recreated(ctx):
    path = ROOT / "scenes" / "skin_box.yaml"
    if not path.exists():
        pytest.skip("scenes/skin_box.yaml not shipped")
    from ecs_anim.components.skin import Skin
    from ecs_anim.systems.render import RenderSystem

    app, r = headless(ctx, path)
    r.frame(0.5)
    system = app.get_system(RenderSystem)
    entity = app.entity("body")
    entry = system.renderer._cache[("skin", entity)]
    glo = entry.positions.buffer.glo
    r.frame(1.0)
    assert system.renderer._cache[("skin", entity)] is entry and entry.positions.buffer.glo == glo
    uploaded = np.frombuffer(entry.positions.buffer.read(), dtype=np.float32).reshape(-1, 3)
    np.testing.assert_array_equal(uploaded, app.component("body", Skin).positions)


LIT_SCENE = """
camera: {eye: [0, 0, 5], target: [0, 0, 0], fov: 40}
%s
entities:
  - name: box
    mesh: {primitive: box, size: [2, 2, 2]}
    material: {color: [0.8, 0.8, 0.8], shininess: 0}
"""


def test_a_red_light_makes_the_lit_side_red(ctx, write_scene):
    _, plain = headless(ctx, write_scene(LIT_SCENE % "", "plain.yaml"))
    _, red = headless(ctx, write_scene(LIT_SCENE % "lights: [{direction: [0, 0, -1], color: [1, 0, 0], intensity: 2}]", "red.yaml"))
    center = (SIZE[1] // 2 - 15, SIZE[0] // 2)  # on the front face, above the edge-on grid
    a, b = plain.frame(0).astype(int)[center], red.frame(0).astype(int)[center]
    assert a[0] == pytest.approx(a[1], abs=2), "a white headlight on a grey box is grey"
    assert b[0] - b[1] > 40, f"red light facing the box should redden it: {a} -> {b}"


def test_bad_lights_are_located_errors(write_scene):
    path = write_scene(LIT_SCENE % "lights: [{direction: [0, -1, 0], position: [0, 3, 0]}]")
    with pytest.raises(SceneError) as info:
        App().load(path)
    text = str(info.value)
    assert ":2:10: lights[0]:" in text and "exactly one of direction or position" in text


def test_frame_times_cover_start_to_end_at_fps():
    np.testing.assert_allclose(frame_times(0, 1, 10), np.arange(11) / 10)
    np.testing.assert_allclose(frame_times(0.5, 0.7, 10), [0.5, 0.6, 0.7])
    assert len(frame_times(0, 4, 30)) == 121


def _args(**kw):
    base = dict(time=None, start=0.0, end=None, fps=30.0, size="64x48", view="solid")
    base.update(kw)
    return argparse.Namespace(**base)


def test_render_command_writes_numbered_pngs_and_video(tmp_path, write_scene):
    try:
        gfx.create_headless_context().release()
    except gfx.HeadlessError as exc:
        pytest.skip(str(exc))
    scene = write_scene(PARTICLE_SCENE)
    pattern = tmp_path / "frames_%03d.png"
    assert render_command(_args(scene=scene, output=str(pattern), end=0.2, fps=10)) == 0
    assert sorted(p.name for p in tmp_path.glob("frames_*.png")) == ["frames_000.png", "frames_001.png", "frames_002.png"]
    video = tmp_path / "clip.mp4"
    assert render_command(_args(scene=scene, output=str(video), end=0.5, fps=10, size="65x49")) == 0
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(video))
    meta = next(reader)
    frames = sum(1 for _ in reader)
    assert frames == 6 and tuple(meta["size"]) == (66, 50)
    assert render_command(_args(scene=scene, output=str(tmp_path / "x.mp4"))) == 2  # one frame must be PNG


def test_view_modes_draw_differently(ctx):
    path = ROOT / "scenes" / "skin_box.yaml"
    if not path.exists():
        pytest.skip("scenes/skin_box.yaml not shipped")
    images = {}
    for view in ("solid", "wireframe", "points"):
        app, r = headless(ctx, path, view)
        view_state(app).grid = False
        images[view] = ~background_mask(r.frame(1.0))
    # the solid skin covers its silhouette; its wireframe covers less, its vertex points less still
    assert images["solid"].sum() > images["wireframe"].sum() > images["points"].sum() > 20
    assert not (images["wireframe"] & ~images["solid"]).sum() > 0.1 * images["wireframe"].sum(), \
        "the wireframe should lie inside the solid silhouette"


def test_particles_as_spheres_are_lit_discs_at_the_particle(ctx, write_scene):
    from ecs_anim.components.particles import Particles

    scene = PARTICLE_SCENE.replace("{shape: points, size: 0.25}", "{shape: spheres, size: 0.3}")
    app, r = headless(ctx, write_scene(scene))
    pixels = r.frame(0.5).astype(int)
    position = app.component("spark", Particles).position[0].astype(float)
    col, row = pixel_of(position, [1, 2, 6], [0, 0.5, 0], 40, SIZE)
    center = pixels[int(row), int(col)]
    assert center[1] > center[0] + 40 and center[1] > center[2] + 20, f"green sphere expected at the particle, got {center}"
    window = lambda img: img[int(row) - 1:int(row) + 2, int(col) - 1:int(col) + 2].reshape(-1, 3)
    assert len({tuple(px) for px in window(pixels)}) > 3, "a lit sphere is shaded, not one flat colour"
    view_state(app).particle_geometry = False  # the P key: points instead
    flat = window(r.frame().astype(int))
    assert len({tuple(px) for px in flat}) == 1, "an unlit point disc is one colour"


def test_a_scene_without_camera_is_framed(ctx, write_scene):
    scene = """
    entities:
      - name: far_box
        transform: {translation: [30, 5, -20]}
        mesh: {primitive: box, size: [4, 4, 4]}
    """
    app, r = headless(ctx, write_scene(scene))
    view_state(app).grid = False
    p = r.frame(0).astype(int)
    # the box is grey-lit (r = g = b) and must be on screen, away from the borders
    box = (np.abs(p[..., 0] - p[..., 1]) < 3) & (p[..., 0] > 60)
    rows, cols = np.nonzero(box)
    assert len(rows) > 100, "the box is not on screen"
    assert rows.min() > 0 and cols.min() > 0 and rows.max() < SIZE[1] - 1 and cols.max() < SIZE[0] - 1
