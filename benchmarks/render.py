"""Render benchmark (headless EGL): a 100k-particle frame through the render system against a
bare moderngl draw of the same points in the same run, and the per-frame skin upload cost;
particles as impostor spheres against points (30k and 200k), the overlay's and the shadow
map's cost per frame, each against the same run's bare moderngl draw.

    .venv/bin/python benchmarks/render.py [--frames 60] [--size 960x540] [--counts 30000,200000]

Both particle paths draw into the same offscreen framebuffer with the same point shader and
upload the same arrays every frame (orphan + write), then wait for the GPU (ctx.finish), so
the ratio is what the system adds: the ECS query, camera and light uniforms, the ground grid
and the buffer cache. The simulation is not stepped while timing.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

from ecs_anim import App

from ecs_anim.systems.render import gfx
from ecs_anim.systems.render.offscreen import HeadlessRenderer, parse_size

PARTICLES = """
seed: 1
camera: {eye: [0, 3, 16], target: [0, 0, 0], fov: 50}
entities:
  - name: fountain
    emitter: {count: 100000, position: [0, 0.5, 0], speed: [1, 4], color: [0.2, 0.4, 0.9],
              color_variation: [0.6, 0.5, 0.1], age: [100, 100], mass: 1}
    forces: [{constant: [0, -5, 0]}]
"""

SKIN = """
camera: {eye: [0, 0.5, 9], target: [0, 0.5, 0], fov: 45}
entities:
  - name: body
    mesh: {primitive: box, size: [1, 4, 1], subdivide: %d}
    skin: {bones: [lower, upper], max_distance: 1}
    children:
      - {name: lower, transform: {translation: [0, -2, 0]}, bone: {size: [0.1, 2, 0.1]}}
      - name: upper
        bone: {size: [0.1, 2, 0.1]}
        variation: {rotation: {times: [0, 2], points: [[0, 0, 0], [0, 0, 0], [0, 0, 57.3], [0, 0, 57.3]]}}
"""


def timed(fn, frames: int) -> float:
    """Median seconds per call over ``frames`` calls, after 3 warm-up calls."""
    for _ in range(3):
        fn()
    samples = []
    for _ in range(frames):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def write(tmp: Path, name: str, text: str) -> Path:
    path = tmp / name
    path.write_text(textwrap.dedent(text).lstrip(), encoding="utf-8")
    return path


def bench_particles(ctx, tmp: Path, size, frames: int) -> dict:
    from ecs_anim.components.particles import Particles

    app = App().load(write(tmp, "particles.yaml", PARTICLES))
    app.step(50)  # spread the points out over the screen
    # no shadows: the bare draw has none, so the ratio is what the system adds to the same
    # drawing (a shadow map's cost is measured on its own, in bench_styles)
    r = HeadlessRenderer(app, size, samples=0, ctx=ctx, shadows=False)
    pool = app.component("fountain", Particles)

    def system_frame():
        app.render()
        ctx.finish()

    ours = timed(system_frame, frames)

    # bare moderngl: same target, same shader, same uploads, one draw call
    bare_frame = _bare_points(ctx, r.target.fbo, app, pool, size)
    bare = timed(bare_frame, frames)
    # interleave a second pass so drift in machine load shows up in both
    ours2, bare2 = timed(system_frame, frames), timed(bare_frame, frames)
    r.release()
    return {"count": len(pool.position), "ours": min(ours, ours2), "bare": min(bare, bare2)}


def _bare_points(ctx, fbo, app, pool, size):
    """A frame function drawing ``pool`` as GL points with nothing else: clear, upload, one draw."""
    import moderngl

    program = ctx.program(vertex_shader=gfx.shader_source("flat.vert"), fragment_shader=gfx.shader_source("flat.frag"))
    camera = app.get_resource(gfx.Camera)
    view, proj = camera.view(), camera.projection(size[0] / size[1])
    program["u_model"].write(np.eye(4, dtype="f4").tobytes())
    program["u_view"].write(view.T.astype("f4").tobytes())
    program["u_proj"].write(proj.T.astype("f4").tobytes())
    program["u_point_size"].value = gfx.DEFAULT_POINT_SIZE
    program["u_point_pixels"].value = 0.0
    program["u_pixels_per_unit"].value = float(proj[1, 1] * size[1] / 2)
    program["u_use_vertex_color"].value = 1.0
    program["u_round_points"].value = 1
    vbo_p = ctx.buffer(reserve=pool.position.nbytes, dynamic=True)
    vbo_c = ctx.buffer(reserve=pool.color.nbytes, dynamic=True)
    vao = ctx.vertex_array(program, [(vbo_p, "3f", "in_position"), (vbo_c, "3f", "in_color")])

    def bare_frame():
        fbo.use()
        ctx.enable(moderngl.DEPTH_TEST | moderngl.PROGRAM_POINT_SIZE)
        fbo.clear(*gfx.CLEAR_COLOR, 1.0, depth=1.0)
        vbo_p.orphan(pool.position.nbytes)
        vbo_p.write(pool.position)
        vbo_c.orphan(pool.color.nbytes)
        vbo_c.write(pool.color)
        vao.render(moderngl.POINTS)
        ctx.finish()

    return bare_frame


SNOW = """
seed: 21
camera: {eye: [0, 2.5, 12], target: [0, 2.5, 0], fov: 55}
entities:
  - name: ground
    mesh: {primitive: box, size: [16, 0.02, 10]}
    transform: {translation: [0, -0.01, 0]}
  - name: sky
    transform: {translation: [0, 3.25, 0]}
    emitter: {count: %d, shape: box, size: [14, 5.5, 8], speed: [0, 0.15], color: [0.9, 0.92, 1.0], age: [100, 100], mass: 1}
    particle_style: {shape: spheres, size: 0.04}
"""


def bench_styles(ctx, tmp: Path, size, frames: int, count: int) -> dict:
    """Medians of interleaved repeats: the snow frame with impostor spheres, with points (P),
    with spheres and no shadows, with the overlay, and a bare moderngl draw of the points."""
    from ecs_anim.components.particles import Particles
    from ecs_anim.systems.render.overlay import Overlay
    from ecs_anim.systems.render.view import ViewState
    from ecs_anim.systems.render.viewer import Controls

    app = App().load(write(tmp, f"snow{count}.yaml", SNOW % count))
    r = HeadlessRenderer(app, size, samples=0, ctx=ctx)
    view = app.init_resource(ViewState)
    pool = app.component("sky", Particles)
    overlay, controls = Overlay(ctx, size), Controls(app, out=None)

    def styled(geometry, shadows, with_overlay=False):
        def frame():
            view.particle_geometry, view.shadows = geometry, shadows
            app.render()
            if with_overlay:
                overlay.draw(r.target.fbo, controls, fps=60.0)
            ctx.finish()
        return frame

    runs = {"spheres": styled(True, True), "points": styled(False, True), "spheres_no_shadows": styled(True, False),
            "points_no_shadows": styled(False, False), "overlay": styled(False, False, True),
            "bare": _bare_points(ctx, r.target.fbo, app, pool, size)}
    samples = {name: [] for name in runs}
    for _ in range(3):  # interleaved, so drift in the machine's load shows up in every figure
        for name, fn in runs.items():
            samples[name].append(timed(fn, max(frames // 3, 1)))
    overlay.release()
    r.release()
    return {name: statistics.median(values) for name, values in samples.items()}


def bench_skin(ctx, tmp: Path, size, frames: int, subdivide: int) -> dict:
    from ecs_anim.components.skin import Skin
    from ecs_anim.systems.render.plugin import RenderSystem

    app = App().load(write(tmp, f"skin{subdivide}.yaml", SKIN % subdivide))
    app.advance_to(1.0)
    r = HeadlessRenderer(app, size, samples=0, ctx=ctx)
    r.frame()
    skin = app.component("body", Skin)
    entry = app.get_system(RenderSystem).renderer._cache[("skin", app.entity("body"))]

    def upload():
        entry.update(skin.positions, skin.normals, None)
        ctx.finish()

    def frame():
        app.render()
        ctx.finish()

    result = {"vertices": len(skin.positions), "upload": timed(upload, frames), "frame": timed(frame, frames),
              "bytes": skin.positions.nbytes + skin.normals.nbytes}
    r.release()
    return result


def bench_cpu(ctx, tmp: Path, frames: int) -> float:
    """Seconds of CPU per frame of the render system itself: a mesh and a small emitter into
    a 16x16 target, no wait for the GPU, so rasterisation is out of the figure."""
    scene = PARTICLES.replace("count: 100000", "count: 10") + """
  - name: box
    mesh: {primitive: box}
"""
    app = App().load(write(tmp, "cpu.yaml", scene))
    r = HeadlessRenderer(app, (16, 16), samples=0, ctx=ctx)
    result = timed(app.render, frames * 5)
    ctx.finish()
    r.release()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--size", default="960x540")
    parser.add_argument("--counts", default="30000,200000", help="particle counts of the impostor/points figures")
    args = parser.parse_args()
    size = parse_size(args.size)
    ctx = gfx.create_headless_context()
    print(f"renderer: {ctx.info['GL_RENDERER']}, {size[0]}x{size[1]}, median of {args.frames} frames\n")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        p = bench_particles(ctx, tmp, size, args.frames)
        print("| measure | figure |")
        print("|---|---|")
        print(f"| {p['count'] // 1000}k-particle frame, render system | {p['ours'] * 1e3:.2f} ms |")
        print(f"| same points, bare moderngl draw | {p['bare'] * 1e3:.2f} ms |")
        print(f"| overhead (system / bare) | {p['ours'] / p['bare']:.2f}x (target <= 1.2x) |")
        print(f"| render system CPU per frame (a mesh, an emitter, the grid; GPU excluded) | {bench_cpu(ctx, tmp, args.frames) * 1e3:.2f} ms |")
        for count in (int(c) for c in args.counts.split(",")):
            f = bench_styles(ctx, tmp, size, args.frames, count)
            k = f"{count // 1000}k" if count >= 1000 else str(count)
            print(f"| {k} snow, impostor spheres (grid, floor, shadows) | {f['spheres'] * 1e3:.2f} ms |")
            print(f"| {k} snow, points (grid, floor, shadows) | {f['points'] * 1e3:.2f} ms |")
            print(f"| {k} impostors / points | {f['spheres'] / f['points']:.2f}x (target <= 1.5x) |")
            print(f"| {k} impostors / points, no shadows | {f['spheres_no_shadows'] / f['points_no_shadows']:.2f}x |")
            print(f"| {k} shadows' cost (points frame with / without) | "
                  f"{(f['points'] - f['points_no_shadows']) * 1e3:.2f} ms ({f['points'] / f['points_no_shadows']:.2f}x) |")
            print(f"| {k} overlay's cost (points, no shadows: with / without) | "
                  f"{(f['overlay'] - f['points_no_shadows']) * 1e3:.2f} ms ({f['overlay'] / f['points_no_shadows']:.2f}x) |")
            print(f"| {k} bare moderngl draw of the points | {f['bare'] * 1e3:.2f} ms "
                  f"(impostors {f['spheres'] / f['bare']:.2f}x, points {f['points'] / f['bare']:.2f}x of it) |")
        for subdivide in (3, 5):
            s = bench_skin(ctx, tmp, size, args.frames, subdivide)
            print(f"| skin upload, {s['vertices']} vertices ({s['bytes'] / 1e6:.2f} MB) | "
                  f"{s['upload'] * 1e3:.3f} ms per frame ({s['bytes'] / s['upload'] / 1e9:.2f} GB/s) |")
            print(f"| skin frame (grid + skin + bones), {s['vertices']} vertices | {s['frame'] * 1e3:.2f} ms |")


if __name__ == "__main__":
    main()
