"""render --workers / --scheduler: frames drawn by Dask worker processes, each with its own EGL
context, are byte-identical to the serial render and come back in order; a real LocalCluster
(2 worker processes, local only) is reached through --scheduler like a farm would be."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from conftest import SCENES
from ecs_anim import App
from ecs_anim.systems.render.offscreen import HeadlessRenderer, frame_times

distributed = pytest.importorskip("dask.distributed", reason="parallel rendering needs dask[distributed]: pip install -e '.[bake]'")
pytest.importorskip("zarr", reason="parallel rendering renders from a cache: pip install -e '.[bake]'")
from ecs_anim.systems.bake.parallel import ParallelRenderer  # noqa: E402

pytestmark = pytest.mark.gl
SIZE = (96, 64)


@pytest.fixture(scope="module")
def cluster():
    """A real Dask cluster of 2 worker processes on this machine (no network beyond loopback)."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1", silence_logs=40) as local:
        yield local


def serial(ctx, path, times, size=SIZE):
    renderer = HeadlessRenderer(App().load(path), size, ctx=ctx)
    frames = [renderer.frame(float(t)) for t in times]
    renderer.release()
    return frames


@pytest.mark.parametrize("path", [pytest.param(p, id=p.stem, marks=() if p.stem == "showcase" else pytest.mark.slow)
                                  for p in SCENES])  # showcase has every feature; the others with -m slow
def test_two_workers_draw_the_serial_frames(ctx, cluster, tmp_path, path):
    times = frame_times(0.5, 0.6, 10)  # two frames: snow's 30k instanced flakes take a second each
    expected = serial(ctx, path, times)
    renderer = ParallelRenderer(App().load(path), times, SIZE, "solid", scheduler=cluster.scheduler_address,
                                fps=10, scratch=tmp_path)
    try:
        for t, frame in zip(times, expected):
            got = renderer.frame(float(t))
            assert got.tobytes() == frame.tobytes(), f"{path.stem} at t = {t:g}: the workers' frame differs"
    finally:
        renderer.release()
    assert not any(tmp_path.iterdir()), "the temporary cache was left behind"


@pytest.mark.slow  # six frames through the CLI on the cluster: 25 s on a busy machine
def test_scheduler_option_renders_numbered_frames_on_the_cluster(ctx, cluster, tmp_path, cli):
    path = next(p for p in SCENES if p.stem == "showcase")
    times = frame_times(0.0, 0.5, 10)
    result = cli("render", path, "--end", "0.5", "--fps", "10", "--size", "96x64", "--scheduler",
                 cluster.scheduler_address, "-o", tmp_path / "f_%02d.png")
    assert result.returncode == 0, result.stderr
    seen = set()
    for i, frame in enumerate(serial(ctx, path, times)):
        pixels = np.asarray(Image.open(tmp_path / f"f_{i:02d}.png").convert("RGB"))
        assert pixels.tobytes() == frame.tobytes(), f"frame {i} differs from the serial render"
        seen.add(pixels.tobytes())
    assert len(seen) == len(times), "frames repeat: they are not the clip's frames in order"
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"f_{i:02d}.png" for i in range(len(times))]


@pytest.mark.slow  # four spawned worker processes: about 30 s on a quiet 2-core machine, minutes on a busy one
def test_four_local_workers_from_a_cache_give_the_serial_frames(ctx, tmp_path, cli):
    path = next(p for p in SCENES if p.stem == "bat")
    assert cli("bake", path, "--end", "0.7", "--fps", "10", "-o", tmp_path / "c.zarr").returncode == 0
    result = cli("render", path, "--cache", tmp_path / "c.zarr", "--workers", "4", "--size", "96x64",
                 "-o", tmp_path / "f_%02d.png", timeout=600)
    assert result.returncode == 0, result.stderr
    for i, frame in enumerate(serial(ctx, path, frame_times(0.0, 0.7, 10))):
        pixels = np.asarray(Image.open(tmp_path / f"f_{i:02d}.png").convert("RGB"))
        assert pixels.tobytes() == frame.tobytes(), f"frame {i} differs from the serial render"


def test_workers_and_scheduler_together_are_refused(tmp_path, cli):
    path = next(p for p in SCENES if p.stem == "bounce")
    result = cli("render", path, "--end", "1", "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786",
                 "-o", tmp_path / "clip.mp4")
    assert result.returncode == 2 and "not both" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "clip.mp4").exists()


def test_workers_draw_with_the_samples_and_shadows_asked_for(ctx, cluster, tmp_path):
    """--samples 0 --no-shadows on the workers gives the serial frame made with the same options,
    which differs from the default (4 samples, shadows): the options reach the workers."""
    path = next(p for p in SCENES if p.stem == "bounce")
    times = frame_times(0.5, 0.5, 10)
    plain = HeadlessRenderer(App().load(path), SIZE, ctx=ctx, samples=0, shadows=False)
    expected = plain.frame(0.5)
    plain.release()
    default = serial(ctx, path, times)[0]
    assert expected.tobytes() != default.tobytes(), "the test needs options that change the picture"
    renderer = ParallelRenderer(App().load(path), times, SIZE, "solid", scheduler=cluster.scheduler_address,
                                fps=10, scratch=tmp_path, samples=0, shadows=False)
    try:
        assert renderer.frame(0.5).tobytes() == expected.tobytes(), "the workers ignored --samples / --no-shadows"
    finally:
        renderer.release()


def test_overlay_with_workers_is_refused(tmp_path, cli):
    result = cli("render", SCENES[0], "--end", "0.2", "--workers", "2", "--overlay", "-o", tmp_path / "c.mp4")
    assert result.returncode == 2 and "--overlay" in result.stderr, result.stderr
    assert not any(tmp_path.iterdir())
