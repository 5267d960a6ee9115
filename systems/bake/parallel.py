"""``render --workers N`` and ``render --scheduler tcp://HOST:8786``: frames drawn from a baked
cache by many processes through Dask distributed, handed back in order.

The scene is simulated once (``ecs_anim.systems.bake.cache``; or an existing ``--cache`` is used), then the
frame times are cut into consecutive batches. Each batch is one Dask task,
``render_batch(scene, cache, times, size, view)``, run by whichever worker Dask picks: a
worker process loads the scene and opens its own EGL context on its first batch and keeps
both for the next (one per process, ``_RENDERERS``). Without ``--scheduler`` the workers are a
``LocalCluster`` of N processes with one thread each; with it, the cluster's workers, which
must see the scene and the cache at the same paths (a shared folder) and have ecs-anim
installed. At most a few batches per worker are in flight, so memory stays bounded however
long the clip; the client takes the batches in order and the frames go to the PNG or the
video writer exactly as a serial render's would.
"""

from __future__ import annotations

import math as _math
import tempfile as _tempfile
from collections import deque as _deque
from pathlib import Path as _Path

import numpy as _np

BATCH_FRAMES = 8
"""Most frames per task: enough to amortise a task's overhead (a few ms), few enough that
workers share the end of a clip."""

IN_FLIGHT_PER_WORKER = 3
"""Batches submitted ahead per worker: workers never wait for the client, and at most this
many batches of pixels per worker are held before the client writes them."""

_RENDERERS: dict = {}
"""In a worker process: (scene, size, look) -> HeadlessRenderer of that scene (its App loaded
at time 0, its own EGL context), made by the worker's first task of that render."""

_CACHES: dict = {}
"""In a worker process: cache path -> Cache, opened by its first batch."""


def look_of(view: str = "solid", samples: int | None = None, shadows: bool = True) -> tuple:
    """What the workers draw with, as render's --view, --samples (None: the default) and
    --no-shadows ask: (view, samples, shadows)."""
    from ecs_anim.systems.render.headless import DEFAULT_SAMPLES

    return (view, DEFAULT_SAMPLES if samples is None else int(samples), bool(shadows))


def prepare(scene: str, size: tuple[int, int], look: tuple) -> None:
    """Load the scene and open the EGL context in this worker (a Dask task sent to each worker
    while the client bakes, so the workers are ready when the cache is). ``look``: (view,
    samples, shadows), as render's --view, --samples and --no-shadows ask, so the workers'
    frames are the serial render's."""
    key = (scene, tuple(size), tuple(look))
    if key not in _RENDERERS:
        from ecs_anim.app import App
        from ecs_anim.systems.render.headless import HeadlessRenderer

        view, samples, shadows = look
        _RENDERERS[key] = HeadlessRenderer(App().load(scene), tuple(size), view=view, samples=samples,
                                           shadows=shadows)


def render_batch(scene: str, cache: str, times: list[float], size: tuple[int, int], look: tuple) -> _np.ndarray:
    """(k, h, w, 3) uint8: the frames at ``times`` drawn from ``cache`` (a Dask task)."""
    from ecs_anim.systems.bake.cache import Cache, apply

    prepare(scene, size, look)
    renderer = _RENDERERS[(scene, tuple(size), tuple(look))]
    if cache not in _CACHES:
        _CACHES[cache] = Cache(cache)
        _CACHES[cache].check(renderer.app)
    opened, app = _CACHES[cache], renderer.app
    renderer.seek = lambda t: apply(app, opened.frame(opened.index(t)))
    return _np.stack([renderer.frame(float(t)) for t in times])


def parallel_problem(args, ranged: bool) -> str | None:
    """Why --workers / --scheduler cannot be used as given (or None)."""
    if getattr(args, "overlay", False):
        return ("--overlay is drawn by one process (it shows that process's clock and controls); "
                "render with it without --workers / --scheduler")
    if args.workers and args.scheduler:
        return ("give --workers N for a pool of local processes or --scheduler ADDRESS for a Dask cluster, "
                "not both (a cluster has its own workers)")
    return None


def needs_dask() -> str | None:
    """Why --workers / --scheduler cannot run without Dask distributed and zarr (the workers draw
    from a baked cache; both are the ``bake`` extra), or None when both are there: a missing
    optional package, status 1 where a usage error is 2."""
    import importlib

    for module, name in (("dask.distributed", "Dask distributed"), ("zarr", "zarr")):
        try:
            importlib.import_module(module)
        except ImportError:
            return (f"--workers and --scheduler need {name}, which is not installed; "
                    "install it with: pip install 'ecs-anim[bake]'")
    return None


class ParallelRenderer:
    """Stands in for HeadlessRenderer in ``render``: ``frame(t)`` returns the next frame of
    ``times`` (in order) as drawn by the Dask workers."""

    def __init__(self, app, times, size: tuple[int, int], view: str, *, cache: str | None = None,
                 workers: int | None = None, scheduler: str | None = None, fps: float = 30.0, scratch=".",
                 samples: int | None = None, shadows: bool = True):
        from dask.distributed import Client, LocalCluster

        self.app, self.times, self._next = app, [float(t) for t in times], 0
        self._temporary, self._cluster = None, None
        if scheduler:
            self.client = Client(scheduler, timeout="10s")
        else:
            self._cluster = LocalCluster(n_workers=workers or 1, threads_per_worker=1, processes=True,
                                         dashboard_address=None, silence_logs=40)
            self.client = Client(self._cluster)
        scene = str(_Path(app.scene.path).resolve())
        addresses = list(self.client.scheduler_info(n_workers=-1)["workers"])
        look = look_of(view, samples, shadows)
        ready = [self.client.submit(prepare, scene, tuple(size), look, workers=[a], pure=False) for a in addresses]
        if cache is None:
            cache = self._bake(fps, scratch)
        self.client.gather(ready)  # a worker without EGL says so here, before any frame
        workers = max(1, len(addresses))
        batch = max(1, min(BATCH_FRAMES, _math.ceil(len(self.times) / (workers * IN_FLIGHT_PER_WORKER))))
        self._batches = _deque(self.times[i:i + batch] for i in range(0, len(self.times), batch))
        self._task = (scene, str(_Path(cache).resolve()), tuple(size), look)
        self._limit = workers * IN_FLIGHT_PER_WORKER
        self._futures: _deque = _deque()
        self._frames: _deque = _deque()
        self._submit()

    def _bake(self, fps: float, scratch) -> str:
        """Bake the scene into a temporary cache in the folder ``scratch`` (the output's, so the
        workers of a cluster that share it see the cache); removed by release()."""
        import sys

        from tqdm import tqdm

        from ecs_anim.systems.bake.cache import bake

        self._temporary = _tempfile.mkdtemp(prefix=".ecs-anim-bake-", dir=scratch)
        bar = tqdm(total=len(self.times), desc="bake", unit="frame", file=sys.stderr)
        bake(self.app, _Path(self._temporary) / "cache.zarr", _np.asarray(self.times), fps,
             progress=lambda i: bar.update(1))
        bar.close()
        return str(_Path(self._temporary) / "cache.zarr")

    def _submit(self) -> None:
        while self._batches and len(self._futures) < self._limit:
            self._futures.append(self.client.submit(render_batch, *self._task[:2], self._batches.popleft(),
                                                    *self._task[2:], pure=False))

    def frame(self, time: float | None = None) -> _np.ndarray:
        expected = self.times[self._next]
        if time is not None and abs(time - expected) > 1e-9:
            raise ValueError(f"frames come in order: expected t = {expected:g}, asked for {time:g}")
        if not self._frames:
            future = self._futures.popleft()
            self._frames.extend(future.result())
            future.release()
            self._submit()
        self._next += 1
        self.app.clock.time = expected
        return self._frames.popleft()

    def release(self) -> None:
        from ecs_anim.systems.bake.cache import remove

        self.client.close()
        if self._cluster is not None:
            self._cluster.close()
        if self._temporary is not None:
            remove(self._temporary)
