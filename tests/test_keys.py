"""The play key map (docs/cli.md, Keyboard), applied without a window, and live reload."""

from __future__ import annotations

import numpy as np
import pytest

from ecs_anim import TIMESTEPS_MS, App

from ecs_anim.systems.render import gfx
from ecs_anim.components.transform import Transform
from ecs_anim.systems.render.viewer import ACTION_HELP, KEYMAP, Controls, keymap_text, reload_scene

SCENE = """
timestep_ms: 10
camera: {eye: [0, 1, 6], target: [0, 1, 0], fov: 45}
entities:
  - name: ball
    transform: {translation: [0, 0, 0]}
    variation:
      translation: {times: [0, 1], points: [[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0]]}
"""


@pytest.fixture
def controls(write_scene):
    app = App().load(write_scene(SCENE))
    return Controls(app, out=lambda text: None)


def test_every_key_has_an_action_help_and_a_handler():
    for key, action in KEYMAP.items():
        assert action in ACTION_HELP, f"key {key!r}: action {action!r} has no help line"
        assert callable(getattr(Controls, action, None)), f"key {key!r}: no Controls.{action}"
    assert {"space", "right", "left", "home", "end", "bracketleft", "bracketright", "r", "plus", "minus", "v",
            "b", "p", "l", "f", "c", "s", "h", "escape"} <= set(KEYMAP)


def test_space_toggles_play_and_only_playing_advances(controls):
    app = controls.app
    assert app.update(0.05) == 0 and app.clock.time == 0.0, "paused: real time must not advance the simulation"
    assert controls.press("space") == "toggle_play" and app.clock.playing
    # 55 ms of real time at a 10 ms step: exactly 5 whole steps, 5 ms carried over; a scene with
    # nothing to simulate is shown at the real time itself (docs/architecture.md, time)
    assert app.update(0.055) == 5
    assert app.clock.steps == 5 and app.clock.time == pytest.approx(0.055)
    controls.press("space")
    assert not app.clock.playing
    assert app.update(1.0) == 0


def test_right_steps_exactly_one_timestep(controls):
    app = controls.app
    controls.press("right")
    assert app.clock.steps == 1 and app.clock.time == pytest.approx(0.01)
    x = app.component("ball", Transform).translation[0]
    # the spline at t = 0.01 with s = 0.01: B2 + B3 weights on x = 1 -> 3 s^2 (1-s) + s^3
    s = 0.01
    assert x == pytest.approx(3 * s**2 * (1 - s) + s**3)
    controls.press("space")
    controls.press("right")
    assert not app.clock.playing, "stepping pauses playback"
    assert app.clock.steps == 2 and app.clock.time == pytest.approx(0.02)


def test_r_restarts_to_time_zero(controls):
    app = controls.app
    app.step(30)
    assert app.component("ball", Transform).translation[0] > 0
    controls.press("r")
    assert app.clock.time == 0.0 and app.clock.steps == 0
    np.testing.assert_array_equal(app.component("ball", Transform).translation, [0, 0, 0])


def test_plus_and_minus_cycle_the_timesteps(controls):
    app = controls.app
    seen = []
    for _ in range(len(TIMESTEPS_MS)):
        controls.press("plus")
        seen.append(round(app.clock.timestep * 1000))
    assert seen == [50, 100, 500, 1000, 1, 5, 10], "+ walks up the list and wraps to the smallest"
    seen = []
    for _ in range(3):
        controls.press("minus")
        seen.append(round(app.clock.timestep * 1000))
    assert seen == [5, 1, 1000], "- walks down the list and wraps to the largest"


def test_timestep_change_keeps_time_and_steps_at_the_new_size(controls):
    app = controls.app
    controls.press("right")
    controls.press("plus")  # 10 -> 50 ms
    controls.press("right")
    assert app.clock.time == pytest.approx(0.06)


def test_view_keys(controls):
    view = controls.view
    modes = [view.mode]
    for _ in range(3):
        controls.press("v")
        modes.append(view.mode)
    assert modes == ["solid", "wireframe", "points", "solid"]
    controls.press("b")
    assert view.bones
    controls.press("b")
    assert not view.bones
    controls.press("p")
    assert view.particle_geometry is True, "with only point-styled emitters, P switches to geometry"
    controls.press("p")
    assert view.particle_geometry is False


def test_h_toggles_the_key_map_and_prints_every_key(write_scene):
    printed = []
    controls = Controls(App().load(write_scene(SCENE)), out=printed.append)
    controls.press("h")
    assert controls.show_keys, "H shows the key map in the overlay"
    text = printed[0]
    assert text == keymap_text()
    for label in ("Space", "Right", "Left", "Home", "End", "[", "]", "R ", "+", "-", "V ", "B ", "P ", "L ", "F ",
                  "C ", "S ", "H ", "Esc"):
        assert label in text
    controls.press("h")
    assert not controls.show_keys and len(printed) == 1, "a second H hides it and prints nothing"


def test_window_starts_playing_unless_asked_paused(write_scene):
    path = write_scene(SCENE)
    assert Controls(App().load(path), out=None, playing=True).app.clock.playing
    assert not Controls(App().load(path), out=None).app.clock.playing


def test_brackets_scale_real_time_not_the_timestep(controls):
    app = controls.app
    controls.press("space")
    speeds = []
    for key in ["bracketright"] * 3 + ["bracketleft"] * 5:
        controls.press(key)
        speeds.append(controls.speed)
    assert speeds == [2, 4, 4, 2, 1, 0.5, 0.25, 0.25], "] doubles up to 4x, [ halves down to 0.25x"
    assert app.clock.timestep == pytest.approx(0.01), "the speed never changes the timestep"
    # 0.25x: 0.21 s of real time is 0.0525 s simulated: 5 steps of 10 ms, 2.5 ms carried over (and
    # shown: nothing to simulate here, so the keys are evaluated at the time itself)
    assert controls.advance(0.21) == 5 and app.clock.time == pytest.approx(0.0525)
    controls.speed = 4.0  # 0.1 s real: 0.4 s simulated + the 2.5 ms carried = 40 steps
    assert controls.advance(0.1) == 40 and app.clock.time == pytest.approx(0.4525)


def test_left_steps_back_to_a_fresh_runs_state(controls):
    from ecs_anim.systems.render.timeline import world_digest

    app = controls.app
    for _ in range(12):
        controls.press("right")
    controls.press("space")
    controls.press("left")
    assert not app.clock.playing, "stepping back pauses"
    fresh = App().load(app.scene.path)
    fresh.advance_to(0.11)
    assert app.clock.steps == 11 and world_digest(app) == world_digest(fresh)


def test_home_and_end(write_scene):
    app = App().load(write_scene(SCENE))
    controls = Controls(app, out=None)
    app.step(30)
    controls.press("home")
    assert app.clock.time == 0.0 and app.clock.steps == 0
    controls.press("end")
    assert app.clock.time == pytest.approx(0.3), "without a duration End goes to the furthest time reached"
    app.clock.duration = 2.0
    controls.press("end")
    assert app.clock.time == pytest.approx(2.0) and app.clock.steps == 200


def test_f_frames_the_scene_and_c_resets_the_camera(write_scene):
    from ecs_anim.systems.render import gfx
    from ecs_anim.systems.render.view import ensure_camera

    app = App().load(write_scene("""
        camera: {eye: [0, 1, 6], target: [0, 1, 0], fov: 40}
        entities:
          - {name: a, mesh: {primitive: box, size: [1, 1, 1]}, transform: {translation: [10, 0.5, 0]}}
          - {name: b, mesh: {primitive: box, size: [1, 1, 1]}, transform: {translation: [14, 0.5, 0]}}
    """))
    controls = Controls(app, out=None)
    camera = ensure_camera(app)
    direction = (camera.eye - camera.target) / camera.distance
    controls.press("f")
    camera = ensure_camera(app)
    np.testing.assert_allclose(camera.target, [12, 0.5, 0], atol=1e-9, err_msg="F aims at the centre of the boxes")
    np.testing.assert_allclose((camera.eye - camera.target) / camera.distance, direction, atol=1e-9,
                               err_msg="F keeps the direction it looks from")
    view_proj = camera.projection(16 / 9) @ camera.view()
    for corner in ([9.5, 0, -0.5], [14.5, 1, 0.5], [9.5, 1, 0.5], [14.5, 0, -0.5]):
        x, y = gfx.project(view_proj, corner, (1600, 900))
        assert 0 <= x <= 1600 and 0 <= y <= 900, f"corner {corner} is off screen after F"
    controls.press("c")
    camera = ensure_camera(app)
    np.testing.assert_array_equal(camera.eye, [0, 1, 6])
    np.testing.assert_array_equal(camera.target, [0, 1, 0])
    assert camera.fov == 40


def test_screenshot_and_quit_call_the_window(write_scene):
    calls = []
    controls = Controls(App().load(write_scene(SCENE)), screenshot=lambda: calls.append("shot"),
                        quit=lambda: calls.append("quit"))
    controls.press("s")
    controls.press("escape")
    assert calls == ["shot", "quit"]
    assert controls.press("q") is None, "unmapped keys do nothing"


def test_title_shows_time_timestep_and_state(controls):
    controls.press("right")
    controls.press("plus")
    title = controls.title()
    assert "t = 0.010 s" in title and "timestep 50 ms" in title and "paused" in title
    controls.press("space")
    assert "playing" in controls.title()


def test_reload_keeps_camera_time_and_play_state(write_scene):
    path = write_scene(SCENE)
    app = App().load(path)
    from ecs_anim.systems.render.view import ensure_camera

    camera = ensure_camera(app)
    camera.orbit(30, 10)
    eye = camera.eye.copy()
    app.step(25)
    app.play()
    messages = []
    path.write_text(SCENE.replace("[1, 0, 0], [1, 0, 0]]", "[2, 0, 0], [2, 0, 0]]"), encoding="utf-8")
    assert reload_scene(app, path, out=messages.append)
    assert app.clock.time == pytest.approx(0.25) and app.clock.playing
    assert app.resource(gfx.Camera) is camera and np.array_equal(camera.eye, eye)
    s = 0.25
    assert app.component("ball", Transform).translation[0] == pytest.approx(2 * (3 * s**2 * (1 - s) + s**3)), \
        "the edited spline is in effect"


def test_reload_of_a_broken_file_prints_and_keeps_the_scene(write_scene):
    path = write_scene(SCENE)
    app = App().load(path)
    app.step(10)
    before = app.component("ball", Transform).translation.copy()
    path.write_text(SCENE.replace("timestep_ms: 10", "timestep_ms: [10"), encoding="utf-8")
    messages = []
    failure = reload_scene(app, path, out=messages.append)
    assert not failure
    assert "YAML syntax error" in messages[0] and "scene.yaml:" in messages[0]
    assert failure.banner().startswith(f"reload failed: {path}:2:17: YAML syntax error: the '[' at line 2") and failure.others == 0
    assert app.clock.time == pytest.approx(0.1)
    np.testing.assert_array_equal(app.component("ball", Transform).translation, before)


def test_reload_banner_names_the_first_problem_and_counts_the_others(write_scene):
    path = write_scene(SCENE)
    app = App().load(path)
    path.write_text(SCENE.replace("timestep_ms: 10", "timestep_ms: -1").replace("fov: 45", "fov: 500")
                    .replace("name: ball", "name: ball\n    colour: 1"), encoding="utf-8")
    failure = reload_scene(app, path, out=lambda text: None)
    banner = failure.banner()
    assert not failure and failure.others == 2, banner
    assert banner.startswith(f"reload failed: {path}:2:14: timestep_ms: must be positive") and \
        "(and 2 more problems)" in banner, banner
