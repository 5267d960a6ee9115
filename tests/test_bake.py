"""Baked caches (ecs-anim bake): what they store against inspect's state, frames drawn from them
byte-identical to simulated ones on every shipped scene, a changed scene refused, an
interrupted bake resumed to the same bytes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import SCENES
from ecs_anim import App, gfx, inspect
from ecs_anim.offscreen import HeadlessRenderer, frame_times

zarr = pytest.importorskip("zarr", reason="caches need zarr: pip install -e '.[bake]'")
from ecs_anim.bake import Cache, CacheError, apply, bake  # noqa: E402

SIZE = (96, 64)


def scene(stem: str):
    return next(p for p in SCENES if p.stem == stem)


def arrays(path) -> dict:
    """Every array of a store by its path, as (dtype, shape, bytes), and the root attributes."""
    root = zarr.open_group(str(path), mode="r")
    out = {"attrs": dict(root.attrs)}
    for name, array in root.arrays():
        out[name] = (array.dtype.str, array.shape, array[...].tobytes())
    for name, group in root.groups():
        for sub, member in group.groups():
            for field, array in member.arrays():
                out[f"{name}/{sub}/{field}"] = (array.dtype.str, array.shape, array[...].tobytes())
    return out


def test_the_cache_holds_what_inspect_shows_at_each_frame(tmp_path):
    path = scene("showcase")
    times = frame_times(0.0, 1.0, 4)
    bake(App().load(path), tmp_path / "c.zarr", times, 4)
    cache = Cache(tmp_path / "c.zarr")
    assert cache.attrs["frames"] == 5 and cache.attrs["complete"]
    assert cache.attrs["timestep"] == pytest.approx(0.01) and cache.attrs["fps"] == 4
    app = App().load(path)
    for i, t in enumerate(times):
        app.advance_to(t)
        expected = inspect.state(app)["entities"]
        frame = cache.frame(cache.index(t))
        assert frame.time == pytest.approx(t)
        for k, name in enumerate(cache.entities):
            np.testing.assert_array_equal(frame.world[k], expected[name]["world"], err_msg=f"{name} world at {t}")
            if "particles" in expected[name]:
                for field in ("position", "velocity", "color", "age"):
                    np.testing.assert_array_equal(frame.particles[name][field], expected[name]["particles"][field])
            if "skin" in expected[name]:
                for field in ("positions", "normals"):
                    np.testing.assert_array_equal(frame.skins[name][field], expected[name]["skin"][field])
    assert set(cache.groups["particles"]) == {"fountain", "sparks"}
    assert len(cache.groups["skins"]) == 8
    # one frame per chunk along time, compressed
    world = cache.root["world"]
    assert world.chunks[0] == 1 and world.compressors


@pytest.mark.gl
@pytest.mark.parametrize("path", SCENES, ids=[p.stem for p in SCENES])
def test_frames_from_a_cache_are_the_simulated_frames(ctx, tmp_path, path):
    times = frame_times(0.5, 0.6, 10)  # two frames: snow's 30k instanced flakes take a second each
    bake(App().load(path), tmp_path / "c.zarr", times, 10)
    simulated = HeadlessRenderer(App().load(path), SIZE, ctx=ctx)
    from_cache_app = App().load(path)
    cache = Cache(tmp_path / "c.zarr")
    cache.check(from_cache_app)
    from_cache = HeadlessRenderer(from_cache_app, SIZE, ctx=ctx,
                                  seek=lambda t: apply(from_cache_app, cache.frame(cache.index(t))))
    for t in times:
        expected = simulated.frame(float(t))
        assert (expected != expected[0, 0]).any(), "the frame is empty: nothing to compare"
        got = from_cache.frame(float(t))
        assert got.tobytes() == expected.tobytes(), f"{path.stem} at t = {t:g}: the cached frame differs"
    simulated.release()
    from_cache.release()


def test_a_changed_scene_is_refused_with_both_hashes(tmp_path, cli):
    text = scene("bounce").read_text()
    path = tmp_path / "bounce.yaml"
    path.write_text(text)
    assert cli("bake", path, "--end", "0.2", "-o", tmp_path / "c.zarr").returncode == 0
    old = Cache(tmp_path / "c.zarr").attrs["scene_hash"]
    path.write_text(text.replace("seed:", "# edited\nseed:") if "seed:" in text else text + "\n# edited\n")
    import hashlib

    new = hashlib.sha256(path.read_bytes()).hexdigest()
    for args in (["render", path, "--cache", tmp_path / "c.zarr", "--time", "0.1", "-o", tmp_path / "f.png"],
                 ["inspect", path, "--cache", tmp_path / "c.zarr", "--time", "0.1"]):
        result = cli(*args)
        assert result.returncode == 2, result.stderr
        assert old in result.stderr and new in result.stderr, result.stderr
        assert "Traceback" not in result.stderr
    assert not (tmp_path / "f.png").exists()


def test_an_interrupted_bake_resumes_to_the_same_cache(tmp_path):
    path = scene("bat")  # particles and a moving collider: state a restart from 0 would not keep
    times = frame_times(0.0, 0.8, 15)
    bake(App().load(path), tmp_path / "whole.zarr", times, 15)

    def interrupt(i):
        if i == 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        bake(App().load(path), tmp_path / "part.zarr", times, 15, progress=interrupt, checkpoint_seconds=0)
    partial = Cache(tmp_path / "part.zarr")
    assert not partial.attrs["complete"] and partial.done == 7
    with pytest.raises(CacheError, match="not baked yet"):
        partial.index(times[8])
    result = bake(App().load(path), tmp_path / "part.zarr", times, 15)  # a new App, as a new process
    assert result.resumed_from == 7
    assert arrays(tmp_path / "part.zarr") == arrays(tmp_path / "whole.zarr")


def test_bake_and_inspect_from_the_command_line(tmp_path, cli):
    path = scene("skin_box")
    result = cli("bake", path, "--end", "0.5", "--fps", "10", "-o", tmp_path / "c.zarr")
    assert result.returncode == 0, result.stderr
    assert "6 frames at 10 fps" in result.stdout
    again = cli("bake", path, "--end", "0.5", "--fps", "10", "-o", tmp_path / "c.zarr")
    assert again.returncode == 0 and "already baked" in again.stdout
    other = cli("bake", path, "--end", "1", "--fps", "10", "-o", tmp_path / "c.zarr")
    assert other.returncode == 2 and "end 0.5 instead of 1.0" in other.stderr and "--force" in other.stderr
    shown = json.loads(cli("inspect", path, "--cache", tmp_path / "c.zarr", "--time", "0.3", "--json").stdout)
    simulated = json.loads(cli("inspect", path, "--time", "0.3", "--json").stdout)
    assert shown["frame"] == 3 and shown["cache"]["fps"] == 10
    for name, fields in shown["entities"].items():
        assert fields["world"] == simulated["entities"][name]["world"]
    assert shown["entities"]["body"]["skin"]["positions"] == simulated["entities"]["body"]["skin"]["positions"]
    missing = cli("inspect", path, "--cache", tmp_path / "c.zarr", "--time", "0.25")
    assert missing.returncode == 2 and "no frame at t = 0.25 s" in missing.stderr and "0 to 0.5 s at 10 fps" in missing.stderr
    (tmp_path / "notes").mkdir()
    refused = cli("bake", path, "--end", "0.5", "-o", tmp_path / "notes")
    assert refused.returncode == 2 and "not an ecs-anim cache" in refused.stderr and (tmp_path / "notes").is_dir()


@pytest.mark.slow
def test_a_bake_stopped_by_sigterm_resumes_from_the_command_line(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from conftest import ROOT

    path = scene("bat")
    command = [sys.executable, "-m", "ecs_anim.cli", "bake", str(path), "--end", "30", "-o"]
    job = subprocess.Popen([*command, str(tmp_path / "part.zarr")], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    checkpoint = tmp_path / "part.zarr" / "checkpoint.pickle"
    deadline = time.monotonic() + 120
    while not checkpoint.exists() and job.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert checkpoint.exists(), "no checkpoint was written"
    job.send_signal(signal.SIGTERM)
    _, err = job.communicate(timeout=60)
    assert job.returncode == 130 and "run the same command again to resume" in err, err
    assert not Cache(tmp_path / "part.zarr").attrs["complete"]
    resumed = subprocess.run([*command, str(tmp_path / "part.zarr")], cwd=ROOT, capture_output=True, text=True)
    assert resumed.returncode == 0 and "resumed at frame" in resumed.stdout, resumed.stderr
    whole = subprocess.run([*command, str(tmp_path / "whole.zarr")], cwd=ROOT, capture_output=True, text=True)
    assert whole.returncode == 0, whole.stderr
    assert arrays(tmp_path / "part.zarr") == arrays(tmp_path / "whole.zarr")
