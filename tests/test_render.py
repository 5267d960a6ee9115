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
from ecs_anim.systems.render import gfx
from ecs_anim.systems.render.offscreen import HeadlessRenderer, frame_times, render_command
from ecs_anim.systems.render.view import ViewState

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "scenes").glob("*.yaml"))
SIZE = (160, 120)

pytestmark = pytest.mark.gl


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
    app.init_resource(ViewState).grid = False  # what the scene itself puts on screen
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
    from ecs_anim.systems.render.plugin import RenderSystem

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
        app.init_resource(ViewState).grid = False
        images[view] = ~background_mask(r.frame(1.0))
    # the solid skin covers its silhouette, its wireframe less; the points view draws its vertices
    assert images["solid"].sum() > images["wireframe"].sum() and images["points"].sum() > 20
    assert (images["points"] != images["wireframe"]).sum() > 20, "points and wireframe must differ"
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
    app.init_resource(ViewState).particle_geometry = False  # the P key: points instead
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
    app.init_resource(ViewState).grid = False
    p = r.frame(0).astype(int)
    # the box is grey-lit (r = g = b) and must be on screen, away from the borders
    box = (np.abs(p[..., 0] - p[..., 1]) < 3) & (p[..., 0] > 60)
    rows, cols = np.nonzero(box)
    assert len(rows) > 100, "the box is not on screen"
    assert rows.min() > 0 and cols.min() > 0 and rows.max() < SIZE[1] - 1 and cols.max() < SIZE[0] - 1


# ---- particles drawn as the emitter's geometry: ---------------------------------------------
GEOMETRY_SIZE = (320, 240)
EYE, TARGET, FOV = np.array([1.0, 2, 6]), np.array([0.0, 0.5, 0]), 40
GREEN = np.array([0.2, 0.9, 0.4])


def _greenish(pixels):
    """Pixels of the green particle, lit or in shadow (the background and grid are grey)."""
    p = pixels.astype(int)
    return (p[..., 1] > p[..., 0] + 25) & (p[..., 1] > p[..., 2] + 10)


def _hull_area(points):
    """Area of the convex hull of 2-D points (monotone chain, then the shoelace formula)."""
    pts = sorted(map(tuple, points))
    cross = lambda o, a, b: (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    hull = []
    for seq in (pts, pts[::-1]):
        part = []
        for p in seq:
            while len(part) >= 2 and cross(part[-2], part[-1], p) <= 0:
                part.pop()
            part.append(p)
        hull += part[:-1]
    x, y = np.array(hull).T
    return 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))


def _ray_box_colour(col, row, center, half):
    """Blinn-Phong colour (sRGB, 0..255) of the axis-aligned box seen through pixel (col, row),
    by casting the pixel's ray at the box: ambient 0.18, the headlight (0.85, from the eye's
    direction tilted up by 0.6, see docs/rendering.md), specular 0.3 x (n.h)^16."""
    w, h = GEOMETRY_SIZE
    inv = np.linalg.inv(math3d.perspective(FOV, w / h, 0.1, 100.0) @ math3d.look_at(EYE, TARGET))
    ndc = np.array([(col + 0.5) / w * 2 - 1, 1 - (row + 0.5) / h * 2, 0.5, 1.0])
    far = inv @ ndc
    d = far[:3] / far[3] - EYE
    d /= np.linalg.norm(d)
    t1, t2 = (center - half - EYE) / d, (center + half - EYE) / d
    t_near = np.minimum(t1, t2)
    axis = int(np.argmax(t_near))
    hit = EYE + t_near[axis] * d
    normal = np.zeros(3)
    normal[axis] = -np.sign(d[axis])
    light = (EYE - TARGET) / np.linalg.norm(EYE - TARGET) + [0, 0.6, 0]
    light /= np.linalg.norm(light)
    to_eye = (EYE - hit) / np.linalg.norm(EYE - hit)
    diffuse = max(normal @ light, 0.0)
    half_vector = (light + to_eye) / np.linalg.norm(light + to_eye)
    specular = 0.3 * max(normal @ half_vector, 0.0) ** 16 if diffuse > 0 else 0.0
    linear = 0.18 * GREEN + 0.85 * (GREEN * diffuse + specular)
    return np.round(255 * srgb(linear))


# the particle scene with the style and a geometry: as placeholders
GEOMETRY_SCENE = PARTICLE_SCENE.replace("    particle_style: {shape: points, size: 0.25}\n",
                                        "    geometry: %s\n    particle_style: %s\n")


@pytest.mark.parametrize("geometry, style, side", [
    ("{primitive: box, size: [0.6, 0.6, 0.6]}", "{shape: geometry}", 0.6),               # authored size
    ("{primitive: box, size: [0.2, 0.2, 0.2]}", "{shape: geometry, size: 0.9}", 0.9),    # scaled to size
])
def test_particles_drawn_as_the_emitters_geometry(ctx, write_scene, geometry, style, side):
    from ecs_anim.components.particles import Particles

    app, r = headless(ctx, write_scene(GEOMETRY_SCENE % (geometry, style)), size=GEOMETRY_SIZE)
    app.init_resource(ViewState).grid = False
    pixels = r.frame(0.5)
    position = app.component("spark", Particles).position[0].astype(float)
    col, row = pixel_of(position, EYE, TARGET, FOV, GEOMETRY_SIZE)
    # the lit box colour where the particle projects (and a pixel off-centre, on the same box)
    for c, r_ in ((int(col), int(row)), (int(col) + 3, int(row) - 2)):
        expected = _ray_box_colour(c, r_, position, side / 2)
        got = pixels[r_, c].astype(float)
        assert np.abs(got - expected).max() <= 4, f"pixel ({c}, {r_}) is {got}, the lit box there is {expected}"
    # covering the box's projected silhouette: the hull of its 8 projected corners
    corners = position + side / 2 * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    area = _hull_area([pixel_of(c, EYE, TARGET, FOV, GEOMETRY_SIZE) for c in corners])
    drawn = _greenish(pixels)
    assert drawn.sum() == pytest.approx(area, rel=0.12), f"{drawn.sum()} box pixels, projected area {area:.0f}"
    rows, cols = np.nonzero(drawn)
    assert abs(rows.mean() - row) < 3 and abs(cols.mean() - col) < 3, "the box is not centred on the particle"


def test_p_toggles_points_and_the_emitters_geometry(ctx, write_scene):
    from ecs_anim.components.particles import Particles
    from ecs_anim.systems.render.plugin import RenderSystem
    from ecs_anim.systems.render.viewer import Controls

    scene = GEOMETRY_SCENE % ("{primitive: box, size: [0.6, 0.6, 0.6]}", "{shape: points, size: 0.12}")
    app, r = headless(ctx, write_scene(scene), size=GEOMETRY_SIZE)
    app.init_resource(ViewState).grid = False
    controls = Controls(app, out=lambda text: None)
    points = _greenish(r.frame(0.5)).sum()
    controls.press("p")
    box = _greenish(r.frame()).sum()
    renderer = app.get_system(RenderSystem).renderer
    mesh_buffers = renderer._cache[("instanced-mesh", ("geometry", app.entity("spark")))]
    instances = renderer._cache[("geometry", app.entity("spark"))]
    glo = mesh_buffers.positions.glo
    r.frame(0.6)  # the next frame rewrites the instances, keeps the mesh
    assert renderer._cache[("instanced-mesh", ("geometry", app.entity("spark")))] is mesh_buffers
    assert mesh_buffers.positions.glo == glo and renderer._cache[("geometry", app.entity("spark"))] is instances
    uploaded = np.frombuffer(instances.positions.buffer.read(size=12), dtype=np.float32).reshape(1, 3)
    np.testing.assert_array_equal(uploaded, app.component("spark", Particles).position)
    controls.press("p")
    back = _greenish(r.frame()).sum()
    # size: 0.12 is the disc's diameter and, given, the box's longest side: a 0.12 m box
    # covers more than the 0.12 m disc inscribed in its silhouette, and is shaded
    assert 0 < points < box < 4 * points and back == pytest.approx(points, abs=3)
    scene = GEOMETRY_SCENE % ("{primitive: box, size: [0.6, 0.6, 0.6]}", "{shape: points}")
    app, r = headless(ctx, write_scene(scene, "authored.yaml"), size=GEOMETRY_SIZE)
    app.init_resource(ViewState).grid = False
    small = _greenish(r.frame(0.5)).sum()
    Controls(app, out=lambda text: None).press("p")
    # a default 0.04 m disc against the box at its authored 0.6 m: about (0.6 / 0.04)^2 apart
    assert 0 < small and _greenish(r.frame()).sum() > 50 * small


def _sideways_seed() -> int:
    """The first scene seed whose spark is born moving mostly sideways (|v.y| < 0.3, |v.z| < 0.5), from
    the point source's draws at t = 0 (components/draws.py): the test needs a velocity off +y."""
    from ecs_anim.components import draws

    for seed in range(1, 1000):
        key = draws.step_key(draws.stream_key(seed, "emitter:spark"), 0.0)
        z = float(draws.uniform32(key, np.zeros(1, np.int64), 1)[0]) * 2 - 1
        _, sin = draws.turn_cos_sin(draws.uniform32(key, np.zeros(1, np.int64), 2))
        if abs(np.sqrt(1 - z * z) * float(sin[0])) < 0.3 and abs(z) < 0.5:
            return seed
    raise AssertionError("no seed below 1000 gives a sideways spark")


def test_geometry_aligned_with_the_velocity(ctx, write_scene):
    from ecs_anim.components.particles import Particles

    def long_axis(style):
        scene = GEOMETRY_SCENE.replace("seed: 3", f"seed: {_sideways_seed()}") % ("{primitive: box, size: [0.08, 1.2, 0.08]}", style)
        app, r = headless(ctx, write_scene(scene, f"{len(style)}.yaml"), size=GEOMETRY_SIZE)
        app.init_resource(ViewState).grid = False
        rows, cols = np.nonzero(_greenish(r.frame(0.5)))
        xy = np.stack([cols, rows], 1) - [cols.mean(), rows.mean()]
        axis = np.linalg.eigh(xy.T @ xy)[1][:, -1]  # principal direction of the drawn pixels
        pool = app.component("spark", Particles)
        return axis, pool.position[0].astype(float), pool.velocity[0].astype(float)

    def projected(p, d):
        a, b = np.array(pixel_of(p - 0.3 * d, EYE, TARGET, FOV, GEOMETRY_SIZE)), np.array(pixel_of(p + 0.3 * d, EYE, TARGET, FOV, GEOMETRY_SIZE))
        return (b - a) / np.linalg.norm(b - a)

    axis, p, v = long_axis("{shape: geometry, align: velocity}")
    assert abs(axis @ projected(p, v / np.linalg.norm(v))) > np.cos(np.radians(6)), "box not along the velocity"
    axis, p, v = long_axis("{shape: geometry}")
    assert abs(axis @ projected(p, np.array([0.0, 1, 0]))) > np.cos(np.radians(6)), "unaligned box not along +y"
    assert abs(projected(p, v / np.linalg.norm(v)) @ projected(p, np.array([0.0, 1, 0]))) < 0.9, "test needs v off y"


@pytest.mark.parametrize("geometry, style, where, message", [
    ("{primitive: cube}", "{shape: geometry}", "'spark': geometry.primitive", "box"),
    ("{primitive: box, radius: 1}", "{shape: geometry}", "'spark': geometry.radius", "does not apply to primitive box"),
    ("{primitive: box}", "{shape: geometry, align: sideways}", "'spark': particle_style.align", "none, velocity, got 'sideways'"),
])
def test_bad_geometry_keys_are_located_errors(write_scene, geometry, style, where, message):
    with pytest.raises(SceneError) as info:
        App().load(write_scene(GEOMETRY_SCENE % (geometry, style)))
    text = str(info.value)
    assert where in text and message in text, text


def test_shape_geometry_without_a_geometry_key_is_a_located_error(write_scene):
    scene = "\n".join(l for l in (GEOMETRY_SCENE % ("x", "{shape: geometry}")).splitlines() if "geometry: x" not in l)
    with pytest.raises(SceneError) as info:
        App().load(write_scene(scene))
    text = str(info.value)
    assert ":8:29:" in text  # the shape: value of particle_style and "particle_style.shape" in text and "no geometry: key" in text, text
