"""A long simulation says how far it is, and Ctrl-C stops it cleanly (issue 26's fourth fuzz
class: allowed step counts that take long)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

from conftest import ROOT

LONG = """
timestep_ms: 0.001
entities:
  - name: spray
    emitter: {count: 50, position: [0, 0, 0], speed: [1, 2], age: [0.5, 1], mass: 1}
    forces:
      - constant: [0, -10, 0]
"""


def test_a_long_simulation_prints_progress_after_2_s_and_ctrl_c_stops_it_cleanly(write_scene):
    """500,000 steps of 1 us: after about 2 s stderr says the simulated time, the share of the
    steps and the time left; SIGINT (Ctrl-C) then ends it with status 130, the CLI's one line
    and no traceback."""
    scene = write_scene(LONG)
    process = subprocess.Popen([sys.executable, "-m", "ecs_anim.cli", "inspect", str(scene), "--time", "0.5"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    started = time.monotonic()
    try:
        line = process.stderr.readline()  # the first progress line (stderr is a pipe: whole lines)
        waited = time.monotonic() - started
        assert line.startswith("simulating: t = "), line
        assert "of 0.5 s" in line and "of 500,000 steps" in line and "s left" in line, line
        process.send_signal(signal.SIGINT)
        rest = process.communicate(timeout=60)[1]
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert waited >= 2.0, f"progress must wait 2 s, it came after {waited:.2f} s"
    assert process.returncode == 130, (process.returncode, rest)
    assert "inspect: interrupted" in rest and "Traceback" not in rest, rest
