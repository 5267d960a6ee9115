"""The fused particle step (systems/particles/fused_step.py): the same bits across runs, block sizes, thread
counts and against the numpy path; the counter-based draws alike in numpy and in the kernel."""

import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from ecs_anim import App
from ecs_anim.components import draws
from ecs_anim.components.particles import Particles
from ecs_anim.systems.particles.fused_step import FusedStep

FIELDS = ("position", "velocity", "color", "age", "birth", "dying", "born")

FOUNTAIN = """
seed: 3
timestep_ms: 10
entities:
  - name: ground
    collider: {{plane: {{point: [0, 0, 0], normal: [0, 1, 0]}}, restitution: 0.4, friction: 0.1}}
  - name: ball
    transform: {{translation: [0.5, 0.5, 0]}}
    collider: {{sphere: {{center: [0, 0, 0], radius: 0.3}}, restitution: 0.6}}
  - name: fountain
    transform: {{translation: [0, 0.8, 0]}}
    emitter: {{count: 40000, speed: [0, 3], color: [.5, .5, .5], color_variation: [.5, .5, .5], age: [0.1, 0.6],
              integrator: {integrator}}}
    forces: [{{constant: [0, -10, 0]}}, {{drag: 0.2}}]
"""

BOX = """
seed: 5
timestep_ms: 10
entities:
  - name: ground
    collider: {plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0.2, friction: 0.4}
  - name: fountain
    transform: {translation: [-1, 3, 0.5], rotation: [20, 65, -30], scale: [1.5, 0.5, 2]}
    emitter: {count: 40000, shape: box, position: [0.2, -0.1, 0.3], size: [4, 1, 2], velocity: [0.5, -4, 0],
              speed: [0, 0.7], color: [.6, .7, .8], color_variation: [.1, .2, .3], age: [0.1, 0.5], mass: 0.01}
    forces: [{constant: [0, -0.098, 0]}, {drag: 0.001}]
"""
"""A box source turned, scaled and moved by its entity, over a plane: the fused path's box births."""


def _app(path) -> App:
    """The scene with its fused pass compiled before it is needed (not on a thread)."""
    app = App()
    app.resource(FusedStep).background = False
    return app.load(path)


def _pools(path, steps=40, **settings):
    app = _app(path)
    fused = app.resource(FusedStep)
    for key, value in settings.items():
        setattr(fused, key, value)
    app.restart()
    app.step(steps)
    return {f: getattr(app.component("fountain", Particles), f).copy() for f in FIELDS}


def _assert_same(a, b, what):
    for field in FIELDS:
        assert np.array_equal(a[field], b[field]), f"{what}: {field} differs"


@pytest.fixture(params=["explicit_euler", "semi_implicit", "box"])
def fountain(write_scene, request):
    return write_scene(BOX if request.param == "box" else FOUNTAIN.format(integrator=request.param))


def test_point_and_box_sources_take_the_fused_path(fountain, monkeypatch):
    from ecs_anim.systems.particles import dynamics

    from ecs_anim.systems.particles import emission

    original, calls = emission.emit_pool, []

    def counted(*args):
        calls.append(args)
        return original(*args)

    monkeypatch.setattr(emission, "emit_pool", counted)
    monkeypatch.setattr(dynamics, "emit_pool", counted)
    app = _app(fountain)
    app.step(5)
    assert not calls, "the pool took the numpy path's births instead of the fused step"
    assert app.resource(FusedStep).fused_steps == 6, "the t = 0 evaluation and 5 steps take the fused pass"


def test_two_runs_give_the_same_bits(fountain):
    _assert_same(_pools(fountain), _pools(fountain), "two runs")


@pytest.mark.parametrize("block", [1000, 4096, 1 << 16])
def test_block_size_does_not_change_the_result(fountain, block):
    _assert_same(_pools(fountain), _pools(fountain, block=block), f"block {block}")


def test_thread_count_does_not_change_the_result(fountain, monkeypatch):
    from ecs_anim.systems.particles import fused_step

    monkeypatch.setattr(fused_step, "PARALLEL_MIN", 4096)  # cut 40k into ranges
    one, two, three = (_pools(fountain, threads=t, block=2048, adaptive=False) for t in (1, 2, 3))
    _assert_same(one, two, "1 vs 2 threads")
    _assert_same(one, three, "1 vs 3 threads")


def test_the_adaptive_thread_count_tries_both_and_keeps_the_bits(write_scene, monkeypatch):
    from ecs_anim.systems.particles import fused_step

    monkeypatch.setattr(fused_step, "PARALLEL_MIN", 4096)
    monkeypatch.setattr(fused_step, "PROBE", 4)
    path = write_scene(FOUNTAIN.format(integrator="explicit_euler"))
    app = _app(path)
    settings = app.resource(FusedStep)
    settings.threads, settings.block = 2, 2048
    used = []
    original = settings.lanes
    monkeypatch.setattr(settings, "lanes", lambda n, count=None: (used.append(count), original(n, count))[1])
    app.step(40)
    assert set(used) == {1, 2}, f"the adaptive choice should try 1 and 2 threads, used {sorted(set(used))}"
    pool = app.component("fountain", Particles)
    adaptive = {f: getattr(pool, f).copy() for f in FIELDS}
    _assert_same(_pools(path, threads=1), adaptive, "1 thread vs adaptive")


def test_the_block_path_gives_the_same_bits(fountain):
    _assert_same(_pools(fountain), _pools(fountain, enabled=False), "fused vs block path")


def test_the_plugin_vortex_takes_the_fused_path_with_the_numpy_paths_bits(write_scene):
    path = write_scene("""
plugins: [ecs_anim_vortex:VortexPlugin]
seed: 2
entities:
  - name: fountain
    emitter: {count: 5000, speed: [0, 2], age: [0.2, 0.8]}
    forces: [{constant: [0, -10, 0]}, {vortex: {strength: 2, pull: 0.5}}]
""")
    app = _app(path)
    app.step(5)
    assert app.resource(FusedStep).fused_steps == 6, "the vortex rule reaches the compiled pass"
    _assert_same(_pools(path, steps=30), _pools(path, steps=30, enabled=False), "the vortex fused vs numpy")


def test_draws_are_the_same_in_numpy_and_in_the_kernel():
    import numba

    from ecs_anim.systems.particles import kernel_lib as kernel

    @numba.njit
    def compiled(key, index, column):
        u = np.empty(index.shape[0], np.float32)
        cos, sin = np.empty_like(u), np.empty_like(u)
        raw = np.empty(index.shape[0], np.float64)
        for j in range(index.shape[0]):
            u[j] = kernel.uniform32(key, index[j], column)
            raw[j] = kernel.raw32(key, index[j], column)
            cos[j], sin[j] = draws.turn_cos_sin(u[j])  # the scalar overload (kernel_lib)
        return u, raw, cos, sin

    key = draws.step_key(draws.stream_key(7, "emitter:x"), 0.37)
    index = np.arange(0, 300_000, 7)
    for column in (0, 2, draws.DEATH):
        u, raw, cos, sin = compiled(np.uint64(key), index, column)
        assert np.array_equal(u, draws.uniform32(key, index, column)), f"column {column}: uniforms differ"
        assert np.array_equal(raw, draws.draw(key, index, column, draws.U32)), f"column {column}: raw draws differ"
        expected = draws.turn_cos_sin(u)
        assert np.array_equal(cos, expected[0]) and np.array_equal(sin, expected[1]), "cos/sin differ"
        angle = 2 * np.pi * u.astype(np.float64)
        assert np.abs(cos - np.cos(angle)).max() < 1e-7 and np.abs(sin - np.sin(angle)).max() < 1e-7
        assert abs(u.mean() - 0.5) < 0.005, "uniforms are not uniform"


def test_numba_thread_settings_do_not_change_the_result(write_scene):
    # in fresh processes: NUMBA_NUM_THREADS is read when numba starts
    path = write_scene(FOUNTAIN.format(integrator="explicit_euler"))
    probe = ("import sys, hashlib; from ecs_anim import App; from ecs_anim.components.particles import Particles; "
             "app = App().load(sys.argv[1]); app.step(20); p = app.component('fountain', Particles); "
             "print(hashlib.sha256(p.position.tobytes() + p.velocity.tobytes() + p.dying.tobytes()).hexdigest())")
    digests = set()
    for threads in ("1", "2"):
        out = subprocess.run([sys.executable, "-c", probe, str(path)], capture_output=True, text=True, cwd=ROOT,
                             env={**__import__("os").environ, "NUMBA_NUM_THREADS": threads}, timeout=300)
        assert out.returncode == 0, out.stderr
        digests.add(out.stdout.split()[-1])
    assert len(digests) == 1, "the pool differs with the numba thread count"
