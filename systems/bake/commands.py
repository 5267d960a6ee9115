"""``ecs-anim bake`` and ``ecs-anim inspect --cache``: the command-line side of ecs_anim.systems.bake.cache.

    ecs-anim bake scene.yaml --end 10 [--start 0] [--fps 30] -o cache.zarr [--force]
    ecs-anim inspect scene.yaml --cache cache.zarr --time 2 [--json]
"""

from __future__ import annotations

import json as _json
import sys as _sys
from pathlib import Path as _Path

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_MISSING_PACKAGE = 1
"""Exit status without zarr: a missing optional package (docs/cli.md, exit status)."""


def needs_zarr(command: str) -> str | None:
    """Why ``command`` cannot run without zarr (the ``bake`` extra), or None when it is there."""
    try:
        import zarr  # noqa: F401
    except ImportError:
        return (f"{command}: caches need the zarr package, which is not installed; "
                f"install it with: pip install 'ecs-anim[bake]'")
    return None


def _output_problem(args) -> str | None:
    """Why the bake cannot write -o, checked before the scene is simulated."""
    from ecs_anim.systems.bake.cache import Cache, CacheError

    path = _Path(args.output)
    if not path.parent.is_dir():
        return f"bake: the folder of the output {args.output!r} does not exist ({path.parent}); create it first"
    if path.exists() and _Path(args.scene).exists() and path.resolve() == _Path(args.scene).resolve():
        return f"bake: the output {args.output!r} is the scene file itself; it would be overwritten"
    if path.exists():
        try:
            Cache(path)
        except CacheError:
            return (f"bake: {args.output!r} exists and is not an ecs-anim cache; nothing was changed "
                    f"(give another -o, or remove it yourself)")
    return None


def bake_command(args) -> int:
    """Entry of ``ecs-anim bake`` (argparse Namespace: scene, output, start, end, fps, force)."""
    from tqdm import tqdm

    from ecs_anim.systems.bake.cache import CacheError, bake, existing, remove
    from ecs_anim.frames import check_frames, load_frames

    start = float(args.start or 0.0)
    missing = needs_zarr("bake")
    if missing:
        print(missing, file=_sys.stderr)
        return EXIT_MISSING_PACKAGE
    problem = _output_problem(args) or check_frames("bake", start, args.end, args.fps)
    if problem:
        print(problem, file=_sys.stderr)
        return EXIT_BAD_INPUT
    app, times, refused = load_frames("bake", args)
    if refused:
        print(refused, file=_sys.stderr)
        return EXIT_BAD_INPUT
    state = existing(_Path(args.output), app, times, args.fps)
    if state not in ("none", "same"):
        if not args.force:
            print(f"bake: {state}; nothing was changed (give --force to replace it, or another -o)", file=_sys.stderr)
            return EXIT_BAD_INPUT
        remove(args.output)
    bar = tqdm(total=len(times), desc="bake", unit="frame", file=_sys.stderr)

    def progress(i: int) -> None:
        bar.n = i + 1
        bar.refresh()

    try:
        result = bake(app, args.output, times, args.fps, progress=progress)
    except KeyboardInterrupt:
        bar.close()
        print(f"bake: interrupted after frame {bar.n} of {len(times)}; run the same command again to resume "
              f"from its last checkpoint", file=_sys.stderr)
        return EXIT_INTERRUPTED
    except CacheError as exc:
        bar.close()
        print(f"bake: {exc}", file=_sys.stderr)
        return EXIT_BAD_INPUT
    bar.close()
    resumed = f", resumed at frame {result.resumed_from}" if 0 < result.resumed_from < result.frames else ""
    done = " (already baked)" if result.resumed_from == result.frames else ""
    print(f"wrote {args.output}: {result.frames} frames at {args.fps:g} fps, {result.nbytes / 1e6:.1f} MB{resumed}{done}")
    return 0


JSON_KEYS = {"skins": "skin"}
"""A channel kind -> its key in an entity's JSON, where it is not the kind (``inspect``'s ``skin``)."""


def frame_json(cache, i: int) -> dict:
    """Frame i of a cache in the shape of ``inspect --json``: per entity its ``world``, and
    cached fields under its channel's key (``particles``: position, velocity, color, age;
    ``skin``: positions, normals; a plugin's channel under its kind); ``cache`` gives the
    bake's metadata."""
    frame = cache.frame(i)
    entities = {name: {"world": frame.world[k].tolist()} for k, name in enumerate(cache.entities)}
    for kind, stored in frame.channels.items():
        for name, fields in stored.items():
            entities[name][JSON_KEYS.get(kind, kind)] = {f: v.tolist() for f, v in fields.items()}
    meta = {k: cache.attrs[k] for k in ("scene_hash", "seed", "timestep", "fps", "start", "end", "frames",
                                        "frames_done", "ecs_anim_version")}
    return {"time": frame.time, "frame": i, "cache": meta, "entities": entities}


def frame_summary(cache, i: int) -> str:
    """A few lines for people about frame i of a cache (never whole arrays)."""
    frame, a = cache.frame(i), cache.attrs
    lines = [f"cache {cache.path}: frame {i} of {a['frames']} (t = {frame.time:g} s), {a['fps']:g} fps, "
             f"{a['frames_done']} frames baked, scene hash {a['scene_hash'][:12]}, seed {a['seed']}"]
    for k, name in enumerate(cache.entities):
        parts = ["world translation (" + ", ".join(f"{x:.3g}" for x in frame.world[k][:3, 3]) + ")"]
        if name in frame.particles:
            position = frame.particles[name]["position"]
            parts.append(f"{len(position)} particles" + (
                f" in ({', '.join(f'{x:.3g}' for x in position.min(0))})..({', '.join(f'{x:.3g}' for x in position.max(0))})"
                if len(position) else ""))
        if name in frame.skins:
            parts.append(f"skin: {len(frame.skins[name]['positions'])} vertices")
        lines.append(f"  {name}: " + "; ".join(parts))
    return "\n".join(lines)


def inspect_cache(args) -> int:
    """``inspect SCENE --cache C [--time T] [--json]``: one frame read from the cache."""
    from ecs_anim.app import App
    from ecs_anim.systems.bake.cache import Cache, CacheError

    missing = needs_zarr("inspect")
    if missing:
        print(missing, file=_sys.stderr)
        return EXIT_MISSING_PACKAGE
    app = App().load(args.scene)
    try:
        cache = Cache(args.cache)
        cache.check(app)
        i = cache.index(args.time)
    except CacheError as exc:
        print(f"inspect: {exc}", file=_sys.stderr)
        return EXIT_BAD_INPUT
    if args.json:
        _sys.stdout.write(_json.dumps(frame_json(cache, i)) + "\n")
    else:
        print(frame_summary(cache, i))
    return 0


def cached_range(args) -> str | None:
    """``render --cache``: --fps defaults to the cache's, and a range output (video or
    pattern) without --end renders the cache's whole range. Returns why not, or None (zarr is
    checked before, by ``render``: its absence is another exit status)."""
    from ecs_anim.systems.bake.cache import Cache, CacheError
    from ecs_anim.frames import VIDEO_SUFFIXES, frame_times

    try:
        cache = Cache(args.cache)
    except CacheError as exc:
        return str(exc)
    attrs = cache.attrs
    if args.fps is None:
        args.fps = attrs["fps"]
    ranged_output = "%" in str(args.output) or _Path(str(args.output)).suffix.lower() in VIDEO_SUFFIXES
    if args.end is None and args.time is None and ranged_output:
        args.end = attrs["end"]
        if args.start is None:
            args.start = attrs["start"]
    if args.end is None:
        times = [args.time or 0.0]
    elif args.end >= (args.start or 0.0):
        times = frame_times(args.start or 0.0, args.end, args.fps)
    else:
        return None  # the render's own checks say what is wrong
    try:
        for t in times:
            cache.index(float(t))
    except CacheError as exc:
        return str(exc)
    return None


def cache_seek(app, path):
    """(seek, problem): ``seek(t)`` puts cached frame t's state into ``app`` (a CacheError for
    a time the cache does not hold reaches the caller); problem is why the cache cannot be used
    for this scene (the scene hash differs, ...), else None."""
    from ecs_anim.systems.bake.cache import Cache, CacheError, apply

    try:
        cache = Cache(path)
        cache.check(app)
    except CacheError as exc:
        return None, str(exc)

    def seek(t: float) -> None:
        apply(app, cache.frame(cache.index(t)))

    return seek, None
