# yaml-language-server: $schema=../schema/scene.schema.json
# The course's third skinning test: a 2 x 2 x 2 box tessellated three times, moved by one
# translating bone. Every vertex has weight 1 on the only bone, so the box slides rigidly.
seed: 0
timestep_ms: 10
duration: 4
camera: {eye: [0, 2.5, 9], target: [1, 1, 0], fov: 45}
entities:
  - name: ground            # a floor to stand on, so contact and shadows read
    transform: {translation: [0, -0.01, 0]}   # just below the grid, so the two do not z-fight
    mesh: {primitive: plane, size: [8, 4]}
    material: {color: [0.3, 0.31, 0.34], shininess: 0}
  - name: cube
    transform: {translation: [0, 1, 0]}   # the 2 m cube standing on the ground
    mesh: {primitive: box, size: [2, 2, 2], subdivide: 3}
    material: {color: [0.35, 0.6, 0.85]}
    skin: {bones: [slider], max_distance: 1}
    children:
      - name: slider
        transform: {translation: [0, -1, 0]}
        bone: {size: [0.1, 2, 0.1]}
        variation:
          translation:   # along x to 2 m and back, up 0.5 m on the way
            times: [0, 2, 4]
            points: [[0, -1, 0], [0.7, -1, 0], [1.3, -0.5, 0], [2, -0.5, 0],
                     [2, -0.5, 0], [1.3, -0.5, 0], [0.7, -1, 0], [0, -1, 0]]
