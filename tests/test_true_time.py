"""Every frame at its true time (docs/architecture.md, time).

Keyframed, BVH and glTF channels are evaluated at the time asked, not at the nearest step; a
simulation steps to the step at or before it and one step of the remainder reaches it (a view,
undone before stepping on), so frames at 30 fps over 10 ms steps neither snap nor judder; a scene
with nothing to simulate takes no steps at all; and a 30 fps video and a 30 fps export of a scene
hold the same poses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import ROOT
from ecs_anim import App
from ecs_anim.components.particles import Particles
from ecs_anim.components.transform import Transform

SCENES = ROOT / "scenes"
BURST = """
seed: 4
timestep_ms: 10
entities:
  - name: burst
    emitter: {count: 6, position: [0, 0, 0], speed: [1, 2], age: [10, 10], mass: 1}
    forces:
      - constant: [0, -10, 0]
"""


def _angle_about_y(q) -> float:
    """Degrees of a rotation about y, from its quaternion [x, y, z, w]."""
    return math.degrees(2 * math.atan2(q[1], q[3]))


def test_keyframes_are_evaluated_at_the_frames_own_time():
    """robot_arm's base turns 0 -> 90 degrees over 2 s (slerped quaternion keys), its upper arm
    0 -> -45 degrees over 1 s (linear Euler keys): at 1/30 s they are at 1.5 and -1.5 degrees
    (at the nearest 10 ms step they were 1.35 and -1.35)."""
    app = App().load(SCENES / "robot_arm.yaml")
    for frame in (1, 2, 7, 29):
        t = frame / 30
        app.advance_to(t)
        assert app.clock.time == t
        assert _angle_about_y(app.component("base", Transform).orientation) == pytest.approx(45 * t, abs=1e-9)
        assert app.component("upper_arm", Transform).rotation[2] == pytest.approx(-45 * t, abs=1e-9)


def test_bvh_channels_are_evaluated_at_the_frames_own_time():
    """mocap's figure between two BVH frames is the spline's value there: the App at 1/30 s agrees
    with the channel spline evaluated at 1/30 s, not at 0.03 s."""
    from ecs_anim.components.variation import Variation

    app = App().load(SCENES / "mocap.yaml")
    app.advance_to(1 / 30)
    checked = 0
    for name, entity in app.names.items():
        variation = app.try_component(entity, Variation)
        if variation is None or "rotation" not in variation.splines:
            continue
        spline = variation.splines["rotation"]
        np.testing.assert_allclose(app.component(name, Transform).rotation, spline.evaluate(1 / 30), atol=1e-9)
        if np.abs(np.asarray(spline.evaluate(1 / 30)) - np.asarray(spline.evaluate(0.03))).max() > 1e-3:
            checked += 1
    assert checked >= 3, "the BVH should move between 0.03 and 1/30 s"


def test_a_simulation_at_30_fps_does_not_judder(write_scene):
    """Particles born at 0 under gravity keep their horizontal speed: at each 30 fps frame they
    are v t from where they were born and exactly t old (a frame between two steps is reached by
    one step of the remainder), where the nearest step would have put them 30 or 40 ms apart."""
    app = App().load(write_scene(BURST))
    pool = app.component("burst", Particles)
    start, velocity = pool.position.astype(np.float64).copy(), pool.velocity.astype(np.float64).copy()
    assert pool.count == 6 and np.abs(velocity[:, [0, 2]]).max() > 0.2
    for frame in range(1, 31):
        t = frame / 30
        app.advance_to(t)
        pool = app.component("burst", Particles)
        np.testing.assert_allclose(pool.position[:, [0, 2]], start[:, [0, 2]] + velocity[:, [0, 2]] * t, atol=1e-5,
                                   err_msg=f"frame {frame}")
        np.testing.assert_allclose(pool.age[: pool.count], t, atol=1e-6, err_msg=f"ages at frame {frame}")


def test_the_steps_never_depend_on_the_times_asked(write_scene):
    """Going to 0.5 s through every 30 fps frame, or at once, gives the same state bit for bit:
    the view between two steps is undone before stepping on."""
    path = write_scene(BURST)
    direct, framed = App().load(path), App().load(path)
    direct.advance_to(0.5)
    for frame in range(1, 16):
        framed.advance_to(frame / 30)
    assert framed.clock.time == direct.clock.time == 0.5 and framed.clock.steps == direct.clock.steps == 50
    a, b = direct.component("burst", Particles), framed.component("burst", Particles)
    assert np.array_equal(a.position, b.position) and np.array_equal(a.velocity, b.velocity)
    direct.advance_to(0.51 + 1 / 300)  # between two steps, then back onto one
    direct.advance_to(0.6)
    framed.advance_to(0.6)
    assert np.array_equal(direct.component("burst", Particles).position, framed.component("burst", Particles).position)


SIMULATED = sorted(p.stem for p in SCENES.glob("*.yaml") if "emitter:" in p.read_text() and p.stem != "fountain_100k")


@pytest.mark.parametrize("name", SIMULATED)
def test_every_shipped_simulation_steps_the_same_whatever_the_frames_asked(name):
    """The state a step of the remainder changes is put back before stepping on (App._save_step:
    the pools and the particle systems' attributes): 0.4 s reached through 30 fps frames, or
    through a snapshot restored in another App, is bit for bit the state reached at once."""
    from ecs_anim.systems.render.timeline import world_digest

    direct, framed, restored = (App().load(SCENES / f"{name}.yaml") for _ in range(3))
    direct.advance_to(0.4)
    for frame in range(1, 12):
        framed.advance_to(frame / 30)
    snapshot = framed.snapshot()  # at 11/30 s, between two steps: the step before, 0.36 s
    assert snapshot.steps == 36 and framed.clock.time == 11 / 30
    restored.restore(snapshot)
    restored.advance_to(0.4)
    framed.advance_to(0.4)
    assert world_digest(framed) == world_digest(direct) == world_digest(restored)


def test_a_snapshot_between_two_steps_is_the_step_before(write_scene):
    app = App().load(write_scene(BURST))
    app.advance_to(0.105)
    snapshot = app.snapshot()
    assert snapshot.steps == 10 and snapshot.time == pytest.approx(0.1)
    other = App().load(write_scene(BURST))
    other.restore(snapshot)
    other.advance_to(0.3)
    app.advance_to(0.3)
    assert np.array_equal(other.component("burst", Particles).position, app.component("burst", Particles).position)


def test_a_scene_with_nothing_to_simulate_answers_any_time_without_stepping(write_scene):
    """inspect --time 10000 of a keyframed scene runs each system once, not a million steps."""
    app = App().load(SCENES / "robot_arm.yaml")
    assert not app.simulates()
    app.profile = {}
    app.advance_to(10000.0)
    assert app.profile and all(len(calls) == 1 for calls in app.profile.values()), app.profile
    assert app.clock.time == 10000.0
    assert _angle_about_y(app.component("base", Transform).orientation) == pytest.approx(0.0, abs=1e-9)
    assert App().load(write_scene(BURST)).simulates()


def test_inspect_of_an_empty_scene_far_away_is_answered(write_scene):
    """issue 26's empty scene with 1 us steps at t = 0.5 s (500,000 steps) and a keyframed one at
    t = 10000 s: answered at once, exit 0, no step limit (nothing is stepped)."""
    from conftest import run_cli

    empty = write_scene("timestep_ms: 0.001\nentities: []\n", "empty.yaml")
    done = run_cli("inspect", str(empty), "--time", "0.5", timeout=60)
    assert done.returncode == 0 and "time 0.5 s" in done.stdout, done.stderr
    done = run_cli("inspect", str(SCENES / "robot_arm.yaml"), "--time", "1e6", "--json", timeout=60)
    assert done.returncode == 0, done.stderr
    done = run_cli("inspect", str(SCENES / "fountain.yaml"), "--time", "1e6", timeout=60)
    assert done.returncode == 2 and "steps are allowed" in done.stderr, "a simulation keeps its step limit"


def test_a_30_fps_video_and_a_30_fps_export_hold_the_same_poses(tmp_path, monkeypatch):
    """The poses the render command draws for each frame of a 30 fps video (recorded through its
    renderer) are those the 30 fps glTF export (read by the independent evaluator) and USD export
    (read through pxr) hold at the same frames."""
    pytest.importorskip("pxr")
    from gltf_reference import Evaluator
    from pxr import Usd, UsdGeom

    from ecs_anim.cli import main
    from ecs_anim.systems.render import offscreen
    from ecs_anim.systems.usd.export import _entity_paths

    drawn: list[dict] = []

    class Recorder:  # the render command's renderer, drawing nothing but what it was asked to show
        def __init__(self, app, size, **_):
            self.app = app

        def frame(self, time):
            self.app.advance_to(time)
            drawn.append({name: self.app.component(name, Transform).world.copy() for name in self.app.names})
            return np.zeros((16, 16, 3), np.uint8)

        def release(self):
            pass

    monkeypatch.setattr(offscreen, "HeadlessRenderer", Recorder)
    scene = SCENES / "showcase.yaml"  # keyframes, a BVH-driven skin and particles
    assert main(["render", str(scene), "--end", "0.5", "--fps", "30", "--size", "16x16", "-o", str(tmp_path / "v.mp4")]) == 0
    assert len(drawn) == 16
    assert main(["export", str(scene), "--end", "0.5", "--fps", "30", "-o", str(tmp_path / "s.glb")]) == 0
    assert main(["export", str(scene), "--end", "0.5", "--fps", "30", "-o", str(tmp_path / "s.usdc")]) == 0
    gltf = Evaluator(tmp_path / "s.glb")
    nodes = [n["name"] for n in gltf.doc["nodes"]]
    stage = Usd.Stage.Open(str(tmp_path / "s.usdc"))
    paths = _entity_paths(App().load(scene))
    for frame, poses in enumerate(drawn):
        cache = UsdGeom.XformCache(Usd.TimeCode(frame))  # time codes are frame numbers
        for name, world in poses.items():
            np.testing.assert_allclose(gltf.world(nodes.index(name), frame / 30), world, atol=1e-5,
                                       err_msg=f"glTF: {name} at frame {frame}")
            usd = np.array(cache.GetLocalToWorldTransform(stage.GetPrimAtPath(paths[name]))).T
            np.testing.assert_allclose(usd, world, atol=1e-5, err_msg=f"USD: {name} at frame {frame}")


def test_usd_frames_are_exact_integer_time_codes_at_the_export_fps(tmp_path):
    """Blender reads USD time codes as its frames, usdview plays them at timeCodesPerSecond: the
    stage says fps in both, and frame i is written at time code i exactly (31.0, not
    31.000000000000004, which Blender would not find at frame 31)."""
    pytest.importorskip("pxr")
    from pxr import Usd, UsdGeom

    from ecs_anim.cli import main

    out = tmp_path / "arm.usda"
    assert main(["export", str(SCENES / "robot_arm.yaml"), "--end", "1.2", "--fps", "30", "-o", str(out)]) == 0
    stage = Usd.Stage.Open(str(out))
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == 30
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 36.0)
    op = UsdGeom.Xformable(stage.GetPrimAtPath("/World/base")).GetOrderedXformOps()[0]
    assert op.GetTimeSamples() == [float(i) for i in range(37)]
    assert "31.000000000000004" not in out.read_text()
    world = np.array(op.Get(Usd.TimeCode(31))).T
    assert _angle_about_y(_quaternion_of(world[:3, :3])) == pytest.approx(45 * 31 / 30, abs=1e-6)


def _quaternion_of(m) -> np.ndarray:
    """[x, y, z, w] of a rotation about y (enough for the base)."""
    angle = math.atan2(m[0, 2], m[0, 0])
    return np.array([0.0, math.sin(angle / 2), 0.0, math.cos(angle / 2)])


@pytest.mark.parametrize("name", ["robot_arm", "fountain"])
def test_the_viewers_scrub_shows_the_frames_own_time(name):
    """play's timeline (Timeline.seek) lands where advance_to does: at 1/30 s itself, back and
    forth, bit for bit the state of a fresh run's advance_to."""
    from ecs_anim.systems.render.timeline import Timeline, world_digest

    app = App().load(SCENES / f"{name}.yaml")
    timeline = Timeline(app, every=20)
    for target in (0.5, 1 / 30, 0.37 + 1 / 300, 0.0, 2 / 30):
        timeline.seek(target)
        fresh = App().load(SCENES / f"{name}.yaml")
        fresh.advance_to(target)
        assert app.clock.time == target and world_digest(app) == world_digest(fresh), f"{name} at {target}"
    if name == "robot_arm":
        assert _angle_about_y(app.component("base", Transform).orientation) == pytest.approx(45 * 2 / 30, abs=1e-9)
