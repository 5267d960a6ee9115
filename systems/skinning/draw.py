"""How skins and bones are drawn: the skinning plugin's drawables (systems/render/view.py).

The skinning plugin registers them in its ``build`` as any plugin registers a drawable, so the
render plugin knows nothing of skins or bones; this module imports no GL (the renderer arrives
in the frame)."""

from __future__ import annotations

import numpy as np

from ecs_anim.components.bone import Bone
from ecs_anim.components.material import Material
from ecs_anim.components.mesh import Mesh
from ecs_anim.components.transform import Transform
from ecs_anim.systems.render.gfx import BOX_VERTICES
from ecs_anim.systems.render.view import Frame

BONE_PALETTE = np.array(
    [[0.9, 0.25, 0.2], [0.2, 0.55, 0.95], [0.25, 0.8, 0.3], [0.95, 0.75, 0.15], [0.7, 0.3, 0.85],
     [0.15, 0.8, 0.8], [0.95, 0.5, 0.1], [0.6, 0.6, 0.6]],
    dtype=np.float32,
)
"""Bones-view colours for the bones of a skin whose bones all have the same colour."""


def _material(app, entity: int):
    material = app.try_component(entity, Material)
    if material is None:
        return np.array([0.8, 0.8, 0.8]), 32.0
    return material.color, material.shininess


def draw_skin(frame: Frame, entity: int, skin) -> None:
    """A skin: its mesh at the skinned positions (the rest pose until skinned), coloured by bone
    weight in the bones view. Notes its bones (``frame.notes["skinned"]``) for draw_bone, and
    its entity (``frame.notes["meshes_drawn"]``) for the render plugin's draw_mesh, which
    draws after it and leaves that mesh to this one."""
    mesh = frame.app.try_component(entity, Mesh)
    if mesh is None:
        return
    frame.notes.setdefault("meshes_drawn", set()).add(entity)
    transform = frame.app.try_component(entity, Transform)
    bones = [int(b) for b in skin.bones]
    frame.notes.setdefault("skinned", set()).update(bones)
    color, shininess = _material(frame.app, entity)
    positions, normals = skin.positions, skin.normals
    if len(positions) != len(mesh.vertices):  # not skinned yet: draw the rest pose
        positions, normals = mesh.vertices, mesh.normals
    colors = mesh.colors  # an imported glTF's vertex colours, else None
    if frame.view.bones and len(bones) and skin.weights is not None:
        bone_colors = _bone_colors(frame, bones)
        colors = np.asarray(skin.weights, dtype=np.float32) @ bone_colors  # sum of colour x weight
    frame.renderer.draw_mesh(("skin", entity), skin, positions, normals, mesh.triangles, mesh.edges,
                             transform.world, color=color, colors=colors, shininess=shininess,
                             mode=frame.view.mode, dynamic=True)


def _bone_colors(frame: Frame, bones: list[int]) -> np.ndarray:
    """(B, 3) colours of a skin's bones for the bones view. When they all share one colour
    (the default), weights would not show, so each bone gets one of BONE_PALETTE."""
    colors = np.array([frame.app.try_component(b, Bone).color for b in bones], dtype=np.float32)
    if len(bones) > 1 and np.ptp(colors, axis=0).max() < 1e-6:
        colors = BONE_PALETTE[np.arange(len(bones)) % len(BONE_PALETTE)]
    shown = frame.notes.setdefault("bone_colors", {})
    for b, color in zip(bones, colors):
        shown[b] = color
    return colors


def draw_bone(frame: Frame, entity: int, bone) -> None:
    """A bone's box: solid alone, outlined over its skin in the bones view."""
    color = getattr(bone, "color", (0.9, 0.8, 0.3))
    view = frame.view
    if entity in frame.notes.get("skinned", ()):
        if view.bones:  # lighter than its weight colour so the box reads over the skin
            shown = frame.notes.get("bone_colors", {}).get(entity, color)
            frame.renderer.draw_box(bone.m, 0.5 + 0.5 * np.asarray(shown), outline=True, on_top=True)
    elif view.mode == "solid" and not view.bones:
        frame.renderer.draw_box(bone.m, color)
    else:
        frame.renderer.draw_box(bone.m, color, outline=True, on_top=view.bones)


def bone_bounds(app, entity: int, bone) -> np.ndarray:
    return BOX_VERTICES.astype(float) @ bone.m[:3, :3].T + bone.m[:3, 3]
