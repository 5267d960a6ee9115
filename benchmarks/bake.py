"""Bake and parallel-render benchmark: bake throughput against the bare simulation, the speed-up
of 2 Dask workers over 1 on a long clip, and how bake and render times grow with the clip.

    .venv/bin/python benchmarks/bake.py [--clip 10] [--fps 30] [--size 960x540] [--repeats 2]
        [--bake-clip 3] [--scenes fountain_100k showcase]

1. Bake throughput per scene: frames per second of ``ecs_anim.systems.bake.cache.bake`` and MB stored per
   frame, against the same frames simulated without storing them (``advance_to`` each frame
   time) in the same run: the ratio is what storing costs.
2. Workers (showcase, a clip of --clip seconds at --fps, drawn from one cache baked first):
   the serial render from the cache in this process, then ``ParallelRenderer`` on a local
   cluster of 1 and of 2 workers, interleaved, --repeats times; medians. The clusters are
   started once (their start, with the workers loading the scene and opening EGL, is timed and
   printed apart: ``render --workers`` pays it once per command), so the runs time the frames.
   Once with llvmpipe's default threads (one per core in every process) and, unless
   --no-single-thread, once with LP_NUM_THREADS=1 (one core per worker, as a farm runs one
   render per core).
3. Clip length: bake time and the 2-worker frames for a quarter, half and all of the clip.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def bake_throughput(stem: str, seconds: float, fps: float, scratch: Path) -> None:
    from ecs_anim import App
    from ecs_anim.systems.bake.cache import bake
    from ecs_anim.systems.render.offscreen import frame_times

    path = ROOT / "scenes" / f"{stem}.yaml"
    times = frame_times(0.0, seconds, fps)
    app = App().load(path)
    start = time.perf_counter()
    for t in times:
        app.advance_to(float(t))
    simulate = time.perf_counter() - start
    app = App().load(path)
    start = time.perf_counter()
    result = bake(app, scratch / f"{stem}.zarr", times, fps)
    baked = time.perf_counter() - start
    print(f"bake {stem}: {len(times)} frames in {baked:.2f} s = {len(times) / baked:.1f} frames/s, "
          f"{result.nbytes / len(times) / 1e6:.2f} MB per frame; simulation alone {len(times) / simulate:.1f} frames/s; "
          f"ratio bake / simulation {baked / simulate:.2f}x")
    shutil.rmtree(scratch / f"{stem}.zarr")


def serial_from_cache(scene: Path, cache: Path, times, size) -> float:
    from ecs_anim import App
    from ecs_anim.systems.bake.cache import Cache, apply
    from ecs_anim.systems.render.offscreen import HeadlessRenderer

    start = time.perf_counter()
    app = App().load(scene)
    opened = Cache(cache)
    renderer = HeadlessRenderer(app, size, seek=lambda t: apply(app, opened.frame(opened.index(t))))
    for t in times:
        renderer.frame(float(t))
    renderer.release()
    return time.perf_counter() - start


def start_cluster(workers: int, scene: Path, size):
    """(cluster, seconds to start it and have every worker load the scene and open EGL)."""
    from dask.distributed import Client, LocalCluster

    from ecs_anim.systems.bake.parallel import look_of, prepare

    start = time.perf_counter()
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=40)
    with Client(cluster) as client:
        client.gather([client.submit(prepare, str(scene), tuple(size), look_of("solid"), workers=[a], pure=False)
                       for a in client.scheduler_info(n_workers=-1)["workers"]])
    return cluster, time.perf_counter() - start


def parallel(cluster, scene: Path, cache: Path, times, size, fps: float) -> float:
    """Seconds for the frames of one ParallelRenderer run on ``cluster``."""
    from ecs_anim import App
    from ecs_anim.systems.bake.parallel import ParallelRenderer

    renderer = ParallelRenderer(App().load(scene), times, size, "solid", cache=str(cache), fps=fps,
                                scheduler=cluster.scheduler_address)
    start = time.perf_counter()
    for t in times:
        renderer.frame(float(t))
    frames = time.perf_counter() - start
    renderer.release()
    return frames


def workers_speedup(scene: Path, cache: Path, times, size, fps: float, repeats: int, label: str):
    """Prints serial / 1 worker / 2 workers; returns the 2-worker cluster (the caller closes it)."""
    clusters, started = {}, {}
    for n in (1, 2):
        clusters[n], started[n] = start_cluster(n, scene, size)
    runs: dict[str, list] = {"serial": [], "1 worker": [], "2 workers": []}
    for _ in range(repeats):  # interleaved: the machine's load drifts
        runs["serial"].append(serial_from_cache(scene, cache, times, size))
        runs["1 worker"].append(parallel(clusters[1], scene, cache, times, size, fps))
        runs["2 workers"].append(parallel(clusters[2], scene, cache, times, size, fps))
    clusters[1].close()
    median = {k: statistics.median(v) for k, v in runs.items()}
    for name, seconds in median.items():
        print(f"  {label} {name}: frames {seconds:.2f} s ({len(times) / seconds:.1f} frames/s)")
    one, two = median["1 worker"], median["2 workers"]
    print(f"  {label} cluster start with the workers ready: 1 worker {started[1]:.1f} s, 2 workers {started[2]:.1f} s")
    print(f"  {label} speed-up 2 workers / 1: {one / two:.2f}x frames, {(one + started[1]) / (two + started[2]):.2f}x "
          f"with the start; 2 workers / serial: {median['serial'] / two:.2f}x frames")
    return clusters[2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clip", type=float, default=10.0, help="seconds of the workers' clip")
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--size", default="960x540")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--bake-clip", type=float, default=3.0, help="seconds baked for the throughput figures")
    parser.add_argument("--scenes", nargs="+", default=["fountain_100k", "showcase"])
    parser.add_argument("--no-single-thread", action="store_true", help="skip the LP_NUM_THREADS=1 runs")
    args = parser.parse_args()
    from ecs_anim import App
    from ecs_anim.systems.bake.cache import bake
    from ecs_anim.systems.render.offscreen import frame_times, parse_size

    size = parse_size(args.size)
    scratch = Path(tempfile.mkdtemp(prefix="ecs-anim-bench-"))
    try:
        for stem in args.scenes:
            bake_throughput(stem, args.bake_clip, args.fps, scratch)
        scene = ROOT / "scenes" / "showcase.yaml"
        times = frame_times(0.0, args.clip, args.fps)
        cache = scratch / "clip.zarr"
        bake(App().load(scene), cache, times, args.fps)
        print(f"workers: showcase, {len(times)} frames ({args.clip:g} s at {args.fps:g} fps), {args.size}, "
              f"medians of {args.repeats} interleaved runs, {os.cpu_count()} cores")
        two = workers_speedup(scene, cache, times, size, args.fps, args.repeats, "llvmpipe default threads:")
        if not args.no_single_thread:
            two.close()
            os.environ["LP_NUM_THREADS"] = "1"  # inherited by the spawned workers
            two = workers_speedup(scene, cache, times, size, args.fps, args.repeats, "LP_NUM_THREADS=1:")
        print("clip length (showcase):")
        for fraction in (0.25, 0.5, 1.0):
            part = frame_times(0.0, args.clip * fraction, args.fps)
            start = time.perf_counter()
            bake(App().load(scene), scratch / f"part{fraction}.zarr", part, args.fps)
            baked = time.perf_counter() - start
            frames = parallel(two, scene, scratch / f"part{fraction}.zarr", part, size, args.fps)
            print(f"  {len(part)} frames: bake {baked:.2f} s ({1e3 * baked / len(part):.1f} ms/frame), "
                  f"2-worker frames {frames:.2f} s ({1e3 * frames / len(part):.1f} ms/frame)")
        two.close()
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
