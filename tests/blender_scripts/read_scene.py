"""Run by Blender's Python (bpy): import files with Blender's own importers and record, at every
asked frame, what Blender evaluates: each object's world matrix, each pose bone's head in world
space and each mesh's evaluated vertices in world space (the depsgraph after ``frame_set``).

Arguments (tests/blender.py passes them): a JSON file with
``{"files": [{"path": ..., "fps": 30, "frames": [0, 1, ...], "preserve_volume": [mesh objects]}],
"out": "result.npz"}`` (``preserve_volume``: meshes whose armature modifier gets Blender's
Preserve Volume, its dual-quaternion skinning). Writes one
.npz: ``meta`` (JSON text: per file, its objects, their parents and kinds) and arrays named
``<file index>/matrix/<object>`` (F, 4, 4), ``<i>/head/<armature>/<bone>`` (F, 3) and
``<i>/verts/<object>`` (F, V, 3), all in Blender's world space (z up).
"""

import json
import sys

import bpy
import numpy as np


def import_file(path: str) -> None:
    lower = path.lower()
    if lower.endswith((".glb", ".gltf")):
        bpy.ops.import_scene.gltf(filepath=path)
    elif lower.endswith((".usd", ".usda", ".usdc")):
        bpy.ops.wm.usd_import(filepath=path)
    elif lower.endswith(".bvh"):
        bpy.ops.import_anim.bvh(filepath=path)
    else:
        raise ValueError(f"no importer for {path}")


def object_path(obj) -> str:
    """The object's name and its parents', root first, joined by '/' (Blender's .001 suffixes kept)."""
    names = []
    while obj is not None:
        names.append(obj.name)
        obj = obj.parent
    return "/".join(reversed(names))


def record(entry: dict, i: int, arrays: dict) -> dict:
    scene = bpy.context.scene
    frames = entry["frames"]
    objects = list(scene.objects)
    meta = {"objects": {o.name: {"type": o.type, "parent": o.parent.name if o.parent else None,
                                 "path": object_path(o), "data": o.data.name if o.data is not None else None}
                        for o in objects},
            "bones": {o.name: [b.name for b in o.pose.bones] for o in objects if o.type == "ARMATURE"},
            "frame_range": [scene.frame_start, scene.frame_end], "fps": scene.render.fps / scene.render.fps_base}
    matrices = {o.name: [] for o in objects}
    heads = {(o.name, b.name): [] for o in objects if o.type == "ARMATURE" for b in o.pose.bones}
    verts = {o.name: [] for o in objects if o.type == "MESH"}
    for f in frames:
        scene.frame_set(int(f))
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for o in objects:
            evaluated = o.evaluated_get(depsgraph)
            world = np.array(evaluated.matrix_world, dtype=np.float64)
            matrices[o.name].append(world)
            if o.type == "ARMATURE":
                for b in evaluated.pose.bones:
                    heads[(o.name, b.name)].append(world[:3, :3] @ np.array(b.head) + world[:3, 3])
            elif o.type == "MESH":
                mesh = evaluated.to_mesh()
                co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
                mesh.vertices.foreach_get("co", co)
                co = co.reshape(-1, 3)
                verts[o.name].append(co @ world[:3, :3].T + world[:3, 3])
                evaluated.to_mesh_clear()
    for name, values in matrices.items():
        arrays[f"{i}/matrix/{name}"] = np.array(values)
    for (arm, bone), values in heads.items():
        arrays[f"{i}/head/{arm}/{bone}"] = np.array(values)
    for name, values in verts.items():
        arrays[f"{i}/verts/{name}"] = np.array(values)
    return meta


def main() -> None:
    args = json.loads(open(sys.argv[sys.argv.index("--") + 1]).read())
    arrays, metas = {}, []
    for i, entry in enumerate(args["files"]):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        fps = entry.get("fps", 24)
        scene.render.fps, scene.render.fps_base = round(fps), round(fps) / fps  # before import: glTF keys land on frames
        import_file(entry["path"])
        for o in scene.objects:  # a dual-quaternion skin: what a Blender user ticks (Preserve Volume)
            named = {o.name, o.name.rsplit(".", 1)[0], o.parent.name if o.parent else None}  # glTF: body_dq.001 under body_dq
            if o.type == "MESH" and named & set(entry.get("preserve_volume", ())):
                for modifier in o.modifiers:
                    if modifier.type == "ARMATURE":
                        modifier.use_deform_preserve_volume = True
        metas.append(record(entry, i, arrays))
    arrays["meta"] = np.array(json.dumps(metas))
    np.savez(args["out"], **arrays)


main()
