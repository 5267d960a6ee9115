"""End to end: ``ecs-anim play`` in a real window under Xvfb, driven by real key presses
(xdotool), checked through the window title and the state file written on exit."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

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
    read_end, write_end = os.pipe()
    # -displayfd: Xvfb picks a free display number and writes it to the pipe when ready
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write_end), "-screen", "0", "800x600x24", "-nolisten", "tcp"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, pass_fds=(write_end,))
    os.close(write_end)
    with os.fdopen(read_end) as pipe:
        number = pipe.readline().strip()
    if not number:
        server.kill()
        pytest.skip("Xvfb did not start")
    env = {**os.environ, "DISPLAY": f":{number}"}
    yield env
    server.terminate()
    server.wait(timeout=10)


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


def _play_command(scene, state):
    return [sys.executable, "-m", "ecs_anim.cli", "play", str(scene), "--size", "320x240", "--state-file", str(state)]


def test_play_under_xvfb_with_real_key_presses(display, tmp_path):
    scene = tmp_path / "scene.yaml"
    scene.write_text(SCENE, encoding="utf-8")
    state = tmp_path / "state.json"
    proc = subprocess.Popen(_play_command(scene, state), env=display, cwd=tmp_path,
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
