# yaml-language-server: $schema=../schema/scene.schema.json
# The course's fourth skinning test: a 1 x 4 x 1 box tessellated three times, bent by two
# bones of size 0.1 x 2 x 0.1 (at y = -2 and y = 0). The upper bone swings about z up to
# 1 radian (57.2958 degrees) and back over 4 s; automatic weights with max distance 1.
# On the left, linear blend skinning (the course's): at the bend it pinches into a notch. On
# the right, the same box and bones with dual-quaternion skinning (Blender's Preserve Volume):
# the bend keeps the box's thickness.
seed: 0
timestep_ms: 10
duration: 4
camera: {eye: [0, 2.6, 10.5], target: [0, 2.4, 0], fov: 45}
entities:
  - name: body
    transform: {translation: [-1.4, 2, 0]}   # the box's foot (skin space y = -2) on the ground
    mesh: {primitive: box, size: [1, 4, 1], subdivide: 3}
    material: {color: [0.8, 0.55, 0.4]}
    skin: {bones: [lower, upper], max_distance: 1}
    children:
      - name: lower
        transform: {translation: [0, -2, 0]}
        bone: {size: [0.1, 2, 0.1]}
      - name: upper
        transform: {translation: [0, 0, 0]}
        bone: {size: [0.1, 2, 0.1]}
        variation:
          rotation:   # ease out to 1 rad at t = 2, ease back to 0 at t = 4
            times: [0, 2, 4]
            points: [[0, 0, 0], [0, 0, 0], [0, 0, 57.29578], [0, 0, 57.29578],
                     [0, 0, 57.29578], [0, 0, 57.29578], [0, 0, 0], [0, 0, 0]]
  - name: body_dq                # the same, skinned with dual quaternions
    transform: {translation: [1.4, 2, 0]}
    mesh: {primitive: box, size: [1, 4, 1], subdivide: 3}
    material: {color: [0.4, 0.6, 0.8]}
    skin: {bones: [lower_dq, upper_dq], max_distance: 1, method: dual_quaternion}
    children:
      - name: lower_dq
        transform: {translation: [0, -2, 0]}
        bone: {size: [0.1, 2, 0.1]}
      - name: upper_dq
        transform: {translation: [0, 0, 0]}
        bone: {size: [0.1, 2, 0.1]}
        variation:
          rotation:
            times: [0, 2, 4]
            points: [[0, 0, 0], [0, 0, 0], [0, 0, 57.29578], [0, 0, 57.29578],
                     [0, 0, 57.29578], [0, 0, 57.29578], [0, 0, 0], [0, 0, 0]]
