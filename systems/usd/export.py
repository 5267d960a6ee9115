"""``ecs-anim export scene.yaml --end T -o scene.usdc`` (or ``.usda``): the animation as a USD
stage, through Pixar's own library (``usd-core``), so Blender, Houdini and usdview open it.

What the stage holds (y up, metres, ``timeCodesPerSecond`` = ``framesPerSecond`` = fps; the
frame at time t has time code t * fps, its frame number, an exact integer for a frame on the
1/fps grid: Blender reads time codes as its frames, usdview plays them at timeCodesPerSecond):

- ``/World`` (the default prim) and below it one ``Xform`` per entity, nested as the entities
  are, with a time-sampled ``xformOp:transform``: the entity's local matrix, so USD's
  composition gives back its world matrix. Prim names are the entity names made valid USD
  identifiers (``body/hips`` under ``body`` is ``hips``; other characters become ``_``); the
  entity's own name is in the prim's ``customData["ecs_anim:entity"]``.
- A ``Mesh`` child named as its ``Xform`` (``/World/ball/ball``) for an entity with a mesh, so that
  Blender, which makes an Xform and its one Mesh one object named after the Mesh, shows ``ball``: triangles, per-vertex normals and
  its material colour as ``displayColor``; a skin's points and normals are time-sampled (its
  entity's space, like the cache and ``inspect``).
- ``/World/Particles/<entity>``: a ``Points`` prim per particle pool, in world space, with
  time-sampled positions, velocities and per-particle ``displayColor``, and ``widths`` (the
  particle style's diameter, constant).

The stage is written to a temporary file beside the output and moved over it at the end, so an
interrupted export leaves no partial file.
"""

from __future__ import annotations

import os as _os
import tempfile as _tempfile
from pathlib import Path as _Path

import numpy as _np

from ecs_anim import App, Plugin
from ecs_anim.components.transform_table import TransformTable

SUFFIXES = (".usd", ".usda", ".usdc")
"""Outputs written as USD (``.usd`` is the binary crate format, like ``.usdc``)."""

MISSING = ("USD export needs usd-core (Pixar's USD library), which is not installed; install it with: "
           "pip install 'ecs-anim[usd]'")


def _identifier(name: str, parent: str | None, taken: set) -> str:
    """A prim name for entity ``name`` (child of entity ``parent``) not in ``taken`` (added)."""
    from pxr import Tf

    if parent is not None and name.startswith(parent + "/"):
        name = name[len(parent) + 1:]
    base = Tf.MakeValidIdentifier(name)
    candidate, n = base, 1
    while candidate in taken or candidate == "Particles":
        candidate, n = f"{base}_{n}", n + 1
    taken.add(candidate)
    return candidate


def _entity_paths(app) -> dict[str, str]:
    """Entity name -> prim path under /World, nested like the entities."""
    paths: dict[str, str] = {}
    taken: dict[str, set] = {}
    table = app.resource(TransformTable)
    for name, entity in app.names.items():  # scene order: parents come before their children
        row = table.row_of[entity] if entity < len(table.row_of) else -1
        parent_entity = int(table.parent[row]) if row >= 0 else -1
        parent = app.name_of.get(parent_entity) if parent_entity >= 0 else None
        base = paths.get(parent, "/World") if parent is not None else "/World"
        paths[name] = f"{base}/{_identifier(name, parent, taken.setdefault(base, set()))}"
    return paths


def _mesh_prim(stage, path: str, mesh, color) -> object:
    from pxr import UsdGeom, Vt

    prim = UsdGeom.Mesh.Define(stage, path)
    triangles = _np.asarray(mesh.triangles, dtype=_np.int32)
    prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(_np.full(len(triangles), 3, dtype=_np.int32)))
    prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(triangles.reshape(-1)))
    prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    prim.CreateDisplayColorAttr(Vt.Vec3fArray.FromNumpy(_np.asarray(color, dtype=_np.float32).reshape(1, 3)))
    return prim


def _points(prim, positions, normals, time=None) -> None:
    """Points (and normals, and the extent) of a Mesh, at ``time`` (None: not animated)."""
    from pxr import Usd, Vt

    code = Usd.TimeCode.Default() if time is None else time
    positions = _np.ascontiguousarray(positions, dtype=_np.float32)
    prim.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(positions), code)
    prim.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(_np.ascontiguousarray(normals, dtype=_np.float32)), code)
    if len(positions):
        prim.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(_np.stack((positions.min(0), positions.max(0)))), code)


def export_usd(app, output, times, fps: float, *, progress=None) -> dict:
    """Write ``app``'s scene at ``times`` (seconds, increasing) as a USD stage to ``output``.
    ``progress(i)`` is called after frame i. Returns counts: {"xforms", "meshes", "points", "frames"}."""
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    from ecs_anim.components.material import Material
    from ecs_anim.components.mesh import Mesh
    from ecs_anim.components.particles import Particles
    from ecs_anim.components.skin import Skin
    from ecs_anim.systems.particles.draw import ParticleStyle, _DEFAULT_STYLE

    output = _Path(output)
    handle, temporary = _tempfile.mkstemp(prefix=f".{output.stem}-", suffix=output.suffix, dir=output.parent)
    _os.close(handle)
    _os.unlink(temporary)  # USD creates the file itself
    try:
        layer = Sdf.Layer.CreateNew(temporary, args={"format": "usda" if output.suffix == ".usda" else "usdc"})
        stage = Usd.Stage.Open(layer)
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        stage.SetTimeCodesPerSecond(fps)
        stage.SetFramesPerSecond(fps)
        codes = time_codes(times, fps)
        stage.SetStartTimeCode(codes[0])
        stage.SetEndTimeCode(codes[-1])
        stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/World").GetPrim())
        UsdGeom.Xform.Define(stage, "/World/Particles")

        paths = _entity_paths(app)
        rows = {name: int(app.resource(TransformTable).row_of[entity]) for name, entity in app.names.items()}
        xforms, meshes, skins, pools, particle_names = {}, 0, {}, {}, set()
        for name, entity in app.names.items():
            xform = UsdGeom.Xform.Define(stage, paths[name])
            xform.GetPrim().SetCustomDataByKey("ecs_anim:entity", name)
            xforms[name] = xform.AddTransformOp()
            mesh = app.try_component(entity, Mesh)
            if mesh is not None:
                material = app.try_component(entity, Material)
                prim = _mesh_prim(stage, f"{paths[name]}/{paths[name].rsplit('/', 1)[1]}", mesh,
                                  material.color if material is not None else (0.8, 0.8, 0.8))
                meshes += 1
                skin = app.try_component(entity, Skin)
                if skin is not None and len(skin.rest_positions) == len(mesh.vertices):
                    skins[name] = (prim, skin)
                else:
                    _points(prim, mesh.vertices, mesh.normals)
            pool = app.try_component(entity, Particles)
            if pool is not None:
                points = UsdGeom.Points.Define(stage, f"/World/Particles/{_identifier(name, None, particle_names)}")
                points.GetPrim().SetCustomDataByKey("ecs_anim:entity", name)
                style = app.try_component(entity, ParticleStyle) or _DEFAULT_STYLE
                points.CreateWidthsAttr(Vt.FloatArray([style.diameter]))
                points.SetWidthsInterpolation(UsdGeom.Tokens.constant)
                color = UsdGeom.PrimvarsAPI(points).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                                                  UsdGeom.Tokens.vertex)
                pools[name] = (points, color, pool)

        for i, t in enumerate(times):
            app.advance_to(float(t))  # between two steps a snapshot is restored: components are fetched anew
            code = codes[i]
            local = app.resource(TransformTable).local
            for name, op in xforms.items():
                if rows[name] >= 0:
                    op.Set(Gf.Matrix4d(local[rows[name]].T.tolist()), code)
            for name, (prim, _) in skins.items():
                skin = app.try_component(app.names[name], Skin)
                _points(prim, skin.positions, skin.normals, code)
            for name, (points, color, _) in pools.items():
                pool = app.try_component(app.names[name], Particles)
                points.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(_np.ascontiguousarray(pool.position)), code)
                points.GetVelocitiesAttr().Set(Vt.Vec3fArray.FromNumpy(_np.ascontiguousarray(pool.velocity)), code)
                color.Set(Vt.Vec3fArray.FromNumpy(_np.ascontiguousarray(pool.color)), code)
                if pool.count:
                    points.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(
                        _np.stack((pool.position.min(0), pool.position.max(0)))), code)
            if progress is not None:
                progress(i)
        layer.Save()
        del stage, layer
        _os.replace(temporary, output)
    finally:
        if _os.path.exists(temporary):
            _os.unlink(temporary)
    return {"xforms": len(xforms), "meshes": meshes, "points": len(pools), "frames": len(times)}


def time_codes(times, fps: float) -> list[float]:
    """The time code of each frame time: its frame number t * fps, exactly the integer where it is
    one within float rounding (frame 31 is 31.0, not 31.000000000000004)."""
    codes = _np.asarray(times, dtype=_np.float64) * fps
    whole = _np.round(codes)
    return _np.where(_np.abs(codes - whole) < 1e-6, whole, codes).tolist()


def usd_available() -> str | None:
    """None when pxr (usd-core) imports, else how to install it."""
    try:
        import pxr  # noqa: F401
    except ImportError:
        return MISSING
    return None


BLENDER_FPS = 24.0
"""USD's default frame rate: Blender's USD importer reads time codes as its own frames and keeps
its scene's frame rate, 24 fps by default, so a stage at 24 plays at its speed there and in usdview."""


def export_command(app, args) -> int:
    """``export -o out.usd|.usda|.usdc``: the frames start + i / fps <= end as a stage (the
    registered exporter: systems/export/command.py's EXPORTERS)."""
    import sys

    from tqdm import tqdm

    from ecs_anim.frames import check_frames, check_steps, frame_times

    if args.end is None:
        print("export: a USD stage is a range of frames: give --end (and optionally --start, --fps)", file=sys.stderr)
        return 2
    if args.fps is None:
        args.fps = BLENDER_FPS
    start = float(args.start or 0.0)
    problem = check_frames("export", start, args.end, args.fps) or check_steps("export", "--end", args.end, app)
    if problem:
        print(problem, file=sys.stderr)
        return 2
    times = frame_times(start, args.end, args.fps)
    bar = tqdm(total=len(times), desc="export", unit="frame", file=sys.stderr)
    try:
        counts = export_usd(app, args.output, times, args.fps, progress=lambda i: bar.update(1))
    except OSError as exc:
        print(f"export: cannot write {args.output!r}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    finally:
        bar.close()
    print(f"wrote {args.output}: {counts['frames']} frames at {args.fps:g} fps, {counts['xforms']} xforms, "
          f"{counts['meshes']} meshes, {counts['points']} particle pools")
    if args.fps != BLENDER_FPS:
        print(f"note: Blender's USD importer plays time codes as frames at its scene's frame rate ({BLENDER_FPS:g} fps "
              f"unless set): set Blender's Output Properties > Frame Rate to {args.fps:g} to play this stage at its "
              f"speed (usdview reads its {args.fps:g} time codes per second)", file=sys.stderr)
    return 0


class UsdExportPlugin(Plugin):
    """``ecs-anim export -o scene.usd|.usda|.usdc`` (needs the ``usd`` extra)."""

    name = "usd_export"

    def build(self, app: App) -> None:
        from ecs_anim.systems.export.command import EXPORTERS, Exporter

        exporter = Exporter(export_command, usd_available, doc="a USD stage of the frames (--end required)")
        for suffix in SUFFIXES:
            app.register(EXPORTERS, suffix, exporter)
