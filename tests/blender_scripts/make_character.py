"""Run by Blender's Python (bpy): build a character the way a Blender user does, export it with
Blender's own glTF exporter, and record Blender's own evaluation of it.

The character: a three-bone armature (Base, Mid, Tip, a vertical chain), a smooth 3 m tube skinned
to it with automatic weights (bone heat), two actions (Bend: Mid and Tip rotate, Base moves;
Twist: Base turns about its axis), each pushed to its own NLA track so the exporter writes both;
and a second mesh, Blob, with a shape key (Bulge) whose value is keyed.

Arguments (tests/blender_harness.py): ``{"folder": ..., "frames": [1, ...]}``; writes
``character.glb`` (armature and tube: no shape keys) and ``with_shape_keys.glb`` (everything)
into the folder, and its result (.npz): per action, ``<action>/verts`` (F, V, 3) the tube's
evaluated vertices in world space and ``<action>/head/<bone>`` (F, 3), all z up.
"""

import json
import math
import sys

import bpy
import numpy as np

args = json.loads(open(sys.argv[sys.argv.index("--") + 1]).read())
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = 30, 1.0
scene.frame_start, scene.frame_end = 1, 31

# the armature: Base (0..1 m), Mid (1..2 m), Tip (2..3 m) along z
armature = bpy.data.armatures.new("Rig")
rig = bpy.data.objects.new("Rig", armature)
scene.collection.objects.link(rig)
bpy.context.view_layer.objects.active = rig
bpy.ops.object.mode_set(mode="EDIT")
parent = None
for i, name in enumerate(("Base", "Mid", "Tip")):
    bone = armature.edit_bones.new(name)
    bone.head, bone.tail = (0.0, 0.0, float(i)), (0.0, 0.0, float(i + 1))
    if parent is not None:
        bone.parent, bone.use_connect = parent, True
    parent = bone
bpy.ops.object.mode_set(mode="OBJECT")

# the tube: 16 around, 25 rings over 3 m, capped, smooth
around, rings, radius = 16, 25, 0.3
verts = [(radius * math.cos(2 * math.pi * a / around), radius * math.sin(2 * math.pi * a / around), 3.0 * r / (rings - 1))
         for r in range(rings) for a in range(around)]
faces = [(r * around + a, r * around + (a + 1) % around, (r + 1) * around + (a + 1) % around, (r + 1) * around + a)
         for r in range(rings - 1) for a in range(around)]
faces += [tuple(range(around))[::-1], tuple((rings - 1) * around + a for a in range(around))]
mesh = bpy.data.meshes.new("Tube")
mesh.from_pydata(verts, [], faces)
mesh.update()
for polygon in mesh.polygons:
    polygon.use_smooth = True
tube = bpy.data.objects.new("Tube", mesh)
scene.collection.objects.link(tube)

bpy.ops.object.select_all(action="DESELECT")
tube.select_set(True)
rig.select_set(True)
bpy.context.view_layer.objects.active = rig
bpy.ops.object.parent_set(type="ARMATURE_AUTO")  # automatic weights (bone heat)
assert tube.vertex_groups.keys() == ["Base", "Mid", "Tip"], tube.vertex_groups.keys()

# the blob: an icosphere beside it with a keyed shape key
bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=0.4, location=(2.0, 0.0, 1.0))
blob = bpy.context.active_object
blob.name = "Blob"
blob.shape_key_add(name="Basis")
bulge = blob.shape_key_add(name="Bulge")
for point in bulge.data:
    point.co = point.co * 1.5
bulge.value = 0.0
bulge.keyframe_insert("value", frame=1)
bulge.value = 1.0
bulge.keyframe_insert("value", frame=31)


def act(name, keys):
    """An action on the rig: keys = {bone: [(frame, quaternion w x y z, location)]}."""
    rig.animation_data_create()
    action = bpy.data.actions.new(name)
    rig.animation_data.action = action
    for bone_name, frames in keys.items():
        bone = rig.pose.bones[bone_name]
        bone.rotation_mode = "QUATERNION"
        for frame, quaternion, location in frames:
            bone.rotation_quaternion = quaternion
            bone.location = location
            bone.keyframe_insert("rotation_quaternion", frame=frame)
            bone.keyframe_insert("location", frame=frame)
    for bone in rig.pose.bones:
        bone.rotation_quaternion, bone.location = (1, 0, 0, 0), (0, 0, 0)
    track = rig.animation_data.nla_tracks.new()
    track.name = name
    track.strips.new(name, 1, action)
    rig.animation_data.action = None
    return action


def about_x(degrees):
    half = math.radians(degrees) / 2
    return (math.cos(half), math.sin(half), 0.0, 0.0)


def about_y(degrees):  # a bone's own y is along it
    half = math.radians(degrees) / 2
    return (math.cos(half), 0.0, math.sin(half), 0.0)


actions = [
    act("Bend", {"Base": [(1, (1, 0, 0, 0), (0, 0, 0)), (16, about_x(10), (0.2, 0, 0.1)), (31, (1, 0, 0, 0), (0, 0, 0))],
                 "Mid": [(1, (1, 0, 0, 0), (0, 0, 0)), (16, about_x(50), (0, 0, 0)), (31, about_x(-20), (0, 0, 0))],
                 "Tip": [(1, (1, 0, 0, 0), (0, 0, 0)), (11, about_x(-30), (0, 0, 0)), (31, about_x(70), (0, 0, 0))]}),
    act("Twist", {"Base": [(1, (1, 0, 0, 0), (0, 0, 0)), (31, about_y(120), (0, 0, 0))],
                  "Mid": [(1, about_x(30), (0, 0, 0)), (31, about_x(30), (0, 0, 0))]}),
]

folder = args["folder"]
bpy.ops.object.select_all(action="DESELECT")
rig.select_set(True)
tube.select_set(True)
common = dict(export_format="GLB", export_animations=True, export_animation_mode="ACTIONS", export_texcoords=False)
bpy.ops.export_scene.gltf(filepath=f"{folder}/character.glb", use_selection=True, **common)
bpy.ops.export_scene.gltf(filepath=f"{folder}/with_shape_keys.glb", use_selection=False, export_morph=True, **common)

# Blender's own evaluation of each action
arrays = {}
while rig.animation_data.nla_tracks:
    rig.animation_data.nla_tracks.remove(rig.animation_data.nla_tracks[0])
for action in actions:
    for bone in rig.pose.bones:  # a bone this action does not key keeps its last pose otherwise
        bone.rotation_quaternion, bone.location, bone.scale = (1, 0, 0, 0), (0, 0, 0), (1, 1, 1)
    rig.animation_data.action = action
    if action.slots:
        rig.animation_data.action_slot = action.slots[0]
    verts, heads = [], {b.name: [] for b in rig.pose.bones}
    for frame in args["frames"]:
        scene.frame_set(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        evaluated = tube.evaluated_get(depsgraph)
        data = evaluated.to_mesh()
        co = np.empty(len(data.vertices) * 3)
        data.vertices.foreach_get("co", co)
        world = np.array(evaluated.matrix_world)
        verts.append(co.reshape(-1, 3) @ world[:3, :3].T + world[:3, 3])
        evaluated.to_mesh_clear()
        rig_world = np.array(rig.evaluated_get(depsgraph).matrix_world)
        for bone in rig.evaluated_get(depsgraph).pose.bones:
            heads[bone.name].append(rig_world[:3, :3] @ np.array(bone.head) + rig_world[:3, 3])
    arrays[f"{action.name}/verts"] = np.array(verts)
    for name, values in heads.items():
        arrays[f"{action.name}/head/{name}"] = np.array(values)
arrays["meta"] = np.array(json.dumps({"actions": [a.name for a in actions]}))
np.savez(args["out"], **arrays)
