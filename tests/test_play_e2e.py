"""End to end: ``ecs-anim play`` in a real window under Xvfb, driven by real key presses
(xdotool), checked through the window title, the state file written on exit and the
window's pixels as the X server holds them (xwd)."""

from __future__ import annotations

import json
import os
import re
import shutil
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = [pytest.mark.e2e, pytest.mark.gl]

SCENE = """
timestep_ms: 10
camera: {eye: [0, 1, 6], target: [0, 0.5, 0], fov: 45}
entities:
  - name: ball
    mesh: {primitive: sphere, radius: 0.5}
    variation:
      translation: {times: [0, 2], points: [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 0, 0]]}
"""


@pytest.fixture
def display():
    if not (shutil.which("Xvfb") and shutil.which("xdotool")):
        pytest.skip("needs Xvfb and xdotool (apt-get install xvfb xdotool)")
    server = start_xvfb()
    number = server.display
    if not number:
        server.kill()
        pytest.skip("Xvfb did not start")
    env = {**os.environ, "DISPLAY": f":{number}"}
    yield env
    server.terminate()
    server.wait(timeout=10)


XVFB = ["Xvfb", "-screen", "0", "800x600x24", "-nolisten", "tcp", "-noreset"]
"""-noreset: by default an X server resets when its last client disconnects, and a client that
connects during the reset is refused. Before the play window exists, the only clients are the
tests' short xdotool calls, so each one ending reset the server, and a play process opening its
display at that moment failed with pyglet's NoSuchDisplayException (the flaky
test_timeline_drag_scrubs: under load the reset is slow and the window is slow to appear).
test_the_display_survives_its_clients_coming_and_going shows it."""


def start_xvfb(args=XVFB) -> subprocess.Popen:
    """Xvfb on a free display: -displayfd makes it pick the number (no two servers take the same
    one, unlike a number chosen here) and write it to the pipe once it accepts connections;
    ``.display`` is that number ("" when it did not start)."""
    read_end, write_end = os.pipe()
    server = subprocess.Popen([args[0], "-displayfd", str(write_end), *args[1:]],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, pass_fds=(write_end,))
    os.close(write_end)
    with os.fdopen(read_end) as pipe:
        server.display = pipe.readline().strip()
    return server


def _xdo(env, *args) -> str:
    return subprocess.run(["xdotool", *args], env=env, capture_output=True, text=True, timeout=20).stdout.strip()


def _title(env, window) -> str:
    return _xdo(env, "getwindowname", window)


def _wait_title(env, window, pattern, timeout=20.0) -> str:
    deadline = time.monotonic() + timeout
    title = ""
    while time.monotonic() < deadline:
        title = _title(env, window)
        if re.search(pattern, title):
            return title
        time.sleep(0.05)
    raise AssertionError(f"window title never matched {pattern!r}; last: {title!r}")


def _play_command(scene, state, *extra, size="320x240"):
    return [sys.executable, "-m", "ecs_anim.cli", "play", str(scene), "--size", size, "--state-file", str(state),
            *extra]


def _grab(env, window) -> np.ndarray:
    """The window's pixels as the X server has them: (h, w, 3) uint8, read from xwd's dump
    (big-endian header, then the colour map, then 32-bit ZPixmap rows)."""
    if not shutil.which("xwd"):
        pytest.skip("needs xwd (apt-get install x11-apps) to read the window's pixels")
    data = subprocess.run(["xwd", "-silent", "-id", window], env=env, capture_output=True, timeout=20).stdout
    header = struct.unpack(">25I", data[:100])
    header_size, width, height, bits, bytes_per_line, ncolors = (header[0], header[4], header[5], header[11],
                                                                 header[12], header[19])
    assert bits == 32, f"expected a 32-bit visual, xwd says {bits}"
    start = header_size + 12 * ncolors
    rows = np.frombuffer(data[start:start + bytes_per_line * height], np.uint8).reshape(height, bytes_per_line)
    pixels = rows[:, :width * 4].reshape(height, width, 4)
    byte_order = header[7]  # 0: LSBFirst, the pixel bytes are B, G, R, x
    return pixels[..., [2, 1, 0]] if byte_order == 0 else pixels[..., [1, 2, 3]]


class Play:
    """A running ``ecs-anim play`` under Xvfb: its window id and helpers to drive it."""

    def __init__(self, env, tmp_path, scene_text, *extra, size="320x240"):
        self.env = env
        self.scene = tmp_path / "scene.yaml"
        self.scene.write_text(scene_text, encoding="utf-8")
        self.state = tmp_path / "state.json"
        self.proc = subprocess.Popen(_play_command(self.scene, self.state, *extra, size=size), env=env, cwd=tmp_path,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.window = ""
        deadline = time.monotonic() + 60
        while not self.window and time.monotonic() < deadline:
            if self.proc.poll() is not None:
                pytest.fail(f"play exited early ({self.proc.returncode}):\n{self.proc.stdout.read()}")
            self.window = _xdo(env, "search", "--name", "^ecs-anim - ").split("\n")[0]
            time.sleep(0.1)
        assert self.window, "no ecs-anim window appeared"
        _wait_title(env, self.window, r"t = ")
        _xdo(env, "mousemove", "--window", self.window, "100", "100")
        _xdo(env, "windowfocus", "--sync", self.window)

    def key(self, *names) -> None:
        _xdo(self.env, "key", "--window", self.window, *names)

    def title(self, pattern, timeout=20.0) -> str:
        return _wait_title(self.env, self.window, pattern, timeout)

    def grab(self) -> np.ndarray:
        time.sleep(0.3)  # a few frames, so what was asked for is drawn
        return _grab(self.env, self.window)

    def quit(self) -> dict:
        """Esc, wait for the exit, return the state file."""
        self.key("Escape")
        self.proc.wait(timeout=30)
        output = self.proc.stdout.read()
        assert self.proc.returncode == 0, output
        return json.loads(self.state.read_text())

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def play(display, tmp_path):
    started = []

    def start(scene_text=SCENE, *extra, size="320x240"):
        started.append(Play(display, tmp_path, scene_text, *extra, size=size))
        return started[-1]

    yield start
    for p in started:
        p.close()


def test_the_display_survives_its_clients_coming_and_going():
    """What broke test_timeline_drag_scrubs now and then (NoSuchDisplayException in a full run):
    an X server resets when its last client leaves, and refuses connections while it does. The
    reset is seen for certain in the root window's name, which it clears: set by one client,
    it must still be there for the next. Then short-lived clients (the tests' xdotool calls)
    come and go while another opens the display: no connection may be refused."""
    import ctypes
    import ctypes.util
    import threading

    if not (shutil.which("Xvfb") and shutil.which("xdotool")) or not ctypes.util.find_library("X11"):
        pytest.skip("needs Xvfb, xdotool and libX11")
    x11 = ctypes.CDLL(ctypes.util.find_library("X11"))
    x11.XOpenDisplay.restype, x11.XOpenDisplay.argtypes = ctypes.c_void_p, [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    x11.XDefaultRootWindow.restype, x11.XDefaultRootWindow.argtypes = ctypes.c_ulong, [ctypes.c_void_p]
    x11.XStoreName.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_char_p]
    x11.XFetchName.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.POINTER(ctypes.c_char_p)]
    server = start_xvfb()
    try:
        assert server.display, "Xvfb did not start"
        name = f":{server.display}".encode()
        first = x11.XOpenDisplay(name)
        x11.XStoreName(first, x11.XDefaultRootWindow(first), b"kept")
        x11.XCloseDisplay(first)  # the last client leaves
        time.sleep(0.5)
        second = x11.XOpenDisplay(name)
        assert second, "the display refused a client after its last one left"
        kept = ctypes.c_char_p()
        x11.XFetchName(second, x11.XDefaultRootWindow(second), ctypes.byref(kept))
        x11.XCloseDisplay(second)
        assert kept.value == b"kept", "the X server reset when its last client left (start Xvfb with -noreset)"

        env = {**os.environ, "DISPLAY": f":{server.display}"}
        done = threading.Event()

        def churn():
            while not done.is_set():
                _xdo(env, "search", "--name", "^ecs-anim - ")

        thread = threading.Thread(target=churn)
        thread.start()
        opened = failed = 0
        deadline = time.monotonic() + 1.5
        try:
            while time.monotonic() < deadline:
                handle = x11.XOpenDisplay(name)
                opened += 1
                if handle:
                    x11.XCloseDisplay(handle)
                else:
                    failed += 1
                time.sleep(0.003)
        finally:
            done.set()
            thread.join()
        assert failed == 0, f"{failed} of {opened} connections were refused while clients came and went"
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_play_under_xvfb_with_real_key_presses(display, tmp_path):
    scene = tmp_path / "scene.yaml"
    scene.write_text(SCENE, encoding="utf-8")
    state = tmp_path / "state.json"
    proc = subprocess.Popen(_play_command(scene, state, "--paused"), env=display, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        window = ""
        deadline = time.monotonic() + 60
        while not window and time.monotonic() < deadline:
            if proc.poll() is not None:
                pytest.fail(f"play exited early ({proc.returncode}):\n{proc.stdout.read()}")
            window = _xdo(display, "search", "--name", "^ecs-anim - ").split("\n")[0]
            time.sleep(0.1)
        assert window, "no ecs-anim window appeared"
        _wait_title(display, window, r"t = 0\.000 s .*timestep 10 ms.* paused")
        _xdo(display, "mousemove", "--window", window, "100", "100")
        _xdo(display, "windowfocus", "--sync", window)

        _xdo(display, "key", "space")  # play
        _wait_title(display, window, r"playing")
        time.sleep(0.4)
        _xdo(display, "key", "space")  # pause
        title = _wait_title(display, window, r"paused")
        played = float(re.search(r"t = ([0-9.]+) s", title).group(1))
        assert played > 0, f"playing for 0.4 s left time at {played}"

        _xdo(display, "key", "r")  # restart
        _wait_title(display, window, r"t = 0\.000 s .*paused")
        _xdo(display, "key", "Right")  # one 10 ms step
        _wait_title(display, window, r"t = 0\.010 s .*timestep 10 ms")
        _xdo(display, "key", "plus")  # 10 -> 50 ms
        _wait_title(display, window, r"timestep 50 ms")
        _xdo(display, "key", "Right")  # one 50 ms step
        _wait_title(display, window, r"t = 0\.060 s .*timestep 50 ms.* paused")
        _xdo(display, "key", "Escape")
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    output = proc.stdout.read()
    assert proc.returncode == 0, output
    recorded = json.loads(state.read_text())
    assert recorded["timestep_ms"] == pytest.approx(50)
    assert recorded["steps"] == 2 and recorded["time"] == pytest.approx(0.06)
    assert recorded["playing"] is False


@pytest.mark.slow  # a window each, 5 to 15 s on a busy machine: the default run keeps three
def test_play_starts_playing_unless_paused(play):
    p = play()
    p.title(r"playing")
    time.sleep(0.3)
    recorded = p.quit()
    assert recorded["playing"] and recorded["time"] > 0, f"without --paused the window plays: {recorded}"


@pytest.mark.slow  # a window each, 5 to 15 s on a busy machine: the default run keeps three
def test_shift_equal_five_times_changes_the_timestep_five_times(play):
    p = play(SCENE, "--paused")
    p.title(r"timestep 10 ms")
    seen = []
    for expected in (50, 100, 500, 1000, 1):  # the cycle after 10 ms
        p.key("shift+equal")
        title = p.title(rf"timestep {expected} ms", timeout=10)
        seen.append(int(re.search(r"timestep (\d+) ms", title).group(1)))
    p.key("KP_Add")
    p.title(r"timestep 5 ms", timeout=10)
    p.key("minus")
    p.title(r"timestep 1 ms", timeout=10)
    assert seen == [50, 100, 500, 1000, 1]
    assert p.quit()["timestep_ms"] == pytest.approx(1)


@pytest.mark.slow  # a window each, 5 to 15 s on a busy machine: the default run keeps three
def test_brackets_change_the_speed_not_the_timestep(play):
    p = play(SCENE, "--paused")
    p.key("bracketright")
    p.title(r"speed 2x")
    p.key("bracketright", "bracketright", "bracketright")  # 4x is the top
    p.title(r"speed 4x")
    p.key("bracketleft")
    p.title(r"speed 2x")
    recorded = p.quit()
    assert recorded["speed"] == 2.0 and recorded["timestep_ms"] == pytest.approx(10), recorded


def _fresh_digest(scene, time_s):
    from ecs_anim import App
    from ecs_anim.systems.render.timeline import world_digest

    app = App().load(scene)
    app.advance_to(time_s)
    return world_digest(app)


PARTICLE_SCENE = """
seed: 3
timestep_ms: 10
duration: 4
camera: {eye: [0, 2, 8], target: [0, 1, 0], fov: 45}
entities:
  - name: ground
    collider: {plane: {point: [0, 0, 0], normal: [0, 1, 0]}, restitution: 0.4}
  - name: fountain
    emitter: {count: 400, shape: box, size: [0.1, 0, 0.1], position: [0, 0.2, 0], velocity: [0, 4, 0], speed: [0, 1], age: [0.2, 2], mass: 1}
    forces: [{constant: [0, -9.8, 0]}]
"""


@pytest.mark.slow  # a window each, 5 to 15 s on a busy machine: the default run keeps three
def test_left_after_steps_equals_a_fresh_run_one_step_earlier(play):
    p = play(PARTICLE_SCENE, "--paused")
    for _ in range(7):
        p.key("Right")
    p.title(r"t = 0\.070 s")
    p.key("Left")
    p.title(r"t = 0\.060 s")
    recorded = p.quit()
    assert recorded["steps"] == 6
    assert recorded["digest"] == _fresh_digest(p.scene, 0.06), "Left must give a fresh run's state, bit for bit"


@pytest.mark.slow  # a window each, 5 to 15 s on a busy machine: the default run keeps three
def test_home_end_and_a_timeline_click_land_where_expected(play):
    p = play(PARTICLE_SCENE, "--paused", size="400x300")
    p.key("End")
    p.title(r"t = 4\.000 s")
    p.key("Home")
    p.title(r"t = 0\.000 s")
    # the bar runs from x = 8 to 392 (8 px margins) at 300 - 8 - 18/2 = 283: x = 200 is t = 2 s
    _xdo(p.env, "mousemove", "--window", p.window, "200", "283")
    _xdo(p.env, "click", "1")
    title = p.title(r"t = 1\.9|t = 2\.0")
    recorded = p.quit()
    expected = (200 - 8) / 384 * 4
    assert abs(recorded["time"] - expected) <= 0.011, f"clicked at t = {expected:.3f} s, got {recorded['time']} ({title})"
    assert not recorded["playing"], "a scrub keeps the play state (paused)"
    assert recorded["digest"] == _fresh_digest(p.scene, recorded["time"]), "a scrub gives a fresh run's state"


def test_timeline_drag_scrubs(play):
    p = play(PARTICLE_SCENE, "--paused", size="400x300")
    _xdo(p.env, "mousemove", "--window", p.window, "104", "283")
    _xdo(p.env, "mousedown", "1")
    p.title(r"t = 1\.0")
    _xdo(p.env, "mousemove", "--window", p.window, "296", "283")
    p.title(r"t = 3\.0")
    _xdo(p.env, "mouseup", "1")
    recorded = p.quit()
    assert recorded["time"] == pytest.approx(3.0, abs=0.011)


@pytest.mark.slow  # a window each, 5 to 15 s on a busy machine: the default run keeps three
def test_overlay_key_map_and_reload_banner_are_drawn(play):
    p = play(SCENE, "--paused", size="480x320")
    p.title(r"paused")
    shown = p.grab().astype(int)
    from ecs_anim import App
    from ecs_anim.systems.render.offscreen import HeadlessRenderer

    app = App().load(p.scene)
    bare = HeadlessRenderer(app, (480, 320)).frame().astype(int)
    assert shown.shape == bare.shape
    panel = np.abs(shown[8:60, 8:200] - bare[8:60, 8:200]).max(axis=2)
    assert (panel > 60).mean() > 0.05, "the status panel (top left) is not on screen"
    scene_part = np.abs(shown[120:200, 200:280] - bare[120:200, 200:280]).max()
    assert scene_part <= 8, "away from the overlay the window shows the scene as render draws it"

    right = (slice(40, 200), slice(300, 470))
    before = shown[right]
    p.key("h")
    with_keys = p.grab().astype(int)
    if os.environ.get("ECS_ANIM_E2E_IMAGES"):  # look at what the window showed
        from PIL import Image

        Image.fromarray(with_keys.astype(np.uint8)).save(os.environ["ECS_ANIM_E2E_IMAGES"])
    assert (np.abs(with_keys[right] - before).max(axis=2) > 60).mean() > 0.02, "H shows no key map"
    p.key("h")

    banner = (slice(262, 284), slice(100, 380))  # just above the timeline bar (top 294)
    good = p.grab().astype(int)[banner]
    text = p.scene.read_text()
    p.scene.write_text(text.replace("timestep_ms: 10", "timestep_ms: [10"), encoding="utf-8")
    deadline = time.monotonic() + 10
    red = 0.0
    while time.monotonic() < deadline and red < 0.3:
        region = p.grab().astype(int)[banner]
        red = ((region[..., 0] > 100) & (region[..., 1] < 60)).mean()
    assert red >= 0.3, "a broken reload shows no red banner"
    p.scene.write_text(text, encoding="utf-8")
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and red > 0.0:
        region = p.grab().astype(int)[banner]
        red = ((region[..., 0] > 100) & (region[..., 1] < 60)).mean()
    assert red == 0.0 and np.abs(region - good).max() <= 8, "the banner stays after the file is fixed"
    assert p.quit()["reload_error"] is None
