"""Simulation caches: ``ecs-anim bake`` runs a scene once and stores what every frame draws, in
a Zarr store, so frames can be rendered later, in any order, by any number of processes.

Layout of ``cache.zarr`` (one frame per chunk along time, Blosc-zstd compressed):

    time                      (F,)          float64, seconds of each frame
    world                     (F, E, 4, 4)  float64, every entity's world matrix, entities in
                                            the order of ``attrs["entities"]`` (scene order)
    particles/<i>/position    (F, N, 3)     float32, metres, world space (pool order)
    particles/<i>/velocity    (F, N, 3)     float32, metres per second
    particles/<i>/color       (F, N, 3)     float32, linear RGB
    particles/<i>/age         (F, N)        float32, seconds
    skins/<i>/positions       (F, V, 3)     float32, metres, the skin entity's space
    skins/<i>/normals         (F, V, 3)     float32, unit

Each group under a kind is a channel registered by a plugin (BAKE_CHANNELS, channels.py: the
particles plugin stores pools as ``particles``, the skin plugin skins as ``skins``, and a
plugin's own component the same way); ``attrs["channels"]`` lists the kinds and
``attrs[kind]`` their entities. ``particles/<i>`` and ``skins/<i>`` carry their entity's name in ``attrs["entity"]``. The root's
attributes hold the scene file's sha256, seed, timestep, frame times (start, end, fps), the
ecs-anim version and how many frames are done. A bake writes a checkpoint (an App snapshot
after a frame) into the store every few seconds; run the same command again after an
interruption and it restores the snapshot and goes on from the next frame, giving the same
bytes an uninterrupted bake gives.
"""

from __future__ import annotations

import os as _os
import pickle as _pickle
import shutil as _shutil
import time as _time
from dataclasses import dataclass as _dataclass
from pathlib import Path as _Path

import numpy as _np

from ecs_anim.systems.bake.channels import BAKE_CHANNELS as _BAKE_CHANNELS
from ecs_anim.components.transform_table import TransformTable as _TransformTable
from ecs_anim.snapshot import scene_hash as _scene_hash

FORMAT = 2
"""Version of the cache layout; another is refused."""

CHECKPOINT_FILE = "checkpoint.pickle"
"""Inside the store: (next frame index, App snapshot), replaced atomically."""

CHECKPOINT_SECONDS = 5.0
"""Wall-clock seconds between checkpoints of a running bake."""

BATCH_FRAMES = 8
"""Frames a bake holds in memory before writing them in one call per array."""

TIME_TOLERANCE = 1e-6
"""Seconds within which a requested time is a cached frame's time."""


class CacheError(ValueError):
    """A cache that cannot be used for this scene or request; the message says why."""


@_dataclass(slots=True)
class Frame:
    """One cached frame: what is drawn at ``time``.

    time     : seconds
    world    : (E, 4, 4) float64, world matrices, entities in ``Cache.entities`` order
    channels : kind -> entity name -> field -> array, float32 (the bake channels': for the
               built-ins, ``particles``: {"position", "velocity", "color": (N, 3), "age": (N,)},
               world space; ``skins``: {"positions", "normals": (V, 3)}, skin space)
    """

    time: float
    world: _np.ndarray
    channels: dict

    @property
    def particles(self) -> dict:
        return self.channels.get("particles", {})

    @property
    def skins(self) -> dict:
        return self.channels.get("skins", {})


def _compressors():
    from zarr.codecs import BloscCodec

    return (BloscCodec(cname="zstd", clevel=1, shuffle="shuffle"),)  # level 3: 5x the time for 1.21 vs 1.18x


def _stored(app) -> dict:
    """kind -> (BakeChannel, [(name, component)] in scene order), the channels that store fields."""
    out = {}
    for kind, channel in app.registry(_BAKE_CHANNELS).items():
        if not channel.fields:
            continue
        items = []
        for name, entity in app.names.items():
            component = app.try_component(entity, channel.component)
            if component is not None and (channel.include is None or channel.include(component)):
                items.append((name, component))
        out[kind] = channel, items
    return out


def _rows(app) -> _np.ndarray:
    """(E,) int64: the TransformTable row of each entity in scene order (-1: none)."""
    entities = _np.fromiter(app.names.values(), dtype=_np.int64, count=len(app.names))
    row_of = app.resource(_TransformTable).row_of
    inside = entities < len(row_of)
    return _np.where(inside, row_of[_np.where(inside, entities, 0)], -1)


def frame_of(app) -> Frame:
    """The app's drawn state now."""
    rows = _rows(app)
    world = _np.broadcast_to(_np.eye(4), (len(app.names), 4, 4)).copy()
    world[rows >= 0] = app.resource(_TransformTable).world[rows[rows >= 0]]
    return Frame(app.clock.time, world,
                 {kind: {name: {f: getattr(c, f) for f in channel.fields} for name, c in items}
                  for kind, (channel, items) in _stored(app).items()})


def apply(app, frame: Frame) -> None:
    """Put a cached frame's state into the app's components, for drawing (no simulation):
    world matrices, each channel's fields (particle pools and deformed skins for the
    built-ins), then what channels derive from the world matrices (each bone's box matrix,
    world @ S(size), as BoneSystem makes it). The clock shows the frame's time."""
    rows = _rows(app)
    app.resource(_TransformTable).world[rows[rows >= 0]] = frame.world[rows >= 0]
    channels = app.registry(_BAKE_CHANNELS)
    for kind, entities in frame.channels.items():
        channel = channels[kind]
        for name, fields in entities.items():
            component = app.component(name, channel.component)
            for field, value in fields.items():
                if channel.replace:
                    setattr(component, field, value)
                else:
                    getattr(component, field)[...] = value
    index = {entity: i for i, entity in enumerate(app.names.values())}
    for channel in channels.values():
        if channel.derive is not None:
            for entity, component in app.query(channel.component):
                channel.derive(component, frame.world[index[entity]])
    app.clock.time = frame.time


def _version() -> str:
    from ecs_anim import __version__

    return __version__


def _groups(root) -> dict:
    """kind -> entity name -> its group's path in the store (``kind/<i>``)."""
    return {kind: {root[f"{kind}/{i}"].attrs["entity"]: f"{kind}/{i}" for i in range(len(root.attrs[kind]))}
            for kind in root.attrs["channels"]}


class Cache:
    """A baked cache opened for reading (``Cache(path)``), checked against a scene with
    ``check(app)``; ``frame(i)`` reads frame i, ``index(t)`` finds the frame of time t."""

    def __init__(self, path):
        import zarr

        self.path = _Path(path)
        if not (self.path / "zarr.json").is_file():
            raise CacheError(f"{path}: not a Zarr store (no zarr.json); make one with `ecs-anim bake`")
        self.root = zarr.open_group(str(self.path), mode="r")
        self.attrs = dict(self.root.attrs)
        if self.attrs.get("ecs_anim_cache") != FORMAT:
            raise CacheError(f"{path}: not an ecs-anim cache of format {FORMAT} "
                             f"(found {self.attrs.get('ecs_anim_cache')!r}); bake it again")
        self.entities: list[str] = list(self.attrs["entities"])
        self.times = self.root["time"][:]
        self.groups = _groups(self.root)
        self._block_start, self._block = 0, ((), {})  # the frames read last (see frame)
        self._world = self.root["world"]  # array handles opened once: each lookup reads metadata
        self._fields = {kind: {name: {f: self.root[f"{group}/{f}"] for f in sorted(self.root[group].array_keys())}
                               for name, group in groups.items()}
                        for kind, groups in self.groups.items()}

    @property
    def done(self) -> int:
        """Frames written and complete."""
        return int(self.attrs["frames_done"])

    def check(self, app) -> None:
        """Refuse a cache of another scene file (both hashes in the message) or one whose
        entities differ from the app's; an unfinished cache is refused by ``index``."""
        here = _scene_hash(app)
        if self.attrs["scene_hash"] != here:
            raise CacheError(f"{self.path}: the cache was baked from another version of the scene "
                             f"(cache scene hash {self.attrs['scene_hash']}, {app.scene.path} now has {here}); "
                             f"bake it again")
        if self.entities != list(app.names):
            raise CacheError(f"{self.path}: the cache's entities differ from the scene's; bake it again")

    def index(self, t: float) -> int:
        """The frame whose time is ``t`` (within TIME_TOLERANCE), or a CacheError saying which
        times the cache holds."""
        i = min(int(_np.searchsorted(self.times, t - TIME_TOLERANCE)), len(self.times) - 1)
        if len(self.times) and abs(self.times[i] - t) <= TIME_TOLERANCE:
            if i >= self.done:
                raise CacheError(f"{self.path}: frame {i} (t = {t:g} s) is not baked yet: the bake stopped after "
                                 f"{self.done} of {len(self.times)} frames; run the same bake again to finish it")
            return i
        a = self.attrs
        raise CacheError(f"{self.path}: no frame at t = {t:g} s; the cache holds {len(self.times)} frames from "
                         f"{a['start']:g} to {a['end']:g} s at {a['fps']:g} fps")

    def frame(self, i: int) -> Frame:
        """Frame i as stored. Frames are read BATCH_FRAMES at a time, one zarr call per array
        (about 2 ms each however many chunks it reads), so frames in order cost a call per
        array per batch."""
        if not self._block_start <= i < self._block_start + len(self._block[0]):
            stop = min(i + BATCH_FRAMES, len(self.times))
            self._block_start = i
            self._block = (self._world[i:stop],
                           {kind: {name: {f: array[i:stop] for f, array in fields.items()} for name, fields in entities.items()}
                            for kind, entities in self._fields.items()})
        k = i - self._block_start
        world, read = self._block
        pick = {kind: {name: {f: block[k] for f, block in fields.items()} for name, fields in entities.items()}
                for kind, entities in read.items()}
        return Frame(float(self.times[i]), world[k], pick)


def _create(path: _Path, app, times: _np.ndarray, fps: float):
    """A new, empty store for ``times`` of ``app``'s scene."""
    import zarr

    names, stored = list(app.names), _stored(app)
    frames = len(times)
    root = zarr.open_group(str(path), mode="w")
    compressors = _compressors()

    def array(name, shape, dtype):
        root.create_array(name, shape=(frames, *shape), chunks=(1, *(max(1, s) for s in shape)), dtype=dtype,
                          compressors=compressors)

    root.create_array("time", shape=(frames,), chunks=(max(1, frames),), dtype="f8")[:] = times
    array("world", (len(names), 4, 4), "f8")
    for kind, (channel, items) in stored.items():
        for i, (name, component) in enumerate(items):
            root.require_group(f"{kind}/{i}").attrs["entity"] = name
            count = channel.count(component)
            for field, width in channel.fields.items():
                array(f"{kind}/{i}/{field}", (count, width) if width else (count,), "f4")
    root.attrs.update(_metadata(app, times, fps) | {
        "entities": names, "channels": list(stored), **{kind: [n for n, _ in items] for kind, (_, items) in stored.items()},
        "frames_done": 0, "complete": False})
    return root


def _metadata(app, times, fps) -> dict:
    """What identifies a bake: format, scene, its hash, seed, timestep, frames, version."""
    return {"ecs_anim_cache": FORMAT, "ecs_anim_version": _version(), "scene": str(app.scene.path),
            "scene_hash": _scene_hash(app), "seed": int(app.seed), "timestep": app.clock.timestep,
            "fps": float(fps), "start": float(times[0]), "end": float(times[-1]), "frames": len(times)}


class _Writer:
    """Frames copied into a buffer of BATCH_FRAMES per array and written a batch at a time: one
    zarr call per array then writes the batch's chunks together, and each array's metadata is
    read once."""

    def __init__(self, root, groups: dict):
        self.arrays = {("world",): root["world"]}
        for kind, entities in groups.items():
            for name, group in entities.items():
                for field in root[group].array_keys():
                    self.arrays[kind, name, field] = root[f"{group}/{field}"]
        self.buffers = {key: _np.empty((BATCH_FRAMES, *a.shape[1:]), dtype=a.dtype) for key, a in self.arrays.items()}
        self.first, self.count = 0, 0

    def add(self, i: int, frame: Frame) -> None:
        if self.count == 0:
            self.first = i
        for key, buffer in self.buffers.items():
            buffer[self.count] = frame.world if key[0] == "world" else frame.channels[key[0]][key[1]][key[2]]
        self.count += 1
        if self.count == BATCH_FRAMES:
            self.flush()

    def flush(self) -> None:
        for key, array in self.arrays.items():
            if self.count:
                array[self.first:self.first + self.count] = self.buffers[key][:self.count]
        self.count = 0


def _save_checkpoint(path: _Path, next_frame: int, app) -> None:
    temporary = path / (CHECKPOINT_FILE + ".tmp")
    with open(temporary, "wb") as file:
        _pickle.dump((next_frame, app.snapshot()), file, protocol=5)
    _os.replace(temporary, path / CHECKPOINT_FILE)


def existing(path: _Path, app, times, fps) -> str:
    """What is at ``path`` for a bake of ``times``: "none", "same" (a bake with the same
    scene hash and frames: resume or done), or a sentence saying how it differs."""
    if not path.exists():
        return "none"
    try:
        attrs = Cache(path).attrs
    except CacheError as exc:
        return str(exc)
    wanted = _metadata(app, times, fps)
    different = [k for k in ("scene_hash", "seed", "timestep", "fps", "start", "end", "frames")
                 if attrs.get(k) != wanted[k]]
    if not different:
        return "same"
    return (f"{path}: a cache of another bake is there ({', '.join(f'{k} {attrs.get(k)!r} instead of {wanted[k]!r}' for k in different)})")


@_dataclass(slots=True)
class BakeResult:
    """What ``bake`` did: frames in the cache, the frame it started from (0, or where a
    checkpoint let it resume), and bytes stored."""

    frames: int
    resumed_from: int
    nbytes: int


def bake(app, path, times: _np.ndarray, fps: float, *, progress=None,
         checkpoint_seconds: float = CHECKPOINT_SECONDS) -> BakeResult:
    """Bake ``app`` (a loaded scene) at ``times`` (seconds, increasing: ``offscreen.frame_times``)
    into the store at ``path``: a new one, or the unfinished one of the same bake, resumed from
    its checkpoint. ``progress(i)`` is called after frame i is written (it may raise
    KeyboardInterrupt: the next run resumes). Raises CacheError when ``path`` holds another bake."""
    import zarr

    path = _Path(path)
    state = existing(path, app, times, fps)
    if state not in ("none", "same"):
        raise CacheError(state)
    start = 0
    if state == "same":
        root = zarr.open_group(str(path), mode="r+")
        if root.attrs["complete"]:
            return BakeResult(len(times), len(times), _stored_bytes(path))
        checkpoint = path / CHECKPOINT_FILE
        if checkpoint.is_file():
            with open(checkpoint, "rb") as file:
                start, snapshot = _pickle.load(file)
            app.restore(snapshot)
    else:
        root = _create(path, app, times, fps)
    writer = _Writer(root, _groups(root))
    last_checkpoint = _time.monotonic()
    for i in range(start, len(times)):
        app.advance_to(float(times[i]))
        writer.add(i, frame_of(app))
        if i + 1 < len(times) and _time.monotonic() - last_checkpoint >= checkpoint_seconds:
            writer.flush()  # every frame before the checkpoint is on disk
            _save_checkpoint(path, i + 1, app)
            root.attrs["frames_done"] = i + 1
            last_checkpoint = _time.monotonic()
        if progress is not None:
            progress(i)
    writer.flush()
    root.attrs.update({"frames_done": len(times), "complete": True})
    (path / CHECKPOINT_FILE).unlink(missing_ok=True)
    return BakeResult(len(times), start, _stored_bytes(path))


def _stored_bytes(path: _Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def remove(path) -> None:
    """Delete a cache folder (``bake --force``, temporary caches of ``render --workers``)."""
    _shutil.rmtree(path, ignore_errors=True)
