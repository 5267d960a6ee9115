"""ecs-anim's state against Blender's reading of an export: the same frames, side by side.

``ecs_frames(app, times)`` takes the App to each time and keeps, per entity, its world matrix, its
world-space vertices (a skin's deformed ones) and whether it is a joint; ``differences(...)``
matches Blender's objects, bones and meshes to the entities (glTF: by node name; USD: by prim
path) and returns the largest distance of each kind, in metres."""

from __future__ import annotations

import re

import numpy as np

from blender_harness import Y_UP


def ecs_frames(app, times) -> dict:
    """{entity name: {"world": (F, 4, 4), "verts": (F, V, 3) or None, "joint": bool, "skinned": bool}}."""
    from ecs_anim.components.mesh import Mesh
    from ecs_anim.components.skin import Skin
    from ecs_anim.components.transform import Transform

    joints = set()
    for _, skin in app.query(Skin):
        joints.update(skin.bones)
    out = {name: {"world": [], "verts": [], "joint": e in joints, "skinned": False} for name, e in app.names.items()}
    for t in times:
        app.advance_to(float(t))
        for name, e in app.names.items():
            transform = app.try_component(e, Transform)
            world = transform.world.copy()
            out[name]["world"].append(world)
            mesh, skin = app.try_component(e, Mesh), app.try_component(e, Skin)
            if skin is not None and skin.bones and len(skin.positions) == len(mesh.vertices):
                points = np.asarray(skin.positions, dtype=np.float64)  # its entity's space
                out[name]["skinned"] = True
            elif mesh is not None and len(mesh.triangles):
                points = np.asarray(mesh.vertices, dtype=np.float64)
            else:
                out[name]["verts"] = None
                continue
            out[name]["verts"].append(points @ world[:3, :3].T + world[:3, 3])
    for entry in out.values():
        entry["world"] = np.array(entry["world"])
        if entry["verts"] is not None:
            entry["verts"] = np.array(entry["verts"])
    return out


def _to_ours(points: np.ndarray) -> np.ndarray:
    return points @ Y_UP[:3, :3]  # Y_UP^T p for each row: Blender's z up back to y up


def _vertex_distance(ours: np.ndarray, theirs: np.ndarray) -> float:
    """Largest distance between matching vertices over the frames; an importer that reorders or
    splits vertices is matched by nearest neighbour, both ways."""
    if ours.shape == theirs.shape:
        return float(np.linalg.norm(ours - theirs, axis=-1).max())
    from scipy.spatial import cKDTree

    worst = 0.0
    for a, b in zip(ours, theirs):
        worst = max(worst, cKDTree(a).query(b)[0].max(), cKDTree(b).query(a)[0].max())
    return float(worst)


def _strip(name: str) -> str:
    return re.sub(r"\.\d{3}$", "", name)


def differences(ours: dict, blender: dict, kind: str, usd_paths: dict | None = None) -> dict:
    """Largest differences between ``ecs_frames`` and one file of ``read_with_blender``:
    {"matrix": max |element| of world matrices, "head": m, "verts": m, "worst": {kind: where},
    "missing": [entities Blender does not show]}. ``kind``: "gltf" or "usd" (``usd_paths``: entity
    name -> prim path, systems/usd/export.py's)."""
    meta = blender["meta"]["objects"]
    result = {"matrix": 0.0, "head": 0.0, "verts": 0.0, "worst": {}, "missing": [], "compared": 0}

    def note(what, value, where):
        result["compared"] += 1
        if value > result[what]:
            result[what], result["worst"][what] = value, where

    if kind == "gltf":
        bones = {bone: key for key in blender["head"] for bone in [key[1]]}
        for name, entry in ours.items():
            if entry["joint"]:
                if name not in bones:
                    result["missing"].append(name)
                    continue
                head = _to_ours(blender["head"][bones[name]])
                note("head", float(np.linalg.norm(head - entry["world"][:, :3, 3], axis=-1).max()), name)
                continue
            if name not in meta:
                result["missing"].append(name)
                continue
            if not entry["skinned"] and meta[name]["type"] != "ARMATURE":
                world = Y_UP.T @ blender["matrix"][name] @ Y_UP
                note("matrix", float(np.abs(world - entry["world"]).max()), name)
            # the mesh object: the node's, or (a skin whose node is also its skeleton's root, so
            # Blender made the node an armature) the one whose mesh data bears the node's name
            mesh = name if meta[name]["type"] == "MESH" else next(
                (o for o, info in meta.items() if info["type"] == "MESH" and _strip(info["data"] or "") == name), None)
            if entry["verts"] is not None:
                if mesh is None or mesh not in blender["verts"]:
                    result["missing"].append(name + " (mesh)")
                    continue
                note("verts", _vertex_distance(entry["verts"], _to_ours(blender["verts"][mesh])), name)
    else:
        by_path = {"/" + "/".join(_strip(p) for p in info["path"].split("/")): obj for obj, info in meta.items()}
        for name, entry in ours.items():
            path = usd_paths[name]
            if path not in by_path:
                result["missing"].append(name)
                continue
            world = Y_UP.T @ blender["matrix"][by_path[path]]
            note("matrix", float(np.abs(world - entry["world"]).max()), name)
            if entry["verts"] is not None:
                mesh = by_path.get(path + "/" + path.rsplit("/", 1)[1])
                if mesh is None and meta[by_path[path]]["type"] == "MESH":
                    mesh = by_path[path]  # the importer merged the Xform and its one Mesh child
                if mesh is None or mesh not in blender["verts"]:
                    result["missing"].append(name + " (mesh)")
                    continue
                note("verts", _vertex_distance(entry["verts"], _to_ours(blender["verts"][mesh])), name)
    return result
