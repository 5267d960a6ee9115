# yaml-language-server: $schema=../schema/scene.schema.json
# A figure driven by motion capture: scenes/walk.bvh (made by examples/make_walk_bvh.py)
# becomes one bone entity per joint, named "figure/<joint>", keyframed from the frames.
# Each body part is a box skinned by automatic weights to the bones of its limb, so knees,
# elbows and the spine bend smoothly. The clip's first frame is the rest pose the boxes are
# modelled in; it loops every 2 s.
seed: 0
timestep_ms: 10
duration: 2
camera: {eye: [2.2, 1.4, 3.2], target: [0, 0.9, 0], fov: 45}
entities:
  - name: ground                # a floor to stand on: the feet's contact and shadows read on it
    transform: {translation: [0, -0.01, 0]}   # just below the grid, so the two do not z-fight
    mesh: {primitive: plane, size: [6, 6]}
    material: {color: [0.3, 0.31, 0.34], shininess: 0}
  - name: figure
    skeleton: {bvh: walk.bvh, scale: 0.01, bone_size: 0.02}
    children:
      - name: torso
        transform: {translation: [0, 1.195, 0]}   # hips to the neck (0.87 to 1.52 m)
        mesh: {primitive: box, size: [0.34, 0.65, 0.2], subdivide: 3}
        material: {color: [0.25, 0.45, 0.8]}
        skin: {bones: [figure/Hips, figure/Spine, figure/Chest, figure/Neck], max_distance: 0.3}
      - name: head
        transform: {translation: [0, 1.63, 0]}    # on the neck: its bottom at the torso's top
        mesh: {primitive: sphere, radius: 0.12, segments: 24, rings: 12}
        material: {color: [0.9, 0.75, 0.6]}
        skin: {bones: [figure/Neck, figure/Head], max_distance: 0.3}
      - name: left_arm
        transform: {translation: [0.22, 1.175, 0]}
        mesh: {primitive: box, size: [0.09, 0.65, 0.09], subdivide: 3}
        material: {color: [0.9, 0.75, 0.6]}
        skin: {bones: [figure/LeftArm, figure/LeftForeArm, figure/LeftHand], max_distance: 0.15}
      - name: right_arm
        transform: {translation: [-0.22, 1.175, 0]}
        mesh: {primitive: box, size: [0.09, 0.65, 0.09], subdivide: 3}
        material: {color: [0.9, 0.75, 0.6]}
        skin: {bones: [figure/RightArm, figure/RightForeArm, figure/RightHand], max_distance: 0.15}
      - name: left_leg
        transform: {translation: [0.1, 0.47, 0]}
        mesh: {primitive: box, size: [0.13, 0.86, 0.14], subdivide: 3}
        material: {color: [0.2, 0.2, 0.3]}
        skin: {bones: [figure/LeftUpLeg, figure/LeftLeg], max_distance: 0.15}
      - name: right_leg
        transform: {translation: [-0.1, 0.47, 0]}
        mesh: {primitive: box, size: [0.13, 0.86, 0.14], subdivide: 3}
        material: {color: [0.2, 0.2, 0.3]}
        skin: {bones: [figure/RightUpLeg, figure/RightLeg], max_distance: 0.15}
      - name: left_foot
        transform: {translation: [0.1, 0.03, 0.04]}   # the sole on the floor
        mesh: {primitive: box, size: [0.1, 0.06, 0.22], subdivide: 2}
        material: {color: [0.3, 0.2, 0.15]}
        skin: {bones: [figure/LeftLeg, figure/LeftFoot], max_distance: 0.1}
      - name: right_foot
        transform: {translation: [-0.1, 0.03, 0.04]}
        mesh: {primitive: box, size: [0.1, 0.06, 0.22], subdivide: 2}
        material: {color: [0.3, 0.2, 0.15]}
        skin: {bones: [figure/RightLeg, figure/RightFoot], max_distance: 0.1}
