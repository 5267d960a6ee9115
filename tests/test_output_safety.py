"""Outputs: every documented video format, names the OS refuses, the scene never written through a
hard link, an interrupted render leaving nothing partial (issue 12)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import types

import numpy as np
import pytest

from conftest import ROOT
from ecs_anim.systems.render.offscreen import VIDEO_SUFFIXES

RED_BOX = """
camera: {eye: [0, 0, 3], target: [0, 0, 0], fov: 60}
entities:
  - name: box
    mesh: {primitive: box, size: [3, 3, 3]}
    material: {color: [1, 0, 0], shininess: 0}
"""


def _no_traceback(result):
    assert "Traceback" not in result.stderr, result.stderr


def _leftovers(folder, keep=()):
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


@pytest.mark.gl
@pytest.mark.parametrize("suffix", VIDEO_SUFFIXES)
def test_every_documented_video_format_is_written_and_decodes_to_the_scene(suffix, write_scene, cli, tmp_path):
    import imageio_ffmpeg

    scene = write_scene(RED_BOX)
    clip = tmp_path / f"clip{suffix}"
    result = cli("render", scene, "--end", "0.3", "--fps", "10", "--size", "48x32", "-o", clip)
    assert result.returncode == 0, result.stderr
    reader = imageio_ffmpeg.read_frames(str(clip))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(meta["size"][1], meta["size"][0], 3) for f in reader]
    assert tuple(meta["size"]) == (48, 32), f"{suffix}: decoded size {meta['size']}"
    assert len(frames) == 4, f"{suffix}: t = 0, 0.1, 0.2, 0.3 s are 4 frames, decoded {len(frames)}"
    r, g, b = frames[-1][12:20, 20:28].reshape(-1, 3).mean(axis=0)
    assert r > 100 and r > 2 * g and r > 2 * b, f"{suffix}: the box fills the centre and is red, got {r, g, b}"
    assert _leftovers(tmp_path) == ["clip" + suffix, "scene.yaml"], "no temporary file may remain"


@pytest.mark.parametrize("output, args, phrase", [
    ("frames_%c.png", ("--end", "0.1"), "contains a NUL byte"),
    ("x" * 300 + ".png", (), "file names may have at most 255"),
    ("/proc/state.png", (), "is not writable"),
    ("/dev/null", (), "one frame is written as PNG"),
], ids=["nul", "name_too_long", "unwritable_folder", "device"])
def test_output_names_the_os_refuses_are_one_clear_line(output, args, phrase, write_scene, cli):
    scene = write_scene(RED_BOX)
    result = cli("render", scene, *args, "-o", output)
    _no_traceback(result)
    assert result.returncode == 2 and phrase in result.stderr, result.stderr


@pytest.mark.parametrize("name, args", [("out.png", ()), ("out.mp4", ("--end", "0.1"))])
def test_an_output_that_is_a_hard_link_to_the_scene_is_refused(name, args, write_scene, cli, tmp_path):
    scene = write_scene(RED_BOX)
    before = scene.read_bytes()
    os.link(scene, tmp_path / name)
    result = cli("render", scene, *args, "--size", "32x32", "-o", tmp_path / name)
    _no_traceback(result)
    assert result.returncode == 2 and "is the scene file itself" in result.stderr, result.stderr
    assert scene.read_bytes() == before, "the scene must not be written through the link"


def test_play_refuses_a_state_file_that_is_a_hard_link_to_the_scene(write_scene, cli, tmp_path):
    scene = write_scene(RED_BOX)
    before = scene.read_bytes()
    os.link(scene, tmp_path / "state.json")
    result = cli("play", scene, "--state-file", tmp_path / "state.json")
    assert result.returncode == 2 and "is the scene file itself" in result.stderr, result.stderr
    assert scene.read_bytes() == before


def test_play_refuses_an_unwritable_state_file_folder_before_opening_a_window(write_scene, cli):
    result = cli("play", write_scene(RED_BOX), "--state-file", "/proc/state.json")
    _no_traceback(result)
    assert result.returncode == 2 and "is not writable" in result.stderr, result.stderr


def test_a_state_file_whose_folder_went_away_during_play_is_one_line(tmp_path, monkeypatch, capsys, write_scene):
    from ecs_anim.systems.render import viewer

    write_state = viewer.Viewer.write_state
    folder = tmp_path / "gone"
    folder.mkdir()
    args = types.SimpleNamespace(scene=str(write_scene(RED_BOX)), state_file=str(folder / "state.json"), size=None)

    class Closing:  # the viewer as play_command sees it: it runs, the folder is removed, the window closes
        def __init__(self, app, scene, size, *, state_file, **options):
            self.state_file, self.controls = state_file, types.SimpleNamespace(state=lambda: {"time": 0})

        def run(self):
            folder.rmdir()
            write_state(self)

    monkeypatch.setattr(viewer, "Viewer", Closing)
    monkeypatch.setenv("DISPLAY", ":0")
    assert viewer.play_command(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write --state-file" in err and "No such file or directory" in err, err


def test_a_state_file_replaces_a_hard_link_instead_of_writing_through_it(tmp_path):
    from ecs_anim.output import write_text

    other = tmp_path / "other.yaml"
    other.write_text("keep me\n")
    os.link(other, tmp_path / "state.json")
    write_text(tmp_path / "state.json", '{"time": 0}')
    assert other.read_text() == "keep me\n" and (tmp_path / "state.json").read_text() == '{"time": 0}'


def _render_then_interrupt(scene, output, sig, tmp_path):
    """Start a long range render, wait until frames are being written, send ``sig``."""
    process = subprocess.Popen([sys.executable, "-m", "ecs_anim.cli", "render", str(scene), "--end", "600",
                                "--size", "64x64", "-o", str(output)], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    seen = ""
    deadline = time.monotonic() + 60
    while "frame/s" not in seen and time.monotonic() < deadline:  # tqdm's progress: frames are written
        seen += process.stderr.read(64)
    time.sleep(0.5)
    process.send_signal(sig)
    try:
        err = process.stderr.read()
        status = process.wait(timeout=60)
    finally:
        process.kill()
    return status, (seen + err).split("\r")[-1]


@pytest.mark.gl
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl_c", "sigterm"])
@pytest.mark.parametrize("output", ["clip.mp4", "frames_%04d.png"])
def test_an_interrupted_render_leaves_no_partial_output_and_exits_130(sig, output, write_scene, tmp_path):
    scene = write_scene(RED_BOX)
    before = scene.read_bytes()
    (tmp_path / "clip.mp4").write_bytes(b"the clip of yesterday")
    status, last = _render_then_interrupt(scene, tmp_path / output, sig, tmp_path)
    assert status == 130, f"exit {status}: {last}"
    lines = [line for line in last.splitlines() if line.strip() and "frame/s" not in line]
    assert lines == ["render: interrupted; no partial output was left"], last
    assert _leftovers(tmp_path) == ["clip.mp4", "scene.yaml"], "no partial file or frame may remain"
    assert (tmp_path / "clip.mp4").read_bytes() == b"the clip of yesterday", "an earlier output stays as it was"
    assert scene.read_bytes() == before


@pytest.mark.gl
def test_an_ffmpeg_failure_is_one_line_and_leaves_no_file(write_scene, tmp_path, monkeypatch, capsys):
    from ecs_anim import cli

    from ecs_anim.systems.render import offscreen

    broken = dict(offscreen.VIDEO_FORMATS, **{".mp4": {"codec": "no_such_codec", "pix_fmt_out": "yuv420p", "quality": None}})
    monkeypatch.setattr(offscreen, "VIDEO_FORMATS", broken)  # an encoder this ffmpeg lacks
    scene = write_scene(RED_BOX)
    assert cli.main(["render", str(scene), "--end", "0.2", "--size", "32x32", "-o", str(tmp_path / "clip.mp4")]) == 2
    lines = [line for line in capsys.readouterr().err.replace("\r", "\n").splitlines() if "frame" not in line and line]
    assert lines == [f"render: cannot write {str(tmp_path / 'clip.mp4')!r}: ffmpeg stopped encoding .mp4 with "
                     f"no_such_codec ([Errno 32] Broken pipe); nothing was written"] or (
        len(lines) == 1 and "ffmpeg" in lines[0] and "no_such_codec" in lines[0]), lines
    assert _leftovers(tmp_path) == ["scene.yaml"], "no 0-byte or partial clip may remain"
